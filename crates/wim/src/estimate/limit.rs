//! The EN 15528 line check: where an axle's interval stands against its line category's limit.

use serde::{Deserialize, Serialize};

pub use crate::railway::GRAVITY_MPS2;

/// EN 15528 line categories by maximum axle load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "verbatim"))]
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
        let status = LimitStatus::of_interval(min_n, max_n, limit_n);
        LimitCheck {
            category: self,
            limit_n,
            status,
        }
    }
}

/// The EN 15528 mass-per-metre classes 1 to 6: the most a vehicle may weigh per metre of its
/// length over buffers, in tonnes per metre.
pub const MASS_PER_METRE_T: [f64; 6] = [5.0, 6.4, 7.2, 8.0, 8.8, 10.0];

/// A full EN 15528 line category such as `D4`: the axle-load letter A–E and, optionally, the
/// mass-per-metre class 1–6 (`D` alone checks the axle load only). Written and read as that text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct LineClass {
    pub axle: LineCategory,
    /// The mass-per-metre class 1–6, or none.
    pub per_metre: Option<u8>,
}

impl LineClass {
    /// The mass-per-metre limit in t/m, when the class has one.
    pub fn mass_per_metre_limit_t(self) -> Option<f64> {
        self.per_metre
            .map(|d| MASS_PER_METRE_T[usize::from(d.clamp(1, 6)) - 1])
    }

    /// Where the interval [min, max] of a mass per metre (t/m) stands against the class's limit;
    /// `None` for a class without one.
    pub fn check_mass_per_metre(self, min_t: f64, max_t: f64) -> Option<LimitStatus> {
        self.mass_per_metre_limit_t()
            .map(|l| LimitStatus::of_interval(min_t, max_t, l))
    }
}

#[cfg(feature = "schema")]
impl utoipa::PartialSchema for LineClass {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        utoipa::openapi::ObjectBuilder::new()
            .schema_type(utoipa::openapi::schema::Type::String)
            .pattern(Some("^[A-E][1-6]?$"))
            .examples([serde_json::json!("D4")])
            .into()
    }
}

#[cfg(feature = "schema")]
impl utoipa::ToSchema for LineClass {}

impl std::str::FromStr for LineClass {
    type Err = railwim_model::InvalidInput;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            railwim_model::InvalidInput::new(
                "line_category",
                format!(
                    "must be an EN 15528 category: a letter A–E, optionally followed by a mass-per-metre class 1–6 (such as D4); got {s:?}"
                ),
            )
        };
        let mut chars = s.trim().chars();
        let axle = match chars.next() {
            Some('A') => LineCategory::A,
            Some('B') => LineCategory::B,
            Some('C') => LineCategory::C,
            Some('D') => LineCategory::D,
            Some('E') => LineCategory::E,
            _ => return Err(bad()),
        };
        let rest: String = chars.collect();
        let per_metre = match rest.as_str() {
            "" => None,
            d => match d.parse::<u8>() {
                Ok(n @ 1..=6) => Some(n),
                _ => return Err(bad()),
            },
        };
        Ok(Self { axle, per_metre })
    }
}

impl std::fmt::Display for LineClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.axle)?;
        if let Some(d) = self.per_metre {
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl LineClass {
    /// As [`FromStr`](std::str::FromStr), in any case (`d4`): what the command line takes.
    pub fn parse_any_case(s: &str) -> Result<Self, railwim_model::InvalidInput> {
        s.to_ascii_uppercase().parse()
    }
}

impl TryFrom<String> for LineClass {
    type Error = railwim_model::InvalidInput;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<LineClass> for String {
    fn from(c: LineClass) -> String {
        c.to_string()
    }
}

impl From<LineCategory> for LineClass {
    fn from(axle: LineCategory) -> Self {
        Self {
            axle,
            per_metre: None,
        }
    }
}

/// Where an axle stands against its line's limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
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

impl LimitStatus {
    /// Where the interval [min, max] stands against `limit`: within when all of it is at or
    /// below, over when all of it is above, else possibly over.
    pub fn of_interval(min: f64, max: f64, limit: f64) -> Self {
        if max <= limit {
            Self::Within
        } else if min > limit {
            Self::Over
        } else {
            Self::PossiblyOver
        }
    }

    /// The worse of two.
    pub fn worst(self, other: Self) -> Self {
        let rank = |s: Self| match s {
            Self::Within => 0,
            Self::PossiblyOver => 1,
            Self::Over => 2,
        };
        if rank(other) > rank(self) {
            other
        } else {
            self
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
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

    #[test]
    fn a_full_category_reads_its_letter_and_mass_per_metre_class() {
        let d4: LineClass = "D4".parse().unwrap();
        assert_eq!(d4.axle, LineCategory::D);
        assert_eq!(d4.mass_per_metre_limit_t(), Some(8.0));
        assert_eq!(d4.to_string(), "D4");
        let e: LineClass = "E".parse().unwrap();
        assert_eq!(e.mass_per_metre_limit_t(), None);
        for (s, t) in [
            ("A1", 5.0),
            ("B2", 6.4),
            ("C3", 7.2),
            ("E5", 8.8),
            ("E6", 10.0),
        ] {
            assert_eq!(
                s.parse::<LineClass>().unwrap().mass_per_metre_limit_t(),
                Some(t)
            );
        }
        for bad in ["F", "D7", "D0", "", "d4", "D44"] {
            assert_eq!(
                bad.parse::<LineClass>().unwrap_err().field,
                "line_category",
                "{bad}"
            );
        }
        let j: LineClass = serde_json::from_str("\"C2\"").unwrap();
        assert_eq!(serde_json::to_string(&j).unwrap(), "\"C2\"");
        assert_eq!(d4.check_mass_per_metre(7.9, 8.0), Some(LimitStatus::Within));
        assert_eq!(
            d4.check_mass_per_metre(7.9, 8.1),
            Some(LimitStatus::PossiblyOver)
        );
        assert_eq!(d4.check_mass_per_metre(8.01, 8.1), Some(LimitStatus::Over));
    }
}
