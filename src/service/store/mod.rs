//! The durable store: jobs, their results and the uploaded inputs, in an embedded SQLite
//! database (WAL mode) or in PostgreSQL. One set of statements serves both (sqlx's `Any`
//! driver, `$n` parameters, upserts with `ON CONFLICT`); where the engines differ (claiming
//! a job) [`Backend`] picks the statement.
//!
//! Every state change is one statement guarded by the state it expects, so a late
//! writer (a worker whose job was cancelled or re-queued meanwhile) changes nothing.

pub mod arrays;
pub mod embedded;
pub mod inputs;
pub mod operations;

use std::path::PathBuf;

use serde::Serialize;
use sqlx::any::{AnyPoolOptions, AnyRow};
use sqlx::{AnyPool, Row};

/// A checked job, ready to be queued.
#[derive(Debug, Clone, Copy)]
pub struct NewJob<'a> {
    /// `simulation`, `study` or `deck_response`.
    pub kind: &'static str,
    /// The request as stored (JSON).
    pub request: &'a str,
    /// How many runs it holds.
    pub runs: usize,
    /// The stored inputs it uses: (ground motion, bridge response).
    pub inputs: &'a [(&'a str, Option<&'a str>)],
}

/// Where a job is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Accepted, waiting for a worker.
    Queued,
    /// A worker runs it.
    Running,
    /// Done; results stored.
    Succeeded,
    /// Ended with an error (stored).
    Failed,
    /// Cancelled by the client.
    Cancelled,
}

impl JobState {
    /// The state as stored and answered (`queued`, `running` ...).
    pub fn name(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }

    fn parse(text: &str) -> JobState {
        match text {
            "queued" => JobState::Queued,
            "running" => JobState::Running,
            "succeeded" => JobState::Succeeded,
            "failed" => JobState::Failed,
            _ => JobState::Cancelled,
        }
    }

    /// Whether the job will not change any more.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            JobState::Succeeded | JobState::Failed | JobState::Cancelled
        )
    }
}

/// A job as stored.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Job {
    /// Its id.
    pub id: String,
    /// `simulation` or `study`.
    pub kind: String,
    /// Its state.
    pub state: JobState,
    /// The accepted request (JSON text).
    #[serde(skip)]
    pub request: String,
    /// When it was accepted (RFC 3339, UTC).
    pub created_at: String,
    /// When a worker last started it.
    pub started_at: Option<String>,
    /// When it ended.
    pub finished_at: Option<String>,
    /// Most starts of any of its shards (more than one after a lost worker, a store
    /// failure or a shutdown).
    pub attempts: i64,
    /// Vehicle runs in the job.
    pub runs_total: i64,
    /// Vehicle runs finished.
    pub runs_done: i64,
    /// Whether the client asked to cancel it.
    pub cancel_requested: bool,
    /// Why it failed; while it runs, the last error of an attempt that runs again.
    pub error: Option<String>,
}

/// Now, as RFC 3339 text in UTC with microseconds always written, so that the text
/// order of stored times is their time order.
pub fn now_rfc3339() -> String {
    rfc3339(time::OffsetDateTime::now_utc())
}

/// A time as stored: RFC 3339 in UTC with microseconds always written.
pub fn rfc3339(t: time::OffsetDateTime) -> String {
    const FORMAT: &[time::format_description::BorrowedFormatItem<'static>] = time::macros::format_description!(
        "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:6]Z"
    );
    t.to_offset(time::UtcOffset::UTC)
        .format(FORMAT)
        .unwrap_or_default()
}

/// Parses an RFC 3339 time into the stored form; `what` names it in the error.
pub fn parse_rfc3339(what: &str, text: &str) -> Result<String, String> {
    time::OffsetDateTime::parse(text, &time::format_description::well_known::Rfc3339)
        .map(rfc3339)
        .map_err(|e| {
            format!("{what} = `{text}`: not an RFC 3339 time such as 2026-12-18T09:30:00Z ({e})")
        })
}

/// The tables of uploaded inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputTable {
    /// Ground motions.
    GroundMotions,
    /// Bridge deck responses.
    BridgeResponses,
}

/// Where the data lives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Database {
    /// `quakedrive.sqlite` in this directory (created when missing).
    SqliteDir(PathBuf),
    /// A `postgres://` (or `sqlite:`) connection URL.
    Url(String),
}

