//! The HTTP service as clients meet it: the real binary on a random loopback port with a
//! fresh database, driven over HTTP; a crash test kills it with SIGKILL mid-job.
//!
//! Every test runs twice, on an embedded SQLite database (module `sqlite`) and on a fresh
//! PostgreSQL database (module `postgres`) at `QUAKEDRIVE_TEST_POSTGRES` (default
//! `postgres://postgres@127.0.0.1:5432/postgres`, where the test creates and drops its own
//! database). Without a reachable PostgreSQL the `postgres` tests skip with a message, unless
//! `QUAKEDRIVE_REQUIRE_POSTGRES` is set (as CI does), when they fail.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{client, create_key, get_json, tour_files, wait_for, Backend, Db, Server};

use quakedrive::example::example_field;
use quakedrive::sim::{simulate, Origin, Preset, Scenario, SolverOptions, VehicleParams};
use reqwest::blocking::Client;
use serde_json::{json, Value};

/// Runs each test on both engines: `sqlite::name` and `postgres::name`.
macro_rules! on_both_backends {
    ($($name:ident),* $(,)?) => {
        mod sqlite {
            $(#[test] fn $name() { super::$name(super::Backend::Sqlite) })*
        }
        mod postgres {
            $(#[test] fn $name() { super::$name(super::Backend::Postgres) })*
        }
    };
}

/// Queues the deck response of a bridge model and waits for the job: the computed
/// response as `GET /v1/bridge-responses/{id}` answers it (its id is the job's), with
/// `job`, the job as it ended, and `notes`, the job's notes.
fn model_response(c: &Client, s: &Server, model: &str, body: &Value) -> Value {
    let r = c
        .post(s.url(&format!("/v1/bridge-models/{model}/responses")))
        .json(body)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let job: Value = r.json().unwrap();
    assert_eq!(job["kind"], "deck_response", "{job}");
    let id = job["id"].as_str().unwrap();
    assert_eq!(location, format!("/v1/response-jobs/{id}"));
    let start = Instant::now();
    loop {
        let answer = get_json(c, s, &location);
        match answer["state"].as_str().unwrap() {
            "succeeded" => {
                let link = format!("/v1/bridge-responses/{id}");
                assert_eq!(
                    answer["links"]["bridge_response"],
                    link.as_str(),
                    "{answer}"
                );
                let mut response = get_json(c, s, &link);
                assert_eq!(response["bridge_response"]["id"], id, "{response}");
                response["notes"] = answer["notes"].clone();
                response["job"] = answer;
                return response;
            }
            "queued" | "running" => {}
            other => panic!("deck-response job {other}: {answer}"),
        }
        assert!(start.elapsed() < Duration::from_secs(30), "{answer}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Uploads `write_inputs`' record (`record.txt`, gal) and returns its id.
fn upload_record(c: &Client, s: &Server, files: &Path) -> String {
    let record = std::fs::read(files.join("record.txt")).unwrap();
    let r = c
        .post(s.url("/v1/ground-motions?units=gal"))
        .body(record)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201);
    let gm: Value = r.json().unwrap();
    gm["ground_motion"]["id"].as_str().unwrap().to_owned()
}

/// `POST /v1/bridge-responses?{query}` with `form`: the status and the JSON answer.
fn post_bridge_response(
    c: &Client,
    s: &Server,
    query: &str,
    form: reqwest::blocking::multipart::Form,
) -> (u16, Value) {
    let r = c
        .post(s.url(&format!("/v1/bridge-responses?{query}")))
        .multipart(form)
        .send()
        .unwrap();
    (r.status().as_u16(), r.json().unwrap())
}

fn submit(c: &Client, s: &Server, body: &Value) -> (u16, Value) {
    let r = c.post(s.url("/v1/simulations")).json(body).send().unwrap();
    (r.status().as_u16(), r.json().unwrap())
}

fn a_simulation_goes_from_submission_to_result(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    assert_eq!(
        c.get(s.url("/healthz")).send().unwrap().text().unwrap(),
        "ok"
    );
    let ready: Value = c.get(s.url("/readyz")).send().unwrap().json().unwrap();
    assert_eq!(ready["ready"], true);
    let vehicles: Value = c.get(s.url("/v1/vehicles")).send().unwrap().json().unwrap();
    assert_eq!(vehicles["items"].as_array().unwrap().len(), 3);

    let body = json!({"field": "example", "vehicles": [
        {"vehicle": "car", "speed_m_s": 20.0},
        {"vehicle": "bus", "origin_node": 23, "speed_m_s": 14.0}
    ]});
    let r = c.post(s.url("/v1/simulations")).json(&body).send().unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let job: Value = r.json().unwrap();
    assert_eq!(
        location,
        format!("/v1/simulations/{}", job["id"].as_str().unwrap())
    );
    let id = job["id"].as_str().unwrap();
    let done = wait_for(&c, &s, id, "succeeded", Duration::from_secs(20));
    assert_eq!(done["runs_done"], 2);
    assert_eq!(done["progress"], 1.0);
    let result: Value = get_json(&c, &s, format!("/v1/simulations/{id}/result"));
    // The service's results are the library's, bit for bit.
    let field = example_field();
    let expected = [
        Scenario::new(
            VehicleParams::preset(Preset::Car),
            Origin::ChainageM(0.0),
            20.0,
        ),
        Scenario::new(
            VehicleParams::preset(Preset::Bus),
            Origin::DeckNode(23),
            14.0,
        ),
    ];
    for (run, scenario) in result["runs"].as_array().unwrap().iter().zip(&expected) {
        let direct = simulate(&field, scenario, &SolverOptions::default(), None)
            .unwrap()
            .summary;
        assert_eq!(
            run["summary"]["max_lateral_displacement_window"]["value"]
                .as_f64()
                .unwrap(),
            direct.max_lateral_displacement_window.value
        );
    }
}

fn bad_requests_get_problem_documents(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let cases = [
        (
            json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 55.0}]}),
            "vehicles[0]: scenario.speed_m_s",
        ),
        (
            json!({"field": "example", "vehicles": [{"vehicle": "tram", "speed_m_s": 5.0}]}),
            "vehicles[0].vehicle: `tram` is neither a preset (car, bus, truck) nor one of your vehicles",
        ),
        (
            json!({"field": "example", "vehicles": [{"vehicle": "car", "sped_m_s": 5.0}]}),
            "unknown field `sped_m_s`",
        ),
        (
            json!({"field": "example", "vehicles": []}),
            "a job holds 1 to",
        ),
        (json!({"field": "elsewhere", "vehicles": []}), "field"),
        (
            json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 5.0, "origin_node": 500}]}),
            "origin deck node 500",
        ),
        (
            json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 5.0, "driver": {"reaction_time_s": 1.0, "deceleration_m_s2": 0.0}}]}),
            "scenario.driver.deceleration_m_s2",
        ),
    ];
    for (body, expected) in cases {
        let r = c.post(s.url("/v1/simulations")).json(&body).send().unwrap();
        assert_eq!(r.status().as_u16(), 400, "{body}");
        assert_eq!(r.headers()["content-type"], "application/problem+json");
        let problem: Value = r.json().unwrap();
        assert!(
            problem["detail"].as_str().unwrap().contains(expected),
            "{problem}"
        );
    }
    let r = c
        .post(s.url("/v1/simulations"))
        .header("content-type", "application/json")
        .body("{not json")
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let r = c.get(s.url("/v1/simulations/no-such-job")).send().unwrap();
    assert_eq!(r.status().as_u16(), 404);
    assert_eq!(r.headers()["content-type"], "application/problem+json");
}

