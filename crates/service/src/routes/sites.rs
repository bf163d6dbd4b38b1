//! `/v1/sites`: weighing sites (docs/interface.md "Sites"), checked once when posted and
//! stored as returned; requests that name a `site_id` take their track, class, layout and sample
//! rate from here ([`resolve_site`], [`SiteFields`]).

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::{PageParams, blocking, json_text, stored_body};
use crate::AppState;
use crate::api::{SiteList, StoredSite};
use crate::clock::now_ms;
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiJson, ApiQuery, NoQuery, Page};
use crate::ids::new_id;
use crate::store::Field;
use crate::store::Table;
use railwim_model::rails::Rail;
use railwim_model::site::{Rails, Site};
use railwim_model::track::Track;
use railwim_wim::site::SiteDocument;

/// Adds a site: its document is checked once (every field, the measured profile included) and
/// stored with its new id.
#[utoipa::path(post, path = "/v1/sites", tag = "sites", operation_id = "create_site",
    request_body(content = SiteDocument, description = "The site; checked before it is stored",
        example = json!({"name": "Pinhal Novo km 12.4", "track_class": 7,
            "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25}, "sample_rate_hz": 5000.0})),
    responses((status = 201, description = "Stored; give `id` as `site_id` in requests", body = StoredSite,
        headers(("Location" = String, description = "/v1/sites/{id}")))))]
pub async fn create_site(
    State(s): State<AppState>,
    _: ApiQuery<NoQuery>,
    ApiJson(site): ApiJson<SiteDocument>,
) -> ApiResult<Response> {
    let id = new_id("site");
    let name = site.name.clone();
    let stored = StoredSite { id, site };
    // A measured profile may hold a million samples: its check (a transform) and its
    // serialization run on the blocking pool.
    let pool = s.interactive.clone();
    let (id, body) = blocking(move || {
        pool.install(|| stored.site.validate())?;
        let body = serde_json::to_string(&stored).map_err(ApiError::internal)?;
        Ok::<_, ApiError>((stored.id, body))
    })
    .await??;
    s.store.insert_site(&id, &name, &body, now_ms()).await?;
    Ok(json_text(
        StatusCode::CREATED,
        body,
        Some(&format!("/v1/sites/{id}")),
    ))
}

/// A stored site, exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/sites/{id}", tag = "sites", operation_id = "get_site",
    params(("id" = String, Path, description = "The site id", example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")),
    responses((status = 200, description = "The site", body = StoredSite)))]
pub async fn get_site(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    stored_body(s.store.site_body(&id).await?, "site", &id)
}

/// Stored sites in the order they were posted, each exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/sites", tag = "sites", operation_id = "list_sites",
    params(PageParams),
    responses((status = 200, description = "A page of sites", body = SiteList)))]
pub async fn list_sites(State(s): State<AppState>, page: Page) -> ApiResult<Response> {
    let after = super::checked_after(&s, Table::Sites, &page, 0).await?;
    let rows = s.store.list_sites(after, i64::from(page.limit) + 1).await?;
    Ok(super::body_page(&rows, page.limit))
}

/// The site a request names, read back from the store. Unknown is a 422 on `site_id`: the body
/// is wrong, not the URL.
pub(crate) async fn resolve_site(s: &AppState, id: &str) -> ApiResult<SiteDocument> {
    s.store.site(id).await?.ok_or_else(|| {
        ApiError::invalid("site_id", format!("{id:?} is not the id of a stored site"))
    })
}

/// A request that names a site and also gives a field the site gives is refused naming that
/// field (`given`): neither silently wins (docs/service.md, "Sites").
pub(crate) fn given_by_site(site_id: &str, field: &str, given: bool) -> Result<(), ApiError> {
    if given {
        return Err(ApiError::invalid(
            field,
            format!(
                "is given by site {site_id:?}: leave it out, or leave out site_id and give it yourself"
            ),
        ));
    }
    Ok(())
}

