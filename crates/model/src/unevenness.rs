//! Rail unevenness (docs/model.md §4, paper Eq. 4 and Table 3) and cross-level (docs/model.md §9
//! "Cross-level").
//!
//! A profile is a sum of harmonics r(x) = Σ aₙ cos(kₙ x + φₙ), positive **downward** (a dip), in
//! absolute track coordinates. Synthetic profiles take aₙ = √(2 S(kₙ) Δk) from the FRA PSD on a
//! midpoint grid of the 1–30 m band and phases φₙ uniform on [0, 2π) from a seeded ChaCha8 stream,
//! so a (seed, index) pair means the same profile on every platform. The cross-level
//! c = r_L − r_R is a second, independent sum of harmonics on the same grid, from the FRA
//! cross-level PSD, its phases on stream `index + CROSS_LEVEL_STREAM`.

use std::f64::consts::PI;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use super::{InvalidInput, require_finite, require_positive};
use num_complex::Complex64 as C;

/// k2 and k3 of Eq. 4 (rad/m).
pub const K2: f64 = 0.1464;
pub const K3: f64 = 0.8168;

/// A of Eq. 4 (m³/rad) for classes 1..8: FRA classes 1–6 (Table 3), 7 = 1.02 (docs/model.md §4),
/// 8 = 0 (smooth).
pub const CLASS_A: [f64; 8] = [
    660.079, 376.229, 208.841, 116.856, 65.929, 37.505, 1.02, 0.0,
];

/// The band of wavelengths the synthetic profiles cover (docs/model.md §4).
pub const MIN_WAVELENGTH_M: f64 = 1.0;
pub const MAX_WAVELENGTH_M: f64 = 30.0;

/// Spacing of the synthetic harmonics, Δk = 2π/240 rad/m: 232 harmonics over 1–30 m, whose
/// midpoint sum reproduces ∫S dk within 0.2 % (docs/numerics.md).
pub const HARMONIC_SPACING_RAD_M: f64 = 2.0 * PI / 240.0;

/// The most harmonics a profile may have: each costs a receptance evaluation in a passage, and a
/// measured profile of L metres has about L harmonics in the 1–30 m band, so this admits 2 km.
pub const MAX_HARMONICS: usize = 2000;

/// Ω_c and Ω_s of the FRA cross-level PSD (rad/m), docs/model.md §9 "Cross-level".
pub const CROSS_LEVEL_OMEGA_C: f64 = 0.8245;
pub const CROSS_LEVEL_OMEGA_S: f64 = 0.438;

/// A_c of the FRA cross-level PSD for class 6 (cm²·rad/m); other classes scale it with
/// [`CLASS_A`] (docs/model.md §9 "Cross-level").
pub const CROSS_LEVEL_A_CLASS_6: f64 = 0.0339;

/// The cross-level phases of profile `index` of a seed are drawn on stream
/// `index + CROSS_LEVEL_STREAM` of the same seed. The other streams stay below it (class
/// calibrations < 10,000, coverage trials from 2⁴⁰, loads from 2⁴¹, site draws from 2⁴²) or above
/// it (gauge noise at 2⁶⁴ − 1), so no two draws share phases.
pub const CROSS_LEVEL_STREAM: u64 = 1 << 62;

/// The random streams' generator, recorded in every calibration and simulation result: a seed
/// means the same profile and the same gauge noise only for the same generator. ChaCha8 keyed by
/// (seed, stream) for uniforms; normal deviates by `rand_distr`'s `StandardNormal` on that stream.
pub const GENERATOR: &str = "chacha8-rand_distr0.6";

/// An FRA track class (docs/model.md §4): 1 (worst) to 6 from Table 3, 7 (the paper's), 8 (smooth,
/// no unevenness). Parsed once at the boundary; everything past it takes a `TrackClass`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "i64", into = "u8")]
pub struct TrackClass(u8);

impl TrackClass {
    /// The lowest (worst) class.
    pub const MIN: u8 = 1;
    /// The highest class (smooth: A = 0).
    pub const MAX: u8 = 8;

    /// `class` checked against [`TrackClass::MIN`]..=[`TrackClass::MAX`], the error naming `field`.
    pub fn parse(field: &str, class: i64) -> Result<Self, InvalidInput> {
        Self::try_from(class).map_err(|m| InvalidInput::new(field, m))
    }

    /// Every class, worst first.
    pub fn all() -> impl Iterator<Item = Self> {
        (Self::MIN..=Self::MAX).map(Self)
    }

    pub fn get(self) -> u8 {
        self.0
    }

    /// A of Eq. 4 (m³/rad).
    pub fn a(self) -> f64 {
        CLASS_A[self.index()]
    }

    /// σ of the class over the 1–30 m band, √∫S dk (integrated once per process: the service
    /// lists it on every `GET /v1/track-classes`).
    pub fn std_m(self) -> f64 {
        static STD: std::sync::OnceLock<[f64; CLASS_A.len()]> = std::sync::OnceLock::new();
        let table = STD.get_or_init(|| {
            CLASS_A.map(|a| band_std(a, 2.0 * PI / MAX_WAVELENGTH_M, 2.0 * PI / MIN_WAVELENGTH_M))
        });
        table[self.index()]
    }

    /// A_c of the FRA cross-level PSD (cm²·rad/m): 0.0339 for class 6, scaled with A for the
    /// others (0 for class 8).
    pub fn cross_level_a(self) -> f64 {
        CROSS_LEVEL_A_CLASS_6 * self.a() / CLASS_A[5]
    }

    /// σ_c of the class's cross-level over the 1–30 m band, √∫S_c dk (integrated once per
    /// process, like [`TrackClass::std_m`]).
    pub fn cross_level_std_m(self) -> f64 {
        static STD: std::sync::OnceLock<[f64; CLASS_A.len()]> = std::sync::OnceLock::new();
        let table = STD.get_or_init(|| {
            let mut t = [0.0; CLASS_A.len()];
            for (s, c) in t.iter_mut().zip(Self::all()) {
                *s = cross_level_band_std(
                    c.cross_level_a(),
                    2.0 * PI / MAX_WAVELENGTH_M,
                    2.0 * PI / MIN_WAVELENGTH_M,
                );
            }
            t
        });
        table[self.index()]
    }

    /// The class's row in [`CLASS_A`].
    fn index(self) -> usize {
        usize::from(self.0 - Self::MIN)
    }
}

impl TryFrom<i64> for TrackClass {
    type Error = String;

    fn try_from(class: i64) -> Result<Self, String> {
        match u8::try_from(class) {
            Ok(c) if (Self::MIN..=Self::MAX).contains(&c) => Ok(Self(c)),
            _ => Err(format!(
                "must be {} to {} (got {class})",
                Self::MIN,
                Self::MAX
            )),
        }
    }
}

