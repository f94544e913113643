//! Drift: Crash whose turns grow random with time, the thesis's "non-stationary type" behaviour in
//! its plainest form.

use super::crash::Crash;
use super::{ActionSet, BehaviourType, Rule, StrategyInfo};
use crate::agents::ActionDist;
use crate::world::{Action, MAX_ACTIONS, Perception};

pub static DRIFT: StrategyInfo = StrategyInfo {
    name: "drift",
    title: "Drift",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: None,
    build: |seed| DRIFT.agent(Drift::default(), seed),
};

/// The step from which Drift is as random as it gets: the thesis's trace length.
pub const DRIFT_STEPS: u32 = 1500;
/// How random it gets: the probability of a random move instead of Crash's.
pub const MAX_RANDOM: f64 = 0.5;

/// At step `t` (from 0), with probability `p(t) = 0.5 * min(t, 1500) / 1500` a move drawn uniformly
/// among the free ones, otherwise Crash's move. The state is Crash's (the previous move) and the
/// step count.
#[derive(Debug, Clone, Copy, Default)]
pub struct Drift {
    crash: Crash,
    t: u32,
}

impl Drift {
    /// The probability of a random move at this step.
    pub fn randomness(&self) -> f64 {
        MAX_RANDOM * f64::from(self.t.min(DRIFT_STEPS)) / f64::from(DRIFT_STEPS)
    }
}

impl Rule for Drift {
    fn options(&self, x: Perception) -> ActionSet {
        let crash = self.crash.options(x);
        if self.t == 0 {
            crash
        } else {
            // Crash's move is free (or `stand` when boxed in, the free moves' set then too).
            ActionSet::free_moves(x)
        }
    }

    fn weights(&self, x: Perception) -> Option<ActionDist> {
        let p = self.randomness();
        let crash = self.crash.options(x).uniform();
        let free = ActionSet::free_moves(x).uniform();
        let mut d = [0.0; MAX_ACTIONS];
        for i in 0..MAX_ACTIONS {
            d[i] = (1.0 - p) * crash[i] + p * free[i];
        }
        Some(d)
    }

    fn update(&mut self, x: Perception, y: Action) {
        self.crash.update(x, y);
        self.t = self.t.saturating_add(1);
    }

    fn reset(&mut self) {
        *self = Drift::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn randomness_grows_from_zero_to_a_half_by_hand() {
        let x = |code| Perception::from_code(code).unwrap();
        let mut d = Drift::default();
        // step 0: Crash's first move, right, for sure
        assert_eq!(d.weights(x(0)).unwrap()[..5], [0.0, 0.0, 0.0, 1.0, 0.0]);
        for _ in 0..750 {
            d.update(x(0), Action::RIGHT);
        }
        // step 750: p = 0.25; open floor, going right: 0.75 + 0.25 / 4 for right, 1/16 the others
        assert_eq!(d.randomness(), 0.25);
        let w = d.weights(x(0)).unwrap();
        assert_eq!(w[..5], [0.0625, 0.0625, 0.0625, 0.8125, 0.0]);
        for _ in 0..5000 {
            d.update(x(0), Action::RIGHT);
        }
        assert_eq!(d.randomness(), 0.5);
        // right blocked: Crash turns to down; the random half spreads over up, down, left
        let w = d.weights(x(1)).unwrap();
        let third = 0.5 / 3.0;
        assert_eq!(w[..5], [third, 0.5 + third, third, 0.0, 0.0]);
        assert_eq!(d.options(x(1)), ActionSet::free_moves(x(1)));
    }
}
