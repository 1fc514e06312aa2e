//! The two linear sub-models of the paper, integrated exactly for piecewise-linear input.
//!
//! * [`QuarterCar`]: the two-degree-of-freedom quarter vehicle of Eqs. (4)-(5), one per
//!   wheel, driven by the vertical road acceleration under that wheel.
//! * [`GroundBodyTransfer`]: the single-degree-of-freedom ground-body system of section 4
//!   that carries the horizontal road acceleration into the body through the tyre
//!   stiffness and damping.
//!
//! Both are linear with constant coefficients, so instead of a generic integrator we use
//! the exact solution for an input that varies linearly over each step (first-order
//! hold, the multi-degree-of-freedom form of Nigam and Jennings' recursion):
//!
//! ```text
//! x' = A x + b a(t),  a linear on [t_n, t_n + h]
//! x_{n+1} = Phi x_n + G0 a_n + G1 a_{n+1}
//! Phi = e^{A h},  G0 + G1 = int_0^h e^{A s} ds b,  G1 = int_0^h e^{A s} (1 - s/h) ds b
//! ```
//!
//! The matrices come from one matrix exponential of an augmented matrix at set-up; the
//! step itself is a few multiply-adds with no stability limit (the wheel-hop mode is near
//! 30 Hz, which an explicit scheme at 5 ms would barely resolve).

use nalgebra::{SMatrix, SVector};

/// Exact first-order-hold discretisation of `x' = A x + b a`.
#[derive(Debug, Clone, Copy)]
struct Hold<const N: usize> {
    phi: SMatrix<f64, N, N>,
    g0: SVector<f64, N>,
    g1: SVector<f64, N>,
}

impl<const N: usize> Hold<N> {
    fn new(a: SMatrix<f64, N, N>, b: SVector<f64, N>, h: f64) -> Self {
        // Van Loan: exp([[A h, b h, 0], [0, 0, 1], [0, 0, 0]]) = [[Phi, Gamma_a, Gamma_b], ..]
        // with Gamma_a = int_0^h e^{As} ds b and Gamma_b = int_0^h e^{As} (1 - s/h) ds b.
        // For a(t_n + tau) = a_n + (a_{n+1} - a_n) tau/h the forced response is
        // Gamma_a a_n + Gamma_b (a_{n+1} - a_n).
        let m = N + 2;
        let mut aug = nalgebra::DMatrix::<f64>::zeros(m, m);
        for i in 0..N {
            for j in 0..N {
                aug[(i, j)] = a[(i, j)] * h;
            }
            aug[(i, N)] = b[i] * h;
        }
        aug[(N, N + 1)] = 1.0;
        let e = aug.exp();
        let mut phi = SMatrix::<f64, N, N>::zeros();
        let mut gamma_a = SVector::<f64, N>::zeros();
        let mut gamma_b = SVector::<f64, N>::zeros();
        for i in 0..N {
            for j in 0..N {
                phi[(i, j)] = e[(i, j)];
            }
            gamma_a[i] = e[(i, N)];
            gamma_b[i] = e[(i, N + 1)];
        }
        Hold {
            phi,
            g0: gamma_a - gamma_b,
            g1: gamma_b,
        }
    }

    #[inline]
    fn step(&self, x: &SVector<f64, N>, a_n: f64, a_next: f64) -> SVector<f64, N> {
        self.phi * x + self.g0 * a_n + self.g1 * a_next
    }
}

/// Parameters of one quarter vehicle (Eqs. 4-5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuarterCarParams {
    /// m_1: tyre (unsprung) mass.
    pub tyre_mass_kg: f64,
    /// m_2 share of this wheel: the sprung mass the wheel carries.
    pub body_mass_kg: f64,
    /// k_1.
    pub tyre_stiffness_n_per_m: f64,
    /// k_2.
    pub suspension_stiffness_n_per_m: f64,
    /// c_1.
    pub tyre_damping_n_s_per_m: f64,
    /// c_2.
    pub suspension_damping_n_s_per_m: f64,
}

impl QuarterCarParams {
    /// Mass, damping and stiffness matrices of Eqs. (4)-(5) for (z_1, z_2).
    pub fn matrices(
        &self,
    ) -> (
        nalgebra::Matrix2<f64>,
        nalgebra::Matrix2<f64>,
        nalgebra::Matrix2<f64>,
    ) {
        let (c1, c2) = (
            self.tyre_damping_n_s_per_m,
            self.suspension_damping_n_s_per_m,
        );
        let (k1, k2) = (
            self.tyre_stiffness_n_per_m,
            self.suspension_stiffness_n_per_m,
        );
        let m = nalgebra::Matrix2::new(self.tyre_mass_kg, 0.0, 0.0, self.body_mass_kg);
        let c = nalgebra::Matrix2::new(c1 + c2, -c2, -c2, c2);
        let k = nalgebra::Matrix2::new(k1 + k2, -k2, -k2, k2);
        (m, c, k)
    }
}

