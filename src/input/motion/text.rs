//! Plain text: columns of numbers under optional header or comment lines.
//!
//! * Comment lines start with `#`, `%`, `;`, `!` or `//`, anywhere; non-numeric lines
//!   above the first line of numbers are header text. Both are searched for `dt=0.02`
//!   (also `time step`, `sampling interval`, `sampling rate 100 Hz`) and for units
//!   (`acc. in cm/s/s`, `units: g`, `acceleration in gal`).
//! * A first numeric line shorter than the lines below it (`0.02 0.50` above lines of 5
//!   values) is a `dt [x]` or `npts dt` line, as in hand-made files.
//! * Fields are separated by blanks, tabs or commas; signs split glued fields.
//! * Column layout: see the module docs of `motion` (policies).

use super::lex::{self, Grid, TIME_STEP_TOL};
use super::orient::{self, Orientation};
use super::{begin, make_component, resolve_dt, resolve_units, same_dt, Stated, StatedDt};
use crate::input::{Component, InputError, MotionFormat, ReadOptions, Record, RecordMetadata};

/// Reads a plain-text record (one or more columns of numbers).
pub fn read_plain_text(
    text: &str,
    file: &str,
    options: &ReadOptions,
) -> Result<Record, InputError> {
    let text = begin(text, file)?;
    let lines = lex::split_lines(&text);
    let table = Table::scan(&lines, file)?;
    let mut notes = table.hints.notes.clone();
    let header_row = HeaderRow::find(&table);
    let data = &table.rows[usize::from(header_row.is_some())..];
    let stated_dt = header_row.as_ref().map(|h| h.dt).or(table.hints.dt);
    if let Some(h) = &header_row {
        notes.push(h.note());
    }
    let layout = Layout::decide(&table, data, file)?;
    let units = resolve_units(table.hints.units.clone(), options, file, &mut notes)?;
    let first_value = data[0].start;
    let components = match layout {
        Layout::Series { per_line } => {
            if per_line > 1 {
                notes.push(format!(
                    "one series written {per_line} values per line, read in row order"
                ));
            }
            let mut values = table.values[first_value..].to_vec();
            if let Some(npts) = header_row.as_ref().and_then(|h| h.npts) {
                check_declared(&mut values, npts, data, file, &mut notes)?;
            }
            let dt = resolve_dt(stated_dt, options, file, &mut notes, MISSING_DT)?;
            let name = series_name(&table, file);
            let orientation = orient::orientation(&name);
            vec![make_component(
                name,
                orientation,
                dt,
                values,
                units.to_m_s2(),
            )]
        }
        Layout::TimeColumns { columns, dt, t0 } => {
            check_time_dt(dt, stated_dt, options, file, &mut notes)?;
            if t0 != 0.0 {
                notes.push(format!(
                    "the time column starts at {} s; samples count from there",
                    lex::show(t0)
                ));
            }
            notes.push("first column read as time".to_owned());
            let names = column_names(&table, file, columns - 1);
            split_columns(
                &table.values[first_value..],
                columns,
                1,
                names,
                dt,
                units.to_m_s2(),
            )
        }
        Layout::Components { columns } => {
            notes.push(format!(
                "{columns} columns without a time column, read as {columns} components"
            ));
            let dt = resolve_dt(stated_dt, options, file, &mut notes, MISSING_DT_COMPONENTS)?;
            let names = (1..=columns).map(|k| format!("column {k}")).collect();
            split_columns(
                &table.values[first_value..],
                columns,
                0,
                names,
                dt,
                units.to_m_s2(),
            )
        }
    };
    let metadata = RecordMetadata {
        format: Some(MotionFormat::PlainText),
        event: table.hints.first_text.clone(),
        notes,
        ..RecordMetadata::default()
    };
    Ok(Record {
        metadata,
        components,
    })
}

const MISSING_DT: &str =
    "no dt: a one-column file needs the sample interval (dt) (or a header line like '# dt=0.01')";
