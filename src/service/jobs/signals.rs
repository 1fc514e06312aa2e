//! PostgreSQL notifications (`LISTEN`/`NOTIFY`) turned into this process's wake-ups:
//! new work wakes an idle worker, a stopped job stops its shards here, a change reaches
//! the event streams. Notifications are an optimisation over polling, never the only
//! path: a lost connection loses notifications, so idle workers still poll slowly and
//! the heartbeat looks for cancelled jobs.

use std::sync::Arc;
use std::time::Duration;

use sqlx::postgres::PgListener;

use super::queue::channel;
use super::worker::Shared;

/// Listens on `url` until the process ends; reconnects after failures.
pub async fn listen(shared: Arc<Shared>, url: String) {
    loop {
        match listen_once(&shared, &url).await {
            Ok(()) => {}
            Err(e) => tracing::warn!(error = %e, "database notifications lost; reconnecting"),
        }
        // Whatever was announced meanwhile: look.
        shared.wake.notify_one();
        tokio::time::sleep(Duration::from_secs(1)).await;
    }
}

async fn listen_once(shared: &Shared, url: &str) -> Result<(), sqlx::Error> {
    let url = crate::service::store::with_application_name(url);
    let mut listener = PgListener::connect(&url).await?;
    listener
        .listen_all([
            channel::WORK,
            channel::STOP,
            channel::CHANGE,
            crate::service::webhooks::CHANNEL,
        ])
        .await?;
    tracing::debug!("listening for database notifications");
    loop {
        // `None`: the connection was lost and re-established; notifications in between
        // are gone.
        let Some(n) = listener.try_recv().await? else {
            shared.wake.notify_one();
            continue;
        };
        match n.channel() {
            channel::WORK => {
                shared.wake.notify_one();
            }
            channel::STOP => shared.running.stop_job(n.payload()),
            crate::service::webhooks::CHANNEL => shared.webhook_wake.notify_one(),
            _ => {
                let _ = shared.changes.send(n.payload().to_owned());
            }
        }
    }
}
