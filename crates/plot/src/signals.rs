//! A passage's pair signals: one panel per gauge pair, its load against time, and the pulses as
//! the signal reading finds them (`wim::signals::read_signals`, the same reading an estimate from
//! raw signals makes): each axle's reading at the pair, drawn at the time the fitted kinematics
//! put the axle at the pair's centre. Pairs the reading left out say so. An impact the detector
//! sees (`wim::flats::detect`, docs/model.md §12 "Detection") is a triangle at the top of its
//! pair's panel over the strike's sample, coloured by its alarm against the default limits.

use super::intervals::{alarm_name, flat_paint, triangle};
use super::{Area, FONT_PX, Scale, Size, Svg, px, tick_target, ticks};
use railwim_model::InvalidInput;
use railwim_model::rails::Rail;
use railwim_wim::flats::detect::{
    AxleDetection, ImpactAlarm, ImpactLimits, detect, detect_wheels, judge, judge_wheel,
};
use railwim_wim::signals::{SignalReading, read_signals};
use railwim_wim::simulation::Signals;

/// A pulse as drawn: axle `axle` at record pair `pair`, at `time_s` (the record's clock), its
/// reading (N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseMark {
    pub pair: usize,
    pub axle: usize,
    pub time_s: f64,
    pub reading_n: f64,
}

/// A seen impact as drawn: axle `axle` at record pair `pair`, the strike's sample at `time_s`,
/// its peak read (N) and its alarm against the default limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactMark {
    pub pair: usize,
    pub axle: usize,
    pub time_s: f64,
    pub peak_n: f64,
    pub alarm: ImpactAlarm,
}

/// The unsprung mass an impact is judged with here: it sets only the flat's length, which the
/// signals picture does not show (a raw record does not say its axles' masses).
const JUDGED_MASS_KG: f64 = 1500.0;

/// Every impact the detector sees in the record read as `reading`: per axle at a lumped site, per
/// wheel at a two-rail site, each judged against the default limits at the axle's (wheel's)
/// level, as an estimate judges it against its static load.
pub fn impact_marks(signals: &Signals, reading: &SignalReading) -> Vec<ImpactMark> {
    let limits = ImpactLimits::default();
    let speed = |j: usize| {
        reading
            .axle_speeds_mps
            .get(j)
            .copied()
            .unwrap_or(reading.speed_mps)
    };
    let mark = |j: usize, d: &AxleDetection, alarm: ImpactAlarm| {
        d.impact.map(|i| ImpactMark {
            pair: i.pair,
            axle: j,
            time_s: i.time_s,
            peak_n: i.peak_n,
            alarm,
        })
    };
    match detect_wheels(signals, reading) {
        Some(rails) => rails
            .iter()
            .flat_map(|axles| {
                axles.iter().enumerate().filter_map(|(j, d)| {
                    let alarm = judge_wheel(d, speed(j), d.level_n, JUDGED_MASS_KG, &limits).alarm;
                    mark(j, d, alarm)
                })
            })
            .collect(),
        None => detect(signals, reading)
            .iter()
            .enumerate()
            .filter_map(|(j, d)| {
                let alarm = judge(d, speed(j), d.level_n, JUDGED_MASS_KG, &limits).alarm;
                mark(j, d, alarm)
            })
            .collect(),
    }
}

/// Where the reading puts each axle's pulse at each pair it used. The fitted kinematics are
/// u = X(τ) + s_j along the direction of travel with X quadratic in τ (docs/signals.md "Speed"):
/// axle j crosses the site centre at `crossing_times_s[j]` with speed v_j, so it reaches a pair
/// d further along after Δ with v_j Δ + ½ a Δ² = d, Δ = 2d / (v_j + √(v_j² + 2 a d)).
pub fn pulse_marks(signals: &Signals, reading: &SignalReading) -> Vec<PulseMark> {
    let pairs = &signals.pairs;
    // The site centre: halfway between the first and last positions (of the left rail's pairs
    // on a two-rail record), as the reading takes it.
    let on_left = |p: &&railwim_wim::simulation::PairSignal| p.rail.is_none_or(|r| r == Rail::Left);
    let xs: Vec<f64> = pairs.iter().filter(on_left).map(|p| p.x_m).collect();
    let (Some(&x_lo), Some(&x_hi)) = (xs.first(), xs.last()) else {
        return Vec::new();
    };
    let centre = 0.5 * (x_lo + x_hi);
    let sign = match reading.direction {
        railwim_model::train::Direction::Up => 1.0,
        railwim_model::train::Direction::Down => -1.0,
    };
    let a = reading.acceleration_mps2;
    let mut marks = Vec::new();
    // A pair's index among its rail's pairs (its position on a two-rail record).
    let mut seen = [0usize; 2];
    for (p, pair) in pairs.iter().enumerate() {
        let position = match pair.rail {
            None => p,
            Some(r) => {
                seen[r.index()] += 1;
                seen[r.index()] - 1
            }
        };
        if !reading.pairs_used.contains(&p) {
            continue;
        }
        let d = sign * (pair.x_m - centre);
        for (j, (&t_c, &v)) in reading
            .crossing_times_s
            .iter()
            .zip(&reading.axle_speeds_mps)
            .enumerate()
        {
            let disc = v * v + 2.0 * a * d;
            if disc < 0.0 || v + disc.sqrt() <= 0.0 {
                continue;
            }
            let delta = 2.0 * d / (v + disc.sqrt());
            let value = match (&reading.rail_readings_n, pair.rail) {
                (Some(rails), Some(r)) => rails[r.index()]
                    .get(j)
                    .and_then(|a| a.get(position))
                    .copied()
                    .flatten(),
                _ => reading
                    .readings_n
                    .get(j)
                    .and_then(|a| a.get(position))
                    .copied()
                    .flatten(),
            };
            if let Some(reading_n) = value {
                marks.push(PulseMark {
                    pair: p,
                    axle: j,
                    time_s: t_c + delta,
                    reading_n,
                });
            }
        }
    }
    marks
}

