//! Learners, trained models and agents: `lfo.Learner`, `lfo.Model`, `lfo.Agent`, and the
//! functions over models (recognition, segmentation, the reproduction).

use crate::trace::{PySchema, PyTrace, owned};
use crate::{detached, py_err};
use lfo::agents::{Behaviour, MemoryModel, Strategy, StrategyKind, argmax, sample};
use lfo::eval::{DistanceSetting, Divisor, LogBase, SegmentSettings, Switch};
use lfo::learn::{AnyModel, Encoding, LearnerKind, LearnerSpec, SequenceModel};
use lfo::trace::{Sensing, Trace};
use lfo::world::{Perception, Pos, Schema, Sensor, load_map};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use rand::RngExt;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// A memory model from Python: `1`, `2`, `3` (the thesis's), `"k,j"`, or a pair `(k, j)`.
fn memory_of(m: Option<&Bound<'_, PyAny>>) -> PyResult<MemoryModel> {
    let Some(m) = m else {
        return Ok(MemoryModel::MODEL3);
    };
    let text = if let Ok((k, j)) = m.extract::<(u8, u8)>() {
        format!("{k},{j}")
    } else if let Ok(n) = m.extract::<u8>() {
        n.to_string()
    } else if let Ok(s) = m.extract::<String>() {
        s
    } else {
        return Err(PyTypeError::new_err(
            "memory: expected 1, 2, 3, \"k,j\" or a pair (k, j)",
        ));
    };
    text.parse().map_err(py_err)
}

/// A learner by registry name with its settings: `Learner("knn", memory=2, k=5)`. The settings
/// are the learner's table of `lfo reproduce --print-config` (docs/learners.md); an unknown name
/// or setting, or one out of range, is a `ValueError` naming it.
#[pyclass(name = "Learner", module = "lfo")]
pub struct PyLearner {
    spec: LearnerSpec,
    memory: MemoryModel,
    encoding: Encoding,
    seed: u64,
    /// The model of the last `fit`, grown by `partial_fit`.
    model: Option<Arc<AnyModel>>,
}

#[pymethods]
impl PyLearner {
    #[new]
    #[pyo3(signature = (name, memory = None, encoding = "onehot", seed = 0, **params))]
    fn new(
        py: Python<'_>,
        name: &str,
        memory: Option<&Bound<'_, PyAny>>,
        encoding: &str,
        seed: u64,
        params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let kind: LearnerKind = name.parse().map_err(py_err)?;
        let memory = memory_of(memory)?;
        let encoding: Encoding = encoding.parse().map_err(py_err)?;
        // The settings in their serde form, as a config file gives them.
        let json = py.import("json")?;
        let params = match params {
            Some(p) => json.call_method1("dumps", (p,))?.extract::<String>()?,
            None => "{}".to_owned(),
        };
        let mut doc: serde_json::Value = serde_json::from_str(&params)
            .map_err(|e| PyValueError::new_err(format!("settings of '{kind}': {e}")))?;
        doc["kind"] = serde_json::Value::from(kind.name());
        let spec: LearnerSpec = serde_json::from_value(doc)
            .map_err(|e| PyValueError::new_err(format!("settings of '{kind}': {e}")))?;
        spec.check().map_err(py_err)?;
        Ok(PyLearner {
            spec,
            memory,
            encoding,
            seed,
            model: None,
        })
    }

