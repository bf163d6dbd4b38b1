//! Phase 2, the Monte Carlo calibration (docs/model.md §7.2, paper §5.1–5.2 and Eq. 8).
//!
//! N profiles of the track class at the measured speed; for each, the calibration vehicle's
//! P_dyn at the site (the mean of its pair readings). The receptances depend on the speed and the
//! spectrum, never on the phases, so they are computed once ([`PassageSetup`], [`ReadingModel`])
//! and each profile costs one complex multiply–add per harmonic and reading. Profiles run in
//! parallel (rayon) and each is a pure function of (seed, index), so the result is bit-identical
//! whatever the thread count.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Progress, WimError, unrecorded_generator};
use crate::discrete::{discrete_p_dyn, discrete_track, start_forces, two_rail_start_forces};
use num_complex::Complex64 as C;
use railwim_model::InvalidInput;
use railwim_model::discrete::DiscreteTrack;
pub use railwim_model::discrete::{ContactLaw, EngineChoice, Support};
use railwim_model::interaction::PassageSetup;
use railwim_model::rails::{Rail, TwoRailSetup};
use railwim_model::site::{Rails, ReadingModel, Site, SiteInput};
use railwim_model::track::{Track, TrackInput};
use railwim_model::train::{Direction, Train};
use railwim_model::unevenness::{
    GENERATOR, Harmonic, Profile, Spectrum, TrackClass, UncertainProfile, cross_level_stream,
};
use railwim_model::variant::variant_name;
use railwim_model::vehicle::{LoadedVehicle, MOVING_MASS_KG, MOVING_MASS_LOAD_N, Vehicle};
use railwim_model::warning::{Warning, WarningCode};

use super::site::{MeasuredProfile, SiteDocument};

/// The largest calibration accepted.
pub const MAX_PROFILES: u32 = 10_000;
pub const DEFAULT_PROFILES: u32 = 50;

pub use super::stats::{mean, sample_covariance, sample_std};

/// Which vehicle the calibration runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", value(rename_all = "kebab-case"))]
pub enum CalibrationMethod {
    /// The paper's single wheelset, M_s = 2003 kg, Q = 195 kN; estimates scale by M_r/M_s.
    MovingMass,
    /// The train type's own multibody model, axle by axle (M_r/M_s = 1). The default: the moving
    /// mass under-covers real trains (docs/model.md §8, docs/validation.md "Coverage").
    #[default]
    Vehicle,
}

impl CalibrationMethod {
    /// The name as JSON spells it: serde's.
    pub fn as_str(self) -> &'static str {
        variant_name(&self)
    }
}

/// A calibration to run; the train type's vehicle is already resolved.
#[derive(Debug, Clone)]
pub struct CalibrationSpec {
    /// The train type (its name goes into the result; `vehicle` method runs it).
    pub vehicle: Vehicle,
    pub axle_loads_n: Option<Vec<f64>>,
    pub track_class: TrackClass,
    pub speed_mps: f64,
    pub profiles: u32,
    pub seed: u64,
    pub method: CalibrationMethod,
    pub site: SiteInput,
    pub track: TrackInput,
    /// The engine the profiles run through: continuous support (the frequency–wavenumber
    /// engine) or discrete (the time-domain engine over sleepers, docs/model.md §11).
    pub engine: EngineChoice,
}

