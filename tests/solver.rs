//! End-to-end checks of the solver core: properties the model must have whatever its
//! parameters (lane keeping, mirror symmetry, determinism), thresholds derived from the
//! equations (sliding, load transfer) and convergence in the time step.

use quakedrive::example::example_field;
use quakedrive::sim::vehicle::GRAVITY_M_S2;
use quakedrive::sim::{
    simulate, Channel, ExcitationField, GroundMotion, HistoryRequest, Origin, Preset, RunOutput,
    Scenario, SimError, SolverOptions, SummaryWindow, VehicleParams,
};

const DT: f64 = 0.01;

/// A road (no bridge) shaken by `f(t) -> [ax, ay, az]` for `duration_s`.
fn road(duration_s: f64, f: impl Fn(f64) -> [f64; 3]) -> ExcitationField {
    let n = (duration_s / DT).round() as usize + 1;
    let samples: Vec<[f64; 3]> = (0..n).map(|k| f(k as f64 * DT)).collect();
    let comp = |d: usize| samples.iter().map(|s| s[d]).collect::<Vec<f64>>();
    ExcitationField::new(
        GroundMotion::new(DT, comp(0), comp(1), comp(2)).unwrap(),
        None,
    )
}

/// Smooth start (half-cosine over `ramp_s`) so that lightly damped oscillators see no
/// transient.
fn ramp(t: f64, ramp_s: f64) -> f64 {
    if t >= ramp_s {
        1.0
    } else {
        0.5 * (1.0 - (std::f64::consts::PI * t / ramp_s).cos())
    }
}

fn run(field: &ExcitationField, scenario: &Scenario) -> RunOutput {
    simulate(field, scenario, &SolverOptions::default(), None).expect("valid scenario")
}

fn car_at(speed_m_s: f64) -> Scenario {
    Scenario::new(
        VehicleParams::preset(Preset::Car),
        Origin::ChainageM(0.0),
        speed_m_s,
    )
}

#[test]
fn without_excitation_every_vehicle_keeps_its_lane() {
    let field = road(60.0, |_| [0.0; 3]);
    for preset in Preset::ALL {
        for speed in [0.0, 30.0] {
            let mut scenario =
                Scenario::new(VehicleParams::preset(preset), Origin::ChainageM(0.0), speed);
            scenario.duration_s = Some(60.0);
            let out = simulate(
                &field,
                &scenario,
                &SolverOptions::default(),
                Some(&HistoryRequest::all(100)),
            )
            .unwrap();
            let s = &out.summary;
            assert!(
                s.max_lateral_displacement.value <= 1e-9,
                "{preset:?} at {speed}: {:?}",
                s.max_lateral_displacement
            );
            assert!(
                s.max_heading.value <= 1e-12,
                "{preset:?} at {speed}: heading {:?}",
                s.max_heading
            );
            assert!(s.sliding_onset_s.is_none() && s.wheel_lift_off.is_empty());
            // It also travels where it should: 60 s at the intended speed.
            assert!(
                (s.final_chainage_m - speed * 60.0).abs() < 1e-3 * speed.max(1.0),
                "{preset:?}: {}",
                s.final_chainage_m
            );
            let per_step = if speed == 0.0 {
                SolverOptions::default().rest_substeps
            } else {
                1
            };
            let dt = SolverOptions::default().dt_s;
            assert_eq!(s.steps, (60.0 / dt).round() as usize * per_step);
            for (_, values) in &out.history.channels {
                assert!(values.iter().all(|v| v.is_finite()));
            }
        }
    }
}

#[test]
fn static_loads_follow_the_axle_positions() {
    let field = road(2.0, |_| [0.0; 3]);
    let out = simulate(
        &field,
        &car_at(0.0),
        &SolverOptions::default(),
        Some(&HistoryRequest::all(1)),
    )
    .unwrap();
    let v = VehicleParams::preset(Preset::Car);
    let m = v.total_mass_kg();
    // Each tyre bears its quarter car (Eqs. 4-5): the body's share by lever arm and one
    // tyre mass. (Splitting the whole mass by lever arm instead put the car's front 1.6 %
    // high and its rear 2.6 % low, issue 17.)
    let front = (0.5 * v.body_mass_kg * v.cg_to_rear_axle_m / v.wheelbase_m() + v.tyre_mass_kg)
        * GRAVITY_M_S2;
    let rear = (0.5 * v.body_mass_kg * v.cg_to_front_axle_m / v.wheelbase_m() + v.tyre_mass_kg)
        * GRAVITY_M_S2;
    let last = |c: Channel| *out.history.channel(c).unwrap().last().unwrap();
    assert!((last(Channel::NormalLoadFl) - front).abs() < 1e-9 * front);
    assert!((last(Channel::NormalLoadFr) - front).abs() < 1e-9 * front);
    assert!((last(Channel::NormalLoadRl) - rear).abs() < 1e-9 * rear);
    assert!((last(Channel::NormalLoadRr) - rear).abs() < 1e-9 * rear);
    let total: f64 = [
        Channel::NormalLoadFl,
        Channel::NormalLoadFr,
        Channel::NormalLoadRl,
        Channel::NormalLoadRr,
    ]
    .into_iter()
    .map(last)
    .sum();
    assert!((total - m * GRAVITY_M_S2).abs() < 1e-9 * total);
}

