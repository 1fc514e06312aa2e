//! Elastic response spectra of a single-degree-of-freedom (SDOF) oscillator.
//!
//! The oscillator of natural period T and damping ratio ξ, on ground acceleration a_g:
//!
//! ```text
//! ü + 2ξω u̇ + ω² u = −a_g(t),        ω = 2π/T,  u(0) = u̇(0) = 0
//! ```
//!
//! is stepped exactly for a ground acceleration linear between samples (Nigam, N. C. &
//! Jennings, P. C. (1969), "Calculation of response spectra from strong-motion earthquake
//! records", BSSA 59(2), 909–922, eq. 2.7):
//!
//! ```text
//! [u, u̇]ᵢ₊₁ = A [u, u̇]ᵢ + B [a_g,ᵢ, a_g,ᵢ₊₁]
//!
//! E = exp(−ξωΔt), ω_d = ω√(1−ξ²), S = sin ω_dΔt, C = cos ω_dΔt
//! A = E [ C + ξω/ω_d S        S/ω_d
//!         −ω²/ω_d S           C − ξω/ω_d S ]
//! with β₂ = (2ξ²−1)/(ω²Δt), β₃ = 2ξ/(ω³Δt):
//! B₁₁ = E[(β₂ + ξ/ω) S/ω_d + (β₃ + 1/ω²) C] − β₃
//! B₁₂ = −E[β₂ S/ω_d + β₃ C] − 1/ω² + β₃
//! B₂₁ = E[(β₂ + ξ/ω)(C − ξω/ω_d S) − (β₃ + 1/ω²)(ω_d S + ξω C)] + 1/(ω²Δt)
//! B₂₂ = −E[β₂ (C − ξω/ω_d S) − β₃ (ω_d S + ξω C)] − 1/(ω²Δt)
//! ```
//!
//! The spectral values are peaks over time (over the samples and the sub-steps below):
//!
//! ```text
//! SD  = max |u|                 relative displacement         [m]
//! PSV = ω SD                    pseudo-velocity               [m/s]
//! PSA = ω² SD                   pseudo-acceleration           [m/s²]
//! SV  = max |u̇|                 relative velocity             [m/s]
//! SA  = max |ü + a_g| = max |2ξω u̇ + ω² u|   absolute acceleration   [m/s²]
//! ```
//!
//! The recursion is exact for any Δt/T, so periods shorter than the time step are
//! allowed: the oscillator then follows the ground quasi-statically (u ≈ −a_g/ω²) and
//! PSA → PGA as T → 0.
//!
//! Exact states at the samples still miss the peaks between them: with 2 to 10 samples
//! per period the sampled peak of El Centro at 50 Hz falls up to 21 % short. So
//! [`response_spectrum`] steps each sample interval in m equal sub-steps of the same
//! piecewise-linear input, m = ⌈40 Δt/T⌉ clamped to 1..=64 (sub-step ≤ T/40, where a
//! sampled sine peak is within 1 − cos(π/40) = 0.3 % of its crest), and takes the peak
//! over all sub-steps. Sub-stepping does not change the states at the samples, only adds
//! instants to search; for T ≥ 40 Δt it is a single step, the plain recursion.
//! [`sdof_response`] returns the states at the samples only.
//!
//! For T ≫ Δt the B terms cancel: relative rounding error grows like ε/(ωΔt)³, 1e-10 at
//! T = 10 s, Δt = 0.01 s.

use serde::{Deserialize, Serialize};

use super::{check_damping, check_dt, check_periods, check_series, MeasureError};

/// 5 % of critical, the damping of design spectra.
pub const SPECTRUM_DAMPING_DEFAULT: f64 = 0.05;

/// Nigam–Jennings step matrices of one oscillator at one time step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NigamJennings {
    pub(crate) omega: f64,
    a11: f64,
    a12: f64,
    a21: f64,
    a22: f64,
    b11: f64,
    b12: f64,
    b21: f64,
    b22: f64,
}