/// A calibration (docs/interface.md `calibrate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct Calibration {
    pub method: CalibrationMethod,
    /// The train type the calibration is for.
    #[cfg_attr(feature = "schema", schema(example = "alfa-pendular"))]
    pub vehicle: String,
    #[cfg_attr(feature = "schema", schema(example = 40.0))]
    pub speed_mps: f64,
    #[cfg_attr(feature = "schema", schema(example = 7))]
    pub track_class: u8,
    #[cfg_attr(feature = "schema", schema(example = 50))]
    pub profiles: u32,
    #[serde(default)]
    pub seed: u64,
    /// The random streams' generator the seed's profiles were drawn with
    /// (`model::unevenness::GENERATOR`): the same seed means the same profiles only for the same
    /// generator. "unrecorded" in calibrations stored before it was recorded.
    #[serde(default = "unrecorded_generator")]
    #[cfg_attr(feature = "schema", schema(example = "chacha8-rand_distr0.6"))]
    pub generator: String,
    /// M_s per axle of the calibration vehicle (kg).
    pub unsprung_mass_kg: Vec<f64>,
    /// Q per axle of the calibration vehicle (N).
    pub static_n: Vec<f64>,
    /// Q_i,mean per axle (N).
    pub mean_n: Vec<f64>,
    /// Std_Qi per axle, n − 1 divisor (N).
    pub std_n: Vec<f64>,
    /// P_dyn,s = Q_i,mean − Q per axle (N), Eq. 8.
    pub p_dyn_n: Vec<f64>,
    /// P_dyn of every profile: samples_n[axle][profile] (N).
    pub samples_n: Vec<Vec<f64>>,
    /// M_r per axle of the train type (kg), used when a passage does not carry its own.
    #[serde(default)]
    pub train_unsprung_mass_kg: Vec<f64>,
    #[serde(default)]
    pub site: SiteInput,
    #[serde(default)]
    pub critical_speed_mps: f64,
    #[serde(default)]
    pub warnings: Vec<Warning>,
    /// The train type's axle positions from the leading axle (m): what a passage's axle spacings
    /// are matched against (docs/model.md §8). Absent in calibrations stored before it was
    /// recorded; those are matched by axle count only, with a warning.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axle_positions_m: Option<Vec<f64>>,
    /// Where the profiles came from: `class` (synthetic, the spread over sites) or `measured`
    /// (the site's record and its error: the spread at that site). `class` in calibrations
    /// stored before it was recorded.
    #[serde(default)]
    pub profile_source: ProfileSourceKind,
    /// At a two-rail site (docs/model.md §9): each wheel's statistics, drawn with the cross-level
    /// on the same profiles. The per-axle fields are then the two wheels' sums, profile by
    /// profile (exactly a lumped calibration's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheels: Option<WheelCalibration>,
    /// The support its profiles ran on: `discrete` (sleepers, the time-domain engine of
    /// docs/model.md §11); absent: `continuous` (docs/model.md §1, the frequency–wavenumber
    /// engine), as every calibration stored before discrete support existed reads.
    #[serde(default, skip_serializing_if = "Support::is_continuous")]
    pub support: Support,
    /// The contact law of a discrete-support calibration; absent on continuous support (linear).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactLaw>,
}

/// One rail's wheels in a calibration: the per-axle fields of a calibration, wheel by wheel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct WheelStats {
    /// Q_w per axle: the static wheel load (N).
    pub static_n: Vec<f64>,
    pub mean_n: Vec<f64>,
    /// n − 1 divisor (N).
    pub std_n: Vec<f64>,
    /// mean − static (N).
    pub p_dyn_n: Vec<f64>,
    /// samples_n[axle][profile] (N), on the same profiles as the other rail's.
    pub samples_n: Vec<Vec<f64>>,
}

/// The wheels of a two-rail calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct WheelCalibration {
    pub left: WheelStats,
    pub right: WheelStats,
    /// The train type's running gears (bogies, or single axles), each as its axle indices: what
    /// an estimate sums the side-to-side difference of a running gear over.
    pub running_gears: Vec<Vec<usize>>,
}

impl WheelCalibration {
    pub fn get(&self, rail: Rail) -> &WheelStats {
        match rail {
            Rail::Left => &self.left,
            Rail::Right => &self.right,
        }
    }
}

/// Draw i of a site calibration uses stream `SITE_STREAM_OFFSET + i`, so it never shares phases
/// with a class calibration's profiles (streams below `MAX_PROFILES`) or a coverage study's
/// trials and loads (`wim::coverage`, from 2⁴⁰).
pub const SITE_STREAM_OFFSET: u64 = 1 << 42;

/// Where a calibration's profiles come from (docs/model.md §8 "One site has one profile").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", value(rename_all = "kebab-case"))]
pub enum ProfileSourceKind {
    /// Whole synthetic profiles of the track class: the spread over sites (docs/model.md §7.2).
    #[default]
    Class,
    /// The site's measured profile plus draws of its measurement error and of the wavelengths the
    /// recording car does not resolve: the spread at this site.
    Measured,
}

