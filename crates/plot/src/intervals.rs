//! An estimate's or a train's intervals: per axle a bar from `min_n` to `max_n` with a tick at
//! `estimate_n`; where the passage was simulated, the simulated static load as a ring; the line
//! category's EN 15528 axle-load limit as a horizontal line; and for a train one bar per vehicle
//! (its total), the vehicles over the limit and possibly over it marked by colour and by a text
//! label. A two-rail estimate adds a panel of side-to-side ratios ΔQ/(Q_L + Q_R), per axle for
//! one vehicle and per vehicle for a train, against the wheel-load ratio limit, the badly loaded
//! marked the same way (docs/plots.md). An axle whose wheel-flat impact was seen carries a
//! triangle at the top of its slot coloured by the impact's alarm, its peak and flat length with
//! their intervals in its `<title>`.

use super::{Area, FONT_PX, Scale, Size, Svg, px, tick_target, ticks};
use railwim_wim::estimate::{AxleEstimate, Estimate, LimitStatus, SideToSide};
use railwim_wim::flats::detect::{ImpactAlarm, ImpactEstimate};
use railwim_wim::train::TrainEstimate;

/// The colour of a seen impact's mark by its alarm: `stop` dark magenta, `plan` amber (both
/// filled), seen below the plan limit grey and hollow; an axle not seen has no mark.
pub fn flat_colour(alarm: ImpactAlarm) -> &'static str {
    match alarm {
        ImpactAlarm::Stop => "#8e0152",
        ImpactAlarm::Plan => "#d9a400",
        ImpactAlarm::None => "#666666",
    }
}

/// The alarm as JSON spells it: serde's.
pub(crate) fn alarm_name(alarm: ImpactAlarm) -> &'static str {
    railwim_model::variant::variant_name(&alarm)
}

/// A seen impact as drawn: its alarm, its numbers (for the `data-…` attributes) and its hover text.
#[derive(Debug, Clone, PartialEq)]
struct FlatMark {
    alarm: ImpactAlarm,
    peak_n: f64,
    peak_min_n: Option<f64>,
    peak_max_n: Option<f64>,
    length_m: Option<f64>,
    title: String,
}

impl FlatMark {
    /// The mark of an axle's impact, `None` when none was seen; `who` names the axle for people
    /// ("axle 3", "vehicle 2 (freight-wagon), axle 1").
    fn of(impact: Option<&ImpactEstimate>, who: &str) -> Option<Self> {
        let i = impact.filter(|i| i.seen)?;
        let peak_n = i.peak_n?;
        let kn = |v: f64| format!("{:.1}", v / 1000.0);
        let mm = |v: f64| format!("{:.0}", v * 1000.0);
        let peak = match (i.peak_min_n, i.peak_max_n) {
            (Some(lo), Some(hi)) => format!("peak {} kN ({}–{} kN)", kn(peak_n), kn(lo), kn(hi)),
            _ => format!("peak {} kN", kn(peak_n)),
        };
        let length = match (i.length_m, i.length_min_m, i.length_max_m) {
            (Some(l), Some(lo), Some(hi)) => {
                format!("flat {} mm ({}–{} mm)", mm(l), mm(lo), mm(hi))
            }
            (Some(l), _, _) => format!("flat {} mm", mm(l)),
            (None, Some(lo), Some(hi)) => {
                format!("flat beyond the table ({}–{} mm)", mm(lo), mm(hi))
            }
            _ => "flat length beyond the table's flats".to_string(),
        };
        let alarm = match i.alarm {
            ImpactAlarm::Stop => "alarm stop",
            ImpactAlarm::Plan => "alarm plan",
            ImpactAlarm::None => "below the plan limit (alarm none)",
        };
        Some(Self {
            alarm: i.alarm,
            peak_n,
            peak_min_n: i.peak_min_n,
            peak_max_n: i.peak_max_n,
            length_m: i.length_m,
            title: format!(
                "{who}: wheel flat seen, {alarm}; {peak}; {length}; tread covered {:.0} %",
                100.0 * i.tread_covered
            ),
        })
    }
}

/// How a bar is marked against the line's limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Within,
    PossiblyOver,
    Over,
}

impl Mark {
    fn of(status: Option<LimitStatus>) -> Self {
        match status {
            Some(LimitStatus::Over) => Self::Over,
            Some(LimitStatus::PossiblyOver) => Self::PossiblyOver,
            _ => Self::Within,
        }
    }

    fn colour(self) -> &'static str {
        match self {
            Self::Within => "#4a7fb5",
            Self::PossiblyOver => "#e08214",
            Self::Over => "#c2281d",
        }
    }

    /// The text beside a marked bar of a load (`None` within the limit).
    pub fn label(self) -> Option<&'static str> {
        self.label_in(Quantity::Load)
    }

    /// The text beside a marked bar of `quantity` (`None` within the limit).
    fn label_in(self, quantity: Quantity) -> Option<&'static str> {
        match (self, quantity) {
            (Self::Within, _) => None,
            (Self::PossiblyOver, Quantity::Load) => Some("possibly overloaded"),
            (Self::Over, Quantity::Load) => Some("overloaded"),
            (Self::PossiblyOver, Quantity::SideRatio) => Some("possibly badly loaded"),
            (Self::Over, Quantity::SideRatio) => Some("badly loaded"),
        }
    }

    fn short(self) -> Option<&'static str> {
        match self {
            Self::Within => None,
            Self::PossiblyOver => Some("?"),
            Self::Over => Some("!"),
        }
    }

    fn as_str(self) -> &'static str {
        match self {
            Self::Within => "within",
            Self::PossiblyOver => "possibly-over",
            Self::Over => "over",
        }
    }
}

/// What a simulated passage was loaded with, read from its document (a stored simulation, a
/// `simulate` output): the pictures' truth, drawn as rings.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
pub struct SimulatedLoads {
    /// Per axle (N).
    pub static_axle_loads_n: Vec<f64>,
    /// A two-rail passage's static wheel loads, per rail and axle (N).
    #[serde(default)]
    pub rails: Option<SimulatedRails>,
}

