//! What one run simulates: a vehicle, where and how it travels, and what to report.

use serde::{Deserialize, Serialize};

use super::error::SimError;
use super::excitation::{ExcitationField, GroundMotion};
use super::vehicle::VehicleParams;

/// Highest speed a scenario accepts [m/s] (144 km/h).
pub const MAX_SPEED_M_S: f64 = crate::bounds::SPEED_M_S.max;

/// Where the vehicle's centre of gravity is when it starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// A chainage along the deck axis [m] (may lie off the deck, on the approach road).
    ChainageM(f64),
    /// A deck node, numbered from 1 at the lowest chainage (the paper's node numbers).
    DeckNode(usize),
}

/// Direction of travel along the deck.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Travel {
    /// Towards increasing chainage (the paper's case: from the bridge entry).
    #[default]
    IncreasingChainage,
    /// Towards decreasing chainage.
    DecreasingChainage,
}

impl Travel {
    /// +1 or -1: the sign that maps the lane frame onto the deck axes.
    pub fn sign(self) -> f64 {
        match self {
            Travel::IncreasingChainage => 1.0,
            Travel::DecreasingChainage => -1.0,
        }
    }
}

/// The time window of the risk summary's headline measure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum SummaryWindow {
    /// From the time of the ground motion's peak acceleration to `duration_s` later
    /// (the paper's window: PGA to PGA + 5 s).
    AfterGroundPga {
        /// Length of the window [s].
        duration_s: f64,
        /// The components the peak is taken over (default: the horizontal ones, as PGA
        /// scaling and the operators' PGA are).
        #[serde(default)]
        component: PgaComponent,
    },
    /// A window in record time [s].
    Explicit {
        /// Start, record time [s].
        start_s: f64,
        /// End, record time [s].
        end_s: f64,
    },
}

impl SummaryWindow {
    /// Record time at which the window starts under `ground` [s].
    pub fn start_s(&self, ground: &GroundMotion) -> f64 {
        match *self {
            SummaryWindow::AfterGroundPga { component, .. } => ground.peak_of(component).0,
            SummaryWindow::Explicit { start_s, .. } => start_s,
        }
    }

    /// Record time at which the window ends under `ground` [s].
    pub fn end_s(&self, ground: &GroundMotion) -> f64 {
        match *self {
            SummaryWindow::AfterGroundPga {
                duration_s,
                component,
            } => ground.peak_of(component).0 + duration_s,
            SummaryWindow::Explicit { end_s, .. } => end_s,
        }
    }

    /// How long a deck response under `ground` should last by default [s]: the record,
    /// and after it the bridge's free vibration up to the default window's end (a record
    /// that ends within 5 s of its peak), so that a default run has its whole window.
    pub fn default_deck_duration_s(ground: &GroundMotion) -> f64 {
        ground
            .duration_s()
            .max(SummaryWindow::default().end_s(ground))
    }
}

impl Default for SummaryWindow {
    fn default() -> Self {
        SummaryWindow::AfterGroundPga {
            duration_s: 5.0,
            component: PgaComponent::default(),
        }
    }
}

/// The components of a ground motion whose largest |a| is its PGA (the window anchor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum PgaComponent {
    /// X and Y: a record whose vertical peak is the larger still anchors on the shaking
    /// that moves vehicles sideways.
    #[default]
    Horizontal,
    /// X, Y and Z.
    Any,
    /// X alone (along the deck).
    X,
    /// Y alone (across the deck).
    Y,
    /// Z alone (vertical).
    Z,
}

impl PgaComponent {
    /// The axes (X, Y, Z) the peak is taken over.
    pub fn axes(self) -> [bool; 3] {
        match self {
            PgaComponent::Horizontal => [true, true, false],
            PgaComponent::Any => [true; 3],
            PgaComponent::X => [true, false, false],
            PgaComponent::Y => [false, true, false],
            PgaComponent::Z => [false, false, true],
        }
    }
}

