//! The sensor study (issue 9): the thesis's recognition and cloning protocols with each built-in
//! sensor. Does a richer sensor than the bumper tell the twins apart (Walk / Rnd Walk, Crash /
//! Rnd Crash, ZigZag / Rnd ZigZag), and at what cost in data?
//!
//! **Same runs, other perceptions.** The thesis's strategies act on their bumper whatever the
//! sensor (see [`Sensing`](crate::trace::Sensing)), so every sensor records the same training and
//! test runs (the protocol's seeds) and only the recorded perceptions differ: a difference between
//! sensors is the sensor's, not the data's. For the same reason the oracle (the true strategies'
//! exact likelihoods, and their predictive accuracy) follows each trace through the bumper reading
//! its perceptions contain ([`Sensor::bits4_of`]) and is the same for every sensor: it is the
//! ceiling no sensor moves.
//!
//! **Cells.** Recognition: the mean diagonal of the Group 2 confusion matrix (the share of each
//! strategy's traces recognised as itself, averaged over strategies), per learner that scores
//! traces, with the models trained as [`super::recognition`] trains them (same seeds, the config's
//! distance), and the share of each twin's traces taken for its twin. Cloning: predictive
//! accuracy (Equation 8) on Group 1, averaged over strategies, per learner and training size (the
//! training observations per strategy, spread evenly over the training maps), with the models
//! trained and sampled as [`super::cloning`] does (same seeds): at the protocol's own size the
//! bits4 cells are the cloning and recognition experiments' numbers.

use super::check;
use super::matrix::{Key, LearnerColumn, Matrix};
use super::oracle::oracle_recognition;
use super::protocol::{Group, Protocol, TestTrace};
use super::recognition::{RecognitionSettings, train_recognisers};
use super::trained::Trained;
use crate::agents::{Behaviour, MemoryModel, StrategyKind};
use crate::error::{Error, Result};
use crate::eval::{predictive_accuracy, recognize};
use crate::learn::{AnyModel, Encoding, LearnerKind, LearnerSettings, PfaPolicyParams, train};
use crate::seed;
use crate::trace::{Observation, Trace, bits4_schema};
use crate::world::{Map, Sensor};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

impl Key for Sensor {
    fn label(&self) -> String {
        self.name().to_owned()
    }
}

/// What the sensor study runs (`[sensors]` in the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettings {
    /// The sensors compared (default every built-in one, the thesis's first).
    pub sensors: Vec<Sensor>,
    /// The learners: those whose models score traces are recognisers, every one is a clone. Each
    /// is trained with its `cloning.learner` settings. Empty: the oracle alone.
    pub learners: Vec<LearnerKind>,
    /// Training observations per strategy of the accuracy curve (default 1500, 9000, 36000: a
    /// sixth, once and four times the thesis's 9000), each spread evenly over the training maps.
    pub sizes: Vec<usize>,
    /// The memory model every learner runs under (default Model 2: with one perception only, a
    /// richer sensor has no history to separate a rule from chance with).
    pub memory: MemoryModel,
}

/// The training traces of each strategy, in the study's order.
type TrainingSet = Vec<(StrategyKind, Vec<Trace>)>;

impl Default for SensorSettings {
    fn default() -> Self {
        SensorSettings {
            sensors: Sensor::ALL.to_vec(),
            // Two recognisers (the thesis's PFA, the transducer) and two classifiers: about half a
            // second per sensor on the thesis's protocol (every learner would take several).
            learners: vec![
                LearnerKind::Pfa,
                LearnerKind::Transducer,
                LearnerKind::Dt,
                LearnerKind::Knn,
            ],
            sizes: vec![1500, 9000, 36000],
            memory: MemoryModel::MODEL2,
        }
    }
}

impl SensorSettings {
    /// Checks every setting, naming its key (`sensors.sizes`) in the error; `protocol` gives the
    /// training maps the sizes are spread over.
    pub fn validate(&self, protocol: &Protocol) -> Result<()> {
        check::distinct_non_empty("sensors.sensors", &self.sensors)?;
        if !self.learners.is_empty() {
            check::distinct_non_empty("sensors.learners", &self.learners)?;
        }
        check::distinct_non_empty("sensors.sizes", &self.sizes)?;
        let maps = protocol.training_maps.len().max(1) as u64;
        for &n in &self.sizes {
            // Two observations per map at least: one step of history.
            check::at_least("sensors.sizes", n as u64, 2 * maps)?;
        }
        Ok(())
    }

