//! The one list of learners, and everything derived from it.
//!
//! Each learner is a module (its params type, its model) plus **one line** in [`learners!`] below:
//! `Variant = "name": ParamsType => ModelType;`. From that line the macro derives
//!
//! - [`LearnerKind`]: the learner by name (`ALL` in line order, `name`, `Display`, `FromStr` and
//!   serde, whose messages list the registered names),
//! - [`LearnerSpec`]: one serde-tagged enum (`kind = "knn"`) over the params types, each type
//!   keeping its own defaults and checks,
//! - [`AnyModel`]: a trained model of any learner, its `kind` in model files, and the dispatch of
//!   model-file loading,
//! - the `Registered` impl that ties a params type to its kind: [`LearnerParams`] requires it, so a
//!   learner implemented but not listed here does not compile.
//!
//! Why a `macro_rules!` table and not `strum` or `clap::ValueEnum`: the names, the params enum and
//! the model enum must come from the same list, and no derive crate spans three enums; the macro
//! needs no dependency (the library does not depend on clap). What a learner *is* stays with the
//! learner: whether it reads features is [`LearnerParams::USES_ENCODING`], whether its model
//! scores traces is `StoredModel::as_sequence_model` (the automata answer `Some`).
//!
//! [`LearnerSettings`] holds one spec per learner (the reproduction's `[cloning.learner.NAME]`
//! tables) and [`train`] is the one entry point the CLI and the experiments share.

