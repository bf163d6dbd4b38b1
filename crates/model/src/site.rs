//! The measuring site: gauge pairs, their signals and the wheels' readings (docs/model.md §6, paper
//! §2, Eq. 1, 5, 6).
//!
//! Six gauge pairs, one in each crib of seven sleepers; the two shear sections of a pair lie g
//! apart inside the crib. In the continuous model the support between the sections is added back
//! (Eq. 6), so a pair's signal is V(x_a) − V(x_b) + ∫q dx = the load between the sections − the
//! rail inertia over the gap. A wheel's reading at a pair is that signal at the instant the wheel
//! stands at the pair's centre.

use num_complex::Complex64 as C;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::interaction::PassageSetup;
use super::track::XiField;
use super::unevenness::UniformStream;
use super::{InvalidInput, require_finite, require_non_negative, require_positive};

/// The site layout (docs/interface.md "Site"; defaults as shown there).
// Read through `SiteInputFields`: `pairs` omitted beside `cribs` is the number of cribs, and a
// `cribs` list that is the consecutive layout 0, 1, …, pairs − 1 is dropped, so a consecutive
// site serialises as it always did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields, from = "SiteInputFields")]
pub struct SiteInput {
    /// Position of the site's first sleeper along the line (m).
    #[cfg_attr(feature = "schema", schema(example = 25.0))]
    pub start_m: f64,
    #[cfg_attr(feature = "schema", schema(example = 0.6))]
    pub sleeper_spacing_m: f64,
    /// Number of gauge pairs, one per crib [default: the number of `cribs` if given, else 6].
    #[cfg_attr(feature = "schema", schema(example = 6))]
    pub pairs: u32,
    /// Distance between the two shear sections of a pair (m), inside the crib.
    #[cfg_attr(feature = "schema", schema(example = 0.25))]
    pub gap_m: f64,
    /// Which rails carry gauge pairs: `lumped` (default: one reading per pair, both rails
    /// together, docs/model.md §6) or `both` (a pair on each rail at every position: wheel loads,
    /// docs/model.md §9).
    #[serde(skip_serializing_if = "Rails::is_lumped")]
    pub rails: Rails,
    /// The cribs that carry a gauge pair, counted from the site's first sleeper (crib c lies
    /// between sleepers c and c + 1, its centre (c + ½) d from `start_m`), strictly increasing,
    /// each below 200; absent: the `pairs` consecutive cribs 0, 1, …
    /// (docs/model.md §6 "Spread layouts").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = json!([0, 1, 2, 20, 21, 22])))]
    pub cribs: Option<Vec<u32>>,
}

/// The fields of a [`SiteInput`] as read, before `pairs` is filled in from `cribs`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SiteInputFields {
    pub start_m: f64,
    pub sleeper_spacing_m: f64,
    /// Omitted: `None`; given, a number (`null` is refused, as the schema says).
    #[serde(deserialize_with = "given_u32")]
    pub pairs: Option<u32>,
    pub gap_m: f64,
    pub rails: Rails,
    pub cribs: Option<Vec<u32>>,
}

fn given_u32<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<u32>, D::Error> {
    <u32 as Deserialize>::deserialize(d).map(Some)
}

impl Default for SiteInputFields {
    fn default() -> Self {
        let d = SiteInput::default();
        Self {
            start_m: d.start_m,
            sleeper_spacing_m: d.sleeper_spacing_m,
            pairs: None,
            gap_m: d.gap_m,
            rails: d.rails,
            cribs: None,
        }
    }
}

impl From<SiteInputFields> for SiteInput {
    fn from(f: SiteInputFields) -> Self {
        // A list too long for u32 is refused by `Site::from_input` as too long (u32::MAX pairs).
        let from_cribs = f
            .cribs
            .as_ref()
            .map(|c| u32::try_from(c.len()).unwrap_or(u32::MAX));
        let pairs = f.pairs.or(from_cribs).unwrap_or(SiteInput::default().pairs);
        Self {
            start_m: f.start_m,
            sleeper_spacing_m: f.sleeper_spacing_m,
            pairs,
            gap_m: f.gap_m,
            rails: f.rails,
            cribs: f.cribs,
        }
        .normalised()
    }
}

