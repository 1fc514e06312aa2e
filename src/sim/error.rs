//! The one error type of the solver layer.

use thiserror::Error;

/// Everything that can be wrong with the inputs of a simulation.
///
/// Every variant names the offending field (as a dotted path a user can find in the
/// request, e.g. `vehicle.body_mass_kg`) or the offending sample, so that the service
/// layer can pass the text on unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A scalar parameter is outside its admissible range.
    #[error("{field} = {} is invalid: {expected}", crate::bounds::Number(*value))]
    InvalidParameter {
        /// Dotted path of the parameter, e.g. `vehicle.tyre_mass_kg`.
        field: String,
        /// The value that was given.
        value: f64,
        /// What an admissible value looks like.
        expected: String,
    },
    /// A time series or table has a non-finite value.
    #[error("{series}: sample {index} is {value}, expected a finite number")]
    NonFinite {
        /// Which series, e.g. `deck.accel_z` or `ground.x`.
        series: String,
        /// Zero-based index of the sample.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Arrays that must agree in length do not.
    #[error("{series} has {actual} values, expected {expected} ({why})")]
    LengthMismatch {
        /// Which series.
        series: String,
        /// Number of values found.
        actual: usize,
        /// Number of values required.
        expected: usize,
        /// Why that many are required.
        why: String,
    },
    /// Deck node chainages must increase strictly.
    #[error("deck node {index} at chainage {chainage_m} m does not lie beyond node {prev_index} at {prev_chainage_m} m: chainages must increase strictly")]
    ChainageNotIncreasing {
        /// Zero-based index of the offending node.
        index: usize,
        /// Its chainage.
        chainage_m: f64,
        /// Zero-based index of the previous node.
        prev_index: usize,
        /// The previous chainage.
        prev_chainage_m: f64,
    },
    /// Fewer deck nodes than three-point interpolation needs.
    #[error("the deck has {count} nodes; Lagrange three-point interpolation needs at least 3")]
    TooFewDeckNodes {
        /// Number of nodes given.
        count: usize,
    },
    /// An origin given as a deck node number that does not exist.
    #[error("origin deck node {node} does not exist: the deck has nodes 1..={count}")]
    NoSuchDeckNode {
        /// The one-based node number asked for.
        node: usize,
        /// Number of deck nodes.
        count: usize,
    },
}

impl SimError {
    /// Shorthand for [`SimError::InvalidParameter`].
    pub fn invalid(field: impl Into<String>, value: f64, expected: impl Into<String>) -> Self {
        SimError::InvalidParameter {
            field: field.into(),
            value,
            expected: expected.into(),
        }
    }
}

impl From<crate::bounds::OutOfRange> for SimError {
    fn from(e: crate::bounds::OutOfRange) -> Self {
        SimError::invalid(e.field, e.value, format!("a value in {}", e.range))
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(field, value, "a finite number > 0"))
    }
}