impl NigamJennings {
    /// Step matrices for period `period_s` > 0, damping ≥ 0, step `dt_s` > 0 (validated
    /// by the callers). Below critical damping they are the closed form above; at and
    /// above it (the high modes of a Rayleigh-damped structure) the same exact
    /// first-order hold comes from a matrix exponential ([`Self::by_exponential`]).
    pub(crate) fn new(period_s: f64, damping: f64, dt_s: f64) -> Self {
        if damping >= 1.0 {
            return Self::by_exponential(period_s, damping, dt_s);
        }
        let xi = damping;
        let w = 2.0 * std::f64::consts::PI / period_s;
        let sq = (1.0 - xi * xi).sqrt();
        let wd = w * sq;
        let e = (-xi * w * dt_s).exp();
        let (s, c) = (wd * dt_s).sin_cos();
        let w2 = w * w;
        let b2 = (2.0 * xi * xi - 1.0) / (w2 * dt_s);
        let b3 = 2.0 * xi / (w2 * w * dt_s);
        let damped_c = c - xi / sq * s;
        let wd_s_xw_c = wd * s + xi * w * c;
        Self {
            omega: w,
            a11: e * (c + xi / sq * s),
            a12: e * s / wd,
            a21: -e * w / sq * s,
            a22: e * damped_c,
            b11: e * ((b2 + xi / w) * s / wd + (b3 + 1.0 / w2) * c) - b3,
            b12: -e * (b2 * s / wd + b3 * c) - 1.0 / w2 + b3,
            b21: e * ((b2 + xi / w) * damped_c - (b3 + 1.0 / w2) * wd_s_xw_c) + 1.0 / (w2 * dt_s),
            b22: -e * (b2 * damped_c - b3 * wd_s_xw_c) - 1.0 / (w2 * dt_s),
        }
    }

    /// The exact step of `x' = A x + b a_g` for `a_g` linear over the step, by Van Loan's
    /// augmented exponential (as `sim::linear` discretises the vehicle's linear parts):
    /// `exp([[A h, b h, 0], [0, 0, 1], [0, 0, 0]]) = [[Φ, Γ_a, Γ_b], ..]`, `G1 = Γ_b`,
    /// `G0 = Γ_a − Γ_b`. Valid for any damping; used at ζ ≥ 1, where the closed form's
    /// `ω_d` is zero or imaginary.
    ///
    /// The state is scaled to (ω u, u̇), so that `A h = [[0, ω h], [−ω h, −2ζω h]]` has
    /// entries of one size and the exponential of a 200 Hz mode at 0.01 s keeps its
    /// precision (unscaled, `ω² h` would be 10⁴ times `ω h`).
    fn by_exponential(period_s: f64, damping: f64, dt_s: f64) -> Self {
        let w = 2.0 * std::f64::consts::PI / period_s;
        let h = dt_s;
        let mut aug = nalgebra::Matrix4::<f64>::zeros();
        aug[(0, 1)] = w * h;
        aug[(1, 0)] = -w * h;
        aug[(1, 1)] = -2.0 * damping * w * h;
        // b = (0, −1): the load −a_g enters the velocity.
        aug[(1, 2)] = -h;
        aug[(2, 3)] = 1.0;
        let e = aug.exp();
        // Back from (ω u, u̇): Φ = D⁻¹ Φ' D and G = D⁻¹ G' with D = diag(ω, 1).
        let (ga, gb) = ([e[(0, 2)], e[(1, 2)]], [e[(0, 3)], e[(1, 3)]]);
        Self {
            omega: w,
            a11: e[(0, 0)],
            a12: e[(0, 1)] / w,
            a21: e[(1, 0)] * w,
            a22: e[(1, 1)],
            b11: (ga[0] - gb[0]) / w,
            b12: gb[0] / w,
            b21: ga[1] - gb[1],
            b22: gb[1],
        }
    }

    /// One step: state (u, u̇) at sample i and the ground accelerations at i and i+1.
    #[inline]
    pub(crate) fn step(&self, u: f64, v: f64, ag0: f64, ag1: f64) -> (f64, f64) {
        (
            self.a11 * u + self.a12 * v + self.b11 * ag0 + self.b12 * ag1,
            self.a21 * u + self.a22 * v + self.b21 * ag0 + self.b22 * ag1,
        )
    }
}

/// Sub-steps per sample interval for the peak search of [`response_spectrum`].
pub(crate) fn substeps(period_s: f64, dt_s: f64) -> usize {
    // The 1e-12 keeps an exact ratio such as 40·0.01/0.1 from rounding up to 5.
    let m = (40.0 * dt_s / period_s * (1.0 - 1e-12)).ceil();
    m.clamp(1.0, 64.0) as usize
}

