//! The paper's case end to end on the shared OpenSees model of its bridge
//! (`../shared/data/bridges/cable-stayed-1330`, El Centro NS in X, Y and 2/3 in Z):
//! files read by the project's readers, a vehicle run on the deck, and the time-step
//! convergence of the headline measure. Skips when the shared data are absent.

use std::path::{Path, PathBuf};

use quakedrive::input::assemble::{excitation_field, RecordMismatch};
use quakedrive::input::axes::AxisMap;
use quakedrive::input::bridge::{
    read_node_table, read_opensees, OpenSeesFile, OpenSeesOptions, RecorderLayout,
};
use quakedrive::input::motion::read_record;
use quakedrive::input::ReadOptions;
use quakedrive::sim::{
    simulate, ExcitationField, Origin, Preset, Scenario, SolverOptions, VehicleParams,
};

fn shared_bridge() -> Option<PathBuf> {
    let dir =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/bridges/cable-stayed-1330");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: ../shared/data/bridges/cable-stayed-1330 not found");
        None
    }
}

/// The recorder commands of run_XYZ as the data's README gives them.
fn recorder(dir: &str, axis: char, series: u32, dof: u32) -> String {
    format!("recorder Node -file {dir}/deck_accel_{axis}.out -precision 6 -time -timeSeries {series} -nodeRange 1 91 -dof {dof} accel")
}

fn field(dir: &Path) -> ExcitationField {
    let read =
        |p: PathBuf| std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let nodes = read_node_table(&read(dir.join("nodes.csv")), "nodes.csv").unwrap();
    let texts: Vec<(String, String)> = ['X', 'Y', 'Z']
        .iter()
        .map(|a| {
            (
                format!("run_XYZ/deck_accel_{a}.out"),
                read(dir.join(format!("run_XYZ/deck_accel_{a}.out"))),
            )
        })
        .collect();
    let files: Vec<OpenSeesFile> = texts
        .iter()
        .zip([('X', 11, 1), ('Y', 12, 2), ('Z', 13, 3)])
        .map(|((name, text), (axis, series, dof))| {
            let layout =
                RecorderLayout::from_command(&recorder("run_XYZ", axis, series, dof), name)
                    .unwrap();
            OpenSeesFile::new(text, name, layout)
        })
        .collect();
    let recording = read_opensees(&files, &nodes, &OpenSeesOptions::default()).unwrap();
    assert_eq!((recording.nodes.len(), recording.n_steps), (91, 3619));

    // The free-field motion applied to the model, one CSV per axis.
    let mut components = Vec::new();
    for a in ['X', 'Y', 'Z'] {
        let name = format!("ground_accel_{a}.csv");
        let bytes = std::fs::read(dir.join("ground_motion").join(&name)).unwrap();
        let record = read_record(&bytes, &name, &ReadOptions::default()).unwrap();
        components.extend(record.components);
    }
    let (ground, _) = "X=#1,Y=#2,Z=#3"
        .parse::<AxisMap>()
        .unwrap()
        .apply(&components, "ground")
        .unwrap();
    let (pga_t, pga) = ground.peak();
    assert!(
        (pga - 3.1276).abs() < 1e-3 && (pga_t - 2.02).abs() < 1e-9,
        "{pga} at {pga_t}"
    );
    let (field, _) = excitation_field(
        ground,
        Some(&recording),
        RecordMismatch::Refuse,
        "nodes.csv",
    )
    .unwrap();
    field
}

#[test]
fn a_car_on_the_papers_bridge_converges_in_the_time_step() {
    let Some(dir) = shared_bridge() else { return };
    let field = field(&dir);
    // The deck moves with the ground at t = 0 (the README's first row).
    let deck0 = field.deck().unwrap().sample(665.0, 0.0);
    assert!((deck0[1] - 0.0618).abs() < 1e-3, "{deck0:?}");
    for preset in Preset::ALL {
        let scenario = Scenario::new(VehicleParams::preset(preset), Origin::DeckNode(1), 20.0);
        let coarse = simulate(&field, &scenario, &SolverOptions::default(), None)
            .unwrap()
            .summary;
        let half = SolverOptions {
            dt_s: 0.5 * SolverOptions::default().dt_s,
            ..SolverOptions::default()
        };
        let fine = simulate(&field, &scenario, &half, None).unwrap().summary;
        let (c, f) = (
            coarse.max_lateral_displacement_window.value,
            fine.max_lateral_displacement_window.value,
        );
        assert!((c - f).abs() <= 0.02 * f, "{preset:?}: {c} vs {f}");
        assert!(
            c > 1e-3,
            "{preset:?}: the earthquake moves the vehicle ({c} m)"
        );
        // The window is the paper's: ground PGA (2.02 s) to PGA + 5 s.
        assert!((coarse.window_start_s - 2.02).abs() < 1e-9);
        assert!(coarse.started_on_deck && coarse.left_deck_at_s.is_none());
        // What the vehicle felt is the deck's motion, amplified above the ground's PGA.
        assert!(
            coarse.peak_felt_accel_m_s2[1].value > 3.1276,
            "{:?}",
            coarse.peak_felt_accel_m_s2
        );
    }
}
