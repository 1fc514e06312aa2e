//! The vehicle seismic response model of the paper, stepped in time.
//!
//! One [`Simulation`] is one vehicle in one excitation field. Each step of `dt`:
//!
//! 1. the excitation is sampled where the vehicle will be (centre of gravity for the
//!    horizontal motion, each axle for the vertical) — section 3;
//! 2. the horizontal road acceleration passes through the ground-body oscillator
//!    (section 4) into the transferred acceleration, whose inertia is the earthquake
//!    force F_xg = m x'', F_yg = m y'' (Eqs. 10, 12), applied as a pseudo-force in the
//!    frame of the road surface;
//! 3. the four quarter cars (Eqs. 4-5) give the dynamic tyre loads; roll and pitch
//!    (Eqs. 1-2) give the load transfer; each normal load is static share + dynamic +
//!    transfer, and a wheel whose load reaches zero has lifted (its forces are zero);
//! 4. the steered wheels turn by the self-aligning torque over K_st, bounded by the
//!    maximum steering angle;
//! 5. the Magic Formula (Eqs. 6-8) gives each tyre's longitudinal and lateral force
//!    from its slip ratio and slip angle, rolling resistance (Eq. 9) acts when the
//!    vehicle is at rest, and the sliding criterion (Eqs. 11-12) is checked;
//! 6. momentum along and across the vehicle axis and yaw (Eqs. 3, 13) are advanced
//!    (linearly implicit in the tyre forces, which are very stiff at low speed), then
//!    heading, course, global velocities and displacements (Eqs. 14-19).
//!
//! `docs/model.md` maps each equation to the lines below and gives every assumption.

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector3};

use super::error::SimError;
use super::excitation::ExcitationField;
use super::linear::{
    GroundBodyTransfer, QuarterCar, QuarterCarParams, QuarterCarState, TransferState,
};
use super::output::{
    Channel, HistoryRequest, LiftOff, Peak, RiskSummary, RunEnd, RunOutput, TimeHistory, Wheel,
};
use super::scenario::{Measures, PgaComponent, Scenario, SolverOptions, SummaryWindow};
use super::tyre::MagicFormulaTyre;
use super::vehicle::GRAVITY_M_S2;

/// Index of the quarter-car discretisation (front or rear axle) of each wheel.
pub(super) const AXLE_OF: [usize; 4] = [0, 0, 1, 1];

/// Constants of one run, fixed at set-up.
#[derive(Debug, Clone)]
pub(super) struct Constants {
    pub(super) dt_s: f64,
    pub(super) n_steps: usize,
    pub(super) start_time_s: f64,
    /// Factor on the sampled excitation (1 unless scaled to a target PGA).
    pub(super) excitation_scale: f64,
    pub(super) origin_chainage_m: f64,
    pub(super) travel_sign: f64,
    /// Lateral position of the lane centre on the deck, +Y [m].
    pub(super) lane_offset_m: f64,
    pub(super) intended_speed_m_s: f64,
    /// The braking driver: braking starts this long after the run starts [s], at this
    /// deceleration [m/s^2].
    pub(super) braking: Option<(f64, f64)>,
    /// Per wheel, the slip ratio at which the tyre gives no longitudinal force under its
    /// static load: the powertrain's offset on the speed it holds.
    pub(super) zero_force_slip: [f64; 4],
    pub(super) mass_kg: f64,
    pub(super) yaw_inertia_kg_m2: f64,
    pub(super) cg_to_front_m: f64,
    pub(super) cg_to_rear_m: f64,
    pub(super) wheelbase_m: f64,
    pub(super) track_m: f64,
    pub(super) cg_height_m: f64,
    pub(super) roll_stiffness_n_m: f64,
    /// K_phi - m g h of Eq. (1).
    pub(super) net_roll_stiffness_n_m: f64,
    /// 2 K (l_f^2 + l_r^2) of Eq. (2).
    pub(super) pitch_stiffness_n_m: f64,
    pub(super) steering_stiffness_n_m: f64,
    pub(super) max_steer_rad: f64,
    pub(super) rolling_resistance: f64,
    pub(super) friction: f64,
    pub(super) low_speed_m_s: f64,
    /// Contact points in the vehicle frame (x forward, y left), paper order 11 12 21 22.
    pub(super) wheel_xy_m: [[f64; 2]; 4],
    pub(super) static_load_n: [f64; 4],
    pub(super) window: (f64, f64),
    /// Why the run ends after `n_steps`.
    pub(super) end: RunEnd,
    /// The run also ends when its vehicle left the deck before the window opened
    /// (`Measures::WindowOnDeck`, a vehicle that holds a speed > 0).
    pub(super) end_when_off_deck: bool,
}

/// Per-step quantities kept for the recorder and the summary.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Diagnostics {
    pub(super) felt_accel: [f64; 3],
    pub(super) transferred_veh: [f64; 2],
    pub(super) body_accel_vert: f64,
    pub(super) body_accel_corner: [f64; 4],
    pub(super) roll_rad: f64,
    pub(super) pitch_rad: f64,
    pub(super) steer_rad: f64,
    pub(super) normal_load_n: [f64; 4],
    pub(super) tan_slip_angle: [f64; 4],
    pub(super) slip_ratio: [f64; 4],
    pub(super) tyre_fx_n: [f64; 4],
    pub(super) tyre_fy_n: [f64; 4],
}

