//! Modal bridge models as resources: `POST /v1/bridge-models` stores a bridge's modes (and
//! its deck node table as a bridge), or builds a viaduct from its spec
//! ([`crate::viaduct`]); `POST /v1/bridge-models/{id}/responses` queues a job that
//! computes the deck's response to a stored ground motion by modal superposition
//! ([`crate::modal`]) and stores it as a bridge response, exactly like an uploaded one.
//! No FE program involved.

use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, Request, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::json;
use sqlx::Row;

use super::auth::Tenant;
use super::error::ApiError;
use super::state::{json_error, ApiState};
use super::uploads::{off_thread, require_owned, uploads};
use crate::input::assemble::{absolute_deck, record_fit, RecordMismatch};
use crate::modal::{Integrator, ModalModel, ModalOptions};
use crate::service::store::{now_rfc3339, InputTable, JobState, NewJob, Store};

/// A stored modal bridge model.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct BridgeModelInfo {
    /// Its id.
    pub id: String,
    /// Its name.
    pub name: String,
    /// When it was stored.
    pub created_at: String,
    /// The bridge holding its deck node table (its responses are linked to it).
    pub bridge_id: String,
    /// Number of modes.
    pub modes: i64,
    /// Number of deck nodes.
    pub nodes: i64,
    /// Mass of the whole structure [kg], when the model gives it.
    pub total_mass_kg: Option<f64>,
    /// Effective mass of all the modes as a share of the mass free to move (or of the
    /// total), X, Y, Z (when known).
    pub effective_mass_share: Option<[f64; 3]>,
}

/// Query of `POST /v1/bridge-models`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct NewBridgeModelQuery {
    /// A name (default: `bridge model`).
    name: Option<String>,
    /// With an OpenSees `modalProperties` report as the `modes` part: every mode's damping
    /// ratio (the report holds none).
    damping_ratio: Option<f64>,
    /// With a `modalProperties` report: the FE model's Rayleigh coefficients `a0,a1`
    /// (C = a0 M + a1 K) instead of `damping_ratio`.
    rayleigh: Option<String>,
}

/// `POST /v1/bridge-models/{id}/responses`.
#[derive(Debug, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"ground_motion": "6c1f0f9e-1d8c-4a57-9b0a-2f4f7c3c9d11", "integrator": "exact"}))]
pub struct ResponseRequest {
    /// The stored ground motion (its deck-axis components) to shake the bridge with.
    pub ground_motion: String,
    /// A name for the response (default: the model's name and the record's).
    #[serde(default)]
    pub name: Option<String>,
    /// Use the first this many modes (default: all).
    #[serde(default)]
    pub modes: Option<usize>,
    /// Output time step [s] (default: the record's).
    #[serde(default)]
    pub dt_s: Option<f64>,
    /// Length [s] (default: the record's, and up to 5 s after its horizontal PGA where it ends sooner, so that the default window is whole; after the record the bridge vibrates freely).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// `exact` (default) or `newmark_average` (as OpenSees steps).
    #[serde(default)]
    pub integrator: Integrator,
}

/// The most values a computed response may hold (steps x nodes x 3): the size of a large
/// upload, computed in well under the request deadline.
const MAX_VALUES: usize = 30_000_000;

impl Store {
    async fn put_bridge_model(
        &self,
        tenant: &str,
        name: &str,
        bridge_id: &str,
        model: &ModalModel,
    ) -> Result<BridgeModelInfo, sqlx::Error> {
        let id = uuid::Uuid::new_v4().to_string();
        self.insert_bridge_model(id, tenant, name, bridge_id, model)
            .await
    }

