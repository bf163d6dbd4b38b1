//! Phase 1 from raw pair signals (docs/model.md §6–8, docs/signals.md): find each wheel's pulse in
//! every pair, count the axles, find the direction (which end of the site the pulses reach
//! first), fit the speed from the pulse times and the known pair positions (least squares, a
//! linear v(t) when the record determines it), the axle positions, and each wheel's reading (the
//! mean over the central half of its pulse, or its area over the time the wheel spends in the
//! gap where the logger's low-pass leaves no flat top). Pairs that are dead, noisy or saturated
//! are left out with a warning. One vehicle or a whole train, either direction. A two-rail record
//! (every pair tagged with its rail) is read on all its pairs and gives each rail's wheel
//! readings and, where both rails' pairs read, their sum (docs/signals.md "Two-rail sites").

use crate::railway::Signals;
use railwim_model::InvalidInput;
use railwim_model::rails::Rail;
use railwim_model::site::check_sample_rate;
use railwim_model::train::{Direction, MAX_TRAIN_AXLES};
use railwim_model::warning::{Warning, WarningCode};
use rayon::prelude::*;

/// The most samples per pair an uploaded record may hold: 400 s at 5 kHz.
pub const MAX_SAMPLES_PER_PAIR: usize = 2_000_000;

/// The most samples a record may hold over all its pairs: a 1.5 km train crawling over the site
/// at 5 m/s takes about 300 s, 1.5 million samples per pair at 5 kHz, 9 million on six pairs;
/// 12 million (96 MB of samples) leaves room for eight pairs. A record beyond it is not a train.
pub const MAX_RECORD_SAMPLES: usize = 12_000_000;

/// The acceleration is fitted only when the axles' crossings of the site span at least this
/// long and at least three axles (docs/signals.md "Speed"): over a shorter record a (or a single
/// vehicle's handful of axles) it is not determined and the fit is today's constant speed.
pub const MIN_ACCELERATION_SPAN_S: f64 = 2.0;

/// A fitted acceleration is kept only when it is this many standard errors from zero.
pub const ACCELERATION_SIGNIFICANCE: f64 = 3.0;

/// Beyond this |a| (m/s²) a warning says the train is not gently accelerating (service braking
/// is about 1 m/s², emergency braking up to about 1.5 m/s² on most stock).
pub const PLAUSIBLE_ACCELERATION_MPS2: f64 = 1.5;

/// The two rails' pairs of one position agree on x_m within this (m): a record's positions are
/// the site's (to the millimetre a layout is surveyed to), and a millimetre moves a pulse centre
/// by 25 µs at 40 m/s, an eighth of a sample at 5 kHz.
pub const RAIL_POSITION_TOLERANCE_M: f64 = 1e-3;

/// The most gauge pairs a record may hold on one rail (and a lumped record in all).
pub const MAX_RECORD_PAIRS: usize = 64;

/// What the signals say of a passage.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalReading {
    /// Which way the train ran: `Up` when the pulses reach the lowest-x pair first.
    pub direction: Direction,
    /// The mean of `axle_speeds_mps`: with a linear v(t), the speed at the axles' mean crossing
    /// time (m/s). Without a fitted acceleration it is the one speed of the record.
    pub speed_mps: f64,
    /// The fitted acceleration along the direction of travel (m/s²); 0 when not fitted.
    pub acceleration_mps2: f64,
    /// Per axle (running order), the speed when it crossed the site centre (m/s).
    pub axle_speeds_mps: Vec<f64>,
    /// Per axle, when it crossed the site centre, on the record's clock (`t0_s` + sample / rate).
    pub crossing_times_s: Vec<f64>,
    /// Axle positions in running order (m): 0 for the leading axle, negative behind it: minus
    /// the distance the train travelled between the leading axle's and this axle's crossing of
    /// the site.
    pub axle_positions_m: Vec<f64>,
    /// readings[axle][position]: `None` for a pair left out. A two-rail record's reading at a
    /// position is the sum of its two rails' (what a lumped site reads there), `None` where
    /// either rail's pair is left out.
    pub readings_n: Vec<Vec<Option<f64>>>,
    /// A two-rail record's readings per rail ([`Rail::index`]): [rail][axle][position], `None`
    /// for that rail's pair left out.
    pub rail_readings_n: Option<[Vec<Vec<Option<f64>>>; 2]>,
    /// The pairs used (indices into the record's pairs).
    pub pairs_used: Vec<usize>,
    /// Per-reading noise estimated from the signals' quiet parts: σ_baseline / √(samples
    /// averaged), or the spread of means over that many quiet samples where larger (noise
    /// correlated over a reading); of a two-rail record, that of the sums in `readings_n` (the
    /// two rails' in quadrature).
    pub reading_noise_n: f64,
    /// A two-rail record's per-reading noise on each rail (N).
    pub rail_reading_noise_n: Option<[f64; 2]>,
    /// How the readings were taken: from the pulses' flat tops or, where the record's low-pass
    /// left none, from their areas (docs/signals.md "Pulses", step 7).
    pub reading_mode: ReadingMode,
    pub warnings: Vec<Warning>,
}

/// Each axle's readings at the positions read (the pairs left out dropped).
fn used(readings_n: &[Vec<Option<f64>>]) -> Vec<Vec<f64>> {
    readings_n
        .iter()
        .map(|a| a.iter().flatten().copied().collect())
        .collect()
}

impl SignalReading {
    /// Each axle's readings, the pairs left out dropped (what the estimators take).
    pub fn used_readings(&self) -> Vec<Vec<f64>> {
        used(&self.readings_n)
    }

    /// A two-rail record's readings per rail, per axle, that rail's pairs left out dropped.
    pub fn used_rail_readings(&self) -> Option<[Vec<Vec<f64>>; 2]> {
        self.rail_readings_n
            .as_ref()
            .map(|rails| rails.each_ref().map(|axles| used(axles)))
    }
}

/// Where a record's pairs sit: one lumped pair per position, or each rail's pairs at the same
/// positions.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    /// The positions (m), increasing: the lumped pairs' x_m, or the left rail's.
    positions_m: Vec<f64>,
    /// A two-rail record's pairs: per record pair, its rail and its position index.
    rails: Option<Vec<(Rail, usize)>>,
}

impl Layout {
    /// Which typical height a pair is judged against: its rail's (two rails may carry unequal
    /// wheel loads), or the record's.
    fn group(&self, p: usize) -> usize {
        self.rails.as_ref().map_or(0, |r| r[p].0.index())
    }
}

/// Below this fraction of its pair's tallest pulse a run of samples is not a wheel's candidate
/// pulse (docs/signals.md "Pulses"): the lightest axles of a train (an empty wagon behind a
/// loaded locomotive, on rough track) read down to about a fifth of the tallest, and a candidate
/// is an axle only where it recurs at most pairs, so the level can sit well below them.
pub const PULSE_DETECTION_FRACTION: f64 = 0.08;

/// Nor is a run lower than this many times the pair's noise σ a candidate: Gaussian noise,
/// after the 5-sample running median, does not reach it in a day's records.
pub const PULSE_DETECTION_NOISE_FACTOR: f64 = 6.0;

/// The fastest wheel a pulse is taken for (m/s, 360 km/h): a wheel spends at least gap / this in
/// a pair's gap (2.5 ms in a 0.25 m gap); a pulse of less than half that (a gauge's effective gap
/// may be shorter than its nominal one) is not a wheel (docs/signals.md).
pub const MAX_WHEEL_SPEED_MPS: f64 = 100.0;

/// The samples of the running median that takes spikes out (docs/signals.md "Spikes"): a spike
/// of one or two samples never reaches its middle sample, a wheel's pulse (at least 12 samples
/// at 5 kHz and 100 m/s) keeps its flanks and its flat top.
pub const SPIKE_MEDIAN_SAMPLES: usize = 5;

/// The baseline of each pair is the median of its quiet samples over blocks of this length (s),
/// interpolated between the blocks' centres: a temperature drift of a few kN over a 30 to 60 s
/// train moves by a few tens of newtons in a block.
pub const BASELINE_BLOCK_S: f64 = 0.5;

/// A value held exactly for this long (s, and at least 8 samples) in a pair whose noise is at
/// least twice its quantum is a dropout: such noise leaves a value within half a quantum of the
/// last one at about one sample in seven, so 8 in a row about once in 10⁷ (docs/signals.md
/// "Dropouts").
pub const DROPOUT_MIN_S: f64 = 0.002;

/// An axle's pulse is looked for at another pair within this distance of travel (m) of where the
/// speed puts it: under half the closest axle spacing of railway stock (about 1.8 m in a bogie),
/// far above the timing error (a tenth of a sample).
pub const MATCH_TOLERANCE_M: f64 = 0.4;

/// A pulse whose width (over its pair's gap) differs by more than this fraction from the same
/// axle's median over the pairs is not the wheel's alone (a held value, an overlapping
/// disturbance) and its reading is left out.
pub const WIDTH_TOLERANCE: f64 = 0.3;

/// The readings are the flat-top means while the pulses' 10–90 % rise time is at most this
/// fraction of their half-height width, and the pulses' areas beyond it (docs/signals.md
/// "Pulses", step 7). The central half starts a quarter width after the half-height crossing,
/// 1.25 rise times at this fraction, where a 2nd-order Butterworth's overshoot leaves the
/// central half's mean about 1 % high (+0.03 % at 0.12; +0.75 % at 0.18, the 250 Hz filter at
/// 30 m/s; a one-pole's lag −0.3 % at 0.17): each reading within the per-reading error of an
/// area, up to a sample's worth of the 31 to 62 in a 0.25 m gap at 40 to 20 m/s and 5 kHz
/// (3.2 to 1.6 %, [`EDGE_SAMPLE_SD`]), which the flat top does not have. Beyond it the flat top's
/// error grows fast (+1.7 % at 0.24, −3.8 % at 0.47, 100 Hz at 40 m/s) and the area's does not.
pub const FLAT_TOP_RISE_FRACTION: f64 = 0.2;

/// The most a record's pulses' equivalent duration (√12 × the standard deviation of time under
/// them) may exceed the time the wheel spends in the gap, as a factor, for their areas to be
/// read ([`ReadingMode::Area`]): a Butterworth low-pass keeps it at 1; the margin holds the
/// gauge noise and the rail inertia's side lobes in the window (measured 0.995–1.023 through
/// 100 Hz at 40 m/s), and a one-pole filter's time constant up to 0.24 of the time in the gap
/// (√(1 + 12 × 0.24²) = 1.3: 100 Hz at 38 m/s).
pub const AREA_SPREAD_TOLERANCE: f64 = 1.3;

/// How many of its rise times beyond either flank a pulse's area is taken over: a 2nd-order
/// Butterworth's step is within 1e-3 of its level five rise times after its half-height crossing
/// (its envelope is √2 e^(−1.49 t / rise time)), and the area it leaves beyond is smaller still.
pub const AREA_TAIL_RISE_TIMES: f64 = 5.0;

/// The standard deviation (samples) of the time a sampled pulse spends above its baseline
/// against the time its wheel spends in the gap: each flank falls anywhere between two samples
/// (±½ sample, uniform), the two independently: √(2/12).
pub const EDGE_SAMPLE_SD: f64 = 0.408_248_290_463_863;

