//! `/v1/webhooks`: subscriptions to the service's events and their deliveries (docs/interface.md
//! "Webhooks", docs/service.md "Events and webhooks"). A webhook's url must be on the allow-list
//! (`RAILWIM_WEBHOOK_ALLOW`); its secret signs every delivery and is never returned.

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::json_body;
use crate::AppState;
use crate::clock::{now_ms, rfc3339};
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiJson, ApiQuery, NoQuery, Page, encode_cursor};
use crate::ids::new_id;
use crate::store::{DeliveryRow, EventType, NewWebhook, WebhookRow};

/// The longest url a webhook takes, in characters.
pub const MAX_URL_CHARS: usize = 2048;
/// A secret's length, in characters: at least 16 (an HMAC key a receiver cannot guess), at most
/// 1024.
pub const MIN_SECRET_CHARS: usize = 16;
pub const MAX_SECRET_CHARS: usize = 1024;

/// `POST /v1/webhooks`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"url": "http://hooks.example.org/railwim", "events": ["train.overloaded", "job.failed"],
    "secret": "a long random string only the receiver knows"}))]
pub struct WebhookRequest {
    /// Where deliveries are posted: `http://` to a host listed in `RAILWIM_WEBHOOK_ALLOW`.
    #[schema(max_length = 2048)]
    pub url: String,
    /// The event types delivered (1 to 5, each once).
    #[schema(min_items = 1, max_items = 5)]
    pub events: Vec<EventType>,
    /// The HMAC-SHA256 key of `X-Railwim-Signature` (its UTF-8 bytes), 16 to 1024 characters;
    /// never returned.
    #[schema(min_length = 16, max_length = 1024)]
    pub secret: String,
    /// Only the events of this site (a stored site's id); absent: every site's, and those of none.
    #[serde(default)]
    pub site_id: Option<String>,
}

/// A stored webhook (its secret is never returned).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"id": "whk_0190f3a2b4c67d8e9fa0b1c2d3e4f5a6", "url": "http://hooks.example.org/railwim",
    "events": ["train.overloaded", "job.failed"], "created_at": "2026-12-24T10:00:00.000Z"}))]
pub struct Webhook {
    pub id: String,
    pub url: String,
    pub events: Vec<EventType>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site_id: Option<String>,
    pub created_at: String,
}

/// A page of webhooks.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct WebhookList {
    pub items: Vec<Webhook>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_cursor: Option<String>,
}

/// A delivery's state: `pending` (to be tried, or being tried), `delivered` (a 2xx answered),
/// `failed` (given up 24 h after the event).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum DeliveryState {
    Pending,
    Delivered,
    Failed,
}

/// One try of a delivery.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct DeliveryAttempt {
    /// When the try ended.
    pub at: String,
    /// The receiver's status code, when it answered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status_code: Option<u16>,
    /// Why there is no answer (a refused connection, a time-out, a host no longer allowed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// When the next try was scheduled, if one was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_attempt_at: Option<String>,
}

/// One event's delivery to one webhook.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"event_id": "evt_0190f3a2b4c67d8e9fa0b1c2d3e4f5a6", "type": "train.overloaded",
    "state": "pending", "created_at": "2026-12-24T10:00:00.000Z", "tries": 1,
    "next_attempt_at": "2026-12-24T10:00:01.020Z",
    "attempts": [{"at": "2026-12-24T10:00:00.020Z", "status_code": 503, "next_attempt_at": "2026-12-24T10:00:01.020Z"}]}))]
pub struct Delivery {
    pub event_id: String,
    #[serde(rename = "type")]
    pub event_type: EventType,
    pub state: DeliveryState,
    /// When the event was written.
    pub created_at: String,
    /// Tries taken up so far, a try cut short by a crash included (it has no entry in `attempts`).
    pub tries: i64,
    /// When the next try is due (pending only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_attempt_at: Option<String>,
    /// The tries' outcomes, oldest first (the newest 100).
    pub attempts: Vec<DeliveryAttempt>,
}

/// A page of deliveries.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct DeliveryList {
    pub items: Vec<Delivery>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_cursor: Option<String>,
}

fn webhook_of(row: WebhookRow) -> Webhook {
    Webhook {
        id: row.id,
        url: row.url,
        events: serde_json::from_str(&row.events).unwrap_or_default(),
        site_id: row.site_id,
        created_at: rfc3339(row.created_ms),
    }
}

fn delivery_of(row: DeliveryRow) -> Option<Delivery> {
    let state = match row.state.as_str() {
        "delivered" => DeliveryState::Delivered,
        "failed" => DeliveryState::Failed,
        _ => DeliveryState::Pending,
    };
    let event_type = serde_json::from_value(row.event_type.clone().into()).ok()?;
    Some(Delivery {
        event_id: row.event_id,
        event_type,
        state,
        created_at: rfc3339(row.created_ms),
        tries: row.tries,
        next_attempt_at: match state {
            DeliveryState::Pending => row.next_ms.map(rfc3339),
            _ => None,
        },
        attempts: serde_json::from_str(&row.log).unwrap_or_default(),
    })
}

/// A page of `items` fetched with one more than `limit`, each with its position.
fn page<T>(mut items: Vec<(i64, T)>, limit: u32) -> (Vec<T>, Option<String>) {
    let limit = limit as usize;
    let next = (items.len() > limit).then(|| {
        items.truncate(limit);
        encode_cursor(items.last().map_or(0, |i| i.0))
    });
    (items.into_iter().map(|i| i.1).collect(), next)
}

