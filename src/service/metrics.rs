//! `/metrics` in the Prometheus text format: requests, jobs by state, shard durations,
//! workers.
//! Five series do not justify a metrics crate and its registry; the format is simple.

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Upper bounds of the shard-duration histogram [s].
const BUCKETS_S: [f64; 10] = [0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 120.0];

/// Counters shared by the API and the workers.
#[derive(Debug, Default)]
pub struct Metrics {
    requests: AtomicU64,
    requests_client_error: AtomicU64,
    requests_server_error: AtomicU64,
    shards_ended: AtomicU64,
    /// Sum of shard durations [µs].
    shard_seconds_sum_us: AtomicU64,
    shard_buckets: [AtomicU64; BUCKETS_S.len()],
}

impl Metrics {
    /// Counts one answered request with its status.
    pub fn request(&self, status: u16) {
        self.requests.fetch_add(1, Ordering::Relaxed);
        match status {
            400..=499 => self.requests_client_error.fetch_add(1, Ordering::Relaxed),
            500..=599 => self.requests_server_error.fetch_add(1, Ordering::Relaxed),
            _ => 0,
        };
    }

    /// Records the wall time of a shard that ended (any way).
    pub fn shard_ended(&self, took: Duration) {
        self.shards_ended.fetch_add(1, Ordering::Relaxed);
        self.shard_seconds_sum_us
            .fetch_add(took.as_micros() as u64, Ordering::Relaxed);
        let s = took.as_secs_f64();
        for (bound, bucket) in BUCKETS_S.iter().zip(&self.shard_buckets) {
            if s <= *bound {
                bucket.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The exposition text, with the jobs per state, this process's worker tasks and
    /// the live worker processes of the deployment counted by the caller.
    pub fn render(
        &self,
        jobs_by_state: &[(String, i64)],
        workers_alive: usize,
        workers_live: i64,
    ) -> String {
        let mut out = String::new();
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let _ = writeln!(
            out,
            "# HELP quakedrive_http_requests_total HTTP requests answered, by status class."
        );
        let _ = writeln!(out, "# TYPE quakedrive_http_requests_total counter");
        let (all, c4, c5) = (
            get(&self.requests),
            get(&self.requests_client_error),
            get(&self.requests_server_error),
        );
        let _ = writeln!(
            out,
            "quakedrive_http_requests_total{{class=\"2xx_3xx\"}} {}",
            all - c4 - c5
        );
        let _ = writeln!(out, "quakedrive_http_requests_total{{class=\"4xx\"}} {c4}");
        let _ = writeln!(out, "quakedrive_http_requests_total{{class=\"5xx\"}} {c5}");
        let _ = writeln!(
            out,
            "# HELP quakedrive_jobs Simulation jobs in the database, by state."
        );
        let _ = writeln!(out, "# TYPE quakedrive_jobs gauge");
        for state in ["queued", "running", "succeeded", "failed", "cancelled"] {
            let n = jobs_by_state
                .iter()
                .find(|(s, _)| s == state)
                .map_or(0, |(_, n)| *n);
            let _ = writeln!(out, "quakedrive_jobs{{state=\"{state}\"}} {n}");
        }
        let _ = writeln!(
            out,
            "# HELP quakedrive_workers_alive Worker tasks running in this process."
        );
        let _ = writeln!(out, "# TYPE quakedrive_workers_alive gauge");
        let _ = writeln!(out, "quakedrive_workers_alive {workers_alive}");
        let _ = writeln!(
            out,
            "# HELP quakedrive_worker_processes_live Worker processes of the deployment with a recent heartbeat."
        );
        let _ = writeln!(out, "# TYPE quakedrive_worker_processes_live gauge");
        let _ = writeln!(out, "quakedrive_worker_processes_live {workers_live}");
        let _ = writeln!(
            out,
            "# HELP quakedrive_shard_duration_seconds Wall time of the job shards this process ran (a simulation is one shard)."
        );
        let _ = writeln!(out, "# TYPE quakedrive_shard_duration_seconds histogram");
        for (bound, bucket) in BUCKETS_S.iter().zip(&self.shard_buckets) {
            let _ = writeln!(
                out,
                "quakedrive_shard_duration_seconds_bucket{{le=\"{bound}\"}} {}",
                get(bucket)
            );
        }
        let count = get(&self.shards_ended);
        let _ = writeln!(
            out,
            "quakedrive_shard_duration_seconds_bucket{{le=\"+Inf\"}} {count}"
        );
        let _ = writeln!(
            out,
            "quakedrive_shard_duration_seconds_sum {}",
            get(&self.shard_seconds_sum_us) as f64 * 1e-6
        );
        let _ = writeln!(out, "quakedrive_shard_duration_seconds_count {count}");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_cumulative() {
        let m = Metrics::default();
        m.shard_ended(Duration::from_millis(70));
        m.shard_ended(Duration::from_secs(3));
        m.request(200);
        m.request(404);
        let text = m.render(&[("queued".into(), 2)], 1, 3);
        assert!(
            text.contains("quakedrive_shard_duration_seconds_bucket{le=\"0.1\"} 1"),
            "{text}"
        );
        assert!(
            text.contains("quakedrive_shard_duration_seconds_bucket{le=\"5\"} 2"),
            "{text}"
        );
        assert!(text.contains("quakedrive_shard_duration_seconds_count 2"));
        assert!(text.contains("quakedrive_jobs{state=\"queued\"} 2"));
        assert!(text.contains("quakedrive_worker_processes_live 3"));
        assert!(text.contains("quakedrive_http_requests_total{class=\"4xx\"} 1"));
    }
}
