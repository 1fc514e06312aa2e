//! The modal model of the shared OpenSees cable-stayed bridge (`../shared/data/bridges/
//! cable-stayed-1330`: 400 mass-normalised modes with participation factors and Rayleigh
//! damping, shapes at the 91 deck nodes) reproduces its time-history recorder files of
//! run_XYZ (El Centro NS in X and Y, 2/3 of it in Z). Skips when the shared data are absent.
//!
//! The reference is an independent program (OpenSees, a geometrically nonlinear
//! time-history analysis with Newmark average acceleration); its README reports what its
//! own modal check reached: max error / peak 0.8 % (Y) and 1.3 % (Z) with 400 modes, and
//! 11–13 % with 200, 13–18 % with 100, 88–106 % with 30 modes.

use std::path::{Path, PathBuf};

use quakedrive::input::bridge::{read_node_table, DeckRecording};
use quakedrive::input::modal::read_modal_csv;
use quakedrive::modal::{deck_response, Integrator, ModalModel, ModalOptions};

fn shared_bridge() -> Option<PathBuf> {
    let dir =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/bridges/cable-stayed-1330");
    if dir.join("modes.csv").exists() {
        Some(dir)
    } else {
        eprintln!("skipping: ../shared/data/bridges/cable-stayed-1330 not found");
        None
    }
}

fn model(dir: &Path) -> ModalModel {
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let nodes = read_node_table(&read("nodes.csv"), "nodes.csv").unwrap();
    read_modal_csv(
        &read("modes.csv"),
        "modes.csv",
        &read("mode_shapes_deck.csv"),
        "mode_shapes_deck.csv",
        nodes,
    )
    .unwrap()
}

/// `ground_accel_D.csv`: time_s, accel_m_s2 every 0.02 s.
fn ground(dir: &Path, axis: char) -> Vec<f64> {
    std::fs::read_to_string(dir.join(format!("ground_motion/ground_accel_{axis}.csv")))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().trim().parse().unwrap())
        .collect()
}

