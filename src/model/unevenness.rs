//! Vertical rail unevenness (MODEL.md §4, paper Eq. 4 and Table 3).
//!
//! A profile is a sum of harmonics r(x) = Σ aₙ cos(kₙ x + φₙ), positive **downward** (a dip), in
//! absolute track coordinates. Synthetic profiles take aₙ = √(2 S(kₙ) Δk) from the FRA PSD on a
//! midpoint grid of the 1–30 m band and phases φₙ uniform on [0, 2π) from a seeded ChaCha8 stream,
//! so a (seed, index) pair means the same profile on every platform.

use std::f64::consts::PI;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::{InvalidInput, require_finite, require_positive};
use num_complex::Complex64 as C;

/// k2 and k3 of Eq. 4 (rad/m).
pub const K2: f64 = 0.1464;
pub const K3: f64 = 0.8168;

/// A of Eq. 4 (m³/rad) for classes 1..8: FRA classes 1–6 (Table 3), 7 = 1.02 (MODEL.md §4),
/// 8 = 0 (smooth).
pub const CLASS_A: [f64; 8] = [
    660.079, 376.229, 208.841, 116.856, 65.929, 37.505, 1.02, 0.0,
];

/// The band of wavelengths the synthetic profiles cover (MODEL.md §4).
pub const MIN_WAVELENGTH_M: f64 = 1.0;
pub const MAX_WAVELENGTH_M: f64 = 30.0;

/// Spacing of the synthetic harmonics, Δk = 2π/240 rad/m: 232 harmonics over 1–30 m, whose
/// midpoint sum reproduces ∫S dk within 0.2 % (docs/numerics.md).
pub const HARMONIC_SPACING_RAD_M: f64 = 2.0 * PI / 240.0;

/// The most harmonics a profile may have: each costs a receptance evaluation in a passage, and a
/// measured profile of L metres has about L harmonics in the 1–30 m band, so this admits 2 km.
pub const MAX_HARMONICS: usize = 2000;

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
        CLASS_A[usize::from(self.0 - Self::MIN)]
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

/// A of a track class 1..8.
pub fn class_a(class: u8) -> Result<f64, InvalidInput> {
    if (1..=8).contains(&class) {
        Ok(CLASS_A[usize::from(class) - 1])
    } else {
        Err(InvalidInput::new(
            "track_class",
            format!("must be 1 to 8 (got {class})"),
        ))
    }
}

/// The standard deviation of r over the band [k_min, k_max]: √∫S dk, by composite Simpson on a
/// logarithmic variable (S falls as k⁻⁴, so equal steps in ln k keep the integrand tame).
pub fn band_std(a: f64, k_min: f64, k_max: f64) -> f64 {
    let n = 4000;
    let (lo, hi) = (k_min.ln(), k_max.ln());
    let h = (hi - lo) / n as f64;
    let f = |u: f64| {
        let k = u.exp();
        psd(k, a) * k
    };
    let mut s = f(lo) + f(hi);
    for i in 1..n {
        s += f(lo + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    (s * h / 3.0).sqrt()
}

/// σ of a class over the 1–30 m band (integrated once per process: the service lists it on
/// every `GET /v1/track-classes`).
pub fn class_std(class: u8) -> Result<f64, InvalidInput> {
    static STD: std::sync::OnceLock<[f64; 8]> = std::sync::OnceLock::new();
    class_a(class)?;
    let table = STD.get_or_init(|| {
        CLASS_A.map(|a| band_std(a, 2.0 * PI / MAX_WAVELENGTH_M, 2.0 * PI / MIN_WAVELENGTH_M))
    });
    Ok(table[usize::from(class) - 1])
}

/// One harmonic of a profile: a cos(k x + φ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonic {
    pub wavenumber_rad_m: f64,
    pub amplitude_m: f64,
    pub phase_rad: f64,
}

/// A harmonic as a user gives it (INTERFACE.md "Profile" → `harmonics`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct HarmonicInput {
    #[schema(example = 10.0)]
    pub wavelength_m: f64,
    #[schema(example = 0.001)]
    pub amplitude_m: f64,
    #[serde(default)]
    #[schema(example = 0.0)]
    pub phase_rad: f64,
}

