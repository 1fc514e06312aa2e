//! The earthquake motion a vehicle feels where it is (paper, section 3).
//!
//! Three records enter: the free-field [`GroundMotion`] (three components, one
//! time step), the absolute nodal accelerations of the bridge deck
//! ([`DeckResponse`], deck nodes at arbitrary chainages, its own time step), and
//! the [`ExcitationField`] that combines them: a vehicle on the deck, chainage in
//! `[x_1, x_n]` inclusive, feels the deck; before `x_1` and after `x_n` it feels
//! the ground. A field without a deck (a road) is the ground everywhere.
//!
//! Axes are X along the deck (increasing chainage), Y lateral and Z vertical
//! (up); every acceleration is in m/s^2 and every sample is `[ax, ay, az]`.
//!
//! # Time
//!
//! Both records are sampled from `t = 0`. Between steps `k = floor(t / dt)` and
//! `k + 1` the value is linear in time. Outside `[0, duration]`, and for a NaN
//! time, the value is exactly zero: the record is over and the vehicle is at rest
//! relative to an unexcited support. A time within a few ulps of a sample time is
//! taken as that sample, so that `k as f64 * dt` returns the stored value exactly.
//!
//! # Space: Lagrange three-point interpolation on the deck
//!
//! The paper interpolates each direction with Lagrange's three-point formula over
//! "three points around the location of the vehicle". For a chainage `x` in the
//! interval `[x_i, x_{i+1}]` this module uses a node triple that contains *both*
//! ends of that interval, `{i-1, i, i+1}` or `{i, i+1, i+2}`, and picks the more
//! compact one: the one whose third node is nearer to the interval (on a tie the
//! left triple `{i-1, i, i+1}`). On the first and the last interval only one such
//! triple exists: the first, respectively the last, three nodes.
//!
//! Why this rule rather than "the nearest node and its two neighbours":
//!
//! * every triple used on an interval interpolates both interval ends, so the
//!   field is exact at the deck nodes and continuous at them, which are the only
//!   places where the triple changes. The nearest-node rule switches triples at
//!   interval midpoints and there the field jumps; a vehicle crossing such a jump
//!   receives a spurious acceleration step that its tyre springs turn into an
//!   impulse;
//! * the interpolation error is proportional to `(x - x_a)(x - x_b)(x - x_c)`, so
//!   the third node nearer to the interval gives the smaller error on a
//!   non-uniform mesh (the paper's deck has 15 m, 7.5 m and 5 m spacings);
//! * a quadratic field is reproduced exactly by any triple, which is what the
//!   paper's choice of a three-point formula rests on.
//!
//! The interval is found by binary search (`O(log n)`); its triple and Lagrange
//! denominators are precomputed in [`DeckResponse::new`], so sampling does no
//! allocation, evaluates three weights once and then `3 nodes x 2 steps x 3
//! directions` products.

use super::scenario::PgaComponent;
use crate::sim::error::SimError;

/// The zero acceleration, returned wherever a record gives no motion.
const AT_REST: [f64; 3] = [0.0; 3];

/// Relative distance (in units of the step count) within which a time is taken as a
/// sample time. A few ulps: large enough to absorb the rounding of `k as f64 * dt /
/// dt`, far too small to change a linear interpolation noticeably.
const SNAP_TO_SAMPLE: f64 = 4.0 * f64::EPSILON;

/// Where `t_s` falls in a record of `n_steps >= 2` samples at `dt_s`: the step `k`
/// and the fraction in `[0, 1]` of the way to step `k + 1`. `None` outside
/// `[0, duration_s]` and for NaN.
#[inline]
fn time_bracket(t_s: f64, dt_s: f64, n_steps: usize, duration_s: f64) -> Option<(usize, f64)> {
    // Written so that NaN fails the test as well.
    if !(t_s >= 0.0 && t_s <= duration_s) {
        return None;
    }
    let last_step = (n_steps - 1) as f64;
    // `duration_s / dt_s` may round to just above the last step.
    let mut steps = (t_s / dt_s).min(last_step);
    let nearest = steps.round();
    if (steps - nearest).abs() <= SNAP_TO_SAMPLE * nearest.max(1.0) {
        steps = nearest;
    }
    // `steps >= 0`, so the cast is the floor; the last sample belongs to the last
    // interval with fraction 1.
    let k = (steps as usize).min(n_steps - 2);
    Some((k, steps - k as f64))
}

/// Linear interpolation written so that the fraction 0 and 1 give `a0` and `a1`
/// exactly (the form `a0 + f (a1 - a0)` does not at `f = 1`).
#[inline]
fn lerp(a0: [f64; 3], a1: [f64; 3], fraction: f64) -> [f64; 3] {
    let keep = 1.0 - fraction;
    [
        keep * a0[0] + fraction * a1[0],
        keep * a0[1] + fraction * a1[1],
        keep * a0[2] + fraction * a1[2],
    ]
}

/// [`lerp`] for the four deck channels.
#[inline]
fn lerp4(a0: [f64; 4], a1: [f64; 4], fraction: f64) -> [f64; 4] {
    let keep = 1.0 - fraction;
    [
        keep * a0[0] + fraction * a1[0],
        keep * a0[1] + fraction * a1[1],
        keep * a0[2] + fraction * a1[2],
        keep * a0[3] + fraction * a1[3],
    ]
}

/// Names of the three components in error messages, indexed by axis.
const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// Free-field ground motion, three components X (along the deck), Y (lateral), Z
/// (vertical, up), m/s^2, sampled at dt from t = 0.
#[derive(Debug, Clone)]
pub struct GroundMotion {
    dt_s: f64,
    /// Indexed by axis, then by time step.
    accel_m_s2: [Vec<f64>; 3],
    duration_s: f64,
    /// Step and magnitude of the largest |a| of each component.
    peaks: [(usize, f64); 3],
}

/// Every sample within `range`: beyond it the record is in other units (or broken), and
/// integrating it would overflow.
fn check_accel(series: &str, values: &[f64], range: crate::bounds::Range) -> Result<(), SimError> {
    match values.iter().position(|&a| !range.contains(a)) {
        None => Ok(()),
        Some(index) => Err(SimError::invalid(
            format!("{series}[{index}]"),
            values[index],
            format!("an acceleration in {range} (is the record in m/s^2?)"),
        )),
    }
}

