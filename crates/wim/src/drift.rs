//! A site over months: the residuals of reference vehicles (vehicles of known mass) against what
//! the site weighs them at, and the monitor that tells a change of the site (a gauge's gain, a
//! railpad, a loosened sensor) from the bias it always had (docs/model.md §13).
//!
//! A site's dynamic bias is fixed per vehicle type and speed: a reference's residuals against a
//! class calibration are not centred on 0 even when nothing changes. The monitor therefore watches
//! for **change**: each reference's first [`BASELINE_PASSAGES`] standardised residuals after the
//! calibration that covers it give its baseline (mean and standard deviation of z); every later
//! passage, standardised against its reference's baseline, feeds one two-sided CUSUM of the site
//! ([`CUSUM_K`], [`CUSUM_H`], chosen by [`false_alarm_study`] and [`detection_study`]). Beside
//! it, the absolute bias against the known masses with its 95 % interval ([`bias`]).
//!
//! One piece of code for the service (`GET /v1/sites/{id}/drift`) and the study that chose its
//! parameters: [`Monitor`] is the state machine both run.

use serde::{Deserialize, Serialize};

use crate::stats::{mean, sample_std, t_quantile};
use railwim_model::unevenness::UniformStream;

/// Passages of a reference that make its baseline.
pub const BASELINE_PASSAGES: usize = 20;

/// The CUSUM's reference value k, in baseline standard deviations: half the shift it is tuned to
/// (docs/model.md §13, docs/validation.md "Drift").
pub const CUSUM_K: f64 = 0.5;

/// The CUSUM's decision interval h, in baseline standard deviations: the smallest on a grid of
/// 0.25 for which simulated sites, each watched for the 500 passages after its calibration, give
/// at least [`STUDY_TARGET`] passages per false alarm (the target of 500 with a fifth to spare, so
/// that other draws of sites meet it too), with the baseline estimated from 20 passages as the
/// service does (docs/validation.md "Drift").
pub const CUSUM_H: f64 = 7.25;

/// The passages per false alarm the study that chose [`CUSUM_H`] asked for.
pub const STUDY_TARGET: f64 = 600.0;

/// The least standard deviation of a baseline's z: a scatter a hundred times below what the
/// intervals promise means the same passage repeated, not a quiet site.
pub const MIN_BASELINE_SD: f64 = 0.01;

/// The monitor's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorParams {
    pub baseline: usize,
    pub k: f64,
    pub h: f64,
}

impl Default for MonitorParams {
    fn default() -> Self {
        Self {
            baseline: BASELINE_PASSAGES,
            k: CUSUM_K,
            h: CUSUM_H,
        }
    }
}

/// One passage of a reference, compared with its known mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Residual {
    /// (estimate − known) / known.
    pub residual_rel: f64,
    /// (estimate − known) / σ: σ the estimate's (half-width / k) and the reference's
    /// (uncertainty_rel × known) combined.
    pub z: f64,
}

/// The residual of an estimated total against a known one: `None` when the estimate gives no σ
/// (a zero-width interval with a reference of no uncertainty), the coverage factor is not
/// positive, or a number is not finite.
pub fn residual(
    estimate_n: f64,
    min_n: f64,
    max_n: f64,
    k: f64,
    known_n: f64,
    uncertainty_rel: f64,
) -> Option<Residual> {
    let finite = [estimate_n, min_n, max_n, k, known_n, uncertainty_rel]
        .iter()
        .all(|v| v.is_finite());
    if !finite || k <= 0.0 || known_n <= 0.0 || uncertainty_rel < 0.0 {
        return None;
    }
    let sigma_estimate = 0.5 * (max_n - min_n).abs() / k;
    let sigma_reference = uncertainty_rel * known_n;
    let sigma = sigma_estimate.hypot(sigma_reference);
    if sigma <= 0.0 {
        return None;
    }
    let d = estimate_n - known_n;
    Some(Residual {
        residual_rel: d / known_n,
        z: d / sigma,
    })
}

/// What the monitor says of a site.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub enum DriftStatus {
    /// No reference has its baseline yet.
    Insufficient,
    /// Watching; no change found.
    Ok,
    /// The CUSUM passed h: the site has changed since its baseline.
    Drifting,
}

/// The monitor after one passage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The passage went into its reference's baseline (no CUSUM yet).
    pub baseline: bool,
    /// The CUSUMs after it (`None` for a baseline passage).
    pub cusum_high: Option<f64>,
    pub cusum_low: Option<f64>,
    /// This passage took the monitor to `drifting`.
    pub tripped: bool,
}

