//! The batch solver against the scalar one, the reference: every summary measure within
//! 1e-12 (relative, with an absolute floor for measures near zero) on every instruction
//! set this CPU has, for all presets at rest and moving, on the road, on the deck and
//! through a PGA sweep; each vehicle's result independent of its lane and neighbours.

use std::sync::atomic::AtomicBool;

use quakedrive::example::{example_field, example_ground_motion};
use quakedrive::sim::batch::run_class;
use quakedrive::sim::{
    simulate, DriverBraking, ExcitationField, Measures, Origin, Preset, RiskSummary, Scenario,
    SimdLevel, Simulation, SolverOptions, Travel, VehicleParams,
};

/// Summaries of `scenarios` (all of one class) from the batch solver at `level`, in order.
fn batch(
    level: SimdLevel,
    field: &ExcitationField,
    scenarios: &[Scenario],
    options: &SolverOptions,
) -> Vec<RiskSummary> {
    let mut out: Vec<Option<RiskSummary>> = vec![None; scenarios.len()];
    let mut queue = scenarios
        .iter()
        .enumerate()
        .map(|(i, s)| (i, Simulation::new(field, s, options, None).unwrap()));
    let done = run_class(level, &mut queue, &AtomicBool::new(false), &mut |i, s| {
        out[i] = Some(s)
    });
    assert!(done);
    out.into_iter()
        .map(|s| s.expect("every run ends"))
        .collect()
}

/// Every number of a summary with the floor below which it counts as zero.
fn numbers(s: &RiskSummary) -> Vec<(&'static str, f64, f64)> {
    let mut v = vec![
        ("window_start_s", s.window_start_s, 1e-9),
        ("window_end_s", s.window_end_s, 1e-9),
        ("lat_window", s.max_lateral_displacement_window.value, 1e-9),
        (
            "lat_window_t",
            s.max_lateral_displacement_window.time_s,
            1e-9,
        ),
        ("lat", s.max_lateral_displacement.value, 1e-9),
        ("lat_t", s.max_lateral_displacement.time_s, 1e-9),
        ("long", s.max_longitudinal_deviation.value, 1e-9),
        ("long_t", s.max_longitudinal_deviation.time_s, 1e-9),
        ("ltr", s.max_load_transfer_ratio.value, 1e-12),
        ("ltr_t", s.max_load_transfer_ratio.time_s, 1e-9),
        // Angles below a microradian (a roll that matters is 0.01-0.1 rad) count as
        // zero: a barely excited run's 6e-8 rad peak differs in its 12th digit by
        // rounding alone.
        ("roll", s.max_roll.value, 1e-6),
        ("roll_t", s.max_roll.time_s, 1e-9),
        ("heading", s.max_heading.value, 1e-6),
        ("heading_t", s.max_heading.time_s, 1e-9),
        ("final_chainage_m", s.final_chainage_m, 1e-9),
        ("steps", s.steps as f64, 0.0),
        ("ended_at_s", s.ended_at_s, 1e-9),
        ("sliding", s.sliding_onset_s.unwrap_or(-1.0), 1e-9),
        ("left_deck", s.left_deck_at_s.unwrap_or(-1.0), 1e-9),
        ("on_deck_in_window", s.on_deck_in_window as u8 as f64, 0.0),
        ("lift_offs", s.wheel_lift_off.len() as f64, 0.0),
    ];
    for (d, p) in s.peak_felt_accel_m_s2.iter().enumerate() {
        v.push((["felt_x", "felt_y", "felt_z"][d], p.value, 1e-9));
    }
    for l in &s.wheel_lift_off {
        v.push(("lift_off_t", l.time_s, 1e-9));
    }
    v
}

fn assert_close(what: &str, got: &RiskSummary, want: &RiskSummary) {
    assert_eq!(got.end, want.end, "{what}: end");
    let (g, w) = (numbers(got), numbers(want));
    assert_eq!(g.len(), w.len(), "{what}: {got:?}\nvs {want:?}");
    for ((name, a, floor), (_, b, _)) in g.into_iter().zip(w) {
        let tolerance = 1e-12 * b.abs().max(floor);
        assert!(
            (a - b).abs() <= tolerance,
            "{what}: {name} = {a:e}, scalar {b:e} (|diff| {:e} > {tolerance:e})",
            (a - b).abs()
        );
    }
}

/// The scalar solver's summaries, which every level matched.
fn check(
    field: &ExcitationField,
    scenarios: &[Scenario],
    options: &SolverOptions,
) -> Vec<RiskSummary> {
    let reference: Vec<RiskSummary> = scenarios
        .iter()
        .map(|s| simulate(field, s, options, None).unwrap().summary)
        .collect();
    for level in SimdLevel::available() {
        let got = batch(level, field, scenarios, options);
        for (i, (g, r)) in got.iter().zip(&reference).enumerate() {
            assert_close(&format!("{level:?} run {i}"), g, r);
        }
    }
    reference
}

fn short(mut s: Scenario, duration_s: f64) -> Scenario {
    s.duration_s = Some(duration_s);
    s
}

#[test]
fn moving_vehicles_on_the_deck_match_the_scalar_solver() {
    let field = example_field();
    for preset in Preset::ALL {
        let scenarios: Vec<Scenario> = (0..11)
            .map(|i| {
                let mut s = Scenario::new(
                    VehicleParams::preset(preset),
                    Origin::ChainageM(10.0 * i as f64),
                    8.0 + 2.0 * i as f64,
                );
                s.lane_offset_m = if i % 2 == 0 { 1.75 } else { -1.75 };
                if i % 3 == 0 {
                    s.travel = Travel::DecreasingChainage;
                    s.origin = Origin::ChainageM(120.0);
                }
                s.start_time_s = 0.5 * i as f64;
                short(s, 12.0)
            })
            .collect();
        check(&field, &scenarios, &SolverOptions::default());
    }
}

