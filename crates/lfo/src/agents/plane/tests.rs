//! The continuous strategies' rules by hand: each driven through views written out step by step.

use super::*;
use crate::world::plane::{PlaneSensor, PlaneSettings};

fn schema() -> Schema {
    PlaneSensor::default()
        .schema(&PlaneSettings::default().actions())
        .unwrap()
}

fn actions() -> PlaneActions {
    PlaneSettings::default().actions()
}

/// The perception of a view in the default schema (the 45-degree rays read `far`).
fn x(v: View) -> Perception {
    let r = |r: Range| match r {
        Range::Near => 0,
        Range::Mid => 1,
        Range::Far => 2,
    };
    let b = v.bump;
    schema().encode(&[
        u32::from(b.left),
        u32::from(b.front),
        u32::from(b.right),
        r(v.right),
        2,
        r(v.front),
        2,
        r(v.left),
    ])
}

const OPEN: View = View {
    bump: Bump::NONE,
    front: Range::Far,
    left: Range::Far,
    right: Range::Far,
};

fn bumped(left: bool, front: bool, right: bool) -> View {
    View {
        bump: Bump { left, front, right },
        ..OPEN
    }
}

fn hand(right: Range) -> View {
    View { right, ..OPEN }
}

fn agent(name: &str) -> Box<dyn Strategy> {
    let mut a = PlaneStrategyKind::by_name(name)
        .unwrap()
        .build_for(&schema(), 5)
        .unwrap();
    a.reset(5);
    a
}

fn name(y: Action) -> String {
    actions().names()[y.index()].clone()
}

/// Steps a deterministic agent through `views`, checking each action by name.
fn expect(agent: &mut dyn Strategy, steps: &[(View, &str)]) {
    for (t, (v, want)) in steps.iter().enumerate() {
        let p = agent.action_probs(x(*v));
        let y = agent.step(x(*v));
        assert_eq!(name(y), *want, "step {t}");
        assert_eq!(p[y.index()], 1.0, "step {t}");
    }
}

#[test]
fn the_view_table_reads_the_default_schema_and_refuses_one_without_rays() {
    let table = ViewTable::new(&schema()).unwrap();
    let v = View {
        bump: Bump {
            left: true,
            front: false,
            right: true,
        },
        front: Range::Mid,
        left: Range::Near,
        right: Range::Far,
    };
    assert_eq!(table.view(x(v)), v);
    assert_eq!(table.view(schema().unknown()), View::default());
    let bump_only: PlaneSensor = "bump".parse().unwrap();
    let e = ViewTable::new(&bump_only.schema(&actions()).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("ray_front, ray_left90, ray_right90"), "{e}");
    // Rays at 45 degrees only: no ray straight ahead.
    let narrow = PlaneSensor {
        rays: Some(crate::world::plane::Rays {
            count: 2,
            spread: 45,
            ..Default::default()
        }),
        ..PlaneSensor::default()
    };
    assert!(ViewTable::new(&narrow.schema(&actions()).unwrap()).is_err());
}

#[test]
fn an_action_mask_counts_picks_and_spreads_uniformly() {
    let m = ActionMask::of([Action::new(1), Action::new(4), Action::new(9)]);
    assert_eq!(m.len(), 3);
    assert_eq!(
        [m.nth(0), m.nth(1), m.nth(2)],
        [Action::new(1), Action::new(4), Action::new(9)]
    );
    let d = m.uniform();
    assert_eq!(d[4], 1.0 / 3.0);
    assert_eq!(d[0], 0.0);
    assert!((d.iter().sum::<f64>() - 1.0).abs() < 1e-15);
}

#[test]
fn walk_turns_right_and_rnd_walk_draws_any_rotation() {
    let mut w = agent("walk");
    expect(
        &mut *w,
        &[
            (OPEN, "forward"),
            (bumped(false, true, false), "rotate_right_90"),
            (bumped(true, false, false), "rotate_right_90"),
        ],
    );
    let r = agent("rnd_walk");
    let p = r.action_probs(x(bumped(false, true, false)));
    assert_eq!(p[0], 0.0);
    assert_eq!(&p[1..9], &[0.125; 8]);
    assert_eq!(r.action_probs(x(OPEN))[0], 1.0);
}

