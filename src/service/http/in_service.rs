//! Bridges in service: what assessing a bridge needs without an FE run (its modal model,
//! its named supports and so its sections, its station), its current traffic, and the
//! advice in force on it.

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::auth::Tenant;
use super::error::ApiError;
use super::state::{json_error, ApiState};
use crate::input::bridge::nodes::{read_node_table, read_supports};
use crate::input::bridge::DeckNode;
use crate::operations::{sections, Section, Support};
use crate::service::jobs::kinds::event::{BridgeOutcome, StoredTraffic};
use crate::service::store::now_rfc3339;
use crate::service::store::operations::ServiceInfo;
use crate::study::{ExplicitRun, VehicleSpec};

/// Most vehicles in one traffic snapshot.
pub const MAX_TRAFFIC: usize = 10_000;

/// `PUT /v1/bridges/{id}/service`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"bridge_model": "example-viaduct-modes", "station": "KOB001", "lane_width_m": 3.5}))]
pub struct ServiceRequest {
    /// The modal model its deck responses are computed from (one made on this bridge's
    /// node table).
    pub bridge_model: String,
    /// Its named supports by increasing chainage (default: the node table's `support`
    /// column; none there: the whole deck is one section).
    #[serde(default)]
    pub supports: Option<Vec<Support>>,
    /// The station whose records apply to it (an event's record from another station is
    /// used only when none is from this one).
    #[serde(default)]
    #[schema(max_length = 100)]
    pub station: Option<String>,
    /// Lane width for the lane limit [m] (default 3.5).
    #[serde(default)]
    pub lane_width_m: Option<f64>,
}

/// A bridge in service with its sections and traffic.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ServiceOut {
    /// How it is in service.
    pub service: ServiceInfo,
    /// Its sections.
    pub sections: Vec<Section>,
    /// The traffic snapshot in force.
    pub traffic: Option<TrafficOut>,
}

/// The bridges in service.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ServicePage {
    /// Every bridge in service, in id order.
    pub items: Vec<ServiceInfo>,
}

/// `PUT /v1/bridges/{id}/traffic`: the vehicles on the bridge now.
#[derive(Debug, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"vehicles": [
    {"label": "truck 12-34", "vehicle": "truck", "chainage_m": 420.0, "speed_m_s": 22.0, "lane_offset_m": 1.75, "travel": "increasing_chainage"},
    {"label": "bus 7", "vehicle": "bus", "chainage_m": 910.0, "speed_m_s": 18.0, "lane_offset_m": -1.75, "travel": "decreasing_chainage"}]}))]
pub struct TrafficRequest {
    /// Each vehicle: `label` (yours, unique, echoed everywhere), `vehicle` (car, bus,
    /// truck or one of your vehicles), `chainage_m` (on the deck), `speed_m_s`,
    /// `lane_offset_m`, `travel`.
    pub vehicles: Vec<ExplicitRun>,
}

/// A traffic snapshot as answered.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct TrafficOut {
    /// Its id.
    pub snapshot: String,
    /// When it was received (the time it is in force from).
    pub taken_at: String,
    /// How many vehicles.
    pub count: i64,
    /// The vehicles as given.
    pub vehicles: Vec<ExplicitRun>,
}

/// The advice in force on a bridge.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct StatusOut {
    /// The bridge.
    pub bridge: String,
    /// Whether it is in service.
    pub in_service: bool,
    /// The advice level in force (null: no event has assessed it).
    pub level: Option<String>,
    /// The event whose advice it is (the assessed event of the latest origin time).
    pub event: Option<String>,
    /// That event's origin time.
    pub origin_time: Option<String>,
    /// That event's assessment of the bridge.
    pub advice: Option<BridgeOutcome>,
}