    #[getter]
    fn name(&self) -> &'static str {
        self.spec.kind().name()
    }

    #[getter]
    fn memory(&self) -> String {
        self.memory.to_string()
    }

    /// The learner's settings (its defaults, with the ones given), as a dict.
    fn get_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut doc =
            serde_json::to_value(&self.spec).map_err(|e| PyValueError::new_err(e.to_string()))?;
        if let Some(map) = doc.as_object_mut() {
            map.remove("kind");
        }
        crate::to_py(py, &doc)
    }

    /// Trains on traces (each one episode) and returns the model; `label` names the behaviour
    /// (default: the traces' common `strategy` label).
    #[pyo3(signature = (traces, label = None))]
    fn fit(
        &mut self,
        py: Python<'_>,
        traces: Vec<PyTrace>,
        label: Option<String>,
    ) -> PyResult<PyModel> {
        let model = Arc::new(self.train(py, &traces, label)?);
        self.model = Some(model.clone());
        Ok(PyModel(model))
    }

    /// Trains on more traces and adds them to the model of the previous `fit` or `partial_fit`
    /// (the first call is a `fit`): for data that comes in shards, with the same result as one fit
    /// on all of it (learners whose models are sums of counts: pfa, transducer).
    #[pyo3(signature = (traces, label = None))]
    fn partial_fit(
        &mut self,
        py: Python<'_>,
        traces: Vec<PyTrace>,
        label: Option<String>,
    ) -> PyResult<PyModel> {
        let label = label.or_else(|| self.model.as_ref().map(|m| m.label().to_owned()));
        let part = self.train(py, &traces, label)?;
        let model = match &self.model {
            None => part,
            Some(m) => m.merge(&part).map_err(py_err)?,
        };
        let model = Arc::new(model);
        self.model = Some(model.clone());
        Ok(PyModel(model))
    }

    /// The model of the last `fit` or `partial_fit`, or `None`.
    #[getter]
    fn model_(&self) -> Option<PyModel> {
        self.model.clone().map(PyModel)
    }

    fn __repr__(&self) -> String {
        format!("Learner('{}', memory={})", self.name(), self.memory)
    }
}

impl PyLearner {
    fn train(
        &self,
        py: Python<'_>,
        traces: &[PyTrace],
        label: Option<String>,
    ) -> PyResult<AnyModel> {
        let label = match label {
            Some(l) => l,
            None => common_label(traces)?,
        };
        let traces = owned(traces);
        let (spec, memory, encoding, seed) = (&self.spec, self.memory, self.encoding, self.seed);
        detached(py, || spec.train(memory, encoding, seed, &traces, &label))
    }
}

/// The `strategy` label every trace carries, when they agree.
fn common_label(traces: &[PyTrace]) -> PyResult<String> {
    let mut labels = traces.iter().map(|t| t.0.meta.strategy.as_deref());
    match labels.next() {
        Some(Some(first)) if labels.all(|l| l == Some(first)) => Ok(first.to_owned()),
        _ => Err(PyValueError::new_err(
            "label: the traces carry no common strategy label; give label=\"NAME\"",
        )),
    }
}

/// A trained model of any learner: a behaviour to clone (it acts as an agent and predicts
/// actions) and, for the sequence learners, a scorer of whole traces.
#[pyclass(name = "Model", module = "lfo", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyModel(pub Arc<AnyModel>);

impl PyModel {
    /// The trace, checked to be of the model's schema.
    fn check_trace(&self, trace: &PyTrace) -> PyResult<()> {
        match self.0.schema().difference(&trace.0.schema) {
            None => Ok(()),
            Some(d) => Err(PyValueError::new_err(format!(
                "model '{}' cannot read this trace: {d}",
                self.0.label()
            ))),
        }
    }

    fn scorer(&self) -> PyResult<&dyn SequenceModel> {
        self.0.as_sequence_model().ok_or_else(|| {
            PyTypeError::new_err(format!(
                "a '{}' model gives no probability to whole traces; use one of {}",
                self.0.kind(),
                LearnerKind::sequence_learner_names()
            ))
        })
    }
}

/// Calls `f` with the distribution the agent gives each step of `trace` as it follows it (each
/// action predicted before it is seen, then observed): Equation (8)'s reading of a model.
fn follow(agent: &mut dyn Strategy, trace: &Trace, mut f: impl FnMut(&lfo::agents::ActionDist)) {
    for o in &trace.observations {
        let dist = agent.action_probs(o.perception);
        f(&dist);
        agent.observe(o.perception, o.action);
    }
}

