//! Reading a passage (phase 1, docs/model.md §7.1): its readings, or raw pair signals, reduced to
//! what the estimators need per axle: P_dyn,w (the mean reading), its spread, n, M_r and the
//! calibration axle it is judged by.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use super::{MAX_READING_N, MAX_SPEED_MPS, MAX_UNSPRUNG_MASS_KG};
use crate::calibration::{Calibration, CalibrationMethod};
use crate::flats::detect::{AxleDetection, detect, detect_wheels};
use crate::railway::Signals;
use crate::signals::{SignalReading, read_signals};
use crate::stats::{mean, sample_std};
use railwim_model::InvalidInput;
use railwim_model::rails::Rail;
use railwim_model::warning::{Warning, WarningCode};

/// The most axles a passage, and the most readings an axle, may carry.
pub const MAX_AXLES: usize = 64;
pub const MAX_READINGS_PER_AXLE: usize = 64;

/// A passage given by its readings (a `simulate` output; other fields are ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct ReadingsPassage {
    #[cfg_attr(feature = "schema", schema(example = 40.0))]
    pub speed_mps: f64,
    /// reading[axle][pair] (N).
    pub pair_readings_n: Vec<Vec<f64>>,
    /// M_r per axle; when absent, the calibration's train type's.
    #[serde(default)]
    pub unsprung_mass_kg: Option<Vec<f64>>,
    /// At a two-rail site: each rail's readings (a two-rail `simulate` output's `rails`); the
    /// axle's `pair_readings_n` are then the two rails' sums.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rails: Option<RailReadings>,
}

/// One rail's readings of a passage: reading[axle][pair] (N).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RailReadingList {
    pub pair_readings_n: Vec<Vec<f64>>,
}

/// The two rails' readings of a passage (docs/model.md §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RailReadings {
    pub left: RailReadingList,
    pub right: RailReadingList,
}

/// A passage given by raw pair signals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RawPassage {
    #[serde(flatten)]
    pub signals: Signals,
    #[serde(default)]
    pub unsprung_mass_kg: Option<Vec<f64>>,
}

/// A passage: its readings, or raw signals from which axles, speed and readings are found.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum PassageInput {
    Readings(ReadingsPassage),
    Raw(RawPassage),
}

impl<'de> Deserialize<'de> for PassageInput {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = serde_json::Value::deserialize(d)?;
        let has = |k: &str| v.get(k).is_some();
        if has("pair_readings_n") {
            serde_json::from_value(v)
                .map(Self::Readings)
                .map_err(D::Error::custom)
        } else if has("pairs") || has("sample_rate_hz") {
            serde_json::from_value(v)
                .map(Self::Raw)
                .map_err(D::Error::custom)
        } else {
            Err(D::Error::custom(
                "a passage needs pair_readings_n (a simulate output) or sample_rate_hz and pairs (raw signals)",
            ))
        }
    }
}

/// Why a one-vehicle estimate refuses a train passage (one with `vehicles`): its axles belong to
/// several vehicles, each judged by its own calibration (docs/model.md §8).
pub const TRAIN_PASSAGE_REFUSAL: &str = "vehicles: the passage is a whole train; weigh it as a train (POST /v1/trains, or `railwim estimate`, which weighs a train passage vehicle by vehicle)";

/// A passage document as `estimate` reads it: the passage and, when the document names it (a
/// `simulate` output's `vehicle`), its train type, which a `vehicle`-method calibration must match.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PassageDocument {
    #[serde(flatten)]
    pub passage: PassageInput,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<String>,
}

impl From<PassageInput> for PassageDocument {
    fn from(passage: PassageInput) -> Self {
        Self {
            passage,
            vehicle: None,
        }
    }
}

impl<'de> Deserialize<'de> for PassageDocument {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = serde_json::Value::deserialize(d)?;
        if v.get("vehicles").is_some() {
            return Err(D::Error::custom(TRAIN_PASSAGE_REFUSAL));
        }
        let vehicle = match v.get("vehicle") {
            None | Some(serde_json::Value::Null) => None,
            Some(serde_json::Value::String(s)) => Some(s.clone()),
            Some(_) => {
                return Err(D::Error::custom(
                    "vehicle: must be the name of the passage's train type (a string)",
                ));
            }
        };
        let passage = serde_json::from_value(v).map_err(D::Error::custom)?;
        Ok(Self { passage, vehicle })
    }
}

