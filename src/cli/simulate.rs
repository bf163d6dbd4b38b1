//! `railwim simulate`: a passage of a vehicle or a train over the site (docs/model.md §5, §6, §8).

use std::path::Path;

use railwim::model::InvalidInput;
use railwim::model::discrete::Support;
use railwim::model::flat::FlatInput;
use railwim::model::unevenness::{ProfileInput, TrackClass};
use railwim::model::vehicle::{Vehicle, VehicleDef};
use railwim::plot::{Size, passage_signals, write_svg};
use railwim::wim::logger::{CsvUnit, write_logger_csv_in};
use railwim::wim::records::LoggerArtefacts;
use railwim::wim::simulation::{
    DEFAULT_SAMPLE_RATE_HZ, Passage, SimulationSpec, TrainDocument, TrainSpec, simulate,
    simulate_train,
};

use super::{EngineArgs, Failure, SetupArgs, print, read_json, track_class, vehicle};

/// A passage of a vehicle or a train over the site: contact forces, pair signals and readings.
#[derive(clap::Args)]
pub struct Args {
    /// Vehicle: a preset name (alfa-pendular, freight-wagon, moving-mass) or a vehicle JSON file,
    /// or - for stdin; or give --train
    #[arg(long, value_name = "NAME|FILE")]
    vehicle: Option<String>,
    /// Train file (docs/interface.md "Train file"): vehicles by preset name, vehicle file (a path
    /// relative to the train file) or object, with axle loads and gaps; or give --vehicle
    #[arg(long, value_name = "FILE")]
    train: Option<String>,
    /// Speed of the vehicle (m/s); must be below the track's critical speed
    #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
    speed: f64,
    /// FRA track class of a synthetic profile, 1 (worst) to 8 (smooth); or give --profile
    #[arg(long, value_parser = track_class, allow_hyphen_values = true, conflicts_with = "profile")]
    class: Option<TrackClass>,
    /// Seed of the synthetic profile's random phases (with --class)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Profile JSON file (docs/interface.md "Profile"), or - for stdin; or give --class
    #[arg(long, value_name = "FILE")]
    profile: Option<String>,
    /// Static wheel loads (N), comma-separated, left and right per axle [default: the vehicle's]
    #[arg(
        long = "wheel-loads-n",
        value_name = "N,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    wheel_loads_n: Option<Vec<f64>>,
    #[command(flatten)]
    setup: SetupArgs,
    #[command(flatten)]
    engine: EngineArgs,
    /// Sample rate of the pair signals (Hz), 100 to 100,000 [default: the site's, else 5000]
    #[arg(long = "sample-rate-hz", value_name = "HZ", allow_hyphen_values = true)]
    sample_rate_hz: Option<f64>,
    /// Standard deviation of the Gaussian noise added to every signal sample (N)
    #[arg(
        long = "noise-n",
        value_name = "SIGMA",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    noise_n: f64,
    /// Seed of the signal noise
    #[arg(long = "noise-seed", default_value_t = 0)]
    noise_seed: u64,
    /// A wheel flat on the vehicle, AXLE:LENGTH_M[:ANGLE_RAD] (docs/interface.md "Wheel
    /// flats"): its axle's index within the vehicle, its length (m) and the angle (rad) of its
    /// centre ahead of the contact point when the record's first sample is taken [default 0];
    /// rounded; on both wheels at a two-rail site; repeatable. Needs --support discrete and hertz
    /// contact; a train's flats are in its train file
    #[arg(long = "flat", value_name = "AXLE:LENGTH_M", value_parser = flat_arg)]
    flats: Vec<FlatInput>,
    /// Also write the pair signals, with the pulses as read, as an SVG picture to FILE, besides
    /// printing the JSON (docs/plots.md)
    #[arg(long, value_name = "FILE")]
    svg: Option<String>,
    /// Logger artefacts JSON file (docs/signals.md "Records with a logger's artefacts"): offset,
    /// drift, hum, low-pass, quantum, spikes, dropouts, flipped pairs, cuts, applied to the raw
    /// signals in that order; the readings and loads stay the clean truth
    #[arg(long, value_name = "FILE")]
    logger: Option<String>,
    /// Also write the raw signals as the logger's CSV to FILE (docs/signals.md "Logger CSV")
    #[arg(long, value_name = "FILE")]
    csv: Option<String>,
    /// The unit of the CSV's pair columns, declared in its header: N or kN [default: N]
    #[arg(long = "csv-unit", value_name = "N|kN", value_parser = csv_unit, requires = "csv")]
    csv_unit: Option<CsvUnit>,
}

/// `--flat AXLE:LENGTH_M[:ANGLE_RAD]`.
fn flat_arg(text: &str) -> Result<FlatInput, String> {
    let parts: Vec<&str> = text.split(':').collect();
    if !(2..=3).contains(&parts.len()) {
        return Err(format!("{text:?} is not AXLE:LENGTH_M[:ANGLE_RAD]"));
    }
    let axle = parts[0]
        .trim()
        .parse::<usize>()
        .map_err(|_| format!("{:?} is not an axle index (0, 1, …)", parts[0]))?;
    let number = |s: &str, what: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("{s:?} is not a number ({what})"))
    };
    let length_m = number(parts[1], "LENGTH_M")?;
    let angle_rad = parts.get(2).map(|a| number(a, "ANGLE_RAD")).transpose()?;
    Ok(FlatInput {
        axle,
        wheel: None,
        length_m,
        angle_rad,
        shape: None,
    })
}

