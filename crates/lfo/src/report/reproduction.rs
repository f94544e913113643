//! The report of `lfo reproduce`: every table and figure of the thesis's Section 4 beside ours, and
//! the findings of its text checked against our numbers.

use super::Table;
use super::document::{Block, Report, Section};
use super::plot::{Figure, bar_figure, bars_from_tables, heatmap_figure, line_figure, map_figure};
use super::study::study_table;
use crate::agents::StrategyKind;
use crate::error::Result;
use crate::experiment::{
    CloningStudy, CloningThesis, Key, LearnerMatrix, Matrix, RecognitionRun, RecognitionSetting,
    ReproduceResults, Timings, best_run, relative_means,
};
use crate::learn::LearnerKind;
use crate::seed;
use crate::trace::record;
use crate::world::Pos;
use rayon::prelude::*;

/// A figure to draw; drawing is the slow part, so the report draws them all in parallel.
enum Draw {
    Map {
        map: crate::world::Map,
        trajectory: Option<Vec<crate::world::Pos>>,
        title: String,
    },
    Heatmap {
        table: Table,
        title: String,
        lower_is_better: bool,
    },
    Bars {
        ours: Table,
        thesis: Option<Table>,
        title: String,
        y_label: String,
    },
    Lines {
        table: Table,
        title: String,
        y_label: &'static str,
    },
}

impl Draw {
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
            Draw::Lines {
                table,
                title,
                y_label,
            } => {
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
                line_figure(&series, title, "observations", y_label)
            }
        }
    }
}

/// A block under construction: either ready, or a figure still to draw.
enum Pending {
    Ready(Block),
    Figure(Draw, String),
}

struct Builder {
    sections: Vec<(String, Vec<Pending>)>,
}

impl Builder {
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
    fn figure(&mut self, draw: Draw, caption: impl Into<String>) {
        self.sections
            .last_mut()
            .expect("a section")
            .1
            .push(Pending::Figure(draw, caption.into()));
    }
    fn table(&mut self, table: Table, digits: usize, caption: impl Into<String>) {
        self.push(Block::Table {
            table,
            digits,
            caption: caption.into(),
        });
    }
    fn pair(&mut self, ours: Table, thesis: Option<Table>, digits: usize, caption: String) {
        match thesis {
            Some(thesis) => self.push(Block::TablePair {
                ours,
                thesis,
                digits,
                caption,
            }),
            None => self.table(ours, digits, caption),
        }
    }

    /// A bar chart of ours against the thesis's table (when it printed one), then both tables.
    fn ours_beside_thesis(
        &mut self,
        ours: &LearnerMatrix,
        thesis: Option<CloningThesis>,
        figure: &str,
        y_label: &str,
        title: &str,
    ) {
        let ours = Table::from(ours);
        let thesis = thesis.map(|t| Table::from(&t.matrix()));
        let caption = match thesis {
            Some(_) => format!("{y_label}, {title}; pale bars: the thesis"),
            None => format!("{y_label}, {title} (the thesis printed no such table)"),
        };
        self.figure(
            Draw::Bars {
                ours: ours.clone(),
                thesis: thesis.clone(),
                title: format!("{figure}, {title}"),
                y_label: y_label.into(),
            },
            caption,
        );
        let caption = match thesis {
            Some(_) => format!("{figure}, {title}: ours, then the thesis's"),
            None => format!("{figure}, {title}: ours"),
        };
        self.pair(ours, thesis, 3, caption);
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
        LearnerKind::Pfa => "PFA",
        other => other.name(),
    };
    let setting = match run.setting {
        RecognitionSetting::Default => String::new(),
        other => format!(", {other}"),
    };
    format!("{kind}, {}{setting}", run.memory)
}

