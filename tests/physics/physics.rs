//! The physics engine against independent truths (docs/model.md §1–6): residue solutions of the
//! Winkler beam, Zimmermann/Hetényi, a second quadrature, conservation laws and the paper.

use crate::common;

use std::f64::consts::PI;

use common::{Winkler, gauss_legendre, zimmermann};
use num_complex::Complex64 as C;
use railwim::model::interaction::PassageSetup;
use railwim::model::site::{ReadingModel, Site, SiteInput};
use railwim::model::track::{
    BallastInput, FoundationInput, MovingReceptance, Quantity, SpectralGrid, Track, TrackInput,
};
use railwim::model::unevenness::{HarmonicInput, Profile, Spectrum, class_std, psd};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};

fn winkler_track() -> (Track, Winkler) {
    let input = TrackInput::winkler(FoundationInput::default());
    let t = Track::from_input(&input).unwrap();
    let (kf, cf) = t.foundation.unwrap();
    let w = Winkler {
        ei: t.bending_stiffness,
        m: t.rail_mass,
        kf,
        cf,
    };
    (t, w)
}

fn rel(a: C, b: C, scale: f64) -> f64 {
    (a - b).norm() / scale
}

#[test]
fn winkler_moving_load_receptance_matches_residues() {
    let (track, w) = winkler_track();
    let v_cr = w.critical_speed();
    let xis = [-4.0, -1.3, -0.4, 0.0, 0.3, 1.1, 2.9, 6.0];
    for &v in &[0.0, 25.0, 60.0, 0.5 * v_cr, 0.7 * v_cr] {
        for &f in &[0.0, 8.0, 40.0, 90.0] {
            let omega = 2.0 * PI * f;
            let fine = MovingReceptance::new(&track, v, SpectralGrid::FINE, omega, omega);
            let passage = MovingReceptance::new(&track, v, SpectralGrid::PASSAGE, omega, omega);
            let u_direct = fine.at(Quantity::Displacement, omega, &xis);
            let s_direct = fine.at(Quantity::Shear, omega, &xis);
            let u_field = passage.field(Quantity::Displacement, omega);
            let s_field = passage.field(Quantity::Shear, omega);
            let u0 = w.response(omega, v, 0.0).0.norm();
            for (i, &xi) in xis.iter().enumerate() {
                let (u, s) = w.response(omega, v, xi);
                let ctx = format!("v={v:.1} f={f} xi={xi}");
                // 0.5 % is the bar; the fine grid does far better.
                assert!(
                    rel(u_direct[i], u, u0) < 1e-5,
                    "U direct {ctx}: {} vs {u}",
                    u_direct[i]
                );
                assert!(
                    rel(u_field.at(xi), u, u0) < 1e-4,
                    "U field {ctx}: {} vs {u}",
                    u_field.at(xi)
                );
                if xi != 0.0 {
                    // Shear is of order ½ beside the load; at ξ = 0 the residue sums are not
                    // defined (the step), the mean of the sides is tested below.
                    assert!(
                        rel(s_direct[i], s, 0.5) < 1e-4,
                        "V direct {ctx}: {} vs {s}",
                        s_direct[i]
                    );
                    assert!(
                        rel(s_field.at(xi), s, 0.5) < 1e-3,
                        "V field {ctx}: {} vs {s}",
                        s_field.at(xi)
                    );
                }
            }
            // At the load the shear reported is the mean of the two sides.
            let e = 1e-7;
            let mean = 0.5 * (w.response(omega, v, -e).1 + w.response(omega, v, e).1);
            let at0 = fine.at(Quantity::Shear, omega, &[0.0])[0];
            assert!(
                rel(at0, mean, 0.5) < 1e-4,
                "V(0) v={v} f={f}: {at0} vs {mean}"
            );
            // And the step across it is the unit load: V(0⁻) − V(0⁺) = 1.
            let jump = fine.at(Quantity::Shear, omega, &[-1e-6])[0]
                - fine.at(Quantity::Shear, omega, &[1e-6])[0];
            assert!((jump - C::new(1.0, 0.0)).norm() < 1e-3, "jump {jump}");
        }
    }
}

