//! The game in Q12.20 fixed point against the same game in f32: one generic
//! implementation, so episodes should end alike but for rounding.

use corral_core::{
    EvaderKind, Fixed, FixedVec2, Game, GreedyPursuit, Obstacle, Real, Scenario, ScenarioParams,
    State, StepError, Vec2, Vector,
};

/// How an episode of greedy pursuit ended: (steps, success).
fn play<S: Real>(scenario: &Scenario<S>, seed: u64) -> (usize, bool) {
    let mut game = Game::new(scenario, seed).unwrap();
    let mut actions = [S::Vec::ZERO; 8];
    let n = scenario.pursuers();
    while !game.state().done() {
        GreedyPursuit::default()
            .act(scenario, game.state(), &mut actions[..n])
            .unwrap();
        game.step(&actions[..n]).unwrap();
    }
    (game.state().step(), game.state().success())
}

fn agreement(scenario: &Scenario, seeds: u64) -> u64 {
    let fixed = scenario.convert::<Fixed>().unwrap();
    (0..seeds)
        .filter(|s| play(scenario, *s) == play(&fixed, *s))
        .count() as u64
}

#[test]
fn fixed_point_episodes_capture_at_the_f32_step_in_99_percent_of_seeds() {
    for (n, m) in [(3, 1), (4, 2)] {
        for kind in [EvaderKind::Greedy, EvaderKind::Nonlinear] {
            let sc = Scenario::new(&ScenarioParams::new(n, m, kind), &[]).unwrap();
            let same = agreement(&sc, 1000);
            assert!(same >= 990, "{n}v{m} {kind:?}: {same} of 1000 agree");
        }
    }
}

#[test]
fn fixed_point_handles_obstacles() {
    let obstacles = [
        Obstacle::circle(Vec2::new(0.3, 0.2), 0.2).unwrap(),
        Obstacle::polygon(&[
            Vec2::new(-0.5, -0.5),
            Vec2::new(-0.2, -0.5),
            Vec2::new(-0.3, -0.1),
        ])
        .unwrap(),
    ];
    for kind in [EvaderKind::Greedy, EvaderKind::Nonlinear] {
        let sc = Scenario::new(&ScenarioParams::new(4, 2, kind), &obstacles).unwrap();
        let same = agreement(&sc, 200);
        // Sliding along a surface amplifies rounding more than open play.
        assert!(same >= 180, "{kind:?} with obstacles: {same} of 200 agree");
    }
}

#[test]
fn the_first_steps_stay_within_a_few_units_of_the_last_place() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Nonlinear), &[]).unwrap();
    let fx = sc.convert::<Fixed>().unwrap();
    let (mut a, mut b) = (Game::new(&sc, 5).unwrap(), Game::new(&fx, 5).unwrap());
    let mut worst = 0f32;
    for _ in 0..10 {
        let mut act_a = [Vec2::ZERO; 3];
        GreedyPursuit::default()
            .act(&sc, a.state(), &mut act_a)
            .unwrap();
        let act_b = act_a.map(FixedVec2::from_vec2);
        a.step(&act_a).unwrap();
        b.step(&act_b).unwrap();
        for (p, q) in a.state().pursuers().iter().zip(b.state().pursuers()) {
            worst = worst.max((*p - q.to_vec2()).length());
        }
        for (p, q) in a.state().evaders().iter().zip(b.state().evaders()) {
            worst = worst.max((*p - q.to_vec2()).length());
        }
    }
    // One unit is 2^-20 (about 1e-6); ten steps of rounding stay far below
    // anything the game can see.
    assert!(worst < 2e-5, "largest gap {worst}");
}

/// fuzz/regressions/fixed_point/dot-overflow: the squared length of
/// (MIN, MIN) overflowed the i64 sum of the two products.
#[test]
fn sums_of_products_saturate_instead_of_overflowing() {
    let min = Fixed::from_bits(i32::MIN);
    let v = FixedVec2::new(min, min);
    assert_eq!(v.length_squared().to_bits(), i32::MAX);
    assert_eq!(v.dot(-v).to_bits(), i32::MIN);
    assert_eq!(v.perp_dot(FixedVec2::new(min, -min)).to_bits(), i32::MIN);
    assert_eq!(
        v.length().to_bits(),
        Fixed::from_bits(i32::MAX).sqrt().to_bits()
    );
}

#[test]
fn out_of_range_values_are_errors_not_wraparounds() {
    let big = ScenarioParams {
        arena_width: 40.0,
        arena_height: 40.0,
        ..ScenarioParams::new(3, 1, EvaderKind::Greedy)
    };
    let e = Scenario::new(&big, &[])
        .unwrap()
        .convert::<Fixed>()
        .unwrap_err();
    assert_eq!(e.field, "arena_width", "{e}");
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[])
        .unwrap()
        .convert::<Fixed>()
        .unwrap();
    let mut game = Game::new(&sc, 1).unwrap();
    // A command too long for Q12.20 saturates, which counts as not finite.
    let huge = FixedVec2::from_vec2(Vec2::new(1e6, 0.0));
    let err = game
        .step(&[huge, FixedVec2::ZERO, FixedVec2::ZERO])
        .unwrap_err();
    assert_eq!(err, StepError::NonFiniteAction { pursuer: 0 });
    // A long one that fits is limited to the unit disk, as in f32.
    let start = [
        FixedVec2::ZERO,
        FixedVec2::X * Fixed::from_f32(0.5),
        -FixedVec2::X * Fixed::from_f32(0.5),
    ];
    let evader = [FixedVec2::from_vec2(Vec2::new(0.0, 0.8))];
    let mut state = State::from_positions(&sc, &start, &evader).unwrap();
    let long = FixedVec2::from_vec2(Vec2::new(300.0, 400.0));
    corral_core::step(
        &sc,
        &mut state,
        &mut corral_core::Evaders::for_scenario(&sc),
        &[long, FixedVec2::ZERO, FixedVec2::ZERO],
    )
    .unwrap();
    let moved = state.pursuers()[0].to_vec2();
    let expected = Vec2::new(0.6, 0.8) * sc.pursuer_step().to_f32();
    assert!(
        (moved - expected).length() < 1e-5,
        "moved {moved}, expected {expected}"
    );
    assert!(game.state().pursuers().iter().all(|p| p.is_finite()));
}

#[test]
fn fixed_point_observations_match_f32_to_the_last_places() {
    let obstacles = [Obstacle::circle(Vec2::new(0.3, 0.2), 0.2).unwrap()];
    let sc = Scenario::new(&ScenarioParams::new(4, 2, EvaderKind::Greedy), &obstacles).unwrap();
    let fx = sc.convert::<Fixed>().unwrap();
    let (a, b) = (Game::new(&sc, 9).unwrap(), Game::new(&fx, 9).unwrap());
    let (mut oa, mut ob) = ([0f32; 32], [Fixed::ZERO; 32]);
    for i in 0..4 {
        let len = a.observe(i, &mut oa).unwrap();
        assert_eq!(b.observe(i, &mut ob).unwrap(), len);
        for (k, (x, y)) in oa[..len].iter().zip(&ob[..len]).enumerate() {
            assert!(
                (x - y.to_f32()).abs() < 1e-4,
                "pursuer {i} value {k}: {x} vs {y:?}"
            );
        }
    }
}
