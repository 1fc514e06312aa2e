//! The networked service: an axum HTTP API over a durable job queue in SQLite or
//! PostgreSQL, and workers running the solver on a pool of their own.
//!
//! Ground motions, bridges, deck responses and custom vehicles are uploaded and stored (the
//! arrays compressed); simulations and studies on them or on the bundled example are
//! queued in shards, run and their summaries and time histories stored. Jobs are in the
//! database before `202 Accepted` is sent. One process does everything on the embedded
//! database (`--role all`); on PostgreSQL any number of API and worker processes share
//! one database, workers holding shards under leases (see [`queue`]), so a killed worker's
//! shards run elsewhere. A shutdown lets running shards finish within a grace period.
//! docs/service.md and docs/deploy.md have the whole story.

pub mod http;
pub mod jobs;
pub mod metrics;
pub mod store;
pub mod webhooks;

// The paths other crates (tests, benches) and the CLI use.
pub use http::{api, auth, error, keys, openapi, request};
pub use jobs::{queue, worker};
pub use store::{embedded, inputs};

use std::net::SocketAddr;
use std::sync::atomic::AtomicUsize;
use std::sync::Arc;

use tokio::sync::{watch, Notify};

use crate::example::example_field;
use api::router;
use http::state::ApiState;
use store::{Database, Store};
use worker::Shared;

/// What a process of the service does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    /// Accepts and reads (the HTTP API); runs no jobs.
    Api,
    /// Claims and runs jobs; serves only health and metrics over HTTP.
    Worker,
    /// Both: the single-process default.
    All,
}

impl Role {
    /// As written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Role::Api => "api",
            Role::Worker => "worker",
            Role::All => "all",
        }
    }
}

/// How the service runs.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Address to listen on.
    pub listen: SocketAddr,
    /// Where the data lives: the embedded SQLite database's directory, or a URL.
    pub database: Database,
    /// Concurrent jobs.
    pub workers: usize,
    /// Most queued jobs before submissions get 503.
    pub queue_depth: u64,
    /// Largest request body (uploads) [bytes].
    pub upload_limit_bytes: usize,
    /// Development mode: requests without an API key act as tenant `anonymous`
    /// (only on a loopback address).
    pub allow_anonymous: bool,
    /// Origins browser dashboards may call from (CORS).
    pub cors_origins: Vec<String>,
    /// Longest time to produce a response [s].
    pub request_timeout_s: u64,
    /// Requests handled at once before answering 503.
    pub max_requests: usize,
    /// Header timeout and open connections.
    pub connections: http::serve::ConnectionLimits,
    /// Slowest average rate of an upload's body after the first 5 s [bytes/s] (0: any).
    pub min_upload_bytes_per_s: u64,
    /// Uploads parsed at once before answering 503.
    pub max_uploads: usize,
    /// On SIGTERM or Ctrl-C, how long running jobs may take to finish before they are
    /// interrupted and queued again [s].
    pub shutdown_grace_s: u64,
    /// What this process does.
    pub role: Role,
    /// How long a worker holds a shard without renewing its lease [s].
    pub lease_s: f64,
    /// Starts of a shard after which a lost worker or a store failure fails the job.
    pub max_attempts: u32,
    /// Runs per shard of a study (0: chosen from the study's size).
    pub shard_runs: usize,
    /// How often idle workers look for work without a notification [s].
    pub poll_s: f64,
    /// Connections to PostgreSQL this process may hold (default 16), besides the one
    /// listening for notifications.
    pub db_max_connections: Option<u32>,
    /// Instruction set of the batch solver (`None`: the scalar solver for every run).
    pub simd: Option<crate::sim::SimdLevel>,
    /// How webhooks are delivered.
    pub webhooks: webhooks::WebhookSettings,
}

/// The batch solver's instruction set from `--simd`: `auto` is the widest this CPU has;
/// a named one it lacks is an error rather than a silent fallback.
pub fn simd_choice(name: &str) -> Result<Option<crate::sim::SimdLevel>, String> {
    use crate::sim::SimdLevel;
    match name {
        "auto" => Ok(SimdLevel::best()),
        "off" => Ok(None),
        other => {
            let level =
                SimdLevel::from_name(other).map_err(|e| format!("--simd: {e}, auto or off"))?;
            if SimdLevel::available().contains(&level) {
                Ok(Some(level))
            } else {
                Err(format!(
                    "--simd {other}: this CPU does not have it; give auto or off"
                ))
            }
        }
    }
}

/// What a process starting on a full disk says: it serves what is stored instead of not
/// starting at all.
const DISK_FULL_AT_START: &str = "the database's disk is full: serving reads; writes answer \
    507 Insufficient Storage, and jobs wait, until space is freed";

