//! Deck responses exported by finite-element programs: the accelerations of the deck
//! nodes that a vehicle feels, interpolated at its chainage.
//!
//! Four readers, all returning a [`DeckRecording`] in m/s^2 (or an [`InputError`] that
//! names the file, the line and the node):
//!
//! * [`read_node_table`]: the deck nodes and their chainages (CSV);
//! * [`read_opensees`]: raw output of OpenSees `Node` recorders, one or more files, with
//!   the column layout given explicitly or parsed from the recorder command;
//! * [`read_wide_csv`]: one CSV with a time column and `<node>_<x|y|z|rx>` columns;
//! * [`read_json`]: the JSON exchange format documented in [`json`] (written by
//!   [`write_json`]).
//!
//! Axes are those of the deck: X along the deck (increasing chainage), Y lateral, Z
//! vertical. Mapping a model's global axes onto these is the caller's job.

pub mod files;
pub mod json;
pub mod nodes;
pub mod opensees;
pub mod wide_csv;

pub use json::{read_json, write_json};
pub use nodes::{read_node_table, write_node_table};
pub use opensees::{
    read_opensees, OpenSeesFile, OpenSeesOptions, RecorderLayout, RecorderResponse,
};
pub use wide_csv::{read_wide_csv, WideCsvOptions};

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::InputError;

/// One deck node: its id as the FE model names it and its chainage along the deck axis [m].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct DeckNode {
    /// The node's id (tag) as the FE model and its output files name it.
    pub id: String,
    /// Distance along the deck axis from the deck's start [m].
    pub chainage_m: f64,
}

/// Whether recorded accelerations include the ground motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AccelReference {
    /// Inertial-frame accelerations: ground motion included (what a vehicle feels).
    Absolute,
    /// Accelerations relative to the (uniformly moving) ground: the ground motion must be
    /// added before a vehicle can use them.
    Relative,
}

/// A deck response as read: node-major-per-step arrays (value of step k, node j at
/// `k * n_nodes + j`), m/s^2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeckRecording {
    /// The deck nodes, in strictly increasing chainage.
    pub nodes: Vec<DeckNode>,
    /// Time step [s].
    pub dt_s: f64,
    /// Number of time steps (rows).
    pub n_steps: usize,
    /// Time of the first row [s] (OpenSees writes t = 0 first, or dt first).
    pub start_time_s: f64,
    /// Accelerations in X (along the deck), Y (lateral) and Z (vertical) [m/s^2]; a
    /// direction not supplied is all zeros and listed in `missing`.
    pub accel_m_s2: [Vec<f64>; 3],
    /// Axes (0 = X, 1 = Y, 2 = Z) that were not supplied.
    pub missing: Vec<usize>,
    /// Rotational acceleration of the deck about X (torsion) per step and node
    /// [rad/s^2], when supplied (OpenSees: dof 4 of an accel recorder).
    pub accel_rx_rad_s2: Option<Vec<f64>>,
    /// Whether the accelerations include the ground motion.
    pub reference: AccelReference,
    /// What the reader assumed or did, for the user to see.
    pub notes: Vec<String>,
}

impl DeckRecording {
    /// Number of deck nodes.
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Time of step `step` [s].
    pub fn time_s(&self, step: usize) -> f64 {
        self.start_time_s + step as f64 * self.dt_s
    }

    /// Acceleration along `axis` (0 = X, 1 = Y, 2 = Z) of node `node` at step `step` [m/s^2].
    ///
    /// Panics when an index is out of range, like slice indexing.
    pub fn accel(&self, axis: usize, step: usize, node: usize) -> f64 {
        assert!(node < self.nodes.len(), "node index {node} out of range");
        self.accel_m_s2[axis][step * self.nodes.len() + node]
    }
}

/// Axis names as they appear in messages.
const AXIS_NAMES: [&str; 3] = ["X", "Y", "Z"];

/// Significant digits assumed for a time column when nothing says otherwise: OpenSees'
/// default `-precision`, and the coarsest that common writers (`%g`) use.
const DEFAULT_TIME_DIGITS: u32 = 6;

/// The id under which nodes are matched across files. FE programs number nodes with
/// integers, so `"07"`, `"7"` and `"+7"` must all find node 7; anything else is compared
/// as written (trimmed).
fn canonical_id(id: &str) -> String {
    let t = id.trim();
    match t.parse::<i64>() {
        Ok(n) => n.to_string(),
        Err(_) => t.to_owned(),
    }
}

