//! Operations end to end on the real binary: bridges in service with traffic, an event
//! posted, every bridge assessed by the default policy, the advice pushed to a real
//! loopback webhook receiver that verifies the Standard Webhooks signature, retried
//! after the receiver failed and after a server restart; tenants kept apart.

mod common;

use std::io::Read;
use std::net::TcpListener;
use std::time::{Duration, Instant};

use common::{
    client, create_key_of, get_json, receiver, receiver_on, traffic, Backend, Db, Received,
    Receiver, Server,
};
use quakedrive::service::webhooks::signing::verify;
use serde_json::{json, Value};

const WEBHOOK_FLAGS: [&str; 4] = [
    "--webhook-allow-cidr",
    "127.0.0.1/32",
    "--webhook-retry-schedule",
    "200ms,200ms,200ms",
];

fn post(c: &reqwest::blocking::Client, s: &Server, path: &str, body: &Value) -> (u16, Value) {
    let r = c.post(s.url(path)).json(body).send().unwrap();
    (r.status().as_u16(), r.json().unwrap_or(Value::Null))
}

fn put(c: &reqwest::blocking::Client, s: &Server, path: &str, body: &Value) -> (u16, Value) {
    let r = c.put(s.url(path)).json(body).send().unwrap();
    (r.status().as_u16(), r.json().unwrap_or(Value::Null))
}

