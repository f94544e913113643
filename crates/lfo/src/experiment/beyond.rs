//! Beyond the thesis: its recognition protocol on every registered strategy (the Roomba's
//! behaviours with the thesis's six), segmentation of agents that switch behaviour, and the
//! Roomba's own modes recovered by segmentation.

use super::check;
use super::matrix::{Key, LearnerColumn, StrategyMatrix};
use super::protocol::Protocol;
use super::recognition::{
    RecognitionResults, RecognitionSettings, run_recognition, train_recognisers,
};
use super::trained::Trained;
use crate::agents::{Behaviour, MemoryModel, Roomba, RoombaMode, Rule, Schedule, StrategyKind};
use crate::error::{Error, Result};
use crate::eval::{
    BOUNDARY_TOLERANCE, Segment, SegmentSettings, Switch, boundary_f1, follow_log_probs,
    frame_accuracy, label_runs, segment, segment_emissions, true_segments,
};
use crate::learn::{AnyModel, LearnerKind, LearnerSettings, SequenceModel};
use crate::seed;
use crate::trace::{Trace, record, training_traces};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What the section runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeyondSettings {
    pub enabled: bool,
    /// The strategies of the extended recognition: every registered one by default.
    #[serde(deserialize_with = "super::protocol::strategy_list")]
    pub strategies: Vec<StrategyKind>,
    /// The memory model the learners run with here (Model 3: two perceptions, one action), but
    /// for those of `memory_of`.
    pub memory: MemoryModel,
    /// Per learner, another memory than `memory` (`[beyond.memory_of.ctx] perceptions = 4`,
    /// `actions = 2`, the default). `ctx` chooses its features from its window, so a wider one
    /// offers it the older perceptions and actions a hidden-state behaviour needs (the spiral's
    /// leg) without making every context longer; the fixed-window learners count every cell of
    /// theirs, and lose with a wider one (docs/experiments.md).
    pub memory_of: BTreeMap<LearnerKind, MemoryModel>,
    /// The behaviours a segmentation schedule draws from: the stationary ones (every registered
    /// strategy but `roomba` and `drift`, whose rules change with time).
    #[serde(deserialize_with = "super::protocol::strategy_list")]
    pub behaviours: Vec<StrategyKind>,
    /// Switching traces per condition, each on its own random map.
    pub traces: usize,
    /// Segments per schedule, drawn uniformly from this range (inclusive).
    pub segments: (usize, usize),
    /// Segment lengths of the first condition, drawn uniformly (inclusive).
    pub lengths: (usize, usize),
    /// The shortest segment of the second condition ("segments of 200 steps or more"), whose lengths
    /// are drawn from `long..=lengths.1`.
    pub long: usize,
    /// The segmentation model's switch probability, emission floor, rounds and shortest segment.
    pub segment: SegmentSettings,
    /// Whether each condition's segmentation is told its schedules' shortest segment
    /// (`segment.min_length` set to `lengths.0` for the first condition and to `long` for the
    /// second); the Roomba's modes never are (its spiral may end at the first step), nor is
    /// anything when this is off (then `segment.min_length` holds everywhere).
    pub bounded: bool,
}

impl Default for BeyondSettings {
    fn default() -> Self {
        let stationary =
            |k: &&StrategyKind| **k != StrategyKind::ROOMBA && **k != StrategyKind::DRIFT;
        BeyondSettings {
            enabled: true,
            strategies: StrategyKind::all().to_vec(),
            memory: MemoryModel::MODEL3,
            // Measured on the section's own strategies: docs/experiments.md.
            memory_of: BTreeMap::from([(
                LearnerKind::Ctx,
                MemoryModel::new(4, 2).expect("4 perceptions and 2 actions fit a context"),
            )]),
            behaviours: StrategyKind::all()
                .iter()
                .filter(stationary)
                .copied()
                .collect(),
            traces: 100,
            segments: (3, 6),
            lengths: (100, 600),
            long: 200,
            segment: SegmentSettings {
                // About one switch per mean segment length (350 steps).
                switch: Switch::Fixed(0.003),
                ..SegmentSettings::default()
            },
            bounded: true,
        }
    }
}

impl BeyondSettings {
    /// The memory model `kind` runs under here: its own when it has one, else `memory`.
    pub fn memory_for(&self, kind: LearnerKind) -> MemoryModel {
        self.memory_of.get(&kind).copied().unwrap_or(self.memory)
    }