#[pymethods]
impl PyModel {
    /// The learner that made it (`transducer`, `knn`, ...).
    #[getter]
    fn kind(&self) -> &'static str {
        self.0.kind()
    }

    #[getter]
    fn label(&self) -> String {
        self.0.label().to_owned()
    }

    #[getter]
    fn memory(&self) -> String {
        self.0.memory().to_string()
    }

    #[getter]
    fn schema(&self) -> PySchema {
        PySchema(self.0.schema())
    }

    /// Whether it scores whole traces (recognition and segmentation need it).
    #[getter]
    fn scores_traces(&self) -> bool {
        self.0.as_sequence_model().is_some()
    }

    /// Whether its agent draws actions at random.
    #[getter]
    fn is_stochastic(&self) -> bool {
        self.0.is_stochastic()
    }

    /// Whether models of its learner merge (`merge`, `Learner.partial_fit`).
    #[getter]
    fn is_mergeable(&self) -> bool {
        self.0.is_mergeable()
    }

    /// `P(y_t | what came before)` for every step and action, shape `(T, |Y|)`: the model follows
    /// the trace and predicts each action before it sees it.
    fn predict_proba<'py>(
        &self,
        py: Python<'py>,
        trace: &PyTrace,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.check_trace(trace)?;
        let ny = self.0.schema().action_count();
        let (model, t) = (&self.0, &trace.0);
        let flat = detached(py, || {
            let mut out = Vec::with_capacity(t.len() * ny);
            follow(&mut *model.agent(0), t, |d| {
                let total: f64 = d[..ny].iter().sum();
                out.extend(d[..ny].iter().map(|p| p / total));
            });
            Ok(out)
        })?;
        PyArray1::from_vec(py, flat).reshape([t.len(), ny])
    }

    /// The most probable action of every step (ties to the lowest code), as it follows the trace.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        trace: &PyTrace,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        self.check_trace(trace)?;
        let (model, t) = (&self.0, &trace.0);
        let out = detached(py, || {
            let mut out = Vec::with_capacity(t.len());
            follow(&mut *model.agent(0), t, |d| {
                out.push(i64::from(argmax(d).code()))
            });
            Ok(out)
        })?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// The action the model draws at the trace's last perception, having followed the steps before
    /// it (the last step's own action is not read).
    #[pyo3(signature = (trace, seed = 0))]
    fn sample_action(&self, trace: &PyTrace, seed: u64) -> PyResult<i64> {
        self.check_trace(trace)?;
        let Some((last, before)) = trace.0.observations.split_last() else {
            return Err(PyValueError::new_err("sample_action: the trace is empty"));
        };
        let mut agent = self.0.agent(seed);
        for o in before {
            agent.observe(o.perception, o.action);
        }
        let dist = agent.action_probs(last.perception);
        let mut rng = lfo::seed::rng(seed, &["python", "sample_action"]);
        Ok(i64::from(sample(&dist, rng.random::<f64>()).code()))
    }

    /// The natural-log likelihood of the whole trace (sequence models only).
    fn score(&self, py: Python<'_>, trace: &PyTrace) -> PyResult<f64> {
        self.check_trace(trace)?;
        let scorer = self.scorer()?;
        let t = &trace.0;
        detached(py, || Ok(scorer.score(t).log_prob))
    }

    /// `score` of many traces in one call (the GIL released once), as an array.
    fn score_many<'py>(
        &self,
        py: Python<'py>,
        traces: Vec<PyTrace>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        for t in &traces {
            self.check_trace(t)?;
        }
        let scorer = self.scorer()?;
        let out = detached(py, || {
            Ok(traces.iter().map(|t| scorer.score(&t.0).log_prob).collect())
        })?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Each observation's share of the log-likelihood, `(T,)` (sequence models only).
    fn step_log_probs<'py>(
        &self,
        py: Python<'py>,
        trace: &PyTrace,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.check_trace(trace)?;
        let scorer = self.scorer()?;
        let t = &trace.0;
        let out = detached(py, || Ok(scorer.step_log_probs(t)))?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Equation (6)'s distance `R = -(1/m) log P(trace)`: natural logs over the trace length by
    /// default; `log_base="2", divisor="transitions"` is the thesis's printed reading.
    #[pyo3(signature = (trace, log_base = "e", divisor = "observations"))]
    fn distance(&self, trace: &PyTrace, log_base: &str, divisor: &str) -> PyResult<f64> {
        self.check_trace(trace)?;
        let setting = distance_setting(log_base, divisor)?;
        Ok(lfo::eval::distance(self.scorer()?, &trace.0, setting))
    }

    /// Predictive accuracy (Equation 8) on a trace: `{"accuracy", "expected_accuracy", "n"}`,
    /// `expected_accuracy` the mean probability of the true action (`None` for a deterministic
    /// model). The same numbers as `lfo evaluate accuracy --seed SEED`.
    #[pyo3(signature = (trace, seed = 0))]
    fn accuracy<'py>(
        &self,
        py: Python<'py>,
        trace: &PyTrace,
        seed: u64,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.check_trace(trace)?;
        let (model, t) = (&self.0, &trace.0);
        let acc = detached(py, || {
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
            Ok(lfo::eval::predictive_accuracy(
                &mut *model.agent(0),
                t,
                &mut rng,
            ))
        })?;
        let doc = serde_json::to_value(acc).map_err(|e| PyValueError::new_err(e.to_string()))?;
        crate::to_py(py, &doc)
    }

    /// An agent acting as the model (`Agent.act`), for your own loop or `lfo.gym.policy`.
    #[pyo3(signature = (seed = 0))]
    fn agent(&self, seed: u64) -> PyAgent {
        let cell = ModelAgent::new(self.0.clone(), |m| lfo::learn::fast_agent(&**m, seed));
        PyAgent {
            inner: Mutex::new(AgentInner::Model(cell)),
            schema: self.0.schema(),
        }
    }

    /// Lets the model act on a map and records its trace (a cloned agent), as `lfo run` does: the
    /// model must be of a built-in sensor's schema.
    #[pyo3(signature = (map = "empty", steps = 1500, seed = 0, start = None))]
    fn run(
        &self,
        py: Python<'_>,
        map: &str,
        steps: usize,
        seed: u64,
        start: Option<(u32, u32)>,
    ) -> PyResult<PyTrace> {
        if steps == 0 {
            return Err(PyValueError::new_err("steps must be at least 1"));
        }
        let schema = self.0.schema();
        let Some(sensor) = Sensor::of_schema(&schema) else {
            return Err(PyValueError::new_err(format!(
                "run needs a built-in sensor (bits4, ring8, range3): model '{}' was trained on \
                 schema '{}'",
                self.0.label(),
                schema.name()
            )));
        };
        let map = load_map(map).map_err(py_err)?;
        let model = &self.0;
        let start = start.map(|(r, c)| Pos::new(r, c));
        let trace = detached(py, || {
            let mut agent = lfo::learn::fast_agent(&**model, seed);
            lfo::trace::record_sensing(&map, &mut agent, Sensing::same(sensor), start, steps, seed)
        })?;
        Ok(PyTrace(Arc::new(trace)))
    }

    /// The model trained on the traces of both (pfa and transducer models: sums of counts), equal
    /// to the byte to one model trained on all the traces.
    fn merge(&self, py: Python<'_>, other: &PyModel) -> PyResult<PyModel> {
        let (a, b) = (&self.0, &other.0);
        detached(py, || a.merge(b)).map(|m| PyModel(Arc::new(m)))
    }

    /// Writes the model file (JSON, as `lfo train` writes it), atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let m = &self.0;
        detached(py, || m.save(&path))
    }

    /// Reads a model file (of the CLI or of `save`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyModel> {
        detached(py, || AnyModel::load(&path)).map(|m| PyModel(Arc::new(m)))
    }

    /// The model file's bytes.
    fn to_json<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = self.0.to_json().map_err(py_err)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A model from a model file's bytes (or text).
    #[staticmethod]
    fn from_json(data: &Bound<'_, PyAny>) -> PyResult<PyModel> {
        let text = if let Ok(b) = data.cast::<PyBytes>() {
            String::from_utf8(b.as_bytes().to_vec())
                .map_err(|_| PyValueError::new_err("<model>: not UTF-8"))?
        } else {
            data.extract::<String>()?
        };
        AnyModel::from_json(&text, "<model>")
            .map(|m| PyModel(Arc::new(m)))
            .map_err(py_err)
    }

    /// Pickling (multiprocessing, Dask) goes through the model file.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let from_json = py.get_type::<PyModel>().getattr("from_json")?;
        let args = PyTuple::new(py, [self.to_json(py)?])?;
        PyTuple::new(py, [from_json, args.into_any()])
    }

    fn __eq__(&self, other: &PyModel) -> PyResult<bool> {
        Ok(self.0.to_json().map_err(py_err)? == other.0.to_json().map_err(py_err)?)
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(kind='{}', label='{}', memory={}, schema='{}')",
            self.0.kind(),
            self.0.label(),
            self.0.memory(),
            self.0.schema().name()
        )
    }
}

