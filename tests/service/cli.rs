//! The command line as docs/interface.md gives it: one JSON document on stdout, one line on stderr and a
//! non-zero exit for bad input, never a panic.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn railwim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn railwim_stdin(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let written = child.stdin.take().unwrap().write_all(input.as_bytes());
    // A command that refuses its flags exits before it reads its input: the pipe breaks, and its
    // output, which the test checks, says why.
    if let Err(e) = written {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "{e}");
    }
    child.wait_with_output().unwrap()
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

/// A failure: non-zero exit, nothing on stdout, exactly one line on stderr containing `needle`.
fn fails_with(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {err}");
    assert!(
        out.stdout.is_empty(),
        "stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err:?}");
    assert!(err.contains(needle), "{err:?} should mention {needle:?}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
}

#[test]
fn track_response_accepts_negative_points_and_matches_zimmermann_at_rest() {
    let v = json(&railwim(&[
        "track-response",
        "--speed",
        "0",
        "--frequency-hz",
        "0",
        "--xi",
        "-2,0,2",
    ]));
    let xi: Vec<f64> = serde_json::from_value(v["xi_m"].clone()).unwrap();
    assert_eq!(xi, vec![-2.0, 0.0, 2.0]);
    // Static point load on the default track: w(0) = β / (2 k_eq) (docs/model.md §1).
    let k_eq = 1.0 / (1.0 / (2.0 * 2.0e8 / 0.6) + 0.35 / (1.3e8 * 2.5) + 1.0 / 6.1445e7);
    let beta = (k_eq / (4.0 * 1.222e7_f64)).powf(0.25);
    let w0 = v["displacement_m_per_n"][1][0].as_f64().unwrap();
    assert!((w0 / (beta / (2.0 * k_eq)) - 1.0).abs() < 1e-3, "{w0}");
    // Shear is antisymmetric at rest and 0 (the mean of ±½) at the load.
    let s = &v["shear_n_per_n"];
    assert!((s[0][0].as_f64().unwrap() + s[2][0].as_f64().unwrap()).abs() < 1e-9);
    assert!(s[1][0].as_f64().unwrap().abs() < 1e-9);
    assert!(v["critical_speed_mps"].as_f64().unwrap() > 100.0);
}

#[test]
fn profile_prints_samples_and_their_std() {
    let v = json(&railwim(&[
        "profile",
        "--class",
        "1",
        "--seed",
        "4",
        "--length-m",
        "480",
        "--spacing-m",
        "0.25",
    ]));
    let r: Vec<f64> = serde_json::from_value(v["unevenness_m"].clone()).unwrap();
    let x: Vec<f64> = serde_json::from_value(v["x_m"].clone()).unwrap();
    assert_eq!(r.len(), 1921);
    assert_eq!(x[1], 0.25);
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let std = (r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (r.len() - 1) as f64).sqrt();
    assert!((v["std_m"].as_f64().unwrap() - std).abs() < 1e-12);
    // Over one whole period (480 m) the sample σ is the discrete spectrum's, within 2 % of √∫S.
    assert!((std / 0.0159 - 1.0).abs() < 0.02, "{std}");
}

#[test]
fn simulate_calibrate_estimate_round_trip_through_files_and_stdin() {
    let dir = tempfile::tempdir().unwrap();
    let passage = railwim(&[
        "simulate",
        "--vehicle",
        "freight-wagon",
        "--speed",
        "20",
        "--class",
        "7",
        "--seed",
        "2",
        "--axle-loads-n",
        "150000,120000",
    ]);
    let p = json(&passage);
    assert_eq!(
        p["static_axle_loads_n"],
        serde_json::json!([150000.0, 120000.0])
    );
    assert_eq!(p["pair_readings_n"].as_array().unwrap().len(), 2);
    assert_eq!(p["signals"]["pairs"].as_array().unwrap().len(), 6);
    let cal = railwim(&[
        "calibrate",
        "--vehicle",
        "freight-wagon",
        "--class",
        "7",
        "--speed",
        "20",
        "--method",
        "vehicle",
        "--profiles",
        "200",
        "--seed",
        "3",
    ]);
    let c = json(&cal);
    assert_eq!(c["samples_n"][0].as_array().unwrap().len(), 200);
    let cal_path = dir.path().join("cal.json");
    std::fs::write(&cal_path, &cal.stdout).unwrap();
    let e = json(&railwim_stdin(
        &[
            "estimate",
            "--calibration",
            cal_path.to_str().unwrap(),
            "--passage",
            "-",
            "--line-category",
            "e",
        ],
        std::str::from_utf8(&passage.stdout).unwrap(),
    ));
    for (axle, truth) in e["axles"]
        .as_array()
        .unwrap()
        .iter()
        .zip([150000.0, 120000.0])
    {
        let (lo, hi) = (
            axle["min_n"].as_f64().unwrap(),
            axle["max_n"].as_f64().unwrap(),
        );
        assert!(lo < truth && truth < hi, "{lo} {truth} {hi}");
        assert_eq!(axle["limit"]["status"], "within");
    }
    // Raw signals alone give the same axles.
    let raw = serde_json::to_string(&p["signals"]).unwrap();
    let e2 = json(&railwim_stdin(
        &[
            "estimate",
            "--calibration",
            cal_path.to_str().unwrap(),
            "--passage",
            "-",
        ],
        &raw,
    ));
    assert_eq!(e2["axles"].as_array().unwrap().len(), 2);
    assert!((e2["speed_mps"].as_f64().unwrap() / 20.0 - 1.0).abs() < 0.01);
}

#[test]
fn a_user_vehicle_file_is_a_vehicle() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bogie.json");
    let def = serde_json::json!({
        "name": "two-axle-bogie",
        "bodies": [{"name": "frame", "mass_kg": 3000.0, "pitch_inertia_kg_m2": 2000.0, "x_m": -1.25}],
        "suspensions": [
            {"upper": "frame", "lower": {"axle": 0}, "x_m": 0.0, "stiffness_n_per_m": 1.2e6, "damping_ns_per_m": 2.0e4},
            {"upper": "frame", "lower": {"axle": 1}, "x_m": -2.5, "stiffness_n_per_m": 1.2e6, "damping_ns_per_m": 2.0e4}
        ],
        "axles": [
            {"x_m": 0.0, "unsprung_mass_kg": 1500.0, "static_load_n": 100000.0},
            {"x_m": -2.5, "unsprung_mass_kg": 1500.0, "static_load_n": 100000.0}
        ]
    });
    std::fs::write(&path, def.to_string()).unwrap();
    let p = json(&railwim(&[
        "simulate",
        "--vehicle",
        path.to_str().unwrap(),
        "--speed",
        "15",
        "--class",
        "6",
    ]));
    assert_eq!(p["vehicle"], "two-axle-bogie");
    assert_eq!(p["axle_positions_m"], serde_json::json!([0.0, -2.5]));
}

