//! Schemas and traces: `lfo.Schema`, `lfo.Trace`, simulation and trace files.

use crate::{detached, py_err};
use lfo::agents::{Schedule, StrategyKind};
use lfo::trace::{Observation, Sensing, Span, Trace, TraceMeta, TraceOptions, record_sensing};
use lfo::world::{Action, Feature, Perception, Pos, Schema, Sensor, load_map};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

/// What the perceptions and actions of traces are: named categorical features (each with its
/// values, in code order) and named actions (docs/formats.md, "Observation schema").
#[pyclass(name = "Schema", module = "lfo", frozen, from_py_object)]
#[derive(Clone)]
pub struct PySchema(pub Arc<Schema>);

#[pymethods]
impl PySchema {
    /// `Schema(name, features, actions)`: `features` a list of `(name, [values])` in order.
    #[new]
    fn new(
        name: String,
        features: Vec<(String, Vec<String>)>,
        actions: Vec<String>,
    ) -> PyResult<Self> {
        let features = features
            .into_iter()
            .map(|(n, values)| Feature { name: n, values })
            .collect();
        Schema::new(name, features, actions)
            .map(|s| PySchema(Arc::new(s)))
            .map_err(py_err)
    }

    /// The schema of a built-in sensor: `bits4` (the thesis's), `ring8` or `range3`.
    #[staticmethod]
    fn sensor(name: &str) -> PyResult<Self> {
        let sensor: Sensor = name.parse().map_err(py_err)?;
        Ok(PySchema(match sensor {
            Sensor::Bits4 => Schema::shared_bits4(),
            s => Arc::new(s.schema()),
        }))
    }

    /// A schema from the TOML of a schema file (`name`, `actions`, `[[features]]`).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Schema::from_toml(text, "<schema>")
            .map(|s| PySchema(Arc::new(s)))
            .map_err(py_err)
    }

    fn to_toml(&self) -> String {
        self.0.to_toml()
    }

    #[getter]
    fn name(&self) -> &str {
        self.0.name()
    }

    /// `[(name, [values]), ...]`, in order.
    #[getter]
    fn features(&self) -> Vec<(String, Vec<String>)> {
        self.0
            .features()
            .iter()
            .map(|f| (f.name.clone(), f.values.clone()))
            .collect()
    }

    #[getter]
    fn actions(&self) -> Vec<String> {
        self.0.action_names().to_vec()
    }

    /// `|X|`, the number of perception codes.
    #[getter]
    fn perception_count(&self) -> u32 {
        self.0.perception_count()
    }

    /// The perception code of one value code per feature (mixed radix, the first feature most
    /// significant, as trace files and models number perceptions).
    fn encode(&self, values: Vec<u32>) -> PyResult<u32> {
        check_values(&self.0, &values, "values")?;
        Ok(self.0.encode(&values).code())
    }

    /// The value code of each feature of a perception code.
    fn decode(&self, code: u32) -> PyResult<Vec<u32>> {
        self.0.decode(Perception::new(code)).ok_or_else(|| {
            PyValueError::new_err(format!(
                "perception code {code}: expected 0..{} of schema '{}'",
                self.0.perception_count(),
                self.0.name()
            ))
        })
    }

    /// What differs between two schemas, in words (`None` when a model of one reads traces of the
    /// other).
    fn difference(&self, other: &PySchema) -> Option<String> {
        self.0.difference(&other.0)
    }

    fn __eq__(&self, other: &PySchema) -> bool {
        *self.0 == *other.0
    }

    fn __repr__(&self) -> String {
        let features: Vec<String> = self
            .0
            .features()
            .iter()
            .map(|f| format!("{}({})", f.name, f.values.len()))
            .collect();
        format!(
            "Schema('{}', features=[{}], actions={:?})",
            self.0.name(),
            features.join(", "),
            self.0.action_names()
        )
    }
}

