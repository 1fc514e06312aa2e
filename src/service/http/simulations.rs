//! The simulations resource: submit, follow, cancel, read the result.

use axum::extract::rejection::JsonRejection;
use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::Response;
use axum::Json;
use serde::Serialize;

use super::auth::Tenant;
use super::error::ApiError;
use super::request::SimulationRequest;
use super::state::{
    cancel_job, check_inputs, enqueue, find, find_kind, job_out, json_error, ApiState, JobOut,
};
use super::vehicles;
use crate::service::jobs::worker::FieldError;
use crate::service::store::{JobState, NewJob};
use crate::sim::RiskSummary;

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
    /// What the results rest on that a reader must know: a deck response stored with
    /// `mismatch=accept` (it ends before its record, so the runs end there).
    pub notes: Vec<String>,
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
pub async fn submit(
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

/// A job's state and progress.
#[utoipa::path(get, path = "/v1/simulations/{id}", tag = "simulations",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 200, description = "The job", body = JobOut),
        (status = 404, description = "No such job (or another tenant's)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn status(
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
pub async fn result(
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
    let notes = super::uploads::accepted_mismatches(&state, [&request.field]).await?;
    Ok(Json(SimulationResult {
        simulation: job_out(job),
        runs,
        notes,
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
pub async fn cancel(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    cancel_job(&state, job).await
}
