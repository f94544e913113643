use super::*;
use crate::agents::StrategyKind;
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
