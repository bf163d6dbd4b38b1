//! A synthetic passage: a vehicle or a train over the site on a profile (docs/model.md §5–6, §8),
//! as `simulate` prints it and `POST /v1/simulations` stores it.

use num_complex::Complex64 as C;
use railwim_model::warning::{Warning, WarningCode};
use serde::{Deserialize, Serialize};

use super::stats::mean;
use super::unrecorded_generator;
use crate::discrete::{discrete_track, options, start_forces, two_rail_start_forces};
use crate::flats::{by_vehicle, check_flats, echoes, frame_flats};
pub use crate::railway::{DEFAULT_SAMPLE_RATE_HZ, PairSignal, Signals};
use crate::railway::{PassageVehicle, QUIET_M};
use crate::records::LoggerArtefacts;
use railwim_model::InvalidInput;
use railwim_model::discrete::DiscreteTrack;
use railwim_model::discrete::engine::{Record, Run};
pub use railwim_model::discrete::{ContactLaw, EngineChoice, Support};
use railwim_model::flat::{Flat, FlatEcho, FlatInput};
use railwim_model::interaction::PassageSetup;
use railwim_model::interaction::check_speed;
use railwim_model::rails::{Rail, TwoRailSetup};
use railwim_model::site::record_grid;
use railwim_model::site::{
    PairSignals, Rails, ReadingModel, SignalOptions, Site, SiteInput, noise_stream, pair_signals,
    pair_signals_continuing,
};
use railwim_model::track::{Track, TrackInput};
use railwim_model::train::{DEFAULT_VEHICLE_GAP_M, Direction, Train};
use railwim_model::unevenness::{GENERATOR, Harmonic, Profile, ProfileInput, UniformStream};
use railwim_model::vehicle::{LoadedVehicle, Vehicle, VehicleDef};

/// The contact force is reported every 5 cm over the site and 10 m either side.
pub const CONTACT_FORCE_STEP_M: f64 = 0.05;
pub const CONTACT_FORCE_MARGIN_M: f64 = 10.0;

/// The travel a simulated record runs before the leading wheel reaches the first pair and after
/// the last wheel has left the last pair (m): the reader's quiet margin [`QUIET_M`] and 1 m more,
/// so that a simulated train read back from its signals is complete (docs/signals.md "Incomplete
/// trains") whatever the rounding of its fitted speed and pulse times.
pub const RECORD_MARGIN_M: f64 = QUIET_M + 1.0;

/// What to simulate; the vehicle is already resolved (preset or catalogue entry).
#[derive(Debug, Clone)]
pub struct SimulationSpec {
    pub vehicle: Vehicle,
    pub axle_loads_n: Option<Vec<f64>>,
    pub wheel_loads_n: Option<Vec<f64>>,
    pub speed_mps: f64,
    pub profile: ProfileInput,
    pub site: SiteInput,
    pub track: TrackInput,
    pub sample_rate_hz: f64,
    pub noise_n: f64,
    pub noise_seed: u64,
    /// The engine: continuous support (the frequency–wavenumber engine) or discrete (the
    /// time-domain one, docs/model.md §11).
    pub engine: EngineChoice,
    /// The vehicle's wheel flats (docs/model.md §12): discrete support and Hertz contact only.
    pub flats: Vec<FlatInput>,
}

/// A vehicle of a train file: a name the caller resolves (a preset, a catalogue id, a path) or
/// the vehicle itself (docs/model.md §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum VehicleRef {
    #[cfg_attr(feature = "schema", schema(example = "freight-wagon"))]
    Name(String),
    Object(Box<VehicleDef>),
}

/// One vehicle of a train file (docs/interface.md "Train file").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct TrainVehicleInput {
    pub vehicle: VehicleRef,
    /// Static axle loads (N), one per axle [default: the vehicle's].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axle_loads_n: Option<Vec<f64>>,
    /// Static wheel loads (N), left and right per axle (L1, R1, L2, R2, …, the site's rails as
    /// `--wheel-loads-n`) [default: each axle load split evenly]; not with `axle_loads_n`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_loads_n: Option<Vec<f64>>,
    /// From the previous vehicle's last axle to this one's first (m) [default 5.0]; ignored for
    /// the leading vehicle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 5.0))]
    pub gap_m: Option<f64>,
    /// The vehicle's wheel flats (docs/interface.md "Wheel flats"): discrete support and Hertz
    /// contact only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flats: Option<Vec<FlatInput>>,
}

