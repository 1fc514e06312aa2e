//! The HTTP API: thin handlers (parse, call the store, map the error).

use std::sync::atomic::Ordering;
use std::sync::Arc;

use axum::extract::rejection::JsonRejection;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::{Json, Router};
use serde::Serialize;
use serde_json::json;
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
        .routes(routes!(submit))
        .routes(routes!(status))
        .routes(routes!(result))
        .routes(routes!(cancel))
        .routes(routes!(events))
        .routes(routes!(history))
        .routes(routes!(uploads::list_ground_motions))
        .routes(routes!(
            uploads::get_ground_motion,
            uploads::delete_ground_motion
        ))
        .routes(routes!(uploads::get_ground_motion_series))
        .routes(routes!(uploads::get_bridge_response))
        .routes(routes!(bridges::create_bridge, bridges::list_bridges))
        .routes(routes!(bridges::get_bridge))
        .routes(routes!(bridge_models::get_bridge_model))
        .routes(routes!(uploads::create_synthetic_ground_motion))
        .routes(routes!(bridge_models::compute_response))
        .routes(routes!(bridge_models::get_response_job))
        .routes(routes!(bridge_models::cancel_response_job))
        .routes(routes!(vehicles::list_vehicles, vehicles::create_vehicle))
        .routes(routes!(vehicles::get_vehicle, vehicles::delete_vehicle))
        .routes(routes!(studies::submit_study))
        .routes(routes!(studies::get_study))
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
        .routes(routes!(uploads::upload_bridge_response))
        .routes(routes!(bridge_models::create_bridge_model))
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
    app.layer(axum::middleware::from_fn_with_state(
        state.clone(),
        count_requests,
    ))
    .layer(shed_beyond(state.max_requests, "requests"))
    .layer(tower_http::timeout::TimeoutLayer::with_status_code(
        StatusCode::REQUEST_TIMEOUT,
        state.request_timeout,
    ))
    .layer(cors(&state.cors_origins))
    .layer(tower_http::trace::TraceLayer::new_for_http().make_span_with(request_span))
    .layer(tower_http::request_id::PropagateRequestIdLayer::x_request_id())
    .layer(tower_http::request_id::SetRequestIdLayer::x_request_id(
        tower_http::request_id::MakeRequestUuid,
    ))
    .with_state(state)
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
        (status = 200, description = "Ready", body = Object, example = json!({"ready": true, "role": "all", "database": true, "workers": 2, "workers_live": 1})),
        (status = 503, description = "Not ready: the database does not answer or no worker of this process is alive", body = Object, example = json!({"ready": false, "role": "all", "database": false, "workers": 2, "workers_live": 0})),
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
    (
        status,
        Json(
            json!({"ready": ready, "role": state.role.name(), "database": database,
            "workers": workers, "workers_live": live}),
        ),
    )
        .into_response()
}

/// A job as answered, with its progress and links.
#[derive(Serialize, utoipa::ToSchema)]
#[schema(example = json!({"id": "0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90", "state": "running",
    "created_at": "2026-12-12T13:48:46.123456Z", "started_at": "2026-12-12T13:48:46.130001Z",
    "finished_at": null, "attempts": 1, "runs_total": 2, "runs_done": 1, "cancel_requested": false,
    "error": null, "progress": 0.5, "links": {"self": "/v1/simulations/0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90",
    "result": "/v1/simulations/0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90/result",
    "cancel": "/v1/simulations/0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90/cancel"}}))]
pub struct JobOut {
    #[serde(flatten)]
    job: Job,
    /// How its shards stand (studies: the shards many workers share).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shards: Option<super::queue::ShardCounts>,
    /// Runs done / runs total.
    progress: f64,
    /// Where to read and act on it.
    #[schema(value_type = Object)]
    links: serde_json::Value,
}

