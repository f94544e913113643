//! The continuous world's study (issue 12): the thesis's recognition and cloning protocols run with
//! the continuous strategies (`docs/continuous.md`), on the protocol's maps, seeds and trace length.
//!
//! - **Data.** Each strategy runs once on each training map (the training set) and once on each
//!   map of Testing Groups 1 and 2, recorded by the study's sensor (default `bump,rays`).
//! - **Recognition** (Group 2): one model per strategy and recogniser, trained as
//!   [`super::recognition`] trains them; each test trace goes to the model of least distance. The
//!   oracle scores the trace by the true strategies' exact likelihoods, ties split equally.
//! - **Cloning** (Group 1): one clone per strategy and learner. Predictive accuracy (Equation 8)
//!   against the true strategy's expected accuracy; the Monte Carlo distance (Equation 10, over the
//!   discrete perception/action pairs) of the clone's own run on the map from the strategy's trace,
//!   against the strategy's second run (another seed) as the floor; and coverage, the share of the
//!   free floor the robot's disc swept over the run, for the strategy and each clone.

use super::check;
use super::matrix::{Key, LearnerColumn, Matrix};
use super::protocol::{Group, Protocol};
use super::recognition::{RecognitionSettings, train_recognisers};
use super::trained::Trained;
use crate::agents::plane::{PlaneStrategyKind, ViewTable};
use crate::agents::{Behaviour, MemoryModel};
use crate::error::Result;
use crate::eval::{follow_log_probs, mc_distance, predictive_accuracy, recognize};
use crate::learn::{AnyModel, Encoding, LearnerKind, LearnerSettings};
use crate::seed;
use crate::trace::{PlaneSensing, Trace, record_plane};
use crate::world::Map;
use crate::world::plane::{Plane, PlaneActions, PlaneSensor, PlaneSettings, Pose};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

impl Key for PlaneStrategyKind {
    fn label(&self) -> String {
        self.name().to_owned()
    }
}

/// What the study runs (`[continuous]` in the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContinuousSettings {
    pub enabled: bool,
    /// The continuous strategies, as `--strategies` spells them: `all`, `thesis` or names.
    pub strategies: String,
    /// The robot and its actions.
    pub world: PlaneSettings,
    /// What the traces record (the strategies act on `bump,rays` whatever it is).
    pub sensor: PlaneSensor,
    /// The learners: those whose models score traces recognise, every one clones.
    pub learners: Vec<LearnerKind>,
    /// The memory model every learner runs under.
    pub memory: MemoryModel,
    /// How many of Testing Group 2's maps recognition is tested on (its first ones; at most the
    /// protocol's). Fewer than the thesis's 100 by default, to keep the reproduction short.
    pub group2_maps: usize,
}

impl Default for ContinuousSettings {
    fn default() -> Self {
        ContinuousSettings {
            enabled: true,
            strategies: "all".into(),
            world: PlaneSettings::default(),
            sensor: PlaneSensor::default(),
            // The thesis's PFA, the best recognisers on the grid (transducer, ctx) and its best
            // classifier (dt): about 2 s. Every learner (about 3 s more) is a config away.
            learners: vec![
                LearnerKind::Pfa,
                LearnerKind::Transducer,
                LearnerKind::Ctx,
                LearnerKind::Dt,
            ],
            memory: MemoryModel::MODEL3,
            group2_maps: 30,
        }
    }
}

impl ContinuousSettings {
    /// Checks every setting, naming its key (`continuous.world`) in the error.
    pub fn validate(&self) -> Result<()> {
        if !self.enabled {
            return Ok(());
        }
        let strategies = PlaneStrategyKind::parse_list(&self.strategies)
            .map_err(|e| crate::error::Error::Invalid(format!("continuous.strategies: {e}")))?;
        let names: Vec<&str> = strategies.iter().map(|k| k.name()).collect();
        check::distinct_non_empty("continuous.strategies", &names)?;
        check::keyed("continuous.world", self.world.check())?;
        check::keyed("continuous.sensor", self.sensor.check())?;
        check::keyed(
            "continuous.sensor",
            ViewTable::new(&self.sensor.schema(&self.world.actions())?),
        )?;
        if !self.learners.is_empty() {
            check::distinct_non_empty("continuous.learners", &self.learners)?;
        }
        check::at_least("continuous.group2_maps", self.group2_maps as u64, 1)
    }
}

