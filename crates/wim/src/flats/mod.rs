//! Wheel flats (docs/model.md §12): a simulation's flats placed in the time-domain engine's frame
//! and their true impacts echoed in the passage.

pub mod detect;
pub mod table;
#[cfg(test)]
mod two_rail_tests;

use railwim_model::InvalidInput;
use railwim_model::discrete::{ContactLaw, EngineChoice, Strike, Support};
use railwim_model::flat::{Flat, FlatEcho, Impact};
use railwim_model::rails::Rail;
use railwim_model::site::{Rails, Site};
use railwim_model::train::Train;

/// The field a flat's error names: `flats[i]…` for a one-vehicle simulation, within its vehicle
/// (`train.vehicles[k].flats[i]…`) for a train.
fn flat_field(single: bool, vehicle: usize, flat: usize, tail: &str) -> String {
    if single {
        format!("flats[{flat}]{tail}")
    } else {
        format!("train.vehicles[{vehicle}].flats[{flat}]{tail}")
    }
}

/// Whether `train`'s flats can be run as asked: they need the time-domain engine with Hertz
/// contact (a flat's wheel leaves the rail and strikes it), and at a lumped site a flat belongs to
/// a wheelset, so a `wheel` is refused there. Errors name `flats`. `single`: a one-vehicle
/// simulation (its flats are the request's top-level `flats`). At a two-rail site a flat is on
/// its `wheel`, or on both wheels of its axle when it names none.
pub fn check_flats(
    train: &Train,
    engine: EngineChoice,
    site: &Site,
    single: bool,
) -> Result<(), InvalidInput> {
    let Some(k) = train.vehicles.iter().position(|v| !v.flats.is_empty()) else {
        return Ok(());
    };
    let field = if single {
        "flats".to_string()
    } else {
        format!("train.vehicles[{k}].flats")
    };
    if engine.support == Support::Continuous {
        return Err(InvalidInput::new(
            field,
            "need discrete support (support: discrete): only the time-domain engine runs a wheel that leaves the rail",
        ));
    }
    if engine.contact_law() == ContactLaw::Linear {
        return Err(InvalidInput::new(
            field,
            "need hertz contact: a linear contact spring pulls the wheel into the flat instead of letting it leave the rail",
        ));
    }
    for (k, v) in train.vehicles.iter().enumerate() {
        for (i, f) in v.flats.iter().enumerate() {
            if f.wheel.is_some() && site.rails != Rails::Both {
                return Err(InvalidInput::new(
                    flat_field(single, k, i, ".wheel"),
                    "names a wheel, but at a lumped site a flat is on both wheels of its wheelset at the same angle: leave wheel out",
                ));
            }
        }
    }
    Ok(())
}

/// A flat on one of a run's contacts, and the index of the flat it came from in the train's list
/// (vehicle by vehicle).
pub type FramedFlat = ((usize, Flat), usize);

/// Every flat of `train` placed in the engine's frame (the train running up, its leading axle at
/// x = 0 at t = 0): on its contact, with its centre's contact point from the axle's contact point
/// when the record's first sample is taken (t0_s) and the flat's angle. At a lumped site the
/// contact is the axle j; at a two-rail site (`two_rails`) it is the wheel 2j + r on the frame's
/// rail r (the site's rail of the flat's `wheel` running up, the other rail running `down`: the
/// frame is mirrored), and a flat without a wheel is placed on both. Each entry's second part is
/// the index of the flat it came from in the train's list (vehicle by vehicle), as [`echoes`]
/// takes it.
pub fn frame_flats(
    train: &Train,
    speed_mps: f64,
    t0_s: f64,
    two_rails: bool,
    down: bool,
) -> Result<Vec<FramedFlat>, InvalidInput> {
    let axle_x = train.axle_positions();
    let mut out = Vec::new();
    let mut n = 0;
    for (k, (v, axles)) in train.vehicles.iter().zip(train.vehicle_axles()).enumerate() {
        let radius = v.def.wheel_radius();
        for (i, f) in v.flats.iter().enumerate() {
            let j = axles.start + f.axle;
            let Some(&s) = axle_x.get(j).filter(|_| f.axle < axles.len()) else {
                return Err(InvalidInput::new(
                    flat_field(train.vehicles.len() == 1, k, i, ".axle"),
                    format!("is {} but the vehicle has {} axles", f.axle, axles.len()),
                ));
            };
            let flat = f
                .placed(radius, speed_mps * t0_s + s)
                .map_err(|e| InvalidInput::new(flat_field(false, k, i, ""), e.message))?;
            if two_rails {
                let wheels: &[Rail] = match &f.wheel {
                    Some(w) => std::slice::from_ref(w),
                    None => &Rail::BOTH,
                };
                for &w in wheels {
                    let frame_rail = if down { w.other() } else { w };
                    out.push(((2 * j + frame_rail.index(), flat), n));
                }
            } else {
                out.push(((j, flat), n));
            }
            n += 1;
        }
    }
    Ok(out)
}

