//! The time step of [`crate::sim::model`] for a register of vehicles of one class (the
//! same vehicle parameters and time step), state as structure of arrays.
//!
//! Every expression is the scalar step's, in the same order of operations, so that the
//! only differences are roundings: the transcendental functions (1-2 ulp from libm, see
//! `math`), reciprocals where the scalar step divides by a constant of the class or by a
//! wheel's `sqrt(vx^2 + v_low^2)`, one division in the Magic Formula's slope (`tyre`),
//! and the 3x3 solve (one reciprocal of the determinant instead of nine divisions). The
//! branches of the scalar step become selects: a lifted wheel's forces, the free-rolling
//! vehicle, the braking driver, the steering stop, the degenerate solve.

use pulp::Simd;

use super::lanes::{F, M};
use super::math::sin_cos;
use super::tyre::LaneTyre;
use crate::sim::excitation::{ExcitationField, FieldTime, Place};
use crate::sim::model::{Constants, Simulation, AXLE_OF};
use crate::sim::output::Peak;

/// The exact discretisation `x_{n+1} = Phi x_n + G0 a_n + G1 a_{n+1}` of an N-state
/// linear sub-model: row-major Phi, G0, G1.
type Hold<const N: usize> = ([[f64; N]; N], [f64; N], [f64; N]);

/// What all lanes share: the class's constants and discretisations.
pub(super) struct Class<'a> {
    pub(super) field: &'a ExcitationField,
    /// Constants of the class's first run; only the class-wide ones are read.
    pub(super) k: Constants,
    pub(super) tyre: LaneTyre<'a>,
    /// Row-major Phi, G0, G1 of the front and rear quarter cars.
    quarter: [Hold<4>; 2],
    /// k_1, c_1, k_2, c_2, m_2 of the front and rear quarter cars.
    quarter_params: [[f64; 5]; 2],
    transfer: Hold<2>,
    /// c/m, k/m of the ground-body transfer.
    transfer_coefficients: (f64, f64),
    /// Deck span, for the on-deck tests (empty when there is no deck).
    deck_span_m: Option<(f64, f64)>,
}

impl<'a> Class<'a> {
    pub(super) fn new(
        first: &Simulation<'a>,
        tyre: &'a crate::sim::tyre::MagicFormulaTyre,
    ) -> Self {
        let quarter = [first.quarter_cars[0].hold(), first.quarter_cars[1].hold()];
        let quarter_params = [0, 1].map(|a| {
            let p = first.quarter_cars[a].params();
            [
                p.tyre_stiffness_n_per_m,
                p.tyre_damping_n_s_per_m,
                p.suspension_stiffness_n_per_m,
                p.suspension_damping_n_s_per_m,
                p.body_mass_kg,
            ]
        });
        Class {
            field: first.field,
            k: first.k.clone(),
            tyre: LaneTyre { t: tyre },
            quarter,
            quarter_params,
            transfer: first.transfer.hold(),
            transfer_coefficients: first.transfer.coefficients(),
            deck_span_m: first.field.deck().map(|d| (d.start_m(), d.end_m())),
        }
    }
}

/// The most lanes of any level (AVX-512: two registers of 8).
const MAX_LANES: usize = 16;

/// Element `k` of each lane's triple, as lanes.
#[inline(always)]
fn column<S: Simd>(s: S, table: &[[f64; 3]; MAX_LANES], k: usize) -> F<S> {
    let mut buffer = [0.0; MAX_LANES];
    for (b, row) in buffer.iter_mut().zip(table) {
        *b = row[k];
    }
    F::load(s, &buffer[..F::<S>::LANES])
}

/// Where a sampled point is (see `ExcitationField::place`), without the borrow.
#[derive(Clone, Copy)]
enum PointPlace {
    AtRest,
    Ground,
    /// On the deck, the triple from this node.
    Deck(usize),
}

/// A running maximum of |value| and when it occurred.
#[derive(Clone, Copy)]
struct LanePeak<S: Simd> {
    value: F<S>,
    time_s: F<S>,
}

impl<S: Simd> LanePeak<S> {
    #[inline(always)]
    fn zero(s: S) -> Self {
        LanePeak {
            value: F::splat(s, 0.0),
            time_s: F::splat(s, 0.0),
        }
    }

    /// [`Peak::update`] where `when` holds.
    #[inline(always)]
    fn update_where(&mut self, when: M<S>, value: F<S>, t: F<S>) {
        let larger = value.abs().gt(self.value).and(when);
        self.value = F::select(larger, value.abs(), self.value);
        self.time_s = F::select(larger, t, self.time_s);
    }

    #[inline(always)]
    fn update(&mut self, value: F<S>, t: F<S>) {
        let larger = value.abs().gt(self.value);
        self.value = F::select(larger, value.abs(), self.value);
        self.time_s = F::select(larger, t, self.time_s);
    }

    fn get(&self, i: usize) -> Peak {
        Peak {
            value: self.value.lane(i),
            time_s: self.time_s.lane(i),
        }
    }