/// A train file (docs/interface.md "Train file"): vehicles in running order and the direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct TrainDocument {
    pub vehicles: Vec<TrainVehicleInput>,
    #[serde(default)]
    pub direction: Direction,
}

impl TrainDocument {
    /// The train, its vehicles resolved: names through `lookup` (the CLI resolves presets and
    /// paths, the service presets and catalogue ids), objects checked as vehicle files are.
    /// Errors name the vehicle: `train.vehicles[3].gap_m`, `train.vehicles[0].vehicle.axles`,
    /// `train.vehicles[1].wheel_loads_n` (given with `axle_loads_n`, or not two per axle).
    pub fn resolve(
        &self,
        lookup: impl Fn(&str) -> Result<Vehicle, InvalidInput>,
    ) -> Result<Train, InvalidInput> {
        let mut list = Vec::with_capacity(self.vehicles.len());
        for (i, v) in self.vehicles.iter().enumerate() {
            let at = format!("train.vehicles[{i}]");
            let vehicle = match &v.vehicle {
                VehicleRef::Name(name) => lookup(name).map_err(|e| e.within(&at))?,
                VehicleRef::Object(def) => (**def)
                    .clone()
                    .check()
                    .map_err(|e| e.within(&format!("{at}.vehicle")))?,
            };
            let loaded = LoadedVehicle::with_loads(
                vehicle,
                v.axle_loads_n.as_deref(),
                v.wheel_loads_n.as_deref(),
            )
            .and_then(|l| l.with_flats(v.flats.as_deref().unwrap_or_default()))
            .map_err(|e| e.within(&at))?;
            list.push((loaded, v.gap_m.unwrap_or(DEFAULT_VEHICLE_GAP_M)));
        }
        Train::new(list, self.direction)
    }
}

/// What to simulate for a train; the vehicles are already resolved ([`TrainDocument::resolve`]).
#[derive(Debug, Clone)]
pub struct TrainSpec {
    pub train: Train,
    pub speed_mps: f64,
    pub profile: ProfileInput,
    pub site: SiteInput,
    pub track: TrackInput,
    pub sample_rate_hz: f64,
    pub noise_n: f64,
    pub noise_seed: u64,
    pub engine: EngineChoice,
}

/// Each axle's wheel–rail force P_j when that axle stands at x_m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct ContactForce {
    pub x_m: Vec<f64>,
    /// force_n[axle][i] (N).
    pub force_n: Vec<Vec<f64>>,
}

/// A passage (docs/interface.md `simulate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct Passage {
    #[cfg_attr(feature = "schema", schema(example = 40.0))]
    pub speed_mps: f64,
    #[cfg_attr(feature = "schema", schema(example = "alfa-pendular"))]
    pub vehicle: String,
    /// The random streams' generator of the synthetic profile and the gauge noise
    /// (`model::unevenness::GENERATOR`): a seed means the same profile and noise only for the same
    /// generator. "unrecorded" in simulations stored before it was recorded.
    #[serde(default = "unrecorded_generator")]
    #[cfg_attr(feature = "schema", schema(example = "chacha8-rand_distr0.6"))]
    pub generator: String,
    /// M_r per axle (kg).
    pub unsprung_mass_kg: Vec<f64>,
    /// The static axle loads simulated (N): the truth an estimate is judged against.
    pub static_axle_loads_n: Vec<f64>,
    /// Axle positions from the leading axle (m).
    pub axle_positions_m: Vec<f64>,
    pub contact_force: ContactForce,
    /// reading[axle][pair] (N): the pair signal when the wheel stands at the pair's centre.
    pub pair_readings_n: Vec<Vec<f64>>,
    /// P_dyn,w per axle: the mean of its readings (N).
    pub p_dyn_n: Vec<f64>,
    pub signals: Signals,
    pub critical_speed_mps: f64,
    pub warnings: Vec<Warning>,
    /// A train's direction (absent for one vehicle: it runs up).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<Direction>,
    /// A train's vehicles and their axles in running order (absent for one vehicle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicles: Option<Vec<PassageVehicle>>,
    /// At a two-rail site (docs/model.md §9): each rail's wheel forces and readings. The
    /// passage's own per-axle arrays are then the two rails' sums (what a lumped site reads).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rails: Option<RailPassages>,
    /// The logger's artefacts on `signals` (docs/signals.md "Records with a logger's
    /// artefacts"), as given with the seed they were drawn with; absent: the clean signals with
    /// the gauge noise only. The readings, contact forces and loads stay the clean truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub logger: Option<LoggerArtefacts>,
    /// `discrete` when the passage ran on the time-domain engine over sleepers (docs/model.md
    /// §11); absent: the continuous support of docs/model.md §1.
    #[serde(default, skip_serializing_if = "Support::is_continuous")]
    pub support: Support,
    /// The contact law of a discrete-support passage; absent on continuous support (linear).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactLaw>,
    /// A one-vehicle passage's wheel flats as given, each with its true impacts (docs/interface.md
    /// "Wheel flats"); a train's are in `vehicles[k].flats`. Absent: no flats.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flats: Option<Vec<FlatEcho>>,
}

