//! Webhooks: a tenant's subscriptions, and the durable, signed delivery of its feed to
//! them. A feed entry and its deliveries are written in one transaction (the outbox);
//! a delivery loop in every worker process claims due deliveries under a lease, signs
//! them as the Standard Webhooks specification does, POSTs them, records each attempt,
//! and retries failures on a backoff schedule. A delivery whose worker died is claimed
//! again when its lease runs out; each attempt's end is fenced by its attempt number, so
//! a late writer changes nothing. docs/operations.md has the receiver's side.

pub mod deliver;
pub mod signing;
pub mod ssrf;

use std::time::Duration;

use serde::{Deserialize, Serialize};
use sqlx::Row;

use crate::service::store::{now_rfc3339, Backend, Store};

/// PostgreSQL notification channel: deliveries are due.
pub const CHANNEL: &str = "quakedrive_webhooks";

/// The event types a subscription can take.
pub const EVENT_TYPES: [&str; 2] = ["event.assessed", "event.failed"];

/// How deliveries are made.
#[derive(Debug, Clone)]
pub struct WebhookSettings {
    /// Waits after the first, second ... failed attempt; after the last, the delivery
    /// fails. Each wait gets ±20 % jitter.
    pub retry_schedule: Vec<Duration>,
    /// How long a receiver has to answer.
    pub timeout: Duration,
    /// Which addresses deliveries may reach.
    pub addresses: ssrf::AddressPolicy,
    /// How long a rotated secret keeps signing.
    pub rotation_grace: Duration,
}

impl Default for WebhookSettings {
    /// Svix's schedule (5 s, 5 min, 30 min, 2 h, 5 h, 10 h, 10 h: eight attempts over
    /// about 27 h), a 30 s timeout, public addresses only, a 24 h rotation grace.
    fn default() -> Self {
        WebhookSettings {
            retry_schedule: [5, 300, 1800, 7200, 18000, 36000, 36000]
                .map(Duration::from_secs)
                .to_vec(),
            timeout: Duration::from_secs(30),
            addresses: ssrf::AddressPolicy::default(),
            rotation_grace: Duration::from_secs(24 * 3600),
        }
    }
}

impl WebhookSettings {
    /// Parses `--webhook-retry-schedule` (`5s,5m,30m,2h`: numbers with ms, s, m or h).
    pub fn parse_schedule(text: &str) -> Result<Vec<Duration>, String> {
        text.split(',')
            .map(|item| {
                let item = item.trim();
                let split = item
                    .find(|c: char| !(c.is_ascii_digit() || c == '.'))
                    .unwrap_or(item.len());
                let (number, unit) = item.split_at(split);
                let value: f64 = number.parse().map_err(|_| {
                    format!("--webhook-retry-schedule: `{item}` is not a duration such as 500ms, 5s, 5m or 2h")
                })?;
                let seconds = match unit {
                    "ms" => value / 1000.0,
                    "s" | "" => value,
                    "m" => value * 60.0,
                    "h" => value * 3600.0,
                    _ => return Err(format!("--webhook-retry-schedule: unit `{unit}` of `{item}` is not ms, s, m or h")),
                };
                if !(seconds.is_finite() && seconds <= 7.0 * 86400.0) {
                    return Err(format!("--webhook-retry-schedule: `{item}` is out of range (up to 7 days)"));
                }
                Ok(Duration::from_secs_f64(seconds))
            })
            .collect()
    }
}

/// A subscription as listed (never its secret, which is shown on creation and rotation).
#[derive(Debug, Clone, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Subscription {
    /// Its id.
    pub id: String,
    /// Where deliveries are POSTed.
    pub url: String,
    /// What it is for.
    pub description: Option<String>,
    /// The event types delivered.
    pub events: Vec<String>,
    /// When it was created.
    pub created_at: String,
    /// Disabled after the receiver answered 410 Gone: nothing is delivered any more.
    pub disabled: bool,
}

/// One attempt of a delivery.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Attempt {
    /// 1, 2, ...
    pub attempt: i64,
    /// When it started.
    pub started_at: String,
    /// How long the receiver took [ms].
    pub duration_ms: i64,
    /// The receiver's status; 0 when there was no answer (refused, timed out, blocked).
    pub status: i64,
    /// The start of the receiver's answer (up to 4 KiB).
    pub response: Option<String>,
    /// What went wrong, when nothing was answered.
    pub error: Option<String>,
    /// `scheduled`, or `manual` for a redelivery asked for.
    pub trigger: String,
}

/// What a redelivery request found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Redelivery {
    /// The delivery is pending again, due now.
    Queued,
    /// An attempt is in flight: nothing changed.
    InFlight,
    /// No such delivery of this subscription and tenant.
    NotFound,
}

