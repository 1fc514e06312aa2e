//! Earthquake events: a record (uploaded with the event, or stored) becomes, on its own,
//! every bridge in service assessed against its current traffic and the tenant's closure
//! policy, and a signed push (`event.assessed`). Also the policy itself.

use axum::extract::{Path, Query, Request, State};
use axum::http::{header, HeaderMap};
use axum::response::Response;
use axum::Json;
use serde::{Deserialize, Serialize};

use super::auth::Tenant;
use super::error::ApiError;
use super::state::{cancel_job, enqueue, find_kind, job_out, json_error, ApiState, JobOut};
use super::uploads::{read_motion_files, uploads, DeckAxesMeasures, GroundMotionQuery};
use crate::operations::{Policy, PolicySpec, RecordIntensity};
use crate::service::jobs::kinds::event::{
    BridgeOutcome, EventBridge, EventJob, RecordChoice, TrafficRef,
};
use crate::service::store::{now_rfc3339, parse_rfc3339, InputTable, JobState, NewJob};
use crate::sim::Measures;
use crate::study::{Axis, Curve, PaperStudy};

/// Most records one event may name.
const MAX_RECORDS: usize = 20;

/// `POST /v1/events` as JSON: stored records.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T05:46:52Z", "station": "KOB001"}))]
pub struct EventRequest {
    /// The event's records (stored ground motions, each with its three components). Each
    /// bridge is assessed with the record of its station, or the strongest when none is.
    pub ground_motions: Vec<String>,
    /// When the earthquake happened (RFC 3339): the order of advice in force.
    pub origin_time: String,
    /// The station of the records whose files do not name one.
    #[serde(default)]
    pub station: Option<String>,
    /// The bridges to assess (default: every bridge in service).
    #[serde(default)]
    pub bridges: Option<Vec<String>>,
    /// `window` (default: each run ends when its summary window is over; the headline
    /// does not change) or `whole_run` (to the record's end).
    #[serde(default)]
    pub measures: Option<Measures>,
    /// The paper's sweeps to run on every bridge beside its traffic, under the same deck
    /// response: `fig6` (both), `speed_sweep` (car, bus, truck at rest to 30 m/s by 2 m/s
    /// from the entry) or `origin_sweep` (from every deck node at 20 m/s). Default none:
    /// they add 3 runs per deck node and 48 per bridge to the event.
    #[serde(default)]
    pub sweeps: Option<PaperStudy>,
}

/// Query of `POST /v1/events` with the record uploaded as multipart `record` parts.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct EventQuery {
    /// When the earthquake happened (RFC 3339); required with a multipart body.
    origin_time: Option<String>,
    /// The station of the record when its files do not name one.
    station: Option<String>,
    /// The bridges to assess, comma-separated (default: every bridge in service).
    bridges: Option<String>,
    /// `window` (default) or `whole_run`.
    measures: Option<String>,
    /// The paper's sweeps on every bridge: `fig6`, `speed_sweep` or `origin_sweep`
    /// (default none; as in the JSON body).
    #[param(value_type = Option<PaperStudy>)]
    sweeps: Option<String>,
    /// A name for the uploaded record.
    name: Option<String>,
    /// Format of the record files (default: detected).
    format: Option<String>,
    /// Units when the files do not state them: g, gal, m/s2.
    units: Option<String>,
    /// Sample interval of one-column text [s].
    dt_s: Option<f64>,
    /// Components onto deck axes, e.g. `X=EW,Y=NS,Z=UD`.
    axes: Option<String>,
}

/// The multipart form of `POST /v1/events/records` (and of `POST /v1/events`).
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct EventFiles {
    /// One `record` part per component file (the three files of a K-NET station), or
    /// one file holding every component.
    record: Vec<super::forms::FilePart>,
}

/// An event with each bridge's state and advice.
#[derive(Serialize, utoipa::ToSchema)]
pub struct EventOut {
    /// The job that assesses it.
    pub event: JobOut,
    /// When the earthquake happened.
    pub origin_time: String,
    /// The station.
    pub station: Option<String>,
    /// Its records.
    pub ground_motions: Vec<String>,
    /// Each bridge: its state (`queued`, `assessed`, `failed`), advice and top vehicles.
    pub bridges: Vec<EventBridgeOut>,
    /// Whether the outcome was recorded (advice in force, webhooks written).
    pub delivered: bool,
}