fn retries_with_an_idempotency_key_create_one_job_and_cancel_stops_one(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--workers", "1"]);
    let c = client();
    // A long job: 400 runs of a vehicle at rest.
    let runs: Vec<Value> = (0..400)
        .map(|i| json!({"vehicle": "truck", "speed_m_s": 0.0, "origin_chainage_m": i as f64}))
        .collect();
    let body = json!({"field": "example", "vehicles": runs});
    let first = c
        .post(s.url("/v1/simulations"))
        .header("Idempotency-Key", "k-1")
        .json(&body)
        .send()
        .unwrap();
    assert_eq!(first.status().as_u16(), 202);
    let first: Value = first.json().unwrap();
    let again = c
        .post(s.url("/v1/simulations"))
        .header("Idempotency-Key", "k-1")
        .json(&body)
        .send()
        .unwrap();
    assert_eq!(again.status().as_u16(), 200);
    let again: Value = again.json().unwrap();
    assert_eq!(first["id"], again["id"]);
    let id = first["id"].as_str().unwrap();
    wait_for(&c, &s, id, "running", Duration::from_secs(20));
    // The result of a running job is not there yet.
    assert_eq!(
        c.get(s.url(&format!("/v1/simulations/{id}/result")))
            .send()
            .unwrap()
            .status()
            .as_u16(),
        409
    );
    let asked = Instant::now();
    let r = c
        .post(s.url(&format!("/v1/simulations/{id}/cancel")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let cancelled = wait_for(&c, &s, id, "cancelled", Duration::from_secs(5));
    assert!(
        asked.elapsed() < Duration::from_secs(2),
        "cancel took {:?}",
        asked.elapsed()
    );
    assert!(cancelled["runs_done"].as_i64().unwrap() < 400);
}

fn a_full_queue_answers_503_with_retry_after(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--workers", "1", "--queue-depth", "1"]);
    let c = client();
    let runs: Vec<Value> = (0..300)
        .map(|_| json!({"vehicle": "bus", "speed_m_s": 0.0}))
        .collect();
    let long = json!({"field": "example", "vehicles": runs});
    let (code, job) = submit(&c, &s, &long);
    assert_eq!(code, 202);
    wait_for(
        &c,
        &s,
        job["id"].as_str().unwrap(),
        "running",
        Duration::from_secs(20),
    );
    assert_eq!(submit(&c, &s, &long).0, 202); // queued: the queue now holds one
    let r = c.post(s.url("/v1/simulations")).json(&long).send().unwrap();
    assert_eq!(r.status().as_u16(), 503);
    assert!(r.headers().contains_key("retry-after"));
}

fn jobs_survive_a_crash_of_the_server(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    // On PostgreSQL the killed process's shards wait for their lease to expire (other
    // processes may share the database); on SQLite they are queued again at the start.
    let s = Server::start(&db, &["--workers", "2", "--lease-s", "2"]);
    let c = client();
    let mut ids = Vec::new();
    for speed in [0.0, 10.0, 20.0] {
        let runs: Vec<Value> =
            (0..40).map(|i| json!({"vehicle": "car", "speed_m_s": speed, "origin_chainage_m": 10.0 * i as f64})).collect();
        let (code, job) = submit(&c, &s, &json!({"field": "example", "vehicles": runs}));
        assert_eq!(code, 202);
        ids.push(job["id"].as_str().unwrap().to_owned());
    }
    wait_for(&c, &s, &ids[0], "running", Duration::from_secs(20));
    s.kill(); // SIGKILL: no chance to clean up
    let s = Server::start(&db, &["--workers", "2", "--lease-s", "2"]);
    let field = example_field();
    for (id, speed) in ids.iter().zip([0.0, 10.0, 20.0]) {
        let job = wait_for(&c, &s, id, "succeeded", Duration::from_secs(120));
        assert_eq!(job["runs_done"], 40);
        let result: Value = get_json(&c, &s, format!("/v1/simulations/{id}/result"));
        let runs = result["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 40, "every run exactly once");
        // Spot-check against the library: the re-run wrote the right results.
        let scenario = Scenario::new(
            VehicleParams::preset(Preset::Car),
            Origin::ChainageM(70.0),
            speed,
        );
        let direct = simulate(&field, &scenario, &SolverOptions::default(), None)
            .unwrap()
            .summary;
        let stored = runs[7]["summary"]["max_lateral_displacement_window"]["value"]
            .as_f64()
            .unwrap();
        let want = direct.max_lateral_displacement_window.value;
        // The batch solver agrees with the scalar one to 1e-12 (tests/batch.rs).
        assert!(
            (stored - want).abs() <= 1e-12 * want.abs(),
            "{stored} {want}"
        );
    }
    let first: Value = get_json(&c, &s, format!("/v1/simulations/{}", ids[0]));
    assert!(
        first["attempts"].as_i64().unwrap() >= 2,
        "the interrupted job ran again: {first}"
    );
}

/// A record (two columns: time, gal; 8 s, its PGA at 2.5 s, so that the default window
/// ends within it) and a 5-node deck over 100 m (wide CSV, lateral only), written by the
/// test.
fn write_inputs(dir: &Path) {
    let dt = 0.01;
    let ground: Vec<f64> = (0..801)
        .map(|k| {
            let t = k as f64 * dt;
            120.0 * (t / 2.0).min(1.0) * (std::f64::consts::TAU * 1.3 * t).sin()
        })
        .collect();
    let mut record = String::from("# time [s], acceleration [gal]\n");
    let mut deck = String::from("time,1_y,2_y,3_y,4_y,5_y\n");
    for (k, a) in ground.iter().enumerate() {
        let t = k as f64 * dt;
        record.push_str(&format!("{t:.2} {a:.6}\n"));
        deck.push_str(&format!("{t:.2}"));
        for node in 0..5 {
            let shape = (std::f64::consts::PI * node as f64 / 4.0).sin();
            deck.push_str(&format!(",{:.6}", 0.01 * a * (1.0 + shape)));
        }
        deck.push('\n');
    }
    std::fs::write(dir.join("record.txt"), record).unwrap();
    std::fs::write(dir.join("deck.csv"), deck).unwrap();
    std::fs::write(
        dir.join("nodes.csv"),
        "node_id,x_m\n1,0\n2,25\n3,50\n4,75\n5,100\n",
    )
    .unwrap();
}

/// A deck response that ends before its record (here: cut at 3 s of the 8 s record, as
/// one computed under another record or an analysis stopped early) is refused naming both
/// durations; `mismatch=accept` stores it, says so in its notes and in the result, and no
/// run or window may go beyond its end.
fn a_deck_response_shorter_than_its_record_is_refused_unless_accepted(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let files = tempfile::tempdir().unwrap();
    write_inputs(files.path());
    let deck = std::fs::read_to_string(files.path().join("deck.csv")).unwrap();
    let cut: String = deck.lines().take(302).map(|l| format!("{l}\n")).collect();
    std::fs::write(files.path().join("deck.csv"), cut).unwrap();
    let s = Server::start(&db, &[]);
    let c = Client::new();
    let gm_id = upload_record(&c, &s, files.path());
    let form = || {
        reqwest::blocking::multipart::Form::new()
            .file("nodes", files.path().join("nodes.csv"))
            .unwrap()
            .file("file", files.path().join("deck.csv"))
            .unwrap()
    };
    let (code, problem) = post_bridge_response(&c, &s, &format!("ground_motion={gm_id}"), form());
    assert_eq!(code, 400, "{problem}");
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("deck.csv: the deck response lasts 3 s")
            && detail.contains("the ground motion 8 s")
            && detail.contains("5.000 s before the record")
            && detail.contains("mismatch=accept"),
        "{problem}"
    );
    let listed: Value = get_json(&c, &s, "/v1/bridge-responses");
    let before = listed["items"].as_array().unwrap().len();

    let query = format!("ground_motion={gm_id}&mismatch=accept");
    let (code, br) = post_bridge_response(&c, &s, &query, form());
    assert_eq!(code, 201, "{br}");
    let br_id = br["bridge_response"]["id"].as_str().unwrap().to_owned();
    assert_eq!(br["record"]["mismatch_accepted"], true, "{br}");
    assert_eq!(br["record"]["ground_duration_s"], 8.0, "{br}");
    assert_eq!(br["record"]["deck_duration_s"], 3.0, "{br}");
    let read: Value = get_json(&c, &s, format!("/v1/bridge-responses/{br_id}"));
    assert_eq!(read["record"], br["record"]);
    assert!(
        read["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n.as_str().unwrap().starts_with("mismatch accepted")),
        "{read}"
    );
    let listed: Value = get_json(&c, &s, "/v1/bridge-responses");
    assert_eq!(listed["items"].as_array().unwrap().len(), before + 1);

    // A window beyond the deck data is refused at submission, naming both times.
    let field = json!({"ground_motion": gm_id, "bridge_response": br_id});
    let beyond = json!({"field": field, "vehicles": [{"vehicle": "car", "speed_m_s": 10.0,
                        "window": {"kind": "explicit", "start_s": 1.0, "end_s": 4.0}}]});
    let (code, problem) = submit(&c, &s, &beyond);
    assert_eq!(code, 400, "{problem}");
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("scenario.window.end_s = 4") && detail.contains("at 3 s"),
        "{problem}"
    );
    let within = json!({"field": field, "vehicles": [{"vehicle": "car", "speed_m_s": 10.0,
                        "window": {"kind": "explicit", "start_s": 1.0, "end_s": 3.0}}]});
    let (code, job) = submit(&c, &s, &within);
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap();
    wait_for(&c, &s, id, "succeeded", Duration::from_secs(20));
    let result: Value = get_json(&c, &s, format!("/v1/simulations/{id}/result"));
    let notes = result["notes"].as_array().unwrap();
    assert!(
        notes.len() == 1
            && notes[0]
                .as_str()
                .unwrap()
                .starts_with(&format!("bridge response {br_id}: mismatch accepted")),
        "{result}"
    );
    assert!(
        (result["runs"][0]["summary"]["ended_at_s"].as_f64().unwrap() - 3.0).abs() < 1e-9,
        "{result}"
    );
}

fn uploaded_inputs_run_like_the_same_files_on_the_command_line(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let files = tempfile::tempdir().unwrap();
    write_inputs(files.path());
    let s = Server::start(&db, &[]);
    let c = client();
    let record = std::fs::read(files.path().join("record.txt")).unwrap();
    let r = c
        .post(s.url("/v1/ground-motions?units=gal&name=test%20record"))
        .body(record)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let gm: Value = r.json().unwrap();
    let gm_id = gm["ground_motion"]["id"].as_str().unwrap().to_owned();
    assert_eq!(gm["ground_motion"]["dt_s"], 0.01);
    let got: Value = get_json(&c, &s, format!("/v1/ground-motions/{gm_id}"));
    assert!(
        (got["measures"]["pga_m_s2"].as_f64().unwrap() - 1.2).abs() < 0.01,
        "{}",
        got["measures"]["pga_m_s2"]
    );
    // Measured on the deck axes, so the JMA intensity is there even for one component.
    assert!(
        got["measures"]["jma_class"].is_string(),
        "{}",
        got["measures"]
    );
    let series: Value = get_json(&c, &s, format!("/v1/ground-motions/{gm_id}/series"));
    assert_eq!(series["y_m_s2"].as_array().unwrap().len(), 801);
    // The embedded default's record first (stored on first start), then the upload.
    let list: Value = get_json(&c, &s, "/v1/ground-motions?limit=10");
    let items = list["items"].as_array().unwrap();
    assert_eq!(items.len(), 2, "{list}");
    assert_eq!(items[0]["id"], "example-viaduct-record");
    assert_eq!(items[1]["id"].as_str(), Some(gm_id.as_str()));

    let form = reqwest::blocking::multipart::Form::new()
        .file("nodes", files.path().join("nodes.csv"))
        .unwrap()
        .file("file", files.path().join("deck.csv"))
        .unwrap();
    let r = c
        .post(s.url(&format!("/v1/bridge-responses?ground_motion={gm_id}")))
        .multipart(form)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let br: Value = r.json().unwrap();
    let br_id = br["bridge_response"]["id"].as_str().unwrap().to_owned();
    assert_eq!(br["bridge_response"]["nodes"], 5);

    // Scenarios are checked against the stored deck: it has 5 nodes.
    let beyond = json!({"field": {"ground_motion": gm_id, "bridge_response": br_id},
                        "vehicles": [{"vehicle": "car", "speed_m_s": 10.0, "origin_node": 6}]});
    let (code, problem) = submit(&c, &s, &beyond);
    assert_eq!(code, 400);
    assert!(
        problem["detail"].as_str().unwrap().contains("nodes 1..=5"),
        "{problem}"
    );
    let body = json!({"field": {"ground_motion": gm_id, "bridge_response": br_id},
                      "vehicles": [{"vehicle": "car", "speed_m_s": 10.0}]});
    let (code, job) = submit(&c, &s, &body);
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap();
    wait_for(&c, &s, id, "succeeded", Duration::from_secs(20));
    let result: Value = get_json(&c, &s, format!("/v1/simulations/{id}/result"));

    // The same files through the command-line loader give the same run, bit for bit.
    use quakedrive::cli::load::{load_field, BridgeArgs, GroundArgs};
    use quakedrive::input::bridge::files::DeckFileOptions;
    let loaded = load_field(
        &GroundArgs {
            files: vec![files.path().join("record.txt")],
            format: None,
            units: Some(quakedrive::input::AccelUnits::Gal),
            dt_s: None,
            axes: None,
        },
        Some(&BridgeArgs {
            files: vec![
                files.path().join("nodes.csv"),
                files.path().join("deck.csv"),
            ],
            options: DeckFileOptions::default(),
            mismatch: Default::default(),
        }),
    )
    .unwrap();
    let scenario = Scenario::new(
        VehicleParams::preset(Preset::Car),
        Origin::ChainageM(0.0),
        10.0,
    );
    let direct = simulate(&loaded.field, &scenario, &SolverOptions::default(), None)
        .unwrap()
        .summary;
    assert_eq!(
        result["runs"][0]["summary"]["max_lateral_displacement_window"]["value"]
            .as_f64()
            .unwrap(),
        direct.max_lateral_displacement_window.value
    );

    // In use by a bridge response: the ground motion cannot be deleted.
    let r = c
        .delete(s.url(&format!("/v1/ground-motions/{gm_id}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 409);
    // Restarted, everything is still there.
    drop(s);
    let s = Server::start(&db, &[]);
    let again: Value = get_json(&c, &s, format!("/v1/simulations/{id}/result"));
    assert_eq!(again["runs"], result["runs"]);
}

fn bad_uploads_name_the_problem(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--upload-limit-mib", "1"]);
    // A server refusing an oversize body closes that connection before reading it all:
    // no connection reuse, so the next request does not meet a closed socket.
    let c = Client::builder()
        .pool_max_idle_per_host(0)
        .timeout(Duration::from_secs(30))
        .build()
        .unwrap();
    let post = |query: &str, body: Vec<u8>| {
        let r = c
            .post(s.url(&format!("/v1/ground-motions{query}")))
            .body(body)
            .send()
            .unwrap();
        let code = r.status().as_u16();
        (code, r.text().unwrap())
    };
    let two_col = b"0.00 1.0\n0.01 2.0\n0.02 3.0\n0.03 1.0\n".to_vec();
    let cases: Vec<(&str, Vec<u8>, u16, &str)> = vec![
        ("", two_col.clone(), 400, "units"),
        ("?units=furlongs", two_col.clone(), 400, "units: `furlongs`"),
        ("?units=g&format=cobol", two_col.clone(), 400, "format"),
        ("?units=g&format=text", b"0.00 1.0\n0.01 nan\n0.02 3.0\n".to_vec(), 400, "line 2"),
        ("?units=g", Vec::new(), 400, "empty"),
        (
            "",
            b"PEER NGA\nevent\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS=   10, DT=   .0100 SEC\n0.1 0.2 0.3\n".to_vec(),
            400,
            "10",
        ),
        ("?units=g", vec![b'1'; 2 * 1024 * 1024], 413, ""),
        ("?units=g&axes=W%3DNS", two_col.clone(), 400, "axes"),
        ("?units=g&bogus=1", two_col.clone(), 400, "bogus"),
    ];
    for (query, body, status, expected) in cases {
        let (code, text) = post(query, body);
        assert_eq!(code, status, "{query}: {text}");
        assert!(text.contains(expected), "{query}: {text}");
    }
    // A multipart part past the limit is the limit's 413 as a problem document, not a
    // broken body's 400 (the form written out, so that it goes as one body, as the raw
    // upload above).
    let mut form = b"--XBOUNDARYX\r\nContent-Disposition: form-data; name=\"file\"; filename=\"big.txt\"\r\n\r\n".to_vec();
    form.extend(std::iter::repeat_n(b'1', 2 * 1024 * 1024));
    form.extend_from_slice(b"\r\n--XBOUNDARYX--\r\n");
    let r = c
        .post(s.url("/v1/ground-motions/files?units=g"))
        .header("content-type", "multipart/form-data; boundary=XBOUNDARYX")
        .body(form)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 413);
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    assert!(r.text().unwrap().contains("upload-limit-mib"));
    let r = c
        .post(s.url("/v1/bridge-responses?ground_motion=nope"))
        .body("x")
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    assert!(r.text().unwrap().contains("no ground motion nope"));
    for path in [
        "/v1/ground-motions/nope",
        "/v1/ground-motions/nope/series",
        "/v1/bridge-responses/nope",
    ] {
        assert_eq!(
            c.get(s.url(path)).send().unwrap().status().as_u16(),
            404,
            "{path}"
        );
    }
    assert_eq!(
        c.delete(s.url("/v1/ground-motions/nope"))
            .send()
            .unwrap()
            .status()
            .as_u16(),
        404
    );
    let body = json!({"field": {"ground_motion": "nope"}, "vehicles": [{"vehicle": "car", "speed_m_s": 5.0}]});
    let (code, problem) = submit(&c, &s, &body);
    assert_eq!(code, 400);
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("no ground motion nope"),
        "{problem}"
    );
}

fn api_keys_separate_tenants(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let alice = create_key(&db, "alice");
    let bob = create_key(&db, "bob");
    assert_ne!(alice, bob);
    let s = Server::start_with_keys(&db, &[]);
    let c = client();
    let body = json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 10.0}]});
    // No key, a malformed header, an unknown key: 401 with a problem document.
    let r = c.post(s.url("/v1/simulations")).json(&body).send().unwrap();
    assert_eq!(r.status().as_u16(), 401);
    assert_eq!(r.headers()["www-authenticate"], "Bearer");
    assert!(r.text().unwrap().contains("quakedrive keys create"));
    let r = c
        .post(s.url("/v1/simulations"))
        .header("Authorization", "Basic x")
        .json(&body)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 401);
    let r = c
        .post(s.url("/v1/simulations"))
        .bearer_auth("qd_not_a_key")
        .json(&body)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 401);
    // Health needs no key; the vehicles (presets and the tenant's own) do.
    assert_eq!(
        c.get(s.url("/healthz")).send().unwrap().status().as_u16(),
        200
    );
    assert_eq!(
        c.get(s.url("/v1/vehicles"))
            .send()
            .unwrap()
            .status()
            .as_u16(),
        401
    );

    let r = c
        .post(s.url("/v1/simulations"))
        .bearer_auth(&alice)
        .json(&body)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let job: Value = r.json().unwrap();
    let id = job["id"].as_str().unwrap();
    let mine = c
        .get(s.url(&format!("/v1/simulations/{id}")))
        .bearer_auth(&alice)
        .send()
        .unwrap();
    assert_eq!(mine.status().as_u16(), 200);
    // Bob cannot see, read or cancel Alice's job: it does not exist for him.
    for path in [
        format!("/v1/simulations/{id}"),
        format!("/v1/simulations/{id}/result"),
    ] {
        assert_eq!(
            c.get(s.url(&path))
                .bearer_auth(&bob)
                .send()
                .unwrap()
                .status()
                .as_u16(),
            404,
            "{path}"
        );
    }
    let r = c
        .post(s.url(&format!("/v1/simulations/{id}/cancel")))
        .bearer_auth(&bob)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    // Nor her ground motions.
    let r = c
        .post(s.url("/v1/ground-motions?units=g&dt_s=0.01"))
        .bearer_auth(&alice)
        .body("0.1\n0.2\n-0.1\n0.05\n")
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201);
    let gm: Value = r.json().unwrap();
    let gm_id = gm["ground_motion"]["id"].as_str().unwrap();
    let r = c
        .get(s.url(&format!("/v1/ground-motions/{gm_id}")))
        .bearer_auth(&bob)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    let list: Value = c
        .get(s.url("/v1/ground-motions"))
        .bearer_auth(&bob)
        .send()
        .unwrap()
        .json()
        .unwrap();
    assert_eq!(list["items"].as_array().unwrap().len(), 0);
    // The embedded default is the development tenant's, but every tenant runs on it by name.
    let r = c
        .get(s.url("/v1/ground-motions/example-viaduct-record"))
        .bearer_auth(&bob)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    let r = c
        .post(s.url("/v1/simulations"))
        .bearer_auth(&bob)
        .json(&json!({"field": "viaduct", "vehicles": [{"vehicle": "bus", "speed_m_s": 10.0}]}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let viaduct_job: Value = r.json().unwrap();
    let viaduct_job = viaduct_job["id"].as_str().unwrap();
    let start = Instant::now();
    loop {
        let job: Value = c
            .get(s.url(&format!("/v1/simulations/{viaduct_job}")))
            .bearer_auth(&bob)
            .send()
            .unwrap()
            .json()
            .unwrap();
        if job["state"] == "succeeded" {
            break;
        }
        assert!(
            job["state"] != "failed" && start.elapsed() < Duration::from_secs(30),
            "{job}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let theirs = json!({"field": {"ground_motion": gm_id}, "vehicles": [{"vehicle": "car", "speed_m_s": 1.0}]});
    let r = c
        .post(s.url("/v1/simulations"))
        .bearer_auth(&bob)
        .json(&theirs)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    // The same Idempotency-Key from two tenants makes two jobs.
    let a = c
        .post(s.url("/v1/simulations"))
        .bearer_auth(&alice)
        .header("Idempotency-Key", "same")
        .json(&body)
        .send()
        .unwrap();
    let b = c
        .post(s.url("/v1/simulations"))
        .bearer_auth(&bob)
        .header("Idempotency-Key", "same")
        .json(&body)
        .send()
        .unwrap();
    assert_eq!((a.status().as_u16(), b.status().as_u16()), (202, 202));
}

#[test]
fn anonymous_access_is_refused_off_loopback() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .args([
            "serve",
            "--listen",
            "0.0.0.0:0",
            "--allow-anonymous",
            "--data-dir",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("loopback"));
}

fn the_event_stream_follows_a_job_to_its_end_and_metrics_count_it(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--workers", "1"]);
    let c = client();
    let runs: Vec<Value> = (0..20)
        .map(|i| json!({"vehicle": "car", "speed_m_s": 20.0, "origin_chainage_m": 10.0 * i as f64}))
        .collect();
    let (code, job) = submit(&c, &s, &json!({"field": "example", "vehicles": runs}));
    assert_eq!(code, 202);
    let id = job["id"].as_str().unwrap();
    // Read the whole stream: it ends by itself after the final state.
    let r = c
        .get(s.url(&format!("/v1/simulations/{id}/events")))
        .send()
        .unwrap();
    assert_eq!(r.headers()["content-type"], "text/event-stream");
    let text = r.text().unwrap();
    let events: Vec<(&str, Value)> = text
        .split("\n\n")
        .filter_map(|block| {
            let name = block.lines().find_map(|l| l.strip_prefix("event: "))?;
            let data = block.lines().find_map(|l| l.strip_prefix("data: "))?;
            Some((name, serde_json::from_str(data).unwrap()))
        })
        .collect();
    let (last_name, last) = events.last().expect("some events");
    assert_eq!(
        (*last_name, last["state"].as_str().unwrap()),
        ("state", "succeeded"),
        "{text}"
    );
    assert_eq!(last["runs_done"], 20);
    // Progress only grows.
    let done: Vec<i64> = events
        .iter()
        .map(|(_, e)| e["runs_done"].as_i64().unwrap())
        .collect();
    assert!(done.windows(2).all(|w| w[0] <= w[1]), "{done:?}");

    let metrics = c.get(s.url("/metrics")).send().unwrap().text().unwrap();
    assert!(
        metrics.contains("quakedrive_jobs{state=\"succeeded\"} 1"),
        "{metrics}"
    );
    assert!(
        metrics.contains("quakedrive_shard_duration_seconds_count 1"),
        "{metrics}"
    );
    assert!(metrics.contains("quakedrive_workers_alive 1"), "{metrics}");
    assert!(
        metrics.contains("quakedrive_http_requests_total{class=\"2xx_3xx\"}"),
        "{metrics}"
    );
}

fn json_requests_stay_small(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let padding = "x".repeat(3 * 1024 * 1024);
    let body = format!(r#"{{"field": "example", "vehicles": [], "pad": "{padding}"}}"#);
    let r = c
        .post(s.url("/v1/simulations"))
        .header("content-type", "application/json")
        .body(body)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 413);
}

fn time_histories_come_back_as_json_columns_csv_or_svg(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let body = json!({"field": "example", "vehicles": [{"vehicle": "bus", "speed_m_s": 15.0}],
                      "history": {"decimation": 20, "channels": ["chainage_m", "lat_disp_rel_m", "normal_load_fl_n"]}});
    let (code, job) = submit(&c, &s, &body);
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap();
    wait_for(&c, &s, id, "succeeded", Duration::from_secs(20));
    let h: Value = get_json(&c, &s, format!("/v1/simulations/{id}/runs/0/history"));
    // The library's run with the same request, sample for sample.
    let field = example_field();
    let scenario = Scenario::new(
        VehicleParams::preset(Preset::Bus),
        Origin::ChainageM(0.0),
        15.0,
    );
    let request = quakedrive::sim::HistoryRequest {
        decimation: 20,
        channels: vec![
            quakedrive::sim::Channel::Chainage,
            quakedrive::sim::Channel::LatDispRel,
            quakedrive::sim::Channel::NormalLoadFl,
        ],
    };
    let direct = simulate(&field, &scenario, &SolverOptions::default(), Some(&request))
        .unwrap()
        .history;
    let lat: Vec<f64> = h["lat_disp_rel_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(
        lat,
        direct
            .channel(quakedrive::sim::Channel::LatDispRel)
            .unwrap()
    );
    assert_eq!(h["t_s"].as_array().unwrap().len(), direct.t_s.len());
    // Fewer channels, thinner, as CSV.
    let csv = c
        .get(s.url(&format!(
            "/v1/simulations/{id}/runs/0/history?channels=lat_disp_rel_m&decimation=5"
        )))
        .header("Accept", "text/csv")
        .send()
        .unwrap();
    assert_eq!(csv.headers()["content-type"], "text/csv");
    let text = csv.text().unwrap();
    assert!(text.starts_with("t_s,lat_disp_rel_m\n"), "{}", &text[..40]);
    assert_eq!(text.lines().count() - 1, direct.t_s.len().div_ceil(5));
    // As a plot: one line per channel, against time, with a legend.
    let svg = c
        .get(s.url(&format!(
            "/v1/simulations/{id}/runs/0/history?channels=lat_disp_rel_m&decimation=5"
        )))
        .header("Accept", "image/svg+xml")
        .send()
        .unwrap();
    assert_eq!(svg.headers()["content-type"], "image/svg+xml");
    let svg = svg.text().unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let texts: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(str::trim)
        .collect();
    assert!(
        texts.contains(&"lateral displacement (to the lane centre)")
            && texts.contains(&"record time [s]")
            && texts.contains(&"displacement [m]"),
        "{texts:?}"
    );
    let n = direct.t_s.len().div_ceil(5);
    let line = doc.descendants().find(|n| {
        n.has_tag_name("path")
            && n.attribute("class") == Some("line")
            && n.attribute("d")
                .is_some_and(|d| d.matches(['M', 'L']).count() > 100)
    });
    assert!(line.is_some_and(|l| l.attribute("d").unwrap().matches(['M', 'L']).count() <= n));
    // What was not kept is a clear error.
    let r = c
        .get(s.url(&format!(
            "/v1/simulations/{id}/runs/0/history?channels=roll_rad"
        )))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    assert_eq!(
        c.get(s.url(&format!("/v1/simulations/{id}/runs/9/history")))
            .send()
            .unwrap()
            .status()
            .as_u16(),
        404
    );
    let bad = json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 1.0}], "history": {"channels": ["warp_factor"]}});
    let (code, problem) = submit(&c, &s, &bad);
    assert_eq!(code, 400);
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("no channel `warp_factor`"),
        "{problem}"
    );
}