async fn bridge_nodes(
    state: &ApiState,
    tenant: &str,
    id: &str,
) -> Result<(Vec<DeckNode>, String), ApiError> {
    let (_, file, table) = state
        .shared
        .store
        .bridge(tenant, id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no bridge {id}")))?;
    let nodes = read_node_table(&table, &file).map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok((nodes, table))
}

/// The named supports of bridge `id` for plots: those it is in service with, else its
/// node table's `support` column; none when it is gone or names none.
pub(crate) async fn bridge_supports(
    state: &ApiState,
    tenant: &str,
    id: &str,
) -> Result<Vec<Support>, ApiError> {
    if let Some(service) = state.shared.store.service(tenant, id).await? {
        return Ok(service.supports);
    }
    let Ok((nodes, table)) = bridge_nodes(state, tenant, id).await else {
        return Ok(Vec::new());
    };
    Ok(read_supports(&table, &nodes)
        .unwrap_or_default()
        .into_iter()
        .map(|(name, chainage_m)| Support { name, chainage_m })
        .collect())
}

fn deck_extent(nodes: &[DeckNode]) -> (f64, f64) {
    (
        nodes.first().map_or(0.0, |n| n.chainage_m),
        nodes.last().map_or(0.0, |n| n.chainage_m),
    )
}

/// Checks a service set-up against the bridge: the model is the tenant's and made on
/// this bridge's node table, the supports lie on the deck. Returns it with its sections.
pub(crate) async fn check_service(
    state: &ApiState,
    tenant: &str,
    bridge: &str,
    request: ServiceRequest,
) -> Result<(ServiceInfo, Vec<Section>), ApiError> {
    let (nodes, table) = bridge_nodes(state, tenant, bridge).await?;
    let (info, _) = state
        .shared
        .store
        .bridge_model(tenant, &request.bridge_model)
        .await?
        .ok_or_else(|| {
            ApiError::BadRequest(format!(
                "bridge_model: no bridge model {} (GET /v1/bridge-models)",
                request.bridge_model
            ))
        })?;
    if info.bridge_id != bridge {
        return Err(ApiError::BadRequest(format!(
            "bridge_model: {} is a model of bridge {}, not of {bridge}",
            request.bridge_model, info.bridge_id
        )));
    }
    let lane_width_m = request
        .lane_width_m
        .unwrap_or(crate::study::spec::DEFAULT_LANE_WIDTH_M);
    crate::bounds::LANE_WIDTH_M
        .check("lane_width_m", lane_width_m)
        .map_err(|e| ApiError::BadRequest(e.to_string()))?;
    if let Some(s) = &request.station {
        if s.trim().is_empty() || s.chars().count() > 100 || s.chars().any(char::is_control) {
            return Err(ApiError::BadRequest(
                "station: give a station code of 1 to 100 printable characters".into(),
            ));
        }
    }
    let supports = match request.supports {
        Some(s) => s,
        None => read_supports(&table, &nodes)
            .unwrap_or_default()
            .into_iter()
            .map(|(name, chainage_m)| Support { name, chainage_m })
            .collect(),
    };
    let (start, end) = deck_extent(&nodes);
    let sections = sections(&supports, start, end).map_err(ApiError::BadRequest)?;
    Ok((
        ServiceInfo {
            bridge: bridge.to_owned(),
            bridge_model: request.bridge_model,
            supports,
            station: request.station,
            lane_width_m,
            in_service: true,
            updated_at: now_rfc3339(),
        },
        sections,
    ))
}

async fn service_out(
    state: &ApiState,
    tenant: &str,
    service: ServiceInfo,
) -> Result<ServiceOut, ApiError> {
    let (nodes, _) = bridge_nodes(state, tenant, &service.bridge).await?;
    let (start, end) = deck_extent(&nodes);
    let sections = sections(&service.supports, start, end).unwrap_or_default();
    let traffic = state
        .shared
        .store
        .latest_traffic(&service.bridge)
        .await?
        .map(traffic_out);
    Ok(ServiceOut {
        service,
        sections,
        traffic,
    })
}

fn traffic_out(row: crate::service::store::operations::TrafficRow) -> TrafficOut {
    let stored: Option<StoredTraffic> = serde_json::from_str(&row.snapshot).ok();
    TrafficOut {
        snapshot: row.id,
        taken_at: row.taken_at,
        count: row.vehicles,
        vehicles: stored.map(|s| s.vehicles).unwrap_or_default(),
    }
}

/// `PUT /v1/bridges/{id}/service`: puts the bridge in service (or changes its set-up).
#[utoipa::path(put, path = "/v1/bridges/{id}/service", tag = "service",
    params(("id" = String, Path, description = "The bridge's id")),
    request_body = ServiceRequest,
    responses(
        (status = 200, description = "In service: assessed by every event from now on; with its sections and the traffic in force", body = ServiceOut),
        (status = 400, description = "The model is missing or of another bridge, a support is off the deck or out of order (the problem names it)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such bridge", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn put_service(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
    body: Result<Json<ServiceRequest>, axum::extract::rejection::JsonRejection>,
) -> Result<Json<ServiceOut>, ApiError> {
    let Json(request) = body.map_err(json_error)?;
    let (info, _) = check_service(&state, &tenant, &id, request).await?;
    state.shared.store.put_in_service(&tenant, &info).await?;
    Ok(Json(service_out(&state, &tenant, info).await?))
}

/// `GET /v1/bridges/{id}/service`.
#[utoipa::path(get, path = "/v1/bridges/{id}/service", tag = "service",
    params(("id" = String, Path, description = "The bridge's id")),
    responses(
        (status = 200, description = "How the bridge is (or was) in service, its sections and its traffic", body = ServiceOut),
        (status = 404, description = "No such bridge, or it was never in service", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_service(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<ServiceOut>, ApiError> {
    let service = state
        .shared
        .store
        .service(&tenant, &id)
        .await?
        .ok_or_else(|| {
            ApiError::NotFound(format!(
                "bridge {id} was never in service (PUT /v1/bridges/{id}/service)"
            ))
        })?;
    Ok(Json(service_out(&state, &tenant, service).await?))
}

/// `DELETE /v1/bridges/{id}/service`: takes the bridge out of service.
#[utoipa::path(delete, path = "/v1/bridges/{id}/service", tag = "service",
    params(("id" = String, Path, description = "The bridge's id")),
    responses(
        (status = 204, description = "Out of service: events no longer assess it (its set-up, traffic and advice are kept; PUT puts it back)"),
        (status = 404, description = "The bridge is not in service", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_service(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    if state.shared.store.take_out_of_service(&tenant, &id).await? {
        Ok(StatusCode::NO_CONTENT.into_response())
    } else {
        Err(ApiError::NotFound(format!("bridge {id} is not in service")))
    }
}

/// `GET /v1/bridges/in-service`.
#[utoipa::path(get, path = "/v1/bridges/in-service", tag = "service",
    responses((status = 200, description = "Your bridges in service: what an event assesses", body = ServicePage)))]
pub async fn list_in_service(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
) -> Result<Json<ServicePage>, ApiError> {
    Ok(Json(ServicePage {
        items: state.shared.store.in_service(&tenant).await?,
    }))
}

/// Checks a snapshot against the bridge; returns it with stored vehicles resolved.
async fn check_traffic(
    state: &ApiState,
    tenant: &str,
    bridge: &str,
    request: TrafficRequest,
) -> Result<StoredTraffic, ApiError> {
    let (nodes, _) = bridge_nodes(state, tenant, bridge).await?;
    let (start, end) = deck_extent(&nodes);
    let lane_width_m = state
        .shared
        .store
        .service(tenant, bridge)
        .await?
        .map_or(crate::study::spec::DEFAULT_LANE_WIDTH_M, |s| s.lane_width_m);
    if request.vehicles.len() > MAX_TRAFFIC {
        return Err(ApiError::BadRequest(format!(
            "vehicles: {} vehicles; at most {MAX_TRAFFIC}",
            request.vehicles.len()
        )));
    }
    let mut labels = std::collections::HashMap::new();
    let mut resolved = Vec::with_capacity(request.vehicles.len());
    for (i, v) in request.vehicles.iter().enumerate() {
        let at = format!("vehicles[{i}]");
        let label = v.label.as_deref().unwrap_or("");
        if label.trim().is_empty()
            || label.chars().count() > 200
            || label.chars().any(char::is_control)
        {
            return Err(ApiError::BadRequest(format!(
                "{at}.label: give your label for the vehicle (1 to 200 printable characters)"
            )));
        }
        if let Some(first) = labels.insert(label.to_owned(), i) {
            return Err(ApiError::BadRequest(format!(
                "{at}.label: `{label}` is also vehicles[{first}]'s: labels name one vehicle each"
            )));
        }
        if v.field != 0 {
            return Err(ApiError::BadRequest(format!(
                "{at}.field: a traffic snapshot has one field, the bridge's: leave it out"
            )));
        }
        if !(v.chainage_m.is_finite() && v.chainage_m >= start && v.chainage_m <= end) {
            return Err(ApiError::BadRequest(format!(
                "{at}.chainage_m: {} m is off the deck ({start} to {end} m)",
                v.chainage_m
            )));
        }
        let bad = |e: crate::bounds::OutOfRange| ApiError::BadRequest(e.to_string());
        crate::bounds::SPEED_M_S
            .check(&format!("{at}.speed_m_s"), v.speed_m_s)
            .map_err(bad)?;
        crate::bounds::LANE_OFFSET_M
            .check(&format!("{at}.lane_offset_m"), v.lane_offset_m)
            .map_err(bad)?;
        if v.lane_offset_m.abs() > 5.0 * lane_width_m {
            return Err(ApiError::BadRequest(format!(
                "{at}.lane_offset_m: {} m is not a lane position on the deck",
                v.lane_offset_m
            )));
        }
        let mut run = v.clone();
        if let VehicleSpec::Preset(name) = &v.vehicle {
            if crate::sim::Preset::from_name(name).is_none() {
                let stored = state.shared.store.vehicle(tenant, name).await?.ok_or_else(|| {
                    ApiError::BadRequest(format!(
                        "{at}.vehicle: `{name}` is neither a preset (car, bus, truck) nor one of your vehicles (GET /v1/vehicles)"
                    ))
                })?;
                run.vehicle = VehicleSpec::Custom(Box::new(stored.params));
            }
        }
        run.vehicle
            .params()
            .and_then(|p| p.validate().map_err(|e| e.to_string()))
            .map_err(|e| ApiError::BadRequest(format!("{at}.vehicle: {e}")))?;
        resolved.push(run);
    }
    Ok(StoredTraffic {
        vehicles: request.vehicles,
        resolved,
    })
}

/// `PUT /v1/bridges/{id}/traffic`: the vehicles on the bridge now, replacing the
/// snapshot in force.
#[utoipa::path(put, path = "/v1/bridges/{id}/traffic", tag = "service",
    params(("id" = String, Path, description = "The bridge's id")),
    request_body = TrafficRequest,
    responses(
        (status = 200, description = "Stored and in force (timestamped now)", body = TrafficOut),
        (status = 400, description = "A vehicle is wrong: off the deck, an unknown class, a label missing or repeated, a speed out of range (the problem names it)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such bridge", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn put_traffic(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
    body: Result<Json<TrafficRequest>, axum::extract::rejection::JsonRejection>,
) -> Result<Json<TrafficOut>, ApiError> {
    let Json(request) = body.map_err(json_error)?;
    let stored = check_traffic(&state, &tenant, &id, request).await?;
    let text = serde_json::to_string(&stored).map_err(|e| ApiError::Internal(e.to_string()))?;
    let row = state
        .shared
        .store
        .put_traffic(&tenant, &id, stored.vehicles.len(), &text)
        .await?;
    Ok(Json(traffic_out(row)))
}

/// `GET /v1/bridges/{id}/traffic`.
#[utoipa::path(get, path = "/v1/bridges/{id}/traffic", tag = "service",
    params(("id" = String, Path, description = "The bridge's id")),
    responses(
        (status = 200, description = "The traffic snapshot in force", body = TrafficOut),
        (status = 404, description = "No such bridge, or no snapshot yet", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_traffic(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<TrafficOut>, ApiError> {
    bridge_nodes(&state, &tenant, &id).await?;
    let row = state
        .shared
        .store
        .latest_traffic(&id)
        .await?
        .ok_or_else(|| {
            ApiError::NotFound(format!(
                "bridge {id} has no traffic snapshot (PUT /v1/bridges/{id}/traffic)"
            ))
        })?;
    Ok(Json(traffic_out(row)))
}

/// `GET /v1/bridges/{id}/status`: the advice in force.
#[utoipa::path(get, path = "/v1/bridges/{id}/status", tag = "service",
    params(("id" = String, Path, description = "The bridge's id")),
    responses(
        (status = 200, description = "The advice of the assessed event of the latest origin time (level null: none yet)", body = StatusOut),
        (status = 404, description = "No such bridge", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn bridge_status(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<StatusOut>, ApiError> {
    bridge_nodes(&state, &tenant, &id).await?;
    let in_service = state
        .shared
        .store
        .service(&tenant, &id)
        .await?
        .is_some_and(|s| s.in_service);
    let advice = state.shared.store.advice_in_force(&tenant, &id).await?;
    let (event, origin_time, outcome) = match advice {
        Some((e, t, json)) => (
            Some(e),
            Some(t),
            serde_json::from_str::<BridgeOutcome>(&json).ok(),
        ),
        None => (None, None, None),
    };
    Ok(Json(StatusOut {
        bridge: id,
        in_service,
        level: outcome.as_ref().and_then(|o| o.level.clone()),
        event,
        origin_time,
        advice: outcome,
    }))
}
