//! Two-rail sites (docs/model.md §9, docs/signals.md "Two-rail sites"): simulated passages and
//! their signals per rail, reading both rails' raw signals back, the logger CSV with rail-tagged
//! columns, and the refusals.

use railwim::model::discrete::{ContactLaw, EngineChoice, Support};
use railwim::model::rails::Rail;
use railwim::model::site::{Rails, Site, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::train::{Direction, Train};
use railwim::model::unevenness::{HarmonicInput, ProfileInput};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::model::warning::WarningCode;
use railwim::wim::identify::read_train;
use railwim::wim::logger::{parse_logger_csv, write_logger_csv};
use railwim::wim::signals::read_signals;
use railwim::wim::simulation::{
    Passage, Signals, SimulationSpec, TrainSpec, simulate, simulate_train,
};
use railwim::wim::train::QUIET_M;

const SPEED: f64 = 30.0;
const RATE: f64 = 5000.0;

fn site(rails: Rails) -> SiteInput {
    SiteInput {
        rails,
        ..SiteInput::default()
    }
}

fn harmonics(list: &[(f64, f64, f64)]) -> Vec<HarmonicInput> {
    list.iter()
        .map(|&(wavelength_m, amplitude_m, phase_rad)| HarmonicInput {
            wavelength_m,
            amplitude_m,
            phase_rad,
        })
        .collect()
}

/// r only (c = 0): three wavelengths the wagon's wheels feel.
fn vertical_only() -> ProfileInput {
    ProfileInput::Harmonics {
        harmonics: harmonics(&[(3.1, 4e-4, 0.3), (7.7, 1.2e-3, 2.1), (17.0, 2.5e-3, -1.0)]),
        cross_level_harmonics: None,
    }
}

/// r and c.
fn with_cross_level() -> ProfileInput {
    ProfileInput::Harmonics {
        harmonics: harmonics(&[(3.1, 4e-4, 0.3), (7.7, 1.2e-3, 2.1), (17.0, 2.5e-3, -1.0)]),
        cross_level_harmonics: Some(harmonics(&[(4.3, 6e-4, 1.1), (11.0, 1.5e-3, -2.4)])),
    }
}

fn spec(
    vehicle: &str,
    rails: Rails,
    profile: ProfileInput,
    wheels: Option<Vec<f64>>,
) -> SimulationSpec {
    spec_on(EngineChoice::default(), vehicle, rails, profile, wheels)
}

/// On sleepers, Hertz contact (docs/model.md §11).
const SLEEPERS: EngineChoice = EngineChoice {
    support: Support::Discrete,
    contact: Some(ContactLaw::Hertz),
};

fn spec_on(
    engine: EngineChoice,
    vehicle: &str,
    rails: Rails,
    profile: ProfileInput,
    wheels: Option<Vec<f64>>,
) -> SimulationSpec {
    SimulationSpec {
        flats: Vec::new(),
        engine,
        vehicle: Vehicle::preset(vehicle).unwrap(),
        axle_loads_n: None,
        wheel_loads_n: wheels,
        speed_mps: SPEED,
        profile,
        site: site(rails),
        track: TrackInput::default(),
        sample_rate_hz: RATE,
        noise_n: 0.0,
        noise_seed: 0,
    }
}

fn close(got: f64, want: f64, rel: f64, what: &str) {
    assert!(
        (got - want).abs() <= rel * want.abs().max(1.0),
        "{what}: {got} vs {want}"
    );
}

fn rails_of(p: &Passage) -> [&railwim::wim::simulation::RailPassage; 2] {
    let r = p.rails.as_ref().expect("a two-rail passage");
    [&r.left, &r.right]
}

/// Equal wheel loads and c = 0: each rail carries exactly half of the lumped passage, reading by
/// reading and sample by sample; the sums are the lumped passage.
#[test]
fn equal_wheels_without_cross_level_are_each_half_the_lumped_passage() {
    equal_wheels_are_half_the_lumped_passage(EngineChoice::default());
}

/// The same on sleepers: each rail's half-track under its wheels is half the lumped track under
/// the axles, and bounce without roll is the lumped vehicle.
#[test]
fn on_sleepers_equal_wheels_without_cross_level_are_each_half_the_lumped_passage() {
    equal_wheels_are_half_the_lumped_passage(SLEEPERS);
}

fn equal_wheels_are_half_the_lumped_passage(engine: EngineChoice) {
    let on = |rails| spec_on(engine, "freight-wagon", rails, vertical_only(), None);
    let lumped = simulate(&on(Rails::Lumped)).unwrap();
    let both = simulate(&on(Rails::Both)).unwrap();
    assert!(lumped.rails.is_none());
    assert!(lumped.signals.pairs.iter().all(|p| p.rail.is_none()));
    let np = lumped.signals.pairs.len();
    assert_eq!(both.signals.pairs.len(), 2 * np);
    for (r, rail) in rails_of(&both).into_iter().zip(Rail::BOTH) {
        for (j, (w, a)) in r
            .pair_readings_n
            .iter()
            .zip(&lumped.pair_readings_n)
            .enumerate()
        {
            for (g, l) in w.iter().zip(a) {
                close(*g, 0.5 * l, 1e-9, &format!("{rail:?} axle {j} reading"));
            }
        }
        for (g, l) in r.p_dyn_n.iter().zip(&lumped.p_dyn_n) {
            close(*g, 0.5 * l, 1e-9, "p_dyn");
        }
        for (g, l) in r
            .static_wheel_loads_n
            .iter()
            .zip(&lumped.static_axle_loads_n)
        {
            close(*g, 0.5 * l, 1e-12, "static wheel load");
        }
        for (w, a) in r.contact_force_n.iter().zip(&lumped.contact_force.force_n) {
            for (g, l) in w.iter().zip(a) {
                close(*g, 0.5 * l, 1e-9, "contact force");
            }
        }
        // This rail's pairs: the site's, in its order, each half the lumped signal.
        let pairs = &both.signals.pairs[rail.index() * np..(rail.index() + 1) * np];
        for (p, l) in pairs.iter().zip(&lumped.signals.pairs) {
            assert_eq!(p.rail, Some(rail));
            assert_eq!(p.x_m, l.x_m);
            assert_eq!(p.load_n.len(), l.load_n.len());
            let scale = l.load_n.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (g, v) in p.load_n.iter().zip(&l.load_n) {
                assert!((g - 0.5 * v).abs() <= 1e-9 * scale, "{g} vs {}", 0.5 * v);
            }
        }
    }
    // The passage's own arrays are the sums: the lumped passage's.
    assert_eq!(both.contact_force.x_m, lumped.contact_force.x_m);
    for (w, a) in both.pair_readings_n.iter().zip(&lumped.pair_readings_n) {
        for (g, l) in w.iter().zip(a) {
            close(*g, *l, 1e-9, "summed reading");
        }
    }
    for (g, l) in both.p_dyn_n.iter().zip(&lumped.p_dyn_n) {
        close(*g, *l, 1e-9, "summed p_dyn");
    }
    assert_eq!(both.static_axle_loads_n, lumped.static_axle_loads_n);
}

/// The freight wagon's axle loads split 60/40, left heavier.
fn split_60_40() -> Vec<f64> {
    Vehicle::preset("freight-wagon")
        .unwrap()
        .def()
        .static_loads()
        .iter()
        .flat_map(|q| [0.6 * q, 0.4 * q])
        .collect()
}

/// A 60/40 split: the rails' readings differ as the wheel loads do, up to the dynamic part;
/// their sum is the lumped passage with the same wheels up to the coupling of the symmetric and
/// antisymmetric modes through the two unequal Hertz springs.
#[test]
fn unequal_wheels_read_as_their_loads_and_sum_to_the_lumped_passage() {
    let w = split_60_40();
    let lumped = simulate(&spec(
        "freight-wagon",
        Rails::Lumped,
        vertical_only(),
        Some(w.clone()),
    ))
    .unwrap();
    let both = simulate(&spec(
        "freight-wagon",
        Rails::Both,
        vertical_only(),
        Some(w.clone()),
    ))
    .unwrap();
    let [left, right] = rails_of(&both);
    let mut worst_coupling: f64 = 0.0;
    for j in 0..lumped.pair_readings_n.len() {
        let (ql, qr) = (w[2 * j], w[2 * j + 1]);
        assert_eq!(left.static_wheel_loads_n[j], ql);
        assert_eq!(right.static_wheel_loads_n[j], qr);
        let q = ql + qr;
        // The dynamic spread: how far the lumped readings stray from the axle load.
        let spread = lumped.pair_readings_n[j]
            .iter()
            .fold(0.0f64, |m, v| m.max((v - q).abs()));
        assert!(spread > 1e3, "the profile moves the wheels: {spread}");
        let dq = left.p_dyn_n[j] - right.p_dyn_n[j];
        assert!(
            (dq - (ql - qr)).abs() <= spread,
            "axle {j}: ΔP_dyn {dq} against ΔQ {} (spread {spread})",
            ql - qr
        );
        for (i, l) in lumped.pair_readings_n[j].iter().enumerate() {
            let s = left.pair_readings_n[j][i] + right.pair_readings_n[j][i];
            assert_eq!(s, both.pair_readings_n[j][i]);
            worst_coupling = worst_coupling.max((s - l).abs() / spread);
        }
    }
    eprintln!("sum against lumped, worst |Δ| / dynamic spread: {worst_coupling:e}");
    assert!(worst_coupling < 0.05, "{worst_coupling}");
}

/// The wagon as a one-vehicle train of `direction` with wheel loads `w`.
fn wagon_train(direction: Direction, w: &[f64]) -> Train {
    let v = LoadedVehicle::with_loads(Vehicle::preset("freight-wagon").unwrap(), None, Some(w))
        .unwrap();
    Train::new(vec![(v, 0.0)], direction).unwrap()
}

fn train_spec_on(
    engine: EngineChoice,
    train: Train,
    site: SiteInput,
    profile: ProfileInput,
) -> TrainSpec {
    TrainSpec {
        engine,
        train,
        speed_mps: SPEED,
        profile,
        site,
        track: TrackInput::default(),
        sample_rate_hz: RATE,
        noise_n: 150.0,
        noise_seed: 11,
    }
}

/// The whole world turned end for end: a down train over the mirrored site and profile, its
/// wheels on the other rails, is the up train's passage with rails swapped and pairs reversed,
/// gauge noise included.
#[test]
fn a_down_train_over_the_mirror_is_the_up_train_with_rails_swapped() {
    down_over_the_mirror_is_up_with_rails_swapped(EngineChoice::default());
}

/// The same on sleepers, Hertz contact, bounce and roll in time: the mirrored site's sleepers are
/// the site's own.
#[test]
fn on_sleepers_a_down_train_over_the_mirror_is_the_up_train_with_rails_swapped() {
    down_over_the_mirror_is_up_with_rails_swapped(SLEEPERS);
}

fn down_over_the_mirror_is_up_with_rails_swapped(engine: EngineChoice) {
    let w = split_60_40();
    let train_spec = |t, s, p| train_spec_on(engine, t, s, p);
    let up = simulate_train(&train_spec(
        wagon_train(Direction::Up, &w),
        site(Rails::Both),
        with_cross_level(),
    ))
    .unwrap();
    let s = SiteInput::default();
    let mirror_site = SiteInput {
        start_m: -(s.start_m + f64::from(s.pairs) * s.sleeper_spacing_m),
        rails: Rails::Both,
        ..s
    };
    // r'(x) = r(−x): phase −φ; c'(x) = r'_L − r'_R = r_R(−x) − r_L(−x) = −c(−x): phase π − φ.
    let ProfileInput::Harmonics {
        harmonics: r,
        cross_level_harmonics: Some(c),
    } = with_cross_level()
    else {
        unreachable!()
    };
    let flip = |list: &[HarmonicInput], shift: f64| -> Vec<HarmonicInput> {
        list.iter()
            .map(|h| HarmonicInput {
                phase_rad: shift - h.phase_rad,
                ..h.clone()
            })
            .collect()
    };
    let mirror_profile = ProfileInput::Harmonics {
        harmonics: flip(&r, 0.0),
        cross_level_harmonics: Some(flip(&c, std::f64::consts::PI)),
    };
    let swapped: Vec<f64> = w.chunks(2).flat_map(|p| [p[1], p[0]]).collect();
    let down = simulate_train(&train_spec(
        wagon_train(Direction::Down, &swapped),
        mirror_site,
        mirror_profile,
    ))
    .unwrap();
    assert_eq!(down.direction, Some(Direction::Down));
    let np = s.pairs as usize;
    let [ul, ur] = rails_of(&up);
    let [dl, dr] = rails_of(&down);
    for (d, u) in [(dl, ur), (dr, ul)] {
        assert_eq!(d.static_wheel_loads_n, u.static_wheel_loads_n);
        for (dj, uj) in d.pair_readings_n.iter().zip(&u.pair_readings_n) {
            for (q, g) in dj.iter().enumerate() {
                close(*g, uj[np - 1 - q], 1e-9, "reading");
            }
        }
        let n = up.contact_force.x_m.len();
        for (dj, uj) in d.contact_force_n.iter().zip(&u.contact_force_n) {
            for (i, g) in dj.iter().enumerate() {
                close(*g, uj[n - 1 - i], 1e-9, "contact force");
            }
        }
    }
    for (i, x) in down.contact_force.x_m.iter().enumerate() {
        close(
            *x,
            -up.contact_force.x_m[up.contact_force.x_m.len() - 1 - i],
            1e-12,
            "x",
        );
    }
    // The records: the down left pair q is the up right pair np − 1 − q, sample for sample.
    for (q, p) in down.signals.pairs.iter().enumerate() {
        let (rail, k) = (Rail::BOTH[q / np], q % np);
        assert_eq!(p.rail, Some(rail));
        let u = &up.signals.pairs[rail.other().index() * np + np - 1 - k];
        assert_eq!(p.load_n.len(), u.load_n.len());
        close(p.x_m, -u.x_m, 1e-12, "pair x");
        let scale = u.load_n.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (g, v) in p.load_n.iter().zip(&u.load_n) {
            assert!((g - v).abs() <= 1e-9 * scale, "pair {q}: {g} vs {v}");
        }
    }
}

/// The raw record of a two-rail passage read back: every wheel's reading within the pulse's
/// own variation over its central half (5e-3, as for one rail, tests/method/train_signals.rs), the
/// lumped readings their sums.
#[test]
fn both_rails_raw_signals_read_back_each_wheel() {
    raw_signals_read_back_each_wheel(EngineChoice::default());
}

/// The same on sleepers: the raw record of the discrete engine's half-tracks, read back.
#[test]
fn on_sleepers_both_rails_raw_signals_read_back_each_wheel() {
    raw_signals_read_back_each_wheel(SLEEPERS);
}

fn raw_signals_read_back_each_wheel(engine: EngineChoice) {
    let both = simulate(&spec_on(
        engine,
        "freight-wagon",
        Rails::Both,
        with_cross_level(),
        Some(split_60_40()),
    ))
    .unwrap();
    let r = read_signals(&both.signals).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.direction, Direction::Up);
    close(r.speed_mps, SPEED, 1e-3, "speed");
    let rails = r.rail_readings_n.as_ref().unwrap();
    let np = both.pair_readings_n[0].len();
    for (rail, passage) in Rail::BOTH.into_iter().zip(rails_of(&both)) {
        for (j, want) in passage.pair_readings_n.iter().enumerate() {
            for k in 0..np {
                let got = rails[rail.index()][j][k].unwrap();
                assert!(
                    (got - want[k]).abs() / want[k] < 5e-3,
                    "{rail:?} axle {j} pair {k}: {got} vs {}",
                    want[k]
                );
            }
        }
    }
    for (j, row) in r.readings_n.iter().enumerate() {
        for (k, v) in row.iter().enumerate() {
            assert_eq!(
                v.unwrap(),
                rails[0][j][k].unwrap() + rails[1][j][k].unwrap()
            );
            let want = both.pair_readings_n[j][k];
            assert!((v.unwrap() - want).abs() / want < 5e-3);
        }
    }
    // A train reading of the same record carries the rails' readings.
    let t = read_train(&both.signals, &[], QUIET_M).unwrap();
    assert_eq!(t.rails, r.used_rail_readings());
    assert_eq!(t.readings_n, r.used_readings());
}

