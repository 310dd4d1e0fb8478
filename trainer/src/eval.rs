//! Evaluation: many trials on fixed seeds, in parallel, for the greedy
//! baseline or exported actors, with success rate and capture time and their
//! 95% confidence intervals.

use anyhow::{Context, Result, bail};
use corral_core::{Actor, Game, GreedyPursuit, MAX_PURSUERS, Scenario, Vec2};
use serde::Serialize;

/// Who flies the pursuers.
#[derive(Clone, Copy, Debug)]
pub enum Policy<'a> {
    /// Eq. 9.
    Greedy,
    /// Exported actors: one shared by the team, or one per pursuer.
    Actors(&'a [Actor<'a>]),
}

/// What an evaluation found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalResult {
    /// Trials played.
    pub trials: usize,
    /// Trials in which every evader was captured within the step limit.
    pub successes: usize,
    /// `successes / trials`.
    pub success_rate: f64,
    /// Wilson 95% interval of the success rate.
    pub success_ci: [f64; 2],
    /// Mean steps of the successful trials.
    pub mean_capture_steps: f64,
    /// Normal 95% interval of the mean capture steps.
    pub capture_steps_ci: [f64; 2],
    /// Seed of the first trial (trial `k` uses `seed + k`).
    pub seed: u64,
}

fn check_actors(scenario: &Scenario, actors: &[Actor<'_>]) -> Result<()> {
    if actors.len() != 1 && actors.len() != scenario.pursuers() {
        bail!(
            "give one shared actor or one per pursuer ({}), not {}",
            scenario.pursuers(),
            actors.len()
        );
    }
    for (i, a) in actors.iter().enumerate() {
        a.check_scenario(scenario)
            .context("the actor does not fit the scenario")?;
        match (actors.len(), a.meta().agent) {
            (1, Some(k)) if scenario.pursuers() > 1 => bail!(
                "the actor was trained for pursuer {k} alone: give one actor per pursuer, in order"
            ),
            (n, Some(k)) if n > 1 && usize::from(k) != i => {
                bail!(
                    "actor {i} in the list was trained for pursuer {k}: give them in pursuer order"
                )
            }
            _ => {}
        }
    }
    Ok(())
}

/// Plays one trial; returns (success, steps).
pub fn trial(scenario: &Scenario, policy: Policy<'_>, seed: u64) -> Result<(bool, usize)> {
    let n = scenario.pursuers();
    let mut game = Game::new(scenario, seed)?;
    let mut actions = [Vec2::ZERO; MAX_PURSUERS];
    let width = match policy {
        Policy::Actors(a) => a
            .iter()
            .map(|a| a.scratch_len().max(a.observation_len()))
            .max()
            .unwrap_or(0),
        Policy::Greedy => 0,
    };
    let mut scratch = vec![0.0; width];
    let mut obs = vec![0.0; width];
    while !game.state().done() {
        match policy {
            Policy::Greedy => {
                GreedyPursuit::default().act(scenario, game.state(), &mut actions[..n])?
            }
            Policy::Actors(actors) => {
                for (i, a) in actions[..n].iter_mut().enumerate() {
                    let actor = &actors[if actors.len() == 1 { 0 } else { i }];
                    let len = game.observe(i, &mut obs)?;
                    *a = actor.act(&obs[..len], &mut scratch)?;
                }
            }
        }
        game.step(&actions[..n])?;
    }
    Ok((game.state().success(), game.state().step()))
}

/// Plays `trials` trials with seeds `seed..seed + trials` on `threads`
/// threads; the result does not depend on the thread count.
pub fn evaluate(
    scenario: &Scenario,
    policy: Policy<'_>,
    trials: usize,
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<EvalResult> {
    if trials == 0 {
        bail!("evaluation needs at least one trial");
    }
    if let Policy::Actors(a) = policy {
        check_actors(scenario, a)?;
    }
    let threads = threads.clamp(1, trials.max(1));
    let chunk = trials.div_ceil(threads);
    let outcomes: Vec<Result<Vec<(bool, usize)>>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    (t * chunk..((t + 1) * chunk).min(trials))
                        .map(|k| {
                            let r = trial(scenario, policy, seed + k as u64);
                            progress(1);
                            r
                        })
                        .collect()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("evaluation thread panicked"))
            .collect()
    });
    let mut steps = Vec::new();
    for part in outcomes {
        for (success, n) in part? {
            if success {
                steps.push(n as f64);
            }
        }
    }
    Ok(summarise(trials, &steps, seed))
}

fn summarise(trials: usize, steps: &[f64], seed: u64) -> EvalResult {
    let z = 1.96;
    let successes = steps.len();
    let n = trials.max(1) as f64;
    let p = successes as f64 / n;
    // Wilson score interval: sensible at 0% and 100% too.
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    let k = successes as f64;
    let mean = if successes > 0 {
        steps.iter().sum::<f64>() / k
    } else {
        f64::NAN
    };
    let var = if successes > 1 {
        steps.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (k - 1.0)
    } else {
        0.0
    };
    let se = (var / k.max(1.0)).sqrt();
    EvalResult {
        trials,
        successes,
        success_rate: p,
        success_ci: [(centre - half).max(0.0), (centre + half).min(1.0)],
        mean_capture_steps: mean,
        capture_steps_ci: [mean - z * se, mean + z * se],
        seed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_and_mean() {
        let r = summarise(4, &[10.0, 20.0, 30.0], 0);
        assert_eq!(r.successes, 3);
        assert!((r.success_rate - 0.75).abs() < 1e-12);
        assert!(r.success_ci[0] > 0.2 && r.success_ci[1] < 1.0);
        assert!((r.mean_capture_steps - 20.0).abs() < 1e-12);
        assert!(r.capture_steps_ci[0] < 20.0 && r.capture_steps_ci[1] > 20.0);
        let all = summarise(1000, &vec![5.0; 1000], 0);
        assert_eq!(all.success_ci[1], 1.0);
        assert!(all.success_ci[0] > 0.99);
    }
}
