//! Closure policies: ordered advice levels and the rules that raise a bridge (or one of
//! its sections) to a level, on the record's intensity measures and on the vehicles'
//! results. The default is the expressway practice of `docs/operations.md`.

use serde::{Deserialize, Serialize};

/// The most levels and rules a policy may have.
pub const MAX_LEVELS: usize = 10;
/// The most rules a policy may have.
pub const MAX_RULES: usize = 50;

/// What a rule looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RuleMeasure {
    /// The JMA instrumental intensity as reported (one decimal) of the record.
    JmaIntensity,
    /// The SI value (spectrum intensity, the Japanese definition) of the two horizontal
    /// components as a vector [cm/s = kine].
    SiCmS,
    /// The largest horizontal peak ground acceleration [m/s^2].
    PgaMS2,
    /// The largest horizontal peak ground velocity [m/s].
    PgvMS,
    /// Vehicles whose lateral displacement exceeded their lane limit, in one section.
    VehiclesBeyondLane,
    /// Vehicles a wheel of which lifted off, in one section.
    VehiclesLiftedOff,
}

impl RuleMeasure {
    /// Every measure, as named in policies.
    pub const ALL: [RuleMeasure; 6] = [
        RuleMeasure::JmaIntensity,
        RuleMeasure::SiCmS,
        RuleMeasure::PgaMS2,
        RuleMeasure::PgvMS,
        RuleMeasure::VehiclesBeyondLane,
        RuleMeasure::VehiclesLiftedOff,
    ];

    /// Its name in policies and reasons.
    pub fn name(self) -> &'static str {
        match self {
            RuleMeasure::JmaIntensity => "jma_intensity",
            RuleMeasure::SiCmS => "si_cm_s",
            RuleMeasure::PgaMS2 => "pga_m_s2",
            RuleMeasure::PgvMS => "pgv_m_s",
            RuleMeasure::VehiclesBeyondLane => "vehicles_beyond_lane",
            RuleMeasure::VehiclesLiftedOff => "vehicles_lifted_off",
        }
    }

    fn parse(name: &str) -> Option<RuleMeasure> {
        RuleMeasure::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Whether it is counted per section (a vehicle result) rather than of the record.
    pub fn per_section(self) -> bool {
        matches!(
            self,
            RuleMeasure::VehiclesBeyondLane | RuleMeasure::VehiclesLiftedOff
        )
    }
}

/// One rule as written: `measure >= at_least` raises to `level`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RuleSpec {
    /// The level it raises to (one of the policy's `levels`).
    #[schema(example = "closed")]
    pub level: String,
    /// `jma_intensity`, `si_cm_s`, `pga_m_s2`, `pgv_m_s` (of the record), or
    /// `vehicles_beyond_lane`, `vehicles_lifted_off` (counted per section).
    #[schema(example = "jma_intensity")]
    pub measure: String,
    /// The rule fires when the measure is at least this.
    #[schema(example = 5.0)]
    pub at_least: f64,
    /// Where the threshold comes from (shown with every advice it fires in).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// A closure policy as written (`PUT /v1/policy`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PolicySpec {
    /// The advice levels from the mildest (what holds when no rule fires) to the most severe.
    #[schema(example = json!(["normal", "caution", "closed"]))]
    pub levels: Vec<String>,
    /// What each level means to the people who act on it (level -> text).
    #[serde(default)]
    pub actions: std::collections::BTreeMap<String, String>,
    /// The rules.
    pub rules: Vec<RuleSpec>,
    /// A traffic snapshot older than this when the event is posted is still used, and the
    /// advice says so [s] (default 600).
    #[serde(default = "default_traffic_age")]
    pub traffic_max_age_s: f64,
}

fn default_traffic_age() -> f64 {
    600.0
}

/// A checked rule.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    /// Index of its level.
    pub level: usize,
    /// What it looks at.
    pub measure: RuleMeasure,
    /// Its threshold.
    pub at_least: f64,
    /// Its source.
    pub source: Option<String>,
}

/// A checked policy.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// The spec it was checked from.
    pub spec: PolicySpec,
    /// Its rules.
    pub rules: Vec<Rule>,
}

