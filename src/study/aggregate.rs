//! What a study's runs add up to: curves of the summary measures against speed, origin
//! chainage and PGA (the paper's Fig. 6 is the first two), the margin to the lane limit
//! along the bridge (the risk map), fragility curves against PGA, and the ranking of a
//! traffic snapshot.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::fragility::{fit_lognormal, Fragility};
use super::spec::StudyRun;
use crate::sim::{RiskSummary, Travel};

/// The quantity a curve runs along.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// Intended speed [m/s].
    SpeedMS,
    /// Origin chainage [m].
    OriginChainageM,
    /// PGA [m/s^2].
    PgaMS2,
}

/// The risk measures of one run, as the curves and rankings show them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct RunMeasures {
    /// Index of the run in the study.
    pub run: usize,
    /// The paper's headline: max |lateral displacement| in the window [m].
    pub max_lateral_displacement_m: f64,
    /// When the earthquake's lateral force first exceeded friction (Eq. 11) [s].
    pub sliding_onset_s: Option<f64>,
    /// Whether a wheel lifted off.
    pub lift_off: bool,
    /// Max |load-transfer ratio| (1: a side lifted).
    pub max_load_transfer_ratio: f64,
    /// The lane limit: (lane width - vehicle width) / 2 [m].
    pub lane_limit_m: f64,
    /// Limit minus displacement: how far from leaving the lane [m] (negative: it left).
    pub margin_m: f64,
    /// Whether the displacement exceeded the lane limit.
    pub exceeds_lane: bool,
    /// Whether the vehicle was on the deck during the summary window; one that was not
    /// is ranked apart (`off_deck`), never as a risk on the bridge.
    pub on_deck_in_window: bool,
}

impl RunMeasures {
    /// The measures of `summary` for a vehicle of `width_m` in a lane of `lane_width_m`.
    pub fn new(run: usize, summary: &RiskSummary, width_m: f64, lane_width_m: f64) -> Self {
        let lane_limit_m = (lane_width_m - width_m) / 2.0;
        let d = summary.max_lateral_displacement_window.value;
        RunMeasures {
            run,
            max_lateral_displacement_m: d,
            sliding_onset_s: summary.sliding_onset_s,
            lift_off: !summary.wheel_lift_off.is_empty(),
            max_load_transfer_ratio: summary.max_load_transfer_ratio.value,
            lane_limit_m,
            margin_m: lane_limit_m - d,
            exceeds_lane: d > lane_limit_m,
            on_deck_in_window: summary.on_deck_in_window,
        }
    }
}

/// One point of a curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct CurvePoint {
    /// Where along the axis.
    pub x: f64,
    /// The run's measures.
    #[serde(flatten)]
    pub measures: RunMeasures,
}

/// Runs that differ only along one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Curve {
    /// What varies.
    pub axis: Axis,
    /// The vehicle's name.
    pub vehicle: String,
    /// The field (earthquake), by index in the study.
    pub field: usize,
    /// Direction of travel.
    pub travel: Travel,
    /// Lane position [m].
    pub lane_offset_m: f64,
    /// Speed of every point, unless the axis is speed [m/s].
    pub speed_m_s: Option<f64>,
    /// Origin of every point, unless the axis is the origin [m].
    pub origin_chainage_m: Option<f64>,
    /// PGA of every point, unless the axis is PGA [m/s^2].
    pub pga_m_s2: Option<f64>,
    /// The points, by increasing x.
    pub points: Vec<CurvePoint>,
}

/// The fitted lognormal fragility against PGA, or why no fit exists (tagged by
/// `status`, so a client tells the two apart without guessing).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum FragilityFit {
    /// The maximum-likelihood fit.
    Fitted {
        /// Median capacity theta: the PGA with a 50 % probability of exceedance [m/s^2].
        median_pga_m_s2: f64,
        /// Logarithmic standard deviation beta (dispersion) [-].
        dispersion: f64,
        /// Log-likelihood at the fit.
        log_likelihood: f64,
    },
    /// No finite fit: the reason (too few levels, or outcomes that do not overlap).
    NoFit {
        /// Why.
        reason: String,
    },
}

