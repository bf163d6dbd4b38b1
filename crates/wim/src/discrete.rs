//! Passages and calibration draws on the time-domain engine over sleepers (docs/model.md §11):
//! the glue between the method's records and `model::discrete`.

use num_complex::Complex64 as C;
use railwim_model::InvalidInput;
use railwim_model::discrete::track::sleeper_passing_hz;
use railwim_model::discrete::{DiscreteTrack, EngineChoice, EngineOptions, Run};
use railwim_model::interaction::PassageSetup;
use railwim_model::rails::{Rail, TwoRailSetup};
use railwim_model::site::Site;
use railwim_model::track::{Track, TrackInput};
use railwim_model::train::Train;
use railwim_model::unevenness::Profile;

use crate::stats::mean;

/// The discrete form of a user's track for a run at `speed_mps` over `site`: the site's sleepers
/// must be the track's (errors name `site.sleeper_spacing_m`). At a two-rail site the engine runs
/// one half-track per rail (docs/model.md §11).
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
pub(crate) fn options(engine: EngineChoice) -> EngineOptions {
    EngineOptions {
        contact: engine.contact_law(),
        ..EngineOptions::default()
    }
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

/// [`start_forces`] at a two-rail site: per harmonic of the set-up (r's, then c's), every
/// contact's force (contact 2j + r: axle j's wheel on rail r, docs/model.md §11), from each
/// rail's view.
pub fn two_rail_start_forces(setup: &TwoRailSetup, phasors: &[C]) -> Vec<Vec<C>> {
    let [left, right] = Rail::BOTH.map(|r| start_forces(setup.rail(r), phasors));
    left.iter()
        .zip(&right)
        .map(|(l, r)| l.iter().zip(r).flat_map(|(a, b)| [*a, *b]).collect())
        .collect()
}

/// Every contact's readings (reading[contact][pair]: an axle's at a lumped site, a wheel's at a
/// two-rail one, contact 2j + r) of `train` (running up) over `site` on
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
        flats: &[],
        options: options(engine),
    }
    .run()?;
    Ok(out.readings_n)
}

/// P_dyn per contact: the mean of each contact's [`discrete_readings`]. One draw of a discrete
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
