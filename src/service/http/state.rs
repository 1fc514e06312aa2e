//! What the handlers share: the state, the job as every job endpoint answers it, queueing,
//! lookups of the tenant's jobs and inputs, and the mapping of extractor rejections.

use std::sync::Arc;

use axum::extract::rejection::JsonRejection;
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::error::ApiError;
use crate::service::jobs::worker::Shared;
use crate::service::store::InputTable;
use crate::service::store::{Job, JobState, NewJob};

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
    /// Slowest average rate an upload's body may arrive at after the first seconds
    /// [bytes/s] (0: any).
    pub min_upload_bytes_per_s: u64,
    /// Runs per shard of a study (0: chosen from the study's size).
    pub shard_runs: usize,
    /// What this process does (a worker serves only health and metrics).
    pub role: crate::service::Role,
}

impl ApiState {
    /// How many runs each shard of `job` holds: a simulation is one shard (its few runs
    /// are sequential); a study is cut so that many workers share it, in shards big
    /// enough that claiming is a small part of the work and that the batch solver fills
    /// its lanes (256 runs: about 0.3 s of one core for the paper's runs, which end with
    /// their window) and few enough that the queue stays small (at most about 1000).
    pub fn runs_per_shard(&self, job: &NewJob<'_>) -> usize {
        match (job.kind, self.shard_runs) {
            ("study", 0) => job.runs.div_ceil(1000).max(256),
            ("study", n) => n,
            // One bridge per shard: bridges are assessed by as many workers as there are.
            ("event", _) => 1,
            _ => job.runs.max(1),
        }
    }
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
    pub shards: Option<crate::service::jobs::queue::ShardCounts>,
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
        "event" => "events",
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
        "event" => {}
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

/// Queues a job: honours `Idempotency-Key` (a retry gets the first job, 200) and the
/// queue depth (503); the job is in the database before the 202 is sent.
pub(crate) async fn enqueue(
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
    let location = format!("/v1/{}/{}", collection_of(new.kind), job.id);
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

/// A name or label a client gives: 1 to `max_chars` characters (not bytes), not only
/// blanks, no control characters (a NUL cannot be stored on PostgreSQL, a line break or
/// an escape would forge log lines and garble listings).
pub fn check_text(field: &str, text: &str, max_chars: usize) -> Result<(), ApiError> {
    let count = text.chars().count();
    if text.trim().is_empty() || count > max_chars {
        return Err(ApiError::BadRequest(format!(
            "{field}: give 1 to {max_chars} characters (not only blanks); it has {count}"
        )));
    }
    if let Some((at, c)) = text.chars().enumerate().find(|(_, c)| c.is_control()) {
        return Err(ApiError::BadRequest(format!(
            "{field}: character {} is the control character U+{:04X}, which no name or label may hold",
            at + 1,
            c as u32
        )));
    }
    Ok(())
}

/// A query string that does not parse: 400 naming the parameter.
pub fn query_error(e: axum::extract::rejection::QueryRejection) -> ApiError {
    ApiError::BadRequest(format!("query: {}", e.body_text()))
}

/// The stored inputs a request names must be the tenant's (others' look absent); `at`
/// names the field in the request (`field`, `fields[2]`).
pub(crate) async fn check_inputs(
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

pub(crate) async fn find(state: &ApiState, id: &str, tenant: &str) -> Result<Job, ApiError> {
    state
        .shared
        .store
        .job_of(id, tenant)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no simulation {id}")))
}

/// The tenant's job `id` of `kind`; a job of another kind answers 404 naming where it is.
pub(crate) async fn find_kind(
    state: &ApiState,
    id: &str,
    tenant: &str,
    kind: &str,
) -> Result<Job, ApiError> {
    let what = |k: &str| match k {
        "study" => "study",
        "deck_response" => "deck-response job",
        "event" => "event",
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

/// Asks a job (simulation, study, deck response) to stop (409 once it has ended).
pub(crate) async fn cancel_job(state: &ApiState, job: Job) -> Result<Response, ApiError> {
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
