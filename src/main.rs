//! The `railwim` command line: a thin clap front (DESIGN.md). Each subcommand parses, calls the
//! library, and prints one JSON document on stdout; bad input exits non-zero with one line on
//! stderr (INTERFACE.md).

use std::io::{Read, Write};
use std::path::Path;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::json;

use railwim::model::InvalidInput;
use railwim::model::interaction::check_speed;
use railwim::model::site::SiteInput;
use railwim::model::track::{MovingReceptance, Quantity, SpectralGrid, Track, TrackInput};
use railwim::model::unevenness::{ProfileInput, Spectrum, class_std};
use railwim::model::vehicle::{PRESETS, VehicleDef};
use railwim::wim::calibration::{
    Calibration, CalibrationMethod, CalibrationSpec, DEFAULT_PROFILES, calibrate,
};
use railwim::wim::coverage::{CoverageSpec, coverage};
use railwim::wim::estimate::{EstimateOptions, Estimator, LineCategory, PassageInput, estimate};
use railwim::wim::simulation::{DEFAULT_SAMPLE_RATE_HZ, SimulationSpec, simulate};
use railwim::wim::{WimError, no_progress};

#[derive(Parser)]
#[command(
    name = "railwim",
    version,
    about = "Railway weigh-in-motion: static axle and vehicle loads with confidence intervals",
    allow_negative_numbers = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    MovingMass,
    Vehicle,
}

#[derive(Clone, Copy, ValueEnum)]
enum EstimatorArg {
    Coherent,
    PaperEq7,
}

#[derive(Clone, Copy, ValueEnum)]
enum CategoryArg {
    A,
    B,
    C,
    D,
    E,
}