/// A bridge of an event as answered.
#[derive(Serialize, utoipa::ToSchema)]
pub struct EventBridgeOut {
    /// The bridge.
    pub bridge: String,
    /// Its name.
    pub name: String,
    /// `queued` (not assessed yet), `assessed`, `failed`, or `cancelled` (the event was
    /// cancelled before this bridge was assessed).
    pub state: String,
    /// Its outcome when assessed or failed; `vehicles` holds the ten of smallest margin
    /// (the whole ranking: `ranking`).
    pub outcome: Option<BridgeOutcome>,
    /// Vehicles assessed in all.
    pub vehicles_total: usize,
    /// Where the whole ranking is.
    pub ranking: String,
}

/// The tenant's policy as answered.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PolicyOut {
    /// `default` (the documented default) or `tenant` (set with PUT).
    pub origin: String,
    /// When it was set (none for the default).
    pub updated_at: Option<String>,
    /// The policy.
    pub policy: PolicySpec,
}

async fn record_choice_inputs(
    state: &ApiState,
    tenant: &str,
    ids: &[String],
    event_station: Option<&str>,
) -> Result<Vec<RecordChoice>, ApiError> {
    if ids.is_empty() || ids.len() > MAX_RECORDS {
        return Err(ApiError::BadRequest(format!(
            "ground_motions: give 1 to {MAX_RECORDS} records"
        )));
    }
    let mut out = Vec::new();
    for (i, id) in ids.iter().enumerate() {
        let owned = state
            .shared
            .store
            .owner(InputTable::GroundMotions, id)
            .await?;
        if owned.as_deref() != Some(tenant) {
            return Err(ApiError::BadRequest(format!(
                "ground_motions[{i}]: no ground motion {id}"
            )));
        }
        let Some((_, source, measures)) = state.shared.store.ground_motion(id).await? else {
            return Err(ApiError::BadRequest(format!(
                "ground_motions[{i}]: no ground motion {id}"
            )));
        };
        let measures: DeckAxesMeasures = serde_json::from_str(&measures).unwrap_or_default();
        let Some(axes) = measures.axes.as_ref() else {
            return Err(ApiError::BadRequest(format!(
                "ground_motions[{i}]: {id} has no intensity measures ({}): the rules cannot be applied",
                measures.error.as_deref().unwrap_or("none were computed")
            )));
        };
        let source: serde_json::Value = serde_json::from_str(&source).unwrap_or_default();
        let file_station = source["files"]
            .as_array()
            .into_iter()
            .flatten()
            .find_map(|f| f["metadata"]["station"].as_str().map(str::to_owned));
        out.push(RecordChoice {
            ground_motion: id.clone(),
            station: file_station.or_else(|| event_station.map(str::to_owned)),
            why: String::new(),
            measures: RecordIntensity::of(axes),
            jma_class: measures.jma_class.clone(),
        });
    }
    Ok(out)
}

/// The record a bridge is assessed with: its station's, else the strongest (the
/// largest JMA intensity, then PGA): where the bridge's own station did not record the
/// event, the conservative choice.
fn choose_record(records: &[RecordChoice], station: Option<&str>) -> RecordChoice {
    if records.len() == 1 {
        let mut r = records[0].clone();
        r.why = if station.is_some() && station != r.station.as_deref() {
            "strongest".into()
        } else {
            "only".into()
        };
        return r;
    }
    if let Some(r) = records
        .iter()
        .find(|r| station.is_some() && r.station.as_deref() == station)
    {
        let mut r = r.clone();
        r.why = "station".into();
        return r;
    }
    let key = |r: &RecordChoice| {
        (
            r.measures.jma_intensity.unwrap_or(f64::NEG_INFINITY),
            r.measures.pga_m_s2.unwrap_or(0.0),
        )
    };
    let mut r = records
        .iter()
        .max_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .cloned()
        .unwrap_or_else(|| records[0].clone());
    r.why = "strongest".into();
    r
}

