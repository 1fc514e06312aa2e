//! Whether the supports leave the deck a rigid-body motion, decided from the geometry of
//! what they hold, not from the eigenvalues.
//!
//! A zero-energy motion of the assembled structure moves the continuous deck rigidly
//! (its beam elements resist every deformation) and leaves every column node at rest
//! (a column is a beam fixed at its base). So the structure is a mechanism exactly when
//! a rigid motion of the deck leaves every held degree of freedom at rest. That is a rank
//! test on a few rows, one per held direction, with rotations scaled by the deck's
//! length: it depends on where the supports are, not on how stiff anything is or how
//! finely the deck is cut. The eigenvalues cannot tell: a mechanism's is round-off of
//! the largest, and a well-held deck with one short span has true eigenvalues below
//! 1e-12 of its largest (its short elements raise the largest).

use nalgebra::{Matrix3, RowVector3, SymmetricEigen};

use super::assembly::Plane;

/// Below this share of the rows' norm a combination of rigid motions is left free:
/// exact rank deficiency is round-off (1e-16); the least genuinely held combination on
/// the longest deck the mesh limit allows with its shortest span is about 1e-11.
const FREE: f64 = 1e-13;

/// The label of the rigid-body motion the supports leave free in `plane`, if any, on a
/// deck `length_m` long.
pub(super) fn free_motion(plane: &Plane, length_m: f64) -> Option<&'static str> {
    let scale = length_m.max(f64::MIN_POSITIVE);
    let mut normal = Matrix3::zeros();
    for &(x, local) in &plane.holds {
        // The held degree of freedom as a function of the deck's rigid motion: the two
        // translations (X and Z in-plane, Y and torsion out of plane) and the rotation in
        // the plane times the length (θ_y: u_z = −θ x; θ_z: u_y = +θ x).
        let lever = x / scale;
        let row = match (plane.translation[0], local) {
            (_, 2) => RowVector3::new(0.0, 0.0, 1.0),
            (Some(0), 0) => RowVector3::new(1.0, 0.0, 0.0),
            (Some(0), _) => RowVector3::new(0.0, 1.0, -lever),
            (_, 0) => RowVector3::new(1.0, 0.0, lever),
            _ => RowVector3::new(0.0, 1.0, 0.0),
        };
        let row = row / row.norm();
        normal += row.transpose() * row;
    }
    let eigen = SymmetricEigen::new(normal);
    let (smallest, value) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    if *value > FREE * plane.holds.len().max(1) as f64 {
        return None;
    }
    let v = eigen.eigenvectors.column(smallest);
    let dominant = (0..3).max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))?;
    Some(plane.labels[dominant])
}
