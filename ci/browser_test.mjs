// End-to-end test of the dashboard (docs/dashboard.md) in Debian's headless Chromium, driven by
// playwright-core (web/package.json; no browser is downloaded). Against a running server:
//   1. open the page, enter the API key (kept in sessionStorage, never in a URL);
//   2. submit a calibration and watch its progress reach 100 % in the page;
//   3. open its histogram: the SVG image is loaded and has a size;
//   4. post a simulated train with one wagon over the line category's axle-load limit and see that
//      wagon, and only it, marked overloaded, and the details scrolled into view;
//   5. at a two-rail site (made and calibrated through the API), post a simulated train with one
//      wagon loaded 60/40 side to side and see that wagon, and only it, marked badly loaded; the
//      train's chart has no label over another or over a bar;
//   6. a layout study from the page's form: a comma in its speeds refused, then one submitted
//      (the API stores the form's values); its row reaches `succeeded`, its details name the
//      report's cheapest layout, and its picture loads;
//   7. an asset manager's view of ten class-6 wagons near the limit, measured on the page: the
//      trains sorted by status and filtered, the page and every card within their width at 1280
//      and 1024 px, the chart's labels apart, vehicles numbered from 1 and named in full, one
//      warning item per code, the wide-intervals note with its half-width, and the
//      details in view when opened by a click or by their link (#train-<id>);
//   8. a site's drift monitor: a reference wagon weighed 20 times, then 4 times reading 3 % high
//      (through the API); the site's details (#site-<id>) say drifting since the API's time, and
//      its chart has every passage, the 20 of the baseline, both CUSUMs and the trip;
//   9. a wagon with a wheel flat (simulated on sleepers, weighed from its raw signals through the
//      API): the status filter "a wheel flat listed" shows the trains of the API's status=flat,
//      the wagon's chip and the details' flats table give the API's alarm, vehicle 1, axle 1 and peak,
//      and the train chart marks the wagon's row, and only it, with that alarm;
//  10. the key travelled only in the Authorization header; no CSP violation or page error.
// Screenshots (PNG) of each step go to the directory printed as `screenshots: DIR`.
// Each step prints ok or FAILED with the reason; the last line is "browser: N passed, N failed".
// Run by ci/browser_test.sh (which starts the server); environment:
//   BASE_URL (required), RAILWIM_CI_KEY (the server's write key; empty: a server without keys),
//   SCREENSHOT_DIR (required), CHROMIUM (default /usr/bin/chromium), CAL_PROFILES (default 12),
//   STEP_TIMEOUT_S (default 300, the longest wait of one step).
import { createRequire } from "node:module";
import { mkdtempSync, mkdirSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";

const require = createRequire(new URL("../web/package.json", import.meta.url));
const { chromium } = require("playwright-core");

const BASE_URL = (process.env.BASE_URL ?? "").replace(/\/$/, "");
const KEY = process.env.RAILWIM_CI_KEY ?? "";
const SHOTS = process.env.SCREENSHOT_DIR ?? "";
const CHROMIUM = process.env.CHROMIUM || "/usr/bin/chromium";
const PROFILES = Number(process.env.CAL_PROFILES || 12);
const TIMEOUT_MS = 1000 * Number(process.env.STEP_TIMEOUT_S || 300);
if (!BASE_URL || !SHOTS) {
  console.error("browser_test: BASE_URL and SCREENSHOT_DIR are required");
  process.exit(2);
}
mkdirSync(SHOTS, { recursive: true });
console.log(`screenshots: ${SHOTS}`);

// EN 15528 category D: 22.5 t per axle, 22.5 × 1000 × 9.80665 N (crates/wim/src/estimate/limit.rs).
const LINE = "D";
const LIMIT_N = 22.5 * 1000 * 9.80665;
// A two-axle freight wagon: light (16.3 t, 17.3 t), heavy (25.5 t per axle, 3 t over), light.
const WAGONS = [
  [160000, 170000],
  [250000, 250000],
  [160000, 170000],
];
const OVER = WAGONS.map((w, i) => (Math.min(...w) > LIMIT_N ? i : -1)).filter((i) => i >= 0);
// Two rails (docs/model.md §9): three wagons of 160 kN per axle, the middle one loaded 60/40 side
// to side (a wheel-load ratio of 1.5:1 against the default limit 1.25:1), the others evenly.
const AXLE_N = 160000;
const LEFT_SHARE = [0.5, 0.6, 0.5];
const BADLY = LEFT_SHARE.map((f, i) => (f / (1 - f) > 1.25 || (1 - f) / f > 1.25 ? i : -1)).filter((i) => i >= 0);

const results = [];
let page;
let context;
let calId = "";

async function shot(name) {
  const path = join(SHOTS, `${name}.png`);
  await page.screenshot({ path, fullPage: true });
  console.log(`  screenshot ${path}`);
}

/** The API with the key, as the test's own client (the page is not involved). */
async function apiCall(method, path, body) {
  const headers = { "Content-Type": "application/json" };
  if (KEY) headers.Authorization = `Bearer ${KEY}`;
  const res = await fetch(`${BASE_URL}${path}`, { method, headers, body: body ? JSON.stringify(body) : undefined });
  const json = await res.json();
  if (!res.ok) throw new Error(`${method} ${path}: ${res.status} ${json.detail ?? JSON.stringify(json)}`);
  return json;
}

async function step(n, name, fn) {
  const t0 = Date.now();
  try {
    await fn();
    results.push(true);
    console.log(`step ${n} ${name}: ok (${((Date.now() - t0) / 1000).toFixed(1)} s)`);
    return true;
  } catch (e) {
    results.push(false);
    console.log(`step ${n} ${name}: FAILED: ${e instanceof Error ? e.message : e}`);
    try {
      await shot(`step${n}-failed`);
    } catch {
      /* the page may be gone */
    }
    return false;
  }
}

function check(cond, what) {
  if (!cond) throw new Error(what);
}

/** Waits for the page's details to show the item (the title names it). */
async function detailsOf(id) {
  await page.locator("#details-title", { hasText: id.slice(0, 12) }).waitFor({ timeout: 30000 });
}

/** Where the details card stands in the viewport: its top, and the viewport's height (px). */
async function detailsPlace() {
  return page.evaluate(() => ({ top: document.getElementById("details-section").getBoundingClientRect().top, height: window.innerHeight }));
}

/**
 * Measures the page's fit at its viewport's width: the document and every card (a `main >
 * section`) must be no wider than its box (scrollWidth ≤ clientWidth); returns what it measured.
 */
async function fits(width) {
  await page.setViewportSize({ width, height: 900 });
  // The page redraws its chart for the new width on the next frame: wait for it to say so.
  await page.waitForFunction((w) => {
    const c = document.getElementById("train-chart");
    return !c || Number(c.getAttribute("width")) <= w;
  }, width);
  const m = await page.evaluate(() => ({
    doc: [document.documentElement.scrollWidth, document.documentElement.clientWidth],
    cards: [...document.querySelectorAll("main > section")].map((s) => [s.id, s.scrollWidth, s.clientWidth]),
  }));
  check(m.doc[0] <= m.doc[1], `at ${width} px the page is ${m.doc[0]} px wide in ${m.doc[1]} px`);
  const wide = m.cards.filter(([, sw, cw]) => sw > cw);
  check(wide.length === 0, `at ${width} px cards wider than their box: ${wide.map(([id, sw, cw]) => `${id} ${sw} > ${cw}`).join(", ")}`);
  const cards = m.cards.map(([id, sw, cw]) => `${id.replace(/-section$/, "")} ${sw}/${cw}`).join(", ");
  console.log(`  ${width} px: page scrollWidth/clientWidth ${m.doc[0]}/${m.doc[1]}; cards ${cards}`);
}

/**
 * The train chart's words and bars by their boxes on the page (getBoundingClientRect): no two
 * labels may intersect, and no label may lie over a bar. Returns the counts checked.
 */
async function chartLabelsApart() {
  const r = await page.locator("#train-chart").evaluate((svg) => {
    const box = (e) => {
      const b = e.getBoundingClientRect();
      return { l: b.left, r: b.right, t: b.top, b: b.bottom, what: `${e.getAttribute("class")} "${e.textContent ?? ""}"` };
    };
    const meets = (a, b) => a.l < b.r && b.l < a.r && a.t < b.b && b.t < a.b;
    const labels = [...svg.querySelectorAll("text")].map(box);
    const bars = [...svg.querySelectorAll("rect.bar")].map(box);
    const bad = [];
    labels.forEach((a, i) => labels.slice(i + 1).forEach((b) => meets(a, b) && bad.push(`${a.what} × ${b.what}`)));
    labels.forEach((a) => bars.forEach((b) => meets(a, b) && bad.push(`${a.what} over a bar`)));
    return { labels: labels.length, bars: bars.length, bad };
  });
  check(r.labels > 0 && r.bars > 0, `the chart has ${r.labels} labels and ${r.bars} bars`);
  check(r.bad.length === 0, `overlapping in the chart: ${r.bad.slice(0, 5).join("; ")}`);
  return r;
}

// Step 7: ten two-axle wagons on class-6 track, loaded near category D's 22.5 t per axle (21.8 t to
// 22.7 t), weighed at category D4 (D with mass-per-metre class 4: the preset wagon's length over
// buffers is not known, so every wagon is warned of it, the same message ten times).
const NEAR = Array.from({ length: 10 }, (_, i) => 214000 + 1000 * i);
const CATEGORY = "D4";

// Step 8: a site's drift monitor. A reference wagon of 2 × 160 kN weighed 20 times with its
// readings scattered by about 0.3 % (the baseline), then 4 times reading 3 % high: the API must say
// drifting, and the site's details in the page must show it with the passages and the CUSUM.
const DRIFT_Q = 160000;
const DRIFT_BASELINE = 20;
const DRIFT_HIGH = 4;

async function driftView() {
  const site = await apiCall("POST", "/v1/sites", { name: "drift km 3.2", track_class: 7 });
  const acc = await apiCall("POST", "/v1/calibrations", { site_id: site.id, vehicle: "freight-wagon", speed_mps: 25, profiles: PROFILES, seed: 2 });
  const deadline = Date.now() + TIMEOUT_MS;
  for (;;) {
    const job = await apiCall("GET", `/v1/calibrations/${acc.id}`);
    if (job.status === "succeeded") break;
    check(job.status === "queued" || job.status === "running", `the drift site's calibration ended ${job.status}`);
    check(Date.now() < deadline, `the drift site's calibration is still ${job.status}`);
    await new Promise((r) => setTimeout(r, 200));
  }
  await apiCall("POST", `/v1/sites/${site.id}/references`, { name: "test wagon", vehicle: "freight-wagon", axle_loads_n: [DRIFT_Q, DRIFT_Q] });
  const sim = await apiCall("POST", "/v1/simulations", {
    site_id: site.id,
    speed_mps: 25,
    profile: { track_class: 7, seed: 21 },
    train: { vehicles: [{ vehicle: "freight-wagon", axle_loads_n: [DRIFT_Q, DRIFT_Q] }] },
  });
  for (let i = 0; i < DRIFT_BASELINE + DRIFT_HIGH; i++) {
    const gain = (i < DRIFT_BASELINE ? 1 : 1.03) * (1 + 0.004 * Math.sin(2.3 * i + 0.4));
    const passage = { ...sim, pair_readings_n: sim.pair_readings_n.map((pair) => pair.map((r) => r * gain)) };
    const minute = String(i).padStart(2, "0");
    await apiCall("POST", "/v1/trains", { site_id: site.id, passage, recorded_at: `2026-12-01T08:${minute}:00Z` });
  }
  const d = await apiCall("GET", `/v1/sites/${site.id}/drift`);
  console.log(`  ${site.id}: ${d.status} since ${d.since}, ${d.passages} passages, bias ${(100 * d.bias_rel).toFixed(2)} %`);
  check(d.status === "drifting", `the API says ${d.status} after a 3 % gain change`);
  check(d.passages === DRIFT_BASELINE + DRIFT_HIGH, `the API counts ${d.passages} passages`);

  await page.goto(`${BASE_URL}/#site-${site.id}`);
  const status = page.locator('#drift-status[data-status="drifting"]');
  await status.waitFor({ timeout: 30000 });
  const text = (await status.textContent()) ?? "";
  check(text.includes(d.since.replace("T", " ").replace(/\.\d+Z$/, "Z")), `the page's state "${text}" does not give the API's since ${d.since}`);
  const chart = await page.locator("#drift-chart").evaluate((svg) => ({
    points: svg.querySelectorAll("circle.point").length,
    baseline: svg.querySelectorAll("circle.baseline").length,
    cusum: svg.querySelectorAll("polyline.cusum-high, polyline.cusum-low").length,
    tripped: svg.querySelectorAll("line.tripped").length,
    width: svg.getBoundingClientRect().width,
  }));
  check(chart.points === d.passages, `the chart has ${chart.points} passages, the API ${d.passages}`);
  check(chart.baseline === DRIFT_BASELINE, `the chart has ${chart.baseline} baseline passages`);
  check(chart.cusum === 2 && chart.tripped === 1, `the chart has ${chart.cusum} CUSUM lines and ${chart.tripped} trip marks`);
  check(chart.width > 300, `the chart is ${chart.width} px wide`);
  await page.locator("#details-section").scrollIntoViewIfNeeded();
  await shot("8-drift");
}

/** A warning's group key: its code (the dashboard shows one item per code). */
/**
 * A wheel flat in the page: a wagon simulated on sleepers with a 60 mm flat whose strike is moved
 * to the centre of the site's third pair (as tests/service/flats_api.rs does), weighed from its
 * raw signals; the page's "a wheel flat listed" filter must list exactly the trains the API's
 * `status=flat` does, the wagon's chip carry the flat's alarm, and the details' flats table give
 * the API's alarm, vehicle 1 and axle 1 and the peak in kN.
 */
async function flatView() {
  const acc = await apiCall("POST", "/v1/calibrations", { vehicle: "freight-wagon", speed_mps: 30, track_class: 7, profiles: PROFILES, seed: 4 });
  const deadline = Date.now() + TIMEOUT_MS;
  for (;;) {
    const job = await apiCall("GET", `/v1/calibrations/${acc.id}`);
    if (job.status === "succeeded") break;
    check(job.status === "queued" || job.status === "running", `the flat wagon's calibration ended ${job.status}`);
    check(Date.now() < deadline, `the flat wagon's calibration is still ${job.status}`);
    await new Promise((r) => setTimeout(r, 200));
  }
  const sim = (angle) => ({
    speed_mps: 30,
    profile: { track_class: 7, seed: 1 },
    support: "discrete",
    train: { vehicles: [{ vehicle: "freight-wagon", flats: [{ axle: 0, length_m: 0.06, angle_rad: angle }] }] },
  });
  const first = await apiCall("POST", "/v1/simulations", sim(0));
  const x2 = first.signals.pairs[2].x_m;
  const strikes = first.vehicles[0].flats[0].impacts.map((i) => i.x_m);
  const x = strikes.reduce((a, b) => (Math.abs(b - x2) < Math.abs(a - x2) ? b : a));
  const tau = 2 * Math.PI;
  const p = await apiCall("POST", "/v1/simulations", sim(((((x2 - x) / 0.46) % tau) + tau) % tau));
  const t = await apiCall("POST", "/v1/trains", { calibration_ids: [acc.id], signals: p.signals });
  check((t.flats ?? []).length === 1, `the API lists ${JSON.stringify(t.flats)}, want one flat`);
  const f = t.flats[0];
  check(f.vehicle === 0 && f.axle === 0, `the API's flat is at vehicle ${f.vehicle}, axle ${f.axle}`);
  const listed = await apiCall("GET", "/v1/trains?status=flat");
  const want = listed.items.map((x) => x.id);
  await page.reload();
  await page.locator(`#trains tr[data-id="${t.id}"]`).waitFor({ timeout: 30000 });
  await page.selectOption("#filter-action", "flat");
  // Loaded again from the server with status=flat: the rows are its trains, newest first.
  await page.waitForFunction((n) => document.querySelectorAll("#trains tbody tr[data-id]").length === n, want.length, { timeout: 30000 });
  const shown = await page.locator("#trains tbody tr[data-id]").evaluateAll((rs) => rs.map((r) => r.getAttribute("data-id")));
  check(JSON.stringify(shown) === JSON.stringify(want), `the flat filter shows [${shown}], the API's status=flat [${want}]`);
  const chip = page.locator(`#trains tr[data-id="${t.id}"] .vehicle-chip[data-position="0"]`);
  const chipFlat = await chip.getAttribute("data-flat");
  check(chipFlat === f.alarm, `the wagon's chip says flat ${chipFlat}, the API ${f.alarm}`);
  await page.locator(`#trains tr[data-id="${t.id}"] td.id a`).click();
  await detailsOf(t.id);
  const rows = await page.locator("#train-flats tbody tr").evaluateAll((rs) =>
    rs.map((r) => ({ alarm: r.getAttribute("data-alarm"), cells: [...r.querySelectorAll("td")].map((c) => c.textContent ?? "") })),
  );
  check(rows.length === 1, `${rows.length} rows in the flats table, want 1`);
  const [row] = rows;
  check(row.alarm === f.alarm, `the flats table says ${row.alarm}, the API ${f.alarm}`);
  check(row.cells[1] === "1 freight-wagon" && row.cells[2] === "1", `the flat is shown at vehicle "${row.cells[1]}", axle "${row.cells[2]}"`);
  const peak = (f.peak_n / 1000).toFixed(1);
  check(row.cells[3].startsWith(peak), `the flats table's peak "${row.cells[3]}", the API's ${peak} kN`);
  // The train chart marks the wagon's row with the flat's alarm, and no other row.
  await page.locator("#train-chart text.name").first().waitFor();
  const marks = await page.locator("#train-chart polygon.flat").evaluateAll((ps) => ps.map((p) => [p.getAttribute("data-row"), p.getAttribute("data-alarm")]));
  check(JSON.stringify(marks) === JSON.stringify([["0", f.alarm]]), `the train chart marks flats ${JSON.stringify(marks)}, want row 0 ${f.alarm}`);
  const summary = await page.locator("#details table.kv tr", { hasText: "wheel flats" }).textContent();
  check(/1 to (stop|plan) for|1 below the plan limit/.test(summary ?? ""), `the details say "${summary}"`);
  console.log(`  ${t.id}: flat ${f.alarm} at vehicle 1, axle 1, peak ${peak} kN, listed by status=flat with ${want.length - 1} other train(s)`);
  await page.locator("#details-section").scrollIntoViewIfNeeded();
  await shot("9-flat");
  await page.selectOption("#filter-action", "");
}

const warningKey = (w) => w.code;

async function assetManagerView() {
  const site = await apiCall("POST", "/v1/sites", { name: "class 6 km 41.7", track_class: 6 });
  const acc = await apiCall("POST", "/v1/calibrations", { site_id: site.id, vehicle: "freight-wagon", speed_mps: 15, profiles: PROFILES, seed: 6 });
  const deadline = Date.now() + TIMEOUT_MS;
  for (;;) {
    const job = await apiCall("GET", `/v1/calibrations/${acc.id}`);
    if (job.status === "succeeded") break;
    check(job.status === "queued" || job.status === "running", `the class-6 calibration ended ${job.status}`);
    check(Date.now() < deadline, `the class-6 calibration is still ${job.status}`);
    await new Promise((r) => setTimeout(r, 200));
  }
  const sim = await apiCall("POST", "/v1/simulations", {
    site_id: site.id,
    speed_mps: 15,
    profile: { track_class: 6, seed: 17 },
    train: { vehicles: NEAR.map((q) => ({ vehicle: "freight-wagon", axle_loads_n: [q, q] })) },
  });
  const t = await apiCall("POST", "/v1/trains", { simulation_id: sim.id, site_id: site.id, line_category: CATEGORY });
  const possibly = t.overloads.possibly_over.map((p) => p.position);
  console.log(`  ${t.id}: over [${t.overloads.over.map((p) => p.position + 1)}], possibly over [${possibly.map((p) => p + 1)}] (from 1), ${t.warnings.length} warnings`);
  check(possibly.length > 0, "the scenario gave no possibly-over wagon: the hint is not exercised (loads nearer the limit?)");

  // The page lists trains and sites when it loads.
  await page.reload();
  await page.locator("#health", { hasText: "ok ·" }).waitFor({ timeout: 15000 });
  const row = page.locator(`#trains tr[data-id="${t.id}"]`);
  await row.waitFor({ timeout: 15000 });

  // Those needing action lead: the rows' statuses in the page's order never go back up.
  const order = ["over", "possibly", "unchecked", "ok"];
  const actions = await page.locator("#trains tbody tr").evaluateAll((rs) => rs.map((r) => r.getAttribute("data-action")));
  check(actions.every((a) => order.includes(a)), `rows without a status: ${actions}`);
  check(actions.every((a, i) => i === 0 || order.indexOf(actions[i - 1]) <= order.indexOf(a)), `the trains are not sorted by status: ${actions.join(", ")}`);
  check((await row.getAttribute("data-action")) === (t.overloads.over.length > 0 ? "over" : "possibly"), "the class-6 train's status");
  console.log(`  order of the ${actions.length} trains: ${actions.join(", ")}`);

  // Filters: the status in the page; the site and the dates asked of the server (the rows follow
  // once its answer is drawn).
  await page.selectOption("#filter-action", "possibly");
  const possiblyRows = await page.locator("#trains tbody tr").evaluateAll((rs) => rs.map((r) => r.getAttribute("data-action")));
  check(possiblyRows.every((a) => a === "possibly"), `status "check" shows ${possiblyRows}`);
  await page.selectOption("#filter-action", "");
  await page.selectOption("#filter-site", site.id);
  const rowIds = () => page.locator("#trains tbody tr[data-id]").evaluateAll((rs) => rs.map((r) => r.getAttribute("data-id")));
  await page.waitForFunction(
    (id) => [...document.querySelectorAll("#trains tbody tr[data-id]")].map((r) => r.getAttribute("data-id")).join() === id,
    t.id,
    { timeout: 30000 },
  ).catch(() => {});
  const siteRows = await rowIds();
  check(JSON.stringify(siteRows) === JSON.stringify([t.id]), `the site filter shows [${siteRows}], want [${t.id}]`);

  // Export CSV with the site chosen: the server's rows, one per vehicle of that site's train.
  const [download] = await Promise.all([page.waitForEvent("download", { timeout: 30000 }), page.click("#trains-export")]);
  const csv = readFileSync(await download.path(), "utf8").split("\r\n").filter((l) => l !== "");
  check(
    csv[0] === "train_id,recorded_at,position,vehicle,estimate_t,min_t,max_t,line_check,side_to_side,flat_alarm",
    `the export's header is ${csv[0]}`,
  );
  const exported = csv.slice(1).map((l) => l.split(","));
  check(exported.length === t.vehicles.length && exported.every((r) => r[0] === t.id), `the export holds ${exported.length} rows, want ${t.vehicles.length} of ${t.id}`);
  const heaviest = t.vehicles.reduce((m, v) => Math.max(m, v.estimate_n), 0);
  check(
    exported.some((r) => Math.abs(Number(r[4]) - heaviest / 9806.65) < 6e-4),
    "the export's masses are not the train's in tonnes",
  );
  console.log(`  export: ${download.suggestedFilename()}, ${exported.length} rows`);

  const day = t.created_at.slice(0, 10);
  const next = new Date(Date.parse(`${day}T00:00:00Z`) + 86400000).toISOString().slice(0, 10);
  await page.fill("#filter-from", next);
  await page.locator("#trains td.empty", { hasText: "No train matches" }).waitFor({ timeout: 30000 });
  await page.fill("#filter-from", day);
  await page.fill("#filter-to", day);
  await row.waitFor({ timeout: 5000 });
  await page.click("#filter-reset");
  await page.locator("#trains tbody tr").nth(actions.length - 1).waitFor({ timeout: 5000 });
  check((await page.locator("#trains tbody tr").count()) === actions.length, "Clear does not bring every train back");
  await shot("7-trains-1280");

  // Opened, the details are scrolled into view, and the URL names them.
  await page.evaluate(() => window.scrollTo(0, 0));
  const before = await detailsPlace();
  await row.locator("td.chips").click();
  await detailsOf(t.id);
  await page.locator("#train-chart text.name").first().waitFor();
  const after = await detailsPlace();
  check(after.top > -1 && after.top < after.height, `after opening, the details' top is at ${after.top} px (viewport ${after.height} px)`);
  check(new URL(page.url()).hash === `#train-${t.id}`, `the URL's fragment is ${new URL(page.url()).hash}`);
  console.log(`  details' top at ${Math.round(before.top)} px before opening, ${Math.round(after.top)} px after`);

  // The page fits its width at 1280 px and at 1024 px, with the details open.
  await fits(1280);
  await shot("7-train-details-1280");
  const apart = await chartLabelsApart();
  console.log(`  chart at 1280 px: ${apart.labels} labels, ${apart.bars} bars, no two overlapping`);

  // Vehicles numbered from 1 everywhere people read them; the names whole.
  const names = await page.locator("#train-chart text.name").evaluateAll((ts) => ts.map((e) => e.textContent));
  const want = t.vehicles.map((v) => `${v.position + 1} ${v.vehicle}`);
  check(JSON.stringify(names) === JSON.stringify(want), `the chart's names ${JSON.stringify(names)}, want ${JSON.stringify(want)}`);
  const chips = await row.locator(".vehicle-chip").evaluateAll((cs) => cs.map((c) => Number((c.textContent ?? "").split(" ")[0])));
  check(JSON.stringify(chips) === JSON.stringify(t.vehicles.map((_, i) => i + 1)), `the chips are numbered ${chips}`);
  const firstCol = await page.locator("#train-vehicles tbody tr td:first-child").allTextContents();
  check(firstCol[0] === "1" && firstCol.length === t.vehicles.length, `the details number the vehicles ${firstCol}`);
  const text = await page.locator("main").innerText();
  const zero = text.match(/\b(vehicles?|axles?|pairs?) 0\b/);
  check(!zero, `the page says "${zero?.[0]}"`);

  // Warnings: one item per code, naming the vehicles it concerns from 1. The API joins what says
  // the same of several vehicles into one warning listing them.
  const items = await page.locator("#details-numbers ul.warnings > li").allTextContents();
  const distinct = new Set(t.warnings.map(warningKey));
  check(items.length === distinct.size, `${items.length} warning items for ${distinct.size} distinct codes (${t.warnings.length} warnings)`);
  const lengthWarned = t.warnings.filter((w) => w.code === "length_over_buffers_unknown");
  check(lengthWarned.length <= 1, `${lengthWarned.length} length-over-buffers warnings: the API did not join them`);
  if (lengthWarned[0]?.vehicles?.length === t.vehicles.length) {
    check(items.some((i) => /length over buffers is unknown.*vehicles 1–10$/.test(i)), `no warning item names vehicles 1–10: ${items.join(" | ")}`);
  }
  console.log(`  ${t.warnings.length} warnings shown as ${items.length} item(s): ${items.map((i) => i.slice(-40)).join(" | ")}`);

  // The hint on the wide intervals, with the half-width the API's numbers give.
  const hint = page.locator("#train-hint");
  await hint.waitFor({ timeout: 5000 });
  const straddling = t.vehicles
    .filter((v) => possibly.includes(v.position))
    .flatMap((v) => t.axles.slice(v.first_axle, v.first_axle + v.axle_count))
    .filter((a) => a.limit?.status === "possibly-over")
    .map((a) => (100 * (a.max_n - a.min_n)) / 2 / a.estimate_n);
  const [lo, hi] = [Math.min(...straddling).toFixed(1), Math.max(...straddling).toFixed(1)];
  const hintText = (await hint.textContent()) ?? "";
  check(hintText.includes(lo === hi ? `± ${lo} %` : `± ${lo}–${hi} %`), `the hint does not give the axles' half-width ${lo}–${hi} %: ${hintText}`);
  check(/site calibration/.test(hintText) && hintText.includes('docs/validation.md "Site calibration"'), "the hint names no site calibration or its source");
  console.log(`  hint: straddling axles ± ${lo}–${hi} % of their load`);

  // At 1024 px too (the chart is drawn again for the width).
  await fits(1024);
  const apart1024 = await chartLabelsApart();
  console.log(`  chart at 1024 px: ${apart1024.labels} labels, no two overlapping`);
  await shot("7-train-details-1024");
  await page.setViewportSize({ width: 1280, height: 900 });

  // A link to the details opens them in a fresh page, scrolled to them.
  await page.goto("about:blank");
  await page.goto(`${BASE_URL}/#train-${t.id}`);
  await detailsOf(t.id);
  await page.locator("#train-chart text.name").first().waitFor();
  const linked = await detailsPlace();
  check(linked.top > -1 && linked.top < linked.height, `opened from its link, the details' top is at ${linked.top} px`);
  console.log(`  #train-${t.id.slice(0, 12)}… opened the details at ${Math.round(linked.top)} px`);
}

const profile = mkdtempSync(join(tmpdir(), "railwim-chromium-"));
const requests = [];
const cspViolations = [];
try {
  context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    // The width of an asset manager's laptop; step 8 also measures the page at 1024 px.
    viewport: { width: 1280, height: 900 },
    args: [
      "--headless",
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
  page = context.pages()[0] ?? (await context.newPage());
  page.setDefaultTimeout(TIMEOUT_MS);
  page.on("request", (r) => requests.push({ url: r.url(), auth: r.headers()["authorization"] ?? "" }));
  page.on("console", (m) => {
    if (/Content.Security.Policy|Refused to/i.test(m.text())) cspViolations.push(m.text());
  });
  page.on("pageerror", (e) => cspViolations.push(`page error: ${e.message}`));

  const opened = await step(1, "open the dashboard and enter the key", async () => {
    const res = await page.goto(`${BASE_URL}/`);
    check(res && res.status() === 200, `GET / answered ${res?.status()}`);
    check((res.headers()["content-security-policy"] ?? "").includes("default-src 'self'"), "no CSP on the page");
    if (KEY) {
      // Without the key the page says so (the API answered 401).
      await page.locator("#message.error").waitFor({ timeout: 15000 });
      await page.fill("#key-input", KEY);
      await page.click("#key-save");
    }
    await page.locator("#health", { hasText: "ok ·" }).waitFor({ timeout: 15000 });
    await page.locator("#cal-vehicle option[value='freight-wagon']").waitFor({ state: "attached" });
    const stored = await page.evaluate(() => sessionStorage.getItem("railwim.apiKey") ?? "");
    check(stored === KEY, "the key is not in sessionStorage");
    check(!page.url().includes(KEY) || !KEY, "the key is in the page's URL");
    await shot("1-opened");
  });

  if (opened) {
    const calibrated = await step(2, "submit a calibration and see its progress reach 100 %", async () => {
      await page.selectOption("#cal-vehicle", "freight-wagon");
      const form = page.locator("#calibration-form");
      await form.locator("input[name=track_class]").fill("7");
      await form.locator("input[name=speed_mps]").fill("25");
      await form.locator("input[name=profiles]").fill(String(PROFILES));
      await form.locator("input[name=seed]").fill("1");
      await page.click("#cal-submit");
      await page.locator("#message", { hasText: /Calibration cal_\w+/ }).waitFor({ timeout: 30000 });
      calId = ((await page.textContent("#message")) ?? "").match(/cal_\w+/)?.[0] ?? "";
      check(calId, "no calibration id in the page's message");
      const row = page.locator(`#calibrations tr[data-id="${calId}"]`);
      await row.waitFor();
      // The percentages the page shows while the job runs (polled once a second by the page).
      const seen = [];
      let shotRunning = false;
      const deadline = Date.now() + TIMEOUT_MS;
      for (;;) {
        const status = await row.getAttribute("data-status");
        const pct = Number(await row.locator(".progress-text").getAttribute("data-percent"));
        if (seen[seen.length - 1] !== pct) seen.push(pct);
        if (status === "running" && !shotRunning && pct > 0 && pct < 100) {
          await shot("2-calibration-running");
          shotRunning = true;
        }
        if (status === "succeeded") break;
        check(status === "queued" || status === "running", `the job ended ${status}`);
        check(Date.now() < deadline, `still ${status} at ${pct} % after ${TIMEOUT_MS / 1000} s`);
        await page.waitForTimeout(200);
      }
      const pct = await row.locator(".progress-text").getAttribute("data-percent");
      check(pct === "100", `succeeded but the page shows ${pct} %`);
      const bar = await row.locator("progress").evaluate((p) => [p.value, p.max]);
      check(bar[0] === PROFILES && bar[1] === PROFILES, `progress bar ${bar[0]}/${bar[1]}, want ${PROFILES}/${PROFILES}`);
      console.log(`  ${calId}: percentages seen in the page ${seen.join(" → ")}`);
    });

    await step(3, "open the calibration's histogram (GET /v1/calibrations/{id}/histogram.svg)", async () => {
      check(calibrated && calId, "no succeeded calibration from step 2");
      await page.click(`#calibrations tr[data-id="${calId}"]`);
      const img = page.locator("#details-plot[data-loaded='true']");
      const err = page.locator("#details-plot-error:not([hidden])");
      await Promise.race([img.waitFor({ timeout: 30000 }), err.waitFor({ timeout: 30000 })]);
      if (await err.isVisible()) throw new Error((await err.textContent()) ?? "plot error");
      const natural = await img.evaluate((i) => [i.naturalWidth, i.naturalHeight, i.src.slice(0, 5)]);
      check(natural[0] > 0 && natural[1] > 0, `the image has natural size ${natural[0]}×${natural[1]}`);
      check(natural[2] === "blob:", `the image is not shown from a blob: URL (${natural[2]})`);
      const box = await img.boundingBox();
      check(box && box.width > 0 && box.height > 0, "the image has no size on the page");
      await img.scrollIntoViewIfNeeded();
      await shot("3-histogram");
    });

    await step(4, `post a simulated train with wagon ${OVER.map((i) => i + 1)} over category ${LINE}`, async () => {
      check(OVER.length === 1 && OVER[0] === 1, "the test's train does not have exactly its second wagon over");
      check(calibrated, "no succeeded calibration to weigh with (step 2)");
      const form = page.locator("#train-form");
      await form.locator("input[name=speed_mps]").fill("25");
      await form.locator("input[name=track_class]").fill("7");
      await form.locator("input[name=seed]").fill("11");
      await form.locator("input[name=line_category]").fill(LINE);
      await form.locator("textarea[name=vehicles]").fill(WAGONS.map((w) => `freight-wagon ${w.join(",")}`).join("\n"));
      await page.click("#train-submit");
      await page.locator("#message", { hasText: /Train trn_\w+ weighed/ }).waitFor({ timeout: 60000 });
      const trainId = ((await page.textContent("#message")) ?? "").match(/trn_\w+/)?.[0] ?? "";
      const row = page.locator(`#trains tr[data-id="${trainId}"]`);
      await row.waitFor();
      const chips = await row.locator(".vehicle-chip").evaluateAll((cs) =>
        cs.map((c) => ({ pos: Number(c.getAttribute("data-position")), over: c.classList.contains("overloaded") })),
      );
      check(chips.length === WAGONS.length, `${chips.length} vehicles in the row, want ${WAGONS.length}`);
      const marked = chips.filter((c) => c.over).map((c) => c.pos);
      check(JSON.stringify(marked) === JSON.stringify(OVER), `marked overloaded in the list: [${marked}], want [${OVER}]`);
      // The details table marks the same wagon.
      await page.locator("#train-vehicles").waitFor();
      const rows = await page.locator("#train-vehicles tbody tr").evaluateAll((rs) =>
        rs.map((r) => ({ pos: Number(r.getAttribute("data-position")), over: r.classList.contains("overloaded") })),
      );
      const markedRows = rows.filter((r) => r.over).map((r) => r.pos);
      check(JSON.stringify(markedRows) === JSON.stringify(OVER), `marked overloaded in the details: [${markedRows}], want [${OVER}]`);
      // Opened by the page, the details are scrolled into view.
      const place = await detailsPlace();
      // Scrolled into view: at the top, to within a pixel (scrollIntoView lands on sub-pixel positions).
      check(place.top > -1 && place.top < place.height, `the details' top is at ${place.top} px, outside the ${place.height} px viewport`);
      // And the API's own verdict, asked directly with the key, is the same.
      const res = await fetch(`${BASE_URL}/v1/trains/${trainId}`, { headers: KEY ? { Authorization: `Bearer ${KEY}` } : {} });
      const t = await res.json();
      const apiOver = (t.overloads?.over ?? []).map((p) => p.position);
      check(JSON.stringify(apiOver) === JSON.stringify(OVER), `the API says over: [${apiOver}], want [${OVER}]`);
      console.log(`  ${trainId}: overloaded wagon(s) ${OVER.map((i) => i + 1)} marked in the list and the details`);
      await page.locator(`#trains tr[data-id="${trainId}"]`).scrollIntoViewIfNeeded();
      await shot("4-train");
      await page.locator("#details-section").scrollIntoViewIfNeeded();
      await shot("4-train-details");
    });

    await step(5, `at a two-rail site, post a simulated train with wagon ${BADLY.map((i) => i + 1)} loaded 60/40 side to side`, async () => {
      check(BADLY.length === 1 && BADLY[0] === 1, "the test's train does not have exactly its second wagon badly loaded");
      const site = await apiCall("POST", "/v1/sites", {
        name: "two rails km 3.1",
        track_class: 7,
        layout: { start_m: 25.0, sleeper_spacing_m: 0.6, pairs: 6, gap_m: 0.25, rails: "both" },
      });
      const acc = await apiCall("POST", "/v1/calibrations", {
        site_id: site.id, vehicle: "freight-wagon", speed_mps: 25, profiles: PROFILES, seed: 3,
      });
      const deadline = Date.now() + TIMEOUT_MS;
      for (;;) {
        const job = await apiCall("GET", `/v1/calibrations/${acc.id}`);
        if (job.status === "succeeded") break;
        check(job.status === "queued" || job.status === "running", `the two-rail calibration ended ${job.status}`);
        check(Date.now() < deadline, `the two-rail calibration is still ${job.status}`);
        await new Promise((r) => setTimeout(r, 200));
      }
      // The page lists sites when it loads: load it again (the key stays in sessionStorage).
      await page.reload();
      await page.locator("#health", { hasText: "ok ·" }).waitFor({ timeout: 15000 });
      await page.locator(`#sites tr[data-id="${site.id}"]`, { hasText: "6 × 2 rails" }).waitFor({ timeout: 15000 });
      const form = page.locator("#train-form");
      await form.locator(`select[name=site_id] option[value="${site.id}"]`).waitFor({ state: "attached" });
      await form.locator("select[name=site_id]").selectOption(site.id);
      await form.locator("input[name=speed_mps]").fill("25");
      await form.locator("input[name=track_class]").fill("7");
      await form.locator("input[name=seed]").fill("12");
      await form.locator("input[name=line_category]").fill(LINE);
      const lines = LEFT_SHARE.map((f) => {
        const w = `${Math.round(f * AXLE_N)}/${Math.round((1 - f) * AXLE_N)}`;
        return `freight-wagon ${w},${w}`;
      });
      await form.locator("textarea[name=vehicles]").fill(lines.join("\n"));
      await page.click("#train-submit");
      await page.locator("#message", { hasText: /Train trn_\w+ weighed.*badly loaded side to side/ }).waitFor({ timeout: 60000 });
      const trainId = ((await page.textContent("#message")) ?? "").match(/trn_\w+/)?.[0] ?? "";
      const row = page.locator(`#trains tr[data-id="${trainId}"]`);
      await row.waitFor();
      const chips = await row.locator(".vehicle-chip").evaluateAll((cs) =>
        cs.map((c) => ({ pos: Number(c.getAttribute("data-position")), side: c.getAttribute("data-imbalance"), badge: c.textContent })),
      );
      check(chips.length === LEFT_SHARE.length, `${chips.length} vehicles in the row, want ${LEFT_SHARE.length}`);
      check(chips.every((c) => c.side === "over" || c.side === "within"), `side verdicts in the list: ${chips.map((c) => c.side)}`);
      const marked = chips.filter((c) => c.side === "over").map((c) => c.pos);
      check(JSON.stringify(marked) === JSON.stringify(BADLY), `marked badly loaded in the list: [${marked}], want [${BADLY}]`);
      check(chips.filter((c) => c.side === "over").every((c) => /side/i.test(c.badge ?? "")), "a badly loaded chip has no `side` badge");
      await page.locator("#train-vehicles").waitFor();
      const rows = await page.locator("#train-vehicles tbody tr").evaluateAll((rs) =>
        rs.map((r) => ({ pos: Number(r.getAttribute("data-position")), side: r.getAttribute("data-imbalance"), text: r.textContent ?? "" })),
      );
      const markedRows = rows.filter((r) => r.side === "over").map((r) => r.pos);
      check(JSON.stringify(markedRows) === JSON.stringify(BADLY), `marked badly loaded in the details: [${markedRows}], want [${BADLY}]`);
      check(rows.every((r) => r.text.includes("kN")), "a details row does not show the vehicle's ΔQ");
      // The chart's two columns (heaviest axle, side to side with its ±limits): no label over another or a bar.
      const apart = await chartLabelsApart();
      console.log(`  two-rail chart: ${apart.labels} labels, ${apart.bars} bars, no two overlapping`);
      const t = await apiCall("GET", `/v1/trains/${trainId}`);
      const apiBadly = (t.imbalances?.over ?? []).map((p) => p.position);
      check(JSON.stringify(apiBadly) === JSON.stringify(BADLY), `the API says badly loaded: [${apiBadly}], want [${BADLY}]`);
      const ratio = t.vehicles[BADLY[0]].side_to_side.ratio;
      console.log(`  ${trainId}: wagon ${BADLY.map((i) => i + 1)} marked badly loaded (vehicle ΔQ/Q ${(100 * ratio).toFixed(1)} %, loaded 20 %)`);
      await row.scrollIntoViewIfNeeded();
      await shot("5-two-rail-train");
      await page.locator("#details-section").scrollIntoViewIfNeeded();
      await shot("5-two-rail-train-details");
    });

    await step(6, "a layout study from the form: its progress, its cheapest layout and its picture in the page", async () => {
      // A small study (the freight wagon on class 6 at 15 m/s, up to 4 pairs in 12 cribs) with a
      // target that some layout reaches, so that the report names a cheapest one.
      const form = page.locator("#study-form");
      await page.selectOption("#study-vehicle", "freight-wagon");
      const values = { track_class: "6", speeds_mps: "15,5", target_pct: "10", max_pairs: "4", max_cribs: "12", profiles: "8", trials: "16", seed: "5" };
      for (const [name, v] of Object.entries(values)) await form.locator(`input[name=${name}]`).fill(v);
      // A decimal comma is refused in the page, not read as two speeds.
      const before = (await apiCall("GET", "/v1/studies")).items.length;
      await page.click("#study-submit");
      await page.locator("#message.error", { hasText: "speeds_mps" }).waitFor({ timeout: 10000 });
      check((await apiCall("GET", "/v1/studies")).items.length === before, "a study was submitted with a comma in its speeds");
      await form.locator("input[name=speeds_mps]").fill("15");
      await page.click("#study-submit");
      await page.locator("#message", { hasText: /Layout study std_\w+/ }).waitFor({ timeout: 30000 });
      const id = ((await page.textContent("#message")) ?? "").match(/std_\w+/)?.[0] ?? "";
      check(id, "no study id in the page's message");
      const asked = (await apiCall("GET", `/v1/studies/${id}`)).request;
      const want = { kind: "layout", vehicle: "freight-wagon", track_class: 6, speeds_mps: [15], max_pairs: 4, max_cribs: 12, profiles: 8, trials: 16, seed: 5, target_half_width_rel: 0.1 };
      for (const [k, v] of Object.entries(want)) {
        check(JSON.stringify(asked[k]) === JSON.stringify(v), `the stored request's ${k} is ${JSON.stringify(asked[k])}, want ${JSON.stringify(v)}`);
      }
      const row = page.locator(`#studies tr[data-id="${id}"]`);
      await row.waitFor({ timeout: 15000 });
      await page.locator(`#studies tr[data-id="${id}"][data-status="succeeded"]`).waitFor();
      const pct = await row.locator(".progress-text").getAttribute("data-percent");
      check(pct === "100", `succeeded but the page shows ${pct} %`);
      await row.click();
      const job = await apiCall("GET", `/v1/studies/${id}`);
      const c = job.result?.cheapest;
      check(c, `the report names no cheapest layout: ${job.result?.limit ?? job.status}`);
      const numbers = page.locator("#details-numbers");
      await page.locator("#details-numbers", { hasText: "cheapest layout reaching it" }).waitFor({ timeout: 30000 });
      const text = (await numbers.textContent()) ?? "";
      const layout = `${c.pairs} pairs (${c.family}), cribs ${c.cribs.join(", ")}`;
      check(text.includes(layout), `the details do not give the report's cheapest layout (${layout})`);
      const img = page.locator("#details-plot[data-loaded='true']");
      const err = page.locator("#details-plot-error:not([hidden])");
      await Promise.race([img.waitFor({ timeout: 30000 }), err.waitFor({ timeout: 30000 })]);
      if (await err.isVisible()) throw new Error((await err.textContent()) ?? "plot error");
      const natural = await img.evaluate((i) => [i.naturalWidth, i.naturalHeight]);
      check(natural[0] > 0 && natural[1] > 0, `the study's picture has natural size ${natural[0]}×${natural[1]}`);
      console.log(`  ${id}: cheapest ${layout}`);
      await page.locator("#details-section").scrollIntoViewIfNeeded();
      await shot("6-study");
    });

    await step(7, "an asset manager's view: a class-6 train of ten wagons near the limit", async () => {
      await assetManagerView();
    });

    await step(8, "a site's drift monitor: a reference wagon reading 3 % high after its baseline", async () => {
      await driftView();
    });

    await step(9, "a wheel flat: listed by the status filter, on the wagon's chip and in the details", async () => {
      await flatView();
    });

    await step(10, "the key travelled only in the header", async () => {
      const api = requests.filter((r) => new URL(r.url).pathname.startsWith("/v1/"));
      check(api.length > 0, "the page made no API request");
      if (KEY) {
        check(requests.every((r) => !r.url.includes(KEY)), "the key appeared in a request URL");
        const withKey = api.filter((r) => r.auth === `Bearer ${KEY}`).length;
        console.log(`  ${api.length} API requests, ${withKey} with the key (those before it was entered had none)`);
        check(withKey > 0, "no API request carried the key");
      }
      check(cspViolations.length === 0, `CSP violations or page errors: ${cspViolations.join(" | ")}`);
    });
  }
} catch (e) {
  results.push(false);
  console.log(`browser test: FAILED before the steps finished: ${e instanceof Error ? e.message : e}`);
} finally {
  if (context) await context.close();
  rmSync(profile, { recursive: true, force: true });
}
const passed = results.filter(Boolean).length;
const failed = results.length - passed;
console.log(`browser: ${passed} passed, ${failed} failed`);
process.exit(failed === 0 && passed > 0 ? 0 : 1);
