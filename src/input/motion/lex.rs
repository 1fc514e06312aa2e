//! Number scanning shared by the readers: Fortran-style numbers, fields glued together
//! by their signs, fixed-width fields, line walking and time-column checks.
//!
//! Everything here works on borrowed slices of the file text, so reading a record is one
//! pass over its bytes with no per-line copies.

use std::borrow::Cow;

use crate::input::InputError;

/// Why a token is not a usable sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NumError {
    /// Not a number at all.
    NotNumber,
    /// A number, but NaN or infinite (or too large for f64).
    NotFinite,
}

/// Parses one number as data files write them: `1.5`, `-.1234E+00`, `+5`, `1.234D-03`
/// (Fortran double-precision exponent), `6.00E-05`.
pub(crate) fn parse_number(tok: &str) -> Result<f64, NumError> {
    let value = match tok.parse::<f64>() {
        Ok(v) => v,
        Err(_) => parse_fortran_d(tok)?,
    };
    // Rust's parser accepts "nan", "inf" and "infinity"; a record must not contain them.
    if value.is_finite() {
        Ok(value)
    } else {
        Err(NumError::NotFinite)
    }
}

/// Parses `1.234D-03`: the only spelling Rust's parser rejects that Fortran writes.
fn parse_fortran_d(tok: &str) -> Result<f64, NumError> {
    let bytes = tok.as_bytes();
    let Some(pos) = bytes.iter().position(|&b| b == b'd' || b == b'D') else {
        return Err(NumError::NotNumber);
    };
    // Only the exponent letter may be replaced; "1d" or "d5" are words, not numbers.
    if pos == 0 || pos + 1 >= bytes.len() {
        return Err(NumError::NotNumber);
    }
    let mut fixed = String::with_capacity(tok.len());
    fixed.push_str(&tok[..pos]);
    fixed.push('E');
    fixed.push_str(&tok[pos + 1..]);
    fixed.parse::<f64>().map_err(|_| NumError::NotNumber)
}

/// Parses a non-negative integer count such as an NPTS field.
pub(crate) fn parse_count(tok: &str) -> Option<usize> {
    let tok = tok.trim();
    let tok = tok.strip_prefix('+').unwrap_or(tok);
    if tok.is_empty() || !tok.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    tok.parse().ok()
}

/// Splits a whitespace-free token where a sign follows a digit or a decimal point:
/// `-0.12345-0.23456` -> `-0.12345`, `-0.23456`. A sign after an exponent letter stays.
pub(crate) struct GluedSplit<'a> {
    rest: &'a str,
}

impl<'a> Iterator for GluedSplit<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        if self.rest.is_empty() {
            return None;
        }
        let bytes = self.rest.as_bytes();
        let cut = (1..bytes.len())
            .find(|&i| {
                (bytes[i] == b'-' || bytes[i] == b'+')
                    && (bytes[i - 1].is_ascii_digit() || bytes[i - 1] == b'.')
            })
            .unwrap_or(bytes.len());
        let (head, tail) = self.rest.split_at(cut);
        self.rest = tail;
        Some(head)
    }
}

/// The tokens of a free-format data line: separated by whitespace or commas, with glued
/// fields split at their signs.
pub(crate) fn tokens(line: &str) -> impl Iterator<Item = &str> {
    line.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .flat_map(|t| GluedSplit { rest: t })
}

/// A bad token found while reading numbers, for the caller to turn into a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct BadToken {
    /// The token as it stands in the file.
    pub token: String,
    /// What is wrong with it.
    pub kind: NumError,
}

impl BadToken {
    fn new(token: &str, kind: NumError) -> BadToken {
        BadToken {
            token: token.to_owned(),
            kind,
        }
    }

    /// A message naming the token and what was expected instead.
    pub fn message(&self, expected: &str) -> String {
        let shown = quote(&self.token);
        match self.kind {
            NumError::NotFinite => format!("{shown} is not a finite number ({expected})"),
            NumError::NotNumber if self.token.contains('\u{FFFD}') => {
                format!("found bytes that are not text (not UTF-8) in {shown}; expected {expected}")
            }
            NumError::NotNumber => format!("expected {expected}, found {shown}"),
        }
    }
}

/// Quotes a token for a message, cut to a readable length.
pub(crate) fn quote(token: &str) -> String {
    const MAX: usize = 40;
    match token.char_indices().nth(MAX) {
        Some((cut, _)) => format!("'{}...'", &token[..cut]),
        None => format!("'{token}'"),
    }
}