const MISSING_DT_COMPONENTS: &str =
    "no dt: columns without a time column need the sample interval (dt) (or a header line like '# dt=0.01')";

/// Whether the top of a file looks like plain columns of numbers.
pub(crate) fn looks_like(head: &[&str]) -> bool {
    let body: Vec<&str> = head
        .iter()
        .map(|l| l.trim())
        .filter(|l| !l.is_empty() && !is_comment(l))
        .collect();
    let Some(first) = body.iter().position(|l| lex::is_numeric_line(l)) else {
        return false;
    };
    // A later line with a value too large to be finite is still a line of this file (the
    // reader names it), not a sign of another format.
    first <= 10 && body[first..].iter().all(|l| lex::is_number_shaped_line(l))
}

pub(crate) fn is_comment(trimmed: &str) -> bool {
    trimmed.starts_with(['#', '%', ';', '!']) || trimmed.starts_with("//")
}

/// One line of numbers: its 1-based line number and where its values sit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Row {
    line: usize,
    start: usize,
    count: usize,
}

/// All numbers of the file in row order, and what the header text said.
struct Table {
    values: Vec<f64>,
    rows: Vec<Row>,
    hints: Hints,
}

impl Table {
    fn scan(lines: &[&str], file: &str) -> Result<Table, InputError> {
        let mut values = Vec::with_capacity(lines.len() * 2);
        let mut rows: Vec<Row> = Vec::with_capacity(lines.len());
        let mut hints = Hints::default();
        for (i, line) in lines.iter().enumerate() {
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            if is_comment(t) {
                hints.read(t, i + 1);
                continue;
            }
            let start = values.len();
            match lex::parse_free(line, &mut values) {
                // A line of bare separators (",,,") holds nothing.
                Ok(0) => {}
                Ok(count) => rows.push(Row {
                    line: i + 1,
                    start,
                    count,
                }),
                // Text above the numbers is header; a line of numbers with one that is
                // not finite (`1e309`) is a data line with a bad value.
                Err(_) if rows.is_empty() && !lex::is_number_shaped_line(t) => hints.read(t, i + 1),
                Err(bad) => {
                    let message = bad.message("numbers; mark comment lines with #, %, ; or !");
                    return Err(InputError::at_line(file, i + 1, message));
                }
            }
        }
        if rows.is_empty() {
            return Err(InputError::in_file(
                file,
                "no lines of numbers: expected one or two columns of numbers",
            ));
        }
        Ok(Table {
            values,
            rows,
            hints,
        })
    }

    /// Column `k` of rows laid out `columns` wide.
    fn column(&self, rows: &[Row], columns: usize, k: usize) -> Vec<f64> {
        let first = rows[0].start;
        self.values[first..]
            .iter()
            .skip(k)
            .step_by(columns)
            .copied()
            .collect()
    }
}

/// dt, units and the first text line found in header and comment lines.
#[derive(Debug, Clone, Default)]
pub(crate) struct Hints {
    /// A dt stated in the text.
    pub dt: Option<StatedDt>,
    /// Units stated in the text (None when two lines disagree).
    pub units: Option<Stated>,
    units_conflict: bool,
    /// The first header text, as a title.
    pub first_text: Option<String>,
    /// A component name the text gives (`NS component`).
    pub component: Option<String>,
    /// What the reader should tell the user about the hints.
    pub notes: Vec<String>,
}

impl Hints {
    /// Takes what a header or comment line says.
    pub fn read(&mut self, line: &str, line_no: usize) {
        let text = line.trim_start_matches(['#', '%', ';', '!', '/']).trim();
        if self.first_text.is_none() && !text.is_empty() {
            self.first_text = Some(text.to_owned());
        }
        if self.component.is_none() {
            self.component = orient::component_from_text(text).map(str::to_owned);
        }
        if self.dt.is_none() {
            self.dt = find_dt(text).map(|dt_s| StatedDt {
                dt_s,
                line: Some(line_no),
            });
        }
        if let Some(units) = find_units(text) {
            self.add_units(units, line_no);
        }
    }

