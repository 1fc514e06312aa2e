//! CSV with a header row naming the columns (read without the `csv` crate: records are
//! plain numbers, so a quote-aware split is all it takes).
//!
//! * Delimiter: `,`, else `;` (then `0,02` decimal commas are accepted), else tab, else
//!   blanks. `#` comment lines above the header may give `dt=` and units.
//! * The time column is named `time`, `t`, `time_s`, `t_s`, `time (s)`, `time [ms]` ...;
//!   it must be strictly increasing and uniform within 1e-6 (relative).
//! * Every other column is a component, named as in the header without its units:
//!   `ns`/`ew`/`ud`, `n`/`e`/`u` and `z` get their orientation; `x`, `y` and anything else
//!   keep just the name.
//! * Units per column from a suffix: `acc (g)`, `ud [cm/s2]`, `accel_m_s2`, `ns_gal`,
//!   `x_g`; else the header comments; else [`ReadOptions::units`]; else an error.

use super::lex::{self, Grid};
use super::orient;
use super::text::{find_dt, is_comment, Hints};
use super::{begin, make_component, resolve_dt, resolve_units, same_dt, Stated};
use crate::input::{
    AccelUnits, Component, InputError, MotionFormat, ReadOptions, Record, RecordMetadata,
};

/// Reads a CSV record with a header row.
pub fn read_csv(text: &str, file: &str, options: &ReadOptions) -> Result<Record, InputError> {
    let text = begin(text, file)?;
    let lines = lex::split_lines(&text);
    let mut hints = Hints::default();
    let header = header_index(&lines, &mut hints).ok_or_else(|| no_header(file))?;
    let delim = Delimiter::detect(lines[header]);
    let columns = header_columns(lines[header], delim, header + 1, file)?;
    let table = read_rows(&lines, header + 1, &columns, delim, file)?;
    let mut notes = hints.notes.clone();
    let dt = table_dt(&table, &columns, &hints, options, file, &mut notes)?;
    let mut components = Vec::new();
    for (k, column) in columns.iter().enumerate() {
        if let Role::Accel { units } = &column.role {
            let stated = units.clone().or_else(|| hints.units.clone());
            let mut unit_notes = Vec::new();
            let units = resolve_units(stated, options, file, &mut unit_notes)
                .map_err(|e| with_column(e, &column.header))?;
            super::add_notes(&mut notes, unit_notes);
            components.push(to_component(column, dt, table.data[k].clone(), units));
        }
    }
    if components.is_empty() {
        return Err(InputError::at_line(
            file,
            header + 1,
            "no acceleration columns: only a time column is named",
        ));
    }
    let metadata = RecordMetadata {
        format: Some(MotionFormat::Csv),
        event: hints.first_text.clone().filter(|t| find_dt(t).is_none()),
        notes,
        ..RecordMetadata::default()
    };
    Ok(Record {
        metadata,
        components,
    })
}

/// Whether the top of a file looks like CSV with a header row.
pub(crate) fn looks_like(head: &[&str], csv_extension: bool) -> bool {
    let mut body = head
        .iter()
        .map(|l| l.trim())
        .filter(|l| !l.is_empty() && !is_comment(l));
    let (Some(header), Some(first_row)) = (body.next(), body.next()) else {
        return false;
    };
    let delim = Delimiter::detect(header);
    let names = delim.header_fields(header);
    let values: Vec<&str> = delim.row_fields(first_row).collect();
    let numeric_row = !values.is_empty() && values.iter().all(|v| parse_cell(v, delim).is_ok());
    let text_header = names.iter().any(|n| parse_cell(n, delim).is_err());
    if !(numeric_row && text_header && names.len() == values.len()) {
        return false;
    }
    let named_time = names
        .iter()
        .any(|n| is_time_name(&split_name(n).0.to_ascii_lowercase()));
    csv_extension || named_time || (delim != Delimiter::Blank && names.len() >= 2)
}

fn no_header(file: &str) -> InputError {
    InputError::in_file(
        file,
        "no header row: expected a first line naming the columns, e.g. 'time,acc (g)'",
    )
}

/// The header row's index; `#` comments above it feed the hints.
fn header_index(lines: &[&str], hints: &mut Hints) -> Option<usize> {
    for (i, line) in lines.iter().enumerate() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if !is_comment(t) {
            return Some(i);
        }
        hints.read(t, i + 1);
    }
    None
}

