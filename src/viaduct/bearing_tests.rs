//! Viaducts on bearings against OpenSees (`opensees_reference`), and the rigid-body test
//! on decks that the old eigenvalue test misjudged.

use serde_json::json;

use super::opensees_reference as reference;
use super::*;
use crate::modal::{deck_response, Integrator, ModalOptions};

/// The structure of `scripts/reference/viaduct/bearings_ref.py`, as the spec states it.
pub(crate) fn girder_on_bearings() -> ViaductSpec {
    let sliding = json!({"stiffness_n_m": {"y": 1.0e9, "z": 5.0e9},
                         "rotational_stiffness_n_m_rad": {"x": 5.0e9}});
    let fixed = json!({"stiffness_n_m": {"x": 1.0e9, "y": 1.0e9, "z": 5.0e9},
                       "rotational_stiffness_n_m_rad": {"x": 5.0e9, "y": null}});
    let elastomeric = json!({"stiffness_n_m": {"x": 3.0e7, "y": 3.0e7, "z": 5.0e9},
                             "rotational_stiffness_n_m_rad": {"x": 5.0e9}});
    let column = |h: f64, bearing: &serde_json::Value| {
        json!({"type": "column", "height_m": h, "e_pa": 3.0e10, "g_pa": 1.25e10,
               "a_m2": 4.84, "i_x_m4": 1.95, "i_y_m4": 1.95, "j_m4": 3.3, "mass_kg_m": 12100.0,
               "elements": 4, "bearing": bearing, "lumped_mass_kg": 120000.0,
               "rotary_inertia_kg_m2": [1.5e6, 4.0e5, 1.5e6]})
    };
    serde_json::from_value(json!({
        "spans_m": [40.0, 50.0, 50.0, 50.0, 50.0, 40.0],
        "section": {"e_pa": 2.0e11, "g_pa": 7.7e10, "a_m2": 0.9, "i_y_m4": 1.2,
                    "i_z_m4": 8.0, "j_m4": 0.6},
        "mass_kg_m": 14000.0,
        "torsional_inertia_kg_m": 1.5e5,
        "supports": [{"type": "fixed", "bearing": sliding}, column(8.0, &sliding),
                     column(12.0, &fixed), column(16.0, &elastomeric), column(12.0, &sliding),
                     column(8.0, &sliding), {"type": "fixed", "bearing": sliding}],
        "node_spacing_m": 5.0,
        "damping": {"rayleigh": {"a0": 0.2, "a1": 0.003}},
        "max_frequency_hz": 200.0
    }))
    .expect("the reference spec reads")
}

/// The script's record [m/s²]: a few sines under a build-up, hold and decay.
fn ground(t: f64) -> [f64; 3] {
    let env = if t < 3.0 {
        (t / 3.0).powi(2)
    } else if t < 8.0 {
        1.0
    } else {
        (-0.4 * (t - 8.0)).exp()
    };
    let s = |f: f64, phase: f64| (std::f64::consts::TAU * f * t + phase).sin();
    [
        env * (1.5 * s(1.1, 0.0) + 0.8 * s(3.7, 0.5)),
        env * (2.0 * s(0.9, 0.3) + 1.0 * s(2.3, 0.0) + 0.5 * s(6.1, 0.0)),
        env * (1.0 * s(4.3, 0.0) + 0.5 * s(8.9, 1.0)),
    ]
}

#[test]
fn a_girder_on_bearings_has_the_periods_opensees_finds() {
    let v = build(&girder_on_bearings()).unwrap();
    // The same elements, masses and springs: the periods agree to the ten digits the
    // script prints (measured: at most 3.3e-10). The issue asks 1 %.
    for (i, (m, expected)) in v.model.modes.iter().zip(reference::PERIODS_S).enumerate() {
        let err = (m.period_s - expected).abs() / expected;
        assert!(
            err < 1e-8,
            "mode {}: {} s vs OpenSees {expected} s",
            i + 1,
            m.period_s
        );
    }
    // The pier-only mode OpenSees has below the 12th (a column swaying along X under its
    // sliding bearing) moves no deck node and is left out, which is why the lists align.
    assert_eq!(reference::PIER_ONLY_MODES, 1);
    // Rayleigh: each mode its own ratio, the stiffest above critical.
    for m in &v.model.modes {
        let w = std::f64::consts::TAU / m.period_s;
        assert!((m.damping_ratio - (0.2 / (2.0 * w) + 0.003 * w / 2.0)).abs() < 1e-12);
    }
    assert!(v.model.modes.iter().any(|m| m.damping_ratio > 1.0));
    assert_eq!(v.report.first_damping_ratios.len(), 12);
}

