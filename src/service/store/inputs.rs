//! Uploaded inputs: ground motions and bridge deck responses, stored as binary arrays,
//! and the excitation fields built from them.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use serde::Serialize;
use sqlx::Row;

use super::arrays::{decode, encode};
use super::{now_rfc3339, Store};
use crate::input::assemble::AbsoluteDeck;
use crate::sim::{DeckResponse, ExcitationField, GroundMotion};

/// A stored ground motion as listed.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct GroundMotionInfo {
    /// Its id.
    pub id: String,
    /// Its name.
    pub name: String,
    /// When it was uploaded.
    pub created_at: String,
    /// Sample interval [s].
    pub dt_s: f64,
    /// Samples per axis.
    pub samples: i64,
    /// Length [s].
    pub duration_s: f64,
}

/// A stored bridge response as listed.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct BridgeResponseInfo {
    /// Its id.
    pub id: String,
    /// Its name.
    pub name: String,
    /// When it was uploaded.
    pub created_at: String,
    /// The ground motion it responds to (the free field off the deck).
    pub ground_motion_id: String,
    /// The bridge whose node table it used, when uploaded with `bridge=ID`.
    pub bridge_id: Option<String>,
    /// Time step [s].
    pub dt_s: f64,
    /// Time steps.
    pub steps: i64,
    /// Deck nodes.
    pub nodes: i64,
    /// Whether the deck torsion is included.
    pub has_torsion: bool,
}

impl Store {
    /// Stores a ground motion with what was read and its measures.
    pub async fn put_ground_motion(
        &self,
        tenant: &str,
        name: &str,
        motion: &GroundMotion,
        source: &serde_json::Value,
        measures: &serde_json::Value,
    ) -> Result<GroundMotionInfo, sqlx::Error> {
        let id = uuid::Uuid::new_v4().to_string();
        self.insert_ground_motion(id, tenant, name, motion, source, measures)
            .await
    }

    /// As [`Store::put_ground_motion`], under a given id.
    pub(crate) async fn insert_ground_motion(
        &self,
        id: String,
        tenant: &str,
        name: &str,
        motion: &GroundMotion,
        source: &serde_json::Value,
        measures: &serde_json::Value,
    ) -> Result<GroundMotionInfo, sqlx::Error> {
        let created_at = now_rfc3339();
        let data = encode(&[
            motion.component(0),
            motion.component(1),
            motion.component(2),
        ]);
        sqlx::query(
            "INSERT INTO ground_motions (id, name, created_at, source, dt_s, samples, data, measures, tenant)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
        )
        .bind(&id)
        .bind(name)
        .bind(&created_at)
        .bind(source.to_string())
        .bind(motion.dt_s())
        .bind(motion.len() as i64)
        .bind(data)
        .bind(measures.to_string())
        .bind(tenant)
        .execute(self.pool())
        .await?;
        Ok(GroundMotionInfo {
            id,
            name: name.to_owned(),
            created_at,
            dt_s: motion.dt_s(),
            samples: motion.len() as i64,
            duration_s: motion.duration_s(),
        })
    }

    /// Ground motions, oldest first, after the cursor `after` (an id), at most `limit`.
    pub async fn list_ground_motions(
        &self,
        tenant: &str,
        after: Option<&str>,
        limit: i64,
    ) -> Result<Vec<GroundMotionInfo>, sqlx::Error> {
        let rows = sqlx::query(&crate::service::http::paging::page_sql(
            "ground_motions",
            "id, name, created_at, dt_s, samples",
        ))
        .bind(after)
        .bind(limit)
        .bind(tenant)
        .fetch_all(self.pool())
        .await?;
        Ok(rows.iter().map(gm_info).collect())
    }

    /// One ground motion's listing, source and measures (JSON texts).
    pub async fn ground_motion(
        &self,
        id: &str,
    ) -> Result<Option<(GroundMotionInfo, String, String)>, sqlx::Error> {
        let row = sqlx::query("SELECT id, name, created_at, dt_s, samples, source, measures FROM ground_motions WHERE id = $1")
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        Ok(row.map(|r| (gm_info(&r), r.get("source"), r.get("measures"))))
    }

    /// One ground motion's samples.
    pub async fn ground_motion_series(
        &self,
        id: &str,
    ) -> Result<Option<GroundMotion>, sqlx::Error> {
        let row = sqlx::query("SELECT dt_s, samples, data FROM ground_motions WHERE id = $1")
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        let Some(row) = row else { return Ok(None) };
        let (dt, n): (f64, i64) = (row.get("dt_s"), row.get("samples"));
        let data: Vec<u8> = row.get("data");
        let mut axes = decode(&data, 3, n as usize).map_err(|e| sqlx::Error::Decode(e.into()))?;
        let z = axes.pop().unwrap_or_default();
        let y = axes.pop().unwrap_or_default();
        let x = axes.pop().unwrap_or_default();
        GroundMotion::new(dt, x, y, z)
            .map(Some)
            .map_err(|e| sqlx::Error::Decode(e.to_string().into()))
    }

