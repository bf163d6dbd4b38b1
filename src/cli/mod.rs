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
pub mod study;
pub mod study_layout;
pub mod study_sensitivity;
pub mod track_response;

use std::io::{Read, Write};
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use railwim::model::InvalidInput;
use railwim::model::discrete::{ContactLaw, EngineChoice, Support};
use railwim::model::site::SiteInput;
use railwim::model::track::TrackInput;
use railwim::model::unevenness::TrackClass;
use railwim::model::vehicle::{PRESETS, Vehicle, VehicleDef};
use railwim::wim::WimError;
use railwim::wim::site::SiteDocument;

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

/// Reads a text file (or stdin for `-`), naming `field` on failure.
pub fn read_text(field: &str, path: &str) -> Result<String, Failure> {
    if path == "-" {
        let mut s = String::new();
        std::io::stdin()
            .read_to_string(&mut s)
            .map_err(|e| Failure(format!("{field}: cannot read stdin: {e}")))?;
        Ok(s)
    } else {
        std::fs::read_to_string(path)
            .map_err(|e| Failure(format!("{field}: cannot read {path}: {e}")))
    }
}

/// Reads a JSON file (or stdin for `-`), naming `field` on failure.
pub fn read_json<T: DeserializeOwned>(field: &str, path: &str) -> Result<T, Failure> {
    let text = read_text(field, path)?;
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
    /// Site JSON file: a site document or a bare layout [default: six pairs from x = 25 m]
    ///
    /// A site document (docs/interface.md "Sites": name, track, track_class, layout,
    /// sample_rate_hz, measured_profile) gives its layout, track, class and logger rate; a
    /// field it gives may not be given again by its own option. A bare layout is
    /// docs/interface.md "Site".
    #[arg(long, value_name = "FILE")]
    pub site: Option<String>,
    /// Track JSON file (docs/interface.md "Track") [default: the site's, else the paper's]
    #[arg(long, value_name = "FILE")]
    pub track: Option<String>,
}

/// The engine a passage or a calibration runs on (docs/interface.md "Discrete support").
#[derive(clap::Args)]
pub struct EngineArgs {
    /// What the rail stands on: continuous (the frequency–wavenumber engine of docs/model.md §1)
    /// or discrete (sleepers every d: the time-domain engine of docs/model.md §11) [default:
    /// continuous; for calibrate with a lumped --site document, discrete]
    #[arg(long, value_enum)]
    pub support: Option<Support>,
    /// Wheel–rail contact on discrete support: hertz (nonlinear, may lose contact; the default
    /// there) or linear; continuous support is linear
    #[arg(long, value_enum)]
    pub contact: Option<ContactLaw>,
}

impl EngineArgs {
    /// The choice checked (hertz contact needs discrete support), `default` where `--support` is
    /// not given.
    pub fn choice(&self, default: Support) -> Result<EngineChoice, Failure> {
        Ok(EngineChoice::checked(
            self.support.unwrap_or(default),
            self.contact,
        )?)
    }
}

/// The set-up options read and checked once: the layout, the track, the site document if
/// `--site` holds one, and the loads.
pub struct Setup {
    pub site: SiteInput,
    pub track: TrackInput,
    pub document: Option<SiteDocument>,
    pub axle_loads_n: Option<Vec<f64>>,
}

impl SetupArgs {
    /// Reads `--site` (a JSON object with a `name` is a site document, anything else a layout)
    /// and `--track` once. A track given by both is refused rather than one silently winning.
    pub fn resolve(self) -> Result<Setup, Failure> {
        let mut document = None;
        let mut site = SiteInput::default();
        if let Some(path) = self.site.as_deref() {
            let value: serde_json::Value = read_json("site", path)?;
            if value.get("name").is_some() {
                let doc: SiteDocument = serde_json::from_value(value)
                    .map_err(|e| Failure(format!("site: invalid site document {path}: {e}")))?;
                doc.validate().map_err(|e| e.within("site"))?;
                site = doc.layout();
                document = Some(doc);
            } else {
                site = serde_json::from_value(value)
                    .map_err(|e| Failure(format!("site: invalid layout {path}: {e}")))?;
            }
        }
        let from_site = document.as_ref().and_then(|d| d.track.clone());
        let track = match (self.track.as_deref(), from_site) {
            (Some(_), Some(_)) => {
                return Err(Failure(
                    "track: given by both --track and the --site document; give one".into(),
                ));
            }
            (Some(p), None) => read_json("track", p)?,
            (None, Some(t)) => t,
            (None, None) => TrackInput::default(),
        };
        Ok(Setup {
            site,
            track,
            document,
            axle_loads_n: self.axle_loads_n,
        })
    }
}

impl Setup {
    /// The track class: `--class`, or the site document's; both, or neither, is refused.
    pub fn track_class(&self, given: Option<TrackClass>) -> Result<TrackClass, Failure> {
        let from_site = self.document.as_ref().and_then(|d| d.track_class);
        match (given, from_site) {
            (Some(_), Some(_)) => Err(Failure(
                "track_class: given by both --class and the --site document; give one".into(),
            )),
            (Some(c), None) | (None, Some(c)) => Ok(c),
            (None, None) => Err(Failure(
                "track_class: give --class, or a --site document with track_class".into(),
            )),
        }
    }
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
