//! How a trained [`Pfa`] acts: the readings of `P(a | q)` the thesis leaves open (issue 4).
//!
//! The thesis prints `P(a | q) = (#(q, a) + |Q|) / (#q + |Q| |Sigma|)`: Equation (5) summed over the
//! `|Q|` successors `q'`. Under Model 3 that adds `|Q| = 1280` pseudo-counts to every action, which
//! drowns the few dozen observations of a context and makes sampling nearly uniform, while the
//! thesis reports 0.95 accuracy for Rnd Crash under Model 3. So the readings are:
//!
//! - [`PfaReading::Printed`]: the printed formula, what [`Pfa`]'s own `Policy` gives.
//! - [`PfaReading::Phi`]: the normalised sum of `phi(q, a, q')` over all `q'`,
//!   `(#out(q, a) + |Q|) / (#out q + |Q| |Sigma|)`, where `#out` counts only steps with a successor
//!   in their episode. It is the printed formula except for each episode's last step (one
//!   observation in 1500), so the two agree to about 1e-4; both are kept to show it.
//! - [`PfaReading::Smoothed`]: Laplace with a light `alpha` (default 1),
//!   `(#(q, a) + alpha) / (#q + |Y| alpha)`, sampled.
//! - [`PfaReading::Argmax`]: the most frequent action of the context (ties to the lowest action
//!   code), a deterministic policy.
//!
//! Every reading of an unseen or incomplete context is uniform over the schema's `|Y|` actions
//! (argmax: the first action), and every distribution is zero past them.
//!
//! **The default is [`PfaReading::Smoothed`]**: the thesis says its PFA is the one stochastic model
//! and that its clones sample (Sections 4.5.1-4.5.2), and of the sampled readings the light smoothing
//! is the closest to its numbers. The experiment's study (`experiment::cloning`, default protocol,
//! seed 2015) measured the mean absolute difference of our PFA column from the thesis's, for
//! Figure 7 Models 1/2/3 and Figure 8 Model 1: smoothed 0.058/0.085/0.148/1.24, argmax
//! 0.070/0.093/0.077/1.51, printed 0.048/0.169/0.438/1.79, phi 0.049/0.164/0.442/1.88. Printed and
//! phi are ruled out by Model 3 (sampling nearly uniform, 0.55-0.79 where the thesis has 0.91-0.95).
//! Argmax comes closer on Figure 7 Model 3 (only a near-deterministic policy reaches the thesis's
//! 0.952 for Rnd Crash), smoothed sampling on Figure 8; so the thesis's Model 3 accuracies suggest
//! it predicted the most likely action there, or smoothed far more lightly than it printed. The
//! report prints the study beside the tables.

use super::pfa::{Pfa, PfaParams};
use crate::agents::{ActionDist, Context, MemoryModel, Policy};
use crate::error::{Error, Result};
use crate::learn::{Encoding, Learner, LearnerParams};
use crate::trace::Trace;
use crate::world::{MAX_ACTIONS, Schema};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// A reading of the PFA's action distribution (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PfaReading {
    /// `(#(q, a) + |Q|) / (#q + |Q| |Sigma|)`, normalised, sampled.
    Printed,
    /// The normalised sum of `phi(q, a, q')` over `q'`, sampled.
    Phi,
    /// `(#(q, a) + alpha) / (#q + |Y| alpha)`, sampled.
    #[default]
    Smoothed,
    /// The most frequent action, deterministic.
    Argmax,
}

impl PfaReading {
    /// Every reading, the default first.
    pub const ALL: [PfaReading; 4] = [
        PfaReading::Smoothed,
        PfaReading::Argmax,
        PfaReading::Printed,
        PfaReading::Phi,
    ];

    pub fn name(self) -> &'static str {
        match self {
            PfaReading::Printed => "printed",
            PfaReading::Phi => "phi",
            PfaReading::Smoothed => "smoothed",
            PfaReading::Argmax => "argmax",
        }
    }
}

