//! The API contract as a stranger meets it: a Python client generated from the committed
//! `openapi/openapi.json` by openapi-python-client runs the README tour unmodified, and
//! schemathesis checks every operation's answers against the document on both engines.
//!
//! The tools come from PyPI into a virtual environment under the target directory
//! (made once, kept between runs; versions pinned in tests/contract/requirements.txt).
//! Where Python or the registry is missing the tests say so and skip, unless `CI` is
//! set: there they are required.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::{create_key, create_key_of, tour_files, Backend, Db, Server};
use serde_json::{json, Value};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The virtual environment with the pinned tools, or why there is none.
fn tools() -> Result<&'static Path, &'static str> {
    static VENV: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    VENV.get_or_init(make_venv)
        .as_ref()
        .map(PathBuf::as_path)
        .map_err(String::as_str)
}

fn make_venv() -> Result<PathBuf, String> {
    let requirements = Path::new(ROOT).join("tests/contract/requirements.txt");
    let pinned = std::fs::read_to_string(&requirements).map_err(|e| e.to_string())?;
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("contract-venv");
    let stamp = venv.join("requirements.txt");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(pinned.as_str()) {
        return Ok(venv);
    }
    let _ = std::fs::remove_dir_all(&venv);
    let python = ["python3", "python"]
        .into_iter()
        .find(|p| {
            Command::new(p)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
        .ok_or("no python3 on PATH")?;
    let made = Command::new(python)
        .args(["-m", "venv"])
        .arg(&venv)
        .output()
        .map_err(|e| e.to_string())?;
    if !made.status.success() {
        return Err(format!(
            "python3 -m venv failed: {}",
            String::from_utf8_lossy(&made.stderr)
        ));
    }
    let installed = Command::new(venv.join("bin/pip"))
        .args(["install", "--quiet", "--disable-pip-version-check", "-r"])
        .arg(&requirements)
        .output()
        .map_err(|e| e.to_string())?;
    if !installed.status.success() {
        return Err(format!(
            "pip install -r tests/contract/requirements.txt failed (no registry?): {}",
            String::from_utf8_lossy(&installed.stderr)
        ));
    }
    std::fs::write(&stamp, pinned).map_err(|e| e.to_string())?;
    Ok(venv)
}

/// The tools, or `None` after saying why (a failure when `CI` is set).
fn tools_or_skip(test: &str) -> Option<&'static Path> {
    match tools() {
        Ok(venv) => Some(venv),
        Err(why) if std::env::var_os("CI").is_some() => {
            panic!("{test}: the contract tools are required in CI, but: {why}")
        }
        Err(why) => {
            eprintln!("skipped {test}: {why}");
            None
        }
    }
}

/// Runs a tool of the environment (its `bin` first on PATH, so the generator finds
/// ruff); panics with its output unless it succeeds.
fn run_tool(venv: &Path, tool: &str, args: &[&str], env: &[(&str, &str)]) -> String {
    let path = format!(
        "{}:{}",
        venv.join("bin").display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = Command::new(venv.join("bin").join(tool))
        .args(args)
        .envs(env.iter().copied())
        .env("PATH", path)
        .current_dir(ROOT)
        .output()
        .unwrap_or_else(|e| panic!("{tool}: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{tool} {args:?} failed:\n{text}");
    text
}

/// Generates the Python client from the committed document into `dir`, with no
/// warning, and checks that every module of it imports.
fn generate_client(venv: &Path, dir: &Path) {
    let package = dir.join("quakedrive_client");
    let out = run_tool(
        venv,
        "openapi-python-client",
        &[
            "generate",
            "--path",
            "openapi/openapi.json",
            "--config",
            "openapi/python-client.yml",
            "--meta",
            "none",
            "--overwrite",
            "--fail-on-warning",
            "--output-path",
            package.to_str().unwrap(),
        ],
        &[],
    );
    assert!(
        !out.to_lowercase().contains("warning"),
        "the generator warned:\n{out}"
    );
    let import_all = "import importlib, pkgutil, sys\n\
        sys.path.insert(0, sys.argv[1])\n\
        p = importlib.import_module('quakedrive_client')\n\
        names = [m.name for m in pkgutil.walk_packages(p.__path__, 'quakedrive_client.')]\n\
        [importlib.import_module(n) for n in names]\n\
        print(len(names), 'modules')\n";
    let out = run_tool(
        venv,
        "python",
        &["-c", import_all, dir.to_str().unwrap()],
        &[],
    );
    let modules: usize = out.split_whitespace().next().unwrap().parse().unwrap();
    assert!(modules > 80, "{out}");
}

#[test]
fn a_generated_python_client_runs_the_readme_tour_unmodified() {
    let test = "a_generated_python_client_runs_the_readme_tour_unmodified";
    let Some(venv) = tools_or_skip(test) else {
        return;
    };
    let db = Db::new(Backend::Sqlite).unwrap();
    let client_dir = db.path().join("client");
    generate_client(venv, &client_dir);
    let files = db.path().join("files");
    std::fs::create_dir_all(&files).unwrap();
    let (at2, nodes, [x, y, z]) = tour_files();
    for (name, text) in [
        ("RSN6_IMPVALL.I_I-ELC180.AT2", at2),
        ("nodes.csv", nodes),
        ("deck_accel_X.out", x),
        ("deck_accel_Y.out", y),
        ("deck_accel_Z.out", z),
    ] {
        std::fs::write(files.join(name), text).unwrap();
    }
    let key = create_key(&db, "tour");
    // The tour's webhook receiver listens on loopback.
    let s = Server::start_with_keys(&db, &["--webhook-allow-cidr", "127.0.0.1/32"]);
    let out = Command::new(venv.join("bin/python"))
        .arg(Path::new(ROOT).join("tests/contract/tour.py"))
        .env("PYTHONPATH", &client_dir)
        .env("QUAKEDRIVE_URL", &s.base)
        .env("QUAKEDRIVE_KEY", &key)
        .env("QUAKEDRIVE_FILES", &files)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "the tour failed:\n{text}\nserver log:\n{}",
        db.server_log()
    );
    assert!(text.contains("tour: done"), "{text}");
    assert!(text.contains("its speed sweep: "), "{text}");
}

/// schemathesis over every operation but the event streams (they end only with their
/// job): examples, coverage and fuzzing phases, bounded in examples and time, with the
/// response checks. 503 is the documented answer to load beyond the limits, so it is an
/// expected status, not a server error (tests/contract/schemathesis.toml).
fn schemathesis_finds_no_server_error_and_no_violation(backend: Backend) {
    let test = "schemathesis_finds_no_server_error_and_no_violation";
    let Some(venv) = tools_or_skip(test) else {
        return;
    };
    let Some(db) = Db::new(backend) else { return };
    // The key's tenant owns the embedded default, so its ids answer (the config names
    // them), and the jobs below give real results, time histories and streams.
    let key = create_key_of(&db, "schemathesis", "anonymous");
    // One worker: generated studies may be large; they run beside the checks.
    let s = Server::start_with_keys(&db, &["--workers", "1"]);
    let header = format!("Authorization: Bearer {key}");
    let jobs = [
        (
            "/v1/simulations",
            json!({"field": "viaduct", "vehicles": [{"vehicle": "car", "speed_m_s": 20.0}], "history": {"decimation": 50}}),
        ),
        (
            "/v1/studies",
            json!({"fields": ["viaduct"], "sweeps": [{"vehicles": ["car"], "speeds_m_s": [10.0, 20.0, 30.0]}], "history": {"runs": [0], "decimation": 50}}),
        ),
        (
            "/v1/bridge-models/example-viaduct-modes/responses",
            json!({"ground_motion": "example-viaduct-record"}),
        ),
    ];
    let c = common::client();
    let ids: Vec<String> = jobs
        .iter()
        .map(|(path, body)| {
            let r = c
                .post(s.url(path))
                .bearer_auth(&key)
                .json(body)
                .send()
                .unwrap();
            assert_eq!(r.status().as_u16(), 202, "{path}");
            let job: Value = r.json().unwrap();
            let link = job["links"]["self"].as_str().unwrap().to_owned();
            let start = std::time::Instant::now();
            loop {
                let job: Value = c
                    .get(s.url(&link))
                    .bearer_auth(&key)
                    .send()
                    .unwrap()
                    .json()
                    .unwrap();
                if job["state"] == "succeeded" {
                    break;
                }
                assert!(
                    start.elapsed().as_secs() < 120 && job["state"] != "failed",
                    "{job}"
                );
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            job["id"].as_str().unwrap().to_owned()
        })
        .collect();
    let report = db.path().join("schemathesis");
    let config = Path::new(ROOT).join("tests/contract/schemathesis.toml");
    let out = Command::new(venv.join("bin/st"))
        .arg("--config-file")
        .arg(&config)
        .args([
            "run",
            "openapi/openapi.json",
            "--url",
            &s.base,
            "-H",
            &header,
        ])
        .arg("--report-dir")
        .arg(&report)
        .env("QD_SIMULATION", &ids[0])
        .env("QD_STUDY", &ids[1])
        .env("QD_RESPONSE_JOB", &ids[2])
        .current_dir(ROOT)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let errors: Vec<String> = db
        .server_log()
        .lines()
        .filter(|l| l.contains("ERROR"))
        .map(str::to_owned)
        .collect();
    assert!(
        out.status.success(),
        "schemathesis found failures:\n{text}\nserver errors:\n{}\nserver log (tail):\n{}",
        errors.join("\n"),
        tail(&db.server_log(), 4000)
    );
    let log = db.server_log();
    assert!(
        !log.contains("internal error"),
        "the server logged an internal error:\n{}",
        tail(&log, 4000)
    );
}

fn tail(text: &str, n: usize) -> &str {
    let mut start = text.len().saturating_sub(n);
    while !text.is_char_boundary(start) {
        start += 1;
    }
    &text[start..]
}

#[test]
fn schemathesis_on_sqlite() {
    schemathesis_finds_no_server_error_and_no_violation(Backend::Sqlite);
}

#[test]
fn schemathesis_on_postgres() {
    schemathesis_finds_no_server_error_and_no_violation(Backend::Postgres);
}
