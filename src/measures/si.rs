//! Spectrum intensity SI (Housner), the form used by Japanese SI seismometers (gas supply,
//! expressways, JH): the mean 20 %-damped velocity response over 0.1–2.5 s.
//!
//! ```text
//! SI = 1/2.4 ∫_{0.1 s}^{2.5 s} Sv(T, h = 0.2) dT        [cm/s]
//! ```
//!
//! Housner, G. W. (1952), "Spectrum intensities of strong-motion earthquakes", Proc.
//! Symp. Earthquake and Blast Effects on Structures, EERI, defined SI as the integral of
//! the velocity spectrum over 0.1–2.5 s, with the damping as a parameter. Japanese
//! practice fixes h = 0.2 and divides by the 2.4 s width so that SI is a mean velocity
//! (Katayama, T., Sato, N. & Saito, K. (1988), "SI-sensor for the identification of
//! destructive earthquake ground motion", Proc. 9th WCEE, vol. VII, 667–672; pyshindo
//! 0.3.2's `spectrum_intensity` cites the same formula from the Tottori road-bridge manual,
//! eq. 3-11).
//!
//! Two spectra are integrated in one pass and both returned by [`SpectrumIntensity`]:
//! - `si_cm_s`, with Sv = max |u̇|, the peak *relative* velocity: the Japanese SI value,
//!   as pyshindo computes it;
//! - `si_pseudo_cm_s`, with Sv = PSV = ω·max |u|, the pseudo-velocity.
//!
//! They are not interchangeable: at 20 % damping the relative velocity exceeds PSV at the
//! short periods of the band, by 9 % in SI for El Centro 180 (34.4 vs 31.5 cm/s) and 28 %
//! for Kobe KJMA 000 (114 vs 89 cm/s).
//!
//! The oscillator is the exact Nigam–Jennings recursion of [`spectra`](super::spectra),
//! from rest, with the peaks taken at the samples, as pyshindo does (not the sub-step
//! search of `response_spectrum`: at 100 Hz the band starts at 10 samples per period and
//! sub-steps would raise SI by well under 1 %, but would depart from the reference). The
//! integral is the trapezoid rule on [`SI_PERIOD_COUNT`] = 121 periods evenly spaced
//! (0.02 s) over 0.1–2.5 s, pyshindo's grid, which agrees with a 769-point grid to 2e-5.
//!
//! Which function is which:
//! - [`spectrum_intensity_cm_s`]: SI of one component.
//! - [`spectrum_intensity_vector_cm_s`]: two horizontal components as a vector, per period
//!   the peak over time of |(u̇₁, u̇₂)| (and ω|(u₁, u₂)|). As the oscillator is linear,
//!   that is the largest single-direction response over all horizontal orientations θ,
//!   which is the "maximum over horizontal directions" that expressway SI seismometers
//!   report. It bounds the SI of every rotated single component from above (the best θ
//!   may differ between periods) and does not change when the pair is rotated.

use serde::{Deserialize, Serialize};

use super::spectra::{run_sdof, NigamJennings};
use super::{check_components, check_dt, check_series, MeasureError};

/// Damping ratio of SI: 20 % of critical.
pub const SI_DAMPING: f64 = 0.2;
/// Lower end of the SI period band (s).
pub const SI_PERIOD_MIN_S: f64 = 0.1;
/// Upper end of the SI period band (s).
pub const SI_PERIOD_MAX_S: f64 = 2.5;
/// Number of periods of the integration grid (0.02 s apart).
pub const SI_PERIOD_COUNT: usize = 121;

const CM_PER_M: f64 = 100.0;

/// Spectrum intensity of a component or a pair of horizontal components (cm/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct SpectrumIntensity {
    /// SI from the peak relative velocity, the Japanese SI value (cm/s = kine).
    pub si_cm_s: f64,
    /// SI from the pseudo-velocity ω·SD, Housner's form (cm/s).
    pub si_pseudo_cm_s: f64,
}

impl SpectrumIntensity {
    /// `si_cm_s` in m/s.
    pub fn si_m_s(&self) -> f64 {
        self.si_cm_s / CM_PER_M
    }
}

fn si_period(i: usize) -> f64 {
    let step = (SI_PERIOD_MAX_S - SI_PERIOD_MIN_S) / (SI_PERIOD_COUNT - 1) as f64;
    SI_PERIOD_MIN_S + step * i as f64
}