/// Builds the report of a reproduction. `timings`, when given, adds [`timings_section`] (the one
/// part of the report that varies from run to run).
pub fn reproduction_report(r: &ReproduceResults, timings: Option<&Timings>) -> Result<Report> {
    let mut b = Builder {
        sections: Vec::new(),
    };
    findings_section(&mut b, r);
    goals_section(&mut b, r);
    protocol_section(&mut b, r);
    world_section(&mut b, r)?;
    recognition_section(&mut b, r);
    oracle_section(&mut b, r);
    length_section(&mut b, r);
    study_section(&mut b, r);
    online_section(&mut b, r);
    accuracy_section(&mut b, r);
    mc_distance_section(&mut b, r);
    study_text(&mut b, &r.cloning.study);
    differences_section(&mut b);
    let mut report = b.finish(
        "lfo: a reproduction of Ortiz Sobremazas (2015), behaviour recognition and cloning from observation".into(),
        "Every experiment of Section 4 of the thesis, run by `lfo reproduce`, with the thesis's tables beside \
         ours."
            .into(),
    )?;
    report
        .sections
        .push(super::sensors::sensors_section(&r.sensors)?);
    if let Some(beyond) = &r.beyond {
        report.sections.push(super::beyond::beyond_section(beyond));
    }
    if let Some(c) = &r.continuous {
        report
            .sections
            .push(super::continuous::continuous_section(c)?);
    }
    if let Some(t) = timings {
        report.sections.push(timings_section(t));
    }
    Ok(report)
}

fn findings_section(b: &mut Builder, r: &ReproduceResults) {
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
}

fn goals_section(b: &mut Builder, r: &ReproduceResults) {
    b.section("Goals of the hidden-state work");
    b.text(
        "Each goal of the hidden-state issue (recognition of the deterministic strategies, short traces, \
         clones as good as the true strategy), met or not, computed from the results below. The best \
         learner is always a learner, never the oracle.",
    );
    b.push(Block::Bullets(
        r.goals
            .iter()
            .map(|g| {
                let verdict = if g.met { "met" } else { "not met" };
                format!("[{verdict}] {} Our numbers: {}.", g.goal, g.evidence)
            })
            .collect(),
    ));
}

fn protocol_section(b: &mut Builder, r: &ReproduceResults) {
    let p = &r.config.protocol;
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
        format!(
            "lfo {}; the full config is in results.json and `lfo reproduce --print-config`",
            r.version
        ),
    ]));
}

/// The training maps, and each strategy's trajectory on one of them.
fn world_section(b: &mut Builder, r: &ReproduceResults) -> Result<()> {
    let p = &r.config.protocol;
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
    for &k in &p.strategies {
        let s = seed::derive(p.seed, &["report", "trajectory", k.name()]);
        let t = record(&shown, &mut k.build(s), None, p.steps, s)?;
        let title = format!("{} on {}", k.title(), shown.name());
        let caption = match t.positions.as_deref().and_then(shuttle) {
            Some(sh) => format!("{title}: {}", shuttle_caption(k, &sh)),
            None => title.clone(),
        };
        b.figure(
            Draw::Map {
                map: shown.clone(),
                trajectory: t.positions,
                title,
            },
            caption,
        );
    }
    Ok(())
}

/// The end of a trajectory spent going back and forth between two cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Shuttle {
    /// The step from which on it only alternates between `a` and `b`.
    from: usize,
    a: Pos,
    b: Pos,
}

/// A shuttle taking at least the last quarter of the trajectory (and 20 steps), if there is one.
fn shuttle(positions: &[Pos]) -> Option<Shuttle> {
    let n = positions.len();
    if n < 20 {
        return None;
    }
    let mut from = n - 2;
    while from > 0 && positions[from - 1] == positions[from + 1] {
        from -= 1;
    }
    let (a, b) = (positions[from], positions[from + 1]);
    (a != b && (n - from) * 4 >= n && n - from >= 20).then_some(Shuttle { from, a, b })
}

fn shuttle_caption(k: StrategyKind, sh: &Shuttle) -> String {
    let fact = format!(
        "from step {} on it shuttles between cells {} and {}",
        sh.from, sh.a, sh.b
    );
    if !k.is_stochastic() && k.thesis_type() == 2 {
        // A reactive deterministic strategy's move is a function of the cell's perception alone.
        format!(
            "{fact}. Its move depends only on what it perceives in its cell, so once a move leads \
             into a cell whose own move leads straight back, it repeats those two moves to the end \
             (the thesis's Walk distance of 0.752 implies its Walk did the same)."
        )
    } else {
        format!("{fact}.")
    }
}

