//! Earthquake records (accelerograms) in the formats strong-motion databases and users
//! produce, read into a [`Record`] with accelerations in m/s^2.
//!
//! [`read_record`] takes a file's bytes, detects the format from the content and
//! dispatches to one `read_<format>` function; [`detect_format`] runs the detection alone.
//! The name's extension is only a hint: `.csv` makes a blank-separated table with a header
//! row CSV, and `.AT2`, `.json`, `.V2`, `.NS` ... sharpen the error when nothing matches.
//!
//! # Formats
//!
//! | format | reader | notes |
//! |---|---|---|
//! | PEER NGA `.AT2` | [`read_peer_at2`] | NGA-West2 `NPTS=  5372, DT=   .0100 SEC,` (any spacing around `=` and `,`), the older `4096  0.0100  NPTS, DT`, a bare `1559 0.02` line, and text headers with `*** Begin data ***`; data start on the line after the NPTS/DT line |
//! | NIED K-NET / KiK-net ASCII | [`read_knet`] | acceleration = (counts − mean) × scale factor; the header's `Max. Acc.` is checked |
//! | COSMOS V1/V2 (v01.20) | [`read_cosmos`] | one or several channels; dt from real header #62 (ms), checked against the `approx NN secs` line |
//! | CSMIP/CDMG Volume 2 | [`read_dmg_v2`] | fixed-width headers (16I5, 8F10.3); only the acceleration block of each channel; also reads Caltech EERL Vol. II corrected accelerograms, their ancestor |
//! | plain text | [`read_plain_text`] | one column (dt given), time + acceleration, two components, or one series wrapped several values per line |
//! | CSV | [`read_csv`] | a header row naming the columns, units in the names (`acc (g)`, `ns_gal`, `ud [m/s2]`) |
//! | JSON | [`read_json`] | the two layouts below |
//!
//! ## JSON layouts
//!
//! ```json
//! {"dt_s": 0.01, "units": "g", "event": "Kobe 1995", "station": "KJMA",
//!  "components": [{"name": "NS", "azimuth_deg": 0, "accel": [0.0, 0.01, -0.02]},
//!                 {"name": "UD", "vertical": true, "accel": [0.0, 0.003, 0.001]}]}
//! ```
//!
//! or, for deck-axis records, `{"dt_s": 0.01, "units": "m/s^2", "x": [...], "y": [...],
//! "z": [...]}` (any of `x`, `y`, `z`; `z` is vertical). `units` is `g`, `gal` or `m/s^2`
//! (or any spelling [`AccelUnits::parse`] knows). Optional fields: `event`, `station`,
//! `start_time`; per component `dt_s`, `azimuth_deg`, `vertical`. Unknown fields are
//! errors, so a misspelt `dt` is caught rather than ignored.
//!
//! # Policies
//!
//! * **Units.** Taken from the file where it states them; else from
//!   [`ReadOptions::units`]; else an error asking for them. When both are given and
//!   differ, the caller wins and a note says so.
//! * **dt.** A time column, a header field or a `dt=` comment gives dt. A one-column file
//!   needs [`ReadOptions::dt_s`]. Where the file states dt and the caller gives another,
//!   the caller wins with a note — except for a time column, where a disagreement is an
//!   error because it means one of the two is not what it seems.
//! * **Declared counts.** Fewer values than a header declares is an error naming the last
//!   line (`truncated: header declares 5372 points, found 5000`). Values beyond the count
//!   on the same line as the last declared one are line padding: ignored, with a note.
//!   Further lines of numbers are an error: the declared count is then probably wrong,
//!   and silently dropping samples could cut off the strong motion.
//! * **Columns of plain text.** Two columns are time + acceleration when the first is a
//!   strictly increasing grid, uniform within 1e-6 (relative), starting at 0 or one step
//!   (dt = the median step); two components (dt given) when the first column is not
//!   increasing; anything in between is an error that says to name the columns in a CSV
//!   header. Three or more equal columns with a time column are time + components;
//!   without one, and whenever the last line is shorter, they are one series wrapped
//!   several values per line, read in row order.
//! * **Channels** of one file must share dt; different lengths are fine.
//! * Files over [`MAX_FILE_BYTES`] are refused. Byte-order marks, CRLF or CR line ends,
//!   a missing final newline, trailing Ctrl-Z padding and tabs are accepted. Bytes that
//!   are not UTF-8 are replaced in header text (with a note) and are an error naming the
//!   line in data.
//!
//! The readers never panic, whatever the input.

