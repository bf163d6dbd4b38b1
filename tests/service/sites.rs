//! Sites over REST, in-process (as tests/service/api.rs): `POST/GET /v1/sites`, and `site_id` in
//! calibrations, simulations and estimates, checked against the same requests with the site's
//! fields spelled out.

use crate::common;

use axum::http::{StatusCode, header};
use common::svc::Svc;
use serde_json::{Value, json};

/// A site that differs from every default: its own track (railpads), class, layout and logger
/// rate, so that a request that ignored the site would give other numbers.
fn site_doc(name: &str) -> Value {
    json!({
        "name": name,
        "track": {"railpad": {"stiffness_n_per_m": 3.0e8}},
        "track_class": 6,
        "layout": {"start_m": 24.0, "sleeper_spacing_m": 0.6, "pairs": 4, "gap_m": 0.2},
        "sample_rate_hz": 2000.0
    })
}

/// The same site's fields as a request spells them out.
fn spelled_out() -> Value {
    json!({
        "track": {"railpad": {"stiffness_n_per_m": 3.0e8}},
        "site": {"start_m": 24.0, "sleeper_spacing_m": 0.6, "pairs": 4, "gap_m": 0.2}
    })
}

/// A measured profile: one 5 m harmonic of 1 mm over 100 m, sampled every 0.25 m.
fn measured_profile() -> Value {
    let samples: Vec<f64> = (0..400)
        .map(|i| 1e-3 * (2.0 * std::f64::consts::PI * 0.25 * i as f64 / 5.0).sin())
        .collect();
    json!({"spacing_m": 0.25, "unevenness_m": samples, "std_error_m": 0.0002, "min_wavelength_m": 3.0})
}

fn merge(mut a: Value, b: &Value) -> Value {
    if let (Some(a), Some(b)) = (a.as_object_mut(), b.as_object()) {
        for (k, v) in b {
            a.insert(k.clone(), v.clone());
        }
    }
    a
}

/// Every value `want` gives is in `got` at the same place (`got` may hold more: defaults).
fn assert_holds(got: &Value, want: &Value, at: &str) {
    match want.as_object() {
        Some(fields) => {
            for (k, v) in fields {
                assert_holds(&got[k], v, &format!("{at}.{k}"));
            }
        }
        None => assert_eq!(got, want, "{at}"),
    }
}

async fn create_site(svc: &Svc, doc: Value) -> String {
    let (s, _, body) = svc.post("/v1/sites", doc).await;
    assert_eq!(s, StatusCode::CREATED, "{body}");
    body["id"].as_str().expect("id").to_string()
}

/// Asserts a 422 problem naming `field`.
fn assert_invalid(s: StatusCode, body: &Value, field: &str) {
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    assert_eq!(body["field"], field, "{body}");
    assert_eq!(body["status"], 422, "{body}");
}