impl Passage {
    /// The passage with `logger`'s artefacts applied to its raw signals (the truth it reports is
    /// unchanged), drawn with the logger's seed or `noise_seed` + 1. Errors name `logger.…`.
    pub fn with_logger(
        mut self,
        logger: &LoggerArtefacts,
        noise_seed: u64,
    ) -> Result<Self, InvalidInput> {
        logger
            .apply(&mut self.signals, noise_seed)
            .map_err(|e| e.within("logger"))?;
        self.logger = Some(LoggerArtefacts {
            seed: Some(logger.resolved_seed(noise_seed)),
            ..logger.clone()
        });
        Ok(self)
    }
}

/// One rail's part of a two-rail passage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RailPassage {
    /// The static wheel loads simulated on this rail, per axle (N): the truth.
    pub static_wheel_loads_n: Vec<f64>,
    /// contact_force_n[axle][i]: the wheel's force when its axle stands at `contact_force.x_m[i]`.
    pub contact_force_n: Vec<Vec<f64>>,
    /// reading[axle][pair] on this rail (N).
    pub pair_readings_n: Vec<Vec<f64>>,
    /// The mean of each wheel's readings (N).
    pub p_dyn_n: Vec<f64>,
}

/// The two rails of a passage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RailPassages {
    pub left: RailPassage,
    pub right: RailPassage,
}

impl RailPassages {
    pub fn get(&self, rail: Rail) -> &RailPassage {
        match rail {
            Rail::Left => &self.left,
            Rail::Right => &self.right,
        }
    }
}

/// Simulates a passage (docs/model.md §5–6).
pub fn simulate(spec: &SimulationSpec) -> Result<Passage, InvalidInput> {
    let track = Track::from_input(&spec.track).map_err(|e| e.within("track"))?;
    let site = Site::from_input(&spec.site)?;
    let vehicle = LoadedVehicle::with_loads(
        spec.vehicle.clone(),
        spec.axle_loads_n.as_deref(),
        spec.wheel_loads_n.as_deref(),
    )?
    .with_flats(&spec.flats)?;
    let opts = SignalOptions {
        sample_rate_hz: spec.sample_rate_hz,
        noise_n: spec.noise_n,
        noise_seed: spec.noise_seed,
        margin_m: RECORD_MARGIN_M,
    };
    opts.validate()?;
    let profile = Profile::from_input(&spec.profile)?;
    let train = Train::single(vehicle);
    check_flats(&train, spec.engine, &site, true)?;
    let mut p = match spec.engine.support {
        Support::Continuous => run(&track, &site, &train, spec.speed_mps, &profile, opts)?,
        Support::Discrete => {
            let dt = discrete_track(&spec.track, &track, &site, spec.speed_mps)?;
            run_discrete(
                &dt,
                &track,
                &site,
                &train,
                spec.speed_mps,
                &profile,
                opts,
                spec.engine,
            )?
        }
    };
    p.vehicle = spec.vehicle.name.clone();
    Ok(p)
}

