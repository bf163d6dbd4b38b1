//! What an estimate refuses before it computes: an inconsistent calibration, options out of
//! range.

use super::{EstimateOptions, MAX_NOISE_N};
use crate::calibration::{Calibration, WheelCalibration, check_profiles};
use crate::train::{MAX_QUIET_M, QUIET_M};
use railwim_model::{InvalidInput, require_non_negative};

/// A calibration whose per-axle lists agree, whose samples are its `profiles` draws, and whose
/// numbers are finite (masses positive, spreads non-negative).
pub(crate) fn calibration(cal: &Calibration) -> Result<(), InvalidInput> {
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

/// The confidence strictly inside (0, 1); the gauge noise, when given, within [0, MAX_NOISE_N];
/// the wheel-load ratio limit finite and greater than 1.
pub fn options(opts: &EstimateOptions) -> Result<(), InvalidInput> {
    let l = opts.wheel_load_ratio_limit;
    if !l.is_finite() || l <= 1.0 {
        return Err(InvalidInput::new(
            "wheel_load_ratio_limit",
            format!(
                "must be a finite wheel-load ratio Q_max/Q_min greater than 1 (got {l}; the default is 1.25)"
            ),
        ));
    }
    let q = opts.quiet_m;
    if !q.is_finite() || !(0.0..=MAX_QUIET_M).contains(&q) {
        return Err(InvalidInput::new(
            "quiet_m",
            format!(
                "must be a travel of 0 to {MAX_QUIET_M} m of quiet record beyond the train (got {q}; the default is {QUIET_M} m)"
            ),
        ));
    }
    let c = opts.confidence;
    if !c.is_finite() || c <= 0.0 || c >= 1.0 {
        return Err(InvalidInput::new(
            "confidence",
            format!("must lie strictly between 0 and 1 (got {c})"),
        ));
    }
    if let Some(s) = opts.noise_n {
        require_non_negative("noise_n", s)?;
        if s > MAX_NOISE_N {
            return Err(InvalidInput::new(
                "noise_n",
                format!("must be at most {MAX_NOISE_N:e} N"),
            ));
        }
    }
    Ok(())
}
