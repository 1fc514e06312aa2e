//! What a study asks for, and its expansion into runs.
//!
//! A study is one or more sweeps — products of vehicles x speeds x origins x directions x
//! lanes x earthquakes (excitation fields) x PGA levels — plus explicit runs (a traffic
//! snapshot: the vehicles on the bridge when the shaking starts). `"paper": "fig6"` is the
//! paper's Fig. 6 study: every vehicle (default car, bus, truck) in every field, at rest to
//! 30 m/s in steps of 2 m/s from the bridge entry, and from every deck node at 20 m/s.

use serde::{Deserialize, Serialize};

use crate::sim::{
    ExcitationField, Origin, Preset, Scenario, SimError, SummaryWindow, Travel, VehicleParams,
};

/// Most runs one study may hold.
pub const MAX_RUNS: usize = 100_000;

/// Default lane width [m]: an expressway lane in Japan (and most of Europe).
pub const DEFAULT_LANE_WIDTH_M: f64 = 3.5;

/// A vehicle: a preset's name or every parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum VehicleSpec {
    /// `"car"`, `"bus"` or `"truck"` (the service also takes its stored vehicles' names).
    Preset(String),
    /// Every parameter.
    Custom(Box<VehicleParams>),
}

impl VehicleSpec {
    /// The parameters; the error names what is not a preset.
    pub fn params(&self) -> Result<VehicleParams, String> {
        match self {
            VehicleSpec::Preset(name) => Preset::from_name(name)
                .map(VehicleParams::preset)
                .ok_or_else(|| format!("vehicle `{name}` is not car, bus or truck")),
            VehicleSpec::Custom(params) => Ok((**params).clone()),
        }
    }
}

/// Values of a swept quantity: a list, or a range `{"from", "to", "step"}` (both ends
/// included when `to` is reached within a millionth of a step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum Values {
    /// These values.
    List(Vec<f64>),
    /// from, from + step, ... up to to.
    Range {
        /// First value.
        from: f64,
        /// Last value (included when reached).
        to: f64,
        /// Increment, > 0.
        step: f64,
    },
}

impl Values {
    /// The values, each within `range`; `what` names the field in errors.
    pub fn expand(&self, what: &str, range: &crate::bounds::Range) -> Result<Vec<f64>, String> {
        let values = match *self {
            Values::List(ref v) => {
                for (i, &x) in v.iter().enumerate() {
                    range
                        .check(&format!("{what}[{i}]"), x)
                        .map_err(|e| e.to_string())?;
                }
                v.clone()
            }
            Values::Range { from, to, step } => {
                range
                    .check(&format!("{what}.from"), from)
                    .map_err(|e| e.to_string())?;
                range
                    .check(&format!("{what}.to"), to)
                    .map_err(|e| e.to_string())?;
                if to < from {
                    return Err(format!("{what}.to = {to}: give to >= from = {from}"));
                }
                if !(step.is_finite() && step > 0.0) {
                    return Err(format!(
                        "{what}.step = {}: give a step > 0",
                        crate::bounds::Number(step)
                    ));
                }
                let n = ((to - from) / step + 1e-6).floor();
                if n.is_nan() || n >= MAX_RUNS as f64 {
                    return Err(format!(
                        "{what}.step = {}: from {from} to {to} that is more than {MAX_RUNS} values; give a larger step",
                        crate::bounds::Number(step)
                    ));
                }
                (0..=n as usize).map(|i| from + step * i as f64).collect()
            }
        };
        if values.is_empty() {
            return Err(format!("{what}: no values"));
        }
        if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
            return Err(format!("{what}: {bad} is not a finite number"));
        }
        Ok(values)
    }
}

/// Where the runs of a sweep start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Origins {
    /// The bridge entry: the deck's first node travelling towards increasing chainage,
    /// its last node the other way (chainage 0 on a road).
    Entry,
    /// Every deck node.
    AllNodes,
    /// These deck nodes (1 = lowest chainage).
    Nodes(Vec<usize>),
    /// These chainages [m].
    ChainagesM(Vec<f64>),
}