/// A dead gauge on the right rail: that pair is left out, named with its rail; the left wheels
/// keep their readings there, the right wheels and the lumped readings lose that position.
#[test]
fn a_dead_gauge_on_the_right_rail_drops_only_the_right_wheels_there() {
    let both = simulate(&spec(
        "freight-wagon",
        Rails::Both,
        with_cross_level(),
        Some(split_60_40()),
    ))
    .unwrap();
    let np = both.pair_readings_n[0].len();
    let mut s = both.signals.clone();
    let dead = np + 2;
    s.pairs[dead].load_n.iter_mut().for_each(|v| *v *= 0.001);
    let r = read_signals(&s).unwrap();
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    assert_eq!(
        r.warnings[0].code,
        WarningCode::PairDead,
        "{}",
        r.warnings[0]
    );
    assert_eq!(r.warnings[0].pairs, [dead], "{}", r.warnings[0]);
    let [left, right] = r.used_rail_readings().unwrap();
    let lumped = r.used_readings();
    for j in 0..both.pair_readings_n.len() {
        assert_eq!(left[j].len(), np);
        assert_eq!(right[j].len(), np - 1);
        assert_eq!(lumped[j].len(), np - 1);
        let rails = r.rail_readings_n.as_ref().unwrap();
        assert!(rails[0][j][2].is_some() && rails[1][j][2].is_none());
        assert!(r.readings_n[j][2].is_none());
    }
    // The reading is unchanged where the dead gauge is not.
    let clean = read_signals(&both.signals).unwrap();
    let cl = clean.rail_readings_n.as_ref().unwrap();
    let dl = r.rail_readings_n.as_ref().unwrap();
    assert_eq!(cl[0], dl[0]);
}