/// The farthest crib a site may carry a pair in, counted from its first sleeper: 200 cribs, 120 m
/// at 0.6 m sleeper spacing, 1 km at the largest spacing (docs/model.md §6 "Spread layouts").
pub const MAX_SITE_CRIBS: u32 = 200;
/// The most gauge pairs of a site (per rail at a two-rail site).
pub const MAX_SITE_PAIRS: u32 = 64;

impl Default for SiteInput {
    fn default() -> Self {
        Self {
            start_m: 25.0,
            sleeper_spacing_m: 0.6,
            pairs: 6,
            gap_m: 0.25,
            rails: Rails::Lumped,
            cribs: None,
        }
    }
}

impl SiteInput {
    /// The same layout with `cribs` dropped where it is the consecutive default 0, 1, …,
    /// pairs − 1 (one layout, one form).
    pub fn normalised(mut self) -> Self {
        if let Some(c) = &self.cribs
            && !c.is_empty()
            && u32::try_from(c.len()) == Ok(self.pairs)
            && c.iter().enumerate().all(|(i, &k)| k as usize == i)
        {
            self.cribs = None;
        }
        self
    }

    /// A layout with pairs in `cribs` (counted from the first sleeper), the rest of `self`
    /// unchanged.
    pub fn with_cribs(&self, cribs: Vec<u32>) -> Self {
        Self {
            pairs: u32::try_from(cribs.len()).unwrap_or(u32::MAX),
            cribs: Some(cribs),
            ..self.clone()
        }
        .normalised()
    }
}

/// How a site reads the two rails (docs/model.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", value(rename_all = "lowercase"))]
pub enum Rails {
    /// One gauge pair per position reading both rails together: axle loads only.
    #[default]
    Lumped,
    /// A gauge pair on each rail at every position: wheel loads and side-to-side differences.
    Both,
}

impl Rails {
    pub fn is_lumped(&self) -> bool {
        *self == Self::Lumped
    }

    /// The name as JSON spells it: serde's.
    pub fn as_str(self) -> &'static str {
        crate::variant::variant_name(&self)
    }
}

/// A validated site: the pair centres (crib centres) and the gap.
#[derive(Debug, Clone, PartialEq)]
pub struct Site {
    pub pair_x_m: Vec<f64>,
    pub gap_m: f64,
    pub start_m: f64,
    pub end_m: f64,
    pub rails: Rails,
}

impl Site {
    pub fn from_input(s: &SiteInput) -> Result<Self, InvalidInput> {
        let start = require_finite("site.start_m", s.start_m)?;
        if start.abs() > 1e6 {
            return Err(InvalidInput::new("site.start_m", "must be within ±1e6 m"));
        }
        let d = require_positive("site.sleeper_spacing_m", s.sleeper_spacing_m)?;
        if d > 5.0 {
            return Err(InvalidInput::new(
                "site.sleeper_spacing_m",
                "must be at most 5 m",
            ));
        }
        // A list of cribs is judged first: pairs left out beside it is its length.
        let cribs = Self::cribs(s)?;
        let g = require_positive("site.gap_m", s.gap_m)?;
        if g >= d {
            return Err(InvalidInput::new(
                "site.gap_m",
                "must be smaller than the sleeper spacing: both sections lie inside one crib",
            ));
        }
        // Crib c's centre is (c + ½) d from the first sleeper: 0.3, 0.9, … (docs/model.md §6).
        let pair_x_m = cribs
            .iter()
            .map(|&c| start + (f64::from(c) + 0.5) * d)
            .collect();
        let last = cribs.last().copied().unwrap_or(0);
        Ok(Self {
            pair_x_m,
            gap_m: g,
            start_m: start,
            end_m: start + f64::from(last + 1) * d,
            rails: s.rails,
        })
    }