    /// The segmentation settings of the two conditions (`mixed`, `long`) and of the Roomba's
    /// modes: `segment`, with each condition's shortest segment when `bounded`.
    pub fn segment_settings(&self) -> ([SegmentSettings; 2], SegmentSettings) {
        let bounded = |min_length| SegmentSettings {
            min_length,
            ..self.segment
        };
        if self.bounded {
            ([bounded(self.lengths.0), bounded(self.long)], bounded(1))
        } else {
            ([self.segment; 2], self.segment)
        }
    }

    /// The shortest segments the segmentations are told (`mixed`, `long`, the Roomba's), when any
    /// is more than one step: what the report and the goals say of [`Self::segment_settings`].
    pub fn shortest_segments(&self) -> Option<(usize, usize, usize)> {
        let ([mixed, long], roomba) = self.segment_settings();
        let m = (mixed.min_length, long.min_length, roomba.min_length);
        (m.0.max(m.1).max(m.2) > 1).then_some(m)
    }

    pub fn validate(&self) -> Result<()> {
        if !self.enabled {
            return Ok(());
        }
        let names = |v: &[StrategyKind]| v.iter().map(|k| k.name()).collect::<Vec<_>>();
        check::distinct_non_empty("beyond.strategies", &names(&self.strategies))?;
        check::distinct_non_empty("beyond.behaviours", &names(&self.behaviours))?;
        if let Some(k) = self.memory_of.keys().find(|k| !k.scores_traces()) {
            return Err(Error::Invalid(format!(
                "beyond.memory_of.{k}: {k}'s models do not score traces; expected learners among {}",
                LearnerKind::sequence_learner_names()
            )));
        }
        if self.behaviours.len() < 2 {
            return Err(Error::Invalid(
                "beyond.behaviours: expected at least 2 behaviours to switch between".into(),
            ));
        }
        check::at_least("beyond.traces", self.traces as u64, 1)?;
        let (a, b) = self.segments;
        if a < 1 || a > b {
            return Err(Error::Invalid(format!(
                "beyond.segments: expected 1 <= low <= high, got ({a}, {b})"
            )));
        }
        let (a, b) = self.lengths;
        if a < 1 || a > b || self.long < a || self.long > b {
            return Err(Error::Invalid(format!(
                "beyond.lengths and beyond.long: expected 1 <= low <= long <= high, got ({a}, {b}) \
                 and {}",
                self.long
            )));
        }
        self.segment
            .validate()
            .map_err(|e| Error::Invalid(format!("beyond.{e}")))
    }
}

/// The scores of one recogniser on one condition, each the mean over the traces.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentationScores {
    pub frame_accuracy: f64,
    pub boundary_f1: f64,
    /// The standard errors of the two means (each trace's score a sample: its standard deviation
    /// over the square root of the number of traces), so that a reader can tell a change of a
    /// setting from the draw of the traces.
    pub frame_accuracy_se: f64,
    pub boundary_f1_se: f64,
    /// Which behaviour each step was labelled with: the share of each true behaviour's steps
    /// (columns) given each label (rows), over every trace of the condition. Its diagonal weighted
    /// by the behaviours' steps is the frame accuracy pooled over the traces (the mean above
    /// weighs each trace alike); off it, which behaviour is taken for which.
    pub frames: StrategyMatrix,
}

/// One recogniser (a learner's models, or the true strategies) on every condition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentationRow {
    /// The learner's name, or `oracle`.
    pub learner: String,
    /// Segment lengths from `lengths`.
    pub mixed: SegmentationScores,
    /// Segment lengths from `long` up.
    pub long: SegmentationScores,
    /// The Roomba's modes (spiral, wall following, bouncing) told apart by the models of
    /// `spiral`, `wall_follow` and `rnd_crash`, over the Testing Group 2 Roomba traces.
    pub roomba_frame_accuracy: Option<f64>,
}

/// Everything the section computed.
#[derive(Debug, Clone, Serialize)]
pub struct BeyondResults {
    pub settings: BeyondSettings,
    pub recognition: RecognitionResults,
    pub segmentation: Vec<SegmentationRow>,
}

