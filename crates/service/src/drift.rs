//! A site's reference vehicles and drift monitor, the service's half (docs/service.md "Reference
//! vehicles and drift", docs/model.md §13): which vehicles of a weighed train are passages of a
//! reference, and the monitor's state from the stored passages. The monitor itself (baseline,
//! CUSUM, bias interval) is `railwim_wim::drift`, the code the study that chose its parameters
//! runs.

use std::collections::HashMap;

use crate::api::{DriftPoint, SiteDrift, StoredReference, StoredTrain};
use crate::clock::rfc3339;
use crate::store::{DriftPassageRow, NewDriftPassage, Store, StoreResult};
use railwim_wim::drift::{DriftStatus, Monitor, MonitorParams, bias, residual};
use railwim_wim::train::Identification;

/// A site's references, each with the time its baseline starts: when the newest succeeded
/// calibration of the site for its vehicle type finished (`i64::MIN` when there is none).
#[derive(Debug, Clone, Default)]
pub struct SiteReferences {
    pub references: Vec<(StoredReference, i64)>,
}

impl SiteReferences {
    /// The site's references and their baselines' starts.
    pub async fn load(store: &Store, site_id: &str) -> StoreResult<Self> {
        let stored: Vec<StoredReference> = store.reference_documents(site_id).await?;
        let mut starts: HashMap<String, i64> = HashMap::new();
        let mut references = Vec::with_capacity(stored.len());
        for r in stored {
            let start = match starts.get(&r.vehicle) {
                Some(&s) => s,
                None => {
                    let s = store
                        .newest_site_calibration_ms(site_id, &r.vehicle)
                        .await?
                        .unwrap_or(i64::MIN);
                    starts.insert(r.vehicle.clone(), s);
                    s
                }
            };
            references.push((r, start));
        }
        Ok(Self { references })
    }

    pub fn is_empty(&self) -> bool {
        self.references.is_empty()
    }

    /// The reference a weighed vehicle of type `vehicle` with tag `tag` is a passage of: the one
    /// with its tag, else the oldest of its type without a tag.
    fn matching(&self, vehicle: &str, tag: Option<&str>) -> Option<&StoredReference> {
        let of_type = || {
            self.references
                .iter()
                .map(|(r, _)| r)
                .filter(move |r| r.vehicle == vehicle)
        };
        tag.and_then(|t| of_type().find(|r| r.tag.as_deref() == Some(t)))
            .or_else(|| of_type().find(|r| r.tag.is_none()))
    }

    /// The reference passages of a weighed train: each identified (or given) and weighed vehicle
    /// that a reference matches, one passage per vehicle, at `at_ms`.
    pub fn passages_of(
        &self,
        train: &StoredTrain,
        site_id: &str,
        at_ms: i64,
        created_ms: i64,
    ) -> Vec<NewDriftPassage> {
        let tags = train.vehicle_tags.as_deref().unwrap_or(&[]);
        let mut out = Vec::new();
        for v in &train.estimate.vehicles {
            if !matches!(
                v.identification,
                Identification::Identified | Identification::Given
            ) {
                continue;
            }
            let Some(name) = v.vehicle.as_deref() else {
                continue;
            };
            let tag = tags.get(v.position).and_then(|t| t.as_deref());
            let Some(reference) = self.matching(name, tag) else {
                continue;
            };
            let (Some(e), Some(lo), Some(hi), Some(k)) = (v.estimate_n, v.min_n, v.max_n, v.k)
            else {
                continue;
            };
            let Some(r) = residual(e, lo, hi, k, reference.known_n, reference.uncertainty_rel)
            else {
                continue;
            };
            out.push(NewDriftPassage {
                site_id: site_id.to_string(),
                reference_id: reference.id.clone(),
                train_id: train.id.clone(),
                position: v.position as i64,
                at_ms,
                estimate_n: e,
                known_n: reference.known_n,
                uncertainty_rel: reference.uncertainty_rel,
                residual_rel: r.residual_rel,
                z: r.z,
                created_ms,
            });
        }
        out
    }

    /// The monitor over `passages` (in the order they were recorded): each passage of a
    /// reference stored since its baseline's start, the others (of deleted references, or before
    /// the newest calibration) left out. Also the passage that tripped it, if one did.
    pub fn evaluate(&self, passages: &[DriftPassageRow]) -> (SiteDrift, Option<DriftPassageRow>) {
        let params = MonitorParams::default();
        let mut monitor = Monitor::new(params);
        let mut series = Vec::new();
        let (mut residuals, mut uncertainties) = (Vec::new(), Vec::new());
        let mut tripped = None;
        for p in passages {
            let Some(index) = self
                .references
                .iter()
                .position(|(r, start)| r.id == p.reference_id && p.created_ms >= *start)
            else {
                continue;
            };
            let step = monitor.push(index as u64, p.z);
            if step.tripped {
                tripped = Some(p.clone());
            }
            residuals.push(p.residual_rel);
            uncertainties.push(p.uncertainty_rel);
            series.push(DriftPoint {
                train_id: p.train_id.clone(),
                at: rfc3339(p.at_ms),
                reference_id: p.reference_id.clone(),
                position: p.position,
                residual_rel: p.residual_rel,
                z: p.z,
                cusum_high: step.cusum_high,
                cusum_low: step.cusum_low,
            });
        }
        let b = bias(&residuals, &uncertainties);
        let status = monitor.status();
        let drift = SiteDrift {
            status,
            since: (status == DriftStatus::Drifting)
                .then(|| tripped.as_ref().map(|p| rfc3339(p.at_ms)))
                .flatten(),
            passages: monitor.passages(),
            baseline_passages: monitor.baseline_passages(),
            bias_rel: b.map(|b| b.bias_rel),
            bias_min_rel: b.map(|b| b.bias_min_rel),
            bias_max_rel: b.map(|b| b.bias_max_rel),
            cusum_k: params.k,
            cusum_h: params.h,
            series,
        };
        (drift, tripped)
    }
}

/// `passages` with `new` added, in the order the monitor reads them (recorded time, then stored
/// order; the new ones after every stored one of the same time).
pub fn with_new(passages: &[DriftPassageRow], new: &[NewDriftPassage]) -> Vec<DriftPassageRow> {
    let mut all = passages.to_vec();
    all.extend(new.iter().map(|p| p.as_row(i64::MAX)));
    all.sort_by_key(|p| (p.at_ms, p.seq));
    all
}