/// Axle spacings of a passage and of a `vehicle`-method calibration's train type agree within
/// this (m), docs/model.md §8.
pub const AXLE_SPACING_TOLERANCE_M: f64 = 0.05;

/// A passage reduced to its readings.
pub(crate) struct Measured<'a> {
    pub speed_mps: f64,
    /// readings per axle (the pairs left out are dropped): borrowed from the passage when it
    /// gave readings, found from its signals when it gave those.
    pub readings: Cow<'a, [Vec<f64>]>,
    pub unsprung_mass_kg: Option<Vec<f64>>,
    pub axle_positions_m: Option<Vec<f64>>,
    pub noise_from_signals: Option<f64>,
    /// A two-rail record's per-reading noise on each rail, found in its quiet parts (N).
    pub rail_noise_from_signals: Option<[f64; 2]>,
    pub warnings: Vec<Warning>,
    /// At a two-rail site: each rail's readings per axle (`Rail::index`: left, right), the
    /// pairs left out dropped. `readings` are then the sums at the positions where both rails'
    /// pairs read.
    pub rails: Option<[Cow<'a, [Vec<f64>]>; 2]>,
    /// Each axle's impact detection from a lumped record's signals (docs/model.md §12
    /// "Detection"); `None` without raw signals or at a two-rail site.
    pub impacts: Option<Vec<crate::flats::detect::AxleDetection>>,
    /// Each wheel's impact detection from a two-rail record's signals, per rail ([`Rail::index`])
    /// per axle; `None` without raw signals or at a lumped site.
    pub wheel_impacts: Option<[Vec<crate::flats::detect::AxleDetection>; 2]>,
}

impl Measured<'_> {
    /// Each rail's readings per axle, at a two-rail site.
    pub fn rails(&self) -> Option<[&[Vec<f64>]; 2]> {
        self.rails.as_ref().map(|[l, r]| [&**l, &**r])
    }
}

/// One passage axle as the estimators see it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AxleReading {
    /// P_dyn,w: the mean of the readings (N).
    pub measured_n: f64,
    /// Their spread along the site, n − 1 divisor (N).
    pub spread_n: f64,
    /// n.
    pub readings: usize,
    /// M_r (kg).
    pub unsprung_mass_kg: f64,
    /// M_r/M_s applied to the calibration's P_dyn,s and Std.
    pub mass_ratio: f64,
    /// The calibration axle it is judged by.
    pub row: usize,
    /// An axle (or wheel) with a seen impact: the variance (N²) its readings' own scatter gives
    /// their mean, (t_{n−1,0.975}/1.96)² s²/n, which the calibration of flat-free passages does
    /// not hold (docs/model.md §12 "Weighing with a flat"); 0 without one.
    pub impact_var_n2: f64,
}

/// The variance a seen impact adds to the mean of `n` readings of spread `s` (N²): their own
/// scatter's s²/n, scaled so that at the interval's factor (about 1.96) it spans their t interval;
/// one reading, no scatter to judge by: s is taken as the reading's whole impact-free level's 5 %.
fn impact_variance(measured_n: f64, spread_n: f64, n: usize) -> f64 {
    if n < 2 {
        return (0.05 * measured_n).powi(2);
    }
    let t = crate::stats::t_quantile(0.975, (n - 1) as f64);
    (t / 1.96).powi(2) * spread_n * spread_n / n as f64
}

/// Whether axle j's impact was seen: on the axle (lumped) or on either wheel (two rails).
fn impact_seen(m: &Measured, j: usize) -> bool {
    let seen = |d: &[AxleDetection]| d.get(j).is_some_and(|d| d.impact.is_some());
    m.impacts.as_deref().is_some_and(seen)
        || m.wheel_impacts
            .as_ref()
            .is_some_and(|w| w.iter().any(|d| seen(d)))
}

