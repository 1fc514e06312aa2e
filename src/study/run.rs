//! Running a study's runs in parallel on the current rayon pool.

use std::sync::atomic::AtomicBool;

use super::spec::StudyRun;
use crate::sim::{solve_all, ExcitationField, RiskSummary, SimError, SimdLevel, SolverOptions};

/// Runs `indices` of `runs` in parallel (on the rayon pool this is called from), handing
/// each result to `sink` as it ends, until all are done or `stop` turns true. With a
/// `level`, the runs of one field and vehicle share SIMD registers (the batch solver);
/// without, each runs on the scalar solver.
pub fn run_all(
    fields: &[&ExcitationField],
    runs: &[StudyRun],
    indices: &[usize],
    options: &SolverOptions,
    level: Option<SimdLevel>,
    stop: &AtomicBool,
    sink: &(dyn Fn(usize, Result<RiskSummary, SimError>) + Sync),
) {
    let todo: Vec<(usize, &ExcitationField, &crate::sim::Scenario)> = indices
        .iter()
        .map(|&i| (i, fields[runs[i].field], &runs[i].scenario))
        .collect();
    solve_all(&todo, options, level, stop, sink);
}
