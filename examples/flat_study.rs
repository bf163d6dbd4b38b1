//! The wheel-flat detection study of docs/validation.md "Wheel flats", by hand:
//!
//! ```sh
//! cargo run --release --example flat_study -- [ANGLES] [CRIBS] [TRAINS]
//! ```
//!
//! For flats of 20, 40, 60, 80 and 100 mm, rounded and sharp, at 5, 10, 20, 30 and 40 m/s:
//! ANGLES passages (default 8) of one wheelset (1500 kg, 160 kN) over the default site on
//! sleepers, the flat's angle spread over the tread; prints a markdown row per case: the passages
//! whose strike landed in a pair's window, how many of those were seen, the seen ones elsewhere,
//! the worst peak error, the peak and length intervals' coverage over every seen passage, the
//! worst length error, the seen passages weighed and whether their static interval held the
//! load. Then the reach: passages seen against the nearest strike's offset from a pair's centre.
//! CRIBS (a comma-separated crib list, e.g. the layout study's answer) runs the same grid over
//! that layout too. Then flat-free passages of classes 4–7 at 5–40 m/s, and TRAINS (default
//! 1000) flat-free trains of two freight wagons over the same classes and speeds: how many raised
//! an impact, how many an alarm.

use railwim::model::flat::FlatShape;
use railwim::model::site::SiteInput;
use railwim::wim::study::flats::{
    FlatRow, REACH_BANDS, false_alarm_trains, false_alarms, flat_case, study_calibration,
};

const SPEEDS: [f64; 5] = [5.0, 10.0, 20.0, 30.0, 40.0];

fn fail(e: impl std::fmt::Display) -> ! {
    eprintln!("flat_study: {e}");
    std::process::exit(1)
}

fn grid(site: &SiteInput, angles: usize) -> Vec<FlatRow> {
    let cals: Vec<_> = SPEEDS
        .iter()
        .map(|&v| study_calibration(site, v, 20).unwrap_or_else(|e| fail(e)))
        .collect();
    println!(
        "| shape | L (mm) | v (m/s) | landed | seen of landed | seen elsewhere | worst peak error | peak covered | length covered | worst length error (mm) | alarms | weighed covered |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for shape in [FlatShape::Rounded, FlatShape::Sharp] {
        for l in [0.02, 0.04, 0.06, 0.08, 0.1] {
            for (v, cal) in SPEEDS.iter().zip(&cals) {
                let r =
                    flat_case(site, shape, l, *v, angles, Some(cal)).unwrap_or_else(|e| fail(e));
                println!(
                    "| {} | {:.0} | {:.0} | {}/{} | {} | {} | {:.1} % | {}/{} | {}/{} | {:.0} | {} | {}/{} |",
                    shape.as_str(),
                    l * 1e3,
                    v,
                    r.landed,
                    r.passages,
                    r.seen_landed,
                    r.seen_elsewhere,
                    100.0 * r.worst_peak_error,
                    r.peak_covered,
                    r.seen(),
                    r.length_covered,
                    r.seen(),
                    1e3 * r.worst_length_error_m,
                    r.alarms,
                    r.weighed_covered,
                    r.weighed
                );
                rows.push(r);
            }
        }
    }
    let seen: usize = rows.iter().map(FlatRow::seen).sum();
    let peak: usize = rows.iter().map(|r| r.peak_covered).sum();
    let length: usize = rows.iter().map(|r| r.length_covered).sum();
    let (w, wc): (usize, usize) = rows
        .iter()
        .fold((0, 0), |a, r| (a.0 + r.weighed, a.1 + r.weighed_covered));
    println!(
        "\nseen {seen}: peak interval held {peak}, length interval held {length}; weighed {w}, static interval held {wc}"
    );
    // The reach, over the flats that strike (40 mm and longer, 10 m/s and faster).
    let mut reach = [(0usize, 0usize); 6];
    for r in rows
        .iter()
        .filter(|r| r.length_m >= 0.04 && r.speed_mps >= 10.0)
    {
        for (a, b) in reach.iter_mut().zip(r.reach) {
            a.0 += b.0;
            a.1 += b.1;
        }
    }
    println!("\n| nearest strike's offset (gaps) | seen / passages |\n|---|---|");
    let mut lo = 0.0;
    for (k, (s, n)) in reach.iter().enumerate() {
        let hi = REACH_BANDS
            .get(k)
            .map_or("∞".to_string(), |b| format!("{b}"));
        println!("| [{lo}, {hi}) | {s}/{n} |");
        lo = REACH_BANDS.get(k).copied().unwrap_or(f64::INFINITY);
    }
    rows
}

fn main() {
    let mut args = std::env::args().skip(1);
    let angles = args.next().and_then(|a| a.parse().ok()).unwrap_or(8);
    let cribs: Option<Vec<u32>> = args.next().filter(|c| !c.is_empty() && c != "-").map(|c| {
        c.split(',')
            .map(|x| {
                x.trim()
                    .parse()
                    .unwrap_or_else(|e| fail(format!("{x}: {e}")))
            })
            .collect()
    });
    let trains = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000u64);

    println!("## The default site (six consecutive pairs)\n");
    grid(&SiteInput::default(), angles);
    if let Some(cribs) = cribs {
        println!("\n## The layout {cribs:?}\n");
        let site = SiteInput {
            pairs: cribs.len() as u32,
            cribs: Some(cribs),
            ..SiteInput::default()
        };
        grid(&site, angles);
    }
    let (n, seen, alarms) = false_alarms(&[4, 5, 6, 7], &SPEEDS, 4).unwrap_or_else(|e| fail(e));
    println!("\nflat-free passages: {n}, impacts seen {seen}, alarms {alarms}");
    let per_case = trains.div_ceil(20);
    let (n, seen, alarms) =
        false_alarm_trains(&[4, 5, 6, 7], &SPEEDS, per_case, 2).unwrap_or_else(|e| fail(e));
    println!("flat-free trains (two freight wagons): {n}, impacts seen {seen}, alarms {alarms}");
}
