//! Whole trains in the model (docs/model.md §8, docs/numerics.md "Trains"): the windowed solve
//! against the full one, direction by symmetry, a one-vehicle train against `simulate`, the
//! translation invariance of the track, and a 240-axle record against a conservation law.

use railwim::model::discrete::{ContactLaw, EngineChoice, Support};
use railwim::model::interaction::{PassageSetup, Solve};
use railwim::model::site::{Site, SiteInput};
use railwim::model::track::{Track, TrackInput};
use railwim::model::train::{Direction, Train};
use railwim::model::unevenness::{HarmonicInput, Profile, ProfileInput, TrackClass};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::simulation::{
    SimulationSpec, TrainDocument, TrainSpec, TrainVehicleInput, VehicleRef, simulate,
    simulate_train,
};

fn wagon(loads: Option<&[f64]>) -> LoadedVehicle {
    LoadedVehicle::with_loads(Vehicle::preset("freight-wagon").unwrap(), loads, None).unwrap()
}

fn wagons(n: usize, gap: f64) -> Train {
    Train::new((0..n).map(|_| (wagon(None), gap)).collect(), Direction::Up).unwrap()
}

fn class_profile(class: i64, seed: u64) -> Profile {
    Profile::synthetic(TrackClass::parse("c", class).unwrap(), seed, 0)
}

fn wavenumbers(p: &Profile) -> Vec<f64> {
    p.harmonics.iter().map(|h| h.wavenumber_rad_m).collect()
}

/// P_j(x) − Q_j of every axle over x in [a, b] every 5 cm.
fn dynamic_forces(setup: &PassageSetup, profile: &Profile, a: f64, b: f64) -> Vec<Vec<f64>> {
    let c = setup.phasors(profile).unwrap();
    let n = ((b - a) / 0.05).round() as usize + 1;
    (0..setup.axles())
        .map(|j| {
            (0..n)
                .map(|i| setup.contact_force(&c, j, a + 0.05 * i as f64) - setup.static_loads_n[j])
                .collect()
        })
        .collect()
}

fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn windowed_solve_agrees_with_the_full_solve_on_three_wagons() {
    // Three wagons, 28 m of axles (0, −6, −11, −17, −22, −28): the full solve fits the grid. The
    // windowed one drops the track coupling of axles more than 15 m apart and solves each wagon
    // with its neighbours only.
    let track = Track::from_input(&TrackInput::default()).unwrap();
    let train = Train::new(
        vec![
            (wagon(None), 0.0),
            (wagon(Some(&[150e3, 200e3])), 5.0),
            (wagon(Some(&[214e3, 100e3])), 5.0),
        ],
        Direction::Up,
    )
    .unwrap();
    let mut worst_all: f64 = 0.0;
    for (class, speed) in [(6, 40.0), (7, 20.0), (5, 60.0)] {
        let profile = class_profile(class, 3);
        let k = wavenumbers(&profile);
        let full =
            PassageSetup::for_train_with(&track, &train, speed, &k, 0.25, false, Solve::Full)
                .unwrap();
        let win =
            PassageSetup::for_train_with(&track, &train, speed, &k, 0.25, false, Solve::Windowed)
                .unwrap();
        assert_eq!(win.windows.len(), 3);
        let f = dynamic_forces(&full, &profile, 0.0, 60.0);
        let w = dynamic_forces(&win, &profile, 0.0, 60.0);
        for (j, (fj, wj)) in f.iter().zip(&w).enumerate() {
            let scale = max_abs(fj);
            let diff = max_abs(&fj.iter().zip(wj).map(|(a, b)| a - b).collect::<Vec<_>>());
            let rel = diff / scale;
            worst_all = worst_all.max(rel);
            eprintln!(
                "class {class} {speed} m/s axle {j}: dynamic {scale:.0} N, windowed − full {diff:.3e} N ({rel:.2e})"
            );
            assert!(rel < 0.005, "axle {j}: {rel}");
        }
    }
    eprintln!("worst windowed − full: {worst_all:.3e} of the dynamic force");
}

