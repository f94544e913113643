//! Recording in the continuous world, and checking a continuous trace against its map.

use super::{Observation, Trace, TraceMeta};
use crate::agents::Strategy;
use crate::error::{Error, Result};
use crate::world::plane::{Bump, Plane, PlaneSensor, Pose};
use std::sync::Arc;

/// Which sensor an agent acts on, and which one the trace records. The built-in continuous
/// strategies act on `bump,rays` whatever the recording sensor; a clone acts on the sensor of the
/// schema it was trained on.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlaneSensing {
    pub acts_on: PlaneSensor,
    pub records: PlaneSensor,
}

impl PlaneSensing {
    /// The agent acts on and the trace records the same sensor.
    pub fn same(sensor: PlaneSensor) -> PlaneSensing {
        PlaneSensing {
            acts_on: sensor.clone(),
            records: sensor,
        }
    }
}

/// Runs `agent` in the continuous world for `steps` steps from `start` (the map's start, heading
/// right, when `None`), after resetting it with `seed`; the trace has the recording sensor's
/// schema and every step's pose.
pub fn record_plane<S: Strategy + ?Sized>(
    plane: &Plane<'_>,
    agent: &mut S,
    sensing: &PlaneSensing,
    start: Option<Pose>,
    steps: usize,
    seed: u64,
) -> Result<Trace> {
    let schema = Arc::new(sensing.records.schema(plane.actions())?);
    let too_long = |_| {
        Error::Invalid(format!(
            "a trace of {steps} steps does not fit in memory ({} bytes per step)",
            std::mem::size_of::<Observation>() + std::mem::size_of::<Pose>()
        ))
    };
    let mut observations = Vec::new();
    observations.try_reserve_exact(steps).map_err(too_long)?;
    let mut poses = Vec::new();
    poses.try_reserve_exact(steps).map_err(too_long)?;
    record_plane_with(plane, agent, sensing, start, steps, seed, |p, o| {
        poses.push(p);
        observations.push(o);
        Ok(())
    })?;
    Ok(Trace {
        observations,
        positions: None,
        poses: Some(poses),
        meta: TraceMeta {
            episode: None,
            strategy: Some(agent.name().to_owned()),
            map: Some(plane.map().name().to_owned()),
            behaviour: Vec::new(),
        },
        schema,
    })
}

/// [`record_plane`] without keeping the trace: each step's pose and observation go to `visit` as
/// they are made. Stops at the first error `visit` returns.
pub fn record_plane_with<S, F>(
    plane: &Plane<'_>,
    agent: &mut S,
    sensing: &PlaneSensing,
    start: Option<Pose>,
    steps: usize,
    seed: u64,
    mut visit: F,
) -> Result<()>
where
    S: Strategy + ?Sized,
    F: FnMut(Pose, Observation) -> Result<()>,
{
    sensing.acts_on.check()?;
    sensing.records.check()?;
    let mut pose = match start {
        Some(p) => p,
        None => plane.start()?,
    };
    if !(pose.x.is_finite() && pose.y.is_finite() && plane.is_clear(pose)) {
        return Err(Error::Invalid(format!(
            "start {pose}: the robot's disc (radius {}) overlaps an obstacle of map '{}'",
            plane.settings().radius,
            plane.map().name()
        )));
    }
    agent.reset(seed);
    let records = sensing.records.perceiver();
    let acts_on = (sensing.acts_on != sensing.records).then(|| sensing.acts_on.perceiver());
    let mut bump = Bump::NONE;
    for _ in 0..steps {
        let x = records.perceive(plane, pose, bump);
        let seen = acts_on
            .as_ref()
            .map_or(x, |s| s.perceive(plane, pose, bump));
        let y = agent.step(seen);
        visit(pose, Observation::new(x, y))?;
        let moved = plane.apply(pose, y);
        (pose, bump) = (moved.pose, moved.bump);
    }
    Ok(())
}

/// How far a recorded pose may be from where the motion rule puts it, in cells: a file written
/// with fewer digits than ours (shortest round-trip) still checks, a wrong move does not.
pub const POSE_TOLERANCE: f64 = 1e-6;