/// How a record's readings are taken (docs/signals.md "Pulses", step 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadingMode {
    /// The mean over the central half of each pulse: its flat top.
    FlatTop,
    /// Each pulse's area over the time its wheel spends in the gap (gap / speed): the record's
    /// low-pass has left no flat top, and a filter of unit DC gain keeps the area.
    Area,
}

/// One wheel's candidate pulse at a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pulse {
    /// Centre time (s from the first sample) from the interpolated half-height crossings.
    centre_s: f64,
    /// The time between the half-height crossings (s).
    width_s: f64,
    /// The pulse's own height (the median of its run) (N).
    height_n: f64,
    /// The mean over the central half of its width (the flat-top reading) (N).
    reading_n: f64,
    samples_averaged: usize,
    /// The pulse touches a value held flat (a dropout): its reading is not the wheel's.
    dropout: bool,
    /// The time its flanks take between 10 % and 90 % of the level where its central half begins
    /// (ends), the mean of both flanks ([`rise_samples`]) (s).
    rise_s: f64,
    /// The integral of the signal over [`area_window`] around it (N s).
    area_ns: f64,
    /// The samples that integral spans.
    area_samples: usize,
    /// A value held flat lies inside that window: its area is not the wheel's.
    area_dropout: bool,
    /// √12 × the standard deviation of time under the pulse over that window (s): the duration
    /// of the rectangle of the same second moment.
    spread_s: f64,
}

