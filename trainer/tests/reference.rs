//! Reference rows and the AAPC + APF baseline: the oracle bound is a bound,
//! the planner beats greedy pursuit against greedy evaders, the interceptor
//! against nonlinear ones, and AAPC + APF keeps off obstacles and captures
//! more often than greedy pursuit among them.

use corral_core::{EvaderKind, Evaders, Obstacle, Scenario, ScenarioParams, State, Vec2};
use corral_trainer::baselines::aapc::Aapc;
use corral_trainer::baselines::interceptor::Interceptor;
use corral_trainer::baselines::reference::{
    Oracle, Paths, Planner, lower_bound, oracle_bound, oracle_summary,
};
use corral_trainer::baselines::roadmap::Roadmap;
use corral_trainer::scenario_file::load;
use corral_trainer::sim::eval::{EVAL_SEED, evaluate, trial};
use corral_trainer::sim::rollout::{Pilot, Policy};

fn scenario(n: usize, m: usize, kind: EvaderKind, ratio: f32) -> Scenario {
    let p = ScenarioParams {
        evader_speed: 0.5 * ratio,
        ..ScenarioParams::new(n, m, kind)
    };
    Scenario::new(&p, &[]).unwrap()
}

/// The obstacle preset's layout with the given evaders.
fn obstacle_scenario(kind: EvaderKind) -> Scenario {
    let preset = load("4v2-obstacles", None).unwrap().scenario;
    let p = ScenarioParams {
        evader: kind,
        ..*preset.params()
    };
    Scenario::new(&p, preset.obstacles()).unwrap()
}

/// A game with static evaders (speed 0) at hand-placed positions.
fn static_bound(pursuers: &[Vec2], evaders: &[Vec2]) -> Option<usize> {
    let p = ScenarioParams {
        evader_speed: 0.0,
        ..ScenarioParams::new(pursuers.len(), evaders.len(), EvaderKind::Nonlinear)
    };
    let s = Scenario::new(&p, &[]).unwrap();
    let start = State::from_positions(&s, pursuers, evaders).unwrap();
    Oracle::new(&s)
        .unwrap()
        .bound_from(&start, &Evaders::for_scenario(&s))
        .unwrap()
}

#[test]
fn oracle_bound_matches_hand_computed_cases() {
    let v = Vec2::new;
    // 1 apart, closing 0.05 a step, capture at 0.1: 0.9 / 0.05 = 18 steps.
    assert_eq!(static_bound(&[v(-0.5, 0.0)], &[v(0.5, 0.0)]), Some(18));
    // One pursuer, evaders 0.5 to either side: 8 steps to the first
    // (0.4 / 0.05); the second is 1.0 from the first, reached within
    // 0.1 + 0.1 of both after 0.8 / 0.05 = 16 more: 24.
    let sides = [v(0.5, 0.0), v(-0.5, 0.0)];
    assert_eq!(static_bound(&[v(0.0, 0.0)], &sides), Some(24));
    // Two pursuers 0.3 from one evader each: both in 0.2 / 0.05 = 4 steps.
    assert_eq!(static_bound(&[v(0.2, 0.0), v(-0.2, 0.0)], &sides), Some(4));
    // An evader fleeing straight on at 0.035 from 0.5 ahead: the gap 0.4
    // closes at 0.015 a step, so 26.7 steps, rounded up to 27.
    let paths = Paths {
        pursuers: vec![v(0.0, 0.0)],
        evaders: vec![(0..=50).map(|t| v(0.5 + 0.035 * t as f32, 0.0)).collect()],
    };
    assert_eq!(lower_bound(&paths, 0.05, 0.1, 50), Some(27));
    assert_eq!(lower_bound(&paths, 0.05, 0.1, 26), None);
}

#[test]
fn free_paths_are_the_real_games_paths() {
    for s in [
        scenario(4, 2, EvaderKind::Nonlinear, 0.7),
        obstacle_scenario(EvaderKind::Nonlinear),
    ] {
        let oracle = Oracle::new(&s).unwrap();
        for seed in 0..10 {
            let mut evaders = Evaders::for_scenario(&s);
            let start = State::reset(&s, &mut evaders, seed).unwrap();
            let paths = oracle.paths(&start, &evaders).unwrap();
            let mut game = corral_core::Game::new(&s, seed).unwrap();
            let mut actions = [Vec2::ZERO; 4];
            while !game.state().done() {
                corral_core::GreedyPursuit::default()
                    .act(&s, game.state(), &mut actions)
                    .unwrap();
                game.step(&actions).unwrap();
                let st = game.state();
                for (j, e) in st.evaders().iter().enumerate() {
                    if st.capture_step(j).is_none_or(|c| c == st.step()) {
                        assert_eq!(*e, paths.evaders[j][st.step()], "seed {seed}, evader {j}");
                    }
                }
            }
        }
    }
}

