//! What each evader strategy does in open space, at a wall, in a corner and
//! at an obstacle, and that obstacles cannot be tunnelled through.

use corral_core::{
    EvaderKind, EvaderStrategy, Evaders, GreedyEscape, NonlinearPath, Obstacle, Rng, Scenario,
    ScenarioParams, State, Vec2, step,
};

fn params(kind: EvaderKind) -> ScenarioParams {
    let mut p = ScenarioParams::new(1, 1, kind);
    p.step_limit = 500;
    // A tiny capture radius, so the idle pursuer does not end long runs.
    p.capture_radius = 1e-4;
    p.min_start_distance = 1e-4;
    p
}

/// Eq. 8 in closed form, for comparison.
fn theta(base: f32, t: f32) -> f32 {
    use std::f32::consts::PI;
    let delta =
        0.6 * (0.5 * t).sin() + 0.4 * (1.2 * t).cos() + 0.3 * (3.0 * t).sin() * (2.5 * t).cos();
    base + PI / 4.0 * delta + 0.1 * (0.3 * t).sin() * PI
}

fn wrap(a: f32) -> f32 {
    (a + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI
}

#[test]
fn nonlinear_heading_follows_eq_8_in_open_space() {
    // An arena so large that no wall is reached.
    let mut p = params(EvaderKind::Nonlinear);
    p.arena_width = 1000.0;
    p.arena_height = 1000.0;
    let sc = Scenario::new(&p, &[]).unwrap();
    let mut state = State::from_positions(&sc, &[Vec2::new(400.0, 400.0)], &[Vec2::ZERO]).unwrap();
    let mut ev = NonlinearPath::default();
    ev.reset(&sc, &state, &mut Rng::new(11));
    let b = ev.base_directions()[0];
    let base = b.y.atan2(b.x);
    for k in 0..200 {
        let t = k as f32 * p.dt;
        let before = state.evaders()[0];
        step(&sc, &mut state, &mut ev, &[Vec2::ZERO]).unwrap();
        let moved = state.evaders()[0] - before;
        assert!(
            (moved.length() - sc.evader_step()).abs() < 1e-5,
            "full speed"
        );
        let got = moved.y.atan2(moved.x);
        assert!(
            wrap(got - theta(base, t)).abs() < 1e-3,
            "step {k}: {got} vs {}",
            theta(base, t)
        );
    }
}

#[test]
fn nonlinear_evader_bounces_off_walls_and_never_sticks_in_a_corner() {
    let sc = Scenario::new(&params(EvaderKind::Nonlinear), &[]).unwrap();
    let half = sc.half_extent();
    for seed in 0..100 {
        let mut state = State::from_positions(&sc, &[Vec2::new(1.0, -1.0)], &[Vec2::ZERO]).unwrap();
        let mut ev = NonlinearPath::default();
        ev.reset(&sc, &state, &mut Rng::new(seed));
        let mut in_corner = 0;
        while !state.done() {
            let info = step(&sc, &mut state, &mut ev, &[Vec2::ZERO]).unwrap();
            let e = state.evaders()[0];
            let moved = (e - state.prev_evaders()[0]).length();
            // Reflection happens before the wall is reached: always full speed.
            assert!(
                (moved - sc.evader_step()).abs() < 1e-5,
                "seed {seed}: slowed to {moved}"
            );
            assert_eq!(info.evader_wall, 0, "seed {seed}: ran into a wall");
            let near = |v: f32, h: f32| h - v.abs() < 0.05;
            if near(e.x, half.x) && near(e.y, half.y) {
                in_corner += 1;
            }
        }
        assert_eq!(state.step(), 500, "seed {seed}: ended early");
        assert!(in_corner < 10, "seed {seed}: {in_corner} steps in a corner");
    }
}

#[test]
fn nonlinear_evader_reflects_off_obstacles() {
    let obstacle = Obstacle::circle(Vec2::ZERO, 0.3).unwrap();
    let sc = Scenario::new(&params(EvaderKind::Nonlinear), &[obstacle]).unwrap();
    for seed in 0..50 {
        let mut state =
            State::from_positions(&sc, &[Vec2::new(1.0, 1.0)], &[Vec2::new(-0.6, 0.0)]).unwrap();
        let mut ev = NonlinearPath::default();
        ev.reset(&sc, &state, &mut Rng::new(seed));
        while !state.done() {
            let info = step(&sc, &mut state, &mut ev, &[Vec2::ZERO]).unwrap();
            assert_eq!(info.evader_obstacle, 0, "seed {seed}: touched the obstacle");
            assert!(obstacle.distance(state.evaders()[0]) > 0.0);
        }
        assert_eq!(state.step(), 500, "seed {seed}: ended early");
    }
}

fn greedy_step(sc: &Scenario, pursuer: Vec2, evader: Vec2) -> Vec2 {
    let mut state = State::from_positions(sc, &[pursuer], &[evader]).unwrap();
    step(sc, &mut state, &mut GreedyEscape, &[Vec2::ZERO]).unwrap();
    state.evaders()[0] - evader
}

#[test]
fn greedy_evader_runs_straight_away_in_open_space() {
    let sc = Scenario::new(&params(EvaderKind::Greedy), &[]).unwrap();
    let d = greedy_step(&sc, Vec2::new(0.1, 0.2), Vec2::new(0.4, 0.6));
    let want = Vec2::new(0.3, 0.4).normalize() * sc.evader_step();
    assert!((d - want).length() < 1e-6, "{d} vs {want}");
}

#[test]
fn greedy_evader_slides_along_a_wall_at_full_speed() {
    let sc = Scenario::new(&params(EvaderKind::Greedy), &[]).unwrap();
    // Pursuer below-left, evader against the right wall: keep the upward part.
    let d = greedy_step(&sc, Vec2::new(0.5, 0.0), Vec2::new(1.0, 0.2));
    assert!(
        d.x.abs() < 1e-6 && (d.y - sc.evader_step()).abs() < 1e-6,
        "{d}"
    );
    // Head-on into the wall: leave along it, on the side away from the pursuer.
    let d = greedy_step(&sc, Vec2::new(0.5, 0.19), Vec2::new(1.0, 0.2));
    assert!(
        d.x.abs() < 1e-6 && (d.y - sc.evader_step()).abs() < 1e-6,
        "{d}"
    );
}

#[test]
fn greedy_evader_leaves_a_corner() {
    let sc = Scenario::new(&params(EvaderKind::Greedy), &[]).unwrap();
    // Pursuer exactly on the corner's diagonal: both axes blocked.
    let d = greedy_step(&sc, Vec2::new(0.5, 0.5), Vec2::new(1.0, 1.0));
    assert!(
        (d.length() - sc.evader_step()).abs() < 1e-6,
        "stays in the corner: {d}"
    );
    // Slightly below the diagonal: leave along the top wall, away from it.
    let d = greedy_step(&sc, Vec2::new(0.5, 0.45), Vec2::new(1.0, 1.0));
    assert!(d.x < 0.0 && d.y.abs() < 1e-6, "{d}");
}

/// The axis-aligned rectangle from corner `(x0, y0)` to corner `(x1, y1)`,
/// its corners counter-clockwise from the first.
fn rectangle((x0, y0): (f32, f32), (x1, y1): (f32, f32)) -> Obstacle {
    Obstacle::polygon(&[
        Vec2::new(x0, y0),
        Vec2::new(x1, y0),
        Vec2::new(x1, y1),
        Vec2::new(x0, y1),
    ])
    .unwrap()
}

#[test]
fn greedy_evader_slides_round_an_obstacle() {
    let square = rectangle((0.2, -0.3), (0.6, 0.3));
    let sc = Scenario::new(&params(EvaderKind::Greedy), &[square]).unwrap();
    // The pursuer is straight behind; the obstacle is straight ahead.
    let e = Vec2::new(0.19, 0.05);
    let d = greedy_step(&sc, Vec2::new(-0.2, 0.05), e);
    assert!(
        (d.length() - sc.evader_step()).abs() < 1e-5,
        "stopped at the face: {d}"
    );
    assert!(d.x.abs() < 1e-5, "{d}");
    assert!(square.distance(e + d) > 0.0);
}

#[test]
fn fast_agents_do_not_tunnel_through_thin_obstacles() {
    let wall = rectangle((0.0, -0.9), (0.01, 0.9));
    let mut p = ScenarioParams::new(1, 1, EvaderKind::Greedy);
    p.pursuer_speed = 5.0; // 0.5 per step, fifty times the wall's thickness
    p.evader_speed = 0.0;
    let sc = Scenario::new(&p, &[wall]).unwrap();
    let mut state =
        State::from_positions(&sc, &[Vec2::new(-0.3, 0.0)], &[Vec2::new(0.9, 0.9)]).unwrap();
    let mut ev = Evaders::for_scenario(&sc);
    let dir = Vec2::new(1.0, 0.2).normalize();
    for _ in 0..5 {
        let info = step(&sc, &mut state, &mut ev, &[dir]).unwrap();
        assert!(
            state.pursuers()[0].x < 0.0,
            "tunnelled to {}",
            state.pursuers()[0]
        );
        if info.pursuer_obstacle != 0 {
            // Sliding: the tangential part of the motion is kept.
            assert!(state.pursuers()[0].y > state.prev_pursuers()[0].y);
        }
    }
}