type BoxedStrategy<'a> = Box<dyn Strategy + 'a>;

self_cell::self_cell!(
    /// A model and the agent that borrows it.
    struct ModelAgent {
        owner: Arc<AnyModel>,
        #[covariant]
        dependent: BoxedStrategy,
    }
);

enum AgentInner {
    Strategy(Box<dyn Strategy>),
    Model(ModelAgent),
}

impl AgentInner {
    fn with<T>(&mut self, f: impl FnOnce(&mut dyn Strategy) -> T) -> T {
        match self {
            AgentInner::Strategy(s) => f(&mut **s),
            AgentInner::Model(cell) => cell.with_dependent_mut(|_, agent| f(&mut **agent)),
        }
    }
}

/// An agent that acts step by step: a built-in strategy (`Agent.strategy("zigzag")`) or a model's
/// clone (`Model.agent()`). Perceptions and actions are codes of its schema.
#[pyclass(name = "Agent", module = "lfo")]
pub struct PyAgent {
    inner: Mutex<AgentInner>,
    schema: Arc<Schema>,
}

impl PyAgent {
    fn perception(&self, code: u32) -> PyResult<Perception> {
        // The unknown perception (`perception_count + 1`) is allowed: a clone meets values its
        // training never showed.
        if code == self.schema.perception_count() || code > self.schema.perception_count() + 1 {
            return Err(PyValueError::new_err(format!(
                "perception code {code}: expected 0..{} of schema '{}' (or {} for unknown)",
                self.schema.perception_count() - 1,
                self.schema.name(),
                self.schema.perception_count() + 1
            )));
        }
        Ok(Perception::new(code))
    }

