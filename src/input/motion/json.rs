//! JSON records, in the two layouts documented on the `motion` module:
//! `{"dt_s", "units", "components": [{"name", "azimuth_deg", "accel"}]}` and
//! `{"dt_s", "units", "x", "y", "z"}`.
//!
//! Errors carry serde_json's line and column plus the path of a bad sample
//! (`components[1]: accel[57]: invalid type: string "x", expected f64`).

use std::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

use super::orient::{self, Orientation};
use super::{begin, make_component, require_same_dt, resolve_dt, resolve_units, Stated, StatedDt};
use crate::input::{Component, InputError, MotionFormat, ReadOptions, Record, RecordMetadata};

/// The top-level object.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonRecord {
    #[serde(alias = "dt")]
    dt_s: Option<f64>,
    units: Option<String>,
    event: Option<String>,
    station: Option<String>,
    start_time: Option<String>,
    #[serde(default, deserialize_with = "components")]
    components: Option<Vec<JsonComponent>>,
    #[serde(default, deserialize_with = "axis_x")]
    x: Option<Vec<f64>>,
    #[serde(default, deserialize_with = "axis_y")]
    y: Option<Vec<f64>>,
    #[serde(default, deserialize_with = "axis_z")]
    z: Option<Vec<f64>>,
}

/// One entry of `components`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonComponent {
    name: Option<String>,
    azimuth_deg: Option<f64>,
    vertical: Option<bool>,
    #[serde(alias = "dt")]
    dt_s: Option<f64>,
    #[serde(deserialize_with = "accel")]
    accel: Vec<f64>,
}

const LAYOUTS: &str = "expected {\"dt_s\": 0.01, \"units\": \"g\", \"components\": [{\"name\": \"NS\", \
    \"accel\": [...]}]} or {\"dt_s\": 0.01, \"units\": \"g\", \"x\": [...], \"y\": [...], \"z\": [...]}";

/// Reads a JSON record.
pub fn read_json(text: &str, file: &str, options: &ReadOptions) -> Result<Record, InputError> {
    let text = begin(text, file)?;
    let json: JsonRecord = serde_json::from_str(&text).map_err(|e| json_error(&e, file))?;
    let mut notes = Vec::new();
    let stated_units = match &json.units {
        Some(u) => Some(Stated {
            units: super::parse_units_loose(u).ok_or_else(|| {
                InputError::in_file(
                    file,
                    format!("\"units\": {u:?} is not known; give \"g\", \"gal\" or \"m/s^2\""),
                )
            })?,
            source: "the \"units\" field".to_owned(),
        }),
        None => None,
    };
    let units = resolve_units(stated_units, options, file, &mut notes)?;
    let components = match (json.components, [json.x, json.y, json.z]) {
        (Some(_), axes) if axes.iter().any(Option::is_some) => {
            return Err(InputError::in_file(
                file,
                "give either \"components\" or \"x\"/\"y\"/\"z\", not both",
            ))
        }
        (Some(list), _) => from_list(list, json.dt_s, options, file, &mut notes)?,
        (None, axes) => from_axes(axes, json.dt_s, options, file, &mut notes)?,
    };
    if components.is_empty() {
        return Err(InputError::in_file(
            file,
            format!("no components; {LAYOUTS}"),
        ));
    }
    require_same_dt(&components, file)?;
    let factor = units.to_m_s2();
    let components = components
        .into_iter()
        .map(|c| {
            make_component(
                c.name,
                Orientation {
                    azimuth_deg: c.azimuth_deg,
                    vertical: c.vertical,
                },
                c.dt_s,
                c.accel_m_s2,
                factor,
            )
        })
        .collect();
    let metadata = RecordMetadata {
        format: Some(MotionFormat::Json),
        event: json.event,
        station: json.station,
        start_time: json.start_time,
        notes,
    };
    Ok(Record {
        metadata,
        components,
    })
}

