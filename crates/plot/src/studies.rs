//! The studies' pictures (docs/plots.md "Study pictures"), drawn from a stored report as it is:
//! - the sensitivity study's dynamic load against speed, one panel per train and one line per
//!   track class (the paper's Figures 5–10): each point the mean over the cell's other factors
//!   (contact, railpads) and profiles, its whisker their minimum to maximum, the static load
//!   dashed;
//! - the layout study's half-width against the number of pairs: every layout a point (its family
//!   by colour), the best of each number of pairs joined, the target and the every-crib
//!   half-width as lines, the cheapest layout ringed.

use std::collections::HashMap;
use std::collections::hash_map::Entry;

use super::{Area, FONT_PX, Scale, Size, Svg, px, tick_target, ticks};
use railwim_model::InvalidInput;
use railwim_wim::study::StudyReport;
use railwim_wim::study::layout::LayoutReport;
use railwim_wim::study::sensitivity::SensitivityReport;

/// A study's picture: the one its kind has.
pub fn study_plot(report: &StudyReport, size: Size) -> Result<String, InvalidInput> {
    match report {
        StudyReport::Sensitivity(r) => sensitivity_speed(r, size),
        StudyReport::Layout(r) => layout_half_widths(r, size),
    }
}

/// Colours of the track classes 1 to 9 (then repeating).
const CLASS_COLOURS: [&str; 9] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#17becf",
];

fn class_colour(class: u8) -> &'static str {
    CLASS_COLOURS[usize::from(class.saturating_sub(1)) % CLASS_COLOURS.len()]
}

/// One point of the speed plot: a train, class and speed, over the rows of that cell.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedPoint {
    pub train: String,
    pub track_class: u8,
    pub speed_mps: f64,
    pub mean_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// Rows (cells × profiles) the point stands for.
    pub rows: usize,
}

/// The speed plot's points, trains in the order they first appear, then class, then speed.
pub fn speed_points(report: &SensitivityReport) -> Vec<SpeedPoint> {
    // Each row finds its cell by key (a sensitivity report has up to 50,000 rows), and the point
    // carries its train's place in the order of first appearance for the sort.
    let mut trains: Vec<&str> = Vec::new();
    let mut cell: HashMap<(usize, u8, u64), usize> = HashMap::new();
    let mut out: Vec<(usize, SpeedPoint)> = Vec::new();
    for r in &report.rows {
        let train = match trains.iter().position(|t| *t == r.train_name) {
            Some(i) => i,
            None => {
                trains.push(&r.train_name);
                trains.len() - 1
            }
        };
        match cell.entry((train, r.track_class, r.speed_mps.to_bits())) {
            Entry::Occupied(e) => {
                let p = &mut out[*e.get()].1;
                p.mean_n += r.dynamic_load_n;
                p.min_n = p.min_n.min(r.dynamic_load_n);
                p.max_n = p.max_n.max(r.dynamic_load_n);
                p.rows += 1;
            }
            Entry::Vacant(e) => {
                e.insert(out.len());
                out.push((
                    train,
                    SpeedPoint {
                        train: r.train_name.clone(),
                        track_class: r.track_class,
                        speed_mps: r.speed_mps,
                        mean_n: r.dynamic_load_n,
                        min_n: r.dynamic_load_n,
                        max_n: r.dynamic_load_n,
                        rows: 1,
                    },
                ));
            }
        }
    }
    out.sort_by(|(ta, a), (tb, b)| {
        (ta, a.track_class)
            .cmp(&(tb, b.track_class))
            .then(a.speed_mps.total_cmp(&b.speed_mps))
    });
    out.into_iter()
        .map(|(_, mut p)| {
            p.mean_n /= p.rows as f64;
            p
        })
        .collect()
}

/// The room the legend's two lines take at the foot (px).
/// The room the legend's two lines take at the foot (px).
const LEGEND_PX: f64 = 2.0 * FONT_PX + 16.0;