/// How the excitation is scaled.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum PgaLevels {
    /// As recorded.
    #[default]
    AsRecorded,
    /// Factors on the record (and the deck response: a linear bridge).
    Scales(Values),
    /// Target PGAs [m/s^2]: each field is scaled so that its PGA (the largest horizontal
    /// ground acceleration, X or Y) equals each target.
    #[serde(rename = "targets_m_s2")]
    TargetsMS2(Values),
}

/// A product of the swept quantities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// The vehicles (default: car, bus, truck).
    #[serde(default)]
    pub vehicles: Option<Vec<VehicleSpec>>,
    /// Intended speeds [m/s] (default 20).
    #[serde(default)]
    pub speeds_m_s: Option<Values>,
    /// Origins (default: the entry).
    #[serde(default)]
    pub origins: Option<Origins>,
    /// Directions (default: increasing chainage).
    #[serde(default)]
    pub travels: Option<Vec<Travel>>,
    /// Lane positions, +Y [m] (default 0).
    #[serde(default)]
    pub lane_offsets_m: Option<Vec<f64>>,
    /// Which fields (earthquakes), by index in the study's list (default: all).
    #[serde(default)]
    pub fields: Option<Vec<usize>>,
    /// PGA levels (default: as recorded).
    #[serde(default)]
    pub pga: PgaLevels,
}

/// One vehicle given explicitly, as in a traffic snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ExplicitRun {
    /// Your name for the vehicle (a plate, a detector's id), echoed in runs and rankings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(max_length = 200)]
    pub label: Option<String>,
    /// The vehicle.
    pub vehicle: VehicleSpec,
    /// Chainage of its centre of gravity when the shaking starts [m].
    pub chainage_m: f64,
    /// Its speed [m/s].
    pub speed_m_s: f64,
    /// Lane position, +Y [m] (default 0).
    #[serde(default)]
    pub lane_offset_m: f64,
    /// Direction (default: increasing chainage).
    #[serde(default)]
    pub travel: Travel,
    /// Which field (default 0).
    #[serde(default)]
    pub field: usize,
}

/// The paper's studies, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum PaperStudy {
    /// Fig. 6: the speed sweep and the origin sweep together.
    Fig6,
    /// At rest to 30 m/s in steps of 2 m/s from the bridge entry.
    SpeedSweep,
    /// From every deck node at 20 m/s.
    OriginSweep,
}

/// A study.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// One of the paper's studies (added to `sweeps` and `runs`).
    #[serde(default)]
    pub paper: Option<PaperStudy>,
    /// Vehicles of the paper's study (default: car, bus, truck).
    #[serde(default)]
    pub paper_vehicles: Option<Vec<VehicleSpec>>,
    /// Products of swept quantities.
    #[serde(default)]
    pub sweeps: Vec<Sweep>,
    /// Explicit runs (a traffic snapshot).
    #[serde(default)]
    pub runs: Vec<ExplicitRun>,
    /// Lane width for the lane limit (lane width - vehicle width) / 2 [m] (default 3.5).
    #[serde(default)]
    pub lane_width_m: Option<f64>,
    /// Summary window of every run (default: ground PGA to PGA + 5 s).
    #[serde(default)]
    pub window: Option<SummaryWindow>,
    /// Length of every run [s] (default: to the end of the excitation, which on a bridge is the end of the deck response; a run may not go beyond it).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// A driver who brakes to a stop, in every run (default none: speeds are held).
    #[serde(default)]
    pub driver: Option<crate::sim::DriverBraking>,
    /// Which measures every run gives (default `window`: each run ends when its summary
    /// window is over; the headline, the margins, the curves and the ranking are the
    /// window's). `whole_run` runs each to `duration_s` or the end of the excitation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measures: Option<crate::sim::Measures>,
}

/// One run of a study, resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRun {
    /// The label of an explicit run.
    pub label: Option<String>,
    /// Index of its field in the study's list.
    pub field: usize,
    /// The scenario (its `excitation_scale` carries the PGA level).
    pub scenario: Scenario,
    /// Where it starts [m].
    pub origin_chainage_m: f64,
    /// The PGA it runs under [m/s^2] (the field's, times the scale).
    pub pga_m_s2: f64,
}

