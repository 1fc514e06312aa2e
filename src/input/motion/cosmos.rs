//! COSMOS Strong Motion Data Format (v01.20), V1 (uncorrected) and V2 (corrected), one
//! or several channels per file.
//!
//! Each channel: text header (its line count is on line 1: `(Format v01.20 with 13 text
//! lines)`), `NNN Integer-header values follow on NN lines, Format= (10I8)`, the integer
//! values, the same for the real header, `N Comment line(s) follow`, the comments, then
//! `NNNN acceleration pts, approx NN secs, units=cm/sec2(04),Format=(1E15.6)`, the data
//! in that format, and `End-of-data for Chan ...`. Headers and data are read by the
//! stated field widths, so values glued together (`-0.123456-0.234567` in 8f9.6) split
//! correctly.
//!
//! dt comes from real-header value #62 (milliseconds); #34 is the original (V0) sampling
//! interval, which resampled files leave unchanged, so it is only a fallback. The chosen
//! dt must agree with the `approx NN secs` of the data line.

use super::lex::{self, Block, FixedFormat};
use super::orient::{self, Orientation};
use super::{begin, make_component, peak, peak_note, require_same_dt, resolve_units, Stated};
use crate::input::{
    AccelUnits, Component, InputError, MotionFormat, ReadOptions, Record, RecordMetadata,
};

/// The value COSMOS writes for "unknown".
const UNKNOWN: f64 = -999.0;

/// Reads a COSMOS V1 or V2 file.
pub fn read_cosmos(text: &str, file: &str, options: &ReadOptions) -> Result<Record, InputError> {
    let text = begin(text, file)?;
    let lines = lex::split_lines(&text);
    let mut components = Vec::new();
    let mut notes = Vec::new();
    let mut metadata = None;
    let mut i = skip_blank(&lines, 0);
    while i < lines.len() {
        let channel = Channel::read(&lines, i, file)?;
        i = skip_blank(&lines, channel.next);
        metadata.get_or_insert_with(|| channel_metadata(&channel));
        if channel.data.kind != "acceleration" {
            add_note(
                &mut notes,
                format!(
                    "skipped a {} block (line {})",
                    channel.data.kind, channel.data.line
                ),
            );
            continue;
        }
        components.push(component(channel, options, file, &mut notes)?);
    }
    if components.is_empty() {
        return Err(InputError::in_file(
            file,
            "no acceleration channel in this COSMOS file",
        ));
    }
    require_same_dt(&components, file)?;
    let mut metadata = metadata.unwrap_or_default();
    metadata.notes.extend(notes);
    Ok(Record {
        metadata,
        components,
    })
}

/// Whether the top of a file looks like COSMOS.
pub(crate) fn looks_like(head: &[&str]) -> bool {
    head.first()
        .is_some_and(|l| l.to_ascii_lowercase().contains("(format v"))
        && head
            .iter()
            .any(|l| l.to_ascii_lowercase().contains("integer-header values"))
}

fn skip_blank(lines: &[&str], mut i: usize) -> usize {
    while i < lines.len() && lines[i].trim().is_empty() {
        i += 1;
    }
    i
}

/// Adds a note unless the same one is there (channels repeat their units).
fn add_note(notes: &mut Vec<String>, note: String) {
    if !notes.contains(&note) {
        notes.push(note);
    }
}

/// What the data line (`13400 acceleration pts, approx 67 secs, units=g. (02)Format=(8f9.6)`)
/// says.
#[derive(Debug, Clone, PartialEq)]
struct DataSpec {
    npts: usize,
    kind: String,
    approx_secs: Option<f64>,
    units: Option<AccelUnits>,
    units_code: Option<u32>,
    format: Option<FixedFormat>,
    /// 1-based line number.
    line: usize,
}

impl DataSpec {
    fn parse(line: &str, line_no: usize) -> Option<DataSpec> {
        let lower = line.to_ascii_lowercase();
        let mut words = lower.split_whitespace();
        let npts = lex::parse_count(words.next()?)?;
        let kind = words.next()?.to_owned();
        if words.next()?.trim_end_matches(',') != "pts" {
            return None;
        }
        let approx_secs = word_after(&lower, "approx").and_then(|w| lex::parse_number(w).ok());
        let (units_text, units_code) = units_field(&lower);
        Some(DataSpec {
            npts,
            kind,
            approx_secs,
            units: units_text.and_then(super::parse_units_loose),
            units_code,
            format: lower
                .find("format")
                .and_then(|p| lex::find_fortran_format(&lower[p..])),
            line: line_no,
        })
    }