#[test]
fn a_girder_on_bearings_shakes_as_opensees_does() {
    let v = build(&girder_on_bearings()).unwrap();
    let dt = 0.01;
    let samples: Vec<[f64; 3]> = (0..=2000).map(|k| ground(k as f64 * dt)).collect();
    let axis = |d: usize| samples.iter().map(|g| g[d]).collect::<Vec<_>>();
    let (x, y, z) = (axis(0), axis(1), axis(2));
    let options = ModalOptions {
        integrator: Integrator::Exact,
        ..Default::default()
    };
    let deck = deck_response(&v.model, dt, [&x, &y, &z], &options).unwrap();
    for (p, &(chainage, d)) in reference::POINTS.iter().enumerate() {
        let node = deck
            .nodes
            .iter()
            .position(|n| (n.chainage_m - chainage).abs() < 1e-9)
            .unwrap();
        let ours: Vec<f64> = (0..reference::HISTORIES[p].len())
            .map(|k| deck.accel(d, 5 * k, node))
            .collect();
        let theirs = &reference::HISTORIES[p];
        let peak = |h: &[f64]| h.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
        let (peak_ours, peak_theirs) = (peak(&ours), peak(theirs));
        let worst = ours
            .iter()
            .zip(theirs)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let what = format!("{} at {chainage} m", ["X", "Y", "Z"][d]);
        // The issue asks the peak within 1.5 %. Measured: peaks within 6e-5 and every
        // sample within 1.2e-4 of the peak (vertical; 1e-5 laterally), what Newmark's
        // period error at 0.0005 s and the modes above 200 Hz left out account for; the
        // whole history is held to 0.1 % of the peak.
        assert!(
            (peak_ours - peak_theirs).abs() < 1e-3 * peak_theirs,
            "{what}: peak {peak_ours} vs OpenSees {peak_theirs}"
        );
        assert!(
            worst < 1e-3 * peak_theirs,
            "{what}: differs by {worst} m/s² at worst, peak {peak_theirs}"
        );
    }
}

/// Two 60 m spans with one of 1 m between them, on two tall columns: well held, but its
/// lowest eigenvalue is below 1e-10 of its largest (the 0.25 m elements of the short
/// span raise the largest), which the eigenvalue test of before took for a rigid-body
/// motion.
#[test]
fn a_short_span_among_long_ones_is_held_not_rigid() {
    let column = Column {
        height_m: 40.0,
        e_pa: 3.0e10,
        g_pa: 1.25e10,
        a_m2: 9.0,
        i_x_m4: 2.0,
        i_y_m4: 2.0,
        j_m4: 11.4,
        mass_kg_m: 22_500.0,
        elements: None,
        bearing: None,
        lumped_mass_kg: None,
        rotary_inertia_kg_m2: None,
    };
    let spec = ViaductSpec {
        spans_m: vec![60.0, 1.0, 60.0],
        // The embedded default's box girder.
        section: crate::example::viaduct::viaduct_spec().section,
        mass_kg_m: 20_000.0,
        torsional_inertia_kg_m: None,
        supports: vec![
            Support::ROLLER,
            Support::Column(column.clone()),
            Support::Column(column),
            Support::ROLLER,
        ],
        node_spacing_m: 10.0,
        damping_ratio: None,
        damping: None,
        max_frequency_hz: 1.0e6,
        max_modes: None,
    };
    let v = build(&spec).unwrap();
    let f = &v.model.modes;
    let ratio = (f[f.len() - 1].period_s / f[0].period_s).powi(2);
    assert!(ratio < 1e-10, "eigenvalue ratio {ratio}");
    // Every mode is a vibration.
    assert!(f.iter().all(|m| m.period_s.is_finite() && m.period_s > 0.0));
}

#[test]
fn bearings_free_in_one_direction_everywhere_leave_the_deck_free_and_are_named() {
    let mut spec = girder_on_bearings();
    let slide = |s: &mut Support| match s {
        Support::Column(c) => c.bearing.as_mut().unwrap().stiffness_n_m.x = None,
        Support::Fixed { bearing } => bearing.as_mut().unwrap().stiffness_n_m.x = None,
        _ => unreachable!(),
    };
    spec.supports.iter_mut().for_each(slide);
    let e = build(&spec).unwrap_err().to_string();
    assert!(
        e.starts_with("supports:") && e.contains("rigid body (X, in-plane"),
        "{e}"
    );
    // Free torsion at every bearing: the deck turns about its axis.
    let mut spec = girder_on_bearings();
    for s in &mut spec.supports {
        match s {
            Support::Column(c) => c.bearing.as_mut().unwrap().rotational_stiffness_n_m_rad.x = None,
            Support::Fixed { bearing } => {
                bearing.as_mut().unwrap().rotational_stiffness_n_m_rad.x = None
            }
            _ => unreachable!(),
        }
    }
    let e = build(&spec).unwrap_err().to_string();
    assert!(e.contains("rigid body (torsion about the deck axis"), "{e}");
    // Vertically held at one abutment only, the deck would turn about Y.
    let mut spec = girder_on_bearings();
    for s in &mut spec.supports[1..] {
        match s {
            Support::Column(c) => c.bearing.as_mut().unwrap().stiffness_n_m.z = None,
            Support::Fixed { bearing } => bearing.as_mut().unwrap().stiffness_n_m.z = None,
            _ => unreachable!(),
        }
    }
    let e = build(&spec).unwrap_err().to_string();
    assert!(e.contains("rigid body (rotation about Y"), "{e}");
}

