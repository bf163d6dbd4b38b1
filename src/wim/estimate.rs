//! Phases 1 and 3: from a passage's readings (or raw pair signals) and a calibration to static
//! axle and vehicle loads with intervals (MODEL.md §7, paper Eq. 7).

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::calibration::{Calibration, CalibrationMethod, sample_covariance};
use super::signals::read_signals;
use super::simulation::Signals;
use crate::model::{InvalidInput, require_non_negative};

/// Physical bounds on what a passage may claim: readings within ±1e8 N (10,000 t), unsprung
/// masses up to 1e5 kg, speeds up to 1000 m/s, gauge noise up to 1e6 N. Beyond them the
/// arithmetic of an interval can overflow, and no wayside site measures such a thing.
pub const MAX_READING_N: f64 = 1e8;
pub const MAX_UNSPRUNG_MASS_KG: f64 = 1e5;
pub const MAX_SPEED_MPS: f64 = 1000.0;
pub const MAX_NOISE_N: f64 = 1e6;

/// Standard gravity, for the EN 15528 limits in tonnes.
pub const GRAVITY_MPS2: f64 = 9.80665;

/// The interval estimators (MODEL.md §7.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// P_dyn,w = Q + D, D ~ (M_r/M_s)·N(P_dyn,s, Std²):
    /// Q ∈ P_dyn,w − r P_dyn,s ± z √(r² Std² + σ_m²/n).
    #[default]
    Coherent,
    /// Eq. 7 exactly as printed: [P − r(P_s − z Std), P + r(P_s + z Std)].
    PaperEq7,
}

/// EN 15528 line categories by maximum axle load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub enum LineCategory {
    A,
    B,
    C,
    D,
    E,
}

impl LineCategory {
    /// The axle-load limit in tonnes: A 16, B 18, C 20, D 22.5, E 25.
    pub fn limit_t(self) -> f64 {
        match self {
            Self::A => 16.0,
            Self::B => 18.0,
            Self::C => 20.0,
            Self::D => 22.5,
            Self::E => 25.0,
        }
    }

    pub fn limit_n(self) -> f64 {
        self.limit_t() * 1000.0 * GRAVITY_MPS2
    }
}

/// Where an axle stands against its line's limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "kebab-case")]
pub enum LimitStatus {
    /// The whole interval is at or below the limit.
    Within,
    /// The interval straddles the limit.
    PossiblyOver,
    /// The whole interval is above the limit: over with at least the one-sided (1 + c)/2
    /// confidence.
    Over,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LimitCheck {
    pub category: LineCategory,
    pub limit_n: f64,
    pub status: LimitStatus,
}

/// Options of an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateOptions {
    pub estimator: Estimator,
    pub confidence: f64,
    /// σ_m, the per-reading gauge noise (N); `None` takes it from raw signals' quiet parts, or 0.
    pub noise_n: Option<f64>,
    pub line_category: Option<LineCategory>,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        Self {
            estimator: Estimator::Coherent,
            confidence: 0.95,
            noise_n: None,
            line_category: None,
        }
    }
}

/// A passage given by its readings (a `simulate` output; other fields are ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ReadingsPassage {
    #[schema(example = 40.0)]
    pub speed_mps: f64,
    /// reading[axle][pair] (N).
    pub pair_readings_n: Vec<Vec<f64>>,
    /// M_r per axle; when absent, the calibration's train type's.
    #[serde(default)]
    pub unsprung_mass_kg: Option<Vec<f64>>,
}

/// A passage given by raw pair signals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RawPassage {
    #[serde(flatten)]
    pub signals: Signals,
    #[serde(default)]
    pub unsprung_mass_kg: Option<Vec<f64>>,
}

/// A passage: its readings, or raw signals from which axles, speed and readings are found.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct AxleEstimate {
    /// P_dyn,w: the mean of the axle's readings (N).
    pub measured_n: f64,
    /// The static axle load estimate P_dyn,w − (M_r/M_s) P_dyn,s (N).
    pub estimate_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// n: the readings averaged.
    pub readings: usize,
    /// Spread of the readings along the site (diagnostic; it is dynamics already inside Std).
    pub readings_std_n: f64,
    pub unsprung_mass_kg: f64,
    /// M_r/M_s applied.
    pub mass_ratio: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit: Option<LimitCheck>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct VehicleEstimate {
    pub estimate_n: f64,
    pub min_n: f64,
    pub max_n: f64,
}

