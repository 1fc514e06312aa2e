//! NIED K-NET and KiK-net ASCII files (`.NS .EW .UD`, KiK-net `.NS1 ... .UD2`).
//!
//! A 17-line header of `label  value` lines (label in columns 1-18), then integer counts,
//! 8 per line. Acceleration in gal = (counts − mean(counts)) × scale factor, as NIED
//! documents; the result is checked against the header's `Max. Acc. (gal)`. KiK-net
//! numbers its directions 1-3 for the borehole sensor and 4-6 for the surface one; the
//! component name says which (`NS1 (borehole)`).

use super::lex::{self, FixedFormat};
use super::orient::{self, Orientation};
use super::{begin, check_dt, make_component, peak, peak_note, resolve_units, Stated};
use crate::input::{InputError, MotionFormat, ReadOptions, Record, RecordMetadata};

/// The header labels, longest first where one is a prefix of another.
const LABELS: [&str; 17] = [
    "Origin Time",
    "Station Lat.",
    "Station Long.",
    "Station Height(m)",
    "Station Code",
    "Lat.",
    "Long.",
    "Depth. (km)",
    "Mag.",
    "Record Time",
    "Sampling Freq(Hz)",
    "Duration Time(s)",
    "Dir.",
    "Scale Factor",
    "Max. Acc. (gal)",
    "Last Correction",
    "Memo.",
];

/// Counts are written 8 per line in 9 columns.
const COUNT_FORMAT: FixedFormat = FixedFormat {
    per_line: 8,
    width: 9,
};

/// Reads a K-NET or KiK-net ASCII file.
pub fn read_knet(text: &str, file: &str, options: &ReadOptions) -> Result<Record, InputError> {
    let text = begin(text, file)?;
    let lines = lex::split_lines(&text);
    let header = Header::parse(&lines);
    let dt = sample_interval(&header, file)?;
    let scale = ScaleFactor::from_header(&header, file)?;
    let counts = read_counts(&lines, header.data_start, file)?;
    let mut notes = Vec::new();
    check_length(&header, counts.len(), dt, lines.len(), file, &mut notes)?;
    let mut gal = counts;
    let mean = remove_mean_and_scale(&mut gal, scale.gal_per_count());
    notes.push(format!(
        "acceleration = (counts - mean {mean:.3}) x {}/{} {}",
        lex::show(scale.numerator),
        lex::show(scale.denominator),
        scale.units_text
    ));
    if let Some(note) = max_acc_note(&header, &gal) {
        notes.push(note);
    }
    let stated = scale.units.map(|units| Stated {
        units,
        source: format!("the Scale Factor (line {})", scale.line),
    });
    let units = resolve_units(stated, options, file, &mut notes)?;
    let (name, orientation, dir_note) = direction(header.value("Dir.").unwrap_or(""));
    notes.extend(dir_note);
    notes.push("times are JST (UTC+9)".to_owned());
    let metadata = RecordMetadata {
        format: Some(MotionFormat::Knet),
        event: event(&header),
        station: header.value("Station Code").map(str::to_owned),
        start_time: header.value("Record Time").map(|t| format!("{t} JST")),
        notes,
    };
    Ok(Record {
        metadata,
        components: vec![make_component(name, orientation, dt, gal, units.to_m_s2())],
    })
}

/// Whether the top of a file looks like K-NET ASCII.
pub(crate) fn looks_like(head: &[&str]) -> bool {
    head.first().is_some_and(|l| l.starts_with("Origin Time"))
        && head.iter().take(25).any(|l| l.starts_with("Scale Factor"))
}

/// Whether a file extension is one K-NET/KiK-net use.
pub(crate) fn extension_like(ext: &str) -> bool {
    let base = ext.trim_end_matches(|c: char| c.is_ascii_digit());
    matches!(base, "ns" | "ew" | "ud") && ext.len() <= 3
}

/// The header's label/value pairs and where the counts start.
struct Header<'a> {
    fields: Vec<(&'static str, &'a str, usize)>,
    data_start: usize,
}

