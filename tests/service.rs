//! The HTTP service as clients meet it: the real binary on a random loopback port with a
//! fresh SQLite database, driven over HTTP; a crash test kills it with SIGKILL mid-job.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use quakedrive::example::example_field;
use quakedrive::sim::{simulate, Origin, Preset, Scenario, SolverOptions, VehicleParams};
use reqwest::blocking::Client;
use serde_json::{json, Value};

struct Server {
    child: Child,
    base: String,
}

impl Server {
    fn start(data_dir: &Path, extra: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
            .args(["serve", "--listen", "127.0.0.1:0", "--data-dir"])
            .arg(data_dir)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("the binary starts");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let base = line
            .trim()
            .strip_prefix("listening on ")
            .expect("first line names the address")
            .to_owned();
        Server { child, base }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn client() -> Client {
    Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .unwrap()
}

fn submit(c: &Client, s: &Server, body: &Value) -> (u16, Value) {
    let r = c.post(s.url("/v1/simulations")).json(body).send().unwrap();
    (r.status().as_u16(), r.json().unwrap())
}

fn wait_for(c: &Client, s: &Server, id: &str, state: &str, limit: Duration) -> Value {
    let start = Instant::now();
    loop {
        let job: Value = c
            .get(s.url(&format!("/v1/simulations/{id}")))
            .send()
            .unwrap()
            .json()
            .unwrap();
        if job["state"] == state {
            return job;
        }
        assert!(
            start.elapsed() < limit,
            "job {id} still {} after {limit:?}",
            job["state"]
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_simulation_goes_from_submission_to_result() {
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(dir.path(), &[]);
    let c = client();
    assert_eq!(
        c.get(s.url("/healthz")).send().unwrap().text().unwrap(),
        "ok"
    );
    let ready: Value = c.get(s.url("/readyz")).send().unwrap().json().unwrap();
    assert_eq!(ready["ready"], true);
    let vehicles: Value = c.get(s.url("/v1/vehicles")).send().unwrap().json().unwrap();
    assert_eq!(vehicles.as_array().unwrap().len(), 3);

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
    let result: Value = c
        .get(s.url(&format!("/v1/simulations/{id}/result")))
        .send()
        .unwrap()
        .json()
        .unwrap();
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
            run["max_lateral_displacement_window"]["value"]
                .as_f64()
                .unwrap(),
            direct.max_lateral_displacement_window.value
        );
    }
}

#[test]
fn bad_requests_get_problem_documents() {
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(dir.path(), &[]);
    let c = client();
    let cases = [
        (
            json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 55.0}]}),
            "vehicles[0]: scenario.speed_m_s",
        ),
        (
            json!({"field": "example", "vehicles": [{"vehicle": "tram", "speed_m_s": 5.0}]}),
            "`tram` is not car, bus or truck",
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

#[test]
fn retries_with_an_idempotency_key_create_one_job_and_cancel_stops_one() {
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(dir.path(), &["--workers", "1"]);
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

#[test]
fn a_full_queue_answers_503_with_retry_after() {
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(dir.path(), &["--workers", "1", "--queue-depth", "1"]);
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

#[test]
fn jobs_survive_a_crash_of_the_server() {
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(dir.path(), &["--workers", "2"]);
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
    let s = Server::start(dir.path(), &["--workers", "2"]);
    let field = example_field();
    for (id, speed) in ids.iter().zip([0.0, 10.0, 20.0]) {
        let job = wait_for(&c, &s, id, "succeeded", Duration::from_secs(120));
        assert_eq!(job["runs_done"], 40);
        let result: Value = c
            .get(s.url(&format!("/v1/simulations/{id}/result")))
            .send()
            .unwrap()
            .json()
            .unwrap();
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
        assert_eq!(
            runs[7]["max_lateral_displacement_window"]["value"]
                .as_f64()
                .unwrap(),
            direct.max_lateral_displacement_window.value
        );
    }
    let first: Value = c
        .get(s.url(&format!("/v1/simulations/{}", ids[0])))
        .send()
        .unwrap()
        .json()
        .unwrap();
    assert!(
        first["attempts"].as_i64().unwrap() >= 2,
        "the interrupted job ran again: {first}"
    );
}
