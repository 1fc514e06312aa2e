//! Modal bridge models: a bridge described by its natural modes, as any finite-element
//! program exports them, and the deck's absolute accelerations under a uniform ground
//! motion by modal superposition ([`deck_response`]). Pure library: no I/O.
//!
//! For mass-normalised shapes φ_n (φᵀMφ = 1) and participation factors
//! Γ_{n,d} = φ_nᵀ M ι_d (ι_d: unit translation in direction d), each modal coordinate obeys
//!
//! ```text
//! q_n'' + 2 ζ_n ω_n q_n' + ω_n² q_n = − Σ_d Γ_{n,d} a_g,d(t)
//! ```
//!
//! and the absolute deck acceleration is `a_d(node, t) = a_g,d(t) + Σ_n φ_{n,d}(node) q_n''(t)`.
//! Shapes with another normalisation are accepted with their modal masses
//! M_n = φ_nᵀMφ_n (and L_{n,d} = φ_nᵀMι_d as the participation): they are scaled by 1/√M_n.
//! Because the deck follows the ground through its stiff supports, the absolute
//! acceleration converges slowly with the number of modes: the share of the effective
//! mass the modes hold ([`ModalModel::effective_mass_share`]) says how much is missing.

mod response;

pub use response::{deck_response, Integrator, ModalOptions, MAX_MODAL_VALUES};

use crate::bounds;
use serde::{Deserialize, Serialize};

use crate::input::bridge::DeckNode;

/// Why a modal model or its response cannot be had; names the mode, node or field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModalError {
    /// A value out of its range.
    #[error("{field}: {message}")]
    Invalid {
        /// Where (`modes[3].period_s`, `ground.dt_s`).
        field: String,
        /// What is wrong and what is expected.
        message: String,
    },
}

/// `value` within `range`, else the error naming `field`.
fn bounded(field: String, value: f64, range: bounds::Range) -> Result<(), ModalError> {
    range
        .explain(value)
        .map_or(Ok(()), |m| Err(invalid(field, m)))
}

fn invalid(field: impl Into<String>, message: impl Into<String>) -> ModalError {
    ModalError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// One natural mode of the bridge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Mode {
    /// Natural period [s].
    pub period_s: f64,
    /// Damping ratio (fraction of critical), ζ ≥ 0; above 1 the mode is overdamped (the
    /// high modes of stiffness-proportional damping) and still integrated exactly.
    pub damping_ratio: f64,
    /// Participation factors for ground acceleration in X, Y, Z: Γ = φᵀMι [kg^½] for
    /// mass-normalised shapes, L = φᵀMι [kg·(shape unit)] with `modal_mass_kg`.
    pub participation: [f64; 3],
    /// The shape at the deck nodes in X, Y, Z, in the order of the model's nodes
    /// [kg^-½] when mass-normalised.
    pub shape: [Vec<f64>; 3],
    /// φᵀMφ when the shapes are not mass-normalised (none: they are).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modal_mass_kg: Option<f64>,
}

/// A bridge as its modes: deck nodes, modes, and the total mass when known.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ModalModel {
    /// The deck nodes (ids and chainages), strictly increasing in chainage.
    pub nodes: Vec<DeckNode>,
    /// The modes, in any order (usually by increasing frequency).
    pub modes: Vec<Mode>,
    /// Mass of the whole structure [kg], for the share of it the modes hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total_mass_kg: Option<f64>,
    /// The mass free to move relative to the ground in X, Y, Z [kg]: the total less what
    /// the supports hold, as FE programs report it beside the participation. When given,
    /// effective-mass shares are of it rather than of `total_mass_kg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving_mass_kg: Option<[f64; 3]>,
}

/// Below this share of the effective mass in an excited direction, the response misses
/// a significant part (and the user is warned).
pub const EFFECTIVE_MASS_WARNING: f64 = 0.9;

impl ModalModel {
    /// Checks every number: periods and masses positive, damping ≥ 0, shapes of one
    /// value per node, all finite; nodes increasing in chainage.
    ///
    /// # Errors
    ///
    /// [`ModalError::Invalid`] naming the mode (1-based, as FE programs count), the
    /// direction and the node.
    pub fn validate(&self) -> Result<(), ModalError> {
        self.validate_modes(None)
    }

