//! The admissible range of every number a client gives, stated once.
//!
//! Validation checks a value against its [`Range`] here, and the OpenAPI document
//! states the same range as the schema's `minimum`/`maximum` ([`SCHEMA_RANGES`],
//! [`QUERY_RANGES`], applied by `service::http::openapi`), so a generated client and
//! the server cannot disagree. The ranges are physical: wide enough for every road
//! vehicle, bridge and record in service (the paper's vehicles sit well inside), narrow
//! enough that no accepted value can make a run fail later (an overflow, a step count
//! that does not fit in memory) or change the answer silently (a subnormal mass, a start
//! long after the record).
//!
//! Limits that tie two fields together (a window that ends before the deck response
//! does, steps per run, values per response) stay with the code that knows both.

use std::fmt;

use thiserror::Error;

/// An interval of admissible values, with the unit it is in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Whether `min` itself is excluded.
    pub min_exclusive: bool,
    /// Whether `max` itself is excluded.
    pub max_exclusive: bool,
    /// The unit, as the field's name spells it (`m/s`, `kg`; empty for a ratio).
    pub unit: &'static str,
}

impl Range {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Range {
        Range {
            min,
            max,
            min_exclusive: false,
            max_exclusive: false,
            unit,
        }
    }

    /// The same range without its upper end: `[min, max)`.
    pub const fn below_max(self) -> Range {
        Range {
            max_exclusive: true,
            ..self
        }
    }

    /// The same range without its lower end: `(min, max]`.
    pub const fn above_min(self) -> Range {
        Range {
            min_exclusive: true,
            ..self
        }
    }

    /// Whether `value` is a finite number in the range.
    pub fn contains(&self, value: f64) -> bool {
        let above = if self.min_exclusive {
            value > self.min
        } else {
            value >= self.min
        };
        let below = if self.max_exclusive {
            value < self.max
        } else {
            value <= self.max
        };
        value.is_finite() && above && below
    }

    /// `value` when in range, else the error naming `field`.
    pub fn check(&self, field: &str, value: f64) -> Result<f64, OutOfRange> {
        if self.contains(value) {
            Ok(value)
        } else {
            Err(OutOfRange {
                field: field.to_owned(),
                value,
                range: *self,
            })
        }
    }

    /// What to say of `value` when it is out of range (`5e-324: give a value in [1, 2]
    /// kg`), or `None` when it is in.
    pub fn explain(&self, value: f64) -> Option<String> {
        (!self.contains(value)).then(|| format!("{}: give a value in {self}", Number(value)))
    }

    /// [`Range::check`] for a count or index.
    pub fn check_count(&self, field: &str, value: usize) -> Result<usize, OutOfRange> {
        self.check(field, value as f64).map(|_| value)
    }
}