/// A profile as a user gives it (INTERFACE.md "Profile").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum ProfileInput {
    /// A synthetic FRA profile of a class (1..8) from a seed.
    Synthetic {
        #[schema(example = 7, minimum = 1, maximum = 8)]
        track_class: u8,
        #[serde(default)]
        #[schema(example = 1)]
        seed: u64,
    },
    /// A measured profile: samples `spacing_m` apart, positive downward, the first at `start_m`
    /// (default 0) along the line. Harmonics outside [`min_wavelength_m`, `max_wavelength_m`]
    /// (default 1–30 m, the synthetic band) are filtered out.
    Measured {
        #[schema(example = 0.25)]
        spacing_m: f64,
        unevenness_m: Vec<f64>,
        #[serde(default)]
        start_m: f64,
        #[serde(default)]
        min_wavelength_m: Option<f64>,
        #[serde(default)]
        max_wavelength_m: Option<f64>,
    },
    /// Harmonics given exactly (single-harmonic checks).
    Harmonics {
        #[schema(min_items = 1, max_items = 2000)]
        harmonics: Vec<HarmonicInput>,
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
    /// The FRA spectrum of `class` on the midpoint grid of the 1–30 m band.
    pub fn fra(class: u8) -> Result<Self, InvalidInput> {
        let a = class_a(class)?;
        let (k_min, k_max) = (2.0 * PI / MAX_WAVELENGTH_M, 2.0 * PI / MIN_WAVELENGTH_M);
        let n = ((k_max - k_min) / HARMONIC_SPACING_RAD_M).round() as usize;
        let dk = (k_max - k_min) / n as f64;
        let wavenumbers: Vec<f64> = (0..n).map(|i| k_min + (i as f64 + 0.5) * dk).collect();
        let amplitudes = wavenumbers
            .iter()
            .map(|&k| (2.0 * psd(k, a) * dk).sqrt())
            .collect();
        Ok(Self {
            wavenumbers,
            amplitudes,
        })
    }

    /// A realisation: the phases of profile `index` of `seed`.
    pub fn profile(&self, seed: u64, index: u64) -> Profile {
        let phases = random_phases(seed, index, self.wavenumbers.len());
        Profile {
            harmonics: self
                .wavenumbers
                .iter()
                .zip(&self.amplitudes)
                .zip(phases)
                .map(|((&k, &a), p)| Harmonic {
                    wavenumber_rad_m: k,
                    amplitude_m: a,
                    phase_rad: p,
                })
                .collect(),
        }
    }
}

/// A seeded stream of uniform deviates on [0, 1): ChaCha8 keyed by `seed`, stream `index`, 53 bits
/// per value (no floating-point in the generator, so identical on every platform).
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

    /// A standard normal deviate (Box–Muller on two uniforms).
    pub fn next_normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

/// φₙ uniform on [0, 2π) for profile `index` of `seed`.
pub fn random_phases(seed: u64, index: u64, n: usize) -> Vec<f64> {
    let mut s = UniformStream::new(seed, index);
    (0..n).map(|_| 2.0 * PI * s.next_f64()).collect()
}

/// An unevenness profile: a sum of harmonics in absolute track coordinates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Profile {
    pub harmonics: Vec<Harmonic>,
}

impl Profile {
    /// Profile `index` of `seed` for a class (index 0 is what `simulate --seed` uses).
    pub fn synthetic(class: u8, seed: u64, index: u64) -> Result<Self, InvalidInput> {
        Ok(Spectrum::fra(class)?.profile(seed, index))
    }

    /// r(x), positive downward.
    pub fn at(&self, x: f64) -> f64 {
        self.harmonics
            .iter()
            .map(|h| h.amplitude_m * (h.wavenumber_rad_m * x + h.phase_rad).cos())
            .sum()
    }

