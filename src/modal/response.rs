//! The deck's absolute accelerations by modal superposition: every mode integrated on the
//! output time grid, the modal accelerations combined with the shapes in one matrix
//! product per direction.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::{invalid, ModalError, ModalModel};
use crate::input::bridge::{AccelReference, DeckRecording};
use crate::measures::spectra::NigamJennings;

/// How each modal equation is integrated in time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Exact for ground motion linear between samples (Nigam–Jennings): the response of
    /// the model itself, at any time step, for any mode however stiff.
    #[default]
    Exact,
    /// Newmark's average acceleration (γ = ½, β = ¼) with zero initial acceleration:
    /// what OpenSees and most FE programs step with, to reproduce their time histories
    /// (it lengthens the periods of modes with ω·dt not small).
    NewmarkAverage,
}

/// How much Newmark's average acceleration at step `dt_s` lengthens an undamped period
/// `period_s`, as a fraction: T̄/T − 1, from tan(ω̄·dt/2) = ω·dt/2.
pub fn newmark_period_elongation(period_s: f64, dt_s: f64) -> f64 {
    let half = std::f64::consts::PI * dt_s / period_s;
    half / half.atan() - 1.0
}

/// Which integrator was used and why, with what Newmark at this step does to the
/// longest and the shortest period used (docs/model.md, "Integrators").
fn integrator_note(integrator: Integrator, modes: &[super::Mode], dt_s: f64) -> String {
    let periods = modes.iter().map(|m| m.period_s);
    let longest = periods.clone().fold(0.0, f64::max);
    let shortest = periods.fold(f64::INFINITY, f64::min);
    let elongation = format!(
        "Newmark's average acceleration at {dt_s} s lengthens the periods by {:.2} % ({longest:.3} s) to {:.2} % ({shortest:.4} s), which drifts the phase by that share of a cycle per cycle",
        100.0 * newmark_period_elongation(longest, dt_s),
        100.0 * newmark_period_elongation(shortest, dt_s),
    );
    match integrator {
        Integrator::Exact => format!(
            "integrated exactly for ground motion linear between samples (the model's own response at any step); {elongation}: to reproduce an FE program's time history at that step, ask for newmark_average"
        ),
        Integrator::NewmarkAverage => format!(
            "integrated by Newmark's average acceleration, to reproduce an FE program's time history at this step; {elongation}: for the model's own response, ask for exact"
        ),
    }
}

/// What to compute.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModalOptions {
    /// Output time step [s] (default: the ground motion's).
    pub dt_s: Option<f64>,
    /// Length of the response [s] (default: the ground motion's); after the record
    /// ends the ground is at rest and the bridge vibrates freely.
    pub duration_s: Option<f64>,
    /// Use the first this many modes (default: all).
    pub modes: Option<usize>,
    /// Time integration of the modes.
    #[serde(default)]
    pub integrator: Integrator,
}

/// Ground acceleration at `t` [m/s²]: linear between samples, zero after the record.
fn ground_at(series: &[f64], dt_s: f64, t: f64) -> f64 {
    let x = t / dt_s;
    let k = x.floor();
    let i = k as usize;
    if x < 0.0 || i + 1 > series.len() {
        return 0.0;
    }
    if i + 1 == series.len() {
        // The last sample itself (t at the record's end, to rounding).
        return if x - k < 1e-9 { series[i] } else { 0.0 };
    }
    let f = x - k;
    series[i] * (1.0 - f) + series[i + 1] * f
}

/// The most modal accelerations (steps x modes) one computation holds: 400 MB, 35 times
/// the paper's bridge (3 601 steps x 400 modes) and what keeps a request for a long, fine
/// response with many modes from exhausting memory.
pub const MAX_MODAL_VALUES: usize = 50_000_000;