impl Database {
    /// From the `--database-url` setting when given, else the data directory.
    pub fn from_settings(url: Option<String>, data_dir: PathBuf) -> Database {
        match url {
            Some(url) if !url.trim().is_empty() => Database::Url(url),
            _ => Database::SqliteDir(data_dir),
        }
    }

    /// For logs: the directory or the URL without its password.
    pub fn describe(&self) -> String {
        match self {
            Database::SqliteDir(dir) => dir.join("quakedrive.sqlite").display().to_string(),
            Database::Url(url) => redact(url),
        }
    }
}

/// `url` with the password replaced by `***`.
fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    match rest.split_once('@') {
        Some((credentials, host)) if credentials.contains(':') => {
            let user = credentials.split(':').next().unwrap_or_default();
            format!("{scheme}://{user}:***@{host}")
        }
        _ => url.to_owned(),
    }
}

/// Whether a database error is a full disk: SQLite's `SQLITE_FULL` (13, "database or
/// disk is full"), PostgreSQL's `disk_full` (53100), or the file system's `ENOSPC`.
///
/// Also SQLite's `SQLITE_IOERR_SHMSIZE` (4874: no room for the WAL's index when a
/// connection opens) and `SQLITE_READONLY` (8), which is what a store opened read-only
/// because of a full disk answers a write.
pub fn is_disk_full(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Database(db) => {
            matches!(db.code().as_deref(), Some("13" | "4874" | "8" | "53100"))
                || db.message().contains("database or disk is full")
        }
        sqlx::Error::Io(io) => io.kind() == std::io::ErrorKind::StorageFull,
        _ => false,
    }
}

/// A PostgreSQL URL with `application_name=quakedrive-PID` unless it names one, so that
/// `pg_stat_activity` tells which process holds a session (an operator's question, and a
/// test's: a killed process's sessions have ended once none of that name is left).
pub fn with_application_name(url: &str) -> String {
    let query = url.split_once('?').map_or("", |(_, q)| q);
    if query
        .split('&')
        .any(|pair| pair.starts_with("application_name="))
    {
        return url.to_owned();
    }
    let separator = if url.contains('?') { '&' } else { '?' };
    format!(
        "{url}{separator}application_name=quakedrive-{}",
        std::process::id()
    )
}

/// The database engine behind a store.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// Embedded SQLite.
    Sqlite,
    /// PostgreSQL.
    Postgres,
}

/// The store.
#[derive(Debug, Clone)]
pub struct Store {
    pool: AnyPool,
    backend: Backend,
}

pub(crate) fn job_from_row(row: &AnyRow) -> Job {
    Job {
        id: row.get("id"),
        kind: row.get("kind"),
        state: JobState::parse(row.get::<String, _>("state").as_str()),
        request: row.get("request"),
        created_at: row.get("created_at"),
        started_at: row.get("started_at"),
        finished_at: row.get("finished_at"),
        attempts: row.get("attempts"),
        runs_total: row.get("runs_total"),
        runs_done: row.get("runs_done"),
        cancel_requested: row.get::<i64, _>("cancel_requested") != 0,
        error: row.get("error"),
    }
}

impl Store {
    /// Opens the database (creating an embedded one when missing) and applies the
    /// migrations of its engine.
    pub async fn open(database: &Database) -> Result<Store, String> {
        Store::open_with_pool(database, None).await
    }