impl<'a> Header<'a> {
    /// Reads labels until `Memo.` or the first line of numbers.
    fn parse(lines: &[&'a str]) -> Header<'a> {
        let mut fields = Vec::new();
        for (i, line) in lines.iter().enumerate().take(40) {
            if lex::is_numeric_line(line) {
                return Header {
                    fields,
                    data_start: i,
                };
            }
            if let Some(label) = LABELS.iter().find(|l| line.starts_with(**l)) {
                fields.push((*label, line[label.len()..].trim(), i + 1));
                if *label == "Memo." {
                    return Header {
                        fields,
                        data_start: i + 1,
                    };
                }
            }
        }
        let data_start = lines.len().min(40);
        Header { fields, data_start }
    }

    fn field(&self, label: &str) -> Option<(&'a str, usize)> {
        self.fields
            .iter()
            .find(|f| f.0 == label)
            .map(|f| (f.1, f.2))
    }

    fn value(&self, label: &str) -> Option<&'a str> {
        self.field(label).map(|f| f.0).filter(|v| !v.is_empty())
    }
}

/// The leading number of a value such as `100Hz` or `36.185`.
fn leading_number(value: &str) -> Option<f64> {
    let end = value
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+')))
        .unwrap_or(value.len());
    lex::parse_number(&value[..end]).ok()
}

fn sample_interval(header: &Header<'_>, file: &str) -> Result<f64, InputError> {
    let (value, line) = header.field("Sampling Freq(Hz)").ok_or_else(|| {
        InputError::in_file(
            file,
            "no 'Sampling Freq(Hz)' header line; expected e.g. 'Sampling Freq(Hz) 100Hz'",
        )
    })?;
    let hz = leading_number(value).ok_or_else(|| {
        InputError::at_line(
            file,
            line,
            format!(
                "expected a sampling frequency like '100Hz', found {}",
                lex::quote(value)
            ),
        )
    })?;
    check_dt(1.0 / hz, file, Some(line))
}

/// `7845(gal)/8223790`: gal per count = 7845 / 8223790.
struct ScaleFactor {
    numerator: f64,
    denominator: f64,
    units: Option<crate::input::AccelUnits>,
    units_text: String,
    line: usize,
}

impl ScaleFactor {
    fn from_header(header: &Header<'_>, file: &str) -> Result<ScaleFactor, InputError> {
        let (value, line) = header.field("Scale Factor").ok_or_else(|| {
            InputError::in_file(
                file,
                "no 'Scale Factor' header line; expected e.g. 'Scale Factor 7845(gal)/8223790'",
            )
        })?;
        Self::parse(value, line).ok_or_else(|| {
            InputError::at_line(
                file,
                line,
                format!(
                    "expected a scale factor like '7845(gal)/8223790', found {}",
                    lex::quote(value)
                ),
            )
        })
    }

    fn parse(value: &str, line: usize) -> Option<ScaleFactor> {
        let (left, right) = value.split_once('/')?;
        let (num, units_text) = match left.split_once('(') {
            Some((n, u)) => (n, u.trim_end_matches(')').trim()),
            None => (left, ""),
        };
        let numerator = lex::parse_number(num.trim()).ok()?;
        let denominator = lex::parse_number(right.trim()).ok()?;
        (denominator != 0.0).then(|| ScaleFactor {
            numerator,
            denominator,
            units: super::parse_units_loose(units_text),
            units_text: units_text.to_owned(),
            line,
        })
    }