    /// Units from the text, else from the COSMOS physical-units code (table 2).
    fn units(&self) -> Option<AccelUnits> {
        self.units.or(match self.units_code {
            Some(2) => Some(AccelUnits::G),
            Some(4 | 10) => Some(AccelUnits::Gal),
            _ => None,
        })
    }
}

/// The word after `key` (`approx  210 secs` -> `210`).
fn word_after<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let p = text.find(key)?;
    text[p + key.len()..]
        .split_whitespace()
        .next()
        .map(|w| w.trim_end_matches(','))
}

/// `units=cm/sec2(04)` -> (`cm/sec2`, 4); `units=g.     (02)` -> (`g.`, 2).
fn units_field(lower: &str) -> (Option<&str>, Option<u32>) {
    let Some(p) = lower.find("units=") else {
        return (None, None);
    };
    let rest = &lower[p + 6..];
    let end = rest.find(['(', ',']).unwrap_or(rest.len());
    let text = Some(rest[..end].trim()).filter(|t| !t.is_empty());
    let code = rest[end..]
        .strip_prefix('(')
        .and_then(|r| r.split_once(')'))
        .and_then(|(c, _)| c.trim().parse().ok());
    (text, code)
}

/// `NNN Integer-header values follow on NN lines, Format= (10I8)`.
fn header_spec(line: &str) -> Option<(usize, usize, Option<FixedFormat>)> {
    let lower = line.to_ascii_lowercase();
    let count = lex::parse_count(lower.split_whitespace().next()?)?;
    let nlines = word_after(&lower, " on ").and_then(lex::parse_count)?;
    let format = lower
        .find("format")
        .and_then(|p| lex::find_fortran_format(&lower[p..]));
    Some((count, nlines, format))
}

/// One channel block.
struct Channel<'a> {
    text: &'a [&'a str],
    ints: Vec<f64>,
    reals: Vec<f64>,
    comments: &'a [&'a str],
    data: DataSpec,
    values: Vec<f64>,
    next: usize,
}

impl<'a> Channel<'a> {
    fn read(lines: &'a [&'a str], start: usize, file: &str) -> Result<Channel<'a>, InputError> {
        let n_text = text_line_count(lines[start]).ok_or_else(|| {
            InputError::at_line(
                file,
                start + 1,
                "expected a COSMOS channel header like 'Corrected acceleration (Format v01.20 with 13 text lines)'",
            )
        })?;
        let text = lines
            .get(start..start.saturating_add(n_text))
            .ok_or_else(|| truncated_header(file, lines.len()))?;
        let (ints, at) =
            header_values(lines, start.saturating_add(n_text), "Integer-header", file)?;
        let (reals, at) = header_values(lines, at, "Real-header", file)?;
        let (comments, at) = comment_lines(lines, at, file)?;
        let spec_line = *lines
            .get(at)
            .ok_or_else(|| truncated_header(file, lines.len()))?;
        let data = DataSpec::parse(spec_line, at + 1).ok_or_else(|| {
            InputError::at_line(
                file,
                at + 1,
                format!(
                    "expected the data line, like 'NNNN acceleration pts, approx NN secs, units=cm/sec2(04),Format=(8f10.5)', found {}",
                    lex::quote(spec_line.trim())
                ),
            )
        })?;
        let what = format!("{} values", data.kind);
        let block = Block {
            start: at + 1,
            npts: data.npts,
            format: data.format,
            what: &what,
        };
        let values = lex::read_declared(lines, &block, file, is_end_of_data)?;
        lex::refuse_extra_lines(lines, values.next, data.npts, file)?;
        let next =
            values.next + usize::from(lines.get(values.next).is_some_and(|l| is_end_of_data(l)));
        Ok(Channel {
            text,
            ints,
            reals,
            comments,
            data,
            values: values.values,
            next,
        })
    }

    /// A header value by its 1-based number in the COSMOS tables, unless unknown.
    fn real(&self, number: usize) -> Option<f64> {
        self.reals
            .get(number - 1)
            .copied()
            .filter(|v| *v != UNKNOWN)
    }

    fn int(&self, number: usize) -> Option<f64> {
        self.ints.get(number - 1).copied().filter(|v| *v != UNKNOWN)
    }

    /// A text-header line by its prefix.
    fn text_after(&self, prefix: &str) -> Option<&'a str> {
        self.text
            .iter()
            .find_map(|l| l.trim_start().strip_prefix(prefix))
            .map(str::trim)
    }
}

fn is_end_of_data(line: &str) -> bool {
    lex::starts_with_ci(line.trim_start(), "end-of-data")
}

