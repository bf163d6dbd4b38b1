//! The wheel-flat detection study (docs/validation.md "Wheel flats"): passages of one wheelset
//! with a flat over the default site on sleepers, the flat's angle spread over the tread, each
//! read from its signals and judged against the engine's true strikes; and flat-free passages for
//! false alarms. `cargo run --release --example flat_study` runs it by hand.

use rayon::prelude::*;

use railwim_model::InvalidInput;
use railwim_model::discrete::{ContactLaw, EngineChoice, Support};
use railwim_model::flat::{FlatInput, FlatShape};
use railwim_model::site::SiteInput;
use railwim_model::track::TrackInput;
use railwim_model::unevenness::ProfileInput;
use railwim_model::vehicle::Vehicle;

use crate::flats::detect::{ImpactLimits, detect, judge, seen_windows};
use crate::signals::read_signals;
use crate::simulation::{SimulationSpec, simulate};

/// The wheelset of the study: 1500 kg unsprung, 160 kN static.
pub const STUDY_MASS_KG: f64 = 1500.0;
pub const STUDY_LOAD_N: f64 = 160_000.0;

/// One case's passages summed up.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatRow {
    pub shape: FlatShape,
    pub length_m: f64,
    pub speed_mps: f64,
    pub passages: usize,
    /// Passages whose strike's peak landed in a pair's seen window, and of those the seen ones.
    pub landed: usize,
    pub seen_landed: usize,
    /// Passages seen although no strike landed in a window (the neighbours' disturbance).
    pub seen_elsewhere: usize,
    /// Over the seen landed passages: the largest |estimated − true| / true peak, and how many
    /// peak intervals held the true peak.
    pub worst_peak_error: f64,
    pub peak_covered: usize,
    /// Over the same: the largest |estimated − true| length (m) and how many length intervals held
    /// the true length.
    pub worst_length_error_m: f64,
    pub length_covered: usize,
}

fn spec(
    class: u8,
    seed: u64,
    speed_mps: f64,
    flats: Vec<FlatInput>,
) -> Result<SimulationSpec, InvalidInput> {
    Ok(SimulationSpec {
        flats,
        engine: EngineChoice {
            support: Support::Discrete,
            contact: Some(ContactLaw::Hertz),
        },
        vehicle: Vehicle::moving_mass(STUDY_MASS_KG, STUDY_LOAD_N)?,
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps,
        profile: ProfileInput::Synthetic {
            track_class: class,
            seed,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 100.0,
        noise_seed: seed,
    })
}

/// One case: `angles` passages of a flat of `length_m` and `shape` at `speed_mps`, its angle at
/// the record's start k/angles of a turn (class 7 rail).
pub fn flat_case(
    shape: FlatShape,
    length_m: f64,
    speed_mps: f64,
    angles: usize,
) -> Result<FlatRow, InvalidInput> {
    let runs: Vec<_> = (0..angles)
        .into_par_iter()
        .map(|k| {
            let flat = FlatInput {
                axle: 0,
                wheel: None,
                length_m,
                angle_rad: Some(std::f64::consts::TAU * k as f64 / angles as f64),
                shape: Some(shape),
            };
            let p = simulate(&spec(7, k as u64, speed_mps, vec![flat])?)?;
            let r = read_signals(&p.signals)?;
            let d = detect(&p.signals, &r);
            let windows = seen_windows(p.signals.pairs.iter().map(|q| (q.x_m, q.gap_m)));
            let truth = p
                .flats
                .as_ref()
                .and_then(|f| f.first())
                .map(|f| {
                    f.impacts
                        .iter()
                        .filter(|i| windows.iter().any(|&(lo, hi)| i.x_m >= lo && i.x_m <= hi))
                        .map(|i| i.peak_n)
                        .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))))
                })
                .unwrap_or(None);
            let judged = judge(
                &d[0],
                speed_mps,
                STUDY_LOAD_N,
                STUDY_MASS_KG,
                &ImpactLimits::default(),
            );
            Ok::<_, InvalidInput>((truth, judged))
        })
        .collect::<Result<_, _>>()?;
    let mut row = FlatRow {
        shape,
        length_m,
        speed_mps,
        passages: angles,
        landed: 0,
        seen_landed: 0,
        seen_elsewhere: 0,
        worst_peak_error: 0.0,
        peak_covered: 0,
        worst_length_error_m: 0.0,
        length_covered: 0,
    };
    for (truth, j) in runs {
        match truth {
            None => row.seen_elsewhere += usize::from(j.seen),
            Some(t) => {
                row.landed += 1;
                if !j.seen {
                    continue;
                }
                row.seen_landed += 1;
                let peak = j.peak_n.unwrap_or(0.0);
                row.worst_peak_error = row.worst_peak_error.max((peak - t).abs() / t);
                let (lo, hi) = (j.peak_min_n.unwrap_or(0.0), j.peak_max_n.unwrap_or(0.0));
                row.peak_covered += usize::from(lo <= t && t <= hi);
                if let Some(l) = j.length_m {
                    row.worst_length_error_m = row.worst_length_error_m.max((l - length_m).abs());
                }
                let (a, b) = (j.length_min_m.unwrap_or(0.0), j.length_max_m.unwrap_or(0.0));
                row.length_covered += usize::from(a <= length_m && length_m <= b);
            }
        }
    }
    Ok(row)
}

