//! What operations keep: bridges in service, their traffic snapshots, the tenant's
//! closure policy, each bridge's advice, and the tenant's feed (the ordered log that
//! webhooks deliver and the event stream replays).

use serde::{Deserialize, Serialize};
use sqlx::Row;

use super::{now_rfc3339, Store};
use crate::operations::Support;

/// A bridge in service as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ServiceInfo {
    /// The bridge.
    pub bridge: String,
    /// Its modal model (what its deck response is computed from).
    pub bridge_model: String,
    /// Its named supports, by increasing chainage.
    pub supports: Vec<Support>,
    /// The station whose records apply to it.
    pub station: Option<String>,
    /// Lane width for the lane limit [m].
    pub lane_width_m: f64,
    /// Whether it is in service (assessed by events).
    pub in_service: bool,
    /// When this was last changed.
    pub updated_at: String,
}

/// A traffic snapshot as stored.
#[derive(Debug, Clone)]
pub struct TrafficRow {
    /// Its id.
    pub id: String,
    /// When it was taken (received).
    pub taken_at: String,
    /// How many vehicles.
    pub vehicles: i64,
    /// The snapshot (JSON).
    pub snapshot: String,
}

/// An entry of the feed.
#[derive(Debug, Clone)]
pub struct FeedEntry {
    /// Its order in the feed (the event stream's `id:`).
    pub seq: i64,
    /// Its id (the webhook-id).
    pub id: String,
    /// Its type (`event.assessed`).
    pub kind: String,
    /// The exact bytes delivered.
    pub payload: String,
}

fn service_info(r: &sqlx::any::AnyRow) -> ServiceInfo {
    ServiceInfo {
        bridge: r.get("bridge_id"),
        bridge_model: r.get("bridge_model_id"),
        supports: serde_json::from_str(&r.get::<String, _>("supports")).unwrap_or_default(),
        station: r.get("station"),
        lane_width_m: r.get("lane_width_m"),
        in_service: r.get::<i64, _>("in_service") != 0,
        updated_at: r.get("updated_at"),
    }
}

fn traffic_row(r: &sqlx::any::AnyRow) -> TrafficRow {
    TrafficRow {
        id: r.get("id"),
        taken_at: r.get("created_at"),
        vehicles: r.get("vehicles"),
        snapshot: r.get("snapshot"),
    }
}

impl Store {
    /// Puts a bridge in service (or changes how it is), replacing what was stored.
    pub async fn put_in_service(
        &self,
        tenant: &str,
        info: &ServiceInfo,
    ) -> Result<(), sqlx::Error> {
        sqlx::query(
            "INSERT INTO bridge_service (bridge_id, tenant, bridge_model_id, supports, station, lane_width_m, in_service, updated_at)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8)
             ON CONFLICT (bridge_id) DO UPDATE SET bridge_model_id = excluded.bridge_model_id,
                 supports = excluded.supports, station = excluded.station,
                 lane_width_m = excluded.lane_width_m, in_service = excluded.in_service,
                 updated_at = excluded.updated_at",
        )
        .bind(&info.bridge)
        .bind(tenant)
        .bind(&info.bridge_model)
        .bind(serde_json::to_string(&info.supports).unwrap_or_else(|_| "[]".into()))
        .bind(&info.station)
        .bind(info.lane_width_m)
        .bind(i64::from(info.in_service))
        .bind(&info.updated_at)
        .execute(self.pool())
        .await?;
        Ok(())
    }

