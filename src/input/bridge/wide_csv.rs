//! Deck responses as one wide CSV: a time column and one column per node and direction.
//!
//! ```text
//! time,n01_x,n01_y,n01_z,n02_x,n02_y,n02_z,...
//! 0.00,0.0618,0.0618,0.0412,...
//! ```
//!
//! * The time column is called `time`, `t` or `time_s` (any case) and may be anywhere.
//! * Every other column is `<node_id>_<dir>`, `dir` one of `x`, `y`, `z` (accelerations,
//!   in [`WideCsvOptions::units`], m/s^2 by default) or `rx` (rotation about X [rad]);
//!   the id is what precedes the last `_`, so `node_12_z` is node `node_12`. Ids are
//!   matched to the node table like the other readers do (`07` finds node 7).
//! * A direction with no column at all is missing (zeros); a table node lacking a
//!   direction that other nodes have is an error, and so is a table node with no column.
//!   Columns of nodes not in the table are ignored with a note.
//! * Commas, or semicolons or tabs (guessed from the header); double quotes allowed.
//!   Blank lines and `#` lines before the header are skipped.

use serde::{Deserialize, Serialize};

use super::{
    apply_units, canonical_id, check_time_base, guess_delimiter, index_nodes, parse_number,
    split_fields, AccelReference, DeckNode, DeckRecording, Lines, AXIS_NAMES, DEFAULT_TIME_DIGITS,
};
use crate::input::{AccelUnits, InputError};

/// What the caller knows that a wide CSV does not say.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WideCsvOptions {
    /// Whether the accelerations include the ground motion (nothing in a CSV says).
    pub reference: AccelReference,
    /// Units of the accelerations; m/s^2 when not given.
    pub units: Option<AccelUnits>,
}

impl WideCsvOptions {
    /// Options for accelerations in m/s^2 with the given reference.
    pub fn new(reference: AccelReference) -> WideCsvOptions {
        WideCsvOptions {
            reference,
            units: None,
        }
    }
}

const TIME_NAMES: [&str; 3] = ["time", "t", "time_s"];
const DIR_NAMES: [&str; 4] = ["x", "y", "z", "rx"];

