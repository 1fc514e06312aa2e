//! Closed-form checks: beam, bar and portal frequencies; mass participation.

use super::*;

use std::f64::consts::{PI, TAU};

fn section() -> Section {
    Section {
        e_pa: 3.0e10,
        g_pa: 1.25e10,
        a_m2: 6.0,
        i_y_m4: 4.0,
        i_z_m4: 30.0,
        j_m4: 8.0,
    }
}

fn spec(spans_m: Vec<f64>, supports: Vec<Support>, spacing: f64) -> ViaductSpec {
    ViaductSpec {
        spans_m,
        section: section(),
        mass_kg_m: 15_000.0,
        torsional_inertia_kg_m: None,
        supports,
        node_spacing_m: spacing,
        damping_ratio: None,
        damping: None,
        max_frequency_hz: 1.0e6,
        max_modes: None,
    }
}

/// Frequencies [Hz] of the modes whose shapes move (mostly) in direction `d`.
fn frequencies(viaduct: &Viaduct, d: usize) -> Vec<f64> {
    viaduct
        .model
        .modes
        .iter()
        .filter(|m| {
            let norm = |k: usize| m.shape[k].iter().map(|x| x * x).sum::<f64>();
            (0..3).all(|k| norm(d) >= norm(k))
        })
        .map(|m| 1.0 / m.period_s)
        .collect()
}

fn assert_within(computed: f64, exact: f64, tol: f64, what: &str) {
    let err = (computed - exact).abs() / exact;
    assert!(
        err < tol,
        "{what}: {computed} Hz vs {exact} Hz ({:.3} %)",
        100.0 * err
    );
}

/// Tolerance on bending frequencies with 24 elements a span. The issue asks 0.5 %; the
/// cubic elements are exact statically, so with masses lumped at the nodes the first
/// four modes come within 0.002 % (measured), and 0.05 % leaves room for round-off.
const BENDING: f64 = 5e-4;

/// Euler–Bernoulli beam: f = (λ/L)² √(EI/m) / 2π.
fn beam_hz(lambda: f64, l: f64, ei: f64, m: f64) -> f64 {
    (lambda / l).powi(2) * (ei / m).sqrt() / TAU
}

#[test]
fn simply_supported_span_bends_at_the_closed_form_frequencies() {
    let l = 60.0;
    let v = build(&spec(
        vec![l],
        vec![Support::PINNED, Support::ROLLER],
        l / 24.0,
    ))
    .unwrap();
    let s = section();
    let vertical = frequencies(&v, 2);
    let lateral = frequencies(&v, 1);
    for n in 1..=3 {
        let lambda = n as f64 * PI;
        assert_within(
            vertical[n - 1],
            beam_hz(lambda, l, s.e_pa * s.i_y_m4, 15_000.0),
            BENDING,
            "vertical",
        );
        assert_within(
            lateral[n - 1],
            beam_hz(lambda, l, s.e_pa * s.i_z_m4, 15_000.0),
            BENDING,
            "lateral",
        );
    }
    // Axially a fixed-free bar: f = (2n − 1) c / 4L. Lumped masses make a chain whose
    // frequencies fall short by about (kh)²/24: 0.02 % and 0.16 % here.
    let c = (s.e_pa * s.a_m2 / 15_000.0).sqrt();
    let axial = frequencies(&v, 0);
    assert_within(axial[0], c / (4.0 * l), 0.005, "axial");
    assert_within(axial[1], 3.0 * c / (4.0 * l), 0.005, "axial");
}

