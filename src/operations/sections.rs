//! A bridge's sections: the spans between its named supports, named by the supports at
//! their ends (`P2-P3`), the unit in which closures are decided and risks counted.

use serde::{Deserialize, Serialize};

/// A named support of the deck (an abutment, a pier, a tower).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(as = NamedSupport)]
#[serde(deny_unknown_fields)]
pub struct Support {
    /// Its name (`A1`, `P2`, `T1`).
    #[schema(example = "P2")]
    pub name: String,
    /// Its chainage [m].
    pub chainage_m: f64,
}

/// A section: the deck between two supports (or a deck end and a support).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(as = DeckSection)]
pub struct Section {
    /// `P2-P3`; `start-P1` and `P9-end` for overhangs beyond the outer supports; `deck`
    /// for a bridge without named supports.
    pub name: String,
    /// Its start chainage [m].
    pub from_m: f64,
    /// Its end chainage [m].
    pub to_m: f64,
}

/// The sections of a deck from `start_m` to `end_m` held by `supports`; the error names
/// the support. Supports must lie on the deck (within a millimetre), by increasing
/// chainage, with distinct names and positions.
pub fn sections(supports: &[Support], start_m: f64, end_m: f64) -> Result<Vec<Section>, String> {
    const TOLERANCE_M: f64 = 1e-3;
    for (i, s) in supports.iter().enumerate() {
        let named = !s.name.trim().is_empty()
            && s.name.chars().count() <= 40
            && !s.name.contains('-')
            && !s.name.chars().any(char::is_control);
        if !named {
            return Err(format!(
                "supports[{i}].name: `{}` is not a support name (1 to 40 characters, no `-`, which joins section names)",
                s.name
            ));
        }
        if !(s.chainage_m.is_finite()
            && s.chainage_m >= start_m - TOLERANCE_M
            && s.chainage_m <= end_m + TOLERANCE_M)
        {
            return Err(format!(
                "supports[{i}].chainage_m: {} m is not on the deck ({start_m} to {end_m} m)",
                s.chainage_m
            ));
        }
        if let Some(prev) = i.checked_sub(1).map(|p| &supports[p]) {
            if s.chainage_m <= prev.chainage_m {
                return Err(format!(
                    "supports[{i}]: {} at {} m does not follow {} at {} m: give the supports by increasing chainage",
                    s.name, s.chainage_m, prev.name, prev.chainage_m
                ));
            }
        }
        if supports[..i].iter().any(|p| p.name == s.name) {
            return Err(format!("supports[{i}].name: `{}` is given twice", s.name));
        }
    }
    let Some((first, last)) = supports.first().zip(supports.last()) else {
        return Ok(vec![Section {
            name: "deck".into(),
            from_m: start_m,
            to_m: end_m,
        }]);
    };
    let mut out = Vec::new();
    if first.chainage_m > start_m + TOLERANCE_M {
        out.push(Section {
            name: format!("start-{}", first.name),
            from_m: start_m,
            to_m: first.chainage_m,
        });
    }
    out.extend(supports.windows(2).map(|w| Section {
        name: format!("{}-{}", w[0].name, w[1].name),
        from_m: w[0].chainage_m,
        to_m: w[1].chainage_m,
    }));
    if last.chainage_m < end_m - TOLERANCE_M {
        out.push(Section {
            name: format!("{}-end", last.name),
            from_m: last.chainage_m,
            to_m: end_m,
        });
    }
    if out.is_empty() {
        // One support: the whole deck is one section named by it.
        out.push(Section {
            name: first.name.clone(),
            from_m: start_m,
            to_m: end_m,
        });
    }
    Ok(out)
}

/// The index of the section holding `chainage_m` (a support belongs to the section
/// before it), or none off the deck.
pub fn section_at(sections: &[Section], chainage_m: f64) -> Option<usize> {
    let first = sections.first()?;
    if chainage_m.is_nan() || chainage_m < first.from_m {
        return None;
    }
    sections.iter().position(|s| chainage_m <= s.to_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn support(name: &str, chainage_m: f64) -> Support {
        Support {
            name: name.into(),
            chainage_m,
        }
    }

    #[test]
    fn sections_between_supports() {
        let s = sections(
            &[
                support("A1", 0.0),
                support("P1", 40.0),
                support("A2", 100.0),
            ],
            0.0,
            100.0,
        )
        .unwrap();
        let names: Vec<_> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["A1-P1", "P1-A2"]);
        assert_eq!(section_at(&s, 0.0), Some(0));
        assert_eq!(section_at(&s, 40.0), Some(0));
        assert_eq!(section_at(&s, 40.1), Some(1));
        assert_eq!(section_at(&s, 100.0), Some(1));
        assert_eq!(section_at(&s, 100.1), None);
        assert_eq!(section_at(&s, -0.1), None);
        assert_eq!(section_at(&s, f64::NAN), None);
        // Overhangs and no supports at all.
        let s = sections(&[support("P1", 10.0), support("P2", 90.0)], 0.0, 100.0).unwrap();
        let names: Vec<_> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["start-P1", "P1-P2", "P2-end"]);
        assert_eq!(sections(&[], 0.0, 100.0).unwrap()[0].name, "deck");
    }

    #[test]
    fn bad_supports_are_named() {
        let e = sections(&[support("P1", 50.0), support("P2", 40.0)], 0.0, 100.0).unwrap_err();
        assert!(
            e.starts_with("supports[1]: P2 at 40 m does not follow P1"),
            "{e}"
        );
        let e = sections(&[support("P1", 150.0)], 0.0, 100.0).unwrap_err();
        assert!(e.starts_with("supports[0].chainage_m"), "{e}");
        let e = sections(&[support("P-1", 50.0)], 0.0, 100.0).unwrap_err();
        assert!(e.starts_with("supports[0].name"), "{e}");
        let e = sections(&[support("P1", 10.0), support("P1", 50.0)], 0.0, 100.0).unwrap_err();
        assert!(e.contains("given twice"), "{e}");
    }
}