/// A serde_json error as an error at its line, with the position moved out of the text.
fn json_error(e: &serde_json::Error, file: &str) -> InputError {
    let message = strip_position(&e.to_string()).to_owned();
    // An end of file inside an array reaches us re-wrapped as a data error.
    let eof = message.contains("EOF while parsing");
    let message = match e.classify() {
        _ if eof => format!("truncated JSON: {message}"),
        serde_json::error::Category::Data => format!("{message}; {LAYOUTS}"),
        _ => format!("invalid JSON: {message}"),
    };
    if e.line() == 0 {
        InputError::in_file(file, message)
    } else {
        InputError::at_line(file, e.line(), format!("column {}: {message}", e.column()))
    }
}

/// Drops serde_json's " at line L column C" suffix (the error carries the line itself).
fn strip_position(message: &str) -> &str {
    match message.rfind(" at line ") {
        Some(p) if message[p..].contains(" column ") => &message[..p],
        _ => message,
    }
}

fn from_list(
    list: Vec<JsonComponent>,
    dt_s: Option<f64>,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<Vec<Component>, InputError> {
    list.into_iter()
        .enumerate()
        .map(|(i, c)| {
            let name = c.name.unwrap_or_else(|| (i + 1).to_string());
            let from_name = orient::orientation(&name);
            let vertical = c.vertical.unwrap_or(from_name.vertical);
            let azimuth = c
                .azimuth_deg
                .or(from_name.azimuth_deg)
                .filter(|_| !vertical);
            if azimuth.is_some_and(|a| !a.is_finite()) {
                return Err(InputError::in_file(
                    file,
                    format!("components[{i}]: azimuth_deg must be finite"),
                ));
            }
            let dt = component_dt(
                c.dt_s.or(dt_s),
                options,
                file,
                notes,
                &format!("components[{i}]"),
            )?;
            check_samples(&c.accel, &format!("components[{i}].accel"), file)?;
            Ok(raw_component(
                name,
                azimuth.map(|a| a.rem_euclid(360.0)),
                vertical,
                dt,
                c.accel,
            ))
        })
        .collect()
}

fn from_axes(
    axes: [Option<Vec<f64>>; 3],
    dt_s: Option<f64>,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<Vec<Component>, InputError> {
    let mut out = Vec::new();
    for (name, values) in ["x", "y", "z"].into_iter().zip(axes) {
        let Some(values) = values else { continue };
        let dt = component_dt(dt_s, options, file, notes, name)?;
        check_samples(&values, name, file)?;
        out.push(raw_component(
            name.to_owned(),
            None,
            name == "z",
            dt,
            values,
        ));
    }
    Ok(out)
}

fn component_dt(
    stated: Option<f64>,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
    what: &str,
) -> Result<f64, InputError> {
    let stated = stated.map(|dt_s| StatedDt { dt_s, line: None });
    let mut local = Vec::new();
    let dt = resolve_dt(
        stated,
        options,
        file,
        &mut local,
        &format!("{what}: no dt; give \"dt_s\" or give the sample interval (dt)"),
    )?;
    super::add_notes(notes, local);
    Ok(dt)
}

fn check_samples(values: &[f64], what: &str, file: &str) -> Result<(), InputError> {
    if values.is_empty() {
        return Err(InputError::in_file(file, format!("{what} is empty")));
    }
    Ok(())
}

/// A component still in the file's units (converted once units are known).
fn raw_component(
    name: String,
    azimuth_deg: Option<f64>,
    vertical: bool,
    dt_s: f64,
    accel: Vec<f64>,
) -> Component {
    Component {
        name,
        azimuth_deg,
        vertical,
        dt_s,
        accel_m_s2: accel,
    }
}

/// An array of numbers whose errors say which element is wrong.
struct Samples(&'static str);

impl<'de> Visitor<'de> for Samples {
    type Value = Vec<f64>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of numbers for {:?}", self.0)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<f64>, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
        loop {
            match seq.next_element::<f64>() {
                Ok(Some(v)) => out.push(v),
                Ok(None) => return Ok(out),
                Err(e) => {
                    let inner = e.to_string();
                    return Err(de::Error::custom(format!(
                        "{}[{}]: {}",
                        self.0,
                        out.len(),
                        strip_position(&inner)
                    )));
                }
            }
        }
    }
}

fn accel<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    d.deserialize_seq(Samples("accel"))
}

fn axis_x<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    d.deserialize_seq(Samples("x")).map(Some)
}

fn axis_y<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    d.deserialize_seq(Samples("y")).map(Some)
}