impl FragilityFit {
    /// The fit, if there is one.
    pub fn fitted(&self) -> Option<Fragility> {
        match *self {
            FragilityFit::Fitted {
                median_pga_m_s2,
                dispersion,
                log_likelihood,
            } => Some(Fragility {
                median: median_pga_m_s2,
                dispersion,
                log_likelihood,
            }),
            FragilityFit::NoFit { .. } => None,
        }
    }
}

/// The observed outcome at one PGA level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ObservedLevel {
    /// The PGA level [m/s^2].
    pub pga_m_s2: f64,
    /// Fraction of its runs that left the lane [-].
    pub fraction: f64,
    /// Runs at this level.
    pub runs: usize,
}

/// A fragility curve of one vehicle in one field against PGA.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct FragilityCurve {
    /// The vehicle's name.
    pub vehicle: String,
    /// The field, by index.
    pub field: usize,
    /// The limit state: leaving the lane (displacement beyond the lane limit).
    pub limit_state: String,
    /// Runs used.
    pub runs: usize,
    /// Runs that exceeded.
    pub exceeded: usize,
    /// The fit, or why there is none.
    pub fit: FragilityFit,
    /// Observed fraction exceeding at each PGA level, by increasing PGA.
    pub observed: Vec<ObservedLevel>,
}

/// Key of a number in a map (exact: values come from the same expansion).
fn key(x: f64) -> u64 {
    x.to_bits()
}

/// Every curve along `axis` with two or more points among the finished runs.
pub fn curves(runs: &[StudyRun], done: &[(usize, RunMeasures)], axis: Axis) -> Vec<Curve> {
    type GroupKey = (usize, String, u8, u64, u64, u64, u64);
    let mut groups: BTreeMap<GroupKey, Vec<CurvePoint>> = BTreeMap::new();
    for (i, m) in done {
        let r = &runs[*i];
        let (speed, origin, pga) = (r.scenario.speed_m_s, r.origin_chainage_m, r.pga_m_s2);
        let (x, k) = match axis {
            Axis::SpeedMS => (speed, (0, key(origin), key(pga))),
            Axis::OriginChainageM => (origin, (key(speed), 0, key(pga))),
            Axis::PgaMS2 => (pga, (key(speed), key(origin), 0)),
        };
        let group = (
            r.field,
            r.scenario.vehicle.name.clone(),
            r.scenario.travel as u8,
            key(r.scenario.lane_offset_m),
            k.0,
            k.1,
            k.2,
        );
        groups.entry(group).or_default().push(CurvePoint {
            x,
            measures: m.clone(),
        });
    }
    groups
        .into_values()
        .filter_map(|mut points| {
            points.sort_by(|a, b| a.x.total_cmp(&b.x));
            points.dedup_by(|a, b| a.x == b.x);
            if points.len() < 2 {
                return None;
            }
            let r = &runs[points[0].measures.run];
            Some(Curve {
                axis,
                vehicle: r.scenario.vehicle.name.clone(),
                field: r.field,
                travel: r.scenario.travel,
                lane_offset_m: r.scenario.lane_offset_m,
                speed_m_s: (axis != Axis::SpeedMS).then_some(r.scenario.speed_m_s),
                origin_chainage_m: (axis != Axis::OriginChainageM).then_some(r.origin_chainage_m),
                pga_m_s2: (axis != Axis::PgaMS2).then_some(r.pga_m_s2),
                points,
            })
        })
        .collect()
}

