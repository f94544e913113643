//! The report of `lfo reproduce`: every table and figure of the thesis's Section 4 beside ours, and
//! the findings of its text checked against our numbers.

use super::document::{Block, Report, Section};
use super::plot::{Figure, bar_figure, bars_from_tables, heatmap_figure, line_figure, map_figure};
use crate::agents::StrategyKind;
use crate::error::Result;
use crate::experiment::{
    AutomatonKind, RecognitionRun, ReproduceResults, Table, Timings, thesis_table,
};
use crate::seed;
use crate::trace::record;
use rayon::prelude::*;

/// A figure to draw; drawing is the slow part, so the report draws them all in parallel.
enum Draw<'a> {
    Map {
        map: crate::world::Map,
        trajectory: Option<Vec<crate::world::Pos>>,
        title: String,
    },
    Heatmap {
        table: &'a Table,
        title: String,
        lower_is_better: bool,
    },
    Bars {
        ours: &'a Table,
        thesis: Option<Table>,
        title: String,
        y_label: String,
    },
    Lines {
        table: &'a Table,
        title: String,
    },
}

impl Draw<'_> {
    fn draw(&self) -> Result<Figure> {
        match self {
            Draw::Map {
                map,
                trajectory,
                title,
            } => map_figure(map, trajectory.as_deref(), title),
            Draw::Heatmap {
                table,
                title,
                lower_is_better,
            } => heatmap_figure(table, title, *lower_is_better),
            Draw::Bars {
                ours,
                thesis,
                title,
                y_label,
            } => {
                let (groups, series) =
                    bars_from_tables(ours, thesis.as_ref().map(|t| (t, "thesis")));
                bar_figure(title, y_label, &groups, &series)
            }
            Draw::Lines { table, title } => {
                let xs: Vec<f64> = table
                    .cols
                    .iter()
                    .map(|c| c.parse().unwrap_or(f64::NAN))
                    .collect();
                let series: Vec<(String, Vec<(f64, f64)>)> = table
                    .rows
                    .iter()
                    .zip(&table.cells)
                    .map(|(r, row)| {
                        (
                            r.clone(),
                            xs.iter().copied().zip(row.iter().copied()).collect(),
                        )
                    })
                    .collect();
                line_figure(
                    &series,
                    title,
                    "observations",
                    "posterior of the true strategy",
                )
            }
        }
    }
}

/// A block under construction: either ready, or a figure still to draw.
enum Pending<'a> {
    Ready(Block),
    Figure(Draw<'a>, String),
}

struct Builder<'a> {
    sections: Vec<(String, Vec<Pending<'a>>)>,
}

impl<'a> Builder<'a> {
    fn section(&mut self, title: &str) {
        self.sections.push((title.to_owned(), Vec::new()));
    }
    fn push(&mut self, block: Block) {
        self.sections
            .last_mut()
            .expect("a section")
            .1
            .push(Pending::Ready(block));
    }
    fn text(&mut self, text: impl Into<String>) {
        self.push(Block::Paragraph(text.into()));
    }
    fn figure(&mut self, draw: Draw<'a>, caption: impl Into<String>) {
        self.sections
            .last_mut()
            .expect("a section")
            .1
            .push(Pending::Figure(draw, caption.into()));
    }
    fn pair(&mut self, ours: &Table, thesis: Option<Table>, digits: usize, caption: String) {
        match thesis {
            Some(thesis) => self.push(Block::TablePair {
                ours: ours.clone(),
                thesis,
                digits,
                caption,
            }),
            None => self.push(Block::Table {
                table: ours.clone(),
                digits,
                caption,
            }),
        }
    }

    /// A bar chart of ours against the thesis's table (by name, when it printed one), then both tables.
    fn ours_beside_thesis(
        &mut self,
        ours: &'a Table,
        thesis: Option<&str>,
        figure: &str,
        y_label: &str,
        title: &str,
    ) {
        let thesis = thesis.and_then(thesis_table);
        self.figure(
            Draw::Bars {
                ours,
                thesis: thesis.clone(),
                title: format!("{figure}, {title}"),
                y_label: y_label.into(),
            },
            format!("{y_label}, {title}; pale bars: the thesis"),
        );
        self.pair(
            ours,
            thesis,
            3,
            format!("{figure}, {title}: ours, then the thesis's"),
        );
    }

    /// Draws every figure (in parallel) and assembles the report.
    fn finish(self, title: String, intro: String) -> Result<Report> {
        let mut sections = Vec::new();
        for (title, pending) in self.sections {
            let blocks = pending
                .into_par_iter()
                .map(|p| match p {
                    Pending::Ready(b) => Ok(b),
                    Pending::Figure(d, caption) => Ok(Block::Figure {
                        figure: d.draw()?,
                        caption,
                    }),
                })
                .collect::<Result<Vec<_>>>()?;
            sections.push(Section { title, blocks });
        }
        Ok(Report {
            title,
            intro,
            sections,
        })
    }
}

