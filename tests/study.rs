//! Studies: their expansion, their parallel runs against the same runs done one by one,
//! PGA scaling against a scaled field, aggregates, fragility and cancellation.

mod common;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use quakedrive::example::{
    example_chainages_m, example_deck_response, example_field, example_ground_motion,
};
use quakedrive::sim::{
    simulate, DeckResponse, ExcitationField, GroundMotion, Measures, Origin, Preset, RiskSummary,
    Scenario, SimdLevel, SolverOptions, VehicleParams,
};
use quakedrive::study::{
    curves, fragility_curves, horizontal_pga_m_s2, ranking, run_all, Axis, ObservedLevel,
    RunMeasures, StudySpec,
};

fn spec(json: serde_json::Value) -> StudySpec {
    serde_json::from_value(json).unwrap()
}

fn run_study(
    fields: &[&ExcitationField],
    spec: &StudySpec,
) -> (Vec<quakedrive::study::StudyRun>, Vec<Option<RiskSummary>>) {
    let runs = spec.expand(fields).unwrap();
    let out = Mutex::new(vec![None; runs.len()]);
    let indices: Vec<usize> = (0..runs.len()).collect();
    run_all(
        fields,
        &runs,
        &indices,
        &SolverOptions::default(),
        SimdLevel::best(),
        &AtomicBool::new(false),
        &|i, r| {
            out.lock().unwrap()[i] = Some(r.unwrap());
        },
    );
    (runs, out.into_inner().unwrap())
}

#[test]
fn the_papers_fig6_study_has_its_642_runs() {
    let field = example_field();
    let study = spec(serde_json::json!({"paper": "fig6"}));
    // One earthquake here: 3 vehicles x (16 speeds + 91 origins); the paper's two make 642.
    let runs = study.expand(&[&field, &field]).unwrap();
    assert_eq!(runs.len(), 642);
    let speeds: Vec<f64> = runs[..16].iter().map(|r| r.scenario.speed_m_s).collect();
    assert_eq!(speeds, (0..16).map(|i| 2.0 * i as f64).collect::<Vec<_>>());
    assert!(runs[..16]
        .iter()
        .all(|r| r.origin_chainage_m == 0.0 && r.scenario.vehicle.name == "car"));
    let origin_sweep: Vec<_> = runs
        .iter()
        .filter(|r| r.scenario.speed_m_s == 20.0 && r.scenario.origin != Origin::ChainageM(0.0))
        .collect();
    assert!(origin_sweep.len() >= 3 * 90 * 2);
}

#[test]
fn parallel_runs_equal_the_same_runs_one_by_one_and_curves_collect_them() {
    let field = example_field();
    let study = spec(serde_json::json!({"sweeps": [
        {"vehicles": ["car", "bus"], "speeds_m_s": [0.0, 10.0, 20.0], "origins": {"nodes": [1, 46]},
         "pga": {"scales": [0.5, 1.0]}}],
        "duration_s": 12.0}));
    let (runs, summaries) = run_study(&[&field], &study);
    assert_eq!(runs.len(), 2 * 3 * 2 * 2);
    for (run, summary) in runs.iter().zip(&summaries) {
        let preset = Preset::from_name(&run.scenario.vehicle.name).unwrap();
        let origin = match run.scenario.origin {
            Origin::DeckNode(n) => Origin::DeckNode(n),
            other => panic!("{other:?}"),
        };
        let mut direct = Scenario::new(
            VehicleParams::preset(preset),
            origin,
            run.scenario.speed_m_s,
        );
        direct.duration_s = Some(12.0);
        direct.excitation_scale = run.scenario.excitation_scale;
        direct.measures = Measures::Window;
        let expected = simulate(&field, &direct, &SolverOptions::default(), None)
            .unwrap()
            .summary;
        common::assert_json_close(
            &serde_json::to_value(summary.as_ref().unwrap()).unwrap(),
            &serde_json::to_value(&expected).unwrap(),
        );
    }
    let done: Vec<(usize, RunMeasures)> = summaries
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let width = runs[i].scenario.vehicle.width_m;
            (i, RunMeasures::new(i, s.as_ref().unwrap(), width, 3.5))
        })
        .collect();
    // Speed curves: per vehicle, origin and scale: 2 x 2 x 2 = 8 of 3 points each.
    let speed = curves(&runs, &done, Axis::SpeedMS);
    assert_eq!(speed.len(), 8);
    assert!(speed
        .iter()
        .all(|c| c.points.len() == 3 && c.points[0].x == 0.0 && c.points[2].x == 20.0));
    for c in &speed {
        for p in &c.points {
            let r = &runs[p.measures.run];
            assert_eq!(r.scenario.vehicle.name, c.vehicle);
            assert_eq!(Some(r.pga_m_s2), c.pga_m_s2);
            assert_eq!(
                p.measures.max_lateral_displacement_m,
                summaries[p.measures.run]
                    .as_ref()
                    .unwrap()
                    .max_lateral_displacement_window
                    .value
            );
        }
    }
    assert_eq!(curves(&runs, &done, Axis::OriginChainageM).len(), 2 * 3 * 2);
    let pga = curves(&runs, &done, Axis::PgaMS2);
    assert_eq!(pga.len(), 2 * 3 * 2);
    let field_pga = horizontal_pga_m_s2(&field);
    assert!(pga
        .iter()
        .all(|c| (c.points[0].x - 0.5 * field_pga).abs() < 1e-12 && c.points[1].x == field_pga));
    // The lane limit is (lane width - vehicle width) / 2.
    let m = &done[0].1;
    assert!((m.lane_limit_m - (3.5 - runs[0].scenario.vehicle.width_m) / 2.0).abs() < 1e-12);
    assert!((m.margin_m - (m.lane_limit_m - m.max_lateral_displacement_m)).abs() < 1e-12);
    let ranked = ranking(&done);
    assert!(ranked.windows(2).all(|w| w[0].margin_m <= w[1].margin_m));
}