/// Every part optional: a passage of readings has `rails` without wheel loads, which is no truth
/// rather than a document the axles' truth is lost with.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
pub struct SimulatedRails {
    #[serde(default)]
    pub left: SimulatedRail,
    #[serde(default)]
    pub right: SimulatedRail,
}

#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
pub struct SimulatedRail {
    #[serde(default)]
    pub static_wheel_loads_n: Vec<f64>,
}

impl SimulatedLoads {
    /// The axle loads, when there is one per axle of an `axles`-axle estimate.
    fn axles(&self, axles: usize) -> Option<&[f64]> {
        Some(self.static_axle_loads_n.as_slice()).filter(|t| t.len() == axles)
    }

    /// The side-to-side ratio (ΣQ_L − ΣQ_R)/(ΣQ_L + ΣQ_R) over the axles `range`, when both
    /// rails have a wheel load for each of them.
    fn side_ratio(&self, range: std::ops::Range<usize>) -> Option<f64> {
        let r = self.rails.as_ref()?;
        let l: f64 = r.left.static_wheel_loads_n.get(range.clone())?.iter().sum();
        let rr: f64 = r.right.static_wheel_loads_n.get(range)?.iter().sum();
        Some((l - rr) / (l + rr)).filter(|v| v.is_finite())
    }
}

/// What a panel's bars are: static loads (N, drawn in kN) or side-to-side ratios ΔQ/(Q_L + Q_R)
/// (drawn in %).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quantity {
    Load,
    SideRatio,
}

impl Quantity {
    /// A value as drawn.
    fn scale(self, v: f64) -> f64 {
        match self {
            Self::Load => v / 1000.0,
            Self::SideRatio => 100.0 * v,
        }
    }

    /// The drawn unit in the marks' `data-…` attributes (`data-min-kn`, `data-min-pct`).
    fn attr(self) -> &'static str {
        match self {
            Self::Load => "kn",
            Self::SideRatio => "pct",
        }
    }
}

/// A horizontal limit line of a panel, in the bars' own unit (N, or a ratio), with its label.
#[derive(Debug, Clone, PartialEq)]
struct Limit {
    value: f64,
    label: String,
}

/// One bar of an interval panel (N, or a ratio in a side-to-side panel).
#[derive(Debug, Clone, PartialEq)]
struct Bar {
    estimate_n: f64,
    min_n: f64,
    max_n: f64,
    truth_n: Option<f64>,
    mark: Mark,
    /// A name written over the bar (a vehicle's).
    name: Option<String>,
    /// A seen wheel-flat impact of the axle.
    flat: Option<FlatMark>,
}

/// One bar per axle; an axle not weighed (`None`: a train's vehicle left unweighed) leaves its
/// slot empty. `who(i)` names axle i for people in a flat's hover text.
fn axle_bars<'a>(
    axles: impl IntoIterator<Item = Option<&'a AxleEstimate>>,
    truth_n: Option<&[f64]>,
    who: impl Fn(usize) -> String,
) -> Vec<Option<Bar>> {
    axles
        .into_iter()
        .enumerate()
        .map(|(i, a)| {
            a.map(|a| Bar {
                estimate_n: a.estimate_n,
                min_n: a.min_n,
                max_n: a.max_n,
                truth_n: truth_n.and_then(|t| t.get(i).copied()),
                mark: Mark::of(a.limit.as_ref().map(|l| l.status)),
                name: None,
                flat: FlatMark::of(a.impact.as_ref(), &who(i)),
            })
        })
        .collect()
}

/// Whether any bar carries a flat's mark (the legend then explains them).
fn any_flat(bars: &[Option<Bar>]) -> bool {
    bars.iter().flatten().any(|b| b.flat.is_some())
}

/// A side-to-side panel's slots, `None` when no slot has a difference (a lumped estimate: no
/// panel); a slot without one (a vehicle judged by a lumped calibration in a two-rail train) is
/// left empty.
fn some_sides(slots: Vec<Option<Bar>>) -> Option<Vec<Option<Bar>>> {
    slots.iter().any(Option::is_some).then_some(slots)
}

/// The axle-load limit of the estimate's line category, as its axles' checks carry it.
fn axle_limit<'a>(axles: impl IntoIterator<Item = &'a AxleEstimate>) -> Vec<Limit> {
    axles
        .into_iter()
        .find_map(|a| a.limit.as_ref())
        .map(|l| Limit {
            value: l.limit_n,
            label: format!(
                "EN 15528 {:?}: {:.1} t per axle ({:.1} kN)",
                l.category,
                l.limit_n / 1000.0 / railwim_wim::estimate::GRAVITY_MPS2,
                l.limit_n / 1000.0
            ),
        })
        .into_iter()
        .collect()
}

/// A side-to-side difference as a bar of its ratio ΔQ/(Q_L + Q_R), marked by its verdict, with
/// the simulated ratio where known. Unnamed: a train's vehicles are named in the panel above, and
/// the room over the bar is the mark's.
fn side_bar(d: &SideToSide, mark: Mark, truth: Option<f64>) -> Bar {
    Bar {
        estimate_n: d.ratio,
        min_n: d.ratio_min,
        max_n: d.ratio_max,
        truth_n: truth,
        mark,
        name: None,
        flat: None,
    }
}

/// The wheel-load ratio limit L as the two ratio lines ±(L − 1)/(L + 1) it stands for
/// (docs/model.md §9), from the first difference that carries it.
fn side_limits<'a>(mut sides: impl Iterator<Item = &'a SideToSide>) -> Vec<Limit> {
    let Some(l) = sides.next().map(|d| d.wheel_load_ratio_limit) else {
        return Vec::new();
    };
    let r = (l - 1.0) / (l + 1.0);
    [(r, "left"), (-r, "right")]
        .into_iter()
        .map(|(value, side)| Limit {
            value,
            label: format!(
                "{l}:1 heavier {side}: {}{:.1} %",
                if value < 0.0 { "−" } else { "+" },
                100.0 * r
            ),
        })
        .collect()
}