    fn set(&mut self, i: usize, p: Peak) {
        self.value.set_lane(i, p.value);
        self.time_s.set_lane(i, p.time_s);
    }
}

/// A first time, NaN until it happens.
#[derive(Clone, Copy)]
struct FirstTime<S: Simd>(F<S>);

impl<S: Simd> FirstTime<S> {
    #[inline(always)]
    fn mark(&mut self, when: M<S>, t: F<S>) {
        self.0 = F::select(when.and(self.0.is_nan()), t, self.0);
    }

    fn get(&self, i: usize) -> Option<f64> {
        let t = self.0.lane(i);
        (!t.is_nan()).then_some(t)
    }

    fn set(&mut self, i: usize, t: Option<f64>) {
        self.0.set_lane(i, t.unwrap_or(f64::NAN));
    }
}

/// Booleans as lanes of 0 and 1 (masks cannot be written lane by lane).
#[inline(always)]
fn flag<S: Simd>(x: F<S>) -> M<S> {
    x.gt(x.k(0.5))
}

/// The vehicles of one register.
pub(super) struct Lanes<S: Simd> {
    s: S,
    // Per-run constants.
    start_time_s: F<S>,
    dt_s: f64,
    excitation_scale: F<S>,
    origin_chainage_m: F<S>,
    travel_sign: F<S>,
    lane_offset_m: F<S>,
    intended_speed_m_s: F<S>,
    braking: F<S>,
    reaction_s: F<S>,
    deceleration_m_s2: F<S>,
    /// `intended_speed / deceleration`: how long the braking lasts.
    stopping_time_s: F<S>,
    window_start_s: F<S>,
    window_end_s: F<S>,
    n_steps: F<S>,
    /// 1 where the run ends once its vehicle left the deck before its window.
    end_when_off_deck: F<S>,
    // State.
    pub(super) step: F<S>,
    along_m: F<S>,
    across_m: F<S>,
    heading_rad: F<S>,
    sin_h: F<S>,
    cos_h: F<S>,
    u_m_s: F<S>,
    w_m_s: F<S>,
    yaw_rate_rad_s: F<S>,
    quarter: [[F<S>; 4]; 4],
    transfer: [[F<S>; 2]; 2],
    transferred_lane: [F<S>; 2],
    road_accel_lane: [F<S>; 2],
    road_accel_wheel_z: [F<S>; 4],
    specific_force: [F<S>; 2],
    specific_force_prev: [F<S>; 2],
    front_aligning_n_m: F<S>,
    steer_rad: F<S>,
    wheel_speed_m_s: [F<S>; 4],
    free_rolling: F<S>,
    deck_intervals: Vec<[usize; 3]>,
    /// Scratch of the sampling, per lane: the time and where each point is.
    times: Vec<Option<FieldTime>>,
    places: Vec<[PointPlace; 3]>,
    // Tally.
    lateral_window: LanePeak<S>,
    lateral: LanePeak<S>,
    longitudinal: LanePeak<S>,
    sliding_onset_s: FirstTime<S>,
    lift_off: [FirstTime<S>; 4],
    ltr: LanePeak<S>,
    roll: LanePeak<S>,
    heading: LanePeak<S>,
    felt: [LanePeak<S>; 3],
    started_on_deck: F<S>,
    left_deck_at_s: FirstTime<S>,
    on_deck_in_window: F<S>,
}

impl<S: Simd> Lanes<S> {
    pub(super) fn new(s: S, dt_s: f64) -> Self {
        let z = F::splat(s, 0.0);
        let nan = FirstTime(F::splat(s, f64::NAN));
        let peak = LanePeak::zero(s);
        Lanes {
            s,
            start_time_s: z,
            dt_s,
            excitation_scale: z,
            origin_chainage_m: z,
            travel_sign: F::splat(s, 1.0),
            lane_offset_m: z,
            intended_speed_m_s: z,
            braking: z,
            reaction_s: z,
            deceleration_m_s2: F::splat(s, 1.0),
            stopping_time_s: z,
            window_start_s: z,
            window_end_s: z,
            n_steps: z,
            end_when_off_deck: z,
            step: z,
            along_m: z,
            across_m: z,
            heading_rad: z,
            sin_h: z,
            cos_h: F::splat(s, 1.0),
            u_m_s: z,
            w_m_s: z,
            yaw_rate_rad_s: z,
            quarter: [[z; 4]; 4],
            transfer: [[z; 2]; 2],
            transferred_lane: [z; 2],
            road_accel_lane: [z; 2],
            road_accel_wheel_z: [z; 4],
            specific_force: [z; 2],
            specific_force_prev: [z; 2],
            front_aligning_n_m: z,
            steer_rad: z,
            wheel_speed_m_s: [z; 4],
            free_rolling: z,
            deck_intervals: vec![[usize::MAX; 3]; F::<S>::LANES],
            times: vec![None; F::<S>::LANES],
            places: vec![[PointPlace::AtRest; 3]; F::<S>::LANES],
            lateral_window: peak,
            lateral: peak,
            longitudinal: peak,
            sliding_onset_s: nan,
            lift_off: [nan; 4],
            ltr: peak,
            roll: peak,
            heading: peak,
            felt: [peak; 3],
            started_on_deck: z,
            left_deck_at_s: nan,
            on_deck_in_window: z,
        }
    }