/// The picture's width and height, and the area under its heading and above its legend.
fn picture_area(size: Size) -> (f64, f64, Area) {
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    let whole = Area {
        x: 0.0,
        y: FONT_PX + 12.0,
        w,
        h: h - FONT_PX - 12.0 - LEGEND_PX,
    };
    (w, h, whole)
}

/// A panel's two scales and their ticks, over the values from `x` and `y` (lo, hi).
fn panel_scales(area: Area, x: (f64, f64), y: (f64, f64)) -> (Scale, Ticks, Scale, Ticks) {
    let (x_domain, x_ticks) = ticks(x.0, x.1, tick_target(area.w));
    let (y_domain, y_ticks) = ticks(y.0, y.1, tick_target(area.h));
    (
        Scale::new(x_domain, (area.x, area.x + area.w)),
        x_ticks,
        Scale::new(y_domain, (area.y + area.h, area.y)),
        y_ticks,
    )
}

/// An axis' ticks: value and label.
type Ticks = Vec<(f64, String)>;

/// The smallest and largest of `values` (∞, −∞ for none).
fn extent(values: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |a, (lo, hi)| {
        (a.0.min(lo), a.1.max(hi))
    })
}

/// A legend's colour swatch at `lx` on the line `ly`, its `data-class` if it stands for a track
/// class, then its name.
fn legend_swatch(svg: &mut Svg, (lx, ly): (f64, f64), colour: &str, class: Option<u8>, name: &str) {
    let mut attrs = vec![("class", "legend-swatch".to_string())];
    attrs.extend(class.map(|c| ("data-class", c.to_string())));
    attrs.extend([
        ("x", px(lx)),
        ("y", px(ly - 9.0)),
        ("width", "10".into()),
        ("height", "10".into()),
        ("fill", colour.into()),
    ]);
    svg.element("rect", &attrs);
    svg.text(lx + 13.0, ly, "start", name, &[("class", "legend".into())]);
}

/// The legend's second line: what the marks are.
fn legend_note(svg: &mut Svg, h: f64, text: &str) {
    svg.text(8.0, h - 6.0, "start", text, &[("class", "legend".into())]);
}

/// Dynamic load against speed per class, one panel per train (kN).
pub fn sensitivity_speed(report: &SensitivityReport, size: Size) -> Result<String, InvalidInput> {
    let points = speed_points(report);
    if points.is_empty() {
        return Err(InvalidInput::new("result", "the study has no rows to draw"));
    }
    let mut trains: Vec<&str> = Vec::new();
    for p in &points {
        if !trains.contains(&p.train.as_str()) {
            trains.push(&p.train);
        }
    }
    let mut classes: Vec<u8> = points.iter().map(|p| p.track_class).collect();
    classes.sort_unstable();
    classes.dedup();
    let mut svg = Svg::new(
        size,
        &format!(
            "Sensitivity study: dynamic load against speed per track class ({} profile{} per cell)",
            report.profiles,
            if report.profiles == 1 { "" } else { "s" }
        ),
    );
    let (w, h, whole) = picture_area(size);
    let cols = ((w / 420.0).floor() as usize).clamp(1, trains.len());
    for (t, area) in whole.grid(trains.len(), cols).into_iter().enumerate() {
        let train = trains[t];
        let here: Vec<&SpeedPoint> = points.iter().filter(|p| p.train == train).collect();
        let static_n = report
            .rows
            .iter()
            .find(|r| r.train_name == train)
            .map(|r| r.static_load_n);
        train_panel(
            &mut svg,
            (t, area.inner()),
            train,
            &here,
            static_n,
            &classes,
        );
    }
    sensitivity_legend(&mut svg, h, &classes);
    Ok(svg.finish())
}

