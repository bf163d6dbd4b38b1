//! Impact detection from a record's pair signals (docs/model.md §12 "Detection"): a flat's strike
//! shows as a short pulse (ms) on top of the wheel's plateau at the pair whose gap it lands in.

use serde::{Deserialize, Serialize};

use railwim_model::flat::{DEFAULT_WHEEL_RADIUS_M, FlatShape};
use railwim_model::rails::Rail;
use railwim_model::train::Direction;

use super::table::{FlatTable, SHAPES};
use crate::railway::Signals;
use crate::signals::SignalReading;

/// The part of a pair's gap, either side of its centre, where a strike's peak is read (a
/// fraction of the gap): the plateau, clear of the pulse's flanks.
pub const SEEN_HALF_WIDTH: f64 = 0.4;
/// An excess over the wheel's plateau is an impact above this fraction of the wheel's level …
pub const IMPACT_FRACTION: f64 = 0.2;
/// … and above this many of the samples' noise σ.
pub const IMPACT_NOISE_SIGMAS: f64 = 8.0;
/// A strike's largest sample has a neighbour at least this part of its excess over the plateau,
/// or follows an unloading this deep below it (a lone sample above the plateau is a spike).
pub const SPIKE_NEIGHBOUR: f64 = 0.3;
/// How many samples before a strike's largest its unloading may lie.
pub const UNLOADING_SAMPLES: usize = 3;

/// The alarm levels of a wheel's impact force (N): Network Rail plans action above 200 kN,
/// Trafikverket stops a train at a 350 kN peak. A site may set either (the other keeps its
/// default); `stop` may not be below `plan`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct ImpactLimits {
    #[cfg_attr(
        feature = "schema",
        schema(example = 200000.0, exclusive_minimum = 0.0, maximum = 5.0e6)
    )]
    pub plan: f64,
    #[cfg_attr(
        feature = "schema",
        schema(example = 350000.0, exclusive_minimum = 0.0, maximum = 5.0e6)
    )]
    pub stop: f64,
}

impl Default for ImpactLimits {
    fn default() -> Self {
        Self {
            plan: 200_000.0,
            stop: 350_000.0,
        }
    }
}

/// An alarm level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum ImpactAlarm {
    /// Nothing seen on the covered part of the tread.
    #[default]
    None,
    /// Above the plan limit: plan the wheelset's repair.
    Plan,
    /// Above the stop limit: stop the train.
    Stop,
}

/// The largest limit a site may set (N): 5 MN, far above any wheel's impact.
pub const MAX_IMPACT_LIMIT_N: f64 = 5.0e6;

impl ImpactLimits {
    /// Both limits finite, positive and at most [`MAX_IMPACT_LIMIT_N`], `stop` not below `plan`;
    /// the error names `plan` or `stop`.
    pub fn validate(&self) -> Result<(), railwim_model::InvalidInput> {
        for (field, v) in [("plan", self.plan), ("stop", self.stop)] {
            if !(v.is_finite() && v > 0.0 && v <= MAX_IMPACT_LIMIT_N) {
                return Err(railwim_model::InvalidInput::new(
                    field,
                    format!("must be a wheel force above 0 and at most {MAX_IMPACT_LIMIT_N} N"),
                ));
            }
        }
        if self.stop < self.plan {
            return Err(railwim_model::InvalidInput::new(
                "stop",
                format!(
                    "is {} N, below plan's {} N: the stop limit is the higher one",
                    self.stop, self.plan
                ),
            ));
        }
        Ok(())
    }

    /// The alarm of a wheel force (N).
    pub fn alarm(&self, wheel_force_n: f64) -> ImpactAlarm {
        if wheel_force_n >= self.stop {
            ImpactAlarm::Stop
        } else if wheel_force_n >= self.plan {
            ImpactAlarm::Plan
        } else {
            ImpactAlarm::None
        }
    }
}

/// An axle's (at a two-rail site, a wheel's) impact as an estimate reports it (docs/interface.md
/// "Wheel flats").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct ImpactEstimate {
    /// Whether an impact was seen. `false` is "not seen", not "no flat": see `tread_covered`.
    pub seen: bool,
    /// The largest impact force estimated at the site (the axle's contact force; at a two-rail
    /// site the wheel's, N) and its interval.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_n: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_min_n: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_max_n: Option<f64>,
    /// The flat length the peak implies through the engine's table (rounded), and its interval
    /// (the peak's interval, either shape, the strikes' spread between sleepers) (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_min_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_max_m: Option<f64>,
    /// The fraction of the wheel's circumference (mod 2πR) whose strike would land where the site
    /// sees it, over the pairs that read this wheel.
    pub tread_covered: f64,
    pub alarm: ImpactAlarm,
}