pub(super) fn job_out(job: Job) -> JobOut {
    let id = job.id.clone();
    let progress = if job.runs_total > 0 {
        job.runs_done as f64 / job.runs_total as f64
    } else {
        0.0
    };
    let links = if job.kind == "study" {
        json!({
            "self": format!("/v1/studies/{id}"),
            "runs": format!("/v1/studies/{id}/runs"),
            "curves": format!("/v1/studies/{id}/curves?axis=speed"),
            "cancel": format!("/v1/studies/{id}/cancel"),
        })
    } else if job.kind == "deck_response" {
        json!({
            "self": format!("/v1/response-jobs/{id}"),
            "bridge_response": format!("/v1/bridge-responses/{id}"),
            "cancel": format!("/v1/response-jobs/{id}/cancel"),
        })
    } else {
        json!({
            "self": format!("/v1/simulations/{id}"),
            "result": format!("/v1/simulations/{id}/result"),
            "cancel": format!("/v1/simulations/{id}/cancel"),
        })
    };
    JobOut {
        job,
        shards: None,
        progress,
        links,
    }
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
    if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::TooLarge(format!("a JSON request is at most 2 MB: {}", e.body_text()))
    } else {
        ApiError::BadRequest(e.body_text())
    }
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
        (status = 200, description = "`simulation` (the job) and `runs`: one risk summary per vehicle (max lateral displacement in the window and overall, sliding, lift-off, load-transfer ratios, lane margin; docs/model.md)", body = Object,
            example = json!({"simulation": {"id": "0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90", "state": "succeeded"}, "runs": [{"max_lateral_displacement_window": {"value": 0.041, "time_s": 7.3}}]})),
        (status = 404, description = "No such job", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded (yet): no result; the problem says its state and error", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn result(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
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
    let runs: Vec<serde_json::Value> = state
        .shared
        .store
        .runs(&id)
        .await?
        .iter()
        .map(|s| serde_json::from_str(s).map_err(|e| ApiError::Internal(e.to_string())))
        .collect::<Result<_, _>>()?;
    Ok(Json(json!({"simulation": job_out(job), "runs": runs})).into_response())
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

/// `GET /v1/simulations/{id}/events`: Server-Sent Events of the job's state and
/// progress, from its state at connection to its end, so dashboards need not poll.
#[utoipa::path(get, path = "/v1/simulations/{id}/events", tag = "simulations",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 200, description = "Server-Sent Events: `state` and `progress` events, each a JobOut as JSON, from the job's state now to its end", content_type = "text/event-stream", body = String,
            example = "event: progress\ndata: {\"id\":\"0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90\",\"state\":\"running\",\"runs_done\":1,\"runs_total\":2,\"progress\":0.5}\n\n"),
        (status = 404, description = "No such job", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    use axum::response::sse::{Event, KeepAlive, Sse};
    use tokio::sync::broadcast::error::RecvError;

    let job = find(&state, &id, &tenant).await?;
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
struct HistoryQuery {
    /// Comma-separated channel names (default: all that were kept).
    channels: Option<String>,
    /// Keep every n-th stored sample (default 1).
    decimation: Option<usize>,
}

/// `GET /v1/simulations/{id}/runs/{index}/history`: the kept time histories of one run,
/// as JSON columns or, with `Accept: text/csv`, as CSV.
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history", tag = "simulations",
    params(
        ("id" = String, Path, description = "The job's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0"),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "Columns `t_s` and one per channel (JSON), CSV with `Accept: text/csv`, or a plot of the chosen channels against time with `Accept: image/svg+xml` (the felt excitation of the paper's Figs. 3-4: `channels=felt_accel_x_m_s2,...`)", body = Object,
            example = json!({"t_s": [0.0, 0.025], "lateral_displacement_m": [0.0, 0.0001]})),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such job, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
async fn history(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    axum::extract::Query(query): axum::extract::Query<HistoryQuery>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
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
        let title = studies::run_title(&state, &job, index, &tenant).await?;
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
    let mut body = serde_json::Map::new();
    body.insert("t_s".into(), json!(pick(&columns[0])));
    for &i in &wanted {
        body.insert(names[i].clone(), json!(pick(&columns[i + 1])));
    }
    Ok(Json(serde_json::Value::Object(body)).into_response())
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
            header::HeaderName::from_static("idempotency-key"),
        ])
        .expose_headers([header::LOCATION, header::RETRY_AFTER])
}
