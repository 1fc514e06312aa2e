//! Mapping the components of a record onto the deck axes.
//!
//! A record's components are named as the station recorded them (NS, EW, UD, 180, 270,
//! UP ...); the solver wants X along the deck, Y lateral, Z vertical. The caller says
//! which goes where, e.g. `X=EW,Y=NS,Z=UD`, optionally with a factor (`Z=0.667*NS`, `Y=-NS`)
//! and a rotation of the horizontal pair. Nothing is guessed: a record with more than one
//! component and no mapping is refused with the list of its components.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{Component, InputError};
use crate::sim::GroundMotion;

/// Which component feeds a deck axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selector {
    /// The component with this name (case-insensitive), e.g. `NS` or `180`.
    Name(String),
    /// The n-th component (1-based) in the order of the files and their channels.
    Index(usize),
}

impl Selector {
    /// Whether it picks `component`, the `index`-th (0-based): by number, or by name
    /// (case-insensitive, either the whole name or its first word, so `NS2` picks
    /// `NS2 (surface)`).
    pub fn matches(&self, index: usize, component: &Component) -> bool {
        match self {
            Selector::Index(i) => *i == index + 1,
            Selector::Name(name) => {
                component.name.eq_ignore_ascii_case(name)
                    || component
                        .name
                        .split_whitespace()
                        .next()
                        .is_some_and(|w| w.eq_ignore_ascii_case(name))
            }
        }
    }
}

impl std::fmt::Display for Selector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Selector::Index(i) => write!(f, "#{i}"),
            Selector::Name(n) => write!(f, "`{n}`"),
        }
    }
}

/// One deck axis' source: a component times a factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisSource {
    /// The component.
    pub component: Selector,
    /// Factor applied to it (sign or scale), finite.
    pub factor: f64,
}

/// How the components of a record become the X (along the deck), Y (lateral) and Z
/// (vertical) ground motion. An axis without a source has no motion.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AxisMap {
    /// Source of X.
    pub x: Option<AxisSource>,
    /// Source of Y.
    pub y: Option<AxisSource>,
    /// Source of Z.
    pub z: Option<AxisSource>,
    /// Angle [deg] from the X source's direction to the deck's X axis, counter-clockwise
    /// seen from above; the horizontal pair is rotated by it after the mapping.
    #[serde(default)]
    pub rotation_deg: f64,
}

/// What went into a mapped ground motion, for the user to check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MappingReport {
    /// Which component went to X, Y, Z (`"-1*NS"`, or none).
    pub sources: [Option<String>; 3],
    /// Resampling, padding and rotation done.
    pub notes: Vec<String>,
}

impl FromStr for AxisMap {
    type Err = String;

    /// Parses `X=EW,Y=NS,Z=UD`, with optional factors `Z=0.667*UD`, `Y=-NS`, indices
    /// `X=#2`, and `rot=30` for the rotation in degrees.
    fn from_str(text: &str) -> Result<AxisMap, String> {
        let mut map = AxisMap::default();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("`{part}`: expected AXIS=COMPONENT, e.g. Y=NS"))?;
            let (key, value) = (key.trim(), value.trim());
            if key.eq_ignore_ascii_case("rot") || key.eq_ignore_ascii_case("rotation") {
                map.rotation_deg = value
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| format!("`{part}`: the rotation must be a number of degrees"))?;
                continue;
            }
            let slot = match key.to_ascii_uppercase().as_str() {
                "X" => &mut map.x,
                "Y" => &mut map.y,
                "Z" => &mut map.z,
                _ => {
                    return Err(format!(
                        "`{part}`: the axis must be X, Y or Z (or rot=DEGREES)"
                    ))
                }
            };
            if slot.is_some() {
                return Err(format!("`{part}`: axis {key} is given twice"));
            }
            *slot = Some(parse_source(value).map_err(|e| format!("`{part}`: {e}"))?);
        }
        Ok(map)
    }
}

