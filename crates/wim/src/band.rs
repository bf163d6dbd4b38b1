//! Speed bands (docs/model.md §8 "Speed"): one calibration job over several speeds, and the
//! calibration at a measured speed inside the band, interpolated between its neighbours.
//!
//! Every speed runs the same seed and profile count, so profile i is the same rail at every speed
//! and the samples pair up profile by profile. At a speed v between two calibrated speeds
//! a < v < b, per axle: P_dyn,s linear in v², Std a power law between the neighbours (linear in
//! log Std against log v; Std grows about as v²), and the samples are each profile's standardised
//! values blended between a and b and rescaled to that mean and Std, so the covariance between
//! axles stays one consistent set. Blending the raw samples instead would shrink Std: profile i's
//! P_dyn at a and at b are only partly correlated (docs/validation.md "Speed bands" measures both).
//! Outside [first, last] nothing is extrapolated: the estimate is refused, naming `speed_mps`.

use serde::{Deserialize, Serialize};

use super::calibration::check_calibration;
use super::calibration::{
    Calibration, CalibrationMethod, CalibrationSpec, ProfileSource, WheelCalibration, WheelStats,
    calibrate_with_profiles,
};
use super::stats::{mean, sample_std};
use super::{Progress, WimError};
use railwim_model::InvalidInput;
use railwim_model::interaction::check_speed;
use railwim_model::track::Track;

/// The most speeds a band may hold.
pub const MAX_BAND_SPEEDS: usize = 64;

/// The default band of a site: 5 to 45 m/s (18 to 162 km/h) in 5 m/s steps, 9 speeds. Std grows
/// about as v², so between two neighbours of a 5 m/s grid the v²-interpolation error stays small
/// (docs/validation.md "Speed bands"); 45 m/s stays below 90 % of the paper track's critical speed.
pub const DEFAULT_BAND_SPEEDS_MPS: [f64; 9] = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0];

/// A band that covers `speed_mps`: the default band when the speed lies inside it, else 5 m/s
/// steps from the multiple of 5 below the speed to the one above it (at least two speeds; for a
/// speed under 5 m/s, its own 0.8× to 1.2×).
pub fn covering_band(speed_mps: f64) -> Vec<f64> {
    let (first, last) = (DEFAULT_BAND_SPEEDS_MPS[0], DEFAULT_BAND_SPEEDS_MPS[8]);
    if (first..=last).contains(&speed_mps) {
        return DEFAULT_BAND_SPEEDS_MPS.to_vec();
    }
    if speed_mps < first {
        let round = |x: f64, up: bool| {
            let c = x * 100.0;
            (if up { c.ceil() } else { c.floor() }) / 100.0
        };
        return vec![
            round(0.8 * speed_mps, false).max(0.01),
            round(1.2 * speed_mps, true),
        ];
    }
    let lo = (speed_mps / 5.0).floor() * 5.0;
    let hi = ((speed_mps / 5.0).ceil() * 5.0).max(lo + 5.0);
    let steps = ((hi - lo) / 5.0).round() as usize;
    (0..=steps).map(|i| lo + 5.0 * i as f64).collect()
}

/// A band calibration (docs/interface.md "Speed band"): one single-speed calibration per speed,
/// all on the same profiles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct BandCalibration {
    pub method: CalibrationMethod,
    #[cfg_attr(feature = "schema", schema(example = "alfa-pendular"))]
    pub vehicle: String,
    #[cfg_attr(feature = "schema", schema(example = 7))]
    pub track_class: u8,
    #[cfg_attr(feature = "schema", schema(example = 50))]
    pub profiles: u32,
    pub seed: u64,
    #[cfg_attr(feature = "schema", schema(example = "chacha8-rand_distr0.6"))]
    pub generator: String,
    /// The calibrated speeds, strictly increasing (m/s).
    #[cfg_attr(feature = "schema", schema(example = json!([10.0, 15.0, 20.0, 25.0])))]
    pub speeds_mps: Vec<f64>,
    /// One single-speed calibration per speed, in the order of `speeds_mps`.
    pub by_speed: Vec<Calibration>,
}

/// A stored calibration: a single speed or a band. Reads either document (a document with
/// `by_speed` is a band); writes it as it is.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum CalibrationDocument {
    Band(BandCalibration),
    Single(Box<Calibration>),
}

impl<'de> Deserialize<'de> for CalibrationDocument {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = serde_json::Value::deserialize(d)?;
        if v.get("by_speed").is_some() {
            serde_json::from_value(v)
                .map(Self::Band)
                .map_err(D::Error::custom)
        } else {
            serde_json::from_value(v)
                .map(|c| Self::Single(Box::new(c)))
                .map_err(D::Error::custom)
        }
    }
}

