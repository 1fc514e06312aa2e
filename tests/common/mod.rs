//! What the integration tests share: the real binary on a random loopback port
//! ([`Server`]), a fresh database per test on SQLite or PostgreSQL ([`Db`]), and HTTP helpers.
// Each test crate uses a part of this.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use reqwest::blocking::Client;
use serde_json::Value;

pub struct Server {
    pub child: Child,
    pub base: String,
}

impl Server {
    /// In the development mode (no API keys needed).
    pub fn start(db: &Db, extra: &[&str]) -> Server {
        let mut args = vec!["--allow-anonymous"];
        args.extend_from_slice(extra);
        Server::start_with_keys(db, &args)
    }

    /// Requiring API keys.
    pub fn start_with_keys(db: &Db, extra: &[&str]) -> Server {
        // Every process of a test logs to one file, so a failure can show what it said.
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(db.server_log_path())
            .unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
            .args(["serve", "--listen", "127.0.0.1:0"])
            .args(db.args())
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .expect("the binary starts");
        Server::listening(child, &db.server_log_path())
    }

    /// A server process just spawned with its stdout piped, once it named its address
    /// (its first line); if it ends instead, the panic shows the end of its `log`.
    pub fn listening(mut child: Child, log: &Path) -> Server {
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let base = line
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| {
                let said = std::fs::read_to_string(log).unwrap_or_default();
                let tail: Vec<&str> = said.lines().rev().take(5).collect();
                panic!("the server did not start: {tail:?}")
            })
            .to_owned();
        Server { child, base }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM, then waits for the process to exit; returns how long that took and how
    /// it exited.
    pub fn terminate(mut self) -> (Duration, std::process::ExitStatus) {
        let asked = Instant::now();
        let sent = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let status = self.child.wait().unwrap();
        (asked.elapsed(), status)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The database engines the service runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Sqlite,
    Postgres,
}

/// A fresh database for one test: a temporary directory (the SQLite file, or just the
/// test's files) and, on PostgreSQL, a database of its own, dropped at the end.
pub struct Db {
    pub dir: tempfile::TempDir,
    pub postgres: Option<(String, String)>,
}

pub fn postgres_admin_url() -> String {
    std::env::var("QUAKEDRIVE_TEST_POSTGRES")
        .unwrap_or_else(|_| "postgres://postgres@127.0.0.1:5432/postgres".to_owned())
}

pub fn on_postgres<T>(
    work: impl std::future::Future<Output = Result<T, sqlx::Error>>,
) -> Result<T, sqlx::Error> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
        .block_on(work)
}

