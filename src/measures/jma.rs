//! JMA instrumental seismic intensity (計測震度), as defined by Japan Meteorological Agency
//! Notice No. 4 of 1996 (気象庁告示第4号, 1996-02-15) and JMA's "Calculation of
//! instrumental seismic intensity" page.
//!
//! ```text
//! 1. Fourier transform each of the 3 components (transform length = record length N,
//!    no mean removal, taper or zero padding).
//! 2. Multiply by the real, even filter  W(f) = W_p(f) · W_h(f) · W_l(f)
//!      period effect   W_p = (1/f)^½
//!      high cut        W_h = (1 + 0.694y² + 0.241y⁴ + 0.0557y⁶ + 0.009664y⁸
//!                             + 0.00134y¹⁰ + 0.000155y¹²)^−½,   y = f/10 Hz
//!      low cut         W_l = (1 − exp(−(f/0.5 Hz)³))^½
//!    with W(0) = 0 (the limit of W_p·W_l).
//! 3. Inverse transform; v(t) = |filtered vector| (3 components).
//! 4. a0 = the largest a with total time {v ≥ a} ≥ 0.3 s: the k-th largest sample of v,
//!    k = ⌈0.3 s / dt⌉ (30 at 100 Hz, 15 at 50 Hz).
//! 5. I = 2 log10(a0 [gal]) + 0.94.
//! 6. Reported value: round I half-up at the 3rd decimal (to hundredths), then truncate
//!    the 2nd decimal: 5.153 → 5.15 → 5.1; 4.495 → 4.50 → 4.5.
//! 7. Class from the reported value: <0.5 "0", <1.5 "1", <2.5 "2", <3.5 "3", <4.5 "4",
//!    <5.0 "5-", <5.5 "5+", <6.0 "6-", <6.5 "6+", else "7".
//! ```
//!
//! Steps 1–3 use one complex FFT for the first two components packed as x + iy (W is real
//! and even, so the filtered real and imaginary parts stay separate) and one for the
//! third. The rounding of step 6 works on the shortest decimal representation of I, the
//! same as pyshindo 0.3.2's `Decimal(str(I))`, so a value printed as 4.495 is a tie
//! however it is stored in binary. A record without motion has a0 = 0: I = −∞, reported
//! −∞, class "0" (serde_json writes −∞ as `null`).
//!
//! Other sampling rates than 100 Hz are accepted; the 0.3 s is then ⌈0.3/dt⌉ samples, as
//! pyshindo does (with a warning there). The FFT-based procedure of the Notice is
//! implemented; the patented real-time approximations (JP4229337B2 and others) are not.

use rustfft::{num_complex::Complex, FftPlanner};
use serde::{Deserialize, Serialize};

use super::{check_components, check_dt, MeasureError};

/// Cumulative exceedance duration that defines a0 (s).
const EXCEEDANCE_DURATION_S: f64 = 0.3;
/// m/s² → gal (cm/s²).
const GAL_PER_M_S2: f64 = 100.0;

/// JMA seismic intensity class (震度階級); serialised as its label, e.g. `"5-"`.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    utoipa::ToSchema,
)]
pub enum JmaClass {
    /// 震度0: I < 0.5.
    #[serde(rename = "0")]
    Zero,
    /// 震度1: 0.5 ≤ I < 1.5.
    #[serde(rename = "1")]
    One,
    /// 震度2: 1.5 ≤ I < 2.5.
    #[serde(rename = "2")]
    Two,
    /// 震度3: 2.5 ≤ I < 3.5.
    #[serde(rename = "3")]
    Three,
    /// 震度4: 3.5 ≤ I < 4.5.
    #[serde(rename = "4")]
    Four,
    /// 震度5弱 (5 lower): 4.5 ≤ I < 5.0.
    #[serde(rename = "5-")]
    FiveLower,
    /// 震度5強 (5 upper): 5.0 ≤ I < 5.5.
    #[serde(rename = "5+")]
    FiveUpper,
    /// 震度6弱 (6 lower): 5.5 ≤ I < 6.0.
    #[serde(rename = "6-")]
    SixLower,
    /// 震度6強 (6 upper): 6.0 ≤ I < 6.5.
    #[serde(rename = "6+")]
    SixUpper,
    /// 震度7: I ≥ 6.5.
    #[serde(rename = "7")]
    Seven,
}

impl JmaClass {
    /// The label: "0", "1", "2", "3", "4", "5-", "5+", "6-", "6+" or "7".
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Zero => "0",
            Self::One => "1",
            Self::Two => "2",
            Self::Three => "3",
            Self::Four => "4",
            Self::FiveLower => "5-",
            Self::FiveUpper => "5+",
            Self::SixLower => "6-",
            Self::SixUpper => "6+",
            Self::Seven => "7",
        }
    }
}