    /// As [`Self::validate`], with only the first `used` modes checked (all when `None`):
    /// a response from the first 50 modes of an export does not depend on mode 190.
    ///
    /// # Errors
    ///
    /// As [`Self::validate`].
    pub fn validate_modes(&self, used: Option<usize>) -> Result<(), ModalError> {
        if self.nodes.len() < 3 {
            return Err(invalid(
                "nodes",
                format!("{} deck nodes; give at least 3", self.nodes.len()),
            ));
        }
        for (j, node) in self.nodes.iter().enumerate() {
            bounded(
                format!("nodes[{j}].chainage_m"),
                node.chainage_m,
                bounds::CHAINAGE_M,
            )?;
        }
        for (j, pair) in self.nodes.windows(2).enumerate() {
            if pair[1].chainage_m.partial_cmp(&pair[0].chainage_m)
                != Some(std::cmp::Ordering::Greater)
            {
                return Err(invalid(
                    format!("nodes[{}].chainage_m", j + 1),
                    format!(
                        "{} m is not beyond the previous node's {} m: give the nodes in increasing chainage",
                        pair[1].chainage_m, pair[0].chainage_m
                    ),
                ));
            }
        }
        if self.modes.is_empty() {
            return Err(invalid("modes", "no modes"));
        }
        for (field, m) in std::iter::once(("total_mass_kg".to_owned(), self.total_mass_kg)).chain(
            ["x", "y", "z"].iter().enumerate().map(|(d, axis)| {
                (
                    format!("moving_mass_kg.{axis}"),
                    self.moving_mass_kg.map(|m| m[d]),
                )
            }),
        ) {
            let Some(m) = m else { continue };
            bounded(field, m, bounds::STRUCTURE_MASS_KG)?;
        }
        for (i, mode) in self
            .modes
            .iter()
            .enumerate()
            .take(used.unwrap_or(usize::MAX))
        {
            let at = |f: &str| format!("mode {}: {f}", i + 1);
            bounded(at("period_s"), mode.period_s, bounds::PERIOD_S)?;
            // Above 1 is an overdamped mode, as stiffness-proportional damping makes the
            // high modes of an FE model: integrated exactly like the others.
            bounded(
                at("damping_ratio"),
                mode.damping_ratio,
                bounds::MODE_DAMPING_RATIO,
            )?;
            if let Some(m) = mode.modal_mass_kg {
                bounded(at("modal_mass_kg"), m, bounds::STRUCTURE_MASS_KG)?;
            }
            for (d, axis) in ["x", "y", "z"].iter().enumerate() {
                bounded(
                    at(&format!("participation_{axis}")),
                    mode.participation[d],
                    bounds::MODAL_VALUE,
                )?;
                let shape = &mode.shape[d];
                if shape.len() != self.nodes.len() {
                    return Err(invalid(
                        at(&format!("shape_{axis}")),
                        format!("{} values for {} deck nodes", shape.len(), self.nodes.len()),
                    ));
                }
                if let Some(j) = shape.iter().position(|&v| !bounds::MODAL_VALUE.contains(v)) {
                    return Err(invalid(
                        at(&format!("shape_{axis}")),
                        format!(
                            "{} at node {}: give a value in {}",
                            bounds::Number(shape[j]),
                            self.nodes[j].id,
                            bounds::MODAL_VALUE
                        ),
                    ));
                }
                // Gamma_e phi_d / m is the mode's share of the node's motion along d
                // per unit ground acceleration along e: a consistent model sums to 1
                // over the modes (e = d), single modes stay within a few. Beyond the
                // bound the shape or the participation is in another normalisation than
                // the modal mass, and the response would be amplified by orders of
                // magnitude.
                let (scale, gamma) = Self::normalised(mode);
                let driving = gamma.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
                let most = bounds::MODAL_AMPLIFICATION;
                if let Some(j) = shape
                    .iter()
                    .position(|&v| !(driving * v * scale).abs().le(&most))
                {
                    return Err(invalid(
                        at(&format!("shape_{axis}")),
                        format!(
                            "largest participation x shape / modal mass = {} at node {}: at most {most} in a consistent model; are the shape, the participation and modal_mass_kg in one normalisation?",
                            bounds::Number(driving * shape[j] * scale),
                            self.nodes[j].id
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The mode's shape and participation scaled to unit modal mass.
    pub(crate) fn normalised(mode: &Mode) -> (f64, [f64; 3]) {
        let scale = mode.modal_mass_kg.map_or(1.0, |m| 1.0 / m.sqrt());
        (
            scale,
            [
                mode.participation[0] * scale,
                mode.participation[1] * scale,
                mode.participation[2] * scale,
            ],
        )
    }

    /// The effective mass of the first `modes` modes (all when `None`) in X, Y, Z as a
    /// share of the moving mass (or of the total mass), when that is known.
    pub fn effective_mass_share(&self, modes: Option<usize>) -> Option<[f64; 3]> {
        let total = self.moving_mass_kg.or(self.total_mass_kg.map(|m| [m; 3]))?;
        let mut share = [0.0; 3];
        for mode in self.modes.iter().take(modes.unwrap_or(usize::MAX)) {
            let (_, gamma) = Self::normalised(mode);
            for d in 0..3 {
                share[d] += gamma[d] * gamma[d] / total[d];
            }
        }
        Some(share)
    }

    /// What a user should know before trusting the response: the `excited` directions
    /// in which the first `modes` modes hold less than [`EFFECTIVE_MASS_WARNING`] of the
    /// mass, or that the total mass is unknown.
    pub fn warnings(&self, modes: Option<usize>, excited: [bool; 3]) -> Vec<String> {
        let Some(share) = self.effective_mass_share(modes) else {
            return vec![
                "the total mass is unknown, so it cannot be said how much of the effective mass the modes miss; \
                 deck accelerations need enough modes to hold ~95 % of it"
                    .to_owned(),
            ];
        };
        ["X", "Y", "Z"]
            .iter()
            .zip(share)
            .zip(excited)
            .filter(|((_, s), excited)| *excited && *s < EFFECTIVE_MASS_WARNING)
            .map(|(axis_share, _)| axis_share)
            .map(|(axis, s)| {
                format!(
                    "the modes hold {:.1} % of the effective mass in {axis}: the deck's absolute accelerations \
                     in {axis} may be far off (the deck follows the ground through high modes); supply more modes",
                    100.0 * s
                )
            })
            .collect()
    }
}
