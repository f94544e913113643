//! Map files in the spec's two formats: text (`#`, `.`, `S`, `;` comments) and cell CSV
//! (`row,col,obstacle[,start]`). The reader detects the format by content; the writer picks it by the
//! file's extension.

use super::{MAX_CELLS, Map, Pos};
use crate::error::{Error, Result};
use crate::fsio;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// The two map file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapFormat {
    Text,
    CellCsv,
}

impl MapFormat {
    /// The writer's format for a path: `.csv` is cell CSV, `.txt` and `.map` are text.
    pub fn for_path(path: &Path) -> Result<MapFormat> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
        {
            Some(e) if e == "csv" => Ok(MapFormat::CellCsv),
            Some(e) if e == "txt" || e == "map" => Ok(MapFormat::Text),
            _ => Err(Error::Invalid(format!(
                "{}: cannot tell the map format from the extension: expected .txt, .map or .csv",
                path.display()
            ))),
        }
    }
}

/// Reads a map file of either format. The map is named after the `; name:` comment, else the file stem.
pub fn read_map(path: &Path) -> Result<Map> {
    let text = fsio::read_to_string(path)?;
    let map = read_map_str(&text, &path.display().to_string())?;
    if map.name().is_empty() {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("map");
        return Ok(map.with_name(stem));
    }
    Ok(map)
}

/// Reads a map from text; `file` names the source in errors.
pub fn read_map_str(text: &str, file: &str) -> Result<Map> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    let map = if first.contains(',') {
        read_cell_csv(text, file)?
    } else {
        read_text(text, file)?
    };
    // Every use of a map puts an agent on it: a map without a free cell is refused here, once.
    if map.free_cells() == 0 {
        return Err(Error::in_file(
            file,
            "no free cell: expected at least one free cell ('.' or 'S', or obstacle 0) for the \
             agent to stand on",
        ));
    }
    Ok(map)
}

fn read_text(text: &str, file: &str) -> Result<Map> {
    let lines: Vec<&str> = text
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect();
    let mut name = String::new();
    let mut i = 0;
    while i < lines.len() && (lines[i].starts_with(';') || lines[i].trim().is_empty()) {
        if let Some(rest) = lines[i].strip_prefix(';') {
            if let Some(n) = rest.trim().strip_prefix("name:") {
                name = n.trim().to_owned();
            }
        }
        i += 1;
    }
    let mut end = lines.len();
    while end > i && lines[end - 1].trim().is_empty() {
        end -= 1;
    }
    if i == end {
        return Err(Error::at(
            file,
            i.min(lines.len().saturating_sub(1)) + 1,
            "no grid: expected rows of '#' (obstacle), '.' (free) and 'S' (start)",
        ));
    }
    let grid = &lines[i..end];
    let cols = grid[0].chars().count();
    let rows = grid.len();
    if rows.saturating_mul(cols) > MAX_CELLS {
        return Err(Error::at(
            file,
            i + 1,
            format!("grid of {rows} x {cols} cells is too large: at most {MAX_CELLS} cells"),
        ));
    }
    let mut obstacle = Vec::with_capacity(rows * cols);
    let mut start: Option<Pos> = None;
    for (r, line) in grid.iter().enumerate() {
        let line_no = i + r + 1;
        let len = line.chars().count();
        if len != cols {
            return Err(Error::at(
                file,
                line_no,
                format!(
                    "ragged row: {len} characters where {cols} expected (the first row's length)"
                ),
            ));
        }
        for (c, ch) in line.chars().enumerate() {
            match ch {
                '#' => obstacle.push(true),
                '.' => obstacle.push(false),
                'S' => {
                    if let Some(first) = start {
                        return Err(Error::at(
                            file,
                            line_no,
                            format!(
                                "a second start 'S' at column {}: the first is at {first}; \
                                 expected at most one",
                                c + 1
                            ),
                        ));
                    }
                    start = Some(Pos::new(r as u32, c as u32));
                    obstacle.push(false);
                }
                other => {
                    return Err(Error::at(
                        file,
                        line_no,
                        format!(
                            "unknown character {other:?} at column {}: expected '#' (obstacle), \
                             '.' (free) or 'S' (start)",
                            c + 1
                        ),
                    ));
                }
            }
        }
    }
    Map::new(name, rows, cols, obstacle, start).map_err(|e| Error::in_file(file, e.to_string()))
}