    /// How one of the tenant's bridges is in service, if it ever was.
    pub async fn service(
        &self,
        tenant: &str,
        bridge: &str,
    ) -> Result<Option<ServiceInfo>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM bridge_service WHERE tenant = $1 AND bridge_id = $2")
            .bind(tenant)
            .bind(bridge)
            .fetch_optional(self.pool())
            .await?;
        Ok(row.as_ref().map(service_info))
    }

    /// The tenant's bridges in service, in id order.
    pub async fn in_service(&self, tenant: &str) -> Result<Vec<ServiceInfo>, sqlx::Error> {
        let rows = sqlx::query(
            "SELECT * FROM bridge_service WHERE tenant = $1 AND in_service = 1 ORDER BY bridge_id",
        )
        .bind(tenant)
        .fetch_all(self.pool())
        .await?;
        Ok(rows.iter().map(service_info).collect())
    }

    /// Takes a bridge out of service (its set-up is kept); false when it was not in service.
    pub async fn take_out_of_service(
        &self,
        tenant: &str,
        bridge: &str,
    ) -> Result<bool, sqlx::Error> {
        let done = sqlx::query(
            "UPDATE bridge_service SET in_service = 0, updated_at = $3
             WHERE tenant = $1 AND bridge_id = $2 AND in_service = 1",
        )
        .bind(tenant)
        .bind(bridge)
        .bind(now_rfc3339())
        .execute(self.pool())
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Stores a new traffic snapshot of a bridge; it replaces the one in force.
    pub async fn put_traffic(
        &self,
        tenant: &str,
        bridge: &str,
        vehicles: usize,
        snapshot: &str,
    ) -> Result<TrafficRow, sqlx::Error> {
        let row = TrafficRow {
            id: uuid::Uuid::new_v4().to_string(),
            taken_at: now_rfc3339(),
            vehicles: vehicles as i64,
            snapshot: snapshot.to_owned(),
        };
        sqlx::query(
            "INSERT INTO traffic_snapshots (id, tenant, bridge_id, created_at, vehicles, snapshot)
             VALUES ($1, $2, $3, $4, $5, $6)",
        )
        .bind(&row.id)
        .bind(tenant)
        .bind(bridge)
        .bind(&row.taken_at)
        .bind(row.vehicles)
        .bind(snapshot)
        .execute(self.pool())
        .await?;
        Ok(row)
    }

    /// The traffic snapshot in force on a bridge (the newest).
    pub async fn latest_traffic(&self, bridge: &str) -> Result<Option<TrafficRow>, sqlx::Error> {
        let row = sqlx::query(
            "SELECT id, created_at, vehicles, snapshot FROM traffic_snapshots
             WHERE bridge_id = $1 ORDER BY created_at DESC, id DESC LIMIT 1",
        )
        .bind(bridge)
        .fetch_optional(self.pool())
        .await?;
        Ok(row.as_ref().map(traffic_row))
    }

    /// One traffic snapshot.
    pub async fn traffic(&self, id: &str) -> Result<Option<TrafficRow>, sqlx::Error> {
        let row = sqlx::query(
            "SELECT id, created_at, vehicles, snapshot FROM traffic_snapshots WHERE id = $1",
        )
        .bind(id)
        .fetch_optional(self.pool())
        .await?;
        Ok(row.as_ref().map(traffic_row))
    }

    /// The tenant's closure policy (JSON) and when it was set; none: the default.
    pub async fn policy(&self, tenant: &str) -> Result<Option<(String, String)>, sqlx::Error> {
        sqlx::query_as("SELECT policy, updated_at FROM policies WHERE tenant = $1")
            .bind(tenant)
            .fetch_optional(self.pool())
            .await
    }

    /// Sets the tenant's closure policy (already checked).
    pub async fn put_policy(&self, tenant: &str, policy: &str) -> Result<String, sqlx::Error> {
        let at = now_rfc3339();
        sqlx::query(
            "INSERT INTO policies (tenant, policy, updated_at) VALUES ($1, $2, $3)
             ON CONFLICT (tenant) DO UPDATE SET policy = excluded.policy, updated_at = excluded.updated_at",
        )
        .bind(tenant)
        .bind(policy)
        .bind(&at)
        .execute(self.pool())
        .await?;
        Ok(at)
    }

    /// Goes back to the default policy; false when the tenant had none of its own.
    pub async fn delete_policy(&self, tenant: &str) -> Result<bool, sqlx::Error> {
        let done = sqlx::query("DELETE FROM policies WHERE tenant = $1")
            .bind(tenant)
            .execute(self.pool())
            .await?;
        Ok(done.rows_affected() == 1)
    }

    /// The advice in force on a bridge: (event id, origin time, advice JSON) of the
    /// assessed event with the latest origin time.
    pub async fn advice_in_force(
        &self,
        tenant: &str,
        bridge: &str,
    ) -> Result<Option<(String, String, String)>, sqlx::Error> {
        sqlx::query_as(
            "SELECT event_id, origin_time, advice FROM bridge_advice
             WHERE tenant = $1 AND bridge_id = $2 ORDER BY origin_time DESC, event_id DESC LIMIT 1",
        )
        .bind(tenant)
        .bind(bridge)
        .fetch_optional(self.pool())
        .await
    }

    /// Records an event's outcome at once: each bridge's advice, the feed entry (`kind`,
    /// `payload`) and one webhook delivery per subscription of the tenant that takes the
    /// type, in one transaction. Idempotent: run again (after a crash, by another
    /// process), it adds nothing (`dedupe_key` is unique per tenant, deliveries per
    /// subscription and entry). Returns whether it wrote the entry.
    #[allow(clippy::too_many_arguments)]
    pub async fn record_event_outcome(
        &self,
        tenant: &str,
        event: &str,
        origin_time: &str,
        advice: &[(String, String, String)],
        kind: &str,
        payload: &str,
        next_attempt_ms: i64,
    ) -> Result<bool, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        let feed_id = format!("msg_{}", uuid::Uuid::new_v4().simple());
        let dedupe = format!("{kind}:{event}");
        let inserted = sqlx::query(
            "INSERT INTO feed (id, tenant, type, payload, dedupe_key, created_at)
             VALUES ($1, $2, $3, $4, $5, $6) ON CONFLICT (tenant, dedupe_key) DO NOTHING",
        )
        .bind(&feed_id)
        .bind(tenant)
        .bind(kind)
        .bind(payload)
        .bind(&dedupe)
        .bind(now_rfc3339())
        .execute(&mut *tx)
        .await?;
        if inserted.rows_affected() == 0 {
            return Ok(false);
        }
        for (bridge, level, json) in advice {
            sqlx::query(
                "INSERT INTO bridge_advice (bridge_id, event_id, tenant, origin_time, level, advice)
                 VALUES ($1, $2, $3, $4, $5, $6) ON CONFLICT (bridge_id, event_id) DO NOTHING",
            )
            .bind(bridge)
            .bind(event)
            .bind(tenant)
            .bind(origin_time)
            .bind(level)
            .bind(json)
            .execute(&mut *tx)
            .await?;
        }
        // Event types are from a fixed set of names without quotes, so the JSON array's
        // text holds `"type"` exactly when the type is in it.
        sqlx::query(
            "INSERT INTO webhook_deliveries (id, tenant, feed_id, subscription_id, state, next_attempt_ms, created_at)
             SELECT 'dlv_' || $1 || '_' || id, tenant, $1, id, 'pending', $4, $5
             FROM webhook_subscriptions
             WHERE tenant = $2 AND disabled = 0 AND event_types LIKE $3
             ON CONFLICT (subscription_id, feed_id) DO NOTHING",
        )
        .bind(&feed_id)
        .bind(tenant)
        .bind(format!("%\"{kind}\"%"))
        .bind(next_attempt_ms)
        .bind(now_rfc3339())
        .execute(&mut *tx)
        .await?;
        self.notify(&mut *tx, crate::service::webhooks::CHANNEL, "")
            .await?;
        // Every process's event streams read their feed when a job changes: the new
        // entry reaches them now, not at their next slow poll.
        self.notify(
            &mut *tx,
            crate::service::jobs::queue::channel::CHANGE,
            event,
        )
        .await?;
        tx.commit().await?;
        Ok(true)
    }

    /// The tenant's feed after `seq`, oldest first, at most `limit` entries.
    pub async fn feed_after(
        &self,
        tenant: &str,
        seq: i64,
        limit: i64,
    ) -> Result<Vec<FeedEntry>, sqlx::Error> {
        let rows = sqlx::query(
            "SELECT seq, id, type, payload FROM feed WHERE tenant = $1 AND seq > $2 ORDER BY seq LIMIT $3",
        )
        .bind(tenant)
        .bind(seq)
        .bind(limit)
        .fetch_all(self.pool())
        .await?;
        Ok(rows
            .iter()
            .map(|r| FeedEntry {
                seq: r.get("seq"),
                id: r.get("id"),
                kind: r.get("type"),
                payload: r.get("payload"),
            })
            .collect())
    }

    /// The newest `seq` of the tenant's feed (0 when empty).
    pub async fn feed_head(&self, tenant: &str) -> Result<i64, sqlx::Error> {
        sqlx::query_scalar(
            "SELECT CAST(COALESCE(MAX(seq), 0) AS BIGINT) FROM feed WHERE tenant = $1",
        )
        .bind(tenant)
        .fetch_one(self.pool())
        .await
    }

    /// Whether the outcome of the tenant's event `id` is recorded (its feed entry, the
    /// advice and the deliveries are written together).
    pub async fn event_recorded(&self, tenant: &str, id: &str) -> Result<bool, sqlx::Error> {
        let found: Option<String> = sqlx::query_scalar(
            "SELECT id FROM feed WHERE tenant = $1 AND dedupe_key IN ($2, $3) LIMIT 1",
        )
        .bind(tenant)
        .bind(format!("event.assessed:{id}"))
        .bind(format!("event.failed:{id}"))
        .fetch_optional(self.pool())
        .await?;
        Ok(found.is_some())
    }

    /// Event jobs that succeeded or failed but whose outcome was not recorded (the
    /// process ended between the two): what the sweeper records.
    pub async fn events_to_record(&self) -> Result<Vec<String>, sqlx::Error> {
        sqlx::query_scalar(
            "SELECT j.id FROM jobs j WHERE j.kind = 'event' AND j.state IN ('succeeded', 'failed')
               AND NOT EXISTS (SELECT 1 FROM feed f WHERE f.tenant = j.tenant
                               AND (f.dedupe_key = 'event.assessed:' || j.id OR f.dedupe_key = 'event.failed:' || j.id))
             ORDER BY j.created_at LIMIT 100",
        )
        .fetch_all(self.pool())
        .await
    }
}
