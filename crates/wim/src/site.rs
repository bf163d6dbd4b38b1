//! A weighing site as an operator describes it (docs/interface.md "Sites", docs/model.md §8):
//! its track, its track class, its gauge layout, its logger's sample rate and, from the recording
//! car, its measured vertical profile with the measurement's uncertainty. The CLI's `--site FILE`
//! and `POST /v1/sites` take this one document; calibrations, simulations and estimates that name
//! a site take their track, class, layout and sample rate from it.

use serde::{Deserialize, Serialize};

use super::logger::LoggerInfo;
use crate::flats::detect::ImpactLimits;
use railwim_model::site::{Site, SiteInput, check_sample_rate};
use railwim_model::track::{Track, TrackInput};
use railwim_model::unevenness::{
    MAX_WAVELENGTH_M, MIN_WAVELENGTH_M, Profile, TrackClass, UncertainProfile,
};
use railwim_model::{InvalidInput, require_non_negative};

/// The longest site name.
pub const MAX_SITE_NAME_CHARS: usize = 100;

/// A site's measured vertical profile: samples `spacing_m` apart, positive downward
/// (docs/model.md §4), the first at `start_m` along the line, with the recording car's
/// per-sample standard error and the band of wavelengths it resolves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct MeasuredProfile {
    #[cfg_attr(feature = "schema", schema(example = 0.25))]
    pub spacing_m: f64,
    pub unevenness_m: Vec<f64>,
    /// Position of the first sample along the line (m), in the same coordinates as the layout's
    /// `start_m` (default 0).
    #[serde(default)]
    #[cfg_attr(feature = "schema", schema(example = 0.0))]
    pub start_m: f64,
    /// Standard deviation of the measurement error of one sample (m); default 0 (exact).
    #[serde(default)]
    #[cfg_attr(feature = "schema", schema(example = 0.0002))]
    pub std_error_m: f64,
    /// The shortest wavelength the recording car resolves (m); default 1 m, the synthetic
    /// band's lower end. Shorter wavelengths, down to 1 m, are not in the measurement.
    #[serde(default)]
    #[cfg_attr(feature = "schema", schema(example = 3.0))]
    pub min_wavelength_m: Option<f64>,
}

impl MeasuredProfile {
    /// The shortest resolved wavelength, or the synthetic band's lower end.
    pub fn min_wavelength(&self) -> f64 {
        self.min_wavelength_m.unwrap_or(MIN_WAVELENGTH_M)
    }

    /// The measured profile's harmonics in the resolved band (detrended, docs/model.md §4), with
    /// the checks of every field named under `measured_profile`.
    pub fn profile(&self) -> Result<Profile, InvalidInput> {
        require_non_negative("measured_profile.std_error_m", self.std_error_m)?;
        let lo = self.min_wavelength();
        if !lo.is_finite() || !(MIN_WAVELENGTH_M..MAX_WAVELENGTH_M).contains(&lo) {
            return Err(InvalidInput::new(
                "measured_profile.min_wavelength_m",
                format!(
                    "must be {MIN_WAVELENGTH_M} m or more and below {MAX_WAVELENGTH_M} m (got {lo})"
                ),
            ));
        }
        Profile::measured(
            self.spacing_m,
            &self.unevenness_m,
            self.start_m,
            (lo, MAX_WAVELENGTH_M),
        )
        .map_err(|e| rename_profile_field(e, "measured_profile"))
    }

    /// The measured profile with its uncertainty, what a site calibration draws from
    /// (docs/model.md §8): `class` (the site's track class) gives the wavelengths below the
    /// resolved band; without it a profile not resolved down to 1 m is refused naming
    /// `track_class`.
    pub fn uncertain(&self, class: Option<TrackClass>) -> Result<UncertainProfile, InvalidInput> {
        self.profile()?;
        UncertainProfile::new(
            self.spacing_m,
            &self.unevenness_m,
            self.start_m,
            self.std_error_m,
            self.min_wavelength(),
            class,
        )
        .map_err(|e| rename_profile_field(e, "measured_profile"))
    }

    /// Position of the last sample along the line (m).
    pub fn end_m(&self) -> f64 {
        self.start_m + self.spacing_m * self.unevenness_m.len().saturating_sub(1) as f64
    }
}

/// `profile.x` → `<parent>.x` (the model names a measured profile's fields under `profile`).
fn rename_profile_field(mut e: InvalidInput, parent: &str) -> InvalidInput {
    if let Some(rest) = e.field.strip_prefix("profile") {
        e.field = format!("{parent}{rest}");
    }
    e
}

/// A weighing site (docs/interface.md "Sites").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SiteDocument {
    /// A name for people (1 to 100 characters).
    #[cfg_attr(feature = "schema", schema(example = "Pinhal Novo km 12.4"))]
    pub name: String,
    /// Omitted: the paper's track.
    #[serde(default)]
    pub track: Option<TrackInput>,
    /// FRA class 1..8 of the site's track: the class of a `class` calibration's profiles.
    #[serde(default)]
    #[cfg_attr(feature = "schema", schema(value_type = Option<u8>, example = 7, minimum = 1, maximum = 8))]
    pub track_class: Option<TrackClass>,
    /// The gauge layout; omitted: six pairs from x = 25 m (docs/interface.md "Site").
    #[serde(default)]
    pub layout: Option<SiteInput>,
    /// The logger's sample rate (Hz), 100 to 100,000; omitted: 5000.
    #[serde(default)]
    #[cfg_attr(
        feature = "schema",
        schema(example = 5000.0, minimum = 100.0, maximum = 100000.0)
    )]
    pub sample_rate_hz: Option<f64>,
    /// The recording car's vertical profile of the site, if measured.
    #[serde(default)]
    pub measured_profile: Option<MeasuredProfile>,
    /// What the site knows of its logger: the unit of its CSV columns, its rate, its low-pass
    /// (docs/signals.md "What a site knows of its logger").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub logger: Option<LoggerInfo>,
    /// A wheel's impact force (N) above which a seen flat's alarm is `plan`, and `stop`
    /// (docs/model.md §12 "Alarms"); omitted: 200 kN and 350 kN.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_limits_n: Option<ImpactLimits>,
}