#[test]
fn oracle_bound_is_never_above_greedy_pursuit() {
    let cells = [
        scenario(3, 1, EvaderKind::Nonlinear, 0.7),
        scenario(4, 2, EvaderKind::Nonlinear, 0.7),
        scenario(3, 1, EvaderKind::Nonlinear, 0.95),
        scenario(4, 2, EvaderKind::Nonlinear, 0.95),
        obstacle_scenario(EvaderKind::Nonlinear),
    ];
    for s in &cells {
        let oracle = Oracle::new(s).unwrap();
        for seed in EVAL_SEED..EVAL_SEED + 300 {
            let greedy = trial(s, Policy::Greedy, seed).unwrap();
            let bound = oracle.bound(s, seed).unwrap();
            if greedy.success {
                let b = bound.expect("greedy captured, so the bound must exist");
                assert!(
                    b <= greedy.steps,
                    "seed {seed}: bound {b} > greedy {}",
                    greedy.steps
                );
            }
        }
        let summary = oracle_summary(s, 100, EVAL_SEED).unwrap();
        assert_eq!(summary.trials, 100);
        assert!(summary.capturable > 0 && summary.mean_steps > 1.0);
    }
    assert!(oracle_bound(&scenario(3, 1, EvaderKind::Greedy, 0.7), 0).is_err());
}

#[test]
fn planner_captures_whenever_greedy_does_and_sooner() {
    for (s, seeds) in [
        (scenario(3, 1, EvaderKind::Greedy, 0.7), 40),
        (scenario(4, 2, EvaderKind::Greedy, 0.7), 8),
        (scenario(3, 1, EvaderKind::Greedy, 0.95), 20),
        (obstacle_scenario(EvaderKind::Greedy), 6),
    ] {
        let planner = Planner::new(&s);
        let (mut greedy_steps, mut planner_steps) = (0, 0);
        for seed in EVAL_SEED..EVAL_SEED + seeds {
            let g = trial(&s, Policy::Greedy, seed).unwrap();
            let p = trial(&s, Policy::Pilot(&planner), seed).unwrap();
            if g.success {
                assert!(
                    p.success,
                    "seed {seed}: greedy captured, the planner did not"
                );
                greedy_steps += g.steps;
                planner_steps += p.steps;
            }
        }
        assert!(
            planner_steps < greedy_steps,
            "planner {planner_steps} vs greedy {greedy_steps} steps"
        );
    }
}

/// Two pursuers side by side and two evaders, the near one up and to the
/// left of both, as the state of `s` (two pursuers, two evaders); checks
/// that greedy pursuit sends both to that evader (0).
fn both_nearer_evader_0(s: &Scenario) -> State {
    let v = Vec2::new;
    let state = State::from_positions(
        s,
        &[v(-0.05, 0.0), v(0.05, 0.0)],
        &[v(-0.45, 0.6), v(0.6, -0.6)],
    )
    .unwrap();
    greedy_sends_both_to_evader_0(s, &state);
    state
}

fn greedy_sends_both_to_evader_0(s: &Scenario, state: &State) {
    let mut g = [Vec2::ZERO; 2];
    corral_core::GreedyPursuit::default()
        .act(s, state, &mut g)
        .unwrap();
    let toward = |i: usize| (state.evaders()[0] - state.pursuers()[i]).normalize();
    assert!(g[0].dot(toward(0)) > 0.999 && g[1].dot(toward(1)) > 0.999);
}

