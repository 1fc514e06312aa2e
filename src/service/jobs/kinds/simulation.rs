//! A simulation's shard: its runs one after the other (those already stored, by an
//! attempt before a crash, are skipped).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::service::http::request::SimulationRequest;
use crate::service::jobs::queue::Claim;
use crate::service::jobs::worker::{FieldError, Outcome, Shared};
use crate::sim::{
    solve_all, ExcitationField, HistoryRequest, Scenario, Simulation, SolverOptions, TimeHistory,
};

/// Steps between two looks at the stop flag: a few milliseconds of work.
const STEPS_PER_CHECK: usize = 2000;

/// The runs of a simulation's shard, one after the other (those already stored, by an
/// attempt before a crash, are skipped).
pub(crate) async fn run(shared: &Arc<Shared>, claim: &Claim, stop: &Arc<AtomicBool>) -> Outcome {
    let id = &claim.job.id;
    let request: SimulationRequest = match serde_json::from_str(&claim.job.request) {
        Ok(r) => r,
        Err(e) => return Outcome::Failed(format!("stored request unreadable: {e}")),
    };
    let field = match shared.field(&request.field).await {
        Ok(f) => f,
        Err(FieldError::Client(e)) => return Outcome::Failed(e),
        Err(FieldError::Store(e)) => return Outcome::Retry(format!("store: {e}")),
    };
    let scenarios = match request.scenarios(&field) {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e),
    };
    let options = request.solver.unwrap_or_default();
    let history = match request.history.as_ref().map(|h| h.request()).transpose() {
        Ok(h) => h,
        Err(e) => return Outcome::Failed(e),
    };
    let stored = match shared.store.stored_runs(id, claim.runs.clone()).await {
        Ok(s) => s,
        Err(e) => return Outcome::Retry(format!("store: {e}")),
    };
    if history.is_none() {
        let todo: Vec<(usize, Scenario)> = scenarios
            .into_iter()
            .enumerate()
            .filter(|(i, _)| claim.runs.contains(i) && !stored.contains(&(*i as i64)))
            .collect();
        return run_summaries(shared, id, field, todo, options, stop).await;
    }
    for (index, scenario) in scenarios.into_iter().enumerate() {
        if !claim.runs.contains(&index) || stored.contains(&(index as i64)) {
            continue;
        }
        let (field, stop_flag, history) = (field.clone(), stop.clone(), history.clone());
        let run = shared
            .solver
            .run(move || run_one(&field, &scenario, &options, history.as_ref(), &stop_flag))
            .await;
        match run {
            Some(Ok(Some((summary, history)))) => {
                let stored = shared
                    .store
                    .put_run(id, index, &summary, history.as_ref())
                    .await;
                if let Err(e) = stored {
                    return Outcome::Retry(format!("storing run {index}: {e}"));
                }
                let _ = shared.changes.send(id.clone());
            }
            Some(Ok(None)) => return Outcome::Stopped,
            Some(Err(e)) => return Outcome::Failed(format!("run {index}: {e}")),
            None => {
                return Outcome::Failed(format!(
                    "run {index} panicked (a bug: the log has the cause)"
                ))
            }
        }
    }
    Outcome::Done
}

/// Runs that keep no time histories, all at once on the solver threads (the batch solver
/// where the pool has one), each stored as it ends.
async fn run_summaries(
    shared: &Arc<Shared>,
    id: &str,
    field: Arc<ExcitationField>,
    todo: Vec<(usize, Scenario)>,
    options: SolverOptions,
    stop: &Arc<AtomicBool>,
) -> Outcome {
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(usize, Result<String, String>)>();
    let level = shared.solver.simd();
    let compute = {
        let stop = stop.clone();
        shared.solver.run(move || {
            let runs: Vec<(usize, &ExcitationField, &Scenario)> =
                todo.iter().map(|(i, s)| (*i, field.as_ref(), s)).collect();
            solve_all(&runs, &options, level, &stop, &|i, result| {
                let text = result
                    .map_err(|e| e.to_string())
                    .and_then(|s| super::summary_json(&s));
                let _ = tx.send((i, text));
            });
        })
    };
    // One failed run (or a failed write) fails the job: the stop flag ends the others.
    let store = async {
        while let Some((index, text)) = rx.recv().await {
            let outcome = match text {
                Ok(summary) => match shared.store.put_run(id, index, &summary, None).await {
                    Ok(()) => {
                        let _ = shared.changes.send(id.to_owned());
                        continue;
                    }
                    Err(e) => Outcome::Retry(format!("storing run {index}: {e}")),
                },
                Err(e) => Outcome::Failed(format!("run {index}: {e}")),
            };
            stop.store(true, Ordering::SeqCst);
            return Some(outcome);
        }
        None
    };
    let (computed, stored) = tokio::join!(compute, store);
    if let Some(outcome) = stored {
        return outcome;
    }
    if computed.is_none() {
        return Outcome::Failed("a run panicked (a bug: the log has the cause)".to_owned());
    }
    if stop.load(Ordering::SeqCst) {
        return Outcome::Stopped;
    }
    Outcome::Done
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
    let summary = super::summary_json(&out.summary)?;
    Ok(Some((summary, history.map(|_| out.history))))
}
