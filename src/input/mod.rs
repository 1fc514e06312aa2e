//! Readers for the files users bring: earthquake records from strong-motion databases
//! and deck responses exported by finite-element programs.
//!
//! Every reader takes the file's bytes and its name (for messages) and returns plain
//! data in SI units, or an [`InputError`] that names the file, the line and what was
//! expected there. Nothing here touches the solver's types: [`crate::input::axes`]
//! maps records onto the deck axes.

pub mod assemble;
pub mod axes;
pub mod bridge;
pub mod describe;
pub mod eigen_recorder;
#[cfg(test)]
pub(crate) mod fuzz;
pub mod modal;
pub mod modal_report;
pub mod motion;
pub mod vehicle;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Standard gravity used to convert records in g [m/s^2].
pub const G_M_S2: f64 = 9.806_65;

/// Units of acceleration a record may be stored in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AccelUnits {
    /// Multiples of standard gravity.
    G,
    /// Gal = cm/s^2.
    Gal,
    /// m/s^2.
    MPerS2,
}

impl AccelUnits {
    /// The factor that converts a value in these units to m/s^2.
    pub fn to_m_s2(self) -> f64 {
        match self {
            AccelUnits::G => G_M_S2,
            AccelUnits::Gal => 0.01,
            AccelUnits::MPerS2 => 1.0,
        }
    }

    /// Parses the usual spellings: `g`; `gal`, `cm/s2`, `cm/s^2`, `cm/s/s`, `cm/sec/sec`,
    /// `cm/sec2`; `m/s2`, `m/s^2`, `mps2` (any case).
    pub fn parse(text: &str) -> Option<AccelUnits> {
        let t: String = text
            .trim()
            .to_ascii_lowercase()
            .chars()
            .filter(|c| !c.is_whitespace())
            .collect();
        match t.as_str() {
            "g" => Some(AccelUnits::G),
            "gal" | "cm/s2" | "cm/s^2" | "cm/s/s" | "cm/sec/sec" | "cm/sec2" | "cm/sec^2"
            | "cm/s**2" => Some(AccelUnits::Gal),
            "m/s2" | "m/s^2" | "m/s/s" | "mps2" | "m/sec/sec" | "m/sec2" | "m/s**2" => {
                Some(AccelUnits::MPerS2)
            }
            _ => None,
        }
    }
}

/// One component (channel) of a record, converted to m/s^2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Component {
    /// The component as the file names it (`NS`, `EW`, `UD`, `180`, `UP`, `360 deg` ...).
    pub name: String,
    /// Horizontal orientation, degrees clockwise from north, when the file says.
    pub azimuth_deg: Option<f64>,
    /// Whether this is the vertical component (UD, UP, Z), when the file says.
    pub vertical: bool,
    /// Sample interval [s].
    pub dt_s: f64,
    /// Accelerations [m/s^2], from the first stored sample.
    pub accel_m_s2: Vec<f64>,
}

/// The formats the readers know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionFormat {
    /// PEER NGA .AT2 (NGA-West2 `NPTS=, DT=` header or the older `npts dt` line).
    PeerAt2,
    /// NIED K-NET / KiK-net ASCII.
    Knet,
    /// COSMOS V1/V2 (Strong Motion Data Format), one or several channels.
    Cosmos,
    /// CSMIP/CDMG Volume 2 ("DMG" V2), one or several channels.
    DmgV2,
    /// Plain text: one column (dt given) or two columns (time, acceleration).
    PlainText,
    /// CSV with a header naming its columns.
    Csv,
    /// JSON.
    Json,
}

impl MotionFormat {
    /// The names a user may give a format by, with the format.
    pub const NAMES: [(&'static str, MotionFormat); 9] = [
        ("at2", MotionFormat::PeerAt2),
        ("peer", MotionFormat::PeerAt2),
        ("knet", MotionFormat::Knet),
        ("kiknet", MotionFormat::Knet),
        ("cosmos", MotionFormat::Cosmos),
        ("dmg", MotionFormat::DmgV2),
        ("text", MotionFormat::PlainText),
        ("csv", MotionFormat::Csv),
        ("json", MotionFormat::Json),
    ];

    /// Parses one of [`MotionFormat::NAMES`] (any case); the error lists them.
    pub fn parse(text: &str) -> Result<MotionFormat, String> {
        Self::NAMES
            .iter()
            .find(|(name, _)| name.eq_ignore_ascii_case(text.trim()))
            .map(|(_, f)| *f)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::NAMES.iter().map(|(n, _)| *n).collect();
                format!("`{text}`: the formats are {}", names.join(", "))
            })
    }
}

/// What the file says about where and when it was recorded.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RecordMetadata {
    /// The format it was read as.
    pub format: Option<MotionFormat>,
    /// Earthquake (name, date) as the header gives it.
    pub event: Option<String>,
    /// Station name or code.
    pub station: Option<String>,
    /// Origin or trigger time as the header gives it.
    pub start_time: Option<String>,
    /// What the reader did to the values (scale factor applied, mean removed, units
    /// assumed from the header ...), for the user to see.
    pub notes: Vec<String>,
}

impl RecordMetadata {
    /// What the header says the record is, for titles and default names: the event and
    /// the station (`Imperial Valley 1940, El Centro Array #9`), either alone, or `None`
    /// when the header names neither.
    pub fn display_name(&self) -> Option<String> {
        let clean = |s: &Option<String>| {
            s.as_deref()
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_owned)
        };
        match (clean(&self.event), clean(&self.station)) {
            (Some(e), Some(s)) => Some(format!("{e}, {s}")),
            (Some(x), None) | (None, Some(x)) => Some(x),
            (None, None) => None,
        }
    }
}

/// A record: one or more components with metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Where it comes from.
    pub metadata: RecordMetadata,
    /// Its components, in file order.
    pub components: Vec<Component>,
}

/// What the caller knows that a file may not say.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReadOptions {
    /// Read as this format instead of detecting it.
    pub format: Option<MotionFormat>,
    /// Units of the stored values; required when the file does not state them. When the
    /// file states units and the caller gives different ones, the caller wins and a note
    /// says so.
    pub units: Option<AccelUnits>,
    /// Sample interval [s] for files that do not give it (one-column text).
    pub dt_s: Option<f64>,
}

/// Everything that can be wrong with an input file.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InputError {
    /// Something at a known line (1-based) of a file.
    #[error("{file}, line {line}: {message}")]
    AtLine {
        /// File name as given by the caller.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// Something about the file as a whole.
    #[error("{file}: {message}")]
    InFile {
        /// File name as given by the caller.
        file: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

impl InputError {
    /// An error at `line` (1-based) of `file`.
    pub fn at_line(file: &str, line: usize, message: impl Into<String>) -> InputError {
        InputError::AtLine {
            file: file.to_owned(),
            line,
            message: message.into(),
        }
    }

    /// An error about `file` as a whole.
    pub fn in_file(file: &str, message: impl Into<String>) -> InputError {
        InputError::InFile {
            file: file.to_owned(),
            message: message.into(),
        }
    }
}
