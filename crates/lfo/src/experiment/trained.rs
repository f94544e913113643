//! The models a run has trained, kept so that an experiment asking for a model the run already has
//! gets it back instead of training it again: `lfo reproduce`'s cloning experiment clones with the
//! recognition experiment's automata, its beyond section recognises the thesis's six strategies at
//! Model 3 as the recognition experiment did and segments with the models its own recognition
//! trained, and the continuous study clones with its recognisers.
//!
//! A model is reused only when training would give the same model: the same learner and settings,
//! memory, label and training traces (compared whole, not by a hash), the same encoding if the
//! learner reads one, and the same seed if the seed can change the model on those traces
//! ([`LearnerSpec::seed_matters`](crate::learn::LearnerSpec::seed_matters)).
//! Only models that score traces are kept (the automata, which the experiments share); a
//! classifier, which no two experiments train alike, is trained each time and not held.

use crate::agents::MemoryModel;
use crate::error::Result;
use crate::learn::{AnyModel, Encoding, LearnerKind, LearnerSettings, LearnerSpec, train};
use crate::trace::Trace;
use std::sync::{Mutex, MutexGuard, PoisonError};

/// See the module docs.
#[derive(Default)]
pub struct Trained {
    models: Mutex<Vec<TrainedModel>>,
}

/// One kept model and what identifies it.
struct TrainedModel {
    spec: LearnerSpec,
    /// The seed it was trained with, when the seed can change it.
    seed: Option<u64>,
    memory: MemoryModel,
    /// The encoding, when the learner reads one.
    encoding: Option<Encoding>,
    label: String,
    traces: Vec<Trace>,
    model: AnyModel,
}

impl Trained {
    /// [`train`](crate::learn::train), or the model kept from a call that trained the same one.
    pub fn train(
        &self,
        kind: LearnerKind,
        settings: &LearnerSettings,
        memory: MemoryModel,
        encoding: Encoding,
        traces: &[Trace],
        label: &str,
    ) -> Result<AnyModel> {
        if !kind.scores_traces() {
            return train(kind, settings, memory, encoding, traces, label);
        }
        let spec = settings.spec(kind);
        let seed = spec.seed_matters(traces).then_some(settings.seed);
        let encoding_read = kind.uses_encoding().then_some(encoding);
        let same = |t: &TrainedModel| {
            t.memory == memory
                && t.label == label
                && t.seed == seed
                && t.encoding == encoding_read
                && t.spec == *spec
                && t.traces == traces
        };
        if let Some(t) = self.lock().iter().find(|t| same(t)) {
            return Ok(t.model.clone());
        }
        // Trained outside the lock, so that the run's other jobs go on; two jobs asking for the
        // same new model at once both train it, and the copies are equal.
        let model = train(kind, settings, memory, encoding, traces, label)?;
        self.lock().push(TrainedModel {
            spec: spec.clone(),
            seed,
            memory,
            encoding: encoding_read,
            label: label.to_owned(),
            traces: traces.to_vec(),
            model: model.clone(),
        });
        Ok(model)
    }

    /// The number of models kept.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> MutexGuard<'_, Vec<TrainedModel>> {
        // A panic elsewhere while the lock was held left no entry half-written (a push is the
        // only change), so the list is still good.
        self.models.lock().unwrap_or_else(PoisonError::into_inner)
    }
}
