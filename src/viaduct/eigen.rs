//! One plane problem's modes: static condensation of the massless rotations, then the
//! symmetric eigen-solution of M^-½ K M^-½.

use nalgebra::{DMatrix, SymmetricEigen};

use super::assembly::Plane;
use super::{invalid, ViaductError};

/// A mode of one plane problem, mass-normalised.
pub(super) struct PlaneMode {
    /// Circular frequency [rad/s].
    pub omega_rad_s: f64,
    /// Γ = φᵀ M ι for X, Y, Z [kg^½].
    pub participation: [f64; 3],
    /// Translations at the deck nodes in X, Y, Z [kg^-½].
    pub shape: [Vec<f64>; 3],
}

/// At or below this fraction of the largest eigenvalue, an eigenvalue is round-off
/// (about n·ε of the largest) and its mode cannot be computed in double precision. The
/// supports hold the deck ([`super::rigid`] has said so), so only a support far softer
/// than the deck elements beside it gets here.
const UNRESOLVED: f64 = 1e-14;

/// A unit eigenvector with less than this share of its square on translations moves no
/// deck node.
const NO_TRANSLATION: f64 = 1e-12;

/// The plane's modes that move the deck, in increasing frequency, and the size of its
/// eigenproblem (its degrees of freedom with mass).
pub(super) fn solve(plane: &Plane) -> Result<(Vec<PlaneMode>, usize), ViaductError> {
    let free = (0..plane.mass.len()).filter(|&g| !plane.restrained[g]);
    let (massed, massless): (Vec<usize>, Vec<usize>) = free.partition(|&g| plane.mass[g] > 0.0);
    if massed.is_empty() {
        return Ok((Vec::new(), 0));
    }
    if plane
        .stiffness
        .iter()
        .chain(&plane.mass)
        .any(|x| !x.is_finite())
    {
        return Err(overflow(plane));
    }
    let k = &plane.stiffness;
    let block = |rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |r, c| k[(rows[r], cols[c])])
    };
    let mut condensed = block(&massed, &massed);
    if !massless.is_empty() {
        // Massless rotations follow the translations statically: K̂ = K_mm − K_m0 K_00⁻¹ K_0m.
        let k00 = block(&massless, &massless);
        let Some(cholesky) = k00.cholesky() else {
            return Err(rigid(plane, plane.labels[massless[0] % 3]));
        };
        let k0m = block(&massless, &massed);
        let follow = cholesky.solve(&k0m);
        condensed -= k0m.transpose() * follow;
    }
    let scale: Vec<f64> = massed
        .iter()
        .map(|&g| plane.mass[g].sqrt().recip())
        .collect();
    let a = DMatrix::from_fn(massed.len(), massed.len(), |r, c| {
        0.5 * (condensed[(r, c)] + condensed[(c, r)]) * scale[r] * scale[c]
    });
    if a.iter().any(|x| !x.is_finite()) {
        return Err(overflow(plane));
    }
    let eigen = SymmetricEigen::new(a);
    let largest = eigen.eigenvalues.amax();
    if !largest.is_finite() {
        return Err(overflow(plane));
    }
    let deck = plane.deck_nodes;
    let mut modes = Vec::with_capacity(massed.len());
    for (i, &lambda) in eigen.eigenvalues.iter().enumerate() {
        let v = eigen.eigenvectors.column(i);
        if lambda.is_nan() || lambda <= UNRESOLVED * largest {
            let dominant = (0..massed.len())
                .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
                .map_or(0, |r| massed[r]);
            return Err(unresolved(plane, plane.labels[dominant % 3]));
        }
        // Modes that move no deck node (pure torsion of a deck held at its supports, a
        // pier swaying under a bearing free in that direction): a vehicle on the deck
        // axis cannot feel them, and the modal model carries deck translations only.
        let translating: f64 = massed
            .iter()
            .enumerate()
            .filter(|(_, &g)| g / 3 < deck && plane.translation[g % 3].is_some())
            .map(|(r, _)| v[r] * v[r])
            .sum();
        if translating < NO_TRANSLATION {
            continue;
        }
        let mut shape: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; deck]);
        let mut participation = [0.0; 3];
        for (r, &g) in massed.iter().enumerate() {
            if let Some(d) = plane.translation[g % 3] {
                let phi = v[r] * scale[r];
                if g / 3 < deck {
                    shape[d][g / 3] = phi;
                }
                participation[d] += plane.mass[g] * phi;
            }
        }
        // A mode's sign is arbitrary: make its largest translation positive, so that
        // the same viaduct gives the same shapes everywhere.
        let peak = shape
            .iter()
            .flatten()
            .copied()
            .max_by(|a, b| a.abs().total_cmp(&b.abs()))
            .unwrap_or(0.0);
        if peak < 0.0 {
            shape.iter_mut().flatten().for_each(|x| *x = -*x);
            participation.iter_mut().for_each(|p| *p = -*p);
        }
        modes.push(PlaneMode {
            omega_rad_s: lambda.sqrt(),
            participation,
            shape,
        });
    }
    modes.sort_by(|a, b| a.omega_rad_s.total_cmp(&b.omega_rad_s));
    Ok((modes, massed.len()))
}

/// The supports leave `motion` free.
pub(super) fn rigid(plane: &Plane, motion: &str) -> ViaductError {
    invalid(
        "supports",
        format!(
            "the supports leave the deck free to move as a rigid body ({motion}, {} problem): \
             hold it at one support at least (pinned, fixed, a column, or a spring in that direction)",
            plane.name
        ),
    )
}

/// The supports hold the deck in `motion`, but so softly beside the deck's elements
/// that the mode is below double precision.
fn unresolved(plane: &Plane, motion: &str) -> ViaductError {
    invalid(
        "supports",
        format!(
            "the supports hold the deck in {motion} ({} problem) too softly beside its \
             elements' stiffness for the mode to be computed in double precision: give a \
             stiffer spring or bearing in that direction, or a larger node_spacing_m",
            plane.name
        ),
    )
}

/// Numbers so large or small that the matrices leave f64 (E of 1e308, a mass of 1e-300
/// kg/m): almost always values in the wrong units.
fn overflow(plane: &Plane) -> ViaductError {
    invalid(
        "section",
        format!(
            "the {} stiffness or mass-scaled stiffness is not a finite number (overflow): give \
             section, mass_kg_m, lengths and stiffnesses in SI units (Pa, m², m⁴, kg/m, m, N/m)",
            plane.name
        ),
    )
}
