//! PEER NGA `.AT2` files and the PEER-like files built after them.
//!
//! The layouts met in practice differ only in the line that gives NPTS and DT:
//! NGA-West2 `NPTS=   5372, DT=   .0100 SEC,` (hand-edited variants add blanks around `=`
//! and before `,`), PEER 2000 `NPTS=  4000, DT= .01000 SEC`, NGA 2005
//! `4096    0.0100    NPTS, DT` (numbers first), and a bare `1559 0.02` after text lines.
//! Data start on the line after it, so free-text headers of any length (such as the
//! OpenSees file with `*** Begin data ***`) work too. Data are free format (fields split
//! at blanks and at glued signs) unless the header states a Fortran format such as
//! `8F10.5`, which is then read by field width.

use super::lex::{self, Block};
use super::orient;
use super::{begin, check_dt, make_component, resolve_units, Stated};
use crate::input::{InputError, MotionFormat, ReadOptions, Record, RecordMetadata};

/// How far down the NPTS/DT line may be: real headers have 4 to 7 lines.
const HEADER_SEARCH_LINES: usize = 40;

/// Reads a PEER NGA `.AT2` (or PEER-like) acceleration file.
pub fn read_peer_at2(text: &str, file: &str, options: &ReadOptions) -> Result<Record, InputError> {
    let text = begin(text, file)?;
    let lines = lex::split_lines(&text);
    let header = find_header(&lines).ok_or_else(|| no_header(file))?;
    let head = &lines[..header.line];
    refuse_non_acceleration(head, file)?;
    let dt = check_dt(header.dt, file, Some(header.line + 1))?;
    if header.npts == 0 {
        return Err(InputError::at_line(
            file,
            header.line + 1,
            "header declares 0 points; expected NPTS > 0",
        ));
    }
    let block = Block {
        start: header.line + 1,
        npts: header.npts,
        format: stated_format(head),
        what: "acceleration values",
    };
    let data = lex::read_declared(&lines, &block, file, is_end_marker)?;
    lex::refuse_extra_lines(&lines, data.next, header.npts, file)?;
    let mut notes = Vec::new();
    if data.padding > 0 {
        notes.push(format!(
            "{} value(s) after the declared {} on the last data line ignored (line padding)",
            data.padding, header.npts
        ));
    }
    let units = resolve_units(header_units(head), options, file, &mut notes)?;
    let (mut metadata, name) = metadata(head, file);
    metadata.notes = notes;
    let orientation = orient::orientation(&name);
    if matches!(name.to_ascii_uppercase().as_str(), "DWN" | "DOWN" | "DN") {
        metadata.notes.push(format!(
            "component {name}: positive downwards; values kept as stored"
        ));
    }
    let component = make_component(name, orientation, dt, data.values, units.to_m_s2());
    Ok(Record {
        metadata,
        components: vec![component],
    })
}

/// Whether the top of a file looks like an AT2 file.
pub(crate) fn looks_like(head: &[&str]) -> bool {
    find_header(head).is_some()
}

/// The NPTS/DT line: its index and what it says.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Header {
    line: usize,
    npts: usize,
    dt: f64,
}

fn find_header(lines: &[&str]) -> Option<Header> {
    let labelled = lines
        .iter()
        .take(HEADER_SEARCH_LINES)
        .enumerate()
        .find_map(|(i, l)| labelled_npts_dt(l).map(|(npts, dt)| Header { line: i, npts, dt }));
    labelled.or_else(|| bare_header(lines))
}

fn no_header(file: &str) -> InputError {
    InputError::in_file(
        file,
        format!(
            "no NPTS/DT line in the first {HEADER_SEARCH_LINES} lines; an AT2 header gives them \
             like 'NPTS=  5372, DT=   .0100 SEC' or '4096  0.0100  NPTS, DT'"
        ),
    )
}

/// `NPTS= 5372, DT= .0100 SEC` in any spacing, or `4096  0.0100  NPTS, DT`.
fn labelled_npts_dt(line: &str) -> Option<(usize, f64)> {
    let up = line.to_ascii_uppercase();
    let ip = word_pos(&up, "NPTS")?;
    let id = word_pos(&up, "DT")?;
    let after = (value_after(&up[ip + 4..]), value_after(&up[id + 2..]));
    if let (Some(n), Some(d)) = after {
        return Some((lex::parse_count(n)?, lex::parse_number(d).ok()?));
    }
    let before: Vec<&str> = up[..ip.min(id)]
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .collect();
    let [a, b] = before[..] else { return None };
    let (n, d) = if ip < id { (a, b) } else { (b, a) };
    Some((lex::parse_count(n)?, lex::parse_number(d).ok()?))
}

