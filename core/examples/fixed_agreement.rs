//! How often the Q12.20 game ends an episode of greedy pursuit at the same
//! step, with the same outcome, as the f32 game: `cargo run --release -p
//! corral-core --features fixed --example fixed_agreement [SEEDS]`.

use corral_core::{
    EvaderKind, Fixed, Game, GreedyPursuit, Obstacle, Real, Scenario, ScenarioParams, Vec2, Vector,
};

fn play<S: Real>(scenario: &Scenario<S>, seed: u64) -> (usize, bool) {
    let mut game = Game::new(scenario, seed).expect("placement");
    let mut actions = [S::Vec::ZERO; 8];
    let n = scenario.pursuers();
    while !game.state().done() {
        GreedyPursuit::default()
            .act(scenario, game.state(), &mut actions[..n])
            .expect("greedy pursuit");
        game.step(&actions[..n]).expect("step");
    }
    (game.state().step(), game.state().success())
}

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .map_or(1000, |s| s.parse().expect("SEEDS must be a number"));
    let obstacles = [
        Obstacle::circle(Vec2::new(0.3, 0.2), 0.2).expect("circle"),
        Obstacle::polygon(&[
            Vec2::new(-0.5, -0.5),
            Vec2::new(-0.2, -0.5),
            Vec2::new(-0.3, -0.1),
        ])
        .expect("triangle"),
    ];
    println!(
        "| scenario | evader | obstacles | same end step | mean steps f32 | mean steps Q12.20 |"
    );
    println!("|---|---|---|---|---|---|");
    for (n, m) in [(3, 1), (4, 2)] {
        for kind in [EvaderKind::Nonlinear, EvaderKind::Greedy] {
            for obs in [&obstacles[..0], &obstacles[..]] {
                let sc = Scenario::new(&ScenarioParams::new(n, m, kind), obs).expect("scenario");
                let fx = sc.convert::<Fixed>().expect("fits Q12.20");
                let (mut same, mut sum_f, mut sum_q) = (0, 0, 0);
                for seed in 0..seeds {
                    let (a, b) = (play(&sc, seed), play(&fx, seed));
                    same += u64::from(a == b);
                    sum_f += a.0;
                    sum_q += b.0;
                }
                println!(
                    "| {n}v{m} | {kind:?} | {} | {:.1}% | {:.2} | {:.2} |",
                    obs.len(),
                    100.0 * same as f64 / seeds as f64,
                    sum_f as f64 / seeds as f64,
                    sum_q as f64 / seeds as f64
                );
            }
        }
    }
}
