//! The wheel-flat detection study of docs/validation.md "Wheel flats", by hand:
//!
//! ```sh
//! cargo run --release --example flat_study -- [ANGLES]
//! ```
//!
//! For flats of 20, 40, 60 and 100 mm, rounded and sharp, at 5, 10, 20, 30 and 40 m/s: ANGLES
//! passages (default 8) of one wheelset (1500 kg, 160 kN) over the default site on sleepers, the
//! flat's angle spread over the tread; prints a markdown row per case: the passages whose strike
//! landed in a pair's gap, how many of those were seen, the seen ones elsewhere, the worst peak
//! error, the peak and length intervals' coverage and the worst length error. Then flat-free
//! passages of classes 4–7 at 5–40 m/s: how many raised an impact, how many an alarm.

use railwim::model::flat::FlatShape;
use railwim::wim::study::flats::{false_alarms, flat_case};

fn main() {
    let angles = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(8);
    println!(
        "| shape | L (mm) | v (m/s) | landed | seen of landed | seen elsewhere | worst peak error | peak covered | length covered | worst length error (mm) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for shape in [FlatShape::Rounded, FlatShape::Sharp] {
        for l in [0.02, 0.04, 0.06, 0.1] {
            for v in [5.0, 10.0, 20.0, 30.0, 40.0] {
                let r = flat_case(shape, l, v, angles).unwrap_or_else(|e| {
                    eprintln!("flat_study: {e}");
                    std::process::exit(1)
                });
                println!(
                    "| {} | {:.0} | {:.0} | {}/{} | {} | {} | {:.1} % | {}/{} | {}/{} | {:.0} |",
                    shape.as_str(),
                    l * 1e3,
                    v,
                    r.landed,
                    r.passages,
                    r.seen_landed,
                    r.seen_elsewhere,
                    100.0 * r.worst_peak_error,
                    r.peak_covered,
                    r.seen_landed,
                    r.length_covered,
                    r.seen_landed,
                    1e3 * r.worst_length_error_m
                );
            }
        }
    }
    let (n, seen, alarms) = false_alarms(&[4, 5, 6, 7], &[5.0, 10.0, 20.0, 30.0, 40.0], 4)
        .unwrap_or_else(|e| {
            eprintln!("flat_study: {e}");
            std::process::exit(1)
        });
    println!("\nflat-free passages: {n}, impacts seen {seen}, alarms {alarms}");
}
