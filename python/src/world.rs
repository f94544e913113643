//! The grid world for environments of Python's (`lfo.GridWorld`, under `lfo.gym.RoombaEnv`), and
//! pictures of traces.

use crate::trace::{PySchema, PyTrace};
use crate::{detached, py_err};
use lfo::world::{Action, Map, Pos, Schema, Sensor, load_map};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::sync::Arc;

/// A map with the move rule and a sensor: what an environment steps through. The rules are the
/// library's (docs/formats.md, "World"): a blocked move leaves the agent in place, and the
/// perception is the sensor's reading of the cell.
#[pyclass(name = "GridWorld", module = "lfo", frozen)]
pub struct PyGridWorld {
    map: Arc<Map>,
    sensor: Sensor,
    schema: Arc<Schema>,
}

impl PyGridWorld {
    fn free_cell(&self, row: u32, col: u32) -> PyResult<Pos> {
        let p = Pos::new(row, col);
        if !self.map.contains(p) || self.map.is_obstacle(p) {
            return Err(PyValueError::new_err(format!(
                "({row}, {col}) is not a free cell of map '{}' ({} x {})",
                self.map.name(),
                self.map.rows(),
                self.map.cols()
            )));
        }
        Ok(p)
    }
}

#[pymethods]
impl PyGridWorld {
    /// `GridWorld(map="empty", sensor="bits4")`: a built-in map name or a map file, and the
    /// sensor the perceptions come from.
    #[new]
    #[pyo3(signature = (map = "empty", sensor = "bits4"))]
    fn new(map: &str, sensor: &str) -> PyResult<Self> {
        let map = load_map(map).map_err(py_err)?;
        let sensor: Sensor = sensor.parse().map_err(py_err)?;
        let schema = match sensor {
            Sensor::Bits4 => Schema::shared_bits4(),
            s => Arc::new(s.schema()),
        };
        Ok(PyGridWorld {
            map: Arc::new(map),
            sensor,
            schema,
        })
    }

    #[getter]
    fn name(&self) -> &str {
        self.map.name()
    }

    #[getter]
    fn rows(&self) -> usize {
        self.map.rows()
    }

    #[getter]
    fn cols(&self) -> usize {
        self.map.cols()
    }

    #[getter]
    fn sensor(&self) -> &'static str {
        self.sensor.name()
    }

    #[getter]
    fn schema(&self) -> PySchema {
        PySchema(self.schema.clone())
    }

    /// The cell an agent starts on: the map's start, else its first free interior cell.
    #[getter]
    fn start(&self) -> PyResult<(u32, u32)> {
        let p = self.map.start().map_err(py_err)?;
        Ok((p.row, p.col))
    }

    /// `True` where a cell is an obstacle, shape `(rows, cols)`.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let cells = self.map.obstacles().to_vec();
        PyArray1::from_vec(py, cells).reshape([self.map.rows(), self.map.cols()])
    }

    /// The free cells reachable from the start, `(n, 2)` rows and columns in row-major order.
    fn reachable_cells<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let start = self.map.start().map_err(py_err)?;
        let reach = self.map.reachable_from(start);
        let flat: Vec<i64> = reach
            .iter()
            .enumerate()
            .filter(|(_, r)| **r)
            .flat_map(|(i, _)| {
                let p = self.map.pos_of(i);
                [i64::from(p.row), i64::from(p.col)]
            })
            .collect();
        let n = flat.len() / 2;
        PyArray1::from_vec(py, flat).reshape([n, 2])
    }

    /// The sensor's perception code at a free cell.
    fn perceive(&self, row: u32, col: u32) -> PyResult<u32> {
        let p = self.free_cell(row, col)?;
        Ok(self.sensor.perceive(&self.map, p).code())
    }

    /// Where an action code takes an agent at a free cell: `(row, col)` (the same cell when the
    /// move is blocked or the action is `stand`).
    fn step(&self, row: u32, col: u32, action: u8) -> PyResult<(u32, u32)> {
        let p = self.free_cell(row, col)?;
        if usize::from(action) >= Action::GRID.len() {
            return Err(PyValueError::new_err(format!(
                "action code {action}: expected 0..{} (up, down, left, right, stand)",
                Action::GRID.len() - 1
            )));
        }
        let q = self.map.step(p, Action::new(action));
        Ok((q.row, q.col))
    }

    /// The map as a PNG picture, with a trace's path drawn on it when given (its positions).
    #[pyo3(signature = (trace = None, title = None))]
    fn draw<'py>(
        &self,
        py: Python<'py>,
        trace: Option<&PyTrace>,
        title: Option<String>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let path = match trace {
            None => None,
            Some(t) => Some(t.0.positions.clone().ok_or_else(|| {
                PyValueError::new_err("draw: the trace has no positions to draw")
            })?),
        };
        let title = title.unwrap_or_else(|| self.map.name().to_owned());
        let map = &self.map;
        let png = detached(py, || {
            lfo::report::plot::map_figure(map, path.as_deref(), &title).map(|f| f.png)
        })?;
        Ok(PyBytes::new(py, &png))
    }

    fn __repr__(&self) -> String {
        format!(
            "GridWorld(map='{}', sensor='{}', {} x {})",
            self.map.name(),
            self.sensor.name(),
            self.map.rows(),
            self.map.cols()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGridWorld>()
}