fn wait_event(c: &reqwest::blocking::Client, s: &Server, id: &str) -> Value {
    let start = Instant::now();
    loop {
        let e = get_json(c, s, format!("/v1/events/{id}"));
        if e["delivered"] == true {
            return e;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "event not assessed: {e}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn next(r: &Receiver, within: Duration) -> Received {
    r.got.recv_timeout(within).expect("a delivery arrives")
}

fn check_signature(got: &Received, secret: &str) {
    let ts: i64 = got
        .header("webhook-timestamp")
        .parse()
        .expect("a timestamp");
    let now = time::OffsetDateTime::now_utc().unix_timestamp();
    assert!(
        verify(
            secret,
            got.header("webhook-id"),
            ts,
            &got.body,
            got.header("webhook-signature"),
            now
        ),
        "signature of {:?}",
        got.headers
    );
    assert!(got.header("webhook-id").starts_with("msg_"));
    assert_eq!(got.header("content-type"), "application/json");
}

/// The default policy, worked by hand from the record's JMA intensity and the vehicles'
/// results: (level, fired rules as (measure, section)).
fn expected_advice(jma: f64, bridge: &Value) -> (String, Vec<(String, Option<String>)>) {
    let mut level = 0;
    let mut fired = Vec::new();
    if jma >= 4.0 {
        level = 1;
        fired.push(("jma_intensity".to_owned(), None));
    }
    if jma >= 5.0 {
        level = 2;
        fired.push(("jma_intensity".to_owned(), None));
    }
    for s in bridge["sections"].as_array().unwrap() {
        let name = s["name"].as_str().unwrap().to_owned();
        if s["beyond_lane"].as_u64().unwrap() >= 1 {
            level = 2;
            fired.push(("vehicles_beyond_lane".to_owned(), Some(name.clone())));
        }
        if s["lifted_off"].as_u64().unwrap() >= 1 {
            level = 2;
            fired.push(("vehicles_lifted_off".to_owned(), Some(name)));
        }
    }
    (["normal", "caution", "closed"][level].to_owned(), fired)
}

#[test]
fn an_event_becomes_advice_pushed_signed_and_retried() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &WEBHOOK_FLAGS);
    let c = client();
    let r = receiver(vec![500, 200]);

    // The embedded viaduct is in service on a fresh start, with its 18 sections.
    let listed = get_json(&c, &s, "/v1/bridges/in-service");
    assert_eq!(listed["items"][0]["bridge"], "example-viaduct", "{listed}");
    let service = get_json(&c, &s, "/v1/bridges/example-viaduct/service");
    let sections = service["sections"].as_array().unwrap();
    assert_eq!(sections.len(), 18);
    assert_eq!(sections[0]["name"], "A1-P1");
    assert_eq!(sections[17]["name"], "P17-A2");

    let (code, sub) = post(
        &c,
        &s,
        "/v1/webhooks",
        &json!({"url": r.url, "events": ["event.assessed"]}),
    );
    assert_eq!(code, 201, "{sub}");
    let secret = sub["secret"].as_str().unwrap().to_owned();
    assert!(secret.starts_with("whsec_"));

    let (code, snapshot) = put(&c, &s, "/v1/bridges/example-viaduct/traffic", &traffic(60));
    assert_eq!(code, 200, "{snapshot}");
    assert_eq!(snapshot["count"], 60);

    let (code, job) = post(
        &c,
        &s,
        "/v1/events",
        &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T05:46:52+09:00"}),
    );
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap().to_owned();

    // The first attempt gets 500, the retry 200: the same message, each signed anew.
    let first = next(&r, Duration::from_secs(120));
    let second = next(&r, Duration::from_secs(30));
    check_signature(&first, &secret);
    check_signature(&second, &secret);
    assert_eq!(first.header("webhook-id"), second.header("webhook-id"));
    assert_eq!(first.body, second.body);
    let body: Value = serde_json::from_slice(&second.body).unwrap();
    assert_eq!(body["type"], "event.assessed");
    assert_eq!(body["data"]["event"], id.as_str());
    let delivered = &body["data"]["bridges"][0];
    assert_eq!(delivered["bridge"], "example-viaduct");
    assert!(delivered["vehicles"].as_array().unwrap().len() >= 10);
    assert!(delivered["vehicles"][0]["label"]
        .as_str()
        .unwrap()
        .starts_with('V'));
    assert_eq!(delivered["vehicles_total"], 60);

    // The advice is the default policy's on the record's JMA intensity and the
    // vehicles, worked by hand.
    let event = wait_event(&c, &s, &id);
    let bridge = &event["bridges"][0];
    assert_eq!(bridge["state"], "assessed", "{event}");
    let outcome = &bridge["outcome"];
    let gm = get_json(&c, &s, "/v1/ground-motions/example-viaduct-record");
    let jma = gm["measures"]["jma_intensity"].as_f64().unwrap();
    assert_eq!(
        outcome["record"]["measures"]["jma_intensity"].as_f64(),
        Some(jma)
    );
    let (level, fired) = expected_advice(jma, outcome);
    assert_eq!(outcome["level"], level.as_str(), "JMA {jma}: {outcome}");
    assert_eq!(delivered["level"], level.as_str());
    let reasons: Vec<(String, Option<String>)> = outcome["reasons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["measure"].as_str().unwrap().to_owned(),
                r["section"].as_str().map(str::to_owned),
            )
        })
        .collect();
    let mut a = reasons.clone();
    let mut b = fired.clone();
    a.sort();
    b.sort();
    assert_eq!(a, b, "{outcome}");
    for r in outcome["reasons"].as_array().unwrap() {
        assert!(
            r["value"].as_f64().unwrap() >= r["threshold"].as_f64().unwrap(),
            "{r}"
        );
    }
    // Every vehicle is accounted for: ranked on the deck or off it; the ranking by margin.
    let full = get_json(&c, &s, format!("/v1/events/{id}/bridges/example-viaduct"));
    let ranked = full["vehicles"].as_array().unwrap();
    assert_eq!(
        ranked.len() + full["off_deck"].as_array().unwrap().len(),
        60
    );
    let margins: Vec<f64> = ranked
        .iter()
        .map(|v| v["margin_m"].as_f64().unwrap())
        .collect();
    assert!(margins.windows(2).all(|w| w[0] <= w[1]), "{margins:?}");
    let in_sections: u64 = full["sections"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["vehicles"].as_u64().unwrap())
        .sum();
    assert_eq!(in_sections as usize, ranked.len());

    // The advice in force and the delivery log.
    let status = get_json(&c, &s, "/v1/bridges/example-viaduct/status");
    assert_eq!(status["event"], id.as_str());
    assert_eq!(status["level"], level.as_str());
    let sub_id = sub["subscription"]["id"].as_str().unwrap();
    let log = get_json(&c, &s, format!("/v1/webhooks/{sub_id}/deliveries"));
    let d = &log["items"][0];
    assert_eq!(d["state"], "succeeded", "{log}");
    assert_eq!(d["attempts"], 2);
    assert_eq!(d["attempt_log"][0]["status"], 500);
    assert_eq!(d["attempt_log"][1]["status"], 200);
    assert_eq!(log["items"].as_array().unwrap().len(), 1);

    // Redelivery on request: once more, the same message.
    let d_id = d["id"].as_str().unwrap();
    let redo = c
        .post(s.url(&format!(
            "/v1/webhooks/{sub_id}/deliveries/{d_id}/redeliver"
        )))
        .send()
        .unwrap();
    assert_eq!(redo.status().as_u16(), 202);
    let third = next(&r, Duration::from_secs(30));
    assert_eq!(third.header("webhook-id"), first.header("webhook-id"));
    check_signature(&third, &secret);
    let none = c
        .post(s.url(&format!(
            "/v1/webhooks/{sub_id}/deliveries/dlv_none/redeliver"
        )))
        .send()
        .unwrap();
    assert_eq!(none.status().as_u16(), 404);
    assert!(none.text().unwrap().contains("no delivery dlv_none"));

    // The stream replays the feed for a browser holding a token.
    let (code, token) = post(&c, &s, "/v1/stream/tokens", &json!({}));
    assert_eq!(code, 201, "{token}");
    let mut stream = c
        .get(s.url(&format!("{}&after=0", token["url"].as_str().unwrap())))
        .send()
        .unwrap();
    assert_eq!(stream.status().as_u16(), 200);
    let mut seen = String::new();
    let mut buf = [0u8; 4096];
    while !seen.contains("event: event.assessed") {
        let n = stream.read(&mut buf).unwrap();
        assert!(n > 0, "the stream ended: {seen}");
        seen.push_str(&String::from_utf8_lossy(&buf[..n]));
    }
    assert!(seen.contains("id: 1"), "{seen}");
    let bad = c
        .get(s.url("/v1/stream?access_token=forged.token"))
        .send()
        .unwrap();
    assert_eq!(bad.status().as_u16(), 401);
    s.kill();
}

