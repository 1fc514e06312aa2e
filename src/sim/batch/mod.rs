//! The batch solver: vehicles of one class (the same vehicle parameters and time step,
//! in one excitation field) advanced in lockstep on the lanes of a SIMD register, 4 on
//! AVX2, 8 on AVX-512, 2 on NEON, the instruction set chosen at run time.
//!
//! Each lane is an independent run set up by [`Simulation::new`] (validation, the
//! discretisations, the first sample of the excitation); the batch advances it with the
//! scalar step's arithmetic (see `kernel`) and hands it back for the summary, so a
//! run's [`RiskSummary`] has the same meaning and, to within 1e-12, the same numbers as
//! [`crate::sim::simulate`]'s. A lane whose run is over is refilled from the queue of
//! runs at once. The scalar solver stays the reference; `tests/batch.rs` holds the two
//! together.

mod kernel;
mod lanes;
mod math;
mod tyre;

use std::sync::atomic::{AtomicBool, Ordering};

use pulp::{Simd, WithSimd};
use rayon::prelude::*;

use super::excitation::ExcitationField;
use super::model::Simulation;
use super::output::RiskSummary;
use super::scenario::{Scenario, SolverOptions};
use super::SimError;

/// The instruction sets the batch solver runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimdLevel {
    /// One lane with fused multiply-adds in software: for tests on any CPU (slow).
    Scalar,
    /// x86-64 with AVX2 and FMA: 4 lanes.
    Avx2,
    /// x86-64 with AVX-512 (F, BW, CD, DQ, VL): 8 lanes.
    Avx512,
    /// aarch64 with NEON: 2 lanes.
    Neon,
}

impl SimdLevel {
    /// The widest level this CPU has, or `None` where it has no vector unit worth
    /// batching on (an x86-64 without AVX2): the scalar solver serves there.
    pub fn best() -> Option<SimdLevel> {
        Self::available()
            .into_iter()
            .rfind(|l| *l != SimdLevel::Scalar)
    }

    /// Every level this CPU can run, narrowest first.
    pub fn available() -> Vec<SimdLevel> {
        let mut out = vec![SimdLevel::Scalar];
        #[cfg(target_arch = "x86_64")]
        {
            if pulp::x86::V3::try_new().is_some() {
                out.push(SimdLevel::Avx2);
            }
            if pulp::x86::V4::try_new().is_some() {
                out.push(SimdLevel::Avx512);
            }
        }
        #[cfg(target_arch = "aarch64")]
        if pulp::aarch64::Neon::try_new().is_some() {
            out.push(SimdLevel::Neon);
        }
        out
    }

    /// Parses `avx512`, `avx2`, `neon`, `scalar`; the error lists them.
    pub fn from_name(name: &str) -> Result<SimdLevel, String> {
        match name {
            "scalar" => Ok(SimdLevel::Scalar),
            "avx2" => Ok(SimdLevel::Avx2),
            "avx512" => Ok(SimdLevel::Avx512),
            "neon" => Ok(SimdLevel::Neon),
            other => Err(format!(
                "`{other}` is not an instruction set: give avx512, avx2, neon or scalar"
            )),
        }
    }

