//! `lfo experiment ...`: the thesis's experiments one at a time.

use crate::print;
use anyhow::Result;
use clap::{Args, Subcommand};
use lfo::experiment::{
    CloningSettings, Group, Protocol, RecognitionSettings, Trained, run_cloning, run_recognition,
};
use lfo::learn::{LearnerKind, LearnerSettings};
use lfo::report::Table;
use std::time::Instant;

#[derive(Subcommand)]
pub enum ExperimentCommand {
    /// Behaviour recognition (thesis Section 4.4): Figures 5 and 6 for each memory model.
    Recognition(RecognitionArgs),
    /// Behaviour cloning (thesis Section 4.5): Figure 7 (accuracy) and Figure 8 (Monte Carlo distance).
    Cloning(CloningArgs),
}

#[derive(Args)]
pub struct CloningArgs {
    #[command(flatten)]
    protocol: ProtocolArgs,
    /// Print every number as one JSON document instead of tables.
    #[arg(long)]
    json: bool,
}

/// The protocol options every experiment shares.
#[derive(Args)]
pub struct ProtocolArgs {
    /// Master seed: maps, traces and learners all derive their streams from it.
    #[arg(long, default_value_t = Protocol::default().seed)]
    pub seed: u64,
    /// Random maps of Testing Group 1 (distance matrices, cloning).
    #[arg(long, default_value_t = 3)]
    pub group1: usize,
    /// Random maps of Testing Group 2 (confusion matrices).
    #[arg(long, default_value_t = 100)]
    pub group2: usize,
    /// Observations per trace.
    #[arg(long, default_value_t = 1500)]
    pub steps: usize,
}

impl ProtocolArgs {
    pub fn protocol(&self) -> Result<Protocol> {
        let p = Protocol {
            seed: self.seed,
            group1: self.group1,
            group2: self.group2,
            steps: self.steps,
            ..Protocol::default()
        };
        p.validate()?;
        Ok(p)
    }
}

#[derive(Args)]
pub struct RecognitionArgs {
    #[command(flatten)]
    protocol: ProtocolArgs,
    /// Learners to recognise with, comma-separated (default: every learner whose models score
    /// traces).
    #[arg(long, value_delimiter = ',')]
    kind: Vec<String>,
    /// Print every number as one JSON document instead of tables.
    #[arg(long)]
    json: bool,
}

/// A learner by name; one whose models do not score traces is refused, naming those that do.
fn parse_kind(s: &str) -> Result<LearnerKind> {
    let k: LearnerKind = s.parse()?;
    if !k.scores_traces() {
        anyhow::bail!(
            "learner '{k}' does not score traces: expected one of {}",
            LearnerKind::sequence_learner_names()
        );
    }
    Ok(k)
}

pub fn run(cmd: ExperimentCommand) -> Result<()> {
    match cmd {
        ExperimentCommand::Recognition(a) => recognition(a),
        ExperimentCommand::Cloning(a) => cloning(a),
    }
}

