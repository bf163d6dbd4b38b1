//! What one job may cost and what its result may weigh, judged from its request before it is
//! queued (docs/service.md "Limits"). A job's work is a product of its request's counts (a
//! calibration's profiles × speeds, a layout study's passages × candidate layouts × speeds ×
//! gaps); past its budget the submission is a `422` naming the field whose count takes the
//! product over, so that a small request cannot hold a worker for an hour. A stored document's
//! size is predicted the same way (numbers × [`BYTES_PER_NUMBER`]) and capped at
//! [`MAX_DOCUMENT_BYTES`].

use crate::error::ApiError;

/// A budget: the most of its unit one job may need, raised by its environment variable.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    /// What is counted, in a refusal ("a calibration's profile solutions").
    pub what: &'static str,
    /// The environment variable that raises it.
    pub env: &'static str,
    /// The documented default.
    pub default: u64,
}

/// A calibration solves each profile at each speed: profiles × speeds. 200,000 is a
/// 10,000-profile calibration over 20 speeds (docs/service.md "Limits").
pub const CALIBRATION_WORK: Budget = Budget {
    what: "profile solutions (profiles × speeds)",
    env: "RAILWIM_MAX_CALIBRATION_WORK",
    default: 200_000,
};

/// A layout study reads every candidate layout on every calibration and held-out profile, at each
/// speed and gap: (profiles + trials) × layouts × speeds × gaps.
pub const LAYOUT_WORK: Budget = Budget {
    what: "layout readings ((profiles + trials) × candidate layouts × speeds × gaps)",
    env: "RAILWIM_MAX_LAYOUT_WORK",
    default: 20_000_000,
};

/// The most bytes one stored document (a job's result, a simulation) may be predicted to take:
/// the request body limit's 16 MiB, so that nothing the service stores is larger than what it
/// takes in. Raised by `RAILWIM_MAX_DOCUMENT_BYTES`.
pub const MAX_DOCUMENT_BYTES: u64 = 16 * 1024 * 1024;

/// Bytes one stored number takes in JSON, as a prediction: a calibration of 2.56 million
/// samples stores 48 MB, 18.75 bytes a number (docs/validation.md "The service, measured").
pub const BYTES_PER_NUMBER: u64 = 20;

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name)
        .ok()?
        .trim()
        .parse()
        .ok()
        .filter(|&v| v > 0)
}

impl Budget {
    /// The budget in force: the environment's, else the default.
    pub fn limit(&self) -> u64 {
        env_u64(self.env).unwrap_or(self.default)
    }

    /// The work of `factors` (each a request field and the count it sets, in the order they are
    /// named), refused past the budget naming the field at which the product first passes it.
    pub fn check(&self, factors: &[(&str, u64)]) -> Result<u64, ApiError> {
        over(self.limit(), factors).map_err(|(field, total)| {
            ApiError::invalid(
                field,
                format!(
                    "makes the job {total} {} ({}), more than its budget of {} ({} raises it): ask for less",
                    self.what,
                    spelled(factors),
                    self.limit(),
                    self.env
                ),
            )
        })
    }
}

/// The most bytes a stored document may be predicted to take.
pub fn max_document_bytes() -> u64 {
    env_u64("RAILWIM_MAX_DOCUMENT_BYTES").unwrap_or(MAX_DOCUMENT_BYTES)
}

/// A document of `numbers` (each count a field sets), refused when its predicted size passes
/// [`max_document_bytes`], naming the field at which it first does. `what` names the document.
pub fn check_document(what: &str, factors: &[(&str, u64)]) -> Result<(), ApiError> {
    let limit = max_document_bytes();
    let numbers_limit = limit / BYTES_PER_NUMBER;
    over(numbers_limit, factors)
        .map(|_| ())
        .map_err(|(field, total)| {
            ApiError::invalid(
                field,
                format!(
                    "makes {what} hold {total} numbers ({}), about {} MB stored, more than the {} MB a stored document may take (RAILWIM_MAX_DOCUMENT_BYTES raises it): ask for less",
                    spelled(factors),
                    total.saturating_mul(BYTES_PER_NUMBER) / 1_000_000,
                    limit / 1_000_000
                ),
            )
        })
}

/// The product of `factors`, or the field at which the running product first passes `limit`
/// and the whole product.
fn over<'a>(limit: u64, factors: &[(&'a str, u64)]) -> Result<u64, (&'a str, u64)> {
    let total = factors.iter().fold(1u64, |n, &(_, k)| n.saturating_mul(k));
    let mut running = 1u64;
    for &(field, k) in factors {
        running = running.saturating_mul(k);
        if running > limit {
            return Err((field, total));
        }
    }
    Ok(total)
}

/// `profiles 10000 × speeds_mps 64`.
fn spelled(factors: &[(&str, u64)]) -> String {
    factors
        .iter()
        .map(|(f, k)| format!("{f} {k}"))
        .collect::<Vec<_>>()
        .join(" × ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_field_named_is_where_the_product_passes() {
        assert_eq!(over(100, &[("a", 10), ("b", 10)]), Ok(100));
        assert_eq!(
            over(100, &[("a", 10), ("b", 11), ("c", 1)]),
            Err(("b", 110))
        );
        assert_eq!(over(100, &[("a", 101), ("b", 0)]), Err(("a", 0)));
        assert_eq!(over(10, &[("a", u64::MAX), ("b", 2)]), Err(("a", u64::MAX)));
    }

    #[test]
    fn a_refusal_names_the_field_and_the_budget() {
        let b = Budget {
            what: "units",
            env: "NO_SUCH_BUDGET_VARIABLE_IN_TESTS",
            default: 50,
        };
        let e = b.check(&[("profiles", 10), ("speeds_mps", 6)]).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("speeds_mps"));
        assert!(e.detail.contains("60 units"), "{}", e.detail);
        assert!(e.detail.contains("budget of 50"), "{}", e.detail);
        assert_eq!(
            b.check(&[("profiles", 10), ("speeds_mps", 5)]).ok(),
            Some(50)
        );
    }
}