/// The flats as the passage echoes them, one per flat of the train (vehicle by vehicle), each
/// with its true impacts (site coordinates: the frame's x, mirrored for a `down` train): the
/// strikes of the engine's flats that `sources` (the second parts of [`frame_flats`]'s entries,
/// in the run's order) trace to it. At a two-rail site (`two_rails`) each impact names the wheel
/// that struck, the site's rail of its contact 2j + r. The axle is the train's (running order);
/// [`by_vehicle`] puts a train's back into its vehicles.
pub fn echoes(
    train: &Train,
    strikes: &[Strike],
    sources: &[usize],
    two_rails: bool,
    down: bool,
) -> Option<Vec<FlatEcho>> {
    let inputs: Vec<(usize, &railwim_model::flat::FlatInput)> = train
        .vehicles
        .iter()
        .zip(train.vehicle_axles())
        .flat_map(|(v, axles)| v.flats.iter().map(move |f| (axles.start, f)))
        .collect();
    if inputs.is_empty() {
        return None;
    }
    let sign = if down { -1.0 } else { 1.0 };
    let wheel = |contact: usize| {
        two_rails.then(|| {
            let frame = Rail::BOTH[contact % 2];
            if down { frame.other() } else { frame }
        })
    };
    Some(
        inputs
            .iter()
            .enumerate()
            .map(|(n, &(first, f))| {
                let mut impacts: Vec<Impact> = strikes
                    .iter()
                    .filter(|s| sources.get(s.flat) == Some(&n))
                    .map(|s| Impact {
                        x_m: sign * s.x_m,
                        peak_n: s.peak_n,
                        wheel: wheel(s.contact),
                    })
                    .collect();
                // Both wheels' strikes of a flat on both, in time order: along the travel.
                impacts.sort_by(|a, b| (sign * a.x_m).total_cmp(&(sign * b.x_m)));
                let mut e = FlatEcho::new(f, impacts);
                e.axle += first;
                e
            })
            .collect(),
    )
}