/// A reference's baseline, as its passages come.
#[derive(Debug, Clone)]
struct Stream {
    key: u64,
    zs: Vec<f64>,
    /// Mean and standard deviation of z, once complete.
    centre: Option<(f64, f64)>,
}

/// The two-sided CUSUM of a site over its references' standardised residuals.
#[derive(Debug, Clone)]
pub struct Monitor {
    params: MonitorParams,
    streams: Vec<Stream>,
    high: f64,
    low: f64,
    passages: usize,
    baseline_passages: usize,
    tripped_at: Option<usize>,
}

impl Monitor {
    pub fn new(params: MonitorParams) -> Self {
        Self {
            params,
            streams: Vec::new(),
            high: 0.0,
            low: 0.0,
            passages: 0,
            baseline_passages: 0,
            tripped_at: None,
        }
    }

    /// Takes the next passage of the reference `stream` (its z); the state after it.
    pub fn push(&mut self, stream: u64, z: f64) -> Step {
        let index = self.passages;
        self.passages += 1;
        let at = match self.streams.iter().position(|s| s.key == stream) {
            Some(i) => i,
            None => {
                self.streams.push(Stream {
                    key: stream,
                    zs: Vec::with_capacity(self.params.baseline),
                    centre: None,
                });
                self.streams.len() - 1
            }
        };
        let s = &mut self.streams[at];
        let Some((m, sd)) = s.centre else {
            s.zs.push(z);
            self.baseline_passages += 1;
            if s.zs.len() >= self.params.baseline {
                s.centre = Some((mean(&s.zs), sample_std(&s.zs).max(MIN_BASELINE_SD)));
            }
            return Step {
                baseline: true,
                cusum_high: None,
                cusum_low: None,
                tripped: false,
            };
        };
        let u = (z - m) / sd;
        self.high = (self.high + u - self.params.k).max(0.0);
        self.low = (self.low - u - self.params.k).max(0.0);
        let tripped =
            self.tripped_at.is_none() && (self.high > self.params.h || self.low > self.params.h);
        if tripped {
            self.tripped_at = Some(index);
        }
        Step {
            baseline: false,
            cusum_high: Some(self.high),
            cusum_low: Some(self.low),
            tripped,
        }
    }

    pub fn status(&self) -> DriftStatus {
        if self.tripped_at.is_some() {
            DriftStatus::Drifting
        } else if self.streams.iter().any(|s| s.centre.is_some()) {
            DriftStatus::Ok
        } else {
            DriftStatus::Insufficient
        }
    }

    /// The passage (its index, from 0) that took the monitor to `drifting`.
    pub fn tripped_at(&self) -> Option<usize> {
        self.tripped_at
    }

    pub fn passages(&self) -> usize {
        self.passages
    }

    /// Passages that went into baselines.
    pub fn baseline_passages(&self) -> usize {
        self.baseline_passages
    }
}

/// The absolute bias of a site's estimates against the known masses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bias {
    /// The mean residual_rel.
    pub bias_rel: f64,
    /// Its 95 % interval.
    pub bias_min_rel: f64,
    pub bias_max_rel: f64,
}

/// The mean of `residuals_rel` with its 95 % interval, t_{n−1} √(s²/n + ū²): the scatter of the
/// mean and the references' own uncertainty `uncertainties_rel` (one per passage; its mean ū taken
/// as one offset common to all, which a mean over passages does not shrink). `None` below two
/// passages.
pub fn bias(residuals_rel: &[f64], uncertainties_rel: &[f64]) -> Option<Bias> {
    let n = residuals_rel.len();
    if n < 2 || uncertainties_rel.len() != n {
        return None;
    }
    let m = mean(residuals_rel);
    let s = sample_std(residuals_rel);
    let u = mean(uncertainties_rel);
    let half = t_quantile(0.975, (n - 1) as f64) * (s * s / n as f64 + u * u).sqrt();
    half.is_finite().then_some(Bias {
        bias_rel: m,
        bias_min_rel: m - half,
        bias_max_rel: m + half,
    })
}

// --- the simulation that chose k and h ------------------------------------------------------------

/// A simulated site: what its estimates of a reference scatter by, and the reference's own
/// uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatedSite {
    /// σ of one passage's vehicle total, relative (a site calibration: 0.003–0.005).
    pub noise_rel: f64,
    /// The reference's one standard uncertainty, relative: its known mass is off the truth by
    /// one draw of this, the same for all its passages.
    pub uncertainty_rel: f64,
    /// The site's dynamic bias for the reference's type and speed, one standard deviation
    /// (relative): one draw per simulated site.
    pub bias_sd_rel: f64,
    /// The coverage factor of the estimates' intervals.
    pub coverage_k: f64,
}

