//! A site logger's CSV record (docs/signals.md "Logger CSV"): a header `t_s,<one column per
//! pair>`, one row per sample, uniform times in seconds, pair signals in newtons or in the unit
//! the header declares (`pair_0@25.3m [kN]`); the pairs' positions come from the site, in its
//! pair order (increasing x), and a position a column names must be its pair's. At a two-rail
//! site every pair column ends in `@left` or `@right` (before any unit) and each rail has one
//! column per site pair. A record whose pulses are not a railway's in its declared unit is
//! refused (docs/signals.md "Records with a logger's artefacts").

use super::signals::{MAX_RECORD_SAMPLES, MAX_SAMPLES_PER_PAIR, RAIL_POSITION_TOLERANCE_M};
use crate::railway::{PairSignal, Signals};
use railwim_model::InvalidInput;
use railwim_model::rails::Rail;
use railwim_model::site::{Rails, Site, check_sample_rate};
use serde::{Deserialize, Serialize};

/// The largest CSV accepted (bytes): a record at [`MAX_RECORD_SAMPLES`] written by
/// [`write_logger_csv`] takes about 8 to 14 bytes a sample (six pairs of 1.5 million rows, a
/// 1.5 km train at 5 m/s and 5 kHz, about 130 MB); 160 MiB leaves room for a logger's longer
/// number format, and nothing larger is read into memory.
pub const MAX_CSV_BYTES: usize = 160 * 1024 * 1024;

/// How far a row's time may be from the uniform grid t₀ + i Δt, as a fraction of Δt: loggers
/// print times rounded (5 decimals at 5 kHz are 2.5 % of a sample); a twentieth of a sample moves
/// a pulse centre by less than its own interpolation error.
pub const TIME_GRID_TOLERANCE: f64 = 0.05;

/// The sample rate is rounded to this resolution (Hz) so that a rate written as times reads
/// back as the rate itself (over [`MAX_SAMPLES_PER_PAIR`] samples the rounding moves the last
/// sample's time by less than a nanosecond at 5 kHz).
pub const SAMPLE_RATE_RESOLUTION_HZ: f64 = 1e-6;

/// The time column's name.
pub const TIME_COLUMN: &str = "t_s";

/// The rail a column name is tagged with: its name ends in `@left` or `@right` (ASCII case
/// ignored); `None` for an untagged name.
pub fn column_rail(name: &str) -> Option<Rail> {
    let lower = split_unit(name).0.to_ascii_lowercase();
    Rail::BOTH
        .into_iter()
        .find(|r| lower.ends_with(&format!("@{}", r.as_str())))
}

/// The unit of a record's pair columns, as the header declares it in square brackets at the end
/// of a column's name (`[N]`, `[kN]`, any case); no brackets: newtons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub enum CsvUnit {
    #[default]
    #[serde(rename = "N")]
    Newton,
    #[serde(rename = "kN")]
    Kilonewton,
}

impl CsvUnit {
    /// Newtons per unit.
    pub fn newtons(self) -> f64 {
        match self {
            CsvUnit::Newton => 1.0,
            CsvUnit::Kilonewton => 1000.0,
        }
    }

    /// The unit as a header writes it.
    pub fn symbol(self) -> &'static str {
        match self {
            CsvUnit::Newton => "N",
            CsvUnit::Kilonewton => "kN",
        }
    }

    /// `N` or `kN`, any case.
    pub fn parse(text: &str) -> Option<CsvUnit> {
        match text.trim().to_ascii_lowercase().as_str() {
            "n" => Some(CsvUnit::Newton),
            "kn" => Some(CsvUnit::Kilonewton),
            _ => None,
        }
    }
}

