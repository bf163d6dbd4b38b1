//! The stored documents as the types they were written from: every JSON text the store keeps is
//! parsed here, once, and nowhere else. A text that does not read as what the service wrote is
//! the store's fault (a `500` whose log names the row), never the caller's. Large texts (a
//! simulation's body runs to megabytes) are parsed on the blocking pool, so that no runtime thread
//! waits on them; small ones (a vehicle, a job's request) in place.
//!
//! What is served verbatim (`GET` of a simulation, an estimate, a site, a train, and their lists)
//! is not parsed at all: those bodies cross as the text that was stored (`Store::simulation_body`,
//! `BodyRow`).

use serde::de::DeserializeOwned;

use super::{
    Field, JobError, JobKind, JobProgress, JobRow, JobStatus, Store, StoreError, StoreResult,
    TrainFilter,
};
use crate::clock::rfc3339;
use railwim_model::vehicle::VehicleDef;
use railwim_wim::band::CalibrationDocument;
use railwim_wim::site::SiteDocument;
use railwim_wim::train::TrainInput;

/// A stored text that does not read as what was written: a fault of the service.
fn unreadable(what: &str, id: &str, e: impl std::fmt::Display) -> StoreError {
    StoreError {
        transient: None,
        detail: format!("stored {what} {id}: {e}"),
    }
}

/// Parses a small stored text in place.
fn parse<T: DeserializeOwned>(text: &str, what: &str, id: &str) -> StoreResult<T> {
    serde_json::from_str(text).map_err(|e| unreadable(what, id, e))
}

/// Parses a large stored text on the blocking pool.
async fn parse_large<T: DeserializeOwned + Send + 'static>(
    text: String,
    what: &'static str,
    id: &str,
) -> StoreResult<T> {
    tokio::task::spawn_blocking(move || serde_json::from_str::<T>(&text))
        .await
        .map_err(|e| unreadable(what, id, format!("blocking task: {e}")))?
        .map_err(|e| unreadable(what, id, e))
}

/// A user vehicle of the catalogue, with its paging position.
#[derive(Debug, Clone)]
pub struct StoredVehicle {
    pub seq: i64,
    pub id: String,
    pub definition: VehicleDef,
}

/// A stored simulation's compact passage as a single estimate reads it: a train's (it lists its
/// vehicles; a train is weighed by `POST /v1/trains`) or one vehicle's.
#[derive(Debug, Clone)]
pub enum StoredReadings {
    Train,
    Vehicle(Box<railwim_wim::estimate::PassageDocument>),
}

/// A job read back: the parts every job resource has, its request and (when asked for and
/// present) its result as the resource's own types.
pub struct Job<Req, Res> {
    pub seq: i64,
    pub id: String,
    pub status: JobStatus,
    pub progress: JobProgress,
    pub request: Req,
    pub result: Option<Res>,
    pub error: Option<JobError>,
    pub attempts: i64,
    pub created_at: String,
    pub updated_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
}

/// A stored job row as its parts; `with_result` false leaves the (large) result unread, as lists
/// do.
async fn job_from_row<Req, Res>(row: JobRow, with_result: bool) -> StoreResult<Job<Req, Res>>
where
    Req: DeserializeOwned,
    Res: DeserializeOwned + Send + 'static,
{
    let id = row.id;
    let request: Req = parse(&row.request, "job request", &id)?;
    let result = match (with_result, row.result) {
        (true, Some(r)) => Some(parse_large::<Res>(r, "job result", &id).await?),
        _ => None,
    };
    // An error that is not the JSON form (written by hand, or by an older version) is kept as
    // its message.
    let error = row.error.map(|e| {
        serde_json::from_str::<JobError>(&e).unwrap_or(JobError {
            message: e,
            field: None,
        })
    });
    Ok(Job {
        seq: row.seq,
        id,
        status: row.status,
        progress: JobProgress {
            done: row.progress_done,
            total: row.progress_total,
        },
        request,
        result,
        error,
        attempts: row.attempts,
        created_at: rfc3339(row.created_ms),
        updated_at: rfc3339(row.updated_ms),
        started_at: row.started_ms.map(rfc3339),
        finished_at: row.finished_ms.map(rfc3339),
    })
}