impl ImpactEstimate {
    /// What a passage without raw signals says: nothing seen, nothing covered.
    pub fn unseen(tread_covered: f64) -> Self {
        Self {
            seen: false,
            peak_n: None,
            peak_min_n: None,
            peak_max_n: None,
            length_m: None,
            length_min_m: None,
            length_max_m: None,
            tread_covered,
            alarm: ImpactAlarm::None,
        }
    }
}

/// One axle's detection from the signals.
#[derive(Debug, Clone, PartialEq)]
pub struct AxleDetection {
    /// The largest impact seen: its peak (N), interval (N), and the pair it landed in.
    pub impact: Option<SeenImpact>,
    /// Every pair whose reading of this axle an impact contaminates.
    pub contaminated: Vec<usize>,
    pub tread_covered: f64,
    /// The axle's (wheel's) level the impact was judged against: the median of its readings (N).
    pub level_n: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenImpact {
    pub pair: usize,
    pub peak_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// The record's clock at the strike's sample (s).
    pub time_s: f64,
    /// The largest sample was the window's first or last: the strike's own peak fell beyond the
    /// window and the pair read its flank (the interval is the table's for flanks).
    pub flank: bool,
}

/// The fraction of a circumference `c` covered by the windows [lo, hi] taken modulo c.
pub fn covered_fraction(windows: &[(f64, f64)], c: f64) -> f64 {
    let mut pieces: Vec<(f64, f64)> = Vec::new();
    for &(lo, hi) in windows {
        if hi - lo >= c {
            return 1.0;
        }
        let a = lo.rem_euclid(c);
        let b = a + (hi - lo);
        if b <= c {
            pieces.push((a, b));
        } else {
            pieces.push((a, c));
            pieces.push((0.0, b - c));
        }
    }
    pieces.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut total, mut end) = (0.0, f64::NEG_INFINITY);
    for (a, b) in pieces {
        let a = a.max(end);
        if b > a {
            total += b - a;
        }
        end = end.max(b);
    }
    (total / c).min(1.0)
}

/// The windows of contact-point positions (site x, m) where a strike's peak is seen at each of
/// `pairs` (x_m, gap_m).
pub fn seen_windows(pairs: impl IntoIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    pairs
        .into_iter()
        .map(|(x, g)| (x - SEEN_HALF_WIDTH * g, x + SEEN_HALF_WIDTH * g))
        .collect()
}