/// Checks a node list handed to a reader (normally straight from [`read_node_table`],
/// but callers may build their own) and indexes it by canonical id.
fn index_nodes(nodes: &[DeckNode], file: &str) -> Result<HashMap<String, usize>, InputError> {
    if nodes.is_empty() {
        return Err(InputError::in_file(
            file,
            "the node list is empty: give the deck nodes (node table) to read the file against",
        ));
    }
    let mut index = HashMap::with_capacity(nodes.len());
    for (j, n) in nodes.iter().enumerate() {
        if !n.chainage_m.is_finite() {
            return Err(InputError::in_file(
                file,
                format!("node list: node {} has a non-finite chainage", n.id),
            ));
        }
        if j > 0 && n.chainage_m <= nodes[j - 1].chainage_m {
            return Err(InputError::in_file(
                file,
                format!(
                    "node list: node {} (chainage {} m) follows node {} (chainage {} m): nodes must be in strictly increasing chainage (read_node_table sorts them)",
                    n.id,
                    n.chainage_m,
                    nodes[j - 1].id,
                    nodes[j - 1].chainage_m
                ),
            ));
        }
        if let Some(prev) = index.insert(canonical_id(&n.id), j) {
            return Err(InputError::in_file(
                file,
                format!(
                    "node list: node id {} appears twice (positions {} and {})",
                    n.id,
                    prev + 1,
                    j + 1
                ),
            ));
        }
    }
    Ok(index)
}

/// Lines of a text with their 1-based numbers, without allocating. Blank lines are
/// yielded too (callers skip them) so that numbering stays that of an editor.
struct Lines<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Self {
        // A UTF-8 byte-order mark is invisible in editors but would spoil the first token.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        Lines {
            text,
            pos: 0,
            line: 0,
        }
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a str);

    fn next(&mut self) -> Option<(usize, &'a str)> {
        if self.pos >= self.text.len() {
            return None;
        }
        let rest = &self.text.as_bytes()[self.pos..];
        let len = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        // Splitting at an ASCII byte always lands on a char boundary.
        let mut line = &self.text[self.pos..self.pos + len];
        if let Some(stripped) = line.strip_suffix('\r') {
            line = stripped;
        }
        self.pos += len + 1;
        self.line += 1;
        Some((self.line, line))
    }
}

/// Whitespace- (and, for `-fileCSV` output, comma-) separated tokens of one line.
struct Tokens<'a> {
    s: &'a str,
    i: usize,
}

impl<'a> Tokens<'a> {
    fn new(s: &'a str) -> Self {
        Tokens { s, i: 0 }
    }
}

fn is_separator(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b',' | b'\x0b' | b'\x0c')
}

impl<'a> Iterator for Tokens<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        let b = self.s.as_bytes();
        while self.i < b.len() && is_separator(b[self.i]) {
            self.i += 1;
        }
        if self.i >= b.len() {
            return None;
        }
        let start = self.i;
        while self.i < b.len() && !is_separator(b[self.i]) {
            self.i += 1;
        }
        Some(&self.s[start..self.i])
    }
}

/// Parses one numeric token, with the message every reader uses.
fn parse_number(tok: &str, file: &str, line: usize, column: usize) -> Result<f64, InputError> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(InputError::at_line(
            file,
            line,
            format!("column {column}: '{tok}' is not a finite number"),
        )),
        Err(_) => Err(InputError::at_line(
            file,
            line,
            format!("column {column}: '{}' is not a number", shorten(tok)),
        )),
    }
}

/// Keeps messages readable when a "token" is a whole line of garbage.
fn shorten(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_owned()
    } else {
        let head: String = s.chars().take(MAX).collect();
        format!("{head}...")
    }
}

/// The delimiter of a delimited text file, guessed from its header: commas, or the
/// semicolons and tabs that spreadsheets in some locales write instead.
fn guess_delimiter(header: &str) -> char {
    [',', ';', '\t']
        .into_iter()
        .find(|&d| header.contains(d))
        .unwrap_or(',')
}

/// Splits one delimited line into trimmed fields, honouring double quotes (`"a, b"`,
/// `""` for a quote) so that a support named `"pier, north"` stays one field.
fn split_fields(line: &str, delimiter: char) -> Result<Vec<std::borrow::Cow<'_, str>>, String> {
    use std::borrow::Cow;
    let mut fields = Vec::new();
    let mut rest = line;
    loop {
        let trimmed = rest.trim_start();
        if let Some(inner) = trimmed.strip_prefix('"') {
            let mut value = String::new();
            let mut chars = inner.char_indices();
            let after;
            loop {
                match chars.next() {
                    None => return Err("a quoted field is not closed".to_owned()),
                    Some((i, '"')) => {
                        if inner[i + 1..].starts_with('"') {
                            value.push('"');
                            chars.next();
                        } else {
                            after = &inner[i + 1..];
                            break;
                        }
                    }
                    Some((_, c)) => value.push(c),
                }
            }
            fields.push(Cow::Owned(value));
            let after = after.trim_start();
            match after.strip_prefix(delimiter) {
                Some(r) => rest = r,
                None if after.is_empty() => return Ok(fields),
                None => {
                    return Err(format!(
                        "unexpected text after a quoted field: '{}'",
                        shorten(after)
                    ))
                }
            }
        } else {
            match rest.find(delimiter) {
                Some(i) => {
                    fields.push(Cow::Borrowed(rest[..i].trim()));
                    rest = &rest[i + delimiter.len_utf8()..];
                }
                None => {
                    fields.push(Cow::Borrowed(rest.trim()));
                    return Ok(fields);
                }
            }
        }
    }
}

