//! Studies as jobs: `POST /v1/studies` queues many runs over one or more fields (the
//! earthquakes), cut into shards that many workers share; a worker runs a shard's runs in
//! parallel on every solver thread, storing results in batches as they finish, so partial
//! results are readable while it runs; a shard interrupted by a crash resumes elsewhere
//! with the runs not stored. Aggregates (curves, fragility, ranking) are computed from the
//! stored summaries on request.

use std::sync::Arc;

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::auth::Tenant;
use super::error::ApiError;
use super::request::FieldRef;
use super::state::{check_inputs, enqueue, find, job_out, json_error, ApiState, JobOut};
use crate::service::jobs::worker::{FieldError, Shared};
use crate::service::store::{Job, JobState, NewJob};
use crate::sim::{ExcitationField, RiskSummary, SolverOptions};
use crate::study::{self, Axis, RunMeasures, StudyRun, StudySpec, VehicleSpec};

/// A study as submitted.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[schema(example = json!({"fields": ["example"], "paper": "fig6"}))]
pub struct StudyRequest {
    /// The excitation fields (earthquakes), as a simulation's `field` (default: the
    /// bundled example). Sweeps and runs refer to them by index.
    #[serde(default = "example_only")]
    pub fields: Vec<FieldRef>,
    /// Solver settings (default: time step 0.0025 s).
    #[serde(default)]
    pub solver: Option<SolverOptions>,
    /// Time histories of chosen runs (default none: summaries only):
    /// `{"runs": [0, 17], "decimation": 10, "channels": ["lat_disp_rel_m", ...]}`, read
    /// at `/v1/simulations/{id}/runs/{index}/history`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub history: Option<StudyHistory>,
    /// The study: `paper` (`fig6`, `speed_sweep`, `origin_sweep`), `paper_vehicles`,
    /// `sweeps` (products of `vehicles`, `speeds_m_s`, `origins`, `travels`,
    /// `lane_offsets_m`, `fields`, `pga`), `runs` (a traffic snapshot), `lane_width_m`,
    /// `window`, `duration_s`; docs/studies.md.
    #[serde(flatten)]
    pub spec: StudySpec,
}

/// Which runs of a study keep time histories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StudyHistory {
    /// Run indices (at most 100).
    pub runs: Vec<usize>,
    /// Keep every n-th step (default 10).
    #[serde(default = "ten")]
    pub decimation: usize,
    /// Channel names (default: all).
    #[serde(default)]
    pub channels: Option<Vec<String>>,
}

fn ten() -> usize {
    10
}

impl StudyHistory {
    /// The solver's request, checked against the study's `runs` runs.
    pub(crate) fn request(&self, runs: usize) -> Result<crate::sim::HistoryRequest, String> {
        if self.runs.len() > 100 {
            return Err(format!(
                "history.runs: {} runs; at most 100 keep time histories",
                self.runs.len()
            ));
        }
        if let Some(bad) = self.runs.iter().find(|&&i| i >= runs) {
            return Err(format!(
                "history.runs: {bad} is not a run of this study (it has {runs})"
            ));
        }
        super::request::HistorySpec {
            decimation: self.decimation,
            channels: self.channels.clone(),
        }
        .request()
    }
}

fn example_only() -> Vec<FieldRef> {
    vec![FieldRef::Named(super::request::NamedField::Example)]
}

// By hand rather than with `#[serde(flatten)]`, which would let unknown keys through:
// `fields`, `solver` and `history` are taken out, and the rest must be exactly a study.
impl<'de> Deserialize<'de> for StudyRequest {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut map = serde_json::Map::deserialize(d)?;
        let fields = match map.remove("fields") {
            None => example_only(),
            Some(v) => {
                serde_json::from_value(v).map_err(|e| D::Error::custom(format!("fields: {e}")))?
            }
        };
        let solver = map
            .remove("solver")
            .map(serde_json::from_value::<Option<SolverOptions>>)
            .transpose()
            .map_err(|e| D::Error::custom(format!("solver: {e}")))?
            .flatten();
        let history = map
            .remove("history")
            .map(serde_json::from_value::<Option<StudyHistory>>)
            .transpose()
            .map_err(|e| D::Error::custom(format!("history: {e}")))?
            .flatten();
        let spec =
            serde_json::from_value(serde_json::Value::Object(map)).map_err(D::Error::custom)?;
        Ok(StudyRequest {
            fields,
            solver,
            history,
            spec,
        })
    }
}