/// Figures 5 and 6 of every run, and each run against the thesis.
fn recognition_section(b: &mut Builder, r: &ReproduceResults) {
    b.section("Behaviour recognition (thesis Figures 5 and 6)");
    b.text(
        "One model per strategy for each learner whose models score traces (the thesis: a PFA), \
         trained on its training traces. Figure 5: the mean distance R of Equation (6) of each model \
         (rows) to the traces of each strategy (columns) on Testing Group 1; \
         lower is closer, and the outlined cell of each column is the answer. Figure 6: the share of each \
         strategy's Testing Group 2 traces (columns) recognised as each strategy (rows).",
    );
    let runs = &r.recognition.runs;
    let titles: Vec<String> = runs.iter().map(run_title).collect();
    for (run, title) in runs.iter().zip(&titles) {
        let fig5 = run.thesis_distance().map(|t| Table::from(&t.matrix()));
        let fig6 = run.thesis_confusion().map(|t| Table::from(&t.matrix()));
        b.figure(
            Draw::Heatmap {
                table: Table::from(&run.distance),
                title: format!("Figure 5, ours: {title}"),
                lower_is_better: true,
            },
            format!("Distance matrix, {title}"),
        );
        b.figure(
            Draw::Heatmap {
                table: Table::from(&run.confusion),
                title: format!("Figure 6, ours: {title}"),
                lower_is_better: false,
            },
            format!("Confusion matrix, {title}"),
        );
        b.pair(
            Table::from(&run.distance),
            fig5,
            3,
            format!("Figure 5, {title}: ours, then the thesis's"),
        );
        b.pair(
            Table::from(&run.confusion),
            fig6,
            2,
            format!("Figure 6, {title}: ours, then the thesis's"),
        );
    }
    let against_thesis = Table {
        name: "recognition_vs_thesis".into(),
        row_title: "run".into(),
        rows: titles.clone(),
        cols: ["figure5_mad", "figure6_mad", "diagonal", "thesis_diagonal"]
            .map(String::from)
            .to_vec(),
        cells: runs
            .iter()
            .map(|run| {
                vec![
                    run.thesis_distance_mad.unwrap_or(f64::NAN),
                    run.thesis_confusion_mad.unwrap_or(f64::NAN),
                    run.confusion_diagonal,
                    run.thesis_confusion()
                        .map_or(f64::NAN, |t| t.matrix().diagonal_mean()),
                ]
            })
            .collect(),
    };
    b.table(
        against_thesis,
        3,
        "Each run against the thesis: mean absolute difference from Figure 5 and Figure 6, and the mean \
         of the confusion diagonal (ours and the thesis's)",
    );
    let strategies = runs.first().map_or(0, |run| run.confusion.cols().len());
    let group2 = r.config.protocol.group2 * strategies;
    let ties = Table {
        name: "recognition_ties".into(),
        row_title: "run".into(),
        rows: titles,
        cols: vec!["tied_traces".into()],
        cells: runs.iter().map(|run| vec![run.ties as f64]).collect(),
    };
    b.table(
        ties,
        0,
        format!(
            "Testing Group 2 traces (of {group2}) whose least distance two or more models share; the \
             first of them is the answer"
        ),
    );
    b.text(
        "The thesis-compatible setting scores with base-2 logarithms over the transitions of the trace, and a \
         4-action alphabet (|Q| = 16^k 4^j): with it, a trace whose states no automaton has seen scores \
         exactly the thesis's constant Walk columns (10.0088 for Model 2, 12.0089 for Model 3), which pins \
         down how the thesis computed R.",
    );
}