impl From<Calibration> for CalibrationDocument {
    fn from(c: Calibration) -> Self {
        Self::Single(Box::new(c))
    }
}

impl From<BandCalibration> for CalibrationDocument {
    fn from(b: BandCalibration) -> Self {
        Self::Band(b)
    }
}

/// A borrowed calibration of either kind, as `estimate` takes it.
#[derive(Debug, Clone, Copy)]
pub enum CalibrationRef<'a> {
    Single(&'a Calibration),
    Band(&'a BandCalibration),
}

impl<'a> From<&'a Calibration> for CalibrationRef<'a> {
    fn from(c: &'a Calibration) -> Self {
        Self::Single(c)
    }
}

impl<'a> From<&'a BandCalibration> for CalibrationRef<'a> {
    fn from(b: &'a BandCalibration) -> Self {
        Self::Band(b)
    }
}

impl<'a> From<&'a CalibrationDocument> for CalibrationRef<'a> {
    fn from(d: &'a CalibrationDocument) -> Self {
        match d {
            CalibrationDocument::Single(c) => Self::Single(c),
            CalibrationDocument::Band(b) => Self::Band(b),
        }
    }
}

/// The one rule for a band's speeds: 1 to [`MAX_BAND_SPEEDS`] finite, positive, strictly
/// increasing speeds. `field` names the list (`speeds_mps`); an element is `field[i]`.
pub fn check_speeds(field: &str, speeds_mps: &[f64]) -> Result<(), InvalidInput> {
    if speeds_mps.is_empty() || speeds_mps.len() > MAX_BAND_SPEEDS {
        return Err(InvalidInput::new(
            field,
            format!(
                "must list 1 to {MAX_BAND_SPEEDS} speeds (got {})",
                speeds_mps.len()
            ),
        ));
    }
    for (i, &v) in speeds_mps.iter().enumerate() {
        if !v.is_finite() || v <= 0.0 {
            return Err(InvalidInput::new(
                format!("{field}[{i}]"),
                format!("must be a finite number greater than 0 (got {v})"),
            ));
        }
        if i > 0 && v <= speeds_mps[i - 1] {
            return Err(InvalidInput::new(
                format!("{field}[{i}]"),
                format!(
                    "must be greater than the speed before it ({} m/s): speeds are strictly increasing (got {v})",
                    speeds_mps[i - 1]
                ),
            ));
        }
    }
    Ok(())
}

/// Runs a band calibration: `spec` at each of `speeds_mps` (its own `speed_mps` is ignored), the
/// same seed and profiles at every speed. Every speed is checked like a single speed before any
/// runs (errors name `speeds_mps[i]`). `progress(done, total)` counts over speeds × profiles;
/// returning `false` cancels at the next profile.
pub fn calibrate_band(
    spec: &CalibrationSpec,
    speeds_mps: &[f64],
    progress: Progress<'_>,
) -> Result<BandCalibration, WimError> {
    calibrate_band_with(spec, speeds_mps, &ProfileSource::Class, progress)
}

/// [`calibrate_band`] on profiles from `source` (a site's measured profile, docs/model.md §8):
/// the same draws at every speed, so the samples still pair up.
pub fn calibrate_band_with(
    spec: &CalibrationSpec,
    speeds_mps: &[f64],
    source: &ProfileSource,
    progress: Progress<'_>,
) -> Result<BandCalibration, WimError> {
    check_speeds("speeds_mps", speeds_mps)?;
    let track = Track::from_input(&spec.track).map_err(|e| e.within("track"))?;
    for (i, &v) in speeds_mps.iter().enumerate() {
        check_speed(&track, v).map_err(|e| at_speed(e, i))?;
    }
    let n = spec.profiles as usize;
    let total = n * speeds_mps.len();
    let mut by_speed = Vec::with_capacity(speeds_mps.len());
    for (i, &v) in speeds_mps.iter().enumerate() {
        let one = CalibrationSpec {
            speed_mps: v,
            ..spec.clone()
        };
        let offset = i * n;
        let counted = move |done: usize, _: usize| progress(offset + done, total);
        let cal = calibrate_with_profiles(&one, source, &counted).map_err(|e| match e {
            WimError::Invalid(e) => WimError::Invalid(at_speed(e, i)),
            other => other,
        })?;
        by_speed.push(cal);
    }
    Ok(BandCalibration {
        method: spec.method,
        vehicle: spec.vehicle.name.clone(),
        track_class: spec.track_class.get(),
        profiles: spec.profiles,
        seed: spec.seed,
        generator: by_speed
            .first()
            .map(|c| c.generator.clone())
            .unwrap_or_default(),
        speeds_mps: speeds_mps.to_vec(),
        by_speed,
    })
}

