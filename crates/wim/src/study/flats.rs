//! The wheel-flat detection study (docs/validation.md "Wheel flats"): passages of one wheelset
//! with a flat over the default site on sleepers, the flat's angle spread over the tread, each
//! read from its signals and judged against the engine's true strikes; flat-free passages and
//! trains for false alarms; and the engine's passages that the flat table's reading bands (the
//! peak's interval, docs/model.md §12) are measured on. `cargo run --release --example
//! flat_study` runs the study by hand.

use rayon::prelude::*;

use railwim_model::InvalidInput;
use railwim_model::discrete::{ContactLaw, EngineChoice, Support};
use railwim_model::flat::{FlatInput, FlatShape, Impact};
use railwim_model::site::SiteInput;
use railwim_model::track::TrackInput;
use railwim_model::unevenness::ProfileInput;
use railwim_model::vehicle::Vehicle;

use crate::calibration::{Calibration, CalibrationMethod, CalibrationSpec, calibrate};
use crate::estimate::{EstimateOptions, PassageInput, RawPassage, estimate};
use crate::flats::detect::{
    AxleDetection, ImpactAlarm, ImpactEstimate, ImpactLimits, detect, judge, seen_windows,
};
use crate::flats::table::{RatioRange, ReadingBand};
use crate::signals::read_signals;
use crate::simulation::{
    SimulationSpec, TrainDocument, TrainSpec, TrainVehicleInput, VehicleRef, simulate,
    simulate_train,
};
use railwim_model::train::Direction;
use railwim_model::unevenness::TrackClass;

/// The wheelset of the study: 1500 kg unsprung, 160 kN static.
pub const STUDY_MASS_KG: f64 = 1500.0;
pub const STUDY_LOAD_N: f64 = 160_000.0;

/// The wheelsets the reading bands are measured on (static load N, unsprung mass kg): the flat
/// table's four corners, so that the study's own wheelset is not among them and lies inside them.
pub const BAND_WHEELSETS: [(f64, f64); 4] = [
    (80_000.0, 1200.0),
    (80_000.0, 1800.0),
    (240_000.0, 1200.0),
    (240_000.0, 1800.0),
];
/// The flat lengths (m) the reading bands are measured on.
pub const BAND_LENGTHS_M: [f64; 5] = [0.02, 0.04, 0.06, 0.08, 0.1];

/// The offsets of a strike from the nearest pair's centre, in gaps, that the study's reach
/// counts are kept in: [0, 0.3), [0.3, 0.4), [0.4, 0.5), [0.5, 0.6), [0.6, 0.8), 0.8 and more.
pub const REACH_BANDS: [f64; 5] = [0.3, 0.4, 0.5, 0.6, 0.8];

/// One flat (shape, length m, angle at the record's first sample, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudyFlat {
    pub shape: FlatShape,
    pub length_m: f64,
    pub angle_rad: f64,
}

/// One passage of a wheelset over a site on sleepers, read and judged.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatPassage {
    /// The record.
    pub signals: crate::railway::Signals,
    /// The engine's true strikes (site x, peak).
    pub strikes: Vec<Impact>,
    /// The pairs' centres and gaps (m).
    pub pairs: Vec<(f64, f64)>,
    pub detection: AxleDetection,
    pub judged: ImpactEstimate,
}

impl FlatPassage {
    /// The largest true peak of the strikes whose peak fell in a pair's seen window ("landed").
    pub fn landed(&self) -> Option<f64> {
        let windows = seen_windows(self.pairs.iter().copied());
        self.strikes
            .iter()
            .filter(|i| windows.iter().any(|&(lo, hi)| i.x_m >= lo && i.x_m <= hi))
            .map(|i| i.peak_n)
            .reduce(f64::max)
    }

    /// The strike the site saw: the one nearest the centre of the pair the impact was seen at.
    pub fn seen_strike(&self) -> Option<Impact> {
        let i = self.detection.impact?;
        let (x, _) = *self.pairs.get(i.pair)?;
        self.strikes
            .iter()
            .copied()
            .min_by(|a, b| (a.x_m - x).abs().total_cmp(&(b.x_m - x).abs()))
    }

