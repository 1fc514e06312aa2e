//! Visual regression: every plot the service and the command line draw, rendered to PNG
//! from real results and compared with a committed reference image (tests/plots/*.png).
//!
//! Tolerance: a pixel differs when a channel differs by more than 64 of 255, and an
//! image passes when at most 0.3 % of its pixels differ. Anti-aliasing and rounding on
//! another CPU move the edges of lines by a fraction of a pixel (a few levels, rarely a
//! whole edge pixel); a moved legend, a changed tick label, a missing line or panel
//! changes thousands of pixels. Run with `QUAKEDRIVE_UPDATE_PLOTS=1` to write the
//! references after an intended change (and look at them); a failing comparison leaves
//! the image and a diff in target/test-artifacts/plots/.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{client, get_json, Backend, Db, Server};
use resvg::tiny_skia::Pixmap;
use serde_json::{json, Value};

const CHANNEL_TOLERANCE: u8 = 64;
const PIXEL_FRACTION: f64 = 0.003;

fn references() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/plots")
}

fn artifacts() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/test-artifacts/plots");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Compares `png` with the reference `name`; with `QUAKEDRIVE_UPDATE_PLOTS` set, writes it.
fn check_image(name: &str, png: &[u8]) {
    let reference = references().join(name);
    std::fs::write(artifacts().join(name), png).unwrap();
    if std::env::var_os("QUAKEDRIVE_UPDATE_PLOTS").is_some() {
        std::fs::create_dir_all(references()).unwrap();
        std::fs::write(&reference, png).unwrap();
        return;
    }
    let expected = Pixmap::load_png(&reference).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (write it with QUAKEDRIVE_UPDATE_PLOTS=1)",
            reference.display()
        )
    });
    let actual = Pixmap::decode_png(png).unwrap();
    assert_eq!(
        (actual.width(), actual.height()),
        (expected.width(), expected.height()),
        "{name}: the size changed (see {})",
        artifacts().join(name).display()
    );
    let mut diff = Pixmap::new(actual.width(), actual.height()).unwrap();
    let mut differing = 0usize;
    for ((a, e), d) in actual
        .pixels()
        .iter()
        .zip(expected.pixels())
        .zip(diff.pixels_mut())
    {
        let far = [
            a.red().abs_diff(e.red()),
            a.green().abs_diff(e.green()),
            a.blue().abs_diff(e.blue()),
            a.alpha().abs_diff(e.alpha()),
        ]
        .into_iter()
        .any(|c| c > CHANNEL_TOLERANCE);
        if far {
            differing += 1;
            *d = resvg::tiny_skia::PremultipliedColorU8::from_rgba(255, 0, 0, 255).unwrap();
        }
    }
    let fraction = differing as f64 / actual.pixels().len() as f64;
    if fraction > PIXEL_FRACTION {
        let at = artifacts().join(format!("diff-{name}"));
        diff.save_png(&at).unwrap();
        panic!(
            "{name}: {:.2} % of the pixels differ from the reference (at most {:.2} %); the diff is {}",
            100.0 * fraction,
            100.0 * PIXEL_FRACTION,
            at.display()
        );
    }
}

#[test]
fn the_command_lines_study_plots_match_their_reference_images() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("study.json");
    // The paper's Fig. 6 sweeps on the bundled example, and a PGA sweep of three vehicles
    // from three origins (nine curves: small multiples) with its fragility.
    std::fs::write(
        &study,
        json!({
            "sweeps": [
                {"vehicles": ["car", "bus", "truck"], "speeds_m_s": {"from": 0, "to": 30, "step": 3}},
                {"vehicles": ["car", "bus", "truck"], "origins": {"nodes": [1, 10, 20, 30, 40, 50, 60, 70, 80, 91]}},
                {"vehicles": ["car", "bus", "truck"], "origins": {"chainages_m": [0, 150, 300]},
                 "pga": {"targets_m_s2": [1, 2, 3, 4, 6, 8, 10]}}
            ],
            "duration_s": 15.0,
            "lane_width_m": 3.0
        })
        .to_string(),
    )
    .unwrap();
    let plots = dir.path().join("plots");
    let out = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .args(["study", study.to_str().unwrap(), "--out"])
        .arg(dir.path().join("answer.json"))
        .arg("--svg-dir")
        .arg(&plots)
        .arg("--png")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in ["speed", "origin", "pga", "risk-map", "fragility"] {
        let png = std::fs::read(plots.join(format!("{name}.png")))
            .unwrap_or_else(|e| panic!("{name}.png: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{name}");
        check_image(&format!("study-{name}.png"), &png);
    }
}

