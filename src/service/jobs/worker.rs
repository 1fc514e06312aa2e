//! Workers: claim shards of jobs (see [`super::queue`]), run them on the solver
//! threads, store every run's result, renew their leases, and honour cancellation,
//! lost leases and shutdown.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::{watch, Notify};

use super::queue::Claim;
use crate::service::http::request::{FieldRef, NamedField};
use crate::service::store::inputs::FieldCache;
use crate::service::store::Store;
use crate::sim::ExcitationField;

/// How a shard ended, for the queue.
#[derive(Debug)]
pub(crate) enum Outcome {
    /// Every run stored.
    Done,
    /// Stopped by its flag: cancelled, its job failed elsewhere, lease lost, or shutdown.
    Stopped,
    /// Running again would fail again: the job fails.
    Failed(String),
    /// The store failed: run the shard again (up to the most attempts).
    Retry(String),
}

/// What the workers share with the API.
#[derive(Debug)]
pub struct Shared {
    /// The store.
    pub store: Store,
    /// The bundled example field, built once.
    pub example: Arc<ExcitationField>,
    /// Wakes an idle worker when a job is submitted.
    pub wake: Notify,
    /// Workers currently alive.
    pub alive: AtomicUsize,
    /// Fields built from stored inputs.
    pub fields: FieldCache,
    /// Job ids whose state or progress changed, for the event streams.
    pub changes: tokio::sync::broadcast::Sender<String>,
    /// Counters and durations for `/metrics`.
    pub metrics: crate::service::metrics::Metrics,
    /// The threads the runs execute on.
    pub solver: super::solver_pool::SolverPool,
    /// Who this process is to the queue, and its lease terms.
    pub identity: WorkerIdentity,
    /// The shards this process runs, with their stop flags.
    pub running: Running,
    /// Studies whose shards run here, expanded.
    pub studies: super::kinds::study::StudyCache,
    /// How webhooks are delivered.
    pub webhooks: crate::service::webhooks::WebhookSettings,
    /// Wakes the delivery loop when deliveries were written here.
    pub webhook_wake: Notify,
}

/// A worker process as the queue knows it.
#[derive(Debug, Clone)]
pub struct WorkerIdentity {
    /// Unique among all processes ever: host, pid and a random part.
    pub id: String,
    /// How long a claimed shard stays this process's without a heartbeat [ms].
    pub lease_ms: i64,
    /// Attempts of a shard that stored no new run after which a lost worker or a store
    /// failure fails its job.
    pub max_attempts: i64,
    /// Idle workers look for work, and open event streams read their feed, this often
    /// even without a notification.
    pub poll: Duration,
    /// The solver threads it runs jobs on (shown in the `workers` table).
    pub solver_threads: usize,
}

impl WorkerIdentity {
    /// A new identity for this process.
    pub fn new(
        lease_ms: i64,
        max_attempts: i64,
        poll: Duration,
        solver_threads: usize,
    ) -> WorkerIdentity {
        let host = hostname();
        let random = uuid::Uuid::new_v4().simple().to_string();
        WorkerIdentity {
            id: format!("{host}:{}:{}", std::process::id(), &random[..8]),
            lease_ms,
            max_attempts,
            poll,
            solver_threads,
        }
    }

    /// Announces this process in the `workers` table (or renews its row).
    pub async fn register(&self, store: &Store) -> Result<(), sqlx::Error> {
        store
            .register_worker(
                &self.id,
                &hostname(),
                std::process::id(),
                self.solver_threads,
            )
            .await
    }

    /// How often leases are renewed: a third of the lease, so that two missed
    /// heartbeats in a row still keep it, and at least every 5 s for the fallback look
    /// at cancellations.
    pub fn heartbeat_every(&self) -> Duration {
        Duration::from_millis((self.lease_ms / 3).clamp(200, 5000) as u64)
    }
}

/// This machine's name, for worker ids and logs.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".to_owned())
}

/// The shards running in this process: what stops them.
#[derive(Debug, Default)]
pub struct Running {
    shards: Mutex<HashMap<i64, RunningShard>>,
}

#[derive(Debug)]
struct RunningShard {
    job_id: String,
    stop: Arc<AtomicBool>,
    since: Instant,
}

