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
use crate::calibration::{Calibration, WheelStats};
use crate::stats::{lane_sum, normal_quantile, prediction_factor, standardized};
use railwim_model::InvalidInput;

/// The quantiles of an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Factors {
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

/// The gauge noise σ_m of a passage's readings (docs/model.md §5 "Gauge noise", §9): that of one
/// axle's reading and that of each rail's. At a two-rail site a reading is one rail's gauge pair
/// and an axle's reading the sum of both rails' at one position, so a given σ_m is each rail's
/// and the axle's is √2 σ_m (independent gauges); noise found in raw signals was measured on the
/// sums and on each rail's own pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GaugeNoise {
    pub axle_n: f64,
    /// Left, right (`Rail::index`).
    pub rails_n: [f64; 2],
}

impl GaugeNoise {
    pub fn of(
        given: Option<f64>,
        from_signals: Option<f64>,
        rails_from_signals: Option<[f64; 2]>,
        two_rail: bool,
    ) -> Self {
        match given {
            Some(s) => Self {
                axle_n: if two_rail {
                    s * std::f64::consts::SQRT_2
                } else {
                    s
                },
                rails_n: [s; 2],
            },
            None => {
                let axle_n = from_signals.unwrap_or(0.0);
                Self {
                    axle_n,
                    rails_n: rails_from_signals.unwrap_or([axle_n / std::f64::consts::SQRT_2; 2]),
                }
            }
        }
    }
}

/// The per-row statistics an estimator reads, borrowed from a calibration: its axles' (any
/// calibration), or one rail's wheels' (a two-rail one), so that every per-axle estimator applies
/// to a wheel unchanged and a two-rail estimate copies nothing of the calibration.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rows<'a> {
    /// P_dyn,s per row (N).
    pub p_dyn_n: &'a [f64],
    /// Std per row (N).
    pub std_n: &'a [f64],
    /// samples_n[row][profile] (N).
    pub samples_n: &'a [Vec<f64>],
}

impl<'a> Rows<'a> {
    /// A calibration's axles (for a two-rail calibration, the sums of the two wheels).
    pub fn axles(cal: &'a Calibration) -> Self {
        Self {
            p_dyn_n: &cal.p_dyn_n,
            std_n: &cal.std_n,
            samples_n: &cal.samples_n,
        }
    }

    /// One rail's wheels of a two-rail calibration.
    pub fn wheels(w: &'a WheelStats) -> Self {
        Self {
            p_dyn_n: &w.p_dyn_n,
            std_n: &w.std_n,
            samples_n: &w.samples_n,
        }
    }
}

/// One axle's (estimate, min, max): the static load P_dyn,w − r P_dyn,s and its interval.
pub(crate) fn axle_interval(
    cal: Rows<'_>,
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
            let half = f.k
                * ((r * std).powi(2) + noise_n * noise_n / a.readings as f64 + a.impact_var_n2)
                    .sqrt();
            (estimate - half, estimate + half)
        }
        Estimator::PaperEq7 => (
            measured - r * (p_s - f.z * std),
            measured + r * (p_s + f.z * std),
        ),
    };
    (estimate, min, max)
}

/// One axle's (or wheel's) part in the variance of a weighted sum of estimates (a running gear,
/// a vehicle, a train; a side-to-side difference Q_L − Q_R with weights +1 and −1): the samples
/// and Std of the calibration row it is judged by, its M_r/M_s, its σ_m²/n, its weight in the
/// sum, and its estimate with the two numbers Eq. 7's form needs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Term<'a> {
    /// (which set of samples, which of its rows): the same key must mean the same samples, and
    /// correlates 1 with itself. The caller numbers the sets (a calibration's axles, each rail's
    /// wheels, each vehicle's).
    pub key: (usize, usize),
    /// The term's weight w in the sum Σ w Q (1 for a total; ±1 for a side-to-side difference).
    pub weight: f64,
    /// The row's samples [`standardized`] (`None` when they do not vary): a pair's sample
    /// correlation is then one dot product.
    pub z: Option<&'a [f64]>,
    pub std_n: f64,
    pub mass_ratio: f64,
    pub noise_var: f64,
    pub measured_n: f64,
    /// r P_dyn,s.
    pub shift_n: f64,
    pub estimate_n: f64,
}

impl<'a> Term<'a> {
    /// Axle `a` of a passage judged by the rows `cal` of a calibration (known to the sum as
    /// calibration `which`), standardized once in `z`.
    pub fn new(
        which: usize,
        cal: Rows<'_>,
        z: &'a Standardized,
        a: &AxleReading,
        estimate_n: f64,
        noise_n: f64,
    ) -> Self {
        Self {
            key: (which, a.row),
            weight: 1.0,
            z: z.row(a.row),
            std_n: cal.std_n[a.row],
            mass_ratio: a.mass_ratio,
            noise_var: noise_n * noise_n / a.readings as f64 + a.impact_var_n2,
            measured_n: a.measured_n,
            shift_n: a.mass_ratio * cal.p_dyn_n[a.row],
            estimate_n,
        }
    }

