//! Continuous girder viaducts built by quakedrive itself: a straight deck along X of 3D
//! beam elements (Euler–Bernoulli, 6 DOF per node) on pinned, roller, fixed, spring or
//! column supports; its modes by a symmetric eigen-solution; the result a
//! [`ModalModel`] whose deck response [`crate::modal::deck_response`] computes. Pure
//! library: no I/O.
//!
//! Two facts keep it small and fast (docs/model.md, "Built-in viaduct"):
//! * The structure is symmetric about the vertical XZ plane through the deck axis, so its
//!   stiffness splits exactly into an in-plane problem (u_x, u_z, θ_y) and an out-of-plane
//!   one (u_y, θ_x, θ_z), solved separately.
//! * Mass is lumped at the nodes (translations; the deck's torsional inertia on θ_x), so
//!   the massless bending rotations are condensed out statically without approximation,
//!   leaving two translations per node in each problem: a 300-node deck is two dense
//!   600 × 600 eigenproblems.

mod assembly;
mod eigen;
mod rigid;

use serde::{Deserialize, Serialize};

use crate::input::bridge::DeckNode;
use crate::modal::{ModalModel, Mode};

/// Why a viaduct cannot be built; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ViaductError {
    /// A value out of its range, or supports that do not hold the deck.
    #[error("{field}: {message}")]
    Invalid {
        /// Where (`spans_m[2]`, `supports[0].height_m`).
        field: String,
        /// What is wrong and what is expected.
        message: String,
    },
}

fn invalid(field: impl Into<String>, message: impl Into<String>) -> ViaductError {
    ViaductError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// The deck's cross-section. Axes: X along the deck, Y lateral, Z up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// Young's modulus [Pa].
    pub e_pa: f64,
    /// Shear modulus [Pa].
    pub g_pa: f64,
    /// Area [m²] (axial stiffness).
    pub a_m2: f64,
    /// Second moment about Y [m⁴]: vertical bending.
    pub i_y_m4: f64,
    /// Second moment about Z [m⁴]: lateral bending.
    pub i_z_m4: f64,
    /// Torsion constant [m⁴].
    pub j_m4: f64,
}

/// A pier column under a support: fixed at its base, its top monolithic with the deck or
/// carrying it on a bearing; beam elements along its height with their masses lumped at
/// the nodes, and optionally a pier cap's mass at the top.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Column {
    /// Height from the fixed base to the deck [m].
    pub height_m: f64,
    /// Young's modulus [Pa].
    pub e_pa: f64,
    /// Shear modulus [Pa].
    pub g_pa: f64,
    /// Area [m²].
    pub a_m2: f64,
    /// Second moment about X [m⁴]: the column sways laterally (Y).
    pub i_x_m4: f64,
    /// Second moment about Y [m⁴]: the column sways along the deck (X).
    pub i_y_m4: f64,
    /// Torsion constant [m⁴] (resists the deck's rotation about Z).
    pub j_m4: f64,
    /// Mass per length [kg/m].
    pub mass_kg_m: f64,
    /// Beam elements along the height (default 4: the column's first sway modes within
    /// 1 %; 1 gives one element with Rayleigh's share of the column's mass at its top,
    /// exact statically but without the pier's own modes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elements: Option<usize>,
    /// The bearing between the column's top and the deck; none: the top is monolithic
    /// with the deck.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bearing: Option<Bearing>,
    /// A mass lumped at the column's top, a pier cap [kg].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lumped_mass_kg: Option<f64>,
    /// The lumped mass's rotary inertia about X, Y, Z [kg·m²] (default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotary_inertia_kg_m2: Option<[f64; 3]>,
}

/// The elements of a column when the spec gives none: enough for the first sway modes of
/// a cantilever to within 1 % with lumped masses (docs/model.md, "Built-in viaduct").
pub const DEFAULT_COLUMN_ELEMENTS: usize = 4;

impl Column {
    /// Its elements along the height.
    pub fn elements(&self) -> usize {
        self.elements.unwrap_or(DEFAULT_COLUMN_ELEMENTS)
    }
}

/// A stiffness in each direction of X (along the deck), Y (lateral), Z (up); a direction
/// left out or `null` is free (the bearing slides or turns freely in it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AxisStiffness {
    /// In or about X.
    #[serde(default)]
    pub x: Option<f64>,
    /// In or about Y.
    #[serde(default)]
    pub y: Option<f64>,
    /// In or about Z.
    #[serde(default)]
    pub z: Option<f64>,
}