#[test]
fn two_span_continuous_beam_bends_at_the_closed_form_frequencies() {
    let l = 50.0;
    let v = build(&spec(
        vec![l, l],
        vec![Support::ROLLER, Support::PINNED, Support::ROLLER],
        l / 24.0,
    ))
    .unwrap();
    let s = section();
    let vertical = frequencies(&v, 2);
    // Two equal spans: the antisymmetric modes are the simply supported span's (λL = π,
    // 2π), the symmetric ones the propped cantilever's (tan λL = tanh λL: 3.9266, 7.0686).
    for (k, lambda_l) in [PI, 3.926_602_312, TAU, 7.068_582_745]
        .into_iter()
        .enumerate()
    {
        assert_within(
            vertical[k],
            beam_hz(lambda_l, l, s.e_pa * s.i_y_m4, 15_000.0),
            BENDING,
            &format!("vertical mode {}", k + 1),
        );
    }
}

#[test]
fn all_modes_hold_all_the_moving_mass_and_a_cut_off_holds_less() {
    let supports = vec![Support::FIXED, Support::PINNED, Support::ROLLER];
    let v = build(&spec(vec![30.0, 40.0], supports.clone(), 5.0)).unwrap();
    for d in 0..3 {
        assert!(
            (v.report.effective_mass_share[d] - 1.0).abs() < 1e-9,
            "direction {d}: {:?}",
            v.report.effective_mass_share
        );
    }
    assert_eq!(
        v.model.effective_mass_share(None).unwrap(),
        v.report.effective_mass_share
    );
    // 14 elements of 5 m: 75 t per inner node, half at the ends. The three supports hold
    // Y and Z (an end, node 7, the other end); X is free at the roller end only.
    let total = 15_000.0 * 70.0;
    let held_yz = 37_500.0 + 75_000.0 + 37_500.0;
    assert!((v.report.moving_mass_kg[1] - (total - held_yz)).abs() < 1e-6);
    assert!((v.report.moving_mass_kg[2] - (total - held_yz)).abs() < 1e-6);
    assert!((v.report.moving_mass_kg[0] - (total - 37_500.0 - 75_000.0)).abs() < 1e-6);
    assert!((v.report.total_mass_kg - 15_000.0 * 70.0).abs() < 1e-6);
    let mut cut = spec(vec![30.0, 40.0], supports, 5.0);
    cut.max_frequency_hz = 5.0;
    let c = build(&cut).unwrap();
    assert!(c.report.modes < v.report.modes);
    assert!(c.model.modes.iter().all(|m| 1.0 / m.period_s <= 5.0));
    assert!(c.report.effective_mass_share.iter().all(|s| *s < 1.0));
    c.model.validate().unwrap();
}

#[test]
fn a_portal_on_two_columns_sways_as_fixed_guided_along_and_cantilevered_across() {
    let (h, l) = (12.0, 40.0);
    let column = Column {
        height_m: h,
        e_pa: 3.0e10,
        g_pa: 1.25e10,
        // Axially stiff enough for the deck not to rock on the columns.
        a_m2: 1.0e4,
        i_x_m4: 2.0,
        i_y_m4: 1.5,
        j_m4: 2.5,
        mass_kg_m: 0.0,
        elements: None,
        bearing: None,
        lumped_mass_kg: None,
        rotary_inertia_kg_m2: None,
    };
    let mut s = spec(
        vec![l],
        vec![
            Support::Column(column.clone()),
            Support::Column(column.clone()),
        ],
        5.0,
    );
    // A deck far stiffer than the columns, without torsional inertia: a rigid mass.
    s.section.i_y_m4 = 1.0e5;
    s.section.i_z_m4 = 1.0e5;
    s.section.a_m2 = 1.0e4;
    s.torsional_inertia_kg_m = Some(0.0);
    let v = build(&s).unwrap();
    let mass = 15_000.0 * l;
    // Along X the deck holds the column tops from rotating: fixed-guided, 12 EI / h³ each.
    let k_x = 2.0 * 12.0 * column.e_pa * column.i_y_m4 / h.powi(3);
    assert_within(
        frequencies(&v, 0)[0],
        (k_x / mass).sqrt() / TAU,
        1e-3,
        "sway along",
    );
    // Across, the deck turns freely about its axis with the column tops: cantilevers, 3 EI / h³.
    let k_y = 2.0 * 3.0 * column.e_pa * column.i_x_m4 / h.powi(3);
    assert_within(
        frequencies(&v, 1)[0],
        (k_y / mass).sqrt() / TAU,
        1e-3,
        "sway across",
    );
    // Everything moves in a portal: the moving mass is the whole deck.
    assert!((v.report.moving_mass_kg[0] - mass).abs() < 1e-6);
}

