//! A soak: the real binary on the embedded database under a bounded mixed load for
//! `QD_SOAK_S` seconds (default 1 800) — uploads and reads of records, simulation and
//! study submissions, cancellations, listings, health and metrics from four client
//! threads, at most about 4 uploads, 5 simulations, 1 study and 50 reads a second — with
//! SIGKILL and a restart every `QD_SOAK_KILL_S` seconds (default 60).
//!
//! Before each kill it samples the process: resident memory, open file descriptors, and
//! the database's size on disk. At the end every accepted job must have reached a final
//! state (succeeded, or cancelled when it was asked to be), none failed or lost, and the
//! database must pass `PRAGMA integrity_check`. `cargo bench --bench soak`; results in
//! BENCHMARKS.md.

#[path = "../tests/common/mod.rs"]
mod common;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use common::{Backend, Db, Server};
use reqwest::blocking::Client;
use serde_json::{json, Value};

fn seconds(var: &str, default: u64) -> Duration {
    Duration::from_secs(
        std::env::var(var)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default),
    )
}

/// What the clients did: answers by class, and the jobs accepted.
#[derive(Default)]
struct Tally {
    ok: AtomicUsize,
    client_errors: AtomicUsize,
    server_errors: AtomicUsize,
    /// 503s: load shed (queue full, too many requests) with Retry-After, a right answer.
    shed: AtomicUsize,
    unreachable: AtomicUsize,
    /// (id, path of the job, cancel asked)
    jobs: Mutex<Vec<(String, String, bool)>>,
}

impl Tally {
    fn count(&self, status: Option<u16>) {
        let counter = match status {
            Some(200..=299) => &self.ok,
            Some(400..=499) => &self.client_errors,
            Some(503) => &self.shed,
            Some(_) => &self.server_errors,
            None => &self.unreachable,
        };
        counter.fetch_add(1, Ordering::Relaxed);
    }
}

/// A record of 10 s at 100 Hz, in gal, different for each `k`.
fn record(k: usize) -> String {
    let mut text = String::from("# time [s], acceleration [gal]\n");
    for i in 0..1000 {
        let t = i as f64 * 0.01;
        let a =
            50.0 * (t / 2.0).min(1.0) * (std::f64::consts::TAU * (1.0 + k as f64 * 1e-3) * t).sin();
        text.push_str(&format!("{t:.2} {a:.5}\n"));
    }
    text
}

/// Resident memory [MiB] and open file descriptors of `pid`.
fn process_sample(pid: u32) -> (f64, usize) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let rss_kib: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN);
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count());
    (rss_kib / 1024.0, fds)
}

/// The database's files [MiB].
fn database_mib(db: &Db) -> f64 {
    std::fs::read_dir(db.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("quakedrive.sqlite")
        })
        .map(|e| e.metadata().map_or(0, |m| m.len()))
        .sum::<u64>() as f64
        / (1024.0 * 1024.0)
}