/// The most points a signal's line is drawn with per pixel of width (its minimum and maximum per
/// pixel column: every pulse's peak is kept however long the record).
const POINTS_PER_PX: usize = 2;

/// The signals picture of a record. The pulses come from reading the record; a record the
/// reading refuses is still drawn, with the reason.
pub fn passage_signals(signals: &Signals, size: Size) -> Result<String, InvalidInput> {
    if signals.pairs.is_empty() {
        return Err(InvalidInput::new("signals.pairs", "holds no gauge pair"));
    }
    if !(signals.sample_rate_hz.is_finite() && signals.sample_rate_hz > 0.0) {
        return Err(InvalidInput::new(
            "signals.sample_rate_hz",
            "must be a finite number greater than 0",
        ));
    }
    let reading = read_signals(signals);
    let (marks, impacts) = match &reading {
        Ok(r) => (pulse_marks(signals, r), impact_marks(signals, r)),
        Err(_) => (Vec::new(), Vec::new()),
    };
    let title = match &reading {
        Ok(r) => format!(
            "pair signals: {} pairs at {} Hz; {} axles read at {:.2} m/s, running {}",
            signals.pairs.len(),
            signals.sample_rate_hz,
            r.crossing_times_s.len(),
            r.speed_mps,
            r.direction.as_str()
        ),
        Err(e) => format!(
            "pair signals: {} pairs at {} Hz; pulses not read ({e})",
            signals.pairs.len(),
            signals.sample_rate_hz
        ),
    };
    let mut svg = Svg::new(size, &title);
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    svg.text(
        8.0,
        h - 6.0,
        "start",
        "line: the pair's load; dots: each axle's pulse as read (its reading, at the fitted time); \
         triangles: an impact seen (filled: plan or stop against the default limits)",
        &[("class", "legend".into())],
    );
    let whole = Area {
        x: 0.0,
        y: FONT_PX + 12.0,
        w,
        h: h - FONT_PX - 12.0 - FONT_PX - 10.0,
    };
    let n = signals.pairs.len();
    let cols = if n > 4 { 2 } else { 1 };
    let dt = 1.0 / signals.sample_rate_hz;
    for (p, panel) in whole.grid(n, cols).into_iter().enumerate() {
        let pair = &signals.pairs[p];
        let area = panel.inner();
        let len = pair.load_n.len();
        let t0 = signals.t0_s;
        let t1 = t0 + len.saturating_sub(1) as f64 * dt;
        let (lo, hi) = pair
            .load_n
            .iter()
            .fold((0.0f64, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v / 1000.0), b.max(v / 1000.0))
            });
        let (x_domain, x_ticks) = ticks(t0, t1.max(t0 + dt), tick_target(area.w));
        let (y_domain, y_ticks) = ticks(lo, hi.max(lo + 1e-3), tick_target(area.h).min(4));
        let x = Scale::new(x_domain, (area.x, area.x + area.w));
        let y = Scale::new(y_domain, (area.y + area.h, area.y));
        let used = reading.as_ref().is_ok_and(|r| r.pairs_used.contains(&p));
        let rail = match pair.rail {
            Some(Rail::Left) => " (left rail)",
            Some(Rail::Right) => " (right rail)",
            None => "",
        };
        svg.panel_title(
            area,
            &format!(
                "pair {} at x = {} m{rail}{}",
                p + 1,
                pair.x_m,
                if reading.is_ok() && !used {
                    ": left out by the reading"
                } else {
                    ""
                }
            ),
        );
        svg.axes(area, &x, &x_ticks, "time (s)", &y, &y_ticks, "load (kN)");
        svg.polyline(
            &decimate(&pair.load_n, area.w, |i, v| {
                (x.map(t0 + i as f64 * dt), y.map(v / 1000.0))
            }),
            &[
                ("class", "signal".into()),
                ("data-pair", p.to_string()),
                ("stroke", "#3060a0".into()),
                ("stroke-width", "1".into()),
            ],
        );
        for m in marks.iter().filter(|m| m.pair == p) {
            svg.element(
                "circle",
                &[
                    ("class", "pulse".into()),
                    ("data-pair", p.to_string()),
                    ("data-axle", m.axle.to_string()),
                    ("data-time-s", m.time_s.to_string()),
                    ("data-value-kn", (m.reading_n / 1000.0).to_string()),
                    ("cx", px(x.map(m.time_s))),
                    ("cy", px(y.map(m.reading_n / 1000.0))),
                    ("r", "3".into()),
                    ("fill", "#d62728".into()),
                ],
            );
        }
        for m in impacts.iter().filter(|m| m.pair == p) {
            let mut attrs = vec![
                ("class", "impact".to_string()),
                ("data-pair", p.to_string()),
                ("data-axle", m.axle.to_string()),
                ("data-time-s", m.time_s.to_string()),
                ("data-peak-kn", (m.peak_n / 1000.0).to_string()),
                ("data-alarm", alarm_name(m.alarm).to_string()),
                ("points", triangle(x.map(m.time_s), area.y + 11.0, 10.0)),
            ];
            attrs.extend(flat_paint(m.alarm));
            svg.titled(
                "polygon",
                &attrs,
                &format!(
                    "axle {}: impact seen at pair {}, peak read {:.1} kN, alarm {}",
                    m.axle + 1,
                    p + 1,
                    m.peak_n / 1000.0,
                    alarm_name(m.alarm)
                ),
            );
        }
    }
    Ok(svg.finish())
}

