//! Output of OpenSees `Node` recorders (`-file` or `-fileCSV` text).
//!
//! # What the files hold
//!
//! No header; one row per recorded step; values separated by blanks (`-file`) or commas
//! (`-fileCSV`). With `-time` the first value is the domain time. Then, for each node of
//! the recorder's node list **in the order given** (`-node 5 3 9` writes 5, 3, 9), the
//! requested dofs in the order given: the columns are **node-major**
//! (node1 dof1, node1 dof2, ..., node2 dof1, ...). This is `NodeRecorder::record()` in
//! OpenSees (`SRC/recorder/NodeRecorder.cpp`: `cnt = i*numDOF + timeOffset`, then one
//! value per dof), which also means that a listed node missing from the model is left
//! out of the file without a gap (`initialize()` keeps only the nodes the domain has).
//!
//! `-timeSeries` takes one series tag per dof (`TclRecorderCommands.cpp`); the recorder
//! adds that series' value to the dof's response, which is how absolute accelerations
//! are recorded under `UniformExcitation` (relative otherwise). With fewer tags than
//! dofs OpenSees ignores the option; tag 0 or -1 means "no series" for that dof. The
//! reader follows the same rules.
//!
//! # Which dofs are used
//!
//! Dofs 1, 2, 3 of an `accel` recorder are the deck's X, Y, Z accelerations; dof 4 is its
//! rotational acceleration about X, the torsion ([`DeckRecording::accel_rx_rad_s2`]).
//! Other columns (dofs 5-6, anything of a `disp` recorder) are skipped with a note. Nodes recorded but absent from the node table are skipped with a
//! note; every table node must have its columns in every file.
//!
//! # Accelerations: absolute or relative
//!
//! [`OpenSeesOptions::reference`] says what the files hold. When it is not given, a
//! recorder line with `-timeSeries` on some translational dof makes the recording
//! absolute; with no such evidence the reader asks for it (relative under
//! `UniformExcitation`, but absolute under `MultipleSupport`, so it cannot be guessed).
//! The caller saying *relative* while a recorder line adds a series is an error: the
//! ground motion would be added twice downstream. The caller (or the evidence) saying
//! *absolute* while some file has no series is accepted with a note, because that is
//! right in a direction without ground motion (X and Z of the shared `run_Y`) and under
//! multi-support excitation.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::{
    apply_units, canonical_id, check_time_base, index_nodes, parse_number, print_tolerance,
    AccelReference, DeckNode, DeckRecording, Lines, TimeBase, Tokens, AXIS_NAMES,
    DEFAULT_TIME_DIGITS,
};
use crate::input::{AccelUnits, InputError};

/// The response a `Node` recorder wrote (its last argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecorderResponse {
    /// `accel`: dofs 1-3 are read as accelerations.
    Accel,
    /// `disp`: recognised so the message can say why nothing is read from it.
    Disp,
}

/// The layout of one recorder file's columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecorderLayout {
    /// Node ids in column order (the recorder's `-node` list).
    pub node_order: Vec<String>,
    /// Dofs per node in column order: 1 = X, 2 = Y, 3 = Z, 4 = rotation about X, 5, 6.
    pub dofs: Vec<u8>,
    /// Whether the first column is time (`-time`).
    pub time_column: bool,
    /// What was recorded.
    pub response: RecorderResponse,
    /// The `-timeSeries` tags, one per dof, when the recorder had the option; `None`
    /// when it had not (or, for an explicit layout, when the caller does not say).
    pub time_series: Option<Vec<i64>>,
    /// Whether this layout was parsed from a recorder command, so that a missing
    /// `-timeSeries` is known to be missing rather than unknown.
    pub from_command: bool,
    /// The `-file` argument of the recorder command, when parsed.
    pub output_file: Option<String>,
    /// Significant digits the values were printed with (`-precision`, default 6); it
    /// sets how much rounding the time-step check tolerates.
    pub precision: u32,
}

impl RecorderLayout {
    /// An explicit layout: an `accel` recorder of `dofs` at `node_order`, without
    /// `-timeSeries` information and printed with 6 digits. Change the fields for
    /// anything else.
    pub fn explicit(node_order: Vec<String>, dofs: Vec<u8>, time_column: bool) -> RecorderLayout {
        RecorderLayout {
            node_order,
            dofs,
            time_column,
            response: RecorderResponse::Accel,
            time_series: None,
            from_command: false,
            output_file: None,
            precision: DEFAULT_TIME_DIGITS,
        }
    }

    /// Parses a recorder command, Tcl (`recorder Node -file f.out -time -timeSeries 12
    /// -node 1 2 3 -dof 2 accel`, also `-nodeRange 1 91`) or Python
    /// (`ops.recorder('Node', '-file', 'f.out', '-time', '-node', *range(1, 92), '-dof',
    /// 2, 'accel')`). Errors are reported against `file`.
    pub fn from_command(command: &str, file: &str) -> Result<RecorderLayout, InputError> {
        Self::from_command_with(command, &HashMap::new(), file)
    }

    /// Like [`RecorderLayout::from_command`], resolving variables: Tcl `$nodes` or
    /// `{*}$nodes` and Python `*nodes` or `nodes` expand to `variables["nodes"]`.
    pub fn from_command_with(
        command: &str,
        variables: &HashMap<String, Vec<String>>,
        file: &str,
    ) -> Result<RecorderLayout, InputError> {
        let words = if is_python(command) {
            python_words(command, variables)
        } else {
            tcl_words(command, variables)
        };
        words
            .and_then(|w| parse_recorder_words(&w))
            .map_err(|e| InputError::in_file(file, format!("recorder command: {e}")))
    }

    /// Whether dof `j` (index into `dofs`) is recorded absolute: `Some(true)` when a
    /// series is added, `Some(false)` when known not to be, `None` when unknown.
    fn dof_absolute(&self, j: usize) -> Option<bool> {
        match &self.time_series {
            Some(tags) if tags.len() >= self.dofs.len() => Some(tags[j] != 0 && tags[j] != -1),
            // OpenSees drops the option when there are fewer tags than dofs.
            Some(_) => Some(false),
            None if self.from_command => Some(false),
            None => None,
        }
    }
}

/// One recorder output file with its layout.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenSeesFile<'a> {
    /// The file's contents.
    pub text: &'a str,
    /// Its name, for messages.
    pub file: &'a str,
    /// What its columns hold.
    pub layout: RecorderLayout,
}

impl<'a> OpenSeesFile<'a> {
    /// A file whose layout is given explicitly.
    pub fn new(text: &'a str, file: &'a str, layout: RecorderLayout) -> OpenSeesFile<'a> {
        OpenSeesFile { text, file, layout }
    }

    /// A file whose layout comes from the recorder command that wrote it.
    pub fn from_command(
        text: &'a str,
        file: &'a str,
        command: &str,
    ) -> Result<OpenSeesFile<'a>, InputError> {
        Ok(OpenSeesFile {
            text,
            file,
            layout: RecorderLayout::from_command(command, file)?,
        })
    }
}

/// What the caller knows that recorder files do not say.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OpenSeesOptions {
    /// Whether the accelerations include the ground motion; see the module documentation
    /// for what happens when not given.
    pub reference: Option<AccelReference>,
    /// Units of the accelerations; m/s^2 when not given (the torsion is always rad/s^2).
    pub units: Option<AccelUnits>,
    /// Time step [s] for files without a time column; checked against it otherwise.
    pub dt_s: Option<f64>,
    /// Time of the first row [s] for files without a time column (0 when not given);
    /// checked against it otherwise.
    pub start_time_s: Option<f64>,
}

/// Where a column's values go.
#[derive(Debug, Clone, Copy)]
enum Target {
    /// Output slot (0-2 accelerations X, Y, Z; 3 rotational acceleration about X) and node index.
    Slot(u8, u32),
    Skip,
}

/// One file as parsed.
struct Parsed {
    rows: usize,
    time: Option<TimeBase>,
    /// Line of the first data row, for messages comparing files.
    first_line: usize,
}