/// The measures of the record a bridge was assessed with.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, utoipa::ToSchema)]
pub struct RecordIntensity {
    /// JMA instrumental intensity as reported (null for a record without 3 components or
    /// shorter than 0.3 s).
    pub jma_intensity: Option<f64>,
    /// SI value of the horizontal vector [cm/s].
    pub si_cm_s: Option<f64>,
    /// Largest horizontal PGA [m/s^2].
    pub pga_m_s2: Option<f64>,
    /// Largest horizontal PGV [m/s].
    pub pgv_m_s: Option<f64>,
}

impl RecordIntensity {
    fn get(&self, measure: RuleMeasure) -> Option<f64> {
        match measure {
            RuleMeasure::JmaIntensity => self.jma_intensity,
            RuleMeasure::SiCmS => self.si_cm_s,
            RuleMeasure::PgaMS2 => self.pga_m_s2,
            RuleMeasure::PgvMS => self.pgv_m_s,
            _ => None,
        }
    }
}

/// Counts of one section's vehicles the vehicle rules look at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SectionCounts {
    /// Vehicles beyond their lane limit.
    pub beyond_lane: usize,
    /// Vehicles with a wheel lifted off.
    pub lifted_off: usize,
}

/// Why an advice is what it is: one rule that fired.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Reason {
    /// The level the rule raises to.
    pub level: String,
    /// What it looked at.
    pub measure: String,
    /// The value found.
    pub value: f64,
    /// The rule's threshold (fired: value >= threshold).
    pub threshold: f64,
    /// The section, for a vehicle rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub section: Option<String>,
    /// The rule's source.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// The advice for a bridge: its level, and each section's.
#[derive(Debug, Clone, PartialEq)]
pub struct Advice {
    /// Index of the bridge's level (the most severe of its sections' and of the record
    /// rules).
    pub level: usize,
    /// Every rule that fired, most severe first.
    pub reasons: Vec<Reason>,
    /// Each section's level index.
    pub section_levels: Vec<usize>,
}

impl Policy {
    /// Checks a policy; the error names the item (`rules[2].measure: ...`).
    pub fn new(spec: PolicySpec) -> Result<Policy, String> {
        if spec.levels.is_empty() || spec.levels.len() > MAX_LEVELS {
            return Err(format!(
                "levels: give 1 to {MAX_LEVELS} levels, mildest first"
            ));
        }
        for (i, level) in spec.levels.iter().enumerate() {
            let valid = !level.is_empty()
                && level.len() <= 40
                && level
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-');
            if !valid {
                return Err(format!(
                    "levels[{i}]: `{level}` is not a level name (1 to 40 of a-z, 0-9, _ and -)"
                ));
            }
            if spec.levels[..i].contains(level) {
                return Err(format!("levels[{i}]: `{level}` is given twice"));
            }
        }
        if let Some(unknown) = spec.actions.keys().find(|k| !spec.levels.contains(k)) {
            return Err(format!("actions.{unknown}: not one of the levels"));
        }
        if spec.rules.len() > MAX_RULES {
            return Err(format!("rules: at most {MAX_RULES}"));
        }
        crate::bounds::TRAFFIC_MAX_AGE_S
            .check("traffic_max_age_s", spec.traffic_max_age_s)
            .map_err(|e| e.to_string())?;
        let mut rules = Vec::with_capacity(spec.rules.len());
        for (i, rule) in spec.rules.iter().enumerate() {
            let level = spec
                .levels
                .iter()
                .position(|l| *l == rule.level)
                .ok_or_else(|| {
                    format!(
                        "rules[{i}].level: `{}` is not one of the levels ({})",
                        rule.level,
                        spec.levels.join(", ")
                    )
                })?;
            let measure = RuleMeasure::parse(&rule.measure).ok_or_else(|| {
                format!(
                    "rules[{i}].measure: `{}` is not one of {}",
                    rule.measure,
                    RuleMeasure::ALL.map(RuleMeasure::name).join(", ")
                )
            })?;
            crate::bounds::RULE_THRESHOLD
                .check(&format!("rules[{i}].at_least"), rule.at_least)
                .map_err(|e| e.to_string())?;
            if measure.per_section() && rule.at_least < 1.0 {
                return Err(format!(
                    "rules[{i}].at_least: {} counts vehicles; give at least 1",
                    rule.measure
                ));
            }
            rules.push(Rule {
                level,
                measure,
                at_least: rule.at_least,
                source: rule.source.clone(),
            });
        }
        Ok(Policy { spec, rules })
    }

