//! An earthquake event end to end on the real binary (embedded SQLite, its default 2
//! workers, the batch solver): 10 bridges in service (built-in viaducts of 5 to 18
//! spans), 1 000 vehicles on each; the record uploaded with the event as a multipart
//! `record` part (the tour's AT2 file); from the POST to the signed `event.assessed`
//! delivery received by a loopback webhook receiver. Three events, and their parts:
//! the record read (POST to 202), the deck responses and the runs (the bridges'
//! timings), the recording and delivery (the last bridge done to the delivery in hand).
//!
//! `cargo bench --bench operations`; results in BENCHMARKS.md.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use common::{client, get_json, receiver, Backend, Db, Server};
use serde_json::{json, Value};

/// Viaducts as (spans, span length [m]); the first is the embedded one (18 x 73.9 m).
const VIADUCTS: [(usize, f64); 9] = [
    (5, 50.0),
    (6, 45.0),
    (8, 60.0),
    (10, 40.0),
    (12, 55.0),
    (7, 80.0),
    (9, 65.0),
    (11, 35.0),
    (14, 50.0),
];

fn traffic(length_m: f64, n: usize) -> Value {
    let classes = ["car", "bus", "truck"];
    let vehicles: Vec<Value> = (0..n)
        .map(|i| {
            json!({
                "label": format!("V{i:04}"),
                "vehicle": classes[i % 3],
                "chainage_m": 1.0 + (length_m - 2.0) * i as f64 / n as f64,
                "speed_m_s": 10.0 + (i % 20) as f64,
                "lane_offset_m": if i % 2 == 0 { 1.75 } else { -1.75 },
                "travel": if i % 2 == 0 { "increasing_chainage" } else { "decreasing_chainage" },
            })
        })
        .collect();
    json!({ "vehicles": vehicles })
}

fn ok(r: reqwest::blocking::Response, code: u16) -> Value {
    let status = r.status().as_u16();
    let body = r.text().unwrap_or_default();
    assert_eq!(status, code, "{body}");
    serde_json::from_str(&body).unwrap_or(Value::Null)
}

