//! Evaluation: many trials on fixed seeds, in parallel, for the greedy
//! baseline or exported actors, with success rate and capture time and their
//! 95% confidence intervals.

use crate::pool;
use crate::sim::rollout::{self, Observer, Policy, Step};
use anyhow::{Context, Result, bail};
use corral_core::{Actor, Game, MAX_PURSUERS, Scenario, Vec2};
use serde::{Deserialize, Serialize};

/// Seed of the first evaluation trial of `corral eval`, the evolution loop
/// and the Python package: apart from training's episode seeds.
pub const EVAL_SEED: u64 = 1 << 40;

/// What an evaluation found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalResult {
    /// Trials played.
    pub trials: usize,
    /// Trials in which every evader was captured within the step limit.
    pub successes: usize,
    /// `successes / trials`.
    pub success_rate: f64,
    /// Wilson 95% interval of the success rate.
    pub success_ci: [f64; 2],
    /// Mean steps of the successful trials (NaN without any; `null` in JSON).
    #[serde(with = "nan_as_null")]
    pub mean_capture_steps: f64,
    /// Normal 95% interval of the mean capture steps.
    #[serde(with = "nan_as_null")]
    pub capture_steps_ci: [f64; 2],
    /// Seed of the first trial (trial `k` uses `seed + k`).
    pub seed: u64,
    /// Mean pursuer-steps per trial ending in contact with a teammate.
    pub contacts_per_trial: f64,
    /// Share of the steps with a free evader at which the pursuers around
    /// it were bunched: all within a half-plane's third (a 120-degree arc).
    pub bunched_share: f64,
}

impl EvalResult {
    /// Mean steps over all trials, a failed trial counting as `step_limit`:
    /// a policy cannot look fast by failing the hard trials.
    pub fn steps_all(&self, step_limit: usize) -> f64 {
        let limit = step_limit as f64;
        if self.successes == 0 {
            return limit;
        }
        self.success_rate * self.mean_capture_steps + (1.0 - self.success_rate) * limit
    }
}

/// JSON has no NaN: serde_json writes it as `null`, which must read back as NaN
/// (a run with no capture has no mean capture time, and must still resume).
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(super) trait Nullable: Sized {
        type Json: Serialize + for<'de> Deserialize<'de>;
        fn to_json(&self) -> Self::Json;
        fn from_json(j: Self::Json) -> Self;
    }

    impl Nullable for f64 {
        type Json = Option<f64>;
        fn to_json(&self) -> Option<f64> {
            self.is_finite().then_some(*self)
        }
        fn from_json(j: Option<f64>) -> f64 {
            j.unwrap_or(f64::NAN)
        }
    }

    impl Nullable for [f64; 2] {
        type Json = [Option<f64>; 2];
        fn to_json(&self) -> Self::Json {
            self.map(|v| v.to_json())
        }
        fn from_json(j: Self::Json) -> Self {
            j.map(f64::from_json)
        }
    }

    pub(super) fn serialize<T: Nullable, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        v.to_json().serialize(s)
    }

    pub(super) fn deserialize<'de, T: Nullable, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        T::Json::deserialize(d).map(T::from_json)
    }
}

/// How one trial (an episode played on a seed) went.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Trial {
    /// Every evader captured.
    pub success: bool,
    /// Steps played.
    pub steps: usize,
    /// Pursuer-steps ending in contact with a teammate.
    pub contacts: usize,
    /// Steps at which the pursuers were bunched around the first free evader.
    pub bunched_steps: usize,
}

/// Whether the pursuers all lie within a 120-degree arc seen from `evader`:
/// the largest angular gap between neighbours is at least 240 degrees.
fn bunched(evader: Vec2, pursuers: &[Vec2]) -> bool {
    if pursuers.len() < 2 {
        return false;
    }
    let mut angles = [0.0f32; MAX_PURSUERS];
    for (a, p) in angles.iter_mut().zip(pursuers) {
        let d = *p - evader;
        *a = d.y.atan2(d.x);
    }
    let angles = &mut angles[..pursuers.len()];
    angles.sort_by(f32::total_cmp);
    let wrap = angles[0] + std::f32::consts::TAU - angles[angles.len() - 1];
    let widest = angles.windows(2).map(|w| w[1] - w[0]).fold(wrap, f32::max);
    widest >= 4.0 * std::f32::consts::FRAC_PI_3
}