impl ProfileSourceKind {
    /// The name as JSON spells it: serde's.
    pub fn as_str(self) -> &'static str {
        variant_name(&self)
    }
}

/// The profiles of a calibration: synthetic ones of the spec's class, or a site's measured one.
#[derive(Debug, Clone, PartialEq)]
pub enum ProfileSource {
    Class,
    Measured {
        profile: MeasuredProfile,
        /// The site's track class: the unresolved band's PSD, and must be the spec's if given.
        track_class: Option<TrackClass>,
    },
}

impl ProfileSource {
    /// The source `kind` asks for at `site`; omitted: `measured` when the site has a measured
    /// profile, else `class`. `measured` at a site without one is refused naming `field`.
    pub fn of_site(
        field: &str,
        kind: Option<ProfileSourceKind>,
        site: &SiteDocument,
    ) -> Result<Self, InvalidInput> {
        let kind = kind.unwrap_or(if site.measured_profile.is_some() {
            ProfileSourceKind::Measured
        } else {
            ProfileSourceKind::Class
        });
        match (kind, &site.measured_profile) {
            (ProfileSourceKind::Class, _) => Ok(Self::Class),
            // An exact record would give intervals of no width, whatever the cut-off ends of the
            // record and the unresolved wavelengths leave: refused, not answered.
            (ProfileSourceKind::Measured, Some(m)) if m.std_error_m <= 0.0 => {
                Err(InvalidInput::new(
                    "measured_profile.std_error_m",
                    "must be greater than 0 for a site calibration: give the recording car's \
                     per-sample error (an exact record would give intervals of no width)",
                ))
            }
            (ProfileSourceKind::Measured, Some(m)) => Ok(Self::Measured {
                profile: m.clone(),
                track_class: site.track_class,
            }),
            (ProfileSourceKind::Measured, None) => Err(InvalidInput::new(
                field,
                format!(
                    "is `measured` but the site {:?} has no measured_profile",
                    site.name
                ),
            )),
        }
    }

    pub fn kind(&self) -> ProfileSourceKind {
        match self {
            Self::Class => ProfileSourceKind::Class,
            Self::Measured { .. } => ProfileSourceKind::Measured,
        }
    }
}

/// A site calibration's record should reach this far beyond the gauge pairs on either side, or the
/// calibration warns: beyond the record the draws repeat it, and a lightly damped vehicle
/// remembers the long wavelengths of hundreds of metres (measured: the wagon at 20 m/s on class 7
/// keeps an RMS bias of 3.6 kN over ±40 m records, 0.5 kN over ±200 m, 38 N over ±500 m;
/// docs/validation.md "Site calibration").
pub const MEASURED_MARGIN_M: f64 = 500.0;

/// The wavenumbers, amplitudes and receptances of a calibration, shared by all its profiles.
pub struct CalibrationModel {
    /// The random part of every profile: a class's spectrum (class source), or the measurement
    /// error's and the unresolved band's (measured source). The set-up is on its wavenumbers.
    pub spectrum: Spectrum,
    /// The passage set-up and reading model of the lumped site's reading. At a two-rail site
    /// (`rails`), the left rail's view and reading model: the calibration reads both rails
    /// through `rails`, never through these.
    pub setup: PassageSetup,
    pub readings: ReadingModel,
    /// At a two-rail site: the two-rail set-up and each rail's reading model.
    pub rails: Option<RailModel>,
    pub vehicle: LoadedVehicle,
    pub track: Track,
    pub site: Site,
    /// The fixed part of every profile (a site's measured harmonics) and the streams' offset.
    fixed: Option<Vec<C>>,
    stream_offset: u64,
    warnings: Vec<Warning>,
    /// On discrete support: the track over sleepers each profile runs through.
    discrete: Option<(DiscreteTrack, EngineChoice)>,
}

impl CalibrationModel {
    /// Builds the calibration vehicle's passage set-up (the expensive, phase-free part) for
    /// profiles of the spec's class.
    pub fn new(spec: &CalibrationSpec) -> Result<Self, InvalidInput> {
        Self::with_source(spec, &ProfileSource::Class)
    }

