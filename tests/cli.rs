//! The command line as a user runs it: the real binary, files written by the test (and
//! the shared data when present), JSON on stdout, errors on stderr.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn quakedrive(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn demo_prints_a_risk_summary() {
    let s = json(&quakedrive(&[
        "demo",
        "--vehicle",
        "bus",
        "--speed",
        "14",
        "--origin-node",
        "23",
    ]));
    assert!(
        s["max_lateral_displacement_window"]["value"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert_eq!(s["started_on_deck"], true);
    let presets = json(&quakedrive(&["presets"]));
    assert_eq!(presets.as_array().unwrap().len(), 3);
}

/// A small bridge written as files: 5 nodes over 100 m, a deck moving with twice the
/// ground motion laterally, a one-component record in gal.
fn write_case(dir: &Path) {
    let dt = 0.01;
    let n = 801;
    let ground: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            150.0 * (t / 2.0).min(1.0) * (std::f64::consts::TAU * 1.2 * t).sin()
        })
        .collect();
    let mut record = String::from("# time [s], acceleration [gal]\n");
    for (k, a) in ground.iter().enumerate() {
        record.push_str(&format!("{:.2} {a:.6}\n", k as f64 * dt));
    }
    std::fs::write(dir.join("record.txt"), record).unwrap();
    std::fs::write(
        dir.join("nodes.csv"),
        "node_id,x_m\n1,0\n2,25\n3,50\n4,75\n5,100\n",
    )
    .unwrap();
    let mut deck = String::from("time");
    for node in 1..=5 {
        deck.push_str(&format!(",{node}_y"));
    }
    deck.push('\n');
    for (k, a) in ground.iter().enumerate() {
        deck.push_str(&format!("{:.2}", k as f64 * dt));
        for node in 1..=5 {
            let shape = (std::f64::consts::PI * (node - 1) as f64 / 4.0).sin();
            deck.push_str(&format!(",{:.6}", 0.01 * a * (1.0 + shape)));
        }
        deck.push('\n');
    }
    std::fs::write(dir.join("deck.csv"), deck).unwrap();
}

#[test]
fn simulate_reads_files_and_prints_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    write_case(dir.path());
    let p = |f: &str| dir.path().join(f).display().to_string();
    let args = [
        "simulate",
        "--ground",
        &p("record.txt"),
        "--ground-units",
        "gal",
        "--bridge",
        &p("nodes.csv"),
        &p("deck.csv"),
        "--vehicle",
        "car",
        "--speed",
        "10",
        "--origin",
        "0",
        "--history-csv",
        &p("h.csv"),
        "--channels",
        "chainage_m,lat_disp_rel_m",
    ];
    let out = quakedrive(&args);
    let s = json(&out);
    assert!(s["max_lateral_displacement"]["value"].as_f64().unwrap() > 0.0);
    // 8 s at 10 m/s from chainage 0: off the 100 m deck after 10 s, so still on it.
    assert!(
        (s["final_chainage_m"].as_f64().unwrap() - 80.0).abs() < 1.0,
        "{s}"
    );
    let history = std::fs::read_to_string(p("h.csv")).unwrap();
    assert!(
        history.starts_with("t_s,chainage_m,lat_disp_rel_m\n"),
        "{}",
        &history[..60]
    );
    assert!(stderr(&out).contains("deck Y <- "), "{}", stderr(&out));
}

#[test]
fn simulate_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    write_case(dir.path());
    let p = |f: &str| dir.path().join(f).display().to_string();
    // No units anywhere: refused, not guessed.
    let out = quakedrive(&["simulate", "--ground", &p("record.txt")]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("record.txt") && stderr(&out).contains("units"),
        "{}",
        stderr(&out)
    );
    // A file that does not exist.
    let out = quakedrive(&["simulate", "--ground", &p("nothing.at2")]);
    assert!(stderr(&out).contains("nothing.at2"), "{}", stderr(&out));
    // A bad axis mapping is a usage error.
    let out = quakedrive(&["simulate", "--ground", &p("record.txt"), "--axes", "W=NS"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("X, Y or Z"), "{}", stderr(&out));
    // A bad vehicle value names the field.
    let out = quakedrive(&[
        "simulate",
        "--ground",
        &p("record.txt"),
        "--ground-units",
        "gal",
        "--speed",
        "55",
    ]);
    assert!(
        stderr(&out).contains("scenario.speed_m_s"),
        "{}",
        stderr(&out)
    );
}

