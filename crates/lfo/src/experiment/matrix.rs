//! Result matrices indexed by typed keys (strategies, learners, readings, ...). The experiments
//! compute them and look cells up by key; the report and the CLI render them as tables at the edge.

use crate::agents::StrategyKind;
use crate::error::{Error, Result};
use crate::learn::{Encoding, LearnerKind, PfaReading};
use serde::ser::{Serialize, SerializeStruct, Serializer};
use std::fmt;
use std::str::FromStr;

/// A row or column key of a [`Matrix`]: its label is the key's name in tables, CSV files and
/// `results.json`.
pub trait Key: Copy + PartialEq + fmt::Debug {
    fn label(&self) -> String;
}

impl Key for StrategyKind {
    fn label(&self) -> String {
        self.name().to_owned()
    }
}

impl Key for PfaReading {
    fn label(&self) -> String {
        self.name().to_owned()
    }
}

impl Key for Encoding {
    fn label(&self) -> String {
        self.name().to_owned()
    }
}

/// Observation counts, the columns of the online-recognition curve.
impl Key for usize {
    fn label(&self) -> String {
        self.to_string()
    }
}

/// A row of a cloning table: a strategy, or the mean over the strategies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StrategyRow {
    Strategy(StrategyKind),
    /// The mean of the column over the strategies (`avg`).
    Mean,
}

impl Key for StrategyRow {
    fn label(&self) -> String {
        match self {
            StrategyRow::Strategy(k) => k.label(),
            StrategyRow::Mean => "avg".to_owned(),
        }
    }
}

impl FromStr for StrategyRow {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "avg" => Ok(StrategyRow::Mean),
            _ => s.parse().map(StrategyRow::Strategy),
        }
    }
}

/// A column of a cloning table: a learner, or the true strategy as the bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LearnerColumn {
    Learner(LearnerKind),
    /// The true strategy: its accuracy is the ceiling, its Monte Carlo distance the floor.
    Oracle,
}

impl Key for LearnerColumn {
    fn label(&self) -> String {
        match self {
            LearnerColumn::Learner(l) => l.name().to_owned(),
            LearnerColumn::Oracle => "oracle".to_owned(),
        }
    }
}

impl FromStr for LearnerColumn {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "oracle" => Ok(LearnerColumn::Oracle),
            _ => s.parse().map(LearnerColumn::Learner),
        }
    }
}

/// Rows x columns of numbers, `cells[r][c]`, each row and column a typed key. A missing value is
/// `NaN` (`null` in JSON).
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix<R, C> {
    name: String,
    row_title: String,
    rows: Vec<R>,
    cols: Vec<C>,
    cells: Vec<Vec<f64>>,
}

/// Recognition: automaton (or recognised strategy) x true strategy.
pub type StrategyMatrix = Matrix<StrategyKind, StrategyKind>;

/// Cloning: strategy (and the mean) x learner (and the oracle).
pub type LearnerMatrix = Matrix<StrategyRow, LearnerColumn>;

impl<R: Key, C: Key> Matrix<R, C> {
    /// A matrix of zeros; `name` says what it is (`fig5_distance_model1`), `row_title` what the
    /// rows are (`automaton`).
    pub fn zeros(name: impl Into<String>, row_title: &str, rows: Vec<R>, cols: Vec<C>) -> Self {
        let cells = vec![vec![0.0; cols.len()]; rows.len()];
        Matrix {
            name: name.into(),
            row_title: row_title.to_owned(),
            rows,
            cols,
            cells,
        }
    }

    /// A matrix whose every cell is `f(row, col)`.
    pub fn from_fn(
        name: impl Into<String>,
        row_title: &str,
        rows: Vec<R>,
        cols: Vec<C>,
        f: impl Fn(R, C) -> f64,
    ) -> Self {
        let mut m = Matrix::zeros(name, row_title, rows, cols);
        for (r, &rk) in m.rows.iter().enumerate() {
            for (c, &ck) in m.cols.iter().enumerate() {
                m.cells[r][c] = f(rk, ck);
            }
        }
        m
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn row_title(&self) -> &str {
        &self.row_title
    }

    pub fn rows(&self) -> &[R] {
        &self.rows
    }

    pub fn cols(&self) -> &[C] {
        &self.cols
    }

    /// `cells[r][c]`, by position.
    pub fn cells(&self) -> &[Vec<f64>] {
        &self.cells
    }

    pub fn row_index(&self, row: R) -> Option<usize> {
        self.rows.iter().position(|&r| r == row)
    }

    pub fn col_index(&self, col: C) -> Option<usize> {
        self.cols.iter().position(|&c| c == col)
    }

    /// The cell at that row and column, if the matrix has both.
    pub fn get(&self, row: R, col: C) -> Option<f64> {
        Some(self.cells[self.row_index(row)?][self.col_index(col)?])
    }

    /// A mutable cell by position.
    pub(crate) fn cell_mut(&mut self, r: usize, c: usize) -> &mut f64 {
        &mut self.cells[r][c]
    }

    /// Column `c` (by position) as a vector.
    pub fn column(&self, c: usize) -> Vec<f64> {
        self.cells.iter().map(|r| r[c]).collect()
    }

    /// The matrix's row labels, column labels and cells: its table at the edge.
    pub fn labels(&self) -> (Vec<String>, Vec<String>) {
        (
            self.rows.iter().map(Key::label).collect(),
            self.cols.iter().map(Key::label).collect(),
        )
    }
}

impl<K: Key> Matrix<K, K> {
    /// The mean of the cells whose row and column are the same key.
    pub fn diagonal_mean(&self) -> f64 {
        let vals: Vec<f64> = self.rows.iter().filter_map(|&r| self.get(r, r)).collect();
        vals.iter().sum::<f64>() / vals.len().max(1) as f64
    }
}

impl<R: Key + FromStr, C: Key + FromStr> Matrix<R, C> {
    /// Reads a matrix from CSV text: a header `row_title,col1,col2,...`, then `label,v1,v2,...`;
    /// every label must parse as its key. `name` names the text in errors.
    pub fn from_csv(name: &str, text: &str) -> Result<Self> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (header_index, header) = lines
            .next()
            .ok_or_else(|| Error::in_file(name, "empty table"))?;
        let header: Vec<&str> = header.split(',').map(str::trim).collect();
        let cols = header[1..]
            .iter()
            .map(|s| {
                s.parse::<C>()
                    .map_err(|_| Error::at(name, header_index + 1, format!("unknown column '{s}'")))
            })
            .collect::<Result<Vec<C>>>()?;
        let mut m = Matrix::zeros(name, header[0], Vec::new(), cols);
        for (i, line) in lines {
            let line_no = i + 1;
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != header.len() {
                return Err(Error::at(
                    name,
                    line_no,
                    format!(
                        "{} fields where the header has {}",
                        fields.len(),
                        header.len()
                    ),
                ));
            }
            let row = fields[0]
                .parse::<R>()
                .map_err(|_| Error::at(name, line_no, format!("unknown row '{}'", fields[0])))?;
            let values = fields[1..]
                .iter()
                .map(|f| {
                    f.parse::<f64>()
                        .map_err(|_| Error::at(name, line_no, format!("'{f}' is not a number")))
                })
                .collect::<Result<Vec<f64>>>()?;
            m.rows.push(row);
            m.cells.push(values);
        }
        Ok(m)
    }
}