    /// The documented default (`docs/operations.md`): caution from JMA intensity 4.0,
    /// closed from 5.0 or when a vehicle left its lane or lifted a wheel in a section.
    pub fn default_policy() -> Policy {
        let rule = |level: &str, measure: &str, at_least: f64, source: &str| RuleSpec {
            level: level.to_owned(),
            measure: measure.to_owned(),
            at_least,
            source: Some(source.to_owned()),
        };
        let spec = PolicySpec {
            levels: vec!["normal".into(), "caution".into(), "closed".into()],
            actions: [
                ("normal", "no action"),
                (
                    "caution",
                    "warn drivers (signs, radio), restrict speed and patrol the bridge",
                ),
                (
                    "closed",
                    "close the entrances and the road, inspect before reopening",
                ),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_owned(), v.to_owned()))
            .collect(),
            rules: vec![
                rule(
                    "caution",
                    "jma_intensity",
                    4.0,
                    "MLIT: road patrols from JMA intensity 4 (NILIM annual report 2012)",
                ),
                rule(
                    "closed",
                    "jma_intensity",
                    5.0,
                    "NEXCO Central: closure at measured intensity 4.5 or 5.0; 5.0 (5-lower) taken (Hanshin and Shutoko close at 5-upper, 5.5)",
                ),
                rule(
                    "closed",
                    "vehicles_beyond_lane",
                    1.0,
                    "this model: a vehicle displaced beyond its lane limit (paper, Sec. 4) may have struck the barrier or the next lane",
                ),
                rule(
                    "closed",
                    "vehicles_lifted_off",
                    1.0,
                    "this model: a wheel lifted off (load-transfer ratio 1) is a vehicle about to overturn",
                ),
            ],
            traffic_max_age_s: default_traffic_age(),
        };
        Policy::new(spec).expect("the default policy is valid")
    }

    /// The name of level `index`.
    pub fn level_name(&self, index: usize) -> &str {
        &self.spec.levels[index]
    }

    /// What level `index` means, when the policy says.
    pub fn action(&self, index: usize) -> Option<&str> {
        self.spec
            .actions
            .get(&self.spec.levels[index])
            .map(String::as_str)
    }

    /// The advice for a bridge given its record's measures and its sections' counts
    /// (`sections` = (name, counts)). A record rule applies to every section; a vehicle
    /// rule to the sections where it fired. A measure the record lacks fires nothing.
    pub fn advise(&self, record: &RecordIntensity, sections: &[(&str, SectionCounts)]) -> Advice {
        let mut reasons = Vec::new();
        let mut record_level = 0;
        let mut section_levels = vec![0; sections.len()];
        let reason = |rule: &Rule, value: f64, section: Option<&str>| Reason {
            level: self.level_name(rule.level).to_owned(),
            measure: rule.measure.name().to_owned(),
            value,
            threshold: rule.at_least,
            section: section.map(str::to_owned),
            source: rule.source.clone(),
        };
        for rule in &self.rules {
            if rule.measure.per_section() {
                for (k, (name, counts)) in sections.iter().enumerate() {
                    let n = match rule.measure {
                        RuleMeasure::VehiclesBeyondLane => counts.beyond_lane,
                        _ => counts.lifted_off,
                    } as f64;
                    if n >= rule.at_least {
                        section_levels[k] = section_levels[k].max(rule.level);
                        reasons.push(reason(rule, n, Some(name)));
                    }
                }
            } else if let Some(value) = record.get(rule.measure) {
                if value >= rule.at_least {
                    record_level = record_level.max(rule.level);
                    reasons.push(reason(rule, value, None));
                }
            }
        }
        for level in &mut section_levels {
            *level = (*level).max(record_level);
        }
        let level = section_levels
            .iter()
            .copied()
            .fold(record_level, usize::max);
        let rank = |r: &Reason| self.spec.levels.iter().position(|l| *l == r.level);
        reasons.sort_by_key(|r| std::cmp::Reverse(rank(r)));
        Advice {
            level,
            reasons,
            section_levels,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(jma: f64) -> RecordIntensity {
        RecordIntensity {
            jma_intensity: Some(jma),
            si_cm_s: Some(20.0),
            pga_m_s2: Some(2.0),
            pgv_m_s: Some(0.2),
        }
    }

    /// The default policy on hand-computed cases: the thresholds are inclusive, a
    /// vehicle rule raises only its section, a record rule every section.
    #[test]
    fn default_policy_hand_cases() {
        let p = Policy::default_policy();
        let quiet = [
            ("A1-P1", SectionCounts::default()),
            ("P1-A2", SectionCounts::default()),
        ];
        let a = p.advise(&record(3.9), &quiet);
        assert_eq!(
            (a.level, a.reasons.len(), a.section_levels.clone()),
            (0, 0, vec![0, 0])
        );
        let a = p.advise(&record(4.0), &quiet);
        assert_eq!(p.level_name(a.level), "caution");
        assert_eq!(a.section_levels, vec![1, 1]);
        assert_eq!(a.reasons[0].measure, "jma_intensity");
        assert_eq!((a.reasons[0].value, a.reasons[0].threshold), (4.0, 4.0));
        let a = p.advise(&record(4.9), &quiet);
        assert_eq!(p.level_name(a.level), "caution");
        let a = p.advise(&record(5.0), &quiet);
        assert_eq!(p.level_name(a.level), "closed");
        // Both JMA rules fired; the most severe reason first.
        assert_eq!(a.reasons.len(), 2);
        assert_eq!(a.reasons[0].level, "closed");
        // A vehicle beyond its lane in the second section closes that section only.
        let busy = [
            ("A1-P1", SectionCounts::default()),
            (
                "P1-A2",
                SectionCounts {
                    beyond_lane: 2,
                    lifted_off: 0,
                },
            ),
        ];
        let a = p.advise(&record(3.0), &busy);
        assert_eq!((a.level, a.section_levels.clone()), (2, vec![0, 2]));
        assert_eq!(a.reasons.len(), 1);
        assert_eq!(a.reasons[0].section.as_deref(), Some("P1-A2"));
        assert_eq!(a.reasons[0].value, 2.0);
        // With caution from the record, the quiet section is at caution.
        let a = p.advise(&record(4.2), &busy);
        assert_eq!(a.section_levels, vec![1, 2]);
        // A record without a JMA intensity fires no JMA rule.
        let none = RecordIntensity::default();
        assert_eq!(p.advise(&none, &quiet).level, 0);
    }

    #[test]
    fn invalid_policies_name_the_item() {
        let mut spec = Policy::default_policy().spec;
        spec.rules[1].measure = "richter".into();
        let e = Policy::new(spec).unwrap_err();
        assert!(
            e.starts_with("rules[1].measure: `richter` is not one of jma_intensity"),
            "{e}"
        );
        let mut spec = Policy::default_policy().spec;
        spec.rules[0].level = "panic".into();
        let e = Policy::new(spec).unwrap_err();
        assert!(e.starts_with("rules[0].level: `panic`"), "{e}");
        let mut spec = Policy::default_policy().spec;
        spec.rules[2].at_least = 0.5;
        assert!(Policy::new(spec)
            .unwrap_err()
            .starts_with("rules[2].at_least"));
        let mut spec = Policy::default_policy().spec;
        spec.levels.push("normal".into());
        assert!(Policy::new(spec).unwrap_err().starts_with("levels[3]"));
        let mut spec = Policy::default_policy().spec;
        spec.rules[0].at_least = f64::NAN;
        assert!(Policy::new(spec)
            .unwrap_err()
            .starts_with("rules[0].at_least"));
    }
}
