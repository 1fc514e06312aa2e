//! Deck responses as JSON: the exchange format for programs other than OpenSees.
//!
//! ```json
//! {
//!   "dt_s": 0.01,
//!   "start_time_s": 0.0,
//!   "reference": "absolute",
//!   "nodes": [{"id": "1", "chainage_m": 0.0}, {"id": 2, "chainage_m": 18.75}],
//!   "accel_m_s2": {
//!     "x": [[0.0618, 0.0618], [0.0488, 0.0489]],
//!     "y": [[0.0618, 0.0618], [0.0487, 0.0486]]
//!   },
//!   "accel_rx_rad_s2": [[0.0, 0.0], [1e-6, 2e-6]],
//!   "notes": ["from SAP2000 run 3"]
//! }
//! ```
//!
//! * `dt_s` (required, > 0) and `start_time_s` (optional, default 0): the time base [s].
//! * `reference` (required): `"absolute"` or `"relative"`.
//! * `nodes` (required): id (string or integer) and chainage [m] of each deck node; other
//!   keys of a node are ignored. Any order: nodes are sorted by chainage (a note says so)
//!   and the columns of every array follow them; two nodes at one chainage are an error.
//! * `accel_m_s2` (required): `x`, `y`, `z` (at least one), each an array of steps,
//!   each step an array with one value per node in the order of `nodes`, in m/s^2. An
//!   axis left out is missing (zeros). All arrays have the same number of steps.
//! * `accel_rx_rad_s2` (optional, may be `null`): rotation about X [rad], same shape.
//! * `notes` (optional): strings carried into [`DeckRecording::notes`].
//!
//! Other top-level keys are errors, so that a misspelt optional key is not silently
//! dropped. Errors give the JSON path (`$.accel_m_s2.y[12][3]`), or the line for
//! syntax errors. [`write_json`] writes this format.

use serde_json::{json, Map, Value};

use super::{canonical_id, AccelReference, DeckNode, DeckRecording};
use crate::input::InputError;

const KEYS: [&str; 7] = [
    "dt_s",
    "start_time_s",
    "reference",
    "nodes",
    "accel_m_s2",
    "accel_rx_rad_s2",
    "notes",
];
const AXES: [&str; 3] = ["x", "y", "z"];

/// Reads a deck recording in the JSON format of the module documentation.
pub fn read_json(text: &str, file: &str) -> Result<DeckRecording, InputError> {
    let value: Value = serde_json::from_str(text).map_err(|e| syntax_error(&e, file))?;
    let err = |path: &str, msg: String| InputError::in_file(file, format!("{path}: {msg}"));
    let Value::Object(top) = &value else {
        return Err(err(
            "$",
            format!("expected an object, found {}", kind(&value)),
        ));
    };
    if let Some(k) = top.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(err(
            &format!("$.{k}"),
            format!("unknown key (known: {})", KEYS.join(", ")),
        ));
    }
    let required = |key: &str| {
        top.get(key)
            .ok_or_else(|| err("$", format!("missing key '{key}'")))
    };

    let dt_s = number(required("dt_s")?, "$.dt_s", file)?;
    if dt_s <= 0.0 {
        return Err(err(
            "$.dt_s",
            format!("{dt_s}: the time step must be positive"),
        ));
    }
    let start_time_s = match top.get("start_time_s") {
        None | Some(Value::Null) => 0.0,
        Some(v) => number(v, "$.start_time_s", file)?,
    };
    let reference = match required("reference")? {
        Value::String(s) if s == "absolute" => AccelReference::Absolute,
        Value::String(s) if s == "relative" => AccelReference::Relative,
        v => {
            return Err(err(
                "$.reference",
                format!("expected \"absolute\" or \"relative\", found {}", show(v)),
            ))
        }
    };

    let mut notes = Vec::new();
    let (nodes, position) = read_nodes(required("nodes")?, file, &mut notes)?;
    let n_nodes = nodes.len();

    let Value::Object(accel_map) = required("accel_m_s2")? else {
        return Err(err(
            "$.accel_m_s2",
            "expected an object with keys x, y, z".to_owned(),
        ));
    };
    if let Some(k) = accel_map.keys().find(|k| !AXES.contains(&k.as_str())) {
        return Err(err(
            &format!("$.accel_m_s2.{k}"),
            "unknown axis (x, y or z)".to_owned(),
        ));
    }
    let mut n_steps: Option<(usize, String)> = None;
    let mut check_steps = |rows: usize, path: &str| -> Result<(), InputError> {
        match &n_steps {
            None => {
                if rows == 0 {
                    return Err(err(path, "no steps".to_owned()));
                }
                n_steps = Some((rows, path.to_owned()));
                Ok(())
            }
            Some((n, first)) if *n != rows => {
                Err(err(path, format!("{rows} steps, but {first} has {n}")))
            }
            Some(_) => Ok(()),
        }
    };
    let mut accel: [Option<Vec<f64>>; 3] = [None, None, None];
    for (axis, name) in AXES.iter().enumerate() {
        if let Some(v) = accel_map.get(*name) {
            let path = format!("$.accel_m_s2.{name}");
            let (rows, data) = matrix(v, &path, n_nodes, &position, file)?;
            check_steps(rows, &path)?;
            accel[axis] = Some(data);
        }
    }
    let accel_rx_rad_s2 = match top.get("accel_rx_rad_s2") {
        None | Some(Value::Null) => None,
        Some(v) => {
            let (rows, data) = matrix(v, "$.accel_rx_rad_s2", n_nodes, &position, file)?;
            check_steps(rows, "$.accel_rx_rad_s2")?;
            Some(data)
        }
    };
    let Some((n_steps, _)) = n_steps else {
        return Err(err("$.accel_m_s2", "no axis given (x, y or z)".to_owned()));
    };
    if accel.iter().all(Option::is_none) {
        return Err(err("$.accel_m_s2", "no axis given (x, y or z)".to_owned()));
    }
    let missing: Vec<usize> = (0..3).filter(|&a| accel[a].is_none()).collect();
    let accel_m_s2 = accel.map(|a| a.unwrap_or_else(|| vec![0.0; n_steps * n_nodes]));

    match top.get("notes") {
        None | Some(Value::Null) => {}
        Some(Value::Array(items)) => {
            for (i, item) in items.iter().enumerate() {
                match item {
                    Value::String(s) => notes.insert(i, s.clone()),
                    v => {
                        return Err(err(
                            &format!("$.notes[{i}]"),
                            format!("expected a string, found {}", kind(v)),
                        ))
                    }
                }
            }
        }
        Some(v) => {
            return Err(err(
                "$.notes",
                format!("expected an array of strings, found {}", kind(v)),
            ))
        }
    }

    Ok(DeckRecording {
        nodes,
        dt_s,
        n_steps,
        start_time_s,
        accel_m_s2,
        missing,
        accel_rx_rad_s2,
        reference,
        notes,
    })
}

