//! A deck-response job: the deck's response to a stored ground motion, computed from a
//! stored bridge model by modal superposition and stored as a bridge response.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use serde_json::json;

use crate::modal::{deck_response, ModalOptions};
use crate::service::http::bridge_models::{stored_response, ResponseJob};
use crate::service::jobs::queue::Claim;
use crate::service::jobs::worker::Outcome;
use crate::service::store::InputTable;
use crate::service::Shared;

/// Runs a deck-response job: computes the response and stores it under the job's id
/// (so that a second attempt after a crash finds it instead of storing another).
///
/// The computation is one call of the pure library (at most a few seconds: responses are
/// capped at 3e7 values), so `stop` (a cancellation or the end of the shutdown grace
/// period) is looked at before it and before the response is stored, not inside it.
pub(crate) async fn run(shared: &Arc<Shared>, claim: &Claim, stop: &AtomicBool) -> Outcome {
    if stop.load(Ordering::SeqCst) {
        return Outcome::Stopped;
    }
    let job_id = claim.job.id.clone();
    let job: ResponseJob = match serde_json::from_str(&claim.job.request) {
        Ok(j) => j,
        Err(e) => return Outcome::Failed(format!("stored request unreadable: {e}")),
    };
    match shared.store.stored_runs(&job_id, 0..1).await {
        Ok(done) if !done.is_empty() => return Outcome::Done,
        Ok(_) => {}
        Err(e) => return Outcome::Retry(format!("store: {e}")),
    }
    let (info, model) = match shared
        .store
        .bridge_model(&job.tenant, &job.bridge_model)
        .await
    {
        Ok(Some(found)) => found,
        Ok(None) => return Outcome::Failed(format!("no bridge model {}", job.bridge_model)),
        Err(e) => return Outcome::Retry(format!("store: {e}")),
    };
    let request = job.request;
    let ground = match shared
        .store
        .ground_motion_series(&request.ground_motion)
        .await
    {
        Ok(Some(g)) => g,
        Ok(None) => {
            return Outcome::Failed(format!(
                "ground_motion: no ground motion {}",
                request.ground_motion
            ))
        }
        Err(e) => return Outcome::Retry(format!("store: {e}")),
    };
    let options = ModalOptions {
        dt_s: request.dt_s,
        duration_s: Some(
            request
                .duration_s
                .unwrap_or_else(|| crate::sim::SummaryWindow::default_deck_duration_s(&ground)),
        ),
        modes: request.modes,
        integrator: request.integrator,
    };
    let file = format!("{}.modal", info.name);
    let model_id = job.bridge_model.clone();
    let computed = shared
        .solver
        .run(move || {
            let components = [
                ground.component(0),
                ground.component(1),
                ground.component(2),
            ];
            let recording = deck_response(&model, ground.dt_s(), components, &options)
                .map_err(|e| e.to_string())?;
            stored_response(&recording, &ground, &model_id, &file, &options)
        })
        .await;
    if stop.load(Ordering::SeqCst) {
        return Outcome::Stopped;
    }
    let (deck, source) = match computed {
        Some(Ok(done)) => done,
        Some(Err(e)) => return Outcome::Failed(e),
        None => {
            return Outcome::Failed(
                "the computation panicked (a bug: the log has the cause)".into(),
            )
        }
    };
    let name = request
        .name
        .clone()
        .unwrap_or_else(|| format!("{} (modal)", info.name));
    let inserted = shared
        .store
        .insert_bridge_response(
            job_id.clone(),
            &job.tenant,
            &name,
            (&request.ground_motion, Some(&info.bridge_id)),
            &deck,
            &source,
        )
        .await;
    if let Err(e) = inserted {
        // An earlier attempt stored it and crashed before recording the run.
        match shared
            .store
            .owner(InputTable::BridgeResponses, &job_id)
            .await
        {
            Ok(Some(_)) => {}
            _ => return Outcome::Retry(format!("storing the response: {e}")),
        }
    }
    let summary = json!({"bridge_response_id": job_id, "notes": source["notes"]}).to_string();
    match shared.store.put_run(&job_id, 0, &summary, None).await {
        Ok(()) => Outcome::Done,
        Err(e) => Outcome::Retry(format!("store: {e}")),
    }
}
