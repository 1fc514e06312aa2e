//! One bridge under one record: its deck response from its modal model, its traffic
//! snapshot run on it (each run ending with its summary window unless asked otherwise),
//! the risk per vehicle and per section that the closure policy reads, and, when asked,
//! the paper's speed and origin sweeps on the same deck response.

use std::sync::atomic::AtomicBool;
use std::sync::Mutex;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::policy::{Advice, Policy, RecordIntensity, SectionCounts};
use super::sections::{section_at, sections, Section, Support};
use crate::modal::{ModalModel, ModalOptions};
use crate::sim::{
    solve_all, ExcitationField, GroundMotion, Measures, RiskSummary, Scenario, SimdLevel,
    SolverOptions, SummaryWindow,
};
use crate::study::{curves, run_all, Axis, Curve, PaperStudy, RunMeasures, StudySpec};

/// One vehicle of a traffic snapshot, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficRun {
    /// The operator's label.
    pub label: String,
    /// Its class as the operator named it (`truck`, a stored vehicle's name).
    pub class: String,
    /// The run.
    pub scenario: Scenario,
}

/// A bridge and what is on it.
#[derive(Debug, Clone, Copy)]
pub struct BridgeCase<'a> {
    /// Its modal model.
    pub model: &'a ModalModel,
    /// Its named supports, by increasing chainage.
    pub supports: &'a [Support],
    /// Lane width for the lane limit [m].
    pub lane_width_m: f64,
    /// The vehicles on it.
    pub traffic: &'a [TrafficRun],
    /// The paper's sweeps to run beside the traffic (the curves of its Fig. 6).
    pub sweeps: Option<PaperStudy>,
}

/// The risk of one vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct VehicleRisk {
    /// The operator's label.
    pub label: String,
    /// Its class as given.
    pub vehicle: String,
    /// The section where its lateral displacement peaked in the window (the end section
    /// when it peaked just beyond the deck's end while leaving or entering).
    pub section: Option<String>,
    /// Its chainage at that moment [m].
    pub chainage_at_peak_m: f64,
    /// Max |lateral displacement| in the summary window [m].
    pub max_lateral_displacement_m: f64,
    /// (lane width - vehicle width) / 2 [m].
    pub lane_limit_m: f64,
    /// Lane limit minus displacement [m]; negative: beyond its lane.
    pub margin_m: f64,
    /// Whether it went beyond its lane limit.
    pub beyond_lane: bool,
    /// Whether the earthquake's lateral force exceeded friction (Eq. 11): it slid.
    pub sliding: bool,
    /// When it started sliding [s].
    pub sliding_onset_s: Option<f64>,
    /// Whether a wheel lifted off.
    pub lift_off: bool,
    /// Max |load-transfer ratio| (1: a side lifted).
    pub max_load_transfer_ratio: f64,
}

/// The risk in one section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct SectionRisk {
    /// The section.
    #[serde(flatten)]
    pub section: Section,
    /// The advice level for this section.
    pub level: String,
    /// Vehicles whose displacement peaked in it.
    pub vehicles: usize,
    /// Of those, beyond their lane limit.
    pub beyond_lane: usize,
    /// Of those, with a wheel lifted off.
    pub lifted_off: usize,
    /// Of those, sliding.
    pub sliding: usize,
    /// The smallest margin to the lane limit of its vehicles [m].
    pub worst_margin_m: Option<f64>,
    /// The label of that vehicle.
    pub worst_vehicle: Option<String>,
}

/// How long the parts took [s].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, utoipa::ToSchema)]
pub struct AssessTimings {
    /// The deck response by modal superposition.
    pub deck_response_s: f64,
    /// The vehicle runs.
    pub runs_s: f64,
    /// The paper's sweeps, when asked (0 otherwise).
    #[serde(default)]
    pub sweeps_s: f64,
}

/// A bridge assessed (before the policy's levels are put on it).
#[derive(Debug, Clone, PartialEq)]
pub struct Assessed {
    /// The sections, in chainage order (levels still empty).
    pub sections: Vec<SectionRisk>,
    /// The vehicles on the deck in the window, by risk: smallest margin first.
    pub ranked: Vec<VehicleRisk>,
    /// Labels of vehicles not on the deck during the window (they say nothing of it).
    pub off_deck: Vec<String>,
    /// Notes of the deck response (what was assumed).
    pub notes: Vec<String>,
    /// The sweeps' curves (speed, then origin), empty unless asked.
    pub sweeps: Vec<Curve>,
    /// Timings.
    pub timings: AssessTimings,
}

