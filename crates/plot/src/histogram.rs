//! A calibration's samples, axle by axle: one panel per axle with the histogram of its profiles'
//! P_dyn (`samples_n`), the normal density of its stored mean and Std scaled to the histogram,
//! the mean, and mean ± k·Std with k the `coherent` estimator's prediction factor at 95 %
//! (docs/model.md §7.3): the band a new passage's dynamic load falls in.

use super::{Area, FONT_PX, Scale, Size, Svg, px, tick_target, ticks};
use railwim_model::InvalidInput;
use railwim_wim::band::CalibrationDocument;
use railwim_wim::calibration::Calibration;
use railwim_wim::stats::prediction_factor;

/// The confidence of the marked band: the estimators' default (docs/model.md §7.3).
pub const BAND_CONFIDENCE: f64 = 0.95;

/// The calibration a histogram shows: a single-speed one, or one speed of a band (`speed_mps`,
/// one of its calibrated speeds; default its first). `speed_mps` that is not a calibrated speed
/// is refused naming it.
pub fn pick_speed(
    doc: &CalibrationDocument,
    speed_mps: Option<f64>,
) -> Result<&Calibration, InvalidInput> {
    let speeds: Vec<f64> = match doc {
        CalibrationDocument::Single(c) => vec![c.speed_mps],
        CalibrationDocument::Band(b) => b.speeds_mps.clone(),
    };
    let i = match speed_mps {
        None => 0,
        Some(v) => speeds
            .iter()
            .position(|s| (s - v).abs() <= 1e-9 * s.abs().max(1.0))
            .ok_or_else(|| {
                InvalidInput::new(
                    "speed_mps",
                    format!("{v} m/s is not a calibrated speed of this calibration ({speeds:?})"),
                )
            })?,
    };
    match doc {
        CalibrationDocument::Single(c) => Ok(c),
        CalibrationDocument::Band(b) => b.by_speed.get(i).ok_or_else(|| {
            InvalidInput::new("speed_mps", "the band holds no calibration at that speed")
        }),
    }
}