    /// Lanes whose run has taken all its steps.
    #[inline(always)]
    pub(super) fn done(&self) -> M<S> {
        // `Simulation::is_done`: a NaN (not left) compares false.
        let left_before_window =
            flag(self.end_when_off_deck).and(self.left_deck_at_s.0.lt(self.window_start_s));
        self.step.ge(self.n_steps).or(left_before_window)
    }

    /// Puts run `sim` (just set up, at step 0) into lane `i`.
    pub(super) fn load(&mut self, i: usize, sim: &Simulation<'_>) {
        let (k, st, t) = (&sim.k, &sim.state, &sim.tally);
        let set = |x: &mut F<S>, v: f64| x.set_lane(i, v);
        set(&mut self.start_time_s, k.start_time_s);
        set(&mut self.excitation_scale, k.excitation_scale);
        set(&mut self.origin_chainage_m, k.origin_chainage_m);
        set(&mut self.travel_sign, k.travel_sign);
        set(&mut self.lane_offset_m, k.lane_offset_m);
        set(&mut self.intended_speed_m_s, k.intended_speed_m_s);
        let (braking, reaction, decel) = match k.braking {
            Some((r, d)) => (1.0, r, d),
            None => (0.0, 0.0, 1.0),
        };
        set(&mut self.braking, braking);
        set(&mut self.reaction_s, reaction);
        set(&mut self.deceleration_m_s2, decel);
        set(&mut self.stopping_time_s, k.intended_speed_m_s / decel);
        set(&mut self.window_start_s, k.window.0);
        set(&mut self.window_end_s, k.window.1);
        set(&mut self.n_steps, k.n_steps as f64);
        set(
            &mut self.end_when_off_deck,
            f64::from(u8::from(k.end_when_off_deck)),
        );
        set(&mut self.step, sim.step as f64);
        set(&mut self.along_m, st.along_m);
        set(&mut self.across_m, st.across_m);
        set(&mut self.heading_rad, st.heading_rad);
        set(&mut self.sin_h, st.heading_sin_cos[0]);
        set(&mut self.cos_h, st.heading_sin_cos[1]);
        set(&mut self.u_m_s, st.u_m_s);
        set(&mut self.w_m_s, st.w_m_s);
        set(&mut self.yaw_rate_rad_s, st.yaw_rate_rad_s);
        for w in 0..4 {
            for j in 0..4 {
                set(&mut self.quarter[w][j], st.quarter[w][j]);
            }
            set(&mut self.road_accel_wheel_z[w], st.road_accel_wheel_z[w]);
            set(&mut self.wheel_speed_m_s[w], st.wheel_speed_m_s[w]);
            self.lift_off[w].set(i, t.lift_off[w]);
        }
        for d in 0..2 {
            for j in 0..2 {
                set(&mut self.transfer[d][j], st.transfer[d][j]);
            }
            set(&mut self.transferred_lane[d], st.transferred_lane[d]);
            set(&mut self.road_accel_lane[d], st.road_accel_lane[d]);
            set(&mut self.specific_force[d], st.specific_force[d]);
            set(&mut self.specific_force_prev[d], st.specific_force_prev[d]);
        }
        set(&mut self.front_aligning_n_m, st.front_aligning_n_m);
        set(&mut self.steer_rad, st.steer_rad);
        set(
            &mut self.free_rolling,
            if st.free_rolling { 1.0 } else { 0.0 },
        );
        self.deck_intervals[i] = st.deck_intervals;
        self.lateral_window.set(i, t.lateral_window);
        self.lateral.set(i, t.lateral);
        self.longitudinal.set(i, t.longitudinal);
        self.sliding_onset_s.set(i, t.sliding_onset_s);
        self.ltr.set(i, t.ltr);
        self.roll.set(i, t.roll);
        self.heading.set(i, t.heading);
        for d in 0..3 {
            self.felt[d].set(i, t.felt[d]);
        }
        set(
            &mut self.started_on_deck,
            if t.started_on_deck { 1.0 } else { 0.0 },
        );
        self.left_deck_at_s.set(i, t.left_deck_at_s);
        set(
            &mut self.on_deck_in_window,
            if t.on_deck_in_window { 1.0 } else { 0.0 },
        );
    }

