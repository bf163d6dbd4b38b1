//! What an answer says about itself without refusing: a coded warning (docs/interface.md,
//! "Warnings" under "Shapes shared by both faces").
//!
//! A warning is a code from a closed list, an English message, and what it concerns: vehicles
//! (positions in running order), axles (indices in the record) and gauge pairs (indices into
//! `signals.pairs`), all 0-based. Clients match codes, never the English. Warnings with the same
//! code and message that differ in one of those lists are one warning listing them all
//! ([`Warnings::push_joined`]). A message names nothing of what it concerns: the lists do, and
//! [`Warning`]'s `Display` puts them in front, numbered from 1, for people.

use std::fmt;

use serde::{Deserialize, Serialize};

/// Every warning railwim gives (docs/interface.md's table under "Warnings" says what each means).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum WarningCode {
    /// The speed is close to the track's critical speed: the response is strongly amplified.
    NearCriticalSpeed,
    /// A measured profile reaches only a little beyond the gauge pairs.
    MeasuredProfileShort,
    /// A calibration of one profile: no Std.
    OneProfile,
    /// A pair gives no usable pulses (far below the others): left out.
    PairDead,
    /// A pair's maximum is held flat: left out.
    PairSaturated,
    /// A pair's baseline is too noisy: left out.
    PairNoisy,
    /// A pair's pulses match too few of the axles the others see: left out.
    PairUnmatched,
    /// Every pair's pulses point down: the logger's sign is reversed; read flipped.
    RecordInverted,
    /// A pair's pulses point down (wired the other way round): read flipped.
    PairInverted,
    /// No pulse at a pair for some axles: those readings left out.
    PulseMissing,
    /// A pulse falls in a dropout (the signal held flat): left out.
    PulseInDropout,
    /// A pulse is not as wide as at the other pairs: left out.
    PulseWidth,
    /// A pulse is out of running order: left out.
    PulseOrder,
    /// Pulses that recur at no other pair (spikes, interference): ignored.
    StrayPulses,
    /// The fitted acceleration is beyond a gently accelerating train's.
    ImplausibleAcceleration,
    /// A vehicle matches no candidate's axle spacings.
    Unidentified,
    /// A vehicle matches several candidates' spacings.
    Ambiguous,
    /// A candidate of one axle cannot be identified by spacings.
    CandidateOneAxle,
    /// The passage's speed is far from the calibration's.
    SpeedMismatch,
    /// Eq. 7 as printed gives an inverted interval.
    InvertedInterval,
    /// A two-rail passage judged by a lumped calibration: axle loads only.
    WheelsUncalibrated,
    /// The unsprung mass is unknown: the calibration's is assumed.
    UnsprungMassAssumed,
    /// A calibration offered does not apply to a vehicle (and another was used).
    CalibrationNotApplicable,
    /// A vehicle judged by the moving-mass calibration (no vehicle-method one applies).
    MovingMassFallback,
    /// Only the axle count was matched against the calibration's vehicle, not its spacings.
    AxleSpacingsUnchecked,
    /// An axle load outside what rail vehicles carry (1 t to 40 t).
    ImplausibleAxleLoad,
    /// The length over buffers of a vehicle is unknown: wagon spacing is estimated.
    LengthOverBuffersUnknown,
    /// The record begins or ends closer to the train than the quiet margin: it may go on.
    RecordEdge,
    /// A vehicle is not weighed (its `unweighed` says why).
    VehicleUnweighed,
    /// The train's totals are over part of it only.
    TrainIncomplete,
    /// The vehicles' calibrations do not pair: the train's interval is the full-correlation bound.
    CalibrationsUnpaired,
    /// A study's setting outside what the study covers well.
    StudySetting,
    /// Readings an impact (a wheel flat's strike) lands in: left out of the axle's static estimate.
    ImpactReadingsExcluded,
    /// A warning stored before warnings had codes: its message only.
    Unclassified,
}