impl BeyondResults {
    /// The learner of highest frame accuracy on the segments from `long` steps (the first among
    /// equals), the oracle left out: the learner the goals name.
    pub fn best_segmenter(&self) -> Option<&SegmentationRow> {
        self.segmentation
            .iter()
            .filter(|r| r.learner != LearnerColumn::Oracle.label())
            .fold(None, |best: Option<&SegmentationRow>, r| match best {
                Some(b) if b.long.frame_accuracy >= r.long.frame_accuracy => Some(b),
                _ => Some(r),
            })
    }

    /// The true strategies' row, when the oracle was run.
    pub fn oracle_segmenter(&self) -> Option<&SegmentationRow> {
        self.segmentation
            .iter()
            .find(|r| r.learner == LearnerColumn::Oracle.label())
    }
}

/// A switching trace and its true segments.
struct Switching {
    trace: Trace,
    truth: Vec<Segment>,
}

/// Runs the section on `protocol`'s maps and seed, with `protocol`'s strategies replaced.
pub fn run_beyond(
    trained: &Trained,
    settings: &BeyondSettings,
    recognition: &RecognitionSettings,
    learners: &LearnerSettings,
    protocol: &Protocol,
) -> Result<Option<BeyondResults>> {
    settings.validate()?;
    if !settings.enabled {
        return Ok(None);
    }
    let extended = Protocol {
        strategies: settings.strategies.clone(),
        ..protocol.clone()
    };
    let data = extended.prepare()?;
    let rec_settings = RecognitionSettings {
        memories: vec![settings.memory],
        thesis_compatible: false,
        memories_of: recognition
            .kinds
            .iter()
            .filter_map(|&k| Some((k, vec![*settings.memory_of.get(&k)?])))
            .collect(),
        ..recognition.clone()
    };
    let rec = run_recognition(
        trained,
        &rec_settings,
        learners,
        &extended,
        &data.training,
        &data.group1,
        &data.group2,
    )?;

    // The behaviours' training traces: the recognition's, and those outside its strategies recorded
    // now, as the protocol records them.
    let maps = protocol.training_maps()?;
    let training: Vec<(StrategyKind, Vec<Trace>)> = settings
        .behaviours
        .iter()
        .map(|&k| match data.training.iter().find(|(s, _)| *s == k) {
            Some(t) => Ok(t.clone()),
            None => Ok((k, training_traces(k, &maps, protocol.steps, protocol.seed)?)),
        })
        .collect::<Result<_>>()?;
    let conditions = [
        switching_traces(settings, protocol, settings.lengths, "mixed")?,
        switching_traces(
            settings,
            protocol,
            (settings.long, settings.lengths.1),
            "long",
        )?,
    ];
    let (condition_settings, roomba_settings) = settings.segment_settings();
    // The behaviours each condition's labels and truths are drawn from, and its name.
    let frames = [
        (&settings.behaviours[..], "mixed"),
        (&settings.behaviours[..], "long"),
    ];
    let roomba: Vec<Switching> = data
        .group2
        .iter()
        .filter(|t| t.strategy == StrategyKind::ROOMBA)
        .map(|t| roomba_modes(&t.trace))
        .collect();
    let roomba_parts = [
        StrategyKind::SPIRAL,
        StrategyKind::WALL_FOLLOW,
        StrategyKind::RND_CRASH,
    ];
    let mut rows = Vec::new();
    for &kind in &rec_settings.kinds {
        let models = train_recognisers(
            trained,
            kind,
            settings.memory_for(kind),
            recognition.alphabet,
            learners,
            protocol.seed,
            &training,
        )?;
        let scorers: Vec<&dyn SequenceModel> = sequence(&models);
        let learner = LearnerColumn::Learner(kind).label();
        let [mixed, long] = [0, 1].map(|i| {
            scores(&conditions[i], &frames[i], &learner, |t| {
                segment(&scorers, t, &condition_settings[i])
            })
        });
        let parts: Option<Vec<&dyn SequenceModel>> = roomba_parts
            .iter()
            .map(|k| {
                models
                    .iter()
                    .find(|m| m.label() == k.name())
                    .and_then(AnyModel::as_sequence_model)
            })
            .collect();
        let roomba_frame_accuracy = match parts {
            Some(parts) if !roomba.is_empty() => {
                let frames = (&roomba_parts[..], "roomba");
                let found = scores(&roomba, &frames, &learner, |t| {
                    segment(&parts, t, &roomba_settings)
                })?;
                Some(found.frame_accuracy)
            }
            _ => None,
        };
        rows.push(SegmentationRow {
            learner,
            mixed: mixed?,
            long: long?,
            roomba_frame_accuracy,
        });
    }
    // The oracle: the true strategies following the trace, exactly.
    let oracle = |kinds: &[StrategyKind], t: &Trace, s: &SegmentSettings| {
        let labels = kinds.iter().map(|k| k.name().to_owned()).collect();
        let lp: Vec<Vec<f64>> = kinds
            .iter()
            .map(|k| follow_log_probs(&mut *k.build(0), t))
            .collect();
        segment_emissions(labels, &lp, t.schema.action_count(), s)
    };
    let learner = LearnerColumn::Oracle.label();
    let [mixed, long] = [0, 1].map(|i| {
        scores(&conditions[i], &frames[i], &learner, |t| {
            oracle(&settings.behaviours, t, &condition_settings[i])
        })
    });
    let roomba_frame_accuracy = if roomba.is_empty() {
        None
    } else {
        let frames = (&roomba_parts[..], "roomba");
        let found = scores(&roomba, &frames, &learner, |t| {
            oracle(&roomba_parts, t, &roomba_settings)
        })?;
        Some(found.frame_accuracy)
    };
    rows.push(SegmentationRow {
        learner,
        mixed: mixed?,
        long: long?,
        roomba_frame_accuracy,
    });
    Ok(Some(BeyondResults {
        settings: settings.clone(),
        recognition: rec,
        segmentation: rows,
    }))
}