/// The samples' noise σ (N) of a signal: the median absolute sample-to-sample difference, as a
/// Gaussian's σ (robust to the pulses, which move slowly against the sampling).
fn sample_sigma(s: &[f64]) -> f64 {
    let mut d: Vec<f64> = s.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    1.4826 * d[d.len() / 2] / std::f64::consts::SQRT_2
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Every axle's impact seen in a lumped record's signals read as `r`: at each pair the record was
/// read with, the samples while its contact point is within [`SEEN_HALF_WIDTH`] of the gap either side
/// of the pair's centre; an excess of the largest over their median (the plateau) beyond
/// [`IMPACT_FRACTION`] of the axle's level (the median of its readings) and
/// [`IMPACT_NOISE_SIGMAS`] σ is an impact, its peak the axle's level plus the excess (the largest
/// sample refined by a parabola through it and its neighbours).
pub fn detect(signals: &Signals, r: &SignalReading) -> Vec<AxleDetection> {
    let read: Vec<usize> = r
        .pairs_used
        .iter()
        .copied()
        .filter(|&p| p < signals.pairs.len())
        .collect();
    detect_at(signals, r, &read, &r.readings_n)
}

/// Every wheel's impact seen in a two-rail record's signals read as `r`, per rail
/// ([`Rail::index`]: left, right) then per axle: [`detect`]'s detector on each rail's pairs the
/// record was read with, each wheel's level the median of its readings on its rail. An impact's
/// `pair` and a detection's `contaminated` are record pair indices (each on its wheel's rail).
/// `None` for a lumped record.
pub fn detect_wheels(signals: &Signals, r: &SignalReading) -> Option<[Vec<AxleDetection>; 2]> {
    let rails = r.rail_readings_n.as_ref()?;
    Some(Rail::BOTH.map(|rail| {
        let read: Vec<usize> = r
            .pairs_used
            .iter()
            .copied()
            .filter(|&p| signals.pairs.get(p).is_some_and(|q| q.rail == Some(rail)))
            .collect();
        detect_at(signals, r, &read, &rails[rail.index()])
    }))
}

/// The detector of [`detect`] and [`detect_wheels`]: each axle (a row of `readings_n`, its
/// level the median of the row) looked for at the record's pairs `read` (indices into
/// `signals.pairs`).
fn detect_at(
    signals: &Signals,
    r: &SignalReading,
    read: &[usize],
    readings_n: &[Vec<Option<f64>>],
) -> Vec<AxleDetection> {
    let rate = signals.sample_rate_hz;
    let positions: Vec<f64> = signals.pairs.iter().map(|p| p.x_m).collect();
    let (lo, hi) = positions
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let centre = 0.5 * (lo + hi);
    let sign = match r.direction {
        Direction::Up => 1.0,
        Direction::Down => -1.0,
    };
    let sigma: Vec<f64> = signals
        .pairs
        .iter()
        .map(|p| sample_sigma(&p.load_n))
        .collect();
    let record_median: Vec<f64> = signals
        .pairs
        .iter()
        .map(|p| median(p.load_n.clone()))
        .collect();
    let c = std::f64::consts::TAU * DEFAULT_WHEEL_RADIUS_M;
    readings_n
        .iter()
        .enumerate()
        .map(|(j, row)| {
            // Every pair the record was read with sees the wheel, also where the reader left this
            // axle's reading out (an impact can make its pulse unlike the others').
            let tread_covered = covered_fraction(
                &seen_windows(
                    read.iter()
                        .map(|&p| (signals.pairs[p].x_m, signals.pairs[p].gap_m)),
                ),
                c,
            );
            let level = median(row.iter().flatten().copied().collect());
            let (Some(&t_j), Some(&v_j)) = (r.crossing_times_s.get(j), r.axle_speeds_mps.get(j))
            else {
                return AxleDetection {
                    impact: None,
                    contaminated: Vec::new(),
                    tread_covered,
                    level_n: level,
                };
            };
            let mut impact: Option<SeenImpact> = None;
            let mut contaminated = Vec::new();
            for &p in read {
                let pair = &signals.pairs[p];
                let t_p = t_j + sign * (pair.x_m - centre) / v_j;
                let half = SEEN_HALF_WIDTH * pair.gap_m / v_j;
                let i0 = ((t_p - half - signals.t0_s) * rate).ceil().max(0.0) as usize;
                let i1 = (((t_p + half - signals.t0_s) * rate).floor().max(0.0) as usize)
                    .min(pair.load_n.len().saturating_sub(1));
                if i1 < i0 + 2 {
                    continue;
                }
                let w = &pair.load_n[i0..=i1];
                let plateau = median(w.to_vec());
                // The pulse's sign against the record's baseline (an inverted pair points down).
                let s = if plateau >= record_median[p] {
                    1.0
                } else {
                    -1.0
                };
                // A sample's excess over the plateau, in the pulse's sense.
                let y = |n: usize| pair.load_n.get(n).map(|&x| s * x - s * plateau);
                // A strike lasts a millisecond or more: a neighbour of its largest sample stands
                // well above the plateau too. At speed its pulse may be one sample, but the wheel
                // dropped into the flat just before: a dip below the plateau, a local minimum,
                // within a few samples before it. A lone sample is a spike (interference), not a
                // flat.
                let struck = |i: usize, excess: f64| {
                    let neighbour = [i.checked_sub(1), Some(i + 1)]
                        .into_iter()
                        .flatten()
                        .filter_map(y)
                        .fold(f64::NEG_INFINITY, f64::max);
                    let unloading = (i.saturating_sub(UNLOADING_SAMPLES).max(1)..i)
                        .filter_map(|n| {
                            let (before, at, after) = (y(n - 1)?, y(n)?, y(n + 1)?);
                            (before > at && at <= after).then_some(-at)
                        })
                        .fold(f64::NEG_INFINITY, f64::max);
                    neighbour >= SPIKE_NEIGHBOUR * excess || unloading >= SPIKE_NEIGHBOUR * excess
                };
                // A peak of the record: no neighbour above it. Past the window's largest sample
                // (which may be a flank, its strike beyond the window's edge), only a peak may
                // be a strike: a sample beside a larger one that was refused is that one's flank.
                let peak_at = |i: usize| {
                    let at = y(i);
                    [i.checked_sub(1), Some(i + 1)]
                        .into_iter()
                        .flatten()
                        .all(|n| y(n).is_none_or(|v| Some(v) <= at))
                };
                // The window's largest peak that is a strike's, above the impact thresholds: a
                // spike above it is passed over.
                let mut order: Vec<usize> = (0..w.len()).collect();
                order.sort_by(|&a, &b| (s * w[b]).total_cmp(&(s * w[a])));
                let Some((k, _)) = order
                    .into_iter()
                    .map(|k| (k, s * w[k] - s * plateau))
                    .take_while(|&(_, e)| {
                        e > IMPACT_FRACTION * level && e > IMPACT_NOISE_SIGMAS * sigma[p]
                    })
                    .enumerate()
                    .find(|&(rank, (k, e))| (rank == 0 || peak_at(i0 + k)) && struck(i0 + k, e))
                    .map(|(_, c)| c)
                else {
                    continue;
                };
                let (i, top) = (i0 + k, s * w[k]);
                contaminated.push(p);
                // The peak between the samples: a parabola through the largest and its
                // neighbours (in the whole record, so the window's edge does not cut it).
                let refined = match (i.checked_sub(1), pair.load_n.get(i + 1)) {
                    (Some(a), Some(&b)) => vertex(s * pair.load_n[a], top, s * b),
                    _ => top,
                };
                let peak = level + (refined - s * plateau);
                // What the pair reads and the contact force's peak differ by (the rail's inertia
                // between the sections, the pulse between samples, a flank read for a peak): the
                // range of their ratio over the engine's strikes at this speed (the table's
                // reading bands), widened by 3 σ.
                let flank = k == 0 || k + 1 == w.len();
                let (lo, hi) = FlatTable::stored().reading_ratio(v_j, flank);
                let noise = 3.0 * sigma[p];
                if impact.is_none_or(|i| peak > i.peak_n) {
                    impact = Some(SeenImpact {
                        pair: p,
                        peak_n: peak,
                        min_n: lo * peak - noise,
                        max_n: hi * peak + noise,
                        time_s: signals.t0_s + i as f64 / rate,
                        flank,
                    });
                }
            }
            AxleDetection {
                impact,
                contaminated,
                tread_covered,
                level_n: level,
            }
        })
        .collect()
}

/// The top of the parabola through three equally spaced samples when the middle one is a peak
/// (no neighbour above it: its vertex lies within half a sample of it); else the middle sample.
/// A flank's parabola may open anywhere: a strike read beside its peak at a window's edge once
/// reached 38 MN through it.
fn vertex(y0: f64, y1: f64, y2: f64) -> f64 {
    let den = y0 - 2.0 * y1 + y2;
    if den < 0.0 && y1 >= y0 && y1 >= y2 {
        y1 - 0.125 * (y2 - y0).powi(2) / den
    } else {
        y1
    }
}

/// What a detection was read from: a lumped site's axle (both wheels on one pair) or a two-rail
/// site's wheel (its own rail's pair).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Contact {
    Axle,
    Wheel,
}

