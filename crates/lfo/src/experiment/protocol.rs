//! The data of the thesis's protocol (Sections 4.3-4.5): the training set and the two testing groups.

use super::check;
use crate::agents::StrategyKind;
use crate::error::{Error, Result};
use crate::seed;
use crate::trace::{Sensing, Trace, record_sensing, sensed_training_traces};
use crate::world::{Map, RandomMapParams, Sensor};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What every experiment is trained and tested on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Protocol {
    /// The master seed: every map, trace and learner draws a stream derived from it.
    pub seed: u64,
    /// Observations per trace (the thesis: 1500).
    pub steps: usize,
    /// The training maps by name (the thesis: all six).
    pub training_maps: Vec<String>,
    /// Random maps of Testing Group 1 (the thesis: 3) and Group 2 (the thesis: 100).
    pub group1: usize,
    pub group2: usize,
    /// The strategies trained and tested, in table order (the thesis: its six). A config gives a
    /// list of names, or one string as `--strategies` takes it: `all`, `thesis`, `walk,spiral`.
    #[serde(deserialize_with = "strategy_list")]
    pub strategies: Vec<StrategyKind>,
    /// How the random test maps are drawn. The thesis does not say how many obstacles; we use 300
    /// single cells and 4 rectangles with every free cell reachable (the conformance files' generator).
    pub test_maps: RandomMapParams,
}

impl Default for Protocol {
    fn default() -> Self {
        Protocol {
            seed: 2015,
            steps: 1500,
            training_maps: crate::world::TRAINING_MAPS
                .iter()
                .map(|(n, _)| n.to_string())
                .collect(),
            group1: 3,
            group2: 100,
            strategies: StrategyKind::thesis().to_vec(),
            test_maps: RandomMapParams {
                obstacles: 300,
                rects: 4,
                connected: true,
                ..RandomMapParams::default()
            },
        }
    }
}

/// [`Protocol::strategies`] from a list of names or one string ([`StrategyKind::parse_list`]).
pub(super) fn strategy_list<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> std::result::Result<Vec<StrategyKind>, D::Error> {
    struct Names;
    impl<'de> serde::de::Visitor<'de> for Names {
        type Value = Vec<StrategyKind>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a list of strategy names, or \"all\", \"thesis\" or \"a,b,c\"")
        }
        fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<Self::Value, E> {
            StrategyKind::parse_list(s).map_err(E::custom)
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> std::result::Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(k) = seq.next_element()? {
                out.push(k);
            }
            Ok(out)
        }
    }
    deserializer.deserialize_any(Names)
}

/// A testing group of random maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Group {
    One,
    Two,
}

impl Group {
    fn name(self) -> &'static str {
        match self {
            Group::One => "group1",
            Group::Two => "group2",
        }
    }
}

/// One test trace: which strategy made it on which map of its group.
#[derive(Debug, Clone)]
pub struct TestTrace {
    pub strategy: StrategyKind,
    pub map_index: usize,
    pub trace: Trace,
}

impl Protocol {
    /// Checks every setting, naming its key (`protocol.steps`) in the error.
    pub fn validate(&self) -> Result<()> {
        check::at_least("protocol.steps", self.steps as u64, 2)?;
        check::distinct_non_empty("protocol.training_maps", &self.training_maps)?;
        let names: Vec<&str> = self.strategies.iter().map(|k| k.name()).collect();
        check::distinct_non_empty("protocol.strategies", &names)?;
        for name in &self.training_maps {
            check::keyed("protocol.training_maps", crate::world::load_map(name))?;
        }
        for (key, n) in [
            ("protocol.group1", self.group1),
            ("protocol.group2", self.group2),
        ] {
            if n == 0 {
                return Err(Error::Invalid(format!(
                    "{key}: expected at least 1 map in the testing group, got 0"
                )));
            }
        }
        // The generator checks its own parameters; a first draw shows whether they can be met.
        check::keyed("protocol.test_maps", self.test_maps.generate(self.seed))
    }

