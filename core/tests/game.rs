//! Properties of the game: speed limits, arena and obstacle bounds,
//! determinism, capture and termination rules.

use corral_core::{
    EvaderKind, EvaderStrategy, Evaders, Game, GreedyPursuit, Obstacle, Rng, Scenario,
    ScenarioParams, State, StepError, StepInfo, Vec2, step,
};
use proptest::prelude::*;

fn obstacles() -> Vec<Obstacle> {
    vec![
        Obstacle::circle(Vec2::new(0.3, 0.2), 0.2).unwrap(),
        Obstacle::polygon(&[
            Vec2::new(-0.6, -0.5),
            Vec2::new(-0.2, -0.6),
            Vec2::new(-0.3, -0.1),
        ])
        .unwrap(),
        // A thin wall: a fast agent must slide along it, not tunnel through.
        Obstacle::polygon(&[
            Vec2::new(0.6, -0.9),
            Vec2::new(0.62, -0.9),
            Vec2::new(0.62, 0.0),
            Vec2::new(0.6, 0.0),
        ])
        .unwrap(),
        // Touching the arena's edge.
        Obstacle::circle(Vec2::new(-1.0, 0.8), 0.15).unwrap(),
    ]
}

fn scenario(n: usize, m: usize, kind: EvaderKind, with_obstacles: bool, fast: bool) -> Scenario {
    let mut p = ScenarioParams::new(n, m, kind);
    if fast {
        // Steps longer than the thin wall is thick.
        p.pursuer_speed = 1.5;
        p.evader_speed = 1.2;
    }
    p.step_limit = 120;
    let obs = if with_obstacles {
        obstacles()
    } else {
        Vec::new()
    };
    Scenario::new(&p, &obs).unwrap()
}

