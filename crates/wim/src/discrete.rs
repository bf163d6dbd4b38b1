//! Passages and calibration draws on the time-domain engine over sleepers (docs/model.md §11):
//! the glue between the method's records and `model::discrete`.

use num_complex::Complex64 as C;
use railwim_model::InvalidInput;
use railwim_model::discrete::engine::Record;
use railwim_model::discrete::track::sleeper_passing_hz;
use railwim_model::discrete::{DiscreteTrack, EngineChoice, EngineOptions, Run, Support};
use railwim_model::interaction::{PassageSetup, check_speed};
use railwim_model::site::{Rails, SignalOptions, Site, noise_stream, record_grid};
use railwim_model::track::{Track, TrackInput};
use railwim_model::train::{Direction, Train};
use railwim_model::unevenness::{GENERATOR, Profile};

use crate::railway::{PairSignal, Signals};
use crate::simulation::{
    ContactForce, Passage, contact_force_x, implausible_loads, mirrored_profile,
};
use crate::stats::mean;

/// The discrete form of a user's track for a run at `speed_mps` over `site`: the site's sleepers
/// must be the track's (errors name `site.sleeper_spacing_m`), and a two-rail site is refused
/// (the engine runs the lumped beam of both rails; errors name `support`).
pub fn discrete_track(
    input: &TrackInput,
    track: &Track,
    site: &Site,
    speed_mps: f64,
) -> Result<DiscreteTrack, InvalidInput> {
    let d = input.sleeper_spacing_m;
    let site_d = site_spacing(site);
    if let Some(sd) = site_d
        && (sd - d).abs() > 1e-9 * d
    {
        return Err(InvalidInput::new(
            "site.sleeper_spacing_m",
            format!(
                "is {sd} m but the track's sleeper_spacing_m is {d} m: on discrete support the gauge pairs lie in the track's own cribs"
            ),
        ));
    }
    if site.rails == Rails::Both {
        return Err(InvalidInput::new(
            "support",
            "discrete support runs the lumped beam of both rails: a two-rail site (site.rails = both) needs continuous support",
        ));
    }
    Ok(DiscreteTrack::from_track(
        track,
        d,
        sleeper_passing_hz(speed_mps, d),
    ))
}

/// The site's sleeper spacing as its layout shows it: the last pair's crib centre lies d/2
/// before the site's end (docs/model.md §6).
fn site_spacing(site: &Site) -> Option<f64> {
    let last = *site.pair_x_m.last()?;
    let half = site.end_m - last;
    (half > 0.0).then_some(2.0 * half)
}

/// The engine's options for a choice.
fn options(engine: EngineChoice) -> EngineOptions {
    EngineOptions {
        contact: engine.contact_law(),
        ..EngineOptions::default()
    }
}

/// A passage of `train` over a lumped `site` on the discrete track (docs/model.md §11), laid out
/// as the continuous engine's: the readings and signals per site pair, the contact force on the
/// real grid. A down train is run in the mirrored frame, as the continuous engine does.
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
    let (frame_site, frame_profile) = if down {
        (site.mirrored(), mirrored_profile(profile))
    } else {
        (site.clone(), profile.clone())
    };
    let axle_x = train.axle_positions();
    let (t0_s, dt_s, samples) = record_grid(speed_mps, &axle_x, &frame_site, &opts, site.pairs())?;
    let x_real = contact_force_x(site);
    let mut x_frame: Vec<f64> = x_real.iter().map(|&x| if down { -x } else { x }).collect();
    if down {
        x_frame.reverse();
    }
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
        false,
    )?;
    let start = start_forces(&setup, &setup.phasors(&frame_profile)?);
    let out = Run {
        track: discrete,
        train,
        speed_mps,
        profile: &frame_profile,
        site: &frame_site,
        start_forces: Some(&start),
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
    let mut readings = out.readings_n;
    let mut records = out.signals_n;
    if opts.noise_n > 0.0 {
        let mut noise = noise_stream(opts.noise_seed);
        for sig in records.iter_mut() {
            for s in sig.iter_mut() {
                *s += opts.noise_n * noise.next_normal();
            }
        }
    }
    let mut force_n = out.contact_force_n;
    if down {
        // Pair q of the mirror is pair (pairs − 1 − q) of the site; the grid ran backwards.
        for r in readings.iter_mut() {
            r.reverse();
        }
        records.reverse();
        for f in force_n.iter_mut() {
            f.reverse();
        }
    }
    warnings.extend(implausible_loads(&train.axle_loads()));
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
        p_dyn_n: readings.iter().map(|r| mean(r)).collect(),
        pair_readings_n: readings,
        signals: Signals {
            sample_rate_hz: opts.sample_rate_hz,
            t0_s,
            pairs: site
                .pair_x_m
                .iter()
                .zip(records)
                .map(|(&x_m, load_n)| PairSignal {
                    x_m,
                    gap_m: site.gap_m,
                    load_n,
                    rail: None,
                })
                .collect(),
        },
        critical_speed_mps: track.critical_speed(),
        warnings,
        direction: None,
        vehicles: None,
        rails: None,
        logger: None,
        support: Support::Discrete,
        contact: Some(engine.contact_law()),
    })
}

/// Each harmonic's dynamic contact force per axle at t = 0 from a continuous set-up and a
/// profile's phasors on its wavenumbers: where the time-domain engine starts its vehicles
/// (docs/model.md §11 "Numerics", the start).
pub fn start_forces(setup: &PassageSetup, phasors: &[C]) -> Vec<Vec<C>> {
    setup
        .harmonics
        .iter()
        .zip(phasors)
        .map(|(h, c)| h.force.iter().map(|f| c * f).collect())
        .collect()
}

/// Every wheel's readings (reading[axle][pair]) of `train` (running up) over `site` on
/// `profile`, on the discrete track, the vehicles started from `start` ([`start_forces`] on the
/// profile's harmonics): no record, no contact-force grid.
pub fn discrete_readings(
    discrete: &DiscreteTrack,
    (site, train): (&Site, &Train),
    speed_mps: f64,
    profile: &Profile,
    start: &[Vec<C>],
    engine: EngineChoice,
) -> Result<Vec<Vec<f64>>, InvalidInput> {
    let out = Run {
        track: discrete,
        train,
        speed_mps,
        profile,
        site,
        record: None,
        force_x_m: &[],
        history: false,
        start_forces: Some(start),
        options: options(engine),
    }
    .run()?;
    Ok(out.readings_n)
}

/// P_dyn per axle: the mean of each wheel's [`discrete_readings`]. One draw of a discrete
/// calibration.
pub fn discrete_p_dyn(
    discrete: &DiscreteTrack,
    at: (&Site, &Train),
    speed_mps: f64,
    profile: &Profile,
    start: &[Vec<C>],
    engine: EngineChoice,
) -> Result<Vec<f64>, InvalidInput> {
    let readings = discrete_readings(discrete, at, speed_mps, profile, start, engine)?;
    Ok(readings.iter().map(|r| mean(r)).collect())
}