/// The oracle's confusion matrices (the ceiling beside Figure 6) and each learner at its best.
fn oracle_section(b: &mut Builder, r: &ReproduceResults) {
    let rec = &r.recognition;
    b.section("The recognition oracle and each learner at its best");
    b.text(
        "The oracle scores each test trace by the six true strategies' exact likelihoods: each strategy \
         follows the trace and gives every observed action its probability (a deterministic strategy \
         gives a deviation probability 0). Its confusion matrix is the ceiling of any recogniser of the \
         same traces. A trace two or more strategies explain equally well is split equally among them \
         and counted as a tie; the learners' runs count ties too, and their first model wins. Every \
         learner's score is a log-likelihood of the actions given the perceptions, whatever the size of \
         its model (counts of a window, states of a machine, a belief over hidden states), so scores of \
         models of different sizes compare; the PFA alone also charges the next perception (its phi \
         factor), as the thesis's Figures 5 and 6 were computed.",
    );
    b.figure(
        Draw::Heatmap {
            table: Table::from(&rec.oracle.group2.confusion),
            title: "Figure 6's ceiling: the oracle, Testing Group 2".into(),
            lower_is_better: false,
        },
        "Confusion matrix of the oracle, Testing Group 2",
    );
    for (group, o) in [("1", &rec.oracle.group1), ("2", &rec.oracle.group2)] {
        b.table(
            Table::from(&o.confusion),
            2,
            format!(
                "The oracle on Testing Group {group}: mean diagonal {:.3}, {} tied traces",
                o.confusion_diagonal, o.ties
            ),
        );
    }
    let summary = Table {
        name: "recognition_summary".into(),
        row_title: "learner".into(),
        rows: rec
            .summary
            .iter()
            .map(|s| {
                format!(
                    "{} ({}; worst {}; {} tied traces)",
                    s.learner, s.memory, s.worst_strategy, s.ties
                )
            })
            .chain(std::iter::once(format!(
                "oracle ({} tied traces, split)",
                rec.oracle.group2.ties
            )))
            .collect(),
        cols: ["diagonal", "worst", "first_200"]
            .map(String::from)
            .to_vec(),
        cells: rec
            .summary
            .iter()
            .map(|s| {
                vec![
                    s.confusion_diagonal,
                    s.worst_diagonal,
                    s.first_200_diagonal.unwrap_or(f64::NAN),
                ]
            })
            .chain(std::iter::once(vec![
                rec.oracle.group2.confusion_diagonal,
                rec.oracle
                    .group2
                    .confusion
                    .cols()
                    .iter()
                    .map(|&k| rec.oracle.group2.confusion.get(k, k).unwrap_or(f64::NAN))
                    .fold(f64::INFINITY, f64::min),
                rec.oracle_first_200().unwrap_or(f64::NAN),
            ]))
            .collect(),
    };
    b.table(
        summary,
        3,
        "Each learner at its memory model of highest Testing Group 2 mean diagonal: the mean diagonal, \
         its worst strategy's share and the mean diagonal on the first 200 observations of each trace; \
         the oracle last",
    );
}

/// Recognition against trace length: a figure and its table.
fn length_section(b: &mut Builder, r: &ReproduceResults) {
    let rec = &r.recognition;
    b.section("Recognition against trace length");
    b.text(
        "Each Testing Group 2 trace cut to its first n observations and recognised again: the mean over \
         the strategies of the share recognised as itself, for each learner at its memory model of \
         highest full-length mean diagonal (the summary above), and for the oracle.",
    );
    let table = Table::from(&rec.by_length);
    if table.cols.is_empty() {
        b.text("No cut point of `recognition.lengths` fits the protocol's traces.");
        return;
    }
    b.figure(
        Draw::Lines {
            table: table.clone(),
            title: "Recognition against trace length, Testing Group 2".into(),
            y_label: "mean diagonal",
        },
        "Mean confusion diagonal against the number of observations",
    );
    b.table(
        table,
        3,
        "Mean confusion diagonal of Testing Group 2 cut to its first n observations",
    );
}