/// Submits a calibration and waits for it to succeed; returns the job.
async fn calibrate(svc: &Svc, req: Value) -> Value {
    let (s, _, acc) = svc.post("/v1/calibrations", req).await;
    assert!(
        s == StatusCode::ACCEPTED || s == StatusCode::OK,
        "{s} {acc}"
    );
    let id = acc["id"].as_str().expect("id").to_string();
    let job = svc.wait_for(&id, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    job
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sites_are_created_read_back_and_paged_in_posting_order() {
    let svc = Svc::start(1, 0).await;
    let (s, empty) = svc.get("/v1/sites").await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(empty, json!({"items": []}));

    let with_profile = merge(
        site_doc("c"),
        &json!({"measured_profile": measured_profile()}),
    );
    let mut posted = Vec::new();
    for doc in [site_doc("a"), json!({"name": "b"}), with_profile.clone()] {
        let (s, h, body) = svc.post("/v1/sites", doc.clone()).await;
        assert_eq!(s, StatusCode::CREATED, "{body}");
        let id = body["id"].as_str().expect("id").to_string();
        assert!(id.starts_with("site_") && id.len() == 5 + 32, "{id}");
        assert_eq!(h[header::LOCATION], format!("/v1/sites/{id}").as_str());
        // The stored site is the document as posted, defaults filled in, plus its id.
        assert_holds(&body, &doc, "");
        let (s, got) = svc.get(&format!("/v1/sites/{id}")).await;
        assert_eq!(s, StatusCode::OK);
        assert_eq!(got, body);
        posted.push(body);
    }
    // The measured samples come back exactly.
    assert_eq!(
        posted[2]["measured_profile"]["unevenness_m"],
        with_profile["measured_profile"]["unevenness_m"]
    );

    let (s, page1) = svc.get("/v1/sites?limit=2").await;
    assert_eq!(s, StatusCode::OK, "{page1}");
    assert_eq!(page1["items"], json!([posted[0], posted[1]]));
    let cursor = page1["next_cursor"].as_str().expect("a next page");
    let (s, page2) = svc.get(&format!("/v1/sites?limit=2&cursor={cursor}")).await;
    assert_eq!(s, StatusCode::OK, "{page2}");
    assert_eq!(page2["items"], json!([posted[2]]));
    assert!(page2.get("next_cursor").is_none(), "{page2}");

    let (s, body) = svc.get("/v1/sites?limit=0").await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{body}");
    assert_eq!(body["field"], "limit");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_site_documents_are_422_naming_the_field_and_store_nothing() {
    let svc = Svc::start(1, 0).await;
    let mp = measured_profile();
    let cases = [
        (json!({"name": "  "}), "name"),
        (json!({"name": "x".repeat(101)}), "name"),
        (json!({}), "name"),
        (json!({"name": "a", "layout": {"pairs": 0}}), "layout.pairs"),
        (
            json!({"name": "a", "sample_rate_hz": 10.0}),
            "sample_rate_hz",
        ),
        (
            json!({"name": "a", "sample_rate_hz": 200000.0}),
            "sample_rate_hz",
        ),
        (json!({"name": "a", "track_class": 9}), "track_class"),
        (json!({"name": "a", "colour": "red"}), "colour"),
        (
            json!({"name": "a", "track": {"rail": {"inertia_m4": -1.0}}}),
            "track.rail.inertia_m4",
        ),
        (
            json!({"name": "a", "measured_profile": {"spacing_m": 0.25, "unevenness_m": [0.0, 1.0]}}),
            "measured_profile.unevenness_m",
        ),
        (
            json!({"name": "a", "measured_profile": merge(mp.clone(), &json!({"std_error_m": -1.0}))}),
            "measured_profile.std_error_m",
        ),
        (
            json!({"name": "a", "measured_profile": merge(mp.clone(), &json!({"min_wavelength_m": 40.0}))}),
            "measured_profile.min_wavelength_m",
        ),
        (
            json!({"name": "a", "measured_profile": merge(mp, &json!({"spacing_m": 0.0}))}),
            "measured_profile.spacing_m",
        ),
    ];
    for (doc, field) in cases {
        let (s, _, body) = svc.post("/v1/sites", doc.clone()).await;
        assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{doc}: {body}");
        assert!(
            body["field"].as_str().unwrap_or("").starts_with(field),
            "{doc}: {body}"
        );
    }
    // 100 characters is the limit, not past it.
    create_site(&svc, json!({"name": "x".repeat(100)})).await;
    let (_, list) = svc.get("/v1/sites").await;
    assert_eq!(list["items"].as_array().map(Vec::len), Some(1), "{list}");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unknown_site_is_404_in_the_url_and_422_in_a_body() {
    let svc = Svc::start(1, 0).await;
    let unknown = "site_00000000000000000000000000000000";
    let (s, body) = svc.get(&format!("/v1/sites/{unknown}")).await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{body}");
    let requests = [
        (
            "/v1/calibrations",
            json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profiles": 2, "site_id": unknown}),
        ),
        (
            "/v1/simulations",
            json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profile": {"track_class": 7}, "site_id": unknown}),
        ),
    ];
    for (uri, req) in requests {
        let (s, _, body) = svc.post(uri, req).await;
        assert_invalid(s, &body, "site_id");
    }
    let job = calibrate(
        &svc,
        json!({"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40.0, "profiles": 2}),
    )
    .await;
    let passage = json!({"speed_mps": 40.0, "pair_readings_n": [[130000.0, 130000.0, 130000.0, 130000.0, 130000.0, 130000.0]]});
    let (s, _, body) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": job["id"], "passage": passage, "site_id": unknown}),
        )
        .await;
    assert_invalid(s, &body, "site_id");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_by_site_id_is_the_calibration_with_the_fields_spelled_out() {
    let svc = Svc::start(2, 0).await;
    let site = create_site(&svc, site_doc("km 12")).await;
    let base = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profiles": 6, "seed": 5});

    let by_site = calibrate(&svc, merge(base.clone(), &json!({"site_id": site}))).await;
    // At a site the default support is discrete (docs/interface.md "Discrete support"): spelled
    // out, the request says so.
    let spelled = calibrate(
        &svc,
        merge(
            merge(base.clone(), &spelled_out()),
            &json!({"track_class": 6, "support": "discrete"}),
        ),
    )
    .await;
    // Two jobs (the site's is recorded in its request), one calibration.
    assert_ne!(by_site["id"], spelled["id"]);
    let (a, b) = (&by_site["result"], &spelled["result"]);
    for key in [
        "mean_n",
        "std_n",
        "p_dyn_n",
        "samples_n",
        "site",
        "track_class",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
    // The normalized request names the site and holds what was taken from it.
    let req = &by_site["request"];
    assert_eq!(req["site_id"], site.as_str());
    assert_eq!(req["track_class"], 6);
    assert_eq!(req["site"]["pairs"], 4);
    assert_eq!(req["track"]["railpad"]["stiffness_n_per_m"], 3.0e8);
    assert_eq!(req["profile_source"], "class");
    assert_eq!(req["support"], "discrete");
    assert_eq!(a["support"], "discrete");
    assert_eq!(a["contact"], "hertz");
    assert_eq!(spelled["request"]["profile_source"], "class");
    assert!(spelled["request"].get("site_id").is_none());

    // The site matters: the default layout and track give other numbers.
    let default = calibrate(&svc, merge(base.clone(), &json!({"track_class": 6}))).await;
    assert_ne!(default["result"]["samples_n"], a["samples_n"]);
    assert_eq!(default["result"]["site"]["pairs"], 6);

    // The same request by site_id again is the same job.
    let (s, _, again) = svc
        .post(
            "/v1/calibrations",
            merge(base.clone(), &json!({"site_id": site})),
        )
        .await;
    assert_eq!(s, StatusCode::OK, "{again}");
    assert_eq!(again["id"], by_site["id"]);
    assert_eq!(again["status"], "succeeded");
    // With a default spelled out, still the same job.
    let (s, _, again) = svc
        .post(
            "/v1/calibrations",
            merge(base, &json!({"site_id": site, "profile_source": "class"})),
        )
        .await;
    assert_eq!(s, StatusCode::OK, "{again}");
    assert_eq!(again["id"], by_site["id"]);
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_field_the_site_gives_is_refused_and_one_it_lacks_is_required() {
    let svc = Svc::start(1, 0).await;
    let site = create_site(&svc, site_doc("km 12")).await;
    let classless = create_site(&svc, json!({"name": "no class"})).await;
    let base = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profiles": 2});
    let cases = [
        (json!({"site_id": site, "track_class": 6}), "track_class"),
        (json!({"site_id": site, "site": {"pairs": 4}}), "site"),
        (json!({"site_id": site, "track": {}}), "track"),
        (json!({"site_id": classless}), "track_class"),
        (json!({}), "track_class"),
    ];
    for (extra, field) in cases {
        let (s, _, body) = svc
            .post("/v1/calibrations", merge(base.clone(), &extra))
            .await;
        assert_invalid(s, &body, field);
    }
    // A site without a class takes the request's.
    let job = calibrate(
        &svc,
        merge(
            base.clone(),
            &json!({"site_id": classless, "track_class": 5}),
        ),
    )
    .await;
    assert_eq!(job["request"]["track_class"], 5);
    assert_eq!(job["result"]["track_class"], 5);

    let sim = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profile": {"track_class": 7, "seed": 1}});
    for (extra, field) in [
        (
            json!({"site_id": site, "sample_rate_hz": 2000.0}),
            "sample_rate_hz",
        ),
        (json!({"site_id": site, "site": {}}), "site"),
        (json!({"site_id": site, "track": {}}), "track"),
    ] {
        let (s, _, body) = svc
            .post("/v1/simulations", merge(sim.clone(), &extra))
            .await;
        assert_invalid(s, &body, field);
    }
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn profile_source_is_checked_against_the_site() {
    let svc = Svc::start(1, 0).await;
    let plain = create_site(&svc, site_doc("plain")).await;
    let measured = create_site(
        &svc,
        merge(
            site_doc("measured"),
            &json!({"measured_profile": measured_profile()}),
        ),
    )
    .await;
    let base = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profiles": 2});
    for extra in [
        json!({"track_class": 6, "profile_source": "measured"}),
        json!({"site_id": plain, "profile_source": "measured"}),
    ] {
        let (s, _, body) = svc
            .post("/v1/calibrations", merge(base.clone(), &extra))
            .await;
        assert_invalid(s, &body, "profile_source");
        assert!(
            body["detail"]
                .as_str()
                .unwrap_or("")
                .contains("measured_profile"),
            "{body}"
        );
    }
    let (s, _, body) = svc
        .post(
            "/v1/calibrations",
            merge(
                base.clone(),
                &json!({"track_class": 6, "profile_source": "sideways"}),
            ),
        )
        .await;
    assert_invalid(s, &body, "profile_source");

    // A site with a measured profile defaults to `measured`: the site calibration on its record,
    // the same numbers as the library's on the same site document.
    let job = calibrate(&svc, merge(base.clone(), &json!({"site_id": measured}))).await;
    assert_eq!(job["request"]["profile_source"], "measured");
    assert_eq!(job["result"]["profile_source"], "measured");
    let doc: railwim::wim::site::SiteDocument = serde_json::from_value(merge(
        site_doc("measured"),
        &json!({"measured_profile": measured_profile()}),
    ))
    .unwrap();
    // At a site the default support is the discrete one.
    let support =
        railwim::wim::calibration::default_support(Some(&doc), &doc.layout(), &doc.track());
    assert_eq!(support, railwim::wim::calibration::Support::Discrete);
    let spec = railwim::wim::calibration::CalibrationSpec {
        engine: railwim::wim::calibration::EngineChoice {
            support,
            contact: None,
        },
        vehicle: railwim::model::vehicle::Vehicle::preset("alfa-pendular").unwrap(),
        axle_loads_n: None,
        track_class: doc.track_class.unwrap(),
        speed_mps: 40.0,
        profiles: 2,
        seed: 0,
        method: Default::default(),
        site: doc.layout(),
        track: doc.track(),
    };
    let source =
        railwim::wim::calibration::ProfileSource::of_site("profile_source", None, &doc).unwrap();
    let direct = railwim::wim::calibration::calibrate_with_profiles(
        &spec,
        &source,
        &railwim::wim::no_progress,
    )
    .unwrap();
    assert_eq!(job["result"]["std_n"], json!(direct.std_n));
    assert_eq!(job["result"]["mean_n"], json!(direct.mean_n));
    // `class` by name runs, with the site's class.
    let job = calibrate(
        &svc,
        merge(
            base,
            &json!({"site_id": measured, "profile_source": "class"}),
        ),
    )
    .await;
    assert_eq!(job["request"]["profile_source"], "class");
    assert_eq!(job["result"]["track_class"], 6);
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_simulation_by_site_id_is_the_simulation_with_the_fields_spelled_out() {
    let svc = Svc::start(1, 0).await;
    let site = create_site(&svc, site_doc("km 12")).await;
    let base = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0,
        "profile": {"track_class": 6, "seed": 3}, "noise_n": 100.0, "noise_seed": 2});
    let (s, _, by_site) = svc
        .post(
            "/v1/simulations",
            merge(base.clone(), &json!({"site_id": site})),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{by_site}");
    let (s, _, spelled) = svc
        .post(
            "/v1/simulations",
            merge(
                merge(base.clone(), &spelled_out()),
                &json!({"sample_rate_hz": 2000.0}),
            ),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{spelled}");
    assert_eq!(by_site["site_id"], site.as_str());
    for key in ["pair_readings_n", "contact_force", "p_dyn_n", "signals"] {
        assert_eq!(by_site[key], spelled[key], "{key}");
    }
    assert_eq!(by_site["signals"]["sample_rate_hz"], 2000.0);
    assert_eq!(
        by_site["pair_readings_n"][0].as_array().map(Vec::len),
        Some(4)
    );
    // The site matters: the defaults give six pairs at 5000 Hz.
    let (_, _, default) = svc.post("/v1/simulations", base).await;
    assert_eq!(default["signals"]["sample_rate_hz"], 5000.0);
    assert_ne!(default["pair_readings_n"], by_site["pair_readings_n"]);
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_estimate_at_a_site_needs_a_calibration_for_that_site() {
    let svc = Svc::start(2, 0).await;
    let site = create_site(&svc, site_doc("km 12")).await;
    let base = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profiles": 4, "seed": 1});
    let for_site = calibrate(&svc, merge(base.clone(), &json!({"site_id": site}))).await;
    // At a site the default support is discrete (docs/interface.md "Discrete support"): spelled
    // out, the request says so.
    let spelled = calibrate(
        &svc,
        merge(
            merge(base.clone(), &spelled_out()),
            &json!({"track_class": 6, "support": "discrete"}),
        ),
    )
    .await;
    let elsewhere = calibrate(&svc, merge(base, &json!({"track_class": 6}))).await;
    let (s, _, sim) = svc
        .post(
            "/v1/simulations",
            json!({"vehicle": "alfa-pendular", "speed_mps": 40.0,
                "profile": {"track_class": 6, "seed": 9}, "site_id": site}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{sim}");

    for cal in [&for_site, &spelled] {
        let (s, _, est) = svc
            .post(
                "/v1/estimates",
                json!({"calibration_id": cal["id"], "simulation_id": sim["id"], "site_id": site}),
            )
            .await;
        assert_eq!(s, StatusCode::CREATED, "{est}");
        assert_eq!(est["site_id"], site.as_str());
        // The same estimate as without naming the site: the check adds nothing to the numbers.
        let (_, _, plain) = svc
            .post(
                "/v1/estimates",
                json!({"calibration_id": cal["id"], "simulation_id": sim["id"]}),
            )
            .await;
        assert_eq!(est["axles"], plain["axles"]);
    }
    let (s, _, body) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": elsewhere["id"], "simulation_id": sim["id"], "site_id": site}),
        )
        .await;
    assert_invalid(s, &body, "calibration_id");
    assert!(
        body["detail"].as_str().unwrap_or("").contains("layout"),
        "{body}"
    );
    svc.stop().await;
}