    /// The learners whose models score traces: the recognisers.
    fn recognisers(&self) -> Vec<LearnerKind> {
        self.learners
            .iter()
            .copied()
            .filter(|k| k.scores_traces())
            .collect()
    }
}

/// The study's results (`sensors` in `results.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SensorStudy {
    pub settings: SensorSettings,
    /// Training observations per strategy of the recognition models (the protocol's).
    pub recognition_size: usize,
    /// Recognition mean diagonal on Group 2 (rows: sensor; columns: recognisers, then `oracle`).
    pub recognition: Matrix<Sensor, LearnerColumn>,
    /// Per strategy with a twin (columns), the share of its Group 2 traces taken for its twin, one
    /// table per column of `recognition`, in its order (`sensors_twin_mistaken_<column>`).
    pub twin_mistaken: Vec<Matrix<Sensor, StrategyKind>>,
    /// Predictive accuracy on Group 1 at the protocol's training size, averaged over strategies
    /// (rows: sensor; columns: learners, then `oracle`).
    pub accuracy: Matrix<Sensor, LearnerColumn>,
    /// The same per training size (columns), one table per learner (the accuracy curve).
    pub accuracy_by_size: Vec<(LearnerKind, Matrix<Sensor, usize>)>,
}

/// A trace of a built-in sensor as the thesis's strategies perceive it: the bumper reading of each
/// perception, so the true strategies can follow it.
fn as_bumper(t: &TestTrace) -> Result<TestTrace> {
    let sensor = Sensor::of_schema(&t.trace.schema).ok_or_else(|| {
        Error::Invalid(format!(
            "sensor study: a trace of schema '{}', no built-in sensor's",
            t.trace.schema.name()
        ))
    })?;
    let observations = t
        .trace
        .observations
        .iter()
        .map(|o| Observation::new(sensor.bits4_of(o.perception), o.action))
        .collect();
    Ok(TestTrace {
        trace: Trace {
            observations,
            schema: bits4_schema(),
            ..t.trace.clone()
        },
        ..t.clone()
    })
}

/// The share of each strategy's traces recognised as itself, averaged over the strategies, and per
/// strategy the share taken for its twin, from `(truth, answer)` pairs.
fn diagonal_and_twins(
    strategies: &[StrategyKind],
    answers: &[(StrategyKind, StrategyKind)],
) -> (f64, Vec<f64>) {
    let share = |k: StrategyKind, as_: StrategyKind| {
        let of_k: Vec<_> = answers.iter().filter(|(t, _)| *t == k).collect();
        let hits = of_k.iter().filter(|(_, a)| *a == as_).count();
        hits as f64 / of_k.len().max(1) as f64
    };
    let diagonal =
        strategies.iter().map(|&k| share(k, k)).sum::<f64>() / strategies.len().max(1) as f64;
    let twins = strategies
        .iter()
        .map(|&k| k.twin().map_or(f64::NAN, |t| share(k, t)))
        .collect();
    (diagonal, twins)
}

/// One sensor's numbers: per recogniser (then the oracle) the diagonal and twin shares, per
/// learner (then the oracle) the accuracy at each size.
struct SensorCells {
    recognition: Vec<(f64, Vec<f64>)>,
    accuracy_by_size: Vec<Vec<f64>>,
    oracle_accuracy: f64,
}

struct Study<'a> {
    settings: &'a SensorSettings,
    recognition: &'a RecognitionSettings,
    learners: &'a LearnerSettings,
    protocol: &'a Protocol,
    strategies: Vec<StrategyKind>,
}