    /// As [`Store::open`], with at most `max_connections` connections to PostgreSQL
    /// (default 16; SQLite always has 8).
    pub async fn open_with_pool(
        database: &Database,
        max_connections: Option<u32>,
    ) -> Result<Store, String> {
        sqlx::any::install_default_drivers();
        let mut url = match database {
            Database::SqliteDir(dir) => {
                std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
                format!(
                    "sqlite://{}?mode=rwc",
                    dir.join("quakedrive.sqlite").display()
                )
            }
            Database::Url(url) => url.clone(),
        };
        let backend = if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            url = with_application_name(&url);
            Backend::Postgres
        } else if url.starts_with("sqlite:") {
            Backend::Sqlite
        } else {
            return Err(format!(
                "database URL `{}` is neither postgres:// nor sqlite:",
                redact(&url)
            ));
        };
        // The pool retries a failing connection until its timeout and then reports only
        // the timeout: one connection first says why. It stays open until the pool's
        // are, so that its closing (the last connection) does not remove the WAL's index.
        let probe = match database {
            Database::SqliteDir(dir) => match probe_sqlite(&url).await {
                Ok(probe) => Some(probe),
                Err(e) if is_disk_full(&e) && log_is_empty(dir) => {
                    return Store::open_read_only(dir, database).await;
                }
                Err(e) => return Err(format!("{}: {e}", database.describe())),
            },
            Database::Url(_) => None,
        };
        let pool = connect(&url, backend, max_connections)
            .await
            .map_err(|e| format!("{}: {e}", database.describe()))?;
        drop(probe);
        let migrated = match backend {
            Backend::Sqlite => sqlx::migrate!("migrations/sqlite").run(&pool).await,
            Backend::Postgres => sqlx::migrate!("migrations/postgres").run(&pool).await,
        };
        migrated.map_err(|e| format!("{}: migration failed: {e}", database.describe()))?;
        Ok(Store { pool, backend })
    }

    /// The embedded database on a disk too full to open it for writing (SQLite needs
    /// room for the WAL's index): opened immutable and read-only, so that what is
    /// stored is served; every write answers 507 until the process is restarted with
    /// space. Only when the write-ahead log is empty, so the database file holds every
    /// commit (SQLite removes the index only after checkpointing the whole log).
    async fn open_read_only(dir: &std::path::Path, database: &Database) -> Result<Store, String> {
        let file = dir.join("quakedrive.sqlite");
        let url = format!("sqlite://{}?mode=ro&immutable=true", file.display());
        let pool = AnyPoolOptions::new()
            .max_connections(8)
            .connect(&url)
            .await
            .map_err(|e| format!("{}: {e}", database.describe()))?;
        let applied: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM _sqlx_migrations WHERE success = 1")
                .fetch_one(&pool)
                .await
                .map_err(|e| format!("{}: {e}", database.describe()))?;
        let known = sqlx::migrate!("migrations/sqlite").iter().count() as i64;
        if applied != known {
            return Err(format!(
                "{}: the disk is full and the database needs {} migrations: free space first",
                database.describe(),
                known - applied
            ));
        }
        tracing::warn!(
            "the database's disk is full and the database could not be opened for writing: \
             serving it read-only; restart once space is freed"
        );
        Ok(Store {
            pool,
            backend: Backend::Sqlite,
        })
    }
}

/// A connection to the embedded database that has read it in WAL mode.
async fn probe_sqlite(url: &str) -> Result<sqlx::AnyConnection, sqlx::Error> {
    use sqlx::Connection;
    let mut connection = sqlx::AnyConnection::connect(url).await?;
    sqlx::query("PRAGMA journal_mode = WAL")
        .execute(&mut connection)
        .await?;
    sqlx::query("SELECT COUNT(*) FROM sqlite_master")
        .execute(&mut connection)
        .await?;
    Ok(connection)
}

/// Whether the embedded database in `dir` has nothing in its write-ahead log.
fn log_is_empty(dir: &std::path::Path) -> bool {
    std::fs::metadata(dir.join("quakedrive.sqlite-wal")).map_or(true, |m| m.len() == 0)
}

/// A pool on `url`: at most `max_connections` to PostgreSQL (default 16), 8 to SQLite
/// in WAL mode.
async fn connect(
    url: &str,
    backend: Backend,
    max_connections: Option<u32>,
) -> Result<AnyPool, sqlx::Error> {
    AnyPoolOptions::new()
        .max_connections(match backend {
            Backend::Sqlite => 8,
            Backend::Postgres => max_connections.unwrap_or(16).max(2),
        })
        .acquire_timeout(std::time::Duration::from_secs(10))
        .after_connect(move |conn, _| {
            Box::pin(async move {
                if backend == Backend::Sqlite {
                    // WAL with NORMAL sync is durable across process crashes (the
                    // case that matters here); FULL would also survive power loss
                    // at a large write cost.
                    for pragma in [
                        "PRAGMA journal_mode = WAL",
                        "PRAGMA synchronous = NORMAL",
                        "PRAGMA foreign_keys = ON",
                        "PRAGMA busy_timeout = 5000",
                    ] {
                        sqlx::Executor::execute(&mut *conn, pragma).await?;
                    }
                }
                Ok(())
            })
        })
        .connect(url)
        .await
}

impl Store {
    /// The database engine.
    pub fn backend(&self) -> Backend {
        self.backend
    }