fn truncated_header(file: &str, n_lines: usize) -> InputError {
    InputError::at_line(
        file,
        n_lines.max(1),
        "truncated: the file ends inside a COSMOS channel header",
    )
}

/// `(Format v01.20 with 13 text lines)` -> 13.
fn text_line_count(line: &str) -> Option<usize> {
    let lower = line.to_ascii_lowercase();
    if !lower.contains("(format v") {
        return None;
    }
    Some(
        word_after(&lower, " with ")
            .and_then(lex::parse_count)
            .unwrap_or(13),
    )
    .filter(|n| *n > 0)
}

/// Reads an integer or real header block; returns its values and the next line index.
fn header_values(
    lines: &[&str],
    at: usize,
    name: &str,
    file: &str,
) -> Result<(Vec<f64>, usize), InputError> {
    let line = *lines
        .get(at)
        .ok_or_else(|| truncated_header(file, lines.len()))?;
    let spec = line
        .to_ascii_lowercase()
        .contains(&name.to_ascii_lowercase())
        .then(|| header_spec(line))
        .flatten();
    let (count, nlines, format) = spec.ok_or_else(|| {
        InputError::at_line(
            file,
            at + 1,
            format!(
                "expected 'NNN {name} values follow on NN lines, Format= (...)', found {}",
                lex::quote(line.trim())
            ),
        )
    })?;
    let what = format!("{name} values");
    let block = Block {
        start: at + 1,
        npts: count,
        format,
        what: &what,
    };
    let end = (at + 1).saturating_add(nlines);
    let values = lex::read_declared(&lines[..lines.len().min(end)], &block, file, |_| false)?;
    Ok((values.values, end))
}

/// `   6 Comment line(s) follow, each starting with a "|":` and those lines.
fn comment_lines<'a>(
    lines: &'a [&'a str],
    at: usize,
    file: &str,
) -> Result<(&'a [&'a str], usize), InputError> {
    let line = *lines
        .get(at)
        .ok_or_else(|| truncated_header(file, lines.len()))?;
    let count = line
        .to_ascii_lowercase()
        .contains("comment line")
        .then(|| line.split_whitespace().next().and_then(lex::parse_count))
        .flatten()
        .ok_or_else(|| {
            InputError::at_line(
                file,
                at + 1,
                format!(
                    "expected 'N Comment line(s) follow ...', found {}",
                    lex::quote(line.trim())
                ),
            )
        })?;
    let end = (at + 1).saturating_add(count);
    let comments = lines
        .get(at + 1..end)
        .ok_or_else(|| truncated_header(file, lines.len()))?;
    Ok((comments, end))
}