#[test]
fn a_two_rail_record_round_trips_through_the_logger_csv() {
    let both = simulate(&spec(
        "freight-wagon",
        Rails::Both,
        with_cross_level(),
        None,
    ))
    .unwrap();
    let two = Site::from_input(&site(Rails::Both)).unwrap();
    let lumped_site = Site::from_input(&site(Rails::Lumped)).unwrap();
    let csv = write_logger_csv(&both.signals);
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("t_s,pair_0@25.3m@left,"), "{header}");
    assert!(header.ends_with(",pair_5@28.3m@right"), "{header}");
    let back = parse_logger_csv(&csv, &two).unwrap();
    assert_eq!(back, both.signals);
    // Interleaved channels read the same record: the tag says the rail.
    let interleaved: String = csv
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let mut out = vec![c[0]];
            for k in 0..6 {
                out.push(c[1 + k]);
                out.push(c[7 + k]);
            }
            out.join(",") + "\n"
        })
        .collect();
    assert_eq!(parse_logger_csv(&interleaved, &two).unwrap(), both.signals);
    // A two-rail record at a lumped site, and a lumped record at a two-rail site: the column is named.
    let e = parse_logger_csv(&csv, &lumped_site).unwrap_err();
    assert_eq!(e.field, "csv.header[1]", "{e:?}");
    let lumped = simulate(&spec(
        "freight-wagon",
        Rails::Lumped,
        with_cross_level(),
        None,
    ))
    .unwrap();
    let e = parse_logger_csv(&write_logger_csv(&lumped.signals), &two).unwrap_err();
    assert_eq!(e.field, "csv.header[1]", "{e:?}");
    // One left column too many, one right column short.
    let retagged = csv.replacen("28.3m@right", "28.3m@left", 1);
    let e = parse_logger_csv(&retagged, &two).unwrap_err();
    assert_eq!(e.field, "csv.header[12]", "{e:?}");
    let short: String = csv
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect();
    let e = parse_logger_csv(&short, &two).unwrap_err();
    assert_eq!(e.field, "csv.header", "{e:?}");
    // A bad cell is named with its rail.
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[3].split(',').map(str::to_string).collect();
    cells[8] = "x".into();
    lines[3] = cells.join(",");
    let e = parse_logger_csv(&(lines.join("\n") + "\n"), &two).unwrap_err();
    assert_eq!(e.field, "csv.line[4].right.pair_1", "{e:?}");
}