    fn add_units(&mut self, units: crate::input::AccelUnits, line_no: usize) {
        match &self.units {
            _ if self.units_conflict => {}
            Some(s) if s.units != units => {
                self.notes.push(format!(
                    "the header states two different units (lines {} and {line_no}); they are ignored",
                    s.source.trim_start_matches("header line ")
                ));
                self.units = None;
                self.units_conflict = true;
            }
            Some(_) => {}
            None => {
                self.units = Some(Stated {
                    units,
                    source: format!("header line {line_no}"),
                });
            }
        }
    }
}

/// `dt=0.02`, `DT: 0.005 sec`, `time step 0.01 s`, `sampling rate 100 Hz`.
pub(crate) fn find_dt(text: &str) -> Option<f64> {
    let up = text.to_ascii_uppercase();
    const STEP_KEYS: [&str; 6] = [
        "TIME STEP",
        "TIMESTEP",
        "TIME INTERVAL",
        "SAMPLING INTERVAL",
        "SAMPLE INTERVAL",
        "DELTA T",
    ];
    const RATE_KEYS: [&str; 4] = [
        "SAMPLING RATE",
        "SAMPLE RATE",
        "SAMPLING FREQUENCY",
        "SAMPLING FREQ",
    ];
    let dt_key = word_positions(&up, "DT").find_map(|p| value_after(&up[p + 2..], true));
    let step = || {
        STEP_KEYS.iter().find_map(|k| {
            up.find(k)
                .and_then(|p| value_after(&up[p + k.len()..], false))
        })
    };
    let rate = || {
        RATE_KEYS
            .iter()
            .find_map(|k| {
                up.find(k)
                    .and_then(|p| value_after(&up[p + k.len()..], false))
            })
            .map(|(hz, _)| (1.0 / hz, ""))
    };
    let (value, unit) = dt_key.or_else(step).or_else(rate)?;
    let dt = if unit.starts_with("MS") {
        value / 1000.0
    } else {
        value
    };
    (dt.is_finite() && dt > 0.0).then_some(dt)
}

/// Positions of `word` not inside a longer word.
fn word_positions<'a>(up: &'a str, word: &'a str) -> impl Iterator<Item = usize> + 'a {
    let b = up.as_bytes();
    up.match_indices(word).map(|(i, _)| i).filter(move |&i| {
        let after = i + word.len();
        (i == 0 || !b[i - 1].is_ascii_alphanumeric())
            && (after >= b.len() || !b[after].is_ascii_alphabetic())
    })
}

/// The number after a key (`= 0.02 sec`) and the word after it; `need_sign` asks for an
/// `=` or `:` so that a bare "dt" in prose is not taken.
fn value_after(rest: &str, need_sign: bool) -> Option<(f64, &str)> {
    let rest = rest.trim_start();
    let rest = match rest.strip_prefix(['=', ':']) {
        Some(r) => r.trim_start(),
        None if need_sign => return None,
        None => rest.strip_prefix("IS ").unwrap_or(rest).trim_start(),
    };
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '+' | '-' | 'E')))
        .unwrap_or(rest.len());
    let value = lex::parse_number(rest[..end].trim_end_matches('.')).ok()?;
    Some((value, rest[end..].trim_start()))
}

/// `acc. in cm/s/s`, `Acc. in cm/sec^2`, `units: g`, `acceleration in gal`.
pub(crate) fn find_units(text: &str) -> Option<crate::input::AccelUnits> {
    const KEYS: [&str; 13] = [
        "ACC. IN ",
        "ACC IN ",
        "ACCEL. IN ",
        "ACCEL IN ",
        "ACCELERATION IN ",
        "ACCELERATIONS IN ",
        "UNITS:",
        "UNITS =",
        "UNITS=",
        "UNITS ARE ",
        "UNITS OF ",
        "UNIT:",
        "UNIT=",
    ];
    let up = text.to_ascii_uppercase();
    KEYS.iter().find_map(|k| {
        let p = up.find(k)?;
        let word = text[p + k.len()..]
            .split(|c: char| c.is_whitespace() || c == ',')
            .find(|w| !w.is_empty())?;
        super::parse_units_loose(word)
    })
}

