//! Engineering studies (docs/studies.md): how much the set-up moves the measured load (the
//! sensitivity study, Pintão et al. 2022 §4 and Table 5), and which layout of gauge pairs gives an
//! interval narrow enough (the layout study). Synchronous like the rest of the method; progress and
//! cancellation through [`crate::Progress`].
//!
//! [`StudyRequest`] and [`StudyReport`] are the studies as one type each, tagged by `kind`: what
//! the service queues as a job (`POST /v1/studies`, docs/service.md "Studies"), checks before it
//! stores it, counts progress in ([`StudyRequest::steps`]) and runs ([`StudyRequest::run`]).

pub mod flats;
pub mod layout;
pub mod sensitivity;
pub mod sleepers;
pub mod tread;

use serde::{Deserialize, Serialize};

use super::{Progress, WimError};
use layout::{LayoutReport, LayoutSpec};
use railwim_model::InvalidInput;
use sensitivity::{SensitivityReport, SensitivitySpec};

/// A study to run: its `kind` and, beside it, that study's own fields (each omitted one takes the
/// default grid's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StudyRequest {
    /// The sensitivity study (docs/studies.md "Sensitivity").
    Sensitivity(SensitivitySpec),
    /// The layout study (docs/studies.md "Layout").
    Layout(LayoutSpec),
}

/// A study's result, tagged by the same `kind` as its request.
// One report is made per job and moved once, into its JSON: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StudyReport {
    Sensitivity(SensitivityReport),
    Layout(LayoutReport),
}

impl StudyRequest {
    /// The names `kind` takes, in the order of the variants.
    pub const KINDS: [&'static str; 2] = ["sensitivity", "layout"];

    /// The `kind` of this request.
    pub fn kind(&self) -> &'static str {
        match self {
            StudyRequest::Sensitivity(_) => "sensitivity",
            StudyRequest::Layout(_) => "layout",
        }
    }

    /// Every check the study makes before it runs (fields named as in the request, e.g.
    /// `speeds_mps[2]`): what makes a bad study a refusal rather than a failed job.
    pub fn check(&self) -> Result<(), InvalidInput> {
        match self {
            StudyRequest::Sensitivity(spec) => spec.check().map(|_| ()),
            StudyRequest::Layout(spec) => spec.check().map(|_| ()),
        }
    }

    /// The steps progress counts to: the sensitivity study's cells; the layout study's profiles
    /// and layouts per speed and gap ([`layout::LayoutPlan::steps`]; 0 for a request its check
    /// refuses).
    pub fn steps(&self) -> usize {
        match self {
            StudyRequest::Sensitivity(spec) => spec.cells(),
            StudyRequest::Layout(spec) => spec.check().map_or(0, |plan| plan.steps()),
        }
    }

    /// The factors of the study's work, each the request field that sets it and its count, in
    /// the order a budget names them (docs/service.md "Limits"): the layout study's
    /// [`layout::LayoutPlan::work`]; empty for a layout request its check refuses and for the
    /// sensitivity study, which its rows bound ([`sensitivity::MAX_ROWS`]).
    pub fn work(&self) -> Vec<(&'static str, u64)> {
        match self {
            StudyRequest::Sensitivity(_) => Vec::new(),
            StudyRequest::Layout(spec) => spec.check().map_or(Vec::new(), |p| p.work().to_vec()),
        }
    }

    /// Runs the study; `progress(done, total)` counts [`StudyRequest::steps`], and returning
    /// `false` cancels it.
    pub fn run(&self, progress: Progress<'_>) -> Result<StudyReport, WimError> {
        match self {
            StudyRequest::Sensitivity(spec) => {
                sensitivity::sensitivity(spec, progress).map(StudyReport::Sensitivity)
            }
            StudyRequest::Layout(spec) => {
                layout::layout_study(spec, progress).map(StudyReport::Layout)
            }
        }
    }
}