/// Histogram bins of `samples` over [lo, hi]: the counts (the last bin closed).
pub fn bin_counts(samples: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<usize> {
    let mut counts = vec![0; bins];
    let w = (hi - lo) / bins as f64;
    for &s in samples {
        let i = if w > 0.0 {
            (((s - lo) / w).floor() as isize).clamp(0, bins as isize - 1) as usize
        } else {
            0
        };
        counts[i] += 1;
    }
    counts
}

/// The histogram picture of a calibration document (docs/plots.md).
pub fn calibration_histogram(
    doc: &CalibrationDocument,
    speed_mps: Option<f64>,
    size: Size,
) -> Result<String, InvalidInput> {
    let cal = pick_speed(doc, speed_mps)?;
    let n_axles = cal.samples_n.len();
    let band = matches!(doc, CalibrationDocument::Band(_));
    let title = format!(
        "{} calibration of {}: {} profiles, class {}, {} m/s{}",
        cal.method.as_str(),
        cal.vehicle,
        cal.profiles,
        cal.track_class,
        cal.speed_mps,
        if band { " (one speed of a band)" } else { "" }
    );
    let mut svg = Svg::new(size, &title);
    let k = prediction_factor(BAND_CONFIDENCE, cal.profiles);
    let note = match k {
        Some(k) => format!(
            "dashed: mean ± k·Std, k = {k:.4} (the 95 % prediction factor for N = {})",
            cal.profiles
        ),
        None => "one profile: no Std, no fit".to_string(),
    };
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    svg.text(
        8.0,
        h - 8.0 - FONT_PX,
        "start",
        "bars: profiles per bin; curve: normal fit (stored mean and Std); solid: mean",
        &[("class", "legend".into())],
    );
    svg.text(8.0, h - 6.0, "start", &note, &[("class", "legend".into())]);
    let whole = Area {
        x: 0.0,
        y: FONT_PX + 12.0,
        w,
        h: h - FONT_PX - 12.0 - 2.0 * FONT_PX - 12.0,
    };
    let cols = ((n_axles as f64 * whole.w / whole.h / 1.6).sqrt().ceil() as usize).max(1);
    for (j, panel) in whole.grid(n_axles, cols).into_iter().enumerate() {
        axle_panel(&mut svg, panel, cal, j, k);
    }
    Ok(svg.finish())
}

fn axle_panel(svg: &mut Svg, panel: Area, cal: &Calibration, j: usize, k: Option<f64>) {
    let area = panel.inner();
    let samples: Vec<f64> = cal.samples_n[j].iter().map(|s| s / 1000.0).collect();
    let mean = cal.mean_n.get(j).copied().unwrap_or(f64::NAN) / 1000.0;
    let std = cal.std_n.get(j).copied().unwrap_or(0.0) / 1000.0;
    let n = samples.len();
    let (s_lo, s_hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &s| {
            (a.min(s), b.max(s))
        });
    let half = k.map_or(0.0, |k| k * std);
    let (x_domain, x_ticks) = ticks(
        s_lo.min(mean - half),
        s_hi.max(mean + half),
        tick_target(area.w),
    );
    let bins = ((n as f64).sqrt().ceil() as usize).clamp(1, 40);
    let (b_lo, b_hi) = if s_hi > s_lo {
        (s_lo, s_hi)
    } else {
        let pad = 0.5 * (x_domain.1 - x_domain.0) / 10.0;
        (s_lo - pad, s_lo + pad)
    };
    let counts = bin_counts(&samples, b_lo, b_hi, bins);
    let bw = (b_hi - b_lo) / bins as f64;
    let fit = |x: f64| {
        let z = (x - mean) / std;
        n as f64 * bw * (-0.5 * z * z).exp() / (std * (2.0 * std::f64::consts::PI).sqrt())
    };
    let peak = if std > 0.0 { fit(mean) } else { 0.0 };
    let top = (counts.iter().copied().max().unwrap_or(0) as f64).max(peak);
    let (y_domain, y_ticks) = ticks(0.0, top.max(1.0), tick_target(area.h).min(5));
    let x = Scale::new(x_domain, (area.x, area.x + area.w));
    let y = Scale::new(y_domain, (area.y + area.h, area.y));
    svg.panel_title(
        area,
        &format!("axle {}: mean {:.2} kN, Std {:.3} kN", j + 1, mean, std),
    );
    svg.axes(area, &x, &x_ticks, "load (kN)", &y, &y_ticks, "count");
    for (i, &c) in counts.iter().enumerate() {
        let (lo, hi) = (b_lo + i as f64 * bw, b_lo + (i + 1) as f64 * bw);
        let (x0, x1) = (x.map(lo), x.map(hi));
        let (y0, y1) = (y.map(c as f64), y.map(0.0));
        svg.element(
            "rect",
            &[
                ("class", "bar".into()),
                ("data-axle", j.to_string()),
                ("data-count", c.to_string()),
                ("data-lo-kn", lo.to_string()),
                ("data-hi-kn", hi.to_string()),
                ("x", px(x0)),
                ("y", px(y0)),
                ("width", px((x1 - x0).max(0.0))),
                ("height", px((y1 - y0).max(0.0))),
                ("fill", "#9ecae1".into()),
                ("stroke", "#3182bd".into()),
                ("stroke-width", "0.5".into()),
            ],
        );
    }
    if std > 0.0 {
        let pts: Vec<(f64, f64)> = (0..=120)
            .map(|i| {
                let v = x_domain.0 + (x_domain.1 - x_domain.0) * i as f64 / 120.0;
                (x.map(v), y.map(fit(v)))
            })
            .collect();
        svg.polyline(
            &pts,
            &[
                ("class", "fit".into()),
                ("stroke", "#d62728".into()),
                ("stroke-width", "1.5".into()),
            ],
        );
    }
    let vline = |svg: &mut Svg, class: &str, v: f64, dash: Option<&str>| {
        let mut attrs = vec![
            ("class", class.to_string()),
            ("data-axle", j.to_string()),
            ("data-value-kn", v.to_string()),
            ("stroke", "#222".to_string()),
            ("stroke-width", "1.5".to_string()),
        ];
        if let Some(d) = dash {
            attrs.push(("stroke-dasharray", d.to_string()));
        }
        svg.line((x.map(v), area.y), (x.map(v), area.y + area.h), &attrs);
    };
    vline(svg, "mean", mean, None);
    if let Some(k) = k {
        vline(svg, "band-low", mean - k * std, Some("5 3"));
        vline(svg, "band-high", mean + k * std, Some("5 3"));
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{axis, by_class, num, parse, texts};
    use super::*;

    /// A calibration with known samples (the statistics as the calibration stores them:
    /// mean, Std with n − 1).
    fn calibration(samples: Vec<Vec<f64>>) -> Calibration {
        let mean: Vec<f64> = samples
            .iter()
            .map(|s| railwim_wim::stats::mean(s))
            .collect();
        let std: Vec<f64> = samples
            .iter()
            .map(|s| railwim_wim::stats::sample_std(s))
            .collect();
        let n = samples[0].len() as u32;
        serde_json::from_value(serde_json::json!({
            "method": "vehicle", "vehicle": "wagon <\"x\">", "speed_mps": 40.0, "track_class": 7,
            "profiles": n, "unsprung_mass_kg": vec![1000.0; samples.len()],
            "static_n": vec![195000.0; samples.len()], "mean_n": mean, "std_n": std,
            "p_dyn_n": vec![0.0; samples.len()], "samples_n": samples,
        }))
        .unwrap()
    }

    #[test]
    fn bars_count_every_profile_and_the_lines_sit_at_the_stored_statistics() {
        // 30 profiles per axle on a regular grid (a known histogram) and a second axle shifted.
        let a: Vec<f64> = (0..30).map(|i| 194_000.0 + 70.0 * i as f64).collect();
        let b: Vec<f64> = a.iter().map(|v| v + 3000.0).collect();
        let cal = calibration(vec![a.clone(), b]);
        let svg =
            calibration_histogram(&cal.clone().into(), None, Size::new(600, 400).unwrap()).unwrap();
        let doc = parse(&svg);
        assert_eq!(doc.root_element().attribute("width"), Some("600"));
        let bars = by_class(&doc, "bar");
        for axle in 0..2 {
            let mine: Vec<_> = bars
                .iter()
                .filter(|b| b.attribute("data-axle") == Some(&axle.to_string()))
                .collect();
            // ceil(√30) = 6 bins of 5 samples each.
            assert_eq!(mine.len(), 6);
            let total: f64 = mine.iter().map(|b| num(b, "data-count")).sum();
            assert_eq!(total, 30.0);
            // Bar heights are the counts on the y axis: height = y(0) − y(count).
            let y = axis(&doc, "ytick", axle, "y1");
            for b in &mine {
                let want = y(0.0) - y(num(b, "data-count"));
                assert!((num(b, "height") - want).abs() < 0.02, "{b:?}");
            }
            // The mean line at the stored mean on the x axis, the band at mean ± k·Std.
            let x = axis(&doc, "xtick", axle, "x1");
            let mean = cal.mean_n[axle] / 1000.0;
            let line = by_class(&doc, "mean")[axle];
            assert!((num(&line, "x1") - x(mean)).abs() < 0.02);
            let k = prediction_factor(0.95, 30).unwrap();
            let high = by_class(&doc, "band-high")[axle];
            let want = x(mean + k * cal.std_n[axle] / 1000.0);
            assert!((num(&high, "x1") - want).abs() < 0.02);
        }
        // The samples' sample mean is the mean drawn (an independent sum).
        let m = a.iter().sum::<f64>() / 30.0 / 1000.0;
        assert!((num(&by_class(&doc, "mean")[0], "data-value-kn") - m).abs() < 1e-9);
        let t = texts(&doc);
        assert!(t.iter().any(|s| s == "load (kN)") && t.iter().any(|s| s == "count"));
        assert!(t.iter().any(|s| s.contains("wagon <\"x\">")), "{t:?}");
    }

    #[test]
    fn the_fit_is_the_normal_density_scaled_to_the_bars() {
        let a: Vec<f64> = (0..50)
            .map(|i| 195_000.0 + 500.0 * ((i as f64 + 0.5) / 50.0 - 0.5))
            .collect();
        let cal = calibration(vec![a]);
        let svg = calibration_histogram(&cal.clone().into(), None, Size::default()).unwrap();
        let doc = parse(&svg);
        let fit = by_class(&doc, "fit")[0];
        let x = axis(&doc, "xtick", 0, "x1");
        let y = axis(&doc, "ytick", 0, "y1");
        // The curve's highest point (smallest y) is at the mean, with height N·Δ·φ(0)/Std.
        let pts: Vec<(f64, f64)> = fit
            .attribute("points")
            .unwrap()
            .split(' ')
            .map(|p| {
                let (a, b) = p.split_once(',').unwrap();
                (a.parse().unwrap(), b.parse().unwrap())
            })
            .collect();
        let top = pts
            .iter()
            .cloned()
            .fold((0.0, f64::INFINITY), |m, p| if p.1 < m.1 { p } else { m });
        let (mean, std) = (cal.mean_n[0] / 1000.0, cal.std_n[0] / 1000.0);
        let bars = by_class(&doc, "bar");
        let bw = num(&bars[0], "data-hi-kn") - num(&bars[0], "data-lo-kn");
        let peak = 50.0 * bw / (std * (2.0 * std::f64::consts::PI).sqrt());
        assert!((top.1 - y(peak)).abs() < 0.5, "{} {}", top.1, y(peak));
        // One of 121 points: within a step of the mean.
        assert!((top.0 - x(mean)).abs() < (x(mean + 0.2) - x(mean)).abs() + 5.0);
    }

    #[test]
    fn a_band_shows_the_speed_asked_for() {
        let a: Vec<f64> = (0..10).map(|i| 195_000.0 + 10.0 * i as f64).collect();
        let mut c1 = calibration(vec![a.clone()]);
        let mut c2 = calibration(vec![a.iter().map(|v| v + 1000.0).collect()]);
        c1.speed_mps = 20.0;
        c2.speed_mps = 30.0;
        let band = CalibrationDocument::Band(railwim_wim::band::BandCalibration {
            method: c1.method,
            vehicle: c1.vehicle.clone(),
            track_class: 7,
            profiles: 10,
            seed: 0,
            generator: c1.generator.clone(),
            speeds_mps: vec![20.0, 30.0],
            by_speed: vec![c1, c2.clone()],
        });
        let svg = calibration_histogram(&band, Some(30.0), Size::default()).unwrap();
        let doc = parse(&svg);
        let m = num(&by_class(&doc, "mean")[0], "data-value-kn");
        assert!((m - c2.mean_n[0] / 1000.0).abs() < 1e-9);
        let e = calibration_histogram(&band, Some(25.0), Size::default()).unwrap_err();
        assert_eq!(e.field, "speed_mps");
    }
}