/// Simulates a train's passage (docs/model.md §8): every per-axle array runs over all axles in
/// running order, `vehicle` is "train", `direction` and `vehicles` say how it ran and what it is.
/// A down train is simulated in the mirrored frame and reported in the real one: the signals
/// per pair as that pair records them, the contact force on the real x grid.
pub fn simulate_train(spec: &TrainSpec) -> Result<Passage, InvalidInput> {
    let track = Track::from_input(&spec.track).map_err(|e| e.within("track"))?;
    let site = Site::from_input(&spec.site)?;
    let opts = SignalOptions {
        sample_rate_hz: spec.sample_rate_hz,
        noise_n: spec.noise_n,
        noise_seed: spec.noise_seed,
        margin_m: RECORD_MARGIN_M,
    };
    opts.validate()?;
    let profile = Profile::from_input(&spec.profile)?;
    let (train, v) = (&spec.train, spec.speed_mps);
    check_flats(train, spec.engine, &site, false)?;
    let mut p = match spec.engine.support {
        Support::Continuous => run(&track, &site, train, v, &profile, opts)?,
        Support::Discrete => {
            let dt = discrete_track(&spec.track, &track, &site, v)?;
            run_discrete(&dt, &track, &site, train, v, &profile, opts, spec.engine)?
        }
    };
    p.vehicle = "train".into();
    p.direction = Some(spec.train.direction);
    let flats = by_vehicle(train, p.flats.take().unwrap_or_default());
    p.vehicles = Some(
        spec.train
            .vehicles
            .iter()
            .zip(spec.train.vehicle_axles())
            .zip(flats)
            .map(|((v, r), flats)| PassageVehicle {
                vehicle: v.def.name.clone(),
                first_axle: r.start,
                axle_count: r.len(),
                flats,
            })
            .collect(),
    );
    Ok(p)
}

/// r(−x) and c(−x): a down train over r meets the forces of an up train over the mirror
/// (docs/model.md §8); a cos(kx + φ) becomes cos(kx − φ) in both lists.
pub fn mirrored_profile(profile: &Profile) -> Profile {
    let mirror = |list: &[Harmonic]| -> Vec<Harmonic> {
        list.iter()
            .map(|h| Harmonic {
                phase_rad: -h.phase_rad,
                ..*h
            })
            .collect()
    };
    Profile {
        harmonics: mirror(&profile.harmonics),
        cross_level: mirror(&profile.cross_level),
    }
}

/// The passage of `train` (its own frame) over `site` on `profile`: the one piece of code behind
/// [`simulate`] and [`simulate_train`]. The names are the caller's to set.
fn run(
    track: &Track,
    site: &Site,
    train: &Train,
    speed_mps: f64,
    profile: &Profile,
    opts: SignalOptions,
) -> Result<Passage, InvalidInput> {
    if site.rails == Rails::Both {
        return run_two_rails(track, site, train, speed_mps, profile, opts);
    }
    let down = train.direction == Direction::Down;
    // Down: solve in the mirrored frame x' = −x, where the train runs up.
    let (frame_site, frame_profile) = if down {
        (site.mirrored(), mirrored_profile(profile))
    } else {
        (site.clone(), profile.clone())
    };
    let wavenumbers: Vec<f64> = frame_profile
        .harmonics
        .iter()
        .map(|h| h.wavenumber_rad_m)
        .collect();
    let setup = PassageSetup::for_train(
        track,
        train,
        speed_mps,
        &wavenumbers,
        frame_site.gap_m,
        true,
    )?;
    let phasors = setup.phasors(&frame_profile)?;
    let readings = ReadingModel::new(&setup, &frame_site);
    let mut pair_readings_n = readings.readings(&phasors);
    let signals = pair_signals(&setup, &frame_site, &phasors, opts)?;
    let mut records = signals.load_n;
    if down {
        // Pair q of the mirror is pair (pairs − 1 − q) of the site.
        for r in pair_readings_n.iter_mut() {
            r.reverse();
        }
        records.reverse();
    }
    let p_dyn_n = pair_readings_n.iter().map(|r| mean(r)).collect();
    let contact_force = contact_force_over_site(&setup, site, &phasors, down);
    Ok(Passage {
        speed_mps,
        vehicle: String::new(),
        generator: GENERATOR.into(),
        unsprung_mass_kg: train.unsprung_masses(),
        static_axle_loads_n: train.axle_loads(),
        axle_positions_m: train.axle_positions(),
        contact_force,
        pair_readings_n,
        p_dyn_n,
        signals: Signals {
            sample_rate_hz: signals.sample_rate_hz,
            t0_s: signals.t0_s,
            pairs: lumped_pair_signals(site, records),
        },
        critical_speed_mps: track.critical_speed(),
        warnings: setup
            .warnings
            .iter()
            .cloned()
            .chain(implausible_loads(&train.axle_loads()))
            .collect(),
        direction: None,
        vehicles: None,
        rails: None,
        logger: None,
        support: Support::Continuous,
        contact: None,
        flats: None,
    })
}

