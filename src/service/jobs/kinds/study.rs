//! A study's shard: its runs not yet stored, in parallel on the solver threads, results
//! stored in batches as they finish, so partial results are readable while it runs; a
//! shard interrupted by a crash resumes elsewhere with the runs not stored.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::service::http::studies::{expand, fields, StudyRequest};
use crate::service::jobs::queue::Claim;
use crate::service::jobs::worker::{Outcome, Shared};
use crate::service::store::Job;
use crate::sim::ExcitationField;
use crate::study::{self, StudyRun};

/// Runs a claimed shard of a study: its runs not yet stored, in parallel on the solver
/// threads, results stored in batches of up to 256 or every 250 ms; the runs that keep
/// time histories run with a recorder.
pub(crate) async fn run(shared: &Arc<Shared>, claim: &Claim, stop: &Arc<AtomicBool>) -> Outcome {
    let id = claim.job.id.clone();
    let (request, fields, runs) = match shared.study_runs(&claim.job).await {
        Ok(r) => r,
        Err(e) => return e,
    };
    let shard = claim.runs.start.min(runs.len())..claim.runs.end.min(runs.len());
    let stored: std::collections::HashSet<i64> =
        match shared.store.stored_runs(&id, shard.clone()).await {
            Ok(s) => s.into_iter().collect(),
            Err(e) => return Outcome::Retry(format!("store: {e}")),
        };
    let with_history: Vec<usize> = request
        .history
        .as_ref()
        .map(|h| {
            h.runs
                .iter()
                .copied()
                .filter(|i| shard.contains(i))
                .collect()
        })
        .unwrap_or_default();
    let todo: Vec<usize> = shard
        .clone()
        .filter(|i| !stored.contains(&(*i as i64)) && !with_history.contains(i))
        .collect();
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(usize, String)>();
    let failure: Arc<Mutex<Option<String>>> = Arc::default();
    let options = request.solver.unwrap_or_default();
    let level = shared.solver.simd();
    let compute = {
        let (runs, fields, stop, failure) =
            (runs.clone(), fields.clone(), stop.clone(), failure.clone());
        shared.solver.run(move || {
            let refs: Vec<&ExcitationField> = fields.iter().map(|f| f.as_ref()).collect();
            study::run_all(&refs, &runs, &todo, &options, level, &stop, &|i, result| {
                match result {
                    Ok(summary) => match super::summary_json(&summary) {
                        Ok(text) => {
                            let _ = tx.send((i, text));
                        }
                        Err(e) => {
                            let mut f = failure.lock().unwrap_or_else(|p| p.into_inner());
                            f.get_or_insert_with(|| format!("run {i}: {e}"));
                            stop.store(true, Ordering::SeqCst);
                        }
                    },
                    Err(e) => {
                        // One bad run fails the study: stop the others.
                        let mut f = failure.lock().unwrap_or_else(|p| p.into_inner());
                        f.get_or_insert_with(|| format!("run {i}: {e}"));
                        stop.store(true, Ordering::SeqCst);
                    }
                }
            });
        })
    };
    // Store results as they come, in batches; the channel closes when the runs end.
    let writer = async {
        let mut batch = Vec::new();
        let mut error = None;
        let mut tick = tokio::time::interval(Duration::from_millis(250));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut open = true;
        while open || !batch.is_empty() {
            let flush = tokio::select! {
                item = rx.recv(), if open => match item {
                    Some(item) => { batch.push(item); batch.len() >= 256 }
                    None => { open = false; true }
                },
                _ = tick.tick() => true,
            };
            if flush && !batch.is_empty() {
                if let Err(e) = shared.store.put_runs(&id, &batch).await {
                    error.get_or_insert(format!("storing runs: {e}"));
                }
                batch.clear();
                let _ = shared.changes.send(id.clone());
            }
        }
        error
    };
    let (computed, store_error) = tokio::join!(compute, writer);
    if computed.is_none() {
        return Outcome::Failed("a run panicked (a bug: the log has the cause)".to_owned());
    }
    if let Some(e) = failure.lock().map(|f| f.clone()).unwrap_or_default() {
        return Outcome::Failed(e);
    }
    if let Some(e) = store_error {
        return Outcome::Retry(e);
    }
    // The runs that keep time histories: the same summary, bit for bit, and the record.
    let wanted = match request.history.as_ref().map(|h| h.request(runs.len())) {
        Some(Ok(w)) => Some(w),
        Some(Err(e)) => return Outcome::Failed(e),
        None => None,
    };
    for i in with_history {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        if stored.contains(&(i as i64)) {
            continue;
        }
        let (all, fields, wanted) = (runs.clone(), fields.clone(), wanted.clone());
        let run = shared
            .solver
            .run(move || {
                let r = &all[i];
                crate::sim::simulate(&fields[r.field], &r.scenario, &options, wanted.as_ref())
            })
            .await;
        match run {
            Some(Ok(out)) => {
                let summary = match super::summary_json(&out.summary) {
                    Ok(summary) => summary,
                    Err(e) => return Outcome::Failed(format!("run {i}: {e}")),
                };
                if let Err(e) = shared
                    .store
                    .put_run(&id, i, &summary, Some(&out.history))
                    .await
                {
                    return Outcome::Retry(format!("storing the time histories of run {i}: {e}"));
                }
            }
            Some(Err(e)) => return Outcome::Failed(format!("run {i}: {e}")),
            None => {
                return Outcome::Failed(format!("run {i} panicked (a bug: the log has the cause)"))
            }
        }
    }
    if stop.load(Ordering::SeqCst) {
        Outcome::Stopped
    } else {
        Outcome::Done
    }
}