mod at2;
mod cosmos;
mod csv;
mod dmg;
mod json;
mod knet;
mod lex;
mod orient;
mod text;

#[cfg(test)]
mod tests;

use std::borrow::Cow;

pub use at2::read_peer_at2;
pub use cosmos::read_cosmos;
pub use csv::read_csv;
pub use dmg::read_dmg_v2;
pub use json::read_json;
pub use knet::read_knet;
pub use text::read_plain_text;

use crate::input::{AccelUnits, Component, InputError, MotionFormat, ReadOptions, Record};
use orient::Orientation;

/// Largest record file the readers accept, in bytes; larger ones are refused before any
/// parsing. 256 MiB is far above any real accelerogram.
pub const MAX_FILE_BYTES: usize = 256 * 1024 * 1024;

/// Reads one record file. `file` is the name used in messages. Detects the format from
/// the content (and the name's extension as a hint) unless `options.format` is given.
pub fn read_record(bytes: &[u8], file: &str, options: &ReadOptions) -> Result<Record, InputError> {
    check_size(bytes.len(), file)?;
    let decoded = decode(bytes);
    let format = match options.format {
        Some(format) => format,
        None => detect_text(&decoded.text, file)?,
    };
    let mut record = read_as(format, &decoded.text, file, options)?;
    if let Some(note) = decoded.note {
        record.metadata.notes.insert(0, note);
    }
    Ok(record)
}

/// Detects the format, or explains why not.
pub fn detect_format(bytes: &[u8], file: &str) -> Result<MotionFormat, InputError> {
    check_size(bytes.len(), file)?;
    detect_text(&decode(bytes).text, file)
}

/// Reads text already known to be in `format`.
fn read_as(
    format: MotionFormat,
    text: &str,
    file: &str,
    options: &ReadOptions,
) -> Result<Record, InputError> {
    match format {
        MotionFormat::PeerAt2 => read_peer_at2(text, file, options),
        MotionFormat::Knet => read_knet(text, file, options),
        MotionFormat::Cosmos => read_cosmos(text, file, options),
        MotionFormat::DmgV2 => read_dmg_v2(text, file, options),
        MotionFormat::PlainText => read_plain_text(text, file, options),
        MotionFormat::Csv => read_csv(text, file, options),
        MotionFormat::Json => read_json(text, file, options),
    }
}

/// Refuses inputs over [`MAX_FILE_BYTES`].
pub(crate) fn check_size(len: usize, file: &str) -> Result<(), InputError> {
    if len > MAX_FILE_BYTES {
        return Err(InputError::in_file(
            file,
            format!(
                "file is {} MiB; records over {} MiB are refused (is this really an accelerogram?)",
                len >> 20,
                MAX_FILE_BYTES >> 20
            ),
        ));
    }
    Ok(())
}

/// The common start of every reader: size cap, text clean-up, refusal of empty files.
pub(crate) fn begin<'a>(text: &'a str, file: &str) -> Result<Cow<'a, str>, InputError> {
    check_size(text.len(), file)?;
    let text = lex::prepare(text);
    if text.trim().is_empty() {
        return Err(InputError::in_file(
            file,
            "empty file: no header and no data",
        ));
    }
    Ok(text)
}

/// A file's bytes as text, and a note when bytes had to be replaced or re-coded.
struct Decoded<'a> {
    text: Cow<'a, str>,
    note: Option<String>,
}

