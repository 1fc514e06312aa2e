//! Arias intensity, the Husid curve and two durations of strong shaking.
//!
//! ```text
//! I_a      = π/(2g) ∫₀^L a(t)² dt                       [m/s]   Arias (1970)
//! H(t)     = ∫₀^t a² dτ / ∫₀^L a² dτ  ∈ [0, 1]                  Husid (1969)
//! D5-95    = t(H = 0.95) − t(H = 0.05)                  [s]     Trifunac & Brady (1975)
//! D_brack  = t_last − t_first of |a| > a_threshold      [s]     Bolt (1969)
//! ```
//!
//! The integral is the trapezoid rule on the samples, g = 9.80665 m/s². The times at
//! which H reaches a level are interpolated linearly between samples (the trapezoid
//! cumulative sum is piecewise linear), so D5-95 does not jump by dt as the record is
//! resampled. The bracketed duration uses the sample times of the first and last
//! exceedance, without interpolation, like eqsig's `calc_brac_dur`.

use serde::{Deserialize, Serialize};

use super::{check_dt, check_series, MeasureError, STANDARD_GRAVITY_M_S2};

/// Default threshold of [`bracketed_duration`]: 0.05 g = 0.4903325 m/s².
pub const BRACKETED_THRESHOLD_DEFAULT_M_S2: f64 = 0.05 * STANDARD_GRAVITY_M_S2;

/// A time window of a record: its start, end and length.
///
/// `start_s`/`end_s` are `None` and `duration_s` is 0 when the window does not exist (a
/// record without energy, or that never exceeds the threshold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct DurationInterval {
    /// Start of the window from the first sample (s).
    pub start_s: Option<f64>,
    /// End of the window from the first sample (s).
    pub end_s: Option<f64>,
    /// `end_s − start_s`, or 0 if there is no window (s).
    pub duration_s: f64,
}

impl DurationInterval {
    const NONE: DurationInterval = DurationInterval {
        start_s: None,
        end_s: None,
        duration_s: 0.0,
    };

    fn between(start_s: f64, end_s: f64) -> Self {
        Self {
            start_s: Some(start_s),
            end_s: Some(end_s),
            duration_s: end_s - start_s,
        }
    }
}

/// ∫ a² dt by the trapezoid rule, as a running sum over the samples.
fn cumulative_energy(accel_m_s2: &[f64], dt_s: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(accel_m_s2.len());
    let mut acc = 0.0;
    out.push(0.0);
    for w in accel_m_s2.windows(2) {
        acc += 0.5 * dt_s * (w[0] * w[0] + w[1] * w[1]);
        out.push(acc);
    }
    out.truncate(accel_m_s2.len());
    out
}

/// Arias intensity I_a = π/(2g) ∫ a² dt (m/s).
pub fn arias_intensity_m_s(accel_m_s2: &[f64], dt_s: f64) -> Result<f64, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    let energy: f64 = accel_m_s2
        .windows(2)
        .map(|w| 0.5 * dt_s * (w[0] * w[0] + w[1] * w[1]))
        .sum();
    Ok(std::f64::consts::PI / (2.0 * STANDARD_GRAVITY_M_S2) * energy)
}

/// The Husid curve: cumulative Arias intensity normalised to 1 at the end of the record,
/// one value per sample.
///
/// A record without energy (all zeros) gives all zeros rather than 0/0.
pub fn husid_curve(accel_m_s2: &[f64], dt_s: f64) -> Result<Vec<f64>, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    let mut h = cumulative_energy(accel_m_s2, dt_s);
    let total = h[h.len() - 1];
    if total > 0.0 {
        for v in &mut h {
            *v /= total;
        }
    }
    Ok(h)
}

/// Time at which the cumulative curve `h` first reaches `level`, interpolated linearly
/// between samples; `level` ≤ the last value.
fn first_crossing_s(h: &[f64], level: f64, dt_s: f64) -> f64 {
    // h is non-decreasing, so the first index at or above the level is a partition point.
    let i = h.partition_point(|&v| v < level);
    if i == 0 {
        return 0.0;
    }
    let i = i.min(h.len() - 1);
    let (h0, h1) = (h[i - 1], h[i]);
    let frac = if h1 > h0 {
        (level - h0) / (h1 - h0)
    } else {
        0.0
    };
    (i as f64 - 1.0 + frac) * dt_s
}