/// The fields of a study, from the cache or the store.
pub(crate) async fn fields(
    shared: &Shared,
    refs: &[FieldRef],
) -> Result<Vec<Arc<ExcitationField>>, String> {
    let mut out = Vec::with_capacity(refs.len());
    for (i, r) in refs.iter().enumerate() {
        out.push(shared.field(r).await.map_err(|e| match e {
            FieldError::Client(m) => format!("fields[{i}]: {}", m.trim_start_matches("field.")),
            FieldError::Store(e) => format!("store: {e}"),
        })?);
    }
    Ok(out)
}

/// The runs of a stored or submitted study.
pub(crate) fn expand(
    request: &StudyRequest,
    fields: &[Arc<ExcitationField>],
) -> Result<Vec<StudyRun>, String> {
    let refs: Vec<&ExcitationField> = fields.iter().map(|f| f.as_ref()).collect();
    let options = request.solver.unwrap_or_default();
    options.validate().map_err(|e| format!("solver: {e}"))?;
    let runs = request.spec.expand(&refs)?;
    let history = request
        .history
        .as_ref()
        .map(|h| Ok::<_, String>((h.request(runs.len())?, &h.runs)))
        .transpose()?;
    for (i, run) in runs.iter().enumerate() {
        let (_, steps) = run
            .scenario
            .steps(&options, refs[run.field])
            .map_err(|e| format!("run {i}: {e}"))?;
        if let Some((h, kept)) = &history {
            if kept.contains(&i) {
                super::request::check_history_size(steps, h)
                    .map_err(|e| format!("run {i}: {e}"))?;
            }
        }
    }
    Ok(runs)
}

/// Custom vehicles named in the sweeps and runs become their parameters (as for a
/// simulation); the error names where.
async fn resolve_vehicles(
    state: &ApiState,
    tenant: &str,
    spec: &mut StudySpec,
) -> Result<(), ApiError> {
    let mut lists: Vec<(String, &mut VehicleSpec)> = Vec::new();
    if let Some(v) = spec.paper_vehicles.as_mut() {
        for (j, v) in v.iter_mut().enumerate() {
            lists.push((format!("paper_vehicles[{j}]"), v));
        }
    }
    for (i, sweep) in spec.sweeps.iter_mut().enumerate() {
        for (j, v) in sweep.vehicles.iter_mut().flatten().enumerate() {
            lists.push((format!("sweeps[{i}].vehicles[{j}]"), v));
        }
    }
    for (i, run) in spec.runs.iter_mut().enumerate() {
        lists.push((format!("runs[{i}].vehicle"), &mut run.vehicle));
    }
    for (at, vehicle) in lists {
        if let VehicleSpec::Preset(name) = vehicle {
            if crate::sim::Preset::from_name(name).is_none() {
                let stored = state.shared.store.vehicle(tenant, name).await?.ok_or_else(|| {
                    ApiError::BadRequest(format!(
                        "{at}: `{name}` is neither a preset (car, bus, truck) nor one of your vehicles"
                    ))
                })?;
                *vehicle = VehicleSpec::Custom(Box::new(stored.params));
            }
        }
    }
    Ok(())
}

