//! Site calibration (docs/model.md §8 "One site has one profile"): a calibration's profiles are
//! the site's measured profile plus draws of its measurement error and of the wavelengths the
//! recording car does not resolve. Checked against a direct passage over the measured profile,
//! white noise pushed through the same Fourier analysis, the class PSD's own integral, and the
//! study of the bias a class calibration leaves at one site (docs/validation.md "Site
//! calibration").

use railwim::model::warning::WarningCode;
use std::f64::consts::PI;

use railwim::model::site::{ReadingModel, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::unevenness::{
    MeasuredGrid, Profile, ProfileInput, TrackClass, UniformStream, band_std, white_error_psd,
};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::calibration::{
    Calibration, CalibrationMethod, CalibrationModel, CalibrationSpec, ProfileSource,
    ProfileSourceKind, calibrate, calibrate_with_profiles,
};
use railwim::wim::estimate::{EstimateOptions, Estimator, PassageInput, ReadingsPassage, estimate};
use railwim::wim::no_progress;
use railwim::wim::simulation::{SimulationSpec, simulate};
use railwim::wim::site::{MeasuredProfile, SiteDocument};

const SPACING_M: f64 = 0.25;
/// The paper's §6 wagon: 69.47 kN per wheel.
const WAGON_AXLE_N: f64 = 2.0 * 69_470.0;

fn class(c: i64) -> TrackClass {
    TrackClass::parse("track_class", c).unwrap()
}

fn spec(class_: i64, speed: f64, profiles: u32, seed: u64) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: Vehicle::preset("freight-wagon").unwrap(),
        axle_loads_n: Some(vec![WAGON_AXLE_N; 2]),
        track_class: class(class_),
        speed_mps: speed,
        profiles,
        seed,
        method: CalibrationMethod::Vehicle,
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

/// A record of `rail` every 0.25 m from `margin` before the default site's first sleeper to
/// `margin` after its last, plus white error of `sigma` per sample from `error_seed`.
fn record(rail: &Profile, margin: f64, sigma: f64, error_seed: u64) -> MeasuredProfile {
    let site = SiteInput::default();
    let start = site.start_m - margin;
    let end = site.start_m + f64::from(site.pairs) * site.sleeper_spacing_m + margin;
    let n = ((end - start) / SPACING_M).ceil() as usize + 1;
    let mut noise = UniformStream::new(error_seed, 0);
    MeasuredProfile {
        spacing_m: SPACING_M,
        unevenness_m: (0..n)
            .map(|i| rail.at(start + i as f64 * SPACING_M) + sigma * noise.next_normal())
            .collect(),
        start_m: start,
        std_error_m: sigma,
        min_wavelength_m: None,
    }
}

fn measured(m: &MeasuredProfile, c: Option<i64>) -> ProfileSource {
    ProfileSource::Measured {
        profile: m.clone(),
        track_class: c.map(class),
    }
}

fn site_cal(spec: &CalibrationSpec, m: &MeasuredProfile) -> Calibration {
    calibrate_with_profiles(spec, &measured(m, Some(7)), &no_progress).unwrap()
}

#[test]
fn an_exact_record_resolved_to_1_m_is_one_profile_and_its_direct_passage() {
    let rail = Profile::synthetic(class(7), 3, 0);
    let m = record(&rail, 40.0, 0.0, 0);
    let s = spec(7, 20.0, 8, 1);
    let cal = site_cal(&s, &m);
    // The passage a user simulates over that measured profile, with its own set-up.
    let direct = simulate(&SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: s.vehicle.clone(),
        axle_loads_n: s.axle_loads_n.clone(),
        wheel_loads_n: None,
        speed_mps: s.speed_mps,
        profile: ProfileInput::Measured {
            spacing_m: m.spacing_m,
            unevenness_m: m.unevenness_m.clone(),
            start_m: m.start_m,
            min_wavelength_m: None,
            max_wavelength_m: None,
            cross_level_m: None,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 0.0,
        noise_seed: 0,
    })
    .unwrap();
    for j in 0..2 {
        assert!(cal.std_n[j] < 1e-6, "axle {j}: Std {}", cal.std_n[j]);
        assert!(
            cal.samples_n[j].iter().all(|p| *p == cal.samples_n[j][0]),
            "axle {j}: every draw is the measured profile"
        );
        let d = direct.p_dyn_n[j] - direct.static_axle_loads_n[j];
        assert!(
            (cal.p_dyn_n[j] - d).abs() < 1e-6 * direct.p_dyn_n[j],
            "axle {j}: calibration {} vs passage {d}",
            cal.p_dyn_n[j]
        );
        // Not a zero-dynamics triviality: the measured profile moves the wheel by newtons.
        assert!(d.abs() > 1.0 || cal.p_dyn_n[j].abs() > 1.0);
    }
    // The class calibration at the same seed differs: it spreads over sites.
    let class_cal = calibrate(&s, &no_progress).unwrap();
    assert!(class_cal.std_n[0] > 10.0, "{}", class_cal.std_n[0]);
}

#[test]
fn measurement_error_draws_have_the_variance_of_white_noise_in_the_band() {
    let rail = Profile::synthetic(class(7), 4, 0);
    let sigma = 2e-4;
    let m = record(&rail, 40.0, sigma, 9);
    let u = m.uncertain(Some(class(7))).unwrap();
    assert_eq!(
        u.resolved,
        u.wavenumbers().len(),
        "resolved to 1 m: no unresolved band"
    );
    let n = m.unevenness_m.len() as f64;
    let dk = 2.0 * PI / (n * SPACING_M);
    // (1) The stated PSD: σ² Δx / π over 0..π/Δx holds σ².
    assert!((white_error_psd(sigma, SPACING_M) * PI / SPACING_M - sigma * sigma).abs() < 1e-20);
    let band_var = white_error_psd(sigma, SPACING_M) * dk * u.resolved as f64;
    // (2) The draws: the error at five points across 4000 draws.
    let draws = 4000;
    let xs = [20.0, 25.7, 27.1, 31.0, 50.3];
    let mut var = 0.0;
    for &x in &xs {
        let e: Vec<f64> = (0..draws)
            .map(|i| {
                let c = u.phasors(5, i);
                c.iter()
                    .zip(&u.measured)
                    .zip(u.wavenumbers())
                    .map(|((c, m), k)| {
                        ((c - m) * num_complex::Complex64::from_polar(1.0, k * x)).re
                    })
                    .sum::<f64>()
            })
            .collect();
        let mean = e.iter().sum::<f64>() / draws as f64;
        var += e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (draws - 1) as f64;
    }
    var /= xs.len() as f64;
    // Each point's variance has a relative standard error √(2/4000) = 2.2 %; five points: ~1 %.
    assert!(
        (var / band_var - 1.0).abs() < 0.06,
        "draws {var:e} vs σ² Δx/π × band {band_var:e}"
    );
    // (3) Independent truth: white noise of σ per sample through the record's own Fourier
    // analysis (mean and trend removed); its band power Σ|c|²/2, averaged over 400 records.
    let records = 400;
    let mut power = 0.0;
    for r in 0..records {
        let mut s = UniformStream::new(77, r);
        let noise: Vec<f64> = (0..m.unevenness_m.len())
            .map(|_| sigma * s.next_normal())
            .collect();
        let g = MeasuredGrid::new(SPACING_M, &noise, m.start_m, (1.0, 30.0)).unwrap();
        assert_eq!(g.wavenumbers, u.wavenumbers());
        power += g.phasors.iter().map(|c| c.norm_sqr() / 2.0).sum::<f64>();
    }
    power /= records as f64;
    // ±0.5 % sampling (80 harmonics × 400 records), −2/n from the removed mean and line.
    assert!(
        (power / band_var - 1.0).abs() < 0.03,
        "white noise {power:e} vs {band_var:e}"
    );
}

#[test]
fn the_unresolved_band_is_the_class_psd_from_1_m_to_the_shortest_resolved_wavelength() {
    let rail = Profile::synthetic(class(6), 4, 0);
    let mut m = record(&rail, 40.0, 0.0, 0);
    m.min_wavelength_m = Some(3.0);
    let u = m.uncertain(Some(class(6))).unwrap();
    assert!(u.resolved < u.wavenumbers().len());
    let unresolved = &u.random.amplitudes[u.resolved..];
    let ks = &u.wavenumbers()[u.resolved..];
    assert!(ks.iter().all(|k| (2.0 * PI / 3.0..2.0 * PI).contains(k)));
    assert!(u.random.amplitudes[..u.resolved].iter().all(|a| *a == 0.0));
    let var: f64 = unresolved.iter().map(|a| a * a / 2.0).sum();
    let truth = band_std(class(6).a(), 2.0 * PI / 3.0, 2.0 * PI).powi(2);
    assert!((var / truth - 1.0).abs() < 0.01, "{var:e} vs {truth:e}");
    // The resolved harmonics stop at 3 m.
    assert!(
        u.wavenumbers()[..u.resolved]
            .iter()
            .all(|k| *k <= 2.0 * PI / 3.0)
    );
}

#[test]
fn a_site_calibration_is_reproducible_by_seed() {
    let rail = Profile::synthetic(class(7), 5, 0);
    let mut m = record(&rail, 40.0, 1e-4, 2);
    m.min_wavelength_m = Some(2.0);
    let a = site_cal(&spec(7, 20.0, 6, 11), &m);
    let b = site_cal(&spec(7, 20.0, 6, 11), &m);
    let c = site_cal(&spec(7, 20.0, 6, 12), &m);
    assert_eq!(a, b);
    assert_ne!(a.samples_n, c.samples_n);
    assert!(a.std_n[0] > 0.0);
}

#[test]
fn inputs_that_do_not_fit_together_are_refused_naming_the_field() {
    let rail = Profile::synthetic(class(7), 5, 0);
    let m = record(&rail, 40.0, 1e-4, 2);
    let s = spec(7, 20.0, 4, 1);
    let field = |src: ProfileSource, s: &CalibrationSpec| match calibrate_with_profiles(
        s,
        &src,
        &no_progress,
    ) {
        Err(railwim::wim::WimError::Invalid(e)) => e.field,
        other => panic!("{other:?}"),
    };
    // Not resolved to 1 m and no class for the rest.
    let mut coarse = m.clone();
    coarse.min_wavelength_m = Some(3.0);
    assert_eq!(field(measured(&coarse, None), &s), "track_class");
    // With it, accepted.
    assert!(calibrate_with_profiles(&s, &measured(&coarse, Some(7)), &no_progress).is_ok());
    // Resolved to 1 m needs no class.
    assert!(calibrate_with_profiles(&s, &measured(&m, None), &no_progress).is_ok());
    // The site's class is not the calibration's.
    assert_eq!(field(measured(&m, Some(6)), &s), "track_class");
    // A record that does not reach the gauge pairs.
    let mut away = m.clone();
    away.start_m += 60.0;
    assert_eq!(field(measured(&away, None), &s), "measured_profile.start_m");
    let mut bad = m.clone();
    bad.std_error_m = -1e-4;
    assert_eq!(
        field(measured(&bad, None), &s),
        "measured_profile.std_error_m"
    );
    bad.std_error_m = 0.5;
    assert_eq!(
        field(measured(&bad, None), &s),
        "measured_profile.std_error_m"
    );
    // A short margin is a warning, not a refusal.
    let short = record(&rail, 10.0, 1e-4, 2);
    let cal = calibrate_with_profiles(&s, &measured(&short, None), &no_progress).unwrap();
    assert!(
        cal.warnings
            .iter()
            .any(|w| w.code == WarningCode::MeasuredProfileShort)
    );

    // The source a site implies.
    let mut doc = SiteDocument {
        name: "km 12".into(),
        track: None,
        track_class: Some(class(7)),
        layout: None,
        sample_rate_hz: None,
        measured_profile: None,
        logger: None,
        impact_limits_n: None,
    };
    assert_eq!(
        ProfileSource::of_site("profile_source", None, &doc).unwrap(),
        ProfileSource::Class
    );
    let e = ProfileSource::of_site("profile_source", Some(ProfileSourceKind::Measured), &doc)
        .unwrap_err();
    assert_eq!(e.field, "profile_source");
    doc.measured_profile = Some(m.clone());
    let src = ProfileSource::of_site("profile_source", None, &doc).unwrap();
    assert_eq!(src.kind(), ProfileSourceKind::Measured);
    assert_eq!(src, measured(&m, Some(7)));
    assert_eq!(
        ProfileSource::of_site("profile_source", Some(ProfileSourceKind::Class), &doc).unwrap(),
        ProfileSource::Class
    );
}

/// One calibration's intervals over one site's passages.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    bias_n: f64,
    hits: usize,
    n: usize,
    half_width_n: f64,
}