/// The study's results (`continuous` in `results.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ContinuousStudy {
    pub settings: ContinuousSettings,
    /// Share of each strategy's Group 2 traces (rows) recognised as itself, per recogniser and the
    /// oracle (columns); the last row is the mean over strategies.
    pub recognition: Matrix<StrategyOrMean, LearnerColumn>,
    /// Traces whose highest exact likelihood two strategies or more share (split equally).
    pub oracle_ties: usize,
    /// Predictive accuracy on Group 1 per strategy (and the mean) and learner (and the oracle's
    /// expected accuracy).
    pub accuracy: Matrix<StrategyOrMean, LearnerColumn>,
    /// The Monte Carlo distance of each clone's run from the strategy's trace on Group 1, and the
    /// strategy's second run's (the oracle).
    pub mc_distance: Matrix<StrategyOrMean, LearnerColumn>,
    /// The share of the free floor the disc swept over the run on Group 1: the strategy's (the
    /// oracle column) and each clone's.
    pub coverage: Matrix<StrategyOrMean, LearnerColumn>,
    /// For the trajectory figures: on Group 1's first map, each strategy's path and its clone's by
    /// the learner of best mean accuracy (`figure_learner`).
    #[serde(skip)]
    pub paths: Vec<(PlaneStrategyKind, Vec<Pose>, Vec<Pose>)>,
    pub figure_learner: Option<LearnerKind>,
    /// The map the figures are drawn on.
    #[serde(skip)]
    pub figure_map: Option<Map>,
}

/// A row: one strategy, or the mean over them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StrategyOrMean {
    Strategy(PlaneStrategyKind),
    Mean,
}

impl Key for StrategyOrMean {
    fn label(&self) -> String {
        match self {
            StrategyOrMean::Strategy(k) => k.label(),
            StrategyOrMean::Mean => "avg".into(),
        }
    }
}

/// A clone's (or the strategy's own) numbers on one test run: which strategy, its accuracy, Monte
/// Carlo distance and coverage, and its path when it is on the figures' map.
struct RunCells {
    strategy: usize,
    accuracy: f64,
    distance: f64,
    coverage: f64,
    path: Option<Vec<Pose>>,
}

/// One strategy's run on one map.
struct Run {
    strategy: PlaneStrategyKind,
    map: usize,
    trace: Trace,
}

/// The study's world on one map, and its data.
struct Study<'a> {
    settings: &'a ContinuousSettings,
    protocol: &'a Protocol,
    strategies: Vec<PlaneStrategyKind>,
    sensing: PlaneSensing,
    actions: PlaneActions,
    /// How the strategies see the perceptions they act on, and those the traces record: decoded
    /// once, not per run.
    acting: Arc<ViewTable>,
    recorded: Arc<ViewTable>,
}