/// Reads every number of a free-format line into `out`; on a bad token, `out` is left
/// as it was and the token is returned.
pub(crate) fn parse_free(line: &str, out: &mut Vec<f64>) -> Result<usize, BadToken> {
    let start = out.len();
    for tok in tokens(line) {
        match parse_number(tok) {
            Ok(v) => out.push(v),
            Err(kind) => {
                out.truncate(start);
                return Err(BadToken::new(tok, kind));
            }
        }
    }
    Ok(out.len() - start)
}

/// Whether every token of the line is a number (and there is at least one).
pub(crate) fn is_numeric_line(line: &str) -> bool {
    let mut any = false;
    for tok in tokens(line) {
        if parse_number(tok).is_err() {
            return false;
        }
        any = true;
    }
    any
}

/// Whether every token of the line is a number or a number too large to be finite
/// (`1e309`, `inf`, `NaN`): a data line with a bad value, not header text.
pub(crate) fn is_number_shaped_line(line: &str) -> bool {
    let mut any = false;
    for tok in tokens(line) {
        if parse_number(tok) == Err(NumError::NotNumber) {
            return false;
        }
        any = true;
    }
    any
}

/// A time column that increases uniformly from near 0 for its first `at` values and then
/// goes back (or stands still) at index `at`: time written out of order, not a component.
pub(crate) fn time_going_back(t: &[f64], at: usize) -> bool {
    if at < 3 {
        return false;
    }
    matches!(time_grid(&t[..at]), Grid::Uniform { dt, t0 } if starts_near_zero(t0, dt))
}

/// A repeated Fortran edit descriptor such as `8F10.5`, `(1E15.6)` or `16I5`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FixedFormat {
    /// Fields per line.
    pub per_line: usize,
    /// Characters per field.
    pub width: usize,
}

impl FixedFormat {
    /// Builds a format; widths of zero are refused so that field slicing always advances.
    pub fn new(per_line: usize, width: usize) -> Option<FixedFormat> {
        (per_line > 0 && width > 0 && per_line <= 1000 && width <= 100)
            .then_some(FixedFormat { per_line, width })
    }
}

/// Finds the first Fortran edit descriptor (`8F10.5`, `(8f9.6)`, `(1P5E15.7)`, `(10I8)`)
/// in a piece of header text.
pub(crate) fn find_fortran_format(text: &str) -> Option<FixedFormat> {
    let bytes = text.as_bytes();
    (0..bytes.len()).find_map(|i| {
        let at_word_start = i == 0 || !bytes[i - 1].is_ascii_alphanumeric();
        if at_word_start {
            descriptor_at(&bytes[i..])
        } else {
            None
        }
    })
}

/// Parses `[nP][,]rLw[.d]` at the start of `bytes`, where L is one of I F E D G.
fn descriptor_at(bytes: &[u8]) -> Option<FixedFormat> {
    let mut pos = 0;
    let digits = |from: usize| -> (Option<usize>, usize) {
        let end = from
            + bytes[from..]
                .iter()
                .take_while(|b| b.is_ascii_digit())
                .count();
        let value = std::str::from_utf8(&bytes[from..end])
            .ok()
            .and_then(|s| s.parse().ok());
        (value, end)
    };
    let (mut repeat, end) = digits(pos);
    pos = end;
    // A leading scale factor such as "1P" comes before the repeat count.
    if pos < bytes.len() && bytes[pos].eq_ignore_ascii_case(&b'P') && repeat.is_some() {
        pos += 1;
        if pos < bytes.len() && bytes[pos] == b',' {
            pos += 1;
        }
        let (r, end) = digits(pos);
        repeat = r;
        pos = end;
    }
    let letter = bytes.get(pos)?.to_ascii_uppercase();
    if !matches!(letter, b'I' | b'F' | b'E' | b'D' | b'G') {
        return None;
    }
    let (width, end) = digits(pos + 1);
    let width = width?;
    // "F10" alone could be a word ("F10 key"); a real/exp descriptor carries decimals.
    let decimals_follow = bytes.get(end) == Some(&b'.');
    if letter != b'I' && !decimals_follow {
        return None;
    }
    if letter == b'I' && bytes.get(end).is_some_and(|b| b.is_ascii_alphanumeric()) {
        return None;
    }
    FixedFormat::new(repeat.unwrap_or(1), width)
}