    /// As `put_bridge_model`, under a given id.
    pub(crate) async fn insert_bridge_model(
        &self,
        id: String,
        tenant: &str,
        name: &str,
        bridge_id: &str,
        model: &ModalModel,
    ) -> Result<BridgeModelInfo, sqlx::Error> {
        let text = serde_json::to_vec(model).map_err(|e| sqlx::Error::Encode(e.into()))?;
        let packed =
            zstd::encode_all(text.as_slice(), 3).map_err(|e| sqlx::Error::Encode(e.into()))?;
        let info = BridgeModelInfo {
            id,
            name: name.to_owned(),
            created_at: now_rfc3339(),
            bridge_id: bridge_id.to_owned(),
            modes: model.modes.len() as i64,
            nodes: model.nodes.len() as i64,
            total_mass_kg: model.total_mass_kg,
            effective_mass_share: model.effective_mass_share(None),
        };
        sqlx::query(
            "INSERT INTO bridge_models (id, tenant, name, created_at, bridge_id, modes, nodes, total_mass_kg, model)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
        )
        .bind(&info.id)
        .bind(tenant)
        .bind(name)
        .bind(&info.created_at)
        .bind(bridge_id)
        .bind(info.modes)
        .bind(info.nodes)
        .bind(info.total_mass_kg)
        .bind(packed)
        .execute(self.pool())
        .await?;
        Ok(info)
    }

    /// A page of the tenant's bridge models, oldest first, after the model `after`.
    async fn list_bridge_models(
        &self,
        tenant: &str,
        after: Option<&str>,
        limit: i64,
    ) -> Result<Vec<BridgeModelInfo>, sqlx::Error> {
        let rows = sqlx::query(&super::paging::page_sql("bridge_models", "*"))
            .bind(after)
            .bind(limit)
            .bind(tenant)
            .fetch_all(self.pool())
            .await?;
        rows.iter()
            .map(|row| Ok(model_info(row, &unpack(row)?)))
            .collect()
    }

    /// Deletes one of the tenant's bridge models (its bridge and the responses computed
    /// from it stay) unless a queued or running deck-response job will use it: `Ok(None)`
    /// when there was none, `Ok(Some(jobs))` naming those jobs, `Ok(Some([]))` when deleted.
    async fn delete_bridge_model(
        &self,
        tenant: &str,
        id: &str,
    ) -> Result<Option<Vec<String>>, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        // The first statement writes (a no-op update that also says whether the row is
        // there), so that SQLite takes the write lock at once: a transaction that read
        // first could not upgrade to a write after another writer (SQLITE_BUSY).
        let exists =
            sqlx::query("UPDATE bridge_models SET name = name WHERE tenant = $1 AND id = $2")
                .bind(tenant)
                .bind(id)
                .execute(&mut *tx)
                .await?
                .rows_affected();
        if exists == 0 {
            return Ok(None);
        }
        let pending: Vec<(String, String)> = sqlx::query_as(
            "SELECT id, request FROM jobs
             WHERE tenant = $1 AND kind = 'deck_response' AND state IN ('queued', 'running')",
        )
        .bind(tenant)
        .fetch_all(&mut *tx)
        .await?;
        let mut users: Vec<String> = pending
            .into_iter()
            .filter(|(_, request)| {
                serde_json::from_str::<ResponseJob>(request).is_ok_and(|j| j.bridge_model == id)
            })
            .map(|(job, _)| job)
            .collect();
        let in_service: Vec<String> = sqlx::query_scalar(
            "SELECT 'bridge ' || bridge_id || ' in service' FROM bridge_service
             WHERE bridge_model_id = $1 AND in_service = 1 ORDER BY 1 LIMIT 10",
        )
        .bind(id)
        .fetch_all(&mut *tx)
        .await?;
        users.extend(in_service);
        if !users.is_empty() {
            return Ok(Some(users));
        }
        sqlx::query("DELETE FROM bridge_service WHERE bridge_model_id = $1 AND in_service = 0")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM bridge_models WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(Some(Vec::new()))
    }

    pub(crate) async fn bridge_model(
        &self,
        tenant: &str,
        id: &str,
    ) -> Result<Option<(BridgeModelInfo, ModalModel)>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM bridge_models WHERE tenant = $1 AND id = $2")
            .bind(tenant)
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        let Some(row) = row else { return Ok(None) };
        let model = unpack(&row)?;
        let info = model_info(&row, &model);
        Ok(Some((info, model)))
    }
}