    /// The name [`SimdLevel::from_name`] reads.
    pub fn name(self) -> &'static str {
        match self {
            SimdLevel::Scalar => "scalar",
            SimdLevel::Avx2 => "avx2",
            SimdLevel::Avx512 => "avx512",
            SimdLevel::Neon => "neon",
        }
    }

    /// Vehicles advanced together (two registers' worth).
    pub fn lanes(self) -> usize {
        match self {
            SimdLevel::Scalar => 2,
            SimdLevel::Avx2 => 8,
            SimdLevel::Avx512 => 16,
            SimdLevel::Neon => 4,
        }
    }

    /// Runs `op` compiled for this level; `None` if the CPU lacks it.
    fn dispatch<Op: WithSimd>(self, op: Op) -> Option<Op::Output> {
        match self {
            SimdLevel::Scalar => Some(Simd::vectorize(pulp::Scalar::new(), op)),
            #[cfg(target_arch = "x86_64")]
            SimdLevel::Avx2 => pulp::x86::V3::try_new().map(|s| Simd::vectorize(s, op)),
            #[cfg(target_arch = "x86_64")]
            SimdLevel::Avx512 => pulp::x86::V4::try_new().map(|s| Simd::vectorize(s, op)),
            #[cfg(target_arch = "aarch64")]
            SimdLevel::Neon => pulp::aarch64::Neon::try_new().map(|s| Simd::vectorize(s, op)),
            #[allow(unreachable_patterns)]
            _ => None,
        }
    }

    /// The math functions on `xs` (0 atan, 1 sin, 2 cos, 3 exp), for their tests.
    #[cfg(test)]
    pub(crate) fn eval_math(self, xs: &[f64], which: usize) -> Vec<f64> {
        struct Eval<'a>(&'a [f64], usize);
        impl WithSimd for Eval<'_> {
            type Output = Vec<f64>;
            #[inline(always)]
            fn with_simd<S: Simd>(self, s: S) -> Vec<f64> {
                let n = lanes::F::<S>::LANES;
                let mut out = Vec::with_capacity(self.0.len());
                for chunk in self.0.chunks(n) {
                    let mut lanes = vec![0.0; n];
                    lanes[..chunk.len()].copy_from_slice(chunk);
                    let x = lanes::F::load(s, &lanes);
                    let y = match self.1 {
                        0 => math::atan(x),
                        1 => math::sin_cos(x).0,
                        2 => math::sin_cos(x).1,
                        _ => math::exp(x),
                    };
                    out.extend_from_slice(&y.lanes()[..chunk.len()]);
                }
                out
            }
        }
        self.dispatch(Eval(xs, which)).expect("level available")
    }
}

/// The levels this CPU has, for tests.
#[cfg(test)]
pub(crate) fn levels() -> Vec<SimdLevel> {
    SimdLevel::available()
}

/// Steps between two looks at the stop flag.
const STEPS_PER_CHECK: usize = 512;

/// Runs that share a class, as a queue: each is set up when a lane takes it.
struct ClassRuns<'q, 'a> {
    queue: &'q mut dyn Iterator<Item = (usize, Simulation<'a>)>,
    stop: &'q AtomicBool,
    sink: &'q mut dyn FnMut(usize, RiskSummary),
}

impl WithSimd for ClassRuns<'_, '_> {
    /// Whether every run ended (false: stopped).
    type Output = bool;

