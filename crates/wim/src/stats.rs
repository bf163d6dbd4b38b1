//! The statistics the method needs, in one place: sample moments of the calibration's profiles
//! and the quantiles of its intervals (docs/model.md §7). Quantiles come from `statrs`.

use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// The arithmetic mean (NaN for an empty slice).
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Standard deviation with the n − 1 divisor (docs/model.md §7.2); 0 below two values.
pub fn sample_std(x: &[f64]) -> f64 {
    sample_covariance(x, x).sqrt()
}

/// Covariance with the n − 1 divisor; 0 below two pairs.
pub fn sample_covariance(x: &[f64], y: &[f64]) -> f64 {
    let (mx, my) = (mean(x), mean(y));
    let n = x.len().min(y.len());
    if n < 2 {
        return 0.0;
    }
    x.iter()
        .zip(y)
        .map(|(a, b)| (a - mx) * (b - my))
        .sum::<f64>()
        / (n - 1) as f64
}

/// The sample correlation of `x` and `y`; 0 when either does not vary.
pub fn sample_correlation(x: &[f64], y: &[f64]) -> f64 {
    let d = (sample_covariance(x, x) * sample_covariance(y, y)).sqrt();
    if d > 0.0 {
        sample_covariance(x, y) / d
    } else {
        0.0
    }
}

/// `x` centred and scaled to unit length, so that the sample correlation of two such vectors is
/// their dot product; `None` when `x` does not vary (or has under two values).
pub fn standardized(x: &[f64]) -> Option<Vec<f64>> {
    if x.len() < 2 {
        return None;
    }
    let m = lane_sum(x, |v| v) / x.len() as f64;
    let ss = lane_sum(x, |v| (v - m) * (v - m));
    (ss > 0.0).then(|| {
        let s = ss.sqrt().recip();
        x.iter().map(|v| (v - m) * s).collect()
    })
}

/// Σ f(x) in four interleaved partial sums: independent additions, which the compiler can keep
/// in flight together (one chained sum waits on every addition before it).
pub(crate) fn lane_sum(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0; 4];
    let mut chunks = x.chunks_exact(4);
    for c in &mut chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += f(v);
        }
    }
    let tail: f64 = chunks.remainder().iter().map(|&v| f(v)).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Φ⁻¹(p), the standard normal quantile; NaN unless 0 < p < 1.
pub fn normal_quantile(p: f64) -> f64 {
    if p > 0.0 && p < 1.0 {
        Normal::standard().inverse_cdf(p)
    } else {
        f64::NAN
    }
}

/// The most degrees of freedom [`t_quantile`] answers for: statrs's inverse (through the
/// regularized incomplete beta) agrees with the asymptotic expansion to 1e-12 up to 2e4 and then
/// loses accuracy (3e-7 at 5e4, 0.13 at 1e7). A calibration has at most
/// `calibration::MAX_PROFILES` − 1.
pub const MAX_T_DOF: f64 = 2e4;

/// t⁻¹_ν(p), the quantile of Student's t with ν degrees of freedom; NaN unless 0 < p < 1 and
/// 0 < ν ≤ [`MAX_T_DOF`].
pub fn t_quantile(p: f64, dof: f64) -> f64 {
    match StudentsT::new(0.0, 1.0, dof) {
        Ok(t) if p > 0.0 && p < 1.0 && dof <= MAX_T_DOF => t.inverse_cdf(p),
        _ => f64::NAN,
    }
}

