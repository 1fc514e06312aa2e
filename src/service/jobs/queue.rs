//! Work shared by many worker processes through the database: shards, leases, heartbeats
//! and the reaper. The engine does the coordination; there is no other cluster state.
//!
//! A job is cut into shards of consecutive runs when it is accepted (a simulation is
//! one shard; a study of N runs about N / `shard_runs`). A worker claims the oldest
//! claimable shard (`FOR UPDATE SKIP LOCKED` on PostgreSQL, so concurrent claims never
//! wait on each other nor take the same shard) and holds it under a lease that its
//! heartbeat renews. A shard whose lease expired — its worker was killed, its machine
//! lost or cut off — is claimable again, until `max_attempts` of its attempts ended
//! without storing a new run; then the reaper fails the job, naming the lost worker. An
//! attempt that stored runs is not held against the shard, so a long shard on workers
//! that keep crashing still finishes. Results are keyed by run and written once
//! (`ON CONFLICT DO NOTHING`), so a shard run twice stores nothing twice.
//!
//! Lease times are milliseconds on the database's clock, never a worker's, so machines
//! with skewed clocks agree on who holds what.
//!
//! Locking discipline (no deadlocks on PostgreSQL): a transaction locks at most one shard
//! row and then its job row; statements touching several shards of a job run alone.

use std::ops::Range;

use serde::Serialize;
use sqlx::any::AnyRow;
use sqlx::Row;

use crate::service::store::{job_from_row, now_rfc3339, Backend, Job, Store};

/// Channels of PostgreSQL notifications (payload: a job id, or empty for new work).
pub mod channel {
    /// New or re-queued shards: idle workers claim.
    pub const WORK: &str = "quakedrive_work";
    /// A job was cancelled or failed: workers stop its shards.
    pub const STOP: &str = "quakedrive_stop";
    /// A job's state or progress changed (event streams).
    pub const CHANGE: &str = "quakedrive_change";
}

/// A shard claimed by a worker, with its job.
#[derive(Debug, Clone)]
pub struct Claim {
    /// The shard's row id.
    pub shard_id: i64,
    /// Its position in the job.
    pub shard_index: i64,
    /// The runs of the job it holds.
    pub runs: Range<usize>,
    /// How many times it was started, this time included.
    pub attempts: i64,
    /// Its job (already marked running).
    pub job: Job,
}

/// How the shards of a job stand.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, utoipa::ToSchema)]
pub struct ShardCounts {
    /// All shards of the job.
    pub total: i64,
    /// Waiting for a worker.
    pub queued: i64,
    /// Held by a worker.
    pub running: i64,
    /// Finished, results stored.
    pub done: i64,
    /// Given up.
    pub failed: i64,
    /// Not run: the job was cancelled or failed.
    pub cancelled: i64,
}

/// What one pass of the reaper did.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Reaped {
    /// Jobs failed because a shard lost its worker `max_attempts` times.
    pub failed_jobs: u64,
    /// Cancelled jobs whose last shard stopped (or whose workers were lost).
    pub cancelled_jobs: u64,
    /// Jobs all of whose shards were done but whose end was not recorded.
    pub succeeded_jobs: u64,
}

/// The shards of a job of `runs` runs, `per_shard` runs each (the last one shorter).
pub fn shard_ranges(runs: usize, per_shard: usize) -> Vec<Range<usize>> {
    let per_shard = per_shard.max(1);
    (0..runs.max(1).div_ceil(per_shard))
        .map(|k| k * per_shard..((k + 1) * per_shard).min(runs))
        .collect()
}

