//! `lfo`: learning from observation on the Roomba grid world of Ortiz Sobremazas (2015).
//!
//! The data flows one way, and each module knows only those before it:
//! [`world`] (maps, perception, moves) -> [`agents`] (strategies and cloned policies) -> [`trace`]
//! (recording and file I/O) -> `learn` -> `eval` -> `experiment` -> `report`.
//! See `docs/architecture.md` for the tour.
//!
//! # A tour
//!
//! Watch two strategies on the thesis's six training maps, learn one probabilistic automaton (PFA)
//! per strategy, tell which strategy produced a trace recorded on a map none of them saw, then let
//! a PFA act as the agent would and measure how often it predicts the true action.
//!
//! ```
//! use lfo::agents::{Behaviour, MemoryModel, StrategyKind};
//! use lfo::eval::{DistanceSetting, predictive_accuracy, recognize};
//! use lfo::learn::{Learner, PfaParams, PfaPolicy, PfaReading, SequenceModel};
//! use lfo::trace::{Trace, record};
//! use lfo::world::{RandomMapParams, training_maps};
//!
//! # fn main() -> lfo::Result<()> {
//! // The training set: each strategy for 1500 steps on each of the six built-in maps.
//! let maps = training_maps();
//! let watch = |kind: StrategyKind, seed: u64| -> lfo::Result<Vec<Trace>> {
//!     maps.iter()
//!         .map(|map| record(map, &mut kind.build(seed), None, 1500, seed))
//!         .collect()
//! };
//! let crash = watch(StrategyKind::RND_CRASH, 1)?;
//! let zigzag = watch(StrategyKind::RND_ZIGZAG, 2)?;
//!
//! // One PFA per strategy, over the thesis's Model 3 memory (two perceptions, one action).
//! let params = PfaParams::new(MemoryModel::MODEL3);
//! let crash_pfa = params.fit(&crash, "rnd_crash")?;
//! let zigzag_pfa = params.fit(&zigzag, "rnd_zigzag")?;
//!
//! // A trace recorded on a seeded random map none of them saw: the candidate under which it is
//! // most likely is the answer.
//! let unseen = RandomMapParams::default().generate(7)?;
//! let mystery = record(&unseen, &mut StrategyKind::RND_CRASH.build(3), None, 1500, 3)?;
//! let candidates: [&dyn SequenceModel; 2] = [&crash_pfa, &zigzag_pfa];
//! let recognition = recognize(&candidates, &mystery, DistanceSetting::default());
//! assert_eq!(recognition.answer, "rnd_crash");
//! assert_eq!(recognition.tied, ["rnd_crash"]);
//!
//! // Cloning: the PFA, read as a lightly smoothed policy, predicts each action of a fresh trace on a
//! // training map (Equation 8): its agent follows the trace and predicts each step before it sees it.
//! // The true strategy, following the same trace, bounds what any learner can expect; the PFA
//! // comes close.
//! let fresh = record(&maps[2], &mut StrategyKind::RND_CRASH.build(3), None, 1500, 3)?;
//! let clone = PfaPolicy::new(crash_pfa, PfaReading::Smoothed, 1.0)?;
//! let mut rng = lfo::seed::rng(2015, &["tour"]);
//! let accuracy = predictive_accuracy(&mut *clone.agent(0), &fresh, &mut rng);
//! let expected = accuracy.expected_accuracy.expect("a sampled policy has one");
//! let oracle = predictive_accuracy(&mut *StrategyKind::RND_CRASH.build(3), &fresh, &mut rng);
//! let ceiling = oracle.expected_accuracy.expect("a random strategy has one");
//! assert!(0.9 * ceiling < expected && expected < ceiling, "{expected} vs {ceiling}");
//! # Ok(())
//! # }
//! ```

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
