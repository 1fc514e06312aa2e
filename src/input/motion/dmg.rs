//! CSMIP/CDMG Volume 2 ("DMG" V2) corrected accelerograms, and the Caltech EERL
//! Volume II files they descend from.
//!
//! Per channel: `CORRECTED ACCELEROGRAM ... CHAN  1:  90 DEG` and ~25 text lines, 100
//! integers in 16I5 and 100 reals in 8F10.3 (fixed width: the integer fields run
//! together, `    0    01304313043 3251`), then
//! `3251 POINTS OF ACCEL DATA EQUALLY SPACED AT  .020 SEC.  (UNITS: CM/SEC/SEC)` and the
//! acceleration in 8F10.3, then velocity and displacement blocks, which are skipped.
//! Caltech files write `POINTS OF ACC DATA` without units; their `PEAK ACCELERATION = ...
//! CMS/SEC/SEC` line gives them. (Their `UNITS ARE SEC AND G/10` line describes the
//! digitised Vol. I data, not these values, and is ignored.)

use super::lex::{self, Block, FixedFormat};
use super::orient;
use super::{begin, make_component, peak, peak_note, require_same_dt, resolve_units, Stated};
use crate::input::{
    AccelUnits, Component, InputError, MotionFormat, ReadOptions, Record, RecordMetadata,
};

/// The data layout of every DMG V2 block.
const DATA_FORMAT: FixedFormat = FixedFormat {
    per_line: 8,
    width: 10,
};
/// Integer header: 100 values, 16I5.
const INT_FORMAT: FixedFormat = FixedFormat {
    per_line: 16,
    width: 5,
};
const INT_LINES: usize = 7;
/// Real header: 100 values, 8F10.3.
const REAL_LINES: usize = 13;

/// Reads a CSMIP/DMG Volume 2 (or Caltech Vol. II) file, acceleration only.
pub fn read_dmg_v2(text: &str, file: &str, options: &ReadOptions) -> Result<Record, InputError> {
    let text = begin(text, file)?;
    let lines = lex::split_lines(&text);
    let mut components = Vec::new();
    let mut notes = Vec::new();
    let mut block_start = 0;
    let mut first_block: Option<(usize, usize)> = None;
    let mut i = 0;
    while i < lines.len() {
        if is_block_start(lines[i]) {
            block_start = i;
        } else if let Some(spec) = AccelSpec::parse(lines[i], i + 1) {
            first_block.get_or_insert((block_start, i));
            let channel = ChannelAt {
                lines: &lines,
                start: block_start,
                spec_index: i,
                spec,
            };
            let (component, next) = channel.read(options, file, &mut notes)?;
            components.push(component);
            i = next;
            continue;
        }
        i += 1;
    }
    let Some((start, end)) = first_block else {
        return Err(InputError::in_file(
            file,
            "no 'NNNN POINTS OF ACCEL DATA EQUALLY SPACED AT .020 SEC' line; not a DMG Volume 2 file?",
        ));
    };
    require_same_dt(&components, file)?;
    let mut metadata = block_metadata(&lines[start..end]);
    metadata.notes.extend(notes);
    Ok(Record {
        metadata,
        components,
    })
}

/// Detects DMG/Caltech files from their first line; refuses Volume 1 with a reason.
pub(crate) fn looks_like(head: &[&str], file: &str) -> Option<Result<MotionFormat, InputError>> {
    let first = head
        .iter()
        .find(|l| !l.trim().is_empty())?
        .trim_start()
        .to_ascii_uppercase();
    if first.starts_with("CORRECTED ACCELEROGRAM") {
        return Some(Ok(MotionFormat::DmgV2));
    }
    first.starts_with("UNCORRECTED ACCELEROGRAM").then(|| {
        Err(InputError::at_line(
            file,
            1,
            "CSMIP/DMG Volume 1 (uncorrected accelerogram) is not supported; read the Volume 2 (.V2) file",
        ))
    })
}

fn is_block_start(line: &str) -> bool {
    lex::starts_with_ci(line.trim_start(), "CORRECTED ACCELEROGRAM")
}