/// Trapezoid ∫ over the SI grid of per-period (Sv, PSV) in m/s, divided by 2.4 s, in cm/s.
fn integrate(mut sv_psv_at: impl FnMut(f64) -> (f64, f64)) -> SpectrumIntensity {
    let step = (SI_PERIOD_MAX_S - SI_PERIOD_MIN_S) / (SI_PERIOD_COUNT - 1) as f64;
    let (mut rel, mut pseudo) = (0.0, 0.0);
    for i in 0..SI_PERIOD_COUNT {
        let w = if i == 0 || i == SI_PERIOD_COUNT - 1 {
            0.5
        } else {
            1.0
        };
        let (sv, psv) = sv_psv_at(si_period(i));
        rel += w * sv;
        pseudo += w * psv;
    }
    let scale = step / (SI_PERIOD_MAX_S - SI_PERIOD_MIN_S) * CM_PER_M;
    SpectrumIntensity {
        si_cm_s: rel * scale,
        si_pseudo_cm_s: pseudo * scale,
    }
}

/// SI of one acceleration component (m/s², step `dt_s`); see the [module docs](self).
pub fn spectrum_intensity_cm_s(
    accel_m_s2: &[f64],
    dt_s: f64,
) -> Result<SpectrumIntensity, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    Ok(integrate(|t| {
        let nj = NigamJennings::new(t, SI_DAMPING, dt_s);
        let (mut su, mut sv) = (0.0_f64, 0.0_f64);
        run_sdof(&nj, accel_m_s2, |u, v| {
            su = su.max(u.abs());
            sv = sv.max(v.abs());
        });
        (sv, nj.omega * su)
    }))
}

/// SI of two horizontal components as a vector, the maximum over horizontal orientations
/// (m/s², same length, step `dt_s`); see the [module docs](self).
pub fn spectrum_intensity_vector_cm_s(
    horizontal_1_m_s2: &[f64],
    horizontal_2_m_s2: &[f64],
    dt_s: f64,
) -> Result<SpectrumIntensity, MeasureError> {
    check_dt(dt_s)?;
    check_components(
        &["horizontal_1_m_s2", "horizontal_2_m_s2"],
        &[horizontal_1_m_s2, horizontal_2_m_s2],
    )?;
    let (a, b) = (horizontal_1_m_s2, horizontal_2_m_s2);
    Ok(integrate(|t| {
        let nj = NigamJennings::new(t, SI_DAMPING, dt_s);
        let (mut u1, mut v1, mut u2, mut v2) = (0.0, 0.0, 0.0, 0.0);
        // Squared norms: one square root per period instead of per sample.
        let (mut su2, mut sv2) = (0.0_f64, 0.0_f64);
        for i in 1..a.len() {
            (u1, v1) = nj.step(u1, v1, a[i - 1], a[i]);
            (u2, v2) = nj.step(u2, v2, b[i - 1], b[i]);
            su2 = su2.max(u1 * u1 + u2 * u2);
            sv2 = sv2.max(v1 * v1 + v2 * v2);
        }
        (sv2.sqrt(), nj.omega * su2.sqrt())
    }))
}

#[cfg(test)]
mod tests {
    use super::super::spectra::{response_spectrum, sdof_response};
    use super::super::test_support::*;
    use super::*;

    #[test]
    fn grid_is_pyshindos() {
        assert!((si_period(0) - 0.1).abs() < 1e-15);
        assert!((si_period(120) - 2.5).abs() < 1e-15);
        assert!((si_period(1) - 0.12).abs() < 1e-15);
    }