/// A train's echoed flats (axles in running order, as [`echoes`] gives them) put back into its
/// vehicles, each axle again the index within its vehicle; `None` for a vehicle without flats.
pub fn by_vehicle(train: &Train, flats: Vec<FlatEcho>) -> Vec<Option<Vec<FlatEcho>>> {
    let ranges = train.vehicle_axles();
    let mut out: Vec<Option<Vec<FlatEcho>>> = vec![None; ranges.len()];
    for mut f in flats {
        if let Some(k) = ranges.iter().position(|r| r.contains(&f.axle)) {
            f.axle -= ranges[k].start;
            out[k].get_or_insert_with(Vec::new).push(f);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use railwim_model::discrete::engine::STRIKE_REACH_M;
    use railwim_model::discrete::{ContactLaw, EngineChoice, Support};
    use railwim_model::flat::{DEFAULT_WHEEL_RADIUS_M, FlatInput};
    use railwim_model::rails::Rail;
    use railwim_model::site::SiteInput;
    use railwim_model::track::TrackInput;
    use railwim_model::train::Direction;
    use railwim_model::unevenness::ProfileInput;
    use railwim_model::vehicle::{MOVING_MASS_LOAD_N, Vehicle};

    use crate::simulation::{
        Passage, SimulationSpec, TrainDocument, TrainSpec, TrainVehicleInput, VehicleRef, simulate,
        simulate_train,
    };

    const HERTZ: EngineChoice = EngineChoice {
        support: Support::Discrete,
        contact: Some(ContactLaw::Hertz),
    };

    fn flat(axle: usize, angle_rad: f64) -> FlatInput {
        FlatInput {
            axle,
            wheel: None,
            length_m: 0.05,
            angle_rad: Some(angle_rad),
            shape: None,
        }
    }

    fn spec(engine: EngineChoice, flats: Vec<FlatInput>) -> SimulationSpec {
        SimulationSpec {
            flats,
            engine,
            vehicle: Vehicle::preset("moving-mass").expect("preset"),
            axle_loads_n: None,
            wheel_loads_n: None,
            speed_mps: 30.0,
            profile: ProfileInput::Synthetic {
                track_class: 7,
                seed: 1,
            },
            site: SiteInput::default(),
            track: TrackInput::default(),
            sample_rate_hz: 5000.0,
            noise_n: 0.0,
            noise_seed: 0,
        }
    }

    fn train_spec(direction: Direction, flats: Vec<FlatInput>) -> Result<TrainSpec, String> {
        let doc = TrainDocument {
            vehicles: vec![TrainVehicleInput {
                vehicle: VehicleRef::Name("moving-mass".into()),
                axle_loads_n: None,
                wheel_loads_n: None,
                gap_m: None,
                flats: Some(flats),
            }],
            direction,
        };
        let train = doc
            .resolve(|n| Vehicle::preset(n).ok_or_else(|| unreachable!()))
            .map_err(|e| e.field)?;
        let s = spec(HERTZ, Vec::new());
        Ok(TrainSpec {
            train,
            speed_mps: s.speed_mps,
            profile: s.profile,
            site: s.site,
            track: s.track,
            sample_rate_hz: s.sample_rate_hz,
            noise_n: 0.0,
            noise_seed: 0,
            engine: HERTZ,
        })
    }

    #[test]
    fn flats_that_do_not_fit_are_refused_naming_flats() {
        let field = |s: SimulationSpec| simulate(&s).unwrap_err().field;
        let continuous = EngineChoice::default();
        assert_eq!(field(spec(continuous, vec![flat(0, 0.0)])), "flats");
        let linear = EngineChoice {
            contact: Some(ContactLaw::Linear),
            ..HERTZ
        };
        assert_eq!(field(spec(linear, vec![flat(0, 0.0)])), "flats");
        assert_eq!(field(spec(HERTZ, vec![flat(1, 0.0)])), "flats[0].axle");
        let left = FlatInput {
            wheel: Some(Rail::Left),
            ..flat(0, 0.0)
        };
        assert_eq!(
            field(spec(HERTZ, vec![flat(0, 0.0), left])),
            "flats[1].wheel"
        );
        let long = FlatInput {
            length_m: 0.3,
            ..flat(0, 0.0)
        };
        assert_eq!(field(spec(HERTZ, vec![long])), "flats[0]");
        assert_eq!(field(spec(HERTZ, vec![flat(0, f64::NAN)])), "flats[0]");
        // A two-rail site runs a wheel's flat, and refuses the same as a lumped one otherwise.
        let two = |engine: EngineChoice, flats: Vec<FlatInput>| {
            let mut s = spec(engine, flats);
            s.site.rails = railwim_model::site::Rails::Both;
            s
        };
        let right = FlatInput {
            wheel: Some(Rail::Right),
            ..flat(1, 0.0)
        };
        assert_eq!(
            field(two(HERTZ, vec![flat(0, 0.0), right])),
            "flats[1].axle"
        );
        let right_0 = FlatInput { axle: 0, ..right };
        assert_eq!(field(two(continuous, vec![right_0])), "flats");
        // In a train: the vehicle's own flats.
        assert_eq!(
            train_spec(Direction::Up, vec![flat(2, 0.0)]).unwrap_err(),
            "train.vehicles[0].flats[0].axle"
        );
        let mut t = train_spec(Direction::Up, vec![flat(0, 0.0)]).unwrap();
        t.engine = continuous;
        assert_eq!(
            simulate_train(&t).unwrap_err().field,
            "train.vehicles[0].flats"
        );
    }

    /// The echoed impacts of the passage's only flat, and where its centre met the rail when the
    /// record's first sample was taken (site x, m) and the direction of travel (±1).
    fn impacts_of(
        p: &Passage,
        flats: Option<&Vec<railwim_model::flat::FlatEcho>>,
    ) -> Vec<(f64, f64)> {
        let f = &flats.expect("echoed")[0];
        assert_eq!(f.axle, 0);
        assert!(p.support == Support::Discrete);
        f.impacts.iter().map(|i| (i.x_m, i.peak_n)).collect()
    }

    /// Every impact lands within the strike's reach past a point where the flat's centre meets
    /// the rail, `centre + k·2πR` (the centre fixed by the angle at the record's first sample),
    /// one revolution after the other, each above 1.5 times the wheel's (or axle's) static
    /// `load_n`.
    fn check_impacts(impacts: &[(f64, f64)], centre: f64, sign: f64, load_n: f64) {
        let c = std::f64::consts::TAU * DEFAULT_WHEEL_RADIUS_M;
        assert!(impacts.len() >= 10, "{impacts:?}");
        for &(x, peak) in impacts {
            let past = (sign * (x - centre)).rem_euclid(c);
            assert!(
                past > 0.0 && past < STRIKE_REACH_M,
                "{x} past {centre}: {past}"
            );
            assert!(peak > 1.5 * load_n, "{peak}");
        }
        for w in impacts.windows(2) {
            let step = sign * (w[1].0 - w[0].0);
            assert!((step - c).abs() < 0.02, "{w:?}");
        }
    }

    #[test]
    fn impacts_recur_every_revolution_where_the_angle_puts_them() {
        let angle = 1.0;
        let p = simulate(&spec(HERTZ, vec![flat(0, angle)])).unwrap();
        let impacts = impacts_of(&p, p.flats.as_ref());
        let v = p.speed_mps;
        // Up: the leading axle's contact point is at v·t0 when the first sample is taken.
        check_impacts(
            &impacts,
            v * p.signals.t0_s + DEFAULT_WHEEL_RADIUS_M * angle,
            1.0,
            MOVING_MASS_LOAD_N,
        );
        // The impacts cover the site: the record runs past it.
        let site_end = p.signals.pairs.last().unwrap().x_m;
        assert!(impacts.iter().any(|&(x, _)| x > site_end));

        // Down: the same in the mirrored frame, reported in site x.
        let t =
            simulate_train(&train_spec(Direction::Down, vec![flat(0, angle)]).unwrap()).unwrap();
        let vehicles = t.vehicles.as_ref().unwrap();
        assert!(t.flats.is_none());
        let impacts = impacts_of(&t, vehicles[0].flats.as_ref());
        check_impacts(
            &impacts,
            -(v * t.signals.t0_s + DEFAULT_WHEEL_RADIUS_M * angle),
            -1.0,
            MOVING_MASS_LOAD_N,
        );
    }

    #[test]
    fn a_flat_naming_no_wheel_strikes_on_both_wheels_at_a_two_rail_site() {
        // Both wheels slid together: each strikes where the angle puts the flat's centre, every
        // revolution, above its own static load; the echo names each strike's wheel.
        let angle = 1.0;
        let mut s = spec(HERTZ, vec![flat(0, angle)]);
        s.site.rails = railwim_model::site::Rails::Both;
        let p = simulate(&s).unwrap();
        let echo = &p.flats.as_ref().expect("echoed")[0];
        assert_eq!(echo.wheel, None);
        let centre = p.speed_mps * p.signals.t0_s + DEFAULT_WHEEL_RADIUS_M * angle;
        for wheel in Rail::BOTH {
            let on: Vec<(f64, f64)> = echo
                .impacts
                .iter()
                .filter(|i| i.wheel == Some(wheel))
                .map(|i| (i.x_m, i.peak_n))
                .collect();
            check_impacts(&on, centre, 1.0, 0.5 * MOVING_MASS_LOAD_N);
        }
        assert!(echo.impacts.iter().all(|i| i.wheel.is_some()));
    }
}
