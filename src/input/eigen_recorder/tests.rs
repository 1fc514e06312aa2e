//! OpenSees's modal export of the girder on bearings (`tests/fixtures/opensees-eigen/`,
//! written by `scripts/reference/viaduct/eigen_files.py`) read as a user's upload, against
//! quakedrive's own build of the same spec; and the reader's refusals.

use super::*;
use crate::input::bridge::read_node_table;
use crate::input::modal::ShapeSource;
use crate::input::modal_report::{read_modal_report_from, ModalDamping};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/opensees-eigen");

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!("{DIR}/{name}")).unwrap()
}

/// The twelve recorder files, by name.
fn recorders() -> Vec<(String, String)> {
    (1..=12)
        .map(|k| {
            let name = format!("mode{k}.out");
            let text = fixture(&name);
            (name, text)
        })
        .collect()
}

fn read(files: &[(String, String)]) -> Result<crate::modal::ModalModel, InputError> {
    let refs: Vec<(&str, &str)> = files
        .iter()
        .map(|(n, t)| (n.as_str(), t.as_str()))
        .collect();
    let nodes = read_node_table(&fixture("nodes.csv"), "nodes.csv").unwrap();
    read_modal_report_from(
        &fixture("modal_report.txt"),
        "modal_report.txt",
        ShapeSource::Recorders(&refs),
        nodes,
        ModalDamping::Ratio(0.05),
    )
}

#[test]
fn opensees_eigen_recorders_give_the_modes_quakedrive_builds_for_the_same_viaduct() {
    let theirs = read(&recorders()).unwrap();
    let ours = crate::viaduct::build(&crate::viaduct::bearing_tests::girder_on_bearings()).unwrap();
    assert_eq!(theirs.nodes.len(), ours.model.nodes.len());
    let peak = |shape: &[Vec<f64>; 3]| shape.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
    let largest_gamma = theirs
        .modes
        .iter()
        .flat_map(|m| m.participation)
        .fold(0.0_f64, |g, p| g.max(p.abs()));
    let (mut matched, mut pier_only) = (0, 0);
    for (i, m) in theirs.modes.iter().enumerate() {
        let size = peak(&m.shape);
        let Some(o) = ours
            .model
            .modes
            .iter()
            .find(|o| (o.period_s - m.period_s).abs() < 1e-5 * m.period_s)
        else {
            // OpenSees's mode 12: a pier swaying along X under its sliding bearing, no
            // deck motion (quakedrive leaves such modes out).
            assert!(
                size < 1e-9,
                "mode {} ({} s) unmatched, deck peak {size}",
                i + 1,
                m.period_s
            );
            pier_only += 1;
            continue;
        };
        // A mode's sign is arbitrary; six significant digits in the files.
        let dot: f64 = (0..3)
            .map(|d| {
                m.shape[d]
                    .iter()
                    .zip(&o.shape[d])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
            })
            .sum();
        let s = dot.signum();
        for d in 0..3 {
            for (a, b) in m.shape[d].iter().zip(&o.shape[d]) {
                assert!(
                    (s * a - b).abs() < 1e-5 * size,
                    "mode {} shape: {a} vs {b}",
                    i + 1
                );
            }
        }
        // Six digits of the report's factors, against the largest of any mode for modes
        // that hardly participate.
        let gamma = m.participation.iter().fold(0.0_f64, |g, p| g.max(p.abs()));
        for d in 0..3 {
            let (a, b) = (s * m.participation[d], o.participation[d]);
            assert!(
                (a - b).abs() < 1e-5 * (gamma + largest_gamma),
                "mode {} Γ{d}: {a} vs {b}",
                i + 1
            );
        }
        matched += 1;
    }
    assert_eq!((matched, pier_only), (11, 1));
}

#[test]
fn recorder_files_are_matched_to_modes_by_the_number_in_their_name_or_their_order() {
    let mut files = recorders();
    files.reverse();
    let by_name = read(&files).unwrap();
    files.reverse();
    let unnamed: Vec<(String, String)> = files
        .iter()
        .map(|(_, t)| ("eigenvector.out".to_owned(), t.clone()))
        .collect();
    let by_order = read(&unnamed).unwrap();
    assert_eq!(by_name, by_order);
    assert!(is_recorder_output(&files[1].1) && !is_recorder_output("mode,node_id,phi_x\n1,1,0"));
    assert_eq!(mode_number("runs/Mode_12.out"), Some(12));
    assert_eq!(mode_number("eigen3.txt"), Some(3));
    assert_eq!(mode_number("shapes.out"), None);
}

#[test]
fn recorder_files_that_do_not_fit_are_refused_naming_the_file() {
    let error = |files: &[(String, String)]| read(files).unwrap_err().to_string();
    let mut files = recorders();
    files.pop();
    let e = error(&files);
    assert!(e.contains("no recorder file for mode 12"), "{e}");
    let mut files = recorders();
    files[3].0 = "mode13.out".to_owned();
    let e = error(&files);
    assert!(
        e.starts_with("mode13.out: mode 13 (from the file's name) is not in"),
        "{e}"
    );
    let mut files = recorders();
    files[4].0 = "mode1.out".to_owned();
    let e = error(&files);
    assert!(e.contains("mode 1 again: mode1.out holds it too"), "{e}");
    let mut files = recorders();
    files[0].1 = files[0].1.trim_end().rsplit_once(' ').unwrap().0.to_owned();
    let e = error(&files);
    assert!(
        e.starts_with(
            "mode1.out, line 1: 170 values in the row: the node table's 57 nodes make 171"
        ),
        "{e}"
    );
    let mut files = recorders();
    files[2].1 = files[2].1.replacen(' ', " nan ", 1);
    let e = error(&files);
    assert!(e.contains("mode3.out, line 1:"), "{e}");
    // One value more than the shapes is a time column, which cannot be negative.
    let mut files = recorders();
    files[0].1 = format!("-1 {}", files[0].1);
    let e = error(&files);
    assert!(e.contains("is not a time"), "{e}");
    let unnamed: Vec<(String, String)> = recorders()
        .into_iter()
        .take(5)
        .map(|(_, t)| ("eigen.out".to_owned(), t))
        .collect();
    let e = error(&unnamed);
    assert!(e.contains("5 recorder files for the 12 modes"), "{e}");
}