/// One pair's signal made readable (docs/signals.md): polarity, baseline, spikes, noise.
#[derive(Debug)]
struct PairAnalysis {
    pulses: Vec<Pulse>,
    /// The tallest pulse (the maximum of the running median, baseline removed) (N).
    height_n: f64,
    baseline_std_n: f64,
    /// The spread of means over a reading's number of quiet samples (N): [`window_mean_std`].
    reading_std_n: f64,
    /// The median of its pulses' area windows (samples), and the spread of the means over that
    /// many quiet samples (N).
    area_window_samples: usize,
    area_std_n: f64,
    saturated: bool,
    /// Its pulses point down: the pair is wired the other way round (flipped).
    inverted: bool,
    /// The values held flat (dropouts): from, to (s from the first sample).
    held_s: Vec<(f64, f64)>,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The median of a list (reordered in place), the mean of the middle two of an even count (so
/// that the median of the negated list is the negated median, exactly); 0 for an empty one.
fn median_in_place(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    let odd = v.len() % 2 == 1;
    let (below, m, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    let m = *m;
    if odd {
        return m;
    }
    let lower = below.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (lower + m)
}

/// The 5-sample running median; the two samples at each end keep their value.
fn running_median(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut out = x.to_vec();
    if n < SPIKE_MEDIAN_SAMPLES {
        return out;
    }
    for (i, w) in x.windows(SPIKE_MEDIAN_SAMPLES).enumerate() {
        let mut m = [w[0], w[1], w[2], w[3], w[4]];
        m.sort_unstable_by(f64::total_cmp);
        out[i + 2] = m[2];
    }
    out
}

/// The per-block medians of the samples `keep` admits, each placed at the median position of
/// those samples (a linear drift is then followed exactly, whichever samples a pulse took out),
/// interpolated linearly between the blocks and continued along the end segments beyond the
/// first and last; a block with too few admitted samples takes its neighbours'. `fallback`
/// where no block has any.
fn block_baseline(
    x: &[f64],
    block: usize,
    keep: impl Fn(usize) -> bool,
    fallback: &[f64],
) -> Vec<f64> {
    let n = x.len();
    let blocks = n.div_ceil(block).max(1);
    let mut scratch = Vec::with_capacity(block);
    let mut at = Vec::with_capacity(block);
    let mut known: Vec<(f64, f64)> = Vec::with_capacity(blocks);
    for b in 0..blocks {
        let (lo, hi) = (b * block, ((b + 1) * block).min(n));
        at.clear();
        at.extend((lo..hi).filter(|&i| keep(i)));
        if at.len() < 16.max((hi - lo) / 20) {
            continue;
        }
        scratch.clear();
        scratch.extend(at.iter().map(|&i| x[i]));
        let position = if at.len() % 2 == 1 {
            at[at.len() / 2] as f64
        } else {
            0.5 * (at[at.len() / 2 - 1] + at[at.len() / 2]) as f64
        };
        known.push((position, median_in_place(&mut scratch)));
    }
    if known.is_empty() {
        return fallback.to_vec();
    }
    let mut out = Vec::with_capacity(n);
    let mut k = 0;
    for i in 0..n {
        let t = i as f64;
        while k + 2 < known.len() && known[k + 1].0 <= t {
            k += 1;
        }
        let (t0, l0) = known[k];
        out.push(match known.get(k + 1) {
            Some(&(t1, l1)) if t1 > t0 => l0 + (l1 - l0) * (t - t0) / (t1 - t0),
            _ => l0,
        });
    }
    out
}

/// Marks the samples within a run above `level` and, either side, as many samples again as
/// the run is long: a pulse and its neighbourhood, which are not quiet.
fn busy_mask(m: &[f64], level: f64) -> Vec<bool> {
    let n = m.len();
    let mut busy = vec![false; n];
    let mut i = 0;
    while i < n {
        if m[i] <= level {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && m[i] > level {
            i += 1;
        }
        let len = i - start;
        let (a, b) = (start.saturating_sub(len + 2), (i + len + 2).min(n));
        busy[a..b].iter_mut().for_each(|v| *v = true);
    }
    busy
}

/// The robust spread (1.4826 × the median absolute deviation) of the means of `w` consecutive
/// samples of `c` over non-overlapping windows wholly inside its quiet stretches (`busy` false);
/// 0 with fewer than 16 such windows.
fn window_mean_std(c: &[f64], busy: &[bool], w: usize) -> f64 {
    if w == 0 {
        return 0.0;
    }
    let mut means = Vec::new();
    let mut i = 0;
    while i + w <= c.len() {
        if let Some(k) = busy[i..i + w].iter().rposition(|&b| b) {
            i += k + 1;
            continue;
        }
        means.push(c[i..i + w].iter().sum::<f64>() / w as f64);
        i += w;
    }
    if means.len() < 16 {
        return 0.0;
    }
    let centre = median_in_place(&mut means);
    let mut dev: Vec<f64> = means.iter().map(|m| (m - centre).abs()).collect();
    1.4826 * median_in_place(&mut dev)
}

/// The time (samples) a pulse's flanks take between 10 % and 90 % of the level it has where its
/// central half `a..=b` begins (leading flank) and ends (trailing flank), the mean of the two,
/// each from interpolated crossings followed outward: a top that slopes with the dynamic load
/// (16 % over the gap, the Alfa Pendular at 40 m/s) is then no slow edge.
fn rise_samples(c: &[f64], a: usize, b: usize) -> f64 {
    // Where the flank through `from` first lies at or below `level` going `back`ward or forward:
    // the interpolated crossing (samples).
    let crossing = |from: usize, level: f64, back: bool| -> f64 {
        let mut k = from;
        loop {
            let next = if back { k.checked_sub(1) } else { Some(k + 1) };
            let Some(next) = next.filter(|&i| i < c.len()) else {
                return k as f64;
            };
            if c[next] <= level {
                let frac = (c[k] - level) / (c[k] - c[next]);
                return if back {
                    k as f64 - frac
                } else {
                    k as f64 + frac
                };
            }
            k = next;
        }
    };
    let lead = crossing(a, 0.9 * c[a], true) - crossing(a, 0.1 * c[a], true);
    let trail = crossing(b, 0.1 * c[b], false) - crossing(b, 0.9 * c[b], false);
    0.5 * (lead + trail).max(0.0)
}

/// The samples (first, last) over which pulse `k`'s area is taken: its half-height width, half
/// that width again and [`AREA_TAIL_RISE_TIMES`] of its rise times (plus two samples) beyond
/// either flank, where a filter of that rise time has settled; never past the midpoint between
/// its flank and a neighbouring pulse's, nor the record's ends.
fn area_window(pulses: &[Pulse], k: usize, rate: f64, n: usize) -> (usize, usize) {
    let flanks = |p: &Pulse| {
        let (c, h) = (p.centre_s * rate, 0.5 * p.width_s * rate);
        (c - h, c + h)
    };
    let (up, down) = flanks(&pulses[k]);
    let reach =
        0.5 * pulses[k].width_s * rate + AREA_TAIL_RISE_TIMES * pulses[k].rise_s * rate + 2.0;
    let mut lo = up - reach;
    let mut hi = down + reach;
    if let Some(prev) = k.checked_sub(1).map(|i| flanks(&pulses[i])) {
        lo = lo.max(0.5 * (prev.1 + up));
    }
    if let Some(next) = pulses.get(k + 1).map(flanks) {
        hi = hi.min(0.5 * (down + next.0));
    }
    let last = n.saturating_sub(1);
    let lo = (lo.ceil().max(0.0) as usize).min(last);
    let hi = (hi.floor().max(0.0) as usize).clamp(lo, last);
    (lo, hi)
}

/// Reads one pair's raw samples (docs/signals.md): the spikes taken out by the 5-sample running
/// median, the polarity, the baseline and its drift from the quiet samples, the noise, the held
/// values (dropouts, saturation), and the candidate pulses with their flanks at half their own
/// height and their readings over the central half.
fn analyse_pair(raw: &[f64], rate: f64, gap_m: f64) -> PairAnalysis {
    let levelled = levelled(raw, rate);
    let Levelled {
        y,
        m,
        busy,
        inverted,
        height,
    } = levelled;
    let baseline_std_n = quiet_noise(&y, &busy, height);
    let sign = if inverted { -1.0 } else { 1.0 };
    let (held, saturated) = held_values(raw, sign, baseline_std_n, rate);
    let c = despiked(y, m, baseline_std_n, height);
    let detect =
        (PULSE_DETECTION_FRACTION * height).max(PULSE_DETECTION_NOISE_FACTOR * baseline_std_n);
    let min_width = 0.5 * gap_m / MAX_WHEEL_SPEED_MPS * rate;
    let mut pulses = candidate_pulses(&c, detect, min_width, &held, rate);
    pulse_areas(&mut pulses, &c, &held, rate);
    // The noise of one reading as readings are taken (a mean over a pulse's central half): the
    // spread of the means of as many consecutive quiet samples. For white noise it is
    // σ/√(samples); noise correlated over a reading, which first differences hardly see (mains
    // hum, noise shaped by the amplifier's low-pass), it counts at its real size.
    let mut window: Vec<usize> = pulses.iter().map(|p| p.samples_averaged).collect();
    window.sort_unstable();
    let reading_std_n = window
        .get(window.len() / 2)
        .map_or(0.0, |&w| window_mean_std(&c, &busy, w));
    // The same for an area reading: the means over as many quiet samples as its window spans.
    let mut window: Vec<usize> = pulses.iter().map(|p| p.area_samples).collect();
    window.sort_unstable();
    let area_window_samples = window.get(window.len() / 2).copied().unwrap_or(0);
    let area_std_n = window_mean_std(&c, &busy, area_window_samples);
    PairAnalysis {
        pulses,
        height_n: height,
        baseline_std_n,
        reading_std_n,
        area_window_samples,
        area_std_n,
        saturated,
        inverted,
        held_s: held
            .iter()
            .map(|&(a, b)| (a as f64 / rate, b as f64 / rate))
            .collect(),
    }
}

/// One pair's samples with its polarity and baseline taken out (docs/signals.md "Pulses", steps
/// 1–3).
struct Levelled {
    /// The samples, baseline removed, pulses pointing up (N).
    y: Vec<f64>,
    /// Their 5-sample running median, the same way (N).
    m: Vec<f64>,
    /// The samples within or beside a pulse ([`busy_mask`]): not quiet.
    busy: Vec<bool>,
    /// Its pulses point down: read flipped.
    inverted: bool,
    /// The tallest pulse: the maximum of `m` (N).
    height: f64,
}

/// The running median, the polarity from a rough baseline (the blocks' medians of every sample:
/// a wheel's pulses fill far less than half of any block), then the baseline from the blocks'
/// medians of the quiet samples only.
fn levelled(raw: &[f64], rate: f64) -> Levelled {
    let n = raw.len();
    let med = running_median(raw);
    let block = ((BASELINE_BLOCK_S * rate).round() as usize).max(16);
    let rough = block_baseline(&med, block, |_| true, &vec![0.0; n]);
    let (mut up, mut down) = (0.0f64, 0.0f64);
    for (m, b) in med.iter().zip(&rough) {
        up = up.max(m - b);
        down = down.max(b - m);
    }
    let inverted = down > up;
    let sign = if inverted { -1.0 } else { 1.0 };
    let m1: Vec<f64> = med
        .iter()
        .zip(&rough)
        .map(|(m, b)| sign * (m - b))
        .collect();
    let busy = busy_mask(&m1, 0.05 * up.max(down));
    drop(m1);
    let base = block_baseline(&med, block, |i| !busy[i], &rough);
    let y: Vec<f64> = raw.iter().zip(&base).map(|(v, b)| sign * (v - b)).collect();
    let m: Vec<f64> = med.iter().zip(&base).map(|(v, b)| sign * (v - b)).collect();
    let height = m.iter().copied().fold(0.0f64, f64::max);
    Levelled {
        y,
        m,
        busy,
        inverted,
        height,
    }
}

/// The noise σ from first differences of quiet samples (the rail-inertia baseline varies slowly
/// at these rates, white noise does not): robust to spikes (a median first), then the RMS of the
/// differences within six of those σ (Gaussian noise loses nothing); 0 with 10 or fewer.
fn quiet_noise(y: &[f64], busy: &[bool], height: f64) -> f64 {
    let mut diffs: Vec<f64> = (0..y.len().saturating_sub(1))
        .filter(|&j| !busy[j] && !busy[j + 1])
        .map(|j| (y[j + 1] - y[j]).abs())
        .collect();
    if diffs.len() <= 10 {
        return 0.0;
    }
    let mad = median_in_place(&mut diffs) * 1.4826;
    let clip = (6.0 * mad).max(1e-3 * height);
    let (s, c) = diffs
        .iter()
        .filter(|d| **d <= clip)
        .fold((0.0, 0usize), |(s, c), d| (s + d * d, c + 1));
    if c > 0 {
        (s / c as f64 / 2.0).sqrt()
    } else {
        0.0
    }
}

/// The values held flat (from, to: samples) and whether the extreme is (saturation). The
/// quantum is the smallest step between samples: a value held for many samples is the quantum's
/// when the noise is below it (a quiet quantised record holds its values); else it is held by
/// the logger (a dropout) or the amplifier (saturation).
fn held_values(
    raw: &[f64],
    sign: f64,
    baseline_std_n: f64,
    rate: f64,
) -> (Vec<(usize, usize)>, bool) {
    let n = raw.len();
    let quantum = raw
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min);
    let mut held: Vec<(usize, usize)> = Vec::new();
    let mut saturated = false;
    if baseline_std_n < 2.0 * quantum {
        return (held, saturated);
    }
    let held_min = ((DROPOUT_MIN_S * rate).ceil() as usize).max(8);
    let extreme = raw
        .iter()
        .map(|v| sign * v)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        while j < n && raw[j] == raw[i] {
            j += 1;
        }
        if j - i >= 4 && sign * raw[i] == extreme {
            saturated = true;
        }
        if j - i >= held_min {
            held.push((i, j));
        }
        i = j;
    }
    (held, saturated)
}

/// Spikes out: a sample further from the running median than noise explains is replaced by it.
fn despiked(y: Vec<f64>, m: Vec<f64>, baseline_std_n: f64, height: f64) -> Vec<f64> {
    let tol = (8.0 * baseline_std_n).max(0.01 * height);
    y.iter()
        .zip(&m)
        .map(|(&v, &md)| if (v - md).abs() <= tol { v } else { md })
        .collect()
}

/// The candidate pulses of a despiked, levelled pair (docs/signals.md "Pulses", step 6): runs of
/// at least 3 samples above `detect`, not cut by the record's ends, their flanks at half their
/// own height, at least `min_width` samples wide, with their flat-top readings and rise times
/// (their areas are [`pulse_areas`]').
fn candidate_pulses(
    c: &[f64],
    detect: f64,
    min_width: f64,
    held: &[(usize, usize)],
    rate: f64,
) -> Vec<Pulse> {
    let n = c.len();
    let dt = 1.0 / rate;
    let mut pulses = Vec::new();
    let mut run: Vec<f64> = Vec::new();
    let mut i = 0;
    while i < n {
        if c[i] <= detect {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && c[i] > detect {
            i += 1;
        }
        let end = i; // exclusive
        if end - start < 3 || start == 0 || end == n {
            // Too short to be a wheel, or cut by the record's ends.
            continue;
        }
        run.clear();
        run.extend_from_slice(&c[start..end]);
        let thr = 0.5 * median_in_place(&mut run);
        // The samples above half the pulse's own height: the first and last of the run's.
        let (Some(first), Some(last)) = (
            (start..end).find(|&k| c[k] > thr),
            (start..end).rev().find(|&k| c[k] > thr),
        ) else {
            continue;
        };
        // A small pulse's half height may lie below the detection level: its flanks then reach
        // outside the run, so follow them out to where they cross it.
        let (mut start, mut end) = (first, last + 1);
        while start > 0 && c[start - 1] > thr {
            start -= 1;
        }
        while end < n && c[end] > thr {
            end += 1;
        }
        if end - start < 3 || start == 0 || end == n {
            continue;
        }
        // Interpolated crossings of the threshold on both flanks: c[start − 1] ≤ thr < c[start]
        // and c[end − 1] > thr ≥ c[end], so both fractions lie in [0, 1).
        let up = (start - 1) as f64 + (thr - c[start - 1]) / (c[start] - c[start - 1]);
        let down = (end - 1) as f64 + (c[end - 1] - thr) / (c[end - 1] - c[end]);
        let width = down - up;
        if width < min_width {
            continue;
        }
        let a = ((up + 0.25 * width).ceil() as usize).clamp(start, end - 1);
        let b = ((down - 0.25 * width).floor() as usize).clamp(a, end - 1);
        let central = &c[a..=b];
        let dropout = held.iter().any(|&(h0, h1)| h0 < end + 2 && start < h1 + 2);
        let rise = rise_samples(c, a, b);
        pulses.push(Pulse {
            centre_s: 0.5 * (up + down) * dt,
            width_s: width * dt,
            height_n: 2.0 * thr,
            reading_n: central.iter().sum::<f64>() / central.len() as f64,
            samples_averaged: central.len(),
            dropout,
            rise_s: rise * dt,
            area_ns: 0.0,
            area_samples: 0,
            area_dropout: false,
            spread_s: 0.0,
        });
    }
    pulses
}

/// Each pulse's area over its window (docs/signals.md "Pulses", step 7), bounded by its
/// neighbours': a slow filter's tail holds part of the area.
fn pulse_areas(pulses: &mut [Pulse], c: &[f64], held: &[(usize, usize)], rate: f64) {
    let dt = 1.0 / rate;
    for k in 0..pulses.len() {
        let (lo, hi) = area_window(pulses, k, rate, c.len());
        let pl = &mut pulses[k];
        pl.area_ns = c[lo..=hi].iter().sum::<f64>() * dt;
        pl.area_samples = hi - lo + 1;
        pl.area_dropout = held.iter().any(|&(h0, h1)| h0 <= hi && lo < h1);
        let window = &c[lo..=hi];
        let area: f64 = window.iter().sum();
        if area > 0.0 {
            let mean = window
                .iter()
                .enumerate()
                .map(|(i, v)| i as f64 * v)
                .sum::<f64>()
                / area;
            let var = window
                .iter()
                .enumerate()
                .map(|(i, v)| (i as f64 - mean).powi(2) * v)
                .sum::<f64>()
                / area;
            pl.spread_s = (12.0 * var.max(0.0)).sqrt() * dt;
        }
    }
}

/// One used pair as the matching sees it.
struct MatchPair<'a> {
    x_m: f64,
    gap_m: f64,
    height_n: f64,
    pulses: &'a [Pulse],
}

/// Axles found by their recurrence at the pairs (docs/signals.md "Axles"): per axle, the pulse
/// index at each used pair (`None` where none was found).
struct Matching {
    axles: Vec<Vec<Option<usize>>>,
    /// Per axle, its time at x = `x_ref` on its fitted line (s), to order the axles.
    centre_s: Vec<f64>,
    /// Per axle, its line t = α + β x (s, s/m).
    lines: Vec<(f64, f64)>,
    matched: usize,
    rss: f64,
}

/// The least-squares line t = α + β x through the points; `None` without a spread in x.
fn line(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    let xm = points.iter().map(|p| p.0).sum::<f64>() / n;
    let tm = points.iter().map(|p| p.1).sum::<f64>() / n;
    let (mut sxx, mut sxt) = (0.0, 0.0);
    for &(x, t) in points {
        sxx += (x - xm) * (x - xm);
        sxt += (x - xm) * (t - tm);
    }
    (sxx > 1e-12).then(|| {
        let b = sxt / sxx;
        (tm - b * xm, b)
    })
}

/// One axle's pulses as one attempt from a seed found them.
struct Attempt {
    found: Vec<Option<usize>>,
    points: Vec<(f64, f64)>,
    /// The line t = α + β x through them, once two positions are matched.
    fit: Option<(f64, f64)>,
}

/// Looks for seed `(p0, k0)`'s axle at the other pairs, nearest first, from a prior slowness
/// (s/m) known within the factors `range` until two positions are matched, then on the line
/// through the matched pulses within [`MATCH_TOLERANCE_M`] of travel.
fn attempt(
    pairs: &[MatchPair],
    taken: &[Vec<bool>],
    (p0, k0): (usize, usize),
    sign: f64,
    prior: f64,
    range: (f64, f64),
    dt: f64,
) -> Attempt {
    let seed = pairs[p0].pulses[k0];
    let x0 = pairs[p0].x_m;
    let mut found = vec![None; pairs.len()];
    found[p0] = Some(k0);
    let mut points = vec![(x0, seed.centre_s)];
    let mut order: Vec<usize> = (0..pairs.len()).filter(|&q| q != p0).collect();
    order.sort_by(|&a, &b| {
        (pairs[a].x_m - x0)
            .abs()
            .total_cmp(&(pairs[b].x_m - x0).abs())
            .then(a.cmp(&b))
    });
    let mut fit: Option<(f64, f64)> = None;
    for q in order {
        let xq = pairs[q].x_m;
        let d = sign * (xq - x0);
        let (predicted, lo, hi) = match fit {
            Some((a, b)) => {
                let t = a + b * xq;
                let tol = MATCH_TOLERANCE_M * b.abs() + 2.0 * dt;
                (t, t - tol, t + tol)
            }
            None => {
                // d·prior·range bounds the travel time; the tolerance of travel either side.
                let tol = MATCH_TOLERANCE_M * prior + 2.0 * dt;
                let (a, b) = (d * prior * range.0, d * prior * range.1);
                (
                    seed.centre_s + d * prior,
                    seed.centre_s + a.min(b) - tol,
                    seed.centre_s + a.max(b) + tol,
                )
            }
        };
        let list = pairs[q].pulses;
        let at = list.partition_point(|p| p.centre_s < lo);
        let best = (at..list.len())
            .take_while(|&k| list[k].centre_s <= hi)
            .filter(|&k| !taken[q][k])
            .min_by(|&a, &b| {
                (list[a].centre_s - predicted)
                    .abs()
                    .total_cmp(&(list[b].centre_s - predicted).abs())
            });
        if let Some(k) = best {
            found[q] = Some(k);
            points.push((xq, list[k].centre_s));
            fit = line(&points).filter(|&(_, b)| b * sign > 0.0).or(fit);
        }
    }
    Attempt { found, points, fit }
}

/// Finds the axles for one direction (`sign` +1: toward increasing x): every candidate, tallest
/// (against its pair's height) first, seeds an axle; its pulse is looked for at the other pairs
/// ([`attempt`]) from two priors on its speed, the seed's own width (the wheel spends gap / v in
/// the gap, known within a factor of 3: a gauge's effective gap is not exactly its nominal one)
/// and the slowness of the axle already found nearest in time (within 2 s, within 25 %: a train
/// changes speed by at most 3 m/s in 2 s), the attempt that matches more pulses kept. An axle is
/// kept when it recurs at `need` pairs or more, and its pulses are then no other axle's.
fn match_axles(pairs: &[MatchPair], sign: f64, need: usize, dt: f64, x_ref: f64) -> Matching {
    let mut taken: Vec<Vec<bool>> = pairs.iter().map(|p| vec![false; p.pulses.len()]).collect();
    // A pulse in a dropout is no seed: its width is not the wheel's.
    let mut seeds: Vec<(usize, usize)> = pairs
        .iter()
        .enumerate()
        .flat_map(|(p, mp)| (0..mp.pulses.len()).map(move |k| (p, k)))
        .filter(|&(p, k)| !pairs[p].pulses[k].dropout)
        .collect();
    seeds.sort_by(|&(p, k), &(q, l)| {
        let a = pairs[p].pulses[k].height_n / pairs[p].height_n.max(f64::MIN_POSITIVE);
        let b = pairs[q].pulses[l].height_n / pairs[q].height_n.max(f64::MIN_POSITIVE);
        b.total_cmp(&a).then((p, k).cmp(&(q, l)))
    });
    let mut out = Matching {
        axles: Vec::new(),
        centre_s: Vec::new(),
        lines: Vec::new(),
        matched: 0,
        rss: 0.0,
    };
    // The axles found so far: their seed's time and their slowness.
    let mut known: Vec<(f64, f64)> = Vec::new();
    for (p0, k0) in seeds {
        if taken[p0][k0] {
            continue;
        }
        let seed = pairs[p0].pulses[k0];
        let own = seed.width_s / pairs[p0].gap_m;
        let mut best = attempt(pairs, &taken, (p0, k0), sign, own, (1.0 / 3.0, 3.0), dt);
        let near = known
            .iter()
            .filter(|k| (k.0 - seed.centre_s).abs() < 2.0)
            .min_by(|a, b| {
                (a.0 - seed.centre_s)
                    .abs()
                    .total_cmp(&(b.0 - seed.centre_s).abs())
            });
        if let Some(&(_, slowness)) = near {
            let other = attempt(pairs, &taken, (p0, k0), sign, slowness, (0.75, 1.25), dt);
            if other.points.len() > best.points.len() {
                best = other;
            }
        }
        let count = best.points.len();
        if count < need {
            continue;
        }
        let (a, b) = best
            .fit
            .unwrap_or((seed.centre_s - sign * own * pairs[p0].x_m, sign * own));
        for &(x, t) in &best.points {
            out.rss += (t - a - b * x).powi(2);
        }
        for (q, k) in best.found.iter().enumerate() {
            if let Some(k) = *k {
                taken[q][k] = true;
            }
        }
        out.matched += count;
        out.centre_s.push(a + b * x_ref);
        out.lines.push((a, b));
        known.push((seed.centre_s, b.abs()));
        out.axles.push(best.found);
    }
    // Running order: by the time each axle crosses the reference position.
    let mut idx: Vec<usize> = (0..out.axles.len()).collect();
    idx.sort_by(|&i, &j| out.centre_s[i].total_cmp(&out.centre_s[j]));
    out.axles = idx.iter().map(|&i| out.axles[i].clone()).collect();
    out.centre_s = idx.iter().map(|&i| out.centre_s[i]).collect();
    out.lines = idx.iter().map(|&i| out.lines[i]).collect();
    out
}

/// The kinematics fitted to the pulse times (docs/signals.md "Speed"): u = X(τ) + s_j along
/// the direction of travel, X(τ) = v0 τ + ½ a τ², τ = t − `t_ref_s`.
#[derive(Debug, Clone, PartialEq)]
struct Kinematics {
    t_ref_s: f64,
    v0_mps: f64,
    acceleration_mps2: f64,
    /// s_j per axle (m).
    intercepts_m: Vec<f64>,
}

/// Least squares for u_p = v0 τ_jp + ½ a τ_jp² + s_j over the axles j and, per axle, the pairs
/// whose pulse it was read at ((t, u) with u_p = ±x_p by direction), s_j eliminated per axle; a
/// only when the record determines it. Every axle has at least one pulse.
fn fit_kinematics(obs: &[Vec<(f64, f64)>]) -> Result<Kinematics, InvalidInput> {
    let axles = obs.len();
    let points: usize = obs.iter().map(Vec::len).sum();
    let total: f64 = obs.iter().flatten().map(|o| o.0).sum();
    let t_ref = total / points.max(1) as f64;
    let (mut s11, mut s12, mut s22, mut s1y, mut s2y, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut means = Vec::with_capacity(axles);
    for ob in obs {
        let k = ob.len().max(1) as f64;
        let tm = ob.iter().map(|o| o.0 - t_ref).sum::<f64>() / k;
        let t2m = ob.iter().map(|o| (o.0 - t_ref).powi(2)).sum::<f64>() / k;
        let um = ob.iter().map(|o| o.1).sum::<f64>() / k;
        for &(t, up) in ob {
            let tau = t - t_ref;
            let (a1, a2, y) = (tau - tm, tau * tau - t2m, up - um);
            s11 += a1 * a1;
            s12 += a1 * a2;
            s22 += a2 * a2;
            s1y += a1 * y;
            s2y += a2 * y;
            syy += y * y;
        }
        means.push((tm, t2m, um));
    }
    if s11 <= 0.0 || s1y <= 0.0 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "the pulse times do not advance along the site: the speed cannot be found",
        ));
    }
    let (mut v0, mut half_a) = (s1y / s11, 0.0);
    let span = means.iter().map(|m| m.0).fold(f64::NEG_INFINITY, f64::max)
        - means.iter().map(|m| m.0).fold(f64::INFINITY, f64::min);
    let dof = points as f64 - axles as f64 - 2.0;
    let det = s11 * s22 - s12 * s12;
    if axles >= 3 && span >= MIN_ACCELERATION_SPAN_S && dof > 0.0 && det > 0.0 {
        let v = (s22 * s1y - s12 * s2y) / det;
        let b = (s11 * s2y - s12 * s1y) / det;
        let rss = (syy - v * s1y - b * s2y).max(0.0);
        let se_b = (rss / dof * s11 / det).sqrt();
        if b.abs() > ACCELERATION_SIGNIFICANCE * se_b {
            (v0, half_a) = (v, b);
        }
    }
    let intercepts_m = means
        .iter()
        .map(|&(tm, t2m, um)| um - v0 * tm - half_a * t2m)
        .collect();
    Ok(Kinematics {
        t_ref_s: t_ref,
        v0_mps: v0,
        acceleration_mps2: 2.0 * half_a,
        intercepts_m,
    })
}

