//! Greedy pursuit played on the core's game: one traced episode and a summary
//! over many seeded episodes.

use anyhow::{Context, Result};
use corral_core::{Game, GreedyPursuit, MAX_PURSUERS, Scenario, Vec2};

/// How one episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outcome {
    /// Every evader was captured within the step limit.
    pub success: bool,
    /// Steps played.
    pub steps: usize,
}

/// Plays one episode from `seed` with greedy pursuit; `trace` sees the game
/// after every step.
pub fn play(scenario: &Scenario, seed: u64, mut trace: impl FnMut(&Game<'_>)) -> Result<Outcome> {
    let mut game = Game::new(scenario, seed).context("placing the agents")?;
    let mut actions = [Vec2::ZERO; MAX_PURSUERS];
    let actions = &mut actions[..scenario.pursuers()];
    let policy = GreedyPursuit::default();
    while !game.state().done() {
        policy.act(scenario, game.state(), actions)?;
        game.step(actions)?;
        trace(&game);
    }
    Ok(Outcome {
        success: game.state().success(),
        steps: game.state().step(),
    })
}

/// Success rate and capture time over many episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Episodes played.
    pub episodes: usize,
    /// Episodes in which every evader was captured.
    pub successes: usize,
    /// Mean steps over the successful episodes.
    pub mean_capture_steps: f64,
}

/// Plays `episodes` episodes with seeds `seed, seed + 1, ...`.
pub fn summarise(scenario: &Scenario, seed: u64, episodes: usize) -> Result<Summary> {
    let mut successes = 0;
    let mut steps = 0usize;
    for k in 0..episodes as u64 {
        let outcome = play(scenario, seed.wrapping_add(k), |_| {})?;
        if outcome.success {
            successes += 1;
            steps += outcome.steps;
        }
    }
    let mean_capture_steps = if successes > 0 {
        steps as f64 / successes as f64
    } else {
        f64::NAN
    };
    Ok(Summary {
        episodes,
        successes,
        mean_capture_steps,
    })
}