/// The `impact` object of an axle: its detection judged with the table (its length from the peak
/// at the axle's speed, static load and unsprung mass) and the limits (a lumped site's wheel force
/// is the axle's peak less half its static load).
pub fn judge(
    d: &AxleDetection,
    speed_mps: f64,
    static_load_n: f64,
    unsprung_mass_kg: f64,
    limits: &ImpactLimits,
) -> ImpactEstimate {
    judged(
        d,
        Contact::Axle,
        speed_mps,
        static_load_n,
        unsprung_mass_kg,
        limits,
    )
}

/// The `impact` object of a two-rail site's wheel: its detection (from its own rail's pairs)
/// judged with the limits on the wheel's own peak, and with the table, which holds a wheelset's
/// strikes (both wheels striking, docs/model.md §12 "The table"), at the wheel's peak and static
/// load both doubled, a wheelset's whose two wheels were this one (its unsprung mass the
/// wheelset's, `unsprung_mass_kg`).
pub fn judge_wheel(
    d: &AxleDetection,
    speed_mps: f64,
    wheel_load_n: f64,
    unsprung_mass_kg: f64,
    limits: &ImpactLimits,
) -> ImpactEstimate {
    judged(
        d,
        Contact::Wheel,
        speed_mps,
        wheel_load_n,
        unsprung_mass_kg,
        limits,
    )
}