/// The points of a signal's line: every sample when there are few, else each pixel column's
/// minimum and maximum in time order.
fn decimate(load: &[f64], width_px: f64, at: impl Fn(usize, f64) -> (f64, f64)) -> Vec<(f64, f64)> {
    let columns = (width_px.ceil() as usize).max(1);
    if load.len() <= POINTS_PER_PX * columns {
        return load.iter().enumerate().map(|(i, &v)| at(i, v)).collect();
    }
    let per = load.len().div_ceil(columns);
    let mut out = Vec::with_capacity(2 * columns);
    for (c, chunk) in load.chunks(per).enumerate() {
        let base = c * per;
        let (mut imin, mut imax) = (0, 0);
        for (i, v) in chunk.iter().enumerate() {
            if *v < chunk[imin] {
                imin = i;
            }
            if *v > chunk[imax] {
                imax = i;
            }
        }
        let (a, b) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push(at(base + a, chunk[a]));
        if b != a {
            out.push(at(base + b, chunk[b]));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::testing::{axis, by_class, num, parse, texts};
    use super::*;
    use railwim_wim::simulation::PairSignal;

    /// A record of three equal rectangular-ish pulses per pair: a vehicle of two axles 2.5 m
    /// apart at 20 m/s over pairs 1 m apart (a raised-cosine pulse 0.6 m long per wheel).
    fn record() -> (Signals, f64) {
        let rate = 2000.0;
        let v = 20.0;
        let q = 100_000.0;
        let axles = [0.0, -2.5];
        let pairs: Vec<PairSignal> = (0..4)
            .map(|p| {
                let x_p = 10.0 + p as f64;
                let load_n = (0..1400)
                    .map(|i| {
                        let t = i as f64 / rate;
                        axles
                            .iter()
                            .map(|s| {
                                // The axle's position at t: it starts 5 m before the site.
                                let u = 5.0 + s + v * t - x_p;
                                if u.abs() < 0.3 {
                                    q * (0.5 + 0.5 * (std::f64::consts::PI * u / 0.3).cos()).sqrt()
                                } else {
                                    0.0
                                }
                            })
                            .sum()
                    })
                    .collect();
                PairSignal {
                    x_m: x_p,
                    gap_m: 0.25,
                    load_n,
                    rail: None,
                }
            })
            .collect();
        (
            Signals {
                sample_rate_hz: rate,
                t0_s: 0.0,
                pairs,
            },
            v,
        )
    }

    #[test]
    fn pulses_sit_where_the_wheels_cross_the_pairs() {
        let (signals, v) = record();
        let svg = passage_signals(&signals, Size::new(600, 500).unwrap()).unwrap();
        let doc = parse(&svg);
        let pulses = by_class(&doc, "pulse");
        assert_eq!(pulses.len(), 8, "two axles at four pairs");
        for p in &pulses {
            let pair = num(p, "data-pair") as usize;
            let axle = num(p, "data-axle") as usize;
            // The wheel is over the pair's centre at t = (x_p − 5 − s)/v (the record's truth).
            let s = [0.0, -2.5][axle];
            let want = (signals.pairs[pair].x_m - 5.0 - s) / v;
            let t = num(p, "data-time-s");
            assert!(
                (t - want).abs() < 1.0 / signals.sample_rate_hz,
                "{t} {want}"
            );
            // And drawn there on the panel's time axis.
            let x = axis(&doc, "xtick", pair, "x1");
            assert!((num(p, "cx") - x(t)).abs() < 0.02);
            // Its reading is the plateau's mean: below the peak, above half of it.
            let r = num(p, "data-value-kn");
            assert!(r > 50.0 && r < 100.0, "{r}");
        }
        assert_eq!(by_class(&doc, "signal").len(), 4);
        let t = texts(&doc);
        assert!(t.iter().any(|s| s == "time (s)") && t.iter().any(|s| s == "load (kN)"));
    }

    #[test]
    fn an_impact_seen_is_a_triangle_over_its_strike_coloured_by_its_alarm() {
        use railwim_model::flat::FlatShape;
        use railwim_model::site::SiteInput;
        use railwim_wim::study::flats::{STUDY_LOAD_N, STUDY_MASS_KG, StudyFlat, flat_passage};
        let (v, wheelset) = (20.0, (STUDY_LOAD_N, STUDY_MASS_KG));
        let passage = |flat| flat_passage(&SiteInput::default(), wheelset, flat, v, 7, 1).unwrap();
        // The first angle of a 100 mm sharp flat whose strike lands in a pair's window.
        let p = (0..16)
            .map(|k| {
                passage(Some(StudyFlat {
                    shape: FlatShape::Sharp,
                    length_m: 0.1,
                    angle_rad: std::f64::consts::TAU * k as f64 / 16.0,
                }))
            })
            .find(|p| p.detection.impact.is_some() && p.nearest_offset().is_some_and(|o| o < 0.4))
            .expect("a strike in a window");
        let seen = p.detection.impact.unwrap();
        let strike = p.seen_strike().unwrap();
        let doc_text = passage_signals(&p.signals, Size::new(800, 600).unwrap()).unwrap();
        let doc = parse(&doc_text);
        let marks = by_class(&doc, "impact");
        assert_eq!(marks.len(), 1, "one wheelset, one impact");
        let m = &marks[0];
        assert_eq!(num(m, "data-pair") as usize, seen.pair);
        assert!((num(m, "data-peak-kn") - seen.peak_n / 1000.0).abs() < 1e-6);
        assert_eq!(
            m.attribute("data-alarm").unwrap(),
            alarm_name(p.judged.alarm)
        );
        // At the strike's time: the reading's kinematics put the wheel at the strike's x then.
        let r = read_signals(&p.signals).unwrap();
        let (lo, hi) = p
            .pairs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(x, _)| {
                (a.min(x), b.max(x))
            });
        let t_strike =
            r.crossing_times_s[0] + (strike.x_m - 0.5 * (lo + hi)) / r.axle_speeds_mps[0];
        let t = num(m, "data-time-s");
        assert!(
            (t - t_strike).abs() < 0.4 * p.pairs[seen.pair].1 / v,
            "{t} {t_strike}"
        );
        // A flat-free passage: no triangle.
        let clean = passage(None);
        let doc_text = passage_signals(&clean.signals, Size::new(800, 600).unwrap()).unwrap();
        assert!(by_class(&parse(&doc_text), "impact").is_empty());
    }

    #[test]
    fn a_record_without_pulses_is_drawn_with_the_reason() {
        let (mut signals, _) = record();
        for p in &mut signals.pairs {
            p.load_n.iter_mut().for_each(|v| *v = 0.0);
        }
        let svg = passage_signals(&signals, Size::default()).unwrap();
        let doc = parse(&svg);
        assert!(by_class(&doc, "pulse").is_empty());
        assert!(texts(&doc).iter().any(|s| s.contains("pulses not read")));
    }

    #[test]
    fn a_long_record_keeps_every_peak() {
        let mut load = vec![0.0; 100_000];
        load[31_337] = 5.0;
        load[77_001] = -3.0;
        let pts = decimate(&load, 500.0, |i, v| (i as f64, v));
        assert!(pts.len() <= 1000);
        assert!(pts.contains(&(31_337.0, 5.0)) && pts.contains(&(77_001.0, -3.0)));
    }
}
