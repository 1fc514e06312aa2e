//! The bundled example: a synthetic earthquake and a deck response resembling the
//! paper's bridge, generated deterministically by this code (no data file is shipped).
//!
//! * Ground motion: a sum of harmonics between 0.2 and 10 Hz with fixed pseudo-random
//!   phases under a Saragoni-Hart-type envelope, scaled to a horizontal PGA of
//!   3.0 m/s^2 (vertical 2/3 of it), 30 s at 0.01 s.
//! * Deck: 91 nodes over 1330 m with the paper's node spacing (15 m, 7.5 m near the
//!   short piers, 5 m at mid-span); absolute accelerations from a few sine-shaped modes
//!   per direction, each a damped oscillator driven by the ground motion
//!   (a_deck = a_g + sum phi(x) (a_mode - a_g)), so the deck ends move with the ground.
//!
//! It exercises every part of the solver with a realistic kind of input; it is not a
//! model of any real bridge.

use crate::rng::Lcg;
use crate::sim::linear::{GroundBodyTransfer, TransferState};
use crate::sim::{DeckResponse, ExcitationField, GroundMotion, SimError};

/// Sample interval of the example records [s].
pub const EXAMPLE_DT_S: f64 = 0.01;
/// Length of the example records [s].
pub const EXAMPLE_DURATION_S: f64 = 30.0;

/// Deck node chainages of the example bridge: 91 nodes, 1330 m, symmetric, with the
/// spacings the paper describes (15 m, two 7.5 m near each short pier, 5 m at mid-span).
pub fn example_chainages_m() -> Vec<f64> {
    // Half the deck, 45 intervals: the end span in 4 x 18.75 m, 2 x 7.5 m around the
    // short pier, 38 x 15 m of stayed spans and 5 m to mid-span: 665 m.
    let mut half = vec![18.75; 4];
    half.extend([7.5, 7.5]);
    half.extend(std::iter::repeat_n(15.0, 38));
    half.push(5.0);
    debug_assert_eq!(half.len(), 45);
    let mut x = vec![0.0];
    for dx in half.iter().chain(half.iter().rev()) {
        let last = *x.last().expect("non-empty");
        x.push(last + dx);
    }
    x
}

/// One component of the synthetic ground motion, scaled to `pga_m_s2`.
fn synthetic_component(seed: u64, pga_m_s2: f64, n: usize, dt: f64) -> Vec<f64> {
    let mut rng = Lcg(seed);
    let freqs: Vec<(f64, f64, f64)> = (0..60)
        .map(|i| {
            let f = 0.2 * (10.0_f64 / 0.2).powf(i as f64 / 59.0);
            // A broad spectrum peaking near 1.5-3 Hz, like a firm-soil record.
            let amp = (f / 2.0) / (1.0 + (f / 2.0).powi(2));
            (f, amp, std::f64::consts::TAU * rng.next_unit())
        })
        .collect();
    let mut a: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            // Saragoni-Hart-type envelope: rise to a peak near 4 s, decay after.
            let env = (t / 4.0).powf(2.0) * (2.0 * (1.0 - t / 4.0)).exp();
            env * freqs
                .iter()
                .map(|(f, amp, ph)| amp * (std::f64::consts::TAU * f * t + ph).sin())
                .sum::<f64>()
        })
        .collect();
    let peak = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    for v in &mut a {
        *v *= pga_m_s2 / peak;
    }
    a
}

/// The example ground motion: X, Y at PGA 3.0 m/s^2, Z at 2.0 m/s^2.
pub fn example_ground_motion() -> GroundMotion {
    let n = (EXAMPLE_DURATION_S / EXAMPLE_DT_S).round() as usize + 1;
    GroundMotion::new(
        EXAMPLE_DT_S,
        synthetic_component(11, 3.0, n, EXAMPLE_DT_S),
        synthetic_component(12, 3.0, n, EXAMPLE_DT_S),
        synthetic_component(13, 2.0, n, EXAMPLE_DT_S),
    )
    .expect("the example ground motion is valid by construction")
}