impl Store {
    /// A user vehicle's definition.
    pub async fn vehicle(&self, id: &str) -> StoreResult<Option<VehicleDef>> {
        match self.vehicle_definition(id).await? {
            Some(text) => Ok(Some(parse(&text, "vehicle", id)?)),
            None => Ok(None),
        }
    }

    /// Up to `limit` user vehicles after position `after`, in the order they were posted.
    pub async fn vehicles(&self, after: i64, limit: i64) -> StoreResult<Vec<StoredVehicle>> {
        self.list_vehicles(after, limit)
            .await?
            .into_iter()
            .map(|row| {
                Ok(StoredVehicle {
                    definition: parse(&row.definition, "vehicle", &row.id)?,
                    seq: row.seq,
                    id: row.id,
                })
            })
            .collect()
    }

    /// A stored site's document (its body is the document plus its `id`, checked when it was
    /// posted).
    pub async fn site(&self, id: &str) -> StoreResult<Option<SiteDocument>> {
        let Some(body) = self.site_body(id).await? else {
            return Ok(None);
        };
        // On the blocking pool: a site's measured profile may hold 1,000,000 samples.
        let doc = tokio::task::spawn_blocking(move || {
            let mut v: serde_json::Value = serde_json::from_str(&body)?;
            if let Some(o) = v.as_object_mut() {
                o.remove("id");
            }
            serde_json::from_value::<SiteDocument>(v)
        })
        .await
        .map_err(|e| unreadable("site", id, format!("blocking task: {e}")))?
        .map_err(|e| unreadable("site", id, e))?;
        Ok(Some(doc))
    }