/// `3251 POINTS OF ACCEL DATA EQUALLY SPACED AT  .020 SEC.  (UNITS: CM/SEC/SEC)`.
#[derive(Debug, Clone, PartialEq)]
struct AccelSpec {
    npts: usize,
    dt: f64,
    units: Option<AccelUnits>,
    line: usize,
}

impl AccelSpec {
    fn parse(line: &str, line_no: usize) -> Option<AccelSpec> {
        // Most lines are data: refuse them before allocating.
        if !lex::contains_ci(line, "POINTS OF ") {
            return None;
        }
        let up = line.trim().to_ascii_uppercase();
        let (count, rest) = up.split_once(char::is_whitespace)?;
        let rest = rest.trim_start().strip_prefix("POINTS OF ")?;
        let kind = rest.split_whitespace().next()?;
        if !matches!(kind, "ACC" | "ACCEL" | "ACCELERATION") {
            return None;
        }
        let npts = lex::parse_count(count)?;
        let spaced = rest.find("SPACED AT")?;
        let dt_word = rest[spaced + 9..].split_whitespace().next()?;
        let dt = lex::parse_number(dt_word.trim_end_matches('.')).ok()?;
        let units = rest
            .split_once("(UNITS:")
            .and_then(|(_, u)| u.split(')').next())
            .and_then(super::parse_units_loose);
        Some(AccelSpec {
            npts,
            dt,
            units,
            line: line_no,
        })
    }
}

/// One channel: its block start and the acceleration line.
struct ChannelAt<'a> {
    lines: &'a [&'a str],
    start: usize,
    spec_index: usize,
    spec: AccelSpec,
}

impl ChannelAt<'_> {
    fn read(
        self,
        options: &ReadOptions,
        file: &str,
        notes: &mut Vec<String>,
    ) -> Result<(Component, usize), InputError> {
        let dt = super::check_dt(self.spec.dt, file, Some(self.spec.line))?;
        let block = Block {
            start: self.spec_index + 1,
            npts: self.spec.npts,
            format: Some(DATA_FORMAT),
            what: "acceleration values",
        };
        let data = lex::read_declared(self.lines, &block, file, is_data_end)?;
        lex::refuse_extra_lines(self.lines, data.next, self.spec.npts, file)?;
        let text = &self.lines[self.start..self.spec_index];
        let name = channel_name(text);
        let stated = match self.spec.units {
            Some(units) => Some(Stated {
                units,
                source: "the POINTS OF ACCEL lines".to_owned(),
            }),
            None => peak_line_units(text).map(|units| Stated {
                units,
                source: "the PEAK ACCELERATION lines".to_owned(),
            }),
        };
        let mut unit_notes = Vec::new();
        let units = resolve_units(stated, options, file, &mut unit_notes)?;
        super::add_notes(notes, unit_notes);
        self.cross_check(&name, &data.values, super::units_label(units), notes);
        let orientation = orient::orientation(&name);
        let component = make_component(name, orientation, dt, data.values, units.to_m_s2());
        Ok((component, data.next))
    }

    /// Compares the fixed-width headers with the data line and the values: notes only,
    /// since the data line is what the data follow.
    fn cross_check(&self, name: &str, values: &[f64], units: &str, notes: &mut Vec<String>) {
        let Some(first) = self
            .spec_index
            .checked_sub(INT_LINES + REAL_LINES)
            .filter(|f| *f > self.start)
        else {
            return;
        };
        let ints = fixed_values(&self.lines[first..first + INT_LINES], INT_FORMAT);
        let reals = fixed_values(&self.lines[first + INT_LINES..self.spec_index], DATA_FORMAT);
        let (Some(ints), Some(reals)) = (ints, reals) else {
            notes.push(format!("channel {name}: integer/real headers not in the 16I5/8F10.3 layout; not cross-checked"));
            return;
        };
        if ints[52] > 0.0 && ints[52] != self.spec.npts as f64 {
            notes.push(format!(
                "channel {name}: integer header #53 says {} points, the data line {}",
                ints[52], self.spec.npts
            ));
        }
        if reals[60] > 0.0 && !super::same_dt(reals[60], self.spec.dt) {
            notes.push(format!(
                "channel {name}: real header #61 says dt = {} s",
                lex::show(reals[60])
            ));
        }
        if let Some((_, found)) = peak(values) {
            notes.push(peak_note(
                &format!("channel {name}"),
                reals[65],
                found,
                1.5e-3,
                units,
            ));
        }
    }
}