/// Panel `t` of the speed plot: one train's points, a line per track class, its static load.
fn train_panel(
    svg: &mut Svg,
    (t, area): (usize, Area),
    train: &str,
    here: &[&SpeedPoint],
    static_n: Option<f64>,
    classes: &[u8],
) {
    let speeds = extent(here.iter().map(|p| (p.speed_mps, p.speed_mps)));
    let (mut lo, mut hi) = extent(here.iter().map(|p| (p.min_n / 1000.0, p.max_n / 1000.0)));
    if let Some(q) = static_n {
        lo = lo.min(q / 1000.0);
        hi = hi.max(q / 1000.0);
    }
    let (x, x_ticks, y, y_ticks) = panel_scales(area, speeds, (lo, hi));
    svg.panel_title(area, train);
    svg.axes(
        area,
        &x,
        &x_ticks,
        "speed (m/s)",
        &y,
        &y_ticks,
        "dynamic load per axle (kN)",
    );
    if let Some(q) = static_n {
        svg.line(
            (area.x, y.map(q / 1000.0)),
            (area.x + area.w, y.map(q / 1000.0)),
            &[
                ("class", "static".into()),
                ("data-panel", t.to_string()),
                ("data-value-kn", (q / 1000.0).to_string()),
                ("stroke", "#333".into()),
                ("stroke-dasharray", "5 3".into()),
            ],
        );
    }
    for &c in classes {
        let line: Vec<&SpeedPoint> = here
            .iter()
            .copied()
            .filter(|p| p.track_class == c)
            .collect();
        if !line.is_empty() {
            class_line(svg, t, c, &line, (&x, &y));
        }
    }
}

/// Track class `c`'s line of panel `t`: its points' means joined, each point with its whisker.
fn class_line(svg: &mut Svg, t: usize, c: u8, line: &[&SpeedPoint], (x, y): (&Scale, &Scale)) {
    let colour = class_colour(c);
    svg.polyline(
        &line
            .iter()
            .map(|p| (x.map(p.speed_mps), y.map(p.mean_n / 1000.0)))
            .collect::<Vec<_>>(),
        &[
            ("class", "class-line".into()),
            ("data-panel", t.to_string()),
            ("data-class", c.to_string()),
            ("stroke", colour.into()),
            ("stroke-width", "1.5".into()),
        ],
    );
    for p in line {
        let xp = x.map(p.speed_mps);
        if p.max_n > p.min_n {
            svg.line(
                (xp, y.map(p.min_n / 1000.0)),
                (xp, y.map(p.max_n / 1000.0)),
                &[
                    ("class", "spread".into()),
                    ("stroke", colour.into()),
                    ("stroke-width", "1".into()),
                ],
            );
        }
        svg.element(
            "circle",
            &[
                ("class", "point".into()),
                ("data-panel", t.to_string()),
                ("data-train", p.train.clone()),
                ("data-class", c.to_string()),
                ("data-speed-mps", p.speed_mps.to_string()),
                ("data-mean-kn", (p.mean_n / 1000.0).to_string()),
                ("data-min-kn", (p.min_n / 1000.0).to_string()),
                ("data-max-kn", (p.max_n / 1000.0).to_string()),
                ("data-rows", p.rows.to_string()),
                ("cx", px(xp)),
                ("cy", px(y.map(p.mean_n / 1000.0))),
                ("r", "3".into()),
                ("fill", colour.into()),
            ],
        );
    }
}

/// The speed plot's legend: a swatch per class, then what the marks are.
fn sensitivity_legend(svg: &mut Svg, h: f64, classes: &[u8]) {
    let ly = h - 10.0 - FONT_PX;
    let mut lx = 8.0;
    svg.text(
        lx,
        ly,
        "start",
        "track class:",
        &[("class", "legend".into())],
    );
    lx += 80.0;
    for &c in classes {
        legend_swatch(svg, (lx, ly), class_colour(c), Some(c), &c.to_string());
        lx += 30.0;
    }
    legend_note(
        svg,
        h,
        "dot: mean; whisker: min–max over contact, railpads, profiles; dashed: static load",
    );
}