/// An estimate (INTERFACE.md `estimate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Estimate {
    pub estimator: Estimator,
    #[schema(example = 0.95)]
    pub confidence: f64,
    /// The normal quantile z used (1.96 for 95 %).
    pub z: f64,
    pub speed_mps: f64,
    pub axles: Vec<AxleEstimate>,
    /// Sum of the axles; its half-width from the calibration's covariance between axles.
    pub vehicle: VehicleEstimate,
    /// Axle positions from the leading one, when found from raw signals (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axle_positions_m: Option<Vec<f64>>,
    /// σ_m used (N).
    pub reading_noise_n: f64,
    pub calibration_speed_mps: f64,
    pub warnings: Vec<String>,
}

/// Φ⁻¹(p), the standard normal quantile (Acklam's rational approximation, relative error
/// < 1.2e-9 over (0, 1)).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let p_low = 0.02425;
    if p < p_low {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - p_low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// A passage reduced to what the estimators need.
struct Measured {
    speed_mps: f64,
    /// readings per axle (the pairs left out are dropped).
    readings: Vec<Vec<f64>>,
    unsprung_mass_kg: Option<Vec<f64>>,
    axle_positions_m: Option<Vec<f64>>,
    noise_from_signals: Option<f64>,
    warnings: Vec<String>,
}

fn measure(passage: &PassageInput) -> Result<Measured, InvalidInput> {
    match passage {
        PassageInput::Readings(p) => {
            if !p.speed_mps.is_finite() || p.speed_mps <= 0.0 || p.speed_mps > MAX_SPEED_MPS {
                return Err(InvalidInput::new(
                    "passage.speed_mps",
                    format!(
                        "must be a finite number greater than 0 and at most {MAX_SPEED_MPS} m/s"
                    ),
                ));
            }
            if p.pair_readings_n.is_empty() || p.pair_readings_n.len() > 64 {
                return Err(InvalidInput::new(
                    "passage.pair_readings_n",
                    "must list 1 to 64 axles",
                ));
            }
            for (j, r) in p.pair_readings_n.iter().enumerate() {
                if r.is_empty() || r.len() > 64 {
                    return Err(InvalidInput::new(
                        format!("passage.pair_readings_n[{j}]"),
                        "must hold 1 to 64 readings",
                    ));
                }
                if let Some(i) = r
                    .iter()
                    .position(|v| !v.is_finite() || v.abs() > MAX_READING_N)
                {
                    return Err(InvalidInput::new(
                        format!("passage.pair_readings_n[{j}][{i}]"),
                        format!("must be a finite number within ±{MAX_READING_N:e} N"),
                    ));
                }
            }
            Ok(Measured {
                speed_mps: p.speed_mps,
                readings: p.pair_readings_n.clone(),
                unsprung_mass_kg: p.unsprung_mass_kg.clone(),
                axle_positions_m: None,
                noise_from_signals: None,
                warnings: Vec::new(),
            })
        }
        PassageInput::Raw(raw) => {
            let r = read_signals(&raw.signals)?;
            Ok(Measured {
                speed_mps: r.speed_mps,
                readings: r
                    .readings_n
                    .iter()
                    .map(|a| a.iter().flatten().copied().collect())
                    .collect(),
                unsprung_mass_kg: raw.unsprung_mass_kg.clone(),
                axle_positions_m: Some(r.axle_positions_m),
                noise_from_signals: Some(r.reading_noise_n),
                warnings: r.warnings,
            })
        }
    }
}

fn check_calibration(cal: &Calibration) -> Result<(), InvalidInput> {
    let na = cal.static_n.len();
    let ok = na > 0
        && cal.mean_n.len() == na
        && cal.std_n.len() == na
        && cal.p_dyn_n.len() == na
        && cal.unsprung_mass_kg.len() == na
        && cal.samples_n.len() == na
        && cal
            .samples_n
            .iter()
            .all(|s| s.len() >= 2 && s.len() == cal.samples_n[0].len());
    if !ok {
        return Err(InvalidInput::new(
            "calibration",
            "is inconsistent: static_n, mean_n, std_n, p_dyn_n, unsprung_mass_kg and samples_n need one entry per axle",
        ));
    }
    let finite = cal
        .std_n
        .iter()
        .chain(&cal.p_dyn_n)
        .chain(&cal.unsprung_mass_kg)
        .all(|v| v.is_finite())
        && cal.samples_n.iter().flatten().all(|v| v.is_finite());
    if !finite
        || cal.unsprung_mass_kg.iter().any(|&m| m <= 0.0)
        || cal.std_n.iter().any(|&s| s < 0.0)
    {
        return Err(InvalidInput::new(
            "calibration",
            "holds a non-finite or negative value",
        ));
    }
    Ok(())
}

/// Estimates the static loads of a passage from a calibration.
pub fn estimate(
    cal: &Calibration,
    passage: &PassageInput,
    opts: EstimateOptions,
) -> Result<Estimate, InvalidInput> {
    check_calibration(cal)?;
    let c = opts.confidence;
    if !c.is_finite() || c <= 0.0 || c >= 1.0 {
        return Err(InvalidInput::new(
            "confidence",
            format!("must lie strictly between 0 and 1 (got {c})"),
        ));
    }
    if let Some(s) = opts.noise_n {
        require_non_negative("noise_n", s)?;
        if s > MAX_NOISE_N {
            return Err(InvalidInput::new(
                "noise_n",
                format!("must be at most {MAX_NOISE_N:e} N"),
            ));
        }
    }
    let z = normal_quantile(0.5 * (1.0 + c));
    let m = measure(passage)?;
    let na = m.readings.len();
    let mut warnings = m.warnings.clone();

    // Which calibration axle each passage axle is judged by, and M_r/M_s.
    let rows: Vec<usize> = match cal.method {
        CalibrationMethod::MovingMass => vec![0; na],
        CalibrationMethod::Vehicle => {
            if cal.static_n.len() != na {
                return Err(InvalidInput::new(
                    "passage",
                    format!(
                        "has {na} axles; the calibration's vehicle ({}) has {}",
                        cal.vehicle,
                        cal.static_n.len()
                    ),
                ));
            }
            (0..na).collect()
        }
    };
    let m_r: Vec<f64> = match &m.unsprung_mass_kg {
        Some(v) if v.len() == na => {
            if let Some(i) = v
                .iter()
                .position(|x| !x.is_finite() || *x <= 0.0 || *x > MAX_UNSPRUNG_MASS_KG)
            {
                return Err(InvalidInput::new(
                    format!("passage.unsprung_mass_kg[{i}]"),
                    format!("must be greater than 0 and at most {MAX_UNSPRUNG_MASS_KG:e} kg"),
                ));
            }
            v.clone()
        }
        Some(v) => {
            return Err(InvalidInput::new(
                "passage.unsprung_mass_kg",
                format!("needs one mass per axle: {na} axles, {} masses", v.len()),
            ));
        }
        None if cal.train_unsprung_mass_kg.len() == na => cal.train_unsprung_mass_kg.clone(),
        None => {
            return Err(InvalidInput::new(
                "passage.unsprung_mass_kg",
                format!(
                    "is needed: the passage has {na} axles and the calibration's train type {} has {}",
                    cal.vehicle,
                    cal.train_unsprung_mass_kg.len()
                ),
            ));
        }
    };
    let ratio: Vec<f64> = match cal.method {
        CalibrationMethod::MovingMass => {
            m_r.iter().map(|mr| mr / cal.unsprung_mass_kg[0]).collect()
        }
        CalibrationMethod::Vehicle => vec![1.0; na],
    };
    let noise = opts.noise_n.or(m.noise_from_signals).unwrap_or(0.0);

    if (m.speed_mps / cal.speed_mps - 1.0).abs() > 0.1 {
        warnings.push(format!(
            "the passage's speed {:.2} m/s is more than 10 % from the calibration's {:.2} m/s",
            m.speed_mps, cal.speed_mps
        ));
    }

    let mut axles = Vec::with_capacity(na);
    for j in 0..na {
        let r = &m.readings[j];
        let n = r.len();
        if n == 0 {
            return Err(InvalidInput::new(
                "passage",
                format!("axle {j} has no usable reading"),
            ));
        }
        let measured = r.iter().sum::<f64>() / n as f64;
        let spread = if n > 1 {
            (r.iter().map(|x| (x - measured).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let (p_s, std) = (cal.p_dyn_n[rows[j]], cal.std_n[rows[j]]);
        let k = ratio[j];
        let estimate = measured - k * p_s;
        let (min, max) = match opts.estimator {
            Estimator::Coherent => {
                let half = z * ((k * std).powi(2) + noise * noise / n as f64).sqrt();
                (estimate - half, estimate + half)
            }
            Estimator::PaperEq7 => (
                measured - k * (p_s - z * std),
                measured + k * (p_s + z * std),
            ),
        };
        let limit = opts.line_category.map(|category| {
            let limit_n = category.limit_n();
            let status = if max <= limit_n {
                LimitStatus::Within
            } else if min > limit_n {
                LimitStatus::Over
            } else {
                LimitStatus::PossiblyOver
            };
            LimitCheck {
                category,
                limit_n,
                status,
            }
        });
        axles.push(AxleEstimate {
            measured_n: measured,
            estimate_n: estimate,
            min_n: min,
            max_n: max,
            readings: n,
            readings_std_n: spread,
            unsprung_mass_kg: m_r[j],
            mass_ratio: k,
            limit,
        });
    }

    // Vehicle: Σ estimates; variance Σ_ij r_i r_j ρ_ij Std_i Std_j (+ Σ σ_m²/n_i), with ρ from the
    // calibration's samples and Std as stored.
    let corr = |a: usize, b: usize| {
        if a == b {
            return 1.0;
        }
        let (sa, sb) = (&cal.samples_n[a], &cal.samples_n[b]);
        let d = (sample_covariance(sa, sa) * sample_covariance(sb, sb)).sqrt();
        if d > 0.0 {
            sample_covariance(sa, sb) / d
        } else {
            0.0
        }
    };
    let mut var = 0.0;
    for i in 0..na {
        for j in 0..na {
            var += ratio[i]
                * ratio[j]
                * corr(rows[i], rows[j])
                * cal.std_n[rows[i]]
                * cal.std_n[rows[j]];
        }
        var += noise * noise / axles[i].readings as f64;
    }
    if opts.estimator == Estimator::PaperEq7 && axles.iter().any(|a| a.min_n > a.max_n) {
        warnings.push(
            "paper-eq7: the interval is inverted (its width is 2 (M_r/M_s) P_dyn,s and P_dyn,s < 0 here): \
             Eq. 7 as printed does not widen with Std"
                .into(),
        );
    }
    let sd = var.max(0.0).sqrt();
    let total: f64 = axles.iter().map(|a| a.estimate_n).sum();
    let vehicle = match opts.estimator {
        Estimator::Coherent => VehicleEstimate {
            estimate_n: total,
            min_n: total - z * sd,
            max_n: total + z * sd,
        },
        Estimator::PaperEq7 => {
            // Eq. 7's form at vehicle level: Σ P ∓ Σ r P_s + z σ_vehicle.
            let measured: f64 = axles.iter().map(|a| a.measured_n).sum();
            let shift: f64 = (0..na).map(|j| ratio[j] * cal.p_dyn_n[rows[j]]).sum();
            VehicleEstimate {
                estimate_n: total,
                min_n: measured - shift + z * sd,
                max_n: measured + shift + z * sd,
            }
        }
    };
    let numbers = axles
        .iter()
        .flat_map(|a| [a.measured_n, a.estimate_n, a.min_n, a.max_n])
        .chain([vehicle.estimate_n, vehicle.min_n, vehicle.max_n]);
    if numbers.into_iter().any(|x| !x.is_finite()) {
        return Err(InvalidInput::new(
            "passage",
            "gives an interval that is not a finite number: check the readings and masses",
        ));
    }
    Ok(Estimate {
        estimator: opts.estimator,
        confidence: c,
        z,
        speed_mps: m.speed_mps,
        axles,
        vehicle,
        axle_positions_m: m.axle_positions_m,
        reading_noise_n: noise,
        calibration_speed_mps: cal.speed_mps,
        warnings,
    })
}
