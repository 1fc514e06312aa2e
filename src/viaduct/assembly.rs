//! Element matrices and their assembly into the two plane problems.
//!
//! Each node has three degrees of freedom in each problem:
//! in-plane `[u_x, u_z, θ_y]`, out-of-plane `[u_y, θ_x, θ_z]`. Rotations follow the right
//! hand: along the deck (X) the slopes are du_y/dx = θ_z and du_z/dx = −θ_y; up a
//! column (Z) they are du_x/dz = θ_y and du_y/dz = −θ_x.

use nalgebra::DMatrix;

use super::{Support, ViaductSpec};

/// One of the two decoupled problems.
pub(super) struct Plane {
    /// `in-plane (X, Z)` or `out-of-plane (Y, torsion)`, for messages.
    pub name: &'static str,
    /// Stiffness, 3 per node, node-major.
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

impl Plane {
    fn new(
        nodes: usize,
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

/// Assembles deck elements between consecutive nodes, lumped masses and supports.
pub(super) fn assemble(spec: &ViaductSpec, chainage: &[f64], support_nodes: &[usize]) -> Structure {
    let n = chainage.len();
    let mut planes = [
        Plane::new(
            n,
            "in-plane (X, Z)",
            [Some(0), Some(2), None],
            ["X", "Z", "rotation about Y"],
        ),
        Plane::new(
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
    for (support, &node) in spec.supports.iter().zip(support_nodes) {
        let at = 3 * node;
        let [inp, out] = &mut planes;
        let hold = |plane: &mut Plane, local: &[usize]| {
            for &d in local {
                plane.restrained[at + d] = true;
            }
        };
        match support {
            Support::Pinned => {
                hold(inp, &[0, 1]);
                hold(out, &[0, 1]);
            }
            Support::Roller => {
                hold(inp, &[1]);
                hold(out, &[0, 1]);
            }
            Support::Fixed => {
                hold(inp, &[0, 1, 2]);
                hold(out, &[0, 1, 2]);
            }
            Support::Springs {
                k_n_m,
                k_rot_n_m_rad,
            } => {
                inp.add(at, at, k_n_m[0]);
                inp.add(at + 1, at + 1, k_n_m[2]);
                inp.add(at + 2, at + 2, k_rot_n_m_rad[1]);
                out.add(at, at, k_n_m[1]);
                out.add(at + 1, at + 1, k_rot_n_m_rad[0]);
                out.add(at + 2, at + 2, k_rot_n_m_rad[2]);
            }
            Support::Column(c) => {
                let h = c.height_m;
                // The top block of a fixed-base column element: sway along X with θ_y
                // (du_x/dz = θ_y), lateral sway with θ_x (du_y/dz = −θ_x).
                let (eiy, eix) = (c.e_pa * c.i_y_m4, c.e_pa * c.i_x_m4);
                inp.add(at, at, 12.0 * eiy / h.powi(3));
                inp.add(at, at + 2, -6.0 * eiy / h.powi(2));
                inp.add(at + 2, at + 2, 4.0 * eiy / h);
                inp.add(at + 1, at + 1, c.e_pa * c.a_m2 / h);
                out.add(at, at, 12.0 * eix / h.powi(3));
                out.add(at, at + 1, 6.0 * eix / h.powi(2));
                out.add(at + 1, at + 1, 4.0 * eix / h);
                out.add(at + 2, at + 2, c.g_pa * c.j_m4 / h);
                // The consistent-mass terms of the top node: Rayleigh's share of the
                // column's mass moving with the deck (13/35 in sway, 1/3 axially).
                let column_mass = c.mass_kg_m * h;
                inp.mass[at] += 13.0 / 35.0 * column_mass;
                inp.mass[at + 1] += column_mass / 3.0;
                out.mass[at] += 13.0 / 35.0 * column_mass;
                total_mass_kg += column_mass;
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