/// `POST /v1/bridge-models`: the model as a JSON body.
#[utoipa::path(post, path = "/v1/bridge-models", tag = "bridges",
    params(NewBridgeModelQuery),
    request_body(content = BridgeModelRequest, content_type = "application/json",
        description = "A modal model `{\"nodes\": [{\"id\", \"chainage_m\"}], \"modes\": [{\"period_s\", \"damping_ratio\", \"participation\": [x, y, z], \"shape\": [[...], [...], [...]]}], \"total_mass_kg\"}`, or `{\"viaduct\": SPEC}`: a continuous girder viaduct for the built-in FE model to build (docs/inputs.md). The tables (CSV, OpenSees reports): `POST /v1/bridge-models/files`"),
    responses(
        (status = 201, description = "Stored with a bridge holding its node table; `Location` names it; `warnings` say whether the modes miss a significant share of the effective mass; for a viaduct, `viaduct` reports the eigen-solution (nodes, DOF, modes kept, first frequencies, moving mass and effective-mass share per direction)", body = BridgeModelCreated),
        (status = 400, description = "The model cannot be read, or a value is out of range (the problem names the line, mode or node)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than the upload limit", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "Too many uploads at once; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_bridge_model(
    state: State<ApiState>,
    tenant: Tenant,
    query: Result<Query<NewBridgeModelQuery>, QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    store_bridge_model(state, tenant, query, request).await
}

/// `POST /v1/bridge-models/files`: the model as multipart tables.
#[utoipa::path(post, path = "/v1/bridge-models/files", tag = "bridges",
    params(NewBridgeModelQuery),
    request_body(content = super::forms::BridgeModelFiles, content_type = "multipart/form-data",
        description = "Parts `modes` (the modes table, CSV, or an OpenSees `modalProperties -file` report with `damping_ratio=` or `rayleigh=a0,a1`), `shapes` (the mode-shape table, CSV; or one part per mode, each an OpenSees `recorder Node ... -dof 1 2 3 \"eigen N\"` file over the node table's nodes in its order, named by its mode number like `mode3.out`) and `nodes` (the deck node table); or one `model` part holding the JSON model"),
    responses(
        (status = 201, description = "Stored; as `POST /v1/bridge-models`", body = BridgeModelCreated),
        (status = 400, description = "A table cannot be read, or a value is out of range (the problem names the file, line, mode or node)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than the upload limit", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "Too many uploads at once; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_bridge_model_files(
    state: State<ApiState>,
    tenant: Tenant,
    query: Result<Query<NewBridgeModelQuery>, QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    store_bridge_model(state, tenant, query, request).await
}

/// Reads a model (JSON body, or multipart parts), checks it and stores it with a bridge.
async fn store_bridge_model(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    query: Result<Query<NewBridgeModelQuery>, QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    let files = uploads(request, "model.json").await?;
    let Query(query) = query.map_err(super::state::query_error)?;
    let name = query.name.unwrap_or_else(|| "bridge model".to_owned());
    super::state::check_text("name", &name, 200)?;
    let damping =
        crate::input::modal_report::damping_from(query.damping_ratio, query.rayleigh.as_deref())
            .map_err(ApiError::BadRequest)?;
    let (model, viaduct) = off_thread(move || {
        // Every part named `field`, as (file name, text).
        let parts = |field: &str| -> Result<Vec<(&str, &str)>, String> {
            files
                .iter()
                .filter(|u| u.field == field)
                .map(|u| {
                    std::str::from_utf8(&u.bytes)
                        .map(|t| (u.name.as_str(), t))
                        .map_err(|e| format!("{}: not UTF-8 text: {e}", u.name))
                })
                .collect()
        };
        let text = |field: &str| parts(field).map(|p| p.first().copied());
        if let Some((file, json)) = text("model")?.or(text("file")?) {
            return model_from_json(json, file);
        }
        // One `shapes` part (the table) or one per mode (OpenSees `eigen N` recorders).
        let shape_parts = parts("shapes")?;
        let (Some(modes), Some(nodes)) = (text("modes")?, text("nodes")?) else {
            return Err("give the model as JSON (the body, or a `model` part), or the parts `modes`, `shapes` and `nodes` (CSV)".to_owned());
        };
        if shape_parts.is_empty() {
            return Err("no `shapes` part: give the mode-shape table, or one OpenSees `eigen N` recorder file per mode, as `shapes` parts".to_owned());
        }
        let shapes = crate::input::modal::ShapeSource::of_files(&shape_parts).map_err(|e| e.to_string())?;
        let table = crate::input::bridge::read_node_table(nodes.1, nodes.0).map_err(|e| e.to_string())?;
        if crate::input::modal_report::is_modal_report(modes.1) {
            let damping = damping.ok_or_else(|| {
                format!("{}: a modalProperties report holds no damping: give damping_ratio= or rayleigh=a0,a1", modes.0)
            })?;
            return crate::input::modal_report::read_modal_report_from(modes.1, modes.0, shapes, table, damping)
                .map(|model| (model, None))
                .map_err(|e| e.to_string());
        }
        crate::input::modal::read_modal_csv_from(modes.1, modes.0, shapes, table)
            .map(|model| (model, None))
            .map_err(|e| e.to_string())
    })
    .await?;
    let table = crate::input::bridge::write_node_table(&model.nodes);
    let bridge = state
        .shared
        .store
        .put_bridge(
            &tenant,
            &name,
            (&format!("{name}.nodes"), &table),
            &model.nodes,
        )
        .await?;
    let info = state
        .shared
        .store
        .put_bridge_model(&tenant, &name, &bridge.id, &model)
        .await?;
    let warnings = model.warnings(None, [true; 3]);
    let location = format!("/v1/bridge-models/{}", info.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(BridgeModelCreated {
            bridge_model: info,
            warnings,
            viaduct,
        }),
    )
        .into_response())
}

/// A modal bridge model as `POST /v1/bridge-models` takes it: a viaduct for the built-in
/// FE model to build, or the modes of your FE model.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum BridgeModelRequest {
    /// `{"viaduct": SPEC}`: the built-in FE model builds and solves it.
    Viaduct(ViaductRequest),
    /// The modes of an FE model.
    Modal(ModalModel),
}

