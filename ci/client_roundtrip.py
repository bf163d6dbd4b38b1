"""Generated-client round trip, run by ci/client_roundtrip.sh.

Uses only the client that openapi-python-client generated from openapi/openapi.json (package
`railwim_client`, on sys.path), never hand-written HTTP:
  1. GET /health and GET /v1/track-classes, typed;
  2. POST /v1/calibrations (Alfa Pendular, class 7, 40 m/s) -> 202 and an id; the same again -> 200;
  3. GET /v1/calibrations/{id} until it has succeeded;
  4. POST /v1/simulations (the same train over a class-7 profile, gauge noise 200 N) -> 201;
  5. POST /v1/estimates twice: by simulation_id, and with the passage inline as a ReadingsPassage;
  6. checks: one interval per axle, min <= estimate <= max, all finite and positive, each interval
     within 15 % of the static axle load and containing it, the vehicle interval likewise;
     GET /v1/estimates/{id} gives the same estimate back;
  7. a freight-wagon calibration on the same profiles, a train (Alfa Pendular and two wagons,
     running down) simulated with a TrainDocument, weighed by POST /v1/trains from the stored
     simulation, from its raw signals and from the same record as a logger CSV body at a site;
     each vehicle's and the train's interval contain the static totals, the raw inputs find the
     simulated vehicles, the CSV gives what the JSON signals give, GET /v1/trains/{id} and
     GET /v1/trains?site_id= give the trains back, newest first;
  8. two rails: a site reading each rail (SiteInput rails=both), a freight-wagon calibration at
     it, a passage loaded 56/44 left to right, its estimate: each wheel's estimate and each axle's
     side-to-side difference lie within two half-widths of the simulated ones, and the
     same passage weighed as a train carries the imbalance summary.
Exit status 0 when all holds, 1 with a message naming the step otherwise.
"""

import io
import math
import sys
import time
import xml.etree.ElementTree as ET

import httpx
from railwim_client import Client
from railwim_client.types import File, Unset
from railwim_client.api.calibrations import create_calibration, get_calibration
from railwim_client.api.catalogue import list_track_classes
from railwim_client.api.estimates import create_estimate, get_estimate, get_estimate_intervals
from railwim_client.api.service import health
from railwim_client.api.simulations import create_simulation
from railwim_client.api.sites import create_site
from railwim_client.api.trains import create_train, get_train, list_trains
from railwim_client.models import (
    CalibrationRequest,
    Direction,
    Rails,
    SiteDocument,
    SiteInput,
    StoredSite,
    EstimateRequest,
    JobAccepted,
    ReadingsPassage,
    SimulationRequest,
    StoredEstimate,
    StoredSimulation,
    StoredTrain,
    TrainDocument,
    TrainRequest,
    TrainVehicleInput,
)
from railwim_client.models.profile_input_type_0 import ProfileInputType0

STEP = "start"


def fail(msg):
    print(f"client round trip FAILED at {STEP}: {msg}", file=sys.stderr)
    sys.exit(1)


def step(name):
    global STEP
    STEP = name
    print(f"-- {name}", flush=True)


def expect(resp, status, model=None):
    if resp.status_code != status:
        fail(f"HTTP {int(resp.status_code)}, expected {status}: {resp.content[:500]!r}")
    if model is not None and not isinstance(resp.parsed, model):
        fail(f"response not parsed as {model.__name__}: got {type(resp.parsed).__name__}")
    return resp.parsed


