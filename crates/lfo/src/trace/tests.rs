use super::*;
use crate::agents::{MemoryModel, StrategyKind};
use crate::world::{RandomMapParams, training_maps};

#[test]
fn recorded_traces_obey_the_map() {
    let params = RandomMapParams {
        rects: 4,
        ..RandomMapParams::default()
    };
    for seed in 0..5 {
        let map = params.generate(seed).unwrap();
        for &kind in StrategyKind::all() {
            let mut agent = kind.build(0);
            let trace = record(&map, &mut agent, None, 2000, seed).unwrap();
            assert_eq!(trace.len(), 2000);
            trace.check_against(&map, "<memory>", 2).unwrap();
            assert_eq!(trace.meta.strategy.as_deref(), Some(kind.name()));
        }
    }
}

#[test]
fn same_seed_same_trace() {
    let map = &training_maps()[1];
    for &kind in StrategyKind::all() {
        let mut a = kind.build(0);
        let mut b = kind.build(99);
        let t1 = record(map, &mut a, None, 1500, 5).unwrap();
        let t2 = record(map, &mut b, None, 1500, 5).unwrap();
        assert_eq!(t1, t2, "{kind}");
    }
}

#[test]
fn a_start_on_an_obstacle_is_refused() {
    let map = crate::world::Map::walled("w", 5, 5).unwrap();
    let mut agent = StrategyKind::WALK.build(0);
    assert!(record(&map, &mut agent, Some(Pos::new(0, 0)), 10, 0).is_err());
}

#[test]
fn check_against_names_the_bad_line() {
    let map = crate::world::Map::walled("w", 6, 6).unwrap();
    let mut agent = StrategyKind::RND_WALK.build(0);
    let good = record(&map, &mut agent, None, 50, 1).unwrap();

    let mut teleport = good.clone();
    teleport.positions.as_mut().unwrap()[10] =
        if good.positions.as_ref().unwrap()[10] == Pos::new(4, 4) {
            Pos::new(1, 1)
        } else {
            Pos::new(4, 4)
        };
    let e = teleport.check_against(&map, "t.csv", 2).unwrap_err();
    assert_eq!(e.line(), Some(12), "{e}");
    assert!(e.to_string().contains("does not follow"), "{e}");

    let mut wrong = good.clone();
    let o = &mut wrong.observations[3];
    o.perception = Perception::new(o.perception.code() ^ 8);
    let e = wrong.check_against(&map, "t.csv", 2).unwrap_err();
    assert_eq!(e.line(), Some(5), "{e}");
    assert!(
        e.to_string()
            .contains("perception 'up' contradicts the map"),
        "{e}"
    );
}