/// Computes the deck response of `case.model` to `ground` and runs the traffic on it.
/// Pure: no I/O; `stop` ends the runs early (then the error says so).
///
/// # Errors
///
/// A deck response that cannot be computed, a run that fails (named by its label).
pub fn assess(
    case: &BridgeCase<'_>,
    ground: &GroundMotion,
    solver: &SolverOptions,
    level: Option<SimdLevel>,
    stop: &AtomicBool,
) -> Result<Assessed, String> {
    let started = Instant::now();
    let components = [
        ground.component(0),
        ground.component(1),
        ground.component(2),
    ];
    // The bridge's response for as long as any vehicle's window lasts: past the record
    // the ground is at rest and the bridge vibrates freely (a record that ends within 5 s
    // of its peak still gets whole windows).
    let duration_s = case
        .traffic
        .iter()
        .map(|r| r.scenario.window_end_s(ground))
        .chain(case.sweeps.map(|_| SummaryWindow::default().end_s(ground)))
        .filter(|t| t.is_finite())
        .fold(ground.duration_s(), f64::max);
    let recording = crate::modal::deck_response(
        case.model,
        ground.dt_s(),
        components,
        &ModalOptions {
            duration_s: Some(duration_s),
            ..ModalOptions::default()
        },
    )
    .map_err(|e| format!("deck response: {e}"))?;
    let (deck, notes) = crate::input::assemble::deck_response(
        &recording,
        ground,
        crate::input::assemble::RecordMismatch::Refuse,
        "modal model",
    )
    .map_err(|e| format!("deck response: {e}"))?;
    let (start_m, end_m) = (deck.start_m(), deck.end_m());
    let field = ExcitationField::new(ground.clone(), Some(deck));
    let deck_response_s = started.elapsed().as_secs_f64();
    let sections = sections(case.supports, start_m, end_m)?;

    let started = Instant::now();
    let mut origins = Vec::with_capacity(case.traffic.len());
    for run in case.traffic {
        origins.push(
            run.scenario
                .validate(&field)
                .map_err(|e| format!("vehicle {}: {e}", run.label))?,
        );
    }
    let todo: Vec<(usize, &ExcitationField, &Scenario)> = case
        .traffic
        .iter()
        .enumerate()
        .map(|(i, r)| (i, &field, &r.scenario))
        .collect();
    let results: Mutex<Vec<Option<Result<RiskSummary, String>>>> =
        Mutex::new(vec![None; case.traffic.len()]);
    solve_all(&todo, solver, level, stop, &|i, result| {
        let mut all = results.lock().unwrap_or_else(|p| p.into_inner());
        all[i] = Some(result.map_err(|e| e.to_string()));
    });
    let results = results.into_inner().unwrap_or_else(|p| p.into_inner());
    let runs_s = started.elapsed().as_secs_f64();

    let mut ranked = Vec::new();
    let mut off_deck = Vec::new();
    let mut risks: Vec<SectionRisk> = sections
        .iter()
        .map(|s| SectionRisk {
            section: s.clone(),
            level: String::new(),
            vehicles: 0,
            beyond_lane: 0,
            lifted_off: 0,
            sliding: 0,
            worst_margin_m: None,
            worst_vehicle: None,
        })
        .collect();
    for (i, (run, result)) in case.traffic.iter().zip(results).enumerate() {
        let summary = match result {
            Some(Ok(s)) => s,
            Some(Err(e)) => return Err(format!("vehicle {}: {e}", run.label)),
            None => return Err("stopped before every vehicle ran".into()),
        };
        if !summary.on_deck_in_window {
            off_deck.push(run.label.clone());
            continue;
        }
        let m = RunMeasures::new(i, &summary, run.scenario.vehicle.width_m, case.lane_width_m);
        let chainage = chainage_at(&run.scenario, origins[i], &summary);
        // On the deck in the window but at its peak just beyond an end (it was leaving
        // or entering): counted in the end section it was in.
        let section = section_at(&sections, chainage.clamp(start_m, end_m));
        let risk = VehicleRisk {
            label: run.label.clone(),
            vehicle: run.class.clone(),
            section: section.map(|k| sections[k].name.clone()),
            chainage_at_peak_m: chainage,
            max_lateral_displacement_m: m.max_lateral_displacement_m,
            lane_limit_m: m.lane_limit_m,
            margin_m: m.margin_m,
            beyond_lane: m.exceeds_lane,
            sliding: m.sliding_onset_s.is_some(),
            sliding_onset_s: m.sliding_onset_s,
            lift_off: m.lift_off,
            max_load_transfer_ratio: m.max_load_transfer_ratio,
        };
        if let Some(k) = section {
            let s = &mut risks[k];
            s.vehicles += 1;
            s.beyond_lane += usize::from(risk.beyond_lane);
            s.lifted_off += usize::from(risk.lift_off);
            s.sliding += usize::from(risk.sliding);
            if s.worst_margin_m.is_none_or(|w| risk.margin_m < w) {
                s.worst_margin_m = Some(risk.margin_m);
                s.worst_vehicle = Some(risk.label.clone());
            }
        }
        ranked.push(risk);
    }
    ranked.sort_by(|a, b| {
        a.margin_m
            .total_cmp(&b.margin_m)
            .then_with(|| a.label.cmp(&b.label))
    });
    let (sweeps, sweeps_s) = match case.sweeps {
        Some(which) => {
            let started = Instant::now();
            let curves = sweep_curves(which, &field, case.lane_width_m, solver, level, stop)?;
            (curves, started.elapsed().as_secs_f64())
        }
        None => (Vec::new(), 0.0),
    };
    Ok(Assessed {
        sections: risks,
        ranked,
        off_deck,
        notes,
        sweeps,
        timings: AssessTimings {
            deck_response_s,
            runs_s,
            sweeps_s,
        },
    })
}