fn browsers_may_call_from_configured_origins_and_requests_carry_ids(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--cors-origin", "https://dash.example"]);
    let c = client();
    let r = c
        .request(reqwest::Method::OPTIONS, s.url("/v1/simulations"))
        .header("Origin", "https://dash.example")
        .header("Access-Control-Request-Method", "POST")
        .header(
            "Access-Control-Request-Headers",
            "authorization,content-type",
        )
        .send()
        .unwrap();
    assert_eq!(
        r.headers()["access-control-allow-origin"],
        "https://dash.example"
    );
    let r = c
        .get(s.url("/healthz"))
        .header("Origin", "https://evil.example")
        .send()
        .unwrap();
    assert!(!r.headers().contains_key("access-control-allow-origin"));
    // Every answer carries a request id (the client's, or a new one) for the logs.
    assert!(r.headers().contains_key("x-request-id"));
    let r = c
        .get(s.url("/healthz"))
        .header("x-request-id", "abc-123")
        .send()
        .unwrap();
    assert_eq!(r.headers()["x-request-id"], "abc-123");
    // A browser may read the id (to quote it when it reports a problem).
    let r = c
        .get(s.url("/v1/vehicles"))
        .header("Origin", "https://dash.example")
        .send()
        .unwrap();
    let exposed = r.headers()["access-control-expose-headers"]
        .to_str()
        .unwrap();
    assert!(exposed.contains("x-request-id"), "{exposed}");
}