#[test]
fn supports_that_let_the_deck_slide_are_named() {
    let e = build(&spec(vec![30.0, 30.0], vec![Support::ROLLER; 3], 5.0)).unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with("supports:") && text.contains("rigid body (X"),
        "{text}"
    );
    let e = build(&spec(vec![30.0], vec![Support::PINNED; 3], 5.0)).unwrap_err();
    assert!(e.to_string().contains("3 supports for 1 spans"), "{e}");
    let mut bad = spec(vec![30.0, -2.0], vec![Support::PINNED; 3], 5.0);
    assert!(build(&bad)
        .unwrap_err()
        .to_string()
        .starts_with("spans_m[1]:"));
    bad.spans_m[1] = 30.0;
    bad.damping_ratio = Some(5.0);
    assert!(build(&bad)
        .unwrap_err()
        .to_string()
        .contains("not per cent"));
}

#[test]
fn the_spec_reads_from_json_with_tagged_supports() {
    let text = r#"{"spans_m": [40, 60, 40],
        "section": {"e_pa": 3.3e10, "g_pa": 1.4e10, "a_m2": 7.5, "i_y_m4": 6, "i_z_m4": 60, "j_m4": 12},
        "mass_kg_m": 20000,
        "supports": [{"type": "roller"},
                     {"type": "column", "height_m": 20, "e_pa": 3e10, "g_pa": 1.25e10, "a_m2": 9,
                      "i_x_m4": 6.75, "i_y_m4": 6.75, "j_m4": 11.4, "mass_kg_m": 22500},
                     {"type": "springs", "k_n_m": [0, 1e9, 1e9]},
                     {"type": "roller"}]}"#;
    let s: ViaductSpec = serde_json::from_str(text).unwrap();
    assert_eq!(s.node_spacing_m, 10.0);
    assert!(matches!(s.supports[1], Support::Column(_)));
    let v = build(&s).unwrap();
    assert!(v.report.modes > 10);
    let wrong = text.replace("\"height_m\"", "\"heigth_m\"");
    assert!(serde_json::from_str::<ViaductSpec>(&wrong).is_err());
}

#[test]
fn values_in_wrong_units_are_named_not_taken_for_a_free_deck() {
    let base = || spec(vec![30.0, 30.0], vec![Support::PINNED; 3], 10.0);
    let overflow = |s: ViaductSpec| build(&s).err().map(|e| e.to_string()).unwrap_or_default();
    // Each is refused by its range (src/bounds.rs) before it can overflow the model.
    let mut s = base();
    s.section.e_pa = 1e308;
    assert!(overflow(s).starts_with("section.e_pa: 1e308: give a value in"));
    let mut s = base();
    s.mass_kg_m = 1e-300;
    assert!(overflow(s).starts_with("mass_kg_m: 1e-300: give a value in"));
    let mut s = base();
    s.spans_m = vec![1e-100, 1e-100];
    s.node_spacing_m = 1e-100;
    assert!(overflow(s).starts_with("spans_m[0]: 1e-100: give a value in"));
    let mut s = base();
    s.spans_m = vec![1e12, 1e300];
    assert!(overflow(s).starts_with("spans_m[0]: 1e12"));
    // Spans in range at a fine spacing are refused by counting, not by meshing them.
    let mut s = base();
    s.spans_m = vec![2000.0, 2000.0];
    s.node_spacing_m = 1.0;
    let e = overflow(s);
    assert!(e.contains("deck nodes at 1 m: at most 600"), "{e}");
}