/// Which measures a run must give, and so how long it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Measures {
    /// Every measure over the whole run (to `duration_s` or the end of the excitation).
    #[default]
    WholeRun,
    /// The measures of the summary window (the headline, the margins, the ranking): the
    /// run ends at the window's end, and its whole-run peaks cover the run up to there.
    Window,
    /// The window's measures of a vehicle on the bridge: as `window`, and a moving
    /// vehicle (intended speed > 0, no braking driver) that leaves the deck before its
    /// window opens ends there (`end: left_deck`). Such a run is `on_deck_in_window:
    /// false`, as it would be run to the window's end (its wheels hold its speed: it does
    /// not come back), and its window measures are those of no step (0): an event's
    /// assessment, which ranks only the vehicles on the deck, runs so.
    WindowOnDeck,
}

/// One vehicle run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Where its centre of gravity starts.
    pub origin: Origin,
    /// Constant intended speed, 0 (at rest) to 40 m/s.
    pub speed_m_s: f64,
    /// Direction of travel.
    pub travel: Travel,
    /// Lateral offset of the lane centre from the deck axis, +Y (left of increasing
    /// chainage) [m].
    pub lane_offset_m: f64,
    /// Record time at which the vehicle is at its origin [s] (0: when shaking starts).
    pub start_time_s: f64,
    /// Length of the run [s]; `None` runs to the end of the excitation (`ExcitationField::duration_s`: the deck response's end on a bridge); on a bridge it may not go beyond it.
    pub duration_s: Option<f64>,
    /// Window of the headline measure.
    pub window: SummaryWindow,
    /// Factor on every acceleration of the excitation (ground and deck), default 1: how a
    /// record is scaled to a target PGA. Scaling the deck response with the ground motion
    /// assumes a linear bridge.
    #[serde(default = "unit_scale")]
    pub excitation_scale: f64,
    /// The driver (beyond the paper, default none: the speed is held, as in the paper).
    #[serde(default)]
    pub driver: Option<DriverBraking>,
    /// Which measures the run must give (default: the whole run's).
    #[serde(default)]
    pub measures: Measures,
}

/// A driver who, `reaction_time_s` after the run starts (the shaking is felt), brakes at a
/// constant `deceleration_m_s2` to a stop; from then on the vehicle is at rest and rolling
/// resistance (Eq. 9) applies as in the paper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DriverBraking {
    /// From the start of the run to the start of braking [s], >= 0 (about 1-1.5 s).
    pub reaction_time_s: f64,
    /// Deceleration the driver asks of the tyres [m/s^2], in (0, 10] (3-4: firm,
    /// 7-8: emergency braking on dry asphalt).
    pub deceleration_m_s2: f64,
}

fn unit_scale() -> f64 {
    1.0
}

impl Scenario {
    /// A scenario with the paper's defaults: from the start of the record, in the lane on
    /// the deck axis, towards increasing chainage, window PGA .. PGA + 5 s.
    pub fn new(vehicle: VehicleParams, origin: Origin, speed_m_s: f64) -> Scenario {
        Scenario {
            vehicle,
            origin,
            speed_m_s,
            travel: Travel::IncreasingChainage,
            lane_offset_m: 0.0,
            start_time_s: 0.0,
            duration_s: None,
            window: SummaryWindow::default(),
            excitation_scale: 1.0,
            driver: None,
            measures: Measures::WholeRun,
        }
    }

    /// Record time at which the summary window ends under `ground` [s].
    pub fn window_end_s(&self, ground: &GroundMotion) -> f64 {
        self.window.end_s(ground)
    }

