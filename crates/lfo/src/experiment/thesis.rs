//! The thesis's result tables (Figures 5-8), transcribed by hand into CSV (`crates/lfo/data/thesis/`,
//! see its README for what the thesis leaves open), compiled in so that ours print beside them.

use super::Table;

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

/// The thesis's table of that name (e.g. `fig5_distance_model2`), if it printed one.
pub fn thesis_table(name: &str) -> Option<Table> {
    FIGURES.iter().find(|(n, _)| *n == name).map(|(n, text)| {
        Table::from_csv(n, text).expect("the transcribed figures are checked by a test")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_figure_parses_with_the_six_strategies() {
        for (name, _) in FIGURES {
            let t = thesis_table(name).unwrap();
            for s in [
                "walk",
                "rnd_walk",
                "crash",
                "rnd_crash",
                "zigzag",
                "rnd_zigzag",
            ] {
                assert!(t.row_index(s).is_some(), "{name} lacks row {s}");
            }
        }
        let f5 = thesis_table("fig5_distance_model1").unwrap();
        assert_eq!(f5.get("walk", "walk"), Some(8.8447));
        assert_eq!(
            thesis_table("fig7_accuracy_model3")
                .unwrap()
                .get("rnd_crash", "pfa"),
            Some(0.952)
        );
        assert!(thesis_table("fig9").is_none());
    }
}