impl AxisStiffness {
    /// X, Y, Z.
    pub fn axes(&self) -> [Option<f64>; 3] {
        [self.x, self.y, self.z]
    }
}

/// The bearings of a support line as one spring in each direction between the deck and
/// what carries it (a column's top, or the ground under a `fixed` support).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"stiffness_n_m": {"y": 5.0e8, "z": 1.0e10},
    "rotational_stiffness_n_m_rad": {"x": 1.0e10}}))]
pub struct Bearing {
    /// Translational stiffness [N/m]; e.g. a sliding bearing gives none in X.
    #[serde(default)]
    pub stiffness_n_m: AxisStiffness,
    /// Rotational stiffness [N·m/rad]; the pair of bearings across the deck resists
    /// torsion (X), a bearing seldom bending (Y, Z).
    #[serde(default)]
    pub rotational_stiffness_n_m_rad: AxisStiffness,
}

/// How the viaduct's modes are damped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Damping {
    /// One damping ratio for every mode (a fraction of critical).
    Ratio(f64),
    /// Rayleigh damping C = a0·M + a1·K: mode i gets ζ = a0/(2ω) + a1·ω/2, above 1 for
    /// the stiffest modes of a typical choice (integrated exactly all the same).
    Rayleigh(RayleighDamping),
}

/// The coefficients of Rayleigh damping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RayleighDamping {
    /// Mass-proportional coefficient [1/s].
    pub a0: f64,
    /// Stiffness-proportional coefficient [s].
    pub a1: f64,
}

/// What holds the deck at a support line (span end).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Support {
    /// Ideal bearings holding the three translations and torsion; free to rotate in
    /// bending.
    Pinned {
        /// Not allowed: a pinned support is itself an ideal bearing (give `fixed` with a
        /// bearing for bearings of finite stiffness on a rigid base).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        bearing: Option<Bearing>,
    },
    /// As pinned, but sliding along the deck (X free): an ideal expansion bearing.
    Roller {
        /// Not allowed, as for `pinned`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        bearing: Option<Bearing>,
    },
    /// A rigid base: with no bearing all six degrees of freedom held; with one, the
    /// bearing's stiffness in each direction it gives, and free in the others.
    Fixed {
        /// Bearings between the deck and the rigid base (an abutment, a rigid pier).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        bearing: Option<Bearing>,
    },
    /// Springs to the ground; an omitted stiffness is zero.
    Springs {
        /// Translational stiffness in X, Y, Z [N/m].
        #[serde(default)]
        k_n_m: [f64; 3],
        /// Rotational stiffness about X, Y, Z [N·m/rad].
        #[serde(default)]
        k_rot_n_m_rad: [f64; 3],
    },
    /// A pier column (fixed base; monolithic top, or on a bearing).
    Column(Column),
}

impl Support {
    /// Ideal bearings holding the translations and torsion.
    pub const PINNED: Support = Support::Pinned { bearing: None };
    /// An ideal expansion bearing.
    pub const ROLLER: Support = Support::Roller { bearing: None };
    /// All six degrees of freedom held.
    pub const FIXED: Support = Support::Fixed { bearing: None };
}

fn default_spacing() -> f64 {
    10.0
}
/// The damping ratio of every mode when the spec gives none: concrete.
pub const DEFAULT_DAMPING_RATIO: f64 = 0.05;
fn default_cutoff() -> f64 {
    50.0
}

/// A continuous girder viaduct: spans, section, mass, supports, mesh and damping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"spans_m": [40.0, 60.0, 40.0],
    "section": {"e_pa": 3.3e10, "g_pa": 1.4e10, "a_m2": 7.5, "i_y_m4": 6.0, "i_z_m4": 60.0, "j_m4": 12.0},
    "mass_kg_m": 20000.0,
    "supports": [{"type": "roller"}, {"type": "pinned"}, {"type": "pinned"}, {"type": "roller"}]}))]