impl SiteDocument {
    /// Checks every field once (the error names it); a checked document is what is stored.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        let n = self.name.trim().chars().count();
        if n == 0 || self.name.chars().count() > MAX_SITE_NAME_CHARS {
            return Err(InvalidInput::new(
                "name",
                format!("must be 1 to {MAX_SITE_NAME_CHARS} characters"),
            ));
        }
        Track::from_input(&self.track()).map_err(|e| e.within("track"))?;
        Site::from_input(&self.layout()).map_err(|e| {
            let mut e = e;
            if let Some(rest) = e.field.strip_prefix("site") {
                e.field = format!("layout{rest}");
            }
            e
        })?;
        if let Some(r) = self.sample_rate_hz {
            check_sample_rate("sample_rate_hz", r)?;
        }
        if let Some(m) = &self.measured_profile {
            m.profile()?;
        }
        if let Some(l) = &self.logger {
            l.validate(self.sample_rate_hz)?;
        }
        if let Some(l) = &self.impact_limits_n {
            l.validate().map_err(|e| e.within("impact_limits_n"))?;
        }
        Ok(())
    }

    /// The wheel-force limits of a seen flat's alarm (the defaults unless the site sets them).
    pub fn impact_limits(&self) -> ImpactLimits {
        self.impact_limits_n.unwrap_or_default()
    }

    /// The logger's sample rate as the site gives it: `sample_rate_hz`, or its logger's.
    pub fn sample_rate(&self) -> Option<f64> {
        self.sample_rate_hz
            .or(self.logger.and_then(|l| l.sample_rate_hz))
    }

    /// What the site knows of its logger (nothing, by default).
    pub fn logger_info(&self) -> LoggerInfo {
        self.logger.unwrap_or_default()
    }

    pub fn track(&self) -> TrackInput {
        self.track.clone().unwrap_or_default()
    }

    pub fn layout(&self) -> SiteInput {
        self.layout.clone().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(json: serde_json::Value) -> SiteDocument {
        serde_json::from_value(json).unwrap()
    }

    #[test]
    fn a_bare_name_is_a_site_with_every_default() {
        let d = doc(serde_json::json!({"name": "km 12"}));
        d.validate().unwrap();
        assert_eq!(d.layout(), SiteInput::default());
        assert_eq!(d.track(), TrackInput::default());
    }

    #[test]
    fn every_bad_field_is_named() {
        let cases = [
            (serde_json::json!({"name": " "}), "name"),
            (
                serde_json::json!({"name": "a", "layout": {"pairs": 0}}),
                "layout.pairs",
            ),
            (
                serde_json::json!({"name": "a", "sample_rate_hz": 10.0}),
                "sample_rate_hz",
            ),
            (
                serde_json::json!({"name": "a", "sample_rate_hz": 2000.0,
                    "logger": {"sample_rate_hz": 5000.0}}),
                "logger.sample_rate_hz",
            ),
            (
                serde_json::json!({"name": "a", "logger": {"sample_rate_hz": 50.0}}),
                "logger.sample_rate_hz",
            ),
            (
                serde_json::json!({"name": "a", "sample_rate_hz": 2000.0,
                    "logger": {"lowpass_hz": 1000.0}}),
                "logger.lowpass_hz",
            ),
            (
                serde_json::json!({"name": "a", "logger": {"lowpass_hz": -1.0}}),
                "logger.lowpass_hz",
            ),
            (
                serde_json::json!({"name": "a", "measured_profile":
                    {"spacing_m": 0.25, "unevenness_m": [0.0, 1.0], "std_error_m": 0.0}}),
                "measured_profile.unevenness_m",
            ),
            (
                serde_json::json!({"name": "a", "measured_profile":
                    {"spacing_m": 0.25, "unevenness_m": vec![0.0; 400], "std_error_m": -1.0}}),
                "measured_profile.std_error_m",
            ),
            (
                serde_json::json!({"name": "a", "measured_profile":
                    {"spacing_m": 0.25, "unevenness_m": vec![0.0; 400], "min_wavelength_m": 40.0}}),
                "measured_profile.min_wavelength_m",
            ),
            (
                serde_json::json!({"name": "a", "impact_limits_n": {"plan": 0.0}}),
                "impact_limits_n.plan",
            ),
            (
                serde_json::json!({"name": "a", "impact_limits_n": {"stop": 1.0e7}}),
                "impact_limits_n.stop",
            ),
            (
                serde_json::json!({"name": "a", "impact_limits_n": {"plan": 400000.0}}),
                "impact_limits_n.stop",
            ),
        ];
        // Either limit alone keeps the other's default.
        let d = doc(serde_json::json!({"name": "a", "impact_limits_n": {"stop": 300000.0}}));
        d.validate().unwrap();
        assert_eq!(
            (d.impact_limits().plan, d.impact_limits().stop),
            (200_000.0, 300_000.0)
        );
        for (json, field) in cases {
            let e = doc(json.clone()).validate().unwrap_err();
            assert_eq!(e.field, field, "{json}");
        }
    }

    #[test]
    fn a_bad_track_class_is_refused_when_read() {
        let e = serde_json::from_value::<SiteDocument>(
            serde_json::json!({"name": "a", "track_class": 9}),
        )
        .unwrap_err();
        assert!(e.to_string().contains("must be 1 to 8"), "{e}");
    }
}
