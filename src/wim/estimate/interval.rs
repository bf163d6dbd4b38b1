//! The named estimators (docs/model.md §7.3): the interval of one axle, and the vehicle total's
//! with the calibration's covariance between axles.
//!
//! `coherent` is a prediction interval. A passage's P_dyn,w = Q + r D with D a new draw of the
//! calibration's N(μ, σ²), estimated by the N profiles' mean P_dyn,s + Q_cal and Std; so
//! Q − (P_dyn,w − r P_dyn,s) = −r (D − D̄) has variance r² σ² (1 + 1/N), and with σ estimated by
//! Std, (D − D̄)/(Std √(1 + 1/N)) is Student t with N − 1 degrees of freedom. The factor is
//! k = t_{N−1,(1+c)/2} √(1 + 1/N); the gauge noise σ_m²/n joins under the same root
//! (docs/validation.md says why k multiplies the whole root). `paper-eq7` keeps Eq. 7 exactly as
//! printed, with z = Φ⁻¹((1 + c)/2).

use super::passage::AxleReading;
use super::{Estimator, VehicleEstimate};
use crate::model::InvalidInput;
use crate::wim::calibration::Calibration;
use crate::wim::stats::{normal_quantile, prediction_factor, sample_correlation};

/// The quantiles of an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Factors {
    /// z = Φ⁻¹((1 + c)/2).
    pub z: f64,
    /// The factor of the estimator's half-width: coherent's k, or z for paper-eq7.
    pub k: f64,
}

impl Factors {
    /// `confidence` is already checked to lie in (0, 1).
    pub fn new(
        cal: &Calibration,
        estimator: Estimator,
        confidence: f64,
    ) -> Result<Self, InvalidInput> {
        let z = normal_quantile(0.5 * (1.0 + confidence));
        let k = match estimator {
            Estimator::PaperEq7 => z,
            Estimator::Coherent => {
                prediction_factor(confidence, cal.profiles).ok_or_else(|| {
                    InvalidInput::new(
                        "calibration.profiles",
                        format!(
                            "is {}: a prediction interval needs a Std from at least 2 profiles \
                         (Student t with N − 1 = 0 degrees of freedom is undefined); calibrate \
                         with more profiles (the paper uses 50)",
                            cal.profiles
                        ),
                    )
                })?
            }
        };
        Ok(Self { z, k })
    }
}

/// One axle's (estimate, min, max): the static load P_dyn,w − r P_dyn,s and its interval.
pub(super) fn axle_interval(
    cal: &Calibration,
    a: &AxleReading,
    estimator: Estimator,
    f: Factors,
    noise_n: f64,
) -> (f64, f64, f64) {
    let (p_s, std) = (cal.p_dyn_n[a.row], cal.std_n[a.row]);
    let r = a.mass_ratio;
    let measured = a.measured_n;
    let estimate = measured - r * p_s;
    let (min, max) = match estimator {
        Estimator::Coherent => {
            let half = f.k * ((r * std).powi(2) + noise_n * noise_n / a.readings as f64).sqrt();
            (estimate - half, estimate + half)
        }
        Estimator::PaperEq7 => (
            measured - r * (p_s - f.z * std),
            measured + r * (p_s + f.z * std),
        ),
    };
    (estimate, min, max)
}

/// The vehicle: Σ estimates; variance Σ_ij r_i r_j ρ_ij Std_i Std_j + Σ σ_m²/n_i, with ρ from
/// the calibration's samples and Std as stored. With Std the samples' own, Σ r_i r_j ρ_ij Std_i
/// Std_j is the sample variance of Σ r_i D_i over the same N profiles, so coherent's k holds
/// for the total as it does for one axle.
pub(super) fn vehicle_interval(
    cal: &Calibration,
    axles: &[AxleReading],
    estimates_n: &[f64],
    estimator: Estimator,
    f: Factors,
    noise_n: f64,
) -> VehicleEstimate {
    let corr = |a: usize, b: usize| {
        if a == b {
            1.0
        } else {
            sample_correlation(&cal.samples_n[a], &cal.samples_n[b])
        }
    };
    let mut var = 0.0;
    for ai in axles {
        for aj in axles {
            var += ai.mass_ratio
                * aj.mass_ratio
                * corr(ai.row, aj.row)
                * cal.std_n[ai.row]
                * cal.std_n[aj.row];
        }
        var += noise_n * noise_n / ai.readings as f64;
    }
    let sd = var.max(0.0).sqrt();
    let total: f64 = estimates_n.iter().sum();
    match estimator {
        Estimator::Coherent => VehicleEstimate {
            estimate_n: total,
            min_n: total - f.k * sd,
            max_n: total + f.k * sd,
        },
        Estimator::PaperEq7 => {
            // Eq. 7's form at vehicle level: Σ P ∓ Σ r P_s + z σ_vehicle.
            let measured: f64 = axles.iter().map(|a| a.measured_n).sum();
            let shift: f64 = axles
                .iter()
                .map(|a| a.mass_ratio * cal.p_dyn_n[a.row])
                .sum();
            VehicleEstimate {
                estimate_n: total,
                min_n: measured - shift + f.z * sd,
                max_n: measured + shift + f.z * sd,
            }
        }
    }
}