/// A single speed's error as the band's: `speed_mps` becomes `speeds_mps[i]`.
pub fn at_speed(e: InvalidInput, i: usize) -> InvalidInput {
    if e.field == "speed_mps" {
        InvalidInput::new(format!("speeds_mps[{i}]"), e.message)
    } else {
        e
    }
}

impl BandCalibration {
    /// The band's own consistency: its speeds, one calibration per speed at that speed, and all of
    /// them on the same profiles of the same train type (else their samples would not pair up).
    /// Each single-speed document's own checks are the estimate's (`calibration::check_calibration`).
    pub fn check(&self) -> Result<(), InvalidInput> {
        check_speeds("calibration.speeds_mps", &self.speeds_mps)?;
        if self.by_speed.len() != self.speeds_mps.len() {
            return Err(InvalidInput::new(
                "calibration.by_speed",
                format!(
                    "holds {} calibrations for {} speeds: it needs one per speed",
                    self.by_speed.len(),
                    self.speeds_mps.len()
                ),
            ));
        }
        for (i, (c, &v)) in self.by_speed.iter().zip(&self.speeds_mps).enumerate() {
            let differs = |what: &str| {
                Err(InvalidInput::new(
                    format!("calibration.by_speed[{i}]"),
                    format!(
                        "differs from the band in its {what}: a band's calibrations run the same train type, method, class, seed and profiles at each speed"
                    ),
                ))
            };
            if c.speed_mps != v {
                return Err(InvalidInput::new(
                    format!("calibration.by_speed[{i}].speed_mps"),
                    format!(
                        "is {} m/s; the band's speeds_mps[{i}] is {v} m/s",
                        c.speed_mps
                    ),
                ));
            }
            if c.method != self.method || c.vehicle != self.vehicle {
                return differs("method or vehicle");
            }
            if c.track_class != self.track_class
                || c.profiles != self.profiles
                || c.seed != self.seed
                || c.generator != self.generator
            {
                return differs("class, profiles, seed or generator");
            }
            let first = &self.by_speed[0];
            if c.static_n != first.static_n || c.unsprung_mass_kg != first.unsprung_mass_kg {
                return differs("static loads or unsprung masses");
            }
            fn wheel_loads(c: &Calibration) -> Option<[&Vec<f64>; 2]> {
                c.wheels
                    .as_ref()
                    .map(|w| [&w.left.static_n, &w.right.static_n])
            }
            if wheel_loads(c) != wheel_loads(first) {
                return differs(
                    "wheels (a two-rail site's calibrations carry them at every speed, with the same static wheel loads)",
                );
            }
        }
        Ok(())
    }

    /// The calibration at `speed_mps` (checked by [`Self::check`] first): a calibrated speed's
    /// own, or between two neighbours the interpolation of the module's doc. Outside the band: refused, naming
    /// `speed_mps`. Also returns the two neighbours' speeds.
    pub fn at(&self, speed_mps: f64) -> Result<(Calibration, [f64; 2]), InvalidInput> {
        self.check()?;
        let s = &self.speeds_mps;
        let (first, last) = (s[0], s[s.len() - 1]);
        if !(speed_mps >= first && speed_mps <= last) {
            return Err(InvalidInput::new(
                "speed_mps",
                format!(
                    "the passage's {speed_mps:.2} m/s is outside the calibration's speed band {first}–{last} m/s: a band is never extrapolated; calibrate a band that covers this speed"
                ),
            ));
        }
        // The last index whose speed is ≤ v; b = the next one (or a itself at the top).
        let ia = s.iter().rposition(|&x| x <= speed_mps).unwrap_or(0);
        let ib = (ia + 1).min(s.len() - 1);
        let (ca, cb) = (&self.by_speed[ia], &self.by_speed[ib]);
        for (i, c) in [(ia, ca), (ib, cb)] {
            check_calibration(c).map_err(|e| InvalidInput {
                field: e
                    .field
                    .replacen("calibration", &format!("calibration.by_speed[{i}]"), 1),
                message: e.message,
            })?;
        }
        if ia == ib || speed_mps == s[ia] {
            return Ok((ca.clone(), [s[ia], s[ia]]));
        }
        let (va, vb) = (s[ia], s[ib]);
        // P_dyn,s linear in v²; Std a power law between the neighbours (linear in log Std
        // against log v), or linear in v² where a Std is 0.
        let w = Weights {
            v2: (speed_mps * speed_mps - va * va) / (vb * vb - va * va),
            log: (speed_mps / va).ln() / (vb / va).ln(),
        };
        let axles = w.rows(Rows::axles(ca), Rows::axles(cb));
        // Each rail's wheels by the same interpolation, row by row.
        let wheels = match (&ca.wheels, &cb.wheels) {
            (Some(a), Some(b)) => Some(WheelCalibration {
                left: w
                    .rows(Rows::wheels(&a.left), Rows::wheels(&b.left))
                    .wheels(&a.left),
                right: w
                    .rows(Rows::wheels(&a.right), Rows::wheels(&b.right))
                    .wheels(&a.right),
                running_gears: a.running_gears.clone(),
            }),
            _ => None,
        };
        let mut warnings = ca.warnings.clone();
        for w in &cb.warnings {
            if !warnings.contains(w) {
                warnings.push(w.clone());
            }
        }
        Ok((
            Calibration {
                speed_mps,
                mean_n: axles.mean_n,
                std_n: axles.std_n,
                p_dyn_n: axles.p_dyn_n,
                samples_n: axles.samples_n,
                wheels,
                warnings,
                ..ca.clone()
            },
            [s[ia], s[ib]],
        ))
    }
}