impl Kinematics {
    /// When axle j reaches u (s from `t_ref_s`) and its speed there: X(τ) + s_j = u.
    fn crossing(&self, j: usize, u: f64) -> Option<(f64, f64)> {
        let d = u - self.intercepts_m[j];
        if self.acceleration_mps2 == 0.0 {
            return (self.v0_mps > 0.0).then(|| (d / self.v0_mps, self.v0_mps));
        }
        let disc = self.v0_mps * self.v0_mps + 2.0 * self.acceleration_mps2 * d;
        if disc.is_nan() || disc <= 0.0 {
            return None;
        }
        let v = disc.sqrt();
        if self.v0_mps + v <= 0.0 {
            return None;
        }
        Some((2.0 * d / (self.v0_mps + v), v))
    }
}

/// Checks a record's shape: rate, 2 to 64 pairs listed by increasing x_m (a two-rail record: all
/// pairs tagged with their rail, each rail's 2 to 64 pairs by increasing x_m, both rails at the
/// same positions), their sample counts and values, and the whole record's size.
fn check_record(signals: &Signals) -> Result<(f64, Layout), InvalidInput> {
    let rate = check_sample_rate("passage.sample_rate_hz", signals.sample_rate_hz)?;
    let tagged = check_tagging(signals)?;
    let on_rail = check_pairs(signals, tagged)?;
    if !tagged {
        return Ok((
            rate,
            Layout {
                positions_m: signals.pairs.iter().map(|p| p.x_m).collect(),
                rails: None,
            },
        ));
    }
    Ok((rate, rail_layout(signals, &on_rail)?))
}

/// Whether the record's pairs are all tagged with their rail (none may be: a lumped record), and
/// that it holds 2 to 64 pairs (on each rail).
fn check_tagging(signals: &Signals) -> Result<bool, InvalidInput> {
    let tagged = signals.pairs.first().is_some_and(|p| p.rail.is_some());
    if let Some(p) = signals
        .pairs
        .iter()
        .position(|p| p.rail.is_some() != tagged)
    {
        return Err(InvalidInput::new(
            format!("passage.pairs[{p}].rail"),
            format!(
                "is {}: a record's pairs are all tagged with their rail (\"left\" or \"right\", a two-rail site) or none are (pair 0's is {})",
                if tagged { "missing" } else { "given" },
                if tagged { "given" } else { "missing" }
            ),
        ));
    }
    let max_pairs = if tagged {
        2 * MAX_RECORD_PAIRS
    } else {
        MAX_RECORD_PAIRS
    };
    if signals.pairs.len() < 2 || signals.pairs.len() > max_pairs {
        return Err(InvalidInput::new(
            "passage.pairs",
            if tagged {
                format!("must hold 2 to {MAX_RECORD_PAIRS} gauge pairs on each rail")
            } else {
                format!("must hold 2 to {MAX_RECORD_PAIRS} gauge pairs")
            },
        ));
    }
    Ok(tagged)
}

