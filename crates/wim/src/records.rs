//! A logger's artefacts on a simulated record (docs/signals.md "Records with a logger's
//! artefacts", docs/model.md "Field records"): what a site's logger does to the clean pair
//! signals before railwim sees them, applied in the physical order of the measuring chain.
//!
//! The gauge noise is the simulation's own (`noise_n`); after it, in this order: a constant
//! offset per pair (bridge unbalance), a linear drift per pair (temperature), mains hum, the
//! amplifier's anti-alias low-pass (a 2nd-order Butterworth), the converter's quantisation,
//! single-sample spikes (interference), dropouts (a channel holding its value), pairs wired the
//! wrong way round, and a record that starts late or ends early. One seeded stream draws them all.

use serde::{Deserialize, Serialize};

use crate::railway::Signals;
use railwim_model::InvalidInput;
use railwim_model::unevenness::UniformStream;

/// Mains frequency of the hum unless given (Hz): 50 Hz in Europe (60 Hz in the Americas).
pub const DEFAULT_HUM_HZ: f64 = 50.0;

/// Height of a spike unless given (N): interference as tall as a heavy wheel's pulse.
pub const DEFAULT_SPIKE_N: f64 = 300_000.0;

/// The random stream the artefacts are drawn from: stream `LOGGER_STREAM` of the logger's seed,
/// apart from the profiles' streams 0, 1, … and the gauge noise's (`NOISE_STREAM`, the last).
pub const LOGGER_STREAM: u64 = u64::MAX - 1;

/// The largest size of an additive artefact (N): a tenth of the ±1e8 N a record's sample may
/// hold, so that their sum still reads as a record.
pub const MAX_ARTEFACT_N: f64 = 1e7;

/// A record needs at least this many samples per pair (the readers' minimum).
pub const MIN_RECORD_SAMPLES: usize = 16;

/// One dropout: pair `pair` holds the value of its first sample for `ms` milliseconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Dropout {
    /// Index into the record's pairs as `signals.pairs` lists them (at a two-rail site that list
    /// holds both rails: the left rail's pairs, then the right rail's).
    #[cfg_attr(feature = "schema", schema(example = 2))]
    pub pair: usize,
    /// How long the channel holds (ms): round(ms · rate / 1000) samples, at least one.
    #[cfg_attr(feature = "schema", schema(example = 40.0, exclusive_minimum = 0.0))]
    pub ms: f64,
}

/// What a site's logger adds to the clean pair signals (docs/signals.md "Records with a logger's
/// artefacts"), applied in this order after the gauge noise. Every field is optional; an absent
/// one adds nothing (or takes the default written beside it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "schema", schema(example = json!({"offset_n": 8000.0, "drift_n": 5000.0, "hum_n": 1000.0, "lowpass_hz": 250.0, "quantum_n": 50.0})))]
pub struct LoggerArtefacts {
    /// Each pair's constant baseline offset, drawn uniformly in ±offset_n (N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(
        feature = "schema",
        schema(example = 8000.0, minimum = 0.0, maximum = 10000000.0)
    )]
    pub offset_n: Option<f64>,
    /// Each pair's drift: a linear ramp from 0 at the first sample to a value drawn uniformly in
    /// ±drift_n at the last (N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(
        feature = "schema",
        schema(example = 5000.0, minimum = 0.0, maximum = 10000000.0)
    )]
    pub drift_n: Option<f64>,
    /// Peak amplitude of the mains hum, a sine at `hum_hz` with a random phase per pair (N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(
        feature = "schema",
        schema(example = 1000.0, minimum = 0.0, maximum = 10000000.0)
    )]
    pub hum_n: Option<f64>,
    /// Frequency of the hum (Hz, default 50), below half the sample rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 50.0, exclusive_minimum = 0.0))]
    pub hum_hz: Option<f64>,
    /// Cut-off of the amplifier's anti-alias filter (Hz): a 2nd-order Butterworth low-pass by the
    /// bilinear transform with pre-warping, started in steady state on the first sample; below
    /// half the sample rate. Absent: no filter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 250.0, exclusive_minimum = 0.0))]
    pub lowpass_hz: Option<f64>,
    /// The converter's resolution (N): every sample rounded to a multiple of it. Absent or 0:
    /// no rounding.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(
        feature = "schema",
        schema(example = 50.0, minimum = 0.0, maximum = 10000000.0)
    )]
    pub quantum_n: Option<f64>,
    /// Single-sample spikes per pair, each ±`spike_n` (random sign) at a random sample, no two
    /// on the same sample of a pair.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 3, minimum = 0))]
    pub spikes: Option<usize>,
    /// Height of a spike (N, default 300000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(
        feature = "schema",
        schema(example = 300000.0, minimum = 0.0, maximum = 10000000.0)
    )]
    pub spike_n: Option<f64>,
    /// Channels that hold their value for a while, each at a random place.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dropouts: Option<Vec<Dropout>>,
    /// Pairs wired the wrong way round (negated): indices into `signals.pairs` as listed (at a
    /// two-rail site that list holds both rails), each at most once.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = json!([3])))]
    pub flip_pairs: Option<Vec<usize>>,
    /// The record starts this late (s): that many seconds of samples dropped at its start
    /// (rounded to samples); `t0_s` moves with it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 0.0, minimum = 0.0))]
    pub cut_start_s: Option<f64>,
    /// The record ends this early (s): that many seconds of samples dropped at its end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 0.0, minimum = 0.0))]
    pub cut_end_s: Option<f64>,
    /// Seed of the artefacts' random draws (default: the simulation's noise seed + 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(
        feature = "schema",
        schema(minimum = 0, maximum = 9007199254740991_u64)
    )]
    pub seed: Option<u64>,
}