/// The dynamic state.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct State {
    /// Road-relative position of the centre of gravity in the lane frame: along the lane
    /// from the origin, and to the left of the lane centre [m].
    pub(super) along_m: f64,
    pub(super) across_m: f64,
    /// Heading relative to the lane [rad], and its sine and cosine.
    pub(super) heading_rad: f64,
    pub(super) heading_sin_cos: [f64; 2],
    /// Velocity along and across the vehicle axis relative to the road, yaw rate.
    pub(super) u_m_s: f64,
    pub(super) w_m_s: f64,
    pub(super) yaw_rate_rad_s: f64,
    pub(super) quarter: [QuarterCarState; 4],
    pub(super) transfer: [TransferState; 2],
    /// Transferred acceleration at the start of the step (lane frame).
    pub(super) transferred_lane: [f64; 2],
    /// Road accelerations at the start of the step: lane frame (along, across), axles' vertical.
    pub(super) road_accel_lane: [f64; 2],
    pub(super) road_accel_wheel_z: [f64; 4],
    /// Ground contact forces of the last step over m, vehicle frame (x, y): the body's
    /// absolute acceleration that Eqs. (1)-(2) see.
    pub(super) specific_force: [f64; 2],
    /// The same one step earlier.
    pub(super) specific_force_prev: [f64; 2],
    /// Self-aligning torque of the two front tyres, last step.
    pub(super) front_aligning_n_m: f64,
    /// Steering angle of the front wheels (in equilibrium with their aligning torque).
    pub(super) steer_rad: f64,
    /// Deck intervals of the CG and the axles at the last step (lookup hints).
    pub(super) deck_intervals: [usize; 3],
    /// Road motion at the vehicle, integrated from the felt acceleration (lane frame).
    pub(super) road_velocity: [f64; 2],
    pub(super) road_displacement: [f64; 2],
    /// Circumferential speed the powertrain holds each wheel at (unused when free rolling):
    /// constant, or falling while the driver brakes.
    pub(super) wheel_speed_m_s: [f64; 4],
    /// No drive or brake torque: at rest from the start, or after the driver stopped.
    pub(super) free_rolling: bool,
}

/// Running summary.
#[derive(Debug, Clone, Default)]
pub(super) struct Tally {
    pub(super) lateral_window: Peak,
    pub(super) lateral: Peak,
    pub(super) longitudinal: Peak,
    pub(super) sliding_onset_s: Option<f64>,
    pub(super) lift_off: [Option<f64>; 4],
    pub(super) ltr: Peak,
    pub(super) roll: Peak,
    pub(super) heading: Peak,
    pub(super) felt: [Peak; 3],
    pub(super) started_on_deck: bool,
    pub(super) left_deck_at_s: Option<f64>,
    pub(super) on_deck_in_window: bool,
}

/// Recorder of the requested channels, allocated once.
#[derive(Debug, Clone)]
struct Recorder {
    decimation: usize,
    history: TimeHistory,
}

/// One vehicle run, advanced step by step so that callers can report progress and cancel.
#[derive(Debug, Clone)]
pub struct Simulation<'a> {
    pub(super) field: &'a ExcitationField,
    pub(super) k: Constants,
    pub(super) tyre: MagicFormulaTyre,
    pub(super) quarter_cars: [QuarterCar; 2],
    pub(super) transfer: GroundBodyTransfer,
    pub(super) state: State,
    pub(super) diag: Diagnostics,
    pub(super) tally: Tally,
    recorder: Option<Recorder>,
    pub(super) step: usize,
    pub(super) ground_pga: Peak,
}

impl<'a> Simulation<'a> {
    /// Validates the inputs and sets up a run; the vehicle is at its origin at the
    /// scenario's start time, at its intended speed, with all oscillators at rest.
    pub fn new(
        field: &'a ExcitationField,
        scenario: &Scenario,
        options: &SolverOptions,
        history: Option<&HistoryRequest>,
    ) -> Result<Simulation<'a>, SimError> {
        options.validate()?;
        let origin_chainage_m = scenario.validate(field)?;
        let v = &scenario.vehicle;
        let tyre = v.tyre_model()?;
        let (dt, n_steps) = scenario.steps(options, field)?;
        let substeps = scenario.substeps(options);

        let m = v.total_mass_kg();
        let (lf, lr) = (v.cg_to_front_axle_m, v.cg_to_rear_axle_m);
        let wheelbase = lf + lr;
        let half_track = 0.5 * v.track_width_m;
        let wheel_xy_m = [
            [lf, half_track],
            [lf, -half_track],
            [-lr, half_track],
            [-lr, -half_track],
        ];
        let quarter = |share: f64| QuarterCarParams {
            tyre_mass_kg: v.tyre_mass_kg,
            body_mass_kg: v.body_mass_kg * share,
            tyre_stiffness_n_per_m: v.tyre_stiffness_n_per_m,
            suspension_stiffness_n_per_m: v.suspension_stiffness_n_per_m,
            tyre_damping_n_s_per_m: v.tyre_damping_n_s_per_m,
            suspension_damping_n_s_per_m: v.suspension_damping_n_s_per_m,
        };
        // Each corner carries its static share of the body, l_r / 2L at the front, on its
        // own tyre: the quarter cars of Eqs. (4)-(5), whose weights the tyres bear.
        let corners = [quarter(0.5 * lr / wheelbase), quarter(0.5 * lf / wheelbase)];
        let [front_static, rear_static] =
            corners.map(|q| (q.body_mass_kg + q.tyre_mass_kg) * GRAVITY_M_S2);
        let static_load_n = [front_static, front_static, rear_static, rear_static];