/// The side-to-side panel's bars of one vehicle's axles (a two-rail estimate; `None` for a
/// lumped one), with the simulated ratios where known.
fn axle_side_bars(
    axles: &[AxleEstimate],
    truth: Option<&SimulatedLoads>,
) -> Option<Vec<Option<Bar>>> {
    let known = truth.filter(|t| t.axles(axles.len()).is_some());
    some_sides(
        axles
            .iter()
            .enumerate()
            .map(|(i, a)| {
                a.side_to_side.as_ref().map(|d| {
                    let truth = known.and_then(|t| t.side_ratio(i..i + 1));
                    side_bar(d, Mark::of(Some(d.imbalance)), truth)
                })
            })
            .collect(),
    )
}

/// The intervals picture of one vehicle's estimate; `truth`, the loads the passage was simulated
/// with, is drawn when it has one value per axle.
pub fn estimate_intervals(est: &Estimate, truth: Option<&SimulatedLoads>, size: Size) -> String {
    let sim = truth;
    let truth = sim.and_then(|t| t.axles(est.axles.len()));
    let title = format!(
        "estimate: {} axles at {:.2} m/s, {} intervals at {} %",
        est.axles.len(),
        est.speed_mps,
        estimator_name(est.estimator),
        est.confidence * 100.0
    );
    let mut svg = Svg::new(size, &title);
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    let sides = axle_side_bars(&est.axles, sim);
    let bars = axle_bars(est.axles.iter().map(Some), truth, |i| {
        format!("axle {}", i + 1)
    });
    let flats = any_flat(&bars);
    legend(&mut svg, h, truth.is_some(), sides.is_some(), flats);
    let mut areas = stacked(w, h, if sides.is_some() { 2 } else { 1 }, flats).into_iter();
    if let Some(area) = areas.next() {
        panel(
            &mut svg,
            area,
            &bars,
            Axis::loads("axle", "axle", "static axle load (kN)", "axles"),
            &axle_limit(&est.axles),
        );
    }
    if let (Some(bars), Some(area)) = (sides, areas.next()) {
        panel(
            &mut svg,
            area,
            &bars,
            Axis::sides("axle-side", "axle", "axles: side to side"),
            &side_limits(est.axles.iter().filter_map(|a| a.side_to_side.as_ref())),
        );
    }
    svg.finish()
}

/// `n` panels stacked from the title down to the legend (with its flats' line when `flats`), each
/// of the same height.
fn stacked(w: f64, h: f64, n: usize, flats: bool) -> Vec<Area> {
    let top = FONT_PX + 12.0;
    let legend = LEGEND_PX + if flats { FONT_PX + 6.0 } else { 0.0 };
    let each = (h - top - legend) / n.max(1) as f64;
    (0..n)
        .map(|i| Area {
            x: 0.0,
            y: top + i as f64 * each,
            w,
            h: each,
        })
        .collect()
}

/// The intervals picture of a weighed train: its axles, then its vehicles' totals (and at a
/// two-rail site their side-to-side ratios); `truth` as for [`estimate_intervals`].
pub fn train_intervals(t: &TrainEstimate, truth: Option<&SimulatedLoads>, size: Size) -> String {
    let sim = truth.filter(|s| s.axles(t.axles.len()).is_some());
    let truth = sim.map(|s| s.static_axle_loads_n.as_slice());
    let title = format!(
        "train: {} vehicles, {} axles, {} intervals at {} %{}",
        t.vehicles.len(),
        t.axles.len(),
        estimator_name(t.estimator),
        t.confidence * 100.0,
        t.line_category
            .map(|c| format!(", line category {c}"))
            .unwrap_or_default()
    );
    let mut svg = Svg::new(size, &title);
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    // A two-rail train: each vehicle's side-to-side ratio, marked by the train's imbalance summary
    // (the worst of its wheelsets, running gears and the vehicle).
    let sides = t.imbalances.as_ref().and_then(|summary| {
        some_sides(
            t.vehicles
                .iter()
                .map(|v| {
                    v.side_to_side.as_ref().map(|d| {
                        let axles = v.first_axle..v.first_axle + v.axle_count;
                        let truth = sim.and_then(|s| s.side_ratio(axles));
                        side_bar(d, position_mark(summary, v.position), truth)
                    })
                })
                .collect(),
        )
    });
    // Each axle named for people by its vehicle and its place there, from 1.
    let who = |i: usize| {
        t.vehicles
            .iter()
            .find(|v| (v.first_axle..v.first_axle + v.axle_count).contains(&i))
            .map_or(format!("axle {}", i + 1), |v| {
                format!(
                    "vehicle {} ({}), axle {} (train axle {})",
                    v.position + 1,
                    v.vehicle.as_deref().unwrap_or("unidentified"),
                    i - v.first_axle + 1,
                    i + 1
                )
            })
    };
    let axles = axle_bars(t.axles.iter().map(Option::as_ref), truth, who);
    let flats = any_flat(&axles);
    legend(&mut svg, h, truth.is_some(), sides.is_some(), flats);
    let mut areas = stacked(w, h, if sides.is_some() { 3 } else { 2 }, flats).into_iter();
    if let Some(area) = areas.next() {
        panel(
            &mut svg,
            area,
            &axles,
            Axis::loads("axle", "axle", "static axle load (kN)", "axles"),
            &axle_limit(t.axles.iter().flatten()),
        );
    }
    let overloads = t.overloads.clone().unwrap_or_default();
    let vehicles: Vec<Option<Bar>> = t
        .vehicles
        .iter()
        .map(|v| {
            let mark = position_mark(&overloads, v.position);
            let truth_n = truth.and_then(|tr| {
                tr.get(v.first_axle..v.first_axle + v.axle_count)
                    .map(|s| s.iter().sum())
            });
            // A vehicle left unweighed leaves its slot empty.
            Some(Bar {
                estimate_n: v.estimate_n?,
                min_n: v.min_n?,
                max_n: v.max_n?,
                truth_n,
                mark,
                name: Some(v.vehicle.clone().unwrap_or_else(|| "unidentified".into())),
                flat: None,
            })
        })
        .collect();
    if let Some(area) = areas.next() {
        panel(
            &mut svg,
            area,
            &vehicles,
            Axis::loads(
                "vehicle",
                "vehicle (position in the train)",
                "vehicle load (kN)",
                "vehicles: total static load",
            ),
            &[],
        );
    }
    if let (Some(bars), Some(area)) = (sides, areas.next()) {
        panel(
            &mut svg,
            area,
            &bars,
            Axis::sides(
                "vehicle-side",
                "vehicle (position in the train)",
                "vehicles: side to side (the vehicle's wheels)",
            ),
            &side_limits(t.vehicles.iter().filter_map(|v| v.side_to_side.as_ref())),
        );
    }
    svg.finish()
}