impl Study<'_> {
    fn plane<'m>(&self, map: &'m Map) -> Result<Plane<'m>> {
        Plane::new(map, self.settings.world.clone())
    }

    /// `agent`'s run on `map` with the study's sensing, labelled.
    fn run_agent(
        &self,
        map: &Map,
        agent: &mut dyn crate::agents::Strategy,
        sensing: &PlaneSensing,
        seed: u64,
    ) -> Result<Trace> {
        let plane = self.plane(map)?;
        Ok(
            record_plane(&plane, agent, sensing, None, self.protocol.steps, seed)?.labelled(
                Some(agent.name()),
                Some(map.name()),
                None,
            ),
        )
    }

    /// Strategy `k`'s run on `map`, from the seed of `parts`.
    fn run(&self, k: PlaneStrategyKind, map: &Map, parts: &[&str]) -> Result<Trace> {
        let s = seed::derive(self.protocol.seed, parts);
        let mut agent = k.build(&self.actions, self.acting.clone(), s)?;
        self.run_agent(map, &mut *agent, &self.sensing, s)
    }

    fn training(&self, maps: &[Map]) -> Result<Vec<(PlaneStrategyKind, Vec<Trace>)>> {
        self.strategies
            .par_iter()
            .map(|&k| {
                let traces = maps
                    .iter()
                    .map(|m| self.run(k, m, &["continuous", "train", m.name(), k.name()]))
                    .collect::<Result<Vec<_>>>()?;
                Ok((k, traces))
            })
            .collect()
    }

    fn tests(&self, group: &str, maps: &[Map]) -> Result<Vec<Run>> {
        let jobs: Vec<(usize, PlaneStrategyKind)> = (0..maps.len())
            .flat_map(|i| self.strategies.iter().map(move |&k| (i, k)))
            .collect();
        jobs.par_iter()
            .map(|&(i, k)| {
                let parts = ["continuous", "test", group, &i.to_string(), k.name()];
                Ok(Run {
                    strategy: k,
                    map: i,
                    trace: self.run(k, &maps[i], &parts)?,
                })
            })
            .collect()
    }

    fn index(&self, k: PlaneStrategyKind) -> usize {
        self.strategies
            .iter()
            .position(|&s| s == k)
            .expect("runs are of the study's strategies")
    }

    /// Per strategy, the share of its runs for which `hit` holds (`hit` gives a weight in 0..=1).
    fn shares(&self, runs: &[Run], hit: impl Fn(&Run) -> f64 + Sync) -> Vec<f64> {
        let weights: Vec<(usize, f64)> = runs
            .par_iter()
            .map(|r| (self.index(r.strategy), hit(r)))
            .collect();
        self.per_strategy_mean(&weights)
    }

    /// A table column: `f` of each run averaged per strategy, with the mean over them last.
    fn column(&self, cells: &[RunCells], f: fn(&RunCells) -> f64) -> Vec<f64> {
        let pairs: Vec<(usize, f64)> = cells.iter().map(|c| (c.strategy, f(c))).collect();
        with_mean(self.per_strategy_mean(&pairs))
    }

    fn per_strategy_mean(&self, values: &[(usize, f64)]) -> Vec<f64> {
        let n = self.strategies.len();
        let (mut sum, mut count) = (vec![0.0; n], vec![0usize; n]);
        for &(i, v) in values {
            sum[i] += v;
            count[i] += 1;
        }
        (0..n).map(|i| sum[i] / count[i].max(1) as f64).collect()
    }

    /// The oracle's weight for run `r`: its true strategy's share of the strategies of highest
    /// exact likelihood (0 when it is not among them).
    fn oracle_hit(&self, r: &Run, seed_parts: &[&str]) -> Result<(f64, bool)> {
        let scores = self
            .strategies
            .iter()
            .map(|&k| {
                let mut parts = seed_parts.to_vec();
                parts.push(k.name());
                let s = seed::derive(self.protocol.seed, &parts);
                let mut agent = k.build(&self.actions, self.recorded.clone(), s)?;
                Ok(follow_log_probs(&mut *agent, &r.trace).iter().sum::<f64>())
            })
            .collect::<Result<Vec<f64>>>()?;
        let best = super::oracle::best_of(&scores);
        let truth = self.index(r.strategy);
        let share = if best.contains(&truth) {
            1.0 / best.len() as f64
        } else {
            0.0
        };
        Ok((share, best.len() > 1))
    }
}