impl Db {
    /// `None` (after saying why) when PostgreSQL is asked for and cannot be reached.
    pub fn new(backend: Backend) -> Option<Db> {
        let dir = tempfile::tempdir().unwrap();
        if backend == Backend::Sqlite {
            return Some(Db {
                dir,
                postgres: None,
            });
        }
        let admin = postgres_admin_url();
        let name = format!("quakedrive_test_{}", uuid::Uuid::new_v4().simple());
        let created = on_postgres(async {
            use sqlx::Connection;
            let mut conn = sqlx::PgConnection::connect(&admin).await?;
            sqlx::Executor::execute(&mut conn, format!("CREATE DATABASE {name}").as_str()).await?;
            conn.close().await
        });
        match created {
            Ok(()) => {
                let (base, _) = admin.rsplit_once('/').expect("the URL names a database");
                Some(Db {
                    dir,
                    postgres: Some((admin.clone(), format!("{base}/{name}"))),
                })
            }
            Err(e) if std::env::var_os("QUAKEDRIVE_REQUIRE_POSTGRES").is_some() => {
                panic!("PostgreSQL at {admin} is required (QUAKEDRIVE_REQUIRE_POSTGRES) but: {e}")
            }
            Err(e) => {
                eprintln!("skipped: no PostgreSQL at {admin} ({e}); set QUAKEDRIVE_TEST_POSTGRES to test on one");
                None
            }
        }
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    fn server_log_path(&self) -> std::path::PathBuf {
        self.dir.path().join("server.log")
    }

    /// What the test's server processes wrote to stderr (their log), for failure messages.
    pub fn server_log(&self) -> String {
        std::fs::read_to_string(self.server_log_path()).unwrap_or_default()
    }

    /// After the test killed server process `pid` of this database: how many shards of
    /// job `id` are still recorded as running. Those can no longer finish under that
    /// process, so they must run again; a shard the test saw running before the kill may
    /// have ended in between (a commit on its way). On PostgreSQL this first waits until
    /// the process's sessions ended; a killed process's SQLite file is final.
    pub fn running_shards_after_kill(&self, pid: u32, id: &str) -> i64 {
        use sqlx::Connection;
        let url = match &self.postgres {
            Some((_, url)) => url.clone(),
            None => format!(
                "sqlite://{}",
                self.path().join("quakedrive.sqlite").display()
            ),
        };
        on_postgres(async {
            sqlx::any::install_default_drivers();
            let mut conn = sqlx::AnyConnection::connect(&url).await?;
            let start = Instant::now();
            while self.postgres.is_some() {
                let sessions: i64 = sqlx::query_scalar(
                    "SELECT COUNT(*) FROM pg_stat_activity WHERE application_name = $1",
                )
                .bind(format!("quakedrive-{pid}"))
                .fetch_one(&mut conn)
                .await?;
                if sessions == 0 {
                    break;
                }
                assert!(start.elapsed() < Duration::from_secs(30), "sessions left");
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            let n = sqlx::query_scalar(
                "SELECT COUNT(*) FROM shards WHERE job_id = $1 AND state = 'running'",
            )
            .bind(id)
            .fetch_one(&mut conn)
            .await?;
            conn.close().await?;
            Ok(n)
        })
        .expect("the database answers")
    }

    /// The server's flags for this database.
    pub fn args(&self) -> Vec<String> {
        let mut args = vec!["--data-dir".to_owned(), self.path().display().to_string()];
        if let Some((_, url)) = &self.postgres {
            args.extend(["--database-url".to_owned(), url.clone()]);
        }
        args
    }
}

impl Drop for Db {
    fn drop(&mut self) {
        if let Some((admin, url)) = &self.postgres {
            let name = url.rsplit('/').next().unwrap_or_default().to_owned();
            let _ = on_postgres(async {
                use sqlx::Connection;
                let mut conn = sqlx::PgConnection::connect(admin).await?;
                sqlx::Executor::execute(
                    &mut conn,
                    format!("DROP DATABASE IF EXISTS {name} WITH (FORCE)").as_str(),
                )
                .await?;
                conn.close().await
            });
        }
    }
}

/// GET `path` and parse the JSON answer.
pub fn get_json(c: &Client, s: &Server, path: impl AsRef<str>) -> Value {
    c.get(s.url(path.as_ref())).send().unwrap().json().unwrap()
}

/// Asserts that `r` is a problem of `status` whose detail says `says`; its body.
pub fn assert_problem(r: reqwest::blocking::Response, status: u16, says: &str) -> Value {
    assert_eq!(r.status().as_u16(), status);
    let problem: Value = r.json().unwrap_or(Value::Null);
    let detail = problem["detail"].as_str().unwrap_or_default();
    assert!(detail.contains(says), "want {says:?} in {problem}");
    problem
}

/// Posts the event `body` to `s` (202 asserted); its id.
pub fn post_event(c: &Client, s: &Server, body: &Value) -> String {
    let r = c.post(s.url("/v1/events")).json(body).send().unwrap();
    let status = r.status().as_u16();
    let answer: Value = r.json().unwrap_or(Value::Null);
    assert_eq!(status, 202, "{answer}");
    answer["id"].as_str().unwrap().to_owned()
}

pub fn client() -> Client {
    Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .unwrap()
}

pub fn wait_for(c: &Client, s: &Server, id: &str, state: &str, limit: Duration) -> Value {
    let start = Instant::now();
    loop {
        let job: Value = get_json(c, s, format!("/v1/simulations/{id}"));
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

/// The README tour's files, as the formats they imitate write them: a PEER AT2 record
/// (1500 steps of 0.01 s, in g), a node table of nine deck nodes over 400 m
/// (`node_id,x_m`) and three OpenSees `Node` recorder files written with `-time`
/// (`t a_1 ... a_9` per step, m/s^2) whose amplification along the deck differs by
/// direction. Returns (AT2, node table, [X, Y, Z] recorder outputs).
pub fn tour_files() -> (String, String, [String; 3]) {
    let (dt, n) = (0.01, 1500);
    let ground_g: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            0.25 * (t / 3.0).min(1.0)
                * (-(t - 6.0).max(0.0) / 4.0).exp()
                * (std::f64::consts::TAU * 1.1 * t).sin()
        })
        .collect();
    let mut at2 = String::from(
        "PEER NGA STRONG MOTION DATABASE RECORD\nSynthetic, tour test, component 090\n\
         ACCELERATION TIME SERIES IN UNITS OF G\n",
    );
    at2.push_str(&format!("NPTS=  {n}, DT=   .0100 SEC\n"));
    for chunk in ground_g.chunks(5) {
        let line: Vec<String> = chunk.iter().map(|a| format!("{a:15.7E}")).collect();
        at2.push_str(&line.join(""));
        at2.push('\n');
    }
    let nodes: Vec<(u32, f64)> = (0..9).map(|i| (101 + i, 50.0 * i as f64)).collect();
    let mut table = String::from("node_id,x_m\n");
    for (id, x) in &nodes {
        table.push_str(&format!("{id},{x}\n"));
    }
    let recorder = |amplify: f64| {
        let mut out = String::new();
        for (k, a) in ground_g.iter().enumerate() {
            out.push_str(&format!("{:.2}", k as f64 * dt));
            for (j, _) in nodes.iter().enumerate() {
                let shape = (std::f64::consts::PI * j as f64 / 8.0).sin();
                out.push_str(&format!(" {:.6e}", 9.81 * a * (1.0 + amplify * shape)));
            }
            out.push('\n');
        }
        out
    };
    (at2, table, [recorder(0.2), recorder(1.5), recorder(0.8)])
}

/// A new API key of a new tenant `name`, made with `quakedrive keys create`.
pub fn create_key(db: &Db, name: &str) -> String {
    create_key_of(db, name, name)
}

/// A new API key named `name` of the tenant `tenant`.
pub fn create_key_of(db: &Db, name: &str, tenant: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .args(["keys", "create", "--name", name, "--tenant", tenant])
        .args(db.args())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "only the key is printed: {text}");
    lines[0].to_owned()
}

/// Asserts that two JSON documents are equal, numbers to within 1e-12 relative (1e-15
/// absolute near zero): the batch solver's summaries against the scalar solver's, which
/// agree to that (docs/model.md, tests/batch.rs), not bit for bit.
pub fn assert_json_close(got: &Value, want: &Value) {
    fn walk(got: &Value, want: &Value, at: &str) {
        match (got, want) {
            (Value::Number(a), Value::Number(b)) => {
                let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
                let tolerance = 1e-12 * b.abs() + 1e-15;
                assert!(
                    (a - b).abs() <= tolerance,
                    "{at}: {a:e} against {b:e} (|diff| {:e})",
                    (a - b).abs()
                );
            }
            (Value::Array(a), Value::Array(b)) => {
                assert_eq!(a.len(), b.len(), "{at}: lengths");
                for (i, (x, y)) in a.iter().zip(b).enumerate() {
                    walk(x, y, &format!("{at}[{i}]"));
                }
            }
            (Value::Object(a), Value::Object(b)) => {
                let keys =
                    |m: &serde_json::Map<String, Value>| m.keys().cloned().collect::<Vec<String>>();
                assert_eq!(keys(a), keys(b), "{at}: keys");
                for (k, x) in a {
                    walk(x, &b[k], &format!("{at}.{k}"));
                }
            }
            _ => assert_eq!(got, want, "{at}"),
        }
    }
    walk(got, want, "");
}

/// One request a [`receiver`] got.
#[derive(Debug, Clone)]
pub struct Received {
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Received {
    pub fn header(&self, name: &str) -> &str {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map_or("", |(_, v)| v.as_str())
    }
}

/// A webhook receiver on loopback.
pub struct Receiver {
    pub url: String,
    pub got: std::sync::mpsc::Receiver<Received>,
}

/// A webhook receiver on `listener` answering each request with the next status of its
/// script (the last one after the script ends).
pub fn receiver_on(listener: std::net::TcpListener, script: Vec<u16>) -> Receiver {
    use std::io::{Read, Write};
    let url = format!("http://{}/hooks/quakedrive", listener.local_addr().unwrap());
    let (tx, got) = std::sync::mpsc::channel();
    let script = std::sync::Arc::new(std::sync::Mutex::new(script));
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut stream) = stream else { continue };
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut headers = Vec::new();
            let mut line = String::new();
            if reader.read_line(&mut line).is_err() {
                continue;
            }
            loop {
                line.clear();
                if reader.read_line(&mut line).unwrap_or(0) == 0 || line == "\r\n" {
                    break;
                }
                if let Some((k, v)) = line.trim_end().split_once(':') {
                    headers.push((k.trim().to_owned(), v.trim().to_owned()));
                }
            }
            let length: usize = headers
                .iter()
                .find(|(k, _)| k.eq_ignore_ascii_case("content-length"))
                .and_then(|(_, v)| v.parse().ok())
                .unwrap_or(0);
            let mut body = vec![0; length];
            if reader.read_exact(&mut body).is_err() {
                continue;
            }
            let status = {
                let mut s = script.lock().unwrap();
                if s.len() > 1 {
                    s.remove(0)
                } else {
                    s[0]
                }
            };
            let _ = write!(
                stream,
                "HTTP/1.1 {status} X\r\ncontent-length: 2\r\nconnection: close\r\n\r\nok"
            );
            let _ = tx.send(Received { headers, body });
        }
    });
    Receiver { url, got }
}