/// A viaduct to build.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ViaductRequest {
    /// The viaduct (docs/inputs.md).
    pub viaduct: crate::viaduct::ViaductSpec,
}

/// A stored bridge model, as its upload answers.
#[derive(Serialize, utoipa::ToSchema)]
pub struct BridgeModelCreated {
    /// The listing.
    pub bridge_model: BridgeModelInfo,
    /// Whether the modes miss a significant share of the effective mass.
    pub warnings: Vec<String>,
    /// For a viaduct: the eigen-solution's report.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viaduct: Option<crate::viaduct::ViaductReport>,
}

/// A stored bridge model with its modes.
#[derive(Serialize, utoipa::ToSchema)]
pub struct BridgeModelOut {
    /// The listing.
    pub bridge_model: BridgeModelInfo,
    /// Its modes, as stored.
    pub modes: Vec<ModeSummary>,
}

/// One mode of a stored model.
#[derive(Serialize, utoipa::ToSchema)]
pub struct ModeSummary {
    /// Natural period [s].
    pub period_s: f64,
    /// Damping ratio [-].
    pub damping_ratio: f64,
}

/// The stored model of a row.
fn unpack(row: &sqlx::any::AnyRow) -> Result<ModalModel, sqlx::Error> {
    let packed: Vec<u8> = row.get("model");
    let text = zstd::decode_all(packed.as_slice()).map_err(|e| sqlx::Error::Decode(e.into()))?;
    serde_json::from_slice(&text).map_err(|e| sqlx::Error::Decode(e.into()))
}

/// The listing of a row and its model.
fn model_info(row: &sqlx::any::AnyRow, model: &ModalModel) -> BridgeModelInfo {
    BridgeModelInfo {
        id: row.get("id"),
        name: row.get("name"),
        created_at: row.get("created_at"),
        bridge_id: row.get("bridge_id"),
        modes: row.get("modes"),
        nodes: row.get("nodes"),
        total_mass_kg: row.get("total_mass_kg"),
        effective_mass_share: model.effective_mass_share(None),
    }
}