/// A first line that gives dt (and maybe npts) rather than data.
#[derive(Debug, Clone)]
struct HeaderRow {
    dt: StatedDt,
    npts: Option<usize>,
    ignored: Option<f64>,
    line: usize,
}

impl HeaderRow {
    /// `0.02 0.50` or `1559 0.02` above longer lines of data.
    fn find(table: &Table) -> Option<HeaderRow> {
        let (first, second) = (table.rows.first()?, table.rows.get(1)?);
        if first.count > 2 || first.count >= second.count {
            return None;
        }
        let v = &table.values[first.start..first.start + first.count];
        let plausible_dt = |x: f64| x > 0.0 && x <= 10.0 && x.fract() != 0.0;
        let count = |x: f64| (x >= 2.0 && x.fract() == 0.0 && x < 1e12).then_some(x as usize);
        let (dt, npts, ignored) = match *v {
            [a] if plausible_dt(a) => (a, None, None),
            [a, b] if count(a).is_some() && plausible_dt(b) => (b, count(a), None),
            [a, b] if plausible_dt(a) && count(b).is_some() => (a, count(b), None),
            [a, b] if plausible_dt(a) => (a, None, Some(b)),
            _ => return None,
        };
        Some(HeaderRow {
            dt: StatedDt {
                dt_s: dt,
                line: Some(first.line),
            },
            npts,
            ignored,
            line: first.line,
        })
    }

    fn note(&self) -> String {
        let mut note = format!(
            "line {} read as a header: dt = {} s",
            self.line,
            lex::show(self.dt.dt_s)
        );
        if let Some(n) = self.npts {
            note.push_str(&format!(", {n} points"));
        }
        if let Some(x) = self.ignored {
            note.push_str(&format!(
                " (its second value, {}, is ignored)",
                lex::show(x)
            ));
        }
        note
    }
}

/// How the numbers are arranged.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Layout {
    /// One series, `per_line` values per line.
    Series { per_line: usize },
    /// A time column and `columns - 1` components.
    TimeColumns { columns: usize, dt: f64, t0: f64 },
    /// Components side by side, no time column.
    Components { columns: usize },
}

impl Layout {
    fn decide(table: &Table, rows: &[Row], file: &str) -> Result<Layout, InputError> {
        let Some(first) = rows.first() else {
            return Err(InputError::in_file(
                file,
                "no data lines after the header line",
            ));
        };
        let c = first.count;
        check_row_lengths(rows, file)?;
        let last_short = rows.last().is_some_and(|r| r.count < c);
        if c == 1 || last_short {
            return Ok(Layout::Series { per_line: c });
        }
        let first_column = table.column(rows, c, 0);
        let grid = lex::time_grid(&first_column);
        match grid {
            Grid::NotIncreasing(at) if lex::time_going_back(&first_column, at) => {
                Err(InputError::at_line(
                    file,
                    rows[at].line,
                    format!(
                        "the first column is time (from {} s by {} s) but goes back here, from {} to {} s; \
                         a time column must increase by a constant step",
                        lex::show(first_column[0]),
                        lex::show(first_column[1] - first_column[0]),
                        lex::show(first_column[at - 1]),
                        lex::show(first_column[at])
                    ),
                ))
            }
            Grid::Uniform { dt, t0 } if lex::starts_near_zero(t0, dt) => {
                Ok(Layout::TimeColumns { columns: c, dt, t0 })
            }
            Grid::NotIncreasing(_) if c == 2 => Ok(Layout::Components { columns: 2 }),
            Grid::NotIncreasing(_) => Ok(Layout::Series { per_line: c }),
            Grid::TooShort if c > 2 => Ok(Layout::Series { per_line: c }),
            Grid::TooShort => Err(ambiguous(file, "there are too few lines to tell")),
            Grid::Uniform { t0, .. } => Err(ambiguous(
                file,
                &format!(
                    "the first column is a uniform grid but starts at {} s, not at 0",
                    lex::show(t0)
                ),
            )),
            Grid::NotUniform { at, step, dt } => Err(not_uniform(rows[at].line, step, dt, file)),
        }
    }
}