/// Runs the service until Ctrl-C or SIGTERM, then shuts down gracefully: stops taking
/// requests and claiming jobs, gives running jobs the grace period to finish, interrupts
/// and re-queues those still running after it, and returns.
pub async fn run(settings: Settings) -> Result<(), String> {
    if settings.allow_anonymous && !settings.listen.ip().is_loopback() {
        return Err(format!(
            "--allow-anonymous is a development mode for a loopback address; {} is not one: \
             create API keys with `quakedrive keys create` instead",
            settings.listen
        ));
    }
    let store = Store::open_with_pool(&settings.database, settings.db_max_connections).await?;
    let postgres_url = match (&settings.database, store.backend()) {
        (Database::Url(url), store::Backend::Postgres) => Some(url.clone()),
        _ => None,
    };
    if postgres_url.is_none() && settings.role != Role::All {
        return Err(format!(
            "--role {} needs PostgreSQL (--database-url postgres://...): the embedded SQLite \
             database serves one process, which is both API and worker (--role all)",
            settings.role.name()
        ));
    }
    if postgres_url.is_none() {
        // The embedded database has one process, this one: what the last one left
        // running runs again now, without waiting for the leases to expire.
        let released = match store.release_all_running().await {
            Ok(released) => released,
            Err(e) if store::is_disk_full(&e) => {
                tracing::warn!("{DISK_FULL_AT_START}");
                0
            }
            Err(e) => return Err(e.to_string()),
        };
        if released > 0 {
            tracing::info!(
                released,
                "shards left running by the previous process are queued again"
            );
        }
    }
    if !(settings.lease_s >= 0.5 && settings.lease_s.is_finite()) {
        return Err(format!(
            "--lease-s {}: give at least 0.5 s (default 30)",
            settings.lease_s
        ));
    }
    if let Err(e) = embedded::ensure(&store).await {
        tracing::warn!(error = %e, "the embedded default viaduct could not be stored; jobs on the field \"viaduct\" will fail");
    }
    let identity = worker::WorkerIdentity::new(
        (settings.lease_s * 1000.0) as i64,
        i64::from(settings.max_attempts.max(1)),
        std::time::Duration::from_secs_f64(settings.poll_s.clamp(0.05, 60.0)),
        settings.workers,
    );
    let runs_jobs = settings.role != Role::Api;
    let example = Arc::new(
        tokio::task::spawn_blocking(example_field)
            .await
            .map_err(|e| e.to_string())?,
    );
    let shared = Arc::new(Shared {
        store,
        example,
        wake: Notify::new(),
        alive: AtomicUsize::new(0),
        fields: inputs::FieldCache::default(),
        changes: tokio::sync::broadcast::channel(1024).0,
        metrics: metrics::Metrics::default(),
        solver: jobs::solver_pool::SolverPool::new(
            if runs_jobs { settings.workers } else { 1 },
            settings.simd,
        )?,
        identity,
        running: worker::Running::default(),
        studies: jobs::kinds::study::StudyCache::default(),
        webhooks: settings.webhooks.clone(),
        webhook_wake: Notify::new(),
    });
    if runs_jobs {
        match shared.identity.register(&shared.store).await {
            Ok(()) => {}
            // Its heartbeat registers it once there is space.
            Err(e) if store::is_disk_full(&e) => tracing::warn!("{DISK_FULL_AT_START}"),
            Err(e) => return Err(format!("registering the worker: {e}")),
        }
    }
    if let Some(url) = postgres_url {
        tokio::spawn(jobs::signals::listen(shared.clone(), url));
    }
    // Before any job can start and before the address is announced: a SIGTERM sent by
    // whoever read it (a test, systemd, Kubernetes) must find the graceful handler.
    let shutdown =
        shutdown_signal().map_err(|e| format!("cannot handle SIGTERM and Ctrl-C: {e}"))?;
    // Two stages of shutdown: `draining` stops the claiming of jobs, `interrupt` stops
    // the running ones (which are then queued again).
    let (draining_tx, draining) = watch::channel(false);
    let (interrupt_tx, interrupt) = watch::channel(false);
    let workers: Vec<_> = (0..if runs_jobs {
        settings.workers.max(1)
    } else {
        0
    })
        .map(|_| {
            tokio::spawn(worker::worker(
                shared.clone(),
                draining.clone(),
                interrupt.clone(),
            ))
        })
        .collect();
    let heartbeat = runs_jobs.then(|| tokio::spawn(worker::heartbeat(shared.clone())));
    let deliveries =
        runs_jobs.then(|| tokio::spawn(webhooks::deliver::run(shared.clone(), draining.clone())));
    let listener = tokio::net::TcpListener::bind(settings.listen)
        .await
        .map_err(|e| format!("cannot listen on {}: {e}", settings.listen))?;
    let address = listener.local_addr().map_err(|e| e.to_string())?;
    // The first line on stdout says where to connect (tests and scripts read it).
    println!("listening on http://{address}");
    tracing::info!(%address, role = settings.role.name(), worker = %shared.identity.id,
        database = %settings.database.describe(), "quakedrive serving");
    let app = router(ApiState {
        shared: shared.clone(),
        queue_depth: settings.queue_depth,
        upload_limit_bytes: settings.upload_limit_bytes,
        anonymous: settings.allow_anonymous,
        cors_origins: cors_origins(&settings.cors_origins)?,
        request_timeout: std::time::Duration::from_secs(settings.request_timeout_s.max(1)),
        max_requests: settings.max_requests,
        max_uploads: settings.max_uploads,
        min_upload_bytes_per_s: settings.min_upload_bytes_per_s,
        shard_runs: settings.shard_runs,
        role: settings.role,
    });
    let mut server_draining = draining.clone();
    let connections = settings.connections;
    let server = tokio::spawn(http::serve::serve(listener, app, connections, async move {
        let _ = server_draining.wait_for(|d| *d).await;
    }));
    shutdown.await;
    let grace = std::time::Duration::from_secs(settings.shutdown_grace_s);
    tracing::info!(
        grace_s = settings.shutdown_grace_s,
        "shutting down: no new requests or jobs; running jobs may finish within the grace period"
    );
    let _ = draining_tx.send(true);
    let mut all_workers = std::pin::pin!(futures_util::future::join_all(workers));
    if tokio::time::timeout(grace, &mut all_workers).await.is_err() {
        tracing::info!("grace period over: running shards are interrupted and queued again");
        let _ = interrupt_tx.send(true);
        shared.running.stop_all();
        all_workers.await;
    }
    if let Some(deliveries) = deliveries {
        // An attempt cut off here is claimed again when its lease runs out.
        let _ = tokio::time::timeout(std::time::Duration::from_secs(2), deliveries).await;
    }
    if let Some(heartbeat) = heartbeat {
        heartbeat.abort();
        if let Err(e) = shared.store.unregister_worker(&shared.identity.id).await {
            tracing::warn!(error = %e, "unregistering the worker failed");
        }
    }
    // Open connections (event streams of jobs that will not end now) are not waited for.
    let _ = tokio::time::timeout(std::time::Duration::from_secs(1), server).await;
    tracing::info!("stopped");
    Ok(())
}

