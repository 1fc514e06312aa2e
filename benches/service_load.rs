//! The service under load, on loopback: the real binary, a load generator of client
//! threads in this process (like oha or wrk, which are not installed here).
//!
//! 1. Upload a 91-node x 3-direction x 10 000-step OpenSees response (three recorder files,
//!    ~26 MB of text) and time it; then time a submission on it with a cold field cache
//!    (the stored arrays are read back, decompressed and checked).
//! 2. Status reads (`GET /v1/simulations/{id}`) from 16 client threads for 10 s while both
//!    workers are saturated with long jobs: requests/s, p50, p99.
//! 3. Submissions (`POST /v1/simulations`, one short car run each) from 8 threads for 5 s.
//!
//! On SQLite always, and on PostgreSQL when `QUAKEDRIVE_TEST_POSTGRES` (default
//! postgres://postgres@127.0.0.1:5432/postgres) answers. `cargo bench --bench service_load`;
//! results in BENCHMARKS.md. `QD_BENCH_CLIENTS=N` changes the number of status-reading
//! clients; `QD_BENCH_IDLE=1` reads with idle workers instead.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use common::{Backend, Db, Server};

use reqwest::blocking::Client;
use serde_json::{json, Value};

/// The service's flags for a load test: both workers, limits out of the way.
const SERVE: &[&str] = &[
    "--workers",
    "2",
    "--queue-depth",
    "1000000",
    "--max-requests",
    "4096",
];

/// `threads` clients calling `request` for `length`; requests/s and latency percentiles.
fn load(
    threads: usize,
    length: Duration,
    request: impl Fn(&Client) -> bool + Sync,
) -> (f64, Duration, Duration, usize) {
    let started = Instant::now();
    let mut latencies: Vec<Duration> = Vec::new();
    let mut failures = 0;
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let client = Client::builder()
                        .timeout(Duration::from_secs(30))
                        .build()
                        .unwrap();
                    let (mut times, mut failed) = (Vec::new(), 0);
                    while started.elapsed() < length {
                        let t = Instant::now();
                        if !request(&client) {
                            failed += 1;
                        }
                        times.push(t.elapsed());
                    }
                    (times, failed)
                })
            })
            .collect();
        for w in workers {
            let (times, failed) = w.join().unwrap();
            latencies.extend(times);
            failures += failed;
        }
    });
    let elapsed = started.elapsed().as_secs_f64();
    latencies.sort();
    let at = |q: f64| latencies[((latencies.len() as f64 * q) as usize).min(latencies.len() - 1)];
    (
        latencies.len() as f64 / elapsed,
        at(0.5),
        at(0.99),
        failures,
    )
}

fn opensees_files(nodes: usize, steps: usize, dt: f64) -> (String, [String; 3]) {
    let mut table = String::from("node_id,x_m\n");
    for j in 0..nodes {
        table.push_str(&format!("{},{}\n", 1001 + j, 14.75 * j as f64));
    }
    let file = |dof: usize| {
        let mut out = String::with_capacity(steps * (nodes + 1) * 14);
        for k in 0..steps {
            let t = k as f64 * dt;
            out.push_str(&format!("{t:.2}"));
            for j in 0..nodes {
                let shape = (std::f64::consts::PI * j as f64 / (nodes - 1) as f64).sin();
                let a = (1.0 + dof as f64) * 0.3 * shape * (std::f64::consts::TAU * 0.8 * t).sin();
                out.push_str(&format!(" {a:.6e}"));
            }
            out.push('\n');
        }
        out
    };
    (table, [file(0), file(1), file(2)])
}

