//! The solver core: a pure library (no I/O, no async, no globals) implementing the
//! vehicle seismic response model of Parajuli, Kiyono and Yatsumoto.
//!
//! * [`excitation`]: deck and ground accelerations, Lagrange three-point interpolation.
//! * [`vehicle`]: the paper's vehicles (Tables 1-2) and custom ones.
//! * [`tyre`]: the Magic Formula (Eqs. 6-8).
//! * [`linear`]: the quarter car (Eqs. 4-5) and the ground-body transfer (section 4).
//! * [`model`]: roll, pitch, yaw, sliding and the CPLM update (Eqs. 1-3, 9-19).
//! * [`scenario`], [`output`]: what a run is asked and what it answers.

pub mod batch;
pub mod error;
pub mod excitation;
pub mod linear;
pub mod model;
pub mod output;
pub mod scenario;
pub mod tyre;
pub mod vehicle;

pub use batch::{solve_all, SimdLevel};
pub use error::SimError;
pub use excitation::{DeckResponse, ExcitationField, FieldTime, GroundMotion};
pub use model::{simulate, Simulation};
pub use output::{
    Channel, HistoryRequest, LiftOff, Peak, RiskSummary, RunEnd, RunOutput, TimeHistory, Wheel,
};
pub use scenario::{
    DriverBraking, Measures, Origin, PgaComponent, Scenario, SolverOptions, SummaryWindow, Travel,
};
pub use vehicle::{Preset, VehicleParams};
