//! Health, readiness and metrics: what every process serves, a worker too.

use std::sync::atomic::Ordering;

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::error::ApiError;
use super::state::ApiState;

/// Liveness: the process answers.
#[utoipa::path(get, path = "/healthz", tag = "operations", security(()),
    responses((status = 200, description = "The process is alive", body = String, example = "ok")))]
pub async fn healthz() -> &'static str {
    "ok"
}

/// Readiness: the database answers and, in a process that runs jobs, its workers are
/// alive. `workers_live` counts the worker processes of the whole deployment whose
/// heartbeat is recent.
#[utoipa::path(get, path = "/readyz", tag = "operations", security(()),
    responses(
        (status = 200, description = "Ready", body = Readiness),
        (status = 503, description = "Not ready: the database does not answer or no worker of this process is alive", body = Readiness, example = json!({"ready": false, "role": "all", "database": false, "workers": 2, "workers_live": 0})),
    ))]
pub async fn readyz(State(state): State<ApiState>) -> Response {
    // A database that is down makes the pool retry its connection for its whole acquire
    // timeout; readiness answers within a bounded time instead.
    let within = std::time::Duration::from_secs(2);
    let store = &state.shared.store;
    let database = tokio::time::timeout(within, store.ping())
        .await
        .unwrap_or(false);
    let workers = state.shared.alive.load(Ordering::SeqCst);
    let live = if database {
        tokio::time::timeout(within, store.live_workers(state.shared.identity.lease_ms))
            .await
            .ok()
            .and_then(Result::ok)
            .map_or(0, |(n, _)| n)
    } else {
        0
    };
    let ready = database && (state.role == crate::service::Role::Api || workers > 0);
    let status = if ready {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    let body = Readiness {
        ready,
        role: state.role.name().to_owned(),
        database,
        workers,
        workers_live: live,
    };
    (status, Json(body)).into_response()
}

/// Readiness, as `/readyz` answers it.
#[derive(Serialize, utoipa::ToSchema)]
#[schema(example = json!({"ready": true, "role": "all", "database": true, "workers": 2, "workers_live": 1}))]
pub struct Readiness {
    /// Whether this process can serve.
    pub ready: bool,
    /// What this process does: `all`, `api` or `worker`.
    pub role: String,
    /// Whether the database answers.
    pub database: bool,
    /// Worker tasks alive in this process.
    pub workers: usize,
    /// Worker processes of the whole deployment with a recent heartbeat.
    pub workers_live: i64,
}

/// Prometheus text: requests by status class, jobs by state, job durations, workers.
#[utoipa::path(get, path = "/metrics", tag = "operations", security(()),
    responses((status = 200, description = "Prometheus text exposition format 0.0.4", body = String, content_type = "text/plain",
        example = "# TYPE quakedrive_jobs gauge\nquakedrive_jobs{state=\"queued\"} 0\n")))]
pub async fn metrics(State(state): State<ApiState>) -> Result<Response, ApiError> {
    let jobs = state.shared.store.jobs_by_state().await?;
    let (live, _) = state
        .shared
        .store
        .live_workers(state.shared.identity.lease_ms)
        .await?;
    let text = state
        .shared
        .metrics
        .render(&jobs, state.shared.alive.load(Ordering::SeqCst), live);
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response())
}