/// Every data line has the same count; only the last one of a wrapped series may be shorter.
fn check_row_lengths(rows: &[Row], file: &str) -> Result<(), InputError> {
    let c = rows[0].count;
    let last = rows.len() - 1;
    match rows.iter().enumerate().find(|(k, r)| r.count > c || (r.count < c && *k != last)) {
        Some((_, r)) => Err(InputError::at_line(
            file,
            r.line,
            format!(
                "{} values on this line but {c} on line {}; every data line needs the same number of values \
                 (only the last line of a wrapped series may be shorter)",
                r.count, rows[0].line
            ),
        )),
        None => Ok(()),
    }
}

fn ambiguous(file: &str, why: &str) -> InputError {
    InputError::in_file(
        file,
        format!(
            "cannot tell whether the first column is time or a component: {why}. Say which in a CSV header \
             row (e.g. 'time,acc (g)' or 'ns,ew') and read it as CSV"
        ),
    )
}

fn not_uniform(line: usize, step: f64, dt: f64, file: &str) -> InputError {
    InputError::at_line(
        file,
        line,
        format!(
            "the first column increases like time, but the step to this line is {} s, not {} s (a time column \
             must be uniform within {TIME_STEP_TOL:e}); if the columns are components, give them names in a \
             CSV header row",
            lex::show(step),
            lex::show(dt)
        ),
    )
}