        let speed = scenario.speed_m_s;
        let free_rolling = speed == 0.0;
        let low_speed = options.low_speed_m_s;
        let mut wheel_speed_m_s = [0.0; 4];
        let zero_force_slip: [f64; 4] =
            std::array::from_fn(|i| zero_force_slip_ratio(&tyre, static_load_n[i]));
        if !free_rolling {
            // The paper holds the speed constant ("a constant acceleration nullifies
            // rolling resistance"): the powertrain turns each wheel at the speed at which
            // its tyre, under its static load, gives no longitudinal force.
            let den = (speed * speed + low_speed * low_speed).sqrt();
            for (i, ws) in wheel_speed_m_s.iter_mut().enumerate() {
                *ws = speed + zero_force_slip_ratio(&tyre, static_load_n[i]) * den;
            }
        }

        let quarter_cars = corners.map(|q| QuarterCar::new(q, dt));
        let transfer = GroundBodyTransfer::new(
            m,
            4.0 * v.tyre_stiffness_n_per_m,
            4.0 * v.tyre_damping_n_s_per_m,
            dt,
        );

        let component = match scenario.window {
            SummaryWindow::AfterGroundPga { component, .. } => component,
            SummaryWindow::Explicit { .. } => PgaComponent::Horizontal,
        };
        let (pga_t, pga) = field.ground().peak_of(component);
        let ground_pga = Peak {
            value: pga * scenario.excitation_scale,
            time_s: pga_t,
        };
        let window = match scenario.window {
            SummaryWindow::AfterGroundPga { duration_s, .. } => (pga_t, pga_t + duration_s),
            SummaryWindow::Explicit { start_s, end_s } => (start_s, end_s),
        };
        let (n_steps, end) = match scenario.measures {
            Measures::Window | Measures::WindowOnDeck => {
                let last = last_step_in_window(scenario.start_time_s, dt, window.1, n_steps);
                if last < n_steps {
                    (last, RunEnd::WindowOver)
                } else {
                    (n_steps, RunEnd::EndOfRun)
                }
            }
            Measures::WholeRun => (n_steps, RunEnd::EndOfRun),
        };

        let k = Constants {
            dt_s: dt,
            n_steps,
            start_time_s: scenario.start_time_s,
            excitation_scale: scenario.excitation_scale,
            origin_chainage_m,
            travel_sign: scenario.travel.sign(),
            lane_offset_m: scenario.lane_offset_m,
            intended_speed_m_s: speed,
            braking: scenario
                .driver
                .map(|d| (d.reaction_time_s, d.deceleration_m_s2)),
            zero_force_slip,
            mass_kg: m,
            yaw_inertia_kg_m2: v.yaw_inertia_kg_m2,
            cg_to_front_m: lf,
            cg_to_rear_m: lr,
            wheelbase_m: wheelbase,
            track_m: v.track_width_m,
            cg_height_m: v.cg_height_m,
            roll_stiffness_n_m: v.roll_stiffness_n_m_per_rad,
            net_roll_stiffness_n_m: v.roll_stiffness_n_m_per_rad - m * GRAVITY_M_S2 * v.cg_height_m,
            pitch_stiffness_n_m: 2.0 * v.pitch_wheel_rate_n_per_m * (lf * lf + lr * lr),
            steering_stiffness_n_m: v.steering_stiffness_n_m_per_rad,
            max_steer_rad: v.max_steering_angle_rad,
            rolling_resistance: v.rolling_resistance_coefficient,
            friction: v.friction_coefficient,
            low_speed_m_s: low_speed,
            wheel_xy_m,
            static_load_n,
            window,
            end,
            end_when_off_deck: scenario.measures == Measures::WindowOnDeck
                && speed > 0.0
                && scenario.driver.is_none(),
        };

        let recorder = history.map(|h| {
            // Decimation counts steps of `options.dt_s`, whatever the sub-stepping.
            let decimation = h.decimation.max(1) * substeps;
            let capacity = n_steps / decimation + 2;
            Recorder {
                decimation,
                history: TimeHistory {
                    t_s: Vec::with_capacity(capacity),
                    channels: h
                        .channels
                        .iter()
                        .map(|&c| (c, Vec::with_capacity(capacity)))
                        .collect(),
                },
            }
        });

