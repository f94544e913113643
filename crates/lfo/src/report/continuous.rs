//! The report's section on the continuous world: recognition, cloning and coverage with the disc
//! robot, and its strategies' paths beside their clones'.

use super::Table;
use super::document::{Block, Section};
use crate::error::Result;
use crate::experiment::ContinuousStudy;
use crate::report::plot::plane_figure;

/// The section's tables with a file stem for each (`continuous/recognition`), in a fixed order.
pub fn continuous_tables(c: &ContinuousStudy) -> Vec<(String, Table)> {
    vec![
        (
            "continuous/recognition".to_owned(),
            Table::from(&c.recognition),
        ),
        ("continuous/accuracy".to_owned(), Table::from(&c.accuracy)),
        (
            "continuous/mc_distance".to_owned(),
            Table::from(&c.mc_distance),
        ),
        ("continuous/coverage".to_owned(), Table::from(&c.coverage)),
    ]
}

pub fn continuous_section(c: &ContinuousStudy) -> Result<Section> {
    let s = &c.settings;
    let mut blocks = vec![Block::Paragraph(format!(
        "The thesis's first item of future work: a robot that rotates by several angles and whose \
         position is real (docs/continuous.md). A disc of radius {} cells moving {} cells forward \
         or rotating by {:?} degrees either way, on the protocol's maps, recording the sensor \
         `{}`; the continuous strategies {} act on its bumpers and rays. The protocol's training \
         maps and seeds; recognition on the first {} maps of Testing Group 2, cloning on Testing \
         Group 1; every learner at memory {}. The oracle column is the true strategies: their \
         exact likelihoods in recognition ({} traces tied, split equally), their expected \
         accuracy, a second run's Monte Carlo distance, their own coverage.",
        s.world.radius,
        s.world.step,
        s.world.angles,
        s.sensor,
        s.strategies,
        s.group2_maps,
        s.memory,
        c.oracle_ties,
    ))];
    let tables = [
        (
            &c.recognition,
            "Recognition: the share of each strategy's Testing Group 2 traces recognised as itself",
        ),
        (
            &c.accuracy,
            "Cloning: predictive accuracy on Testing Group 1 (the oracle: the strategy's expected \
             accuracy)",
        ),
        (
            &c.mc_distance,
            "Cloning: Monte Carlo distance of each clone's own run from the strategy's trace, over \
             the discrete perception and action pairs (lower is closer; the oracle: the strategy's \
             second run)",
        ),
        (
            &c.coverage,
            "Coverage: the share of the free floor the disc swept in the run's steps (the oracle \
             column: the strategy itself)",
        ),
    ];
    for (m, caption) in tables {
        blocks.push(Block::Table {
            table: Table::from(m),
            digits: 3,
            caption: caption.into(),
        });
    }
    if let (Some(map), Some(learner)) = (&c.figure_map, c.figure_learner) {
        for (k, own, clone) in &c.paths {
            let clone_label = format!("{learner} clone");
            let figure = plane_figure(
                map,
                &[(k.title(), own), (&clone_label, clone)],
                &format!(
                    "continuous {} and its {learner} clone on {}",
                    k.name(),
                    map.name()
                ),
            )?;
            blocks.push(Block::Figure {
                figure,
                caption: format!(
                    "{}'s path on Testing Group 1's first map and its {learner} clone's (the \
                     learner of best mean accuracy), over the same {} steps",
                    k.title(),
                    own.len()
                ),
            });
        }
    }
    Ok(Section {
        title: "The continuous world".into(),
        blocks,
    })
}
