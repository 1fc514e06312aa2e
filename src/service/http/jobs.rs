//! The job collections: simulations, studies and deck-response jobs listed (paged,
//! filtered by state and creation time; `/v1/jobs` all kinds, filtered by kind too) and
//! deleted once ended. A job is the same object (`JobOut`) in every listing.

use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::auth::Tenant;
use super::error::ApiError;
use super::paging::{next_after, PageQuery};
use super::state::{find_kind, job_out, query_error, ApiState, JobOut};
use crate::service::store::{job_from_row, Job, JobState, Store};

/// The filters of a job listing.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct JobFilter {
    /// At most this many (1 to 500, default 50).
    #[param(minimum = 1, maximum = 500)]
    pub limit: Option<i64>,
    /// The cursor: `next_after` of the previous page (its last id).
    pub after: Option<String>,
    /// Only jobs in this state.
    pub state: Option<JobState>,
    /// Only jobs created at or after this time (RFC 3339, e.g. `2026-12-18T00:00:00Z`).
    pub created_from: Option<String>,
    /// Only jobs created before this time (RFC 3339).
    pub created_before: Option<String>,
    /// `oldest_first` (the default) or `newest_first`; `after` pages on in that order.
    pub order: Option<JobOrder>,
}

/// The filters of `GET /v1/jobs`: those of every job listing, and the kind.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct AnyJobFilter {
    /// Only jobs of this kind: `simulation`, `study` or `deck_response`.
    pub kind: Option<JobKind>,
    /// At most this many (1 to 500, default 50).
    #[param(minimum = 1, maximum = 500)]
    pub limit: Option<i64>,
    /// The cursor: `next_after` of the previous page (its last id).
    pub after: Option<String>,
    /// Only jobs in this state.
    pub state: Option<JobState>,
    /// Only jobs created at or after this time (RFC 3339, e.g. `2026-12-18T00:00:00Z`).
    pub created_from: Option<String>,
    /// Only jobs created before this time (RFC 3339).
    pub created_before: Option<String>,
    /// `oldest_first` (the default) or `newest_first`; `after` pages on in that order.
    pub order: Option<JobOrder>,
}

/// The order of a job listing, by creation time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobOrder {
    /// The oldest first (the default).
    #[default]
    OldestFirst,
    /// The newest first (the latest events, say).
    NewestFirst,
}

/// The kinds of job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    /// `POST /v1/simulations`.
    Simulation,
    /// `POST /v1/studies`.
    Study,
    /// `POST /v1/bridge-models/{id}/responses`.
    DeckResponse,
    /// `POST /v1/events`.
    Event,
}

impl JobKind {
    fn name(self) -> &'static str {
        match self {
            JobKind::Simulation => "simulation",
            JobKind::Study => "study",
            JobKind::DeckResponse => "deck_response",
            JobKind::Event => "event",
        }
    }
}

/// A page of jobs, oldest first unless `order=newest_first` was asked.
#[derive(Serialize, utoipa::ToSchema)]
pub struct JobPage {
    /// The jobs.
    pub items: Vec<JobOut>,
    /// The cursor of the next page (`after=`); null on the last.
    pub next_after: Option<String>,
}

/// A creation-time bound, in the stored form (so that it compares as text).
fn time_bound(name: &str, text: Option<&str>) -> Result<Option<String>, ApiError> {
    text.map(|t| crate::service::store::parse_rfc3339(name, t))
        .transpose()
        .map_err(ApiError::BadRequest)
}

