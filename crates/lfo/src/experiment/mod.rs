//! The thesis's experiments (Section 4) as protocols over the layers before: build the training and
//! test sets, train, evaluate, and return typed results (matrices indexed by strategy, learner,
//! reading...) beside the thesis's; the report and the CLI render them as tables.

mod beyond;
mod check;
mod cloning;
mod continuous;
mod findings;
mod goals;
mod length;
mod matrix;
mod oracle;
mod protocol;
mod recognition;
mod reproduce;
mod sensors;
mod thesis;
mod trained;

pub use beyond::{BeyondResults, BeyondSettings, SegmentationRow, SegmentationScores, run_beyond};
pub use cloning::{
    CloningReport, CloningResults, CloningRun, CloningSettings, CloningStudy, CloningTimings,
    relative_means, run_cloning,
};
pub use continuous::{
    ContinuousSettings, ContinuousStudy, StrategyOrMean, coverage, run_continuous,
};
pub use findings::{Finding, Verdict, findings, pct};
pub use goals::{
    ACCURACY_GAP, GoalCheck, MC_EXCESS, RECOGNITION_MEAN, RECOGNITION_WORST, SHORT_TRACE_MEAN,
    goals,
};
pub use length::{
    LENGTHS, LearnerSummary, SHORT_TRACE, best_run, first_200, first_observations, length_table,
    summaries,
};
pub use matrix::{
    Key, LearnerColumn, LearnerMatrix, Matrix, StrategyMatrix, StrategyRow, mean_abs_difference,
};
pub use oracle::{OracleConfusion, OracleRecognition};
pub use protocol::{Group, Protocol, ProtocolData, TestTrace, quick};
pub use recognition::{
    ModelStudy, OnlineStat, RecognitionResults, RecognitionRun, RecognitionSetting,
    RecognitionSettings, run_recognition, train_recognisers,
};
pub use reproduce::{Progress, ReproduceConfig, ReproduceResults, Silent, Timings, reproduce};
pub use sensors::{SensorSettings, SensorStudy, run_sensor_study};
pub use thesis::{CloningThesis, RecognitionThesis, ThesisFigure, ThesisTable};
pub use trained::Trained;
