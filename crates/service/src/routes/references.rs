//! `/v1/sites/{id}/references` and `/v1/sites/{id}/drift`: a site's reference vehicles (vehicles
//! of known axle loads) and the drift monitor their passages feed (docs/service.md "Reference
//! vehicles and drift", docs/model.md §13). The matching of a train's vehicles and the monitor's
//! state are `crate::drift`.

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use super::json_body;
use crate::AppState;
use crate::api::{ReferenceList, ReferenceRequest, SiteDrift, StoredReference};
use crate::clock::{now_ms, rfc3339};
use crate::drift::SiteReferences;
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiJson, ApiQuery, NoQuery};
use crate::ids::new_id;
use crate::store::{MAX_REFERENCES_PER_SITE, NewReference};

/// The default one standard uncertainty of a reference's known loads (relative).
pub const DEFAULT_UNCERTAINTY_REL: f64 = 0.005;
/// The largest uncertainty a reference may claim: beyond it, it is no reference.
pub const MAX_UNCERTAINTY_REL: f64 = 0.1;
/// The most axles a reference lists.
pub const MAX_REFERENCE_AXLES: usize = 64;
/// The largest axle load a reference gives (N).
pub const MAX_AXLE_LOAD_N: f64 = 1e7;

/// The site of the URL: a 404 when there is none.
async fn site_of_path(s: &AppState, id: &str) -> ApiResult<()> {
    match s.store.site(id).await? {
        Some(_) => Ok(()),
        None => Err(ApiError::not_found("site", id)),
    }
}

/// A reference request checked field by field: the stored reference, or a 422 naming the field.
fn checked(
    req: ReferenceRequest,
    id: String,
    site_id: &str,
    axles_of_type: Option<usize>,
    created_ms: i64,
) -> ApiResult<StoredReference> {
    let name = req.name.trim().to_string();
    let n = name.chars().count();
    if n == 0 || n > 100 {
        return Err(ApiError::invalid("name", "must be 1 to 100 characters"));
    }
    let vehicle = req.vehicle.trim().to_string();
    if vehicle.is_empty() || vehicle.chars().count() > 100 {
        return Err(ApiError::invalid(
            "vehicle",
            "must be a vehicle type's name, 1 to 100 characters",
        ));
    }
    let loads = req.axle_loads_n;
    if loads.is_empty() || loads.len() > MAX_REFERENCE_AXLES {
        return Err(ApiError::invalid(
            "axle_loads_n",
            format!("must list 1 to {MAX_REFERENCE_AXLES} axle loads"),
        ));
    }
    for (i, &l) in loads.iter().enumerate() {
        if !(l.is_finite() && l > 0.0 && l <= MAX_AXLE_LOAD_N) {
            return Err(ApiError::invalid(
                &format!("axle_loads_n[{i}]"),
                format!("must be a load above 0 and at most {MAX_AXLE_LOAD_N:e} N (got {l})"),
            ));
        }
    }
    if let Some(axles) = axles_of_type
        && axles != loads.len()
    {
        return Err(ApiError::invalid(
            "axle_loads_n",
            format!(
                "lists {} axle loads; a {vehicle} has {axles} axles",
                loads.len()
            ),
        ));
    }
    let uncertainty_rel = req.uncertainty_rel.unwrap_or(DEFAULT_UNCERTAINTY_REL);
    if !(uncertainty_rel.is_finite() && (0.0..=MAX_UNCERTAINTY_REL).contains(&uncertainty_rel)) {
        return Err(ApiError::invalid(
            "uncertainty_rel",
            format!(
                "must be a relative standard uncertainty from 0 to {MAX_UNCERTAINTY_REL} (got {uncertainty_rel})"
            ),
        ));
    }
    let tag = match req.tag {
        Some(t) => {
            let t = t.trim().to_string();
            if t.is_empty() || t.chars().count() > 64 {
                return Err(ApiError::invalid("tag", "must be 1 to 64 characters"));
            }
            Some(t)
        }
        None => None,
    };
    Ok(StoredReference {
        id,
        site_id: site_id.to_string(),
        name,
        vehicle,
        known_n: loads.iter().sum(),
        axle_loads_n: loads,
        uncertainty_rel,
        tag,
        created_at: rfc3339(created_ms),
    })
}

/// Adds a reference vehicle to a site: its identified passages from now on feed the site's drift
/// monitor.
#[utoipa::path(post, path = "/v1/sites/{id}/references", tag = "sites", operation_id = "create_reference",
    params(("id" = String, Path, description = "The site id", example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")),
    request_body(content = ReferenceRequest, description = "The reference vehicle"),
    responses((status = 201, description = "Stored", body = StoredReference,
        headers(("Location" = String, description = "/v1/sites/{id}/references")))))]
