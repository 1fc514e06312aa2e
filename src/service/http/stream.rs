//! The tenant's event stream (`GET /v1/stream`, Server-Sent Events): every feed entry
//! (`event.assessed`, `event.failed`, with `id:` its order so that a reconnecting client
//! resumes with `Last-Event-ID`) and every job's state change (`job`). A browser's
//! `EventSource` cannot send an `Authorization` header, so `POST /v1/stream/tokens`
//! gives a short-lived token signed by the service for `?access_token=`.

use std::time::Duration;

use axum::extract::{FromRequestParts, Request, State};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use base64::Engine;
use hmac::{Hmac, Mac};
use serde::Serialize;
use sha2::Sha256;

use super::auth::Tenant;
use super::error::ApiError;
use super::state::ApiState;
use crate::service::store::{now_rfc3339, Store};

/// How long a stream token works [s].
pub const TOKEN_LIFETIME_S: i64 = 300;

/// A stream token.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct StreamToken {
    /// The token, for `GET /v1/stream?access_token=TOKEN`.
    pub token: String,
    /// When it stops working (Unix seconds); the stream closes then.
    pub expires_at_s: i64,
    /// The stream's URL with it.
    pub url: String,
}

impl Store {
    /// The service's key for stream tokens, made on first use (one for all processes).
    async fn stream_key(&self) -> Result<Vec<u8>, ApiError> {
        let make = crate::service::webhooks::signing::new_secret().map_err(ApiError::Internal)?;
        sqlx::query(
            "INSERT INTO service_keys (name, secret, created_at) VALUES ('stream', $1, $2)
             ON CONFLICT (name) DO NOTHING",
        )
        .bind(&make)
        .bind(now_rfc3339())
        .execute(self.pool())
        .await?;
        let secret: String =
            sqlx::query_scalar("SELECT secret FROM service_keys WHERE name = 'stream'")
                .fetch_one(self.pool())
                .await?;
        crate::service::webhooks::signing::secret_key(&secret).map_err(ApiError::Internal)
    }
}

fn token_mac(key: &[u8], payload: &str) -> String {
    let mut mac = Hmac::<Sha256>::new_from_slice(key).expect("any key length");
    mac.update(b"quakedrive-stream.");
    mac.update(payload.as_bytes());
    URL_SAFE_NO_PAD.encode(mac.finalize().into_bytes())
}

fn now_s() -> i64 {
    time::OffsetDateTime::now_utc().unix_timestamp()
}

/// `POST /v1/stream/tokens`: a token for a browser's `EventSource`.
#[utoipa::path(post, path = "/v1/stream/tokens", tag = "events",
    responses((status = 201, description = "A token that opens your event stream for 5 minutes (the stream closes when it expires; ask for another and reconnect with Last-Event-ID)", body = StreamToken)))]
pub async fn create_token(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
) -> Result<Response, ApiError> {
    let key = state.shared.store.stream_key().await?;
    let expires_at_s = now_s() + TOKEN_LIFETIME_S;
    let payload = URL_SAFE_NO_PAD.encode(format!("{expires_at_s}\n{tenant}"));
    let token = format!("{payload}.{}", token_mac(&key, &payload));
    Ok((
        axum::http::StatusCode::CREATED,
        Json(StreamToken {
            url: format!("/v1/stream?access_token={token}"),
            token,
            expires_at_s,
        }),
    )
        .into_response())
}

/// The tenant and expiry of a valid token.
async fn check_token(store: &Store, token: &str) -> Result<(String, i64), ApiError> {
    let refused = || {
        ApiError::Unauthorized("the access_token is not a valid stream token, or it expired: ask POST /v1/stream/tokens for another".into())
    };
    let (payload, mac) = token.split_once('.').ok_or_else(refused)?;
    let key = store.stream_key().await?;
    let expected = token_mac(&key, payload);
    // Constant-time comparison: both are base64 of 32 bytes.
    let same = expected.len() == mac.len()
        && expected
            .bytes()
            .zip(mac.bytes())
            .fold(0u8, |d, (a, b)| d | (a ^ b))
            == 0;
    if !same {
        return Err(refused());
    }
    let text = URL_SAFE_NO_PAD
        .decode(payload)
        .ok()
        .and_then(|b| String::from_utf8(b).ok())
        .ok_or_else(refused)?;
    let (exp, tenant) = text.split_once('\n').ok_or_else(refused)?;
    let exp: i64 = exp.parse().map_err(|_| refused())?;
    if exp < now_s() {
        return Err(refused());
    }
    Ok((tenant.to_owned(), exp))
}