/// Checks each pair (a finite x_m, 16 to [`MAX_SAMPLES_PER_PAIR`] finite samples within ±1e8 N,
/// each rail's pairs by increasing x_m) and the record's size; each rail's pairs (index, x_m),
/// the lumped record's all on the first.
fn check_pairs(signals: &Signals, tagged: bool) -> Result<[Vec<(usize, f64)>; 2], InvalidInput> {
    let mut total = 0usize;
    // The last x_m seen on each rail (one list for a lumped record).
    let mut last: [Option<f64>; 2] = [None, None];
    let mut on_rail: [Vec<(usize, f64)>; 2] = [Vec::new(), Vec::new()];
    for (p, pair) in signals.pairs.iter().enumerate() {
        if !pair.x_m.is_finite() {
            return Err(InvalidInput::new(
                format!("passage.pairs[{p}].x_m"),
                "must be a finite number",
            ));
        }
        if pair.load_n.len() < 16 || pair.load_n.len() > MAX_SAMPLES_PER_PAIR {
            return Err(InvalidInput::new(
                format!("passage.pairs[{p}].load_n"),
                format!("must hold 16 to {MAX_SAMPLES_PER_PAIR} samples"),
            ));
        }
        total += pair.load_n.len();
        if total > MAX_RECORD_SAMPLES {
            return Err(InvalidInput::new(
                "passage.pairs",
                format!(
                    "the record holds more than {MAX_RECORD_SAMPLES} samples over its pairs: more than a 1.5 km train at 5 m/s needs (docs/signals.md \"Bounds\")"
                ),
            ));
        }
        if let Some(i) = pair
            .load_n
            .iter()
            .position(|v| !v.is_finite() || v.abs() > 1e8)
        {
            return Err(InvalidInput::new(
                format!("passage.pairs[{p}].load_n[{i}]"),
                "must be a finite number within ±1e8 N",
            ));
        }
        let g = pair.rail.map_or(0, Rail::index);
        if last[g].is_some_and(|x| pair.x_m <= x) {
            return Err(InvalidInput::new(
                format!("passage.pairs[{p}].x_m"),
                if tagged {
                    "each rail's pairs must be listed by increasing x_m (the site's order; the direction of travel is found from the pulses)"
                } else {
                    "pairs must be listed by increasing x_m (the site's order; the direction of travel is found from the pulses)"
                },
            ));
        }
        last[g] = Some(pair.x_m);
        on_rail[g].push((p, pair.x_m));
    }
    Ok(on_rail)
}

/// A two-rail record's layout: both rails' pairs as many, 2 or more, at the same positions
/// within [`RAIL_POSITION_TOLERANCE_M`].
fn rail_layout(
    signals: &Signals,
    on_rail: &[Vec<(usize, f64)>; 2],
) -> Result<Layout, InvalidInput> {
    let [left, right] = on_rail;
    if left.len() != right.len() || left.len() < 2 {
        return Err(InvalidInput::new(
            "passage.pairs",
            format!(
                "holds {} left and {} right rail pairs: a two-rail record has 2 to {MAX_RECORD_PAIRS} pairs on each rail, at the same positions",
                left.len(),
                right.len()
            ),
        ));
    }
    for (k, (&(_, xl), &(p, xr))) in left.iter().zip(right).enumerate() {
        if (xl - xr).abs() > RAIL_POSITION_TOLERANCE_M {
            return Err(InvalidInput::new(
                format!("passage.pairs[{p}].x_m"),
                format!(
                    "is {xr} m; the left rail's pair {k} is at {xl} m: both rails' pairs are at the same positions (within {RAIL_POSITION_TOLERANCE_M} m)"
                ),
            ));
        }
    }
    let mut rails = vec![(Rail::Left, 0); signals.pairs.len()];
    for (r, list) in Rail::BOTH.into_iter().zip(on_rail) {
        for (k, &(p, _)) in list.iter().enumerate() {
            rails[p] = (r, k);
        }
    }
    Ok(Layout {
        positions_m: left.iter().map(|&(_, x)| x).collect(),
        rails: Some(rails),
    })
}

/// The train's axles: pulses that recur at most of the usable pairs (`need` of them), shifted by
/// the speed; the direction is the one whose matching explains more pulses. A record with none,
/// or with more than a train has, is refused.
fn find_axles(
    mpairs: &[MatchPair],
    usable: usize,
    dt: f64,
    x_centre: f64,
) -> Result<(Direction, Matching), InvalidInput> {
    let need = usable.div_ceil(2).max(2);
    let (up, down) = rayon::join(
        || match_axles(mpairs, 1.0, need, dt, x_centre),
        || match_axles(mpairs, -1.0, need, dt, x_centre),
    );
    let (direction, matching) = if (down.matched, -down.rss) > (up.matched, -up.rss) {
        (Direction::Down, down)
    } else {
        (Direction::Up, up)
    };
    let axles = matching.axles.len();
    if axles == 0 {
        return Err(InvalidInput::new(
            "signals",
            format!(
                "no train in the record: no pulse recurs at {need} of the {usable} usable pairs as a wheel crossing the site would"
            ),
        ));
    }
    if axles > MAX_TRAIN_AXLES {
        return Err(InvalidInput::new(
            "passage.pairs",
            format!("the pairs see {axles} axles: a train has at most {MAX_TRAIN_AXLES}"),
        ));
    }
    Ok((direction, matching))
}

/// Per axle, per usable pair, the pulse it read there.
type PulseGrid = Vec<Vec<Option<Pulse>>>;

/// Which axles' pulses each usable pair read (`grid[axle][q]`), and the pairs whose pulses were
/// kept, as (index among the usable pairs, index in the record). Fewer than two, or none left on
/// one rail of a two-rail record, is refused.
fn read_grid(
    pair_ids: &[usize],
    analyses: &[PairAnalysis],
    mpairs: &[MatchPair],
    matching: &Matching,
    layout: &Layout,
    dt: f64,
    warnings: &mut Vec<Warning>,
) -> Result<(PulseGrid, Vec<(usize, usize)>), InvalidInput> {
    let mut grid: PulseGrid = vec![vec![None; pair_ids.len()]; matching.axles.len()];
    let mut used_pairs: Vec<usize> = Vec::new();
    for (q, &p) in pair_ids.iter().enumerate() {
        let read = PairRead {
            q,
            p,
            analysis: &analyses[p],
            mpairs,
            dt,
        };
        if read_pair_pulses(read, matching, &mut grid, warnings) {
            used_pairs.push(q);
        }
    }
    if used_pairs.len() < 2 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "fewer than two usable gauge pairs: speed cannot be found",
        ));
    }
    let used: Vec<(usize, usize)> = used_pairs.iter().map(|&q| (q, pair_ids[q])).collect();
    if let Some(rails) = &layout.rails
        && let Some(r) = Rail::BOTH
            .into_iter()
            .find(|r| !used.iter().any(|&(_, p)| rails[p].0 == *r))
    {
        return Err(InvalidInput::new(
            "passage.pairs",
            format!(
                "every {} rail pair was left out (see the warnings): its wheels cannot be read",
                r.as_str()
            ),
        ));
    }
    Ok((grid, used))
}

/// Reads axles, direction, speeds, positions and readings out of raw pair signals: one vehicle
/// or a whole train (up to [`MAX_TRAIN_AXLES`] axles), either direction, one lumped pair per
/// position or both rails' pairs (docs/signals.md).
pub fn read_signals(signals: &Signals) -> Result<SignalReading, InvalidInput> {
    let (rate, layout) = check_record(signals)?;
    let dt = 1.0 / rate;
    // Each pair read alone (in parallel): spikes, polarity, baseline, noise, held values,
    // candidate pulses.
    let analyses: Vec<PairAnalysis> = signals
        .pairs
        .par_iter()
        .map(|p| analyse_pair(&p.load_n, rate, p.gap_m))
        .collect();
    // A record where no pair's pulses stand out of its noise holds no train.
    let standing = analyses
        .iter()
        .filter(|a| a.height_n > 20.0 * a.baseline_std_n && !a.pulses.is_empty())
        .count();
    if standing == 0 {
        return Err(InvalidInput::new(
            "signals",
            "no train in the record: no pair shows a wheel pulse standing out of its noise",
        ));
    }
    let typical = typical_heights(&analyses, &layout)?;
    let mut warnings = Vec::new();
    let pair_ids = usable_pairs(&analyses, &layout, &typical, &mut warnings);
    if pair_ids.len() < 2 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "fewer than two usable gauge pairs: speed cannot be found",
        ));
    }
    let (x_lo, x_hi) = (
        layout.positions_m.first().copied().unwrap_or(0.0),
        layout.positions_m.last().copied().unwrap_or(0.0),
    );
    let x_centre = 0.5 * (x_lo + x_hi);
    let mpairs: Vec<MatchPair> = pair_ids
        .iter()
        .map(|&p| MatchPair {
            x_m: signals.pairs[p].x_m,
            gap_m: signals.pairs[p].gap_m,
            height_n: analyses[p].height_n,
            pulses: &analyses[p].pulses,
        })
        .collect();
    let (direction, matching) = find_axles(&mpairs, pair_ids.len(), dt, x_centre)?;
    let (mut grid, used) = read_grid(
        &pair_ids,
        &analyses,
        &mpairs,
        &matching,
        &layout,
        dt,
        &mut warnings,
    )?;
    let sign = match direction {
        Direction::Up => 1.0,
        Direction::Down => -1.0,
    };
    let motion = axle_motion(signals, &grid, &used, sign * x_centre, sign, &mut warnings)?;
    let mode = reading_mode(&grid, &used, signals, &motion);
    if mode == ReadingMode::Area {
        area_readings(signals, &mut grid, &used, &motion, &mut warnings);
        if let Some(j) = grid.iter().position(|row| row.iter().all(Option::is_none)) {
            return Err(InvalidInput::new(
                "passage.pairs",
                format!(
                    "axle {} has no reading left at any pair: the record cannot be read",
                    j + 1
                ),
            ));
        }
    }
    let noise = NoiseModel {
        mode,
        rate,
        speed_mps: motion.speed_mps,
    };
    let r = readings_and_noise(&grid, &used, &analyses, &layout, signals, noise);
    Ok(SignalReading {
        direction,
        speed_mps: motion.speed_mps,
        acceleration_mps2: motion.acceleration_mps2,
        axle_speeds_mps: motion.axle_speeds_mps,
        crossing_times_s: motion.crossing_times_s,
        axle_positions_m: motion.axle_positions_m,
        readings_n: r.readings_n,
        rail_readings_n: r.rail_readings_n,
        pairs_used: used.iter().map(|&(_, p)| p).collect(),
        reading_noise_n: r.reading_noise_n,
        rail_reading_noise_n: r.rail_reading_noise_n,
        reading_mode: mode,
        warnings: railwim_model::warning::joined(warnings),
    })
}