impl Store {
    /// A page of the tenant's jobs in `page.1`'s order, after the job `page.0`, filtered.
    pub async fn list_jobs(
        &self,
        tenant: &str,
        kind: Option<&str>,
        state: Option<JobState>,
        created: (Option<&str>, Option<&str>),
        page: (Option<&str>, JobOrder),
        limit: i64,
    ) -> Result<Vec<Job>, sqlx::Error> {
        let (beyond, direction) = match page.1 {
            JobOrder::OldestFirst => (">", "ASC"),
            JobOrder::NewestFirst => ("<", "DESC"),
        };
        let rows = sqlx::query(&format!(
            "SELECT * FROM jobs
             WHERE tenant = $1
               AND ($2 IS NULL OR kind = $2)
               AND ($3 IS NULL OR state = $3)
               AND ($4 IS NULL OR created_at >= $4)
               AND ($5 IS NULL OR created_at < $5)
               AND ($6 IS NULL OR (created_at, id) {beyond} (SELECT created_at, id FROM jobs WHERE id = $6 AND tenant = $1))
             ORDER BY created_at {direction}, id {direction} LIMIT $7"
        ))
        .bind(tenant)
        .bind(kind)
        .bind(state.map(JobState::name))
        .bind(created.0)
        .bind(created.1)
        .bind(page.0)
        .bind(limit)
        .fetch_all(self.pool())
        .await?;
        Ok(rows.iter().map(job_from_row).collect())
    }

    /// Deletes an ended job with its results and time histories (the rows that point at
    /// it go with it); `false` when it is not there.
    pub async fn delete_job(&self, id: &str) -> Result<bool, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        // The first statement writes (a no-op update that also says whether the row is
        // there), so that SQLite takes the write lock at once: a transaction that read
        // first could not upgrade to a write after another writer (SQLITE_BUSY).
        // Only an ended job: one a worker still holds keeps every row.
        let ended = sqlx::query(
            "UPDATE jobs SET error = error WHERE id = $1 AND state IN ('succeeded', 'failed', 'cancelled')",
        )
        .bind(id)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        if ended == 0 {
            return Ok(false);
        }
        for table in ["run_results", "run_histories", "shards", "job_inputs"] {
            sqlx::query(&format!("DELETE FROM {table} WHERE job_id = $1"))
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        let deleted = sqlx::query("DELETE FROM jobs WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        tx.commit().await?;
        Ok(deleted > 0)
    }
}

async fn list(
    state: &ApiState,
    tenant: &str,
    kind: Option<JobKind>,
    filter: JobFilter,
) -> Result<Json<JobPage>, ApiError> {
    let limit = PageQuery {
        limit: filter.limit,
        after: None,
    }
    .limit()?;
    let from = time_bound("created_from", filter.created_from.as_deref())?;
    let before = time_bound("created_before", filter.created_before.as_deref())?;
    let jobs = state
        .shared
        .store
        .list_jobs(
            tenant,
            kind.map(JobKind::name),
            filter.state,
            (from.as_deref(), before.as_deref()),
            (filter.after.as_deref(), filter.order.unwrap_or_default()),
            limit,
        )
        .await?;
    let next = next_after(&jobs, limit, |j| j.id.clone());
    Ok(Json(JobPage {
        items: jobs.into_iter().map(job_out).collect(),
        next_after: next,
    }))
}

/// Deletes the tenant's job `id` of `kind` once it has ended (409 before: cancel first).
async fn delete(
    state: &ApiState,
    tenant: &str,
    id: &str,
    kind: &str,
) -> Result<Response, ApiError> {
    let job = find_kind(state, id, tenant, kind).await?;
    if !job.state.is_final() {
        return Err(ApiError::Conflict(format!(
            "{id} is {}: cancel it first (POST {}) and delete it once it has ended",
            job.state.name(),
            job_out(job).links.cancel
        )));
    }
    if !state.shared.store.delete_job(id).await? {
        return Err(ApiError::NotFound(format!("no {kind} {id}")));
    }
    Ok(StatusCode::NO_CONTENT.into_response())
}

const PAGE_200: &str = "A page of your jobs of this kind, oldest first (or newest first: `order=newest_first`); `next_after` is the cursor of the next page (null on the last)";

/// `GET /v1/jobs`: every job of the tenant, of any kind.
#[utoipa::path(get, path = "/v1/jobs", tag = "jobs",
    params(AnyJobFilter),
    responses(
        (status = 200, description = "A page of your jobs (simulations, studies, deck-response jobs), oldest first; `next_after` is the cursor of the next page (null on the last)", body = JobPage),
    ))]