/// The absolute accelerations of `model`'s deck nodes under the uniform ground motion
/// `ground` (X, Y, Z [m/s²], sampled every `ground_dt_s` from t = 0), as a deck response
/// like an uploaded one (from t = 0, every `options.dt_s`).
///
/// # Errors
///
/// [`ModalError::Invalid`] for an invalid model (see [`ModalModel::validate`]), ground
/// components of different lengths or with a non-finite sample, a non-positive time
/// step or duration, more than [`MAX_MODAL_VALUES`] modal values (steps x modes) or more
/// than 10⁸ output values (steps x nodes x 3) asked for.
pub fn deck_response(
    model: &ModalModel,
    ground_dt_s: f64,
    ground: [&[f64]; 3],
    options: &ModalOptions,
) -> Result<DeckRecording, ModalError> {
    model.validate_modes(options.modes)?;
    if !(ground_dt_s.is_finite() && ground_dt_s > 0.0) {
        return Err(invalid(
            "ground.dt_s",
            format!("{ground_dt_s}: give a positive time step"),
        ));
    }
    let samples = ground[0].len();
    if samples < 2 {
        return Err(invalid("ground", "fewer than 2 samples"));
    }
    for (d, axis) in ["x", "y", "z"].iter().enumerate() {
        if ground[d].len() != samples {
            return Err(invalid(
                format!("ground.{axis}"),
                format!("{} samples, ground.x has {samples}", ground[d].len()),
            ));
        }
        if let Some(k) = ground[d].iter().position(|a| !a.is_finite()) {
            return Err(invalid(
                format!("ground.{axis}"),
                format!("sample {k} is not a finite number"),
            ));
        }
    }
    let dt = options.dt_s.unwrap_or(ground_dt_s);
    let duration = options
        .duration_s
        .unwrap_or((samples - 1) as f64 * ground_dt_s);
    if !(dt.is_finite() && dt > 0.0) {
        return Err(invalid("dt_s", format!("{dt}: give a positive time step")));
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err(invalid(
            "duration_s",
            format!("{duration}: give a positive duration"),
        ));
    }
    // `as` saturates; the + 1 must too (a step of 1e-300 s is refused below, not wrapped to 0).
    let steps = ((duration / dt + 1e-9).floor() as usize).saturating_add(1);
    let n_nodes = model.nodes.len();
    let n_modes = options
        .modes
        .unwrap_or(model.modes.len())
        .min(model.modes.len());
    if n_modes == 0 {
        return Err(invalid("modes", "use at least one mode"));
    }
    if steps.saturating_mul(n_modes) > MAX_MODAL_VALUES {
        return Err(invalid(
            "modes",
            format!("{steps} steps x {n_modes} modes is more than {MAX_MODAL_VALUES} modal values (the working memory): use fewer modes, a shorter response or a coarser dt_s"),
        ));
    }
    if steps.saturating_mul(n_nodes).saturating_mul(3) > 100_000_000 {
        return Err(invalid(
            "duration_s",
            format!("{steps} steps x {n_nodes} nodes x 3 directions is more than 10^8 values: shorten the response or coarsen dt_s"),
        ));
    }

    // The ground on the output grid (exact for a record linear between its samples).
    let ag: [Vec<f64>; 3] = std::array::from_fn(|d| {
        (0..steps)
            .map(|k| ground_at(ground[d], ground_dt_s, k as f64 * dt))
            .collect()
    });

    // Modal accelerations q_n''(t_k), steps x modes; the shapes, modes x nodes, per
    // direction (unit modal mass).
    let mut qdd = DMatrix::<f64>::zeros(steps, n_modes);
    let mut shapes: [DMatrix<f64>; 3] = std::array::from_fn(|_| DMatrix::zeros(n_modes, n_nodes));
    let mut load = vec![0.0; steps];
    for (n, mode) in model.modes.iter().take(n_modes).enumerate() {
        let (scale, gamma) = ModalModel::normalised(mode);
        for (matrix, shape) in shapes.iter_mut().zip(&mode.shape) {
            for (j, v) in shape.iter().enumerate() {
                matrix[(n, j)] = v * scale;
            }
        }
        for (k, p) in load.iter_mut().enumerate() {
            *p = gamma[0] * ag[0][k] + gamma[1] * ag[1][k] + gamma[2] * ag[2][k];
        }
        let mut column = qdd.column_mut(n);
        integrate(
            mode.period_s,
            mode.damping_ratio,
            dt,
            &load,
            options.integrator,
            column.as_mut_slice(),
        );
    }

    let mut accel: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::new());
    for d in 0..3 {
        // Column-major steps x nodes: element (k, j) at j * steps + k.
        let relative = &qdd * &shapes[d];
        let mut rows = vec![0.0; steps * n_nodes];
        for j in 0..n_nodes {
            let column = relative.column(j);
            for k in 0..steps {
                rows[k * n_nodes + j] = column[k] + ag[d][k];
            }
        }
        accel[d] = rows;
    }

    let excited: [bool; 3] = std::array::from_fn(|d| ground[d].iter().any(|a| *a != 0.0));
    let mut notes = vec![format!(
        "computed by modal superposition of {n_modes} of {} modes, dt {dt} s, {steps} steps; {}",
        model.modes.len(),
        integrator_note(options.integrator, &model.modes[..n_modes], dt)
    )];
    if let Some(share) = model.effective_mass_share(Some(n_modes)) {
        notes.push(format!(
            "effective mass of the modes used: X {:.1} %, Y {:.1} %, Z {:.1} % of the {}",
            100.0 * share[0],
            100.0 * share[1],
            100.0 * share[2],
            if model.moving_mass_kg.is_some() {
                "mass free to move"
            } else {
                "total"
            }
        ));
    }
    notes.extend(model.warnings(Some(n_modes), excited));
    Ok(DeckRecording {
        nodes: model.nodes.clone(),
        dt_s: dt,
        n_steps: steps,
        start_time_s: 0.0,
        accel_m_s2: accel,
        missing: Vec::new(),
        accel_rx_rad_s2: None,
        reference: AccelReference::Absolute,
        notes,
    })
}