#[test]
fn records_that_do_not_fit_two_rails_are_refused_naming_the_field() {
    let both = simulate(&spec(
        "freight-wagon",
        Rails::Both,
        with_cross_level(),
        None,
    ))
    .unwrap();
    let np = both.pair_readings_n[0].len();
    let refused = |s: &Signals| read_signals(s).unwrap_err().field;
    let mut mixed = both.signals.clone();
    mixed.pairs[3].rail = None;
    assert_eq!(refused(&mixed), "passage.pairs[3].rail");
    let mut first = both.signals.clone();
    first.pairs[0].rail = None;
    assert_eq!(refused(&first), "passage.pairs[1].rail");
    let mut moved = both.signals.clone();
    moved.pairs[np + 2].x_m += 0.01;
    assert_eq!(refused(&moved), format!("passage.pairs[{}].x_m", np + 2));
    let mut fewer = both.signals.clone();
    fewer.pairs.pop();
    assert_eq!(refused(&fewer), "passage.pairs");
    let mut unordered = both.signals.clone();
    unordered.pairs.swap(1, 2);
    assert_eq!(refused(&unordered), "passage.pairs[2].x_m");
    // Interleaved but each rail in order is a record of both rails.
    let mut interleaved = both.signals.clone();
    let right = interleaved.pairs.split_off(np);
    interleaved.pairs = interleaved
        .pairs
        .into_iter()
        .zip(right)
        .flat_map(|(l, r)| [l, r])
        .collect();
    let a = read_signals(&interleaved).unwrap();
    let b = read_signals(&both.signals).unwrap();
    assert_eq!(a.rail_readings_n, b.rail_readings_n);
    assert_eq!(a.readings_n, b.readings_n);
}

