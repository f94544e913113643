//! A small document model, rendered to Markdown (figures as `figures/NAME.png`) and to one
//! self-contained HTML page (figures as inline SVG, no external resource), written to a folder
//! with every file atomic.
//!
//! Titles, paragraphs, bullets and captions are prose: plain text (no HTML, no escapes) in which a
//! span between backticks is inline code, as in Markdown. Each renderer escapes for itself: HTML
//! gets entities and `<code>`, Markdown the characters themselves with a backslash only where
//! Markdown would read markup. Table labels and code blocks are taken literally.

use super::plot::{Figure, format_number};
use crate::error::{Error, Result};
use crate::fsio::{write_atomic, write_err};
use crate::report::Table;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// A whole report: a title, an introduction (paragraphs separated by blank lines) and sections.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    pub title: String,
    pub intro: String,
    pub sections: Vec<Section>,
}

/// A titled run of blocks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Section {
    pub title: String,
    pub blocks: Vec<Block>,
}

/// One piece of content.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    Paragraph(String),
    Bullets(Vec<String>),
    /// A table with `digits` decimals (NaN shown as `–`).
    Table {
        table: Table,
        digits: usize,
        caption: String,
    },
    /// Our table and the thesis's, side by side in HTML and one after the other in Markdown.
    TablePair {
        ours: Table,
        thesis: Table,
        digits: usize,
        caption: String,
    },
    Figure {
        figure: Figure,
        caption: String,
    },
    /// Preformatted text (a command, a config file).
    Code(String),
}

impl Report {
    /// Every figure of the report, in order of appearance.
    pub fn figures(&self) -> impl Iterator<Item = &Figure> {
        self.sections
            .iter()
            .flat_map(|s| &s.blocks)
            .filter_map(|b| match b {
                Block::Figure { figure, .. } => Some(figure),
                _ => None,
            })
    }
}

/// Escapes text for HTML element content and attribute values.
pub fn escape_html(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => s.push_str("&amp;"),
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '"' => s.push_str("&quot;"),
            '\'' => s.push_str("&#39;"),
            _ => s.push(c),
        }
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Prose: the titles, paragraphs, bullets and captions of the model. They are plain text in which a
// span between backticks is inline code, as in Markdown, so that the model's strings read the
// same in both outputs; each renderer turns them into its own markup and escapes for itself.

/// A piece of prose.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Inline<'a> {
    Text(&'a str),
    Code(&'a str),
}

/// Splits prose into text and code: a run of backticks opens a code span that the next run of
/// exactly as many backticks closes (CommonMark's rule); a run without a partner is text.
fn inlines(text: &str) -> Vec<Inline<'_>> {
    let bytes = text.as_bytes();
    let run_at = |i: usize| bytes[i..].iter().take_while(|&&b| b == b'`').count();
    let mut pieces = Vec::new();
    let (mut text_from, mut i) = (0, 0);
    while i < bytes.len() {
        if bytes[i] != b'`' {
            i += 1;
            continue;
        }
        let run = run_at(i);
        let mut j = i + run;
        let close = loop {
            if j >= bytes.len() {
                break None;
            }
            if bytes[j] != b'`' {
                j += 1;
                continue;
            }
            let r = run_at(j);
            if r == run {
                break Some(j);
            }
            j += r;
        };
        match close {
            Some(j) => {
                if text_from < i {
                    pieces.push(Inline::Text(&text[text_from..i]));
                }
                pieces.push(Inline::Code(&text[i + run..j]));
                i = j + run;
                text_from = i;
            }
            None => i += run,
        }
    }
    if text_from < text.len() {
        pieces.push(Inline::Text(&text[text_from..]));
    }
    pieces
}

/// Prose without its markup: for places that hold no markup (an HTML `<title>`, an image's alt text).
fn plain(text: &str) -> String {
    inlines(text)
        .into_iter()
        .map(|p| match p {
            Inline::Text(t) | Inline::Code(t) => t,
        })
        .collect()
}

/// Prose as HTML: text escaped, code spans as `<code>`.
fn html_prose(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for piece in inlines(text) {
        match piece {
            Inline::Text(t) => s.push_str(&escape_html(t)),
            Inline::Code(c) => {
                let _ = write!(s, "<code>{}</code>", escape_html(c));
            }
        }
    }
    s
}