/// The layout families grouped for colour: (name, colour).
const GROUPS: [(&str, &str); 4] = [
    ("consecutive", "#1f77b4"),
    ("every m cribs", "#ff7f0e"),
    ("clusters", "#2ca02c"),
    ("spread over the extent", "#9467bd"),
];

/// The layout that sees every strike of a wheel flat (docs/studies.md "Tread coverage"): its own
/// colour, in the legend only when the study has it.
const EVERY_STRIKE: (&str, &str) = ("sees every strike", "#8c564b");

fn family_group(family: &str) -> (&'static str, &'static str) {
    if family.starts_with(EVERY_STRIKE.0) {
        return EVERY_STRIKE;
    }
    let i = if family.starts_with("every") {
        1
    } else if family.contains("clusters") {
        2
    } else if family.starts_with("spread") {
        3
    } else {
        0
    };
    GROUPS[i]
}

/// A share as drawn: per cent.
fn pct(v: f64) -> f64 {
    100.0 * v
}

/// Half-width against the number of pairs (% of the static axle load).
pub fn layout_half_widths(report: &LayoutReport, size: Size) -> Result<String, InvalidInput> {
    if report.layouts.is_empty() {
        return Err(InvalidInput::new(
            "result",
            "the study has no layouts to draw",
        ));
    }
    let speeds = report
        .speeds_mps
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let mut svg = Svg::new(
        size,
        &format!(
            "Layout study: {}, class {}, {speeds} m/s: half-width against the number of pairs",
            report.vehicle, report.track_class
        ),
    );
    let (_, h, whole) = picture_area(size);
    let area = whole.inner();
    let every_crib = report
        .dynamics
        .iter()
        .map(|d| d.every_crib_half_width_rel)
        .fold(f64::NEG_INFINITY, f64::max);
    let n_max = report.layouts.iter().map(|r| r.pairs).max().unwrap_or(1);
    let hi = report
        .layouts
        .iter()
        .map(|r| r.half_width_rel)
        .chain([report.target_half_width_rel])
        .chain(every_crib.is_finite().then_some(every_crib))
        .fold(0.0f64, f64::max);
    let (x, x_ticks, y, y_ticks) = panel_scales(area, (0.0, f64::from(n_max)), (0.0, pct(hi)));
    svg.axes(
        area,
        &x,
        &x_ticks,
        "gauge pairs",
        &y,
        &y_ticks,
        &format!(
            "half-width at {} % (% of the axle load)",
            100.0 * report.confidence
        ),
    );
    // The target's label at the left end, the every-crib one at the right: the two lines are
    // often close.
    level_line(
        &mut svg,
        (area, &y),
        ("target", report.target_half_width_rel),
        ("#d62728", "6 3"),
        true,
        &format!("target {:.2} %", pct(report.target_half_width_rel)),
    );
    if every_crib.is_finite() {
        level_line(
            &mut svg,
            (area, &y),
            ("every-crib", every_crib),
            ("#555", "2 3"),
            false,
            &format!("a pair in every crib {:.2} %", pct(every_crib)),
        );
    }
    layout_marks(&mut svg, report, (&x, &y));
    layout_legend(&mut svg, h, report);
    Ok(svg.finish())
}

/// A horizontal line across the area at `value` (a share), its label at the left or right end.
fn level_line(
    svg: &mut Svg,
    (area, y): (Area, &Scale),
    (class, value): (&str, f64),
    (colour, dash): (&str, &str),
    left: bool,
    label: &str,
) {
    let yp = y.map(pct(value));
    svg.line(
        (area.x, yp),
        (area.x + area.w, yp),
        &[
            ("class", class.into()),
            ("data-value-pct", pct(value).to_string()),
            ("stroke", colour.into()),
            ("stroke-dasharray", dash.into()),
        ],
    );
    let (x, anchor) = if left {
        (area.x + 4.0, "start")
    } else {
        (area.x + area.w - 4.0, "end")
    };
    svg.text(
        x,
        yp - 4.0,
        anchor,
        label,
        &[("class", format!("{class}-label")), ("fill", colour.into())],
    );
}

