//! `railwim estimate`: phases 1 and 3 of the method, static loads with intervals
//! (docs/model.md §7), for one vehicle or a whole train (§8).

use std::path::Path;

use railwim::model::site::Site;
use railwim::model::vehicle::{PRESETS, Vehicle, VehicleDef};
use railwim::plot::{SimulatedLoads, Size, estimate_intervals, train_intervals, write_svg};
use railwim::wim::band::CalibrationDocument;
use railwim::wim::estimate::{PassageDocument, WeighingOptions, estimate_document};
use railwim::wim::identify::{Candidate, read_train};
use railwim::wim::logger::parse_site_logger_csv;
use railwim::wim::site::SiteDocument;
use railwim::wim::train::input::{candidates_with_calibrations, train_axles};
use railwim::wim::train::{TrainInput, estimate_train};

use super::{Failure, SetupArgs, print, read_json, read_text};

/// Phases 1 and 3: static axle, running-gear, vehicle and train loads with intervals from a
/// passage and its calibrations.
#[derive(clap::Args)]
pub struct Args {
    /// Calibration JSON file (a `calibrate` output: one speed, or a band interpolated at the
    /// passage's speed), or - for stdin; repeat it for a train, whose vehicles each take the one
    /// that applies to them at their own speed
    #[arg(long, value_name = "FILE", required = true)]
    calibration: Vec<String>,
    /// Passage file: a `simulate` output (one vehicle or a train), raw signals {"sample_rate_hz",
    /// "pairs": [...]}, or a logger CSV file (header `t_s,<one column per pair>`, newtons; the
    /// pairs' positions from --site), or - for stdin
    #[arg(long, value_name = "FILE")]
    passage: String,
    /// Site JSON file (a site document or a bare layout): the gauge pairs a logger CSV file's
    /// columns are, in order; required with a CSV file
    #[arg(long, value_name = "FILE")]
    site: Option<String>,
    /// A vehicle JSON file a train's axles may be identified as, besides the presets and the
    /// calibrations' train types; repeatable
    #[arg(long = "vehicle-file", value_name = "FILE")]
    vehicle_files: Vec<String>,
    #[command(flatten)]
    weighing: WeighingOptions,
    /// Also write the intervals (axles; a train's vehicles too) as an SVG picture to FILE,
    /// besides printing the JSON; a `simulate` output's static loads are drawn as the truth
    /// (docs/plots.md)
    #[arg(long, value_name = "FILE")]
    svg: Option<String>,
}

/// A logger CSV file: named `.csv`, or text whose first field is `t_s`.
fn is_csv(path: &str, text: &str) -> bool {
    Path::new(path)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        || text
            .trim_start_matches('\u{feff}')
            .trim_start()
            .starts_with("t_s")
}

pub fn run(a: Args) -> Result<(), Failure> {
    let mut opts = a.weighing.resolve().map_err(Failure::from)?;
    let cals: Vec<CalibrationDocument> = a
        .calibration
        .iter()
        .map(|p| read_json("calibration", p))
        .collect::<Result<_, _>>()?;
    let text = read_text("passage", &a.passage)?;
    let mut vehicles: Vec<Vehicle> = PRESETS.iter().filter_map(|p| Vehicle::preset(p)).collect();
    for path in &a.vehicle_files {
        let def: VehicleDef = read_json("vehicle-file", path)?;
        vehicles.push(def.check().map_err(|e| e.within("vehicle-file"))?);
    }
    let catalogue: Vec<Candidate> = vehicles
        .iter()
        .filter(|v| v.axles.len() > 1)
        .map(|v| Candidate::from_vehicle(v))
        .collect();
    let candidates = candidates_with_calibrations(&catalogue, &cals);

    let mut truth: Option<SimulatedLoads> = None;
    let input = if is_csv(&a.passage, &text) {
        if a.site.is_none() {
            return Err(Failure(
                "site: a logger CSV file needs --site, the site document or layout whose gauge pairs its columns are".into(),
            ));
        }
        let setup = SetupArgs {
            axle_loads_n: None,
            site: a.site.clone(),
            track: None,
        }
        .resolve()?;
        let site = Site::from_input(&setup.site).map_err(|e| e.within("site"))?;
        let logger = setup
            .document
            .as_ref()
            .map(SiteDocument::logger_info)
            .unwrap_or_default();
        if let Some(doc) = &setup.document {
            opts.impact_limits = doc.impact_limits();
        }
        TrainInput::Signals(parse_site_logger_csv(&text, &site, &logger)?)
    } else {
        if a.site.is_some() {
            return Err(Failure(
                "site: --site gives the pairs of a logger CSV file; a JSON passage carries its own"
                    .into(),
            ));
        }
        let value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| Failure(format!("passage: invalid {}: {e}", a.passage)))?;
        // A `simulate` output carries the static loads it simulated: the picture's truth.
        truth = serde::Deserialize::deserialize(&value).ok();
        let is_train = value.get("vehicles").is_some();
        if !is_train && cals.len() == 1 && one_vehicle(&value, &candidates, opts.quiet_m)? {
            // One vehicle and one calibration: today's estimate, with its `vehicle` total.
            let passage: PassageDocument = serde_json::from_value(value)
                .map_err(|e| Failure(format!("passage: invalid {}: {e}", a.passage)))?;
            let est = estimate_document(&cals[0], &passage, opts)?;
            if let Some(path) = &a.svg {
                let svg = estimate_intervals(&est, truth.as_ref(), Size::default());
                write_svg(path, &svg)?;
            }
            return print(&est);
        }
        if !is_train && value.get("pair_readings_n").is_some() {
            return Err(Failure(
                "passage: a one-vehicle passage is estimated with one --calibration; a train's readings list its vehicles (simulate --train)".into(),
            ));
        }
        serde_json::from_value(value)
            .map_err(|e| Failure(format!("passage: invalid {}: {e}", a.passage)))?
    };
    let axles = train_axles(&input, &candidates, opts.quiet_m)?;
    let lookup = |name: &str| vehicles.iter().find(|v| v.name == name).cloned();
    // The library names the calibrations as the service does (`calibration_ids`); here they are
    // the `--calibration` files.
    let est = estimate_train(&cals, &axles, &lookup, &opts).map_err(|mut e| {
        if let Some(rest) = e.field.strip_prefix("calibration_ids") {
            e.field = format!("calibration{rest}");
        }
        e
    })?;
    if let Some(path) = &a.svg {
        write_svg(
            path,
            &train_intervals(&est, truth.as_ref(), Size::default()),
        )?;
    }
    print(&est)
}

/// Whether a JSON passage is one vehicle's: a readings passage without `vehicles`, or raw
/// signals whose axles form one vehicle group.
fn one_vehicle(
    value: &serde_json::Value,
    candidates: &[Candidate],
    quiet_m: f64,
) -> Result<bool, Failure> {
    if value.get("pair_readings_n").is_some() {
        return Ok(true);
    }
    let Ok(signals) = serde_json::from_value(value.clone()) else {
        // Not raw signals either: today's estimate names what is wrong with it.
        return Ok(true);
    };
    Ok(read_train(&signals, candidates, quiet_m).map_or(true, |t| t.vehicles.len() <= 1))
}
