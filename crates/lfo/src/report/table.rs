//! A labelled matrix of numbers, as the report and the CLI show it: the experiments' typed
//! [`Matrix`] rendered with its keys' labels.

use crate::error::{Error, Result};
use crate::experiment::{Key, Matrix};
use serde::{Deserialize, Serialize};

/// Rows x columns of numbers with labels; `cells[r][c]`. A missing value is `NaN` (`null` in JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// What the table is (e.g. `fig5_distance_model1`).
    pub name: String,
    /// What the rows and columns are (e.g. `automaton` / `strategy`).
    pub row_title: String,
    pub rows: Vec<String>,
    pub cols: Vec<String>,
    #[serde(with = "nan_as_null")]
    pub cells: Vec<Vec<f64>>,
}

impl<R: Key, C: Key> From<&Matrix<R, C>> for Table {
    fn from(m: &Matrix<R, C>) -> Table {
        let (rows, cols) = m.labels();
        Table {
            name: m.name().to_owned(),
            row_title: m.row_title().to_owned(),
            rows,
            cols,
            cells: m.cells().to_vec(),
        }
    }
}

impl Table {
    /// A table of zeros.
    pub fn zeros(name: &str, row_title: &str, rows: &[&str], cols: &[&str]) -> Table {
        Table {
            name: name.to_owned(),
            row_title: row_title.to_owned(),
            rows: rows.iter().map(|s| s.to_string()).collect(),
            cols: cols.iter().map(|s| s.to_string()).collect(),
            cells: vec![vec![0.0; cols.len()]; rows.len()],
        }
    }

    pub fn row_index(&self, row: &str) -> Option<usize> {
        self.rows.iter().position(|r| r == row)
    }

    pub fn col_index(&self, col: &str) -> Option<usize> {
        self.cols.iter().position(|c| c == col)
    }

    /// The cell at the named row and column.
    pub fn get(&self, row: &str, col: &str) -> Option<f64> {
        Some(self.cells[self.row_index(row)?][self.col_index(col)?])
    }

    /// The cell at row `r`, column `c` by index; NaN when the table has no such cell.
    pub fn value(&self, r: usize, c: usize) -> f64 {
        self.cells
            .get(r)
            .and_then(|row| row.get(c))
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Column `c` as a vector.
    pub fn column(&self, c: usize) -> Vec<f64> {
        self.cells.iter().map(|r| r[c]).collect()
    }

    /// Reads a table from CSV text: a header `row_title,col1,col2,...`, then `label,v1,v2,...`.
    pub fn from_csv(name: &str, text: &str) -> Result<Table> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<&str> = lines
            .next()
            .ok_or_else(|| Error::in_file(name, "empty table"))?
            .split(',')
            .map(str::trim)
            .collect();
        let mut table = Table {
            name: name.to_owned(),
            row_title: header[0].to_owned(),
            rows: Vec::new(),
            cols: header[1..].iter().map(|s| s.to_string()).collect(),
            cells: Vec::new(),
        };
        for (i, line) in lines.enumerate() {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != header.len() {
                return Err(Error::at(
                    name,
                    i + 2,
                    format!(
                        "{} fields where the header has {}",
                        fields.len(),
                        header.len()
                    ),
                ));
            }
            table.rows.push(fields[0].to_owned());
            let row = fields[1..]
                .iter()
                .map(|f| {
                    f.parse::<f64>()
                        .map_err(|_| Error::at(name, i + 2, format!("'{f}' is not a number")))
                })
                .collect::<Result<Vec<f64>>>()?;
            table.cells.push(row);
        }
        Ok(table)
    }

    /// The table as CSV text, in the same layout [`Table::from_csv`] reads; `digits` decimals.
    pub fn to_csv(&self, digits: usize) -> String {
        let mut s = self.row_title.clone();
        for c in &self.cols {
            s.push(',');
            s.push_str(c);
        }
        s.push('\n');
        for (r, row) in self.rows.iter().zip(&self.cells) {
            s.push_str(r);
            for v in row {
                s.push(',');
                if !v.is_nan() {
                    s.push_str(&format!("{v:.digits$}"));
                }
            }
            s.push('\n');
        }
        s
    }
}

/// JSON has no NaN: write it as `null` and read `null` back as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(cells: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
        let v: Vec<Vec<Option<f64>>> = cells
            .iter()
            .map(|r| r.iter().map(|x| (!x.is_nan()).then_some(*x)).collect())
            .collect();
        v.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
        let v: Vec<Vec<Option<f64>>> = Vec::deserialize(d)?;
        Ok(v.into_iter()
            .map(|r| r.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_queries() {
        let t = Table::from_csv("t", "automaton,a,b\na,1.5,2\nb,0.5,3\n").unwrap();
        assert_eq!(t.get("b", "a"), Some(0.5));
        let back = Table::from_csv("t", &t.to_csv(4)).unwrap();
        assert_eq!(back, t);
        assert_eq!(
            Table::from_csv("t", "x,a\nr,zz\n").unwrap_err().line(),
            Some(2)
        );
    }

    #[test]
    fn a_matrix_renders_with_its_labels_and_the_same_json() {
        use crate::agents::StrategyKind;
        let m = Matrix::from_fn(
            "m",
            "automaton",
            vec![StrategyKind::WALK, StrategyKind::CRASH],
            vec![StrategyKind::CRASH],
            |r, _| {
                if r == StrategyKind::WALK {
                    1.5
                } else {
                    f64::NAN
                }
            },
        );
        let t = Table::from(&m);
        assert_eq!(t.rows, ["walk", "crash"]);
        assert_eq!(t.cols, ["crash"]);
        assert_eq!(t.get("walk", "crash"), Some(1.5));
        assert_eq!(
            serde_json::to_string(&t).unwrap(),
            serde_json::to_string(&m).unwrap()
        );
    }

    #[test]
    fn nan_is_null_in_json() {
        let mut t = Table::zeros("t", "r", &["x"], &["a", "b"]);
        t.cells[0][1] = f64::NAN;
        let json = serde_json::to_string(&t).unwrap();
        assert!(json.contains("[[0.0,null]]"), "{json}");
        let back: Table = serde_json::from_str(&json).unwrap();
        assert!(back.cells[0][1].is_nan());
    }
}