impl GroundMotion {
    /// A ground motion record from its time step and three equally long component
    /// series.
    ///
    /// # Errors
    ///
    /// * [`SimError::InvalidParameter`] (`ground.dt_s`) unless `dt_s` is finite and
    ///   positive;
    /// * [`SimError::LengthMismatch`] if `ground.x` has fewer than 2 samples or
    ///   `ground.y` / `ground.z` differ from it in length;
    /// * [`SimError::NonFinite`] naming the series (`ground.x`, `ground.y`,
    ///   `ground.z`) and the index of the first non-finite sample.
    pub fn new(
        dt_s: f64,
        accel_x_m_s2: Vec<f64>,
        accel_y_m_s2: Vec<f64>,
        accel_z_m_s2: Vec<f64>,
    ) -> Result<Self, SimError> {
        crate::bounds::RECORD_DT_S.check("ground.dt_s", dt_s)?;
        let len = accel_x_m_s2.len();
        if len < 2 {
            return Err(SimError::LengthMismatch {
                series: "ground.x".into(),
                actual: len,
                expected: 2,
                why: "at least two samples to interpolate between".into(),
            });
        }
        let accel_m_s2 = [accel_x_m_s2, accel_y_m_s2, accel_z_m_s2];
        for (axis, series) in accel_m_s2.iter().enumerate().skip(1) {
            if series.len() != len {
                return Err(SimError::LengthMismatch {
                    series: format!("ground.{}", AXIS_NAMES[axis]),
                    actual: series.len(),
                    expected: len,
                    why: "one sample per time step, as ground.x".into(),
                });
            }
        }
        for (axis, series) in accel_m_s2.iter().enumerate() {
            if let Some((index, &value)) = series.iter().enumerate().find(|(_, a)| !a.is_finite()) {
                return Err(SimError::NonFinite {
                    series: format!("ground.{}", AXIS_NAMES[axis]),
                    index,
                    value,
                });
            }
            check_accel(
                &format!("ground.{}", AXIS_NAMES[axis]),
                series,
                crate::bounds::ACCEL_M_S2,
            )?;
        }
        crate::bounds::RECORD_DURATION_S.check("ground.duration_s", (len - 1) as f64 * dt_s)?;
        Ok(Self::from_valid(dt_s, accel_m_s2))
    }

    /// A record of `len` samples (at least 2) with no motion, for tests and for
    /// vehicles that only feel the deck.
    ///
    /// # Panics
    ///
    /// If `dt_s` is not finite and positive; a `len` below 2 is raised to 2.
    pub fn zeros(dt_s: f64, len: usize) -> Self {
        assert!(
            dt_s.is_finite() && dt_s > 0.0,
            "GroundMotion::zeros: dt_s = {dt_s} must be finite and > 0"
        );
        let len = len.max(2);
        Self::from_valid(dt_s, [vec![0.0; len], vec![0.0; len], vec![0.0; len]])
    }

    /// Builds the record from validated parts and finds its peaks once, so that
    /// [`GroundMotion::peak`] is free.
    fn from_valid(dt_s: f64, accel_m_s2: [Vec<f64>; 3]) -> Self {
        let len = accel_m_s2[0].len();
        let peaks = std::array::from_fn(|d| {
            let mut peak = (0, 0.0);
            for (step, a) in accel_m_s2[d].iter().enumerate() {
                // Strictly greater: on a tie the earliest time wins.
                if a.abs() > peak.1 {
                    peak = (step, a.abs());
                }
            }
            peak
        });
        Self {
            dt_s,
            duration_s: (len - 1) as f64 * dt_s,
            accel_m_s2,
            peaks,
        }
    }

    /// Time step of the record, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Number of samples per component.
    pub fn len(&self) -> usize {
        self.accel_m_s2[0].len()
    }

    /// Always `false`: a record has at least two samples. Present because `len` is.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Time of the last sample, `(len - 1) * dt`, s. After it the ground is at rest.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// One component, m/s^2, indexed by time step: axis 0 is X, 1 is Y, 2 is Z. Any
    /// other axis gives an empty slice.
    pub fn component(&self, axis: usize) -> &[f64] {
        self.accel_m_s2.get(axis).map_or(&[], Vec::as_slice)
    }

    /// Acceleration `[ax, ay, az]` at time `t_s`, m/s^2: linear between samples,
    /// exactly zero for `t_s < 0`, `t_s > duration_s()` and NaN.
    #[inline]
    pub fn sample(&self, t_s: f64) -> [f64; 3] {
        let Some((k, fraction)) = time_bracket(t_s, self.dt_s, self.len(), self.duration_s) else {
            return AT_REST;
        };
        let [x, y, z] = &self.accel_m_s2;
        lerp([x[k], y[k], z[k]], [x[k + 1], y[k + 1], z[k + 1]], fraction)
    }

    /// Time (s) and value (m/s^2) of the largest |a| over all three components,
    /// the earliest on a tie. A record with no motion gives `(0, 0)`.
    pub fn peak(&self) -> (f64, f64) {
        self.peak_of(PgaComponent::Any)
    }

    /// As [`GroundMotion::peak`], over the components `component` names. The paper
    /// evaluates vehicle responses in the window from the horizontal PGA's time to 5 s
    /// after it.
    pub fn peak_of(&self, component: PgaComponent) -> (f64, f64) {
        let mut best = (0, 0.0);
        for (d, on) in component.axes().into_iter().enumerate() {
            let (step, value) = self.peaks[d];
            // The earliest of equal peaks, as within a component.
            if on && (value > best.1 || (value == best.1 && step < best.0)) {
                best = (step, value);
            }
        }
        (best.0 as f64 * self.dt_s, best.1)
    }
}

/// The Lagrange triple used on one interval `[x_i, x_{i+1}]` between deck nodes.
#[derive(Debug, Clone)]
pub(crate) struct DeckInterval {
    /// Index of the first node of the triple (`i - 1` or `i`).
    pub(crate) first_node: usize,
    /// Chainages of the three nodes, m, copied here so one cache line serves a call.
    pub(crate) chainage_m: [f64; 3],
    /// Denominators of the three Lagrange weights, m^2: `prod_{b != a} (x_a - x_b)`.
    pub(crate) denominator_m2: [f64; 3],
}

impl DeckInterval {
    /// The triple starting at node `first_node`.
    fn new(chainage_m: &[f64], first_node: usize) -> Self {
        let [xa, xb, xc] = [
            chainage_m[first_node],
            chainage_m[first_node + 1],
            chainage_m[first_node + 2],
        ];
        Self {
            first_node,
            chainage_m: [xa, xb, xc],
            // Same factors in the same order as the numerators in `weights`, so a
            // weight at its own node is exactly 1.
            denominator_m2: [
                (xa - xb) * (xa - xc),
                (xb - xa) * (xb - xc),
                (xc - xa) * (xc - xb),
            ],
        }
    }