/// A vehicle's mark in a summary of the vehicles over a limit and possibly over it.
fn position_mark(summary: &railwim_wim::train::OverloadSummary, position: usize) -> Mark {
    if summary.over.iter().any(|o| o.position == position) {
        Mark::Over
    } else if summary.possibly_over.iter().any(|o| o.position == position) {
        Mark::PossiblyOver
    } else {
        Mark::Within
    }
}

/// A panel's axes and words: what its bars are, and their titles.
struct Axis<'a> {
    quantity: Quantity,
    /// Goes into each mark's `data-kind`.
    kind: &'a str,
    x_title: &'a str,
    y_title: &'a str,
    title: &'a str,
}

impl<'a> Axis<'a> {
    fn loads(kind: &'a str, x_title: &'a str, y_title: &'a str, title: &'a str) -> Self {
        Self {
            quantity: Quantity::Load,
            kind,
            x_title,
            y_title,
            title,
        }
    }

    fn sides(kind: &'a str, x_title: &'a str, title: &'a str) -> Self {
        Self {
            quantity: Quantity::SideRatio,
            kind,
            x_title,
            y_title: "ΔQ/(Q_L + Q_R) (%)",
            title,
        }
    }
}

/// The estimator's name as JSON spells it: serde's.
fn estimator_name(e: railwim_wim::estimate::Estimator) -> &'static str {
    railwim_model::variant::variant_name(&e)
}

/// The legend: two lines at the foot of the picture (the space [`LEGEND_PX`] keeps), and above
/// them, when an axle carries a flat's mark, a line of the marks' colours.
fn legend(svg: &mut Svg, h: f64, truth: bool, sides: bool, flats: bool) {
    if flats {
        flat_legend(svg, h - 10.0 - 2.0 * FONT_PX);
    }
    let first = if truth {
        "bar: interval min–max; tick: estimate; ring: simulated static load"
    } else {
        "bar: interval min–max; tick: estimate"
    };
    let second = if sides {
        "red “overloaded”, “badly loaded” (!): over the limit; orange “possibly …” (?): straddles it"
    } else {
        "red “overloaded” (!): over the limit; orange “possibly overloaded” (?): straddles it"
    };
    svg.text(
        8.0,
        h - 8.0 - FONT_PX,
        "start",
        first,
        &[("class", "legend".into())],
    );
    svg.text(8.0, h - 6.0, "start", second, &[("class", "legend".into())]);
}

/// The height the legend takes (px).
const LEGEND_PX: f64 = 2.0 * FONT_PX + 12.0;

/// A flat's triangle, pointing down, its tip at (cx, tip_y), `size` px across.
pub(crate) fn triangle(cx: f64, tip_y: f64, size: f64) -> String {
    let half = 0.5 * size;
    format!(
        "{},{} {},{} {},{}",
        px(cx - half),
        px(tip_y - size),
        px(cx + half),
        px(tip_y - size),
        px(cx),
        px(tip_y)
    )
}

