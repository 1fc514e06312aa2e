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
            supplied: std::array::from_fn(|axis| !recording.missing.contains(&axis)),
            first_recorded_step: lead_rows,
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
    /// The directions the recording supplied (the others move with the ground).
    pub supplied: [bool; 3],
    /// The first step the recording holds (the earlier ones are the structure at rest,
    /// moving with the ground).
    pub first_recorded_step: usize,
}

impl AbsoluteDeck {
    /// Time of the last step, `(steps - 1) * dt`, s.
    pub fn duration_s(&self) -> f64 {
        self.steps.saturating_sub(1) as f64 * self.dt_s
    }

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

/// How the note of an accepted mismatch starts (results on such a deck response repeat it).
pub const MISMATCH_ACCEPTED: &str = "mismatch accepted";

/// What to do with a deck response that ends before the ground motion it is paired with.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
    utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum RecordMismatch {
    /// Refuse it: it was computed under another record, or its analysis was cut short.
    #[default]
    Refuse,
    /// Use it as it is: runs end where its data ends, and the notes say so.
    Accept,
}

/// How a deck response fits the ground motion it is paired with: what a stored deck
/// response records of the record it was computed under.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct RecordFit {
    /// The ground motion's last sample [s].
    pub ground_duration_s: f64,
    /// The ground motion's time step [s].
    pub ground_dt_s: f64,
    /// The deck response's last step [s].
    pub deck_duration_s: f64,
    /// The deck response's time step [s].
    pub deck_dt_s: f64,
    /// The deck response ends before the record and the client accepted it.
    pub mismatch_accepted: bool,
    /// For each direction the deck response supplies and the record moves in, the deck
    /// node that follows the record most closely: a node on a support fixed to the
    /// ground follows it exactly under the record the response was computed under.
    #[serde(default)]
    pub ground_agreement: Vec<GroundAgreement>,
}

/// How closely the deck node that moves most like the ground follows the record, in one
/// direction.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct GroundAgreement {
    /// `X`, `Y` or `Z`.
    pub axis: String,
    /// The node's chainage [m].
    pub chainage_m: f64,
    /// RMS of (node − ground) over the RMS of the ground, over the time both cover.
    pub misfit: f64,
}

/// At or below this misfit a deck node moves with the ground: the print precision of FE
/// output (six digits) and interpolation between different steps stay far below it.
pub const MOVES_WITH_THE_GROUND: f64 = 0.01;