/// Checks a continuous trace against the motion rule: the first pose is clear of obstacles, and
/// each next pose is where the action taken at the one before puts the robot (to within
/// [`POSE_TOLERANCE`], the heading exactly). `row(t)` names step `t`'s row in errors (a file and
/// line, say).
pub fn check_poses(trace: &Trace, plane: &Plane<'_>, row: impl Fn(usize) -> String) -> Result<()> {
    let Some(poses) = &trace.poses else {
        return Ok(());
    };
    let at = |t: usize, what: String| {
        Error::Invalid(format!(
            "{}: {what} on map '{}'",
            row(t),
            plane.map().name()
        ))
    };
    if let Some(&p) = poses.first()
        && !plane.is_clear(p)
    {
        return Err(at(
            0,
            format!(
                "pose {p} overlaps an obstacle (robot radius {})",
                plane.settings().radius
            ),
        ));
    }
    for (t, (w, o)) in poses.windows(2).zip(&trace.observations).enumerate() {
        let expected = plane.apply(w[0], o.action).pose;
        let off = (w[1].x - expected.x).hypot(w[1].y - expected.y);
        if off > POSE_TOLERANCE || w[1].heading != expected.heading {
            return Err(at(
                t + 1,
                format!(
                    "pose {} does not follow action '{}' from {} (expected {}, within {} cells)",
                    w[1],
                    trace.schema.action_name(o.action),
                    w[0],
                    expected,
                    POSE_TOLERANCE
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::plane::PlaneStrategyKind;
    use crate::world::plane::{Heading, PlaneSettings};
    use crate::world::{RandomMapParams, training_maps};

    fn line(t: usize) -> String {
        format!("t.csv:{}", t + 2)
    }

    fn sensing() -> PlaneSensing {
        PlaneSensing::default()
    }

    fn run(plane: &Plane<'_>, kind: PlaneStrategyKind, steps: usize, seed: u64) -> Trace {
        let schema = sensing().acts_on.schema(plane.actions()).unwrap();
        let mut agent = kind.build_for(&schema, seed).unwrap();
        record_plane(plane, &mut agent, &sensing(), None, steps, seed).unwrap()
    }

    /// Every strategy on every training map and a few random ones: the disc stays clear, the poses
    /// check, the agent never stands, and following its own trace gives it probability 1 at every
    /// step when it is deterministic (every step's action has positive probability when not).
    #[test]
    fn every_strategy_stays_clear_and_follows_its_own_trace_exactly() {
        let mut maps = training_maps();
        maps.extend((0..3).map(|s| RandomMapParams::default().generate(s).unwrap()));
        for map in &maps {
            let plane = Plane::new(map, PlaneSettings::default()).unwrap();
            for &kind in PlaneStrategyKind::all() {
                let trace = run(&plane, kind, 3000, 7);
                let poses = trace.poses.as_ref().unwrap();
                assert!(
                    poses.iter().all(|&p| plane.is_clear(p)),
                    "{kind} on {}",
                    map.name()
                );
                check_poses(&trace, &plane, line).unwrap();
                let stand = plane.actions().stand();
                assert!(trace.observations.iter().all(|o| o.action != stand));
                let mut follower = kind.build_for(&trace.schema, 99).unwrap();
                follower.reset(99);
                for o in &trace.observations {
                    let p = follower.action_probs(o.perception)[o.action.index()];
                    if kind.is_stochastic() {
                        assert!(p > 0.0, "{kind} on {}", map.name());
                    } else {
                        assert_eq!(p, 1.0, "{kind} on {}", map.name());
                    }
                    let total: f64 = follower.action_probs(o.perception).iter().sum();
                    assert!((total - 1.0).abs() < 1e-12);
                    follower.observe(o.perception, o.action);
                }
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_trace_and_strategies_move_about() {
        let map = &training_maps()[0];
        let plane = Plane::new(map, PlaneSettings::default()).unwrap();
        for &kind in PlaneStrategyKind::all() {
            let a = run(&plane, kind, 1500, 3);
            assert_eq!(a, run(&plane, kind, 1500, 3), "{kind}");
            // It gets somewhere: at least 15 distinct cells in 1500 steps.
            let cells: std::collections::BTreeSet<_> =
                a.poses.as_ref().unwrap().iter().map(|p| p.cell()).collect();
            assert!(cells.len() >= 15, "{kind}: {} cells", cells.len());
        }
    }

    /// A continuous trace written as CSV and as Parquet reads back as it was: the schema told by
    /// its feature columns (values in the sensor's order, the world's actions), poses bit for bit.
    #[test]
    fn continuous_traces_read_back_with_their_schema() {
        let map = &training_maps()[1];
        let plane = Plane::new(map, PlaneSettings::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        for sensor in ["bump,rays", "bump,rays,compass", "rays"] {
            let sensing = PlaneSensing {
                records: sensor.parse().unwrap(),
                ..PlaneSensing::default()
            };
            let schema = sensing.acts_on.schema(plane.actions()).unwrap();
            let mut agent = PlaneStrategyKind::all()[9].build_for(&schema, 4).unwrap();
            let trace = record_plane(&plane, &mut agent, &sensing, None, 300, 4).unwrap();
            let csv = dir.path().join("t.csv");
            crate::trace::csv::write_traces(&csv, std::slice::from_ref(&trace)).unwrap();
            let pq = dir.path().join("t.parquet");
            crate::trace::parquet::write_traces(&pq, std::slice::from_ref(&trace)).unwrap();
            for back in [
                crate::trace::read_traces(&csv, None).unwrap(),
                crate::trace::read_traces(&pq, None).unwrap(),
            ] {
                assert_eq!(back.len(), 1);
                assert_eq!(*back[0].schema, *trace.schema, "{sensor}");
                assert_eq!(back[0].observations, trace.observations);
                assert_eq!(back[0].poses, trace.poses);
            }
        }
    }

    #[test]
    fn a_move_that_does_not_follow_the_rule_is_reported_with_its_line() {
        let map = &training_maps()[0];
        let plane = Plane::new(map, PlaneSettings::default()).unwrap();
        let mut trace = run(&plane, PlaneStrategyKind::all()[0], 50, 1);
        trace.poses.as_mut().unwrap()[10].x += 0.01;
        let e = check_poses(&trace, &plane, line).unwrap_err().to_string();
        assert!(e.starts_with("t.csv:12: pose"), "{e}");
        let mut trace = run(&plane, PlaneStrategyKind::all()[0], 50, 1);
        trace.poses.as_mut().unwrap()[5].heading = Heading::new(7);
        assert!(check_poses(&trace, &plane, line).is_err());
        // A start inside a wall.
        let mut agent = PlaneStrategyKind::all()[0]
            .build_for(&sensing().records.schema(plane.actions()).unwrap(), 1)
            .unwrap();
        let wall = Pose::new(0.5, 0.5, Heading::RIGHT);
        assert!(record_plane(&plane, &mut agent, &sensing(), Some(wall), 5, 1).is_err());
    }
}