/// The body's vertical acceleration is that of its centre of gravity: the body's mass
/// times it is the rate of the four corner bodies' vertical momentum (each its share
/// of the body by lever arm, Eqs. 4-5), where the plain mean of the corners is off by
/// the difference of the axles' responses (issue 17 measured 6–7 % of the peak for the car).
#[test]
fn the_vertical_body_acceleration_is_the_centre_of_gravitys() {
    let field = road(6.0, |t| {
        let s = |f: f64| (std::f64::consts::TAU * f * t).sin();
        [0.0, 0.0, ramp(t, 1.0) * (1.5 * s(1.3) + 1.0 * s(2.9))]
    });
    let out = simulate(
        &field,
        &car_at(15.0),
        &SolverOptions::default(),
        Some(&HistoryRequest::all(1)),
    )
    .unwrap();
    let v = VehicleParams::preset(Preset::Car);
    let (lf, lr, l) = (v.cg_to_front_axle_m, v.cg_to_rear_axle_m, v.wheelbase_m());
    let h = |c: Channel| out.history.channel(c).unwrap();
    let cg = h(Channel::BodyAccelVert);
    let corners = [
        h(Channel::BodyAccelVertFl),
        h(Channel::BodyAccelVertFr),
        h(Channel::BodyAccelVertRl),
        h(Channel::BodyAccelVertRr),
    ];
    let share = [
        lr / (2.0 * l),
        lr / (2.0 * l),
        lf / (2.0 * l),
        lf / (2.0 * l),
    ];
    let peak = cg.iter().fold(0.0_f64, |p, a| p.max(a.abs()));
    assert!(peak > 0.5, "the body is shaken: peak {peak} m/s²");
    let mut mean_off = 0.0_f64;
    for k in 0..cg.len() {
        let momentum_rate: f64 = (0..4).map(|i| share[i] * corners[i][k]).sum();
        assert!((cg[k] - momentum_rate).abs() < 1e-12 * peak, "sample {k}");
        let mean: f64 = corners.iter().map(|c| c[k]).sum::<f64>() / 4.0;
        mean_off = mean_off.max((mean - cg[k]).abs());
    }
    // The mean of the corners is another quantity for a car whose CG is not midway.
    assert!(
        mean_off > 0.01 * peak,
        "mean of the corners off by {mean_off}"
    );
}

/// Harmonic lateral shaking of amplitude `a` at 1 Hz after a smooth ramp.
fn lateral_shaking(a: f64) -> ExcitationField {
    road(16.0, move |t| {
        [
            0.0,
            a * ramp(t, 4.0) * (std::f64::consts::TAU * t).sin(),
            0.0,
        ]
    })
}

/// |a_body / a_ground| of the ground-body oscillator (section 4) at 1 Hz.
fn transfer_gain_1hz(v: &VehicleParams) -> f64 {
    let (m, k, c) = (
        v.total_mass_kg(),
        4.0 * v.tyre_stiffness_n_per_m,
        4.0 * v.tyre_damping_n_s_per_m,
    );
    let w = std::f64::consts::TAU;
    let num = (k * k + (w * c).powi(2)).sqrt();
    let den = ((k - w * w * m).powi(2) + (w * c).powi(2)).sqrt();
    num / den
}