/// [`receiver_on`] a free loopback port.
pub fn receiver(script: Vec<u16>) -> Receiver {
    receiver_on(std::net::TcpListener::bind("127.0.0.1:0").unwrap(), script)
}

/// A traffic snapshot of `n` vehicles spread along the viaduct, both directions.
pub fn traffic(n: usize) -> Value {
    let classes = ["car", "bus", "truck"];
    let vehicles: Vec<Value> = (0..n)
        .map(|i| {
            serde_json::json!({
                "label": format!("V{i:03}"),
                "vehicle": classes[i % 3],
                "chainage_m": 20.0 + 1290.0 * i as f64 / n as f64,
                "speed_m_s": 12.0 + (i % 7) as f64 * 3.0,
                "lane_offset_m": if i % 2 == 0 { 1.75 } else { -1.75 },
                "travel": if i % 2 == 0 { "increasing_chainage" } else { "decreasing_chainage" },
            })
        })
        .collect();
    serde_json::json!({ "vehicles": vehicles })
}

/// Submits [`study_500`] to `s`; its job id.
pub fn submit_study_500(c: &Client, s: &Server) -> String {
    let r = c
        .post(s.url("/v1/studies"))
        .json(&study_500())
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let job: Value = r.json().unwrap();
    assert_eq!(job["runs_total"], 500);
    job["id"].as_str().unwrap().to_owned()
}

/// The crash tests' study: 2 vehicles x 25 speeds x 10 origins = 500 whole runs of 12 s
/// on the bundled example (about a second of work per 100 runs on the scalar solver).
pub fn study_500() -> Value {
    serde_json::json!({
        "fields": ["example"],
        "sweeps": [{
            "vehicles": ["car", "bus"],
            "speeds_m_s": {"from": 0, "to": 24, "step": 1},
            "origins": {"chainages_m": [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]},
        }],
        "duration_s": 12,
        "measures": "whole_run",
    })
}