def check_estimate(est, static_loads, label):
    axles = est.axles
    if len(axles) != len(static_loads):
        fail(f"{label}: {len(axles)} axle intervals for {len(static_loads)} axles")
    for j, (a, p) in enumerate(zip(axles, static_loads)):
        vals = (a.measured_n, a.estimate_n, a.min_n, a.max_n)
        if not all(isinstance(v, float | int) and math.isfinite(v) and v > 0 for v in vals):
            fail(f"{label}: axle {j + 1} has a non-finite or non-positive value: {a.to_dict()}")
        if not a.min_n <= a.estimate_n <= a.max_n:
            fail(f"{label}: axle {j + 1} estimate outside its interval: {a.to_dict()}")
        if not (0.85 * p <= a.min_n and a.max_n <= 1.15 * p):
            fail(f"{label}: axle {j + 1} interval [{a.min_n:.0f}, {a.max_n:.0f}] N not within 15 % of {p:.0f} N")
        if not a.min_n <= p <= a.max_n:
            fail(f"{label}: axle {j + 1} interval [{a.min_n:.0f}, {a.max_n:.0f}] N misses the static {p:.0f} N")
        print(f"   axle {j + 1}: {a.estimate_n:9.0f} N in [{a.min_n:9.0f}, {a.max_n:9.0f}] (static {p:.0f} N)")
    v, total = est.vehicle, sum(static_loads)
    if not (v.min_n <= v.estimate_n <= v.max_n and v.min_n <= total <= v.max_n):
        fail(f"{label}: vehicle interval [{v.min_n:.0f}, {v.max_n:.0f}] N, estimate {v.estimate_n:.0f}, static {total:.0f}")
    print(f"   vehicle: {v.estimate_n:9.0f} N in [{v.min_n:9.0f}, {v.max_n:9.0f}] (static {total:.0f} N)")


def check_svg(resp, width, height, label):
    """A picture through the generated client: 200, image/svg+xml, an <svg> of the asked size."""
    if resp.status_code != 200:
        fail(f"{label}: HTTP {int(resp.status_code)}: {resp.content[:300]!r}")
    ctype = resp.headers.get("content-type", "")
    if not ctype.startswith("image/svg+xml"):
        fail(f"{label}: content-type {ctype!r}, expected image/svg+xml")
    body = resp.parsed.payload.read() if isinstance(resp.parsed, File) else resp.content
    try:
        root = ET.fromstring(body)
    except ET.ParseError as exc:
        fail(f"{label}: not XML: {exc}")
    if root.tag != "{http://www.w3.org/2000/svg}svg":
        fail(f"{label}: root element {root.tag}, expected svg")
    if (root.get("width"), root.get("height")) != (str(width), str(height)):
        fail(f"{label}: {root.get('width')} x {root.get('height')}, asked {width} x {height}")
    print(f"   {label}: {len(body)} bytes of SVG, {width} x {height}")


def wait_succeeded(client, cal_id):
    deadline = time.monotonic() + 300
    while True:
        job = expect(get_calibration.sync_detailed(cal_id, client=client), 200)
        if job is None or isinstance(job, dict):
            fail("the generated client has no model for a calibration job (the 200 response is not parsed)")
        status = str(job.status.value if hasattr(job.status, "value") else job.status)
        if status == "succeeded":
            return job
        if status in ("failed", "cancelled"):
            fail(f"calibration {status}: {job.to_dict().get('error')}")
        if time.monotonic() > deadline:
            fail(f"calibration still {status} after 300 s")
        time.sleep(0.2)


def check_train(train, sim, label):
    static = list(sim.static_axle_loads_n)
    if len(train.axles) != len(static):
        fail(f"{label}: {len(train.axles)} axles for {len(static)}")
    names = []
    for v in train.vehicles:
        truth = sum(static[v.first_axle:v.first_axle + v.axle_count])
        if not (v.min_n <= v.estimate_n <= v.max_n and v.min_n <= truth <= v.max_n):
            fail(f"{label}: vehicle {v.position} interval [{v.min_n:.0f}, {v.max_n:.0f}] misses {truth:.0f} N")
        names.append(v.vehicle)
        print(f"   vehicle {v.position} {v.vehicle}: {v.estimate_n:9.0f} N in [{v.min_n:9.0f}, {v.max_n:9.0f}] (static {truth:.0f} N)")
    t, total = train.train, sum(static)
    if not (t.min_n <= t.estimate_n <= t.max_n and t.min_n <= total <= t.max_n):
        fail(f"{label}: train interval [{t.min_n:.0f}, {t.max_n:.0f}] misses {total:.0f} N")
    if t.vehicle_count != len(sim.vehicles) or t.axle_count != len(static):
        fail(f"{label}: {t.vehicle_count} vehicles and {t.axle_count} axles, simulated {len(sim.vehicles)} and {len(static)}")
    print(f"   train: {t.estimate_n:9.0f} N in [{t.min_n:9.0f}, {t.max_n:9.0f}] (static {total:.0f} N)")
    return names


