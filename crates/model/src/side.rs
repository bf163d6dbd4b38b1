//! The two rails of a track, a leaf of the model: what a wheel, a gauge pair or a flat names its
//! side with (docs/model.md §9).

use serde::{Deserialize, Serialize};

/// A rail of the track, seen in the direction of travel of the frame (left, right).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", value(rename_all = "lowercase"))]
pub enum Rail {
    Left,
    Right,
}

impl Rail {
    pub const BOTH: [Rail; 2] = [Rail::Left, Rail::Right];

    /// The rail's name as JSON, a record's column tags and a logger's CSV spell it: serde's.
    pub fn as_str(self) -> &'static str {
        crate::variant::variant_name(&self)
    }

    /// 0 for the left rail, 1 for the right: the index into a wheel pair `[left, right]`.
    pub fn index(self) -> usize {
        match self {
            Self::Left => 0,
            Self::Right => 1,
        }
    }

    pub fn other(self) -> Self {
        match self {
            Self::Left => Self::Right,
            Self::Right => Self::Left,
        }
    }
}
