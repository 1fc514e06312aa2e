//! The HTTP API: thin handlers (parse, call the store, map the error).

use std::sync::atomic::Ordering;
use std::sync::Arc;

use axum::extract::rejection::JsonRejection;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Serialize;
use serde_json::json;

use super::auth::Tenant;
use super::error::ApiError;
use super::request::SimulationRequest;
use super::store::InputTable;
use super::store::{Job, JobState};
use super::uploads;
use super::worker::{FieldError, Shared};
use crate::sim::{Preset, VehicleParams};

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

/// The routes of the service.
pub fn router(state: ApiState) -> Router {
    Router::new()
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .route("/v1/vehicles", get(vehicles))
        .route("/v1/simulations", post(submit))
        .route("/v1/simulations/{id}", get(status))
        .route("/v1/simulations/{id}/result", get(result))
        .route("/v1/simulations/{id}/cancel", post(cancel))
        .route("/v1/simulations/{id}/events", get(events))
        .route("/v1/simulations/{id}/runs/{index}/history", get(history))
        .route("/metrics", get(metrics))
        .route("/v1/ground-motions", get(uploads::list_ground_motions))
        .route(
            "/v1/ground-motions/{id}",
            get(uploads::get_ground_motion).delete(uploads::delete_ground_motion),
        )
        .route(
            "/v1/ground-motions/{id}/series",
            get(uploads::get_ground_motion_series),
        )
        .route(
            "/v1/bridge-responses/{id}",
            get(uploads::get_bridge_response),
        )
        // JSON requests keep axum's small default limit (2 MB); records and deck
        // responses may be as large as the upload limit.
        .merge(
            Router::new()
                .route("/v1/ground-motions", post(uploads::upload_ground_motion))
                .route(
                    "/v1/bridge-responses",
                    post(uploads::upload_bridge_response),
                )
                .layer(axum::extract::DefaultBodyLimit::max(
                    state.upload_limit_bytes,
                ))
                .layer(shed_beyond(state.max_uploads, "uploads")),
        )
        .layer(axum::middleware::from_fn_with_state(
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

async fn healthz() -> &'static str {
    "ok"
}

async fn readyz(State(state): State<ApiState>) -> Response {
    let database = state.shared.store.ping().await;
    let workers = state.shared.alive.load(Ordering::SeqCst);
    let ready = database && workers > 0;
    let status = if ready {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    (
        status,
        Json(json!({"ready": ready, "database": database, "workers": workers})),
    )
        .into_response()
}

async fn vehicles() -> Json<Vec<VehicleParams>> {
    Json(Preset::ALL.into_iter().map(VehicleParams::preset).collect())
}

/// A job as answered, with its links.
#[derive(Serialize)]
struct JobOut {
    #[serde(flatten)]
    job: Job,
    progress: f64,
    links: serde_json::Value,
}

fn job_out(job: Job) -> JobOut {
    let id = job.id.clone();
    let progress = if job.runs_total > 0 {
        job.runs_done as f64 / job.runs_total as f64
    } else {
        0.0
    };
    JobOut {
        job,
        progress,
        links: json!({
            "self": format!("/v1/simulations/{id}"),
            "result": format!("/v1/simulations/{id}/result"),
            "cancel": format!("/v1/simulations/{id}/cancel"),
        }),
    }
}

async fn submit(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    headers: HeaderMap,
    body: Result<Json<SimulationRequest>, JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(request) = body.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::TooLarge(format!(
                "a simulation request is JSON of at most 2 MB: {}",
                e.body_text()
            ))
        } else {
            ApiError::BadRequest(e.body_text())
        }
    })?;
    check_inputs(&state, &request.field, &tenant).await?;
    let field = state
        .shared
        .field(&request.field)
        .await
        .map_err(|e| match e {
            FieldError::Client(m) => ApiError::BadRequest(m),
            FieldError::Store(e) => e.into(),
        })?;
    let scenarios = request.scenarios(&field).map_err(ApiError::BadRequest)?;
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
    let text = serde_json::to_string(&request).map_err(|e| ApiError::Internal(e.to_string()))?;
    // The job is in the database before the 202 is sent.
    let (job, created) = state
        .shared
        .store
        .insert_job(&text, scenarios.len(), key, request.field.inputs(), &tenant)
        .await?;
    if created {
        state.shared.wake.notify_one();
    }
    let location = format!("/v1/simulations/{}", job.id);
    let code = if created {
        StatusCode::ACCEPTED
    } else {
        StatusCode::OK
    };
    Ok((code, [(header::LOCATION, location)], Json(job_out(job))).into_response())
}

/// The stored inputs a request names must be the tenant's (others' look absent).
async fn check_inputs(
    state: &ApiState,
    field: &super::request::FieldRef,
    tenant: &str,
) -> Result<(), ApiError> {
    let (gm, br) = field.inputs();
    for (table, id, what) in [
        (
            InputTable::GroundMotions,
            gm,
            "field.ground_motion: no ground motion",
        ),
        (
            InputTable::BridgeResponses,
            br,
            "field.bridge_response: no bridge response",
        ),
    ] {
        if let Some(id) = id {
            if state.shared.store.owner(table, id).await?.as_deref() != Some(tenant) {
                return Err(ApiError::BadRequest(format!("{what} {id}")));
            }
        }
    }
    Ok(())
}

async fn find(state: &ApiState, id: &str, tenant: &str) -> Result<Job, ApiError> {
    state
        .shared
        .store
        .job_of(id, tenant)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no simulation {id}")))
}

async fn status(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<JobOut>, ApiError> {
    Ok(Json(job_out(find(&state, &id, &tenant).await?)))
}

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

async fn cancel(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    if matches!(job.state, JobState::Succeeded | JobState::Failed) {
        return Err(ApiError::Conflict(format!(
            "simulation {id} has already ended ({:?})",
            job.state
        )));
    }
    let job = state
        .shared
        .store
        .cancel(&id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no simulation {id}")))?;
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

async fn metrics(State(state): State<ApiState>) -> Result<Response, ApiError> {
    let jobs = state.shared.store.jobs_by_state().await?;
    let text = state
        .shared
        .metrics
        .render(&jobs, state.shared.alive.load(Ordering::SeqCst));
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response())
}

/// `GET /v1/simulations/{id}/events`: Server-Sent Events of the job's state and
/// progress, from its state at connection to its end, so dashboards need not poll.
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
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct HistoryQuery {
    /// Comma-separated channel names (default: all that were kept).
    channels: Option<String>,
    /// Keep every n-th stored sample (default 1).
    decimation: Option<usize>,
}

/// `GET /v1/simulations/{id}/runs/{index}/history`: the kept time histories of one run,
/// as JSON columns or, with `Accept: text/csv`, as CSV.
async fn history(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    axum::extract::Query(query): axum::extract::Query<HistoryQuery>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    find(&state, &id, &tenant).await?;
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
    let csv = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.contains("text/csv"));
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