    fn run<T>(&self, f: impl FnOnce(&mut dyn Strategy) -> T) -> T {
        self.inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .with(f)
    }
}

#[pymethods]
impl PyAgent {
    /// A built-in strategy (`lfo.names("strategies")`) as an agent; it acts on the thesis's
    /// four obstacle bits.
    #[staticmethod]
    #[pyo3(signature = (name, seed = 0))]
    fn strategy(name: &str, seed: u64) -> PyResult<PyAgent> {
        let kind: StrategyKind = name.parse().map_err(py_err)?;
        Ok(PyAgent {
            inner: Mutex::new(AgentInner::Strategy(kind.build(seed))),
            schema: Schema::shared_bits4(),
        })
    }

    #[getter]
    fn name(&self) -> String {
        self.run(|a| a.name().to_owned())
    }

    #[getter]
    fn schema(&self) -> PySchema {
        PySchema(self.schema.clone())
    }

    #[getter]
    fn is_stochastic(&self) -> bool {
        self.run(|a| a.is_stochastic())
    }

    /// Starts afresh with a seed (a new episode).
    fn reset(&self, seed: u64) {
        self.run(|a| a.reset(seed));
    }

    /// Chooses the action for a perception code and takes it (its state moves on).
    fn act(&self, perception: u32) -> PyResult<i64> {
        let x = self.perception(perception)?;
        Ok(i64::from(self.run(|a| a.step(x)).code()))
    }