/// The library alone: one bridge (the embedded viaduct under its own record) with 1000
/// vehicles, `assess` on the current rayon pool; (deck response, runs, vehicle-steps).
fn library_assess() -> (f64, f64, f64) {
    use quakedrive::operations::{assess, BridgeCase, TrafficRun};
    use quakedrive::sim::{
        Measures, Origin, Preset, Scenario, SimdLevel, SolverOptions, Travel, VehicleParams,
    };
    let example = quakedrive::example::viaduct::build_example().unwrap();
    let traffic: Vec<TrafficRun> = (0..1000)
        .map(|i| {
            let preset = Preset::ALL[i % 3];
            let mut s = Scenario::new(
                VehicleParams::preset(preset),
                Origin::ChainageM(1.0 + 1328.0 * i as f64 / 1000.0),
                10.0 + (i % 20) as f64,
            );
            s.travel = if i % 2 == 0 {
                Travel::IncreasingChainage
            } else {
                Travel::DecreasingChainage
            };
            s.lane_offset_m = if i % 2 == 0 { 1.75 } else { -1.75 };
            // As an event runs its traffic.
            s.measures = Measures::WindowOnDeck;
            TrafficRun {
                label: format!("V{i}"),
                class: "x".into(),
                scenario: s,
            }
        })
        .collect();
    let supports = quakedrive::service::store::embedded::viaduct_supports();
    let case = BridgeCase {
        model: &example.viaduct.model,
        supports: &supports,
        lane_width_m: 3.5,
        traffic: &traffic,
        sweeps: None,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let a = assess(
        &case,
        &example.ground,
        &SolverOptions::default(),
        SimdLevel::best(),
        &stop,
    )
    .unwrap();
    let steps: f64 = (a.ranked.len() + a.off_deck.len()) as f64;
    (a.timings.deck_response_s, a.timings.runs_s, steps)
}

fn main() {
    for _ in 0..3 {
        let (deck, runs, _) = library_assess();
        println!("library: the embedded viaduct, 1000 vehicles: deck response {deck:.3} s, runs {runs:.3} s (rayon pool of this process)");
    }
    let Some(db) = Db::new(Backend::Sqlite) else {
        return;
    };
    let (record, _, _) = common::tour_files();
    let s = Server::start(
        &db,
        &[
            "--webhook-allow-cidr",
            "127.0.0.1/32",
            "--webhook-retry-schedule",
            "1s",
        ],
    );
    let c = client();
    let r = receiver(vec![200]);
    ok(
        c.post(s.url("/v1/webhooks"))
            .json(&json!({"url": r.url, "events": ["event.assessed"]}))
            .send()
            .unwrap(),
        201,
    );
    let mut bridges = vec![("example-viaduct".to_owned(), 1330.0)];
    for (spans, span_m) in VIADUCTS {
        let mut supports = vec![json!({"type": "roller"})];
        supports.extend((1..spans).map(|_| json!({"type": "pinned"})));
        supports.push(json!({"type": "roller"}));
        let model = ok(
            c.post(s.url("/v1/bridge-models"))
                .json(&json!({"viaduct": {"spans_m": vec![span_m; spans],
                    "section": {"e_pa": 3.3e10, "g_pa": 1.4e10, "a_m2": 7.5, "i_y_m4": 6.0, "i_z_m4": 60.0, "j_m4": 12.0},
                    "mass_kg_m": 20000.0, "supports": supports}}))
                .send()
                .unwrap(),
            201,
        );
        let bridge = model["bridge_model"]["bridge_id"]
            .as_str()
            .unwrap()
            .to_owned();
        let names: Vec<Value> = (0..=spans)
            .map(|k| {
                let name = match k {
                    0 => "A1".to_owned(),
                    k if k == spans => "A2".to_owned(),
                    k => format!("P{k}"),
                };
                json!({"name": name, "chainage_m": span_m * k as f64})
            })
            .collect();
        ok(
            c.put(s.url(&format!("/v1/bridges/{bridge}/service")))
                .json(&json!({"bridge_model": model["bridge_model"]["id"], "supports": names}))
                .send()
                .unwrap(),
            200,
        );
        bridges.push((bridge, span_m * spans as f64));
    }
    for (bridge, length) in &bridges {
        ok(
            c.put(s.url(&format!("/v1/bridges/{bridge}/traffic")))
                .json(&traffic(*length, 1000))
                .send()
                .unwrap(),
            200,
        );
    }
    for round in 0..3 {
        let form = reqwest::blocking::multipart::Form::new().part(
            "record",
            reqwest::blocking::multipart::Part::bytes(record.clone().into_bytes())
                .file_name("RSN6_IMPVALL.I_I-ELC180.AT2"),
        );
        let started = Instant::now();
        let job = ok(
            c.post(s.url(
                "/v1/events?origin_time=2026-12-18T05:46:52%2B09:00&axes=X%3D%231,Y%3D%231,Z%3D0.667*%231",
            ))
            .multipart(form)
            .send()
            .unwrap(),
            202,
        );
        let accepted = started.elapsed().as_secs_f64();
        let got = r
            .got
            .recv_timeout(Duration::from_secs(120))
            .expect("delivered");
        let delivered = started.elapsed().as_secs_f64();
        let body: Value = serde_json::from_slice(&got.body).unwrap();
        let id = job["id"].as_str().unwrap();
        assert_eq!(body["data"]["event"], id);
        assert_eq!(body["data"]["bridges"].as_array().unwrap().len(), 10);
        let event = get_json(&c, &s, format!("/v1/events/{id}"));
        let (mut deck, mut runs) = (0.0, 0.0);
        for b in event["bridges"].as_array().unwrap() {
            assert_eq!(b["state"], "assessed", "{b}");
            assert_eq!(b["vehicles_total"], 1000);
            deck += b["outcome"]["timings"]["deck_response_s"].as_f64().unwrap();
            runs += b["outcome"]["timings"]["runs_s"].as_f64().unwrap();
        }
        let finished = time::OffsetDateTime::parse(
            event["event"]["finished_at"].as_str().unwrap(),
            &time::format_description::well_known::Rfc3339,
        )
        .unwrap();
        let created = time::OffsetDateTime::parse(
            event["event"]["created_at"].as_str().unwrap(),
            &time::format_description::well_known::Rfc3339,
        )
        .unwrap();
        let assessing = (finished - created).as_seconds_f64();
        println!(
            "event {round}: 10 bridges x 1000 vehicles, POST to delivery {delivered:.2} s \
             (record read and queued {accepted:.2} s; 202 to the last bridge done {assessing:.2} s, \
             of which deck responses {deck:.2} s and runs {runs:.2} s summed over the bridges on 2 workers; \
             the last bridge to the delivery in hand {:.2} s)",
            delivered - accepted - assessing
        );
    }
    s.kill();
}