#[test]
fn vehicles_at_rest_and_braking_match_the_scalar_solver() {
    let field = example_field();
    for preset in Preset::ALL {
        let mut scenarios: Vec<Scenario> = (0..6)
            .map(|i| {
                let s = Scenario::new(
                    VehicleParams::preset(preset),
                    Origin::DeckNode(1 + 3 * i),
                    0.0,
                );
                short(s, 8.0)
            })
            .collect();
        check(&field, &scenarios, &SolverOptions::default());
        // A braking driver has the rest sub-steps too: the same class.
        for (i, s) in scenarios.iter_mut().enumerate() {
            s.speed_m_s = 10.0 + 3.0 * i as f64;
            s.origin = Origin::ChainageM(5.0 * i as f64);
            s.driver = Some(DriverBraking {
                reaction_time_s: 0.5 + 0.2 * i as f64,
                deceleration_m_s2: 3.0 + i as f64,
            });
        }
        check(&field, &scenarios, &SolverOptions::default());
    }
}

#[test]
fn a_pga_sweep_on_the_road_and_the_deck_matches_the_scalar_solver() {
    let field = example_field();
    let road = ExcitationField::new(example_ground_motion(), None);
    for preset in Preset::ALL {
        let scenarios: Vec<Scenario> = (0..9)
            .map(|i| {
                let mut s =
                    Scenario::new(VehicleParams::preset(preset), Origin::ChainageM(30.0), 20.0);
                s.excitation_scale = 0.5 * (i + 1) as f64;
                s.measures = Measures::Window;
                s
            })
            .collect();
        check(&field, &scenarios, &SolverOptions::default());
        check(&road, &scenarios, &SolverOptions::default());
    }
}

/// Runs that end when their vehicle has left the bridge before its window (and the
/// others of `window_on_deck`, batched with them) end at the scalar solver's step.
#[test]
fn runs_leaving_the_bridge_before_their_window_end_as_in_the_scalar_solver() {
    let field = example_field();
    let deck = field.deck().expect("the example has a deck");
    let (start, end) = (deck.start_m(), deck.end_m());
    for preset in Preset::ALL {
        let scenarios: Vec<Scenario> = (0..11)
            .map(|i| {
                let mut s = Scenario::new(
                    VehicleParams::preset(preset),
                    Origin::ChainageM(start + (end - start) * i as f64 / 10.0),
                    12.0 + 2.0 * i as f64,
                );
                if i % 2 == 1 {
                    s.travel = Travel::DecreasingChainage;
                }
                s.measures = Measures::WindowOnDeck;
                s
            })
            .collect();
        let ended = check(&field, &scenarios, &SolverOptions::default());
        assert!(
            ended
                .iter()
                .any(|s| s.end == quakedrive::sim::RunEnd::LeftDeck),
            "{preset:?}: some vehicle leaves before its window"
        );
    }
}

#[test]
fn a_vehicle_gets_the_same_bits_whatever_its_lane_and_neighbours() {
    let field = example_field();
    let options = SolverOptions::default();
    let scenarios: Vec<Scenario> = (0..13)
        .map(|i| {
            let s = Scenario::new(
                VehicleParams::preset(Preset::Bus),
                Origin::ChainageM(7.0 * i as f64),
                if i % 4 == 0 { 0.0 } else { 5.0 + i as f64 },
            );
            short(s, 6.0 + 0.25 * i as f64)
        })
        .collect();
    let moving: Vec<Scenario> = scenarios
        .iter()
        .filter(|s| s.speed_m_s > 0.0)
        .cloned()
        .collect();
    for level in SimdLevel::available() {
        let together = batch(level, &field, &moving, &options);
        let mut reversed: Vec<Scenario> = moving.clone();
        reversed.reverse();
        let mut apart = batch(level, &field, &reversed, &options);
        apart.reverse();
        for (i, s) in moving.iter().enumerate() {
            let alone = batch(level, &field, std::slice::from_ref(s), &options);
            assert_eq!(alone[0], together[i], "{level:?} run {i} alone");
            assert_eq!(apart[i], together[i], "{level:?} run {i} reversed");
        }
    }
}

/// The levels found are the CPU's own: none is missed (a silent fallback to a narrower or
/// the scalar path) and none is claimed that the CPU lacks.
#[test]
fn the_instruction_sets_found_are_those_the_cpu_has() {
    let levels = SimdLevel::available();
    assert!(levels.contains(&SimdLevel::Scalar));
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = is_x86_feature_detected!("avx")
            && is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma")
            && is_x86_feature_detected!("bmi1")
            && is_x86_feature_detected!("bmi2")
            && is_x86_feature_detected!("lzcnt")
            && is_x86_feature_detected!("popcnt")
            && is_x86_feature_detected!("sse4.2");
        let avx512 = avx2
            && is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512bw")
            && is_x86_feature_detected!("avx512cd")
            && is_x86_feature_detected!("avx512dq")
            && is_x86_feature_detected!("avx512vl");
        assert_eq!(levels.contains(&SimdLevel::Avx2), avx2, "{levels:?}");
        assert_eq!(levels.contains(&SimdLevel::Avx512), avx512, "{levels:?}");
        let best = if avx512 {
            Some(SimdLevel::Avx512)
        } else if avx2 {
            Some(SimdLevel::Avx2)
        } else {
            None
        };
        assert_eq!(SimdLevel::best(), best);
    }
    for level in &levels {
        assert_eq!(SimdLevel::from_name(level.name()), Ok(*level));
    }
    assert!(SimdLevel::from_name("sse9").unwrap_err().contains("avx512"));
}