/// The layouts: the best of each number of pairs joined, every layout a point, the cheapest
/// ringed.
fn layout_marks(svg: &mut Svg, report: &LayoutReport, (x, y): (&Scale, &Scale)) {
    let mut best: Vec<(u32, f64)> = Vec::new();
    for r in &report.layouts {
        match best.iter_mut().find(|(n, _)| *n == r.pairs) {
            Some(b) => b.1 = b.1.min(r.half_width_rel),
            None => best.push((r.pairs, r.half_width_rel)),
        }
    }
    best.sort_by_key(|b| b.0);
    svg.polyline(
        &best
            .iter()
            .map(|&(n, v)| (x.map(f64::from(n)), y.map(pct(v))))
            .collect::<Vec<_>>(),
        &[
            ("class", "best".into()),
            ("stroke", "#333".into()),
            ("stroke-width", "1.5".into()),
        ],
    );
    for r in &report.layouts {
        let (_, colour) = family_group(&r.family);
        let mut attrs = vec![
            ("class", "layout".into()),
            ("data-pairs", r.pairs.to_string()),
            ("data-family", r.family.clone()),
            ("data-gap-m", r.gap_m.to_string()),
            ("data-half-width-pct", pct(r.half_width_rel).to_string()),
            ("data-coverage", r.coverage.to_string()),
            ("cx", px(x.map(f64::from(r.pairs)))),
            ("cy", px(y.map(pct(r.half_width_rel)))),
            ("r", "2.5".into()),
            ("fill", colour.into()),
            ("fill-opacity", "0.7".into()),
        ];
        if let Some(t) = r.tread_covered {
            attrs.push(("data-tread-covered", t.to_string()));
        }
        svg.element("circle", &attrs);
    }
    if let Some(c) = &report.cheapest {
        svg.element(
            "circle",
            &[
                ("class", "cheapest".into()),
                ("data-pairs", c.pairs.to_string()),
                ("data-half-width-pct", pct(c.half_width_rel).to_string()),
                ("cx", px(x.map(f64::from(c.pairs)))),
                ("cy", px(y.map(pct(c.half_width_rel)))),
                ("r", "7".into()),
                ("fill", "none".into()),
                ("stroke", "#d62728".into()),
                ("stroke-width", "2".into()),
            ],
        );
    }
}

