//! The delivery loop: claim due deliveries, sign, POST, record the attempt, schedule the
//! next one. Never holds a transaction across the HTTP call.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use sqlx::Row;
use tokio::sync::watch;

use super::signing::{secret_key, sign};
use super::ssrf::{check_url, AddressPolicy};
use super::{OldSecret, WebhookSettings};
use crate::service::store::now_rfc3339;
use crate::service::worker::Shared;

/// A delivery claimed for one attempt.
#[derive(Debug, Clone)]
pub(crate) struct Claimed {
    pub id: String,
    pub feed_id: String,
    pub subscription_id: String,
    /// The number of this attempt (1 for the first).
    pub attempt: i64,
    /// Asked for by hand: not rescheduled when it fails.
    pub manual: bool,
}

/// Most deliveries in flight per process.
const BATCH: i64 = 16;
/// Most bytes of a receiver's answer kept in the attempt log.
const RESPONSE_EXCERPT: usize = 4096;

/// Resolves names for deliveries and drops every address the policy refuses, so the
/// connection goes only where the check said (no window to re-point the name).
struct FilteringResolver(AddressPolicy);

impl reqwest::dns::Resolve for FilteringResolver {
    fn resolve(&self, name: reqwest::dns::Name) -> reqwest::dns::Resolving {
        let policy = self.0.clone();
        Box::pin(async move {
            let host = name.as_str().to_owned();
            let found: Vec<SocketAddr> =
                tokio::net::lookup_host((host.as_str(), 0)).await?.collect();
            let allowed: Vec<SocketAddr> = found
                .iter()
                .copied()
                .filter(|a| policy.allows(a.ip()))
                .collect();
            if allowed.is_empty() {
                return Err(format!(
                    "blocked: {host} resolves only to private, loopback or reserved addresses ({}), which deliveries may reach only when the server allows it (--webhook-allow-cidr)",
                    found.iter().map(|a| a.ip().to_string()).collect::<Vec<_>>().join(", ")
                )
                .into());
            }
            Ok(Box::new(allowed.into_iter()) as reqwest::dns::Addrs)
        })
    }
}

/// The HTTP client of deliveries: no redirects (a 3xx is a failure), no proxy, the
/// settings' timeout, names resolved through the address policy.
pub fn client(settings: &WebhookSettings) -> Result<reqwest::Client, String> {
    reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .no_proxy()
        .timeout(settings.timeout)
        .connect_timeout(settings.timeout.min(Duration::from_secs(10)))
        .user_agent(concat!("quakedrive-webhooks/", env!("CARGO_PKG_VERSION")))
        .dns_resolver(Arc::new(FilteringResolver(settings.addresses.clone())))
        .build()
        .map_err(|e| format!("the webhook HTTP client: {e}"))
}