    #[test]
    fn si_is_mean_of_the_sampled_spectrum() {
        // Same integral from the public time histories: peaks at the samples on the SI
        // grid, trapezoid, / 2.4 s.
        let dt = 0.01;
        let a = synthetic_record(3000, dt, 1);
        let (mut sv, mut psv) = (Vec::new(), Vec::new());
        for i in 0..SI_PERIOD_COUNT {
            let t = si_period(i);
            let r = sdof_response(&a, dt, t, SI_DAMPING).unwrap();
            let peak = |x: &[f64]| x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            sv.push(peak(&r.velocity_m_s));
            psv.push(2.0 * std::f64::consts::PI / t * peak(&r.displacement_m));
        }
        let trap = |y: &[f64]| {
            y.windows(2)
                .map(|w| 0.5 * (w[0] + w[1]) * 0.02)
                .sum::<f64>()
                / 2.4
                * 100.0
        };
        let si = spectrum_intensity_cm_s(&a, dt).unwrap();
        assert_rel(si.si_cm_s, trap(&sv), 1e-12, "SI");
        assert_rel(si.si_pseudo_cm_s, trap(&psv), 1e-12, "SI pseudo");
        assert_rel(si.si_m_s(), si.si_cm_s / 100.0, 1e-15, "m/s");
        // Searching sub-steps as response_spectrum does would raise SI only slightly:
        // the band starts at 10 samples per period.
        let periods: Vec<f64> = (0..SI_PERIOD_COUNT).map(si_period).collect();
        let fine = response_spectrum(&a, dt, &periods, SI_DAMPING).unwrap();
        let ratio = trap(&fine.sv_rel_m_s) / si.si_cm_s;
        assert!((1.0..1.01).contains(&ratio), "{ratio}");
    }

    #[test]
    fn harmonic_input_gives_steady_state_si() {
        // a_g = A sin Ωt, switched on slowly (sin² ramp over 20 s) so that every
        // oscillator settles on its steady state without overshoot. Then
        //   Sv(T)  = A Ω / √((ω² − Ω²)² + (2hωΩ)²)
        //   PSV(T) = A ω / √((ω² − Ω²)² + (2hωΩ)²)
        // and SI is their trapezoid mean over the same grid.
        let (dt, amp) = (0.01, 1.0);
        let big_w = 2.0 * std::f64::consts::PI / 0.8; // forcing period 0.8 s, in the band
        let a: Vec<f64> = (0..9001)
            .map(|i| {
                let t = i as f64 * dt;
                let ramp = if t < 20.0 {
                    (std::f64::consts::FRAC_PI_2 * t / 20.0).sin().powi(2)
                } else {
                    1.0
                };
                amp * ramp * (big_w * t).sin()
            })
            .collect();
        let expected = integrate(|t| {
            let w = 2.0 * std::f64::consts::PI / t;
            let den =
                ((w * w - big_w * big_w).powi(2) + (2.0 * SI_DAMPING * w * big_w).powi(2)).sqrt();
            (amp * big_w / den, amp * w / den)
        });
        let si = spectrum_intensity_cm_s(&a, dt).unwrap();
        // Reached 2.6e-4 (relative) and 5e-5 (pseudo): the sampled peaks and what is
        // left of the ramp's transient.
        assert_rel(si.si_cm_s, expected.si_cm_s, 5e-4, "SI steady state");
        assert_rel(
            si.si_pseudo_cm_s,
            expected.si_pseudo_cm_s,
            5e-4,
            "pseudo SI steady state",
        );
    }

    #[test]
    fn vector_si_bounds_every_orientation() {
        let dt = 0.01;
        let x = synthetic_record(2500, dt, 0);
        let y = synthetic_record(2500, dt, 1);
        let vec = spectrum_intensity_vector_cm_s(&x, &y, dt).unwrap();
        let sx = spectrum_intensity_cm_s(&x, dt).unwrap();
        let sy = spectrum_intensity_cm_s(&y, dt).unwrap();
        assert!(vec.si_cm_s >= sx.si_cm_s.max(sy.si_cm_s));
        let mut best = 0.0_f64;
        for k in 0..36 {
            let th = k as f64 * std::f64::consts::PI / 36.0;
            let (c, s) = (th.cos(), th.sin());
            let r: Vec<f64> = x.iter().zip(&y).map(|(a, b)| c * a + s * b).collect();
            let si = spectrum_intensity_cm_s(&r, dt).unwrap();
            assert!(si.si_cm_s <= vec.si_cm_s * (1.0 + 1e-12));
            best = best.max(si.si_cm_s);
        }
        // The best single orientation comes within a few percent of the vector value.
        assert!(best > 0.9 * vec.si_cm_s, "{best} vs {vec:?}");

        // Rotating both components leaves the vector SI unchanged.
        let th: f64 = 0.6;
        let rx: Vec<f64> = x
            .iter()
            .zip(&y)
            .map(|(a, b)| th.cos() * a - th.sin() * b)
            .collect();
        let ry: Vec<f64> = x
            .iter()
            .zip(&y)
            .map(|(a, b)| th.sin() * a + th.cos() * b)
            .collect();
        let rot = spectrum_intensity_vector_cm_s(&rx, &ry, dt).unwrap();
        assert_rel(rot.si_cm_s, vec.si_cm_s, 1e-12, "rotation invariance");
        assert_rel(
            rot.si_pseudo_cm_s,
            vec.si_pseudo_cm_s,
            1e-12,
            "rotation invariance",
        );

        // Motion along one axis only: vector SI = that component's SI.
        let z = vec![0.0; 2500];
        let one = spectrum_intensity_vector_cm_s(&z, &x, dt).unwrap();
        assert_rel(one.si_cm_s, sx.si_cm_s, 1e-12, "one axis");
    }

