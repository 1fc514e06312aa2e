//! The report as OpenSees writes it (the layout of its documentation), for a viaduct
//! whose modes are known: built here, written with displacement-normalised shapes (as
//! `modalProperties -unorm` leaves them), read back.

use super::*;
use crate::modal::{deck_response, ModalOptions};
use crate::viaduct::{build, Section, Support, ViaductSpec};

fn viaduct() -> crate::viaduct::Viaduct {
    build(&ViaductSpec {
        spans_m: vec![30.0, 40.0, 30.0],
        section: Section {
            e_pa: 3.0e10,
            g_pa: 1.25e10,
            a_m2: 6.0,
            i_y_m4: 4.0,
            i_z_m4: 30.0,
            j_m4: 8.0,
        },
        mass_kg_m: 15_000.0,
        torsional_inertia_kg_m: None,
        supports: vec![
            Support::ROLLER,
            Support::PINNED,
            Support::PINNED,
            Support::ROLLER,
        ],
        node_spacing_m: 5.0,
        damping_ratio: Some(0.03),
        damping: None,
        max_frequency_hz: 50.0,
        max_modes: Some(12),
    })
    .unwrap()
}

const RULE: &str = "# ------------- ------------- ------------- ------------- ------------- ------------- -------------";

/// The report and the shape table of `model` (mass-normalised), as they are or (`unorm`)
/// with every shape scaled to a largest translation of 1: gm = 1/c², MPF = Γ·c, MPM = Γ²
/// (c the mass-normalised peak).
fn opensees_files(model: &ModalModel, total: f64, free: [f64; 3], unorm: bool) -> (String, String) {
    let mut report = format!("{REPORT_TITLE}\n\n* 1. DOMAIN SIZE:\n# This is the size of the problem: 2 for 2D problems, 3 for 3D problems.\n3\n\n");
    report += "* 2. EIGENVALUE ANALYSIS:\n#          MODE        LAMBDA         OMEGA     FREQUENCY        PERIOD\n# ------------- ------------- ------------- ------------- -------------\n";
    for (i, m) in model.modes.iter().enumerate() {
        let w = std::f64::consts::TAU / m.period_s;
        report += &format!(
            "{:>15} {:>13e} {:>13e} {:>13e} {:>13e}\n",
            i + 1,
            w * w,
            w,
            1.0 / m.period_s,
            m.period_s
        );
    }
    let masses = |title: &str, m: [f64; 3]| {
        format!("\n* {title}:\n# masses\n#            MX            MY            MZ           RMX           RMY           RMZ\n{RULE}\n {:e} {:e} {:e} 0 0 0\n", m[0], m[1], m[2])
    };
    report += &masses("3. TOTAL MASS OF THE STRUCTURE", [total; 3]);
    report += &masses("4. TOTAL FREE MASS OF THE STRUCTURE", free);
    let peak = |m: &Mode| {
        if unorm {
            m.shape
                .iter()
                .flatten()
                .fold(0.0_f64, |a, v| a.max(v.abs()))
        } else {
            1.0
        }
    };
    let table = |title: &str, f: &dyn Fn(&Mode) -> [f64; 3]| {
        let mut t = format!("\n* {title}:\n# what\n#          MODE            MX            MY            MZ           RMX           RMY           RMZ\n{RULE}\n");
        for (i, m) in model.modes.iter().enumerate() {
            let v = f(m);
            t += &format!("{:>15} {:e} {:e} {:e} 0 0 0\n", i + 1, v[0], v[1], v[2]);
        }
        t
    };
    report += &table("6. MODAL PARTICIPATION FACTORS", &|m| {
        m.participation.map(|g| g * peak(m))
    });
    report += &table("7. MODAL PARTICIPATION MASSES", &|m| {
        m.participation.map(|g| g * g)
    });
    let mut shapes = String::from("mode,node_id,phi_x,phi_y,phi_z\n");
    for (i, m) in model.modes.iter().enumerate() {
        for (j, node) in model.nodes.iter().enumerate() {
            let c = peak(m);
            shapes += &format!(
                "{},{},{:e},{:e},{:e}\n",
                i + 1,
                node.id,
                m.shape[0][j] / c,
                m.shape[1][j] / c,
                m.shape[2][j] / c
            );
        }
    }
    (report, shapes)
}

#[test]
fn a_displacement_normalised_report_gives_the_modes_mass_normalised() {
    let v = viaduct();
    let (report, shapes) = opensees_files(
        &v.model,
        v.report.total_mass_kg,
        v.report.moving_mass_kg,
        true,
    );
    let read = read_modal_report(
        &report,
        "ModalReport.txt",
        &shapes,
        "shapes.csv",
        v.model.nodes.clone(),
        ModalDamping::Ratio(0.03),
    )
    .unwrap();
    assert_eq!(read.modes.len(), 12);
    assert_eq!(read.moving_mass_kg, Some(v.report.moving_mass_kg));
    // The effective-mass shares are the report's MPM / free mass.
    let (a, b) = (
        read.effective_mass_share(None).unwrap(),
        v.model.effective_mass_share(None).unwrap(),
    );
    for d in 0..3 {
        assert!((a[d] - b[d]).abs() < 1e-12, "{a:?} {b:?}");
    }
    // Each mode's modal mass is 1/c² and the deck response is the same as the one of the
    // mass-normalised modes.
    assert!(read.modes.iter().all(|m| m.modal_mass_kg.is_some()));
    let ground: Vec<f64> = (0..801)
        .map(|k| (0.05 * k as f64).sin() * (k as f64 / 200.0).min(1.0))
        .collect();
    let z: Vec<f64> = ground.iter().map(|a| 0.5 * a).collect();
    let options = ModalOptions::default();
    let from_report = deck_response(&read, 0.01, [&ground, &ground, &z], &options).unwrap();
    let direct = deck_response(&v.model, 0.01, [&ground, &ground, &z], &options).unwrap();
    for d in 0..3 {
        let peak = direct.accel_m_s2[d]
            .iter()
            .fold(0.0_f64, |a, x| a.max(x.abs()));
        let worst = from_report.accel_m_s2[d]
            .iter()
            .zip(&direct.accel_m_s2[d])
            .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(worst < 1e-9 * peak, "axis {d}: {worst} of {peak}");
    }
}