/// `values` has one valid value code per feature of `schema`.
fn check_values(schema: &Schema, values: &[u32], what: &str) -> PyResult<()> {
    let features = schema.features();
    if values.len() != features.len() {
        return Err(PyValueError::new_err(format!(
            "{what}: {} values, schema '{}' has {} features ({})",
            values.len(),
            schema.name(),
            features.len(),
            features
                .iter()
                .map(|f| f.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    for (v, f) in values.iter().zip(features) {
        if *v as usize >= f.values.len() {
            return Err(PyValueError::new_err(format!(
                "{what}: value code {v} of feature '{}': expected 0..{}",
                f.name,
                f.values.len() - 1
            )));
        }
    }
    Ok(())
}

/// One run of an agent: the observations `(x_t, y_t)` of one schema, with the positions (grid
/// cells) or poses when known, and the labels of its file (`strategy`, `map`, `episode`,
/// per-step `behaviour`). Immutable; the arrays are fresh numpy arrays (the library keeps each
/// observation as one 8-byte pair, so the columns are gathered, once per call).
#[pyclass(name = "Trace", module = "lfo", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyTrace(pub Arc<Trace>);

#[pymethods]
impl PyTrace {
    fn __len__(&self) -> usize {
        self.0.len()
    }

    /// The value code of each feature at each step, shape `(T, features)`, `int64`; an unknown
    /// perception (a value the schema does not list) is `-1` in every column.
    #[getter]
    fn perceptions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let schema = &self.0.schema;
        let f = schema.features().len();
        let mut out = Vec::with_capacity(self.0.len() * f);
        for o in &self.0.observations {
            match schema.decode(o.perception) {
                Some(values) => out.extend(values.into_iter().map(i64::from)),
                None => out.extend(std::iter::repeat_n(-1, f)),
            }
        }
        PyArray1::from_vec(py, out).reshape([self.0.len(), f])
    }

    /// The perception code of each step (`Schema.encode` of its values; `perception_count + 1`
    /// for an unknown perception), `int64`.
    #[getter]
    fn perception_codes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let codes = self
            .0
            .observations
            .iter()
            .map(|o| i64::from(o.perception.code()));
        PyArray1::from_vec(py, codes.collect())
    }

    /// The action code of each step (an index into `schema.actions`), `int64`.
    #[getter]
    fn actions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let codes = self
            .0
            .observations
            .iter()
            .map(|o| i64::from(o.action.code()));
        PyArray1::from_vec(py, codes.collect())
    }

    /// `(row, col)` of each step, shape `(T, 2)`, or `None` when the trace has no positions.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<i64>>>> {
        let Some(ps) = &self.0.positions else {
            return Ok(None);
        };
        let flat: Vec<i64> = ps
            .iter()
            .flat_map(|p| [i64::from(p.row), i64::from(p.col)])
            .collect();
        PyArray1::from_vec(py, flat)
            .reshape([ps.len(), 2])
            .map(Some)
    }

    /// `(x, y, heading in degrees)` of each step in the continuous world, shape `(T, 3)`, or
    /// `None`.
    #[getter]
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(ps) = &self.0.poses else {
            return Ok(None);
        };
        let flat: Vec<f64> = ps
            .iter()
            .flat_map(|p| [p.x, p.y, f64::from(p.heading.degrees())])
            .collect();
        PyArray1::from_vec(py, flat)
            .reshape([ps.len(), 3])
            .map(Some)
    }

    #[getter]
    fn schema(&self) -> PySchema {
        PySchema(self.0.schema.clone())
    }

    /// The behaviour's label (the file's `strategy` column, or the simulated strategy).
    #[getter]
    fn strategy(&self) -> Option<String> {
        self.0.meta.strategy.clone()
    }

    #[getter]
    fn map(&self) -> Option<String> {
        self.0.meta.map.clone()
    }

    #[getter]
    fn episode(&self) -> Option<String> {
        self.0.meta.episode.clone()
    }

    /// The `behaviour` label of every step (a switching agent's true segments), or `None`.
    #[getter]
    fn behaviour(&self) -> Option<Vec<String>> {
        if self.0.meta.behaviour.is_empty() {
            return None;
        }
        Some(
            (0..self.0.len())
                .map(|t| self.0.meta.behaviour_at(t).unwrap_or_default().to_owned())
                .collect(),
        )
    }

    /// A trace of your own data. `perceptions`: one value code per feature per step, shape
    /// `(T, features)` (or the perception codes, shape `(T,)`); `actions`: action codes, `(T,)`;
    /// `positions`: `(T, 2)` rows and columns, optional. Codes outside the schema are errors that
    /// name the step.
    #[staticmethod]
    #[pyo3(signature = (perceptions, actions, schema, positions = None, strategy = None, map = None, episode = None, behaviour = None))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays<'py>(
        py: Python<'py>,
        perceptions: &Bound<'py, PyAny>,
        actions: &Bound<'py, PyAny>,
        schema: &PySchema,
        positions: Option<&Bound<'py, PyAny>>,
        strategy: Option<String>,
        map: Option<String>,
        episode: Option<String>,
        behaviour: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let schema = schema.0.clone();
        let np = py.import("numpy")?;
        let as_int = |a: &Bound<'py, PyAny>| -> PyResult<Bound<'py, PyAny>> {
            np.call_method1("asarray", (a, "int64"))
        };
        let actions = as_int(actions)?;
        let actions: PyReadonlyArray1<i64> = actions.extract().map_err(|_| {
            PyValueError::new_err("actions: expected a one-dimensional array of action codes")
        })?;
        let actions = actions.as_slice()?;
        let perceptions = as_int(perceptions)?;
        let codes: Vec<Perception> = if let Ok(p) = perceptions.extract::<PyReadonlyArray2<i64>>() {
            let view = p.as_array();
            let f = schema.features().len();
            if view.ncols() != f {
                return Err(PyValueError::new_err(format!(
                    "perceptions: {} columns, schema '{}' has {f} features",
                    view.ncols(),
                    schema.name()
                )));
            }
            let mut out = Vec::with_capacity(view.nrows());
            let mut values = vec![0u32; f];
            for (t, row) in view.rows().into_iter().enumerate() {
                for (v, &x) in values.iter_mut().zip(row.iter()) {
                    *v = u32::try_from(x).unwrap_or(u32::MAX);
                }
                check_values(&schema, &values, &format!("perceptions[{t}]"))?;
                out.push(schema.encode(&values));
            }
            out
        } else if let Ok(p) = perceptions.extract::<PyReadonlyArray1<i64>>() {
            let n = i64::from(schema.perception_count());
            p.as_slice()?
                .iter()
                .enumerate()
                .map(|(t, &x)| {
                    if (0..n).contains(&x) {
                        Ok(Perception::new(x as u32))
                    } else {
                        Err(PyValueError::new_err(format!(
                            "perceptions[{t}] = {x}: expected a perception code 0..{} of schema '{}'",
                            n - 1,
                            schema.name()
                        )))
                    }
                })
                .collect::<PyResult<_>>()?
        } else {
            return Err(PyValueError::new_err(
                "perceptions: expected an array of shape (T, features) or (T,)",
            ));
        };
        if codes.len() != actions.len() {
            return Err(PyValueError::new_err(format!(
                "{} perceptions and {} actions: expected one action per perception",
                codes.len(),
                actions.len()
            )));
        }
        let ny = schema.action_count() as i64;
        let observations = codes
            .into_iter()
            .zip(actions)
            .enumerate()
            .map(|(t, (x, &y))| {
                if (0..ny).contains(&y) {
                    Ok(Observation::new(x, Action::new(y as u8)))
                } else {
                    Err(PyValueError::new_err(format!(
                        "actions[{t}] = {y}: expected an action code 0..{} of schema '{}' ({})",
                        ny - 1,
                        schema.name(),
                        schema.action_names().join(", ")
                    )))
                }
            })
            .collect::<PyResult<Vec<_>>>()?;
        let positions = match positions {
            None => None,
            Some(p) => {
                let p = as_int(p)?;
                let p: PyReadonlyArray2<i64> = p.extract().map_err(|_| {
                    PyValueError::new_err("positions: expected an array of shape (T, 2)")
                })?;
                let view = p.as_array();
                if view.ncols() != 2 || view.nrows() != observations.len() {
                    return Err(PyValueError::new_err(format!(
                        "positions: shape ({}, {}), expected ({}, 2)",
                        view.nrows(),
                        view.ncols(),
                        observations.len()
                    )));
                }
                let cell = |t: usize, v: i64| {
                    u32::try_from(v).map_err(|_| {
                        PyValueError::new_err(format!(
                            "positions[{t}]: {v} is not a row or column (a whole number >= 0)"
                        ))
                    })
                };
                Some(
                    view.rows()
                        .into_iter()
                        .enumerate()
                        .map(|(t, r)| Ok(Pos::new(cell(t, r[0])?, cell(t, r[1])?)))
                        .collect::<PyResult<Vec<_>>>()?,
                )
            }
        };
        let behaviour = match behaviour {
            None => Vec::new(),
            Some(labels) if labels.len() == observations.len() => {
                let mut spans: Vec<Span> = Vec::new();
                for (t, label) in labels.into_iter().enumerate() {
                    if spans.last().is_none_or(|s| s.label != label) {
                        spans.push(Span { start: t, label });
                    }
                }
                spans
            }
            Some(labels) => {
                return Err(PyValueError::new_err(format!(
                    "behaviour: {} labels for {} steps",
                    labels.len(),
                    observations.len()
                )));
            }
        };
        Ok(PyTrace(Arc::new(Trace {
            observations,
            positions,
            poses: None,
            meta: TraceMeta {
                episode,
                strategy,
                map,
                behaviour,
            },
            schema,
        })))
    }

    /// Writes the trace to a file: CSV or Parquet by the extension (`.csv`, `.parquet`), atomically.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        write_traces(py, path, vec![self.clone()])
    }

    fn __repr__(&self) -> String {
        format!(
            "Trace({} observations, schema '{}'{}{})",
            self.0.len(),
            self.0.schema.name(),
            self.0
                .meta
                .strategy
                .as_ref()
                .map(|s| format!(", strategy '{s}'"))
                .unwrap_or_default(),
            self.0
                .meta
                .map
                .as_ref()
                .map(|s| format!(", map '{s}'"))
                .unwrap_or_default()
        )
    }
}