#[test]
fn a_damped_track_deflects_more_behind_a_moving_load() {
    let (track, _) = winkler_track();
    let r = MovingReceptance::new(&track, 150.0, SpectralGrid::FINE, 0.0, 0.0);
    let u = r.at(Quantity::Displacement, 0.0, &[-0.8, 0.8]);
    assert!(u[0].re > u[1].re, "behind {} ahead {}", u[0], u[1]);
}

#[test]
fn winkler_critical_speed_is_the_closed_form() {
    let (track, w) = winkler_track();
    let got = track.critical_speed();
    assert!(
        (got / w.critical_speed() - 1.0).abs() < 1e-6,
        "{got} vs {}",
        w.critical_speed()
    );
}

#[test]
fn layered_critical_speed_is_a_free_wave_of_the_undamped_track() {
    // At the critical speed the undamped D(k, kv) has a real double root k: D touches zero.
    let track = Track::paper();
    let v = track.critical_speed();
    assert!(v > 100.0 && v < 300.0, "{v}");
    let und = track.undamped();
    // Along the lowest, rail-carried branch (k ≤ 2.5 rad/m, below the next branch's cut-on);
    // the sleepers' own flat branches far beyond are not rail waves (docs/numerics.md).
    let min_d = |v: f64| {
        (1..1250)
            .map(|i| {
                let k = i as f64 * 0.002;
                und.dynamic_stiffness(k, k * v).re
            })
            .fold(f64::INFINITY, f64::min)
    };
    // Slightly below v_cr D stays positive for all k; slightly above it goes negative.
    assert!(min_d(v * 0.995) > 0.0);
    assert!(min_d(v * 1.005) < 0.0);
}

#[test]
fn quasi_static_layered_track_is_zimmermann_with_springs_in_series() {
    let track = Track::paper();
    let k_eq = track.quasi_static_stiffness();
    // docs/model.md §1: k_eq = (1/k + h_b/(E_b w_b) + 1/k_f)⁻¹ with the table's values.
    let expected = 1.0 / (1.0 / 6.6667e8 + 0.35 / (1.3e8 * 2.5) + 1.0 / 6.1445e7);
    assert!((k_eq / expected - 1.0).abs() < 1e-3);
    let xis = [-3.0, -1.0, -0.2, 0.0, 0.25, 0.9, 2.2, 4.0];
    let r = MovingReceptance::new(&track, 0.0, SpectralGrid::FINE, 0.0, 0.0);
    let u = r.at(Quantity::Displacement, 0.0, &xis);
    let s = r.at(Quantity::Shear, 0.0, &xis);
    let (w0, _) = zimmermann(track.bending_stiffness, k_eq, 0.0);
    for (i, &x) in xis.iter().enumerate() {
        let (w, v) = zimmermann(track.bending_stiffness, k_eq, x);
        assert!(
            (u[i].re - w).abs() / w0 < 1e-4 && u[i].im.abs() / w0 < 1e-9,
            "U({x}) {} vs {w}",
            u[i]
        );
        assert!((s[i].re - v).abs() < 1e-4, "V({x}) {} vs {v}", s[i]);
    }
    // A slowly moving load on the track without hysteresis tends to the same solution.
    let input = TrackInput {
        ballast: Some(BallastInput {
            loss_factor: 0.0,
            ..BallastInput::default()
        }),
        ..TrackInput::default()
    };
    let slow = Track::from_input(&input).unwrap();
    let r = MovingReceptance::new(&slow, 0.5, SpectralGrid::FINE, 0.0, 0.0);
    let u = r.at(Quantity::Displacement, 0.0, &xis);
    for (i, &x) in xis.iter().enumerate() {
        let (w, _) = zimmermann(slow.bending_stiffness, k_eq, x);
        assert!(
            (u[i] - C::new(w, 0.0)).norm() / w0 < 5e-3,
            "slow U({x}) {} vs {w}",
            u[i]
        );
    }
}