/// Where Markdown text goes, which decides what must be escaped besides the markup everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
enum MdPlace {
    /// Running text; `line_start` when it begins a line (or a list item), where `#`, `>`, `-`,
    /// `+` and `1.` start blocks.
    Prose { line_start: bool },
    /// A table cell, where `|` ends the cell.
    TableCell,
    /// The text of a link or image, where brackets must balance.
    LinkText,
}

/// Markdown for plain text: the characters themselves, backslash-escaped only where Markdown
/// would read them as markup. No HTML entities: `'`, `"`, `>=` and `&` stay as they are, and `<`
/// and `&` are escaped only where they would start an HTML tag or an entity. An underscore inside
/// a word (`rnd_walk`) starts no emphasis and stays.
fn escape_md(text: &str, place: MdPlace) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut s = String::with_capacity(text.len());
    for (i, &c) in chars.iter().enumerate() {
        let prev = i.checked_sub(1).map(|j| chars[j]);
        let next = chars.get(i + 1).copied();
        let in_word = |c: Option<char>| c.is_some_and(char::is_alphanumeric);
        let line_start = place == MdPlace::Prose { line_start: true };
        let markup = match c {
            '\\' | '`' | '*' | '~' => true,
            '_' => !(in_word(prev) && in_word(next)),
            '<' => next.is_some_and(|n| n.is_ascii_alphabetic() || matches!(n, '/' | '!' | '?')),
            '&' => starts_entity(&chars[i + 1..]),
            ']' => place == MdPlace::LinkText || matches!(next, Some('(' | '[' | ':')),
            '[' => place == MdPlace::LinkText,
            '|' => place == MdPlace::TableCell,
            '#' | '>' | '-' | '+' => line_start && i == 0,
            // `12. text` at the start of a line is an ordered list.
            '.' | ')' => {
                line_start
                    && (1..=9).contains(&i)
                    && chars[..i].iter().all(char::is_ascii_digit)
                    && next.is_none_or(|n| n == ' ')
            }
            _ => false,
        };
        if markup {
            s.push('\\');
        }
        s.push(c);
    }
    s
}

/// Whether the characters after a `&` would make it an entity reference (`&amp;`, `&#39;`).
fn starts_entity(rest: &[char]) -> bool {
    let body = match rest.first() {
        Some('#') => &rest[1..],
        _ => rest,
    };
    let name = body
        .iter()
        .take_while(|c| c.is_ascii_alphanumeric())
        .count();
    name > 0 && body.get(name) == Some(&';')
}

/// A Markdown code span holding `code`: fenced by more backticks than any run inside, with a
/// space inside the fence when the code begins or ends with a backtick.
fn md_code_span(code: &str) -> String {
    let longest = code.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    let fence = "`".repeat(longest + 1);
    let pad = if code.starts_with('`') || code.ends_with('`') {
        " "
    } else {
        ""
    };
    format!("{fence}{pad}{code}{pad}{fence}")
}

/// Prose as one line of Markdown: newlines become spaces, code spans stay code spans.
fn md_prose(text: &str, line_start: bool) -> String {
    let text = text.replace(['\r', '\n'], " ");
    let mut s = String::with_capacity(text.len());
    for (k, piece) in inlines(&text).into_iter().enumerate() {
        match piece {
            Inline::Text(t) => s.push_str(&escape_md(
                t,
                MdPlace::Prose {
                    line_start: line_start && k == 0,
                },
            )),
            Inline::Code(c) => s.push_str(&md_code_span(c)),
        }
    }
    s
}

/// A table label as a Markdown cell: plain text, on one line.
fn md_cell(text: &str) -> String {
    escape_md(&text.replace(['\r', '\n'], " "), MdPlace::TableCell)
}

fn paragraphs(text: &str) -> impl Iterator<Item = String> + '_ {
    text.split("\n\n")
        .map(|p| p.trim())
        .filter(|p| !p.is_empty())
        .map(|p| p.lines().map(str::trim).collect::<Vec<_>>().join(" "))
}

fn section_id(i: usize) -> String {
    format!("s{}", i + 1)
}

// ---------------------------------------------------------------------------------------------
// Markdown

