//! Regenerates the flat table of docs/model.md §12 "The table" (the peak contact force of a flat's
//! strike over its length, shape, the speed, the axle's static load and unsprung mass, computed by
//! the time-domain engine) into the repository:
//!
//! ```sh
//! cargo run --release --example flat_table -- [crates/wim/src/flats/flat_table.json]
//! ```
//!
//! The grid is `railwim::wim::flats::table::TABLE_*`; each cell is the mean, smallest and
//! largest peak of the four or five strikes of one run over the default track on sleepers.

use railwim::wim::flats::table::{
    FlatTable, TABLE_LENGTHS_M, TABLE_LOADS_N, TABLE_MASSES_KG, TABLE_SPEEDS_MPS,
};

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "crates/wim/src/flats/flat_table.json".into());
    let table = FlatTable::compute(
        &TABLE_SPEEDS_MPS,
        &TABLE_LOADS_N,
        &TABLE_MASSES_KG,
        &TABLE_LENGTHS_M,
    )
    .unwrap_or_else(|e| {
        eprintln!("flat_table: {e}");
        std::process::exit(1)
    });
    let text = serde_json::to_string_pretty(&table).expect("a table serialises");
    std::fs::write(&path, text + "\n").unwrap_or_else(|e| {
        eprintln!("flat_table: cannot write {path}: {e}");
        std::process::exit(1)
    });
    eprintln!("flat_table: wrote {path}");
}