fn run_title(run: &RecognitionRun) -> String {
    let kind = match run.kind {
        AutomatonKind::Pfa => "PFA",
        AutomatonKind::Transducer => "transducer",
    };
    let setting = if run.setting == "default" {
        String::new()
    } else {
        format!(", {}", run.setting)
    };
    format!("{kind}, {}{setting}", run.memory)
}

/// Builds the report of a reproduction. `timings`, when given, adds a section with the wall-clock
/// time of each phase (it is the one part of the report that varies from run to run).
pub fn reproduction_report(r: &ReproduceResults, timings: Option<&Timings>) -> Result<Report> {
    let p = &r.config.protocol;
    let mut b = Builder {
        sections: Vec::new(),
    };

    b.section("Findings");
    b.text(
        "Each qualitative claim of the thesis's Sections 4.4 and 4.5, checked against our numbers. The \
         verdicts are computed from the results, not written by hand.",
    );
    b.push(Block::Bullets(
        r.findings
            .iter()
            .map(|f| {
                format!(
                    "[{}] Section {}: {} Our numbers: {}.",
                    f.verdict, f.section, f.claim, f.evidence
                )
            })
            .collect(),
    ));

    b.section("Protocol");
    b.push(Block::Bullets(vec![
        format!("master seed {}; {} observations per trace", p.seed, p.steps),
        format!(
            "training: every strategy on the {} training maps ({} observations per strategy)",
            p.training_maps.len(),
            p.training_maps.len() * p.steps
        ),
        format!(
            "Testing Group 1: {} random maps; Testing Group 2: {} random maps ({} single obstacles, {} \
             rectangles, every free cell reachable)",
            p.group1, p.group2, p.test_maps.obstacles, p.test_maps.rects
        ),
        format!("lfo {}; the full config is in results.json and `lfo reproduce --print-config`", r.version),
    ]));

    b.section("The world (thesis Figure 4)");
    b.text("The six training maps, drawn by us from the thesis's descriptions (it shows them only as pictures).");
    let maps = p.training_maps()?;
    for m in &maps {
        b.figure(
            Draw::Map {
                map: m.clone(),
                trajectory: None,
                title: format!("Training map: {}", m.name()),
            },
            m.name(),
        );
    }
    let shown = maps
        .iter()
        .find(|m| m.name() == "office")
        .unwrap_or(&maps[0])
        .clone();
    b.text(format!(
        "Each strategy's first {} steps on the {} map: the path and how often each cell was visited.",
        p.steps,
        shown.name()
    ));
    for &k in StrategyKind::all() {
        let s = seed::derive(p.seed, &["report", "trajectory", k.name()]);
        let t = record(&shown, &mut k.build(s), None, p.steps, s)?;
        b.figure(
            Draw::Map {
                map: shown.clone(),
                trajectory: t.positions,
                title: format!("{} on {}", k.title(), shown.name()),
            },
            format!("{} on {}", k.title(), shown.name()),
        );
    }

    b.section("Behaviour recognition (thesis Figures 5 and 6)");
    b.text(
        "One automaton per strategy, trained on its training traces. Figure 5: the mean distance R of \
         Equation (6) of each automaton (rows) to the traces of each strategy (columns) on Testing Group 1; \
         lower is closer, and the outlined cell of each column is the answer. Figure 6: the share of each \
         strategy's Testing Group 2 traces (columns) recognised as each strategy (rows).",
    );
    let mut mads = Table::zeros(
        "recognition_vs_thesis",
        "run",
        &[],
        &[
            "figure5_mad",
            "figure6_mad",
            "diagonal",
            "thesis_diagonal",
            "ties",
        ],
    );
    for run in &r.recognition.runs {
        let title = run_title(run);
        let n = run.memory.thesis_number();
        let fig5 = n.and_then(|n| thesis_table(&format!("fig5_distance_model{n}")));
        let fig6 = n.and_then(|n| thesis_table(&format!("fig6_confusion_model{n}")));
        mads.rows.push(title.clone());
        mads.cells.push(vec![
            run.thesis_distance_mad.unwrap_or(f64::NAN),
            run.thesis_confusion_mad.unwrap_or(f64::NAN),
            run.confusion_diagonal,
            fig6.as_ref().map_or(f64::NAN, |t| t.diagonal_mean()),
            run.ties as f64,
        ]);
        b.figure(
            Draw::Heatmap {
                table: &run.distance,
                title: format!("Figure 5, ours: {title}"),
                lower_is_better: true,
            },
            format!("Distance matrix, {title}"),
        );
        b.figure(
            Draw::Heatmap {
                table: &run.confusion,
                title: format!("Figure 6, ours: {title}"),
                lower_is_better: false,
            },
            format!("Confusion matrix, {title}"),
        );
        b.pair(
            &run.distance,
            fig5,
            3,
            format!("Figure 5, {title}: ours, then the thesis's"),
        );
        b.pair(
            &run.confusion,
            fig6,
            2,
            format!("Figure 6, {title}: ours, then the thesis's"),
        );
    }
    b.push(Block::Table {
        table: mads,
        digits: 3,
        caption: "Each run against the thesis: mean absolute difference from Figure 5 and Figure 6, the mean of \
                  the confusion diagonal (ours and the thesis's), and Group 2 traces with tied distances"
            .into(),
    });
    b.text(
        "The thesis-compatible setting scores with base-2 logarithms over the transitions of the trace, and a \
         4-action alphabet (|Q| = 16^k 4^j): with it, a trace whose states no automaton has seen scores \
         exactly the thesis's constant Walk columns (10.0088 for Model 2, 12.0089 for Model 3), which pins \
         down how the thesis computed R.",
    );

    b.section("Online recognition");
    b.text(
        "After each observation, the posterior over the six strategies (uniform prior). The curve is the \
         posterior of the true strategy, averaged over Testing Group 2; the table gives the share of traces \
         whose true strategy ends above the threshold and after how many observations it stays there.",
    );
    for run in r.recognition.runs.iter().filter(|r| r.setting == "default") {
        let title = run_title(run);
        b.figure(
            Draw::Lines {
                table: &run.online_curve,
                title: format!("Online recognition, {title}"),
            },
            title.clone(),
        );
        b.push(Block::Table {
            table: run.online.clone(),
            digits: 1,
            caption: format!("Online recognition, {title}"),
        });
    }

    b.section("Behaviour cloning: predictive accuracy (thesis Figure 7)");
    b.text(
        "Each learner trained on each strategy's training set predicts the next action of that strategy's \
         Testing Group 1 traces (Equation 8), from the true context. `oracle` is the true strategy following \
         the trace with its own internal state: no learner can beat it on average.",
    );
    for run in &r.cloning.runs {
        let Some(acc) = &run.accuracy else { continue };
        let title = format!("{}, {} encoding", run.memory, run.encoding);
        b.ours_beside_thesis(
            acc,
            run.thesis_accuracy.as_deref(),
            "Figure 7",
            "accuracy",
            &title,
        );
        if let Some(e) = &run.expected_accuracy {
            b.push(Block::Table {
                table: e.clone(),
                digits: 3,
                caption: format!("Expected accuracy, {title}"),
            });
        }
    }

    b.section("Behaviour cloning: Monte Carlo distance (thesis Figure 8)");
    b.text(
        "Each clone acts on each Testing Group 1 map (the policy picks the action, the map decides where it \
         leads) and its trace is compared with the original strategy's by Equation (10); lower is closer. \
         `oracle` is the distance between two independent runs of the true strategy on the same map.",
    );
    for run in &r.cloning.runs {
        let Some(mc) = &run.mc_distance else { continue };
        let title = format!("{}, {} encoding", run.memory, run.encoding);
        b.ours_beside_thesis(
            mc,
            run.thesis_mc_distance.as_deref(),
            "Figure 8",
            "Monte Carlo distance",
            &title,
        );
    }
    b.text("Which reading of the thesis explains its numbers best: the mean absolute difference from each of its tables.");
    let study = &r.cloning.study;
    b.push(Block::Table {
        table: study.pfa_reading.clone(),
        digits: 3,
        caption: "The PFA's acting readings".into(),
    });
    b.push(Block::Table {
        table: study.encoding.clone(),
        digits: 3,
        caption: "The classifiers' feature encodings".into(),
    });
    b.text(format!(
        "Closest PFA reading: {}; closest encoding: {}.",
        study.best_reading.as_deref().unwrap_or("-"),
        study.best_encoding.as_deref().unwrap_or("-")
    ));

    b.section("Why our numbers differ from the thesis's");
    b.push(Block::Bullets(vec![
        "The training maps exist in the thesis only as pictures, and the strategies only as words: ours \
         are drawn and written from those (docs/maps.md, docs/strategies.md), so no cell can match exactly."
            .into(),
        "The thesis does not say how many obstacles its random maps have; we use the settings in the \
         protocol above."
            .into(),
        "Its distances use base-2 logarithms, a 4-action alphabet and the number of transitions as divisor \
         (the thesis-compatible runs above); ours default to natural logarithms, 5 actions and Equation (6) \
         as written."
            .into(),
        "Its Figure 6 entries are multiples of 1/15 although the text says 100 maps, and two of its columns \
         do not sum to 1: the printed table is not exact."
            .into(),
    ]));

    if let Some(t) = timings {
        b.section("Timings");
        let mut rows: Vec<String> = t
            .phases
            .iter()
            .map(|(p, s)| format!("{p}: {s:.2} s"))
            .collect();
        if let Some(c) = &t.cloning {
            rows.extend(c.per_learner.iter().map(|(l, s)| {
                format!(
                    "cloning, {}: {s:.2} s (summed over parallel jobs)",
                    l.name()
                )
            }));
        }
        b.push(Block::Bullets(rows));
    }

    b.finish(
        "lfo: a reproduction of Ortiz Sobremazas (2015), behaviour recognition and cloning from observation".into(),
        "Every experiment of Section 4 of the thesis, run by `lfo reproduce`, with the thesis's tables beside \
         ours."
            .into(),
    )
}