/// The swept share of the free floor: the free cells cut into 4 x 4 sub-cells, each counted swept
/// when its centre lies within the robot's disc at one of the poses (poses are at most a step apart,
/// under the disc's diameter, so the discs at the poses cover the path).
pub fn coverage(map: &Map, radius: f64, poses: &[Pose]) -> f64 {
    const SUB: usize = 4;
    let (rows, cols) = (map.rows() * SUB, map.cols() * SUB);
    let mut swept = vec![false; rows * cols];
    let h = 1.0 / SUB as f64;
    let reach = (radius / h).ceil() as isize + 1;
    for p in poses {
        let (cx, cy) = ((p.x / h) as isize, (p.y / h) as isize);
        for r in (cy - reach).max(0)..(cy + reach + 1).min(rows as isize) {
            for c in (cx - reach).max(0)..(cx + reach + 1).min(cols as isize) {
                let (x, y) = ((c as f64 + 0.5) * h, (r as f64 + 0.5) * h);
                if (x - p.x).hypot(y - p.y) <= radius {
                    swept[r as usize * cols + c as usize] = true;
                }
            }
        }
    }
    let free =
        |i: usize| !map.is_obstacle(map.pos_of((i / cols / SUB) * map.cols() + (i % cols) / SUB));
    let (mut free_n, mut swept_n) = (0usize, 0usize);
    for (i, &s) in swept.iter().enumerate() {
        if free(i) {
            free_n += 1;
            swept_n += usize::from(s);
        }
    }
    swept_n as f64 / free_n.max(1) as f64
}

