//! Evaluation: behaviour recognition by likelihood (thesis Section 3.2.1) and the two cloning metrics,
//! predictive accuracy and Monte Carlo distance (Section 3.2.2), with the oracle bounds that tell how
//! far from perfect each number is.

mod cloning;
mod recognition;
mod segment;

pub use cloning::{Accuracy, follow_log_probs, mc_distance, predictive_accuracy};
pub use recognition::{
    DistanceSetting, Divisor, LogBase, OnlineReading, OnlineRecognition, Recognition, distance,
    for_each_posterior, online_recognition, recognize, recognize_online,
};
pub use segment::{
    ADAPT_ROUNDS, BOUNDARY_TOLERANCE, Segment, SegmentSettings, Segmentation, Switch, boundary_f1,
    frame_accuracy, label_runs, segment, segment_emissions, true_segments,
};