impl From<TrackClass> for u8 {
    fn from(c: TrackClass) -> u8 {
        c.0
    }
}

impl std::fmt::Display for TrackClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

/// One-sided PSD S(k) = 1e-7 A k3² (k² + k2²) / (k⁴ (k² + k3²)) (m²/(rad/m)), Eq. 4 as printed.
pub fn psd(k: f64, a: f64) -> f64 {
    let k2 = k * k;
    1e-7 * a * K3 * K3 * (k2 + K2 * K2) / (k2 * k2 * (k2 + K3 * K3))
}

/// A of a track class given as a number, checked by [`TrackClass`] (the error names
/// `track_class`).
pub fn class_a(class: u8) -> Result<f64, InvalidInput> {
    Ok(TrackClass::parse("track_class", i64::from(class))?.a())
}

/// The FRA cross-level PSD S_c(k) = 10⁻⁴·4·0.25·A_c·Ω_c² / ((k² + Ω_c²)(k² + Ω_s²))
/// (m²/(rad/m)), `a_c` in cm²·rad/m (10⁻⁴ converts cm² to m²), docs/model.md §9 "Cross-level".
pub fn cross_level_psd(k: f64, a_c: f64) -> f64 {
    let (k2, wc2, ws2) = (
        k * k,
        CROSS_LEVEL_OMEGA_C * CROSS_LEVEL_OMEGA_C,
        CROSS_LEVEL_OMEGA_S * CROSS_LEVEL_OMEGA_S,
    );
    1e-4 * 4.0 * 0.25 * a_c * wc2 / ((k2 + wc2) * (k2 + ws2))
}

/// √∫ s(k) dk over [k_min, k_max] by composite Simpson on a logarithmic variable (the PSDs fall
/// as k⁻⁴, so equal steps in ln k keep the integrand tame).
fn band_std_of(s: impl Fn(f64) -> f64, k_min: f64, k_max: f64) -> f64 {
    let n = 4000;
    let (lo, hi) = (k_min.ln(), k_max.ln());
    let h = (hi - lo) / n as f64;
    let f = |u: f64| {
        let k = u.exp();
        s(k) * k
    };
    let mut sum = f(lo) + f(hi);
    for i in 1..n {
        sum += f(lo + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    (sum * h / 3.0).sqrt()
}

/// The standard deviation of r over the band [k_min, k_max]: √∫S dk.
pub fn band_std(a: f64, k_min: f64, k_max: f64) -> f64 {
    band_std_of(|k| psd(k, a), k_min, k_max)
}

/// The standard deviation of the cross-level c over the band [k_min, k_max]: √∫S_c dk.
pub fn cross_level_band_std(a_c: f64, k_min: f64, k_max: f64) -> f64 {
    band_std_of(|k| cross_level_psd(k, a_c), k_min, k_max)
}

/// σ of a track class given as a number over the 1–30 m band ([`TrackClass::std_m`]).
pub fn class_std(class: u8) -> Result<f64, InvalidInput> {
    Ok(TrackClass::parse("track_class", i64::from(class))?.std_m())
}

/// One harmonic of a profile: a cos(k x + φ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonic {
    pub wavenumber_rad_m: f64,
    pub amplitude_m: f64,
    pub phase_rad: f64,
}

/// A harmonic as a user gives it (docs/interface.md "Profile" → `harmonics`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct HarmonicInput {
    #[cfg_attr(feature = "schema", schema(example = 10.0))]
    pub wavelength_m: f64,
    #[cfg_attr(feature = "schema", schema(example = 0.001))]
    pub amplitude_m: f64,
    #[serde(default)]
    #[cfg_attr(feature = "schema", schema(example = 0.0))]
    pub phase_rad: f64,
}

/// A profile as a user gives it (docs/interface.md "Profile").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum ProfileInput {
    /// A synthetic FRA profile of a class (1..8) from a seed: r and the cross-level both.
    Synthetic {
        #[cfg_attr(feature = "schema", schema(example = 7, minimum = 1, maximum = 8))]
        track_class: u8,
        #[serde(default)]
        #[cfg_attr(feature = "schema", schema(example = 1))]
        seed: u64,
    },
    /// A measured profile: samples `spacing_m` apart, positive downward, the first at `start_m`
    /// (default 0) along the line. Harmonics outside [`min_wavelength_m`, `max_wavelength_m`]
    /// (default 1–30 m, the synthetic band) are filtered out. `cross_level_m` (c = r_L − r_R,
    /// optional) is sampled alike: same spacing, start and length.
    Measured {
        #[cfg_attr(feature = "schema", schema(example = 0.25))]
        spacing_m: f64,
        unevenness_m: Vec<f64>,
        #[serde(default)]
        start_m: f64,
        #[serde(default)]
        min_wavelength_m: Option<f64>,
        #[serde(default)]
        max_wavelength_m: Option<f64>,
        #[serde(default)]
        cross_level_m: Option<Vec<f64>>,
    },
    /// Harmonics given exactly (single-harmonic checks): r's, and optionally the cross-level's
    /// (c = r_L − r_R); either list may be empty, not both.
    Harmonics {
        #[cfg_attr(feature = "schema", schema(max_items = 2000))]
        harmonics: Vec<HarmonicInput>,
        #[serde(default)]
        #[cfg_attr(feature = "schema", schema(max_items = 2000))]
        cross_level_harmonics: Option<Vec<HarmonicInput>>,
    },
}

/// The deterministic part of a synthetic class: wavenumbers and amplitudes. The receptances of a
/// passage depend only on these, never on the phases, so a calibration shares them.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    pub wavenumbers: Vec<f64>,
    pub amplitudes: Vec<f64>,
}

impl Spectrum {
    /// The FRA spectrum of a track class given as a number, checked by [`TrackClass`].
    pub fn fra(class: u8) -> Result<Self, InvalidInput> {
        Ok(Self::of_class(TrackClass::parse(
            "track_class",
            i64::from(class),
        )?))
    }

    /// The FRA spectrum of `class` on the midpoint grid of the 1–30 m band.
    pub fn of_class(class: TrackClass) -> Self {
        Self::of_class_in_band(class, (MIN_WAVELENGTH_M, MAX_WAVELENGTH_M))
    }

    /// The FRA spectrum of `class` on a midpoint grid of the wavelength band `(shortest,
    /// longest)` (m), spaced as near [`HARMONIC_SPACING_RAD_M`] as whole harmonics allow (at least
    /// one).
    pub fn of_class_in_band(class: TrackClass, band: (f64, f64)) -> Self {
        let a = class.a();
        Self::on_band(band, |k| psd(k, a))
    }

    /// The FRA cross-level spectrum of `class` on the grid of [`Spectrum::of_class`].
    pub fn cross_level_of_class(class: TrackClass) -> Self {
        Self::cross_level_of_class_in_band(class, (MIN_WAVELENGTH_M, MAX_WAVELENGTH_M))
    }