    /// Writes lane `i`'s state and tally back into its run, which then gives the summary.
    pub(super) fn store(&self, i: usize, sim: &mut Simulation<'_>) {
        sim.step = self.step.lane(i) as usize;
        let st = &mut sim.state;
        st.along_m = self.along_m.lane(i);
        st.across_m = self.across_m.lane(i);
        st.heading_rad = self.heading_rad.lane(i);
        st.u_m_s = self.u_m_s.lane(i);
        st.w_m_s = self.w_m_s.lane(i);
        st.yaw_rate_rad_s = self.yaw_rate_rad_s.lane(i);
        st.steer_rad = self.steer_rad.lane(i);
        let t = &mut sim.tally;
        t.lateral_window = self.lateral_window.get(i);
        t.lateral = self.lateral.get(i);
        t.longitudinal = self.longitudinal.get(i);
        t.sliding_onset_s = self.sliding_onset_s.get(i);
        for w in 0..4 {
            t.lift_off[w] = self.lift_off[w].get(i);
        }
        t.ltr = self.ltr.get(i);
        t.roll = self.roll.get(i);
        t.heading = self.heading.get(i);
        for d in 0..3 {
            t.felt[d] = self.felt[d].get(i);
        }
        t.left_deck_at_s = self.left_deck_at_s.get(i);
        t.on_deck_in_window = self.on_deck_in_window.lane(i) > 0.5;
    }

    /// Whether each lane's chainage is on the deck.
    #[inline(always)]
    fn on_deck(&self, c: &Class<'_>, x: F<S>) -> M<S> {
        match c.deck_span_m {
            Some((start, end)) => x.ge(x.k(start)).and(x.le(x.k(end))),
            // A road: no chainage is below minus infinity, so no lane is on a deck.
            None => x.lt(x.k(f64::NEG_INFINITY)),
        }
    }

    /// One step of every lane; `active` lanes sample the excitation (the others are
    /// finished or empty and step on zero input, their results unread).
    // The wheel loop walks several wheel-indexed arrays in parallel.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub(super) fn step(&mut self, c: &Class<'_>, active: &[bool]) {
        let k = &c.k;
        let s = self.s;
        let dt = self.dt_s;
        let zero = F::splat(s, 0.0);
        let one = F::splat(s, 1.0);
        let t_next = self.start_time_s + (self.step + 1.0) * dt;

        // 1. Excitation where the vehicle will be at the end of the step.
        let (sin_h, cos_h) = (self.sin_h, self.cos_h);
        let along_pred = self.along_m + (self.u_m_s * cos_h - self.w_m_s * sin_h) * dt;
        let sign = self.travel_sign;
        let x_cg = self.origin_chainage_m + sign * along_pred;
        let x_front = x_cg + sign * k.cg_to_front_m * cos_h;
        let x_rear = x_cg - sign * k.cg_to_rear_m * cos_h;
        let (cg, axle_z) = self.sample(c, [x_cg, x_front, x_rear], t_next, active);
        let felt = cg;
        let z_wheel = self.wheel_vertical_accel(k, axle_z);
        let road_lane = [sign * felt[0], sign * felt[1]];

        let free_before = flag(self.free_rolling);
        let braking = flag(self.braking).and(free_before.not());
        if braking.any() {
            let t_run = (self.step + 1.0) * dt;
            let v = (self.intended_speed_m_s
                - self.deceleration_m_s2 * (t_run - self.reaction_s).max(zero))
            .max(zero);
            let stopped = v.eq(zero).and(self.u_m_s.abs().lt(one.k(k.low_speed_m_s)));
            let now_free = braking.and(stopped);
            self.free_rolling = F::select(now_free, one, self.free_rolling);
            let hold = braking.and(stopped.not());
            let den = (v * v + k.low_speed_m_s * k.low_speed_m_s).sqrt();
            for w in 0..4 {
                let ws = v + den * k.zero_force_slip[w];
                self.wheel_speed_m_s[w] = F::select(hold, ws, self.wheel_speed_m_s[w]);
            }
        }
        let free = flag(self.free_rolling);

        // 2. Ground-body transfer, lane frame; into the vehicle frame.
        let (phi, g0, g1) = &c.transfer;
        let (c_over_m, k_over_m) = c.transfer_coefficients;
        let mut transferred_lane = [zero; 2];
        for d in 0..2 {
            let x = self.transfer[d];
            let (a_n, a_next) = (self.road_accel_lane[d], road_lane[d]);
            let mut next = [zero; 2];
            for r in 0..2 {
                next[r] = (x[0] * phi[r][0] + x[1] * phi[r][1]) + a_n * g0[r] + a_next * g1[r];
            }
            self.transfer[d] = next;
            transferred_lane[d] = -(next[1] * c_over_m + next[0] * k_over_m);
        }
        let a_tr_y = -sin_h * transferred_lane[0] + cos_h * transferred_lane[1];
        let m = k.mass_kg;
        let f_yg = -(a_tr_y * m);
        let mean_lane = [
            (self.transferred_lane[0] + transferred_lane[0]) * 0.5,
            (self.transferred_lane[1] + transferred_lane[1]) * 0.5,
        ];
        let mean = [
            cos_h * mean_lane[0] + sin_h * mean_lane[1],
            -sin_h * mean_lane[0] + cos_h * mean_lane[1],
        ];
        let (impulse_x, impulse_y) = (-(mean[0] * m), -(mean[1] * m));
        self.transferred_lane = transferred_lane;