    /// The cribs of a layout, checked: the given list (strictly increasing, below
    /// [`MAX_SITE_CRIBS`], as many as `pairs`) or the consecutive 0, 1, …, pairs − 1.
    fn cribs(s: &SiteInput) -> Result<Vec<u32>, InvalidInput> {
        let Some(cribs) = &s.cribs else {
            if s.pairs == 0 || s.pairs > MAX_SITE_PAIRS {
                return Err(InvalidInput::new(
                    "site.pairs",
                    format!("must be 1 to {MAX_SITE_PAIRS}"),
                ));
            }
            return Ok((0..s.pairs).collect());
        };
        if cribs.is_empty() || cribs.len() > MAX_SITE_PAIRS as usize {
            return Err(InvalidInput::new(
                "site.cribs",
                format!("must list 1 to {MAX_SITE_PAIRS} cribs"),
            ));
        }
        if cribs.len() != s.pairs as usize {
            return Err(InvalidInput::new(
                "site.cribs",
                format!(
                    "lists {} cribs but pairs is {}: give one gauge pair per listed crib (or leave pairs out)",
                    cribs.len(),
                    s.pairs
                ),
            ));
        }
        for (i, &c) in cribs.iter().enumerate() {
            if c >= MAX_SITE_CRIBS {
                return Err(InvalidInput::new(
                    format!("site.cribs[{i}]"),
                    format!(
                        "is crib {c}: a site spans at most {MAX_SITE_CRIBS} cribs from its first sleeper (cribs 0 to {})",
                        MAX_SITE_CRIBS - 1
                    ),
                ));
            }
            if i > 0 && c <= cribs[i - 1] {
                return Err(InvalidInput::new(
                    format!("site.cribs[{i}]"),
                    format!(
                        "is crib {c} after crib {}: cribs must be strictly increasing (one pair per crib, in the site's order)",
                        cribs[i - 1]
                    ),
                ));
            }
        }
        Ok(cribs.clone())
    }

    pub fn pairs(&self) -> usize {
        self.pair_x_m.len()
    }

    /// The site in the mirrored frame x' = −x, where a train running down runs up (docs/model.md
    /// §8): pair q of the mirror is pair `pairs() − 1 − q` of the site.
    pub fn mirrored(&self) -> Self {
        Self {
            pair_x_m: self.pair_x_m.iter().rev().map(|x| -x).collect(),
            gap_m: self.gap_m,
            start_m: -self.end_m,
            end_m: -self.start_m,
            rails: self.rails,
        }
    }
}

/// The readings of every wheel at every pair, as a linear function of the profile's complex
/// amplitudes: reading[j][p] = static[j][p] + Re Σₙ cₙ R_n[j][p]. Built once per passage set-up;
/// evaluating it for a profile costs one complex multiply–add per harmonic and reading.
#[derive(Debug, Clone)]
pub struct ReadingModel {
    pub axles: usize,
    pub pairs: usize,
    /// static[j * pairs + p] (N).
    pub static_part: Vec<f64>,
    /// per harmonic, [j * pairs + p] (N per m of unevenness amplitude).
    pub per_harmonic: Vec<Vec<C>>,
}