    /// A stored document read as `T`: the response it was, or the part of it a caller needs (a
    /// simulation's signals, its loads, its site; an estimate's estimate).
    pub async fn document<T: DeserializeOwned + Send + 'static>(
        &self,
        field: Field,
        id: &str,
    ) -> StoreResult<Option<T>> {
        match self.text(field, id).await? {
            Some(text) => Ok(Some(parse_large(text, field.table().name(), id).await?)),
            None => Ok(None),
        }
    }

    /// A stored simulation's compact passage: a train's, or one vehicle's parsed.
    pub async fn simulation_passage(&self, id: &str) -> StoreResult<Option<StoredReadings>> {
        #[derive(serde::Deserialize)]
        struct Probe {
            #[serde(default)]
            vehicles: Option<serde::de::IgnoredAny>,
        }
        let Some(text) = self.simulation_readings(id).await? else {
            return Ok(None);
        };
        let probe: Probe = parse(&text, "simulation readings", id)?;
        if probe.vehicles.is_some() {
            return Ok(Some(StoredReadings::Train));
        }
        let doc = parse_large(text, "simulation readings", id).await?;
        Ok(Some(StoredReadings::Vehicle(Box::new(doc))))
    }

    /// A stored simulation's compact passage as a train's input (a one-vehicle simulation is a
    /// train of one).
    pub async fn simulation_train(&self, id: &str) -> StoreResult<Option<TrainInput>> {
        let Some(text) = self.simulation_readings(id).await? else {
            return Ok(None);
        };
        let input = tokio::task::spawn_blocking(move || TrainInput::from_stored_readings(&text))
            .await
            .map_err(|e| unreadable("simulation readings", id, format!("blocking task: {e}")))?
            .map_err(|e| unreadable("simulation readings", id, e))?;
        Ok(Some(input))
    }

    /// A site's reference vehicles (`store::drift`), in the order they were made, read as `T`.
    pub async fn reference_documents<T: DeserializeOwned>(
        &self,
        site_id: &str,
    ) -> StoreResult<Vec<T>> {
        self.references(site_id)
            .await?
            .iter()
            .map(|r| parse(&r.body, "reference", &r.id))
            .collect()
    }

    /// Up to `limit` stored trains before position `before`, newest first, that pass `filter`,
    /// each with its position and read as `T` (the batch parsed at once on the blocking pool).
    pub async fn train_documents<T: DeserializeOwned + Send + 'static>(
        &self,
        filter: &TrainFilter,
        before: i64,
        limit: i64,
    ) -> StoreResult<Vec<(i64, T)>> {
        let rows = self.list_trains(filter, before, limit).await?;
        tokio::task::spawn_blocking(move || {
            rows.into_iter()
                .map(|r| {
                    let doc = serde_json::from_str(&r.body)
                        .map_err(|e| unreadable("train at position", &r.seq.to_string(), e))?;
                    Ok((r.seq, doc))
                })
                .collect()
        })
        .await
        .map_err(|e| unreadable("trains", "batch", format!("blocking task: {e}")))?
    }

    /// Job `id` of `kind`, its request as `Req` and, with `with_result`, its result as `Res`.
    pub async fn job<Req, Res>(
        &self,
        kind: JobKind,
        id: &str,
        with_result: bool,
    ) -> StoreResult<Option<Job<Req, Res>>>
    where
        Req: DeserializeOwned,
        Res: DeserializeOwned + Send + 'static,
    {
        match self.job_of(kind, id).await? {
            Some(row) => Ok(Some(job_from_row(row, with_result).await?)),
            None => Ok(None),
        }
    }

    /// Up to `limit` jobs of `kind` after position `after`, without their results; of one site
    /// when `site_id` is given.
    pub async fn jobs<Req, Res>(
        &self,
        kind: JobKind,
        site_id: Option<&str>,
        after: i64,
        limit: i64,
    ) -> StoreResult<Vec<Job<Req, Res>>>
    where
        Req: DeserializeOwned,
        Res: DeserializeOwned + Send + 'static,
    {
        let mut out = Vec::new();
        for row in self.list_jobs_of(kind, site_id, after, limit).await? {
            out.push(job_from_row(row, false).await?);
        }
        Ok(out)
    }

    /// A calibration's status and, once it has succeeded, its document.
    pub async fn calibration_outcome(
        &self,
        id: &str,
    ) -> StoreResult<Option<(JobStatus, Option<CalibrationDocument>)>> {
        let Some(outcome) = self.job_outcome(id).await? else {
            return Ok(None);
        };
        let doc = match (outcome.status, outcome.result) {
            (JobStatus::Succeeded, Some(r)) => Some(parse_large(r, "calibration", id).await?),
            _ => None,
        };
        Ok(Some((outcome.status, doc)))
    }

    /// Up to `limit` succeeded calibrations of site `site_id` and train type `vehicle` (as the
    /// request gave it), newest first, each with its normalized request: what an estimate at the
    /// site picks from.
    pub async fn site_calibration_requests<Req: DeserializeOwned>(
        &self,
        site_id: &str,
        vehicle: &str,
        limit: i64,
    ) -> StoreResult<Vec<(String, Req)>> {
        self.site_calibrations(site_id, vehicle, limit)
            .await?
            .into_iter()
            .map(|row| {
                let req = parse(&row.request, "calibration request", &row.id)?;
                Ok((row.id, req))
            })
            .collect()
    }
}

