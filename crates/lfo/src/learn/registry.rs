//! Every learner by name, the settings of all of them in one serde struct, and the one [`train`]
//! that the CLI (`lfo train`) and the cloning experiment share.

use super::{
    AnyModel, DecisionTreeParams, Encoding, KnnParams, Learner, NaiveBayesParams, PfaParams,
    PfaPolicy, PfaReading, PnnParams, RpropParams, TransducerParams,
};
use crate::agents::MemoryModel;
use crate::error::{Error, Result};
use crate::trace::Trace;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The seven learners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LearnerKind {
    /// The thesis's PFA, acting by [`LearnerSettings::pfa_reading`].
    Pfa,
    /// The Witten-Bell transducer.
    Transducer,
    /// Decision tree.
    Dt,
    /// k-nearest neighbours.
    Knn,
    /// Naive Bayes.
    Nb,
    /// Probabilistic neural network.
    Pnn,
    /// Multilayer perceptron trained by RProp.
    Rprop,
}

impl LearnerKind {
    /// All seven: the thesis's six in its column order (Figure 7), then the transducer.
    pub const ALL: [LearnerKind; 7] = [
        LearnerKind::Pfa,
        LearnerKind::Dt,
        LearnerKind::Pnn,
        LearnerKind::Knn,
        LearnerKind::Rprop,
        LearnerKind::Nb,
        LearnerKind::Transducer,
    ];

    pub fn name(self) -> &'static str {
        match self {
            LearnerKind::Pfa => "pfa",
            LearnerKind::Transducer => "transducer",
            LearnerKind::Dt => "dt",
            LearnerKind::Knn => "knn",
            LearnerKind::Nb => "nb",
            LearnerKind::Pnn => "pnn",
            LearnerKind::Rprop => "rprop",
        }
    }

    /// Whether the learner reads features (and so depends on the [`Encoding`]); the automata
    /// count contexts directly.
    pub fn uses_encoding(self) -> bool {
        !matches!(self, LearnerKind::Pfa | LearnerKind::Transducer)
    }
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
                Error::Invalid(format!(
                    "learner '{s}': expected one of pfa, transducer, dt, knn, nb, pnn, rprop"
                ))
            })
    }
}

/// Every learner's hyperparameters. The defaults are each learner's own documented defaults
/// (taken from its params type, so they cannot drift apart).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerSettings {
    /// `|Sigma|` in the PFA's smoothing (default 5).
    pub pfa_alphabet: u8,
    /// How the PFA acts (default [`PfaReading::Smoothed`], see [`super::pfa_policy`]).
    pub pfa_reading: PfaReading,
    /// The pseudo-count of the smoothed reading (default 1).
    pub pfa_alpha: f64,
    /// Minimum training rows in each child of a tree split (default 2).
    pub dt_min_records: u32,
    /// Maximum tree depth (default none: the full tree).
    pub dt_max_depth: Option<u32>,
    /// Neighbours of KNN (default 3).
    pub knn_k: u32,
    /// Naive Bayes's Laplace pseudo-count (default 1).
    pub nb_alpha: f64,
    /// The PNN's kernel width (default 0.5).
    pub pnn_sigma: f64,
    /// Hidden neurons of the MLP (default 10).
    pub rprop_hidden: usize,
    /// RProp iterations (default 100).
    pub rprop_iterations: u32,
    /// Seed of the learners that draw random numbers (the MLP's initial weights; default 0).
    pub seed: u64,
}

impl Default for LearnerSettings {
    fn default() -> Self {
        let m = MemoryModel::MODEL1;
        let dt = DecisionTreeParams::new(m);
        let rprop = RpropParams::new(m);
        LearnerSettings {
            pfa_alphabet: PfaParams::new(m).alphabet(),
            pfa_reading: PfaReading::default(),
            pfa_alpha: 1.0,
            dt_min_records: dt.min_records,
            dt_max_depth: dt.max_depth,
            knn_k: KnnParams::new(m).k,
            nb_alpha: NaiveBayesParams::new(m).alpha,
            pnn_sigma: PnnParams::new(m).sigma,
            rprop_hidden: rprop.hidden,
            rprop_iterations: rprop.iterations,
            seed: rprop.seed,
        }
    }
}

