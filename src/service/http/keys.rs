//! The admin API of keys: list, create, read and revoke, for an admin key only (one
//! made with `quakedrive keys create --admin`). A key is shown once, when it is created;
//! only its SHA-256 hash is kept.

use axum::extract::rejection::{JsonRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::auth::{Admin, KeyInfo, NewKey};
use super::error::ApiError;
use super::paging::{next_after, PageQuery};
use super::state::{json_error, query_error, ApiState};

/// `POST /v1/keys`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"name": "dashboard", "tenant": "hanshin", "expires_at": "2027-06-30T00:00:00Z"}))]
pub struct KeyRequest {
    /// Who or what uses it (1 to 200 characters).
    #[schema(min_length = 1, max_length = 200)]
    pub name: String,
    /// Its tenant (default: the name).
    #[serde(default)]
    #[schema(min_length = 1, max_length = 200)]
    pub tenant: Option<String>,
    /// When it stops working (RFC 3339; default: never).
    #[serde(default)]
    pub expires_at: Option<String>,
    /// Whether it may manage keys (default false).
    #[serde(default)]
    pub admin: bool,
}

/// A new key: the key itself, shown this once, and its listing.
#[derive(Serialize, utoipa::ToSchema)]
pub struct CreatedKey {
    /// The key, to send as `Authorization: Bearer KEY`; it cannot be shown again.
    pub key: String,
    /// Its listing.
    pub info: KeyInfo,
}

/// A page of keys.
#[derive(Serialize, utoipa::ToSchema)]
pub struct KeyPage {
    /// The keys, oldest first (revoked and expired ones too).
    pub items: Vec<KeyInfo>,
    /// The cursor of the next page (`after=`); null on the last.
    pub next_after: Option<String>,
}

/// Checks a key to create; the error names the field.
pub fn new_key(
    name: &str,
    tenant: Option<&str>,
    expires_at: Option<&str>,
    admin: bool,
) -> Result<NewKey, String> {
    let chars = |s: &str| s.chars().count();
    if !(1..=200).contains(&chars(name)) {
        return Err("name: give 1 to 200 characters".into());
    }
    let tenant = tenant.unwrap_or(name);
    if !(1..=200).contains(&chars(tenant)) {
        return Err("tenant: give 1 to 200 characters".into());
    }
    let expires_at = expires_at
        .map(|t| crate::service::store::parse_rfc3339("expires_at", t))
        .transpose()?;
    if let Some(t) = &expires_at {
        if *t <= crate::service::store::now_rfc3339() {
            return Err(format!("expires_at = {t}: a time in the future"));
        }
    }
    Ok(NewKey {
        name: name.to_owned(),
        tenant: tenant.to_owned(),
        admin,
        expires_at,
    })
}

/// `GET /v1/keys`.
#[utoipa::path(get, path = "/v1/keys", tag = "keys",
    params(PageQuery),
    responses(
        (status = 200, description = "A page of every key, oldest first (never the keys themselves); `next_after` is the cursor of the next page", body = KeyPage),
        (status = 403, description = "Not an admin key", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_keys(
    State(state): State<ApiState>,
    _: Admin,
    query: Result<Query<PageQuery>, QueryRejection>,
) -> Result<Json<KeyPage>, ApiError> {
    let Query(q) = query.map_err(query_error)?;
    let limit = q.limit()?;
    let items = state
        .shared
        .store
        .list_keys(q.after.as_deref(), limit)
        .await?;
    let next = next_after(&items, limit, |k| k.id.clone());
    Ok(Json(KeyPage {
        items,
        next_after: next,
    }))
}

/// `POST /v1/keys`.
#[utoipa::path(post, path = "/v1/keys", tag = "keys",
    request_body = KeyRequest,
    responses(
        (status = 201, description = "Created; the key is in the answer, this once; `Location` names its listing", body = CreatedKey),
        (status = 403, description = "Not an admin key", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_key(
    State(state): State<ApiState>,
    _: Admin,
    body: Result<Json<KeyRequest>, JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(r) = body.map_err(json_error)?;
    let new = new_key(
        &r.name,
        r.tenant.as_deref(),
        r.expires_at.as_deref(),
        r.admin,
    )
    .map_err(ApiError::BadRequest)?;
    let (key, info) = state.shared.store.create_key(&new).await?;
    let location = format!("/v1/keys/{}", info.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(CreatedKey { key, info }),
    )
        .into_response())
}

/// `GET /v1/keys/{id}`.
#[utoipa::path(get, path = "/v1/keys/{id}", tag = "keys",
    params(("id" = String, Path, description = "The key's id (not the key)")),
    responses(
        (status = 200, description = "The key's listing", body = KeyInfo),
        (status = 403, description = "Not an admin key", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such key", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_key(
    State(state): State<ApiState>,
    _: Admin,
    Path(id): Path<String>,
) -> Result<Json<KeyInfo>, ApiError> {
    state
        .shared
        .store
        .key(&id)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::NotFound(format!("no key {id}")))
}

/// `DELETE /v1/keys/{id}`: revokes the key at once.
#[utoipa::path(delete, path = "/v1/keys/{id}", tag = "keys",
    params(("id" = String, Path, description = "The key's id (not the key)")),
    responses(
        (status = 200, description = "Revoked: every request with it from now on is refused (401); its listing, with `revoked_at`", body = KeyInfo),
        (status = 403, description = "Not an admin key", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such key", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn revoke_key(
    State(state): State<ApiState>,
    _: Admin,
    Path(id): Path<String>,
) -> Result<Json<KeyInfo>, ApiError> {
    state
        .shared
        .store
        .revoke_key(&id)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::NotFound(format!("no key {id}")))
}