/// For each direction, the deck node following `ground` most closely (see
/// [`RecordFit::ground_agreement`]).
fn ground_agreement(deck: &AbsoluteDeck, ground: &GroundMotion) -> Vec<GroundAgreement> {
    let n = deck.chainage_m.len();
    let end_s = deck.duration_s().min(ground.duration_s());
    let steps: Vec<usize> = (deck.first_recorded_step..deck.steps)
        .take_while(|&k| k as f64 * deck.dt_s <= end_s + 1e-9 * end_s.max(1.0))
        .collect();
    let mut out = Vec::new();
    for axis in 0..3 {
        if !deck.supplied[axis] || steps.is_empty() {
            continue;
        }
        let g: Vec<f64> = steps
            .iter()
            .map(|&k| ground.sample(k as f64 * deck.dt_s)[axis])
            .collect();
        let ground_square: f64 = g.iter().map(|v| v * v).sum();
        if ground_square <= 0.0 {
            continue;
        }
        let accel = &deck.accel[axis];
        let best = (0..n)
            .map(|j| {
                let square: f64 = steps
                    .iter()
                    .zip(&g)
                    .map(|(&k, gk)| (accel[k * n + j] - gk).powi(2))
                    .sum();
                (j, (square / ground_square).sqrt())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((j, misfit)) = best {
            out.push(GroundAgreement {
                axis: ["X", "Y", "Z"][axis].to_owned(),
                chainage_m: deck.chainage_m[j],
                misfit,
            });
        }
    }
    out
}

/// What the agreement says, for the notes.
fn agreement_note(agreement: &[GroundAgreement]) -> Option<String> {
    let percent = |a: &GroundAgreement| format!("{:.3} %", 100.0 * a.misfit);
    let with: Vec<&GroundAgreement> = agreement
        .iter()
        .filter(|a| a.misfit <= MOVES_WITH_THE_GROUND)
        .collect();
    if !with.is_empty() {
        let list: Vec<String> = with
            .iter()
            .map(|a| {
                format!(
                    "{} (the node at {} m, to {})",
                    a.axis,
                    a.chainage_m,
                    percent(a)
                )
            })
            .collect();
        return Some(format!(
            "the deck moves with this record where it is fixed to the ground, in {}: the response was computed under it",
            list.join(", ")
        ));
    }
    let closest = agreement
        .iter()
        .min_by(|a, b| a.misfit.total_cmp(&b.misfit))?;
    Some(format!(
        "no deck node moves with this record (the closest, at {} m in {}, differs by {} of its RMS): right for a deck on bearings or flexible piers; where the deck sits on a support fixed to the ground, the response was computed under another record",
        closest.chainage_m,
        closest.axis,
        percent(closest)
    ))
}

/// Checks that `deck` can be the bridge's answer to `ground`: an analysis of the whole
/// record lasts at least as long as the record, to a step of either (an FE program
/// that records from its first step, or that stops one step early). A deck response
/// that ends sooner was computed under another record or cut short; the runs on it
/// would end where it ends and miss the rest of the shaking, so it is refused unless
/// `mismatch` accepts it. One that goes on after the record holds the bridge's free
/// vibration, which is noted. The time steps may differ (an FE program takes its own).
/// The notes also say whether a deck node moves with the record (a support fixed to the
/// ground), which confirms the pairing, or none does ([`RecordFit::ground_agreement`]).
pub fn record_fit(
    deck: &AbsoluteDeck,
    ground: &GroundMotion,
    mismatch: RecordMismatch,
    file: &str,
) -> Result<(RecordFit, Vec<String>), InputError> {
    let (deck_s, ground_s) = (deck.duration_s(), ground.duration_s());
    let tolerance_s = 2.0 * deck.dt_s.max(ground.dt_s()) + 1e-9 * ground_s;
    let mut fit = RecordFit {
        ground_duration_s: ground_s,
        ground_dt_s: ground.dt_s(),
        deck_duration_s: deck_s,
        deck_dt_s: deck.dt_s,
        mismatch_accepted: false,
        ground_agreement: ground_agreement(deck, ground),
    };
    let short_s = ground_s - deck_s;
    let note = if short_s > tolerance_s {
        let misfit = format!(
            "the deck response lasts {deck_s} s (steps of {} s) and the ground motion {ground_s} s (steps of {} s): it ends {short_s:.3} s before the record",
            deck.dt_s,
            ground.dt_s()
        );
        match mismatch {
            RecordMismatch::Refuse => {
                return Err(InputError::in_file(
                    file,
                    format!(
                        "{misfit}, as a response computed under another record or an analysis cut short does; give the record it was computed under, or accept it as it is with mismatch=accept (on the command line --mismatch accept; runs then end at {deck_s} s)"
                    ),
                ))
            }
            RecordMismatch::Accept => {
                fit.mismatch_accepted = true;
                Some(format!(
                    "{MISMATCH_ACCEPTED}: {misfit}; runs end at {deck_s} s and feel nothing of the record after it"
                ))
            }
        }
    } else if -short_s > tolerance_s {
        Some(format!(
            "the deck response goes on {:.3} s after the record ends ({ground_s} s): the bridge's free vibration, the ground at rest",
            -short_s
        ))
    } else {
        None
    };
    let agreement = agreement_note(&fit.ground_agreement);
    Ok((fit, note.into_iter().chain(agreement).collect()))
}

/// [`absolute_deck`] as the solver's deck response, checked against `ground` by
/// [`record_fit`] (its note, if any, last).
pub fn deck_response(
    recording: &DeckRecording,
    ground: &GroundMotion,
    mismatch: RecordMismatch,
    file: &str,
) -> Result<(DeckResponse, Vec<String>), InputError> {
    let (deck, mut notes) = absolute_deck(recording, ground, file)?;
    let (_, note) = record_fit(&deck, ground, mismatch, file)?;
    notes.extend(note);
    Ok((deck.deck_response(file)?, notes))
}

/// The excitation field of a deck recording under `ground` (or of the road alone).
pub fn excitation_field(
    ground: GroundMotion,
    recording: Option<&DeckRecording>,
    mismatch: RecordMismatch,
    file: &str,
) -> Result<(ExcitationField, Vec<String>), InputError> {
    match recording {
        None => Ok((ExcitationField::new(ground, None), Vec::new())),
        Some(r) => {
            let (deck, notes) = deck_response(r, &ground, mismatch, file)?;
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
            RecordMismatch::Refuse,
            "f",
        )
        .unwrap();
        assert_eq!(abs.sample(10.0, 0.5), [4.0, 4.0, 4.0]);
        let (rel, notes) = deck_response(
            &recording(AccelReference::Relative, 0.0, vec![]),
            &ground(),
            RecordMismatch::Refuse,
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
            RecordMismatch::Refuse,
            "f",
        )
        .unwrap();
        // Row 0 is the structure at rest (the ground), then the recording.
        assert_eq!(deck.sample(0.0, 0.0), [1.0, 2.0, 3.0]);
        assert_eq!(deck.sample(10.0, 0.5), [1.0, 1.0, 3.0]);
        assert_eq!(notes.len(), 3, "{notes:?}");
        assert!(notes[2].starts_with("no deck node moves with this record"));
        let err = deck_response(
            &recording(AccelReference::Absolute, 0.3, vec![]),
            &ground(),
            RecordMismatch::Refuse,
            "f",
        )
        .unwrap_err();
        assert!(err.to_string().contains("starts at 0.3 s"), "{err}");
    }

    /// A ground motion of `seconds` at 0.01 s, at rest.
    fn record_of(seconds: f64) -> GroundMotion {
        let n = (seconds / 0.01).round() as usize + 1;
        GroundMotion::new(0.01, vec![0.0; n], vec![0.0; n], vec![0.0; n]).unwrap()
    }

    fn deck_of(seconds: f64, dt_s: f64) -> AbsoluteDeck {
        let steps = (seconds / dt_s).round() as usize + 1;
        AbsoluteDeck {
            chainage_m: vec![0.0, 10.0],
            dt_s,
            steps,
            accel: [
                vec![0.0; 2 * steps],
                vec![0.0; 2 * steps],
                vec![0.0; 2 * steps],
            ],
            torsion: None,
            supplied: [true; 3],
            first_recorded_step: 0,
        }
    }

    #[test]
    fn a_deck_response_shorter_than_its_record_is_refused_unless_accepted() {
        // The README tour's case: the NGA El Centro file (53.7 s) against OpenSees output
        // computed under a 36.2 s El Centro file.
        let (deck, record) = (deck_of(36.2, 0.02), record_of(53.7));
        let err = record_fit(&deck, &record, RecordMismatch::Refuse, "deck_accel_X.out")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("deck_accel_X.out: the deck response lasts 36.2")
                && err.contains("the ground motion 53.7")
                && err.contains("17.500 s before the record")
                && err.contains("mismatch=accept"),
            "{err}"
        );
        let (fit, note) = record_fit(&deck, &record, RecordMismatch::Accept, "f").unwrap();
        assert!(fit.mismatch_accepted);
        assert!(
            (fit.deck_duration_s - 36.2).abs() < 1e-9
                && (fit.ground_duration_s - 53.7).abs() < 1e-9
        );
        assert!((fit.deck_dt_s, fit.ground_dt_s) == (0.02, 0.01));
        assert!(
            note[0].starts_with("mismatch accepted: ") && note[0].contains("end at 36.2"),
            "{note:?}"
        );
    }

    /// A 20 s record moving in Y, and a deck whose first node sits on a support fixed to
    /// the ground (it moves with the record it was computed under, at its own 0.02 s step)
    /// and whose second swings twice as far.
    #[test]
    fn a_deck_node_on_a_fixed_support_confirms_its_record_and_another_record_is_named() {
        let record = |f: f64| {
            let n = 2001;
            let y: Vec<f64> = (0..n)
                .map(|k| (std::f64::consts::TAU * f * k as f64 * 0.01).sin())
                .collect();
            GroundMotion::new(0.01, vec![0.0; n], y, vec![0.0; n]).unwrap()
        };
        let (own, other) = (record(1.3), record(0.7));
        let mut deck = deck_of(20.0, 0.02);
        deck.supplied = [false, true, false];
        for k in 0..deck.steps {
            let g = own.sample(k as f64 * 0.02)[1];
            deck.accel[1][2 * k] = g;
            deck.accel[1][2 * k + 1] = 2.0 * g;
        }
        let (fit, notes) = record_fit(&deck, &own, RecordMismatch::Refuse, "f").unwrap();
        assert_eq!(fit.ground_agreement.len(), 1);
        let a = &fit.ground_agreement[0];
        assert!(
            a.axis == "Y" && a.chainage_m == 0.0 && a.misfit < 1e-12,
            "{a:?}"
        );
        assert!(
            notes[0].contains(
                "moves with this record where it is fixed to the ground, in Y (the node at 0 m"
            ),
            "{notes:?}"
        );
        // The same response paired with another record of the same length: the duration
        // fits, the supports do not.
        let (fit, notes) = record_fit(&deck, &other, RecordMismatch::Refuse, "f").unwrap();
        assert!(fit.ground_agreement[0].misfit > 0.5, "{fit:?}");
        assert!(
            notes[0].starts_with("no deck node moves with this record (the closest, at 0 m in Y"),
            "{notes:?}"
        );
        // Directions the response does not supply, or the record does not move in, say nothing.
        deck.supplied = [true, false, true];
        let (fit, notes) = record_fit(&deck, &own, RecordMismatch::Refuse, "f").unwrap();
        assert!(
            fit.ground_agreement.is_empty() && notes.is_empty(),
            "{notes:?}"
        );
    }

    #[test]
    fn a_deck_response_as_long_as_its_record_to_a_step_fits_and_a_longer_one_is_noted() {
        let record = record_of(40.0);
        // An FE program that stops a step early, or records from its first step.
        for (seconds, dt_s) in [
            (40.0, 0.01),
            (39.99, 0.01),
            (39.98, 0.01),
            (40.01, 0.005),
            (39.96, 0.02),
        ] {
            let (fit, note) = record_fit(
                &deck_of(seconds, dt_s),
                &record,
                RecordMismatch::Refuse,
                "f",
            )
            .unwrap();
            assert!(
                !fit.mismatch_accepted && note.is_empty(),
                "{seconds} s: {note:?}"
            );
        }
        assert!(record_fit(&deck_of(39.9, 0.01), &record, RecordMismatch::Refuse, "f").is_err());
        // Free vibration after the record.
        let (fit, note) =
            record_fit(&deck_of(50.0, 0.01), &record, RecordMismatch::Refuse, "f").unwrap();
        assert!(!fit.mismatch_accepted);
        assert!(note[0].contains("goes on 10.000 s after the record ends (40 s)"));
    }
}
