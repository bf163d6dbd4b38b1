//! The sleepers study of docs/validation.md "Sleepers", by hand:
//!
//! ```sh
//! cargo run --release --example sleepers -- [site] [VEHICLES] [CLASSES] [SPEEDS] [PROFILES] [PASSAGES]
//! ```
//!
//! With `site` first, the site calibrations' case instead: PASSAGES sites, each with its own rail
//! recorded with 0.1 mm of error, a site calibration on each support from the record and one
//! passage over the real rail on sleepers (`run_site_case`).
//!
//! Defaults: `alfa-pendular,freight-wagon 5,6,7 5,15,25,35,45 50 30`. For each vehicle, class
//! and speed: a continuous-support and a discrete-support calibration of the same profiles, then
//! the passages on the discrete track (profiles of seeds 1000 + i), each weighed with both. Prints
//! one markdown row per case: the crib bias (discrete calibration's mean over continuous's), and
//! each calibration's coverage of the true axle loads, mean bias and mean half-width.
//! Exits non-zero if, in any case, a discrete-support calibration covers less than 0.93 of its
//! axles and less than the continuous one of the same profiles by more than 0.05: the sleepers
//! must never make railwim's default less honest than the continuous model it replaces.

use railwim::model::unevenness::TrackClass;
use railwim::model::vehicle::Vehicle;
use railwim::wim::study::sleepers::{SleepersCase, run_case, run_site_case};

fn list<T>(arg: Option<&String>, default: &str, parse: impl Fn(&str) -> Option<T>) -> Vec<T> {
    let text = arg.map_or(default, String::as_str);
    text.split(',')
        .map(|s| {
            parse(s.trim()).unwrap_or_else(|| {
                eprintln!("sleepers: cannot read {s:?}");
                std::process::exit(2)
            })
        })
        .collect()
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let site = args.first().is_some_and(|a| a == "site");
    if site {
        args.remove(0);
    }
    let vehicles = list(args.first(), "alfa-pendular,freight-wagon", Vehicle::preset);
    let classes = list(args.get(1), "5,6,7", |s| {
        TrackClass::parse("class", s.parse().ok()?).ok()
    });
    let speeds = list(args.get(2), "5,15,25,35,45", |s| s.parse::<f64>().ok());
    let profiles = list(args.get(3), "50", |s| s.parse::<u32>().ok())[0];
    let passages = list(args.get(4), "30", |s| s.parse::<u32>().ok())[0];
    println!(
        "| vehicle | class | speed (m/s) | crib bias | continuous: covered | bias | half-width | discrete: covered | bias | half-width |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut honest = true;
    for vehicle in &vehicles {
        for &track_class in &classes {
            for &speed_mps in &speeds {
                let case = SleepersCase {
                    vehicle: vehicle.clone(),
                    track_class,
                    speed_mps,
                    profiles,
                    passages,
                };
                let row = match if site {
                    run_site_case(&case)
                } else {
                    run_case(&case)
                } {
                    Ok(r) => r,
                    Err(e) => {
                        eprintln!(
                            "sleepers: {} class {track_class} {speed_mps} m/s: {e}",
                            vehicle.name
                        );
                        std::process::exit(1)
                    }
                };
                let (c, d) = (&row.continuous, &row.discrete);
                println!(
                    "| {} | {} | {} | {:+.3} % | {}/{} ({:.2}) | {:+.3} % | {:.3} % | {}/{} ({:.2}) | {:+.3} % | {:.3} % |",
                    row.vehicle,
                    row.track_class,
                    row.speed_mps,
                    100.0 * row.crib_bias_rel,
                    c.covered,
                    c.axles,
                    c.coverage(),
                    100.0 * c.bias_rel,
                    100.0 * c.half_width_rel,
                    d.covered,
                    d.axles,
                    d.coverage(),
                    100.0 * d.bias_rel,
                    100.0 * d.half_width_rel,
                );
                honest &= d.coverage() >= 0.93 || d.coverage() >= c.coverage() - 0.05;
            }
        }
    }
    if !honest {
        eprintln!(
            "sleepers: a discrete-support calibration covered less than 0.93 and than the continuous one"
        );
        std::process::exit(1)
    }
}
