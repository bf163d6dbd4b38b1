//! Identification of a train's vehicles by their axle spacings (docs/model.md §8
//! "Identification", docs/signals.md "Identification"), and a train's phase 1 from raw signals.

use super::estimate::AXLE_SPACING_TOLERANCE_M;
use super::signals::read_signals;
use super::train::{Identification, RecordEdges, TrainAxles, VehicleGroup};
use crate::railway::Signals;
use railwim_model::InvalidInput;
use railwim_model::vehicle::VehicleDef;
use railwim_model::warning::{Warning, WarningCode};

/// A vehicle type a group of axles may be: its name and its axle positions (leading 0, negative
/// behind, as `VehicleDef::axle_positions`).
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub name: String,
    pub axle_positions_m: Vec<f64>,
}

impl Candidate {
    /// The candidate of a vehicle definition (a preset or a catalogue entry).
    pub fn from_vehicle(def: &VehicleDef) -> Self {
        Self {
            name: def.name.clone(),
            axle_positions_m: def.axle_positions(),
        }
    }
}

/// The shortest distance from a vehicle's last axle to the next vehicle's first axle: the
/// train's own rule (a shorter spacing is one inside a vehicle).
pub use railwim_model::train::MIN_VEHICLE_GAP_M;

/// The most axles a candidate may have (as a vehicle definition).
pub const MAX_CANDIDATE_AXLES: usize = 32;

/// Checks candidates: a name, 1 to [`MAX_CANDIDATE_AXLES`] finite positions, the first 0 and
/// strictly decreasing. Errors name `candidates[i]…`.
pub fn check_candidates(candidates: &[Candidate]) -> Result<(), InvalidInput> {
    for (i, c) in candidates.iter().enumerate() {
        if c.name.trim().is_empty() {
            return Err(InvalidInput::new(
                format!("candidates[{i}].name"),
                "must not be empty",
            ));
        }
        let field = format!("candidates[{i}].axle_positions_m");
        let p = &c.axle_positions_m;
        if p.is_empty() || p.len() > MAX_CANDIDATE_AXLES {
            return Err(InvalidInput::new(
                field,
                format!("must list 1 to {MAX_CANDIDATE_AXLES} axles"),
            ));
        }
        if p.iter().any(|x| !x.is_finite()) || p[0] != 0.0 {
            return Err(InvalidInput::new(
                field,
                "must be finite numbers, the leading axle at 0",
            ));
        }
        if p.windows(2).any(|w| w[1] >= w[0]) {
            return Err(InvalidInput::new(
                field,
                "must decrease strictly (negative behind the leading axle)",
            ));
        }
    }
    Ok(())
}

/// One way a candidate can run: its spacings in running order.
struct Pattern<'a> {
    name: &'a str,
    spacings: Vec<f64>,
}

fn patterns(candidates: &[Candidate]) -> Vec<Pattern<'_>> {
    let mut out = Vec::new();
    for c in candidates {
        let p = &c.axle_positions_m;
        // One axle has no spacing to be identified by; an invalid list cannot match.
        if p.len() < 2 || p.iter().any(|x| !x.is_finite()) || p.windows(2).any(|w| w[1] >= w[0]) {
            continue;
        }
        let forward: Vec<f64> = p.windows(2).map(|w| w[0] - w[1]).collect();
        let backward: Vec<f64> = forward.iter().rev().copied().collect();
        let symmetric = forward == backward;
        out.push(Pattern {
            name: &c.name,
            spacings: forward,
        });
        if !symmetric {
            // The same vehicle running its other end first.
            out.push(Pattern {
                name: &c.name,
                spacings: backward,
            });
        }
    }
    out
}

#[derive(Clone)]
enum Step {
    Matched(Vec<String>),
    Unmatched,
}