/// State of one quarter vehicle: z_1, z_1', z_2, z_2' relative to the road surface.
pub type QuarterCarState = SVector<f64, 4>;

/// The quarter-vehicle model of Eqs. (4)-(5), discretised for a fixed step.
///
/// ```text
/// m1 (z1'' + zg'') + c1 z1' + c2 (z1' - z2') + k1 z1 + k2 (z1 - z2) = 0     (4)
/// m2 (z2'' + zg'') + c2 (z2' - z1') + k2 (z2 - z1) = 0                      (5)
/// ```
/// z_1, z_2 are displacements of the tyre and body relative to the road, positive up;
/// zg'' is the absolute vertical acceleration of the road under the wheel.
#[derive(Debug, Clone, Copy)]
pub struct QuarterCar {
    params: QuarterCarParams,
    hold: Hold<4>,
}

impl QuarterCar {
    /// Discretises the model for step `dt_s`.
    pub fn new(params: QuarterCarParams, dt_s: f64) -> Self {
        let (m, c, k) = params.matrices();
        let (m1, m2) = (m[(0, 0)], m[(1, 1)]);
        let mut a = SMatrix::<f64, 4, 4>::zeros();
        // rows: z1' , z1'', z2', z2''
        a[(0, 1)] = 1.0;
        a[(1, 0)] = -k[(0, 0)] / m1;
        a[(1, 1)] = -c[(0, 0)] / m1;
        a[(1, 2)] = -k[(0, 1)] / m1;
        a[(1, 3)] = -c[(0, 1)] / m1;
        a[(2, 3)] = 1.0;
        a[(3, 0)] = -k[(1, 0)] / m2;
        a[(3, 1)] = -c[(1, 0)] / m2;
        a[(3, 2)] = -k[(1, 1)] / m2;
        a[(3, 3)] = -c[(1, 1)] / m2;
        let b = SVector::<f64, 4>::new(0.0, -1.0, 0.0, -1.0);
        QuarterCar {
            params,
            hold: Hold::new(a, b, dt_s),
        }
    }

    /// Advances one step; `road_accel_*` are zg'' at the start and end of the step.
    #[inline]
    pub fn step(
        &self,
        x: &QuarterCarState,
        road_accel_now: f64,
        road_accel_next: f64,
    ) -> QuarterCarState {
        self.hold.step(x, road_accel_now, road_accel_next)
    }

    /// The discretisation `x_{n+1} = Phi x_n + G0 a_n + G1 a_{n+1}` (row-major Phi), for
    /// the batch solver.
    pub(super) fn hold(&self) -> ([[f64; 4]; 4], [f64; 4], [f64; 4]) {
        let h = &self.hold;
        (
            std::array::from_fn(|i| std::array::from_fn(|j| h.phi[(i, j)])),
            std::array::from_fn(|i| h.g0[i]),
            std::array::from_fn(|i| h.g1[i]),
        )
    }

    /// The parameters it was built from.
    pub(super) fn params(&self) -> &QuarterCarParams {
        &self.params
    }

    /// Dynamic increment of the tyre's normal load, -(k_1 z_1 + c_1 z_1'), positive when
    /// the tyre is compressed further than under the static load.
    #[inline]
    pub fn dynamic_tyre_load_n(&self, x: &QuarterCarState) -> f64 {
        -(self.params.tyre_stiffness_n_per_m * x[0] + self.params.tyre_damping_n_s_per_m * x[1])
    }

    /// Absolute vertical acceleration of the body mass, from Eq. (5).
    #[inline]
    pub fn body_accel_m_s2(&self, x: &QuarterCarState) -> f64 {
        let p = &self.params;
        -(p.suspension_damping_n_s_per_m * (x[3] - x[1])
            + p.suspension_stiffness_n_per_m * (x[2] - x[0]))
            / p.body_mass_kg
    }
}

/// State of one horizontal ground-body oscillator: displacement and velocity of the body
/// relative to the road.
pub type TransferState = SVector<f64, 2>;