/// The readings of a passage, checked, or found from its raw signals.
pub(crate) fn measure(passage: &PassageInput) -> Result<Measured<'_>, InvalidInput> {
    match passage {
        PassageInput::Readings(p) => {
            check_readings(p)?;
            if let Some(r) = &p.rails {
                check_rail_reading_lists(
                    &p.pair_readings_n,
                    [&r.left.pair_readings_n, &r.right.pair_readings_n],
                    MAX_AXLES,
                )?;
            }
            Ok(Measured {
                speed_mps: p.speed_mps,
                readings: Cow::Borrowed(&p.pair_readings_n),
                unsprung_mass_kg: p.unsprung_mass_kg.clone(),
                axle_positions_m: None,
                noise_from_signals: None,
                rail_noise_from_signals: None,
                warnings: Vec::new(),
                impacts: None,
                wheel_impacts: None,
                rails: p.rails.as_ref().map(|r| {
                    [
                        Cow::Borrowed(&r.left.pair_readings_n[..]),
                        Cow::Borrowed(&r.right.pair_readings_n[..]),
                    ]
                }),
            })
        }
        PassageInput::Raw(raw) => {
            let r = read_signals(&raw.signals)?;
            if r.readings_n.len() > MAX_AXLES {
                return Err(InvalidInput::new(
                    "passage",
                    format!(
                        "holds {} axles, more than one vehicle's {MAX_AXLES}: a whole train; weigh it as a train (POST /v1/trains, or `railwim estimate`, which weighs a train vehicle by vehicle)",
                        r.readings_n.len()
                    ),
                ));
            }
            let mut warnings = r.warnings.clone();
            let screened = screen_impacts(&raw.signals, &r);
            warnings.extend(screened.warning);
            Ok(Measured {
                speed_mps: r.speed_mps,
                readings: Cow::Owned(screened.readings),
                rails: screened.rails.map(|rails| rails.map(Cow::Owned)),
                unsprung_mass_kg: raw.unsprung_mass_kg.clone(),
                axle_positions_m: Some(r.axle_positions_m),
                noise_from_signals: Some(r.reading_noise_n),
                rail_noise_from_signals: r.rail_reading_noise_n,
                warnings,
                impacts: screened.impacts,
                wheel_impacts: screened.wheel_impacts,
            })
        }
    }
}

/// A raw record's readings with the readings its impacts contaminate left out, and the impacts
/// detected (docs/model.md §12 "Detection", "Weighing with a flat").
pub(crate) struct Screened {
    /// Each axle's readings (the pairs left out dropped), without the contaminated ones.
    pub readings: Vec<Vec<f64>>,
    /// A two-rail record's readings per rail, per axle, likewise.
    pub rails: Option<[Vec<Vec<f64>>; 2]>,
    /// A lumped record's detection per axle.
    pub impacts: Option<Vec<AxleDetection>>,
    /// A two-rail record's detection per rail ([`Rail::index`]), per axle: each wheel's.
    pub wheel_impacts: Option<[Vec<AxleDetection>; 2]>,
    /// `impact_readings_excluded`, when any reading was left out.
    pub warning: Option<Warning>,
}