#[test]
fn bad_operations_input_is_named() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &WEBHOOK_FLAGS);
    let c = client();
    let detail = |v: &Value| v["detail"].as_str().unwrap_or_default().to_owned();
    let mut t = traffic(3);
    t["vehicles"][1]["chainage_m"] = json!(1500.0);
    let (code, p) = put(&c, &s, "/v1/bridges/example-viaduct/traffic", &t);
    assert_eq!(code, 400);
    assert!(detail(&p).starts_with("vehicles[1].chainage_m"), "{p}");
    let mut t = traffic(3);
    t["vehicles"][2]["vehicle"] = json!("tank");
    let (code, p) = put(&c, &s, "/v1/bridges/example-viaduct/traffic", &t);
    assert_eq!(code, 400);
    assert!(detail(&p).starts_with("vehicles[2].vehicle"), "{p}");
    let mut t = traffic(3);
    t["vehicles"][2]["label"] = json!("V000");
    let (code, p) = put(&c, &s, "/v1/bridges/example-viaduct/traffic", &t);
    assert_eq!(code, 400);
    assert!(detail(&p).contains("also vehicles[0]"), "{p}");

    let mut policy = get_json(&c, &s, "/v1/policy")["policy"].clone();
    policy["rules"][0]["measure"] = json!("richter");
    let (code, p) = put(&c, &s, "/v1/policy", &policy);
    assert_eq!(code, 400);
    assert!(detail(&p).starts_with("rules[0].measure"), "{p}");

    let (code, p) = post(
        &c,
        &s,
        "/v1/webhooks",
        &json!({"url": "ftp://example.com/", "events": ["event.assessed"]}),
    );
    assert_eq!(code, 400);
    assert!(detail(&p).contains("not http or https"), "{p}");
    let (code, p) = post(
        &c,
        &s,
        "/v1/webhooks",
        &json!({"url": "http://10.0.0.1/", "events": ["event.assessed"]}),
    );
    assert_eq!(code, 400);
    assert!(detail(&p).contains("--webhook-allow-cidr"), "{p}");
    let (code, p) = post(
        &c,
        &s,
        "/v1/webhooks",
        &json!({"url": "https://example.com/", "events": ["job.done"]}),
    );
    assert_eq!(code, 400);
    assert!(detail(&p).starts_with("events[0]"), "{p}");

    let (code, p) = post(
        &c,
        &s,
        "/v1/events",
        &json!({"ground_motions": ["nope"], "origin_time": "2026-12-18T00:00:00Z"}),
    );
    assert_eq!(code, 400);
    assert!(detail(&p).starts_with("ground_motions[0]"), "{p}");
    let (code, p) = post(
        &c,
        &s,
        "/v1/events",
        &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "yesterday"}),
    );
    assert_eq!(code, 400);
    assert!(detail(&p).starts_with("origin_time"), "{p}");
    // A record that cannot be read, uploaded with the event.
    let form = reqwest::blocking::multipart::Form::new().part(
        "record",
        reqwest::blocking::multipart::Part::bytes(b"not a record\n".to_vec())
            .file_name("broken.csv"),
    );
    let r = c
        .post(s.url("/v1/events?origin_time=2026-12-18T00:00:00Z"))
        .multipart(form)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let p: Value = r.json().unwrap();
    assert!(detail(&p).contains("broken.csv"), "{p}");
    // Out of service: an event has nothing to assess.
    let gone = c
        .delete(s.url("/v1/bridges/example-viaduct/service"))
        .send()
        .unwrap();
    assert_eq!(gone.status().as_u16(), 204);
    let (code, p) = post(
        &c,
        &s,
        "/v1/events",
        &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T00:00:00Z"}),
    );
    assert_eq!(code, 400);
    assert!(detail(&p).contains("in service"), "{p}");
    s.kill();
}

