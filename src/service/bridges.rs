//! The bridges resource: a bridge is its deck node table (node ids and chainages as the
//! FE model names them). Deck responses uploaded with `bridge=ID` reuse the stored table
//! instead of carrying their own.

use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use sqlx::Row;

use super::api::ApiState;
use super::auth::Tenant;
use super::error::ApiError;
use super::store::{now_rfc3339, Store};
use crate::input::bridge::nodes::read_node_table;
use crate::input::bridge::DeckNode;

/// A stored bridge.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct BridgeInfo {
    /// Its id.
    pub id: String,
    /// Its name.
    pub name: String,
    /// When it was created.
    pub created_at: String,
    /// Deck nodes.
    pub nodes: i64,
    /// Chainage of the last deck node minus that of the first [m].
    pub length_m: f64,
}

/// A bridge with its deck nodes.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct BridgeOut {
    /// The bridge.
    pub bridge: BridgeInfo,
    /// Its deck nodes, by increasing chainage.
    #[schema(value_type = Vec<Object>, example = json!([{"id": "1001", "chainage_m": 0.0}, {"id": "1002", "chainage_m": 14.6}]))]
    pub deck_nodes: Vec<DeckNode>,
}

/// Query of `POST /v1/bridges`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct NewBridgeQuery {
    /// A name for the bridge (default: `bridge`).
    name: Option<String>,
}

impl Store {
    /// Stores a bridge's node table (already read and checked).
    pub async fn put_bridge(
        &self,
        tenant: &str,
        name: &str,
        table: (&str, &str),
        nodes: &[DeckNode],
    ) -> Result<BridgeInfo, sqlx::Error> {
        let id = uuid::Uuid::new_v4().to_string();
        self.insert_bridge(id, tenant, name, table, nodes).await
    }

    /// As [`Store::put_bridge`], under a given id.
    pub(super) async fn insert_bridge(
        &self,
        id: String,
        tenant: &str,
        name: &str,
        table: (&str, &str),
        nodes: &[DeckNode],
    ) -> Result<BridgeInfo, sqlx::Error> {
        let info = BridgeInfo {
            id,
            name: name.to_owned(),
            created_at: now_rfc3339(),
            nodes: nodes.len() as i64,
            length_m: match (nodes.first(), nodes.last()) {
                (Some(a), Some(b)) => b.chainage_m - a.chainage_m,
                _ => 0.0,
            },
        };
        sqlx::query(
            "INSERT INTO bridges (id, tenant, name, created_at, table_file, node_table, nodes, length_m)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
        )
        .bind(&info.id)
        .bind(tenant)
        .bind(name)
        .bind(&info.created_at)
        .bind(table.0)
        .bind(table.1)
        .bind(info.nodes)
        .bind(info.length_m)
        .execute(self.pool())
        .await?;
        Ok(info)
    }

    /// The tenant's bridges, oldest first.
    pub async fn bridges(&self, tenant: &str) -> Result<Vec<BridgeInfo>, sqlx::Error> {
        let rows = sqlx::query(
            "SELECT id, name, created_at, nodes, length_m FROM bridges WHERE tenant = $1 ORDER BY created_at, id",
        )
        .bind(tenant)
        .fetch_all(self.pool())
        .await?;
        Ok(rows.iter().map(bridge_info).collect())
    }

    /// One of the tenant's bridges with its node table (file name and text).
    pub async fn bridge(
        &self,
        tenant: &str,
        id: &str,
    ) -> Result<Option<(BridgeInfo, String, String)>, sqlx::Error> {
        let row = sqlx::query(
            "SELECT id, name, created_at, nodes, length_m, table_file, node_table FROM bridges WHERE tenant = $1 AND id = $2",
        )
        .bind(tenant)
        .bind(id)
        .fetch_optional(self.pool())
        .await?;
        Ok(row.map(|r| (bridge_info(&r), r.get("table_file"), r.get("node_table"))))
    }
}

fn bridge_info(r: &sqlx::any::AnyRow) -> BridgeInfo {
    BridgeInfo {
        id: r.get("id"),
        name: r.get("name"),
        created_at: r.get("created_at"),
        nodes: r.get("nodes"),
        length_m: r.get("length_m"),
    }
}

/// `POST /v1/bridges`: the body is the deck node table.
#[utoipa::path(post, path = "/v1/bridges", tag = "bridges",
    params(NewBridgeQuery),
    request_body(content = String, content_type = "text/plain",
        description = "The deck node table: `node,chainage_m` lines (CSV, whitespace or JSON as docs/inputs.md describes), by increasing chainage",
        example = "node,chainage_m\n1001,0\n1002,14.6\n1003,29.2\n"),
    responses(
        (status = 201, description = "Stored; `Location` names it", body = BridgeOut),
        (status = 400, description = "The table cannot be read (the problem names the line)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_bridge(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Query(query): Query<NewBridgeQuery>,
    body: String,
) -> Result<Response, ApiError> {
    let name = query.name.unwrap_or_else(|| "bridge".to_owned());
    let file = format!("{name}.nodes");
    let nodes = read_node_table(&body, &file).map_err(|e| ApiError::BadRequest(e.to_string()))?;
    let info = state
        .shared
        .store
        .put_bridge(&tenant, &name, (&file, &body), &nodes)
        .await?;
    let location = format!("/v1/bridges/{}", info.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(BridgeOut {
            bridge: info,
            deck_nodes: nodes,
        }),
    )
        .into_response())
}

/// `GET /v1/bridges`.
#[utoipa::path(get, path = "/v1/bridges", tag = "bridges",
    responses((status = 200, description = "Your bridges, oldest first", body = [BridgeInfo])))]
pub async fn list_bridges(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
) -> Result<Json<Vec<BridgeInfo>>, ApiError> {
    Ok(Json(state.shared.store.bridges(&tenant).await?))
}

/// `GET /v1/bridges/{id}`.
#[utoipa::path(get, path = "/v1/bridges/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The bridge's id")),
    responses(
        (status = 200, description = "The bridge and its deck nodes", body = BridgeOut),
        (status = 404, description = "No such bridge", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_bridge(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Json<BridgeOut>, ApiError> {
    let (bridge, file, table) = state
        .shared
        .store
        .bridge(&tenant, &id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no bridge {id}")))?;
    let deck_nodes =
        read_node_table(&table, &file).map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok(Json(BridgeOut { bridge, deck_nodes }))
}
