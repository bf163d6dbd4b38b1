//! The SVG pictures (docs/plots.md), over REST in-process (as tests/service/api.rs) and from the CLI (as
//! tests/service/cli.rs): each picture parsed as XML, its marks read back and checked against the stored
//! JSON they were drawn from — the histogram's bars add up to the profiles, the mean line sits at
//! the stored mean on the drawn axis, a simulated static load's ring lies inside its interval bar
//! exactly when the interval covers it, an overloaded vehicle carries the "overloaded" label, the
//! pulses sit on the signal where the reading found them; and the refusals (bad size, unknown id,
//! a calibration not yet succeeded) as problem+json naming what is wrong.

use crate::common;

use std::process::Command;
use std::time::Duration;

use axum::http::{StatusCode, header};
use common::svc::{Svc, oneshot};
use roxmltree::{Document, Node};
use serde_json::{Value, json};

fn parse(svg: &str) -> Document<'_> {
    Document::parse(svg).unwrap_or_else(|e| panic!("not XML: {e}"))
}

fn by_class<'a, 'i>(doc: &'a Document<'i>, class: &str) -> Vec<Node<'a, 'i>> {
    doc.descendants()
        .filter(|n| n.attribute("class") == Some(class))
        .collect()
}

fn num(n: &Node, attr: &str) -> f64 {
    n.attribute(attr)
        .unwrap_or_else(|| panic!("no {attr} on {n:?}"))
        .parse()
        .unwrap_or_else(|e| panic!("{attr} on {n:?}: {e}"))
}

/// The value → pixel map of one panel's axis, rebuilt from its first and last ticks.
fn axis(doc: &Document, class: &str, panel: usize, coord: &str) -> impl Fn(f64) -> f64 {
    let run: Vec<(f64, f64)> = by_class(doc, class)
        .iter()
        .filter(|t| t.attribute("data-panel") == Some(panel.to_string().as_str()))
        .map(|t| (num(t, "data-value"), num(t, coord)))
        .collect();
    assert!(run.len() >= 2, "panel {panel}: {} {class}s", run.len());
    let ((v0, p0), (v1, p1)) = (run[0], run[run.len() - 1]);
    move |v| p0 + (v - v0) / (v1 - v0) * (p1 - p0)
}

fn texts(doc: &Document) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").to_string())
        .collect()
}

/// What every picture must be: SVG of the asked size, generic fonts, text legible at 600 px, no
/// script or link.
fn check_picture(svg: &str, width: u32, height: u32) {
    let doc = parse(svg);
    let root = doc.root_element();
    assert!(root.has_tag_name(("http://www.w3.org/2000/svg", "svg")));
    assert_eq!(root.attribute("width"), Some(width.to_string().as_str()));
    assert_eq!(root.attribute("height"), Some(height.to_string().as_str()));
    assert_eq!(root.attribute("font-family"), Some("sans-serif"));
    assert!(num(&root, "font-size") >= 11.0);
    for n in doc.descendants() {
        assert!(!n.has_tag_name("script") && !n.has_tag_name("a") && !n.has_tag_name("image"));
        assert!(n.attributes().all(|a| !a.name().contains("href")), "{n:?}");
        if let Some(f) = n.attribute("font-size") {
            assert!(f.parse::<f64>().unwrap() >= 11.0, "{n:?}");
        }
    }
}

/// The histogram's bars add up to the profiles, axle by axle, and the mean line sits at the
/// stored mean on the panel's axis.
fn check_histogram(svg: &str, cal: &Value) {
    let doc = parse(svg);
    let samples = cal["samples_n"].as_array().expect("samples");
    let bars = by_class(&doc, "bar");
    for (j, s) in samples.iter().enumerate() {
        let total: f64 = bars
            .iter()
            .filter(|b| b.attribute("data-axle") == Some(j.to_string().as_str()))
            .map(|b| num(b, "data-count"))
            .sum();
        assert_eq!(total as usize, s.as_array().unwrap().len(), "axle {j}");
        let mean_kn = cal["mean_n"][j].as_f64().unwrap() / 1000.0;
        let x = axis(&doc, "xtick", j, "x1");
        let line = by_class(&doc, "mean")[j];
        assert!((num(&line, "x1") - x(mean_kn)).abs() < 0.02, "axle {j}");
        // The mean drawn is the samples' mean (an independent sum).
        let xs: Vec<f64> = s
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let m = xs.iter().sum::<f64>() / xs.len() as f64 / 1000.0;
        assert!((m - mean_kn).abs() < 1e-6, "{m} {mean_kn}");
    }
    let t = texts(&doc);
    assert!(t.iter().any(|s| s == "load (kN)") && t.iter().any(|s| s == "count"));
}