/// `GET /v1/stream`: the tenant's events as Server-Sent Events.
#[utoipa::path(get, path = "/v1/stream", tag = "events",
    params(
        ("access_token" = Option<String>, Query, description = "A stream token (POST /v1/stream/tokens), for clients that cannot send Authorization"),
        ("after" = Option<i64>, Query, description = "Replay the feed after this `id:` (as `Last-Event-ID` does)"),
        ("Last-Event-ID" = Option<String>, Header, description = "Sent by a reconnecting EventSource: the feed is replayed after it"),
    ),
    responses(
        (status = 200, description = "`text/event-stream`: `event.assessed` / `event.failed` entries with `id:` (their order in your feed) and the delivery's JSON as data, and `job` events (a job's state and progress, no id); a comment every 15 s keeps it open", content_type = "text/event-stream", body = String),
        (status = 401, description = "No key and no valid stream token", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn stream(State(state): State<ApiState>, request: Request) -> Result<Response, ApiError> {
    let query: Vec<(String, String)> = request
        .uri()
        .query()
        .map(|q| {
            url::form_urlencoded::parse(q.as_bytes())
                .into_owned()
                .collect()
        })
        .unwrap_or_default();
    let param = |name: &str| {
        query
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.clone())
    };
    let (tenant, expires) = match param("access_token") {
        Some(token) => {
            let (tenant, exp) = check_token(&state.shared.store, &token).await?;
            (tenant, Some(exp))
        }
        None => {
            let (mut parts, _) = request.into_parts();
            let Tenant(tenant) = Tenant::from_request_parts(&mut parts, &state).await?;
            let last = parts
                .headers
                .get("last-event-id")
                .and_then(|v| v.to_str().ok())
                .map(str::to_owned);
            return open(state, tenant, None, param("after").or(last)).await;
        }
    };
    let last = request
        .headers()
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .map(str::to_owned);
    open(state, tenant, expires, param("after").or(last)).await
}

async fn open(
    state: ApiState,
    tenant: String,
    expires_s: Option<i64>,
    after: Option<String>,
) -> Result<Response, ApiError> {
    let after = match after {
        None => state.shared.store.feed_head(&tenant).await?,
        Some(text) => text.trim().parse::<i64>().map_err(|_| {
            ApiError::BadRequest(format!(
                "after / Last-Event-ID: `{text}` is not an id of this stream"
            ))
        })?,
    };
    let (tx, mut rx) = tokio::sync::mpsc::channel::<Event>(64);
    let shared = state.shared.clone();
    tokio::spawn(async move {
        let mut changes = shared.changes.subscribe();
        let mut seq = after;
        // A new entry is announced (`changes`: this process's writes, and every other
        // process's through the database's notifications); the slow poll covers a lost
        // notification, as the workers' does.
        let mut tick = tokio::time::interval(shared.identity.poll);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            if expires_s.is_some_and(|e| now_s() > e) {
                break;
            }
            // The feed, from the database: every process's entries, in order.
            match shared.store.feed_after(&tenant, seq, 100).await {
                Ok(entries) => {
                    for e in entries {
                        seq = e.seq;
                        let event = Event::default()
                            .id(e.seq.to_string())
                            .event(e.kind)
                            .data(e.payload);
                        if tx.send(event).await.is_err() {
                            return;
                        }
                    }
                }
                Err(e) => tracing::warn!(error = %e, "reading the feed for a stream failed"),
            }
            tokio::select! {
                _ = tick.tick() => {}
                changed = changes.recv() => {
                    let Ok(id) = changed else { continue };
                    if let Ok(Some(job)) = shared.store.job_of(&id, &tenant).await {
                        let event = Event::default()
                            .event("job")
                            .json_data(super::state::job_out(job))
                            .unwrap_or_default();
                        if tx.send(event).await.is_err() {
                            return;
                        }
                    }
                }
                _ = tx.closed() => return,
            }
        }
    });
    let events = futures_util::stream::poll_fn(move |cx| {
        rx.poll_recv(cx)
            .map(|e| e.map(Ok::<_, std::convert::Infallible>))
    });
    let mut response = Sse::new(events)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
        .into_response();
    response.headers_mut().insert(
        axum::http::header::CACHE_CONTROL,
        axum::http::HeaderValue::from_static("no-store"),
    );
    Ok(response)
}