/// What a calibration needs, shared by `calibrate` and `coverage`.
#[derive(clap::Args)]
struct CalibrationArgs {
    #[arg(long)]
    vehicle: String,
    #[arg(long, allow_hyphen_values = true)]
    class: i64,
    #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
    speed: f64,
    #[arg(long, default_value_t = DEFAULT_PROFILES as i64, allow_hyphen_values = true)]
    profiles: i64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(
        long = "axle-loads-n",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    axle_loads_n: Option<Vec<f64>>,
    #[arg(long, value_name = "FILE")]
    site: Option<String>,
    #[arg(long, value_name = "FILE")]
    track: Option<String>,
}

impl CalibrationArgs {
    fn spec(self, m: MethodArg) -> Result<CalibrationSpec, Failure> {
        Ok(CalibrationSpec {
            vehicle: vehicle(&self.vehicle)?,
            axle_loads_n: self.axle_loads_n,
            track_class: class("track_class", self.class)?,
            speed_mps: self.speed,
            profiles: count(
                "profiles",
                self.profiles,
                i64::from(railwim::wim::calibration::MAX_PROFILES),
            )?,
            seed: self.seed,
            method: method(m),
            site: site_input(&self.site)?,
            track: track_input(&self.track)?,
        })
    }
}

#[derive(Subcommand)]
enum Command {
    /// Moving-frame receptance of the track to a unit load exp(i2πFt) moving at a speed.
    TrackResponse {
        #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
        speed: f64,
        #[arg(long = "frequency-hz", value_name = "F", allow_hyphen_values = true)]
        frequency_hz: f64,
        /// Points ξ = x − vt (m) behind (< 0) and ahead of (> 0) the load, comma-separated.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true, num_args = 1..)]
        xi: Vec<f64>,
        #[arg(long, value_name = "FILE")]
        track: Option<String>,
    },
    /// A synthetic unevenness profile of an FRA class.
    Profile {
        #[arg(long, allow_hyphen_values = true)]
        class: i64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long = "length-m", allow_hyphen_values = true)]
        length_m: f64,
        #[arg(long = "spacing-m", allow_hyphen_values = true)]
        spacing_m: f64,
    },
    /// A passage of a vehicle over the site: contact forces, pair signals and readings.
    Simulate {
        #[arg(long)]
        vehicle: String,
        #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
        speed: f64,
        #[arg(long, allow_hyphen_values = true, conflicts_with = "profile")]
        class: Option<i64>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// A profile JSON file (INTERFACE.md "Profile"), or - for stdin.
        #[arg(long, value_name = "FILE")]
        profile: Option<String>,
        #[arg(
            long = "axle-loads-n",
            value_delimiter = ',',
            allow_hyphen_values = true
        )]
        axle_loads_n: Option<Vec<f64>>,
        #[arg(
            long = "wheel-loads-n",
            value_delimiter = ',',
            allow_hyphen_values = true
        )]
        wheel_loads_n: Option<Vec<f64>>,
        #[arg(long, value_name = "FILE")]
        site: Option<String>,
        #[arg(long, value_name = "FILE")]
        track: Option<String>,
        #[arg(long = "sample-rate-hz", default_value_t = DEFAULT_SAMPLE_RATE_HZ, allow_hyphen_values = true)]
        sample_rate_hz: f64,
        #[arg(long = "noise-n", default_value_t = 0.0, allow_hyphen_values = true)]
        noise_n: f64,
        #[arg(long = "noise-seed", default_value_t = 0)]
        noise_seed: u64,
    },
    /// Phase 2: the Monte Carlo calibration.
    Calibrate {
        #[command(flatten)]
        calibration: CalibrationArgs,
        #[arg(long, value_enum, default_value = "moving-mass")]
        method: MethodArg,
    },
    /// Phases 1 and 3: static loads with intervals from a passage and a calibration.
    Estimate {
        #[arg(long, value_name = "FILE")]
        calibration: String,
        /// A `simulate` output or raw signals {"sample_rate_hz", "pairs": [...]}, or - for stdin.
        #[arg(long, value_name = "FILE")]
        passage: String,
        #[arg(long, value_enum, default_value = "coherent")]
        estimator: EstimatorArg,
        #[arg(long, default_value_t = 0.95, allow_hyphen_values = true)]
        confidence: f64,
        /// σ_m, per-reading gauge noise (N); default: from raw signals' quiet parts, else 0.
        #[arg(long = "noise-n", allow_hyphen_values = true)]
        noise_n: Option<f64>,
        /// EN 15528 line category to check each axle against.
        #[arg(long = "line-category", value_enum, ignore_case = true)]
        line_category: Option<CategoryArg>,
    },
    /// Coverage study: how often each estimator's intervals contain the true load.
    Coverage {
        #[command(flatten)]
        calibration: CalibrationArgs,
        #[arg(long, value_enum, default_value = "vehicle")]
        method: MethodArg,
        #[arg(long, allow_hyphen_values = true)]
        trials: i64,
        /// Random static loads uniform in [lo, hi] × the nominal ones.
        #[arg(long = "load-range", value_delimiter = ',', num_args = 2, default_values_t = [0.7, 1.1], allow_hyphen_values = true)]
        load_range: Vec<f64>,
        #[arg(long = "noise-n", default_value_t = 0.0, allow_hyphen_values = true)]
        noise_n: f64,
        #[arg(long, default_value_t = 0.95, allow_hyphen_values = true)]
        confidence: f64,
    },
    /// Runs the REST service.
    Serve {
        #[arg(long, default_value = "sqlite://railwim.db")]
        db: String,
        #[arg(long, default_value = "127.0.0.1:8080")]
        addr: String,
        #[arg(long, allow_hyphen_values = true)]
        workers: Option<i64>,
    },
    /// Prints the OpenAPI 3.1 document.
    Openapi,
}

/// A one-line failure for stderr.
struct Failure(String);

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

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                print!("{e}");
                return ExitCode::SUCCESS;
            }
            // clap's message on one line: everything before the usage block, lines joined.
            let text = e.to_string();
            let message: Vec<&str> = text
                .lines()
                .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect();
            let message = if message.is_empty() {
                "error: invalid arguments".to_string()
            } else {
                message.join(" ")
            };
            eprintln!("{message} (see railwim --help)");
            return ExitCode::from(2);
        }
    };
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(msg)) => {
            let one_line = msg.replace('\n', " ");
            eprintln!("error: {one_line}");
            ExitCode::FAILURE
        }
    }
}