#[test]
fn bearing_specs_that_cannot_be_meant_are_refused_naming_the_field() {
    let refuse = |change: &dyn Fn(&mut serde_json::Value)| {
        let mut v = serde_json::to_value(girder_on_bearings()).unwrap();
        change(&mut v);
        match serde_json::from_value::<ViaductSpec>(v) {
            Ok(spec) => build(&spec).unwrap_err().to_string(),
            Err(e) => format!("json: {e}"),
        }
    };
    let e = refuse(&|v| v["supports"][0] = json!({"type": "pinned", "bearing": {}}));
    assert!(
        e.starts_with("supports[0].bearing: a pinned support is itself"),
        "{e}"
    );
    let e = refuse(&|v| v["damping"] = json!({"ratio": 5.0}));
    assert!(
        e == "damping.ratio: 5: give a value in [0, 0.5] (a fraction of critical, not per cent)",
        "{e}"
    );
    let e = refuse(&|v| v["damping_ratio"] = json!(0.05));
    assert!(e.starts_with("damping: both"), "{e}");
    let e = refuse(&|v| v["damping"] = json!({"rayleigh": {"a0": 0.2, "a1": 0.5}}));
    assert!(e.starts_with("damping.rayleigh: mode "), "{e}");
    let e = refuse(&|v| v["supports"][2]["bearing"]["stiffness_n_m"]["y"] = json!(-1.0));
    assert!(
        e.starts_with("supports[2].bearing.stiffness_n_m.y: -1"),
        "{e}"
    );
    let e = refuse(&|v| v["supports"][2]["elements"] = json!(0));
    assert!(e.starts_with("supports[2].elements: 0"), "{e}");
    let e = refuse(&|v| v["supports"][2]["bearing"]["stiffness_n_m"]["w"] = json!(1.0));
    assert!(
        e.starts_with("json:") && e.contains("unknown field `w`"),
        "{e}"
    );
    let e = refuse(&|v| v["supports"][0]["spring"] = json!(1.0));
    assert!(
        e.starts_with("json:") && e.contains("unknown field `spring`"),
        "{e}"
    );
}

/// More elements per column converge on the pier's own modes: with four, the first
/// periods are within 1 % of those with sixteen (docs/model.md, the default).
#[test]
fn four_column_elements_are_within_a_per_cent_of_sixteen() {
    let with = |n: usize| {
        let mut spec = girder_on_bearings();
        for s in &mut spec.supports {
            if let Support::Column(c) = s {
                c.elements = Some(n);
            }
        }
        build(&spec).unwrap().model.modes
    };
    let (four, sixteen) = (with(4), with(16));
    for (a, b) in four.iter().zip(&sixteen).take(12) {
        assert!(
            (a.period_s - b.period_s).abs() < 0.01 * b.period_s,
            "{} vs {}",
            a.period_s,
            b.period_s
        );
    }
}

/// Held, but so slender that the first period is beyond what a modal model may have:
/// refused when built (the eigenvalue test of before refused it as a rigid body), not
/// stored to fail in every response job.
#[test]
fn a_deck_too_slender_to_vibrate_is_refused_when_built() {
    let mut spec = girder_on_bearings();
    spec.section.i_z_m4 = 1e-8;
    let e = build(&spec)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.starts_with("modes: the first mode's period is ") && e.contains("hardly vibrates"),
        "{e}"
    );
}

/// Column nodes count towards the node limit with the deck's: 581 deck nodes and 19
/// columns on bearings, 4 nodes each above the base, make 657.
#[test]
fn deck_and_column_nodes_together_are_limited() {
    let mut spec = girder_on_bearings();
    let column = spec.supports[1].clone();
    spec.spans_m = vec![29.0; 20];
    spec.node_spacing_m = 1.0;
    spec.supports = std::iter::once(spec.supports[0].clone())
        .chain(std::iter::repeat_n(column, 19))
        .chain(std::iter::once(spec.supports[0].clone()))
        .collect();
    let e = build(&spec)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.starts_with(
            "supports: 581 deck nodes and 76 column nodes (above their bases): at most 600"
        ),
        "{e}"
    );
}