/// Two pursuers both nearer one evader: greedy pursuit sends both after it,
/// the planner over target choices alone sends one after each, and flies
/// greedy pursuit's command at the evader it chose.
#[test]
fn the_planner_over_target_choices_splits_the_team() {
    let s = scenario(2, 2, EvaderKind::Greedy, 0.7);
    let state = both_nearer_evader_0(&s);
    let mut planner = Planner::new(&s);
    planner.targets_only = true;
    let mut targets = [None; 2];
    planner.targets(&s, &state, &mut targets).unwrap();
    let toward = |i: usize, j: usize| (state.evaders()[j] - state.pursuers()[i]).normalize();
    assert!(
        targets[0].is_some() && targets[1].is_some() && targets[0] != targets[1],
        "{targets:?}"
    );
    let mut a = [Vec2::ZERO; 2];
    planner.act(&s, &state, &mut a).unwrap();
    for (i, t) in targets.iter().enumerate() {
        assert!(a[i].dot(toward(i, t.unwrap())) > 0.9999, "{a:?}");
    }
    // One slot per pursuer, or an error.
    assert!(planner.targets(&s, &state, &mut [None; 3]).is_err());
}

#[test]
fn planner_and_aapc_refuse_bad_calls_and_repeat_themselves() {
    let greedy = scenario(3, 1, EvaderKind::Greedy, 0.7);
    let nonlinear = scenario(3, 1, EvaderKind::Nonlinear, 0.7);
    let mut evaders = Evaders::for_scenario(&greedy);
    let state = State::reset(&greedy, &mut evaders, 3).unwrap();
    let mut a = [Vec2::ZERO; 3];
    let mut b = [Vec2::ZERO; 3];
    let pilots: [&dyn Pilot; 2] = [&Planner::new(&greedy), &Aapc::default()];
    for pilot in pilots {
        pilot.act(&greedy, &state, &mut a).unwrap();
        pilot.act(&greedy, &state, &mut b).unwrap();
        assert_eq!(a, b);
        assert!(pilot.act(&greedy, &state, &mut a[..2]).is_err());
    }
    assert!(
        Planner::new(&nonlinear)
            .act(&nonlinear, &state, &mut a)
            .is_err()
    );
}

#[test]
fn aapc_keeps_off_obstacles_and_beats_greedy_among_them() {
    let s = obstacle_scenario(EvaderKind::Greedy);
    let aapc = Aapc::default();
    let trials = 200;
    let g = evaluate(&s, Policy::Greedy, trials, EVAL_SEED, 1, &|_| {}).unwrap();
    let a = evaluate(&s, Policy::Pilot(&aapc), trials, EVAL_SEED, 1, &|_| {}).unwrap();
    assert!(
        a.successes > g.successes,
        "AAPC {} vs greedy {} successes",
        a.successes,
        g.successes
    );
    let mut touches = 0;
    let mut actions = [Vec2::ZERO; 4];
    for seed in EVAL_SEED..EVAL_SEED + 50 {
        let mut game = corral_core::Game::new(&s, seed).unwrap();
        while !game.state().done() {
            aapc.act(&s, game.state(), &mut actions).unwrap();
            touches += game.step(&actions).unwrap().pursuer_obstacle.count_ones();
        }
    }
    assert_eq!(touches, 0, "AAPC pursuers touched obstacles");
}

/// The interceptor's hand-built cases. One pursuer behind an evader that
/// runs straight on (eq. 8 with the base along +x at step 1 of a game
/// whose path offset is small): it aims ahead of the evader, not at it.
/// Two pursuers side by side and two evaders, the near one to the left of
/// both: greedy pursuit sends both left; the interceptor splits them.
#[test]
fn the_interceptor_leads_its_evader_and_splits_the_team() {
    let s = scenario(2, 2, EvaderKind::Nonlinear, 0.7);
    // Step 1, reached from the start: the evaders' last move shows their path.
    let mut evaders = Evaders::for_scenario(&s);
    let mut state = both_nearer_evader_0(&s);
    corral_core::step(&s, &mut state, &mut evaders, &[Vec2::ZERO; 2]).unwrap();
    let interceptor = Interceptor::new(&s).unwrap();
    let mut a = [Vec2::ZERO; 2];
    interceptor.act(&s, &state, &mut a).unwrap();
    // Greedy pursuit still sends both to evader 0, the nearer to each.
    greedy_sends_both_to_evader_0(&s, &state);
    let toward = |i: usize, j: usize| (state.evaders()[j] - state.pursuers()[i]).normalize();
    // The interceptor sends one pursuer to each evader.
    let goes_for = |i: usize| {
        if a[i].dot(toward(i, 0)) > a[i].dot(toward(i, 1)) {
            0
        } else {
            1
        }
    };
    assert_ne!(goes_for(0), goes_for(1), "{a:?}");
    // And leads: its aim is not the evader's position but ahead on its path.
    for (i, aim) in a.iter().enumerate() {
        let j = goes_for(i);
        assert!(
            aim.dot(toward(i, j)) < 0.9999,
            "pursuer {i} aims straight at {j}"
        );
        assert!((aim.length() - 1.0).abs() < 1e-5);
    }
    // Greedy evaders are not its game; a state of another scenario is refused.
    assert!(Interceptor::new(&scenario(2, 2, EvaderKind::Greedy, 0.7)).is_err());
    let other = scenario(3, 1, EvaderKind::Nonlinear, 0.7);
    let mut e3 = Evaders::for_scenario(&other);
    let s3 = State::reset(&other, &mut e3, 1).unwrap();
    assert!(interceptor.act(&other, &s3, &mut [Vec2::ZERO; 3]).is_err());
}