/// The impacts of a raw record read as `r`, and its readings without those an impact
/// contaminates (docs/model.md §12 "Weighing with a flat"): an impact never becomes an overload,
/// an overload is never hidden by an unloading. At a lumped site an axle's impact leaves its
/// readings at the pairs it contaminates out. At a two-rail site each wheel's impact (read on its
/// own rail's pairs) leaves that wheel's readings there out, and the axle's at those positions
/// (its readings there are the sums with that wheel's). A wheel or an axle keeps its readings
/// when the impacts would leave it none. The warning lists the axles and the record's pairs.
pub(crate) fn screen_impacts(signals: &Signals, r: &SignalReading) -> Screened {
    let contaminated = |d: &[AxleDetection]| -> Vec<Vec<usize>> {
        d.iter().map(|d| d.contaminated.clone()).collect()
    };
    let Some(wheels) = detect_wheels(signals, r) else {
        let d = detect(signals, r);
        let bad = contaminated(&d);
        let (readings, axles) = readings_without(&r.readings_n, &bad);
        let pairs: Vec<usize> = axles.iter().flat_map(|&j| bad[j].clone()).collect();
        return Screened {
            readings,
            rails: None,
            impacts: Some(d),
            wheel_impacts: None,
            warning: excluded_warning(axles, pairs),
        };
    };
    // A two-rail record's pair p is the k-th of its rail's pairs: position k of that rail.
    let position = |p: usize| {
        let rail = signals.pairs.get(p).and_then(|q| q.rail);
        signals.pairs[..p.min(signals.pairs.len())]
            .iter()
            .filter(|q| q.rail == rail)
            .count()
    };
    let pairs_of = wheels.each_ref().map(|d| contaminated(d));
    let positions = pairs_of.each_ref().map(|rail| -> Vec<Vec<usize>> {
        rail.iter()
            .map(|ps| ps.iter().map(|&p| position(p)).collect())
            .collect()
    });
    let rail_rows = r.rail_readings_n.as_ref();
    let mut excluded: Vec<usize> = Vec::new();
    let rails = rail_rows.map(|rows| {
        [0, 1].map(|i| {
            let (kept, axles) = readings_without(&rows[i], &positions[i]);
            excluded.extend(axles);
            kept
        })
    });
    let either: Vec<Vec<usize>> = (0..r.readings_n.len())
        .map(|j| {
            positions
                .iter()
                .flat_map(|rail| rail.get(j).into_iter().flatten().copied())
                .collect()
        })
        .collect();
    let (readings, axles) = readings_without(&r.readings_n, &either);
    excluded.extend(axles);
    let pairs: Vec<usize> = excluded
        .iter()
        .flat_map(|&j| {
            pairs_of
                .iter()
                .flat_map(move |rail| rail.get(j).into_iter().flatten().copied())
        })
        .collect();
    Screened {
        readings,
        rails,
        impacts: None,
        wheel_impacts: Some(wheels),
        warning: excluded_warning(excluded, pairs),
    }
}

/// Each row's readings (the positions left out dropped) without those at its positions `bad`,
/// unless that leaves it none; and the rows that lost any.
fn readings_without(
    readings_n: &[Vec<Option<f64>>],
    bad: &[Vec<usize>],
) -> (Vec<Vec<f64>>, Vec<usize>) {
    let mut axles = Vec::new();
    let out = readings_n
        .iter()
        .enumerate()
        .map(|(j, row)| {
            let all: Vec<f64> = row.iter().flatten().copied().collect();
            let bad = bad.get(j).map_or(&[][..], |b| &b[..]);
            let kept: Vec<f64> = row
                .iter()
                .enumerate()
                .filter(|(p, _)| !bad.contains(p))
                .filter_map(|(_, v)| *v)
                .collect();
            if kept.is_empty() || kept.len() == all.len() {
                return all;
            }
            axles.push(j);
            kept
        })
        .collect();
    (out, axles)
}

/// The warning that says which readings were left out, if any.
fn excluded_warning(axles: Vec<usize>, pairs: Vec<usize>) -> Option<Warning> {
    (!axles.is_empty()).then(|| {
        Warning::new(
            WarningCode::ImpactReadingsExcluded,
            "readings an impact lands in are left out of these axles' static estimates (at a two-rail site, of the struck wheel's and its axle's)",
        )
        .axles(axles)
        .pairs(pairs)
    })
}

fn check_readings(p: &ReadingsPassage) -> Result<(), InvalidInput> {
    check_reading_lists(p.speed_mps, &p.pair_readings_n, MAX_AXLES)
}