/// The traces as the library's slices (a copy of the observations: `Learner::fit` takes traces
/// by value).
pub fn owned(traces: &[PyTrace]) -> Vec<Trace> {
    traces.iter().map(|t| (*t.0).clone()).collect()
}

/// Writes traces (episodes of one schema) to one file, CSV or Parquet by its extension.
#[pyfunction]
pub fn write_traces(py: Python<'_>, path: PathBuf, traces: Vec<PyTrace>) -> PyResult<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let parquet = match ext.as_deref() {
        Some("csv") => false,
        Some("parquet") => true,
        _ => {
            return Err(PyValueError::new_err(format!(
                "{}: cannot tell the format from the extension: expected .csv or .parquet",
                path.display()
            )));
        }
    };
    let traces = owned(&traces);
    detached(py, || {
        if parquet {
            lfo::trace::parquet::write_traces(&path, &traces)
        } else {
            lfo::trace::write_traces(&path, &traces)
        }
    })
}

/// Every trace (episode) of a CSV or Parquet trace file. `schema` fixes the features, values and
/// actions (a value it does not list reads as unknown); `features` names the feature columns.
#[pyfunction]
#[pyo3(signature = (path, schema = None, features = None))]
fn read_traces(
    py: Python<'_>,
    path: PathBuf,
    schema: Option<PySchema>,
    features: Option<Vec<String>>,
) -> PyResult<Vec<PyTrace>> {
    let options = TraceOptions::default()
        .with_schema(schema.map(|s| s.0))
        .with_features(features);
    let report = detached(py, || lfo::trace::read_traces_with(&path, &options))?;
    Ok(report
        .traces
        .into_iter()
        .map(|t| PyTrace(Arc::new(t)))
        .collect())
}