#[test]
fn a_risk_map_on_the_embedded_viaduct_marks_its_piers_and_abutments() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("study.json");
    let origins: Vec<f64> = (0..=13).map(|k| 100.0 * k as f64).collect();
    std::fs::write(
        &study,
        json!({"fields": ["viaduct"],
               "sweeps": [{"vehicles": ["car", "bus", "truck"], "origins": {"chainages_m": origins}}]})
        .to_string(),
    )
    .unwrap();
    let plots = dir.path().join("plots");
    for format in [None, Some("--png")] {
        let out = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
            .args(["study", study.to_str().unwrap(), "--out"])
            .arg(dir.path().join("answer.json"))
            .arg("--plot-dir")
            .arg(&plots)
            .args(format)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let svg = std::fs::read_to_string(plots.join("risk-map.svg")).unwrap();
    for name in ["A1", "P1", "P13", "A2"] {
        assert!(
            svg.contains(&format!(">{name}</text>")),
            "{name} not marked"
        );
    }
    check_image(
        "viaduct-risk-map.png",
        &std::fs::read(plots.join("risk-map.png")).unwrap(),
    );
}

fn wait_done(c: &reqwest::blocking::Client, s: &Server, path: &str) {
    let start = Instant::now();
    loop {
        let state = get_json(c, s, path)["state"].clone();
        if state == "succeeded" {
            return;
        }
        assert!(
            state != "failed" && start.elapsed() < Duration::from_secs(120),
            "{path}: {state}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_runs_history_plot_is_served_as_svg_and_png_with_its_window_and_lane_limit() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    let body = json!({"field": "example", "lane_width_m": 3.0,
                      "vehicles": [{"label": "coach 7", "vehicle": "bus", "speed_m_s": 20.0}],
                      "history": {"decimation": 4}});
    let r = c.post(s.url("/v1/simulations")).json(&body).send().unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    wait_done(&c, &s, &format!("/v1/simulations/{id}"));

    let svg = c
        .get(s.url(&format!("/v1/simulations/{id}/runs/0/history.svg")))
        .send()
        .unwrap();
    assert_eq!(svg.headers()["content-type"], "image/svg+xml");
    let svg = svg.text().unwrap();
    // The default channels: the paper's Figs. 3-4 and the lateral displacement, in two
    // panels by unit, the window shaded, the lane limit drawn; titled with the run's
    // label and vehicle, never a file name.
    assert_eq!(svg.matches("class=\"panel\"").count(), 2, "{svg}");
    for words in [
        "felt excitation Y (across the deck)",
        "lateral displacement (to the lane centre)",
        "lane limit ±0.25 m",
        "summary window",
        "coach 7: bus at 20 m/s",
        "acceleration [m/s²]",
    ] {
        assert!(svg.contains(words), "{words} missing");
    }

    let png = c
        .get(s.url(&format!("/v1/simulations/{id}/runs/0/history.png")))
        .send()
        .unwrap();
    assert_eq!(png.headers()["content-type"], "image/png");
    check_image("history.png", &png.bytes().unwrap());

    // The same by content negotiation; channels chosen group by unit (loads in kN).
    let by_accept = c
        .get(s.url(&format!(
            "/v1/simulations/{id}/runs/0/history?channels=normal_load_fl_n,normal_load_rr_n,roll_rad,lat_disp_rel_m"
        )))
        .header("accept", "image/png")
        .send()
        .unwrap();
    assert_eq!(by_accept.status().as_u16(), 200);
    assert_eq!(by_accept.headers()["content-type"], "image/png");
    check_image("history-loads.png", &by_accept.bytes().unwrap());
}

