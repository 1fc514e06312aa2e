//! Operations: what an expressway operator does with a new earthquake record. Each bridge
//! in service is assessed under the record ([`assess`]: its deck response from its modal
//! model, its current traffic run on it, the risk per vehicle and per section), and a
//! closure policy ([`policy`]) turns the record's intensity and the vehicles' results into
//! advice with its reasons. Pure library code: the service (`service::http::events`,
//! `service::jobs::kinds::event`) stores, queues and pushes it.

pub mod assess;
pub mod policy;
pub mod sections;

pub use assess::{assess, Assessed, BridgeCase, SectionRisk, TrafficRun, VehicleRisk};
pub use policy::{Policy, PolicySpec, Reason, RecordIntensity, RuleMeasure};
pub use sections::{section_at, sections, Section, Support};

use crate::measures::RecordMeasures;

impl RecordIntensity {
    /// The measures the rules read, from a record's measures on the deck axes (X and Y
    /// horizontal, Z vertical).
    pub fn of(measures: &RecordMeasures) -> RecordIntensity {
        let horizontal = || measures.components.iter().filter(|c| !c.vertical);
        let largest = |values: Vec<f64>| values.into_iter().reduce(f64::max);
        RecordIntensity {
            jma_intensity: measures.jma.map(|j| j.reported).filter(|v| v.is_finite()),
            si_cm_s: measures.si_horizontal_vector.map(|s| s.si_cm_s),
            pga_m_s2: largest(horizontal().map(|c| c.pga_m_s2.value).collect()),
            pgv_m_s: largest(horizontal().map(|c| c.pgv_m_s.value).collect()),
        }
    }
}
