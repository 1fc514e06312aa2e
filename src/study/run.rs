//! Running a study's runs in parallel on the current rayon pool.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::spec::StudyRun;
use crate::sim::{ExcitationField, RiskSummary, SimError, Simulation, SolverOptions};

/// Steps between two looks at the stop flag: a few milliseconds of work.
const STEPS_PER_CHECK: usize = 2000;

/// One run to its end; `None` when `stop` turned true first.
pub fn run_one(
    field: &ExcitationField,
    run: &StudyRun,
    options: &SolverOptions,
    stop: &AtomicBool,
) -> Option<Result<RiskSummary, SimError>> {
    let mut sim = match Simulation::new(field, &run.scenario, options, None) {
        Ok(sim) => sim,
        Err(e) => return Some(Err(e)),
    };
    while sim.advance(STEPS_PER_CHECK) {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
    }
    Some(Ok(sim.finish().summary))
}

/// Runs `indices` of `runs` in parallel (on the rayon pool this is called from), handing
/// each result to `sink` as it ends, until all are done or `stop` turns true.
pub fn run_all(
    fields: &[&ExcitationField],
    runs: &[StudyRun],
    indices: &[usize],
    options: &SolverOptions,
    stop: &AtomicBool,
    sink: &(dyn Fn(usize, Result<RiskSummary, SimError>) + Sync),
) {
    indices.par_iter().for_each(|&i| {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        let run = &runs[i];
        if let Some(result) = run_one(fields[run.field], run, options, stop) {
            sink(i, result);
        }
    });
}
