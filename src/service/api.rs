//! The HTTP API: thin handlers (parse, call the store, map the error).

use std::sync::atomic::Ordering;
use std::sync::Arc;

use axum::extract::rejection::JsonRejection;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::{Json, Router};
use serde::Serialize;

use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::auth::Tenant;
use super::error::ApiError;
use super::request::SimulationRequest;
use super::store::InputTable;
use super::store::{Job, JobState, NewJob};
use super::worker::{FieldError, Shared};
use super::{bridge_models, bridges, studies, uploads, vehicles};
use crate::sim::RiskSummary;

/// Settings the handlers need.
#[derive(Debug, Clone)]
pub struct ApiState {
    /// Store, field, workers.
    pub shared: Arc<Shared>,
    /// Most queued jobs accepted before answering 503.
    pub queue_depth: u64,
    /// Largest request body [bytes].
    pub upload_limit_bytes: usize,
    /// Development mode: requests without a key act as tenant `anonymous`.
    pub anonymous: bool,
    /// Origins browsers may call from (CORS); empty: none.
    pub cors_origins: Vec<axum::http::HeaderValue>,
    /// Longest time to produce a response (event streams are not cut once started).
    pub request_timeout: std::time::Duration,
    /// Requests handled at once; more are answered 503 at once.
    pub max_requests: usize,
    /// Uploads parsed at once (each may hold its body and the parsed arrays in memory).
    pub max_uploads: usize,
    /// Runs per shard of a study (0: chosen from the study's size).
    pub shard_runs: usize,
    /// What this process does (a worker serves only health and metrics).
    pub role: super::Role,
}

impl ApiState {
    /// How many runs each shard of `job` holds: a simulation is one shard (its few runs
    /// are sequential); a study is cut so that many workers share it, in shards big
    /// enough that claiming is a small part of the work (64 runs: about 0.5 s of one
    /// core) and few enough that the queue stays small (at most about 1000).
    pub fn runs_per_shard(&self, job: &NewJob<'_>) -> usize {
        match (job.kind, self.shard_runs) {
            ("study", 0) => job.runs.div_ceil(1000).max(64),
            ("study", n) => n,
            _ => job.runs.max(1),
        }
    }
}

/// Sheds what a concurrency limit refuses: 503 with `Retry-After` and a problem
/// document, so a burst never queues without bound inside the server.
fn shed_beyond(
    limit: usize,
    what: &'static str,
) -> impl tower::Layer<
    axum::routing::Route,
    Service: tower::Service<
        axum::extract::Request,
        Response = Response,
        Error = std::convert::Infallible,
        Future: Send + 'static,
    > + Clone
                 + Send
                 + Sync
                 + 'static,
> + Clone
       + Send
       + Sync
       + 'static {
    tower::ServiceBuilder::new()
        .layer(axum::error_handling::HandleErrorLayer::new(
            move |_: tower::BoxError| async move {
                ApiError::Overloaded(format!(
                    "more than {limit} {what} at once; retry in a second"
                ))
            },
        ))
        .load_shed()
        .concurrency_limit(limit.max(1))
}

/// Health and metrics: all a worker process serves.
fn operations_routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::new()
        .routes(routes!(healthz))
        .routes(routes!(readyz))
        .routes(routes!(metrics))
}

/// The JSON API's routes, documented (JSON bodies keep axum's 2 MB default limit).
fn json_routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::new()
        .routes(routes!(submit, super::jobs::list_simulations))
        .routes(routes!(status, super::jobs::delete_simulation))
        .routes(routes!(super::jobs::list_jobs))
        .routes(routes!(super::keys::list_keys, super::keys::create_key))
        .routes(routes!(super::keys::get_key, super::keys::revoke_key))
        .routes(routes!(result))
        .routes(routes!(cancel))
        .routes(routes!(events))
        .routes(routes!(history))
        .routes(routes!(study_events))
        .routes(routes!(study_history))
        .routes(routes!(history_csv))
        .routes(routes!(history_svg))
        .routes(routes!(study_history_csv))
        .routes(routes!(study_history_svg))
        .routes(routes!(response_job_events))
        .routes(routes!(uploads::list_ground_motions))
        .routes(routes!(
            uploads::get_ground_motion,
            uploads::delete_ground_motion
        ))
        .routes(routes!(uploads::get_ground_motion_series))
        .routes(routes!(
            uploads::get_bridge_response,
            uploads::delete_bridge_response
        ))
        .routes(routes!(uploads::list_bridge_responses))
        .routes(routes!(bridge_models::list_bridge_models))
        .routes(routes!(bridges::create_bridge, bridges::list_bridges))
        .routes(routes!(bridges::get_bridge, bridges::delete_bridge))
        .routes(routes!(
            bridge_models::get_bridge_model,
            bridge_models::delete_bridge_model
        ))
        .routes(routes!(uploads::create_synthetic_ground_motion))
        .routes(routes!(bridge_models::compute_response))
        .routes(routes!(
            bridge_models::get_response_job,
            super::jobs::delete_response_job
        ))
        .routes(routes!(super::jobs::list_response_jobs))
        .routes(routes!(bridge_models::cancel_response_job))
        .routes(routes!(vehicles::list_vehicles, vehicles::create_vehicle))
        .routes(routes!(vehicles::get_vehicle, vehicles::delete_vehicle))
        .routes(routes!(studies::submit_study, super::jobs::list_studies))
        .routes(routes!(studies::get_study, super::jobs::delete_study))
        .routes(routes!(studies::cancel_study))
        .routes(routes!(studies::study_runs))
        .routes(routes!(studies::study_curves))
        .routes(routes!(studies::study_fragility))
        .routes(routes!(studies::study_ranking))
        .routes(routes!(studies::study_plot))
}