#[test]
fn a_richer_sensor_records_the_same_run() {
    // The strategy acts on its bumper whatever the trace records: the positions and actions of a
    // ring8 or range3 recording are those of the bits4 one, the perceptions the sensor's own.
    let map = &training_maps()[2];
    for &kind in StrategyKind::all() {
        let plain = record(map, &mut kind.build(0), None, 800, 3).unwrap();
        for sensor in [Sensor::Ring8, Sensor::Range3] {
            let sensing = Sensing {
                acts_on: Sensor::Bits4,
                records: sensor,
            };
            let t = record_sensing(map, &mut kind.build(0), sensing, None, 800, 3).unwrap();
            assert_eq!(t.positions, plain.positions);
            assert_eq!(*t.schema, sensor.schema());
            let positions = t.positions.as_ref().unwrap();
            for ((o, p), q) in t
                .observations
                .iter()
                .zip(positions)
                .zip(&plain.observations)
            {
                assert_eq!(o.action, q.action);
                assert_eq!(o.perception, sensor.perceive(map, *p));
            }
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    /// On random maps, every perception a sensor records is that sensor's at the recorded position,
    /// the run is the bits4 run, and the map check accepts the trace.
    #[test]
    fn every_recorded_perception_is_the_sensors_at_its_position(
        map_seed in 0u64..1_000_000,
        seed in 0u64..1_000_000,
        rows in 8usize..20,
        cols in 8usize..20,
        obstacles in 0usize..12,
        strategy in 0usize..6,
        sensor in 0usize..3,
    ) {
        let map = RandomMapParams { rows, cols, obstacles, rects: 1, rect_side: (1, 3), connected: true }
            .generate(map_seed)
            .unwrap();
        let kind = StrategyKind::all()[strategy];
        let sensor = Sensor::ALL[sensor];
        let sensing = Sensing { acts_on: Sensor::Bits4, records: sensor };
        let t = record_sensing(&map, &mut kind.build(seed), sensing, None, 300, seed).unwrap();
        let plain = record(&map, &mut kind.build(seed), None, 300, seed).unwrap();
        proptest::prop_assert_eq!(&t.positions, &plain.positions);
        for (o, p) in t.observations.iter().zip(t.positions.as_ref().unwrap()) {
            proptest::prop_assert_eq!(o.perception, sensor.perceive(&map, *p));
            proptest::prop_assert!(o.perception.code() < t.schema.perception_count());
        }
        t.check_against(&map, "<memory>", 2).unwrap();
    }
}

/// A ring8 or range3 trace that a feature of one step contradicts is refused at that step's line,
/// naming the feature; a trace of a schema no sensor has is checked for its moves only.
#[test]
fn check_against_names_the_feature_of_any_sensor() {
    let map = &training_maps()[0];
    for (sensor, feature, flip) in [
        (Sensor::Ring8, "down_right", 1u32),
        (Sensor::Ring8, "up", 1 << 7),
        (Sensor::Range3, "right", 1),
        (Sensor::Range3, "up", 27),
    ] {
        let sensing = Sensing {
            acts_on: Sensor::Bits4,
            records: sensor,
        };
        let good = record_sensing(
            map,
            &mut StrategyKind::RND_WALK.build(1),
            sensing,
            None,
            60,
            1,
        )
        .unwrap();
        good.check_against(map, "t.csv", 2).unwrap();
        let mut bad = good.clone();
        let s = &*good.schema;
        // Move one feature's value to another of its values (range3: a digit of 0 or 1 up by one,
        // a digit of 2 down by one), so that only that feature differs.
        let o = &mut bad.observations[7];
        let code = o.perception.code();
        let changed = if sensor == Sensor::Ring8 {
            code ^ flip
        } else if (code / flip) % 3 == 2 {
            code - flip
        } else {
            code + flip
        };
        o.perception = Perception::new(changed);
        let e = bad.check_against(map, "t.csv", 2).unwrap_err();
        assert_eq!(e.line(), Some(9), "{e}");
        let text = e.to_string();
        assert!(
            text.contains(&format!("perception '{feature}' contradicts the map")),
            "{text}"
        );
        assert!(text.contains(s.name()), "{text}");
    }
    // A foreign schema: moves are checked, perceptions are not.
    let foreign = Arc::new(
        Schema::new(
            "robot",
            vec![crate::world::Feature::new("dirt", &["no", "yes"])],
            Action::GRID.iter().map(|a| a.name().to_owned()).collect(),
        )
        .unwrap(),
    );
    let mut t = record(map, &mut StrategyKind::WALK.build(0), None, 40, 0).unwrap();
    for o in &mut t.observations {
        o.perception = Perception::new(1);
    }
    t.schema = foreign;
    t.check_against(map, "t.csv", 2).unwrap();
    t.positions.as_mut().unwrap()[5] = t.positions.as_ref().unwrap()[30];
    if t.positions.as_ref().unwrap()[5] != t.positions.as_ref().unwrap()[4] {
        let e = t.check_against(map, "t.csv", 2).unwrap_err();
        assert!(e.to_string().contains("does not follow"), "{e}");
    }
}

#[test]
fn an_observation_is_five_bytes() {
    // What a recorded step writes (see `Perception`): a padded eight would be 60% more.
    assert_eq!(std::mem::size_of::<Observation>(), 5);
}

#[test]
fn for_each_context_gives_the_windows_contexts_narrow_and_wide() {
    let map = &training_maps()[0];
    let trace = record(map, &mut StrategyKind::RND_ZIGZAG.build(3), None, 500, 3).unwrap();
    let wide = MemoryModel::new(12, 12).unwrap();
    // The thesis's three memories take the shaped cursors, (3, 2) the general one, (12, 12) the
    // window.
    let general = MemoryModel::new(3, 2).unwrap();
    assert!(general.cursor().unwrap().shaped::<5, 3, 2, 1>().is_none());
    assert!(
        MemoryModel::MODEL3
            .cursor()
            .unwrap()
            .shaped::<5, 3, 2, 0>()
            .is_none()
    );
    for memory in [
        MemoryModel::MODEL1,
        MemoryModel::MODEL2,
        MemoryModel::MODEL3,
        general,
        wide,
    ] {
        assert_eq!(memory.cursor().is_some(), memory.context_bits() <= 64);
        let mut window = memory.window();
        let mut steps = 0;
        for_each_context(memory, &trace.observations, |t, c, o| {
            assert_eq!(o, trace.observations[t]);
            window.push_perception(o.perception);
            assert_eq!(c, memory.context(&window), "{memory} step {t}");
            window.push_action(o.action);
            steps += 1;
        });
        assert_eq!(steps, trace.len());
    }
    assert!(wide.context_bits() > 64);
}

/// The `behaviour` column: read as runs (an empty field continues the run before it), written on
/// every row as the last column, and read back the same, in CSV and in Parquet with row groups that
/// cut a run.
#[test]
fn behaviour_labels_are_runs_and_round_trip() {
    let text = "step,up,down,left,right,action,behaviour\n\
                0,1,0,1,0,right,a\n\
                1,1,0,0,0,right,a\n\
                2,1,0,0,0,down,\n\
                3,0,0,0,0,down,b\n\
                4,0,0,0,0,down,a\n";
    let t = &read_traces_str(text, "b.csv", None).unwrap()[0];
    let spans: Vec<(usize, &str)> = t
        .meta
        .behaviour
        .iter()
        .map(|s| (s.start, s.label.as_str()))
        .collect();
    assert_eq!(spans, [(0, "a"), (3, "b"), (4, "a")]);
    assert_eq!(t.meta.behaviour_at(2), Some("a"));
    assert_eq!(t.meta.behaviour_at(3), Some("b"));
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("b.csv");
    write_traces(&csv, std::slice::from_ref(t)).unwrap();
    let written = std::fs::read_to_string(&csv).unwrap();
    assert!(written.lines().nth(3).unwrap().ends_with(",a"), "{written}");
    assert_eq!(&read_traces(&csv, None).unwrap()[0], t);
    let pq = dir.path().join("b.parquet");
    super::parquet::write_traces_grouped(&pq, std::slice::from_ref(t), 2).unwrap();
    assert_eq!(&super::parquet::read_traces(&pq).unwrap()[0], t);
    // A schedule labels a recording with its parts' strategies.
    let schedule = crate::agents::Schedule::parse("walk:3,walk:2,crash:4").unwrap();
    let map = &training_maps()[0];
    let r = record(map, &mut schedule.agent(1), None, 9, 1)
        .unwrap()
        .scheduled(&schedule);
    let spans: Vec<(usize, &str)> = r
        .meta
        .behaviour
        .iter()
        .map(|s| (s.start, s.label.as_str()))
        .collect();
    assert_eq!(spans, [(0, "walk"), (5, "crash")]);
}

/// Coordinates whose text a writer could get a bit wrong: a sum that is not the decimal it
/// looks like, the extremes of magnitude (subnormal included), a negative zero, and a literal
/// with more digits than a double holds.
#[allow(clippy::excessive_precision)]
pub(super) const AWKWARD: [f64; 8] = [
    0.1 + 0.2,
    1e-300,
    39.649999999999999,
    -0.0,
    5e-324,
    1e300,
    f64::MAX,
    -12.5,
];

/// A thesis-sensor trace of eight steps with a pose per step, of [`AWKWARD`] coordinates and
/// headings from 0 to 359, and positions when `positioned`.
pub(super) fn posed_trace(positioned: bool) -> Trace {
    let headings = [0, 1, 90, 179, 180, 270, 358, 359];
    Trace {
        observations: (0..8u8)
            .map(|i| {
                Observation::new(
                    Perception::from_code(i).unwrap(),
                    Action::GRID[i as usize % 5],
                )
            })
            .collect(),
        positions: positioned.then(|| (0..8).map(|i| Pos::new(1, i + 1)).collect()),
        poses: Some(
            (0..8)
                .map(|i| Pose::new(AWKWARD[i], AWKWARD[7 - i], Heading::new(headings[i])))
                .collect(),
        ),
        ..Trace::default()
    }
}

/// The bits of each pose: `==` on poses takes -0 for 0.
pub(super) fn pose_bits(t: &Trace) -> Option<Vec<(u64, u64, u16)>> {
    let poses = t.poses.as_ref()?;
    Some(
        poses
            .iter()
            .map(|p| (p.x.to_bits(), p.y.to_bits(), p.heading.degrees()))
            .collect(),
    )
}

#[test]
fn labels_and_schedules_keep_the_poses() {
    let t = posed_trace(false);
    let labelled = t.clone().labelled(Some("s"), Some("m"), Some("e"));
    assert_eq!(pose_bits(&labelled), pose_bits(&t));
    let schedule = crate::agents::Schedule::parse("walk:3,crash:5").unwrap();
    assert_eq!(pose_bits(&t.clone().scheduled(&schedule)), pose_bits(&t));
}

#[test]
fn the_writers_refuse_poses_a_file_cannot_hold() {
    let mut short = posed_trace(true);
    short.poses.as_mut().unwrap().pop();
    let e = writable_schema(&[short]).unwrap_err();
    assert!(
        e.to_string()
            .contains("trace 0 has 7 poses for 8 observations"),
        "{e}"
    );
    let mut nan = posed_trace(false);
    nan.poses.as_mut().unwrap()[3].y = f64::NAN;
    let e = writable_schema(&[posed_trace(false), nan]).unwrap_err();
    assert!(e.to_string().contains("trace 1, step 3 has pose"), "{e}");
    assert!(e.to_string().contains("expected finite coordinates"), "{e}");
}
