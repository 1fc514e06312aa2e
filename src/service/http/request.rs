//! What a client submits, and its translation into solver scenarios.

use serde::{Deserialize, Serialize};

use crate::sim::{
    Channel, ExcitationField, HistoryRequest, Origin, Preset, Scenario, SimError, SolverOptions,
    SummaryWindow, Travel, VehicleParams,
};

/// Most vehicle runs one job may hold.
pub const MAX_RUNS_PER_JOB: usize = 1000;

/// A field known by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum NamedField {
    /// The bundled example: a synthetic earthquake on a 1330 m, 91-node deck.
    Example,
    /// The embedded default: a 1330 m, 91-node viaduct built by the service's own
    /// finite-element model, shaken by a synthetic record (stored on first start).
    Viaduct,
}

/// The excitation a job runs in: `"example"` or `"viaduct"`, or `{"ground_motion": ID}` for a road, or
/// `{"ground_motion": ID, "bridge_response": ID}` for a bridge.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum FieldRef {
    /// A field known by name.
    Named(NamedField),
    /// Uploaded inputs.
    Stored {
        /// The free-field ground motion (the whole road, or off the deck).
        ground_motion: String,
        /// The deck's response to that ground motion; none for a road.
        #[serde(default)]
        bridge_response: Option<String>,
    },
}

impl FieldRef {
    /// The stored inputs it uses: a ground motion and maybe a bridge response.
    pub fn inputs(&self) -> Option<(&str, Option<&str>)> {
        match self {
            FieldRef::Named(_) => None,
            FieldRef::Stored {
                ground_motion,
                bridge_response,
            } => Some((ground_motion, bridge_response.as_deref())),
        }
    }
}

/// A vehicle: a preset's name (`car`, `bus`, `truck`), the id or name of one of your
/// vehicles (`POST /v1/vehicles`), or every parameter (as `GET /v1/vehicles` shows them).
pub use crate::study::VehicleSpec;

/// One vehicle run of a job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleRun {
    /// Your name for this run (a plate, a detector's vehicle id), echoed in the result.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(max_length = 200)]
    pub label: Option<String>,
    /// The vehicle: `"car"`, `"bus"`, `"truck"`, one of your vehicles' id or name, or an
    /// object with every parameter (as `GET /v1/vehicles` shows them).
    pub vehicle: VehicleSpec,
    /// Origin chainage of the centre of gravity [m] (or `origin_node`).
    #[serde(default)]
    pub origin_chainage_m: Option<f64>,
    /// Origin as a deck node number, 1 = lowest chainage (or `origin_chainage_m`).
    #[serde(default)]
    pub origin_node: Option<usize>,
    /// Intended speed [m/s], 0 to 40.
    pub speed_m_s: f64,
    /// Direction of travel: `increasing_chainage` (default) or `decreasing_chainage`.
    #[serde(default)]
    pub travel: Travel,
    /// Lateral position of the lane on the deck, +Y [m] (default 0).
    #[serde(default)]
    pub lane_offset_m: f64,
    /// Record time at which the vehicle is at its origin [s] (default 0).
    #[serde(default)]
    pub start_time_s: f64,
    /// Length of the run [s] (default: to the end of the excitation, which on a bridge is the end of the deck response; a run may not go beyond it).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Summary window (default: horizontal ground PGA to PGA + 5 s):
    /// `{"kind": "after_ground_pga", "duration_s": 5}` (`"component"`: the components the
    /// PGA is taken over, `horizontal` by default, or `any`, `x`, `y`, `z`) or
    /// `{"kind": "explicit", "start_s": 2, "end_s": 12}`.
    #[serde(default)]
    pub window: Option<SummaryWindow>,
    /// A driver who brakes to a stop (beyond the paper; default none: the speed is held):
    /// `{"reaction_time_s": 1.0, "deceleration_m_s2": 4.0}`.
    #[serde(default)]
    pub driver: Option<crate::sim::DriverBraking>,
}

/// Which time histories a job keeps (for every run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct HistorySpec {
    /// Keep every n-th step (default 10), 1 to 10 000.
    #[serde(default = "default_decimation")]
    pub decimation: usize,
    /// Channel names (as `quakedrive demo --history-csv` writes them); default: all.
    #[serde(default)]
    pub channels: Option<Vec<String>>,
}

fn default_decimation() -> usize {
    10
}