    /// The same for profiles from `source`. A measured source's set-up is on the record's own
    /// grid (every harmonic of the resolved band) and the unresolved band's midpoint grid: built
    /// once, then each draw is still one multiply–add per harmonic and reading.
    pub fn with_source(
        spec: &CalibrationSpec,
        source: &ProfileSource,
    ) -> Result<Self, InvalidInput> {
        validate(spec)?;
        let track = Track::from_input(&spec.track).map_err(|e| e.within("track"))?;
        let site = Site::from_input(&spec.site)?;
        let vehicle = match spec.method {
            CalibrationMethod::MovingMass => {
                LoadedVehicle::new(Vehicle::moving_mass(MOVING_MASS_KG, MOVING_MASS_LOAD_N)?)
            }
            CalibrationMethod::Vehicle => {
                LoadedVehicle::with_loads(spec.vehicle.clone(), spec.axle_loads_n.as_deref(), None)?
            }
        };
        let mut warnings = Vec::new();
        let (spectrum, fixed, stream_offset) = match source {
            ProfileSource::Class => (Spectrum::of_class(spec.track_class), None, 0),
            ProfileSource::Measured {
                profile,
                track_class,
            } => {
                if let Some(c) = track_class
                    && *c != spec.track_class
                {
                    return Err(InvalidInput::new(
                        "track_class",
                        format!("is {} but the site's track class is {c}", spec.track_class),
                    ));
                }
                check_record_covers_site(profile, &site, &mut warnings)?;
                let UncertainProfile {
                    measured, random, ..
                } = profile.uncertain(*track_class)?;
                (random, Some(measured), SITE_STREAM_OFFSET)
            }
        };
        let (setup, readings, rails) = match site.rails {
            Rails::Lumped => {
                let setup = PassageSetup::new(
                    &track,
                    &vehicle,
                    spec.speed_mps,
                    &spectrum.wavenumbers,
                    site.gap_m,
                    false,
                )?;
                let readings = ReadingModel::new(&setup, &site);
                (setup, readings, None)
            }
            Rails::Both => {
                // The cross-level on the class's grid (a site's measured record gives r only).
                let cross_level = Spectrum::cross_level_of_class(spec.track_class);
                let train = Train::new(vec![(vehicle.clone(), 0.0)], Direction::Up)?;
                let two = TwoRailSetup::for_train(
                    &track,
                    &train,
                    spec.speed_mps,
                    &spectrum.wavenumbers,
                    &cross_level.wavenumbers,
                    site.gap_m,
                    false,
                )?;
                let readings = Rail::BOTH.map(|r| ReadingModel::new(two.rail(r), &site));
                let left = two.rail(Rail::Left).clone();
                let model = RailModel {
                    cross_level,
                    setup: two,
                    readings,
                };
                let lumped = model.readings[Rail::Left.index()].clone();
                (left, lumped, Some(model))
            }
        };
        let discrete = match spec.engine.support {
            Support::Continuous => None,
            Support::Discrete => Some((
                discrete_track(&spec.track, &track, &site, spec.speed_mps)?,
                spec.engine,
            )),
        };
        Ok(Self {
            spectrum,
            setup,
            readings,
            rails,
            vehicle,
            track,
            site,
            fixed,
            stream_offset,
            warnings,
            discrete,
        })
    }

    /// The complex amplitudes of profile `index` of `seed` on the set-up's wavenumbers.
    pub fn phasors(&self, seed: u64, index: u64) -> Vec<C> {
        let mut c = self
            .spectrum
            .profile(seed, self.stream_offset + index)
            .phasors();
        if let Some(fixed) = &self.fixed {
            for (c, m) in c.iter_mut().zip(fixed) {
                *c += m;
            }
        }
        c
    }

    /// P_dyn per axle of the calibration vehicle on profile `index` of `seed` (at a two-rail
    /// site, the sums of the two wheels').
    pub fn p_dyn(&self, seed: u64, index: u64) -> Result<Vec<f64>, InvalidInput> {
        Ok(self.sample(seed, index)?.axles)
    }

