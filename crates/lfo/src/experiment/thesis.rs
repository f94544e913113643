//! The thesis's result tables (Figures 5-8), transcribed by hand into CSV (`crates/lfo/data/thesis/`,
//! see its README for what the thesis leaves open), compiled in so that ours print beside them.

use super::matrix::{Key, LearnerColumn, Matrix, StrategyRow};
use crate::agents::{MemoryModel, StrategyKind};
use serde::{Serialize, Serializer};
use std::fmt;
use std::marker::PhantomData;
use std::str::FromStr;

const FIGURES: [(&str, &str); 10] = [
    (
        "fig5_distance_model1",
        include_str!("../../data/thesis/fig5_distance_model1.csv"),
    ),
    (
        "fig5_distance_model2",
        include_str!("../../data/thesis/fig5_distance_model2.csv"),
    ),
    (
        "fig5_distance_model3",
        include_str!("../../data/thesis/fig5_distance_model3.csv"),
    ),
    (
        "fig6_confusion_model1",
        include_str!("../../data/thesis/fig6_confusion_model1.csv"),
    ),
    (
        "fig6_confusion_model2",
        include_str!("../../data/thesis/fig6_confusion_model2.csv"),
    ),
    (
        "fig6_confusion_model3",
        include_str!("../../data/thesis/fig6_confusion_model3.csv"),
    ),
    (
        "fig7_accuracy_model1",
        include_str!("../../data/thesis/fig7_accuracy_model1.csv"),
    ),
    (
        "fig7_accuracy_model2",
        include_str!("../../data/thesis/fig7_accuracy_model2.csv"),
    ),
    (
        "fig7_accuracy_model3",
        include_str!("../../data/thesis/fig7_accuracy_model3.csv"),
    ),
    (
        "fig8_mc_distance_model1",
        include_str!("../../data/thesis/fig8_mc_distance_model1.csv"),
    ),
];

/// What a figure of the thesis tabulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThesisFigure {
    /// Figure 5: mean distance R, automaton x true strategy.
    Distance,
    /// Figure 6: confusion matrix, recognised x true strategy.
    Confusion,
    /// Figure 7: predictive accuracy, strategy x learner.
    Accuracy,
    /// Figure 8: Monte Carlo distance, strategy x learner.
    McDistance,
}

impl ThesisFigure {
    fn stem(self) -> &'static str {
        match self {
            ThesisFigure::Distance => "fig5_distance",
            ThesisFigure::Confusion => "fig6_confusion",
            ThesisFigure::Accuracy => "fig7_accuracy",
            ThesisFigure::McDistance => "fig8_mc_distance",
        }
    }
}

/// A table the thesis printed: one of its figures for one of its memory models, with the keys of
/// its rows and columns. Only tables it printed can be made (see [`ThesisTable::recognition`] and
/// [`ThesisTable::cloning`]); in `results.json` a table is its name (`fig7_accuracy_model1`).
pub struct ThesisTable<R, C> {
    figure: ThesisFigure,
    memory: MemoryModel,
    text: &'static str,
    keys: PhantomData<fn() -> (R, C)>,
}

/// Figures 5 and 6.
pub type RecognitionThesis = ThesisTable<StrategyKind, StrategyKind>;
/// Figures 7 and 8.
pub type CloningThesis = ThesisTable<StrategyRow, LearnerColumn>;

impl<R, C> Clone for ThesisTable<R, C> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<R, C> Copy for ThesisTable<R, C> {}
impl<R, C> PartialEq for ThesisTable<R, C> {
    fn eq(&self, other: &Self) -> bool {
        self.figure == other.figure && self.memory == other.memory
    }
}
impl<R, C> fmt::Debug for ThesisTable<R, C> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}
impl<R, C> Key for ThesisTable<R, C> {
    fn label(&self) -> String {
        self.name()
    }
}
impl<R, C> Serialize for ThesisTable<R, C> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&self.name())
    }
}

impl<R, C> ThesisTable<R, C> {
    fn printed(figure: ThesisFigure, memory: MemoryModel) -> Option<Self> {
        let name = format!("{}_model{}", figure.stem(), memory.thesis_number()?);
        FIGURES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|&(_, text)| ThesisTable {
                figure,
                memory,
                text,
                keys: PhantomData,
            })
    }

    /// `fig5_distance_model2`, as the CSV file is named.
    pub fn name(&self) -> String {
        format!(
            "{}_model{}",
            self.figure.stem(),
            self.memory.thesis_number().expect("a thesis model")
        )
    }

    pub fn figure(&self) -> ThesisFigure {
        self.figure
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }
}

impl<R: Key + FromStr, C: Key + FromStr> ThesisTable<R, C> {
    /// The printed numbers.
    pub fn matrix(&self) -> Matrix<R, C> {
        Matrix::from_csv(&self.name(), self.text)
            .expect("the transcribed figures are checked by a test")
    }
}

impl RecognitionThesis {
    /// Figure 5 or 6 for a memory model, if the thesis printed it.
    ///
    /// # Panics
    /// If `figure` is a cloning figure.
    pub fn recognition(figure: ThesisFigure, memory: MemoryModel) -> Option<Self> {
        assert!(matches!(
            figure,
            ThesisFigure::Distance | ThesisFigure::Confusion
        ));
        Self::printed(figure, memory)
    }
}

impl CloningThesis {
    /// Figure 7 or 8 for a memory model, if the thesis printed it.
    ///
    /// # Panics
    /// If `figure` is a recognition figure.
    pub fn cloning(figure: ThesisFigure, memory: MemoryModel) -> Option<Self> {
        assert!(matches!(
            figure,
            ThesisFigure::Accuracy | ThesisFigure::McDistance
        ));
        Self::printed(figure, memory)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_figure_parses_with_the_six_strategies() {
        let mut parsed = 0;
        for memory in MemoryModel::THESIS {
            for figure in [ThesisFigure::Distance, ThesisFigure::Confusion] {
                let t = RecognitionThesis::recognition(figure, memory).unwrap();
                assert_eq!(t.matrix().rows(), StrategyKind::thesis(), "{t:?}");
                parsed += 1;
            }
            for figure in [ThesisFigure::Accuracy, ThesisFigure::McDistance] {
                if let Some(t) = CloningThesis::cloning(figure, memory) {
                    let m = t.matrix();
                    for &k in StrategyKind::thesis() {
                        assert!(m.row_index(StrategyRow::Strategy(k)).is_some(), "{t:?} {k}");
                    }
                    parsed += 1;
                }
            }
        }
        assert_eq!(parsed, FIGURES.len());
        let f5 = RecognitionThesis::recognition(ThesisFigure::Distance, MemoryModel::MODEL1)
            .unwrap()
            .matrix();
        assert_eq!(f5.get(StrategyKind::WALK, StrategyKind::WALK), Some(8.8447));
        let f7 = CloningThesis::cloning(ThesisFigure::Accuracy, MemoryModel::MODEL3).unwrap();
        assert_eq!(f7.name(), "fig7_accuracy_model3");
        assert_eq!(
            f7.matrix().get(
                StrategyRow::Strategy(StrategyKind::RND_CRASH),
                LearnerColumn::Learner(crate::learn::LearnerKind::Pfa)
            ),
            Some(0.952)
        );
        assert!(CloningThesis::cloning(ThesisFigure::McDistance, MemoryModel::MODEL2).is_none());
        assert_eq!(
            serde_json::to_string(&f7).unwrap(),
            "\"fig7_accuracy_model3\""
        );
    }
}