fn sequence(models: &[AnyModel]) -> Vec<&dyn SequenceModel> {
    models
        .iter()
        .map(|m| m.as_sequence_model().expect("checked when trained"))
        .collect()
}

/// The traces of one condition: each a schedule of `settings.segments` parts drawn from the
/// behaviours (never the same twice in a row), lengths from `lengths`, on its own random map.
fn switching_traces(
    settings: &BeyondSettings,
    protocol: &Protocol,
    lengths: (usize, usize),
    condition: &str,
) -> Result<Vec<Switching>> {
    (0..settings.traces)
        .into_par_iter()
        .map(|i| {
            let id = i.to_string();
            let s = seed::derive(protocol.seed, &["beyond", "schedule", condition, &id]);
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            let n = rng.random_range(settings.segments.0..=settings.segments.1);
            let mut parts: Vec<(StrategyKind, usize)> = Vec::with_capacity(n);
            let b = &settings.behaviours;
            for _ in 0..n {
                let mut k = b[rng.random_range(0..b.len())];
                while parts.last().is_some_and(|(p, _)| *p == k) {
                    k = b[rng.random_range(0..b.len())];
                }
                parts.push((k, rng.random_range(lengths.0..=lengths.1)));
            }
            let schedule = Schedule::new(parts)?;
            let map = protocol.test_maps.generate(seed::derive(
                protocol.seed,
                &["beyond", "map", condition, &id],
            ))?;
            let trace = record(&map, &mut schedule.agent(s), None, schedule.steps(), s)?
                .scheduled(&schedule);
            let truth = true_segments(&trace).expect("a schedule labels its trace");
            Ok(Switching { trace, truth })
        })
        .collect()
}