#[test]
fn windowed_with_loads_equals_a_new_set_up() {
    // The coverage study re-solves per load draw: the stored window couplings with other K_h
    // must give what a set-up built from scratch for those loads gives.
    let track = Track::from_input(&TrackInput::default()).unwrap();
    let profile = class_profile(6, 1);
    let k = wavenumbers(&profile);
    let train = wagons(12, 5.0);
    let base = PassageSetup::for_train(&track, &train, 30.0, &k, 0.25, false).unwrap();
    assert_eq!(base.solve, Solve::Windowed);
    let loads: Vec<(LoadedVehicle, f64)> = (0..12)
        .map(|i| {
            let q = 100e3 + 10e3 * i as f64;
            (wagon(Some(&[q, 1.5 * q])), 5.0)
        })
        .collect();
    let other = Train::new(loads, Direction::Up).unwrap();
    let re = base.with_train_loads(&other).unwrap();
    let fresh = PassageSetup::for_train(&track, &other, 30.0, &k, 0.25, false).unwrap();
    for (a, b) in re.harmonics.iter().zip(&fresh.harmonics) {
        for (x, y) in a.force.iter().zip(&b.force) {
            assert!((x - y).norm() <= 1e-12 * y.norm().max(1e-300), "{x} {y}");
        }
    }
    assert_eq!(re.static_loads_n, other.axle_loads());
    // Another layout is refused.
    assert_eq!(
        base.with_train_loads(&wagons(11, 5.0)).unwrap_err().field,
        "train"
    );
}

fn harmonics_profile(mirror: bool) -> ProfileInput {
    let list = [
        (1.3, 0.3e-3, 0.4),
        (2.7, 0.6e-3, 2.0),
        (5.1, 1.0e-3, -1.1),
        (11.0, 2.0e-3, 0.7),
        (23.0, 3.0e-3, 2.9),
    ];
    ProfileInput::Harmonics {
        harmonics: list
            .iter()
            .map(|&(wavelength_m, amplitude_m, phase)| HarmonicInput {
                wavelength_m,
                amplitude_m,
                phase_rad: if mirror { -phase } else { phase },
            })
            .collect(),
        cross_level_harmonics: None,
    }
}

fn train_spec(train: Train, speed: f64, profile: ProfileInput, site: SiteInput) -> TrainSpec {
    TrainSpec {
        engine: EngineChoice::default(),
        train,
        speed_mps: speed,
        profile,
        site,
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 0.0,
        noise_seed: 0,
    }
}

#[test]
fn a_train_running_down_meets_the_forces_of_one_running_up_over_the_mirrored_profile() {
    running_down_is_running_up_mirrored(EngineChoice::default());
}

/// The same on sleepers (docs/model.md §11): the site's sleepers are their own mirror.
#[test]
fn on_sleepers_a_train_running_down_meets_the_forces_of_one_running_up_mirrored() {
    running_down_is_running_up_mirrored(EngineChoice {
        support: Support::Discrete,
        contact: Some(ContactLaw::Hertz),
    });
}

