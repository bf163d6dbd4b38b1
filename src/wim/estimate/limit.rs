//! The EN 15528 line check: where an axle's interval stands against its line category's limit.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Standard gravity, for the EN 15528 limits in tonnes.
pub const GRAVITY_MPS2: f64 = 9.80665;

/// EN 15528 line categories by maximum axle load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema, clap::ValueEnum)]
#[value(rename_all = "verbatim")]
pub enum LineCategory {
    A,
    B,
    C,
    D,
    E,
}

impl LineCategory {
    /// The axle-load limit in tonnes: A 16, B 18, C 20, D 22.5, E 25.
    pub fn limit_t(self) -> f64 {
        match self {
            Self::A => 16.0,
            Self::B => 18.0,
            Self::C => 20.0,
            Self::D => 22.5,
            Self::E => 25.0,
        }
    }

    pub fn limit_n(self) -> f64 {
        self.limit_t() * 1000.0 * GRAVITY_MPS2
    }

    /// Where the interval [min_n, max_n] stands against this category's limit.
    pub fn check(self, min_n: f64, max_n: f64) -> LimitCheck {
        let limit_n = self.limit_n();
        let status = if max_n <= limit_n {
            LimitStatus::Within
        } else if min_n > limit_n {
            LimitStatus::Over
        } else {
            LimitStatus::PossiblyOver
        };
        LimitCheck {
            category: self,
            limit_n,
            status,
        }
    }
}

/// Where an axle stands against its line's limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "kebab-case")]
pub enum LimitStatus {
    /// The whole interval is at or below the limit.
    Within,
    /// The interval straddles the limit.
    PossiblyOver,
    /// The whole interval is above the limit: over with at least the one-sided (1 + c)/2
    /// confidence.
    Over,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LimitCheck {
    pub category: LineCategory,
    pub limit_n: f64,
    pub status: LimitStatus,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limit_is_read_against_the_whole_interval() {
        // Category A: 16 t × 9.80665 = 156,906.4 N.
        let l = LineCategory::A.limit_n();
        assert!((l - 156_906.4).abs() < 1e-9);
        assert_eq!(
            LineCategory::A.check(l - 2.0, l).status,
            LimitStatus::Within
        );
        assert_eq!(
            LineCategory::A.check(l - 1.0, l + 1.0).status,
            LimitStatus::PossiblyOver
        );
        assert_eq!(
            LineCategory::A.check(l, l + 1.0).status,
            LimitStatus::PossiblyOver
        );
        assert_eq!(
            LineCategory::A.check(l + 1.0, l + 2.0).status,
            LimitStatus::Over
        );
    }
}