/// Runs the study; `None` when it is disabled.
pub fn run_continuous(
    settings: &ContinuousSettings,
    recognition: &RecognitionSettings,
    learners: &LearnerSettings,
    protocol: &Protocol,
) -> Result<Option<ContinuousStudy>> {
    if !settings.enabled {
        return Ok(None);
    }
    settings.validate()?;
    let sensing = PlaneSensing {
        acts_on: PlaneSensor::default(),
        records: settings.sensor.clone(),
    };
    let actions = settings.world.actions();
    let study = Study {
        settings,
        protocol,
        strategies: PlaneStrategyKind::parse_list(&settings.strategies)?,
        acting: Arc::new(ViewTable::new(&sensing.acts_on.schema(&actions)?)?),
        recorded: Arc::new(ViewTable::new(&sensing.records.schema(&actions)?)?),
        sensing,
        actions,
    };
    let training = study.training(&protocol.training_maps()?)?;
    let maps1 = protocol.test_maps(Group::One)?;
    let mut maps2 = protocol.test_maps(Group::Two)?;
    maps2.truncate(settings.group2_maps);
    let group1 = study.tests("group1", &maps1)?;
    let group2 = study.tests("group2", &maps2)?;
    let m = settings.memory.to_string();
    let mut rows: Vec<StrategyOrMean> = study
        .strategies
        .iter()
        .map(|&k| StrategyOrMean::Strategy(k))
        .collect();
    rows.push(StrategyOrMean::Mean);

    // Recognition.
    let recognisers: Vec<LearnerKind> = settings
        .learners
        .iter()
        .copied()
        .filter(|k| k.scores_traces())
        .collect();
    let mut rec_columns = Vec::new();
    // Cloning takes the recognisers' models where they are the models it would train.
    let trained = Trained::default();
    for &kind in &recognisers {
        let models = train_recognisers(
            &trained,
            kind,
            settings.memory,
            recognition.alphabet,
            learners,
            seed::derive(protocol.seed, &["continuous"]),
            &training,
        )?;
        let scorers: Vec<_> = models
            .iter()
            .map(|m| m.as_sequence_model().expect("checked when trained"))
            .collect();
        rec_columns.push(with_mean(study.shares(&group2, |r| {
            let answer = recognize(&scorers, &r.trace, recognition.distance).answer;
            f64::from(u8::from(answer == r.strategy.name()))
        })));
    }
    let oracle: Vec<(usize, f64, bool)> = group2
        .par_iter()
        .map(|r| {
            let map = r.map.to_string();
            let parts = ["continuous", "oracle", &map, r.strategy.name()];
            let (share, tie) = study.oracle_hit(r, &parts)?;
            Ok((study.index(r.strategy), share, tie))
        })
        .collect::<Result<_>>()?;
    let oracle_ties = oracle.iter().filter(|o| o.2).count();
    let pairs: Vec<(usize, f64)> = oracle.iter().map(|o| (o.0, o.1)).collect();
    rec_columns.push(with_mean(study.per_strategy_mean(&pairs)));
    let mut rec_cols: Vec<LearnerColumn> = recognisers
        .iter()
        .map(|&k| LearnerColumn::Learner(k))
        .collect();
    rec_cols.push(LearnerColumn::Oracle);
    let recognition_matrix = Matrix::from_fn(
        "continuous_recognition",
        "strategy",
        rows.clone(),
        rec_cols,
        |r, c| {
            let (ri, ci) = (index_of(&rows, r), rec_columns_index(c, &recognisers));
            rec_columns[ci][ri]
        },
    );

    // Cloning: every learner's clone of every strategy, then the strategy itself.
    struct CloneCells {
        accuracy: Vec<f64>,
        distance: Vec<f64>,
        coverage: Vec<f64>,
        path: Vec<Vec<Pose>>,
    }
    let radius = settings.world.radius;
    let clone_cells = |kind: LearnerKind| -> Result<CloneCells> {
        let encoding = kind.uses_encoding().then(Encoding::default);
        let enc = encoding.map_or("-", Encoding::name);
        let models = training
            .par_iter()
            .map(|(k, traces)| {
                let s = seed::derive(
                    protocol.seed,
                    &["continuous", "clone", kind.name(), &m, enc, k.name()],
                );
                trained.train(
                    kind,
                    &learners.with_seed(s),
                    settings.memory,
                    encoding.unwrap_or_default(),
                    traces,
                    k.name(),
                )
            })
            .collect::<Result<Vec<AnyModel>>>()?;
        let cells: Vec<RunCells> = group1
            .par_iter()
            .map(|r| {
                let i = study.index(r.strategy);
                let map = r.map.to_string();
                let parts = [
                    "continuous",
                    "clone",
                    kind.name(),
                    &m,
                    enc,
                    r.strategy.name(),
                    &map,
                ];
                let s = seed::derive(protocol.seed, &parts);
                let mut rng = seed::rng(s, &[]);
                let accuracy =
                    predictive_accuracy(&mut *models[i].agent(s), &r.trace, &mut rng).accuracy;
                let mut agent = models[i].agent(s);
                let sensing = PlaneSensing::same(settings.sensor.clone());
                let run = study.run_agent(&maps1[r.map], &mut *agent, &sensing, s)?;
                let poses = run.poses.clone().unwrap_or_default();
                let cov = coverage(&maps1[r.map], radius, &poses);
                Ok(RunCells {
                    strategy: i,
                    accuracy,
                    distance: mc_distance(&run, &r.trace),
                    coverage: cov,
                    path: (r.map == 0).then_some(poses),
                })
            })
            .collect::<Result<_>>()?;
        let column = |f: fn(&RunCells) -> f64| study.column(&cells, f);
        let mut path = vec![Vec::new(); study.strategies.len()];
        for c in &cells {
            if let Some(p) = &c.path {
                path[c.strategy] = p.clone();
            }
        }
        Ok(CloneCells {
            accuracy: column(|c| c.accuracy),
            distance: column(|c| c.distance),
            coverage: column(|c| c.coverage),
            path,
        })
    };
    let clones: Vec<CloneCells> = settings
        .learners
        .iter()
        .map(|&k| clone_cells(k))
        .collect::<Result<_>>()?;
    // The oracle: the strategy's expected accuracy, its second run's distance, its own coverage.
    let oracle_cells: Vec<RunCells> = group1
        .par_iter()
        .map(|r| {
            let i = study.index(r.strategy);
            let map = r.map.to_string();
            let s = seed::derive(
                protocol.seed,
                &["continuous", "oracle", "cloning", r.strategy.name(), &map],
            );
            let mut truth = r
                .strategy
                .build(&study.actions, study.recorded.clone(), s)?;
            let a = predictive_accuracy(&mut *truth, &r.trace, &mut seed::rng(s, &[]));
            let again = study.run(
                r.strategy,
                &maps1[r.map],
                &["continuous", "again", r.strategy.name(), &map],
            )?;
            let poses = r.trace.poses.as_deref().unwrap_or_default();
            Ok(RunCells {
                strategy: i,
                accuracy: a.expected_accuracy.unwrap_or(a.accuracy),
                distance: mc_distance(&again, &r.trace),
                coverage: coverage(&maps1[r.map], radius, poses),
                path: None,
            })
        })
        .collect::<Result<_>>()?;
    let oracle_column = |f: fn(&RunCells) -> f64| study.column(&oracle_cells, f);
    let mut cols: Vec<LearnerColumn> = settings
        .learners
        .iter()
        .map(|&k| LearnerColumn::Learner(k))
        .collect();
    cols.push(LearnerColumn::Oracle);
    let matrix = |name: &str, of: &dyn Fn(&CloneCells) -> &Vec<f64>, oracle: Vec<f64>| {
        let mut columns: Vec<&Vec<f64>> = clones.iter().map(of).collect();
        columns.push(&oracle);
        Matrix::from_fn(name, "strategy", rows.clone(), cols.clone(), |r, c| {
            let ci = cols.iter().position(|&x| x == c).expect("a column");
            columns[ci][index_of(&rows, r)]
        })
    };
    let accuracy = matrix(
        "continuous_accuracy",
        &|c| &c.accuracy,
        oracle_column(|c| c.accuracy),
    );
    let mc = matrix(
        "continuous_mc_distance",
        &|c| &c.distance,
        oracle_column(|c| c.distance),
    );
    let cov = matrix(
        "continuous_coverage",
        &|c| &c.coverage,
        oracle_column(|c| c.coverage),
    );
    // The figures: the clone of best mean accuracy beside each strategy.
    let n = study.strategies.len();
    let best = (0..settings.learners.len()).max_by(|&a, &b| {
        clones[a].accuracy[n]
            .partial_cmp(&clones[b].accuracy[n])
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(b.cmp(&a))
    });
    let paths = match best {
        Some(b) => study
            .strategies
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                let own = group1
                    .iter()
                    .find(|r| r.map == 0 && r.strategy == k)
                    .and_then(|r| r.trace.poses.clone())
                    .unwrap_or_default();
                (k, own, clones[b].path[i].clone())
            })
            .collect(),
        None => Vec::new(),
    };
    Ok(Some(ContinuousStudy {
        settings: settings.clone(),
        recognition: recognition_matrix,
        oracle_ties,
        accuracy,
        mc_distance: mc,
        coverage: cov,
        paths,
        figure_learner: best.map(|b| settings.learners[b]),
        figure_map: maps1.first().cloned(),
    }))
}

