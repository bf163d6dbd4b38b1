//! SVG pictures of stored results (docs/plots.md): a calibration's per-axle histograms, an
//! estimate's or a train's intervals, a passage's pair signals, a study's dynamic load against
//! speed or half-width against the number of pairs. Each is drawn from a stored
//! document as it is (never recomputed physics) by a small SVG writer ([`Svg`]), with no font,
//! script or link from outside.
//!
//! Every mark that stands for a number carries it as a `data-*` attribute beside its
//! coordinates, and every axis tick carries its value (`data-value`), so that a reader (the
//! tests) can rebuild the axis' scale from the picture alone and check where each mark sits.

pub mod histogram;
pub mod intervals;
pub mod signals;
pub mod studies;

use std::fmt::Write as _;

use railwim_model::InvalidInput;

pub use histogram::calibration_histogram;
pub use intervals::{SimulatedLoads, estimate_intervals, train_intervals};
pub use signals::passage_signals;
pub use studies::study_plot;

/// The smallest and largest width or height a picture is drawn at (px).
pub const MIN_SIZE_PX: u32 = 200;
pub const MAX_SIZE_PX: u32 = 4000;
pub const DEFAULT_WIDTH_PX: u32 = 800;
pub const DEFAULT_HEIGHT_PX: u32 = 500;
/// The text size (px, in the picture's own units): legible at 600 px wide and above.
pub const FONT_PX: f64 = 12.0;
/// The text size of tick labels (px).
pub const TICK_FONT_PX: f64 = 11.0;

/// A picture's size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl Default for Size {
    fn default() -> Self {
        Self {
            width: DEFAULT_WIDTH_PX,
            height: DEFAULT_HEIGHT_PX,
        }
    }
}

impl Size {
    /// A size within [`MIN_SIZE_PX`]..=[`MAX_SIZE_PX`] each way; the error names `width` or
    /// `height`.
    pub fn new(width: u32, height: u32) -> Result<Self, InvalidInput> {
        for (field, v) in [("width", width), ("height", height)] {
            if !(MIN_SIZE_PX..=MAX_SIZE_PX).contains(&v) {
                return Err(bad_dimension(field, &v.to_string()));
            }
        }
        Ok(Self { width, height })
    }
}

fn bad_dimension(field: &str, got: &str) -> InvalidInput {
    InvalidInput::new(
        field,
        format!("must be an integer from {MIN_SIZE_PX} to {MAX_SIZE_PX} pixels (got {got:?})"),
    )
}

/// What a picture's query string says: `width`, `height` and, for a band calibration's
/// histogram, `speed_mps`. Other parameters are ignored, as the list endpoints ignore them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlotQuery {
    pub size: Size,
    pub speed_mps: Option<f64>,
}

impl PlotQuery {
    /// Reads `?width=&height=&speed_mps=`; an unacceptable value is refused naming it.
    pub fn parse(query: &str) -> Result<Self, InvalidInput> {
        let mut q = Self::default();
        let (mut width, mut height) = (q.size.width, q.size.height);
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
            let dimension = |field: &str| {
                value
                    .parse::<u32>()
                    .ok()
                    .filter(|v| (MIN_SIZE_PX..=MAX_SIZE_PX).contains(v))
                    .ok_or_else(|| bad_dimension(field, value))
            };
            match key {
                "width" => width = dimension("width")?,
                "height" => height = dimension("height")?,
                "speed_mps" => {
                    let v = value
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite() && *v > 0.0)
                        .ok_or_else(|| {
                            InvalidInput::new(
                                "speed_mps",
                                format!("must be a finite number greater than 0 (got {value:?})"),
                            )
                        })?;
                    q.speed_mps = Some(v);
                }
                _ => {}
            }
        }
        q.size = Size::new(width, height)?;
        Ok(q)
    }
}

/// Writes a picture to `path` (the CLI's `--svg FILE`); the error names `svg`.
pub fn write_svg(path: &str, svg: &str) -> Result<(), InvalidInput> {
    std::fs::write(path, svg)
        .map_err(|e| InvalidInput::new("svg", format!("cannot write {path}: {e}")))
}

/// Text as XML character data or an attribute value.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters other than tab and newline are not allowed in XML 1.0.
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// A linear map from data values (the domain) to pixels (the range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    pub domain: (f64, f64),
    pub range: (f64, f64),
}

impl Scale {
    pub fn new(domain: (f64, f64), range: (f64, f64)) -> Self {
        Self { domain, range }
    }

    /// The pixel of value `v`.
    pub fn map(&self, v: f64) -> f64 {
        let (d0, d1) = self.domain;
        let (r0, r1) = self.range;
        if d1 == d0 {
            return 0.5 * (r0 + r1);
        }
        r0 + (v - d0) / (d1 - d0) * (r1 - r0)
    }
}