impl Tally {
    fn add(&mut self, est: f64, lo: f64, hi: f64, truth: f64) {
        self.bias_n += est - truth;
        self.half_width_n += (hi - lo) / 2.0;
        self.hits += usize::from(lo <= truth && truth <= hi);
        self.n += 1;
    }
    fn bias(&self) -> f64 {
        self.bias_n / self.n as f64
    }
    fn coverage(&self) -> f64 {
        self.hits as f64 / self.n as f64
    }
    fn half_width(&self) -> f64 {
        self.half_width_n / self.n as f64
    }
}

struct SiteResult {
    class: Tally,
    site: Tally,
}

/// Sites whose true rail is class profile `site_seed + s` (0.25 m samples over the site ± `margin`,
/// plus white error `sigma`), `passages` wagons with random loads (0.7–1.1 × nominal) over the
/// TRUE rail at 20 m/s, each estimated with the class calibration and with the site's own.
fn study(
    class_: i64,
    sigma: f64,
    margin: f64,
    sites: u64,
    passages: u64,
    profiles: u32,
) -> Vec<SiteResult> {
    let s = spec(class_, 20.0, profiles, 1);
    let class_cal = calibrate(&s, &no_progress).unwrap();
    // The true rails are class profiles: the class set-up reads every passage over them.
    let base = CalibrationModel::new(&s).unwrap();
    let opts = EstimateOptions {
        estimator: Estimator::Coherent,
        confidence: 0.95,
        noise_n: Some(0.0),
        line_category: None,
        ..EstimateOptions::default()
    };
    (0..sites)
        .map(|site| {
            let rail_seed = 1000 + site;
            let rail = base.spectrum.profile(rail_seed, 0);
            let m = record(&rail, margin, sigma, 5000 + site);
            let site_cal = site_cal(&s, &m);
            let truth_phasors = rail.phasors();
            let mut r = SiteResult {
                class: Tally::default(),
                site: Tally::default(),
            };
            let mut u = UniformStream::new(rail_seed, 1 << 41);
            for _ in 0..passages {
                let truth: Vec<f64> = (0..2)
                    .map(|_| WAGON_AXLE_N * (0.7 + 0.4 * u.next_f64()))
                    .collect();
                let v = LoadedVehicle::with_loads(s.vehicle.clone(), Some(&truth), None).unwrap();
                let setup = base.setup.with_loads(&v).unwrap();
                let readings = ReadingModel::new(&setup, &base.site).readings(&truth_phasors);
                let passage = PassageInput::Readings(ReadingsPassage {
                    speed_mps: 20.0,
                    pair_readings_n: readings,
                    unsprung_mass_kg: None,
                    rails: None,
                });
                for (cal, tally) in [(&class_cal, &mut r.class), (&site_cal, &mut r.site)] {
                    let e = estimate(cal, &passage, opts).unwrap();
                    for (a, q) in e.axles.iter().zip(&truth) {
                        tally.add(a.estimate_n, a.min_n, a.max_n, *q);
                    }
                }
            }
            r
        })
        .collect()
}