impl std::fmt::Display for JmaClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// JMA instrumental intensity of a 3-component record; see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct JmaIntensity {
    /// I = 2 log10(a0) + 0.94, unrounded; −∞ for a record without motion (null in JSON).
    #[schema(value_type = Option<f64>)]
    pub raw: f64,
    /// The officially reported value, one decimal (rounded, then truncated).
    pub reported: f64,
    /// The intensity class of `reported`.
    pub class: JmaClass,
    /// a0, the filtered vector acceleration exceeded for 0.3 s in total (gal).
    pub a0_gal: f64,
    /// k, the rank of a0 among the samples of v (⌈0.3 s / dt⌉).
    pub exceedance_samples: usize,
    /// Peak of the filtered vector acceleration v (gal).
    pub filtered_peak_gal: f64,
}

/// Amplitude response W(f) of the JMA intensity filter at `f_hz` ≥ 0 (W(0) = 0).
pub fn jma_filter_gain(f_hz: f64) -> f64 {
    if f_hz <= 0.0 {
        return 0.0;
    }
    let y2 = (f_hz / 10.0).powi(2);
    // Horner in y²: 1 + 0.694y² + 0.241y⁴ + 0.0557y⁶ + 0.009664y⁸ + 0.00134y¹⁰ + 0.000155y¹²
    let poly = ((((((0.000155 * y2 + 0.00134) * y2 + 0.009664) * y2 + 0.0557) * y2 + 0.241) * y2
        + 0.694)
        * y2)
        + 1.0;
    let high_cut = poly.sqrt().recip();
    // −expm1(−x) keeps the low cut accurate where (f/0.5)³ is tiny.
    let low_cut = (-(-(f_hz / 0.5).powi(3)).exp_m1()).sqrt();
    f_hz.sqrt().recip() * high_cut * low_cut
}

/// I = 2 log10(a0) + 0.94 for a0 in gal; −∞ for a0 = 0.
pub fn jma_intensity_from_a0_gal(a0_gal: f64) -> f64 {
    if a0_gal <= 0.0 {
        return f64::NEG_INFINITY;
    }
    2.0 * a0_gal.log10() + 0.94
}

/// The reported value of a raw intensity: half-up rounding to hundredths of the shortest
/// decimal representation of `raw`, then truncation to tenths (toward zero).
/// Non-finite values are returned unchanged.
pub fn jma_reported_intensity(raw: f64) -> f64 {
    // Far outside any physical intensity (|I| < 700 for every positive f64 a0) the
    // decimals are below f64 resolution anyway; binary truncation is as good there.
    let binary = |x: f64| x.signum() * (((x.abs() * 100.0).round() / 10.0).trunc() / 10.0);
    if !raw.is_finite() {
        return raw;
    }
    if raw.abs() >= 1e12 {
        return binary(raw);
    }
    let mut buf = StackStr::<64>::new();
    use std::fmt::Write;
    // `{}` prints the shortest decimal that reads back as `raw`, never in exponent form.
    // Below 1e12 it fits in 64 bytes unless |raw| < 1e-45 or so, which reports as 0.
    if write!(buf, "{}", raw.abs()).is_err() {
        return binary(raw);
    }
    let s = buf.as_str();
    let (int_part, frac_part) = s.split_once('.').unwrap_or((s, ""));
    let Ok(int) = int_part.parse::<u64>() else {
        return binary(raw);
    };
    let digit = |i: usize| u64::from(frac_part.as_bytes().get(i).map_or(0, |b| b - b'0'));
    let hundredths = int * 100 + digit(0) * 10 + digit(1) + u64::from(digit(2) >= 5);
    let tenths = hundredths / 10;
    raw.signum() * tenths as f64 / 10.0
}

/// The JMA class of a reported intensity (use [`jma_reported_intensity`] first: the class
/// boundaries apply to the reported value). NaN gives class "0".
pub fn jma_class(reported: f64) -> JmaClass {
    const BOUNDS: [(f64, JmaClass); 9] = [
        (6.5, JmaClass::Seven),
        (6.0, JmaClass::SixUpper),
        (5.5, JmaClass::SixLower),
        (5.0, JmaClass::FiveUpper),
        (4.5, JmaClass::FiveLower),
        (3.5, JmaClass::Four),
        (2.5, JmaClass::Three),
        (1.5, JmaClass::Two),
        (0.5, JmaClass::One),
    ];
    BOUNDS
        .iter()
        .find(|(lower, _)| reported >= *lower)
        .map_or(JmaClass::Zero, |(_, c)| *c)
}