    /// Lagrange weights of the three nodes at chainage `x_m`.
    #[inline]
    fn weights(&self, x_m: f64) -> [f64; 3] {
        let [xa, xb, xc] = self.chainage_m;
        let [da, db, dc] = self.denominator_m2;
        // Division rather than a stored reciprocal: `p / p == 1` exactly, `p * (1/p)`
        // need not be, and exactness at the nodes is part of the contract.
        [
            (x_m - xb) * (x_m - xc) / da,
            (x_m - xa) * (x_m - xc) / db,
            (x_m - xa) * (x_m - xb) / dc,
        ]
    }
}

/// Absolute nodal accelerations of the bridge deck at chainages x_1 < ... < x_n
/// (n >= 3, any spacing), three directions, sampled at dt_b from t = 0.
#[derive(Debug, Clone)]
pub struct DeckResponse {
    chainage_m: Vec<f64>,
    dt_s: f64,
    n_steps: usize,
    duration_s: f64,
    /// Node-contiguous per time step, `[step * n_nodes + node] = [ax, ay, az, arx]`
    /// (arx: rotational acceleration about X, rad/s^2, zero unless supplied), so the
    /// three nodes of a triple at one step are adjacent in memory.
    accel_m_s2: Vec<[f64; 4]>,
    /// Whether a torsional acceleration was supplied.
    has_torsion: bool,
    /// One per interval between neighbouring nodes (`n_nodes - 1`).
    intervals: Vec<DeckInterval>,
}

impl DeckResponse {
    /// A deck record from node chainages, its time step and three component series.
    ///
    /// `accel_*` are row-major, steps x nodes: the value for step `k`, node `j` is at
    /// `k * n_nodes + j`.
    ///
    /// # Errors
    ///
    /// * [`SimError::TooFewDeckNodes`] for fewer than 3 chainages;
    /// * [`SimError::NonFinite`] (`deck.chainage_m`) for a non-finite chainage;
    /// * [`SimError::ChainageNotIncreasing`] naming the node and its predecessor;
    /// * [`SimError::InvalidParameter`] (`deck.dt_s`) unless `dt_s` is finite and
    ///   positive;
    /// * [`SimError::LengthMismatch`] if `deck.x` is not a whole number of at least
    ///   two time steps, or `deck.y` / `deck.z` differ from it in length;
    /// * [`SimError::NonFinite`] for the first non-finite acceleration, `index` being
    ///   the flat index and the series naming step and node (zero-based), e.g.
    ///   `deck.x (step 12, node 3)`.
    pub fn new(
        chainage_m: Vec<f64>,
        dt_s: f64,
        accel_x_m_s2: &[f64],
        accel_y_m_s2: &[f64],
        accel_z_m_s2: &[f64],
    ) -> Result<Self, SimError> {
        let n_nodes = chainage_m.len();
        if n_nodes < 3 {
            return Err(SimError::TooFewDeckNodes { count: n_nodes });
        }
        if let Some((index, &value)) = chainage_m.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(SimError::NonFinite {
                series: "deck.chainage_m".into(),
                index,
                value,
            });
        }
        for index in 1..n_nodes {
            if chainage_m[index] <= chainage_m[index - 1] {
                return Err(SimError::ChainageNotIncreasing {
                    index,
                    chainage_m: chainage_m[index],
                    prev_index: index - 1,
                    prev_chainage_m: chainage_m[index - 1],
                });
            }
        }
        crate::bounds::RECORD_DT_S.check("deck.dt_s", dt_s)?;
        if let Some((index, &x)) = chainage_m
            .iter()
            .enumerate()
            .find(|(_, &x)| !crate::bounds::CHAINAGE_M.contains(x))
        {
            crate::bounds::CHAINAGE_M.check(&format!("deck node {index}: chainage_m"), x)?;
        }

        let len = accel_x_m_s2.len();
        if !len.is_multiple_of(n_nodes) {
            return Err(SimError::LengthMismatch {
                series: "deck.x".into(),
                actual: len,
                expected: len.div_ceil(n_nodes) * n_nodes,
                why: format!("a whole number of time steps of {n_nodes} deck nodes each"),
            });
        }
        let n_steps = len / n_nodes;
        if n_steps < 2 {
            return Err(SimError::LengthMismatch {
                series: "deck.x".into(),
                actual: len,
                expected: 2 * n_nodes,
                why: format!("at least two time steps of {n_nodes} deck nodes each"),
            });
        }
        let components = [accel_x_m_s2, accel_y_m_s2, accel_z_m_s2];
        for (axis, series) in components.iter().enumerate().skip(1) {
            if series.len() != len {
                return Err(SimError::LengthMismatch {
                    series: format!("deck.{}", AXIS_NAMES[axis]),
                    actual: series.len(),
                    expected: len,
                    why: "one value per time step and deck node, as deck.x".into(),
                });
            }
        }
        for (axis, series) in components.iter().enumerate() {
            if let Some((index, &value)) = series.iter().enumerate().find(|(_, a)| !a.is_finite()) {
                return Err(SimError::NonFinite {
                    series: format!(
                        "deck.{} (step {}, node {})",
                        AXIS_NAMES[axis],
                        index / n_nodes,
                        index % n_nodes
                    ),
                    index,
                    value,
                });
            }
        }

        for (axis, series) in components.iter().enumerate() {
            check_accel(
                &format!("deck.{}", AXIS_NAMES[axis]),
                series,
                crate::bounds::DECK_ACCEL_M_S2,
            )?;
        }
        crate::bounds::RECORD_DURATION_S.check("deck.duration_s", (n_steps - 1) as f64 * dt_s)?;

