//! Wheel–rail contact: linearised Hertz (docs/model.md §3, paper Eq. 3).

/// Equivalent radius of curvature that reproduces both K_h,est values of the paper (docs/model.md §3).
pub const DEFAULT_EQUIVALENT_RADIUS_M: f64 = 0.3543;
/// Wheel and rail steel (paper §3.3).
pub const STEEL_YOUNGS_MODULUS_PA: f64 = 2.0e11;
pub const STEEL_POISSON_RATIO: f64 = 0.3;
/// The lateral semi-spacing b₀ of a wheelset's two contact points (m): where the wheel forces act
/// about the track centre line in the two-rail model (docs/model.md §9).
pub const WHEEL_CONTACT_SEMI_SPACING_M: f64 = 0.75;

/// The linearised Hertz stiffness of one wheel under static wheel load `wheel_load_n` (N/m):
/// K_h = (3 r_eq Q_w E² / (2(1−ν²)²))^⅓ (paper Eq. 3).
pub fn hertz_stiffness(
    wheel_load_n: f64,
    equivalent_radius_m: f64,
    youngs_modulus_pa: f64,
    poisson: f64,
) -> f64 {
    let e2 = youngs_modulus_pa * youngs_modulus_pa;
    let d = 2.0 * (1.0 - poisson * poisson).powi(2);
    (3.0 * equivalent_radius_m * wheel_load_n * e2 / d).cbrt()
}

/// The contact stiffness of one wheel under its static wheel load `wheel_load_n` (N/m): the
/// linearised Hertz spring with the default r_eq and steel (docs/model.md §3). An axle of the
/// one-beam model has its two wheels' springs in parallel ("×2 for an axle of the full-track
/// model"); the two-rail model (§9) takes them one by one.
pub fn wheel_contact_stiffness(wheel_load_n: f64) -> f64 {
    hertz_stiffness(
        wheel_load_n,
        DEFAULT_EQUIVALENT_RADIUS_M,
        STEEL_YOUNGS_MODULUS_PA,
        STEEL_POISSON_RATIO,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_the_papers_k_h_est_values() {
        // Paper §4 / Table 4: K_h,est = 1.186e6 kN/m (Alfa Pendular, 65 kN per wheel) and
        // 1.401e6 kN/m (freight wagon, 107 kN per wheel).
        let alfa = hertz_stiffness(65_000.0, DEFAULT_EQUIVALENT_RADIUS_M, 2.0e11, 0.3);
        let wagon = hertz_stiffness(107_000.0, DEFAULT_EQUIVALENT_RADIUS_M, 2.0e11, 0.3);
        assert!((alfa / 1.186e9 - 1.0).abs() < 5e-4, "{alfa}");
        assert!((wagon / 1.401e9 - 1.0).abs() < 5e-4, "{wagon}");
    }

    #[test]
    fn table_4_dynamic_values_follow_the_cube_root_law() {
        // Table 4's K_h,din± are Eq. 3 at other loads: K ∝ Q^⅓, so the load that gives the
        // freight wagon's class-1 K_h,din+ = 1.442e6 kN/m is 107 kN · (1.442/1.401)³.
        let q = 107_000.0 * (1.442_f64 / 1.401).powi(3);
        let k = hertz_stiffness(q, DEFAULT_EQUIVALENT_RADIUS_M, 2.0e11, 0.3);
        assert!((k / 1.442e9 - 1.0).abs() < 5e-4);
    }

    #[test]
    fn a_wheel_takes_the_default_radius_and_steel() {
        // The paper's Alfa Pendular wheel (65 kN): K_h,est = 1.186e6 kN/m (paper §4).
        let k = wheel_contact_stiffness(65_000.0);
        assert!((k / 1.186e9 - 1.0).abs() < 5e-4, "{k}");
        // K ∝ Q^⅓: eight times the load, twice the stiffness.
        let k8 = wheel_contact_stiffness(8.0 * 65_000.0);
        assert!((k8 / (2.0 * k) - 1.0).abs() < 1e-12);
    }
}
