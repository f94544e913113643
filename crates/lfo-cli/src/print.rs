//! Plain-text tables for the terminal.

use lfo::report::Table;

/// A table as aligned text, `digits` decimals, with a title line.
pub fn table(t: &Table, title: &str, digits: usize) -> String {
    let width = t
        .cols
        .iter()
        .map(|c| c.len())
        .max()
        .unwrap_or(0)
        .max(digits + 3);
    let first = t
        .rows
        .iter()
        .map(|r| r.len())
        .chain([t.row_title.len()])
        .max()
        .unwrap_or(0);
    let mut s = format!("{title}\n{:<first$}", t.row_title);
    for c in &t.cols {
        s.push_str(&format!(" {c:>width$}"));
    }
    s.push('\n');
    for (r, row) in t.rows.iter().zip(&t.cells) {
        s.push_str(&format!("{r:<first$}"));
        for v in row {
            if v.is_nan() {
                s.push_str(&format!(" {:>width$}", "-"));
            } else {
                s.push_str(&format!(" {v:>width$.digits$}"));
            }
        }
        s.push('\n');
    }
    s
}

/// Ours, then the thesis's, one under the other.
pub fn pair(ours: &Table, thesis: Option<&Table>, title: &str, digits: usize) -> String {
    let mut s = table(ours, &format!("{title} (ours)"), digits);
    match thesis {
        Some(t) => s.push_str(&table(t, &format!("{title} (thesis)"), digits)),
        None => s.push_str("(the thesis printed no such table)\n"),
    }
    s
}