/// The mean frame accuracy and boundary F1 of `segmenter` over the traces, and its frames
/// (`frames`: the behaviours the labels and the truths are drawn from, and the condition's name;
/// `learner` names the matrix with it).
fn scores(
    traces: &[Switching],
    frames: &(&[StrategyKind], &str),
    learner: &str,
    segmenter: impl Fn(&Trace) -> Result<crate::eval::Segmentation> + Sync,
) -> Result<SegmentationScores> {
    let (kinds, condition) = *frames;
    let k = kinds.len();
    let index = |label: &str| {
        kinds.iter().position(|b| b.name() == label).ok_or_else(|| {
            Error::Invalid(format!(
                "segmentation: the label '{label}' is none of the condition's behaviours"
            ))
        })
    };
    let each: Vec<(f64, f64, Vec<usize>)> = traces
        .par_iter()
        .map(|s| {
            let found = segmenter(&s.trace)?.segments;
            // counts[given * k + true]: the steps of each pair of labels.
            let mut counts = vec![0usize; k * k];
            for truth in &s.truth {
                let t = index(&truth.label)?;
                for f in found
                    .iter()
                    .filter(|f| f.start < truth.end && truth.start < f.end)
                {
                    let overlap = f.end.min(truth.end) - f.start.max(truth.start);
                    counts[index(&f.label)? * k + t] += overlap;
                }
            }
            Ok((
                frame_accuracy(&s.truth, &found),
                boundary_f1(&s.truth, &found, BOUNDARY_TOLERANCE),
                counts,
            ))
        })
        .collect::<Result<_>>()?;
    let frames: Vec<f64> = each.iter().map(|e| e.0).collect();
    let boundaries: Vec<f64> = each.iter().map(|e| e.1).collect();
    let mut counts = vec![0usize; k * k];
    for (_, _, c) in &each {
        counts.iter_mut().zip(c).for_each(|(a, b)| *a += b);
    }
    let steps: Vec<usize> = (0..k)
        .map(|t| (0..k).map(|g| counts[g * k + t]).sum())
        .collect();
    let at = |b: StrategyKind| kinds.iter().position(|&x| x == b).expect("a row or column");
    let matrix = StrategyMatrix::from_fn(
        format!("segmentation_frames_{learner}_{condition}"),
        "labelled_as",
        kinds.to_vec(),
        kinds.to_vec(),
        |given, truth| {
            let (g, t) = (at(given), at(truth));
            // A behaviour no schedule drew has no steps: NaN, not a share.
            counts[g * k + t] as f64 / steps[t] as f64
        },
    );
    Ok(SegmentationScores {
        frame_accuracy: mean(&frames),
        boundary_f1: mean(&boundaries),
        frame_accuracy_se: standard_error(&frames),
        boundary_f1_se: standard_error(&boundaries),
        frames: matrix,
    })
}