/// The tenant's policy, or the default.
pub(crate) async fn tenant_policy(state: &ApiState, tenant: &str) -> Result<PolicyOut, ApiError> {
    match state.shared.store.policy(tenant).await? {
        Some((text, at)) => Ok(PolicyOut {
            origin: "tenant".into(),
            updated_at: Some(at),
            policy: serde_json::from_str(&text).map_err(|e| ApiError::Internal(e.to_string()))?,
        }),
        None => Ok(PolicyOut {
            origin: "default".into(),
            updated_at: None,
            policy: Policy::default_policy().spec,
        }),
    }
}

/// Checks an event and queues it.
async fn create_event(
    state: &ApiState,
    tenant: &str,
    headers: &HeaderMap,
    request: EventRequest,
) -> Result<Response, ApiError> {
    let origin_time =
        parse_rfc3339("origin_time", &request.origin_time).map_err(ApiError::BadRequest)?;
    if let Some(s) = &request.station {
        if s.trim().is_empty() || s.chars().count() > 100 || s.chars().any(char::is_control) {
            return Err(ApiError::BadRequest(
                "station: give a station code of 1 to 100 printable characters".into(),
            ));
        }
    }
    let records = record_choice_inputs(
        state,
        tenant,
        &request.ground_motions,
        request.station.as_deref(),
    )
    .await?;
    let services = match &request.bridges {
        None => state.shared.store.in_service(tenant).await?,
        Some(ids) => {
            if ids.is_empty() {
                return Err(ApiError::BadRequest(
                    "bridges: none given (leave it out for every bridge in service)".into(),
                ));
            }
            let mut out = Vec::new();
            for (i, id) in ids.iter().enumerate() {
                match state.shared.store.service(tenant, id).await? {
                    Some(s) if s.in_service => out.push(s),
                    _ => {
                        return Err(ApiError::BadRequest(format!(
                            "bridges[{i}]: bridge {id} is not in service (PUT /v1/bridges/{id}/service)"
                        )))
                    }
                }
            }
            out
        }
    };
    if services.is_empty() {
        return Err(ApiError::BadRequest(
            "no bridge is in service: put one in service first (PUT /v1/bridges/{id}/service)"
                .into(),
        ));
    }
    let policy = tenant_policy(state, tenant).await?.policy;
    let posted_at = now_rfc3339();
    let posted =
        time::OffsetDateTime::parse(&posted_at, &time::format_description::well_known::Rfc3339)
            .map_err(|e| ApiError::Internal(e.to_string()))?;
    let mut bridges = Vec::with_capacity(services.len());
    for s in services {
        let name = state
            .shared
            .store
            .bridge(tenant, &s.bridge)
            .await?
            .map(|(b, _, _)| b.name)
            .unwrap_or_default();
        let traffic = state
            .shared
            .store
            .latest_traffic(&s.bridge)
            .await?
            .map(|t| {
                let age_s = time::OffsetDateTime::parse(
                    &t.taken_at,
                    &time::format_description::well_known::Rfc3339,
                )
                .map(|taken| (posted - taken).as_seconds_f64().max(0.0))
                .unwrap_or(0.0);
                TrafficRef {
                    snapshot: t.id,
                    taken_at: t.taken_at,
                    age_s,
                    stale: age_s > policy.traffic_max_age_s,
                    vehicles: t.vehicles,
                }
            });
        bridges.push(EventBridge {
            record: choose_record(&records, s.station.as_deref()),
            bridge: s.bridge,
            name,
            bridge_model: s.bridge_model,
            supports: s.supports,
            lane_width_m: s.lane_width_m,
            station: s.station,
            traffic,
        });
    }
    let job = EventJob {
        tenant: tenant.to_owned(),
        origin_time,
        station: request.station,
        posted_at,
        ground_motions: request.ground_motions,
        policy,
        measures: request.measures.unwrap_or(Measures::Window),
        sweeps: request.sweeps,
        bridges,
    };
    let text = serde_json::to_string(&job).map_err(|e| ApiError::Internal(e.to_string()))?;
    let inputs: Vec<(&str, Option<&str>)> = job
        .ground_motions
        .iter()
        .map(|g| (g.as_str(), None))
        .collect();
    enqueue(
        state,
        headers,
        NewJob {
            kind: "event",
            request: &text,
            runs: job.bridges.len(),
            inputs: &inputs,
        },
        tenant,
    )
    .await
}