#[test]
fn a_scaled_excitation_equals_a_field_whose_accelerations_are_scaled() {
    let ground = example_ground_motion();
    let deck = example_deck_response(&ground).unwrap();
    let field = ExcitationField::new(ground.clone(), Some(deck.clone()));
    let s = 1.7;
    let scale = |v: &[f64]| v.iter().map(|a| a * s).collect::<Vec<f64>>();
    let scaled_ground = GroundMotion::new(
        ground.dt_s(),
        scale(ground.component(0)),
        scale(ground.component(1)),
        scale(ground.component(2)),
    )
    .unwrap();
    // The deck's own arrays, rebuilt from samples at its nodes and steps.
    let chain = example_chainages_m();
    let (n, steps) = (deck.n_nodes(), deck.n_steps());
    let mut axes = [Vec::new(), Vec::new(), Vec::new()];
    for k in 0..steps {
        for &x in &chain {
            let a = deck.sample(x, k as f64 * deck.dt_s());
            for d in 0..3 {
                axes[d].push(a[d] * s);
            }
        }
    }
    assert_eq!(axes[0].len(), n * steps);
    let scaled_deck = DeckResponse::new(chain, deck.dt_s(), &axes[0], &axes[1], &axes[2]).unwrap();
    let scaled_field = ExcitationField::new(scaled_ground, Some(scaled_deck));
    for preset in Preset::ALL {
        let mut a = Scenario::new(VehicleParams::preset(preset), Origin::DeckNode(30), 15.0);
        a.duration_s = Some(15.0);
        let b = a.clone();
        a.excitation_scale = s;
        let by_scale = simulate(&field, &a, &SolverOptions::default(), None)
            .unwrap()
            .summary;
        let by_field = simulate(&scaled_field, &b, &SolverOptions::default(), None)
            .unwrap()
            .summary;
        let (x, y) = (
            by_scale.max_lateral_displacement_window.value,
            by_field.max_lateral_displacement_window.value,
        );
        // Equal up to the rounding of a*s sampled versus (sampled a)*s, amplified a little
        // by the tyres' nonlinearity over the run.
        assert!(
            (x - y).abs() <= 1e-9 * y.max(1e-3),
            "{preset:?}: {x} vs {y}"
        );
        assert_eq!(by_scale.ground_pga.value, by_field.ground_pga.value);
    }
}

#[test]
fn fragility_curves_come_from_pga_sweeps() {
    let field = example_field();
    let study = spec(
        serde_json::json!({"sweeps": [{"vehicles": ["bus"], "speeds_m_s": [0.0, 20.0],
        "origins": {"nodes": [10, 30, 46, 60, 80]}, "pga": {"targets_m_s2": {"from": 1.0, "to": 13.0, "step": 2.0}}}],
        "duration_s": 15.0, "lane_width_m": 3.0}),
    );
    let (runs, summaries) = run_study(&[&field], &study);
    let done: Vec<(usize, RunMeasures)> = summaries
        .iter()
        .enumerate()
        .map(|(i, s)| {
            (
                i,
                RunMeasures::new(
                    i,
                    s.as_ref().unwrap(),
                    runs[i].scenario.vehicle.width_m,
                    3.0,
                ),
            )
        })
        .collect();
    let frag = fragility_curves(&runs, &done);
    assert_eq!(frag.len(), 1);
    let f = &frag[0];
    assert_eq!(f.runs, runs.len());
    assert_eq!(f.observed.len(), 7);
    assert!(
        (f.observed[0].pga_m_s2 - 1.0).abs() < 1e-12
            && (f.observed[6].pga_m_s2 - 13.0).abs() < 1e-9
    );
    // Response grows with PGA: the exceeding fraction never falls much as PGA rises, and
    // the fitted median lies within the levels where the outcomes change.
    // Response grows with PGA: the observed fraction leaving the lane never falls, and it
    // changes between the lowest level (none) and the highest (all).
    assert!(
        f.observed
            .windows(2)
            .all(|w| w[1].fraction >= w[0].fraction),
        "{f:?}"
    );
    assert_eq!(
        (f.observed[0].fraction, f.observed[6].fraction),
        (0.0, 1.0),
        "{f:?}"
    );
    let fit = f.fit.fitted().expect("outcomes overlap: a finite fit");
    // The fitted median lies where the outcomes change, and the fitted curve follows the
    // observed fractions within their binomial scatter (10 runs a level: sd <= 0.16).
    let first_yes = f
        .observed
        .iter()
        .find(|o| o.fraction > 0.0)
        .unwrap()
        .pga_m_s2;
    let last_mixed = f
        .observed
        .iter()
        .rev()
        .find(|o| o.fraction < 1.0)
        .unwrap()
        .pga_m_s2;
    assert!(
        fit.median > first_yes * 0.5 && fit.median < last_mixed * 2.0,
        "{fit:?}"
    );
    for &ObservedLevel {
        pga_m_s2: pga,
        fraction,
        ..
    } in &f.observed
    {
        let p = quakedrive::study::fragility::normal_cdf((pga / fit.median).ln() / fit.dispersion);
        assert!(
            (p - fraction).abs() < 0.35,
            "at {pga}: fit {p}, observed {fraction}"
        );
    }
}