    /// The FRA cross-level spectrum of `class` on the grid of [`Spectrum::of_class_in_band`]
    /// (the same wavenumbers), amplitudes √(2 S_c Δk).
    pub fn cross_level_of_class_in_band(class: TrackClass, band: (f64, f64)) -> Self {
        let a_c = class.cross_level_a();
        Self::on_band(band, |k| cross_level_psd(k, a_c))
    }

    /// The midpoint grid of the wavelength band `(shortest, longest)` (m) with amplitudes
    /// √(2 S(k) Δk): the one grid every class spectrum is on.
    fn on_band(band: (f64, f64), s: impl Fn(f64) -> f64) -> Self {
        let (k_min, k_max) = (2.0 * PI / band.1, 2.0 * PI / band.0);
        let n = (((k_max - k_min) / HARMONIC_SPACING_RAD_M).round() as usize).max(1);
        let dk = (k_max - k_min) / n as f64;
        let wavenumbers: Vec<f64> = (0..n).map(|i| k_min + (i as f64 + 0.5) * dk).collect();
        let amplitudes = wavenumbers
            .iter()
            .map(|&k| (2.0 * s(k) * dk).sqrt())
            .collect();
        Self {
            wavenumbers,
            amplitudes,
        }
    }

    /// The spectrum's harmonics with the phases of stream `stream` of `seed`.
    pub fn harmonics(&self, seed: u64, stream: u64) -> Vec<Harmonic> {
        let phases = random_phases(seed, stream, self.wavenumbers.len());
        self.wavenumbers
            .iter()
            .zip(&self.amplitudes)
            .zip(phases)
            .map(|((&k, &a), p)| Harmonic {
                wavenumber_rad_m: k,
                amplitude_m: a,
                phase_rad: p,
            })
            .collect()
    }

    /// A realisation: the phases of profile `index` of `seed`, as r alone (no cross-level).
    pub fn profile(&self, seed: u64, index: u64) -> Profile {
        Profile {
            harmonics: self.harmonics(seed, index),
            cross_level: Vec::new(),
        }
    }
}

/// The stream of the cross-level phases of profile `index`: `index + CROSS_LEVEL_STREAM`
/// (indices stay below 2⁴³, so this neither wraps nor meets another stream).
pub fn cross_level_stream(index: u64) -> u64 {
    index.wrapping_add(CROSS_LEVEL_STREAM)
}

/// The cross-level phasors cₙ e^{iφₙ} of profile `index` of `seed` for `class`, on the grid of
/// [`Spectrum::cross_level_of_class`] (all zero for class 8): for callers whose r comes from
/// elsewhere (a measured site profile).
pub fn cross_level_phasors_of(class: TrackClass, seed: u64, index: u64) -> Vec<C> {
    phasors(&Spectrum::cross_level_of_class(class).harmonics(seed, cross_level_stream(index)))
}

/// Σ aₙ cos(kₙ x + φₙ).
fn sum_at(harmonics: &[Harmonic], x: f64) -> f64 {
    harmonics
        .iter()
        .map(|h| h.amplitude_m * (h.wavenumber_rad_m * x + h.phase_rad).cos())
        .sum()
}

/// The complex amplitudes aₙ e^{iφₙ}.
fn phasors(harmonics: &[Harmonic]) -> Vec<C> {
    harmonics
        .iter()
        .map(|h| C::from_polar(h.amplitude_m, h.phase_rad))
        .collect()
}

/// A seeded stream of deviates (see [`GENERATOR`]): ChaCha8 keyed by `seed`, stream `index`.
/// Uniforms take 53 bits of one output (no floating point in the generator, so identical on every
/// platform); normal deviates are `rand_distr`'s `StandardNormal` (ziggurat) on the same stream.
pub struct UniformStream(ChaCha8Rng);

impl UniformStream {
    pub fn new(seed: u64, index: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        Self(rng)
    }

    pub fn next_f64(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal deviate: `rand_distr::StandardNormal` drawn from this stream.
    pub fn next_normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.0)
    }
}

/// φₙ uniform on [0, 2π) for profile `index` of `seed`.
pub fn random_phases(seed: u64, index: u64, n: usize) -> Vec<f64> {
    let mut s = UniformStream::new(seed, index);
    (0..n).map(|_| 2.0 * PI * s.next_f64()).collect()
}

/// Harmonics given exactly, each checked (the errors name `{field}[i].…`); at most
/// [`MAX_HARMONICS`], an empty list allowed.
fn checked_harmonics(field: &str, list: &[HarmonicInput]) -> Result<Vec<Harmonic>, InvalidInput> {
    if list.len() > MAX_HARMONICS {
        return Err(InvalidInput::new(
            field,
            format!("must list at most {MAX_HARMONICS} harmonics"),
        ));
    }
    let mut harmonics = Vec::with_capacity(list.len());
    for (i, h) in list.iter().enumerate() {
        let f = format!("{field}[{i}]");
        let lambda = require_positive(&format!("{f}.wavelength_m"), h.wavelength_m)?;
        if lambda < 0.05 {
            return Err(InvalidInput::new(
                format!("{f}.wavelength_m"),
                "must be at least 0.05 m",
            ));
        }
        let a = require_finite(&format!("{f}.amplitude_m"), h.amplitude_m)?;
        if a.abs() > 0.1 {
            return Err(InvalidInput::new(
                format!("{f}.amplitude_m"),
                "must be at most 0.1 m",
            ));
        }
        harmonics.push(Harmonic {
            wavenumber_rad_m: 2.0 * PI / lambda,
            amplitude_m: a,
            phase_rad: require_finite(&format!("{f}.phase_rad"), h.phase_rad)?,
        });
    }
    Ok(harmonics)
}

/// An unevenness profile: sums of harmonics in absolute track coordinates, r (`harmonics`) and
/// the cross-level c = r_L − r_R (`cross_level`, empty for none), both positive downward.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Profile {
    pub harmonics: Vec<Harmonic>,
    pub cross_level: Vec<Harmonic>,
}

impl Profile {
    /// Profile `index` of `seed` for a class (index 0 is what `simulate --seed` uses): r on
    /// stream `index`, the cross-level on [`cross_level_stream`]`(index)` (none for class 8).
    pub fn synthetic(class: TrackClass, seed: u64, index: u64) -> Self {
        let mut profile = Spectrum::of_class(class).profile(seed, index);
        if class.cross_level_a() > 0.0 {
            profile.cross_level =
                Spectrum::cross_level_of_class(class).harmonics(seed, cross_level_stream(index));
        }
        profile
    }

    /// r(x), positive downward.
    pub fn at(&self, x: f64) -> f64 {
        sum_at(&self.harmonics, x)
    }