        let accel_m_s2 = (0..len)
            .map(|i| [accel_x_m_s2[i], accel_y_m_s2[i], accel_z_m_s2[i], 0.0])
            .collect();
        let intervals = (0..n_nodes - 1)
            .map(|i| DeckInterval::new(&chainage_m, Self::triple_start(&chainage_m, i)))
            .collect();
        Ok(Self {
            chainage_m,
            dt_s,
            n_steps,
            duration_s: (n_steps - 1) as f64 * dt_s,
            accel_m_s2,
            has_torsion: false,
            intervals,
        })
    }

    /// Adds the deck's rotational acceleration about X (torsion) [rad/s^2], laid out like
    /// the translational components, so that a lane off the deck axis sees the vertical
    /// motion z'' + theta_x'' * y.
    ///
    /// # Errors
    ///
    /// [`SimError::LengthMismatch`] (`deck.rx`) unless one value per step and node,
    /// [`SimError::NonFinite`] for the first non-finite value.
    pub fn with_torsion(mut self, accel_rx_rad_s2: &[f64]) -> Result<Self, SimError> {
        let n_nodes = self.chainage_m.len();
        if accel_rx_rad_s2.len() != self.accel_m_s2.len() {
            return Err(SimError::LengthMismatch {
                series: "deck.rx".into(),
                actual: accel_rx_rad_s2.len(),
                expected: self.accel_m_s2.len(),
                why: "one value per time step and deck node, as deck.x".into(),
            });
        }
        if let Some((index, &value)) = accel_rx_rad_s2
            .iter()
            .enumerate()
            .find(|(_, a)| !a.is_finite())
        {
            return Err(SimError::NonFinite {
                series: format!(
                    "deck.rx (step {}, node {})",
                    index / n_nodes,
                    index % n_nodes
                ),
                index,
                value,
            });
        }
        for (node, rx) in self.accel_m_s2.iter_mut().zip(accel_rx_rad_s2) {
            node[3] = *rx;
        }
        self.has_torsion = true;
        Ok(self)
    }

    /// Whether the deck's torsional acceleration was supplied.
    pub fn has_torsion(&self) -> bool {
        self.has_torsion
    }

    /// First node of the triple for interval `[x_i, x_{i+1}]`: the compact triple
    /// containing both interval ends (see the module documentation for why).
    fn triple_start(chainage_m: &[f64], interval: usize) -> usize {
        let last_node = chainage_m.len() - 1;
        if interval == 0 {
            return 0;
        }
        if interval + 1 == last_node {
            return last_node - 2;
        }
        let left_gap_m = chainage_m[interval] - chainage_m[interval - 1];
        let right_gap_m = chainage_m[interval + 2] - chainage_m[interval + 1];
        if left_gap_m <= right_gap_m {
            interval - 1
        } else {
            interval
        }
    }

    /// The accelerations of deck node `node` (from 0) at step `step`: X, Y, Z [m/s^2] and
    /// the torsion about X [rad/s^2] (0 unless supplied); `None` outside the record.
    pub fn node_accel_m_s2(&self, node: usize, step: usize) -> Option<[f64; 4]> {
        if node >= self.chainage_m.len() || step >= self.n_steps {
            return None;
        }
        self.accel_m_s2
            .get(step * self.chainage_m.len() + node)
            .copied()
    }

    /// Chainages of the deck nodes, m, strictly increasing.
    pub fn chainage_m(&self) -> &[f64] {
        &self.chainage_m
    }

    /// Number of deck nodes (at least 3).
    pub fn n_nodes(&self) -> usize {
        self.chainage_m.len()
    }

    /// Number of time steps (at least 2).
    pub fn n_steps(&self) -> usize {
        self.n_steps
    }

    /// Time step of the record, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Time of the last step, `(n_steps - 1) * dt`, s. After it the deck is at rest.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// Chainage of the first deck node, m: where the deck begins.
    pub fn start_m(&self) -> f64 {
        self.chainage_m[0]
    }

    /// Chainage of the last deck node, m: where the deck ends.
    pub fn end_m(&self) -> f64 {
        self.chainage_m[self.chainage_m.len() - 1]
    }

    /// Acceleration `[ax, ay, az]` of the deck at chainage `x_m` and time `t_s`,
    /// m/s^2: Lagrange three-point in space, linear in time.
    ///
    /// Exactly zero outside the record's time span `[0, duration_s()]`, off the deck
    /// (`x_m` outside `[start_m(), end_m()]`, where the deck has no response and
    /// extrapolating a parabola would be unbounded) and for NaN arguments.
    #[inline]
    pub fn sample(&self, x_m: f64, t_s: f64) -> [f64; 3] {
        // Written so that NaN fails the test as well.
        if !(x_m >= self.start_m() && x_m <= self.end_m()) {
            return AT_REST;
        }
        match self.time_bracket(t_s) {
            Some((k, fraction)) => {
                let [x, y, z, _] = self.sample_bracketed(x_m, k, fraction);
                [x, y, z]
            }
            None => AT_REST,
        }
    }

    /// Step and fraction of time `t_s` in this record, `None` outside it.
    #[inline]
    fn time_bracket(&self, t_s: f64) -> Option<(usize, f64)> {
        time_bracket(t_s, self.dt_s, self.n_steps, self.duration_s)
    }

    /// [`DeckResponse::sample`] for a chainage on the deck and a time already bracketed.
    #[inline]
    fn sample_bracketed(&self, x_m: f64, k: usize, fraction: f64) -> [f64; 4] {
        self.sample_in_interval(x_m, self.interval_of(x_m, usize::MAX), k, fraction)
    }

    /// The interval `[x_i, x_{i+1}]` holding chainage `x_m` (on the deck), trying
    /// `hint` first: a moving vehicle stays in one interval for many steps.
    #[inline]
    fn interval_of(&self, x_m: f64, hint: usize) -> usize {
        let last = self.intervals.len() - 1;
        if hint <= last
            && self.chainage_m[hint] <= x_m
            && (x_m < self.chainage_m[hint + 1] || hint == last)
        {
            return hint;
        }
        // Number of nodes at or before `x_m` (at least 1 here) less one is the left
        // node of the interval; the last node belongs to the last interval.
        (self
            .chainage_m
            .partition_point(|&c| c <= x_m)
            .saturating_sub(1))
        .min(last)
    }

    #[inline]
    fn sample_in_interval(&self, x_m: f64, interval: usize, k: usize, fraction: f64) -> [f64; 4] {
        let triple = &self.intervals[interval];
        self.weighted(triple.first_node, triple.weights(x_m), k, fraction)
    }

    /// The three nodes from `first_node` with their Lagrange weights, at step `k` and
    /// `fraction` of the next: the part of [`DeckResponse::sample_in_interval`] after the
    /// weights (the batch solver computes those on lanes).
    #[inline]
    pub(crate) fn weighted(
        &self,
        first_node: usize,
        weights: [f64; 3],
        k: usize,
        fraction: f64,
    ) -> [f64; 4] {
        let n_nodes = self.chainage_m.len();
        let at_step = |step: usize| {
            let first = step * n_nodes + first_node;
            let nodes = &self.accel_m_s2[first..first + 3];
            let mut accel = [0.0; 4];
            for (node, weight) in nodes.iter().zip(weights) {
                for (a, node_a) in accel.iter_mut().zip(node) {
                    *a += weight * node_a;
                }
            }
            accel
        };
        lerp4(at_step(k), at_step(k + 1), fraction)
    }
}

/// Where a point is, for [`ExcitationField::place`].
pub(crate) enum Place<'a> {
    /// No known position (NaN): no excitation.
    AtRest,
    /// Off the deck: the ground motion.
    Ground,
    /// On the deck, in this interval's Lagrange triple.
    Deck(&'a DeckInterval),
}

/// One time of an [`ExcitationField`]: the ground's acceleration then and where the
/// time falls in the deck record.
#[derive(Debug, Clone, Copy)]
pub struct FieldTime {
    /// The time [s].
    pub t_s: f64,
    pub(crate) ground: [f64; 4],
    deck: Option<(usize, f64)>,
}