/// A non-negative size of at most [`MAX_ARTEFACT_N`], naming `field`.
fn size_n(field: &str, value: Option<f64>) -> Result<f64, InvalidInput> {
    let Some(v) = value else {
        return Ok(0.0);
    };
    if !v.is_finite() {
        return Err(InvalidInput::new(field, "must be a finite number"));
    }
    if !(0.0..=MAX_ARTEFACT_N).contains(&v) {
        return Err(InvalidInput::new(
            field,
            format!("must be 0 to {MAX_ARTEFACT_N:e} N (got {v})"),
        ));
    }
    Ok(v)
}

/// `p` (field `field`) indexes one of the record's `pairs` pairs.
fn check_pair_index(field: &str, p: usize, pairs: usize) -> Result<(), InvalidInput> {
    if p >= pairs {
        return Err(InvalidInput::new(
            field,
            format!(
                "must index the record's pairs, 0 to {} (got {p})",
                pairs.saturating_sub(1)
            ),
        ));
    }
    Ok(())
}

/// A frequency in (0, rate/2), naming `field`.
fn below_nyquist(field: &str, hz: f64, rate_hz: f64) -> Result<f64, InvalidInput> {
    let nyquist = 0.5 * rate_hz;
    if !hz.is_finite() || hz <= 0.0 || hz >= nyquist {
        return Err(InvalidInput::new(
            field,
            format!(
                "must be a frequency above 0 and below the Nyquist frequency, half the sample rate ({nyquist} Hz; got {hz})"
            ),
        ));
    }
    Ok(hz)
}

/// A duration in seconds, finite and non-negative, naming `field`.
fn seconds(field: &str, value: Option<f64>) -> Result<f64, InvalidInput> {
    let Some(v) = value else {
        return Ok(0.0);
    };
    if !v.is_finite() || v < 0.0 {
        return Err(InvalidInput::new(
            field,
            format!("must be a finite, non-negative number of seconds (got {v})"),
        ));
    }
    Ok(v)
}

/// The artefacts checked against a record: sizes in N, frequencies, sample counts.
#[derive(Debug, Clone, PartialEq)]
struct Checked {
    offset_n: f64,
    drift_n: f64,
    hum_n: f64,
    hum_hz: f64,
    lowpass_hz: Option<f64>,
    quantum_n: f64,
    spikes: usize,
    spike_n: f64,
    /// (pair, samples held).
    dropouts: Vec<(usize, usize)>,
    flip: Vec<usize>,
    cut_start: usize,
    cut_end: usize,
}

impl LoggerArtefacts {
    /// The seed the artefacts are drawn with: `seed`, else the noise seed + 1.
    pub fn resolved_seed(&self, noise_seed: u64) -> u64 {
        self.seed.unwrap_or(noise_seed.wrapping_add(1))
    }

    /// Checks every field against `signals` (its sample rate, pairs and samples), naming the
    /// field without a prefix (`lowpass_hz`, `dropouts[1].pair`): callers nest it (`logger.…`).
    pub fn validate(&self, signals: &Signals) -> Result<(), InvalidInput> {
        self.check(signals).map(|_| ())
    }