    /// c(x) = r_L(x) − r_R(x), positive downward (0 without a cross-level).
    pub fn cross_level_at(&self, x: f64) -> f64 {
        sum_at(&self.cross_level, x)
    }

    /// r's harmonics given exactly.
    pub fn from_harmonics(list: &[HarmonicInput]) -> Result<Self, InvalidInput> {
        Self::from_harmonic_lists(list, &[])
    }

    /// r's and the cross-level's harmonics given exactly: either list may be empty, not both
    /// (the error then names `profile.harmonics`).
    pub fn from_harmonic_lists(
        vertical: &[HarmonicInput],
        cross_level: &[HarmonicInput],
    ) -> Result<Self, InvalidInput> {
        if vertical.is_empty() && cross_level.is_empty() {
            return Err(InvalidInput::new(
                "profile.harmonics",
                format!("must list 1 to {MAX_HARMONICS} harmonics (or give cross_level_harmonics)"),
            ));
        }
        Ok(Self {
            harmonics: checked_harmonics("profile.harmonics", vertical)?,
            cross_level: checked_harmonics("profile.cross_level_harmonics", cross_level)?,
        })
    }

    /// A measured profile (samples `spacing` apart from `start`): the mean and linear trend are
    /// removed (the vehicle rides them out), the samples are taken as one period of a Fourier
    /// series, and the harmonics inside the wavelength band are kept.
    pub fn measured(
        spacing: f64,
        samples: &[f64],
        start: f64,
        band: (f64, f64),
    ) -> Result<Self, InvalidInput> {
        Self::measured_with_cross_level(spacing, samples, None, start, band)
    }

    /// A measured profile with, optionally, its cross-level `cross_level` sampled alike (same
    /// spacing, start and length, the error naming `profile.cross_level_m`), each read as
    /// [`Profile::measured`] reads r. A flat r is refused only without a cross-level that is not.
    pub fn measured_with_cross_level(
        spacing: f64,
        samples: &[f64],
        cross_level: Option<&[f64]>,
        start: f64,
        band: (f64, f64),
    ) -> Result<Self, InvalidInput> {
        let nonzero = |grid: &MeasuredGrid| -> Vec<Harmonic> {
            grid.wavenumbers
                .iter()
                .zip(&grid.phasors)
                .filter(|(_, c)| c.norm() != 0.0)
                .map(|(&k, c)| Harmonic {
                    wavenumber_rad_m: k,
                    amplitude_m: c.norm(),
                    phase_rad: c.arg(),
                })
                .collect()
        };
        let harmonics = nonzero(&MeasuredGrid::new(spacing, samples, start, band)?);
        let cross_level = match cross_level {
            None => Vec::new(),
            Some(c) => {
                if c.len() != samples.len() {
                    return Err(InvalidInput::new(
                        "profile.cross_level_m",
                        format!(
                            "must hold as many samples as unevenness_m ({}, got {})",
                            samples.len(),
                            c.len()
                        ),
                    ));
                }
                nonzero(&MeasuredGrid::of_field(
                    "profile.cross_level_m",
                    spacing,
                    c,
                    start,
                    band,
                )?)
            }
        };
        if harmonics.is_empty() && cross_level.is_empty() {
            return Err(InvalidInput::new(
                "profile.unevenness_m",
                "holds no harmonic inside the wavelength band: the profile is too short or too coarse",
            ));
        }
        Ok(Self {
            harmonics,
            cross_level,
        })
    }

    /// Builds the profile a user described.
    pub fn from_input(input: &ProfileInput) -> Result<Self, InvalidInput> {
        match input {
            ProfileInput::Synthetic { track_class, seed } => Ok(Self::synthetic(
                TrackClass::parse("profile.track_class", i64::from(*track_class))?,
                *seed,
                0,
            )),
            ProfileInput::Measured {
                spacing_m,
                unevenness_m,
                start_m,
                min_wavelength_m,
                max_wavelength_m,
                cross_level_m,
            } => Self::measured_with_cross_level(
                *spacing_m,
                unevenness_m,
                cross_level_m.as_deref(),
                *start_m,
                (
                    min_wavelength_m.unwrap_or(MIN_WAVELENGTH_M),
                    max_wavelength_m.unwrap_or(MAX_WAVELENGTH_M),
                ),
            ),
            ProfileInput::Harmonics {
                harmonics,
                cross_level_harmonics,
            } => Self::from_harmonic_lists(
                harmonics,
                cross_level_harmonics.as_deref().unwrap_or_default(),
            ),
        }
    }

    /// The complex amplitudes cₙ = aₙ e^{iφₙ} of the harmonics (docs/model.md §5: r̂ per harmonic).
    pub fn phasors(&self) -> Vec<C> {
        phasors(&self.harmonics)
    }

    /// The complex amplitudes of the cross-level's harmonics (empty without a cross-level).
    pub fn cross_level_phasors(&self) -> Vec<C> {
        phasors(&self.cross_level)
    }

    /// The largest wavenumber of the profile, r's and the cross-level's (rad/m).
    pub fn max_wavenumber(&self) -> f64 {
        self.harmonics
            .iter()
            .chain(&self.cross_level)
            .map(|h| h.wavenumber_rad_m)
            .fold(0.0, f64::max)
    }
}

/// A measured record as one period of a Fourier series: every harmonic of its grid
/// kⱼ = 2π j / (n Δx) inside the wavelength band (zero amplitudes kept, so the grid depends on the
/// record's length and spacing only), as complex amplitudes in absolute track coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredGrid {
    pub wavenumbers: Vec<f64>,
    pub phasors: Vec<C>,
    /// Δk = 2π / (n Δx) (rad/m).
    pub spacing_rad_m: f64,
    /// The record's sample count n.
    pub samples: usize,
}

impl MeasuredGrid {
    /// The record's mean and least-squares line are removed, then the harmonics with
    /// wavelengths in `band` (and at least two samples long) are kept.
    pub fn new(
        spacing: f64,
        samples: &[f64],
        start: f64,
        band: (f64, f64),
    ) -> Result<Self, InvalidInput> {
        Self::of_field("profile.unevenness_m", spacing, samples, start, band)
    }

