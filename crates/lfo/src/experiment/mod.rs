//! The thesis's experiments (Section 4) as protocols over the layers before: build the training and
//! test sets, train, evaluate, and return tables beside the thesis's.

mod cloning;
mod protocol;
mod recognition;
mod reproduce;
mod table;
mod thesis;

pub use cloning::{
    CloningReport, CloningResults, CloningRun, CloningSettings, CloningStudy, CloningTimings,
    run_cloning,
};
pub use protocol::{Group, Protocol, ProtocolData, TestTrace, quick};
pub use recognition::{
    AutomatonKind, RecognitionResults, RecognitionRun, RecognitionSettings, mean_abs_difference,
    run_recognition, train_automata,
};
pub use reproduce::{
    Finding, Progress, ReproduceConfig, ReproduceResults, Silent, Timings, findings, named_tables,
    reproduce, write_results,
};
pub use table::Table;
pub use thesis::thesis_table;