/// A time column's dt against what the caller or the header says.
fn check_time_dt(
    dt: f64,
    stated: Option<StatedDt>,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<(), InputError> {
    if let Some(given) = options.dt_s.filter(|g| !same_dt(*g, dt)) {
        return Err(InputError::in_file(
            file,
            format!(
                "the time column steps by {} s but the dt given is {} s; leave dt out or fix the file",
                lex::show(dt),
                lex::show(given)
            ),
        ));
    }
    if let Some(s) = stated.filter(|s| !same_dt(s.dt_s, dt)) {
        notes.push(format!(
            "the header says dt = {} s; the time column's step {} s is used",
            lex::show(s.dt_s),
            lex::show(dt)
        ));
    }
    Ok(())
}

/// NPTS from a header line against the values found.
fn check_declared(
    values: &mut Vec<f64>,
    npts: usize,
    rows: &[Row],
    file: &str,
    notes: &mut Vec<String>,
) -> Result<(), InputError> {
    let last = rows[rows.len() - 1];
    if values.len() < npts {
        return Err(InputError::at_line(
            file,
            last.line,
            format!(
                "truncated: header declares {npts} points, found {}",
                values.len()
            ),
        ));
    }
    let extra = values.len() - npts;
    if extra == 0 {
        return Ok(());
    }
    // Only values after the last declared one on the same line count as padding.
    let first_value = rows[0].start;
    let npts_row = rows
        .iter()
        .find(|r| r.start - first_value + r.count >= npts)
        .copied()
        .unwrap_or(last);
    if npts_row != last {
        return Err(InputError::at_line(
            file,
            rows.iter().find(|r| r.start > npts_row.start).map_or(last.line, |r| r.line),
            format!("more values than declared: the header declares {npts} points; fix it or remove the extra lines"),
        ));
    }
    values.truncate(npts);
    notes.push(format!(
        "{extra} value(s) after the declared {npts} on the last line ignored (line padding)"
    ));
    Ok(())
}

/// The component name of a single series: from the header text, else the file name.
fn series_name(table: &Table, file: &str) -> String {
    table
        .hints
        .component
        .clone()
        .unwrap_or_else(|| super::file_stem(file))
}

fn column_names(table: &Table, file: &str, components: usize) -> Vec<String> {
    if components == 1 {
        vec![series_name(table, file)]
    } else {
        (2..=components + 1)
            .map(|k| format!("column {k}"))
            .collect()
    }
}

/// Splits row-major values into components, skipping `skip` leading columns (time).
fn split_columns(
    values: &[f64],
    columns: usize,
    skip: usize,
    names: Vec<String>,
    dt: f64,
    factor: f64,
) -> Vec<Component> {
    names
        .into_iter()
        .enumerate()
        .map(|(k, name)| {
            let column: Vec<f64> = values
                .iter()
                .skip(skip + k)
                .step_by(columns)
                .copied()
                .collect();
            let orientation = if skip == 0 {
                Orientation::default()
            } else {
                orient::orientation(&name)
            };
            make_component(name, orientation, dt, column, factor)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::AccelUnits;

    fn opts(dt: Option<f64>, units: Option<AccelUnits>) -> ReadOptions {
        ReadOptions {
            dt_s: dt,
            units,
            ..ReadOptions::default()
        }
    }

    fn read(text: &str, o: &ReadOptions) -> Result<Record, InputError> {
        read_plain_text(text, "t.txt", o)
    }

    #[test]
    fn two_columns_time_and_acceleration_with_tabs_and_no_final_newline() {
        let r = read(
            "0.00 \t 0.1 \n0.02 \t -0.2 \n0.04 \t 0.3 ",
            &opts(None, Some(AccelUnits::G)),
        )
        .unwrap();
        let c = &r.components[0];
        assert!((c.dt_s - 0.02).abs() < 1e-15);
        assert_eq!(c.accel_m_s2.len(), 3);
        assert!((c.accel_m_s2[1] + 0.2 * 9.80665).abs() < 1e-12);
    }

    #[test]
    fn a_value_too_large_to_be_finite_is_named_at_its_line_first_or_later() {
        let o = opts(Some(0.01), Some(AccelUnits::G));
        // On the first line it is not taken for a header (the series would lose a sample).
        let e = read("1e309\n0.1\n0.2\n0.3\n", &o).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("1e309"), "{e}");
        let e = read("0.1\n0.2\n1e309\n0.3\n", &o).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("1e309"), "{e}");
        // And a file with such a line is still seen as plain text.
        let lines = ["0.1", "0.2", "1e309", "0.3"];
        assert!(looks_like(&lines));
        assert!(!looks_like(&["Acceleration record", "of station X"]));
    }

    #[test]
    fn a_time_column_that_goes_back_is_named_as_time() {
        let o = opts(None, Some(AccelUnits::G));
        let e = read("0.00 0.1\n0.01 0.2\n0.02 0.3\n0.015 0.1\n0.04 0.2\n", &o)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4") && e.contains("goes back") && e.contains("from 0.02 to 0.015 s"),
            "{e}"
        );
        // Two components whose first happens to rise twice stay components.
        let r = read(
            "0.00 0.1\n0.02 0.2\n0.01 0.3\n",
            &opts(Some(0.01), Some(AccelUnits::G)),
        )
        .unwrap();
        assert_eq!(r.components.len(), 2);
    }

    #[test]
    fn two_components_without_time_dt_and_units_from_comments() {
        let text =
            "%Acc. in cm/sec^2 and dt=0.005 sec.\r\n1.0\t\t2.0\r\n-1.0\t\t3.0\r\n0.5\t\t-1.0\r\n";
        let r = read(text, &ReadOptions::default()).unwrap();
        assert_eq!(r.components.len(), 2);
        assert_eq!(r.components[0].dt_s, 0.005);
        assert_eq!(r.components[1].accel_m_s2, [0.02, 0.03, -0.01]);
    }

    #[test]
    fn dt_line_above_wrapped_series() {
        let text = ";acc. in cm/s/s, dt=0.02\n;NS  component, Peak given in unit [g]\n0.02 0.50\n\
                    1 2 3 4 5\n6 7 8 9 10\n11 12\n";
        let r = read(text, &ReadOptions::default()).unwrap();
        let c = &r.components[0];
        assert_eq!(c.accel_m_s2.len(), 12);
        assert_eq!(c.dt_s, 0.02);
        assert_eq!(c.name, "NS");
        assert_eq!(c.azimuth_deg, Some(0.0));
        assert!((c.accel_m_s2[11] - 0.12).abs() < 1e-15);
        assert!(
            r.metadata
                .notes
                .iter()
                .any(|n| n.contains("0.5, is ignored")),
            "{:?}",
            r.metadata.notes
        );
    }

    #[test]
    fn npts_dt_line_checks_the_count() {
        let o = opts(None, Some(AccelUnits::G));
        let ok = read("title\n6 0.01\n1 2 3 4\n5 6\n", &o).unwrap();
        assert_eq!(ok.components[0].accel_m_s2.len(), 6);
        let e = read("title\n7 0.01\n1 2 3 4\n5 6\n", &o)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4") && e.contains("truncated: header declares 7 points, found 6"),
            "{e}"
        );
        let e = read("title\n3 0.01\n1 2 3 4\n5 6\n", &o)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4") && e.contains("more values than declared"),
            "{e}"
        );
        let padded = read("title\n3 0.01\n1 2 3 0\n", &o).unwrap();
        assert_eq!(padded.components[0].accel_m_s2.len(), 3);
    }

    #[test]
    fn one_column_needs_dt() {
        let text = "1.0\n2.0\n3.0\n";
        let e = read(text, &opts(None, Some(AccelUnits::G)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("sample interval (dt)"), "{e}");
        let r = read(text, &opts(Some(0.01), Some(AccelUnits::G))).unwrap();
        assert_eq!(r.components[0].dt_s, 0.01);
        let e = read(text, &opts(Some(0.0), Some(AccelUnits::G)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("dt must be a positive"), "{e}");
        let e = read(text, &opts(Some(0.01), None)).unwrap_err().to_string();
        assert!(e.contains("give units: g, gal or m/s^2"), "{e}");
    }

    #[test]
    fn errors_name_the_line() {
        let o = opts(Some(0.01), Some(AccelUnits::G));
        let e = read("# c\n1.0\n2.0\nabc\n", &o).unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("'abc'"), "{e}");
        let e = read("1.0\n2.0\ninf\n", &o).unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("'inf' is not a finite number"),
            "{e}"
        );
        let e = read("1 2\n3 4 5\n6 7\n", &o).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains("3 values on this line but 2 on line 1"),
            "{e}"
        );
        let e = read(
            "0 1\n0.01 2\n0.02 3\n0.04 4\n",
            &opts(None, Some(AccelUnits::G)),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 4") && e.contains("not 0.01 s"), "{e}");
        let e = read("10 1\n10.01 2\n10.02 3\n", &opts(None, Some(AccelUnits::G)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot tell") && e.contains("CSV header"), "{e}");
        let e = read(
            "0 1\n0.01 2\n0.02 3\n",
            &opts(Some(0.005), Some(AccelUnits::G)),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("the dt given is 0.005"), "{e}");
        let e = read("# only comments\n", &o).unwrap_err().to_string();
        assert!(e.contains("no lines of numbers"), "{e}");
    }

    #[test]
    fn header_hints() {
        assert_eq!(find_dt("Acc. in cm/sec^2 and dt=0.005 sec."), Some(0.005));
        assert_eq!(find_dt("DT: 5 ms"), Some(0.005));
        assert_eq!(find_dt("sampling rate 200 Hz"), Some(0.005));
        assert_eq!(find_dt("width 3"), None);
        assert_eq!(find_units("acc. in cm/s/s"), Some(AccelUnits::Gal));
        assert_eq!(find_units("Peak given in unit [g]"), None);
        assert_eq!(find_units("units: m/s^2"), Some(AccelUnits::MPerS2));
    }
}