/// The paper's study `which` on `field` (the bridge's deck response under the event's
/// record), as a study of it would run: each run ends with its summary window, every run
/// counts whether or not it stays on the deck; the curves against speed, then origin.
fn sweep_curves(
    which: PaperStudy,
    field: &ExcitationField,
    lane_width_m: f64,
    solver: &SolverOptions,
    level: Option<SimdLevel>,
    stop: &AtomicBool,
) -> Result<Vec<Curve>, String> {
    let spec = StudySpec {
        paper: Some(which),
        lane_width_m: Some(lane_width_m),
        measures: Some(Measures::Window),
        ..StudySpec::default()
    };
    let runs = spec.expand(&[field]).map_err(|e| format!("sweeps: {e}"))?;
    let indices: Vec<usize> = (0..runs.len()).collect();
    let done = Mutex::new(Vec::with_capacity(runs.len()));
    let failed = Mutex::new(None::<String>);
    run_all(
        &[field],
        &runs,
        &indices,
        solver,
        level,
        stop,
        &|i, result| match result {
            Ok(summary) => {
                let width_m = runs[i].scenario.vehicle.width_m;
                let m = RunMeasures::new(i, &summary, width_m, lane_width_m);
                done.lock().unwrap_or_else(|p| p.into_inner()).push((i, m));
            }
            Err(e) => {
                let mut first = failed.lock().unwrap_or_else(|p| p.into_inner());
                first.get_or_insert_with(|| format!("sweeps: run {i}: {e}"));
            }
        },
    );
    if let Some(e) = failed.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let done = done.into_inner().unwrap_or_else(|p| p.into_inner());
    if done.len() < runs.len() {
        return Err("stopped before every sweep run ended".into());
    }
    let mut out = curves(&runs, &done, Axis::SpeedMS);
    out.extend(curves(&runs, &done, Axis::OriginChainageM));
    Ok(out)
}

/// Where a vehicle was when its lateral displacement peaked in the window: between its
/// origin at the run's start and its final chainage at the run's end, in proportion to
/// the time (exact at a held speed; a braking driver's vehicle is placed a little
/// further on than it was).
fn chainage_at(scenario: &Scenario, origin_m: f64, summary: &RiskSummary) -> f64 {
    let t0 = scenario.start_time_s;
    let t1 = summary.ended_at_s;
    let t = summary.max_lateral_displacement_window.time_s;
    if t1.is_nan() || t0.is_nan() || t1 <= t0 {
        return origin_m;
    }
    let share = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    origin_m + share * (summary.final_chainage_m - origin_m)
}