/// One warning: a code, a message, and what it concerns (0-based).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "schema", schema(example = json!({"code": "speed_mismatch", "message": "the passage's speed 36.00 m/s is more than 10 % from the calibration's 40.00 m/s", "vehicles": [0, 2]})))]
pub struct Warning {
    pub code: WarningCode,
    pub message: String,
    /// Vehicle positions in running order (0-based).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vehicles: Vec<usize>,
    /// Axle indices in the record (0-based).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub axles: Vec<usize>,
    /// Gauge pair indices into `signals.pairs` (0-based).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pairs: Vec<usize>,
}

impl Warning {
    pub fn new(code: WarningCode, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
            vehicles: Vec::new(),
            axles: Vec::new(),
            pairs: Vec::new(),
        }
    }

    pub fn vehicles(mut self, v: impl IntoIterator<Item = usize>) -> Self {
        self.vehicles = sorted(v);
        self
    }

    pub fn axles(mut self, a: impl IntoIterator<Item = usize>) -> Self {
        self.axles = sorted(a);
        self
    }

    pub fn pairs(mut self, p: impl IntoIterator<Item = usize>) -> Self {
        self.pairs = sorted(p);
        self
    }

    /// The same warning about the vehicle at `pos` (a vehicle's own warnings, in a train).
    pub fn in_vehicle(mut self, pos: usize) -> Self {
        if self.vehicles.is_empty() {
            self.vehicles = vec![pos];
        }
        self
    }

    /// The same warning with its axle indices moved by `first` (a vehicle's axles in a train's
    /// record).
    pub fn axles_from(mut self, first: usize) -> Self {
        for a in &mut self.axles {
            *a += first;
        }
        self
    }

    /// Joins `other` into `self` when it says the same thing of other subjects: the same code and
    /// message, and at most one of the lists differing (so that "axles 3, 4 at pair 2" and "axle 7
    /// at pair 5" stay two warnings). Returns whether it did.
    fn absorb(&mut self, other: &Warning) -> bool {
        if self.code != other.code || self.message != other.message {
            return false;
        }
        let same = [
            self.vehicles == other.vehicles,
            self.axles == other.axles,
            self.pairs == other.pairs,
        ];
        match same.iter().filter(|s| !**s).count() {
            0 => true,
            1 => {
                let (mine, theirs) = if !same[0] {
                    (&mut self.vehicles, &other.vehicles)
                } else if !same[1] {
                    (&mut self.axles, &other.axles)
                } else {
                    (&mut self.pairs, &other.pairs)
                };
                mine.extend(theirs);
                mine.sort_unstable();
                mine.dedup();
                true
            }
            _ => false,
        }
    }
}

fn sorted(v: impl IntoIterator<Item = usize>) -> Vec<usize> {
    let mut v: Vec<usize> = v.into_iter().collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// A stored warning is read back as it was written; a string (a row written before warnings had
/// codes) as `unclassified`.
impl<'de> Deserialize<'de> for Warning {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        struct Object {
            code: WarningCode,
            message: String,
            #[serde(default)]
            vehicles: Vec<usize>,
            #[serde(default)]
            axles: Vec<usize>,
            #[serde(default)]
            pairs: Vec<usize>,
        }
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Stored {
            Text(String),
            Object(Object),
        }
        Ok(match Stored::deserialize(d)? {
            Stored::Text(message) => Warning::new(WarningCode::Unclassified, message),
            Stored::Object(o) => Warning {
                code: o.code,
                message: o.message,
                vehicles: o.vehicles,
                axles: o.axles,
                pairs: o.pairs,
            },
        })
    }
}

/// For people (the CLI, logs): what it concerns, numbered from 1, then the message.
impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        for (one, many, list) in [
            ("vehicle", "vehicles", &self.vehicles),
            ("pair", "pairs", &self.pairs),
            ("axle", "axles", &self.axles),
        ] {
            if !list.is_empty() {
                let name = if list.len() == 1 { one } else { many };
                parts.push(format!("{name} {}", ranges(list)));
            }
        }
        if parts.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", parts.join(", "), self.message)
        }
    }
}