/// The attributes that colour a flat's triangle by its alarm: filled for `plan` and `stop`,
/// hollow for an impact below the plan limit.
pub(crate) fn flat_paint(alarm: ImpactAlarm) -> [(&'static str, String); 3] {
    let colour = flat_colour(alarm).to_string();
    let fill = if alarm == ImpactAlarm::None {
        "white".to_string()
    } else {
        colour.clone()
    };
    [
        ("fill", fill),
        ("stroke", colour),
        ("stroke-width", "1.5".to_string()),
    ]
}

/// The flats' line of the legend at baseline `y`: a triangle of each alarm and what it means.
fn flat_legend(svg: &mut Svg, y: f64) {
    svg.text(
        8.0,
        y,
        "start",
        "wheel flat seen:",
        &[("class", "legend".into())],
    );
    let mut x = 8.0 + 17.0 * 0.6 * FONT_PX;
    for (alarm, words) in [
        (ImpactAlarm::Stop, "stop"),
        (ImpactAlarm::Plan, "plan"),
        (ImpactAlarm::None, "below the plan limit"),
    ] {
        let mut attrs = vec![
            ("class", "legend-flat".to_string()),
            ("data-alarm", alarm_name(alarm).to_string()),
            ("points", triangle(x + 5.0, y, 10.0)),
        ];
        attrs.extend(flat_paint(alarm));
        svg.element("polygon", &attrs);
        svg.text(x + 14.0, y, "start", words, &[("class", "legend".into())]);
        x += 14.0 + (words.chars().count() as f64 + 2.0) * 0.6 * FONT_PX;
    }
    svg.text(
        x,
        y,
        "start",
        "(no triangle: none seen on the tread covered; hover for peak and length)",
        &[("class", "legend".into())],
    );
}

/// One panel of bars, numbered 1… along x (an empty slot has no bar), with its limit lines.
fn panel(svg: &mut Svg, panel: Area, bars: &[Option<Bar>], axis: Axis, limits: &[Limit]) {
    let Axis {
        quantity,
        kind,
        x_title,
        y_title,
        title,
    } = axis;
    let area = panel.inner();
    let n = bars.len().max(1);
    let (lo, hi) = value_range(bars, limits, quantity);
    // Headroom above the bars for the names and the marks.
    let head = 0.3 * (hi - lo).max(hi.abs() * 1e-3);
    let (y_domain, y_ticks) = ticks(lo, hi + head, tick_target(area.h).min(6));
    let y = Scale::new(y_domain, (area.y + area.h, area.y));
    let x = Scale::new((0.5, n as f64 + 0.5), (area.x, area.x + area.w));
    let slot = area.w / n as f64;
    let every = ((24.0 / slot).ceil() as usize).max(1);
    let x_ticks: Vec<(f64, String)> = (1..=bars.len())
        .filter(|i| (i - 1) % every == 0)
        .map(|i| (i as f64, i.to_string()))
        .collect();
    svg.panel_title(area, title);
    svg.axes(area, &x, &x_ticks, x_title, &y, &y_ticks, y_title);
    let unit = quantity.attr();
    let drawn = Drawn {
        quantity,
        kind,
        area,
        y,
        slot,
        bar_w: (0.45 * slot).clamp(2.0, 40.0),
        attr_min: format!("data-min-{unit}"),
        attr_max: format!("data-max-{unit}"),
        attr_value: format!("data-value-{unit}"),
    };
    for l in limits {
        drawn.limit_line(svg, l);
    }
    for (i, b) in bars.iter().enumerate() {
        if let Some(b) = b {
            drawn.bar(svg, i, x.map(i as f64 + 1.0), b);
        }
    }
}

/// The lowest and highest value a panel shows, as drawn: its bars' ends, estimates and truths,
/// and its limits ((0, 1) for none).
fn value_range(bars: &[Option<Bar>], limits: &[Limit], quantity: Quantity) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for b in bars.iter().flatten() {
        for v in [Some(b.min_n), Some(b.max_n), Some(b.estimate_n), b.truth_n]
            .into_iter()
            .flatten()
        {
            lo = lo.min(quantity.scale(v));
            hi = hi.max(quantity.scale(v));
        }
    }
    for l in limits {
        lo = lo.min(quantity.scale(l.value));
        hi = hi.max(quantity.scale(l.value));
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    (lo, hi)
}

/// What a panel's marks are drawn with: its quantity and kind, its area and y scale, the width
/// of a bar's slot and of the bar, and the `data-…` attributes of its unit.
struct Drawn<'a> {
    quantity: Quantity,
    kind: &'a str,
    area: Area,
    y: Scale,
    slot: f64,
    bar_w: f64,
    attr_min: String,
    attr_max: String,
    attr_value: String,
}