/// How fields are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Delimiter {
    Comma,
    Semicolon,
    Tab,
    Blank,
}

impl Delimiter {
    fn detect(header: &str) -> Delimiter {
        if header.contains(',') {
            Delimiter::Comma
        } else if header.contains(';') {
            Delimiter::Semicolon
        } else if header.contains('\t') {
            Delimiter::Tab
        } else {
            Delimiter::Blank
        }
    }

    /// Header names, unquoted. Tab-separated names may contain blanks (`acc (g)`).
    fn header_fields(self, line: &str) -> Vec<String> {
        match self {
            Delimiter::Comma => quoted_split(line, ',').map(unquote).collect(),
            Delimiter::Semicolon => quoted_split(line, ';').map(unquote).collect(),
            Delimiter::Tab => line
                .split('\t')
                .map(str::trim)
                .filter(|f| !f.is_empty())
                .map(unquote)
                .collect(),
            Delimiter::Blank => attach_units(line.split_whitespace()),
        }
    }

    /// The cells of a data row. Runs of tabs or blanks count as one separator: empty
    /// cells between tabs are layout, not missing data.
    fn row_fields(self, line: &str) -> Box<dyn Iterator<Item = &str> + '_> {
        match self {
            Delimiter::Comma => Box::new(quoted_split(line, ',')),
            Delimiter::Semicolon => Box::new(quoted_split(line, ';')),
            Delimiter::Tab | Delimiter::Blank => Box::new(line.split_whitespace()),
        }
    }
}

/// Blank-separated names: a `(g)` or `[cm/s2]` word belongs to the name before it.
fn attach_units<'a>(words: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for word in words {
        match names.last_mut() {
            Some(last) if word.starts_with(['(', '[']) => {
                last.push(' ');
                last.push_str(word);
            }
            _ => names.push(unquote(word)),
        }
    }
    names
}

/// Splits at `delim` outside double quotes.
fn quoted_split(line: &str, delim: char) -> impl Iterator<Item = &str> {
    let mut rest = Some(line);
    std::iter::from_fn(move || {
        let s = rest?;
        let mut in_quotes = false;
        for (i, c) in s.char_indices() {
            match c {
                '"' => in_quotes = !in_quotes,
                c if c == delim && !in_quotes => {
                    rest = Some(&s[i + c.len_utf8()..]);
                    return Some(&s[..i]);
                }
                _ => {}
            }
        }
        rest = None;
        Some(s)
    })
}

fn unquote(field: &str) -> String {
    let t = field.trim();
    match t.strip_prefix('"').and_then(|t| t.strip_suffix('"')) {
        Some(inner) => inner.replace("\"\"", "\""),
        None => t.to_owned(),
    }
}

/// A cell as a number; `;`-separated files may use decimal commas.
fn parse_cell(cell: &str, delim: Delimiter) -> Result<f64, lex::NumError> {
    let t = cell.trim().trim_matches('"');
    match lex::parse_number(t) {
        Err(lex::NumError::NotNumber) if delim == Delimiter::Semicolon && t.contains(',') => {
            lex::parse_number(&t.replace(',', "."))
        }
        other => other,
    }
}

/// What a column holds.
#[derive(Debug, Clone)]
enum Role {
    /// Time, multiplied by `scale` to get seconds.
    Time { scale: f64 },
    /// Acceleration, with the units its name states.
    Accel { units: Option<Stated> },
}

#[derive(Debug, Clone)]
struct Column {
    header: String,
    name: String,
    role: Role,
}

fn header_columns(
    line: &str,
    delim: Delimiter,
    line_no: usize,
    file: &str,
) -> Result<Vec<Column>, InputError> {
    let names = delim.header_fields(line);
    if names.iter().all(|n| parse_cell(n, delim).is_ok()) {
        return Err(InputError::at_line(
            file,
            line_no,
            "expected a header row naming the columns (e.g. 'time,acc (g)'), found numbers; headerless \
             numbers are read as plain text",
        ));
    }
    let mut time_seen = false;
    names
        .iter()
        .enumerate()
        .map(|(k, header)| {
            let column = Column::from_header(header, k, line_no, file)?;
            let is_time = matches!(column.role, Role::Time { .. });
            let column = if is_time && time_seen {
                column.into_accel(line_no, file)?
            } else {
                column
            };
            time_seen |= is_time;
            Ok(column)
        })
        .collect()
}