/// A passage of `train` over `site` on the discrete track (docs/model.md §11), laid out as the
/// continuous engine's: the readings and signals per site pair, the contact force on the real
/// grid; at a two-rail site each rail's part as [`run_two_rails`] gives it (the engine's
/// half-track per rail). A down train is run in the mirrored frame, as the continuous engine
/// does (the wheels swapped with the rails, c turned). The gauge noise is the record's one stream
/// over the frame's pairs (at a two-rail site its left rail's, then its right's).
#[allow(clippy::too_many_arguments)]
pub fn run_discrete(
    discrete: &DiscreteTrack,
    track: &Track,
    site: &Site,
    train: &Train,
    speed_mps: f64,
    profile: &Profile,
    opts: SignalOptions,
    engine: EngineChoice,
) -> Result<Passage, InvalidInput> {
    let mut warnings = check_speed(track, speed_mps)?;
    let down = train.direction == Direction::Down;
    let (frame_site, frame_profile, frame_train) = running_frame(site, train, profile, down);
    let two = site.rails == Rails::Both;
    let rails = if two { 2 } else { 1 };
    let np = site.pairs();
    let axle_x = train.axle_positions();
    let (t0_s, dt_s, samples) = record_grid(speed_mps, &axle_x, &frame_site, &opts, rails * np)?;
    let x_real = contact_force_x(site);
    let mut x_frame: Vec<f64> = x_real.iter().map(|&x| if down { -x } else { x }).collect();
    if down {
        x_frame.reverse();
    }
    let start = if two {
        let setup = two_rail_setup(
            track,
            &frame_train,
            speed_mps,
            &frame_profile,
            frame_site.gap_m,
            false,
        )?;
        two_rail_start_forces(&setup, &setup.phasors(&frame_profile)?)
    } else {
        let setup = PassageSetup::for_train(
            track,
            &frame_train,
            speed_mps,
            &wavenumbers(&frame_profile.harmonics),
            frame_site.gap_m,
            false,
        )?;
        start_forces(&setup, &setup.phasors(&frame_profile)?)
    };
    let (flats, flat_sources): (Vec<(usize, Flat)>, Vec<usize>) =
        frame_flats(train, speed_mps, t0_s, two, down)?
            .into_iter()
            .unzip();
    let out = Run {
        track: discrete,
        train: &frame_train,
        speed_mps,
        profile: &frame_profile,
        site: &frame_site,
        start_forces: Some(&start),
        flats: &flats,
        record: Some(Record {
            t0_s,
            dt_s,
            samples,
        }),
        force_x_m: &x_frame,
        history: false,
        options: options(engine),
    }
    .run()?;
    let mut records = out.signals_n;
    if opts.noise_n > 0.0 {
        let mut noise = noise_stream(opts.noise_seed);
        for sig in records.iter_mut() {
            for s in sig.iter_mut() {
                *s += opts.noise_n * noise.next_normal();
            }
        }
    }
    // Per frame rail: each axle's readings and contact force, and the pairs' records, in the
    // site's pair order and on the real grid.
    let mut readings = out.readings_n.into_iter();
    let mut forces = out.contact_force_n.into_iter();
    let mut per_axle: Vec<[(Vec<f64>, Vec<f64>); 2]> = Vec::with_capacity(axle_x.len());
    for _ in 0..axle_x.len() {
        let mut wheel = || {
            let (mut r, mut f) = (
                readings.next().unwrap_or_default(),
                forces.next().unwrap_or_default(),
            );
            if down {
                // Pair q of the mirror is pair (pairs − 1 − q) of the site; the grid ran
                // backwards.
                r.reverse();
                f.reverse();
            }
            (r, f)
        };
        let first = wheel();
        let second = if two { wheel() } else { Default::default() };
        per_axle.push([first, second]);
    }
    let mut rail_records: Vec<Vec<Vec<f64>>> = Vec::with_capacity(rails);
    let mut rest = records.into_iter();
    for _ in 0..rails {
        let mut r: Vec<Vec<f64>> = rest.by_ref().take(np).collect();
        if down {
            r.reverse();
        }
        rail_records.push(r);
    }
    warnings.extend(implausible_loads(&train.axle_loads()));
    let rail_part = |frame_rail: usize| {
        let (pair_readings_n, contact_force_n): (Vec<Vec<f64>>, Vec<Vec<f64>>) =
            per_axle.iter().map(|w| w[frame_rail].clone()).unzip();
        (pair_readings_n, contact_force_n)
    };
    let (pair_readings_n, force_n, pairs, rails_out) = if two {
        // The frame's rail r is the site's rail r running up, the other running down.
        let site_rail = |frame: usize| if down { 1 - frame } else { frame };
        let mut parts: [Option<(RailPassage, Vec<Vec<f64>>)>; 2] = [None, None];
        for (frame, recs) in rail_records.into_iter().enumerate() {
            let s = site_rail(frame);
            let (pair_readings_n, contact_force_n) = rail_part(frame);
            let passage = RailPassage {
                static_wheel_loads_n: train
                    .vehicles
                    .iter()
                    .flat_map(|v| v.wheel_loads_n.iter().map(move |w| w[s]))
                    .collect(),
                contact_force_n,
                p_dyn_n: pair_readings_n.iter().map(|r| mean(r)).collect(),
                pair_readings_n,
            };
            parts[s] = Some((passage, recs));
        }
        let [Some((left, left_records)), Some((right, right_records))] = parts else {
            unreachable!("both rails are set above");
        };
        (
            sum_of_rails(&left.pair_readings_n, &right.pair_readings_n),
            sum_of_rails(&left.contact_force_n, &right.contact_force_n),
            rail_pair_signals(site, [left_records, right_records]),
            Some(RailPassages { left, right }),
        )
    } else {
        let (pair_readings_n, force_n) = rail_part(0);
        let recs = rail_records.into_iter().next().unwrap_or_default();
        (
            pair_readings_n,
            force_n,
            lumped_pair_signals(site, recs),
            None,
        )
    };
    Ok(Passage {
        speed_mps,
        vehicle: String::new(),
        generator: GENERATOR.into(),
        unsprung_mass_kg: train.unsprung_masses(),
        static_axle_loads_n: train.axle_loads(),
        axle_positions_m: axle_x,
        contact_force: ContactForce {
            x_m: x_real,
            force_n,
        },
        p_dyn_n: pair_readings_n.iter().map(|r| mean(r)).collect(),
        pair_readings_n,
        signals: Signals {
            sample_rate_hz: opts.sample_rate_hz,
            t0_s,
            pairs,
        },
        critical_speed_mps: track.critical_speed(),
        warnings,
        direction: None,
        vehicles: None,
        rails: rails_out,
        logger: None,
        support: Support::Discrete,
        contact: Some(engine.contact_law()),
        flats: echoes(train, &out.strikes, &flat_sources, two, down),
    })
}