/// Decodes UTF-8 (with or without a byte-order mark) or UTF-16 with a byte-order mark.
/// Invalid UTF-8 is replaced by U+FFFD: harmless in header text, and the number parsers
/// turn it into an error naming the line when it sits in data.
fn decode(bytes: &[u8]) -> Decoded<'_> {
    if let Some(text) = decode_utf16(bytes) {
        return Decoded {
            text: Cow::Owned(text),
            note: Some("decoded from UTF-16 text".to_owned()),
        };
    }
    match std::str::from_utf8(bytes) {
        Ok(text) => Decoded {
            text: Cow::Borrowed(text),
            note: None,
        },
        Err(e) => {
            let line = 1 + bytes[..e.valid_up_to()]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            Decoded {
                text: String::from_utf8_lossy(bytes),
                note: Some(format!(
                    "line {line} (and maybe others) has bytes that are not UTF-8 text; \
                     they were replaced"
                )),
            }
        }
    }
}

/// Decodes UTF-16 when the bytes start with its byte-order mark (as spreadsheet programs
/// write "Unicode text").
fn decode_utf16(bytes: &[u8]) -> Option<String> {
    let little = match bytes {
        [0xFF, 0xFE, ..] => true,
        [0xFE, 0xFF, ..] => false,
        _ => return None,
    };
    let units = bytes[2..].chunks_exact(2).map(|p| {
        let pair = [p[0], p[1]];
        if little {
            u16::from_le_bytes(pair)
        } else {
            u16::from_be_bytes(pair)
        }
    });
    Some(
        char::decode_utf16(units)
            .map(|c| c.unwrap_or(char::REPLACEMENT_CHARACTER))
            .collect(),
    )
}

/// What the readers know, for the "unknown format" message.
const KNOWN_FORMATS: &str = "PEER NGA .AT2 (with an NPTS/DT header line), NIED K-NET/KiK-net \
    ASCII, COSMOS V1/V2, CSMIP/DMG Volume 2 (and Caltech Vol. II), plain text (one or two \
    columns of numbers), CSV with a header row, JSON";

/// Detects the format of decoded text.
fn detect_text(text: &str, file: &str) -> Result<MotionFormat, InputError> {
    let text = begin(text, file)?;
    if text.trim_start().starts_with(['{', '[']) {
        return Ok(MotionFormat::Json);
    }
    // Detection only needs the top of the file; real headers are at most ~50 lines.
    let head: Vec<&str> = text.lines().take(60).collect();
    if knet::looks_like(&head) {
        return Ok(MotionFormat::Knet);
    }
    if cosmos::looks_like(&head) {
        return Ok(MotionFormat::Cosmos);
    }
    if let Some(found) = dmg::looks_like(&head, file) {
        return found;
    }
    if at2::looks_like(&head) {
        return Ok(MotionFormat::PeerAt2);
    }
    if csv::looks_like(&head, extension(file) == "csv") {
        return Ok(MotionFormat::Csv);
    }
    if text::looks_like(&head) {
        return Ok(MotionFormat::PlainText);
    }
    Err(unknown_format(&head, file))
}

/// The "unknown format" error, with what the name suggested and what the file starts with.
fn unknown_format(head: &[&str], file: &str) -> InputError {
    let ext = extension(file);
    let hint = match ext.as_str() {
        "at2" => " It is named .AT2 but has no 'NPTS=..., DT=...' line in its first lines.",
        "json" => " It is named .json but does not start with '{'.",
        "csv" => " It is named .csv but has no header row naming its columns above numeric rows.",
        "v1" | "v2" | "v1c" | "v2c" => {
            " It is named like a COSMOS/DMG file but line 1 has neither '(Format v01.' nor \
             'CORRECTED ACCELEROGRAM'."
        }
        e if knet::extension_like(e) => {
            " It is named like a K-NET file but does not start with 'Origin Time' and a \
             'Scale Factor' line."
        }
        _ => "",
    };
    let first = head
        .iter()
        .find(|l| !l.trim().is_empty())
        .copied()
        .unwrap_or("");
    InputError::in_file(
        file,
        format!(
            "unknown format (line 1 starts {}); known formats: {KNOWN_FORMATS}.{hint} Give \
             a format explicitly to force one and see what it expects.",
            lex::quote(first.trim())
        ),
    )
}

