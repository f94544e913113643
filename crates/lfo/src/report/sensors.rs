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

/// Each learner's values by sensor and the sensor it does best with: `pfa bits4 0.675, ring8
/// 0.587 (best bits4)`.
fn by_sensor(m: &crate::experiment::Matrix<Sensor, LearnerColumn>) -> Vec<String> {
    let mut parts = Vec::new();
    for &c in m.cols() {
        if c == LearnerColumn::Oracle {
            continue;
        }
        let values: Vec<(Sensor, f64)> = m
            .rows()
            .iter()
            .filter_map(|&r| Some((r, m.get(r, c)?)))
            .filter(|(_, v)| !v.is_nan())
            .collect();
        let Some(&(best, _)) = values.iter().max_by(|a, b| a.1.total_cmp(&b.1)) else {
            continue;
        };
        let listed: Vec<String> = values.iter().map(|(r, v)| format!("{r} {v:.3}")).collect();
        parts.push(format!("{} {} (best {best})", c.label(), listed.join(", ")));
    }
    parts
}

/// The study's answer, from its numbers: recognition and accuracy per sensor, and what more data
/// gives each sensor (the mean gain of the learners from the smallest training set to the largest).
fn answer(s: &SensorStudy) -> String {
    let mut out = Vec::new();
    let recognition = by_sensor(&s.recognition);
    if recognition.is_empty() {
        out.push(
            "No recogniser ran (`sensors.learners` has none whose models score traces).".into(),
        );
    } else {
        out.push(format!(
            "Recognition mean diagonal: {}.",
            recognition.join("; ")
        ));
    }
    let accuracy = by_sensor(&s.accuracy);
    if !accuracy.is_empty() {
        out.push(format!("Predictive accuracy: {}.", accuracy.join("; ")));
    }
    let mut gains = Vec::new();
    for &sensor in &s.settings.sensors {
        let per_learner: Vec<f64> = s
            .accuracy_by_size
            .iter()
            .filter_map(|(_, m)| {
                let (first, last) = (*m.cols().first()?, *m.cols().last()?);
                Some(m.get(sensor, last)? - m.get(sensor, first)?)
            })
            .filter(|g| g.is_finite())
            .collect();
        if !per_learner.is_empty() {
            let mean = per_learner.iter().sum::<f64>() / per_learner.len() as f64;
            gains.push(format!("{sensor} {mean:+.3}"));
        }
    }
    if let (Some(first), Some(last)) = (s.settings.sizes.first(), s.settings.sizes.last())
        && !gains.is_empty()
        && first != last
    {
        out.push(format!(
            "The cost in data: from {first} to {last} training observations per strategy the \
             learners' accuracy gains, on average, {} (a richer sensor has more contexts to fill).",
            gains.join(", ")
        ));
    }
    out.join(" ")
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::{Matrix, SensorSettings};
    use crate::learn::LearnerKind;

    #[test]
    fn the_answer_reads_the_numbers() {
        let sensors = vec![Sensor::Bits4, Sensor::Ring8];
        let cols = vec![
            LearnerColumn::Learner(LearnerKind::Pfa),
            LearnerColumn::Oracle,
        ];
        let value = |r: Sensor, c: LearnerColumn| match (r, c) {
            (_, LearnerColumn::Oracle) => 0.9,
            (Sensor::Bits4, _) => 0.5,
            _ => 0.625,
        };
        let m = Matrix::from_fn("m", "sensor", sensors.clone(), cols, value);
        // pfa gains 0.1 on bits4 and 0.3 on ring8 from 1500 to 36000 observations.
        let curve = Matrix::from_fn(
            "c",
            "sensor",
            sensors.clone(),
            vec![1500, 36000],
            |r, n| match (r, n) {
                (Sensor::Bits4, 1500) => 0.4,
                (Sensor::Bits4, _) => 0.5,
                (_, 1500) => 0.3,
                _ => 0.6,
            },
        );
        let study = SensorStudy {
            settings: SensorSettings {
                sensors,
                learners: vec![LearnerKind::Pfa],
                sizes: vec![1500, 36000],
                ..SensorSettings::default()
            },
            recognition_size: 9000,
            recognition: m.clone(),
            twin_mistaken: Vec::new(),
            accuracy: m,
            accuracy_by_size: vec![(LearnerKind::Pfa, curve)],
        };
        let a = answer(&study);
        assert!(
            a.starts_with(
                "Recognition mean diagonal: pfa bits4 0.500, ring8 0.625 (best ring8). \
                 Predictive accuracy: pfa bits4 0.500, ring8 0.625 (best ring8)."
            ),
            "{a}"
        );
        assert!(a.contains("on average, bits4 +0.100, ring8 +0.300"), "{a}");
    }
}