impl ReadingModel {
    pub fn new(setup: &PassageSetup, site: &Site) -> Self {
        let na = setup.axles();
        let np = site.pairs();
        let s = &setup.axle_x_m;
        let half_gap = 0.5 * site.gap_m;
        // When wheel j stands at a pair's centre, wheel l is s_l − s_j from it: inside the gap
        // only if that is less than half the gap (l = j always).
        let in_gap = |j: usize, l: usize| (s[l] - s[j]).abs() < half_gap;
        let mut static_part = vec![0.0; na * np];
        // Only the pairs the set-up kept (all of them for one vehicle; within the reach for a
        // train solved in windows): the rail inertia of farther loads is neglected.
        let pairs = &setup.pairs;
        for j in 0..na {
            let mut v = 0.0;
            let base = pairs.first(j);
            for (i, l) in pairs.range(j).enumerate() {
                if in_gap(j, l) {
                    v += setup.static_loads_n[l];
                }
                v -= setup.static_loads_n[l] * setup.static_gap_inertia_at_offsets[base + i].re;
            }
            for p in 0..np {
                static_part[j * np + p] = v;
            }
        }
        let per_harmonic = setup
            .harmonics
            .iter()
            .map(|h| {
                let mut r = vec![C::new(0.0, 0.0); na * np];
                for j in 0..na {
                    // Σ_l P̂_l [l in gap] − Σ_l P̂_l I(s_j − s_l; Ω): the same at every pair but for
                    // the phase e^{iΩ t_jp} = e^{i k (x_p − s_j)}.
                    let mut amp = C::new(0.0, 0.0);
                    let base = pairs.first(j);
                    for (i, l) in pairs.range(j).enumerate() {
                        if in_gap(j, l) {
                            amp += h.force[l];
                        }
                        amp -= h.force[l] * h.gap_inertia_at_offsets[base + i];
                    }
                    for (p, &xp) in site.pair_x_m.iter().enumerate() {
                        r[j * np + p] = amp * C::from_polar(1.0, h.wavenumber * (xp - s[j]));
                    }
                }
                r
            })
            .collect();
        Self {
            axles: na,
            pairs: np,
            static_part,
            per_harmonic,
        }
    }

    /// reading[j][p] for a profile's complex amplitudes.
    pub fn readings(&self, phasors: &[C]) -> Vec<Vec<f64>> {
        let mut flat: Vec<f64> = self.static_part.clone();
        for (r, c) in self.per_harmonic.iter().zip(phasors) {
            for (out, v) in flat.iter_mut().zip(r) {
                *out += (c * v).re;
            }
        }
        flat.chunks(self.pairs).map(|c| c.to_vec()).collect()
    }

    /// P_dyn of each wheelset: the mean of its readings over the pairs (docs/model.md §6).
    pub fn p_dyn(&self, phasors: &[C]) -> Vec<f64> {
        self.readings(phasors)
            .iter()
            .map(|r| r.iter().sum::<f64>() / r.len() as f64)
            .collect()
    }
}

/// Beyond this distance from a load its rail-inertia contribution to a pair is below 1.3e-6 N
/// per N of load harmonic at 40 m/s (1e-5 at 100 m/s) on the default track; the signal synthesis
/// neglects it (measured, docs/numerics.md).
pub const INERTIA_REACH_M: f64 = 15.0;

/// The logger sample rates accepted, synthetic or measured (Hz): below 100 Hz a 0.25 m gap at
/// 40 m/s holds less than one sample; above 100 kHz a record is mostly memory.
pub const MIN_SAMPLE_RATE_HZ: f64 = 100.0;
pub const MAX_SAMPLE_RATE_HZ: f64 = 100_000.0;

/// The one check of a sample rate, naming `field`.
pub fn check_sample_rate(field: &str, rate_hz: f64) -> Result<f64, InvalidInput> {
    let r = require_positive(field, rate_hz)?;
    if !(MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&r) {
        return Err(InvalidInput::new(
            field,
            format!("must be {MIN_SAMPLE_RATE_HZ} to {MAX_SAMPLE_RATE_HZ} Hz (got {r})"),
        ));
    }
    Ok(r)
}

/// The stream of a record's gauge noise: stream [`NOISE_STREAM`] of the noise seed, apart from the
/// profiles' streams 0, 1, … of a seed.
pub const NOISE_STREAM: u64 = u64::MAX;