pub struct ViaductSpec {
    /// Span lengths [m], in order of increasing chainage.
    pub spans_m: Vec<f64>,
    /// The deck's section, the same over the whole length.
    pub section: Section,
    /// Mass per length [kg/m], with surfacing and barriers.
    pub mass_kg_m: f64,
    /// Mass moment of inertia about the deck axis per length [kg·m²/m] (default: that of
    /// the section's own mass distribution, `mass_kg_m × (i_y + i_z) / a`).
    #[serde(default)]
    pub torsional_inertia_kg_m: Option<f64>,
    /// One support per span end (`spans_m.len() + 1`), from the start.
    pub supports: Vec<Support>,
    /// Largest deck node spacing [m] (default 10); each span is cut into equal elements,
    /// at least 4.
    #[serde(default = "default_spacing")]
    pub node_spacing_m: f64,
    /// Damping ratio of every mode (default 0.05); or give `damping`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_ratio: Option<f64>,
    /// The modes' damping: `{"ratio": 0.05}` or `{"rayleigh": {"a0", "a1"}}` (default:
    /// `damping_ratio`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<Damping>,
    /// Keep the modes up to this frequency [Hz] (default 50: what a record sampled at
    /// 0.01 s can excite).
    #[serde(default = "default_cutoff")]
    pub max_frequency_hz: f64,
    /// Keep at most this many modes (the lowest; default: all below the cut-off).
    #[serde(default)]
    pub max_modes: Option<usize>,
}

/// What the eigen-solution found, beside the modes kept.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ViaductReport {
    /// Deck nodes.
    pub nodes: usize,
    /// Unrestrained degrees of freedom of the full 3D model.
    pub dofs: usize,
    /// Degrees of freedom carrying mass (the size of the two eigenproblems together).
    pub dynamic_dofs: usize,
    /// Modes kept: those at or below the cut-off that move the deck (of `dynamic_dofs`;
    /// pure torsion modes of a deck held at its supports move no deck node).
    pub modes: usize,
    /// Natural frequencies of the first modes kept [Hz] (at most 12).
    pub first_frequencies_hz: Vec<f64>,
    /// Their damping ratios.
    pub first_damping_ratios: Vec<f64>,
    /// Mass of deck and columns [kg].
    pub total_mass_kg: f64,
    /// Mass free to move relative to the ground in X, Y, Z [kg].
    pub moving_mass_kg: [f64; 3],
    /// Effective mass of the modes kept, as a share of the moving mass, X, Y, Z.
    pub effective_mass_share: [f64; 3],
}

/// A built viaduct: its modal model and the report of its eigen-solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Viaduct {
    /// Deck nodes, modes (mass-normalised, with participation factors) and masses.
    pub model: ModalModel,
    /// Sizes, first frequencies and mass participation.
    pub report: ViaductReport,
}

/// The deck node chainages: each span cut into `max(4, ceil(L / spacing))` equal elements.
/// Also the node index of every support line.
/// Elements of a span: the spacing or finer, at least four.
fn span_elements(span_m: f64, spacing_m: f64) -> usize {
    // `as` saturates: a span of 1e300 m counts usize::MAX elements, not a wrapped number.
    ((span_m / spacing_m).ceil() as usize).max(4)
}

/// Deck nodes the mesh will have, counted without building it (a span of 1e12 m must be
/// refused, not meshed).
fn node_count(spec: &ViaductSpec) -> usize {
    spec.spans_m.iter().fold(1_usize, |n, &span| {
        n.saturating_add(span_elements(span, spec.node_spacing_m))
    })
}

fn mesh(spec: &ViaductSpec) -> (Vec<f64>, Vec<usize>) {
    let mut chainage = vec![0.0];
    let mut support_nodes = vec![0];
    let mut start = 0.0;
    for &span in &spec.spans_m {
        let elements = span_elements(span, spec.node_spacing_m);
        for k in 1..=elements {
            chainage.push(start + span * k as f64 / elements as f64);
        }
        start += span;
        support_nodes.push(chainage.len() - 1);
    }
    (chainage, support_nodes)
}

/// `value` within `range`, else the error naming `field`.
fn bounded(field: &str, value: f64, range: crate::bounds::Range) -> Result<(), ViaductError> {
    let Some(message) = range.explain(value) else {
        return Ok(());
    };
    // A damping ratio of 5 is a percentage in the wrong field, the commonest slip.
    let hint = if field.ends_with("damping_ratio") || field.ends_with("damping.ratio") {
        " (a fraction of critical, not per cent)"
    } else {
        ""
    };
    Err(invalid(field, format!("{message}{hint}")))
}