/// Fragility against PGA of leaving the lane, per vehicle and field, over every finished
/// run at two or more PGA levels (all origins, speeds, lanes pooled).
pub fn fragility_curves(runs: &[StudyRun], done: &[(usize, RunMeasures)]) -> Vec<FragilityCurve> {
    let mut groups: BTreeMap<(String, usize), Vec<(f64, bool)>> = BTreeMap::new();
    for (i, m) in done {
        let r = &runs[*i];
        groups
            .entry((r.scenario.vehicle.name.clone(), r.field))
            .or_default()
            .push((r.pga_m_s2, m.exceeds_lane));
    }
    groups
        .into_iter()
        .filter(|(_, outcomes)| {
            let first = outcomes[0].0;
            outcomes.iter().any(|o| o.0 != first)
        })
        .map(|((vehicle, field), outcomes)| {
            let mut levels: BTreeMap<u64, (f64, usize, usize)> = BTreeMap::new();
            for &(a, y) in &outcomes {
                let e = levels.entry(key(a)).or_insert((a, 0, 0));
                e.1 += usize::from(y);
                e.2 += 1;
            }
            let mut observed: Vec<ObservedLevel> = levels
                .into_values()
                .map(|(a, y, n)| ObservedLevel {
                    pga_m_s2: a,
                    fraction: y as f64 / n as f64,
                    runs: n,
                })
                .collect();
            observed.sort_by(|a, b| a.pga_m_s2.total_cmp(&b.pga_m_s2));
            FragilityCurve {
                vehicle,
                field,
                limit_state: "lateral displacement beyond the lane limit".to_owned(),
                runs: outcomes.len(),
                exceeded: outcomes.iter().filter(|o| o.1).count(),
                fit: match fit_lognormal(&outcomes) {
                    Ok(f) => FragilityFit::Fitted {
                        median_pga_m_s2: f.median,
                        dispersion: f.dispersion,
                        log_likelihood: f.log_likelihood,
                    },
                    Err(e) => FragilityFit::NoFit {
                        reason: e.to_string(),
                    },
                },
                observed,
            }
        })
        .collect()
}

/// The finished runs by risk: smallest margin to the lane limit first.
pub fn ranking(done: &[(usize, RunMeasures)]) -> Vec<RunMeasures> {
    let mut ranked: Vec<RunMeasures> = done.iter().map(|(_, m)| m.clone()).collect();
    ranked.sort_by(|a, b| a.margin_m.total_cmp(&b.margin_m).then(a.run.cmp(&b.run)));
    ranked
}

/// One run of a ranking: its coordinates and measures.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct RankedRun {
    /// The label of an explicit run (a traffic snapshot's vehicle).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The vehicle's name.
    pub vehicle: String,
    /// The field, by index.
    pub field: usize,
    /// Where its centre of gravity started [m].
    pub origin_chainage_m: f64,
    /// Intended speed [m/s].
    pub speed_m_s: f64,
    /// Lateral position of its lane, +Y [m].
    pub lane_offset_m: f64,
    /// Direction of travel.
    pub travel: Travel,
    /// Its measures (`run` is its index in the study).
    #[serde(flatten)]
    pub measures: RunMeasures,
}

/// A study's runs by risk, as the service and the command line give them.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Ranking {
    /// The runs on the bridge during their summary window (every run, in a field
    /// without a bridge), smallest margin to the lane limit first.
    pub ranking: Vec<RankedRun>,
    /// Indices of the ranked runs that exceed the lane limit.
    pub exceeding: Vec<usize>,
    /// The runs that were not on the bridge during their summary window (they had left
    /// it or not reached it): ranked the same way, apart, never as the bridge's risk.
    pub off_deck: Vec<RankedRun>,
}

/// The finished runs `done` of `runs` by risk ([`ranking`]) with their coordinates, those
/// off the bridge in their window apart; `road[f]` says field `f` has no bridge (all its
/// runs count).
pub fn rank(runs: &[StudyRun], done: &[(usize, RunMeasures)], road: &[bool]) -> Ranking {
    let mut out = Ranking {
        ranking: Vec::new(),
        exceeding: Vec::new(),
        off_deck: Vec::new(),
    };
    for m in ranking(done) {
        let Some(r) = runs.get(m.run) else { continue };
        let on_bridge = m.on_deck_in_window || road.get(r.field).copied().unwrap_or(false);
        if on_bridge && m.exceeds_lane {
            out.exceeding.push(m.run);
        }
        let ranked = RankedRun {
            label: r.label.clone(),
            vehicle: r.scenario.vehicle.name.clone(),
            field: r.field,
            origin_chainage_m: r.origin_chainage_m,
            speed_m_s: r.scenario.speed_m_s,
            lane_offset_m: r.scenario.lane_offset_m,
            travel: r.scenario.travel,
            measures: m,
        };
        if on_bridge {
            out.ranking.push(ranked);
        } else {
            out.off_deck.push(ranked);
        }
    }
    out
}