    fn check(&self, signals: &Signals) -> Result<Checked, InvalidInput> {
        let rate = signals.sample_rate_hz;
        if !rate.is_finite() || rate <= 0.0 {
            return Err(InvalidInput::new(
                "",
                "the record has no sample rate to apply a logger to",
            ));
        }
        let pairs = signals.pairs.len();
        let n = signals
            .pairs
            .iter()
            .map(|p| p.load_n.len())
            .min()
            .unwrap_or(0);
        let hum_n = size_n("hum_n", self.hum_n)?;
        let hum_hz = below_nyquist("hum_hz", self.hum_hz.unwrap_or(DEFAULT_HUM_HZ), rate)?;
        let lowpass_hz = match self.lowpass_hz {
            None => None,
            Some(f) => Some(below_nyquist("lowpass_hz", f, rate)?),
        };
        let spikes = self.spikes.unwrap_or(0);
        if spikes > n / 2 {
            return Err(InvalidInput::new(
                "spikes",
                format!(
                    "must be at most half the samples per pair ({}; got {spikes})",
                    n / 2
                ),
            ));
        }
        let dropouts = self.checked_dropouts(pairs, n, rate)?;
        let flip = self.checked_flips(pairs)?;
        let (cut_start, cut_end) = self.checked_cuts(n, rate)?;
        Ok(Checked {
            offset_n: size_n("offset_n", self.offset_n)?,
            drift_n: size_n("drift_n", self.drift_n)?,
            hum_n,
            hum_hz,
            lowpass_hz,
            quantum_n: size_n("quantum_n", self.quantum_n)?,
            spikes,
            spike_n: size_n("spike_n", Some(self.spike_n.unwrap_or(DEFAULT_SPIKE_N)))?,
            dropouts,
            flip,
            cut_start,
            cut_end,
        })
    }

    /// The dropouts as (pair, samples held), of a record of `pairs` pairs of `n` samples at
    /// `rate`.
    fn checked_dropouts(
        &self,
        pairs: usize,
        n: usize,
        rate: f64,
    ) -> Result<Vec<(usize, usize)>, InvalidInput> {
        let mut dropouts = Vec::new();
        for (k, d) in self.dropouts.iter().flatten().enumerate() {
            check_pair_index(&format!("dropouts[{k}].pair"), d.pair, pairs)?;
            let field = format!("dropouts[{k}].ms");
            if !d.ms.is_finite() || d.ms <= 0.0 {
                return Err(InvalidInput::new(
                    field,
                    format!(
                        "must be a finite number of milliseconds above 0 (got {})",
                        d.ms
                    ),
                ));
            }
            let held = (d.ms * rate / 1000.0).round();
            if held < 1.0 || held > n as f64 {
                return Err(InvalidInput::new(
                    field,
                    format!(
                        "holds {held} samples at {rate} Hz: a dropout holds 1 to {n} samples (the record's)"
                    ),
                ));
            }
            dropouts.push((d.pair, held as usize));
        }
        Ok(dropouts)
    }

    /// The pairs wired backwards, each of the record's `pairs` and listed once.
    fn checked_flips(&self, pairs: usize) -> Result<Vec<usize>, InvalidInput> {
        let mut flip = Vec::new();
        for (k, &p) in self.flip_pairs.iter().flatten().enumerate() {
            check_pair_index(&format!("flip_pairs[{k}]"), p, pairs)?;
            if flip.contains(&p) {
                return Err(InvalidInput::new(
                    format!("flip_pairs[{k}]"),
                    format!("lists pair {p} twice: a pair is wired backwards or not"),
                ));
            }
            flip.push(p);
        }
        Ok(flip)
    }

    /// The samples cut at the start and the end of a record of `n` samples at `rate`, which
    /// must leave at least [`MIN_RECORD_SAMPLES`].
    fn checked_cuts(&self, n: usize, rate: f64) -> Result<(usize, usize), InvalidInput> {
        let cut = |field: &str, s: Option<f64>| -> Result<usize, InvalidInput> {
            let s = seconds(field, s)?;
            let samples = (s * rate).round();
            Ok(if samples > n as f64 {
                n
            } else {
                samples as usize
            })
        };
        let cut_start = cut("cut_start_s", self.cut_start_s)?;
        let cut_end = cut("cut_end_s", self.cut_end_s)?;
        let left = n.saturating_sub(cut_start).saturating_sub(cut_end);
        if left < MIN_RECORD_SAMPLES {
            let field = if self.cut_end_s.is_some() {
                "cut_end_s"
            } else {
                "cut_start_s"
            };
            return Err(InvalidInput::new(
                field,
                format!(
                    "the cuts ({cut_start} samples at the start, {cut_end} at the end) leave {left} of the record's {n} samples: a record keeps at least {MIN_RECORD_SAMPLES}"
                ),
            ));
        }
        Ok((cut_start, cut_end))
    }