    /// Deletes a ground motion unless a job or a bridge response uses it: `Ok(None)` when
    /// there was none, `Ok(Some(false))` when it is in use.
    pub async fn delete_ground_motion(&self, id: &str) -> Result<Option<bool>, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        // The first statement writes (a no-op update that also says whether the row is
        // there), so that SQLite takes the write lock at once: a transaction that read
        // first could not upgrade to a write after another writer (SQLITE_BUSY).
        let exists = sqlx::query("UPDATE ground_motions SET name = name WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        if exists == 0 {
            return Ok(None);
        }
        let users: i64 = sqlx::query_scalar(
            "SELECT (SELECT COUNT(*) FROM jobs WHERE ground_motion_id = $1 AND state IN ('queued', 'running'))
                  + (SELECT COUNT(*) FROM job_inputs i JOIN jobs j ON j.id = i.job_id
                     WHERE i.ground_motion_id = $1 AND j.state IN ('queued', 'running'))
                  + (SELECT COUNT(*) FROM bridge_responses WHERE ground_motion_id = $1)",
        )
        .bind(id)
        .fetch_one(&mut *tx)
        .await?;
        if users > 0 {
            return Ok(Some(false));
        }
        sqlx::query("UPDATE jobs SET ground_motion_id = NULL WHERE ground_motion_id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM ground_motions WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(Some(true))
    }

    /// Stores a deck response (absolute accelerations) linked to its ground motion.
    pub async fn put_bridge_response(
        &self,
        tenant: &str,
        name: &str,
        links: (&str, Option<&str>),
        deck: &AbsoluteDeck,
        source: &serde_json::Value,
    ) -> Result<BridgeResponseInfo, sqlx::Error> {
        let id = uuid::Uuid::new_v4().to_string();
        self.insert_bridge_response(id, tenant, name, links, deck, source)
            .await
    }

    /// As [`Store::put_bridge_response`], under a given id.
    pub(crate) async fn insert_bridge_response(
        &self,
        id: String,
        tenant: &str,
        name: &str,
        links: (&str, Option<&str>),
        deck: &AbsoluteDeck,
        source: &serde_json::Value,
    ) -> Result<BridgeResponseInfo, sqlx::Error> {
        let (ground_motion_id, bridge_id) = links;
        let created_at = now_rfc3339();
        let mut series: Vec<&[f64]> = deck.accel.iter().map(Vec::as_slice).collect();
        if let Some(rx) = &deck.torsion {
            series.push(rx);
        }
        sqlx::query(
            "INSERT INTO bridge_responses (id, name, created_at, ground_motion_id, source, dt_s, steps, nodes, data, has_torsion, tenant, bridge_id)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12)",
        )
        .bind(&id)
        .bind(name)
        .bind(&created_at)
        .bind(ground_motion_id)
        .bind(source.to_string())
        .bind(deck.dt_s)
        .bind(deck.steps as i64)
        .bind(deck.chainage_m.len() as i64)
        .bind(encode(&series))
        .bind(i64::from(deck.torsion.is_some()))
        .bind(tenant)
        .bind(bridge_id)
        .execute(self.pool())
        .await?;
        Ok(BridgeResponseInfo {
            id,
            name: name.to_owned(),
            created_at,
            ground_motion_id: ground_motion_id.to_owned(),
            bridge_id: bridge_id.map(str::to_owned),
            dt_s: deck.dt_s,
            steps: deck.steps as i64,
            nodes: deck.chainage_m.len() as i64,
            has_torsion: deck.torsion.is_some(),
        })
    }

    /// A page of the tenant's bridge responses, oldest first, after the response `after`.
    pub async fn list_bridge_responses(
        &self,
        tenant: &str,
        after: Option<&str>,
        limit: i64,
    ) -> Result<Vec<BridgeResponseInfo>, sqlx::Error> {
        let rows = sqlx::query(&crate::service::http::paging::page_sql(
            "bridge_responses",
            "id, name, created_at, ground_motion_id, bridge_id, dt_s, steps, nodes, has_torsion",
        ))
        .bind(after)
        .bind(limit)
        .bind(tenant)
        .fetch_all(self.pool())
        .await?;
        Ok(rows.iter().map(br_info).collect())
    }

