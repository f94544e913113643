//! The thesis's experiments (Section 4) as protocols over the layers before: build the training and
//! test sets, train, evaluate, and return typed results (matrices indexed by strategy, learner,
//! reading...) beside the thesis's; the report and the CLI render them as tables.

mod check;
mod cloning;
mod findings;
mod matrix;
mod protocol;
mod recognition;
mod reproduce;
mod thesis;

pub use cloning::{
    CloningReport, CloningResults, CloningRun, CloningSettings, CloningStudy, CloningTimings,
    relative_means, run_cloning,
};
pub use findings::{Finding, Verdict, findings};
pub use matrix::{
    Key, LearnerColumn, LearnerMatrix, Matrix, StrategyMatrix, StrategyRow, mean_abs_difference,
};
pub use protocol::{Group, Protocol, ProtocolData, TestTrace, quick};
pub use recognition::{
    AutomatonKind, OnlineStat, RecognitionResults, RecognitionRun, RecognitionSetting,
    RecognitionSettings, run_recognition, train_automata,
};
pub use reproduce::{Progress, ReproduceConfig, ReproduceResults, Silent, Timings, reproduce};
pub use thesis::{CloningThesis, RecognitionThesis, ThesisFigure, ThesisTable};
