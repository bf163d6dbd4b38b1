//! The subcommands of the `railwim` binary, one module each (an `Args` struct and a `run`), and the
//! helpers they share: reading JSON inputs, printing the one JSON document, the one-line failure,
//! and parsing library types from their own names (docs/interface.md, command line).

pub mod calibrate;
pub mod coverage;
pub mod estimate;
pub mod openapi;
pub mod profile;
pub mod serve;
pub mod simulate;
pub mod track_response;

use std::io::{Read, Write};
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use railwim::model::InvalidInput;
use railwim::model::site::SiteInput;
use railwim::model::track::TrackInput;
use railwim::model::unevenness::TrackClass;
use railwim::model::vehicle::{PRESETS, Vehicle, VehicleDef};
use railwim::wim::WimError;

/// A failure, printed as one line on stderr.
#[derive(Debug)]
pub struct Failure(pub String);

impl From<InvalidInput> for Failure {
    fn from(e: InvalidInput) -> Self {
        Failure(e.to_string())
    }
}

impl From<WimError> for Failure {
    fn from(e: WimError) -> Self {
        Failure(e.to_string())
    }
}

impl Failure {
    /// The message on one line.
    pub fn one_line(&self) -> String {
        self.0.replace('\n', " ")
    }
}

/// Prints `value` as the one JSON document on stdout.
pub fn print<T: Serialize>(value: &T) -> Result<(), Failure> {
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    serde_json::to_writer(&mut out, value)
        .map_err(|e| Failure(format!("cannot write output: {e}")))?;
    writeln!(out)
        .and_then(|_| out.flush())
        .map_err(|e| Failure(format!("cannot write output: {e}")))
}

/// Reads a JSON file (or stdin for `-`), naming `field` on failure.
pub fn read_json<T: DeserializeOwned>(field: &str, path: &str) -> Result<T, Failure> {
    let text = if path == "-" {
        let mut s = String::new();
        std::io::stdin()
            .read_to_string(&mut s)
            .map_err(|e| Failure(format!("{field}: cannot read stdin: {e}")))?;
        s
    } else {
        std::fs::read_to_string(path)
            .map_err(|e| Failure(format!("{field}: cannot read {path}: {e}")))?
    };
    serde_json::from_str(&text).map_err(|e| Failure(format!("{field}: invalid {path}: {e}")))
}

/// The track of `--track FILE`, or the paper's.
pub fn track_input(path: Option<&str>) -> Result<TrackInput, Failure> {
    path.map_or_else(|| Ok(TrackInput::default()), |p| read_json("track", p))
}

/// What every passage set-up takes besides the vehicle and the speed: its static loads, the site
/// and the track (`simulate`, `calibrate`, `coverage`).
#[derive(clap::Args)]
pub struct SetupArgs {
    /// Static axle loads (N), comma-separated, one per axle [default: the vehicle's]
    #[arg(
        long = "axle-loads-n",
        value_name = "N,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub axle_loads_n: Option<Vec<f64>>,
    /// Site layout JSON file (docs/interface.md "Site") [default: six pairs from x = 25 m]
    #[arg(long, value_name = "FILE")]
    pub site: Option<String>,
    /// Track JSON file (docs/interface.md "Track") [default: the paper's track]
    #[arg(long, value_name = "FILE")]
    pub track: Option<String>,
}

impl SetupArgs {
    pub fn site(&self) -> Result<SiteInput, Failure> {
        site_input(self.site.as_deref())
    }

    pub fn track(&self) -> Result<TrackInput, Failure> {
        track_input(self.track.as_deref())
    }
}

/// The site of `--site FILE`, or the default layout.
pub fn site_input(path: Option<&str>) -> Result<SiteInput, Failure> {
    path.map_or_else(|| Ok(SiteInput::default()), |p| read_json("site", p))
}

/// A preset name, or a path to a vehicle JSON file (docs/model.md §2 form), or `-` for stdin;
/// checked here, once.
pub fn vehicle(name: &str) -> Result<Vehicle, Failure> {
    if let Some(v) = Vehicle::preset(name) {
        return Ok(v);
    }
    if Path::new(name).is_file() || name == "-" {
        let v: VehicleDef = read_json("vehicle", name)?;
        return Ok(v.check().map_err(|e| e.within("vehicle"))?);
    }
    Err(Failure(format!(
        "vehicle: unknown vehicle '{name}' (presets: {}; or a path to a vehicle JSON file)",
        PRESETS.join(", ")
    )))
}

/// clap's parser of `--class`: an integer checked by [`TrackClass`]'s rule.
pub fn track_class(s: &str) -> Result<TrackClass, String> {
    let c: i64 = s.trim().parse().map_err(|_| {
        format!(
            "must be an integer {} to {}",
            TrackClass::MIN,
            TrackClass::MAX
        )
    })?;
    TrackClass::try_from(c)
}
