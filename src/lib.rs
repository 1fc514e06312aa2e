//! quakedrive: which vehicles on a bridge are at risk during an earthquake.
//!
//! The numerical core lives in [`sim`]: a pure library (no I/O, no async, no globals)
//! implementing the vehicle seismic response model of Parajuli, Kiyono and Yatsumoto,
//! "Safety analysis of vehicles running on bridge during an earthquake".
//! `docs/model.md` maps every equation of the paper to the code.
#![warn(missing_docs)]

pub mod bounds;
pub mod cli;
pub mod example;
pub mod input;
pub mod measures;
pub mod modal;
pub mod operations;
pub mod plot;
mod rng;
pub mod service;
pub mod sim;
pub mod study;
pub mod synth;
pub mod viaduct;
