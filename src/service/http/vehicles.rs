//! The vehicles resource: the paper's presets and each tenant's custom vehicles, stored
//! as their full parameter set. A job that names a custom vehicle gets its parameters
//! copied in at submission, so editing or deleting a vehicle never changes a job.

use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use sqlx::Row;

use super::auth::Tenant;
use super::error::ApiError;
use super::request::{SimulationRequest, VehicleSpec};
use super::state::ApiState;
use crate::service::store::{now_rfc3339, Store};
use crate::sim::{Preset, VehicleParams};

/// A vehicle as listed: a preset (id = its name) or a stored custom vehicle.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct VehicleOut {
    /// `car`, `bus`, `truck`, or the custom vehicle's id.
    pub id: String,
    /// Its name (what `vehicle` in a simulation may also give).
    pub name: String,
    /// Whether it is one of the paper's presets.
    pub preset: bool,
    /// When it was created (none for presets).
    pub created_at: Option<String>,
    /// Every parameter.
    pub params: VehicleParams,
}

/// `POST /v1/vehicles`.
#[derive(Debug, Clone, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewVehicle {
    /// A name, unique among the tenant's vehicles, not `car`, `bus` or `truck`.
    pub name: String,
    /// A preset (or one of your vehicles) to start from; `params` then changes only the
    /// fields it gives (a JSON merge patch, RFC 7396).
    #[serde(default)]
    pub base: Option<String>,
    /// The parameters: all of them without `base` (a VehicleParams), the changed ones
    /// with it (any subset of a VehicleParams' fields, nested ones too).
    #[schema(value_type = Object)]
    pub params: serde_json::Value,
}

fn preset_out(p: Preset) -> VehicleOut {
    VehicleOut {
        id: p.name().to_owned(),
        name: p.name().to_owned(),
        preset: true,
        created_at: None,
        params: VehicleParams::preset(p),
    }
}

impl Store {
    /// Stores a custom vehicle; `None` when the tenant already has one of that name.
    pub async fn put_vehicle(
        &self,
        tenant: &str,
        params: &VehicleParams,
    ) -> Result<Option<VehicleOut>, sqlx::Error> {
        let id = uuid::Uuid::new_v4().to_string();
        let created_at = now_rfc3339();
        let text = serde_json::to_string(params).map_err(|e| sqlx::Error::Encode(e.into()))?;
        let done = sqlx::query(
            "INSERT INTO vehicles (id, tenant, name, created_at, params) VALUES ($1, $2, $3, $4, $5)
             ON CONFLICT (tenant, name) DO NOTHING",
        )
        .bind(&id)
        .bind(tenant)
        .bind(&params.name)
        .bind(&created_at)
        .bind(text)
        .execute(self.pool())
        .await?;
        Ok((done.rows_affected() == 1).then(|| VehicleOut {
            id,
            name: params.name.clone(),
            preset: false,
            created_at: Some(created_at),
            params: params.clone(),
        }))
    }

    /// The tenant's custom vehicles, oldest first.
    pub async fn vehicles(&self, tenant: &str) -> Result<Vec<VehicleOut>, sqlx::Error> {
        let rows = sqlx::query(
            "SELECT id, name, created_at, params FROM vehicles WHERE tenant = $1 ORDER BY created_at, id",
        )
        .bind(tenant)
        .fetch_all(self.pool())
        .await?;
        rows.iter().map(vehicle_from_row).collect()
    }

    /// One of the tenant's custom vehicles, by id or by name.
    pub async fn vehicle(
        &self,
        tenant: &str,
        key: &str,
    ) -> Result<Option<VehicleOut>, sqlx::Error> {
        let row = sqlx::query(
            "SELECT id, name, created_at, params FROM vehicles WHERE tenant = $1 AND (id = $2 OR name = $2)",
        )
        .bind(tenant)
        .bind(key)
        .fetch_optional(self.pool())
        .await?;
        row.as_ref().map(vehicle_from_row).transpose()
    }

    /// Deletes one of the tenant's custom vehicles; whether there was one.
    pub async fn delete_vehicle(&self, tenant: &str, id: &str) -> Result<bool, sqlx::Error> {
        let done = sqlx::query("DELETE FROM vehicles WHERE tenant = $1 AND id = $2")
            .bind(tenant)
            .bind(id)
            .execute(self.pool())
            .await?;
        Ok(done.rows_affected() == 1)
    }
}

fn vehicle_from_row(row: &sqlx::any::AnyRow) -> Result<VehicleOut, sqlx::Error> {
    let params: VehicleParams = serde_json::from_str(row.get::<&str, _>("params"))
        .map_err(|e| sqlx::Error::Decode(e.into()))?;
    Ok(VehicleOut {
        id: row.get("id"),
        name: row.get("name"),
        preset: false,
        created_at: row.get("created_at"),
        params,
    })
}

/// The parameters `key` names for `tenant`: a preset, or one of the tenant's vehicles.
async fn named_vehicle(
    state: &ApiState,
    tenant: &str,
    key: &str,
) -> Result<Option<VehicleParams>, ApiError> {
    if let Some(p) = Preset::from_name(key) {
        return Ok(Some(VehicleParams::preset(p)));
    }
    Ok(state
        .shared
        .store
        .vehicle(tenant, key)
        .await?
        .map(|v| v.params))
}

