//! The observation layout: exact values for a hand-made state, obstacle slot
//! order, routes round a wall, fixed length, and errors for bad calls; and
//! greedy pursuit computed from an observation alone, as residual actors do.

use corral_core::{
    EvaderKind, Evaders, Game, GreedyPursuit, ObservationError, ObservationLayout, Obstacle,
    Scenario, ScenarioParams, State, Vec2, greedy_command, observe, observe_team, step,
};

#[test]
fn values_follow_the_documented_layout() {
    let mut p = ScenarioParams::new(3, 2, EvaderKind::Greedy);
    p.arena_width = 4.0; // half extent 2 on x, 1 on y
    p.evader_speed = 0.0;
    let sc = Scenario::new(&p, &[]).unwrap();
    let state = State::from_positions(
        &sc,
        &[
            Vec2::new(1.0, 0.5),
            Vec2::new(0.0, 0.0),
            Vec2::new(-1.0, -0.5),
        ],
        &[Vec2::new(1.5, 0.5), Vec2::new(-2.0, 1.0)],
    )
    .unwrap();
    let layout = ObservationLayout::for_scenario(&sc);
    assert_eq!(layout.len(), 2 + 5 * 2 + 2 * 2);
    let mut out = vec![f32::NAN; layout.len() + 3];
    assert_eq!(observe(&sc, &state, 0, &mut out), Ok(layout.len()));
    let want = [
        0.5, 0.5, // own position / (2, 1)
        0.25, 0.0, 0.0, 0.0, 0.0, // evader 0: relative, displacement, captured
        -1.5, 0.5, 0.0, 0.0, 0.0, // evader 1
        -0.5, -0.5, // teammate 1
        -1.0, -1.0, // teammate 2
    ];
    assert_eq!(&out[..layout.len()], &want);
    assert!(
        out[layout.len()..].iter().all(|v| v.is_nan()),
        "wrote past the observation"
    );
}

#[test]
fn displacement_and_capture_flags_update() {
    let sc = Scenario::new(&ScenarioParams::new(1, 1, EvaderKind::Greedy), &[]).unwrap();
    let mut state =
        State::from_positions(&sc, &[Vec2::new(-0.5, 0.0)], &[Vec2::new(0.0, 0.0)]).unwrap();
    step(
        &sc,
        &mut state,
        &mut Evaders::for_scenario(&sc),
        &[Vec2::ZERO],
    )
    .unwrap();
    let mut out = [0.0; 7];
    observe(&sc, &state, 0, &mut out).unwrap();
    // The greedy evader fled along +x at full speed: displacement (1, 0) in step units.
    assert!((out[4] - 1.0).abs() < 1e-6 && out[5].abs() < 1e-6);
    assert_eq!(out[6], 0.0);
}

#[test]
fn obstacles_fill_slots_nearest_first() {
    let obstacles: Vec<Obstacle> = (0..6)
        .map(|k| Obstacle::circle(Vec2::new(-0.8 + 0.3 * k as f32, 0.8), 0.05).unwrap())
        .collect();
    let sc = Scenario::new(&ScenarioParams::new(1, 1, EvaderKind::Greedy), &obstacles).unwrap();
    assert_eq!(sc.obstacle_slots(), 4);
    let layout = ObservationLayout::for_scenario(&sc);
    assert_eq!(layout.len(), 2 + 5 + 4 * 2 + 3);
    // Right under obstacle 3 (x = 0.1): then 2 and 4 (equal distance, index order), then 1 or 5.
    let me = Vec2::new(0.1, 0.0);
    let state = State::from_positions(&sc, &[me], &[Vec2::new(-0.9, -0.9)]).unwrap();
    let mut out = vec![0.0; layout.len()];
    observe(&sc, &state, 0, &mut out).unwrap();
    let slot = |s: usize| Vec2::new(out[7 + 2 * s], out[8 + 2 * s]);
    let rel = |k: usize| obstacles[k].distance(me);
    let dists: Vec<f32> = (0..4).map(|s| slot(s).length()).collect();
    assert!(dists.windows(2).all(|w| w[0] <= w[1] + 1e-6), "{dists:?}");
    assert!((dists[0] - rel(3)).abs() < 1e-5);
    assert!(
        slot(1).x < 0.0,
        "tie between 2 and 4 goes to the lower index"
    );
}

#[test]
fn with_a_slot_for_every_obstacle_ties_keep_index_order() {
    // Four obstacles at the same distance from the pursuer at the centre (by
    // symmetry, exactly) and one nearer: the nearer first, then index order.
    let at = [(0.5, 0.0), (0.0, -0.5), (-0.5, 0.0), (0.0, 0.3)];
    let obstacles: Vec<Obstacle> = at
        .iter()
        .map(|&(x, y)| Obstacle::circle(Vec2::new(x, y), 0.1).unwrap())
        .collect();
    let sc = Scenario::new(&ScenarioParams::new(1, 1, EvaderKind::Greedy), &obstacles).unwrap();
    assert_eq!(sc.obstacle_slots(), 4);
    let state = State::from_positions(&sc, &[Vec2::ZERO], &[Vec2::new(-0.9, -0.9)]).unwrap();
    let mut out = vec![0.0; ObservationLayout::for_scenario(&sc).len()];
    observe(&sc, &state, 0, &mut out).unwrap();
    let slots: Vec<(f32, f32)> = (0..4).map(|s| (out[7 + 2 * s], out[8 + 2 * s])).collect();
    // Relative surface points over the half extent (1, 1).
    let want = [(0.0, 0.2), (0.4, 0.0), (0.0, -0.4), (-0.4, 0.0)];
    for (got, want) in slots.iter().zip(want) {
        assert!(
            (got.0 - want.0).abs() < 1e-6 && (got.1 - want.1).abs() < 1e-6,
            "{slots:?}"
        );
    }
}