/// Turns a channel into a component: dt, units, name and orientation.
fn component(
    channel: Channel<'_>,
    options: &ReadOptions,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<Component, InputError> {
    let dt = channel_dt(&channel, file, notes)?;
    if channel.data.units_code == Some(50) || channel.data.units_code == Some(51) {
        return Err(InputError::at_line(
            file,
            channel.data.line,
            "raw counts or volts (COSMOS V0) are not acceleration; use the V1 or V2 file",
        ));
    }
    let stated = channel.data.units().map(|units| Stated {
        units,
        source: "the channels' data lines".to_owned(),
    });
    let mut unit_notes = Vec::new();
    let units = resolve_units(stated, options, file, &mut unit_notes)?;
    super::add_notes(notes, unit_notes);
    let (name, orientation) = name_and_orientation(&channel);
    if let (Some(stated), Some((_, found))) = (channel.real(64), peak(&channel.values)) {
        let within = 1e-4 * stated.abs() + 1e-6;
        notes.push(peak_note(
            &format!("channel {name}"),
            stated,
            found,
            within,
            super::units_label(units),
        ));
    }
    Ok(make_component(
        name,
        orientation,
        dt,
        channel.values,
        units.to_m_s2(),
    ))
}

/// dt from real #62 (ms), else #34 (s), whichever agrees with `approx NN secs`.
fn channel_dt(
    channel: &Channel<'_>,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<f64, InputError> {
    let npts = channel.data.npts as f64;
    let fits = |dt: f64| {
        dt > 0.0
            && dt.is_finite()
            && channel
                .data
                .approx_secs
                .is_none_or(|secs| (npts * dt - secs).abs() <= 1.0f64.max(0.02 * secs))
    };
    let from_62 = channel.real(62).map(|ms| ms / 1000.0);
    let from_34 = channel.real(34);
    if let Some(dt) = from_62.filter(|dt| fits(*dt)) {
        return Ok(dt);
    }
    if let Some(dt) = from_34.filter(|dt| fits(*dt)) {
        add_note(
            notes,
            format!(
                "dt = {} s from real header #34: #62 is unset or disagrees with the record length",
                lex::show(dt)
            ),
        );
        return Ok(dt);
    }
    let secs = channel.data.approx_secs.map_or(String::new(), |s| {
        format!(" (approx {} secs)", lex::show(s))
    });
    Err(InputError::at_line(
        file,
        channel.data.line,
        format!(
            "no usable dt: real header #62 (ms) = {}, #34 (s) = {}; neither fits {} points{secs}",
            from_62.map_or("unset".to_owned(), |v| lex::show(v * 1000.0)),
            from_34.map_or("unset".to_owned(), lex::show),
            channel.data.npts
        ),
    ))
}

/// `Sta Chan  1: 360 deg (Rcrdr Chan  1)` -> `360 deg`; integer #54 gives the orientation
/// code (1-360 azimuth, 400-402 vertical); `Other` channels fall back to the SCNL comment.
fn name_and_orientation(channel: &Channel<'_>) -> (String, Orientation) {
    let from_text = channel
        .text_after("Sta Chan")
        .and_then(|rest| rest.split_once(':'))
        .map(|(_, after)| after.split('(').next().unwrap_or("").trim().to_owned())
        .filter(|n| !n.is_empty() && n != "?" && !n.eq_ignore_ascii_case("other"));
    let name = from_text
        .or_else(|| scnl_channel(channel.comments))
        .unwrap_or_else(|| "unknown".to_owned());
    let orientation = match channel.int(54) {
        Some(v) if (1.0..=360.0).contains(&v) => Orientation::horizontal(v),
        Some(v) if (400.0..=402.0).contains(&v) => Orientation::vertical(),
        _ => orient::orientation(&name),
    };
    (name, orientation)
}

/// `|<SCNL>BMR.BNZ.AK.--` -> `BNZ`.
fn scnl_channel(comments: &[&str]) -> Option<String> {
    comments.iter().find_map(|c| {
        let rest = c.split_once("<SCNL>")?.1;
        let scnl = rest.split_whitespace().next()?;
        scnl.split('.').nth(1).map(str::to_owned)
    })
}

fn channel_metadata(channel: &Channel<'_>) -> RecordMetadata {
    let collapse = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let event = channel
        .text_after("Record of")
        .or_else(|| channel.text_after("Rcrd of"))
        .map(collapse);
    let station = channel
        .text_after("Statn No:")
        .map(|s| s.split_once("Code:").map_or(s, |(_, code)| code))
        .map(collapse);
    let start_time = channel
        .text_after("Rcrd start time:")
        .map(|s| collapse(s.split("(Q=").next().unwrap_or(s)));
    let level = if channel.text[0]
        .trim_start()
        .to_ascii_lowercase()
        .starts_with("uncorrected")
    {
        "COSMOS V1: uncorrected acceleration (no baseline correction or filtering)"
    } else {
        "COSMOS V2: corrected acceleration"
    };
    RecordMetadata {
        format: Some(MotionFormat::Cosmos),
        event,
        station,
        start_time,
        notes: vec![level.to_owned()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A channel with the given orientation line, #54 code, #62 dt [ms] and data.
    pub(super) fn channel(chan: &str, code: i32, dt_ms: &str, spec: &str, data: &str) -> String {
        let mut s = String::from("Corrected acceleration    (Format v01.20 with 13 text lines)\n");
        s.push_str("Record of Test Earthquake of Fri Nov 30, 2018 17:29 UTC\n");
        s.push_str("Hypocenter: 61.3 -149.9 H= 46km Mw=7.0\nOrigin: 2018/11/30 17:29:29 UTC\n");
        s.push_str("Statn No: 37-000011 Code:AK-BMR     UAF  Bremner River, AK, USA\nCoords: 60.9 -144.6\n");
        s.push_str("Recorder: x\nRcrd start time: 2018/11/30 17:29:39.137 UTC (Q=5) RcrdId: x\n");
        s.push_str(&format!(
            "Sta Chan   1:{chan}   (Rcrdr Chan  1)\nline10\nline11\nline12\nline13\n"
        ));
        s.push_str(" 60 Integer-header values follow on  6 lines, Format= (10I8)\n");
        for row in 0..6 {
            let v: Vec<String> = (0..10)
                .map(|k| {
                    if row * 10 + k == 53 {
                        format!("{code:8}")
                    } else {
                        format!("{:8}", -999)
                    }
                })
                .collect();
            s.push_str(&v.concat());
            s.push('\n');
        }
        s.push_str(" 65 Real-header values follow on 13 lines, Format= (5F15.6)\n");
        for row in 0..13 {
            let v: Vec<String> = (0..5)
                .map(|k| match row * 5 + k {
                    33 => format!("{:15.6}", 0.02),
                    61 => format!("{dt_ms:>15}"),
                    _ => format!("{:15.6}", -999.0),
                })
                .collect();
            s.push_str(&v.concat());
            s.push('\n');
        }
        s.push_str(
            "   1 Comment line(s) follow, each starting with a \"|\":\n|<SCNL>BMR.BNZ.AK.--\n",
        );
        s.push_str(spec);
        s.push('\n');
        s.push_str(data);
        s.push_str("End-of-data for Chan  1 acceleration\n");
        s
    }

    const SPEC: &str =
        "       4 acceleration pts, approx    0 secs, units=cm/sec2(04),Format=(4f9.6)";

    fn read(text: &str) -> Result<Record, InputError> {
        read_cosmos(text, "t.V2", &ReadOptions::default())
    }

    #[test]
    fn glued_fixed_width_data_dt_62_and_orientation() {
        let text = channel(
            " 90 deg",
            90,
            "5.0",
            SPEC,
            "-1.123456-2.2345670.3000000.400000\n",
        );
        let r = read(&text).unwrap();
        let c = &r.components[0];
        assert_eq!(c.dt_s, 0.005);
        assert_eq!(c.azimuth_deg, Some(90.0));
        assert_eq!(c.name, "90 deg");
        let want = [-1.123456, -2.234567, 0.3, 0.4].map(|v| v * 0.01);
        assert!(
            c.accel_m_s2
                .iter()
                .zip(want)
                .all(|(a, b)| (a - b).abs() < 1e-15),
            "{:?}",
            c.accel_m_s2
        );
        assert_eq!(
            r.metadata.station.as_deref(),
            Some("AK-BMR UAF Bremner River, AK, USA")
        );
        assert_eq!(
            r.metadata.start_time.as_deref(),
            Some("2018/11/30 17:29:39.137 UTC")
        );
    }

    #[test]
    fn other_channel_named_from_scnl_and_vertical() {
        let text = channel("Other", 0, "5.0", SPEC, " 1.0 2.0 3.0 4.0\n");
        let c = &read(&text).unwrap().components[0];
        assert_eq!(c.name, "BNZ");
        assert!(c.vertical);
    }

    #[test]
    fn several_channels_and_different_dt() {
        let one = channel(" 90 deg", 90, "5.0", SPEC, " 1.0 2.0 3.0 4.0\n");
        let two = channel(" Up", 400, "5.0", SPEC, " 1.0 2.0 3.0 4.0\n");
        let r = read(&format!("{one}{two}")).unwrap();
        assert_eq!(r.components.len(), 2);
        assert!(r.components[1].vertical);
        let slow = channel(" Up", 400, "10.0", SPEC, " 1.0 2.0 3.0 4.0\n");
        let e = read(&format!("{one}{slow}")).unwrap_err().to_string();
        assert!(e.contains("different dt"), "{e}");
    }

    #[test]
    fn dt_must_fit_the_stated_length() {
        let spec = "       4 acceleration pts, approx  210 secs, units=cm/sec2(04),Format=(4f9.6)";
        let e = read(&channel(" 90", 90, "5.0", spec, " 1 2 3 4\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 37") && e.contains("no usable dt"), "{e}");
    }

    #[test]
    fn errors_name_the_line() {
        let text = channel(" 90", 90, "5.0", SPEC, " 1.0 2.0\n");
        let e = read(&text).unwrap_err().to_string();
        assert!(
            e.contains("line 38") && e.contains("truncated: header declares 4 points, found 2"),
            "{e}"
        );
        let text = channel(" 90", 90, "5.0", SPEC, " 1.0 2.0 zz 4.0\n");
        let e = read(&text).unwrap_err().to_string();
        assert!(e.contains("line 38") && e.contains("'zz'"), "{e}");
        let text = channel(" 90", 90, "5.0", "bogus line", " 1.0 2.0 3.0 4.0\n");
        let e = read(&text).unwrap_err().to_string();
        assert!(
            e.contains("line 37") && e.contains("expected the data line"),
            "{e}"
        );
        let no_units = channel(
            " 90",
            90,
            "5.0",
            &SPEC.replace("units=cm/sec2(04),", ""),
            " 1 2 3 4\n",
        );
        let e = read(&no_units).unwrap_err().to_string();
        assert!(e.contains("give units"), "{e}");
        let cut: String = channel(" 90", 90, "5.0", SPEC, " 1 2 3 4\n")
            .lines()
            .take(20)
            .collect::<Vec<_>>()
            .join("\n");
        let e = read(&cut).unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
    }
}