/// Writes `recording` in the JSON format that [`read_json`] reads (missing axes left
/// out, so that they read back as missing).
pub fn write_json(recording: &DeckRecording) -> String {
    let n = recording.nodes.len().max(1);
    let steps = |data: &[f64]| Value::Array(data.chunks(n).map(|row| json!(row)).collect());
    let mut accel = Map::new();
    for (axis, name) in AXES.iter().enumerate() {
        if !recording.missing.contains(&axis) {
            accel.insert((*name).to_owned(), steps(&recording.accel_m_s2[axis]));
        }
    }
    let mut top = Map::new();
    top.insert("dt_s".into(), json!(recording.dt_s));
    top.insert("start_time_s".into(), json!(recording.start_time_s));
    top.insert("reference".into(), json!(recording.reference));
    top.insert(
        "nodes".into(),
        Value::Array(
            recording
                .nodes
                .iter()
                .map(|d| json!({"id": d.id, "chainage_m": d.chainage_m}))
                .collect(),
        ),
    );
    top.insert("accel_m_s2".into(), Value::Object(accel));
    if let Some(r) = &recording.accel_rx_rad_s2 {
        top.insert("accel_rx_rad_s2".into(), steps(r));
    }
    if !recording.notes.is_empty() {
        top.insert("notes".into(), json!(recording.notes));
    }
    Value::Object(top).to_string()
}