impl Store {
    /// The database clock in ms since 1970, as SQL.
    pub(crate) fn now_ms(&self) -> &'static str {
        match self.backend() {
            Backend::Sqlite => "CAST((julianday('now') - 2440587.5) * 86400000.0 AS INTEGER)",
            Backend::Postgres => "CAST(EXTRACT(EPOCH FROM clock_timestamp()) * 1000 AS BIGINT)",
        }
    }

    /// Sends a PostgreSQL notification when `executor`'s transaction commits (nothing
    /// on SQLite, whose single process signals in memory).
    pub(crate) async fn notify<'c, E>(
        &self,
        executor: E,
        channel: &str,
        payload: &str,
    ) -> Result<(), sqlx::Error>
    where
        E: sqlx::Executor<'c, Database = sqlx::Any>,
    {
        if self.backend() == Backend::Postgres {
            sqlx::query("SELECT pg_notify($1, $2)")
                .bind(channel)
                .bind(payload)
                .execute(executor)
                .await?;
        }
        Ok(())
    }

    /// Announces a worker process (or renews its row).
    pub async fn register_worker(
        &self,
        id: &str,
        host: &str,
        pid: u32,
        solver_threads: usize,
    ) -> Result<(), sqlx::Error> {
        let sql = format!(
            "INSERT INTO workers (id, host, pid, started_at, heartbeat_ms, solver_threads)
             VALUES ($1, $2, $3, $4, {now}, $5)
             ON CONFLICT (id) DO UPDATE SET heartbeat_ms = excluded.heartbeat_ms",
            now = self.now_ms()
        );
        sqlx::query(&sql)
            .bind(id)
            .bind(host)
            .bind(i64::from(pid))
            .bind(now_rfc3339())
            .bind(solver_threads as i64)
            .execute(self.pool())
            .await?;
        Ok(())
    }

    /// Removes a worker that stopped cleanly.
    pub async fn unregister_worker(&self, id: &str) -> Result<(), sqlx::Error> {
        sqlx::query("DELETE FROM workers WHERE id = $1")
            .bind(id)
            .execute(self.pool())
            .await?;
        Ok(())
    }

    /// Worker processes whose heartbeat is younger than `within_ms`, and their solver
    /// threads.
    pub async fn live_workers(&self, within_ms: i64) -> Result<(i64, i64), sqlx::Error> {
        let sql = format!(
            "SELECT COUNT(*), CAST(COALESCE(SUM(solver_threads), 0) AS BIGINT) FROM workers
             WHERE heartbeat_ms > {now} - $1",
            now = self.now_ms()
        );
        sqlx::query_as(&sql)
            .bind(within_ms)
            .fetch_one(self.pool())
            .await
    }

    /// Claims the oldest claimable shard for `worker`, under a lease of `lease_ms`:
    /// a queued one, or one whose lease expired and fewer than `max_attempts` of whose
    /// attempts (the lost one included) stored no new run. Marks its job running.
    /// (Shards of cancelled or ended jobs are retired when the job ends, so the claim
    /// need not look at the jobs; a cancel racing the claim is seen in the returned job.)
    pub async fn claim_shard(
        &self,
        worker: &str,
        lease_ms: i64,
        max_attempts: i64,
    ) -> Result<Option<Claim>, sqlx::Error> {
        let lock = match self.backend() {
            // One writer at a time: the single UPDATE cannot hand a shard out twice.
            Backend::Sqlite => "",
            // Lock the chosen row; concurrent claims skip it instead of waiting.
            Backend::Postgres => "FOR UPDATE SKIP LOCKED",
        };
        // SET reads the row as it was: a running shard found here lost its lease, and
        // that attempt is counted before the new one starts.
        let sql = format!(
            "UPDATE shards SET state = 'running', attempts = attempts + 1, worker_id = $1,
                 lease_expires_ms = {now} + $2,
                 fruitless_attempts = fruitless_attempts
                     + CASE WHEN state = 'running' THEN {lost} ELSE 0 END,
                 runs_at_claim = {stored}
             WHERE id = (
                 SELECT s.id FROM shards s
                 WHERE s.state IN ('queued', 'running')
                   AND (s.state = 'queued'
                        OR (s.lease_expires_ms < {now} AND s.fruitless_attempts + {lost_s} < $3))
                 ORDER BY s.id LIMIT 1 {lock})
             RETURNING id, job_id, shard_index, first_run, end_run, attempts",
            now = self.now_ms(),
            lost = fruitless("shards"),
            lost_s = fruitless("s"),
            stored = stored_runs("shards"),
        );
        let mut tx = self.pool().begin().await?;
        let Some(shard) = sqlx::query(&sql)
            .bind(worker)
            .bind(lease_ms)
            .bind(max_attempts)
            .fetch_optional(&mut *tx)
            .await?
        else {
            return Ok(None);
        };
        let job_id: String = shard.get("job_id");
        let attempts: i64 = shard.get("attempts");
        let job = sqlx::query(
            "UPDATE jobs SET state = 'running',
                 started_at = CASE WHEN state = 'queued' THEN $2 ELSE started_at END,
                 attempts = CASE WHEN attempts < $3 THEN $3 ELSE attempts END
             WHERE id = $1 AND state IN ('queued', 'running')
             RETURNING *",
        )
        .bind(&job_id)
        .bind(now_rfc3339())
        .bind(attempts)
        .fetch_optional(&mut *tx)
        .await?;
        let Some(job) = job.as_ref().map(job_from_row) else {
            // Its job ended meanwhile (the reaper had not yet retired the shard).
            sqlx::query(
                "UPDATE shards SET state = 'cancelled', lease_expires_ms = NULL WHERE id = $1",
            )
            .bind(shard.get::<i64, _>("id"))
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            return Box::pin(self.claim_shard(worker, lease_ms, max_attempts)).await;
        };
        self.notify(&mut *tx, channel::CHANGE, &job_id).await?;
        tx.commit().await?;
        Ok(Some(claim_from_row(&shard, job)))
    }

    /// Renews `worker`'s heartbeat and the leases of the shards it is `running` (only
    /// those: a shard whose end could not be recorded, the database being down, is left
    /// to expire and be claimed again). Returns the shards it still holds (one taken
    /// over by another worker, or stopped, is missing), and whether the worker's row
    /// was there: the reaper removes a worker silent for a lease, which must then
    /// register again.
    pub async fn heartbeat(
        &self,
        worker: &str,
        lease_ms: i64,
        running: &[i64],
    ) -> Result<(Vec<i64>, bool), sqlx::Error> {
        let now = self.now_ms();
        let held = if running.is_empty() {
            Vec::new()
        } else {
            // Shard ids are integers of ours: no injection through the list.
            let ids: Vec<String> = running.iter().map(i64::to_string).collect();
            sqlx::query_scalar(&format!(
                "UPDATE shards SET lease_expires_ms = {now} + $2
                 WHERE worker_id = $1 AND state = 'running' AND id IN ({ids}) RETURNING id",
                ids = ids.join(", ")
            ))
            .bind(worker)
            .bind(lease_ms)
            .fetch_all(self.pool())
            .await?
        };
        let known = sqlx::query(&format!(
            "UPDATE workers SET heartbeat_ms = {now} WHERE id = $1"
        ))
        .bind(worker)
        .execute(self.pool())
        .await?
        .rows_affected();
        Ok((held, known == 1))
    }

    /// The jobs of `worker`'s running shards that should stop: cancelled, or ended
    /// (failed by another shard). The fallback when a notification was missed.
    pub async fn jobs_to_stop(&self, worker: &str) -> Result<Vec<String>, sqlx::Error> {
        sqlx::query_scalar(
            "SELECT DISTINCT s.job_id FROM shards s JOIN jobs j ON j.id = s.job_id
             WHERE s.worker_id = $1 AND s.state = 'running'
               AND (j.cancel_requested = 1 OR j.state NOT IN ('queued', 'running'))",
        )
        .bind(worker)
        .fetch_all(self.pool())
        .await
    }

    /// The shard is done — if every one of its runs is found stored; the job succeeds
    /// when it was its last. Returns the job when that happened. Changes nothing if
    /// `worker` no longer holds the shard.
    ///
    /// Runs are stored without waiting for the disk (`Store::put_run`): a crash of
    /// PostgreSQL loses the last of them while their worker, reconnected, carries on
    /// and finishes. Such a shard is queued again instead, and the runs lost are run
    /// again (not counted against `max_attempts`: this attempt stored runs).
    pub async fn complete_shard(
        &self,
        claim: &Claim,
        worker: &str,
    ) -> Result<Option<Job>, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        let done = sqlx::query(&format!(
            "UPDATE shards SET state = 'done', lease_expires_ms = NULL
             WHERE id = $1 AND worker_id = $2 AND state = 'running'
               AND {stored} >= end_run - first_run",
            stored = stored_runs("shards")
        ))
        .bind(claim.shard_id)
        .bind(worker)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        if done == 0 {
            let requeued = sqlx::query(
                "UPDATE shards SET state = 'queued', lease_expires_ms = NULL,
                     error = 'runs found missing at its end (the database lost commits in a crash); run again'
                 WHERE id = $1 AND worker_id = $2 AND state = 'running'",
            )
            .bind(claim.shard_id)
            .bind(worker)
            .execute(&mut *tx)
            .await?
            .rows_affected();
            if requeued == 1 {
                tracing::warn!(job = %claim.job.id, shard = claim.shard_index,
                    "runs of a finished shard are missing (the database lost commits): it runs again");
                self.notify(&mut *tx, channel::WORK, "").await?;
            }
            tx.commit().await?;
            return Ok(None);
        }
        self.notify(&mut *tx, channel::CHANGE, &claim.job.id)
            .await?;
        tx.commit().await?;
        // After the commit, in a statement of its own: of two workers finishing the last
        // two shards at once, the later one's statement sees both done.
        self.succeed_if_complete(&claim.job.id).await
    }

    /// Marks the job succeeded if every shard is done.
    async fn succeed_if_complete(&self, job_id: &str) -> Result<Option<Job>, sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        let row = sqlx::query(
            "UPDATE jobs SET state = 'succeeded', finished_at = $2,
                 runs_done = (SELECT COUNT(*) FROM run_results WHERE job_id = $1)
             WHERE id = $1 AND state = 'running'
               AND NOT EXISTS (SELECT 1 FROM shards WHERE job_id = $1 AND state <> 'done')
             RETURNING *",
        )
        .bind(job_id)
        .bind(now_rfc3339())
        .fetch_optional(&mut *tx)
        .await?;
        if row.is_some() {
            self.notify(&mut *tx, channel::CHANGE, job_id).await?;
        }
        tx.commit().await?;
        Ok(row.as_ref().map(job_from_row))
    }

    /// Hands a shard back at shutdown: queued again for any worker (its stored runs are
    /// kept and skipped by the next one). The job is queued again when none of its
    /// shards runs any more.
    pub async fn release_shard(&self, claim: &Claim, worker: &str) -> Result<(), sqlx::Error> {
        let released = sqlx::query(
            "UPDATE shards SET state = 'queued', lease_expires_ms = NULL
             WHERE id = $1 AND worker_id = $2 AND state = 'running'",
        )
        .bind(claim.shard_id)
        .bind(worker)
        .execute(self.pool())
        .await?;
        if released.rows_affected() == 1 {
            let mut tx = self.pool().begin().await?;
            sqlx::query(
                "UPDATE jobs SET state = 'queued' WHERE id = $1 AND state = 'running'
                 AND NOT EXISTS (SELECT 1 FROM shards WHERE job_id = $1 AND state = 'running')",
            )
            .bind(&claim.job.id)
            .execute(&mut *tx)
            .await?;
            self.notify(&mut *tx, channel::WORK, "").await?;
            self.notify(&mut *tx, channel::CHANGE, &claim.job.id)
                .await?;
            tx.commit().await?;
        }
        Ok(())
    }

    /// A transient failure (the store failed mid-shard): the shard is queued again with
    /// the error recorded, or, when `max_attempts` of its attempts (this one included)
    /// stored no new run, the job fails with it.
    pub async fn retry_shard(
        &self,
        claim: &Claim,
        worker: &str,
        error: &str,
        max_attempts: i64,
    ) -> Result<(), sqlx::Error> {
        let fruitless_attempts: Option<i64> = sqlx::query_scalar(&format!(
            "UPDATE shards SET fruitless_attempts = fruitless_attempts + {lost}
             WHERE id = $1 AND worker_id = $2 AND state = 'running'
             RETURNING fruitless_attempts",
            lost = fruitless("shards")
        ))
        .bind(claim.shard_id)
        .bind(worker)
        .fetch_optional(self.pool())
        .await?;
        let Some(fruitless_attempts) = fruitless_attempts else {
            // Not ours any more (its lease expired meanwhile).
            return Ok(());
        };
        if fruitless_attempts >= max_attempts {
            let error = format!(
                "shard {} (runs {}..{}) failed on attempt {}; {fruitless_attempts} of its attempts \
                 stored no new run (--max-attempts {max_attempts}); last error: {error}",
                claim.shard_index, claim.runs.start, claim.runs.end, claim.attempts
            );
            return self.fail_job(claim, worker, &error).await;
        }
        let error = format!("attempt {}: {error}", claim.attempts);
        let requeued = sqlx::query(
            "UPDATE shards SET state = 'queued', lease_expires_ms = NULL, error = $3
             WHERE id = $1 AND worker_id = $2 AND state = 'running'",
        )
        .bind(claim.shard_id)
        .bind(worker)
        .bind(&error)
        .execute(self.pool())
        .await?;
        if requeued.rows_affected() == 1 {
            let mut tx = self.pool().begin().await?;
            sqlx::query("UPDATE jobs SET error = $2 WHERE id = $1")
                .bind(&claim.job.id)
                .bind(&error)
                .execute(&mut *tx)
                .await?;
            self.notify(&mut *tx, channel::WORK, "").await?;
            tx.commit().await?;
        }
        Ok(())
    }

    /// A failure that running again would repeat (a bad run, an unreadable request): the
    /// shard and its job fail with `error`; the job's other shards are stopped.
    pub async fn fail_job(
        &self,
        claim: &Claim,
        worker: &str,
        error: &str,
    ) -> Result<(), sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        let failed = sqlx::query(
            "UPDATE shards SET state = 'failed', lease_expires_ms = NULL, error = $3
             WHERE id = $1 AND worker_id = $2 AND state = 'running'",
        )
        .bind(claim.shard_id)
        .bind(worker)
        .bind(error)
        .execute(&mut *tx)
        .await?;
        if failed.rows_affected() == 1 {
            sqlx::query(
                "UPDATE jobs SET state = 'failed', finished_at = $2, error = $3
                 WHERE id = $1 AND state IN ('queued', 'running')",
            )
            .bind(&claim.job.id)
            .bind(now_rfc3339())
            .bind(error)
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        if failed.rows_affected() == 1 {
            self.stop_other_shards(&claim.job.id).await?;
        }
        Ok(())
    }

    /// The queued shards of an ended or cancelled job will not run; workers running its
    /// other shards are told to stop.
    pub(crate) async fn stop_other_shards(&self, job_id: &str) -> Result<(), sqlx::Error> {
        let mut tx = self.pool().begin().await?;
        sqlx::query("UPDATE shards SET state = 'cancelled' WHERE job_id = $1 AND state = 'queued'")
            .bind(job_id)
            .execute(&mut *tx)
            .await?;
        self.notify(&mut *tx, channel::STOP, job_id).await?;
        self.notify(&mut *tx, channel::CHANGE, job_id).await?;
        tx.commit().await
    }

    /// A worker stopped its shard because the job was cancelled or ended: the shard is
    /// marked cancelled, and a cancelled job whose last running shard this was ends.
    pub async fn stop_shard(&self, claim: &Claim, worker: &str) -> Result<(), sqlx::Error> {
        sqlx::query(
            "UPDATE shards SET state = 'cancelled', lease_expires_ms = NULL
             WHERE id = $1 AND worker_id = $2 AND state = 'running'",
        )
        .bind(claim.shard_id)
        .bind(worker)
        .execute(self.pool())
        .await?;
        self.finish_cancelled(Some(&claim.job.id)).await?;
        Ok(())
    }

    /// Ends cancelled jobs (one, or all when `job_id` is `None`) none of whose shards
    /// still runs under a live lease. Returns how many ended.
    pub(crate) async fn finish_cancelled(&self, job_id: Option<&str>) -> Result<u64, sqlx::Error> {
        let sql = format!(
            "UPDATE jobs SET state = 'cancelled', finished_at = $1
             WHERE state IN ('queued', 'running') AND cancel_requested = 1 AND ($2 = '' OR id = $2)
               AND NOT EXISTS (SELECT 1 FROM shards s WHERE s.job_id = jobs.id
                               AND s.state = 'running' AND s.lease_expires_ms > {now})
             RETURNING id",
            now = self.now_ms()
        );
        let mut tx = self.pool().begin().await?;
        let ended: Vec<String> = sqlx::query_scalar(&sql)
            .bind(now_rfc3339())
            .bind(job_id.unwrap_or(""))
            .fetch_all(&mut *tx)
            .await?;
        for id in &ended {
            self.notify(&mut *tx, channel::CHANGE, id).await?;
        }
        tx.commit().await?;
        Ok(ended.len() as u64)
    }

    /// Cleans up after lost workers; any worker may run it, any number at once:
    /// - shards whose lease expired when `max_attempts` of their attempts (the lost one
    ///   included) stored no new run fail, and their jobs;
    /// - cancelled jobs with no live shard end;
    /// - jobs whose shards are all done but whose end was not recorded succeed;
    /// - shards of ended jobs stop being claimable;
    /// - workers without a heartbeat for `lease_ms` are removed (their shards' leases
    ///   have expired too), so that they no longer count as live.
    pub async fn reap(&self, max_attempts: i64, lease_ms: i64) -> Result<Reaped, sqlx::Error> {
        let now = self.now_ms();
        let mut reaped = Reaped::default();
        let lost: Vec<(String, String)> = sqlx::query_as(&format!(
            "UPDATE shards SET state = 'failed', fruitless_attempts = fruitless_attempts + {lost},
                 error = 'its worker ' || COALESCE(worker_id, '?')
                         || ' stopped renewing its lease (killed, or its machine lost) on attempt '
                         || CAST(attempts AS TEXT) || '; '
                         || CAST(fruitless_attempts + {lost} AS TEXT)
                         || ' of its attempts stored no new run (--max-attempts '
                         || CAST($1 AS TEXT) || '); given up'
             WHERE state = 'running' AND lease_expires_ms < {now}
               AND fruitless_attempts + {lost} >= $1
             RETURNING job_id, error",
            lost = fruitless("shards")
        ))
        .bind(max_attempts)
        .fetch_all(self.pool())
        .await?;
        for (job_id, error) in lost {
            let failed = sqlx::query(
                "UPDATE jobs SET state = 'failed', finished_at = $2, error = $3
                 WHERE id = $1 AND state IN ('queued', 'running')",
            )
            .bind(&job_id)
            .bind(now_rfc3339())
            .bind(&error)
            .execute(self.pool())
            .await?;
            reaped.failed_jobs += failed.rows_affected();
            self.stop_other_shards(&job_id).await?;
        }
        reaped.cancelled_jobs = self.finish_cancelled(None).await?;
        let stranded: Vec<String> = sqlx::query_scalar(
            "SELECT id FROM jobs WHERE state = 'running'
               AND NOT EXISTS (SELECT 1 FROM shards WHERE job_id = jobs.id AND state <> 'done')",
        )
        .fetch_all(self.pool())
        .await?;
        for id in stranded {
            if self.succeed_if_complete(&id).await?.is_some() {
                reaped.succeeded_jobs += 1;
            }
        }
        sqlx::query(&format!(
            "UPDATE shards SET state = 'cancelled', lease_expires_ms = NULL
             WHERE state IN ('queued', 'running') AND (lease_expires_ms IS NULL OR lease_expires_ms < {now})
               AND EXISTS (SELECT 1 FROM jobs j WHERE j.id = shards.job_id
                           AND j.state IN ('succeeded', 'failed', 'cancelled'))"
        ))
        .execute(self.pool())
        .await?;
        sqlx::query(&format!(
            "DELETE FROM workers WHERE heartbeat_ms < {now} - $1"
        ))
        .bind(lease_ms)
        .execute(self.pool())
        .await?;
        Ok(reaped)
    }

    /// On the embedded database, whose one process is starting: shards left running by
    /// the previous (crashed) process are claimable at once instead of after their
    /// lease. Their leases are expired, not handed back, so that the crash counts as a
    /// lost lease: a shard that crashes its process `max_attempts` times without
    /// storing a run is given up instead of crashing every restart. Returns how many.
    pub async fn release_all_running(&self) -> Result<u64, sqlx::Error> {
        let released =
            sqlx::query("UPDATE shards SET lease_expires_ms = 0 WHERE state = 'running'")
                .execute(self.pool())
                .await?;
        Ok(released.rows_affected())
    }

    /// How the shards of a job stand.
    pub async fn shard_counts(&self, job_id: &str) -> Result<ShardCounts, sqlx::Error> {
        let rows: Vec<(String, i64)> =
            sqlx::query_as("SELECT state, COUNT(*) FROM shards WHERE job_id = $1 GROUP BY state")
                .bind(job_id)
                .fetch_all(self.pool())
                .await?;
        let mut counts = ShardCounts::default();
        for (state, n) in rows {
            counts.total += n;
            match state.as_str() {
                "queued" => counts.queued = n,
                "running" => counts.running = n,
                "done" => counts.done = n,
                "failed" => counts.failed = n,
                _ => counts.cancelled += n,
            }
        }
        Ok(counts)
    }
}