    /// The training maps, loaded.
    pub fn training_maps(&self) -> Result<Vec<Map>> {
        self.training_maps
            .iter()
            .map(|n| crate::world::load_map(n))
            .collect()
    }

    /// The training traces of every strategy: one episode per training map (9000 observations per
    /// strategy on the thesis's protocol).
    pub fn training_set(&self) -> Result<Vec<(StrategyKind, Vec<Trace>)>> {
        self.sensed_training_set(Sensor::Bits4, self.steps)
    }

    /// [`Protocol::training_set`] recorded by `sensor`, with `steps` observations per map (the
    /// strategies act on bits4, so every sensor records the same runs).
    pub fn sensed_training_set(
        &self,
        sensor: Sensor,
        steps: usize,
    ) -> Result<Vec<(StrategyKind, Vec<Trace>)>> {
        let maps = self.training_maps()?;
        self.strategies
            .par_iter()
            .map(|&k| {
                let traces = sensed_training_traces(k, &maps, steps, self.seed, sensor)?;
                Ok((k, traces))
            })
            .collect()
    }

    /// The random maps of a testing group.
    pub fn test_maps(&self, group: Group) -> Result<Vec<Map>> {
        let n = match group {
            Group::One => self.group1,
            Group::Two => self.group2,
        };
        (0..n)
            .into_par_iter()
            .map(|i| {
                let s = seed::derive(self.seed, &["map", group.name(), &i.to_string()]);
                Ok(self
                    .test_maps
                    .generate(s)?
                    .with_name(format!("{}-{i}", group.name())))
            })
            .collect()
    }

    /// Every strategy's trace on every map of the group, map-major (all six strategies on map 0,
    /// then on map 1, ...).
    pub fn test_traces(&self, group: Group, maps: &[Map]) -> Result<Vec<TestTrace>> {
        self.sensed_test_traces(group, maps, Sensor::Bits4)
    }

    /// [`Protocol::test_traces`] recorded by `sensor` (the same runs, the sensor's perceptions).
    pub fn sensed_test_traces(
        &self,
        group: Group,
        maps: &[Map],
        sensor: Sensor,
    ) -> Result<Vec<TestTrace>> {
        let sensing = Sensing {
            acts_on: Sensor::Bits4,
            records: sensor,
        };
        let jobs: Vec<(usize, StrategyKind)> = (0..maps.len())
            .flat_map(|i| self.strategies.iter().map(move |&k| (i, k)))
            .collect();
        jobs.par_iter()
            .map(|&(i, k)| {
                let s = seed::derive(self.seed, &["test", group.name(), &i.to_string(), k.name()]);
                let mut agent = k.build(s);
                let trace = record_sensing(&maps[i], &mut agent, sensing, None, self.steps, s)?
                    .labelled(Some(k.name()), Some(maps[i].name()), None);
                Ok(TestTrace {
                    strategy: k,
                    map_index: i,
                    trace,
                })
            })
            .collect()
    }
}

/// Everything the experiments train and test on, made once.
#[derive(Debug, Clone)]
pub struct ProtocolData {
    pub training: Vec<(StrategyKind, Vec<Trace>)>,
    pub group1_maps: Vec<Map>,
    pub group1: Vec<TestTrace>,
    pub group2_maps: Vec<Map>,
    pub group2: Vec<TestTrace>,
}

impl Protocol {
    /// The training set and both testing groups (maps and traces).
    pub fn prepare(&self) -> Result<ProtocolData> {
        self.validate()?;
        let group1_maps = self.test_maps(Group::One)?;
        let group2_maps = self.test_maps(Group::Two)?;
        Ok(ProtocolData {
            training: self.training_set()?,
            group1: self.test_traces(Group::One, &group1_maps)?,
            group2: self.test_traces(Group::Two, &group2_maps)?,
            group1_maps,
            group2_maps,
        })
    }
}

/// The smaller protocol of `--quick`: 2 + 12 random maps, 500 observations per trace.
pub fn quick(mut p: Protocol) -> Protocol {
    p.steps = p.steps.min(500);
    p.group1 = p.group1.min(2);
    p.group2 = p.group2.min(12);
    p
}