use super::automata::iohmm::{Iohmm, IohmmParams};
use super::automata::pfa_policy::{PfaPolicy, PfaPolicyParams};
use super::automata::smm::{Smm, SmmParams};
use super::automata::transducer::{Transducer, TransducerParams};
use super::classifiers::bayes::{NaiveBayesModel, NaiveBayesParams};
use super::classifiers::features::Encoding;
use super::classifiers::knn::{KnnModel, KnnParams};
use super::classifiers::mlp::{MlpModel, RpropParams};
use super::classifiers::pnn::{PnnModel, PnnParams};
use super::classifiers::tree::{DecisionTreeModel, DecisionTreeParams};
use super::model_file::{StoredModel, read_model, write_model};
use super::{Learner, SequenceModel};
use crate::agents::{Behaviour, MemoryModel, Policy, Strategy};
use crate::error::{Error, Result};
use crate::trace::Trace;
use serde::de::{DeserializeOwned, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::io::{self, Write};
use std::str::FromStr;

/// Ties a params type to its line of the registry (implemented by [`learners!`] only).
pub trait Registered: Sized {
    const KIND: LearnerKind;
    /// The params inside a spec of this kind.
    fn of(spec: &LearnerSpec) -> Option<&Self>;
    fn into_spec(self) -> LearnerSpec;
}

/// A learner's hyperparameters as the registry uses them: serde with defaults (unknown names are
/// errors), checked in linfa's style, and set up for one training run.
pub trait LearnerParams:
    Registered + Learner + Default + Clone + PartialEq + fmt::Debug + Serialize + DeserializeOwned
{
    /// Whether the learner reads features (and so depends on the [`Encoding`]); the automata count
    /// contexts directly.
    const USES_ENCODING: bool;

    /// Whether its models score whole traces ([`SequenceModel`]): the learners recognition uses.
    const SCORES_TRACES: bool;

    /// What a training run fixes besides the hyperparameters (learners that do not draw random
    /// numbers, or read no features, ignore the rest).
    fn set_up(&mut self, memory: MemoryModel, encoding: Encoding, seed: u64);

    /// Every hyperparameter in its range; the message names the learner and the setting.
    fn check(&self) -> Result<()>;

    /// Whether the seed can change the model trained on `traces`: when it cannot, one model
    /// serves every seed and an experiment may train it once. A learner that draws random
    /// numbers says `true` (the default), one that draws none `false`.
    fn seed_matters(&self, _traces: &[Trace]) -> bool {
        true
    }
}

macro_rules! learners {
    ($( $(#[$doc:meta])* $variant:ident = $name:literal : $params:ty => $model:ty; )*) => {
        /// Every learner, by name.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        pub enum LearnerKind {
            $( $(#[$doc])* #[serde(rename = $name)] $variant, )*
        }

        impl LearnerKind {
            /// Every learner, in the registry's order (the thesis's Figure 7 columns, then ours).
            pub const ALL: [LearnerKind; [$($name),*].len()] = [$(LearnerKind::$variant),*];

            pub fn name(self) -> &'static str {
                match self { $(LearnerKind::$variant => $name,)* }
            }

            /// Whether the learner reads features ([`LearnerParams::USES_ENCODING`]).
            pub fn uses_encoding(self) -> bool {
                match self { $(LearnerKind::$variant => <$params as LearnerParams>::USES_ENCODING,)* }
            }

            /// Whether its models score traces ([`LearnerParams::SCORES_TRACES`]).
            pub fn scores_traces(self) -> bool {
                match self { $(LearnerKind::$variant => <$params as LearnerParams>::SCORES_TRACES,)* }
            }
        }

        /// One learner with its hyperparameters; serde form `{kind = "NAME", ...its params}`.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind")]
        pub enum LearnerSpec {
            $( $(#[$doc])* #[serde(rename = $name)] $variant($params), )*
        }

        $(impl Registered for $params {
            const KIND: LearnerKind = LearnerKind::$variant;
            #[allow(unreachable_patterns)]
            fn of(spec: &LearnerSpec) -> Option<&Self> {
                match spec { LearnerSpec::$variant(p) => Some(p), _ => None }
            }
            fn into_spec(self) -> LearnerSpec {
                LearnerSpec::$variant(self)
            }
        })*

        impl LearnerSpec {
            /// The learner's own defaults.
            pub fn default_of(kind: LearnerKind) -> LearnerSpec {
                match kind { $(LearnerKind::$variant => LearnerSpec::$variant(<$params>::default()),)* }
            }

            pub fn kind(&self) -> LearnerKind {
                match self { $(LearnerSpec::$variant(_) => LearnerKind::$variant,)* }
            }

            pub fn check(&self) -> Result<()> {
                match self { $(LearnerSpec::$variant(p) => p.check(),)* }
            }

            /// Whether the seed can change the model trained on `traces`
            /// ([`LearnerParams::seed_matters`]).
            pub fn seed_matters(&self, traces: &[Trace]) -> bool {
                match self { $(LearnerSpec::$variant(p) => p.seed_matters(traces),)* }
            }

            /// Trains on traces (each an episode); bad settings and empty data are errors.
            pub fn train(
                &self,
                memory: MemoryModel,
                encoding: Encoding,
                seed: u64,
                traces: &[Trace],
                label: &str,
            ) -> Result<AnyModel> {
                match self {
                    $(LearnerSpec::$variant(p) => {
                        let mut p = p.clone();
                        p.set_up(memory, encoding, seed);
                        p.check()?;
                        p.fit(traces, label).map(AnyModel::from)
                    })*
                }
            }

            fn serialize_params<M: SerializeMap>(&self, map: &mut M) -> std::result::Result<(), M::Error> {
                match self { $(LearnerSpec::$variant(p) => map.serialize_entry($name, p),)* }
            }

            fn next_params<'de, A: MapAccess<'de>>(
                kind: LearnerKind,
                map: &mut A,
            ) -> std::result::Result<LearnerSpec, A::Error> {
                Ok(match kind { $(LearnerKind::$variant => LearnerSpec::$variant(map.next_value()?),)* })
            }
        }

        /// Any trained model, as a [`Behaviour`] (and, for the automata, a [`SequenceModel`]).
        #[derive(Debug, Clone)]
        pub enum AnyModel {
            $( $(#[$doc])* $variant($model), )*
        }

        $(impl From<$model> for AnyModel {
            fn from(m: $model) -> Self {
                AnyModel::$variant(m)
            }
        })*

        impl AnyModel {
            /// The learner that made it (the model file's `kind`).
            pub fn learner(&self) -> LearnerKind {
                match self { $(AnyModel::$variant(_) => LearnerKind::$variant,)* }
            }

            /// The memory model it was trained with (for a hidden-state model, its fallback context).
            pub fn memory(&self) -> MemoryModel {
                match self { $(AnyModel::$variant(m) => StoredModel::memory(m),)* }
            }

            pub fn as_behaviour(&self) -> &dyn Behaviour {
                match self { $(AnyModel::$variant(m) => m,)* }
            }

            /// The model as a trace scorer, when it is one (the automata).
            pub fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
                match self { $(AnyModel::$variant(m) => m.as_sequence_model(),)* }
            }

            pub(crate) fn write_json(&self, w: &mut dyn Write) -> io::Result<()> {
                let kind = self.kind();
                match self { $(AnyModel::$variant(m) => write_model(m, kind, w),)* }
            }

            /// Reads a model file of a known kind (header already checked).
            pub(crate) fn read_kind(kind: LearnerKind, text: &str, file: &str) -> Result<AnyModel> {
                match kind {
                    $(LearnerKind::$variant => {
                        read_model::<$model>(text, file, $name).map(AnyModel::$variant)
                    })*
                }
            }
        }
    };
}

learners! {
    /// The thesis's PFA, acting by its reading ([`PfaPolicyParams::reading`]).
    Pfa = "pfa": PfaPolicyParams => PfaPolicy;
    /// Decision tree.
    Dt = "dt": DecisionTreeParams => DecisionTreeModel;
    /// Probabilistic neural network.
    Pnn = "pnn": PnnParams => PnnModel;
    /// k-nearest neighbours.
    Knn = "knn": KnnParams => KnnModel;
    /// Multilayer perceptron trained by RProp.
    Rprop = "rprop": RpropParams => MlpModel;
    /// Naive Bayes.
    Nb = "nb": NaiveBayesParams => NaiveBayesModel;
    /// The Witten-Bell transducer.
    Transducer = "transducer": TransducerParams => Transducer;
    /// The context learner: history features chosen per strategy by held-out likelihood.
    Ctx = "ctx": super::automata::ctx::CtxParams => super::automata::ctx::CtxModel;
    /// The stochastic Mealy machine learned by state merging.
    Smm = "smm": SmmParams => Smm;
    /// The input-output hidden Markov model.
    Iohmm = "iohmm": IohmmParams => Iohmm;
}

impl LearnerKind {
    /// The registered names, in order.
    pub fn names() -> impl Iterator<Item = &'static str> {
        LearnerKind::ALL.into_iter().map(LearnerKind::name)
    }

    /// The learners whose models score traces (the recognisers), in the registry's order: the
    /// default of `recognition.kinds`, so a new sequence learner joins recognition as soon as it
    /// is registered.
    pub fn sequence_learners() -> impl Iterator<Item = LearnerKind> {
        LearnerKind::ALL.into_iter().filter(|k| k.scores_traces())
    }

    /// Their names, comma-separated, for help and error messages.
    pub fn sequence_learner_names() -> String {
        LearnerKind::sequence_learners()
            .map(LearnerKind::name)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn names_list() -> String {
    LearnerKind::names().collect::<Vec<_>>().join(", ")
}

impl fmt::Display for LearnerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LearnerKind {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase();
        LearnerKind::ALL
            .into_iter()
            .find(|k| k.name() == t)
            .ok_or_else(|| {
                Error::Invalid(format!("learner '{s}': expected one of {}", names_list()))
            })
    }
}

impl Behaviour for AnyModel {
    fn label(&self) -> &str {
        self.as_behaviour().label()
    }
    fn is_stochastic(&self) -> bool {
        self.as_behaviour().is_stochastic()
    }
    fn agent(&self, seed: u64) -> Box<dyn Strategy + '_> {
        self.as_behaviour().agent(seed)
    }
    fn as_policy(&self) -> Option<&dyn Policy> {
        self.as_behaviour().as_policy()
    }
    fn schema(&self) -> std::sync::Arc<crate::world::Schema> {
        self.as_behaviour().schema()
    }
}

/// Every learner's hyperparameters, one [`LearnerSpec`] per registered learner (each its own
/// defaults), and the seed of the learners that draw random numbers.
///
/// Serde form: `seed = N` and one table per learner by name, e.g. `[cloning.learner.knn] k = 5`;
/// a learner left out keeps its defaults; an unknown name or setting, or a setting out of range, is
/// an error when the file is read.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnerSettings {
    /// Seed of the learners that draw random numbers (the MLP's initial weights; default 0).
    pub seed: u64,
    /// In [`LearnerKind::ALL`] order, one per kind.
    specs: Vec<LearnerSpec>,
}

impl Default for LearnerSettings {
    fn default() -> Self {
        LearnerSettings {
            seed: 0,
            specs: LearnerKind::ALL
                .into_iter()
                .map(LearnerSpec::default_of)
                .collect(),
        }
    }
}

impl LearnerSettings {
    fn index(kind: LearnerKind) -> usize {
        LearnerKind::ALL
            .iter()
            .position(|&k| k == kind)
            .expect("every kind is in ALL")
    }

    /// The spec of one learner.
    pub fn spec(&self, kind: LearnerKind) -> &LearnerSpec {
        &self.specs[Self::index(kind)]
    }

    /// One learner's params, by type: `settings.get::<KnnParams>().k`.
    pub fn get<P: LearnerParams>(&self) -> &P {
        P::of(self.spec(P::KIND)).expect("the spec at a kind's index is of that kind")
    }

    /// The same settings with one learner's spec replaced (checked).
    pub fn with_spec(mut self, spec: LearnerSpec) -> Result<LearnerSettings> {
        spec.check()?;
        let i = Self::index(spec.kind());
        self.specs[i] = spec;
        Ok(self)
    }

    /// The same settings with one learner's params replaced (checked).
    pub fn with<P: LearnerParams>(self, params: P) -> Result<LearnerSettings> {
        self.with_spec(params.into_spec())
    }

    /// The same settings under another seed.
    pub fn with_seed(&self, seed: u64) -> LearnerSettings {
        LearnerSettings {
            seed,
            specs: self.specs.clone(),
        }
    }

    pub fn check(&self) -> Result<()> {
        self.specs.iter().try_for_each(LearnerSpec::check)
    }
}

impl Serialize for LearnerSettings {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(1 + self.specs.len()))?;
        map.serialize_entry("seed", &self.seed)?;
        for spec in &self.specs {
            spec.serialize_params(&mut map)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for LearnerSettings {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct SettingsVisitor;
        impl<'de> Visitor<'de> for SettingsVisitor {
            type Value = LearnerSettings;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "`seed` and a table per learner ({})", names_list())
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<LearnerSettings, A::Error> {
                use serde::de::Error as _;
                let mut settings = LearnerSettings::default();
                let mut seen = Vec::new();
                while let Some(key) = map.next_key::<String>()? {
                    if key == "seed" {
                        settings.seed = map.next_value()?;
                        continue;
                    }
                    let kind: LearnerKind = key.parse().map_err(|_| {
                        A::Error::custom(format!(
                            "unknown learner `{key}`, expected `seed` or one of {}",
                            names_list()
                        ))
                    })?;
                    if seen.contains(&kind) {
                        return Err(A::Error::custom(format!("learner `{key}` given twice")));
                    }
                    seen.push(kind);
                    let spec = LearnerSpec::next_params(kind, &mut map)?;
                    spec.check().map_err(A::Error::custom)?;
                    settings.specs[LearnerSettings::index(kind)] = spec;
                }
                Ok(settings)
            }
        }
        d.deserialize_map(SettingsVisitor)
    }
}

/// Trains one learner, with its spec from `settings`, on traces (each an episode) with a memory
/// model. `encoding` is ignored by the automata ([`LearnerKind::uses_encoding`]). Bad settings and
/// empty training data are errors.
pub fn train(
    kind: LearnerKind,
    settings: &LearnerSettings,
    memory: MemoryModel,
    encoding: Encoding,
    traces: &[Trace],
    label: &str,
) -> Result<AnyModel> {
    settings
        .spec(kind)
        .train(memory, encoding, settings.seed, traces, label)
}

/// The candidates of recognition and segmentation: models that score traces, one per behaviour
/// label, all of one schema. `names[i]` is how messages call `models[i]` (its file, or its place
/// in a list); the first problem found is the error.
pub fn sequence_candidates<'m>(
    models: &[&'m AnyModel],
    names: &[String],
) -> Result<Vec<&'m dyn SequenceModel>> {
    assert_eq!(models.len(), names.len(), "one name per model");
    let Some(first) = models.first() else {
        return Err(Error::Invalid(
            "no candidate model: expected at least one".into(),
        ));
    };
    for (i, m) in models.iter().enumerate() {
        if let Some(j) = models[..i].iter().position(|o| o.label() == m.label()) {
            return Err(Error::Invalid(format!(
                "{} and {} are both labelled '{}': expected one model per behaviour (retrain one \
                 with another label)",
                names[j],
                names[i],
                m.label()
            )));
        }
    }
    let schema = first.schema();
    let mut out = Vec::with_capacity(models.len());
    for (&m, name) in models.iter().zip(names) {
        let Some(scorer) = m.as_sequence_model() else {
            return Err(Error::Invalid(format!(
                "{name}: a '{}' model gives no probability to whole traces; recognition needs a \
                 model of one of {}",
                m.kind(),
                LearnerKind::sequence_learner_names()
            )));
        };
        if let Some(d) = schema.difference(&m.schema()) {
            return Err(Error::Invalid(format!(
                "{} and {name} were trained on different schemas: {}",
                names[0],
                d.replace("the trace's schema", "the second's schema")
                    .replace("the model's", "the first's")
            )));
        }
        out.push(scorer);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::StrategyKind;
    use crate::learn::PfaReading;
    use crate::trace::record;
    use crate::world::training_maps;

    #[test]
    fn names_round_trip_and_kinds_match_model_files() {
        for k in LearnerKind::ALL {
            assert_eq!(k.name().parse::<LearnerKind>().unwrap(), k);
            assert_eq!(k.to_string(), k.name());
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{k}\""));
            assert_eq!(LearnerSpec::default_of(k).kind(), k);
        }
        let e = "svm".parse::<LearnerKind>().unwrap_err().to_string();
        assert!(
            e.contains("pfa, dt, pnn, knn, rprop, nb, transducer"),
            "{e}"
        );
        let maps = training_maps();
        let t = record(&maps[0], &mut StrategyKind::CRASH.build(1), None, 300, 2).unwrap();
        let s = LearnerSettings::default();
        for k in LearnerKind::ALL {
            let m = train(
                k,
                &s,
                MemoryModel::MODEL2,
                Encoding::Codes,
                std::slice::from_ref(&t),
                "crash",
            )
            .unwrap();
            assert_eq!(m.learner(), k);
            assert_eq!(m.kind(), k.name());
            assert_eq!(m.label(), "crash");
            assert_eq!(m.memory(), MemoryModel::MODEL2);
            // A model that scores traces counts contexts: it reads no features.
            if m.as_sequence_model().is_some() {
                assert!(!k.uses_encoding(), "{k}");
            }
        }
    }

    #[test]
    fn a_learner_whose_seed_does_not_matter_trains_one_model_under_every_seed() {
        let maps = training_maps();
        let ts: Vec<Trace> = (0..2)
            .map(|i| record(&maps[i], &mut StrategyKind::RND_WALK.build(1), None, 300, 2).unwrap())
            .collect();
        let json = |k: LearnerKind, seed: u64| {
            let s = LearnerSettings::default().with_seed(seed);
            let m = train(k, &s, MemoryModel::MODEL2, Encoding::OneHot, &ts, "r").unwrap();
            let mut out = Vec::new();
            m.write_json(&mut out).unwrap();
            out
        };
        for k in LearnerKind::ALL {
            if !LearnerSettings::default().spec(k).seed_matters(&ts) {
                assert!(json(k, 1) == json(k, 2), "{k}: another seed, another model");
            }
        }
        // The learners that draw random numbers say so.
        for k in [LearnerKind::Rprop, LearnerKind::Iohmm] {
            assert!(LearnerSettings::default().spec(k).seed_matters(&ts), "{k}");
        }
    }

    #[test]
    fn settings_reach_the_learners() {
        let maps = training_maps();
        let t = record(&maps[0], &mut StrategyKind::RND_WALK.build(1), None, 300, 2).unwrap();
        let ts = std::slice::from_ref(&t);
        let m1 = MemoryModel::MODEL1;
        let s = LearnerSettings::default();
        assert_eq!(s.get::<PfaPolicyParams>().reading, PfaReading::Smoothed);
        let AnyModel::Pfa(p) = train(LearnerKind::Pfa, &s, m1, Encoding::OneHot, ts, "r").unwrap()
        else {
            panic!("not a pfa")
        };
        assert_eq!(p.reading(), PfaReading::Smoothed);
        assert!(Policy::is_stochastic(&p));
        let knn0 = LearnerSpec::Knn(KnnParams {
            k: 0,
            ..KnnParams::default()
        });
        assert!(knn0.train(m1, Encoding::OneHot, 0, ts, "r").is_err());
        assert!(s.clone().with_spec(knn0).is_err());
        let json = serde_json::to_string(&LearnerSettings::default()).unwrap();
        let back: LearnerSettings = serde_json::from_str(&json).unwrap();
        assert_eq!(back, LearnerSettings::default());
        let partial: LearnerSettings = serde_json::from_str(r#"{"knn": {"k": 5}}"#).unwrap();
        assert_eq!(partial.get::<KnnParams>().k, 5);
        assert_eq!(
            partial.get::<PnnParams>(),
            LearnerSettings::default().get::<PnnParams>()
        );
    }

    #[test]
    fn settings_files_are_checked_when_read() {
        let toml_text = toml::to_string(&LearnerSettings::default()).unwrap();
        assert!(toml_text.contains("[knn]\nk = 3"), "{toml_text}");
        let back: LearnerSettings = toml::from_str(&toml_text).unwrap();
        assert_eq!(back, LearnerSettings::default());
        for (text, want) in [
            ("[knn]\nk = 0", "k must be at least 1"),
            ("[pnn]\nsigma = nan", "sigma must be a finite number > 0"),
            ("[pnn]\nsigma = -1.0", "sigma must be a finite number > 0"),
            ("[nb]\nalpha = 0.0", "alpha must be a finite number > 0"),
            ("[pfa]\nalpha = inf", "alpha must be a finite number > 0"),
            ("[pfa]\nalphabet = 3", "alphabet size 3"),
            ("[dt]\nmin_records = 0", "min_records must be at least 1"),
            ("[dt]\nmax_depth = 0", "max_depth must be at least 1"),
            ("[rprop]\nhidden = 0", "hidden must be"),
            ("[rprop]\niterations = 0", "iterations must be at least 1"),
            ("[knn]\nkk = 3", "unknown field `kk`"),
            ("[svm]\nc = 1", "unknown learner `svm`"),
            ("[knn]\nmemory = 3", "unknown field `memory`"),
        ] {
            let e = toml::from_str::<LearnerSettings>(text)
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn specs_are_tagged_by_kind() {
        let spec: LearnerSpec = toml::from_str("kind = \"knn\"\nk = 7").unwrap();
        assert_eq!(
            spec,
            LearnerSpec::Knn(KnnParams {
                k: 7,
                ..KnnParams::default()
            })
        );
        let e = toml::from_str::<LearnerSpec>("kind = \"knn\"\nsigma = 1.0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sigma"), "{e}");
    }

    /// The registry is the only list: every docs entry is registered and every registered learner
    /// has its docs entry (the learners table of `docs/learners.md`).
    #[test]
    fn docs_list_exactly_the_registered_learners() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/learners.md");
        let docs = std::fs::read_to_string(path).unwrap();
        let mut documented: Vec<&str> = docs
            .lines()
            .filter_map(|l| l.strip_prefix("| `"))
            .filter_map(|l| l.split_once('`').map(|(name, _)| name))
            .collect();
        documented.sort_unstable();
        let mut registered: Vec<&str> = LearnerKind::names().collect();
        registered.sort_unstable();
        assert_eq!(documented, registered);
    }
}
