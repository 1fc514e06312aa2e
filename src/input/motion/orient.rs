//! Component orientation from the way files name their components: `180`, `360 deg`,
//! `S90W`, `N-S`, `UP`, `DWN`, `HNZ` ...

/// Horizontal azimuth or vertical, as far as a component's name tells.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Orientation {
    /// Degrees clockwise from north, in [0, 360).
    pub azimuth_deg: Option<f64>,
    /// Whether the component is vertical.
    pub vertical: bool,
}

impl Orientation {
    /// A horizontal component at `deg` (normalised to [0, 360)).
    pub fn horizontal(deg: f64) -> Orientation {
        Orientation {
            azimuth_deg: Some(deg.rem_euclid(360.0)),
            vertical: false,
        }
    }

    /// A vertical component.
    pub fn vertical() -> Orientation {
        Orientation {
            azimuth_deg: None,
            vertical: true,
        }
    }
}

/// Reads the orientation from a component name; unknown names give neither azimuth nor
/// vertical, which is honest for `x`, `H1` or `col 2`.
pub(crate) fn orientation(name: &str) -> Orientation {
    let upper = name.trim().to_ascii_uppercase();
    let core = strip_degree_words(&upper);
    word_orientation(core)
        .or_else(|| numeric_azimuth(core))
        .or_else(|| quadrant_bearing(core))
        .or_else(|| seed_channel(core))
        .unwrap_or_default()
}

/// Drops "DEG", "DEGREES", "°" and trailing punctuation: `360 deg` -> `360`.
fn strip_degree_words(s: &str) -> &str {
    let s = s.trim_end_matches(['.', ',', ';', ':']).trim();
    let s = s
        .strip_suffix("DEGREES")
        .or_else(|| s.strip_suffix("DEG"))
        .or_else(|| s.strip_suffix('°'))
        .unwrap_or(s);
    s.trim()
}

fn word_orientation(s: &str) -> Option<Orientation> {
    let o = match s {
        "UP" | "DWN" | "DOWN" | "DN" | "UD" | "U-D" | "U" | "Z" | "V" | "VER" | "VERT"
        | "VERTICAL" => Orientation::vertical(),
        "NS" | "N-S" | "N" | "NORTH" | "NORTH-SOUTH" | "NORTH SOUTH" => {
            Orientation::horizontal(0.0)
        }
        "EW" | "E-W" | "E" | "EAST" | "EAST-WEST" | "EAST WEST" => Orientation::horizontal(90.0),
        "S" | "SOUTH" => Orientation::horizontal(180.0),
        "W" | "WEST" => Orientation::horizontal(270.0),
        _ => return None,
    };
    Some(o)
}

/// `180`, `067`, `360` (= north).
fn numeric_azimuth(s: &str) -> Option<Orientation> {
    if !s.bytes().all(|b| b.is_ascii_digit() || b == b'.') {
        return None;
    }
    let deg: f64 = s.parse().ok()?;
    (0.0..=360.0)
        .contains(&deg)
        .then(|| Orientation::horizontal(deg))
}

/// Surveyor's bearings: `S00E` = 180, `S90W` = 270, `N90E` = 90, `N45W` = 315.
fn quadrant_bearing(s: &str) -> Option<Orientation> {
    let compact: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    let bytes = compact.as_bytes();
    if bytes.len() < 3 {
        return None;
    }
    let from = bytes[0];
    let to = bytes[bytes.len() - 1];
    if !matches!(from, b'N' | b'S') || !matches!(to, b'E' | b'W') {
        return None;
    }
    let angle: f64 = compact[1..compact.len() - 1].parse().ok()?;
    if !(0.0..=90.0).contains(&angle) {
        return None;
    }
    let deg = match (from, to) {
        (b'N', b'E') => angle,
        (b'N', _) => 360.0 - angle,
        (_, b'E') => 180.0 - angle,
        _ => 180.0 + angle,
    };
    Some(Orientation::horizontal(deg))
}

/// SEED channel codes of accelerometers and seismometers: `HNZ`, `BNZ`, `HNE`, `HNN`.
fn seed_channel(s: &str) -> Option<Orientation> {
    let b = s.as_bytes();
    if b.len() != 3 || !b"BHSEMLC".contains(&b[0]) || !b"NLGH".contains(&b[1]) {
        return None;
    }
    match b[2] {
        b'Z' => Some(Orientation::vertical()),
        b'N' => Some(Orientation::horizontal(0.0)),
        b'E' => Some(Orientation::horizontal(90.0)),
        _ => None,
    }
}

/// Guesses a component name from free header text such as
/// "El Centro 1940 North South Component": `NS`, `EW` or `UP`.
pub(crate) fn component_from_text(text: &str) -> Option<&'static str> {
    let up = text.to_ascii_uppercase();
    let has = |words: &[&str]| words.iter().any(|w| up.contains(w));
    if has(&["NORTH SOUTH", "NORTH-SOUTH", " N-S ", "(N-S)"]) {
        Some("NS")
    } else if has(&["EAST WEST", "EAST-WEST", " E-W ", "(E-W)"]) {
        Some("EW")
    } else if has(&["VERTICAL"]) {
        Some("UP")
    } else {
        labelled_component(&up)
    }
}

/// `NS component`, `component UD`: a short direction word next to "COMPONENT".
fn labelled_component(up: &str) -> Option<&'static str> {
    let words: Vec<&str> = up
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
        .filter(|w| !w.is_empty())
        .collect();
    let direction = |w: &str| match w {
        "NS" | "N-S" => Some("NS"),
        "EW" | "E-W" => Some("EW"),
        "UD" | "U-D" | "UP" => Some("UD"),
        _ => None,
    };
    words.windows(2).find_map(|pair| match pair {
        [w, c] if c.starts_with("COMPONENT") => direction(w),
        [c, w] if c.starts_with("COMPONENT") => direction(w),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn az(name: &str) -> Option<f64> {
        orientation(name).azimuth_deg
    }

    #[test]
    fn names_files_use() {
        assert_eq!(az("180"), Some(180.0));
        assert_eq!(az("270"), Some(270.0));
        assert_eq!(az("067"), Some(67.0));
        assert_eq!(az("360 deg"), Some(0.0));
        assert_eq!(az(" 90 DEG"), Some(90.0));
        assert_eq!(az("S00E"), Some(180.0));
        assert_eq!(az("S90W"), Some(270.0));
        assert_eq!(az("N45W"), Some(315.0));
        assert_eq!(az("N-S"), Some(0.0));
        assert_eq!(az("E-W"), Some(90.0));
        for v in ["UP", "DWN", "UD", "Up", "U-D", "HNZ", "BNZ", "z"] {
            assert!(orientation(v).vertical, "{v}");
            assert_eq!(az(v), None);
        }
        assert_eq!(orientation("x"), Orientation::default());
        assert_eq!(orientation("H1"), Orientation::default());
        assert_eq!(az("400"), None);
    }

    #[test]
    fn header_text_hints() {
        let t = "Data for El Centro 1940 North South Component (Peknold Version)";
        assert_eq!(component_from_text(t), Some("NS"));
        assert_eq!(component_from_text("nothing here"), None);
        assert_eq!(
            component_from_text(";NS  component, Peak given in unit [g]"),
            Some("NS")
        );
    }
}