/// Checks that `actors` fit `scenario`: one shared, or one per pursuer in
/// order, each trained for this game (its observations and every value its
/// file records, the starts among them: [`Actor::check_game`]).
pub fn check_actors(scenario: &Scenario, actors: &[Actor<'_>]) -> Result<()> {
    if actors.len() != 1 && actors.len() != scenario.pursuers() {
        bail!(
            "give one shared actor or one per pursuer ({}), not {}",
            scenario.pursuers(),
            actors.len()
        );
    }
    for (i, a) in actors.iter().enumerate() {
        a.check_game(scenario)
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

/// Plays one trial.
pub fn trial(scenario: &Scenario, policy: Policy<'_>, seed: u64) -> Result<Trial> {
    trial_observed(scenario, policy, seed, &mut ())
}

/// Plays one trial, showing it to `observer` too.
pub fn trial_observed<O: Observer>(
    scenario: &Scenario,
    policy: Policy<'_>,
    seed: u64,
    observer: &mut O,
) -> Result<Trial> {
    let mut count = Count {
        trial: Trial::default(),
        inner: observer,
    };
    let end = rollout::play(scenario, policy, seed, &mut count)?;
    Ok(Trial {
        success: end.success(),
        steps: end.step(),
        ..count.trial
    })
}

/// Counts a trial's contacts and bunching while passing every step on.
struct Count<'o, O> {
    trial: Trial,
    inner: &'o mut O,
}

impl<O: Observer> Observer for Count<'_, O> {
    const OBSERVATIONS: bool = O::OBSERVATIONS;

    fn reset(&mut self, game: &Game<'_>) -> Result<()> {
        self.inner.reset(game)
    }

    fn step(&mut self, step: &Step<'_>) -> Result<()> {
        self.trial.contacts += step.info.teammate_contact.count_ones() as usize;
        let s = step.game.state();
        if let Some(j) = s.captured().iter().position(|c| !c) {
            self.trial.bunched_steps += usize::from(bunched(s.evaders()[j], s.pursuers()));
        }
        self.inner.step(step)
    }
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
    let outcomes = pool::map(threads, trials, |k| {
        let r = trial(scenario, policy, seed.wrapping_add(k as u64));
        progress(1);
        r
    });
    let mut steps = Vec::new();
    let (mut contacts, mut bunched_steps, mut free_steps) = (0, 0, 0);
    for t in outcomes {
        let t = t?;
        if t.success {
            steps.push(t.steps as f64);
        }
        contacts += t.contacts;
        bunched_steps += t.bunched_steps;
        free_steps += t.steps;
    }
    let mut r = summarise(trials, &steps, seed);
    r.contacts_per_trial = contacts as f64 / trials as f64;
    r.bunched_share = bunched_steps as f64 / free_steps.max(1) as f64;
    Ok(r)
}

/// The result of `trials` trials of which those in `steps` (their step
/// counts) succeeded; contacts and bunching are left at zero.
pub fn summarise(trials: usize, steps: &[f64], seed: u64) -> EvalResult {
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
        contacts_per_trial: 0.0,
        bunched_share: 0.0,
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

    #[test]
    fn a_result_without_captures_survives_json() {
        let none = summarise(10, &[], 3);
        assert!(none.mean_capture_steps.is_nan());
        let text = serde_json::to_string(&none).unwrap();
        assert!(text.contains("\"mean_capture_steps\":null"), "{text}");
        let back: EvalResult = serde_json::from_str(&text).unwrap();
        assert!(back.mean_capture_steps.is_nan() && back.capture_steps_ci[1].is_nan());
        let some = summarise(4, &[10.0, 20.0], 3);
        let back: EvalResult =
            serde_json::from_str(&serde_json::to_string(&some).unwrap()).unwrap();
        assert_eq!(back, some);
    }

    #[test]
    fn bunching_is_all_pursuers_within_120_degrees() {
        let e = Vec2::ZERO;
        let at = |deg: f32| Vec2::from_angle(deg.to_radians());
        assert!(bunched(e, &[at(0.0), at(50.0), at(110.0)]));
        assert!(bunched(e, &[at(170.0), at(-170.0), at(-130.0)]));
        assert!(!bunched(e, &[at(0.0), at(120.0), at(240.0)]));
        assert!(!bunched(e, &[at(0.0), at(130.0)]));
        assert!(!bunched(e, &[at(0.0)]));
    }
}
