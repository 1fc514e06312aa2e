//! Peak ground acceleration, velocity and displacement.
//!
//! Velocity and displacement come from trapezoidal integration of the acceleration,
//! starting from rest, after an optional baseline correction of the velocity
//! ([`Baseline`]):
//!
//! ```text
//! v_raw[0] = 0,   v_raw[i] = v_raw[i-1] + dt/2 · (a[i-1] + a[i])
//! v[i]     = v_raw[i] − p(t_i)     p = polynomial of degree `order` minimising
//!                                      ∫ (v_raw − p)² dt over the whole record (trapezoid
//!                                      weights; Baseline::VelocityPolynomial)
//! d[0] = 0,       d[i] = d[i-1] + dt/2 · (v[i-1] + v[i])
//! PGV = max |v|,  PGD = max |d|
//! ```
//!
//! Removing p from the velocity is the same as removing p' (a polynomial of degree
//! `order − 1`) from the acceleration plus an initial-velocity offset; the displacement is
//! integrated from the corrected velocity and not corrected further. Degree 1 (the
//! default) removes a constant acceleration offset and a wrong initial velocity, and leaves
//! a sine of whole cycles untouched (cos ωt is orthogonal to 1 and t over whole cycles),
//! which is what the analytic test relies on. Degree 2 is the classic quadratic velocity
//! fit (Boore 2001, "Effect of baseline corrections on displacements and response
//! spectra…", BSSA 91(5)); it also removes a linear acceleration trend but bends the
//! velocity of a short record: for a sine of n whole cycles it adds a Legendre P2 term
//! of amplitude 1.52/n² of the velocity amplitude.
//!
//! None of this replaces high-pass filtering of raw records; already processed records
//! (PEER NGA, K-NET after its own processing) need at most degree 1.

use serde::{Deserialize, Serialize};

use super::{check_components, check_dt, check_series, MeasureError};

/// The largest absolute value of a series and when it first occurs.
///
/// The unit of `value` is that of the function that returned it (its name says).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(as = SamplePeak)]
pub struct Peak {
    /// max |x| (unit of the measure; always ≥ 0).
    pub value: f64,
    /// Time of the earliest sample reaching `value`, from the first sample (s).
    pub time_s: f64,
    /// Zero-based index of that sample.
    pub index: usize,
}

/// How the velocity is corrected before PGV and PGD; see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Baseline {
    /// Integrate as is, from rest.
    None,
    /// Subtract the least-squares polynomial of degree `order` (0 to 3) in time fitted to
    /// the integrated velocity.
    VelocityPolynomial {
        /// Polynomial degree, 0 to 3.
        order: u8,
    },
}

impl Baseline {
    /// The default: remove a least-squares straight line from the velocity.
    pub const DEFAULT: Baseline = Baseline::VelocityPolynomial { order: 1 };
    /// The largest admissible polynomial degree: higher ones start to remove signal.
    pub const MAX_ORDER: u8 = 3;
}

impl Default for Baseline {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Ground velocity and displacement of a record, after the baseline correction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Kinematics {
    /// Ground velocity at each sample (m/s).
    pub velocity_m_s: Vec<f64>,
    /// Ground displacement at each sample (m), integrated from the corrected velocity.
    pub displacement_m: Vec<f64>,
}

/// Index and value of the earliest max |x|; a caller has checked `x` is non-empty.
pub(crate) fn peak_of(x: &[f64], dt_s: f64) -> Peak {
    let mut index = 0;
    let mut value = 0.0_f64;
    for (i, v) in x.iter().enumerate() {
        // Strictly greater keeps the earliest of equal peaks.
        if v.abs() > value {
            value = v.abs();
            index = i;
        }
    }
    Peak {
        value,
        time_s: index as f64 * dt_s,
        index,
    }
}

/// Peak ground acceleration: max |a| (m/s²) and the time of its first occurrence.
pub fn pga_m_s2(accel_m_s2: &[f64], dt_s: f64) -> Result<Peak, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    Ok(peak_of(accel_m_s2, dt_s))
}