#[test]
fn an_evader_behind_a_wall_is_routed_round_it() {
    // A wall across the middle from x = -0.8 to 0.5: the way round is by its
    // right end, through the corners 0.03 off it.
    let wall = Obstacle::polygon(&[
        Vec2::new(-0.8, -0.05),
        Vec2::new(0.5, -0.05),
        Vec2::new(0.5, 0.05),
        Vec2::new(-0.8, 0.05),
    ])
    .unwrap();
    let sc = Scenario::new(&ScenarioParams::new(1, 2, EvaderKind::Greedy), &[wall]).unwrap();
    assert_eq!(sc.corners().count(), 4);
    let (me, hidden, open) = (
        Vec2::new(0.0, -0.5),
        Vec2::new(0.0, 0.5),
        Vec2::new(0.6, -0.2),
    );
    let state = State::from_positions(&sc, &[me], &[hidden, open]).unwrap();
    let layout = ObservationLayout::for_scenario(&sc);
    assert_eq!(layout.len(), 2 + 2 * 5 + 2 + 2 * 3);
    assert_eq!(layout.version(), 2);
    let mut out = vec![0.0; layout.len()];
    observe(&sc, &state, 0, &mut out).unwrap();
    let route = |j: usize| (Vec2::new(out[14 + 3 * j], out[15 + 3 * j]), out[16 + 3 * j]);
    // Behind the wall: first to the corner below its right end, (0.53, -0.08).
    let (heading, length) = route(0);
    let corner = Vec2::new(0.53, -0.08);
    let want = (corner - me).normalize();
    assert!((heading - want).length() < 1e-4, "{heading} against {want}");
    let by_hand = (corner - me).length() + 0.16 + (hidden - Vec2::new(0.53, 0.08)).length();
    assert!(
        (length - by_hand).abs() < 1e-4,
        "{length} against {by_hand}"
    );
    let core_route = sc.route(me, hidden);
    assert!((core_route.length - by_hand).abs() < 1e-4 && core_route.toward == corner);
    // In the open: the straight line, over the half width 1.
    let (heading, length) = route(1);
    assert!((heading - (open - me).normalize()).length() < 1e-6);
    assert!((length - (open - me).length()).abs() < 1e-6);
}

#[test]
fn bad_calls_are_errors() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let g = Game::new(&sc, 0).unwrap();
    let mut out = [0.0; 5];
    assert_eq!(
        g.observe(0, &mut out),
        Err(ObservationError::BufferTooSmall { needed: 11, got: 5 })
    );
    let mut out = [0.0; 11];
    assert_eq!(
        g.observe(3, &mut out),
        Err(ObservationError::NoSuchPursuer {
            pursuer: 3,
            pursuers: 3
        })
    );
}

#[test]
fn observations_stay_bounded_over_whole_games() {
    let obstacles = [Obstacle::circle(Vec2::new(0.2, -0.3), 0.25).unwrap()];
    for kind in [EvaderKind::Greedy, EvaderKind::Nonlinear] {
        let sc = Scenario::new(&ScenarioParams::new(4, 2, kind), &obstacles).unwrap();
        let len = ObservationLayout::for_scenario(&sc).len();
        let mut out = vec![0.0; len];
        for seed in 0..50 {
            let mut g = Game::new(&sc, seed).unwrap();
            let mut k = 0u64;
            while !g.state().done() {
                for i in 0..4 {
                    assert_eq!(g.observe(i, &mut out), Ok(len));
                    let (core, routes) = out.split_at(len - 3 * 2);
                    assert!(
                        core.iter().all(|v| v.is_finite() && v.abs() <= 2.0 + 1e-5),
                        "{out:?}"
                    );
                    for r in routes.chunks(3) {
                        let heading = Vec2::new(r[0], r[1]).length();
                        assert!((heading - 1.0).abs() < 1e-5 || heading == 0.0, "{out:?}");
                        assert!((0.0..=8.0).contains(&r[2]), "{out:?}");
                    }
                }
                let a: Vec<Vec2> = (0..4)
                    .map(|i| Vec2::new((k + i) as f32, 1.0).normalize())
                    .collect();
                g.step(&a).unwrap();
                k += 1;
            }
        }
    }
}