        // 3. Quarter cars.
        let mut dynamic_load = [zero; 4];
        for i in 0..4 {
            let axle = AXLE_OF[i];
            let (phi, g0, g1) = &c.quarter[axle];
            let x = self.quarter[i];
            let (a_n, a_next) = (self.road_accel_wheel_z[i], z_wheel[i]);
            let mut next = [zero; 4];
            for r in 0..4 {
                next[r] = (((x[0] * phi[r][0] + x[1] * phi[r][1]) + x[2] * phi[r][2])
                    + x[3] * phi[r][3])
                    + a_n * g0[r]
                    + a_next * g1[r];
            }
            self.quarter[i] = next;
            let [k1, c1, ..] = c.quarter_params[axle];
            dynamic_load[i] = -(next[0] * k1 + next[1] * c1);
        }

        //    Roll and pitch, the load transfer.
        let h = k.cg_height_m;
        let mut vertical_total = dynamic_load[0] + k.static_load_n[0];
        for i in 1..4 {
            vertical_total += dynamic_load[i] + k.static_load_n[i];
        }
        // Divisions by constants of the class are multiplications by their reciprocals
        // (a rounding apart from the scalar step's, well inside the 1e-12 it is held to).
        let bound = vertical_total.max_ignoring_nan(zero) * (1.1 * k.friction / m);
        let mut sigma = [zero; 2];
        for d in 0..2 {
            sigma[d] =
                (self.specific_force[d] * 2.0 - self.specific_force_prev[d]).clamp(-bound, bound);
        }
        let roll = sigma[1] * (m * h / k.net_roll_stiffness_n_m);
        let pitch = -(sigma[0] * (m * h / k.pitch_stiffness_n_m));
        let side_transfer = roll * (k.roll_stiffness_n_m / k.track_m);
        let front_side = side_transfer * (k.cg_to_rear_m / k.wheelbase_m);
        let rear_side = side_transfer * (k.cg_to_front_m / k.wheelbase_m);
        let axle_transfer = (-pitch) * (0.5 * k.pitch_stiffness_n_m / k.wheelbase_m);
        let transfer_n = [
            -front_side - axle_transfer,
            front_side - axle_transfer,
            -rear_side + axle_transfer,
            rear_side + axle_transfer,
        ];
        let mut normal = [zero; 4];
        for i in 0..4 {
            normal[i] =
                (dynamic_load[i] + k.static_load_n[i] + transfer_n[i]).max_ignoring_nan(zero);
        }