/// The gauge-noise deviates of a record with `seed` ([`UniformStream::next_normal`], one per
/// sample, pair after pair).
pub fn noise_stream(seed: u64) -> UniformStream {
    UniformStream::new(seed, NOISE_STREAM)
}

/// The longest quiet margin a synthetic record may have at either end (m).
pub const MAX_RECORD_MARGIN_M: f64 = 1000.0;

/// Options of a synthetic pair-signal record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalOptions {
    pub sample_rate_hz: f64,
    /// Standard deviation of Gaussian noise added to every sample (N).
    pub noise_n: f64,
    pub noise_seed: u64,
    /// Travel (m) the record runs at least before the leading wheel reaches the first pair's
    /// gap and after the last wheel has left the last pair's: the record's quiet margin at each
    /// end. Beyond 1 m it is added in whole samples ([`pair_signals`]).
    pub margin_m: f64,
}

impl SignalOptions {
    pub fn validate(&self) -> Result<(), InvalidInput> {
        check_sample_rate("sample_rate_hz", self.sample_rate_hz)?;
        let n = require_non_negative("noise_n", self.noise_n)?;
        if n > 1e6 {
            return Err(InvalidInput::new("noise_n", "must be at most 1e6 N"));
        }
        let m = require_non_negative("margin_m", self.margin_m)?;
        if m > MAX_RECORD_MARGIN_M {
            return Err(InvalidInput::new(
                "margin_m",
                format!("must be at most {MAX_RECORD_MARGIN_M} m"),
            ));
        }
        Ok(())
    }
}

/// A record of every pair's signal over a passage.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSignals {
    pub sample_rate_hz: f64,
    /// Time of the first sample; t = 0 is when the leading axle is at x = 0.
    pub t0_s: f64,
    /// load[p][i] (N).
    pub load_n: Vec<Vec<f64>>,
}

/// The most samples per pair a synthetic record may hold: 750,000 covers 150 s at 5 kHz, a
/// 1.45 km train at 10 m/s (36 km/h) with the record's 21 m quiet margins, the 1.3 km train of 120 two-axle wagons down to
/// 9 m/s, a 4-axle coach at 1 m/s; six pairs of it are about 4.5 million samples, a simulation's
/// JSON of about 90 MB (docs/numerics.md "Trains").
pub const MAX_SAMPLES_PER_PAIR: usize = 750_000;

/// The most samples a synthetic record may hold over all its pairs: six pairs' worth of
/// [`MAX_SAMPLES_PER_PAIR`], so that a site of many pairs cannot turn a small request into
/// gigabytes.
pub const MAX_SAMPLES_PER_RECORD: usize = 6 * MAX_SAMPLES_PER_PAIR;

/// Synthesises the pair signals of a passage (docs/model.md §6): each sample is the load of the wheels
/// inside the pair's gap minus the rail inertia over the gap, plus optional Gaussian noise. The
/// record runs from at least `margin_m` of travel before the leading wheel reaches the first
/// pair's gap until at least `margin_m` after the last wheel has left the last one: 1 m, then as
/// many whole samples as reach `margin_m`, so that the samples lie where a 1 m margin puts them. The noise is the record's stream ([`noise_stream`] of the
/// noise seed), pair after pair.
pub fn pair_signals(
    setup: &PassageSetup,
    site: &Site,
    phasors: &[C],
    opts: SignalOptions,
) -> Result<PairSignals, InvalidInput> {
    let mut noise = noise_stream(opts.noise_seed);
    pair_signals_continuing(setup, site, phasors, opts, site.pairs(), &mut noise)
}

