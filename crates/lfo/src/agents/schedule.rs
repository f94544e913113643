//! A behaviour that switches: strategy A for so many steps, then B, then C (`lfo simulate
//! --schedule`), so that segmentation has traces whose true segments are known.

use super::{ActionDist, Strategy, StrategyKind};
use crate::error::{Error, Result};
use crate::world::{Action, Perception};

/// Strategies and how many steps each runs, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schedule {
    parts: Vec<(StrategyKind, usize)>,
}

impl Schedule {
    /// A schedule of at least one part, each of at least one step.
    pub fn new(parts: Vec<(StrategyKind, usize)>) -> Result<Schedule> {
        if parts.is_empty() {
            return Err(Error::Invalid(
                "a schedule needs at least one part (strategy:steps)".into(),
            ));
        }
        if let Some((k, _)) = parts.iter().find(|(_, n)| *n == 0) {
            return Err(Error::Invalid(format!(
                "schedule part {k}:0: expected at least 1 step"
            )));
        }
        Ok(Schedule { parts })
    }

    /// `spiral:300,wall_follow:400,rnd_crash:500`.
    pub fn parse(text: &str) -> Result<Schedule> {
        let parts = text
            .split(',')
            .map(|part| {
                let part = part.trim();
                let (name, steps) = part.split_once(':').ok_or_else(|| {
                    Error::Invalid(format!(
                        "schedule part '{part}': expected STRATEGY:STEPS, e.g. spiral:300"
                    ))
                })?;
                let kind: StrategyKind = name.trim().parse()?;
                let steps = steps.trim().parse::<usize>().map_err(|_| {
                    Error::Invalid(format!(
                        "schedule part '{part}': '{steps}' is not a whole number of steps"
                    ))
                })?;
                Ok((kind, steps))
            })
            .collect::<Result<Vec<_>>>()?;
        Schedule::new(parts)
    }

    pub fn parts(&self) -> &[(StrategyKind, usize)] {
        &self.parts
    }

    /// The steps of the whole schedule.
    pub fn steps(&self) -> usize {
        self.parts.iter().map(|(_, n)| n).sum()
    }

    /// Each part's strategy and first step.
    pub fn starts(&self) -> impl Iterator<Item = (StrategyKind, usize)> + '_ {
        self.parts.iter().scan(0, |at, &(k, n)| {
            let start = *at;
            *at += n;
            Some((k, start))
        })
    }

    /// An agent that runs the schedule, each part's strategy with its own seed.
    pub fn agent(&self, seed: u64) -> ScheduledAgent {
        let mut agent = ScheduledAgent {
            parts: self.parts.clone(),
            agents: Vec::new(),
            current: 0,
            done: 0,
        };
        agent.reset(seed);
        agent
    }
}

/// A [`Schedule`] acting: the current part's agent acts; after the last part it keeps acting as the
/// last one. Every part's agent observes every step, its own or another's, so a part starts from
/// the state the trace so far put its strategy in: exactly what a model of that behaviour sees
/// when it follows the whole trace, so the true strategies are an exact oracle for segmentation.
pub struct ScheduledAgent {
    parts: Vec<(StrategyKind, usize)>,
    agents: Vec<Box<dyn Strategy>>,
    current: usize,
    /// Steps done in the current part.
    done: usize,
}

impl ScheduledAgent {
    /// The strategy acting now.
    pub fn active(&self) -> StrategyKind {
        self.parts[self.current].0
    }

    fn advance(&mut self) {
        self.done += 1;
        if self.done >= self.parts[self.current].1 && self.current + 1 < self.parts.len() {
            self.current += 1;
            self.done = 0;
        }
    }
}

impl Strategy for ScheduledAgent {
    fn name(&self) -> &str {
        "schedule"
    }

    fn reset(&mut self, seed: u64) {
        self.agents = self
            .parts
            .iter()
            .enumerate()
            .map(|(i, (k, _))| k.build(crate::seed::derive(seed, &["schedule", &i.to_string()])))
            .collect();
        self.current = 0;
        self.done = 0;
    }

    fn step(&mut self, x: Perception) -> Action {
        let a = self.agents[self.current].step(x);
        for (i, agent) in self.agents.iter_mut().enumerate() {
            if i != self.current {
                agent.observe(x, a);
            }
        }
        self.advance();
        a
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        self.agents[self.current].action_probs(x)
    }

    fn observe(&mut self, x: Perception, y: Action) {
        for agent in &mut self.agents {
            agent.observe(x, y);
        }
        self.advance();
    }

    fn is_stochastic(&self) -> bool {
        self.parts.iter().any(|(k, _)| k.is_stochastic())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::RandomMapParams;

    #[test]
    fn parses_and_refuses() {
        let s = Schedule::parse("spiral:300, wall_follow:400,rnd_crash:5").unwrap();
        assert_eq!(s.steps(), 705);
        let starts: Vec<(StrategyKind, usize)> = s.starts().collect();
        assert_eq!(
            starts,
            [
                (StrategyKind::SPIRAL, 0),
                (StrategyKind::WALL_FOLLOW, 300),
                (StrategyKind::RND_CRASH, 700)
            ]
        );
        for (bad, says) in [
            ("spiral", "STRATEGY:STEPS"),
            ("spiral:x", "not a whole number"),
            ("jump:3", "unknown strategy"),
            ("spiral:0", "at least 1 step"),
        ] {
            let err = Schedule::parse(bad).unwrap_err().to_string();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }

    /// Each part acts as its strategy does after following the trace so far: the run of part two
    /// equals a crash agent's that observed part one.
    #[test]
    fn each_part_acts_as_its_strategy_after_following_the_trace() {
        let map = RandomMapParams::default().generate(2).unwrap();
        let s = Schedule::parse("walk:50,crash:80").unwrap();
        let mut agent = s.agent(7);
        let mut crash = StrategyKind::CRASH.build(0);
        let mut pos = map.start().unwrap();
        for _ in 0..50 {
            assert_eq!(agent.active(), StrategyKind::WALK);
            let x = map.perceive(pos);
            let y = agent.step(x);
            crash.observe(x, y);
            pos = map.step(pos, y);
        }
        for _ in 0..80 {
            assert_eq!(agent.active(), StrategyKind::CRASH);
            let x = map.perceive(pos);
            let y = agent.step(x);
            assert_eq!(y, crash.step(x));
            pos = map.step(pos, y);
        }
        assert!(!agent.is_stochastic());
    }
}