/// `[0, 1, 2, 5]` as "1–3, 6" (numbered from 1).
fn ranges(list: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < list.len() {
        let mut j = i;
        while j + 1 < list.len() && list[j + 1] == list[j] + 1 {
            j += 1;
        }
        out.push(if j == i {
            format!("{}", list[i] + 1)
        } else {
            format!("{}–{}", list[i] + 1, list[j] + 1)
        });
        i = j + 1;
    }
    out.join(", ")
}

/// A list of warnings that joins what says the same thing (module doc).
pub trait Warnings {
    /// Adds `w`, joined into a warning already there that says the same of other subjects.
    fn push_joined(&mut self, w: Warning);

    /// [`Warnings::push_joined`] for each.
    fn extend_joined(&mut self, ws: impl IntoIterator<Item = Warning>) {
        for w in ws {
            self.push_joined(w);
        }
    }
}

impl Warnings for Vec<Warning> {
    fn push_joined(&mut self, w: Warning) {
        if !self.iter_mut().any(|e| e.absorb(&w)) {
            self.push(w);
        }
    }
}

/// `ws` with what says the same thing joined, in the order first given.
pub fn joined(ws: impl IntoIterator<Item = Warning>) -> Vec<Warning> {
    let mut out = Vec::new();
    out.extend_joined(ws);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_thing_of_other_vehicles_is_one_warning() {
        let w = |v| Warning::new(WarningCode::SpeedMismatch, "far").vehicles([v]);
        let all = joined([w(3), w(0), w(3), w(1)]);
        assert_eq!(all.len(), 1);
        assert_eq!(all[0].vehicles, vec![0, 1, 3]);
        assert_eq!(all[0].to_string(), "vehicles 1–2, 4: far");
    }

    #[test]
    fn another_message_or_two_differing_lists_stay_apart() {
        let a = Warning::new(WarningCode::PulseMissing, "none")
            .pairs([1])
            .axles([3, 4]);
        let b = Warning::new(WarningCode::PulseMissing, "none")
            .pairs([5])
            .axles([7]);
        let c = Warning::new(WarningCode::PulseMissing, "other").pairs([1]);
        assert_eq!(joined([a.clone(), b, c]).len(), 3);
        let d = Warning::new(WarningCode::PulseMissing, "none")
            .pairs([2])
            .axles([3, 4]);
        let j = joined([a, d]);
        assert_eq!(j.len(), 1);
        assert_eq!(j[0].pairs, vec![1, 2]);
        assert_eq!(j[0].to_string(), "pairs 2–3, axles 4–5: none");
    }

    #[test]
    fn a_stored_string_reads_as_unclassified_and_an_object_round_trips() {
        let old: Vec<Warning> =
            serde_json::from_str(r#"["vehicle 0 (wagon): speed far"]"#).expect("string");
        assert_eq!(old[0].code, WarningCode::Unclassified);
        assert_eq!(old[0].message, "vehicle 0 (wagon): speed far");
        let w = Warning::new(WarningCode::PairInverted, "read flipped").pairs([2]);
        let text = serde_json::to_string(&w).expect("json");
        assert_eq!(
            text,
            r#"{"code":"pair_inverted","message":"read flipped","pairs":[2]}"#
        );
        assert_eq!(serde_json::from_str::<Warning>(&text).expect("back"), w);
        assert!(serde_json::from_str::<Warning>(r#"{"code":"no_such","message":"x"}"#).is_err());
    }

    #[cfg(feature = "schema")]
    #[test]
    fn every_code_is_documented() {
        let schema =
            serde_json::to_value(<WarningCode as utoipa::PartialSchema>::schema()).expect("schema");
        let codes = schema["enum"].as_array().expect("an enum").clone();
        assert!(codes.len() > 20, "{schema}");
        let doc = include_str!("../../../docs/interface.md");
        for c in codes {
            let c = c.as_str().expect("a name");
            assert!(
                doc.contains(&format!("`{c}`")),
                "{c} is not in docs/interface.md"
            );
        }
    }
}