fn running_down_is_running_up_mirrored(engine: EngineChoice) {
    // Three wagons of different loads (so that running order matters), r(x) given as harmonics,
    // r(−x) as the same harmonics with the phases negated; the site symmetric about x = 0, so that
    // the real x grid of one is the mirror of the other's.
    let train = |direction| {
        Train::new(
            vec![
                (wagon(Some(&[120e3, 214e3])), 0.0),
                (wagon(None), 4.0),
                (wagon(Some(&[90e3, 60e3])), 6.0),
            ],
            direction,
        )
        .unwrap()
    };
    let site = SiteInput {
        start_m: -1.8,
        ..SiteInput::default()
    };
    // 29.3 m/s at 5 kHz: 5.86 mm a sample, no sample on a gap's edge (where the rounding of the
    // mirrored pair positions could flip a sample in or out).
    let spec = |direction, mirror, site| TrainSpec {
        engine,
        ..train_spec(train(direction), 29.3, harmonics_profile(mirror), site)
    };
    let down = simulate_train(&spec(Direction::Down, false, site.clone())).unwrap();
    let up = simulate_train(&spec(Direction::Up, true, site)).unwrap();
    assert_eq!(down.direction, Some(Direction::Down));
    let n = down.contact_force.x_m.len();
    let mut worst: f64 = 0.0;
    for i in 0..n {
        assert!((down.contact_force.x_m[i] + up.contact_force.x_m[n - 1 - i]).abs() < 1e-9);
    }
    for j in 0..down.axle_positions_m.len() {
        let scale = max_abs(&up.contact_force.force_n[j]) - down.static_axle_loads_n[j];
        for i in 0..n {
            let d = down.contact_force.force_n[j][i] - up.contact_force.force_n[j][n - 1 - i];
            worst = worst.max(d.abs() / scale);
        }
    }
    eprintln!("down vs mirrored up, contact force: {worst:.2e} of the dynamic force");
    assert!(worst < 1e-9, "{worst}");
    // The down train reaches the highest-x pair first: pair p's record is the up train's pair
    // (5 − p) record, and so are the readings.
    let np = down.signals.pairs.len();
    for p in 0..np {
        let (a, b) = (
            &down.signals.pairs[p].load_n,
            &up.signals.pairs[np - 1 - p].load_n,
        );
        assert_eq!(a.len(), b.len());
        let (i, d) = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .enumerate()
            .fold((0, 0.0), |m, (i, d)| if d > m.1 { (i, d) } else { m });
        assert!(d < 1e-6, "pair {p}: {d} N at sample {i} of {}", a.len());
        for j in 0..down.pair_readings_n.len() {
            let (x, y) = (
                down.pair_readings_n[j][p],
                up.pair_readings_n[j][np - 1 - p],
            );
            assert!((x - y).abs() < 1e-6, "axle {j} pair {p}: {x} {y}");
        }
    }
    // And it does reach it first: the leading axle's pulse is earlier at the last pair.
    let onset = |s: &[f64]| s.iter().position(|&x| x > 30e3).unwrap();
    assert!(
        onset(&down.signals.pairs[np - 1].load_n) < onset(&down.signals.pairs[0].load_n),
        "down: the highest-x pair first"
    );
}

#[test]
fn a_one_vehicle_train_is_todays_simulate() {
    one_vehicle_train_is_simulate(EngineChoice::default());
}

#[test]
fn on_sleepers_a_one_vehicle_train_is_todays_simulate() {
    one_vehicle_train_is_simulate(EngineChoice {
        support: Support::Discrete,
        contact: None,
    });
}

