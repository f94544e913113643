//! `lfo reproduce`: every experiment of the thesis's Section 4 from one config, and the findings of
//! its text checked against our numbers.
//!
//! An experiment is data: [`ReproduceConfig`] (TOML) holds the protocol (maps, seeds, steps), the
//! recognition settings and the cloning settings. The defaults are the thesis's protocol.

use super::beyond::{BeyondResults, BeyondSettings, run_beyond};
use super::cloning::{CloningReport, CloningSettings, CloningTimings, run_cloning};
use super::continuous::{ContinuousSettings, ContinuousStudy, run_continuous};
use super::findings::{Finding, findings};
use super::goals::{GoalCheck, goals};
use super::protocol::Protocol;
use super::recognition::{RecognitionResults, RecognitionSettings, run_recognition};
use super::sensors::{SensorSettings, SensorStudy, run_sensor_study};
use super::trained::Trained;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Everything `lfo reproduce` runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ReproduceConfig {
    pub protocol: Protocol,
    pub recognition: RecognitionSettings,
    pub cloning: CloningSettings,
    pub sensors: SensorSettings,
    /// Beyond the thesis: every registered strategy, segmentation, the Roomba's modes.
    pub beyond: BeyondSettings,
    /// The continuous world: the protocols with a disc robot of real pose (`docs/continuous.md`).
    pub continuous: ContinuousSettings,
}

impl ReproduceConfig {
    /// Reads a config from TOML text; `file` names it in errors. Missing keys take their defaults.
    pub fn from_toml(text: &str, file: &str) -> Result<ReproduceConfig> {
        let config: ReproduceConfig = toml::from_str(text).map_err(|e| {
            // The line of the span's first byte: the line breaks before it, plus one. (Counting
            // `lines()` of the text before it is one short when the span opens a line, as the
            // span of an unknown key does.)
            let line = e.span().map(|s| {
                let before = &text.as_bytes()[..s.start.min(text.len())];
                before.iter().filter(|&&b| b == b'\n').count() + 1
            });
            let message = e.message().to_owned();
            match line {
                Some(l) => Error::at(file, l, message),
                None => Error::in_file(file, message),
            }
        })?;
        // A setting out of range is this file's fault too: name it.
        config.validate().map_err(|e| match e {
            Error::Invalid(message) => Error::in_file(file, message),
            other => other,
        })?;
        Ok(config)
    }

    /// The config as TOML, to edit and pass back with `--config`.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("every config serialises")
    }

    /// Checks every setting, naming its key (`recognition.online_threshold`) in the error.
    pub fn validate(&self) -> Result<()> {
        self.protocol.validate()?;
        self.recognition.validate()?;
        self.cloning.validate()?;
        self.sensors.validate(&self.protocol)?;
        self.beyond.validate()?;
        self.continuous.validate()
    }

    /// The smaller run of `--quick`: fewer maps, shorter traces, and the sensor study's training
    /// sizes shrunk with the traces (by default a sixth, once and four times the quick protocol's
    /// data, as they are of the full one's; at least two observations per training map).
    pub fn quick(mut self) -> ReproduceConfig {
        let steps = self.protocol.steps;
        self.protocol = super::protocol::quick(self.protocol);
        self.beyond.traces = self.beyond.traces.min(12);
        let least = 2 * self.protocol.training_maps.len().max(1);
        let mut sizes: Vec<usize> = Vec::new();
        for &n in &self.sensors.sizes {
            let shrunk = (n as u128 * self.protocol.steps as u128 / steps.max(1) as u128) as usize;
            let shrunk = shrunk.max(least);
            if !sizes.contains(&shrunk) {
                sizes.push(shrunk);
            }
        }
        self.sensors.sizes = sizes;
        self
    }

    /// The continuous world's study on, with every learner (`--continuous`; its default four
    /// keep the default run's continuous section within 3 s).
    pub fn every_continuous_learner(mut self) -> ReproduceConfig {
        self.continuous.enabled = true;
        self.continuous.learners = crate::learn::LearnerKind::ALL.to_vec();
        self
    }
}

/// Reports the phases of a long run (the CLI draws progress bars; the library stays silent).
pub trait Progress: Sync {
    fn start(&self, phase: &str);
    fn finish(&self, phase: &str, seconds: f64);
}

/// No progress reporting.
pub struct Silent;

impl Progress for Silent {
    fn start(&self, _: &str) {}
    fn finish(&self, _: &str, _: f64) {}
}