/// The marks of `class` in the panel of `kind` (`data-kind`).
fn of_kind<'a, 'i>(doc: &'a Document<'i>, class: &str, kind: &str) -> Vec<Node<'a, 'i>> {
    by_class(doc, class)
        .into_iter()
        .filter(|n| n.attribute("data-kind") == Some(kind))
        .collect()
}

/// The text marks over the bars of `kind`, as (bar index, text).
fn marks(doc: &Document, kind: &str) -> Vec<(String, String)> {
    of_kind(doc, "mark", kind)
        .iter()
        .map(|m| {
            (
                m.attribute("data-index").unwrap().to_string(),
                m.text().unwrap().to_string(),
            )
        })
        .collect()
}

/// Each truth ring lies inside its bar's y-range exactly when the interval covers the truth;
/// `kind` is `axle` or `vehicle`, `items` the JSON intervals, `truth` in N. Returns how many
/// were covered.
fn check_rings(doc: &Document, kind: &str, items: &[Value], truth: &[f64], panel: usize) -> usize {
    let of_kind = |class: &str| of_kind(doc, class, kind);
    let (bars, rings) = (of_kind("interval"), of_kind("truth"));
    assert_eq!(bars.len(), items.len());
    assert_eq!(rings.len(), truth.len());
    let y = axis(doc, "ytick", panel, "y1");
    let mut covered = 0;
    for (i, item) in items.iter().enumerate() {
        let (min, max) = (
            item["min_n"].as_f64().unwrap(),
            item["max_n"].as_f64().unwrap(),
        );
        let (top, bottom) = (
            num(&bars[i], "y"),
            num(&bars[i], "y") + num(&bars[i], "height"),
        );
        assert!((top - y(max / 1000.0)).abs() < 0.02 && (bottom - y(min / 1000.0)).abs() < 1.02);
        let cy = num(&rings[i], "cy");
        assert!((cy - y(truth[i] / 1000.0)).abs() < 0.02);
        let covers = min <= truth[i] && truth[i] <= max;
        assert_eq!(top <= cy && cy <= bottom, covers, "{kind} {i}");
        covered += usize::from(covers);
    }
    covered
}

/// The pulses: one per axle at every pair the reading used, each on its panel's time axis at its
/// time, and there on the signal: the record's sample at that time is within 10 % of the reading.
fn check_pulses(svg: &str, sim: &Value) -> usize {
    let doc = parse(svg);
    let pulses = by_class(&doc, "pulse");
    let rate = sim["signals"]["sample_rate_hz"].as_f64().unwrap();
    let t0 = sim["signals"]["t0_s"].as_f64().unwrap_or(0.0);
    for p in &pulses {
        let pair = num(p, "data-pair") as usize;
        let t = num(p, "data-time-s");
        let x = axis(&doc, "xtick", pair, "x1");
        assert!((num(p, "cx") - x(t)).abs() < 0.02);
        let load = sim["signals"]["pairs"][pair]["load_n"].as_array().unwrap();
        let i = ((t - t0) * rate).round() as usize;
        let at = load[i].as_f64().unwrap() / 1000.0;
        let r = num(p, "data-value-kn");
        assert!(
            (at - r).abs() < 0.1 * r,
            "pair {pair}: {at} kN against {r} kN"
        );
    }
    let t = texts(&doc);
    assert!(t.iter().any(|s| s == "time (s)") && t.iter().any(|s| s == "load (kN)"));
    pulses.len()
}

async fn get_svg(svc: &Svc, uri: &str) -> (StatusCode, String, String) {
    let (s, h, bytes) = oneshot(&svc.router, "GET", uri, &[], None).await;
    let ct = h
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    (s, ct, String::from_utf8(bytes).expect("utf-8"))
}

async fn post_ok(svc: &Svc, uri: &str, body: Value, want: StatusCode) -> Value {
    let (s, _, v) = svc.post(uri, body).await;
    assert_eq!(s, want, "{uri}: {v}");
    v
}