impl Column {
    fn from_header(
        header: &str,
        index: usize,
        line_no: usize,
        file: &str,
    ) -> Result<Column, InputError> {
        let (base, suffix) = split_name(header);
        let key = base.to_ascii_lowercase();
        let name = if base.is_empty() {
            format!("column {}", index + 1)
        } else {
            base.to_owned()
        };
        if let (true, Some(scale)) = (is_time_name(&key), time_scale(suffix)) {
            return Ok(Column {
                header: header.to_owned(),
                name,
                role: Role::Time { scale },
            });
        }
        let units = accel_units(header, suffix, line_no, file)?;
        Ok(Column {
            header: header.to_owned(),
            name,
            role: Role::Accel { units },
        })
    }

    /// A second time-like column is data.
    fn into_accel(self, line_no: usize, file: &str) -> Result<Column, InputError> {
        let suffix = split_name(&self.header).1;
        let units = accel_units(&self.header, suffix, line_no, file)?;
        Ok(Column {
            role: Role::Accel { units },
            ..self
        })
    }
}

fn accel_units(
    header: &str,
    suffix: Option<&str>,
    line_no: usize,
    file: &str,
) -> Result<Option<Stated>, InputError> {
    let Some(suffix) = suffix else {
        return Ok(None);
    };
    let units = super::parse_units_loose(suffix).ok_or_else(|| {
        InputError::at_line(
            file,
            line_no,
            format!(
                "column '{header}': unknown units {}; name them g, gal, cm/s2 or m/s2 (e.g. 'acc (g)')",
                lex::quote(suffix)
            ),
        )
    })?;
    Ok(Some(Stated {
        units,
        source: format!("the column name '{header}'"),
    }))
}

fn is_time_name(key: &str) -> bool {
    matches!(
        key,
        "time" | "t" | "times" | "sec" | "secs" | "seconds" | "time_s" | "t_s"
    )
}

/// Seconds per unit of a time column's suffix; None when the suffix is not a time unit.
fn time_scale(suffix: Option<&str>) -> Option<f64> {
    match suffix.map(|s| s.trim().to_ascii_lowercase()).as_deref() {
        None | Some("s" | "sec" | "secs" | "seconds" | "second") => Some(1.0),
        Some("ms" | "msec") => Some(0.001),
        Some(_) => None,
    }
}

/// `acc (g)` -> (`acc`, `g`); `ud [cm/s2]` -> (`ud`, `cm/s2`); `accel_m_s2` -> (`accel`, `m/s2`).
fn split_name(header: &str) -> (&str, Option<&str>) {
    let t = header.trim();
    for (open, close) in [('(', ')'), ('[', ']'), ('{', '}')] {
        if let Some(body) = t.strip_suffix(close) {
            if let Some(p) = body.rfind(open) {
                return (body[..p].trim(), Some(body[p + 1..].trim()));
            }
        }
    }
    const SUFFIXES: [(&str, &str); 15] = [
        ("_m_s2", "m/s2"),
        ("_m_s^2", "m/s2"),
        ("_mps2", "m/s2"),
        ("_ms2", "m/s2"),
        ("_m/s2", "m/s2"),
        ("_m/s^2", "m/s2"),
        ("_cm_s2", "cm/s2"),
        ("_cms2", "cm/s2"),
        ("_cm/s2", "cm/s2"),
        ("_gal", "gal"),
        ("_g", "g"),
        ("_ms", "ms"),
        ("_sec", "s"),
        ("_s", "s"),
        ("_msec", "ms"),
    ];
    let lower = t.to_ascii_lowercase();
    SUFFIXES
        .iter()
        .find(|(s, _)| lower.ends_with(s) && lower.len() > s.len())
        .map_or((t, None), |(s, units)| {
            (&t[..t.len() - s.len()], Some(*units))
        })
}

/// The cells, column by column, and each row's line number.
struct Cells {
    data: Vec<Vec<f64>>,
    row_lines: Vec<usize>,
}