struct Cell {
    obstacle: bool,
    line: usize,
}

fn read_cell_csv(text: &str, file: &str) -> Result<Map> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| Error::at(file, 1, format!("unreadable header: {e}")))?
        .clone();
    let column = |name: &str| headers.iter().position(|h| h.trim() == name);
    let mut required = [0usize; 3];
    for (slot, name) in required.iter_mut().zip(["row", "col", "obstacle"]) {
        *slot = column(name).ok_or_else(|| {
            Error::at(
                file,
                1,
                format!(
                    "required column '{name}' missing: expected a header row,col,obstacle[,start]"
                ),
            )
        })?;
    }
    let [row_i, col_i, obs_i] = required;
    let start_i = column("start");

    let mut cells: HashMap<(u32, u32), Cell> = HashMap::new();
    let mut start: Option<(Pos, usize)> = None;
    let (mut rows, mut cols) = (0usize, 0usize);
    for (k, record) in reader.records().enumerate() {
        let line = k + 2;
        let record = record.map_err(|e| Error::at(file, line, csv_message(&e)))?;
        let int = |i: usize, what: &str| -> Result<u32> {
            let v = record.get(i).unwrap_or("").trim();
            v.parse::<u32>().map_err(|_| {
                Error::at(
                    file,
                    line,
                    format!("{what} '{v}': expected a whole number >= 0"),
                )
            })
        };
        let flag = |i: usize, what: &str| -> Result<bool> {
            match record.get(i).unwrap_or("").trim() {
                "0" => Ok(false),
                "1" => Ok(true),
                v => Err(Error::at(
                    file,
                    line,
                    format!("{what} '{v}': expected 0 or 1"),
                )),
            }
        };
        let (r, c) = (int(row_i, "row")?, int(col_i, "col")?);
        let obstacle = flag(obs_i, "obstacle")?;
        let is_start = match start_i {
            Some(i) => flag(i, "start")?,
            None => false,
        };
        let p = Pos::new(r, c);
        if let Some(prev) = cells.get(&(r, c)) {
            return Err(Error::at(
                file,
                line,
                format!(
                    "cell {p} twice: first at line {}; expected every cell exactly once",
                    prev.line
                ),
            ));
        }
        if is_start {
            if obstacle {
                return Err(Error::at(
                    file,
                    line,
                    format!("start on an obstacle at {p}"),
                ));
            }
            if let Some((first, first_line)) = start {
                return Err(Error::at(
                    file,
                    line,
                    format!("a second start at {p}: the first is {first} at line {first_line}"),
                ));
            }
            start = Some((p, line));
        }
        rows = rows.max(r as usize + 1);
        cols = cols.max(c as usize + 1);
        if rows.saturating_mul(cols) > MAX_CELLS {
            return Err(Error::at(
                file,
                line,
                format!("cell {p} makes the grid too large: at most {MAX_CELLS} cells"),
            ));
        }
        cells.insert((r, c), Cell { obstacle, line });
    }
    if cells.is_empty() {
        return Err(Error::at(
            file,
            2,
            "no cells: expected one line per cell after the header",
        ));
    }
    let mut obstacle = Vec::with_capacity(rows * cols);
    for r in 0..rows as u32 {
        for c in 0..cols as u32 {
            match cells.get(&(r, c)) {
                Some(cell) => obstacle.push(cell.obstacle),
                None => {
                    return Err(Error::in_file(
                        file,
                        format!(
                            "cell {} missing from the {rows} x {cols} rectangle: expected every \
                             cell exactly once",
                            Pos::new(r, c)
                        ),
                    ));
                }
            }
        }
    }
    Map::new("", rows, cols, obstacle, start.map(|s| s.0))
        .map_err(|e| Error::in_file(file, e.to_string()))
}

/// A csv crate error as a message without its own position (we name the line ourselves).
pub(crate) fn csv_message(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => {
            format!("{len} fields where the header has {expected_len}")
        }
        csv::ErrorKind::Utf8 { .. } => "not UTF-8 text".to_owned(),
        _ => e.to_string(),
    }
}