/// A page of bridge models.
#[derive(Serialize, utoipa::ToSchema)]
pub struct BridgeModelPage {
    /// The bridge models, oldest first.
    pub items: Vec<BridgeModelInfo>,
    /// The cursor of the next page (`after=`); null on the last.
    pub next_after: Option<String>,
}

/// `GET /v1/bridge-models`: a page, oldest first.
#[utoipa::path(get, path = "/v1/bridge-models", tag = "bridges",
    params(super::paging::PageQuery),
    responses(
        (status = 200, description = "A page of your bridge models, oldest first; `next_after` is the cursor of the next page (null on the last)", body = BridgeModelPage),
    ))]
pub async fn list_bridge_models(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    query: Result<Query<super::paging::PageQuery>, QueryRejection>,
) -> Result<Json<BridgeModelPage>, ApiError> {
    let Query(q) = query.map_err(super::state::query_error)?;
    let limit = q.limit()?;
    let items = state
        .shared
        .store
        .list_bridge_models(&tenant, q.after.as_deref(), limit)
        .await?;
    let next_after = super::paging::next_after(&items, limit, |i| i.id.clone());
    Ok(Json(BridgeModelPage { items, next_after }))
}

/// `DELETE /v1/bridge-models/{id}`.
#[utoipa::path(delete, path = "/v1/bridge-models/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The bridge model's id")),
    responses(
        (status = 204, description = "Deleted; its bridge (node table) and the responses computed from it stay"),
        (status = 404, description = "No such bridge model", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "A queued or running deck-response job, or a bridge in service, uses it (the problem names them)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_bridge_model(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    match state.shared.store.delete_bridge_model(&tenant, &id).await? {
        None => Err(ApiError::NotFound(format!("no bridge model {id}"))),
        Some(jobs) if !jobs.is_empty() => Err(ApiError::Conflict(format!(
            "bridge model {id} is used by {}: cancel the deck-response jobs or wait for them to end, take the bridges out of service (DELETE /v1/bridges/{{id}}/service)",
            jobs.join(", ")
        ))),
        Some(_) => Ok(StatusCode::NO_CONTENT.into_response()),
    }
}