#[test]
fn coverage_prints_both_estimators() {
    let v = json(&railwim(&[
        "coverage",
        "--vehicle",
        "alfa-pendular",
        "--class",
        "7",
        "--speed",
        "30",
        "--trials",
        "50",
        "--seed",
        "2",
    ]));
    let names: Vec<&str> = v["estimators"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["estimator"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["coherent", "paper-eq7"]);
}

#[test]
fn bad_input_is_one_line_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.json");
    std::fs::write(&broken, "{\"rails\": 2,").unwrap();
    let bad_layer = dir.path().join("layer.json");
    std::fs::write(&bad_layer, r#"{"ballast": {"height_m": -0.3}}"#).unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "-5",
                "--class",
                "7",
            ],
            "speed_mps",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "NaN",
                "--class",
                "7",
            ],
            "speed_mps",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "170",
                "--class",
                "7",
            ],
            "critical speed",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "40",
                "--class",
                "9",
            ],
            "class",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "tgv",
                "--speed",
                "40",
                "--class",
                "7",
            ],
            "vehicle",
        ),
        (
            vec!["simulate", "--vehicle", "alfa-pendular", "--speed", "40"],
            "profile",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "40",
                "--class",
                "7",
                "--axle-loads-n",
                "1,2",
            ],
            "axle_loads_n",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "40",
                "--class",
                "7",
                "--track",
                "/nonexistent/t.json",
            ],
            "track",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "40",
                "--class",
                "7",
                "--track",
                broken.to_str().unwrap(),
            ],
            "track",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "40",
                "--class",
                "7",
                "--track",
                bad_layer.to_str().unwrap(),
            ],
            "track.ballast.height_m",
        ),
        (
            vec![
                "simulate",
                "--vehicle",
                "alfa-pendular",
                "--speed",
                "40",
                "--class",
                "7",
                "--sample-rate-hz",
                "1",
            ],
            "sample_rate_hz",
        ),
        (
            vec![
                "track-response",
                "--speed",
                "40",
                "--frequency-hz",
                "inf",
                "--xi",
                "0",
            ],
            "frequency_hz",
        ),
        (
            vec![
                "track-response",
                "--speed",
                "abc",
                "--frequency-hz",
                "1",
                "--xi",
                "0",
            ],
            "--speed",
        ),
        (
            vec!["track-response", "--speed", "1", "--frequency-hz", "1"],
            "--xi",
        ),
        (
            vec![
                "profile",
                "--class",
                "0",
                "--seed",
                "1",
                "--length-m",
                "10",
                "--spacing-m",
                "0.1",
            ],
            "class",
        ),
        (
            vec![
                "profile",
                "--class",
                "3",
                "--seed",
                "1",
                "--length-m",
                "10",
                "--spacing-m",
                "0",
            ],
            "spacing_m",
        ),
        (
            vec![
                "calibrate",
                "--vehicle",
                "alfa-pendular",
                "--class",
                "7",
                "--speed",
                "40",
                "--profiles",
                "0",
            ],
            "profiles",
        ),
        (
            vec![
                "calibrate",
                "--vehicle",
                "alfa-pendular",
                "--class",
                "7",
                "--speed",
                "40",
                "--method",
                "magic",
            ],
            "--method",
        ),
        (
            vec![
                "estimate",
                "--calibration",
                "/nonexistent.json",
                "--passage",
                "-",
            ],
            "calibration",
        ),
        (vec!["frobnicate"], "frobnicate"),
    ];
    for (args, needle) in cases {
        fails_with(&railwim(&args), needle);
    }
    // A malformed passage on stdin, and a confidence outside (0, 1).
    let cal = railwim(&[
        "calibrate",
        "--vehicle",
        "moving-mass",
        "--class",
        "7",
        "--speed",
        "20",
    ]);
    let cal_path = dir.path().join("cal.json");
    std::fs::write(&cal_path, &cal.stdout).unwrap();
    let c = cal_path.to_str().unwrap();
    fails_with(
        &railwim_stdin(&["estimate", "--calibration", c, "--passage", "-"], "[1, 2"),
        "passage",
    );
    fails_with(
        &railwim_stdin(
            &["estimate", "--calibration", c, "--passage", "-"],
            "{\"x\": 1}",
        ),
        "passage",
    );
    let passage =
        r#"{"speed_mps": 20, "pair_readings_n": [[195000, 195100]], "unsprung_mass_kg": [1500]}"#;
    fails_with(
        &railwim_stdin(
            &[
                "estimate",
                "--calibration",
                c,
                "--passage",
                "-",
                "--confidence",
                "1.5",
            ],
            passage,
        ),
        "confidence",
    );
    assert!(
        json(&railwim_stdin(
            &["estimate", "--calibration", c, "--passage", "-"],
            passage
        ))["axles"]
            .is_array()
    );
}