/// A stored text as the store gives it: byte for byte, but for a row written before warnings had
/// codes, whose warning strings become `{"code": "unclassified", "message": …}` (docs/interface.md
/// "Warnings"). Only such a row is parsed: compact JSON shows it by `"warnings":["`.
pub(super) fn coded_warnings(body: String) -> String {
    if !body.contains("\"warnings\":[\"") {
        return body;
    }
    fn walk(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, item) in m.iter_mut() {
                    if k == "warnings"
                        && let serde_json::Value::Array(ws) = item
                    {
                        for w in ws.iter_mut() {
                            if let serde_json::Value::String(text) = w {
                                let warning = railwim_model::warning::Warning::new(
                                    railwim_model::warning::WarningCode::Unclassified,
                                    std::mem::take(text),
                                );
                                *w = serde_json::to_value(warning).unwrap_or_default();
                            }
                        }
                    } else {
                        walk(item);
                    }
                }
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(walk),
            _ => {}
        }
    }
    match serde_json::from_str::<serde_json::Value>(&body) {
        Ok(mut v) => {
            walk(&mut v);
            serde_json::to_string(&v).unwrap_or(body)
        }
        Err(_) => body,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the store parses comes back typed; a text that does not read as what was written is
    /// the store's fault (not transient: a 500), named by the row; a document reads as the part
    /// of it a caller asks for; an old row's warnings read as today's.
    #[tokio::test]
    async fn stored_texts_come_back_typed_or_as_the_stores_fault() {
        let store = Store::open("sqlite::memory:").await.unwrap();
        let def = VehicleDef::preset("freight-wagon").unwrap();
        let text = serde_json::to_string(&def).unwrap();
        store.insert_vehicle("veh_a", "A", &text, 1).await.unwrap();
        store
            .insert_vehicle("veh_b", "B", "{\"not\": \"a vehicle\"}", 2)
            .await
            .unwrap();
        let back = store.vehicle("veh_a").await.unwrap().unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), text);
        assert!(store.vehicle("veh_none").await.unwrap().is_none());
        let e = store.vehicle("veh_b").await.unwrap_err();
        assert!(e.transient.is_none(), "{e}");
        assert!(e.detail.starts_with("stored vehicle veh_b: "), "{e}");
        let e = store.vehicles(0, 10).await.unwrap_err();
        assert!(e.detail.starts_with("stored vehicle veh_b: "), "{e}");

        #[derive(serde::Deserialize)]
        struct Part {
            speed_mps: f64,
        }
        let body = r#"{"id":"sim_a","speed_mps":20.5,"signals":{"pairs":[]},"warnings":["old"]}"#;
        store
            .insert_simulation("sim_a", body, "{}", 3)
            .await
            .unwrap();
        let part: Part = store
            .document(Field::SimulationBody, "sim_a")
            .await
            .unwrap()
            .unwrap();
        assert_eq!(part.speed_mps, 20.5);
        let served = store.simulation_body("sim_a").await.unwrap().unwrap();
        let v: serde_json::Value = serde_json::from_str(&served).unwrap();
        assert_eq!(v["warnings"][0]["code"], "unclassified");
        assert_eq!(v["warnings"][0]["message"], "old");
        let e = store
            .document::<Part>(Field::EstimateBody, "sim_a")
            .await
            .unwrap();
        assert!(e.is_none(), "an id of another table is not found");
        store.close().await;
    }

    #[test]
    fn a_row_stored_before_warnings_had_codes_serves_them_as_unclassified() {
        let old = r#"{"a":1,"warnings":["vehicle 0 (w): far"],"by_speed":[{"warnings":["x"]}]}"#;
        let v: serde_json::Value =
            serde_json::from_str(&coded_warnings(old.to_string())).expect("JSON");
        assert_eq!(
            v,
            serde_json::json!({"a": 1,
                "warnings": [{"code": "unclassified", "message": "vehicle 0 (w): far"}],
                "by_speed": [{"warnings": [{"code": "unclassified", "message": "x"}]}]})
        );
        // A row with coded warnings (or none) is served byte for byte.
        let new =
            r#"{"warnings":[{"code":"speed_mismatch","message":"m"}],"name":"\"warnings\":[\"x"}"#;
        assert_eq!(coded_warnings(new.to_string()), new);
    }
}
