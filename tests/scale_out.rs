//! Many processes of the real binary on one PostgreSQL database: an API process and
//! worker processes sharing studies in shards, killed with SIGKILL mid-study, restarted.
//! Every run must be stored exactly once and the studies must complete.
//!
//! These tests need PostgreSQL (`QUAKEDRIVE_TEST_POSTGRES`, default
//! `postgres://postgres@127.0.0.1:5432/postgres`); without one they skip with a message,
//! unless `QUAKEDRIVE_REQUIRE_POSTGRES` is set (as CI does), when they fail. The embedded
//! SQLite database serves one process, so it has no such test; its single-process
//! semantics are tested in tests/service.rs.

mod common;

use std::time::{Duration, Instant};

use common::{client, get_json, on_postgres, submit_study_500, Backend, Db, Server};
use quakedrive::example::example_field;
use quakedrive::sim::{simulate, Origin, Preset, Scenario, SolverOptions, VehicleParams};
use reqwest::blocking::Client;
use serde_json::{json, Value};

/// Leases short enough that a killed worker's shards move on within seconds. The scalar
/// solver, with `common::study_500`'s whole runs: shards long enough (a third of a second for 100
/// runs) that the kills and cancellations below land while they run; the batch solver is
/// 4-6 times faster (the service tests run it on both engines).
const WORKER: &[&str] = &[
    "--role",
    "worker",
    "--workers",
    "1",
    "--lease-s",
    "2",
    "--poll-s",
    "0.2",
    "--simd",
    "off",
];

/// An API process cutting studies into shards of 20 runs.
const API: &[&str] = &["--role", "api", "--shard-runs", "20"];

/// A query on the test's database.
fn query<T: Send + Unpin + for<'r> sqlx::FromRow<'r, sqlx::postgres::PgRow>>(
    db: &Db,
    sql: &str,
    id: &str,
) -> Vec<T> {
    let url = db.postgres.as_ref().unwrap().1.clone();
    on_postgres(async move {
        use sqlx::Connection;
        let mut conn = sqlx::PgConnection::connect(&url).await?;
        let rows = sqlx::query_as(sql).bind(id).fetch_all(&mut conn).await?;
        conn.close().await?;
        Ok(rows)
    })
    .unwrap()
}

fn job_state(db: &Db, id: &str) -> (String, i64) {
    query::<(String, i64)>(db, "SELECT state, runs_done FROM jobs WHERE id = $1", id)
        .pop()
        .expect("the job exists")
}

