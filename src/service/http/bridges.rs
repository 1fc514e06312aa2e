//! The bridges resource: a bridge is its deck node table (node ids and chainages as the
//! FE model names them). Deck responses uploaded with `bridge=ID` reuse the stored table
//! instead of carrying their own.

use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use sqlx::Row;

use super::auth::Tenant;
use super::error::ApiError;
use super::state::ApiState;
use crate::input::bridge::nodes::read_node_table;
use crate::input::bridge::DeckNode;
use crate::service::store::{now_rfc3339, Store};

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
    #[schema(example = json!([{"id": "1001", "chainage_m": 0.0}, {"id": "1002", "chainage_m": 14.6}]))]
    pub deck_nodes: Vec<DeckNode>,
}

/// A page of bridges.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct BridgePage {
    /// The bridges, oldest first.
    pub items: Vec<BridgeInfo>,
    /// The cursor of the next page (`after=`); null on the last.
    pub next_after: Option<String>,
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
    pub(crate) async fn insert_bridge(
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

    /// A page of the tenant's bridges, oldest first, after the bridge `after`.
    pub async fn bridges(
        &self,
        tenant: &str,
        after: Option<&str>,
        limit: i64,
    ) -> Result<Vec<BridgeInfo>, sqlx::Error> {
        let rows = sqlx::query(&super::paging::page_sql(
            "bridges",
            "id, name, created_at, nodes, length_m",
        ))
        .bind(after)
        .bind(limit)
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

impl Store {
    /// Deletes one of the tenant's bridges unless bridge responses or models use it:
    /// `Ok(None)` when there was none, `Ok(Some(users))` naming them (nothing deleted),
    /// `Ok(Some([]))` when deleted.
    pub async fn delete_bridge(
        &self,
        tenant: &str,
        id: &str,
    ) -> Result<Option<Vec<String>>, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        // The first statement writes (a no-op update that also says whether the row is
        // there), so that SQLite takes the write lock at once: a transaction that read
        // first could not upgrade to a write after another writer (SQLITE_BUSY).
        let exists = sqlx::query("UPDATE bridges SET name = name WHERE tenant = $1 AND id = $2")
            .bind(tenant)
            .bind(id)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        if exists == 0 {
            return Ok(None);
        }
        let users: Vec<String> = sqlx::query_scalar(
            "SELECT 'bridge model ' || id FROM bridge_models WHERE bridge_id = $1
             UNION SELECT 'bridge response ' || id FROM bridge_responses WHERE bridge_id = $1
             UNION SELECT 'its service (take it out: DELETE /v1/bridges/' || bridge_id || '/service)'
                 FROM bridge_service WHERE bridge_id = $1 AND in_service = 1
             ORDER BY 1 LIMIT 10",
        )
        .bind(id)
        .fetch_all(&mut *tx)
        .await?;
        if !users.is_empty() {
            return Ok(Some(users));
        }
        // Out of service: its set-up, traffic and advice go with it.
        for table in ["bridge_service", "traffic_snapshots", "bridge_advice"] {
            sqlx::query(&format!("DELETE FROM {table} WHERE bridge_id = $1"))
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        sqlx::query("DELETE FROM bridges WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(Some(Vec::new()))
    }
}

/// `DELETE /v1/bridges/{id}`: refused while bridge responses or models use it.
#[utoipa::path(delete, path = "/v1/bridges/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The bridge's id")),
    responses(
        (status = 204, description = "Deleted"),
        (status = 404, description = "No such bridge", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "Bridge responses or bridge models use its node table (the problem names them): delete those first", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_bridge(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    match state.shared.store.delete_bridge(&tenant, &id).await? {
        None => Err(ApiError::NotFound(format!("no bridge {id}"))),
        Some(users) if !users.is_empty() => Err(ApiError::Conflict(format!(
            "bridge {id} is used by {}: delete them first",
            users.join(", ")
        ))),
        Some(_) => Ok(StatusCode::NO_CONTENT.into_response()),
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
    request_body(content = super::forms::RawFile, content_type = "application/octet-stream",
        description = "The deck node table as the body: `node,chainage_m` lines (CSV, whitespace or JSON as docs/inputs.md describes), by increasing chainage; any media type but multipart is read as the table"),
    responses(
        (status = 201, description = "Stored; `Location` names it", body = BridgeOut),
        (status = 400, description = "The table cannot be read (the problem names the line)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "The table is larger than 2 MB", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_bridge(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    query: Result<Query<NewBridgeQuery>, axum::extract::rejection::QueryRejection>,
    body: Result<String, axum::extract::rejection::StringRejection>,
) -> Result<Response, ApiError> {
    let Query(query) = query.map_err(super::state::query_error)?;
    let body = body.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::TooLarge(format!("a node table is at most 2 MB: {}", e.body_text()))
        } else {
            ApiError::BadRequest(format!("request body: {}", e.body_text()))
        }
    })?;
    let name = query.name.unwrap_or_else(|| "bridge".to_owned());
    super::state::check_text("name", &name, 200)?;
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

/// `GET /v1/bridges`: a page, oldest first.
#[utoipa::path(get, path = "/v1/bridges", tag = "bridges",
    params(super::paging::PageQuery),
    responses(
        (status = 200, description = "A page of your bridges, oldest first; `next_after` is the cursor of the next page (null on the last)", body = BridgePage),
        (status = 400, description = "`limit` out of range", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_bridges(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Query(q): Query<super::paging::PageQuery>,
) -> Result<Json<BridgePage>, ApiError> {
    let limit = q.limit()?;
    let items = state
        .shared
        .store
        .bridges(&tenant, q.after.as_deref(), limit)
        .await?;
    let next_after = super::paging::next_after(&items, limit, |b| b.id.clone());
    Ok(Json(BridgePage { items, next_after }))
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