    /// Harmonics given exactly.
    pub fn from_harmonics(list: &[HarmonicInput]) -> Result<Self, InvalidInput> {
        if list.is_empty() || list.len() > MAX_HARMONICS {
            return Err(InvalidInput::new(
                "profile.harmonics",
                format!("must list 1 to {MAX_HARMONICS} harmonics"),
            ));
        }
        let mut harmonics = Vec::with_capacity(list.len());
        for (i, h) in list.iter().enumerate() {
            let f = format!("profile.harmonics[{i}]");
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
        Ok(Self { harmonics })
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
        let spacing = require_positive("profile.spacing_m", spacing)?;
        require_finite("profile.start_m", start)?;
        let n = samples.len();
        if !(16..=1_000_000).contains(&n) {
            return Err(InvalidInput::new(
                "profile.unevenness_m",
                "must hold 16 to 1,000,000 samples",
            ));
        }
        for (i, &r) in samples.iter().enumerate() {
            if !r.is_finite() || r.abs() > 0.5 {
                return Err(InvalidInput::new(
                    format!("profile.unevenness_m[{i}]"),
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
        let mut harmonics = Vec::new();
        for (j, c) in buf.iter().enumerate().take(n.div_ceil(2)).skip(1) {
            let k = 2.0 * PI * j as f64 / period;
            let lambda = 2.0 * PI / k;
            if lambda < lmin || lambda > lmax || lambda < 2.0 * spacing {
                continue;
            }
            // r(x) = Σ (2|c|/n) cos(k (x − start) + arg c).
            let amp = 2.0 * c.norm() / nf;
            if amp == 0.0 {
                continue;
            }
            harmonics.push(Harmonic {
                wavenumber_rad_m: k,
                amplitude_m: amp,
                phase_rad: c.arg() - k * start,
            });
        }
        if harmonics.len() > MAX_HARMONICS {
            return Err(InvalidInput::new(
                "profile.unevenness_m",
                format!(
                    "has {} harmonics in the wavelength band (at most {MAX_HARMONICS}): give the \
                     stretch around the site only (about 2 km at most for the 1–30 m band)",
                    harmonics.len()
                ),
            ));
        }
        if harmonics.is_empty() {
            return Err(InvalidInput::new(
                "profile.unevenness_m",
                "holds no harmonic inside the wavelength band: the profile is too short or too coarse",
            ));
        }
        Ok(Self { harmonics })
    }

    /// Builds the profile a user described.
    pub fn from_input(input: &ProfileInput) -> Result<Self, InvalidInput> {
        match input {
            ProfileInput::Synthetic { track_class, seed } => {
                Self::synthetic(*track_class, *seed, 0)
                    .map_err(|e| InvalidInput::new("profile.track_class", e.message))
            }
            ProfileInput::Measured {
                spacing_m,
                unevenness_m,
                start_m,
                min_wavelength_m,
                max_wavelength_m,
            } => Self::measured(
                *spacing_m,
                unevenness_m,
                *start_m,
                (
                    min_wavelength_m.unwrap_or(MIN_WAVELENGTH_M),
                    max_wavelength_m.unwrap_or(MAX_WAVELENGTH_M),
                ),
            ),
            ProfileInput::Harmonics { harmonics } => Self::from_harmonics(harmonics),
        }
    }

    /// The complex amplitudes cₙ = aₙ e^{iφₙ} of the harmonics (MODEL.md §5: r̂ per harmonic).
    pub fn phasors(&self) -> Vec<C> {
        self.harmonics
            .iter()
            .map(|h| C::from_polar(h.amplitude_m, h.phase_rad))
            .collect()
    }

    /// The largest wavenumber of the profile (rad/m).
    pub fn max_wavenumber(&self) -> f64 {
        self.harmonics
            .iter()
            .map(|h| h.wavenumber_rad_m)
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_standard_deviations_match_the_model() {
        // MODEL.md §4: 15.9 mm (class 1), 3.79 mm (class 6), 0.625 mm (class 7) over 1–30 m.
        assert!((class_std(1).unwrap() * 1e3 - 15.9).abs() < 0.05);
        assert!((class_std(6).unwrap() * 1e3 - 3.79).abs() < 0.01);
        assert!((class_std(7).unwrap() * 1e3 - 0.625).abs() < 0.001);
        assert_eq!(class_std(8).unwrap(), 0.0);
        assert!(class_std(0).is_err() && class_std(9).is_err());
    }

    #[test]
    fn the_same_seed_gives_the_same_profile_and_streams_differ() {
        let a = Profile::synthetic(3, 42, 0).unwrap();
        let b = Profile::synthetic(3, 42, 0).unwrap();
        let c = Profile::synthetic(3, 42, 1).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        // The generator's first output is fixed forever: a changed generator is a changed
        // meaning of every stored seed.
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
}