/// Calls `f(u, u̇)` at rest and then after every one of `m` sub-steps of each sample
/// interval; `nj` must be built for the sub-step Δt/m.
fn run_sdof_substeps(
    nj: &NigamJennings,
    accel_m_s2: &[f64],
    m: usize,
    mut f: impl FnMut(f64, f64),
) {
    let (mut u, mut v) = (0.0, 0.0);
    f(u, v);
    let inv_m = 1.0 / m as f64;
    for w in accel_m_s2.windows(2) {
        let (a0, da) = (w[0], w[1] - w[0]);
        let mut prev = a0;
        for j in 1..=m {
            // The same linear input, evaluated at the sub-step ends (exact at j = m).
            let next = if j == m {
                w[1]
            } else {
                a0 + da * (j as f64 * inv_m)
            };
            (u, v) = nj.step(u, v, prev, next);
            f(u, v);
            prev = next;
        }
    }
}

/// Calls `f(u, u̇)` at every sample, starting at rest.
pub(crate) fn run_sdof(nj: &NigamJennings, accel_m_s2: &[f64], mut f: impl FnMut(f64, f64)) {
    let (mut u, mut v) = (0.0, 0.0);
    f(u, v);
    for w in accel_m_s2.windows(2) {
        (u, v) = nj.step(u, v, w[0], w[1]);
        f(u, v);
    }
}

/// Elastic response spectrum on a period grid; every vector is parallel to `periods_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ResponseSpectrum {
    /// Oscillator periods (s), as given.
    pub periods_s: Vec<f64>,
    /// Damping ratio (fraction of critical).
    pub damping: f64,
    /// Spectral displacement max |u| (m).
    pub sd_m: Vec<f64>,
    /// Pseudo-spectral velocity ω·SD (m/s).
    pub psv_m_s: Vec<f64>,
    /// Pseudo-spectral acceleration ω²·SD (m/s²).
    pub psa_m_s2: Vec<f64>,
    /// Peak relative velocity max |u̇| (m/s).
    pub sv_rel_m_s: Vec<f64>,
    /// Peak absolute acceleration max |ü + a_g| (m/s²).
    pub sa_abs_m_s2: Vec<f64>,
}

/// Response time histories of one oscillator, one value per input sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SdofResponse {
    /// Relative displacement u (m).
    pub displacement_m: Vec<f64>,
    /// Relative velocity u̇ (m/s).
    pub velocity_m_s: Vec<f64>,
    /// Absolute acceleration ü + a_g (m/s²).
    pub abs_accel_m_s2: Vec<f64>,
}

/// Response spectrum of `accel_m_s2` (m/s², step `dt_s`) on `periods_s` (each > 0, any
/// order) at `damping` ∈ [0, 1) (5 % is [`SPECTRUM_DAMPING_DEFAULT`]), peaks searched on
/// sub-steps ≤ T/40; see the [module docs](self).
pub fn response_spectrum(
    accel_m_s2: &[f64],
    dt_s: f64,
    periods_s: &[f64],
    damping: f64,
) -> Result<ResponseSpectrum, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    check_periods(periods_s)?;
    check_damping(damping)?;
    let n = periods_s.len();
    let mut out = ResponseSpectrum {
        periods_s: periods_s.to_vec(),
        damping,
        sd_m: Vec::with_capacity(n),
        psv_m_s: Vec::with_capacity(n),
        psa_m_s2: Vec::with_capacity(n),
        sv_rel_m_s: Vec::with_capacity(n),
        sa_abs_m_s2: Vec::with_capacity(n),
    };
    for &t in periods_s {
        let m = substeps(t, dt_s);
        let nj = NigamJennings::new(t, damping, dt_s / m as f64);
        let w = nj.omega;
        let (c_v, c_u) = (2.0 * damping * w, w * w);
        let (mut sd, mut sv, mut sa) = (0.0_f64, 0.0_f64, 0.0_f64);
        run_sdof_substeps(&nj, accel_m_s2, m, |u, v| {
            sd = sd.max(u.abs());
            sv = sv.max(v.abs());
            sa = sa.max((c_v * v + c_u * u).abs());
        });
        out.sd_m.push(sd);
        out.psv_m_s.push(w * sd);
        out.psa_m_s2.push(w * w * sd);
        out.sv_rel_m_s.push(sv);
        out.sa_abs_m_s2.push(sa);
    }
    Ok(out)
}

