//! A full disk, on a small tmpfs holding the embedded database: writes are answered 507
//! with a problem document (never 500), nothing is half-stored, the server starts and
//! serves reads while the disk is still full, and writes succeed once space is freed.
//!
//! Mounting a tmpfs needs root (or CAP_SYS_ADMIN); elsewhere the test skips with a
//! message, unless `CI` is set, when it fails.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{client, Server};
use reqwest::blocking::Client;
use serde_json::Value;

/// A tmpfs of `size_mib` mounted on a fresh directory, unmounted on drop.
struct Tmpfs {
    _parent: tempfile::TempDir,
    path: PathBuf,
}

impl Tmpfs {
    fn mount(size_mib: u32) -> Result<Tmpfs, String> {
        let parent = tempfile::tempdir().unwrap();
        let path = parent.path().join("disk");
        std::fs::create_dir(&path).unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size_mib}m"), "tmpfs"])
            .arg(&path)
            .output()
            .map_err(|e| format!("mount: {e}"))?;
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).trim().to_owned());
        }
        Ok(Tmpfs {
            _parent: parent,
            path,
        })
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.path).status();
    }
}

/// The server on `data` (the tmpfs), logging to `log` (elsewhere: the disk is full).
fn start(data: &Path, log_path: &Path) -> Server {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log_path)
        .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .args(["serve", "--listen", "127.0.0.1:0", "--allow-anonymous"])
        .args(["--workers", "1", "--lease-s", "3", "--data-dir"])
        .arg(data)
        .stdout(Stdio::piped())
        .stderr(log)
        .spawn()
        .unwrap();
    Server::listening(child, log_path)
}

/// A record of `seconds` at 100 Hz, in gal, noisy enough that its stored arrays do not
/// compress much (about 8 bytes stored per sample).
fn record(seconds: usize) -> String {
    let mut text = String::from("# time [s], acceleration [gal]\n");
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    for k in 0..seconds * 100 {
        let t = k as f64 * 0.01;
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let a = 80.0 * (t / 3.0).min(1.0) * (std::f64::consts::TAU * 1.1 * t).sin() + noise;
        text.push_str(&format!("{t:.2} {a:.9}\n"));
    }
    text
}

fn upload(c: &Client, s: &Server, body: &str) -> (u16, reqwest::header::HeaderMap, Value) {
    let r = c
        .post(s.url("/v1/ground-motions?units=gal"))
        .body(body.to_owned())
        .send()
        .unwrap();
    let status = r.status().as_u16();
    let headers = r.headers().clone();
    (status, headers, r.json().unwrap_or(Value::Null))
}

fn stored_records(c: &Client, s: &Server) -> usize {
    let r = c.get(s.url("/v1/ground-motions?limit=200")).send().unwrap();
    assert_eq!(r.status().as_u16(), 200);
    r.json::<Value>().unwrap()["items"]
        .as_array()
        .unwrap()
        .len()
}

/// The first column of the first row `statement` gives on the database in `data` (the
/// server stopped).
fn sql(data: &Path, statement: &str) -> String {
    common::on_postgres(async {
        use sqlx::Connection;
        let url = format!("sqlite://{}", data.join("quakedrive.sqlite").display());
        let mut conn = sqlx::SqliteConnection::connect(&url).await?;
        let row = sqlx::query(statement).fetch_one(&mut conn).await?;
        let value = sqlx::Row::try_get::<String, _>(&row, 0)
            .or_else(|_| sqlx::Row::try_get::<i64, _>(&row, 0).map(|v| v.to_string()))?;
        conn.close().await?;
        Ok(value)
    })
    .unwrap()
}

/// Fills the file system of `dir` with one file until it refuses more.
fn fill(dir: &Path) -> PathBuf {
    let path = dir.join("filler");
    let mut file = std::fs::File::create(&path).unwrap();
    for chunk in [1 << 20, 64 << 10, 4 << 10, 512] {
        let block = vec![0x5a_u8; chunk];
        while file.write_all(&block).is_ok() {}
    }
    let _ = file.flush();
    path
}

