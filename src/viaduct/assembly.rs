//! Element matrices and their assembly into the two plane problems.
//!
//! Each node has three degrees of freedom in each problem:
//! in-plane `[u_x, u_z, θ_y]`, out-of-plane `[u_y, θ_x, θ_z]`. Rotations follow the right
//! hand: along the deck (X) the slopes are du_y/dx = θ_z and du_z/dx = −θ_y; up a
//! column (Z) they are du_x/dz = θ_y and du_y/dz = −θ_x.

use nalgebra::DMatrix;

use super::{Bearing, Column, Support, ViaductSpec};

/// One of the two decoupled problems.
pub(super) struct Plane {
    /// `in-plane (X, Z)` or `out-of-plane (Y, torsion)`, for messages.
    pub name: &'static str,
    /// Stiffness, 3 per node, node-major: the deck's nodes first, then the columns'.
    pub stiffness: DMatrix<f64>,
    /// Lumped mass (or rotational inertia) of each degree of freedom.
    pub mass: Vec<f64>,
    /// Held by a support.
    pub restrained: Vec<bool>,
    /// The translation direction (0 = X, 1 = Y, 2 = Z) of each of a node's three degrees
    /// of freedom; none for a rotation.
    pub translation: [Option<usize>; 3],
    /// Their names, for messages.
    pub labels: [&'static str; 3],
    /// How many of the nodes are the deck's (the first ones).
    pub deck_nodes: usize,
    /// What the supports hold of the deck: for each support line its chainage and the
    /// node's degrees of freedom (0–2) that a restraint or a positive stiffness ties to
    /// the ground, for the rigid-body test ([`super::rigid`]).
    pub holds: Vec<(f64, usize)>,
}

/// The assembled viaduct.
pub(super) struct Structure {
    /// In-plane, then out-of-plane.
    pub planes: [Plane; 2],
    /// Unrestrained degrees of freedom of the 3D model.
    pub dofs: usize,
    /// Deck and columns.
    pub total_mass_kg: f64,
    /// Mass on unrestrained translations, X, Y, Z.
    pub moving_mass_kg: [f64; 3],
}

/// Where each of the six directions of a node (translations X, Y, Z, then rotations about
/// X, Y, Z) lies: the plane (0 in-plane, 1 out-of-plane) and the degree of freedom in it.
const DIRECTIONS: [(usize, usize); 6] = [(0, 0), (1, 0), (0, 1), (1, 1), (0, 2), (1, 2)];

impl Plane {
    fn new(
        nodes: usize,
        deck_nodes: usize,
        name: &'static str,
        translation: [Option<usize>; 3],
        labels: [&'static str; 3],
    ) -> Self {
        Plane {
            name,
            stiffness: DMatrix::zeros(3 * nodes, 3 * nodes),
            mass: vec![0.0; 3 * nodes],
            restrained: vec![false; 3 * nodes],
            translation,
            labels,
            deck_nodes,
            holds: Vec::new(),
        }
    }

    fn add(&mut self, a: usize, b: usize, k: f64) {
        self.stiffness[(a, b)] += k;
        if a != b {
            self.stiffness[(b, a)] += k;
        }
    }

    /// A two-node bar (axial or torsion) of stiffness `k` between `a` and `b`.
    fn bar(&mut self, a: usize, b: usize, k: f64) {
        self.add(a, a, k);
        self.add(b, b, k);
        self.add(a, b, -k);
    }

    /// An Euler–Bernoulli bending element on `[v_i, θ_i, v_j, θ_j]`, with `slope_sign`
    /// the sign relating the rotation to dv/dx.
    fn bending(&mut self, dofs: [usize; 4], ei: f64, l: f64, slope_sign: f64) {
        let c = ei / l.powi(3);
        let base = [
            [12.0, 6.0 * l, -12.0, 6.0 * l],
            [6.0 * l, 4.0 * l * l, -6.0 * l, 2.0 * l * l],
            [-12.0, -6.0 * l, 12.0, -6.0 * l],
            [6.0 * l, 2.0 * l * l, -6.0 * l, 4.0 * l * l],
        ];
        let sign = [1.0, slope_sign, 1.0, slope_sign];
        for r in 0..4 {
            for s in 0..4 {
                self.stiffness[(dofs[r], dofs[s])] += c * base[r][s] * sign[r] * sign[s];
            }
        }
    }
}

/// Nodes a column adds beside the deck's: its fixed base, the nodes between its elements
/// and, on a bearing, its own top.
fn column_nodes(c: &Column) -> usize {
    c.elements() + usize::from(c.bearing.is_some())
}

/// One column element between `lower` and `upper` (nodes), `l` long, along Z.
fn column_element(planes: &mut [Plane; 2], lower: usize, upper: usize, c: &Column, l: f64) {
    let (a, b) = (3 * lower, 3 * upper);
    let [inp, out] = planes;
    // Sway along X with θ_y (du_x/dz = θ_y), axial along Z; lateral sway with θ_x
    // (du_y/dz = −θ_x), torsion about Z.
    inp.bending([a, a + 2, b, b + 2], c.e_pa * c.i_y_m4, l, 1.0);
    inp.bar(a + 1, b + 1, c.e_pa * c.a_m2 / l);
    out.bending([a, a + 1, b, b + 1], c.e_pa * c.i_x_m4, l, -1.0);
    out.bar(a + 2, b + 2, c.g_pa * c.j_m4 / l);
}

/// Adds `mass` to a node's three translations and `rotary` (about X, Y, Z) to its
/// rotations.
fn lump(planes: &mut [Plane; 2], node: usize, mass: [f64; 3], rotary: [f64; 3]) {
    for (d, &(plane, local)) in DIRECTIONS.iter().enumerate() {
        planes[plane].mass[3 * node + local] += if d < 3 { mass[d] } else { rotary[d - 3] };
    }
}

/// A bearing's springs from the deck node `deck` to `base` (a column top), or to the
/// ground; and what it holds of the deck.
fn bearing(planes: &mut [Plane; 2], deck: usize, base: Option<usize>, b: &Bearing, x: f64) {
    let springs = b
        .stiffness_n_m
        .axes()
        .into_iter()
        .chain(b.rotational_stiffness_n_m_rad.axes());
    for (&(plane, local), k) in DIRECTIONS.iter().zip(springs) {
        let Some(k) = k else { continue };
        let p = &mut planes[plane];
        match base {
            Some(top) => p.bar(3 * deck + local, 3 * top + local, k),
            None => p.add(3 * deck + local, 3 * deck + local, k),
        }
        if k > 0.0 {
            p.holds.push((x, local));
        }
    }
}

/// A column under the deck node `deck`, its nodes from `first` on; returns its mass.
fn column(planes: &mut [Plane; 2], deck: usize, first: usize, c: &Column, x: f64) -> f64 {
    let elements = c.elements();
    let l = c.height_m / elements as f64;
    let base = first;
    for plane in planes.iter_mut() {
        for local in 0..3 {
            plane.restrained[3 * base + local] = true;
        }
    }
    let mut below = base;
    let mut next = first + 1;
    for k in 1..=elements {
        let node = if k == elements && c.bearing.is_none() {
            deck
        } else {
            next += 1;
            next - 1
        };
        column_element(planes, below, node, c, l);
        if elements == 1 {
            // The consistent-mass terms of the top node: Rayleigh's share of the
            // column's mass moving with it (13/35 in sway, 1/3 axially).
            let m = c.mass_kg_m * c.height_m;
            lump(
                planes,
                node,
                [13.0 / 35.0 * m, 13.0 / 35.0 * m, m / 3.0],
                [0.0; 3],
            );
        } else {
            // Lumped: each element's mass halved between its ends (the base's half
            // stands on the ground).
            let m = c.mass_kg_m * l * if k == elements { 0.5 } else { 1.0 };
            lump(planes, node, [m; 3], [0.0; 3]);
        }
        below = node;
    }
    let cap = c.lumped_mass_kg.unwrap_or(0.0);
    lump(
        planes,
        below,
        [cap; 3],
        c.rotary_inertia_kg_m2.unwrap_or([0.0; 3]),
    );
    match &c.bearing {
        Some(b) => bearing(planes, deck, Some(below), b, x),
        None => {
            for plane in planes.iter_mut() {
                plane.holds.extend((0..3).map(|local| (x, local)));
            }
        }
    }
    c.mass_kg_m * c.height_m + cap
}

/// Assembles deck elements between consecutive nodes, lumped masses and supports.
pub(super) fn assemble(spec: &ViaductSpec, chainage: &[f64], support_nodes: &[usize]) -> Structure {
    let n = chainage.len();
    let extra: usize = spec
        .supports
        .iter()
        .map(|s| match s {
            Support::Column(c) => column_nodes(c),
            _ => 0,
        })
        .sum();
    let mut planes = [
        Plane::new(
            n + extra,
            n,
            "in-plane (X, Z)",
            [Some(0), Some(2), None],
            ["X", "Z", "rotation about Y"],
        ),
        Plane::new(
            n + extra,
            n,
            "out-of-plane (Y, torsion)",
            [Some(1), None, None],
            ["Y", "torsion about the deck axis", "rotation about Z"],
        ),
    ];
    let s = &spec.section;
    let torsional_inertia = spec
        .torsional_inertia_kg_m
        .unwrap_or(spec.mass_kg_m * (s.i_y_m4 + s.i_z_m4) / s.a_m2);
    let mut total_mass_kg = 0.0;
    for (i, pair) in chainage.windows(2).enumerate() {
        let l = pair[1] - pair[0];
        let (a, b) = (3 * i, 3 * (i + 1));
        let [inp, out] = &mut planes;
        inp.bar(a, b, s.e_pa * s.a_m2 / l);
        inp.bending([a + 1, a + 2, b + 1, b + 2], s.e_pa * s.i_y_m4, l, -1.0);
        out.bending([a, a + 2, b, b + 2], s.e_pa * s.i_z_m4, l, 1.0);
        out.bar(a + 1, b + 1, s.g_pa * s.j_m4 / l);
        let half = spec.mass_kg_m * l / 2.0;
        for node in [a, b] {
            inp.mass[node] += half;
            inp.mass[node + 1] += half;
            out.mass[node] += half;
            out.mass[node + 1] += torsional_inertia * l / 2.0;
        }
        total_mass_kg += spec.mass_kg_m * l;
    }
    let mut next_node = n;
    for (support, &node) in spec.supports.iter().zip(support_nodes) {
        let at = 3 * node;
        let x = chainage[node];
        // An ideal restraint: held, and what it holds.
        let hold = |planes: &mut [Plane; 2], plane: usize, local: &[usize]| {
            for &d in local {
                planes[plane].restrained[at + d] = true;
                planes[plane].holds.push((x, d));
            }
        };
        match support {
            Support::Pinned { .. } => {
                hold(&mut planes, 0, &[0, 1]);
                hold(&mut planes, 1, &[0, 1]);
            }
            Support::Roller { .. } => {
                hold(&mut planes, 0, &[1]);
                hold(&mut planes, 1, &[0, 1]);
            }
            Support::Fixed { bearing: None } => {
                hold(&mut planes, 0, &[0, 1, 2]);
                hold(&mut planes, 1, &[0, 1, 2]);
            }
            Support::Fixed { bearing: Some(b) } => bearing(&mut planes, node, None, b, x),
            Support::Springs {
                k_n_m,
                k_rot_n_m_rad,
            } => {
                let springs = k_n_m.iter().chain(k_rot_n_m_rad);
                for (&(plane, local), &k) in DIRECTIONS.iter().zip(springs) {
                    planes[plane].add(at + local, at + local, k);
                    if k > 0.0 {
                        planes[plane].holds.push((x, local));
                    }
                }
            }
            Support::Column(c) => {
                total_mass_kg += column(&mut planes, node, next_node, c, x);
                next_node += column_nodes(c);
            }
        }
    }
    let mut moving_mass_kg = [0.0; 3];
    let mut dofs = 0;
    for plane in &planes {
        for (g, &held) in plane.restrained.iter().enumerate() {
            if held {
                continue;
            }
            dofs += 1;
            if let Some(d) = plane.translation[g % 3] {
                moving_mass_kg[d] += plane.mass[g];
            }
        }
    }
    Structure {
        planes,
        dofs,
        total_mass_kg,
        moving_mass_kg,
    }
}
