//! Wheel–rail contact: linearised Hertz (docs/model.md §3, paper Eq. 3).

/// Equivalent radius of curvature that reproduces both K_h,est values of the paper (docs/model.md §3).
pub const DEFAULT_EQUIVALENT_RADIUS_M: f64 = 0.3543;
/// Wheel and rail steel (paper §3.3).
pub const STEEL_YOUNGS_MODULUS_PA: f64 = 2.0e11;
pub const STEEL_POISSON_RATIO: f64 = 0.3;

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

/// The contact stiffness of an axle in the one-beam model: its two wheels' Hertz springs in
/// parallel ("×2 for an axle of the full-track model", docs/model.md §3). `wheel_loads_n` are the two
/// static wheel loads; an axle load split evenly gives exactly 2 K_h(Q/2).
pub fn axle_contact_stiffness(wheel_loads_n: [f64; 2]) -> f64 {
    wheel_loads_n
        .iter()
        .map(|&q| {
            hertz_stiffness(
                q,
                DEFAULT_EQUIVALENT_RADIUS_M,
                STEEL_YOUNGS_MODULUS_PA,
                STEEL_POISSON_RATIO,
            )
        })
        .sum()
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
    fn an_axle_is_two_wheels_in_parallel() {
        let k = axle_contact_stiffness([65_000.0, 65_000.0]);
        assert!((k - 2.0 * hertz_stiffness(65_000.0, 0.3543, 2.0e11, 0.3)).abs() < 1e-3);
    }
}