    /// The probability of each action for a perception code in the current state, `(|Y|,)`.
    fn action_probs<'py>(
        &self,
        py: Python<'py>,
        perception: u32,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.perception(perception)?;
        let ny = self.schema.action_count();
        let dist = self.run(|a| a.action_probs(x));
        let total: f64 = dist[..ny].iter().sum();
        Ok(PyArray1::from_vec(
            py,
            dist[..ny].iter().map(|p| p / total).collect(),
        ))
    }

    /// Moves the state on by a step someone else took (following a trace).
    fn observe(&self, perception: u32, action: u8) -> PyResult<()> {
        let x = self.perception(perception)?;
        if usize::from(action) >= self.schema.action_count() {
            return Err(PyValueError::new_err(format!(
                "action code {action}: expected 0..{}",
                self.schema.action_count() - 1
            )));
        }
        self.run(|a| a.observe(x, lfo::world::Action::new(action)));
        Ok(())
    }
}

fn distance_setting(log_base: &str, divisor: &str) -> PyResult<DistanceSetting> {
    let log_base = match log_base {
        "e" => LogBase::E,
        "2" => LogBase::Two,
        _ => {
            return Err(PyValueError::new_err(format!(
                "log_base '{log_base}': expected \"e\" or \"2\""
            )));
        }
    };
    let divisor = match divisor {
        "observations" => Divisor::Observations,
        "transitions" => Divisor::Transitions,
        _ => {
            return Err(PyValueError::new_err(format!(
                "divisor '{divisor}': expected \"observations\" or \"transitions\""
            )));
        }
    };
    Ok(DistanceSetting { log_base, divisor })
}

/// The candidates, checked as the CLI checks them (one per label, sequence models, one schema),
/// and the trace against their schema.
fn candidates<'m>(models: &'m [PyModel], trace: &PyTrace) -> PyResult<Vec<&'m dyn SequenceModel>> {
    let names: Vec<String> = (0..models.len()).map(|i| format!("models[{i}]")).collect();
    let models: Vec<&AnyModel> = models.iter().map(|m| &*m.0).collect();
    let scorers = lfo::learn::sequence_candidates(&models, &names).map_err(py_err)?;
    if let Some(d) = models[0].schema().difference(&trace.0.schema) {
        return Err(PyValueError::new_err(format!(
            "the models cannot read this trace: {d}"
        )));
    }
    Ok(scorers)
}

/// Which of the models a trace is closest to: the object `lfo recognize --json` prints for it,
/// as a dict (`answer`, `distances`, `tied`, ..., and with `online` the posteriors after each step).
#[pyfunction]
#[pyo3(signature = (models, trace, online = false, threshold = 0.95, log_base = "e", divisor = "observations"))]
fn recognize<'py>(
    py: Python<'py>,
    models: Vec<PyModel>,
    trace: PyTrace,
    online: bool,
    threshold: f64,
    log_base: &str,
    divisor: &str,
) -> PyResult<Bound<'py, PyAny>> {
    if !(threshold > 0.0 && threshold <= 1.0) {
        return Err(PyValueError::new_err(format!(
            "threshold {threshold}: expected a probability in (0, 1]"
        )));
    }
    let setting = distance_setting(log_base, divisor)?;
    let scorers = candidates(&models, &trace)?;
    let t = &trace.0;
    let doc = detached(py, || {
        let r = lfo::eval::recognize(&scorers, t, setting);
        let o = online.then(|| lfo::eval::online_recognition(&scorers, t));
        Ok(r.to_json(
            o.as_ref().map(|o| (o, threshold)),
            t.meta.episode.as_deref(),
            0,
        ))
    })?;
    crate::to_py(py, &doc)
}