fn one_vehicle_train_is_simulate(engine: EngineChoice) {
    for name in ["alfa-pendular", "freight-wagon"] {
        let spec = SimulationSpec {
            flats: Vec::new(),
            engine,
            vehicle: Vehicle::preset(name).unwrap(),
            axle_loads_n: None,
            wheel_loads_n: None,
            speed_mps: 35.0,
            profile: ProfileInput::Synthetic {
                track_class: 6,
                seed: 4,
            },
            site: SiteInput::default(),
            track: TrackInput::default(),
            sample_rate_hz: 5000.0,
            noise_n: 20.0,
            noise_seed: 9,
        };
        let one = simulate(&spec).unwrap();
        let doc = TrainDocument {
            vehicles: vec![TrainVehicleInput {
                flats: None,
                vehicle: VehicleRef::Name(name.into()),
                axle_loads_n: None,
                wheel_loads_n: None,
                gap_m: None,
            }],
            direction: Direction::Up,
        };
        let train = doc
            .resolve(|n| {
                Vehicle::preset(n).ok_or_else(|| {
                    railwim::model::InvalidInput::new("vehicle", format!("unknown {n}"))
                })
            })
            .unwrap();
        let t = simulate_train(&TrainSpec {
            engine,
            train,
            speed_mps: spec.speed_mps,
            profile: spec.profile.clone(),
            site: spec.site.clone(),
            track: spec.track.clone(),
            sample_rate_hz: spec.sample_rate_hz,
            noise_n: spec.noise_n,
            noise_seed: spec.noise_seed,
        })
        .unwrap();
        assert_eq!(t.vehicle, "train");
        assert_eq!(one.direction, None);
        assert_eq!(one.vehicles, None);
        let v = t.vehicles.as_ref().unwrap();
        assert_eq!((v[0].vehicle.as_str(), v[0].first_axle), (name, 0));
        assert_eq!(t.direction, Some(Direction::Up));
        let close = |a: &[f64], b: &[f64]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-12 * y.abs().max(1.0))
        };
        assert!(close(&t.p_dyn_n, &one.p_dyn_n));
        assert!(close(&t.static_axle_loads_n, &one.static_axle_loads_n));
        assert!(close(&t.axle_positions_m, &one.axle_positions_m));
        for (a, b) in t.pair_readings_n.iter().zip(&one.pair_readings_n) {
            assert!(close(a, b));
        }
        for (a, b) in t
            .contact_force
            .force_n
            .iter()
            .zip(&one.contact_force.force_n)
        {
            assert!(close(a, b));
        }
        for (a, b) in t.signals.pairs.iter().zip(&one.signals.pairs) {
            assert!(close(&a.load_n, &b.load_n));
        }
    }
}

#[test]
fn identical_wagons_far_apart_see_the_same_dynamic_force_at_the_site() {
    // The profile is fixed in space and the track invariant: wagons 3 and 8 of twelve have the
    // same neighbours (a window of three identical wagons each), so at the site they meet the same
    // forces; the leading wagon has no neighbour ahead, and differs by the coupling alone.
    let track = Track::from_input(&TrackInput::default()).unwrap();
    let profile = class_profile(6, 2);
    let k = wavenumbers(&profile);
    let train = wagons(12, 5.0);
    let setup = PassageSetup::for_train(&track, &train, 40.0, &k, 0.25, false).unwrap();
    assert_eq!(setup.solve, Solve::Windowed);
    let f = dynamic_forces(&setup, &profile, 15.0, 40.0);
    let lone = PassageSetup::new(&track, &wagon(None), 40.0, &k, 0.25, false).unwrap();
    let g = dynamic_forces(&lone, &profile, 15.0, 40.0);
    for a in 0..2 {
        let (x, y) = (&f[2 * 3 + a], &f[2 * 8 + a]);
        let scale = max_abs(y);
        let d = max_abs(&x.iter().zip(y).map(|(p, q)| p - q).collect::<Vec<_>>());
        eprintln!("axle {a}: wagon 3 − wagon 8 {d:.3e} N of {scale:.0} N");
        assert!(d < 1e-9 * scale, "{d}");
        let lead = max_abs(&f[a].iter().zip(y).map(|(p, q)| p - q).collect::<Vec<_>>());
        let alone = max_abs(&g[a].iter().zip(y).map(|(p, q)| p - q).collect::<Vec<_>>());
        eprintln!(
            "axle {a}: leading − interior {:.2e}, lone − interior {:.2e} of the dynamic force",
            lead / scale,
            alone / scale
        );
        // The neighbours' coupling through the track: present, and bounded by the coupling of a
        // lone wagon to a full neighbourhood (the leading wagon has half of it).
        assert!(lead > 0.0 && alone > 0.0, "{lead} {alone}");
        assert!(lead < 0.1 * scale && alone < 0.1 * scale, "{lead} {alone}");
    }
}