/// [`pair_signals`] with the noise drawn from `noise` where an earlier part of the same record
/// left it (a two-rail site's second rail continues the first's stream, so the two rails' gauge
/// noise is independent, docs/signals.md "Two-rail sites"). `record_pairs` is the number of pairs
/// of the whole record, for the bound on its samples ([`MAX_SAMPLES_PER_RECORD`]).
pub fn pair_signals_continuing(
    setup: &PassageSetup,
    site: &Site,
    phasors: &[C],
    opts: SignalOptions,
    record_pairs: usize,
    noise: &mut UniformStream,
) -> Result<PairSignals, InvalidInput> {
    opts.validate()?;
    let (static_field, fields) = signal_fields(setup)?;
    let grid = SampleGrid::new(setup, site, &opts, record_pairs)?;
    let inertia = InertiaNodes::new(setup, static_field, &fields);
    // Each pair's record is independent of the others' (computed in parallel); the noise is
    // added afterwards, pair after pair, from the one stream of the record.
    let mut load_n: Vec<Vec<f64>> = site
        .pair_x_m
        .par_iter()
        .map(|&xp| {
            let mut sig = vec![0.0; grid.n];
            for (l, &s_l) in setup.axle_x_m.iter().enumerate() {
                let g = inertia.wheel_nodes(setup, phasors, l, xp - s_l);
                add_gap_load(
                    &mut sig,
                    setup,
                    phasors,
                    &grid,
                    (l, s_l),
                    (xp, 0.5 * site.gap_m),
                );
                inertia.subtract(&mut sig, &g, &grid, (xp, s_l));
            }
            sig
        })
        .collect();
    if opts.noise_n > 0.0 {
        for sig in load_n.iter_mut() {
            for out in sig.iter_mut() {
                *out += opts.noise_n * noise.next_normal();
            }
        }
    }
    Ok(PairSignals {
        sample_rate_hz: opts.sample_rate_hz,
        t0_s: grid.t0,
        load_n,
    })
}

/// The static and every harmonic's rail-inertia field on the ξ grid, which a passage keeps only
/// when it was set up for signals.
fn signal_fields(setup: &PassageSetup) -> Result<(&XiField, Vec<&XiField>), InvalidInput> {
    match (
        &setup.static_gap_inertia,
        setup
            .harmonics
            .iter()
            .map(|h| h.gap_inertia.as_deref())
            .collect::<Option<Vec<_>>>(),
    ) {
        (Some(s), Some(f)) => Ok((s, f)),
        _ => Err(InvalidInput::new(
            "signals",
            "the passage was set up without signal fields",
        )),
    }
}

/// A record's samples: the speed, the time of the first sample, the sampling interval and the
/// samples per pair.
struct SampleGrid {
    v: f64,
    t0: f64,
    dt: f64,
    n: usize,
}

/// The samples of a synthetic record of a train (axles at `axle_x_m`, running up at `speed_mps`)
/// over `site`, as [`pair_signals`] lays them out: the time of the first sample, the sampling
/// interval and the samples per pair. The one grid of both engines' records.
pub fn record_grid(
    speed_mps: f64,
    axle_x_m: &[f64],
    site: &Site,
    opts: &SignalOptions,
    record_pairs: usize,
) -> Result<(f64, f64, usize), InvalidInput> {
    let g = SampleGrid::of(speed_mps, axle_x_m, site, opts, record_pairs)?;
    Ok((g.t0, g.dt, g.n))
}

impl SampleGrid {
    /// The samples of a record of `record_pairs` pairs over the site, within the limits on
    /// samples per pair and per record.
    fn new(
        setup: &PassageSetup,
        site: &Site,
        opts: &SignalOptions,
        record_pairs: usize,
    ) -> Result<Self, InvalidInput> {
        Self::of(setup.speed_mps, &setup.axle_x_m, site, opts, record_pairs)
    }