/// Each stiffness of a bearing within its range.
fn check_bearing(field: &str, bearing: &Bearing) -> Result<(), ViaductError> {
    use crate::bounds as b;
    for (what, axes, range) in [
        ("stiffness_n_m", &bearing.stiffness_n_m, b::SPRING_N_M),
        (
            "rotational_stiffness_n_m_rad",
            &bearing.rotational_stiffness_n_m_rad,
            b::ROTATIONAL_SPRING_N_M_RAD,
        ),
    ] {
        for (axis, k) in ["x", "y", "z"].iter().zip(axes.axes()) {
            if let Some(k) = k {
                bounded(&format!("{field}.{what}.{axis}"), k, range)?;
            }
        }
    }
    Ok(())
}

/// The most nodes a viaduct may have, its deck's and its columns' together: two dense
/// 2N × 2N eigenproblems take 0.4 s at 300 nodes and 4.6 s at 600 (BENCHMARKS.md),
/// growing as N³.
pub const MAX_NODES: usize = 600;

impl ViaductSpec {
    /// The damping ratio of a mode of circular frequency `omega_rad_s`.
    pub fn mode_damping_ratio(&self, omega_rad_s: f64) -> f64 {
        use crate::input::modal_report::ModalDamping;
        let damping = match (self.damping, self.damping_ratio) {
            (Some(Damping::Ratio(r)), _) | (None, Some(r)) => ModalDamping::Ratio(r),
            (Some(Damping::Rayleigh(r)), _) => ModalDamping::Rayleigh { a0: r.a0, a1: r.a1 },
            (None, None) => ModalDamping::Ratio(DEFAULT_DAMPING_RATIO),
        };
        damping.ratio(omega_rad_s)
    }