/// A lumped site's record: its pairs' signals in the site's order.
fn lumped_pair_signals(site: &Site, records: Vec<Vec<f64>>) -> Vec<PairSignal> {
    site.pair_x_m
        .iter()
        .zip(records)
        .map(|(&x_m, load_n)| PairSignal {
            x_m,
            gap_m: site.gap_m,
            load_n,
            rail: None,
        })
        .collect()
}

/// The train with each axle's wheel loads swapped, left for right: the same train in the mirrored
/// frame x' = −x, where the site's left rail is the frame's right (docs/model.md §9).
fn swapped_wheels(train: &Train) -> Train {
    let mut t = train.clone();
    for v in t.vehicles.iter_mut() {
        for w in v.wheel_loads_n.iter_mut() {
            w.swap(0, 1);
        }
    }
    t
}

/// The passage of `train` over a two-rail `site` (docs/model.md §9, docs/signals.md "Two-rail
/// sites"): each rail's readings, signals and contact forces from its view of the two-rail
/// set-up; the passage's own arrays are their sums (what a lumped site reads). A down train is
/// solved in the mirrored frame as [`run`] does, where moreover the site's left rail is the
/// frame's right: the wheel loads swap and c becomes −c (c = r_L − r_R); the results are reported
/// per site rail. The gauge noise is the record's one stream over the frame's left rail's pairs
/// then its right rail's.
fn run_two_rails(
    track: &Track,
    site: &Site,
    train: &Train,
    speed_mps: f64,
    profile: &Profile,
    opts: SignalOptions,
) -> Result<Passage, InvalidInput> {
    let down = train.direction == Direction::Down;
    let (frame_site, frame_profile, frame_train) = running_frame(site, train, profile, down);
    let setup = two_rail_setup(
        track,
        &frame_train,
        speed_mps,
        &frame_profile,
        frame_site.gap_m,
        true,
    )?;
    let phasors = setup.phasors(&frame_profile)?;
    let warnings: Vec<Warning> = setup
        .rail(Rail::Left)
        .warnings
        .iter()
        .cloned()
        .chain(implausible_loads(&train.axle_loads()))
        .collect();
    let mut noise = noise_stream(opts.noise_seed);
    // Per site rail: its passage and its pairs' records (site pair order).
    let mut rails: [Option<(RailPassage, Vec<Vec<f64>>)>; 2] = [None, None];
    let mut t0_s = 0.0;
    // Each view folded for this profile: r's and c's harmonics at one wavenumber are one.
    for (frame_rail, view) in Rail::BOTH.into_iter().zip(setup.rails) {
        let (view, phasors) = view.folded(&phasors);
        let (passage, signals) =
            rail_passage(&view, &phasors, (site, &frame_site), opts, down, &mut noise)?;
        t0_s = signals.t0_s;
        let site_rail = if down { frame_rail.other() } else { frame_rail };
        rails[site_rail.index()] = Some((passage, signals.load_n));
    }
    let [Some((left, left_records)), Some((right, right_records))] = rails else {
        unreachable!("both rails are set above");
    };
    let pair_readings_n = sum_of_rails(&left.pair_readings_n, &right.pair_readings_n);
    let p_dyn_n = pair_readings_n.iter().map(|r| mean(r)).collect();
    let contact_force = ContactForce {
        x_m: contact_force_x(site),
        force_n: sum_of_rails(&left.contact_force_n, &right.contact_force_n),
    };
    Ok(Passage {
        speed_mps,
        vehicle: String::new(),
        generator: GENERATOR.into(),
        unsprung_mass_kg: train.unsprung_masses(),
        static_axle_loads_n: train.axle_loads(),
        axle_positions_m: train.axle_positions(),
        contact_force,
        pair_readings_n,
        p_dyn_n,
        signals: Signals {
            sample_rate_hz: opts.sample_rate_hz,
            t0_s,
            pairs: rail_pair_signals(site, [left_records, right_records]),
        },
        critical_speed_mps: track.critical_speed(),
        warnings,
        direction: None,
        vehicles: None,
        rails: Some(RailPassages { left, right }),
        logger: None,
        support: Support::Continuous,
        contact: None,
        flats: None,
    })
}

