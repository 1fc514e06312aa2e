//! The operator's dashboard in a real headless Chromium, driven over the DevTools
//! protocol: the page loads without console errors, shows a seeded bridge's advice and
//! its risk map (whose legend hides no plotted point), updates when a new event is
//! posted, asks for a key where keys are required; a screenshot is kept as an artefact
//! (`target/test-artifacts/dashboard.png`; `QUAKEDRIVE_UPDATE_SCREENSHOT=1` also writes
//! the README's `docs/images/dashboard.png`).
//!
//! Needs Chromium (`chromium` on the PATH, or `QUAKEDRIVE_CHROMIUM`); skips without it,
//! except where `CI` is set (`.ci/run` installs Debian's package).

mod common;

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine;
use common::{client, create_key_of, get_json, Backend, Db, Server};
use serde_json::{json, Value};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

fn chromium() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("QUAKEDRIVE_CHROMIUM") {
        return Some(PathBuf::from(path));
    }
    let path = std::env::var_os("PATH")?;
    [
        "chromium",
        "chromium-browser",
        "google-chrome",
        "google-chrome-stable",
    ]
    .iter()
    .flat_map(|name| std::env::split_paths(&path).map(move |dir| dir.join(name)))
    .find(|p| p.is_file())
}

/// A headless Chromium with one page, over the DevTools protocol.
struct Browser {
    child: Child,
    page: WebSocket<MaybeTlsStream<TcpStream>>,
    next_id: u64,
    /// Console errors, uncaught exceptions and failed loads, as the page reported them.
    errors: Vec<String>,
    _profile: tempfile::TempDir,
}

impl Browser {
    fn launch(binary: &PathBuf) -> Browser {
        let profile = tempfile::tempdir().unwrap();
        let mut child = Command::new(binary)
            .args([
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-dev-shm-usage",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-extensions",
                "--remote-debugging-port=0",
                "--window-size=1280,1500",
                "--hide-scrollbars",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("chromium starts");
        // "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/ID"
        let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
        let port = loop {
            let line = lines
                .next()
                .expect("chromium printed its DevTools address")
                .unwrap();
            if let Some(url) = line.strip_prefix("DevTools listening on ") {
                let rest = url.trim().trim_start_matches("ws://127.0.0.1:");
                break rest.split('/').next().unwrap().parse::<u16>().unwrap();
            }
        };
        // Keep draining its log so that it never blocks on a full pipe.
        std::thread::spawn(move || for _ in lines {});
        let targets: Value = reqwest::blocking::get(format!("http://127.0.0.1:{port}/json/list"))
            .unwrap()
            .json()
            .unwrap();
        let url = targets
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["type"] == "page")
            .and_then(|t| t["webSocketDebuggerUrl"].as_str())
            .expect("a page target")
            .to_owned();
        let (page, _) = tungstenite::connect(url).unwrap();
        let mut b = Browser {
            child,
            page,
            next_id: 0,
            errors: Vec::new(),
            _profile: profile,
        };
        for method in ["Runtime.enable", "Log.enable", "Page.enable"] {
            b.call(method, json!({}));
        }
        b
    }

    /// Sends one command and reads until its answer, noting the errors reported meanwhile.
    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let text = json!({"id": id, "method": method, "params": params}).to_string();
        self.page.send(Message::text(text)).unwrap();
        loop {
            let Message::Text(text) = self.page.read().unwrap() else {
                continue;
            };
            let m: Value = serde_json::from_str(text.as_str()).unwrap();
            if m["id"] == id {
                assert!(m["error"].is_null(), "{method}: {m}");
                return m["result"].clone();
            }
            self.note(&m);
        }
    }

    fn note(&mut self, m: &Value) {
        let p = &m["params"];
        match m["method"].as_str() {
            Some("Runtime.consoleAPICalled") if p["type"] == "error" => {
                let args: Vec<String> = p["args"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|a| a["value"].to_string())
                    .collect();
                self.errors
                    .push(format!("console.error: {}", args.join(" ")));
            }
            Some("Runtime.exceptionThrown") => self
                .errors
                .push(format!("exception: {}", p["exceptionDetails"])),
            Some("Log.entryAdded") if p["entry"]["level"] == "error" => {
                self.errors.push(format!("log: {}", p["entry"]["text"]))
            }
            _ => {}
        }
    }