    /// Checks every number and the count of supports.
    ///
    /// # Errors
    ///
    /// [`ViaductError::Invalid`] naming the field.
    pub fn validate(&self) -> Result<(), ViaductError> {
        use crate::bounds as b;
        if self.spans_m.is_empty() {
            return Err(invalid(
                "spans_m",
                "no spans: give at least one span length",
            ));
        }
        for (i, &span) in self.spans_m.iter().enumerate() {
            bounded(&format!("spans_m[{i}]"), span, b::SPAN_M)?;
        }
        let s = &self.section;
        for (field, value, range) in [
            ("section.e_pa", s.e_pa, b::MODULUS_PA),
            ("section.g_pa", s.g_pa, b::MODULUS_PA),
            ("section.a_m2", s.a_m2, b::AREA_M2),
            ("section.i_y_m4", s.i_y_m4, b::INERTIA_M4),
            ("section.i_z_m4", s.i_z_m4, b::INERTIA_M4),
            ("section.j_m4", s.j_m4, b::INERTIA_M4),
            ("mass_kg_m", self.mass_kg_m, b::DECK_MASS_KG_M),
            ("node_spacing_m", self.node_spacing_m, b::NODE_SPACING_M),
            (
                "max_frequency_hz",
                self.max_frequency_hz,
                b::MAX_FREQUENCY_HZ,
            ),
        ] {
            bounded(field, value, range)?;
        }
        match (self.damping_ratio, self.damping) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "damping",
                    "both damping and damping_ratio given: give one (damping_ratio is \
                     {\"ratio\": ...})",
                ))
            }
            (Some(r), None) | (None, Some(Damping::Ratio(r))) => {
                let field = if self.damping.is_some() {
                    "damping.ratio"
                } else {
                    "damping_ratio"
                };
                bounded(field, r, b::DAMPING_RATIO)?;
            }
            (None, Some(Damping::Rayleigh(r))) => {
                bounded("damping.rayleigh.a0", r.a0, b::RAYLEIGH_A0_1_S)?;
                bounded("damping.rayleigh.a1", r.a1, b::RAYLEIGH_A1_S)?;
            }
            (None, None) => {}
        }
        if let Some(i) = self.torsional_inertia_kg_m {
            bounded("torsional_inertia_kg_m", i, b::TORSIONAL_INERTIA_KG_M)?;
        }
        if let Some(n) = self.max_modes {
            bounded("max_modes", n as f64, b::MODE_COUNT)?;
        }
        if self.supports.len() != self.spans_m.len() + 1 {
            return Err(invalid(
                "supports",
                format!(
                    "{} supports for {} spans: give one per span end ({}), from the start",
                    self.supports.len(),
                    self.spans_m.len(),
                    self.spans_m.len() + 1
                ),
            ));
        }
        for (i, support) in self.supports.iter().enumerate() {
            let at = |f: &str| format!("supports[{i}].{f}");
            match support {
                Support::Springs {
                    k_n_m,
                    k_rot_n_m_rad,
                } => {
                    for (d, k) in k_n_m.iter().enumerate() {
                        bounded(&format!("{}[{d}]", at("k_n_m")), *k, b::SPRING_N_M)?;
                    }
                    for (d, k) in k_rot_n_m_rad.iter().enumerate() {
                        bounded(
                            &format!("{}[{d}]", at("k_rot_n_m_rad")),
                            *k,
                            b::ROTATIONAL_SPRING_N_M_RAD,
                        )?;
                    }
                }
                Support::Column(c) => {
                    for (field, value, range) in [
                        ("height_m", c.height_m, b::COLUMN_HEIGHT_M),
                        ("e_pa", c.e_pa, b::MODULUS_PA),
                        ("g_pa", c.g_pa, b::MODULUS_PA),
                        ("a_m2", c.a_m2, b::AREA_M2),
                        ("i_x_m4", c.i_x_m4, b::INERTIA_M4),
                        ("i_y_m4", c.i_y_m4, b::INERTIA_M4),
                        ("j_m4", c.j_m4, b::INERTIA_M4),
                        ("mass_kg_m", c.mass_kg_m, b::COLUMN_MASS_KG_M),
                    ] {
                        bounded(&at(field), value, range)?;
                    }
                    if let Some(n) = c.elements {
                        bounded(&at("elements"), n as f64, b::COLUMN_ELEMENTS)?;
                    }
                    if let Some(m) = c.lumped_mass_kg {
                        bounded(&at("lumped_mass_kg"), m, b::LUMPED_MASS_KG)?;
                    }
                    for (d, j) in c.rotary_inertia_kg_m2.iter().flatten().enumerate() {
                        bounded(
                            &format!("{}[{d}]", at("rotary_inertia_kg_m2")),
                            *j,
                            b::ROTARY_INERTIA_KG_M2,
                        )?;
                    }
                    if let Some(bearing) = &c.bearing {
                        check_bearing(&at("bearing"), bearing)?;
                    }
                }
                Support::Fixed { bearing } => {
                    if let Some(bearing) = bearing {
                        check_bearing(&at("bearing"), bearing)?;
                    }
                }
                Support::Pinned { bearing } | Support::Roller { bearing } => {
                    if bearing.is_some() {
                        let kind = if matches!(support, Support::Pinned { .. }) {
                            "pinned"
                        } else {
                            "roller"
                        };
                        return Err(invalid(
                            at("bearing"),
                            format!(
                                "a {kind} support is itself an ideal bearing: for bearings of \
                                 finite stiffness give type \"fixed\" (a rigid base) or \
                                 \"column\" with this bearing"
                            ),
                        ));
                    }
                }
            }
        }
        let nodes = node_count(self);
        if nodes > MAX_NODES {
            return Err(invalid(
                "node_spacing_m",
                format!(
                    "{} deck nodes at {} m: at most {MAX_NODES}; give a larger spacing",
                    if nodes == usize::MAX {
                        "too many".to_owned()
                    } else {
                        nodes.to_string()
                    },
                    self.node_spacing_m
                ),
            ));
        }
        // Column nodes are nodes of the eigenproblem too: deck and columns together stay
        // within what the deck alone may have, so that no spec costs more than before.
        let column_nodes: usize = self
            .supports
            .iter()
            .map(|s| match s {
                Support::Column(c) => c.elements() - 1 + usize::from(c.bearing.is_some()),
                _ => 0,
            })
            .sum();
        if nodes + column_nodes > MAX_NODES {
            return Err(invalid(
                "supports",
                format!(
                    "{nodes} deck nodes and {column_nodes} column nodes (above their bases): at \
                     most {MAX_NODES} together; give the columns fewer elements, or the deck a \
                     larger node_spacing_m"
                ),
            ));
        }
        Ok(())
    }
}