/// JMA instrumental intensity of 3 acceleration components (m/s², any order, same length,
/// step `dt_s`); see the [module docs](self).
///
/// Errors if the record is shorter than ⌈0.3 s / dt⌉ samples.
pub fn jma_intensity(
    components_m_s2: [&[f64]; 3],
    dt_s: f64,
) -> Result<JmaIntensity, MeasureError> {
    check_dt(dt_s)?;
    check_components(
        &["component 0", "component 1", "component 2"],
        &components_m_s2,
    )?;
    let n = components_m_s2[0].len();
    // 0.3/0.01 is 29.999999999999996 in binary: allow for that before rounding up.
    let k = ((EXCEEDANCE_DURATION_S / dt_s) * (1.0 - 1e-12))
        .ceil()
        .max(1.0) as usize;
    if n < k {
        return Err(MeasureError::TooShort {
            series: "component 0".to_owned(),
            actual: n,
            measure: "JMA intensity (0.3 s of exceedance)".to_owned(),
            required: k,
        });
    }

    let [c0, c1, c2] = components_m_s2;
    let mut packed: Vec<Complex<f64>> = c0
        .iter()
        .zip(c1)
        .map(|(&x, &y)| Complex::new(x * GAL_PER_M_S2, y * GAL_PER_M_S2))
        .collect();
    let mut third: Vec<Complex<f64>> = c2
        .iter()
        .map(|&z| Complex::new(z * GAL_PER_M_S2, 0.0))
        .collect();
    let mut planner = FftPlanner::<f64>::new();
    let forward = planner.plan_fft_forward(n);
    let inverse = planner.plan_fft_inverse(n);
    forward.process(&mut packed);
    forward.process(&mut third);
    let df = 1.0 / (n as f64 * dt_s);
    for j in 0..n {
        // Bin j holds frequency j·df for j ≤ n/2 and −(n − j)·df above; W is even.
        let w = jma_filter_gain(j.min(n - j) as f64 * df) / n as f64;
        packed[j] *= w;
        third[j] *= w;
    }
    inverse.process(&mut packed);
    inverse.process(&mut third);

    let mut v: Vec<f64> = packed
        .iter()
        .zip(&third)
        .map(|(p, t)| (p.re * p.re + p.im * p.im + t.re * t.re).sqrt())
        .collect();
    let filtered_peak_gal = v.iter().fold(0.0_f64, |m, &x| m.max(x));
    let (_, a0, _) = v.select_nth_unstable_by(n - k, f64::total_cmp);
    let a0_gal = *a0;
    let raw = jma_intensity_from_a0_gal(a0_gal);
    let reported = jma_reported_intensity(raw);
    Ok(JmaIntensity {
        raw,
        reported,
        class: jma_class(reported),
        a0_gal,
        exceedance_samples: k,
        filtered_peak_gal,
    })
}

/// A fixed-size `fmt::Write` target, so rounding needs no heap allocation.
struct StackStr<const N: usize> {
    buf: [u8; N],
    len: usize,
}

impl<const N: usize> StackStr<N> {
    fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
        }
    }

    fn as_str(&self) -> &str {
        // Only whole `&str`s are ever copied in, so the bytes are valid UTF-8.
        std::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }
}

