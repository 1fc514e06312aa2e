//! The queue's bookkeeping on a real database, driven through the store as the workers
//! drive it, with leases short enough to expire between two statements: which attempts
//! count towards `--max-attempts`, what a restart of the embedded database's process
//! counts as, which leases a heartbeat renews, and when a silent worker stops counting.
//! Each test runs on SQLite and, when one is reachable, on PostgreSQL (see
//! `tests/common`). No timing decides an outcome: every lease that must expire is 1 ms
//! long and waited out, and every one that must not is a minute.

mod common;

use std::time::Duration;

use common::{on_postgres, Backend, Db};
use quakedrive::service::store::{Database, JobState, NewJob, Store};

const MINUTE_MS: i64 = 60_000;

async fn open(db: &Db) -> Store {
    let database = match &db.postgres {
        Some((_, url)) => Database::Url(url.clone()),
        None => Database::SqliteDir(db.path().to_path_buf()),
    };
    Store::open(&database).await.expect("the store opens")
}

/// A study-kind job of `runs` runs in one shard.
async fn one_shard_job(store: &Store, runs: usize) -> String {
    let new = NewJob {
        kind: "study",
        request: "{}",
        runs,
        inputs: &[],
    };
    let (job, created) = store.insert_job(&new, runs, None, "t").await.unwrap();
    assert!(created);
    job.id
}

async fn store_runs(store: &Store, job: &str, runs: std::ops::Range<usize>) {
    let rows: Vec<(usize, String)> = runs.map(|i| (i, "{}".to_owned())).collect();
    store.put_runs(job, &rows).await.unwrap();
}

/// Long enough that a 1 ms lease has expired on the database's clock.
async fn expire() {
    tokio::time::sleep(Duration::from_millis(30)).await;
}

/// Runs `test` on a fresh store of each engine (the database itself outlives the
/// runtime: dropping it on PostgreSQL runs one of its own).
fn on_both(test: fn(Store) -> std::pin::Pin<Box<dyn std::future::Future<Output = ()>>>) {
    for backend in [Backend::Sqlite, Backend::Postgres] {
        let Some(db) = Db::new(backend) else { continue };
        on_postgres(async {
            test(open(&db).await).await;
            Ok(())
        })
        .unwrap();
    }
}

/// A long shard whose workers keep being lost still finishes while each of them stored
/// runs; the first attempt that stores nothing is, with `--max-attempts 1`, the last.
#[test]
fn only_attempts_that_stored_no_run_count_towards_the_limit() {
    on_both(|store| {
        Box::pin(async move {
            let job = one_shard_job(&store, 10).await;
            // Four workers in turn, each lost (its 1 ms lease expires) after storing runs.
            for (k, worker) in ["w1", "w2", "w3", "w4"].iter().enumerate() {
                let claim = store.claim_shard(worker, 1, 1).await.unwrap();
                let claim = claim.unwrap_or_else(|| panic!("{worker} claims the shard"));
                assert_eq!(claim.attempts, k as i64 + 1);
                store_runs(&store, &job, 2 * k..2 * k + 2).await;
                expire().await;
            }
            // The fifth attempt stores nothing and is lost: no sixth.
            let claim = store.claim_shard("w5", 1, 1).await.unwrap().unwrap();
            assert_eq!(claim.attempts, 5);
            expire().await;
            assert!(store.claim_shard("w6", 1, 1).await.unwrap().is_none());
            let reaped = store.reap(1, MINUTE_MS).await.unwrap();
            assert_eq!(reaped.failed_jobs, 1);
            let job = store.job(&job).await.unwrap().unwrap();
            assert_eq!(job.state, JobState::Failed);
            assert_eq!(job.runs_done, 8, "what was stored stays");
            let error = job.error.unwrap();
            assert!(
                error.starts_with("its worker w5 stopped renewing its lease")
                    && error.contains("on attempt 5; 1 of its attempts stored no new run (--max-attempts 1); given up"),
                "{error}"
            );
        })
    });
}