impl Running {
    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<i64, RunningShard>> {
        self.shards.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn add(&self, claim: &Claim) -> Arc<AtomicBool> {
        let stop = Arc::new(AtomicBool::new(false));
        self.lock().insert(
            claim.shard_id,
            RunningShard {
                job_id: claim.job.id.clone(),
                stop: stop.clone(),
                since: Instant::now(),
            },
        );
        stop
    }

    fn remove(&self, shard_id: i64) {
        self.lock().remove(&shard_id);
    }

    /// The shards running here.
    fn ids(&self) -> Vec<i64> {
        self.lock().keys().copied().collect()
    }

    /// Stops every shard of `job_id` running here (it was cancelled or failed).
    pub fn stop_job(&self, job_id: &str) {
        for shard in self.lock().values().filter(|s| s.job_id == job_id) {
            shard.stop.store(true, Ordering::SeqCst);
        }
    }

    /// Stops every shard (the shutdown's grace period is over).
    pub fn stop_all(&self) {
        for shard in self.lock().values() {
            shard.stop.store(true, Ordering::SeqCst);
        }
    }

    /// Stops the shards registered before `since` that the heartbeat did not renew:
    /// another worker took them over (this process was too slow to renew), or they were
    /// stopped in the store. Later ones may have been claimed after the heartbeat looked.
    fn keep_only(&self, held: &[i64], since: Instant) {
        for (id, shard) in self.lock().iter() {
            if shard.since < since && !held.contains(id) {
                tracing::warn!(shard = id, job = %shard.job_id, "lease lost: another worker runs this shard now");
                shard.stop.store(true, Ordering::SeqCst);
            }
        }
    }
}

impl Shared {
    /// The excitation field a job names, from the cache or the store. The error is for
    /// the client (an unknown id, a bridge response of another ground motion).
    pub async fn field(&self, field: &FieldRef) -> Result<Arc<ExcitationField>, FieldError> {
        let (ground_motion, bridge_response) = match field {
            FieldRef::Named(NamedField::Example) => return Ok(self.example.clone()),
            FieldRef::Named(NamedField::Viaduct) => (
                crate::service::store::embedded::GROUND_MOTION_ID,
                Some(crate::service::store::embedded::BRIDGE_RESPONSE_ID),
            ),
            FieldRef::Stored {
                ground_motion,
                bridge_response,
            } => (ground_motion.as_str(), bridge_response.as_deref()),
        };
        let key = format!("{ground_motion}/{}", bridge_response.unwrap_or(""));
        if let Some(f) = self.fields.get(&key) {
            return Ok(f);
        }
        let ground = self
            .store
            .ground_motion_series(ground_motion)
            .await?
            .ok_or_else(|| {
                FieldError::Client(format!(
                    "field.ground_motion: no ground motion {ground_motion}"
                ))
            })?;
        let deck = match bridge_response {
            None => None,
            Some(id) => {
                let (under, deck) = self.store.bridge_deck(id).await?.ok_or_else(|| {
                    FieldError::Client(format!("field.bridge_response: no bridge response {id}"))
                })?;
                if under != ground_motion {
                    return Err(FieldError::Client(format!(
                        "field.bridge_response: {id} is the deck's response to ground motion {under}, not {ground_motion}"
                    )));
                }
                Some(deck)
            }
        };
        let field = Arc::new(ExcitationField::new(ground, deck));
        self.fields.put(key, field.clone());
        Ok(field)
    }
}

/// Why a job's field cannot be had.
#[derive(Debug)]
pub enum FieldError {
    /// The request names inputs that do not fit (client error).
    Client(String),
    /// The store failed.
    Store(sqlx::Error),
}

impl From<sqlx::Error> for FieldError {
    fn from(e: sqlx::Error) -> Self {
        FieldError::Store(e)
    }
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FieldError::Client(m) => f.write_str(m),
            FieldError::Store(e) => write!(f, "store: {e}"),
        }
    }
}