    /// The value of a JavaScript expression in the page.
    fn eval(&mut self, expression: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expression, "returnByValue": true, "awaitPromise": true}),
        );
        assert!(
            r["exceptionDetails"].is_null(),
            "{expression}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    /// Waits until `expression` is true in the page.
    fn wait_for(&mut self, what: &str, expression: &str, limit: Duration) {
        let start = Instant::now();
        // False while the page is not there yet (a null in the expression).
        let guarded =
            format!("(() => {{ try {{ return {expression}; }} catch (_) {{ return false; }} }})()");
        while self.eval(&guarded) != Value::Bool(true) {
            if start.elapsed() > limit {
                let page = self.eval("document.body?.innerText ?? ''");
                panic!(
                    "{what}: not so within {limit:?}; errors {:?}; the page: {page}",
                    self.errors
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn navigate(&mut self, url: &str) {
        self.call("Page.navigate", json!({ "url": url }));
    }

    fn screenshot(&mut self) -> Vec<u8> {
        let r = self.call(
            "Page.captureScreenshot",
            json!({"format": "png", "captureBeyondViewport": true}),
        );
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().unwrap())
            .unwrap()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn browser_or_skip() -> Option<Browser> {
    match chromium() {
        Some(binary) => Some(Browser::launch(&binary)),
        None if std::env::var_os("CI").is_some() => {
            panic!(
                "CI requires Chromium for the dashboard test (.ci/run installs Debian's chromium)"
            )
        }
        None => {
            eprintln!("skipped: no Chromium on the PATH (install Debian's chromium, or set QUAKEDRIVE_CHROMIUM)");
            None
        }
    }
}

fn post_event(c: &reqwest::blocking::Client, s: &Server, origin_time: &str) -> String {
    let r = c
        .post(s.url("/v1/events"))
        .json(&json!({"ground_motions": ["example-viaduct-record"], "origin_time": origin_time}))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned()
}

fn wait_delivered(c: &reqwest::blocking::Client, s: &Server, id: &str) -> Value {
    let start = Instant::now();
    loop {
        let e = get_json(c, s, format!("/v1/events/{id}"));
        if e["delivered"] == true {
            return e;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{e}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The traffic of the seeded bridge: 90 vehicles along the viaduct, both directions.
fn traffic() -> Value {
    let classes = ["car", "bus", "truck"];
    let vehicles: Vec<Value> = (0..90)
        .map(|i| {
            json!({
                "label": format!("KX-{i:03}"),
                "vehicle": classes[i % 3],
                "chainage_m": 15.0 + 1300.0 * i as f64 / 90.0,
                "speed_m_s": 14.0 + (i % 5) as f64 * 3.0,
                "lane_offset_m": if i % 2 == 0 { 1.75 } else { -1.75 },
                "travel": if i % 2 == 0 { "increasing_chainage" } else { "decreasing_chainage" },
            })
        })
        .collect();
    json!({ "vehicles": vehicles })
}

#[test]
fn an_operator_sees_the_advice_the_risk_map_and_new_events_live() {
    let Some(mut browser) = browser_or_skip() else {
        return;
    };
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    let r = c
        .put(s.url("/v1/bridges/example-viaduct/traffic"))
        .json(&traffic())
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let first = post_event(&c, &s, "2026-12-18T05:46:52+09:00");
    wait_delivered(&c, &s, &first);
    let status = get_json(&c, &s, "/v1/bridges/example-viaduct/status");
    let level = status["level"].as_str().unwrap().to_owned();
    let outcome = get_json(
        &c,
        &s,
        format!("/v1/events/{first}/bridges/example-viaduct"),
    );
    let sections = outcome["sections"].as_array().unwrap().len();
    let on_deck = outcome["vehicles"].as_array().unwrap().len();
    assert!(on_deck > 0, "{outcome}");

    browser.navigate(&s.url("/dashboard"));
    let limit = Duration::from_secs(20);
    browser.wait_for(
        "the seeded bridge's advice",
        &format!(
            "document.querySelector('#bridges tr[data-bridge=\"example-viaduct\"] .level')?.dataset.level === '{level}'"
        ),
        limit,
    );
    browser.wait_for(
        "the risk map of the latest event",
        &format!("document.querySelectorAll('#riskmap svg [data-section]').length === {sections}"),
        limit,
    );
    browser.wait_for(
        "the vehicles at risk",
        &format!(
            "document.querySelectorAll('#vehicles tbody tr').length === {}",
            on_deck.min(20)
        ),
        limit,
    );
    let supports =
        browser.eval("document.querySelectorAll('#riskmap svg line[data-support]').length");
    assert_eq!(supports, json!(19), "A1, P1 to P17, A2 marked");
    // The ranking is the API's: the first row is its smallest margin.
    let first_label = browser.eval("document.querySelector('#vehicles tbody tr').dataset.label");
    assert_eq!(first_label, outcome["vehicles"][0]["label"]);
    let points = browser.eval("document.querySelectorAll('#riskmap .points > *').length");
    assert_eq!(points, json!(on_deck));
    // No legend entry covers a plotted point (boxes in the SVG's own coordinates).
    let overlaps = browser.eval(
        "(() => {
            const boxes = (sel) => [...document.querySelectorAll(sel)].map((n) => n.getBBox());
            const hit = (a, b) => a.x < b.x + b.width && b.x < a.x + a.width && a.y < b.y + b.height && b.y < a.y + a.height;
            const legend = boxes('#riskmap .legend > *');
            return boxes('#riskmap .points > *').filter((p) => legend.some((l) => hit(p, l))).length;
        })()",
    );
    assert_eq!(overlaps, json!(0), "legend entries cover plotted points");
    browser.wait_for(
        "the event stream connected",
        "document.getElementById('live').textContent === 'live'",
        limit,
    );

    // A new event appears on its own (the stream), and is shown.
    let second = post_event(&c, &s, "2026-12-18T07:10:00+09:00");
    browser.wait_for(
        "the new event listed",
        &format!("document.querySelector('#events li[data-event=\"{second}\"]') !== null"),
        limit,
    );
    wait_delivered(&c, &s, &second);
    browser.wait_for(
        "the new event shown once assessed",
        &format!(
            "document.querySelector('#events li.selected')?.dataset.event === '{second}' && \
             document.getElementById('event-title').textContent.startsWith('2026-12-17 22:10:00')"
        ),
        limit,
    );

    let png = browser.screenshot();
    assert!(png.starts_with(b"\x89PNG"));
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("../test-artifacts");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("dashboard.png"), &png).unwrap();
    if std::env::var_os("QUAKEDRIVE_UPDATE_SCREENSHOT").is_some() {
        let docs = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/images");
        std::fs::create_dir_all(&docs).unwrap();
        std::fs::write(docs.join("dashboard.png"), &png).unwrap();
    }
    assert!(
        browser.errors.is_empty(),
        "the page reported errors: {:#?}",
        browser.errors
    );
    s.kill();
}

#[test]
fn the_dashboard_asks_for_a_key_where_keys_are_required() {
    let Some(mut browser) = browser_or_skip() else {
        return;
    };
    let db = Db::new(Backend::Sqlite).unwrap();
    let key = create_key_of(&db, "ops", "control room");
    let s = Server::start_with_keys(&db, &[]);
    browser.navigate(&s.url("/dashboard"));
    let limit = Duration::from_secs(20);
    browser.wait_for(
        "the key form",
        "document.getElementById('key-form').hidden === false",
        limit,
    );
    browser.eval(&format!(
        "document.getElementById('key').value = '{key}'; \
         document.getElementById('key-form').requestSubmit(); true"
    ));
    // This tenant has no bridge in service: the page says so, and how to put one.
    browser.wait_for(
        "the tenant's (empty) bridges",
        "document.getElementById('key-form').hidden && !document.getElementById('bridges-empty').hidden",
        limit,
    );
    browser.wait_for(
        "the event stream connected with the key's token",
        "document.getElementById('live').textContent === 'live'",
        limit,
    );
    // The 401 before the key was given is the only error.
    let others: Vec<&String> = browser
        .errors
        .iter()
        .filter(|e| !e.contains("401"))
        .collect();
    assert!(others.is_empty(), "{others:#?}");
    s.kill();
}