/// The one rule for a readings passage (one vehicle's, or a train's with `max_axles` =
/// `MAX_TRAIN_AXLES`): a physical speed, 1 to `max_axles` axles, each with 1 to
/// [`MAX_READINGS_PER_AXLE`] finite readings within ±[`MAX_READING_N`].
pub(crate) fn check_reading_lists(
    speed_mps: f64,
    pair_readings_n: &[Vec<f64>],
    max_axles: usize,
) -> Result<(), InvalidInput> {
    if !speed_mps.is_finite() || speed_mps <= 0.0 || speed_mps > MAX_SPEED_MPS {
        return Err(InvalidInput::new(
            "passage.speed_mps",
            format!("must be a finite number greater than 0 and at most {MAX_SPEED_MPS} m/s"),
        ));
    }
    check_lists_at("passage.pair_readings_n", pair_readings_n, max_axles)
}

/// Readings per axle under `field`: 1 to `max_axles` axles, each with 1 to
/// [`MAX_READINGS_PER_AXLE`] finite readings within ±[`MAX_READING_N`].
fn check_lists_at(
    field: &str,
    pair_readings_n: &[Vec<f64>],
    max_axles: usize,
) -> Result<(), InvalidInput> {
    if pair_readings_n.is_empty() || pair_readings_n.len() > max_axles {
        return Err(InvalidInput::new(
            field,
            format!("must list 1 to {max_axles} axles"),
        ));
    }
    for (j, r) in pair_readings_n.iter().enumerate() {
        if r.is_empty() || r.len() > MAX_READINGS_PER_AXLE {
            return Err(InvalidInput::new(
                format!("{field}[{j}]"),
                format!("must hold 1 to {MAX_READINGS_PER_AXLE} readings"),
            ));
        }
        if let Some(i) = r
            .iter()
            .position(|v| !v.is_finite() || v.abs() > MAX_READING_N)
        {
            return Err(InvalidInput::new(
                format!("{field}[{j}][{i}]"),
                format!("must be a finite number within ±{MAX_READING_N:e} N"),
            ));
        }
    }
    Ok(())
}

/// How far the sum of a position's two wheel readings may be from the passage's own reading there
/// (N): a newton (readings rounded to the newton) plus 1e-6 of the wheels' (JSON's rounding).
pub const RAIL_SUM_TOLERANCE_N: f64 = 1.0;
pub const RAIL_SUM_TOLERANCE_REL: f64 = 1e-6;