def main():
    base_url = sys.argv[1]
    client = Client(base_url=base_url, timeout=httpx.Timeout(120.0), raise_on_unexpected_status=True)

    step("GET /health")
    resp = health.sync_detailed(client=client)
    expect(resp, 200)
    step("GET /v1/track-classes")
    classes = expect(list_track_classes.sync_detailed(client=client), 200)
    if classes is None or len(classes.items) != 8:
        fail(f"expected the eight track classes, got {classes!r}")

    step("POST /v1/calibrations")
    req = CalibrationRequest(vehicle="alfa-pendular", track_class=7, speed_mps=40.0, profiles=50, seed=1)
    accepted = expect(create_calibration.sync_detailed(client=client, body=req), 202, JobAccepted)
    cal_id = accepted.id
    print(f"   {cal_id} {accepted.status}")
    step("POST /v1/calibrations again (idempotent)")
    again = expect(create_calibration.sync_detailed(client=client, body=req), 200, JobAccepted)
    if again.id != cal_id:
        fail(f"the same request made a second job {again.id}")

    step("GET /v1/calibrations/{id} until succeeded")
    deadline = time.monotonic() + 300
    while True:
        resp = get_calibration.sync_detailed(cal_id, client=client)
        job = expect(resp, 200)
        if job is None or isinstance(job, dict):
            fail("the generated client has no model for a calibration job (the 200 response is not parsed)")
        status = str(job.status.value if hasattr(job.status, "value") else job.status)
        if status == "succeeded":
            break
        if status in ("failed", "cancelled"):
            fail(f"calibration {status}: {job.to_dict().get('error')}")
        if time.monotonic() > deadline:
            fail(f"calibration still {status} after 300 s")
        time.sleep(0.2)
    print(f"   succeeded ({job.progress.done}/{job.progress.total} profiles)")

    step("POST /v1/simulations")
    sim_req = SimulationRequest(vehicle="alfa-pendular", speed_mps=40.0,
                                profile=ProfileInputType0(track_class=7, seed=3), noise_n=200.0)
    sim = expect(create_simulation.sync_detailed(client=client, body=sim_req), 201, StoredSimulation)
    static = list(sim.static_axle_loads_n)
    print(f"   {sim.id}: {len(static)} axles, {len(sim.signals.pairs)} pairs")

    step("POST /v1/estimates (simulation_id)")
    est = expect(create_estimate.sync_detailed(
        client=client, body=EstimateRequest(calibration_id=cal_id, simulation_id=sim.id, confidence=0.95)),
        201, StoredEstimate)
    check_estimate(est, static, "by simulation_id")

    step("POST /v1/estimates (inline ReadingsPassage)")
    passage = ReadingsPassage(speed_mps=sim.speed_mps, pair_readings_n=[list(r) for r in sim.pair_readings_n],
                              unsprung_mass_kg=list(sim.unsprung_mass_kg))
    est2 = expect(create_estimate.sync_detailed(
        client=client, body=EstimateRequest(calibration_id=cal_id, passage=passage)), 201, StoredEstimate)
    check_estimate(est2, static, "inline passage")

    step("GET /v1/estimates/{id}")
    back = expect(get_estimate.sync_detailed(est.id, client=client), 200, StoredEstimate)
    if back.to_dict() != est.to_dict():
        fail("the stored estimate differs from the one POST returned")

    step("GET /v1/estimates/{id}/intervals.svg")
    check_svg(get_estimate_intervals.sync_detailed(est.id, client=client, width=600, height=400),
              600, 400, "intervals")

    step("POST /v1/calibrations (freight wagon, the same profiles)")
    wagon_req = CalibrationRequest(vehicle="freight-wagon", track_class=7, speed_mps=40.0, profiles=50, seed=1)
    wagon_id = expect(create_calibration.sync_detailed(client=client, body=wagon_req), 202, JobAccepted).id
    wait_succeeded(client, wagon_id)

    step("POST /v1/simulations (a train)")
    train_doc = TrainDocument(vehicles=[TrainVehicleInput(vehicle="alfa-pendular"),
                                        TrainVehicleInput(vehicle="freight-wagon", axle_loads_n=[180000.0, 200000.0]),
                                        TrainVehicleInput(vehicle="freight-wagon", gap_m=6.0)],
                              direction=Direction("down"))
    tsim = expect(create_simulation.sync_detailed(client=client, body=SimulationRequest(
        train=train_doc, speed_mps=40.0, profile=ProfileInputType0(track_class=7, seed=5), noise_n=100.0)),
        201, StoredSimulation)
    print(f"   {tsim.id}: {len(tsim.static_axle_loads_n)} axles in {len(tsim.vehicles)} vehicles, {tsim.direction}")

    step("POST /v1/trains (simulation_id)")
    cals = [cal_id, wagon_id]
    trn = expect(create_train.sync_detailed(client=client, body=TrainRequest(
        calibration_ids=cals, simulation_id=tsim.id)), 201, StoredTrain)
    given = check_train(trn, tsim, "by simulation_id")

    step("POST /v1/trains (raw signals)")
    trn2 = expect(create_train.sync_detailed(client=client, body=TrainRequest(
        calibration_ids=cals, signals=tsim.signals)), 201, StoredTrain)
    found = check_train(trn2, tsim, "raw signals")
    if found != given:
        fail(f"the raw record identified {found}, the simulation was {given}")

    step("POST /v1/trains (logger CSV at a site)")
    site = expect(create_site.sync_detailed(client=client, body=SiteDocument(name="round trip")), 201, StoredSite)
    sig = tsim.signals
    header = "t_s," + ",".join(f"pair_{p}" for p in range(len(sig.pairs)))
    rows = [f"{sig.t0_s + i / sig.sample_rate_hz!r}," + ",".join(repr(p.load_n[i]) for p in sig.pairs)
            for i in range(len(sig.pairs[0].load_n))]
    csv = header + "\n" + "\n".join(rows) + "\n"
    trn3 = expect(create_train.sync_detailed(client=client, body=File(payload=io.BytesIO(csv.encode())), site_id=site.id,
                                             calibration_ids=",".join(cals)), 201, StoredTrain)
    check_train(trn3, tsim, "logger CSV")
    if trn3.train.to_dict() != trn2.train.to_dict():
        fail(f"the CSV record weighs {trn3.train.to_dict()}, its JSON signals {trn2.train.to_dict()}")

    step("GET /v1/trains/{id} and GET /v1/trains")
    back = expect(get_train.sync_detailed(trn.id, client=client), 200, StoredTrain)
    if back.to_dict() != trn.to_dict():
        fail("the stored train differs from the one POST returned")
    listed = expect(list_trains.sync_detailed(client=client, limit=10), 200)
    if [t.id for t in listed.items][:3] != [trn3.id, trn2.id, trn.id]:
        fail(f"GET /v1/trains is not newest first: {[t.id for t in listed.items]}")
    at_site = expect(list_trains.sync_detailed(client=client, site_id=site.id), 200)
    if [t.id for t in at_site.items] != [trn3.id]:
        fail(f"GET /v1/trains?site_id= lists {[t.id for t in at_site.items]}")

    step("two rails: POST /v1/sites, /v1/calibrations, /v1/simulations, /v1/estimates, /v1/trains")
    site2 = expect(create_site.sync_detailed(client=client, body=SiteDocument(
        name="round trip, two rails", track_class=7, layout=SiteInput(rails=Rails("both")))), 201, StoredSite)
    if str(site2.layout.rails) != "both":
        fail(f"the site's layout came back as {site2.layout.to_dict()}")
    cal2_id = expect(create_calibration.sync_detailed(client=client, body=CalibrationRequest(
        vehicle="freight-wagon", speed_mps=20.0, profiles=100, seed=3, site_id=site2.id)), 202, JobAccepted).id
    wait_succeeded(client, cal2_id)
    wheel_loads = [w for q in (214000.0, 214000.0) for w in (0.56 * q, 0.44 * q)]
    sim2 = expect(create_simulation.sync_detailed(client=client, body=SimulationRequest(
        vehicle="freight-wagon", speed_mps=20.0, profile=ProfileInputType0(track_class=7, seed=5),
        wheel_loads_n=wheel_loads, noise_n=50.0, site_id=site2.id)), 201, StoredSimulation)
    if isinstance(sim2.rails, Unset) or sim2.rails is None:
        fail("a two-rail simulation came back without its per-rail passages")
    est3 = expect(create_estimate.sync_detailed(client=client, body=EstimateRequest(
        calibration_id=cal2_id, simulation_id=sim2.id, site_id=site2.id)), 201, StoredEstimate)
    for j, a in enumerate(est3.axles):
        ql, qr = wheel_loads[2 * j], wheel_loads[2 * j + 1]
        # One passage is one draw: a 95 % interval misses now and then (coverage itself is
        # measured in tests/method/rails_method.rs). Here each estimate must lie within two half-widths
        # of the truth, which a correct interval fails about once in 10^4 draws, a wrong one at once.
        for side, w, q in (("left", a.wheels.left, ql), ("right", a.wheels.right, qr)):
            if not (w.min_n <= w.estimate_n <= w.max_n and abs(w.estimate_n - q) <= (w.max_n - w.min_n)):
                fail(f"axle {j + 1} {side} wheel {w.estimate_n:.0f} N in [{w.min_n:.0f}, {w.max_n:.0f}] "
                     f"is more than two half-widths from {q:.0f} N")
        d = a.side_to_side
        if not (d.min_n <= d.difference_n <= d.max_n and abs(d.difference_n - (ql - qr)) <= (d.max_n - d.min_n)):
            fail(f"axle {j + 1} side-to-side {d.difference_n:.0f} N in [{d.min_n:.0f}, {d.max_n:.0f}] "
                 f"is more than two half-widths from {ql - qr:.0f} N")
        print(f"   axle {j + 1}: left {a.wheels.left.estimate_n:8.0f} N, right {a.wheels.right.estimate_n:8.0f} N, "
              f"dQ {d.difference_n:7.0f} N in [{d.min_n:7.0f}, {d.max_n:7.0f}] (simulated {ql - qr:.0f} N), "
              f"ratio {d.wheel_load_ratio:.3f} ({d.imbalance})")
    trn4 = expect(create_train.sync_detailed(client=client, body=TrainRequest(
        calibration_ids=[cal2_id], simulation_id=sim2.id, site_id=site2.id)), 201, StoredTrain)
    if isinstance(trn4.imbalances, Unset) or trn4.imbalances is None:
        fail("a two-rail train came back without its imbalance summary")

    print(f"client round trip OK: calibrations {cal_id} {wagon_id} {cal2_id}, simulations {sim.id} {tsim.id} {sim2.id}, "
          f"estimates {est.id} {est2.id} {est3.id}, trains {trn.id} {trn2.id} {trn3.id} {trn4.id}")


if __name__ == "__main__":
    try:
        main()
    except SystemExit:
        raise
    except Exception as exc:  # an import or a parse error inside the generated client
        fail(f"{type(exc).__name__}: {exc}")