/// Round tick values covering [lo, hi]: about `target` steps of 1, 2, 2.5 or 5 × 10ⁿ; the
/// domain widened to the outer ticks. Returns (domain, ticks, step).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> ((f64, f64), Vec<f64>, f64) {
    let (mut lo, mut hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1.0) * 16.0 {
        let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.01 };
        (lo, hi) = (lo - pad, hi + pad);
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).floor();
    let last = (hi / step).ceil();
    let ticks: Vec<f64> = (0..=((last - first) as i64).clamp(0, 1000))
        .map(|i| {
            let v = (first + i as f64) * step;
            // Round away the float noise of the multiplication (0.30000000000000004).
            let digits = decimals(step) as i32 + 1;
            let f = 10f64.powi(digits);
            (v * f).round() / f
        })
        .collect();
    let domain = (first * step, last * step);
    (domain, ticks, step)
}

/// The decimals a tick label of this step needs.
pub fn decimals(step: f64) -> usize {
    if !(step.is_finite() && step > 0.0) {
        return 0;
    }
    let mut d = 0;
    let mut s = step;
    while d < 6 && (s - s.round()).abs() > 1e-9 * s.max(1.0) {
        s *= 10.0;
        d += 1;
    }
    d
}

/// A tick label: the value with the step's decimals.
pub fn tick_label(v: f64, step: f64) -> String {
    let d = decimals(step);
    let s = format!("{v:.d$}");
    // "-0" and "-0.0" read as 0.
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A number as an SVG coordinate: two decimals, enough at any size up to 4000 px.
pub fn px(v: f64) -> String {
    let s = format!("{v:.2}");
    if s == "-0.00" { "0.00".to_string() } else { s }
}

/// A rectangle of the picture (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Area {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

impl Area {
    /// The plotting area inside a panel, leaving room for the tick labels, the axis titles and
    /// the panel's title.
    pub fn inner(self) -> Area {
        let (left, right, top, bottom) = (58.0, 10.0, 22.0, 38.0);
        Area {
            x: self.x + left,
            y: self.y + top,
            w: (self.w - left - right).max(10.0),
            h: (self.h - top - bottom).max(10.0),
        }
    }

    /// `n` panels in a grid of `cols` columns filling this area.
    pub fn grid(self, n: usize, cols: usize) -> Vec<Area> {
        let cols = cols.clamp(1, n.max(1));
        let rows = n.div_ceil(cols).max(1);
        let (w, h) = (self.w / cols as f64, self.h / rows as f64);
        (0..n)
            .map(|i| Area {
                x: self.x + (i % cols) as f64 * w,
                y: self.y + (i / cols) as f64 * h,
                w,
                h,
            })
            .collect()
    }
}

/// An SVG document being written: elements are appended in drawing order.
pub struct Svg {
    size: Size,
    body: String,
    /// Axes drawn so far: each axis' ticks carry their panel's number (`data-panel`).
    panels: usize,
}

impl Svg {
    /// A white picture of `size` with a `<title>` and a heading.
    pub fn new(size: Size, title: &str) -> Self {
        let mut svg = Self {
            size,
            body: String::new(),
            panels: 0,
        };
        let _ = write!(svg.body, "<title>{}</title>", escape(title));
        svg.element(
            "rect",
            &[
                ("x", "0".into()),
                ("y", "0".into()),
                ("width", size.width.to_string()),
                ("height", size.height.to_string()),
                ("fill", "white".into()),
            ],
        );
        svg.text(
            8.0,
            FONT_PX + 6.0,
            "start",
            title,
            &[("class", "heading".into()), ("font-weight", "bold".into())],
        );
        svg
    }

    pub fn size(&self) -> Size {
        self.size
    }

    /// An empty element; attribute values are escaped.
    pub fn element(&mut self, name: &str, attrs: &[(&str, String)]) {
        self.body.push('<');
        self.body.push_str(name);
        for (k, v) in attrs {
            let _ = write!(self.body, " {k}=\"{}\"", escape(v));
        }
        self.body.push_str("/>");
    }

    /// An element with a `<title>` child, the text a browser shows when the pointer rests on
    /// it; attribute values and the title are escaped.
    pub fn titled(&mut self, name: &str, attrs: &[(&str, String)], title: &str) {
        self.body.push('<');
        self.body.push_str(name);
        for (k, v) in attrs {
            let _ = write!(self.body, " {k}=\"{}\"", escape(v));
        }
        let _ = write!(self.body, "><title>{}</title></{name}>", escape(title));
    }

    /// A text element; `content` is escaped.
    pub fn text(&mut self, x: f64, y: f64, anchor: &str, content: &str, attrs: &[(&str, String)]) {
        let _ = write!(
            self.body,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"{anchor}\"",
            px(x),
            px(y)
        );
        for (k, v) in attrs {
            let _ = write!(self.body, " {k}=\"{}\"", escape(v));
        }
        let _ = write!(self.body, ">{}</text>", escape(content));
    }

    /// A straight line.
    pub fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), attrs: &[(&str, String)]) {
        let mut all = vec![
            ("x1", px(x1)),
            ("y1", px(y1)),
            ("x2", px(x2)),
            ("y2", px(y2)),
        ];
        all.extend(attrs.iter().cloned());
        self.element("line", &all);
    }

    /// A polyline through `points`.
    pub fn polyline(&mut self, points: &[(f64, f64)], attrs: &[(&str, String)]) {
        let mut p = String::with_capacity(points.len() * 14);
        for (i, (x, y)) in points.iter().enumerate() {
            if i > 0 {
                p.push(' ');
            }
            let _ = write!(p, "{},{}", px(*x), px(*y));
        }
        let mut all = vec![("points", p), ("fill", "none".into())];
        all.extend(attrs.iter().cloned());
        self.element("polyline", &all);
    }

    /// The axes of a panel: the frame's left and bottom sides, ticks with their values
    /// (`class="xtick"`/`"ytick"`, `data-value`), the tick labels and the axis titles.
    #[allow(clippy::too_many_arguments)]
    pub fn axes(
        &mut self,
        area: Area,
        x: &Scale,
        x_ticks: &[(f64, String)],
        x_title: &str,
        y: &Scale,
        y_ticks: &[(f64, String)],
        y_title: &str,
    ) {
        let panel = self.panels.to_string();
        self.panels += 1;
        let axis = [("stroke", "#333".to_string()), ("stroke-width", "1".into())];
        let bottom = area.y + area.h;
        self.line((area.x, bottom), (area.x + area.w, bottom), &axis);
        self.line((area.x, area.y), (area.x, bottom), &axis);
        for (v, label) in x_ticks {
            let xp = x.map(*v);
            self.line(
                (xp, bottom),
                (xp, bottom + 4.0),
                &[
                    ("class", "xtick".into()),
                    ("data-panel", panel.clone()),
                    ("data-value", v.to_string()),
                    ("stroke", "#333".into()),
                ],
            );
            self.text(
                xp,
                bottom + 4.0 + TICK_FONT_PX,
                "middle",
                label,
                &[("font-size", TICK_FONT_PX.to_string())],
            );
        }
        for (v, label) in y_ticks {
            let yp = y.map(*v);
            self.line(
                (area.x - 4.0, yp),
                (area.x, yp),
                &[
                    ("class", "ytick".into()),
                    ("data-panel", panel.clone()),
                    ("data-value", v.to_string()),
                    ("stroke", "#333".into()),
                ],
            );
            self.line(
                (area.x, yp),
                (area.x + area.w, yp),
                &[("stroke", "#e4e4e4".into()), ("stroke-width", "0.5".into())],
            );
            self.text(
                area.x - 6.0,
                yp + 0.35 * TICK_FONT_PX,
                "end",
                label,
                &[("font-size", TICK_FONT_PX.to_string())],
            );
        }
        self.text(
            area.x + 0.5 * area.w,
            bottom + 8.0 + TICK_FONT_PX + FONT_PX,
            "middle",
            x_title,
            &[("class", "xlabel".into())],
        );
        let (cx, cy) = (area.x - 44.0, area.y + 0.5 * area.h);
        self.text(
            cx,
            cy,
            "middle",
            y_title,
            &[
                ("class", "ylabel".into()),
                ("transform", format!("rotate(-90 {} {})", px(cx), px(cy))),
            ],
        );
    }

    /// A panel's title, above its plotting area.
    pub fn panel_title(&mut self, area: Area, title: &str) {
        self.text(
            area.x,
            area.y - 6.0,
            "start",
            title,
            &[("class", "panel-title".into())],
        );
    }

    /// The finished document.
    pub fn finish(self) -> String {
        let Size { width, height } = self.size;
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" font-family=\"sans-serif\" font-size=\"{FONT_PX}\">{}</svg>\n",
            self.body
        )
    }
}