fn syntax_error(e: &serde_json::Error, file: &str) -> InputError {
    let text = e.to_string();
    // serde_json appends " at line L column C"; the line goes into the error itself.
    let message = match text.rfind(" at line ") {
        Some(i) => &text[..i],
        None => &text,
    };
    if e.line() > 0 {
        InputError::at_line(
            file,
            e.line(),
            format!("invalid JSON at column {}: {message}", e.column()),
        )
    } else {
        InputError::in_file(file, format!("invalid JSON: {message}"))
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn show(v: &Value) -> String {
    match v {
        Value::String(s) => format!("\"{}\"", super::shorten(s)),
        other => kind(other).to_owned(),
    }
}

fn number(v: &Value, path: &str, file: &str) -> Result<f64, InputError> {
    // JSON has no NaN or infinity, but huge literals overflow to infinity.
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(_) => Err(InputError::in_file(
            file,
            format!("{path}: not a finite number"),
        )),
        None => Err(InputError::in_file(
            file,
            format!("{path}: expected a number, found {}", show(v)),
        )),
    }
}

/// The nodes in increasing chainage, and for each node as listed its sorted position.
fn read_nodes(
    v: &Value,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<(Vec<DeckNode>, Vec<usize>), InputError> {
    let err = |path: &str, msg: String| InputError::in_file(file, format!("{path}: {msg}"));
    let Value::Array(items) = v else {
        return Err(err(
            "$.nodes",
            format!("expected an array, found {}", kind(v)),
        ));
    };
    if items.is_empty() {
        return Err(err("$.nodes", "no nodes".to_owned()));
    }
    let mut nodes = Vec::with_capacity(items.len());
    let mut seen = std::collections::HashMap::new();
    for (i, item) in items.iter().enumerate() {
        let path = format!("$.nodes[{i}]");
        let Value::Object(o) = item else {
            return Err(err(
                &path,
                format!(
                    "expected an object with id and chainage_m, found {}",
                    kind(item)
                ),
            ));
        };
        let id = match o.get("id") {
            Some(Value::String(s)) if !s.trim().is_empty() => s.trim().to_owned(),
            Some(Value::Number(n)) if n.is_i64() || n.is_u64() => n.to_string(),
            Some(v) => {
                return Err(err(
                    &format!("{path}.id"),
                    format!("expected a string or an integer, found {}", show(v)),
                ))
            }
            None => return Err(err(&path, "missing key 'id'".to_owned())),
        };
        let chainage_m = match o.get("chainage_m") {
            Some(v) => number(v, &format!("{path}.chainage_m"), file)?,
            None => return Err(err(&path, "missing key 'chainage_m'".to_owned())),
        };
        if let Some(first) = seen.insert(canonical_id(&id), i) {
            return Err(err(
                &path,
                format!("node id {id} is already used by $.nodes[{first}]"),
            ));
        }
        nodes.push(DeckNode { id, chainage_m });
    }
    let mut order: Vec<usize> = (0..nodes.len()).collect();
    order.sort_by(|&a, &b| nodes[a].chainage_m.total_cmp(&nodes[b].chainage_m));
    for w in order.windows(2) {
        if nodes[w[0]].chainage_m == nodes[w[1]].chainage_m {
            let (a, b) = (w[0].min(w[1]), w[0].max(w[1]));
            return Err(err(
                &format!("$.nodes[{b}]"),
                format!(
                    "same chainage ({} m) as $.nodes[{a}]: chainages must be distinct",
                    nodes[b].chainage_m
                ),
            ));
        }
    }
    let mut position = vec![0; nodes.len()];
    for (sorted, &listed) in order.iter().enumerate() {
        position[listed] = sorted;
    }
    if order.iter().enumerate().any(|(i, &o)| i != o) {
        notes.push("nodes sorted by chainage".to_owned());
    }
    let sorted = order.iter().map(|&i| nodes[i].clone()).collect();
    Ok((sorted, position))
}

/// Reads an array of steps of `n` values each, placing value `j` of a step at node
/// `position[j]`.
fn matrix(
    v: &Value,
    path: &str,
    n: usize,
    position: &[usize],
    file: &str,
) -> Result<(usize, Vec<f64>), InputError> {
    let err = |path: &str, msg: String| InputError::in_file(file, format!("{path}: {msg}"));
    let Value::Array(rows) = v else {
        return Err(err(
            path,
            format!("expected an array of steps, found {}", kind(v)),
        ));
    };
    let mut data = vec![0.0; rows.len() * n];
    for (k, row) in rows.iter().enumerate() {
        let Value::Array(values) = row else {
            return Err(err(
                &format!("{path}[{k}]"),
                format!("expected an array of {n} node values, found {}", kind(row)),
            ));
        };
        if values.len() != n {
            return Err(err(
                &format!("{path}[{k}]"),
                format!("{} values, but there are {n} nodes", values.len()),
            ));
        }
        for (j, x) in values.iter().enumerate() {
            let Some(x) = x.as_f64().filter(|x| x.is_finite()) else {
                return Err(err(
                    &format!("{path}[{k}][{j}]"),
                    format!("expected a finite number, found {}", show(x)),
                ));
            };
            data[k * n + position[j]] = x;
        }
    }
    Ok((rows.len(), data))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        read_json(text, "deck.json").unwrap_err().to_string()
    }

    const SAMPLE: &str = r#"{
        "dt_s": 0.01, "reference": "absolute",
        "nodes": [{"id": "b", "chainage_m": 10.0}, {"id": 1, "chainage_m": 0.0, "support": "E1"}],
        "accel_m_s2": {"y": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]},
        "accel_rx_rad_s2": [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]],
        "notes": ["from a test"]
    }"#;

    #[test]
    fn reads_and_sorts_nodes_with_their_columns() {
        let r = read_json(SAMPLE, "deck.json").unwrap();
        assert_eq!(
            r.nodes[0],
            DeckNode {
                id: "1".into(),
                chainage_m: 0.0
            }
        );
        assert_eq!((r.n_steps, r.dt_s, r.start_time_s), (3, 0.01, 0.0));
        assert_eq!(&r.accel_m_s2[1][..], &[2.0, 1.0, 4.0, 3.0, 6.0, 5.0]);
        assert_eq!(
            r.accel_rx_rad_s2.as_deref(),
            Some(&[0.2, 0.1, 0.4, 0.3, 0.6, 0.5][..])
        );
        assert_eq!(r.missing, vec![0, 2]);
        assert_eq!(r.accel_m_s2[0], vec![0.0; 6]);
        assert_eq!(
            r.notes,
            vec![
                "from a test".to_string(),
                "nodes sorted by chainage".to_string()
            ]
        );
    }

    #[test]
    fn round_trips_through_write_json() {
        let mut r = read_json(SAMPLE, "deck.json").unwrap();
        r.notes.clear();
        r.start_time_s = 0.5;
        let back = read_json(&write_json(&r), "again.json").unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn errors_give_the_json_path() {
        let base = |replace: &str, with: &str| SAMPLE.replace(replace, with);
        let cases: Vec<(String, &[&str])> = vec![
            (
                "{\"dt_s\": 0.01,\n \"nodes\": [}".into(),
                &["line 2", "invalid JSON"],
            ),
            ("".into(), &["invalid JSON"]),
            ("[1]".into(), &["$: expected an object"]),
            (base("\"notes\"", "\"note\""), &["$.note: unknown key"]),
            (base("\"dt_s\": 0.01,", ""), &["missing key 'dt_s'"]),
            (base("0.01", "-1"), &["$.dt_s", "positive"]),
            (
                base("0.01", "\"x\""),
                &["$.dt_s: expected a number, found \"x\""],
            ),
            (base("\"absolute\"", "\"abs\""), &["$.reference", "\"abs\""]),
            (
                base("[[1.0, 2.0], [3.0, 4.0]", "[[1.0, 2.0], [3.0, \"a\"]"),
                &["$.accel_m_s2.y[1][1]", "found \"a\""],
            ),
            (
                base("[3.0, 4.0]", "[3.0]"),
                &["$.accel_m_s2.y[1]: 1 values, but there are 2 nodes"],
            ),
            (
                base("[5.0, 6.0]", "5.0"),
                &["$.accel_m_s2.y[2]", "a number"],
            ),
            (
                base(", [0.5, 0.6]]", "]"),
                &["$.accel_rx_rad_s2: 2 steps, but $.accel_m_s2.y has 3"],
            ),
            (base("\"y\":", "\"w\":"), &["$.accel_m_s2.w: unknown axis"]),
            (
                base("\"y\": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]", ""),
                &["$.accel_m_s2: no axis"],
            ),
            (
                base("\"y\": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]", "\"y\": []"),
                &["$.accel_m_s2.y: no steps"],
            ),
            (
                base("\"id\": 1,", "\"id\": \"b\","),
                &["$.nodes[1]", "already used by $.nodes[0]"],
            ),
            (
                base("\"chainage_m\": 0.0", "\"chainage_m\": 10"),
                &["$.nodes[1]", "same chainage", "$.nodes[0]"],
            ),
            (
                base("\"id\": 1,", "\"id\": 1.5,"),
                &["$.nodes[1].id", "a number"],
            ),
            (base("\"id\": 1,", ""), &["$.nodes[1]: missing key 'id'"]),
            (
                base(", \"chainage_m\": 0.0", ""),
                &["$.nodes[1]: missing key 'chainage_m'"],
            ),
            (
                base("{\"id\": \"b\", \"chainage_m\": 10.0}, ", "3, "),
                &["$.nodes[0]: expected an object"],
            ),
            (
                base("\"from a test\"", "7"),
                &["$.notes[0]: expected a string"],
            ),
            (base("0.01", "1e999"), &["line 2", "invalid JSON"]),
        ];
        for (text, wants) in cases {
            let e = err(&text);
            assert!(e.starts_with("deck.json"), "{e}");
            for w in wants {
                assert!(e.contains(w), "'{w}' not in: {e}");
            }
        }
    }

    #[test]
    fn prefixes_and_garbage_do_not_panic() {
        for cut in 0..SAMPLE.len() {
            if SAMPLE.is_char_boundary(cut) {
                let _ = read_json(&SAMPLE[..cut], "deck.json");
            }
        }
        let alphabet = br#"{}[]:,"0.1e-nulltrue dt_s nodes accel_m_s2 x id chainage_m"#;
        let mut seed = 12345u64;
        for _ in 0..300 {
            let bytes: Vec<u8> = (0..120)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    alphabet[(seed >> 33) as usize % alphabet.len()]
                })
                .collect();
            let _ = read_json(&String::from_utf8_lossy(&bytes), "g.json");
        }
    }
}