/// The two-sided prediction-interval factor for one new draw of a normal variable whose mean and
/// standard deviation are estimated from `n` samples: k = t_{n−1,(1+c)/2} √(1 + 1/n)
/// (docs/model.md §7.3). `None` below two samples (t with 0 degrees of freedom is undefined),
/// above `MAX_T_DOF` + 1, and for a confidence outside (0, 1).
pub fn prediction_factor(confidence: f64, n: u32) -> Option<f64> {
    if n < 2 || !(confidence > 0.0 && confidence < 1.0) {
        return None;
    }
    let n = f64::from(n);
    let t = t_quantile(0.5 * (1.0 + confidence), n - 1.0);
    (!t.is_nan()).then(|| t * (1.0 + 1.0 / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardized_dot_products_are_the_sample_correlations() {
        let x = [1.0, 4.0, 2.5, 8.0, -3.0];
        let y = [2.0, 3.5, 2.0, 9.5, -1.0];
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let (Some(zx), Some(zy)) = (standardized(&x), standardized(&y)) else {
            panic!("x and y vary")
        };
        assert!((dot(&zx, &zy) - sample_correlation(&x, &y)).abs() < 1e-14);
        assert!((dot(&zx, &zx) - 1.0).abs() < 1e-14);
        assert_eq!(standardized(&[5.0; 5]), None);
        assert_eq!(standardized(&[5.0]), None);
    }

    /// Published values (e.g. NIST/SEMATECH e-Handbook, Tables 1.3.6.7.1 and 1.3.6.7.2; any
    /// printed t table agrees to the digits given).
    #[test]
    fn quantiles_match_the_tables() {
        for (p, z) in [
            (0.975, 1.959_964),
            (0.995, 2.575_829),
            (0.95, 1.644_854),
            (0.001, -3.090_232),
        ] {
            assert!((normal_quantile(p) - z).abs() < 1e-6, "z({p})");
        }
        assert!(normal_quantile(0.5).abs() < 1e-12);
        for (p, dof, t) in [
            (0.975, 49.0, 2.009_575),
            (0.975, 9.0, 2.262_157),
            (0.975, 1.0, 12.706_205),
            (0.995, 9.0, 3.249_836),
            (0.95, 30.0, 1.697_261),
        ] {
            assert!((t_quantile(p, dof) - t).abs() < 1e-6, "t({p}, {dof})");
        }
        // At the most degrees of freedom a calibration has, against the asymptotic expansion
        // (Abramowitz & Stegun 26.7.5, three terms: its remainder is below 1e-15 here).
        let (z, nu) = (1.959_963_984_540_054_f64, 9999.0);
        let expansion = z
            + (z.powi(3) + z) / (4.0 * nu)
            + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * nu * nu);
        assert!((t_quantile(0.975, nu) - expansion).abs() < 1e-10);
        assert!((normal_quantile(0.975) - z).abs() < 1e-15);
        assert!(t_quantile(0.975, 1e7).is_nan());
        for bad in [0.0, 1.0, -0.1, f64::NAN] {
            assert!(normal_quantile(bad).is_nan() && t_quantile(bad, 5.0).is_nan());
        }
        assert!(t_quantile(0.975, 0.0).is_nan());
    }

    #[test]
    fn prediction_factor_is_t_times_the_root_of_one_plus_one_over_n() {
        let k50 = prediction_factor(0.95, 50).unwrap();
        assert!((k50 - 2.009_575 * (1.02_f64).sqrt()).abs() < 1e-6);
        assert!((k50 - 2.0296).abs() < 5e-5, "{k50}");
        let k10 = prediction_factor(0.95, 10).unwrap();
        assert!((k10 - 2.262_157 * (1.1_f64).sqrt()).abs() < 1e-6);
        assert!((k10 - 2.3725).abs() < 1e-4, "{k10}");
        assert_eq!(prediction_factor(0.95, 1), None);
        assert_eq!(prediction_factor(0.95, 0), None);
        assert_eq!(prediction_factor(1.0, 50), None);
        assert_eq!(prediction_factor(0.95, 1_000_000), None);
    }

    #[test]
    fn moments_use_the_n_minus_1_divisor() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let y = [2.0, 1.0, 4.0, 3.0];
        assert_eq!(mean(&x), 2.5);
        assert!((sample_std(&x) - (5.0_f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!((sample_covariance(&x, &y) - 1.0).abs() < 1e-15);
        assert!((sample_correlation(&x, &y) - 0.6).abs() < 1e-15);
        assert!((sample_correlation(&x, &x) - 1.0).abs() < 1e-15);
        assert_eq!(sample_correlation(&x, &[5.0; 4]), 0.0);
        assert_eq!(sample_std(&[3.0]), 0.0);
    }
}