/// Subscribes a url to event types. The url's host must be listed in `RAILWIM_WEBHOOK_ALLOW`
/// (docs/service.md "Events and webhooks"); every delivery is signed with the secret, which is
/// never returned.
#[utoipa::path(post, path = "/v1/webhooks", tag = "webhooks", operation_id = "create_webhook",
    request_body(content = WebhookRequest, description = "The subscription"),
    responses((status = 201, description = "Stored; deliveries start with the next event", body = Webhook,
        headers(("Location" = String, description = "/v1/webhooks/{id}")))))]
pub async fn create_webhook(
    State(s): State<AppState>,
    _: ApiQuery<NoQuery>,
    ApiJson(req): ApiJson<WebhookRequest>,
) -> ApiResult<Response> {
    if req.url.chars().count() > MAX_URL_CHARS {
        return Err(ApiError::invalid(
            "url",
            format!("must be at most {MAX_URL_CHARS} characters"),
        ));
    }
    s.webhooks
        .allow
        .check_url(&req.url)
        .map_err(|why| ApiError::invalid("url", why))?;
    if req.events.is_empty() {
        return Err(ApiError::invalid(
            "events",
            "must list at least one event type",
        ));
    }
    for (i, e) in req.events.iter().enumerate() {
        if req.events[..i].contains(e) {
            return Err(ApiError::invalid(
                &format!("events[{i}]"),
                format!("{:?} is listed twice", e.as_str()),
            ));
        }
    }
    let secret_chars = req.secret.chars().count();
    if !(MIN_SECRET_CHARS..=MAX_SECRET_CHARS).contains(&secret_chars) {
        return Err(ApiError::invalid(
            "secret",
            format!(
                "must be {MIN_SECRET_CHARS} to {MAX_SECRET_CHARS} characters (got {secret_chars})"
            ),
        ));
    }
    if let Some(site) = &req.site_id
        && s.store.site_body(site).await?.is_none()
    {
        return Err(ApiError::invalid(
            "site_id",
            format!("{site:?} is not the id of a stored site"),
        ));
    }
    let id = new_id("whk");
    let events = serde_json::to_string(&req.events).map_err(ApiError::internal)?;
    let mask = req.events.iter().fold(0, |m, e| m | e.bit());
    let created_ms = now_ms();
    s.store
        .insert_webhook(&NewWebhook {
            id: &id,
            url: &req.url,
            events: &events,
            event_mask: mask,
            secret: &req.secret,
            site_id: req.site_id.as_deref(),
            created_ms,
        })
        .await?;
    let hook = Webhook {
        id: id.clone(),
        url: req.url,
        events: req.events,
        site_id: req.site_id,
        created_at: rfc3339(created_ms),
    };
    json_body(
        StatusCode::CREATED,
        &hook,
        Some(&format!("/v1/webhooks/{id}")),
    )
}

/// The webhooks, in the order they were made (without their secrets).
#[utoipa::path(get, path = "/v1/webhooks", tag = "webhooks", operation_id = "list_webhooks",
    params(super::PageParams),
    responses((status = 200, description = "A page of webhooks", body = WebhookList)))]
pub async fn list_webhooks(State(s): State<AppState>, page_: Page) -> ApiResult<Response> {
    let last = if page_.after.is_some() {
        s.store.last_webhook_position().await?
    } else {
        None
    };
    let after = page_.within(1, last, 0)?;
    let rows = s
        .store
        .list_webhooks(after, i64::from(page_.limit) + 1)
        .await?;
    let (items, next_cursor) = page(
        rows.into_iter().map(|r| (r.seq, webhook_of(r))).collect(),
        page_.limit,
    );
    json_body(StatusCode::OK, &WebhookList { items, next_cursor }, None)
}

/// Deletes a webhook and its deliveries: no further try is made.
#[utoipa::path(delete, path = "/v1/webhooks/{id}", tag = "webhooks", operation_id = "delete_webhook",
    params(("id" = String, Path, description = "The webhook id", example = "whk_0190f3a2b4c67d8e9fa0b1c2d3e4f5a6")),
    responses((status = 204, description = "Deleted")))]
pub async fn delete_webhook(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    if s.store.delete_webhook(&id).await? {
        Ok(StatusCode::NO_CONTENT.into_response())
    } else {
        Err(ApiError::not_found("webhook", &id))
    }
}

/// A webhook's deliveries, one per event it was subscribed to when the event was written, oldest
/// first, each with its tries.
#[utoipa::path(get, path = "/v1/webhooks/{id}/deliveries", tag = "webhooks", operation_id = "list_webhook_deliveries",
    params(("id" = String, Path, description = "The webhook id", example = "whk_0190f3a2b4c67d8e9fa0b1c2d3e4f5a6"),
        super::PageParams),
    responses((status = 200, description = "A page of deliveries", body = DeliveryList)))]
pub async fn list_deliveries(
    State(s): State<AppState>,
    Path(id): Path<String>,
    page_: Page,
) -> ApiResult<Response> {
    if s.store.webhook(&id).await?.is_none() {
        return Err(ApiError::not_found("webhook", &id));
    }
    let last = if page_.after.is_some() {
        s.store.last_delivery_position(&id).await?
    } else {
        None
    };
    let after = page_.within(1, last, 0)?;
    let rows = s
        .store
        .list_deliveries(&id, after, i64::from(page_.limit) + 1)
        .await?;
    let (items, next_cursor) = page(
        rows.into_iter()
            .filter_map(|r| {
                let seq = r.seq;
                delivery_of(r).map(|d| (seq, d))
            })
            .collect(),
        page_.limit,
    );
    json_body(StatusCode::OK, &DeliveryList { items, next_cursor }, None)
}