impl SimulatedSite {
    /// A site calibration as docs/validation.md measures them: σ 0.4 % of a vehicle total, a
    /// reference weighed to 0.5 %, a dynamic bias of 0.3 %, k = 2.1 (20 profiles, 95 %).
    pub const fn site_calibration(noise_rel: f64) -> Self {
        Self {
            noise_rel,
            uncertainty_rel: 0.005,
            bias_sd_rel: 0.003,
            coverage_k: 2.1,
        }
    }
}

/// One simulated reference at one site: its fixed offsets, and its passages' z one by one.
struct SimulatedReference {
    site: SimulatedSite,
    rng: UniformStream,
    known: f64,
    bias: f64,
}

impl SimulatedReference {
    fn new(site: SimulatedSite, seed: u64, index: u64) -> Self {
        let mut rng = UniformStream::new(seed, index);
        let truth = 1.0;
        let known = truth * (1.0 + site.uncertainty_rel * rng.next_normal());
        let bias = site.bias_sd_rel * rng.next_normal();
        Self {
            site,
            rng,
            known,
            bias,
        }
    }

    /// The z of the next passage at gain `gain` (1 before a change), through [`residual`] as the
    /// service computes it: the estimate's interval ± k σ with σ its own scatter.
    fn next_z(&mut self, gain: f64) -> f64 {
        let e = (1.0 + self.bias) * (1.0 + self.site.noise_rel * self.rng.next_normal()) * gain;
        let half = self.site.coverage_k * self.site.noise_rel * e;
        residual(
            e,
            e - half,
            e + half,
            self.site.coverage_k,
            self.known,
            self.site.uncertainty_rel,
        )
        .map_or(0.0, |r| r.z)
    }
}

/// The false alarms of the monitor with `params` on sites that do not change: `sites` simulated
/// sites, each watched for `passages` reference passages after its baseline; after an alarm the
/// site is recalibrated (a new baseline) and watched again. Passages watched per false alarm
/// (censored runs count their passages: the rate's estimate), the alarms and passages watched.
pub fn false_alarm_study(
    site: SimulatedSite,
    params: MonitorParams,
    sites: u64,
    passages: usize,
    seed: u64,
) -> FalseAlarms {
    let (mut watched, mut alarms) = (0usize, 0usize);
    for s in 0..sites {
        let mut reference = SimulatedReference::new(site, seed, s);
        let mut left = passages;
        while left > 0 {
            let mut m = Monitor::new(params);
            for _ in 0..params.baseline {
                m.push(0, reference.next_z(1.0));
            }
            while left > 0 {
                left -= 1;
                watched += 1;
                if m.push(0, reference.next_z(1.0)).tripped {
                    alarms += 1;
                    break;
                }
            }
        }
    }
    FalseAlarms {
        passages: watched,
        alarms,
    }
}

/// What [`false_alarm_study`] counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FalseAlarms {
    pub passages: usize,
    pub alarms: usize,
}

impl FalseAlarms {
    /// Passages watched per false alarm (infinite with none).
    pub fn passages_per_alarm(&self) -> f64 {
        self.passages as f64 / self.alarms as f64
    }
}

/// How late the monitor flags a gain change: `trials` simulated sites, each with its baseline,
/// `before` passages at gain 1, then the gain `gain` (1.01: the estimates 1 % high) for up to
/// `max_after` passages. A trial that alarms before the change is not counted (a false alarm,
/// [`false_alarm_study`]'s business).
pub fn detection_study(
    site: SimulatedSite,
    params: MonitorParams,
    gain: f64,
    trials: u64,
    before: usize,
    max_after: usize,
    seed: u64,
) -> Detection {
    let mut delays = Vec::new();
    let mut missed = 0usize;
    'trials: for t in 0..trials {
        let mut reference = SimulatedReference::new(site, seed, t);
        let mut m = Monitor::new(params);
        for _ in 0..params.baseline {
            m.push(0, reference.next_z(1.0));
        }
        for _ in 0..before {
            if m.push(0, reference.next_z(1.0)).tripped {
                continue 'trials;
            }
        }
        for n in 1..=max_after {
            if m.push(0, reference.next_z(gain)).tripped {
                delays.push(n);
                continue 'trials;
            }
        }
        missed += 1;
    }
    delays.sort_unstable();
    Detection { delays, missed }
}

/// What [`detection_study`] measured: the passages from the change to the alarm (the passage
/// that tripped it counted; sorted), and the trials that did not alarm within `max_after`.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub delays: Vec<usize>,
    pub missed: usize,
}