/// `POST /v1/events`: an earthquake; every bridge in service is assessed on its own.
#[utoipa::path(post, path = "/v1/events", tag = "events",
    params(("Idempotency-Key" = Option<String>, Header, description = "A retry with the same key returns the first event")),
    request_body(content = EventRequest, content_type = "application/json",
        description = "The event naming stored records. The record itself as multipart `record` parts is also taken here (documented as `POST /v1/events/records`, for generated clients, which take one media type per operation)"),
    responses(
        (status = 202, description = "Accepted; `Location` names it (`/v1/events/{id}`); each bridge in service is one shard of the job", body = JobOut),
        (status = 200, description = "An event with this Idempotency-Key exists: that event", body = JobOut),
        (status = 400, description = "A record cannot be read or is not yours, no bridge is in service, `origin_time` is missing (the problem names the item)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than the upload limit", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn post_event(
    state: State<ApiState>,
    tenant: Tenant,
    headers: HeaderMap,
    query: Result<Query<EventQuery>, axum::extract::rejection::QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    take_event(state, tenant, headers, query, request).await
}

/// `POST /v1/events/records`: an earthquake with its record uploaded in the request.
#[utoipa::path(post, path = "/v1/events/records", tag = "events",
    params(EventQuery, ("Idempotency-Key" = Option<String>, Header, description = "A retry with the same key returns the first event")),
    request_body(content = EventFiles, content_type = "multipart/form-data",
        description = "The record as `record` parts (any format the readers know); `origin_time` (required), `station`, `bridges` and the upload's `axes`, `units`, `format`, `dt_s` in the query. The record is stored as a ground motion of yours"),
    responses(
        (status = 202, description = "Accepted; as `POST /v1/events`", body = JobOut),
        (status = 200, description = "An event with this Idempotency-Key exists: that event", body = JobOut),
        (status = 400, description = "The record cannot be read (the problem names the file and line), `origin_time` is missing, no bridge is in service", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than the upload limit", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn post_event_records(
    state: State<ApiState>,
    tenant: Tenant,
    headers: HeaderMap,
    query: Result<Query<EventQuery>, axum::extract::rejection::QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    if !is_multipart(&headers) {
        // Read what was sent first: a client still sending would meet a closed connection.
        let _ = axum::body::to_bytes(request.into_body(), 64 * 1024 * 1024).await;
        return Err(ApiError::BadRequest(
            "send the record as multipart/form-data `record` parts (stored records: POST /v1/events with JSON)".into(),
        ));
    }
    take_event(state, tenant, headers, query, request).await
}

fn is_multipart(headers: &HeaderMap) -> bool {
    headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("multipart/form-data"))
}

/// JSON or multipart, whichever the request is.
async fn take_event(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    headers: HeaderMap,
    query: Result<Query<EventQuery>, axum::extract::rejection::QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    if !is_multipart(&headers) {
        let body = axum::Json::<EventRequest>::from_request(request, &state)
            .await
            .map_err(json_error)?;
        if let Ok(Query(q)) = &query {
            if q.origin_time.is_some() || q.name.is_some() || q.axes.is_some() {
                return Err(ApiError::BadRequest(
                    "the query's record parameters go with a multipart upload; with JSON, give everything in the body".into(),
                ));
            }
        }
        return create_event(&state, &tenant, &headers, body.0).await;
    }
    let files = uploads(request, "record").await?;
    let Query(q) = query.map_err(super::state::query_error)?;
    if let Some(other) = files.iter().find(|f| f.field != "record") {
        return Err(ApiError::BadRequest(format!(
            "part `{}`: an event's multipart body has `record` parts only (its other fields go in the query)",
            other.field
        )));
    }
    let origin_time = q.origin_time.clone().ok_or_else(|| {
        ApiError::BadRequest(
            "origin_time: give the earthquake's origin time (RFC 3339) in the query".into(),
        )
    })?;
    parse_rfc3339("origin_time", &origin_time).map_err(ApiError::BadRequest)?;
    let measures: Option<Measures> = query_choice("measures", &q.measures, "window or whole_run")?;
    let sweeps: Option<PaperStudy> =
        query_choice("sweeps", &q.sweeps, "fig6, speed_sweep or origin_sweep")?;
    let upload = GroundMotionQuery {
        name: q
            .name
            .clone()
            .or_else(|| Some(format!("event record {origin_time}"))),
        format: q.format.clone(),
        units: q.units.clone(),
        dt_s: q.dt_s,
        axes: q.axes.clone(),
    };
    let (name, motion, source, measures_of_record) = read_motion_files(files, &upload).await?;
    let measures_json =
        serde_json::to_value(&measures_of_record).map_err(|e| ApiError::Internal(e.to_string()))?;
    let info = state
        .shared
        .store
        .put_ground_motion(&tenant, &name, &motion, &source, &measures_json)
        .await?;
    let bridges = q.bridges.as_deref().map(|b| {
        b.split(',')
            .map(|s| s.trim().to_owned())
            .filter(|s| !s.is_empty())
            .collect()
    });
    create_event(
        &state,
        &tenant,
        &headers,
        EventRequest {
            ground_motions: vec![info.id],
            origin_time,
            station: q.station,
            bridges,
            measures,
            sweeps,
        },
    )
    .await
}

use axum::extract::FromRequest;

/// A query parameter naming one of an enumeration's (snake_case) values, as the JSON body
/// names it.
fn query_choice<T: serde::de::DeserializeOwned>(
    field: &str,
    value: &Option<String>,
    choices: &str,
) -> Result<Option<T>, ApiError> {
    value
        .as_deref()
        .map(|v| {
            serde_json::from_value(serde_json::Value::String(v.to_owned()))
                .map_err(|_| ApiError::BadRequest(format!("{field}: `{v}` is not {choices}")))
        })
        .transpose()
}

async fn event_job(
    state: &ApiState,
    tenant: &str,
    id: &str,
) -> Result<(crate::service::store::Job, EventJob), ApiError> {
    let job = state
        .shared
        .store
        .job_of(id, tenant)
        .await?
        .filter(|j| j.kind == "event")
        .ok_or_else(|| ApiError::NotFound(format!("no event {id}")))?;
    let request: EventJob =
        serde_json::from_str(&job.request).map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok((job, request))
}

/// `GET /v1/events/{id}`.
#[utoipa::path(get, path = "/v1/events/{id}", tag = "events",
    params(("id" = String, Path, description = "The event's id")),
    responses(
        (status = 200, description = "The event: each bridge's state, advice with its reasons, sections and the ten vehicles of smallest margin", body = EventOut),
        (status = 404, description = "No such event", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_event(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<EventOut>, ApiError> {
    let (job, request) = event_job(&state, &tenant, &id).await?;
    let stored = state
        .shared
        .store
        .runs_page(&id, -1, request.bridges.len() as i64)
        .await?;
    let mut outcomes: std::collections::HashMap<i64, BridgeOutcome> = stored
        .into_iter()
        .filter_map(|(i, s)| Some((i, serde_json::from_str(&s).ok()?)))
        .collect();
    // A bridge without an outcome yet: waiting, or never to be assessed.
    let pending = match job.state {
        JobState::Cancelled => "cancelled",
        JobState::Failed => "failed",
        _ => "queued",
    };
    let bridges = request
        .bridges
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let outcome = outcomes.remove(&(i as i64));
            let vehicles_total = outcome
                .as_ref()
                .map_or(0, |o| o.vehicles.len() + o.off_deck.len());
            EventBridgeOut {
                bridge: b.bridge.clone(),
                name: b.name.clone(),
                state: outcome
                    .as_ref()
                    .map_or_else(|| pending.to_owned(), |o| o.state.clone()),
                outcome: outcome.map(|mut o| {
                    o.vehicles.truncate(10);
                    o.sweeps.clear();
                    o
                }),
                vehicles_total,
                ranking: format!("/v1/events/{id}/bridges/{}", b.bridge),
            }
        })
        .collect();
    let delivered = job.state.is_final() && state.shared.store.event_recorded(&tenant, &id).await?;
    Ok(Json(EventOut {
        origin_time: request.origin_time,
        station: request.station,
        ground_motions: request.ground_motions,
        bridges,
        delivered,
        event: job_out(job),
    }))
}

/// `GET /v1/events/{id}/events`: the event job's state and progress (bridges assessed
/// of all) as Server-Sent Events, as for every job.
#[utoipa::path(get, path = "/v1/events/{id}/events", tag = "events",
    params(("id" = String, Path, description = "The event's id")),
    responses(
        (status = 200, description = "Server-Sent Events: `state` and `progress` events, each a JobOut as JSON (`runs_done` of `runs_total` bridges), from the job's state now to its end", content_type = "text/event-stream", body = String),
        (status = 404, description = "No such event", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn event_events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "event").await?;
    super::runs::job_events(&state, job).await
}

/// `POST /v1/events/{id}/cancel`: stops an event posted by mistake. Bridges not yet
/// assessed are not; a cancelled event gives no advice and is not delivered.
#[utoipa::path(post, path = "/v1/events/{id}/cancel", tag = "events",
    params(("id" = String, Path, description = "The event's id")),
    responses(
        (status = 202, description = "Cancellation asked; the event as it is now", body = JobOut),
        (status = 404, description = "No such event", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "The event has already ended", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn cancel_event(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "event").await?;
    cancel_job(&state, job).await
}

/// `GET /v1/events/{id}/bridges/{bridge}`: one bridge's whole outcome.
#[utoipa::path(get, path = "/v1/events/{id}/bridges/{bridge}", tag = "events",
    params(("id" = String, Path, description = "The event's id"), ("bridge" = String, Path, description = "The bridge's id")),
    responses(
        (status = 200, description = "The bridge's advice, reasons, sections and every vehicle ranked by margin", body = BridgeOutcome),
        (status = 404, description = "No such event or bridge in it, or not assessed yet", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_event_bridge(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, bridge)): Path<(String, String)>,
) -> Result<Json<BridgeOutcome>, ApiError> {
    let (_, request) = event_job(&state, &tenant, &id).await?;
    Ok(Json(bridge_outcome(&state, &id, &request, &bridge).await?))
}

/// The stored outcome of `bridge` in event `id`; 404 when it is not in the event or not
/// assessed yet.
async fn bridge_outcome(
    state: &ApiState,
    id: &str,
    request: &EventJob,
    bridge: &str,
) -> Result<BridgeOutcome, ApiError> {
    let index = request
        .bridges
        .iter()
        .position(|b| b.bridge == bridge)
        .ok_or_else(|| ApiError::NotFound(format!("bridge {bridge} is not in event {id}")))?;
    let stored = state
        .shared
        .store
        .runs_page(id, index as i64 - 1, 1)
        .await?;
    let (_, text) = stored
        .into_iter()
        .find(|(i, _)| *i == index as i64)
        .ok_or_else(|| ApiError::NotFound(format!("bridge {bridge} is not assessed yet")))?;
    serde_json::from_str(&text).map_err(|e| ApiError::Internal(e.to_string()))
}

/// `GET /v1/events/{id}/bridges/{bridge}/{plot}`: `risk-map`, and with the event's
/// `sweeps` `speed` and `origin`, as `.svg` or `.png`.
#[utoipa::path(get, path = "/v1/events/{id}/bridges/{bridge}/{plot}", tag = "events",
    params(("id" = String, Path, description = "The event's id"), ("bridge" = String, Path, description = "The bridge's id"),
           ("plot" = String, Path, description = "`risk-map.svg` or `risk-map.png` (bare `risk-map`: by `Accept`): every vehicle's margin to the lane limit at the chainage where it peaked, by class, the supports marked; `speed` and `origin` (an event posted with `sweeps`): the paper's Fig. 6 curves on this bridge under the event's record (docs/plots.md)", example = "risk-map.png")),
    responses(
        (status = 200, description = "The bridge's risk map in this event, titled with the bridge, the advice and the record; or its sweep's curves", content(
            (String = "image/svg+xml"),
            (super::forms::PngImage = "image/png"))),
        (status = 404, description = "No such event, bridge in it or plot, not assessed yet, or a sweep the event did not run", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn event_bridge_plot(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, bridge, plot)): Path<(String, String, String)>,
    headers: axum::http::HeaderMap,
) -> Result<Response, ApiError> {
    let (name, format) = super::studies::plot_format(&plot, &headers);
    let sweep_axis = match name.as_str() {
        "risk-map" => None,
        "speed" => Some(Axis::SpeedMS),
        "origin" => Some(Axis::OriginChainageM),
        _ => {
            return Err(ApiError::NotFound(format!(
                "no plot `{plot}` of an event's bridge: risk-map, speed or origin, as .svg or .png"
            )))
        }
    };
    let (_, request) = event_job(&state, &tenant, &id).await?;
    let outcome = bridge_outcome(&state, &id, &request, &bridge).await?;
    let level = outcome
        .level
        .as_deref()
        .map(|l| format!(", advice {l}"))
        .unwrap_or_default();
    let record = state
        .shared
        .store
        .ground_motion(&outcome.record.ground_motion)
        .await?
        .map_or_else(|| outcome.record.ground_motion.clone(), |g| g.0.name);
    if let Some(axis) = sweep_axis {
        let curves: Vec<Curve> = outcome
            .sweeps
            .into_iter()
            .filter(|c| c.axis == axis)
            .collect();
        if curves.is_empty() {
            let asked = match axis {
                Axis::SpeedMS => "fig6 or speed_sweep",
                _ => "fig6 or origin_sweep",
            };
            return Err(ApiError::NotFound(format!(
                "bridge {bridge} in event {id} has no {name} sweep: post the event with `sweeps`: {asked}"
            )));
        }
        let place = format!("{record} on {}{level}", outcome.name);
        let figure = crate::plot::displacement_curves(&curves, &[record], &place);
        return super::studies::plot_response(&figure, format);
    }
    let title = format!(
        "{}: margin to the lane limit of its {} vehicles{level} — {record}, {}",
        outcome.name,
        outcome.vehicles.len(),
        request.origin_time
    );
    let vehicles: Vec<crate::plot::charts::VehicleMargin> = outcome
        .vehicles
        .iter()
        .map(|v| crate::plot::charts::VehicleMargin {
            class: v.vehicle.clone(),
            chainage_at_peak_m: v.chainage_at_peak_m,
            margin_m: v.margin_m,
        })
        .collect();
    let sections: Vec<crate::operations::Section> =
        outcome.sections.iter().map(|s| s.section.clone()).collect();
    let figure = crate::plot::charts::event_risk_map(&title, &vehicles, &sections);
    super::studies::plot_response(&figure, format)
}

/// `GET /v1/policy`.
#[utoipa::path(get, path = "/v1/policy", tag = "events",
    responses((status = 200, description = "Your closure policy, or the documented default (docs/operations.md)", body = PolicyOut)))]
pub async fn get_policy(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
) -> Result<Json<PolicyOut>, ApiError> {
    Ok(Json(tenant_policy(&state, &tenant).await?))
}

/// `PUT /v1/policy`: your closure policy (events posted from now on use it).
#[utoipa::path(put, path = "/v1/policy", tag = "events",
    request_body = PolicySpec,
    responses(
        (status = 200, description = "Checked and in force", body = PolicyOut),
        (status = 400, description = "A level or rule is wrong: an unknown measure or level, a threshold that is not a number (the problem names the rule)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn put_policy(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    body: Result<Json<PolicySpec>, axum::extract::rejection::JsonRejection>,
) -> Result<Json<PolicyOut>, ApiError> {
    let Json(spec) = body.map_err(json_error)?;
    let policy = Policy::new(spec).map_err(ApiError::BadRequest)?;
    let text =
        serde_json::to_string(&policy.spec).map_err(|e| ApiError::Internal(e.to_string()))?;
    let at = state.shared.store.put_policy(&tenant, &text).await?;
    Ok(Json(PolicyOut {
        origin: "tenant".into(),
        updated_at: Some(at),
        policy: policy.spec,
    }))
}

/// `DELETE /v1/policy`: back to the default.
#[utoipa::path(delete, path = "/v1/policy", tag = "events",
    responses((status = 200, description = "The default is in force", body = PolicyOut)))]
pub async fn delete_policy(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
) -> Result<Json<PolicyOut>, ApiError> {
    state.shared.store.delete_policy(&tenant).await?;
    Ok(Json(tenant_policy(&state, &tenant).await?))
}