/// Reads a fixed-width data line into `out`. Falls back to free format when the line does
/// not fit the fields (hand-edited or re-spaced files), so a wrong stated format costs
/// nothing on files that also separate their fields by blanks.
pub(crate) fn parse_fixed(
    line: &str,
    format: FixedFormat,
    out: &mut Vec<f64>,
) -> Result<usize, BadToken> {
    let start = out.len();
    match fixed_fields(line, format, out) {
        Ok(n) => Ok(n),
        Err(Some(bad)) => {
            out.truncate(start);
            Err(bad)
        }
        Err(None) => {
            out.truncate(start);
            parse_free(line, out)
        }
    }
}

/// `Err(None)`: the line does not fit the format; `Err(Some)`: a field is NaN or infinite.
fn fixed_fields(
    line: &str,
    format: FixedFormat,
    out: &mut Vec<f64>,
) -> Result<usize, Option<BadToken>> {
    let line = line.trim_end();
    if !line.is_ascii() || line.len() > format.per_line * format.width {
        return Err(None);
    }
    let start = out.len();
    let mut pos = 0;
    while pos < line.len() {
        let end = (pos + format.width).min(line.len());
        let field = line[pos..end].trim();
        if field.is_empty() || field.contains(char::is_whitespace) {
            // A blank field before the line's end means the columns are not aligned.
            return Err(None);
        }
        match parse_number(field) {
            Ok(v) => out.push(v),
            Err(NumError::NotFinite) => {
                return Err(Some(BadToken::new(field, NumError::NotFinite)))
            }
            Err(NumError::NotNumber) => return Err(None),
        }
        pos = end;
    }
    Ok(out.len() - start)
}

/// Reads a data line, fixed-width when the header states a format.
pub(crate) fn parse_line(
    line: &str,
    format: Option<FixedFormat>,
    out: &mut Vec<f64>,
) -> Result<usize, BadToken> {
    match format {
        Some(f) => parse_fixed(line, f, out),
        None => parse_free(line, out),
    }
}

/// Case-insensitive `starts_with` without allocating (it runs on every data line).
pub(crate) fn starts_with_ci(text: &str, prefix: &str) -> bool {
    text.as_bytes()
        .get(..prefix.len())
        .is_some_and(|head| head.eq_ignore_ascii_case(prefix.as_bytes()))
}

/// Case-insensitive `contains` without allocating.
pub(crate) fn contains_ci(text: &str, needle: &str) -> bool {
    let n = needle.as_bytes();
    !n.is_empty()
        && text
            .as_bytes()
            .windows(n.len())
            .any(|w| w.eq_ignore_ascii_case(n))
}

/// Makes text from any reader's input uniform: drops a byte-order mark and trailing
/// Ctrl-Z (DOS end-of-file) padding, and turns old-Mac CR-only line ends into LF.
pub(crate) fn prepare(text: &str) -> Cow<'_, str> {
    let text = text.strip_prefix('\u{FEFF}').unwrap_or(text);
    let text = text.trim_end_matches('\u{1A}');
    if text.contains('\r') && !text.contains('\n') {
        Cow::Owned(text.replace('\r', "\n"))
    } else {
        Cow::Borrowed(text)
    }
}

/// The lines of a text without their line ends (LF or CRLF); a final line end does not
/// start an empty line. Index `i` is line `i + 1` of the file.
pub(crate) fn split_lines(text: &str) -> Vec<&str> {
    let body = text.strip_suffix('\n').unwrap_or(text);
    if body.is_empty() && text.is_empty() {
        return Vec::new();
    }
    body.split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect()
}

/// What a sequence of values declared by a header turned out to be.
#[derive(Debug)]
pub(crate) struct Declared {
    /// Exactly the declared number of values.
    pub values: Vec<f64>,
    /// Index of the first line after the values.
    pub next: usize,
    /// Values found on the last data line beyond the declared count (line padding).
    pub padding: usize,
}

/// Where to read a declared block of values and how to tell its end.
pub(crate) struct Block<'s> {
    /// Index of the first data line.
    pub start: usize,
    /// Number of values the header declares.
    pub npts: usize,
    /// Stated field layout, if any.
    pub format: Option<FixedFormat>,
    /// What the values are, for messages ("acceleration values of channel 2").
    pub what: &'s str,
}