fn print<T: Serialize>(value: &T) -> Result<(), Failure> {
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    serde_json::to_writer(&mut out, value)
        .map_err(|e| Failure(format!("cannot write output: {e}")))?;
    writeln!(out)
        .and_then(|_| out.flush())
        .map_err(|e| Failure(format!("cannot write output: {e}")))
}

/// Reads a JSON file (or stdin for `-`), naming the field on failure.
fn read_json<T: DeserializeOwned>(field: &str, path: &str) -> Result<T, Failure> {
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

fn track_input(path: &Option<String>) -> Result<TrackInput, Failure> {
    path.as_deref()
        .map_or_else(|| Ok(TrackInput::default()), |p| read_json("track", p))
}

fn site_input(path: &Option<String>) -> Result<SiteInput, Failure> {
    path.as_deref()
        .map_or_else(|| Ok(SiteInput::default()), |p| read_json("site", p))
}

/// A preset name, or a path to a vehicle JSON file (MODEL.md §2 form).
fn vehicle(name: &str) -> Result<VehicleDef, Failure> {
    if let Some(v) = VehicleDef::preset(name) {
        return Ok(v);
    }
    if Path::new(name).is_file() || name == "-" {
        let v: VehicleDef = read_json("vehicle", name)?;
        v.validate().map_err(|e| e.within("vehicle"))?;
        return Ok(v);
    }
    Err(Failure(format!(
        "vehicle: unknown vehicle '{name}' (presets: {}; or a path to a vehicle JSON file)",
        PRESETS.join(", ")
    )))
}

fn class(field: &str, c: i64) -> Result<u8, Failure> {
    match u8::try_from(c) {
        Ok(c) if (1..=8).contains(&c) => Ok(c),
        _ => Err(Failure(format!("{field}: must be 1 to 8 (got {c})"))),
    }
}

fn count(field: &str, n: i64, max: i64) -> Result<u32, Failure> {
    if n < 1 || n > max {
        return Err(Failure(format!("{field}: must be 1 to {max} (got {n})")));
    }
    u32::try_from(n).map_err(|_| Failure(format!("{field}: must be 1 to {max}")))
}

fn method(m: MethodArg) -> CalibrationMethod {
    match m {
        MethodArg::MovingMass => CalibrationMethod::MovingMass,
        MethodArg::Vehicle => CalibrationMethod::Vehicle,
    }
}

fn run(command: Command) -> Result<(), Failure> {
    match command {
        Command::TrackResponse {
            speed,
            frequency_hz,
            xi,
            track,
        } => {
            let track = Track::from_input(&track_input(&track)?).map_err(|e| e.within("track"))?;
            if !frequency_hz.is_finite() || frequency_hz.abs() > 5000.0 {
                return Err(Failure(
                    "frequency_hz: must be a finite number within ±5000 Hz".into(),
                ));
            }
            let mut warnings = Vec::new();
            if speed != 0.0 {
                warnings = check_speed(&track, speed)?;
            }
            if xi.len() > 2000 {
                return Err(Failure("xi: at most 2000 points".into()));
            }
            if let Some(x) = xi.iter().find(|x| !x.is_finite() || x.abs() > 200.0) {
                return Err(Failure(format!(
                    "xi: {x} is not a finite number within ±200 m"
                )));
            }
            let omega = 2.0 * std::f64::consts::PI * frequency_hz;
            let r = MovingReceptance::new(&track, speed, SpectralGrid::FINE, omega, omega);
            let pairs =
                |v: Vec<num_complex::Complex64>| v.iter().map(|c| [c.re, c.im]).collect::<Vec<_>>();
            print(&json!({
                "speed_mps": speed,
                "frequency_hz": frequency_hz,
                "xi_m": xi,
                "displacement_m_per_n": pairs(r.at(Quantity::Displacement, omega, &xi)),
                "shear_n_per_n": pairs(r.at(Quantity::Shear, omega, &xi)),
                "critical_speed_mps": track.critical_speed(),
                "warnings": warnings,
            }))
        }
        Command::Profile {
            class: c,
            seed,
            length_m,
            spacing_m,
        } => {
            let c = class("class", c)?;
            let length = railwim::model::require_positive("length_m", length_m)?;
            let dx = railwim::model::require_positive("spacing_m", spacing_m)?;
            if length > 1e5 {
                return Err(Failure("length_m: must be at most 100,000 m".into()));
            }
            let n = (length / dx).floor() as usize + 1;
            if n > 10_000_000 {
                return Err(Failure(
                    "spacing_m: the profile would exceed 10,000,000 samples".into(),
                ));
            }
            let profile = Spectrum::fra(c)?.profile(seed, 0);
            let x_m: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
            let r: Vec<f64> = x_m.iter().map(|&x| profile.at(x)).collect();
            let mean = r.iter().sum::<f64>() / n as f64;
            let std = if n > 1 {
                (r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
            } else {
                0.0
            };
            print(&json!({
                "track_class": c,
                "seed": seed,
                "x_m": x_m,
                "unevenness_m": r,
                "std_m": std,
                "psd_std_m": class_std(c)?,
            }))
        }
        Command::Simulate {
            vehicle: v,
            speed,
            class: c,
            seed,
            profile,
            axle_loads_n,
            wheel_loads_n,
            site,
            track,
            sample_rate_hz,
            noise_n,
            noise_seed,
        } => {
            let profile = match (c, profile) {
                (Some(c), None) => ProfileInput::Synthetic {
                    track_class: class("class", c)?,
                    seed,
                },
                (None, Some(p)) => read_json("profile", &p)?,
                _ => {
                    return Err(Failure(
                        "profile: give --class (with --seed) or --profile FILE".into(),
                    ));
                }
            };
            let spec = SimulationSpec {
                vehicle: vehicle(&v)?,
                axle_loads_n,
                wheel_loads_n,
                speed_mps: speed,
                profile,
                site: site_input(&site)?,
                track: track_input(&track)?,
                sample_rate_hz,
                noise_n,
                noise_seed,
            };
            print(&simulate(&spec)?)
        }
        Command::Calibrate {
            calibration,
            method,
        } => print(&calibrate(&calibration.spec(method)?, &no_progress)?),
        Command::Estimate {
            calibration,
            passage,
            estimator,
            confidence,
            noise_n,
            line_category,
        } => {
            let cal: Calibration = read_json("calibration", &calibration)?;
            let passage: PassageInput = read_json("passage", &passage)?;
            let opts = EstimateOptions {
                estimator: match estimator {
                    EstimatorArg::Coherent => Estimator::Coherent,
                    EstimatorArg::PaperEq7 => Estimator::PaperEq7,
                },
                confidence,
                noise_n,
                line_category: line_category.map(|c| match c {
                    CategoryArg::A => LineCategory::A,
                    CategoryArg::B => LineCategory::B,
                    CategoryArg::C => LineCategory::C,
                    CategoryArg::D => LineCategory::D,
                    CategoryArg::E => LineCategory::E,
                }),
            };
            print(&estimate(&cal, &passage, opts)?)
        }
        Command::Coverage {
            calibration,
            method,
            trials,
            load_range,
            noise_n,
            confidence,
        } => {
            let seed = calibration.seed;
            let spec = CoverageSpec {
                calibration: calibration.spec(method)?,
                trials: count("trials", trials, 100_000)?,
                seed,
                load_range: (load_range[0], load_range[1]),
                noise_n,
                confidence,
            };
            print(&coverage(&spec)?)
        }
        Command::Serve { db, addr, workers } => {
            let workers = match workers {
                None => std::thread::available_parallelism().map_or(1, |n| n.get()),
                Some(n) if (1..=64).contains(&n) => n as usize,
                Some(n) => return Err(Failure(format!("workers: must be 1 to 64 (got {n})"))),
            };
            railwim::service::run(railwim::service::ServeConfig {
                db_url: db,
                addr,
                workers,
            })
            .map_err(Failure)
        }
        Command::Openapi => {
            print!("{}", railwim::service::openapi_json());
            Ok(())
        }
    }
}