/// Vector PGA of 2 or 3 components of one record (m/s²).
///
/// ```text
/// PGA_vec = max_i sqrt(a1[i]² + a2[i]² (+ a3[i]²))
/// ```
///
/// This is the peak of the resultant, not the resultant of the component peaks, which
/// usually occur at different times.
pub fn vector_pga_m_s2(components_m_s2: &[&[f64]], dt_s: f64) -> Result<Peak, MeasureError> {
    check_dt(dt_s)?;
    if !(2..=3).contains(&components_m_s2.len()) {
        return Err(MeasureError::ComponentCount {
            measure: "vector PGA".to_owned(),
            actual: components_m_s2.len(),
            expected: "2 or 3".to_owned(),
        });
    }
    const NAMES: [&str; 3] = ["component 0", "component 1", "component 2"];
    check_components(&NAMES[..components_m_s2.len()], components_m_s2)?;
    let n = components_m_s2[0].len();
    let mut best = Peak {
        value: 0.0,
        time_s: 0.0,
        index: 0,
    };
    for i in 0..n {
        let norm = components_m_s2
            .iter()
            .map(|c| c[i] * c[i])
            .sum::<f64>()
            .sqrt();
        if norm > best.value {
            best = Peak {
                value: norm,
                time_s: i as f64 * dt_s,
                index: i,
            };
        }
    }
    Ok(best)
}

/// Ground velocity and displacement by trapezoidal integration from rest, with the
/// velocity corrected by `baseline`; see the [module docs](self) for the exact procedure.
pub fn integrate_motion(
    accel_m_s2: &[f64],
    dt_s: f64,
    baseline: Baseline,
) -> Result<Kinematics, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    let mut velocity = cumulative_trapezoid(accel_m_s2, dt_s);
    match baseline {
        Baseline::None => {}
        Baseline::VelocityPolynomial { order } => {
            if order > Baseline::MAX_ORDER {
                return Err(MeasureError::InvalidParameter {
                    name: "baseline.order".to_owned(),
                    value: f64::from(order),
                    expected: format!("a polynomial degree from 0 to {}", Baseline::MAX_ORDER),
                });
            }
            remove_polynomial(&mut velocity, usize::from(order));
        }
    }
    let displacement = cumulative_trapezoid(&velocity, dt_s);
    Ok(Kinematics {
        velocity_m_s: velocity,
        displacement_m: displacement,
    })
}

/// Peak ground velocity (m/s) after `baseline`; see [`integrate_motion`].
pub fn pgv_m_s(accel_m_s2: &[f64], dt_s: f64, baseline: Baseline) -> Result<Peak, MeasureError> {
    let k = integrate_motion(accel_m_s2, dt_s, baseline)?;
    Ok(peak_of(&k.velocity_m_s, dt_s))
}

/// Peak ground displacement (m) after `baseline`; see [`integrate_motion`].
pub fn pgd_m(accel_m_s2: &[f64], dt_s: f64, baseline: Baseline) -> Result<Peak, MeasureError> {
    let k = integrate_motion(accel_m_s2, dt_s, baseline)?;
    Ok(peak_of(&k.displacement_m, dt_s))
}

fn cumulative_trapezoid(x: &[f64], dt_s: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len());
    let mut acc = 0.0;
    out.push(0.0);
    for w in x.windows(2) {
        acc += 0.5 * dt_s * (w[0] + w[1]);
        out.push(acc);
    }
    out.truncate(x.len());
    out
}

/// Legendre polynomials P0..P3 at x ∈ [-1, 1]: nearly orthogonal on a uniform grid, so the
/// normal equations stay well conditioned (monomials in raw seconds would not).
fn legendre(x: f64) -> [f64; 4] {
    [
        1.0,
        x,
        0.5 * (3.0 * x * x - 1.0),
        0.5 * x * (5.0 * x * x - 3.0),
    ]
}

/// Subtracts the least-squares polynomial of degree `order` (≤ 3) from `y` in place.
///
/// The squared residual is weighted with the trapezoid weights (½ at both ends), i.e. the
/// fit minimises ∫ (y − p)² dt rather than a plain sum. The two agree to O(1/n) on real
/// records, but only the integral form makes cos ωt of whole cycles exactly orthogonal
/// to 1 and t, independent of the sampling.
fn remove_polynomial(y: &mut [f64], order: usize) {
    let n = y.len();
    // A degree-(n-1) polynomial through n points fits exactly; never ask for more.
    let m = order.min(n.saturating_sub(1)) + 1;
    let x_of = |i: usize| {
        if n > 1 {
            2.0 * i as f64 / (n - 1) as f64 - 1.0
        } else {
            0.0
        }
    };
    let weight = |i: usize| {
        if n > 1 && (i == 0 || i == n - 1) {
            0.5
        } else {
            1.0
        }
    };
    let mut g = [[0.0_f64; 4]; 4];
    let mut r = [0.0_f64; 4];
    for (i, yi) in y.iter().enumerate() {
        let p = legendre(x_of(i));
        let w = weight(i);
        for j in 0..m {
            r[j] += w * p[j] * yi;
            for k in 0..m {
                g[j][k] += w * p[j] * p[k];
            }
        }
    }
    let c = solve_small(g, r, m);
    for (i, yi) in y.iter_mut().enumerate() {
        let p = legendre(x_of(i));
        *yi -= (0..m).map(|j| c[j] * p[j]).sum::<f64>();
    }
}

