//! Tables of the hidden-state experiments that are not one result matrix: the study table (what
//! each learner learned per strategy) and the oracle beside a learner.

use super::Table;
use crate::experiment::{ModelStudy, RecognitionRun};

/// What each strategy's model learned in one run: rows `strategy (shape)`, columns the number of
/// hidden states (blank without), the held-out log-likelihood per observation of the strategy's own
/// Group 1 traces, the same under its twin's model, and the margin between them (positive: its own
/// model explains them better, so the twins can be told apart). `None` for a run without a study.
pub fn study_table(run: &RecognitionRun) -> Option<Table> {
    let study = run.study.as_ref()?;
    let label = |s: &ModelStudy| match &s.twin {
        Some(t) => format!("{} ({}; twin {t})", s.strategy, s.shape),
        None => format!("{} ({})", s.strategy, s.shape),
    };
    Some(Table {
        name: format!("study_{}_{}", run.kind, run.memory),
        row_title: "strategy".into(),
        rows: study.iter().map(label).collect(),
        cols: [
            "states",
            "log_likelihood",
            "twin_model_log_likelihood",
            "margin",
        ]
        .map(String::from)
        .to_vec(),
        cells: study
            .iter()
            .map(|s| {
                let twin = s.twin_model_log_likelihood.unwrap_or(f64::NAN);
                vec![
                    s.states.map_or(f64::NAN, |n| n as f64),
                    s.held_out_log_likelihood,
                    twin,
                    s.held_out_log_likelihood - twin,
                ]
            })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{MemoryModel, StrategyKind};
    use crate::eval::DistanceSetting;
    use crate::experiment::{Matrix, OnlineStat, RecognitionSetting};
    use crate::learn::LearnerKind;

    #[test]
    fn the_study_table_has_a_row_per_strategy_and_the_margin() {
        let all = StrategyKind::thesis().to_vec();
        let study = vec![
            ModelStudy {
                strategy: StrategyKind::ZIGZAG,
                states: Some(4),
                shape: "k=1 j=1".into(),
                held_out_log_likelihood: -0.1,
                twin: Some(StrategyKind::RND_ZIGZAG),
                twin_model_log_likelihood: Some(-0.6),
                diagram: None,
            },
            ModelStudy {
                strategy: StrategyKind::WALK,
                states: None,
                shape: "k=2 j=0".into(),
                held_out_log_likelihood: -0.0,
                twin: None,
                twin_model_log_likelihood: None,
                diagram: None,
            },
        ];
        let run = RecognitionRun {
            kind: LearnerKind::Transducer,
            memory: MemoryModel::MODEL3,
            setting: RecognitionSetting::Default,
            distance_setting: DistanceSetting::default(),
            alphabet: 5,
            distance: Matrix::zeros("d", "automaton", all.clone(), all.clone()),
            confusion: Matrix::zeros("c", "classified_as", all.clone(), all.clone()),
            confusion_diagonal: 0.0,
            ties: 0,
            online: Matrix::zeros("o", "strategy", all.clone(), OnlineStat::ALL.to_vec()),
            online_curve: Matrix::zeros("o", "strategy", all, vec![10]),
            thesis_distance_mad: None,
            thesis_confusion_mad: None,
            by_length: None,
            study: Some(study),
        };
        let t = study_table(&run).unwrap();
        assert_eq!(t.name, "study_transducer_model3");
        assert_eq!(t.rows[0], "zigzag (k=1 j=1; twin rnd_zigzag)");
        assert_eq!(t.rows[1], "walk (k=2 j=0)");
        assert_eq!(t.cells[0][0], 4.0);
        assert!((t.cells[0][3] - 0.5).abs() < 1e-12);
        assert!(t.cells[1][0].is_nan() && t.cells[1][3].is_nan());
        let none = RecognitionRun { study: None, ..run };
        assert!(study_table(&none).is_none());
    }
}