#[test]
fn a_stop_ends_a_study_early() {
    let field = example_field();
    let study = spec(
        serde_json::json!({"sweeps": [{"vehicles": ["bus"], "speeds_m_s": {"from": 0.0, "to": 30.0, "step": 0.25}}]}),
    );
    let runs = study.expand(&[&field]).unwrap();
    assert_eq!(runs.len(), 121);
    let stop = AtomicBool::new(false);
    let finished = AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let indices: Vec<usize> = (0..runs.len()).collect();
    let started = std::time::Instant::now();
    pool.install(|| {
        run_all(
            &[&field],
            &runs,
            &indices,
            &SolverOptions::default(),
            SimdLevel::best(),
            &stop,
            &|_, _| {
                if finished.fetch_add(1, Ordering::SeqCst) == 3 {
                    stop.store(true, Ordering::SeqCst);
                }
            },
        )
    });
    let n = finished.load(Ordering::SeqCst);
    assert!((4..20).contains(&n), "{n} runs finished after the stop");
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
}

#[test]
fn bad_studies_name_the_problem() {
    let field = example_field();
    for (json, says) in [
        (serde_json::json!({}), "needs `paper`"),
        (
            serde_json::json!({"sweeps": [{"vehicles": ["tram"]}]}),
            "sweeps[0].vehicles[0]: vehicle `tram`",
        ),
        (
            serde_json::json!({"sweeps": [{"speeds_m_s": {"from": 0, "to": 10, "step": 0}}]}),
            "sweeps[0].speeds_m_s",
        ),
        (
            serde_json::json!({"sweeps": [{"speeds_m_s": [50.0]}]}),
            "sweeps[0].speeds_m_s[0] = 50 is out of range",
        ),
        (
            serde_json::json!({"sweeps": [{"fields": [3]}]}),
            "sweeps[0].fields: 3",
        ),
        (
            serde_json::json!({"sweeps": [{"origins": {"nodes": [200]}}]}),
            "deck node 200",
        ),
        (
            serde_json::json!({"runs": [{"vehicle": "car", "chainage_m": 10.0, "speed_m_s": 5.0, "field": 1}]}),
            "runs[0].field",
        ),
        (
            serde_json::json!({"lane_width_m": -1.0, "paper": "fig6"}),
            "lane_width_m",
        ),
    ] {
        let e = spec(json.clone()).expand(&[&field]).unwrap_err();
        assert!(e.contains(says), "{json}: {e}");
    }
    assert!(serde_json::from_value::<StudySpec>(serde_json::json!({"sweep": []})).is_err());
}

#[test]
fn a_braking_driver_applies_to_every_run_of_a_study() {
    let field = example_field();
    let braking = spec(
        serde_json::json!({"sweeps": [{"vehicles": ["car"], "speeds_m_s": [10.0, 20.0]}],
        "driver": {"reaction_time_s": 1.0, "deceleration_m_s2": 4.0}, "duration_s": 12.0}),
    );
    let holding = spec(
        serde_json::json!({"sweeps": [{"vehicles": ["car"], "speeds_m_s": [10.0, 20.0]}], "duration_s": 12.0}),
    );
    let (_, braked) = run_study(&[&field], &braking);
    let (_, held) = run_study(&[&field], &holding);
    for (b, h) in braked.iter().zip(&held) {
        let (b, h) = (b.as_ref().unwrap(), h.as_ref().unwrap());
        // Stopped within v t_r + v^2/2a (+6 %), against 12 s at speed.
        assert!(
            b.final_chainage_m < 1.06 * (20.0 + 400.0 / 8.0),
            "{}",
            b.final_chainage_m
        );
        assert!(b.final_chainage_m < 0.6 * h.final_chainage_m);
    }
}