/// `--csv-unit`: N or kN (any case).
fn csv_unit(text: &str) -> Result<CsvUnit, String> {
    CsvUnit::parse(text).ok_or_else(|| format!("{text:?} is not N or kN"))
}

/// What is written beside the JSON: the picture, the logger's CSV.
struct Outputs {
    svg: Option<String>,
    csv: Option<(String, CsvUnit)>,
    logger: Option<LoggerArtefacts>,
    noise_seed: u64,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let setup = a.setup.resolve()?;
    let engine = a.engine.choice(Support::Continuous)?;
    let out = Outputs {
        svg: a.svg,
        csv: a.csv.map(|f| (f, a.csv_unit.unwrap_or_default())),
        logger: a
            .logger
            .as_deref()
            .map(|f| read_json("logger", f))
            .transpose()?,
        noise_seed: a.noise_seed,
    };
    let profile = match (a.class, a.profile) {
        (None, Some(p)) => read_json("profile", &p)?,
        (None, None)
            if setup
                .document
                .as_ref()
                .and_then(|d| d.track_class)
                .is_none() =>
        {
            return Err(Failure(
                "profile: give --class (with --seed) or --profile FILE, or a --site document with a track_class".into(),
            ));
        }
        (class, None) => ProfileInput::Synthetic {
            track_class: setup.track_class(class)?.get(),
            seed: a.seed,
        },
        (Some(_), Some(_)) => {
            return Err(Failure(
                "profile: give --class (with --seed) or --profile FILE, not both".into(),
            ));
        }
    };
    // The rate given, else the site's logger's, else the default; both is refused.
    let from_site = setup.document.as_ref().and_then(|d| d.sample_rate());
    let sample_rate_hz = match (a.sample_rate_hz, from_site) {
        (Some(_), Some(_)) => {
            return Err(Failure(
                "sample_rate_hz: given by both --sample-rate-hz and the --site document; give one"
                    .into(),
            ));
        }
        (Some(r), None) | (None, Some(r)) => r,
        (None, None) => DEFAULT_SAMPLE_RATE_HZ,
    };
    let name = match (a.vehicle, a.train) {
        (Some(v), None) => v,
        (None, Some(t)) => {
            if !a.flats.is_empty() {
                return Err(Failure(
                    "flats: give each vehicle's flats in the train file, not --flat".into(),
                ));
            }
            if setup.axle_loads_n.is_some() || a.wheel_loads_n.is_some() {
                return Err(Failure(
                    "train: give each vehicle's axle_loads_n in the train file, not --axle-loads-n or --wheel-loads-n".into(),
                ));
            }
            let doc: TrainDocument = read_json("train", &t)?;
            let dir = Path::new(&t)
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_default();
            let train = doc.resolve(|n| train_vehicle(&dir, n))?;
            return print_with_svg(
                simulate_train(&TrainSpec {
                    engine,
                    train,
                    speed_mps: a.speed,
                    profile,
                    site: setup.site,
                    track: setup.track,
                    sample_rate_hz,
                    noise_n: a.noise_n,
                    noise_seed: a.noise_seed,
                })?,
                out,
            );
        }
        (Some(_), Some(_)) => {
            return Err(Failure(
                "vehicle: give --vehicle or --train, not both".into(),
            ));
        }
        (None, None) => {
            return Err(Failure(
                "vehicle: give --vehicle NAME|FILE or --train FILE".into(),
            ));
        }
    };
    let spec = SimulationSpec {
        flats: a.flats,
        engine,
        vehicle: vehicle(&name)?,
        site: setup.site,
        track: setup.track,
        axle_loads_n: setup.axle_loads_n,
        wheel_loads_n: a.wheel_loads_n,
        speed_mps: a.speed,
        profile,
        sample_rate_hz,
        noise_n: a.noise_n,
        noise_seed: a.noise_seed,
    };
    print_with_svg(simulate(&spec)?, out)
}

/// The passage, its raw signals through the logger when one is given, as JSON; its signals'
/// picture to `--svg` and its logger CSV to `--csv` when given.
fn print_with_svg(passage: Passage, out: Outputs) -> Result<(), Failure> {
    let passage = match &out.logger {
        Some(l) => passage.with_logger(l, out.noise_seed)?,
        None => passage,
    };
    if let Some(path) = &out.svg {
        write_svg(path, &passage_signals(&passage.signals, Size::default())?)?;
    }
    if let Some((path, unit)) = &out.csv {
        std::fs::write(path, write_logger_csv_in(&passage.signals, *unit))
            .map_err(|e| Failure(format!("csv: cannot write {path}: {e}")))?;
    }
    print(&passage)
}

/// A train file's vehicle name: a preset, else a vehicle JSON file relative to the train file.
fn train_vehicle(dir: &Path, name: &str) -> Result<Vehicle, InvalidInput> {
    if let Some(v) = Vehicle::preset(name) {
        return Ok(v);
    }
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        InvalidInput::new(
            "vehicle",
            format!(
                "'{name}' is no preset ({}) and {} cannot be read: {e}",
                railwim::model::vehicle::PRESETS.join(", "),
                path.display()
            ),
        )
    })?;
    let def: VehicleDef = serde_json::from_str(&text)
        .map_err(|e| InvalidInput::new("vehicle", format!("invalid {}: {e}", path.display())))?;
    def.check().map_err(|e| e.within("vehicle"))
}