#[test]
fn a_240_axle_train_simulates_and_every_pulse_carries_its_axle() {
    // 120 two-axle freight wagons: 240 axles over 1.3 km. Conservation law: at a pair,
    // Σ_i s_i · v·dt = Σ_l Σ_{i in the gap} P_l(x_i) v·dt − Σ_l Σ_i I_l(ξ_i) v·dt, and the rail
    // inertia over the gap sums to zero over a passage (∫ ẅ dt = 0 at a fixed point; in the
    // wavenumber domain the integrand carries (Ω + kv)² = 0 at k = −Ω/v), but for the lead-in of
    // the first axle and the tail of the last, which the record's 1 m margins cut.
    let train = wagons(120, 5.0);
    assert_eq!(train.axle_count(), 240);
    let speed = 23.0;
    let site_in = SiteInput::default();
    let p = simulate_train(&train_spec(
        train.clone(),
        speed,
        ProfileInput::Synthetic {
            track_class: 6,
            seed: 5,
        },
        site_in.clone(),
    ))
    .unwrap();
    assert_eq!(p.static_axle_loads_n.len(), 240);
    assert_eq!(p.contact_force.force_n.len(), 240);
    assert_eq!(p.pair_readings_n.len(), 240);
    assert_eq!(p.vehicles.as_ref().map(Vec::len), Some(120));
    // The truth, by a second evaluation: the contact forces from the set-up's closed form.
    let track = Track::from_input(&TrackInput::default()).unwrap();
    let profile = Profile::from_input(&p_profile()).unwrap();
    let site = Site::from_input(&site_in).unwrap();
    let setup = PassageSetup::for_train(&track, &train, speed, &wavenumbers(&profile), 0.25, false)
        .unwrap();
    let c = setup.phasors(&profile).unwrap();
    let dt = 1.0 / p.signals.sample_rate_hz;
    let dx = speed * dt;
    let t0 = p.signals.t0_s;
    let s = train.axle_positions();
    let mut worst_pulse: f64 = 0.0;
    for (pair, &xp) in p.signals.pairs.iter().zip(&site.pair_x_m) {
        let rec = &pair.load_n;
        // The pulses: runs above half the lightest axle load, one per axle, centred where the
        // axle stands at the pair.
        let mut runs = Vec::new();
        let mut i = 0;
        while i < rec.len() {
            if rec[i] > 0.5 * 214e3 {
                let a = i;
                while i < rec.len() && rec[i] > 0.5 * 214e3 {
                    i += 1;
                }
                runs.push((a, i));
            }
            i += 1;
        }
        assert_eq!(runs.len(), 240);
        let mut truth_total = 0.0;
        for (l, &(a, b)) in runs.iter().enumerate() {
            let centre = ((xp - s[l]) / speed - t0) / dt;
            assert!((0.5 * (a + b - 1) as f64 - centre).abs() <= 1.0, "axle {l}");
            let mut truth = 0.0;
            for i in a.saturating_sub(3)..(b + 3).min(rec.len()) {
                let x = speed * (t0 + i as f64 * dt) + s[l];
                if (xp - x).abs() < 0.5 * site.gap_m {
                    truth += setup.contact_force(&c, l, x) * dx;
                }
            }
            let got: f64 = rec[a..b].iter().sum::<f64>() * dx;
            // Within one pulse the rail inertia does not cancel: it is a few N over the gap.
            worst_pulse = worst_pulse.max((got - truth).abs() / truth);
            truth_total += truth;
        }
        let total: f64 = rec.iter().sum::<f64>() * dx;
        let rel = (total - truth_total) / truth_total;
        eprintln!("pair at {xp}: Σ s v dt = {total:.1} N·m, truth {truth_total:.1} ({rel:.2e})");
        assert!(rel.abs() < 5e-6, "{rel}");
    }
    eprintln!("worst pulse: {worst_pulse:.2e}");
    assert!(worst_pulse < 1e-3);
}

fn p_profile() -> ProfileInput {
    ProfileInput::Synthetic {
        track_class: 6,
        seed: 5,
    }
}