/// q'' of one mode under the modal load `p` (q'' + 2ζωq' + ω²q = −p), from rest.
fn integrate(
    period_s: f64,
    zeta: f64,
    dt: f64,
    p: &[f64],
    integrator: Integrator,
    qdd: &mut [f64],
) {
    let w = std::f64::consts::TAU / period_s;
    let (c, k) = (2.0 * zeta * w, w * w);
    match integrator {
        Integrator::Exact => {
            let nj = NigamJennings::new(period_s, zeta, dt);
            let (mut u, mut v) = (0.0, 0.0);
            qdd[0] = -p[0];
            for i in 1..p.len() {
                (u, v) = nj.step(u, v, p[i - 1], p[i]);
                qdd[i] = -p[i] - c * v - k * u;
            }
        }
        Integrator::NewmarkAverage => {
            let (mut u, mut v, mut a) = (0.0, 0.0, 0.0);
            qdd[0] = 0.0;
            let denominator = 1.0 + c * dt / 2.0 + k * dt * dt / 4.0;
            for i in 1..p.len() {
                let a1 = (-p[i] - c * (v + dt / 2.0 * a) - k * (u + dt * v + dt * dt / 4.0 * a))
                    / denominator;
                u += dt * v + dt * dt / 4.0 * (a + a1);
                v += dt / 2.0 * (a + a1);
                a = a1;
                qdd[i] = a;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::bridge::DeckNode;
    use crate::modal::Mode;
    use nalgebra::{DMatrix, DVector, SymmetricEigen};

    /// A lateral shear chain of `n` lumped masses on springs (the first tied to the
    /// ground), with Rayleigh damping: its modes from the symmetric eigen-solution.
    fn chain(n: usize) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, ModalModel) {
        chain_damped(n, 0.3, 0.002)
    }

    /// [`chain`] with Rayleigh damping C = a_m M + b_k K.
    fn chain_damped(
        n: usize,
        a_m: f64,
        b_k: f64,
    ) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, ModalModel) {
        let mass = |i: usize| 1.0e5 * (1.0 + 0.1 * i as f64);
        let spring = |i: usize| 4.0e8 * (1.0 + 0.05 * i as f64);
        let m = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| mass(i)));
        let mut kk = DMatrix::zeros(n, n);
        for i in 0..n {
            kk[(i, i)] += spring(i);
            if i + 1 < n {
                kk[(i, i)] += spring(i + 1);
                kk[(i, i + 1)] -= spring(i + 1);
                kk[(i + 1, i)] -= spring(i + 1);
            }
        }
        // M^-1/2 K M^-1/2 is symmetric: its eigenvectors give mass-normalised shapes.
        let m_half_inv = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 1.0 / mass(i).sqrt()));
        let eigen = SymmetricEigen::new(&m_half_inv * &kk * &m_half_inv);
        let c = &m * a_m + &kk * b_k;
        let ones = DVector::from_element(n, 1.0);
        let modes = (0..n)
            .map(|i| {
                let w = eigen.eigenvalues[i].sqrt();
                let phi = &m_half_inv * eigen.eigenvectors.column(i);
                let gamma = (phi.transpose() * &m * &ones)[0];
                Mode {
                    period_s: std::f64::consts::TAU / w,
                    damping_ratio: a_m / (2.0 * w) + b_k * w / 2.0,
                    participation: [0.0, gamma, 0.0],
                    shape: [vec![0.0; n], phi.iter().copied().collect(), vec![0.0; n]],
                    modal_mass_kg: None,
                }
            })
            .collect();
        let nodes = (0..n)
            .map(|i| DeckNode {
                id: format!("{}", i + 1),
                chainage_m: 10.0 * i as f64,
            })
            .collect();
        let total = (0..n).map(mass).sum();
        (
            m,
            kk,
            c,
            ModalModel {
                nodes,
                modes,
                total_mass_kg: Some(total),
                moving_mass_kg: None,
            },
        )
    }

    fn record(samples: usize, dt: f64) -> Vec<f64> {
        (0..samples)
            .map(|k| {
                let t = k as f64 * dt;
                2.0 * (t / 1.5).min(1.0) * ((7.0 * t).sin() + 0.6 * (23.0 * t + 1.0).sin())
            })
            .collect()
    }

    /// The modal response equals a direct time-history solution of M u'' + C u' + K u =
    /// −M ι a_g (Newmark average acceleration at a step 50 times finer, whose error is
    /// ~(ω dt)²/12 of the highest mode's ≈ 1e-4) to within 1e-3 of the peak.
    #[test]
    fn modal_superposition_matches_a_direct_time_history_of_the_same_model() {
        matches_direct_time_history(chain(12));
    }

    /// Stiffness-proportional damping strong enough that the high modes are overdamped
    /// (ζ up to 1.4, as an ordinary Rayleigh-damped FE model's modes above ~100 Hz are):
    /// the exact step of those modes, against the same direct time history.
    #[test]
    fn overdamped_modes_of_rayleigh_damping_match_a_direct_time_history() {
        let (m, kk, c, model) = chain_damped(12, 0.3, 0.02);
        let overdamped = model.modes.iter().filter(|m| m.damping_ratio > 1.0).count();
        assert!(
            (3..12).contains(&overdamped),
            "{overdamped} overdamped modes: the test must mix both kinds"
        );
        matches_direct_time_history((m, kk, c, model));
    }

    /// Only the modes used are checked: mode 4's bad period does not stop a response of
    /// the first 3, and is named once it is used.
    #[test]
    fn only_the_modes_used_are_validated() {
        let (_, _, _, mut model) = chain(6);
        model.modes[3].period_s = f64::NAN;
        let ag = record(101, 0.01);
        let zero = vec![0.0; ag.len()];
        let options = |modes| ModalOptions {
            modes: Some(modes),
            ..Default::default()
        };
        assert!(deck_response(&model, 0.01, [&zero, &ag, &zero], &options(3)).is_ok());
        let e = deck_response(&model, 0.01, [&zero, &ag, &zero], &options(4))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("mode 4: period_s"), "{e}");
    }

    fn matches_direct_time_history(
        (m, kk, c, model): (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, ModalModel),
    ) {
        let n = model.nodes.len();
        let dt = 0.01;
        let ag = record(801, dt);
        let zero = vec![0.0; ag.len()];
        let modal =
            deck_response(&model, dt, [&zero, &ag, &zero], &ModalOptions::default()).unwrap();

        let fine = 50;
        let h = dt / fine as f64;
        let k_eff = &kk + &c * (2.0 / h) + &m * (4.0 / (h * h));
        let lu = k_eff.lu();
        let ones = DVector::from_element(n, 1.0);
        let (mut u, mut v, mut a) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(n));
        let mut worst: f64 = 0.0;
        let mut peak: f64 = 0.0;
        let a0 = -(&m * &ones) * ag[0];
        a = m
            .clone()
            .lu()
            .solve(&(a0 - &c * &v - &kk * &u))
            .unwrap_or(a);
        for step in 1..ag.len() {
            for sub in 1..=fine {
                let t_frac = sub as f64 / fine as f64;
                let g = ag[step - 1] * (1.0 - t_frac) + ag[step] * t_frac;
                let f = -(&m * &ones) * g
                    + &m * (&u * (4.0 / (h * h)) + &v * (4.0 / h) + &a)
                    + &c * (&u * (2.0 / h) + &v);
                let u1 = lu.solve(&f).unwrap();
                let v1 = (&u1 - &u) * (2.0 / h) - &v;
                let a1 = (&u1 - &u) * (4.0 / (h * h)) - &v * (4.0 / h) - &a;
                (u, v, a) = (u1, v1, a1);
            }
            for j in 0..n {
                let direct = a[j] + ag[step];
                let by_modes = modal.accel(1, step, j);
                peak = peak.max(direct.abs());
                worst = worst.max((direct - by_modes).abs());
            }
        }
        assert!(
            worst < 1e-3 * peak,
            "largest difference {worst} of a peak {peak}"
        );
        // No motion where there is no ground motion.
        assert!(modal.accel_m_s2[0]
            .iter()
            .chain(&modal.accel_m_s2[2])
            .all(|a| *a == 0.0));
    }

    /// Requests that would exhaust memory are refused before anything is allocated:
    /// modal values (steps x modes) and output values (steps x nodes x 3).
    #[test]
    fn responses_too_large_to_hold_are_refused_up_front() {
        let (_, _, _, model) = chain(12);
        let ag = record(101, 0.01);
        let zero = vec![0.0; ag.len()];
        let ask = |dt_s: f64, duration_s: f64| {
            let options = ModalOptions {
                dt_s: Some(dt_s),
                duration_s: Some(duration_s),
                ..Default::default()
            };
            deck_response(&model, 0.01, [&zero, &ag, &zero], &options)
                .unwrap_err()
                .to_string()
        };
        // 12 modes x 5e6 steps = 6e7 modal values.
        let e = ask(1e-4, 500.0);
        assert!(
            e.contains("12 modes is more than 50000000 modal values"),
            "{e}"
        );
        // A step of 1e-300 s: the counts saturate instead of wrapping.
        let e = ask(1e-300, 1.0);
        assert!(e.contains("modal values"), "{e}");
    }

    /// All modes of a model hold all its mass; a truncated set is flagged.
    #[test]
    fn missing_effective_mass_is_reported() {
        let (_, _, _, model) = chain(8);
        let share = model.effective_mass_share(None).unwrap();
        assert!((share[1] - 1.0).abs() < 1e-9, "{share:?}");
        assert!(model
            .warnings(None, [true; 3])
            .iter()
            .all(|w| !w.contains(" Y:")));
        let one = model.effective_mass_share(Some(1)).unwrap()[1];
        assert!(one < 0.9);
        let warnings = model.warnings(Some(1), [false, true, false]);
        assert!(
            warnings.iter().any(|w| w.contains("effective mass in Y")),
            "{warnings:?}"
        );
        let dt = 0.01;
        let ag = record(101, dt);
        let zero = vec![0.0; ag.len()];
        let options = ModalOptions {
            modes: Some(1),
            ..Default::default()
        };
        let out = deck_response(&model, dt, [&zero, &ag, &zero], &options).unwrap();
        assert!(
            out.notes.iter().any(|n| n.contains("effective mass in Y")),
            "{:?}",
            out.notes
        );
    }

    /// A model given with unnormalised shapes and modal masses gives the same response.
    #[test]
    fn shapes_with_modal_masses_equal_mass_normalised_ones() {
        let (_, _, _, model) = chain(6);
        let mut scaled = model.clone();
        for mode in &mut scaled.modes {
            let s = 37.0_f64;
            mode.shape.iter_mut().flatten().for_each(|v| *v *= s);
            mode.participation.iter_mut().for_each(|g| *g *= s);
            mode.modal_mass_kg = Some(s * s);
        }
        let dt = 0.02;
        let ag = record(301, dt);
        let zero = vec![0.0; ag.len()];
        let a = deck_response(&model, dt, [&zero, &ag, &zero], &ModalOptions::default()).unwrap();
        let b = deck_response(&scaled, dt, [&zero, &ag, &zero], &ModalOptions::default()).unwrap();
        for (x, y) in a.accel_m_s2[1].iter().zip(&b.accel_m_s2[1]) {
            assert!((x - y).abs() <= 1e-9 * (1.0 + x.abs()), "{x} {y}");
        }
    }

    #[test]
    fn bad_models_and_records_are_named() {
        let (_, _, _, mut model) = chain(4);
        model.modes[2].damping_ratio = -0.1;
        let e = model.validate().unwrap_err().to_string();
        assert!(e.starts_with("mode 3: damping_ratio"), "{e}");
        let (_, _, _, mut model) = chain(4);
        model.modes[0].shape[1].pop();
        let e = model.validate().unwrap_err().to_string();
        assert!(
            e.contains("mode 1: shape_y: 3 values for 4 deck nodes"),
            "{e}"
        );
        let (_, _, _, model) = chain(4);
        let (zero, nan) = ([0.0; 3], [0.0, f64::NAN, 0.0]);
        let e = deck_response(
            &model,
            0.01,
            [&zero, &zero[..2], &zero],
            &ModalOptions::default(),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(e, "ground.y: 2 samples, ground.x has 3");
        let e = deck_response(&model, 0.01, [&zero, &zero, &nan], &ModalOptions::default())
            .unwrap_err()
            .to_string();
        assert_eq!(e, "ground.z: sample 1 is not a finite number");
    }

    /// The period lengthening of Newmark's average acceleration against a free
    /// vibration stepped by the method itself (an independent count of zero crossings):
    /// the formula of the notes, 1.44 % for the 6.65 Hz mode at the 0.01 s step of the
    /// case issue 17 reports, 3.2 % at dt = T/10 (Chopra's Fig. 5.5.2 reads about 3 %).
    #[test]
    fn newmarks_period_lengthening_is_what_the_notes_say() {
        for (period_s, dt_s) in [(1.0 / 6.65, 0.01), (1.0, 0.1), (2.0, 0.01)] {
            let omega2 = (std::f64::consts::TAU / period_s).powi(2);
            let (mut u, mut v, mut a) = (1.0_f64, 0.0_f64, -omega2);
            let (mut crossings, mut first, mut last, mut t) = (0, 0.0, 0.0, 0.0);
            while crossings < 401 {
                // Average acceleration: u' = u + dt v + dt²/4 (a + a').
                let a_next = -omega2 * (u + dt_s * v + dt_s * dt_s / 4.0 * a)
                    / (1.0 + omega2 * dt_s * dt_s / 4.0);
                let u_next = u + dt_s * v + dt_s * dt_s / 4.0 * (a + a_next);
                let v_next = v + dt_s / 2.0 * (a + a_next);
                if u > 0.0 && u_next <= 0.0 {
                    let at = t + dt_s * u / (u - u_next);
                    if crossings == 0 {
                        first = at;
                    }
                    last = at;
                    crossings += 1;
                }
                (u, v, a, t) = (u_next, v_next, a_next, t + dt_s);
            }
            let measured = (last - first) / 400.0 / period_s - 1.0;
            let formula = newmark_period_elongation(period_s, dt_s);
            assert!(
                (measured - formula).abs() < 1e-4 * formula.max(1e-3),
                "{period_s} s at {dt_s} s: {measured} vs {formula}"
            );
        }
        assert!((newmark_period_elongation(1.0 / 6.65, 0.01) - 0.014383).abs() < 1e-6);
        // The note of a response says which integrator and why, with these numbers.
        let mode = |period_s: f64| crate::modal::Mode {
            period_s,
            damping_ratio: 0.02,
            participation: [0.0; 3],
            shape: [vec![], vec![], vec![]],
            modal_mass_kg: None,
        };
        let modes = [mode(1.0), mode(1.0 / 6.65)];
        let exact = integrator_note(Integrator::Exact, &modes, 0.01);
        assert!(
            exact.starts_with("integrated exactly")
                && exact.contains("by 0.03 % (1.000 s) to 1.44 % (0.1504 s)")
                && exact.ends_with("ask for newmark_average"),
            "{exact}"
        );
        let newmark = integrator_note(Integrator::NewmarkAverage, &modes, 0.01);
        assert!(
            newmark.starts_with("integrated by Newmark's average acceleration")
                && newmark.ends_with("ask for exact"),
            "{newmark}"
        );
        assert!((newmark_period_elongation(1.0, 0.1) - 0.032075).abs() < 1e-6);
    }
}