impl Detection {
    pub fn mean(&self) -> f64 {
        self.delays.iter().sum::<usize>() as f64 / self.delays.len() as f64
    }

    /// The `p` quantile of the delays (nearest rank), `None` when none alarmed.
    pub fn quantile(&self, p: f64) -> Option<usize> {
        let n = self.delays.len();
        if n == 0 {
            return None;
        }
        let rank = ((p * n as f64).ceil() as usize).clamp(1, n);
        Some(self.delays[rank - 1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_residual_is_standardised_by_the_interval_and_the_reference() {
        // 101 kN against 100 kN: half-width 2.1 kN at k = 2.1 (σ 1 kN), the reference 0.5 %
        // (0.5 kN): σ = √(1 + 0.25) kN.
        let r = residual(101e3, 98.9e3, 103.1e3, 2.1, 100e3, 0.005).unwrap();
        assert!((r.residual_rel - 0.01).abs() < 1e-12);
        assert!((r.z - 1.0 / 1.25f64.sqrt()).abs() < 1e-12, "{}", r.z);
        assert!(residual(1.0, 1.0, 1.0, 2.0, 1.0, 0.0).is_none());
        assert!(residual(1.0, 0.9, 1.1, 0.0, 1.0, 0.0).is_none());
        assert!(residual(f64::NAN, 0.9, 1.1, 2.0, 1.0, 0.0).is_none());
    }

    /// The CUSUM against a hand computation: a baseline of z ±1 alternating (mean 0, sd of 20
    /// alternating ±1 values: √(20/19)), then three passages of z = 3.
    #[test]
    fn the_cusum_sums_the_standardised_excess_over_k_and_trips_past_h() {
        let params = MonitorParams {
            baseline: 20,
            k: 0.5,
            h: 5.0,
        };
        let mut m = Monitor::new(params);
        for i in 0..20 {
            assert_eq!(m.status(), DriftStatus::Insufficient);
            let step = m.push(7, if i % 2 == 0 { 1.0 } else { -1.0 });
            assert!(step.baseline && step.cusum_high.is_none());
        }
        assert_eq!(m.status(), DriftStatus::Ok);
        let sd = (20.0f64 / 19.0).sqrt();
        let u = 3.0 / sd;
        let mut want = 0.0;
        let mut tripped = None;
        for i in 0..3 {
            let step = m.push(7, 3.0);
            want = (want + u - 0.5f64).max(0.0);
            assert!((step.cusum_high.unwrap() - want).abs() < 1e-12);
            assert_eq!(step.cusum_low, Some(0.0));
            if step.tripped {
                tripped = Some(i);
            }
        }
        // 2.424 per passage over k: past 5 at the third.
        assert_eq!(tripped, Some(2));
        assert_eq!(m.tripped_at(), Some(22));
        assert_eq!(m.status(), DriftStatus::Drifting);
        assert_eq!((m.passages(), m.baseline_passages()), (23, 20));
        // Another reference starts its own baseline; the site stays drifting.
        assert!(m.push(8, 100.0).baseline);
        assert_eq!(m.status(), DriftStatus::Drifting);
    }

    #[test]
    fn the_low_side_trips_on_a_fall() {
        let mut m = Monitor::new(MonitorParams::default());
        for i in 0..BASELINE_PASSAGES {
            m.push(1, 0.1 * (i % 5) as f64);
        }
        let mut n = 0;
        while m.status() != DriftStatus::Drifting {
            let s = m.push(1, -5.0);
            assert_eq!(s.cusum_high, Some(0.0));
            n += 1;
            assert!(n < 10);
        }
    }

    #[test]
    fn the_bias_interval_is_the_t_interval_with_the_reference_offset() {
        let r = [0.010, 0.012, 0.008, 0.011, 0.009];
        let b = bias(&r, &[0.0; 5]).unwrap();
        assert!((b.bias_rel - 0.01).abs() < 1e-15);
        // s = 0.0015811, t_{4, 0.975} = 2.776445
        let half = 2.776_445_105 * 0.001_581_138_830 / 5f64.sqrt();
        assert!((b.bias_max_rel - 0.01 - half).abs() < 1e-9, "{b:?}");
        let b = bias(&r, &[0.005; 5]).unwrap();
        let half = 2.776_445_105 * (0.001_581_138_830f64.powi(2) / 5.0 + 0.005f64.powi(2)).sqrt();
        assert!((0.01 - b.bias_min_rel - half).abs() < 1e-9, "{b:?}");
        assert!(bias(&r[..1], &[0.0]).is_none());
    }

    /// The chosen k and h meet both targets on fresh draws (docs/validation.md "Drift"): at least
    /// 500 reference passages per false alarm, and a 1 % gain change at a site calibration
    /// (σ 0.5 %, the noisier end) flagged within 10 passages on average, 95 % of the time
    /// within 15.
    #[test]
    fn the_chosen_cusum_meets_its_false_alarm_and_detection_targets() {
        let site = SimulatedSite::site_calibration(0.005);
        let fa = false_alarm_study(site, MonitorParams::default(), 2000, 500, 11);
        assert!(
            fa.alarms > 0,
            "{fa:?}: the study must be able to see alarms"
        );
        assert!(fa.passages_per_alarm() >= 500.0, "{fa:?}");
        let d = detection_study(site, MonitorParams::default(), 1.01, 2000, 50, 200, 12);
        assert_eq!(d.missed, 0);
        assert!(d.mean() <= 10.0, "mean delay {}", d.mean());
        assert!(d.quantile(0.95).unwrap() <= 15, "{:?}", d.quantile(0.95));
        // A monitor that is too eager is caught by the same study: h = 2 alarms far more often.
        let eager = MonitorParams {
            h: 2.0,
            ..MonitorParams::default()
        };
        let fa = false_alarm_study(site, eager, 200, 500, 11);
        assert!(fa.passages_per_alarm() < 100.0, "{fa:?}");
    }

    /// The study behind [`CUSUM_K`] and [`CUSUM_H`] (docs/validation.md "Drift"): for each k, the
    /// smallest h on a grid of 0.25 with at least [`STUDY_TARGET`] passages per false alarm
    /// (20,000 sites × the 500 passages after each calibration), and its detection delays of a 1 %
    /// gain change at σ 0.3, 0.4, 0.5 and 1 %; then what the baseline's 20 passages cost.
    /// `cargo test -p railwim-wim --release drift::tests::drift_study -- --ignored --nocapture`
    #[test]
    #[ignore = "the study: two minutes in release"]
    fn drift_study() {
        let site = SimulatedSite::site_calibration(0.005);
        println!(
            "| k | h | passages per false alarm | delay at σ 0.3 % (mean, 95 %) | 0.4 % | 0.5 % | 1 % |"
        );
        println!("|---|---|---|---|---|---|---|");
        let mut chosen = None;
        for k in [0.25, 0.5, 0.75, 1.0] {
            let mut h = 1.0;
            let fa = loop {
                let p = MonitorParams {
                    baseline: BASELINE_PASSAGES,
                    k,
                    h,
                };
                let fa = false_alarm_study(site, p, 20_000, 500, 1);
                if fa.passages_per_alarm() >= STUDY_TARGET {
                    break fa;
                }
                h += 0.25;
            };
            let p = MonitorParams {
                baseline: BASELINE_PASSAGES,
                k,
                h,
            };
            let mut cells = Vec::new();
            let mut delay_05 = 0.0;
            for noise in [0.003, 0.004, 0.005, 0.01] {
                let d = detection_study(
                    SimulatedSite::site_calibration(noise),
                    p,
                    1.01,
                    10_000,
                    50,
                    500,
                    2,
                );
                if noise <= 0.005 {
                    assert_eq!(d.missed, 0, "σ {noise}");
                }
                let missed = if d.missed > 0 {
                    format!(" ({} of 10,000 not within 500)", d.missed)
                } else {
                    String::new()
                };
                cells.push(format!(
                    "{:.1}, {}{missed}",
                    d.mean(),
                    d.quantile(0.95).unwrap_or(0)
                ));
                if noise == 0.005 {
                    delay_05 = d.mean();
                }
            }
            println!(
                "| {k} | {h} | {:.0} ({} alarms in {} passages) | {} |",
                fa.passages_per_alarm(),
                fa.alarms,
                fa.passages,
                cells.join(" | ")
            );
            if (k, h) == (CUSUM_K, CUSUM_H) {
                chosen = Some(delay_05);
            }
        }
        let delay = chosen.expect("the chosen k and h are on the study's grid");
        assert!(delay <= 10.0);
        // What estimating the baseline from 20 passages costs: the chosen k and h, and the
        // textbook h = 4 (k = 0.5, for m and s known), with a baseline of 20 and of 5,000.
        for (h, baseline) in [(CUSUM_H, 5000), (4.0, 20), (4.0, 5000)] {
            let p = MonitorParams {
                baseline,
                k: CUSUM_K,
                h,
            };
            let fa = false_alarm_study(site, p, 20_000, 500, 3);
            println!(
                "k {CUSUM_K}, h {h}, baseline {baseline}: {:.0} passages per false alarm ({} alarms)",
                fa.passages_per_alarm(),
                fa.alarms
            );
        }
    }
}