/// A delivery of one feed entry to one subscription.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Delivery {
    /// Its id.
    pub id: String,
    /// The feed entry: the `webhook-id` header.
    pub message_id: String,
    /// The event type.
    #[serde(rename = "type")]
    pub kind: String,
    /// `pending`, `in_flight`, `succeeded` or `failed` (retries exhausted, 410, or the
    /// subscription disabled).
    pub state: String,
    /// Attempts made.
    pub attempts: i64,
    /// The last status answered (0: no answer).
    pub last_status: Option<i64>,
    /// The last error.
    pub last_error: Option<String>,
    /// When it was written.
    pub created_at: String,
    /// When it ended.
    pub completed_at: Option<String>,
    /// Every attempt, oldest first.
    pub attempt_log: Vec<Attempt>,
}

fn subscription(r: &sqlx::any::AnyRow) -> Subscription {
    Subscription {
        id: r.get("id"),
        url: r.get("url"),
        description: r.get("description"),
        events: serde_json::from_str(&r.get::<String, _>("event_types")).unwrap_or_default(),
        created_at: r.get("created_at"),
        disabled: r.get::<i64, _>("disabled") != 0,
    }
}

/// A secret replaced by a rotation, signing until `expires_ms`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct OldSecret {
    pub secret: String,
    pub expires_ms: i64,
}

impl Store {
    /// Stores a subscription (URL and types already checked).
    pub async fn create_subscription(
        &self,
        tenant: &str,
        url: &str,
        description: Option<&str>,
        events: &[String],
        secret: &str,
    ) -> Result<Subscription, sqlx::Error> {
        let s = Subscription {
            id: format!("whsub_{}", uuid::Uuid::new_v4().simple()),
            url: url.to_owned(),
            description: description.map(str::to_owned),
            events: events.to_vec(),
            created_at: now_rfc3339(),
            disabled: false,
        };
        sqlx::query(
            "INSERT INTO webhook_subscriptions (id, tenant, url, description, event_types, secret, old_secrets, created_at)
             VALUES ($1, $2, $3, $4, $5, $6, '[]', $7)",
        )
        .bind(&s.id)
        .bind(tenant)
        .bind(&s.url)
        .bind(&s.description)
        .bind(serde_json::to_string(&s.events).unwrap_or_else(|_| "[]".into()))
        .bind(secret)
        .bind(&s.created_at)
        .execute(self.pool())
        .await?;
        Ok(s)
    }

    /// The tenant's subscriptions, oldest first.
    pub async fn subscriptions(&self, tenant: &str) -> Result<Vec<Subscription>, sqlx::Error> {
        let rows = sqlx::query(
            "SELECT * FROM webhook_subscriptions WHERE tenant = $1 ORDER BY created_at, id",
        )
        .bind(tenant)
        .fetch_all(self.pool())
        .await?;
        Ok(rows.iter().map(subscription).collect())
    }