/// Reads OpenSees Node recorder files into one deck recording.
///
/// Each file brings the directions its layout names (see the module documentation);
/// a direction no file brings is zeros and listed in `missing`. All files must share one
/// time base. Errors name the file, the line and column or the node: a table node
/// without a column, a row with the wrong number of values, a non-numeric or non-finite
/// value, times not increasing or not uniform, files that differ in rows, start or step,
/// a direction given twice, an empty file.
pub fn read_opensees(
    files: &[OpenSeesFile<'_>],
    nodes: &[DeckNode],
    options: &OpenSeesOptions,
) -> Result<DeckRecording, InputError> {
    let Some(first) = files.first() else {
        return Err(InputError::in_file(
            "OpenSees recorder files",
            "no files given",
        ));
    };
    let index = index_nodes(nodes, first.file)?;
    let n_nodes = nodes.len();
    let mut notes = Vec::new();
    let mut supplied_by: [Option<&str>; 4] = [None; 4];
    let mut outputs: [Option<Vec<f64>>; 4] = [None, None, None, None];
    let mut parsed: Vec<(&OpenSeesFile<'_>, Parsed)> = Vec::with_capacity(files.len());

    for f in files {
        let targets = column_targets(f, &index, nodes, &mut notes)?;
        let mut slots = [false; 4];
        for t in &targets {
            if let Target::Slot(s, _) = t {
                slots[*s as usize] = true;
            }
        }
        for (s, used) in slots.iter().enumerate() {
            if !*used {
                continue;
            }
            if let Some(other) = supplied_by[s] {
                return Err(InputError::in_file(
                    f.file,
                    format!(
                        "{} is already given by {other}: each direction must come from one file",
                        slot_name(s)
                    ),
                ));
            }
            supplied_by[s] = Some(f.file);
        }
        if !slots.iter().any(|&u| u) {
            return Err(InputError::in_file(
                f.file,
                "its columns hold none of the X, Y, Z accelerations or the torsion (accel, dofs 1-4)",
            ));
        }
        if let Some(out) = &f.layout.output_file {
            if base_name(out) != base_name(f.file) {
                notes.push(format!(
                    "{}: read with the layout of the recorder writing {out}",
                    f.file
                ));
            }
        }
        let (p, data) = parse_file(f, &targets, slots, n_nodes, &mut notes)?;
        for (s, d) in data.into_iter().enumerate() {
            if let Some(d) = d {
                outputs[s] = Some(d);
            }
        }
        parsed.push((f, p));
    }

    let (n_steps, base) = common_time_base(&parsed, options, &mut notes)?;
    let reference = resolve_reference(files, options, &mut notes)?;

    let mut missing = Vec::new();
    let [ox, oy, oz, orot] = outputs;
    let mut accel = [ox, oy, oz].map(|o| o.unwrap_or_default());
    for (axis, a) in accel.iter_mut().enumerate() {
        if a.is_empty() {
            a.resize(n_steps * n_nodes, 0.0);
            missing.push(axis);
        }
    }
    if !missing.is_empty() {
        let names: Vec<&str> = missing.iter().map(|&a| AXIS_NAMES[a]).collect();
        notes.push(format!(
            "no accelerations in {}: set to zero",
            names.join(", ")
        ));
    }
    if missing.len() == 3 {
        return Err(InputError::in_file(
            first.file,
            "no file gives any of the X, Y, Z accelerations",
        ));
    }
    apply_units(
        &mut accel,
        options.units.unwrap_or(AccelUnits::MPerS2),
        &mut notes,
    );

    Ok(DeckRecording {
        nodes: nodes.to_vec(),
        dt_s: base.dt,
        n_steps,
        start_time_s: base.start,
        accel_m_s2: accel,
        missing,
        accel_rx_rad_s2: orot,
        reference,
        notes,
    })
}

fn slot_name(slot: usize) -> &'static str {
    [
        "the X acceleration",
        "the Y acceleration",
        "the Z acceleration",
        "the torsion (dof 4)",
    ][slot]
}

fn base_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

/// Maps each value column (after the time) to its destination, checking the layout
/// against the node table.
fn column_targets(
    f: &OpenSeesFile<'_>,
    index: &HashMap<String, usize>,
    nodes: &[DeckNode],
    notes: &mut Vec<String>,
) -> Result<Vec<Target>, InputError> {
    let l = &f.layout;
    if l.node_order.is_empty() {
        return Err(InputError::in_file(f.file, "the layout lists no nodes"));
    }
    if l.dofs.is_empty() {
        return Err(InputError::in_file(f.file, "the layout lists no dofs"));
    }
    for (j, &d) in l.dofs.iter().enumerate() {
        if !(1..=6).contains(&d) {
            return Err(InputError::in_file(
                f.file,
                format!("dof {d} is not one of 1-6"),
            ));
        }
        if l.dofs[..j].contains(&d) {
            return Err(InputError::in_file(
                f.file,
                format!("dof {d} is listed twice"),
            ));
        }
    }
    let slot_of = |d: u8| match (l.response, d) {
        (RecorderResponse::Accel, 1..=4) => Some(d - 1),
        _ => None,
    };
    let skipped: Vec<String> = l
        .dofs
        .iter()
        .filter(|&&d| slot_of(d).is_none())
        .map(|d| d.to_string())
        .collect();
    if !skipped.is_empty() {
        notes.push(format!(
            "{}: columns of dof {} ({:?}) are not used",
            f.file,
            skipped.join(", "),
            l.response
        ));
    }

    let mut targets = Vec::with_capacity(l.node_order.len() * l.dofs.len());
    let mut column_of_node: Vec<Option<usize>> = vec![None; nodes.len()];
    let mut extra = Vec::new();
    for (i, id) in l.node_order.iter().enumerate() {
        match index.get(&canonical_id(id)) {
            Some(&j) => {
                if let Some(prev) = column_of_node[j] {
                    return Err(InputError::in_file(
                        f.file,
                        format!("node {id} is listed twice in the recorder's node list (positions {} and {})", prev + 1, i + 1),
                    ));
                }
                column_of_node[j] = Some(i);
                targets.extend(l.dofs.iter().map(|&d| match slot_of(d) {
                    Some(s) => Target::Slot(s, j as u32),
                    None => Target::Skip,
                }));
            }
            None => {
                extra.push(id.as_str());
                targets.extend(l.dofs.iter().map(|_| Target::Skip));
            }
        }
    }
    let absent: Vec<&str> = nodes
        .iter()
        .zip(&column_of_node)
        .filter(|(_, c)| c.is_none())
        .map(|(n, _)| n.id.as_str())
        .collect();
    if !absent.is_empty() {
        return Err(InputError::in_file(
            f.file,
            format!(
                "node {} of the node table has no column in this file{} (its recorder lists {} node(s))",
                absent[0],
                if absent.len() > 1 { format!(", nor {} other(s): {}", absent.len() - 1, list_some(&absent[1..])) } else { String::new() },
                l.node_order.len()
            ),
        ));
    }
    if !extra.is_empty() {
        notes.push(format!(
            "{}: {} recorded node(s) not in the node table are ignored: {}",
            f.file,
            extra.len(),
            list_some(&extra)
        ));
    }
    Ok(targets)
}

/// A few items of a list, for messages.
fn list_some(items: &[&str]) -> String {
    const SHOWN: usize = 8;
    let mut s = items
        .iter()
        .take(SHOWN)
        .copied()
        .collect::<Vec<_>>()
        .join(", ");
    if items.len() > SHOWN {
        s.push_str(", ...");
    }
    s
}

/// Reads one file's rows in a single pass, scattering values into the per-direction
/// arrays it supplies.
#[allow(clippy::type_complexity)]
fn parse_file(
    f: &OpenSeesFile<'_>,
    targets: &[Target],
    slots: [bool; 4],
    n_nodes: usize,
    notes: &mut Vec<String>,
) -> Result<(Parsed, [Option<Vec<f64>>; 4]), InputError> {
    let offset = usize::from(f.layout.time_column);
    let expected = offset + targets.len();
    // Preallocate from the number of lines, but never more than the text could fill
    // (each value takes at least two bytes), so that garbage full of newlines cannot
    // make us reserve gigabytes.
    let newlines = f.text.as_bytes().iter().filter(|&&b| b == b'\n').count() + 1;
    let rows_upper = newlines.min(f.text.len() / (2 * expected) + 1);
    let mut data: [Option<Vec<f64>>; 4] = slots.map(|used| {
        if used {
            Some(Vec::with_capacity(rows_upper * n_nodes))
        } else {
            None
        }
    });
    let mut times = Vec::with_capacity(if offset == 1 { rows_upper } else { 0 });
    let mut lines = Vec::with_capacity(rows_upper);
    let mut rows = 0usize;

    for (line_no, line) in Lines::new(f.text) {
        if line.trim_ascii().is_empty() {
            continue;
        }
        for d in data.iter_mut().flatten() {
            d.resize(d.len() + n_nodes, 0.0);
        }
        let base = rows * n_nodes;
        let mut count = 0usize;
        let mut tokens = Tokens::new(line);
        for tok in tokens.by_ref() {
            if count == expected {
                count += 1;
                break;
            }
            if count < offset {
                times.push(
                    parse_number(tok, f.file, line_no, count + 1)
                        .map_err(|e| hint_header(e, line_no, rows))?,
                );
            } else if let Target::Slot(s, j) = targets[count - offset] {
                let v = parse_number(tok, f.file, line_no, count + 1)
                    .map_err(|e| hint_header(e, line_no, rows))?;
                if let Some(d) = data[s as usize].as_mut() {
                    d[base + j as usize] = v;
                }
            }
            count += 1;
        }
        if count != expected {
            let found = if count > expected {
                count + tokens.count()
            } else {
                count
            };
            let layout = format!(
                "{}{} node(s) x {} dof(s)",
                if offset == 1 { "time + " } else { "" },
                targets.len() / f.layout.dofs.len(),
                f.layout.dofs.len()
            );
            let why = if found > expected {
                "; the layout lists fewer nodes or dofs than the file holds"
            } else if rows == 0 {
                "; OpenSees leaves out listed nodes that are not in the model"
            } else {
                "; a short row is what an analysis stopped while writing leaves"
            };
            return Err(InputError::at_line(
                f.file,
                line_no,
                format!("{found} values, expected {expected} ({layout}){why}"),
            ));
        }
        lines.push(line_no);
        rows += 1;
    }
    if rows == 0 {
        return Err(InputError::in_file(f.file, "empty file: no data rows"));
    }
    // OpenSees ends every row with a newline; a last row without one has the right
    // number of values but its last value may have lost digits.
    if !f.text.trim_end_matches([' ', '\t', '\r']).ends_with('\n') {
        notes.push(format!(
            "{}: the last row (line {}) has no line end: the file may have been cut off",
            f.file,
            lines[rows - 1]
        ));
    }
    let time = if offset == 1 {
        Some(check_time_base(
            &times,
            &lines,
            f.file,
            f.layout.precision.max(1),
        )?)
    } else {
        None
    };
    Ok((
        Parsed {
            rows,
            time,
            first_line: lines[0],
        },
        data,
    ))
}

/// OpenSees writes no header; say so when the first row does not parse.
fn hint_header(e: InputError, line: usize, rows: usize) -> InputError {
    match e {
        InputError::AtLine { file, message, .. } if rows == 0 => InputError::at_line(
            &file,
            line,
            format!("{message} (OpenSees recorder files have no header)"),
        ),
        other => other,
    }
}

/// Checks that all files share one time base and returns it with the number of rows.
fn common_time_base(
    parsed: &[(&OpenSeesFile<'_>, Parsed)],
    options: &OpenSeesOptions,
    notes: &mut Vec<String>,
) -> Result<(usize, TimeBase), InputError> {
    let (f0, p0) = &parsed[0];
    for (f, p) in &parsed[1..] {
        if p.rows != p0.rows {
            return Err(InputError::in_file(
                f.file,
                format!(
                    "{} rows, but {} has {}: the files must share one time base",
                    p.rows, f0.file, p0.rows
                ),
            ));
        }
    }
    let timed: Vec<&(&OpenSeesFile<'_>, Parsed)> =
        parsed.iter().filter(|(_, p)| p.time.is_some()).collect();
    let Some((ft, pt)) = timed.first() else {
        let Some(dt) = options.dt_s else {
            return Err(InputError::in_file(
                f0.file,
                "no file has a time column (recorder -time): give the time step (options.dt_s)",
            ));
        };
        if !(dt.is_finite() && dt > 0.0) {
            return Err(InputError::in_file(
                f0.file,
                format!("time step {dt} s: must be positive"),
            ));
        }
        let start = options.start_time_s.unwrap_or(0.0);
        notes.push(format!(
            "no time column: rows taken at t = {start} + k x {dt} s"
        ));
        return Ok((p0.rows, TimeBase { start, dt }));
    };
    let tb = pt.time.expect("filtered on time");
    let tol_start = |a: f64, b: f64| {
        2.0 * print_tolerance(a.abs().max(b.abs()), DEFAULT_TIME_DIGITS) + 1e-6 * tb.dt
    };
    for (f, p) in &timed[1..] {
        let t = p.time.expect("filtered on time");
        if (t.start - tb.start).abs() > tol_start(t.start, tb.start) {
            return Err(InputError::at_line(
                f.file,
                p.first_line,
                format!(
                    "first time {}, but {} starts at {}: the files must share one time base",
                    t.start, ft.file, tb.start
                ),
            ));
        }
        if (t.dt - tb.dt).abs() > 1e-6 * tb.dt {
            return Err(InputError::in_file(
                f.file,
                format!(
                    "time step {} s, but {} has {} s: the files must share one time base",
                    t.dt, ft.file, tb.dt
                ),
            ));
        }
    }
    if let Some(dt) = options.dt_s {
        if (dt - tb.dt).abs() > 1e-6 * tb.dt {
            return Err(InputError::in_file(
                ft.file,
                format!("time step {} s, but the caller gives {dt} s", tb.dt),
            ));
        }
    }
    if let Some(s) = options.start_time_s {
        if (s - tb.start).abs() > tol_start(s, tb.start) {
            return Err(InputError::in_file(
                ft.file,
                format!("first time {} s, but the caller gives {s} s", tb.start),
            ));
        }
    }
    Ok((p0.rows, tb))
}

/// Decides whether the recording is absolute or relative (see the module documentation).
fn resolve_reference(
    files: &[OpenSeesFile<'_>],
    options: &OpenSeesOptions,
    notes: &mut Vec<String>,
) -> Result<AccelReference, InputError> {
    // (file, dof, series tag) with a series added, and (file, dof) known without.
    let mut with_series = Vec::new();
    let mut without = Vec::new();
    for f in files {
        let l = &f.layout;
        if l.response != RecorderResponse::Accel {
            continue;
        }
        for (j, &d) in l.dofs.iter().enumerate() {
            if !(1..=3).contains(&d) {
                continue;
            }
            match l.dof_absolute(j) {
                Some(true) => {
                    with_series.push((f.file, d, l.time_series.as_ref().map_or(0, |t| t[j])))
                }
                Some(false) => without.push((f.file, d)),
                None => {}
            }
        }
        if let Some(tags) = &l.time_series {
            if tags.len() < l.dofs.len() {
                notes.push(format!(
                    "{}: -timeSeries has {} tag(s) for {} dof(s), which OpenSees ignores: relative accelerations",
                    f.file,
                    tags.len(),
                    l.dofs.len()
                ));
            }
        }
    }
    let reference = match options.reference {
        Some(AccelReference::Relative) => {
            if let Some((file, dof, tag)) = with_series.first() {
                return Err(InputError::in_file(
                    file,
                    format!(
                        "the recorder adds time series {tag} to dof {dof} (-timeSeries), so its accelerations are absolute, but the caller says relative: the ground motion would be counted twice"
                    ),
                ));
            }
            AccelReference::Relative
        }
        Some(AccelReference::Absolute) => AccelReference::Absolute,
        None if !with_series.is_empty() => {
            notes.push("absolute accelerations: the recorders add the ground motion (-timeSeries)".to_owned());
            AccelReference::Absolute
        }
        None => {
            return Err(InputError::in_file(
                files[0].file,
                "no recorder adds a ground-motion series (-timeSeries): say whether the accelerations are absolute or relative (options.reference)",
            ))
        }
    };
    if reference == AccelReference::Absolute {
        for (file, dof) in without {
            notes.push(format!(
                "{file}: no -timeSeries for dof {dof}; read as absolute, which holds where that direction had no ground motion or under multi-support excitation"
            ));
        }
    }
    Ok(reference)
}

// ----------------------------------------------------------------------------------
// Recorder commands
// ----------------------------------------------------------------------------------

/// Largest `-nodeRange` expanded: more than any deck, small enough that garbage cannot
/// exhaust memory.
const MAX_RANGE: i64 = 1_000_000;

fn is_python(command: &str) -> bool {
    command
        .find('(')
        .is_some_and(|i| command[..i].trim_end().ends_with("recorder"))
}

/// Words of a Tcl command: blanks separate, `{...}` and `"..."` group, `\`-newline
/// continues, `;` or a newline ends the command, `$v` / `{*}$v` expand variables.
fn tcl_words(
    command: &str,
    variables: &HashMap<String, Vec<String>>,
) -> Result<Vec<String>, String> {
    let mut words = Vec::new();
    let text = command.replace("\\\r\n", " ").replace("\\\n", " ");
    let mut chars = text.trim().chars().peekable();
    let mut started = false;
    while let Some(&c) = chars.peek() {
        if c == '\n' || c == '\r' || c == ';' {
            if started {
                break;
            }
            chars.next();
            continue;
        }
        // Any other blank (a form feed, a no-break space) separates words too; treating
        // it as a word character would leave the word loop below stuck on it.
        if c.is_whitespace() {
            chars.next();
            continue;
        }
        if c == '#' && !started {
            // A comment line before the command.
            for c in chars.by_ref() {
                if c == '\n' {
                    break;
                }
            }
            continue;
        }
        started = true;
        let mut word = String::new();
        let expand = if c == '{' {
            chars.next();
            let mut depth = 1;
            for c in chars.by_ref() {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    _ => {}
                }
                word.push(c);
            }
            if depth != 0 {
                return Err("unbalanced braces".to_owned());
            }
            if word == "*" {
                // {*}$var: the next word is a list to splice in.
                word.clear();
                while let Some(&c) = chars.peek() {
                    if c.is_whitespace() || c == ';' {
                        break;
                    }
                    word.push(c);
                    chars.next();
                }
                true
            } else {
                // A braced word is one word, without substitution.
                words.push(word);
                continue;
            }
        } else if c == '"' {
            chars.next();
            let mut closed = false;
            for c in chars.by_ref() {
                if c == '"' {
                    closed = true;
                    break;
                }
                word.push(c);
            }
            if !closed {
                return Err("unbalanced quotes".to_owned());
            }
            false
        } else {
            while let Some(&c) = chars.peek() {
                if c.is_whitespace() || c == ';' {
                    break;
                }
                word.push(c);
                chars.next();
            }
            false
        };
        if word.starts_with('[') {
            return Err(format!(
                "'{word}': Tcl command substitution cannot be evaluated; give the values"
            ));
        }
        if let Some(name) = word.strip_prefix('$') {
            let name = name.trim_matches(|c| c == '{' || c == '}');
            match variables.get(name) {
                Some(values) => words.extend(values.iter().cloned()),
                None => {
                    return Err(format!(
                        "Tcl variable ${name} cannot be resolved: expand it, pass its value, or give the layout explicitly"
                    ))
                }
            }
        } else if expand {
            return Err(format!("{{*}}{word}: only {{*}}$variable can be expanded"));
        } else {
            words.push(word);
        }
    }
    Ok(words)
}

/// Words of a Python `recorder(...)` call: string and number arguments, `*range(a, b)`,
/// `*[...]`, and variables (`*nodes`) from `variables`.
fn python_words(
    command: &str,
    variables: &HashMap<String, Vec<String>>,
) -> Result<Vec<String>, String> {
    let open = command.find('(').ok_or("no '('")?;
    let close = command
        .rfind(')')
        .ok_or("the call is not closed with ')'")?;
    if close < open {
        return Err("the call is not closed with ')'".to_owned());
    }
    let mut words = Vec::new();
    for arg in split_top_level(&command[open + 1..close])? {
        let arg = arg.trim();
        if arg.is_empty() {
            continue;
        }
        let (star, body) = match arg.strip_prefix('*') {
            Some(b) => (true, b.trim()),
            None => (false, arg),
        };
        if let Some(s) = python_string(body) {
            words.push(s);
        } else if body.parse::<f64>().is_ok() {
            words.push(body.to_owned());
        } else if let Some(inner) = body
            .strip_prefix("range(")
            .and_then(|b| b.strip_suffix(')'))
        {
            let parts: Vec<i64> = split_top_level(inner)?
                .iter()
                .map(|p| {
                    p.trim()
                        .parse::<i64>()
                        .map_err(|_| format!("range argument '{}' is not an integer", p.trim()))
                })
                .collect::<Result<_, _>>()?;
            let (a, b, step) = match parts[..] {
                [b] => (0, b, 1),
                [a, b] => (a, b, 1),
                [a, b, s] if s != 0 => (a, b, s),
                _ => return Err(format!("cannot expand {body}")),
            };
            // In i128 so that garbage near i64::MAX cannot overflow the count.
            let (a, b, step) = (i128::from(a), i128::from(b), i128::from(step));
            let count = if step > 0 {
                (b - a + step - 1) / step
            } else {
                (a - b - step - 1) / -step
            };
            if count > i128::from(MAX_RANGE) {
                return Err(format!("{body} has more than {MAX_RANGE} values"));
            }
            words.extend((0..count.max(0)).map(|i| (a + i * step).to_string()));
        } else if let Some(inner) = body
            .strip_prefix('[')
            .and_then(|b| b.strip_suffix(']'))
            .or_else(|| body.strip_prefix('(').and_then(|b| b.strip_suffix(')')))
        {
            for item in split_top_level(inner)? {
                let item = item.trim();
                if item.is_empty() {
                    continue;
                }
                match python_string(item) {
                    Some(s) => words.push(s),
                    None if item.parse::<f64>().is_ok() => words.push(item.to_owned()),
                    None => return Err(format!("list item '{item}' is not a literal")),
                }
            }
        } else if body
            .chars()
            .all(|c| c.is_alphanumeric() || c == '_' || c == '.')
        {
            match variables.get(body) {
                Some(values) => words.extend(values.iter().cloned()),
                None => {
                    return Err(format!(
                        "Python {}{body} cannot be resolved: write the values, use -nodeRange, pass its value, or give the layout explicitly",
                        if star { "*" } else { "" }
                    ))
                }
            }
        } else {
            return Err(format!(
                "argument '{}' cannot be evaluated",
                super::shorten(arg)
            ));
        }
    }
    Ok(words)
}

fn python_string(s: &str) -> Option<String> {
    for q in ['\'', '"'] {
        if s.len() >= 2 && s.starts_with(q) && s.ends_with(q) {
            return Some(s[1..s.len() - 1].to_owned());
        }
    }
    None
}

/// Splits at commas outside brackets and quotes.
fn split_top_level(s: &str) -> Result<Vec<&str>, String> {
    let mut parts = Vec::new();
    let mut depth = 0i32;
    let mut quote: Option<char> = None;
    let mut start = 0;
    for (i, c) in s.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '\'' | '"' => quote = Some(c),
                '(' | '[' => depth += 1,
                ')' | ']' => {
                    depth -= 1;
                    if depth < 0 {
                        return Err("unbalanced brackets".to_owned());
                    }
                }
                ',' if depth == 0 => {
                    parts.push(&s[start..i]);
                    start = i + 1;
                }
                _ => {}
            },
        }
    }
    if depth != 0 || quote.is_some() {
        return Err("unbalanced brackets or quotes".to_owned());
    }
    parts.push(&s[start..]);
    Ok(parts)
}

/// Interprets the words of a recorder command the way OpenSees' Tcl parser does: flags in
/// any order, integer lists ending at the first non-integer, the first unknown word
/// being the response type.
fn parse_recorder_words(words: &[String]) -> Result<RecorderLayout, String> {
    let mut w = words;
    if w.first().is_some_and(|s| s == "recorder") {
        w = &w[1..];
    }
    match w.first().map(String::as_str) {
        Some("Node") => {}
        Some(t @ ("EnvelopeNode" | "NodeEnvelope")) => {
            return Err(format!(
                "a {t} recorder writes envelopes, not time histories"
            ))
        }
        Some(t) => return Err(format!("'{}' is not a Node recorder", super::shorten(t))),
        None => return Err("empty command".to_owned()),
    }
    let mut layout = RecorderLayout::explicit(Vec::new(), Vec::new(), false);
    layout.from_command = true;
    let mut response = None;
    let mut pos = 1;
    let int_at = |pos: usize| w.get(pos).and_then(|s| s.parse::<i64>().ok());
    let arg = |pos: usize, flag: &str| {
        w.get(pos)
            .cloned()
            .ok_or_else(|| format!("{flag} needs an argument"))
    };
    while pos < w.len() {
        let flag = w[pos].as_str();
        pos += 1;
        match flag {
            "-time" | "-load" => layout.time_column = true,
            "-scientific" | "-closeOnWrite" => {}
            "-file" | "-fileAdd" | "-fileCSV" | "-csv" => {
                layout.output_file = Some(arg(pos, flag)?);
                pos += 1;
            }
            "-xml" | "-nees" => return Err("XML output is not read: record with -file".to_owned()),
            "-binary" => return Err("binary output is not read: record with -file".to_owned()),
            "-database" | "-tcp" | "-TCP" => {
                return Err(format!("{flag} output is not a file that can be read"))
            }
            "-buffer" | "-bufferSize" | "-dT" | "-rTolDt" => {
                arg(pos, flag)?;
                pos += 1;
            }
            "-precision" => {
                let p = int_at(pos).ok_or("-precision needs an integer")?;
                layout.precision = u32::try_from(p.clamp(1, 17)).unwrap_or(DEFAULT_TIME_DIGITS);
                pos += 1;
            }
            "-timeSeries" => {
                let mut tags = Vec::new();
                while let Some(t) = int_at(pos) {
                    tags.push(t);
                    pos += 1;
                }
                layout.time_series = Some(tags);
            }
            "-node" | "-nodes" => {
                if w.get(pos).is_some_and(|s| s == "all") {
                    return Err(
                        "-node all was removed from OpenSees: list the nodes or use -nodeRange"
                            .to_owned(),
                    );
                }
                while let Some(t) = int_at(pos) {
                    layout.node_order.push(t.to_string());
                    pos += 1;
                }
            }
            "-nodeRange" => {
                let (Some(a), Some(b)) = (int_at(pos), int_at(pos + 1)) else {
                    return Err("-nodeRange needs two integers".to_owned());
                };
                let (a, b) = (a.min(b), a.max(b));
                if i128::from(b) - i128::from(a) >= i128::from(MAX_RANGE) {
                    return Err(format!(
                        "-nodeRange {a} {b} has more than {MAX_RANGE} nodes"
                    ));
                }
                layout.node_order.extend((a..=b).map(|n| n.to_string()));
                pos += 2;
            }
            "-region" => {
                return Err(
                    "-region cannot be resolved without the model: list the nodes".to_owned(),
                )
            }
            "-sensitivity" => return Err("sensitivity recorders are not accelerations".to_owned()),
            "-dof" | "-dofs" => {
                while let Some(d) = int_at(pos) {
                    let d = u8::try_from(d)
                        .ok()
                        .filter(|d| (1..=6).contains(d))
                        .ok_or_else(|| format!("dof {d} is not one of 1-6"))?;
                    layout.dofs.push(d);
                    pos += 1;
                }
            }
            other => {
                response = Some(other.to_owned());
                break;
            }
        }
    }
    layout.response = match response.as_deref() {
        Some("accel") => RecorderResponse::Accel,
        Some("disp") => RecorderResponse::Disp,
        Some(r) => {
            return Err(format!(
                "response '{}': only accel can be read (dofs 1-3 and the torsion, dof 4)",
                super::shorten(r)
            ))
        }
        None => return Err("no response type (accel) at the end".to_owned()),
    };
    if layout.node_order.is_empty() {
        return Err(
            "no nodes (-node or -nodeRange); without them OpenSees records every node of the model"
                .to_owned(),
        );
    }
    if layout.dofs.is_empty() {
        return Err("no dofs (-dof)".to_owned());
    }
    Ok(layout)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;
    use std::time::Instant;

    fn node(id: &str, x: f64) -> DeckNode {
        DeckNode {
            id: id.into(),
            chainage_m: x,
        }
    }

    fn nodes3() -> Vec<DeckNode> {
        vec![node("1", 0.0), node("2", 10.0), node("3", 20.0)]
    }

    fn abs() -> OpenSeesOptions {
        OpenSeesOptions {
            reference: Some(AccelReference::Absolute),
            ..Default::default()
        }
    }

    fn explicit(order: &[&str], dofs: &[u8]) -> RecorderLayout {
        RecorderLayout::explicit(
            order.iter().map(|s| s.to_string()).collect(),
            dofs.to_vec(),
            true,
        )
    }

    fn read1(
        text: &str,
        layout: RecorderLayout,
        options: &OpenSeesOptions,
    ) -> Result<DeckRecording, InputError> {
        read_opensees(
            &[OpenSeesFile::new(text, "f.out", layout)],
            &nodes3(),
            options,
        )
    }

    fn err1(text: &str, layout: RecorderLayout) -> String {
        read1(text, layout, &abs()).unwrap_err().to_string()
    }

    // ---- recorder commands ---------------------------------------------------------

    #[test]
    fn parses_tcl_commands() {
        let l = RecorderLayout::from_command(
            "recorder Node -file run_Y/deck_accel_Y.out -precision 6 -time -timeSeries 12 -node 1 2 3 -dof 2 accel",
            "f",
        )
        .unwrap();
        assert_eq!(l.node_order, ["1", "2", "3"]);
        assert_eq!(l.dofs, [2]);
        assert!(l.time_column && l.from_command);
        assert_eq!(l.time_series, Some(vec![12]));
        assert_eq!(l.output_file.as_deref(), Some("run_Y/deck_accel_Y.out"));
        assert_eq!(l.precision, 6);
        assert_eq!(l.dof_absolute(0), Some(true));

        let l = RecorderLayout::from_command(
            "recorder Node -fileCSV \"a b.csv\" -nodeRange 5 3 -dof 1 2 3 4 \\\n -precision 10 disp ;# torsion",
            "f",
        )
        .unwrap();
        assert_eq!(l.node_order, ["3", "4", "5"]);
        assert_eq!(l.dofs, [1, 2, 3, 4]);
        assert_eq!(l.response, RecorderResponse::Disp);
        assert_eq!(l.output_file.as_deref(), Some("a b.csv"));
        assert!(!l.time_column);
        assert_eq!(l.precision, 10);
        assert_eq!(l.dof_absolute(0), Some(false));

        let vars = HashMap::from([("deck".to_string(), vec!["7".to_string(), "8".to_string()])]);
        let l = RecorderLayout::from_command_with(
            "# deck\nrecorder Node -file f.out -time -node {*}$deck 9 -dof 3 accel",
            &vars,
            "f",
        )
        .unwrap();
        assert_eq!(l.node_order, ["7", "8", "9"]);
        // Fewer series tags than dofs: OpenSees ignores the option.
        let l = RecorderLayout::from_command(
            "recorder Node -file f -timeSeries 1 -node 1 -dof 1 2 accel",
            "f",
        )
        .unwrap();
        assert_eq!(l.dof_absolute(1), Some(false));
        let l = RecorderLayout::from_command(
            "recorder Node -file f -timeSeries 0 2 -node 1 -dof 1 2 accel",
            "f",
        )
        .unwrap();
        assert_eq!(
            (l.dof_absolute(0), l.dof_absolute(1)),
            (Some(false), Some(true))
        );
    }

    #[test]
    fn parses_python_commands() {
        let l = RecorderLayout::from_command(
            "ops.recorder('Node', '-file', 'f.out', '-time', '-timeSeries', 12, '-node', *range(1, 4), '-dof', 2, 'accel')",
            "f",
        )
        .unwrap();
        assert_eq!(l.node_order, ["1", "2", "3"]);
        assert_eq!(
            (l.dofs.clone(), l.time_series.clone()),
            (vec![2], Some(vec![12]))
        );
        let l = RecorderLayout::from_command(
            r#"recorder("Node", "-file", "f.out", "-node", 4, 5, *[6, 7], *range(10, 4, -3), "-dof", 1, "accel")"#,
            "f",
        )
        .unwrap();
        assert_eq!(l.node_order, ["4", "5", "6", "7", "10", "7"]);
        let vars = HashMap::from([("nodes".to_string(), vec!["1".to_string(), "2".to_string()])]);
        let l = RecorderLayout::from_command_with(
            "ops.recorder('Node', '-file', 'f.out', '-time', '-node', *nodes, '-dof', 2, 'accel')",
            &vars,
            "f",
        )
        .unwrap();
        assert_eq!(l.node_order, ["1", "2"]);
    }

    #[test]
    fn rejects_commands_it_cannot_read() {
        let e = |c: &str| {
            RecorderLayout::from_command(c, "deck.out")
                .unwrap_err()
                .to_string()
        };
        let cases = [
            (
                "recorder EnvelopeNode -file f -node 1 -dof 1 accel",
                "envelopes",
            ),
            (
                "recorder Element -file f -ele 1 force",
                "not a Node recorder",
            ),
            ("recorder Node -file f -node 1 -dof 1 vel", "response 'vel'"),
            ("recorder Node -file f -node 1 accel", "no dofs"),
            ("recorder Node -file f -dof 1 accel", "no nodes"),
            ("recorder Node -file f -node 1 -dof 1", "no response"),
            (
                "recorder Node -file f -node $n -dof 1 accel",
                "$n cannot be resolved",
            ),
            (
                "recorder Node -file f -node [getNodeTags] -dof 1 accel",
                "command substitution",
            ),
            ("recorder Node -file f -region 1 -dof 1 accel", "-region"),
            ("recorder Node -file f -node all -dof 1 accel", "-nodeRange"),
            (
                "recorder Node -file f -nodeRange 1 99999999 -dof 1 accel",
                "more than",
            ),
            (
                "recorder Node -file f -nodeRange 1 -dof 1 accel",
                "two integers",
            ),
            ("recorder Node -file f -node 1 -dof 7 accel", "dof 7"),
            ("recorder Node -xml f -node 1 -dof 1 accel", "XML"),
            ("recorder Node -file", "needs an argument"),
            ("recorder Node -file {f -node 1 -dof 1 accel", "braces"),
            (
                "ops.recorder('Node', '-file', 'f', '-node', *nodes, '-dof', 2, 'accel')",
                "*nodes cannot be resolved",
            ),
            (
                "ops.recorder('Node', '-file', 'f', '-node', *range(a, 3), '-dof', 2, 'accel')",
                "not an integer",
            ),
            ("ops.recorder('Node', '-file', 'f'", "not closed"),
            ("", "empty command"),
        ];
        for (c, want) in cases {
            let m = e(c);
            assert!(
                m.contains(want) && m.starts_with("deck.out: recorder command"),
                "{c}: {m}"
            );
        }
    }

    // ---- small files -------------------------------------------------------------

    #[test]
    fn reads_columns_in_recorder_order() {
        // Columns for nodes 3, 1, 2, and an extra node 9 not in the table.
        let text = "0 0.3 0.1 0.2 9\n0.01 3 1 2 9\n0.02 30 10 20 9\n";
        let r = read1(text, explicit(&["3", "1", "2", "9"], &[2]), &abs()).unwrap();
        assert_eq!(
            (r.n_steps, r.start_time_s, r.missing.clone()),
            (3, 0.0, vec![0, 2])
        );
        assert!((r.dt_s - 0.01).abs() < 1e-15);
        assert_eq!(
            &r.accel_m_s2[1][..],
            &[0.1, 0.2, 0.3, 1.0, 2.0, 3.0, 10.0, 20.0, 30.0]
        );
        assert!(r.accel_m_s2[0].iter().all(|&v| v == 0.0) && r.accel_m_s2[0].len() == 9);
        assert_eq!(r.accel(1, 2, 0), 10.0);
        assert!(
            !r.notes.iter().any(|n| n.contains("cut off")),
            "{:?}",
            r.notes
        );
        let r = read1(
            text.trim_end(),
            explicit(&["3", "1", "2", "9"], &[2]),
            &abs(),
        )
        .unwrap();
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("line 3") && n.contains("cut off")),
            "{:?}",
            r.notes
        );
        assert!((r.time_s(2) - 0.02).abs() < 1e-15);
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("not in the node table") && n.contains('9')),
            "{:?}",
            r.notes
        );
        assert!(r.notes.iter().any(|n| n.contains("X, Z")), "{:?}", r.notes);
    }

    #[test]
    fn several_dofs_are_node_major() {
        // node 1 (x y z), node 2 (x y z), node 3 (x y z); dt first, CRLF and -fileCSV commas.
        let text = "0.5,11,12,13,21,22,23,31,32,33\r\n1.0,-11,-12,-13,-21,-22,-23,-31,-32,-33\r\n";
        let r = read1(text, explicit(&["1", "2", "3"], &[1, 2, 3]), &abs()).unwrap();
        assert_eq!(r.start_time_s, 0.5);
        assert_eq!(&r.accel_m_s2[0][..3], &[11.0, 21.0, 31.0]);
        assert_eq!(&r.accel_m_s2[1][..3], &[12.0, 22.0, 32.0]);
        assert_eq!(&r.accel_m_s2[2][3..], &[-13.0, -23.0, -33.0]);
        assert!(r.missing.is_empty());
    }

    #[test]
    fn rotational_and_unit_options() {
        // An accel recorder of dofs 5 and 4: the torsion is kept, dof 5 skipped.
        let rot = explicit(&["1", "2", "3"], &[5, 4]);
        let acc = explicit(&["1", "2", "3"], &[3]);
        let files = [
            OpenSeesFile::new("0 1 0.1 2 0.2 3 0.3\n1 1 0.4 2 0.5 3 0.6\n", "rot.out", rot),
            OpenSeesFile::new("0 1 2 3\n1 1 1 1\n", "z.out", acc),
        ];
        let opts = OpenSeesOptions {
            units: Some(AccelUnits::G),
            ..abs()
        };
        let r = read_opensees(&files, &nodes3(), &opts).unwrap();
        assert_eq!(
            r.accel_rx_rad_s2.as_deref(),
            Some(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6][..])
        );
        assert!((r.accel(2, 0, 2) - 3.0 * crate::input::G_M_S2).abs() < 1e-12);
        assert_eq!(r.missing, vec![0, 1]);
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("rot.out") && n.contains("dof 5")),
            "{:?}",
            r.notes
        );
        assert!(
            r.notes.iter().any(|n| n.contains("converted")),
            "{:?}",
            r.notes
        );
        // The torsion alone is not a deck response: X, Y or Z must come with it.
        let e = err1("0 1 2 3\n1 1 2 3\n", explicit(&["1", "2", "3"], &[4]));
        assert!(
            e.contains("no file gives any of the X, Y, Z accelerations"),
            "{e}"
        );
        // Nothing is read from a disp recorder.
        let mut disp = explicit(&["1", "2", "3"], &[1]);
        disp.response = RecorderResponse::Disp;
        let e = err1("0 1 2 3\n1 1 2 3\n", disp);
        assert!(
            e.contains("none of the X, Y, Z accelerations or the torsion"),
            "{e}"
        );
    }

    #[test]
    fn files_without_time_column() {
        let mut l = explicit(&["1", "2", "3"], &[1]);
        l.time_column = false;
        let e = read1("1 2 3\n4 5 6\n", l.clone(), &abs())
            .unwrap_err()
            .to_string();
        assert!(e.contains("options.dt_s"), "{e}");
        let opts = OpenSeesOptions {
            dt_s: Some(0.02),
            ..abs()
        };
        let r = read1("1 2 3\n4 5 6\n", l.clone(), &opts).unwrap();
        assert_eq!((r.dt_s, r.start_time_s, r.n_steps), (0.02, 0.0, 2));
        let opts = OpenSeesOptions {
            dt_s: Some(-1.0),
            ..abs()
        };
        assert!(read1("1 2 3\n", l, &opts)
            .unwrap_err()
            .to_string()
            .contains("positive"));
        // With a time column the caller's dt must agree.
        let opts = OpenSeesOptions {
            dt_s: Some(0.02),
            ..abs()
        };
        let e = read1(
            "0 1 2 3\n0.01 1 2 3\n",
            explicit(&["1", "2", "3"], &[1]),
            &opts,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("caller gives 0.02"), "{e}");
    }

    #[test]
    fn errors_name_file_line_and_node() {
        let l = || explicit(&["1", "2", "3"], &[2]);
        let cases: Vec<(String, RecorderLayout, &[&str])> = vec![
            (
                "0 1 2 3\n".into(),
                explicit(&["1", "3"], &[2]),
                &["f.out", "node 2 ", "no column"],
            ),
            (
                "0 1 2 3\n0.01 1 2\n".into(),
                l(),
                &[
                    "line 2",
                    "3 values, expected 4",
                    "time + 3 node(s) x 1 dof(s)",
                ],
            ),
            (
                "0 1 2 3 4\n".into(),
                l(),
                &["line 1", "5 values, expected 4", "fewer nodes"],
            ),
            (
                "0 1 2\n".into(),
                l(),
                &["line 1", "3 values, expected 4", "leaves out"],
            ),
            (
                "0 1 2 3\n0.01 1 x2 3\n".into(),
                l(),
                &["line 2", "column 3", "'x2' is not a number"],
            ),
            (
                "0 1 2 3\n0.01 1 nan 3\n".into(),
                l(),
                &["line 2", "column 3", "finite"],
            ),
            (
                "0 1 -1.#IND 3\n".into(),
                l(),
                &["line 1", "column 3", "no header"],
            ),
            ("\n  \n".into(), l(), &["f.out", "empty"]),
            (
                "0 1 2 3\n0.01 1 2 3\n0.01 1 2 3\n".into(),
                l(),
                &["line 3", "increase"],
            ),
            (
                "0 1 2 3\n0.01 1 2 3\n0.03 1 2 3\n".into(),
                l(),
                &["line 3", "uniform"],
            ),
            ("0 1 2 3\n".into(), l(), &["at least 2"]),
            (
                "0 1 2 3\n1 1 2 3\n".into(),
                explicit(&["1", "2", "2", "3"], &[2]),
                &["node 2 is listed twice"],
            ),
            (
                "0 1 2 3\n1 1 2 3\n".into(),
                explicit(&["1", "2", "3"], &[2, 2]),
                &["dof 2 is listed twice"],
            ),
            (
                "0 1 2 3\n1 1 2 3\n".into(),
                explicit(&["1", "2", "3"], &[9]),
                &["dof 9"],
            ),
            (
                "0 1 2 3\n1 1 2 3\n".into(),
                explicit(&[], &[1]),
                &["no nodes"],
            ),
            (
                "0 1 2 3\n1 1 2 3\n".into(),
                explicit(&["1"], &[]),
                &["no dofs"],
            ),
        ];
        for (text, layout, wants) in cases {
            let e = err1(&text, layout);
            for w in wants {
                assert!(e.contains(w), "{text:?}: '{w}' not in: {e}");
            }
        }
        let e = read_opensees(&[], &nodes3(), &abs())
            .unwrap_err()
            .to_string();
        assert!(e.contains("no files"), "{e}");
        let e = read_opensees(
            &[OpenSeesFile::new(
                "0 1\n1 1\n",
                "f.out",
                explicit(&["1"], &[1]),
            )],
            &[],
            &abs(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("node list is empty"), "{e}");
    }

    #[test]
    fn files_must_share_a_time_base() {
        let ly = explicit(&["1", "2", "3"], &[2]);
        let lz = explicit(&["1", "2", "3"], &[3]);
        let y = "0 1 2 3\n0.01 1 2 3\n0.02 1 2 3\n";
        let cases = [
            ("0 1 2 3\n0.01 1 2 3\n", "2 rows, but y.out has 3"),
            (
                "0.01 1 2 3\n0.02 1 2 3\n0.03 1 2 3\n",
                "first time 0.01, but y.out starts at 0",
            ),
            (
                "0 1 2 3\n0.02 1 2 3\n0.04 1 2 3\n",
                "time step 0.02 s, but y.out has 0.01 s",
            ),
        ];
        for (z, want) in cases {
            let files = [
                OpenSeesFile::new(y, "y.out", ly.clone()),
                OpenSeesFile::new(z, "z.out", lz.clone()),
            ];
            let e = read_opensees(&files, &nodes3(), &abs())
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("z.out") && e.contains(want), "{e}");
        }
        let files = [
            OpenSeesFile::new(y, "y.out", ly.clone()),
            OpenSeesFile::new(y, "y2.out", ly.clone()),
        ];
        let e = read_opensees(&files, &nodes3(), &abs())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("y2.out") && e.contains("Y acceleration is already given by y.out"),
            "{e}"
        );
        // A file without time column joins the others' time base.
        let mut lz0 = lz;
        lz0.time_column = false;
        let files = [
            OpenSeesFile::new(y, "y.out", ly),
            OpenSeesFile::new("1 2 3\n1 2 3\n1 2 3\n", "z.out", lz0),
        ];
        let r = read_opensees(&files, &nodes3(), &abs()).unwrap();
        assert_eq!((r.n_steps, r.missing.clone()), (3, vec![0]));
    }

    #[test]
    fn reference_follows_the_recorder_series() {
        let y = OpenSeesFile::from_command(
            "0 1 2 3\n0.01 1 2 3\n",
            "y.out",
            "recorder Node -file y.out -time -timeSeries 2 -node 1 2 3 -dof 2 accel",
        )
        .unwrap();
        let x = OpenSeesFile::from_command(
            "0 1 2 3\n0.01 1 2 3\n",
            "x.out",
            "recorder Node -file elsewhere/x.out -time -node 1 2 3 -dof 1 accel",
        )
        .unwrap();
        let none = OpenSeesOptions::default();
        let r = read_opensees(&[y.clone(), x.clone()], &nodes3(), &none).unwrap();
        assert_eq!(r.reference, AccelReference::Absolute);
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("x.out: no -timeSeries for dof 1")),
            "{:?}",
            r.notes
        );
        let rel = OpenSeesOptions {
            reference: Some(AccelReference::Relative),
            ..Default::default()
        };
        let e = read_opensees(&[x.clone(), y.clone()], &nodes3(), &rel)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("y.out") && e.contains("time series 2") && e.contains("twice"),
            "{e}"
        );
        let e = read_opensees(std::slice::from_ref(&x), &nodes3(), &none)
            .unwrap_err()
            .to_string();
        assert!(e.contains("options.reference"), "{e}");
        let r = read_opensees(std::slice::from_ref(&x), &nodes3(), &rel).unwrap();
        assert_eq!(r.reference, AccelReference::Relative);
        // A layout named after another file is read, with a note.
        let mut renamed = y;
        renamed.file = "renamed.out";
        let r = read_opensees(&[renamed], &nodes3(), &none).unwrap();
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("renamed.out: read with the layout")),
            "{:?}",
            r.notes
        );
    }

    #[test]
    fn garbage_does_not_panic() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let alphabet = b"0123456789 .-+eE\n\n\t,nai{}$*[]()'\"-node -dof -time recorder Node accel";
        for round in 0..300 {
            let len = (next() % 400) as usize;
            let bytes: Vec<u8> = (0..len)
                .map(|_| {
                    if round % 3 == 0 {
                        next() as u8
                    } else {
                        alphabet[(next() % alphabet.len() as u64) as usize]
                    }
                })
                .collect();
            let text = String::from_utf8_lossy(&bytes);
            let _ = RecorderLayout::from_command(&text, "g");
            let _ = read1(&text, explicit(&["1", "2", "3"], &[1, 2]), &abs());
            let _ = read1(&text, explicit(&["2"], &[3]), &OpenSeesOptions::default());
        }
    }

    // ---- the shared cable-stayed bridge --------------------------------------------

    fn shared_dir() -> Option<PathBuf> {
        let found = Some(
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../shared/data/bridges/cable-stayed-1330"),
        )
        .filter(|p| p.join("nodes.csv").is_file());
        if found.is_none() {
            eprintln!("skipping: ../shared/data/bridges not found");
        }
        found
    }

    fn read(dir: &std::path::Path, rel: &str) -> String {
        std::fs::read_to_string(dir.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
    }

    /// The README's recorder command with its `...` written out.
    fn readme_command(run: &str, axis: char, series: Option<u32>) -> String {
        let dof = (axis as u8 - b'X' + 1) as u32;
        let nodes: Vec<String> = (1..=91).map(|n| n.to_string()).collect();
        let ts = series
            .map(|s| format!(" -timeSeries {s}"))
            .unwrap_or_default();
        format!(
            "recorder Node -file {run}/deck_accel_{axis}.out -precision 6 -time{ts} -node {} -dof {dof} accel",
            nodes.join(" ")
        )
    }

    struct Run {
        texts: Vec<(String, String, String)>,
    }

    fn load_run(dir: &std::path::Path, run: &str, series: [Option<u32>; 3]) -> Run {
        let texts = ['X', 'Y', 'Z']
            .iter()
            .zip(series)
            .map(|(&a, s)| {
                let name = format!("{run}/deck_accel_{a}.out");
                (read(dir, &name), name, readme_command(run, a, s))
            })
            .collect();
        Run { texts }
    }

    fn read_run(
        run: &Run,
        nodes: &[DeckNode],
        options: &OpenSeesOptions,
    ) -> Result<DeckRecording, InputError> {
        let files: Vec<OpenSeesFile<'_>> = run
            .texts
            .iter()
            .map(|(t, n, c)| OpenSeesFile::from_command(t, n, c))
            .collect::<Result<_, _>>()?;
        read_opensees(&files, nodes, options)
    }

    /// `time_s,accel_m_s2` of a ground motion file.
    fn ground(dir: &std::path::Path, axis: char) -> Vec<(f64, f64)> {
        read(dir, &format!("ground_motion/ground_accel_{axis}.csv"))
            .lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let (t, a) = l.split_once(',').unwrap();
                (t.trim().parse().unwrap(), a.trim().parse().unwrap())
            })
            .collect()
    }

    /// The ground acceleration OpenSees applies at `t`: the 0.02 s record linearly
    /// interpolated, zero after its end.
    fn ground_at(g: &[(f64, f64)], t: f64) -> f64 {
        let dt = g[1].0 - g[0].0;
        let k = ((t - g[0].0) / dt).floor() as usize;
        if k + 1 >= g.len() {
            return if (t - g[g.len() - 1].0).abs() < 1e-9 {
                g[g.len() - 1].1
            } else {
                0.0
            };
        }
        let w = (t - g[k].0) / dt;
        g[k].1 * (1.0 - w) + g[k + 1].1 * w
    }

    /// Largest |value| over all steps and nodes of one axis, and the node's id (the
    /// first node reaching it: the bridge is symmetric, so mirror nodes can tie).
    fn peak(r: &DeckRecording, axis: usize) -> (f64, &str) {
        let mut best = (0.0, 0);
        for (i, v) in r.accel_m_s2[axis].iter().enumerate() {
            let j = i % r.n_nodes();
            if v.abs() > best.0 || (v.abs() == best.0 && j < best.1) {
                best = (v.abs(), j);
            }
        }
        (best.0, &r.nodes[best.1].id)
    }

    #[test]
    fn shared_run_xyz() {
        let Some(dir) = shared_dir() else { return };
        let nodes = super::super::read_node_table(&read(&dir, "nodes.csv"), "nodes.csv").unwrap();
        assert_eq!(nodes.len(), 91);
        assert_eq!((nodes[0].chainage_m, nodes[90].chainage_m), (0.0, 1330.0));
        let run = load_run(&dir, "run_XYZ", [Some(11), Some(12), Some(13)]);
        let r = read_run(&run, &nodes, &OpenSeesOptions::default()).unwrap();
        assert_eq!((r.n_nodes(), r.n_steps, r.start_time_s), (91, 3619, 0.0));
        assert!((r.dt_s - 0.01).abs() < 1e-12, "{}", r.dt_s);
        assert!((r.time_s(3618) - 36.18).abs() < 1e-9);
        assert_eq!(r.reference, AccelReference::Absolute);
        assert!(r.missing.is_empty() && r.accel_rx_rad_s2.is_none());
        // At t = 0 the deck is at rest: every node shows the ground acceleration.
        for (axis, a) in ['X', 'Y', 'Z'].into_iter().enumerate() {
            let g0 = ground(&dir, a)[0].1;
            for j in 0..91 {
                assert!(
                    (r.accel(axis, 0, j) - g0).abs() < 5e-6,
                    "{a} node {}: {}",
                    j + 1,
                    r.accel(axis, 0, j)
                );
            }
        }
        // The README's peak table: value and node (column order check).
        for (axis, want, node) in [(0, 1.581, "91"), (1, 9.074, "71"), (2, 11.511, "89")] {
            let (v, id) = peak(&r, axis);
            assert!(
                (v - want).abs() < 1e-3 && id == node,
                "axis {axis}: {v} at node {id}"
            );
        }
        // Node 23 (quarter) and 46 (mid-span) peaks in Y: 8.625 and 5.033.
        let node_peak = |axis: usize, j: usize| {
            (0..r.n_steps)
                .map(|k| r.accel(axis, k, j).abs())
                .fold(0.0, f64::max)
        };
        assert!((node_peak(1, 22) - 8.625).abs() < 1e-3 && (node_peak(1, 45) - 5.033).abs() < 1e-3);
        assert!(
            (node_peak(2, 0) - 2.269).abs() < 1e-3,
            "node 1 Z {}",
            node_peak(2, 0)
        );

        // Relative is refused: the recorders added the ground motion.
        let rel = OpenSeesOptions {
            reference: Some(AccelReference::Relative),
            ..Default::default()
        };
        let e = read_run(&run, &nodes, &rel).unwrap_err().to_string();
        assert!(
            e.starts_with("run_XYZ/deck_accel_X.out") && e.contains("time series 11"),
            "{e}"
        );
    }

    #[test]
    fn shared_run_y_and_other_command_forms() {
        let Some(dir) = shared_dir() else { return };
        let nodes = super::super::read_node_table(&read(&dir, "nodes.csv"), "nodes.csv").unwrap();
        let run = load_run(&dir, "run_Y", [None, Some(12), None]);
        let r = read_run(&run, &nodes, &OpenSeesOptions::default()).unwrap();
        assert_eq!((r.n_steps, r.reference), (3619, AccelReference::Absolute));
        assert!(r.missing.is_empty());
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("deck_accel_X.out: no -timeSeries")),
            "{:?}",
            r.notes
        );
        for j in 0..91 {
            assert_eq!((r.accel(0, 0, j), r.accel(2, 0, j)), (0.0, 0.0));
            assert!((r.accel(1, 0, j) - 0.061803).abs() < 1e-12);
        }
        let (v, id) = peak(&r, 1);
        assert!((v - 9.080).abs() < 1e-3 && id == "21", "{v} at {id}");
        let (vx, _) = peak(&r, 0);
        let (vz, idz) = peak(&r, 2);
        assert!(
            (vx - 0.014).abs() < 1e-3 && (vz - 0.064).abs() < 1e-3 && idz == "37",
            "{vx} {vz} {idz}"
        );

        // -nodeRange and the Python form describe the same columns.
        let (text, name, _) = &run.texts[1];
        let tcl = OpenSeesFile::from_command(
            text,
            name,
            "recorder Node -file run_Y/deck_accel_Y.out -precision 6 -time -timeSeries 12 -nodeRange 1 91 -dof 2 accel",
        )
        .unwrap();
        let py = OpenSeesFile::from_command(
            text,
            name,
            "ops.recorder('Node', '-file', 'run_Y/deck_accel_Y.out', '-precision', 6, '-time', '-timeSeries', 12, '-node', *range(1, 92), '-dof', 2, 'accel')",
        )
        .unwrap();
        let a = read_opensees(&[tcl], &nodes, &OpenSeesOptions::default()).unwrap();
        let b = read_opensees(&[py], &nodes, &OpenSeesOptions::default()).unwrap();
        assert_eq!(a.accel_m_s2[1], r.accel_m_s2[1]);
        assert_eq!(a, b);
    }

    #[test]
    fn shared_foundation_check_equals_ground_motion() {
        let Some(dir) = shared_dir() else { return };
        // One fixed node, dofs X Y Z: its absolute acceleration is the applied ground motion.
        let text = read(&dir, "run_XYZ/check_foundation_accel.out");
        let layout = RecorderLayout::explicit(vec!["T1_foot".into()], vec![1, 2, 3], true);
        let file = OpenSeesFile::new(&text, "check_foundation_accel.out", layout);
        let r = read_opensees(&[file], &[node("T1_foot", 375.0)], &abs()).unwrap();
        assert_eq!(r.n_steps, 3619);
        for (axis, a) in ['X', 'Y', 'Z'].into_iter().enumerate() {
            let g = ground(&dir, a);
            let worst = (0..r.n_steps)
                .map(|k| (r.accel(axis, k, 0) - ground_at(&g, r.time_s(k))).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-5, "{a}: {worst}");
        }
    }

    #[test]
    fn shared_truncated_prefixes_do_not_panic() {
        let Some(dir) = shared_dir() else { return };
        let nodes = super::super::read_node_table(&read(&dir, "nodes.csv"), "nodes.csv").unwrap();
        let text = read(&dir, "run_XYZ/deck_accel_Z.out");
        let cmd = readme_command("run_XYZ", 'Z', Some(13));
        let mut cuts: Vec<usize> = (0..40).collect();
        cuts.extend((1..60).map(|i| i * text.len() / 60));
        cuts.push(text.find('\n').unwrap() + 1);
        for cut in cuts {
            let prefix = &text[..cut];
            let file = OpenSeesFile::from_command(prefix, "z.out", &cmd).unwrap();
            let res = read_opensees(&[file], &nodes, &OpenSeesOptions::default());
            if let Ok(r) = &res {
                assert!(r.n_steps >= 2);
                if !prefix.ends_with('\n') {
                    assert!(
                        r.notes.iter().any(|n| n.contains("cut off")),
                        "{:?}",
                        r.notes
                    );
                }
            }
        }
        let table = read(&dir, "nodes.csv");
        for cut in 0..table.len() {
            let _ = super::super::read_node_table(&table[..cut], "nodes.csv");
        }
    }

    #[test]
    fn shared_read_time() {
        let Some(dir) = shared_dir() else { return };
        let t0 = Instant::now();
        let nodes_text = read(&dir, "nodes.csv");
        let run = load_run(&dir, "run_XYZ", [Some(11), Some(12), Some(13)]);
        let t_disk = t0.elapsed();
        let t1 = Instant::now();
        let nodes = super::super::read_node_table(&nodes_text, "nodes.csv").unwrap();
        let r = read_run(&run, &nodes, &OpenSeesOptions::default()).unwrap();
        let t_parse = t1.elapsed();
        let bytes: usize = run.texts.iter().map(|t| t.0.len()).sum();
        eprintln!(
            "shared run_XYZ: {} bytes, {} steps x {} nodes x 3 files: read from disk {:?}, parsed {:?}",
            bytes,
            r.n_steps,
            r.n_nodes(),
            t_disk,
            t_parse
        );
    }
}