    /// [`MeasuredGrid::new`] of the samples of `field` (the errors about them name it).
    pub fn of_field(
        field: &str,
        spacing: f64,
        samples: &[f64],
        start: f64,
        band: (f64, f64),
    ) -> Result<Self, InvalidInput> {
        let spacing = require_positive("profile.spacing_m", spacing)?;
        require_finite("profile.start_m", start)?;
        let n = samples.len();
        if !(16..=1_000_000).contains(&n) {
            return Err(InvalidInput::new(
                field,
                "must hold 16 to 1,000,000 samples",
            ));
        }
        for (i, &r) in samples.iter().enumerate() {
            if !r.is_finite() || r.abs() > 0.5 {
                return Err(InvalidInput::new(
                    format!("{field}[{i}]"),
                    "must be a finite number of at most 0.5 m",
                ));
            }
        }
        let (lmin, lmax) = band;
        require_positive("profile.min_wavelength_m", lmin)?;
        require_positive("profile.max_wavelength_m", lmax)?;
        if lmin >= lmax {
            return Err(InvalidInput::new(
                "profile.min_wavelength_m",
                "must be below max_wavelength_m",
            ));
        }
        // Least-squares line through the samples, removed.
        let nf = n as f64;
        let xm = (nf - 1.0) / 2.0;
        let ym = samples.iter().sum::<f64>() / nf;
        let sxy: f64 = samples
            .iter()
            .enumerate()
            .map(|(i, &y)| (i as f64 - xm) * (y - ym))
            .sum();
        let sxx: f64 = (0..n).map(|i| (i as f64 - xm).powi(2)).sum();
        let slope = sxy / sxx;
        let mut buf: Vec<C> = samples
            .iter()
            .enumerate()
            .map(|(i, &y)| C::new(y - ym - slope * (i as f64 - xm), 0.0))
            .collect();
        FftPlanner::new().plan_fft_forward(n).process(&mut buf);
        let period = nf * spacing;
        let (mut wavenumbers, mut phasors) = (Vec::new(), Vec::new());
        for (j, c) in buf.iter().enumerate().take(n.div_ceil(2)).skip(1) {
            let k = 2.0 * PI * j as f64 / period;
            let lambda = 2.0 * PI / k;
            if lambda < lmin || lambda > lmax || lambda < 2.0 * spacing {
                continue;
            }
            // r(x) = Σ (2|c|/n) cos(k (x − start) + arg c).
            wavenumbers.push(k);
            phasors.push(C::from_polar(2.0 * c.norm() / nf, c.arg() - k * start));
        }
        if wavenumbers.len() > MAX_HARMONICS {
            return Err(InvalidInput::new(
                field,
                format!(
                    "has {} harmonics in the wavelength band (at most {MAX_HARMONICS}): give the \
                     stretch around the site only (about 2 km at most for the 1–30 m band)",
                    wavenumbers.len()
                ),
            ));
        }
        Ok(Self {
            wavenumbers,
            phasors,
            spacing_rad_m: 2.0 * PI / period,
            samples: n,
        })
    }
}

/// One-sided PSD (m²/(rad/m)) of white measurement error of standard deviation `std_m` per sample
/// at `spacing_m`: σ² spread evenly over 0..π/Δx, S_e = σ² Δx / π (docs/model.md §8).
pub fn white_error_psd(std_m: f64, spacing_m: f64) -> f64 {
    std_m * std_m * spacing_m / PI
}

/// A measured profile with the uncertainty of its measurement (docs/model.md §8): draw i is the
/// measured harmonics plus random-phase harmonics of the measurement error on the record's own
/// grid (flat PSD, [`white_error_psd`]) plus random-phase harmonics of the track class over the
/// wavelengths the recording car does not resolve (1 m up to its shortest resolved wavelength).
/// The wavenumbers are fixed, so a passage's receptances are computed once for all draws.
#[derive(Debug, Clone, PartialEq)]
pub struct UncertainProfile {
    /// The measured profile's complex amplitudes on `random`'s wavenumbers (0 in the unresolved
    /// band).
    pub measured: Vec<C>,
    /// The random part: the error's amplitudes √(2 S_e Δk) = 2σ/√n on the record's grid, then the
    /// class's √(2 S Δk) on the midpoint grid of the unresolved band.
    pub random: Spectrum,
    /// How many of the harmonics are the record's grid (the rest are the unresolved band).
    pub resolved: usize,
    /// The shortest wavelength the draws take from the record (m): the recording car's, or two
    /// samples if longer.
    pub resolved_min_wavelength_m: f64,
}

impl UncertainProfile {
    /// `samples` `spacing` apart from `start` with per-sample error `std_error`, resolved down to
    /// `min_wavelength`; `class` gives the unresolved band (needed when that band is not empty,
    /// the error naming `track_class`).
    pub fn new(
        spacing: f64,
        samples: &[f64],
        start: f64,
        std_error: f64,
        min_wavelength: f64,
        class: Option<TrackClass>,
    ) -> Result<Self, InvalidInput> {
        let std_error = require_finite("profile.std_error_m", std_error)?;
        if !(0.0..=0.1).contains(&std_error) {
            return Err(InvalidInput::new(
                "profile.std_error_m",
                "must be 0 to 0.1 m",
            ));
        }
        let grid = MeasuredGrid::new(spacing, samples, start, (min_wavelength, MAX_WAVELENGTH_M))?;
        if grid.wavenumbers.is_empty() {
            return Err(InvalidInput::new(
                "profile.unevenness_m",
                "holds no harmonic inside the wavelength band: the profile is too short or too coarse",
            ));
        }
        let resolved_min = min_wavelength.max(2.0 * spacing);
        let a_error = (2.0 * white_error_psd(std_error, spacing) * grid.spacing_rad_m).sqrt();
        let mut wavenumbers = grid.wavenumbers.clone();
        let mut amplitudes = vec![a_error; wavenumbers.len()];
        let mut measured = grid.phasors.clone();
        let resolved = wavenumbers.len();
        if resolved_min > MIN_WAVELENGTH_M {
            let class = class.ok_or_else(|| {
                InvalidInput::new(
                    "track_class",
                    format!(
                        "is needed for the wavelengths of {MIN_WAVELENGTH_M} to {resolved_min} m \
                         the measured profile does not resolve: give the site's track class"
                    ),
                )
            })?;
            let band = Spectrum::of_class_in_band(class, (MIN_WAVELENGTH_M, resolved_min));
            measured.extend(std::iter::repeat_n(
                C::new(0.0, 0.0),
                band.wavenumbers.len(),
            ));
            wavenumbers.extend(band.wavenumbers);
            amplitudes.extend(band.amplitudes);
        }
        Ok(Self {
            measured,
            random: Spectrum {
                wavenumbers,
                amplitudes,
            },
            resolved,
            resolved_min_wavelength_m: resolved_min,
        })
    }

    pub fn wavenumbers(&self) -> &[f64] {
        &self.random.wavenumbers
    }

    /// The complex amplitudes of draw `stream` of `seed`: measured + random (one ChaCha8 stream
    /// for the error's phases, then the unresolved band's).
    pub fn phasors(&self, seed: u64, stream: u64) -> Vec<C> {
        self.random
            .profile(seed, stream)
            .phasors()
            .iter()
            .zip(&self.measured)
            .map(|(r, m)| r + m)
            .collect()
    }