/// What each learner learned for each strategy, at its best memory model.
fn study_section(b: &mut Builder, r: &ReproduceResults) {
    let rec = &r.recognition;
    b.section("What each learner learned");
    b.text(
        "Per learner (at its memory model of highest Testing Group 2 mean diagonal) and strategy: the \
         memory shape of the model and its number of hidden states (blank for a model without), the \
         log-likelihood per observation it gives the strategy's own Testing Group 1 traces, the same under \
         the model of the strategy's twin, and the margin between the two. A twin is told apart where the \
         margin is clearly positive for both strategies of the pair. The PFA's log-likelihoods also charge \
         the next perception (its phi factor), so they are far lower than the action-only models' and \
         compare only with each other.",
    );
    for s in &rec.summary {
        let Some(t) = best_run(&rec.runs, s.learner).and_then(study_table) else {
            continue;
        };
        b.table(t, 3, format!("What {} learned, {}", s.learner, s.memory));
    }
    // The machines themselves, for the deterministic strategies that have a random twin (where a
    // hidden state is what tells them apart), at each learner's best memory.
    for s in &rec.summary {
        let Some(study) = best_run(&rec.runs, s.learner).and_then(|r| r.study.as_ref()) else {
            continue;
        };
        for m in study {
            let Some(dot) = &m.diagram else { continue };
            if m.strategy.is_stochastic() || m.twin.is_none() {
                continue;
            }
            b.text(format!(
                "The machine {} learned for {} ({}, {}), in Graphviz's DOT language (`dot -Tsvg`); \
                 transitions are `perception/action:frequency`.",
                s.learner,
                m.strategy,
                s.memory,
                match m.states {
                    Some(1) => "1 state".to_owned(),
                    Some(n) => format!("{n} states"),
                    None => "states not counted".to_owned(),
                }
            ));
            b.push(Block::Code(dot.clone()));
        }
    }
}

fn online_section(b: &mut Builder, r: &ReproduceResults) {
    b.section("Online recognition");
    b.text(
        "After each observation, the posterior over the strategies (uniform prior). The curve is the \
         posterior of the true strategy, averaged over Testing Group 2; the table gives the share of traces \
         whose true strategy ends above the threshold and after how many observations it stays there.",
    );
    let default_runs = r
        .recognition
        .runs
        .iter()
        .filter(|r| r.setting == RecognitionSetting::Default);
    for run in default_runs {
        let title = run_title(run);
        b.figure(
            Draw::Lines {
                table: Table::from(&run.online_curve),
                title: format!("Online recognition, {title}"),
                y_label: "posterior of the true strategy",
            },
            title.clone(),
        );
        b.table(
            Table::from(&run.online),
            1,
            format!("Online recognition, {title}"),
        );
    }
}

fn accuracy_section(b: &mut Builder, r: &ReproduceResults) {
    b.section("Behaviour cloning: predictive accuracy (thesis Figure 7)");
    b.text(
        "Each learner trained on each strategy's training set predicts the next action of that strategy's \
         Testing Group 1 traces (Equation 8), from the true context. `oracle` is the true strategy following \
         the trace with its own internal state: no learner can beat it on average. A stochastic learner (the \
         transducer, a sampled PFA reading) predicts by drawing an action, so its accuracy varies with the \
         draws; the expected accuracy under each figure is the exact mean of that accuracy over the draws, \
         the mean probability it gives the true action (for a deterministic learner, its accuracy).",
    );
    for run in &r.cloning.runs {
        let Some(acc) = &run.accuracy else { continue };
        let title = format!("{}, {} encoding", run.memory, run.encoding);
        b.ours_beside_thesis(acc, run.thesis_accuracy, "Figure 7", "accuracy", &title);
        if let Some(e) = &run.expected_accuracy {
            b.table(Table::from(e), 3, format!("Expected accuracy, {title}"));
        }
    }
}

fn mc_distance_section(b: &mut Builder, r: &ReproduceResults) {
    b.section("Behaviour cloning: Monte Carlo distance (thesis Figure 8)");
    b.text(
        "Each clone acts on each Testing Group 1 map (the policy picks the action, the map decides where it \
         leads) and its trace is compared with the original strategy's by Equation (10); lower is closer. \
         `oracle` is the distance between two independent runs of the true strategy on the same map. The \
         thesis printed Figure 8 for Model 1 only.",
    );
    for run in &r.cloning.runs {
        let Some(mc) = &run.mc_distance else { continue };
        let title = format!("{}, {} encoding", run.memory, run.encoding);
        b.ours_beside_thesis(
            mc,
            run.thesis_mc_distance,
            "Figure 8",
            "Monte Carlo distance",
            &title,
        );
    }
}