/// The PGA of a field: the largest horizontal (X or Y) ground acceleration [m/s^2].
pub fn horizontal_pga_m_s2(field: &ExcitationField) -> f64 {
    let g = field.ground();
    g.component(0)
        .iter()
        .chain(g.component(1))
        .fold(0.0_f64, |m, a| m.max(a.abs()))
}

fn paper_sweeps(which: PaperStudy, vehicles: Option<Vec<VehicleSpec>>) -> Vec<Sweep> {
    let speed = Sweep {
        vehicles: vehicles.clone(),
        speeds_m_s: Some(Values::Range {
            from: 0.0,
            to: 30.0,
            step: 2.0,
        }),
        origins: Some(Origins::Entry),
        travels: None,
        lane_offsets_m: None,
        fields: None,
        pga: PgaLevels::AsRecorded,
    };
    let origin = Sweep {
        speeds_m_s: Some(Values::List(vec![20.0])),
        origins: Some(Origins::AllNodes),
        vehicles,
        ..speed.clone()
    };
    match which {
        PaperStudy::Fig6 => vec![speed, origin],
        PaperStudy::SpeedSweep => vec![speed],
        PaperStudy::OriginSweep => vec![origin],
    }
}

impl StudySpec {
    /// Every run, validated against its field; errors name the sweep or run and field.
    pub fn expand(&self, fields: &[&ExcitationField]) -> Result<Vec<StudyRun>, String> {
        if fields.is_empty() {
            return Err("fields: a study needs at least one excitation field".into());
        }
        if let Some(w) = self.lane_width_m {
            crate::bounds::LANE_WIDTH_M
                .check("lane_width_m", w)
                .map_err(|e| e.to_string())?;
        }
        let mut sweeps = self.sweeps.clone();
        if let Some(paper) = self.paper {
            sweeps.extend(paper_sweeps(paper, self.paper_vehicles.clone()));
        }
        if sweeps.is_empty() && self.runs.is_empty() {
            return Err("a study needs `paper`, `sweeps` or `runs`".into());
        }
        let pgas: Vec<f64> = fields.iter().map(|f| horizontal_pga_m_s2(f)).collect();
        let mut out = Vec::new();
        let base = |vehicle: VehicleParams, origin: Origin, speed: f64| {
            let mut s = Scenario::new(vehicle, origin, speed);
            s.duration_s = self.duration_s;
            s.driver = self.driver;
            s.measures = self.measures.unwrap_or(crate::sim::Measures::Window);
            if let Some(w) = self.window {
                s.window = w;
            }
            s
        };
        let push = |out: &mut Vec<StudyRun>,
                    at: &str,
                    field: usize,
                    scenario: Scenario,
                    label: Option<String>| {
            let origin_chainage_m = scenario
                .validate(fields[field])
                .map_err(|e: SimError| format!("{at}: {e}"))?;
            if out.len() >= MAX_RUNS {
                return Err(format!("the study has more than {MAX_RUNS} runs"));
            }
            out.push(StudyRun {
                label,
                field,
                pga_m_s2: pgas[field] * scenario.excitation_scale,
                origin_chainage_m,
                scenario,
            });
            Ok(())
        };
        for (i, sweep) in sweeps.iter().enumerate() {
            let at = format!("sweeps[{i}]");
            let vehicles: Vec<VehicleParams> = match &sweep.vehicles {
                None => Preset::ALL.into_iter().map(VehicleParams::preset).collect(),
                Some(v) if v.is_empty() => return Err(format!("{at}.vehicles: none given")),
                Some(v) => v
                    .iter()
                    .enumerate()
                    .map(|(j, v)| v.params().map_err(|e| format!("{at}.vehicles[{j}]: {e}")))
                    .collect::<Result<_, _>>()?,
            };
            let speeds = match &sweep.speeds_m_s {
                None => vec![20.0],
                Some(v) => v.expand(&format!("{at}.speeds_m_s"), &crate::bounds::SPEED_M_S)?,
            };
            let travels = sweep
                .travels
                .clone()
                .unwrap_or_else(|| vec![Travel::IncreasingChainage]);
            let lanes = sweep.lane_offsets_m.clone().unwrap_or_else(|| vec![0.0]);
            for (j, &lane) in lanes.iter().enumerate() {
                crate::bounds::LANE_OFFSET_M
                    .check(&format!("{at}.lane_offsets_m[{j}]"), lane)
                    .map_err(|e| e.to_string())?;
            }
            let field_ids = sweep
                .fields
                .clone()
                .unwrap_or_else(|| (0..fields.len()).collect());
            if let Some(&bad) = field_ids.iter().find(|&&f| f >= fields.len()) {
                return Err(format!(
                    "{at}.fields: {bad} is not an index of the {} fields",
                    fields.len()
                ));
            }
            for &field in &field_ids {
                let scales: Vec<f64> = match &sweep.pga {
                    PgaLevels::AsRecorded => vec![1.0],
                    PgaLevels::Scales(v) => v.expand(
                        &format!("{at}.pga.scales"),
                        &crate::bounds::EXCITATION_SCALE,
                    )?,
                    PgaLevels::TargetsMS2(v) => {
                        if pgas[field] <= 0.0 {
                            return Err(format!(
                                "{at}.pga.targets_m_s2: field {field} has no horizontal motion to scale"
                            ));
                        }
                        v.expand(&format!("{at}.pga.targets_m_s2"), &crate::bounds::PGA_M_S2)?
                            .into_iter()
                            .map(|t| t / pgas[field])
                            .collect()
                    }
                };
                let deck = fields[field].deck();
                for &travel in &travels {
                    let origins: Vec<Origin> = match &sweep.origins {
                        None | Some(Origins::Entry) => {
                            vec![Origin::ChainageM(match (deck, travel) {
                                (Some(d), Travel::IncreasingChainage) => d.start_m(),
                                (Some(d), Travel::DecreasingChainage) => d.end_m(),
                                (None, _) => 0.0,
                            })]
                        }
                        Some(Origins::AllNodes) => {
                            let n = deck.map_or(0, |d| d.n_nodes());
                            if n == 0 {
                                return Err(format!(
                                    "{at}.origins: all_nodes needs a bridge; field {field} is a road"
                                ));
                            }
                            (1..=n).map(Origin::DeckNode).collect()
                        }
                        Some(Origins::Nodes(n)) => n.iter().map(|&k| Origin::DeckNode(k)).collect(),
                        Some(Origins::ChainagesM(x)) => {
                            for (j, &x) in x.iter().enumerate() {
                                crate::bounds::CHAINAGE_M
                                    .check(&format!("{at}.origins.chainages_m[{j}]"), x)
                                    .map_err(|e| e.to_string())?;
                            }
                            x.iter().map(|&x| Origin::ChainageM(x)).collect()
                        }
                    };
                    for vehicle in &vehicles {
                        for &speed in &speeds {
                            for origin in &origins {
                                for &lane in &lanes {
                                    for &scale in &scales {
                                        let mut s = base(vehicle.clone(), *origin, speed);
                                        s.travel = travel;
                                        s.lane_offset_m = lane;
                                        s.excitation_scale = scale;
                                        push(&mut out, &at, field, s, None)?;
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        for (i, run) in self.runs.iter().enumerate() {
            let at = format!("runs[{i}]");
            if run.field >= fields.len() {
                return Err(format!(
                    "{at}.field: {} is not an index of the {} fields",
                    run.field,
                    fields.len()
                ));
            }
            if let Some(label) = &run.label {
                if label.chars().count() > 200 {
                    return Err(format!("{at}.label: at most 200 characters"));
                }
                // Labels are echoed in listings, logs and plots.
                if let Some(c) = label.chars().find(|c| c.is_control()) {
                    return Err(format!(
                        "{at}.label: holds the control character U+{:04X}, which no label may hold",
                        c as u32
                    ));
                }
            }
            let vehicle = run.vehicle.params().map_err(|e| format!("{at}: {e}"))?;
            let mut s = base(vehicle, Origin::ChainageM(run.chainage_m), run.speed_m_s);
            s.travel = run.travel;
            s.lane_offset_m = run.lane_offset_m;
            push(&mut out, &at, run.field, s, run.label.clone())?;
        }
        Ok(out)
    }

    /// The lane width the limits use [m].
    pub fn lane_width_m(&self) -> f64 {
        self.lane_width_m.unwrap_or(DEFAULT_LANE_WIDTH_M)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::fuzz::{variants, XorShift};
    use crate::sim::{simulate, SolverOptions};

    /// Study documents cut short or garbled end in an error or in runs that validate and
    /// simulate, never in a panic: the first and last run of each spec that expands are
    /// run to their end.
    #[test]
    fn garbled_study_specs_never_panic_and_what_expands_runs() {
        let field = crate::example::example_field();
        let valid = r#"{
  "sweeps": [
    {"vehicles": ["car", "truck"],
     "speeds_m_s": {"from": 0, "to": 30, "step": 10},
     "origins": {"nodes": [1, 46, 91]}, "travels": ["increasing_chainage", "decreasing_chainage"],
     "lane_offsets_m": [0.0, 0.5], "pga": {"targets_m_s2": [1.5, 3.0]}}
  ],
  "runs": [{"vehicle": "bus", "chainage_m": 600.0, "speed_m_s": 14.0, "lane_offset_m": -0.3}],
  "lane_width_m": 3.5, "duration_s": 12.0,
  "window": {"kind": "after_ground_pga", "duration_s": 5.0}
}"#;
        let spec: StudySpec = serde_json::from_str(valid).expect("the valid spec reads");
        let runs = spec.expand(&[&field]).expect("and expands");
        assert!(runs.len() > 100, "{}", runs.len());
        let mut rng = XorShift(0x5851_F42D_4C95_7F2D);
        let (mut expanded, mut refused) = (0, 0);
        let try_spec = |spec: StudySpec, expanded: &mut usize, refused: &mut usize| match spec
            .expand(&[&field])
        {
            Ok(runs) => {
                *expanded += 1;
                for run in [runs.first(), runs.last()].into_iter().flatten() {
                    let _ = simulate(&field, &run.scenario, &SolverOptions::default(), None);
                }
            }
            Err(_) => *refused += 1,
        };
        // Bytes: mostly broken JSON, which serde refuses.
        for text in variants(valid, 100, &mut rng) {
            if let Ok(spec) = serde_json::from_str::<StudySpec>(&text) {
                try_spec(spec, &mut expanded, &mut refused);
            }
        }
        // Values: one to three numbers of the spec replaced by extremes.
        let tree: serde_json::Value = serde_json::from_str(valid).unwrap();
        let numbers = numbers_in(&tree, String::new());
        const EXTREMES: [f64; 9] = [0.0, -1.0, 1e-300, 1e300, -1e300, 1e9, 0.5, 91.0, 92.0];
        for _ in 0..300 {
            let mut tree = tree.clone();
            for _ in 0..1 + rng.below(3) {
                let path = &numbers[rng.below(numbers.len())];
                *tree.pointer_mut(path).unwrap() = EXTREMES[rng.below(EXTREMES.len())].into();
            }
            match serde_json::from_value::<StudySpec>(tree) {
                Ok(spec) => try_spec(spec, &mut expanded, &mut refused),
                Err(_) => refused += 1,
            }
        }
        assert!(
            expanded > 10 && refused > 10,
            "{expanded} expanded, {refused} refused"
        );
    }

    /// JSON pointers of every number in `value`.
    fn numbers_in(value: &serde_json::Value, at: String) -> Vec<String> {
        match value {
            serde_json::Value::Number(_) => vec![at],
            serde_json::Value::Array(items) => items
                .iter()
                .enumerate()
                .flat_map(|(i, v)| numbers_in(v, format!("{at}/{i}")))
                .collect(),
            serde_json::Value::Object(map) => map
                .iter()
                .flat_map(|(k, v)| numbers_in(v, format!("{at}/{k}")))
                .collect(),
            _ => Vec::new(),
        }
    }
}