fn read_rows(
    lines: &[&str],
    from: usize,
    columns: &[Column],
    delim: Delimiter,
    file: &str,
) -> Result<Cells, InputError> {
    let n = columns.len();
    let mut data: Vec<Vec<f64>> = (0..n)
        .map(|_| Vec::with_capacity(lines.len() - from))
        .collect();
    let mut row_lines = Vec::with_capacity(lines.len() - from);
    for (i, line) in lines.iter().enumerate().skip(from) {
        let t = line.trim();
        if t.is_empty() || is_comment(t) {
            continue;
        }
        read_row(line, i + 1, columns, delim, &mut data, file)?;
        row_lines.push(i + 1);
    }
    if row_lines.is_empty() {
        return Err(InputError::in_file(
            file,
            format!("no data rows after the header (line {from})"),
        ));
    }
    Ok(Cells { data, row_lines })
}

fn read_row(
    line: &str,
    line_no: usize,
    columns: &[Column],
    delim: Delimiter,
    data: &mut [Vec<f64>],
    file: &str,
) -> Result<(), InputError> {
    let mut count = 0;
    let mut fields = delim.row_fields(line).peekable();
    while let Some(cell) = fields.next() {
        // A trailing delimiter leaves one empty cell past the last column.
        if count == columns.len() && cell.trim().is_empty() && fields.peek().is_none() {
            break;
        }
        let Some(column) = columns.get(count) else {
            return Err(InputError::at_line(
                file,
                line_no,
                format!(
                    "more fields than the {} columns the header names",
                    columns.len()
                ),
            ));
        };
        if cell.trim().is_empty() {
            return Err(InputError::at_line(
                file,
                line_no,
                format!("empty cell in column '{}'", column.header),
            ));
        }
        let value = parse_cell(cell, delim).map_err(|kind| {
            let bad = lex::BadToken {
                token: cell.trim().to_owned(),
                kind,
            };
            InputError::at_line(
                file,
                line_no,
                bad.message(&format!("a number in column '{}'", column.header)),
            )
        })?;
        data[count].push(value);
        count += 1;
    }
    if count < columns.len() {
        return Err(InputError::at_line(
            file,
            line_no,
            format!(
                "{count} field(s), but the header names {} columns",
                columns.len()
            ),
        ));
    }
    Ok(())
}