/// The layout plot's legend: a swatch per family group, then what the line and the ring are.
fn layout_legend(svg: &mut Svg, h: f64, report: &LayoutReport) {
    let ly = h - 10.0 - FONT_PX;
    let mut lx = 8.0;
    let every_strike = report
        .layouts
        .iter()
        .any(|r| family_group(&r.family) == EVERY_STRIKE);
    for (name, colour) in GROUPS
        .into_iter()
        .chain(every_strike.then_some(EVERY_STRIKE))
    {
        legend_swatch(svg, (lx, ly), colour, None, name);
        lx += 13.0 + 7.0 * name.len() as f64 + 12.0;
    }
    let cheapest = match &report.cheapest {
        Some(c) => format!(
            "ring: cheapest, {} pairs ({}), {:.2} %",
            c.pairs,
            c.family,
            pct(c.half_width_rel)
        ),
        None => "no layout reaches the target".into(),
    };
    legend_note(
        svg,
        h,
        &format!("line: the best of each number of pairs; {cheapest}"),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testing::{axis, by_class, num, parse, texts};
    use super::*;
    use railwim_wim::study::layout::{LayoutRow, SpeedDynamics};
    use railwim_wim::study::sensitivity::{ContactLevel, SensitivityRow, SensitivitySpec};

    fn row(
        train: &str,
        class: u8,
        speed: f64,
        load_n: f64,
        contact: ContactLevel,
    ) -> SensitivityRow {
        SensitivityRow {
            speed_mps: speed,
            track_class: class,
            train: if train == "alfa-pendular" { 0.0 } else { 1.0 },
            contact: 0.0,
            railpad_stiffness_kn_per_mm: 100.0,
            railpad_damping_kns_per_m: 20.0,
            dynamic_load_n: load_n,
            profile: 0,
            train_name: train.into(),
            contact_level: contact,
            contact_stiffness_kn_per_m: 1.0e6,
            static_load_n: if train == "alfa-pendular" {
                130_000.0
            } else {
                90_000.0
            },
            axle_dynamic_loads_n: vec![load_n],
        }
    }

    /// Two trains, classes 4 and 7, speeds 10 and 30 m/s, two contact levels per cell whose loads
    /// differ by 2 kN: every point's mean, minimum and maximum are known.
    fn sensitivity() -> SensitivityReport {
        let mut rows = Vec::new();
        for (train, q) in [("alfa-pendular", 130_000.0), ("freight-wagon", 90_000.0)] {
            for class in [4u8, 7] {
                for speed in [10.0, 30.0] {
                    // Rougher (lower) class and faster: a larger dynamic increment.
                    let dyn_n = q + 100.0 * speed * f64::from(10 - class);
                    rows.push(row(train, class, speed, dyn_n - 1000.0, ContactLevel::Est));
                    rows.push(row(
                        train,
                        class,
                        speed,
                        dyn_n + 1000.0,
                        ContactLevel::DinPlus,
                    ));
                }
            }
        }
        SensitivityReport {
            factors: vec![],
            variables: vec![],
            cells: rows.len(),
            rows,
            correlation: vec![],
            paper_correlation: vec![],
            encoding: vec![],
            definition: String::new(),
            profiles: 1,
            seed: 0,
            generator: String::new(),
            spec: SensitivitySpec::default(),
            warnings: vec![],
        }
    }

    #[test]
    fn points_are_the_cells_in_the_trains_first_order_then_class_then_speed() {
        // The rows reversed, then taken with a stride of 5 (coprime to their 16): the freight
        // wagon appears first, and no cell's two rows are next to each other.
        let mut report = sensitivity();
        report.rows.reverse();
        let n = report.rows.len();
        assert_eq!(n, 16);
        report.rows = (0..n).map(|i| report.rows[i * 5 % n].clone()).collect();
        let points = speed_points(&report);
        let keys: Vec<(&str, u8, f64)> = points
            .iter()
            .map(|p| (p.train.as_str(), p.track_class, p.speed_mps))
            .collect();
        let mut want = Vec::new();
        for train in ["freight-wagon", "alfa-pendular"] {
            for class in [4u8, 7] {
                for speed in [10.0, 30.0] {
                    want.push((train, class, speed));
                }
            }
        }
        assert_eq!(keys, want);
        for p in &points {
            let q = if p.train == "alfa-pendular" {
                130_000.0
            } else {
                90_000.0
            };
            let expected = q + 100.0 * p.speed_mps * f64::from(10 - p.track_class);
            assert_eq!(p.rows, 2);
            assert!((p.mean_n - expected).abs() < 1e-9, "{p:?}");
            assert_eq!((p.min_n, p.max_n), (expected - 1000.0, expected + 1000.0));
        }
    }

    #[test]
    fn each_speed_point_sits_at_its_mean_with_its_whisker_and_the_static_load_dashed() {
        let report = sensitivity();
        let svg = sensitivity_speed(&report, Size::new(600, 500).unwrap()).unwrap();
        let doc = parse(&svg);
        let points = by_class(&doc, "point");
        assert_eq!(points.len(), 2 * 2 * 2, "trains × classes × speeds");
        for p in &points {
            let panel = num(p, "data-panel") as usize;
            let (speed, class) = (num(p, "data-speed-mps"), num(p, "data-class"));
            let q = if panel == 0 { 130.0 } else { 90.0 };
            let expected = q + 0.1 * speed * (10.0 - class);
            assert!((num(p, "data-mean-kn") - expected).abs() < 1e-9, "{p:?}");
            assert!((num(p, "data-min-kn") - (expected - 1.0)).abs() < 1e-9);
            assert!((num(p, "data-max-kn") - (expected + 1.0)).abs() < 1e-9);
            assert_eq!(num(p, "data-rows"), 2.0);
            let x = axis(&doc, "xtick", panel, "x1");
            let y = axis(&doc, "ytick", panel, "y1");
            assert!((num(p, "cx") - x(speed)).abs() < 0.02, "{p:?}");
            assert!((num(p, "cy") - y(expected)).abs() < 0.02, "{p:?}");
        }
        // The rougher class lies above at the same speed (a smaller y in pixels).
        let cy = |panel: &str, class: &str, speed: &str| {
            points
                .iter()
                .find(|p| {
                    p.attribute("data-panel") == Some(panel)
                        && p.attribute("data-class") == Some(class)
                        && p.attribute("data-speed-mps") == Some(speed)
                })
                .map(|p| num(p, "cy"))
                .expect("the point")
        };
        assert!(cy("0", "4", "30") < cy("0", "7", "30"));
        // One line per train and class, one whisker per point, the static loads dashed.
        assert_eq!(by_class(&doc, "class-line").len(), 4);
        assert_eq!(by_class(&doc, "spread").len(), 8);
        let statics = by_class(&doc, "static");
        assert_eq!(statics.len(), 2);
        for s in &statics {
            let panel = num(s, "data-panel") as usize;
            let q = num(s, "data-value-kn");
            assert_eq!(q, if panel == 0 { 130.0 } else { 90.0 });
            assert!((num(s, "y1") - axis(&doc, "ytick", panel, "y1")(q)).abs() < 0.02);
        }
        let t = texts(&doc);
        for label in [
            "speed (m/s)",
            "dynamic load per axle (kN)",
            "alfa-pendular",
            "freight-wagon",
        ] {
            assert!(t.iter().any(|s| s == label), "{label} in {t:?}");
        }
        assert_eq!(by_class(&doc, "legend-swatch").len(), 2, "classes 4 and 7");
    }

    fn layout_row(pairs: u32, family: &str, half: f64) -> LayoutRow {
        LayoutRow {
            pairs,
            family: family.into(),
            cribs: (0..pairs).collect(),
            positions_m: vec![],
            extent_m: 0.0,
            gap_m: 0.25,
            half_width_rel: half,
            predicted_half_width_rel: half,
            analytic_half_width_rel: half,
            coverage: 0.95,
            intervals: 100,
            reaches_target: half <= 0.02,
            tread_covered: Some(0.1),
        }
    }

    fn layout(cheapest: bool) -> LayoutReport {
        let layouts = vec![
            layout_row(1, "consecutive", 0.060),
            layout_row(2, "consecutive", 0.045),
            layout_row(2, "every 5 cribs", 0.035),
            layout_row(4, "2 clusters 12 cribs apart", 0.018),
            layout_row(4, "consecutive", 0.040),
            layout_row(6, "spread over the extent", 0.016),
        ];
        LayoutReport {
            vehicle: "freight-wagon".into(),
            track_class: 6,
            speeds_mps: vec![15.0],
            target_half_width_rel: 0.02,
            confidence: 0.95,
            profiles: 50,
            trials: 200,
            sleeper_spacing_m: 0.6,
            dynamics: vec![SpeedDynamics {
                speed_mps: 15.0,
                dominant_frequency_hz: 2.0,
                dominant_wavelength_m: 7.5,
                one_pair_std_rel: 0.03,
                every_crib_half_width_rel: 0.012,
                correlation: vec![],
            }],
            cheapest: cheapest.then(|| layouts[3].clone()),
            layouts,
            wheel_radius_m: 0.46,
            every_strike: vec![],
            limit: None,
        }
    }

    #[test]
    fn each_layout_sits_at_its_pairs_and_half_width_and_the_cheapest_is_ringed() {
        let report = layout(true);
        let svg = layout_half_widths(&report, Size::new(600, 400).unwrap()).unwrap();
        let doc = parse(&svg);
        let x = axis(&doc, "xtick", 0, "x1");
        let y = axis(&doc, "ytick", 0, "y1");
        let marks = by_class(&doc, "layout");
        assert_eq!(marks.len(), report.layouts.len());
        for (m, r) in marks.iter().zip(&report.layouts) {
            assert_eq!(num(m, "data-pairs"), f64::from(r.pairs));
            assert_eq!(m.attribute("data-family"), Some(r.family.as_str()));
            let pct = 100.0 * r.half_width_rel;
            assert!((num(m, "data-half-width-pct") - pct).abs() < 1e-9);
            assert!((num(m, "cx") - x(f64::from(r.pairs))).abs() < 0.02, "{m:?}");
            assert!((num(m, "cy") - y(pct)).abs() < 0.02, "{m:?}");
        }
        // The best of each number of pairs: 6.0, 3.5, 1.8, 1.6 % at 1, 2, 4, 6 pairs.
        let best = by_class(&doc, "best");
        assert_eq!(best.len(), 1);
        let pts: Vec<(f64, f64)> = best[0]
            .attribute("points")
            .unwrap_or("")
            .split(' ')
            .filter_map(|p| p.split_once(','))
            .map(|(a, b)| (a.parse().unwrap_or(f64::NAN), b.parse().unwrap_or(f64::NAN)))
            .collect();
        let expected = [(1.0, 6.0), (2.0, 3.5), (4.0, 1.8), (6.0, 1.6)];
        assert_eq!(pts.len(), expected.len());
        for ((px_, py_), (n, v)) in pts.iter().zip(expected) {
            assert!((px_ - x(n)).abs() < 0.02 && (py_ - y(v)).abs() < 0.02);
        }
        // The target and the every-crib half-width at their values; the cheapest ringed on its
        // point, and below the target line (a larger y is lower: below means a larger y).
        let target = &by_class(&doc, "target")[0];
        assert!((num(target, "y1") - y(2.0)).abs() < 0.02);
        let every = &by_class(&doc, "every-crib")[0];
        assert!((num(every, "y1") - y(1.2)).abs() < 0.02);
        let ring = &by_class(&doc, "cheapest")[0];
        assert_eq!(num(ring, "data-pairs"), 4.0);
        assert!((num(ring, "cy") - y(1.8)).abs() < 0.02);
        assert!(num(ring, "cy") > num(target, "y1"));
        let t = texts(&doc);
        assert!(t.iter().any(|s| s == "gauge pairs"), "{t:?}");
        assert!(t.iter().any(|s| s.contains("cheapest, 4 pairs")), "{t:?}");
        // Without a cheapest layout no ring is drawn, and the legend says so.
        let svg = layout_half_widths(&layout(false), Size::new(600, 400).unwrap()).unwrap();
        let doc = parse(&svg);
        assert!(by_class(&doc, "cheapest").is_empty());
        assert!(
            texts(&doc)
                .iter()
                .any(|s| s.contains("no layout reaches the target"))
        );
    }

    #[test]
    fn an_empty_report_is_refused_not_drawn_blank() {
        let mut s = sensitivity();
        s.rows.clear();
        assert_eq!(
            sensitivity_speed(&s, Size::default()).unwrap_err().field,
            "result"
        );
        let mut l = layout(false);
        l.layouts.clear();
        assert_eq!(
            layout_half_widths(&l, Size::default()).unwrap_err().field,
            "result"
        );
    }
}