/// Splits a train's axles (positions in running order, leading 0, negative behind) into
/// vehicles by their spacings (docs/signals.md "Identification"): dynamic programming over the
/// axle sequence that maximises the axles matched by a candidate (either orientation, every
/// spacing within [`AXLE_SPACING_TOLERANCE_M`], at least [`MIN_VEHICLE_GAP_M`] to the
/// neighbouring axles), and among those the fewest groups. A run of axles that matches nothing is
/// one unidentified group; a group several candidates match is ambiguous and lists them all.
/// Candidates with one axle (nothing to match) or invalid positions are not used.
pub fn identify(axle_positions_m: &[f64], candidates: &[Candidate]) -> Vec<VehicleGroup> {
    let n = axle_positions_m.len();
    if n == 0 {
        return Vec::new();
    }
    let d: Vec<f64> = axle_positions_m.windows(2).map(|w| w[0] - w[1]).collect();
    let pats = patterns(candidates);
    // best[i]: (matched axles, groups) over axles 0..i; back[i]: where it came from.
    let mut best: Vec<Option<(usize, usize)>> = vec![None; n + 1];
    let mut back: Vec<Option<(usize, Step)>> = vec![None; n + 1];
    best[0] = Some((0, 0));
    let better = |new: (usize, usize), old: Option<(usize, usize)>| match old {
        None => true,
        Some(o) => new.0 > o.0 || (new.0 == o.0 && new.1 < o.1),
    };
    for i in 0..n {
        let Some((m, g)) = best[i] else { continue };
        // Matched groups starting at i, by axle count: the names of every pattern that fits.
        let gap_before = i == 0 || d[i - 1] >= MIN_VEHICLE_GAP_M;
        let mut by_len: Vec<(usize, Vec<String>)> = Vec::new();
        if gap_before {
            for pat in &pats {
                let k = pat.spacings.len() + 1;
                if i + k > n {
                    continue;
                }
                let fits = pat
                    .spacings
                    .iter()
                    .zip(&d[i..i + k - 1])
                    .all(|(want, got)| (got - want).abs() <= AXLE_SPACING_TOLERANCE_M);
                let gap_after = i + k == n || d[i + k - 1] >= MIN_VEHICLE_GAP_M;
                if fits && gap_after {
                    match by_len.iter_mut().find(|(len, _)| *len == k) {
                        Some((_, names)) => {
                            if !names.iter().any(|x| x == pat.name) {
                                names.push(pat.name.to_string());
                            }
                        }
                        None => by_len.push((k, vec![pat.name.to_string()])),
                    }
                }
            }
        }
        for (k, names) in by_len {
            if better((m + k, g + 1), best[i + k]) {
                best[i + k] = Some((m + k, g + 1));
                back[i + k] = Some((i, Step::Matched(names)));
            }
        }
        for j in i + 1..=n {
            if better((m, g + 1), best[j]) {
                best[j] = Some((m, g + 1));
                back[j] = Some((i, Step::Unmatched));
            }
        }
    }
    let mut groups = Vec::new();
    let mut j = n;
    while j > 0 {
        let Some((i, step)) = back[j].clone() else {
            break;
        };
        let (identification, candidates) = match step {
            Step::Matched(names) if names.len() == 1 => (Identification::Identified, names),
            Step::Matched(names) => (Identification::Ambiguous, names),
            Step::Unmatched => (Identification::Unidentified, Vec::new()),
        };
        groups.push(VehicleGroup {
            first_axle: i,
            axle_count: j - i,
            identification,
            candidates,
        });
        j = i;
    }
    groups.reverse();
    groups
}

