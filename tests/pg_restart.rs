//! PostgreSQL itself stopped mid-study, without warning (`pg_ctl stop -m immediate`, a
//! crash to the clients), and started again a few seconds later, in a cluster the test
//! owns (initdb into a temporary directory, its own port): the service says it is not
//! ready while the database is down, reconnects on its own, and the study completes
//! with every run stored exactly once.
//!
//! Needs PostgreSQL's server programs (`initdb`, `pg_ctl`: Debian's `postgresql`
//! package); as root they run as the `postgres` user. Without them the test skips with
//! a message, unless `QUAKEDRIVE_REQUIRE_POSTGRES` is set (as CI does), when it fails.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{client, Server};
use reqwest::blocking::Client;
use serde_json::{json, Value};

/// A PostgreSQL cluster of the test's own, stopped (immediately) when dropped.
struct Cluster {
    dir: tempfile::TempDir,
    bin: PathBuf,
    port: u16,
}

impl Cluster {
    fn init() -> Result<Cluster, String> {
        let bin = std::fs::read_dir("/usr/lib/postgresql")
            .map_err(|e| format!("/usr/lib/postgresql: {e}"))?
            .filter_map(|e| e.ok().map(|e| e.path().join("bin")))
            .filter(|b| b.join("initdb").exists())
            .max()
            .ok_or("no initdb under /usr/lib/postgresql/*/bin")?;
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        if is_root() {
            let chown = Command::new("chown")
                .args(["-R", "postgres"])
                .arg(dir.path())
                .status()
                .map_err(|e| e.to_string())?;
            if !chown.success() {
                return Err("chown to postgres failed".into());
            }
        }
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| e.to_string())?
            .port();
        let cluster = Cluster { dir, bin, port };
        let data = cluster.data();
        cluster.run(
            "initdb",
            &["-D", &data, "-A", "trust", "-U", "postgres", "--no-sync"],
        )?;
        cluster.start()?;
        Ok(cluster)
    }

    fn data(&self) -> String {
        self.dir.path().join("data").display().to_string()
    }

    /// Runs one of PostgreSQL's programs (as `postgres` when we are root).
    fn run(&self, program: &str, args: &[&str]) -> Result<(), String> {
        let path = self.bin.join(program);
        let mut command = if is_root() {
            let mut c = Command::new("runuser");
            c.args(["-u", "postgres", "--"]).arg(&path);
            c
        } else {
            Command::new(&path)
        };
        let out = command
            .args(args)
            .stdin(Stdio::null())
            .output()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if !out.status.success() {
            return Err(format!(
                "{program} {args:?}: {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        Ok(())
    }

    fn start(&self) -> Result<(), String> {
        let options = format!(
            "-p {} -k {} -c listen_addresses=127.0.0.1 -c fsync=off",
            self.port,
            self.dir.path().display()
        );
        let log = self.dir.path().join("postgres.log").display().to_string();
        self.run(
            "pg_ctl",
            &[
                "-D",
                &self.data(),
                "-o",
                &options,
                "-l",
                &log,
                "-w",
                "start",
            ],
        )
    }

    /// Stops the server at once: its clients' connections are cut, nothing is shut
    /// down cleanly (the WAL is replayed at the next start).
    fn crash(&self) {
        self.run(
            "pg_ctl",
            &["-D", &self.data(), "-m", "immediate", "-w", "stop"],
        )
        .expect("pg_ctl stop");
    }

    fn url(&self) -> String {
        format!("postgres://postgres@127.0.0.1:{}/postgres", self.port)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let data = self.data();
        let _ = self.run("pg_ctl", &["-D", &data, "-m", "immediate", "stop"]);
    }
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

fn start_server(url: &str, data: &Path) -> Server {
    let log = data.join("server.log");
    let child = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .args(["serve", "--listen", "127.0.0.1:0", "--allow-anonymous"])
        .args(["--database-url", url, "--data-dir"])
        .arg(data)
        .args(["--workers", "2", "--lease-s", "2", "--poll-s", "0.2"])
        .args(["--shard-runs", "50", "--simd", "off"])
        .stdout(Stdio::piped())
        .stderr(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&log)
                .unwrap(),
        )
        .spawn()
        .unwrap();
    Server::listening(child, &log)
}

fn readiness(c: &Client, s: &Server) -> (u16, Value) {
    let r = c.get(s.url("/readyz")).send().unwrap();
    (r.status().as_u16(), r.json().unwrap_or(Value::Null))
}

#[test]
fn a_study_completes_through_a_crash_of_postgresql() {
    let cluster = match Cluster::init() {
        Ok(c) => c,
        Err(e) if std::env::var_os("QUAKEDRIVE_REQUIRE_POSTGRES").is_some() => {
            panic!("a PostgreSQL cluster of the test's own is required but: {e}")
        }
        Err(e) => {
            eprintln!("skipped: cannot run a PostgreSQL cluster here ({e})");
            return;
        }
    };
    let files = tempfile::tempdir().unwrap();
    let s = start_server(&cluster.url(), files.path());
    let c = client();
    // 500 whole runs in 10 shards of 50 on the scalar solver: seconds of work.
    let id = common::submit_study_500(&c, &s);
    let study = || get_study(&c, &s, &id);
    let start = Instant::now();
    while study()["runs_done"].as_i64().unwrap() < 50 {
        assert!(start.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }

    cluster.crash();
    let down = Instant::now();
    let (code, ready) = readiness(&c, &s);
    assert_eq!((code, &ready["database"]), (503, &json!(false)), "{ready}");
    assert!(
        down.elapsed() < Duration::from_secs(5),
        "readiness answered in {:?}",
        down.elapsed()
    );
    // Down for longer than a lease: the shards' leases expire meanwhile.
    std::thread::sleep(Duration::from_secs(3));
    cluster.start().unwrap();

    let start = Instant::now();
    loop {
        let (code, ready) = readiness(&c, &s);
        if code == 200 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{ready}");
        std::thread::sleep(Duration::from_millis(200));
    }
    let done = loop {
        let job = study();
        if job["state"] == "succeeded" {
            break job;
        }
        assert!(
            job["state"] != "failed" && start.elapsed() < Duration::from_secs(180),
            "{job}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(done["runs_done"], 500, "{done}");
    let page: Value = c
        .get(s.url(&format!("/v1/studies/{id}/runs?limit=500")))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let runs: Vec<i64> = page["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["run"].as_i64().unwrap())
        .collect();
    assert_eq!(runs, (0..500).collect::<Vec<_>>(), "every run once");
    let log = std::fs::read_to_string(files.path().join("server.log")).unwrap();
    eprintln!(
        "shards found missing runs at their end (commits the crash lost) and ran again: {}",
        log.matches("runs of a finished shard are missing").count()
    );
}

/// The study, retried while the database is coming back (a 5xx then is expected).
fn get_study(c: &Client, s: &Server, id: &str) -> Value {
    let start = Instant::now();
    loop {
        let r = c.get(s.url(&format!("/v1/studies/{id}"))).send().unwrap();
        if r.status().is_success() {
            return r.json().unwrap();
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{}: {}",
            r.status(),
            r.text().unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}