#[test]
fn a_vehicle_without_roll_data_is_refused_at_a_two_rail_site() {
    let mut def = Vehicle::preset("freight-wagon").unwrap().def().clone();
    def.name = "no-roll".into();
    def.bodies[0].roll_inertia_kg_m2 = None;
    let mut s = spec("freight-wagon", Rails::Both, vertical_only(), None);
    s.vehicle = def.clone().check().unwrap();
    let e = simulate(&s).unwrap_err();
    assert!(e.field.ends_with("bodies[0].roll_inertia_kg_m2"), "{e:?}");
    // The same vehicle at a lumped site needs no roll data.
    s.site = site(Rails::Lumped);
    assert!(simulate(&s).is_ok());
}

#[test]
fn a_train_file_gives_wheel_loads_or_axle_loads_not_both() {
    use railwim::wim::simulation::{TrainDocument, TrainVehicleInput, VehicleRef};
    let w = split_60_40();
    let doc = |axles: Option<Vec<f64>>, wheels: Option<Vec<f64>>| TrainDocument {
        vehicles: vec![TrainVehicleInput {
            flats: None,
            vehicle: VehicleRef::Name("freight-wagon".into()),
            axle_loads_n: axles,
            wheel_loads_n: wheels,
            gap_m: None,
        }],
        direction: Direction::Up,
    };
    let lookup = |n: &str| {
        Vehicle::preset(n).ok_or_else(|| railwim::model::InvalidInput::new("vehicle", "unknown"))
    };
    let t = doc(None, Some(w.clone())).resolve(lookup).unwrap();
    assert_eq!(t.vehicles[0].wheel_loads_n[0], [w[0], w[1]]);
    let e = doc(Some(vec![1e5, 1e5]), Some(w))
        .resolve(lookup)
        .unwrap_err();
    assert_eq!(e.field, "train.vehicles[0].wheel_loads_n");
}