/// Significant duration between the times the Husid curve reaches `fraction_start` and
/// `fraction_end` (0 ≤ start < end ≤ 1), interpolated between samples.
///
/// A record without energy has no such window: [`DurationInterval`] with `None` times and
/// duration 0.
pub fn significant_duration(
    accel_m_s2: &[f64],
    dt_s: f64,
    fraction_start: f64,
    fraction_end: f64,
) -> Result<DurationInterval, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    if !(0.0..1.0).contains(&fraction_start) {
        return Err(MeasureError::InvalidParameter {
            name: "fraction_start".to_owned(),
            value: fraction_start,
            expected: "a fraction of the Arias intensity in [0, 1)".to_owned(),
        });
    }
    if !(fraction_end > fraction_start && fraction_end <= 1.0) {
        return Err(MeasureError::InvalidParameter {
            name: "fraction_end".to_owned(),
            value: fraction_end,
            expected: format!("a fraction in ({fraction_start}, 1]"),
        });
    }
    let h = cumulative_energy(accel_m_s2, dt_s);
    let total = h[h.len() - 1];
    if total <= 0.0 {
        return Ok(DurationInterval::NONE);
    }
    let t0 = first_crossing_s(&h, fraction_start * total, dt_s);
    let t1 = first_crossing_s(&h, fraction_end * total, dt_s);
    Ok(DurationInterval::between(t0, t1))
}

/// D5-95: [`significant_duration`] between 5 % and 95 % of the Arias intensity.
pub fn d5_95(accel_m_s2: &[f64], dt_s: f64) -> Result<DurationInterval, MeasureError> {
    significant_duration(accel_m_s2, dt_s, 0.05, 0.95)
}