    /// Applies the artefacts to `signals` in the physical order (module doc), drawn from stream
    /// [`LOGGER_STREAM`] of [`Self::resolved_seed`]. Checked first: nothing is changed on an
    /// error. Pairs longer than the shortest are cut to it.
    pub fn apply(&self, signals: &mut Signals, noise_seed: u64) -> Result<(), InvalidInput> {
        let c = self.check(signals)?;
        let rate = signals.sample_rate_hz;
        let mut rng = UniformStream::new(self.resolved_seed(noise_seed), LOGGER_STREAM);
        // A uniform in ±1, and an index in 0..n, from the one stream.
        let sym = |rng: &mut UniformStream| 2.0 * rng.next_f64() - 1.0;
        let index = |rng: &mut UniformStream, n: usize| -> usize {
            ((rng.next_f64() * n as f64) as usize).min(n.saturating_sub(1))
        };
        let n = signals
            .pairs
            .iter()
            .map(|p| p.load_n.len())
            .min()
            .unwrap_or(0);
        // Three draws per pair whatever is asked, so that one artefact's draws do not move
        // another's: the offset, the drift's end value, the hum's phase.
        let per_pair: Vec<[f64; 3]> = (0..signals.pairs.len())
            .map(|_| [sym(&mut rng), sym(&mut rng), rng.next_f64()])
            .collect();
        let last = n.saturating_sub(1).max(1) as f64;
        for (pair, draw) in signals.pairs.iter_mut().zip(&per_pair) {
            pair.load_n.truncate(n);
            let offset = c.offset_n * draw[0];
            let drift = c.drift_n * draw[1];
            let phase = std::f64::consts::TAU * draw[2];
            let w = std::f64::consts::TAU * c.hum_hz / rate;
            for (i, v) in pair.load_n.iter_mut().enumerate() {
                *v += offset + drift * (i as f64 / last) + c.hum_n * (w * i as f64 + phase).sin();
            }
            if let Some(fc) = c.lowpass_hz {
                butterworth_lowpass(&mut pair.load_n, fc, rate);
            }
            if c.quantum_n > 0.0 {
                quantise(&mut pair.load_n, c.quantum_n);
            }
        }
        // Spikes: `spikes` distinct samples per pair (Floyd's sampling), each with its sign.
        for pair in signals.pairs.iter_mut() {
            let mut at: Vec<usize> = Vec::with_capacity(c.spikes);
            for j in n - c.spikes..n {
                let t = index(&mut rng, j + 1);
                at.push(if at.contains(&t) { j } else { t });
            }
            for i in at {
                let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
                pair.load_n[i] += sign * c.spike_n;
            }
        }
        // Dropouts: samples s … s + held − 1 hold sample s's value.
        for &(p, held) in &c.dropouts {
            let start = index(&mut rng, n - held + 1);
            let load = &mut signals.pairs[p].load_n;
            let value = load[start];
            load[start..start + held].fill(value);
        }
        for &p in &c.flip {
            signals.pairs[p].load_n.iter_mut().for_each(|v| *v = -*v);
        }
        if c.cut_start > 0 || c.cut_end > 0 {
            for pair in signals.pairs.iter_mut() {
                pair.load_n.truncate(n - c.cut_end);
                pair.load_n.drain(..c.cut_start);
            }
            signals.t0_s += c.cut_start as f64 / rate;
        }
        Ok(())
    }
}

/// Rounds every sample to the nearest multiple of `quantum` (> 0).
pub fn quantise(samples: &mut [f64], quantum: f64) {
    for v in samples.iter_mut() {
        *v = (*v / quantum).round() * quantum;
    }
}

/// The coefficients (b0, b1, b2, a1, a2) of the 2nd-order Butterworth low-pass with cut-off `fc`
/// at sample rate `fs`, by the bilinear transform with the cut-off pre-warped (K = tan(π fc / fs)),
/// so that the digital filter's gain is exactly 1/√2 at fc and 1 at DC:
/// H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²).
pub fn butterworth_coefficients(fc: f64, fs: f64) -> [f64; 5] {
    let k = (std::f64::consts::PI * fc / fs).tan();
    let q = std::f64::consts::SQRT_2;
    let norm = 1.0 / (1.0 + q * k + k * k);
    let b0 = k * k * norm;
    [
        b0,
        2.0 * b0,
        b0,
        2.0 * (k * k - 1.0) * norm,
        (1.0 - q * k + k * k) * norm,
    ]
}

/// Filters `samples` in place through [`butterworth_coefficients`] (direct form II transposed),
/// started in steady state on the first sample: the state is that of a filter that has seen the
/// first sample forever, so a constant record passes unchanged and the record's start rings not.
pub fn butterworth_lowpass(samples: &mut [f64], fc: f64, fs: f64) {
    let [b0, b1, b2, a1, a2] = butterworth_coefficients(fc, fs);
    let Some(&x0) = samples.first() else {
        return;
    };
    // Steady state for x = y = x0: z2 = (b2 − a2) x0, z1 = (1 − b0) x0 (the DC gain is 1).
    let (mut z1, mut z2) = ((1.0 - b0) * x0, (b2 - a2) * x0);
    for v in samples.iter_mut() {
        let x = *v;
        let y = b0 * x + z1;
        z1 = b1 * x - a1 * y + z2;
        z2 = b2 * x - a2 * y;
        *v = y;
    }
}