    /// The connection pool (for the other tables' queries).
    pub(crate) fn pool(&self) -> &AnyPool {
        &self.pool
    }

    /// Whether the database answers.
    pub async fn ping(&self) -> bool {
        sqlx::query("SELECT 1").execute(&self.pool).await.is_ok()
    }

    /// Number of jobs in each state.
    pub async fn jobs_by_state(&self) -> Result<Vec<(String, i64)>, sqlx::Error> {
        sqlx::query_as("SELECT state, COUNT(*) FROM jobs GROUP BY state")
            .fetch_all(&self.pool)
            .await
    }

    /// Number of queued jobs.
    pub async fn queued_count(&self) -> Result<u64, sqlx::Error> {
        let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE state = 'queued'")
            .fetch_one(&self.pool)
            .await?;
        Ok(n as u64)
    }

    /// Stores a new queued job; with an idempotency key already used, returns that
    /// job instead (and `false`).
    pub async fn insert_job(
        &self,
        new: &NewJob<'_>,
        runs_per_shard: usize,
        idempotency_key: Option<&str>,
        tenant: &str,
    ) -> Result<(Job, bool), sqlx::Error> {
        let NewJob {
            kind,
            request,
            runs: runs_total,
            inputs,
        } = *new;
        // Keys are the client's: scoped to its tenant.
        let scoped = idempotency_key.map(|k| format!("{tenant}\u{1f}{k}"));
        let idempotency_key = scoped.as_deref();
        if let Some(key) = idempotency_key {
            if let Some(job) = self.job_by_key(key).await? {
                return Ok((job, false));
            }
        }
        let id = uuid::Uuid::new_v4().to_string();
        let mut tx = self.pool.begin().await?;
        let first = inputs.first();
        let inserted = sqlx::query(
            "INSERT INTO jobs (id, state, request, idempotency_key, created_at, runs_total, ground_motion_id, bridge_response_id, tenant, kind)
             VALUES ($1, 'queued', $2, $3, $4, $5, $6, $7, $8, $9) ON CONFLICT (idempotency_key) DO NOTHING",
        )
        .bind(&id)
        .bind(request)
        .bind(idempotency_key)
        .bind(now_rfc3339())
        .bind(runs_total as i64)
        .bind(first.map(|i| i.0))
        .bind(first.and_then(|i| i.1))
        .bind(tenant)
        .bind(kind)
        .execute(&mut *tx)
        .await?;
        if inserted.rows_affected() == 1 {
            for (ground_motion, bridge_response) in inputs {
                sqlx::query(
                    "INSERT INTO job_inputs (job_id, ground_motion_id, bridge_response_id) VALUES ($1, $2, $3)",
                )
                .bind(&id)
                .bind(*ground_motion)
                .bind(*bridge_response)
                .execute(&mut *tx)
                .await?;
            }
            for (index, runs) in
                crate::service::jobs::queue::shard_ranges(runs_total, runs_per_shard)
                    .into_iter()
                    .enumerate()
            {
                sqlx::query(
                    "INSERT INTO shards (job_id, shard_index, first_run, end_run, state) VALUES ($1, $2, $3, $4, 'queued')",
                )
                .bind(&id)
                .bind(index as i64)
                .bind(runs.start as i64)
                .bind(runs.end as i64)
                .execute(&mut *tx)
                .await?;
            }
            self.notify(&mut *tx, crate::service::jobs::queue::channel::WORK, "")
                .await?;
        }
        tx.commit().await?;
        if inserted.rows_affected() == 0 {
            // Lost a race with a retry carrying the same key: that one wins.
            let key = idempotency_key.unwrap_or_default();
            let job = self
                .job_by_key(key)
                .await?
                .ok_or(sqlx::Error::RowNotFound)?;
            return Ok((job, false));
        }
        let job = self.job(&id).await?.ok_or(sqlx::Error::RowNotFound)?;
        Ok((job, true))
    }