#[test]
fn random_extreme_specs_end_in_an_answer() {
    // On a thread with a deadline: a spec must never hang the eigen-solution or
    // exhaust memory, it must end in modes or in an error.
    let (done, finished) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut rng = crate::input::fuzz::XorShift(0xA076_1D64_78BD_642F);
        const VALUES: [f64; 12] = [
            30.0,
            3.0e10,
            1.5e4,
            1.0,
            0.0,
            -1.0,
            1e-9,
            1e-300,
            1e300,
            f64::NAN,
            f64::INFINITY,
            7.0,
        ];
        let mut pick = |rng: &mut crate::input::fuzz::XorShift, typical: f64| {
            if rng.below(16) == 0 {
                VALUES[rng.below(VALUES.len())]
            } else {
                typical
            }
        };
        let (mut built, mut refused) = (0, 0);
        for _ in 0..400 {
            let spans = 1 + rng.below(3);
            let support = |rng: &mut crate::input::fuzz::XorShift,
                           pick: &mut dyn FnMut(&mut crate::input::fuzz::XorShift, f64) -> f64| {
                match rng.below(5) {
                    0 => Support::PINNED,
                    1 => Support::ROLLER,
                    2 => Support::FIXED,
                    3 => Support::Springs {
                        k_n_m: [pick(rng, 1e9), pick(rng, 1e9), pick(rng, 1e9)],
                        k_rot_n_m_rad: [pick(rng, 0.0), pick(rng, 0.0), pick(rng, 0.0)],
                    },
                    _ => Support::Column(Column {
                        height_m: pick(rng, 20.0),
                        e_pa: pick(rng, 3e10),
                        g_pa: pick(rng, 1.25e10),
                        a_m2: pick(rng, 9.0),
                        i_x_m4: pick(rng, 6.75),
                        i_y_m4: pick(rng, 6.75),
                        j_m4: pick(rng, 11.4),
                        mass_kg_m: pick(rng, 22_500.0),
                        elements: None,
                        bearing: None,
                        lumped_mass_kg: None,
                        rotary_inertia_kg_m2: None,
                    }),
                }
            };
            let supports = (0..spans + usize::from(rng.below(10) != 0))
                .map(|_| support(&mut rng, &mut pick))
                .collect();
            let s = ViaductSpec {
                spans_m: (0..spans).map(|_| pick(&mut rng, 30.0)).collect(),
                section: Section {
                    e_pa: pick(&mut rng, 3e10),
                    g_pa: pick(&mut rng, 1.25e10),
                    a_m2: pick(&mut rng, 6.0),
                    i_y_m4: pick(&mut rng, 4.0),
                    i_z_m4: pick(&mut rng, 30.0),
                    j_m4: pick(&mut rng, 8.0),
                },
                mass_kg_m: pick(&mut rng, 15_000.0),
                torsional_inertia_kg_m: if rng.below(4) == 0 {
                    Some(pick(&mut rng, 1e5))
                } else {
                    None
                },
                supports,
                node_spacing_m: pick(&mut rng, 10.0),
                damping_ratio: Some(pick(&mut rng, 0.05)),
                damping: None,
                max_frequency_hz: pick(&mut rng, 50.0),
                max_modes: None,
            };
            match build(&s) {
                Ok(v) => {
                    built += 1;
                    assert!(v.model.validate().is_ok(), "{s:?}");
                }
                Err(_) => refused += 1,
            }
        }
        let _ = done.send((built, refused));
    });
    let (built, refused) = finished
        .recv_timeout(std::time::Duration::from_secs(120))
        .expect("400 random viaduct specs ended within 120 s");
    // Both outcomes occur: the generator is neither all valid nor all broken.
    assert!(
        built > 10 && refused > 10,
        "built {built}, refused {refused}"
    );
}