impl Study<'_> {
    /// Steps per training map for `size` observations per strategy.
    fn steps_for(&self, size: usize) -> usize {
        size / self.protocol.training_maps.len().max(1)
    }

    /// Recognition with `kind` trained on `training`: each Group 2 trace's (truth, answer).
    fn recognise(
        &self,
        kind: LearnerKind,
        training: &[(StrategyKind, Vec<Trace>)],
        group2: &[TestTrace],
    ) -> Result<Vec<(StrategyKind, StrategyKind)>> {
        let models = train_recognisers(
            &Trained::default(),
            kind,
            self.settings.memory,
            self.recognition.alphabet,
            self.learners,
            self.protocol.seed,
            training,
        )?;
        let scorers: Vec<_> = models
            .iter()
            .map(|m| m.as_sequence_model().expect("checked when trained"))
            .collect();
        Ok(group2
            .par_iter()
            .map(|t| {
                let r = recognize(&scorers, &t.trace, self.recognition.distance);
                let i = r
                    .distances
                    .iter()
                    .position(|(label, _)| *label == r.answer)
                    .expect("the answer is a candidate");
                (t.strategy, self.strategies[i])
            })
            .collect())
    }

    /// Mean over strategies of the mean Group 1 accuracy of `kind`'s clone of each, trained on
    /// `training`; seeds as the cloning experiment's.
    fn accuracy(
        &self,
        kind: LearnerKind,
        training: &[(StrategyKind, Vec<Trace>)],
        group1: &[TestTrace],
    ) -> Result<f64> {
        let memory = self.settings.memory;
        let m = memory.to_string();
        let encoding = kind.uses_encoding().then(Encoding::default);
        let enc = encoding.map_or("-", Encoding::name);
        let id = match kind {
            LearnerKind::Pfa => format!("pfa-{}", self.learners.get::<PfaPolicyParams>().reading),
            _ => kind.name().to_owned(),
        };
        let per_strategy = training
            .par_iter()
            .map(|(k, traces)| -> Result<f64> {
                let s = seed::derive(
                    self.protocol.seed,
                    &["cloning", "train", kind.name(), &m, enc, k.name()],
                );
                let model: AnyModel = train(
                    kind,
                    &self.learners.with_seed(s),
                    memory,
                    encoding.unwrap_or_default(),
                    traces,
                    k.name(),
                )?;
                let tests: Vec<&TestTrace> = group1.iter().filter(|t| t.strategy == *k).collect();
                let total: f64 = tests
                    .iter()
                    .map(|t| {
                        let map = t.map_index.to_string();
                        let parts = ["cloning", "accuracy", &id, &m, enc, k.name(), &map];
                        let mut rng = seed::rng(seed::derive(self.protocol.seed, &parts), &[]);
                        predictive_accuracy(&mut *model.agent(0), &t.trace, &mut rng).accuracy
                    })
                    .sum();
                Ok(total / tests.len().max(1) as f64)
            })
            .collect::<Result<Vec<f64>>>()?;
        Ok(per_strategy.iter().sum::<f64>() / per_strategy.len().max(1) as f64)
    }

    /// The true strategies' mean Group 1 accuracy (their expected accuracy: the mean probability
    /// of the true action), following the bumper reading of the traces; seeds as cloning's oracle.
    fn oracle_accuracy(&self, bumper1: &[TestTrace]) -> f64 {
        let per_strategy: Vec<f64> = self
            .strategies
            .par_iter()
            .map(|&k| {
                let tests: Vec<&TestTrace> = bumper1.iter().filter(|t| t.strategy == k).collect();
                let total: f64 = tests
                    .iter()
                    .map(|t| {
                        let map = t.map_index.to_string();
                        let s = seed::derive(
                            self.protocol.seed,
                            &["cloning", "oracle", k.name(), &map],
                        );
                        let a =
                            predictive_accuracy(&mut *k.build(s), &t.trace, &mut seed::rng(s, &[]));
                        a.expected_accuracy.unwrap_or(a.accuracy)
                    })
                    .sum();
                total / tests.len().max(1) as f64
            })
            .collect();
        per_strategy.iter().sum::<f64>() / per_strategy.len().max(1) as f64
    }

    fn sensor(
        &self,
        sensor: Sensor,
        maps1: &[Map],
        maps2: &[Map],
        recognition_steps: usize,
    ) -> Result<SensorCells> {
        let p = self.protocol;
        let group1 = p.sensed_test_traces(Group::One, maps1, sensor)?;
        let group2 = p.sensed_test_traces(Group::Two, maps2, sensor)?;
        let mut sizes: Vec<usize> = self
            .settings
            .sizes
            .iter()
            .map(|&n| self.steps_for(n))
            .collect();
        sizes.push(recognition_steps);
        // One training set per distinct number of steps, shared by recognition and cloning.
        let mut sets: Vec<(usize, TrainingSet)> = Vec::new();
        for steps in sizes {
            if !sets.iter().any(|(s, _)| *s == steps) {
                sets.push((steps, p.sensed_training_set(sensor, steps)?));
            }
        }
        let set = |steps: usize| &sets.iter().find(|(s, _)| *s == steps).expect("made").1;
        let mut recognition = Vec::new();
        for kind in self.settings.recognisers() {
            let answers = self.recognise(kind, set(recognition_steps), &group2)?;
            recognition.push(diagonal_and_twins(&self.strategies, &answers));
        }
        let bumper1 = group1.iter().map(as_bumper).collect::<Result<Vec<_>>>()?;
        let bumper2 = group2.iter().map(as_bumper).collect::<Result<Vec<_>>>()?;
        let oracle = oracle_recognition(&self.strategies, &bumper1, &bumper2, &[], p.seed);
        let c = &oracle.group2.confusion;
        let twins = self
            .strategies
            .iter()
            .map(|&k| k.twin().and_then(|t| c.get(t, k)).unwrap_or(f64::NAN))
            .collect();
        recognition.push((oracle.group2.confusion_diagonal, twins));
        let accuracy_by_size = self
            .settings
            .learners
            .iter()
            .map(|&kind| {
                self.settings
                    .sizes
                    .iter()
                    .map(|&n| self.accuracy(kind, set(self.steps_for(n)), &group1))
                    .collect::<Result<Vec<f64>>>()
            })
            .collect::<Result<_>>()?;
        // The protocol's own size joins the curve's table when it is not one of its sizes.
        let accuracy_at_protocol = |kind| self.accuracy(kind, set(recognition_steps), &group1);
        let mut cells = SensorCells {
            recognition,
            accuracy_by_size,
            oracle_accuracy: self.oracle_accuracy(&bumper1),
        };
        let protocol_size = recognition_steps * p.training_maps.len();
        if !self.settings.sizes.contains(&protocol_size) {
            for (i, &kind) in self.settings.learners.iter().enumerate() {
                cells.accuracy_by_size[i].push(accuracy_at_protocol(kind)?);
            }
        }
        Ok(cells)
    }
}

