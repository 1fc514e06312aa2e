//! The threads that run the solver: a rayon pool, one thread per worker, at a lower
//! scheduling priority than the rest of the process.
//!
//! Runs are pure CPU work. At the same priority, saturated solver threads share the cores
//! equally with the async runtime and the database (PostgreSQL's backends, SQLite's
//! connection threads), and status reads wait behind them; at nice +10 the scheduler
//! serves requests first and the solver takes what is left, which on an idle API is
//! everything (BENCHMARKS.md measures both).

use std::sync::Arc;

/// How much lower the solver threads run (nice increment, Linux).
const NICE_INCREMENT: libc::c_int = 10;

/// The solver's thread pool.
#[derive(Debug, Clone)]
pub struct SolverPool {
    pool: Arc<rayon::ThreadPool>,
    simd: Option<crate::sim::SimdLevel>,
}

impl SolverPool {
    /// A pool of `threads` solver threads running the batch solver at `simd` (`None`:
    /// the scalar solver).
    pub fn new(threads: usize, simd: Option<crate::sim::SimdLevel>) -> Result<SolverPool, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|i| format!("quakedrive-solver-{i}"))
            .start_handler(|_| lower_priority())
            // A panicking run must not abort the process: the job fails instead (its
            // result channel closes), and the cause is logged.
            .panic_handler(|panic| {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                tracing::error!(panic = %what, "a solver run panicked");
            })
            .build()
            .map_err(|e| format!("cannot start the solver threads: {e}"))?;
        Ok(SolverPool {
            pool: Arc::new(pool),
            simd,
        })
    }

    /// The batch solver's instruction set, `None` for the scalar solver.
    pub fn simd(&self) -> Option<crate::sim::SimdLevel> {
        self.simd
    }

    /// Runs `work` on a solver thread; `None` if it panicked.
    pub async fn run<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> Option<T> {
        let (tx, rx) = tokio::sync::oneshot::channel();
        self.pool.spawn(move || {
            let _ = tx.send(work());
        });
        rx.await.ok()
    }
}

#[cfg(target_os = "linux")]
fn lower_priority() {
    // SAFETY: setpriority takes plain integers; `who` = 0 with PRIO_PROCESS names the
    // calling thread on Linux (threads have their own nice value there). A failure (no
    // permission is needed to lower one's own priority) leaves the default priority.
    let _ = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, NICE_INCREMENT) };
}

#[cfg(not(target_os = "linux"))]
fn lower_priority() {}

#[cfg(test)]
mod tests {
    use super::SolverPool;

    #[tokio::test]
    async fn runs_work_and_survives_a_panic() {
        let pool = SolverPool::new(2, None).unwrap();
        assert_eq!(pool.run(|| 6 * 7).await, Some(42));
        let panicked: Option<()> = pool.run(|| panic!("on purpose")).await;
        assert_eq!(panicked, None);
        assert_eq!(pool.run(|| 1).await, Some(1));
    }

    #[cfg(target_os = "linux")]
    #[tokio::test]
    async fn solver_threads_run_at_lower_priority() {
        let pool = SolverPool::new(1, None).unwrap();
        // SAFETY: reads the calling thread's nice value.
        let nice = pool
            .run(|| unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) })
            .await
            .unwrap();
        assert_eq!(nice, super::NICE_INCREMENT);
    }
}