#[test]
fn fft_receptance_agrees_with_an_independent_quadrature_across_the_hysteresis_jump() {
    // The trapezoidal/FFT scheme against composite Gauss–Legendre split at k* = −Ω/v, where the
    // ballast's hysteresis sign flips (docs/model.md §1).
    let track = Track::paper();
    let (v, omega) = (40.0, 2.0 * PI * 20.0);
    let k_star = -omega / v;
    let r = MovingReceptance::new(&track, v, SpectralGrid::PASSAGE, omega, omega);
    let field = r.field(Quantity::Displacement, omega);
    let inertia = r.field(Quantity::GapInertia(0.25), omega);
    let kmax = 150.0;
    let u_quad = |xi: f64| {
        let f =
            |k: f64| track.receptance(k, omega + k * v) * C::from_polar(1.0, -k * xi) / (2.0 * PI);
        gauss_legendre(f, -kmax, k_star, 8000) + gauss_legendre(f, k_star, kmax, 8000)
    };
    let i_quad = |xi: f64| {
        let f = |k: f64| {
            let w = omega + k * v;
            let gap = if k == 0.0 {
                0.25
            } else {
                2.0 * (0.125 * k).sin() / k
            };
            -track.rail_mass * w * w * track.receptance(k, w) * gap * C::from_polar(1.0, -k * xi)
                / (2.0 * PI)
        };
        gauss_legendre(f, -kmax, k_star, 8000) + gauss_legendre(f, k_star, kmax, 8000)
    };
    let u0 = u_quad(0.0).norm();
    let i0 = (-3.0..=3.0_f64)
        .step_by_f(0.5)
        .into_iter()
        .map(|x| i_quad(x).norm())
        .fold(0.0, f64::max);
    for xi in [-19.0, -2.7, -0.6, 0.0, 0.45, 2.7, 16.3, 21.7] {
        let (a, b) = (field.at(xi), u_quad(xi));
        assert!(rel(a, b, u0) < 2e-4, "U({xi}) {a} vs {b}");
        let (a, b) = (inertia.at(xi), i_quad(xi));
        assert!(rel(a, b, i0) < 2e-3, "I({xi}) {a} vs {b}");
    }
}

trait StepBy {
    fn step_by_f(self, h: f64) -> Vec<f64>;
}
impl StepBy for std::ops::RangeInclusive<f64> {
    fn step_by_f(self, h: f64) -> Vec<f64> {
        let (a, b) = (*self.start(), *self.end());
        let n = ((b - a) / h).round() as usize;
        (0..=n).map(|i| a + h * i as f64).collect()
    }
}

#[test]
fn pair_signal_by_shear_equals_load_minus_rail_inertia() {
    // Eq. 6 two ways: V(x_a) − V(x_b) + ∫q dx over the gap (shear with its step, support force)
    // against the load inside the gap minus m_r ∫ẅ dx (docs/model.md §6).
    let track = Track::paper();
    let g = 0.25;
    for &(v, f) in &[(40.0, 15.0), (20.0, 0.0), (0.0, 30.0)] {
        let omega = 2.0 * PI * f;
        let r = MovingReceptance::new(&track, v, SpectralGrid::FINE, omega, omega);
        let centres = [-1.0, -0.3, -0.1, 0.0, 0.05, 0.2, 0.7];
        let va: Vec<f64> = centres.iter().map(|c| c - 0.5 * g).collect();
        let vb: Vec<f64> = centres.iter().map(|c| c + 0.5 * g).collect();
        let sa = r.at(Quantity::Shear, omega, &va);
        let sb = r.at(Quantity::Shear, omega, &vb);
        let sup = r.at(Quantity::GapSupport(g), omega, &centres);
        let ine = r.at(Quantity::GapInertia(g), omega, &centres);
        for (i, &c) in centres.iter().enumerate() {
            // ξ = x − load: the load is inside the gap centred at c if |c| < g/2.
            let load = if c.abs() < 0.5 * g { 1.0 } else { 0.0 };
            let by_shear = sa[i] - sb[i] + sup[i];
            let by_inertia = C::new(load, 0.0) - ine[i];
            assert!(
                (by_shear - by_inertia).norm() < 2e-4,
                "v={v} f={f} c={c}: {by_shear} vs {by_inertia}"
            );
        }
    }
}