/// A receiver that is down gets the delivery after it comes back, across a restart of
/// the server (the delivery is in the database, not in memory).
#[test]
fn a_delivery_survives_a_receiver_outage_and_a_server_restart() {
    let db = Db::new(Backend::Sqlite).unwrap();
    // Reserve a port, then leave nothing listening on it: the receiver is down.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://127.0.0.1:{port}/hooks");
    let flags = [
        "--webhook-allow-cidr",
        "127.0.0.1/32",
        "--webhook-retry-schedule",
        "1s,1s,1s,1s,1s,1s,1s,1s",
    ];
    let s = Server::start(&db, &flags);
    let c = client();
    let (_, sub) = post(
        &c,
        &s,
        "/v1/webhooks",
        &json!({"url": url, "events": ["event.assessed"]}),
    );
    let secret = sub["secret"].as_str().unwrap().to_owned();
    let sub_id = sub["subscription"]["id"].as_str().unwrap().to_owned();
    put(&c, &s, "/v1/bridges/example-viaduct/traffic", &traffic(9));
    let (code, job) = post(
        &c,
        &s,
        "/v1/events",
        &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T00:00:00Z"}),
    );
    assert_eq!(code, 202);
    let id = job["id"].as_str().unwrap().to_owned();
    // Wait for a failed attempt (connection refused) in the log.
    let start = Instant::now();
    loop {
        let log = get_json(&c, &s, format!("/v1/webhooks/{sub_id}/deliveries"));
        if log["items"][0]["attempt_log"][0]["status"] == 0 {
            assert!(
                log["items"][0]["attempt_log"][0]["error"]
                    .as_str()
                    .unwrap()
                    .contains("connect"),
                "{log}"
            );
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "{log}");
        std::thread::sleep(Duration::from_millis(50));
    }
    s.kill();
    // The receiver comes back, then the server.
    let r = receiver_on(TcpListener::bind(("127.0.0.1", port)).unwrap(), vec![200]);
    let s = Server::start(&db, &flags);
    let got = next(&r, Duration::from_secs(60));
    check_signature(&got, &secret);
    let body: Value = serde_json::from_slice(&got.body).unwrap();
    assert_eq!(body["data"]["event"], id.as_str());
    // Exactly one delivery row, now succeeded.
    let start = Instant::now();
    loop {
        let log = get_json(&c, &s, format!("/v1/webhooks/{sub_id}/deliveries"));
        assert_eq!(log["items"].as_array().unwrap().len(), 1);
        if log["items"][0]["state"] == "succeeded" {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "{log}");
        std::thread::sleep(Duration::from_millis(50));
    }
    s.kill();
}