    /// A run on a bridge must not outlast its deck data: there a vehicle on the deck
    /// would feel exactly nothing. Its end (`start_time_s + duration_s`) and its
    /// window's end must be within `deck_end_s` (to rounding: 1e-9 of its length).
    fn check_within_deck_data(&self, deck_end_s: f64, window_end_s: f64) -> Result<(), SimError> {
        let slack = 1e-9 * deck_end_s.abs().max(1.0);
        if let Some(d) = self.duration_s {
            let end = self.start_time_s + d;
            if end > deck_end_s + slack {
                return Err(SimError::invalid(
                    "scenario.duration_s",
                    d,
                    format!(
                        "a run that ends by the end of the deck response at {deck_end_s} s: from start_time_s = {} s it would end at {end} s, where a vehicle on the deck would feel no motion; shorten it, or compute the deck response for longer",
                        self.start_time_s
                    ),
                ));
            }
        }
        if window_end_s > deck_end_s + slack {
            let which = match self.window {
                SummaryWindow::AfterGroundPga { duration_s, .. } => {
                    format!("the window of {duration_s} s after the ground's PGA")
                }
                SummaryWindow::Explicit { .. } => "the window".to_owned(),
            };
            let field = match self.window {
                SummaryWindow::AfterGroundPga { .. } => "scenario.window.duration_s",
                SummaryWindow::Explicit { .. } => "scenario.window.end_s",
            };
            return Err(SimError::invalid(
                field,
                window_end_s,
                format!(
                    "a summary window that ends by the end of the deck response at {deck_end_s} s ({which} ends at {window_end_s} s); give a window that ends by then, or compute the deck response for longer"
                ),
            ));
        }
        Ok(())
    }

    /// Sub-steps per `solver.dt_s`: a braking driver ends at rest, and a vehicle at rest
    /// is held by stick-slip friction. Below the slip regularisation speed a vehicle is
    /// at rest to the tyre model, so it is to the step too (a speed of 1e-300 m/s is 0).
    pub fn substeps(&self, options: &SolverOptions) -> usize {
        if self.speed_m_s < options.low_speed_m_s || self.driver.is_some() {
            options.rest_substeps
        } else {
            1
        }
    }

    /// The step of this run (`solver.dt_s`, divided into sub-steps for a vehicle that is
    /// or ends at rest) and how many it takes, at most [`crate::bounds::MAX_STEPS_PER_RUN`].
    pub fn steps(
        &self,
        options: &SolverOptions,
        field: &ExcitationField,
    ) -> Result<(f64, usize), SimError> {
        let substeps = self.substeps(options);
        let dt = options.dt_s / substeps as f64;
        let end_of_field = field.duration_s();
        let duration = match self.duration_s {
            Some(d) => d,
            None => {
                let d = end_of_field - self.start_time_s;
                if d <= 0.0 {
                    return Err(SimError::invalid(
                        "scenario.start_time_s",
                        self.start_time_s,
                        format!("a time before the end of the excitation ({end_of_field} s), or give scenario.duration_s"),
                    ));
                }
                d
            }
        };
        let n_steps = (duration / dt).ceil();
        let most = crate::bounds::MAX_STEPS_PER_RUN;
        if n_steps.is_nan() || n_steps > most as f64 {
            return Err(SimError::invalid(
                "scenario.duration_s",
                duration,
                format!(
                    "at most {most} time steps of {} s (solver.dt_s / {substeps} sub-steps): a shorter run or a larger solver.dt_s",
                    crate::bounds::Number(dt)
                ),
            ));
        }
        Ok((dt, n_steps as usize))
    }