impl Drawn<'_> {
    /// A value as drawn.
    fn kn(&self, v: f64) -> f64 {
        self.quantity.scale(v)
    }

    /// A limit: a dashed line across the panel, its label at the right end.
    fn limit_line(&self, svg: &mut Svg, l: &Limit) {
        let area = self.area;
        let yl = self.y.map(self.kn(l.value));
        svg.line(
            (area.x, yl),
            (area.x + area.w, yl),
            &[
                ("class", "limit".into()),
                ("data-kind", self.kind.into()),
                (self.attr_value.as_str(), self.kn(l.value).to_string()),
                ("stroke", "#c2281d".into()),
                ("stroke-width", "1.2".into()),
                ("stroke-dasharray", "6 3".into()),
            ],
        );
        svg.text(
            area.x + area.w - 4.0,
            yl - 4.0,
            "end",
            &l.label,
            &[("class", "limit-label".into()), ("fill", "#c2281d".into())],
        );
    }

    /// The attributes every mark of bar `i` starts with.
    fn common(&self, class: &str, i: usize) -> Vec<(&str, String)> {
        vec![
            ("class", class.to_string()),
            ("data-kind", self.kind.to_string()),
            ("data-index", i.to_string()),
        ]
    }

    /// Bar `i`, centred at `cx`: its interval, estimate tick and truth ring, then its words.
    fn bar(&self, svg: &mut Svg, i: usize, cx: f64, b: &Bar) {
        let (y, bar_w) = (&self.y, self.bar_w);
        let (y_top, y_bottom) = (y.map(self.kn(b.max_n)), y.map(self.kn(b.min_n)));
        let (y_top, y_bottom) = (y_top.min(y_bottom), y_top.max(y_bottom));
        let colour = b.mark.colour();
        let mut rect = self.common("interval", i);
        rect.extend([
            (self.attr_min.as_str(), self.kn(b.min_n).to_string()),
            (self.attr_max.as_str(), self.kn(b.max_n).to_string()),
            ("data-status", b.mark.as_str().to_string()),
            ("x", px(cx - 0.5 * bar_w)),
            ("y", px(y_top)),
            ("width", px(bar_w)),
            ("height", px((y_bottom - y_top).max(1.0))),
            ("fill", colour.to_string()),
            ("fill-opacity", "0.45".to_string()),
            ("stroke", colour.to_string()),
        ]);
        svg.element("rect", &rect);
        let mut est = self.common("estimate", i);
        est.extend([
            (self.attr_value.as_str(), self.kn(b.estimate_n).to_string()),
            ("stroke", "#111".to_string()),
            ("stroke-width", "2".to_string()),
        ]);
        let ye = y.map(self.kn(b.estimate_n));
        svg.line((cx - 0.6 * bar_w, ye), (cx + 0.6 * bar_w, ye), &est);
        if let Some(t) = b.truth_n {
            let mut ring = self.common("truth", i);
            ring.extend([
                (self.attr_value.as_str(), self.kn(t).to_string()),
                ("cx", px(cx)),
                ("cy", px(y.map(self.kn(t)))),
                ("r", px((0.3 * bar_w).clamp(2.5, 6.0))),
                ("fill", "none".to_string()),
                ("stroke", "#1a9641".to_string()),
                ("stroke-width", "2".to_string()),
            ]);
            svg.element("circle", &ring);
        }
        self.bar_words(svg, i, (cx, y_top), b);
        if let Some(f) = &b.flat {
            self.flat(svg, i, cx, f);
        }
    }

    /// Bar `i`'s flat: a triangle at the top of the panel over the bar, pointing down at it,
    /// coloured by the alarm, its numbers in `data-…` and in its `<title>`.
    fn flat(&self, svg: &mut Svg, i: usize, cx: f64, f: &FlatMark) {
        let size = (0.8 * self.bar_w).clamp(6.0, 12.0);
        let mut attrs = self.common("flat", i);
        attrs.extend([
            ("data-alarm", alarm_name(f.alarm).to_string()),
            ("data-peak-kn", (f.peak_n / 1000.0).to_string()),
            ("points", triangle(cx, self.area.y + 1.0 + size, size)),
        ]);
        for (k, v) in [
            ("data-peak-min-kn", f.peak_min_n.map(|v| v / 1000.0)),
            ("data-peak-max-kn", f.peak_max_n.map(|v| v / 1000.0)),
            ("data-length-mm", f.length_m.map(|v| v * 1000.0)),
        ] {
            if let Some(v) = v {
                attrs.push((k, v.to_string()));
            }
        }
        attrs.extend(flat_paint(f.alarm));
        svg.titled("polygon", &attrs, &f.title);
    }

    /// Bar `i`'s words: its mark over its top (`y_top`), its name at the panel's top.
    fn bar_words(&self, svg: &mut Svg, i: usize, (cx, y_top): (f64, f64), b: &Bar) {
        let slot = self.slot;
        let label = if slot >= 90.0 {
            b.mark.label_in(self.quantity)
        } else {
            b.mark.short()
        };
        if let Some(text) = label {
            let mut attrs = self.common("mark", i);
            attrs.extend([
                ("data-status", b.mark.as_str().to_string()),
                ("fill", b.mark.colour().to_string()),
                ("font-weight", "bold".to_string()),
            ]);
            svg.text(cx, y_top - 5.0, "middle", text, &attrs);
        }
        if let Some(name) = &b.name {
            let fit = ((slot - 4.0) / (0.6 * FONT_PX)).floor().max(1.0) as usize;
            let shown: String = if name.chars().count() > fit {
                let mut s: String = name.chars().take(fit.saturating_sub(1).max(1)).collect();
                s.push('…');
                s
            } else {
                name.clone()
            };
            let mut attrs = self.common("name", i);
            attrs.push(("data-name", name.clone()));
            svg.text(cx, self.area.y + FONT_PX + 2.0, "middle", &shown, &attrs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{axis, by_class, num, parse, texts};
    use super::*;
    use railwim_wim::estimate::LineCategory;

    fn axle(estimate: f64, half: f64, limit: Option<LineCategory>) -> AxleEstimate {
        let (min, max) = (estimate - half, estimate + half);
        AxleEstimate {
            measured_n: estimate,
            estimate_n: estimate,
            min_n: min,
            max_n: max,
            readings: 6,
            readings_std_n: 0.0,
            unsprung_mass_kg: 1000.0,
            mass_ratio: 1.0,
            limit: limit.map(|c| c.check(min, max)),
            wheels: None,
            side_to_side: None,
            impact: None,
        }
    }

    fn estimate(axles: Vec<AxleEstimate>) -> Estimate {
        let n = axles.len();
        Estimate {
            estimator: railwim_wim::estimate::Estimator::Coherent,
            confidence: 0.95,
            z: 1.96,
            k: 2.03,
            speed_mps: 40.0,
            vehicle: railwim_wim::estimate::VehicleEstimate {
                estimate_n: axles.iter().map(|a| a.estimate_n).sum(),
                min_n: 0.0,
                max_n: 0.0,
                side_to_side: None,
            },
            axles,
            axle_positions_m: Some(vec![0.0; n]),
            reading_noise_n: 0.0,
            calibration_speed_mps: 40.0,
            interpolated_between_mps: None,
            running_gears: None,
            warnings: vec![],
        }
    }

    #[test]
    fn truth_rings_lie_inside_the_bars_that_cover_them_and_the_limit_is_at_its_load() {
        let l = LineCategory::C.limit_n();
        let est = estimate(vec![
            axle(150_000.0, 2_000.0, Some(LineCategory::C)),
            axle(l + 500.0, 2_000.0, Some(LineCategory::C)),
            axle(l + 10_000.0, 2_000.0, Some(LineCategory::C)),
        ]);
        // Truths: inside the first two intervals, outside the third.
        let truth = [151_000.0, l - 1_000.0, l + 5_000.0];
        let sim = SimulatedLoads {
            static_axle_loads_n: truth.to_vec(),
            rails: None,
        };
        let svg = estimate_intervals(&est, Some(&sim), Size::new(600, 400).unwrap());
        let doc = parse(&svg);
        let bars = by_class(&doc, "interval");
        let rings = by_class(&doc, "truth");
        assert_eq!((bars.len(), rings.len()), (3, 3));
        let y = axis(&doc, "ytick", 0, "y1");
        for (i, (b, r)) in bars.iter().zip(&rings).enumerate() {
            let (top, bottom) = (num(b, "y"), num(b, "y") + num(b, "height"));
            let cy = num(r, "cy");
            let inside = top <= cy && cy <= bottom;
            let covers = est.axles[i].min_n <= truth[i] && truth[i] <= est.axles[i].max_n;
            assert_eq!(inside, covers, "axle {i}: {top} {cy} {bottom}");
            // The bar spans y(max) to y(min) on the drawn axis.
            assert!((top - y(est.axles[i].max_n / 1000.0)).abs() < 0.02);
            assert!((bottom - y(est.axles[i].min_n / 1000.0)).abs() < 0.02);
            assert!((cy - y(truth[i] / 1000.0)).abs() < 0.02);
        }
        let limit = by_class(&doc, "limit")[0];
        assert!((num(&limit, "y1") - y(l / 1000.0)).abs() < 0.02);
        // 20 t × g.
        assert!((num(&limit, "data-value-kn") - 20.0 * 9.80665).abs() < 1e-9);
        // Within, possibly over, over: the marks follow the line check.
        let marks: Vec<_> = by_class(&doc, "mark")
            .iter()
            .map(|m| m.attribute("data-status").unwrap().to_string())
            .collect();
        assert_eq!(marks, ["possibly-over", "over"]);
        let t = texts(&doc);
        assert!(t.iter().any(|s| s == "static axle load (kN)"));
        assert!(t.iter().any(|s| s == "axle"));
    }

    /// A side-to-side difference of ratio `ratio` ± `half` against the limit 1.25:1, judged as
    /// the estimate judges it (docs/model.md §9).
    fn side(ratio: f64, half: f64) -> SideToSide {
        let (lo, hi) = (ratio - half, ratio + half);
        let (abs_lo, abs_hi) = if lo > 0.0 {
            (lo, hi)
        } else if hi < 0.0 {
            (-hi, -lo)
        } else {
            (0.0, hi.max(-lo))
        };
        SideToSide {
            difference_n: ratio * 200_000.0,
            min_n: lo * 200_000.0,
            max_n: hi * 200_000.0,
            ratio,
            ratio_min: lo,
            ratio_max: hi,
            wheel_load_ratio: (1.0 + ratio.abs()) / (1.0 - ratio.abs()),
            wheel_load_ratio_limit: 1.25,
            imbalance: LimitStatus::of_interval(abs_lo, abs_hi, 0.25 / 2.25),
        }
    }

    #[test]
    fn a_two_rail_estimate_draws_its_side_to_side_ratios_against_the_wheel_load_ratio_limit() {
        // Within, straddling the limit 0.25/2.25 = 11.1 %, beyond it, and beyond it heavier right.
        let sides = [
            side(0.02, 0.01),
            side(0.11, 0.02),
            side(0.20, 0.02),
            side(-0.15, 0.02),
        ];
        let est = estimate(
            sides
                .iter()
                .map(|d| AxleEstimate {
                    side_to_side: Some(d.clone()),
                    ..axle(200_000.0, 2_000.0, None)
                })
                .collect(),
        );
        let svg = estimate_intervals(&est, None, Size::new(800, 500).unwrap());
        let doc = parse(&svg);
        let of_kind = |class: &str, kind: &str| -> Vec<_> {
            by_class(&doc, class)
                .into_iter()
                .filter(|n| n.attribute("data-kind") == Some(kind))
                .collect()
        };
        // The loads' panel as before, the ratios' below it.
        assert_eq!(of_kind("interval", "axle").len(), 4);
        let bars = of_kind("interval", "axle-side");
        assert_eq!(bars.len(), 4);
        let y = axis(&doc, "ytick", 1, "y1");
        for (b, d) in bars.iter().zip(&sides) {
            assert!((num(b, "data-min-pct") - 100.0 * d.ratio_min).abs() < 1e-9);
            assert!((num(b, "data-max-pct") - 100.0 * d.ratio_max).abs() < 1e-9);
            let (top, bottom) = (num(b, "y"), num(b, "y") + num(b, "height"));
            assert!((top - y(100.0 * d.ratio_max)).abs() < 0.02, "{top}");
            assert!((bottom - y(100.0 * d.ratio_min)).abs() < 0.02, "{bottom}");
        }
        // The limit as the two ratios ±(L − 1)/(L + 1) it stands for, on the ratios' axis.
        let limits = of_kind("limit", "axle-side");
        let r = 100.0 * 0.25 / 2.25;
        let values: Vec<f64> = limits.iter().map(|l| num(l, "data-value-pct")).collect();
        assert!(
            (values[0] - r).abs() < 1e-9 && (values[1] + r).abs() < 1e-9,
            "{values:?}"
        );
        for l in &limits {
            assert!((num(l, "y1") - y(num(l, "data-value-pct"))).abs() < 0.02);
        }
        // The marks follow each difference's verdict, in words of a side-to-side check.
        let marks: Vec<_> = of_kind("mark", "axle-side")
            .iter()
            .map(|m| (m.attribute("data-status").unwrap(), m.text().unwrap_or("")))
            .collect();
        assert_eq!(
            marks,
            [
                ("possibly-over", "possibly badly loaded"),
                ("over", "badly loaded"),
                ("over", "badly loaded")
            ]
        );
        assert!(texts(&doc).iter().any(|t| t == "ΔQ/(Q_L + Q_R) (%)"));
        // A lumped estimate has one panel and no ratios.
        let lumped = estimate(vec![axle(200_000.0, 2_000.0, None); 2]);
        let svg = estimate_intervals(&lumped, None, Size::default());
        let doc = parse(&svg);
        assert!(
            by_class(&doc, "interval")
                .iter()
                .all(|b| b.attribute("data-kind") == Some("axle"))
        );
    }

    #[test]
    fn a_slot_without_a_difference_is_left_empty_and_no_axles_draw_no_ratio_panel() {
        let mut axles = vec![axle(200_000.0, 2_000.0, None); 3];
        axles[2].side_to_side = Some(side(0.2, 0.02));
        let svg = estimate_intervals(&estimate(axles), None, Size::default());
        let doc = parse(&svg);
        let sides: Vec<_> = by_class(&doc, "interval")
            .into_iter()
            .filter(|b| b.attribute("data-kind") == Some("axle-side"))
            .map(|b| b.attribute("data-index").unwrap().to_string())
            .collect();
        assert_eq!(sides, ["2"]);
        let svg = estimate_intervals(&estimate(vec![]), None, Size::default());
        let doc = parse(&svg);
        assert!(by_class(&doc, "interval").is_empty());
        assert!(!texts(&doc).iter().any(|t| t.contains("side to side")));
    }

    /// An impact seen with a peak of `peak_kn` (interval −5 %, +20 %), a flat of 62 mm (45–80 mm)
    /// and the alarm given.
    fn seen(peak_kn: f64, alarm: ImpactAlarm) -> ImpactEstimate {
        let peak = 1000.0 * peak_kn;
        ImpactEstimate {
            seen: true,
            peak_n: Some(peak),
            peak_min_n: Some(0.95 * peak),
            peak_max_n: Some(1.2 * peak),
            length_m: Some(0.062),
            length_min_m: Some(0.045),
            length_max_m: Some(0.080),
            tread_covered: 0.384,
            alarm,
        }
    }

    #[test]
    fn a_seen_impact_is_marked_by_its_alarm_over_its_axle_and_none_seen_draws_no_mark() {
        let with = |impact: Option<ImpactEstimate>| AxleEstimate {
            impact,
            ..axle(160_000.0, 2_000.0, None)
        };
        let est = estimate(vec![
            with(Some(seen(460.0, ImpactAlarm::Stop))),
            with(Some(ImpactEstimate::unseen(0.384))),
            with(Some(seen(300.0, ImpactAlarm::Plan))),
            with(Some(seen(150.0, ImpactAlarm::None))),
            with(None),
        ]);
        let svg = estimate_intervals(&est, None, Size::default());
        let doc = parse(&svg);
        let flats = by_class(&doc, "flat");
        let got: Vec<(&str, &str, &str)> = flats
            .iter()
            .map(|f| {
                (
                    f.attribute("data-index").unwrap(),
                    f.attribute("data-alarm").unwrap(),
                    f.attribute("fill").unwrap(),
                )
            })
            .collect();
        // Axles 1, 3 and 4 were seen; 2 (not seen on its covered tread) and 5 (not looked at)
        // have no mark. Stop and plan are filled in their colours, below the plan limit hollow.
        assert_eq!(
            got,
            [
                ("0", "stop", "#8e0152"),
                ("2", "plan", "#d9a400"),
                ("3", "none", "white")
            ]
        );
        assert_eq!(flats[2].attribute("stroke"), Some("#666666"));
        // Three distinct looks: stop, plan and seen below plan.
        let looks: std::collections::BTreeSet<_> = flats
            .iter()
            .map(|f| (f.attribute("fill"), f.attribute("stroke")))
            .collect();
        assert_eq!(looks.len(), 3);
        // The stop mark carries its numbers, and its hover text says them with their intervals.
        assert!((num(&flats[0], "data-peak-kn") - 460.0).abs() < 1e-9);
        assert!((num(&flats[0], "data-peak-min-kn") - 437.0).abs() < 1e-9);
        assert!((num(&flats[0], "data-peak-max-kn") - 552.0).abs() < 1e-9);
        assert!((num(&flats[0], "data-length-mm") - 62.0).abs() < 1e-9);
        let title = flats[0]
            .children()
            .find(|c| c.has_tag_name("title"))
            .and_then(|t| t.text())
            .unwrap();
        assert_eq!(
            title,
            "axle 1: wheel flat seen, alarm stop; peak 460.0 kN (437.0–552.0 kN); flat 62 mm (45–80 mm); tread covered 38 %"
        );
        // Each triangle points down at its own axle's bar: its tip at the bar's centre.
        let bars = by_class(&doc, "interval");
        for f in &flats {
            let i: usize = f.attribute("data-index").unwrap().parse().unwrap();
            let tip: Vec<f64> = f
                .attribute("points")
                .unwrap()
                .split(' ')
                .next_back()
                .unwrap()
                .split(',')
                .map(|v| v.parse().unwrap())
                .collect();
            let centre = num(&bars[i], "x") + 0.5 * num(&bars[i], "width");
            assert!((tip[0] - centre).abs() < 0.02, "axle {i}: {tip:?} {centre}");
            // Above the bar's top.
            assert!(tip[1] < num(&bars[i], "y"));
        }
        // The legend explains the three looks.
        let legend: Vec<_> = by_class(&doc, "legend-flat")
            .iter()
            .map(|l| {
                (
                    l.attribute("data-alarm").unwrap(),
                    l.attribute("fill").unwrap(),
                )
            })
            .collect();
        assert_eq!(
            legend,
            [("stop", "#8e0152"), ("plan", "#d9a400"), ("none", "white")]
        );
        assert!(texts(&doc).iter().any(|t| t == "wheel flat seen:"));

        // Without a seen impact: no mark, no legend line, nowhere the stop or plan colour.
        let quiet = estimate(vec![with(Some(ImpactEstimate::unseen(0.384))), with(None)]);
        let svg = estimate_intervals(&quiet, None, Size::default());
        let doc = parse(&svg);
        assert!(by_class(&doc, "flat").is_empty());
        assert!(by_class(&doc, "legend-flat").is_empty());
        assert!(!svg.contains("#8e0152") && !svg.contains("#d9a400"));
        assert!(!texts(&doc).iter().any(|t| t == "wheel flat seen:"));
    }

    #[test]
    fn without_a_truth_of_every_axle_no_ring_is_drawn() {
        let est = estimate(vec![axle(150_000.0, 2_000.0, None); 2]);
        let sim = SimulatedLoads {
            static_axle_loads_n: vec![1.0],
            rails: None,
        };
        let svg = estimate_intervals(&est, Some(&sim), Size::default());
        let doc = parse(&svg);
        assert!(by_class(&doc, "truth").is_empty());
        assert!(by_class(&doc, "limit").is_empty());
        assert_eq!(by_class(&doc, "estimate").len(), 2);
    }
}