/// Reads `block.npts` values starting at `block.start`, stopping early at a line for
/// which `is_end` holds. Fewer values than declared is an error naming the last line.
pub(crate) fn read_declared(
    lines: &[&str],
    block: &Block<'_>,
    file: &str,
    is_end: impl Fn(&str) -> bool,
) -> Result<Declared, InputError> {
    // A header may claim any count; never reserve more than the text could hold.
    let mut values = Vec::with_capacity(block.npts.min(lines.len().saturating_mul(16)));
    let mut i = block.start;
    let mut last_data_line = block.start;
    while values.len() < block.npts && i < lines.len() {
        let line = lines[i];
        if is_end(line) {
            break;
        }
        if !line.trim().is_empty() {
            parse_line(line, block.format, &mut values).map_err(|bad| {
                InputError::at_line(
                    file,
                    i + 1,
                    bad.message(&format!("{} (a number)", block.what)),
                )
            })?;
            last_data_line = i;
        }
        i += 1;
    }
    if values.len() < block.npts {
        return Err(InputError::at_line(
            file,
            (last_data_line + 1).min(lines.len().max(1)),
            format!(
                "truncated: header declares {} points, found {} ({} end here)",
                block.npts,
                values.len(),
                block.what
            ),
        ));
    }
    let padding = values.len() - block.npts;
    values.truncate(block.npts);
    Ok(Declared {
        values,
        next: i,
        padding,
    })
}

/// Errors when more numbers follow a declared block before the next text line: the
/// header's count is then probably wrong, and silently dropping samples could cut off
/// the strong part of a record.
pub(crate) fn refuse_extra_lines(
    lines: &[&str],
    from: usize,
    npts: usize,
    file: &str,
) -> Result<(), InputError> {
    for (i, line) in lines.iter().enumerate().skip(from) {
        if line.trim().is_empty() {
            continue;
        }
        if is_numeric_line(line) {
            return Err(InputError::at_line(
                file,
                i + 1,
                format!(
                    "more values than declared: the header declares {npts} points and they \
                     end on line {from}; fix NPTS or remove the extra lines"
                ),
            ));
        }
        return Ok(());
    }
    Ok(())
}

/// The outcome of testing whether a column is a uniform time grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Grid {
    /// Strictly increasing with a uniform step `dt`, first value `t0`.
    Uniform {
        /// The median step.
        dt: f64,
        /// The first time.
        t0: f64,
    },
    /// Some value is not larger than the one before it (index of that value).
    NotIncreasing(usize),
    /// Increasing, but the step before index `at` is `step` instead of `dt`.
    NotUniform {
        /// Index of the value after the odd step.
        at: usize,
        /// That step.
        step: f64,
        /// The median step.
        dt: f64,
    },
    /// Fewer than three values: nothing can be concluded.
    TooShort,
}

/// Relative tolerance on the steps of a time column.
pub(crate) const TIME_STEP_TOL: f64 = 1e-6;

/// Tests a time column: strictly increasing, and every step within 1e-6 (relative) of the
/// median step. Linear time.
pub(crate) fn time_grid(t: &[f64]) -> Grid {
    if t.len() < 3 {
        return Grid::TooShort;
    }
    if let Some(i) = (1..t.len()).find(|&i| t[i] <= t[i - 1]) {
        return Grid::NotIncreasing(i);
    }
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mid = steps.len() / 2;
    let dt = *steps.select_nth_unstable_by(mid, f64::total_cmp).1;
    let tol = TIME_STEP_TOL * dt;
    match (1..t.len()).find(|&i| ((t[i] - t[i - 1]) - dt).abs() > tol) {
        Some(at) => Grid::NotUniform {
            at,
            step: t[at] - t[at - 1],
            dt,
        },
        None => {
            // The mean step over the whole column, to 10 significant digits: a column
            // written as 0.00, 0.02, 0.04 ... gives dt = 0.02, not 0.019999999999999574.
            let mean = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
            let dt = format!("{mean:.9e}").parse().unwrap_or(mean);
            Grid::Uniform { dt, t0: t[0] }
        }
    }
}

/// Whether a grid's first time is "near zero": at zero or at most one and a half steps
/// later (a file may start at its first step instead of at zero).
pub(crate) fn starts_near_zero(t0: f64, dt: f64) -> bool {
    t0 >= -TIME_STEP_TOL * dt && t0 <= 1.5 * dt
}