/// The mean of `v` (0 when empty).
fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The standard error of the mean of `v`: the sample standard deviation (`n - 1` in its
/// denominator) over `sqrt(n)`; NaN with fewer than two values, which have no spread to measure.
fn standard_error(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = mean(v);
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (var / n).sqrt()
}

/// A Roomba trace with its acting mode at every step as the truth, each mode labelled by its
/// strategy.
fn roomba_modes(trace: &Trace) -> Switching {
    let label = |m: RoombaMode| match m {
        RoombaMode::Spiral => StrategyKind::SPIRAL.name(),
        RoombaMode::Follow => StrategyKind::WALL_FOLLOW.name(),
        RoombaMode::Bounce => StrategyKind::RND_CRASH.name(),
    };
    let mut rule = Roomba::default();
    let truth = label_runs(trace.observations.iter().map(|o| {
        let l = label(rule.acting(o.perception));
        rule.update(o.perception, o.action);
        l
    }));
    Switching {
        trace: trace.clone(),
        truth,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_count_each_true_behaviours_steps_by_label() {
        let seg = |start, end, label: &str| Segment::new(start, end, label);
        let (w, c, z) = (
            StrategyKind::WALK,
            StrategyKind::CRASH,
            StrategyKind::ZIGZAG,
        );
        let named = |episode: &str| {
            let mut t = Trace::default();
            t.meta.episode = Some(episode.into());
            t
        };
        // Two traces of 10 steps. The first: walk 0..6, crash 6..10, found walk 0..4, crash
        // 4..10. The second: crash 0..10, found crash 0..3, walk 3..10. Zigzag is never drawn.
        let traces = vec![
            Switching {
                trace: named("a"),
                truth: vec![seg(0, 6, "walk"), seg(6, 10, "crash")],
            },
            Switching {
                trace: named("b"),
                truth: vec![seg(0, 10, "crash")],
            },
        ];
        let found = |t: &Trace| crate::eval::Segmentation {
            labels: vec!["walk".into(), "crash".into(), "zigzag".into()],
            segments: match t.meta.episode.as_deref() {
                Some("a") => vec![seg(0, 4, "walk"), seg(4, 10, "crash")],
                _ => vec![seg(0, 3, "crash"), seg(3, 10, "walk")],
            },
            posterior: Vec::new(),
            switch: 0.5,
        };
        let kinds = [w, c, z];
        let s = scores(&traces, &(&kinds[..], "long"), "test", |t| Ok(found(t))).unwrap();
        // Walk's 6 steps: 4 as walk, 2 as crash. Crash's 14 steps: 4 + 3 as crash, 7 as walk.
        let f = &s.frames;
        assert_eq!(f.name(), "segmentation_frames_test_long");
        assert_eq!(f.get(w, w), Some(4.0 / 6.0));
        assert_eq!(f.get(c, w), Some(2.0 / 6.0));
        assert_eq!(f.get(z, w), Some(0.0));
        assert_eq!(f.get(c, c), Some(7.0 / 14.0));
        assert_eq!(f.get(w, c), Some(7.0 / 14.0));
        assert!(f.get(w, z).unwrap().is_nan(), "no zigzag steps: no share");
        // The mean over the traces weighs each alike: (8/10 + 3/10) / 2.
        assert!((s.frame_accuracy - 0.55).abs() < 1e-12);
        // Its standard error: deviations of 0.25 each, sample variance 0.125, over two traces.
        assert!(
            (s.frame_accuracy_se - 0.25).abs() < 1e-12,
            "{}",
            s.frame_accuracy_se
        );
        // A label none of the behaviours is an error naming it, not a panic.
        let odd = |_: &Trace| {
            let mut s = found(&named("a"));
            s.segments[1].label = "spiral".into();
            Ok(s)
        };
        let err = scores(&traces, &(&kinds[..], "long"), "test", odd).unwrap_err();
        assert!(err.to_string().contains("'spiral'"), "{err}");
    }

    #[test]
    fn the_standard_error_by_hand() {
        // Mean 2.5, squared deviations 2.25 + 0.25 + 0.25 + 2.25 = 5, sample variance 5 / 3.
        let se = standard_error(&[1.0, 2.0, 3.0, 4.0]);
        assert!((se - (5.0f64 / 3.0 / 4.0).sqrt()).abs() < 1e-12, "{se}");
        assert_eq!(standard_error(&[0.5, 0.5, 0.5]), 0.0);
        assert!(standard_error(&[0.7]).is_nan(), "one trace has no spread");
        assert!(standard_error(&[]).is_nan());
    }

    #[test]
    fn ctx_has_its_own_window_unless_the_config_says_otherwise() {
        let d = BeyondSettings::default();
        assert_eq!(
            d.memory_for(LearnerKind::Ctx),
            MemoryModel::new(4, 2).unwrap()
        );
        for k in [LearnerKind::Pfa, LearnerKind::Transducer, LearnerKind::Smm] {
            assert_eq!(d.memory_for(k), MemoryModel::MODEL3, "{k}");
        }
        // A config without the key keeps the default; an empty table puts every learner at
        // `memory`; a learner of its own gets its own.
        let parse = |toml: &str| -> BeyondSettings { toml::from_str(toml).unwrap() };
        assert_eq!(parse("traces = 3").memory_of, d.memory_of);
        let none = parse("[memory_of]\n");
        assert_eq!(none.memory_for(LearnerKind::Ctx), MemoryModel::MODEL3);
        let own = parse("[memory_of.transducer]\nperceptions = 1\nactions = 0\n");
        assert_eq!(own.memory_for(LearnerKind::Transducer), MemoryModel::MODEL1);
        assert_eq!(own.memory_for(LearnerKind::Ctx), MemoryModel::MODEL3);
        own.validate().unwrap();
        // Only learners that score traces run here.
        let e = parse("[memory_of.dt]\nperceptions = 1\nactions = 0\n")
            .validate()
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("beyond.memory_of.dt: "), "{e}");
    }

    #[test]
    fn the_conditions_are_told_their_shortest_segment() {
        let on = BeyondSettings::default();
        let ([mixed, long], roomba) = on.segment_settings();
        assert_eq!(
            (mixed.min_length, long.min_length, roomba.min_length),
            (100, 200, 1)
        );
        assert_eq!(mixed.switch, on.segment.switch);
        assert_eq!(on.shortest_segments(), Some((100, 200, 1)));
        let off = BeyondSettings {
            bounded: false,
            ..BeyondSettings::default()
        };
        assert_eq!(off.segment_settings(), ([off.segment; 2], off.segment));
        assert_eq!(off.shortest_segments(), None);
        let fixed = BeyondSettings {
            segment: SegmentSettings {
                min_length: 50,
                ..off.segment
            },
            ..off
        };
        assert_eq!(fixed.shortest_segments(), Some((50, 50, 50)));
    }
}