    /// Deletes a bridge response unless a queued or running job uses it: `Ok(None)` when
    /// there was none, `Ok(Some(users))` naming the jobs that use it (nothing deleted),
    /// `Ok(Some([]))` when deleted. Ended jobs keep their results.
    pub async fn delete_bridge_response(
        &self,
        id: &str,
    ) -> Result<Option<Vec<String>>, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        // The first statement writes (a no-op update that also says whether the row is
        // there), so that SQLite takes the write lock at once: a transaction that read
        // first could not upgrade to a write after another writer (SQLITE_BUSY).
        let exists = sqlx::query("UPDATE bridge_responses SET name = name WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        if exists == 0 {
            return Ok(None);
        }
        let users: Vec<String> = sqlx::query_scalar(
            "SELECT id FROM jobs WHERE bridge_response_id = $1 AND state IN ('queued', 'running')
             UNION SELECT j.id FROM job_inputs i JOIN jobs j ON j.id = i.job_id
                   WHERE i.bridge_response_id = $1 AND j.state IN ('queued', 'running')
             ORDER BY 1 LIMIT 10",
        )
        .bind(id)
        .fetch_all(&mut *tx)
        .await?;
        if !users.is_empty() {
            return Ok(Some(users));
        }
        sqlx::query("UPDATE jobs SET bridge_response_id = NULL WHERE bridge_response_id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM bridge_responses WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(Some(Vec::new()))
    }

    /// One bridge response's listing and source (JSON text).
    pub async fn bridge_response(
        &self,
        id: &str,
    ) -> Result<Option<(BridgeResponseInfo, String)>, sqlx::Error> {
        let row = sqlx::query(
            "SELECT id, name, created_at, ground_motion_id, bridge_id, dt_s, steps, nodes, has_torsion, source FROM bridge_responses WHERE id = $1",
        )
        .bind(id)
        .fetch_optional(self.pool())
        .await?;
        Ok(row.map(|r| (br_info(&r), r.get("source"))))
    }

    /// The deck response of a stored bridge response, with its ground motion id.
    pub async fn bridge_deck(
        &self,
        id: &str,
    ) -> Result<Option<(String, DeckResponse)>, sqlx::Error> {
        let row = sqlx::query("SELECT ground_motion_id, dt_s, steps, nodes, has_torsion, source, data FROM bridge_responses WHERE id = $1")
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        let Some(row) = row else { return Ok(None) };
        let bad = |e: String| sqlx::Error::Decode(e.into());
        let (dt, steps, nodes): (f64, i64, i64) =
            (row.get("dt_s"), row.get("steps"), row.get("nodes"));
        let torsion = row.get::<i64, _>("has_torsion") != 0;
        let source: serde_json::Value =
            serde_json::from_str(row.get::<&str, _>("source")).map_err(|e| bad(e.to_string()))?;
        let chainage: Vec<f64> =
            serde_json::from_value(source["chainage_m"].clone()).map_err(|e| bad(e.to_string()))?;
        let data: Vec<u8> = row.get("data");
        let count = if torsion { 4 } else { 3 };
        let arrays = decode(&data, count, (steps * nodes) as usize).map_err(bad)?;
        let mut deck = DeckResponse::new(chainage, dt, &arrays[0], &arrays[1], &arrays[2])
            .map_err(|e| bad(e.to_string()))?;
        if torsion {
            deck = deck
                .with_torsion(&arrays[3])
                .map_err(|e| bad(e.to_string()))?;
        }
        Ok(Some((row.get("ground_motion_id"), deck)))
    }
}

fn gm_info(r: &sqlx::any::AnyRow) -> GroundMotionInfo {
    let (dt_s, samples): (f64, i64) = (r.get("dt_s"), r.get("samples"));
    GroundMotionInfo {
        id: r.get("id"),
        name: r.get("name"),
        created_at: r.get("created_at"),
        dt_s,
        samples,
        duration_s: dt_s * (samples - 1).max(0) as f64,
    }
}

fn br_info(r: &sqlx::any::AnyRow) -> BridgeResponseInfo {
    BridgeResponseInfo {
        id: r.get("id"),
        name: r.get("name"),
        created_at: r.get("created_at"),
        ground_motion_id: r.get("ground_motion_id"),
        bridge_id: r.get("bridge_id"),
        dt_s: r.get("dt_s"),
        steps: r.get("steps"),
        nodes: r.get("nodes"),
        has_torsion: r.get::<i64, _>("has_torsion") != 0,
    }
}

/// Excitation fields built from stored inputs, kept while the process runs (inputs are
/// immutable, so a cached field never goes stale; deleting an input evicts it).
#[derive(Debug, Default)]
pub struct FieldCache {
    fields: Mutex<HashMap<String, Arc<ExcitationField>>>,
}

impl FieldCache {
    /// The cached field under `key`.
    pub fn get(&self, key: &str) -> Option<Arc<ExcitationField>> {
        self.fields.lock().ok()?.get(key).cloned()
    }

    /// Caches `field` under `key` (a small cache: cleared when it grows past 32).
    pub fn put(&self, key: String, field: Arc<ExcitationField>) {
        if let Ok(mut map) = self.fields.lock() {
            if map.len() >= 32 {
                map.clear();
            }
            map.insert(key, field);
        }
    }

    /// Forgets every field built from `id`.
    pub fn evict(&self, id: &str) {
        if let Ok(mut map) = self.fields.lock() {
            map.retain(|k, _| !k.split('/').any(|part| part == id));
        }
    }
}