#[test]
fn crash_bounces_135_away_from_the_bumper_and_remembers_its_side() {
    let mut c = agent("crash");
    expect(
        &mut *c,
        &[
            (OPEN, "forward"),
            // Ahead, at first: right.
            (bumped(false, true, false), "rotate_right_90"),
            (OPEN, "rotate_right_45"),
            (OPEN, "forward"),
            // The right bumper: away, to the left.
            (bumped(false, false, true), "rotate_left_90"),
            (OPEN, "rotate_left_45"),
            // Ahead again: the side it last turned, now left.
            (bumped(false, true, false), "rotate_left_90"),
            (OPEN, "rotate_left_45"),
            (bumped(true, false, false), "rotate_right_90"),
            // A bump in the middle of the bounce starts a new one.
            (bumped(false, false, true), "rotate_left_90"),
            (OPEN, "rotate_left_45"),
            (OPEN, "forward"),
        ],
    );
}

#[test]
fn rnd_crash_rotates_away_by_a_uniform_angle() {
    let b = agent("rnd_crash");
    let a = actions();
    let p = b.action_probs(x(bumped(true, false, false)));
    for r in a.rotations_to(false) {
        assert_eq!(p[r.index()], 0.25);
    }
    for l in a.rotations_to(true) {
        assert_eq!(p[l.index()], 0.0);
    }
    let p = b.action_probs(x(bumped(true, true, true)));
    assert_eq!(&p[1..9], &[0.125; 8]);
}

#[test]
fn zigzag_sweeps_lanes_and_turns_back_at_a_corner() {
    let bump = bumped(false, true, false);
    let mut z = agent("zigzag");
    expect(
        &mut *z,
        &[
            (OPEN, "forward"),
            (bump, "rotate_right_90"),
            (OPEN, "forward"),
            (OPEN, "forward"),
            (OPEN, "forward"),
            (OPEN, "rotate_right_90"),
            // Back along the next lane; `side` flipped to left.
            (OPEN, "forward"),
            (bump, "rotate_left_90"),
            (OPEN, "forward"),
            // The shift is blocked: a corner. Rotate at once, keep `side`.
            (bump, "rotate_left_90"),
            (OPEN, "forward"),
            (bump, "rotate_left_90"),
        ],
    );
    // Rnd ZigZag: a coin at the lane's end, and the side it drew is kept for the shift.
    let mut r = agent("rnd_zigzag");
    let p = r.action_probs(x(bump));
    let a = actions();
    assert_eq!(p[a.left(90).unwrap().index()], 0.5);
    assert_eq!(p[a.right(90).unwrap().index()], 0.5);
    r.observe(x(bump), a.left(90).unwrap());
    for _ in 0..LANE_STEPS {
        r.observe(x(OPEN), PlaneActions::FORWARD);
    }
    assert_eq!(r.action_probs(x(OPEN))[a.left(90).unwrap().index()], 1.0);
}

#[test]
fn spiral_legs_grow_after_each_full_turn_and_a_bump_restarts_it() {
    let mut s = agent("spiral");
    let mut want = Vec::new();
    for _ in 0..24 {
        want.extend([(OPEN, "forward"), (OPEN, "rotate_right_15")]);
    }
    want.extend([
        (OPEN, "forward"),
        (OPEN, "forward"),
        (OPEN, "rotate_right_15"),
        (OPEN, "forward"),
        (bumped(false, true, false), "rotate_left_180"),
        // A new spiral: legs of one step.
        (OPEN, "forward"),
        (OPEN, "rotate_right_15"),
    ]);
    expect(&mut *s, &want);
}

#[test]
fn wall_follow_seeks_keeps_the_wall_right_rounds_its_end_and_leaves_it() {
    let bump = bumped(false, true, false);
    let mut w = agent("wall_follow");
    expect(
        &mut *w,
        &[
            (OPEN, "forward"),
            (bump, "rotate_left_90"),
            (hand(Range::Near), "forward"),
            (hand(Range::Mid), "rotate_right_15"),
            // Just rotated: forward, whatever the ray says.
            (hand(Range::Mid), "forward"),
            (hand(Range::Near), "forward"),
            (bumped(false, true, false), "rotate_left_45"),
            (hand(Range::Near), "forward"),
            // The wall ends: two steps past it, then round it.
            (hand(Range::Far), "forward"),
            (hand(Range::Far), "forward"),
            (hand(Range::Far), "rotate_right_90"),
            (hand(Range::Far), "forward"),
            (hand(Range::Far), "forward"),
            (hand(Range::Far), "rotate_right_90"),
            (hand(Range::Near), "forward"),
        ],
    );
    // Four turns round a lost wall, then it leaves and seeks.
    let mut w = agent("wall_follow");
    let mut steps = vec![(OPEN, "forward"), (bump, "rotate_left_90")];
    for _ in 0..LOST_TURNS {
        steps.extend([
            (OPEN, "forward"),
            (OPEN, "forward"),
            (OPEN, "rotate_right_90"),
        ]);
    }
    steps.extend([
        (OPEN, "forward"),
        (OPEN, "forward"),
        (OPEN, "rotate_left_90"),
        (OPEN, "forward"),
        (OPEN, "forward"),
    ]);
    expect(&mut *w, &steps);
    // On a wall for FOLLOW_STEPS steps, then it leaves.
    let mut w = agent("wall_follow");
    let mut steps = vec![(bump, "rotate_left_90")];
    steps.extend((0..FOLLOW_STEPS).map(|_| (hand(Range::Near), "forward")));
    steps.extend([(hand(Range::Near), "rotate_left_90"), (OPEN, "forward")]);
    expect(&mut *w, &steps);
}