/// Waits (reading the database, not an API) until the job is in `state`.
fn wait_in_db(db: &Db, id: &str, state: &str, limit: Duration) {
    let start = Instant::now();
    loop {
        let (now, done) = job_state(db, id);
        if now == state {
            return;
        }
        assert!(
            now != "failed" && start.elapsed() < limit,
            "study {id} is {now} ({done} runs) after {:?}, not {state}",
            start.elapsed()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits until at least `runs` runs of the job are stored.
fn wait_for_runs(db: &Db, id: &str, runs: i64) {
    let start = Instant::now();
    while job_state(db, id).1 < runs {
        assert!(start.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every run of the study through the API, paged: each index 0..500 exactly once, and
/// the stored rows agree.
/// The pid of a worker process holding a running shard of job `id` (the first shard).
fn holder(db: &Db, id: &str) -> Option<i64> {
    let holders: Vec<(i64,)> = query(
        db,
        "SELECT w.pid FROM shards s JOIN workers w ON w.id = s.worker_id
         WHERE s.job_id = $1 AND s.state = 'running' ORDER BY s.id",
        id,
    );
    holders.first().map(|h| h.0)
}

/// SIGKILLs the test's worker process `pid` (no clean-up), which must be one of them,
/// and waits until PostgreSQL has ended its sessions: a statement it had sent is then
/// applied or not, for good. Returns the shards of job `id` it held then, read after
/// the kill: nobody can finish them but another worker, after their leases expire. A
/// shard found running before the kill may have been finished by a commit still on its
/// way; these cannot.
fn kill_worker(db: &Db, workers: &mut [Option<Server>], pid: i64, id: &str) -> Vec<i64> {
    let victim = workers
        .iter_mut()
        .find(|w| w.as_ref().is_some_and(|w| i64::from(w.child.id()) == pid))
        .expect("the holder is one of the test's workers");
    victim.take().unwrap().kill();
    let start = Instant::now();
    while query::<(i64,)>(
        db,
        "SELECT COUNT(*) FROM pg_stat_activity WHERE application_name = $1",
        &format!("quakedrive-{pid}"),
    )[0]
    .0 > 0
    {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the killed worker's sessions are still open"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // Worker ids are HOST:PID:RANDOM; the worker's row may already be reaped.
    query::<(i64,)>(
        db,
        &format!(
            "SELECT id FROM shards WHERE job_id = $1 AND state = 'running'
             AND worker_id LIKE '%:{pid}:%' ORDER BY id"
        ),
        id,
    )
    .into_iter()
    .map(|(shard,)| shard)
    .collect()
}

/// The attempts and the state of a shard, and the worker that last held it.
fn shard_row(db: &Db, shard: i64) -> (i64, String, String) {
    query::<(i64, String, String)>(
        db,
        "SELECT attempts, state, worker_id FROM shards WHERE id = CAST($1 AS BIGINT)",
        &shard.to_string(),
    )[0]
    .clone()
}

fn assert_every_run_once(c: &Client, api: &Server, db: &Db, id: &str, shards: i64) -> Vec<Value> {
    let mut runs = Vec::new();
    let mut after = -1;
    loop {
        let page = get_json(
            c,
            api,
            format!("/v1/studies/{id}/runs?after={after}&limit=128"),
        );
        runs.extend(page["runs"].as_array().unwrap().iter().cloned());
        match page["next_after"].as_i64() {
            Some(next) => after = next,
            None => break,
        }
    }
    let indices: Vec<i64> = runs.iter().map(|r| r["run"].as_i64().unwrap()).collect();
    assert_eq!(
        indices,
        (0..500).collect::<Vec<_>>(),
        "every run, in order, once"
    );
    let (rows, distinct): (i64, i64) = query(
        db,
        "SELECT COUNT(*), COUNT(DISTINCT run_index) FROM run_results WHERE job_id = $1",
        id,
    )[0];
    assert_eq!((rows, distinct), (500, 500));
    let study = get_json(c, api, format!("/v1/studies/{id}"));
    assert_eq!(study["state"], "succeeded", "{study}");
    assert_eq!(
        study["runs_done"], 500,
        "progress counts each run once: {study}"
    );
    assert_eq!(study["shards"]["total"], shards);
    assert_eq!(study["shards"]["done"], shards);
    runs
}

/// A run's stored result is the library's, whoever computed it.
fn assert_run_matches_library(run: &Value) {
    let preset = match run["vehicle"].as_str().unwrap() {
        "car" => Preset::Car,
        _ => Preset::Bus,
    };
    let mut scenario = Scenario::new(
        VehicleParams::preset(preset),
        Origin::ChainageM(run["origin_chainage_m"].as_f64().unwrap()),
        run["speed_m_s"].as_f64().unwrap(),
    );
    scenario.duration_s = Some(12.0);
    let direct = simulate(&example_field(), &scenario, &SolverOptions::default(), None)
        .unwrap()
        .summary;
    let stored = run["summary"]["max_lateral_displacement_window"]["value"]
        .as_f64()
        .unwrap();
    let want = direct.max_lateral_displacement_window.value;
    // The batch solver agrees with the scalar one to 1e-12 (tests/batch.rs).
    assert!((stored - want).abs() <= 1e-12 * want.abs(), "{run}: {want}");
}

#[test]
fn one_api_and_three_workers_complete_a_500_run_study_through_a_worker_kill() {
    let Some(db) = Db::new(Backend::Postgres) else {
        return;
    };
    // Shards of 100 whole runs on the scalar solver (about a third of a second each): the
    // shard whose holder is found by the query below is most likely still running when
    // the kill lands. Whether it was is read back after the kill, not assumed.
    let api = Server::start(&db, &["--role", "api", "--shard-runs", "100"]);
    let mut workers: Vec<Option<Server>> =
        (0..3).map(|_| Some(Server::start(&db, WORKER))).collect();
    let c = client();
    let ready = get_json(&c, &api, "/readyz");
    assert_eq!(ready["ready"], true, "{ready}");
    assert_eq!(ready["role"], "api");
    let id = submit_study_500(&c, &api);

    // Mid-study: kill (SIGKILL, no clean-up) a worker that holds a shard. What it held
    // is read after the kill; a kill that caught it between two shards (or just as it
    // finished one) interrupted nothing, and the next try kills another holder.
    let mut interrupted = Vec::new();
    let mut killed = Vec::new();
    for try_ in 0..3 {
        wait_for_runs(&db, &id, 60 + 100 * try_);
        let pid = holder(&db, &id).expect("a worker holds a shard mid-study");
        interrupted = kill_worker(&db, &mut workers, pid, &id);
        killed.push(pid);
        if !interrupted.is_empty() {
            break;
        }
        eprintln!("try {try_}: worker {pid} held no shard when it died; killing another");
        workers.push(Some(Server::start(&db, WORKER)));
    }
    assert!(
        !interrupted.is_empty(),
        "three kills caught no running shard"
    );
    let pid = *killed.last().unwrap();

    wait_in_db(&db, &id, "succeeded", Duration::from_secs(120));
    let runs = assert_every_run_once(&c, &api, &db, &id, 5);
    // The killed worker's shard was started again and finished by another worker, and
    // its lease expiry shows in the attempts (at least 2: a live worker too slow to
    // renew on a loaded machine may lose one more).
    for &shard in &interrupted {
        let (attempts, state, by) = shard_row(&db, shard);
        assert!(attempts >= 2 && state == "done", "{attempts} {state}");
        assert!(
            !by.contains(&format!(":{pid}:")),
            "{by} is not the killed worker"
        );
    }
    let study = get_json(&c, &api, format!("/v1/studies/{id}"));
    assert!(study["attempts"].as_i64().unwrap() >= 2, "{study}");
    // The work was shared: every live worker finished shards.
    let finishers: Vec<(String,)> = query(
        &db,
        "SELECT DISTINCT worker_id FROM shards WHERE job_id = $1",
        &id,
    );
    assert!(finishers.len() >= 2, "{finishers:?}");
    for run in [&runs[0], &runs[257], &runs[499]] {
        assert_run_matches_library(run);
    }
}

#[test]
fn workers_carry_on_without_the_api_and_everything_survives_a_restart() {
    let Some(db) = Db::new(Backend::Postgres) else {
        return;
    };
    let api = Server::start(&db, API);
    let w1 = Server::start(&db, WORKER);
    let w2 = Server::start(&db, WORKER);
    let c = client();
    let first = submit_study_500(&c, &api);
    wait_for_runs(&db, &first, 20);
    api.kill();
    // No API: the workers finish the study.
    wait_in_db(&db, &first, "succeeded", Duration::from_secs(120));

    // A new API reads it; a second study is cut off mid-way by killing every process.
    let api = Server::start(&db, API);
    let before = assert_every_run_once(&c, &api, &db, &first, 25);
    let second = submit_study_500(&c, &api);
    wait_for_runs(&db, &second, 60);
    for s in [api, w1, w2] {
        s.kill();
    }
    let (state, done) = job_state(&db, &second);
    assert_eq!(state, "running");
    assert!(done < 500, "killed mid-study ({done} runs)");

    // Restart everything: the first study is intact, the second completes.
    let api = Server::start(&db, API);
    let _w1 = Server::start(&db, WORKER);
    let _w2 = Server::start(&db, WORKER);
    assert_eq!(assert_every_run_once(&c, &api, &db, &first, 25), before);
    wait_in_db(&db, &second, "succeeded", Duration::from_secs(120));
    let runs = assert_every_run_once(&c, &api, &db, &second, 25);
    assert_run_matches_library(&runs[321]);
}

#[test]
fn cancelling_reaches_workers_in_other_processes_within_a_second() {
    let Some(db) = Db::new(Backend::Postgres) else {
        return;
    };
    let api = Server::start(&db, API);
    let _w1 = Server::start(&db, WORKER);
    let _w2 = Server::start(&db, WORKER);
    let c = client();
    let id = submit_study_500(&c, &api);
    wait_for_runs(&db, &id, 20);
    let asked = Instant::now();
    let r = c
        .post(api.url(&format!("/v1/studies/{id}/cancel")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    wait_in_db(&db, &id, "cancelled", Duration::from_secs(10));
    let took = asked.elapsed();
    assert!(
        took < Duration::from_millis(1500),
        "cancelled after {took:?}"
    );
    // Nothing runs any more: no shard is held, and progress stays put.
    let held: Vec<(i64,)> = query(
        &db,
        "SELECT id FROM shards WHERE job_id = $1 AND state = 'running'",
        &id,
    );
    assert!(held.is_empty(), "{held:?}");
    let done = job_state(&db, &id).1;
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(job_state(&db, &id).1, done);
    assert!(done < 500);
}

/// A shard whose workers keep being killed finishes as long as each of them stored runs,
/// even with `--max-attempts 1`: only attempts that stored nothing count (the failing
/// side, and its error naming the lost worker, is tested in tests/queue.rs).
#[test]
fn a_shard_whose_workers_keep_being_killed_finishes_while_they_store_runs() {
    let Some(db) = Db::new(Backend::Postgres) else {
        return;
    };
    // One shard of all 500 runs (seconds of work), killed three times mid-way.
    let api = Server::start(&db, &["--role", "api", "--shard-runs", "500"]);
    let once: Vec<&str> = WORKER
        .iter()
        .copied()
        .chain(["--max-attempts", "1"])
        .collect();
    let mut workers = vec![Some(Server::start(&db, &once))];
    let c = client();
    let id = submit_study_500(&c, &api);
    let (mut caught, mut stored) = (0, 0);
    for runs in [1, 120, 240] {
        // New runs since the last kill: the holder now is the replacement, and the
        // attempt killed next stored some.
        wait_for_runs(&db, &id, runs.max(stored + 1));
        let Some(pid) = holder(&db, &id) else {
            break; // finished
        };
        // Its replacement waits for the killed worker's lease (2 s).
        workers.push(Some(Server::start(&db, &once)));
        caught += kill_worker(&db, &mut workers, pid, &id).len();
        stored = job_state(&db, &id).1;
    }
    assert!(caught >= 2, "the kills caught the shard {caught} times");
    wait_in_db(&db, &id, "succeeded", Duration::from_secs(120));
    let runs = assert_every_run_once(&c, &api, &db, &id, 1);
    let shard: Vec<(i64,)> = query(&db, "SELECT id FROM shards WHERE job_id = $1", &id);
    let (attempts, _, _) = shard_row(&db, shard[0].0);
    assert!(
        attempts > caught as i64,
        "{attempts} starts, {caught} kills caught"
    );
    assert_run_matches_library(&runs[499]);
}

#[test]
fn separate_roles_are_refused_on_the_embedded_database() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--role",
            "worker",
            "--data-dir",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--role worker needs PostgreSQL"),
        "{stderr}"
    );
}

#[test]
fn an_api_process_streams_the_progress_a_worker_process_makes() {
    let Some(db) = Db::new(Backend::Postgres) else {
        return;
    };
    let api = Server::start(&db, API);
    let c = client();
    let runs: Vec<Value> = (0..20)
        .map(|i| json!({"vehicle": "car", "speed_m_s": 20.0, "origin_chainage_m": 10.0 * i as f64}))
        .collect();
    let r = c
        .post(api.url("/v1/simulations"))
        .json(&json!({"field": "example", "vehicles": runs}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    // Queued: the API runs nothing. The worker started afterwards finds it at its first
    // look; its progress reaches the API's event stream only through the database's
    // notifications.
    let stream = c
        .get(api.url(&format!("/v1/simulations/{id}/events")))
        .send()
        .unwrap();
    let worker = Server::start(&db, WORKER);
    let text = stream.text().unwrap();
    let states: Vec<Value> = text
        .split("\n\n")
        .filter_map(|block| block.lines().find_map(|l| l.strip_prefix("data: ")))
        .map(|data| serde_json::from_str(data).unwrap())
        .collect();
    let last = states.last().expect("some events");
    assert_eq!(last["state"], "succeeded", "{text}");
    assert_eq!(last["runs_done"], 20);
    assert!(states.len() >= 3, "queued, progress, the end: {text}");
    let metrics = c
        .get(worker.url("/metrics"))
        .send()
        .unwrap()
        .text()
        .unwrap();
    assert!(
        metrics.contains("quakedrive_shard_duration_seconds_count 1"),
        "{metrics}"
    );
    assert!(
        metrics.contains("quakedrive_worker_processes_live 1"),
        "{metrics}"
    );
    // A worker serves only health and metrics.
    let r = c.get(worker.url("/v1/vehicles")).send().unwrap();
    assert_eq!(r.status().as_u16(), 404);
}

/// An event on PostgreSQL with two worker processes, the one assessing its bridge killed
/// (SIGKILL) mid-assessment: the other takes the shard over when its lease expires, and
/// each of two subscriptions receives the event's advice exactly once.
#[test]
fn an_event_is_delivered_once_per_subscription_through_a_worker_kill() {
    let Some(db) = Db::new(Backend::Postgres) else {
        return;
    };
    let hooks = [
        "--webhook-allow-cidr",
        "127.0.0.1/32",
        "--webhook-retry-schedule",
        "200ms",
    ];
    let api_flags: Vec<&str> = ["--role", "api"].iter().chain(&hooks).copied().collect();
    let worker_flags: Vec<&str> = WORKER.iter().chain(&hooks).copied().collect();
    let api = Server::start(&db, &api_flags);
    let mut workers: Vec<Option<Server>> = (0..2)
        .map(|_| Some(Server::start(&db, &worker_flags)))
        .collect();
    let c = client();
    let receivers = [common::receiver(vec![200]), common::receiver(vec![200])];
    for r in &receivers {
        let sub = c
            .post(api.url("/v1/webhooks"))
            .json(&json!({"url": r.url, "events": ["event.assessed"]}))
            .send()
            .unwrap();
        assert_eq!(sub.status().as_u16(), 201);
    }
    // 600 whole runs on the scalar solver: seconds of work in the one shard.
    let classes = ["car", "bus", "truck"];
    let vehicles: Vec<Value> = (0..600)
        .map(|i| {
            json!({"label": format!("v{i}"), "vehicle": classes[i % 3],
                   "chainage_m": 2.0 * i as f64, "speed_m_s": 20.0})
        })
        .collect();
    let r = c
        .put(api.url("/v1/bridges/example-viaduct/traffic"))
        .json(&json!({"vehicles": vehicles}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200, "{}", r.text().unwrap_or_default());
    // Kill the worker holding the bridge's shard once it runs. What it held is read
    // after the kill; if it had just finished, the event is delivered all the same and
    // the next try posts another.
    for try_ in 0..3 {
        let id = common::post_event(
            &c,
            &api,
            &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T00:00:00Z", "measures": "whole_run"}),
        );
        let start = Instant::now();
        let pid = loop {
            if let Some(pid) = holder(&db, &id) {
                break pid;
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "no worker claimed the event"
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        std::thread::sleep(Duration::from_millis(300));
        let interrupted = kill_worker(&db, &mut workers, pid, &id);
        workers.push(Some(Server::start(&db, &worker_flags)));

        for r in &receivers {
            let got = r
                .got
                .recv_timeout(Duration::from_secs(120))
                .expect("a delivery");
            let body: Value = serde_json::from_slice(&got.body).unwrap();
            assert_eq!(body["data"]["event"], id.as_str(), "{body}");
            assert_eq!(body["data"]["bridges"][0]["state"], "assessed", "{body}");
        }
        // No second delivery arrives, and the database holds one per subscription.
        std::thread::sleep(Duration::from_secs(2));
        for r in &receivers {
            assert!(r.got.try_recv().is_err(), "a second delivery");
        }
        let rows: Vec<(i64,)> = query(
            &db,
            "SELECT COUNT(*) FROM webhook_deliveries d JOIN feed f ON f.id = d.feed_id
             WHERE f.dedupe_key = 'event.assessed:' || $1 AND d.state = 'succeeded'",
            &id,
        );
        assert_eq!(rows[0].0, 2);
        if let Some(&shard) = interrupted.first() {
            let (attempts, state, _) = shard_row(&db, shard);
            assert!(
                attempts >= 2 && state == "done",
                "the shard ran again after the kill: {attempts} {state}"
            );
            return;
        }
        eprintln!("try {try_}: worker {pid} had finished the assessment when it died; again");
    }
    panic!("three kills caught no running assessment");
}

/// An event's feed entry, written by the worker process that ended the event, reaches an
/// event stream open on the API process at once, by the database's notification: the
/// API process here polls its streams only every 60 s, past this test's 30 s.
#[test]
fn an_event_reaches_a_stream_on_another_process_at_once() {
    use std::io::Read;
    let Some(db) = Db::new(Backend::Postgres) else {
        return;
    };
    let api = Server::start(&db, &["--role", "api", "--poll-s", "60"]);
    let worker = Server::start(&db, WORKER);
    let c = client();
    let mut stream = c.get(api.url("/v1/stream")).send().unwrap();
    assert_eq!(stream.status().as_u16(), 200);
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = stream.read(&mut buf) {
            if n == 0
                || tx
                    .send(String::from_utf8_lossy(&buf[..n]).into_owned())
                    .is_err()
            {
                return;
            }
        }
    });
    let id = common::post_event(
        &c,
        &api,
        &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T00:00:00Z"}),
    );
    let start = Instant::now();
    let mut seen = String::new();
    while !seen.contains("event: event.assessed") {
        let left = Duration::from_secs(30).saturating_sub(start.elapsed());
        match rx.recv_timeout(left) {
            Ok(text) => seen.push_str(&text),
            Err(_) => panic!("no event.assessed on the API process's stream in 30 s: {seen}"),
        }
    }
    assert!(seen.contains(&id), "{seen}");
    drop(worker);
    drop(api);
}
