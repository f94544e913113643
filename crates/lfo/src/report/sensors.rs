//! The sensor study's part of the report: recognition and predictive accuracy per sensor, the
//! share of each twin's traces taken for its twin, and accuracy against training observations.

use super::Table;
use super::document::{Block, Section};
use super::plot::line_figure;
use crate::error::Result;
use crate::experiment::{Key, LearnerColumn, SensorStudy};
use crate::world::Sensor;

/// The study's tables with a file stem for each (`sensors/recognition`), in a fixed order.
pub fn sensor_tables(s: &SensorStudy) -> Vec<(String, Table)> {
    let mut out = vec![
        (
            "sensors/recognition".to_owned(),
            Table::from(&s.recognition),
        ),
        ("sensors/accuracy".to_owned(), Table::from(&s.accuracy)),
    ];
    for m in &s.twin_mistaken {
        out.push((format!("sensors/{}", m.name()), Table::from(m)));
    }
    for (kind, m) in &s.accuracy_by_size {
        out.push((format!("sensors/accuracy_by_size_{kind}"), Table::from(m)));
    }
    out
}

/// One sentence per recogniser: the sensor it recognises best with, against the bumper.
fn answer(s: &SensorStudy) -> String {
    let m = &s.recognition;
    let mut parts = Vec::new();
    for &c in m.cols() {
        if c == LearnerColumn::Oracle {
            continue;
        }
        let Some(bits4) = m.get(Sensor::Bits4, c) else {
            continue;
        };
        let best = m
            .rows()
            .iter()
            .filter_map(|&r| Some((r, m.get(r, c)?)))
            .filter(|(_, v)| !v.is_nan())
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((sensor, v)) = best {
            parts.push(format!(
                "{}: best with {sensor} ({v:.3}, bits4 {bits4:.3})",
                c.label()
            ));
        }
    }
    if parts.is_empty() {
        "No recogniser ran (`sensors.learners` has none whose models score traces).".to_owned()
    } else {
        format!(
            "Recognition mean diagonal by learner: {}.",
            parts.join("; ")
        )
    }
}

/// The report's section on the sensor study.
pub fn sensors_section(s: &SensorStudy) -> Result<Section> {
    let mut blocks = vec![Block::Paragraph(format!(
        "The thesis's recognition and cloning protocols with each built-in sensor, memory {}: `bits4` \
         (the thesis's bumper), `ring8` (the neighbours and the diagonals), `range3` (per direction, the \
         distance to the nearest obstacle: 1, 2-3, 4+). The strategies act on their bumper whatever the \
         sensor, so every sensor records the same runs and only what the traces show differs; the \
         oracle (the true strategies) is the same for every sensor. Does a richer sensor tell the twins \
         apart, and at what cost in data? {}",
        s.settings.memory,
        answer(s)
    ))];
    blocks.push(Block::Table {
        table: Table::from(&s.recognition),
        digits: 3,
        caption: format!(
            "Recognition mean diagonal on Testing Group 2 per sensor ({} training observations per \
             strategy)",
            s.recognition_size
        ),
    });
    for (m, c) in s.twin_mistaken.iter().zip(s.recognition.cols()) {
        blocks.push(Block::Table {
            table: Table::from(m),
            digits: 3,
            caption: format!(
                "Share of each strategy's Group 2 traces taken for its twin, {}",
                c.label()
            ),
        });
    }
    blocks.push(Block::Table {
        table: Table::from(&s.accuracy),
        digits: 3,
        caption: format!(
            "Predictive accuracy on Testing Group 1 per sensor, mean over strategies ({} training \
             observations per strategy)",
            s.recognition_size
        ),
    });
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (kind, m) in &s.accuracy_by_size {
        for (r, &sensor) in m.rows().iter().enumerate() {
            let points = m
                .cols()
                .iter()
                .zip(&m.cells()[r])
                .map(|(&n, &v)| (n as f64, v))
                .filter(|(_, v)| v.is_finite())
                .collect();
            series.push((format!("{kind} {sensor}"), points));
        }
    }
    if let (Some((_, first)), Some(oracle)) = (
        s.accuracy_by_size.first(),
        s.accuracy
            .rows()
            .first()
            .and_then(|&r| s.accuracy.get(r, LearnerColumn::Oracle)),
    ) {
        let points = first.cols().iter().map(|&n| (n as f64, oracle)).collect();
        series.push(("oracle".to_owned(), points));
    }
    if !series.is_empty() {
        blocks.push(Block::Figure {
            figure: line_figure(
                &series,
                "Predictive accuracy against training observations",
                "training observations per strategy",
                "accuracy",
            )?
            .with_name("sensors_accuracy_by_size"),
            caption: "Predictive accuracy (mean over strategies, Testing Group 1) against the \
                      training observations per strategy, per learner and sensor"
                .to_owned(),
        });
    }
    for (kind, m) in &s.accuracy_by_size {
        blocks.push(Block::Table {
            table: Table::from(m),
            digits: 3,
            caption: format!("Predictive accuracy of {kind} by training observations"),
        });
    }
    Ok(Section {
        title: "Sensor study: what a richer sensor buys".to_owned(),
        blocks,
    })
}