        let mut sim = Simulation {
            field,
            k,
            tyre,
            quarter_cars,
            transfer,
            state: State {
                u_m_s: speed,
                heading_sin_cos: [0.0, 1.0],
                wheel_speed_m_s,
                free_rolling,
                ..State::default()
            },
            diag: Diagnostics::default(),
            tally: Tally::default(),
            recorder,
            step: 0,
            ground_pga,
        };
        sim.initialise();
        Ok(sim)
    }

    fn initialise(&mut self) {
        let t = self.k.start_time_s;
        let (x_cg, x_front, x_rear) = self.chainages(self.state.along_m, self.state.heading_rad);
        let [cg, front, rear] = self
            .field
            .sample_points([x_cg, x_front, x_rear], t)
            .map(|p| p.map(|a| a * self.k.excitation_scale));
        let s = self.k.travel_sign;
        self.state.road_accel_lane = [s * cg[0], s * cg[1]];
        self.state.road_accel_wheel_z = self.wheel_vertical_accel(front, rear);
        self.diag.felt_accel = [cg[0], cg[1], cg[2]];
        self.diag.normal_load_n = self.k.static_load_n;
        self.tally.started_on_deck = self.on_deck(x_front, x_rear);
        self.observe(t, x_front, x_rear);
        self.record(t, x_cg);
    }

    /// Number of steps done and to do in all.
    pub fn progress(&self) -> (usize, usize) {
        (self.step, self.k.n_steps)
    }

    /// Whether every step has been taken (or the vehicle left the deck before its
    /// window, where only that window on the bridge was asked).
    pub fn is_done(&self) -> bool {
        self.step >= self.k.n_steps || self.left_deck_before_window()
    }

    fn left_deck_before_window(&self) -> bool {
        self.k.end_when_off_deck
            && self
                .tally
                .left_deck_at_s
                .is_some_and(|t| t < self.k.window.0)
    }

    /// Advances up to `steps` steps; returns false once the run is complete.
    pub fn advance(&mut self, steps: usize) -> bool {
        for _ in 0..steps {
            if self.is_done() {
                return false;
            }
            self.step_once();
        }
        !self.is_done()
    }

    /// Runs to the end.
    pub fn run_to_end(&mut self) {
        while !self.is_done() {
            self.step_once();
        }
    }

    /// Vertical road acceleration under each wheel from the deck motion at its axle: the
    /// translation plus the torsional acceleration times the wheel's lateral position on
    /// the deck (lane offset and the wheel's place across the vehicle).
    #[inline]
    fn wheel_vertical_accel(&self, front: [f64; 4], rear: [f64; 4]) -> [f64; 4] {
        let k = &self.k;
        let across = self.state.across_m;
        let mut z = [0.0; 4];
        for (i, zi) in z.iter_mut().enumerate() {
            let axle = if i < 2 { &front } else { &rear };
            let y_deck = k.lane_offset_m + k.travel_sign * (across + k.wheel_xy_m[i][1]);
            *zi = axle[2] + axle[3] * y_deck;
        }
        z
    }

    /// Chainage of the centre of gravity and of the front and rear axles.
    #[inline]
    fn chainages(&self, along_m: f64, heading_rad: f64) -> (f64, f64, f64) {
        let s = self.k.travel_sign;
        let x_cg = self.k.origin_chainage_m + s * along_m;
        let c = heading_rad.cos();
        (
            x_cg,
            x_cg + s * self.k.cg_to_front_m * c,
            x_cg - s * self.k.cg_to_rear_m * c,
        )
    }

    // Wheel- and axis-indexed arrays are walked in parallel; an index reads clearer
    // than zipping five of them.
    #[allow(clippy::needless_range_loop)]
    fn step_once(&mut self) {
        let k = &self.k;
        let dt = k.dt_s;
        let st = &mut self.state;
        let t_next = k.start_time_s + (self.step + 1) as f64 * dt;

        // 1. Excitation where the vehicle will be at the end of the step (a first-order
        //    prediction of the position; the error is O(dt^2) in chainage).
        let [sin_h, cos_h] = st.heading_sin_cos;
        let along_pred = st.along_m + dt * (st.u_m_s * cos_h - st.w_m_s * sin_h);
        let s = k.travel_sign;
        let x_cg = k.origin_chainage_m + s * along_pred;
        let (x_front, x_rear) = (
            x_cg + s * k.cg_to_front_m * cos_h,
            x_cg - s * k.cg_to_rear_m * cos_h,
        );
        let [cg, front, rear] = self
            .field
            .sample_points_hinted(
                [x_cg, x_front, x_rear],
                t_next,
                &mut self.state.deck_intervals,
            )
            .map(|p| p.map(|a| a * k.excitation_scale));
        let felt = [cg[0], cg[1], cg[2]];
        let z_wheel = self.wheel_vertical_accel(front, rear);
        let k = &self.k;
        let st = &mut self.state;
        let road_lane = [s * felt[0], s * felt[1]];
        if let (Some((reaction_s, decel)), false) = (k.braking, st.free_rolling) {
            // The braking driver: the speed the wheels are held at falls at the asked
            // deceleration; once it is zero and the vehicle has stopped (below the
            // low-speed threshold) the brakes are released and the vehicle is at rest,
            // free rolling against rolling resistance (Eq. 9) as in the paper.
            let t_run = (self.step + 1) as f64 * k.dt_s;
            let v = (k.intended_speed_m_s - decel * (t_run - reaction_s).max(0.0)).max(0.0);
            if v == 0.0 && st.u_m_s.abs() < k.low_speed_m_s {
                st.free_rolling = true;
            } else {
                // At v = 0 the brakes hold the wheels until the vehicle has stopped.
                let den = (v * v + k.low_speed_m_s * k.low_speed_m_s).sqrt();
                for (ws, slip) in st.wheel_speed_m_s.iter_mut().zip(k.zero_force_slip) {
                    *ws = v + slip * den;
                }
            }
        }

        // 2. Ground-body transfer (section 4), lane frame; rotate into the vehicle frame.
        let mut transferred_lane = [0.0; 2];
        for d in 0..2 {
            st.transfer[d] =
                self.transfer
                    .step(&st.transfer[d], st.road_accel_lane[d], road_lane[d]);
            transferred_lane[d] = self.transfer.body_accel_m_s2(&st.transfer[d]);
        }
        let to_vehicle = |a: [f64; 2]| [cos_h * a[0] + sin_h * a[1], -sin_h * a[0] + cos_h * a[1]];
        let [a_tr_x, a_tr_y] = to_vehicle(transferred_lane);
        let m = k.mass_kg;
        // Eqs. (10), (12): the earthquake force; in the road's frame it acts as the
        // inertial pseudo-force -m a_transferred. The sliding check uses its value at the
        // end of the step; the momentum update its mean over the step (the trapezoidal
        // impulse), which keeps the forcing second-order accurate in dt.
        let f_yg = -m * a_tr_y;
        let mean = to_vehicle([
            0.5 * (st.transferred_lane[0] + transferred_lane[0]),
            0.5 * (st.transferred_lane[1] + transferred_lane[1]),
        ]);
        let (impulse_x, impulse_y) = (-m * mean[0], -m * mean[1]);
        st.transferred_lane = transferred_lane;

        // 3. Vertical: quarter cars (Eqs. 4-5), one per wheel, each under its axle.
        let mut dynamic_load = [0.0; 4];
        let mut body_corner = [0.0; 4];
        for i in 0..4 {
            let axle = AXLE_OF[i];
            let qc = &self.quarter_cars[axle];
            st.quarter[i] = qc.step(&st.quarter[i], st.road_accel_wheel_z[i], z_wheel[i]);
            dynamic_load[i] = qc.dynamic_tyre_load_n(&st.quarter[i]);
            body_corner[i] = qc.body_accel_m_s2(&st.quarter[i]);
        }
        //    The body's vertical acceleration at the centre of gravity: the rigid body
        //    through its corners, the CG midway across and l_f behind the front axle.
        let body_vert = (k.cg_to_rear_m * 0.5 * (body_corner[0] + body_corner[1])
            + k.cg_to_front_m * 0.5 * (body_corner[2] + body_corner[3]))
            / k.wheelbase_m;

        //    Roll (Eq. 1) and pitch (Eq. 2) from the body's acceleration, and the load
        //    transfer they cause: the roll moment K_phi phi shared by the axles in
        //    proportion to their static loads, the pitch moment over the wheelbase.
        //    Eqs. (1)-(2) are algebraic in the acceleration that this step's tyre forces
        //    produce. A one-step lag would put the load transfer out of phase with the
        //    traction forces and rectify their product into a spurious yaw drift, so the
        //    acceleration is extrapolated from the last two steps; since the ground cannot
        //    push harder than friction allows, the extrapolation is bounded by it (where
        //    stick-slip makes the contact force jump, the raw extrapolation overshoots).
        let h = k.cg_height_m;
        let vertical_total: f64 = (0..4).map(|i| k.static_load_n[i] + dynamic_load[i]).sum();
        let bound = 1.1 * k.friction * vertical_total.max(0.0) / m;
        let sigma = [
            (2.0 * st.specific_force[0] - st.specific_force_prev[0]).clamp(-bound, bound),
            (2.0 * st.specific_force[1] - st.specific_force_prev[1]).clamp(-bound, bound),
        ];
        let roll = m * h * sigma[1] / k.net_roll_stiffness_n_m;
        let pitch = -m * h * sigma[0] / k.pitch_stiffness_n_m;
        let side_transfer = k.roll_stiffness_n_m * roll / k.track_m;
        let front_side = side_transfer * k.cg_to_rear_m / k.wheelbase_m;
        let rear_side = side_transfer * k.cg_to_front_m / k.wheelbase_m;
        let axle_transfer = 0.5 * k.pitch_stiffness_n_m * (-pitch) / k.wheelbase_m;
        let transfer_n = [
            -front_side - axle_transfer,
            front_side - axle_transfer,
            -rear_side + axle_transfer,
            rear_side + axle_transfer,
        ];
        let mut normal = [0.0; 4];
        for i in 0..4 {
            normal[i] = (k.static_load_n[i] + dynamic_load[i] + transfer_n[i]).max(0.0);
        }

        // 4. Steering compliance: the aligning torque of the front tyres turns them
        //    against K_st, within the maximum steering angle (no driver input). The angle
        //    is in equilibrium with the torque it produces, which depends on the angle
        //    (for a bus the loop gain dMz/ddelta / K_st is about 0.6), so the steering is
        //    solved with the momentum: linearised, delta follows the state through
        //    d(delta) = dMz/dq . dq / (K_st - dMz/ddelta), which enters the Jacobian.
        let steer = st.steer_rad;

        // 5. Tyre forces (Eqs. 6-9) and their Jacobian with respect to (u, w, r).
        let (u, w, r) = (st.u_m_s, st.w_m_s, st.yaw_rate_rad_s);
        let mut generalised = Vector3::zeros();
        let mut jacobian = Matrix3::zeros();
        let mut front_aligning = 0.0;
        // -d(Mz)/d(delta) of the front pair, d(Mz)/dq, and d(G)/d(delta).
        let mut front_aligning_stiffness = 0.0;
        let mut aligning_q = Vector3::zeros();
        let mut generalised_delta = Vector3::zeros();
        let (sin_d, cos_d) = steer.sin_cos();
        let v_low2 = k.low_speed_m_s * k.low_speed_m_s;
        for i in 0..4 {
            let [px, py] = k.wheel_xy_m[i];
            let (sd, cd) = if i < 2 { (sin_d, cos_d) } else { (0.0, 1.0) };
            let vbx = u - r * py;
            let vby = w + r * px;
            let vx = cd * vbx + sd * vby;
            let vy = -sd * vbx + cd * vby;
            let den = (vx * vx + v_low2).sqrt();
            // tan(alpha) is what the Magic Formula takes (Pacejka 4.E3).
            let tan_alpha = vy / den;
            let kappa = if st.free_rolling {
                0.0
            } else {
                (st.wheel_speed_m_s[i] - vx) / den
            };
            self.diag.tan_slip_angle[i] = tan_alpha;
            self.diag.slip_ratio[i] = kappa;
            let n = normal[i];
            if n <= 0.0 {
                // Lifted wheel: no contact, no force.
                self.diag.tyre_fx_n[i] = 0.0;
                self.diag.tyre_fy_n[i] = 0.0;
                continue;
            }
            // The right-hand tyres are mounted mirrored, as on a real vehicle, so that the
            // tyre's own asymmetry (ply-steer, conicity) cancels between the sides.
            // Only the steered wheels need the aligning torque.
            let mirrored = py < 0.0;
            let front = i < 2;
            let lat =
                self.tyre
                    .lateral_tan(n, if mirrored { -tan_alpha } else { tan_alpha }, front);
            let (fy, dfy_dtan, mz) = if mirrored {
                (
                    -lat.force_n,
                    lat.stiffness_n_per_rad,
                    -lat.aligning_torque_n_m,
                )
            } else {
                (
                    lat.force_n,
                    lat.stiffness_n_per_rad,
                    lat.aligning_torque_n_m,
                )
            };
            let (mut fx, mut dfx_dvx) = if st.free_rolling {
                (0.0, 0.0)
            } else {
                let lon = self.tyre.longitudinal(n, kappa);
                let dkappa_dvx = -1.0 / den - (st.wheel_speed_m_s[i] - vx) * vx / (den * den * den);
                (lon.force_n, lon.stiffness_n * dkappa_dvx)
            };
            if st.free_rolling {
                // Eq. (9): rolling resistance against the motion, for a vehicle at rest;
                // the regularised sign vx / sqrt(vx^2 + v_low^2) keeps it smooth.
                let c = k.rolling_resistance * n;
                fx -= c * vx / den;
                dfx_dvx -= c * v_low2 / (den * den * den);
            }
            if front {
                front_aligning += mz;
            }
            self.diag.tyre_fx_n[i] = fx;
            self.diag.tyre_fy_n[i] = fy;
            let dtan_dvy = 1.0 / den;
            let dtan_dvx = -tan_alpha * vx / (den * den);
            // d(fx, fy)/d(vx, vy) in the wheel frame, then rotated to the body frame.
            let d_wheel = Matrix2::new(dfx_dvx, 0.0, dfy_dtan * dtan_dvx, dfy_dtan * dtan_dvy);
            let rot = Matrix2::new(cd, -sd, sd, cd);
            let d_body = rot * d_wheel * rot.transpose();
            let fbx = cd * fx - sd * fy;
            let fby = sd * fx + cd * fy;
            // Eq. (3): yaw moment of the tyre forces about the centre of gravity.
            generalised += Vector3::new(fbx, fby, px * fby - py * fbx);
            let p = Matrix2x3::new(1.0, 0.0, -py, 0.0, 1.0, px);
            jacobian += p.transpose() * d_body * p;
            if front {
                // Turning the wheel by d(delta) changes its velocity in the wheel frame by
                // (vy, -vx) d(delta) and turns its forces with it.
                let dv_ddelta = nalgebra::Vector2::new(vy, -vx);
                let dfw_ddelta = d_wheel * dv_ddelta;
                let drot = Matrix2::new(-sd, -cd, cd, -sd);
                let dfb_ddelta = drot * nalgebra::Vector2::new(fx, fy) + rot * dfw_ddelta;
                generalised_delta += p.transpose() * dfb_ddelta;
                // Mz ~ -t Fy: its slopes follow the lateral force's (the leading term).
                let t = lat.pneumatic_trail_m;
                let dfy_dvw = d_wheel.row(1);
                front_aligning_stiffness += t * (dfy_dvw * dv_ddelta)[0];
                aligning_q -= (dfy_dvw * rot.transpose() * p).transpose() * t;
            }
        }
        let steer_denominator = k.steering_stiffness_n_m + front_aligning_stiffness.max(0.0);
        if steer.abs() < k.max_steer_rad {
            jacobian += generalised_delta * aligning_q.transpose() / steer_denominator;
        }

        // Eqs. (11)-(12): the vehicle slides once the earthquake's lateral force exceeds
        // the friction resistance F_r: the most lateral force the four tyres can carry
        // under their present loads (their Magic Formula peaks, mu falling with load).
        let resistance: f64 = normal
            .iter()
            .map(|&n| self.tyre.peak_lateral_force_n(n))
            .sum();
        if self.tally.sliding_onset_s.is_none() && f_yg.abs() > resistance {
            self.tally.sliding_onset_s = Some(t_next);
        }

        // 6. Momentum (Eq. 13 along the axis, its lateral counterpart, Eq. 3 for yaw),
        //    linearly implicit in the tyre forces:
        //    (M - dt J) dq = dt f(q_n).
        let rhs = Vector3::new(
            generalised[0] + impulse_x + m * w * r,
            generalised[1] + impulse_y - m * u * r,
            generalised[2],
        );
        let mass = Matrix3::from_diagonal(&Vector3::new(m, m, k.yaw_inertia_kg_m2));
        let lhs = mass - jacobian * dt;
        // A 3x3 system: the closed-form inverse is cheaper than a factorisation. The tyre
        // Jacobian is dissipative below the Magic Formula's peak, so lhs is regular; the
        // explicit step only guards the degenerate case.
        let dq = match lhs.try_inverse() {
            Some(inv) => inv * (rhs * dt),
            None => Vector3::new(rhs[0] / m, rhs[1] / m, rhs[2] / k.yaw_inertia_kg_m2) * dt,
        };
        st.u_m_s += dq[0];
        st.w_m_s += dq[1];
        st.yaw_rate_rad_s += dq[2];
        let contact_next = generalised + jacobian * dq;
        st.specific_force_prev = st.specific_force;
        st.specific_force = [contact_next[0] / m, contact_next[1] / m];
        st.front_aligning_n_m = front_aligning;
        // The angle at the end of the step: one Newton step on K_st delta = Mz(delta)
        // plus its change with the state.
        let residual = front_aligning - k.steering_stiffness_n_m * steer;
        st.steer_rad = (steer + (residual + aligning_q.dot(&dq)) / steer_denominator)
            .clamp(-k.max_steer_rad, k.max_steer_rad);

        //    Eqs. (16), (19): heading accumulates the yaw increments; the course is the
        //    heading plus the body slip angle. Eqs. (14)-(15), (17)-(18): global
        //    velocities and displacements (semi-implicit Euler, as the paper's D_i uses v_i).
        st.heading_rad += dt * st.yaw_rate_rad_s;
        let (sin_h, cos_h) = st.heading_rad.sin_cos();
        st.heading_sin_cos = [sin_h, cos_h];
        st.along_m += dt * (st.u_m_s * cos_h - st.w_m_s * sin_h);
        st.across_m += dt * (st.u_m_s * sin_h + st.w_m_s * cos_h);

        // Road motion under the vehicle, for the absolute displacements (trapezoidal rule).
        for d in 0..2 {
            let v_prev = st.road_velocity[d];
            st.road_velocity[d] += 0.5 * dt * (st.road_accel_lane[d] + road_lane[d]);
            st.road_displacement[d] += 0.5 * dt * (v_prev + st.road_velocity[d]);
        }
        st.road_accel_lane = road_lane;
        st.road_accel_wheel_z = z_wheel;

        self.diag.felt_accel = felt;
        self.diag.transferred_veh = [a_tr_x, a_tr_y];
        self.diag.body_accel_vert = body_vert;
        self.diag.body_accel_corner = body_corner;
        self.diag.roll_rad = roll;
        self.diag.pitch_rad = pitch;
        self.diag.steer_rad = steer;
        self.diag.normal_load_n = normal;

        self.step += 1;
        let (x_cg_now, x_front_now, x_rear_now) =
            self.chainages(self.state.along_m, self.state.heading_rad);
        self.observe(t_next, x_front_now, x_rear_now);
        if let Some(rec) = &self.recorder {
            if self.step.is_multiple_of(rec.decimation) || self.step == self.k.n_steps {
                self.record(t_next, x_cg_now);
            }
        }
    }

    fn longitudinal_deviation_m(&self) -> f64 {
        let t = self.step as f64 * self.k.dt_s;
        let v0 = self.k.intended_speed_m_s;
        // The intended path: constant speed, or the braking driver's stopping profile.
        let intended = match self.k.braking {
            None => v0 * t,
            Some((reaction_s, decel)) => {
                let braking = (t - reaction_s).clamp(0.0, v0 / decel);
                v0 * t.min(reaction_s) + v0 * braking - 0.5 * decel * braking * braking
            }
        };
        self.state.along_m - intended
    }

    /// Whether the vehicle is on the deck: while either axle is. A vehicle has left the
    /// bridge once its last wheels are off it, and one parked at an end node (its centre
    /// of gravity at the end, rolling a few centimetres either way under the shaking)
    /// stays on it.
    fn on_deck(&self, x_front: f64, x_rear: f64) -> bool {
        self.field.on_deck(x_front) || self.field.on_deck(x_rear)
    }

    /// Updates the running summary with the state at record time `t`, the axles at
    /// chainages `x_front` and `x_rear`.
    fn observe(&mut self, t: f64, x_front: f64, x_rear: f64) {
        let on_deck = self.on_deck(x_front, x_rear);
        let lateral = self.state.across_m;
        let dev = self.longitudinal_deviation_m();
        let tally = &mut self.tally;
        tally.lateral.update(lateral, t);
        if t >= self.k.window.0 && t <= self.k.window.1 {
            tally.lateral_window.update(lateral, t);
            if !tally.on_deck_in_window && on_deck {
                tally.on_deck_in_window = true;
            }
        }
        tally.longitudinal.update(dev, t);
        tally.roll.update(self.diag.roll_rad, t);
        tally.heading.update(self.state.heading_rad, t);
        for d in 0..3 {
            tally.felt[d].update(self.diag.felt_accel[d], t);
        }
        let n = &self.diag.normal_load_n;
        let total: f64 = n.iter().sum();
        let ltr = if total > 0.0 {
            (n[1] + n[3] - n[0] - n[2]) / total
        } else {
            1.0
        };
        tally.ltr.update(ltr, t);
        for (i, lifted) in tally.lift_off.iter_mut().enumerate() {
            if lifted.is_none() && n[i] <= 0.0 {
                *lifted = Some(t);
            }
        }
        if tally.started_on_deck && tally.left_deck_at_s.is_none() && !on_deck {
            tally.left_deck_at_s = Some(t);
        }
    }

    fn record(&mut self, t: f64, x_cg: f64) {
        let dev = self.longitudinal_deviation_m();
        let Some(rec) = self.recorder.as_mut() else {
            return;
        };
        let st = &self.state;
        let d = &self.diag;
        rec.history.t_s.push(t);
        for (channel, values) in rec.history.channels.iter_mut() {
            let value = match channel {
                Channel::Chainage => x_cg,
                Channel::FeltAccelX => d.felt_accel[0],
                Channel::FeltAccelY => d.felt_accel[1],
                Channel::FeltAccelZ => d.felt_accel[2],
                Channel::BodyAccelLong => st.specific_force[0],
                Channel::BodyAccelLat => st.specific_force[1],
                Channel::BodyAccelVert => d.body_accel_vert,
                Channel::BodyAccelVertFl => d.body_accel_corner[0],
                Channel::BodyAccelVertFr => d.body_accel_corner[1],
                Channel::BodyAccelVertRl => d.body_accel_corner[2],
                Channel::BodyAccelVertRr => d.body_accel_corner[3],
                Channel::TransferredAccelLong => d.transferred_veh[0],
                Channel::TransferredAccelLat => d.transferred_veh[1],
                Channel::LongDispRel => dev,
                Channel::LatDispRel => st.across_m,
                Channel::LongDispAbs => dev + st.road_displacement[0],
                Channel::LatDispAbs => st.across_m + st.road_displacement[1],
                Channel::Heading => st.heading_rad,
                Channel::YawRate => st.yaw_rate_rad_s,
                Channel::Speed => st.u_m_s,
                Channel::LateralVelocity => st.w_m_s,
                Channel::Roll => d.roll_rad,
                Channel::Pitch => d.pitch_rad,
                Channel::Steer => d.steer_rad,
                Channel::NormalLoadFl => d.normal_load_n[0],
                Channel::NormalLoadFr => d.normal_load_n[1],
                Channel::NormalLoadRl => d.normal_load_n[2],
                Channel::NormalLoadRr => d.normal_load_n[3],
                Channel::SlipAngleFl => d.tan_slip_angle[0].atan(),
                Channel::SlipAngleFr => d.tan_slip_angle[1].atan(),
                Channel::SlipAngleRl => d.tan_slip_angle[2].atan(),
                Channel::SlipAngleRr => d.tan_slip_angle[3].atan(),
                Channel::SlipRatioFl => d.slip_ratio[0],
                Channel::SlipRatioFr => d.slip_ratio[1],
                Channel::SlipRatioRl => d.slip_ratio[2],
                Channel::SlipRatioRr => d.slip_ratio[3],
                Channel::TyreFxFl => d.tyre_fx_n[0],
                Channel::TyreFxFr => d.tyre_fx_n[1],
                Channel::TyreFxRl => d.tyre_fx_n[2],
                Channel::TyreFxRr => d.tyre_fx_n[3],
                Channel::TyreFyFl => d.tyre_fy_n[0],
                Channel::TyreFyFr => d.tyre_fy_n[1],
                Channel::TyreFyRl => d.tyre_fy_n[2],
                Channel::TyreFyRr => d.tyre_fy_n[3],
            };
            values.push(value);
        }
    }

    /// The summary so far (final once [`Simulation::is_done`]).
    pub fn summary(&self) -> RiskSummary {
        let t = &self.tally;
        let mut wheel_lift_off: Vec<LiftOff> = Wheel::ALL
            .iter()
            .zip(t.lift_off.iter())
            .filter_map(|(&wheel, time)| time.map(|time_s| LiftOff { wheel, time_s }))
            .collect();
        wheel_lift_off.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        let (x_cg, _, _) = self.chainages(self.state.along_m, self.state.heading_rad);
        RiskSummary {
            window_start_s: self.k.window.0,
            window_end_s: self.k.window.1,
            max_lateral_displacement_window: t.lateral_window,
            max_lateral_displacement: t.lateral,
            max_longitudinal_deviation: t.longitudinal,
            sliding_onset_s: t.sliding_onset_s,
            wheel_lift_off,
            max_load_transfer_ratio: t.ltr,
            max_roll: t.roll,
            max_heading: t.heading,
            peak_felt_accel_m_s2: t.felt,
            ground_pga: self.ground_pga,
            started_on_deck: t.started_on_deck,
            left_deck_at_s: t.left_deck_at_s,
            on_deck_in_window: t.on_deck_in_window,
            final_chainage_m: x_cg,
            steps: self.step,
            ended_at_s: self.k.start_time_s + self.step as f64 * self.k.dt_s,
            end: if self.left_deck_before_window() {
                RunEnd::LeftDeck
            } else if self.is_done() {
                self.k.end
            } else {
                RunEnd::EndOfRun
            },
        }
    }

    /// Ends the run (wherever it is) and returns what it produced.
    pub fn finish(self) -> RunOutput {
        let summary = self.summary();
        RunOutput {
            summary,
            history: self.recorder.map(|r| r.history).unwrap_or_default(),
        }
    }
}