/// The upload routes: records and deck responses, as large as the upload limit.
fn upload_routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::new()
        .routes(routes!(uploads::upload_ground_motion))
        .routes(routes!(uploads::upload_ground_motion_files))
        .routes(routes!(uploads::upload_bridge_response))
        .routes(routes!(bridge_models::create_bridge_model))
        .routes(routes!(bridge_models::create_bridge_model_files))
}

/// Every route with its documentation (no state or limits yet).
pub fn routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::with_openapi(super::openapi::ApiDoc::openapi())
        .merge(operations_routes())
        .merge(json_routes())
        .merge(upload_routes())
}

/// The service: the routes with their limits, the documentation endpoints
/// (`/openapi.json`, `/docs`) and the request layers.
pub fn router(state: ApiState) -> Router {
    let (operations, _) = operations_routes().split_for_parts();
    let app = if state.role == super::Role::Worker {
        operations
    } else {
        let (json, _) = json_routes().split_for_parts();
        let (uploads, _) = upload_routes().split_for_parts();
        let document = super::openapi::document();
        operations
            .merge(json)
            .merge(
                uploads
                    .layer(axum::extract::DefaultBodyLimit::max(
                        state.upload_limit_bytes,
                    ))
                    .layer(shed_beyond(state.max_uploads, "uploads")),
            )
            .merge(utoipa_swagger_ui::SwaggerUi::new("/docs").url("/openapi.json", document))
    };
    app.fallback(unknown_route)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::from_fn(read_small_bodies))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            count_requests,
        ))
        .layer(shed_beyond(state.max_requests, "requests"))
        .layer(tower_http::timeout::TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            state.request_timeout,
        ))
        .layer(axum::middleware::map_response(error_as_problem))
        .layer(cors(&state.cors_origins))
        .layer(tower_http::trace::TraceLayer::new_for_http().make_span_with(request_span))
        .layer(tower_http::request_id::PropagateRequestIdLayer::x_request_id())
        .layer(tower_http::request_id::SetRequestIdLayer::x_request_id(
            tower_http::request_id::MakeRequestUuid,
        ))
        .with_state(state)
}

/// Every error is a problem document: what an extractor, a body limit or the timeout
/// answers in plain text (or with no body) becomes one, its text the detail. JSON
/// answers (readiness) and problem documents pass as they are.
async fn error_as_problem(response: Response) -> Response {
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| {
            v.starts_with("application/json") || v.starts_with("application/problem+json")
        });
    if json {
        return response;
    }
    let (parts, body) = response.into_parts();
    let text = axum::body::to_bytes(body, 64 * 1024)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_owned())
        .unwrap_or_default();
    let detail = if text.is_empty() {
        match status {
            StatusCode::REQUEST_TIMEOUT => {
                "the request was not complete within the server's request timeout".to_owned()
            }
            _ => status.canonical_reason().unwrap_or("error").to_owned(),
        }
    } else {
        text
    };
    let mut out = super::error::problem(status, detail);
    for (name, value) in &parts.headers {
        if name != header::CONTENT_TYPE && name != header::CONTENT_LENGTH {
            out.headers_mut().insert(name.clone(), value.clone());
        }
    }
    out
}

/// Bodies up to this size are read before the request is handled.
const SMALL_BODY_BYTES: u64 = 64 * 1024;

/// The largest JSON body (axum's default limit, which the JSON routes keep).
const JSON_BODY_BYTES: u64 = 2 * 1024 * 1024;

/// Reads a small body before the handler runs: an answer given without reading it (an
/// unknown key, route or method, a bad query) would otherwise leave its bytes on the
/// connection, which the server then closes, and a client that reuses the connection
/// for its next request finds it closed. Larger bodies are uploads, whose handlers read
/// them before they check anything else.
///
/// Text with a NUL character is refused here, in the path, the query and JSON bodies:
/// PostgreSQL cannot store it (SQLite can), and one rule for both engines is better
/// than an answer that depends on the database.
async fn read_small_bodies(
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let uri = request.uri();
    let nul = |text: &str| text.to_ascii_lowercase().contains("%00");
    if nul(uri.path()) || uri.query().is_some_and(nul) {
        let part = if nul(uri.path()) {
            "the path"
        } else {
            "the query"
        };
        return ApiError::BadRequest(format!(
            "{part} holds a NUL character (%00), which no id, name or value may hold"
        ))
        .into_response();
    }
    let length = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(0);
    let json = request
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    let limit = if json {
        JSON_BODY_BYTES
    } else {
        SMALL_BODY_BYTES
    };
    if length == 0 || length > limit {
        return next.run(request).await;
    }
    let (parts, body) = request.into_parts();
    let bytes = match axum::body::to_bytes(body, limit as usize).await {
        Ok(bytes) => bytes,
        Err(e) => return ApiError::BadRequest(format!("request body: {e}")).into_response(),
    };
    if json {
        if let Ok(value) = serde_json::from_slice::<serde_json::Value>(&bytes) {
            if let Some(at) = nul_in_json(&value, String::new()) {
                return ApiError::BadRequest(format!(
                    "{}: text with a NUL character (\\u0000), which no id, name or value may hold",
                    if at.is_empty() { "body" } else { at.as_str() }
                ))
                .into_response();
            }
        }
    }
    next.run(axum::extract::Request::from_parts(
        parts,
        axum::body::Body::from(bytes),
    ))
    .await
}