    fn of(
        v: f64,
        axle_x_m: &[f64],
        site: &Site,
        opts: &SignalOptions,
        record_pairs: usize,
    ) -> Result<Self, InvalidInput> {
        let half_gap = 0.5 * site.gap_m;
        let s_last = axle_x_m.last().copied().unwrap_or(0.0);
        let x_first = site.pair_x_m.first().copied().unwrap_or(site.start_m);
        let x_last = site.pair_x_m.last().copied().unwrap_or(site.end_m);
        // 1 m either side, then whole samples more up to `margin_m`: the samples keep the times
        // relative to the wheels that a 1 m margin gives them (a record's sample lands on a gap's
        // edge, where rounding decides in or out, only where it did with 1 m).
        let dt = 1.0 / opts.sample_rate_hz;
        let extra = ((opts.margin_m - 1.0).max(0.0) / (v * dt)).ceil();
        let t0 = (x_first - half_gap - 1.0) / v - extra * dt;
        let t1 = (x_last + half_gap + 1.0 - s_last) / v;
        let n = ((t1 - t0) / dt).ceil() as usize + 1 + extra as usize;
        if n > MAX_SAMPLES_PER_PAIR {
            return Err(InvalidInput::new(
                "sample_rate_hz",
                format!(
                    "the record would hold {n} samples per pair (at most {MAX_SAMPLES_PER_PAIR}): lower the rate"
                ),
            ));
        }
        let total = n.saturating_mul(record_pairs.max(site.pairs()));
        if total > MAX_SAMPLES_PER_RECORD {
            return Err(InvalidInput::new(
                "sample_rate_hz",
                format!(
                    "the record would hold {total} samples over its {} pairs (at most {MAX_SAMPLES_PER_RECORD}): lower the rate or the pairs",
                    record_pairs.max(site.pairs())
                ),
            ));
        }
        Ok(Self { v, t0, dt, n })
    }
}

/// Adds the load of wheel `l` (at `s_l` in the train) to the pair at `xp`'s samples at which it
/// is inside the gap (half-width `half_gap`), its force by phase rotation from sample to sample
/// (x_l advances v dt).
fn add_gap_load(
    sig: &mut [f64],
    setup: &PassageSetup,
    phasors: &[C],
    grid: &SampleGrid,
    (l, s_l): (usize, f64),
    (xp, half_gap): (f64, f64),
) {
    let SampleGrid { v, t0, dt, n } = *grid;
    let first = ((xp - half_gap - s_l) / v - t0) / dt;
    let last = ((xp + half_gap - s_l) / v - t0) / dt;
    // One sample of margin either side: the test |ξ| < g/2 below alone decides, so a sample on
    // the edge is in or out by one rule.
    let (i0, i1) = (
        (first.ceil() - 1.0).max(0.0) as usize,
        (last.floor().max(-1.0) + 2.0) as usize,
    );
    let i1 = i1.min(n);
    if i0 >= i1 {
        return;
    }
    let x0 = v * (t0 + i0 as f64 * dt) + s_l;
    let mut force = vec![setup.static_loads_n[l]; i1 - i0];
    for (h, c) in setup.harmonics.iter().zip(phasors) {
        let mut z = c * h.force[l] * C::from_polar(1.0, h.wavenumber * (x0 - s_l));
        let rot = C::from_polar(1.0, h.wavenumber * v * dt);
        for f in force.iter_mut() {
            *f += z.re;
            z *= rot;
        }
    }
    for (i, f) in (i0..i1).zip(force) {
        let xi = xp - (v * (t0 + i as f64 * dt) + s_l);
        if xi.abs() < half_gap {
            sig[i] += f;
        }
    }
}

/// The rail-inertia fields on the ξ-grid nodes within reach of a wheel, from which each wheel's
/// inertia term is interpolated.
struct InertiaNodes<'a> {
    static_field: &'a XiField,
    dxi: f64,
    /// Nodes −reach..=reach.
    reach: i64,
    nodes: Vec<i64>,
    /// Per harmonic, Iₙ(ξ_j) e^{−i kₙ ξ_j} at the nodes.
    basis: Vec<Vec<C>>,
}