/// A uniform time base found in a file's time column.
#[derive(Debug, Clone, Copy)]
struct TimeBase {
    start: f64,
    dt: f64,
}

/// Half a unit in the last of `digits` significant digits of `t`: how far a printed
/// time may be from the true one.
fn print_tolerance(t: f64, digits: u32) -> f64 {
    if t == 0.0 {
        return 0.0;
    }
    let exponent = t.abs().log10().floor();
    0.5 * 10f64.powf(exponent - (f64::from(digits) - 1.0))
}

/// Checks that `times` (one per row, `lines` their line numbers) increase strictly with
/// a constant step and returns that step.
///
/// Uniform means within 1e-6 of the step, widened by what printing with `digits`
/// significant digits can do to the times involved: at 6 digits a time near 1000 s is
/// only known to 5e-3 s, and rejecting that would reject correct OpenSees output of long
/// analyses. Each step is compared with the first (so that a missing or repeated row is
/// reported at its own line), then each time with the straight line through the first
/// and last rows (so that a slow drift is caught too). The step returned is that line's
/// slope, which averages the print rounding out.
fn check_time_base(
    times: &[f64],
    lines: &[usize],
    file: &str,
    digits: u32,
) -> Result<TimeBase, InputError> {
    let n = times.len();
    if n < 2 {
        return Err(InputError::in_file(
            file,
            format!("{n} data row(s): at least 2 are needed to know the time step"),
        ));
    }
    let p = |t: f64| print_tolerance(t, digits) + 1e-12 * t.abs();
    let start = times[0];
    let first_step = times[1] - times[0];
    let first_tol = p(times[0]) + p(times[1]);
    for k in 1..n {
        let h = times[k] - times[k - 1];
        if h <= 0.0 {
            return Err(InputError::at_line(
                file,
                lines[k],
                format!(
                    "time {} is not after the previous row's {} (line {}): times must increase strictly",
                    times[k],
                    times[k - 1],
                    lines[k - 1]
                ),
            ));
        }
        let tol = 1e-6 * first_step.abs() + first_tol + p(times[k]) + p(times[k - 1]);
        if (h - first_step).abs() > tol {
            return Err(InputError::at_line(
                file,
                lines[k],
                format!(
                    "time {} is {} after the previous row's {} (line {}), but the first step is {}: the time step must be uniform (a row missing or repeated?)",
                    times[k],
                    h,
                    times[k - 1],
                    lines[k - 1],
                    first_step
                ),
            ));
        }
    }
    let dt = (times[n - 1] - start) / (n - 1) as f64;
    let end_tol = p(times[0]) + p(times[n - 1]) + 1e-6 * dt;
    for k in 1..n - 1 {
        let expected = start + k as f64 * dt;
        if (times[k] - expected).abs() > end_tol + p(times[k]) {
            return Err(InputError::at_line(
                file,
                lines[k],
                format!(
                    "time {} drifts from the uniform step: {} expected at this row from the first and last rows (step {dt})",
                    times[k], expected
                ),
            ));
        }
    }
    Ok(TimeBase { start, dt })
}

/// Puts nodes in increasing chainage, checking that no two share one. `lines` says where
/// each came from, for messages; `file` is the file being read.
fn sort_by_chainage(
    nodes: &mut [(DeckNode, usize)],
    file: &str,
    what: &str,
) -> Result<bool, InputError> {
    let sorted = nodes
        .windows(2)
        .all(|w| w[0].0.chainage_m < w[1].0.chainage_m);
    if !sorted {
        nodes.sort_by(|a, b| a.0.chainage_m.total_cmp(&b.0.chainage_m));
    }
    for w in nodes.windows(2) {
        if w[0].0.chainage_m == w[1].0.chainage_m {
            let (first, second) = if w[0].1 <= w[1].1 {
                (&w[0], &w[1])
            } else {
                (&w[1], &w[0])
            };
            return Err(InputError::at_line(
                file,
                second.1,
                format!(
                    "node {} has the same chainage ({} m) as node {} ({what} {}): chainages must be distinct",
                    second.0.id, second.0.chainage_m, first.0.id, first.1
                ),
            ));
        }
    }
    Ok(!sorted)
}