/// On the embedded database a starting process expires the leases its crashed
/// predecessor held: the crash is a lost attempt, counted when it stored nothing.
#[test]
fn restarts_count_as_lost_leases() {
    on_both(|store| {
        Box::pin(async move {
            let job = one_shard_job(&store, 5).await;
            let restart = || async { assert_eq!(store.release_all_running().await.unwrap(), 1) };
            let first = store
                .claim_shard("p1", MINUTE_MS, 2)
                .await
                .unwrap()
                .unwrap();
            assert_eq!(first.attempts, 1);
            // Crashed before storing anything: counted (1 of 2).
            restart().await;
            let second = store
                .claim_shard("p2", MINUTE_MS, 2)
                .await
                .unwrap()
                .unwrap();
            assert_eq!(second.attempts, 2);
            store_runs(&store, &job, 0..1).await;
            // Crashed after storing a run: not counted.
            restart().await;
            let third = store
                .claim_shard("p3", MINUTE_MS, 2)
                .await
                .unwrap()
                .unwrap();
            assert_eq!(third.attempts, 3);
            // Crashed before storing anything: 2 of 2, given up at the next look.
            restart().await;
            assert!(store
                .claim_shard("p4", MINUTE_MS, 2)
                .await
                .unwrap()
                .is_none());
            assert_eq!(store.reap(2, MINUTE_MS).await.unwrap().failed_jobs, 1);
            let job = store.job(&job).await.unwrap().unwrap();
            assert_eq!(job.state, JobState::Failed);
            let error = job.error.unwrap();
            assert!(
                error.contains("its worker p3 ")
                    && error.contains("2 of its attempts stored no new run (--max-attempts 2)"),
                "{error}"
            );
        })
    });
}

/// A store failure mid-shard queues it again; it fails the job only when the failing
/// attempts stored nothing `--max-attempts` times.
#[test]
fn store_failures_count_only_without_progress() {
    on_both(|store| {
        Box::pin(async move {
            let job = one_shard_job(&store, 5).await;
            let claim = store.claim_shard("w", MINUTE_MS, 2).await.unwrap().unwrap();
            store
                .retry_shard(&claim, "w", "disk I/O error", 2)
                .await
                .unwrap();
            let claim = store.claim_shard("w", MINUTE_MS, 2).await.unwrap().unwrap();
            assert_eq!(claim.attempts, 2, "queued again after 1 of 2");
            store_runs(&store, &job, 0..3).await;
            store
                .retry_shard(&claim, "w", "disk I/O error", 2)
                .await
                .unwrap();
            let claim = store.claim_shard("w", MINUTE_MS, 2).await.unwrap().unwrap();
            assert_eq!(claim.attempts, 3, "progress: still 1 of 2");
            store
                .retry_shard(&claim, "w", "disk I/O error", 2)
                .await
                .unwrap();
            let job = store.job(&job).await.unwrap().unwrap();
            assert_eq!(job.state, JobState::Failed);
            let error = job.error.unwrap();
            assert!(
                error.contains("failed on attempt 3; 2 of its attempts stored no new run (--max-attempts 2); last error: disk I/O error"),
                "{error}"
            );
        })
    });
}

/// A heartbeat renews only the shards the process says it runs: one whose end could not
/// be recorded (the database was down) is left to expire and run elsewhere, instead of
/// being renewed forever by a process that no longer runs it.
#[test]
fn a_heartbeat_renews_only_the_shards_still_running() {
    on_both(|store| {
        Box::pin(async move {
            let _job = one_shard_job(&store, 3).await;
            store.register_worker("w", "host", 1, 1).await.unwrap();
            let claim = store.claim_shard("w", 1, 3).await.unwrap().unwrap();
            let (held, known) = store
                .heartbeat("w", MINUTE_MS, &[claim.shard_id])
                .await
                .unwrap();
            assert_eq!((held, known), (vec![claim.shard_id], true));
            // Renewed for a minute: nobody else may claim it.
            expire().await;
            assert!(store.claim_shard("v", 1, 3).await.unwrap().is_none());
            // Back to a 1 ms lease; then the process no longer runs it, and its next
            // heartbeat (a minute's lease) leaves the shard's lease alone.
            let _ = store.heartbeat("w", 1, &[claim.shard_id]).await.unwrap();
            let (held, _) = store.heartbeat("w", MINUTE_MS, &[]).await.unwrap();
            assert!(held.is_empty());
            expire().await;
            let taken = store.claim_shard("v", MINUTE_MS, 3).await.unwrap();
            assert_eq!(taken.map(|c| c.attempts), Some(2));
        })
    });
}

/// A worker silent for a lease is removed and no longer counts as live; one that was
/// only slow finds out at its next heartbeat and registers again.
#[test]
fn silent_workers_are_removed_after_a_lease() {
    on_both(|store| {
        Box::pin(async move {
            store.register_worker("gone", "host", 1, 2).await.unwrap();
            store.register_worker("here", "host", 2, 3).await.unwrap();
            assert_eq!(store.live_workers(MINUTE_MS).await.unwrap(), (2, 5));
            tokio::time::sleep(Duration::from_millis(1500)).await;
            let (_, known) = store.heartbeat("here", MINUTE_MS, &[]).await.unwrap();
            assert!(known);
            // Lease 1 s: `gone` was silent for 1.5 s, `here` beat just now.
            store.reap(3, 1000).await.unwrap();
            assert_eq!(store.live_workers(MINUTE_MS).await.unwrap(), (1, 3));
            let (_, known) = store.heartbeat("gone", MINUTE_MS, &[]).await.unwrap();
            assert!(!known, "a removed worker is told so");
        })
    });
}
