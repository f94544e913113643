//! A small document model, rendered to Markdown (figures as `figures/NAME.png`) and to one
//! self-contained HTML page (figures as inline SVG, no external resource), written to a folder
//! with every file atomic.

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

/// Markdown text: HTML-escaped (Markdown renderers pass raw HTML through), with the characters
/// that would start Markdown markup backslash-escaped. An underscore inside a word (`rnd_walk`)
/// starts no emphasis and stays as it is; a `#` only matters at the start of a line.
fn escape_md(text: &str) -> String {
    let chars: Vec<char> = escape_html(text).chars().collect();
    let mut s = String::with_capacity(chars.len());
    for (i, &c) in chars.iter().enumerate() {
        let inside_word = |j: Option<usize>| {
            j.and_then(|j| chars.get(j))
                .is_some_and(|c| c.is_alphanumeric())
        };
        let markup = match c {
            '\\' | '`' | '*' | '[' | ']' | '|' => true,
            '_' => !(inside_word(i.checked_sub(1)) && inside_word(Some(i + 1))),
            '#' | '>' | '-' | '+' => i == 0,
            _ => false,
        };
        if markup {
            s.push('\\');
        }
        s.push(c);
    }
    s
}

/// One line of Markdown text: newlines inside a table cell or heading become spaces.
fn escape_md_line(text: &str) -> String {
    escape_md(&text.replace(['\r', '\n'], " "))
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
    let _ = writeln!(md, "# {}\n", escape_md_line(&report.title));
    for p in paragraphs(&report.intro) {
        let _ = writeln!(md, "{}\n", escape_md(&p));
    }
    if report.sections.len() > 1 {
        for (i, s) in report.sections.iter().enumerate() {
            let _ = writeln!(md, "{}. {}", i + 1, escape_md_line(&s.title));
        }
        md.push('\n');
    }
    for s in &report.sections {
        let _ = writeln!(md, "## {}\n", escape_md_line(&s.title));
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
                let _ = writeln!(md, "{}\n", escape_md(&p));
            }
        }
        Block::Bullets(items) => {
            for item in items {
                let _ = writeln!(md, "- {}", escape_md_line(item));
            }
            md.push('\n');
        }
        Block::Table {
            table,
            digits,
            caption,
        } => {
            if !caption.is_empty() {
                let _ = writeln!(md, "**{}**\n", escape_md_line(caption));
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
                let _ = writeln!(md, "**{}**\n", escape_md_line(caption));
            }
            md.push_str("*Ours:*\n\n");
            table_markdown(md, ours, *digits);
            md.push_str("*Thesis:*\n\n");
            table_markdown(md, thesis, *digits);
        }
        Block::Figure { figure, caption } => {
            let alt = if caption.is_empty() {
                &figure.name
            } else {
                caption
            };
            let _ = writeln!(
                md,
                "![{}](figures/{}.png)\n",
                escape_md_line(alt),
                figure.name
            );
            if !caption.is_empty() {
                let _ = writeln!(md, "*{}*\n", escape_md_line(caption));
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
    let _ = write!(md, "| {} |", escape_md_line(&t.row_title));
    for c in &t.cols {
        let _ = write!(md, " {} |", escape_md_line(c));
    }
    md.push_str("\n|---|");
    for _ in &t.cols {
        md.push_str("---:|");
    }
    md.push('\n');
    for (r, label) in t.rows.iter().enumerate() {
        let _ = write!(md, "| {} |", escape_md_line(label));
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
    let title = escape_html(&report.title);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{title}</title>\n<style>\n{CSS}</style>\n<script>{CHECK_SCRIPT}</script>\n</head>\n<body>\n\
         <h1>{title}</h1>\n"
    );
    for p in paragraphs(&report.intro) {
        let _ = writeln!(h, "<p>{}</p>", escape_html(&p));
    }
    if report.sections.len() > 1 {
        h.push_str("<nav><ol>\n");
        for (i, s) in report.sections.iter().enumerate() {
            let _ = writeln!(
                h,
                "<li><a href=\"#{}\">{}</a></li>",
                section_id(i),
                escape_html(&s.title)
            );
        }
        h.push_str("</ol></nav>\n");
    }
    for (i, s) in report.sections.iter().enumerate() {
        let _ = writeln!(
            h,
            "<section id=\"{}\">\n<h2>{}</h2>",
            section_id(i),
            escape_html(&s.title)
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
                let _ = writeln!(h, "<p>{}</p>", escape_html(&p));
            }
        }
        Block::Bullets(items) => {
            h.push_str("<ul>\n");
            for item in items {
                let _ = writeln!(h, "<li>{}</li>", escape_html(item));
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
                    escape_html(caption)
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
                let _ = writeln!(h, "<figcaption>{}</figcaption>", escape_html(caption));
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
        let _ = writeln!(h, "<caption>{}</caption>", escape_html(caption));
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
pub fn write_report(dir: &Path, report: &Report) -> Result<()> {
    let mut figures: BTreeMap<&str, &Figure> = BTreeMap::new();
    for f in report.figures() {
        let safe = !f.name.is_empty()
            && f.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !safe {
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
        write_bytes(&fig_dir.join(format!("{name}.png")), &f.png)?;
        write_bytes(&fig_dir.join(format!("{name}.svg")), f.svg.as_bytes())?;
    }
    write_bytes(&dir.join("report.md"), to_markdown(report).as_bytes())?;
    write_bytes(&dir.join("index.html"), to_html(report).as_bytes())?;
    Ok(())
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes).map_err(write_err(path)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plot::line_figure;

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
                        Block::Bullets(vec!["one *star*".into(), "two".into()]),
                        Block::Figure {
                            figure: figure("Curve A"),
                            caption: "The curve <A>".into(),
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
    fn escapes_html_and_markdown() {
        assert_eq!(
            escape_html("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
        assert_eq!(
            escape_md("rnd_walk _em_ a|b *s* <i>"),
            "rnd_walk \\_em\\_ a\\|b \\*s\\* &lt;i&gt;"
        );
        assert_eq!(escape_md("# not a heading"), "\\# not a heading");
        assert_eq!(escape_md("a - b"), "a - b");
    }

    #[test]
    fn markdown_has_every_section_cell_and_figure() {
        let md = to_markdown(&sample());
        assert!(md.starts_with("# Report &lt;one&gt; &amp; &quot;two&quot;\n"));
        assert!(
            md.contains("First paragraph still first.\n\nSecond &lt;b&gt;paragraph&lt;/b&gt;.")
        );
        for s in [
            "## Maps &amp; traces",
            "## Tables",
            "1. Maps &amp; traces",
            "2. Tables",
        ] {
            assert!(md.contains(s), "{s}");
        }
        assert!(md.contains("x &lt; y \\| z"));
        assert!(md.contains("- one \\*star\\*\n- two\n"));
        assert!(md.contains("| automaton | walk | rnd_walk |\n|---|---:|---:|\n| walk | 1.25 | 2.00 |\n| rnd_walk | 0.50 | 3.00 |\n"));
        assert!(md.contains(
            "*Ours:*\n\n| automaton | walk | rnd_walk |\n|---|---:|---:|\n| walk | 1.250 | 2.000 |"
        ));
        assert!(md.contains("*Thesis:*\n\n| automaton | walk | rnd_walk |\n|---|---:|---:|\n| walk | 7.750 | 2.000 |\n| rnd_walk | 0.500 | – |"));
        assert!(md.contains("![The curve &lt;A&gt;](figures/curve_a.png)"));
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
        assert!(html.contains("<figcaption>The curve &lt;A&gt;</figcaption>"));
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
        if let Block::Figure { figure, .. } = &mut r.sections[0].blocks[2] {
            figure.name = "../escape".into();
        }
        assert!(write_report(dir.path(), &r).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

        // The same figure twice is one file.
        let mut r = sample();
        let again = r.sections[0].blocks[2].clone();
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