/// Everything a reproduction computed. Deterministic: the same config gives the same JSON, whatever
/// the thread count (timings are kept apart, in [`Timings`]).
#[derive(Debug, Clone, Serialize)]
pub struct ReproduceResults {
    pub tool: String,
    pub version: String,
    pub config: ReproduceConfig,
    pub recognition: RecognitionResults,
    pub cloning: CloningReport,
    pub findings: Vec<Finding>,
    /// The goals of the hidden-state work (recognition, short traces, cloning), met or not.
    pub goals: Vec<GoalCheck>,
    /// The sensor study: recognition and cloning with each built-in sensor.
    pub sensors: SensorStudy,
    /// Beyond the thesis (when enabled).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beyond: Option<BeyondResults>,
    /// The continuous world (when enabled).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub continuous: Option<ContinuousStudy>,
}

/// Wall-clock seconds of each phase.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Timings {
    pub phases: Vec<(String, f64)>,
    pub cloning: Option<CloningTimings>,
}

impl Timings {
    /// The sum of the phases.
    pub fn total_seconds(&self) -> f64 {
        self.phases.iter().map(|(_, s)| s).sum()
    }
}

/// Runs every experiment of the config.
pub fn reproduce(
    config: &ReproduceConfig,
    progress: &dyn Progress,
) -> Result<(ReproduceResults, Timings)> {
    config.validate()?;
    let mut timings = Timings::default();
    let phase = |name: &str, timings: &mut Timings, start: Instant| {
        let s = start.elapsed().as_secs_f64();
        progress.finish(name, s);
        timings.phases.push((name.to_owned(), s));
    };
    let p = &config.protocol;

    progress.start("data");
    let t = Instant::now();
    let data = p.prepare()?;
    phase("data", &mut timings, t);

    progress.start("recognition");
    let t = Instant::now();
    // The beyond section reuses the recognition's models where it trains the same ones.
    let trained = Trained::default();
    let recognition = run_recognition(
        &trained,
        &config.recognition,
        &config.cloning.learner,
        p,
        &data.training,
        &data.group1,
        &data.group2,
    )?;
    phase("recognition", &mut timings, t);

    progress.start("cloning");
    let t = Instant::now();
    let cloning = run_cloning(
        &trained,
        &config.cloning,
        p,
        &data.training,
        &data.group1_maps,
        &data.group1,
    )?;
    phase("cloning", &mut timings, t);
    timings.cloning = Some(cloning.timings);

    progress.start("sensors");
    let t = Instant::now();
    let sensors = run_sensor_study(
        &config.sensors,
        &config.recognition,
        &config.cloning.learner,
        p,
        &data.group1_maps,
        &data.group2_maps,
    )?;
    phase("sensors", &mut timings, t);

    progress.start("beyond");
    let t = Instant::now();
    let beyond = run_beyond(
        &trained,
        &config.beyond,
        &config.recognition,
        &config.cloning.learner,
        p,
    )?;
    phase("beyond", &mut timings, t);

    progress.start("continuous");
    let t = Instant::now();
    let continuous = run_continuous(
        &config.continuous,
        &config.recognition,
        &config.cloning.learner,
        p,
    )?;
    phase("continuous", &mut timings, t);

    let findings = findings(&recognition, &cloning.report);
    let mut goals = goals(&recognition, &cloning.report);
    if let Some(b) = &beyond {
        goals.extend(super::goals::beyond_goals(b));
    }
    Ok((
        ReproduceResults {
            tool: "lfo".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            config: config.clone(),
            recognition,
            cloning: cloning.report,
            findings,
            goals,
            sensors,
            beyond,
            continuous,
        },
        timings,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::MemoryModel;
    use crate::learn::{Encoding, LearnerKind};

    /// Each bad setting is refused, and the error names its key.
    #[test]
    fn validate_names_the_key_of_every_bad_setting() {
        type Edit = Box<dyn Fn(&mut ReproduceConfig)>;
        let cases: Vec<(&str, Edit)> = vec![
            ("protocol.steps", Box::new(|c| c.protocol.steps = 1)),
            (
                "protocol.training_maps",
                Box::new(|c| c.protocol.training_maps.clear()),
            ),
            (
                "protocol.training_maps",
                Box::new(|c| c.protocol.training_maps = vec!["nowhere".into()]),
            ),
            (
                "protocol.training_maps",
                Box::new(|c| c.protocol.training_maps = vec!["office".into(), "office".into()]),
            ),
            ("protocol.group1", Box::new(|c| c.protocol.group1 = 0)),
            ("protocol.group2", Box::new(|c| c.protocol.group2 = 0)),
            (
                "protocol.test_maps",
                Box::new(|c| c.protocol.test_maps.rows = 2),
            ),
            (
                "protocol.test_maps",
                Box::new(|c| c.protocol.test_maps.obstacles = 100_000),
            ),
            (
                "recognition.memories",
                Box::new(|c| c.recognition.memories.clear()),
            ),
            (
                "recognition.memories",
                Box::new(|c| c.recognition.memories = vec![MemoryModel::MODEL1; 2]),
            ),
            (
                "recognition.kinds",
                Box::new(|c| c.recognition.kinds.clear()),
            ),
            (
                "recognition.kinds",
                Box::new(|c| c.recognition.kinds = vec![LearnerKind::Pfa; 2]),
            ),
            (
                "recognition.kinds",
                Box::new(|c| c.recognition.kinds = vec![LearnerKind::Dt]),
            ),
            (
                "recognition.lengths",
                Box::new(|c| c.recognition.lengths.clear()),
            ),
            (
                "recognition.lengths",
                Box::new(|c| c.recognition.lengths = vec![10, 0]),
            ),
            (
                "recognition.alphabet",
                Box::new(|c| c.recognition.alphabet = 3),
            ),
            (
                "recognition.online_threshold",
                Box::new(|c| c.recognition.online_threshold = f64::NAN),
            ),
            (
                "recognition.online_threshold",
                Box::new(|c| c.recognition.online_threshold = 1.0),
            ),
            (
                "recognition.online_threshold",
                Box::new(|c| c.recognition.online_threshold = 0.0),
            ),
            ("cloning.learners", Box::new(|c| c.cloning.learners.clear())),
            (
                "cloning.learners",
                Box::new(|c| c.cloning.learners = vec![LearnerKind::Dt; 2]),
            ),
            (
                "cloning.encodings",
                Box::new(|c| c.cloning.encodings.clear()),
            ),
            (
                "cloning.encodings",
                Box::new(|c| c.cloning.encodings = vec![Encoding::Codes; 2]),
            ),
            (
                "cloning.memories, cloning.mc_memories",
                Box::new(|c| {
                    c.cloning.memories.clear();
                    c.cloning.mc_memories.clear();
                }),
            ),
            (
                "cloning.mc_memories",
                Box::new(|c| c.cloning.mc_memories = vec![MemoryModel::MODEL2; 2]),
            ),
        ];
        ReproduceConfig::default().validate().unwrap();
        for (key, edit) in &cases {
            let mut c = ReproduceConfig::default();
            edit(&mut c);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.starts_with(&format!("{key}: ")), "{key}: {e}");
        }
        // An empty list of memories for one table kind is fine while the other has some.
        let mut c = ReproduceConfig::default();
        c.cloning.mc_memories.clear();
        c.validate().unwrap();
    }

    /// A learner's setting out of range in a config file is refused where it is read, naming the
    /// file, the learner and the setting.
    #[test]
    fn a_bad_learner_setting_in_a_config_file_is_refused() {
        for (text, what) in [
            ("[cloning.learner.knn]\nk = 0\n", "knn"),
            ("[cloning.learner.pnn]\nsigma = nan\n", "sigma"),
            ("[cloning.learner.svm]\n", "svm"),
        ] {
            let e = ReproduceConfig::from_toml(text, "c.toml")
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("c.toml"), "{e}");
            assert!(e.contains(what), "{e}");
        }
    }

    /// `--quick` shrinks the sensor study's sizes with the traces, keeping them valid.
    #[test]
    fn quick_shrinks_the_sensor_sizes_with_the_traces() {
        let quick = ReproduceConfig::default().quick();
        assert_eq!(quick.protocol.steps, 500);
        assert_eq!(quick.sensors.sizes, vec![500, 3000, 12000]);
        quick.validate().unwrap();
        // Sizes that would fall below two observations per training map, or onto each other,
        // become one size at the least.
        let mut c = ReproduceConfig::default();
        c.sensors.sizes = vec![12, 20, 36000];
        let quick = c.quick();
        assert_eq!(quick.sensors.sizes, vec![12, 12000]);
        quick.validate().unwrap();
        // A protocol already as short as the quick one keeps its sizes.
        let mut c = ReproduceConfig::default();
        c.protocol.steps = 300;
        assert_eq!(c.clone().quick().sensors.sizes, c.sensors.sizes);
    }

    #[test]
    fn a_nan_threshold_in_a_config_file_is_refused() {
        let e = ReproduceConfig::from_toml("[recognition]\nonline_threshold = nan\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("recognition.online_threshold"), "{e}");
        assert!(e.contains("NaN"), "{e}");
    }
}
