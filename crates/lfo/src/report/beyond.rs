//! The report's section beyond the thesis: recognition on every registered strategy, segmentation
//! of switching agents, the Roomba's modes.

use super::Table;
use super::document::{Block, Section};
use crate::eval::BOUNDARY_TOLERANCE;
use crate::experiment::{BeyondResults, Key, LearnerColumn, SegmentationRow, StrategyMatrix, pct};

/// The section's tables with a file stem for each (`beyond/segmentation`), in a fixed order.
pub fn beyond_tables(b: &BeyondResults) -> Vec<(String, Table)> {
    let mut out = vec![
        ("beyond/recognition".to_owned(), recognition_table(b)),
        ("beyond/segmentation".to_owned(), segmentation_table(b)),
        (
            "beyond/oracle_confusion".to_owned(),
            Table::from(&b.recognition.oracle.group2.confusion),
        ),
    ];
    if let Some(run) = best_run(b) {
        out.push((
            format!("beyond/confusion_{}", run.kind.name()),
            Table::from(&run.confusion),
        ));
    }
    for r in frame_rows(b) {
        out.push((
            format!("beyond/segmentation_frames_{}", r.learner),
            Table::from(&r.long.frames),
        ));
    }
    out
}

/// The rows whose frames the report shows: the best learner's and the oracle's.
fn frame_rows(b: &BeyondResults) -> Vec<&SegmentationRow> {
    b.best_segmenter()
        .into_iter()
        .chain(b.oracle_segmenter())
        .collect()
}

/// The largest shares of a behaviour's steps given another's label, largest first (at most
/// `most`, each above 1%): `rnd_wall_follow as wall_follow 21%`.
fn largest_confusions(frames: &StrategyMatrix, most: usize) -> Vec<String> {
    let mut off: Vec<(f64, &str, &str)> = Vec::new();
    for (g, given) in frames.rows().iter().enumerate() {
        for (t, truth) in frames.cols().iter().enumerate() {
            let share = frames.cells()[g][t];
            if g != t && share > 0.01 {
                off.push((share, truth.name(), given.name()));
            }
        }
    }
    // Largest first; ties in the matrix's order, so the text is the same on every run.
    off.sort_by(|a, b| b.0.total_cmp(&a.0));
    off.into_iter()
        .take(most)
        .map(|(share, truth, given)| format!("{truth} as {given} {}", pct(share)))
        .collect()
}

/// Each learner's Group 2 mean diagonal and worst strategy, and the oracle's.
fn recognition_table(b: &BeyondResults) -> Table {
    let rec = &b.recognition;
    let mut rows: Vec<String> = rec
        .summary
        .iter()
        .map(|s| s.learner.name().to_owned())
        .collect();
    rows.push(LearnerColumn::Oracle.label());
    let cells: Vec<Vec<f64>> = rec
        .summary
        .iter()
        .map(|s| vec![s.confusion_diagonal, s.worst_diagonal])
        .chain(std::iter::once(vec![
            rec.oracle.group2.confusion_diagonal,
            f64::NAN,
        ]))
        .collect();
    Table {
        name: "beyond_recognition".into(),
        row_title: "learner".into(),
        rows,
        cols: vec!["mean diagonal".into(), "worst strategy's share".into()],
        cells,
    }
}

fn segmentation_table(b: &BeyondResults) -> Table {
    let cells = b
        .segmentation
        .iter()
        .map(|r| {
            vec![
                r.mixed.frame_accuracy,
                r.mixed.boundary_f1,
                r.long.frame_accuracy,
                r.long.boundary_f1,
                r.long.frame_accuracy_se,
                r.long.boundary_f1_se,
                r.roomba_frame_accuracy.unwrap_or(f64::NAN),
            ]
        })
        .collect();
    let (low, high) = b.settings.lengths;
    Table {
        name: "beyond_segmentation".into(),
        row_title: "learner".into(),
        rows: b.segmentation.iter().map(|r| r.learner.clone()).collect(),
        cols: vec![
            format!("frames {low}-{high}"),
            format!("boundary F1 {low}-{high}"),
            format!("frames {}-{high}", b.settings.long),
            format!("boundary F1 {}-{high}", b.settings.long),
            format!("s.e. frames {}-{high}", b.settings.long),
            format!("s.e. boundary F1 {}-{high}", b.settings.long),
            "Roomba modes, frames".into(),
        ],
        cells,
    }
}

/// The recognition run of the learner of highest mean diagonal.
fn best_run(b: &BeyondResults) -> Option<&crate::experiment::RecognitionRun> {
    let best = b.recognition.summary.iter().reduce(|best, s| {
        // The first among equals, as the goals name the best learner.
        if s.confusion_diagonal > best.confusion_diagonal {
            s
        } else {
            best
        }
    })?;
    b.recognition.runs.iter().find(|r| r.kind == best.learner)
}

/// The learners of the section's own memories, as the report says it: ` (ctx at k4j2)`, or
/// nothing when every learner runs at `memory`.
fn own_memories(s: &crate::experiment::BeyondSettings) -> String {
    let own: Vec<String> = s
        .memory_of
        .iter()
        .filter(|&(_, &m)| m != s.memory)
        .map(|(k, m)| format!("{k} at {m}"))
        .collect();
    if own.is_empty() {
        String::new()
    } else {
        format!(" ({})", own.join(", "))
    }
}