/// Over many trials against nonlinear evaders the interceptor captures
/// whenever greedy pursuit does, sooner on the whole, and never before the
/// oracle's bound (it is a real team).
#[test]
fn the_interceptor_beats_greedy_pursuit_and_respects_the_bound() {
    for (s, seeds) in [
        (scenario(3, 1, EvaderKind::Nonlinear, 0.7), 60),
        (scenario(4, 2, EvaderKind::Nonlinear, 0.7), 60),
        (scenario(4, 2, EvaderKind::Nonlinear, 0.95), 60),
    ] {
        let interceptor = Interceptor::new(&s).unwrap();
        let oracle = Oracle::new(&s).unwrap();
        let (mut greedy_steps, mut its_steps) = (0, 0);
        for seed in EVAL_SEED..EVAL_SEED + seeds {
            let g = trial(&s, Policy::Greedy, seed).unwrap();
            let t = trial(&s, Policy::Pilot(&interceptor), seed).unwrap();
            if let Some(b) = oracle.bound(&s, seed).unwrap()
                && t.success
            {
                assert!(b <= t.steps, "seed {seed}: {} steps, bound {b}", t.steps);
            }
            if g.success {
                assert!(
                    t.success,
                    "seed {seed}: greedy captured, the interceptor did not"
                );
            }
            greedy_steps += if g.success {
                g.steps
            } else {
                s.params().step_limit
            };
            its_steps += if t.success {
                t.steps
            } else {
                s.params().step_limit
            };
        }
        assert!(
            its_steps < greedy_steps,
            "interceptor {its_steps} vs greedy {greedy_steps} steps"
        );
    }
}

/// One horizontal wall across the middle of an open 2 x 2 arena, with the
/// given evaders.
fn walled(n: usize, m: usize, kind: EvaderKind) -> Scenario {
    let wall = Obstacle::polygon(&[
        Vec2::new(-0.5, -0.02),
        Vec2::new(0.5, -0.02),
        Vec2::new(0.5, 0.02),
        Vec2::new(-0.5, 0.02),
    ])
    .unwrap();
    Scenario::new(&ScenarioParams::new(n, m, kind), &[wall]).unwrap()
}

/// The roadmap's hand-built cases: a clear line is the route; across the
/// wall the route goes round one end, as long as the two legs by that
/// end's corner, and its first leg is clear; the open arena has no corners.
#[test]
fn the_roadmap_goes_round_a_wall() {
    let v = Vec2::new;
    let s = walled(1, 1, EvaderKind::Greedy);
    let map = Roadmap::new(&s);
    assert_eq!(map.corners().len(), 4);
    let clear = map.route(v(-0.8, -0.3), v(-0.8, 0.3));
    assert_eq!(clear.toward, v(-0.8, 0.3));
    assert!((clear.length - 0.6).abs() < 1e-6);
    let (from, to) = (v(0.3, -0.3), v(0.3, 0.3));
    let round = map.route(from, to);
    // The nearer end is at x = 0.5; its corners stand 0.03 off both faces.
    let (low, high) = (v(0.53, -0.05), v(0.53, 0.05));
    let by_hand = (low - from).length() + (high - low).length() + (to - high).length();
    assert!(
        (round.length - by_hand).abs() < 1e-4,
        "{round:?}, {by_hand}"
    );
    assert!((round.toward - low).length() < 1e-5, "{round:?}");
    assert!(!s.blocked(from, round.toward - from));
    let heading = map.heading(from, to);
    assert!(heading.x > 0.5 && (heading.length() - 1.0).abs() < 1e-5);
    assert!(map.fits(&s) && !map.fits(&scenario(1, 1, EvaderKind::Greedy, 0.7)));
    assert!(
        Roadmap::new(&scenario(1, 1, EvaderKind::Greedy, 0.7))
            .corners()
            .is_empty()
    );
}

