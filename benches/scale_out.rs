//! Scale-out on one PostgreSQL database: what the queue costs and what worker processes
//! add. `cargo bench --bench scale_out`; results in BENCHMARKS.md.
//!
//! 1. Queue overhead: 2000 trivial jobs (one shard each) claimed and completed by 1, 2, 4
//!    and 8 concurrent claimers through the library's store (no solver, no HTTP): shards
//!    per second, i.e. claim + completion transactions. On SQLite too, for comparison.
//! 2. Study throughput: a 500-run study (2 vehicles x 25 speeds x 10 origins, 30 s each)
//!    submitted to an API process and run by worker processes: 1 process with 2 solver
//!    threads, 2 processes with 1, 2 processes with 2; and the single process of
//!    `--role all` on SQLite and PostgreSQL. Runs per second from submission to the end.
//!
//! Needs PostgreSQL at `QUAKEDRIVE_TEST_POSTGRES` (default
//! postgres://postgres@127.0.0.1:5432/postgres); skips the PostgreSQL parts without one.

#[path = "../tests/common/mod.rs"]
mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{client, get_json, Backend, Db, Server};
use quakedrive::service::store::{Database, NewJob, Store};
use serde_json::{json, Value};

const JOBS: usize = 2000;

/// Claims and completes every queued shard with `claimers` concurrent tasks; shards/s.
async fn drain(store: &Store, claimers: usize) -> f64 {
    for _ in 0..JOBS {
        let job = NewJob {
            kind: "simulation",
            request: "{}",
            runs: 1,
            inputs: &[],
        };
        store.insert_job(&job, 1, None, "bench").await.unwrap();
    }
    let started = Instant::now();
    let store = Arc::new(store.clone());
    let tasks: Vec<_> = (0..claimers)
        .map(|k| {
            let store = store.clone();
            tokio::spawn(async move {
                let worker = format!("bench:{k}");
                let mut done = 0;
                while let Some(claim) = store.claim_shard(&worker, 30_000, 3).await.unwrap() {
                    store.complete_shard(&claim, &worker).await.unwrap();
                    done += 1;
                }
                done
            })
        })
        .collect();
    let mut total = 0;
    for t in tasks {
        total += t.await.unwrap();
    }
    assert_eq!(total, JOBS, "every shard claimed exactly once");
    JOBS as f64 / started.elapsed().as_secs_f64()
}

fn queue_overhead(label: &str, database: Database) {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let store = Store::open(&database).await.unwrap();
        for claimers in [1, 2, 4, 8] {
            let rate = drain(&store, claimers).await;
            println!("queue {label}: {claimers} claimers: {rate:.0} shards/s (claim + complete)");
        }
    });
}

fn study() -> Value {
    json!({
        "fields": ["example"],
        "sweeps": [{
            "vehicles": ["car", "bus"],
            "speeds_m_s": {"from": 0, "to": 24, "step": 1},
            "origins": {"chainages_m": [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]},
        }],
    })
}

/// Submits the study to `api` and waits for its end; runs/s.
fn time_study(api: &Server) -> f64 {
    let c = client();
    let started = Instant::now();
    let r = c
        .post(api.url("/v1/studies"))
        .json(&study())
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    loop {
        let job = get_json(&c, api, format!("/v1/studies/{id}"));
        if job["state"] == "succeeded" {
            assert_eq!(job["runs_done"], 500);
            return 500.0 / started.elapsed().as_secs_f64();
        }
        assert!(
            job["state"] == "queued" || job["state"] == "running",
            "{job}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn study_throughput(label: &str, backend: Backend, processes: usize, threads: usize) {
    let Some(db) = Db::new(backend) else { return };
    let threads = threads.to_string();
    let mut workers = Vec::new();
    let api = if processes == 0 {
        Server::start(&db, &["--workers", &threads])
    } else {
        workers.extend(
            (0..processes)
                .map(|_| Server::start(&db, &["--role", "worker", "--workers", &threads])),
        );
        Server::start(&db, &["--role", "api"])
    };
    let rates: Vec<String> = (0..3).map(|_| format!("{:.0}", time_study(&api))).collect();
    println!("study {label}: {} runs/s", rates.join(", "));
    drop(workers);
}

fn main() {
    // `cargo bench` passes `--bench`; nothing to parse.
    let sqlite = tempfile::tempdir().unwrap();
    queue_overhead("sqlite", Database::SqliteDir(sqlite.path().to_owned()));
    if let Some(db) = Db::new(Backend::Postgres) {
        let url = db.postgres.as_ref().unwrap().1.clone();
        queue_overhead("postgres", Database::Url(url));
    }
    study_throughput(
        "sqlite, one process (--role all), 2 threads",
        Backend::Sqlite,
        0,
        2,
    );
    study_throughput(
        "postgres, one process (--role all), 2 threads",
        Backend::Postgres,
        0,
        2,
    );
    study_throughput(
        "postgres, API + 1 worker process x 2 threads",
        Backend::Postgres,
        1,
        2,
    );
    study_throughput(
        "postgres, API + 2 worker processes x 1 thread",
        Backend::Postgres,
        2,
        1,
    );
    study_throughput(
        "postgres, API + 2 worker processes x 2 threads",
        Backend::Postgres,
        2,
        2,
    );
}