/// Position of `word` in `up` where it is not part of a longer word.
fn word_pos(up: &str, word: &str) -> Option<usize> {
    let bytes = up.as_bytes();
    up.match_indices(word).map(|(i, _)| i).find(|&i| {
        let before_ok = i == 0 || !bytes[i - 1].is_ascii_alphanumeric();
        let after = i + word.len();
        let after_ok = after >= bytes.len() || !bytes[after].is_ascii_alphabetic();
        before_ok && after_ok
    })
}

/// The number after a label: ` =   .0100 SEC` -> `.0100`. Needs the `=` or `:` so that
/// the numbers-first form is not misread.
fn value_after(rest: &str) -> Option<&str> {
    let rest = rest.trim_start();
    let rest = rest.strip_prefix(['=', ':'])?.trim_start();
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '+' | '-' | 'E' | 'D')))
        .unwrap_or(rest.len());
    (end > 0).then(|| &rest[..end])
}

/// A line of exactly `npts dt` (or `dt npts`) after text-only header lines.
fn bare_header(lines: &[&str]) -> Option<Header> {
    (1..lines.len().min(10)).find_map(|i| {
        let (npts, dt) = bare_npts_dt(lines[i])?;
        let text_above = lines[..i].iter().all(|l| !lex::is_numeric_line(l));
        let data_below = lines.get(i + 1).is_some_and(|l| lex::is_numeric_line(l));
        (text_above && data_below).then_some(Header { line: i, npts, dt })
    })
}

fn bare_npts_dt(line: &str) -> Option<(usize, f64)> {
    let toks: Vec<&str> = lex::tokens(line).collect();
    let [a, b] = toks[..] else { return None };
    let as_pair = |n: &str, d: &str| {
        let npts = lex::parse_count(n)?;
        let dt = lex::parse_number(d).ok()?;
        (npts > 1 && d.contains('.') && dt > 0.0 && dt <= 10.0).then_some((npts, dt))
    };
    as_pair(a, b).or_else(|| as_pair(b, a))
}

/// A Fortran format stated in header text ("listed in the format of 8F10.5").
fn stated_format(head: &[&str]) -> Option<lex::FixedFormat> {
    head.iter()
        .filter(|l| l.to_ascii_uppercase().contains("FORMAT"))
        .find_map(|l| lex::find_fortran_format(l))
}

fn is_end_marker(line: &str) -> bool {
    let t = line.trim_start();
    t.starts_with("***") || lex::starts_with_ci(t, "END")
}

/// `.VT2` and `.DT2` files share the layout; reading one as acceleration would be wrong.
fn refuse_non_acceleration(head: &[&str], file: &str) -> Result<(), InputError> {
    for (i, line) in head.iter().enumerate() {
        let up = line.to_ascii_uppercase();
        let series = up.contains("TIME SERIES") || up.contains("TIME HISTORY");
        let kind = ["VELOCITY", "DISPLACEMENT"]
            .into_iter()
            .find(|k| up.contains(k));
        if let (true, Some(kind), false) = (series, kind, up.contains("ACCELERATION")) {
            return Err(InputError::at_line(
                file,
                i + 1,
                format!(
                    "this is a {} time series (.VT2/.DT2), not acceleration; read the matching \
                     .AT2 file",
                    kind.to_ascii_lowercase()
                ),
            ));
        }
    }
    Ok(())
}

/// `UNITS OF G`, `The units are (g)`, `UNITS: CM/SEC/SEC`.
fn header_units(head: &[&str]) -> Option<Stated> {
    head.iter().enumerate().find_map(|(i, line)| {
        let up = line.to_ascii_uppercase();
        let p = up.find("UNITS")?;
        let word = up[p + 5..]
            .split(|c: char| c.is_whitespace() || c == '=' || c == ':')
            .filter(|w| !w.is_empty())
            .find(|w| !matches!(*w, "OF" | "ARE" | "IN" | "IS"))?;
        super::parse_units_loose(word).map(|units| Stated {
            units,
            source: format!("header line {}", i + 1),
        })
    })
}

/// Event, station and the component name from the header.
fn metadata(head: &[&str], file: &str) -> (RecordMetadata, String) {
    let mut meta = RecordMetadata {
        format: Some(MotionFormat::PeerAt2),
        ..RecordMetadata::default()
    };
    let is_peer = head
        .first()
        .is_some_and(|l| l.to_ascii_uppercase().contains("PEER"));
    if let (true, Some(line)) = (is_peer, head.get(1)) {
        let parsed = peer_line2(line);
        meta.event = parsed.event;
        meta.station = parsed.station;
        if let Some(name) = parsed.component {
            return (meta, name);
        }
    } else {
        meta.event = head
            .first()
            .map(|l| l.trim().to_owned())
            .filter(|l| !l.is_empty());
    }
    let all = head.join(" ");
    let name =
        orient::component_from_text(&all).map_or_else(|| super::file_stem(file), str::to_owned);
    (meta, name)
}