    /// Draw `stream` of `seed` as a profile (its harmonics on [`Self::wavenumbers`]).
    pub fn profile(&self, seed: u64, stream: u64) -> Profile {
        Profile {
            harmonics: self
                .random
                .wavenumbers
                .iter()
                .zip(self.phasors(seed, stream))
                .map(|(&k, c)| Harmonic {
                    wavenumber_rad_m: k,
                    amplitude_m: c.norm(),
                    phase_rad: c.arg(),
                })
                .collect(),
            cross_level: Vec::new(),
        }
    }
}

/// The longest stretch [`sample_profile`] samples (m): about 200 periods of a synthetic profile.
pub const MAX_SAMPLED_LENGTH_M: f64 = 1e5;

/// The most samples [`sample_profile`] returns (about 160 MB of JSON).
pub const MAX_PROFILE_SAMPLES: usize = 10_000_000;

/// A synthetic profile sampled on a regular grid, with the samples' statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampledProfile {
    pub track_class: TrackClass,
    pub seed: u64,
    /// Sample positions 0, Δx, 2Δx, … ≤ the length (m).
    pub x_m: Vec<f64>,
    /// r(x) at those positions, positive downward (m).
    pub unevenness_m: Vec<f64>,
    /// The samples' standard deviation about their mean, with n − 1 (0 for one sample) (m).
    pub std_m: f64,
    /// σ of the class's PSD over the 1–30 m band, √∫S dk (m).
    pub psd_std_m: f64,
}