/// Where a JSON value holds a string (or a key) with a NUL character, as `a.b[2]`.
fn nul_in_json(value: &serde_json::Value, at: String) -> Option<String> {
    match value {
        serde_json::Value::String(s) if s.contains('\0') => Some(at),
        serde_json::Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, v)| nul_in_json(v, format!("{at}[{i}]"))),
        serde_json::Value::Object(map) => map.iter().find_map(|(k, v)| {
            let here = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            if k.contains('\0') {
                Some(here)
            } else {
                nul_in_json(v, here)
            }
        }),
        _ => None,
    }
}

/// Any path the API does not have: a problem document, as every error.
async fn unknown_route(uri: axum::http::Uri) -> ApiError {
    ApiError::NotFound(format!(
        "no such endpoint: {}; the endpoints are listed at /openapi.json and /docs",
        uri.path()
    ))
}

/// A method the path does not take: 405 with the methods it does take in `Allow`.
async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> ApiError {
    ApiError::MethodNotAllowed(format!(
        "{method} is not a method of {}; see /openapi.json",
        uri.path()
    ))
}

/// Liveness: the process answers.
#[utoipa::path(get, path = "/healthz", tag = "operations", security(()),
    responses((status = 200, description = "The process is alive", body = String, example = "ok")))]
async fn healthz() -> &'static str {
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
async fn readyz(State(state): State<ApiState>) -> Response {
    let database = state.shared.store.ping().await;
    let workers = state.shared.alive.load(Ordering::SeqCst);
    let live = state
        .shared
        .store
        .live_workers(state.shared.identity.lease_ms)
        .await
        .map_or(0, |(n, _)| n);
    let ready = database && (state.role == super::Role::Api || workers > 0);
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

/// A job as answered, with its progress and links: the same object from every job
/// endpoint (simulations, studies, deck-response jobs), whatever its kind.
#[derive(Serialize, utoipa::ToSchema)]
#[schema(example = json!({"id": "0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90", "kind": "simulation", "state": "running",
    "created_at": "2026-12-12T13:48:46.123456Z", "started_at": "2026-12-12T13:48:46.130001Z",
    "finished_at": null, "attempts": 1, "runs_total": 2, "runs_done": 1, "cancel_requested": false,
    "error": null, "progress": 0.5, "links": {"self": "/v1/simulations/0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90",
    "result": "/v1/simulations/0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90/result",
    "events": "/v1/simulations/0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90/events",
    "cancel": "/v1/simulations/0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90/cancel"}}))]
pub struct JobOut {
    #[serde(flatten)]
    job: Job,
    /// How its shards stand (studies: the shards many workers share).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shards: Option<super::queue::ShardCounts>,
    /// What the computation noted (deck-response jobs, once succeeded: modes used,
    /// their effective mass, warnings).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub notes: Option<Vec<String>>,
    /// Runs done / runs total, 0 to 1.
    progress: f64,
    /// Where to read and act on it.
    pub links: JobLinks,
}

/// Where a job's parts are; which links a job has depends on its kind.
#[derive(Serialize, utoipa::ToSchema)]
pub struct JobLinks {
    /// The job itself.
    #[serde(rename = "self")]
    pub itself: String,
    /// Its Server-Sent Events stream of state and progress.
    pub events: String,
    /// `POST` here to cancel it.
    pub cancel: String,
    /// A simulation's result.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub result: Option<String>,
    /// A study's finished runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runs: Option<String>,
    /// A study's curves against speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curves: Option<String>,
    /// A study's ranking by risk.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ranking: Option<String>,
    /// The deck response a deck-response job computes (readable once it has succeeded).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bridge_response: Option<String>,
}

/// The collection a job of `kind` lives in (`simulations`, `studies`, `response-jobs`).
pub(crate) fn collection_of(kind: &str) -> &'static str {
    match kind {
        "study" => "studies",
        "deck_response" => "response-jobs",
        _ => "simulations",
    }
}