/// The compact help of `railwim <args> -h`: the entries of one section (`Commands:` or
/// `Options:`), each as (name or flags, its text on the same line).
fn help_section(args: &[&str], section: &str) -> Vec<(String, String)> {
    let out = railwim(args);
    assert!(out.status.success(), "{args:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines()
        .skip_while(|l| l.trim() != section)
        .skip(1)
        .take_while(|l| l.starts_with(' '))
        .map(|l| match l.trim().split_once("  ") {
            Some((name, help)) => (name.to_string(), help.trim().to_string()),
            None => (l.trim().to_string(), String::new()),
        })
        .collect()
}

#[test]
fn help_alone_is_enough_to_use_every_subcommand() {
    // docs/interface.md's flags, per subcommand.
    let flags: [(&str, &[&str]); 9] = [
        (
            "track-response",
            &["--speed", "--frequency-hz", "--xi", "--track"],
        ),
        (
            "profile",
            &["--class", "--seed", "--length-m", "--spacing-m"],
        ),
        (
            "simulate",
            &[
                "--vehicle",
                "--speed",
                "--class",
                "--seed",
                "--profile",
                "--axle-loads-n",
                "--wheel-loads-n",
                "--site",
                "--track",
                "--sample-rate-hz",
                "--noise-n",
                "--noise-seed",
            ],
        ),
        (
            "calibrate",
            &[
                "--vehicle",
                "--class",
                "--speed",
                "--profiles",
                "--seed",
                "--method",
                "--axle-loads-n",
                "--site",
                "--track",
            ],
        ),
        (
            "estimate",
            &[
                "--calibration",
                "--passage",
                "--estimator",
                "--confidence",
                "--noise-n",
                "--line-category",
            ],
        ),
        (
            "coverage",
            &[
                "--vehicle",
                "--class",
                "--speed",
                "--trials",
                "--method",
                "--load-range",
                "--noise-n",
                "--confidence",
            ],
        ),
        // A group: its studies are its subcommands (`railwim study sensitivity -h`).
        ("study", &[]),
        ("serve", &["--db", "--addr", "--workers"]),
        ("openapi", &[]),
    ];
    let commands = help_section(&["-h"], "Commands:");
    let listed: Vec<&str> = commands
        .iter()
        .map(|(n, _)| n.as_str())
        .filter(|n| *n != "help")
        .collect();
    assert_eq!(listed, flags.map(|(c, _)| c), "subcommands");
    for (name, about) in &commands {
        assert!(
            about.split_whitespace().count() >= 3,
            "{name}: no about line"
        );
    }
    for (command, expected) in flags {
        let options = help_section(&[command, "-h"], "Options:");
        for (spec, help) in &options {
            // A sentence, not a word (clap's own `-h, --help` says "Print help").
            let words = if spec.starts_with("-h") { 2 } else { 4 };
            assert!(
                help.split_whitespace().count() >= words,
                "{command} {spec}: no help"
            );
        }
        for flag in expected {
            let entry = options
                .iter()
                .find(|(spec, _)| spec.split([' ', ',']).any(|w| w == *flag));
            assert!(entry.is_some(), "{command}: {flag} missing from its help");
        }
    }
    // Units and defaults are in the help lines.
    let line = |command: &str, flag: &str| {
        help_section(&[command, "-h"], "Options:")
            .into_iter()
            .find(|(spec, _)| spec.split(' ').any(|w| w == flag))
            .map(|(_, h)| h)
            .unwrap()
    };
    assert!(line("simulate", "--speed").contains("(m/s)"));
    assert!(line("simulate", "--sample-rate-hz").contains("(Hz)"));
    assert!(line("simulate", "--sample-rate-hz").contains("else 5000]"));
    assert!(line("calibrate", "--profiles").contains("[default: 50]"));
    assert!(line("calibrate", "--method").contains("[default: vehicle]"));
    assert!(line("calibrate", "--speeds").contains("(m/s)"));
    assert!(line("calibrate", "--method").contains("[possible values: moving-mass, vehicle]"));
    assert!(line("coverage", "--method").contains("[default: vehicle]"));
    assert!(line("estimate", "--estimator").contains("[possible values: coherent, paper-eq7]"));
    assert!(line("track-response", "--frequency-hz").contains("(Hz)"));
}

#[test]
fn track_response_limits_are_the_library_s_and_name_the_field() {
    fails_with(
        &railwim(&[
            "track-response",
            "--speed",
            "0",
            "--frequency-hz",
            "1",
            "--xi",
            "0,-250",
        ]),
        "xi_m[1]",
    );
    fails_with(
        &railwim(&[
            "track-response",
            "--speed",
            "0",
            "--frequency-hz",
            "6000",
            "--xi",
            "0",
        ]),
        "frequency_hz",
    );
    fails_with(
        &railwim(&[
            "track-response",
            "--speed",
            "500",
            "--frequency-hz",
            "1",
            "--xi",
            "0",
        ]),
        "critical speed",
    );
}

#[test]
fn library_enums_are_parsed_by_their_own_names() {
    // A wrong name lists the library's names; case is ignored where the help says so.
    fails_with(
        &railwim(&[
            "estimate",
            "--calibration",
            "c.json",
            "--passage",
            "p.json",
            "--estimator",
            "eq7",
        ]),
        "coherent, paper-eq7",
    );
    fails_with(
        &railwim(&[
            "estimate",
            "--calibration",
            "/nonexistent.json",
            "--passage",
            "-",
            "--line-category",
            "b",
        ]),
        "calibration",
    );
}

#[test]
fn a_site_document_gives_the_layout_class_track_and_logger_rate() {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site.json");
    std::fs::write(
        &site,
        r#"{"name": "km 12", "track_class": 6, "layout": {"pairs": 4, "start_m": 30.0},
            "sample_rate_hz": 2000.0}"#,
    )
    .unwrap();
    let site = site.to_str().unwrap();
    // The same passage with the fields spelled out is the truth the site document must give.
    let by_site = json(&railwim(&[
        "simulate",
        "--vehicle",
        "moving-mass",
        "--speed",
        "20",
        "--site",
        site,
    ]));
    let layout = dir.path().join("layout.json");
    std::fs::write(&layout, r#"{"pairs": 4, "start_m": 30.0}"#).unwrap();
    let spelled = json(&railwim(&[
        "simulate",
        "--vehicle",
        "moving-mass",
        "--speed",
        "20",
        "--class",
        "6",
        "--sample-rate-hz",
        "2000",
        "--site",
        layout.to_str().unwrap(),
    ]));
    assert_eq!(by_site["signals"]["sample_rate_hz"], 2000.0);
    assert_eq!(
        by_site["signals"]["pairs"].as_array().map(Vec::len),
        Some(4)
    );
    assert_eq!(by_site["p_dyn_n"], spelled["p_dyn_n"]);
    // …and differs from the default layout, so the comparison can fail.
    let default = json(&railwim(&[
        "simulate",
        "--vehicle",
        "moving-mass",
        "--speed",
        "20",
        "--class",
        "6",
    ]));
    assert_ne!(by_site["p_dyn_n"], default["p_dyn_n"]);

    let cal = json(&railwim(&[
        "calibrate",
        "--vehicle",
        "moving-mass",
        "--speed",
        "20",
        "--profiles",
        "3",
        "--site",
        site,
    ]));
    assert_eq!(cal["track_class"], 6);
    // A field the site gives may not be given again: refused, naming it, rather than one winning.
    fails_with(
        &railwim(&[
            "simulate",
            "--vehicle",
            "moving-mass",
            "--speed",
            "20",
            "--class",
            "6",
            "--site",
            site,
        ]),
        "track_class: given by both --class and the --site document",
    );
    fails_with(
        &railwim(&[
            "simulate",
            "--vehicle",
            "moving-mass",
            "--speed",
            "20",
            "--sample-rate-hz",
            "5000",
            "--site",
            site,
        ]),
        "sample_rate_hz: given by both",
    );
    std::fs::write(
        dir.path().join("bad.json"),
        r#"{"name": "km 12", "layout": {"pairs": 0}}"#,
    )
    .unwrap();
    fails_with(
        &railwim(&[
            "calibrate",
            "--vehicle",
            "moving-mass",
            "--speed",
            "20",
            "--class",
            "7",
            "--site",
            dir.path().join("bad.json").to_str().unwrap(),
        ]),
        "site.layout.pairs",
    );
    fails_with(
        &railwim(&["calibrate", "--vehicle", "moving-mass", "--speed", "20"]),
        "track_class: give --class",
    );
}

#[test]
fn a_site_document_with_a_measured_profile_calibrates_on_it() {
    let dir = tempfile::tempdir().unwrap();
    // The "measured" record: a class-7 profile over 1.1 km, the site in its middle.
    let record = json(&railwim(&[
        "profile",
        "--class",
        "7",
        "--seed",
        "3",
        "--length-m",
        "1100",
        "--spacing-m",
        "0.25",
    ]));
    let site = |std_error_m: f64| {
        serde_json::json!({
            "name": "km 12", "track_class": 7, "layout": {"start_m": 548.0},
            "measured_profile": {"spacing_m": 0.25, "unevenness_m": record["unevenness_m"],
                                 "std_error_m": std_error_m}
        })
    };
    let path = dir.path().join("site.json");
    std::fs::write(&path, site(1e-5).to_string()).unwrap();
    let path = path.to_str().unwrap();
    let args = |extra: &[&'static str]| {
        let mut a = vec![
            "calibrate",
            "--vehicle",
            "moving-mass",
            "--speed",
            "20",
            "--profiles",
            "20",
        ];
        a.extend_from_slice(extra);
        a
    };
    let mut measured = args(&["--site"]);
    measured.push(path);
    let measured = json(&railwim(&measured));
    assert_eq!(
        measured["profile_source"], "measured",
        "the default with a measured profile"
    );
    let mut class = args(&["--profile-source", "class", "--site"]);
    class.push(path);
    let class = json(&railwim(&class));
    assert_eq!(class["profile_source"], "class");
    // The site's own rail leaves only its measurement's uncertainty: far narrower than the spread
    // over class-7 sites.
    let std = |c: &Value| c["std_n"][0].as_f64().unwrap();
    assert!(
        std(&measured) < 0.5 * std(&class),
        "{} vs {}",
        std(&measured),
        std(&class)
    );

    fails_with(
        &railwim(&args(&["--class", "7", "--profile-source", "measured"])),
        "profile_source: `measured` needs a --site document",
    );
    let exact = dir.path().join("exact.json");
    std::fs::write(&exact, site(0.0).to_string()).unwrap();
    let mut a = args(&["--site"]);
    a.push(exact.to_str().unwrap());
    fails_with(
        &railwim(&a),
        "measured_profile.std_error_m: must be greater than 0",
    );
}

#[test]
fn a_calibration_of_another_train_type_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // Runs `railwim ARGS` (split on spaces) and keeps its JSON in DIR/NAME.
    let save = |name: &str, args: &str| {
        let path = dir.path().join(name);
        let args: Vec<&str> = args.split(' ').collect();
        std::fs::write(&path, json(&railwim(&args)).to_string()).unwrap();
        path.to_str().unwrap().to_string()
    };
    let passage = save(
        "wagon.json",
        "simulate --vehicle freight-wagon --speed 20 --class 7",
    );
    let cal = save(
        "alfa.json",
        "calibrate --vehicle alfa-pendular --speed 20 --class 7 --profiles 3",
    );
    fails_with(
        &railwim(&["estimate", "--calibration", &cal, "--passage", &passage]),
        "passage:",
    );
    // The moving mass, the paper's calibration vehicle, applies to any axle.
    let mm = save(
        "mm.json",
        "calibrate --vehicle alfa-pendular --speed 20 --class 7 --profiles 3 --method moving-mass",
    );
    let est = json(&railwim(&[
        "estimate",
        "--calibration",
        &mm,
        "--passage",
        &passage,
    ]));
    assert_eq!(est["axles"].as_array().map(Vec::len), Some(2));
}

