//! The networked service: an axum HTTP API over a durable job queue in SQLite or
//! PostgreSQL, with workers inside the process running the solver on a pool of their own.
//!
//! Ground motions, bridges, deck responses and custom vehicles are uploaded and stored (the
//! arrays compressed); simulation jobs on them or on the bundled example are queued, run
//! and their summaries and time histories stored. Jobs are in the database before `202
//! Accepted` is sent; jobs left running by a crash run again on the next start; a shutdown
//! lets running jobs finish within a grace period. docs/service.md has the whole story.

pub mod api;
pub mod arrays;
pub mod auth;
pub mod bridges;
pub mod error;
pub mod inputs;
pub mod metrics;
pub mod openapi;
pub mod request;
pub mod solver_pool;
pub mod store;
pub mod studies;
pub mod uploads;
pub mod vehicles;
pub mod worker;

use std::net::SocketAddr;
use std::sync::atomic::AtomicUsize;
use std::sync::Arc;

use tokio::sync::{watch, Notify};

use crate::example::example_field;
use api::{router, ApiState};
use store::{Database, Store};
use worker::Shared;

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
    /// Uploads parsed at once before answering 503.
    pub max_uploads: usize,
    /// On SIGTERM or Ctrl-C, how long running jobs may take to finish before they are
    /// interrupted and queued again [s].
    pub shutdown_grace_s: u64,
}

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
    let store = Store::open(&settings.database).await?;
    let requeued = store.requeue_running().await.map_err(|e| e.to_string())?;
    if requeued > 0 {
        tracing::info!(
            requeued,
            "jobs left running by the previous process are queued again"
        );
    }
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
        solver: solver_pool::SolverPool::new(settings.workers)?,
    });
    // Two stages of shutdown: `draining` stops the claiming of jobs, `interrupt` stops
    // the running ones (which are then queued again).
    let (draining_tx, draining) = watch::channel(false);
    let (interrupt_tx, interrupt) = watch::channel(false);
    let workers: Vec<_> = (0..settings.workers.max(1))
        .map(|_| {
            tokio::spawn(worker::worker(
                shared.clone(),
                draining.clone(),
                interrupt.clone(),
            ))
        })
        .collect();
    let listener = tokio::net::TcpListener::bind(settings.listen)
        .await
        .map_err(|e| format!("cannot listen on {}: {e}", settings.listen))?;
    let address = listener.local_addr().map_err(|e| e.to_string())?;
    // The first line on stdout says where to connect (tests and scripts read it).
    println!("listening on http://{address}");
    tracing::info!(%address, database = %settings.database.describe(), "quakedrive serving");
    let app = router(ApiState {
        shared,
        queue_depth: settings.queue_depth,
        upload_limit_bytes: settings.upload_limit_bytes,
        anonymous: settings.allow_anonymous,
        cors_origins: cors_origins(&settings.cors_origins)?,
        request_timeout: std::time::Duration::from_secs(settings.request_timeout_s.max(1)),
        max_requests: settings.max_requests,
        max_uploads: settings.max_uploads,
    });
    let mut server_draining = draining.clone();
    let server = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                let _ = server_draining.wait_for(|d| *d).await;
            })
            .await
    });
    shutdown_signal().await;
    let grace = std::time::Duration::from_secs(settings.shutdown_grace_s);
    tracing::info!(
        grace_s = settings.shutdown_grace_s,
        "shutting down: no new requests or jobs; running jobs may finish within the grace period"
    );
    let _ = draining_tx.send(true);
    let mut all_workers = std::pin::pin!(futures_util::future::join_all(workers));
    if tokio::time::timeout(grace, &mut all_workers).await.is_err() {
        tracing::info!("grace period over: running jobs are interrupted and queued again");
        let _ = interrupt_tx.send(true);
        all_workers.await;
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
pub async fn create_key(database: &Database, name: &str, tenant: &str) -> Result<String, String> {
    let store = Store::open(database).await?;
    store
        .create_key(name, tenant)
        .await
        .map_err(|e| e.to_string())
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = terminate => {}
    }
}