/// The single-degree-of-freedom ground-body system of section 4.
///
/// ```text
/// m (u'' + ag) + c u' + k u = 0,   transferred acceleration = ag + u'' = -(c u' + k u) / m
/// ```
/// with the vehicle's total mass m and the four tyres' stiffness and damping in parallel
/// (k = 4 k_1, c = 4 c_1), the same in both horizontal directions.
#[derive(Debug, Clone, Copy)]
pub struct GroundBodyTransfer {
    c_over_m: f64,
    k_over_m: f64,
    hold: Hold<2>,
}

impl GroundBodyTransfer {
    /// Discretises the oscillator for step `dt_s`.
    pub fn new(mass_kg: f64, stiffness_n_per_m: f64, damping_n_s_per_m: f64, dt_s: f64) -> Self {
        let (c_over_m, k_over_m) = (damping_n_s_per_m / mass_kg, stiffness_n_per_m / mass_kg);
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -k_over_m, -c_over_m);
        let b = SVector::<f64, 2>::new(0.0, -1.0);
        GroundBodyTransfer {
            c_over_m,
            k_over_m,
            hold: Hold::new(a, b, dt_s),
        }
    }

    /// Advances one step under road acceleration `ag` (start and end of the step).
    #[inline]
    pub fn step(&self, x: &TransferState, ag_now: f64, ag_next: f64) -> TransferState {
        self.hold.step(x, ag_now, ag_next)
    }

    /// The discretisation (row-major Phi, G0, G1), for the batch solver.
    pub(super) fn hold(&self) -> ([[f64; 2]; 2], [f64; 2], [f64; 2]) {
        let h = &self.hold;
        (
            std::array::from_fn(|i| std::array::from_fn(|j| h.phi[(i, j)])),
            std::array::from_fn(|i| h.g0[i]),
            std::array::from_fn(|i| h.g1[i]),
        )
    }

    /// `c/m` and `k/m` of the transferred acceleration.
    pub(super) fn coefficients(&self) -> (f64, f64) {
        (self.c_over_m, self.k_over_m)
    }

    /// Absolute acceleration of the body, the paper's transferred acceleration.
    #[inline]
    pub fn body_accel_m_s2(&self, x: &TransferState) -> f64 {
        -(self.c_over_m * x[1] + self.k_over_m * x[0])
    }
}

#[cfg(test)]
mod tests {
    //! Steady-state harmonic response against the closed-form transfer functions.
    use super::*;
    use nalgebra::{Complex, Matrix2, Vector2};

    fn car_corner() -> QuarterCarParams {
        QuarterCarParams {
            tyre_mass_kg: 25.0,
            body_mass_kg: 1100.0 / 4.0,
            tyre_stiffness_n_per_m: 800e3,
            suspension_stiffness_n_per_m: 70e3,
            tyre_damping_n_s_per_m: 98.0,
            suspension_damping_n_s_per_m: 4900.0,
        }
    }

    /// Complex amplitude of (z1, z2) for zg'' = Re(A e^{i w t}): (K - w^2 M + i w C) Z = -M 1 A.
    fn closed_form(p: &QuarterCarParams, omega: f64) -> (Complex<f64>, Complex<f64>) {
        let (m, c, k) = p.matrices();
        let dyn_m: Matrix2<Complex<f64>> = k.map(|v| Complex::new(v, 0.0))
            - m.map(|v| Complex::new(v * omega * omega, 0.0))
            + c.map(|v| Complex::new(0.0, v * omega));
        let rhs = Vector2::new(Complex::new(-m[(0, 0)], 0.0), Complex::new(-m[(1, 1)], 0.0));
        let z = dyn_m.lu().solve(&rhs).expect("regular");
        (z[0], z[1])
    }

    /// Natural frequencies [rad/s] of the undamped quarter car.
    fn natural_frequencies(p: &QuarterCarParams) -> (f64, f64) {
        let (m, _, k) = p.matrices();
        let (m1, m2) = (m[(0, 0)], m[(1, 1)]);
        // det(K - w^2 M) = 0, a quadratic in w^2.
        let a = m1 * m2;
        let b = -(k[(0, 0)] * m2 + k[(1, 1)] * m1);
        let c = k[(0, 0)] * k[(1, 1)] - k[(0, 1)] * k[(1, 0)];
        let disc = (b * b - 4.0 * a * c).sqrt();
        (
            ((-b - disc) / (2.0 * a)).sqrt(),
            ((-b + disc) / (2.0 * a)).sqrt(),
        )
    }