/// Gaussian elimination with partial pivoting on the leading m×m block.
fn solve_small(mut g: [[f64; 4]; 4], mut r: [f64; 4], m: usize) -> [f64; 4] {
    for col in 0..m {
        let pivot = (col..m)
            .max_by(|&a, &b| g[a][col].abs().total_cmp(&g[b][col].abs()))
            .unwrap_or(col);
        g.swap(col, pivot);
        r.swap(col, pivot);
        let pivot_row = g[col];
        for row in col + 1..m {
            let f = g[row][col] / pivot_row[col];
            for (x, p) in g[row][col..m].iter_mut().zip(&pivot_row[col..m]) {
                *x -= f * p;
            }
            r[row] -= f * r[col];
        }
    }
    let mut c = [0.0; 4];
    for row in (0..m).rev() {
        let s: f64 = (row + 1..m).map(|k| g[row][k] * c[k]).sum();
        c[row] = (r[row] - s) / g[row][row];
    }
    c
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn pga_is_max_abs_and_earliest() {
        let a = [0.1, -0.5, 0.3, 0.5, -0.2];
        let p = pga_m_s2(&a, 0.02).unwrap();
        assert_eq!(p.value, 0.5);
        assert_eq!(p.index, 1);
        assert!((p.time_s - 0.02).abs() < 1e-15);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(matches!(
            pga_m_s2(&[], 0.01),
            Err(MeasureError::Empty { .. })
        ));
        assert!(matches!(
            pga_m_s2(&[1.0, f64::NAN], 0.01),
            Err(MeasureError::NonFinite { index: 1, .. })
        ));
        for dt in [0.0, -0.01, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                pgv_m_s(&[1.0], dt, Baseline::None),
                Err(MeasureError::InvalidTimeStep { .. })
            ));
        }
        assert!(matches!(
            pgd_m(&[1.0, 2.0], 0.01, Baseline::VelocityPolynomial { order: 4 }),
            Err(MeasureError::InvalidParameter { .. })
        ));
        assert!(matches!(
            vector_pga_m_s2(&[&[1.0]], 0.01),
            Err(MeasureError::ComponentCount { actual: 1, .. })
        ));
        assert!(matches!(
            vector_pga_m_s2(&[&[1.0], &[1.0, 2.0]], 0.01),
            Err(MeasureError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn vector_pga_is_peak_of_resultant() {
        // Component peaks at different times: the resultant peak is neither of them.
        let x = [3.0, 0.0, 2.0];
        let y = [0.0, 3.5, 2.0];
        let p = vector_pga_m_s2(&[&x, &y], 0.1).unwrap();
        assert!((p.value - 3.5).abs() < 1e-15);
        assert_eq!(p.index, 1);
        let z = [0.0, 0.0, 3.0];
        let p3 = vector_pga_m_s2(&[&x, &y, &z], 0.1).unwrap();
        assert!((p3.value - 17.0_f64.sqrt()).abs() < 1e-15);
        assert_eq!(p3.index, 2);
    }

    #[test]
    fn sine_gives_analytic_pgv_and_pgd() {
        // a = A sin ωt over 10 whole cycles. The stationary motion has v = −A/ω cos ωt and
        // d = −A/ω² sin ωt, so PGV = A/ω and PGD = A/ω². Integrated from rest the velocity
        // carries the offset +A/ω, which the degree-1 correction removes exactly (whole
        // cycles); what is left is the trapezoid error, relative (ω dt)²/12 = 8e-5
        // here for PGV and twice that for PGD.
        let (amp, f, dt) = (2.0, 1.0, 0.005);
        let a = sine(2001, dt, amp, f);
        let w = 2.0 * PI * f;
        let pgv = pgv_m_s(&a, dt, Baseline::DEFAULT).unwrap();
        let pgd = pgd_m(&a, dt, Baseline::DEFAULT).unwrap();
        assert_rel(pgv.value, amp / w, 1e-4, "PGV");
        assert_rel(pgd.value, amp / (w * w), 2e-4, "PGD");

        // Without correction: the one-sided velocity pulse 2A/ω, and a displacement that
        // drifts by A/ω per second, peaking at the end: A/ω · L (sin L = 0).
        let raw_v = pgv_m_s(&a, dt, Baseline::None).unwrap();
        let raw_d = pgd_m(&a, dt, Baseline::None).unwrap();
        assert_rel(raw_v.value, 2.0 * amp / w, 2e-4, "raw PGV");
        assert_rel(raw_d.value, amp / w * 10.0, 2e-4, "raw PGD");
        assert_eq!(raw_d.index, 2000);

        // Degree 2 bends the velocity by the P2 term of amplitude 1.52/n² (module docs):
        // with n = 50 cycles that is 6e-4 of A/ω, within 1e-3.
        let long = sine(10_001, 0.005, amp, 1.0);
        let pgv2 = pgv_m_s(&long, 0.005, Baseline::VelocityPolynomial { order: 2 }).unwrap();
        assert_rel(pgv2.value, amp / w, 1e-3, "PGV, degree 2, 50 cycles");
    }

    #[test]
    fn offset_and_trend_are_removed() {
        // A constant acceleration offset integrates to a linear velocity trend: degree 1
        // removes it completely, so the result equals that of the clean sine.
        let dt = 0.01;
        let clean = sine(1001, dt, 1.0, 0.5);
        let offset: Vec<f64> = clean.iter().map(|a| a + 0.03).collect();
        let k0 = integrate_motion(&clean, dt, Baseline::DEFAULT).unwrap();
        let k1 = integrate_motion(&offset, dt, Baseline::DEFAULT).unwrap();
        for (v0, v1) in k0.velocity_m_s.iter().zip(&k1.velocity_m_s) {
            assert!((v0 - v1).abs() < 1e-12);
        }
        for (d0, d1) in k0.displacement_m.iter().zip(&k1.displacement_m) {
            assert!((d0 - d1).abs() < 1e-11);
        }
        // Degree 0 removes only the mean velocity: the trend of the offset remains.
        let k2 = integrate_motion(&offset, dt, Baseline::VelocityPolynomial { order: 0 }).unwrap();
        let v = &k2.velocity_m_s;
        let mean = (v.iter().sum::<f64>() - 0.5 * (v[0] + v[1000])) / 1000.0;
        assert!(mean.abs() < 1e-14, "{mean}");
        // A degree-3 polynomial velocity is removed exactly by degree 3.
        let t = |i: usize| i as f64 * dt;
        let a_poly: Vec<f64> = (0..1001)
            .map(|i| 0.2 - 0.3 * t(i) + 0.1 * t(i) * t(i))
            .collect();
        let k3 = integrate_motion(&a_poly, dt, Baseline::VelocityPolynomial { order: 3 }).unwrap();
        assert!(k3.velocity_m_s.iter().all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn short_and_zero_records() {
        let k = integrate_motion(&[5.0], 0.01, Baseline::VelocityPolynomial { order: 3 }).unwrap();
        assert_eq!(k.velocity_m_s, vec![0.0]);
        assert_eq!(k.displacement_m, vec![0.0]);
        let k = integrate_motion(&[1.0, 3.0], 0.5, Baseline::None).unwrap();
        assert_eq!(k.velocity_m_s, vec![0.0, 1.0]);
        assert_eq!(k.displacement_m, vec![0.0, 0.25]);
        let z = [0.0; 100];
        assert_eq!(pgv_m_s(&z, 0.01, Baseline::DEFAULT).unwrap().value, 0.0);
        assert_eq!(pgd_m(&z, 0.01, Baseline::DEFAULT).unwrap().value, 0.0);
        assert_eq!(pga_m_s2(&z, 0.01).unwrap().index, 0);
    }

    /// PGA/PGV/PGD of El Centro (NS, Peknold/Chopra `elcentro.txt`) against eqsig 1.2.17
    /// (uncorrected cumulative trapezoid) and a numpy 2.5.5 `polyfit` of the velocity
    /// (degree 1 and 2), from `scripts/reference/measures/measures_ref.py`.
    #[test]
    fn elcentro_peaks_match_reference() {
        let Some(rec) = elcentro_ns() else { return };
        let dt = 0.02;
        let pga = pga_m_s2(&rec, dt).unwrap();
        assert_rel(pga.value, ELC_PGA_M_S2, 1e-12, "PGA");
        assert!((pga.time_s - ELC_PGA_TIME_S).abs() < 1e-9);
        for (baseline, pgv_ref, pgd_ref) in [
            (Baseline::None, ELC_PGV_NONE, ELC_PGD_NONE),
            (Baseline::DEFAULT, ELC_PGV_P1, ELC_PGD_P1),
            (
                Baseline::VelocityPolynomial { order: 2 },
                ELC_PGV_P2,
                ELC_PGD_P2,
            ),
        ] {
            let v = pgv_m_s(&rec, dt, baseline).unwrap();
            let d = pgd_m(&rec, dt, baseline).unwrap();
            assert_rel(v.value, pgv_ref, 1e-12, &format!("PGV {baseline:?}"));
            assert_rel(d.value, pgd_ref, 1e-12, &format!("PGD {baseline:?}"));
        }
    }
}
