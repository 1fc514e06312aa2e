//! Webhook subscriptions (`/v1/webhooks`): create with a URL and the event types, list,
//! delete, rotate the secret, read the delivery log, ask for a redelivery.

use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::auth::Tenant;
use super::error::ApiError;
use super::state::{json_error, ApiState};
use crate::service::webhooks::signing::{new_secret, secret_key};
use crate::service::webhooks::ssrf::check_url;
use crate::service::webhooks::Redelivery;
use crate::service::webhooks::{Delivery, Subscription, EVENT_TYPES};

/// Most subscriptions per tenant.
const MAX_SUBSCRIPTIONS: usize = 50;

/// `POST /v1/webhooks`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"url": "https://ops.example.com/quakedrive", "events": ["event.assessed"]}))]
pub struct NewSubscription {
    /// Where deliveries are POSTed (http or https; a private address only when the
    /// server allows it).
    pub url: String,
    /// The event types: `event.assessed`, `event.failed`.
    pub events: Vec<String>,
    /// The signing secret, `whsec_` + base64 of 24 to 64 bytes (default: generated).
    #[serde(default)]
    pub secret: Option<String>,
    /// What it is for.
    #[serde(default)]
    #[schema(max_length = 200)]
    pub description: Option<String>,
}

/// `POST /v1/webhooks/{id}/rotate-secret`.
#[derive(Debug, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RotateSecret {
    /// The new secret (default: generated).
    #[serde(default)]
    pub secret: Option<String>,
}

/// A subscription with its secret (answered on creation and rotation only).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct SubscriptionCreated {
    /// The subscription.
    pub subscription: Subscription,
    /// The signing secret (`whsec_...`): keep it to verify deliveries.
    pub secret: String,
}

/// The tenant's subscriptions.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct SubscriptionPage {
    /// Oldest first.
    pub items: Vec<Subscription>,
}

/// A subscription's deliveries.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct DeliveryPage {
    /// Newest first, each with its attempts.
    pub items: Vec<Delivery>,
}

/// Query of the delivery log.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct DeliveryQuery {
    /// How many (1 to 100, default 20).
    limit: Option<i64>,
}

fn checked_secret(given: Option<String>) -> Result<String, ApiError> {
    match given {
        Some(s) => {
            secret_key(&s).map_err(|e| ApiError::BadRequest(format!("secret: {e}")))?;
            Ok(s)
        }
        None => new_secret().map_err(ApiError::Internal),
    }
}

async fn owned(state: &ApiState, tenant: &str, id: &str) -> Result<Subscription, ApiError> {
    state
        .shared
        .store
        .subscription(tenant, id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no webhook subscription {id}")))
}

/// `POST /v1/webhooks`: a subscription; its secret is in the answer (only here).
#[utoipa::path(post, path = "/v1/webhooks", tag = "webhooks",
    request_body = NewSubscription,
    responses(
        (status = 201, description = "Subscribed; `Location` names it; `secret` signs every delivery", body = SubscriptionCreated),
        (status = 400, description = "The URL is not http(s) or points at a private address, an event type is unknown, the secret is not `whsec_` base64 (named)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_subscription(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    body: Result<Json<NewSubscription>, axum::extract::rejection::JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(new) = body.map_err(json_error)?;
    let url =
        check_url(&new.url, &state.shared.webhooks.addresses).map_err(ApiError::BadRequest)?;
    if new.events.is_empty() {
        return Err(ApiError::BadRequest(format!(
            "events: give at least one of {}",
            EVENT_TYPES.join(", ")
        )));
    }
    for (i, e) in new.events.iter().enumerate() {
        if !EVENT_TYPES.contains(&e.as_str()) {
            return Err(ApiError::BadRequest(format!(
                "events[{i}]: `{e}` is not one of {}",
                EVENT_TYPES.join(", ")
            )));
        }
    }
    if new
        .description
        .as_ref()
        .is_some_and(|d| d.chars().count() > 200)
    {
        return Err(ApiError::BadRequest(
            "description: at most 200 characters".into(),
        ));
    }
    if state.shared.store.subscriptions(&tenant).await?.len() >= MAX_SUBSCRIPTIONS {
        return Err(ApiError::Conflict(format!(
            "you have {MAX_SUBSCRIPTIONS} subscriptions, the most there may be: delete one first"
        )));
    }
    let secret = checked_secret(new.secret)?;
    let mut events = new.events;
    events.dedup();
    let subscription = state
        .shared
        .store
        .create_subscription(
            &tenant,
            url.as_str(),
            new.description.as_deref(),
            &events,
            &secret,
        )
        .await?;
    let location = format!("/v1/webhooks/{}", subscription.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(SubscriptionCreated {
            subscription,
            secret,
        }),
    )
        .into_response())
}

/// `GET /v1/webhooks`.
#[utoipa::path(get, path = "/v1/webhooks", tag = "webhooks",
    responses((status = 200, description = "Your subscriptions (never their secrets)", body = SubscriptionPage)))]