impl HistorySpec {
    /// The solver's request; the error names the bad channel.
    pub fn request(&self) -> Result<HistoryRequest, String> {
        crate::bounds::DECIMATION
            .check_count("history.decimation", self.decimation)
            .map_err(|e| e.to_string())?;
        let channels = match &self.channels {
            None => Channel::ALL.to_vec(),
            Some(names) => names
                .iter()
                .map(|n| {
                    Channel::from_name(n).ok_or_else(|| {
                        let all: Vec<&str> = Channel::ALL.iter().map(|c| c.name()).collect();
                        format!(
                            "history.channels: no channel `{n}`; the channels are {}",
                            all.join(", ")
                        )
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        Ok(HistoryRequest {
            decimation: self.decimation,
            channels,
        })
    }
}

/// A simulation job: vehicles in one excitation field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"field": "example", "vehicles": [
    {"vehicle": "car", "speed_m_s": 20.0},
    {"vehicle": "bus", "origin_node": 23, "speed_m_s": 14.0, "travel": "decreasing_chainage"}]}))]
#[serde(deny_unknown_fields)]
pub struct SimulationRequest {
    /// The excitation.
    pub field: FieldRef,
    /// The runs, 1 to [`MAX_RUNS_PER_JOB`].
    pub vehicles: Vec<VehicleRun>,
    /// Solver settings (default: time step 0.0025 s; see docs/model.md).
    #[serde(default)]
    pub solver: Option<SolverOptions>,
    /// Time histories to keep for every run (default: none, summaries only).
    #[serde(default)]
    pub history: Option<HistorySpec>,
    /// Lane width for the lane limit (lane width - vehicle width) / 2 of each run's
    /// measures [m], 2 to 10 (default 3.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_width_m: Option<f64>,
    /// Which measures every run gives (default `whole_run`; `window` ends each run when
    /// its summary window is over, which is all the headline and the margins need).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measures: Option<crate::sim::Measures>,
}

impl SimulationRequest {
    /// The scenarios of the request, each validated against `field`; the error names
    /// the run (`vehicles[2].speed_m_s = 50 is invalid: ...`).
    pub fn scenarios(&self, field: &ExcitationField) -> Result<Vec<Scenario>, String> {
        if self.vehicles.is_empty() || self.vehicles.len() > MAX_RUNS_PER_JOB {
            return Err(format!(
                "vehicles: {} runs; a job holds 1 to {MAX_RUNS_PER_JOB}",
                self.vehicles.len()
            ));
        }
        let options = self.solver.unwrap_or_default();
        options.validate().map_err(|e| e.to_string())?;
        if let Some(w) = self.lane_width_m {
            crate::bounds::LANE_WIDTH_M
                .check("lane_width_m", w)
                .map_err(|e| e.to_string())?;
        }
        let history = self
            .history
            .as_ref()
            .map(HistorySpec::request)
            .transpose()?;
        self.vehicles
            .iter()
            .enumerate()
            .map(|(i, run)| {
                let at = |e: String| format!("vehicles[{i}]: {e}");
                if let Some(label) = &run.label {
                    super::state::check_text("label", label, 200).map_err(|e| at(e.to_string()))?;
                }
                let vehicle = match &run.vehicle {
                    VehicleSpec::Preset(name) => Preset::from_name(name)
                        .map(VehicleParams::preset)
                        .ok_or_else(|| at(format!("vehicle `{name}` is not car, bus or truck")))?,
                    VehicleSpec::Custom(params) => (**params).clone(),
                };
                let origin = match (run.origin_chainage_m, run.origin_node) {
                    (Some(x), None) => Origin::ChainageM(x),
                    (None, Some(n)) => Origin::DeckNode(n),
                    (None, None) => Origin::ChainageM(0.0),
                    (Some(_), Some(_)) => {
                        return Err(at("give origin_chainage_m or origin_node, not both".into()))
                    }
                };
                let mut scenario = Scenario::new(vehicle, origin, run.speed_m_s);
                scenario.travel = run.travel;
                scenario.lane_offset_m = run.lane_offset_m;
                scenario.start_time_s = run.start_time_s;
                scenario.duration_s = run.duration_s;
                if let Some(w) = run.window {
                    scenario.window = w;
                }
                scenario.driver = run.driver;
                scenario.measures = self.measures.unwrap_or_default();
                scenario
                    .validate(field)
                    .map_err(|e: SimError| at(e.to_string()))?;
                let (_, steps) = scenario
                    .steps(&options, field)
                    .map_err(|e| at(e.to_string()))?;
                if let Some(h) = &history {
                    check_history_size(steps, h).map_err(at)?;
                }
                Ok(scenario)
            })
            .collect()
    }
}

/// A run's time history fits in memory: at most [`crate::bounds::MAX_HISTORY_SAMPLES`]
/// samples per channel.
pub(crate) fn check_history_size(steps: usize, history: &HistoryRequest) -> Result<(), String> {
    let samples = steps / history.decimation.max(1);
    let most = crate::bounds::MAX_HISTORY_SAMPLES;
    if samples > most {
        return Err(format!(
            "history.decimation = {}: the run takes {steps} steps, so its history would keep {samples} samples per channel; at most {most}: give a larger decimation or a shorter run",
            history.decimation
        ));
    }
    Ok(())
}
