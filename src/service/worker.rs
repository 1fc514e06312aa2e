//! Workers: claim queued jobs, run them on the solver threads, store every run's
//! result, and honour cancellation and shutdown.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{watch, Notify};

use super::inputs::FieldCache;
use super::request::{FieldRef, NamedField, SimulationRequest};
use super::store::{Job, JobState, Store};
use crate::sim::{ExcitationField, HistoryRequest, Simulation, SolverOptions, TimeHistory};

/// Steps between two looks at the cancel flag inside a run.
const STEPS_PER_CHECK: usize = 2000;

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
    pub metrics: super::metrics::Metrics,
    /// The threads the runs execute on.
    pub solver: super::solver_pool::SolverPool,
}

impl Shared {
    /// The excitation field a job names, from the cache or the store. The error is for
    /// the client (an unknown id, a bridge response of another ground motion).
    pub async fn field(&self, field: &FieldRef) -> Result<Arc<ExcitationField>, FieldError> {
        let (ground_motion, bridge_response) = match field {
            FieldRef::Named(NamedField::Example) => return Ok(self.example.clone()),
            FieldRef::Stored {
                ground_motion,
                bridge_response,
            } => (ground_motion, bridge_response),
        };
        let key = format!(
            "{ground_motion}/{}",
            bridge_response.as_deref().unwrap_or("")
        );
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
                if &under != ground_motion {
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

/// Runs one worker until `draining` turns true (after finishing its job, unless
/// `interrupt` turns true first: then the job goes back to the queue).
pub async fn worker(
    shared: Arc<Shared>,
    mut draining: watch::Receiver<bool>,
    interrupt: watch::Receiver<bool>,
) {
    shared.alive.fetch_add(1, Ordering::SeqCst);
    loop {
        if *draining.borrow() {
            break;
        }
        match shared.store.claim().await {
            Ok(Some(job)) => run_job(&shared, job, interrupt.clone()).await,
            Ok(None) => {
                // Woken by a submission, or a slow poll in case a wake was missed.
                tokio::select! {
                    _ = shared.wake.notified() => {}
                    _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                    _ = draining.changed() => {}
                }
            }
            Err(e) => {
                tracing::error!(error = %e, "claiming a job failed");
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }
    }
    shared.alive.fetch_sub(1, Ordering::SeqCst);
}

/// Runs a claimed job to its end (or to cancellation, failure or shutdown).
async fn run_job(shared: &Arc<Shared>, job: Job, mut shutdown: watch::Receiver<bool>) {
    let id = job.id.clone();
    let started = std::time::Instant::now();
    tracing::info!(job = %id, attempt = job.attempts, kind = %job.kind, "job started");
    let _ = shared.changes.send(id.clone());
    if job.kind == "study" {
        return super::studies::run_study(shared, job, shutdown, started).await;
    }
    let request: SimulationRequest = match serde_json::from_str(&job.request) {
        Ok(r) => r,
        Err(e) => {
            fail(shared, &id, &format!("stored request unreadable: {e}")).await;
            return;
        }
    };
    let field = match shared.field(&request.field).await {
        Ok(f) => f,
        Err(e) => {
            fail(shared, &id, &e.to_string()).await;
            return;
        }
    };
    let scenarios = match request.scenarios(&field) {
        Ok(s) => s,
        Err(e) => {
            fail(shared, &id, &e).await;
            return;
        }
    };
    let options = request.solver.unwrap_or_default();
    let history = match request.history.as_ref().map(|h| h.request()).transpose() {
        Ok(h) => h,
        Err(e) => {
            fail(shared, &id, &e).await;
            return;
        }
    };
    let (stop, watcher) = stop_watcher(shared, &id, &shutdown);
    let mut outcome = Ok(());
    for (index, scenario) in scenarios.into_iter().enumerate() {
        let (field, stop_flag, history) = (field.clone(), stop.clone(), history.clone());
        let run = shared
            .solver
            .run(move || run_one(&field, &scenario, &options, history.as_ref(), &stop_flag))
            .await;
        match run {
            Some(Ok(Some((summary, history)))) => {
                let stored = shared
                    .store
                    .put_run(&id, index, &summary, history.as_ref(), index + 1)
                    .await;
                if let Err(e) = stored {
                    outcome = Err(format!("storing run {index}: {e}"));
                    break;
                }
                let _ = shared.changes.send(id.clone());
            }
            Some(Ok(None)) => {
                outcome = Err(String::new());
                break;
            }
            Some(Err(e)) => {
                outcome = Err(format!("run {index}: {e}"));
                break;
            }
            None => {
                outcome = Err(format!(
                    "run {index} panicked (a bug: the log has the cause)"
                ));
                break;
            }
        }
    }
    watcher.abort();
    end_job(shared, &id, outcome, &mut shutdown, started).await;
}

/// A flag that turns true when the client cancels job `id` or the shutdown's grace
/// period ends, and the task watching for both (abort it when the job ends).
/// Cancellation is polled every 200 ms, so it reaches a running job within a second.
pub(super) fn stop_watcher(
    shared: &Arc<Shared>,
    id: &str,
    shutdown: &watch::Receiver<bool>,
) -> (Arc<AtomicBool>, tokio::task::JoinHandle<()>) {
    let stop = Arc::new(AtomicBool::new(false));
    let (store, flag, id) = (shared.store.clone(), stop.clone(), id.to_owned());
    let mut shutdown = shutdown.clone();
    let watcher = tokio::spawn(async move {
        loop {
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_millis(200)) => {}
                _ = shutdown.changed() => {}
            }
            if *shutdown.borrow() || store.cancel_requested(&id).await.unwrap_or(false) {
                flag.store(true, Ordering::SeqCst);
                return;
            }
        }
    });
    (stop, watcher)
}

/// Records how a job ended: `Ok` succeeded, `Err("")` stopped (cancelled, or queued again
/// when the shutdown interrupted it), `Err(e)` failed with `e`.
pub(super) async fn end_job(
    shared: &Arc<Shared>,
    id: &str,
    outcome: Result<(), String>,
    shutdown: &mut watch::Receiver<bool>,
    started: std::time::Instant,
) {
    let result = match outcome {
        Ok(()) => shared.store.finish(id, JobState::Succeeded, None).await,
        Err(e) if e.is_empty() => {
            if *shutdown.borrow_and_update() {
                // Put it back: the next start runs it again (results are rewritten).
                tracing::info!(job = %id, "shutting down: job re-queued");
                shared.store.finish(id, JobState::Queued, None).await
            } else {
                tracing::info!(job = %id, "job cancelled");
                shared.store.finish(id, JobState::Cancelled, None).await
            }
        }
        Err(e) => shared.store.finish(id, JobState::Failed, Some(&e)).await,
    };
    if let Err(e) = result {
        tracing::error!(job = %id, error = %e, "recording the end of a job failed");
    }
    shared.metrics.job_ended(started.elapsed());
    let _ = shared.changes.send(id.to_owned());
    tracing::info!(job = %id, "job ended");
}

pub(super) async fn fail(shared: &Arc<Shared>, id: &str, error: &str) {
    tracing::warn!(job = %id, error, "job failed");
    if let Err(e) = shared.store.finish(id, JobState::Failed, Some(error)).await {
        tracing::error!(job = %id, error = %e, "recording a failure failed");
    }
}

/// One vehicle run on a blocking thread; `None` when stopped.
fn run_one(
    field: &ExcitationField,
    scenario: &crate::sim::Scenario,
    options: &SolverOptions,
    history: Option<&HistoryRequest>,
    stop: &AtomicBool,
) -> Result<Option<(String, Option<TimeHistory>)>, String> {
    let mut sim = Simulation::new(field, scenario, options, history).map_err(|e| e.to_string())?;
    while sim.advance(STEPS_PER_CHECK) {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
    }
    let out = sim.finish();
    let summary = serde_json::to_string(&out.summary).map_err(|e| e.to_string())?;
    Ok(Some((summary, history.map(|_| out.history))))
}