/// Which reading and encoding explain the thesis, with the criterion and each table's closest.
fn study_text(b: &mut Builder, study: &CloningStudy) {
    b.text("Which reading of the thesis explains its numbers best: the mean absolute difference from each of its tables.");
    b.table(
        Table::from(&study.pfa_reading),
        3,
        "The PFA's acting readings",
    );
    b.table(
        Table::from(&study.encoding),
        3,
        "The classifiers' feature encodings",
    );
    b.text(format!(
        "Closest per table: {}. Overall we rank by the mean over the tables of each difference divided \
         by the table's smallest one (1 would be closest everywhere; the division keeps Figure 8's \
         differences, near 1, from outweighing Figure 7's, near 0.1). Closest PFA reading overall: {}; \
         closest encoding overall: {}.",
        closest_per_column(&study.pfa_reading),
        overall(&study.pfa_reading, study.best_reading),
        overall(&study.encoding, study.best_encoding),
    ));
}

/// Per column, the row of the least value: `fig7_accuracy_model1 printed, ...`.
fn closest_per_column<R: Key, C: Key>(m: &Matrix<R, C>) -> String {
    let mut out = Vec::new();
    for (c, col) in m.cols().iter().enumerate() {
        let column = m.column(c);
        let best = (0..column.len())
            .filter(|&r| !column[r].is_nan())
            .min_by(|&a, &b| column[a].total_cmp(&column[b]));
        if let Some(r) = best {
            out.push(format!("{} {}", col.label(), m.rows()[r].label()));
        }
    }
    if out.is_empty() {
        "-".into()
    } else {
        out.join(", ")
    }
}

/// The best row by [`relative_means`], with every row's mean: `argmax (1.13; smoothed 1.23, ...)`.
fn overall<R: Key, C: Key>(m: &Matrix<R, C>, best: Option<R>) -> String {
    let Some(best) = best else {
        return "-".into();
    };
    let means: Vec<String> = m
        .rows()
        .iter()
        .zip(relative_means(m))
        .map(|(r, v)| format!("{} {v:.2}", r.label()))
        .collect();
    format!(
        "{} (mean relative difference: {})",
        best.label(),
        means.join(", ")
    )
}

fn differences_section(b: &mut Builder) {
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
}

