//! Ground-motion intensity measures of an acceleration record.
//!
//! Everything here is SI unless a name says otherwise: accelerations in m/s², velocities
//! in m/s, displacements in m, times and periods in s. The two exceptions carry their unit
//! in the name: JMA intensity works internally in gal (cm/s²) because its constant 0.94 is
//! defined for gal, and spectrum intensity is reported in cm/s (kine), as Japanese
//! practice does.
//!
//! | measure | function | module |
//! |---|---|---|
//! | PGA, vector PGA, PGV, PGD | [`pga_m_s2`], [`vector_pga_m_s2`], [`pgv_m_s`], [`pgd_m`], [`integrate_motion`] | [`peaks`] |
//! | Arias intensity, Husid curve, D5-95, bracketed duration | [`arias_intensity_m_s`], [`husid_curve`], [`significant_duration`], [`bracketed_duration`] | [`arias`] |
//! | elastic response spectra (Nigam & Jennings) | [`response_spectrum`], [`sdof_response`], [`log_spaced_periods_s`] | [`spectra`] |
//! | JMA instrumental seismic intensity | [`jma_intensity`] | [`jma`] |
//! | spectrum intensity SI | [`spectrum_intensity_cm_s`], [`spectrum_intensity_vector_cm_s`] | [`si`] |
//! | all of the above for one record | [`record_measures`] | this module |
//!
//! All functions are pure: they validate their inputs ([`MeasureError`]), allocate only
//! their outputs (and, for JMA, the FFT buffers) and never read files.

pub mod arias;
pub mod jma;
pub mod peaks;
pub mod si;
pub mod spectra;

#[cfg(test)]
mod test_support;

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use arias::{
    arias_intensity_m_s, bracketed_duration, d5_95, husid_curve, significant_duration,
    DurationInterval, BRACKETED_THRESHOLD_DEFAULT_M_S2,
};
pub use jma::{
    jma_class, jma_filter_gain, jma_intensity, jma_intensity_from_a0_gal, jma_reported_intensity,
    JmaClass, JmaIntensity,
};
pub use peaks::{
    integrate_motion, pga_m_s2, pgd_m, pgv_m_s, vector_pga_m_s2, Baseline, Kinematics, Peak,
};
pub use si::{
    spectrum_intensity_cm_s, spectrum_intensity_vector_cm_s, SpectrumIntensity, SI_DAMPING,
    SI_PERIOD_COUNT, SI_PERIOD_MAX_S, SI_PERIOD_MIN_S,
};
pub use spectra::{
    log_spaced_periods_s, response_spectrum, sdof_response, ResponseSpectrum, SdofResponse,
    SPECTRUM_DAMPING_DEFAULT,
};

/// Standard gravity g (m/s²), the value used by every g ↔ m/s² conversion here.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// Everything that can be wrong with the inputs of a measure.
///
/// `series` fields name the offending input the way the caller named it (a component
/// name from [`record_measures`], or the parameter name such as `accel_m_s2`), so a
/// service can pass the text on unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeasureError {
    /// A time series has no samples.
    #[error("{series} is empty: at least one sample is needed")]
    Empty {
        /// Which series.
        series: String,
    },
    /// A time series has a NaN or infinite sample.
    #[error("{series}: sample {index} is {value}, expected a finite number")]
    NonFinite {
        /// Which series.
        series: String,
        /// Zero-based index of the sample.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The time step is not a finite positive number.
    #[error("dt_s = {dt_s} is invalid: expected a finite time step > 0 s")]
    InvalidTimeStep {
        /// The value that was given.
        dt_s: f64,
    },
    /// An oscillator period is not a finite positive number.
    #[error("periods_s[{index}] = {value} is invalid: expected a finite period > 0 s")]
    InvalidPeriod {
        /// Zero-based index in the period grid.
        index: usize,
        /// The value that was given.
        value: f64,
    },
    /// A damping ratio outside [0, 1).
    #[error("damping = {value} is invalid: expected a ratio of critical damping in [0, 1)")]
    InvalidDamping {
        /// The value that was given.
        value: f64,
    },
    /// Components that must be sampled together differ in length.
    #[error("{series} has {actual} samples but {reference} has {expected}: components of one record must have the same length")]
    LengthMismatch {
        /// The component whose length differs.
        series: String,
        /// Its number of samples.
        actual: usize,
        /// The component it was compared with.
        reference: String,
        /// That component's number of samples.
        expected: usize,
    },
    /// The wrong number of components for a measure.
    #[error("{measure} got {actual} components, expected {expected}")]
    ComponentCount {
        /// The measure, e.g. `vector PGA`.
        measure: String,
        /// Number of components given.
        actual: usize,
        /// What is admissible, e.g. `2 or 3`.
        expected: String,
    },
    /// A record too short for a measure.
    #[error("{series} has {actual} samples; {measure} needs at least {required}")]
    TooShort {
        /// Which series.
        series: String,
        /// Number of samples given.
        actual: usize,
        /// The measure that needs more.
        measure: String,
        /// The minimum number of samples.
        required: usize,
    },
    /// Any other scalar parameter outside its admissible range.
    #[error("{name} = {value} is invalid: {expected}")]
    InvalidParameter {
        /// Parameter name, e.g. `fraction_start`.
        name: String,
        /// The value that was given.
        value: f64,
        /// What an admissible value looks like.
        expected: String,
    },
}