/// Multiplies accelerations into m/s^2 and says so.
fn apply_units(accel: &mut [Vec<f64>; 3], units: super::AccelUnits, notes: &mut Vec<String>) {
    let factor = units.to_m_s2();
    if factor != 1.0 {
        for a in accel.iter_mut() {
            a.iter_mut().for_each(|v| *v *= factor);
        }
        notes.push(format!(
            "accelerations converted from {units:?} to m/s^2 (x {factor})"
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_number_like_an_editor() {
        let v: Vec<_> = Lines::new("\u{feff}a\r\n\nb\n").collect();
        assert_eq!(v, vec![(1, "a"), (2, ""), (3, "b")]);
        let v: Vec<_> = Lines::new("a\nb").collect();
        assert_eq!(v, vec![(1, "a"), (2, "b")]);
    }

    #[test]
    fn tokens_split_on_blanks_and_commas() {
        let v: Vec<_> = Tokens::new("  0 \t1.5,-2e-3 ,").collect();
        assert_eq!(v, vec!["0", "1.5", "-2e-3"]);
        assert_eq!(Tokens::new("   ").count(), 0);
    }

    #[test]
    fn fields_honour_quotes_and_delimiters() {
        let f = split_fields(r#"1, "pier, ""north""" ,x"#, ',').unwrap();
        assert_eq!(f, vec!["1", "pier, \"north\"", "x"]);
        assert_eq!(split_fields("a;;b", ';').unwrap(), vec!["a", "", "b"]);
        assert!(split_fields("\"open", ',').is_err());
        assert!(split_fields("\"a\" b", ',').is_err());
        assert_eq!(guess_delimiter("a;b"), ';');
        assert_eq!(guess_delimiter("a"), ',');
    }

    #[test]
    fn canonical_ids_match_integer_spellings() {
        assert_eq!(canonical_id(" 007 "), "7");
        assert_eq!(canonical_id("+7"), "7");
        assert_eq!(canonical_id("n07"), "n07");
    }

    #[test]
    fn time_base_accepts_print_rounding_and_names_gaps() {
        // 6 significant digits cannot show 1000.005: the file says 1000.01 or 1000.
        let times = [999.995, 1000.0, 1000.01, 1000.01, 1000.02];
        let lines = [1, 2, 3, 4, 5];
        // Repeated 1000.01 is not an increase.
        let e = check_time_base(&times, &lines, "f", 6)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 4"), "{e}");
        let times = [999.995, 1000.0, 1000.0, 1000.01, 1000.02];
        assert!(check_time_base(&times, &lines, "f", 6).is_err());
        // dt = 0.0125 printed with 6 digits near 1000 s.
        let times = [1000.0, 1000.01, 1000.03, 1000.04, 1000.05];
        let tb = check_time_base(&times, &lines, "f", 6).unwrap();
        assert!((tb.dt - 0.0125).abs() < 1e-9);
        // A slow drift passes step by step but not as a whole.
        let drift: Vec<f64> = (0..2000)
            .map(|k| k as f64 * 0.01 * (1.0 + 2e-10 * k as f64))
            .collect();
        let dl: Vec<usize> = (1..=2000).collect();
        let e = check_time_base(&drift, &dl, "f", 17)
            .unwrap_err()
            .to_string();
        assert!(e.contains("drifts"), "{e}");
        let times = [0.0, 0.01, 0.02, 0.04, 0.05];
        let e = check_time_base(&times, &lines, "f", 6)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 4") && e.contains("uniform"), "{e}");
        let tb = check_time_base(&[0.0, 0.01, 0.02], &lines[..3], "f", 6).unwrap();
        assert!((tb.dt - 0.01).abs() < 1e-15);
        let e = check_time_base(&[0.0], &lines[..1], "f", 6)
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 2"), "{e}");
    }

    #[test]
    fn node_index_rejects_bad_lists() {
        let n = |id: &str, x: f64| DeckNode {
            id: id.into(),
            chainage_m: x,
        };
        assert!(index_nodes(&[], "f").is_err());
        let e = index_nodes(&[n("1", 0.0), n("2", 0.0)], "f")
            .unwrap_err()
            .to_string();
        assert!(e.contains("node 2") && e.contains("increasing"), "{e}");
        let e = index_nodes(&[n("1", 0.0), n("01", 1.0)], "f")
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
        assert_eq!(
            index_nodes(&[n("1", 0.0), n("b", 1.0)], "f").unwrap()["b"],
            1
        );
    }
}
