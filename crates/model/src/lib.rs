//! The physics (docs/architecture.md, bottom floor): pure, synchronous, no I/O.
//!
//! Each file is one physical thing of `docs/model.md`: the layered track (§1), the vehicles (§2),
//! the wheel–rail contact (§3), the unevenness (§4), the interaction solve (§5) and the measuring
//! site (§6). All quantities are SI; displacements are positive downward; positions run along the
//! track in the direction of travel.

pub mod contact;
pub mod discrete;
pub mod flat;
pub mod interaction;
pub mod linalg;
pub mod rails;
pub mod side;
pub mod site;
pub mod track;
pub mod train;
pub mod unevenness;
pub mod variant;
pub mod vehicle;
pub mod warning;

use std::fmt;

/// A user's input that the model cannot accept, with the field that is wrong.
///
/// `field` is a JSON-pointer-like dotted path (`track.ballast.height_m`, `speed_mps`) so that the
/// CLI can print it on one line and the service can put it in a problem+json body.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidInput {
    pub field: String,
    pub message: String,
}

impl InvalidInput {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error, nested under a parent field (`rail.inertia_m4` → `track.rail.inertia_m4`).
    pub fn within(mut self, parent: &str) -> Self {
        self.field = if self.field.is_empty() {
            parent.to_string()
        } else {
            format!("{parent}.{}", self.field)
        };
        self
    }
}

impl fmt::Display for InvalidInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl std::error::Error for InvalidInput {}

/// Checks that a user-supplied number is finite and strictly positive.
pub fn require_positive(field: &str, value: f64) -> Result<f64, InvalidInput> {
    if !value.is_finite() {
        return Err(InvalidInput::new(field, "must be a finite number"));
    }
    if value <= 0.0 {
        return Err(InvalidInput::new(
            field,
            format!("must be greater than 0 (got {value})"),
        ));
    }
    Ok(value)
}

/// Checks that a user-supplied number is finite and not negative.
pub fn require_non_negative(field: &str, value: f64) -> Result<f64, InvalidInput> {
    if !value.is_finite() {
        return Err(InvalidInput::new(field, "must be a finite number"));
    }
    if value < 0.0 {
        return Err(InvalidInput::new(
            field,
            format!("must not be negative (got {value})"),
        ));
    }
    Ok(value)
}

/// Checks that a user-supplied number is finite.
pub fn require_finite(field: &str, value: f64) -> Result<f64, InvalidInput> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(InvalidInput::new(field, "must be a finite number"))
    }
}