/// Runs a built-in strategy (or a `schedule` of them, `"spiral:300,rnd_crash:500"`) on a map and
/// records its trace, as `lfo simulate` does: the same seed gives the same trace as the CLI.
/// `world="continuous"` runs the continuous world's strategy of that name (docs/continuous.md;
/// sensor default `bump,rays`, the trace with `poses`), with the default robot.
#[pyfunction]
#[pyo3(signature = (map = "empty", strategy = "rnd_walk", steps = 1500, seed = 0, sensor = None, start = None, schedule = None, world = "grid"))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    map: &str,
    strategy: &str,
    steps: usize,
    seed: u64,
    sensor: Option<&str>,
    start: Option<(u32, u32)>,
    schedule: Option<&str>,
    world: &str,
) -> PyResult<PyTrace> {
    if steps == 0 && schedule.is_none() {
        return Err(PyValueError::new_err("steps must be at least 1"));
    }
    let map = load_map(map).map_err(py_err)?;
    match world {
        "grid" => {}
        "continuous" => {
            if schedule.is_some() {
                return Err(PyValueError::new_err(
                    "schedule is the grid world's; world=\"continuous\" runs one strategy",
                ));
            }
            return simulate_plane(py, &map, strategy, steps, seed, sensor, start);
        }
        _ => {
            return Err(PyValueError::new_err(format!(
                "world '{world}': expected \"grid\" or \"continuous\""
            )));
        }
    }
    let sensing = Sensing {
        acts_on: Sensor::Bits4,
        records: sensor.unwrap_or("bits4").parse().map_err(py_err)?,
    };
    let start = start.map(|(r, c)| Pos::new(r, c));
    let trace = match schedule {
        Some(text) => {
            let schedule = Schedule::parse(text).map_err(py_err)?;
            detached(py, || {
                let mut agent = schedule.agent(seed);
                Ok(
                    record_sensing(&map, &mut agent, sensing, start, schedule.steps(), seed)?
                        .scheduled(&schedule),
                )
            })?
        }
        None => {
            let kind: StrategyKind = strategy.parse().map_err(py_err)?;
            detached(py, || {
                record_sensing(&map, &mut kind.build(seed), sensing, start, steps, seed)
            })?
        }
    };
    Ok(PyTrace(Arc::new(trace)))
}