/// What a site knows of its logger (docs/interface.md "What a site knows of its logger"): the
/// unit its CSV columns are in when the header says none, its sample rate, and its anti-alias
/// low-pass. The reader uses what it is told and still checks what it is not: a header that
/// declares another unit, or times of another rate, is refused naming them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct LoggerInfo {
    /// The anti-alias low-pass's cut-off (Hz), below half the sample rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 250.0))]
    pub lowpass_hz: Option<f64>,
    /// The unit of the logger's pair columns: those without brackets are read in it, and a
    /// column declaring another is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<CsvUnit>,
    /// The logger's sample rate (Hz), 100 to 100,000: a record's times must give it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 5000.0))]
    pub sample_rate_hz: Option<f64>,
}

/// Read from a JSON object only: serde's derive would also take an array of the fields in order
/// (`[null, null]`), which the document's schema does not allow.
impl<'de> Deserialize<'de> for LoggerInfo {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Fields {
            #[serde(default)]
            lowpass_hz: Option<f64>,
            #[serde(default)]
            unit: Option<CsvUnit>,
            #[serde(default)]
            sample_rate_hz: Option<f64>,
        }
        let object = serde_json::Map::<String, serde_json::Value>::deserialize(d)?;
        let f: Fields = serde_json::from_value(serde_json::Value::Object(object))
            .map_err(serde::de::Error::custom)?;
        Ok(LoggerInfo {
            lowpass_hz: f.lowpass_hz,
            unit: f.unit,
            sample_rate_hz: f.sample_rate_hz,
        })
    }
}

/// How far a record's rate may be from the site logger's: its clock's tolerance, well inside what
/// would move a pulse (0.1 %).
pub const SAMPLE_RATE_TOLERANCE: f64 = 1e-3;

