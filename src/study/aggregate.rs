//! What a study's runs add up to: curves of the summary measures against speed, origin
//! chainage and PGA (the paper's Fig. 6 is the first two), the margin to the lane limit
//! along the bridge (the risk map), fragility curves against PGA, and the ranking of a
//! traffic snapshot.

use std::collections::BTreeMap;

use serde::Serialize;

use super::fragility::{fit_lognormal, Fragility};
use super::spec::StudyRun;
use crate::sim::{RiskSummary, Travel};

/// The quantity a curve runs along.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, utoipa::ToSchema)]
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
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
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
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct CurvePoint {
    /// Where along the axis.
    pub x: f64,
    /// The run's measures.
    #[serde(flatten)]
    pub measures: RunMeasures,
}

/// Runs that differ only along one axis.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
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