        // 4-5. Steering and tyre forces with their Jacobian.
        let steer = self.steer_rad;
        let (u, w, r) = (self.u_m_s, self.w_m_s, self.yaw_rate_rad_s);
        let mut gen = [zero; 3];
        let mut jac = [[zero; 3]; 3];
        let mut front_aligning = zero;
        let mut front_aligning_stiffness = zero;
        let mut aligning_q = [zero; 3];
        let mut gen_delta = [zero; 3];
        let (sin_d, cos_d) = sin_cos(steer);
        let v_low2 = k.low_speed_m_s * k.low_speed_m_s;
        let loads = [
            c.tyre.load(normal[0]),
            c.tyre.load(normal[1]),
            c.tyre.load(normal[2]),
            c.tyre.load(normal[3]),
        ];
        let any_driven = free.not().any();
        for i in 0..4 {
            let [px, py] = k.wheel_xy_m[i];
            let front = i < 2;
            let vbx = u - r * py;
            let vby = w + r * px;
            let (vx, vy) = if front {
                (cos_d * vbx + sin_d * vby, -sin_d * vbx + cos_d * vby)
            } else {
                (one * vbx + zero * vby, -(zero * vbx) + one * vby)
            };
            let den = (vx * vx + v_low2).sqrt();
            let inv_den = 1.0 / den;
            let tan_alpha = vy * inv_den;
            let load = loads[i];
            let contact = load.contact;
            let mirrored = py < 0.0;
            let slip_in = if mirrored { -tan_alpha } else { tan_alpha };
            let lat = if front {
                c.tyre.lateral_tan::<S, true>(load, slip_in)
            } else {
                c.tyre.lateral_tan::<S, false>(load, slip_in)
            };
            let (fy, dfy_dtan, mz) = if mirrored {
                (-lat.force_n, lat.stiffness_n, -lat.aligning_torque_n_m)
            } else {
                (lat.force_n, lat.stiffness_n, lat.aligning_torque_n_m)
            };
            let (mut fx, mut dfx_dvx) = (zero, zero);
            if any_driven {
                let kappa = (self.wheel_speed_m_s[i] - vx) * inv_den;
                let lon = c.tyre.longitudinal(load, kappa);
                let inv_den3 = inv_den * inv_den * inv_den;
                let dkappa_dvx = -inv_den - (self.wheel_speed_m_s[i] - vx) * vx * inv_den3;
                fx = F::select(free, zero, lon.force_n);
                dfx_dvx = F::select(free, zero, lon.stiffness_n * dkappa_dvx);
            }
            if free.any() {
                let cr = load_or_zero(contact, normal[i]) * k.rolling_resistance;
                let inv_den3 = inv_den * inv_den * inv_den;
                fx = F::select(free, fx - cr * vx * inv_den, fx);
                dfx_dvx = F::select(free, dfx_dvx - cr * v_low2 * inv_den3, dfx_dvx);
            }
            // A lifted wheel: no force, no torque, no slope.
            let fx = F::select(contact, fx, zero);
            let dfx_dvx = F::select(contact, dfx_dvx, zero);
            let fy = F::select(contact, fy, zero);
            let dfy_dtan = F::select(contact, dfy_dtan, zero);
            let mz = F::select(contact, mz, zero);
            let trail = F::select(contact, lat.pneumatic_trail_m, zero);
            if front {
                front_aligning += mz;
            }
            let dtan_dvy = inv_den;
            let dtan_dvx = -tan_alpha * vx * (inv_den * inv_den);
            // d(fx, fy)/d(vx, vy) = [[a, 0], [cc, d]], rotated into the body frame.
            let a = dfx_dvx;
            let cc = dfy_dtan * dtan_dvx;
            let d = dfy_dtan * dtan_dvy;
            let (sd, cd) = if front { (sin_d, cos_d) } else { (zero, one) };
            let (b00, b01, b10, b11) = if front {
                let (rd00, rd01) = (cd * a + (-sd) * cc, cd * zero + (-sd) * d);
                let (rd10, rd11) = (sd * a + cd * cc, sd * zero + cd * d);
                (
                    rd00 * cd + rd01 * (-sd),
                    rd00 * sd + rd01 * cd,
                    rd10 * cd + rd11 * (-sd),
                    rd10 * sd + rd11 * cd,
                )
            } else {
                (a, zero, cc, d)
            };
            let (fbx, fby) = if front {
                (cd * fx - sd * fy, sd * fx + cd * fy)
            } else {
                (fx, fy)
            };
            gen[0] += fbx;
            gen[1] += fby;
            gen[2] += fby * px - fbx * py;
            // P = [[1, 0, -py], [0, 1, px]]; J += P^T B P.
            let e02 = b00 * (-py) + b01 * px;
            let e12 = b10 * (-py) + b11 * px;
            jac[0][0] += b00;
            jac[0][1] += b01;
            jac[0][2] += e02;
            jac[1][0] += b10;
            jac[1][1] += b11;
            jac[1][2] += e12;
            let r20 = b00 * (-py) + b10 * px;
            let r21 = b01 * (-py) + b11 * px;
            jac[2][0] += r20;
            jac[2][1] += r21;
            jac[2][2] += r20 * (-py) + r21 * px;
            if front {
                let dfw = (a * vy, cc * vy + d * (-vx));
                let dfb0 = ((-sd) * fx + (-cd) * fy) + (cd * dfw.0 + (-sd) * dfw.1);
                let dfb1 = (cd * fx + (-sd) * fy) + (sd * dfw.0 + cd * dfw.1);
                gen_delta[0] += dfb0;
                gen_delta[1] += dfb1;
                gen_delta[2] += dfb0 * (-py) + dfb1 * px;
                front_aligning_stiffness += trail * (cc * vy + d * (-vx));
                let r0 = cc * cd + d * (-sd);
                let r1 = cc * sd + d * cd;
                aligning_q[0] -= r0 * trail;
                aligning_q[1] -= r1 * trail;
                aligning_q[2] -= (r0 * (-py) + r1 * px) * trail;
            }
        }
        let steer_denominator =
            front_aligning_stiffness.max_ignoring_nan(zero) + k.steering_stiffness_n_m;
        let inv_steer_denominator = 1.0 / steer_denominator;
        let free_steer = steer.abs().lt(one.k(k.max_steer_rad));
        for (row, gd) in jac.iter_mut().zip(gen_delta) {
            for (j, aq) in row.iter_mut().zip(aligning_q) {
                *j = F::select(free_steer, *j + gd * aq * inv_steer_denominator, *j);
            }
        }

        // Sliding criterion (Eqs. 11-12).
        let mut resistance = c.tyre.peak_lateral_force_n(loads[0]);
        for load in &loads[1..] {
            resistance += c.tyre.peak_lateral_force_n(*load);
        }
        self.sliding_onset_s.mark(f_yg.abs().gt(resistance), t_next);