fn cors_origins(origins: &[String]) -> Result<Vec<axum::http::HeaderValue>, String> {
    origins
        .iter()
        .map(|o| {
            axum::http::HeaderValue::from_str(o)
                .map_err(|_| format!("--cors-origin `{o}` is not a valid origin"))
        })
        .collect()
}

/// Creates an API key for `tenant` in `database` and returns it.
pub async fn create_key(database: &Database, new: &auth::NewKey) -> Result<String, String> {
    let store = Store::open(database).await?;
    store
        .create_key(new)
        .await
        .map(|(key, _)| key)
        .map_err(|e| e.to_string())
}

/// Every key of the service's database (`quakedrive keys list`), oldest first.
pub async fn list_keys(database: &Database) -> Result<Vec<auth::KeyInfo>, String> {
    let store = Store::open(database).await?;
    let mut all = Vec::new();
    loop {
        let after = all.last().map(|k: &auth::KeyInfo| k.id.clone());
        let page = store
            .list_keys(after.as_deref(), http::paging::MAX_LIMIT)
            .await
            .map_err(|e| e.to_string())?;
        let full = page.len() as i64 == http::paging::MAX_LIMIT;
        all.extend(page);
        if !full {
            return Ok(all);
        }
    }
}

/// Revokes the key `id` (`quakedrive keys revoke`): refused from the next request on.
pub async fn revoke_key(database: &Database, id: &str) -> Result<auth::KeyInfo, String> {
    let store = Store::open(database).await?;
    store
        .revoke_key(id)
        .await
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("no key {id} (`quakedrive keys list` shows the ids)"))
}

/// Installs the handlers of SIGTERM and Ctrl-C (SIGINT) now, so that a signal from this
/// moment on means a graceful shutdown rather than the default immediate exit; the future
/// completes on the first of them.
fn shutdown_signal() -> std::io::Result<impl std::future::Future<Output = ()>> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut terminate = signal(SignalKind::terminate())?;
        let mut interrupt = signal(SignalKind::interrupt())?;
        Ok(async move {
            tokio::select! {
                _ = terminate.recv() => {}
                _ = interrupt.recv() => {}
            }
        })
    }
    #[cfg(not(unix))]
    {
        Ok(async {
            let _ = tokio::signal::ctrl_c().await;
        })
    }
}

#[cfg(test)]
mod tests {
    use super::simd_choice;
    use crate::sim::SimdLevel;

    #[test]
    fn the_simd_choice_is_the_cpus_or_a_clear_error() {
        assert_eq!(simd_choice("auto"), Ok(SimdLevel::best()));
        assert_eq!(simd_choice("off"), Ok(None));
        for level in SimdLevel::available() {
            assert_eq!(simd_choice(level.name()), Ok(Some(level)));
        }
        let unknown = simd_choice("sse9").unwrap_err();
        assert!(
            unknown.contains("--simd") && unknown.contains("avx512") && unknown.contains("off")
        );
        for lacking in [SimdLevel::Avx2, SimdLevel::Avx512, SimdLevel::Neon] {
            if !SimdLevel::available().contains(&lacking) {
                let e = simd_choice(lacking.name()).unwrap_err();
                assert!(e.contains("does not have it"), "{e}");
            }
        }
    }
}