/// The site's typical pulse height: the median over pairs (over each rail's pairs on a two-rail
/// record, whose rails' wheel loads may differ). A pair far below it is dead.
fn typical_heights(analyses: &[PairAnalysis], layout: &Layout) -> Result<Vec<f64>, InvalidInput> {
    let groups = if layout.rails.is_some() { 2 } else { 1 };
    let typical: Vec<f64> = (0..groups)
        .map(|g| {
            let mut sorted_h: Vec<f64> = (0..analyses.len())
                .filter(|&p| layout.group(p) == g)
                .map(|p| analyses[p].height_n)
                .collect();
            sorted_h.sort_by(f64::total_cmp);
            percentile(&sorted_h, 0.5)
        })
        .collect();
    if let Some(g) = typical.iter().position(|&t| t.is_nan() || t <= 0.0) {
        return Err(InvalidInput::new(
            "passage.pairs",
            match layout.rails {
                None => "no wheel pulse found in the signals".to_string(),
                Some(_) => format!(
                    "no wheel pulse found in the {} rail's signals",
                    Rail::BOTH[g].as_str()
                ),
            },
        ));
    }
    Ok(typical)
}

/// The pairs a reading can use: not dead, saturated or noisy (each left out with a warning). A
/// pair whose pulses point down is read flipped, with a warning (one for the whole record when
/// every usable pair is inverted).
fn usable_pairs(
    analyses: &[PairAnalysis],
    layout: &Layout,
    typical: &[f64],
    warnings: &mut Vec<Warning>,
) -> Vec<usize> {
    let mut usable = vec![false; analyses.len()];
    let mut inverted = Vec::new();
    for (p, a) in analyses.iter().enumerate() {
        let typical = typical[layout.group(p)];
        let h = a.height_n;
        let left_out = |code, message: String| Warning::new(code, message).pairs([p]);
        if h < 0.2 * typical {
            warnings.push(left_out(
                WarningCode::PairDead,
                format!(
                    "left out: dead (pulse height {h:.0} N against {typical:.0} N at the others)"
                ),
            ));
        } else if a.saturated {
            warnings.push(left_out(
                WarningCode::PairSaturated,
                "left out: saturated (its maximum is held flat)".into(),
            ));
        } else if a.baseline_std_n > 0.05 * typical {
            warnings.push(left_out(
                WarningCode::PairNoisy,
                format!(
                    "left out: noisy (baseline σ {:.0} N is over 5 % of the pulse height)",
                    a.baseline_std_n
                ),
            ));
        } else {
            usable[p] = true;
            if a.inverted {
                inverted.push(p);
            }
        }
    }
    let n_usable = usable.iter().filter(|u| **u).count();
    if !inverted.is_empty() && inverted.len() == n_usable && n_usable > 1 {
        warnings.push(Warning::new(
            WarningCode::RecordInverted,
            "the whole record is negative (every pair's pulses point down: the logger's sign is reversed): read flipped",
        ));
    } else if !inverted.is_empty() {
        warnings.push(
            Warning::new(
                WarningCode::PairInverted,
                "wired the other way round (its pulses point down): read flipped",
            )
            .pairs(inverted.iter().copied()),
        );
    }
    (0..analyses.len()).filter(|&p| usable[p]).collect()
}

/// One usable pair as the axles' matching sees it: its index among the usable pairs (`q`) and in
/// the record (`p`).
#[derive(Clone, Copy)]
struct PairRead<'a> {
    q: usize,
    p: usize,
    analysis: &'a PairAnalysis,
    mpairs: &'a [MatchPair<'a>],
    dt: f64,
}

/// Which axles' pulses one pair read, into `grid[axle][q]`: a pulse in a dropout, of another width
/// than the axle's at the other pairs, or out of running order is left out, and a pair that
/// matches under half the axles is left out whole (false), each with a warning.
fn read_pair_pulses(
    read: PairRead<'_>,
    matching: &Matching,
    grid: &mut [Vec<Option<Pulse>>],
    warnings: &mut Vec<Warning>,
) -> bool {
    let axles = matching.axles.len();
    let found: Vec<Option<usize>> = matching.axles.iter().map(|a| a[read.q]).collect();
    let seen = found.iter().flatten().count();
    if 2 * seen < axles {
        warnings.push(
                Warning::new(
                    WarningCode::PairUnmatched,
                    format!("left out: its pulses match only {seen} of the {axles} axles the other pairs see"),
                )
                .pairs([read.p]),
            );
        return false;
    }
    let left_out = sort_pair_pulses(read, matching, &found, grid);
    warn_left_out(read, &left_out, warnings);
    warn_stray_pulses(read, &found, warnings);
    true
}

/// The axles whose pulse at one pair was left out, by why.
#[derive(Default)]
struct LeftOut {
    missing: Vec<usize>,
    held: Vec<usize>,
    wide: Vec<usize>,
    order: Vec<usize>,
}

/// Puts each axle's pulse `found` at the pair into `grid[axle][q]`, or says why it is left out:
/// none where the axle's line puts it (inside a held value: a dropout), a pulse in a dropout, one
/// of another width over its gap than the axle's median over the pairs, one out of running order.
fn sort_pair_pulses(
    read: PairRead<'_>,
    matching: &Matching,
    found: &[Option<usize>],
    grid: &mut [Vec<Option<Pulse>>],
) -> LeftOut {
    let PairRead {
        q,
        analysis,
        mpairs,
        dt,
        ..
    } = read;
    let mut out = LeftOut::default();
    let mut last_t = f64::NEG_INFINITY;
    for (j, f) in found.iter().enumerate() {
        let Some(k) = *f else {
            // Where the axle's line puts its pulse: inside a held value, a dropout.
            let (a, b) = matching.lines[j];
            let t = a + b * mpairs[q].x_m;
            let half = 0.5 * b.abs() * mpairs[q].gap_m + 2.0 * dt;
            if analysis
                .held_s
                .iter()
                .any(|&(h0, h1)| h0 - half < t && t < h1 + half)
            {
                out.held.push(j);
            } else {
                out.missing.push(j);
            }
            continue;
        };
        let pulse = analysis.pulses[k];
        let mut widths: Vec<f64> = matching.axles[j]
            .iter()
            .enumerate()
            .filter_map(|(r, k)| k.map(|k| mpairs[r].pulses[k].width_s / mpairs[r].gap_m))
            .collect();
        let typical_w = median_in_place(&mut widths);
        let w = pulse.width_s / mpairs[q].gap_m;
        if pulse.dropout {
            out.held.push(j);
        } else if (w - typical_w).abs() > WIDTH_TOLERANCE * typical_w {
            out.wide.push(j);
        } else if pulse.centre_s <= last_t {
            out.order.push(j);
        } else {
            last_t = pulse.centre_s;
            grid[j][q] = Some(pulse);
        }
    }
    out
}

/// One warning per kind of pulse left out at the pair, listing the axles.
fn warn_left_out(read: PairRead<'_>, left_out: &LeftOut, warnings: &mut Vec<Warning>) {
    let at_pair = |code, message: String, axles: &[usize]| {
        Warning::new(code, message)
            .pairs([read.p])
            .axles(axles.iter().copied())
    };
    if !left_out.missing.is_empty() {
        warnings.push(at_pair(
            WarningCode::PulseMissing,
            "no pulse for these axles: those readings left out".into(),
            &left_out.missing,
        ));
    }
    if !left_out.held.is_empty() {
        warnings.push(at_pair(
                WarningCode::PulseInDropout,
                format!(
                    "the pulses of these axles fall in a dropout (the signal held flat, up to {:.0} ms): those readings left out",
                    1e3 * read.analysis
                        .held_s
                        .iter()
                        .map(|h| h.1 - h.0)
                        .fold(0.0, f64::max)
                ),
                &left_out.held,
            ));
    }
    if !left_out.wide.is_empty() {
        warnings.push(at_pair(
                WarningCode::PulseWidth,
                "the pulses of these axles are not as wide as at the other pairs: those readings left out".into(),
                &left_out.wide,
            ));
    }
    if !left_out.order.is_empty() {
        warnings.push(at_pair(
            WarningCode::PulseOrder,
            "the pulses of these axles are out of running order: those readings left out".into(),
            &left_out.order,
        ));
    }
}

/// A warning for the pair's candidates over 20 % of its height that no axle took.
fn warn_stray_pulses(read: PairRead<'_>, found: &[Option<usize>], warnings: &mut Vec<Warning>) {
    let taken: Vec<usize> = found.iter().flatten().copied().collect();
    let stray = read
        .analysis
        .pulses
        .iter()
        .enumerate()
        .filter(|(k, pl)| {
            !taken.contains(k) && !pl.dropout && pl.height_n > 0.2 * read.analysis.height_n
        })
        .count();
    if stray > 0 {
        warnings.push(
            Warning::new(
                WarningCode::StrayPulses,
                format!("{stray} pulse(s) recur at no other pair (not an axle): ignored"),
            )
            .pairs([read.p]),
        );
    }
}

/// What the used pulses say of the axles' motion: each axle's speed and crossing time from the
/// kinematic fit, the mean speed, and the axle positions (a warning when the fitted acceleration
/// is beyond a train's).
struct AxleMotion {
    speed_mps: f64,
    acceleration_mps2: f64,
    axle_speeds_mps: Vec<f64>,
    crossing_times_s: Vec<f64>,
    axle_positions_m: Vec<f64>,
}

fn axle_motion(
    signals: &Signals,
    grid: &[Vec<Option<Pulse>>],
    used: &[(usize, usize)],
    u_centre: f64,
    sign: f64,
    warnings: &mut Vec<Warning>,
) -> Result<AxleMotion, InvalidInput> {
    let axles = grid.len();
    let obs: Vec<Vec<(f64, f64)>> = grid
        .iter()
        .map(|row| {
            used.iter()
                .filter_map(|&(q, p)| row[q].map(|pl| (pl.centre_s, sign * signals.pairs[p].x_m)))
                .collect()
        })
        .collect();
    if let Some(j) = obs.iter().position(Vec::is_empty) {
        return Err(InvalidInput::new(
            "passage.pairs",
            format!(
                "axle {} has no reading left at any pair: the record cannot be read",
                j + 1
            ),
        ));
    }
    let kin = fit_kinematics(&obs)?;
    let mut axle_speeds_mps = Vec::with_capacity(axles);
    let mut crossing_times_s = Vec::with_capacity(axles);
    for j in 0..axles {
        let Some((tau, v)) = kin.crossing(j, u_centre) else {
            return Err(InvalidInput::new(
                "passage.pairs",
                format!(
                    "the fitted speed ({:.2} m/s, {:.3} m/s²) does not carry axle {j} over the site: the pulse times are not a train's",
                    kin.v0_mps, kin.acceleration_mps2
                ),
            ));
        };
        axle_speeds_mps.push(v);
        crossing_times_s.push(signals.t0_s + kin.t_ref_s + tau);
    }
    // Without an acceleration every axle has the one speed: that speed itself, not a mean of
    // copies that could round an ulp away from it.
    let speed_mps = if kin.acceleration_mps2 == 0.0 {
        kin.v0_mps
    } else {
        axle_speeds_mps.iter().sum::<f64>() / axles as f64
    };
    if kin.acceleration_mps2.abs() > PLAUSIBLE_ACCELERATION_MPS2 {
        warnings.push(Warning::new(
            WarningCode::ImplausibleAcceleration,
            format!(
                "the fitted acceleration {:.2} m/s² is beyond {PLAUSIBLE_ACCELERATION_MPS2} m/s²: not a gently accelerating train; the speeds and positions may be off",
                kin.acceleration_mps2
            ),
        ));
    }
    let s0 = kin.intercepts_m[0];
    let axle_positions_m = kin.intercepts_m.iter().map(|s| s - s0).collect();
    Ok(AxleMotion {
        speed_mps,
        acceleration_mps2: kin.acceleration_mps2,
        axle_speeds_mps,
        crossing_times_s,
        axle_positions_m,
    })
}