#[test]
fn rayleigh_damping_and_mass_normalised_reports() {
    let v = viaduct();
    let (report, shapes) = opensees_files(
        &v.model,
        v.report.total_mass_kg,
        v.report.moving_mass_kg,
        true,
    );
    // A mass-normalised report (MPF = Γ, MPM = Γ²) has no modal masses.
    let (unit_report, unit_shapes) = opensees_files(
        &v.model,
        v.report.total_mass_kg,
        v.report.moving_mass_kg,
        false,
    );
    let read = read_modal_report(
        &unit_report,
        "r",
        &unit_shapes,
        "s",
        v.model.nodes.clone(),
        ModalDamping::Ratio(0.02),
    )
    .unwrap();
    assert!(read.modes.iter().all(|m| m.modal_mass_kg.is_none()));
    let (a0, a1) = (0.1, 0.002);
    let read = read_modal_report(
        &report,
        "r",
        &shapes,
        "s",
        v.model.nodes.clone(),
        ModalDamping::Rayleigh { a0, a1 },
    )
    .unwrap();
    let m = &read.modes[0];
    let w = std::f64::consts::TAU / m.period_s;
    assert!((m.damping_ratio - (a0 / (2.0 * w) + a1 * w / 2.0)).abs() < 1e-15);
    // Stiffness-proportional damping strong enough to overdamp the upper modes (as an
    // ordinary FE model's modes above ~100 Hz are): read, not refused.
    let read = read_modal_report(
        &report,
        "r",
        &shapes,
        "s",
        v.model.nodes.clone(),
        ModalDamping::Rayleigh { a0, a1: 0.2 },
    )
    .unwrap();
    assert!(read.modes.iter().any(|m| m.damping_ratio > 1.0));
}

#[test]
fn broken_reports_are_named() {
    let v = viaduct();
    let (report, shapes) = opensees_files(
        &v.model,
        v.report.total_mass_kg,
        v.report.moving_mass_kg,
        true,
    );
    let nodes = || v.model.nodes.clone();
    let read = |text: &str| {
        read_modal_report(
            text,
            "ModalReport.txt",
            &shapes,
            "shapes.csv",
            nodes(),
            ModalDamping::Ratio(0.02),
        )
        .unwrap_err()
        .to_string()
    };
    assert!(read("mode,period_s\n").contains("not a modalProperties report"));
    assert!(read(&report.replacen("\n3\n", "\n2\n", 1)).contains("DOMAIN SIZE 2"));
    let cut = &report[..report.find("* 6.").unwrap()];
    assert!(
        read(cut).contains("no `MODAL PARTICIPATION FACTORS` section"),
        "{}",
        read(cut)
    );
    let broken = report.replacen("\n              1 ", "\n              1 one ", 1);
    let e = read(&broken);
    assert!(e.starts_with("ModalReport.txt, line "), "{e}");
    let short = shapes.lines().take(20).collect::<Vec<_>>().join("\n");
    let e = read_modal_report(
        &report,
        "r",
        &short,
        "shapes.csv",
        nodes(),
        ModalDamping::Ratio(0.02),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("no shape of mode"), "{e}");
}

#[test]
fn reports_cut_short_or_garbled_never_panic() {
    use crate::input::fuzz::{variants, XorShift};
    let v = viaduct();
    let (report, shapes) = opensees_files(
        &v.model,
        v.report.total_mass_kg,
        v.report.moving_mass_kg,
        true,
    );
    let read = |report: &str, shapes: &str, damping: ModalDamping| {
        read_modal_report(
            report,
            "ModalReport.txt",
            shapes,
            "shapes.csv",
            v.model.nodes.clone(),
            damping,
        )
    };
    assert!(read(&report, &shapes, ModalDamping::Ratio(0.02)).is_ok());
    let mut rng = XorShift(0xD1B5_4A32_D192_ED03);
    for bad in variants(&report, 200, &mut rng) {
        let _ = is_modal_report(&bad);
        let _ = read(&bad, &shapes, ModalDamping::Ratio(0.02));
    }
    for bad in variants(&shapes, 60, &mut rng) {
        let _ = read(&report, &bad, ModalDamping::Rayleigh { a0: 0.1, a1: 0.001 });
    }
    for damping in [
        ModalDamping::Ratio(f64::NAN),
        ModalDamping::Ratio(-1.0),
        // (1.0 and above read: an overdamped mode is integrated exactly; the query's
        // uniform `damping_ratio=` still refuses them as a likely per-cent value.)
        ModalDamping::Ratio(f64::INFINITY),
        ModalDamping::Rayleigh {
            a0: f64::INFINITY,
            a1: 0.0,
        },
        ModalDamping::Rayleigh { a0: -1.0, a1: -1.0 },
    ] {
        assert!(read(&report, &shapes, damping).is_err(), "{damping:?}");
    }
}