impl<'a> InertiaNodes<'a> {
    fn new(setup: &PassageSetup, static_field: &'a XiField, fields: &[&XiField]) -> Self {
        let dxi = static_field.dxi;
        let reach = (INERTIA_REACH_M / dxi).ceil() as i64;
        let nodes: Vec<i64> = (-reach..=reach).collect();
        let basis: Vec<Vec<C>> = setup
            .harmonics
            .iter()
            .zip(fields)
            .map(|(h, f)| {
                // e^{−i kₙ ξ_j} by rotation from the first node.
                let rot = C::from_polar(1.0, -h.wavenumber * dxi);
                let mut ph = C::from_polar(1.0, h.wavenumber * reach as f64 * dxi);
                nodes
                    .iter()
                    .map(|&j| {
                        let v = f.at_node(j) * ph;
                        ph *= rot;
                        v
                    })
                    .collect()
            })
            .collect();
        Self {
            static_field,
            dxi,
            reach,
            nodes,
            basis,
        }
    }

    /// Wheel `l`'s inertia term on the nodes (ξ = x_p − v t − s_l, `offset` = x_p − s_l):
    /// g(ξ_j) = Q_l I₀(ξ_j) + Re Σₙ [cₙ P̂ₙ,l e^{i kₙ (x_p − s_l)}] [Iₙ(ξ_j) e^{−i kₙ ξ_j}].
    fn wheel_nodes(&self, setup: &PassageSetup, phasors: &[C], l: usize, offset: f64) -> Vec<f64> {
        let mut g: Vec<f64> = self
            .nodes
            .iter()
            .map(|&j| setup.static_loads_n[l] * self.static_field.at_node(j).re)
            .collect();
        for ((h, c), b) in setup.harmonics.iter().zip(phasors).zip(&self.basis) {
            let d = c * h.force[l] * C::from_polar(1.0, h.wavenumber * offset);
            for (gi, bi) in g.iter_mut().zip(b) {
                *gi += (d * bi).re;
            }
        }
        g
    }

    /// Subtracts a wheel's rail inertia `g` (on the nodes) from the samples, by cubic
    /// interpolation between nodes, on the samples within reach of the wheel only (ξ from
    /// (1 − reach) dξ to (reach − 1) dξ; one sample of margin either side, the test below
    /// decides). The pair is at `xp`, the wheel at `s_l` in the train.
    fn subtract(&self, sig: &mut [f64], g: &[f64], grid: &SampleGrid, (xp, s_l): (f64, f64)) {
        let SampleGrid { v, t0, dt, n } = *grid;
        let (dxi, reach) = (self.dxi, self.reach);
        let last_node = (self.nodes.len() - 2) as f64;
        let xi_max = (reach as f64 - 1.0) * dxi;
        let lo = ((xp - s_l - xi_max) / v - t0) / dt;
        let hi = ((xp - s_l + xi_max) / v - t0) / dt;
        let lo = (lo.floor() - 1.0).clamp(0.0, n as f64) as usize;
        let hi = (hi.ceil() + 2.0).clamp(0.0, n as f64) as usize;
        for (i, out) in sig.iter_mut().enumerate().take(hi).skip(lo) {
            let t = t0 + i as f64 * dt;
            let xi = xp - (v * t + s_l);
            let u = xi / dxi + reach as f64;
            if u >= 1.0 && u < last_node {
                let i0 = u.floor() as usize;
                let t = u - i0 as f64;
                let (p0, p1, p2, p3) = (g[i0 - 1], g[i0], g[i0 + 1], g[i0 + 2]);
                let w0 = -t * (t - 1.0) * (t - 2.0) / 6.0;
                let w1 = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0;
                let w2 = -(t + 1.0) * t * (t - 2.0) / 2.0;
                let w3 = (t + 1.0) * t * (t - 1.0) / 6.0;
                *out -= p0 * w0 + p1 * w1 + p2 * w2 + p3 * w3;
            }
        }
    }
}