pub async fn create_reference(
    State(s): State<AppState>,
    Path(site_id): Path<String>,
    _: ApiQuery<NoQuery>,
    ApiJson(req): ApiJson<ReferenceRequest>,
) -> ApiResult<Response> {
    site_of_path(&s, &site_id).await?;
    let (_, vehicles) = super::trains::catalogue(&s).await?;
    let axles = vehicles
        .iter()
        .find(|v| v.name == req.vehicle.trim())
        .map(|v| v.axles.len());
    let now = now_ms();
    let stored = checked(req, new_id("ref"), &site_id, axles, now)?;
    if s.store.references(&site_id).await?.len() as i64 >= MAX_REFERENCES_PER_SITE {
        return Err(ApiError::invalid(
            "name",
            format!(
                "site {site_id:?} has {MAX_REFERENCES_PER_SITE} references already: delete one first"
            ),
        ));
    }
    let body = serde_json::to_string(&stored).map_err(ApiError::internal)?;
    s.store
        .insert_reference(&NewReference {
            id: &stored.id,
            site_id: &site_id,
            vehicle: &stored.vehicle,
            tag: stored.tag.as_deref(),
            body: &body,
            created_ms: now,
        })
        .await?;
    Ok(super::json_text(
        StatusCode::CREATED,
        body,
        Some(&format!("/v1/sites/{site_id}/references")),
    ))
}

/// A site's reference vehicles, in the order they were made.
#[utoipa::path(get, path = "/v1/sites/{id}/references", tag = "sites", operation_id = "list_references",
    params(("id" = String, Path, description = "The site id", example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")),
    responses((status = 200, description = "The site's references", body = ReferenceList)))]
pub async fn list_references(
    State(s): State<AppState>,
    Path(site_id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    site_of_path(&s, &site_id).await?;
    let items: Vec<StoredReference> = s.store.reference_documents(&site_id).await?;
    json_body(StatusCode::OK, &ReferenceList { items }, None)
}

/// Deletes a site's reference vehicle and its passages: the monitor forgets them.
#[utoipa::path(delete, path = "/v1/sites/{id}/references/{ref_id}", tag = "sites", operation_id = "delete_reference",
    params(("id" = String, Path, description = "The site id", example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9"),
        ("ref_id" = String, Path, description = "The reference id", example = "ref_0193f0c2a1b27c3d8e4f5a6b7c8d9e0f")),
    responses((status = 204, description = "Deleted")))]
pub async fn delete_reference(
    State(s): State<AppState>,
    Path((site_id, ref_id)): Path<(String, String)>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    site_of_path(&s, &site_id).await?;
    if s.store.delete_reference(&site_id, &ref_id).await? {
        Ok(StatusCode::NO_CONTENT.into_response())
    } else {
        Err(ApiError::not_found("reference", &ref_id))
    }
}

/// The site's drift monitor: its state, the absolute bias against the references' known masses,
/// and every reference passage since the calibrations that cover them with its residual and the
/// CUSUMs (docs/model.md §13).
#[utoipa::path(get, path = "/v1/sites/{id}/drift", tag = "sites", operation_id = "get_site_drift",
    params(("id" = String, Path, description = "The site id", example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")),
    responses((status = 200, description = "The drift monitor", body = SiteDrift)))]
pub async fn get_drift(
    State(s): State<AppState>,
    Path(site_id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    site_of_path(&s, &site_id).await?;
    let drift = site_drift(&s, &site_id).await?;
    json_body(StatusCode::OK, &drift, None)
}

/// The drift monitor of a site (known to exist).
pub(crate) async fn site_drift(s: &AppState, site_id: &str) -> ApiResult<SiteDrift> {
    let refs = SiteReferences::load(&s.store, site_id).await?;
    let passages = s.store.drift_passages(site_id).await?;
    Ok(refs.evaluate(&passages).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn req(loads: Vec<f64>) -> ReferenceRequest {
        ReferenceRequest {
            name: "wagon".into(),
            vehicle: "freight-wagon".into(),
            axle_loads_n: loads,
            uncertainty_rel: None,
            tag: None,
        }
    }

    #[test]
    fn a_reference_is_checked_field_by_field() {
        let ok = checked(req(vec![1e5, 2e5]), "ref_a".into(), "site_a", Some(2), 0).unwrap();
        assert_eq!(ok.known_n, 3e5);
        assert_eq!(ok.uncertainty_rel, DEFAULT_UNCERTAINTY_REL);
        let field = |r: ReferenceRequest, axles| {
            checked(r, "ref_a".into(), "site_a", axles, 0)
                .unwrap_err()
                .problem()
                .field
        };
        assert_eq!(
            field(req(vec![1e5; 3]), Some(4)).as_deref(),
            Some("axle_loads_n")
        );
        // An unknown type is taken as given.
        assert!(checked(req(vec![1e5; 3]), "ref_a".into(), "site_a", None, 0).is_ok());
        assert_eq!(
            field(req(vec![1e5, -1.0]), None).as_deref(),
            Some("axle_loads_n[1]")
        );
        assert_eq!(field(req(vec![]), None).as_deref(), Some("axle_loads_n"));
        let mut r = req(vec![1e5]);
        r.uncertainty_rel = Some(0.5);
        assert_eq!(field(r, None).as_deref(), Some("uncertainty_rel"));
        let mut r = req(vec![1e5]);
        r.tag = Some("  ".into());
        assert_eq!(field(r, None).as_deref(), Some("tag"));
        let mut r = req(vec![1e5]);
        r.name = String::new();
        assert_eq!(field(r, None).as_deref(), Some("name"));
    }
}
