//! `railwim calibrate`: phase 2 of the method, the Monte Carlo calibration (docs/model.md §7).

use railwim::model::unevenness::TrackClass;
use railwim::plot::{Size, calibration_histogram, write_svg};
use railwim::wim::band::{CalibrationDocument, calibrate_band_with};
use railwim::wim::calibration::default_support;
use railwim::wim::calibration::{
    CalibrationMethod, CalibrationSpec, DEFAULT_PROFILES, ProfileSource, ProfileSourceKind,
    calibrate_with_profiles,
};
use railwim::wim::no_progress;
use railwim::wim::site::SiteDocument;

use super::{EngineArgs, Failure, SetupArgs, print, track_class, vehicle};

/// What a calibration needs, shared by `calibrate` and `coverage`.
#[derive(clap::Args)]
pub struct CalibrationArgs {
    /// Train type: a preset name (alfa-pendular, freight-wagon, moving-mass) or a vehicle JSON
    /// file, or - for stdin
    #[arg(long, value_name = "NAME|FILE")]
    vehicle: String,
    /// FRA track class, 1 (worst) to 8 (smooth) [default: the --site document's]
    #[arg(long, value_parser = track_class, allow_hyphen_values = true)]
    class: Option<TrackClass>,
    /// Speed of the passages (m/s); must be below the track's critical speed
    #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
    speed: Option<f64>,
    /// Number of synthetic profiles (Monte Carlo samples), 1 to 10,000
    #[arg(long, value_name = "N", default_value_t = DEFAULT_PROFILES, allow_hyphen_values = true)]
    profiles: u32,
    /// Seed of the profiles (profile i is stream i of the seed)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    setup: SetupArgs,
    #[command(flatten)]
    engine: EngineArgs,
}

impl CalibrationArgs {
    /// The library's calibration request; its checks (profiles, speed, loads) are the library's.
    pub fn spec(self, method: CalibrationMethod) -> Result<CalibrationSpec, Failure> {
        let speed_mps = self
            .speed
            .ok_or_else(|| Failure("speed: give --speed MPS".into()))?;
        Ok(self.spec_at(method, speed_mps)?.0)
    }

    /// The request with the speed given apart (a band's speeds replace it), and the site
    /// document if `--site` holds one.
    fn spec_at(
        self,
        method: CalibrationMethod,
        speed_mps: f64,
    ) -> Result<(CalibrationSpec, Option<SiteDocument>), Failure> {
        let setup = self.setup.resolve()?;
        // At a site, the support the sleepers study shows honest (docs/validation.md "Sleepers").
        let default = default_support(setup.document.as_ref(), &setup.site, &setup.track);
        let spec = CalibrationSpec {
            engine: self.engine.choice(default)?,
            vehicle: vehicle(&self.vehicle)?,
            track_class: setup.track_class(self.class)?,
            site: setup.site,
            track: setup.track,
            axle_loads_n: setup.axle_loads_n,
            speed_mps,
            profiles: self.profiles,
            seed: self.seed,
            method,
        };
        Ok((spec, setup.document))
    }
}

/// Phase 2: the Monte Carlo calibration of the dynamic load at a speed and track class.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    calibration: CalibrationArgs,
    /// A speed band instead of --speed: 1 to 64 increasing speeds (m/s), e.g. 10,15,20
    ///
    /// One calibration per speed on the same profiles; an estimate inside the band interpolates
    /// between the neighbouring speeds, outside it is refused.
    #[arg(
        long,
        value_name = "MPS,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    speeds: Option<Vec<f64>>,
    /// Calibration vehicle: the train type's own model, or the paper's moving mass (any axle,
    /// scaled by M_r/M_s)
    #[arg(long, value_enum, default_value_t = CalibrationMethod::default())]
    method: CalibrationMethod,
    /// Profiles: the class's, or the site's measured one [default: measured if the site has one]
    ///
    /// `measured` (the default when the --site document has a measured_profile, else `class`)
    /// calibrates on the site's own rail: its record plus draws of its measurement error and of
    /// the wavelengths the recording car does not resolve (docs/model.md §8).
    #[arg(long = "profile-source", value_name = "SOURCE", value_enum)]
    profile_source: Option<ProfileSourceKind>,
    /// Also write the calibration's per-axle histograms as an SVG picture to FILE (a band: its
    /// first speed), besides printing the JSON (docs/plots.md)
    #[arg(long, value_name = "FILE")]
    svg: Option<String>,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let speed = match (a.calibration.speed, &a.speeds) {
        (Some(v), None) => v,
        (None, Some(speeds)) => speeds.first().copied().unwrap_or(0.0),
        _ => {
            return Err(Failure(
                "speed: give exactly one of --speed MPS and --speeds MPS,… (a band)".into(),
            ));
        }
    };
    let (spec, site) = a.calibration.spec_at(a.method, speed)?;
    let source = match (site, a.profile_source) {
        (Some(site), kind) => ProfileSource::of_site("profile_source", kind, &site)?,
        (None, Some(ProfileSourceKind::Measured)) => {
            return Err(Failure(
                "profile_source: `measured` needs a --site document with a measured_profile".into(),
            ));
        }
        (None, _) => ProfileSource::Class,
    };
    let doc: CalibrationDocument = match a.speeds {
        None => calibrate_with_profiles(&spec, &source, &no_progress)?.into(),
        Some(speeds) => calibrate_band_with(&spec, &speeds, &source, &no_progress)?.into(),
    };
    if let Some(path) = &a.svg {
        write_svg(path, &calibration_histogram(&doc, None, Size::default())?)?;
    }
    print(&doc)
}