/// Reads a wide CSV (see the module documentation) against the deck's node table.
///
/// Errors name the line and column: no time column, a column that is neither time nor
/// `<node>_<dir>`, a column given twice, a table node missing a direction or all
/// columns, a row with the wrong number of fields, an empty or non-numeric value,
/// times not increasing or not uniform.
pub fn read_wide_csv(
    text: &str,
    file: &str,
    nodes: &[DeckNode],
    options: &WideCsvOptions,
) -> Result<DeckRecording, InputError> {
    let index = index_nodes(nodes, file)?;
    let n_nodes = nodes.len();
    let mut lines = Lines::new(text);
    let (header_line, header) = loop {
        match lines.next() {
            None => {
                return Err(InputError::in_file(
                    file,
                    "empty file: expected a header such as time,1_x,1_y",
                ))
            }
            Some((_, l)) if l.trim().is_empty() || l.trim_start().starts_with('#') => continue,
            Some(h) => break h,
        }
    };
    let delimiter = guess_delimiter(header);
    let names = split_fields(header, delimiter)
        .map_err(|e| InputError::at_line(file, header_line, format!("header: {e}")))?;

    // Per column: None = ignored, Some((slot, node)); slot 0-2 X Y Z, 3 rotation.
    let mut targets: Vec<Option<(usize, usize)>> = Vec::with_capacity(names.len());
    let mut time_col = None;
    let mut column_of: Vec<[Option<usize>; 4]> = vec![[None; 4]; n_nodes];
    let mut ignored = Vec::new();
    for (c, name) in names.iter().enumerate() {
        let lower = name.trim().to_ascii_lowercase();
        if TIME_NAMES.contains(&lower.as_str()) {
            if let Some(prev) = time_col {
                return Err(InputError::at_line(
                    file,
                    header_line,
                    format!("columns {} and {} are both time", prev + 1, c + 1),
                ));
            }
            time_col = Some(c);
            targets.push(None);
            continue;
        }
        let parsed = lower
            .rsplit_once('_')
            .and_then(|(id, dir)| {
                DIR_NAMES
                    .iter()
                    .position(|d| *d == dir)
                    .map(|s| (&name.trim()[..id.len()], s))
            })
            .filter(|(id, _)| !id.trim().is_empty());
        let Some((id, slot)) = parsed else {
            return Err(InputError::at_line(
                file,
                header_line,
                format!(
                    "column {} '{}' is neither time (time, t, time_s) nor <node id>_<x|y|z|rx>",
                    c + 1,
                    super::shorten(name)
                ),
            ));
        };
        match index.get(&canonical_id(id)) {
            Some(&j) => {
                if let Some(prev) = column_of[j][slot] {
                    return Err(InputError::at_line(
                        file,
                        header_line,
                        format!(
                            "columns {} and {} both hold node {} {}",
                            prev + 1,
                            c + 1,
                            nodes[j].id,
                            DIR_NAMES[slot]
                        ),
                    ));
                }
                column_of[j][slot] = Some(c);
                targets.push(Some((slot, j)));
            }
            None => {
                ignored.push(name.trim().to_owned());
                targets.push(None);
            }
        }
    }
    let Some(time_col) = time_col else {
        return Err(InputError::at_line(
            file,
            header_line,
            format!(
                "no time column (time, t or time_s) in the header '{}'",
                super::shorten(header.trim())
            ),
        ));
    };
    let present: Vec<usize> = (0..4)
        .filter(|&s| column_of.iter().any(|c| c[s].is_some()))
        .collect();
    if !present.iter().any(|&s| s < 3) {
        return Err(InputError::at_line(
            file,
            header_line,
            "no acceleration column (<node>_x, _y or _z) of a table node",
        ));
    }
    for (j, cols) in column_of.iter().enumerate() {
        let lacking: Vec<&str> = present
            .iter()
            .filter(|&&s| cols[s].is_none())
            .map(|&s| DIR_NAMES[s])
            .collect();
        if lacking.is_empty() {
            continue;
        }
        let has: Vec<&str> = present
            .iter()
            .filter(|&&s| cols[s].is_some())
            .map(|&s| DIR_NAMES[s])
            .collect();
        let message = if has.is_empty() {
            format!(
                "node {} of the node table has no column (expected {}_{})",
                nodes[j].id,
                nodes[j].id,
                lacking.join(", _")
            )
        } else {
            format!(
                "node {} has columns for {} but not for {}, which other nodes have",
                nodes[j].id,
                has.join(", "),
                lacking.join(", ")
            )
        };
        return Err(InputError::at_line(file, header_line, message));
    }

    let mut data: [Vec<f64>; 4] = Default::default();
    let mut times = Vec::new();
    let mut row_lines = Vec::new();
    let n_cols = names.len();
    for (line_no, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        for &s in &present {
            data[s].resize(data[s].len() + n_nodes, 0.0);
        }
        let base = times.len() * n_nodes;
        let mut count = 0;
        for (c, raw) in line.split(delimiter).enumerate() {
            count += 1;
            if c >= n_cols {
                continue;
            }
            let target = targets[c];
            if c != time_col && target.is_none() {
                continue;
            }
            let field = raw.trim();
            let field = field
                .strip_prefix('"')
                .and_then(|f| f.strip_suffix('"'))
                .unwrap_or(field)
                .trim();
            if field.is_empty() {
                return Err(InputError::at_line(
                    file,
                    line_no,
                    format!("column {} ({}): empty value", c + 1, names[c].trim()),
                ));
            }
            let v = parse_number(field, file, line_no, c + 1)?;
            match target {
                Some((s, j)) => data[s][base + j] = v,
                None => times.push(v),
            }
        }
        if count != n_cols {
            return Err(InputError::at_line(
                file,
                line_no,
                format!("{count} fields, but the header has {n_cols}"),
            ));
        }
        row_lines.push(line_no);
    }
    if times.is_empty() {
        return Err(InputError::in_file(file, "no data rows after the header"));
    }
    let tb = check_time_base(&times, &row_lines, file, DEFAULT_TIME_DIGITS)?;

    let mut notes = Vec::new();
    if !ignored.is_empty() {
        let shown: Vec<&str> = ignored.iter().take(8).map(String::as_str).collect();
        notes.push(format!(
            "{} column(s) of nodes not in the node table are ignored: {}{}",
            ignored.len(),
            shown.join(", "),
            if ignored.len() > 8 { ", ..." } else { "" }
        ));
    }
    let n_steps = times.len();
    let [x, y, z, rot] = data;
    let mut accel = [x, y, z];
    let mut missing = Vec::new();
    for (axis, a) in accel.iter_mut().enumerate() {
        if a.is_empty() {
            a.resize(n_steps * n_nodes, 0.0);
            missing.push(axis);
        }
    }
    if !missing.is_empty() {
        let m: Vec<&str> = missing.iter().map(|&a| AXIS_NAMES[a]).collect();
        notes.push(format!("no accelerations in {}: set to zero", m.join(", ")));
    }
    apply_units(
        &mut accel,
        options.units.unwrap_or(AccelUnits::MPerS2),
        &mut notes,
    );
    Ok(DeckRecording {
        nodes: nodes.to_vec(),
        dt_s: tb.dt,
        n_steps,
        start_time_s: tb.start,
        accel_m_s2: accel,
        missing,
        accel_rx_rad_s2: if rot.is_empty() { None } else { Some(rot) },
        reference: options.reference,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nodes() -> Vec<DeckNode> {
        ["n01", "2", "node_3"]
            .iter()
            .enumerate()
            .map(|(i, id)| DeckNode {
                id: id.to_string(),
                chainage_m: 10.0 * i as f64,
            })
            .collect()
    }

    fn read(text: &str) -> Result<DeckRecording, InputError> {
        read_wide_csv(
            text,
            "deck.csv",
            &nodes(),
            &WideCsvOptions::new(AccelReference::Relative),
        )
    }

    fn err(text: &str) -> String {
        read(text).unwrap_err().to_string()
    }

    #[test]
    fn reads_columns_by_name() {
        let text = "# exported\nn01_y,TIME,02_y,node_3_Y,node_3_rx,n01_rx,2_rx,99_y\n1,0.0,2,3,0.3,0.1,0.2,9\n\n4,0.5,5,6,0.6,0.4,0.5,9\n";
        let r = read(text).unwrap();
        assert_eq!((r.n_steps, r.dt_s, r.start_time_s), (2, 0.5, 0.0));
        assert_eq!(&r.accel_m_s2[1][..], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(r.missing, vec![0, 2]);
        assert_eq!(
            r.accel_rx_rad_s2.as_deref(),
            Some(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6][..])
        );
        assert_eq!(r.reference, AccelReference::Relative);
        assert!(r.notes.iter().any(|n| n.contains("99_y")), "{:?}", r.notes);
        let opts = WideCsvOptions {
            reference: AccelReference::Absolute,
            units: Some(AccelUnits::Gal),
        };
        let r = read_wide_csv(
            "t;n01_z;2_z;node_3_z\n0;100;200;300\n0.01;1;2;3\n",
            "d.csv",
            &nodes(),
            &opts,
        )
        .unwrap();
        assert_eq!(&r.accel_m_s2[2][..3], &[1.0, 2.0, 3.0]);
    }

    #[test]
    fn errors_name_line_column_and_node() {
        let h = "time,n01_x,2_x,node_3_x\n";
        let cases: Vec<(String, &[&str])> = vec![
            ("".into(), &["empty file"]),
            (
                "n01_x,2_x,node_3_x\n1,2,3\n".into(),
                &["line 1", "no time column"],
            ),
            (
                "time,n01_x,2_x,node_3_x,speed\n".into(),
                &["line 1", "column 5 'speed'"],
            ),
            ("time,n01_q,2_x,node_3_x\n".into(), &["column 2 'n01_q'"]),
            ("time,_x,2_x,node_3_x\n".into(), &["column 2 '_x'"]),
            ("time,t\n".into(), &["columns 1 and 2 are both time"]),
            (
                "time,n01_x,2_x,node_3_x,02_x\n".into(),
                &["columns 3 and 5 both hold node 2 x"],
            ),
            (
                "time,n01_x,2_x\n0,1,2\n".into(),
                &["line 1", "node node_3 of the node table has no column"],
            ),
            (
                "time,n01_x,2_x,node_3_x,n01_y,2_y\n".into(),
                &["node node_3 has columns for x but not for y"],
            ),
            (
                "time,n01_rx,2_rx,node_3_rx\n".into(),
                &["no acceleration column"],
            ),
            (
                format!("{h}0,1,2,3\n0.1,1,2\n"),
                &["line 3", "3 fields, but the header has 4"],
            ),
            (
                format!("{h}0,1,2,3\n0.1,1,2,3,4\n"),
                &["line 3", "5 fields"],
            ),
            (format!("{h}0,1,,3\n"), &["line 2", "column 3 (2_x): empty"]),
            (format!("{h}0,1,abc,3\n"), &["line 2", "column 3", "'abc'"]),
            (format!("{h}0,1,2,inf\n"), &["line 2", "column 4", "finite"]),
            (format!("{h}0,1,2,3\n0,1,2,3\n"), &["line 3", "increase"]),
            (
                format!("{h}0,1,2,3\n0.1,1,2,3\n0.3,1,2,3\n"),
                &["line 4", "uniform"],
            ),
            (format!("{h}0,1,2,3\n"), &["at least 2"]),
            (h.to_string(), &["no data rows"]),
            ("time,\"n01_x\n".into(), &["line 1", "quoted"]),
        ];
        for (text, wants) in cases {
            let e = err(&text);
            assert!(e.starts_with("deck.csv"), "{e}");
            for w in wants {
                assert!(e.contains(w), "{text:?}: '{w}' not in: {e}");
            }
        }
    }

    #[test]
    fn prefixes_and_garbage_do_not_panic() {
        let mut text = String::from("time,n01_x,2_x,node_3_x,n01_rx,2_rx,node_3_rx\n");
        for k in 0..50 {
            text.push_str(&format!(
                "{},{},-{}e-3,{},0,0,0\n",
                k as f64 * 0.01,
                k,
                k,
                0.5 * k as f64
            ));
        }
        for cut in 0..text.len() {
            let _ = read(&text[..cut]);
        }
        let alphabet = b"time,n01_x2_,;\"\n0.1e-";
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..300 {
            let bytes: Vec<u8> = (0..200)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    alphabet[(seed >> 33) as usize % alphabet.len()]
                })
                .collect();
            let _ = read(&String::from_utf8_lossy(&bytes));
        }
    }
}
