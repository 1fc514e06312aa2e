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