/// Replaces every custom vehicle a request names by its parameters (presets stay named,
/// they never change); the error names the run.
pub async fn resolve_vehicles(
    state: &ApiState,
    tenant: &str,
    request: &mut SimulationRequest,
) -> Result<(), ApiError> {
    for (i, run) in request.vehicles.iter_mut().enumerate() {
        let VehicleSpec::Preset(key) = &run.vehicle else {
            continue;
        };
        if Preset::from_name(key).is_some() {
            continue;
        }
        let params = named_vehicle(state, tenant, key).await?.ok_or_else(|| {
            ApiError::BadRequest(format!(
                "vehicles[{i}].vehicle: `{key}` is neither a preset (car, bus, truck) nor one of your vehicles (GET /v1/vehicles)"
            ))
        })?;
        run.vehicle = VehicleSpec::Custom(Box::new(params));
    }
    Ok(())
}

/// A page of vehicles.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct VehiclePage {
    /// The presets first, then your vehicles, oldest first.
    pub items: Vec<VehicleOut>,
    /// The cursor of the next page (`after=`); null on the last.
    pub next_after: Option<String>,
}

/// `GET /v1/vehicles`: the presets, then the tenant's custom vehicles, paged.
#[utoipa::path(get, path = "/v1/vehicles", tag = "vehicles",
    params(super::paging::PageQuery),
    responses(
        (status = 200, description = "The presets (car, bus, truck: the paper's Tables 1 and 2), then your custom vehicles, a page at a time; `next_after` is the cursor of the next page (null on the last)", body = VehiclePage),
    ))]
pub async fn list_vehicles(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    query: Result<
        axum::extract::Query<super::paging::PageQuery>,
        axum::extract::rejection::QueryRejection,
    >,
) -> Result<Json<VehiclePage>, ApiError> {
    let axum::extract::Query(q) = query.map_err(super::state::query_error)?;
    let limit = q.limit()?;
    // A tenant has few vehicles (each is a parameter set): listed whole, then paged.
    let mut all: Vec<VehicleOut> = Preset::ALL.into_iter().map(preset_out).collect();
    all.extend(state.shared.store.vehicles(&tenant).await?);
    let start = match &q.after {
        None => 0,
        Some(after) => all
            .iter()
            .position(|v| &v.id == after)
            .map_or(all.len(), |i| i + 1),
    };
    let items: Vec<VehicleOut> = all.into_iter().skip(start).take(limit as usize).collect();
    let next_after = super::paging::next_after(&items, limit, |v| v.id.clone());
    Ok(Json(VehiclePage { items, next_after }))
}

/// `GET /v1/vehicles/{id}`: a preset by name or a custom vehicle by id or name.
#[utoipa::path(get, path = "/v1/vehicles/{id}", tag = "vehicles",
    params(("id" = String, Path, description = "`car`, `bus`, `truck`, or a custom vehicle's id or name", example = "bus")),
    responses(
        (status = 200, description = "The vehicle", body = VehicleOut),
        (status = 404, description = "No such vehicle", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_vehicle(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<VehicleOut>, ApiError> {
    if let Some(p) = Preset::from_name(&id) {
        return Ok(Json(preset_out(p)));
    }
    state
        .shared
        .store
        .vehicle(&tenant, &id)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::NotFound(format!("no vehicle {id}")))
}

/// `POST /v1/vehicles`: a custom vehicle, checked as the solver checks it.
#[utoipa::path(post, path = "/v1/vehicles", tag = "vehicles",
    request_body(content = NewVehicle, example = json!({"name": "heavy-bus", "base": "bus", "params": {"body_mass_kg": 15000.0}})),
    responses(
        (status = 201, description = "Stored; `Location` names it", body = VehicleOut),
        (status = 400, description = "A parameter is missing or out of range (named)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "You already have a vehicle of that name", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_vehicle(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    body: Result<Json<NewVehicle>, axum::extract::rejection::JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(new) = body.map_err(super::state::json_error)?;
    let name = new.name.trim();
    super::state::check_text("name", name, 100)?;
    if Preset::from_name(name).is_some() {
        return Err(ApiError::BadRequest(format!(
            "name: `{name}` is a preset's name; choose another"
        )));
    }
    // The same reader as the command line's `--vehicle`, with the base looked up among
    // the presets and this tenant's vehicles first.
    let base = match &new.base {
        Some(b) => named_vehicle(&state, &tenant, b).await?,
        None => None,
    };
    let document = serde_json::json!({"name": name, "base": new.base, "params": new.params});
    let params = crate::input::vehicle::read(&document, None, &|_| base.clone()).map_err(|e| {
        // `.base: …`, `.params: …`, or `: …` for a value out of range.
        ApiError::BadRequest(match e.strip_prefix('.') {
            Some(place) => place.to_owned(),
            None => format!("params{e}"),
        })
    })?;
    let stored = state
        .shared
        .store
        .put_vehicle(&tenant, &params)
        .await?
        .ok_or_else(|| ApiError::Conflict(format!("you already have a vehicle named `{name}`")))?;
    let location = format!("/v1/vehicles/{}", stored.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(stored),
    )
        .into_response())
}

/// `DELETE /v1/vehicles/{id}`: jobs keep the parameters they were given.
#[utoipa::path(delete, path = "/v1/vehicles/{id}", tag = "vehicles",
    params(("id" = String, Path, description = "The custom vehicle's id")),
    responses(
        (status = 204, description = "Deleted (jobs that used it keep its parameters)"),
        (status = 400, description = "Presets cannot be deleted", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such vehicle", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_vehicle(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    if Preset::from_name(&id).is_some() {
        return Err(ApiError::BadRequest(format!(
            "`{id}` is a preset: it cannot be deleted"
        )));
    }
    if state.shared.store.delete_vehicle(&tenant, &id).await? {
        Ok(StatusCode::NO_CONTENT.into_response())
    } else {
        Err(ApiError::NotFound(format!("no vehicle {id}")))
    }
}