impl fmt::Display for PfaReading {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PfaReading {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        PfaReading::ALL
            .into_iter()
            .find(|r| r.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "PFA reading '{s}': expected printed, phi, smoothed or argmax"
                ))
            })
    }
}

/// A [`Pfa`] acting by one [`PfaReading`]. Derefs to the automaton, so it scores traces as the
/// PFA does whatever the reading.
#[derive(Debug, Clone)]
pub struct PfaPolicy {
    pfa: Pfa,
    reading: PfaReading,
    alpha: f64,
}

impl PfaPolicy {
    /// `alpha` is the pseudo-count of [`PfaReading::Smoothed`] (finite, > 0; ignored otherwise).
    pub fn new(pfa: Pfa, reading: PfaReading, alpha: f64) -> Result<Self> {
        check_alpha(alpha)?;
        Ok(PfaPolicy {
            pfa,
            reading,
            alpha,
        })
    }

    pub fn pfa(&self) -> &Pfa {
        &self.pfa
    }

    pub fn reading(&self) -> PfaReading {
        self.reading
    }

    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The same automaton under another reading.
    pub fn with_reading(&self, reading: PfaReading) -> PfaPolicy {
        PfaPolicy {
            pfa: self.pfa.clone(),
            reading,
            alpha: self.alpha,
        }
    }
}

/// The printed reading, as the automaton alone acts.
impl From<Pfa> for PfaPolicy {
    fn from(pfa: Pfa) -> Self {
        PfaPolicy {
            pfa,
            reading: PfaReading::Printed,
            alpha: 1.0,
        }
    }
}

impl std::ops::Deref for PfaPolicy {
    type Target = Pfa;
    fn deref(&self) -> &Pfa {
        &self.pfa
    }
}

/// `f` of each count, in a distribution's entries (the rest zero): no allocation, as a raw
/// model's agent asks once per step.
#[inline]
fn each(counts: &[u64], f: impl Fn(u64) -> f64) -> ActionDist {
    let mut d = [0.0; MAX_ACTIONS];
    for (p, &c) in d.iter_mut().zip(counts) {
        *p = f(c);
    }
    d
}

/// The values (one per action of the schema) over their sum, zeros after; all zero (no evidence)
/// gives the uniform distribution.
fn normalised(values: &[f64]) -> ActionDist {
    crate::learn::features::frequencies(values)
}

impl Policy for PfaPolicy {
    fn label(&self) -> &str {
        self.pfa.label()
    }

    fn memory(&self) -> MemoryModel {
        self.pfa.memory()
    }

    fn distribution(&self, ctx: Context) -> ActionDist {
        let ny = self.pfa.action_count();
        let mut counts = [0u64; MAX_ACTIONS];
        let n = self.pfa.add_action_counts(ctx, &mut counts[..ny]);
        let counts = &counts[..ny];
        match self.reading {
            PfaReading::Printed => self.pfa.distribution(ctx),
            PfaReading::Phi => {
                // sum over q' of phi(q, a, q') = (sum_x' #(q, a, x') + |Q|) / (#out q + |Q| |Sigma|);
                // the shared denominator cancels in the normalisation.
                // |Q| over the automaton's own alphabet, as its phi is smoothed.
                let q = self.pfa.state_count();
                let out = self.pfa.out_counts(ctx);
                normalised(&each(&out[..ny], |c| c as f64 + q)[..ny])
            }
            PfaReading::Smoothed => {
                let denom = n as f64 + ny as f64 * self.alpha;
                each(counts, |c| (c as f64 + self.alpha) / denom)
            }
            PfaReading::Argmax => normalised(&each(counts, |c| c as f64)[..ny]),
        }
    }

    fn is_stochastic(&self) -> bool {
        self.reading != PfaReading::Argmax
    }

    fn schema(&self) -> Arc<Schema> {
        Policy::schema(&self.pfa)
    }
}