#[test]
fn a_train_is_weighed_alike_from_its_signals_and_its_logger_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let save = |name: &str, args: &str| {
        let args: Vec<&str> = args.split(' ').collect();
        std::fs::write(path(name), json(&railwim(&args)).to_string()).unwrap();
        path(name)
    };
    std::fs::write(
        path("train.json"),
        r#"{"vehicles": [{"vehicle": "alfa-pendular"}, {"vehicle": "freight-wagon"},
            {"vehicle": "freight-wagon", "axle_loads_n": [150000, 160000]}], "direction": "down"}"#,
    )
    .unwrap();
    let passage = save(
        "passage.json",
        &format!(
            "simulate --train {} --speed 30 --class 7 --seed 4",
            path("train.json")
        ),
    );
    let sim: Value = serde_json::from_str(&std::fs::read_to_string(&passage).unwrap()).unwrap();
    assert_eq!(sim["vehicle"], "train");
    assert_eq!(sim["direction"], "down");
    let alfa = save(
        "alfa.json",
        "calibrate --vehicle alfa-pendular --speeds 25,35 --class 7 --profiles 6 --seed 1",
    );
    let wagon = save(
        "wagon.json",
        "calibrate --vehicle freight-wagon --speed 30 --class 7 --profiles 6 --seed 1",
    );
    // The raw record as JSON signals and as the logger's CSV file (the default layout).
    let signals: railwim::wim::simulation::Signals =
        serde_json::from_value(sim["signals"].clone()).unwrap();
    std::fs::write(path("signals.json"), sim["signals"].to_string()).unwrap();
    std::fs::write(
        path("record.csv"),
        railwim::wim::logger::write_logger_csv(&signals),
    )
    .unwrap();
    std::fs::write(
        path("layout.json"),
        r#"{"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25}"#,
    )
    .unwrap();
    let weigh = |p: &str| {
        let mut args = vec![
            "estimate",
            "--calibration",
            &alfa,
            "--calibration",
            &wagon,
            "--passage",
            p,
        ];
        let layout = path("layout.json");
        if p.ends_with(".csv") {
            args.extend(["--site", layout.as_str()]);
        }
        json(&railwim(&args))
    };
    let (by_passage, by_signals, by_csv) = (
        weigh(&passage),
        weigh(&path("signals.json")),
        weigh(&path("record.csv")),
    );
    assert_eq!(by_signals, by_csv, "CSV and JSON give the same answer");
    let static_total: f64 = sim["static_axle_loads_n"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_f64)
        .sum();
    for est in [&by_passage, &by_signals] {
        assert_eq!(est["direction"], "down");
        assert_eq!(est["train"]["vehicle_count"], 3);
        let (lo, hi) = (
            est["train"]["min_n"].as_f64().unwrap(),
            est["train"]["max_n"].as_f64().unwrap(),
        );
        assert!(
            lo < static_total && static_total < hi,
            "{lo} {static_total} {hi}"
        );
        // The wagons are judged by the wagon calibration (index 1), the Alfa by its band.
        let used: Vec<i64> = est["vehicles"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|v| v["calibration"].as_i64())
            .collect();
        assert_eq!(used, [0, 1, 1]);
    }
    assert_eq!(by_signals["vehicles"][1]["identification"], "identified");
    // A logger file with a JSON passage's --site, a train's readings with one calibration only
    // and no vehicle, and a CSV that is not one: one line each, naming the field.
    fails_with(
        &railwim(&[
            "estimate",
            "--calibration",
            &wagon,
            "--passage",
            &passage,
            "--site",
            &path("train.json"),
        ]),
        "site:",
    );
    std::fs::write(path("bad.csv"), "t_s,a\n0,1\n0.5,x\n").unwrap();
    fails_with(
        &railwim(&[
            "estimate",
            "--calibration",
            &wagon,
            "--passage",
            &path("bad.csv"),
            "--site",
            &path("layout.json"),
        ]),
        "csv",
    );
    // A logger file without the site whose pairs its columns are.
    fails_with(
        &railwim(&[
            "estimate",
            "--calibration",
            &wagon,
            "--passage",
            &path("record.csv"),
        ]),
        "site: a logger CSV file needs --site",
    );
    // Only the Alfa band: the wagons have no calibration that applies. The Alfa is weighed, the
    // wagons are listed unweighed with the calibration that would cover them.
    let partly = json(&railwim(&[
        "estimate",
        "--calibration",
        &alfa,
        "--passage",
        &passage,
    ]));
    assert_eq!(partly["train"]["complete"], false, "{partly}");
    assert_eq!(partly["train"]["weighed_vehicle_count"], 1, "{partly}");
    assert_eq!(
        partly["train"]["estimate_n"],
        partly["vehicles"][0]["estimate_n"]
    );
    for v in [1, 2] {
        let u = &partly["vehicles"][v]["unweighed"];
        assert_eq!(u["reason"], "no_calibration", "{partly}");
        assert_eq!(
            u["calibration_request"]["vehicle"], "freight-wagon",
            "{partly}"
        );
        assert!(partly["vehicles"][v]["estimate_n"].is_null());
    }
    // Nothing to weigh (every vehicle of a type no calibration covers): one line, each type once.
    let mut none = sim.clone();
    for v in none["vehicles"].as_array_mut().unwrap() {
        v["vehicle"] = "unknown-wagon".into();
    }
    std::fs::write(path("none.json"), none.to_string()).unwrap();
    fails_with(
        &railwim(&[
            "estimate",
            "--calibration",
            &alfa,
            "--passage",
            &path("none.json"),
        ]),
        "calibration: no vehicle can be weighed; no calibration given covers unknown-wagon at 30.00 m/s ×3",
    );
}