/// Bracketed duration: from the first to the last sample with |a| > `threshold_m_s2`
/// (sample times, no interpolation). Default threshold:
/// [`BRACKETED_THRESHOLD_DEFAULT_M_S2`] (0.05 g).
///
/// No exceedance gives `None` times and duration 0; a single one gives duration 0.
pub fn bracketed_duration(
    accel_m_s2: &[f64],
    dt_s: f64,
    threshold_m_s2: f64,
) -> Result<DurationInterval, MeasureError> {
    check_dt(dt_s)?;
    check_series("accel_m_s2", accel_m_s2)?;
    if !(threshold_m_s2.is_finite() && threshold_m_s2 >= 0.0) {
        return Err(MeasureError::InvalidParameter {
            name: "threshold_m_s2".to_owned(),
            value: threshold_m_s2,
            expected: "a finite acceleration ≥ 0 m/s²".to_owned(),
        });
    }
    let first = accel_m_s2.iter().position(|a| a.abs() > threshold_m_s2);
    let last = accel_m_s2.iter().rposition(|a| a.abs() > threshold_m_s2);
    Ok(match (first, last) {
        (Some(i), Some(j)) => DurationInterval::between(i as f64 * dt_s, j as f64 * dt_s),
        _ => DurationInterval::NONE,
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn sine_arias_is_analytic() {
        // I_a = π A² L / (4g) for a sine of whole cycles over L; the trapezoid sum of
        // sin² over whole cycles is exact, so only rounding is left.
        let (amp, dt) = (1.5, 0.01);
        let a = sine(2001, dt, amp, 1.0);
        let expected = PI * amp * amp * 20.0 / (4.0 * STANDARD_GRAVITY_M_S2);
        assert_rel(arias_intensity_m_s(&a, dt).unwrap(), expected, 1e-12, "I_a");
        // Husid: H(t) = (t − sin(4πt)/(4π))/L, so at whole half periods H = t/L exactly:
        // 5 % at 1 s and 95 % at 19 s.
        let d = d5_95(&a, dt).unwrap();
        assert!((d.start_s.unwrap() - 1.0).abs() < 1e-9, "{d:?}");
        assert!((d.end_s.unwrap() - 19.0).abs() < 1e-9, "{d:?}");
        assert!((d.duration_s - 18.0).abs() < 1e-9);
        let h = husid_curve(&a, dt).unwrap();
        assert_eq!(h[0], 0.0);
        assert!((h[2000] - 1.0).abs() < 1e-15);
        assert!((h[1000] - 0.5).abs() < 1e-12);
        assert!(h.windows(2).all(|w| w[1] >= w[0]));
    }

    #[test]
    fn crossing_times_are_interpolated() {
        // Constant |a|: the Husid curve is a straight line and 5 %/95 % of L = 1 s fall
        // between samples 0.03 s apart (L = 34 · 0.03 = 1.02 s).
        let a = vec![0.7; 35];
        let dt = 0.03;
        let len = 34.0 * dt;
        let d = d5_95(&a, dt).unwrap();
        assert!((d.start_s.unwrap() - 0.05 * len).abs() < 1e-12, "{d:?}");
        assert!((d.end_s.unwrap() - 0.95 * len).abs() < 1e-12, "{d:?}");
        let full = significant_duration(&a, dt, 0.0, 1.0).unwrap();
        assert!((full.duration_s - len).abs() < 1e-12);
    }

    #[test]
    fn bracketed_duration_uses_first_and_last_exceedance() {
        // |sin 2πt| > 0.5 for t in (1/12, 5/12) of each half cycle: at dt = 0.01 the first
        // sample above is 0.09 s, the last (of 5 cycles) 4.91 s.
        let a = sine(501, 0.01, 1.0, 1.0);
        let d = bracketed_duration(&a, 0.01, 0.5).unwrap();
        assert!((d.start_s.unwrap() - 0.09).abs() < 1e-12, "{d:?}");
        assert!((d.end_s.unwrap() - 4.91).abs() < 1e-12, "{d:?}");
        // Default threshold 0.05 g, nothing reaches it at amplitude 0.4 m/s².
        let small: Vec<f64> = a.iter().map(|x| 0.4 * x).collect();
        let none = bracketed_duration(&small, 0.01, BRACKETED_THRESHOLD_DEFAULT_M_S2).unwrap();
        assert_eq!(none.start_s, None);
        assert_eq!(none.duration_s, 0.0);
        assert!((BRACKETED_THRESHOLD_DEFAULT_M_S2 - 0.4903325).abs() < 1e-12);
    }

    #[test]
    fn edge_cases() {
        let z = [0.0; 50];
        assert_eq!(arias_intensity_m_s(&z, 0.01).unwrap(), 0.0);
        assert!(husid_curve(&z, 0.01).unwrap().iter().all(|&h| h == 0.0));
        assert_eq!(d5_95(&z, 0.01).unwrap(), DurationInterval::NONE);
        assert_eq!(arias_intensity_m_s(&[3.0], 0.01).unwrap(), 0.0);
        assert_eq!(d5_95(&[3.0], 0.01).unwrap(), DurationInterval::NONE);
        assert!(matches!(
            arias_intensity_m_s(&[], 0.01),
            Err(MeasureError::Empty { .. })
        ));
        assert!(matches!(
            d5_95(&[0.0, f64::NAN], 0.01),
            Err(MeasureError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            husid_curve(&[1.0], -1.0),
            Err(MeasureError::InvalidTimeStep { .. })
        ));
        for (lo, hi) in [(0.5, 0.5), (-0.1, 0.9), (0.1, 1.1), (f64::NAN, 0.9)] {
            assert!(significant_duration(&[1.0, 1.0], 0.01, lo, hi).is_err());
        }
        assert!(bracketed_duration(&[1.0], 0.01, -1.0).is_err());
        assert!(bracketed_duration(&[1.0], 0.01, f64::NAN).is_err());
    }

    /// El Centro NS (`elcentro.txt`) against eqsig 1.2.17 (`scripts/reference/measures/measures_ref.py`):
    /// eqsig's Arias uses g = 9.81 (rescaled here); its D5-95 takes the sample times
    /// strictly inside (5 %, 95 %), so it differs from the interpolated value by < 2 dt;
    /// the bracketed duration is the same definition.
    #[test]
    fn elcentro_matches_eqsig() {
        let Some(rec) = elcentro_ns() else { return };
        let dt = 0.02;
        let ia = arias_intensity_m_s(&rec, dt).unwrap();
        assert_rel(
            ia,
            ELC_ARIAS_EQSIG_G981 * 9.81 / STANDARD_GRAVITY_M_S2,
            1e-12,
            "I_a",
        );
        let d = d5_95(&rec, dt).unwrap();
        assert!((d.duration_s - ELC_D5_95_EQSIG).abs() < 2.0 * dt, "{d:?}");
        assert!((d.duration_s - ELC_D5_95_INTERP).abs() < 1e-9, "{d:?}");
        let b = bracketed_duration(&rec, dt, BRACKETED_THRESHOLD_DEFAULT_M_S2).unwrap();
        assert!((b.duration_s - ELC_BRACKETED_EQSIG).abs() < 1e-9, "{b:?}");
    }
}