impl fmt::Display for Range {
    /// `[0, 40] m/s`, `(0, 0.02] s`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_exclusive { '(' } else { '[' };
        let close = if self.max_exclusive { ')' } else { ']' };
        write!(f, "{open}{}, {}{close}", Number(self.min), Number(self.max))?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// A number as a person reads it: `1e308` and `5e-324`, not 309 digits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Number(pub f64);

impl fmt::Display for Number {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() || (1e-3..1e7).contains(&v.abs()) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

/// A value outside its [`Range`].
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field} = {} is out of range: give a value in {range}", Number(*value))]
pub struct OutOfRange {
    /// Dotted path of the field (`vehicle.body_mass_kg`, `vehicles[2].speed_m_s`).
    pub field: String,
    /// The value given.
    pub value: f64,
    /// What is admissible.
    pub range: Range,
}

// --- Runs ---------------------------------------------------------------------------

/// Intended speed (144 km/h at most).
pub const SPEED_M_S: Range = Range::closed(0.0, 40.0, "m/s");
/// Lateral lane position on the deck, +Y: within the widest decks.
pub const LANE_OFFSET_M: Range = Range::closed(-50.0, 50.0, "m");
/// A chainage along a route (an origin, a vehicle in traffic, a support, a deck node).
pub const CHAINAGE_M: Range = Range::closed(-1.0e6, 1.0e6, "m");
/// A time in a record (a run's start, a window's ends).
pub const RECORD_TIME_S: Range = Range::closed(0.0, 3600.0, "s");
/// The length of a run, and of a deck response.
pub const RUN_DURATION_S: Range = Range::closed(0.0, 3600.0, "s").above_min();
/// The length of the summary window after the ground's PGA.
pub const WINDOW_DURATION_S: Range = Range::closed(0.0, 3600.0, "s");
/// Lane width for the lane limit (lane width - vehicle width) / 2.
pub const LANE_WIDTH_M: Range = Range::closed(2.0, 10.0, "m");
/// A braking driver's reaction time.
pub const REACTION_TIME_S: Range = Range::closed(0.0, 60.0, "s");
/// A braking driver's deceleration (1 g at most).
pub const DECELERATION_M_S2: Range = Range::closed(0.1, 10.0, "m/s^2");
/// The solver's fixed step: coarser than 0.02 s misses the tyre dynamics, finer than
/// 1e-4 s is 25 times the converged default and only costs time.
pub const SOLVER_DT_S: Range = Range::closed(1.0e-4, 0.02, "s");
/// The slip regularisation speed.
pub const LOW_SPEED_M_S: Range = Range::closed(1.0e-3, 1.0, "m/s");
/// Sub-steps per step for a vehicle at rest.
pub const REST_SUBSTEPS: Range = Range::closed(1.0, 64.0, "");
/// Most solver steps one run may take: 800 s at the finest step, 20 000 s at the
/// default one (5 000 s for a vehicle at rest, which takes sub-steps); a few seconds of
/// one core.
pub const MAX_STEPS_PER_RUN: usize = 8_000_000;
/// Most samples one run's time history may keep (steps / decimation), per channel.
pub const MAX_HISTORY_SAMPLES: usize = 200_000;
/// Keep every n-th step of a time history.
pub const DECIMATION: Range = Range::closed(1.0, 10_000.0, "");

// --- Vehicles -----------------------------------------------------------------------

/// m_1, per wheel: a car's 25 kg to a heavy axle's wheel end.
pub const TYRE_MASS_KG: Range = Range::closed(1.0, 2000.0, "kg");
/// m_2: a light car's body to an abnormal load.
pub const BODY_MASS_KG: Range = Range::closed(100.0, 200_000.0, "kg");
/// l_f, l_r.
pub const CG_TO_AXLE_M: Range = Range::closed(0.0, 20.0, "m");
/// h_0.
pub const CG_HEIGHT_M: Range = Range::closed(0.0, 5.0, "m");
/// d (track width) and the overall width.
pub const VEHICLE_WIDTH_M: Range = Range::closed(0.5, 5.0, "m");
/// K_phi (also more than m g h_0, checked with the mass).
pub const ROLL_STIFFNESS_N_M_PER_RAD: Range = Range::closed(1.0e3, 1.0e9, "N m/rad");
/// K_st.
pub const STEERING_STIFFNESS_N_M_PER_RAD: Range = Range::closed(100.0, 1.0e8, "N m/rad");
/// k_1.
pub const TYRE_STIFFNESS_N_PER_M: Range = Range::closed(1.0e4, 1.0e8, "N/m");
/// k_2 and the pitch wheel rate K.
pub const SPRING_STIFFNESS_N_PER_M: Range = Range::closed(1.0e3, 1.0e8, "N/m");
/// c_1, c_2.
pub const DAMPING_N_S_PER_M: Range = Range::closed(0.0, 1.0e6, "N s/m");
/// I_z.
pub const YAW_INERTIA_KG_M2: Range = Range::closed(10.0, 1.0e8, "kg m^2");
/// C_roll.
pub const ROLLING_RESISTANCE: Range = Range::closed(0.0, 0.5, "");
/// The maximum steering angle.
pub const MAX_STEERING_ANGLE_RAD: Range =
    Range::closed(0.01, std::f64::consts::FRAC_PI_2, "rad").below_max();
/// mu of Eq. (11): ice to a racing tyre.
pub const FRICTION_COEFFICIENT: Range = Range::closed(0.05, 2.0, "");
/// lambda_Fz0.
pub const NOMINAL_LOAD_SCALE: Range = Range::closed(0.05, 20.0, "");
/// FNOMIN of a Magic Formula set.
pub const TYRE_NOMINAL_LOAD_N: Range = Range::closed(100.0, 1.0e6, "N");
/// R0 of a Magic Formula set.
pub const TYRE_RADIUS_M: Range = Range::closed(0.1, 2.0, "m");
/// Any other Magic Formula coefficient: published sets stay within |x| < 1000 (qEz5 of
/// the 315/80 R22.5 truck set is -645).
pub const TYRE_COEFFICIENT: Range = Range::closed(-1000.0, 1000.0, "");
/// The horizontal and vertical shifts at zero camber (pHx1-2, pVx1-2, pHy1-2, pVy1-2,
/// qHz1-2): fractions of the slip or of the load, a few per cent in published sets; a
/// shift of more than the load itself pushes a vehicle at rest sideways.
pub const TYRE_SHIFT_COEFFICIENT: Range = Range::closed(-1.0, 1.0, "");
/// The exponent of Kx's load dependence, exp(pKx3 dfz): beyond it the slip stiffness
/// overflows under load transfer.
pub const TYRE_EXPONENT: Range = Range::closed(-10.0, 10.0, "");
/// The coefficients that must be positive (C, Kx/Fz, pKy2, qDz1).
pub const TYRE_POSITIVE_COEFFICIENT: Range = Range::closed(1.0e-3, 1000.0, "");

/// A factor on a record (a study's PGA scales).
pub const EXCITATION_SCALE: Range = Range::closed(0.0, 100.0, "");
/// A target PGA (a study's PGA levels): 10 g.
pub const PGA_M_S2: Range = Range::closed(0.0, 100.0, "m/s^2");

// --- Records and deck responses -----------------------------------------------------

/// The sampling interval of a record or a deck response: 10 kHz to 1 Hz.
pub const RECORD_DT_S: Range = Range::closed(1.0e-4, 1.0, "s");
/// A sample of a record or a deck response: 100 g.
pub const ACCEL_M_S2: Range = Range::closed(-1000.0, 1000.0, "m/s^2");
/// A sample of a deck response: its resonance amplifies the ground's, so the bound is
/// only that of numbers the solver can integrate without overflow.
pub const DECK_ACCEL_M_S2: Range = Range::closed(-1.0e5, 1.0e5, "m/s^2");
/// The length of a record or a deck response.
pub const RECORD_DURATION_S: Range = Range::closed(0.0, 3600.0, "s");

/// A synthetic record's filter frequencies (Kanai-Tajimi, Clough-Penzien).
pub const SOIL_FREQUENCY_HZ: Range = Range::closed(0.05, 50.0, "Hz");
/// A synthetic record's filter damping ratios.
pub const SOIL_DAMPING_RATIO: Range = Range::closed(0.01, 5.0, "");
/// Where a Saragoni-Hart envelope peaks, as a fraction of the duration.
pub const ENVELOPE_PEAK_AT: Range = Range::closed(0.01, 0.99, "");
/// A Saragoni-Hart envelope's value at the end.
pub const ENVELOPE_END_VALUE: Range = Range::closed(1.0e-3, 0.99, "");
/// A period of a target spectrum.
pub const SPECTRAL_PERIOD_S: Range = Range::closed(0.01, 20.0, "s");
/// A target spectral acceleration.
pub const SPECTRAL_ACCEL_M_S2: Range = Range::closed(1.0e-4, 500.0, "m/s^2");

// --- Bridges ------------------------------------------------------------------------

/// A span of a viaduct.
pub const SPAN_M: Range = Range::closed(1.0, 2000.0, "m");
/// The deck node spacing of a viaduct.
pub const NODE_SPACING_M: Range = Range::closed(0.1, 500.0, "m");
/// Young's and shear moduli.
pub const MODULUS_PA: Range = Range::closed(1.0e6, 1.0e13, "Pa");
/// A cross-section area.
pub const AREA_M2: Range = Range::closed(1.0e-4, 1.0e4, "m^2");
/// A second moment of area or a torsion constant.
pub const INERTIA_M4: Range = Range::closed(1.0e-8, 1.0e5, "m^4");
/// Mass per metre of a deck.
pub const DECK_MASS_KG_M: Range = Range::closed(1.0, 1.0e6, "kg/m");
/// Mass per metre of a column (zero: massless).
pub const COLUMN_MASS_KG_M: Range = Range::closed(0.0, 1.0e6, "kg/m");
/// Rotational mass moment per metre of a deck.
pub const TORSIONAL_INERTIA_KG_M: Range = Range::closed(0.0, 1.0e9, "kg m");
/// A column's height.
pub const COLUMN_HEIGHT_M: Range = Range::closed(0.5, 500.0, "m");
/// A support spring (zero: free in that direction).
pub const SPRING_N_M: Range = Range::closed(0.0, 1.0e15, "N/m");
/// A rotational support spring.
pub const ROTATIONAL_SPRING_N_M_RAD: Range = Range::closed(0.0, 1.0e15, "N m/rad");
/// A column's beam elements along its height.
pub const COLUMN_ELEMENTS: Range = Range::closed(1.0, 50.0, "");
/// A mass lumped at a column's top (a pier cap).
pub const LUMPED_MASS_KG: Range = Range::closed(0.0, 1.0e9, "kg");
/// A lumped mass's rotary inertia.
pub const ROTARY_INERTIA_KG_M2: Range = Range::closed(0.0, 1.0e12, "kg m^2");
/// Rayleigh damping's mass-proportional coefficient (0.5 gives 5 % at 0.8 Hz alone).
pub const RAYLEIGH_A0_1_S: Range = Range::closed(0.0, 100.0, "1/s");
/// Rayleigh damping's stiffness-proportional coefficient (0.003 gives 5 % at 5.3 Hz
/// alone).
pub const RAYLEIGH_A1_S: Range = Range::closed(0.0, 1.0, "s");
/// A structure's damping ratio, as a fraction of critical (not per cent).
pub const DAMPING_RATIO: Range = Range::closed(0.0, 0.5, "");
/// A mode's damping ratio: above 1 is an overdamped high mode, as stiffness-
/// proportional (Rayleigh) damping gives them.
pub const MODE_DAMPING_RATIO: Range = Range::closed(0.0, 100.0, "");
/// The highest frequency a viaduct's modes are kept to (a large one keeps them all).
pub const MAX_FREQUENCY_HZ: Range = Range::closed(0.1, 1.0e6, "Hz");
/// How many modes to keep or use.
pub const MODE_COUNT: Range = Range::closed(1.0, 10_000.0, "");
/// A mode's period.
pub const PERIOD_S: Range = Range::closed(1.0e-3, 100.0, "s");
/// A modal, total or moving mass.
pub const STRUCTURE_MASS_KG: Range = Range::closed(1.0e-3, 1.0e12, "kg");
/// A participation factor or a mode-shape ordinate, in whichever normalisation.
pub const MODAL_VALUE: Range = Range::closed(-1.0e6, 1.0e6, "");

/// Most |participation x shape / modal mass| of one mode at one node: the mode's share
/// of the node's motion, which sums to 1 over a consistent model's modes.
pub const MODAL_AMPLIFICATION: f64 = 100.0;

// --- Operations ---------------------------------------------------------------------

/// How old a bridge's traffic may be and still be assessed.
pub const TRAFFIC_MAX_AGE_S: Range = Range::closed(0.0, 7.0 * 86_400.0, "s");
/// A policy rule's threshold (JMA intensity, SI in cm/s, PGA in m/s^2, or counts).
pub const RULE_THRESHOLD: Range = Range::closed(0.0, 1.0e4, "");

// --- Listings -----------------------------------------------------------------------

/// A page's size.
pub const PAGE_LIMIT: Range = Range::closed(1.0, 500.0, "");
/// A page of a study's runs.
pub const STUDY_RUNS_LIMIT: Range = Range::closed(1.0, 5000.0, "");

/// Every bounded property of the document: schema, property (`*`: every number of the
/// schema), range. An array property's range applies to its items.
pub const SCHEMA_RANGES: &[(&str, &str, Range)] = &[
    ("VehicleRun", "speed_m_s", SPEED_M_S),
    ("VehicleRun", "lane_offset_m", LANE_OFFSET_M),
    ("VehicleRun", "origin_chainage_m", CHAINAGE_M),
    ("VehicleRun", "start_time_s", RECORD_TIME_S),
    ("VehicleRun", "duration_s", RUN_DURATION_S),
    ("SimulationRequest", "lane_width_m", LANE_WIDTH_M),
    ("SummaryWindow", "duration_s", WINDOW_DURATION_S),
    ("SummaryWindow", "start_s", RECORD_TIME_S),
    ("SummaryWindow", "end_s", RECORD_TIME_S),
    ("DriverBraking", "reaction_time_s", REACTION_TIME_S),
    ("DriverBraking", "deceleration_m_s2", DECELERATION_M_S2),
    ("SolverOptions", "dt_s", SOLVER_DT_S),
    ("SolverOptions", "low_speed_m_s", LOW_SPEED_M_S),
    ("SolverOptions", "rest_substeps", REST_SUBSTEPS),
    ("HistorySpec", "decimation", DECIMATION),
    ("StudyHistory", "decimation", DECIMATION),
    ("StudyRequest", "lane_width_m", LANE_WIDTH_M),
    ("StudyRequest", "duration_s", RUN_DURATION_S),
    ("Sweep", "lane_offsets_m", LANE_OFFSET_M),
    ("Origins", "chainages_m", CHAINAGE_M),
    ("ExplicitRun", "chainage_m", CHAINAGE_M),
    ("ExplicitRun", "speed_m_s", SPEED_M_S),
    ("ExplicitRun", "lane_offset_m", LANE_OFFSET_M),
    ("VehicleParams", "tyre_mass_kg", TYRE_MASS_KG),
    ("VehicleParams", "body_mass_kg", BODY_MASS_KG),
    ("VehicleParams", "cg_to_front_axle_m", CG_TO_AXLE_M),
    ("VehicleParams", "cg_to_rear_axle_m", CG_TO_AXLE_M),
    ("VehicleParams", "cg_height_m", CG_HEIGHT_M),
    ("VehicleParams", "track_width_m", VEHICLE_WIDTH_M),
    ("VehicleParams", "width_m", VEHICLE_WIDTH_M),
    (
        "VehicleParams",
        "roll_stiffness_n_m_per_rad",
        ROLL_STIFFNESS_N_M_PER_RAD,
    ),
    (
        "VehicleParams",
        "steering_stiffness_n_m_per_rad",
        STEERING_STIFFNESS_N_M_PER_RAD,
    ),
    (
        "VehicleParams",
        "tyre_stiffness_n_per_m",
        TYRE_STIFFNESS_N_PER_M,
    ),
    (
        "VehicleParams",
        "suspension_stiffness_n_per_m",
        SPRING_STIFFNESS_N_PER_M,
    ),
    (
        "VehicleParams",
        "pitch_wheel_rate_n_per_m",
        SPRING_STIFFNESS_N_PER_M,
    ),
    ("VehicleParams", "tyre_damping_n_s_per_m", DAMPING_N_S_PER_M),
    (
        "VehicleParams",
        "suspension_damping_n_s_per_m",
        DAMPING_N_S_PER_M,
    ),
    ("VehicleParams", "yaw_inertia_kg_m2", YAW_INERTIA_KG_M2),
    (
        "VehicleParams",
        "rolling_resistance_coefficient",
        ROLLING_RESISTANCE,
    ),
    (
        "VehicleParams",
        "max_steering_angle_rad",
        MAX_STEERING_ANGLE_RAD,
    ),
    (
        "VehicleParams",
        "friction_coefficient",
        FRICTION_COEFFICIENT,
    ),
    ("TyreSpec", "nominal_load_scale", NOMINAL_LOAD_SCALE),
    (
        "MagicFormulaCoefficients",
        "nominal_load_n",
        TYRE_NOMINAL_LOAD_N,
    ),
    (
        "MagicFormulaCoefficients",
        "unloaded_radius_m",
        TYRE_RADIUS_M,
    ),
    ("LongitudinalCoefficients", "*", TYRE_COEFFICIENT),
    ("LateralCoefficients", "*", TYRE_COEFFICIENT),
    ("AligningCoefficients", "*", TYRE_COEFFICIENT),
    ("LongitudinalCoefficients", "pkx3", TYRE_EXPONENT),
    ("LongitudinalCoefficients", "phx1", TYRE_SHIFT_COEFFICIENT),
    ("LongitudinalCoefficients", "phx2", TYRE_SHIFT_COEFFICIENT),
    ("LongitudinalCoefficients", "pvx1", TYRE_SHIFT_COEFFICIENT),
    ("LongitudinalCoefficients", "pvx2", TYRE_SHIFT_COEFFICIENT),
    ("LateralCoefficients", "phy1", TYRE_SHIFT_COEFFICIENT),
    ("LateralCoefficients", "phy2", TYRE_SHIFT_COEFFICIENT),
    ("LateralCoefficients", "pvy1", TYRE_SHIFT_COEFFICIENT),
    ("LateralCoefficients", "pvy2", TYRE_SHIFT_COEFFICIENT),
    ("AligningCoefficients", "qhz1", TYRE_SHIFT_COEFFICIENT),
    ("AligningCoefficients", "qhz2", TYRE_SHIFT_COEFFICIENT),
    (
        "LongitudinalCoefficients",
        "pcx1",
        TYRE_POSITIVE_COEFFICIENT,
    ),
    (
        "LongitudinalCoefficients",
        "pkx1",
        TYRE_POSITIVE_COEFFICIENT,
    ),
    ("LateralCoefficients", "pcy1", TYRE_POSITIVE_COEFFICIENT),
    ("LateralCoefficients", "pky2", TYRE_POSITIVE_COEFFICIENT),
    ("AligningCoefficients", "qcz1", TYRE_POSITIVE_COEFFICIENT),
    ("AligningCoefficients", "qdz1", TYRE_POSITIVE_COEFFICIENT),
    ("ViaductSpec", "spans_m", SPAN_M),
    ("ViaductSpec", "node_spacing_m", NODE_SPACING_M),
    ("ViaductSpec", "mass_kg_m", DECK_MASS_KG_M),
    (
        "ViaductSpec",
        "torsional_inertia_kg_m",
        TORSIONAL_INERTIA_KG_M,
    ),
    ("ViaductSpec", "damping_ratio", DAMPING_RATIO),
    ("ViaductSpec", "max_frequency_hz", MAX_FREQUENCY_HZ),
    ("ViaductSpec", "max_modes", MODE_COUNT),
    ("Section", "e_pa", MODULUS_PA),
    ("Section", "g_pa", MODULUS_PA),
    ("Section", "a_m2", AREA_M2),
    ("Section", "i_y_m4", INERTIA_M4),
    ("Section", "i_z_m4", INERTIA_M4),
    ("Section", "j_m4", INERTIA_M4),
    ("Support", "k_n_m", SPRING_N_M),
    ("Support", "k_rot_n_m_rad", ROTATIONAL_SPRING_N_M_RAD),
    ("Support", "height_m", COLUMN_HEIGHT_M),
    ("Support", "e_pa", MODULUS_PA),
    ("Support", "g_pa", MODULUS_PA),
    ("Support", "a_m2", AREA_M2),
    ("Support", "i_x_m4", INERTIA_M4),
    ("Support", "i_y_m4", INERTIA_M4),
    ("Support", "j_m4", INERTIA_M4),
    ("Support", "mass_kg_m", COLUMN_MASS_KG_M),
    ("Support", "elements", COLUMN_ELEMENTS),
    ("Support", "lumped_mass_kg", LUMPED_MASS_KG),
    ("Support", "rotary_inertia_kg_m2", ROTARY_INERTIA_KG_M2),
    ("AxisStiffness", "x", SPRING_N_M),
    ("AxisStiffness", "y", SPRING_N_M),
    ("AxisStiffness", "z", SPRING_N_M),
    ("Damping", "ratio", DAMPING_RATIO),
    ("RayleighDamping", "a0", RAYLEIGH_A0_1_S),
    ("RayleighDamping", "a1", RAYLEIGH_A1_S),
    ("Mode", "period_s", PERIOD_S),
    ("Mode", "damping_ratio", MODE_DAMPING_RATIO),
    ("Mode", "modal_mass_kg", STRUCTURE_MASS_KG),
    ("Mode", "participation", MODAL_VALUE),
    ("Mode", "shape", MODAL_VALUE),
    ("ModalModel", "total_mass_kg", STRUCTURE_MASS_KG),
    ("ModalModel", "moving_mass_kg", STRUCTURE_MASS_KG),
    ("DeckNode", "chainage_m", CHAINAGE_M),
    ("ResponseRequest", "dt_s", RECORD_DT_S),
    ("ResponseRequest", "duration_s", RUN_DURATION_S),
    ("ResponseRequest", "modes", MODE_COUNT),
    ("ServiceRequest", "lane_width_m", LANE_WIDTH_M),
    ("NamedSupport", "chainage_m", CHAINAGE_M),
    ("PolicySpec", "traffic_max_age_s", TRAFFIC_MAX_AGE_S),
    ("RuleSpec", "at_least", RULE_THRESHOLD),
];

/// Every bounded query parameter: path (`*`: any), name, range; the first match holds.
pub const QUERY_RANGES: &[(&str, &str, Range)] = &[
    ("/v1/studies/{id}/runs", "limit", STUDY_RUNS_LIMIT),
    ("*", "limit", PAGE_LIMIT),
    ("*", "dt_s", RECORD_DT_S),
    ("*", "damping_ratio", DAMPING_RATIO),
    ("*", "decimation", DECIMATION),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_what_lies_outside_and_every_non_finite_value() {
        let r = SOLVER_DT_S;
        assert!(r.contains(1.0e-4) && r.contains(0.02) && r.contains(0.0025));
        for bad in [
            0.0,
            -0.0,
            5e-324,
            -5e-324,
            1e308,
            -1e308,
            f64::NAN,
            f64::INFINITY,
        ] {
            assert!(!r.contains(bad), "{bad}");
        }
        let open = RUN_DURATION_S;
        assert!(!open.contains(0.0) && open.contains(1e-9) && open.contains(3600.0));
        assert!(!MAX_STEERING_ANGLE_RAD.contains(std::f64::consts::FRAC_PI_2));
    }

    #[test]
    fn errors_name_the_field_and_the_range_readably() {
        let e = SOLVER_DT_S.check("solver.dt_s", 5e-324).unwrap_err();
        assert_eq!(
            e.to_string(),
            "solver.dt_s = 5e-324 is out of range: give a value in [1e-4, 0.02] s"
        );
        let e = RUN_DURATION_S.check("duration_s", 1e308).unwrap_err();
        assert_eq!(
            e.to_string(),
            "duration_s = 1e308 is out of range: give a value in (0, 3600] s"
        );
        assert_eq!(SPEED_M_S.to_string(), "[0, 40] m/s");
        assert_eq!(
            BODY_MASS_KG.explain(5e-324).as_deref(),
            Some("5e-324: give a value in [100, 200000] kg")
        );
        assert_eq!(BODY_MASS_KG.explain(1500.0), None);
    }

    #[test]
    fn docs_service_md_lists_every_range() {
        let docs = include_str!("../docs/service.md");
        for (schema, property, range) in SCHEMA_RANGES {
            let row = format!("| `{schema}.{property}` | {range} |");
            assert!(docs.contains(&row), "docs/service.md lacks `{row}`");
        }
        for (path, name, range) in QUERY_RANGES {
            let at = if *path == "*" {
                "every path".to_owned()
            } else {
                format!("`{path}`")
            };
            let row = format!("| `{name}` ({at}) | {range} |");
            assert!(docs.contains(&row), "docs/service.md lacks `{row}`");
        }
    }

    #[test]
    fn every_range_is_a_nonempty_interval_of_finite_numbers() {
        for (schema, property, r) in SCHEMA_RANGES {
            assert!(
                r.min.is_finite() && r.max.is_finite() && r.min < r.max,
                "{schema}.{property}"
            );
        }
    }
}