/// Delivers until `draining` turns true.
pub async fn run(shared: Arc<Shared>, mut draining: watch::Receiver<bool>) {
    let settings = shared.webhooks.clone();
    let client = match client(&settings) {
        Ok(c) => c,
        Err(e) => {
            tracing::error!(error = %e, "webhooks will not be delivered by this process");
            return;
        }
    };
    let lease_ms = (settings.timeout + Duration::from_secs(30)).as_millis() as i64;
    loop {
        if *draining.borrow() {
            break;
        }
        match shared.store.claim_deliveries(lease_ms, BATCH).await {
            Ok(claimed) if !claimed.is_empty() => {
                futures_util::future::join_all(
                    claimed
                        .into_iter()
                        .map(|c| deliver_one(&shared, &client, &settings, c)),
                )
                .await;
            }
            Ok(_) => {
                tokio::select! {
                    _ = shared.webhook_wake.notified() => {}
                    // Retries come due without a notification.
                    _ = tokio::time::sleep(poll_interval(&settings)) => {}
                    _ = draining.changed() => {}
                }
            }
            Err(e) => {
                tracing::warn!(error = %e, "claiming webhook deliveries failed");
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }
    }
}

/// Looks for due retries this often: a second, or the shortest wait of the schedule.
fn poll_interval(settings: &WebhookSettings) -> Duration {
    let shortest = settings
        .retry_schedule
        .iter()
        .copied()
        .min()
        .unwrap_or(Duration::from_secs(1));
    shortest.clamp(Duration::from_millis(20), Duration::from_secs(1))
}

/// What one attempt came to.
struct Answer {
    status: i64,
    response: Option<String>,
    error: Option<String>,
    retry_after: Option<Duration>,
}

async fn deliver_one(
    shared: &Shared,
    client: &reqwest::Client,
    settings: &WebhookSettings,
    claimed: Claimed,
) {
    let store = &shared.store;
    let loaded = async {
        let feed = sqlx::query("SELECT type, payload FROM feed WHERE id = $1")
            .bind(&claimed.feed_id)
            .fetch_one(store.pool())
            .await?;
        let sub = sqlx::query(
            "SELECT url, secret, old_secrets, disabled FROM webhook_subscriptions WHERE id = $1",
        )
        .bind(&claimed.subscription_id)
        .fetch_optional(store.pool())
        .await?;
        let now_ms = store.clock_ms().await?;
        Ok::<_, sqlx::Error>((feed, sub, now_ms))
    }
    .await;
    let (feed, sub, now_ms) = match loaded {
        Ok(l) => l,
        Err(e) => {
            // The lease runs out and the delivery is claimed again.
            tracing::warn!(delivery = %claimed.id, error = %e, "loading a delivery failed");
            return;
        }
    };
    let Some(sub) = sub.filter(|s| s.get::<i64, _>("disabled") == 0) else {
        finish(
            shared,
            &claimed,
            Final::Failed,
            &no_answer("the subscription is disabled or deleted"),
            settings,
        )
        .await;
        return;
    };
    let payload: String = feed.get("payload");
    let url: String = sub.get("url");
    let mut secrets = vec![sub.get::<String, _>("secret")];
    let old: Vec<OldSecret> =
        serde_json::from_str(&sub.get::<String, _>("old_secrets")).unwrap_or_default();
    secrets.extend(
        old.into_iter()
            .filter(|o| o.expires_ms > now_ms)
            .map(|o| o.secret),
    );
    let timestamp = now_ms.div_euclid(1000);
    let signatures: Vec<String> = secrets
        .iter()
        .filter_map(|s| secret_key(s).ok())
        .map(|key| sign(&key, &claimed.feed_id, timestamp, payload.as_bytes()))
        .collect();
    let started_at = now_rfc3339();
    let started = Instant::now();
    let answer = match check_url(&url, &settings.addresses) {
        Err(e) => no_answer(&format!("blocked: {e}")),
        Ok(parsed) => {
            let sent = client
                .post(parsed)
                .header("content-type", "application/json")
                .header("webhook-id", &claimed.feed_id)
                .header("webhook-timestamp", timestamp.to_string())
                .header("webhook-signature", signatures.join(" "))
                .body(payload)
                .send()
                .await;
            match sent {
                Ok(response) => answered(response).await,
                Err(e) => no_answer(&describe(&e)),
            }
        }
    };
    let duration_ms = started.elapsed().as_millis() as i64;
    let recorded = sqlx::query(
        "INSERT INTO webhook_attempts (delivery_id, attempt, started_at, duration_ms, status, response, error, trigger)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT (delivery_id, attempt) DO NOTHING",
    )
    .bind(&claimed.id)
    .bind(claimed.attempt)
    .bind(&started_at)
    .bind(duration_ms)
    .bind(answer.status)
    .bind(&answer.response)
    .bind(&answer.error)
    .bind(if claimed.manual { "manual" } else { "scheduled" })
    .execute(store.pool())
    .await;
    if let Err(e) = recorded {
        tracing::warn!(delivery = %claimed.id, error = %e, "recording a webhook attempt failed");
    }
    let outcome = match answer.status {
        200..=299 => Final::Succeeded,
        410 => Final::Gone,
        _ if claimed.manual => Final::Failed,
        _ => match settings.retry_schedule.get(claimed.attempt as usize - 1) {
            None => Final::Failed,
            Some(&base) => {
                let wait = match answer.retry_after {
                    Some(asked) => asked.clamp(base, base * 2),
                    None => jitter(base),
                };
                Final::Retry(wait)
            }
        },
    };
    tracing::info!(delivery = %claimed.id, attempt = claimed.attempt, status = answer.status,
        error = answer.error.as_deref().unwrap_or(""), outcome = ?outcome, "webhook attempt");
    finish(shared, &claimed, outcome, &answer, settings).await;
}

#[derive(Debug)]
enum Final {
    Succeeded,
    Failed,
    /// 410 Gone: the receiver asks for no more deliveries.
    Gone,
    Retry(Duration),
}

/// Ends the attempt: fenced by its number, so a late writer whose lease ran out (and
/// whose delivery another worker claimed) changes nothing.
async fn finish(
    shared: &Shared,
    claimed: &Claimed,
    outcome: Final,
    answer: &Answer,
    _settings: &WebhookSettings,
) {
    let store = &shared.store;
    let (state, next_ms) = match outcome {
        Final::Succeeded => ("succeeded", 0),
        Final::Failed | Final::Gone => ("failed", 0),
        Final::Retry(wait) => ("pending", wait.as_millis() as i64),
    };
    let done_at = (state != "pending").then(now_rfc3339);
    let sql = format!(
        "UPDATE webhook_deliveries SET state = $3, next_attempt_ms = {now} + $4, lease_expires_ms = NULL,
             last_status = $5, last_error = $6, completed_at = $7, manual = 0
         WHERE id = $1 AND attempts = $2 AND state = 'in_flight'",
        now = store.now_ms()
    );
    let updated = sqlx::query(&sql)
        .bind(&claimed.id)
        .bind(claimed.attempt)
        .bind(state)
        .bind(next_ms)
        .bind(answer.status)
        .bind(&answer.error)
        .bind(done_at)
        .execute(store.pool())
        .await;
    if let Err(e) = updated {
        tracing::warn!(delivery = %claimed.id, error = %e, "ending a webhook attempt failed; its lease runs out and it is tried again");
    }
    if matches!(outcome, Final::Gone) {
        let disabled = sqlx::query("UPDATE webhook_subscriptions SET disabled = 1 WHERE id = $1")
            .bind(&claimed.subscription_id)
            .execute(store.pool())
            .await;
        if let Err(e) = disabled {
            tracing::warn!(subscription = %claimed.subscription_id, error = %e, "disabling a subscription failed");
        }
    }
}

fn no_answer(error: &str) -> Answer {
    Answer {
        status: 0,
        response: None,
        error: Some(error.to_owned()),
        retry_after: None,
    }
}

async fn answered(mut response: reqwest::Response) -> Answer {
    let status = i64::from(response.status().as_u16());
    let retry_after = response
        .headers()
        .get("retry-after")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok())
        .map(Duration::from_secs);
    let mut excerpt = Vec::new();
    while excerpt.len() < RESPONSE_EXCERPT {
        match response.chunk().await {
            Ok(Some(chunk)) => excerpt.extend_from_slice(&chunk),
            _ => break,
        }
    }
    excerpt.truncate(RESPONSE_EXCERPT);
    Answer {
        status,
        response: Some(String::from_utf8_lossy(&excerpt).replace('\0', "")),
        error: None,
        retry_after,
    }
}