pub async fn list_subscriptions(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
) -> Result<Json<SubscriptionPage>, ApiError> {
    Ok(Json(SubscriptionPage {
        items: state.shared.store.subscriptions(&tenant).await?,
    }))
}

/// `GET /v1/webhooks/{id}`.
#[utoipa::path(get, path = "/v1/webhooks/{id}", tag = "webhooks",
    params(("id" = String, Path, description = "The subscription's id")),
    responses(
        (status = 200, description = "The subscription", body = Subscription),
        (status = 404, description = "No such subscription", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_subscription(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<Subscription>, ApiError> {
    Ok(Json(owned(&state, &tenant, &id).await?))
}

/// `DELETE /v1/webhooks/{id}`.
#[utoipa::path(delete, path = "/v1/webhooks/{id}", tag = "webhooks",
    params(("id" = String, Path, description = "The subscription's id")),
    responses(
        (status = 204, description = "Deleted with its delivery log; nothing more is delivered"),
        (status = 404, description = "No such subscription", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_subscription(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    if state.shared.store.delete_subscription(&tenant, &id).await? {
        Ok(StatusCode::NO_CONTENT.into_response())
    } else {
        Err(ApiError::NotFound(format!("no webhook subscription {id}")))
    }
}

/// `POST /v1/webhooks/{id}/rotate-secret`: a new secret; the old one keeps signing (a
/// second `v1,` entry) for 24 hours, so receivers can switch without losing a delivery.
#[utoipa::path(post, path = "/v1/webhooks/{id}/rotate-secret", tag = "webhooks",
    params(("id" = String, Path, description = "The subscription's id")),
    request_body(content = Option<RotateSecret>, content_type = "application/json", description = "A secret of your own; leave the body out for a generated one"),
    responses(
        (status = 200, description = "Rotated: the new secret", body = SubscriptionCreated),
        (status = 400, description = "The secret given is not `whsec_` base64 of 24 to 64 bytes", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such subscription", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn rotate_secret(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
    body: axum::body::Bytes,
) -> Result<Json<SubscriptionCreated>, ApiError> {
    // The body may be left out (a generated secret).
    let asked: RotateSecret = if body.iter().all(u8::is_ascii_whitespace) {
        RotateSecret::default()
    } else {
        serde_json::from_slice(&body)
            .map_err(|e| ApiError::BadRequest(format!("request body: {e}")))?
    };
    let secret = checked_secret(asked.secret)?;
    let subscription = state
        .shared
        .store
        .rotate_secret(&tenant, &id, &secret, state.shared.webhooks.rotation_grace)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no webhook subscription {id}")))?;
    Ok(Json(SubscriptionCreated {
        subscription,
        secret,
    }))
}

/// `GET /v1/webhooks/{id}/deliveries`: the delivery log.
#[utoipa::path(get, path = "/v1/webhooks/{id}/deliveries", tag = "webhooks",
    params(("id" = String, Path, description = "The subscription's id"), DeliveryQuery),
    responses(
        (status = 200, description = "Its deliveries, newest first, each with every attempt (status, duration, the start of the answer, the error)", body = DeliveryPage),
        (status = 404, description = "No such subscription", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_deliveries(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
    query: Result<Query<DeliveryQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Json<DeliveryPage>, ApiError> {
    let Query(q) = query.map_err(super::state::query_error)?;
    let limit = q.limit.unwrap_or(20);
    if !(1..=100).contains(&limit) {
        return Err(ApiError::BadRequest(format!(
            "limit: {limit} is not 1 to 100"
        )));
    }
    owned(&state, &tenant, &id).await?;
    Ok(Json(DeliveryPage {
        items: state.shared.store.deliveries(&id, limit).await?,
    }))
}

/// `POST /v1/webhooks/{id}/deliveries/{delivery}/redeliver`.
#[utoipa::path(post, path = "/v1/webhooks/{id}/deliveries/{delivery}/redeliver", tag = "webhooks",
    params(("id" = String, Path, description = "The subscription's id"), ("delivery" = String, Path, description = "The delivery's id")),
    responses(
        (status = 202, description = "Queued for an attempt now (once: a manual attempt is not retried)"),
        (status = 404, description = "No such delivery of this subscription", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "An attempt is in flight; ask again when it ended", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn redeliver(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, delivery)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    owned(&state, &tenant, &id).await?;
    match state
        .shared
        .store
        .redeliver(&tenant, &id, &delivery)
        .await?
    {
        Redelivery::Queued => {
            state.shared.webhook_wake.notify_one();
            Ok(StatusCode::ACCEPTED.into_response())
        }
        Redelivery::InFlight => Err(ApiError::Conflict(format!(
            "delivery {delivery} has an attempt in flight"
        ))),
        Redelivery::NotFound => Err(ApiError::NotFound(format!(
            "no delivery {delivery} of subscription {id}"
        ))),
    }
}