/// The PFA learner's settings: the automaton's `|Sigma|` and how it acts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PfaPolicyParams {
    /// Memory model of the states (default Model 3; set per run, not a setting).
    #[serde(skip)]
    pub memory: MemoryModel,
    /// `|Sigma|` in the smoothing: 5 (default) or 4 ([`PfaParams::with_alphabet`]).
    pub alphabet: u8,
    /// How the PFA acts (default [`PfaReading::Smoothed`]).
    pub reading: PfaReading,
    /// The pseudo-count of the smoothed reading (default 1; finite, > 0).
    pub alpha: f64,
}

impl Default for PfaPolicyParams {
    fn default() -> Self {
        let pfa = PfaParams::new(MemoryModel::MODEL3);
        PfaPolicyParams {
            memory: pfa.memory(),
            alphabet: pfa.alphabet(),
            reading: PfaReading::default(),
            alpha: 1.0,
        }
    }
}

impl PfaPolicyParams {
    fn automaton(&self) -> Result<PfaParams> {
        PfaParams::new(self.memory).with_alphabet(self.alphabet)
    }
}

impl Learner for PfaPolicyParams {
    type Model = PfaPolicy;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<PfaPolicy> {
        LearnerParams::check(self)?;
        PfaPolicy::new(
            self.automaton()?.fit(traces, label)?,
            self.reading,
            self.alpha,
        )
    }
}

impl LearnerParams for PfaPolicyParams {
    const USES_ENCODING: bool = false;
    const SCORES_TRACES: bool = true;

    fn set_up(&mut self, memory: MemoryModel, _encoding: Encoding, _seed: u64) {
        self.memory = memory;
    }

    fn check(&self) -> Result<()> {
        self.automaton()?;
        check_alpha(self.alpha)
    }

    fn seed_matters(&self, _traces: &[Trace]) -> bool {
        false
    }
}