/// How a record's readings are taken (docs/signals.md "Pulses", step 7): from the flat tops
/// unless the median of the read pulses' rise time over their width exceeds
/// [`FLAT_TOP_RISE_FRACTION`] (one logger filters every pair alike).
///
/// The areas are read only where the pulses are rectangles of the time in the gap as a low-pass
/// leaves them: a Butterworth filter (of any order from 2) has a maximally flat gain, so its
/// impulse response has no variance and the filtered pulse keeps the second moment of the
/// wheel's rectangle, gap / v long (a one-pole adds its time constant in quadrature). A pulse
/// whose equivalent duration ([`Pulse::spread_s`]) exceeds gap / v by more than
/// [`AREA_SPREAD_TOLERANCE`] is another shape (or its gauge's effective gap is not the
/// nominal one), and area / (gap / v) would not be its load: its flat top is kept.
fn reading_mode(
    grid: &[Vec<Option<Pulse>>],
    used: &[(usize, usize)],
    signals: &Signals,
    motion: &AxleMotion,
) -> ReadingMode {
    let mut ratios: Vec<f64> = grid
        .iter()
        .flatten()
        .flatten()
        .filter(|pl| pl.width_s > 0.0)
        .map(|pl| pl.rise_s / pl.width_s)
        .collect();
    if ratios.is_empty() || median_in_place(&mut ratios) <= FLAT_TOP_RISE_FRACTION {
        return ReadingMode::FlatTop;
    }
    let mut spreads: Vec<f64> = Vec::new();
    for (j, row) in grid.iter().enumerate() {
        for &(q, p) in used {
            let in_gap = signals.pairs[p].gap_m / motion.axle_speeds_mps[j];
            if let Some(pl) = row[q]
                && in_gap > 0.0
            {
                spreads.push(pl.spread_s / in_gap);
            }
        }
    }
    if spreads.is_empty() || median_in_place(&mut spreads) > AREA_SPREAD_TOLERANCE {
        ReadingMode::FlatTop
    } else {
        ReadingMode::Area
    }
}

/// Replaces each read pulse's reading by its area over the time its wheel spends in the gap,
/// gap / v at the pulse's time on the fitted v(t); a pulse whose area window touches a held
/// value is left out with a warning (its area is not the wheel's).
fn area_readings(
    signals: &Signals,
    grid: &mut [Vec<Option<Pulse>>],
    used: &[(usize, usize)],
    motion: &AxleMotion,
    warnings: &mut Vec<Warning>,
) {
    for &(q, p) in used {
        let gap = signals.pairs[p].gap_m;
        let mut held = Vec::new();
        for (j, row) in grid.iter_mut().enumerate() {
            let Some(pl) = row[q].as_mut() else {
                continue;
            };
            let t = signals.t0_s + pl.centre_s - motion.crossing_times_s[j];
            let v = motion.axle_speeds_mps[j] + motion.acceleration_mps2 * t;
            if pl.area_dropout || v.is_nan() || v <= 0.0 || gap.is_nan() || gap <= 0.0 {
                held.push(j);
                row[q] = None;
                continue;
            }
            pl.reading_n = pl.area_ns * v / gap;
        }
        if !held.is_empty() {
            warnings.push(
                Warning::new(
                    WarningCode::PulseInDropout,
                    "the area windows of these axles' pulses touch a dropout (the signal held flat): those readings left out",
                )
                .pairs([p])
                .axles(held),
            );
        }
    }
}

/// What the per-reading noise depends on beyond the pairs' own: how readings are taken, the
/// sample rate and the record's speed.
#[derive(Debug, Clone, Copy)]
struct NoiseModel {
    mode: ReadingMode,
    rate: f64,
    speed_mps: f64,
}

/// One used pair's variance of a reading (N²) and, of an area reading, the variance of its edge
/// sampling, which is common to an axle's readings at every pair (N²).
fn pair_reading_variance(
    grid: &[Vec<Option<Pulse>>],
    q: usize,
    analysis: &PairAnalysis,
    gap_m: f64,
    noise: NoiseModel,
) -> (f64, f64) {
    let read: Vec<Pulse> = grid.iter().filter_map(|row| row[q]).collect();
    match noise.mode {
        ReadingMode::FlatTop => {
            let sum: usize = read.iter().map(|pl| pl.samples_averaged).sum();
            let avg = sum as f64 / read.len().max(1) as f64;
            let white = analysis.baseline_std_n.powi(2) / avg.max(1.0);
            (white.max(analysis.reading_std_n.powi(2)), 0.0)
        }
        ReadingMode::Area => {
            // reading = (window / in-gap samples) × the mean over the window.
            let in_gap = (gap_m / noise.speed_mps * noise.rate).max(1.0);
            let window = (analysis.area_window_samples as f64).max(1.0);
            let scale = window / in_gap;
            let white = analysis.baseline_std_n.powi(2) / window * scale * scale;
            let windowed = (analysis.area_std_n * scale).powi(2);
            let mean_square =
                read.iter().map(|pl| pl.reading_n.powi(2)).sum::<f64>() / read.len().max(1) as f64;
            let edge = mean_square * (EDGE_SAMPLE_SD / in_gap).powi(2);
            (white.max(windowed), edge)
        }
    }
}

/// Each axle's readings per pair (`None`: not read there), per rail on a two-rail record, and
/// the per-reading gauge noise (N), per rail too.
struct Readings {
    readings_n: Vec<Vec<Option<f64>>>,
    rail_readings_n: Option<[Vec<Vec<Option<f64>>>; 2]>,
    reading_noise_n: f64,
    rail_reading_noise_n: Option<[f64; 2]>,
}