        // 6. Momentum, linearly implicit: (M - dt J) dq = dt f.
        let rhs = [
            gen[0] + impulse_x + w * m * r,
            gen[1] + impulse_y - u * m * r,
            gen[2],
        ];
        let inertia = k.yaw_inertia_kg_m2;
        let diag = [m, m, inertia];
        let mut l = [[zero; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let mj = if i == j { diag[i] } else { 0.0 };
                l[i][j] = -(jac[i][j] * dt) + mj;
            }
        }
        let b = [rhs[0] * dt, rhs[1] * dt, rhs[2] * dt];
        let minor00 = l[1][1] * l[2][2] - l[2][1] * l[1][2];
        let minor01 = l[1][0] * l[2][2] - l[2][0] * l[1][2];
        let minor02 = l[1][0] * l[2][1] - l[2][0] * l[1][1];
        let det = l[0][0] * minor00 - l[0][1] * minor01 + l[0][2] * minor02;
        let regular = det.eq(zero).not();
        let inv_det = 1.0 / F::select(regular, det, one);
        // nalgebra's closed-form inverse, with one reciprocal of the determinant.
        let inv = [
            [
                minor00 * inv_det,
                (l[0][2] * l[2][1] - l[2][2] * l[0][1]) * inv_det,
                (l[0][1] * l[1][2] - l[1][1] * l[0][2]) * inv_det,
            ],
            [
                -minor01 * inv_det,
                (l[0][0] * l[2][2] - l[2][0] * l[0][2]) * inv_det,
                (l[0][2] * l[1][0] - l[1][2] * l[0][0]) * inv_det,
            ],
            [
                minor02 * inv_det,
                (l[0][1] * l[2][0] - l[2][1] * l[0][0]) * inv_det,
                (l[0][0] * l[1][1] - l[1][0] * l[0][1]) * inv_det,
            ],
        ];
        let mut dq = [zero; 3];
        for i in 0..3 {
            let solved = inv[i][0] * b[0] + inv[i][1] * b[1] + inv[i][2] * b[2];
            dq[i] = F::select(regular, solved, rhs[i] * (dt / diag[i]));
        }
        self.u_m_s += dq[0];
        self.w_m_s += dq[1];
        self.yaw_rate_rad_s += dq[2];
        let mut contact_next = [zero; 2];
        for i in 0..2 {
            contact_next[i] = gen[i] + (jac[i][0] * dq[0] + jac[i][1] * dq[1] + jac[i][2] * dq[2]);
        }
        self.specific_force_prev = self.specific_force;
        self.specific_force = [contact_next[0] * (1.0 / m), contact_next[1] * (1.0 / m)];
        self.front_aligning_n_m = front_aligning;
        let residual = front_aligning - steer * k.steering_stiffness_n_m;
        let q_dot_dq = aligning_q[0] * dq[0] + aligning_q[1] * dq[1] + aligning_q[2] * dq[2];
        self.steer_rad = (steer + (residual + q_dot_dq) * inv_steer_denominator)
            .clamp(one.k(-k.max_steer_rad), one.k(k.max_steer_rad));

        //    Heading, course, displacements.
        self.heading_rad += self.yaw_rate_rad_s * dt;
        let (sin_h, cos_h) = sin_cos(self.heading_rad);
        self.sin_h = sin_h;
        self.cos_h = cos_h;
        self.along_m += (self.u_m_s * cos_h - self.w_m_s * sin_h) * dt;
        self.across_m += (self.u_m_s * sin_h + self.w_m_s * cos_h) * dt;
        self.road_accel_lane = road_lane;
        self.road_accel_wheel_z = z_wheel;
        self.step = self.step + 1.0;

