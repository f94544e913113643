//! `lfo._native`: the Python bindings of the `lfo` library (docs/python.md).
//!
//! Thin by design, as the CLI is: every class wraps a library type, every function calls the
//! library, and nothing here decides what the library does not. Learners are reached by their
//! registry name and settings (the registry's serde form), so a learner added to the registry is
//! in Python without a line here. The pure-Python part of the package (`lfo/`) adds the
//! scikit-learn-style classes, the Gymnasium environment and the Dask helpers on top.
//!
//! Long calls (training, scoring, recognition, segmentation, simulation, reproduce) release the
//! GIL, and a panic in them becomes a `RuntimeError`, never an abort ([`detached`]).

mod model;
mod trace;
mod world;

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// A library error as a Python exception with the CLI's message (file, line, what was expected):
/// a file that cannot be read or written is an `OSError`, everything else a `ValueError`.
pub(crate) fn py_err(e: lfo::Error) -> PyErr {
    match e {
        lfo::Error::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Runs `f` with the GIL released, so that other Python threads go on meanwhile; a panic inside
/// becomes a `RuntimeError` (pyo3 would raise its `PanicException`, which `except Exception` does
/// not catch).
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> lfo::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)))
        .map_err(|panic| {
            let what = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("a panic");
            PyRuntimeError::new_err(format!("internal error in lfo (please report it): {what}"))
        })?
        .map_err(py_err)
}

/// A JSON value of the library's (the CLI's `--json` objects, `results.json`) as Python objects:
/// what `json.loads` of its text gives, without the text (numbers keep their exact value, integers
/// stay `int`, floating-point numbers `float`).
pub(crate) fn to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::types::{PyDict, PyList};
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            (None, None) => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => pyo3::types::PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for x in items {
                list.append(to_py(py, x)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, x) in map {
                dict.set_item(k, to_py(py, x)?)?;
            }
            dict.into_any()
        }
    })
}

/// The names the registries know, for help messages and the generated learner classes.
#[pyfunction]
fn names(what: &str) -> PyResult<Vec<String>> {
    use lfo::learn::LearnerKind;
    let list: Vec<String> = match what {
        "learners" => LearnerKind::names().map(str::to_owned).collect(),
        "sequence_learners" => LearnerKind::sequence_learners()
            .map(|k| k.name().to_owned())
            .collect(),
        "strategies" => lfo::agents::StrategyKind::names()
            .map(str::to_owned)
            .collect(),
        "maps" => lfo::world::TRAINING_MAPS
            .iter()
            .map(|(n, _)| (*n).to_owned())
            .collect(),
        "sensors" => lfo::world::Sensor::ALL
            .iter()
            .map(|s| s.name().to_owned())
            .collect(),
        _ => {
            return Err(PyValueError::new_err(format!(
                "names('{what}'): expected one of learners, sequence_learners, strategies, maps, \
                 sensors"
            )));
        }
    };
    Ok(list)
}

/// The version of the library inside.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// For the test suite: a panic inside a library call, which must reach Python as a
/// `RuntimeError` ([`detached`]).
#[pyfunction]
fn _panic_for_tests(py: Python<'_>) -> PyResult<()> {
    detached(py, || -> lfo::Result<()> {
        panic!("a test of the panic guard")
    })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(names, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    trace::register(m)?;
    model::register(m)?;
    world::register(m)?;
    Ok(())
}