/// The lower-case extension of a file name (`""` when none).
pub(crate) fn extension(file: &str) -> String {
    let name = file.rsplit(['/', '\\']).next().unwrap_or(file);
    match name.rsplit_once('.') {
        Some((stem, ext)) if !stem.is_empty() => ext.to_ascii_lowercase(),
        _ => String::new(),
    }
}

/// The file name without folders and extension, as a last-resort component name.
pub(crate) fn file_stem(file: &str) -> String {
    let name = file.rsplit(['/', '\\']).next().unwrap_or(file);
    let stem = match name.rsplit_once('.') {
        Some((stem, _)) if !stem.is_empty() => stem,
        _ => name,
    };
    if stem.is_empty() {
        "1".to_owned()
    } else {
        stem.to_owned()
    }
}

/// A readable name for units in notes.
pub(crate) fn units_label(units: AccelUnits) -> &'static str {
    match units {
        AccelUnits::G => "g",
        AccelUnits::Gal => "gal (cm/s^2)",
        AccelUnits::MPerS2 => "m/s^2",
    }
}

/// Reads units as headers spell them, beyond [`AccelUnits::parse`]: `CMS/SEC/SEC`,
/// `cm/sec2(04)`, `(g)`, `[cm/s2]`, `G.`, `cm/s²`.
pub(crate) fn parse_units_loose(text: &str) -> Option<AccelUnits> {
    let t = text
        .trim()
        .trim_matches(|c: char| {
            matches!(
                c,
                '(' | ')' | '[' | ']' | '{' | '}' | '.' | ',' | ';' | ':' | '"'
            )
        })
        .trim();
    if let Some(u) = AccelUnits::parse(t) {
        return Some(u);
    }
    let lower = t.to_ascii_lowercase().replace('²', "2").replace("**", "^");
    let lower = lower.replace("cms", "cm").replace("sec", "s");
    let compact: String = lower.chars().filter(|c| !c.is_whitespace()).collect();
    match compact.as_str() {
        "gals" | "cm/s/s" | "cm/s^2" | "cm/s2" | "cm_s2" | "cms2" | "cmps2" => {
            Some(AccelUnits::Gal)
        }
        "m/s/s" | "m/s^2" | "m/s2" | "m_s2" | "ms2" | "ms-2" | "mps2" => Some(AccelUnits::MPerS2),
        _ => AccelUnits::parse(&compact),
    }
}

/// Units a file states, and where (for the note).
#[derive(Debug, Clone)]
pub(crate) struct Stated {
    /// The units.
    pub units: AccelUnits,
    /// Where the file says so ("header line 3").
    pub source: String,
}

/// Chooses the units: the file's, the caller's, or an error asking for them.
pub(crate) fn resolve_units(
    stated: Option<Stated>,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<AccelUnits, InputError> {
    match (stated, options.units) {
        (Some(s), Some(given)) if s.units != given => {
            notes.push(format!(
                "the file states {} ({}); the units given ({}) override them",
                units_label(s.units),
                s.source,
                units_label(given)
            ));
            Ok(given)
        }
        (Some(s), _) => {
            notes.push(format!("units {} from {}", units_label(s.units), s.source));
            Ok(s.units)
        }
        (None, Some(given)) => {
            notes.push(format!(
                "units {} from ReadOptions (the file does not state them)",
                units_label(given)
            ));
            Ok(given)
        }
        (None, None) => Err(InputError::in_file(
            file,
            "the file does not state the units of its values; give units: g, gal or m/s^2",
        )),
    }
}

/// Appends notes, skipping ones already there (channels repeat their units).
pub(crate) fn add_notes(notes: &mut Vec<String>, new: Vec<String>) {
    for note in new {
        if !notes.contains(&note) {
            notes.push(note);
        }
    }
}

/// A dt the file states, and where.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StatedDt {
    /// Seconds.
    pub dt_s: f64,
    /// 1-based line, when known.
    pub line: Option<usize>,
}