pub fn beyond_section(b: &BeyondResults) -> Section {
    let s = &b.settings;
    let names: Vec<&str> = s.strategies.iter().map(|k| k.name()).collect();
    let behaviours: Vec<&str> = s.behaviours.iter().map(|k| k.name()).collect();
    let mut blocks = vec![Block::Paragraph(format!(
        "The thesis's future work: the Roomba's own behaviours (docs/strategies.md: the spiral, the \
         wall follower, their random twins, the mode-switching `roomba`, and `drift`, whose turns \
         grow random with time) beside the thesis's six, recognised by the thesis's protocol (its \
         training maps, Testing Group 2), every sequence learner at memory {}{}: {}.",
        s.memory,
        own_memories(s),
        names.join(", ")
    ))];
    blocks.push(Block::Table {
        table: recognition_table(b),
        digits: 3,
        caption: "Recognition on every registered strategy: Testing Group 2 mean diagonal".into(),
    });
    if let Some(run) = best_run(b) {
        blocks.push(Block::Table {
            table: Table::from(&run.confusion),
            digits: 2,
            caption: format!(
                "{}'s confusion on Testing Group 2 (columns: true strategy; rows: answer)",
                run.kind
            ),
        });
    }
    blocks.push(Block::Table {
        table: Table::from(&b.recognition.oracle.group2.confusion),
        digits: 2,
        caption:
            "The oracle's confusion on Testing Group 2 (the true strategies' exact likelihoods)"
                .into(),
    });
    blocks.push(Block::Paragraph(format!(
        "Segmentation (`lfo segment`): {} traces per condition, each on its own random map, a \
         schedule of {} to {} segments drawn from {} (never the same twice in a row), segment \
         lengths {} to {} steps, and a second condition with lengths from {}. Every behaviour has \
         followed the whole trace, so a segment starts from the state the trace put its strategy \
         in. A hidden Markov model over the behaviours (switch probability {:?}, emission floor \
         {}) labels each step{}; frame accuracy is the share of steps labelled right, boundary F1 \
         counts a found boundary within {BOUNDARY_TOLERANCE} steps of a true one. The oracle \
         segments with the true strategies' exact probabilities. The last column: the Roomba's \
         Testing Group 2 traces segmented by the models of spiral, wall_follow and rnd_crash, \
         scored against its modes (the bump step belongs to wall following). The oracle is not \
         exact there: the Roomba's wall following starts at the bump, the registered follower's \
         state is the one the whole trace gave it.",
        s.traces,
        s.segments.0,
        s.segments.1,
        behaviours.join(", "),
        s.lengths.0,
        s.lengths.1,
        s.long,
        s.segment.switch,
        s.segment.floor,
        s.shortest_segments()
            .map(|(mixed, long, roomba)| {
                let roomba = if roomba > 1 {
                    format!("{roomba} steps")
                } else {
                    "no minimum".to_owned()
                };
                format!(
                    ", segments of at least {mixed} steps in the first condition and {long} in \
                     the second, {roomba} for the Roomba's modes (the likeliest labelling whose \
                     segments last that long, the last one free to be cut by the trace's end)"
                )
            })
            .unwrap_or_default(),
    )));
    blocks.push(Block::Table {
        table: segmentation_table(b),
        digits: 3,
        caption:
            "Segmentation: mean frame accuracy and boundary F1 per learner (memory as above); \
                  s.e.: the standard error of the mean over the condition's traces"
                .into(),
    });
    let rows = frame_rows(b);
    if !rows.is_empty() {
        let said: Vec<String> = rows
            .iter()
            .map(|r| {
                let largest = largest_confusions(&r.long.frames, 4);
                if largest.is_empty() {
                    format!("{}: none above 1%", r.learner)
                } else {
                    format!("{}: {}", r.learner, largest.join(", "))
                }
            })
            .collect();
        blocks.push(Block::Paragraph(format!(
            "Which behaviour is taken for which, on the segments of {} steps or more: the share of \
             each true behaviour's steps given each label, pooled over the traces, for the best \
             learner and the oracle. The largest confusions (true behaviour as label): {}.",
            s.long,
            said.join("; ")
        )));
        for r in rows {
            blocks.push(Block::Table {
                table: Table::from(&r.long.frames),
                digits: 2,
                caption: format!(
                    "{}'s segmentation frames, segments of {} steps or more (columns: true \
                     behaviour; rows: label given)",
                    r.learner, s.long
                ),
            });
        }
    }
    Section {
        title: "Beyond the thesis: the Roomba's behaviours and segmentation".into(),
        blocks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::StrategyKind;

    #[test]
    fn largest_confusions_are_named_largest_first() {
        let (w, c, z) = (
            StrategyKind::WALK,
            StrategyKind::CRASH,
            StrategyKind::ZIGZAG,
        );
        // Columns are the true behaviours: walk 0.7 right, 0.3 as crash; crash 0.9 right, 0.1
        // as zigzag; zigzag 0.995 right, 0.005 as walk (under 1%: left out).
        let share = |given: StrategyKind, truth: StrategyKind| match (given, truth) {
            (g, t) if g == t => [0.7, 0.9, 0.995][[w, c, z].iter().position(|&k| k == t).unwrap()],
            (g, t) if g == c && t == w => 0.3,
            (g, t) if g == z && t == c => 0.1,
            (g, t) if g == w && t == z => 0.005,
            _ => 0.0,
        };
        let m = StrategyMatrix::from_fn("f", "labelled_as", vec![w, c, z], vec![w, c, z], share);
        assert_eq!(
            largest_confusions(&m, 4),
            ["walk as crash 30%", "crash as zigzag 10%"]
        );
        assert_eq!(largest_confusions(&m, 1), ["walk as crash 30%"]);
    }
}