/// A record's pairs, each `(x_m, gap_m, rail)`, checked against a site's layout: a record weighed
/// at a site must be that site's, its pairs where the layout puts them (to 1 mm) with its gap, and
/// at a two-rail site each rail's pairs tagged with it, in the site's order (docs/model.md §9);
/// else the site's calibrations would judge another layout. `Err` is the field under the record
/// (`pairs`, `pairs[3].x_m`) and what is wrong.
pub(crate) fn check_record_layout(
    pairs: impl Iterator<Item = (f64, f64, Option<Rail>)>,
    layout: &Site,
) -> Result<(), (String, String)> {
    let pairs: Vec<(f64, f64, Option<Rail>)> = pairs.collect();
    let np = layout.pairs();
    let rails: Vec<Option<Rail>> = match layout.rails {
        Rails::Lumped => vec![None],
        Rails::Both => Rail::BOTH.into_iter().map(Some).collect(),
    };
    if pairs.len() != np * rails.len() {
        let has = match layout.rails {
            Rails::Lumped => format!("{np}"),
            Rails::Both => format!("{np} on each rail ({} in all)", 2 * np),
        };
        return Err((
            "pairs".into(),
            format!("holds {} pairs; the site has {has}", pairs.len()),
        ));
    }
    for rail in rails {
        let on_rail: Vec<(usize, f64, f64)> = pairs
            .iter()
            .enumerate()
            .filter(|(_, p)| p.2 == rail)
            .map(|(i, p)| (i, p.0, p.1))
            .collect();
        let which = rail.map_or(String::new(), |r| format!(" on the {} rail", r.as_str()));
        if on_rail.len() != np {
            let tagged = match rail {
                None => "untagged (the site's rails are \"lumped\")".to_string(),
                Some(r) => format!("tagged \"{}\"", r.as_str()),
            };
            return Err((
                "pairs".into(),
                format!(
                    "holds {} pairs {tagged}; the site has {np} pairs{which}",
                    on_rail.len()
                ),
            ));
        }
        for (k, (&(i, x_m, gap_m), &x)) in on_rail.iter().zip(&layout.pair_x_m).enumerate() {
            if (x_m - x).abs() > 1e-3 || (gap_m - layout.gap_m).abs() > 1e-3 {
                return Err((
                    format!("pairs[{i}].x_m"),
                    format!(
                        "is a pair at {x_m} m with a {gap_m} m gap; the site's pair {k}{which} is at {x} m with a {} m gap",
                        layout.gap_m
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Refuses a stored simulation weighed at a site it was not made for (docs/service.md "Sites"):
/// one made for the same site passes, one made for another site passes when that site has the
/// same layout and track; one made without a site is judged by what it records, its pairs
/// against the site's layout and its track's critical speed against the site's track's. A
/// refusal is a `422` naming `simulation_id`; an unknown simulation is a `404`.
pub(crate) async fn check_simulation_site(
    s: &AppState,
    simulation_id: &str,
    site_id: &str,
) -> ApiResult<()> {
    /// What a stored simulation says of where it was made (its signals' samples are skipped).
    #[derive(serde::Deserialize)]
    struct Made {
        site_id: Option<String>,
        critical_speed_mps: f64,
        signals: MadeSignals,
    }
    #[derive(serde::Deserialize)]
    struct MadeSignals {
        pairs: Vec<MadePair>,
    }
    #[derive(serde::Deserialize)]
    struct MadePair {
        x_m: f64,
        gap_m: f64,
        #[serde(default)]
        rail: Option<Rail>,
    }
    let made: Made = s
        .store
        .document(Field::SimulationBody, simulation_id)
        .await?
        .ok_or_else(|| ApiError::not_found("simulation", simulation_id))?;
    if made.site_id.as_deref() == Some(site_id) {
        return Ok(());
    }
    let doc = resolve_site(s, site_id).await?;
    let refuse = |why: String| {
        ApiError::invalid(
            "simulation_id",
            format!(
                "simulation {simulation_id} was made {why} than site {site_id:?}'s: simulate at the site (site_id) first"
            ),
        )
    };
    if let Some(other) = &made.site_id {
        let theirs = resolve_site(s, other).await?;
        return match (
            theirs.layout() == doc.layout(),
            theirs.track() == doc.track(),
        ) {
            (true, true) => Ok(()),
            (false, true) => Err(refuse(format!("at site {other:?}, on another layout"))),
            (true, false) => Err(refuse(format!("at site {other:?}, on another track"))),
            (false, false) => Err(refuse(format!(
                "at site {other:?}, on another track and layout"
            ))),
        };
    }
    let layout = Site::from_input(&doc.layout()).map_err(|e| ApiError::from(e.within("site")))?;
    let pairs = made.signals.pairs.iter().map(|p| (p.x_m, p.gap_m, p.rail));
    if let Err((field, detail)) = check_record_layout(pairs, &layout) {
        return Err(refuse(format!(
            "on another layout (its signals.{field} {detail})"
        )));
    }
    let track = doc.track();
    let critical = blocking(move || Track::from_input(&track).map(|t| t.critical_speed()))
        .await?
        .map_err(|e| ApiError::from(e.within("site.track")))?;
    if (made.critical_speed_mps / critical - 1.0).abs() > 1e-9 {
        return Err(refuse(format!(
            "on another track (its critical speed is {:.2} m/s, the site's track's {critical:.2} m/s)",
            made.critical_speed_mps
        )));
    }
    Ok(())
}