/// The map in the given format, as a string.
pub fn write_map_string(map: &Map, format: MapFormat) -> String {
    let mut s = String::new();
    match format {
        MapFormat::Text => {
            let _ = writeln!(s, "; name: {}", map.name());
            let _ = writeln!(s, "; {} x {} cells", map.rows(), map.cols());
            s.push_str(&map.to_ascii());
        }
        MapFormat::CellCsv => {
            let with_start = map.explicit_start().is_some();
            s.push_str(if with_start {
                "row,col,obstacle,start\n"
            } else {
                "row,col,obstacle\n"
            });
            for r in 0..map.rows() as u32 {
                for c in 0..map.cols() as u32 {
                    let p = Pos::new(r, c);
                    let _ = write!(s, "{r},{c},{}", u8::from(map.is_obstacle(p)));
                    if with_start {
                        let _ = write!(s, ",{}", u8::from(map.explicit_start() == Some(p)));
                    }
                    s.push('\n');
                }
            }
        }
    }
    s
}

/// Writes a map, in the format its extension names, atomically.
pub fn write_map(map: &Map, path: &Path) -> Result<()> {
    let format = MapFormat::for_path(path)?;
    let text = write_map_string(map, format);
    fsio::write_atomic(path, |w| {
        w.write_all(text.as_bytes()).map_err(fsio::write_err(path))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_and_csv_round_trip() {
        let text = "; name: small\n#####\n#S..#\n#.#.#\n#####\n";
        let m = read_map_str(text, "a.txt").unwrap();
        assert_eq!(m.name(), "small");
        assert_eq!((m.rows(), m.cols()), (4, 5));
        assert_eq!(m.explicit_start(), Some(Pos::new(1, 1)));
        assert!(m.is_obstacle(Pos::new(2, 2)));
        for format in [MapFormat::Text, MapFormat::CellCsv] {
            let s = write_map_string(&m, format);
            let back = read_map_str(&s, "b").unwrap();
            assert_eq!(back.obstacles(), m.obstacles());
            assert_eq!(back.explicit_start(), m.explicit_start());
        }
    }

    #[test]
    fn errors_name_the_line() {
        let e = read_map_str("#####\n#..#\n", "r.txt").unwrap_err();
        assert_eq!(e.line(), Some(2));
        assert!(
            e.to_string()
                .starts_with("r.txt:2: ragged row: 4 characters where 5 expected"),
            "{e}"
        );
        let e = read_map_str("; c\n\n", "e.txt").unwrap_err();
        assert!(e.to_string().contains("no grid"), "{e}");
        let e = read_map_str("row,col,obstacle\n0,0,2\n", "c.csv").unwrap_err();
        assert_eq!(e.line(), Some(2));
        assert!(e.to_string().contains("expected 0 or 1"), "{e}");
        let e = read_map_str("row,col\n0,0\n", "c.csv").unwrap_err();
        assert!(e.to_string().contains("'obstacle' missing"), "{e}");
        let e = read_map_str("row,col,obstacle\n0,0,1,5\n", "c.csv").unwrap_err();
        assert_eq!(e.line(), Some(2), "{e}");
    }

    #[test]
    fn extension_picks_the_writer() {
        assert_eq!(
            MapFormat::for_path(Path::new("a.CSV")).unwrap(),
            MapFormat::CellCsv
        );
        assert_eq!(
            MapFormat::for_path(Path::new("a.map")).unwrap(),
            MapFormat::Text
        );
        assert!(MapFormat::for_path(Path::new("a.png")).is_err());
    }

    #[test]
    fn a_map_without_a_free_cell_or_too_large_is_refused() {
        let e = read_map_str("#####\n#####\n", "full.txt").unwrap_err();
        assert!(e.to_string().starts_with("full.txt: no free cell"), "{e}");
        let e = read_map_str("row,col,obstacle\n0,0,1\n", "full.csv").unwrap_err();
        assert!(e.to_string().starts_with("full.csv: no free cell"), "{e}");
        let wide = format!("{}\n", ".".repeat(MAX_CELLS + 1));
        let e = read_map_str(&wide, "wide.txt").unwrap_err();
        assert!(
            e.to_string().contains("too large: at most 16777216 cells"),
            "{e}"
        );
        let e = crate::world::Map::walled("w", 100_000, 100_000).unwrap_err();
        assert!(e.to_string().contains("too large"), "{e}");
        let p = crate::world::RandomMapParams {
            rows: 1 << 20,
            cols: 1 << 20,
            ..Default::default()
        };
        assert!(p.generate(0).unwrap_err().to_string().contains("too large"));
    }
}