    /// Q per axle of the calibration vehicle: the set-up's (at a two-rail site, the sum of its
    /// wheels').
    fn setup_static_loads(&self) -> Vec<f64> {
        match &self.rails {
            None => self.setup.static_loads_n.clone(),
            Some(m) => {
                let [l, r] = Rail::BOTH.map(|rail| &m.setup.rail(rail).static_loads_n);
                l.iter().zip(r).map(|(a, b)| a + b).collect()
            }
        }
    }

    /// The cross-level phasors of profile `index` of `seed`, on `rails.cross_level`'s grid: the
    /// class's cross-level on the stream of the profile's r ([`cross_level_stream`]), so a class
    /// calibration's profile i is `Profile::synthetic`'s profile i, r and c.
    pub fn cross_level_phasors(&self, seed: u64, index: u64) -> Vec<C> {
        self.rails.as_ref().map_or_else(Vec::new, |m| {
            m.cross_level
                .profile(seed, cross_level_stream(self.stream_offset + index))
                .phasors()
        })
    }

    /// P_dyn per axle and, at a two-rail site, per wheel on profile `index` of `seed`: r and c
    /// of the same index through the two-rail set-up, each rail read by its own reading model.
    /// On discrete support, the profile runs through the time-domain engine (its harmonics
    /// rebuilt from the phasors on the set-up's wavenumbers).
    pub fn sample(&self, seed: u64, index: u64) -> Result<ProfileSample, InvalidInput> {
        let r = self.phasors(seed, index);
        if let Some((discrete, engine)) = &self.discrete {
            let harmonics = |ks: &[f64], cs: &[C]| -> Vec<Harmonic> {
                ks.iter()
                    .zip(cs)
                    .map(|(&k, c)| Harmonic {
                        wavenumber_rad_m: k,
                        amplitude_m: c.norm(),
                        phase_rad: c.arg(),
                    })
                    .collect()
            };
            let c = self.cross_level_phasors(seed, index);
            let profile = Profile {
                harmonics: harmonics(&self.spectrum.wavenumbers, &r),
                cross_level: self
                    .rails
                    .as_ref()
                    .map_or_else(Vec::new, |m| harmonics(&m.cross_level.wavenumbers, &c)),
            };
            let train = Train::single(self.vehicle.clone());
            let start = match &self.rails {
                None => start_forces(&self.setup, &r),
                Some(m) => {
                    let mut phasors = r;
                    phasors.extend(c);
                    two_rail_start_forces(&m.setup, &phasors)
                }
            };
            let contacts = discrete_p_dyn(
                discrete,
                (&self.site, &train),
                self.setup.speed_mps,
                &profile,
                &start,
                *engine,
            )?;
            if self.rails.is_none() {
                return Ok(ProfileSample {
                    axles: contacts,
                    wheels: None,
                });
            }
            // Contact 2j + r: axle j's wheel on rail r.
            let wheels = [0, 1].map(|r| contacts.iter().skip(r).step_by(2).copied().collect());
            return Ok(ProfileSample {
                axles: contacts.chunks(2).map(|w| w.iter().sum()).collect(),
                wheels: Some(wheels),
            });
        }
        Ok(match &self.rails {
            None => ProfileSample {
                axles: self.readings.p_dyn(&r),
                wheels: None,
            },
            Some(m) => {
                let mut phasors = r;
                phasors.extend(self.cross_level_phasors(seed, index));
                let wheels = Rail::BOTH.map(|rail| m.readings[rail.index()].p_dyn(&phasors));
                ProfileSample {
                    axles: wheels[0]
                        .iter()
                        .zip(&wheels[1])
                        .map(|(l, r)| l + r)
                        .collect(),
                    wheels: Some(wheels),
                }
            }
        })
    }
}

/// The two-rail part of a calibration at a two-rail site (docs/model.md §9 "Calibration and
/// estimate per wheel"): the cross-level's spectrum (the class's, whatever the source: a site's
/// measured profile gives r only), one two-rail set-up on r's wavenumbers then c's, and each
/// rail's reading model.
pub struct RailModel {
    pub cross_level: Spectrum,
    pub setup: TwoRailSetup,
    /// `readings[rail.index()]`.
    pub readings: [ReadingModel; 2],
}

/// One profile's P_dyn per axle and, at a two-rail site, per wheel (`[left, right]`, each per
/// axle; the axles' are their sums).
pub struct ProfileSample {
    pub axles: Vec<f64>,
    pub wheels: Option<[Vec<f64>; 2]>,
}