fn parse_source(text: &str) -> Result<AxisSource, String> {
    let (factor, name) = match text.split_once('*') {
        Some((f, n)) => {
            let factor = f
                .trim()
                .parse::<f64>()
                .map_err(|_| format!("`{f}` is not a number"))?;
            (factor, n.trim())
        }
        None => match text.strip_prefix('-') {
            Some(rest) => (-1.0, rest.trim()),
            None => (1.0, text.trim_start_matches('+').trim()),
        },
    };
    if !factor.is_finite() {
        return Err("the factor must be finite".into());
    }
    if name.is_empty() {
        return Err("no component named".into());
    }
    let component = match name.strip_prefix('#') {
        Some(n) => match n.parse::<usize>() {
            Ok(i) if i >= 1 => Selector::Index(i),
            _ => return Err(format!("`{name}`: component numbers start at #1")),
        },
        None => Selector::Name(name.to_owned()),
    };
    Ok(AxisSource { component, factor })
}

/// `#1 NS, #2 EW, ...` for messages.
pub fn describe(components: &[Component]) -> String {
    components
        .iter()
        .enumerate()
        .map(|(i, c)| format!("#{} {}", i + 1, c.name))
        .collect::<Vec<_>>()
        .join(", ")
}

fn find<'a>(
    components: &'a [Component],
    selector: &Selector,
    file: &str,
) -> Result<&'a Component, InputError> {
    let mut matching = components
        .iter()
        .enumerate()
        .filter(|(i, c)| selector.matches(*i, c))
        .map(|(_, c)| c);
    let first = matching.next();
    if first.is_some() && matching.next().is_some() {
        return Err(InputError::in_file(
            file,
            format!(
                "more than one component is {selector}; pick one by number ({})",
                describe(components)
            ),
        ));
    }
    first.ok_or_else(|| {
        InputError::in_file(
            file,
            format!(
                "no component {selector}; the record has {}",
                describe(components)
            ),
        )
    })
}

impl AxisMap {
    /// The mapping to use when the caller gave none: a record with a single component
    /// feeds Y (lateral, the paper's main excitation); anything else must be mapped.
    pub fn default_for(components: &[Component], file: &str) -> Result<AxisMap, InputError> {
        match components {
            [_] => Ok(AxisMap {
                y: Some(AxisSource {
                    component: Selector::Index(1),
                    factor: 1.0,
                }),
                ..AxisMap::default()
            }),
            _ => Err(InputError::in_file(
                file,
                format!(
                    "say which component goes to which deck axis (X along the deck, Y lateral, Z vertical), \
                     e.g. X=EW,Y=NS,Z=UD; the record has {}",
                    describe(components)
                ),
            )),
        }
    }