pub(crate) fn check_dt(dt_s: f64) -> Result<(), MeasureError> {
    if dt_s.is_finite() && dt_s > 0.0 {
        Ok(())
    } else {
        Err(MeasureError::InvalidTimeStep { dt_s })
    }
}

/// Rejects empty series and non-finite samples, naming the first bad one.
pub(crate) fn check_series(series: &str, x: &[f64]) -> Result<(), MeasureError> {
    if x.is_empty() {
        return Err(MeasureError::Empty {
            series: series.to_owned(),
        });
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(MeasureError::NonFinite {
            series: series.to_owned(),
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}

pub(crate) fn check_damping(damping: f64) -> Result<(), MeasureError> {
    // NaN fails both comparisons, so it is rejected too.
    if (0.0..1.0).contains(&damping) {
        Ok(())
    } else {
        Err(MeasureError::InvalidDamping { value: damping })
    }
}

pub(crate) fn check_periods(periods_s: &[f64]) -> Result<(), MeasureError> {
    match periods_s.iter().position(|t| !(t.is_finite() && *t > 0.0)) {
        Some(index) => Err(MeasureError::InvalidPeriod {
            index,
            value: periods_s[index],
        }),
        None => Ok(()),
    }
}

/// Checks several components of one record: each valid, all of the first one's length.
pub(crate) fn check_components(names: &[&str], comps: &[&[f64]]) -> Result<(), MeasureError> {
    for (name, x) in names.iter().zip(comps) {
        check_series(name, x)?;
    }
    if let (Some(first), Some(first_name)) = (comps.first(), names.first()) {
        for (name, x) in names.iter().zip(comps).skip(1) {
            if x.len() != first.len() {
                return Err(MeasureError::LengthMismatch {
                    series: (*name).to_owned(),
                    actual: x.len(),
                    reference: (*first_name).to_owned(),
                    expected: first.len(),
                });
            }
        }
    }
    Ok(())
}

/// One acceleration component handed to [`record_measures`].
#[derive(Debug, Clone, Copy)]
pub struct ComponentInput<'a> {
    /// Name used in the output and in error messages, e.g. `NS`, `EW`, `UD`.
    pub name: &'a str,
    /// Ground acceleration samples (m/s²), spaced by the record's `dt_s`.
    pub accel_m_s2: &'a [f64],
    /// Whether this is the vertical component; the others count as horizontal (SI
    /// uses only horizontal ones).
    pub vertical: bool,
}

/// Settings of [`record_measures_with`]; [`Default`] gives those of [`record_measures`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct MeasureOptions {
    /// Damping ratio of the response spectra (default [`SPECTRUM_DAMPING_DEFAULT`], 5 %).
    pub spectrum_damping: f64,
    /// Baseline correction before PGV/PGD (default [`Baseline::DEFAULT`]).
    pub baseline: Baseline,
    /// Threshold of the bracketed duration (m/s², default 0.05 g).
    pub bracketed_threshold_m_s2: f64,
}

impl Default for MeasureOptions {
    fn default() -> Self {
        Self {
            spectrum_damping: SPECTRUM_DAMPING_DEFAULT,
            baseline: Baseline::DEFAULT,
            bracketed_threshold_m_s2: BRACKETED_THRESHOLD_DEFAULT_M_S2,
        }
    }
}

/// The single-component measures of one component of a record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ComponentMeasures {
    /// The component's name as given.
    pub name: String,
    /// Whether it was flagged vertical.
    pub vertical: bool,
    /// Peak ground acceleration, |a| max (m/s²).
    pub pga_m_s2: Peak,
    /// Peak ground velocity after `options.baseline` (m/s).
    pub pgv_m_s: Peak,
    /// Peak ground displacement after `options.baseline` (m).
    pub pgd_m: Peak,
    /// Arias intensity (m/s).
    pub arias_intensity_m_s: f64,
    /// Significant duration D5-95 (Trifunac & Brady 1975).
    pub d5_95: DurationInterval,
    /// Bracketed duration at `options.bracketed_threshold_m_s2`.
    pub bracketed_duration: DurationInterval,
    /// Elastic response spectrum on the caller's period grid.
    pub spectrum: ResponseSpectrum,
    /// Spectrum intensity of this component alone; `None` for a vertical component.
    pub si: Option<SpectrumIntensity>,
}