/// The report as Markdown; figures are images at `figures/NAME.png` (as [`write_report`] writes).
pub fn to_markdown(report: &Report) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", md_prose(&report.title, false));
    for p in paragraphs(&report.intro) {
        let _ = writeln!(md, "{}\n", md_prose(&p, true));
    }
    if report.sections.len() > 1 {
        for (i, s) in report.sections.iter().enumerate() {
            let _ = writeln!(md, "{}. {}", i + 1, md_prose(&s.title, true));
        }
        md.push('\n');
    }
    for s in &report.sections {
        let _ = writeln!(md, "## {}\n", md_prose(&s.title, false));
        for b in &s.blocks {
            block_markdown(&mut md, b);
        }
    }
    md
}

fn block_markdown(md: &mut String, block: &Block) {
    match block {
        Block::Paragraph(text) => {
            for p in paragraphs(text) {
                let _ = writeln!(md, "{}\n", md_prose(&p, true));
            }
        }
        Block::Bullets(items) => {
            for item in items {
                let _ = writeln!(md, "- {}", md_prose(item, true));
            }
            md.push('\n');
        }
        Block::Table {
            table,
            digits,
            caption,
        } => {
            if !caption.is_empty() {
                let _ = writeln!(md, "**{}**\n", md_prose(caption, false));
            }
            table_markdown(md, table, *digits);
        }
        Block::TablePair {
            ours,
            thesis,
            digits,
            caption,
        } => {
            if !caption.is_empty() {
                let _ = writeln!(md, "**{}**\n", md_prose(caption, false));
            }
            md.push_str("*Ours:*\n\n");
            table_markdown(md, ours, *digits);
            md.push_str("*Thesis:*\n\n");
            table_markdown(md, thesis, *digits);
        }
        Block::Figure { figure, caption } => {
            let alt = if caption.is_empty() {
                figure.name.clone()
            } else {
                plain(caption)
            };
            let _ = writeln!(
                md,
                "![{}](figures/{}.png)\n",
                escape_md(&alt.replace(['\r', '\n'], " "), MdPlace::LinkText),
                figure.name
            );
            if !caption.is_empty() {
                let _ = writeln!(md, "*{}*\n", md_prose(caption.trim(), false));
            }
        }
        Block::Code(text) => {
            // A fence longer than any run of backticks inside, so the text cannot close it.
            let longest = text.split(|c| c != '`').map(str::len).max().unwrap_or(0);
            let fence = "`".repeat(longest.max(2) + 1);
            let _ = writeln!(md, "{fence}\n{}\n{fence}\n", text.trim_end_matches('\n'));
        }
    }
}

fn table_markdown(md: &mut String, t: &Table, digits: usize) {
    let _ = write!(md, "| {} |", md_cell(&t.row_title));
    for c in &t.cols {
        let _ = write!(md, " {} |", md_cell(c));
    }
    md.push_str("\n|---|");
    for _ in &t.cols {
        md.push_str("---:|");
    }
    md.push('\n');
    for (r, label) in t.rows.iter().enumerate() {
        let _ = write!(md, "| {} |", md_cell(label));
        for c in 0..t.cols.len() {
            let v = t.value(r, c);
            let _ = write!(md, " {} |", format_number(v, digits));
        }
        md.push('\n');
    }
    md.push('\n');
}

// ---------------------------------------------------------------------------------------------
// HTML