    /// Builds the ground motion on the deck axes.
    ///
    /// Components of different sample intervals are resampled (linear interpolation) to
    /// the finest; shorter components are padded with zeros at the end (the record is
    /// over); both are noted. `file` names the record in messages.
    pub fn apply(
        &self,
        components: &[Component],
        file: &str,
    ) -> Result<(GroundMotion, MappingReport), InputError> {
        let sources = [&self.x, &self.y, &self.z];
        let mut chosen: Vec<(usize, &Component, f64)> = Vec::new();
        for (axis, source) in sources.iter().enumerate() {
            if let Some(s) = source {
                chosen.push((axis, find(components, &s.component, file)?, s.factor));
            }
        }
        if chosen.is_empty() {
            return Err(InputError::in_file(
                file,
                "the axis mapping assigns no component",
            ));
        }
        let mut notes = Vec::new();
        let dt = chosen
            .iter()
            .map(|(_, c, _)| c.dt_s)
            .fold(f64::INFINITY, f64::min);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(InputError::in_file(
                file,
                "a component has no positive sample interval",
            ));
        }
        let duration = chosen
            .iter()
            .map(|(_, c, _)| c.dt_s * (c.accel_m_s2.len().saturating_sub(1)) as f64)
            .fold(0.0, f64::max);
        let n = resampled_len(duration, dt).map_err(|e| InputError::in_file(file, e))?;
        let mut axes = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let mut labels: [Option<String>; 3] = [None, None, None];
        for (axis, component, factor) in chosen {
            let samples = resample(&component.accel_m_s2, component.dt_s, dt, n);
            if (component.dt_s - dt).abs() > 1e-9 * dt {
                notes.push(format!(
                    "{} resampled from dt {} s to {} s by linear interpolation",
                    component.name, component.dt_s, dt
                ));
            }
            let own = component.dt_s * (component.accel_m_s2.len().saturating_sub(1)) as f64;
            if own + 0.5 * dt < duration {
                notes.push(format!(
                    "{} ends at {own:.3} s, before the longest component ({duration:.3} s): zero after its end",
                    component.name
                ));
            }
            for (out, v) in axes[axis].iter_mut().zip(samples) {
                *out = factor * v;
            }
            labels[axis] = Some(if factor == 1.0 {
                component.name.clone()
            } else {
                format!("{factor}*{}", component.name)
            });
        }
        if self.rotation_deg != 0.0 {
            let (s, c) = self.rotation_deg.to_radians().sin_cos();
            let [x, y, _] = &mut axes;
            for (ax, ay) in x.iter_mut().zip(y.iter_mut()) {
                let (vx, vy) = (*ax, *ay);
                *ax = c * vx + s * vy;
                *ay = -s * vx + c * vy;
            }
            notes.push(format!(
                "horizontal components rotated by {} deg",
                self.rotation_deg
            ));
        }
        let [x, y, z] = axes;
        let ground =
            GroundMotion::new(dt, x, y, z).map_err(|e| InputError::in_file(file, e.to_string()))?;
        Ok((
            ground,
            MappingReport {
                sources: labels,
                notes,
            },
        ))
    }
}

/// The most samples a component may have once resampled to the finest interval of the
/// components used together: 10⁷ (80 MB an axis; 28 hours at 0.01 s).
pub const MAX_RESAMPLED: usize = 10_000_000;

/// Samples of `duration` s every `dt` s (both ends), refused beyond [`MAX_RESAMPLED`]:
/// components of 0.01 s and 1e-12 s together would otherwise ask for 10¹⁴.
pub(crate) fn resampled_len(duration: f64, dt: f64) -> Result<usize, String> {
    let n = (duration / dt).round() + 1.0;
    if n.is_finite() && n <= MAX_RESAMPLED as f64 {
        Ok(n as usize)
    } else {
        Err(format!(
            "{duration:.3} s resampled to the finest sample interval, {dt:e} s, is {n:.3e} samples, \
             more than {MAX_RESAMPLED}: check the components' sample intervals (seconds)"
        ))
    }
}

