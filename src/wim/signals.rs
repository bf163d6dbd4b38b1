//! Phase 1 from raw pair signals (docs/model.md §6–7.1): find each wheel's pulse in every pair, count
//! the axles, estimate the speed from the pulse times and the known pair positions (least
//! squares), the axle spacings, and each wheel's reading (the mean over the central half of its
//! pulse). Pairs that are dead, noisy or saturated are left out with a warning.

use super::simulation::Signals;
use crate::model::InvalidInput;
use crate::model::site::check_sample_rate;

/// The most samples per pair an uploaded record may hold.
pub const MAX_SAMPLES_PER_PAIR: usize = 2_000_000;

/// What the signals say of a passage.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalReading {
    pub speed_mps: f64,
    /// Axle positions from the leading axle (m), from the pulse times.
    pub axle_positions_m: Vec<f64>,
    /// readings[axle][pair]: `None` for a pair left out.
    pub readings_n: Vec<Vec<Option<f64>>>,
    /// The pairs used.
    pub pairs_used: Vec<usize>,
    /// Per-reading noise estimated from the signals' quiet parts: σ_baseline / √(samples averaged).
    pub reading_noise_n: f64,
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pulse {
    /// Centre time (s from the first sample) from the interpolated half-height crossings.
    centre_s: f64,
    reading_n: f64,
    samples_averaged: usize,
}