/// The recorder file: rows of time then 91 nodes.
fn recorded(dir: &Path, axis: char) -> Vec<Vec<f64>> {
    std::fs::read_to_string(dir.join(format!("run_XYZ/deck_accel_{axis}.out")))
        .unwrap()
        .lines()
        .map(|l| {
            l.split_whitespace()
                .skip(1)
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect()
}

/// Largest |modal − recorded| over every node and step from 0.01 s on (the t = 0 row is
/// OpenSees' at-rest state), as a fraction of the recorded peak.
fn error(response: &DeckRecording, axis: usize, reference: &[Vec<f64>]) -> f64 {
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for (k, row) in reference.iter().enumerate().skip(1) {
        for (j, v) in row.iter().enumerate() {
            peak = peak.max(v.abs());
            worst = worst.max((response.accel(axis, k, j) - v).abs());
        }
    }
    worst / peak
}

#[test]
fn four_hundred_modes_reproduce_the_opensees_deck_accelerations() {
    let Some(dir) = shared_bridge() else { return };
    let model = model(&dir);
    assert_eq!((model.modes.len(), model.nodes.len()), (400, 91));
    // The README: 95 % / 95 % / 94 % of the total mass (90 180 t) in X / Y / Z.
    let total = model.total_mass_kg.unwrap();
    assert!((total / 90.18e6 - 1.0).abs() < 0.005, "{total}");
    let share = model.effective_mass_share(None).unwrap();
    for (s, expected) in share.iter().zip([0.95, 0.95, 0.94]) {
        assert!((s - expected).abs() < 0.01, "{share:?}");
    }
    let (gx, gy, gz) = (ground(&dir, 'X'), ground(&dir, 'Y'), ground(&dir, 'Z'));
    let reference = [
        recorded(&dir, 'X'),
        recorded(&dir, 'Y'),
        recorded(&dir, 'Z'),
    ];
    let steps = reference[1].len();
    let mut table = Vec::new();
    for integrator in [Integrator::NewmarkAverage, Integrator::Exact] {
        for modes in [30, 100, 200, 400] {
            let options = ModalOptions {
                dt_s: Some(0.01),
                duration_s: Some((steps - 1) as f64 * 0.01),
                modes: Some(modes),
                integrator,
            };
            let response = deck_response(&model, 0.02, [&gx, &gy, &gz], &options).unwrap();
            assert_eq!(response.n_steps, steps);
            let e: Vec<f64> = (0..3).map(|d| error(&response, d, &reference[d])).collect();
            eprintln!(
                "{integrator:?} {modes} modes: max error / peak X {:.2} % Y {:.2} % Z {:.2} %",
                100.0 * e[0],
                100.0 * e[1],
                100.0 * e[2]
            );
            table.push((integrator, modes, e));
        }
    }
    let of = |integrator, modes| {
        &table
            .iter()
            .find(|r| r.0 == integrator && r.1 == modes)
            .unwrap()
            .2
    };
    // All 400 modes stepped as OpenSees steps them: about 1 % of the peak in Y and Z
    // (0.84 % and 1.31 %; X 1.21 %), as the README's own modal check.
    let e = of(Integrator::NewmarkAverage, 400);
    assert!(e[0] < 0.015 && e[1] < 0.01 && e[2] < 0.015, "{e:?}");
    // The exact solution of the same modes differs from OpenSees by its time step: 3.3 %
    // in Y, 4.6 % in Z (next test: the exact one is what Newmark converges to).
    let e = of(Integrator::Exact, 400);
    assert!(e[1] < 0.05 && e[2] < 0.06, "{e:?}");
    // Truncation: 30 and 100 modes are far from enough for deck accelerations.
    assert!(of(Integrator::NewmarkAverage, 30)[1] > 0.5);
    assert!(of(Integrator::NewmarkAverage, 100)[1] > 0.1);
    // A truncated set warns about the effective mass it misses.
    let response = deck_response(
        &model,
        0.02,
        [&gx, &gy, &gz],
        &ModalOptions {
            modes: Some(30),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        response
            .notes
            .iter()
            .any(|n| n.contains("effective mass in Y")),
        "{:?}",
        response.notes
    );
}

/// The exact integration at OpenSees' 0.01 s is what Newmark's average acceleration
/// converges to as its step shrinks (here 0.5 ms, ω·dt ≤ 0.14 for the stiffest of the 400
/// modes, a period error below 0.2 %): the 3–5 % between the exact response and the
/// recorder files is the 0.01 s step of the time-history analysis, not the modal model.
#[test]
fn the_exact_modal_response_is_what_newmark_converges_to() {
    let Some(dir) = shared_bridge() else { return };
    let model = model(&dir);
    let (gx, gy, gz) = (ground(&dir, 'X'), ground(&dir, 'Y'), ground(&dir, 'Z'));
    let duration_s = Some(8.0);
    let exact = deck_response(
        &model,
        0.02,
        [&gx, &gy, &gz],
        &ModalOptions {
            dt_s: Some(0.01),
            duration_s,
            ..Default::default()
        },
    )
    .unwrap();
    let fine = deck_response(
        &model,
        0.02,
        [&gx, &gy, &gz],
        &ModalOptions {
            dt_s: Some(0.0005),
            duration_s,
            integrator: Integrator::NewmarkAverage,
            ..Default::default()
        },
    )
    .unwrap();
    for axis in 0..3 {
        let (mut worst, mut peak): (f64, f64) = (0.0, 0.0);
        // From 0.1 s on: Newmark starts from zero acceleration, the exact solution from
        // the record's first sample.
        for k in 10..exact.n_steps {
            for j in 0..91 {
                let e = exact.accel(axis, k, j);
                peak = peak.max(e.abs());
                worst = worst.max((e - fine.accel(axis, 20 * k, j)).abs());
            }
        }
        eprintln!(
            "axis {axis}: exact vs Newmark at 0.5 ms: {:.3} % of the peak {peak:.3}",
            100.0 * worst / peak
        );
        assert!(worst < 0.005 * peak, "axis {axis}: {worst} of {peak}");
    }
}

/// The command line end to end: the deck response computed from the modes of the shared
/// bridge for the El Centro record, then a car at 20 m/s on it, gives the headline measure
/// of the same car on the OpenSees time-history files to within 1 %.
#[test]
fn a_car_on_the_modal_deck_response_feels_what_it_feels_on_the_opensees_one() {
    let Some(dir) = shared_bridge() else { return };
    let out = tempfile::tempdir().unwrap();
    let deck = out.path().join("deck.json");
    let bin = env!("CARGO_BIN_EXE_quakedrive");
    let record = dir.join("ground_motion/elcentro.txt");
    let ground = |cmd: &mut std::process::Command| {
        cmd.arg("--ground").arg(&record).args([
            "--ground-units",
            "g",
            "--axes",
            "X=#1,Y=#1,Z=0.6667*#1",
        ]);
    };
    let mut c = std::process::Command::new(bin);
    c.arg("deck-response");
    ground(&mut c);
    let status = c
        .arg("--modes")
        .arg(dir.join("modes.csv"))
        .arg("--shapes")
        .arg(dir.join("mode_shapes_deck.csv"))
        .arg("--nodes")
        .arg(dir.join("nodes.csv"))
        .args(["--dt", "0.01", "--duration", "36.18", "--out"])
        .arg(&deck)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let headline = |bridge: Vec<PathBuf>| -> f64 {
        let mut c = std::process::Command::new(bin);
        c.arg("simulate");
        ground(&mut c);
        let out = c
            .arg("--bridge")
            .arg(dir.join("nodes.csv"))
            .args(bridge)
            .args(["--vehicle", "car", "--speed", "20"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        summary["max_lateral_displacement_window"]["value"]
            .as_f64()
            .unwrap()
    };
    let modal = headline(vec![deck]);
    let opensees = headline(
        ['X', 'Y', 'Z']
            .iter()
            .map(|a| dir.join(format!("run_XYZ/deck_accel_{a}.out")))
            .collect(),
    );
    assert!(
        (modal / opensees - 1.0).abs() < 0.01,
        "modal {modal} m, OpenSees {opensees} m"
    );
}
