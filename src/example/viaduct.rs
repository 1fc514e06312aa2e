//! The embedded default: a continuous concrete viaduct that the built-in finite-element
//! model ([`crate::viaduct`]) builds, shaken by a synthetic Kanai–Tajimi record
//! ([`crate::synth`]), its deck response by modal superposition ([`crate::modal`]). All
//! from code, deterministic; the service stores it on first start and runs jobs on it
//! as the field `"viaduct"`.
//!
//! The built-in model cannot represent the paper's cable-stayed bridge (no cables or
//! towers), so the default is a viaduct of the paper's length and deck node count:
//! 18 spans of 73.9 m (1330 m), 91 deck nodes 14.8 m apart, a box girder on 25 m
//! columns, expansion bearings at the abutments.

use crate::input::assemble::absolute_deck;
use crate::input::bridge::DeckRecording;
use crate::modal::{deck_response, Integrator, ModalOptions};
use crate::sim::{ExcitationField, GroundMotion};
use crate::synth::{synthesize, Envelope, Filter, SyntheticSpec};
use crate::viaduct::{build, Column, Section, Support, Viaduct, ViaductSpec};

/// Length of the default viaduct [m], the paper's bridge's.
pub const LENGTH_M: f64 = 1330.0;
/// Its spans.
pub const SPANS: usize = 18;

/// The viaduct: a prestressed concrete box girder (E 33 GPa, 7.5 m², 20 t/m with
/// surfacing) on square 3 m columns 25 m tall, monolithic; rollers at the abutments.
pub fn viaduct_spec() -> ViaductSpec {
    let column = Column {
        height_m: 25.0,
        e_pa: 3.0e10,
        g_pa: 1.25e10,
        a_m2: 9.0,
        i_x_m4: 6.75,
        i_y_m4: 6.75,
        j_m4: 11.4,
        mass_kg_m: 22_500.0,
        // One element: the default as it was first stored, so that every reference
        // computed on it holds (docs/model.md, "Built-in viaduct").
        elements: Some(1),
        bearing: None,
        lumped_mass_kg: None,
        rotary_inertia_kg_m2: None,
    };
    let mut supports = vec![Support::ROLLER];
    supports.extend(std::iter::repeat_n(Support::Column(column), SPANS - 1));
    supports.push(Support::ROLLER);
    ViaductSpec {
        spans_m: vec![LENGTH_M / SPANS as f64; SPANS],
        section: Section {
            e_pa: 3.3e10,
            g_pa: 1.4e10,
            a_m2: 7.5,
            i_y_m4: 6.0,
            i_z_m4: 60.0,
            j_m4: 12.0,
        },
        mass_kg_m: 20_000.0,
        torsional_inertia_kg_m: None,
        supports,
        node_spacing_m: 15.0,
        damping_ratio: Some(0.05),
        damping: None,
        max_frequency_hz: 50.0,
        max_modes: None,
    }
}

/// The record: Kanai–Tajimi firm ground (2.5 Hz, ζ 0.6, Tajimi's values), Saragoni–Hart
/// envelope, 30 s at 0.01 s, PGA 3.0 m/s² in X and Y and 2.0 m/s² vertically, seed 1330.
pub fn record_spec() -> SyntheticSpec {
    SyntheticSpec {
        dt_s: 0.01,
        duration_s: 30.0,
        filter: Filter::KanaiTajimi {
            f_g_hz: 2.5,
            zeta_g: 0.6,
        },
        envelope: Envelope::SaragoniHart {
            epsilon: 0.2,
            eta: 0.05,
        },
        pga_m_s2: [3.0, 3.0, 2.0],
        seed: 1330,
        match_spectrum: None,
    }
}

/// The whole default: record, viaduct, and the deck's response to the record.
pub struct ExampleViaduct {
    /// The synthetic record on the deck axes.
    pub ground: GroundMotion,
    /// The generator's notes on it.
    pub ground_notes: Vec<String>,
    /// The viaduct's modal model and eigen-solution report.
    pub viaduct: Viaduct,
    /// The deck's absolute accelerations at its nodes.
    pub deck: DeckRecording,
}

/// Builds the default (about 0.1 s).
///
/// # Errors
///
/// Only if this code is broken (the inputs are fixed): the failing step's message.
pub fn build_example() -> Result<ExampleViaduct, String> {
    let made = synthesize(&record_spec()).map_err(|e| format!("synthetic record: {e}"))?;
    let ground_notes = made.notes;
    let [x, y, z] = made.accel_m_s2;
    let ground = GroundMotion::new(made.dt_s, x, y, z).map_err(|e| e.to_string())?;
    let viaduct = build(&viaduct_spec()).map_err(|e| format!("viaduct: {e}"))?;
    let deck = deck_response(
        &viaduct.model,
        ground.dt_s(),
        [
            ground.component(0),
            ground.component(1),
            ground.component(2),
        ],
        &ModalOptions {
            integrator: Integrator::Exact,
            ..Default::default()
        },
    )
    .map_err(|e| format!("deck response: {e}"))?;
    Ok(ExampleViaduct {
        ground,
        ground_notes,
        viaduct,
        deck,
    })
}

/// The default as an excitation field, for the command line.
///
/// # Errors
///
/// As [`build_example`].
pub fn viaduct_field() -> Result<ExcitationField, String> {
    let example = build_example()?;
    let (deck, _) =
        absolute_deck(&example.deck, &example.ground, "viaduct").map_err(|e| e.to_string())?;
    let deck = deck.deck_response("viaduct").map_err(|e| e.to_string())?;
    Ok(ExcitationField::new(example.ground, Some(deck)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_the_papers_length_with_its_node_count_and_enough_modes() {
        let e = build_example().unwrap();
        let nodes = &e.viaduct.model.nodes;
        assert_eq!(nodes.len(), 91);
        assert!((nodes[90].chainage_m - LENGTH_M).abs() < 1e-9);
        // Every direction's moving mass is at least 90 % in the modes below 50 Hz.
        let share = e.viaduct.report.effective_mass_share;
        assert!(share.iter().all(|s| *s > 0.9), "{share:?}");
        // Deterministic: built twice, the same bits.
        let again = build_example().unwrap();
        assert_eq!(again.deck.accel_m_s2, e.deck.accel_m_s2);
        // The deck ends ride on rollers: laterally they move with the ground.
        let steps = e.deck.n_steps;
        let y = &e.deck.accel_m_s2[1];
        let ground_y = e.ground.component(1);
        for k in 0..steps.min(ground_y.len()) {
            assert!((y[k * 91] - ground_y[k]).abs() < 1e-9 * (1.0 + ground_y[k].abs()));
        }
        viaduct_field().unwrap();
    }
}