impl Assessed {
    /// The policy's advice on this assessment, its levels written into the sections.
    pub fn advise(&mut self, policy: &Policy, record: &RecordIntensity) -> Advice {
        let counts: Vec<(&str, SectionCounts)> = self
            .sections
            .iter()
            .map(|s| {
                (
                    s.section.name.as_str(),
                    SectionCounts {
                        beyond_lane: s.beyond_lane,
                        lifted_off: s.lifted_off,
                    },
                )
            })
            .collect();
        let advice = policy.advise(record, &counts);
        for (s, &level) in self.sections.iter_mut().zip(&advice.section_levels) {
            s.level = policy.level_name(level).to_owned();
        }
        advice
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicBool;

    use super::{assess, BridgeCase, TrafficRun};
    use crate::operations::Support;
    use crate::sim::{
        simulate, ExcitationField, Measures, Origin, Preset, Scenario, SimdLevel, SolverOptions,
        VehicleParams,
    };
    use crate::study::{Axis, PaperStudy};

    /// The paper's Fig. 6 sweeps run beside the traffic: three curves against speed (0 to
    /// 30 m/s by 2) and three against origin (every deck node), each point the run a user
    /// would make alone with the scalar solver on the same deck response; the traffic's
    /// answer is the one without the sweeps.
    #[test]
    fn the_sweeps_are_the_runs_a_study_would_make() {
        let example = crate::example::viaduct::build_example().unwrap();
        let (deck, _) = crate::input::assemble::deck_response(
            &example.deck,
            &example.ground,
            crate::input::assemble::RecordMismatch::Refuse,
            "example",
        )
        .unwrap();
        let (start_m, end_m, nodes) = (deck.start_m(), deck.end_m(), deck.n_nodes());
        let field = ExcitationField::new(example.ground.clone(), Some(deck));
        let traffic: Vec<TrafficRun> = [(Preset::Car, 300.0), (Preset::Truck, 900.0)]
            .into_iter()
            .map(|(preset, chainage)| {
                let mut s = Scenario::new(
                    VehicleParams::preset(preset),
                    Origin::ChainageM(chainage),
                    18.0,
                );
                s.measures = Measures::WindowOnDeck;
                TrafficRun {
                    label: format!("{preset:?}"),
                    class: s.vehicle.name.clone(),
                    scenario: s,
                }
            })
            .collect();
        let supports = [
            Support {
                name: "A1".into(),
                chainage_m: start_m,
            },
            Support {
                name: "A2".into(),
                chainage_m: end_m,
            },
        ];
        let mut case = BridgeCase {
            model: &example.viaduct.model,
            supports: &supports,
            lane_width_m: 3.5,
            traffic: &traffic,
            sweeps: None,
        };
        let (options, stop) = (SolverOptions::default(), AtomicBool::new(false));
        let plain = assess(&case, &example.ground, &options, SimdLevel::best(), &stop).unwrap();
        assert!(plain.sweeps.is_empty());
        case.sweeps = Some(PaperStudy::Fig6);
        let swept = assess(&case, &example.ground, &options, SimdLevel::best(), &stop).unwrap();
        assert_eq!(swept.ranked, plain.ranked);
        assert!(swept.timings.sweeps_s > 0.0);

        let speed: Vec<_> = swept
            .sweeps
            .iter()
            .filter(|c| c.axis == Axis::SpeedMS)
            .collect();
        let origin: Vec<_> = swept
            .sweeps
            .iter()
            .filter(|c| c.axis == Axis::OriginChainageM)
            .collect();
        assert_eq!((speed.len(), origin.len()), (3, 3), "{:?}", swept.sweeps);
        let mut names: Vec<&str> = speed.iter().map(|c| c.vehicle.as_str()).collect();
        names.sort_unstable();
        assert_eq!(names, ["bus", "car", "truck"]);
        for c in &speed {
            let xs: Vec<f64> = c.points.iter().map(|p| p.x).collect();
            let want: Vec<f64> = (0..16).map(|k| 2.0 * k as f64).collect();
            assert_eq!(xs, want, "{}", c.vehicle);
            assert_eq!(c.origin_chainage_m, Some(start_m));
        }
        for c in &origin {
            assert_eq!(c.points.len(), nodes, "{}", c.vehicle);
            assert_eq!(c.speed_m_s, Some(20.0));
        }

        // Points checked against the scalar solver, run by run (the batch solver is held
        // to 1e-12 of it, tests/batch.rs).
        let check = |preset: Preset, origin_m: f64, speed_m_s: f64, got_m: f64| {
            let mut s = Scenario::new(
                VehicleParams::preset(preset),
                Origin::ChainageM(origin_m),
                speed_m_s,
            );
            s.measures = Measures::Window;
            let want = simulate(&field, &s, &options, None)
                .unwrap()
                .summary
                .max_lateral_displacement_window
                .value;
            assert!(
                (got_m - want).abs() <= 1e-12 * want.abs().max(1e-3),
                "{preset:?} from {origin_m} m at {speed_m_s} m/s: {got_m} against {want}"
            );
        };
        let bus = |curves: &[&crate::study::Curve]| {
            curves
                .iter()
                .find(|c| c.vehicle == "bus")
                .map(|c| c.points.clone())
                .unwrap()
        };
        let bus_speed = bus(&speed);
        for p in [&bus_speed[0], &bus_speed[7], &bus_speed[15]] {
            check(
                Preset::Bus,
                start_m,
                p.x,
                p.measures.max_lateral_displacement_m,
            );
        }
        let bus_origin = bus(&origin);
        let mid = &bus_origin[nodes / 2];
        check(
            Preset::Bus,
            mid.x,
            20.0,
            mid.measures.max_lateral_displacement_m,
        );
        assert!(mid.measures.max_lateral_displacement_m > 0.0);
        // From the last node the bus leaves the deck at once: a sweep run goes on to its
        // window's end on the road (as a study's does), it does not end there.
        let last = bus_origin.last().unwrap();
        check(
            Preset::Bus,
            last.x,
            20.0,
            last.measures.max_lateral_displacement_m,
        );
        assert!(last.measures.max_lateral_displacement_m > 0.01, "{last:?}");
    }
}
