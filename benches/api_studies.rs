//! Studies through the API, submission to `succeeded`, on the real binary over loopback
//! with the embedded SQLite database and its default 2 workers:
//!
//! 1. the paper's full Fig. 6 study (2 earthquakes x 3 vehicles x 107 runs = 642) on the
//!    bundled example twice, with `measures` `window` (the default) and `whole_run`, and
//!    with the batch solver off (`--simd off`);
//! 2. a new record -> its deck response on the built-in viaduct's modes -> a 1000-vehicle
//!    traffic snapshot on it -> the ranking: from the upload to the ranking in hand;
//! 3. studies of 2 s runs, about 1 000 and 100 000 of them: runs per second, and the
//!    server's peak resident memory (VmHWM) after each.
//!
//! `cargo bench --bench api_studies`; results in BENCHMARKS.md.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use common::{client, get_json, Backend, Db, Server};
use serde_json::{json, Value};

/// Submits `body` to `path`, waits for `succeeded`; the job.
fn run(c: &reqwest::blocking::Client, s: &Server, path: &str, body: &Value) -> Value {
    let r = c.post(s.url(path)).json(body).send().unwrap();
    assert_eq!(r.status().as_u16(), 202, "{}", r.text().unwrap_or_default());
    let job: Value = r.json().unwrap();
    let link = job["links"]["self"].as_str().unwrap().to_owned();
    loop {
        let job = get_json(c, s, &link);
        match job["state"].as_str() {
            Some("succeeded") => return job,
            Some("queued" | "running") => std::thread::sleep(Duration::from_millis(5)),
            _ => panic!("{job}"),
        }
    }
}

fn fig6(s: &Server, measures: &str) -> f64 {
    let c = client();
    let body = json!({"fields": ["example", "example"], "paper": "fig6", "measures": measures});
    let started = Instant::now();
    let job = run(&c, s, "/v1/studies", &body);
    assert_eq!(job["runs_done"], 642);
    started.elapsed().as_secs_f64()
}

/// The operator's path: a record arrives, the bridge's deck response is computed from its
/// modes, the vehicles on it now are assessed and ranked.
fn record_to_ranking(s: &Server, record: &str) -> (f64, f64) {
    let c = client();
    let started = Instant::now();
    let r = c
        .post(s.url("/v1/ground-motions?name=bench%20record"))
        .header("content-type", "application/octet-stream")
        .body(record.to_owned())
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap_or_default());
    let gm = r.json::<Value>().unwrap()["ground_motion"]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let response = run(
        &c,
        s,
        "/v1/bridge-models/example-viaduct-modes/responses",
        &json!({"ground_motion": gm}),
    );
    let deck = response["id"].as_str().unwrap().to_owned();
    let deck_done = started.elapsed().as_secs_f64();
    let presets = ["car", "bus", "truck"];
    let runs: Vec<Value> = (0..1000)
        .map(|i| {
            json!({
                "label": format!("vehicle {i}"),
                "vehicle": presets[i % 3],
                "chainage_m": (i as f64 * 1.33) % 1330.0,
                "speed_m_s": 10.0 + (i % 20) as f64,
                "lane_offset_m": if i % 2 == 0 { 1.75 } else { -1.75 },
                "travel": if i % 2 == 0 { "increasing_chainage" } else { "decreasing_chainage" },
            })
        })
        .collect();
    let body = json!({
        "fields": [{"ground_motion": gm, "bridge_response": deck}],
        "runs": runs,
    });
    let study = run(&c, s, "/v1/studies", &body);
    let id = study["id"].as_str().unwrap();
    let ranking = get_json(&c, s, format!("/v1/studies/{id}/ranking"));
    let listed = |k: &str| ranking[k].as_array().map_or(0, Vec::len);
    assert_eq!(listed("ranking") + listed("off_deck"), 1000, "{ranking}");
    (deck_done, started.elapsed().as_secs_f64())
}

/// A sweep of 2 s runs of the three presets: `speeds` x `origins` x 3 runs.
fn short_runs(speeds: usize, origins: usize) -> Value {
    json!({
        "fields": ["example"],
        "duration_s": 2.0,
        "sweeps": [{
            "vehicles": ["car", "bus", "truck"],
            "speeds_m_s": {"from": 1.0, "to": 1.0 + 0.1 * (speeds - 1) as f64, "step": 0.1},
            "origins": {"chainages_m": (0..origins).map(|i| i as f64).collect::<Vec<f64>>()},
        }],
    })
}

/// Runs/s of a study and the server's peak resident memory after it [MB].
fn throughput(s: &Server, body: &Value) -> (usize, f64, f64) {
    let c = client();
    let started = Instant::now();
    let job = run(&c, s, "/v1/studies", body);
    let runs = job["runs_done"].as_u64().unwrap() as usize;
    let rate = runs as f64 / started.elapsed().as_secs_f64();
    let status =
        std::fs::read_to_string(format!("/proc/{}/status", s.child.id())).unwrap_or_default();
    let peak_kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(f64::NAN);
    (runs, rate, peak_kb / 1024.0)
}

fn main() {
    let Some(db) = Db::new(Backend::Sqlite) else {
        return;
    };
    let (record, _, _) = common::tour_files();
    {
        let s = Server::start(&db, &[]);
        for (speeds, origins) in [(10, 34), (10, 34), (290, 114)] {
            let (runs, rate, peak) = throughput(&s, &short_runs(speeds, origins));
            println!("{runs} runs of 2 s: {rate:.0} runs/s, server peak RSS {peak:.0} MB");
        }
    }
    for (label, extra) in [
        ("batch solver", &[][..]),
        ("--simd off", &["--simd", "off"][..]),
    ] {
        let s = Server::start(&db, extra);
        for measures in ["window", "whole_run"] {
            let times: Vec<String> = (0..3)
                .map(|_| format!("{:.2}", fig6(&s, measures)))
                .collect();
            println!(
                "fig6 642 runs, {label}, measures {measures}: {} s",
                times.join(", ")
            );
        }
        let times: Vec<String> = (0..3)
            .map(|_| {
                let (deck, all) = record_to_ranking(&s, &record);
                format!("{all:.2} (deck response {deck:.2})")
            })
            .collect();
        println!(
            "record -> deck response -> 1000-vehicle ranking, {label}: {} s",
            times.join(", ")
        );
    }
}