fn check_alpha(alpha: f64) -> Result<()> {
    if alpha.is_finite() && alpha > 0.0 {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "pfa alpha must be a finite number > 0, got {alpha}"
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ContextWindow, argmax};
    use crate::learn::{Learner, PfaParams};
    use crate::trace::{Observation, Trace};
    use crate::world::{Action, Perception};

    fn trace(steps: &[(u8, Action)]) -> Trace {
        Trace {
            observations: steps
                .iter()
                .map(|&(x, y)| Observation::new(Perception::from_code(x).unwrap(), y))
                .collect(),
            ..Trace::default()
        }
    }

    fn ctx1(x: u8) -> Context {
        let mut w = ContextWindow::new();
        w.push_perception(Perception::from_code(x).unwrap());
        MemoryModel::MODEL1.context(&w)
    }

    /// Model 1, context x = 1 seen 4 times: up 3, left 1 (the last step of the episode is a `left`
    /// in context 1, so it has no successor).
    fn pfa() -> Pfa {
        let t = trace(&[
            (1, Action::UP),
            (1, Action::UP),
            (2, Action::DOWN),
            (1, Action::UP),
            (1, Action::LEFT),
        ]);
        PfaParams::new(MemoryModel::MODEL1).fit(&[t], "x").unwrap()
    }

    /// `a` is `b` on `b`'s actions and zero after them.
    fn close(a: &ActionDist, b: &[f64]) {
        for (i, &p) in a.iter().enumerate() {
            let want = b.get(i).copied().unwrap_or(0.0);
            assert!((p - want).abs() < 1e-12, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn readings_by_hand() {
        let c = ctx1(1);
        let p = |r| PfaPolicy::new(pfa(), r, 1.0).unwrap();
        // Printed: (#(q,a) + 16) / (4 + 80): up 19, down 16, left 17, right 16, stand 16 (sum 84).
        let printed = p(PfaReading::Printed).distribution(c);
        close(
            &printed,
            &[19. / 84., 16. / 84., 17. / 84., 16. / 84., 16. / 84.],
        );
        // Phi: only 3 of the 4 steps have a successor (up, up, up): up 3 + 16, others 16; sum 83.
        let phi = p(PfaReading::Phi).distribution(c);
        close(
            &phi,
            &[19. / 83., 16. / 83., 16. / 83., 16. / 83., 16. / 83.],
        );
        // Smoothed alpha = 1: (#(q,a) + 1) / (4 + 5).
        let sm = p(PfaReading::Smoothed).distribution(c);
        close(&sm, &[4. / 9., 1. / 9., 2. / 9., 1. / 9., 1. / 9.]);
        let half = PfaPolicy::new(pfa(), PfaReading::Smoothed, 0.5).unwrap();
        close(
            &half.distribution(c),
            &[3.5 / 6.5, 0.5 / 6.5, 1.5 / 6.5, 0.5 / 6.5, 0.5 / 6.5],
        );
        let am = p(PfaReading::Argmax);
        assert_eq!(argmax(&am.distribution(c)), Action::UP);
        assert!(!am.is_stochastic());
        assert!(p(PfaReading::Smoothed).is_stochastic());
        // Unseen context: uniform under every reading.
        for r in PfaReading::ALL {
            close(&p(r).distribution(ctx1(9)), &[0.2; 5]);
        }
        assert!(PfaPolicy::new(pfa(), PfaReading::Smoothed, 0.0).is_err());
    }

    /// Model 3 with the thesis-compatible alphabet: `|Q| = 16^2 4 = 1024` pseudo-counts, not 1280.
    /// Perceptions 1, 2, 1, 2, 1 with actions up, down, up, down, left: the state
    /// `q = (x = 2, y = down, x = 1)` is seen twice, up (with a successor) and left (the last step).
    #[test]
    fn readings_use_the_automatons_alphabet_under_model3() {
        let t = trace(&[
            (1, Action::UP),
            (2, Action::DOWN),
            (1, Action::UP),
            (2, Action::DOWN),
            (1, Action::LEFT),
        ]);
        let m3 = MemoryModel::MODEL3;
        let mut w = ContextWindow::new();
        w.push_perception(Perception::from_code(2).unwrap());
        w.push_action(Action::DOWN);
        w.push_perception(Perception::from_code(1).unwrap());
        let q = m3.context(&w);
        for (alphabet, states) in [(4u8, 1024.0), (5, 1280.0)] {
            let pfa = PfaParams::new(m3)
                .with_alphabet(alphabet)
                .unwrap()
                .fit(std::slice::from_ref(&t), "x")
                .unwrap();
            assert_eq!(pfa.state_count(), states);
            assert_eq!(pfa.action_counts(q).0[..5], [1, 0, 1, 0, 0]);
            assert_eq!(pfa.action_counts(q).1, 2);
            let reading = |r| PfaPolicy::new(pfa.clone(), r, 1.0).unwrap().distribution(q);
            // Phi: only the `up` has a successor, so up gets 1 + |Q|, the others |Q|.
            let phi_sum = 5.0 * states + 1.0;
            let mut want = [states / phi_sum; 5];
            want[0] = (states + 1.0) / phi_sum;
            close(&reading(PfaReading::Phi), &want);
            // Printed: up and left seen once each.
            let printed_sum = 5.0 * states + 2.0;
            let mut want = [states / printed_sum; 5];
            want[0] = (states + 1.0) / printed_sum;
            want[2] = (states + 1.0) / printed_sum;
            close(&reading(PfaReading::Printed), &want);
        }
    }

    #[test]
    fn printed_is_the_automatons_own_policy() {
        let a = pfa();
        let p: PfaPolicy = a.clone().into();
        for x in 0..16 {
            assert_eq!(p.distribution(ctx1(x)), a.distribution(ctx1(x)));
        }
    }

    #[test]
    fn reading_names_round_trip() {
        for r in PfaReading::ALL {
            assert_eq!(r.name().parse::<PfaReading>().unwrap(), r);
            assert_eq!(serde_json::to_string(&r).unwrap(), format!("\"{r}\""));
        }
        assert!("laplace".parse::<PfaReading>().is_err());
    }
}
