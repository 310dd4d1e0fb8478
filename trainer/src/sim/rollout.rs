//! One episode played from a seed by a [`Policy`], shown step by step to an
//! [`Observer`]: the one game loop behind evaluation, the demo, recordings
//! and the Python rollouts.

use anyhow::{Context, Result};
use corral_core::{
    Actor, Game, GreedyPursuit, MAX_PURSUERS, ObservationLayout, Scenario, State, StepInfo, Vec2,
};

/// A team policy that sees the whole state: scripted baselines, planners
/// and learners whose policies are not actor files. It is shared by the
/// evaluation threads, so it keeps no state between calls.
pub trait Pilot: Sync {
    /// Writes one command per pursuer into `actions` (one entry each).
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()>;
}

/// Who flies the pursuers.
#[derive(Clone, Copy)]
pub enum Policy<'a> {
    /// Eq. 9.
    Greedy,
    /// Exported actors: one shared by the team, or one per pursuer.
    Actors(&'a [Actor<'a>]),
    /// Any other team policy.
    Pilot(&'a dyn Pilot),
}

/// One step of an episode as an [`Observer`] sees it.
#[derive(Clone, Copy)]
pub struct Step<'a> {
    /// The game after the step.
    pub game: &'a Game<'a>,
    /// What happened in the step.
    pub info: &'a StepInfo,
    /// The commands played, one per pursuer.
    pub actions: &'a [Vec2],
    /// Every pursuer's observation before the step, pursuer after pursuer,
    /// when the observer asks for them ([`Observer::OBSERVATIONS`]); empty
    /// otherwise.
    pub observations: &'a [f32],
}

/// Watches an episode. Evaluation plays millions of steps, so observations
/// are shown only to an observer that asks for them at compile time
/// ([`Observer::OBSERVATIONS`]): greedy and pilot rollouts of the others
/// never make them.
pub trait Observer {
    /// Whether [`Step::observations`] must be filled whatever the policy.
    const OBSERVATIONS: bool = false;

    /// Sees the game at step 0.
    fn reset(&mut self, _game: &Game<'_>) -> Result<()> {
        Ok(())
    }

    /// Sees every step, in order.
    fn step(&mut self, step: &Step<'_>) -> Result<()>;
}

/// Watches nothing.
impl Observer for () {
    fn step(&mut self, _: &Step<'_>) -> Result<()> {
        Ok(())
    }
}

/// Plays one episode of `scenario` from `seed` with `policy`, showing it to
/// `observer`, and returns the final state. Actors are not checked against
/// the scenario here (see [`crate::sim::eval::check_actors`]).
pub fn play<O: Observer>(
    scenario: &Scenario,
    policy: Policy<'_>,
    seed: u64,
    observer: &mut O,
) -> Result<State> {
    let n = scenario.pursuers();
    let mut game = Game::new(scenario, seed).context("placing the agents")?;
    let mut actions = [Vec2::ZERO; MAX_PURSUERS];
    let (width, observing) = match policy {
        Policy::Actors(a) => (a.iter().map(|a| a.scratch_len()).max().unwrap_or(0), true),
        Policy::Greedy | Policy::Pilot(_) => (0, O::OBSERVATIONS),
    };
    let len = ObservationLayout::for_scenario(scenario).len();
    let mut scratch = vec![0.0; width];
    let mut obs = vec![0.0; if observing { n * len } else { 0 }];
    observer.reset(&game)?;
    while !game.state().done() {
        if observing {
            game.observe_team(&mut obs)?;
        }
        match policy {
            Policy::Greedy => {
                GreedyPursuit::default().act(scenario, game.state(), &mut actions[..n])?
            }
            Policy::Pilot(p) => p.act(scenario, game.state(), &mut actions[..n])?,
            Policy::Actors(actors) => {
                for (i, (a, o)) in actions[..n]
                    .iter_mut()
                    .zip(obs.chunks_exact(len))
                    .enumerate()
                {
                    let actor = &actors[if actors.len() == 1 { 0 } else { i }];
                    *a = actor.act(o, &mut scratch)?;
                }
            }
        }
        let info = game.step(&actions[..n])?;
        observer.step(&Step {
            game: &game,
            info: &info,
            actions: &actions[..n],
            observations: if O::OBSERVATIONS { &obs } else { &[] },
        })?;
    }
    Ok(game.state().clone())
}