/// All measures of one record, as returned by [`record_measures`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct RecordMeasures {
    /// Time step of the record (s).
    pub dt_s: f64,
    /// Number of samples of every component.
    pub sample_count: usize,
    /// The options the measures were computed with.
    pub options: MeasureOptions,
    /// Per-component measures, in input order.
    pub components: Vec<ComponentMeasures>,
    /// Peak of the vector norm of all components (m/s²); `None` for a single component.
    pub vector_pga_m_s2: Option<Peak>,
    /// JMA instrumental intensity; only when exactly 3 components are given and they last
    /// at least 0.3 s.
    pub jma: Option<JmaIntensity>,
    /// SI of the two horizontal components as a vector, max over orientation; only when
    /// exactly 2 components are horizontal.
    pub si_horizontal_vector: Option<SpectrumIntensity>,
}

/// Computes every measure of a record of 1 to 3 components with the default
/// [`MeasureOptions`].
///
/// See [`record_measures_with`].
pub fn record_measures(
    components: &[ComponentInput<'_>],
    dt_s: f64,
    periods_s: &[f64],
) -> Result<RecordMeasures, MeasureError> {
    record_measures_with(components, dt_s, periods_s, &MeasureOptions::default())
}

/// Computes every measure of a record of 1 to 3 components.
///
/// All components must have the same length (they are one record; truncate or pad
/// beforehand if a file gives them different lengths). Per component: PGA, PGV, PGD,
/// Arias intensity, D5-95, bracketed duration, the response spectrum on `periods_s` and,
/// for horizontal components, SI. For the record: the vector PGA (2 or 3 components),
/// the JMA intensity (exactly 3 components, whatever their flags: JMA uses both
/// horizontals and the vertical; `None` for a record shorter than 0.3 s) and the
/// 2-component vector SI (exactly 2 horizontal components).
pub fn record_measures_with(
    components: &[ComponentInput<'_>],
    dt_s: f64,
    periods_s: &[f64],
    options: &MeasureOptions,
) -> Result<RecordMeasures, MeasureError> {
    if components.is_empty() || components.len() > 3 {
        return Err(MeasureError::ComponentCount {
            measure: "record_measures".to_owned(),
            actual: components.len(),
            expected: "1, 2 or 3".to_owned(),
        });
    }
    check_dt(dt_s)?;
    check_damping(options.spectrum_damping)?;
    let names: Vec<&str> = components.iter().map(|c| c.name).collect();
    let accels: Vec<&[f64]> = components.iter().map(|c| c.accel_m_s2).collect();
    check_components(&names, &accels)?;

    let mut out = Vec::with_capacity(components.len());
    for c in components {
        let kin = integrate_motion(c.accel_m_s2, dt_s, options.baseline)?;
        let si = if c.vertical {
            None
        } else {
            Some(spectrum_intensity_cm_s(c.accel_m_s2, dt_s)?)
        };
        out.push(ComponentMeasures {
            name: c.name.to_owned(),
            vertical: c.vertical,
            pga_m_s2: pga_m_s2(c.accel_m_s2, dt_s)?,
            pgv_m_s: peaks::peak_of(&kin.velocity_m_s, dt_s),
            pgd_m: peaks::peak_of(&kin.displacement_m, dt_s),
            arias_intensity_m_s: arias_intensity_m_s(c.accel_m_s2, dt_s)?,
            d5_95: d5_95(c.accel_m_s2, dt_s)?,
            bracketed_duration: bracketed_duration(
                c.accel_m_s2,
                dt_s,
                options.bracketed_threshold_m_s2,
            )?,
            spectrum: response_spectrum(c.accel_m_s2, dt_s, periods_s, options.spectrum_damping)?,
            si,
        });
    }

    let vector_pga = if accels.len() >= 2 {
        Some(vector_pga_m_s2(&accels, dt_s)?)
    } else {
        None
    };
    let jma = if accels.len() == 3 {
        match jma_intensity([accels[0], accels[1], accels[2]], dt_s) {
            Ok(j) => Some(j),
            // A record shorter than 0.3 s has no JMA intensity but still has the rest.
            Err(MeasureError::TooShort { .. }) => None,
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let horizontal: Vec<&[f64]> = components
        .iter()
        .filter(|c| !c.vertical)
        .map(|c| c.accel_m_s2)
        .collect();
    let si_vector = if horizontal.len() == 2 {
        Some(spectrum_intensity_vector_cm_s(
            horizontal[0],
            horizontal[1],
            dt_s,
        )?)
    } else {
        None
    };

    Ok(RecordMeasures {
        dt_s,
        sample_count: accels[0].len(),
        options: *options,
        components: out,
        vector_pga_m_s2: vector_pga,
        jma,
        si_horizontal_vector: si_vector,
    })
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;

    #[test]
    fn record_measures_rejects_bad_component_sets() {
        let a = [0.0; 10];
        let b = [0.0; 9];
        let c = |name, accel_m_s2| ComponentInput {
            name,
            accel_m_s2,
            vertical: false,
        };
        let p = [0.5];
        assert!(matches!(
            record_measures(&[], 0.01, &p),
            Err(MeasureError::ComponentCount { actual: 0, .. })
        ));
        assert!(matches!(
            record_measures(&[c("a", &a), c("b", &a), c("c", &a), c("d", &a)], 0.01, &p),
            Err(MeasureError::ComponentCount { actual: 4, .. })
        ));
        assert_eq!(
            record_measures(&[c("NS", &a), c("EW", &b)], 0.01, &p),
            Err(MeasureError::LengthMismatch {
                series: "EW".into(),
                actual: 9,
                reference: "NS".into(),
                expected: 10
            })
        );
        assert!(matches!(
            record_measures(&[c("NS", &a)], 0.0, &p),
            Err(MeasureError::InvalidTimeStep { .. })
        ));
        let nan = [0.0, f64::NAN];
        // NaN != NaN, so match on the fields rather than comparing the error.
        assert!(matches!(
            record_measures(&[c("UD", &nan)], 0.01, &p),
            Err(MeasureError::NonFinite { ref series, index: 1, value }) if series == "UD" && value.is_nan()
        ));
    }

    #[test]
    fn error_messages_name_the_input() {
        let e = check_series("EW", &[0.0, f64::INFINITY]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "EW: sample 1 is inf, expected a finite number"
        );
        let e = check_series("UD", &[]).unwrap_err();
        assert_eq!(e.to_string(), "UD is empty: at least one sample is needed");
        assert!(check_damping(1.0).is_err());
        assert!(check_damping(f64::NAN).is_err());
        assert!(check_damping(-0.01).is_err());
        assert!(check_damping(0.0).is_ok());
        assert_eq!(
            check_periods(&[1.0, 0.0]),
            Err(MeasureError::InvalidPeriod {
                index: 1,
                value: 0.0
            })
        );
    }

    #[test]
    fn zero_record_gives_zero_measures() {
        let z = vec![0.0; 500];
        let comps = [
            ComponentInput {
                name: "NS",
                accel_m_s2: &z,
                vertical: false,
            },
            ComponentInput {
                name: "EW",
                accel_m_s2: &z,
                vertical: false,
            },
            ComponentInput {
                name: "UD",
                accel_m_s2: &z,
                vertical: true,
            },
        ];
        let m = record_measures(&comps, 0.01, &[0.1, 1.0]).unwrap();
        for c in &m.components {
            assert_eq!(c.pga_m_s2.value, 0.0);
            assert_eq!(c.pga_m_s2.time_s, 0.0);
            assert_eq!(c.pgv_m_s.value, 0.0);
            assert_eq!(c.pgd_m.value, 0.0);
            assert_eq!(c.arias_intensity_m_s, 0.0);
            assert_eq!(c.d5_95.duration_s, 0.0);
            assert_eq!(c.d5_95.start_s, None);
            assert_eq!(c.bracketed_duration.duration_s, 0.0);
            assert!(c.spectrum.psa_m_s2.iter().all(|&v| v == 0.0));
            assert_eq!(c.si.map(|s| s.si_cm_s), (!c.vertical).then_some(0.0));
        }
        let jma = m.jma.unwrap();
        assert_eq!(jma.raw, f64::NEG_INFINITY);
        assert_eq!(jma.class, JmaClass::Zero);
        assert_eq!(m.si_horizontal_vector.unwrap().si_cm_s, 0.0);
        assert_eq!(m.vector_pga_m_s2.unwrap().value, 0.0);
    }

    #[test]
    fn record_measures_bundles_the_single_measures() {
        // A 3-component synthetic record; each bundled field must equal the direct call.
        let dt = 0.01;
        let ns = synthetic_record(2000, dt, 0);
        let ew = synthetic_record(2000, dt, 1);
        let ud: Vec<f64> = synthetic_record(2000, dt, 2)
            .iter()
            .map(|a| 0.5 * a)
            .collect();
        let periods = log_spaced_periods_s(0.05, 5.0, 12).unwrap();
        let comps = [
            ComponentInput {
                name: "NS",
                accel_m_s2: &ns,
                vertical: false,
            },
            ComponentInput {
                name: "EW",
                accel_m_s2: &ew,
                vertical: false,
            },
            ComponentInput {
                name: "UD",
                accel_m_s2: &ud,
                vertical: true,
            },
        ];
        let m = record_measures(&comps, dt, &periods).unwrap();
        assert_eq!(m.sample_count, 2000);
        assert_eq!(m.components.len(), 3);
        let ns_m = &m.components[0];
        assert_eq!(ns_m.name, "NS");
        assert_eq!(ns_m.pga_m_s2, pga_m_s2(&ns, dt).unwrap());
        assert_eq!(ns_m.pgv_m_s, pgv_m_s(&ns, dt, Baseline::DEFAULT).unwrap());
        assert_eq!(ns_m.pgd_m, pgd_m(&ns, dt, Baseline::DEFAULT).unwrap());
        assert_eq!(
            ns_m.arias_intensity_m_s,
            arias_intensity_m_s(&ns, dt).unwrap()
        );
        assert_eq!(ns_m.d5_95, d5_95(&ns, dt).unwrap());
        assert_eq!(
            ns_m.spectrum,
            response_spectrum(&ns, dt, &periods, 0.05).unwrap()
        );
        assert_eq!(ns_m.si, Some(spectrum_intensity_cm_s(&ns, dt).unwrap()));
        assert_eq!(m.components[2].si, None);
        assert_eq!(
            m.vector_pga_m_s2,
            Some(vector_pga_m_s2(&[&ns, &ew, &ud], dt).unwrap())
        );
        assert_eq!(m.jma, Some(jma_intensity([&ns, &ew, &ud], dt).unwrap()));
        assert_eq!(
            m.si_horizontal_vector,
            Some(spectrum_intensity_vector_cm_s(&ns, &ew, dt).unwrap())
        );

        // Two components, both horizontal: no JMA, vector SI present.
        let m2 = record_measures(&comps[..2], dt, &periods).unwrap();
        assert!(m2.jma.is_none());
        assert!(m2.si_horizontal_vector.is_some());
        // Shorter than 0.3 s: everything but the JMA intensity.
        let short: Vec<ComponentInput> = comps
            .iter()
            .map(|c| ComponentInput {
                accel_m_s2: &c.accel_m_s2[..20],
                ..*c
            })
            .collect();
        let ms = record_measures(&short, dt, &periods).unwrap();
        assert!(ms.jma.is_none() && ms.vector_pga_m_s2.is_some());
        // One component: no vector measures at all.
        let m1 = record_measures(&comps[2..], dt, &periods).unwrap();
        assert!(m1.vector_pga_m_s2.is_none() && m1.jma.is_none());
        assert!(m1.si_horizontal_vector.is_none());

        // The bundle serialises (the service stores it as JSON) and keeps units in names.
        let json = serde_json::to_string(&m).unwrap();
        for key in [
            "\"pga_m_s2\"",
            "\"arias_intensity_m_s\"",
            "\"psa_m_s2\"",
            "\"si_cm_s\"",
            "\"class\"",
        ] {
            assert!(json.contains(key), "{key} missing from {json:.200}");
        }
        let back: RecordMeasures = serde_json::from_str(&json).unwrap();
        assert_eq!(back.components[0].pga_m_s2, m.components[0].pga_m_s2);
        assert_eq!(back.jma.map(|j| j.class), m.jma.map(|j| j.class));
    }
}