#[derive(Debug)]
struct PairAnalysis {
    pulses: Vec<Pulse>,
    baseline_std_n: f64,
    saturated: bool,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Finds the pulses of one pair: runs above half the pulse height, split where the signal dips.
fn analyse_pair(load: &[f64], dt: f64, height: f64) -> PairAnalysis {
    let thr = 0.5 * height;
    let mut pulses = Vec::new();
    let mut i = 0;
    let n = load.len();
    while i < n {
        if load[i] <= thr {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && load[i] > thr {
            i += 1;
        }
        let end = i; // exclusive
        if end - start < 3 || start == 0 || end == n {
            // Too short to be a wheel, or cut by the record's ends.
            continue;
        }
        // Interpolated crossings of the threshold on both flanks.
        let up = (start - 1) as f64 + (thr - load[start - 1]) / (load[start] - load[start - 1]);
        let down = (end - 1) as f64 + (load[end - 1] - thr) / (load[end - 1] - load[end]);
        let width = down - up;
        let (a, b) = (
            (up + 0.25 * width).ceil() as usize,
            (down - 0.25 * width).floor() as usize,
        );
        let (a, b) = (a.min(end - 1), b.max(a.min(end - 1)));
        let central = &load[a..=b];
        pulses.push(Pulse {
            centre_s: 0.5 * (up + down) * dt,
            reading_n: central.iter().sum::<f64>() / central.len() as f64,
            samples_averaged: central.len(),
        });
    }
    // Noise from first differences of quiet samples (all within ±3 samples far below the pulse
    // height): the rail-inertia baseline varies slowly at these rates, white noise does not.
    let quiet = |j: usize| {
        let (a, b) = (j.saturating_sub(3), (j + 4).min(n));
        load[a..b].iter().all(|v| v.abs() < 0.2 * height)
    };
    let (mut sum, mut count) = (0.0, 0usize);
    for j in 0..n.saturating_sub(1) {
        if quiet(j) && quiet(j + 1) {
            sum += (load[j + 1] - load[j]).powi(2);
            count += 1;
        }
    }
    let baseline_std_n = if count > 10 {
        (sum / count as f64 / 2.0).sqrt()
    } else {
        0.0
    };
    // Saturation: the record's maximum held for several consecutive samples, exactly.
    let max = load.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut run = 0;
    let mut saturated = false;
    for &v in load {
        if v == max {
            run += 1;
            if run >= 4 {
                saturated = true;
            }
        } else {
            run = 0;
        }
    }
    PairAnalysis {
        pulses,
        baseline_std_n,
        saturated,
    }
}

/// Reads axles, speed and readings out of raw pair signals.
pub fn read_signals(signals: &Signals) -> Result<SignalReading, InvalidInput> {
    let rate = check_sample_rate("passage.sample_rate_hz", signals.sample_rate_hz)?;
    let dt = 1.0 / rate;
    if signals.pairs.len() < 2 || signals.pairs.len() > 64 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "must hold 2 to 64 gauge pairs",
        ));
    }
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
        if p > 0 && pair.x_m <= signals.pairs[p - 1].x_m {
            return Err(InvalidInput::new(
                format!("passage.pairs[{p}].x_m"),
                "pairs must be listed in the direction of travel (increasing x_m)",
            ));
        }
    }
    // Pulse height per pair: the maximum of the 5-sample running median (a single spike cannot
    // set it, however short the pulses are against the record). The site's typical height is
    // the median over pairs; a pair far below it is dead.
    let heights: Vec<f64> = signals
        .pairs
        .iter()
        .map(|p| {
            p.load_n
                .windows(5)
                .map(|w| {
                    let mut m = [w[0], w[1], w[2], w[3], w[4]];
                    m.sort_by(f64::total_cmp);
                    m[2]
                })
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let mut sorted_h = heights.clone();
    sorted_h.sort_by(f64::total_cmp);
    let typical = percentile(&sorted_h, 0.5);
    if typical <= 0.0 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "no wheel pulse found in the signals",
        ));
    }
    let mut warnings = Vec::new();
    let mut analyses: Vec<Option<PairAnalysis>> = Vec::new();
    for (p, &h) in heights.iter().enumerate() {
        if h < 0.2 * typical {
            warnings.push(format!("pair {p} left out: dead (pulse height {h:.0} N against {typical:.0} N at the others)"));
            analyses.push(None);
            continue;
        }
        let a = analyse_pair(&signals.pairs[p].load_n, dt, h);
        if a.saturated {
            warnings.push(format!(
                "pair {p} left out: saturated (its maximum is held flat)"
            ));
            analyses.push(None);
        } else if a.baseline_std_n > 0.05 * typical {
            warnings.push(format!(
                "pair {p} left out: noisy (baseline σ {:.0} N is over 5 % of the pulse height)",
                a.baseline_std_n
            ));
            analyses.push(None);
        } else {
            analyses.push(Some(a));
        }
    }
    // The axle count is the pulse count most pairs agree on.
    let mut counts: Vec<usize> = analyses.iter().flatten().map(|a| a.pulses.len()).collect();
    counts.sort_unstable();
    let axles = counts
        .iter()
        .copied()
        .max_by_key(|c| (counts.iter().filter(|x| *x == c).count(), *c))
        .unwrap_or(0);
    if axles == 0 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "no wheel pulse found in the signals",
        ));
    }
    for (p, a) in analyses.iter_mut().enumerate() {
        if let Some(x) = a
            && x.pulses.len() != axles
        {
            warnings.push(format!(
                "pair {p} left out: {} pulses where the other pairs see {axles}",
                x.pulses.len()
            ));
            *a = None;
        }
    }
    let used: Vec<usize> = (0..analyses.len())
        .filter(|&p| analyses[p].is_some())
        .collect();
    if used.len() < 2 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "fewer than two usable gauge pairs: speed cannot be found",
        ));
    }
    // Least squares for x_p = v t_jp + s_j: one speed, one intercept per axle.
    let xs: Vec<f64> = used.iter().map(|&p| signals.pairs[p].x_m).collect();
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for j in 0..axles {
        let ts: Vec<f64> = used
            .iter()
            .map(|&p| analyses[p].as_ref().map_or(0.0, |a| a.pulses[j].centre_s))
            .collect();
        let tm = ts.iter().sum::<f64>() / ts.len() as f64;
        let xm = xs.iter().sum::<f64>() / xs.len() as f64;
        for (t, x) in ts.iter().zip(&xs) {
            sxy += (t - tm) * (x - xm);
            sxx += (t - tm) * (t - tm);
        }
    }
    if sxx <= 0.0 || sxy <= 0.0 {
        return Err(InvalidInput::new(
            "passage.pairs",
            "the pulse times do not advance along the site: the speed cannot be found",
        ));
    }
    let speed = sxy / sxx;
    let intercepts: Vec<f64> = (0..axles)
        .map(|j| {
            let n = used.len() as f64;
            let tm = used
                .iter()
                .map(|&p| analyses[p].as_ref().map_or(0.0, |a| a.pulses[j].centre_s))
                .sum::<f64>()
                / n;
            xs.iter().sum::<f64>() / n - speed * tm
        })
        .collect();
    let axle_positions_m = intercepts.iter().map(|s| s - intercepts[0]).collect();
    let readings_n = (0..axles)
        .map(|j| {
            analyses
                .iter()
                .map(|a| a.as_ref().map(|a| a.pulses[j].reading_n))
                .collect()
        })
        .collect();
    // Per-reading noise from the baseline of the used pairs.
    let (mut var, mut m) = (0.0, 0usize);
    for a in analyses.iter().flatten() {
        let avg = a.pulses.iter().map(|p| p.samples_averaged).sum::<usize>() as f64
            / a.pulses.len() as f64;
        var += a.baseline_std_n.powi(2) / avg.max(1.0);
        m += 1;
    }
    Ok(SignalReading {
        speed_mps: speed,
        axle_positions_m,
        readings_n,
        pairs_used: used,
        reading_noise_n: (var / m.max(1) as f64).sqrt(),
        warnings,
    })
}