    /// The smallest offset of a strike from a pair's centre, in that pair's gaps.
    pub fn nearest_offset(&self) -> Option<f64> {
        self.strikes
            .iter()
            .flat_map(|s| self.pairs.iter().map(move |&(x, g)| (s.x_m - x).abs() / g))
            .reduce(f64::min)
    }
}

fn spec(
    site: &SiteInput,
    class: u8,
    seed: u64,
    speed_mps: f64,
    (load_n, mass_kg): (f64, f64),
    flats: Vec<FlatInput>,
) -> Result<SimulationSpec, InvalidInput> {
    Ok(SimulationSpec {
        flats,
        engine: EngineChoice {
            support: Support::Discrete,
            contact: Some(ContactLaw::Hertz),
        },
        vehicle: Vehicle::moving_mass(mass_kg, load_n)?,
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps,
        profile: ProfileInput::Synthetic {
            track_class: class,
            seed,
        },
        site: site.clone(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 100.0,
        noise_seed: seed,
    })
}

/// One passage of the wheelset (static load N, unsprung mass kg) with `flat` (or none) at
/// `speed_mps` over `site` on class-`class` rail drawn with `seed` (the gauge noise, 100 N, too),
/// read from its signals and judged against the default limits.
pub fn flat_passage(
    site: &SiteInput,
    wheelset: (f64, f64),
    flat: Option<StudyFlat>,
    speed_mps: f64,
    class: u8,
    seed: u64,
) -> Result<FlatPassage, InvalidInput> {
    let flats = flat
        .map(|f| FlatInput {
            axle: 0,
            wheel: None,
            length_m: f.length_m,
            angle_rad: Some(f.angle_rad),
            shape: Some(f.shape),
        })
        .into_iter()
        .collect();
    let p = simulate(&spec(site, class, seed, speed_mps, wheelset, flats)?)?;
    let r = read_signals(&p.signals)?;
    let detection = detect(&p.signals, &r)
        .into_iter()
        .next()
        .ok_or_else(|| InvalidInput::new("signals", "no axle was read"))?;
    let judged = judge(
        &detection,
        speed_mps,
        wheelset.0,
        wheelset.1,
        &ImpactLimits::default(),
    );
    Ok(FlatPassage {
        strikes: p
            .flats
            .as_ref()
            .and_then(|f| f.first())
            .map(|f| f.impacts.clone())
            .unwrap_or_default(),
        pairs: p.signals.pairs.iter().map(|q| (q.x_m, q.gap_m)).collect(),
        signals: p.signals,
        detection,
        judged,
    })
}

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
    /// Passages seen although no strike landed in a window (a strike at a gap's edge).
    pub seen_elsewhere: usize,
    /// Over every seen passage, judged against the strike seen (the one nearest the pair the
    /// impact was seen at): the largest |estimated − true| / true peak, and how many peak
    /// intervals held the true peak.
    pub worst_peak_error: f64,
    pub peak_covered: usize,
    /// Over the same: the largest |estimated − true| length (m) and how many length intervals held
    /// the true length.
    pub worst_length_error_m: f64,
    pub length_covered: usize,
    /// Per offset band of [`REACH_BANDS`] (the nearest strike's offset from a pair's centre, in
    /// gaps): passages seen, passages.
    pub reach: [(usize, usize); 6],
    /// Seen passages whose alarm is `plan` or `stop`.
    pub alarms: usize,
    /// Seen passages weighed (with a calibration given), and of those the ones whose static
    /// interval held the wheelset's static load.
    pub weighed: usize,
    pub weighed_covered: usize,
}

fn reach_band(offset: f64) -> usize {
    REACH_BANDS
        .iter()
        .position(|&b| offset < b)
        .unwrap_or(REACH_BANDS.len())
}

