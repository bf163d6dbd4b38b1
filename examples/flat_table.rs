//! Regenerates the flat table of docs/model.md §12 "The table" (the peak contact force of a flat's
//! strike over its length, shape, the speed, the axle's static load and unsprung mass, computed by
//! the time-domain engine) into the repository:
//!
//! ```sh
//! cargo run --release --example flat_table -- [crates/wim/src/flats/flat_table.json]
//! ```
//!
//! The grid is `railwim::wim::flats::table::TABLE_*`; each cell is the mean, smallest and
//! largest peak of the four or five strikes of one run over the default track on sleepers. Then
//! the reading bands (the peak's interval, docs/model.md §12): at each speed of the grid,
//! `READING_ANGLES` passages per wheelset, shape and length of
//! `railwim::wim::study::flats::BAND_*`, read from their signals.

use railwim::wim::flats::table::{
    FlatTable, TABLE_LENGTHS_M, TABLE_LOADS_N, TABLE_MASSES_KG, TABLE_SPEEDS_MPS,
};
use railwim::wim::study::flats::{reading_bands, reading_samples};

/// The flat's angles per case of the reading bands.
const READING_ANGLES: usize = 12;
/// The part of the reading ratios a band holds: the peak's interval is a 95 % one.
const READING_COVERAGE: f64 = 0.95;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "crates/wim/src/flats/flat_table.json".into());
    let fail = |e: railwim::model::InvalidInput| -> ! {
        eprintln!("flat_table: {e}");
        std::process::exit(1)
    };
    let mut table = FlatTable::compute(
        &TABLE_SPEEDS_MPS,
        &TABLE_LOADS_N,
        &TABLE_MASSES_KG,
        &TABLE_LENGTHS_M,
    )
    .unwrap_or_else(|e| fail(e));
    eprintln!("flat_table: cells done; reading bands …");
    let samples = reading_samples(&TABLE_SPEEDS_MPS, READING_ANGLES).unwrap_or_else(|e| fail(e));
    if let Ok(path) = std::env::var("FLAT_TABLE_SAMPLES") {
        let rows: Vec<String> = samples
            .iter()
            .map(|s| {
                format!(
                    "{},{},{:.4},{:.5}",
                    TABLE_SPEEDS_MPS[s.speed], s.flank, s.offset_gaps, s.ratio
                )
            })
            .collect();
        std::fs::write(
            &path,
            format!("speed_mps,flank,offset_gaps,ratio\n{}\n", rows.join("\n")),
        )
        .unwrap_or_else(|e| fail(railwim::model::InvalidInput::new("samples", e.to_string())));
    }
    table.reading = reading_bands(&TABLE_SPEEDS_MPS, &samples, READING_COVERAGE);
    for b in &table.reading {
        eprintln!(
            "  {:>4} m/s: inside {} strikes [{:.3}, {:.3}], flank {} [{:.3}, {:.3}]",
            b.speed_mps,
            b.inside.strikes,
            b.inside.min,
            b.inside.max,
            b.flank.strikes,
            b.flank.min,
            b.flank.max
        );
    }
    let text = serde_json::to_string_pretty(&table).expect("a table serialises");
    std::fs::write(&path, text + "\n").unwrap_or_else(|e| {
        eprintln!("flat_table: cannot write {path}: {e}");
        std::process::exit(1)
    });
    eprintln!("flat_table: wrote {path}");
}