/// What a vehicle feels: the deck where it is on the deck ([x_1, x_n] inclusive),
/// the ground motion before x_1 and after x_n. A field with no deck (a road) is
/// valid.
#[derive(Debug, Clone)]
pub struct ExcitationField {
    ground: GroundMotion,
    deck: Option<DeckResponse>,
}

impl ExcitationField {
    /// Combines the ground motion with the deck response; `None` for a road. The
    /// two records may have different time steps and durations.
    pub fn new(ground: GroundMotion, deck: Option<DeckResponse>) -> Self {
        Self { ground, deck }
    }

    /// The free-field ground motion.
    pub fn ground(&self) -> &GroundMotion {
        &self.ground
    }

    /// The deck response, `None` for a road.
    pub fn deck(&self) -> Option<&DeckResponse> {
        self.deck.as_ref()
    }

    /// Whether chainage `x_m` lies on the deck, ends included. Always `false` for a
    /// road and for NaN.
    #[inline]
    pub fn on_deck(&self, x_m: f64) -> bool {
        self.deck
            .as_ref()
            .is_some_and(|deck| x_m >= deck.start_m() && x_m <= deck.end_m())
    }

    /// Acceleration `[ax, ay, az]` at chainage `x_m` and time `t_s`, m/s^2: the
    /// deck's on the deck, the ground's elsewhere (infinite chainages included).
    ///
    /// Each record is zero outside its own time span, so a vehicle on the deck feels
    /// nothing once the deck record is over even if the ground record goes on. A NaN
    /// chainage (no known position) gives zero rather than guessing a record.
    #[inline]
    pub fn sample(&self, x_m: f64, t_s: f64) -> [f64; 3] {
        if x_m.is_nan() {
            return AT_REST;
        }
        match &self.deck {
            Some(deck) if x_m >= deck.start_m() && x_m <= deck.end_m() => deck.sample(x_m, t_s),
            _ => self.ground.sample(t_s),
        }
    }

    /// [`ExcitationField::sample`] at several chainages at one time, with the deck's
    /// rotational acceleration about X as a fourth value (rad/s^2; zero off the deck and
    /// when none was supplied). The time is bracketed once per record, which is what a
    /// vehicle with several contact points needs every step.
    #[inline]
    pub fn sample_points<const N: usize>(&self, x_m: [f64; N], t_s: f64) -> [[f64; 4]; N] {
        self.sample_points_hinted(x_m, t_s, &mut [usize::MAX; N])
    }

    /// [`ExcitationField::sample_points`] with a remembered deck interval per point
    /// (`hints`, updated): found in constant time while a point stays between two
    /// nodes. Any starting value is valid.
    #[inline]
    pub fn sample_points_hinted<const N: usize>(
        &self,
        x_m: [f64; N],
        t_s: f64,
        hints: &mut [usize; N],
    ) -> [[f64; 4]; N] {
        self.sample_points_at(&self.at_time(t_s), x_m, hints)
    }

    /// What [`ExcitationField::sample_points_at`] needs of time `t_s`, found once for
    /// every vehicle stepping to it.
    #[inline]
    pub fn at_time(&self, t_s: f64) -> FieldTime {
        let [gx, gy, gz] = self.ground.sample(t_s);
        FieldTime {
            t_s,
            ground: [gx, gy, gz, 0.0],
            deck: self.deck.as_ref().and_then(|deck| deck.time_bracket(t_s)),
        }
    }