/// Trains one learner on traces (each an episode) with a memory model. `encoding` is ignored by
/// the automata ([`LearnerKind::uses_encoding`]). Bad settings and empty training data are errors.
pub fn train(
    kind: LearnerKind,
    settings: &LearnerSettings,
    memory: MemoryModel,
    encoding: Encoding,
    traces: &[Trace],
    label: &str,
) -> Result<AnyModel> {
    Ok(match kind {
        LearnerKind::Pfa => {
            let pfa = PfaParams::new(memory)
                .with_alphabet(settings.pfa_alphabet)?
                .fit(traces, label)?;
            PfaPolicy::new(pfa, settings.pfa_reading, settings.pfa_alpha)?.into()
        }
        LearnerKind::Transducer => {
            AnyModel::Transducer(TransducerParams::new(memory).fit(traces, label)?)
        }
        LearnerKind::Dt => DecisionTreeParams {
            memory,
            encoding,
            min_records: settings.dt_min_records,
            max_depth: settings.dt_max_depth,
        }
        .fit(traces, label)?
        .into(),
        LearnerKind::Knn => KnnParams {
            memory,
            encoding,
            k: settings.knn_k,
        }
        .fit(traces, label)?
        .into(),
        LearnerKind::Nb => NaiveBayesParams {
            memory,
            encoding,
            alpha: settings.nb_alpha,
        }
        .fit(traces, label)?
        .into(),
        LearnerKind::Pnn => PnnParams {
            memory,
            encoding,
            sigma: settings.pnn_sigma,
        }
        .fit(traces, label)?
        .into(),
        LearnerKind::Rprop => RpropParams {
            memory,
            encoding,
            hidden: settings.rprop_hidden,
            iterations: settings.rprop_iterations,
            seed: settings.seed,
        }
        .fit(traces, label)?
        .into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{Policy, StrategyKind};
    use crate::trace::record;
    use crate::world::training_maps;

    #[test]
    fn names_round_trip_and_kinds_match_model_files() {
        for k in LearnerKind::ALL {
            assert_eq!(k.name().parse::<LearnerKind>().unwrap(), k);
            assert_eq!(k.to_string(), k.name());
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{k}\""));
        }
        assert!("svm".parse::<LearnerKind>().is_err());
        let maps = training_maps();
        let t = record(&maps[0], &mut StrategyKind::Crash.build(1), None, 300, 2).unwrap();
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
            assert_eq!(m.kind(), k.name());
            assert_eq!(m.label(), "crash");
            assert_eq!(m.memory(), MemoryModel::MODEL2);
        }
    }

    #[test]
    fn settings_reach_the_learners() {
        let maps = training_maps();
        let t = record(&maps[0], &mut StrategyKind::RndWalk.build(1), None, 300, 2).unwrap();
        let ts = std::slice::from_ref(&t);
        let m1 = MemoryModel::MODEL1;
        let mut s = LearnerSettings::default();
        assert_eq!(s.pfa_reading, PfaReading::Smoothed);
        let AnyModel::Pfa(p) = train(LearnerKind::Pfa, &s, m1, Encoding::OneHot, ts, "r").unwrap()
        else {
            panic!("not a pfa")
        };
        assert_eq!(p.reading(), PfaReading::Smoothed);
        assert!(p.is_stochastic());
        s.knn_k = 0;
        assert!(train(LearnerKind::Knn, &s, m1, Encoding::OneHot, ts, "r").is_err());
        s.pfa_alpha = -1.0;
        assert!(train(LearnerKind::Pfa, &s, m1, Encoding::OneHot, ts, "r").is_err());
        let json = serde_json::to_string(&LearnerSettings::default()).unwrap();
        let back: LearnerSettings = serde_json::from_str(&json).unwrap();
        assert_eq!(back, LearnerSettings::default());
        let partial: LearnerSettings = serde_json::from_str(r#"{"knn_k": 5}"#).unwrap();
        assert_eq!(partial.knn_k, 5);
        assert_eq!(partial.pnn_sigma, LearnerSettings::default().pnn_sigma);
        assert!(serde_json::from_str::<LearnerSettings>(r#"{"k": 5}"#).is_err());
    }
}