/// One calibrated speed's per-row statistics (its axles', or one rail's wheels'), as the
/// interpolation reads them.
struct Rows<'a> {
    static_n: &'a [f64],
    mean_n: &'a [f64],
    std_n: &'a [f64],
    samples_n: &'a [Vec<f64>],
}

impl<'a> Rows<'a> {
    fn axles(c: &'a Calibration) -> Self {
        Self {
            static_n: &c.static_n,
            mean_n: &c.mean_n,
            std_n: &c.std_n,
            samples_n: &c.samples_n,
        }
    }

    fn wheels(w: &'a WheelStats) -> Self {
        Self {
            static_n: &w.static_n,
            mean_n: &w.mean_n,
            std_n: &w.std_n,
            samples_n: &w.samples_n,
        }
    }
}

impl Interpolated {
    /// As one rail's wheels, whose static loads are `at`'s.
    fn wheels(self, at: &WheelStats) -> WheelStats {
        WheelStats {
            static_n: at.static_n.clone(),
            mean_n: self.mean_n,
            std_n: self.std_n,
            p_dyn_n: self.p_dyn_n,
            samples_n: self.samples_n,
        }
    }
}

/// The interpolated statistics of every row.
struct Interpolated {
    mean_n: Vec<f64>,
    std_n: Vec<f64>,
    p_dyn_n: Vec<f64>,
    samples_n: Vec<Vec<f64>>,
}

/// The weights of a speed between two neighbours: `v2` linear in v², `log` linear in log v.
struct Weights {
    v2: f64,
    log: f64,
}

impl Weights {
    /// Every row between its two neighbours (the module doc): the one interpolation of a band,
    /// for the axles and for each rail's wheels alike.
    fn rows(&self, a: Rows<'_>, b: Rows<'_>) -> Interpolated {
        let lerp = |x: f64, y: f64, w: f64| (1.0 - w) * x + w * y;
        let n = a.static_n.len();
        let mut out = Interpolated {
            mean_n: Vec::with_capacity(n),
            std_n: Vec::with_capacity(n),
            p_dyn_n: Vec::with_capacity(n),
            samples_n: Vec::with_capacity(n),
        };
        for j in 0..n {
            let (ma, mb) = (a.mean_n[j], b.mean_n[j]);
            let (sa, sb) = (a.std_n[j], b.std_n[j]);
            let m = lerp(ma, mb, self.v2);
            let sd = if sa > 0.0 && sb > 0.0 {
                (lerp(sa.ln(), sb.ln(), self.log)).exp()
            } else {
                lerp(sa, sb, self.v2)
            };
            // The samples: each profile's standardised value blended between the neighbours and
            // re-standardised, so they carry exactly this mean and Std and a correlation between
            // rows between the neighbours' (one consistent covariance).
            let z = |x: f64, mu: f64, sigma: f64| if sigma > 0.0 { (x - mu) / sigma } else { 0.0 };
            let blended: Vec<f64> = a.samples_n[j]
                .iter()
                .zip(&b.samples_n[j])
                .map(|(x, y)| lerp(z(*x, ma, sa), z(*y, mb, sb), self.v2))
                .collect();
            let (bm, bs) = (mean(&blended), sample_std(&blended));
            out.samples_n
                .push(blended.iter().map(|b| m + sd * z(*b, bm, bs)).collect());
            out.mean_n.push(m);
            out.std_n.push(sd);
            out.p_dyn_n.push(m - a.static_n[j]);
        }
        out
    }
}