pub async fn list_jobs(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    filter: Result<Query<AnyJobFilter>, QueryRejection>,
) -> Result<Json<JobPage>, ApiError> {
    let Query(f) = filter.map_err(query_error)?;
    let rest = JobFilter {
        limit: f.limit,
        after: f.after,
        state: f.state,
        created_from: f.created_from,
        created_before: f.created_before,
        order: f.order,
    };
    list(&state, &tenant, f.kind, rest).await
}

/// `GET /v1/simulations`.
#[utoipa::path(get, path = "/v1/simulations", tag = "simulations",
    params(JobFilter),
    responses((status = 200, description = PAGE_200, body = JobPage)))]
pub async fn list_simulations(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    filter: Result<Query<JobFilter>, QueryRejection>,
) -> Result<Json<JobPage>, ApiError> {
    let Query(f) = filter.map_err(query_error)?;
    list(&state, &tenant, Some(JobKind::Simulation), f).await
}

/// `GET /v1/studies`.
#[utoipa::path(get, path = "/v1/studies", tag = "studies",
    params(JobFilter),
    responses((status = 200, description = PAGE_200, body = JobPage)))]
pub async fn list_studies(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    filter: Result<Query<JobFilter>, QueryRejection>,
) -> Result<Json<JobPage>, ApiError> {
    let Query(f) = filter.map_err(query_error)?;
    list(&state, &tenant, Some(JobKind::Study), f).await
}

/// `GET /v1/response-jobs`.
#[utoipa::path(get, path = "/v1/response-jobs", tag = "bridges",
    params(JobFilter),
    responses((status = 200, description = PAGE_200, body = JobPage)))]
pub async fn list_response_jobs(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    filter: Result<Query<JobFilter>, QueryRejection>,
) -> Result<Json<JobPage>, ApiError> {
    let Query(f) = filter.map_err(query_error)?;
    list(&state, &tenant, Some(JobKind::DeckResponse), f).await
}

/// `GET /v1/events`.
#[utoipa::path(get, path = "/v1/events", tag = "operations",
    params(JobFilter),
    responses((status = 200, description = PAGE_200, body = JobPage)))]
pub async fn list_events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    filter: Result<Query<JobFilter>, QueryRejection>,
) -> Result<Json<JobPage>, ApiError> {
    let Query(f) = filter.map_err(query_error)?;
    list(&state, &tenant, Some(JobKind::Event), f).await
}

/// `DELETE /v1/simulations/{id}`.
#[utoipa::path(delete, path = "/v1/simulations/{id}", tag = "simulations",
    params(("id" = String, Path, description = "The simulation's id")),
    responses(
        (status = 204, description = "Deleted, with its results and time histories"),
        (status = 404, description = "No such simulation", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "It is queued or running: cancel it first", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_simulation(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    delete(&state, &tenant, &id, "simulation").await
}

/// `DELETE /v1/studies/{id}`.
#[utoipa::path(delete, path = "/v1/studies/{id}", tag = "studies",
    params(("id" = String, Path, description = "The study's id")),
    responses(
        (status = 204, description = "Deleted, with its runs and time histories"),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "It is queued or running: cancel it first", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_study(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    delete(&state, &tenant, &id, "study").await
}

/// `DELETE /v1/response-jobs/{id}`: the job's record; the response it computed stays
/// (`DELETE /v1/bridge-responses/{id}` deletes that).
#[utoipa::path(delete, path = "/v1/response-jobs/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The deck-response job's id")),
    responses(
        (status = 204, description = "Deleted (the bridge response it computed stays)"),
        (status = 404, description = "No such deck-response job", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "It is queued or running: cancel it first", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_response_job(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    delete(&state, &tenant, &id, "deck_response").await
}