/// The wall-clock time of each phase, per cloning learner, and the total.
pub fn timings_section(t: &Timings) -> Section {
    let mut rows: Vec<String> = t
        .phases
        .iter()
        .map(|(p, s)| format!("{p}: {s:.2} s"))
        .collect();
    let names: Vec<String> = t.phases.iter().map(|(p, _)| p.clone()).collect();
    rows.push(format!(
        "total: {:.2} s ({})",
        t.total_seconds(),
        names.join(" + ")
    ));
    if let Some(c) = &t.cloning {
        rows.extend(c.per_learner.iter().map(|(l, s)| {
            format!(
                "cloning, {}: {s:.2} s (summed over parallel jobs)",
                l.name()
            )
        }));
    }
    Section {
        title: "Timings".into(),
        blocks: vec![Block::Bullets(rows)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::{ReproduceConfig, Silent, reproduce};
    use crate::report::to_markdown;
    use std::sync::OnceLock;

    /// A quick reproduction and its report as Markdown.
    fn quick() -> &'static (ReproduceResults, String) {
        static QUICK: OnceLock<(ReproduceResults, String)> = OnceLock::new();
        QUICK.get_or_init(|| {
            let (results, mut timings) =
                reproduce(&ReproduceConfig::default().quick(), &Silent).unwrap();
            timings.phases.push(("report".into(), 0.5));
            let report = reproduction_report(&results, Some(&timings)).unwrap();
            (results, to_markdown(&report))
        })
    }

    /// The figure captions of the Markdown (the italic line under each image).
    fn captions(md: &str) -> Vec<&str> {
        md.lines()
            .filter(|l| l.starts_with('*') && l.ends_with('*') && !l.starts_with("**"))
            .collect()
    }

    /// The keys the hidden-state work added to `results.json`, and their shapes.
    #[test]
    fn results_json_has_the_oracle_the_summary_the_length_curve_and_the_goals() {
        let (r, md) = quick();
        let v = serde_json::to_value(r).unwrap();
        let rec = &v["recognition"];
        let strategies = StrategyKind::thesis().len();
        for g in ["group1", "group2"] {
            let c = &rec["oracle"][g]["confusion"];
            assert_eq!(c["cells"].as_array().unwrap().len(), strategies, "{g}");
            assert!(rec["oracle"][g]["ties"].is_u64(), "{g}");
            assert!(rec["oracle"][g]["confusion_diagonal"].is_f64(), "{g}");
        }
        // The quick protocol's traces are 500 observations: the cut points up to 500.
        let lengths = serde_json::json!(["10", "20", "50", "100", "200", "500"]);
        assert_eq!(rec["oracle"]["by_length"]["cols"], lengths);
        assert_eq!(rec["by_length"]["cols"], lengths);
        let kinds = rec["settings"]["kinds"].as_array().unwrap();
        let summary = rec["summary"].as_array().unwrap();
        assert_eq!(summary.len(), kinds.len());
        for s in summary {
            assert!(s["first_200_diagonal"].is_f64(), "{s}");
            assert!(s["worst_strategy"].is_string(), "{s}");
        }
        // A row per learner, then the oracle.
        let rows = rec["by_length"]["rows"].as_array().unwrap();
        assert_eq!(rows.len(), kinds.len() + 1);
        assert_eq!(rows.last().unwrap(), "oracle");
        for run in rec["runs"].as_array().unwrap() {
            let default = run["setting"] == "default";
            assert_eq!(run["by_length"].is_object(), default, "{}", run["kind"]);
            assert_eq!(run["study"].is_array(), default, "{}", run["kind"]);
            if default {
                let study = run["study"].as_array().unwrap();
                assert_eq!(study.len(), strategies);
                assert!(study[0]["shape"].is_string());
                assert!(study[0]["held_out_log_likelihood"].is_f64());
            }
        }
        let goals = v["goals"].as_array().unwrap();
        assert_eq!(
            goals.len(),
            8,
            "six of issue 10, two of the section beyond the thesis"
        );
        assert!(goals.iter().all(|g| g["met"].is_boolean()));
        // Each goal is in the report, with its verdict.
        for g in &r.goals {
            let verdict = if g.met { "[met]" } else { "[not met]" };
            assert!(md.contains(&format!("{verdict} {}", g.goal)), "{}", g.goal);
        }
        let stems: Vec<String> = crate::report::named_tables(r)
            .into_iter()
            .map(|(s, _)| s)
            .collect();
        for stem in [
            "recognition/oracle_group1_confusion",
            "recognition/oracle_group2_confusion",
            "recognition/oracle_by_length",
            "recognition/by_length",
            "recognition/pfa_default_model3_by_length",
            "recognition/pfa_default_model3_study",
        ] {
            assert!(stems.iter().any(|s| s == stem), "{stem}");
        }
    }

    #[test]
    fn pale_bars_only_where_the_thesis_printed_the_table() {
        let (r, md) = quick();
        let mut with_thesis = 0;
        for run in &r.cloning.runs {
            let title = format!("{}, {} encoding", run.memory, run.encoding);
            for (what, thesis) in [
                ("accuracy", run.thesis_accuracy),
                ("Monte Carlo distance", run.thesis_mc_distance),
            ] {
                let head = format!("*{what}, {title}");
                let Some(caption) = captions(md).into_iter().find(|c| c.starts_with(&head)) else {
                    continue;
                };
                assert_eq!(caption.contains("pale bars"), thesis.is_some(), "{caption}");
                with_thesis += usize::from(thesis.is_some());
            }
        }
        // Figure 7 for three models and Figure 8 for Model 1, each under two encodings.
        assert_eq!(with_thesis, 8);
        assert!(md.contains(
            "*Monte Carlo distance, model2, onehot encoding (the thesis printed no such table)*"
        ));
    }

    #[test]
    fn tie_counts_are_whole_numbers() {
        let (r, md) = quick();
        let table: Vec<&str> = md
            .lines()
            .skip_while(|l| !l.starts_with("| run | tied_traces |"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .collect();
        assert_eq!(table.len(), r.recognition.runs.len());
        for (line, run) in table.iter().zip(&r.recognition.runs) {
            assert!(line.ends_with(&format!("| {} |", run.ties)), "{line}");
            assert!(!line.contains(".000"), "{line}");
        }
    }

    #[test]
    fn expected_accuracy_is_explained_before_its_first_table() {
        let (_, md) = quick();
        let first_table = md.find("**Expected accuracy").unwrap();
        let explained = md
            .find("the expected accuracy under each figure is the exact mean")
            .unwrap();
        assert!(explained < first_table);
    }

    #[test]
    fn timings_have_the_report_phase_and_the_total() {
        let (_, md) = quick();
        let timings = &md[md.find("## Timings").unwrap()..];
        assert!(timings.contains("- report: 0.50 s"), "{timings}");
        assert!(
            timings.contains(
                " s (data + recognition + cloning + sensors + beyond + continuous + report)"
            ),
            "{timings}"
        );
    }

    #[test]
    fn walk_shuttle_is_captioned_with_its_reason() {
        let (_, md) = quick();
        let walk = captions(md)
            .into_iter()
            .find(|c| c.starts_with("*Walk on office"))
            .unwrap();
        assert!(walk.contains("shuttles between cells"), "{walk}");
        assert!(walk.contains("depends only on what it perceives"), "{walk}");
        // Random strategies do not shuttle.
        let rnd = captions(md)
            .into_iter()
            .find(|c| c.starts_with("*Rnd Walk on office"))
            .unwrap();
        assert!(!rnd.contains("shuttles"), "{rnd}");
    }

    #[test]
    fn shuttle_needs_a_long_two_cell_tail() {
        let (a, b, c) = (Pos::new(1, 1), Pos::new(1, 2), Pos::new(2, 2));
        let mut path = vec![c; 5];
        path.extend((0..30).map(|i| if i % 2 == 0 { a } else { b }));
        assert_eq!(shuttle(&path), Some(Shuttle { from: 5, a, b }));
        // Standing still is no shuttle; nor is a short tail.
        assert_eq!(shuttle(&[a; 40]), None);
        let mut short = vec![c; 100];
        short.extend([a, b, a, b]);
        assert_eq!(shuttle(&short), None);
    }

    #[test]
    fn the_beyond_section_runs_ctx_at_its_own_window() {
        let (r, md) = quick();
        let b = r.beyond.as_ref().unwrap();
        for run in &b.recognition.runs {
            assert_eq!(run.memory, b.settings.memory_for(run.kind), "{}", run.kind);
        }
        let ctx = b
            .recognition
            .runs
            .iter()
            .find(|r| r.kind == LearnerKind::Ctx);
        assert_eq!(ctx.unwrap().memory.to_string(), "k4j2");
        assert!(md.contains("every sequence learner at memory model3 (ctx at k4j2):"));
    }

    #[test]
    fn closest_reading_text_matches_the_study_table() {
        let (r, md) = quick();
        let study = &r.cloning.study;
        let t = Table::from(&study.pfa_reading);
        let line = md
            .lines()
            .find(|l| l.starts_with("Closest per table:"))
            .unwrap();
        for (c, col) in t.cols.iter().enumerate() {
            let column = t.column(c);
            let best = (0..column.len())
                .min_by(|&a, &b| column[a].total_cmp(&column[b]))
                .unwrap();
            assert!(line.contains(&format!("{col} {}", t.rows[best])), "{line}");
        }
        let best = study.best_reading.unwrap();
        assert!(
            line.contains(&format!(
                "Closest PFA reading overall: {best} (mean relative difference:"
            )),
            "{line}"
        );
        // The criterion is stated.
        assert!(line.contains("divided by the table"), "{line}");
    }
}