pub(crate) fn job_out(job: Job) -> JobOut {
    let id = job.id.clone();
    let progress = if job.runs_total > 0 {
        job.runs_done as f64 / job.runs_total as f64
    } else {
        0.0
    };
    let base = format!("/v1/{}/{id}", collection_of(&job.kind));
    let mut links = JobLinks {
        itself: base.clone(),
        events: format!("{base}/events"),
        cancel: format!("{base}/cancel"),
        result: None,
        runs: None,
        curves: None,
        ranking: None,
        bridge_response: None,
    };
    match job.kind.as_str() {
        "study" => {
            links.runs = Some(format!("{base}/runs"));
            links.curves = Some(format!("{base}/curves?axis=speed"));
            links.ranking = Some(format!("{base}/ranking"));
        }
        "deck_response" => links.bridge_response = Some(format!("/v1/bridge-responses/{id}")),
        _ => links.result = Some(format!("{base}/result")),
    }
    JobOut {
        job,
        shards: None,
        notes: None,
        progress,
        links,
    }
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

/// One run of a simulation: what was run (the submission's coordinates, resolved), its
/// measures against the lane limit, and its whole risk summary.
#[derive(Serialize, utoipa::ToSchema)]
pub struct SimulationRun {
    /// Index of the run in the submission, from 0.
    pub run: usize,
    /// The label given in the submission, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The vehicle's name (preset, stored vehicle or custom parameter set).
    pub vehicle: String,
    /// Intended speed [m/s].
    pub speed_m_s: f64,
    /// Where its centre of gravity started [m] (null for an origin given as a deck node
    /// when the simulation's inputs have been deleted since).
    pub origin_chainage_m: Option<f64>,
    /// The deck node it started at, when given as one (1 = lowest chainage).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin_node: Option<usize>,
    /// Lateral position of its lane, +Y [m].
    pub lane_offset_m: f64,
    /// Direction of travel.
    pub travel: crate::sim::Travel,
    /// The headline measures against the lane limit (lane width `lane_width_m` of the
    /// submission, default 3.5 m).
    pub measures: crate::study::RunMeasures,
    /// The whole risk summary.
    pub summary: RiskSummary,
}

/// A succeeded simulation's answer.
#[derive(Serialize, utoipa::ToSchema)]
pub struct SimulationResult {
    /// The job.
    pub simulation: JobOut,
    /// One entry per vehicle run, in submission order.
    pub runs: Vec<SimulationRun>,
}

/// A run's kept time histories as JSON columns: `t_s` and one array per channel, each
/// named with its unit (`lat_disp_rel_m`, `felt_accel_y_m_s2`, ...).
#[derive(Serialize, utoipa::ToSchema)]
#[schema(example = json!({"t_s": [0.0, 0.025], "lat_disp_rel_m": [0.0, 0.0001]}))]
pub struct HistoryColumns {
    /// Record time of each kept sample [s].
    pub t_s: Vec<f64>,
    /// The channels asked for, by name, one value per entry of `t_s`.
    #[serde(flatten)]
    pub channels: std::collections::BTreeMap<String, Vec<f64>>,
}

/// Submits a simulation: stored before the answer, run by a worker.
#[utoipa::path(post, path = "/v1/simulations", tag = "simulations",
    params(("Idempotency-Key" = Option<String>, Header, description = "A key of yours: a retried POST with the same key returns the first job (200) instead of creating a second", example = "dash-2026-12-12-0001")),
    request_body = SimulationRequest,
    responses(
        (status = 202, description = "Accepted and queued; `Location` names the job", body = JobOut),
        (status = 200, description = "A job with this Idempotency-Key exists: that job", body = JobOut),
        (status = 400, description = "A field is missing or out of range; the problem names it (`vehicles[1].speed_m_s ...`)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 401, description = "No API key, or an unknown one", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "The JSON is larger than 2 MB", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full (`--queue-depth`) or the server is overloaded; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn submit(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    headers: HeaderMap,
    body: Result<Json<SimulationRequest>, JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(mut request) = body.map_err(json_error)?;
    check_inputs(&state, &request.field, "field", &tenant).await?;
    vehicles::resolve_vehicles(&state, &tenant, &mut request).await?;
    let field = state
        .shared
        .field(&request.field)
        .await
        .map_err(|e| match e {
            FieldError::Client(m) => ApiError::BadRequest(m),
            FieldError::Store(e) => e.into(),
        })?;
    let scenarios = request.scenarios(&field).map_err(ApiError::BadRequest)?;
    let text = serde_json::to_string(&request).map_err(|e| ApiError::Internal(e.to_string()))?;
    let inputs = request.field.inputs();
    let job = NewJob {
        kind: "simulation",
        request: &text,
        runs: scenarios.len(),
        inputs: inputs.as_slice(),
    };
    enqueue(&state, &headers, job, &tenant).await
}

/// Queues a job: honours `Idempotency-Key` (a retry gets the first job, 200) and the
/// queue depth (503); the job is in the database before the 202 is sent.
pub(super) async fn enqueue(
    state: &ApiState,
    headers: &HeaderMap,
    new: NewJob<'_>,
    tenant: &str,
) -> Result<Response, ApiError> {
    let key = headers
        .get("idempotency-key")
        .map(|v| {
            v.to_str()
                .map_err(|_| ApiError::BadRequest("Idempotency-Key: not visible ASCII".into()))
        })
        .transpose()?;
    let queued = state.shared.store.queued_count().await?;
    if queued >= state.queue_depth {
        return Err(ApiError::QueueFull(queued));
    }
    let (job, created) = state
        .shared
        .store
        .insert_job(&new, state.runs_per_shard(&new), key, tenant)
        .await?;
    if created {
        state.shared.wake.notify_one();
    }
    let collection = match new.kind {
        "study" => "studies",
        "deck_response" => "response-jobs",
        _ => "simulations",
    };
    let location = format!("/v1/{collection}/{}", job.id);
    let code = if created {
        StatusCode::ACCEPTED
    } else {
        StatusCode::OK
    };
    Ok((code, [(header::LOCATION, location)], Json(job_out(job))).into_response())
}

/// A JSON body that could not be had: too large (413) or malformed (400, with serde's
/// message naming the field, line and column).
pub fn json_error(e: JsonRejection) -> ApiError {
    match e.status() {
        StatusCode::PAYLOAD_TOO_LARGE => {
            ApiError::TooLarge(format!("a JSON request is at most 2 MB: {}", e.body_text()))
        }
        StatusCode::UNSUPPORTED_MEDIA_TYPE => ApiError::UnsupportedMediaType(format!(
            "{}: send the body as JSON with `Content-Type: application/json`",
            e.body_text()
        )),
        _ => ApiError::BadRequest(e.body_text()),
    }
}

/// A query string that does not parse: 400 naming the parameter.
pub fn query_error(e: axum::extract::rejection::QueryRejection) -> ApiError {
    ApiError::BadRequest(format!("query: {}", e.body_text()))
}

/// The stored inputs a request names must be the tenant's (others' look absent); `at`
/// names the field in the request (`field`, `fields[2]`).
pub(super) async fn check_inputs(
    state: &ApiState,
    field: &super::request::FieldRef,
    at: &str,
    tenant: &str,
) -> Result<(), ApiError> {
    let Some((gm, br)) = field.inputs() else {
        return Ok(());
    };
    let owned = |table, id: &str| {
        let store = state.shared.store.clone();
        let (id, tenant) = (id.to_owned(), tenant.to_owned());
        async move {
            Ok::<_, ApiError>(store.owner(table, &id).await?.as_deref() == Some(tenant.as_str()))
        }
    };
    if !owned(InputTable::GroundMotions, gm).await? {
        return Err(ApiError::BadRequest(format!(
            "{at}.ground_motion: no ground motion {gm}"
        )));
    }
    if let Some(br) = br {
        if !owned(InputTable::BridgeResponses, br).await? {
            return Err(ApiError::BadRequest(format!(
                "{at}.bridge_response: no bridge response {br}"
            )));
        }
    }
    Ok(())
}

pub(super) async fn find(state: &ApiState, id: &str, tenant: &str) -> Result<Job, ApiError> {
    state
        .shared
        .store
        .job_of(id, tenant)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no simulation {id}")))
}

/// The tenant's job `id` of `kind`; a job of another kind answers 404 naming where it is.
pub(super) async fn find_kind(
    state: &ApiState,
    id: &str,
    tenant: &str,
    kind: &str,
) -> Result<Job, ApiError> {
    let what = |k: &str| match k {
        "study" => "study",
        "deck_response" => "deck-response job",
        _ => "simulation",
    };
    let job = state
        .shared
        .store
        .job_of(id, tenant)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no {} {id}", what(kind))))?;
    if job.kind != kind {
        return Err(ApiError::NotFound(format!(
            "no {} {id}: {id} is a {} (/v1/{}/{id})",
            what(kind),
            what(&job.kind),
            collection_of(&job.kind)
        )));
    }
    Ok(job)
}

/// A job's state and progress.
#[utoipa::path(get, path = "/v1/simulations/{id}", tag = "simulations",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 200, description = "The job", body = JobOut),
        (status = 404, description = "No such job (or another tenant's)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn status(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<JobOut>, ApiError> {
    Ok(Json(job_out(find(&state, &id, &tenant).await?)))
}

/// A succeeded job's risk summaries, one per vehicle run, in submission order.
#[utoipa::path(get, path = "/v1/simulations/{id}/result", tag = "simulations",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 200, description = "`simulation` (the job) and `runs`: per vehicle run, in submission order, what was run (label, vehicle, speed, origin, lane, travel), its measures against the lane limit (`margin_m`, `exceeds_lane`, `on_deck_in_window`) and its risk summary (max lateral displacement in the window and overall, sliding, lift-off, load-transfer ratios; docs/model.md)", body = SimulationResult),
        (status = 404, description = "No such job", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded (yet): no result; the problem says its state and error", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn result(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<SimulationResult>, ApiError> {
    let job = find_kind(&state, &id, &tenant, "simulation").await?;
    if job.state != JobState::Succeeded {
        return Err(ApiError::Conflict(format!(
            "simulation {id} is {:?}, not succeeded: no result{}",
            job.state,
            job.error
                .as_deref()
                .map(|e| format!(" ({e})"))
                .unwrap_or_default()
        )));
    }
    let request: SimulationRequest =
        serde_json::from_str(&job.request).map_err(|e| ApiError::Internal(e.to_string()))?;
    // The deck's chainages resolve an origin given as a node; a result stays readable
    // when its inputs have been deleted since (the origin is then null).
    let field = state.shared.field(&request.field).await.ok();
    let deck = field.as_ref().and_then(|f| f.deck());
    let lane_width_m = request
        .lane_width_m
        .unwrap_or(crate::study::spec::DEFAULT_LANE_WIDTH_M);
    let stored = state.shared.store.runs(&id).await?;
    let mut runs = Vec::with_capacity(stored.len());
    for (i, (text, submitted)) in stored.iter().zip(&request.vehicles).enumerate() {
        let summary: RiskSummary =
            serde_json::from_str(text).map_err(|e| ApiError::Internal(e.to_string()))?;
        let vehicle = submitted
            .vehicle
            .params()
            .map_err(|e| ApiError::Internal(format!("stored simulation {id}: {e}")))?;
        let origin_chainage_m = match (submitted.origin_chainage_m, submitted.origin_node) {
            (Some(x), _) => Some(x),
            (None, None) => Some(0.0),
            (None, Some(node)) => {
                deck.and_then(|d| d.chainage_m().get(node.wrapping_sub(1)).copied())
            }
        };
        runs.push(SimulationRun {
            run: i,
            label: submitted.label.clone(),
            vehicle: vehicle.name.clone(),
            speed_m_s: submitted.speed_m_s,
            origin_chainage_m,
            origin_node: submitted.origin_node,
            lane_offset_m: submitted.lane_offset_m,
            travel: submitted.travel,
            measures: crate::study::RunMeasures::new(i, &summary, vehicle.width_m, lane_width_m),
            summary,
        });
    }
    Ok(Json(SimulationResult {
        simulation: job_out(job),
        runs,
    }))
}

/// Cancels a job: a queued one at once, a running one within a second.
#[utoipa::path(post, path = "/v1/simulations/{id}/cancel", tag = "simulations",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 202, description = "Cancellation asked; the job as it is now", body = JobOut),
        (status = 404, description = "No such job", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has already ended", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn cancel(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    cancel_job(&state, job).await
}

/// Asks a job (simulation, study, deck response) to stop (409 once it has ended).
pub(super) async fn cancel_job(state: &ApiState, job: Job) -> Result<Response, ApiError> {
    let (id, what) = (job.id.as_str(), job.kind.as_str());
    if matches!(job.state, JobState::Succeeded | JobState::Failed) {
        return Err(ApiError::Conflict(format!(
            "{what} {id} has already ended ({:?})",
            job.state
        )));
    }
    let job = state
        .shared
        .store
        .cancel(id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no {what} {id}")))?;
    // Workers of this process stop at once; those of others hear from the database.
    state.shared.running.stop_job(id);
    Ok((StatusCode::ACCEPTED, Json(job_out(job))).into_response())
}

async fn count_requests(
    State(state): State<ApiState>,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let response = next.run(request).await;
    state.shared.metrics.request(response.status().as_u16());
    response
}

/// Prometheus text: requests by status class, jobs by state, job durations, workers.
#[utoipa::path(get, path = "/metrics", tag = "operations", security(()),
    responses((status = 200, description = "Prometheus text exposition format 0.0.4", body = String, content_type = "text/plain",
        example = "# TYPE quakedrive_jobs gauge\nquakedrive_jobs{state=\"queued\"} 0\n")))]
async fn metrics(State(state): State<ApiState>) -> Result<Response, ApiError> {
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

/// The event stream's description, the same for every kind of job.
const EVENTS_200: &str = "Server-Sent Events: `state` and `progress` events, each a JobOut as JSON, from the job's state now to its end";

/// `GET /v1/simulations/{id}/events`: Server-Sent Events of the job's state and
/// progress, from its state at connection to its end, so dashboards need not poll.
#[utoipa::path(get, path = "/v1/simulations/{id}/events", tag = "simulations",
    params(("id" = String, Path, description = "The simulation's id")),
    responses(
        (status = 200, description = EVENTS_200, content_type = "text/event-stream", body = String,
            example = "event: progress\ndata: {\"id\":\"0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90\",\"state\":\"running\",\"runs_done\":1,\"runs_total\":2,\"progress\":0.5}\n\n"),
        (status = 308, description = "The id is a study's or a deck-response job's: its stream's path (these paths answered for every kind before; this redirect stays for one release)"),
        (status = 404, description = "No such simulation", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    if job.kind != "simulation" {
        return Ok(moved(&format!(
            "/v1/{}/{id}/events",
            collection_of(&job.kind)
        )));
    }
    job_events(&state, job).await
}

/// `GET /v1/studies/{id}/events`.
#[utoipa::path(get, path = "/v1/studies/{id}/events", tag = "studies",
    params(("id" = String, Path, description = "The study's id")),
    responses(
        (status = 200, description = EVENTS_200, content_type = "text/event-stream", body = String),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub(super) async fn study_events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    job_events(&state, job).await
}

/// `GET /v1/response-jobs/{id}/events`.
#[utoipa::path(get, path = "/v1/response-jobs/{id}/events", tag = "bridges",
    params(("id" = String, Path, description = "The deck-response job's id")),
    responses(
        (status = 200, description = EVENTS_200, content_type = "text/event-stream", body = String),
        (status = 404, description = "No such deck-response job", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub(super) async fn response_job_events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "deck_response").await?;
    job_events(&state, job).await
}

/// 308 Permanent Redirect to `location` (the method and body are kept).
pub(super) fn moved(location: &str) -> Response {
    (
        StatusCode::PERMANENT_REDIRECT,
        [(header::LOCATION, location.to_owned())],
    )
        .into_response()
}

/// The Server-Sent Events of `job` until it ends.
async fn job_events(state: &ApiState, job: Job) -> Result<Response, ApiError> {
    use axum::response::sse::{Event, KeepAlive, Sse};
    use tokio::sync::broadcast::error::RecvError;

    let id = job.id.clone();
    let changes = state.shared.changes.subscribe();
    let store = state.shared.store.clone();
    let event = |job: Job| {
        let name = if job.state == JobState::Running {
            "progress"
        } else {
            "state"
        };
        Event::default()
            .event(name)
            .json_data(job_out(job))
            .unwrap_or_default()
    };
    // State: (changes, the last job sent, whether the stream is over).
    let stream = futures_util::stream::unfold(
        (changes, Some(job), false),
        move |(mut changes, pending, over)| {
            let (store, id) = (store.clone(), id.clone());
            async move {
                if over {
                    return None;
                }
                if let Some(job) = pending {
                    let end = job.state.is_final();
                    return Some((
                        Ok::<_, std::convert::Infallible>(event(job)),
                        (changes, None, end),
                    ));
                }
                loop {
                    match changes.recv().await {
                        Ok(changed) if changed != id => continue,
                        Ok(_) | Err(RecvError::Lagged(_)) => {}
                        Err(RecvError::Closed) => return None,
                    }
                    if let Ok(Some(job)) = store.job(&id).await {
                        let end = job.state.is_final();
                        return Some((Ok(event(job)), (changes, None, end)));
                    }
                }
            }
        },
    );
    Ok(Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response())
}

/// Query of the history endpoint.
#[derive(Debug, serde::Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub(super) struct HistoryQuery {
    /// Comma-separated channel names (default: all that were kept).
    channels: Option<String>,
    /// Keep every n-th stored sample (default 1).
    #[param(minimum = 1)]
    decimation: Option<usize>,
}

/// What the history endpoints answer with 200.
const HISTORY_200: &str = "Columns `t_s` and one per channel (JSON, the default), CSV with `Accept: text/csv`, or a plot of the chosen channels against time with `Accept: image/svg+xml` (the felt excitation of the paper's Figs. 3-4: `channels=felt_accel_x_m_s2,...`)";

/// `GET /v1/simulations/{id}/runs/{index}/history`: the kept time histories of one run,
/// as JSON columns or, with `Accept: text/csv`, as CSV.
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history", tag = "simulations",
    params(
        ("id" = String, Path, description = "The simulation's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = HISTORY_200, content(
            (HistoryColumns = "application/json"),
            (String = "text/csv", example = "t_s,lat_disp_rel_m\n0,0\n0.025,0.0001\n"),
            (String = "image/svg+xml"))),
        (status = 308, description = "The id is a study's: the path under `/v1/studies` (this path answered for studies before; the redirect stays for one release)"),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such simulation, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn history(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
    headers: HeaderMap,
    uri: axum::http::Uri,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    if job.kind == "study" {
        let query = uri.query().map(|q| format!("?{q}")).unwrap_or_default();
        return Ok(moved(&format!(
            "/v1/studies/{id}/runs/{index}/history{query}"
        )));
    }
    if job.kind != "simulation" {
        return Err(ApiError::NotFound(format!("no simulation {id}")));
    }
    run_history(&state, job, index, &query, &headers, &tenant).await
}

/// `GET /v1/studies/{id}/runs/{index}/history`: a study run's kept time histories.
#[utoipa::path(get, path = "/v1/studies/{id}/runs/{index}/history", tag = "studies",
    params(
        ("id" = String, Path, description = "The study's id"),
        ("index" = i64, Path, description = "The run's index in the study, from 0 (one named in the study's `history.runs`)", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = HISTORY_200, content(
            (HistoryColumns = "application/json"),
            (String = "text/csv"),
            (String = "image/svg+xml"))),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study, or the run's time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub(super) async fn study_history(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    run_history(&state, job, index, &query, &headers, &tenant).await
}

/// `GET /v1/simulations/{id}/runs/{index}/history.csv`: as CSV, whatever `Accept` says
/// (a generated client sends none, and reads the first media type declared).
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history.csv", tag = "simulations",
    params(
        ("id" = String, Path, description = "The simulation's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "A header `t_s,<channel>...` and one row per kept sample", content_type = "text/csv", body = String,
            example = "t_s,lat_disp_rel_m\n0,0\n0.025,0.0001\n"),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such simulation, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn history_csv(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "simulation").await?;
    run_history(&state, job, index, &query, &as_accept("text/csv"), &tenant).await
}

/// `GET /v1/simulations/{id}/runs/{index}/history.svg`: the plot of the chosen channels.
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history.svg", tag = "simulations",
    params(
        ("id" = String, Path, description = "The simulation's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "The chosen channels against time (the felt excitation of the paper's Figs. 3-4: `channels=felt_accel_x_m_s2,felt_accel_y_m_s2,felt_accel_z_m_s2`), titled with vehicle, speed and earthquake", content_type = "image/svg+xml", body = String),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such simulation, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn history_svg(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "simulation").await?;
    run_history(
        &state,
        job,
        index,
        &query,
        &as_accept("image/svg+xml"),
        &tenant,
    )
    .await
}

/// `GET /v1/studies/{id}/runs/{index}/history.csv`.
#[utoipa::path(get, path = "/v1/studies/{id}/runs/{index}/history.csv", tag = "studies",
    params(
        ("id" = String, Path, description = "The study's id"),
        ("index" = i64, Path, description = "The run's index in the study, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "A header `t_s,<channel>...` and one row per kept sample", content_type = "text/csv", body = String),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study, or the run's time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub(super) async fn study_history_csv(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    run_history(&state, job, index, &query, &as_accept("text/csv"), &tenant).await
}

/// `GET /v1/studies/{id}/runs/{index}/history.svg`.
#[utoipa::path(get, path = "/v1/studies/{id}/runs/{index}/history.svg", tag = "studies",
    params(
        ("id" = String, Path, description = "The study's id"),
        ("index" = i64, Path, description = "The run's index in the study, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "The chosen channels against time, titled with vehicle, speed, origin, PGA and earthquake", content_type = "image/svg+xml", body = String),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study, or the run's time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub(super) async fn study_history_svg(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    run_history(
        &state,
        job,
        index,
        &query,
        &as_accept("image/svg+xml"),
        &tenant,
    )
    .await
}

/// Headers that ask for `media`.
fn as_accept(media: &'static str) -> HeaderMap {
    let mut headers = HeaderMap::new();
    headers.insert(header::ACCEPT, header::HeaderValue::from_static(media));
    headers
}

/// One run's kept histories, as JSON columns, CSV or an SVG plot (by `Accept`).
async fn run_history(
    state: &ApiState,
    job: Job,
    index: i64,
    query: &HistoryQuery,
    headers: &HeaderMap,
    tenant: &str,
) -> Result<Response, ApiError> {
    let id = job.id.clone();
    let (names, columns) = state.shared.store.run_history(&id, index).await?.ok_or_else(|| {
        ApiError::NotFound(format!(
            "no time histories of run {index} of simulation {id} (ask for them with \"history\" when submitting)"
        ))
    })?;
    let step = query.decimation.unwrap_or(1);
    if step == 0 {
        return Err(ApiError::BadRequest("decimation must be at least 1".into()));
    }
    let wanted: Vec<usize> = match &query.channels {
        None => (0..names.len()).collect(),
        Some(list) => list
            .split(',')
            .map(|n| {
                names.iter().position(|m| m == n.trim()).ok_or_else(|| {
                    ApiError::BadRequest(format!(
                        "channels: `{n}` was not kept; kept: {}",
                        names.join(", ")
                    ))
                })
            })
            .collect::<Result<_, _>>()?,
    };
    let pick = |column: &Vec<f64>| -> Vec<f64> { column.iter().step_by(step).copied().collect() };
    let accept = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default();
    let csv = accept.contains("text/csv");
    if accept.contains("image/svg+xml") {
        let chosen: Vec<(String, Vec<f64>)> = wanted
            .iter()
            .map(|&i| (names[i].clone(), pick(&columns[i + 1])))
            .collect();
        let title = studies::run_title(state, &job, index, tenant).await?;
        let svg = crate::plot::history_svg(&title, &pick(&columns[0]), &chosen)
            .map_err(ApiError::Internal)?;
        return Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response());
    }
    if csv {
        let t = pick(&columns[0]);
        let chosen: Vec<Vec<f64>> = wanted.iter().map(|&i| pick(&columns[i + 1])).collect();
        let mut out = String::from("t_s");
        for &i in &wanted {
            out.push(',');
            out.push_str(&names[i]);
        }
        out.push('\n');
        for (k, tk) in t.iter().enumerate() {
            out.push_str(&tk.to_string());
            for c in &chosen {
                out.push(',');
                out.push_str(&c[k].to_string());
            }
            out.push('\n');
        }
        return Ok(([(header::CONTENT_TYPE, "text/csv")], out).into_response());
    }
    let channels = wanted
        .iter()
        .map(|&i| (names[i].clone(), pick(&columns[i + 1])))
        .collect();
    Ok(Json(HistoryColumns {
        t_s: pick(&columns[0]),
        channels,
    })
    .into_response())
}

/// The log span of a request, with the request id a client can quote.
fn request_span(request: &axum::extract::Request) -> tracing::Span {
    let id = request
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("-");
    tracing::info_span!("request", method = %request.method(), path = %request.uri().path(), request_id = %id)
}

/// CORS for browser dashboards: only the configured origins, the methods and headers the
/// API uses.
fn cors(origins: &[axum::http::HeaderValue]) -> tower_http::cors::CorsLayer {
    use axum::http::Method;
    tower_http::cors::CorsLayer::new()
        .allow_origin(origins.to_vec())
        .allow_methods([Method::GET, Method::POST, Method::DELETE])
        .allow_headers([
            header::AUTHORIZATION,
            header::CONTENT_TYPE,
            header::ACCEPT,
            header::HeaderName::from_static("idempotency-key"),
            header::HeaderName::from_static("x-request-id"),
        ])
        // The request id, so that a dashboard can quote it when it reports a problem.
        .expose_headers([
            header::LOCATION,
            header::RETRY_AFTER,
            header::HeaderName::from_static("x-request-id"),
        ])
}