    #[inline(always)]
    fn with_simd<S: Simd>(self, s: S) -> bool {
        let ClassRuns { queue, stop, sink } = self;
        let Some(first) = queue.next() else {
            return true;
        };
        let tyre = first.1.tyre.clone();
        let class = kernel::Class::new(&first.1, &tyre);
        let n = lanes::F::<S>::LANES;
        let mut lanes = kernel::Lanes::<S>::new(s, class.k.dt_s);
        let mut slots: Vec<Option<(usize, Simulation<'_>)>> = (0..n).map(|_| None).collect();
        let mut pending = Some(first);
        let mut next = move || pending.take().or_else(|| queue.next());
        for (i, slot) in slots.iter_mut().enumerate() {
            if let Some(run) = next() {
                lanes.load(i, &run.1);
                *slot = Some(run);
            }
        }
        let mut active: Vec<bool> = slots.iter().map(Option::is_some).collect();
        let mut since_check = 0;
        loop {
            let done = lanes.done();
            if done.any() {
                for i in 0..n {
                    if !done.lane(i) {
                        continue;
                    }
                    if let Some((index, mut sim)) = slots[i].take() {
                        if stop.load(Ordering::Relaxed) {
                            return false;
                        }
                        lanes.store(i, &mut sim);
                        sink(index, sim.summary());
                        if let Some(run) = next() {
                            lanes.load(i, &run.1);
                            slots[i] = Some(run);
                        }
                    }
                    active[i] = slots[i].is_some();
                }
                if !active.iter().any(|a| *a) {
                    return true;
                }
            }
            lanes.step(&class, &active);
            since_check += 1;
            if since_check == STEPS_PER_CHECK {
                since_check = 0;
                if stop.load(Ordering::Relaxed) {
                    return false;
                }
            }
        }
    }
}

/// Runs of one class through the batch solver at `level`, each summary handed to `sink`
/// as its run ends; false when `stop` turned true first (or the CPU lacks `level`).
///
/// Every run must have the same vehicle parameters, time step and field as the first;
/// [`solve_all`] groups them so.
pub fn run_class<'a>(
    level: SimdLevel,
    queue: &mut dyn Iterator<Item = (usize, Simulation<'a>)>,
    stop: &AtomicBool,
    sink: &mut dyn FnMut(usize, RiskSummary),
) -> bool {
    level
        .dispatch(ClassRuns { queue, stop, sink })
        .unwrap_or(false)
}

/// What makes runs batchable together.
fn same_class(a: &Scenario, b: &Scenario, options: &SolverOptions) -> bool {
    a.substeps(options) == b.substeps(options) && a.vehicle == b.vehicle
}

/// Every run of `runs` (its field and scenario), in parallel on the current rayon pool,
/// each result handed to `sink` as it ends, until all are done or `stop` turns true.
///
/// With a `level`, runs of one class (field, vehicle, time step) share SIMD registers;
/// without, each runs on the scalar solver. The summaries are the same to within 1e-12.
pub fn solve_all(
    runs: &[(usize, &ExcitationField, &Scenario)],
    options: &SolverOptions,
    level: Option<SimdLevel>,
    stop: &AtomicBool,
    sink: &(dyn Fn(usize, Result<RiskSummary, SimError>) + Sync),
) {
    let Some(level) = level else {
        runs.par_iter().for_each(|&(index, field, scenario)| {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            if let Some(result) = scalar_run(field, scenario, options, stop) {
                sink(index, result);
            }
        });
        return;
    };
    // Classes, in order of first appearance.
    let mut classes: Vec<Vec<usize>> = Vec::new();
    for (at, &(_, field, scenario)) in runs.iter().enumerate() {
        let found = classes.iter_mut().find(|c| {
            let (_, f, s) = runs[c[0]];
            std::ptr::eq(f, field) && same_class(s, scenario, options)
        });
        match found {
            Some(c) => c.push(at),
            None => classes.push(vec![at]),
        }
    }
    // Work units: a few registers' worth of runs each, so that the threads share the
    // work evenly and a unit's lanes are refilled from its own queue. A class too small
    // to fill a quarter of the lanes runs on the scalar solver: the register would step
    // mostly empty lanes, each costing what a scalar step does.
    let threads = rayon::current_num_threads().max(1);
    let unit = (runs.len() / (4 * threads)).clamp(4 * level.lanes(), 256);
    let mut work: Vec<Work<'_>> = Vec::new();
    for class in &classes {
        if class.len() * 4 <= level.lanes() {
            work.extend(class.iter().map(|&at| Work::Alone(at)));
        } else {
            work.extend(class.chunks(unit).map(Work::Lanes));
        }
    }
    work.par_iter().for_each(|w| {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        match *w {
            Work::Alone(at) => {
                let (index, field, scenario) = runs[at];
                if let Some(result) = scalar_run(field, scenario, options, stop) {
                    sink(index, result);
                }
            }
            Work::Lanes(unit) => {
                let mut queue = unit.iter().filter_map(|&at| {
                    let (index, field, scenario) = runs[at];
                    match Simulation::new(field, scenario, options, None) {
                        Ok(sim) => Some((index, sim)),
                        Err(e) => {
                            sink(index, Err(e));
                            None
                        }
                    }
                });
                run_class(level, &mut queue, stop, &mut |index, summary| {
                    sink(index, Ok(summary))
                });
            }
        }
    });
}

/// A piece of [`solve_all`]'s work: runs of one class on the lanes, or one run alone.
enum Work<'a> {
    Lanes(&'a [usize]),
    Alone(usize),
}

/// One run on the scalar solver; `None` when `stop` turned true first.
fn scalar_run(
    field: &ExcitationField,
    scenario: &Scenario,
    options: &SolverOptions,
    stop: &AtomicBool,
) -> Option<Result<RiskSummary, SimError>> {
    let mut sim = match Simulation::new(field, scenario, options, None) {
        Ok(sim) => sim,
        Err(e) => return Some(Err(e)),
    };
    while sim.advance(2000) {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
    }
    Some(Ok(sim.finish().summary))
}