    /// The same term with weight `w` in the sum.
    pub fn weighted(self, w: f64) -> Self {
        Self { weight: w, ..self }
    }
}

/// The variance of a weighted sum of estimates: Σ_ij w_i w_j r_i r_j ρ_ij Std_i Std_j +
/// Σ w_i² σ_m²/n_i (w = 1 for a total), with ρ
/// the sample correlation of the two axles' samples, paired profile by profile (the terms' samples
/// must come from calibrations on the same profiles), and Std as stored. With Std the samples'
/// own, the double sum is the sample variance of Σ r_i D_i over the same N profiles, so
/// coherent's k holds for the sum as it does for one axle.
pub(crate) fn sum_variance(terms: &[Term<'_>]) -> f64 {
    sum_variances(terms, None).0
}

/// [`sum_variance`] of the terms and, in the same pass when `shift` is given, of the same terms
/// with weights w − shift: a side-to-side ratio's linearisation reweights ΔQ's wheels so
/// (docs/model.md §9), and both variances then cost one pass over the profiles.
pub(crate) fn sum_variances(terms: &[Term<'_>], shift: Option<f64>) -> (f64, f64) {
    // With each row's samples standardized (once per calibration row, not once per sum) to z of
    // unit length, ρ_ij = z_i · z_j and ρ_ii = 1, so the double sum Σ_ij a_i a_j ρ_ij,
    // a = w r Std, is ‖Σ_i a_i z_i‖²: one pass over the profiles per term instead of one per pair
    // (a two-rail vehicle's ΔQ has 8 terms: 8 passes, not 28; a 600-axle train 600, not 180,000),
    // and terms of one row add up in it as their weights do. A row whose samples do not vary
    // correlates with nothing: its terms' Σ a adds (Σ a)². The shifted sum has b = (w − shift)
    // r Std in place of a.
    let shifted = shift.is_some();
    let shift = shift.unwrap_or(0.0);
    let n = terms
        .iter()
        .filter_map(|t| t.z.map(<[f64]>::len))
        .max()
        .unwrap_or(0);
    SUMS.with_borrow_mut(|buf| {
        // Σ a z and Σ b z profile by profile, each in its own run of numbers (so that each loop
        // below is one vectorizable stream).
        buf.clear();
        buf.resize(2 * n, 0.0);
        let (plain, reweighted) = buf.split_at_mut(n);
        let mut fixed: Vec<((usize, usize), [f64; 2])> = Vec::new();
        let mut noise = [0.0; 2];
        for t in terms {
            let w = [t.weight, t.weight - shift];
            let a = [w[0] * t.mass_ratio * t.std_n, w[1] * t.mass_ratio * t.std_n];
            match t.z {
                Some(z) => {
                    plain.iter_mut().zip(z).for_each(|(s, v)| *s += a[0] * v);
                    if shifted {
                        reweighted
                            .iter_mut()
                            .zip(z)
                            .for_each(|(s, v)| *s += a[1] * v);
                    }
                }
                None => match fixed.iter_mut().find(|k| k.0 == t.key) {
                    Some(k) => {
                        k.1[0] += a[0];
                        k.1[1] += a[1];
                    }
                    None => fixed.push((t.key, a)),
                },
            }
            noise[0] += w[0] * w[0] * t.noise_var;
            noise[1] += w[1] * w[1] * t.noise_var;
        }
        let var = |i: usize, sums: &[f64]| {
            let v = lane_sum(sums, |s| s * s) + fixed.iter().map(|k| k.1[i] * k.1[i]).sum::<f64>();
            (v + noise[i]).max(0.0)
        };
        (
            var(0, plain),
            if shifted { var(1, reweighted) } else { 0.0 },
        )
    })
}

thread_local! {
    /// The per-profile sums of [`sum_variances`], kept between calls: an estimate forms many sums
    /// (a two-rail vehicle seven side-to-side differences, each with its ratio's), and each would
    /// otherwise allocate and free its own.
    static SUMS: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The interval of a weighted sum of estimates whose standard deviation is `sd`: coherent's
/// Σ w estimates ± k sd, or Eq. 7's form Σ w P ∓ Σ w r P_s + z sd.
pub(crate) fn sum_interval(
    terms: &[Term<'_>],
    sd: f64,
    estimator: Estimator,
    f: Factors,
) -> VehicleEstimate {
    let total: f64 = terms.iter().map(|t| t.weight * t.estimate_n).sum();
    match estimator {
        Estimator::Coherent => VehicleEstimate {
            estimate_n: total,
            min_n: total - f.k * sd,
            max_n: total + f.k * sd,
            side_to_side: None,
        },
        Estimator::PaperEq7 => {
            let measured: f64 = terms.iter().map(|t| t.weight * t.measured_n).sum();
            let shift: f64 = terms.iter().map(|t| t.weight * t.shift_n).sum();
            VehicleEstimate {
                estimate_n: total,
                min_n: measured - shift + f.z * sd,
                max_n: measured + shift + f.z * sd,
                side_to_side: None,
            }
        }
    }
}

/// The vehicle: Σ estimates, its variance [`sum_variance`] over the vehicle's axles with the one
/// calibration's covariance between them.
pub(super) fn vehicle_interval(
    cal: Rows<'_>,
    z: &Standardized,
    axles: &[AxleReading],
    estimates_n: &[f64],
    estimator: Estimator,
    f: Factors,
    noise_n: f64,
) -> VehicleEstimate {
    let terms: Vec<Term<'_>> = axles
        .iter()
        .zip(estimates_n)
        .map(|(a, &e)| Term::new(0, cal, z, a, e, noise_n))
        .collect();
    sum_interval(&terms, sum_variance(&terms).sqrt(), estimator, f)
}

/// A calibration's sample rows, each [`standardized`] once: what every [`Term`] of the
/// calibration points into, so that sums over the same rows (an axle, a gear, a vehicle, their
/// side-to-side differences) do not standardize them again.
#[derive(Debug, Clone)]
pub(crate) struct Standardized(Vec<Option<Vec<f64>>>);

impl Standardized {
    /// The samples of the rows `cal` (a calibration's axles, or one rail's wheels).
    pub fn of(cal: Rows<'_>) -> Self {
        Self(cal.samples_n.iter().map(|x| standardized(x)).collect())
    }

    /// Row `row`, `None` when its samples do not vary (or there is no such row).
    pub fn row(&self, row: usize) -> Option<&[f64]> {
        self.0.get(row).and_then(|z| z.as_deref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::sample_std;

    /// With Std the samples' own, the double sum of [`sum_variance`] is the sample variance of
    /// Σ w r D over the same profiles (a second method: the sum formed profile by profile), noise
    /// added; a repeated key adds its weights, a row that does not vary adds nothing.
    #[test]
    fn sum_variance_is_the_sample_variance_of_the_weighted_sum_over_the_profiles() {
        let rows: [[f64; 7]; 4] = [
            [10.0, -3.0, 4.5, 8.0, -7.5, 2.0, 1.0],
            [2.0, 1.5, -4.0, 6.0, -2.0, 3.5, -1.0],
            [-5.0, 9.0, 0.5, -1.5, 4.0, -6.0, 2.5],
            [3.0; 7],
        ];
        let z = Standardized(rows.iter().map(|r| standardized(r)).collect());
        let term = |row: usize, weight: f64, mass_ratio: f64, noise_var: f64| Term {
            key: (0, row),
            weight,
            z: z.row(row),
            std_n: sample_std(&rows[row]),
            mass_ratio,
            noise_var,
            measured_n: 0.0,
            shift_n: 0.0,
            estimate_n: 0.0,
        };
        let terms = [
            term(0, 1.0, 0.9, 4.0),
            term(1, -1.0, 1.1, 1.0),
            term(2, 1.0, 0.7, 0.0),
            term(1, 1.0, 0.5, 2.0),
            term(3, -1.0, 1.0, 3.0),
        ];
        let summed: Vec<f64> = (0..7)
            .map(|p| {
                terms
                    .iter()
                    .map(|t| t.weight * t.mass_ratio * rows[t.key.1][p])
                    .sum()
            })
            .collect();
        let noise: f64 = terms
            .iter()
            .map(|t| t.weight * t.weight * t.noise_var)
            .sum();
        let expected = sample_std(&summed).powi(2) + noise;
        let got = sum_variance(&terms);
        assert!(
            (got - expected).abs() < 1e-12 * expected,
            "{got} vs {expected}"
        );
        // The shifted pass is the plain variance of the reweighted terms (w − shift), and its
        // first number the unshifted one.
        let shift = 0.3;
        let reweighted: Vec<Term<'_>> =
            terms.iter().map(|t| t.weighted(t.weight - shift)).collect();
        let (plain, shifted) = sum_variances(&terms, Some(shift));
        let expected_shifted = sum_variance(&reweighted);
        assert!((plain - got).abs() < 1e-12 * got);
        assert!(
            (shifted - expected_shifted).abs() < 1e-12 * expected_shifted,
            "{shifted} vs {expected_shifted}"
        );
        // A stored Std on a row that does not vary still counts, uncorrelated with the rest.
        let lone = [
            Term {
                std_n: 2.0,
                ..term(3, 1.0, 1.5, 0.0)
            },
            Term {
                std_n: 2.0,
                ..term(3, 1.0, 0.5, 0.0)
            },
        ];
        assert!((sum_variance(&lone) - 16.0).abs() < 1e-12);
    }
}