    async fn job_by_key(&self, key: &str) -> Result<Option<Job>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM jobs WHERE idempotency_key = $1")
            .bind(key)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.as_ref().map(job_from_row))
    }

    /// One job of `tenant`.
    pub async fn job_of(&self, id: &str, tenant: &str) -> Result<Option<Job>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM jobs WHERE id = $1 AND tenant = $2")
            .bind(id)
            .bind(tenant)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.as_ref().map(job_from_row))
    }

    /// The tenant owning a ground motion (`"ground_motions"`) or a bridge response
    /// (`"bridge_responses"`).
    pub async fn owner(&self, table: InputTable, id: &str) -> Result<Option<String>, sqlx::Error> {
        let sql = match table {
            InputTable::GroundMotions => "SELECT tenant FROM ground_motions WHERE id = $1",
            InputTable::BridgeResponses => "SELECT tenant FROM bridge_responses WHERE id = $1",
        };
        sqlx::query_scalar(sql)
            .bind(id)
            .fetch_optional(&self.pool)
            .await
    }

    /// One job.
    pub async fn job(&self, id: &str) -> Result<Option<Job>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM jobs WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.as_ref().map(job_from_row))
    }

    /// Records the result of one run, and its time histories when kept (idempotent: a
    /// re-run writes the same rows).
    pub async fn put_run(
        &self,
        job_id: &str,
        run_index: usize,
        summary: &str,
        history: Option<&crate::sim::TimeHistory>,
    ) -> Result<(), sqlx::Error> {
        let mut tx = self.pool.begin().await?;
        if self.backend == Backend::Postgres {
            // A run's rows need not reach the disk before the worker goes on: a crash of
            // PostgreSQL may lose them while the worker carries on, but a shard is marked
            // done only when every one of its runs is found stored (`complete_shard`,
            // committed synchronously), so lost runs run again. This saves one WAL flush
            // per run, which under load is what status reads wait behind.
            sqlx::query("SET LOCAL synchronous_commit = off")
                .execute(&mut *tx)
                .await?;
        }
        // Written once: a run computed again (its shard re-run after a lease expired)
        // gives the same result, and the first stays.
        let inserted = sqlx::query(
            "INSERT INTO run_results (job_id, run_index, summary) VALUES ($1, $2, $3)
             ON CONFLICT (job_id, run_index) DO NOTHING",
        )
        .bind(job_id)
        .bind(run_index as i64)
        .bind(summary)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        if let Some(h) = history {
            let names: Vec<&str> = h.channels.iter().map(|(c, _)| c.name()).collect();
            let mut series: Vec<&[f64]> = vec![&h.t_s];
            series.extend(h.channels.iter().map(|(_, v)| v.as_slice()));
            sqlx::query(
                "INSERT INTO run_histories (job_id, run_index, channels, samples, data) VALUES ($1, $2, $3, $4, $5)
                 ON CONFLICT (job_id, run_index) DO UPDATE
                 SET channels = excluded.channels, samples = excluded.samples, data = excluded.data",
            )
            .bind(job_id)
            .bind(run_index as i64)
            .bind(serde_json::to_string(&names).unwrap_or_default())
            .bind(h.t_s.len() as i64)
            .bind(self::arrays::encode(&series))
            .execute(&mut *tx)
            .await?;
        }
        sqlx::query("UPDATE jobs SET runs_done = runs_done + $2 WHERE id = $1")
            .bind(job_id)
            .bind(inserted as i64)
            .execute(&mut *tx)
            .await?;
        self.notify(
            &mut *tx,
            crate::service::jobs::queue::channel::CHANGE,
            job_id,
        )
        .await?;
        tx.commit().await
    }

    /// The indices of the runs of `job_id` in `runs` already stored (a shard run again
    /// after a crash or a shutdown skips them).
    pub async fn stored_runs(
        &self,
        job_id: &str,
        runs: std::ops::Range<usize>,
    ) -> Result<Vec<i64>, sqlx::Error> {
        sqlx::query_scalar(
            "SELECT run_index FROM run_results WHERE job_id = $1 AND run_index >= $2 AND run_index < $3",
        )
        .bind(job_id)
        .bind(runs.start as i64)
        .bind(runs.end as i64)
        .fetch_all(&self.pool)
        .await
    }

    /// Records a batch of finished runs of a study in one transaction (each run written
    /// once) and counts the new ones in its progress.
    pub async fn put_runs(
        &self,
        job_id: &str,
        runs: &[(usize, String)],
    ) -> Result<(), sqlx::Error> {
        let mut tx = self.pool.begin().await?;
        if self.backend == Backend::Postgres {
            // As in `put_run`: the shard's end checks that every run is stored.
            sqlx::query("SET LOCAL synchronous_commit = off")
                .execute(&mut *tx)
                .await?;
        }
        let mut inserted = 0;
        for (index, summary) in runs {
            inserted += sqlx::query(
                "INSERT INTO run_results (job_id, run_index, summary) VALUES ($1, $2, $3)
                 ON CONFLICT (job_id, run_index) DO NOTHING",
            )
            .bind(job_id)
            .bind(*index as i64)
            .bind(summary)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        }
        // An increment, not a count: shards of one study are stored concurrently, and
        // the row lock orders the increments.
        sqlx::query("UPDATE jobs SET runs_done = runs_done + $2 WHERE id = $1")
            .bind(job_id)
            .bind(inserted as i64)
            .execute(&mut *tx)
            .await?;
        self.notify(
            &mut *tx,
            crate::service::jobs::queue::channel::CHANGE,
            job_id,
        )
        .await?;
        tx.commit().await
    }

    /// Stored runs of a job with an index above `after`, at most `limit`, in index order.
    pub async fn runs_page(
        &self,
        job_id: &str,
        after: i64,
        limit: i64,
    ) -> Result<Vec<(i64, String)>, sqlx::Error> {
        sqlx::query_as(
            "SELECT run_index, summary FROM run_results WHERE job_id = $1 AND run_index > $2
             ORDER BY run_index LIMIT $3",
        )
        .bind(job_id)
        .bind(after)
        .bind(limit)
        .fetch_all(&self.pool)
        .await
    }

    /// The kept time histories of one run: channel names and columns (time first).
    pub async fn run_history(
        &self,
        job_id: &str,
        run_index: i64,
    ) -> Result<Option<(Vec<String>, Vec<Vec<f64>>)>, sqlx::Error> {
        let row = sqlx::query("SELECT channels, samples, data FROM run_histories WHERE job_id = $1 AND run_index = $2")
            .bind(job_id)
            .bind(run_index)
            .fetch_optional(&self.pool)
            .await?;
        let Some(row) = row else { return Ok(None) };
        let names: Vec<String> = serde_json::from_str(row.get::<&str, _>("channels"))
            .map_err(|e| sqlx::Error::Decode(e.into()))?;
        let samples: i64 = row.get("samples");
        let data: Vec<u8> = row.get("data");
        let columns = self::arrays::decode(&data, names.len() + 1, samples as usize)
            .map_err(|e| sqlx::Error::Decode(e.into()))?;
        Ok(Some((names, columns)))
    }

    /// Asks a job to stop: one no worker runs is cancelled at once, a running one when
    /// its workers have stopped (they are told at once). Returns the job after the request.
    pub async fn cancel(&self, id: &str) -> Result<Option<Job>, sqlx::Error> {
        // Statements of their own, not one transaction: a claim locks a shard and then
        // its job, so locking the job and then its shards here could deadlock.
        sqlx::query("UPDATE jobs SET cancel_requested = 1 WHERE id = $1")
            .bind(id)
            .execute(&self.pool)
            .await?;
        self.stop_other_shards(id).await?;
        self.finish_cancelled(Some(id)).await?;
        self.job(id).await
    }

    /// Whether the client asked to cancel `id`.
    pub async fn cancel_requested(&self, id: &str) -> Result<bool, sqlx::Error> {
        let flag: Option<i64> =
            sqlx::query_scalar("SELECT cancel_requested FROM jobs WHERE id = $1")
                .bind(id)
                .fetch_optional(&self.pool)
                .await?;
        Ok(flag.unwrap_or(1) != 0)
    }

    /// The stored run summaries of a job, in run order (JSON texts).
    pub async fn runs(&self, id: &str) -> Result<Vec<String>, sqlx::Error> {
        sqlx::query_scalar("SELECT summary FROM run_results WHERE job_id = $1 ORDER BY run_index")
            .bind(id)
            .fetch_all(&self.pool)
            .await
    }
}

#[cfg(test)]
mod tests {
    use super::now_rfc3339;

    #[test]
    fn timestamps_are_rfc3339_utc() {
        let t = now_rfc3339();
        assert!(
            t.starts_with("20") && t.ends_with('Z') && &t[10..11] == "T",
            "{t}"
        );
        assert!(
            time::OffsetDateTime::parse(&t, &time::format_description::well_known::Rfc3339).is_ok()
        );
        // Fixed width: text order is time order.
        assert_eq!(t.len(), "2026-12-12T13:48:46.123456Z".len(), "{t}");
    }
}