/// [`judge`] and [`judge_wheel`]'s one judgement.
fn judged(
    d: &AxleDetection,
    contact: Contact,
    speed_mps: f64,
    static_load_n: f64,
    unsprung_mass_kg: f64,
    limits: &ImpactLimits,
) -> ImpactEstimate {
    let Some(i) = d.impact else {
        return ImpactEstimate::unseen(d.tread_covered);
    };
    // The table's wheelset, and the wheel force the limits judge.
    let (to_wheelset, wheel_force_n) = match contact {
        Contact::Axle => (1.0, i.peak_n - 0.5 * static_load_n),
        Contact::Wheel => (2.0, i.peak_n),
    };
    let static_load_n = to_wheelset * static_load_n;
    let table = FlatTable::stored();
    let length_m = table.length(
        FlatShape::Rounded,
        to_wheelset * i.peak_n,
        speed_mps,
        static_load_n,
        unsprung_mass_kg,
    );
    let ranges: Vec<(f64, f64)> = SHAPES
        .iter()
        .filter_map(|&s| {
            table.length_range(
                s,
                (to_wheelset * i.min_n, to_wheelset * i.max_n),
                speed_mps,
                static_load_n,
                unsprung_mass_kg,
            )
        })
        .collect();
    let length_min_m = ranges.iter().map(|r| r.0).reduce(f64::min);
    let length_max_m = ranges.iter().map(|r| r.1).reduce(f64::max);
    ImpactEstimate {
        seen: true,
        peak_n: Some(i.peak_n),
        peak_min_n: Some(i.min_n),
        peak_max_n: Some(i.max_n),
        length_m,
        length_min_m,
        length_max_m,
        tread_covered: d.tread_covered,
        alarm: limits.alarm(wheel_force_n),
    }
}