    /// Where chainage `x_m` is, for the batch solver: at rest (NaN), on the ground, or on
    /// the deck in an interval (`hint` updated as [`ExcitationField::sample_points_at`]
    /// does); what `sample_points_at` decides before it weighs the nodes.
    #[inline]
    pub(crate) fn place(&self, x_m: f64, hint: &mut usize) -> Place<'_> {
        match &self.deck {
            None => Place::Ground,
            Some(_) if x_m.is_nan() => Place::AtRest,
            Some(deck) if x_m >= deck.start_m() && x_m <= deck.end_m() => {
                *hint = deck.interval_of(x_m, *hint);
                Place::Deck(&deck.intervals[*hint])
            }
            _ => Place::Ground,
        }
    }

    /// The deck's value at `at` for nodes from `first_node` weighted by `weights` (the
    /// Lagrange weights of a [`Place::Deck`] point), as `sample_points_at` gives it.
    #[inline]
    pub(crate) fn deck_weighted(
        &self,
        at: &FieldTime,
        first_node: usize,
        weights: [f64; 3],
    ) -> [f64; 4] {
        match (&self.deck, at.deck) {
            (Some(deck), Some((k, fraction))) => deck.weighted(first_node, weights, k, fraction),
            _ => [0.0; 4],
        }
    }

    /// [`ExcitationField::sample_points_hinted`] at the time `at` was found for.
    #[inline]
    pub fn sample_points_at<const N: usize>(
        &self,
        at: &FieldTime,
        x_m: [f64; N],
        hints: &mut [usize; N],
    ) -> [[f64; 4]; N] {
        let ground = at.ground;
        let Some(deck) = &self.deck else {
            return [ground; N];
        };
        let mut out = [ground; N];
        for ((value, &x), hint) in out.iter_mut().zip(&x_m).zip(hints.iter_mut()) {
            if x.is_nan() {
                *value = [0.0; 4];
            } else if x >= deck.start_m() && x <= deck.end_m() {
                *hint = deck.interval_of(x, *hint);
                *value = at.deck.map_or([0.0; 4], |(k, fraction)| {
                    deck.sample_in_interval(x, *hint, k, fraction)
                });
            }
        }
        out
    }

    /// End of the data a run may use, s: the deck response's end on a bridge, the
    /// ground motion's on a road. Past the deck data a vehicle on the deck would feel
    /// exactly nothing, which is not what a bridge does, so a run ends there; a ground
    /// motion shorter than the deck data is at rest after its end (the deck response
    /// then holds the bridge's free vibration).
    pub fn duration_s(&self) -> f64 {
        self.deck
            .as_ref()
            .map_or(self.ground.duration_s(), DeckResponse::duration_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::rng::Lcg;

    /// Node chainages with the paper's mix of 15 m, 7.5 m and 5 m spacings, starting
    /// off zero so that the chainage origin is not special.
    fn paper_like_chainages_m() -> Vec<f64> {
        let spacings_m = [
            15.0, 15.0, 7.5, 5.0, 5.0, 7.5, 15.0, 5.0, 15.0, 7.5, 5.0, 15.0,
        ];
        let mut chainage_m = vec![120.0];
        for s in spacings_m {
            chainage_m.push(chainage_m.last().unwrap() + s);
        }
        chainage_m
    }

    /// A deck record whose node values are `field(x, t)` at every node and step.
    fn deck_from_field(
        chainage_m: &[f64],
        dt_s: f64,
        n_steps: usize,
        field: impl Fn(f64, f64) -> [f64; 3],
    ) -> DeckResponse {
        let mut components = [Vec::new(), Vec::new(), Vec::new()];
        for k in 0..n_steps {
            for &x in chainage_m {
                let a = field(x, k as f64 * dt_s);
                for (series, value) in components.iter_mut().zip(a) {
                    series.push(value);
                }
            }
        }
        let [ax, ay, az] = &components;
        DeckResponse::new(chainage_m.to_vec(), dt_s, ax, ay, az).unwrap()
    }

    /// Quadratic in chainage per direction, each coefficient linear in time; about 1
    /// in size over the test deck (chainage measured from 120 m).
    fn quadratic_field(x_m: f64, t_s: f64) -> [f64; 3] {
        let u = (x_m - 120.0) / 100.0;
        [
            0.3 - 0.8 * u + 1.1 * u * u + t_s * (0.2 + 0.5 * u - 0.7 * u * u),
            -0.6 + 1.4 * u - 0.9 * u * u + t_s * (-0.1 + 0.3 * u * u),
            0.1 + 0.2 * u + 0.4 * u * u - t_s * (0.6 * u),
        ]
    }

    fn smooth_field(x_m: f64, t_s: f64) -> [f64; 3] {
        [
            (x_m / 7.0 + 3.0 * t_s).sin(),
            (x_m / 11.0).cos() * (1.0 + t_s),
            (x_m / 5.0 - t_s).sin() * 0.5,
        ]
    }

    fn ramp_ground(dt_s: f64, len: usize) -> GroundMotion {
        let t = |i: usize| i as f64 * dt_s;
        GroundMotion::new(
            dt_s,
            (0..len).map(|i| 0.5 + t(i)).collect(),
            (0..len).map(|i| (3.0 * t(i)).sin()).collect(),
            (0..len).map(|i| -0.2 * t(i)).collect(),
        )
        .unwrap()
    }

    fn max_abs_diff(a: [f64; 3], b: [f64; 3]) -> f64 {
        (0..3).map(|d| (a[d] - b[d]).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn quadratic_field_is_reproduced_exactly_on_a_non_uniform_deck() {
        let chainage_m = paper_like_chainages_m();
        let dt_s = 0.01;
        let deck = deck_from_field(&chainage_m, dt_s, 60, quadratic_field);
        let mut rng = Lcg(0x5eed);
        let mut worst = 0.0_f64;
        let span_m = deck.end_m() - deck.start_m();
        for i in 0..600 {
            let x_m = match i {
                0 => deck.start_m(),
                1 => deck.end_m(),
                _ => deck.start_m() + span_m * rng.next_unit(),
            };
            let t_s = deck.duration_s() * rng.next_unit();
            worst = worst.max(max_abs_diff(
                deck.sample(x_m, t_s),
                quadratic_field(x_m, t_s),
            ));
        }
        assert!(worst < 1e-12, "worst error {worst:e}");
    }

    #[test]
    fn triple_is_the_compact_one_containing_both_interval_ends() {
        // Spacings 15, 5, 10, 10, 10, 5, 15. Third-node gaps (left vs right):
        // interval 1: 15 vs 10 -> right; 2: 5 vs 10 -> left; 3: 10 vs 10, a tie ->
        // left; 4: 10 vs 5 -> right; 5: 10 vs 15 -> left; 0 and 6 are the deck ends.
        let chainage_m = vec![0.0, 15.0, 20.0, 30.0, 40.0, 50.0, 55.0, 70.0];
        let expected_first = [0, 1, 1, 2, 4, 4, 5];
        let deck = deck_from_field(&chainage_m, 0.1, 2, smooth_field);
        for (interval, &first) in expected_first.iter().enumerate() {
            assert_eq!(
                deck.intervals[interval].first_node, first,
                "interval {interval}"
            );
            let x_m = 0.3 * chainage_m[interval] + 0.7 * chainage_m[interval + 1];
            let nodes = &chainage_m[first..first + 3];
            let mut expected = [0.0; 3];
            for a in 0..3 {
                let weight: f64 = (0..3)
                    .filter(|&b| b != a)
                    .map(|b| (x_m - nodes[b]) / (nodes[a] - nodes[b]))
                    .product();
                for (e, v) in expected.iter_mut().zip(smooth_field(nodes[a], 0.0)) {
                    *e += weight * v;
                }
            }
            let got = deck.sample(x_m, 0.0);
            assert!(
                max_abs_diff(got, expected) < 1e-13,
                "interval {interval}: {got:?} vs {expected:?}"
            );
        }
    }

    #[test]
    fn field_is_continuous_at_every_interior_node() {
        let chainage_m = paper_like_chainages_m();
        let dt_s = 0.02;
        let deck = deck_from_field(&chainage_m, dt_s, 20, smooth_field);
        let t_s = 7.4 * dt_s;
        let mut worst = 0.0_f64;
        for &x_m in &chainage_m[1..chainage_m.len() - 1] {
            let left = deck.sample(x_m - 1e-9, t_s);
            let right = deck.sample(x_m + 1e-9, t_s);
            worst = worst.max(max_abs_diff(left, right));
        }
        assert!(worst < 1e-6, "largest jump {worst:e}");
        // The test would catch a jump: the field is not quadratic, so the two
        // candidate triples disagree well away from the nodes.
        let mid_m = 0.5 * (chainage_m[4] + chainage_m[5]);
        let other_first = if deck.intervals[4].first_node == 3 {
            4
        } else {
            3
        };
        let other = DeckInterval::new(&chainage_m, other_first);
        let w = other.weights(mid_m);
        let x_stored = |j: usize| smooth_field(chainage_m[j], 0.0)[0];
        let via_other: f64 = (0..3).map(|a| w[a] * x_stored(other.first_node + a)).sum();
        assert!((via_other - deck.sample(mid_m, 0.0)[0]).abs() > 1e-4);
    }

    #[test]
    fn exact_at_nodes_and_time_samples() {
        let chainage_m = paper_like_chainages_m();
        let dt_s = 0.01;
        let n_steps = 40;
        let deck = deck_from_field(&chainage_m, dt_s, n_steps, smooth_field);
        for k in 0..n_steps {
            for (j, &x_m) in chainage_m.iter().enumerate() {
                let [sx, sy, sz, _] = deck.accel_m_s2[k * chainage_m.len() + j];
                let stored = [sx, sy, sz];
                assert_eq!(
                    deck.sample(x_m, k as f64 * dt_s),
                    stored,
                    "step {k}, node {j}"
                );
            }
        }
        let ground = ramp_ground(0.01, 300);
        for k in 0..ground.len() {
            let expected = [0, 1, 2].map(|axis| ground.component(axis)[k]);
            assert_eq!(
                ground.sample(k as f64 * ground.dt_s()),
                expected,
                "step {k}"
            );
        }
        assert_eq!(
            ground.sample(ground.duration_s()),
            [0, 1, 2].map(|a| ground.component(a)[299])
        );
    }

    #[test]
    fn linear_in_time_and_zero_outside_the_record() {
        let chainage_m = paper_like_chainages_m();
        let dt_s = 0.05;
        let deck = deck_from_field(&chainage_m, dt_s, 10, smooth_field);
        let x_m = 0.4 * chainage_m[3] + 0.6 * chainage_m[4];
        let mut rng = Lcg(7);
        for _ in 0..200 {
            let k = (rng.next_unit() * 9.0) as usize;
            let f = rng.next_unit();
            let a0 = deck.sample(x_m, k as f64 * dt_s);
            let a1 = deck.sample(x_m, (k + 1) as f64 * dt_s);
            let expected = [0, 1, 2].map(|d| (1.0 - f) * a0[d] + f * a1[d]);
            let got = deck.sample(x_m, (k as f64 + f) * dt_s);
            assert!(max_abs_diff(got, expected) < 1e-12, "k {k}, f {f}");
        }

        let end_s = deck.duration_s();
        assert!((end_s - 0.45).abs() < 1e-15);
        assert_ne!(deck.sample(x_m, end_s), [0.0; 3]);
        let ground = ramp_ground(0.01, 101);
        for t_s in [
            -1e-9,
            -1.0,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NAN,
            1e300,
        ] {
            assert_eq!(deck.sample(x_m, t_s), [0.0; 3], "t {t_s}");
            assert_eq!(ground.sample(t_s), [0.0; 3], "t {t_s}");
        }
        assert_eq!(deck.sample(x_m, end_s + 1e-9), [0.0; 3]);
        assert_eq!(ground.sample(ground.duration_s() + 1e-9), [0.0; 3]);
        for x_m in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, 1e9] {
            assert_eq!(deck.sample(x_m, 0.1), [0.0; 3], "x {x_m}");
        }
        assert_eq!(deck.sample(f64::NAN, f64::NAN), [0.0; 3]);
    }

    #[test]
    fn ground_interpolates_linearly_between_samples() {
        let ground = ramp_ground(0.01, 101);
        let got = ground.sample(0.005);
        let expected = [0.505, 0.5 * (3.0 * 0.01_f64).sin(), -0.001];
        assert!(max_abs_diff(got, expected) < 1e-15, "{got:?}");
        assert_eq!(ground.len(), 101);
        assert!(!ground.is_empty());
        assert!((ground.duration_s() - 1.0).abs() < 1e-15);
        assert!(ground.component(3).is_empty());
    }

    #[test]
    fn off_the_deck_and_on_a_road_the_ground_drives() {
        // Ground: 30 s at 0.01 s; deck: 10 s at 0.02 s, 100 m .. 200 m.
        let ground = ramp_ground(0.01, 3001);
        let chainage_m: Vec<f64> = (0..=20).map(|i| 100.0 + 5.0 * i as f64).collect();
        let deck = deck_from_field(&chainage_m, 0.02, 501, |x, t| [x * 1e-3, -t, 0.25]);
        let field = ExcitationField::new(ground.clone(), Some(deck.clone()));
        // A run ends with the deck data (10 s), not with the longer ground motion.
        assert!((field.duration_s() - 10.0).abs() < 1e-12);
        assert!(field.deck().is_some());
        assert_eq!(field.ground().len(), 3001);

        for t_s in [0.0, 0.013, 4.2, 9.99, 15.0, 29.99, 30.0] {
            for x_m in [
                f64::NEG_INFINITY,
                -5.0,
                50.0,
                99.999_999,
                200.000_001,
                1e6,
                f64::INFINITY,
            ] {
                assert!(!field.on_deck(x_m));
                assert_eq!(
                    field.sample(x_m, t_s),
                    ground.sample(t_s),
                    "x {x_m}, t {t_s}"
                );
            }
        }
        for x_m in [100.0, 137.3, 200.0] {
            assert!(field.on_deck(x_m));
            assert_eq!(field.sample(x_m, 4.21), deck.sample(x_m, 4.21));
            let a = field.sample(x_m, 4.21);
            assert!(max_abs_diff(a, [x_m * 1e-3, -4.21, 0.25]) < 1e-12, "{a:?}");
            // The deck record is over at 10 s while the ground still shakes.
            assert_eq!(field.sample(x_m, 15.0), [0.0; 3]);
            assert_ne!(field.sample(50.0, 15.0), [0.0; 3]);
        }
        assert!(!field.on_deck(f64::NAN));
        assert_eq!(field.sample(f64::NAN, 1.0), [0.0; 3]);
        assert_eq!(field.sample(150.0, f64::NAN), [0.0; 3]);
        assert_eq!(field.sample(50.0, 30.01), [0.0; 3]);

        let road = ExcitationField::new(ground.clone(), None);
        assert!(road.deck().is_none());
        assert!((road.duration_s() - 30.0).abs() < 1e-12);
        for x_m in [-10.0, 100.0, 150.0, 200.0, 1e6] {
            assert!(!road.on_deck(x_m));
            assert_eq!(road.sample(x_m, 12.345), ground.sample(12.345));
        }

        // A deck record longer than the ground record sets the field duration.
        let short_ground = GroundMotion::zeros(0.01, 101);
        assert_eq!(short_ground.peak(), (0.0, 0.0));
        let long = ExcitationField::new(short_ground, Some(deck));
        assert!((long.duration_s() - 10.0).abs() < 1e-12);
        assert_eq!(long.sample(50.0, 0.5), [0.0; 3]);
    }

    #[test]
    fn peak_is_the_largest_magnitude_over_all_components_earliest_on_a_tie() {
        let ground = GroundMotion::new(
            0.5,
            vec![0.0, 1.0, -2.0, 0.0, 0.0],
            vec![0.0, 0.0, 0.0, 0.0, 2.0],
            vec![0.5, -3.0, 0.0, 3.0, 0.0],
        )
        .unwrap();
        assert_eq!(ground.peak(), (0.5, 3.0));
        let y_only =
            GroundMotion::new(0.1, vec![0.0; 4], vec![0.0, 0.0, -4.5, 1.0], vec![0.0; 4]).unwrap();
        assert_eq!(y_only.peak().1, 4.5);
        assert!((y_only.peak().0 - 0.2).abs() < 1e-15);
        assert_eq!(GroundMotion::zeros(0.01, 0).len(), 2);
    }

    #[test]
    fn deck_validation_errors() {
        let ok = [0.0; 6];
        let deck = |chainage: Vec<f64>, dt: f64, x: &[f64], y: &[f64], z: &[f64]| {
            DeckResponse::new(chainage, dt, x, y, z).unwrap_err()
        };
        assert_eq!(
            deck(
                vec![0.0, 10.0, 10.0, 20.0],
                0.1,
                &[0.0; 8],
                &[0.0; 8],
                &[0.0; 8]
            ),
            SimError::ChainageNotIncreasing {
                index: 2,
                chainage_m: 10.0,
                prev_index: 1,
                prev_chainage_m: 10.0
            }
        );
        assert_eq!(
            deck(vec![0.0, 10.0, 5.0], 0.1, &ok, &ok, &ok),
            SimError::ChainageNotIncreasing {
                index: 2,
                chainage_m: 5.0,
                prev_index: 1,
                prev_chainage_m: 10.0
            }
        );
        assert_eq!(
            deck(vec![0.0, 10.0], 0.1, &[0.0; 4], &[0.0; 4], &[0.0; 4]),
            SimError::TooFewDeckNodes { count: 2 }
        );
        assert_eq!(
            deck(vec![], 0.1, &[], &[], &[]),
            SimError::TooFewDeckNodes { count: 0 }
        );
        match deck(vec![0.0, f64::NAN, 20.0], 0.1, &ok, &ok, &ok) {
            SimError::NonFinite {
                series,
                index: 1,
                value,
            } if value.is_nan() => {
                assert_eq!(series, "deck.chainage_m")
            }
            other => panic!("{other:?}"),
        }
        for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            match deck(vec![0.0, 5.0, 20.0], dt, &ok, &ok, &ok) {
                SimError::InvalidParameter { field, .. } => assert_eq!(field, "deck.dt_s"),
                other => panic!("{other:?}"),
            }
        }
        let chainage = || vec![0.0, 5.0, 20.0];
        assert_eq!(
            deck(chainage(), 0.1, &[0.0; 7], &[0.0; 7], &[0.0; 7]),
            SimError::LengthMismatch {
                series: "deck.x".into(),
                actual: 7,
                expected: 9,
                why: "a whole number of time steps of 3 deck nodes each".into()
            }
        );
        assert_eq!(
            deck(chainage(), 0.1, &[0.0; 3], &[0.0; 3], &[0.0; 3]),
            SimError::LengthMismatch {
                series: "deck.x".into(),
                actual: 3,
                expected: 6,
                why: "at least two time steps of 3 deck nodes each".into()
            }
        );
        assert_eq!(
            deck(chainage(), 0.1, &ok, &ok, &[0.0; 9]),
            SimError::LengthMismatch {
                series: "deck.z".into(),
                actual: 9,
                expected: 6,
                why: "one value per time step and deck node, as deck.x".into()
            }
        );
        let mut bad = vec![0.0; 6];
        bad[5] = f64::NAN;
        let err = deck(chainage(), 0.1, &ok, &bad, &ok);
        assert_eq!(
            err.to_string(),
            "deck.y (step 1, node 2): sample 5 is NaN, expected a finite number"
        );
        match err {
            SimError::NonFinite {
                series,
                index: 5,
                value,
            } if value.is_nan() => {
                assert_eq!(series, "deck.y (step 1, node 2)")
            }
            other => panic!("{other:?}"),
        }
        bad[5] = 0.0;
        bad[1] = f64::NEG_INFINITY;
        match deck(chainage(), 0.1, &ok, &ok, &bad) {
            SimError::NonFinite {
                series,
                index: 1,
                value,
            } => {
                assert_eq!(series, "deck.z (step 0, node 1)");
                assert_eq!(value, f64::NEG_INFINITY);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn ground_validation_errors() {
        let ground = |dt: f64, x: Vec<f64>, y: Vec<f64>, z: Vec<f64>| {
            GroundMotion::new(dt, x, y, z).unwrap_err()
        };
        for dt in [0.0, -0.01, f64::NAN, f64::NEG_INFINITY] {
            match ground(dt, vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]) {
                SimError::InvalidParameter { field, .. } => assert_eq!(field, "ground.dt_s"),
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(
            ground(0.01, vec![0.0], vec![0.0], vec![0.0]),
            SimError::LengthMismatch {
                series: "ground.x".into(),
                actual: 1,
                expected: 2,
                why: "at least two samples to interpolate between".into()
            }
        );
        assert_eq!(
            ground(0.01, vec![0.0; 3], vec![0.0; 4], vec![0.0; 3]),
            SimError::LengthMismatch {
                series: "ground.y".into(),
                actual: 4,
                expected: 3,
                why: "one sample per time step, as ground.x".into()
            }
        );
        match ground(0.01, vec![0.0; 3], vec![0.0; 3], vec![0.0, 0.0, f64::NAN]) {
            SimError::NonFinite {
                series,
                index: 2,
                value,
            } if value.is_nan() => assert_eq!(series, "ground.z"),
            other => panic!("{other:?}"),
        }
        match ground(0.01, vec![f64::INFINITY, 0.0], vec![0.0; 2], vec![0.0; 2]) {
            SimError::NonFinite {
                series, index: 0, ..
            } => assert_eq!(series, "ground.x"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn torsion_is_interpolated_like_the_translations_and_validated() {
        let chainage_m = paper_like_chainages_m();
        let n = chainage_m.len();
        let deck = deck_from_field(&chainage_m, 0.01, 3, smooth_field);
        assert!(!deck.has_torsion());
        // A torsional acceleration linear in chainage is reproduced exactly.
        let rx: Vec<f64> = (0..3 * n)
            .map(|i| 0.001 * chainage_m[i % n] + (i / n) as f64)
            .collect();
        let deck = deck.with_torsion(&rx).unwrap();
        assert!(deck.has_torsion());
        let field = ExcitationField::new(GroundMotion::zeros(0.01, 3), Some(deck.clone()));
        let [on, off] = field.sample_points([150.0, -5.0], 0.015);
        assert!((on[3] - (0.15 + 1.5)).abs() < 1e-12, "{on:?}");
        assert_eq!(off[3], 0.0);
        let err = deck.clone().with_torsion(&rx[1..]).unwrap_err();
        assert!(matches!(err, SimError::LengthMismatch { ref series, .. } if series == "deck.rx"));
        let mut bad = rx.clone();
        bad[n + 2] = f64::NAN;
        let err = deck.with_torsion(&bad).unwrap_err().to_string();
        assert!(err.contains("deck.rx (step 1, node 2)"), "{err}");
    }
}
