//! Speed bands and the site's calibration over REST, in-process (as tests/service/api.rs): a band job
//! (`speeds_mps`), its progress and result, idempotency, estimates inside and outside the band,
//! the train-type rule, and `POST /v1/estimates` by `site_id` picking the covering calibration or
//! answering 409 with the request that would cover it.

use crate::common;

use axum::http::StatusCode;
use common::svc::Svc;
use railwim::wim::band::{CalibrationDocument, DEFAULT_BAND_SPEEDS_MPS};
use railwim::wim::estimate::{EstimateOptions, PassageDocument, estimate_document};
use serde_json::{Value, json};

const PROFILES: u32 = 5;

async fn create_site(svc: &Svc) -> String {
    let (s, _, body) = svc
        .post(
            "/v1/sites",
            json!({"name": "bands", "track_class": 7,
                "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 4, "gap_m": 0.25}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{body}");
    body["id"].as_str().expect("id").to_string()
}

/// Posts a calibration; returns (status, id).
async fn submit(svc: &Svc, req: Value) -> (StatusCode, String) {
    let (s, _, acc) = svc.post("/v1/calibrations", req).await;
    assert!(
        s == StatusCode::ACCEPTED || s == StatusCode::OK,
        "{s} {acc}"
    );
    (s, acc["id"].as_str().expect("id").to_string())
}

async fn succeeded(svc: &Svc, id: &str) -> Value {
    let job = svc.wait_for(id, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    job
}

async fn simulate(svc: &Svc, site: &str, vehicle: &str, speed: f64) -> (String, Value) {
    let (s, _, sim) = svc
        .post(
            "/v1/simulations",
            json!({"site_id": site, "vehicle": vehicle, "speed_mps": speed,
                "profile": {"track_class": 7, "seed": 11}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{sim}");
    (sim["id"].as_str().expect("id").to_string(), sim)
}

fn assert_invalid(s: StatusCode, body: &Value, field: &str) {
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    assert_eq!(body["field"], field, "{body}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_band_is_one_job_its_speeds_are_interpolated_inside_and_refused_outside() {
    let svc = Svc::start(1, 0).await;
    let site = create_site(&svc).await;
    let band_req = json!({"site_id": site, "vehicle": "alfa-pendular", "speeds_mps": [20.0, 25.0, 30.0],
        "profiles": PROFILES, "seed": 1, "profile_source": "class"});

    // Exactly one of speed_mps and speeds_mps, and the band's own rule, before anything queues.
    let mut both = band_req.clone();
    both["speed_mps"] = json!(25.0);
    let (s, _, p) = svc.post("/v1/calibrations", both).await;
    assert_invalid(s, &p, "speeds_mps");
    let mut neither = band_req.clone();
    neither
        .as_object_mut()
        .expect("object")
        .remove("speeds_mps");
    let (s, _, p) = svc.post("/v1/calibrations", neither).await;
    assert_invalid(s, &p, "speed_mps");
    let mut unordered = band_req.clone();
    unordered["speeds_mps"] = json!([20.0, 30.0, 25.0]);
    let (s, _, p) = svc.post("/v1/calibrations", unordered).await;
    assert_invalid(s, &p, "speeds_mps[2]");
    // Past the track's critical speed at the band's top: refused at submission, naming it.
    let mut too_fast = band_req.clone();
    too_fast["speeds_mps"] = json!([20.0, 25.0, 400.0]);
    let (s, _, p) = svc.post("/v1/calibrations", too_fast).await;
    assert_invalid(s, &p, "speeds_mps[2]");

    let (s, band_id) = submit(&svc, band_req.clone()).await;
    assert_eq!(s, StatusCode::ACCEPTED);
    // The same band again: the same job.
    let (s, again) = submit(&svc, band_req.clone()).await;
    assert_eq!((s, again.as_str()), (StatusCode::OK, band_id.as_str()));
    let job = succeeded(&svc, &band_id).await;
    assert_eq!(
        job["progress"],
        json!({"done": 3 * PROFILES, "total": 3 * PROFILES})
    );
    assert_eq!(job["request"]["speeds_mps"], json!([20.0, 25.0, 30.0]));
    assert!(
        job["request"].get("speed_mps").is_none(),
        "{}",
        job["request"]
    );
    assert_eq!(job["request"]["method"], "vehicle");
    let result = &job["result"];
    assert_eq!(result["speeds_mps"], json!([20.0, 25.0, 30.0]));
    let by_speed = result["by_speed"].as_array().expect("by_speed");
    assert_eq!(by_speed.len(), 3);

    // Independent truth for the band's middle speed: a single-speed calibration there, same
    // seed and profiles, is the band's by_speed[1] exactly (the same profiles at every speed).
    let mut single = band_req.clone();
    single.as_object_mut().expect("object").remove("speeds_mps");
    single["speed_mps"] = json!(25.0);
    let (s, single_id) = submit(&svc, single).await;
    assert_eq!(
        s,
        StatusCode::ACCEPTED,
        "a band and a single speed are different requests"
    );
    let single_job = succeeded(&svc, &single_id).await;
    assert_eq!(single_job["progress"]["total"], PROFILES);
    assert_eq!(by_speed[1], single_job["result"]);

    // An off-grid speed inside the band: interpolated between its neighbours, and the same as
    // the library's estimate from the stored band document and the simulation's passage.
    let (sim_in, sim_in_body) = simulate(&svc, &site, "alfa-pendular", 22.0).await;
    let (s, _, est) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": band_id, "simulation_id": sim_in}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{est}");
    assert_eq!(est["interpolated_between_mps"], json!([20.0, 25.0]));
    assert_eq!(est["calibration_speed_mps"], 22.0);
    let doc: CalibrationDocument = serde_json::from_value(result.clone()).expect("band document");
    let passage: PassageDocument = serde_json::from_value(sim_in_body).expect("passage");
    assert_eq!(passage.vehicle.as_deref(), Some("alfa-pendular"));
    let want = estimate_document(&doc, &passage, EstimateOptions::default()).expect("estimate");
    let got: Vec<f64> = est["axles"]
        .as_array()
        .expect("axles")
        .iter()
        .map(|a| a["estimate_n"].as_f64().expect("estimate_n"))
        .collect();
    let want_n: Vec<f64> = want.axles.iter().map(|a| a.estimate_n).collect();
    assert_eq!(got, want_n);

    // Outside the band: refused, naming speed_mps.
    let (sim_out, _) = simulate(&svc, &site, "alfa-pendular", 35.0).await;
    let (s, _, p) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": band_id, "simulation_id": sim_out}),
        )
        .await;
    assert_invalid(s, &p, "speed_mps");

    // Another train type against a vehicle-method calibration: refused, naming passage.
    let (sim_freight, _) = simulate(&svc, &site, "freight-wagon", 25.0).await;
    let (s, _, p) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": band_id, "simulation_id": sim_freight}),
        )
        .await;
    assert_invalid(s, &p, "passage");
    // And a request naming one train type for a passage of another.
    let (s, _, p) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": band_id, "simulation_id": sim_in, "vehicle": "freight-wagon"}),
        )
        .await;
    assert_invalid(s, &p, "vehicle");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_estimate_by_site_picks_the_covering_calibration_or_says_which_to_make() {
    let svc = Svc::start(1, 0).await;
    let site = create_site(&svc).await;
    // A moving-mass calibration at 22 m/s and a vehicle-method band over 20–30 m/s, both of the
    // train type at the site: the pick prefers the train type's own (vehicle) statistics.
    let (_, mm) = submit(
        &svc,
        json!({"site_id": site, "vehicle": "alfa-pendular", "speed_mps": 22.0, "method": "moving-mass",
            "profiles": PROFILES, "seed": 2}),
    )
    .await;
    let (_, band) = submit(
        &svc,
        json!({"site_id": site, "vehicle": "alfa-pendular", "speeds_mps": [20.0, 30.0],
            "profiles": PROFILES, "seed": 3}),
    )
    .await;
    succeeded(&svc, &mm).await;
    succeeded(&svc, &band).await;

    let (sim22, _) = simulate(&svc, &site, "alfa-pendular", 22.0).await;
    let (s, _, est) = svc
        .post(
            "/v1/estimates",
            json!({"site_id": site, "vehicle": "alfa-pendular", "simulation_id": sim22}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{est}");
    assert_eq!(est["calibration_id"], band.as_str());
    assert_eq!(est["interpolated_between_mps"], json!([20.0, 30.0]));
    // A train type with no calibration at the site, and no site, are refused plainly.
    let (s, _, p) = svc
        .post("/v1/estimates", json!({"simulation_id": sim22}))
        .await;
    assert_invalid(s, &p, "calibration_id");

    // 40 m/s: only the moving-mass calibration at 22 m/s and the band to 30 m/s: nothing covers
    // it. 409, with the request that would.
    let (sim40, _) = simulate(&svc, &site, "alfa-pendular", 40.0).await;
    let by_site = json!({"site_id": site, "vehicle": "alfa-pendular", "simulation_id": sim40});
    let (s, _, p) = svc.post("/v1/estimates", by_site.clone()).await;
    assert_eq!(s, StatusCode::CONFLICT, "{p}");
    let req = p["calibration_request"].clone();
    assert_eq!(req["site_id"], site.as_str(), "{p}");
    assert_eq!(req["vehicle"], "alfa-pendular");
    assert_eq!(req["method"], "vehicle");
    assert_eq!(req["speeds_mps"], json!(DEFAULT_BAND_SPEEDS_MPS));
    assert_eq!(
        req["profiles"], PROFILES,
        "the profiles of the site's newest calibration"
    );

    // Posted as is, it is accepted and, once done, covers the speed: the pick uses it.
    let (s, _, acc) = svc.post("/v1/calibrations", req).await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let new_id = acc["id"].as_str().expect("id").to_string();
    let job = succeeded(&svc, &new_id).await;
    assert_eq!(
        job["progress"]["total"],
        PROFILES as usize * DEFAULT_BAND_SPEEDS_MPS.len()
    );
    let (s, _, est) = svc.post("/v1/estimates", by_site).await;
    assert_eq!(s, StatusCode::CREATED, "{est}");
    assert_eq!(est["calibration_id"], new_id.as_str());
    assert_eq!(est["interpolated_between_mps"], json!([40.0, 40.0]));
    let (s, stored) = svc
        .get(&format!(
            "/v1/estimates/{}",
            est["id"].as_str().expect("id")
        ))
        .await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(stored["calibration_id"], new_id.as_str());

    // Another train type at the site: none of its own, so 409 too (the band of another type
    // never stands in for it).
    let (s, _, p) = svc
        .post(
            "/v1/estimates",
            json!({"site_id": site, "vehicle": "freight-wagon", "simulation_id": sim40}),
        )
        .await;
    // The simulation is of alfa-pendular: naming freight-wagon is refused first.
    assert_invalid(s, &p, "vehicle");
    let (sim_f, _) = simulate(&svc, &site, "freight-wagon", 25.0).await;
    let (s, _, p) = svc
        .post(
            "/v1/estimates",
            json!({"site_id": site, "simulation_id": sim_f}),
        )
        .await;
    assert_eq!(s, StatusCode::CONFLICT, "{p}");
    assert_eq!(p["calibration_request"]["vehicle"], "freight-wagon");
    assert!(p["calibration_request"].get("profiles").is_none(), "{p}");
    svc.stop().await;
}