    /// Amplitude of the last `periods` periods of a simulated response to cos(w t).
    fn simulated_amplitudes(p: &QuarterCarParams, omega: f64, dt: f64) -> (f64, f64) {
        let qc = QuarterCar::new(*p, dt);
        let period = 2.0 * std::f64::consts::PI / omega;
        // Long enough for the transient of the lightly damped body mode to die out.
        let settle = 40.0_f64.max(20.0 * period);
        let n = ((settle + 5.0 * period) / dt) as usize;
        let n_settle = (settle / dt) as usize;
        let mut x = QuarterCarState::zeros();
        let (mut max_load, mut max_body) = (0.0_f64, 0.0_f64);
        for i in 0..n {
            let (t0, t1) = (i as f64 * dt, (i + 1) as f64 * dt);
            x = qc.step(&x, (omega * t0).cos(), (omega * t1).cos());
            if i >= n_settle {
                max_load = max_load.max(qc.dynamic_tyre_load_n(&x).abs());
                max_body = max_body.max(x[2].abs());
            }
        }
        (max_load, max_body)
    }

    #[test]
    fn quarter_car_matches_closed_form_transfer_function() {
        let p = car_corner();
        let (w_body, w_wheel) = natural_frequencies(&p);
        // Body mode ~ 2.4 Hz (a quarter of 1100 kg), wheel hop ~ 30 Hz.
        assert!(
            (w_body / std::f64::consts::TAU - 2.4).abs() < 0.2,
            "{w_body}"
        );
        assert!(
            (w_wheel / std::f64::consts::TAU - 29.7).abs() < 0.5,
            "{w_wheel}"
        );
        for omega in [0.5 * w_body, w_body, 3.0 * w_body, w_wheel, 1.5 * w_wheel] {
            // The hold is exact for piecewise-linear input; resolve the cosine finely so
            // that its linear interpolant differs from it by < 0.1 % (h w < 0.08).
            let dt = (0.08 / omega).min(0.005);
            let (z1, z2) = closed_form(&p, omega);
            let load = (Complex::new(p.tyre_stiffness_n_per_m, omega * p.tyre_damping_n_s_per_m)
                * z1)
                .norm();
            let (sim_load, sim_body) = simulated_amplitudes(&p, omega, dt);
            let rel_load = (sim_load - load).abs() / load;
            let rel_body = (sim_body - z2.norm()).abs() / z2.norm();
            assert!(
                rel_load < 0.01,
                "omega {omega}: tyre load {sim_load} vs {load}"
            );
            assert!(
                rel_body < 0.01,
                "omega {omega}: body {sim_body} vs {}",
                z2.norm()
            );
        }
    }

    #[test]
    fn ground_body_transfer_matches_closed_form() {
        let (m, k, c): (f64, f64, f64) = (1200.0, 4.0 * 800e3, 4.0 * 98.0);
        let wn = (k / m).sqrt();
        for omega in [0.3 * wn, 0.9 * wn, wn, 2.0 * wn] {
            let dt = (0.05 / omega).min(0.005);
            let tr = GroundBodyTransfer::new(m, k, c, dt);
            // |a_body / a_g| = |(k + i w c) / (k - w^2 m + i w c)|
            let num = Complex::new(k, omega * c);
            let den = Complex::new(k - omega * omega * m, omega * c);
            let expected = (num / den).norm();
            // Lightly damped (zeta = 0.3 %): let the transient decay for many time constants.
            let zeta = c / (2.0 * m * wn);
            let settle = 12.0 / (zeta * wn);
            let period = std::f64::consts::TAU / omega;
            let n_settle = (settle / dt) as usize;
            let n = n_settle + (5.0 * period / dt) as usize;
            let mut x = TransferState::zeros();
            let mut peak = 0.0_f64;
            for i in 0..n {
                let (t0, t1) = (i as f64 * dt, (i + 1) as f64 * dt);
                x = tr.step(&x, (omega * t0).cos(), (omega * t1).cos());
                if i >= n_settle {
                    peak = peak.max(tr.body_accel_m_s2(&x).abs());
                }
            }
            assert!(
                (peak - expected).abs() / expected < 0.01,
                "omega/wn {}: {peak} vs {expected}",
                omega / wn
            );
        }
    }

    #[test]
    fn hold_is_exact_for_a_ramp() {
        // u'' + u = -t has the exact solution u = -t + sin t from rest.
        let tr = GroundBodyTransfer::new(1.0, 1.0, 0.0, 0.1);
        let mut x = TransferState::zeros();
        for i in 0..100 {
            x = tr.step(&x, i as f64 * 0.1, (i + 1) as f64 * 0.1);
        }
        let t: f64 = 10.0;
        assert!((x[0] - (-t + t.sin())).abs() < 1e-11, "{}", x[0]);
        assert!((x[1] - (-1.0 + t.cos())).abs() < 1e-11, "{}", x[1]);
    }
}