/// Flat-free passages of track classes `classes` at `speeds`, `seeds` each: how many raised an
/// impact (any alarm level) and how many an alarm.
pub fn false_alarms(
    classes: &[u8],
    speeds: &[f64],
    seeds: u64,
) -> Result<(usize, usize, usize), InvalidInput> {
    let cases: Vec<(u8, f64, u64)> = classes
        .iter()
        .flat_map(|&c| {
            speeds
                .iter()
                .flat_map(move |&v| (0..seeds).map(move |s| (c, v, s)))
        })
        .collect();
    let out: Vec<(bool, bool)> = cases
        .par_iter()
        .map(|&(class, v, seed)| {
            let p = simulate(&spec(class, 100 + seed, v, Vec::new())?)?;
            let r = read_signals(&p.signals)?;
            let d = detect(&p.signals, &r);
            let j = judge(
                &d[0],
                v,
                STUDY_LOAD_N,
                STUDY_MASS_KG,
                &ImpactLimits::default(),
            );
            Ok::<_, InvalidInput>((j.seen, j.alarm != crate::flats::detect::ImpactAlarm::None))
        })
        .collect::<Result<_, _>>()?;
    Ok((
        out.len(),
        out.iter().filter(|o| o.0).count(),
        out.iter().filter(|o| o.1).count(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CI-sized: four angles of a 40 mm flat at 20 m/s and a 60 mm one at 30 m/s, rounded and sharp; a
    /// 20 mm flat at 5 m/s; flat-free passages of classes 4 and 7.
    #[test]
    fn flats_that_land_in_a_gap_are_seen_and_flat_free_trains_raise_no_alarm() {
        for shape in [FlatShape::Rounded, FlatShape::Sharp] {
            for (l, v) in [(0.04, 20.0), (0.06, 30.0)] {
                let row = flat_case(shape, l, v, 4).unwrap();
                eprintln!("{row:?}");
                // Every strike that lands in a gap is seen; its peak within 25 % (the peak's
                // interval does not yet hold the truth everywhere: docs/validation.md "Wheel
                // flats").
                assert!(row.landed > 0, "{row:?}");
                assert_eq!(row.seen_landed, row.landed, "{row:?}");
                assert!(row.worst_peak_error < 0.25, "{row:?}");
            }
        }
        let small = flat_case(FlatShape::Rounded, 0.02, 5.0, 2).unwrap();
        eprintln!("{small:?}");
        let (n, seen, alarms) = false_alarms(&[4, 7], &[5.0, 40.0], 2).unwrap();
        eprintln!("flat-free: {n} passages, {seen} seen, {alarms} alarms");
        assert_eq!((seen, alarms), (0, 0));
    }
}