impl<const N: usize> std::fmt::Write for StackStr<N> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let end = self.len + s.len();
        if end > N {
            return Err(std::fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::*;
    use std::f64::consts::PI;

    /// The three factors of the Notice written out at f = 1 Hz (y = 0.1), independently
    /// of `jma_filter_gain`'s Horner form.
    fn gain_at_1_hz() -> f64 {
        let y: f64 = 0.1;
        let hc = 1.0
            + 0.694 * y.powi(2)
            + 0.241 * y.powi(4)
            + 0.0557 * y.powi(6)
            + 0.009664 * y.powi(8)
            + 0.00134 * y.powi(10)
            + 0.000155 * y.powi(12);
        1.0 * hc.powf(-0.5) * (1.0 - (-8.0_f64).exp()).sqrt()
    }

    #[test]
    fn filter_gain_values() {
        assert_eq!(jma_filter_gain(0.0), 0.0);
        assert_rel(jma_filter_gain(1.0), gain_at_1_hz(), 1e-14, "W(1 Hz)");
        // Low-frequency asymptote W ≈ f^-½ (f/0.5)^{3/2} = 0.5^{-3/2} f.
        assert_rel(
            jma_filter_gain(1e-3),
            1e-3 / 0.5_f64.powf(1.5),
            1e-6,
            "W(1 mHz)",
        );
        // 10 Hz: y = 1, the polynomial sums to 2.001859; the low cut is 1.
        assert_rel(
            jma_filter_gain(10.0),
            (1.0 / 10.0_f64).sqrt() / 2.001859_f64.sqrt(),
            1e-12,
            "W(10 Hz)",
        );
    }

    #[test]
    fn worked_example_127_85_gal() {
        // domain.md §3: a0 = 127.85 gal gives I = 5.153 → reported 5.1 (class 5+).
        let raw = jma_intensity_from_a0_gal(127.85);
        assert!((raw - 5.153).abs() < 5e-4, "{raw}");
        assert_eq!(jma_reported_intensity(raw), 5.1);
        assert_eq!(jma_class(jma_reported_intensity(raw)), JmaClass::FiveUpper);
    }

    #[test]
    fn reporting_rounds_then_truncates() {
        for (raw, reported) in [
            (5.153, 5.1),
            (5.149, 5.1),
            (5.145, 5.1),     // → 5.15 → 5.1
            (4.495, 4.5),     // tie at the 3rd decimal rounds up: 4.50 → 4.5
            (4.4949999, 4.4), // → 4.49 → 4.4
            (4.4951, 4.5),
            (6.0, 6.0),
            (0.0, 0.0),
            (-0.347, -0.3), // → −0.35 → −0.3 (both steps symmetric about 0)
            (12.996, 13.0),
        ] {
            assert_eq!(jma_reported_intensity(raw), reported, "raw {raw}");
        }
        assert_eq!(jma_reported_intensity(f64::NEG_INFINITY), f64::NEG_INFINITY);
        assert!(jma_reported_intensity(f64::NAN).is_nan());
        // Far outside the physical range: no panic, sensible values.
        assert_eq!(jma_reported_intensity(1e-70), 0.0);
        assert_rel(jma_reported_intensity(1e20), 1e20, 1e-15, "1e20");
        assert_eq!(jma_reported_intensity(123_456_789.987), 123_456_789.9);
    }

    #[test]
    fn class_boundaries() {
        let labels: Vec<&str> = [
            -1.0, 0.4, 0.5, 1.5, 2.5, 3.4, 3.5, 4.5, 4.9, 5.0, 5.5, 6.0, 6.4, 6.5, 7.2,
        ]
        .iter()
        .map(|&i| jma_class(i).as_str())
        .collect();
        assert_eq!(
            labels,
            ["0", "0", "1", "2", "3", "3", "4", "5-", "5-", "5+", "6-", "6+", "6+", "7", "7"]
        );
        assert_eq!(jma_class(f64::NEG_INFINITY), JmaClass::Zero);
        assert_eq!(JmaClass::SixLower.to_string(), "6-");
        assert_eq!(
            serde_json::to_string(&JmaClass::FiveUpper).unwrap(),
            "\"5+\""
        );
    }

    fn sine(n: usize, dt: f64, amp: f64, phase: f64) -> Vec<f64> {
        (0..n)
            .map(|i| amp * (2.0 * PI * i as f64 * dt + phase).sin())
            .collect()
    }

    #[test]
    fn sine_cases_are_analytic() {
        // 1 Hz over 10 s at 100 Hz is exactly FFT bin 10, so the filter only scales it by
        // W(1 Hz).
        let (n, dt, amp) = (1000, 0.01, 0.5); // 0.5 m/s² = 50 gal
        let g = gain_at_1_hz();
        let z = vec![0.0; n];
        // sin and cos on two axes: |v| = W·A at every sample, a0 = W·A.
        let s = sine(n, dt, amp, 0.0);
        let c = sine(n, dt, amp, PI / 2.0);
        let r = jma_intensity([&s, &c, &z], dt).unwrap();
        assert_rel(r.a0_gal, g * 50.0, 1e-12, "a0 (circular)");
        assert_rel(
            r.raw,
            2.0 * (g * 50.0).log10() + 0.94,
            1e-12,
            "I (circular)",
        );
        assert_eq!(r.exceedance_samples, 30);
        // One axis: v = W·A|sin 2πt|. Over 10 cycles the 20 largest samples are 1 (at
        // t = ¼, ¾) and the next 40 are cos(2π/100), so the 30th largest is the latter.
        let r1 = jma_intensity([&z, &s, &z], dt).unwrap();
        assert_rel(
            r1.a0_gal,
            g * 50.0 * (2.0 * PI / 100.0).cos(),
            1e-12,
            "a0 (one axis)",
        );
        assert_rel(r1.filtered_peak_gal, g * 50.0, 1e-12, "filtered peak");
        // The same in the third (unpacked) slot.
        let r3 = jma_intensity([&z, &z, &s], dt).unwrap();
        assert_rel(r3.a0_gal, r1.a0_gal, 1e-12, "third slot");
        // I = 2 log10(50 W) + 0.94 = 4.338…, reported 4.3, class 4.
        assert_eq!(r.reported, 4.3);
        assert_eq!(r.class, JmaClass::Four);
    }

    #[test]
    fn zero_record_and_errors() {
        let z = vec![0.0; 100];
        let r = jma_intensity([&z, &z, &z], 0.01).unwrap();
        assert_eq!(r.a0_gal, 0.0);
        assert_eq!(r.raw, f64::NEG_INFINITY);
        assert_eq!(r.reported, f64::NEG_INFINITY);
        assert_eq!(r.class, JmaClass::Zero);
        // 29 samples at 100 Hz is less than 0.3 s.
        let short = vec![1.0; 29];
        assert!(matches!(
            jma_intensity([&short, &short, &short], 0.01),
            Err(MeasureError::TooShort { required: 30, .. })
        ));
        assert!(jma_intensity([&short, &short, &short], 0.02).is_ok());
        assert!(matches!(
            jma_intensity([&z, &z[..99], &z], 0.01),
            Err(MeasureError::LengthMismatch { .. })
        ));
        let mut nan = z.clone();
        nan[3] = f64::NAN;
        assert!(matches!(
            jma_intensity([&z, &z, &nan], 0.01),
            Err(MeasureError::NonFinite { index: 3, .. })
        ));
        assert!(matches!(
            jma_intensity([&z, &z, &z], 0.0),
            Err(MeasureError::InvalidTimeStep { .. })
        ));
    }

    #[test]
    fn sample_count_for_other_rates() {
        // ⌈0.3 fs⌉: 15 at 50 Hz, 60 at 200 Hz, 6 at 20 Hz, 2 at 5 Hz... and 0.3/dt not
        // integral (dt = 0.007 s → 42.857) rounds up to 43.
        let x = vec![0.1; 400];
        for (dt, k) in [(0.02, 15), (0.005, 60), (0.05, 6), (0.007, 43), (0.2, 2)] {
            assert_eq!(
                jma_intensity([&x, &x, &x], dt).unwrap().exceedance_samples,
                k,
                "dt {dt}"
            );
        }
    }

    /// pyshindo 0.3.2 `calculate_measured_intensity` (unmodified, Python 3.12), inputs in
    /// g from the AT2 files; see `scripts/reference/measures/jma_ref.py`. El Centro: the three NGA-West2 files
    /// truncated to the shortest (5346 samples at 0.01 s). Kobe: KJMA 000/090/UP, 7500
    /// samples at 0.02 s (k = 15). Reached: a0 and I to 5e-15 relative.
    #[test]
    fn real_records_match_pyshindo() {
        let Some(dir) = shared_dir() else { return };
        for (files, a0_ref, raw_ref, reported_ref, class_ref) in [
            (
                [
                    "elcentro-1940/RSN6_IMPVALL.I_I-ELC180.AT2",
                    "elcentro-1940/RSN6_IMPVALL.I_I-ELC270.AT2",
                    "elcentro-1940/RSN6_IMPVALL.I_I-ELC-UP.AT2",
                ],
                ELC_JMA_A0_GAL,
                ELC_JMA_RAW,
                ELC_JMA_REPORTED,
                ELC_JMA_CLASS,
            ),
            (
                [
                    "kobe-1995/RSN1106_KOBE_KJM000.AT2",
                    "kobe-1995/RSN1106_KOBE_KJM090.AT2",
                    "kobe-1995/RSN1106_KOBE_KJM-UP.AT2",
                ],
                KOBE_JMA_A0_GAL,
                KOBE_JMA_RAW,
                KOBE_JMA_REPORTED,
                KOBE_JMA_CLASS,
            ),
        ] {
            let recs: Vec<(f64, Vec<f64>)> = files.iter().map(|f| read_at2(&dir.join(f))).collect();
            let dt = recs[0].0;
            let n = recs.iter().map(|r| r.1.len()).min().unwrap();
            let r = jma_intensity([&recs[0].1[..n], &recs[1].1[..n], &recs[2].1[..n]], dt).unwrap();
            assert_rel(r.a0_gal, a0_ref, 1e-12, files[0]);
            assert_rel(r.raw, raw_ref, 1e-12, files[0]);
            assert_eq!(r.reported, reported_ref, "{}", files[0]);
            assert_eq!(r.class.as_str(), class_ref, "{}", files[0]);
        }
    }
}
