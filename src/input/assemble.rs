//! From what the readers return to what the solver takes: a deck recording and the
//! free-field ground motion become an [`ExcitationField`].

use super::bridge::{AccelReference, DeckRecording};
use super::InputError;
use crate::sim::{DeckResponse, ExcitationField, GroundMotion};

/// The deck response of `recording` in absolute accelerations from t = 0, with notes on
/// what was done to it.
///
/// * Relative accelerations get the ground motion added (sampled at the deck's times).
/// * A direction the recording does not supply moves with the ground (the deck is taken
///   as rigid in that direction), which is noted; a direction neither supplies is at rest.
/// * A recording that starts later than t = 0 (an OpenSees recorder without the initial
///   `record`) starts with the structure at rest: the missing leading rows are the
///   ground motion. A start that is not a whole number of steps is refused.
pub fn absolute_deck(
    recording: &DeckRecording,
    ground: &GroundMotion,
    file: &str,
) -> Result<(AbsoluteDeck, Vec<String>), InputError> {
    let n = recording.n_nodes();
    let dt = recording.dt_s;
    let mut notes = recording.notes.clone();
    let lead = recording.start_time_s / dt;
    let lead_rows = lead.round();
    if recording.start_time_s < 0.0 || (lead - lead_rows).abs() > 1e-6 * lead.max(1.0) {
        return Err(InputError::in_file(
            file,
            format!(
                "the deck record starts at {} s, not at 0 or a whole number of its steps ({dt} s)",
                recording.start_time_s
            ),
        ));
    }
    let lead_rows = lead_rows as usize;
    if lead_rows > 0 {
        notes.push(format!(
            "the deck record starts at {} s: the structure is taken at rest before, moving with the ground",
            recording.start_time_s
        ));
    }
    let steps = recording.n_steps + lead_rows;
    let mut axes: [Vec<f64>; 3] = [
        vec![0.0; steps * n],
        vec![0.0; steps * n],
        vec![0.0; steps * n],
    ];
    for (axis, out) in axes.iter_mut().enumerate() {
        let supplied = !recording.missing.contains(&axis);
        let add_ground = !supplied || recording.reference == AccelReference::Relative;
        if !supplied {
            notes.push(format!(
                "no deck response in {}: the deck moves with the ground in that direction",
                ["X", "Y", "Z"][axis]
            ));
        }
        for k in 0..steps {
            let t = k as f64 * dt;
            let g = ground.sample(t)[axis];
            let row = &mut out[k * n..(k + 1) * n];
            if k < lead_rows {
                row.fill(g);
                continue;
            }
            let src = &recording.accel_m_s2[axis][(k - lead_rows) * n..(k - lead_rows + 1) * n];
            for (o, a) in row.iter_mut().zip(src) {
                *o = if supplied { *a } else { 0.0 } + if add_ground { g } else { 0.0 };
            }
        }
    }
    if recording.reference == AccelReference::Relative {
        notes.push("relative accelerations: the ground motion was added".into());
    }
    let chainage_m: Vec<f64> = recording.nodes.iter().map(|node| node.chainage_m).collect();
    let torsion = recording.accel_rx_rad_s2.as_ref().map(|rx| {
        let mut full = vec![0.0; lead_rows * n];
        full.extend_from_slice(rx);
        full
    });
    Ok((
        AbsoluteDeck {
            chainage_m,
            dt_s: dt,
            steps,
            accel: axes,
            torsion,
        },
        notes,
    ))
}

/// A deck response in absolute accelerations from t = 0: what the solver and the store
/// take.
#[derive(Debug, Clone, PartialEq)]
pub struct AbsoluteDeck {
    /// Node chainages [m], increasing.
    pub chainage_m: Vec<f64>,
    /// Time step [s].
    pub dt_s: f64,
    /// Time steps.
    pub steps: usize,
    /// X, Y, Z accelerations, steps x nodes each (step k, node j at k * nodes + j) [m/s^2].
    pub accel: [Vec<f64>; 3],
    /// Torsional acceleration about X, laid out alike [rad/s^2], when supplied.
    pub torsion: Option<Vec<f64>>,
}