fn axis_z<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    d.deserialize_seq(Samples("z")).map(Some)
}

/// The `components` array, whose errors say which component is wrong.
struct ComponentList;

impl<'de> Visitor<'de> for ComponentList {
    type Value = Vec<JsonComponent>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an array of components like {\"name\": \"NS\", \"accel\": [...]}")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<JsonComponent>, A::Error> {
        let mut out = Vec::new();
        loop {
            match seq.next_element::<JsonComponent>() {
                Ok(Some(c)) => out.push(c),
                Ok(None) => return Ok(out),
                Err(e) => {
                    let inner = e.to_string();
                    return Err(de::Error::custom(format!(
                        "components[{}]: {}",
                        out.len(),
                        strip_position(&inner)
                    )));
                }
            }
        }
    }
}

fn components<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<JsonComponent>>, D::Error> {
    d.deserialize_seq(ComponentList).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::AccelUnits;

    fn read(text: &str) -> Result<Record, InputError> {
        read_json(text, "t.json", &ReadOptions::default())
    }

    #[test]
    fn components_layout() {
        let r = read(
            r#"{"dt_s": 0.01, "units": "gal", "event": "Kobe", "station": "KJMA",
                "components": [{"name": "NS", "azimuth_deg": 0, "accel": [1, -2.5, 3e0]},
                               {"name": "UD", "accel": [0, 1, 2]}]}"#,
        )
        .unwrap();
        assert_eq!(r.components.len(), 2);
        assert_eq!(r.components[0].accel_m_s2, [0.01, -0.025, 0.03]);
        assert_eq!(r.components[0].azimuth_deg, Some(0.0));
        assert!(r.components[1].vertical);
        assert_eq!(r.metadata.station.as_deref(), Some("KJMA"));
    }

    #[test]
    fn axes_layout() {
        let r = read(r#"{"dt_s": 0.02, "units": "m/s^2", "x": [1, 2], "z": [3, 4]}"#).unwrap();
        let names: Vec<&str> = r.components.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["x", "z"]);
        assert!(r.components[1].vertical);
        assert_eq!(r.components[1].accel_m_s2, [3.0, 4.0]);
        let g = read(r#"{"dt_s": 0.02, "units": "g", "y": [1]}"#).unwrap();
        assert_eq!(g.components[0].accel_m_s2, [AccelUnits::G.to_m_s2()]);
    }

    #[test]
    fn errors_give_line_and_path() {
        let e = read("{\"dt_s\": 0.01, \"units\": \"g\",\n \"components\": [{\"accel\": [1]},\n {\"accel\": [1, \"x\"]}]}")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3") && e.contains("components[1]") && e.contains("accel[1]"),
            "{e}"
        );
        let e = read("{\"dt_s\": 0.01, \"units\": \"g\",\n \"x\": [1, 2,\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated JSON"), "{e}");
        let e = read(r#"{"dt_s": 0.01, "units": "g", "x": [1, null]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x[1]") && e.contains("null"), "{e}");
        let e = read(r#"{"dt_s": 0.01, "units": "g", "x": [1e999]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x[0]"), "{e}");
        let e = read(r#"{"dt_step": 0.01, "units": "g", "x": [1]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `dt_step`"), "{e}");
        let e = read(r#"{"dt_s": -0.01, "units": "g", "x": [1]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dt must be a positive"), "{e}");
        let e = read(r#"{"units": "g", "x": [1]}"#).unwrap_err().to_string();
        assert!(e.contains("no dt"), "{e}");
        let e = read(r#"{"dt_s": 0.01, "x": [1]}"#).unwrap_err().to_string();
        assert!(e.contains("give units"), "{e}");
        let e = read(r#"{"dt_s": 0.01, "units": "furlongs", "x": [1]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("furlongs"), "{e}");
        let e = read(r#"{"units": "g", "components": [{"dt_s": 0.01, "accel": [1]}, {"dt_s": 0.02, "accel": [1]}]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("different dt"), "{e}");
        let e = read(r#"{"dt_s": 0.01, "units": "g", "x": [], "components": []}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not both"), "{e}");
        let e = read(r#"{"dt_s": 0.01, "units": "g"}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no components"), "{e}");
    }
}