/// The host's roadmap answers as the core's routes (the ones in the
/// observation) do, but where its grid of cells rounds what a point sees:
/// over random pairs in the obstacle presets, at most one route round an
/// obstacle in 20 differs (3% of them did when this was written).
#[test]
fn the_roadmap_agrees_with_the_cores_routes() {
    let mut rng = corral_core::Rng::new(3);
    for preset in ["4v2-obstacles", "4v2-corridors"] {
        let s = load(preset, None).unwrap().scenario;
        let map = Roadmap::new(&s);
        assert_eq!(map.corners(), s.corners().collect::<Vec<_>>());
        let (mut same, mut pairs, mut round) = (0, 0, 0);
        while pairs < 2000 {
            let mut point = || Vec2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            let (from, to) = (point(), point());
            if s.obstacles()
                .iter()
                .any(|o| o.contains(from) || o.contains(to))
            {
                continue;
            }
            pairs += 1;
            round += usize::from(s.blocked(from, to - from));
            let (host, core) = (map.route(from, to), s.route(from, to));
            same += usize::from((host.length - core.length).abs() < 1e-4);
        }
        assert!(round > 200, "{preset}: only {round} pairs are blocked");
        assert!(
            pairs - same <= round / 20,
            "{preset}: {} of {round} routes round obstacles differ",
            pairs - same
        );
    }
}

/// Both teachers, facing an evader straight across the wall, head for the
/// wall's nearer end rather than into it; and the planner, made for the
/// open arena, refuses the walled one.
#[test]
fn the_teachers_go_round_a_wall_they_face() {
    let v = Vec2::new;
    let pursuer = [v(0.3, -0.3)];
    let greedy = walled(1, 1, EvaderKind::Greedy);
    let state = State::from_positions(&greedy, &pursuer, &[v(0.3, 0.3)]).unwrap();
    let mut a = [Vec2::ZERO];
    Planner::new(&greedy).act(&greedy, &state, &mut a).unwrap();
    assert!(
        a[0].x > 0.3 && !greedy.blocked(pursuer[0], a[0] * 0.05),
        "{a:?}"
    );
    let open = scenario(1, 1, EvaderKind::Greedy, 0.7);
    assert!(Planner::new(&open).act(&greedy, &state, &mut a).is_err());

    let nonlinear = walled(1, 1, EvaderKind::Nonlinear);
    let mut evaders = Evaders::for_scenario(&nonlinear);
    let mut state = State::from_positions(&nonlinear, &pursuer, &[v(0.3, 0.3)]).unwrap();
    corral_core::step(&nonlinear, &mut state, &mut evaders, &[Vec2::ZERO]).unwrap();
    Interceptor::new(&nonlinear)
        .unwrap()
        .act(&nonlinear, &state, &mut a)
        .unwrap();
    let p = state.pursuers()[0];
    assert!(!nonlinear.blocked(p, a[0] * 0.05), "{a:?}");
    assert!(a[0].x.abs() > 0.3, "{a:?}");
}

/// Among the corridors (`4v2-corridors`), greedy pursuit gets stuck behind
/// the walls; the planner, routing round them, captures in nearly every
/// trial and more often.
#[test]
fn the_planner_routes_round_the_corridors() {
    let s = load("4v2-corridors", None).unwrap().scenario;
    let planner = Planner::new(&s);
    let (mut greedy, mut planned) = (0, 0);
    for seed in EVAL_SEED..EVAL_SEED + 12 {
        greedy += usize::from(trial(&s, Policy::Greedy, seed).unwrap().success);
        planned += usize::from(trial(&s, Policy::Pilot(&planner), seed).unwrap().success);
    }
    assert!(
        planned >= 11 && planned > greedy,
        "planner {planned}, greedy {greedy} of 12"
    );
}