#[test]
fn support_forces_of_a_static_load_sum_to_the_load() {
    let track = Track::paper();
    for &v in &[0.0, 40.0] {
        let r = MovingReceptance::new(&track, v, SpectralGrid::FINE, 0.0, 0.0);
        let h = 0.01;
        let xs: Vec<f64> = (-3000..=3000).map(|i| i as f64 * h).collect();
        let q = r.at(Quantity::SupportDensity, 0.0, &xs);
        // Trapezoid over ±30 m (the field is negligible beyond).
        let total: f64 =
            q.iter().map(|c| c.re).sum::<f64>() * h - 0.5 * h * (q[0].re + q[q.len() - 1].re);
        assert!((total - 1.0).abs() < 1e-4, "v={v}: {total}");
    }
}

fn moving_mass_on_winkler(v: f64, wavelength: f64, amp: f64) -> (C, C) {
    let (track, w) = winkler_track();
    let vehicle = LoadedVehicle::new(Vehicle::preset("moving-mass").unwrap());
    let k = 2.0 * PI / wavelength;
    let profile = Profile::from_harmonics(&[HarmonicInput {
        wavelength_m: wavelength,
        amplitude_m: amp,
        phase_rad: 0.0,
    }])
    .unwrap();
    let setup = PassageSetup::new(&track, &vehicle, v, &[k], 0.25, false).unwrap();
    let c = setup.phasors(&profile).unwrap()[0];
    let got = c * setup.harmonics[0].force[0];
    // Analytic: P̂ = −a / (−1/(M Ω²) + U(0; Ω, v) + 1/K_h), U(0) by residues.
    let omega = k * v;
    let u0 = w.response(omega, v, 0.0).0;
    let k_h = 2.0 * railwim::model::contact::hertz_stiffness(97_500.0, 0.3543, 2.0e11, 0.3);
    let want = -amp / (-1.0 / (2003.0 * omega * omega) + u0 + 1.0 / k_h);
    (got, C::new(want.re, want.im))
}

#[test]
fn moving_mass_on_a_single_harmonic_matches_the_analytic_force() {
    for &(v, lambda) in &[(40.0, 1.0), (40.0, 5.0), (20.0, 3.0), (10.0, 25.0)] {
        let (got, want) = moving_mass_on_winkler(v, lambda, 1e-3);
        assert!(
            (got - want).norm() / want.norm() < 1e-4,
            "v={v} λ={lambda}: {got} vs {want}"
        );
    }
}

#[test]
fn rail_inertia_lifts_the_mean_reading_by_the_model_figure() {
    // docs/model.md §6: on a smooth track the mean reading exceeds the static load by about 0.085 %
    // at 40 m/s on the default track. Independently: for the quasi-static deflection line,
    // m_r v² (w'(b) − w'(a)) = 2 m_r v² (β²/k_eq) e^{−βg/2} sin(βg/2) per unit load.
    let track = Track::paper();
    let vehicle = LoadedVehicle::new(Vehicle::preset("moving-mass").unwrap());
    let site = Site::from_input(&SiteInput::default()).unwrap();
    let setup = PassageSetup::new(&track, &vehicle, 40.0, &[], site.gap_m, false).unwrap();
    let readings = ReadingModel::new(&setup, &site);
    let excess = readings.p_dyn(&[])[0] / 195_000.0 - 1.0;
    let beta = track.quasi_static_beta();
    let k_eq = track.quasi_static_stiffness();
    let hg = 0.5 * site.gap_m * beta;
    let approx = 2.0 * track.rail_mass * 1600.0 * beta * beta / k_eq * (-hg).exp() * hg.sin();
    assert!((excess - 8.5e-4).abs() < 0.5e-4, "{excess}");
    assert!(
        (excess / approx - 1.0).abs() < 0.05,
        "{excess} vs quasi-static {approx}"
    );
}