impl AbsoluteDeck {
    /// The solver's deck response; the error names `file`.
    pub fn deck_response(&self, file: &str) -> Result<DeckResponse, InputError> {
        let to_input = |e: crate::sim::SimError| InputError::in_file(file, e.to_string());
        let [x, y, z] = &self.accel;
        let deck =
            DeckResponse::new(self.chainage_m.clone(), self.dt_s, x, y, z).map_err(to_input)?;
        match &self.torsion {
            Some(rx) => deck.with_torsion(rx).map_err(to_input),
            None => Ok(deck),
        }
    }
}

/// [`absolute_deck`] as the solver's deck response.
pub fn deck_response(
    recording: &DeckRecording,
    ground: &GroundMotion,
    file: &str,
) -> Result<(DeckResponse, Vec<String>), InputError> {
    let (deck, notes) = absolute_deck(recording, ground, file)?;
    Ok((deck.deck_response(file)?, notes))
}

/// The excitation field of a deck recording under `ground` (or of the road alone).
pub fn excitation_field(
    ground: GroundMotion,
    recording: Option<&DeckRecording>,
    file: &str,
) -> Result<(ExcitationField, Vec<String>), InputError> {
    match recording {
        None => Ok((ExcitationField::new(ground, None), Vec::new())),
        Some(r) => {
            let (deck, notes) = deck_response(r, &ground, file)?;
            Ok((ExcitationField::new(ground, Some(deck)), notes))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::bridge::DeckNode;

    fn recording(
        reference: AccelReference,
        start_time_s: f64,
        missing: Vec<usize>,
    ) -> DeckRecording {
        let nodes = (0..3)
            .map(|i| DeckNode {
                id: (i + 1).to_string(),
                chainage_m: 10.0 * i as f64,
            })
            .collect();
        let values: Vec<f64> = (0..6).map(|i| i as f64).collect();
        DeckRecording {
            nodes,
            dt_s: 0.5,
            n_steps: 2,
            start_time_s,
            accel_m_s2: [values.clone(), values.clone(), values],
            missing,
            accel_rx_rad_s2: None,
            reference,
            notes: vec![],
        }
    }

    fn ground() -> GroundMotion {
        GroundMotion::new(
            0.5,
            vec![1.0, 1.0, 1.0],
            vec![2.0, 2.0, 2.0],
            vec![3.0, 3.0, 3.0],
        )
        .unwrap()
    }

    #[test]
    fn absolute_is_kept_relative_gets_the_ground() {
        let (abs, _) = deck_response(
            &recording(AccelReference::Absolute, 0.0, vec![]),
            &ground(),
            "f",
        )
        .unwrap();
        assert_eq!(abs.sample(10.0, 0.5), [4.0, 4.0, 4.0]);
        let (rel, notes) = deck_response(
            &recording(AccelReference::Relative, 0.0, vec![]),
            &ground(),
            "f",
        )
        .unwrap();
        assert_eq!(rel.sample(10.0, 0.5), [5.0, 6.0, 7.0]);
        assert!(notes.iter().any(|n| n.contains("ground motion was added")));
    }

    #[test]
    fn missing_directions_move_with_the_ground_and_late_starts_are_padded() {
        let (deck, notes) = deck_response(
            &recording(AccelReference::Absolute, 0.5, vec![2]),
            &ground(),
            "f",
        )
        .unwrap();
        // Row 0 is the structure at rest (the ground), then the recording.
        assert_eq!(deck.sample(0.0, 0.0), [1.0, 2.0, 3.0]);
        assert_eq!(deck.sample(10.0, 0.5), [1.0, 1.0, 3.0]);
        assert_eq!(notes.len(), 2, "{notes:?}");
        let err = deck_response(
            &recording(AccelReference::Absolute, 0.3, vec![]),
            &ground(),
            "f",
        )
        .unwrap_err();
        assert!(err.to_string().contains("starts at 0.3 s"), "{err}");
    }
}