fn main() {
    let length = seconds("QD_SOAK_S", 1800);
    let kill_every = seconds("QD_SOAK_KILL_S", 60);
    let db = Db::new(Backend::Sqlite).unwrap();
    let flags = ["--workers", "2", "--lease-s", "5"];
    let server = Server::start(&db, &flags);
    let base = Arc::new(RwLock::new(server.base.clone()));
    let mut server = Some(server);
    let tally = Arc::new(Tally::default());
    let stop = Arc::new(AtomicBool::new(false));
    let started = Instant::now();

    let client = || {
        Client::builder()
            .timeout(Duration::from_secs(30))
            .build()
            .unwrap()
    };
    let url = |base: &RwLock<String>, path: &str| format!("{}{path}", base.read().unwrap());
    let mut clients = Vec::new();
    for role in 0..4 {
        let (base, tally, stop) = (base.clone(), tally.clone(), stop.clone());
        clients.push(std::thread::spawn(move || {
            let c = client();
            let mut k = 0usize;
            while !stop.load(Ordering::Relaxed) {
                k += 1;
                let answer = match role {
                    // Uploads, and a read of what was stored.
                    0 => c
                        .post(url(&base, "/v1/ground-motions?units=gal"))
                        .body(record(k))
                        .send(),
                    // Simulations, every third cancelled at once.
                    1 => {
                        let body = json!({"field": "example", "vehicles": [
                            {"vehicle": "car", "speed_m_s": 10.0 + (k % 20) as f64, "duration_s": 4.0},
                            {"vehicle": "bus", "speed_m_s": 15.0, "duration_s": 4.0}]});
                        let r = c.post(url(&base, "/v1/simulations")).json(&body).send();
                        if let Ok(r) = r {
                            let status = r.status().as_u16();
                            if status == 202 {
                                let job: Value = r.json().unwrap_or_default();
                                let id = job["id"].as_str().unwrap_or_default().to_owned();
                                let cancel = k.is_multiple_of(3);
                                if cancel {
                                    let answer = c
                                        .post(url(&base, &format!("/v1/simulations/{id}/cancel")))
                                        .send();
                                    tally.count(answer.ok().map(|a| a.status().as_u16()));
                                }
                                tally.jobs.lock().unwrap().push((
                                    id,
                                    "/v1/simulations".into(),
                                    cancel,
                                ));
                            }
                            tally.count(Some(status));
                        } else {
                            tally.count(None);
                        }
                        std::thread::sleep(Duration::from_millis(200));
                        continue;
                    }
                    // Small studies.
                    2 => {
                        let body = json!({"fields": ["example"], "sweeps": [{
                            "vehicles": ["car", "truck"],
                            "speeds_m_s": {"from": 5, "to": 25, "step": 5}}],
                            "duration_s": 4.0, "measures": "whole_run"});
                        let r = c.post(url(&base, "/v1/studies")).json(&body).send();
                        if let Ok(r) = r {
                            let status = r.status().as_u16();
                            if status == 202 {
                                let job: Value = r.json().unwrap_or_default();
                                let id = job["id"].as_str().unwrap_or_default().to_owned();
                                tally.jobs.lock().unwrap().push((id, "/v1/studies".into(), false));
                            }
                            tally.count(Some(status));
                        } else {
                            tally.count(None);
                        }
                        std::thread::sleep(Duration::from_millis(1000));
                        continue;
                    }
                    // Reads.
                    _ => {
                        let path = ["/v1/simulations?limit=20", "/v1/ground-motions?limit=20", "/healthz", "/metrics", "/v1/jobs?limit=20"][k % 5];
                        c.get(url(&base, path)).send()
                    }
                };
                match answer {
                    Ok(r) => tally.count(Some(r.status().as_u16())),
                    Err(_) => tally.count(None),
                }
                // Bounded: 4 uploads and 50 reads a second at most.
                std::thread::sleep(Duration::from_millis(if role == 0 { 250 } else { 20 }));
            }
        }));
    }

    println!("minute | RSS MiB | open fds | database MiB | jobs accepted");
    let mut samples = Vec::new();
    let mut next_kill = kill_every;
    while started.elapsed() < length {
        std::thread::sleep(Duration::from_millis(200));
        if started.elapsed() < next_kill {
            continue;
        }
        next_kill += kill_every;
        let s = server.take().unwrap();
        let (rss, fds) = process_sample(s.child.id());
        let size = database_mib(&db);
        let jobs = tally.jobs.lock().unwrap().len();
        println!(
            "{:>6.1} | {rss:>7.1} | {fds:>8} | {size:>12.1} | {jobs}",
            started.elapsed().as_secs_f64() / 60.0
        );
        samples.push((rss, fds, size));
        s.kill();
        let s = Server::start(&db, &flags);
        *base.write().unwrap() = s.base.clone();
        server = Some(s);
    }
    stop.store(true, Ordering::Relaxed);
    for c in clients {
        c.join().unwrap();
    }

    // Every accepted job ends: succeeded, or cancelled if asked; none failed or lost.
    let s = server.take().unwrap();
    let c = client();
    let jobs = tally.jobs.lock().unwrap().clone();
    let drained = Instant::now();
    let (mut succeeded, mut cancelled) = (0, 0);
    for (id, path, cancel_asked) in &jobs {
        loop {
            let job: Value = c
                .get(s.url(&format!("{path}/{id}")))
                .send()
                .and_then(|r| r.json())
                .unwrap_or_else(|e| panic!("job {id}: {e}"));
            match job["state"].as_str() {
                Some("succeeded") => {
                    succeeded += 1;
                    break;
                }
                Some("cancelled") if *cancel_asked => {
                    cancelled += 1;
                    break;
                }
                Some("queued" | "running") => {
                    assert!(drained.elapsed() < Duration::from_secs(900), "{job}");
                    std::thread::sleep(Duration::from_millis(200));
                }
                _ => panic!("job {id} ended wrongly: {job}"),
            }
        }
    }
    let (rss, fds) = process_sample(s.child.id());
    let size = database_mib(&db);
    println!(
        "{:>6.1} | {rss:>7.1} | {fds:>8} | {size:>12.1} | {} (after the drain)",
        started.elapsed().as_secs_f64() / 60.0,
        jobs.len()
    );
    s.kill();
    let check = common::on_postgres(async {
        use sqlx::Connection;
        let url = format!("sqlite://{}", db.path().join("quakedrive.sqlite").display());
        let mut conn = sqlx::SqliteConnection::connect(&url).await?;
        let ok: String = sqlx::query_scalar("PRAGMA integrity_check")
            .fetch_one(&mut conn)
            .await?;
        conn.close().await?;
        Ok(ok)
    })
    .unwrap();
    let max = |f: fn(&(f64, usize, f64)) -> f64| samples.iter().map(f).fold(0.0, f64::max);
    println!(
        "\n{} kills over {:.0} min; answers: {} 2xx, {} 4xx, {} 503 (shed), {} other 5xx, {} unreachable (during restarts)",
        samples.len(),
        length.as_secs_f64() / 60.0,
        tally.ok.load(Ordering::Relaxed),
        tally.client_errors.load(Ordering::Relaxed),
        tally.shed.load(Ordering::Relaxed),
        tally.server_errors.load(Ordering::Relaxed),
        tally.unreachable.load(Ordering::Relaxed),
    );
    println!(
        "jobs: {} accepted, {succeeded} succeeded, {cancelled} cancelled as asked, 0 failed or lost; \
         largest RSS {:.1} MiB, most fds {}; integrity_check: {check}",
        jobs.len(),
        max(|s| s.0),
        max(|s| s.1 as f64),
    );
    assert_eq!(check, "ok");
    assert_eq!(
        tally.server_errors.load(Ordering::Relaxed),
        0,
        "5xx answers other than 503"
    );
}