/// dt from the time column (checked), else the header comments or the caller.
fn table_dt(
    table: &Cells,
    columns: &[Column],
    hints: &Hints,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<f64, InputError> {
    let time = columns.iter().enumerate().find_map(|(k, c)| match c.role {
        Role::Time { scale } => Some((k, scale)),
        Role::Accel { .. } => None,
    });
    let Some((k, scale)) = time else {
        let missing =
            "no time column (named time, t, time_s or t_s) and no dt: give the sample interval (dt)";
        return resolve_dt(hints.dt, options, file, notes, missing);
    };
    let times: Vec<f64> = table.data[k].iter().map(|t| t * scale).collect();
    let dt = time_step(&times, &table.row_lines, file)?;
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
    if times[0] != 0.0 {
        notes.push(format!(
            "the time column starts at {} s; samples count from there",
            lex::show(times[0])
        ));
    }
    Ok(dt)
}

fn time_step(times: &[f64], row_lines: &[usize], file: &str) -> Result<f64, InputError> {
    match lex::time_grid(times) {
        Grid::Uniform { dt, .. } => Ok(dt),
        Grid::NotIncreasing(i) => Err(InputError::at_line(
            file,
            row_lines[i],
            "time must increase strictly: this line's time is not larger than the one before",
        )),
        Grid::NotUniform { at, step, dt } => Err(InputError::at_line(
            file,
            row_lines[at],
            format!(
                "time step to this line is {} s, not {} s: samples must be uniform within {:e}",
                lex::show(step),
                lex::show(dt),
                lex::TIME_STEP_TOL
            ),
        )),
        Grid::TooShort if times.len() == 2 => {
            super::check_dt(times[1] - times[0], file, Some(row_lines[1]))
        }
        Grid::TooShort => Err(InputError::in_file(
            file,
            "one data row: at least two are needed to know dt",
        )),
    }
}

fn to_component(column: &Column, dt: f64, values: Vec<f64>, units: AccelUnits) -> Component {
    let orientation = orient::orientation(&column.name);
    make_component(
        column.name.clone(),
        orientation,
        dt,
        values,
        units.to_m_s2(),
    )
}

/// Puts the column into a units error so the user knows which one.
fn with_column(e: InputError, header: &str) -> InputError {
    match e {
        InputError::InFile { file, message } => InputError::InFile {
            file,
            message: format!("column '{header}': {message}"),
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Record, InputError> {
        read_csv(text, "t.csv", &ReadOptions::default())
    }

    #[test]
    fn chopra_style_time_and_acc_in_g() {
        let r = read("time,acc (g)\n0,0\n0.02,0.0063\n0.04,-6.00E-05\n0.06,0\n").unwrap();
        let c = &r.components[0];
        assert_eq!(c.name, "acc");
        assert!((c.dt_s - 0.02).abs() < 1e-12);
        assert!((c.accel_m_s2[2] + 6.0e-5 * 9.80665).abs() < 1e-15);
    }

    #[test]
    fn named_components_and_unit_suffixes() {
        let text = "# recorded somewhere\nt_s;ns_gal;ew [m/s2];ud (g);x (gal)\n0;1;1;1;1\n0,01;2;2;2;2\n0,02;3;3;3;3\n";
        let r = read(text).unwrap();
        let names: Vec<&str> = r.components.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["ns", "ew", "ud", "x"]);
        assert_eq!(r.components[0].azimuth_deg, Some(0.0));
        assert_eq!(r.components[0].accel_m_s2[0], 0.01);
        assert!(r.components[2].vertical);
        assert_eq!(r.components[3].accel_m_s2[2], 0.03);
        assert_eq!(r.components[1].accel_m_s2[2], 3.0);
        assert_eq!(r.components[1].dt_s, 0.01);
    }

    #[test]
    fn no_time_column_uses_dt_from_comment_and_quoted_names() {
        let r = read("# dt = 0.005\n\"accel_m_s2\",\"z_g\"\n1,2\n3,4,\n").unwrap();
        assert_eq!(r.components.len(), 2);
        assert_eq!(r.components[0].dt_s, 0.005);
        assert!(r.components[1].vertical);
    }

    #[test]
    fn errors_name_the_line_and_column() {
        let e = read("time,acc\n0,1\n0.01,2\n").unwrap_err().to_string();
        assert!(
            e.contains("column 'acc'") && e.contains("give units"),
            "{e}"
        );
        let e = read("time,acc (g)\n0,1\n0.01,two\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3") && e.contains("'two'") && e.contains("column 'acc (g)'"),
            "{e}"
        );
        let e = read("time,acc (g)\n0,1\n0.01,\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("empty cell"), "{e}");
        let e = read("time,acc (g)\n0,1\n0.01,1,5\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("more fields"), "{e}");
        let e = read("time,acc (g)\n0,1\n0.01\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("1 field(s)"), "{e}");
        let e = read("time,acc (g)\n0,1\n0.01,1\n0.02,1\n0.04,1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 5") && e.contains("not 0.01 s"), "{e}");
        let e = read("time,acc (g)\n0,1\n0.01,1\n0.01,1\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4") && e.contains("increase strictly"),
            "{e}"
        );
        let e = read("time,acc (mg)\n0,1\n0.01,1\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 1") && e.contains("unknown units 'mg'"),
            "{e}"
        );
        let e = read("time,acc (g)\n0,1\n0.01,NaN\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3") && e.contains("'NaN' is not a finite"),
            "{e}"
        );
        let e = read("acc (g)\n1\n2\n").unwrap_err().to_string();
        assert!(
            e.contains("no time column") && e.contains("sample interval (dt)"),
            "{e}"
        );
        let e = read("time,acc (g)\n").unwrap_err().to_string();
        assert!(e.contains("no data rows"), "{e}");
    }

    #[test]
    fn names_split_from_units() {
        assert_eq!(split_name("acc (g)"), ("acc", Some("g")));
        assert_eq!(split_name("accel_m_s2"), ("accel", Some("m/s2")));
        assert_eq!(split_name("ud [cm/s2]"), ("ud", Some("cm/s2")));
        assert_eq!(split_name("ns_gal"), ("ns", Some("gal")));
        assert_eq!(split_name("time_s"), ("time", Some("s")));
        assert_eq!(split_name("x"), ("x", None));
    }
}