fn run_on(label: &str, db: &Db) {
    let s = Server::start(db, SERVE);
    let c = Client::builder()
        .timeout(Duration::from_secs(120))
        .build()
        .unwrap();
    let url = |p: &str| format!("{}{p}", s.base);

    // 1. Upload and reload.
    let (dt, steps) = (0.01, 10_000);
    let record: String = (0..steps)
        .map(|k| {
            format!(
                "{:.2} {:.6}\n",
                k as f64 * dt,
                0.2 * (k as f64 * 0.05).sin()
            )
        })
        .collect();
    let gm: Value = c
        .post(url(
            "/v1/ground-motions?units=g&axes=X%3D%231,Y%3D%231,Z%3D%231",
        ))
        .body(record)
        .send()
        .unwrap()
        .json()
        .unwrap();
    let gm_id = gm["ground_motion"]["id"].as_str().unwrap().to_owned();
    let (table, files) = opensees_files(91, steps, dt);
    let text_mb = files.iter().map(String::len).sum::<usize>() as f64 / 1e6;
    let mut uploads = Vec::new();
    let mut br_id = String::new();
    for _ in 0..3 {
        let form = reqwest::blocking::multipart::Form::new()
            .part(
                "nodes",
                reqwest::blocking::multipart::Part::text(table.clone()).file_name("nodes.csv"),
            )
            .part(
                "X",
                reqwest::blocking::multipart::Part::text(files[0].clone()).file_name("deck_X.out"),
            )
            .part(
                "Y",
                reqwest::blocking::multipart::Part::text(files[1].clone()).file_name("deck_Y.out"),
            )
            .part(
                "Z",
                reqwest::blocking::multipart::Part::text(files[2].clone()).file_name("deck_Z.out"),
            );
        let t = Instant::now();
        let r = c
            .post(url(&format!("/v1/bridge-responses?ground_motion={gm_id}")))
            .multipart(form)
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 201);
        uploads.push(t.elapsed());
        let br: Value = r.json().unwrap();
        br_id = br["bridge_response"]["id"].as_str().unwrap().to_owned();
    }
    // A fresh process: the field cache is cold, the submission reads the stored arrays.
    drop(s);
    let s = Server::start(db, SERVE);
    let url = |p: &str| format!("{}{p}", s.base);
    let t = Instant::now();
    let r = c
        .post(url("/v1/simulations"))
        .json(
            &json!({"field": {"ground_motion": gm_id, "bridge_response": br_id},
                      "vehicles": [{"vehicle": "car", "speed_m_s": 20.0, "duration_s": 1.0}]}),
        )
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let reload = t.elapsed();
    println!(
        "{label}: upload of 91 x 3 x {steps} ({text_mb:.1} MB of text): {:?}; cold reload and submission: {reload:?}",
        uploads
    );

    // 2. Status reads while the workers are saturated.
    let long: Vec<Value> = (0..1000)
        .map(|_| json!({"vehicle": "bus", "speed_m_s": 0.0}))
        .collect();
    let mut ids = Vec::new();
    let busy_jobs = if std::env::var_os("QD_BENCH_IDLE").is_some() {
        1
    } else {
        4
    };
    let long: Vec<Value> = if busy_jobs == 1 {
        long[..1].to_vec()
    } else {
        long
    };
    for _ in 0..busy_jobs {
        let job: Value = c
            .post(url("/v1/simulations"))
            .json(&json!({"field": "example", "vehicles": long}))
            .send()
            .unwrap()
            .json()
            .unwrap();
        ids.push(job["id"].as_str().unwrap().to_owned());
    }
    std::thread::sleep(Duration::from_millis(500));
    let status_url = url(&format!("/v1/simulations/{}", ids[0]));
    let clients: usize = std::env::var("QD_BENCH_CLIENTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(16);
    let (rate, p50, p99, failed) = load(clients, Duration::from_secs(10), |client| {
        client
            .get(&status_url)
            .send()
            .is_ok_and(|r| r.status().is_success())
    });
    let running: Value = c.get(&status_url).send().unwrap().json().unwrap();
    println!(
        "{label}: status reads, {clients} clients, workers busy (job {}): {rate:.0}/s, p50 {p50:?}, p99 {p99:?}, {failed} failed",
        running["state"]
    );

    // 3. Submissions.
    let submit_url = url("/v1/simulations");
    let small = json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 20.0, "duration_s": 1.0}]});
    let (rate, p50, p99, failed) = load(8, Duration::from_secs(5), |client| {
        client
            .post(&submit_url)
            .json(&small)
            .send()
            .is_ok_and(|r| r.status().as_u16() == 202)
    });
    println!(
        "{label}: submissions, 8 clients: {rate:.0}/s, p50 {p50:?}, p99 {p99:?}, {failed} failed"
    );
}

fn main() {
    // `cargo bench` passes `--bench`; nothing to parse.
    for (label, backend) in [("sqlite", Backend::Sqlite), ("postgres", Backend::Postgres)] {
        // Without a PostgreSQL server, Db::new says so and the run is skipped.
        if let Some(db) = Db::new(backend) {
            run_on(label, &db);
        }
    }
}