/// The one rule for a readings passage's per-rail readings (`passage.rails`, a two-rail
/// `simulate` output): each rail's lists checked as `pair_readings_n` is (the errors naming
/// `passage.rails.left.pair_readings_n[j][i]`), the same axles and readings per axle as the
/// passage's own, and at every position the two wheels' sum the passage's reading there (what a
/// lumped site reads) within [`RAIL_SUM_TOLERANCE_N`] + [`RAIL_SUM_TOLERANCE_REL`] of the wheels'.
pub(crate) fn check_rail_reading_lists(
    pair_readings_n: &[Vec<f64>],
    rails: [&[Vec<f64>]; 2],
    max_axles: usize,
) -> Result<(), InvalidInput> {
    for (r, list) in Rail::BOTH.into_iter().zip(rails) {
        let field = format!("passage.rails.{}.pair_readings_n", r.as_str());
        check_lists_at(&field, list, max_axles)?;
        if list.len() != pair_readings_n.len() {
            return Err(InvalidInput::new(
                field,
                format!(
                    "lists {} axles; the passage's pair_readings_n lists {}",
                    list.len(),
                    pair_readings_n.len()
                ),
            ));
        }
        for (j, (w, a)) in list.iter().zip(pair_readings_n).enumerate() {
            if w.len() != a.len() {
                return Err(InvalidInput::new(
                    format!("{field}[{j}]"),
                    format!(
                        "holds {} readings; the passage's pair_readings_n[{j}] holds {} (one per pair on each rail)",
                        w.len(),
                        a.len()
                    ),
                ));
            }
        }
    }
    let [left, right] = rails;
    for (j, a) in pair_readings_n.iter().enumerate() {
        for (i, &sum) in a.iter().enumerate() {
            let (l, r) = (left[j][i], right[j][i]);
            let tol = RAIL_SUM_TOLERANCE_N + RAIL_SUM_TOLERANCE_REL * (l.abs() + r.abs());
            if (l + r - sum).abs() > tol {
                return Err(InvalidInput::new(
                    format!("passage.rails.left.pair_readings_n[{j}][{i}]"),
                    format!(
                        "with the right rail's reading sums to {} N; the passage's pair_readings_n[{j}][{i}] is {sum} N: the passage's readings are the sums of its two rails' (docs/signals.md \"Two-rail sites\")",
                        l + r
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Each axle's P_dyn,w, spread, M_r, M_r/M_s and calibration axle.
pub(crate) fn axle_readings(
    cal: &Calibration,
    m: &Measured,
) -> Result<Vec<AxleReading>, InvalidInput> {
    let na = m.readings.len();
    let rows = calibration_rows(cal, na)?;
    let m_r = unsprung_masses(cal, m.unsprung_mass_kg.as_deref(), na)?;
    (0..na)
        .map(|j| {
            let (measured_n, spread_n, readings) = measured_at(j, &m.readings[j])?;
            Ok(AxleReading {
                measured_n,
                spread_n,
                readings,
                unsprung_mass_kg: m_r[j],
                mass_ratio: match cal.method {
                    CalibrationMethod::MovingMass => m_r[j] / cal.unsprung_mass_kg[0],
                    CalibrationMethod::Vehicle => 1.0,
                },
                row: rows[j],
                impact_var_n2: if impact_seen(m, j) {
                    impact_variance(measured_n, spread_n, readings)
                } else {
                    0.0
                },
            })
        })
        .collect()
}

/// One rail's wheels as the estimators see them: each axle's readings on that rail
/// (`readings`, per axle) with the calibration row and masses of the axle they belong to
/// (`axles`, from [`axle_readings`]).
pub(crate) fn rail_readings(
    axles: &[AxleReading],
    readings: &[Vec<f64>],
) -> Result<Vec<AxleReading>, InvalidInput> {
    if readings.len() != axles.len() {
        return Err(InvalidInput::new(
            "passage",
            format!(
                "lists {} axles; the passage lists {}",
                readings.len(),
                axles.len()
            ),
        ));
    }
    axles
        .iter()
        .zip(readings)
        .enumerate()
        .map(|(j, (a, r))| {
            let (measured_n, spread_n, readings) = measured_at(j, r)?;
            // A wheel of an axle with a seen impact: its own readings' scatter.
            let impact_var_n2 = if a.impact_var_n2 > 0.0 {
                impact_variance(measured_n, spread_n, readings)
            } else {
                0.0
            };
            Ok(AxleReading {
                measured_n,
                spread_n,
                readings,
                impact_var_n2,
                ..*a
            })
        })
        .collect()
}

/// Axle `j`'s readings `r`: their mean, spread (n − 1 divisor) and count; refused when there is
/// none.
fn measured_at(j: usize, r: &[f64]) -> Result<(f64, f64, usize), InvalidInput> {
    if r.is_empty() {
        return Err(InvalidInput::new(
            "passage",
            format!("axle {j} has no usable reading"),
        ));
    }
    Ok((mean(r), sample_std(r), r.len()))
}

/// Whether a `vehicle`-method calibration applies to the passage (docs/model.md §8 "Which
/// calibration applies"): a passage that names its train type must name the calibration's; a
/// passage with axle positions (raw signals) must have the calibration vehicle's axle count and
/// every spacing within [`AXLE_SPACING_TOLERANCE_M`]. A mismatch names `passage`. What could not
/// be compared is returned as a warning. A moving-mass calibration applies to any axle.
pub(crate) fn match_vehicle(
    cal: &Calibration,
    m: &Measured,
    passage_vehicle: Option<&str>,
) -> Result<Option<Warning>, InvalidInput> {
    if cal.method != CalibrationMethod::Vehicle {
        return Ok(None);
    }
    if let Some(name) = passage_vehicle
        && name != cal.vehicle
    {
        return Err(InvalidInput::new(
            "passage",
            format!(
                "is a passage of {name}; the calibration is a vehicle-method calibration of {}: it applies only to its own train type (calibrate {name}, or use a moving-mass calibration)",
                cal.vehicle
            ),
        ));
    }
    let na = m.readings.len();
    let Some(found) = &m.axle_positions_m else {
        return Ok(passage_vehicle.is_none().then(|| {
            Warning::new(
                WarningCode::AxleSpacingsUnchecked,
                format!(
                    "the passage names no train type and carries no axle positions: only its axle count ({na}) was matched against the calibration's {}",
                    cal.vehicle
                ),
            )
        }));
    };
    let Some(expected) = &cal.axle_positions_m else {
        return Ok(Some(Warning::new(
            WarningCode::AxleSpacingsUnchecked,
            format!(
                "the calibration predates recorded axle positions: only the passage's axle count ({na}) was matched against {}, not its axle spacings",
                cal.vehicle
            ),
        )));
    };
    let spacings = |p: &[f64]| -> Vec<f64> { p.windows(2).map(|w| (w[1] - w[0]).abs()).collect() };
    let (got, want) = (spacings(found), spacings(expected));
    if got.len() != want.len() {
        // Another axle count: the count rule (`calibration_rows`) refuses it.
        return Ok(None);
    }
    if let Some(i) = (0..got.len()).find(|&i| (got[i] - want[i]).abs() > AXLE_SPACING_TOLERANCE_M) {
        return Err(InvalidInput::new(
            "passage",
            format!(
                "axles {i}–{} are {:.3} m apart; in the calibration's vehicle ({}) they are {:.3} m apart (more than {AXLE_SPACING_TOLERANCE_M} m off): a vehicle-method calibration applies only to its own train type",
                i + 1,
                got[i],
                cal.vehicle,
                want[i]
            ),
        ));
    }
    Ok(None)
}

/// Which calibration axle each passage axle is judged by: the single wheelset of a moving-mass
/// calibration, or the same axle of the calibrated vehicle.
fn calibration_rows(cal: &Calibration, na: usize) -> Result<Vec<usize>, InvalidInput> {
    match cal.method {
        CalibrationMethod::MovingMass => Ok(vec![0; na]),
        CalibrationMethod::Vehicle if cal.static_n.len() == na => Ok((0..na).collect()),
        CalibrationMethod::Vehicle => Err(InvalidInput::new(
            "passage",
            format!(
                "has {na} axles; the calibration's vehicle ({}) has {}",
                cal.vehicle,
                cal.static_n.len()
            ),
        )),
    }
}

/// A passage's own M_r: one per axle, each greater than 0 and at most
/// [`MAX_UNSPRUNG_MASS_KG`]; errors name `passage.unsprung_mass_kg`.
pub(crate) fn check_unsprung_masses(m: &[f64], na: usize) -> Result<(), InvalidInput> {
    if m.len() != na {
        return Err(InvalidInput::new(
            "passage.unsprung_mass_kg",
            format!("needs one mass per axle: {na} axles, {} masses", m.len()),
        ));
    }
    if let Some(i) = m
        .iter()
        .position(|x| !x.is_finite() || *x <= 0.0 || *x > MAX_UNSPRUNG_MASS_KG)
    {
        return Err(InvalidInput::new(
            format!("passage.unsprung_mass_kg[{i}]"),
            format!("must be greater than 0 and at most {MAX_UNSPRUNG_MASS_KG:e} kg"),
        ));
    }
    Ok(())
}

/// M_r per axle: the passage's own, else the calibration's train type's.
fn unsprung_masses(
    cal: &Calibration,
    given: Option<&[f64]>,
    na: usize,
) -> Result<Vec<f64>, InvalidInput> {
    match given {
        Some(v) => {
            check_unsprung_masses(v, na)?;
            Ok(v.to_vec())
        }
        None if cal.train_unsprung_mass_kg.len() == na => Ok(cal.train_unsprung_mass_kg.clone()),
        None => Err(InvalidInput::new(
            "passage.unsprung_mass_kg",
            format!(
                "is needed: the passage has {na} axles and the calibration's train type {} has {}",
                cal.vehicle,
                cal.train_unsprung_mass_kg.len()
            ),
        )),
    }
}