/// Mean absolute difference between two matrices over the cells they share by key (NaN when they
/// share none).
pub fn mean_abs_difference<R: Key, C: Key>(ours: &Matrix<R, C>, theirs: &Matrix<R, C>) -> f64 {
    let mut total = 0.0;
    let mut n = 0usize;
    for &r in &ours.rows {
        for &c in &ours.cols {
            if let (Some(a), Some(b)) = (ours.get(r, c), theirs.get(r, c)) {
                total += (a - b).abs();
                n += 1;
            }
        }
    }
    if n == 0 { f64::NAN } else { total / n as f64 }
}

/// The JSON form of a table (`name`, `row_title`, `rows`, `cols`, `cells` with `null` for NaN),
/// the shape `results.json` has always had.
impl<R: Key, C: Key> Serialize for Matrix<R, C> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let (rows, cols) = self.labels();
        let cells: Vec<Vec<Option<f64>>> = self
            .cells
            .iter()
            .map(|r| r.iter().map(|x| (!x.is_nan()).then_some(*x)).collect())
            .collect();
        let mut st = s.serialize_struct("Table", 5)?;
        st.serialize_field("name", &self.name)?;
        st.serialize_field("row_title", &self.row_title)?;
        st.serialize_field("rows", &rows)?;
        st.serialize_field("cols", &cols)?;
        st.serialize_field("cells", &cells)?;
        st.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn learners(text: &str) -> LearnerMatrix {
        Matrix::from_csv("t", text).unwrap()
    }

    #[test]
    fn csv_and_typed_lookups() {
        let m = learners("strategy,dt,oracle\nwalk,1.5,2\navg,0.5,3\n");
        let dt = LearnerColumn::Learner(LearnerKind::Dt);
        assert_eq!(m.get(StrategyRow::Mean, dt), Some(0.5));
        assert_eq!(
            m.get(
                StrategyRow::Strategy(StrategyKind::WALK),
                LearnerColumn::Oracle
            ),
            Some(2.0)
        );
        assert_eq!(m.get(StrategyRow::Strategy(StrategyKind::CRASH), dt), None);
        assert_eq!(m.row_title(), "strategy");
        let e = Matrix::<StrategyRow, LearnerColumn>::from_csv("t", "x,dt\nwalk,zz\n").unwrap_err();
        assert_eq!(e.line(), Some(2));
        let e =
            Matrix::<StrategyRow, LearnerColumn>::from_csv("t", "x,dt\n\nnope,1\n").unwrap_err();
        assert_eq!(e.line(), Some(3), "{e}");
    }

    #[test]
    fn mean_abs_difference_by_key() {
        let a: StrategyMatrix =
            Matrix::from_csv("a", "r,walk,crash\nwalk,1,2\ncrash,3,4\n").unwrap();
        let b: StrategyMatrix = Matrix::from_csv("b", "r,crash,walk\ncrash,4,5\n").unwrap();
        // shared cells: (crash, walk) 3 vs 5, (crash, crash) 4 vs 4
        assert_eq!(mean_abs_difference(&a, &b), 1.0);
        assert_eq!(a.diagonal_mean(), 2.5);
    }

    #[test]
    fn json_has_the_table_shape_with_null_for_nan() {
        let m = Matrix::from_fn(
            "t",
            "strategy",
            vec![StrategyKind::WALK],
            vec![1usize, 2],
            |_, c| {
                if c == 1 { 0.0 } else { f64::NAN }
            },
        );
        assert_eq!(
            serde_json::to_string(&m).unwrap(),
            r#"{"name":"t","row_title":"strategy","rows":["walk"],"cols":["1","2"],"cells":[[0.0,null]]}"#
        );
    }
}
