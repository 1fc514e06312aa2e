//! Describing a record the way engineers do: which files, which components, and every
//! intensity measure (used by `quakedrive motion` and the service).

use serde::Serialize;

use crate::input::axes::{describe, resample, resampled_len, Selector};
use crate::input::{Component, MotionFormat, Record};
use crate::measures::{
    log_spaced_periods_s, record_measures_with, ComponentInput, MeasureOptions, RecordMeasures,
};
use crate::sim::{Channel, TimeHistory};

/// One file as the user sees it.
#[derive(Debug, Serialize)]
pub struct FileReport {
    /// File name as given.
    pub file: String,
    /// Format it was read as.
    pub format: Option<MotionFormat>,
    /// Event, station, start time as the header gives them.
    pub event: Option<String>,
    /// Station.
    pub station: Option<String>,
    /// Start time.
    pub start_time: Option<String>,
    /// Its components (name, azimuth, vertical, dt, samples).
    pub components: Vec<ComponentReport>,
    /// What the reader did.
    pub notes: Vec<String>,
}

/// A component's identity.
#[derive(Debug, Serialize)]
pub struct ComponentReport {
    /// Name as in the file.
    pub name: String,
    /// Azimuth [deg], when known.
    pub azimuth_deg: Option<f64>,
    /// Whether vertical.
    pub vertical: bool,
    /// Sample interval [s].
    pub dt_s: f64,
    /// Number of samples.
    pub samples: usize,
}

/// The output of `quakedrive motion`.
#[derive(Debug, Serialize)]
pub struct MotionReport {
    /// The files read.
    pub files: Vec<FileReport>,
    /// Largest PGA of the components measured [m/s^2].
    pub pga_m_s2: f64,
    /// The JMA instrumental intensity as reported (one decimal), when three components
    /// were measured.
    pub jma_intensity: Option<f64>,
    /// Its class ("5-", "6+" ...).
    pub jma_class: Option<String>,
    /// Everything measured.
    pub measures: RecordMeasures,
    /// Resampling and padding done to measure the components together.
    pub notes: Vec<String>,
}

/// Picks up to three components (all when `select` is empty and there are at most three).
fn select<'a>(all: &'a [Component], select: &[Selector]) -> Result<Vec<&'a Component>, String> {
    if select.is_empty() {
        if all.len() > 3 {
            return Err(format!(
                "{} components; pick up to three with --components (e.g. --components NS1,EW1,UD1): {}",
                all.len(),
                describe(all)
            ));
        }
        return Ok(all.iter().collect());
    }
    if select.len() > 3 {
        return Err("--components takes at most three components".into());
    }
    select
        .iter()
        .map(|s| {
            all.iter()
                .enumerate()
                .find(|(i, c)| s.matches(*i, c))
                .map(|(_, c)| c)
                .ok_or_else(|| {
                    format!(
                        "--components: no component {s}; the records have {}",
                        describe(all)
                    )
                })
        })
        .collect()
}

/// Measures the selected components of the records together.
pub fn measure(
    records: &[(String, Record)],
    selection: &[Selector],
    periods_s: Option<Vec<f64>>,
    damping: f64,
) -> Result<MotionReport, String> {
    let all: Vec<Component> = records
        .iter()
        .flat_map(|(_, r)| r.components.iter().cloned())
        .collect();
    let chosen = select(&all, selection)?;
    let mut notes = Vec::new();
    let dt = chosen.iter().map(|c| c.dt_s).fold(f64::INFINITY, f64::min);
    let duration = chosen
        .iter()
        .map(|c| c.dt_s * (c.accel_m_s2.len().saturating_sub(1)) as f64)
        .fold(0.0, f64::max);
    let n = resampled_len(duration, dt)?;
    let series: Vec<Vec<f64>> = chosen
        .iter()
        .map(|c| {
            if (c.dt_s - dt).abs() > 1e-9 * dt {
                notes.push(format!(
                    "{} resampled from dt {} s to {dt} s (linear interpolation)",
                    c.name, c.dt_s
                ));
            } else if c.accel_m_s2.len() < n {
                notes.push(format!(
                    "{} padded with zeros from {} to {n} samples",
                    c.name,
                    c.accel_m_s2.len()
                ));
            }
            resample(&c.accel_m_s2, c.dt_s, dt, n)
        })
        .collect();
    let inputs: Vec<ComponentInput> = chosen
        .iter()
        .zip(&series)
        .map(|(c, s)| ComponentInput {
            name: &c.name,
            accel_m_s2: s,
            vertical: c.vertical,
        })
        .collect();
    let periods = match periods_s {
        Some(p) => p,
        None => log_spaced_periods_s(0.02, 10.0, 50).map_err(|e| e.to_string())?,
    };
    let options = MeasureOptions {
        spectrum_damping: damping,
        ..MeasureOptions::default()
    };
    let measures =
        record_measures_with(&inputs, dt, &periods, &options).map_err(|e| e.to_string())?;
    let pga_m_s2 = measures
        .components
        .iter()
        .map(|c| c.pga_m_s2.value)
        .fold(0.0, f64::max);
    let files = records
        .iter()
        .map(|(file, r)| FileReport {
            file: file.clone(),
            format: r.metadata.format,
            event: r.metadata.event.clone(),
            station: r.metadata.station.clone(),
            start_time: r.metadata.start_time.clone(),
            components: r
                .components
                .iter()
                .map(|c| ComponentReport {
                    name: c.name.clone(),
                    azimuth_deg: c.azimuth_deg,
                    vertical: c.vertical,
                    dt_s: c.dt_s,
                    samples: c.accel_m_s2.len(),
                })
                .collect(),
            notes: r.metadata.notes.clone(),
        })
        .collect();
    let jma = measures.jma.as_ref();
    Ok(MotionReport {
        files,
        pga_m_s2,
        jma_intensity: jma.map(|j| j.reported).filter(|v| v.is_finite()),
        jma_class: jma
            .and_then(|j| serde_json::to_value(j.class).ok())
            .and_then(|v| v.as_str().map(str::to_owned)),
        measures,
        notes,
    })
}

/// The intensity measures of the excitation a vehicle felt (deck X, Y, Z at its centre
/// of gravity), from a run's time histories kept at every step.
pub fn measure_felt(history: &TimeHistory) -> Result<RecordMeasures, String> {
    let dt = match history.t_s.as_slice() {
        [a, b, ..] => b - a,
        _ => return Err("the run is too short to measure what the vehicle felt".into()),
    };
    let names = [
        ("felt_x", Channel::FeltAccelX, false),
        ("felt_y", Channel::FeltAccelY, false),
        ("felt_z", Channel::FeltAccelZ, true),
    ];
    let inputs: Vec<ComponentInput> = names
        .iter()
        .map(|(name, channel, vertical)| {
            history
                .channel(*channel)
                .map(|accel_m_s2| ComponentInput {
                    name,
                    accel_m_s2,
                    vertical: *vertical,
                })
                .ok_or_else(|| format!("the run did not keep {}", channel.name()))
        })
        .collect::<Result<_, _>>()?;
    let periods = log_spaced_periods_s(0.02, 10.0, 50).map_err(|e| e.to_string())?;
    record_measures_with(&inputs, dt, &periods, &MeasureOptions::default())
        .map_err(|e| e.to_string())
}
