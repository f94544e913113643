//! The automata: models that act and also give a probability to a whole trace
//! ([`SequenceModel`](super::SequenceModel)), with the sparse count stores they share.
//!
//! - [`pfa`]: the thesis's probabilistic finite automaton.
//! - [`pfa_policy`]: how a PFA acts (the readings of `P(a | q)`).
//! - [`transducer`]: the probabilistic transducer the thesis names as future work.
//! - [`ctx`]: the context learner, whose history features are chosen per strategy.
//! - [`counts`]: the sparse count stores.

pub mod counts;
pub mod ctx;
pub mod iohmm;
pub mod pfa;
pub mod pfa_policy;
pub mod smm;
pub mod transducer;