/// A site calibration over a record that does not reach the gauge pairs would be a calibration of
/// the record's periodic repetition: refused. Less than [`MEASURED_MARGIN_M`] either side: warned.
fn check_record_covers_site(
    m: &MeasuredProfile,
    site: &Site,
    warnings: &mut Vec<Warning>,
) -> Result<(), InvalidInput> {
    let (lo, hi) = (m.start_m, m.end_m());
    if !(lo <= site.start_m && site.end_m <= hi) {
        return Err(InvalidInput::new(
            "measured_profile.start_m",
            format!(
                "the record covers x = {lo:.2} to {hi:.2} m, not the site's gauge pairs at {:.2} to {:.2} m",
                site.start_m, site.end_m
            ),
        ));
    }
    let margin = (site.start_m - lo).min(hi - site.end_m);
    if margin < MEASURED_MARGIN_M {
        warnings.push(Warning::new(
            WarningCode::MeasuredProfileShort,
            format!(
                "the measured profile reaches only {margin:.1} m beyond the gauge pairs (fewer than \
                 {MEASURED_MARGIN_M} m): beyond its ends the site calibration repeats the record"
            ),
        ));
    }
    Ok(())
}

fn validate(spec: &CalibrationSpec) -> Result<(), InvalidInput> {
    // The track class and the vehicle are checked by their types, where they were parsed.
    check_profiles("profiles", spec.profiles)
}

/// The one rule for a profile count: 1 to [`MAX_PROFILES`].
pub fn check_profiles(field: &str, profiles: u32) -> Result<(), InvalidInput> {
    if (1..=MAX_PROFILES).contains(&profiles) {
        Ok(())
    } else {
        Err(InvalidInput::new(
            field,
            format!("must be 1 to {MAX_PROFILES}"),
        ))
    }
}

/// The support a calibration takes when its request names none (docs/validation.md "Sleepers"):
/// at a site (a site document), `discrete`, since a continuous-support calibration's interval
/// fails to cover passages over sleepers from about 35 m/s on class 7 and at every measured site
/// tried at 40 m/s (at a two-rail site too: the engine runs a half-track per rail); without a
/// site, or at one whose layout's sleeper spacing is not its track's, `continuous`.
pub fn default_support(
    document: Option<&SiteDocument>,
    layout: &SiteInput,
    track: &TrackInput,
) -> Support {
    let same_sleepers = (layout.sleeper_spacing_m - track.sleeper_spacing_m).abs()
        <= 1e-9 * track.sleeper_spacing_m;
    match document {
        Some(_) if same_sleepers => Support::Discrete,
        _ => Support::Continuous,
    }
}

/// Runs a calibration on profiles of the spec's class. `progress(done, total)` is called as
/// profiles finish (total = profiles); returning `false` cancels at the next profile.
pub fn calibrate(spec: &CalibrationSpec, progress: Progress<'_>) -> Result<Calibration, WimError> {
    calibrate_with_profiles(spec, &ProfileSource::Class, progress)
}

/// Runs a calibration on profiles from `source` (docs/model.md §8): profile i of a measured
/// source is the site's measured profile plus draw i of its error and unresolved band.
pub fn calibrate_with_profiles(
    spec: &CalibrationSpec,
    source: &ProfileSource,
    progress: Progress<'_>,
) -> Result<Calibration, WimError> {
    let model = CalibrationModel::with_source(spec, source)?;
    let n = spec.profiles as usize;
    let done = AtomicUsize::new(0);
    let cancelled = AtomicBool::new(false);
    if !progress(0, n) {
        return Err(WimError::Cancelled);
    }
    let per_profile: Vec<Option<Result<ProfileSample, InvalidInput>>> = (0..n as u64)
        .into_par_iter()
        .map(|i| {
            if cancelled.load(Ordering::Relaxed) {
                return None;
            }
            let p = model.sample(spec.seed, i);
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if !progress(d, n) {
                cancelled.store(true, Ordering::Relaxed);
            }
            Some(p)
        })
        .collect();
    if cancelled.load(Ordering::Relaxed) || per_profile.iter().any(Option::is_none) {
        return Err(WimError::Cancelled);
    }
    let per_profile: Vec<ProfileSample> = per_profile
        .into_iter()
        .flatten()
        .collect::<Result<_, InvalidInput>>()?;
    Ok(model.calibration(spec, source.kind(), &per_profile))
}