/// Runs one worker until `draining` turns true (after finishing its shard, unless
/// `interrupt` turns true first: then the shard goes back to the queue).
pub async fn worker(
    shared: Arc<Shared>,
    mut draining: watch::Receiver<bool>,
    interrupt: watch::Receiver<bool>,
) {
    shared.alive.fetch_add(1, Ordering::SeqCst);
    let identity = &shared.identity;
    loop {
        if *draining.borrow() {
            break;
        }
        let claimed = shared
            .store
            .claim_shard(&identity.id, identity.lease_ms, identity.max_attempts)
            .await;
        match claimed {
            Ok(Some(claim)) => {
                // There may be more: pass the wake on to an idle worker.
                shared.wake.notify_one();
                run_shard(&shared, claim, &interrupt).await;
            }
            Ok(None) => {
                // Woken by new work (a submission here, or a notification from the
                // database), or the slow poll: expired leases are not announced.
                tokio::select! {
                    _ = shared.wake.notified() => {}
                    _ = tokio::time::sleep(identity.poll) => {}
                    _ = draining.changed() => {}
                }
            }
            Err(e) => {
                tracing::error!(error = %e, "claiming a shard failed");
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }
    }
    shared.alive.fetch_sub(1, Ordering::SeqCst);
}

/// Renews this process's leases and looks for stopped jobs and lost workers, until
/// aborted (after the workers of this process have ended).
pub async fn heartbeat(shared: Arc<Shared>) {
    let identity = &shared.identity;
    let mut tick = tokio::time::interval(identity.heartbeat_every());
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let since = Instant::now();
        let running = shared.running.ids();
        match shared
            .store
            .heartbeat(&identity.id, identity.lease_ms, &running)
            .await
        {
            Ok((held, known)) => {
                shared.running.keep_only(&held, since);
                if !known {
                    // Silent for a lease (the database was unreachable, or this process
                    // stalled), it was removed; what it still holds it keeps.
                    tracing::warn!(worker = %identity.id, "this worker was removed after a lease without a heartbeat; registering again");
                    if let Err(e) = identity.register(&shared.store).await {
                        tracing::warn!(error = %e, "registering the worker again failed");
                    }
                }
            }
            Err(e) => tracing::warn!(error = %e, "renewing the leases failed"),
        }
        match shared.store.jobs_to_stop(&identity.id).await {
            Ok(jobs) => jobs.iter().for_each(|j| shared.running.stop_job(j)),
            Err(e) => tracing::warn!(error = %e, "looking for cancelled jobs failed"),
        }
        match shared.store.events_to_record().await {
            Ok(ids) => {
                for id in ids {
                    if let Err(e) = super::kinds::event::record_outcome(&shared, &id).await {
                        tracing::warn!(job = %id, error = %e, "recording an event's outcome failed");
                    }
                }
            }
            Err(e) => tracing::warn!(error = %e, "looking for unrecorded events failed"),
        }
        match shared
            .store
            .reap(identity.max_attempts, identity.lease_ms)
            .await
        {
            Ok(r) if r != Default::default() => tracing::info!(?r, "reaped"),
            Ok(_) => {}
            Err(e) => tracing::warn!(error = %e, "reaping failed"),
        }
    }
}

/// Runs a claimed shard to its end, or to its stop, and tells the queue.
async fn run_shard(shared: &Arc<Shared>, claim: Claim, interrupt: &watch::Receiver<bool>) {
    let started = Instant::now();
    let id = claim.job.id.clone();
    let stop = shared.running.add(&claim);
    // A cancellation between the claim and the registration above was announced to
    // nobody: look once.
    if claim.job.cancel_requested || shared.store.cancel_requested(&id).await.unwrap_or(false) {
        stop.store(true, Ordering::SeqCst);
    }
    tracing::info!(job = %id, kind = %claim.job.kind, shard = claim.shard_index,
        runs = ?claim.runs, attempt = claim.attempts, worker = %shared.identity.id, "shard started");
    let _ = shared.changes.send(id.clone());
    let outcome = super::kinds::run(shared, &claim, &stop).await;
    let (store, worker) = (&shared.store, shared.identity.id.as_str());
    let recorded = match &outcome {
        Outcome::Done => store.complete_shard(&claim, worker).await.map(|job| {
            if job.is_some() {
                tracing::info!(job = %id, "job succeeded");
            }
        }),
        Outcome::Stopped if *interrupt.borrow() => {
            // Shutdown: hand it back; another worker (or this one after the restart)
            // runs the runs not stored yet.
            tracing::info!(job = %id, shard = claim.shard_index, "shutting down: shard queued again");
            store.release_shard(&claim, worker).await
        }
        Outcome::Stopped => store.stop_shard(&claim, worker).await,
        Outcome::Failed(e) => {
            tracing::warn!(job = %id, error = %e, "job failed");
            store.fail_job(&claim, worker, e).await
        }
        Outcome::Retry(e) => {
            tracing::warn!(job = %id, error = %e, attempt = claim.attempts, "shard failed; it runs again");
            store
                .retry_shard(&claim, worker, e, shared.identity.max_attempts)
                .await
        }
    };
    if let Err(e) = recorded {
        // The lease runs out and another worker takes the shard: nothing is lost.
        tracing::error!(job = %id, error = %e, "recording the end of a shard failed");
    } else if claim.job.kind == "event" && matches!(outcome, Outcome::Done | Outcome::Failed(_)) {
        // Whoever ends the event records its outcome (once: it is idempotent); the
        // heartbeat's sweep catches one this process did not get to.
        let ended = store
            .job(&id)
            .await
            .ok()
            .flatten()
            .is_some_and(|j| j.state.is_final());
        if ended {
            if let Err(e) = super::kinds::event::record_outcome(shared, &id).await {
                tracing::warn!(job = %id, error = %e, "recording the event's outcome failed; the sweep retries");
            }
        }
    }
    shared.running.remove(claim.shard_id);
    shared.metrics.shard_ended(started.elapsed());
    let _ = shared.changes.send(id.clone());
    tracing::info!(job = %id, shard = claim.shard_index, outcome = ?outcome, "shard ended");
}