#[test]
fn a_full_disk_answers_507_and_the_server_starts_to_serve_reads() {
    let disk = match Tmpfs::mount(40) {
        Ok(disk) => disk,
        Err(e) if std::env::var_os("CI").is_some() => {
            panic!("a tmpfs is required when CI is set, but mounting one failed: {e}")
        }
        Err(e) => {
            eprintln!("skipped: cannot mount a tmpfs ({e}); run as root to test a full disk");
            return;
        }
    };
    let logs = tempfile::tempdir().unwrap();
    let log = logs.path().join("server.log");
    let data = disk.path.join("data");
    let c = client();
    let s = start(&data, &log);
    let (code, _, first) = upload(&c, &s, &record(60));
    assert_eq!(code, 201, "{first}");
    let stored_before = stored_records(&c, &s);

    let filler = fill(&disk.path);
    // Writes fit in the free pages the database still has, then fail: every answer is
    // 201 or a 507 problem document, and a 507 comes.
    let big = record(300);
    let mut accepted = 0;
    let refusal = loop {
        let (code, headers, body) = upload(&c, &s, &big);
        match code {
            201 => accepted += 1,
            507 => break (headers, body),
            _ => panic!("{code}: {body}\n{}", std::fs::read_to_string(&log).unwrap()),
        }
        assert!(accepted < 40, "the full disk was never noticed");
    };
    let (headers, body) = refusal;
    assert_eq!(headers["content-type"], "application/problem+json");
    assert_eq!(headers["retry-after"], "60");
    assert_eq!(body["status"], 507);
    assert!(
        body["detail"].as_str().unwrap().contains("disk is full"),
        "{body}"
    );
    // Reads go on, and what was refused is not there, not even in part.
    assert_eq!(stored_records(&c, &s), stored_before + accepted);
    let r = c.get(s.url("/healthz")).send().unwrap();
    assert_eq!(r.status().as_u16(), 200);

    // Killed and started again on the full disk: it starts, serves reads, refuses writes.
    s.kill();
    let s = start(&data, &log);
    assert_eq!(stored_records(&c, &s), stored_before + accepted);
    let id = first["ground_motion"]["id"].as_str().unwrap();
    let r = c
        .get(s.url(&format!("/v1/ground-motions/{id}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let (code, _, body) = upload(&c, &s, &big);
    assert_eq!(code, 507, "{body}");

    // The start's own writes fit in the pages the failed writes had taken, and SQLite
    // found the WAL's index it needs to open the database. Without either (the log
    // checkpointed into the database by a clean close, which removes the index, then
    // the disk filled again), SQLite cannot open the database for writing: the process
    // serves it read-only instead of not starting.
    s.kill();
    std::fs::remove_file(&filler).unwrap();
    sql(&data, "PRAGMA wal_checkpoint(TRUNCATE)");
    assert!(!data.join("quakedrive.sqlite-shm").exists());
    let filler = fill(&disk.path);
    let s = start(&data, &log);
    let said = std::fs::read_to_string(&log).unwrap();
    assert!(said.contains("serving it read-only"), "{said}");
    assert!(
        said.contains("the database's disk is full: serving reads"),
        "{said}"
    );
    assert_eq!(stored_records(&c, &s), stored_before + accepted);
    let r = c
        .get(s.url(&format!("/v1/ground-motions/{id}")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let (code, _, body) = upload(&c, &s, &record(60));
    assert_eq!(code, 507, "{body}");
    assert!(
        body["detail"].as_str().unwrap().contains("needs a restart"),
        "{body}"
    );

    // Space freed and restarted: writes succeed again, and the database is intact.
    std::fs::remove_file(filler).unwrap();
    s.kill();
    let s = start(&data, &log);
    let (code, _, body) = upload(&c, &s, &record(60));
    assert_eq!(code, 201, "{body}");
    assert_eq!(stored_records(&c, &s), stored_before + accepted + 1);
    // Its worker is registered again (at the start, or at a heartbeat: every second here).
    let start_wait = std::time::Instant::now();
    while c
        .get(s.url("/readyz"))
        .send()
        .unwrap()
        .json::<Value>()
        .unwrap()["workers_live"]
        != 1
    {
        assert!(
            start_wait.elapsed() < Duration::from_secs(20),
            "the worker never registered"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let one_car = serde_json::json!({"field": "example", "vehicles": [{"vehicle": "car", "speed_m_s": 20.0}]});
    let r = c
        .post(s.url("/v1/simulations"))
        .json(&one_car)
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let job: Value = r.json().unwrap();
    common::wait_for(
        &c,
        &s,
        job["id"].as_str().unwrap(),
        "succeeded",
        Duration::from_secs(60),
    );
    s.kill();
    assert_eq!(sql(&data, "PRAGMA integrity_check"), "ok");
    eprintln!("{accepted} uploads fitted after the disk filled");
}
