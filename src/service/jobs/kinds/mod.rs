//! The kinds of job, behind one interface: each kind's module has
//!
//! ```text
//! pub async fn run(shared: &Arc<Shared>, claim: &Claim, stop: &Arc<AtomicBool>) -> Outcome
//! ```
//!
//! which runs a claimed shard of a job of its kind (from the job's stored request, the
//! shard's runs not stored yet) until it is done or `stop` turns true, and says how it
//! ended. The worker (`worker.rs`) knows nothing else of a kind: claiming, leases,
//! heartbeats, retries and the record of the end are the same for all. A new kind is a
//! module here, an arm below, and its submission endpoint.

pub mod deck_response;
pub mod event;
pub mod simulation;
pub mod study;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use super::queue::Claim;
use super::worker::{Outcome, Shared};

/// Runs a claimed shard with the code of its job's kind.
pub(crate) async fn run(shared: &Arc<Shared>, claim: &Claim, stop: &Arc<AtomicBool>) -> Outcome {
    match claim.job.kind.as_str() {
        "study" => study::run(shared, claim, stop).await,
        "deck_response" => deck_response::run(shared, claim, stop).await,
        "event" => event::run(shared, claim, stop).await,
        _ => simulation::run(shared, claim, stop).await,
    }
}

/// A run's summary as it is stored. JSON has no NaN or infinity (serde writes them as
/// `null`, which would not read back): a run whose numbers left the finite ones, as
/// parameters at the edges of their ranges can drive the solver, fails with that said
/// instead of being stored as a result no one could read.
pub(crate) fn summary_json(summary: &crate::sim::RiskSummary) -> Result<String, String> {
    let text = serde_json::to_string(summary).map_err(|e| e.to_string())?;
    match serde_json::from_str::<crate::sim::RiskSummary>(&text) {
        Ok(_) => Ok(text),
        Err(_) => Err(
            "the solver diverged: the run's summary holds a number that is not finite; \
             the vehicle's parameters drive it beyond what the model integrates"
                .to_owned(),
        ),
    }
}