/// Slip ratio at which the tyre gives no longitudinal force under `load_n` (the
/// Magic Formula's horizontal and vertical shifts make it slightly non-zero).
pub(super) fn zero_force_slip_ratio(tyre: &MagicFormulaTyre, load_n: f64) -> f64 {
    let mut kappa = 0.0;
    for _ in 0..20 {
        let f = tyre.longitudinal(load_n, kappa);
        if f.stiffness_n == 0.0 || !f.stiffness_n.is_finite() {
            break;
        }
        let step = f.force_n / f.stiffness_n;
        kappa -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    if kappa.is_finite() && kappa.abs() < 0.1 {
        kappa
    } else {
        0.0
    }
}

/// The last step, at most `n_steps`, whose record time `start + k dt` (the time the
/// summary sees it at) is within a window ending at `end_s`; 0 when the window ends
/// before the run starts.
fn last_step_in_window(start_s: f64, dt_s: f64, end_s: f64, n_steps: usize) -> usize {
    let at = |k: usize| start_s + k as f64 * dt_s;
    let guess = ((end_s - start_s) / dt_s).floor();
    if guess.is_nan() || guess < 0.0 {
        return 0;
    }
    if guess >= n_steps as f64 {
        return n_steps;
    }
    // The guess is within a step of the answer; the loops settle the rounding.
    let mut k = guess as usize;
    while k > 0 && at(k) > end_s {
        k -= 1;
    }
    while k < n_steps && at(k + 1) <= end_s {
        k += 1;
    }
    k
}

/// Runs one scenario to the end.
pub fn simulate(
    field: &ExcitationField,
    scenario: &Scenario,
    options: &SolverOptions,
    history: Option<&HistoryRequest>,
) -> Result<RunOutput, SimError> {
    let mut sim = Simulation::new(field, scenario, options, history)?;
    sim.run_to_end();
    Ok(sim.finish())
}
