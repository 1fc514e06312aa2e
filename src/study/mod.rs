//! Studies: many runs of the solver as one piece of work — the paper's speed and origin
//! sweeps, PGA scaling and fragility curves, traffic snapshots — and what they add up to.
//! Pure library like `sim`: no I/O, no async; the runs go in parallel on the caller's
//! rayon pool.

pub mod aggregate;
pub mod fragility;
pub mod run;
pub mod spec;

pub use aggregate::{
    curves, fragility_curves, rank, ranking, Axis, Curve, CurvePoint, FragilityCurve, FragilityFit,
    ObservedLevel, RankedRun, Ranking, RunMeasures,
};
pub use fragility::{fit_lognormal, Fragility, FragilityError};
pub use run::run_all;
pub use spec::{
    horizontal_pga_m_s2, ExplicitRun, Origins, PaperStudy, PgaLevels, StudyRun, StudySpec, Sweep,
    Values, VehicleSpec,
};