const CSS: &str = "\
body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;color:#222;max-width:1180px;margin:0 auto;padding:24px 32px;line-height:1.5}
h1{font-size:1.9em;margin-bottom:.3em}h2{margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:.2em}
nav ol{columns:2;padding-left:1.4em}
table{border-collapse:collapse;margin:.5em 0 1.2em;font-size:.92em}
th,td{border:1px solid #ccc;padding:3px 9px}td{text-align:right;font-variant-numeric:tabular-nums}
th{background:#f2f2f2}tbody th{text-align:left;font-weight:normal;background:#fafafa}
caption{caption-side:top;text-align:left;font-weight:bold;padding-bottom:4px}
.pair{display:flex;flex-wrap:wrap;gap:28px;align-items:flex-start}
.pair-caption{font-weight:bold;margin-bottom:4px}
figure{display:inline-block;vertical-align:top;margin:1em 1.2em 1em 0;max-width:48%}
figure.wide{display:block;max-width:100%}figure svg{max-width:100%;height:auto;display:block}
figcaption{font-style:italic;color:#444;margin-top:4px}
pre{background:#f6f6f6;border:1px solid #e2e2e2;padding:10px;overflow-x:auto}
code{font-family:'DejaVu Sans Mono',Menlo,Consolas,monospace;font-size:.9em;background:#f0f0f0;border-radius:3px;padding:0 .2em}
pre code{background:none;padding:0;font-size:1em}
";

/// Counts, once the page has loaded, the figures that rendered (inline SVGs with a size, images
/// with pixels) and writes the counts into `<html data-...>`, so a headless browser's DOM dump
/// shows whether every figure loaded.
const CHECK_SCRIPT: &str = "\
window.addEventListener('load',function(){var d=document.documentElement;\
var s=document.querySelectorAll('svg'),ok=0,i;\
for(i=0;i<s.length;i++){var r=s[i].getBoundingClientRect();if(r.width>0&&r.height>0)ok++;}\
var m=document.querySelectorAll('img'),im=0;\
for(i=0;i<m.length;i++){if(m[i].complete&&m[i].naturalWidth>0)im++;}\
d.setAttribute('data-figures',String(s.length+m.length));\
d.setAttribute('data-figures-loaded',String(ok+im));});";

/// The report as one HTML page: no external resource; figures are inlined SVG.
pub fn to_html(report: &Report) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>\n{CSS}</style>\n<script>{CHECK_SCRIPT}</script>\n</head>\n<body>\n\
         <h1>{}</h1>\n",
        escape_html(&plain(&report.title)),
        html_prose(&report.title)
    );
    for p in paragraphs(&report.intro) {
        let _ = writeln!(h, "<p>{}</p>", html_prose(&p));
    }
    if report.sections.len() > 1 {
        h.push_str("<nav><ol>\n");
        for (i, s) in report.sections.iter().enumerate() {
            let _ = writeln!(
                h,
                "<li><a href=\"#{}\">{}</a></li>",
                section_id(i),
                html_prose(&s.title)
            );
        }
        h.push_str("</ol></nav>\n");
    }
    for (i, s) in report.sections.iter().enumerate() {
        let _ = writeln!(
            h,
            "<section id=\"{}\">\n<h2>{}</h2>",
            section_id(i),
            html_prose(&s.title)
        );
        for b in &s.blocks {
            block_html(&mut h, b);
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

fn block_html(h: &mut String, block: &Block) {
    match block {
        Block::Paragraph(text) => {
            for p in paragraphs(text) {
                let _ = writeln!(h, "<p>{}</p>", html_prose(&p));
            }
        }
        Block::Bullets(items) => {
            h.push_str("<ul>\n");
            for item in items {
                let _ = writeln!(h, "<li>{}</li>", html_prose(item));
            }
            h.push_str("</ul>\n");
        }
        Block::Table {
            table,
            digits,
            caption,
        } => table_html(h, table, *digits, caption),
        Block::TablePair {
            ours,
            thesis,
            digits,
            caption,
        } => {
            h.push_str("<div class=\"table-pair\">\n");
            if !caption.is_empty() {
                let _ = writeln!(
                    h,
                    "<div class=\"pair-caption\">{}</div>",
                    html_prose(caption)
                );
            }
            h.push_str("<div class=\"pair\">\n");
            table_html(h, ours, *digits, "Ours");
            table_html(h, thesis, *digits, "Thesis");
            h.push_str("</div>\n</div>\n");
        }
        Block::Figure { figure, caption } => {
            // Figures tile two by two; a wide one (a bar chart) takes the whole row.
            let class = if figure.width > 760 {
                " class=\"wide\""
            } else {
                ""
            };
            let _ = writeln!(h, "<figure id=\"fig-{}\"{class}>", figure.name);
            h.push_str(svg_for_inline(&figure.svg));
            h.push('\n');
            if !caption.is_empty() {
                let _ = writeln!(h, "<figcaption>{}</figcaption>", html_prose(caption));
            }
            h.push_str("</figure>\n");
        }
        Block::Code(text) => {
            let _ = writeln!(h, "<pre><code>{}</code></pre>", escape_html(text));
        }
    }
}

/// The `<svg>` element of a standalone SVG document, without an XML declaration or doctype
/// (which are not allowed inside HTML).
fn svg_for_inline(svg: &str) -> &str {
    match svg.find("<svg") {
        Some(i) => svg[i..].trim_end(),
        None => svg.trim(),
    }
}

fn table_html(h: &mut String, t: &Table, digits: usize, caption: &str) {
    h.push_str("<table>\n");
    if !caption.is_empty() {
        let _ = writeln!(h, "<caption>{}</caption>", html_prose(caption));
    }
    let _ = write!(h, "<thead><tr><th>{}</th>", escape_html(&t.row_title));
    for c in &t.cols {
        let _ = write!(h, "<th>{}</th>", escape_html(c));
    }
    h.push_str("</tr></thead>\n<tbody>\n");
    for (r, label) in t.rows.iter().enumerate() {
        let _ = write!(h, "<tr><th>{}</th>", escape_html(label));
        for c in 0..t.cols.len() {
            let v = t.value(r, c);
            let _ = write!(h, "<td>{}</td>", format_number(v, digits));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody>\n</table>\n");
}

// ---------------------------------------------------------------------------------------------
// Files

/// Writes `report.md`, `index.html` and, under `figures/`, `NAME.png` and `NAME.svg` for every
/// figure, each file atomically; creates the folders. Fails, before writing anything, when two
/// different figures share a name or a name is not a safe file stem.
///
/// A rerun into the same folder leaves `figures/` holding exactly this report's figures: a file
/// there whose name a report figure could have (`STEM.png` or `STEM.svg`, with `STEM` a figure
/// name: letters, digits, `-`, `_`) and that this report did not write is removed, once everything
/// else is written. Nothing else is touched: other files and folders in `figures/`, and everything
/// outside it, stay as they are.
pub fn write_report(dir: &Path, report: &Report) -> Result<()> {
    let mut figures: BTreeMap<&str, &Figure> = BTreeMap::new();
    for f in report.figures() {
        if !is_figure_stem(&f.name) {
            return Err(Error::Invalid(format!(
                "figure name '{}' is not a file stem (letters, digits, '-', '_')",
                f.name
            )));
        }
        if let Some(other) = figures.insert(&f.name, f)
            && other != f
        {
            return Err(Error::Invalid(format!(
                "two different figures are both named '{}'",
                f.name
            )));
        }
    }
    let fig_dir = dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| Error::io(&fig_dir, e))?;
    for (name, f) in &figures {
        write_bytes(&fig_dir.join(format!("{name}.{PNG}")), &f.png)?;
        write_bytes(&fig_dir.join(format!("{name}.{SVG}")), f.svg.as_bytes())?;
    }
    write_bytes(&dir.join("report.md"), to_markdown(report).as_bytes())?;
    write_bytes(&dir.join("index.html"), to_html(report).as_bytes())?;
    remove_stale_figures(&fig_dir, &figures)
}

const PNG: &str = "png";
const SVG: &str = "svg";

/// Whether `name` can be a figure's file stem (see [`Figure::name`]).
fn is_figure_stem(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// Removes the figure files of an earlier report from `fig_dir`: regular files named
/// `STEM.png` or `STEM.svg` (a figure stem) whose stem is not one of `keep`.
fn remove_stale_figures(fig_dir: &Path, keep: &BTreeMap<&str, &Figure>) -> Result<()> {
    let entries = std::fs::read_dir(fig_dir).map_err(|e| Error::io(fig_dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(fig_dir, e))?;
        let path = entry.path();
        let is_file = entry
            .file_type()
            .map_err(|e| Error::io(&path, e))?
            .is_file();
        let name = entry.file_name();
        let Some((stem, ext)) = name.to_str().and_then(|n| n.rsplit_once('.')) else {
            continue;
        };
        let stale = is_file
            && (ext == PNG || ext == SVG)
            && is_figure_stem(stem)
            && !keep.contains_key(stem);
        if stale {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes).map_err(write_err(path)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plot::line_figure;
    use proptest::prelude::*;

    fn figure(name: &str) -> Figure {
        let pts = vec![("a".to_owned(), vec![(0.0, 0.1), (1.0, 0.9)])];
        line_figure(&pts, name, "x", "y").unwrap()
    }

    fn sample() -> Report {
        let table = Table::from_csv(
            "t",
            "automaton,walk,rnd_walk\nwalk,1.25,2\nrnd_walk,0.5,3\n",
        )
        .unwrap();
        let mut thesis = table.clone();
        thesis.cells[0][0] = 7.75;
        thesis.cells[1][1] = f64::NAN;
        Report {
            title: "Report <one> & \"two\"".into(),
            intro: "First paragraph\nstill first.\n\nSecond <b>paragraph</b>.".into(),
            sections: vec![
                Section {
                    title: "Maps & traces".into(),
                    blocks: vec![
                        Block::Paragraph("x < y | z".into()),
                        Block::Paragraph("Run `lfo reproduce`: it's >= 2 & \"sure\".".into()),
                        Block::Bullets(vec!["one *star*".into(), "two".into()]),
                        Block::Figure {
                            figure: figure("Curve A"),
                            caption: "The curve <A> of `walk`".into(),
                        },
                    ],
                },
                Section {
                    title: "Tables".into(),
                    blocks: vec![
                        Block::Table {
                            table: table.clone(),
                            digits: 2,
                            caption: "Distances".into(),
                        },
                        Block::TablePair {
                            ours: table,
                            thesis,
                            digits: 3,
                            caption: "Ours and theirs".into(),
                        },
                        Block::Figure {
                            figure: figure("Curve B"),
                            caption: String::new(),
                        },
                        Block::Code("lfo reproduce --quick\n</pre><script>".into()),
                    ],
                },
            ],
        }
    }

    #[test]
    fn escapes_html() {
        assert_eq!(
            escape_html("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn markdown_keeps_plain_characters_and_escapes_only_markup() {
        let prose = |t: &str| escape_md(t, MdPlace::Prose { line_start: true });
        // No HTML entities in Markdown: these characters are not markup there.
        assert_eq!(
            prose("it's \"x\" >= 2 & y > 1, 1 < 3"),
            "it's \"x\" >= 2 & y > 1, 1 < 3"
        );
        assert_eq!(
            escape_md(
                "rnd_walk _em_ *s* a|b",
                MdPlace::Prose { line_start: false }
            ),
            "rnd_walk \\_em\\_ \\*s\\* a|b"
        );
        // What would become HTML, an entity, a link or a block is backslash-escaped.
        assert_eq!(
            prose("<i>x</i> &amp; &#39; &x; &"),
            "\\<i>x\\</i> \\&amp; \\&#39; \\&x; &"
        );
        assert_eq!(prose("[a](b) [c]: d [e]"), "[a\\](b) [c\\]: d [e]");
        assert_eq!(prose("# not a heading"), "\\# not a heading");
        assert_eq!(prose("- not a list"), "\\- not a list");
        assert_eq!(
            prose("12. not a list; 3. fine"),
            "12\\. not a list; 3. fine"
        );
        assert_eq!(prose("2015 was"), "2015 was");
        assert_eq!(prose("a - b"), "a - b");
        assert_eq!(prose("C:\\dir ` ~"), "C:\\\\dir \\` \\~");
        // `|` ends a table cell; brackets must balance in an image's text.
        assert_eq!(escape_md("a|b", MdPlace::TableCell), "a\\|b");
        assert_eq!(escape_md("[x]", MdPlace::LinkText), "\\[x\\]");
    }

    #[test]
    fn inline_code_is_code_in_html_and_a_code_span_in_markdown() {
        use Inline::{Code, Text};
        let text = "`oracle` is a bound; run ``a `b` c`` or `x<y`, not ` alone";
        assert_eq!(
            inlines(text),
            [
                Code("oracle"),
                Text(" is a bound; run "),
                Code("a `b` c"),
                Text(" or "),
                Code("x<y"),
                Text(", not ` alone")
            ]
        );
        assert_eq!(
            html_prose(text),
            "<code>oracle</code> is a bound; run <code>a `b` c</code> or <code>x&lt;y</code>, \
             not ` alone"
        );
        assert_eq!(
            md_prose(text, true),
            "`oracle` is a bound; run ``a `b` c`` or `x<y`, not \\` alone"
        );
        assert_eq!(md_code_span("`x"), "`` `x ``");
        assert_eq!(
            plain(text),
            "oracle is a bound; run a `b` c or x<y, not ` alone"
        );
        assert_eq!(inlines(""), []);
        assert_eq!(inlines("``"), [Text("``")]);
    }

    /// Undoes Markdown's backslash escapes (a backslash before ASCII punctuation).
    fn unescape_md(md: &str) -> String {
        let mut out = String::new();
        let mut chars = md.chars().peekable();
        while let Some(c) = chars.next() {
            match chars.peek() {
                Some(&n) if c == '\\' && n.is_ascii_punctuation() => {
                    out.push(n);
                    chars.next();
                }
                _ => out.push(c),
            }
        }
        out
    }

    proptest! {
        /// HTML shows exactly the prose's text (code spans without their backticks), with no
        /// markup but `<code>`.
        #[test]
        fn html_prose_shows_the_text_and_only_code_markup(
            text in "[a-z <>&'\"`_*|\\[\\]()#.1-]{0,40}"
        ) {
            let stripped = html_prose(&text).replace("<code>", "").replace("</code>", "");
            prop_assert!(!stripped.contains('<') && !stripped.contains('>'));
            let shown = stripped
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&quot;", "\"")
                .replace("&#39;", "'")
                .replace("&amp;", "&");
            prop_assert_eq!(shown, plain(&text));
        }

        /// Markdown escaping only puts backslashes before punctuation, which Markdown reads as the
        /// character itself; text without markup characters comes out unchanged.
        #[test]
        fn markdown_escapes_read_back_as_the_text(
            text in "[a-z <>&'\"`_*|\\[\\]()#.1~\\\\-]{0,40}",
            words in "[A-Za-z0-9 ,;:'\"=%()>?!-]{0,40}",
        ) {
            for place in [
                MdPlace::Prose { line_start: true },
                MdPlace::Prose { line_start: false },
                MdPlace::TableCell,
                MdPlace::LinkText,
            ] {
                prop_assert_eq!(unescape_md(&escape_md(&text, place)), text.clone());
            }
            prop_assert_eq!(md_prose(&words, false), words);
        }
    }

    #[test]
    fn markdown_has_every_section_cell_and_figure() {
        let md = to_markdown(&sample());
        assert!(md.starts_with("# Report \\<one> & \"two\"\n"));
        assert!(md.contains("First paragraph still first.\n\nSecond \\<b>paragraph\\</b>."));
        for s in [
            "## Maps & traces",
            "## Tables",
            "1. Maps & traces",
            "2. Tables",
        ] {
            assert!(md.contains(s), "{s}");
        }
        assert!(md.contains("\nx < y | z\n"));
        assert!(md.contains("\nRun `lfo reproduce`: it's >= 2 & \"sure\".\n"));
        for entity in ["&lt;", "&gt;", "&amp;", "&quot;", "&#39;"] {
            assert!(!md.contains(entity), "{entity} in\n{md}");
        }
        assert!(md.contains("- one \\*star\\*\n- two\n"));
        assert!(md.contains("| automaton | walk | rnd_walk |\n|---|---:|---:|\n| walk | 1.25 | 2.00 |\n| rnd_walk | 0.50 | 3.00 |\n"));
        assert!(md.contains(
            "*Ours:*\n\n| automaton | walk | rnd_walk |\n|---|---:|---:|\n| walk | 1.250 | 2.000 |"
        ));
        assert!(md.contains("*Thesis:*\n\n| automaton | walk | rnd_walk |\n|---|---:|---:|\n| walk | 7.750 | 2.000 |\n| rnd_walk | 0.500 | – |"));
        assert!(md.contains("![The curve \\<A> of walk](figures/curve_a.png)"));
        assert!(md.contains("*The curve \\<A> of `walk`*"));
        assert!(md.contains("![curve_b](figures/curve_b.png)"));
        assert!(md.contains("```\nlfo reproduce --quick\n</pre><script>\n```"));
    }

    #[test]
    fn a_code_fence_outlasts_backticks_inside() {
        let mut md = String::new();
        block_markdown(&mut md, &Block::Code("a ```` b".into()));
        assert_eq!(md, "`````\na ```` b\n`````\n\n");
    }

    #[test]
    fn html_has_every_section_cell_and_inline_figure() {
        let r = sample();
        let html = to_html(&r);
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.contains("<title>Report &lt;one&gt; &amp; &quot;two&quot;</title>"));
        assert!(html.contains("<h2>Maps &amp; traces</h2>") && html.contains("<h2>Tables</h2>"));
        assert!(
            html.contains("<a href=\"#s2\">Tables</a>") && html.contains("<section id=\"s2\">")
        );
        assert!(html.contains("<p>x &lt; y | z</p>"));
        assert!(html.contains(
            "<p>Run <code>lfo reproduce</code>: it&#39;s &gt;= 2 &amp; &quot;sure&quot;.</p>"
        ));
        // Every backtick of the model became a <code> element.
        assert!(!html.contains('`'));
        assert!(html.contains("<li>one *star*</li>"));
        assert!(html.contains("<tr><th>walk</th><td>1.25</td><td>2.00</td></tr>"));
        assert!(html.contains("<tr><th>rnd_walk</th><td>0.500</td><td>–</td></tr>"));
        assert!(
            html.contains("<caption>Ours</caption>") && html.contains("<caption>Thesis</caption>")
        );
        assert!(
            html.contains(
                "<pre><code>lfo reproduce --quick\n&lt;/pre&gt;&lt;script&gt;</code></pre>"
            )
        );
        assert!(html.contains("<figcaption>The curve &lt;A&gt; of <code>walk</code></figcaption>"));
        for f in r.figures() {
            assert!(
                html.contains(svg_for_inline(&f.svg)),
                "figure {} not inlined",
                f.name
            );
        }
        assert_eq!(html.matches("<svg").count(), 2);
        // Nothing is fetched from elsewhere.
        for external in ["src=", "href=\"http", "<link", "url("] {
            assert!(!html.contains(external), "{external}");
        }
        // Only the page's own check script; the code block's text came out escaped.
        assert_eq!(html.matches("<script>").count(), 1);
    }

    #[test]
    fn write_report_writes_every_figure_atomically() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let r = sample();
        write_report(&out, &r).unwrap();
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert_eq!(md, to_markdown(&r));
        assert_eq!(
            std::fs::read_to_string(out.join("index.html")).unwrap(),
            to_html(&r)
        );
        for f in r.figures() {
            assert!(md.contains(&format!("figures/{}.png", f.name)));
            assert_eq!(
                std::fs::read(out.join(format!("figures/{}.png", f.name))).unwrap(),
                f.png
            );
            assert_eq!(
                std::fs::read_to_string(out.join(format!("figures/{}.svg", f.name))).unwrap(),
                f.svg
            );
        }
        let mut names: Vec<String> = std::fs::read_dir(out.join("figures"))
            .unwrap()
            .chain(std::fs::read_dir(&out).unwrap())
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            [
                "curve_a.png",
                "curve_a.svg",
                "curve_b.png",
                "curve_b.svg",
                "figures",
                "index.html",
                "report.md"
            ]
        );
        // Writing again over the old files works and still leaves no temporary file.
        write_report(&out, &r).unwrap();
        assert_eq!(std::fs::read_dir(&out).unwrap().count(), 3);
    }

    #[test]
    fn a_rewrite_removes_the_old_figures_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path();
        write_report(out, &sample()).unwrap();
        let mine = [
            "notes.md",
            "figures/README.txt",
            "figures/photo.jpg",
            "figures/Curve.PNG",
            "figures/my plot.png",
        ];
        for f in mine {
            std::fs::write(out.join(f), "mine").unwrap();
        }
        std::fs::create_dir(out.join("figures/kept.png")).unwrap();
        // The same report without figure B.
        let mut only_a = sample();
        only_a.sections[1]
            .blocks
            .retain(|b| !matches!(b, Block::Figure { .. }));
        assert_eq!(only_a.figures().count(), 1);
        write_report(out, &only_a).unwrap();
        let mut names: Vec<String> = std::fs::read_dir(out.join("figures"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            [
                "Curve.PNG",
                "README.txt",
                "curve_a.png",
                "curve_a.svg",
                "kept.png",
                "my plot.png",
                "photo.jpg"
            ]
        );
        for f in mine {
            assert_eq!(std::fs::read_to_string(out.join(f)).unwrap(), "mine", "{f}");
        }
        assert!(
            !std::fs::read_to_string(out.join("report.md"))
                .unwrap()
                .contains("curve_b")
        );
    }

    #[test]
    fn clashing_or_unsafe_figure_names_are_refused_before_writing() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = sample();
        r.sections[1].blocks.push(Block::Figure {
            figure: figure("Other").with_name("curve_a"),
            caption: String::new(),
        });
        let err = write_report(dir.path(), &r).unwrap_err().to_string();
        assert!(err.contains("curve_a"), "{err}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

        let mut r = sample();
        if let Block::Figure { figure, .. } = &mut r.sections[0].blocks[3] {
            figure.name = "../escape".into();
        }
        assert!(write_report(dir.path(), &r).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

        // The same figure twice is one file.
        let mut r = sample();
        let again = r.sections[0].blocks[3].clone();
        r.sections[1].blocks.push(again);
        write_report(dir.path(), &r).unwrap();
        assert_eq!(
            std::fs::read_dir(dir.path().join("figures"))
                .unwrap()
                .count(),
            4
        );
    }
}