/// Chooses dt for files without a time column: the caller's over the file's (with a note
/// when they differ), else an error saying how to give it.
pub(crate) fn resolve_dt(
    stated: Option<StatedDt>,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
    missing: &str,
) -> Result<f64, InputError> {
    match (stated, options.dt_s) {
        (Some(s), Some(given)) => {
            if !same_dt(s.dt_s, given) {
                notes.push(format!(
                    "the file gives dt = {} s{}; the dt given ({} s) overrides it",
                    lex::show(s.dt_s),
                    s.line.map(|l| format!(" (line {l})")).unwrap_or_default(),
                    lex::show(given)
                ));
            }
            check_dt(given, file, None)
        }
        (Some(s), None) => check_dt(s.dt_s, file, s.line),
        (None, Some(given)) => {
            notes.push(format!("dt = {} s from ReadOptions", lex::show(given)));
            check_dt(given, file, None)
        }
        (None, None) => Err(InputError::in_file(file, missing)),
    }
}

/// Whether two sample intervals agree (to 1e-6, relative).
pub(crate) fn same_dt(a: f64, b: f64) -> bool {
    (a - b).abs() <= lex::TIME_STEP_TOL * a.abs().max(b.abs())
}

/// Refuses a dt that cannot be a sample interval.
pub(crate) fn check_dt(dt: f64, file: &str, line: Option<usize>) -> Result<f64, InputError> {
    if dt.is_finite() && dt > 0.0 {
        return Ok(dt);
    }
    let message = format!(
        "dt must be a positive number of seconds, found {}",
        lex::show(dt)
    );
    Err(match line {
        Some(line) => InputError::at_line(file, line, message),
        None => InputError::in_file(file, message),
    })
}

/// Builds a component, converting the values in place.
pub(crate) fn make_component(
    name: String,
    orientation: Orientation,
    dt_s: f64,
    mut values: Vec<f64>,
    to_m_s2: f64,
) -> Component {
    if to_m_s2 != 1.0 {
        for v in &mut values {
            *v *= to_m_s2;
        }
    }
    Component {
        name,
        azimuth_deg: orientation.azimuth_deg,
        vertical: orientation.vertical,
        dt_s,
        accel_m_s2: values,
    }
}

/// Refuses files whose channels have different sample intervals.
pub(crate) fn require_same_dt(components: &[Component], file: &str) -> Result<(), InputError> {
    let Some(first) = components.first() else {
        return Ok(());
    };
    match components.iter().find(|c| !same_dt(c.dt_s, first.dt_s)) {
        Some(other) => Err(InputError::in_file(
            file,
            format!(
                "components have different dt: '{}' {} s, '{}' {} s; one record needs one dt \
                 (split the file, or resample)",
                first.name,
                lex::show(first.dt_s),
                other.name,
                lex::show(other.dt_s)
            ),
        )),
        None => Ok(()),
    }
}

/// Index and signed value of the sample with the largest magnitude.
pub(crate) fn peak(values: &[f64]) -> Option<(usize, f64)> {
    values
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
}

/// Notes what a peak stated in a header and the peak of the values have to say to each
/// other (`within` is the tolerance in the stated units).
pub(crate) fn peak_note(label: &str, stated: f64, found: f64, within: f64, units: &str) -> String {
    if (stated.abs() - found.abs()).abs() <= within {
        format!(
            "{label}: the values' peak {} {units} reproduces the header's {}",
            lex::show(found),
            lex::show(stated)
        )
    } else {
        format!(
            "WARNING {label}: the values' peak {} {units} differs from the header's {}; \
             check the file",
            lex::show(found),
            lex::show(stated)
        )
    }
}