#[test]
fn sliding_starts_between_0_9_and_1_1_times_the_friction_limit() {
    for preset in Preset::ALL {
        let v = VehicleParams::preset(preset);
        // Eq. (11): sliding when m |a_transferred| exceeds the friction resistance, the sum
        // of the tyres' peak lateral forces. While the tyres hold, the body accelerates
        // with the road, Eq. (1) gives the roll and the load moved between the sides, and
        // the tyres' load sensitivity lowers the sum: solve m a = F_r(a) by bisection.
        let tyre = v.tyre_model().unwrap();
        let (m, h) = (v.total_mass_kg(), v.cg_height_m);
        let l = v.wheelbase_m();
        let front = 0.5 * m * GRAVITY_M_S2 * v.cg_to_rear_axle_m / l;
        let rear = 0.5 * m * GRAVITY_M_S2 - front;
        let resistance = |a: f64| {
            let phi = m * h * a / (v.roll_stiffness_n_m_per_rad - m * GRAVITY_M_S2 * h);
            let side = v.roll_stiffness_n_m_per_rad * phi / v.track_width_m;
            let (df, dr) = (
                side * v.cg_to_rear_axle_m / l,
                side * v.cg_to_front_axle_m / l,
            );
            [front - df, front + df, rear - dr, rear + dr]
                .iter()
                .map(|&n| tyre.peak_lateral_force_n(n))
                .sum::<f64>()
        };
        let (mut lo, mut hi) = (0.0, 2.0 * GRAVITY_M_S2);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if m * mid > resistance(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let gain = transfer_gain_1hz(&v);
        let at_rest = lo / gain;
        // A moving vehicle is not held rigidly by its tyres (they carry lateral force
        // through slip angles), so less load moves and its threshold lies between the
        // rest value and the one without load transfer.
        let without_transfer = resistance(0.0) / m / gain;
        for speed in [0.0, 20.0] {
            let mut scenario = Scenario::new(v.clone(), Origin::ChainageM(0.0), speed);
            scenario.window = SummaryWindow::Explicit {
                start_s: 0.0,
                end_s: 16.0,
            };
            let (lower, upper) = if speed == 0.0 {
                (at_rest, at_rest)
            } else {
                (at_rest, without_transfer)
            };
            let below = run(&lateral_shaking(0.9 * lower), &scenario).summary;
            let above = run(&lateral_shaking(1.1 * upper), &scenario).summary;
            assert!(
                below.sliding_onset_s.is_none(),
                "{preset:?} at {speed}: slid at 0.9: {below:?}"
            );
            let onset = above
                .sliding_onset_s
                .unwrap_or_else(|| panic!("{preset:?} at {speed}: no sliding at 1.1"));
            assert!(onset > 3.0 && onset < 6.0, "{preset:?}: onset {onset}");
            if speed == 0.0 {
                // At rest, sliding shows in the displacement: far more than the creep of
                // the regularised friction below the limit. (A moving vehicle drifts
                // either way: its tyres need a slip angle to carry any lateral force.)
                assert!(
                    above.max_lateral_displacement.value
                        > 5.0 * below.max_lateral_displacement.value,
                    "{preset:?}: {} vs {}",
                    above.max_lateral_displacement.value,
                    below.max_lateral_displacement.value
                );
                assert!(
                    below.max_lateral_displacement.value < 0.01,
                    "{preset:?}: creep {below:?}"
                );
            }
        }
    }
}

#[test]
fn quasi_static_load_transfer_matches_eq_1() {
    // A vehicle at rest under a slowly applied constant lateral acceleration a (well
    // below the friction limit) carries m a through its tyres; Eq. (1) gives
    // phi = m h a / (K_phi - m g h) and the suspension moves K_phi phi / d between sides.
    let a = 2.0;
    let field = road(20.0, move |t| [0.0, a * ramp(t, 15.0), 0.0]);
    for preset in Preset::ALL {
        let v = VehicleParams::preset(preset);
        let mut scenario = Scenario::new(v.clone(), Origin::ChainageM(0.0), 0.0);
        scenario.duration_s = Some(20.0);
        let out = simulate(
            &field,
            &scenario,
            &SolverOptions::default(),
            Some(&HistoryRequest::all(1)),
        )
        .unwrap();
        let (m, h) = (v.total_mass_kg(), v.cg_height_m);
        let phi = m * h * a / (v.roll_stiffness_n_m_per_rad - m * GRAVITY_M_S2 * h);
        let ltr = 2.0 * v.roll_stiffness_n_m_per_rad * phi / v.track_width_m / (m * GRAVITY_M_S2);
        let roll = out.history.channel(Channel::Roll).unwrap();
        let last = roll[roll.len() - 1];
        // The tyres push the body to +y, its inertia acts to -y... on the body: it rolls
        // outwards, right side down (+phi), as in a left turn.
        assert!(
            (last - phi).abs() < 0.01 * phi,
            "{preset:?}: roll {last} vs {phi}"
        );
        let got = out.summary.max_load_transfer_ratio.value;
        assert!(
            (got - ltr).abs() < 0.01 * ltr,
            "{preset:?}: LTR {got} vs {ltr}"
        );
    }
}

fn negate_lateral(field: &ExcitationField) -> ExcitationField {
    let g = field.ground();
    let neg = |v: &[f64]| v.iter().map(|a| -a).collect::<Vec<f64>>();
    let ground = GroundMotion::new(
        g.dt_s(),
        g.component(0).to_vec(),
        neg(g.component(1)),
        g.component(2).to_vec(),
    )
    .unwrap();
    let deck = field.deck().map(|d| {
        let (n, steps) = (d.n_nodes(), d.n_steps());
        let mut comp = [
            vec![0.0; n * steps],
            vec![0.0; n * steps],
            vec![0.0; n * steps],
        ];
        for k in 0..steps {
            for j in 0..n {
                let a = d.sample(d.chainage_m()[j], k as f64 * d.dt_s());
                comp[0][k * n + j] = a[0];
                comp[1][k * n + j] = -a[1];
                comp[2][k * n + j] = a[2];
            }
        }
        quakedrive::sim::DeckResponse::new(
            d.chainage_m().to_vec(),
            d.dt_s(),
            &comp[0],
            &comp[1],
            &comp[2],
        )
        .unwrap()
    });
    ExcitationField::new(ground, deck)
}

#[test]
fn negating_the_lateral_excitation_negates_the_lateral_response() {
    let field = example_field();
    let mirrored = negate_lateral(&field);
    let request = HistoryRequest {
        decimation: 5,
        channels: vec![Channel::LatDispRel, Channel::Heading, Channel::LongDispRel],
    };
    for preset in Preset::ALL {
        for speed in [0.0, 20.0] {
            let scenario =
                Scenario::new(VehicleParams::preset(preset), Origin::ChainageM(0.0), speed);
            let a = simulate(&field, &scenario, &SolverOptions::default(), Some(&request)).unwrap();
            let b = simulate(
                &mirrored,
                &scenario,
                &SolverOptions::default(),
                Some(&request),
            )
            .unwrap();
            let scale = a.summary.max_lateral_displacement.value.max(1e-6);
            for (ch, sign) in [
                (Channel::LatDispRel, -1.0),
                (Channel::Heading, -1.0),
                (Channel::LongDispRel, 1.0),
            ] {
                let (xa, xb) = (
                    a.history.channel(ch).unwrap(),
                    b.history.channel(ch).unwrap(),
                );
                let worst = xa
                    .iter()
                    .zip(xb)
                    .map(|(p, q)| (p - sign * q).abs())
                    .fold(0.0, f64::max);
                let ch_scale = xa.iter().fold(scale, |m, v| m.max(v.abs()));
                assert!(
                    worst <= 1e-9 * ch_scale,
                    "{preset:?} at {speed}, {}: {worst}",
                    ch.name()
                );
            }
            assert!(
                a.summary.max_lateral_displacement.value > 1e-4,
                "the example shakes the vehicle"
            );
        }
    }
}

#[test]
fn halving_the_time_step_changes_the_headline_by_less_than_2_percent() {
    let field = example_field();
    for preset in Preset::ALL {
        for speed in [0.0, 10.0, 20.0, 30.0] {
            let scenario =
                Scenario::new(VehicleParams::preset(preset), Origin::ChainageM(0.0), speed);
            let coarse = simulate(&field, &scenario, &SolverOptions::default(), None)
                .unwrap()
                .summary;
            let fine_opts = SolverOptions {
                dt_s: 0.5 * SolverOptions::default().dt_s,
                ..SolverOptions::default()
            };
            let fine = simulate(&field, &scenario, &fine_opts, None)
                .unwrap()
                .summary;
            let (c, f) = (
                coarse.max_lateral_displacement_window.value,
                fine.max_lateral_displacement_window.value,
            );
            assert!(
                (c - f).abs() <= 0.02 * f,
                "{preset:?} at {speed} m/s: {c} (default dt) vs {f} (half)"
            );
        }
    }
}

#[test]
fn runs_are_bit_identical() {
    let field = example_field();
    let scenario = Scenario::new(
        VehicleParams::preset(Preset::Bus),
        Origin::DeckNode(23),
        14.0,
    );
    let request = HistoryRequest::all(1);
    let a = simulate(&field, &scenario, &SolverOptions::default(), Some(&request)).unwrap();
    let b = simulate(&field, &scenario, &SolverOptions::default(), Some(&request)).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    for ((_, x), (_, y)) in a.history.channels.iter().zip(&b.history.channels) {
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
}

#[test]
fn strong_vertical_shaking_lifts_wheels_and_loads_stay_non_negative() {
    // 1.5 g vertical at 2 Hz: more than gravity, so the tyres must unload completely.
    let field = road(10.0, |t| {
        [
            0.0,
            0.0,
            1.5 * GRAVITY_M_S2 * ramp(t, 1.0) * (std::f64::consts::TAU * 2.0 * t).sin(),
        ]
    });
    let out = simulate(
        &field,
        &car_at(10.0),
        &SolverOptions::default(),
        Some(&HistoryRequest::all(1)),
    )
    .unwrap();
    assert_eq!(
        out.summary.wheel_lift_off.len(),
        4,
        "{:?}",
        out.summary.wheel_lift_off
    );
    for ch in [
        Channel::NormalLoadFl,
        Channel::NormalLoadFr,
        Channel::NormalLoadRl,
        Channel::NormalLoadRr,
    ] {
        assert!(out.history.channel(ch).unwrap().iter().all(|n| *n >= 0.0));
    }
    for (_, values) in &out.history.channels {
        assert!(values.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn the_window_follows_the_ground_pga_and_the_vehicle_leaves_the_deck() {
    let field = example_field();
    let (t_pga, pga) = field.ground().peak();
    let mut scenario = Scenario::new(
        VehicleParams::preset(Preset::Truck),
        Origin::DeckNode(85),
        30.0,
    );
    scenario.duration_s = Some(20.0);
    let s = run(&field, &scenario).summary;
    assert_eq!((s.window_start_s, s.window_end_s), (t_pga, t_pga + 5.0));
    assert_eq!(s.ground_pga.value, pga);
    assert!(s.started_on_deck);
    // Node 85 is 90 m from the end: at 30 m/s the truck has left once its rear axle is
    // past the end, after ~3 s.
    let left = s.left_deck_at_s.expect("left the deck");
    let node85 = field.deck().unwrap().chainage_m()[84];
    let expected = (1330.0 - node85 + scenario.vehicle.cg_to_rear_axle_m) / 30.0;
    assert!((left - expected).abs() < 0.05, "{left} vs {expected}");
    assert!(s.max_lateral_displacement.value >= s.max_lateral_displacement_window.value);
}

#[test]
fn bad_scenarios_name_the_field() {
    let field = example_field();
    let check = |scenario: Scenario, field_name: &str| match simulate(
        &field,
        &scenario,
        &SolverOptions::default(),
        None,
    ) {
        Err(SimError::InvalidParameter { field, .. }) => assert_eq!(field, field_name),
        other => panic!("{field_name}: {other:?}"),
    };
    check(car_at(41.0), "scenario.speed_m_s");
    check(car_at(f64::NAN), "scenario.speed_m_s");
    let mut s = car_at(10.0);
    s.vehicle.body_mass_kg = 0.0;
    check(s, "vehicle.body_mass_kg");
    let mut s = car_at(10.0);
    s.start_time_s = 1000.0;
    check(s, "scenario.start_time_s");
    let mut s = car_at(10.0);
    s.origin = Origin::ChainageM(f64::INFINITY);
    check(s, "scenario.origin.chainage_m");
    let mut s = car_at(10.0);
    s.origin = Origin::DeckNode(92);
    assert!(matches!(
        simulate(&field, &s, &SolverOptions::default(), None),
        Err(SimError::NoSuchDeckNode {
            node: 92,
            count: 91
        })
    ));
    let bad_dt = SolverOptions {
        dt_s: 0.0,
        ..SolverOptions::default()
    };
    assert!(matches!(
        simulate(&field, &car_at(10.0), &bad_dt, None),
        Err(SimError::InvalidParameter { field, .. }) if field == "solver.dt_s"
    ));
}

/// A three-node deck over [0, 200] m whose nodes all move with `translation(t)` (X, Y, Z)
/// and rotate about X with `torsion(t)` [rad/s^2].
fn rigid_deck(
    duration_s: f64,
    translation: impl Fn(f64) -> [f64; 3],
    torsion: impl Fn(f64) -> f64,
) -> ExcitationField {
    let n = (duration_s / DT).round() as usize + 1;
    let nodes = [0.0, 100.0, 200.0];
    let mut comp = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    for k in 0..n {
        let t = k as f64 * DT;
        for _ in nodes {
            let a = translation(t);
            for d in 0..3 {
                comp[d].push(a[d]);
            }
            comp[3].push(torsion(t));
        }
    }
    let deck = quakedrive::sim::DeckResponse::new(nodes.to_vec(), DT, &comp[0], &comp[1], &comp[2])
        .unwrap()
        .with_torsion(&comp[3])
        .unwrap();
    ExcitationField::new(GroundMotion::zeros(DT, n), Some(deck))
}

#[test]
fn a_lane_off_the_axis_feels_the_deck_torsion() {
    // Torsion theta'' seen from a lane at y0 is the translation y0 theta'' plus the same
    // torsion seen from the deck axis: both runs must give the same wheel loads.
    let theta = |t: f64| 0.3 * ramp(t, 1.0) * (std::f64::consts::TAU * 1.7 * t).sin();
    let y0 = 3.5;
    let offset = rigid_deck(8.0, |_| [0.0; 3], theta);
    let centred = rigid_deck(8.0, |t| [0.0, 0.0, y0 * theta(t)], theta);
    let request = HistoryRequest {
        decimation: 1,
        channels: vec![
            Channel::NormalLoadFl,
            Channel::NormalLoadFr,
            Channel::NormalLoadRr,
            Channel::Roll,
        ],
    };
    let mut a = Scenario::new(
        VehicleParams::preset(Preset::Bus),
        Origin::ChainageM(20.0),
        10.0,
    );
    a.lane_offset_m = y0;
    a.duration_s = Some(8.0);
    let mut b = a.clone();
    b.lane_offset_m = 0.0;
    let ra = simulate(&offset, &a, &SolverOptions::default(), Some(&request)).unwrap();
    let rb = simulate(&centred, &b, &SolverOptions::default(), Some(&request)).unwrap();
    for ((ch, xa), (_, xb)) in ra.history.channels.iter().zip(&rb.history.channels) {
        let worst = xa
            .iter()
            .zip(xb)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        let scale = xa.iter().fold(1e-9, |m: f64, v| m.max(v.abs()));
        assert!(worst <= 1e-9 * scale, "{}: {worst}", ch.name());
    }
    // And the torsion loads the two sides differently.
    let fl = ra.history.channel(Channel::NormalLoadFl).unwrap();
    let fr = ra.history.channel(Channel::NormalLoadFr).unwrap();
    let differ = fl
        .iter()
        .zip(fr)
        .map(|(l, r)| (l - r).abs())
        .fold(0.0, f64::max);
    assert!(
        differ > 100.0,
        "left and right loads differ by only {differ} N"
    );
}

#[test]
fn a_braking_driver_stops_where_kinematics_says_and_stays() {
    // No shaking: after the reaction time the wheels follow the driver's speed profile
    // down to rest, so the stop is at v t_r + v^2 / (2 a) plus what the body runs ahead of
    // its wheels: the longitudinal slip the braking force needs, a few percent at
    // moderate decelerations (kappa = F / C_kappa), never less.
    use quakedrive::sim::DriverBraking;
    let field = road(30.0, |_| [0.0; 3]);
    for (preset, v, t_r, a) in [
        (Preset::Car, 20.0, 1.0, 4.0),
        (Preset::Bus, 14.0, 1.5, 3.0),
        (Preset::Truck, 25.0, 0.8, 3.5),
    ] {
        let mut s = Scenario::new(VehicleParams::preset(preset), Origin::ChainageM(0.0), v);
        s.driver = Some(DriverBraking {
            reaction_time_s: t_r,
            deceleration_m_s2: a,
        });
        let out = simulate(
            &field,
            &s,
            &SolverOptions::default(),
            Some(&HistoryRequest::all(4)),
        )
        .unwrap();
        let expected = v * t_r + v * v / (2.0 * a);
        let stop = out.summary.final_chainage_m;
        assert!(
            stop >= expected - 0.01 && stop < 1.06 * expected,
            "{preset:?}: stopped at {stop} m, kinematics {expected} m"
        );
        // At rest after the stop: the last seconds cover (almost) nothing.
        let x = out.history.channel(Channel::Chainage).unwrap();
        let n = x.len();
        assert!(
            (x[n - 1] - x[n - 1 - n / 10]).abs() < 0.01,
            "{preset:?}: still moving"
        );
        // The intended path is the braking profile: the deviation stays small.
        assert!(
            out.summary.max_longitudinal_deviation.value < 0.05 * expected,
            "{:?}",
            out.summary.max_longitudinal_deviation
        );
        assert!(
            out.summary.max_lateral_displacement.value < 1e-9,
            "straight stop"
        );
    }
    // Out of range: named.
    let mut s = Scenario::new(
        VehicleParams::preset(Preset::Car),
        Origin::ChainageM(0.0),
        20.0,
    );
    s.driver = Some(DriverBraking {
        reaction_time_s: 1.0,
        deceleration_m_s2: 0.0,
    });
    let e = simulate(&field, &s, &SolverOptions::default(), None).unwrap_err();
    assert!(
        e.to_string().contains("scenario.driver.deceleration_m_s2"),
        "{e}"
    );
}

/// `measures: window_on_deck` ends a moving vehicle's run once it has left the deck
/// before its window opened: it is off the deck in its window exactly as when run to the
/// window's end; every other run (on the deck in its window, at rest, braking) is the
/// `window` run bit for bit.
#[test]
fn a_vehicle_that_leaves_the_bridge_before_its_window_ends_there_and_changes_no_answer() {
    use quakedrive::sim::{DriverBraking, Measures, RunEnd, Travel};
    let field = example_field();
    let options = SolverOptions::default();
    let deck = field.deck().expect("the example has a deck");
    let (start, end) = (deck.start_m(), deck.end_m());
    let mut left = 0;
    for preset in Preset::ALL {
        for (k, travel) in [Travel::IncreasingChainage, Travel::DecreasingChainage]
            .into_iter()
            .enumerate()
        {
            for (speed, driver) in [
                (25.0, None),
                (0.0, None),
                (
                    25.0,
                    Some(DriverBraking {
                        reaction_time_s: 0.5,
                        deceleration_m_s2: 6.0,
                    }),
                ),
            ] {
                // From just inside the end it drives towards, to the middle of the deck.
                for f in [0.02, 0.1, 0.5] {
                    let from_exit = f * (end - start);
                    let origin = if k == 0 {
                        end - from_exit
                    } else {
                        start + from_exit
                    };
                    let mut window = Scenario::new(
                        VehicleParams::preset(preset),
                        Origin::ChainageM(origin),
                        speed,
                    );
                    window.travel = travel;
                    window.driver = driver;
                    window.measures = Measures::Window;
                    let on_deck = Scenario {
                        measures: Measures::WindowOnDeck,
                        ..window.clone()
                    };
                    let w = simulate(&field, &window, &options, None).unwrap().summary;
                    let s = simulate(&field, &on_deck, &options, None).unwrap().summary;
                    let what =
                        format!("{preset:?} {travel:?} {speed} m/s {driver:?} at {origin} m");
                    assert_eq!(s.on_deck_in_window, w.on_deck_in_window, "{what}");
                    let early = w.left_deck_at_s.is_some_and(|t| t < w.window_start_s);
                    if early && speed > 0.0 && driver.is_none() {
                        left += 1;
                        assert_eq!(s.end, RunEnd::LeftDeck, "{what}");
                        assert!(!s.on_deck_in_window, "{what}");
                        assert!(s.steps < w.steps, "{what}");
                        assert_eq!(s.left_deck_at_s, w.left_deck_at_s, "{what}");
                        assert_eq!(s.ended_at_s, w.left_deck_at_s.unwrap(), "{what}");
                        assert_eq!(s.max_lateral_displacement_window.value, 0.0, "{what}");
                    } else {
                        assert_eq!(s, w, "{what}");
                    }
                }
            }
        }
    }
    // Both directions, the three classes, from just inside the exit.
    assert_eq!(left, 6);
}

/// `measures: window` ends a run at the last step of its window; the window's measures are
/// those of the whole run, bit for bit (the same steps up to there), and the summary says
/// where and why the run ended.
#[test]
fn a_run_asked_only_for_its_window_ends_with_it_and_loses_nothing_of_it() {
    use quakedrive::sim::{Measures, RunEnd};
    let field = example_field();
    let options = SolverOptions::default();
    for preset in Preset::ALL {
        for speed in [0.0, 20.0] {
            let whole = Scenario::new(
                VehicleParams::preset(preset),
                Origin::ChainageM(10.0),
                speed,
            );
            let window = Scenario {
                measures: Measures::Window,
                ..whole.clone()
            };
            let w = simulate(&field, &whole, &options, None).unwrap().summary;
            let s = simulate(&field, &window, &options, None).unwrap().summary;
            assert_eq!(w.end, RunEnd::EndOfRun);
            assert_eq!(s.end, RunEnd::WindowOver, "{preset:?} {speed}");
            let dt = options.dt_s / if speed == 0.0 { 4.0 } else { 1.0 };
            assert!(
                s.ended_at_s <= s.window_end_s && s.ended_at_s > s.window_end_s - dt,
                "ended at {} for a window ending at {}",
                s.ended_at_s,
                s.window_end_s
            );
            assert!(s.steps < w.steps);
            assert_eq!(
                s.max_lateral_displacement_window,
                w.max_lateral_displacement_window
            );
            assert_eq!(s.on_deck_in_window, w.on_deck_in_window);
            assert!((w.ended_at_s - field.duration_s()).abs() < dt);
        }
    }
    // A window over before the run starts: nothing to step. One to the data's end: the
    // whole run; one beyond it is refused.
    let mut early = Scenario::new(
        VehicleParams::preset(Preset::Car),
        Origin::ChainageM(0.0),
        20.0,
    );
    early.measures = Measures::Window;
    early.window = SummaryWindow::Explicit {
        start_s: 0.0,
        end_s: 1.0,
    };
    early.start_time_s = 2.0;
    let s = simulate(&field, &early, &options, None).unwrap().summary;
    assert_eq!((s.steps, s.end, s.ended_at_s), (0, RunEnd::WindowOver, 2.0));
    early.window = SummaryWindow::Explicit {
        start_s: 0.0,
        end_s: 1e300,
    };
    assert!(simulate(&field, &early, &options, None).is_err());
    early.window = SummaryWindow::Explicit {
        start_s: 0.0,
        end_s: field.duration_s(),
    };
    let s = simulate(&field, &early, &options, None).unwrap().summary;
    assert_eq!(s.end, RunEnd::EndOfRun);
    assert!((s.ended_at_s - 2.0 - (field.duration_s() - 2.0)).abs() < options.dt_s);
}

/// A vehicle parked on the first or the last deck node stays on the deck: it moves by
/// micrometres under the shaking (rolling resistance holds it), far less than any real
/// departure, and must not be reported as leaving the deck in its first sub-step.
#[test]
fn a_vehicle_parked_at_a_deck_end_does_not_leave_the_deck() {
    let field = example_field();
    let last = field.deck().unwrap().chainage_m().len();
    for (node, travel) in [
        (1, quakedrive::sim::Travel::IncreasingChainage),
        (1, quakedrive::sim::Travel::DecreasingChainage),
        (last, quakedrive::sim::Travel::IncreasingChainage),
        (last, quakedrive::sim::Travel::DecreasingChainage),
    ] {
        for preset in Preset::ALL {
            let mut scenario =
                Scenario::new(VehicleParams::preset(preset), Origin::DeckNode(node), 0.0);
            scenario.travel = travel;
            scenario.duration_s = Some(10.0);
            let s = run(&field, &scenario).summary;
            assert!(s.started_on_deck, "node {node}");
            assert_eq!(
                s.left_deck_at_s, None,
                "{preset:?} parked at node {node}, {travel:?}: moved {} m along",
                s.max_longitudinal_deviation.value
            );
        }
    }
}

/// A record whose vertical peak is the larger: the window is anchored on the horizontal
/// PGA by default (as PGA scaling and operators' PGA are), on any component when asked.
#[test]
fn the_window_anchors_on_the_horizontal_pga_unless_asked_otherwise() {
    // Lateral pulse of 1.5 m/s^2 peaking at 2 s, vertical of 4 m/s^2 peaking at 5 s.
    let pulse = |t: f64, at: f64| (-((t - at) / 0.2).powi(2)).exp();
    let field = road(10.0, |t| [0.0, 1.5 * pulse(t, 2.0), 4.0 * pulse(t, 5.0)]);
    let mut scenario = car_at(20.0);
    let s = run(&field, &scenario).summary;
    assert!(
        (s.window_start_s - 2.0).abs() < 1e-9,
        "{}",
        s.window_start_s
    );
    assert!(
        (s.ground_pga.value - 1.5).abs() < 1e-9,
        "{:?}",
        s.ground_pga
    );
    for (component, at, peak) in [
        (quakedrive::sim::PgaComponent::Any, 5.0, 4.0),
        (quakedrive::sim::PgaComponent::Z, 5.0, 4.0),
        (quakedrive::sim::PgaComponent::Y, 2.0, 1.5),
        (quakedrive::sim::PgaComponent::X, 0.0, 0.0),
    ] {
        scenario.window = SummaryWindow::AfterGroundPga {
            duration_s: 5.0,
            component,
        };
        let s = run(&field, &scenario).summary;
        assert!(
            (s.window_start_s - at).abs() < 1e-9,
            "{component:?}: {}",
            s.window_start_s
        );
        assert!((s.window_end_s - at - 5.0).abs() < 1e-9);
        assert!((s.ground_pga.value - peak).abs() < 1e-9, "{component:?}");
    }
}

/// A deck response shorter than the ground motion (computed under another record, or
/// cut short): no run may feel zero where the deck data ended. A run ends at the end of
/// the deck data by default; a duration or a window beyond it is refused, naming both
/// times.
#[test]
fn runs_end_with_the_deck_data_and_nothing_asks_beyond_it() {
    let deck = rigid_deck(10.0, |t| [0.0, 0.5 * (3.0 * t).sin(), 0.0], |_| 0.0)
        .deck()
        .unwrap()
        .clone();
    let n = (20.0 / DT).round() as usize + 1;
    let ground = GroundMotion::new(
        DT,
        vec![0.0; n],
        (0..n).map(|k| 0.5 * (3.0 * k as f64 * DT).sin()).collect(),
        vec![0.0; n],
    )
    .unwrap();
    let field = ExcitationField::new(ground, Some(deck));
    assert_eq!(field.duration_s(), 10.0);
    let mut scenario = car_at(15.0);
    scenario.window = SummaryWindow::Explicit {
        start_s: 1.0,
        end_s: 6.0,
    };
    let s = run(&field, &scenario).summary;
    assert!((s.ended_at_s - 10.0).abs() < 1e-9, "{}", s.ended_at_s);

    scenario.duration_s = Some(15.0);
    let e = simulate(&field, &scenario, &SolverOptions::default(), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("scenario.duration_s = 15") && e.contains("at 10 s") && e.contains("at 15 s"),
        "{e}"
    );
    scenario.duration_s = None;
    scenario.window = SummaryWindow::Explicit {
        start_s: 8.0,
        end_s: 12.0,
    };
    let e = simulate(&field, &scenario, &SolverOptions::default(), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("scenario.window.end_s = 12") && e.contains("at 10 s"),
        "{e}"
    );
    // Up to the data's end is fine.
    scenario.window = SummaryWindow::Explicit {
        start_s: 5.0,
        end_s: 10.0,
    };
    scenario.duration_s = Some(10.0);
    assert!(simulate(&field, &scenario, &SolverOptions::default(), None).is_ok());
}