/// What line 2 of a PEER header says.
#[derive(Debug, Default, PartialEq)]
struct Line2 {
    event: Option<String>,
    station: Option<String>,
    component: Option<String>,
}

/// `<event>, <date>, <station>, <component>` with a varying number of commas:
/// `Imperial Valley-02, 5/19/1940, El Centro Array #9, 180`,
/// `IMPERIAL VALLEY 5/19/40 0439, EL CENTRO ARRAY #9, 180 (USGS STATION 117)`,
/// `Kobe Japan, 1/16/1995, KJMA, 0`.
fn peer_line2(line: &str) -> Line2 {
    let fields: Vec<&str> = line
        .split(',')
        .map(str::trim)
        .filter(|f| !f.is_empty())
        .collect();
    let Some((&last, rest)) = fields.split_last().filter(|(_, rest)| !rest.is_empty()) else {
        return Line2 {
            event: Some(line.trim().to_owned()).filter(|l| !l.is_empty()),
            ..Line2::default()
        };
    };
    let split = rest
        .iter()
        .position(|f| looks_like_date(f))
        .map_or(1, |d| d + 1);
    let (event, station) = rest.split_at(split.min(rest.len()));
    let (component, extra) = match last.split_once('(') {
        Some((c, e)) => (c.trim(), Some(e.trim_end_matches(')').trim())),
        None => (last, None),
    };
    let mut station = station.join(", ");
    if let Some(extra) = extra.filter(|e| !e.is_empty()) {
        station = if station.is_empty() {
            extra.to_owned()
        } else {
            format!("{station} ({extra})")
        };
    }
    Line2 {
        event: Some(event.join(", ")).filter(|e| !e.is_empty()),
        station: Some(station).filter(|s| !s.is_empty()),
        component: Some(component.to_owned()).filter(|c| !c.is_empty()),
    }
}