impl CalibrationModel {
    /// The calibration of `spec` from its profiles' samples (docs/model.md §7.2): each row's
    /// mean, Std and P_dyn,s, with the spec's and the model's record. The one assembly of a
    /// calibration, for [`calibrate_with_profiles`] and for studies that read many layouts off
    /// one set of profiles (`wim::study::layout`).
    pub fn calibration(
        &self,
        spec: &CalibrationSpec,
        source: ProfileSourceKind,
        per_profile: &[ProfileSample],
    ) -> Calibration {
        let model = self;
        let n = per_profile.len();
        let axles = RowStats::of(
            model.setup_static_loads(),
            per_profile.iter().map(|p| p.axles.as_slice()),
        );
        let wheels = model.rails.as_ref().map(|m| {
            let [left, right] = Rail::BOTH.map(|rail| {
                let i = rail.index();
                RowStats::of(
                    m.setup.rail(rail).static_loads_n.clone(),
                    per_profile
                        .iter()
                        .filter_map(|p| p.wheels.as_ref().map(|w| w[i].as_slice())),
                )
                .into_wheel_stats()
            });
            WheelCalibration {
                left,
                right,
                running_gears: model.vehicle.def.running_gears(),
            }
        });
        let RowStats {
            static_n,
            mean_n,
            std_n,
            p_dyn_n,
            samples_n,
        } = axles;
        Calibration {
            method: spec.method,
            vehicle: spec.vehicle.name.clone(),
            speed_mps: spec.speed_mps,
            track_class: spec.track_class.get(),
            profiles: spec.profiles,
            seed: spec.seed,
            generator: GENERATOR.into(),
            unsprung_mass_kg: model.vehicle.def.unsprung_masses(),
            static_n,
            mean_n,
            std_n,
            p_dyn_n,
            samples_n,
            wheels,
            train_unsprung_mass_kg: spec.vehicle.unsprung_masses(),
            site: spec.site.clone(),
            critical_speed_mps: model.track.critical_speed(),
            warnings: {
                let mut w = model.setup.warnings.clone();
                w.extend(model.warnings.iter().cloned());
                if n < 2 {
                    w.push(Warning::new(
                        WarningCode::OneProfile,
                        "one profile: Std is undefined and reported as 0; the coherent estimator refuses an interval from it (t with 0 degrees of freedom)",
                    ));
                }
                w
            },
            axle_positions_m: Some(spec.vehicle.def().axle_positions()),
            profile_source: source,
            support: spec.engine.support,
            contact: model.discrete.as_ref().map(|(_, e)| e.contact_law()),
        }
    }
}

/// The statistics of per-row samples (a calibration's axles, or one rail's wheels): docs/model.md
/// §7.2 per row, the one computation for both.
struct RowStats {
    static_n: Vec<f64>,
    mean_n: Vec<f64>,
    std_n: Vec<f64>,
    p_dyn_n: Vec<f64>,
    samples_n: Vec<Vec<f64>>,
}

impl RowStats {
    /// `profiles` yields each profile's value per row; `static_n` the rows' static loads.
    fn of<'a>(static_n: Vec<f64>, profiles: impl Iterator<Item = &'a [f64]>) -> Self {
        let mut samples_n: Vec<Vec<f64>> = vec![Vec::new(); static_n.len()];
        for p in profiles {
            for (s, v) in samples_n.iter_mut().zip(p) {
                s.push(*v);
            }
        }
        let mean_n: Vec<f64> = samples_n.iter().map(|s| mean(s)).collect();
        let std_n = samples_n.iter().map(|s| sample_std(s)).collect();
        let p_dyn_n = mean_n.iter().zip(&static_n).map(|(m, q)| m - q).collect();
        Self {
            static_n,
            mean_n,
            std_n,
            p_dyn_n,
            samples_n,
        }
    }

    fn into_wheel_stats(self) -> WheelStats {
        WheelStats {
            static_n: self.static_n,
            mean_n: self.mean_n,
            std_n: self.std_n,
            p_dyn_n: self.p_dyn_n,
            samples_n: self.samples_n,
        }
    }
}