/// All 100 values of a fixed-width header block, or None when it does not fit.
fn fixed_values(lines: &[&str], format: FixedFormat) -> Option<Vec<f64>> {
    let mut out = Vec::with_capacity(100);
    for line in lines {
        lex::parse_fixed(line, format, &mut out).ok()?;
    }
    (out.len() >= 100).then_some(out)
}

fn is_data_end(line: &str) -> bool {
    let t = line.trim_start();
    t.starts_with("/&") || lex::contains_ci(t, "POINTS OF")
}

/// `CHAN  1:  90 DEG     FROM` -> `90 DEG`; Caltech `COMP S90W` -> `S90W`.
fn channel_name(text: &[&str]) -> String {
    let first = text
        .first()
        .map(|l| l.to_ascii_uppercase())
        .unwrap_or_default();
    let from_chan = first.find("CHAN").and_then(|p| {
        let (_, after) = first[p..].split_once(':')?;
        let after = after.trim();
        Some(
            after
                .strip_suffix("FROM")
                .unwrap_or(after)
                .trim()
                .to_owned(),
        )
    });
    let from_comp = || {
        first
            .find("COMP ")
            .and_then(|p| first[p + 5..].split_whitespace().next())
            .map(str::to_owned)
    };
    from_chan
        .filter(|n| !n.is_empty())
        .or_else(from_comp)
        .unwrap_or_else(|| "unknown".to_owned())
}

/// `PEAK ACCELERATION =   210.14200  CMS/SEC/SEC AT ...` -> gal.
fn peak_line_units(text: &[&str]) -> Option<AccelUnits> {
    text.iter().find_map(|line| {
        let up = line.to_ascii_uppercase();
        let (_, after) = up.split_once("PEAK ACCELERATION")?.1.split_once('=')?;
        let word = after.split_whitespace().nth(1)?;
        super::parse_units_loose(word)
    })
}

/// Drops the card sequence numbers some old files keep in columns 73-80.
fn card_text(line: &str) -> &str {
    match (line.get(..72), line.get(72..)) {
        (Some(text), Some(tail)) if tail.trim().bytes().all(|b| b.is_ascii_digit()) => text.trim(),
        _ => line.trim(),
    }
}