/// The study's summary: sites where the site calibration's |bias| is below the class one's,
/// overall coverage and mean half-width of each, RMS bias of each over sites.
fn summarise(class_: i64, sigma: f64, results: &[SiteResult]) -> (usize, [f64; 6]) {
    let better = results
        .iter()
        .filter(|r| r.site.bias().abs() < r.class.bias().abs())
        .count();
    let mean =
        |f: &dyn Fn(&SiteResult) -> f64| results.iter().map(f).sum::<f64>() / results.len() as f64;
    let out = [
        mean(&|r| r.class.coverage()),
        mean(&|r| r.site.coverage()),
        mean(&|r| r.class.half_width()),
        mean(&|r| r.site.half_width()),
        mean(&|r| r.class.bias().powi(2)).sqrt(),
        mean(&|r| r.site.bias().powi(2)).sqrt(),
    ];
    eprintln!(
        "class {class_}, σ = {:.2} mm, {} sites: site |bias| smaller at {better}; coverage class {:.3} \
         site {:.3}; half-width class {:.0} N site {:.0} N; RMS bias class {:.0} N site {:.0} N",
        sigma * 1e3,
        results.len(),
        out[0],
        out[1],
        out[2],
        out[3],
        out[4],
        out[5]
    );
    for (i, r) in results.iter().enumerate() {
        eprintln!(
            "  site {i:2}: class bias {:8.1} N cov {:.2} hw {:6.1} | site bias {:8.1} N cov {:.2} hw {:6.1}",
            r.class.bias(),
            r.class.coverage(),
            r.class.half_width(),
            r.site.bias(),
            r.site.coverage(),
            r.site.half_width()
        );
    }
    (better, out)
}