impl LoggerInfo {
    /// Checks the fields (named under `logger`) against the site's own `sample_rate_hz`, if it
    /// gives one.
    pub fn validate(&self, site_rate_hz: Option<f64>) -> Result<(), InvalidInput> {
        if let Some(r) = self.sample_rate_hz {
            check_sample_rate("logger.sample_rate_hz", r)?;
            if let Some(site) = site_rate_hz
                && (r / site - 1.0).abs() > SAMPLE_RATE_TOLERANCE
            {
                return Err(InvalidInput::new(
                    "logger.sample_rate_hz",
                    format!(
                        "is {r} Hz where the site's sample_rate_hz is {site} Hz: give one, or the same"
                    ),
                ));
            }
        }
        if let Some(f) = self.lowpass_hz {
            let rate = self
                .sample_rate_hz
                .or(site_rate_hz)
                .unwrap_or(crate::railway::DEFAULT_SAMPLE_RATE_HZ);
            if !f.is_finite() || f <= 0.0 || f >= rate / 2.0 {
                return Err(InvalidInput::new(
                    "logger.lowpass_hz",
                    format!(
                        "must be above 0 and below half the sample rate ({} Hz; got {f})",
                        rate / 2.0
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// A column name split into the name proper (trimmed) and its bracketed unit's text, if it ends
/// with one: `pair_0@25.3m@left [kN]` → (`pair_0@25.3m@left`, `Some("kN")`).
fn split_unit(name: &str) -> (&str, Option<&str>) {
    let name = name.trim();
    if let Some(rest) = name.strip_suffix(']')
        && let Some(open) = rest.rfind('[')
    {
        return (rest[..open].trim_end(), Some(&rest[open + 1..]));
    }
    (name, None)
}

/// The position a column's name gives its pair, `…@25.3m` (before any rail tag and unit), if it
/// names one.
fn column_position(name: &str) -> Option<f64> {
    let mut name = split_unit(name).0;
    if column_rail(name).is_some()
        && let Some(at) = name.rfind('@')
    {
        name = &name[..at];
    }
    let (_, tag) = name.rsplit_once('@')?;
    let number = tag.strip_suffix('m').or_else(|| tag.strip_suffix('M'))?;
    number.trim().parse::<f64>().ok().filter(|x| x.is_finite())
}

/// The lowest and highest plausible median pulse height of a railway record (N): an axle of 2 to
/// 40 t loads a lumped pair with about 20 to 400 kN, a wheel on a two-rail site's pair with half
/// that; 5 kN and 600 kN leave a margin of two to four either side, and a factor of 1000 (a kN
/// record read as newtons, or newtons declared kN) lands far outside.
pub const PLAUSIBLE_PULSE_N: [f64; 2] = [5_000.0, 600_000.0];

/// One signal column of the header.
#[derive(Debug, Clone, PartialEq)]
struct Column {
    /// The rail (two-rail sites) or `None` (lumped).
    rail: Option<Rail>,
    /// The site pair this column belongs to (0 … pairs − 1 on its rail).
    pair: usize,
    /// Its slot in the record: the pair, or at a two-rail site left pairs then right pairs.
    slot: usize,
}

impl Column {
    /// The column's name in a row's error: `pair_3` or, on a rail, `left.pair_3`.
    fn field(&self) -> String {
        match self.rail {
            None => format!("pair_{}", self.pair),
            Some(r) => format!("{}.pair_{}", r.as_str(), self.pair),
        }
    }
}

/// The header's columns and the record's unit, checked against the site's rails, pair count and
/// pair positions (docs/signals.md "Logger CSV"). A column that does not fit is named
/// `csv.header[k]`, k counting the time column as 0. Nothing is kept beyond the site's own
/// columns: a header with more columns than the site has is refused when the first extra one is
/// reached (its remaining names only counted), before any row is read.
fn read_header(
    line: &str,
    site: &Site,
    logger: &LoggerInfo,
) -> Result<(Vec<Column>, CsvUnit), InvalidInput> {
    let mut names = line.split(',').map(str::trim);
    if names.next() != Some(TIME_COLUMN) {
        return Err(InvalidInput::new(
            "csv.header",
            format!(
                "must start with the time column {TIME_COLUMN:?}, then one column per gauge pair"
            ),
        ));
    }
    let np = site.pairs();
    let capacity = match site.rails {
        Rails::Lumped => np,
        Rails::Both => 2 * np,
    };
    let mut columns = Vec::with_capacity(capacity);
    let mut per_rail = [0usize; 2];
    // The record's unit and the column that first declared it.
    let mut unit: Option<(CsvUnit, usize)> = None;
    while let Some(name) = names.next() {
        let i = columns.len();
        let k = i + 1;
        if site.rails == Rails::Lumped && i == np {
            let total = k + names.count();
            return Err(InvalidInput::new(
                "csv.header",
                format!(
                    "has {total} signal columns; the site has {np} gauge pairs (one column per pair, in the site's order)"
                ),
            ));
        }
        let column_unit = header_unit(name, k, logger)?;
        match unit {
            None => unit = Some((column_unit, k)),
            Some((u, first)) if u != column_unit => {
                return Err(column_error(
                    k,
                    name,
                    format_args!(
                        "is in {} where column {first} is in {}: a record's pair columns share one unit",
                        column_unit.symbol(),
                        u.symbol()
                    ),
                ));
            }
            Some(_) => {}
        }
        let column = header_column(name, k, site, &mut per_rail)?;
        check_column_position(name, k, site, &column)?;
        columns.push(column);
    }
    let unit = unit.map_or(CsvUnit::Newton, |(u, _)| u);
    check_column_count(site, columns.len(), per_rail)?;
    Ok((columns, unit))
}

/// The error of header column `k` (1-based, after the time column) named `name`: "column
/// "name" " then `what`.
fn column_error(k: usize, name: &str, what: std::fmt::Arguments) -> InvalidInput {
    InvalidInput::new(
        format!("csv.header[{k}]"),
        format!("column {:?} {what}", truncate(name)),
    )
}

/// The unit of header column `k`: the one in its brackets, else the logger's, else newtons; one
/// other than the site's logger's is refused.
fn header_unit(name: &str, k: usize, logger: &LoggerInfo) -> Result<CsvUnit, InvalidInput> {
    let column_unit = match split_unit(name).1 {
        None => logger.unit.unwrap_or(CsvUnit::Newton),
        Some(text) => CsvUnit::parse(text).ok_or_else(|| {
            column_error(
                k,
                name,
                format_args!(
                    "declares the unit [{}]; a pair column is in [N] or [kN] (any case), or in newtons without brackets",
                    truncate(text.trim())
                ),
            )
        })?,
    };
    if let Some(site_unit) = logger.unit
        && site_unit != column_unit
    {
        return Err(column_error(
            k,
            name,
            format_args!(
                "is in {}; the site's logger records in {} (its logger.unit): a record of another logger, or a header to correct",
                column_unit.symbol(),
                site_unit.symbol()
            ),
        ));
    }
    Ok(column_unit)
}

/// Header column `k`'s place: at a lumped site the next pair (untagged names only), at a
/// two-rail site the next pair of the rail its name ends in (counted in `per_rail`).
fn header_column(
    name: &str,
    k: usize,
    site: &Site,
    per_rail: &mut [usize; 2],
) -> Result<Column, InvalidInput> {
    let i = k - 1;
    let np = site.pairs();
    match (site.rails, column_rail(name)) {
        (Rails::Lumped, None) => Ok(Column {
            rail: None,
            pair: i,
            slot: i,
        }),
        (Rails::Lumped, Some(r)) => Err(column_error(
            k,
            name,
            format_args!(
                "is tagged with the {} rail; the site reads one lumped pair per position (its rails are \"lumped\"): untagged column names only",
                r.as_str()
            ),
        )),
        (Rails::Both, None) => Err(column_error(
            k,
            name,
            format_args!(
                "names no rail; the site has gauge pairs on both rails: every pair column ends in @left or @right"
            ),
        )),
        (Rails::Both, Some(r)) => {
            let pair = per_rail[r.index()];
            if pair == np {
                return Err(column_error(
                    k,
                    name,
                    format_args!(
                        "is one {} rail column too many; the site has {np} gauge pairs on each rail",
                        r.as_str()
                    ),
                ));
            }
            per_rail[r.index()] += 1;
            Ok(Column {
                rail: Some(r),
                pair,
                slot: r.index() * np + pair,
            })
        }
    }
}

/// A position in the name (`pair_0@25.3m`, as write_logger_csv writes it) must be the site's
/// pair's: a record of another layout is refused, not read at the wrong places.
fn check_column_position(
    name: &str,
    k: usize,
    site: &Site,
    column: &Column,
) -> Result<(), InvalidInput> {
    if let (Some(x), Some(&site_x)) = (column_position(name), site.pair_x_m.get(column.pair))
        && (x - site_x).abs() > RAIL_POSITION_TOLERANCE_M
    {
        return Err(column_error(
            k,
            name,
            format_args!(
                "names x = {x} m; the site's pair {} is at {site_x} m (within {RAIL_POSITION_TOLERANCE_M} m): the record is of another layout",
                column.pair
            ),
        ));
    }
    Ok(())
}

/// The header has a column per pair (lumped), or per pair and rail (two-rail site).
fn check_column_count(
    site: &Site,
    columns: usize,
    per_rail: [usize; 2],
) -> Result<(), InvalidInput> {
    let np = site.pairs();
    match site.rails {
        Rails::Lumped if columns != np => Err(InvalidInput::new(
            "csv.header",
            format!(
                "has {columns} signal columns; the site has {np} gauge pairs (one column per pair, in the site's order)",
            ),
        )),
        Rails::Both if per_rail != [np, np] => Err(InvalidInput::new(
            "csv.header",
            format!(
                "has {} left and {} right rail columns; the site has {np} gauge pairs on each rail (one column per pair and rail, each rail's in the site's order)",
                per_rail[0], per_rail[1]
            ),
        )),
        _ => Ok(()),
    }
}

/// The median of `values` (the upper one of an even count); 0 for none. Reorders `values`.
fn median_in_place(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// A pair's typical pulse height (in the record's values): the median of the local maxima of
/// |signal − baseline| that reach half the pair's tallest pulse, the baseline being the median of
/// the pair's samples and both the maxima and the tallest taken on the 5-sample running median.
///
/// Why so: the pulses of a railway record cover a small part of it (a wheel is in a 0.25 m gap
/// for a few per cent of the time a vehicle takes to pass, and a record may hold long quiet
/// stretches), so the median sample is the quiet baseline, offset and drift included, and the
/// distance from it is the pulse whichever way the pair is wired; a pulse as the reader finds it
/// lasts at least 3 samples, so the running median keeps it and drops single-sample spikes; the
/// median of the maxima above half the tallest is a heavy axle's height, not an impact's or a
/// spike's, and not the noise's ripple on the baseline.
pub fn pulse_height(samples: &[f64]) -> f64 {
    let mut sorted = samples.to_vec();
    let baseline = median_in_place(&mut sorted);
    if samples.len() < 5 {
        return samples
            .iter()
            .map(|v| (v - baseline).abs())
            .fold(0.0, f64::max);
    }
    // The 5-sample running median of the distance from the baseline (reusing `sorted`).
    sorted.clear();
    sorted.extend(samples.windows(5).map(|w| {
        let mut m = [w[0], w[1], w[2], w[3], w[4]].map(|v| (v - baseline).abs());
        m.sort_by(f64::total_cmp);
        m[2]
    }));
    let smooth = sorted;
    let tallest = smooth.iter().copied().fold(0.0, f64::max);
    if tallest <= 0.0 {
        return 0.0;
    }
    let n = smooth.len();
    let mut peaks: Vec<f64> = (0..n)
        .filter(|&i| {
            let v = smooth[i];
            v >= 0.5 * tallest
                && (i == 0 || v >= smooth[i - 1])
                && (i + 1 == n || v > smooth[i + 1])
        })
        .map(|i| smooth[i])
        .collect();
    median_in_place(&mut peaks)
}

/// A record's median pulse height (N): the median over its pairs of [`pulse_height`].
pub fn median_pulse_height(signals: &Signals) -> f64 {
    let mut heights: Vec<f64> = signals
        .pairs
        .iter()
        .map(|p| pulse_height(&p.load_n))
        .collect();
    median_in_place(&mut heights)
}

/// Refuses a record whose median pulse height (N, read in its declared `unit`) is not a railway
/// record's ([`PLAUSIBLE_PULSE_N`]), naming `csv.header` and what unit it looks like.
fn check_plausible(signals: &Signals, unit: CsvUnit) -> Result<(), InvalidInput> {
    let h = median_pulse_height(signals);
    let [lo, hi] = PLAUSIBLE_PULSE_N;
    if (lo..=hi).contains(&h) {
        return Ok(());
    }
    let declared = match unit {
        CsvUnit::Newton => "newtons (no unit in brackets, or [N])",
        CsvUnit::Kilonewton => "kN ([kN])",
    };
    let in_unit = h / unit.newtons();
    let looks = if h < lo && (lo..=hi).contains(&(h * 1000.0)) && unit == CsvUnit::Newton {
        "its values look like kN: declare the unit, e.g. \"pair_0 [kN]\"".to_string()
    } else if h > hi && (lo..=hi).contains(&(h / 1000.0)) && unit == CsvUnit::Kilonewton {
        "its values look like newtons: write [N] or no unit".to_string()
    } else {
        "its values look like neither N nor kN of railway axles".to_string()
    };
    Err(InvalidInput::new(
        "csv.header",
        format!(
            "the record is in {declared} and its median pulse height is {in_unit:.4e} {} ({h:.4e} N), outside the {} to {} kN of railway wheels and axles: {looks}",
            unit.symbol(),
            lo / 1000.0,
            hi / 1000.0
        ),
    ))
}

/// Reads a logger CSV into raw signals at the site's pairs (at a two-rail site its left pairs
/// then its right pairs, tagged), in newtons whatever unit the header declares. Errors name
/// `csv`, `csv.header` (the columns against the site, or a record implausible in its declared
/// unit), the header's column (`csv.header[3]`: its rail, position or unit) or the line and
/// column (`csv.line[12].pair_3`, `csv.line[12].right.pair_3`, lines counted from 1 with the
/// header).
pub fn parse_logger_csv(text: &str, site: &Site) -> Result<Signals, InvalidInput> {
    parse_site_logger_csv(text, site, &LoggerInfo::default())
}

/// [`parse_logger_csv`] at a site that knows its logger ([`LoggerInfo`]): columns without a unit
/// are in the logger's, and the record must be in that unit and at that rate.
pub fn parse_site_logger_csv(
    text: &str,
    site: &Site,
    logger: &LoggerInfo,
) -> Result<Signals, InvalidInput> {
    if text.len() > MAX_CSV_BYTES {
        return Err(InvalidInput::new(
            "csv",
            format!(
                "holds {} bytes; a logger record is at most {MAX_CSV_BYTES} bytes (docs/signals.md \"Bounds\")",
                text.len()
            ),
        ));
    }
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(InvalidInput::new("csv", "is empty: no header line"));
    };
    let header = header.trim_start_matches('\u{feff}');
    let (columns, unit) = read_header(header, site, logger)?;
    let scale = unit.newtons();
    let np = columns.len();
    let max_rows = MAX_SAMPLES_PER_PAIR.min(MAX_RECORD_SAMPLES / np.max(1));
    let mut times: Vec<f64> = Vec::new();
    let mut load: Vec<Vec<f64>> = vec![Vec::new(); np];
    // The first cell beyond ±1e8 N: reported once the record is known to be in its unit (a
    // record of newtons declared kN is named by its header, not by its first pulse's cell).
    let mut out_of_range: Option<String> = None;
    for (number, line) in lines {
        if times.len() == max_rows {
            return Err(InvalidInput::new(
                "csv",
                format!(
                    "holds more than {max_rows} samples per pair ({MAX_SAMPLES_PER_PAIR} per pair, {MAX_RECORD_SAMPLES} in all, docs/signals.md \"Bounds\")"
                ),
            ));
        }
        let mut fields = line.split(',');
        let cell = |field: Option<&str>, column: &str| -> Result<f64, InvalidInput> {
            let at = format!("csv.line[{number}].{column}");
            let Some(text) = field else {
                return Err(InvalidInput::new(
                    at,
                    format!("is missing: every row has {TIME_COLUMN} and {np} pair columns"),
                ));
            };
            match text.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(InvalidInput::new(
                    at,
                    format!("must be a finite number (got {:?})", truncate(text.trim())),
                )),
            }
        };
        times.push(cell(fields.next(), TIME_COLUMN)?);
        for c in &columns {
            let v = cell(fields.next(), &c.field())? * scale;
            if out_of_range.is_none() && v.abs() > 1e8 {
                out_of_range = Some(format!("csv.line[{number}].{}", c.field()));
            }
            load[c.slot].push(v);
        }
        if fields.next().is_some() {
            return Err(InvalidInput::new(
                format!("csv.line[{number}]"),
                format!("has more than {} columns (the header's)", np + 1),
            ));
        }
    }
    let rate = sample_rate(&times)?;
    if let Some(r) = logger.sample_rate_hz
        && (rate / r - 1.0).abs() > SAMPLE_RATE_TOLERANCE
    {
        return Err(InvalidInput::new(
            "csv.t_s",
            format!(
                "the times give {rate:.1} Hz; the site's logger records at {r} Hz (its logger.sample_rate_hz): a record of another logger, or times to correct"
            ),
        ));
    }
    // The record's pairs: the site's, or at a two-rail site its left pairs then its right.
    let rails: Vec<Option<Rail>> = match site.rails {
        Rails::Lumped => vec![None],
        Rails::Both => Rail::BOTH.into_iter().map(Some).collect(),
    };
    let slots = rails
        .iter()
        .flat_map(|&rail| site.pair_x_m.iter().map(move |&x_m| (rail, x_m)));
    let signals = Signals {
        sample_rate_hz: rate,
        t0_s: times[0],
        pairs: slots
            .zip(load)
            .map(|((rail, x_m), load_n)| PairSignal {
                x_m,
                gap_m: site.gap_m,
                load_n,
                rail,
            })
            .collect(),
    };
    check_plausible(&signals, unit)?;
    if let Some(at) = out_of_range {
        return Err(InvalidInput::new(
            at,
            match unit {
                CsvUnit::Newton => "must be within ±1e8 N".to_string(),
                CsvUnit::Kilonewton => "must be within ±1e8 N (±1e5 kN)".to_string(),
            },
        ));
    }
    Ok(signals)
}

fn truncate(s: &str) -> String {
    s.chars().take(40).collect()
}

/// The sample rate of uniform times: 1/Δt with Δt from the first and last, every time within
/// [`TIME_GRID_TOLERANCE`] of the grid, the rate checked by `check_sample_rate`.
fn sample_rate(times: &[f64]) -> Result<f64, InvalidInput> {
    if times.len() < 16 {
        return Err(InvalidInput::new(
            "csv",
            format!("holds {} samples: a record needs at least 16", times.len()),
        ));
    }
    let (t0, t1) = (times[0], times[times.len() - 1]);
    let dt = (t1 - t0) / (times.len() - 1) as f64;
    if dt.is_nan() || dt <= 0.0 {
        return Err(InvalidInput::new(
            "csv.t_s",
            "must increase from the first row to the last",
        ));
    }
    for (i, &t) in times.iter().enumerate() {
        let off = (t - (t0 + i as f64 * dt)) / dt;
        if off.abs() > TIME_GRID_TOLERANCE {
            return Err(InvalidInput::new(
                format!("csv.line[{}].{TIME_COLUMN}", i + 2),
                format!(
                    "is {off:.3} samples off the uniform grid (Δt = {dt:e} s from the first and last rows; at most {TIME_GRID_TOLERANCE})"
                ),
            ));
        }
    }
    let rate = ((1.0 / dt) / SAMPLE_RATE_RESOLUTION_HZ).round() * SAMPLE_RATE_RESOLUTION_HZ;
    check_sample_rate("csv.t_s", rate)
}

/// Writes raw signals as a logger CSV: `t_s` then one column `pair_<p>@<x>m` per pair (a
/// rail-tagged pair: `pair_<p>@<x>m@left`, p counted on its rail), in the record's order, the
/// times t0_s + i / rate, every number in Rust's shortest round-trip form so that
/// [`parse_logger_csv`] reads the same samples back. Newtons, no unit in the header. Pairs of
/// unequal length are written up to the shortest.
pub fn write_logger_csv(signals: &Signals) -> String {
    write_csv(signals, None)
}

/// [`write_logger_csv`] in `unit`, declared at the end of every pair column (`pair_0@25.3m [kN]`,
/// `pair_0@25.3m@left [kN]`): read back, the samples are the record's to the rounding of the
/// division by the unit.
pub fn write_logger_csv_in(signals: &Signals, unit: CsvUnit) -> String {
    write_csv(signals, Some(unit))
}

fn write_csv(signals: &Signals, unit: Option<CsvUnit>) -> String {
    let rows = signals
        .pairs
        .iter()
        .map(|p| p.load_n.len())
        .min()
        .unwrap_or(0);
    let per_unit = unit.unwrap_or_default().newtons();
    let suffix = unit.map_or(String::new(), |u| format!(" [{}]", u.symbol()));
    let mut out = String::with_capacity((rows + 1) * (signals.pairs.len() + 1) * 12);
    out.push_str(TIME_COLUMN);
    let mut per_rail = [0usize; 2];
    for (p, pair) in signals.pairs.iter().enumerate() {
        match pair.rail {
            None => out.push_str(&format!(",pair_{p}@{}m{suffix}", pair.x_m)),
            Some(r) => {
                let q = per_rail[r.index()];
                per_rail[r.index()] += 1;
                out.push_str(&format!(",pair_{q}@{}m@{}{suffix}", pair.x_m, r.as_str()));
            }
        }
    }
    out.push('\n');
    use std::fmt::Write;
    for i in 0..rows {
        let t = signals.t0_s + i as f64 / signals.sample_rate_hz;
        let _ = write!(out, "{t}");
        for pair in &signals.pairs {
            let _ = write!(out, ",{}", pair.load_n[i] / per_unit);
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use railwim_model::site::SiteInput;

    /// A record at the default six-pair site: 2000 samples at `rate`, every pair a 100 kN pulse
    /// (in kN when `kn`) of 20 samples at a time shifted by pair, in columns named with `unit`.
    fn csv(rate: f64, kn: bool, unit: &str) -> String {
        let mut out = String::from(TIME_COLUMN);
        for p in 0..6 {
            out.push_str(&format!(",pair_{p}{unit}"));
        }
        out.push('\n');
        for i in 0..2000 {
            out.push_str(&format!("{}", i as f64 / rate));
            for p in 0..6 {
                let on = (900 + 10 * p..920 + 10 * p).contains(&i);
                let v = if on { 100_000.0 } else { 0.0 };
                out.push_str(&format!(",{}", if kn { v / 1000.0 } else { v }));
            }
            out.push('\n');
        }
        out
    }

    fn site() -> Site {
        Site::from_input(&SiteInput::default()).expect("the default site")
    }

    #[test]
    fn a_site_logger_in_kn_reads_columns_without_a_unit_in_kn() {
        let kn = LoggerInfo {
            unit: Some(CsvUnit::Kilonewton),
            ..LoggerInfo::default()
        };
        let s = parse_site_logger_csv(&csv(5000.0, true, ""), &site(), &kn).expect("read");
        let newtons = parse_logger_csv(&csv(5000.0, false, ""), &site()).expect("read");
        assert_eq!(s, newtons);
        // The same kN values read as newtons by a site that says nothing: not a railway record.
        let e = parse_logger_csv(&csv(5000.0, true, ""), &site()).unwrap_err();
        assert_eq!(e.field, "csv.header", "{e:?}");
        // A column that declares another unit than the site's logger is refused, named.
        let e = parse_site_logger_csv(&csv(5000.0, false, " [N]"), &site(), &kn).unwrap_err();
        assert_eq!(e.field, "csv.header[1]", "{e:?}");
        assert!(e.message.contains("logger.unit"), "{e:?}");
        // A column that declares the site's unit is read as declared.
        let declared = parse_site_logger_csv(&csv(5000.0, true, " [kN]"), &site(), &kn);
        assert_eq!(declared.expect("read"), newtons);
    }

    #[test]
    fn a_site_logger_is_an_object_of_known_fields() {
        let read = |v: serde_json::Value| serde_json::from_value::<LoggerInfo>(v);
        assert!(read(serde_json::json!([null, null])).is_err());
        assert!(read(serde_json::json!({"lowpass": 250})).is_err());
        let l = read(serde_json::json!({"unit": "kN", "lowpass_hz": 250.0})).expect("read");
        assert_eq!(l.unit, Some(CsvUnit::Kilonewton));
        assert_eq!(l.lowpass_hz, Some(250.0));
        assert_eq!(
            read(serde_json::json!({})).expect("empty"),
            LoggerInfo::default()
        );
    }

    #[test]
    fn a_record_at_another_rate_than_the_site_logger_is_refused_naming_the_times() {
        let at = |r: f64| LoggerInfo {
            sample_rate_hz: Some(r),
            ..LoggerInfo::default()
        };
        let text = csv(2000.0, false, "");
        let s = parse_site_logger_csv(&text, &site(), &at(2000.0)).expect("read");
        assert!((s.sample_rate_hz - 2000.0).abs() < 1e-6);
        let e = parse_site_logger_csv(&text, &site(), &at(5000.0)).unwrap_err();
        assert_eq!(e.field, "csv.t_s", "{e:?}");
        assert!(e.message.contains("5000 Hz"), "{e:?}");
    }
}