/// Time histories of one oscillator (period `period_s` > 0, `damping` ∈ [0, 1)) under
/// `accel_m_s2`, starting at rest.
pub fn sdof_response(
    accel_m_s2: &[f64],
    dt_s: f64,
    period_s: f64,
    damping: f64,
) -> Result<SdofResponse, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    check_periods(&[period_s])?;
    check_damping(damping)?;
    let nj = NigamJennings::new(period_s, damping, dt_s);
    let n = accel_m_s2.len();
    let mut out = SdofResponse {
        displacement_m: Vec::with_capacity(n),
        velocity_m_s: Vec::with_capacity(n),
        abs_accel_m_s2: Vec::with_capacity(n),
    };
    let (c_v, c_u) = (2.0 * damping * nj.omega, nj.omega * nj.omega);
    run_sdof(&nj, accel_m_s2, |u, v| {
        out.displacement_m.push(u);
        out.velocity_m_s.push(v);
        out.abs_accel_m_s2.push(-(c_v * v + c_u * u));
    });
    Ok(out)
}

/// `count` periods from `min_s` to `max_s` (both included), equally spaced in log T.
pub fn log_spaced_periods_s(
    min_s: f64,
    max_s: f64,
    count: usize,
) -> Result<Vec<f64>, MeasureError> {
    check_periods(&[min_s, max_s])?;
    if max_s <= min_s {
        return Err(MeasureError::InvalidParameter {
            name: "max_s".to_owned(),
            value: max_s,
            expected: format!("a period > min_s = {min_s} s"),
        });
    }
    if count < 2 {
        return Err(MeasureError::InvalidParameter {
            name: "count".to_owned(),
            value: count as f64,
            expected: "at least 2 periods".to_owned(),
        });
    }
    let (l0, l1) = (min_s.ln(), max_s.ln());
    let step = (l1 - l0) / (count - 1) as f64;
    let mut p: Vec<f64> = (0..count).map(|i| (l0 + step * i as f64).exp()).collect();
    // Pin the ends so that a grid from 0.1 to 2.5 s really starts and ends there.
    p[0] = min_s;
    p[count - 1] = max_s;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn static_load_gives_static_deflection() {
        // Constant ground acceleration: u → −a_g/ω², u̇ → 0 (fixed point of the step).
        let nj = NigamJennings::new(0.5, 0.05, 0.01);
        let a = vec![2.0; 20_000];
        let r = sdof_response(&a, 0.01, 0.5, 0.05).unwrap();
        let w = nj.omega;
        assert!((r.displacement_m[19_999] + 2.0 / (w * w)).abs() < 1e-12);
        assert!(r.velocity_m_s[19_999].abs() < 1e-12);
        // Undamped: the step overshoots to twice the static deflection.
        let s = response_spectrum(&a[..200], 0.01, &[0.5], 0.0).unwrap();
        assert_rel(s.sd_m[0], 2.0 * 2.0 / (w * w), 1e-3, "undamped step");
    }

    /// The exponential form is the same exact step as the closed form, wherever both
    /// apply (below critical), from a mode far longer than the step to one far shorter.
    #[test]
    fn exponential_step_equals_the_closed_form_below_critical() {
        for (period_s, xi) in [
            (10.0, 0.0),
            (1.0, 0.05),
            (0.2, 0.5),
            (0.05, 0.9),
            (0.005, 0.99),
        ] {
            let closed = NigamJennings::new(period_s, xi, 0.01);
            let by_exp = NigamJennings::by_exponential(period_s, xi, 0.01);
            let w = closed.omega;
            // Each entry relative to its row's scale in (u, u̇/ω) units.
            let pairs = [
                (closed.a11, by_exp.a11, 1.0),
                (closed.a12, by_exp.a12, 1.0 / w),
                (closed.a21, by_exp.a21, w),
                (closed.a22, by_exp.a22, 1.0),
                (closed.b11, by_exp.b11, 1.0 / (w * w)),
                (closed.b12, by_exp.b12, 1.0 / (w * w)),
                (closed.b21, by_exp.b21, 1.0 / w),
                (closed.b22, by_exp.b22, 1.0 / w),
            ];
            for (k, (a, b, scale)) in pairs.into_iter().enumerate() {
                assert!(
                    (a - b).abs() <= 1e-9 * scale,
                    "T = {period_s} s, ξ = {xi}, entry {k}: closed form {a}, exponential {b}"
                );
            }
        }
    }

    /// Overdamped and critically damped oscillators (the high modes of a Rayleigh-damped
    /// structure) against the closed-form step response from rest:
    /// u(t) = −(a/ω²)·[1 − (λ₂e^{λ₁t} − λ₁e^{λ₂t})/(λ₂ − λ₁)], λ₁,₂ = −ω(ξ ∓ √(ξ²−1)),
    /// and at ξ = 1, u(t) = −(a/ω²)·[1 − (1 + ωt)e^{−ωt}]. A constant input is linear
    /// between samples, so the step must match to rounding.
    #[test]
    fn overdamped_and_critical_step_responses_match_closed_form() {
        let (amp, dt) = (1.5, 0.01);
        let a = vec![amp; 401];
        for (period_s, xi) in [
            (0.5, 1.0),
            (0.5, 1.01),
            (0.2, 1.59),
            (0.005, 3.0),
            (2.0, 20.0),
        ] {
            let r = sdof_response_any_damping(&a, dt, period_s, xi);
            let w = 2.0 * PI / period_s;
            let exact = |t: f64| {
                let shape = if xi == 1.0 {
                    (1.0 + w * t) * (-w * t).exp()
                } else {
                    let root = (xi * xi - 1.0).sqrt();
                    let (l1, l2) = (-w * (xi - root), -w * (xi + root));
                    (l2 * (l1 * t).exp() - l1 * (l2 * t).exp()) / (l2 - l1)
                };
                -amp / (w * w) * (1.0 - shape)
            };
            let scale = amp / (w * w);
            for (i, u) in r.iter().enumerate() {
                let want = exact(i as f64 * dt);
                assert!(
                    (u - want).abs() <= 1e-9 * scale,
                    "T = {period_s} s, ξ = {xi}, t = {} s: {u} against {want}",
                    i as f64 * dt
                );
            }
        }
    }

    /// Displacements of an oscillator of any damping from rest (the spectra themselves
    /// stay below critical, as design spectra are).
    fn sdof_response_any_damping(a: &[f64], dt: f64, period_s: f64, xi: f64) -> Vec<f64> {
        let nj = NigamJennings::new(period_s, xi, dt);
        let mut u = Vec::new();
        run_sdof(&nj, a, |x, _| u.push(x));
        u
    }

    #[test]
    fn harmonic_input_at_resonance_matches_closed_form() {
        // a_g = A sin ωt at ω = ω_n, from rest: steady amplitude A/(2ξω²) (dynamic
        // amplification 1/(2ξ)) reached after the transient exp(−ξωt) has decayed; 60 s
        // at ξ = 5 %, T = 1 s leaves e^-18.8. The piecewise-linear input differs from the
        // sine by (ωdt)²/12 = 8e-5 in amplitude at 200 samples/cycle.
        let (amp, t, xi, dt) = (0.8, 1.0, 0.05, 0.005);
        let w = 2.0 * PI / t;
        let n = 12_001;
        let a: Vec<f64> = (0..n).map(|i| amp * (w * i as f64 * dt).sin()).collect();
        let r = sdof_response(&a, dt, t, xi).unwrap();
        let tail_peak = r.displacement_m[n - 1000..]
            .iter()
            .fold(0.0_f64, |m, u| m.max(u.abs()));
        let expected = amp / (2.0 * xi * w * w);
        assert_rel(tail_peak, expected, 2e-4, "SD at resonance");
        // Steady state u = A/(2ξω²) cos ωt lags the forcing by 90°: at t = k T, u is at
        // its crest (+), since −a_g drives it.
        assert_rel(r.displacement_m[n - 1], expected, 2e-4, "phase at t = 60 s");
        // The absolute acceleration then has amplitude A·√(1 + 4ξ²)/(2ξ).
        let tail_sa = r.abs_accel_m_s2[n - 1000..]
            .iter()
            .fold(0.0_f64, |m, x| m.max(x.abs()));
        assert_rel(
            tail_sa,
            amp * (1.0 + 4.0 * xi * xi).sqrt() / (2.0 * xi),
            2e-4,
            "SA at resonance",
        );
    }

    #[test]
    fn short_period_psa_tends_to_pga() {
        let dt = 0.01;
        let a = synthetic_record(3000, dt, 0);
        let pga = a.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        // T = dt/100: far below the time step, still exact for piecewise-linear input.
        let s = response_spectrum(&a, dt, &[1e-4, 1e-3], 0.05).unwrap();
        // u ≈ −(a_g − 2ξ ȧ_g/ω)/ω²: the slope term is ~5e-5 of PGA at T = 1e-4 s and ten
        // times that at 1e-3 s; the absolute acceleration has no such term.
        assert_rel(s.psa_m_s2[0], pga, 1e-4, "PSA(T=1e-4)");
        assert_rel(s.sa_abs_m_s2[0], pga, 1e-3, "SA(T=1e-4)");
        assert_rel(s.psa_m_s2[1], pga, 1e-3, "PSA(T=1e-3)");
    }

    #[test]
    fn long_periods_match_closed_form() {
        // a_g = A cos kt, ξ = 0, from rest: u = −A (cos kt − cos ωt)/(ω² − k²). Long
        // periods are where the B terms cancel (module docs); the piecewise-linear input
        // error is (k dt)²/12 = 3e-6.
        let (amp, dt) = (0.5, 0.01);
        let k = 2.0 * PI / 10.0;
        let a: Vec<f64> = (0..6001).map(|i| amp * (k * i as f64 * dt).cos()).collect();
        for t in [20.0, 100.0] {
            let w = 2.0 * PI / t;
            let r = sdof_response(&a, dt, t, 0.0).unwrap();
            let exact = |i: usize| {
                let ti = i as f64 * dt;
                -amp * ((k * ti).cos() - (w * ti).cos()) / (w * w - k * k)
            };
            let scale = (0..6001).fold(0.0_f64, |m, i| m.max(exact(i).abs()));
            let err = (0..6001).fold(0.0_f64, |m, i| {
                m.max((r.displacement_m[i] - exact(i)).abs())
            });
            assert!(
                err / scale < 1e-5,
                "T = {t} s: relative error {}",
                err / scale
            );
        }
    }

    #[test]
    fn undamped_psa_equals_sa() {
        // ξ = 0: ü + a_g = −ω²u, so the absolute-acceleration and pseudo spectra coincide.
        let a = synthetic_record(2000, 0.01, 1);
        let s = response_spectrum(&a, 0.01, &[0.1, 0.5, 2.0], 0.0).unwrap();
        for (p, sa) in s.psa_m_s2.iter().zip(&s.sa_abs_m_s2) {
            assert_rel(*p, *sa, 1e-12, "ξ = 0");
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let a = [0.0, 1.0];
        assert!(matches!(
            response_spectrum(&a, 0.01, &[0.1, -1.0], 0.05),
            Err(MeasureError::InvalidPeriod { index: 1, .. })
        ));
        assert!(matches!(
            response_spectrum(&a, 0.01, &[0.0], 0.05),
            Err(MeasureError::InvalidPeriod { index: 0, .. })
        ));
        assert!(matches!(
            response_spectrum(&a, 0.01, &[f64::NAN], 0.05),
            Err(MeasureError::InvalidPeriod { .. })
        ));
        for xi in [1.0, -0.1, f64::NAN] {
            assert!(matches!(
                response_spectrum(&a, 0.01, &[1.0], xi),
                Err(MeasureError::InvalidDamping { .. })
            ));
        }
        assert!(matches!(
            response_spectrum(&[], 0.01, &[1.0], 0.05),
            Err(MeasureError::Empty { .. })
        ));
        assert!(matches!(
            sdof_response(&[f64::NAN], 0.01, 1.0, 0.05),
            Err(MeasureError::NonFinite { .. })
        ));
        assert!(matches!(
            response_spectrum(&a, 0.0, &[1.0], 0.05),
            Err(MeasureError::InvalidTimeStep { .. })
        ));
        // An empty period grid is not an error: it is an empty spectrum.
        assert!(response_spectrum(&a, 0.01, &[], 0.05)
            .unwrap()
            .sd_m
            .is_empty());
        assert!(log_spaced_periods_s(1.0, 1.0, 5).is_err());
        assert!(log_spaced_periods_s(0.0, 1.0, 5).is_err());
        assert!(log_spaced_periods_s(0.1, 1.0, 1).is_err());
    }

    #[test]
    fn log_grid() {
        let p = log_spaced_periods_s(0.1, 10.0, 5).unwrap();
        let expected = [
            0.1,
            0.316_227_766_016_837_94,
            1.0,
            3.162_277_660_168_379_5,
            10.0,
        ];
        for (a, b) in p.iter().zip(expected) {
            assert_rel(*a, b, 1e-13, "log grid");
        }
        assert_eq!(p[0], 0.1);
        assert_eq!(p[4], 10.0);
    }

    #[test]
    fn zero_record_has_zero_spectrum() {
        let s = response_spectrum(&[0.0; 100], 0.01, &[0.05, 1.0, 5.0], 0.05).unwrap();
        assert!(s
            .sd_m
            .iter()
            .chain(&s.psa_m_s2)
            .chain(&s.sa_abs_m_s2)
            .all(|&v| v == 0.0));
    }

    /// Same algorithm, independent code: eqsig 1.2.17 `sdof.response_series`
    /// (Nigam & Jennings) on the record refined to the same sub-steps, periods rescaled
    /// in `scripts/reference/measures/measures_ref.py` to cancel eqsig's truncated 2π = 6.2831853.
    /// Reached: 4e-13 relative on every value.
    #[test]
    fn synthetic_spectrum_matches_eqsig() {
        let dt = 0.01;
        let a = synthetic_record(3000, dt, 0);
        let s = response_spectrum(&a, dt, &SYN_PERIODS_S, 0.05).unwrap();
        for i in 0..SYN_PERIODS_S.len() {
            let t = SYN_PERIODS_S[i];
            assert_rel(s.sd_m[i], SYN_SD_M[i], 1e-11, &format!("SD({t})"));
            assert_rel(s.psa_m_s2[i], SYN_PSA_M_S2[i], 1e-11, &format!("PSA({t})"));
            assert_rel(s.sv_rel_m_s[i], SYN_SV_M_S[i], 1e-11, &format!("SV({t})"));
            assert_rel(s.sa_abs_m_s2[i], SYN_SA_M_S2[i], 1e-11, &format!("SA({t})"));
        }
    }

    /// El Centro NS (`elcentro.txt`, 1560 samples at 0.02 s), 20 periods 0.02–10 s:
    /// - eqsig 1.2.17, same algorithm and sub-steps: 4e-13 reached;
    /// - pyrotd 0.6.1, a frequency-domain oscillator (independent algorithm), given the
    ///   record linearly interpolated to dt/20 and zero-padded: 0.16 % reached, at every
    ///   period (`scripts/reference/measures/measures_ref.py` prints the per-period differences).
    #[test]
    fn elcentro_spectrum_matches_references() {
        let Some(rec) = elcentro_ns() else { return };
        let dt = 0.02;
        let s = response_spectrum(&rec, dt, &ELC_PERIODS_S, 0.05).unwrap();
        for i in 0..ELC_PERIODS_S.len() {
            let t = ELC_PERIODS_S[i];
            assert_rel(s.sd_m[i], ELC_SD_M[i], 1e-11, &format!("SD({t})"));
            assert_rel(s.psa_m_s2[i], ELC_PSA_M_S2[i], 1e-11, &format!("PSA({t})"));
            assert_rel(s.sv_rel_m_s[i], ELC_SV_M_S[i], 1e-11, &format!("SV({t})"));
            assert_rel(s.sa_abs_m_s2[i], ELC_SA_M_S2[i], 1e-11, &format!("SA({t})"));
            assert_rel(
                s.psa_m_s2[i],
                ELC_PSA_PYROTD_M_S2[i],
                3e-3,
                &format!("pyrotd PSA({t})"),
            );
        }
    }

    #[test]
    fn substeps_find_peaks_between_samples() {
        // At 50 Hz and T = 0.0277 s (1.4 samples per period) the sampled El Centro peak
        // is 18 % low (scripts/reference/measures/measures_ref.py); the sub-stepped one is what pyrotd finds.
        assert_eq!(substeps(0.1, 0.01), 4);
        assert_eq!(substeps(0.4, 0.01), 1);
        assert_eq!(substeps(0.5, 0.01), 1);
        assert_eq!(substeps(0.02, 0.02), 40);
        assert_eq!(substeps(1e-4, 0.01), 64);
        let a = synthetic_record(3000, 0.01, 0);
        let sub = response_spectrum(&a, 0.01, &[0.03], 0.05).unwrap();
        let r = sdof_response(&a, 0.01, 0.03, 0.05).unwrap();
        let sampled = r.displacement_m.iter().fold(0.0_f64, |m, u| m.max(u.abs()));
        assert!(sub.sd_m[0] >= sampled);
    }
}