/// The per-strategy values `v` with their mean appended (the table's `avg` row).
fn with_mean(mut v: Vec<f64>) -> Vec<f64> {
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    v.push(mean);
    v
}

fn index_of(rows: &[StrategyOrMean], r: StrategyOrMean) -> usize {
    rows.iter().position(|&x| x == r).expect("a row")
}

fn rec_columns_index(c: LearnerColumn, recognisers: &[LearnerKind]) -> usize {
    match c {
        LearnerColumn::Learner(k) => recognisers
            .iter()
            .position(|&x| x == k)
            .expect("a recogniser"),
        LearnerColumn::Oracle => recognisers.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::plane::Heading;

    #[test]
    fn coverage_by_hand() {
        // A 3 x 3 room: one free cell, 16 sub-cells. A disc of radius 0.3 at its centre covers
        // the 4 middle sub-cells (centres 0.125 * sqrt 2 = 0.18 away) and the 8 edge-middle ones
        // (centres at 0.125 and 0.375: 0.395 away, outside): 4 of 16.
        let map = Map::walled("cell", 3, 3).unwrap();
        let at = Pose::new(1.5, 1.5, Heading::RIGHT);
        assert_eq!(coverage(&map, 0.3, &[at]), 4.0 / 16.0);
        // Radius 0.45 reaches the edge-middle sub-cells (0.395) but not the corners (0.53): 12.
        assert_eq!(coverage(&map, 0.45, &[at]), 12.0 / 16.0);
        // The same pose twice counts once; no pose, nothing.
        assert_eq!(coverage(&map, 0.3, &[at, at]), 4.0 / 16.0);
        assert_eq!(coverage(&map, 0.3, &[]), 0.0);
    }

    fn small() -> (Protocol, ContinuousSettings) {
        let protocol = Protocol {
            steps: 300,
            training_maps: vec!["empty".into(), "office".into()],
            group1: 1,
            group2: 3,
            ..Protocol::default()
        };
        let settings = ContinuousSettings {
            strategies: "walk,rnd_walk,wall_follow".into(),
            learners: vec![LearnerKind::Transducer, LearnerKind::Dt],
            group2_maps: 2,
            ..ContinuousSettings::default()
        };
        (protocol, settings)
    }

    #[test]
    fn the_study_fills_every_table_deterministically_and_the_oracle_recognises() {
        let (protocol, settings) = small();
        let run = || {
            run_continuous(
                &settings,
                &RecognitionSettings::default(),
                &LearnerSettings::default(),
                &protocol,
            )
            .unwrap()
            .unwrap()
        };
        let c = run();
        let labels = |m: &Matrix<StrategyOrMean, LearnerColumn>| m.labels();
        assert_eq!(
            labels(&c.recognition).1,
            ["transducer", "oracle"].map(String::from)
        );
        assert_eq!(
            labels(&c.accuracy).0,
            ["walk", "rnd_walk", "wall_follow", "avg"].map(String::from)
        );
        for m in [&c.recognition, &c.accuracy, &c.coverage] {
            for row in m.cells() {
                assert!(row.iter().all(|v| (0.0..=1.0).contains(v)), "{}", m.name());
            }
        }
        // Deterministic strategies follow their own traces: the oracle recognises them, and
        // predicts every step.
        let oracle = |m: &Matrix<StrategyOrMean, LearnerColumn>, k: &str| {
            let row = StrategyOrMean::Strategy(PlaneStrategyKind::by_name(k).unwrap());
            m.get(row, LearnerColumn::Oracle).unwrap()
        };
        assert_eq!(oracle(&c.accuracy, "walk"), 1.0);
        assert_eq!(oracle(&c.accuracy, "wall_follow"), 1.0);
        assert_eq!(oracle(&c.recognition, "wall_follow"), 1.0);
        assert!(c.mc_distance.cells().iter().flatten().all(|v| *v > 0.0));
        assert_eq!(c.paths.len(), 3);
        assert!(
            c.paths
                .iter()
                .all(|(_, own, clone)| own.len() == 300 && clone.len() == 300)
        );
        // The same config, the same numbers.
        let again = run();
        assert_eq!(again.accuracy, c.accuracy);
        assert_eq!(again.recognition, c.recognition);
        assert_eq!(again.coverage, c.coverage);
    }

    #[test]
    fn bad_settings_name_their_key() {
        let with = |f: fn(&mut ContinuousSettings)| {
            let mut s = ContinuousSettings::default();
            f(&mut s);
            s.validate().unwrap_err().to_string()
        };
        assert!(with(|s| s.strategies = "moonwalk".into()).contains("continuous.strategies"));
        assert!(with(|s| s.world.radius = 0.7).contains("continuous.world"));
        assert!(with(|s| s.sensor = "bump".parse().unwrap()).contains("continuous.sensor"));
        assert!(with(|s| s.group2_maps = 0).contains("continuous.group2_maps"));
        let off = ContinuousSettings {
            enabled: false,
            strategies: "moonwalk".into(),
            ..ContinuousSettings::default()
        };
        assert!(off.validate().is_ok());
    }
}