/// `5/19/1940`, `01/16/95` somewhere in the field.
fn looks_like_date(field: &str) -> bool {
    let b = field.as_bytes();
    (1..b.len().saturating_sub(1))
        .any(|i| b[i] == b'/' && b[i - 1].is_ascii_digit() && b[i + 1].is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::AccelUnits;

    fn azimuth(record: &Record) -> Option<f64> {
        record.components[0].azimuth_deg
    }

    fn read(text: &str) -> Result<Record, InputError> {
        read_peer_at2(text, "t.AT2", &ReadOptions::default())
    }

    const NGA: &str = "PEER NGA STRONG MOTION DATABASE RECORD\n\
        Imperial Valley-02, 5/19/1940, El Centro Array #9, 180\n\
        ACCELERATION TIME SERIES IN UNITS OF G\n\
        NPTS=      7, DT=   .0100 SEC,                          \n\
        \x20 -.1416764E-03  -.1418977E-03   .1421037E-02  -.1423125E-03  -.1425214E-03\n\
        \x20  .1000000E-02   .2000000E-02\n";

    #[test]
    fn nga_west2_header_and_metadata() {
        let r = read(NGA).unwrap();
        let c = &r.components[0];
        assert_eq!(c.accel_m_s2.len(), 7);
        assert_eq!(c.dt_s, 0.01);
        assert!((c.accel_m_s2[2] - 0.1421037e-2 * 9.80665).abs() < 1e-12);
        assert_eq!(c.name, "180");
        assert_eq!(azimuth(&r), Some(180.0));
        assert_eq!(
            r.metadata.event.as_deref(),
            Some("Imperial Valley-02, 5/19/1940")
        );
        assert_eq!(r.metadata.station.as_deref(), Some("El Centro Array #9"));
    }

    #[test]
    fn header_line_variants() {
        let cases = [
            ("NPTS =   7500 , DT =   .020 SEC ,", 7500, 0.02),
            ("NPTS =  7500 , DT =   .020 SEC,", 7500, 0.02),
            ("NPTS=  4000, DT= .01000 SEC", 4000, 0.01),
            ("4096    0.0100    NPTS, DT", 4096, 0.01),
            ("0.0100  4096   DT, NPTS", 4096, 0.01),
        ];
        for (line, n, dt) in cases {
            assert_eq!(labelled_npts_dt(line), Some((n, dt)), "{line}");
        }
        assert_eq!(
            labelled_npts_dt("ACCELERATION TIME SERIES IN UNITS OF G"),
            None
        );
    }

    #[test]
    fn peer_2000_line2_with_station_number() {
        let l =
            peer_line2("IMPERIAL VALLEY 5/19/40 0439, EL CENTRO ARRAY #9, 270 (USGS STATION 117)");
        assert_eq!(l.event.as_deref(), Some("IMPERIAL VALLEY 5/19/40 0439"));
        assert_eq!(
            l.station.as_deref(),
            Some("EL CENTRO ARRAY #9 (USGS STATION 117)")
        );
        assert_eq!(l.component.as_deref(), Some("270"));
        let k = peer_line2("Kobe Japan, 1/16/1995, KJMA, UP");
        assert_eq!(k.component.as_deref(), Some("UP"));
        assert_eq!(k.station.as_deref(), Some("KJMA"));
    }

    #[test]
    fn vertical_and_bare_header_with_stated_format() {
        let text = "Data for a test record, Vertical component\n\
            The units are (g)\n\
            3 0.02\n\
            \x20  0.00630-0.00364   0.00099";
        let r = read(text).unwrap();
        let c = &r.components[0];
        assert_eq!(c.accel_m_s2.len(), 3);
        assert!((c.accel_m_s2[1] + 0.00364 * 9.80665).abs() < 1e-12);
        assert!(c.vertical);
        assert_eq!(c.name, "UP");
    }

    #[test]
    fn fixed_width_from_header_splits_glued_fields() {
        let text =
            "Title\nlisted in the format of 4F10.5\nThe units are (g)\nNPTS=  4, DT= .02000 SEC\n\
            \x20 -1.00000-112.000001234.12345 123.12345\n";
        let r = read(text).unwrap();
        let g = 9.80665;
        let v: Vec<f64> = r.components[0].accel_m_s2.iter().map(|a| a / g).collect();
        let want = [-1.0, -112.0, 1234.12345, 123.12345];
        assert!(
            v.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9),
            "{v:?}"
        );
    }

    #[test]
    fn errors_name_the_line() {
        let truncated = NGA.replace("   .1000000E-02   .2000000E-02\n", "");
        let e = read(&truncated).unwrap_err().to_string();
        assert!(
            e.contains("line 5") && e.contains("truncated: header declares 7 points, found 5"),
            "{e}"
        );

        let bad = NGA.replace("-.1418977E-03", "-.14x8977E-03");
        let e = read(&bad).unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("'-.14x8977E-03'"), "{e}");

        let nan = NGA.replace(".2000000E-02", "NaN");
        let e = read(&nan).unwrap_err().to_string();
        assert!(
            e.contains("line 6") && e.contains("'NaN' is not a finite number"),
            "{e}"
        );

        let more = format!("{NGA}   .1000000E-02\n");
        let e = read(&more).unwrap_err().to_string();
        assert!(
            e.contains("line 7") && e.contains("more values than declared"),
            "{e}"
        );

        let zero_dt = NGA.replace("DT=   .0100", "DT=   .0000");
        let e = read(&zero_dt).unwrap_err().to_string();
        assert!(
            e.contains("line 4") && e.contains("dt must be a positive"),
            "{e}"
        );

        let no_units = NGA.replace("IN UNITS OF G", "");
        let e = read(&no_units).unwrap_err().to_string();
        assert!(e.contains("give units: g, gal or m/s^2"), "{e}");
        let given = ReadOptions {
            units: Some(AccelUnits::Gal),
            ..ReadOptions::default()
        };
        assert!(read_peer_at2(&no_units, "t", &given).is_ok());

        let velocity = NGA.replace(
            "ACCELERATION TIME SERIES IN UNITS OF G",
            "VELOCITY TIME SERIES IN UNITS OF CM/S",
        );
        let e = read(&velocity).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("velocity"), "{e}");

        let e = read("just some words\n1 2 3\n").unwrap_err().to_string();
        assert!(e.contains("no NPTS/DT line"), "{e}");
    }

    #[test]
    fn padding_on_the_last_line_is_a_note() {
        let padded = NGA.replace("   .2000000E-02\n", "   .2000000E-02   .0000000E+00\n");
        let r = read(&padded).unwrap();
        assert_eq!(r.components[0].accel_m_s2.len(), 7);
        assert!(r.metadata.notes.iter().any(|n| n.contains("line padding")));
    }

    #[test]
    fn caller_units_override_with_a_note() {
        let opts = ReadOptions {
            units: Some(AccelUnits::MPerS2),
            ..ReadOptions::default()
        };
        let r = read_peer_at2(NGA, "t", &opts).unwrap();
        assert!((r.components[0].accel_m_s2[2] - 0.1421037e-2).abs() < 1e-15);
        assert!(r.metadata.notes.iter().any(|n| n.contains("override")));
    }
}