    /// One of the tenant's subscriptions.
    pub async fn subscription(
        &self,
        tenant: &str,
        id: &str,
    ) -> Result<Option<Subscription>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM webhook_subscriptions WHERE tenant = $1 AND id = $2")
            .bind(tenant)
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        Ok(row.as_ref().map(subscription))
    }

    /// Deletes a subscription with its deliveries; false when there was none.
    pub async fn delete_subscription(&self, tenant: &str, id: &str) -> Result<bool, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        let found = sqlx::query(
            "UPDATE webhook_subscriptions SET disabled = 1 WHERE tenant = $1 AND id = $2",
        )
        .bind(tenant)
        .bind(id)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        if found == 0 {
            return Ok(false);
        }
        sqlx::query(
            "DELETE FROM webhook_attempts WHERE delivery_id IN (SELECT id FROM webhook_deliveries WHERE subscription_id = $1)",
        )
        .bind(id)
        .execute(&mut *tx)
        .await?;
        sqlx::query("DELETE FROM webhook_deliveries WHERE subscription_id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM webhook_subscriptions WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(true)
    }

    /// Replaces a subscription's secret by `secret`; the old one keeps signing for
    /// `grace` (at most 10 old secrets are kept). None when there is no such subscription.
    pub async fn rotate_secret(
        &self,
        tenant: &str,
        id: &str,
        secret: &str,
        grace: Duration,
    ) -> Result<Option<Subscription>, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        // A write first, so that SQLite takes its lock at once.
        let found =
            sqlx::query("UPDATE webhook_subscriptions SET url = url WHERE tenant = $1 AND id = $2")
                .bind(tenant)
                .bind(id)
                .execute(&mut *tx)
                .await?
                .rows_affected();
        if found == 0 {
            return Ok(None);
        }
        let row = sqlx::query(&format!(
            "SELECT secret, old_secrets, {now} AS now_ms FROM webhook_subscriptions WHERE id = $1",
            now = self.now_ms()
        ))
        .bind(id)
        .fetch_one(&mut *tx)
        .await?;
        let now_ms: i64 = row.get("now_ms");
        let mut old: Vec<OldSecret> =
            serde_json::from_str(&row.get::<String, _>("old_secrets")).unwrap_or_default();
        old.retain(|o| o.expires_ms > now_ms);
        old.push(OldSecret {
            secret: row.get("secret"),
            expires_ms: now_ms + grace.as_millis() as i64,
        });
        while old.len() > 10 {
            old.remove(0);
        }
        sqlx::query("UPDATE webhook_subscriptions SET secret = $2, old_secrets = $3 WHERE id = $1")
            .bind(id)
            .bind(secret)
            .bind(serde_json::to_string(&old).unwrap_or_else(|_| "[]".into()))
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        self.subscription(tenant, id).await
    }

    /// A page of a subscription's deliveries, newest first, with their attempts.
    pub async fn deliveries(
        &self,
        subscription: &str,
        limit: i64,
    ) -> Result<Vec<Delivery>, sqlx::Error> {
        let rows = sqlx::query(
            "SELECT d.*, f.type AS kind FROM webhook_deliveries d JOIN feed f ON f.id = d.feed_id
             WHERE d.subscription_id = $1 ORDER BY d.created_at DESC, d.id DESC LIMIT $2",
        )
        .bind(subscription)
        .bind(limit)
        .fetch_all(self.pool())
        .await?;
        let mut out = Vec::with_capacity(rows.len());
        for r in rows {
            let id: String = r.get("id");
            let attempts = sqlx::query(
                "SELECT * FROM webhook_attempts WHERE delivery_id = $1 ORDER BY attempt",
            )
            .bind(&id)
            .fetch_all(self.pool())
            .await?
            .iter()
            .map(|a| Attempt {
                attempt: a.get("attempt"),
                started_at: a.get("started_at"),
                duration_ms: a.get("duration_ms"),
                status: a.get("status"),
                response: a.get("response"),
                error: a.get("error"),
                trigger: a.get("trigger"),
            })
            .collect();
            out.push(Delivery {
                id,
                message_id: r.get("feed_id"),
                kind: r.get("kind"),
                state: r.get("state"),
                attempts: r.get("attempts"),
                last_status: r.get("last_status"),
                last_error: r.get("last_error"),
                created_at: r.get("created_at"),
                completed_at: r.get("completed_at"),
                attempt_log: attempts,
            });
        }
        Ok(out)
    }

    /// Asks for a delivery to be made again now (whatever its state): its next attempt
    /// is `manual`; unless an attempt is in flight, or the tenant has no such delivery.
    pub async fn redeliver(
        &self,
        tenant: &str,
        subscription: &str,
        delivery: &str,
    ) -> Result<Redelivery, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        let done = sqlx::query(&format!(
            "UPDATE webhook_deliveries SET state = 'pending', next_attempt_ms = {now}, lease_expires_ms = NULL,
                 completed_at = NULL, manual = 1
             WHERE tenant = $1 AND subscription_id = $2 AND id = $3 AND state <> 'in_flight'",
            now = self.now_ms()
        ))
        .bind(tenant)
        .bind(subscription)
        .bind(delivery)
        .execute(&mut *tx)
        .await?;
        let outcome = if done.rows_affected() == 1 {
            self.notify(&mut *tx, CHANNEL, "").await?;
            Redelivery::Queued
        } else {
            let exists: Option<String> = sqlx::query_scalar(
                "SELECT id FROM webhook_deliveries WHERE tenant = $1 AND subscription_id = $2 AND id = $3",
            )
            .bind(tenant)
            .bind(subscription)
            .bind(delivery)
            .fetch_optional(&mut *tx)
            .await?;
            if exists.is_some() {
                Redelivery::InFlight
            } else {
                Redelivery::NotFound
            }
        };
        tx.commit().await?;
        Ok(outcome)
    }

    /// The database clock [ms since 1970].
    pub async fn clock_ms(&self) -> Result<i64, sqlx::Error> {
        sqlx::query_scalar(&format!("SELECT {}", self.now_ms()))
            .fetch_one(self.pool())
            .await
    }

    /// Claims up to `limit` due deliveries for `lease_ms`: pending ones whose time
    /// came, and in-flight ones whose worker's lease ran out.
    pub(crate) async fn claim_deliveries(
        &self,
        lease_ms: i64,
        limit: i64,
    ) -> Result<Vec<deliver::Claimed>, sqlx::Error> {
        let lock = match self.backend() {
            Backend::Sqlite => "",
            Backend::Postgres => "FOR UPDATE SKIP LOCKED",
        };
        let sql = format!(
            "UPDATE webhook_deliveries SET state = 'in_flight', attempts = attempts + 1,
                 lease_expires_ms = {now} + $1
             WHERE id IN (
                 SELECT id FROM webhook_deliveries
                 WHERE (state = 'pending' AND next_attempt_ms <= {now})
                    OR (state = 'in_flight' AND lease_expires_ms < {now})
                 ORDER BY next_attempt_ms LIMIT $2 {lock})
             RETURNING id, feed_id, subscription_id, attempts, manual",
            now = self.now_ms()
        );
        let rows = sqlx::query(&sql)
            .bind(lease_ms)
            .bind(limit)
            .fetch_all(self.pool())
            .await?;
        Ok(rows
            .iter()
            .map(|r| deliver::Claimed {
                id: r.get("id"),
                feed_id: r.get("feed_id"),
                subscription_id: r.get("subscription_id"),
                attempt: r.get("attempts"),
                manual: r.get::<i64, _>("manual") != 0,
            })
            .collect())
    }
}