/// A deck mode of the example bridge: sine shape with `half_waves` over the deck.
struct Mode {
    period_s: f64,
    half_waves: f64,
    participation: f64,
}

const DAMPING_RATIO: f64 = 0.02;

/// Modes per direction (X, Y, Z): long periods laterally, as a cable-stayed deck has.
fn example_modes() -> [Vec<Mode>; 3] {
    let m = |period_s, half_waves, participation| Mode {
        period_s,
        half_waves,
        participation,
    };
    [
        vec![m(2.8, 1.0, 0.8), m(0.9, 3.0, 0.3)],
        vec![m(3.6, 1.0, 1.2), m(1.4, 2.0, 0.6), m(0.7, 3.0, 0.4)],
        vec![m(2.2, 2.0, 0.9), m(1.1, 3.0, 0.7), m(0.5, 5.0, 0.4)],
    ]
}

/// The example deck response on [`example_chainages_m`] under `ground`.
pub fn example_deck_response(ground: &GroundMotion) -> Result<DeckResponse, SimError> {
    let chainage = example_chainages_m();
    let length = chainage[chainage.len() - 1] - chainage[0];
    let n_nodes = chainage.len();
    let n_steps = ground.len();
    let dt = ground.dt_s();
    let mut accel: [Vec<f64>; 3] = [
        vec![0.0; n_steps * n_nodes],
        vec![0.0; n_steps * n_nodes],
        vec![0.0; n_steps * n_nodes],
    ];
    for (dir, modes) in example_modes().iter().enumerate() {
        let ag = ground.component(dir);
        for (k, a) in ag.iter().enumerate() {
            for j in 0..n_nodes {
                accel[dir][k * n_nodes + j] = *a;
            }
        }
        for mode in modes {
            let omega = std::f64::consts::TAU / mode.period_s;
            let osc = GroundBodyTransfer::new(1.0, omega * omega, 2.0 * DAMPING_RATIO * omega, dt);
            let shape: Vec<f64> = chainage
                .iter()
                .map(|x| {
                    mode.participation
                        * (std::f64::consts::PI * mode.half_waves * (x - chainage[0]) / length)
                            .sin()
                })
                .collect();
            let mut q = TransferState::zeros();
            for k in 0..n_steps {
                if k > 0 {
                    q = osc.step(&q, ag[k - 1], ag[k]);
                }
                let relative = osc.body_accel_m_s2(&q) - ag[k];
                for (j, phi) in shape.iter().enumerate() {
                    accel[dir][k * n_nodes + j] += phi * relative;
                }
            }
        }
    }
    DeckResponse::new(chainage, dt, &accel[0], &accel[1], &accel[2])
}

/// The complete example field: the synthetic record and the deck's response to it.
pub fn example_field() -> ExcitationField {
    let ground = example_ground_motion();
    let deck = example_deck_response(&ground).expect("the example deck is valid by construction");
    ExcitationField::new(ground, Some(deck))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_bridge_has_the_papers_size() {
        let x = example_chainages_m();
        assert_eq!(x.len(), 91);
        assert!((x[90] - 1330.0).abs() < 1e-9);
        assert!((x[45] - 665.0).abs() < 1e-9);
        assert!(x.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn example_ground_motion_has_its_pga() {
        let g = example_ground_motion();
        let (_, pga) = g.peak();
        assert!((pga - 3.0).abs() < 1e-12);
        let pga_z = g.component(2).iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!((pga_z - 2.0).abs() < 1e-12);
    }

    #[test]
    fn deck_ends_move_with_the_ground() {
        let field = example_field();
        let deck = field.deck().unwrap();
        for t in [1.0, 3.3, 7.77] {
            let g = field.ground().sample(t);
            let end = deck.sample(deck.start_m(), t);
            for d in 0..3 {
                assert!((g[d] - end[d]).abs() < 1e-9, "{d}: {} vs {}", g[d], end[d]);
            }
        }
    }
}

pub mod files;
pub mod viaduct;