/// A simulation's input outside what rail vehicles carry is simulated as asked, with a coded
/// warning naming the axles (0-based), and nothing more for plausible ones.
#[test]
fn an_implausible_axle_load_is_simulated_with_a_coded_warning() {
    let sim = |loads: &str| {
        json(&railwim(&[
            "simulate",
            "--vehicle",
            "freight-wagon",
            "--speed",
            "20",
            "--class",
            "7",
            "--axle-loads-n",
            loads,
        ]))
    };
    // 45 t and 0.5 t: both outside 1–40 t.
    let p = sim("441299,4903");
    assert_eq!(
        p["warnings"],
        serde_json::json!([{"code": "implausible_axle_load",
            "message": p["warnings"][0]["message"], "axles": [0, 1]}]),
        "{}",
        p["warnings"]
    );
    let p = sim("150000,120000");
    assert_eq!(p["warnings"], serde_json::json!([]), "{}", p["warnings"]);
}

#[test]
fn serve_refuses_a_retention_out_of_range_naming_it_before_it_opens_a_database() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = format!("sqlite://{}", dir.path().join("never.db").display());
    for days in ["0", "-3", "36501"] {
        let out = railwim(&["serve", "--db", &db, "--retain-days", days]);
        assert!(!out.status.success(), "--retain-days {days}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains("retain_days: must be 1 to 36500 days"),
            "{err}"
        );
    }
    assert!(!dir.path().join("never.db").exists());
}