/// `POST /v1/studies`: checked, expanded (to count the runs), stored, queued.
#[utoipa::path(post, path = "/v1/studies", tag = "studies",
    params(("Idempotency-Key" = Option<String>, Header, description = "As for simulations: a retry with the same key returns the first study")),
    request_body = StudyRequest,
    responses(
        (status = 202, description = "Accepted and queued; `Location` names it; `runs_total` counts its runs", body = JobOut),
        (status = 200, description = "A study with this Idempotency-Key exists: that study", body = JobOut),
        (status = 400, description = "A field of the study is wrong; the problem names it (`sweeps[0].speeds_m_s ...`)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn submit_study(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    headers: axum::http::HeaderMap,
    body: Result<Json<StudyRequest>, axum::extract::rejection::JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(mut request) = body.map_err(json_error)?;
    if request.fields.is_empty() || request.fields.len() > 100 {
        return Err(ApiError::BadRequest("fields: give 1 to 100 fields".into()));
    }
    for (i, f) in request.fields.iter().enumerate() {
        check_inputs(&state, f, &format!("fields[{i}]"), &tenant).await?;
    }
    resolve_vehicles(&state, &tenant, &mut request.spec).await?;
    let fields = fields(&state.shared, &request.fields)
        .await
        .map_err(ApiError::BadRequest)?;
    let runs = expand(&request, &fields).map_err(ApiError::BadRequest)?;
    let text = serde_json::to_string(&request).map_err(|e| ApiError::Internal(e.to_string()))?;
    let inputs: Vec<(&str, Option<&str>)> =
        request.fields.iter().filter_map(FieldRef::inputs).collect();
    let job = NewJob {
        kind: "study",
        request: &text,
        runs: runs.len(),
        inputs: &inputs,
    };
    enqueue(&state, &headers, job, &tenant).await
}

/// A study of the tenant, with its request and runs (expanded again from the stored
/// request: deterministic).
async fn study_of(
    state: &ApiState,
    id: &str,
    tenant: &str,
) -> Result<(Job, StudyRequest, Vec<StudyRun>), ApiError> {
    let job = find(state, id, tenant).await?;
    if job.kind != "study" {
        return Err(ApiError::NotFound(format!(
            "no study {id} ({id} is a simulation)"
        )));
    }
    let request: StudyRequest =
        serde_json::from_str(&job.request).map_err(|e| ApiError::Internal(e.to_string()))?;
    let fields = fields(&state.shared, &request.fields)
        .await
        .map_err(ApiError::Conflict)?;
    let runs = expand(&request, &fields).map_err(ApiError::Internal)?;
    Ok((job, request, runs))
}

/// The measures of every stored run.
async fn measures(
    state: &ApiState,
    job: &Job,
    request: &StudyRequest,
    runs: &[StudyRun],
) -> Result<Vec<(usize, RunMeasures)>, ApiError> {
    let lane = request.spec.lane_width_m();
    let mut out = Vec::new();
    let mut after = -1;
    loop {
        let page = state.shared.store.runs_page(&job.id, after, 5000).await?;
        let Some(last) = page.last() else { break };
        after = last.0;
        for (i, text) in &page {
            let summary: RiskSummary =
                serde_json::from_str(text).map_err(|e| ApiError::Internal(e.to_string()))?;
            let i = *i as usize;
            if let Some(run) = runs.get(i) {
                out.push((
                    i,
                    RunMeasures::new(i, &summary, run.scenario.vehicle.width_m, lane),
                ));
            }
        }
    }
    Ok(out)
}

/// `GET /v1/studies/{id}`.
#[utoipa::path(get, path = "/v1/studies/{id}", tag = "studies",
    params(("id" = String, Path, description = "The study's id")),
    responses(
        (status = 200, description = "The study's state and progress (runs done / total)", body = JobOut),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_study(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<JobOut>, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    if job.kind != "study" {
        return Err(ApiError::NotFound(format!("no study {id}")));
    }
    let shards = state.shared.store.shard_counts(&job.id).await?;
    let mut out = job_out(job);
    out.shards = Some(shards);
    Ok(Json(out))
}

/// Query of the runs of a study.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct RunsQuery {
    /// Runs with an index above this (the cursor: the last index of the previous page;
    /// default: from the first).
    after: Option<i64>,
    /// At most this many (1 to 5000, default 500).
    limit: Option<i64>,
}

/// One finished run of a study: its coordinates, its measures and its risk summary.
#[derive(Serialize, utoipa::ToSchema)]
pub struct StudyRunOut {
    /// Index of the run in the study.
    pub run: i64,
    /// The label of an explicit run (a traffic snapshot's vehicle).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The field (earthquake), by index in the study's `fields`.
    pub field: usize,
    /// The vehicle's name.
    pub vehicle: String,
    /// Intended speed [m/s].
    pub speed_m_s: f64,
    /// Where its centre of gravity started [m].
    pub origin_chainage_m: f64,
    /// Lateral position of its lane, +Y [m].
    pub lane_offset_m: f64,
    /// Direction of travel.
    pub travel: crate::sim::Travel,
    /// The PGA it ran under [m/s^2].
    pub pga_m_s2: f64,
    /// Factor on the record that gave that PGA [-].
    pub excitation_scale: f64,
    /// The headline measures against the lane limit.
    pub measures: RunMeasures,
    /// The whole risk summary.
    pub summary: RiskSummary,
}

/// A page of a study's finished runs.
#[derive(Serialize, utoipa::ToSchema)]
pub struct StudyRunsPage {
    /// The runs, by index.
    pub runs: Vec<StudyRunOut>,
    /// The cursor of the next page (`after=`); null on the last page so far.
    pub next_after: Option<i64>,
}

fn run_out(i: i64, run: &StudyRun, summary: RiskSummary, lane_width_m: f64) -> StudyRunOut {
    let s = &run.scenario;
    StudyRunOut {
        run: i,
        label: run.label.clone(),
        field: run.field,
        vehicle: s.vehicle.name.clone(),
        speed_m_s: s.speed_m_s,
        origin_chainage_m: run.origin_chainage_m,
        lane_offset_m: s.lane_offset_m,
        travel: s.travel,
        pga_m_s2: run.pga_m_s2,
        excitation_scale: s.excitation_scale,
        measures: RunMeasures::new(i as usize, &summary, s.vehicle.width_m, lane_width_m),
        summary,
    }
}

/// `GET /v1/studies/{id}/runs`: the finished runs, paged, while the study runs and after.
#[utoipa::path(get, path = "/v1/studies/{id}/runs", tag = "studies",
    params(("id" = String, Path, description = "The study's id"), RunsQuery),
    responses(
        (status = 200, description = "A page of finished runs in index order: each run's coordinates (field, vehicle, speed, origin, lane, travel, PGA), its measures and its risk summary; `next_after` is the next page's cursor (null on the last page so far). With `Accept: application/x-ndjson`, one StudyRunOut per line (the schema of each line)", content(
            (StudyRunsPage = "application/json"),
            (StudyRunOut = "application/x-ndjson"))),
        (status = 400, description = "`limit` or `after` out of range", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_runs(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
    Query(q): Query<RunsQuery>,
    headers: axum::http::HeaderMap,
) -> Result<Response, ApiError> {
    let limit = q.limit.unwrap_or(500);
    crate::bounds::STUDY_RUNS_LIMIT
        .check("limit", limit as f64)
        .map_err(|e| ApiError::BadRequest(e.to_string()))?;
    let (_, request, runs) = study_of(&state, &id, &tenant).await?;
    let page = state
        .shared
        .store
        .runs_page(&id, q.after.unwrap_or(-1), limit)
        .await?;
    let lane = request.spec.lane_width_m();
    let mut items = Vec::with_capacity(page.len());
    for (i, text) in &page {
        let summary: RiskSummary =
            serde_json::from_str(text).map_err(|e| ApiError::Internal(e.to_string()))?;
        let Some(run) = runs.get(*i as usize) else {
            continue;
        };
        items.push(run_out(*i, run, summary, lane));
    }
    let ndjson = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.contains("application/x-ndjson"));
    if ndjson {
        let mut text = String::new();
        for item in &items {
            text.push_str(
                &serde_json::to_string(item).map_err(|e| ApiError::Internal(e.to_string()))?,
            );
            text.push('\n');
        }
        return Ok(([(header::CONTENT_TYPE, "application/x-ndjson")], text).into_response());
    }
    let next = (page.len() as i64 == limit)
        .then(|| page.last().map(|p| p.0))
        .flatten();
    Ok(Json(StudyRunsPage {
        runs: items,
        next_after: next,
    })
    .into_response())
}

/// Query of the curves of a study.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct CurvesQuery {
    /// `speed` (the paper's Fig. 6a), `origin` (Fig. 6b, and the risk map along the
    /// bridge) or `pga`.
    axis: String,
}

/// `GET /v1/studies/{id}/curves?axis=speed|origin|pga`.
#[utoipa::path(get, path = "/v1/studies/{id}/curves", tag = "studies",
    params(("id" = String, Path, description = "The study's id"), CurvesQuery),
    responses(
        (status = 200, description = "Every curve along the axis among the finished runs: per vehicle, field, direction, lane and the other coordinates, points with the measures (max lateral displacement, sliding onset, lift-off, load-transfer ratio, lane limit, margin)", body = StudyCurves),
        (status = 400, description = "An unknown axis", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_curves(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
    Query(q): Query<CurvesQuery>,
) -> Result<Response, ApiError> {
    let axis = match q.axis.as_str() {
        "speed" => Axis::SpeedMS,
        "origin" => Axis::OriginChainageM,
        "pga" => Axis::PgaMS2,
        other => {
            return Err(ApiError::BadRequest(format!(
                "axis: `{other}` is not speed, origin or pga"
            )))
        }
    };
    let (job, request, runs) = study_of(&state, &id, &tenant).await?;
    let done = measures(&state, &job, &request, &runs).await?;
    let curves = study::curves(&runs, &done, axis);
    Ok(Json(StudyCurves {
        state: job.state,
        runs_done: done.len(),
        runs_total: runs.len(),
        curves,
        notes: super::uploads::accepted_mismatches(&state, &request.fields).await?,
    })
    .into_response())
}

/// A study's curves along one axis.
#[derive(Serialize, utoipa::ToSchema)]
pub struct StudyCurves {
    /// The study's state (curves grow while it runs).
    pub state: JobState,
    /// Runs finished and counted.
    pub runs_done: usize,
    /// Runs in the study.
    pub runs_total: usize,
    /// The curves.
    pub curves: Vec<study::Curve>,
    /// What the results rest on that a reader must know: a deck response stored with
    /// `mismatch=accept` (it ends before its record, so the runs end there).
    pub notes: Vec<String>,
}

/// A study's fragility curves.
#[derive(Serialize, utoipa::ToSchema)]
pub struct StudyFragility {
    /// The study's state.
    pub state: JobState,
    /// Runs finished and counted.
    pub runs_done: usize,
    /// Per vehicle and field.
    pub fragility: Vec<study::FragilityCurve>,
    /// What the results rest on that a reader must know: a deck response stored with
    /// `mismatch=accept` (it ends before its record, so the runs end there).
    pub notes: Vec<String>,
}

/// A study's runs by risk.
#[derive(Serialize, utoipa::ToSchema)]
pub struct StudyRanking {
    /// The study's state.
    pub state: JobState,
    /// The runs on the bridge during their summary window (every run, in a field
    /// without a bridge), smallest margin to the lane limit first.
    pub ranking: Vec<study::RankedRun>,
    /// Indices of the ranked runs that exceed the lane limit.
    pub exceeding: Vec<usize>,
    /// The runs that were not on the bridge during their summary window (they had left
    /// it or not reached it): ranked the same way, apart, never as the bridge's risk.
    pub off_deck: Vec<study::RankedRun>,
    /// What the results rest on that a reader must know: a deck response stored with
    /// `mismatch=accept` (it ends before its record, so the runs end there).
    pub notes: Vec<String>,
}

/// `GET /v1/studies/{id}/fragility`.
#[utoipa::path(get, path = "/v1/studies/{id}/fragility", tag = "studies",
    params(("id" = String, Path, description = "The study's id")),
    responses(
        (status = 200, description = "Per vehicle and field, over the finished runs at two or more PGA levels: the lognormal fragility of leaving the lane fitted by maximum likelihood (median PGA [m/s2], dispersion), or why no fit exists (`fit.status`), and the observed fraction at each level", body = StudyFragility,
            example = json!({"state": "succeeded", "runs_done": 70, "fragility": [{"vehicle": "bus", "field": 0, "limit_state": "lateral displacement beyond the lane limit", "runs": 70, "exceeded": 31, "fit": {"status": "fitted", "median_pga_m_s2": 6.1, "dispersion": 0.42, "log_likelihood": -30.2}, "observed": [{"pga_m_s2": 1.0, "fraction": 0.0, "runs": 10}]}], "notes": []})),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_fragility(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (job, request, runs) = study_of(&state, &id, &tenant).await?;
    let done = measures(&state, &job, &request, &runs).await?;
    let curves = study::fragility_curves(&runs, &done);
    Ok(Json(StudyFragility {
        state: job.state,
        runs_done: done.len(),
        fragility: curves,
        notes: super::uploads::accepted_mismatches(&state, &request.fields).await?,
    })
    .into_response())
}

/// `GET /v1/studies/{id}/ranking`: a traffic snapshot's answer.
#[utoipa::path(get, path = "/v1/studies/{id}/ranking", tag = "studies",
    params(("id" = String, Path, description = "The study's id")),
    responses(
        (status = 200, description = "The finished runs by risk, smallest margin to the lane limit first, and those that exceed it; runs that were not on the bridge during their window are ranked apart (`off_deck`)", body = StudyRanking),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_ranking(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (job, request, runs) = study_of(&state, &id, &tenant).await?;
    let done = measures(&state, &job, &request, &runs).await?;
    let road: Vec<bool> = request
        .fields
        .iter()
        .map(|f| matches!(f.inputs(), Some((_, None))))
        .collect();
    let ranked = study::rank(&runs, &done, &road);
    Ok(Json(StudyRanking {
        state: job.state,
        ranking: ranked.ranking,
        exceeding: ranked.exceeding,
        off_deck: ranked.off_deck,
        notes: super::uploads::accepted_mismatches(&state, &request.fields).await?,
    })
    .into_response())
}

/// A field's name for titles and legends: the ground motion's name, on the bridge
/// response's.
pub(crate) async fn field_name(
    state: &ApiState,
    tenant: &str,
    field: &FieldRef,
) -> Result<String, ApiError> {
    Ok(match field.inputs() {
        None => "bundled example".to_owned(),
        Some((gm, br)) => {
            let gm_name = state
                .shared
                .store
                .ground_motion(gm)
                .await?
                .map_or_else(|| gm.to_owned(), |g| g.0.name);
            match br {
                None => format!("{gm_name} (road)"),
                Some(br) => {
                    // The bridge's name where the response was computed on a stored
                    // bridge: the response's own is often its first file's.
                    let response = state.shared.store.bridge_response(br).await?;
                    let bridge = match response.as_ref().and_then(|r| r.0.bridge_id.as_deref()) {
                        Some(b) => state
                            .shared
                            .store
                            .bridge(tenant, b)
                            .await?
                            .map(|b| b.0.name),
                        None => None,
                    };
                    let br_name = bridge
                        .or_else(|| response.map(|r| r.0.name))
                        .unwrap_or_else(|| br.to_owned());
                    format!("{gm_name} on {br_name}")
                }
            }
        }
    })
}

async fn field_names(
    state: &ApiState,
    tenant: &str,
    request: &StudyRequest,
) -> Result<Vec<String>, ApiError> {
    let mut names = Vec::new();
    for f in &request.fields {
        names.push(field_name(state, tenant, f).await?);
    }
    Ok(names)
}

/// The title of a run's time-history plot (vehicle, speed, origin, earthquake and
/// bridge) and what the plot marks of the run: its summary window and lane limit.
pub(crate) async fn run_plot_context(
    state: &ApiState,
    job: &Job,
    index: i64,
    tenant: &str,
) -> Result<(String, crate::plot::RunContext), ApiError> {
    let window_s = state
        .shared
        .store
        .runs_page(&job.id, index - 1, 1)
        .await?
        .into_iter()
        .find(|(i, _)| *i == index)
        .and_then(|(_, text)| serde_json::from_str::<RiskSummary>(&text).ok())
        .map(|s| (s.window_start_s, s.window_end_s));
    let context = |lane_limit_m: Option<f64>| crate::plot::RunContext {
        window_s,
        lane_limit_m,
    };
    if job.kind == "study" {
        let (_, request, runs) = study_of(state, &job.id, tenant).await?;
        let Some(r) = runs.get(index as usize) else {
            return Ok((format!("Run {index} of study {}", job.id), context(None)));
        };
        let name = field_name(state, tenant, &request.fields[r.field]).await?;
        let s = &r.scenario;
        let limit = (request.spec.lane_width_m() - s.vehicle.width_m) / 2.0;
        return Ok((
            format!(
                "{} at {} m/s from {:.0} m, PGA {:.2} m/s² — {name} (study run {index})",
                s.vehicle.name, s.speed_m_s, r.origin_chainage_m, r.pga_m_s2
            ),
            context(Some(limit)),
        ));
    }
    let request: super::request::SimulationRequest =
        serde_json::from_str(&job.request).map_err(|e| ApiError::Internal(e.to_string()))?;
    let name = field_name(state, tenant, &request.field).await?;
    let Some(run) = request.vehicles.get(index as usize) else {
        return Ok((format!("Run {index} — {name}"), context(None)));
    };
    let vehicle = run.vehicle.params().ok();
    let lane_width_m = request
        .lane_width_m
        .unwrap_or(crate::study::spec::DEFAULT_LANE_WIDTH_M);
    let label = run
        .label
        .as_ref()
        .map(|l| format!("{l}: "))
        .unwrap_or_default();
    let vehicle_name = match &run.vehicle {
        VehicleSpec::Preset(p) => p.clone(),
        VehicleSpec::Custom(p) => p.name.clone(),
    };
    Ok((
        format!(
            "{label}{vehicle_name} at {} m/s — {name} (run {index})",
            run.speed_m_s
        ),
        context(vehicle.map(|v| (lane_width_m - v.width_m) / 2.0)),
    ))
}

/// A plot's format: its name's extension, else the `Accept` header (PNG when it asks
/// for `image/png` and not for SVG), else SVG.
pub(crate) fn plot_format(
    name: &str,
    headers: &axum::http::HeaderMap,
) -> (String, crate::plot::Format) {
    use crate::plot::Format;
    if let Some(stem) = name.strip_suffix(".svg") {
        return (stem.to_owned(), Format::Svg);
    }
    if let Some(stem) = name.strip_suffix(".png") {
        return (stem.to_owned(), Format::Png);
    }
    let accept = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default();
    let format = if accept.contains("image/png") && !accept.contains("image/svg+xml") {
        Format::Png
    } else {
        Format::Svg
    };
    (name.to_owned(), format)
}

/// A figure as the response body in `format`.
pub(crate) fn plot_response(
    figure: &crate::plot::Figure,
    format: crate::plot::Format,
) -> Result<Response, ApiError> {
    let body = figure
        .render(format)
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok(([(header::CONTENT_TYPE, format.media_type())], body).into_response())
}

/// The supports to mark on a study's chainage axis: those of the bridge its fields'
/// deck responses were computed on, when they share one.
async fn study_supports(
    state: &ApiState,
    tenant: &str,
    request: &StudyRequest,
) -> Result<Vec<crate::operations::Support>, ApiError> {
    let mut bridge = None;
    for f in &request.fields {
        let Some((_, Some(response))) = f.inputs() else {
            return Ok(Vec::new());
        };
        let of = state
            .shared
            .store
            .bridge_response(response)
            .await?
            .and_then(|(info, ..)| info.bridge_id);
        match (&bridge, of) {
            (_, None) => return Ok(Vec::new()),
            (None, Some(b)) => bridge = Some(b),
            (Some(a), Some(b)) if *a != b => return Ok(Vec::new()),
            _ => {}
        }
    }
    match bridge {
        Some(b) => super::in_service::bridge_supports(state, tenant, &b).await,
        None => Ok(Vec::new()),
    }
}

/// `GET /v1/studies/{id}/plots/{plot}`: `speed`, `origin`, `pga` (Fig. 6 style),
/// `risk-map` or `fragility`, as `.svg` or `.png`.
#[utoipa::path(get, path = "/v1/studies/{id}/plots/{plot}", tag = "studies",
    params(("id" = String, Path, description = "The study's id"),
           ("plot" = String, Path, description = "`speed`, `origin`, `pga` (max lateral displacement in the window against that axis, one line per curve, each vehicle's lane limit drawn), `risk-map` (margin to the lane limit along the bridge, its supports marked) or `fragility` (probability of leaving the lane against PGA, fitted and observed); with `.svg` or `.png`, or bare with `Accept: image/png` for a PNG (SVG otherwise). docs/plots.md says how to read each.", example = "speed.svg")),
    responses(
        (status = 200, description = "The plot, from the runs finished so far: titled with the earthquake and bridge, axes labelled with units, the legend beside the data; more curves than eight go to small multiples by vehicle. SVG, or PNG (twice the SVG's size, rendered in-process with the embedded font)", content(
            (String = "image/svg+xml"),
            (super::forms::PngImage = "image/png"))),
        (status = 404, description = "No such study or plot, or no curve of that kind in the study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_plot(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, plot)): Path<(String, String)>,
    headers: axum::http::HeaderMap,
) -> Result<Response, ApiError> {
    let (name, format) = plot_format(&plot, &headers);
    let axis = match name.as_str() {
        "speed" => Some(Axis::SpeedMS),
        "origin" | "risk-map" => Some(Axis::OriginChainageM),
        "pga" => Some(Axis::PgaMS2),
        "fragility" => None,
        _ => {
            return Err(ApiError::NotFound(format!(
                "no plot `{plot}`: speed, origin, pga, risk-map or fragility, as .svg or .png"
            )))
        }
    };
    let (job, request, runs) = study_of(&state, &id, &tenant).await?;
    let done = measures(&state, &job, &request, &runs).await?;
    let names = field_names(&state, &tenant, &request).await?;
    let place = if names.len() == 1 {
        names[0].clone()
    } else {
        format!("{} earthquakes", names.len())
    };
    let figure = match axis {
        None => {
            let curves = study::fragility_curves(&runs, &done);
            if curves.is_empty() {
                return Err(ApiError::NotFound(format!(
                    "study {id} has no fragility curves (yet): they need finished runs at two or more PGA levels"
                )));
            }
            crate::plot::fragility(&curves, &names, &place)
        }
        Some(axis) => {
            let curves = study::curves(&runs, &done, axis);
            if curves.is_empty() {
                return Err(ApiError::NotFound(format!(
                    "study {id} has no curves against {name} (yet)"
                )));
            }
            if name == "risk-map" {
                let supports = study_supports(&state, &tenant, &request).await?;
                crate::plot::risk_map(&curves, &names, &place, &supports)
            } else {
                crate::plot::displacement_curves(&curves, &names, &place)
            }
        }
    };
    plot_response(&figure, format)
}

/// `POST /v1/studies/{id}/cancel`: as for simulations, within a second.
#[utoipa::path(post, path = "/v1/studies/{id}/cancel", tag = "studies",
    params(("id" = String, Path, description = "The study's id")),
    responses(
        (status = 202, description = "Cancellation asked; finished runs stay readable", body = JobOut),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "The study has already ended", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn cancel_study(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    if job.kind != "study" {
        return Err(ApiError::NotFound(format!("no study {id}")));
    }
    super::state::cancel_job(&state, job).await
}