/// A calibration whose per-axle lists agree, whose samples are its `profiles` draws, and whose
/// numbers are finite (masses positive, spreads non-negative).
pub(crate) fn check_calibration(cal: &Calibration) -> Result<(), InvalidInput> {
    let na = cal.static_n.len();
    let ok = na > 0
        && cal.mean_n.len() == na
        && cal.std_n.len() == na
        && cal.p_dyn_n.len() == na
        && cal.unsprung_mass_kg.len() == na
        && cal.samples_n.len() == na;
    if !ok {
        return Err(InvalidInput::new(
            "calibration",
            "is inconsistent: static_n, mean_n, std_n, p_dyn_n, unsprung_mass_kg and samples_n need one entry per axle",
        ));
    }
    check_profiles("calibration.profiles", cal.profiles)?;
    let n = cal.profiles as usize;
    if let Some(j) = cal
        .samples_n
        .iter()
        .position(|s| s.is_empty() || s.len() != n)
    {
        return Err(InvalidInput::new(
            format!("calibration.samples_n[{j}]"),
            format!(
                "holds {} values; it needs one per profile (calibration.profiles = {n})",
                cal.samples_n[j].len()
            ),
        ));
    }
    let finite = [&cal.std_n, &cal.p_dyn_n, &cal.unsprung_mass_kg]
        .into_iter()
        .chain(&cal.samples_n)
        .all(|row| all_finite(row));
    if !finite
        || cal.unsprung_mass_kg.iter().any(|&m| m <= 0.0)
        || cal.std_n.iter().any(|&s| s < 0.0)
    {
        return Err(InvalidInput::new(
            "calibration",
            "holds a non-finite or negative value",
        ));
    }
    if let Some(w) = &cal.wheels {
        wheels(w, na, n)?;
    }
    Ok(())
}

/// Whether every value of a row is finite (a row at a time: one tight loop per row, which a
/// chained, flattened iterator over every row is not).
fn all_finite(row: &[f64]) -> bool {
    row.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// A two-rail calibration's wheels: per rail one entry per axle in every list, one sample per
/// profile, finite numbers (spreads non-negative); running gears that name each axle once.
fn wheels(w: &WheelCalibration, na: usize, n: usize) -> Result<(), InvalidInput> {
    for (name, s) in [("left", &w.left), ("right", &w.right)] {
        let field = || format!("calibration.wheels.{name}");
        let ok = s.static_n.len() == na
            && s.mean_n.len() == na
            && s.std_n.len() == na
            && s.p_dyn_n.len() == na
            && s.samples_n.len() == na;
        if !ok {
            return Err(InvalidInput::new(
                field(),
                format!(
                    "is inconsistent: static_n, mean_n, std_n, p_dyn_n and samples_n need one entry per axle ({na})"
                ),
            ));
        }
        if let Some(j) = s.samples_n.iter().position(|x| x.len() != n) {
            return Err(InvalidInput::new(
                format!("{}.samples_n[{j}]", field()),
                format!(
                    "holds {} values; it needs one per profile (calibration.profiles = {n})",
                    s.samples_n[j].len()
                ),
            ));
        }
        let finite = [&s.static_n, &s.mean_n, &s.std_n, &s.p_dyn_n]
            .into_iter()
            .chain(&s.samples_n)
            .all(|row| all_finite(row));
        if !finite || s.std_n.iter().any(|&x| x < 0.0) {
            return Err(InvalidInput::new(
                field(),
                "holds a non-finite or negative value",
            ));
        }
    }
    let mut seen = vec![false; na];
    for (i, g) in w.running_gears.iter().enumerate() {
        if g.is_empty()
            || g.iter()
                .any(|&j| j >= na || std::mem::replace(&mut seen[j], true))
        {
            return Err(InvalidInput::new(
                format!("calibration.wheels.running_gears[{i}]"),
                format!("must list axles of the calibration's {na}, each in one running gear only"),
            ));
        }
    }
    Ok(())
}