fn static_loads(sim: &Value) -> Vec<f64> {
    sim["static_axle_loads_n"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pictures_over_rest_are_drawn_from_the_stored_results() {
    // A profile delay keeps the job unfinished long enough to be asked for its picture.
    let svc = Svc::start(1, 40).await;
    let acc = post_ok(
        &svc,
        "/v1/calibrations",
        json!({"vehicle": "freight-wagon", "track_class": 7, "speed_mps": 30.0, "profiles": 12, "seed": 1}),
        StatusCode::ACCEPTED,
    )
    .await;
    let cal_id = acc["id"].as_str().unwrap().to_string();
    let (s, ct, body) = get_svg(&svc, &format!("/v1/calibrations/{cal_id}/histogram.svg")).await;
    assert_eq!(s, StatusCode::CONFLICT, "{body}");
    assert!(ct.starts_with("application/problem+json"));
    let job = svc.wait_for(&cal_id, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");

    // The histogram, at the size asked for.
    let (s, ct, svg) = get_svg(
        &svc,
        &format!("/v1/calibrations/{cal_id}/histogram.svg?width=640&height=420"),
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{svg}");
    assert_eq!(ct, "image/svg+xml");
    check_picture(&svg, 640, 420);
    check_histogram(&svg, &job["result"]);
    let (_, _, svg) = get_svg(&svc, &format!("/v1/calibrations/{cal_id}/histogram.svg")).await;
    check_picture(&svg, 800, 500);

    // One wagon, simulated and estimated against line category C (20 t): its 21.8 t axles are over.
    let sim = post_ok(
        &svc,
        "/v1/simulations",
        json!({"vehicle": "freight-wagon", "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 11}}),
        StatusCode::CREATED,
    )
    .await;
    let sim_id = sim["id"].as_str().unwrap().to_string();
    let est = post_ok(
        &svc,
        "/v1/estimates",
        json!({"simulation_id": sim_id, "calibration_id": cal_id, "line_category": "C"}),
        StatusCode::CREATED,
    )
    .await;
    let est_id = est["id"].as_str().unwrap();
    let (s, ct, svg) = get_svg(
        &svc,
        &format!("/v1/estimates/{est_id}/intervals.svg?width=600"),
    )
    .await;
    assert_eq!((s, ct.as_str()), (StatusCode::OK, "image/svg+xml"), "{svg}");
    check_picture(&svg, 600, 500);
    let doc = parse(&svg);
    let truth = static_loads(&sim);
    let covered = check_rings(&doc, "axle", est["axles"].as_array().unwrap(), &truth, 0);
    println!("estimate: {covered} of {} axles covered", truth.len());
    let limit = by_class(&doc, "limit")[0];
    let y = axis(&doc, "ytick", 0, "y1");
    assert!((num(&limit, "y1") - y(20.0 * 9.80665)).abs() < 0.02);
    let statuses: Vec<&str> = by_class(&doc, "interval")
        .iter()
        .map(|b| b.attribute("data-status").unwrap())
        .collect();
    let want: Vec<&str> = est["axles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["limit"]["status"].as_str().unwrap())
        .collect();
    assert_eq!(statuses, want);
    assert!(texts(&doc).iter().any(|t| t == "static axle load (kN)"));

    // The passage's signals with the pulses as read: two axles at each of the six pairs.
    let (s, ct, svg) = get_svg(
        &svc,
        &format!("/v1/simulations/{sim_id}/signals.svg?height=700"),
    )
    .await;
    assert_eq!((s, ct.as_str()), (StatusCode::OK, "image/svg+xml"), "{svg}");
    check_picture(&svg, 800, 700);
    assert_eq!(check_pulses(&svg, &sim), 2 * 6);

    // A train of a lightly loaded wagon (15.3 t per axle) and a loaded one (21.8 t) against C.
    let train_sim = post_ok(
        &svc,
        "/v1/simulations",
        json!({"speed_mps": 30.0, "profile": {"track_class": 7, "seed": 12},
            "train": {"vehicles": [
                {"vehicle": "freight-wagon", "axle_loads_n": [150000.0, 150000.0]},
                {"vehicle": "freight-wagon", "gap_m": 6.0}]}}),
        StatusCode::CREATED,
    )
    .await;
    let train = post_ok(
        &svc,
        "/v1/trains",
        json!({"simulation_id": train_sim["id"], "calibration_ids": [cal_id], "line_category": "C"}),
        StatusCode::CREATED,
    )
    .await;
    let trn_id = train["id"].as_str().unwrap();
    let (s, ct, svg) = get_svg(&svc, &format!("/v1/trains/{trn_id}/intervals.svg")).await;
    assert_eq!((s, ct.as_str()), (StatusCode::OK, "image/svg+xml"), "{svg}");
    check_picture(&svg, 800, 500);
    let doc = parse(&svg);
    let truth = static_loads(&train_sim);
    check_rings(&doc, "axle", train["axles"].as_array().unwrap(), &truth, 0);
    let vehicles = train["vehicles"].as_array().unwrap();
    let vehicle_truth: Vec<f64> = vehicles
        .iter()
        .map(|v| {
            let (a, n) = (
                v["first_axle"].as_u64().unwrap() as usize,
                v["axle_count"].as_u64().unwrap() as usize,
            );
            truth[a..a + n].iter().sum()
        })
        .collect();
    check_rings(&doc, "vehicle", vehicles, &vehicle_truth, 1);
    // The loaded wagon is over, in the JSON and in the picture, by its label; the light one is not.
    let over: Vec<u64> = train["overloads"]["over"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["position"].as_u64().unwrap())
        .collect();
    assert_eq!(over, [1]);
    assert_eq!(
        marks(&doc, "vehicle"),
        [("1".to_string(), "overloaded".to_string())]
    );
    let names: Vec<&str> = by_class(&doc, "name")
        .iter()
        .map(|n| n.text().unwrap())
        .collect();
    assert_eq!(names, ["freight-wagon", "freight-wagon"]);

    // Refusals: problem+json naming the parameter, or the id that is not there.
    for (uri, field) in [
        (
            format!("/v1/estimates/{est_id}/intervals.svg?width=100"),
            "width",
        ),
        (
            format!("/v1/trains/{trn_id}/intervals.svg?width=abc"),
            "width",
        ),
        (
            format!("/v1/simulations/{sim_id}/signals.svg?height=4001"),
            "height",
        ),
        (
            format!("/v1/calibrations/{cal_id}/histogram.svg?speed_mps=31"),
            "speed_mps",
        ),
    ] {
        let (s, ct, body) = get_svg(&svc, &uri).await;
        assert_eq!(s, StatusCode::BAD_REQUEST, "{uri}: {body}");
        assert!(ct.starts_with("application/problem+json"), "{uri}");
        let p: Value = serde_json::from_str(&body).unwrap();
        assert_eq!(p["field"], field, "{uri}: {p}");
    }
    for uri in [
        "/v1/calibrations/cal_0000/histogram.svg",
        "/v1/estimates/est_0000/intervals.svg",
        "/v1/trains/trn_0000/intervals.svg",
        "/v1/simulations/sim_0000/signals.svg",
    ] {
        let (s, ct, body) = get_svg(&svc, uri).await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{uri}: {body}");
        assert!(ct.starts_with("application/problem+json"), "{uri}");
    }
    svc.stop().await;
}

/// The side-to-side bars of `kind` (`axle-side`, `vehicle-side`) in panel `panel`: each drawn from
/// its JSON difference's `ratio_min`–`ratio_max` (in %) on the drawn axis, the simulated ratio
/// `truth` as a ring inside the bar when the interval covers it, the ±(L − 1)/(L + 1) limit lines
/// at their ratios; returns the bars' `data-status` in order.
fn check_sides(
    doc: &Document,
    kind: &str,
    sides: &[&Value],
    truth: &[f64],
    panel: usize,
) -> Vec<String> {
    let of_kind = |class: &str| of_kind(doc, class, kind);
    let (bars, rings) = (of_kind("interval"), of_kind("truth"));
    assert_eq!(
        (bars.len(), rings.len()),
        (sides.len(), truth.len()),
        "{kind}"
    );
    let y = axis(doc, "ytick", panel, "y1");
    for ((b, d), (ring, t)) in bars.iter().zip(sides).zip(rings.iter().zip(truth)) {
        let (lo, hi) = (
            100.0 * d["ratio_min"].as_f64().unwrap(),
            100.0 * d["ratio_max"].as_f64().unwrap(),
        );
        let (top, bottom) = (num(b, "y"), num(b, "y") + num(b, "height"));
        assert!(
            (top - y(hi)).abs() < 0.02 && (bottom - y(lo)).abs() < 1.02,
            "{kind}: {d}"
        );
        let cy = num(ring, "cy");
        assert!(
            (cy - y(100.0 * t)).abs() < 0.02,
            "{kind}: ring at {cy} for {t}"
        );
        // A bar is at least 1 px high, so only a covered truth is sure to be inside it.
        let covers = lo <= 100.0 * t && 100.0 * t <= hi;
        assert!(!covers || (top <= cy && cy <= bottom), "{kind}: {d} {t}");
    }
    let l = sides[0]["wheel_load_ratio_limit"].as_f64().unwrap();
    let r = 100.0 * (l - 1.0) / (l + 1.0);
    let limits: Vec<f64> = of_kind("limit")
        .iter()
        .map(|n| {
            assert!((num(n, "y1") - y(num(n, "data-value-pct"))).abs() < 0.02);
            num(n, "data-value-pct")
        })
        .collect();
    assert_eq!(limits.len(), 2);
    assert!(
        (limits[0] - r).abs() < 1e-9 && (limits[1] + r).abs() < 1e-9,
        "{limits:?}"
    );
    bars.iter()
        .map(|b| b.attribute("data-status").unwrap().to_string())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_rail_pictures_show_the_side_to_side_ratios_and_mark_the_badly_loaded() {
    let svc = Svc::start(1, 0).await;
    let site = svc.two_rail_site().await;
    let site_id = site["id"].as_str().unwrap().to_string();
    let acc = post_ok(
        &svc,
        "/v1/calibrations",
        json!({"site_id": site_id, "vehicle": "freight-wagon", "speed_mps": 20.0,
            "profiles": 12, "seed": 1}),
        StatusCode::ACCEPTED,
    )
    .await;
    let job = svc
        .wait_for(acc["id"].as_str().unwrap(), &["succeeded", "failed"])
        .await;
    assert_eq!(job["status"], "succeeded", "{job}");
    // Two wagons of 160 kN per axle: the first loaded evenly, the second 60/40 side to side (a
    // wheel-load ratio of 1.5:1 against the default 1.25:1).
    let wheels = |left: f64| {
        json!([
            left * 160e3,
            (1.0 - left) * 160e3,
            left * 160e3,
            (1.0 - left) * 160e3
        ])
    };
    let sim = post_ok(
        &svc,
        "/v1/simulations",
        json!({"site_id": site_id, "speed_mps": 20.0, "profile": {"track_class": 7, "seed": 4},
            "train": {"vehicles": [
                {"vehicle": "freight-wagon", "wheel_loads_n": wheels(0.5)},
                {"vehicle": "freight-wagon", "wheel_loads_n": wheels(0.6)}]}}),
        StatusCode::CREATED,
    )
    .await;
    let train = post_ok(
        &svc,
        "/v1/trains",
        json!({"simulation_id": sim["id"], "site_id": site_id}),
        StatusCode::CREATED,
    )
    .await;
    let badly: Vec<u64> = train["imbalances"]["over"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["position"].as_u64().unwrap())
        .collect();
    assert_eq!(badly, [1], "{}", train["imbalances"]);
    let trn_id = train["id"].as_str().unwrap();
    let (s, ct, svg) = get_svg(&svc, &format!("/v1/trains/{trn_id}/intervals.svg")).await;
    assert_eq!((s, ct.as_str()), (StatusCode::OK, "image/svg+xml"), "{svg}");
    check_picture(&svg, 800, 500);
    let doc = parse(&svg);
    // Axles, vehicles, then the vehicles' side-to-side ratios, marked by the train's summary.
    let vehicles = train["vehicles"].as_array().unwrap();
    let sides: Vec<&Value> = vehicles.iter().map(|v| &v["side_to_side"]).collect();
    // The simulated ratios, from the stored simulation's wheel loads on each rail.
    let wheel_loads = |sim: &Value, rail: &str| -> Vec<f64> {
        sim["rails"][rail]["static_wheel_loads_n"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let ratio = |sim: &Value, axles: std::ops::Range<usize>| {
        let (l, r) = (wheel_loads(sim, "left"), wheel_loads(sim, "right"));
        let (l, r): (f64, f64) = (l[axles.clone()].iter().sum(), r[axles].iter().sum());
        (l - r) / (l + r)
    };
    let truth: Vec<f64> = vehicles
        .iter()
        .map(|v| {
            let a = v["first_axle"].as_u64().unwrap() as usize;
            ratio(&sim, a..a + v["axle_count"].as_u64().unwrap() as usize)
        })
        .collect();
    assert!(
        truth[0].abs() < 1e-12 && (truth[1] - 0.2).abs() < 1e-12,
        "{truth:?}"
    );
    assert_eq!(
        check_sides(&doc, "vehicle-side", &sides, &truth, 2),
        ["within", "over"]
    );
    assert_eq!(
        marks(&doc, "vehicle-side"),
        [("1".to_string(), "badly loaded".to_string())]
    );
    assert!(texts(&doc).iter().any(|t| t == "ΔQ/(Q_L + Q_R) (%)"));

    // One wagon's estimate: its axles' ratios below its loads, each marked by its own verdict.
    let one = post_ok(
        &svc,
        "/v1/simulations",
        json!({"site_id": site_id, "vehicle": "freight-wagon", "speed_mps": 20.0,
            "profile": {"track_class": 7, "seed": 5}, "wheel_loads_n": wheels(0.6)}),
        StatusCode::CREATED,
    )
    .await;
    let est = post_ok(
        &svc,
        "/v1/estimates",
        json!({"calibration_id": acc["id"], "simulation_id": one["id"], "site_id": site_id}),
        StatusCode::CREATED,
    )
    .await;
    let est_id = est["id"].as_str().unwrap();
    let (s, _, svg) = get_svg(&svc, &format!("/v1/estimates/{est_id}/intervals.svg")).await;
    assert_eq!(s, StatusCode::OK, "{svg}");
    check_picture(&svg, 800, 500);
    let doc = parse(&svg);
    let axles = est["axles"].as_array().unwrap();
    let sides: Vec<&Value> = axles.iter().map(|a| &a["side_to_side"]).collect();
    let want: Vec<&str> = sides
        .iter()
        .map(|d| d["imbalance"].as_str().unwrap())
        .collect();
    assert_eq!(want, ["over", "over"]);
    let truth = [ratio(&one, 0..1), ratio(&one, 1..2)];
    assert_eq!(check_sides(&doc, "axle-side", &sides, &truth, 1), want);
    svc.stop().await;
}

async fn wait_study(svc: &Svc, id: &str) -> Value {
    let mut stall = common::Stall::default();
    loop {
        let (s, job) = svc.get(&format!("/v1/studies/{id}")).await;
        assert_eq!(s, StatusCode::OK, "{job}");
        match job["status"].as_str() {
            Some("succeeded") => return job,
            Some("failed" | "cancelled") => panic!("study {id}: {job}"),
            _ => {}
        }
        stall.watch(common::job_state(&job), &format!("study {id}"));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn study_pictures_are_drawn_from_the_stored_reports() {
    // A step delay (test hooks) keeps the layout study unfinished when its picture is first asked.
    let svc = Svc::start(1, 40).await;
    let acc = post_ok(
        &svc,
        "/v1/studies",
        json!({"kind": "layout", "vehicle": "freight-wagon", "track_class": 6, "speeds_mps": [15.0],
               "max_pairs": 4, "max_cribs": 12, "profiles": 8, "trials": 16, "seed": 2}),
        StatusCode::ACCEPTED,
    )
    .await;
    let layout_id = acc["id"].as_str().unwrap().to_string();
    if cfg!(feature = "test-hooks") {
        let (s, ct, body) = get_svg(&svc, &format!("/v1/studies/{layout_id}/plot.svg")).await;
        assert_eq!(s, StatusCode::CONFLICT, "{body}");
        assert!(ct.starts_with("application/problem+json"));
        assert!(body.contains("needs a succeeded study"), "{body}");
    }
    let job = wait_study(&svc, &layout_id).await;
    let (s, ct, svg) = get_svg(
        &svc,
        &format!("/v1/studies/{layout_id}/plot.svg?width=600&height=400"),
    )
    .await;
    assert_eq!((s, ct.as_str()), (StatusCode::OK, "image/svg+xml"), "{svg}");
    check_picture(&svg, 600, 400);
    // Every stored layout is a mark at its number of pairs and half-width, on the drawn axes.
    let doc = parse(&svg);
    let (x, y) = (axis(&doc, "xtick", 0, "x1"), axis(&doc, "ytick", 0, "y1"));
    let rows = job["result"]["layouts"].as_array().unwrap();
    let marks = by_class(&doc, "layout");
    assert_eq!(marks.len(), rows.len());
    for (m, r) in marks.iter().zip(rows) {
        let pairs = r["pairs"].as_f64().unwrap();
        let pct = 100.0 * r["half_width_rel"].as_f64().unwrap();
        assert_eq!(num(m, "data-pairs"), pairs);
        assert!((num(m, "data-half-width-pct") - pct).abs() < 1e-9, "{m:?}");
        assert!((num(m, "cx") - x(pairs)).abs() < 0.02 && (num(m, "cy") - y(pct)).abs() < 0.02);
    }
    let target = &by_class(&doc, "target")[0];
    assert!((num(target, "y1") - y(2.0)).abs() < 0.02, "the 2 % target");
    assert_eq!(
        by_class(&doc, "cheapest").len(),
        usize::from(!job["result"]["cheapest"].is_null())
    );

    // The sensitivity study: one point per train, class and speed at the mean of its rows.
    let acc = post_ok(
        &svc,
        "/v1/studies",
        json!({"kind": "sensitivity", "speeds_mps": [20.0, 40.0], "track_classes": [4, 7],
               "trains": ["freight-wagon"], "contact": ["est", "din+"],
               "railpad_stiffness_kn_per_mm": [100.0], "railpad_damping_kns_per_m": [20.0],
               "profiles": 1, "seed": 1}),
        StatusCode::ACCEPTED,
    )
    .await;
    let sens_id = acc["id"].as_str().unwrap().to_string();
    let job = wait_study(&svc, &sens_id).await;
    let (s, ct, svg) = get_svg(&svc, &format!("/v1/studies/{sens_id}/plot.svg")).await;
    assert_eq!((s, ct.as_str()), (StatusCode::OK, "image/svg+xml"), "{svg}");
    check_picture(&svg, 800, 500);
    let doc = parse(&svg);
    let (x, y) = (axis(&doc, "xtick", 0, "x1"), axis(&doc, "ytick", 0, "y1"));
    let rows = job["result"]["rows"].as_array().unwrap();
    let points = by_class(&doc, "point");
    assert_eq!(points.len(), 2 * 2, "speeds × classes");
    for p in &points {
        let (speed, class) = (num(p, "data-speed-mps"), num(p, "data-class"));
        let loads: Vec<f64> = rows
            .iter()
            .filter(|r| r["speed_mps"] == speed && r["track_class"].as_f64() == Some(class))
            .map(|r| r["dynamic_load_n"].as_f64().unwrap() / 1000.0)
            .collect();
        assert_eq!(loads.len(), 2, "two contact levels");
        let mean = loads.iter().sum::<f64>() / 2.0;
        assert!((num(p, "data-mean-kn") - mean).abs() < 1e-9, "{p:?}");
        assert!((num(p, "cx") - x(speed)).abs() < 0.02 && (num(p, "cy") - y(mean)).abs() < 0.02);
    }

    for (uri, status) in [
        (
            format!("/v1/studies/{sens_id}/plot.svg?width=10"),
            StatusCode::BAD_REQUEST,
        ),
        (
            "/v1/studies/std_0000/plot.svg".to_string(),
            StatusCode::NOT_FOUND,
        ),
    ] {
        let (s, ct, body) = get_svg(&svc, &uri).await;
        assert_eq!(s, status, "{uri}: {body}");
        assert!(ct.starts_with("application/problem+json"), "{uri}");
    }
    svc.stop().await;
}

/// The pictures are declared in the OpenAPI document: `image/svg+xml`, the size parameters with
/// their bounds, and the problems they answer.
#[test]
fn the_pictures_are_in_the_openapi_document() {
    let doc: Value = serde_json::from_str(&railwim::service::openapi_json()).unwrap();
    for (path, problems) in [
        (
            "/v1/calibrations/{id}/histogram.svg",
            &["400", "404", "409"][..],
        ),
        ("/v1/estimates/{id}/intervals.svg", &["400", "404"][..]),
        ("/v1/trains/{id}/intervals.svg", &["400", "404"][..]),
        ("/v1/simulations/{id}/signals.svg", &["400", "404"][..]),
        ("/v1/studies/{id}/plot.svg", &["400", "404", "409"][..]),
    ] {
        let op = &doc["paths"][path]["get"];
        assert!(
            op["responses"]["200"]["content"]["image/svg+xml"]["schema"].is_object(),
            "{path}"
        );
        for status in problems {
            assert!(
                op["responses"][status]["content"]["application/problem+json"].is_object(),
                "{path} {status}"
            );
        }
        let params = op["parameters"].as_array().expect("parameters");
        for name in ["width", "height"] {
            let p = params.iter().find(|p| p["name"] == name).expect(name);
            assert_eq!(p["schema"]["minimum"], railwim::plot::MIN_SIZE_PX, "{path}");
            assert_eq!(p["schema"]["maximum"], railwim::plot::MAX_SIZE_PX, "{path}");
        }
    }
}

fn railwim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args(args)
        .output()
        .expect("railwim runs")
}

fn stdout_json(out: &std::process::Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test]
fn the_cli_writes_the_same_pictures_with_svg() {
    let dir = tempfile::tempdir().unwrap();
    let path = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let cal = stdout_json(&railwim(&[
        "calibrate",
        "--vehicle",
        "freight-wagon",
        "--class",
        "7",
        "--speed",
        "30",
        "--profiles",
        "8",
        "--seed",
        "2",
        "--svg",
        &path("cal.svg"),
    ]));
    let svg = std::fs::read_to_string(path("cal.svg")).unwrap();
    check_picture(&svg, 800, 500);
    check_histogram(&svg, &cal);
    std::fs::write(path("cal.json"), cal.to_string()).unwrap();

    let sim = stdout_json(&railwim(&[
        "simulate",
        "--vehicle",
        "freight-wagon",
        "--class",
        "7",
        "--seed",
        "5",
        "--speed",
        "30",
        "--svg",
        &path("sim.svg"),
    ]));
    let svg = std::fs::read_to_string(path("sim.svg")).unwrap();
    check_picture(&svg, 800, 500);
    assert_eq!(check_pulses(&svg, &sim), 2 * 6);
    std::fs::write(path("sim.json"), sim.to_string()).unwrap();

    // The estimate of the simulated passage: the simulated loads are its truth.
    let est = stdout_json(&railwim(&[
        "estimate",
        "--calibration",
        &path("cal.json"),
        "--passage",
        &path("sim.json"),
        "--line-category",
        "C",
        "--svg",
        &path("est.svg"),
    ]));
    let svg = std::fs::read_to_string(path("est.svg")).unwrap();
    check_picture(&svg, 800, 500);
    let doc = parse(&svg);
    check_rings(
        &doc,
        "axle",
        est["axles"].as_array().unwrap(),
        &static_loads(&sim),
        0,
    );
    assert_eq!(by_class(&doc, "limit").len(), 1);

    // The studies: the layout study's marks are its printed layouts, the sensitivity study's
    // points its (class, speed) cells.
    let layout = stdout_json(&railwim(&[
        "study",
        "layout",
        "--vehicle",
        "freight-wagon",
        "--class",
        "6",
        "--speed",
        "15",
        "--max-pairs",
        "3",
        "--max-cribs",
        "10",
        "--profiles",
        "6",
        "--trials",
        "8",
        "--svg",
        &path("layout.svg"),
    ]));
    let svg = std::fs::read_to_string(path("layout.svg")).unwrap();
    check_picture(&svg, 800, 500);
    let doc = parse(&svg);
    assert_eq!(
        by_class(&doc, "layout").len(),
        layout["layouts"].as_array().unwrap().len()
    );
    let sens = stdout_json(&railwim(&[
        "study",
        "sensitivity",
        "--speeds",
        "10,30",
        "--classes",
        "5,6",
        "--trains",
        "freight-wagon",
        "--contact",
        "est",
        "--railpad-stiffness-kn-per-mm",
        "100",
        "--railpad-damping-kns-per-m",
        "20",
        "--svg",
        &path("sens.svg"),
    ]));
    let svg = std::fs::read_to_string(path("sens.svg")).unwrap();
    check_picture(&svg, 800, 500);
    let doc = parse(&svg);
    let points = by_class(&doc, "point");
    assert_eq!(
        points.len(),
        sens["rows"].as_array().unwrap().len(),
        "one row per cell"
    );
    for p in &points {
        let row = sens["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| {
                r["speed_mps"] == num(p, "data-speed-mps")
                    && r["track_class"].as_f64() == Some(num(p, "data-class"))
            })
            .expect("its row");
        let kn = row["dynamic_load_n"].as_f64().unwrap() / 1000.0;
        assert!((num(p, "data-mean-kn") - kn).abs() < 1e-9, "{p:?}");
    }

    // A file that cannot be written: a one-line error naming `svg`, no JSON.
    let out = railwim(&[
        "simulate",
        "--vehicle",
        "freight-wagon",
        "--class",
        "7",
        "--speed",
        "30",
        "--svg",
        &path("no/such/dir/x.svg"),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("svg"), "{err}");
    assert!(out.stdout.is_empty());
}