    #[test]
    fn edge_cases() {
        let z = [0.0; 10];
        assert_eq!(spectrum_intensity_cm_s(&z, 0.01).unwrap().si_cm_s, 0.0);
        assert_eq!(
            spectrum_intensity_vector_cm_s(&z, &z, 0.01)
                .unwrap()
                .si_cm_s,
            0.0
        );
        assert!(matches!(
            spectrum_intensity_cm_s(&[], 0.01),
            Err(MeasureError::Empty { .. })
        ));
        assert!(matches!(
            spectrum_intensity_vector_cm_s(&z, &z[..5], 0.01),
            Err(MeasureError::LengthMismatch { .. })
        ));
        assert!(matches!(
            spectrum_intensity_vector_cm_s(&z, &[f64::NAN; 10], 0.01),
            Err(MeasureError::NonFinite { index: 0, .. })
        ));
        assert!(matches!(
            spectrum_intensity_cm_s(&z, f64::NAN),
            Err(MeasureError::InvalidTimeStep { .. })
        ));
    }

    /// pyshindo 0.3.2 `calculate_spectrum_intensity` (per component) and its relative
    /// velocity series combined as a vector (`scripts/reference/measures/jma_ref.py`), on El Centro NGA-West2
    /// 180/270 (first 5346 samples) and Kobe KJMA 000/090. pyshindo starts the
    /// oscillator with u̇ = −a(0)·dt instead of at rest; the references are computed
    /// on the records with one zero sample prepended, where both starts coincide, and
    /// the test prepends it too. Reached: 1.3e-14 relative (without the zero sample
    /// the difference would be ~1e-6, see `scripts/reference/measures/jma_ref.out`).
    #[test]
    fn real_records_match_pyshindo() {
        let Some(dir) = shared_dir() else { return };
        for (files, refs) in [
            (
                [
                    "elcentro-1940/RSN6_IMPVALL.I_I-ELC180.AT2",
                    "elcentro-1940/RSN6_IMPVALL.I_I-ELC270.AT2",
                ],
                ELC_SI_CM_S,
            ),
            (
                [
                    "kobe-1995/RSN1106_KOBE_KJM000.AT2",
                    "kobe-1995/RSN1106_KOBE_KJM090.AT2",
                ],
                KOBE_SI_CM_S,
            ),
        ] {
            let recs: Vec<(f64, Vec<f64>)> = files.iter().map(|f| read_at2(&dir.join(f))).collect();
            let dt = recs[0].0;
            let n = recs[0].1.len().min(recs[1].1.len());
            let padded = |x: &[f64]| {
                std::iter::once(0.0)
                    .chain(x[..n].iter().copied())
                    .collect::<Vec<f64>>()
            };
            let (h1, h2) = (padded(&recs[0].1), padded(&recs[1].1));
            let s1 = spectrum_intensity_cm_s(&h1, dt).unwrap();
            let s2 = spectrum_intensity_cm_s(&h2, dt).unwrap();
            let sv = spectrum_intensity_vector_cm_s(&h1, &h2, dt).unwrap();
            assert_rel(s1.si_cm_s, refs[0], 1e-12, files[0]);
            assert_rel(s2.si_cm_s, refs[1], 1e-12, files[1]);
            assert_rel(sv.si_cm_s, refs[2], 1e-12, "vector");
        }
    }
}