/// `simulate(world="continuous")`, as `lfo simulate --world continuous` runs it.
fn simulate_plane(
    py: Python<'_>,
    map: &lfo::world::Map,
    strategy: &str,
    steps: usize,
    seed: u64,
    sensor: Option<&str>,
    start: Option<(u32, u32)>,
) -> PyResult<PyTrace> {
    use lfo::agents::plane::PlaneStrategyKind;
    use lfo::trace::{PlaneSensing, record_plane};
    use lfo::world::plane::{Heading, Plane, PlaneSensor, PlaneSettings, Pose};
    let plane = Plane::new(map, PlaneSettings::default()).map_err(py_err)?;
    let sensing = PlaneSensing {
        acts_on: PlaneSensor::default(),
        records: sensor.unwrap_or("bump,rays").parse().map_err(py_err)?,
    };
    let kind = PlaneStrategyKind::by_name(strategy).map_err(py_err)?;
    let schema = sensing.acts_on.schema(plane.actions()).map_err(py_err)?;
    let mut agent = kind.build_for(&schema, seed).map_err(py_err)?;
    let start = start.map(|(r, c)| Pose::at_cell(Pos::new(r, c), Heading::RIGHT));
    let trace = detached(py, || {
        record_plane(&plane, &mut agent, &sensing, start, steps, seed)
    })?;
    Ok(PyTrace(Arc::new(trace)))
}

/// The Monte Carlo distance (Equation 10) of a clone's trace from the agent's: lower is closer.
#[pyfunction]
fn mc_distance(clone: &PyTrace, agent: &PyTrace) -> PyResult<f64> {
    if let Some(d) = agent.0.schema.difference(&clone.0.schema) {
        return Err(PyValueError::new_err(format!(
            "the traces cannot be compared: {d}"
        )));
    }
    Ok(lfo::eval::mc_distance(&clone.0, &agent.0))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySchema>()?;
    m.add_class::<PyTrace>()?;
    m.add_function(wrap_pyfunction!(write_traces, m)?)?;
    m.add_function(wrap_pyfunction!(read_traces, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(mc_distance, m)?)?;
    Ok(())
}