/// Events, traffic, webhooks and bridges of one tenant are invisible to another.
#[test]
fn tenants_do_not_see_each_others_operations() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let key_a = create_key_of(&db, "a", "alpha");
    let key_b = create_key_of(&db, "b", "beta");
    let s = Server::start_with_keys(&db, &WEBHOOK_FLAGS);
    let with = |key: &str| {
        let mut h = reqwest::header::HeaderMap::new();
        h.insert("authorization", format!("Bearer {key}").parse().unwrap());
        reqwest::blocking::Client::builder()
            .default_headers(h)
            .build()
            .unwrap()
    };
    let (a, b) = (with(&key_a), with(&key_b));
    // Tenant a builds a bridge with a modal model from the built-in viaduct and puts it
    // in service.
    let (code, model) = post(
        &a,
        &s,
        "/v1/bridge-models?name=short",
        &json!({"viaduct": {"spans_m": [40.0, 60.0, 40.0], "section": {"e_pa": 3.3e10, "g_pa": 1.4e10, "a_m2": 7.5, "i_y_m4": 6.0, "i_z_m4": 60.0, "j_m4": 12.0},
            "mass_kg_m": 20000.0, "supports": [{"type": "roller"}, {"type": "pinned"}, {"type": "pinned"}, {"type": "roller"}]}}),
    );
    assert_eq!(code, 201, "{model}");
    let bridge = model["bridge_model"]["bridge_id"]
        .as_str()
        .unwrap()
        .to_owned();
    let model_id = model["bridge_model"]["id"].as_str().unwrap().to_owned();
    let supports = json!([{"name": "A1", "chainage_m": 0.0}, {"name": "P1", "chainage_m": 40.0}, {"name": "P2", "chainage_m": 100.0}, {"name": "A2", "chainage_m": 140.0}]);
    let (code, svc) = put(
        &a,
        &s,
        &format!("/v1/bridges/{bridge}/service"),
        &json!({"bridge_model": model_id, "supports": supports}),
    );
    assert_eq!(code, 200, "{svc}");
    assert_eq!(svc["sections"][1]["name"], "P1-P2");
    let (code, _) = put(
        &a,
        &s,
        &format!("/v1/bridges/{bridge}/traffic"),
        &json!({"vehicles": [{"label": "t1", "vehicle": "truck", "chainage_m": 50.0, "speed_m_s": 20.0}]}),
    );
    assert_eq!(code, 200);
    let (code, sub) = post(
        &a,
        &s,
        "/v1/webhooks",
        &json!({"url": "http://127.0.0.1:9/x", "events": ["event.assessed"]}),
    );
    assert_eq!(code, 201, "{sub}");
    let sub_id = sub["subscription"]["id"].as_str().unwrap();
    let (code, gm) = post(
        &a,
        &s,
        "/v1/ground-motions/synthetic",
        &json!({"spec": {"filter": {"kind": "kanai_tajimi", "f_g_hz": 2.5, "zeta_g": 0.6}, "pga_m_s2": [2.0, 2.0, 1.3], "seed": 3, "duration_s": 20.0}}),
    );
    assert_eq!(code, 201, "{gm}");
    let gm_id = gm["ground_motion"]["id"].as_str().unwrap();
    let (code, job) = post(
        &a,
        &s,
        "/v1/events",
        &json!({"ground_motions": [gm_id], "origin_time": "2026-12-18T00:00:00Z"}),
    );
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap();
    let event = wait_event(&a, &s, id);
    assert_eq!(
        event["bridges"].as_array().unwrap().len(),
        1,
        "only a's bridge: {event}"
    );
    assert_eq!(event["bridges"][0]["state"], "assessed", "{event}");

    // b sees none of it.
    for path in [
        format!("/v1/events/{id}"),
        format!("/v1/bridges/{bridge}/traffic"),
        format!("/v1/bridges/{bridge}/status"),
        format!("/v1/bridges/{bridge}/service"),
        format!("/v1/webhooks/{sub_id}"),
        format!("/v1/webhooks/{sub_id}/deliveries"),
    ] {
        let r = b.get(s.url(&path)).send().unwrap();
        assert_eq!(r.status().as_u16(), 404, "{path}");
    }
    assert_eq!(
        get_json(&b, &s, "/v1/events")["items"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    assert_eq!(
        get_json(&b, &s, "/v1/webhooks")["items"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    assert_eq!(
        get_json(&b, &s, "/v1/bridges/in-service")["items"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    let (code, p) = post(
        &b,
        &s,
        "/v1/events",
        &json!({"ground_motions": [gm_id], "origin_time": "2026-12-18T00:00:00Z"}),
    );
    assert_eq!(code, 400, "{p}");
    let r = b
        .put(s.url(&format!("/v1/bridges/{bridge}/traffic")))
        .json(&json!({"vehicles": []}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    // A bridge in service cannot be deleted, nor its model.
    let r = a
        .delete(s.url(&format!("/v1/bridges/{bridge}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 409);
    let r = a
        .delete(s.url(&format!("/v1/bridge-models/{model_id}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 409);
    s.kill();
}

/// An event's links answer (its progress stream, its cancellation), and an event posted
/// by mistake is cancelled before it is assessed: no advice, no delivery.
#[test]
fn an_event_posted_by_mistake_is_cancelled_and_its_links_answer() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    // 600 vehicles to the record's end: seconds of work, in which the cancel lands.
    let (code, t) = put(&c, &s, "/v1/bridges/example-viaduct/traffic", &traffic(600));
    assert_eq!(code, 200, "{t}");
    let body = json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T00:00:00Z", "measures": "whole_run"});
    let (code, job) = post(&c, &s, "/v1/events", &body);
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap();
    let cancel = job["links"]["cancel"].as_str().unwrap();
    assert_eq!(cancel, format!("/v1/events/{id}/cancel"));
    let (code, cancelled) = post(&c, &s, cancel, &json!({}));
    assert_eq!(code, 202, "{cancelled}");
    let start = Instant::now();
    let event = loop {
        let e = get_json(&c, &s, format!("/v1/events/{id}"));
        if e["event"]["finished_at"] != Value::Null {
            break e;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "not ended: {e}");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(event["event"]["state"], "cancelled", "{event}");
    assert_eq!(event["bridges"][0]["state"], "cancelled", "{event}");
    assert_eq!(event["delivered"], false);
    let status = get_json(&c, &s, "/v1/bridges/example-viaduct/status");
    assert_eq!(status["level"], Value::Null, "{status}");
    // The progress stream of an ended job: its state, then the end of the stream.
    let events = job["links"]["events"].as_str().unwrap();
    let r = c.get(s.url(events)).send().unwrap();
    assert_eq!(r.status().as_u16(), 200);
    assert!(r.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/event-stream"));
    let text = r.text().unwrap();
    assert!(text.contains("\"state\":\"cancelled\""), "{text}");
    // Neither link exists for what is not an event.
    let r = c.post(s.url("/v1/events/nope/cancel")).send().unwrap();
    assert_eq!(r.status().as_u16(), 404);
    s.kill();

    // An event that has ended cannot be cancelled.
    let s = Server::start(&db, &[]);
    let body = json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T00:00:00Z"});
    let id = common::post_event(&c, &s, &body);
    wait_event(&c, &s, &id);
    let r = c
        .post(s.url(&format!("/v1/events/{id}/cancel")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 409);
    s.kill();
}

/// An event asked for the paper's sweeps runs them on every bridge under its own deck
/// response: the curves are those of the study a user would post on the bundled viaduct
/// (the same modes under the same record), plotted on request; without them the plots
/// say how to ask; a sweep that is not one of the paper's is refused, naming it.
#[test]
fn an_event_runs_the_papers_sweeps_when_asked() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    let (code, t) = put(&c, &s, "/v1/bridges/example-viaduct/traffic", &traffic(6));
    assert_eq!(code, 200, "{t}");
    let body = json!({"ground_motions": ["example-viaduct-record"],
        "origin_time": "2026-12-18T00:00:00Z", "sweeps": "speed_sweep"});
    let id = common::post_event(&c, &s, &body);
    let event = wait_event(&c, &s, &id);
    let outcome = &event["bridges"][0]["outcome"];
    assert_eq!(outcome["state"], "assessed", "{event}");
    assert!(
        outcome.get("sweeps").is_none(),
        "the summary leaves the curves out"
    );
    assert!(outcome["timings"]["sweeps_s"].as_f64().unwrap() > 0.0);
    let bridge = get_json(&c, &s, format!("/v1/events/{id}/bridges/example-viaduct"));
    let swept = bridge["sweeps"].as_array().unwrap();
    assert_eq!(swept.len(), 3, "{bridge}");

    // The study of the same sweep on the stored response of the same modes and record.
    let (code, study) = post(
        &c,
        &s,
        "/v1/studies",
        &json!({"fields": ["viaduct"], "paper": "speed_sweep"}),
    );
    assert_eq!(code, 202, "{study}");
    let study_id = study["id"].as_str().unwrap();
    let start = Instant::now();
    let curves = loop {
        let got = get_json(&c, &s, format!("/v1/studies/{study_id}/curves?axis=speed"));
        if got["state"] == "succeeded" {
            break got["curves"].as_array().unwrap().clone();
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{got}");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(curves.len(), 3);
    for curve in swept {
        let vehicle = &curve["vehicle"];
        let twin = curves.iter().find(|c| &c["vehicle"] == vehicle).unwrap();
        let (points, want) = (
            curve["points"].as_array().unwrap(),
            twin["points"].as_array().unwrap(),
        );
        assert_eq!(points.len(), 16, "{vehicle}");
        let peak = points
            .iter()
            .map(|p| p["max_lateral_displacement_m"].as_f64().unwrap())
            .fold(0.0, f64::max);
        assert!(peak > 0.01, "{vehicle}: the record moves it ({peak} m)");
        for (p, w) in points.iter().zip(want) {
            assert_eq!(p["x"], w["x"]);
            let (got, want) = (
                p["max_lateral_displacement_m"].as_f64().unwrap(),
                w["max_lateral_displacement_m"].as_f64().unwrap(),
            );
            // Deck responses computed for different lengths: the same up to rounding.
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1e-3),
                "{vehicle} at {} m/s: {got} against the study's {want}",
                p["x"]
            );
        }
    }

    let r = c
        .get(s.url(&format!(
            "/v1/events/{id}/bridges/example-viaduct/speed.png"
        )))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    assert_eq!(r.headers()["content-type"], "image/png");
    assert_eq!(&r.bytes().unwrap()[..4], b"\x89PNG");
    let r = c
        .get(s.url(&format!(
            "/v1/events/{id}/bridges/example-viaduct/origin.svg"
        )))
        .send()
        .unwrap();
    common::assert_problem(r, 404, "origin_sweep");

    // Without sweeps: the plot says how to ask for them.
    let body = json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T00:00:00Z"});
    let plain = common::post_event(&c, &s, &body);
    wait_event(&c, &s, &plain);
    let r = c
        .get(s.url(&format!(
            "/v1/events/{plain}/bridges/example-viaduct/speed.svg"
        )))
        .send()
        .unwrap();
    common::assert_problem(r, 404, "`sweeps`");

    // Not one of the paper's, in the JSON body and in the upload's query.
    let body = json!({"ground_motions": ["example-viaduct-record"],
        "origin_time": "2026-12-18T00:00:00Z", "sweeps": "fig7"});
    let r = c.post(s.url("/v1/events")).json(&body).send().unwrap();
    common::assert_problem(r, 400, "sweeps");
    let (record, _, _) = common::tour_files();
    let form = reqwest::blocking::multipart::Form::new().part(
        "record",
        reqwest::blocking::multipart::Part::bytes(record.into_bytes()).file_name("tour.AT2"),
    );
    let r = c
        .post(s.url("/v1/events/records?origin_time=2026-12-18T00:00:00Z&axes=X%3D%231&sweeps=all"))
        .multipart(form)
        .send()
        .unwrap();
    common::assert_problem(
        r,
        400,
        "sweeps: `all` is not fig6, speed_sweep or origin_sweep",
    );
    s.kill();
}