/// A list of harmonics' wavenumbers.
fn wavenumbers(list: &[Harmonic]) -> Vec<f64> {
    list.iter().map(|h| h.wavenumber_rad_m).collect()
}

/// The two-rail set-up of `train` on `profile`'s vertical and cross-level wavenumbers.
fn two_rail_setup(
    track: &Track,
    train: &Train,
    speed_mps: f64,
    profile: &Profile,
    gap_m: f64,
    keep_fields: bool,
) -> Result<TwoRailSetup, InvalidInput> {
    TwoRailSetup::for_train(
        track,
        train,
        speed_mps,
        &wavenumbers(&profile.harmonics),
        &wavenumbers(&profile.cross_level),
        gap_m,
        keep_fields,
    )
}

/// The frame the passage is solved in: the site, profile and train as they are for a train
/// running up, mirrored for one running down (the cross level's sign turned and each axle's
/// wheels swapped with the rails).
fn running_frame(
    site: &Site,
    train: &Train,
    profile: &Profile,
    down: bool,
) -> (Site, Profile, Train) {
    if down {
        let mut p = mirrored_profile(profile);
        for h in p.cross_level.iter_mut() {
            // −a cos(kx − φ) = a cos(kx − φ + π).
            h.phase_rad += std::f64::consts::PI;
        }
        (site.mirrored(), p, swapped_wheels(train))
    } else {
        (site.clone(), profile.clone(), train.clone())
    }
}

/// One rail's passage (`view`, folded, with its `phasors`) over the site, and its pairs' records
/// in the site's pair order; the frame's site is the mirror of the site when the train runs
/// `down`. The records' noise continues `noise`.
fn rail_passage(
    view: &PassageSetup,
    phasors: &[C],
    (site, frame_site): (&Site, &Site),
    opts: SignalOptions,
    down: bool,
    noise: &mut UniformStream,
) -> Result<(RailPassage, PairSignals), InvalidInput> {
    let mut pair_readings_n = ReadingModel::new(view, frame_site).readings(phasors);
    let mut signals =
        pair_signals_continuing(view, frame_site, phasors, opts, 2 * site.pairs(), noise)?;
    if down {
        // Pair q of the mirror is pair (pairs − 1 − q) of the site.
        for r in pair_readings_n.iter_mut() {
            r.reverse();
        }
        signals.load_n.reverse();
    }
    let passage = RailPassage {
        static_wheel_loads_n: view.static_loads_n.clone(),
        contact_force_n: contact_force_over_site(view, site, phasors, down).force_n,
        p_dyn_n: pair_readings_n.iter().map(|r| mean(r)).collect(),
        pair_readings_n,
    };
    Ok((passage, signals))
}