/// One case: `angles` passages of a flat of `length_m` and `shape` at `speed_mps` under the
/// study's wheelset over `site`, its angle at the record's start k/angles of a turn (class-7
/// rail, seed k); each seen one weighed with `calibration` when given.
pub fn flat_case(
    site: &SiteInput,
    shape: FlatShape,
    length_m: f64,
    speed_mps: f64,
    angles: usize,
    calibration: Option<&Calibration>,
) -> Result<FlatRow, InvalidInput> {
    let runs: Vec<(FlatPassage, Option<bool>)> = (0..angles)
        .into_par_iter()
        .map(|k| {
            let flat = StudyFlat {
                shape,
                length_m,
                angle_rad: std::f64::consts::TAU * k as f64 / angles as f64,
            };
            let p = flat_passage(
                site,
                (STUDY_LOAD_N, STUDY_MASS_KG),
                Some(flat),
                speed_mps,
                7,
                k as u64,
            )?;
            let weighed = match calibration {
                Some(cal) if p.judged.seen => Some(weighed_covers(cal, &p.signals)?),
                _ => None,
            };
            Ok::<_, InvalidInput>((p, weighed))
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
        reach: [(0, 0); 6],
        alarms: 0,
        weighed: 0,
        weighed_covered: 0,
    };
    for (p, weighed) in &runs {
        if let Some(c) = weighed {
            row.weighed += 1;
            row.weighed_covered += usize::from(*c);
        }
        let j = &p.judged;
        if let Some(o) = p.nearest_offset() {
            let b = &mut row.reach[reach_band(o)];
            b.0 += usize::from(j.seen);
            b.1 += 1;
        }
        match p.landed() {
            None => row.seen_elsewhere += usize::from(j.seen),
            Some(_) => {
                row.landed += 1;
                row.seen_landed += usize::from(j.seen);
            }
        }
        let (Some(truth), true) = (p.seen_strike(), j.seen) else {
            continue;
        };
        let t = truth.peak_n;
        row.alarms += usize::from(j.alarm != ImpactAlarm::None);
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
    Ok(row)
}

/// Whether the static interval of the one axle of `signals`, weighed with `cal`, holds the study's
/// static load.
fn weighed_covers(
    cal: &Calibration,
    signals: &crate::railway::Signals,
) -> Result<bool, InvalidInput> {
    let e = estimate(
        cal,
        &PassageInput::Raw(RawPassage {
            signals: signals.clone(),
            unsprung_mass_kg: None,
        }),
        EstimateOptions::default(),
    )?;
    let a = e
        .axles
        .first()
        .ok_or_else(|| InvalidInput::new("signals", "no axle was weighed"))?;
    Ok(a.min_n <= STUDY_LOAD_N && STUDY_LOAD_N <= a.max_n)
}

/// The study's wheelset calibrated at `speed_mps` over `site` on sleepers (Hertz contact, class
/// 7, `profiles` profiles, vehicle method): what its flat passages are weighed with.
pub fn study_calibration(
    site: &SiteInput,
    speed_mps: f64,
    profiles: u32,
) -> Result<Calibration, InvalidInput> {
    calibrate(
        &CalibrationSpec {
            vehicle: Vehicle::moving_mass(STUDY_MASS_KG, STUDY_LOAD_N)?,
            axle_loads_n: None,
            track_class: TrackClass::parse("track_class", 7)?,
            speed_mps,
            profiles,
            seed: 1,
            method: CalibrationMethod::Vehicle,
            site: site.clone(),
            track: TrackInput::default(),
            engine: EngineChoice {
                support: Support::Discrete,
                contact: Some(ContactLaw::Hertz),
            },
        },
        &crate::no_progress,
    )
    .map_err(|e| InvalidInput::new("calibration", e.to_string()))
}

impl FlatRow {
    /// The seen passages the peak and length intervals are judged on.
    pub fn seen(&self) -> usize {
        self.seen_landed + self.seen_elsewhere
    }
}

/// The k-th flat angle of the reading bands, in turns: ½ + k φ⁻¹ modulo 1 (the golden ratio's
/// sequence), so that any number of angles spreads the strikes evenly over the pairs' gaps and
/// sleepers, never on the lattice of the study's k/angles.
pub fn band_turn(k: usize) -> f64 {
    (0.5 + k as f64 * 0.618_033_988_749_895).fract()
}

/// One seen strike of the reading bands' passages: the index of its speed, whether the pair read
/// it on its flank, its offset from the pair's centre (in gaps) and the true peak over the peak
/// read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadingSample {
    pub speed: usize,
    pub flank: bool,
    pub offset_gaps: f64,
    pub ratio: f64,
}

/// The seen strikes the flat table's reading bands are measured on, at each speed of
/// `speeds_mps`: passages of every wheelset of [`BAND_WHEELSETS`] with a flat of every shape and
/// length of [`BAND_LENGTHS_M`], its angle [`band_turn`]`(k)` of a turn over class-7 rail drawn with
/// seed 1000 + k (so that none is a passage of the study's); of every seen impact, the true peak
/// of the strike seen (the one nearest the pair's centre) over the peak read.
pub fn reading_samples(
    speeds_mps: &[f64],
    angles: usize,
) -> Result<Vec<ReadingSample>, InvalidInput> {
    let mut jobs = Vec::new();
    for (v, &speed) in speeds_mps.iter().enumerate() {
        for &w in &BAND_WHEELSETS {
            for shape in [FlatShape::Rounded, FlatShape::Sharp] {
                for &l in &BAND_LENGTHS_M {
                    for k in 0..angles {
                        jobs.push((v, speed, w, shape, l, k));
                    }
                }
            }
        }
    }
    let out: Vec<Option<ReadingSample>> = jobs
        .par_iter()
        .map(|&(v, speed, w, shape, length_m, k)| {
            let flat = StudyFlat {
                shape,
                length_m,
                angle_rad: std::f64::consts::TAU * band_turn(k),
            };
            let p = flat_passage(
                &SiteInput::default(),
                w,
                Some(flat),
                speed,
                7,
                1000 + k as u64,
            )?;
            let (Some(seen), Some(truth)) = (p.detection.impact, p.seen_strike()) else {
                return Ok(None);
            };
            let (x, g) = p.pairs[seen.pair];
            Ok(Some(ReadingSample {
                speed: v,
                flank: seen.flank,
                offset_gaps: (truth.x_m - x).abs() / g,
                ratio: truth.peak_n / seen.peak_n,
            }))
        })
        .collect::<Result<_, InvalidInput>>()?;
    Ok(out.into_iter().flatten().collect())
}

/// The reading bands of `samples`, one per speed of `speeds_mps`: per speed and kind (inside,
/// flank) the central `coverage` of the ratios (their (1 − coverage)/2 and (1 + coverage)/2
/// quantiles).
pub fn reading_bands(
    speeds_mps: &[f64],
    samples: &[ReadingSample],
    coverage: f64,
) -> Vec<ReadingBand> {
    speeds_mps
        .iter()
        .enumerate()
        .map(|(v, &speed_mps)| {
            let of = |flank: bool| {
                let r: Vec<f64> = samples
                    .iter()
                    .filter(|s| s.speed == v && s.flank == flank)
                    .map(|s| s.ratio)
                    .collect();
                RatioRange::central(&r, coverage)
            };
            ReadingBand {
                speed_mps,
                inside: of(false),
                flank: of(true),
            }
        })
        .collect()
}

/// Runs `run` (class, speed, seed) → (an impact seen, an alarm) over every class, speed and seed
/// in parallel: how many runs, how many saw an impact, how many raised an alarm.
fn flat_free(
    classes: &[u8],
    speeds: &[f64],
    seeds: u64,
    run: impl Fn(u8, f64, u64) -> Result<(bool, bool), InvalidInput> + Sync,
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
        .map(|&(class, v, seed)| run(class, v, seed))
        .collect::<Result<_, _>>()?;
    Ok((
        out.len(),
        out.iter().filter(|o| o.0).count(),
        out.iter().filter(|o| o.1).count(),
    ))
}

/// How many flat-free passages (of the study's wheelset, classes `classes` at `speeds`, `seeds`
/// each) were run, raised an impact (any alarm level) and an alarm.
pub fn false_alarms(
    classes: &[u8],
    speeds: &[f64],
    seeds: u64,
) -> Result<(usize, usize, usize), InvalidInput> {
    flat_free(classes, speeds, seeds, |class, v, seed| {
        let p = flat_passage(
            &SiteInput::default(),
            (STUDY_LOAD_N, STUDY_MASS_KG),
            None,
            v,
            class,
            100 + seed,
        )?;
        Ok::<_, InvalidInput>((p.judged.seen, p.judged.alarm != ImpactAlarm::None))
    })
}

/// Flat-free trains of `wagons` freight wagons (the preset, its default loads) on sleepers with
/// Hertz contact over the default site, classes `classes` at `speeds`, `seeds` trains each, every
/// other one running down: how many trains were run, how many had an impact seen on any axle,
/// and how many an alarm (each axle judged at its static load and unsprung mass against the
/// default limits).
pub fn false_alarm_trains(
    classes: &[u8],
    speeds: &[f64],
    seeds: u64,
    wagons: usize,
) -> Result<(usize, usize, usize), InvalidInput> {
    flat_free(classes, speeds, seeds, |class, v, seed| {
        let doc = TrainDocument {
            vehicles: (0..wagons)
                .map(|_| TrainVehicleInput {
                    vehicle: VehicleRef::Name("freight-wagon".into()),
                    axle_loads_n: None,
                    wheel_loads_n: None,
                    gap_m: None,
                    flats: None,
                })
                .collect(),
            direction: if seed % 2 == 0 {
                Direction::Up
            } else {
                Direction::Down
            },
        };
        let train = doc.resolve(|n| {
            Vehicle::preset(n).ok_or_else(|| InvalidInput::new("vehicle", "not a preset"))
        })?;
        let p = simulate_train(&TrainSpec {
            train,
            speed_mps: v,
            profile: ProfileInput::Synthetic {
                track_class: class,
                seed: 5000 + seed,
            },
            site: SiteInput::default(),
            track: TrackInput::default(),
            sample_rate_hz: 5000.0,
            noise_n: 100.0,
            noise_seed: 5000 + seed,
            engine: EngineChoice {
                support: Support::Discrete,
                contact: Some(ContactLaw::Hertz),
            },
        })?;
        let r = read_signals(&p.signals)?;
        let judged: Vec<ImpactEstimate> = detect(&p.signals, &r)
            .iter()
            .enumerate()
            .map(|(j, d)| {
                // Both lists are in running order, the order the axles pass the site.
                judge(
                    d,
                    v,
                    p.static_axle_loads_n.get(j).copied().unwrap_or(0.0),
                    p.unsprung_mass_kg.get(j).copied().unwrap_or(0.0),
                    &ImpactLimits::default(),
                )
            })
            .collect();
        Ok::<_, InvalidInput>((
            judged.iter().any(|j| j.seen),
            judged.iter().any(|j| j.alarm != ImpactAlarm::None),
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CI-sized: four angles of a 40 mm flat at 20 m/s and a 60 mm one at 30 m/s, rounded and
    /// sharp; a 20 mm flat at 5 m/s; flat-free passages of classes 4 and 7.
    #[test]
    fn flats_that_land_in_a_gap_are_seen_and_flat_free_trains_raise_no_alarm() {
        let (mut seen, mut peak_covered, mut length_covered) = (0, 0, 0);
        for shape in [FlatShape::Rounded, FlatShape::Sharp] {
            for (l, v) in [(0.04, 20.0), (0.06, 30.0)] {
                let row = flat_case(&SiteInput::default(), shape, l, v, 4, None).unwrap();
                eprintln!("{row:?}");
                // Every strike that lands in a gap is seen.
                assert!(row.landed > 0, "{row:?}");
                assert_eq!(row.seen_landed, row.landed, "{row:?}");
                seen += row.seen();
                peak_covered += row.peak_covered;
                length_covered += row.length_covered;
            }
        }
        // The peak's 95 % interval (the reading bands, measured on other wheelsets, angles and
        // rails) holds the peak of the strike seen: at most one miss in these cases, and the
        // length's interval with it.
        eprintln!("seen {seen}: peak held {peak_covered}, length held {length_covered}");
        assert!(seen >= 8, "{seen}");
        assert!(peak_covered + 1 >= seen, "{peak_covered} of {seen}");
        assert!(length_covered + 1 >= seen, "{length_covered} of {seen}");
        let small = flat_case(
            &SiteInput::default(),
            FlatShape::Rounded,
            0.02,
            5.0,
            2,
            None,
        )
        .unwrap();
        eprintln!("{small:?}");
        assert_eq!(small.seen(), 0, "{small:?}");
        let (n, seen, alarms) = false_alarms(&[4, 7], &[5.0, 40.0], 2).unwrap();
        eprintln!("flat-free: {n} passages, {seen} seen, {alarms} alarms");
        assert_eq!((seen, alarms), (0, 0));
    }
}