/// Each axle's readings at the used pairs (per rail on a two-rail record, the axle's being the sum
/// of its wheels'), and the per-reading gauge noise from the used pairs' baselines.
fn readings_and_noise(
    grid: &[Vec<Option<Pulse>>],
    used: &[(usize, usize)],
    analyses: &[PairAnalysis],
    layout: &Layout,
    signals: &Signals,
    noise: NoiseModel,
) -> Readings {
    let n_pairs = signals.pairs.len();
    let axles = grid.len();
    let mut pair_readings: Vec<Vec<Option<f64>>> = vec![vec![None; n_pairs]; axles];
    for (j, row) in grid.iter().enumerate() {
        for &(q, p) in used {
            pair_readings[j][p] = row[q].map(|pl| pl.reading_n);
        }
    }
    // Per-reading noise from the baseline of the used pairs (of each rail's).
    // An area reading's edge sampling is the same at every pair when the pairs lie whole
    // samples of travel apart (0.6 m at 30 or 40 m/s and 5 kHz): an axle's mean over its n
    // readings keeps it whole, so it counts n times in σ_m² (whose n-th part an axle takes).
    let mut count = [0usize; 2];
    for &(_, p) in used {
        count[layout.group(p)] += 1;
    }
    let mut var = [0.0; 2];
    let mut edge_var = [0.0; 2];
    for &(q, p) in used {
        let g = layout.group(p);
        let (own, edge) =
            pair_reading_variance(grid, q, &analyses[p], signals.pairs[p].gap_m, noise);
        var[g] += own + edge * count[g] as f64;
        edge_var[g] += edge * count[g] as f64;
    }
    let (readings_n, rail_readings_n, reading_noise_n, rail_reading_noise_n) = match &layout.rails {
        None => (
            pair_readings,
            None,
            (var[0] / used.len() as f64).sqrt(),
            None,
        ),
        Some(rails) => {
            let np = layout.positions_m.len();
            let mut per_rail = [vec![vec![None; np]; axles], vec![vec![None; np]; axles]];
            for (j, row) in pair_readings.iter().enumerate() {
                for (p, &v) in row.iter().enumerate() {
                    let (r, k) = rails[p];
                    per_rail[r.index()][j][k] = v;
                }
            }
            let sums = (0..axles)
                .map(|j| {
                    (0..np)
                        .map(|k| Some(per_rail[0][j][k]? + per_rail[1][j][k]?))
                        .collect()
                })
                .collect();
            // Every rail has a used pair (checked above).
            let noise = [0, 1].map(|g| (var[g] / count[g].max(1) as f64).sqrt());
            // The two rails' gauges are independent, but a wheelset's two wheels cross a
            // position together: their area readings' edge sampling is the same, and adds
            // linearly in the sum.
            let edge = [0, 1].map(|g| (edge_var[g] / count[g].max(1) as f64).sqrt());
            let sum_noise = if edge == [0.0, 0.0] {
                noise[0].hypot(noise[1])
            } else {
                let own = [0, 1].map(|g| noise[g].powi(2) - edge[g].powi(2));
                (own[0] + own[1] + (edge[0] + edge[1]).powi(2))
                    .max(0.0)
                    .sqrt()
            };
            (sums, Some(per_rail), sum_noise, Some(noise))
        }
    };
    Readings {
        readings_n,
        rail_readings_n,
        reading_noise_n,
        rail_reading_noise_n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::railway::PairSignal;

    /// A deterministic standard normal stream (Box–Muller on a 64-bit LCG).
    struct Noise(u64);
    impl Noise {
        fn uniform(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let (a, b) = (self.uniform(), self.uniform());
            (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
        }
    }

    /// Step pulses of the given axles (positions ≤ 0, loads) at v over six pairs 0.6 m apart,
    /// 5 kHz, with `noise` N of Gaussian noise.
    fn record(axles: &[(f64, f64)], v: f64, noise: f64) -> Signals {
        let rate = 5000.0;
        let xs: Vec<f64> = (0..6).map(|p| 25.3 + 0.6 * p as f64).collect();
        let last = axles.iter().map(|a| a.0).fold(0.0, f64::min);
        let (t0, t1) = ((25.0 - 1.0) / v, (xs[5] + 1.2 - last) / v);
        let n = ((t1 - t0) * rate) as usize;
        let mut rng = Noise(7);
        let pairs = xs
            .iter()
            .map(|&x| PairSignal {
                x_m: x,
                gap_m: 0.25,
                load_n: (0..n)
                    .map(|i| {
                        let t = t0 + i as f64 / rate;
                        let load: f64 = axles
                            .iter()
                            .filter(|(s, _)| (x - (v * t + s)).abs() < 0.125)
                            .map(|a| a.1)
                            .sum();
                        load + noise * rng.normal()
                    })
                    .collect(),
                rail: None,
            })
            .collect();
        Signals {
            sample_rate_hz: rate,
            t0_s: t0,
            pairs,
        }
    }

    const BOGIES: [(f64, f64); 4] = [
        (0.0, 120_000.0),
        (-2.5, 118_000.0),
        (-12.0, 30_000.0),
        (-14.5, 28_000.0),
    ];

    #[test]
    fn the_running_median_takes_out_one_and_two_sample_spikes_and_keeps_a_pulse() {
        let mut x = vec![0.0; 40];
        x[5] = 1e5;
        x[12] = -1e5;
        x[13] = -1e5;
        x[20..23].iter_mut().for_each(|v| *v = 7.0);
        let m = running_median(&x);
        assert_eq!(m[5], 0.0);
        assert_eq!(m[12], 0.0);
        assert_eq!(m[13], 0.0);
        assert_eq!(&m[19..24], &[0.0, 7.0, 7.0, 7.0, 0.0]);
    }

    #[test]
    fn the_baseline_follows_a_drift_under_pulses() {
        // A ramp from −1 kN to +1 kN over 4 s at 5 kHz (15 kN over a 30 s train, three times a
        // logger's drift) with a 100 kN pulse in every 100 samples of 1000.
        let n = 20_000;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let ramp = -1000.0 + 2000.0 * i as f64 / n as f64;
                ramp + if i % 1000 < 100 { 100_000.0 } else { 0.0 }
            })
            .collect();
        let quiet = |i: usize| i % 1000 >= 120 && i % 1000 < 980;
        let b = block_baseline(&x, 2500, quiet, &vec![0.0; n]);
        for i in (1250..n - 1250).step_by(97) {
            let ramp = -1000.0 + 2000.0 * i as f64 / n as f64;
            assert!((b[i] - ramp).abs() < 10.0, "{i}: {} vs {ramp}", b[i]);
        }
    }

    #[test]
    fn a_spike_on_a_pulse_top_is_not_in_its_reading_and_a_negated_pair_is_flipped() {
        let s = record(&BOGIES, 25.0, 200.0);
        let clean = analyse_pair(&s.pairs[2].load_n, 5000.0, 0.25);
        assert_eq!(clean.pulses.len(), 4);
        assert!(!clean.inverted);
        let mut spiked = s.pairs[2].load_n.clone();
        let k = (clean.pulses[0].centre_s * 5000.0) as usize;
        spiked[k] = 400_000.0;
        spiked[k + 1] = -400_000.0;
        spiked[k + 200] = 300_000.0;
        let a = analyse_pair(&spiked, 5000.0, 0.25);
        assert_eq!(a.pulses.len(), 4);
        for (p, q) in a.pulses.iter().zip(&clean.pulses) {
            assert!((p.reading_n - q.reading_n).abs() < 50.0, "{p:?} vs {q:?}");
            assert!((p.centre_s - q.centre_s).abs() < 1e-5);
        }
        let negated: Vec<f64> = s.pairs[2].load_n.iter().map(|v| -v).collect();
        let n = analyse_pair(&negated, 5000.0, 0.25);
        assert!(n.inverted);
        assert_eq!(n.pulses, clean.pulses);
    }

    #[test]
    fn a_held_value_is_a_dropout_only_where_the_noise_is_above_the_quantum() {
        let s = record(&BOGIES, 25.0, 200.0);
        let mut x = s.pairs[1].load_n.clone();
        let clean = analyse_pair(&x, 5000.0, 0.25);
        let k = (clean.pulses[1].centre_s * 5000.0) as usize;
        let held = x[k];
        x[k..k + 250].iter_mut().for_each(|v| *v = held);
        let a = analyse_pair(&x, 5000.0, 0.25);
        assert_eq!(a.held_s.len(), 1);
        assert!((a.held_s[0].1 - a.held_s[0].0 - 0.05).abs() < 1e-9);
        assert!(!a.saturated);
        // A noise-free record quantised to 50 N holds its values between the pulses and on
        // their tops: the quantum explains it.
        let q = record(&BOGIES, 25.0, 0.0);
        let x: Vec<f64> = q.pairs[1]
            .load_n
            .iter()
            .map(|v| (v / 50.0).round() * 50.0)
            .collect();
        let a = analyse_pair(&x, 5000.0, 0.25);
        assert!(a.held_s.is_empty() && !a.saturated);
        assert_eq!(a.pulses.len(), 4);
    }

    #[test]
    fn axles_are_found_by_recurrence_and_a_missed_pulse_is_left_out() {
        let mut s = record(&BOGIES, 25.0, 300.0);
        // Axle 2's pulse at pair 4 flattened to the noise.
        let full = read_signals(&s).unwrap();
        assert_eq!(full.axle_positions_m.len(), 4);
        assert!(full.warnings.is_empty(), "{:?}", full.warnings);
        let t = full.crossing_times_s[2] - s.t0_s + 0.9 / full.speed_mps;
        let k = (t * 5000.0) as usize;
        let mut rng = Noise(3);
        s.pairs[4].load_n[k - 40..k + 40]
            .iter_mut()
            .for_each(|v| *v = 300.0 * rng.normal());
        let r = read_signals(&s).unwrap();
        assert_eq!(r.axle_positions_m.len(), 4);
        assert_eq!(r.readings_n[2][4], None);
        assert!(
            r.warnings
                .iter()
                .any(|w| w.code == WarningCode::PulseMissing && w.pairs == [4] && w.axles == [2]),
            "{:?}",
            r.warnings
        );
        for (g, w) in r.axle_positions_m.iter().zip(BOGIES.iter().map(|a| a.0)) {
            assert!((g - w).abs() < 0.01, "{g} vs {w}");
        }
        // Light axles (a quarter of the tallest) are read right.
        for (j, row) in r.readings_n.iter().enumerate() {
            for v in row.iter().flatten() {
                assert!((v - BOGIES[j].1).abs() < 300.0, "{v} vs {}", BOGIES[j].1);
            }
        }
    }

    #[test]
    fn a_down_train_is_matched_the_other_way() {
        let mut s = record(&BOGIES, 25.0, 100.0);
        s.pairs.reverse();
        let xs: Vec<f64> = s.pairs.iter().map(|p| p.x_m).collect();
        for (p, x) in s.pairs.iter_mut().zip(xs.iter().rev()) {
            p.x_m = *x;
        }
        let r = read_signals(&s).unwrap();
        assert_eq!(r.direction, Direction::Down);
        assert_eq!(r.axle_positions_m.len(), 4);
        assert!((r.speed_mps - 25.0).abs() < 0.01);
    }

    #[test]
    fn the_fit_with_a_reading_left_out_is_the_complete_fit_on_exact_times() {
        // Exact times of a constant speed: dropping one pulse changes nothing.
        let u: Vec<f64> = (0..6).map(|p| 25.3 + 0.6 * p as f64).collect();
        let obs: Vec<Vec<(f64, f64)>> = [0.0, -2.5, -12.0]
            .iter()
            .map(|s| u.iter().map(|&x| ((x - s) / 20.0, x)).collect())
            .collect();
        let full = fit_kinematics(&obs).unwrap();
        let mut partial = obs.clone();
        partial[1].remove(3);
        let p = fit_kinematics(&partial).unwrap();
        assert!((p.v0_mps - 20.0).abs() < 1e-9 && (full.v0_mps - 20.0).abs() < 1e-9);
        // The intercepts are on each fit's own clock (t_ref, the mean pulse time): compare the
        // positions they give.
        for (a, b) in p.intercepts_m.iter().zip(&full.intercepts_m) {
            let (a, b) = (a - p.intercepts_m[0], b - full.intercepts_m[0]);
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }

    /// The readings of `vehicle` at `v` through a `fc` Hz low-pass against the simulation's:
    /// per axle (the mean of its readings) the relative difference from the model's reading (what
    /// the calibration reads) and from the static load.
    fn low_passed(
        vehicle: &str,
        v: f64,
        fc: Option<f64>,
        noise: f64,
    ) -> (ReadingMode, Vec<(f64, f64)>, f64) {
        use crate::records::LoggerArtefacts;
        use crate::simulation::{SimulationSpec, simulate};
        use railwim_model::site::SiteInput;
        use railwim_model::track::TrackInput;
        use railwim_model::unevenness::ProfileInput;
        use railwim_model::vehicle::Vehicle;
        let spec = SimulationSpec {
            flats: Vec::new(),
            engine: Default::default(),
            vehicle: Vehicle::preset(vehicle).expect("preset"),
            axle_loads_n: None,
            wheel_loads_n: None,
            speed_mps: v,
            profile: ProfileInput::Synthetic {
                track_class: 6,
                seed: 3,
            },
            site: SiteInput::default(),
            track: TrackInput::default(),
            sample_rate_hz: 5000.0,
            noise_n: noise,
            noise_seed: 11,
        };
        let mut p = simulate(&spec).expect("simulates");
        if let Some(fc) = fc {
            let l: LoggerArtefacts =
                serde_json::from_value(serde_json::json!({"lowpass_hz": fc})).expect("logger");
            p = p.with_logger(&l, 11).expect("applies");
        }
        let r = read_signals(&p.signals).expect("reads");
        let out = r
            .used_readings()
            .iter()
            .zip(&p.pair_readings_n)
            .zip(&p.static_axle_loads_n)
            .map(|((got, model), q)| {
                let g = got.iter().sum::<f64>() / got.len() as f64;
                let m = model.iter().sum::<f64>() / model.len() as f64;
                (g / m - 1.0, g / q - 1.0)
            })
            .collect();
        (r.reading_mode, out, r.reading_noise_n)
    }

    #[test]
    fn a_slow_low_pass_is_read_from_the_areas_within_the_edge_sampling() {
        // 40 m/s: 31.25 samples in the 0.25 m gap at 5 kHz. A sampled pulse spends a whole
        // number of samples above its baseline, within one of that: its area's error.
        let in_gap = 0.25 / 40.0 * 5000.0;
        for vehicle in ["alfa-pendular", "freight-wagon"] {
            let (mode, b, sigma) = low_passed(vehicle, 40.0, Some(100.0), 0.0);
            assert_eq!(mode, ReadingMode::Area, "{vehicle}");
            for (j, (m, _)) in b.iter().enumerate() {
                assert!(m.abs() < 1.0 / in_gap, "{vehicle} axle {j}: {m}");
            }
            // Their mean is the area's against the model's reading at the centre (the
            // calibration's): the edge sampling of different axles averages out.
            let mean = b.iter().map(|x| x.0).sum::<f64>() / b.len() as f64;
            assert!(mean.abs() < 5e-3, "{vehicle}: {mean}");
            // σ_m counts the edge sampling: the noise-free record's is the edges' alone.
            assert!(sigma > 1000.0, "{vehicle}: σ_m {sigma}");
        }
        // A fast filter, or none, leaves the flat tops, read as before.
        for fc in [None, Some(1000.0), Some(500.0)] {
            let (mode, b, _) = low_passed("alfa-pendular", 40.0, fc, 0.0);
            assert_eq!(mode, ReadingMode::FlatTop, "{fc:?}");
            assert!(b.iter().all(|x| x.0.abs() < 2e-3), "{fc:?}: {b:?}");
        }
        // The 250 Hz filter leaves a top flat enough at 30 m/s (its central half +0.72 %, under
        // the area's edge sampling, docs/validation.md), not at 40 m/s.
        assert_eq!(
            low_passed("alfa-pendular", 30.0, Some(250.0), 0.0).0,
            ReadingMode::FlatTop
        );
        assert_eq!(
            low_passed("alfa-pendular", 40.0, Some(250.0), 0.0).0,
            ReadingMode::Area
        );
    }

    #[test]
    fn noise_alone_is_no_train() {
        let s = record(&[], 25.0, 300.0);
        let e = read_signals(&s).unwrap_err();
        assert_eq!(e.field, "signals");
        assert!(e.message.starts_with("no train"), "{e:?}");
    }
}