/// A study's request, fields and runs, expanded once per process and job: every shard
/// of a study needs them, and expanding 100 000 runs is not free.
#[derive(Debug, Default)]
pub struct StudyCache {
    recent: Mutex<Vec<(String, Arc<StudyParts>)>>,
}

/// What a study's shards run.
#[derive(Debug)]
pub struct StudyParts {
    request: StudyRequest,
    fields: Arc<Vec<Arc<ExcitationField>>>,
    runs: Arc<Vec<StudyRun>>,
}

/// Studies kept expanded.
const STUDIES_CACHED: usize = 4;

impl Shared {
    /// The request, fields and runs of study `job`, or how the shard ends without them.
    async fn study_runs(
        &self,
        job: &Job,
    ) -> Result<
        (
            StudyRequest,
            Arc<Vec<Arc<ExcitationField>>>,
            Arc<Vec<StudyRun>>,
        ),
        Outcome,
    > {
        let cached = {
            let recent = self
                .studies
                .recent
                .lock()
                .unwrap_or_else(|p| p.into_inner());
            recent
                .iter()
                .find(|(id, _)| id == &job.id)
                .map(|(_, p)| p.clone())
        };
        let parts = match cached {
            Some(p) => p,
            None => {
                let request: StudyRequest = serde_json::from_str(&job.request)
                    .map_err(|e| Outcome::Failed(format!("stored study unreadable: {e}")))?;
                let fields = fields(self, &request.fields).await.map_err(|e| {
                    if e.starts_with("store:") {
                        Outcome::Retry(e)
                    } else {
                        Outcome::Failed(e)
                    }
                })?;
                let runs = expand(&request, &fields).map_err(Outcome::Failed)?;
                let parts = Arc::new(StudyParts {
                    request,
                    fields: Arc::new(fields),
                    runs: Arc::new(runs),
                });
                let mut recent = self
                    .studies
                    .recent
                    .lock()
                    .unwrap_or_else(|p| p.into_inner());
                recent.insert(0, (job.id.clone(), parts.clone()));
                recent.truncate(STUDIES_CACHED);
                parts
            }
        };
        Ok((
            parts.request.clone(),
            parts.fields.clone(),
            parts.runs.clone(),
        ))
    }
}