/// The worse of a two-rail axle's two wheels' impacts, the axle's (docs/model.md §12): a seen one
/// before an unseen one, then the higher alarm, then the higher peak (a wheel force); of two
/// unseen, the one with less of its tread covered (what is known of the wheelset holds for both).
pub fn worse(a: &ImpactEstimate, b: &ImpactEstimate) -> ImpactEstimate {
    let rank = |i: &ImpactEstimate| (i.seen, i.alarm, i.peak_n.unwrap_or(0.0), -i.tread_covered);
    let (ra, rb) = (rank(a), rank(b));
    let a_first = (ra.0, ra.1)
        .cmp(&(rb.0, rb.1))
        .then(ra.2.total_cmp(&rb.2))
        .then(ra.3.total_cmp(&rb.3))
        .is_ge();
    if a_first { a.clone() } else { b.clone() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::read_signals;
    use crate::simulation::{SimulationSpec, simulate};
    use railwim_model::discrete::{ContactLaw, EngineChoice, Support};
    use railwim_model::flat::FlatInput;
    use railwim_model::site::SiteInput;
    use railwim_model::track::TrackInput;
    use railwim_model::unevenness::ProfileInput;
    use railwim_model::vehicle::Vehicle;

    const SPEED: f64 = 30.0;
    const LOAD: f64 = 160_000.0;
    const MASS: f64 = 1500.0;

    fn spec(flats: Vec<FlatInput>) -> SimulationSpec {
        SimulationSpec {
            flats,
            engine: EngineChoice {
                support: Support::Discrete,
                contact: Some(ContactLaw::Hertz),
            },
            vehicle: Vehicle::moving_mass(MASS, LOAD).expect("a moving mass"),
            axle_loads_n: None,
            wheel_loads_n: None,
            speed_mps: SPEED,
            profile: ProfileInput::Synthetic {
                track_class: 7,
                seed: 2,
            },
            site: SiteInput::default(),
            track: TrackInput::default(),
            sample_rate_hz: 5000.0,
            noise_n: 100.0,
            noise_seed: 3,
        }
    }

    /// A 40 mm rounded flat on the test's wheelset whose strike peaks at the centre of `pair` of
    /// `clean` (the flat-free passage): the peak's offset past the flat's centre from the engine's
    /// strikes of the same wheelset.
    fn flat_at(clean: &crate::railway::Signals, pair: usize) -> FlatInput {
        let c = std::f64::consts::TAU * DEFAULT_WHEEL_RADIUS_M;
        let strikes =
            super::super::table::strikes(FlatShape::Rounded, 0.04, SPEED, LOAD, MASS).unwrap();
        let delta = strikes.iter().map(|s| s.1).sum::<f64>() / strikes.len() as f64;
        let x = clean.pairs[pair].x_m;
        let ahead = (x - delta - SPEED * clean.t0_s).rem_euclid(c);
        FlatInput {
            axle: 0,
            wheel: None,
            length_m: 0.04,
            angle_rad: Some(ahead / DEFAULT_WHEEL_RADIUS_M),
            shape: None,
        }
    }

    /// The flat-free passage, the passage with [`flat_at`]'s flat at pair 2, and its strike there.
    fn struck_at_pair_2() -> (
        crate::simulation::Passage,
        crate::simulation::Passage,
        railwim_model::flat::Impact,
    ) {
        let clean = simulate(&spec(Vec::new())).unwrap();
        let p = simulate(&spec(vec![flat_at(&clean.signals, 2)])).unwrap();
        let x2 = clean.signals.pairs[2].x_m;
        let truth = p.flats.as_ref().unwrap()[0]
            .impacts
            .iter()
            .find(|i| (i.x_m - x2).abs() < 0.05)
            .copied()
            .expect("a strike at pair 2");
        (clean, p, truth)
    }

    #[test]
    fn a_peak_is_refined_by_its_parabola_and_a_flank_is_not() {
        // Samples of 10 − (t − 0.3)² at t = −1, 0, 1: the vertex, 10, at t = 0.3.
        let y = |t: f64| 10.0 - (t - 0.3) * (t - 0.3);
        assert!((vertex(y(-1.0), y(0.0), y(1.0)) - 10.0).abs() < 1e-12);
        // Beside the peak (t = 2, 3, 4 of 10 − (t − 4.9)², rising): the middle sample itself.
        let z = |t: f64| 10.0 - (t - 4.9) * (t - 4.9);
        assert_eq!(vertex(z(2.0), z(3.0), z(4.0)), z(3.0));
        // A nearly straight rise, whose parabola would open far away.
        assert_eq!(vertex(1.0, 2.0, 3.0 - 1e-9), 2.0);
    }

    #[test]
    fn the_tread_covered_is_the_seen_windows_modulo_a_circumference() {
        // The default site: six pairs 0.6 m apart, gap 0.25 m: windows of 0.2 m; only the first
        // and the last pair (3.0 m apart, 0.11 m more than 2πR) overlap modulo 2πR.
        let c = std::f64::consts::TAU * DEFAULT_WHEEL_RADIUS_M;
        let pairs: Vec<(f64, f64)> = (0..6).map(|k| (25.3 + 0.6 * k as f64, 0.25)).collect();
        let hand = (6.0 * 0.2 - (0.2 - (3.0 - c))) / c;
        let got = covered_fraction(&seen_windows(pairs.iter().copied()), c);
        assert!((got - hand).abs() < 1e-12, "{got} against {hand}");
        assert!((covered_fraction(&[(0.0, 0.5), (0.2, 0.7)], 1.0) - 0.7).abs() < 1e-12);
        assert!((covered_fraction(&[(0.9, 1.2)], 1.0) - 0.3).abs() < 1e-12);
        assert_eq!(covered_fraction(&[], 1.0), 0.0);
    }

    #[test]
    fn a_strike_in_a_gap_is_seen_and_its_peak_estimated_within_its_interval() {
        // A flat-free passage: nothing seen, and where the record starts.
        let clean = simulate(&spec(Vec::new())).unwrap();
        let r = read_signals(&clean.signals).unwrap();
        let d = detect(&clean.signals, &r);
        assert!(
            d[0].impact.is_none() && d[0].contaminated.is_empty(),
            "{d:?}"
        );
        let c = std::f64::consts::TAU * DEFAULT_WHEEL_RADIUS_M;
        let hand = (6.0 * 0.2 - (0.2 - (3.0 - c))) / c;
        assert!((d[0].tread_covered - hand).abs() < 1e-12);

        // A 40 mm rounded flat whose strike peaks at the centre of pair 2.
        let (_, p, truth) = struck_at_pair_2();
        let r = read_signals(&p.signals).unwrap();
        let d = detect(&p.signals, &r);
        let seen = d[0].impact.expect("seen");
        eprintln!(
            "true {:.0} N at {:.3} m; seen {:.0} N [{:.0}, {:.0}] at pair {}",
            truth.peak_n, truth.x_m, seen.peak_n, seen.min_n, seen.max_n, seen.pair
        );
        assert_eq!(seen.pair, 2);
        assert!(d[0].contaminated.contains(&2));
        assert!(
            seen.min_n <= truth.peak_n && truth.peak_n <= seen.max_n,
            "{seen:?}"
        );
        let judged = judge(&d[0], SPEED, LOAD, MASS, &ImpactLimits::default());
        eprintln!("{judged:?}");
        assert!(judged.seen);
        let (lo, hi) = (judged.length_min_m.unwrap(), judged.length_max_m.unwrap());
        assert!(lo <= 0.04 && 0.04 <= hi, "{judged:?}");
        let wheel = seen.peak_n - 0.5 * LOAD;
        assert_eq!(judged.alarm, ImpactLimits::default().alarm(wheel));

        // Weighed: the impact's reading left out, the static load still inside its interval;
        // the flat-free passage raises no alarm.
        let cal = crate::calibration::calibrate(
            &crate::calibration::CalibrationSpec {
                vehicle: Vehicle::moving_mass(MASS, LOAD).unwrap(),
                axle_loads_n: None,
                track_class: railwim_model::unevenness::TrackClass::parse("track_class", 7)
                    .unwrap(),
                speed_mps: SPEED,
                profiles: 8,
                seed: 1,
                method: crate::calibration::CalibrationMethod::Vehicle,
                site: SiteInput::default(),
                track: TrackInput::default(),
                engine: spec(Vec::new()).engine,
            },
            &crate::no_progress,
        )
        .unwrap();
        let weigh = |signals: &crate::railway::Signals| {
            crate::estimate::estimate(
                &cal,
                &crate::estimate::PassageInput::Raw(crate::estimate::RawPassage {
                    signals: signals.clone(),
                    unsprung_mass_kg: None,
                }),
                crate::estimate::EstimateOptions::default(),
            )
            .unwrap()
        };
        let excluded = |e: &crate::estimate::Estimate| {
            e.warnings
                .iter()
                .any(|w| w.code == railwim_model::warning::WarningCode::ImpactReadingsExcluded)
        };
        let flat = weigh(&p.signals);
        let a = &flat.axles[0];
        eprintln!("{a:?}");
        let impact = a.impact.as_ref().unwrap();
        assert!(impact.seen && excluded(&flat));
        assert!(
            impact.peak_min_n.unwrap() <= truth.peak_n
                && truth.peak_n <= impact.peak_max_n.unwrap()
        );
        assert_eq!(a.readings, 5);
        assert!(a.min_n <= LOAD && LOAD <= a.max_n, "{a:?}");
        let clean = weigh(&clean.signals);
        let a = &clean.axles[0];
        let impact = a.impact.as_ref().unwrap();
        assert!(!impact.seen && impact.alarm == ImpactAlarm::None && !excluded(&clean));
        assert!((impact.tread_covered - hand).abs() < 1e-12);
        assert_eq!(a.readings, 6);
    }

    #[test]
    fn a_flat_is_seen_through_a_loggers_artefacts_and_a_spike_never_is() {
        use crate::logger::{CsvUnit, parse_logger_csv, write_logger_csv_in};
        use crate::records::LoggerArtefacts;
        let (clean, p, truth) = struck_at_pair_2();
        let seen = |signals: &crate::railway::Signals| {
            detect(signals, &read_signals(signals).unwrap())[0].impact
        };
        let plain = seen(&p.signals).expect("seen in the engine's record");
        let artefacts = |v: serde_json::Value| -> LoggerArtefacts {
            serde_json::from_value(v).expect("artefacts")
        };
        let site = railwim_model::site::Site::from_input(&SiteInput::default()).unwrap();

        // A logger's record in kN: bridge offsets, drift over the train, mains hum, the
        // converter's quantum, the struck pair wired the wrong way round, three 300 kN spikes per
        // pair. The same pair sees the strike; its peak moves by the hum and the quantum only
        // (the offsets and the drift are the plateau's too), and its interval holds the truth.
        let mut field = p.signals.clone();
        artefacts(
            serde_json::json!({"offset_n": 8000.0, "drift_n": 5000.0, "hum_n": 1000.0,
            "quantum_n": 50.0, "flip_pairs": [2], "spikes": 3, "seed": 9}),
        )
        .apply(&mut field, 3)
        .unwrap();
        let read = parse_logger_csv(&write_logger_csv_in(&field, CsvUnit::Kilonewton), &site)
            .expect("the record in kN");
        let got = seen(&read).expect("seen through the artefacts");
        eprintln!("plain {plain:?}\nfield {got:?}\ntrue {:.0} N", truth.peak_n);
        assert_eq!(got.pair, 2);
        assert!(
            (got.peak_n - plain.peak_n).abs() < 2.0 * 1000.0 + 50.0,
            "{got:?}"
        );
        assert!(
            got.min_n <= truth.peak_n && truth.peak_n <= got.max_n,
            "{got:?}"
        );

        // The amplifier's anti-alias low-pass takes off the top of a millisecond's strike (at
        // 30 m/s: 1 % at 2 kHz, 9 % at 1 kHz, 37 % at 500 Hz; at 250 Hz it is not seen): the
        // peak read falls, and its interval, wide above, still holds the strike's.
        let mut last = plain.peak_n;
        for fc in [2000.0, 1000.0, 500.0] {
            let mut f = p.signals.clone();
            artefacts(serde_json::json!({"lowpass_hz": fc}))
                .apply(&mut f, 3)
                .unwrap();
            let got = seen(&f).expect("seen through a low-pass");
            assert_eq!(got.pair, 2);
            assert!(got.peak_n < last, "{fc} Hz: {got:?}");
            assert!(
                got.min_n <= truth.peak_n && truth.peak_n <= got.max_n,
                "{fc} Hz: {got:?}"
            );
            last = got.peak_n;
        }
        // A spike in the struck pair's window, 1.6 ms after the strike and above it: passed
        // over, the strike still read.
        let mut spiked = p.signals.clone();
        let s2 = &mut spiked.pairs[2].load_n;
        let i = (0..s2.len()).fold(0, |a, k| if s2[k] > s2[a] { k } else { a });
        s2[i + 8] = 300_000.0;
        let got = seen(&spiked).expect("seen beside a spike");
        assert_eq!(got.pair, 2);
        assert!(
            (got.peak_n - plain.peak_n).abs() < 1000.0,
            "{got:?} against {plain:?}"
        );

        // A spike on a shoulder at the centre of pair 2's window in the flat-free passage: the
        // spike is refused, and the shoulder beside it (above the impact's 20 % of the level,
        // under 30 % of the spike) is the spike's flank, not a strike.
        let mut shoulder = clean.signals.clone();
        let r = read_signals(&shoulder).unwrap();
        let xs: Vec<f64> = shoulder.pairs.iter().map(|q| q.x_m).collect();
        let centre = 0.5 * (xs[0] + xs[xs.len() - 1]);
        let t2 = r.crossing_times_s[0] + (xs[2] - centre) / r.axle_speeds_mps[0];
        let k = ((t2 - shoulder.t0_s) * shoulder.sample_rate_hz).round() as usize;
        shoulder.pairs[2].load_n[k] += 0.25 * LOAD;
        shoulder.pairs[2].load_n[k + 1] += 1.0 * LOAD;
        assert_eq!(seen(&shoulder), None);

        // The flat-free passage with twenty spikes per pair, of 300 kN and of 60 kN (above the
        // impact's 20 % of the axle's level): never an impact.
        for spike_n in [300_000.0, 60_000.0] {
            let mut s = clean.signals.clone();
            artefacts(serde_json::json!({"spikes": 20, "spike_n": spike_n, "seed": 4}))
                .apply(&mut s, 3)
                .unwrap();
            assert_eq!(seen(&s), None, "{spike_n} N spikes");
        }
    }
}