/// `GET /v1/bridge-models/{id}`.
#[utoipa::path(get, path = "/v1/bridge-models/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The bridge model's id")),
    responses(
        (status = 200, description = "The model's listing and the periods and damping ratios of its modes", body = BridgeModelOut),
        (status = 404, description = "No such bridge model", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_bridge_model(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<BridgeModelOut>, ApiError> {
    let (info, model) = state
        .shared
        .store
        .bridge_model(&tenant, &id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no bridge model {id}")))?;
    let modes = model
        .modes
        .iter()
        .map(|m| ModeSummary {
            period_s: m.period_s,
            damping_ratio: m.damping_ratio,
        })
        .collect();
    Ok(Json(BridgeModelOut {
        bridge_model: info,
        modes,
    }))
}

/// `POST /v1/bridge-models/{id}/responses`: the deck's response to a stored ground motion,
/// computed as a job.
#[utoipa::path(post, path = "/v1/bridge-models/{id}/responses", tag = "bridges",
    params(("id" = String, Path, description = "The bridge model's id"),
        ("Idempotency-Key" = Option<String>, Header, description = "A key of yours: a retried POST with the same key returns the first job (200)")),
    request_body = ResponseRequest,
    responses(
        (status = 202, description = "Accepted as a job (`kind`: `deck_response`); `Location` names it (`/v1/response-jobs/{job}`). A worker computes the response by modal superposition (well under a second for 400 modes at 91 nodes) and stores it as a bridge response of the model's bridge under that ground motion, as an upload would be, with the job's id", body = super::state::JobOut),
        (status = 200, description = "A job with this Idempotency-Key exists: that job", body = super::state::JobOut),
        (status = 400, description = "No such ground motion, or an option out of range (named)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such bridge model", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue is full; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn compute_response(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
    headers: axum::http::HeaderMap,
    body: Result<Json<ResponseRequest>, axum::extract::rejection::JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(request) = body.map_err(json_error)?;
    if let Some(name) = &request.name {
        super::state::check_text("name", name, 200)?;
    }
    let (_, model) = state
        .shared
        .store
        .bridge_model(&tenant, &id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no bridge model {id}")))?;
    require_owned(
        &state,
        InputTable::GroundMotions,
        &request.ground_motion,
        &tenant,
    )
    .await
    .map_err(|e| match e {
        ApiError::NotFound(_) => ApiError::BadRequest(format!(
            "ground_motion: no ground motion {}",
            request.ground_motion
        )),
        other => other,
    })?;
    let ground = state
        .shared
        .store
        .ground_motion(&request.ground_motion)
        .await?
        .ok_or_else(|| {
            ApiError::BadRequest(format!(
                "ground_motion: no ground motion {}",
                request.ground_motion
            ))
        })?;
    for (field, value, range) in [
        ("dt_s", request.dt_s, crate::bounds::RECORD_DT_S),
        (
            "duration_s",
            request.duration_s,
            crate::bounds::RUN_DURATION_S,
        ),
    ] {
        if let Some(v) = value {
            range
                .check(field, v)
                .map_err(|e| ApiError::BadRequest(e.to_string()))?;
        }
    }
    if let Some(n) = request.modes {
        if n == 0 || n > model.modes.len() {
            return Err(ApiError::BadRequest(format!(
                "modes: {n}: give 1 to {} (the model's modes)",
                model.modes.len()
            )));
        }
    }
    let dt = request.dt_s.unwrap_or(ground.0.dt_s);
    if let Some(d) = request.duration_s {
        // A response is at least two output steps: one to interpolate between.
        if d < dt {
            return Err(ApiError::BadRequest(format!(
                "duration_s = {}: give at least one output step, dt_s = {} s",
                crate::bounds::Number(d),
                crate::bounds::Number(dt)
            )));
        }
    }
    // The default goes on up to 5 s past the record (to the default window's end), so
    // bound the size by that.
    let duration = request.duration_s.unwrap_or(ground.0.duration_s + 5.0);
    let values = (duration / dt).max(0.0) * model.nodes.len() as f64 * 3.0;
    if !values.is_finite() || values > MAX_VALUES as f64 {
        return Err(ApiError::BadRequest(format!(
            "duration_s / dt_s x {} nodes x 3 directions is more than {MAX_VALUES} values: shorten the response or coarsen dt_s",
            model.nodes.len()
        )));
    }
    let modes = request.modes.unwrap_or(model.modes.len());
    if (duration / dt).max(0.0) * modes as f64 > crate::modal::MAX_MODAL_VALUES as f64 {
        return Err(ApiError::BadRequest(format!(
            "modes: duration_s / dt_s x {modes} modes is more than {} modal values: use fewer modes, a shorter response or a coarser dt_s",
            crate::modal::MAX_MODAL_VALUES
        )));
    }
    let job = ResponseJob {
        tenant: tenant.clone(),
        bridge_model: id,
        request,
    };
    let text = serde_json::to_string(&job).map_err(|e| ApiError::Internal(e.to_string()))?;
    let inputs = [(job.request.ground_motion.as_str(), None)];
    let new = NewJob {
        kind: "deck_response",
        request: &text,
        runs: 1,
        inputs: &inputs,
    };
    super::state::enqueue(&state, &headers, new, &tenant).await
}

/// A deck-response job as stored: whose, which model, what was asked.
#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct ResponseJob {
    pub(crate) tenant: String,
    pub(crate) bridge_model: String,
    pub(crate) request: ResponseRequest,
}

/// `GET /v1/response-jobs/{id}`: a deck-response job, with the response once computed.
#[utoipa::path(get, path = "/v1/response-jobs/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 200, description = "The job (state, attempts, error), as every job endpoint answers it; once succeeded, `notes` (modes used, their effective mass, warnings) and `links.bridge_response`, the computed response (its id is the job's)", body = super::state::JobOut),
        (status = 404, description = "No such deck-response job (or another tenant's)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_response_job(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<super::state::JobOut>, ApiError> {
    let job = response_job(&state, &id, &tenant).await?;
    if job.state != JobState::Succeeded {
        return Ok(Json(super::state::job_out(job)));
    }
    let run = state.shared.store.runs(&id).await?;
    let summary: serde_json::Value = run
        .first()
        .and_then(|s| serde_json::from_str(s).ok())
        .unwrap_or_default();
    let mut out = super::state::job_out(job);
    out.notes = Some(serde_json::from_value(summary["notes"].clone()).unwrap_or_default());
    Ok(Json(out))
}

/// `POST /v1/response-jobs/{id}/cancel`: stops a deck-response job.
#[utoipa::path(post, path = "/v1/response-jobs/{id}/cancel", tag = "bridges",
    params(("id" = String, Path, description = "The job's id")),
    responses(
        (status = 202, description = "Cancellation asked; the job as it is now. A queued job is cancelled at once; a running one when its computation ends (a few seconds at most), and its response is not stored", body = super::state::JobOut),
        (status = 404, description = "No such deck-response job (or another tenant's)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has already ended", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn cancel_response_job(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = response_job(&state, &id, &tenant).await?;
    super::state::cancel_job(&state, job).await
}

async fn response_job(
    state: &ApiState,
    id: &str,
    tenant: &str,
) -> Result<crate::service::store::Job, ApiError> {
    state
        .shared
        .store
        .job_of(id, tenant)
        .await?
        .filter(|j| j.kind == "deck_response")
        .ok_or_else(|| ApiError::NotFound(format!("no deck-response job {id}")))
}

/// A modal model from JSON, or `{"viaduct": SPEC}`: a viaduct the built-in FE model
/// builds (with the report of its eigen-solution).
fn model_from_json(
    json: &str,
    file: &str,
) -> Result<(ModalModel, Option<crate::viaduct::ViaductReport>), String> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Build {
        viaduct: crate::viaduct::ViaductSpec,
    }
    let is_viaduct =
        serde_json::from_str::<serde_json::Value>(json).is_ok_and(|v| v.get("viaduct").is_some());
    if !is_viaduct {
        return crate::input::modal::read_modal_json(json, file)
            .map(|model| (model, None))
            .map_err(|e| e.to_string());
    }
    let spec = serde_json::from_str::<Build>(json)
        .map_err(|e| format!("{file}, line {}: column {}: {e}", e.line(), e.column()))?
        .viaduct;
    let built = crate::viaduct::build(&spec).map_err(|e| format!("viaduct.{e}"))?;
    Ok((built.model, Some(built.report)))
}

/// A computed deck response as the store keeps an uploaded one, with its source: the
/// model, nodes, notes (the modal computation's first) and options.
pub(crate) fn stored_response(
    recording: &crate::input::bridge::DeckRecording,
    ground: &crate::sim::GroundMotion,
    bridge_model_id: &str,
    file: &str,
    options: &ModalOptions,
) -> Result<(crate::input::assemble::AbsoluteDeck, serde_json::Value), String> {
    let (deck, mut notes) = absolute_deck(recording, ground, file).map_err(|e| e.to_string())?;
    deck.deck_response(file).map_err(|e| e.to_string())?;
    // Computed under this very record: a response shorter than it is one whose
    // `duration_s` the client chose, so it is accepted and noted.
    let (fit, note) =
        record_fit(&deck, ground, RecordMismatch::Accept, file).map_err(|e| e.to_string())?;
    notes.extend(note);
    let nodes: Vec<_> = recording
        .nodes
        .iter()
        .map(|n| json!({"id": n.id, "chainage_m": n.chainage_m}))
        .collect();
    let source = json!({"bridge_model": bridge_model_id, "nodes": nodes, "chainage_m": deck.chainage_m,
                        "notes": notes, "record": fit,
                        "options": {"modes": options.modes, "dt_s": recording.dt_s, "integrator": options.integrator}});
    Ok((deck, source))
}