fn cloning(a: CloningArgs) -> Result<()> {
    let start = Instant::now();
    let protocol = a.protocol.protocol()?;
    let training = protocol.training_set()?;
    let maps1 = protocol.test_maps(Group::One)?;
    let group1 = protocol.test_traces(Group::One, &maps1)?;
    let results = run_cloning(
        &Trained::default(),
        &CloningSettings::default(),
        &protocol,
        &training,
        &maps1,
        &group1,
    )?;
    if a.json {
        let doc = serde_json::json!({ "protocol": protocol, "cloning": results.report, "timings": results.timings });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    for run in &results.report.runs {
        let head = format!("{}, {} encoding", run.memory, run.encoding);
        if let Some(t) = &run.accuracy {
            let thesis = run.thesis_accuracy.map(|t| Table::from(&t.matrix()));
            println!(
                "{}",
                print::pair(
                    &Table::from(t),
                    thesis.as_ref(),
                    &format!("Figure 7, predictive accuracy, {head}"),
                    3
                )
            );
        }
        if let Some(t) = &run.mc_distance {
            let thesis = run.thesis_mc_distance.map(|t| Table::from(&t.matrix()));
            println!(
                "{}",
                print::pair(
                    &Table::from(t),
                    thesis.as_ref(),
                    &format!("Figure 8, Monte Carlo distance, {head}"),
                    3
                )
            );
        }
    }
    let study = &results.report.study;
    println!(
        "{}",
        print::table(
            &Table::from(&study.pfa_reading),
            "Mean |ours - thesis| of the PFA column under each reading",
            3
        )
    );
    println!(
        "{}",
        print::table(
            &Table::from(&study.encoding),
            "Mean |ours - thesis| of the classifiers under each encoding",
            3
        )
    );
    for (learner, s) in &results.timings.per_learner {
        println!("time, {learner}: {s:.3} s (summed over its jobs)");
    }
    eprintln!("cloning experiment: {:.2} s", start.elapsed().as_secs_f64());
    Ok(())
}

fn recognition(a: RecognitionArgs) -> Result<()> {
    let start = Instant::now();
    let protocol = a.protocol.protocol()?;
    let mut settings = RecognitionSettings::default();
    if !a.kind.is_empty() {
        settings.kinds = a
            .kind
            .iter()
            .map(|k| parse_kind(k))
            .collect::<Result<_>>()?;
    }
    let data = protocol.prepare()?;
    let results = run_recognition(
        &Trained::default(),
        &settings,
        &LearnerSettings::default(),
        &protocol,
        &data.training,
        &data.group1,
        &data.group2,
    )?;
    if a.json {
        let doc = serde_json::json!({ "protocol": protocol, "recognition": results });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    for run in &results.runs {
        let head = format!("{} {} ({})", run.kind.name(), run.memory, run.setting);
        let fig5 = run.thesis_distance().map(|t| t.matrix());
        let fig6 = run.thesis_confusion().map(|t| t.matrix());
        println!(
            "{}",
            print::pair(
                &Table::from(&run.distance),
                fig5.as_ref().map(Table::from).as_ref(),
                &format!("Figure 5, distance R, {head}"),
                3
            )
        );
        println!(
            "{}",
            print::pair(
                &Table::from(&run.confusion),
                fig6.as_ref().map(Table::from).as_ref(),
                &format!("Figure 6, confusion, {head}"),
                2
            )
        );
        let thesis_diag = fig6.as_ref().map_or(String::new(), |t| {
            format!(" (thesis: {:.3})", t.diagonal_mean())
        });
        println!(
            "mean of the confusion diagonal: {:.3}{thesis_diag}; tied traces: {}; mean |ours - thesis|: \
             Figure 5 {}, Figure 6 {}\n",
            run.confusion_diagonal,
            run.ties,
            fmt_opt(run.thesis_distance_mad),
            fmt_opt(run.thesis_confusion_mad)
        );
        println!(
            "{}",
            print::table(
                &Table::from(&run.online),
                &format!("Online recognition, {head}"),
                1
            )
        );
    }
    let oracle = &results.oracle.group2;
    println!(
        "{}",
        print::table(
            &Table::from(&oracle.confusion),
            "The oracle (the true strategies' exact likelihoods), Testing Group 2, ties split",
            2
        )
    );
    println!(
        "oracle: mean diagonal {:.3}; tied traces: {}",
        oracle.confusion_diagonal, oracle.ties
    );
    for s in &results.summary {
        println!(
            "{} at its best memory ({}): mean diagonal {:.3}, worst {} {:.3}, first 200 \
             observations {}",
            s.learner,
            s.memory,
            s.confusion_diagonal,
            s.worst_strategy,
            s.worst_diagonal,
            fmt_opt(s.first_200_diagonal)
        );
    }
    eprintln!(
        "recognition experiment: {:.2} s",
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("-".to_owned(), |v| format!("{v:.3}"))
}