        // The summary (observe).
        let t = t_next;
        let x_now = self.origin_chainage_m + sign * self.along_m;
        self.lateral.update(self.across_m, t);
        let in_window = t.ge(self.window_start_s).and(t.le(self.window_end_s));
        self.lateral_window
            .update_where(in_window, self.across_m, t);
        // `Simulation::on_deck`: while either axle is on the deck.
        let x_front_now = x_now + sign * k.cg_to_front_m * cos_h;
        let x_rear_now = x_now - sign * k.cg_to_rear_m * cos_h;
        let on_deck = self.on_deck(c, x_front_now).or(self.on_deck(c, x_rear_now));
        self.on_deck_in_window = F::select(in_window.and(on_deck), one, self.on_deck_in_window);
        let run_t = self.step * dt;
        let v0 = self.intended_speed_m_s;
        let braking_time = (run_t - self.reaction_s).clamp(zero, self.stopping_time_s);
        let braked = v0 * run_t.min(self.reaction_s) + v0 * braking_time
            - self.deceleration_m_s2 * 0.5 * braking_time * braking_time;
        let intended = F::select(flag(self.braking), braked, v0 * run_t);
        self.longitudinal.update(self.along_m - intended, t);
        self.roll.update(roll, t);
        self.heading.update(self.heading_rad, t);
        for d in 0..3 {
            self.felt[d].update(felt[d], t);
        }
        let total = ((normal[0] + normal[1]) + normal[2]) + normal[3];
        let ltr = F::select(
            total.gt(zero),
            (normal[1] + normal[3] - normal[0] - normal[2]) / F::select(total.gt(zero), total, one),
            one,
        );
        self.ltr.update(ltr, t);
        for wheel in 0..4 {
            self.lift_off[wheel].mark(normal[wheel].le(zero), t);
        }
        let left = flag(self.started_on_deck).and(on_deck.not());
        self.left_deck_at_s.mark(left, t);
    }

    /// The excitation at the centre of gravity (X, Y, Z) and at the axles (Z and the
    /// torsion, front then rear), scaled: `ExcitationField::sample_points_at` for each
    /// lane, with the Lagrange weights of the deck points computed on the lanes (the same
    /// expressions, so the same bits) and the rest lane by lane.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn sample(
        &mut self,
        c: &Class<'_>,
        x: [F<S>; 3],
        t_next: F<S>,
        active: &[bool],
    ) -> ([F<S>; 3], [F<S>; 4]) {
        let s = self.s;
        let n = F::<S>::LANES;
        // Lane values are gathered in buffers and loaded once (see `F::load`). The triples
        // of the points on the deck; harmless values elsewhere.
        let mut nodes = [[[0.0, 1.0, 2.0]; MAX_LANES]; 3];
        let mut denominators = [[[1.0; 3]; MAX_LANES]; 3];
        let mut at = None::<FieldTime>;
        for (i, &on) in active.iter().enumerate() {
            if !on {
                continue;
            }
            // Lanes mostly step to one time: its place in the records is found once.
            let t = t_next.lane(i);
            let now = match at {
                Some(a) if a.t_s == t => a,
                _ => *at.insert(c.field.at_time(t)),
            };
            self.times[i] = Some(now);
            for p in 0..3 {
                let hint = &mut self.deck_intervals[i][p];
                self.places[i][p] = match c.field.place(x[p].lane(i), hint) {
                    Place::AtRest => PointPlace::AtRest,
                    Place::Ground => PointPlace::Ground,
                    Place::Deck(interval) => {
                        nodes[p][i] = interval.chainage_m;
                        denominators[p][i] = interval.denominator_m2;
                        PointPlace::Deck(interval.first_node)
                    }
                };
            }
        }
        let mut weights = [[[0.0; MAX_LANES]; 3]; 3];
        for p in 0..3 {
            let (xa, xb, xc) = (
                column(s, &nodes[p], 0),
                column(s, &nodes[p], 1),
                column(s, &nodes[p], 2),
            );
            let (da, db, dc) = (
                column(s, &denominators[p], 0),
                column(s, &denominators[p], 1),
                column(s, &denominators[p], 2),
            );
            let xp = x[p];
            let w = [
                (xp - xb) * (xp - xc) / da,
                (xp - xa) * (xp - xc) / db,
                (xp - xa) * (xp - xb) / dc,
            ];
            for k in 0..3 {
                weights[p][k][..n].copy_from_slice(w[k].lanes());
            }
        }
        let mut cg = [[0.0; MAX_LANES]; 3];
        let mut axle_z = [[0.0; MAX_LANES]; 4];
        for (i, &on) in active.iter().enumerate() {
            let Some(now) = self.times[i].filter(|_| on) else {
                continue;
            };
            let scale = self.excitation_scale.lane(i);
            let mut value = [[0.0; 4]; 3];
            for p in 0..3 {
                value[p] = match self.places[i][p] {
                    PointPlace::AtRest => [0.0; 4],
                    PointPlace::Ground => now.ground,
                    PointPlace::Deck(first_node) => c.field.deck_weighted(
                        &now,
                        first_node,
                        [weights[p][0][i], weights[p][1][i], weights[p][2][i]],
                    ),
                };
            }
            let [p_cg, p_front, p_rear] = value;
            for d in 0..3 {
                cg[d][i] = p_cg[d] * scale;
            }
            axle_z[0][i] = p_front[2] * scale;
            axle_z[1][i] = p_front[3] * scale;
            axle_z[2][i] = p_rear[2] * scale;
            axle_z[3][i] = p_rear[3] * scale;
        }
        let cg = [
            F::load(s, &cg[0][..n]),
            F::load(s, &cg[1][..n]),
            F::load(s, &cg[2][..n]),
        ];
        let axle_z = [
            F::load(s, &axle_z[0][..n]),
            F::load(s, &axle_z[1][..n]),
            F::load(s, &axle_z[2][..n]),
            F::load(s, &axle_z[3][..n]),
        ];
        (cg, axle_z)
    }

    /// Vertical road acceleration under each wheel: axle translation plus torsion times
    /// the wheel's lateral position on the deck.
    #[inline(always)]
    fn wheel_vertical_accel(&self, k: &Constants, axle_z: [F<S>; 4]) -> [F<S>; 4] {
        let mut out = axle_z;
        for (i, o) in out.iter_mut().enumerate() {
            let (z, rx) = if i < 2 {
                (axle_z[0], axle_z[1])
            } else {
                (axle_z[2], axle_z[3])
            };
            let y_deck =
                self.lane_offset_m + self.travel_sign * (self.across_m + k.wheel_xy_m[i][1]);
            *o = z + rx * y_deck;
        }
        out
    }
}

/// The load where in contact, 0 elsewhere (rolling resistance of a lifted wheel is 0).
#[inline(always)]
fn load_or_zero<S: Simd>(contact: M<S>, n: F<S>) -> F<S> {
    F::select(contact, n, n.k(0.0))
}