/// Which behaviour was active when: the object `lfo segment --json` prints for the trace, as a
/// dict.
/// `switch` is a probability in (0, 1) or `"learn"`; `rounds` the most passes in which a model
/// that adapts to the trace (`ctx`) adapts only to the steps the last posterior gives it, and
/// then of relabelling whole segments where that raises the labelling's likelihood (default 10;
/// 0 for one pass); `min_length` the fewest steps a segment lasts (1: no minimum; the last may
/// be cut short by the trace's end).
#[pyfunction]
#[pyo3(signature = (models, trace, switch = None, floor = 0.01, rounds = None, min_length = 1))]
fn segment<'py>(
    py: Python<'py>,
    models: Vec<PyModel>,
    trace: PyTrace,
    switch: Option<&Bound<'_, PyAny>>,
    floor: f64,
    rounds: Option<usize>,
    min_length: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let switch = match switch {
        None => SegmentSettings::default().switch,
        Some(s) if s.extract::<String>().is_ok_and(|s| s == "learn") => Switch::Learned,
        Some(s) => Switch::Fixed(s.extract::<f64>().map_err(|_| {
            PyTypeError::new_err("switch: expected a probability in (0, 1) or \"learn\"")
        })?),
    };
    let settings = SegmentSettings {
        switch,
        floor,
        rounds: rounds.unwrap_or(lfo::eval::ADAPT_ROUNDS),
        min_length,
    };
    settings.validate().map_err(py_err)?;
    let scorers = candidates(&models, &trace)?;
    let t = &trace.0;
    let doc = detached(py, || {
        Ok(lfo::eval::segment(&scorers, t, &settings)?.to_json(t))
    })?;
    crate::to_py(py, &doc)
}

/// Runs the whole reproduction as `lfo reproduce` does and writes its report into `out`; returns
/// `results.json` as a dict. `config` is a config file (TOML, `lfo reproduce --print-config`).
#[pyfunction]
#[pyo3(signature = (config = None, out = PathBuf::from("out"), quick = false, seed = None, strategies = None, continuous = false))]
fn reproduce<'py>(
    py: Python<'py>,
    config: Option<PathBuf>,
    out: PathBuf,
    quick: bool,
    seed: Option<u64>,
    strategies: Option<&str>,
    continuous: bool,
) -> PyResult<Bound<'py, PyAny>> {
    use lfo::experiment::{ReproduceConfig, Silent};
    let mut c = match &config {
        Some(path) => {
            let text = lfo::fsio::read_to_string(path).map_err(py_err)?;
            ReproduceConfig::from_toml(&text, &path.display().to_string()).map_err(py_err)?
        }
        None => ReproduceConfig::default(),
    };
    if let Some(list) = strategies {
        c.protocol.strategies = StrategyKind::parse_list(list).map_err(py_err)?;
    }
    if quick {
        c = c.quick();
    }
    if let Some(seed) = seed {
        c.protocol.seed = seed;
    }
    if continuous {
        c = c.every_continuous_learner();
    }
    lfo::fsio::check_output_dir(&out).map_err(py_err)?;
    let doc = detached(py, || {
        let (results, mut timings) = lfo::experiment::reproduce(&c, &Silent)?;
        lfo::report::write_reproduction(&out, &results, &mut timings)?;
        serde_json::to_value(&results).map_err(|e| lfo::Error::Invalid(e.to_string()))
    })?;
    crate::to_py(py, &doc)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLearner>()?;
    m.add_class::<PyModel>()?;
    m.add_class::<PyAgent>()?;
    m.add_function(wrap_pyfunction!(recognize, m)?)?;
    m.add_function(wrap_pyfunction!(segment, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    Ok(())
}