/// Builds the viaduct: mesh, assembly, condensation, eigen-solution, modal model.
///
/// # Errors
///
/// [`ViaductError::Invalid`] for a value out of range, or supports that leave the deck a
/// rigid-body motion (it names the direction).
pub fn build(spec: &ViaductSpec) -> Result<Viaduct, ViaductError> {
    spec.validate()?;
    let (chainage, support_nodes) = mesh(spec);
    let structure = assembly::assemble(spec, &chainage, &support_nodes);
    let length_m = chainage.last().copied().unwrap_or(0.0);
    let mut modes: Vec<eigen::PlaneMode> = Vec::new();
    let mut dynamic_dofs = 0;
    for plane in &structure.planes {
        if let Some(motion) = rigid::free_motion(plane, length_m) {
            return Err(eigen::rigid(plane, motion));
        }
        let (plane_modes, size) = eigen::solve(plane)?;
        modes.extend(plane_modes);
        dynamic_dofs += size;
    }
    modes.sort_by(|a, b| a.omega_rad_s.total_cmp(&b.omega_rad_s));
    let cutoff = std::f64::consts::TAU * spec.max_frequency_hz;
    modes.retain(|m| m.omega_rad_s <= cutoff);
    modes.truncate(spec.max_modes.unwrap_or(usize::MAX));
    if modes.is_empty() {
        return Err(invalid(
            "max_frequency_hz",
            format!(
                "no mode at or below {} Hz: raise the cut-off",
                spec.max_frequency_hz
            ),
        ));
    }
    let damping: Vec<f64> = modes
        .iter()
        .map(|m| spec.mode_damping_ratio(m.omega_rad_s))
        .collect();
    if let Some((i, zeta)) = damping
        .iter()
        .enumerate()
        .find(|(_, z)| !crate::bounds::MODE_DAMPING_RATIO.contains(**z))
    {
        return Err(invalid(
            "damping.rayleigh",
            format!(
                "mode {} ({:.4} Hz) would have a damping ratio of {}: give at most {} \
                 (a smaller a1, or a lower max_frequency_hz)",
                i + 1,
                modes[i].omega_rad_s / std::f64::consts::TAU,
                crate::bounds::Number(*zeta),
                crate::bounds::MODE_DAMPING_RATIO.max,
            ),
        ));
    }
    let nodes: Vec<DeckNode> = chainage
        .iter()
        .enumerate()
        .map(|(k, &x)| DeckNode {
            id: (k + 1).to_string(),
            chainage_m: x,
        })
        .collect();
    let moving = structure.moving_mass_kg;
    let mut share = [0.0; 3];
    for m in &modes {
        for d in 0..3 {
            share[d] += m.participation[d].powi(2) / moving[d];
        }
    }
    let report = ViaductReport {
        nodes: nodes.len(),
        dofs: structure.dofs,
        dynamic_dofs,
        modes: modes.len(),
        first_frequencies_hz: modes
            .iter()
            .take(12)
            .map(|m| m.omega_rad_s / std::f64::consts::TAU)
            .collect(),
        first_damping_ratios: damping.iter().take(12).copied().collect(),
        total_mass_kg: structure.total_mass_kg,
        moving_mass_kg: moving,
        effective_mass_share: share,
    };
    let model = ModalModel {
        nodes,
        modes: modes
            .into_iter()
            .zip(damping)
            .map(|(m, damping_ratio)| Mode {
                period_s: std::f64::consts::TAU / m.omega_rad_s,
                damping_ratio,
                participation: m.participation,
                shape: m.shape,
                modal_mass_kg: None,
            })
            .collect(),
        total_mass_kg: Some(structure.total_mass_kg),
        moving_mass_kg: Some(moving),
    };
    // The longest period a modal model may have (a response job checks it): beyond, the
    // deck is a mechanism in all but name. (The shortest is the cut-off's business.)
    let longest = model.modes[0].period_s;
    if longest > crate::bounds::PERIOD_S.max {
        return Err(invalid(
            "modes",
            format!(
                "the first mode's period is {} s, beyond the {} s a modal model may have: the \
                 deck is held so softly, or its spans are so long and its sections so slender, \
                 that it hardly vibrates; check the section's moments of inertia, the spans \
                 and the supports",
                crate::bounds::Number(longest),
                crate::bounds::PERIOD_S.max
            ),
        ));
    }
    Ok(Viaduct { model, report })
}

#[cfg(test)]
pub(crate) mod bearing_tests;
#[cfg(test)]
#[rustfmt::skip]
mod opensees_reference;
#[cfg(test)]
mod tests;