/// The two rails' values summed, element by element ([axle][i]).
fn sum_of_rails(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.iter().zip(y).map(|(u, v)| u + v).collect())
        .collect()
}

/// The record's pair signals: the left rail's pairs in the site's order, then the right's.
fn rail_pair_signals(site: &Site, [left, right]: [Vec<Vec<f64>>; 2]) -> Vec<PairSignal> {
    [(Rail::Left, left), (Rail::Right, right)]
        .into_iter()
        .flat_map(|(rail, records)| {
            site.pair_x_m
                .iter()
                .zip(records)
                .map(move |(&x_m, load_n)| PairSignal {
                    x_m,
                    gap_m: site.gap_m,
                    load_n,
                    rail: Some(rail),
                })
        })
        .collect()
}

/// The contact force's grid: every 5 cm over the site and 10 m either side (real x).
pub(crate) fn contact_force_x(site: &Site) -> Vec<f64> {
    let x0 = site.start_m - CONTACT_FORCE_MARGIN_M;
    let n = ((site.end_m - site.start_m + 2.0 * CONTACT_FORCE_MARGIN_M) / CONTACT_FORCE_STEP_M)
        .round() as usize
        + 1;
    (0..n)
        .map(|i| x0 + i as f64 * CONTACT_FORCE_STEP_M)
        .collect()
}

/// P_j(x) on a uniform grid over the site ± 10 m (real x), by phase rotation along the grid;
/// `mirrored`: the set-up is in the frame x' = −x.
fn contact_force_over_site(
    setup: &PassageSetup,
    site: &Site,
    phasors: &[C],
    mirrored: bool,
) -> ContactForce {
    let x_m = contact_force_x(site);
    let (x0, n) = (x_m[0], x_m.len());
    let sign = if mirrored { -1.0 } else { 1.0 };
    let force_n = (0..setup.axles())
        .map(|j| {
            let s = setup.axle_x_m[j];
            let mut out = vec![setup.static_loads_n[j]; n];
            for (h, c) in setup.harmonics.iter().zip(phasors) {
                // Re Σ cₙ P̂ₙ,j e^{i kₙ (x' − s_j)} at x' = ±x, rotating by e^{±i kₙ Δx}.
                let mut z = c * h.force[j] * C::from_polar(1.0, h.wavenumber * (sign * x0 - s));
                let rot = C::from_polar(1.0, sign * h.wavenumber * CONTACT_FORCE_STEP_M);
                for o in out.iter_mut() {
                    *o += z.re;
                    z *= rot;
                }
            }
            out
        })
        .collect();
    ContactForce { x_m, force_n }
}

/// A simulation's axle loads outside what rail vehicles carry are simulated, with a warning: the
/// record is then no railway record, and an estimate of it is flagged the same way.
pub(crate) fn implausible_loads(loads_n: &[f64]) -> Option<Warning> {
    use crate::railway::{PLAUSIBLE_AXLE_MAX_T, PLAUSIBLE_AXLE_MIN_T, plausible_axle};
    let axles: Vec<usize> = (0..loads_n.len())
        .filter(|&j| !plausible_axle(loads_n[j]))
        .collect();
    (!axles.is_empty()).then(|| {
        Warning::new(
            WarningCode::ImplausibleAxleLoad,
            format!(
                "these axles load the rail with under {PLAUSIBLE_AXLE_MIN_T} t or over {PLAUSIBLE_AXLE_MAX_T} t: no railway axle does (simulated as asked)"
            ),
        )
        .axles(axles)
    })
}

#[cfg(test)]
mod tests {
    use railwim_model::unevenness::{Profile, TrackClass};

    #[test]
    fn the_mirror_maps_the_cross_level_like_r() {
        let class = TrackClass::parse("track_class", 5).unwrap();
        let p = Profile::synthetic(class, 2, 3);
        let m = super::mirrored_profile(&p);
        for x in [-40.0, 0.0, 3.3, 71.9] {
            assert!(
                (m.cross_level_at(x) - p.cross_level_at(-x)).abs() < 1e-15,
                "x={x}"
            );
            assert!((m.at(x) - p.at(-x)).abs() < 1e-15, "x={x}");
        }
    }
}