/// A transport error in words (reqwest's own text names the cause several levels down).
fn describe(e: &reqwest::Error) -> String {
    let kind = if e.is_timeout() {
        "timed out"
    } else if e.is_connect() {
        "could not connect"
    } else {
        "request failed"
    };
    let mut text = format!("{kind}: {e}");
    let mut source = std::error::Error::source(e);
    while let Some(s) = source {
        text.push_str(&format!(": {s}"));
        source = s.source();
    }
    text
}

/// ±20 % around `base`, so that many failed deliveries do not all retry at once.
fn jitter(base: Duration) -> Duration {
    let mut byte = [0u8; 2];
    let r = if getrandom::getrandom(&mut byte).is_ok() {
        f64::from(u16::from_le_bytes(byte)) / f64::from(u16::MAX)
    } else {
        0.5
    };
    base.mul_f64(0.8 + 0.4 * r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_stays_within_a_fifth() {
        for _ in 0..1000 {
            let j = jitter(Duration::from_secs(100)).as_secs_f64();
            assert!((80.0..=120.0).contains(&j), "{j}");
        }
    }

    #[test]
    fn schedules_parse() {
        assert_eq!(
            WebhookSettings::parse_schedule("5ms,2s,1m,1h").unwrap(),
            vec![
                Duration::from_millis(5),
                Duration::from_secs(2),
                Duration::from_secs(60),
                Duration::from_secs(3600)
            ]
        );
        assert!(WebhookSettings::parse_schedule("5d").is_err());
        assert!(WebhookSettings::parse_schedule("x").is_err());
    }
}