/// `values` sampled at `from_dt` as `n` samples at `to_dt` (linear interpolation, zero
/// after the end).
pub(crate) fn resample(values: &[f64], from_dt: f64, to_dt: f64, n: usize) -> Vec<f64> {
    if (from_dt - to_dt).abs() <= 1e-9 * to_dt {
        let mut out = values.to_vec();
        out.resize(n, 0.0);
        return out;
    }
    (0..n)
        .map(|k| {
            let pos = k as f64 * to_dt / from_dt;
            let i = pos.floor() as usize;
            match (values.get(i), values.get(i + 1)) {
                (Some(a), Some(b)) => a + (pos - i as f64) * (b - a),
                (Some(a), None) if pos - i as f64 <= 1e-9 => *a,
                _ => 0.0,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn component(name: &str, dt: f64, values: &[f64]) -> Component {
        Component {
            name: name.into(),
            azimuth_deg: None,
            vertical: name == "UD",
            dt_s: dt,
            accel_m_s2: values.to_vec(),
        }
    }

    #[test]
    fn parses_names_factors_indices_and_rotation() {
        let map: AxisMap = "X=EW, Y=-NS, Z=0.5*#3, rot=30".parse().unwrap();
        assert_eq!(map.x.unwrap().component, Selector::Name("EW".into()));
        assert_eq!(map.y.as_ref().unwrap().factor, -1.0);
        let z = map.z.unwrap();
        assert_eq!((z.component, z.factor), (Selector::Index(3), 0.5));
        assert_eq!(map.rotation_deg, 30.0);
        for bad in [
            "W=NS",
            "X=NS,X=EW",
            "X",
            "X=#0",
            "X=abc*NS",
            "rot=north",
            "Y=",
        ] {
            assert!(bad.parse::<AxisMap>().is_err(), "{bad}");
        }
    }

    #[test]
    fn maps_and_rotates() {
        let comps = [
            component("NS", 0.01, &[1.0, 2.0, 3.0]),
            component("EW", 0.01, &[0.0, 0.0, 1.0]),
        ];
        let map: AxisMap = "X=EW,Y=NS,Z=0.5*NS".parse().unwrap();
        let (g, m) = map.apply(&comps, "r").unwrap();
        assert_eq!(g.component(1), &[1.0, 2.0, 3.0]);
        assert_eq!(g.component(2), &[0.5, 1.0, 1.5]);
        assert_eq!(m.sources[2].as_deref(), Some("0.5*NS"));
        let rotated: AxisMap = "X=EW,Y=NS,rot=90".parse().unwrap();
        let (g, _) = rotated.apply(&comps, "r").unwrap();
        // Turning the axes by 90 deg: the new X is the old Y.
        for (a, b) in g.component(0).iter().zip([1.0, 2.0, 3.0]) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn resamples_and_pads_with_notes() {
        let comps = [
            component("NS", 0.02, &[0.0, 2.0, 4.0]),
            component("UD", 0.01, &[1.0, 1.0]),
        ];
        let map: AxisMap = "Y=NS,Z=UD".parse().unwrap();
        let (g, m) = map.apply(&comps, "r").unwrap();
        assert_eq!(g.dt_s(), 0.01);
        assert_eq!(g.component(1), &[0.0, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(g.component(2), &[1.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(m.notes.len(), 2, "{:?}", m.notes);
    }

    #[test]
    fn intervals_that_would_resample_to_billions_of_samples_are_refused() {
        let samples = vec![0.1; 10_000];
        let comps = [
            component("NS", 0.01, &samples),
            component("UD", 1e-12, &[1.0, 1.0]),
        ];
        let map: AxisMap = "Y=NS,Z=UD".parse().unwrap();
        let e = map.apply(&comps, "r.json").unwrap_err().to_string();
        assert!(e.starts_with("r.json: "), "{e}");
        assert!(
            e.contains("99.990 s resampled to the finest sample interval, 1e-12 s, is 9.999e13 samples, more than 10000000"),
            "{e}"
        );
        // At the finest interval a record may have (src/bounds.rs) it resamples.
        let comps = [
            component("NS", 0.01, &samples),
            component("UD", 1e-4, &[1.0, 1.0]),
        ];
        let (g, _) = map.apply(&comps, "r.json").unwrap();
        assert_eq!(g.component(1).len(), 999_901);
    }

    #[test]
    fn refuses_to_guess() {
        let comps = [
            component("NS", 0.01, &[1.0, 2.0]),
            component("EW", 0.01, &[1.0, 2.0]),
        ];
        let err = AxisMap::default_for(&comps, "rec.at2")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("#1 NS, #2 EW") && err.contains("rec.at2"),
            "{err}"
        );
        let err = "Y=UD"
            .parse::<AxisMap>()
            .unwrap()
            .apply(&comps, "rec.at2")
            .unwrap_err()
            .to_string();
        assert!(err.contains("no component `UD`"), "{err}");
        let single = AxisMap::default_for(&comps[..1], "f").unwrap();
        assert!(single.y.is_some() && single.x.is_none());
    }
}