/// A train's phase 1 from raw signals: [`read_signals`] then [`identify`] (docs/signals.md).
/// The readings are those of the used pairs (of a two-rail record, the sums where both rails'
/// pairs read, and each rail's in `rails`); the unsprung masses are left to the caller (they
/// come from the identified vehicles or the passage).
///
/// `quiet_m` is the travel of quiet record that must lie beyond the train at each end for it to be
/// wholly inside ([`QUIET_M`] by default): a vehicle nearer an end that does not fit a candidate
/// whole is taken as cut by the record.
pub fn read_train(
    signals: &Signals,
    candidates: &[Candidate],
    quiet_m: f64,
) -> Result<TrainAxles, InvalidInput> {
    check_candidates(candidates)?;
    let r = read_signals(signals)?;
    let vehicles = identify(&r.axle_positions_m, candidates);
    let screened = crate::estimate::passage::screen_impacts(signals, &r);
    let excluded = screened.warning;
    let (readings_n, rails) = (screened.readings, screened.rails);
    let margins_m = record_margins(signals, &r.crossing_times_s, &r.axle_speeds_mps);
    let cut = [0, 1].map(|end| {
        let g = if end == 0 {
            vehicles.first()
        } else {
            vehicles.last()
        };
        margins_m[end] < quiet_m
            && g.is_some_and(|g| is_cut(&r.axle_positions_m, g, end == 0, candidates))
    });
    let mut warnings = r.warnings;
    warnings.extend(excluded);
    for c in candidates.iter().filter(|c| c.axle_positions_m.len() < 2) {
        warnings.push(Warning::new(
            WarningCode::CandidateOneAxle,
            format!(
                "candidate {} has one axle: it has no spacing to be identified by and was not matched",
                c.name
            ),
        ));
    }
    let nv = vehicles.len();
    for (pos, g) in vehicles.iter().enumerate() {
        let last = g.first_axle + g.axle_count - 1;
        // A cut vehicle is said so by the weighing, not as unidentified.
        if (pos == 0 && cut[0]) || (pos + 1 == nv && cut[1]) {
            continue;
        }
        match g.identification {
            Identification::Unidentified => warnings.push(
                Warning::new(
                    WarningCode::Unidentified,
                    "its axles match no candidate's spacings: one unidentified vehicle",
                )
                .vehicles([pos])
                .axles(g.first_axle..=last),
            ),
            Identification::Ambiguous => warnings.push(
                Warning::new(
                    WarningCode::Ambiguous,
                    format!(
                        "its axles match several candidates ({}): which one cannot be told from the spacings",
                        g.candidates.join(", ")
                    ),
                )
                .vehicles([pos])
                .axles(g.first_axle..=last),
            ),
            Identification::Given | Identification::Identified => {}
        }
    }
    Ok(TrainAxles {
        direction: r.direction,
        speeds_mps: r.axle_speeds_mps,
        readings_n,
        rails,
        axle_positions_m: Some(r.axle_positions_m),
        unsprung_mass_kg: None,
        noise_from_signals: Some(r.reading_noise_n),
        rail_noise_from_signals: r.rail_reading_noise_n,
        vehicles,
        warnings,
        record: Some(RecordEdges {
            margins_m,
            cut,
            quiet_m,
        }),
        impacts: screened.impacts,
        wheel_impacts: screened.wheel_impacts,
    })
}

/// The travel (m) from the record's first sample to its first pulse (the leading axle at the
/// first pair it meets) and from its last pulse (the last axle at the last pair) to its last
/// sample, each at that axle's fitted speed: the site centre's crossing times less (plus) half
/// the site's length and half a gap.
fn record_margins(signals: &Signals, crossing_times_s: &[f64], speeds_mps: &[f64]) -> [f64; 2] {
    let xs = signals.pairs.iter().map(|p| p.x_m);
    let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let gap = signals.pairs.iter().map(|p| p.gap_m).fold(0.0, f64::max);
    let half = 0.5 * (hi - lo).max(0.0) + 0.5 * gap;
    let samples = signals
        .pairs
        .iter()
        .map(|p| p.load_n.len())
        .min()
        .unwrap_or(0);
    let t_end = signals.t0_s + samples.saturating_sub(1) as f64 / signals.sample_rate_hz;
    let (Some(&t_first), Some(&t_last), Some(&v_first), Some(&v_last)) = (
        crossing_times_s.first(),
        crossing_times_s.last(),
        speeds_mps.first(),
        speeds_mps.last(),
    ) else {
        return [0.0, 0.0];
    };
    let start = v_first * (t_first - signals.t0_s) - half;
    let end = v_last * (t_end - t_last) - half;
    [start.max(0.0), end.max(0.0)]
}

/// Whether a group at the record's start (`at_start`) or end is a vehicle the record cuts
/// (docs/signals.md "Incomplete trains"): it matches no whole candidate (unidentified), and it
/// is one axle, or its spacings are the last (at the start) or first (at the end) spacings of a
/// candidate with more axles, in either orientation, within [`AXLE_SPACING_TOLERANCE_M`]. Whether
/// the record's edge is near is the caller's.
fn is_cut(positions_m: &[f64], g: &VehicleGroup, at_start: bool, candidates: &[Candidate]) -> bool {
    if g.identification != Identification::Unidentified {
        return false;
    }
    if g.axle_count == 1 {
        return true;
    }
    let Some(p) = positions_m.get(g.first_axle..g.first_axle + g.axle_count) else {
        return false;
    };
    let d: Vec<f64> = p.windows(2).map(|w| w[0] - w[1]).collect();
    patterns(candidates).iter().any(|pat| {
        let s = &pat.spacings;
        if s.len() <= d.len() {
            return false;
        }
        let part = if at_start {
            &s[s.len() - d.len()..]
        } else {
            &s[..d.len()]
        };
        part.iter()
            .zip(&d)
            .all(|(want, got)| (got - want).abs() <= AXLE_SPACING_TOLERANCE_M)
    })
}
