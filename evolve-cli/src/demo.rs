//! Greedy pursuit played on the core's game: one traced episode and a summary
//! over many seeded episodes, both through the trainer's evaluation.

use anyhow::Result;
use corral_core::{Game, Scenario};
use corral_trainer::sim::eval::{self, Trial};
use corral_trainer::sim::rollout::Policy;
use corral_trainer::sim::rollout::{Observer, Step};

/// Shows the game after every step to a closure.
struct Trace<F>(F);

impl<F: FnMut(&Game<'_>)> Observer for Trace<F> {
    fn step(&mut self, step: &Step<'_>) -> Result<()> {
        (self.0)(step.game);
        Ok(())
    }
}

/// Plays one episode from `seed` with greedy pursuit; `trace` sees the game
/// after every step.
pub fn play(scenario: &Scenario, seed: u64, trace: impl FnMut(&Game<'_>)) -> Result<Trial> {
    eval::trial_observed(scenario, Policy::Greedy, seed, &mut Trace(trace))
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
pub fn tally(scenario: &Scenario, seed: u64, episodes: usize) -> Result<Summary> {
    // The evaluation refuses zero trials; the demo reports them as none.
    if episodes == 0 {
        return Ok(Summary {
            episodes,
            successes: 0,
            mean_capture_steps: f64::NAN,
        });
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let r = eval::evaluate(scenario, Policy::Greedy, episodes, seed, threads, &|_| {})?;
    Ok(Summary {
        episodes,
        successes: r.successes,
        mean_capture_steps: r.mean_capture_steps,
    })
}