/// SQL: how many of the runs of the shard row `alias` are stored.
fn stored_runs(alias: &str) -> String {
    format!(
        "(SELECT COUNT(*) FROM run_results r WHERE r.job_id = {alias}.job_id
          AND r.run_index >= {alias}.first_run AND r.run_index < {alias}.end_run)"
    )
}

/// SQL: 1 when the current attempt of the shard row `alias` stored no new run, else 0.
fn fruitless(alias: &str) -> String {
    format!(
        "(CASE WHEN {stored} <= {alias}.runs_at_claim THEN 1 ELSE 0 END)",
        stored = stored_runs(alias)
    )
}

fn claim_from_row(row: &AnyRow, job: Job) -> Claim {
    let first: i64 = row.get("first_run");
    let end: i64 = row.get("end_run");
    Claim {
        shard_id: row.get("id"),
        shard_index: row.get("shard_index"),
        runs: first.max(0) as usize..end.max(0) as usize,
        attempts: row.get("attempts"),
        job,
    }
}

#[cfg(test)]
mod tests {
    use super::shard_ranges;

    #[test]
    fn shards_cover_every_run_once() {
        assert_eq!(shard_ranges(10, 4), vec![0..4, 4..8, 8..10]);
        assert_eq!(shard_ranges(8, 4), vec![0..4, 4..8]);
        assert_eq!(shard_ranges(3, 100), vec![0..3]);
        // A job without runs still has one (empty) shard, so that it is run and ends.
        assert_eq!(shard_ranges(0, 4), vec![0..0]);
    }
}