#[test]
fn the_team_observation_is_each_pursuers_bit_for_bit() {
    let obstacles = [
        Obstacle::circle(Vec2::new(0.2, -0.3), 0.25).unwrap(),
        Obstacle::circle(Vec2::new(-0.5, 0.4), 0.2).unwrap(),
    ];
    for (n, m, obstacles) in [
        (3, 1, &[][..]),
        (4, 2, &obstacles[..]),
        (1, 3, &obstacles[..1]),
    ] {
        let sc = Scenario::new(&ScenarioParams::new(n, m, EvaderKind::Greedy), obstacles).unwrap();
        let len = ObservationLayout::for_scenario(&sc).len();
        let (mut one, mut team) = (vec![0.0; len], vec![f32::NAN; n * len + 1]);
        let mut g = Game::new(&sc, 7).unwrap();
        let mut k = 0u32;
        while !g.state().done() {
            assert_eq!(observe_team(&sc, g.state(), &mut team), Ok(len));
            for (i, row) in team.chunks(len).take(n).enumerate() {
                observe(&sc, g.state(), i, &mut one).unwrap();
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(row), bits(&one), "pursuer {i} at step {k}");
            }
            assert!(team[n * len].is_nan(), "wrote past the team's rows");
            let a: Vec<Vec2> = (0..n)
                .map(|i| Vec2::new((k as usize + i) as f32, -1.0).normalize())
                .collect();
            g.step(&a).unwrap();
            k += 1;
        }
        assert_eq!(
            observe_team(&sc, g.state(), &mut team[..n * len - 1]),
            Err(ObservationError::BufferTooSmall {
                needed: n * len,
                got: n * len - 1
            })
        );
    }
}

fn half_extent(sc: &Scenario) -> Vec2 {
    Vec2::new(sc.params().arena_width, sc.params().arena_height) / 2.0
}

#[test]
fn greedy_pursuit_from_the_observation_ranks_evaders_in_arena_units() {
    // Half extent 2 on x, 1 on y: evader 0 is nearer in observation units
    // (0.75 against 0.9), evader 1 in the arena (0.9 against 1.5).
    let mut p = ScenarioParams::new(1, 2, EvaderKind::Greedy);
    p.arena_width = 4.0;
    let sc = Scenario::new(&p, &[]).unwrap();
    let state = State::from_positions(
        &sc,
        &[Vec2::new(0.0, 0.0)],
        &[Vec2::new(1.5, 0.0), Vec2::new(0.0, 0.9)],
    )
    .unwrap();
    let layout = ObservationLayout::for_scenario(&sc);
    let mut obs = vec![0.0; layout.len()];
    observe(&sc, &state, 0, &mut obs).unwrap();
    assert_eq!(greedy_command(&obs, &layout, half_extent(&sc)), Vec2::Y);
    // A captured evader is not chased; with none free the command is zero.
    obs[11] = 1.0;
    assert_eq!(greedy_command(&obs, &layout, half_extent(&sc)), Vec2::X);
    obs[6] = 1.0;
    assert_eq!(greedy_command(&obs, &layout, half_extent(&sc)), Vec2::ZERO);
    // A short observation reads as fewer evaders, never out of bounds.
    assert_eq!(
        greedy_command(&obs[..7], &layout, half_extent(&sc)),
        Vec2::ZERO
    );
    assert_eq!(greedy_command(&[], &layout, half_extent(&sc)), Vec2::ZERO);
}

#[test]
fn greedy_pursuit_from_the_observation_matches_it_on_the_state() {
    let obstacles = [Obstacle::circle(Vec2::new(0.2, -0.3), 0.25).unwrap()];
    let mut wide = ScenarioParams::new(5, 3, EvaderKind::Nonlinear);
    wide.arena_width = 3.0;
    wide.arena_height = 1.5;
    let cases = [
        (ScenarioParams::new(3, 1, EvaderKind::Greedy), &[][..]),
        (
            ScenarioParams::new(4, 2, EvaderKind::Nonlinear),
            &obstacles[..],
        ),
        (wide, &[][..]),
        (ScenarioParams::new(8, 8, EvaderKind::Greedy), &[][..]),
    ];
    for (params, obstacles) in cases {
        let sc = Scenario::new(&params, obstacles).unwrap();
        let (n, layout) = (sc.pursuers(), ObservationLayout::for_scenario(&sc));
        let mut obs = vec![0.0; layout.len()];
        let mut actions = vec![Vec2::ZERO; n];
        let mut compared = 0;
        for seed in 0..20 {
            let mut g = Game::new(&sc, seed).unwrap();
            while !g.state().done() {
                GreedyPursuit::default()
                    .act(&sc, g.state(), &mut actions)
                    .unwrap();
                for (i, a) in actions.iter().enumerate() {
                    g.observe(i, &mut obs).unwrap();
                    let from_obs = greedy_command(&obs, &layout, half_extent(&sc));
                    assert!(
                        (from_obs - *a).abs().max_element() <= 1e-5,
                        "{n} pursuers, seed {seed}, pursuer {i}: {from_obs} from the \
                         observation, {a} from the state"
                    );
                    compared += 1;
                }
                g.step(&actions).unwrap();
            }
        }
        assert!(compared > 100 * n, "{compared}");
    }
}