#[test]
fn a_site_calibration_removes_the_bias_a_class_calibration_leaves_at_one_site() {
    let results = study(7, 1e-4, 500.0, 8, 5, 50);
    let (better, [_, site_cov, class_hw, site_hw, class_rms, site_rms]) =
        summarise(7, 1e-4, &results);
    // At one site the class calibration's error is nearly one number: its passages are all
    // covered or all missed, and its bias is of the order of its Std.
    // Measured (release, 12 sites): RMS bias 3635 N (class) vs 137 N (site), half-width 8688 vs
    // 257 N, site coverage 0.81; over a ±40 m record the site calibration is no better than the
    // class one (docs/validation.md "Site calibration").
    assert!(
        better >= 7,
        "site calibration less biased at only {better} of 8 sites"
    );
    assert!(
        site_rms < 0.2 * class_rms,
        "RMS bias {site_rms} vs {class_rms}"
    );
    assert!(
        site_hw < 0.1 * class_hw,
        "half-width {site_hw} vs {class_hw}"
    );
    assert!((0.6..=1.0).contains(&site_cov), "site coverage {site_cov}");
}

/// The table of docs/validation.md "Site calibration" (release: `cargo test --release --test
/// site_calibration -- --ignored --nocapture`), asserted as that section reads it: a short record
/// leaves the site calibration biased and too narrow (it covers far below 0.95), a long one
/// centres it (RMS bias under a fifth of the class calibration's at every σ_e, less bias at 25 of
/// 30 sites or more) and, once σ_e is 0.1 mm or more, covers 0.9 or more with intervals narrower
/// than the class calibration's.
#[test]
#[ignore = "heavy: run with --release --ignored --nocapture (docs/validation.md \"Site calibration\")"]
fn site_calibration_study_over_error_sizes() {
    for margin in [40.0, 200.0] {
        eprintln!("record ± {margin} m");
        let (_, [_, site_cov, ..]) = summarise(7, 0.1e-3, &study(7, 0.1e-3, margin, 30, 10, 50));
        assert!(site_cov < 0.5, "± {margin} m: site coverage {site_cov}");
    }
    eprintln!("record ± 500 m");
    for sigma in [0.0, 0.05e-3, 0.1e-3, 0.2e-3, 0.5e-3] {
        let (better, [_, site_cov, class_hw, site_hw, class_rms, site_rms]) =
            summarise(7, sigma, &study(7, sigma, 500.0, 30, 10, 50));
        assert!(better >= 25, "σ_e {sigma}: less biased at {better} of 30");
        assert!(
            site_rms < 0.2 * class_rms,
            "σ_e {sigma}: RMS bias {site_rms} vs {class_rms}"
        );
        if sigma >= 0.1e-3 {
            assert!(site_cov >= 0.9, "σ_e {sigma}: site coverage {site_cov}");
            assert!(site_hw < class_hw, "σ_e {sigma}: {site_hw} vs {class_hw}");
        }
    }
}