fn kind(greedy: bool) -> EvaderKind {
    if greedy {
        EvaderKind::Greedy
    } else {
        EvaderKind::Nonlinear
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Random (even out-of-disk) actions: nobody moves faster than its team's
    /// limit, leaves the arena or ends a step inside an obstacle.
    #[test]
    fn motion_respects_speed_arena_and_obstacles(
        seed in any::<u64>(),
        n in 1usize..=8,
        m in 1usize..=8,
        greedy in any::<bool>(),
        with_obstacles in any::<bool>(),
        fast in any::<bool>(),
        raw in prop::collection::vec((-3.0f32..3.0, -3.0f32..3.0), 8 * 120),
    ) {
        let sc = scenario(n, m, kind(greedy), with_obstacles, fast);
        let mut game = Game::new(&sc, seed).unwrap();
        let half = sc.half_extent();
        let tol = 1e-5;
        let mut t = 0;
        while !game.state().done() {
            let actions: Vec<Vec2> = (0..n).map(|i| Vec2::from(raw[t * 8 + i])).collect();
            let info = game.step(&actions).unwrap();
            let s = game.state();
            for (now, before) in s.pursuers().iter().zip(s.prev_pursuers()) {
                prop_assert!((*now - *before).length() <= sc.pursuer_step() + tol);
            }
            for (j, (now, before)) in s.evaders().iter().zip(s.prev_evaders()).enumerate() {
                prop_assert!((*now - *before).length() <= sc.evader_step() + tol);
                if s.captured()[j] && !StepInfo::has(info.captured_now, j) {
                    prop_assert_eq!(now, before, "a captured evader must stay put");
                }
            }
            for p in s.pursuers().iter().chain(s.evaders()) {
                prop_assert!(p.abs().cmple(half).all(), "left the arena: {p}");
                for o in sc.obstacles() {
                    prop_assert!(!o.contains(*p), "inside an obstacle: {p}");
                }
            }
            t += 1;
        }
        prop_assert!(t <= sc.params().step_limit);
    }

    /// The same seed and actions replay bit for bit.
    #[test]
    fn same_seed_same_episode(seed in any::<u64>(), greedy in any::<bool>(), obs in any::<bool>()) {
        let sc = scenario(4, 2, kind(greedy), obs, false);
        let run = || {
            let mut game = Game::new(&sc, seed).unwrap();
            let mut states = vec![game.state().clone()];
            let mut rng = Rng::new(seed ^ 0xABCD);
            while !game.state().done() {
                let a: Vec<Vec2> = (0..4).map(|_| rng.unit_vector()).collect();
                game.step(&a).unwrap();
                states.push(game.state().clone());
            }
            states
        };
        prop_assert_eq!(run(), run());
    }
}

#[test]
fn different_seeds_place_differently() {
    let sc = scenario(3, 1, EvaderKind::Greedy, false, false);
    let a = Game::new(&sc, 1).unwrap();
    let b = Game::new(&sc, 2).unwrap();
    assert_ne!(a.state().pursuers(), b.state().pursuers());
}

#[test]
fn placement_keeps_agents_apart_and_out_of_obstacles() {
    let sc = scenario(8, 8, EvaderKind::Greedy, true, false);
    let p = sc.params();
    for seed in 0..200 {
        let g = Game::new(&sc, seed).unwrap();
        let s = g.state();
        let all: Vec<Vec2> = s.pursuers().iter().chain(s.evaders()).copied().collect();
        for (a, pa) in all.iter().enumerate() {
            assert!(
                sc.obstacles()
                    .iter()
                    .all(|o| o.distance(*pa) >= p.agent_radius)
            );
            for pb in &all[a + 1..] {
                assert!((*pa - *pb).length() >= p.min_separation);
            }
        }
        for e in s.evaders() {
            assert!(
                s.pursuers()
                    .iter()
                    .all(|q| (*q - *e).length() >= p.min_start_distance)
            );
        }
    }
}

#[test]
fn capture_freezes_the_evader_and_ends_the_episode() {
    let mut p = ScenarioParams::new(2, 2, EvaderKind::Greedy);
    p.evader_speed = 0.0; // static targets make the geometry exact
    let sc = Scenario::new(&p, &[]).unwrap();
    let mut state = State::from_positions(
        &sc,
        &[Vec2::new(0.0, 0.0), Vec2::new(-0.8, -0.8)],
        &[Vec2::new(0.12, 0.0), Vec2::new(0.8, 0.8)],
    )
    .unwrap();
    let mut ev = Evaders::for_scenario(&sc);
    // Pursuer 0 ends 0.07 from evader 0: within 0.1, captured.
    let info = step(&sc, &mut state, &mut ev, &[Vec2::X, Vec2::ZERO]).unwrap();
    assert_eq!(info.captured_now, 0b01);
    assert!(!info.done && !info.success);
    assert_eq!(state.capture_step(0), Some(1));
    assert_eq!(state.capture_step(1), None);
    // Pursuer 1 reaches evader 1 (1.6 * sqrt 2 away at 0.05 per step).
    let dir = Vec2::ONE.normalize();
    let mut last = info;
    while !state.done() {
        last = step(&sc, &mut state, &mut ev, &[Vec2::ZERO, dir]).unwrap();
    }
    assert!(last.success && last.done);
    let d = (1.6f32 * 2f32.sqrt() - 0.1) / 0.05;
    assert_eq!(state.step(), d.ceil() as usize + 1);
    assert_eq!(
        step(&sc, &mut state, &mut ev, &[Vec2::ZERO; 2]),
        Err(StepError::EpisodeOver)
    );
}

#[test]
fn an_episode_ends_at_the_step_limit() {
    let mut p = ScenarioParams::new(1, 1, EvaderKind::Nonlinear);
    p.step_limit = 7;
    let sc = Scenario::new(&p, &[]).unwrap();
    let mut g = Game::new(&sc, 3).unwrap();
    let mut steps = 0;
    while !g.state().done() {
        let info = g.step(&[Vec2::ZERO]).unwrap();
        steps += 1;
        assert_eq!(info.done, steps == 7);
    }
    assert!(!g.state().success());
}

#[test]
fn bad_actions_are_errors_that_change_nothing() {
    let sc = scenario(3, 1, EvaderKind::Greedy, false, false);
    let mut g = Game::new(&sc, 0).unwrap();
    let before = g.state().clone();
    assert_eq!(
        g.step(&[Vec2::ZERO; 2]),
        Err(StepError::ActionCount {
            expected: 3,
            got: 2
        })
    );
    let nan = [Vec2::ZERO, Vec2::new(f32::NAN, 0.0), Vec2::ZERO];
    assert_eq!(g.step(&nan), Err(StepError::NonFiniteAction { pursuer: 1 }));
    assert_eq!(g.state(), &before);
}

#[test]
fn teammate_contacts_are_reported() {
    let sc = scenario(3, 1, EvaderKind::Greedy, false, false);
    let mut state = State::from_positions(
        &sc,
        &[
            Vec2::new(0.0, 0.0),
            Vec2::new(0.03, 0.0),
            Vec2::new(0.5, 0.5),
        ],
        &[Vec2::new(-0.8, 0.8)],
    )
    .unwrap();
    let info = step(
        &sc,
        &mut state,
        &mut Evaders::for_scenario(&sc),
        &[Vec2::ZERO; 3],
    )
    .unwrap();
    assert_eq!(info.teammate_contact, 0b011);
}

#[test]
fn state_positions_are_checked() {
    let sc = scenario(3, 1, EvaderKind::Greedy, true, false);
    let bad = State::from_positions(&sc, &[Vec2::ZERO; 2], &[Vec2::ZERO]).unwrap_err();
    assert_eq!(bad.team, "pursuer");
    let inside = Vec2::new(0.3, 0.2); // the circle's centre
    let e = State::from_positions(
        &sc,
        &[Vec2::ZERO, Vec2::ONE * 0.9, -Vec2::ONE * 0.9],
        &[inside],
    )
    .unwrap_err();
    assert_eq!((e.team, e.index), ("evader", 0));
    let out = Vec2::new(1.5, 0.0);
    assert!(
        State::from_positions(&sc, &[out, Vec2::ZERO, Vec2::ZERO], &[Vec2::ONE * 0.9]).is_err()
    );
}

#[test]
fn greedy_pursuit_heads_straight_for_the_nearest_free_evader() {
    let sc = scenario(2, 2, EvaderKind::Greedy, false, false);
    let state = State::from_positions(
        &sc,
        &[Vec2::new(0.0, 0.0), Vec2::new(0.9, 0.9)],
        &[Vec2::new(0.0, 0.5), Vec2::new(-0.6, 0.0)],
    )
    .unwrap();
    let mut a = [Vec2::ZERO; 2];
    GreedyPursuit::default().act(&sc, &state, &mut a).unwrap();
    assert!((a[0] - Vec2::Y).length() < 1e-6);
    assert!((a[1] - (Vec2::new(0.0, 0.5) - Vec2::new(0.9, 0.9)).normalize()).length() < 1e-6);
    let mut short = [Vec2::ZERO; 1];
    assert!(
        GreedyPursuit::default()
            .act(&sc, &state, &mut short)
            .is_err()
    );
}

#[test]
fn greedy_pursuit_captures_in_open_arenas() {
    for (n, m) in [(3, 1), (4, 2)] {
        for greedy in [true, false] {
            let sc = scenario(n, m, kind(greedy), false, false);
            let mut steps = 0;
            let trials = 200;
            let mut successes = 0;
            for seed in 0..trials {
                let mut g = Game::new(&sc, seed).unwrap();
                let mut a = vec![Vec2::ZERO; n];
                while !g.state().done() {
                    GreedyPursuit::default()
                        .act(&sc, g.state(), &mut a)
                        .unwrap();
                    g.step(&a).unwrap();
                }
                if g.state().success() {
                    successes += 1;
                    steps += g.state().step();
                }
            }
            // With 120 steps, chasing always ends in a capture in an open arena.
            assert_eq!(successes, trials, "{n}v{m} greedy={greedy}");
            assert!(steps as f64 / (trials as f64) < 60.0);
        }
    }
}

#[test]
fn users_can_plug_in_their_own_strategy() {
    /// Evaders that run in a fixed direction.
    struct Drift(Vec2);
    impl EvaderStrategy for Drift {
        fn reset(&mut self, _: &Scenario, _: &State, _: &mut Rng) {}
        fn command(&mut self, _: &Scenario, _: &State, _: usize) -> Vec2 {
            self.0
        }
    }
    let sc = scenario(1, 1, EvaderKind::Greedy, false, false);
    let mut g = Game::with_strategy(&sc, Drift(Vec2::X), 5).unwrap();
    let start = g.state().evaders()[0];
    g.step(&[Vec2::ZERO]).unwrap();
    let moved = g.state().evaders()[0] - start;
    assert!(moved.y == 0.0 && (moved.x - sc.evader_step()).abs() < 1e-6 || start.x > 0.95);
    let mut bad = Game::with_strategy(&sc, Drift(Vec2::NAN), 5).unwrap();
    assert_eq!(
        bad.step(&[Vec2::ZERO]),
        Err(StepError::NonFiniteEvaderCommand { evader: 0 })
    );
}

#[test]
fn fixed_assignments_are_followed_then_fall_back_to_the_nearest() {
    use corral_core::{Assignment, PursuitError};
    let mut p = ScenarioParams::new(2, 2, EvaderKind::Greedy);
    p.evader_speed = 0.0;
    let sc = Scenario::new(&p, &[]).unwrap();
    let mut map = [0u8; 8];
    map[0] = 1; // pursuer 0 chases the far evader 1
    let policy = GreedyPursuit {
        assignment: Assignment::Fixed(map),
    };
    let mut state = State::from_positions(
        &sc,
        &[Vec2::new(0.0, 0.0), Vec2::new(0.5, -0.5)],
        &[Vec2::new(0.2, 0.0), Vec2::new(-0.8, 0.0)],
    )
    .unwrap();
    let mut a = [Vec2::ZERO; 2];
    policy.act(&sc, &state, &mut a).unwrap();
    assert!((a[0] + Vec2::X).length() < 1e-6, "{}", a[0]);
    // Once evader 1 is captured, pursuer 0 takes the nearest free one.
    let mut ev = Evaders::for_scenario(&sc);
    while !state.captured()[1] {
        policy.act(&sc, &state, &mut a).unwrap();
        step(&sc, &mut state, &mut ev, &[a[0], Vec2::ZERO]).unwrap();
    }
    assert_eq!(policy.target(&sc, &state, 0), Some(0));
    assert_eq!(policy.target(&sc, &state, 5), None);
    map[1] = 7;
    let bad = GreedyPursuit {
        assignment: Assignment::Fixed(map),
    };
    assert_eq!(
        bad.act(&sc, &state, &mut a),
        Err(PursuitError::NoSuchEvader {
            pursuer: 1,
            evader: 7
        })
    );
}

#[test]
fn a_state_from_another_scenario_is_refused() {
    use corral_core::{ObservationError, PursuitError, observe};
    let sc3 = scenario(3, 1, EvaderKind::Greedy, false, false);
    let sc4 = scenario(4, 2, EvaderKind::Greedy, false, false);
    let mut state = Game::new(&sc4, 0).unwrap().state().clone();
    let mut ev = Evaders::for_scenario(&sc3);
    assert_eq!(
        step(&sc3, &mut state, &mut ev, &[Vec2::ZERO; 3]),
        Err(StepError::StateMismatch)
    );
    let mut out = [0.0; 64];
    assert_eq!(
        observe(&sc3, &state, 0, &mut out),
        Err(ObservationError::StateMismatch)
    );
    let mut a = [Vec2::ZERO; 3];
    assert_eq!(
        GreedyPursuit::default().act(&sc3, &state, &mut a),
        Err(PursuitError::StateMismatch)
    );
}

#[test]
fn huge_commands_keep_their_direction_at_full_speed() {
    let sc = scenario(1, 1, EvaderKind::Greedy, false, false);
    let mut state = State::from_positions(&sc, &[Vec2::ZERO], &[Vec2::new(0.9, 0.9)]).unwrap();
    step(
        &sc,
        &mut state,
        &mut Evaders::for_scenario(&sc),
        &[Vec2::new(3e30, 0.0)],
    )
    .unwrap();
    assert!((state.pursuers()[0] - Vec2::new(sc.pursuer_step(), 0.0)).length() < 1e-7);
}