#[test]
fn profile_standard_deviation_matches_the_integral_of_the_psd() {
    for class in [1u8, 4, 6, 7] {
        let spectrum = Spectrum::fra(class).unwrap();
        // Σ aₙ²/2 is the variance of the discrete spectrum; the sample variance of profiles over
        // long windows, averaged over seeds, must reproduce it and ∫S dk (docs/model.md §4).
        let sigma = class_std(class).unwrap();
        let discrete: f64 = spectrum
            .amplitudes
            .iter()
            .map(|a| a * a / 2.0)
            .sum::<f64>()
            .sqrt();
        assert!(
            (discrete / sigma - 1.0).abs() < 0.005,
            "class {class}: {discrete} vs {sigma}"
        );
        let mut var = 0.0;
        let seeds = 40;
        for seed in 0..seeds {
            let p = spectrum.profile(seed, 0);
            let xs: Vec<f64> = (0..4800).map(|i| i as f64 * 0.1).collect();
            let r: Vec<f64> = xs.iter().map(|&x| p.at(x)).collect();
            let m = r.iter().sum::<f64>() / r.len() as f64;
            var += r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (r.len() - 1) as f64;
        }
        let sample = (var / seeds as f64).sqrt();
        assert!(
            (sample / sigma - 1.0).abs() < 0.03,
            "class {class}: sample {sample} vs {sigma}"
        );
    }
}

#[test]
fn periodogram_of_a_profile_follows_the_psd() {
    // One period of the synthetic profile (480 m: its harmonics sit at odd multiples of
    // π/480... of Δk/2) sampled every 0.1 m; the periodogram, averaged over bands of 16 harmonics
    // and over seeds, against S(k).
    let spectrum = Spectrum::fra(4).unwrap();
    let (length, dx) = (480.0, 0.1);
    let n = (length / dx) as usize;
    let mut planner = rustfft::FftPlanner::new();
    let fft = planner.plan_fft_forward(n);
    let dk_bin = 2.0 * PI / length;
    let mut est = vec![0.0; spectrum.wavenumbers.len()];
    let seeds = 8;
    for seed in 0..seeds {
        let p = spectrum.profile(seed, 3);
        let mut buf: Vec<C> = (0..n).map(|i| C::new(p.at(i as f64 * dx), 0.0)).collect();
        fft.process(&mut buf);
        for (i, &k) in spectrum.wavenumbers.iter().enumerate() {
            let bin = (k / dk_bin).round() as usize;
            // One-sided PSD estimate: 2 |X|² dx / (N) / (2π) · 2π... = 2 |X/N|² / Δk_bin.
            let c = buf[bin] / n as f64;
            est[i] += 2.0 * c.norm_sqr() / dk_bin / seeds as f64;
        }
    }
    let dk = spectrum.wavenumbers[1] - spectrum.wavenumbers[0];
    for band in est.chunks(16).zip(spectrum.wavenumbers.chunks(16)) {
        let got: f64 = band.0.iter().sum::<f64>() * dk_bin;
        let want: f64 = band.1.iter().map(|&k| psd(k, 116.856)).sum::<f64>() * dk;
        assert!(
            (got / want - 1.0).abs() < 0.02,
            "band at {:.2} rad/m: {got} vs {want}",
            band.1[0]
        );
    }
}