/// API keys as users expect: listed (never the key itself) with name, tenant, created and
/// last-used times and expiry, from the command line and the admin-only API; revoked
/// with immediate effect; expired keys refused; the bearer scheme in any case.
fn api_keys_are_managed_as_users_expect(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let cli = |args: &[&str]| -> String {
        let out = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
            .arg("keys")
            .args(args)
            .args(db.args())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let admin = cli(&["create", "--name", "root", "--admin"])
        .trim()
        .to_owned();
    let user = cli(&[
        "create",
        "--name",
        "dash",
        "--tenant",
        "hanshin",
        "--expires-in-days",
        "30",
    ])
    .trim()
    .to_owned();
    let s = Server::start_with_keys(&db, &[]);
    let c = client();
    let get = |path: &str, key: &str| c.get(s.url(path)).bearer_auth(key).send().unwrap();
    // The scheme is case-insensitive (RFC 9110).
    let r = c
        .get(s.url("/v1/vehicles"))
        .header("authorization", format!("bearer {user}"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    // The admin API is the admin's.
    let r = get("/v1/keys", &user);
    assert_eq!(r.status().as_u16(), 403);
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let page: Value = get("/v1/keys", &admin).json().unwrap();
    let items = page["items"].as_array().unwrap();
    assert_eq!(items.len(), 2, "{page}");
    assert!(
        !page.to_string().contains(&user) && !page.to_string().contains(&admin),
        "no key is shown again"
    );
    let dash = items.iter().find(|k| k["name"] == "dash").unwrap();
    assert_eq!(dash["tenant"], "hanshin");
    assert_eq!(dash["admin"], false);
    assert!(dash["expires_at"].as_str().unwrap() > dash["created_at"].as_str().unwrap());
    assert!(!dash["last_used_at"].is_null(), "used above: {dash}");
    let dash_id = dash["id"].as_str().unwrap().to_owned();
    // The command line lists the same, without the keys.
    let listed = cli(&["list", "--json"]);
    assert_eq!(listed.lines().count(), 2, "{listed}");
    assert!(listed.contains(&dash_id) && !listed.contains(&user));
    // Created through the API: shown once, it works at once.
    let r = c
        .post(s.url("/v1/keys"))
        .bearer_auth(&admin)
        .json(&json!({"name": "ops", "expires_at": "2001-01-01T00:00:00Z"}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400, "an expiry in the past");
    let soon = quakedrive::service::store::rfc3339(
        time::OffsetDateTime::now_utc() + time::Duration::seconds(3),
    );
    let r = c
        .post(s.url("/v1/keys"))
        .bearer_auth(&admin)
        .json(&json!({"name": "ops", "expires_at": soon}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201);
    let created: Value = r.json().unwrap();
    let ops = created["key"].as_str().unwrap().to_owned();
    assert_eq!(created["info"]["tenant"], "ops");
    assert_eq!(get("/v1/vehicles", &ops).status().as_u16(), 200);
    // Revoked through the API: refused from the next request on.
    let r = c
        .delete(s.url(&format!("/v1/keys/{dash_id}")))
        .bearer_auth(&admin)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    assert!(!r.json::<Value>().unwrap()["revoked_at"].is_null());
    let r = get("/v1/vehicles", &user);
    assert_eq!(r.status().as_u16(), 401);
    assert!(r.text().unwrap().contains("revoked"));
    // Expired: refused once its time has passed.
    let start = Instant::now();
    while get("/v1/vehicles", &ops).status().as_u16() == 200 {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "the key never expired"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    assert_eq!(get("/v1/vehicles", &ops).status().as_u16(), 401);
    // Revoked on the command line.
    let admin_id = get("/v1/keys", &admin).json::<Value>().unwrap()["items"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["name"] == "root")
        .unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    assert!(cli(&["revoke", &admin_id]).contains("revoked"));
    assert_eq!(get("/v1/keys", &admin).status().as_u16(), 401);
}

/// Whatever goes wrong is a problem document (RFC 9457) naming what to do: an unknown
/// route (404), a method the path does not take (405 with `Allow`), a JSON body without
/// its media type (415), a query that does not parse (400), NUL characters in any text.
fn every_error_is_a_problem_document(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let problem = |r: reqwest::blocking::Response, status: u16| -> Value {
        assert_eq!(r.status().as_u16(), status);
        assert_eq!(r.headers()["content-type"], "application/problem+json");
        let body: Value = r.json().unwrap();
        assert_eq!(body["status"], status, "{body}");
        assert!(!body["detail"].as_str().unwrap().is_empty(), "{body}");
        body
    };
    let body = problem(c.get(s.url("/v1/no-such-thing")).send().unwrap(), 404);
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("/v1/no-such-thing"),
        "{body}"
    );
    let r = c.put(s.url("/v1/simulations")).send().unwrap();
    let allow = r.headers()["allow"].to_str().unwrap().to_owned();
    assert!(allow.contains("GET") && allow.contains("POST"), "{allow}");
    problem(r, 405);
    let body = problem(
        c.post(s.url("/v1/simulations"))
            .body(r#"{"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 1}]}"#)
            .send()
            .unwrap(),
        415,
    );
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("application/json"),
        "{body}"
    );
    let body = problem(
        c.get(s.url("/v1/ground-motions?limit=many"))
            .send()
            .unwrap(),
        400,
    );
    assert!(body["detail"].as_str().unwrap().contains("limit"), "{body}");
    problem(c.get(s.url("/v1/bridges?limit=0")).send().unwrap(), 400);
    // NUL characters: refused the same way on both engines (PostgreSQL cannot store
    // them), naming where.
    let body = problem(c.get(s.url("/v1/bridges/ab%00cd")).send().unwrap(), 400);
    assert!(body["detail"].as_str().unwrap().contains("NUL"), "{body}");
    problem(
        c.get(s.url("/v1/ground-motions?after=%00")).send().unwrap(),
        400,
    );
    let body = problem(
        c.post(s.url("/v1/simulations"))
            .json(&json!({"field": {"ground_motion": "x\u{0}y"}, "vehicles": []}))
            .send()
            .unwrap(),
        400,
    );
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .starts_with("field.ground_motion"),
        "{body}"
    );
    // A request's head beyond what is read: 414 and 431 as problem documents naming the
    // size and the limit (hyper's own answers, beyond its larger buffers, have no body).
    let long = format!("/v1/ground-motions?after={}", "a".repeat(9000));
    let body = problem(c.get(s.url(&long)).send().unwrap(), 414);
    assert!(
        body["detail"].as_str().unwrap().contains("at most 8192"),
        "{body}"
    );
    let body = problem(
        c.get(s.url("/v1/ground-motions"))
            .header("x-padding", "p".repeat(70_000))
            .send()
            .unwrap(),
        431,
    );
    assert!(
        body["detail"].as_str().unwrap().contains("65536 bytes"),
        "{body}"
    );
    let mut many = c.get(s.url("/v1/ground-motions"));
    for k in 0..150 {
        many = many.header(format!("x-field-{k}"), "1");
    }
    let body = problem(many.send().unwrap(), 431);
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("at most 100 fields"),
        "{body}"
    );
}

/// Every collection lists with the same cursor paging, jobs filter by state, kind and
/// creation time, and DELETE works where a user expects it, refused (409, naming what
/// uses the thing) while something still needs it.
fn collections_page_filter_and_delete_alike(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--workers", "1"]);
    let c = client();
    let submit = |path: &str, body: Value| -> String {
        let r = c.post(s.url(path)).json(&body).send().unwrap();
        let code = r.status().as_u16();
        assert_eq!(code, 202, "{path}: {}", r.text().unwrap());
        r.json::<Value>().unwrap()["id"]
            .as_str()
            .unwrap()
            .to_owned()
    };
    let one = json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 20.0, "duration_s": 6.0}]});
    let sims: Vec<String> = (0..3)
        .map(|_| submit("/v1/simulations", one.clone()))
        .collect();
    let study = submit(
        "/v1/studies",
        json!({"sweeps": [{"vehicles": ["car"], "speeds_m_s": [10.0, 20.0]}], "duration_s": 6.0}),
    );
    for id in &sims {
        wait_for(&c, &s, id, "succeeded", Duration::from_secs(60));
    }
    wait_for(&c, &s, &study, "succeeded", Duration::from_secs(60));
    // Paging: two then one, the cursor of the last page null.
    let page = get_json(&c, &s, "/v1/simulations?limit=2");
    let ids: Vec<&str> = page["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, [sims[0].as_str(), sims[1].as_str()], "{page}");
    assert!(page["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|j| j["kind"] == "simulation"));
    let next = page["next_after"].as_str().unwrap();
    let page = get_json(&c, &s, format!("/v1/simulations?limit=2&after={next}"));
    assert_eq!(page["items"].as_array().unwrap().len(), 1, "{page}");
    assert!(page["next_after"].is_null());
    // Newest first, paged the same way.
    let ids = |page: &Value| -> Vec<String> {
        page["items"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["id"].as_str().unwrap().to_owned())
            .collect()
    };
    let newest = get_json(&c, &s, "/v1/simulations?limit=2&order=newest_first");
    assert_eq!(ids(&newest), [sims[2].clone(), sims[1].clone()], "{newest}");
    let next = newest["next_after"].as_str().unwrap();
    let rest = get_json(
        &c,
        &s,
        format!("/v1/simulations?limit=2&order=newest_first&after={next}"),
    );
    assert_eq!(ids(&rest), [sims[0].clone()], "{rest}");
    // Filters: kind on /v1/jobs, state, creation time.
    let all = get_json(&c, &s, "/v1/jobs");
    assert_eq!(all["items"].as_array().unwrap().len(), 4, "{all}");
    let studies = get_json(&c, &s, "/v1/jobs?kind=study");
    assert_eq!(studies["items"][0]["id"], study.as_str());
    assert_eq!(
        get_json(&c, &s, "/v1/studies")["items"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        get_json(&c, &s, "/v1/simulations?state=queued")["items"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    assert_eq!(
        get_json(&c, &s, "/v1/simulations?state=succeeded")["items"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    let created = all["items"][1]["created_at"].as_str().unwrap();
    let later = get_json(&c, &s, format!("/v1/jobs?created_from={created}"));
    assert_eq!(later["items"].as_array().unwrap().len(), 3, "{later}");
    let earlier = get_json(&c, &s, format!("/v1/jobs?created_before={created}"));
    assert_eq!(earlier["items"].as_array().unwrap().len(), 1, "{earlier}");
    let r = c
        .get(s.url("/v1/jobs?created_from=yesterday"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let r = c.get(s.url("/v1/jobs?state=sleeping")).send().unwrap();
    assert_eq!(r.status().as_u16(), 400);
    // Inputs are listed the same way.
    for path in [
        "/v1/ground-motions",
        "/v1/bridges",
        "/v1/bridge-models",
        "/v1/bridge-responses",
    ] {
        let page = get_json(&c, &s, format!("{path}?limit=1"));
        assert_eq!(page["items"].as_array().unwrap().len(), 1, "{path}: {page}");
        assert!(
            page["next_after"].is_string() || page["next_after"].is_null(),
            "{path}"
        );
    }
    // DELETE: a simulation and a study with their results.
    let r = c
        .delete(s.url(&format!("/v1/simulations/{}", sims[0])))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    let r = c
        .get(s.url(&format!("/v1/simulations/{}/result", sims[0])))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    let r = c
        .delete(s.url(&format!("/v1/simulations/{study}")))
        .send()
        .unwrap();
    assert_eq!(
        r.status().as_u16(),
        404,
        "a study is not deleted as a simulation"
    );
    let r = c
        .delete(s.url(&format!("/v1/studies/{study}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    assert_eq!(
        get_json(&c, &s, "/v1/jobs")["items"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    // A running job is not deleted: 409 saying to cancel it first.
    let long = submit(
        "/v1/simulations",
        json!({"field": "example", "vehicles": (0..200).map(|_| json!({"vehicle": "bus", "speed_m_s": 0.0})).collect::<Vec<_>>()}),
    );
    let r = c
        .delete(s.url(&format!("/v1/simulations/{long}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 409);
    assert!(r.text().unwrap().contains("cancel it first"));
    let r = c
        .post(s.url(&format!("/v1/simulations/{long}/cancel")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    wait_for(&c, &s, &long, "cancelled", Duration::from_secs(30));
    let r = c
        .delete(s.url(&format!("/v1/simulations/{long}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    // A simulation on the embedded default, whose inputs are deleted below.
    let on_viaduct = submit(
        "/v1/simulations",
        json!({"field": "viaduct", "vehicles": [{"vehicle": "truck", "speed_m_s": 10.0, "origin_node": 3, "duration_s": 8.0}]}),
    );
    wait_for(&c, &s, &on_viaduct, "succeeded", Duration::from_secs(60));
    let result = get_json(&c, &s, format!("/v1/simulations/{on_viaduct}/result"));
    let origin = result["runs"][0]["origin_chainage_m"].as_f64().unwrap();
    assert!(origin > 0.0, "node 3 lies beyond the first node: {result}");
    // Inputs: a bridge used by a bridge model and a response is refused, naming them;
    // the model, then the response, then the bridge go.
    let r = c
        .delete(s.url("/v1/bridges/example-viaduct"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 409);
    let text = r.text().unwrap();
    assert!(
        text.contains("bridge model example-viaduct-modes")
            && text.contains("bridge response example-viaduct-response"),
        "{text}"
    );
    let response = submit(
        "/v1/bridge-models/example-viaduct-modes/responses",
        json!({"ground_motion": "example-viaduct-record", "duration_s": 2.0}),
    );
    let start = Instant::now();
    while get_json(&c, &s, format!("/v1/response-jobs/{response}"))["state"] != "succeeded" {
        assert!(start.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(50));
    }
    // The viaduct is in service with this model: refused until it is taken out.
    let r = c
        .delete(s.url("/v1/bridge-models/example-viaduct-modes"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 409);
    assert!(r
        .text()
        .unwrap()
        .contains("bridge example-viaduct in service"));
    let r = c
        .delete(s.url("/v1/bridges/example-viaduct/service"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    let r = c
        .delete(s.url("/v1/bridge-models/example-viaduct-modes"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    let r = c
        .get(s.url("/v1/bridge-models/example-viaduct-modes"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    for id in [response.as_str(), "example-viaduct-response"] {
        let r = c
            .delete(s.url(&format!("/v1/bridge-responses/{id}")))
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 204, "{id}");
    }
    let r = c
        .delete(s.url(&format!("/v1/response-jobs/{response}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    let r = c
        .delete(s.url("/v1/bridges/example-viaduct"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    let r = c
        .delete(s.url("/v1/bridges/example-viaduct"))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    // The result of a simulation whose inputs were deleted stays readable; the origin
    // given as a node has no chainage any more.
    let after = get_json(&c, &s, format!("/v1/simulations/{on_viaduct}/result"));
    assert_eq!(after["runs"][0]["summary"], result["runs"][0]["summary"]);
    assert_eq!(after["runs"][0]["origin_node"], 3);
    assert!(after["runs"][0]["origin_chainage_m"].is_null(), "{after}");
}

/// A job of `runs` bus runs at rest on the example: about 15 ms each in release.
fn long_job(runs: usize) -> Value {
    let runs: Vec<Value> = (0..runs)
        .map(|_| json!({"vehicle": "bus", "speed_m_s": 0.0}))
        .collect();
    json!({"field": "example", "vehicles": runs})
}

fn sigterm_lets_running_jobs_finish_within_the_grace_period(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--workers", "1", "--shutdown-grace-s", "60"]);
    let c = client();
    let (_, running) = submit(&c, &s, &long_job(150));
    let (_, waiting) = submit(&c, &s, &long_job(150));
    let (running, waiting) = (
        running["id"].as_str().unwrap(),
        waiting["id"].as_str().unwrap(),
    );
    wait_for(&c, &s, running, "running", Duration::from_secs(10));
    let (took, exit) = s.terminate();
    assert!(
        exit.success(),
        "a clean exit after SIGTERM, not {exit}; the server said:\n{}",
        db.server_log()
    );
    let s = Server::start(&db, &["--workers", "1"]);
    let first = get_json(&c, &s, format!("/v1/simulations/{running}"));
    assert_eq!(
        first["state"], "succeeded",
        "finished before exit ({took:?}): {first}"
    );
    assert_eq!(first["attempts"], 1);
    assert_eq!(first["runs_done"], 150);
    // The second was not started during the shutdown: it runs now.
    let second = get_json(&c, &s, format!("/v1/simulations/{waiting}"));
    assert!(
        matches!(second["state"].as_str(), Some("queued" | "running")),
        "{second}"
    );
    wait_for(&c, &s, waiting, "succeeded", Duration::from_secs(60));
}

/// The handler is in place before the address is announced: a SIGTERM sent the moment
/// `listening on` is read is a graceful shutdown, not the default immediate death.
fn sigterm_right_after_the_address_is_announced_is_graceful(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    for _ in 0..3 {
        let s = Server::start(&db, &["--workers", "1"]);
        let (_, exit) = s.terminate();
        assert!(
            exit.success(),
            "a clean exit after SIGTERM, not {exit}; the server said:\n{}",
            db.server_log()
        );
    }
}

fn sigterm_requeues_jobs_still_running_after_the_grace_period(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--workers", "1", "--shutdown-grace-s", "0"]);
    let c = client();
    let (_, job) = submit(&c, &s, &long_job(400));
    let id = job["id"].as_str().unwrap();
    wait_for(&c, &s, id, "running", Duration::from_secs(10));
    let (took, exit) = s.terminate();
    assert!(
        exit.success(),
        "a clean exit after SIGTERM, not {exit}; the server said:\n{}",
        db.server_log()
    );
    assert!(
        took < Duration::from_secs(3),
        "interrupted at once, took {took:?}"
    );
    let s = Server::start(&db, &["--workers", "1"]);
    let done = wait_for(&c, &s, id, "succeeded", Duration::from_secs(60));
    assert_eq!(done["attempts"], 2, "run again after the restart: {done}");
    let result = get_json(&c, &s, format!("/v1/simulations/{id}/result"));
    assert_eq!(result["runs"].as_array().unwrap().len(), 400);
}

fn bursts_beyond_the_concurrency_limits_get_503(backend: Backend) {
    use std::io::Write;
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--max-uploads", "1"]);
    let c = client();
    // An upload whose body arrives slowly holds the only upload slot...
    let address = s.base.strip_prefix("http://").unwrap().to_owned();
    let mut slow = std::net::TcpStream::connect(&address).unwrap();
    write!(
        slow,
        "POST /v1/ground-motions?units=g&dt_s=0.01 HTTP/1.1\r\nhost: {address}\r\ncontent-length: 1000000\r\n\r\n0.1\n0.2\n"
    )
    .unwrap();
    slow.flush().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    // ...so a second one is refused at once, with a problem document and Retry-After.
    let r = c
        .post(s.url("/v1/ground-motions?units=g&dt_s=0.01"))
        .body("0.1\n0.2\n0.3\n")
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 503);
    assert_eq!(r.headers()["retry-after"], "1");
    let problem: Value = r.json().unwrap();
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("uploads at once"),
        "{problem}"
    );
    // Other requests are not affected, and the slot frees when the slow upload goes.
    assert_eq!(
        c.get(s.url("/healthz")).send().unwrap().status().as_u16(),
        200
    );
    drop(slow);
    std::thread::sleep(Duration::from_millis(300));
    let r = c
        .post(s.url("/v1/ground-motions?units=g&dt_s=0.01"))
        .body("0.1\n0.2\n0.3\n")
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
}

fn bridges_hold_node_tables_that_deck_responses_reuse(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let files = tempfile::tempdir().unwrap();
    write_inputs(files.path());
    let s = Server::start(&db, &[]);
    let c = client();
    let table = std::fs::read_to_string(files.path().join("nodes.csv")).unwrap();
    let r = c
        .post(s.url("/v1/bridges?name=five%20spans"))
        .body(table)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201);
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let bridge: Value = r.json().unwrap();
    let bridge_id = bridge["bridge"]["id"].as_str().unwrap().to_owned();
    assert_eq!(location, format!("/v1/bridges/{bridge_id}"));
    assert_eq!(bridge["bridge"]["nodes"], 5);
    assert_eq!(bridge["bridge"]["length_m"], 100.0);
    assert_eq!(bridge["deck_nodes"][2]["chainage_m"], 50.0);
    let got = get_json(&c, &s, &location);
    assert_eq!(got["deck_nodes"], bridge["deck_nodes"]);
    // Beside the embedded default's.
    assert_eq!(
        get_json(&c, &s, "/v1/bridges")["items"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    // Paged like every collection: one a page, the cursor leading to the second.
    let first = get_json(&c, &s, "/v1/bridges?limit=1");
    assert_eq!(first["items"].as_array().unwrap().len(), 1, "{first}");
    let after = first["next_after"].as_str().unwrap();
    let second = get_json(&c, &s, format!("/v1/bridges?limit=1&after={after}"));
    assert_eq!(second["items"].as_array().unwrap().len(), 1, "{second}");
    assert_ne!(second["items"][0]["id"], first["items"][0]["id"]);
    // A broken table: the problem names the line.
    let r = c
        .post(s.url("/v1/bridges"))
        .body("node,x_m\n1,0\n2,abc\n")
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let problem: Value = r.json().unwrap();
    assert!(
        problem["detail"].as_str().unwrap().contains("line 3"),
        "{problem}"
    );

    let gm_id = upload_record(&c, &s, files.path());
    // The deck response names the bridge instead of carrying a node table.
    let form = || {
        reqwest::blocking::multipart::Form::new()
            .file("file", files.path().join("deck.csv"))
            .unwrap()
    };
    let query = format!("ground_motion={gm_id}&bridge={bridge_id}");
    let (code, br) = post_bridge_response(&c, &s, &query, form());
    assert_eq!(code, 201, "{br}");
    assert_eq!(br["bridge_response"]["bridge_id"], bridge_id.as_str());
    assert_eq!(br["bridge_response"]["nodes"], 5);
    // Both a bridge and a nodes part: which one is meant is unclear.
    let both = form()
        .file("nodes", files.path().join("nodes.csv"))
        .unwrap();
    let r = c
        .post(s.url(&format!(
            "/v1/bridge-responses?ground_motion={gm_id}&bridge={bridge_id}"
        )))
        .multipart(both)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let r = c
        .post(s.url(&format!(
            "/v1/bridge-responses?ground_motion={gm_id}&bridge=nope"
        )))
        .multipart(form())
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    assert!(r.text().unwrap().contains("no bridge nope"));
}

fn custom_vehicles_are_stored_and_run_like_their_parameters(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let new = json!({"name": "heavy-bus", "base": "bus", "params": {"body_mass_kg": 15000.0}});
    let r = c.post(s.url("/v1/vehicles")).json(&new).send().unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let stored: Value = r.json().unwrap();
    let id = stored["id"].as_str().unwrap().to_owned();
    let mut expected = VehicleParams::preset(Preset::Bus);
    expected.name = "heavy-bus".into();
    expected.body_mass_kg = 15000.0;
    assert_eq!(stored["params"], serde_json::to_value(&expected).unwrap());
    let all = get_json(&c, &s, "/v1/vehicles");
    let names: Vec<&str> = all["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["car", "bus", "truck", "heavy-bus"]);
    let first = get_json(&c, &s, "/v1/vehicles?limit=2");
    assert_eq!(first["next_after"], "bus", "{first}");
    let rest = get_json(&c, &s, "/v1/vehicles?limit=2&after=bus");
    assert_eq!(rest["items"][1]["name"], "heavy-bus", "{rest}");
    assert_eq!(
        get_json(&c, &s, format!("/v1/vehicles/{id}"))["name"],
        "heavy-bus"
    );
    assert_eq!(get_json(&c, &s, "/v1/vehicles/truck")["preset"], true);
    // The same name twice, a preset's name, a parameter out of range, an unknown field.
    let r = c.post(s.url("/v1/vehicles")).json(&new).send().unwrap();
    assert_eq!(r.status().as_u16(), 409);
    for (bad, says) in [
        (
            json!({"name": "car", "base": "bus", "params": {}}),
            "preset",
        ),
        (
            json!({"name": "x", "base": "bus", "params": {"body_mass_kg": -1.0}}),
            "body_mass_kg",
        ),
        (
            json!({"name": "x", "base": "bus", "params": {"wings": 2}}),
            "wings",
        ),
        (
            json!({"name": "x", "params": {"body_mass_kg": 1000.0}}),
            "missing field",
        ),
        (
            json!({"name": "x", "base": "plane", "params": {}}),
            "no vehicle `plane`",
        ),
    ] {
        let r = c.post(s.url("/v1/vehicles")).json(&bad).send().unwrap();
        assert_eq!(r.status().as_u16(), 400, "{bad}");
        let problem: Value = r.json().unwrap();
        assert!(
            problem["detail"].as_str().unwrap().contains(says),
            "{bad}: {problem}"
        );
    }
    // A job naming it runs its parameters: the same result as giving them in full.
    let by_name =
        json!({"field": "example", "vehicles": [{"vehicle": "heavy-bus", "speed_m_s": 15.0}]});
    let in_full =
        json!({"field": "example", "vehicles": [{"vehicle": expected, "speed_m_s": 15.0}]});
    let (_, a) = submit(&c, &s, &by_name);
    let (_, b) = submit(&c, &s, &in_full);
    let (a, b) = (a["id"].as_str().unwrap(), b["id"].as_str().unwrap());
    wait_for(&c, &s, a, "succeeded", Duration::from_secs(20));
    wait_for(&c, &s, b, "succeeded", Duration::from_secs(20));
    let ra = get_json(&c, &s, format!("/v1/simulations/{a}/result"));
    let rb = get_json(&c, &s, format!("/v1/simulations/{b}/result"));
    assert_eq!(ra["runs"], rb["runs"]);
    let (code, problem) = submit(
        &c,
        &s,
        &json!({"field": "example", "vehicles": [{"vehicle": "plane", "speed_m_s": 1.0}]}),
    );
    assert_eq!(code, 400);
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .starts_with("vehicles[0].vehicle"),
        "{problem}"
    );
    // Deleting it leaves the jobs alone.
    assert_eq!(
        c.delete(s.url(&format!("/v1/vehicles/{id}")))
            .send()
            .unwrap()
            .status()
            .as_u16(),
        204
    );
    assert_eq!(
        c.delete(s.url(&format!("/v1/vehicles/{id}")))
            .send()
            .unwrap()
            .status()
            .as_u16(),
        404
    );
    assert_eq!(
        c.delete(s.url("/v1/vehicles/bus"))
            .send()
            .unwrap()
            .status()
            .as_u16(),
        400
    );
    assert_eq!(
        get_json(&c, &s, format!("/v1/simulations/{a}/result"))["runs"],
        ra["runs"]
    );
}

/// The document and its UI come from the server itself: no script from elsewhere.
#[test]
fn the_api_documents_itself_offline() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    let served: Value = get_json(&c, &s, "/openapi.json");
    let committed: Value = serde_json::from_str(include_str!("../openapi/openapi.json")).unwrap();
    assert_eq!(served, committed);
    let page = c.get(s.url("/docs/")).send().unwrap();
    assert_eq!(page.status().as_u16(), 200);
    let html = page.text().unwrap();
    assert!(html.contains("swagger-ui"), "{html}");
    for tag in html
        .split("<script")
        .skip(1)
        .chain(html.split("<link").skip(1))
    {
        let head = tag.split('>').next().unwrap_or_default();
        assert!(
            !head.contains("http://") && !head.contains("https://"),
            "external: {head}"
        );
    }
    let script = c.get(s.url("/docs/swagger-ui-bundle.js")).send().unwrap();
    assert_eq!(script.status().as_u16(), 200);
    assert!(script.bytes().unwrap().len() > 100_000);
    let init = c
        .get(s.url("/docs/swagger-initializer.js"))
        .send()
        .unwrap()
        .text()
        .unwrap();
    assert!(init.contains("/openapi.json"), "{init}");
}

/// The README's tour, as a user with their own files does it: a key, a PEER AT2 record,
/// an OpenSees model's recorder output (three `-time` files, X, Y, Z) with its node table,
/// a car at 20 m/s from the entry, poll, read the summary. The files are written here in
/// the formats those programs write.
fn the_readme_tour_works_with_a_key_an_at2_record_and_opensees_output(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let key = create_key(&db, "tour");
    let s = Server::start_with_keys(&db, &[]);
    let c = client();
    let n = 1500;
    let (at2, table, [x, y, z]) = tour_files();
    let r = c
        .post(s.url("/v1/ground-motions?axes=X%3D%231,Y%3D%231,Z%3D0.5*%231&name=tour"))
        .bearer_auth(&key)
        .body(at2)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let gm: Value = r.json().unwrap();
    let gm_id = gm["ground_motion"]["id"].as_str().unwrap().to_owned();
    assert_eq!(gm["ground_motion"]["samples"], n);
    let part = |name: &str, text: String| {
        reqwest::blocking::multipart::Part::text(text).file_name(name.to_owned())
    };
    let form = reqwest::blocking::multipart::Form::new()
        .part("nodes", part("nodes.csv", table))
        .part("X", part("deck_accel_X.out", x))
        .part("Y", part("deck_accel_Y.out", y))
        .part("Z", part("deck_accel_Z.out", z));
    let r = c
        .post(s.url(&format!("/v1/bridge-responses?ground_motion={gm_id}")))
        .bearer_auth(&key)
        .multipart(form)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let br: Value = r.json().unwrap();
    let br_id = br["bridge_response"]["id"].as_str().unwrap().to_owned();
    assert_eq!(br["bridge_response"]["nodes"], 9);
    assert_eq!(br["bridge_response"]["steps"], n);
    let body = json!({"field": {"ground_motion": gm_id, "bridge_response": br_id},
                      "vehicles": [{"vehicle": "car", "speed_m_s": 20.0, "origin_node": 1}]});
    let r = c
        .post(s.url("/v1/simulations"))
        .bearer_auth(&key)
        .json(&body)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let start = Instant::now();
    let job: Value = loop {
        let job: Value = c
            .get(s.url(&location))
            .bearer_auth(&key)
            .send()
            .unwrap()
            .json()
            .unwrap();
        if job["state"] == "succeeded" {
            break job;
        }
        assert!(
            job["state"] != "failed" && start.elapsed() < Duration::from_secs(30),
            "{job}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let result: Value = c
        .get(s.url(job["links"]["result"].as_str().unwrap()))
        .bearer_auth(&key)
        .send()
        .unwrap()
        .json()
        .unwrap();
    let summary = &result["runs"][0]["summary"];
    let lateral = summary["max_lateral_displacement_window"]["value"]
        .as_f64()
        .unwrap();
    // A 0.25 g record amplified up to 2.5 times on the deck moves a car sideways by
    // centimetres to decimetres, not by nothing and not off the bridge.
    assert!(lateral > 1e-3 && lateral < 2.0, "{summary}");
}

/// A study cut into shards survives SIGKILL of its process: after the restart the shards
/// resume with the runs not stored, and every run is stored exactly once.
fn a_sharded_study_survives_a_crash_with_every_run_once(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    // Two long shards (whole runs on the scalar solver: about a second each): the kill
    // after 60 stored runs surely lands inside one.
    let args = ["--shard-runs", "250", "--lease-s", "2", "--simd", "off"];
    let s = Server::start(&db, &args);
    let c = client();
    let id = common::submit_study_500(&c, &s);
    let study = |s: &Server| get_json(&c, s, format!("/v1/studies/{id}"));
    let start = Instant::now();
    while study(&s)["runs_done"].as_i64().unwrap() < 60 {
        assert!(start.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(10));
    }
    let pid = s.child.id();
    s.kill();
    let interrupted = db.running_shards_after_kill(pid, &id);
    let s = Server::start(&db, &args);
    let done = loop {
        let job = study(&s);
        if job["state"] == "succeeded" {
            break job;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "{job}");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(done["runs_done"], 500, "{done}");
    assert_eq!(done["shards"]["total"], 2);
    assert_eq!(done["shards"]["done"], 2);
    // What the kill interrupted ran again (read from the database after it).
    assert!(
        interrupted > 0,
        "the kill after 60 of 500 runs interrupted a shard"
    );
    assert!(done["attempts"].as_i64().unwrap() >= 2, "{done}");
    let page = get_json(&c, &s, format!("/v1/studies/{id}/runs?limit=5000"));
    let runs: Vec<i64> = page["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["run"].as_i64().unwrap())
        .collect();
    assert_eq!(runs, (0..500).collect::<Vec<_>>());
}

/// OpenSees's own modal export as its user has it (`tests/fixtures/opensees-eigen/`: the
/// `modalProperties` report, one `eigen N` Node recorder per mode, the node table) is a
/// bridge model with multipart parts, the recorders as `shapes` parts; a recorder of the
/// wrong length is named.
#[test]
fn an_opensees_modal_export_with_eigen_recorders_is_a_bridge_model() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/opensees-eigen");
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    let form = |broken: Option<usize>| {
        let file = |text: String, name: String| {
            reqwest::blocking::multipart::Part::text(text).file_name(name)
        };
        let mut form = reqwest::blocking::multipart::Form::new()
            .part(
                "modes",
                file(read("modal_report.txt"), "modal_report.txt".into()),
            )
            .part("nodes", file(read("nodes.csv"), "nodes.csv".into()));
        for k in 1..=12 {
            let name = format!("mode{k}.out");
            let mut text = read(&name);
            if broken == Some(k) {
                text = format!("{} 1.0 2.0\n", text.trim_end());
            }
            form = form.part("shapes", file(text, name));
        }
        form
    };
    let r = c
        .post(s.url("/v1/bridge-models?name=opensees-girder&damping_ratio=0.05"))
        .multipart(form(None))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let created: Value = r.json().unwrap();
    assert_eq!(created["bridge_model"]["modes"], 12);
    assert_eq!(created["bridge_model"]["nodes"], 57);
    let r = c
        .post(s.url("/v1/bridge-models?damping_ratio=0.05"))
        .multipart(form(Some(7)))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let text = r.text().unwrap();
    assert!(
        text.contains("mode7.out, line 1: 173 values in the row"),
        "{text}"
    );
}

/// A bridge described by its modes: stored (JSON or the CSV layout), its deck response to
/// an uploaded record computed by the service and stored like an upload, and a simulation
/// run on it; bad models and requests are named.
fn bridge_models_give_deck_responses_without_an_fe_program(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let files = tempfile::tempdir().unwrap();
    write_inputs(files.path());
    let s = Server::start(&db, &[]);
    let c = client();
    let gm = upload_record(&c, &s, files.path());
    // Two lateral modes of a 100 m deck; they hold half the mass: a warning.
    let shape = |k: f64| -> Vec<f64> {
        (0..5)
            .map(|j| 1e-3 * (k * std::f64::consts::PI * j as f64 / 4.0).sin())
            .collect()
    };
    let model = json!({
        "nodes": (0..5).map(|j| json!({"id": format!("{}", j + 1), "chainage_m": 25.0 * j as f64})).collect::<Vec<_>>(),
        "modes": [
            {"period_s": 0.8, "damping_ratio": 0.02, "participation": [0.0, 600.0, 0.0],
             "shape": [vec![0.0; 5], shape(1.0), vec![0.0; 5]]},
            {"period_s": 0.3, "damping_ratio": 0.03, "participation": [0.0, 100.0, 0.0],
             "shape": [vec![0.0; 5], shape(3.0), vec![0.0; 5]]},
        ],
        "total_mass_kg": 740_000.0,
    });
    let r = c
        .post(s.url("/v1/bridge-models?name=viaduct"))
        .json(&model)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let created: Value = r.json().unwrap();
    let id = created["bridge_model"]["id"].as_str().unwrap().to_owned();
    assert_eq!(created["bridge_model"]["modes"], 2);
    let share = created["bridge_model"]["effective_mass_share"][1]
        .as_f64()
        .unwrap();
    assert!((share - (600.0f64.powi(2) + 100.0f64.powi(2)) / 740_000.0).abs() < 1e-9);
    assert!(
        created["warnings"].as_array().unwrap().iter().any(|w| w
            .as_str()
            .unwrap()
            .contains("50.0 % of the effective mass in Y")),
        "{created}"
    );
    let got = get_json(&c, &s, format!("/v1/bridge-models/{id}"));
    assert_eq!(got["modes"][1]["period_s"], 0.3);

    let response = model_response(&c, &s, &id, &json!({"ground_motion": gm}));
    let br = response["bridge_response"]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    assert_eq!(response["bridge_response"]["nodes"], 5);
    assert_eq!(
        response["bridge_response"]["bridge_id"],
        created["bridge_model"]["bridge_id"]
    );
    let notes = response["notes"].to_string();
    assert!(
        notes.contains("modal superposition of 2 of 2 modes"),
        "{notes}"
    );
    assert_eq!(notes.matches("modal superposition").count(), 1, "{notes}");
    let (code, job) = submit(
        &c,
        &s,
        &json!({"field": {"ground_motion": gm, "bridge_response": br},
                "vehicles": [{"vehicle": "car", "speed_m_s": 20.0}]}),
    );
    assert_eq!(code, 202, "{job}");
    let done = wait_for(
        &c,
        &s,
        job["id"].as_str().unwrap(),
        "succeeded",
        Duration::from_secs(60),
    );
    assert_eq!(done["runs_done"], 1);

    // A synthetic record made by the service, shaking the same model: no file at all.
    let r = c
        .post(s.url("/v1/ground-motions/synthetic"))
        .json(&json!({"name": "firm ground", "spec": {
            "filter": {"kind": "kanai_tajimi", "f_g_hz": 2.5, "zeta_g": 0.6},
            "pga_m_s2": [2.0, 3.0, 1.5], "duration_s": 12, "seed": 42}}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let synthetic: Value = r.json().unwrap();
    let pga = synthetic["measures"]["pga_m_s2"].as_f64().unwrap();
    assert!((pga - 3.0).abs() < 0.35, "{synthetic}"); // the vector PGA of X and Y
    let sgm = synthetic["ground_motion"]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let sbr = model_response(&c, &s, &id, &json!({"ground_motion": sgm}))["bridge_response"]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let (code, job) = submit(
        &c,
        &s,
        &json!({"field": {"ground_motion": sgm, "bridge_response": sbr},
                "vehicles": [{"vehicle": "bus", "speed_m_s": 15.0}]}),
    );
    assert_eq!(code, 202, "{job}");
    wait_for(
        &c,
        &s,
        job["id"].as_str().unwrap(),
        "succeeded",
        Duration::from_secs(60),
    );
    let r = c
        .post(s.url("/v1/ground-motions/synthetic"))
        .json(
            &json!({"spec": {"filter": {"kind": "kanai_tajimi", "f_g_hz": -1, "zeta_g": 0.6},
                               "pga_m_s2": [2.0, 3.0, 1.5]}}),
        )
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    assert!(r.text().unwrap().contains("spec.filter.f_g_hz"));
    // Few nodes but many modes, long and fine: the modal working memory (1e6 steps x 60
    // modes) is refused at submission, though the response itself (1.5e7 values) is not.
    let mut many = model.clone();
    many["modes"] = (0..60)
        .map(|k| {
            json!({"period_s": 0.8 / (k + 1) as f64, "damping_ratio": 0.02,
                        "participation": [0.0, 10.0, 0.0],
                        "shape": [vec![0.0; 5], shape(1.0), vec![0.0; 5]]})
        })
        .collect();
    let r = c
        .post(s.url("/v1/bridge-models?name=many-modes"))
        .json(&many)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let many_id = r.json::<Value>().unwrap()["bridge_model"]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let r = c
        .post(s.url(&format!("/v1/bridge-models/{many_id}/responses")))
        .json(&json!({"ground_motion": gm, "duration_s": 100.0, "dt_s": 1e-4}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let text = r.text().unwrap();
    assert!(
        text.contains("modes: duration_s / dt_s x 60 modes is more than 50000000 modal values"),
        "{text}"
    );

    // The CSV layout, as multipart parts.
    let modes = "mode,period_s,damping_ratio,gamma_x,gamma_y,gamma_z\n1,0.8,0.02,0,600,0\n";
    let shapes: String = std::iter::once("mode,node_id,phi_x,phi_y,phi_z\n".to_owned())
        .chain(
            shape(1.0)
                .iter()
                .enumerate()
                .map(|(j, v)| format!("1,{},0,{v},0\n", j + 1)),
        )
        .collect();
    let nodes = "node,chainage_m\n1,0\n2,25\n3,50\n4,75\n5,100\n";
    let part = |text: &str, name: &str| {
        reqwest::blocking::multipart::Part::text(text.to_owned()).file_name(name.to_owned())
    };
    let form = reqwest::blocking::multipart::Form::new()
        .part("modes", part(modes, "modes.csv"))
        .part("shapes", part(&shapes, "shapes.csv"))
        .part("nodes", part(nodes, "nodes.csv"));
    let r = c
        .post(s.url("/v1/bridge-models"))
        .multipart(form)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let csv: Value = r.json().unwrap();
    assert_eq!(csv["bridge_model"]["modes"], 1);
    assert!(csv["warnings"][0]
        .as_str()
        .unwrap()
        .contains("total mass is unknown"));

    // OpenSees' own report (`modalProperties -file`) for the same mode, with the damping it
    // does not hold given as Rayleigh coefficients; its free mass gives the share.
    let rule = "# ------------- ------------- ------------- ------------- ------------- ------------- -------------";
    let report = format!(
        "# MODAL ANALYSIS REPORT\n\n* 1. DOMAIN SIZE:\n# size\n3\n\n\
         * 2. EIGENVALUE ANALYSIS:\n#          MODE        LAMBDA         OMEGA     FREQUENCY        PERIOD\n{}\n\
         1 61.685 7.85398 1.25 0.8\n\n\
         * 4. TOTAL FREE MASS OF THE STRUCTURE:\n# free\n#            MX            MY            MZ           RMX           RMY           RMZ\n{rule}\n\
         740000 740000 740000 0 0 0\n\n\
         * 6. MODAL PARTICIPATION FACTORS:\n# mpf\n#          MODE            MX            MY            MZ           RMX           RMY           RMZ\n{rule}\n\
         1 0 600 0 0 0 0\n\n\
         * 7. MODAL PARTICIPATION MASSES:\n# mpm\n#          MODE            MX            MY            MZ           RMX           RMY           RMZ\n{rule}\n\
         1 0 360000 0 0 0 0\n",
        &rule[..71]
    );
    let report_form = || {
        reqwest::blocking::multipart::Form::new()
            .part("modes", part(&report, "ModalReport.txt"))
            .part("shapes", part(&shapes, "shapes.csv"))
            .part("nodes", part(nodes, "nodes.csv"))
    };
    let r = c
        .post(s.url("/v1/bridge-models?rayleigh=0.1,0.002"))
        .multipart(report_form())
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let from_report: Value = r.json().unwrap();
    let share = from_report["bridge_model"]["effective_mass_share"][1]
        .as_f64()
        .unwrap();
    assert!(
        (share - 360_000.0 / 740_000.0).abs() < 1e-12,
        "{from_report}"
    );
    let r = c
        .post(s.url("/v1/bridge-models"))
        .multipart(report_form())
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    assert!(r.text().unwrap().contains("holds no damping"));

    // Bad input, named.
    let form = reqwest::blocking::multipart::Form::new()
        .part("modes", part(&modes.replace("0.02", "-0.02"), "modes.csv"))
        .part("shapes", part(&shapes, "shapes.csv"))
        .part("nodes", part(nodes, "nodes.csv"));
    let r = c
        .post(s.url("/v1/bridge-models"))
        .multipart(form)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let problem: Value = r.json().unwrap();
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("modes.csv: mode 1: damping_ratio"),
        "{problem}"
    );
    let r = c
        .post(s.url(&format!("/v1/bridge-models/{id}/responses")))
        .json(&json!({"ground_motion": "nope"}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    assert!(r
        .text()
        .unwrap()
        .contains("ground_motion: no ground motion nope"));
    let r = c
        .post(s.url(&format!("/v1/bridge-models/{id}/responses")))
        .json(&json!({"ground_motion": gm, "dt_s": -1}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let r = c
        .post(s.url(&format!("/v1/bridge-models/{id}/responses")))
        .json(&json!({"ground_motion": gm, "modes": 3}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    assert!(r.text().unwrap().contains("modes: 3: give 1 to 2"));
    let r = c
        .post(s.url("/v1/bridge-models/nope/responses"))
        .json(&json!({"ground_motion": gm}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
}

fn the_papers_fig6_study_runs_in_one_call_and_adds_up(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let r = c
        .post(s.url("/v1/studies"))
        .json(&json!({"fields": ["example"], "paper": "fig6"}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let job: Value = r.json().unwrap();
    assert_eq!(job["runs_total"], 3 * (16 + 91));
    assert_eq!(job["kind"], "study");
    let id = job["id"].as_str().unwrap().to_owned();
    // Partial results are readable while it runs; at the end every run is there once.
    let start = Instant::now();
    let mut saw_partial = false;
    loop {
        let job = get_json(&c, &s, &location);
        let done = job["runs_done"].as_i64().unwrap();
        if job["state"] == "succeeded" {
            break;
        }
        if done > 0 && done < 321 {
            let page = get_json(&c, &s, format!("/v1/studies/{id}/runs?limit=5000"));
            assert!(page["runs"].as_array().unwrap().len() as i64 >= done);
            saw_partial = true;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{job}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = saw_partial; // depends on timing; the page above is checked when seen
    let mut runs = Vec::new();
    let mut after = -1;
    loop {
        let page = get_json(
            &c,
            &s,
            format!("/v1/studies/{id}/runs?after={after}&limit=100"),
        );
        runs.extend(page["runs"].as_array().unwrap().iter().cloned());
        match page["next_after"].as_i64() {
            Some(a) => after = a,
            None => break,
        }
    }
    assert_eq!(runs.len(), 321);
    assert!(runs.iter().enumerate().all(|(i, r)| r["run"] == i as i64));
    // Spot checks against the library: the bus at 14 m/s from the entry, and the truck
    // from node 23 at 20 m/s.
    let field = example_field();
    for (vehicle, origin, speed) in [
        (Preset::Bus, Origin::ChainageM(0.0), 14.0),
        (Preset::Truck, Origin::DeckNode(23), 20.0),
    ] {
        // A study's runs end with their window (`measures` `window`, the default).
        let scenario = Scenario {
            measures: quakedrive::sim::Measures::Window,
            ..Scenario::new(VehicleParams::preset(vehicle), origin, speed)
        };
        let direct = simulate(&field, &scenario, &SolverOptions::default(), None)
            .unwrap()
            .summary;
        let chainage = match origin {
            Origin::DeckNode(n) => quakedrive::example::example_chainages_m()[n - 1],
            Origin::ChainageM(x) => x,
        };
        let run = runs
            .iter()
            .find(|r| {
                r["vehicle"] == vehicle.name()
                    && r["speed_m_s"] == speed
                    && r["origin_chainage_m"] == chainage
            })
            .unwrap();
        common::assert_json_close(&run["summary"], &serde_json::to_value(&direct).unwrap());
    }
    // Fig. 6: per vehicle one curve against speed (16 points) and one against the origin
    // (the entry is both node 1 and the speed sweep's start: 91 points).
    let speed = get_json(&c, &s, format!("/v1/studies/{id}/curves?axis=speed"));
    let curves = speed["curves"].as_array().unwrap();
    assert_eq!(curves.len(), 3, "{}", curves.len());
    assert!(curves
        .iter()
        .all(|c| c["points"].as_array().unwrap().len() == 16));
    let origin = get_json(&c, &s, format!("/v1/studies/{id}/curves?axis=origin"));
    let curves = origin["curves"].as_array().unwrap();
    assert_eq!(curves.len(), 3);
    assert!(curves
        .iter()
        .all(|c| c["points"].as_array().unwrap().len() == 91));
    let point = &curves[0]["points"][5];
    assert!(
        (point["margin_m"].as_f64().unwrap()
            - (point["lane_limit_m"].as_f64().unwrap()
                - point["max_lateral_displacement_m"].as_f64().unwrap()))
        .abs()
            < 1e-12
    );
    let r = c
        .get(s.url(&format!("/v1/studies/{id}/curves?axis=time")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let ranking = get_json(&c, &s, format!("/v1/studies/{id}/ranking"));
    let ranked = ranking["ranking"].as_array().unwrap();
    let off_deck = ranking["off_deck"].as_array().unwrap();
    assert_eq!(ranked.len() + off_deck.len(), 321);
    for list in [ranked, off_deck] {
        assert!(list
            .windows(2)
            .all(|w| w[0]["margin_m"].as_f64() <= w[1]["margin_m"].as_f64()));
    }
    // The origin sweep starts a run at every node at 20 m/s: the last nodes' vehicles
    // have left the deck before the window (PGA time onwards), and rank apart.
    assert!(!off_deck.is_empty(), "{ranking}");
    assert!(ranked.iter().all(|r| r["on_deck_in_window"] == true));
    assert!(off_deck.iter().all(|r| r["on_deck_in_window"] == false));
    // The plots are SVG with one line per vehicle, a legend naming each, labelled axes.
    for (plot, title) in [
        ("speed.svg", "against speed"),
        ("origin.svg", "against origin"),
        ("risk-map.svg", "Margin to the lane limit"),
    ] {
        let r = c
            .get(s.url(&format!("/v1/studies/{id}/plots/{plot}")))
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 200, "{plot}");
        assert_eq!(r.headers()["content-type"], "image/svg+xml");
        let svg = r.text().unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{plot}: {e}"));
        let texts: Vec<String> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .map(|t| t.trim().to_owned())
            .collect();
        assert!(
            texts
                .iter()
                .any(|t| t.contains(title) && t.contains("bundled example")),
            "{plot}: {texts:?}"
        );
        // One field: the title names it, the legend the vehicles.
        for vehicle in ["car", "bus", "truck"] {
            assert!(texts.iter().any(|t| t == vehicle), "{plot}: {texts:?}");
        }
        assert!(
            texts.iter().any(|t| t.contains("[m]")),
            "{plot}: axis units"
        );
        // Three data lines of 16 (speed) or 91 (origin) points.
        let points = if plot == "speed.svg" { 16 } else { 91 };
        let lines = doc
            .descendants()
            .filter(|n| {
                n.has_tag_name("path")
                    && n.attribute("class") == Some("line")
                    && n.attribute("d")
                        .is_some_and(|d| d.matches(['M', 'L']).count() == points)
            })
            .count();
        assert_eq!(lines, 3, "{plot}");
    }
    let r = c
        .get(s.url(&format!("/v1/studies/{id}/plots/pga.svg")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404, "no PGA curves in this study");
    // NDJSON: one run per line.
    let text = c
        .get(s.url(&format!("/v1/studies/{id}/runs?limit=10")))
        .header("accept", "application/x-ndjson")
        .send()
        .unwrap()
        .text()
        .unwrap();
    assert_eq!(text.lines().count(), 10);
    assert!(text
        .lines()
        .all(|l| serde_json::from_str::<Value>(l).is_ok()));
    // A simulation id is not a study.
    let (_, sim) = submit(
        &c,
        &s,
        &json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 1.0}]}),
    );
    let r = c
        .get(s.url(&format!("/v1/studies/{}", sim["id"].as_str().unwrap())))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
}

fn studies_scale_to_target_pgas_fit_fragility_and_cancel(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let body = json!({"sweeps": [{"vehicles": ["bus"], "speeds_m_s": [0.0, 20.0], "origins": {"nodes": [10, 30, 46, 60, 80]},
                                  "pga": {"targets_m_s2": {"from": 1.0, "to": 13.0, "step": 2.0}}}],
                      "duration_s": 15.0, "lane_width_m": 3.0,
                      "history": {"runs": [3], "decimation": 4, "channels": ["felt_accel_y_m_s2", "lat_disp_rel_m"]}});
    let r = c.post(s.url("/v1/studies")).json(&body).send().unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let job: Value = r.json().unwrap();
    let id = job["id"].as_str().unwrap().to_owned();
    let start = Instant::now();
    while get_json(&c, &s, format!("/v1/studies/{id}"))["state"] != "succeeded" {
        assert!(start.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(50));
    }
    let fragility = get_json(&c, &s, format!("/v1/studies/{id}/fragility"));
    let f = &fragility["fragility"][0];
    assert_eq!(f["vehicle"], "bus");
    assert_eq!(f["runs"], 70);
    assert_eq!(f["fit"]["status"], "fitted", "{f}");
    let median = f["fit"]["median_pga_m_s2"].as_f64().unwrap();
    assert!(median > 1.0 && median < 13.0, "{f}");
    // The run that kept its time histories: its channels, and the felt excitation as a
    // plot titled with vehicle, speed, origin, PGA and earthquake.
    let h = get_json(&c, &s, format!("/v1/studies/{id}/runs/3/history"));
    assert_eq!(h.as_object().unwrap().len(), 3, "t_s and two channels");
    // The path under /v1/simulations that studies used answers 308 to the new one, for
    // one release, query kept.
    let r = reqwest::blocking::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap()
        .get(s.url(&format!("/v1/simulations/{id}/runs/3/history?decimation=2")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 308);
    assert_eq!(
        r.headers()["location"],
        format!("/v1/studies/{id}/runs/3/history?decimation=2").as_str()
    );
    let summary = &get_json(&c, &s, format!("/v1/studies/{id}/runs?after=2&limit=1"))["runs"][0];
    assert_eq!(summary["run"], 3);
    let peak = h["lat_disp_rel_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    assert!(
        peak <= summary["summary"]["max_lateral_displacement"]["value"]
            .as_f64()
            .unwrap()
            + 1e-12
    );
    let svg = c
        .get(s.url(&format!("/v1/studies/{id}/runs/3/history")))
        .header("accept", "image/svg+xml")
        .send()
        .unwrap()
        .text()
        .unwrap();
    assert!(
        svg.contains("bus at 0 m/s from") && svg.contains("bundled example"),
        "{}",
        &svg[..svg.len().min(800)]
    );
    let r = c
        .get(s.url(&format!("/v1/studies/{id}/runs/4/history")))
        .send()
        .unwrap();
    assert_eq!(
        r.status().as_u16(),
        404,
        "only the runs asked for keep histories"
    );
    let pga = get_json(&c, &s, format!("/v1/studies/{id}/curves?axis=pga"));
    assert_eq!(pga["curves"].as_array().unwrap().len(), 10);
    assert!((pga["curves"][0]["points"][6]["x"].as_f64().unwrap() - 13.0).abs() < 1e-9);

    // Bad studies name the problem.
    for (bad, says) in [
        (
            json!({"sweeps": [{"vehicles": ["plane"]}]}),
            "sweeps[0].vehicles[0]",
        ),
        (
            json!({"fields": [{"ground_motion": "nope"}], "paper": "fig6"}),
            "fields[0].ground_motion",
        ),
        (json!({"paper": "fig7"}), "fig7"),
        (json!({"fields": []}), "fields"),
        (
            json!({"paper": "fig6", "sweep": []}),
            "unknown field `sweep`",
        ),
    ] {
        let r = c.post(s.url("/v1/studies")).json(&bad).send().unwrap();
        assert_eq!(r.status().as_u16(), 400, "{bad}");
        let problem: Value = r.json().unwrap();
        assert!(
            problem["detail"].as_str().unwrap().contains(says),
            "{bad}: {problem}"
        );
    }

    // A long study stops within a second of the cancel; its finished runs stay readable.
    // (1 202 whole runs: about a second of the batch solver on two cores.)
    let long = json!({"measures": "whole_run", "sweeps": [{"vehicles": ["bus", "truck"], "speeds_m_s": {"from": 0.0, "to": 30.0, "step": 0.05}}]});
    let job: Value = c
        .post(s.url("/v1/studies"))
        .json(&long)
        .send()
        .unwrap()
        .json()
        .unwrap();
    let id = job["id"].as_str().unwrap().to_owned();
    let start = Instant::now();
    while get_json(&c, &s, format!("/v1/studies/{id}"))["runs_done"]
        .as_i64()
        .unwrap()
        < 10
    {
        assert!(start.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(20));
    }
    let asked = Instant::now();
    let r = c
        .post(s.url(&format!("/v1/studies/{id}/cancel")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let stopped = wait_for(&c, &s, &id, "cancelled", Duration::from_secs(5));
    assert!(
        asked.elapsed() < Duration::from_millis(1500),
        "cancel took {:?}",
        asked.elapsed()
    );
    let done = stopped["runs_done"].as_i64().unwrap();
    assert!((10..1202).contains(&done), "{stopped}");
    let page = get_json(&c, &s, format!("/v1/studies/{id}/runs?limit=5000"));
    assert_eq!(page["runs"].as_array().unwrap().len() as i64, done);
}

/// The embedded default: a fresh database gets, on first start, the viaduct the service
/// builds itself, its synthetic record and its deck response; a job on the field
/// `"viaduct"` gives the risk summary the library computes on the same default; a
/// restart stores nothing twice; any tenant runs on it by name. A viaduct spec posted as
/// a bridge model is built, reported and shaken by a stored record; bad specs are named.
fn the_embedded_default_viaduct_runs_out_of_the_box(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &[]);
    let c = client();
    let gm = get_json(&c, &s, "/v1/ground-motions/example-viaduct-record");
    let pga = gm["measures"]["pga_m_s2"].as_f64().unwrap();
    assert!((pga - 3.0).abs() < 1e-9, "{gm}");
    let bridge = get_json(&c, &s, "/v1/bridges/example-viaduct");
    assert_eq!(bridge["bridge"]["nodes"], 91);
    assert!((bridge["bridge"]["length_m"].as_f64().unwrap() - 1330.0).abs() < 1e-9);
    let model = get_json(&c, &s, "/v1/bridge-models/example-viaduct-modes");
    let shares = model["bridge_model"]["effective_mass_share"]
        .as_array()
        .unwrap();
    assert!(shares.iter().all(|v| v.as_f64().unwrap() > 0.9), "{model}");
    let response = get_json(&c, &s, "/v1/bridge-responses/example-viaduct-response");
    assert_eq!(response["bridge_response"]["bridge_id"], "example-viaduct");

    let body = json!({"field": "viaduct", "vehicles": [{"vehicle": "car", "speed_m_s": 20.0}]});
    let (code, job) = submit(&c, &s, &body);
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap().to_owned();
    wait_for(&c, &s, &id, "succeeded", Duration::from_secs(30));
    let result = get_json(&c, &s, format!("/v1/simulations/{id}/result"));
    let served = result["runs"][0]["summary"]["max_lateral_displacement_window"]["value"]
        .as_f64()
        .unwrap();
    let field = quakedrive::example::viaduct::viaduct_field().unwrap();
    let scenario = Scenario::new(
        VehicleParams::preset(Preset::Car),
        Origin::ChainageM(0.0),
        20.0,
    );
    let direct = simulate(&field, &scenario, &SolverOptions::default(), None).unwrap();
    // Stored and read back losslessly: the same number as the library's.
    assert_eq!(
        served, direct.summary.max_lateral_displacement_window.value,
        "{result}"
    );

    // A simulation is not a deck-response job.
    let r = c
        .get(s.url(&format!("/v1/response-jobs/{id}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);

    // Restarted on the same database: nothing stored twice.
    s.kill();
    let s = Server::start(&db, &[]);
    let list = get_json(&c, &s, "/v1/ground-motions");
    assert_eq!(list["items"].as_array().unwrap().len(), 1, "{list}");
    assert_eq!(
        get_json(&c, &s, "/v1/bridges")["items"]
            .as_array()
            .unwrap()
            .len(),
        1
    );

    // A viaduct of three spans on columns, built by the service; its response to the
    // default's record; a simulation on it.
    let column = json!({"type": "column", "height_m": 20.0, "e_pa": 3.0e10, "g_pa": 1.25e10,
        "a_m2": 9.0, "i_x_m4": 6.75, "i_y_m4": 6.75, "j_m4": 11.4, "mass_kg_m": 22500.0});
    let spec = json!({"viaduct": {
        "spans_m": [40.0, 60.0, 40.0],
        "section": {"e_pa": 3.3e10, "g_pa": 1.4e10, "a_m2": 7.5, "i_y_m4": 6.0, "i_z_m4": 60.0, "j_m4": 12.0},
        "mass_kg_m": 20000.0,
        "node_spacing_m": 5.0,
        "supports": [{"type": "roller"}, column, column, {"type": "roller"}]}});
    let r = c
        .post(s.url("/v1/bridge-models?name=three%20spans"))
        .json(&spec)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let created: Value = r.json().unwrap();
    assert_eq!(created["viaduct"]["nodes"], 29);
    assert_eq!(created["bridge_model"]["nodes"], 29);
    assert!(
        created["viaduct"]["modes"].as_u64().unwrap() > 20,
        "{created}"
    );
    let model_id = created["bridge_model"]["id"].as_str().unwrap().to_owned();
    let br = model_response(
        &c,
        &s,
        &model_id,
        &json!({"ground_motion": "example-viaduct-record"}),
    )["bridge_response"]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let body = json!({"field": {"ground_motion": "example-viaduct-record", "bridge_response": br},
                      "vehicles": [{"vehicle": "truck", "speed_m_s": 15.0}]});
    let (code, job) = submit(&c, &s, &body);
    assert_eq!(code, 202, "{job}");
    wait_for(
        &c,
        &s,
        job["id"].as_str().unwrap(),
        "succeeded",
        Duration::from_secs(30),
    );

    // Bad specs: the field, or the line and column, is named.
    let refused = |wrong: &Value| {
        let r = c
            .post(s.url("/v1/bridge-models"))
            .json(wrong)
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 400);
        r.text().unwrap()
    };
    let mut wrong = spec.clone();
    wrong["viaduct"]["supports"].as_array_mut().unwrap().pop();
    let text = refused(&wrong);
    assert!(
        text.contains("viaduct.supports: 3 supports for 3 spans"),
        "{text}"
    );
    let mut wrong = spec.clone();
    wrong["viaduct"]["supports"] =
        json!([{"type": "roller"}, {"type": "roller"}, {"type": "roller"}, {"type": "roller"}]);
    let text = refused(&wrong);
    assert!(text.contains("rigid body (X"), "{text}");
    // A span of a billion kilometres is refused by its range; spans in range at a fine
    // spacing are refused at once by counting, not meshed (memory) or solved.
    let mut wrong = spec.clone();
    wrong["viaduct"]["spans_m"][1] = json!(1e12);
    let text = refused(&wrong);
    assert!(
        text.contains("spans_m[1]: 1e12: give a value in [1, 2000] m"),
        "{text}"
    );
    let mut wrong = spec.clone();
    wrong["viaduct"]["spans_m"] = json!([2000.0, 2000.0, 2000.0]);
    let text = refused(&wrong);
    assert!(text.contains("deck nodes at 5 m: at most 600"), "{text}");
    let r = c
        .post(s.url("/v1/bridge-models"))
        .header("content-type", "application/json")
        .body(r#"{"viaduct": {"spans_m": [40], "sektion": {}}}"#)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let text = r.text().unwrap();
    assert!(
        text.contains("line 1: column") && text.contains("sektion"),
        "{text}"
    );
}

/// A deck-response job whose server is killed while it computes runs again after the
/// restart and stores its response once, under the job's id.
fn a_deck_response_job_survives_a_crash(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let args = ["--workers", "1", "--lease-s", "2"];
    let s = Server::start(&db, &args);
    let c = client();
    // The embedded viaduct's 308 modes for 120 s at 2 ms: 1.6e7 values, a few seconds.
    let body =
        json!({"ground_motion": "example-viaduct-record", "duration_s": 120.0, "dt_s": 0.002});
    let r = c
        .post(s.url("/v1/bridge-models/example-viaduct-modes/responses"))
        .json(&body)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202, "{}", r.text().unwrap());
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    wait_for(&c, &s, &id, "running", Duration::from_secs(20));
    let pid = s.child.id();
    s.kill();
    // Read after the kill: a computation that had just been stored is not run again.
    let interrupted = db.running_shards_after_kill(pid, &id) > 0;
    let s = Server::start(&db, &args);
    let start = Instant::now();
    let answer = loop {
        let answer = get_json(&c, &s, format!("/v1/response-jobs/{id}"));
        if answer["state"] == "succeeded" {
            break answer;
        }
        assert!(
            answer["state"] != "failed" && start.elapsed() < Duration::from_secs(120),
            "{answer}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    if interrupted {
        assert!(answer["attempts"].as_i64().unwrap() >= 2, "{answer}");
    } else {
        eprintln!("the computation had ended when the kill landed: nothing ran again");
    }
    let response = get_json(&c, &s, answer["links"]["bridge_response"].as_str().unwrap());
    assert_eq!(response["bridge_response"]["id"], id.as_str());
    assert_eq!(response["bridge_response"]["steps"], 60_001);
    assert_eq!(response["bridge_response"]["nodes"], 91);
}

fn a_deck_response_job_can_be_cancelled_queued_or_running(backend: Backend) {
    let Some(db) = Db::new(backend) else { return };
    let s = Server::start(&db, &["--workers", "1"]);
    let c = client();
    // A few seconds of computation (as in the crash test), so the second waits for it.
    let body =
        json!({"ground_motion": "example-viaduct-record", "duration_s": 120.0, "dt_s": 0.002});
    let submit_response = || {
        let r = c
            .post(s.url("/v1/bridge-models/example-viaduct-modes/responses"))
            .json(&body)
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 202);
        r.json::<Value>().unwrap()
    };
    let running = submit_response();
    let queued = submit_response();
    let (running, queued) = (
        running["id"].as_str().unwrap().to_owned(),
        queued["id"].as_str().unwrap().to_owned(),
    );
    wait_for(&c, &s, &running, "running", Duration::from_secs(20));
    let cancel = |id: &str| {
        c.post(s.url(&format!("/v1/response-jobs/{id}/cancel")))
            .send()
            .unwrap()
    };
    // The queued one ends at once and never runs.
    let r = cancel(&queued);
    assert_eq!(r.status().as_u16(), 202);
    let answer: Value = r.json().unwrap();
    assert_eq!(answer["state"], "cancelled", "{answer}");
    assert_eq!(
        answer["links"]["cancel"],
        format!("/v1/response-jobs/{queued}/cancel")
    );
    // The running one ends when its computation does, and stores nothing.
    assert_eq!(cancel(&running).status().as_u16(), 202);
    let ended = wait_for(&c, &s, &running, "cancelled", Duration::from_secs(30));
    assert_eq!(ended["attempts"], 1, "{ended}");
    // Other kinds' ids and unknown ones are not deck-response jobs.
    let (code, simulation) = submit(&c, &s, &long_job(1));
    assert_eq!(code, 202);
    let simulation = simulation["id"].as_str().unwrap().to_owned();
    for id in [simulation.as_str(), "no-such-job"] {
        let r = cancel(id);
        assert_eq!(r.status().as_u16(), 404, "{id}");
        assert!(r.text().unwrap().contains("no deck-response job"));
    }
    // A job that has ended cannot be cancelled.
    let done = model_response(
        &c,
        &s,
        "example-viaduct-modes",
        &json!({"ground_motion": "example-viaduct-record", "duration_s": 1.0}),
    );
    let r = cancel(done["job"]["id"].as_str().unwrap());
    assert_eq!(r.status().as_u16(), 409);
    // The one worker ran that job after the cancelled computation had ended: what the
    // cancelled job left is final now.
    let job = get_json(&c, &s, format!("/v1/response-jobs/{queued}"));
    assert_eq!(job["attempts"], 0, "{job}");
    for id in [&running, &queued] {
        let r = c
            .get(s.url(&format!("/v1/bridge-responses/{id}")))
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 404, "no response stored for {id}");
        let job = get_json(&c, &s, format!("/v1/response-jobs/{id}"));
        assert_eq!(job["state"], "cancelled", "{job}");
    }
}

on_both_backends!(
    api_keys_are_managed_as_users_expect,
    every_error_is_a_problem_document,
    collections_page_filter_and_delete_alike,
    a_simulation_goes_from_submission_to_result,
    bridge_models_give_deck_responses_without_an_fe_program,
    a_sharded_study_survives_a_crash_with_every_run_once,
    bad_requests_get_problem_documents,
    retries_with_an_idempotency_key_create_one_job_and_cancel_stops_one,
    a_full_queue_answers_503_with_retry_after,
    jobs_survive_a_crash_of_the_server,
    uploaded_inputs_run_like_the_same_files_on_the_command_line,
    a_deck_response_shorter_than_its_record_is_refused_unless_accepted,
    bad_uploads_name_the_problem,
    api_keys_separate_tenants,
    the_event_stream_follows_a_job_to_its_end_and_metrics_count_it,
    json_requests_stay_small,
    time_histories_come_back_as_json_columns_csv_or_svg,
    browsers_may_call_from_configured_origins_and_requests_carry_ids,
    sigterm_lets_running_jobs_finish_within_the_grace_period,
    sigterm_requeues_jobs_still_running_after_the_grace_period,
    sigterm_right_after_the_address_is_announced_is_graceful,
    bursts_beyond_the_concurrency_limits_get_503,
    bridges_hold_node_tables_that_deck_responses_reuse,
    custom_vehicles_are_stored_and_run_like_their_parameters,
    the_readme_tour_works_with_a_key_an_at2_record_and_opensees_output,
    the_papers_fig6_study_runs_in_one_call_and_adds_up,
    studies_scale_to_target_pgas_fit_fragility_and_cancel,
    the_embedded_default_viaduct_runs_out_of_the_box,
    a_deck_response_job_survives_a_crash,
    a_deck_response_job_can_be_cancelled_queued_or_running,
);

/// Slow clients cannot hold the server: a connection that trickles its request headers
/// is closed once the header timeout is over, while other clients are served at once;
/// at most `--max-connections` are open, the others waiting to be accepted (not
/// failing, and not taking the file descriptors the server needs); and a body announced
/// over the limit is refused before it is sent.
#[test]
fn slow_and_huge_clients_are_cut_off_and_connections_are_bounded() {
    use std::io::{Read, Write};
    let Some(db) = Db::new(Backend::Sqlite) else {
        return;
    };
    // One address here (loopback): the per-address limit as high as the total one, which
    // `one_address_cannot_take_every_connection` tests.
    let s = Server::start(
        &db,
        &[
            "--header-timeout-s",
            "2",
            "--max-connections",
            "12",
            "--max-connections-per-ip",
            "12",
        ],
    );
    let address = s.base.trim_start_matches("http://").to_owned();
    let trickle = |n: usize| -> Vec<std::net::TcpStream> {
        (0..n)
            .map(|_| {
                let mut c = std::net::TcpStream::connect(&address).unwrap();
                c.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
                    .unwrap();
                c
            })
            .collect()
    };
    let healthz_within = |limit: Duration| {
        let start = Instant::now();
        let r = reqwest::blocking::Client::builder()
            .timeout(Duration::from_secs(20))
            .build()
            .unwrap()
            .get(s.url("/healthz"))
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 200);
        let took = start.elapsed();
        assert!(took < limit, "/healthz took {took:?}");
        took
    };
    // Eight slow clients, below the connection limit: others are served at once.
    let mut slow = trickle(8);
    let start = Instant::now();
    while start.elapsed() < Duration::from_millis(1500) {
        for c in &mut slow {
            let _ = c.write_all(b"X");
        }
        healthz_within(Duration::from_secs(1));
        std::thread::sleep(Duration::from_millis(200));
    }
    // Past the header timeout the server has closed them: a read sees the end (or the
    // 408 hyper writes first, then the end).
    std::thread::sleep(Duration::from_millis(1500));
    for c in &mut slow {
        c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut rest = Vec::new();
        let read = c.read_to_end(&mut rest);
        assert!(
            read.is_ok()
                || read
                    .as_ref()
                    .is_err_and(|e| e.kind() == std::io::ErrorKind::ConnectionReset),
            "a slow connection was not closed: {read:?}"
        );
    }
    drop(slow);
    // Twelve slow clients take every connection: the next client waits to be accepted
    // until the header timeout frees them, and is then served.
    let held = trickle(12);
    std::thread::sleep(Duration::from_millis(300));
    let took = healthz_within(Duration::from_secs(6));
    assert!(
        took > Duration::from_millis(500),
        "served while every connection was held: {took:?}"
    );
    drop(held);
    healthz_within(Duration::from_secs(1));

    // A body announced far over the upload limit is refused at once, not after it was
    // sent (or after the request timeout, for a client that never sends it).
    let mut c = std::net::TcpStream::connect(&address).unwrap();
    c.write_all(
        b"POST /v1/ground-motions?units=gal HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\nContent-Length: 107374182400\r\n\r\n",
    )
    .unwrap();
    c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let start = Instant::now();
    let mut head = vec![0; 4096];
    let n = c.read(&mut head).unwrap();
    let head = String::from_utf8_lossy(&head[..n]).to_ascii_lowercase();
    assert!(
        head.starts_with("http/1.1 413") && head.contains("application/problem+json"),
        "{head}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
}

/// Uploads sent at a byte a second cannot hold the upload slots: after the first 5 s
/// an upload's body must arrive at `--min-upload-rate-kib-s` on average, or it ends in
/// a 408 problem document that names the rate, and the slot is free again.
#[test]
fn stalled_uploads_give_their_slots_back() {
    use std::io::{Read, Write};
    let Some(db) = Db::new(Backend::Sqlite) else {
        return;
    };
    let s = Server::start(
        &db,
        &["--max-uploads", "2", "--min-upload-rate-kib-s", "16"],
    );
    let address = s.base.trim_start_matches("http://").to_owned();
    let record: String = (0..400)
        .map(|k| format!("{:.2} {:.3}\n", k as f64 * 0.01, (k as f64 * 0.1).sin()))
        .collect();
    let upload = || {
        reqwest::blocking::Client::new()
            .post(s.url("/v1/ground-motions?units=gal"))
            .body(record.clone())
            .send()
            .unwrap()
    };
    let start = Instant::now();
    let mut stalled: Vec<std::net::TcpStream> = (0..2)
        .map(|_| {
            let mut c = std::net::TcpStream::connect(&address).unwrap();
            c.write_all(
                b"POST /v1/ground-motions?units=gal HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\nContent-Length: 100000\r\n\r\n0.00 1",
            )
            .unwrap();
            c
        })
        .collect();
    std::thread::sleep(Duration::from_millis(500));
    // Both slots are held while the stalled bodies trickle in.
    assert_eq!(upload().status().as_u16(), 503);
    for c in &mut stalled {
        c.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
    }
    // Trickle until the server answers, then read the answer to its end (no more
    // writes then: a write to a closed connection could reset it and lose the answer).
    let mut answers = vec![String::new(); stalled.len()];
    let mut ended = vec![false; stalled.len()];
    while ended.iter().any(|e| !e) {
        assert!(start.elapsed() < Duration::from_secs(10), "{answers:?}");
        for ((c, answer), ended) in stalled.iter_mut().zip(&mut answers).zip(&mut ended) {
            if *ended {
                continue;
            }
            if answer.is_empty() {
                let _ = c.write_all(b"0");
            }
            let mut buf = [0; 4096];
            match c.read(&mut buf) {
                Ok(0) => *ended = true,
                Ok(n) => {
                    answer.push_str(&String::from_utf8_lossy(&buf[..n]));
                    // The problem document is whole.
                    *ended = answer.trim_end().ends_with('}');
                }
                Err(e)
                    if e.kind() == std::io::ErrorKind::WouldBlock
                        || e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(_) => *ended = true,
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    // Cut off after the 5 s grace, with the reason.
    assert!(
        start.elapsed() >= Duration::from_secs(5),
        "{:?}",
        start.elapsed()
    );
    for answer in &answers {
        assert!(
            answer.starts_with("HTTP/1.1 408")
                && answer.contains("application/problem+json")
                && answer.contains("the upload arrived too slowly"),
            "{answer}"
        );
    }
    drop(stalled);
    assert_eq!(upload().status().as_u16(), 201);
}

/// Names and labels are counted in characters, not bytes, and hold no control
/// characters: each endpoint that takes one refuses U+0007 naming the field, and a
/// vehicle name of 100 two-byte characters is 100 characters.
#[test]
fn names_and_labels_refuse_control_characters_and_count_characters() {
    let Some(db) = Db::new(Backend::Sqlite) else {
        return;
    };
    let s = Server::start(&db, &[]);
    let c = client();
    let files = tempfile::tempdir().unwrap();
    write_inputs(files.path());
    let bell = "bad%07name";
    let record = std::fs::read(files.path().join("record.txt")).unwrap();
    let nodes = std::fs::read(files.path().join("nodes.csv")).unwrap();
    let refused = |r: reqwest::blocking::Response, what: &str| {
        assert_eq!(r.status().as_u16(), 400, "{what}");
        let p: Value = r.json().unwrap();
        let detail = p["detail"].as_str().unwrap().to_owned();
        assert!(
            detail.contains("control character U+00"),
            "{what}: {detail}"
        );
        detail
    };
    let d = refused(
        c.post(s.url(&format!("/v1/ground-motions?units=gal&name={bell}")))
            .body(record.clone())
            .send()
            .unwrap(),
        "ground motion",
    );
    assert!(d.starts_with("name: character 4"), "{d}");
    refused(
        c.post(s.url(&format!("/v1/bridges?name={bell}")))
            .body(nodes)
            .send()
            .unwrap(),
        "bridge",
    );
    refused(
        c.post(s.url("/v1/ground-motions/synthetic"))
            .json(&json!({"name": "bad\u{7}name", "spec": {"filter": {"kind": "kanai_tajimi", "f_g_hz": 2.5, "zeta_g": 0.6}, "pga_m_s2": [2.9, 2.9, 1.9], "seed": 1}}))
            .send()
            .unwrap(),
        "synthetic",
    );
    refused(
        c.post(s.url("/v1/vehicles"))
            .json(&json!({"name": "bad\u{7}name", "base": "car", "params": {}}))
            .send()
            .unwrap(),
        "vehicle",
    );
    let d = refused(
        c.post(s.url("/v1/simulations"))
            .json(&json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 10.0, "label": "lane\u{1b}[31m 1"}]}))
            .send()
            .unwrap(),
        "simulation label",
    );
    assert!(
        d.starts_with("vehicles[0]: label: character 5") && d.contains("U+001B"),
        "{d}"
    );
    // Characters, not bytes: 100 × 'é' (200 bytes) is a valid vehicle name, 101 is not.
    let name = "é".repeat(100);
    let r = c
        .post(s.url("/v1/vehicles"))
        .json(&json!({"name": name, "base": "car", "params": {}}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 201, "{}", r.text().unwrap());
    let r = c
        .post(s.url("/v1/vehicles"))
        .json(&json!({"name": "é".repeat(101), "base": "car", "params": {}}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 400);
    let p: Value = r.json().unwrap();
    assert!(p["detail"].as_str().unwrap().contains("it has 101"), "{p}");
}

/// One client address holds at most `--max-connections-per-ip` connections: its next is
/// answered 503 (a problem document with Retry-After) at once, while another address is
/// served as if nothing happened; once the first address's connections close, it is
/// served again.
#[test]
fn one_address_cannot_take_every_connection() {
    use std::io::{Read, Write};
    let Some(db) = Db::new(Backend::Sqlite) else {
        return;
    };
    let s = Server::start(
        &db,
        &[
            "--header-timeout-s",
            "20",
            "--max-connections",
            "12",
            "--max-connections-per-ip",
            "4",
        ],
    );
    let address = s.base.trim_start_matches("http://").to_owned();
    let held: Vec<std::net::TcpStream> = (0..4)
        .map(|_| {
            let mut c = std::net::TcpStream::connect(&address).unwrap();
            c.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
                .unwrap();
            c
        })
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    // The fifth from the same address: refused at once.
    let start = Instant::now();
    let mut c = std::net::TcpStream::connect(&address).unwrap();
    c.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .unwrap();
    c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut answer = String::new();
    let _ = c.read_to_string(&mut answer);
    let head = answer.to_ascii_lowercase();
    assert!(
        head.starts_with("http/1.1 503")
            && head.contains("application/problem+json")
            && head.contains("retry-after: 1")
            && answer.contains("--max-connections-per-ip"),
        "{answer}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    // Another address (Linux routes all of 127/8 to loopback) is served at once.
    let other = reqwest::blocking::Client::builder()
        .local_address(std::net::IpAddr::from([127, 0, 0, 2]))
        .timeout(Duration::from_secs(5))
        .build()
        .unwrap();
    let start = Instant::now();
    let r = other.get(s.url("/healthz")).send().unwrap();
    assert_eq!(r.status().as_u16(), 200);
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    // Its connections closed, the first address is served again.
    drop(held);
    std::thread::sleep(Duration::from_millis(300));
    let r = client().get(s.url("/healthz")).send().unwrap();
    assert_eq!(r.status().as_u16(), 200);
}