fn block_metadata(text: &[&str]) -> RecordMetadata {
    let line = |i: usize| text.get(i).map(|l| card_text(l)).unwrap_or("");
    let date = line(3).split("  ").next().unwrap_or("").trim();
    let event = [line(2), date]
        .iter()
        .filter(|s| !s.is_empty())
        .copied()
        .collect::<Vec<_>>()
        .join(", ");
    let number = line(5)
        .to_ascii_uppercase()
        .strip_prefix("STATION NO.")
        .and_then(|r| r.split_whitespace().next().map(str::to_owned));
    let station = match (line(6), number) {
        ("", n) => n,
        (name, Some(n)) => Some(format!("{name} (station no. {n})")),
        (name, None) => Some(name.to_owned()),
    };
    let start_time = text.iter().find_map(|l| {
        l.split_once("TRIGGER TIME:")
            .map(|(_, t)| t.trim().to_owned())
    });
    let caltech = text
        .first()
        .is_some_and(|l| l.contains("COMP ") && !l.contains("CHAN"));
    let mut notes = Vec::new();
    if caltech {
        notes.push(
            "Caltech EERL Vol. II corrected accelerogram, read with the DMG V2 layout".to_owned(),
        );
    }
    notes.push("acceleration blocks only; velocity and displacement skipped".to_owned());
    RecordMetadata {
        format: Some(MotionFormat::DmgV2),
        event: Some(event).filter(|e| !e.is_empty()),
        station,
        start_time,
        notes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A channel block: text header, 16I5/8F10.3 headers, then acc and velocity data.
    fn block(chan: &str, npts: usize, acc: &str, peak: f64) -> String {
        let mut s =
            format!("CORRECTED ACCELEROGRAM   36456-S4384-83123.01       CHAN  {chan}     FROM\n");
        s.push_str("UNCORRECTED ACCELEROGRAM DATA\nCOALINGA EARTHQUAKE\nMAY 2, 1983 16:42 PDT        (ORIGIN)\n");
        s.push_str("36456-S4384-83123.01               TRIGGER TIME: 05/02/83, 16:42:48.2 PDT\n");
        s.push_str("STATION NO. 36456   35.908N, 120.458W\nPARKFIELD FAULT ZONE 14\n");
        for _ in 0..18 {
            s.push_str("text\n");
        }
        let mut ints = vec![0usize; 100];
        ints[52] = npts;
        ints[50] = 13043;
        ints[51] = 13043;
        for row in ints.chunks(16) {
            s.push_str(&row.iter().map(|v| format!("{v:5}")).collect::<String>());
            s.push('\n');
        }
        let mut reals = vec![0.0f64; 100];
        reals[60] = 0.02;
        reals[65] = peak;
        for row in reals.chunks(8) {
            s.push_str(&row.iter().map(|v| format!("{v:10.3}")).collect::<String>());
            s.push('\n');
        }
        s.push_str(&format!(
            " {npts} POINTS OF ACCEL DATA EQUALLY SPACED AT  .020 SEC.  (UNITS: CM/SEC/SEC)\n"
        ));
        s.push_str(acc);
        s.push_str(&format!(
            " {npts} POINTS OF VELOC DATA EQUALLY SPACED AT  .020 SEC.  (UNITS: CM/SEC)\n"
        ));
        s.push_str("     1.000     2.000     3.000\n/&  ----------  END OF DATA FOR CHANNEL  1  ----------\n");
        s
    }

    fn read(text: &str) -> Result<Record, InputError> {
        read_dmg_v2(text, "t.V2", &ReadOptions::default())
    }

    #[test]
    fn channels_of_different_length_and_glued_fields() {
        let one = block("1:  90 DEG", 3, "    -3.000  1234.5671234.567\n", 1234.567);
        let two = block("2: UP", 2, "     1.000     2.000\n", 2.0);
        let text = format!("{one}{two}\u{1A}\u{1A}").replace('\n', "\r\n");
        let r = read(&text).unwrap();
        assert_eq!(r.components.len(), 2);
        let c = &r.components[0];
        assert_eq!(c.name, "90 DEG");
        assert_eq!(c.azimuth_deg, Some(90.0));
        let want = [-0.03, 12.34567, 12.34567];
        assert!(
            c.accel_m_s2
                .iter()
                .zip(want)
                .all(|(a, b)| (a - b).abs() < 1e-12),
            "{:?}",
            c.accel_m_s2
        );
        assert!(r.components[1].vertical);
        assert_eq!(r.components[1].accel_m_s2.len(), 2);
        assert_eq!(
            r.metadata.event.as_deref(),
            Some("COALINGA EARTHQUAKE, MAY 2, 1983 16:42 PDT")
        );
        assert_eq!(
            r.metadata.station.as_deref(),
            Some("PARKFIELD FAULT ZONE 14 (station no. 36456)")
        );
        let reproduced = r
            .metadata
            .notes
            .iter()
            .filter(|n| n.contains("reproduces"))
            .count();
        assert_eq!(reproduced, 2, "{:?}", r.metadata.notes);
    }

    #[test]
    fn integer_header_fields_run_together() {
        let mut out = Vec::new();
        lex::parse_fixed("    0    01304313043 3251", INT_FORMAT, &mut out).unwrap();
        assert_eq!(out, [0.0, 0.0, 13043.0, 13043.0, 3251.0]);
    }

    #[test]
    fn errors_name_the_line() {
        let e = read(&block("1:  90 DEG", 3, "    -3.000\n", 3.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 47") && e.contains("truncated: header declares 3 points, found 1"),
            "{e}"
        );
        let e = read(&block("1:  90 DEG", 2, "    -3.000     x.000\n", 3.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 47") && e.contains("'x.000'"), "{e}");
        let e = read("CORRECTED ACCELEROGRAM\nnothing else\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no 'NNNN POINTS OF ACCEL DATA"), "{e}");
        let e = read(&block(
            "1: 0 DEG",
            2,
            "     1.000     2.000\n     3.000\n",
            2.0,
        ))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("line 48") && e.contains("more values than declared"),
            "{e}"
        );
    }
}
