//! A train as the CLI and the service take it (docs/interface.md "Estimating a train"): a raw
//! record (JSON signals or a logger CSV file read into them) or a train passage in readings form,
//! weighed in one call: phase 1 (axles, speeds, vehicles), then [`estimate_train`].

use serde::{Deserialize, Serialize};
use std::borrow::Borrow;

use super::{TrainAxles, TrainEstimate, TrainPassage, estimate_train};
use crate::band::CalibrationDocument;
use crate::calibration::CalibrationMethod;
use crate::estimate::EstimateOptions;
use crate::identify::{Candidate, read_train};
use crate::railway::Signals;
use railwim_model::InvalidInput;
use railwim_model::vehicle::Vehicle;

/// A train passage: raw signals `{sample_rate_hz, pairs}` (its axles and vehicles found from the
/// record) or a train passage's readings with its `vehicles` (a `simulate --train` output).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum TrainInput {
    Passage(TrainPassage),
    Signals(Signals),
}

impl<'de> Deserialize<'de> for TrainInput {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        // Read whole to tell the two forms apart, without losing a duplicate key.
        let v = UniqueKeys::deserialize(d)?.0;
        let has = |k: &str| v.get(k).is_some();
        if has("pair_readings_n") {
            if !has("vehicles") {
                return Err(D::Error::custom(
                    "vehicles: a passage given by its readings must list its vehicles ({vehicle, first_axle, axle_count}, a `simulate --train` output); one vehicle's passage is estimated with POST /v1/estimates",
                ));
            }
            serde_json::from_value(v)
                .map(Self::Passage)
                .map_err(D::Error::custom)
        } else if has("pairs") || has("sample_rate_hz") {
            // A record is its rate, its start and its pairs: anything else would be dropped.
            if let Some(k) = v.as_object().and_then(|o| {
                o.keys()
                    .find(|k| !["sample_rate_hz", "t0_s", "pairs"].contains(&k.as_str()))
            }) {
                return Err(D::Error::custom(format!(
                    "unknown field `{k}`: raw signals are sample_rate_hz, t0_s and pairs"
                )));
            }
            serde_json::from_value(v)
                .map(Self::Signals)
                .map_err(D::Error::custom)
        } else {
            Err(D::Error::custom(
                "a train passage needs sample_rate_hz and pairs (raw signals), or pair_readings_n and vehicles (a simulated train)",
            ))
        }
    }
}

/// A JSON value read whole, as `serde_json::Value` reads it, except that a key given twice in an
/// object, at any depth, is refused with serde's own words ("duplicate field `k`") rather than
/// the last one silently kept: a body that must be read whole before its type is known (a train
/// passage's form, a study's `kind`) refuses duplicates as a typed body does.
#[derive(Debug, Clone, PartialEq)]
pub struct UniqueKeys(pub serde_json::Value);

impl<'de> Deserialize<'de> for UniqueKeys {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(UniqueKeysVisitor).map(UniqueKeys)
    }
}

struct UniqueKeysVisitor;

impl<'de> serde::de::Visitor<'de> for UniqueKeysVisitor {
    type Value = serde_json::Value;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_i64<E>(self, v: i64) -> Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_u64<E>(self, v: u64) -> Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_f64<E>(self, v: f64) -> Result<Self::Value, E> {
        // JSON has no NaN or infinity: every f64 it gives is a number.
        Ok(serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, Into::into))
    }

    fn visit_str<E>(self, v: &str) -> Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_string<E>(self, v: String) -> Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }

    fn visit_none<E>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }

    fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        UniqueKeys::deserialize(d).map(|u| u.0)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
        while let Some(UniqueKeys(v)) = seq.next_element()? {
            out.push(v);
        }
        Ok(serde_json::Value::Array(out))
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        use serde::de::Error;
        let mut out = serde_json::Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(A::Error::custom(format!("duplicate field `{key}`")));
            }
            let UniqueKeys(v) = map.next_value()?;
            out.insert(key, v);
        }
        Ok(serde_json::Value::Object(out))
    }
}

impl TrainInput {
    /// A stored simulation's compact readings as a train passage: a train's as stored, one
    /// vehicle's (its readings and `vehicle` name) as a train of that one vehicle.
    pub fn from_stored_readings(json: &str) -> Result<Self, serde_json::Error> {
        let mut v: serde_json::Value = serde_json::from_str(json)?;
        if v.get("vehicles").is_none() {
            let axles = v
                .get("pair_readings_n")
                .and_then(|r| r.as_array())
                .map_or(0, Vec::len);
            let name = v
                .get("vehicle")
                .and_then(|n| n.as_str())
                .unwrap_or("unnamed")
                .to_string();
            v["vehicles"] =
                serde_json::json!([{"vehicle": name, "first_axle": 0, "axle_count": axles}]);
        }
        serde_json::from_value(v)
    }
}

/// The vehicles a raw record's axles are matched against: the catalogue's, and the train type of
/// every `vehicle`-method calibration given that the catalogue does not already hold (by name):
/// a calibration records its vehicle's axle positions.
pub fn candidates_with_calibrations<C: Borrow<CalibrationDocument>>(
    catalogue: &[Candidate],
    cals: &[C],
) -> Vec<Candidate> {
    let mut out = catalogue.to_vec();
    for doc in cals.iter().map(Borrow::borrow) {
        let c = match doc {
            CalibrationDocument::Single(c) => c,
            CalibrationDocument::Band(b) => match b.by_speed.first() {
                Some(c) => c,
                None => continue,
            },
        };
        if c.method != CalibrationMethod::Vehicle || out.iter().any(|k| k.name == c.vehicle) {
            continue;
        }
        if let Some(p) = &c.axle_positions_m {
            out.push(Candidate {
                name: c.vehicle.clone(),
                axle_positions_m: p.clone(),
            });
        }
    }
    out
}

/// Phase 1 of a train: from its raw record, or from its readings.
pub fn train_axles(
    input: &TrainInput,
    candidates: &[Candidate],
    quiet_m: f64,
) -> Result<TrainAxles, InvalidInput> {
    match input {
        TrainInput::Passage(p) => p.axles(),
        TrainInput::Signals(s) => read_train(s, candidates, quiet_m),
    }
}

/// Weighs a train given as the CLI and the service take it: phase 1 against the catalogue and the
/// calibrations' train types, then every axle, running gear, vehicle and the train.
pub fn estimate_train_input<C: Borrow<CalibrationDocument>>(
    input: &TrainInput,
    cals: &[C],
    catalogue: &[Candidate],
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
    opts: &EstimateOptions,
) -> Result<TrainEstimate, InvalidInput> {
    crate::estimate::check::options(opts)?;
    let candidates = candidates_with_calibrations(catalogue, cals);
    let axles = train_axles(input, &candidates, opts.quiet_m)?;
    estimate_train(cals, &axles, lookup, opts)
}