/// Formats a number for a message without float noise (`0.02`, `5372`, `1e-12`).
pub(crate) fn show(v: f64) -> String {
    let plain = v == 0.0 || (1e-4..1e9).contains(&v.abs());
    let text = if plain {
        format!("{v:.9}")
    } else {
        format!("{v:.6e}")
    };
    let (mantissa, exponent) = match text.split_once('e') {
        Some((m, e)) => (m.to_owned(), format!("e{e}")),
        None => (text, String::new()),
    };
    let mantissa = if mantissa.contains('.') {
        mantissa
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_owned()
    } else {
        mantissa
    };
    format!("{mantissa}{exponent}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_every_spelling() {
        assert_eq!(parse_number("-.1234E+00"), Ok(-0.1234));
        assert_eq!(parse_number("1.234D-03"), Ok(1.234e-3));
        assert_eq!(parse_number("+5"), Ok(5.0));
        assert_eq!(parse_number("6.00E-05"), Ok(6.0e-5));
        assert_eq!(parse_number("NaN"), Err(NumError::NotFinite));
        assert_eq!(parse_number("inf"), Err(NumError::NotFinite));
        assert_eq!(parse_number("1e999"), Err(NumError::NotFinite));
        assert_eq!(parse_number("abc"), Err(NumError::NotNumber));
        assert_eq!(parse_number("d5"), Err(NumError::NotNumber));
        assert_eq!(parse_number("1d"), Err(NumError::NotNumber));
    }

    #[test]
    fn glued_fields_split_at_signs_but_not_exponents() {
        let t: Vec<&str> = tokens("-0.12345-0.23456 1.0E-03+2.5, 7").collect();
        assert_eq!(t, ["-0.12345", "-0.23456", "1.0E-03", "+2.5", "7"]);
    }

    #[test]
    fn fortran_formats_are_found_in_header_text() {
        let f = |s| find_fortran_format(s);
        assert_eq!(
            f("listed in the format of 8F10.5, i.e."),
            FixedFormat::new(8, 10)
        );
        assert_eq!(f("units=g. (02)Format=(8f9.6)"), FixedFormat::new(8, 9));
        assert_eq!(f("Format= (10I8)"), FixedFormat::new(10, 8));
        assert_eq!(f("(1P5E15.7)"), FixedFormat::new(5, 15));
        assert_eq!(f("Format=(1E15.6)"), FixedFormat::new(1, 15));
        assert_eq!(f("press F10 to go"), None);
    }

    #[test]
    fn fixed_width_reads_glued_fields_and_falls_back_to_free() {
        let mut out = Vec::new();
        let f9 = FixedFormat::new(8, 9).unwrap();
        parse_fixed("-1.123456-2.2345670.3000000", f9, &mut out).unwrap();
        assert_eq!(out, [-1.123456, -2.234567, 0.3]);
        out.clear();
        let i5 = FixedFormat::new(16, 5).unwrap();
        parse_fixed("    0    01304313043 3251", i5, &mut out).unwrap();
        assert_eq!(out, [0.0, 0.0, 13043.0, 13043.0, 3251.0]);
        out.clear();
        parse_fixed("1.0 2.0   3.0", FixedFormat::new(8, 10).unwrap(), &mut out).unwrap();
        assert_eq!(out, [1.0, 2.0, 3.0]);
        out.clear();
        let bad = parse_fixed(
            "     1.000       NaN",
            FixedFormat::new(8, 10).unwrap(),
            &mut out,
        );
        assert_eq!(bad.unwrap_err().kind, NumError::NotFinite);
        assert!(out.is_empty());
    }

    #[test]
    fn lines_handle_crlf_and_missing_final_newline() {
        assert_eq!(split_lines("a\r\nb\r\n"), ["a", "b"]);
        assert_eq!(split_lines("a\nb"), ["a", "b"]);
        assert_eq!(split_lines(""), Vec::<&str>::new());
        assert_eq!(prepare("\u{FEFF}a\rb\r\u{1A}\u{1A}"), "a\nb\n");
    }

    #[test]
    fn time_grids() {
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.02).collect();
        assert!(matches!(time_grid(&t), Grid::Uniform { .. }));
        assert_eq!(time_grid(&[0.0, 0.1, 0.1, 0.3]), Grid::NotIncreasing(2));
        assert!(matches!(
            time_grid(&[0.0, 0.1, 0.2, 0.35, 0.45]),
            Grid::NotUniform { at: 3, .. }
        ));
        assert_eq!(time_grid(&[0.0, 1.0]), Grid::TooShort);
    }

    #[test]
    fn case_insensitive_matching() {
        assert!(starts_with_ci("End-of-data", "END-OF"));
        assert!(!starts_with_ci("En", "END"));
        assert!(contains_ci("3251 points of accel", "POINTS OF"));
        assert!(!contains_ci("abc", ""));
    }

    #[test]
    fn numbers_in_messages() {
        assert_eq!(show(0.03 - 0.01), "0.02");
        assert_eq!(show(5372.0), "5372");
        assert_eq!(show(-0.0001), "-0.0001");
        assert_eq!(show(1e-12), "1e-12");
        assert_eq!(show(0.0), "0");
    }
}