    fn gal_per_count(&self) -> f64 {
        self.numerator / self.denominator
    }
}

fn read_counts(lines: &[&str], start: usize, file: &str) -> Result<Vec<f64>, InputError> {
    let mut counts = Vec::with_capacity(lines.len().saturating_sub(start) * 8);
    for (i, line) in lines.iter().enumerate().skip(start) {
        if line.trim().is_empty() {
            continue;
        }
        lex::parse_fixed(line, COUNT_FORMAT, &mut counts)
            .map_err(|bad| InputError::at_line(file, i + 1, bad.message("integer counts")))?;
    }
    if counts.is_empty() {
        return Err(InputError::in_file(file, "no counts after the header"));
    }
    Ok(counts)
}

/// Compares the count with `Duration Time(s)`: without a declared NPTS, it is the only
/// way to tell a truncated K-NET file.
fn check_length(
    header: &Header<'_>,
    found: usize,
    dt: f64,
    n_lines: usize,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<(), InputError> {
    let Some(duration) = header.value("Duration Time(s)").and_then(leading_number) else {
        return Ok(());
    };
    let expected = (duration / dt).round();
    let one_second = (1.0 / dt).round();
    if (found as f64) < expected - one_second {
        return Err(InputError::at_line(
            file,
            n_lines,
            format!(
                "truncated: header Duration Time(s) {} at {} Hz means {expected} points, found {found}",
                lex::show(duration),
                lex::show((1.0 / dt).round())
            ),
        ));
    }
    if found as f64 != expected {
        notes.push(format!(
            "{found} samples; Duration Time(s) {} suggests {expected}",
            lex::show(duration)
        ));
    }
    Ok(())
}

/// Turns counts into gal in place; returns the mean count.
fn remove_mean_and_scale(values: &mut [f64], gal_per_count: f64) -> f64 {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    for v in values.iter_mut() {
        *v = (*v - mean) * gal_per_count;
    }
    mean
}

/// Checks the converted peak against `Max. Acc. (gal)` within its print precision.
fn max_acc_note(header: &Header<'_>, gal: &[f64]) -> Option<String> {
    let text = header.value("Max. Acc. (gal)")?;
    let stated = leading_number(text)?;
    let decimals = text.split_once('.').map_or(0, |(_, d)| d.trim().len());
    let half_unit = 0.5 * 10f64.powi(-(decimals.min(15) as i32));
    let (_, found) = peak(gal)?;
    Some(peak_note(
        "Max. Acc. (gal)",
        stated,
        found,
        half_unit * (1.0 + 1e-9),
        "gal",
    ))
}

/// Name, orientation and (for KiK-net) which sensor, from the `Dir.` value.
fn direction(dir: &str) -> (String, Orientation, Option<String>) {
    let kik = |name: &str, sensor: &str, o: Orientation| {
        (
            format!("{name} ({sensor})"),
            o,
            Some(format!("KiK-net Dir. {dir}: {sensor} sensor")),
        )
    };
    match dir.trim() {
        "1" => kik("NS1", "borehole", Orientation::horizontal(0.0)),
        "2" => kik("EW1", "borehole", Orientation::horizontal(90.0)),
        "3" => kik("UD1", "borehole", Orientation::vertical()),
        "4" => kik("NS2", "surface", Orientation::horizontal(0.0)),
        "5" => kik("EW2", "surface", Orientation::horizontal(90.0)),
        "6" => kik("UD2", "surface", Orientation::vertical()),
        "" => ("unknown".to_owned(), Orientation::default(), None),
        other => (other.to_owned(), orient::orientation(other), None),
    }
}

/// `2018/01/24 19:51:00 JST, M6.2, 41.0N 142.5E, depth 30 km`.
fn event(header: &Header<'_>) -> Option<String> {
    let origin = header.value("Origin Time")?;
    let mut parts = vec![format!("{origin} JST")];
    if let Some(m) = header.value("Mag.") {
        parts.push(format!("M{m}"));
    }
    if let (Some(lat), Some(lon)) = (header.value("Lat."), header.value("Long.")) {
        parts.push(format!("{lat}N {lon}E"));
    }
    if let Some(d) = header.value("Depth. (km)") {
        parts.push(format!("depth {d} km"));
    }
    Some(parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(dir: &str, data: &str) -> String {
        format!(
            "Origin Time       2018/01/24 19:51:00\nLat.              41.0\nLong.             142.5\n\
             Depth. (km)       30\nMag.              6.2\nStation Code      AOM008\n\
             Station Lat.      41.0840\nStation Long.     141.2552\nStation Height(m) 17\n\
             Record Time       2018/01/24 19:51:36\nSampling Freq(Hz) 100Hz\nDuration Time(s)  0\n\
             Dir.              {dir}\nScale Factor      1000(gal)/1000\nMax. Acc. (gal)   1.000\n\
             Last Correction   2018/01/24 19:51:36\nMemo.             \n{data}"
        )
    }

    fn read(text: &str) -> Result<Record, InputError> {
        read_knet(text, "t.NS", &ReadOptions::default())
    }

    #[test]
    fn counts_become_gal_with_the_mean_removed() {
        let r = read(&sample("N-S", "       1        3        1        3\n")).unwrap();
        let c = &r.components[0];
        assert_eq!(c.accel_m_s2, [-0.01, 0.01, -0.01, 0.01]);
        assert_eq!(c.dt_s, 0.01);
        assert_eq!(c.azimuth_deg, Some(0.0));
        assert_eq!(r.metadata.station.as_deref(), Some("AOM008"));
        assert!(
            r.metadata.notes.iter().any(|n| n.contains("reproduces")),
            "{:?}",
            r.metadata.notes
        );
    }

    #[test]
    fn kiknet_directions_name_the_sensor() {
        let r = read(&sample("6", "       1        3        1        3\n")).unwrap();
        assert_eq!(r.components[0].name, "UD2 (surface)");
        assert!(r.components[0].vertical);
        let r = read(&sample("2", "       1        3        1        3\n")).unwrap();
        assert_eq!(r.components[0].name, "EW1 (borehole)");
        assert_eq!(r.components[0].azimuth_deg, Some(90.0));
    }

    #[test]
    fn wrong_peak_is_flagged() {
        let text = sample("E-W", "       1        5        1        3\n");
        let r = read(&text).unwrap();
        assert!(r.metadata.notes.iter().any(|n| n.starts_with("WARNING")));
    }

    #[test]
    fn errors_name_the_line() {
        let e = read(&sample("N-S", "       1        3\n       1      x3\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 19") && e.contains("'x3'"), "{e}");
        let e = read(&sample("N-S", "")).unwrap_err().to_string();
        assert!(e.contains("no counts"), "{e}");
        let no_freq =
            sample("N-S", "1 2\n").replace("Sampling Freq(Hz) 100Hz", "Sampling Freq(Hz) fast");
        let e = read(&no_freq).unwrap_err().to_string();
        assert!(e.contains("line 11") && e.contains("'fast'"), "{e}");
        let bad_scale = sample("N-S", "1 2\n").replace("1000(gal)/1000", "1000(gal)/0");
        let e = read(&bad_scale).unwrap_err().to_string();
        assert!(e.contains("line 14") && e.contains("scale factor"), "{e}");
        let truncated =
            sample("N-S", "1 2 3\n").replace("Duration Time(s)  0", "Duration Time(s)  138");
        let e = read(&truncated).unwrap_err().to_string();
        assert!(
            e.contains("truncated") && e.contains("13800 points, found 3"),
            "{e}"
        );
    }
}