#[test]
fn a_studys_plots_are_served_as_svg_png_and_by_accept() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    let body = json!({"sweeps": [{"vehicles": ["bus", "truck"], "speeds_m_s": [20.0],
                                  "origins": {"nodes": [10, 46, 80]},
                                  "pga": {"targets_m_s2": [1.0, 3.0, 5.0, 7.0, 9.0]}}],
                      "duration_s": 15.0, "lane_width_m": 3.0});
    let r = c.post(s.url("/v1/studies")).json(&body).send().unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    wait_done(&c, &s, &format!("/v1/studies/{id}"));
    for (path, accept, media) in [
        ("pga.svg", "*/*", "image/svg+xml"),
        ("pga.png", "*/*", "image/png"),
        ("pga", "image/png", "image/png"),
        ("pga", "image/svg+xml,image/png", "image/svg+xml"),
        ("fragility.png", "*/*", "image/png"),
    ] {
        let r = c
            .get(s.url(&format!("/v1/studies/{id}/plots/{path}")))
            .header("accept", accept)
            .send()
            .unwrap();
        assert_eq!(r.status().as_u16(), 200, "{path}");
        assert_eq!(r.headers()["content-type"], media, "{path} {accept}");
    }
    let png = c
        .get(s.url(&format!("/v1/studies/{id}/plots/fragility.png")))
        .send()
        .unwrap()
        .bytes()
        .unwrap();
    check_image("study-api-fragility.png", &png);
    let r = c
        .get(s.url(&format!("/v1/studies/{id}/plots/speed.gif")))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
    let problem: Value = r.json().unwrap();
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("speed, origin, pga, risk-map or fragility"),
        "{problem}"
    );
}

#[test]
fn an_events_risk_map_of_a_bridge_marks_its_vehicles_and_supports() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &[]);
    let c = client();
    // 300 vehicles along the embedded viaduct (in service from the first start).
    let r = c
        .put(s.url("/v1/bridges/example-viaduct/traffic"))
        .json(&common::traffic(300))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let id = common::post_event(
        &c,
        &s,
        &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T05:46:52+09:00"}),
    );
    let start = Instant::now();
    while get_json(&c, &s, format!("/v1/events/{id}"))["event"]["state"] != "succeeded" {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "event {id} not assessed"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let outcome = get_json(&c, &s, format!("/v1/events/{id}/bridges/example-viaduct"));
    let on_deck = outcome["vehicles"].as_array().unwrap().len();

    let svg = c
        .get(s.url(&format!(
            "/v1/events/{id}/bridges/example-viaduct/risk-map.svg"
        )))
        .send()
        .unwrap();
    assert_eq!(svg.status().as_u16(), 200);
    assert_eq!(svg.headers()["content-type"], "image/svg+xml");
    let svg = svg.text().unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    // One marker per vehicle on the deck in the window, inside the `points` group.
    let markers = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("points"))
        .flat_map(|g| g.children().filter(|n| n.is_element()))
        .count();
    assert_eq!(markers, on_deck, "one marker per ranked vehicle");
    for words in ["A1", "P9", "A2", "lane limit", "advice", "car (", "truck ("] {
        assert!(svg.contains(words), "{words} missing");
    }
    let png = c
        .get(s.url(&format!("/v1/events/{id}/bridges/example-viaduct/risk-map")))
        .header("accept", "image/png")
        .send()
        .unwrap();
    assert_eq!(png.headers()["content-type"], "image/png");
    check_image("event-risk-map.png", &png.bytes().unwrap());
    let r = c
        .get(s.url(&format!(
            "/v1/events/{id}/bridges/example-viaduct/speed.svg"
        )))
        .send()
        .unwrap();
    assert_eq!(r.status().as_u16(), 404);
}
