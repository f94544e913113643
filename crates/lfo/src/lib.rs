//! `lfo`: learning from observation on the Roomba grid world of Ortiz Sobremazas (2015).
//!
//! The data flows one way, and each module knows only those before it:
//! [`world`] (maps, perception, moves) -> [`agents`] (strategies and cloned policies) -> [`trace`]
//! (recording and file I/O) -> `learn` -> `eval` -> `experiment` -> `report`.
//! See `docs/architecture.md` for the tour.

pub mod error;
pub mod fsio;
pub mod seed;

pub mod agents;
pub mod eval;
pub mod experiment;
pub mod learn;
pub mod report;
pub mod trace;
pub mod world;

pub use error::{Error, Result};