/// A deck response that ends before its record is refused naming both durations;
/// `--mismatch accept` runs it to the deck data's end and says so.
#[test]
fn simulate_refuses_a_deck_response_shorter_than_its_record_unless_accepted() {
    let dir = tempfile::tempdir().unwrap();
    write_case(dir.path());
    let p = |f: &str| dir.path().join(f).display().to_string();
    let deck = std::fs::read_to_string(p("deck.csv")).unwrap();
    let cut: String = deck.lines().take(602).map(|l| format!("{l}\n")).collect();
    std::fs::write(p("deck.csv"), cut).unwrap();
    let args = |extra: &[&str]| {
        let mut a = vec![
            "simulate".to_owned(),
            "--ground".into(),
            p("record.txt"),
            "--ground-units".into(),
            "gal".into(),
            "--bridge".into(),
            p("nodes.csv"),
            p("deck.csv"),
            "--vehicle".into(),
            "car".into(),
            "--speed".into(),
            "10".into(),
            "--window-start".into(),
            "1".into(),
            "--window-end".into(),
            "6".into(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        quakedrive(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let out = run(&[]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("the deck response lasts 6 s")
            && err.contains("the ground motion 8 s")
            && err.contains("--mismatch accept"),
        "{err}"
    );
    let out = run(&["--mismatch", "accept"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("mismatch accepted"),
        "{}",
        stderr(&out)
    );
    let s = json(&out);
    assert!(
        (s["ended_at_s"].as_f64().unwrap() - 6.0).abs() < 1e-9,
        "{s}"
    );
}

#[test]
fn simulate_runs_the_papers_case_on_the_shared_bridge() {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let bridge = base.join("bridges/cable-stayed-1330");
    if !bridge.is_dir() {
        eprintln!("skipping: ../shared/data/bridges not found");
        return;
    }
    let s = |p: &Path| p.display().to_string();
    let elcentro = s(&bridge.join("ground_motion/elcentro.txt"));
    let out = quakedrive(&[
        "simulate",
        "--ground",
        &elcentro,
        "--ground-units",
        "g",
        "--axes",
        "X=#1,Y=#1,Z=0.6666667*#1",
        "--bridge",
        &s(&bridge.join("nodes.csv")),
        &s(&bridge.join("run_XYZ/deck_accel_X.out")),
        &s(&bridge.join("run_XYZ/deck_accel_Y.out")),
        &s(&bridge.join("run_XYZ/deck_accel_Z.out")),
        "--vehicle",
        "car",
        "--speed",
        "20",
        "--origin",
        "0",
    ]);
    let summary = json(&out);
    assert!(
        summary["max_lateral_displacement_window"]["value"]
            .as_f64()
            .unwrap()
            > 1e-3,
        "{summary}"
    );
    assert!(
        (summary["ground_pga"]["value"].as_f64().unwrap() - 3.1276).abs() < 2e-3,
        "{summary}"
    );
    assert!((summary["window_start_s"].as_f64().unwrap() - 2.02).abs() < 1e-9);
}

#[test]
fn motion_describes_a_record_written_by_the_test() {
    let dir = tempfile::tempdir().unwrap();
    // A 2 Hz sine of 0.3 g for 4 s, one value per line, 100 samples/s.
    let values: Vec<String> = (0..=400)
        .map(|k| {
            format!(
                "{:.8}",
                0.3 * (std::f64::consts::TAU * 2.0 * k as f64 * 0.01).sin()
            )
        })
        .collect();
    let path = dir.path().join("sine.txt");
    std::fs::write(&path, values.join("\n")).unwrap();
    let p = path.display().to_string();
    let r = json(&quakedrive(&["motion", &p, "--units", "g", "--dt", "0.01"]));
    let pga = r["pga_m_s2"].as_f64().unwrap();
    // The samples straddle the crest: the largest is at t = 0.12 s.
    let sampled_peak = 0.3 * 9.80665 * (std::f64::consts::TAU * 2.0 * 0.12).sin();
    assert!(
        (pga - sampled_peak).abs() < 1e-6 * pga,
        "{pga} vs {sampled_peak}"
    );
    // Arias intensity of a sine: pi A^2 T / (4 g).
    let arias = r["measures"]["components"][0]["arias_intensity_m_s"]
        .as_f64()
        .unwrap();
    let a = 0.3 * 9.80665;
    let expected = std::f64::consts::PI * a * a * 4.0 / (4.0 * 9.80665);
    assert!(
        (arias - expected).abs() < 1e-3 * expected,
        "{arias} vs {expected}"
    );
    assert!(
        r["jma_intensity"].is_null(),
        "one component has no JMA intensity"
    );
    // Without dt the one-column file cannot be read, and the message says so.
    let out = quakedrive(&["motion", &p, "--units", "g"]);
    assert!(
        stderr(&out).contains("sine.txt") && stderr(&out).contains("dt"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn motion_gives_the_jma_intensity_of_kobe() {
    let kobe =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/ground-motions/kobe-1995");
    if !kobe.is_dir() {
        eprintln!("skipping: ../shared/data/ground-motions not found");
        return;
    }
    let f = |n: &str| kobe.join(n).display().to_string();
    let r = json(&quakedrive(&[
        "motion",
        &f("RSN1106_KOBE_KJM000.AT2"),
        &f("RSN1106_KOBE_KJM090.AT2"),
        &f("RSN1106_KOBE_KJM-UP.AT2"),
    ]));
    // PGA from the data's README; JMA intensity and SI from pyshindo 0.3.2 on the same files.
    assert!(
        (r["pga_m_s2"].as_f64().unwrap() - 8.181).abs() < 2e-3,
        "{}",
        r["pga_m_s2"]
    );
    assert_eq!(r["jma_intensity"].as_f64(), Some(6.4));
    assert_eq!(r["jma_class"], "6+");
    let si = r["measures"]["si_horizontal_vector"]["si_cm_s"]
        .as_f64()
        .unwrap();
    assert!((si - 127.197).abs() < 0.01, "{si}");
}

#[test]
fn the_felt_excitation_is_measured_like_a_record() {
    let r = json(&quakedrive(&[
        "demo",
        "--vehicle",
        "truck",
        "--speed",
        "25",
        "--felt-measures",
    ]));
    let felt = &r["felt_intensity"];
    // Its PGA per axis is the summary's peak felt acceleration.
    for axis in 0..3 {
        let pga = felt["components"][axis]["pga_m_s2"]["value"]
            .as_f64()
            .unwrap();
        let peak = r["peak_felt_accel_m_s2"][axis]["value"].as_f64().unwrap();
        assert!(
            (pga - peak).abs() <= 1e-12 * peak,
            "axis {axis}: {pga} vs {peak}"
        );
    }
    assert!(
        felt["jma"]["reported"].as_f64().unwrap() > 4.0,
        "{}",
        felt["jma"]
    );
    assert!(r["max_lateral_displacement_window"]["value"].is_number());
}

#[test]
fn a_study_file_runs_on_files_and_matches_simulate() {
    let dir = tempfile::tempdir().unwrap();
    write_case(dir.path());
    // Paths in the study file are relative to it.
    let study = serde_json::json!({
        "fields": [{"ground": ["record.txt"], "ground_units": "gal", "axes": "Y=#1",
                    "bridge": ["nodes.csv", "deck.csv"]}],
        "sweeps": [{"vehicles": ["car", "bus"], "speeds_m_s": {"from": 0.0, "to": 10.0, "step": 5.0},
                    "origins": {"nodes": [1, 3]}}],
        "lane_width_m": 3.5,
        // The whole runs, as `simulate` gives them (a study's default is the window's).
        "measures": "whole_run"
    });
    let file = dir.path().join("study.json");
    std::fs::write(&file, study.to_string()).unwrap();
    let answer = json(&quakedrive(&["study", &file.display().to_string()]));
    let runs = answer["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2 * 3 * 2);
    assert_eq!(answer["curves"]["speed"].as_array().unwrap().len(), 4);
    assert_eq!(answer["curves"]["origin"].as_array().unwrap().len(), 6);
    // The car at 10 m/s from node 1 (chainage 0) is the `simulate` case above.
    let p = |f: &str| dir.path().join(f).display().to_string();
    let single = json(&quakedrive(&[
        "simulate",
        "--ground",
        &p("record.txt"),
        "--ground-units",
        "gal",
        "--axes",
        "Y=#1",
        "--bridge",
        &p("nodes.csv"),
        &p("deck.csv"),
        "--vehicle",
        "car",
        "--speed",
        "10",
        "--origin",
        "0",
    ]));
    let run = runs
        .iter()
        .find(|r| r["vehicle"] == "car" && r["speed_m_s"] == 10.0 && r["origin_chainage_m"] == 0.0)
        .unwrap();
    // The study's runs of one vehicle share the batch solver's lanes, which agree with
    // `simulate` (the scalar solver) to 1e-12 relative, not bit for bit (docs/model.md).
    common::assert_json_close(&run["summary"], &single);
    // Errors name the field of the file.
    std::fs::write(
        &file,
        r#"{"fields": [{"ground": ["missing.txt"]}], "paper": "fig6"}"#,
    )
    .unwrap();
    let out = quakedrive(&["study", &file.display().to_string()]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("fields[0]") && stderr(&out).contains("missing.txt"),
        "{}",
        stderr(&out)
    );
    std::fs::write(&file, r#"{"paper": "fig6", "sweep": []}"#).unwrap();
    let out = quakedrive(&["study", &file.display().to_string()]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("sweep"), "{}", stderr(&out));
}

#[test]
fn a_study_writes_its_plots() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.json");
    std::fs::write(
        &file,
        r#"{"sweeps": [{"vehicles": ["car", "truck"], "speeds_m_s": [0, 15, 30], "origins": {"nodes": [1, 40, 80]}}], "duration_s": 8}"#,
    )
    .unwrap();
    let plots = dir.path().join("plots");
    let answer = json(&quakedrive(&[
        "study",
        &file.display().to_string(),
        "--svg-dir",
        &plots.display().to_string(),
    ]));
    assert_eq!(answer["runs"].as_array().unwrap().len(), 18);
    for (name, lines, points) in [
        ("speed.svg", 6, 3),
        ("origin.svg", 6, 3),
        ("risk-map.svg", 6, 3),
    ] {
        let svg = std::fs::read_to_string(plots.join(name)).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        // The plotted lines: paths of the `points` group, one point per M or L.
        let series = doc
            .descendants()
            .filter(|n| n.has_tag_name("path") && n.attribute("class") == Some("line"))
            .filter(|n| {
                n.attribute("d")
                    .is_some_and(|d| d.matches(['M', 'L']).count() == points)
            })
            .count();
        assert_eq!(series, lines, "{name}: {series} lines");
        assert!(
            svg.contains("— bundled example</text>"),
            "{name}: the title names the field"
        );
        assert!(
            svg.contains(">truck — from 0 m") || svg.contains(">truck — 0 m/s"),
            "{name}"
        );
    }
    assert!(!plots.join("pga.svg").exists());
}

/// The embedded default rebuilt from files with the command line: the viaduct from its
/// spec (`viaduct example`), the record from its synthetic spec, the deck response by
/// modal superposition, then a car on it: the same summary, to the bit, as a study on the
/// field `"viaduct"`. A broken spec names its field.
#[test]
fn the_default_viaduct_rebuilt_from_files_gives_the_studys_answer() {
    let dir = tempfile::tempdir().unwrap();
    let p = |f: &str| dir.path().join(f).display().to_string();
    let spec = serde_json::json!({"dt_s": 0.01, "duration_s": 30.0,
        "filter": {"kind": "kanai_tajimi", "f_g_hz": 2.5, "zeta_g": 0.6},
        "envelope": {"kind": "saragoni_hart", "epsilon": 0.2, "eta": 0.05},
        "pga_m_s2": [3.0, 3.0, 2.0], "seed": 1330});
    std::fs::write(p("record_spec.json"), spec.to_string()).unwrap();
    let out = quakedrive(&["synth", &p("record_spec.json"), "--out", &p("record.json")]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = quakedrive(&[
        "viaduct",
        "example",
        "--out",
        &p("model.json"),
        "--nodes-out",
        &p("nodes.csv"),
        "--spec-out",
        &p("viaduct.json"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    // The default's spec, written out, builds the same model.
    let again = quakedrive(&["viaduct", &p("viaduct.json")]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(
        String::from_utf8_lossy(&again.stdout).trim(),
        std::fs::read_to_string(p("model.json")).unwrap().trim()
    );
    assert!(stderr(&out).contains("\"nodes\":91"), "{}", stderr(&out));
    let (record, model, nodes, deck) = (
        p("record.json"),
        p("model.json"),
        p("nodes.csv"),
        p("deck.json"),
    );
    let ground = ["--ground", &record, "--axes", "X=#1,Y=#2,Z=#3"];
    let mut args = vec!["deck-response"];
    args.extend(ground);
    args.extend(["--modes", &model, "--out", &deck]);
    let out = quakedrive(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut args = vec!["simulate"];
    args.extend(ground);
    args.extend([
        "--bridge",
        &nodes,
        &deck,
        "--vehicle",
        "car",
        "--speed",
        "20",
    ]);
    let from_files = json(&quakedrive(&args));
    // The JSON deck response holds its nodes: it needs no node table.
    let mut alone = vec!["simulate"];
    alone.extend(ground);
    alone.extend(["--bridge", &deck, "--vehicle", "car", "--speed", "20"]);
    assert_eq!(json(&quakedrive(&alone)), from_files);
    let mut table_only = vec!["simulate"];
    table_only.extend(ground);
    table_only.extend(["--bridge", &nodes]);
    let out = quakedrive(&table_only);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("alone, the file must be a JSON deck response"),
        "{}",
        stderr(&out)
    );
    let study = serde_json::json!({"fields": ["viaduct"],
        "runs": [{"vehicle": "car", "speed_m_s": 20.0, "chainage_m": 0.0}]});
    std::fs::write(p("study.json"), study.to_string()).unwrap();
    let answer = json(&quakedrive(&["study", &p("study.json")]));
    assert_eq!(
        answer["runs"][0]["measures"]["max_lateral_displacement_m"],
        from_files["max_lateral_displacement_window"]["value"],
        "{}",
        answer["runs"][0]
    );

    std::fs::write(p("bad.json"), r#"{"spans_m": [50, 50], "section": {"e_pa": 3e10, "g_pa": 1e10, "a_m2": 5, "i_y_m4": 3, "i_z_m4": 20, "j_m4": 4}, "mass_kg_m": 1e4, "supports": [{"type": "pinned"}, {"type": "roller"}]}"#).unwrap();
    let out = quakedrive(&["viaduct", &p("bad.json")]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("supports: 2 supports for 2 spans"),
        "{}",
        stderr(&out)
    );
}

/// A reader that stops early (`quakedrive openapi | head`) ends the command quietly:
/// exit 0, nothing on stderr (no panic on the closed pipe). The document is larger than
/// a pipe's buffer, so the write meets the closed pipe whatever the timing.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_quakedrive"))
        .arg("openapi")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut head = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut head).unwrap();
    // The read end is closed here (dropped with its handle).
    let out = child.wait_with_output().unwrap();
    assert!(head.starts_with(b"{"));
    assert!(out.status.success(), "{:?}: {}", out.status, stderr(&out));
    assert_eq!(stderr(&out), "");
}

/// One vehicle file format for the command line and the service: what `presets` writes
/// (a list, one picked as FILE#NAME), and the body of `POST /v1/vehicles` with a `base`.
#[test]
fn the_files_presets_writes_and_the_services_vehicle_bodies_are_vehicles() {
    let dir = tempfile::tempdir().unwrap();
    let presets = quakedrive(&["presets"]);
    assert!(presets.status.success());
    let list = dir.path().join("presets.json");
    std::fs::write(&list, &presets.stdout).unwrap();
    let run = |vehicle: &str| {
        quakedrive(&[
            "demo",
            "--vehicle",
            vehicle,
            "--speed",
            "14",
            "--duration",
            "6",
        ])
    };
    let bus = json(&run(&format!("{}#bus", list.display())));
    assert_eq!(bus, json(&run("bus")), "the listed bus is the preset");
    let out = run(list.to_str().unwrap());
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("a list of 3 vehicles (car, bus, truck): name one, as FILE#car"),
        "{}",
        stderr(&out)
    );
    let body = dir.path().join("heavy-bus.json");
    std::fs::write(
        &body,
        r#"{"name": "heavy-bus", "base": "bus", "params": {"body_mass_kg": 15000.0}}"#,
    )
    .unwrap();
    let heavy = run(body.to_str().unwrap());
    assert!(heavy.status.success(), "{}", stderr(&heavy));
    assert_ne!(json(&heavy), bus, "a heavier bus moves otherwise");
    std::fs::write(&body, r#"{"name": "x", "base": "tram", "params": {}}"#).unwrap();
    let out = run(body.to_str().unwrap());
    assert!(
        stderr(&out).contains("heavy-bus.json.base: no vehicle `tram`"),
        "{}",
        stderr(&out)
    );
}

/// The commands of the README's "Using the command line", as written (the `cargo run
/// --release --` of each line being this binary), one after the other in a fresh
/// directory: `example-files` makes every file the later ones read.
#[test]
fn every_command_of_the_readmes_command_line_section_runs_as_written() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let section = readme
        .split("## Using the command line")
        .nth(1)
        .and_then(|s| s.split("\n## ").next())
        .expect("the README has the section");
    // Shell lines of its `sh` blocks, continuations joined, comments dropped.
    let mut commands = Vec::new();
    let mut in_block = false;
    let mut pending = String::new();
    for line in section.lines() {
        if line.starts_with("```") {
            in_block = line == "```sh";
            continue;
        }
        if !in_block || line.trim_start().starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let code = line.split(" # ").next().unwrap().trim_end();
        match code.strip_suffix('\\') {
            Some(head) => pending.push_str(head),
            None => {
                pending.push_str(code);
                commands.push(std::mem::take(&mut pending));
            }
        }
    }
    assert!(commands.len() >= 12, "{commands:?}");
    let bin = env!("CARGO_BIN_EXE_quakedrive");
    let dir = tempfile::tempdir().unwrap();
    for command in &commands {
        let line = command
            .strip_prefix("cargo run --release -- ")
            .unwrap_or_else(|| panic!("not a quakedrive command: {command}"));
        let out = Command::new("sh")
            .arg("-c")
            .arg(format!("'{bin}' {line}"))
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(out.status.success(), "`{command}` failed: {}", stderr(&out));
    }
    // What the commands made.
    for made in [
        "example/EXAMPLE000.AT2",
        "example/deck_accel_Z.out",
        "presets.json",
        "fig6.json",
        "plots/speed.png",
        "plots/risk-map.png",
        "model.json",
        "deck.json",
        "run.csv",
    ] {
        assert!(dir.path().join(made).is_file(), "{made} missing");
    }
    let fig6: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("fig6.json")).unwrap())
            .unwrap();
    assert_eq!(
        fig6["runs"].as_array().unwrap().len(),
        321,
        "the paper's Fig. 6: 3 x (16 + 91) runs"
    );
    // The ranking in the service's shape: each run with its coordinates.
    let first = &fig6["ranking"]["ranking"][0];
    for key in [
        "vehicle",
        "field",
        "origin_chainage_m",
        "speed_m_s",
        "lane_offset_m",
        "travel",
        "margin_m",
    ] {
        assert!(first.get(key).is_some(), "{key} missing from {first}");
    }
    assert!(fig6["ranking"]["off_deck"].is_array() && fig6["ranking"]["exceeding"].is_array());
}

/// The example files read back as what they were written from: the record's PGA and
/// the deck response a run on them gives equal the bundled example's.
#[test]
fn the_example_files_are_the_bundled_example() {
    let dir = tempfile::tempdir().unwrap();
    let out = quakedrive(&["example-files", &dir.path().display().to_string()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 11);
    let at = |f: &str| dir.path().join(f).display().to_string();
    let motion = json(&quakedrive(&[
        "motion",
        &at("EXAMPLE000.AT2"),
        &at("EXAMPLE090.AT2"),
        &at("EXAMPLE-UP.AT2"),
    ]));
    // The example is scaled to a horizontal PGA of 3.0 m/s2; AT2 holds 8 digits in g.
    let pga = motion["pga_m_s2"].as_f64().unwrap();
    assert!((pga - 3.0).abs() < 1e-6, "{pga}");
    let from_files = json(&quakedrive(&[
        "simulate",
        "--ground",
        &at("EXAMPLE000.AT2"),
        &at("EXAMPLE090.AT2"),
        &at("EXAMPLE-UP.AT2"),
        "--axes",
        "X=#1,Y=#2,Z=#3",
        "--bridge",
        &at("nodes.csv"),
        &at("deck_accel_X.out"),
        &at("deck_accel_Y.out"),
        &at("deck_accel_Z.out"),
        "--vehicle",
        "bus",
        "--speed",
        "20",
        "--origin",
        "0",
    ]));
    let bundled = json(&quakedrive(&["demo", "--vehicle", "bus", "--speed", "20"]));
    let headline = |v: &serde_json::Value| {
        v.get("summary").unwrap_or(v)["max_lateral_displacement_window"]["value"]
            .as_f64()
            .unwrap_or_else(|| panic!("{v}"))
    };
    // 8 significant digits in the files (AT2 in g, recorder values %.6e): the headline
    // agrees to well under a millimetre.
    let (a, b) = (headline(&from_files), headline(&bundled));
    assert!((a - b).abs() < 1e-4 * b.abs().max(0.01), "{a} vs {b}");
}