#[test]
fn a_train_file_names_the_field_at_fault() {
    let lookup = |n: &str| {
        Vehicle::preset(n).ok_or_else(|| {
            railwim::model::InvalidInput::new("vehicle", format!("unknown vehicle '{n}'"))
        })
    };
    let doc: TrainDocument = serde_json::from_str(
        r#"{"vehicles": [{"vehicle": "freight-wagon"}, {"vehicle": "alfa-pendular", "gap_m": 3},
            {"vehicle": "freight-wagon"}, {"vehicle": "freight-wagon", "gap_m": -2}],
            "direction": "down"}"#,
    )
    .unwrap();
    assert_eq!(
        doc.resolve(lookup).unwrap_err().field,
        "train.vehicles[3].gap_m"
    );
    let doc: TrainDocument =
        serde_json::from_str(r#"{"vehicles": [{"vehicle": "freight-wagon"}, {"vehicle": "x"}]}"#)
            .unwrap();
    assert_eq!(
        doc.resolve(lookup).unwrap_err().field,
        "train.vehicles[1].vehicle"
    );
    let doc: TrainDocument = serde_json::from_str(
        r#"{"vehicles": [{"vehicle": "freight-wagon", "axle_loads_n": [1e5]}]}"#,
    )
    .unwrap();
    assert_eq!(
        doc.resolve(lookup).unwrap_err().field,
        "train.vehicles[0].axle_loads_n"
    );
    // A vehicle object, checked as a vehicle file is.
    let mut def = Vehicle::preset("freight-wagon").unwrap().def().clone();
    def.axles[1].x_m = 1.0;
    let doc = TrainDocument {
        vehicles: vec![TrainVehicleInput {
            flats: None,
            vehicle: VehicleRef::Object(Box::new(def)),
            axle_loads_n: None,
            wheel_loads_n: None,
            gap_m: None,
        }],
        direction: Direction::Up,
    };
    assert_eq!(
        doc.resolve(lookup).unwrap_err().field,
        "train.vehicles[0].vehicle.axles[1].x_m"
    );
    // The gaps and positions of a valid file.
    let doc: TrainDocument = serde_json::from_str(
        r#"{"vehicles": [{"vehicle": "freight-wagon"}, {"vehicle": "freight-wagon", "gap_m": 3.5},
            {"vehicle": "freight-wagon"}]}"#,
    )
    .unwrap();
    let t = doc.resolve(lookup).unwrap();
    assert_eq!(
        t.axle_positions(),
        vec![0.0, -6.0, -9.5, -15.5, -20.5, -26.5]
    );
    assert_eq!(t.direction, Direction::Up);
}

/// On sleepers (docs/model.md §11): wagons 3 and 8 of twelve, whose neighbours are alike and whose
/// pitch (6 m + 5.4 m) is 19 sleeper bays, meet the same sleepers and the same profile at the site
/// and read alike there; the leading wagon, with no neighbour ahead, differs by the coupling.
#[test]
fn on_sleepers_identical_wagons_far_apart_read_alike_at_the_site() {
    let profile = ProfileInput::Synthetic {
        track_class: 6,
        seed: 2,
    };
    let spec = TrainSpec {
        engine: EngineChoice {
            support: Support::Discrete,
            contact: Some(ContactLaw::Hertz),
        },
        ..train_spec(wagons(12, 5.4), 40.0, profile, SiteInput::default())
    };
    let p = simulate_train(&spec).unwrap();
    let q = p.static_axle_loads_n[0];
    for a in 0..2 {
        let (x, y) = (&p.pair_readings_n[6 + a], &p.pair_readings_n[16 + a]);
        let d = max_abs(&x.iter().zip(y).map(|(u, v)| u - v).collect::<Vec<_>>());
        let lead = max_abs(
            &p.pair_readings_n[a]
                .iter()
                .zip(y)
                .map(|(u, v)| u - v)
                .collect::<Vec<_>>(),
        );
        eprintln!("axle {a}: wagon 3 − wagon 8 {d:.3} N, leading − wagon 8 {lead:.1} N");
        assert!(d < 1e-4 * q, "{d} N");
        assert!(lead > d, "{lead} N against {d} N");
    }
}