/// Ticks over a value range as (value, label) pairs, and the widened domain.
pub fn ticks(lo: f64, hi: f64, target: usize) -> ((f64, f64), Vec<(f64, String)>) {
    let (domain, values, step) = nice_ticks(lo, hi, target);
    (
        domain,
        values
            .into_iter()
            .map(|v| (v, tick_label(v, step)))
            .collect(),
    )
}

/// How many ticks fit along `px` pixels (one per about 70 px, 2 to 10).
pub fn tick_target(px: f64) -> usize {
    ((px / 70.0).round() as usize).clamp(2, 10)
}

#[cfg(test)]
pub(crate) mod testing {
    //! Reading a picture back: its elements by class, and an axis' scale rebuilt from its ticks.

    use roxmltree::{Document, Node};

    pub fn parse(svg: &str) -> Document<'_> {
        Document::parse(svg).unwrap_or_else(|e| panic!("not XML: {e}\n{svg}"))
    }

    pub fn by_class<'a, 'i>(doc: &'a Document<'i>, class: &str) -> Vec<Node<'a, 'i>> {
        doc.descendants()
            .filter(|n| n.attribute("class") == Some(class))
            .collect()
    }

    pub fn num(n: &Node, attr: &str) -> f64 {
        n.attribute(attr)
            .unwrap_or_else(|| panic!("no {attr} on {n:?}"))
            .parse()
            .unwrap_or_else(|e| panic!("{attr} on {n:?}: {e}"))
    }

    /// (value → px) of the axis of tick class `class` (`xtick`, `ytick`) in panel `panel` (the
    /// order the axes were drawn), from its first and last ticks.
    pub fn axis(doc: &Document, class: &str, panel: usize, coord: &str) -> impl Fn(f64) -> f64 {
        let run: Vec<(f64, f64)> = by_class(doc, class)
            .iter()
            .filter(|t| t.attribute("data-panel") == Some(panel.to_string().as_str()))
            .map(|t| (num(t, "data-value"), num(t, coord)))
            .collect();
        assert!(run.len() >= 2, "panel {panel} has {} {class}s", run.len());
        let (v0, p0) = run[0];
        let (v1, p1) = run[run.len() - 1];
        move |v| p0 + (v - v0) / (v1 - v0) * (p1 - p0)
    }

    pub fn texts(doc: &Document) -> Vec<String> {
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or("").to_string())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let ((lo, hi), t, step) = nice_ticks(193.2, 197.9, 5);
        assert_eq!(step, 1.0);
        assert_eq!(t, vec![193.0, 194.0, 195.0, 196.0, 197.0, 198.0]);
        assert_eq!((lo, hi), (193.0, 198.0));
        let (_, t, step) = nice_ticks(0.0, 0.3, 3);
        assert_eq!(step, 0.1);
        assert_eq!(t, vec![0.0, 0.1, 0.2, 0.3]);
        assert_eq!(tick_label(0.30000000000000004, 0.1), "0.3");
        assert_eq!(tick_label(-0.0, 0.5), "0.0");
        let (_, _, step) = nice_ticks(0.0, 12.0, 5);
        assert_eq!(step, 2.5);
        assert_eq!(tick_label(7.5, step), "7.5");
        // A single value still gets an axis around it.
        let ((lo, hi), t, _) = nice_ticks(195.0, 195.0, 4);
        assert!(lo < 195.0 && hi > 195.0 && t.len() >= 2);
    }

    #[test]
    fn sizes_and_queries_are_checked_naming_the_parameter() {
        assert_eq!(PlotQuery::parse("").unwrap().size, Size::default());
        let q = PlotQuery::parse("width=600&height=300&x=1&speed_mps=40").unwrap();
        assert_eq!(
            q.size,
            Size {
                width: 600,
                height: 300
            }
        );
        assert_eq!(q.speed_mps, Some(40.0));
        for (query, field) in [
            ("width=199", "width"),
            ("width=4001", "width"),
            ("width=abc", "width"),
            ("width=", "width"),
            ("height=-5", "height"),
            ("height=1e3", "height"),
            ("speed_mps=0", "speed_mps"),
            ("speed_mps=nan", "speed_mps"),
        ] {
            assert_eq!(PlotQuery::parse(query).unwrap_err().field, field, "{query}");
        }
        assert_eq!(Size::new(4000, 200).unwrap().width, 4000);
        assert_eq!(Size::new(100, 500).unwrap_err().field, "width");
    }

    #[test]
    fn text_from_users_is_escaped() {
        let mut svg = Svg::new(Size::default(), "a <b> & \"c\"");
        svg.text(1.0, 2.0, "start", "wagon <x> & 'y'\u{1}", &[]);
        let out = svg.finish();
        let doc = testing::parse(&out);
        let texts = testing::texts(&doc);
        assert!(texts.contains(&"a <b> & \"c\"".to_string()), "{texts:?}");
        assert!(texts.contains(&"wagon <x> & 'y' ".to_string()), "{texts:?}");
        assert!(!out.contains("<x>"));
        let root = doc.root_element();
        assert_eq!(root.attribute("font-family"), Some("sans-serif"));
        assert!(!out.contains("<script") && !out.contains("href"));
    }

    #[test]
    fn a_scale_maps_its_domain_onto_its_range() {
        let s = Scale::new((10.0, 20.0), (100.0, 0.0));
        assert_eq!(s.map(10.0), 100.0);
        assert_eq!(s.map(15.0), 50.0);
        assert_eq!(s.map(20.0), 0.0);
    }
}