    /// Checks the scenario against the field it will run in and resolves the origin to
    /// a chainage [m].
    pub fn validate(&self, field: &ExcitationField) -> Result<f64, SimError> {
        use crate::bounds as b;
        self.vehicle.validate()?;
        b::SPEED_M_S.check("scenario.speed_m_s", self.speed_m_s)?;
        b::LANE_OFFSET_M.check("scenario.lane_offset_m", self.lane_offset_m)?;
        b::RECORD_TIME_S.check("scenario.start_time_s", self.start_time_s)?;
        if let Some(d) = self.driver {
            b::REACTION_TIME_S.check("scenario.driver.reaction_time_s", d.reaction_time_s)?;
            b::DECELERATION_M_S2.check("scenario.driver.deceleration_m_s2", d.deceleration_m_s2)?;
        }
        b::EXCITATION_SCALE.check("scenario.excitation_scale", self.excitation_scale)?;
        if let Some(d) = self.duration_s {
            b::RUN_DURATION_S.check("scenario.duration_s", d)?;
        }
        match self.window {
            SummaryWindow::AfterGroundPga { duration_s, .. } => {
                b::WINDOW_DURATION_S.check("scenario.window.duration_s", duration_s)?;
            }
            SummaryWindow::Explicit { start_s, end_s } => {
                b::RECORD_TIME_S.check("scenario.window.start_s", start_s)?;
                b::RECORD_TIME_S.check("scenario.window.end_s", end_s)?;
                if end_s < start_s {
                    return Err(SimError::invalid(
                        "scenario.window.end_s",
                        end_s,
                        format!("a time >= window.start_s = {start_s} s"),
                    ));
                }
            }
        }
        // A run that starts after the record has ended feels nothing: its "no risk"
        // would be an answer to a question nobody asked.
        let record_end_s = field
            .deck()
            .map_or(0.0, |d| d.duration_s())
            .max(field.ground().duration_s());
        if self.start_time_s >= record_end_s {
            return Err(SimError::invalid(
                "scenario.start_time_s",
                self.start_time_s,
                format!("a time before the record ends at {record_end_s} s"),
            ));
        }
        if let Some(d) = self.duration_s {
            // A window wholly outside the run would report the quiet of a run that never
            // met the shaking it asks about as "no risk".
            let (run_start, run_end) = (self.start_time_s, self.start_time_s + d);
            let (w0, w1) = (
                self.window.start_s(field.ground()),
                self.window_end_s(field.ground()),
            );
            if w0 >= run_end || w1 < run_start {
                return Err(SimError::invalid(
                    "scenario.window",
                    w0,
                    format!(
                        "a summary window that overlaps the run ({run_start} to {run_end} s): it is {w0} to {w1} s; lengthen duration_s or give a window within the run"
                    ),
                ));
            }
        }
        if let Some(deck) = field.deck() {
            self.check_within_deck_data(deck.duration_s(), self.window_end_s(field.ground()))?;
        }
        match self.origin {
            Origin::ChainageM(x) => Ok(b::CHAINAGE_M.check("scenario.origin.chainage_m", x)?),
            Origin::DeckNode(node) => {
                let chainages = field.deck().map(|d| d.chainage_m()).unwrap_or(&[]);
                if node == 0 || node > chainages.len() {
                    return Err(SimError::NoSuchDeckNode {
                        node,
                        count: chainages.len(),
                    });
                }
                Ok(chainages[node - 1])
            }
        }
    }
}

/// Numerical settings of the integrator, with the defaults the convergence study in
/// `docs/model.md` justifies.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default)]
pub struct SolverOptions {
    /// Fixed time step [s], in (0, 0.02].
    pub dt_s: f64,
    /// Speed scale [m/s] below which tyre slip is regularised: slip is divided by
    /// sqrt(V^2 + v_low^2) instead of |V|, so a vehicle at rest has finite slip and the
    /// tyre forces become a stiff but smooth friction law. In (0, 1].
    pub low_speed_m_s: f64,
    /// A vehicle at rest is held by stick-slip friction, whose many short sticking and
    /// sliding phases a first-order step must resolve: runs with intended speed 0 take
    /// this many steps per `dt_s`. In [1, 64].
    pub rest_substeps: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            dt_s: 0.0025,
            low_speed_m_s: 0.05,
            rest_substeps: 4,
        }
    }
}

impl SolverOptions {
    /// Checks the ranges of [`crate::bounds`].
    pub fn validate(&self) -> Result<(), SimError> {
        use crate::bounds as b;
        b::SOLVER_DT_S.check("solver.dt_s", self.dt_s)?;
        b::LOW_SPEED_M_S.check("solver.low_speed_m_s", self.low_speed_m_s)?;
        b::REST_SUBSTEPS.check_count("solver.rest_substeps", self.rest_substeps)?;
        Ok(())
    }
}