#[test]
fn rnd_wall_follow_draws_the_hand_and_keeps_it() {
    let bump = bumped(false, true, false);
    let a = actions();
    let mut w = agent("rnd_wall_follow");
    let p = w.action_probs(x(bump));
    assert_eq!(p[a.left(90).unwrap().index()], 0.5);
    assert_eq!(p[a.right(90).unwrap().index()], 0.5);
    // It turned right: the wall is on its left, read by the left ray.
    w.observe(x(bump), a.right(90).unwrap());
    let left_mid = View {
        left: Range::Mid,
        ..OPEN
    };
    w.observe(x(left_mid), PlaneActions::FORWARD);
    assert_eq!(
        w.action_probs(x(left_mid))[a.left(15).unwrap().index()],
        1.0
    );
}

#[test]
fn roomba_spirals_follows_the_wall_bounces_and_spirals_again() {
    let mut r = agent("roomba");
    let a = actions();
    let bump = bumped(false, true, false);
    // Spiral: forward, then its turn.
    assert_eq!(name(r.step(x(OPEN))), "forward");
    assert_eq!(name(r.step(x(OPEN))), "rotate_right_15");
    // The first bump: Wall Follow, seeking from the bump, turns left 90.
    assert_eq!(name(r.step(x(bump))), "rotate_left_90");
    for _ in 1..ROOMBA_FOLLOW_STEPS {
        assert_eq!(name(r.step(x(hand(Range::Near)))), "forward");
    }
    // Bouncing: a bump on the left is any rotation to the right, 1/4 each.
    let p = r.action_probs(x(bumped(true, false, false)));
    assert_eq!(p[a.right(45).unwrap().index()], 0.25);
    for _ in 0..ROOMBA_BOUNCE_STEPS {
        r.observe(x(OPEN), PlaneActions::FORWARD);
    }
    // A new spiral: one step, then the turn.
    assert_eq!(name(r.step(x(OPEN))), "forward");
    assert_eq!(name(r.step(x(OPEN))), "rotate_right_15");
}

#[test]
fn a_strategy_needing_an_angle_the_actions_lack_is_refused() {
    let settings = PlaneSettings {
        angles: vec![30, 60],
        ..PlaneSettings::default()
    };
    let schema = PlaneSensor::default().schema(&settings.actions()).unwrap();
    let e = PlaneStrategyKind::by_name("walk")
        .unwrap()
        .build_for(&schema, 0)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("rotates by 90 degrees"), "{e}");
    // The random walk needs no particular angle.
    assert!(
        PlaneStrategyKind::by_name("rnd_walk")
            .unwrap()
            .build_for(&schema, 0)
            .is_ok()
    );
    assert!(PlaneStrategyKind::by_name("moonwalk").is_err());
    assert_eq!(PlaneStrategyKind::parse_list("thesis").unwrap().len(), 6);
}

#[test]
fn every_entry_is_documented_and_twinned_back() {
    let doc = include_str!("../../../../../docs/continuous.md");
    for k in PlaneStrategyKind::all() {
        assert!(
            doc.contains(&format!("| `{}` |", k.name())),
            "{k} not in docs"
        );
        if let Some(t) = k.info().twin {
            let twin = PlaneStrategyKind::by_name(t).unwrap();
            assert_eq!(twin.info().twin, Some(k.name()));
            assert_ne!(twin.is_stochastic(), k.is_stochastic());
        }
    }
}