/// Runs the sensor study on the protocol's test maps (`maps1`, `maps2` from
/// [`Protocol::test_maps`]); every learner is trained with its `learners` settings and recognises
/// with `recognition`'s distance and PFA alphabet.
pub fn run_sensor_study(
    settings: &SensorSettings,
    recognition: &RecognitionSettings,
    learners: &LearnerSettings,
    protocol: &Protocol,
    maps1: &[Map],
    maps2: &[Map],
) -> Result<SensorStudy> {
    settings.validate(protocol)?;
    let study = Study {
        settings,
        recognition,
        learners,
        protocol,
        strategies: protocol.strategies.clone(),
    };
    let recognition_steps = protocol.steps;
    let recognition_size = recognition_steps * protocol.training_maps.len();
    let cells: Vec<SensorCells> = settings
        .sensors
        .iter()
        .map(|&s| study.sensor(s, maps1, maps2, recognition_steps))
        .collect::<Result<_>>()?;
    let sensors = settings.sensors.clone();
    let mut recognition_cols: Vec<LearnerColumn> = settings
        .recognisers()
        .into_iter()
        .map(LearnerColumn::Learner)
        .collect();
    recognition_cols.push(LearnerColumn::Oracle);
    let row = |s: Sensor| sensors.iter().position(|&x| x == s).expect("a row");
    let col = |c: LearnerColumn| {
        recognition_cols
            .iter()
            .position(|&x| x == c)
            .expect("a col")
    };
    let recognition_matrix = Matrix::from_fn(
        "sensors_recognition",
        "sensor",
        sensors.clone(),
        recognition_cols.clone(),
        |s, c| cells[row(s)].recognition[col(c)].0,
    );
    let twin_strategies: Vec<StrategyKind> = study
        .strategies
        .iter()
        .copied()
        .filter(|k| k.twin().is_some())
        .collect();
    let twin_mistaken = recognition_cols
        .iter()
        .map(|&c| {
            Matrix::from_fn(
                format!("sensors_twin_mistaken_{}", c.label()),
                "sensor",
                sensors.clone(),
                twin_strategies.clone(),
                |s, k| {
                    let i = study
                        .strategies
                        .iter()
                        .position(|&x| x == k)
                        .expect("a strategy");
                    cells[row(s)].recognition[col(c)].1[i]
                },
            )
        })
        .collect();
    let mut size_cols = settings.sizes.clone();
    if !size_cols.contains(&recognition_size) {
        size_cols.push(recognition_size);
    }
    let accuracy_by_size: Vec<(LearnerKind, Matrix<Sensor, usize>)> = settings
        .learners
        .iter()
        .enumerate()
        .map(|(i, &kind)| {
            let m = Matrix::from_fn(
                format!("sensors_accuracy_by_size_{kind}"),
                "sensor",
                sensors.clone(),
                size_cols.clone(),
                |s, n| {
                    let j = size_cols.iter().position(|&x| x == n).expect("a size");
                    cells[row(s)].accuracy_by_size[i][j]
                },
            );
            (kind, m)
        })
        .collect();
    let mut accuracy_cols: Vec<LearnerColumn> = settings
        .learners
        .iter()
        .map(|&k| LearnerColumn::Learner(k))
        .collect();
    accuracy_cols.push(LearnerColumn::Oracle);
    let accuracy = Matrix::from_fn(
        "sensors_accuracy",
        "sensor",
        sensors.clone(),
        accuracy_cols,
        |s, c| match c {
            LearnerColumn::Oracle => cells[row(s)].oracle_accuracy,
            LearnerColumn::Learner(k) => {
                let (_, m) = accuracy_by_size
                    .iter()
                    .find(|(l, _)| *l == k)
                    .expect("a learner");
                m.get(s, recognition_size).expect("the protocol's size")
            }
        },
    );
    Ok(SensorStudy {
        settings: settings.clone(),
        recognition_size,
        recognition: recognition_matrix,
        twin_mistaken,
        accuracy,
        accuracy_by_size,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::cloning::{CloningSettings, run_cloning};
    use crate::experiment::matrix::StrategyRow;
    use crate::experiment::recognition::{RecognitionSetting, run_recognition};

    fn tiny() -> Protocol {
        Protocol {
            steps: 240,
            group1: 1,
            group2: 2,
            training_maps: crate::world::TRAINING_MAPS[..2]
                .iter()
                .map(|(n, _)| n.to_string())
                .collect(),
            ..Protocol::default()
        }
    }

    /// `(truth, answer)` pairs by hand: Walk 2 of 2 right, Rnd Walk 1 of 2 (once taken for Walk),
    /// Crash 0 of 1 (taken for Rnd Crash); strategies without traces count 0.
    #[test]
    fn diagonal_and_twin_shares_by_hand() {
        use StrategyKind as K;
        let strategies = [K::WALK, K::RND_WALK, K::CRASH, K::RND_CRASH];
        let answers = [
            (K::WALK, K::WALK),
            (K::WALK, K::WALK),
            (K::RND_WALK, K::RND_WALK),
            (K::RND_WALK, K::WALK),
            (K::CRASH, K::RND_CRASH),
        ];
        let (diagonal, twins) = diagonal_and_twins(&strategies, &answers);
        assert!((diagonal - (1.0 + 0.5 + 0.0 + 0.0) / 4.0).abs() < 1e-12);
        assert_eq!(twins, vec![0.0, 0.5, 1.0, 0.0]);
    }

    /// The study's bits4 cells are the recognition and cloning experiments' numbers at the same
    /// memory and training size; the oracle is the same for every sensor (the runs are); every cell
    /// is a share.
    #[test]
    fn bits4_cells_are_the_experiments_and_the_oracle_is_sensor_free() {
        let p = tiny();
        let learners = LearnerSettings::default();
        let recognition = RecognitionSettings {
            memories: vec![MemoryModel::MODEL2],
            kinds: vec![LearnerKind::Pfa],
            thesis_compatible: false,
            lengths: vec![p.steps],
            ..RecognitionSettings::default()
        };
        let settings = SensorSettings {
            sensors: vec![Sensor::Bits4],
            learners: vec![LearnerKind::Pfa, LearnerKind::Knn],
            sizes: vec![160, p.steps * 2],
            memory: MemoryModel::MODEL2,
        };
        let d = p.prepare().unwrap();
        let study = run_sensor_study(
            &settings,
            &recognition,
            &learners,
            &p,
            &d.group1_maps,
            &d.group2_maps,
        )
        .unwrap();
        assert_eq!(study.recognition_size, 480);
        let rec = run_recognition(
            &Trained::default(),
            &recognition,
            &learners,
            &p,
            &d.training,
            &d.group1,
            &d.group2,
        )
        .unwrap();
        let run = rec
            .runs
            .iter()
            .find(|r| r.kind == LearnerKind::Pfa && r.setting == RecognitionSetting::Default)
            .unwrap();
        let pfa = LearnerColumn::Learner(LearnerKind::Pfa);
        assert_eq!(
            study.recognition.get(Sensor::Bits4, pfa),
            Some(run.confusion_diagonal)
        );
        assert_eq!(
            study.recognition.get(Sensor::Bits4, LearnerColumn::Oracle),
            Some(rec.oracle.group2.confusion_diagonal)
        );
        let cloning = CloningSettings {
            learners: settings.learners.clone(),
            memories: vec![MemoryModel::MODEL2],
            encodings: vec![Encoding::default()],
            mc_memories: Vec::new(),
            reading_study: false,
            ..CloningSettings::default()
        };
        let c = run_cloning(
            &Trained::default(),
            &cloning,
            &p,
            &d.training,
            &d.group1_maps,
            &d.group1,
        )
        .unwrap();
        let table = c.report.runs[0].accuracy.as_ref().unwrap();
        for col in [
            pfa,
            LearnerColumn::Learner(LearnerKind::Knn),
            LearnerColumn::Oracle,
        ] {
            let want = table.get(StrategyRow::Mean, col).unwrap();
            let got = study.accuracy.get(Sensor::Bits4, col).unwrap();
            assert!((want - got).abs() < 1e-12, "{col:?}: {got} vs {want}");
        }
        // The curve has each size, the protocol's (480) among them.
        let (_, curve) = &study.accuracy_by_size[0];
        assert_eq!(curve.cols(), &[160, 480]);
        for m in std::iter::once(&study.recognition).chain([&study.accuracy]) {
            for row in m.cells() {
                assert!(row.iter().all(|x| (0.0..=1.0).contains(x)), "{row:?}");
            }
        }
    }

    /// With the oracle alone, every sensor runs (the true strategies follow any built-in sensor's
    /// traces through their bumper), and they recognise and predict exactly as on bits4.
    #[test]
    fn the_oracle_runs_on_every_sensor_and_does_not_depend_on_it() {
        let p = tiny();
        let settings = SensorSettings {
            learners: Vec::new(),
            sizes: vec![480],
            ..SensorSettings::default()
        };
        let maps1 = p.test_maps(Group::One).unwrap();
        let maps2 = p.test_maps(Group::Two).unwrap();
        let study = run_sensor_study(
            &settings,
            &RecognitionSettings::default(),
            &LearnerSettings::default(),
            &p,
            &maps1,
            &maps2,
        )
        .unwrap();
        assert_eq!(study.recognition.rows(), &Sensor::ALL);
        assert_eq!(study.recognition.cols(), &[LearnerColumn::Oracle]);
        let at = |m: &Matrix<Sensor, LearnerColumn>, s| m.get(s, LearnerColumn::Oracle).unwrap();
        for s in [Sensor::Ring8, Sensor::Range3] {
            assert_eq!(
                at(&study.recognition, s),
                at(&study.recognition, Sensor::Bits4)
            );
            assert_eq!(at(&study.accuracy, s), at(&study.accuracy, Sensor::Bits4));
            let twins = &study.twin_mistaken[0];
            assert_eq!(twins.cells()[twins.row_index(s).unwrap()], twins.cells()[0]);
        }
        // A deterministic strategy's own trace is never taken for its random twin by the oracle.
        let twins = &study.twin_mistaken[0];
        assert_eq!(twins.get(Sensor::Ring8, StrategyKind::WALK), Some(0.0));
        assert!(at(&study.accuracy, Sensor::Range3) > 0.5);
    }

    #[test]
    fn bad_settings_name_their_key() {
        let p = Protocol::default();
        type Edit = fn(&mut SensorSettings);
        let cases: [(&str, Edit); 4] = [
            ("sensors.sensors", |s| s.sensors.clear()),
            ("sensors.sensors", |s| s.sensors = vec![Sensor::Ring8; 2]),
            ("sensors.sizes", |s| s.sizes = vec![11]),
            ("sensors.learners", |s| {
                s.learners = vec![LearnerKind::Pfa; 2]
            }),
        ];
        SensorSettings::default().validate(&p).unwrap();
        for (key, edit) in cases {
            let mut s = SensorSettings::default();
            edit(&mut s);
            let e = s.validate(&p).unwrap_err().to_string();
            assert!(e.starts_with(&format!("{key}: ")), "{key}: {e}");
        }
    }
}