/// Profile 0 of `seed` for `class`, sampled every `spacing_m` from 0 to `length_m`.
pub fn sample_profile(
    class: TrackClass,
    seed: u64,
    length_m: f64,
    spacing_m: f64,
) -> Result<SampledProfile, InvalidInput> {
    let length = require_positive("length_m", length_m)?;
    if length > MAX_SAMPLED_LENGTH_M {
        return Err(InvalidInput::new(
            "length_m",
            format!("must be at most {MAX_SAMPLED_LENGTH_M} m (got {length})"),
        ));
    }
    let dx = require_positive("spacing_m", spacing_m)?;
    // Counted in floating point: a tiny spacing must not overflow the integer count.
    let count = (length / dx).floor() + 1.0;
    if count > MAX_PROFILE_SAMPLES as f64 {
        return Err(InvalidInput::new(
            "spacing_m",
            format!("the profile would exceed {MAX_PROFILE_SAMPLES} samples"),
        ));
    }
    let n = count as usize;
    let profile = Profile::synthetic(class, seed, 0);
    let x_m: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
    let r: Vec<f64> = x_m.iter().map(|&x| profile.at(x)).collect();
    let mean = r.iter().sum::<f64>() / n as f64;
    let std_m = if n > 1 {
        (r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    Ok(SampledProfile {
        track_class: class,
        seed,
        x_m,
        unevenness_m: r,
        std_m,
        psd_std_m: class.std_m(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(c: i64) -> TrackClass {
        TrackClass::parse("track_class", c).unwrap()
    }

    #[test]
    fn class_standard_deviations_match_the_model() {
        // docs/model.md §4: 15.9 mm (class 1), 3.79 mm (class 6), 0.625 mm (class 7) over 1–30 m.
        assert!((class_std(1).unwrap() * 1e3 - 15.9).abs() < 0.05);
        assert!((class_std(6).unwrap() * 1e3 - 3.79).abs() < 0.01);
        assert!((class_std(7).unwrap() * 1e3 - 0.625).abs() < 0.001);
        assert_eq!(class_std(8).unwrap(), 0.0);
        assert!(class_std(0).is_err() && class_std(9).is_err());
    }

    #[test]
    fn every_class_check_is_the_track_class_rule() {
        for c in 0..=10u8 {
            let rule = TrackClass::try_from(i64::from(c)).is_ok();
            assert_eq!(class_a(c).is_ok(), rule, "class_a({c})");
            assert_eq!(class_std(c).is_ok(), rule, "class_std({c})");
            assert_eq!(Spectrum::fra(c).is_ok(), rule, "Spectrum::fra({c})");
            let input = ProfileInput::Synthetic {
                track_class: c,
                seed: 0,
            };
            match Profile::from_input(&input) {
                Ok(_) => assert!(rule, "ProfileInput class {c}"),
                Err(e) => {
                    assert!(!rule, "ProfileInput class {c}");
                    assert_eq!(e.field, "profile.track_class");
                }
            }
        }
        assert_eq!(class_a(9).unwrap_err().field, "track_class");
    }

    #[test]
    fn the_same_seed_gives_the_same_profile_and_streams_differ() {
        let a = Profile::synthetic(class(3), 42, 0);
        let b = Profile::synthetic(class(3), 42, 0);
        let c = Profile::synthetic(class(3), 42, 1);
        assert_eq!(a, b);
        assert_ne!(a, c);
        // The streams' first values are pinned in tests/physics/golden.rs.
        let phases = random_phases(1, 0, 2);
        assert!(phases.iter().all(|p| (0.0..2.0 * PI).contains(p)));
    }

    #[test]
    fn measured_profile_recovers_a_sampled_harmonic() {
        // A 10 m harmonic of 1 mm sampled every 0.25 m over 200 m, starting at x = 7 m, even about
        // the record's centre (so removing the least-squares line removes nothing).
        let (k, start) = (2.0 * PI / 10.0, 7.0);
        let phi = -k * (start + 799.0 * 0.25 / 2.0);
        let samples: Vec<f64> = (0..800)
            .map(|i| 1e-3 * (k * (start + 0.25 * i as f64) + phi).cos())
            .collect();
        let p = Profile::measured(0.25, &samples, start, (1.0, 30.0)).unwrap();
        for x in [7.0, 20.3, 55.5] {
            assert!((p.at(x) - 1e-3 * (k * x + phi).cos()).abs() < 1e-9, "x={x}");
        }
    }

    #[test]
    fn a_sampled_profile_is_the_profile_at_the_grid_with_its_statistics() {
        let p = sample_profile(class(7), 3, 10.0, 0.5).unwrap();
        let truth = Profile::synthetic(class(7), 3, 0);
        assert_eq!(p.x_m.len(), 21);
        assert_eq!(p.x_m[20], 10.0);
        for (x, r) in p.x_m.iter().zip(&p.unevenness_m) {
            assert_eq!(*r, truth.at(*x));
        }
        // Two-pass σ by hand.
        let n = p.unevenness_m.len() as f64;
        let m = p.unevenness_m.iter().sum::<f64>() / n;
        let var = p
            .unevenness_m
            .iter()
            .map(|r| (r - m) * (r - m))
            .sum::<f64>()
            / (n - 1.0);
        assert!((p.std_m - var.sqrt()).abs() < 1e-15);
        assert_eq!(p.psd_std_m, class_std(7).unwrap());
        assert_eq!(sample_profile(class(7), 3, 0.3, 0.5).unwrap().std_m, 0.0);
        let field = |l: f64, dx: f64| sample_profile(class(7), 3, l, dx).unwrap_err().field;
        assert_eq!(field(MAX_SAMPLED_LENGTH_M * 1.01, 1.0), "length_m");
        assert_eq!(field(-1.0, 1.0), "length_m");
        assert_eq!(field(10.0, 0.0), "spacing_m");
        assert_eq!(field(MAX_SAMPLED_LENGTH_M, 1e-300), "spacing_m");
    }

    /// ∫ S_c dk over [k0, k1] in closed form: 1/((k² + a²)(k² + b²)) is
    /// (1/(k² + a²) − 1/(k² + b²))/(b² − a²), whose antiderivative is
    /// (atan(k/a)/a − atan(k/b)/b)/(b² − a²).
    fn cross_level_variance_closed_form(a_c: f64, k0: f64, k1: f64) -> f64 {
        let (a, b) = (CROSS_LEVEL_OMEGA_C, CROSS_LEVEL_OMEGA_S);
        let prim = |k: f64| ((k / a).atan() / a - (k / b).atan() / b) / (b * b - a * a);
        1e-4 * a_c * a * a * (prim(k1) - prim(k0))
    }

    #[test]
    fn cross_level_standard_deviations_match_the_model() {
        // docs/model.md §9 "Cross-level": 8.95 mm (class 1), 2.13 mm (class 6), 0.352 mm
        // (class 7) over 1–30 m, to the printed digits; class 8 has none.
        let (k0, k1) = (2.0 * PI / MAX_WAVELENGTH_M, 2.0 * PI / MIN_WAVELENGTH_M);
        for (c, printed, half_digit) in [(1, 8.95, 0.005), (6, 2.13, 0.005), (7, 0.352, 0.0005)] {
            let tc = class(c);
            let sigma = tc.cross_level_std_m();
            assert!(
                (sigma * 1e3 - printed).abs() < half_digit,
                "class {c}: {sigma}"
            );
            // Simpson against the closed form.
            let exact = cross_level_variance_closed_form(tc.cross_level_a(), k0, k1).sqrt();
            assert!(
                (sigma - exact).abs() < 1e-9 * exact,
                "class {c}: {sigma} vs {exact}"
            );
            // The harmonic grid's Σ a²/2 against the PSD's integral.
            let grid = Spectrum::cross_level_of_class(tc);
            let var: f64 = grid.amplitudes.iter().map(|a| a * a / 2.0).sum();
            assert!(
                (var.sqrt() / sigma - 1.0).abs() < 0.01,
                "class {c}: {}",
                var.sqrt()
            );
        }
        assert_eq!(class(8).cross_level_std_m(), 0.0);
        assert_eq!(class(8).cross_level_a(), 0.0);
        // A_c scales with A: class 6 is the FRA's 0.0339 cm²·rad/m.
        assert_eq!(class(6).cross_level_a(), 0.0339);
        assert!((class(1).cross_level_a() - 0.0339 * 660.079 / 37.505).abs() < 1e-15);
    }

    #[test]
    fn the_cross_level_spectrum_is_on_the_vertical_grid() {
        for c in TrackClass::all() {
            for band in [
                (MIN_WAVELENGTH_M, MAX_WAVELENGTH_M),
                (1.0, 7.3),
                (0.4, 0.45),
            ] {
                let r = Spectrum::of_class_in_band(c, band);
                let x = Spectrum::cross_level_of_class_in_band(c, band);
                assert_eq!(r.wavenumbers, x.wavenumbers, "class {c} band {band:?}");
                let dk = (2.0 * PI / band.0 - 2.0 * PI / band.1) / x.wavenumbers.len() as f64;
                for (&k, &a) in x.wavenumbers.iter().zip(&x.amplitudes) {
                    let want = (2.0 * cross_level_psd(k, c.cross_level_a()) * dk).sqrt();
                    assert!((a - want).abs() <= 1e-12 * want, "class {c} k {k}");
                }
            }
            assert_eq!(
                Spectrum::of_class(c).wavenumbers,
                Spectrum::cross_level_of_class(c).wavenumbers
            );
        }
    }

    #[test]
    fn synthetic_cross_level_has_the_class_variance_and_is_independent_of_r() {
        // c(17 m) over 10,000 indices of one seed: σ within 4 standard errors σ/√(2n) (2.8 %),
        // mean within 4σ/√n, and its correlation with r(17 m) within 4/√n of 0.
        let n = 10_000;
        let tc = class(6);
        let x = 17.0;
        let (mut cs, mut rs) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n as u64 {
            let p = Profile::synthetic(tc, 9, i);
            cs.push(p.cross_level_at(x));
            rs.push(p.at(x));
        }
        let nf = n as f64;
        let mean = |v: &[f64]| v.iter().sum::<f64>() / nf;
        let (mc, mr) = (mean(&cs), mean(&rs));
        let var = |v: &[f64], m: f64| v.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (nf - 1.0);
        let (sc, sr) = (var(&cs, mc).sqrt(), var(&rs, mr).sqrt());
        let sigma = tc.cross_level_std_m();
        assert!(
            (sc / sigma - 1.0).abs() < 4.0 / (2.0 * nf).sqrt(),
            "{sc} vs {sigma}"
        );
        assert!(mc.abs() < 4.0 * sigma / nf.sqrt(), "{mc}");
        let cov = cs
            .iter()
            .zip(&rs)
            .map(|(c, r)| (c - mc) * (r - mr))
            .sum::<f64>()
            / (nf - 1.0);
        let rho = cov / (sc * sr);
        assert!(rho.abs() < 4.0 / nf.sqrt(), "{rho}");
    }

    #[test]
    fn a_synthetic_profile_keeps_r_and_adds_its_own_cross_level() {
        for (c, seed, index) in [(7, 1, 0), (3, 42, 5), (1, 7, 1 << 42)] {
            let tc = class(c);
            let p = Profile::synthetic(tc, seed, index);
            let r_only = Spectrum::of_class(tc).profile(seed, index);
            // r bit for bit as before (tests/physics/golden.rs pins its phases).
            assert_eq!(p.harmonics, r_only.harmonics);
            assert!(r_only.cross_level.is_empty());
            let n = p.harmonics.len();
            let r_phases = random_phases(seed, index, n);
            let phases_of =
                |list: &[Harmonic]| -> Vec<f64> { list.iter().map(|h| h.phase_rad).collect() };
            assert_eq!(phases_of(&p.harmonics), r_phases);
            let c_phases = phases_of(&p.cross_level);
            assert_eq!(
                c_phases,
                random_phases(seed, index + CROSS_LEVEL_STREAM, n),
                "class {c}"
            );
            assert!(c_phases.iter().zip(&r_phases).all(|(a, b)| a != b));
            // Same wavenumbers as r, the cross-level's amplitudes.
            let grid = Spectrum::cross_level_of_class(tc);
            for ((h, &k), &a) in p
                .cross_level
                .iter()
                .zip(&grid.wavenumbers)
                .zip(&grid.amplitudes)
            {
                assert_eq!((h.wavenumber_rad_m, h.amplitude_m), (k, a));
            }
            // Reproducible, index by index; the phasors for a measured r are the same draw.
            assert_eq!(Profile::synthetic(tc, seed, index), p);
            assert_ne!(
                Profile::synthetic(tc, seed, index + 1).cross_level,
                p.cross_level
            );
            assert_eq!(
                cross_level_phasors_of(tc, seed, index),
                p.cross_level_phasors()
            );
        }
        // Class 8: no cross-level (its phasors on the class grid are all zero).
        let smooth = Profile::synthetic(class(8), 1, 0);
        assert!(smooth.cross_level.is_empty());
        assert_eq!(smooth.cross_level_at(3.0), 0.0);
        let zeros = cross_level_phasors_of(class(8), 1, 0);
        assert_eq!(zeros.len(), smooth.harmonics.len());
        assert!(zeros.iter().all(|c| c.norm() == 0.0));
        // The synthetic document draws both.
        let doc: ProfileInput = serde_json::from_str(r#"{"track_class": 7, "seed": 1}"#).unwrap();
        let p = Profile::from_input(&doc).unwrap();
        assert_eq!(p, Profile::synthetic(class(7), 1, 0));
        assert!(!p.cross_level.is_empty());
    }

    #[test]
    fn profile_documents_carry_the_cross_level() {
        let parse = |json: &str| -> ProfileInput { serde_json::from_str(json).unwrap() };
        // Cross-level alone.
        let doc = parse(
            r#"{"harmonics": [], "cross_level_harmonics":
                [{"wavelength_m": 0.5, "amplitude_m": 0.001, "phase_rad": 0.3}]}"#,
        );
        let p = Profile::from_input(&doc).unwrap();
        assert!(p.harmonics.is_empty());
        for x in [0.0, 1.1, 7.25] {
            assert_eq!(p.at(x), 0.0);
            let want = 0.001 * (4.0 * PI * x + 0.3).cos();
            assert!((p.cross_level_at(x) - want).abs() < 1e-15, "x={x}");
        }
        assert_eq!(p.max_wavenumber(), 4.0 * PI);
        assert_eq!(p.cross_level_phasors().len(), 1);
        // Both empty, or r empty without a cross-level: refused naming profile.harmonics.
        for json in [
            r#"{"harmonics": []}"#,
            r#"{"harmonics": [], "cross_level_harmonics": []}"#,
        ] {
            let e = Profile::from_input(&parse(json)).unwrap_err();
            assert_eq!(e.field, "profile.harmonics", "{json}");
        }
        // A bad cross-level harmonic names its field.
        let good = r#"{"wavelength_m": 10.0, "amplitude_m": 0.001}"#;
        for (bad, field) in [
            (
                r#"{"wavelength_m": 0.01, "amplitude_m": 0.001}"#,
                "profile.cross_level_harmonics[1].wavelength_m",
            ),
            (
                r#"{"wavelength_m": 3.0, "amplitude_m": 0.2}"#,
                "profile.cross_level_harmonics[1].amplitude_m",
            ),
            (
                r#"{"wavelength_m": -3.0, "amplitude_m": 0.001}"#,
                "profile.cross_level_harmonics[1].wavelength_m",
            ),
        ] {
            let json =
                format!(r#"{{"harmonics": [{good}], "cross_level_harmonics": [{good}, {bad}]}}"#);
            let e = Profile::from_input(&parse(&json)).unwrap_err();
            assert_eq!(e.field, field, "{json}");
        }
        let many = vec![
            HarmonicInput {
                wavelength_m: 10.0,
                amplitude_m: 0.0,
                phase_rad: 0.0,
            };
            MAX_HARMONICS + 1
        ];
        let e = Profile::from_harmonic_lists(&many[..1], &many).unwrap_err();
        assert_eq!(e.field, "profile.cross_level_harmonics");
        // A measured cross-level: a 10 m harmonic in c, none in r's flat record.
        let (k, start, n) = (2.0 * PI / 10.0, 7.0, 800);
        let phi = -k * (start + (n - 1) as f64 * 0.25 / 2.0);
        let c: Vec<f64> = (0..n)
            .map(|i| 1e-3 * (k * (start + 0.25 * i as f64) + phi).cos())
            .collect();
        let r = vec![0.0; n];
        let measured = |c: &[f64]| {
            serde_json::json!({"spacing_m": 0.25, "unevenness_m": r, "start_m": start,
                               "cross_level_m": c})
            .to_string()
        };
        let p = Profile::from_input(&parse(&measured(&c))).unwrap();
        assert!(p.harmonics.is_empty());
        for x in [7.0, 20.3, 55.5] {
            let want = 1e-3 * (k * x + phi).cos();
            assert!((p.cross_level_at(x) - want).abs() < 1e-9, "x={x}");
        }
        // Of the wrong length, or with a bad sample: refused naming profile.cross_level_m.
        let e = Profile::from_input(&parse(&measured(&c[..n - 1]))).unwrap_err();
        assert_eq!(e.field, "profile.cross_level_m");
        let mut spike = c.clone();
        spike[3] = 0.6;
        let e = Profile::from_input(&parse(&measured(&spike))).unwrap_err();
        assert_eq!(e.field, "profile.cross_level_m[3]");
        // Without cross_level_m a flat record is refused as before.
        let flat = serde_json::json!({"spacing_m": 0.25, "unevenness_m": r}).to_string();
        let e = Profile::from_input(&parse(&flat)).unwrap_err();
        assert_eq!(e.field, "profile.unevenness_m");
    }

    #[test]
    fn normal_deviates_have_the_standard_normal_moments() {
        // 10⁵ deviates: mean 0 (σ/√n = 0.0032), variance 1 (√(2/n) = 0.0045), P(|z| < 1) =
        // 0.6827 (√(p(1−p)/n) = 0.0015), P(|z| < 2) = 0.9545; bounds at four standard errors.
        let n = 100_000;
        let mut s = UniformStream::new(11, 3);
        let z: Vec<f64> = (0..n).map(|_| s.next_normal()).collect();
        let nf = n as f64;
        let mean = z.iter().sum::<f64>() / nf;
        let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (nf - 1.0);
        let within = |k: f64| z.iter().filter(|v| v.abs() < k).count() as f64 / nf;
        assert!(mean.abs() < 0.013, "{mean}");
        assert!((var - 1.0).abs() < 0.018, "{var}");
        assert!((within(1.0) - 0.6827).abs() < 0.006, "{}", within(1.0));
        assert!((within(2.0) - 0.9545).abs() < 0.0027, "{}", within(2.0));
    }
}
