//! Flying the pursuers: each observes and acts (the actor, or greedy
//! pursuit when the partition holds no usable actor), then the game steps.
//! No panic is reachable from here: every failure is an error value, logged,
//! and ends the episode.

use crate::config::{MAX_OBSERVATION, Num, NumGame, SCRATCH};
use crate::log;
use corral_core::{Actor, GreedyPursuit, MAX_PURSUERS, Real, Vector};

/// Who flies the pursuers.
pub enum Pilot<'a> {
    /// The actor from the partition.
    Actor(Actor<'a>),
    /// Greedy pursuit (eq. 9): the fallback.
    Greedy,
}

/// Commands of one step, one per pursuer.
pub type Actions = [<Num as Real>::Vec; MAX_PURSUERS];

/// Lets every pursuer act, then steps the game; `false` after logging a failure.
#[inline(never)]
pub fn step(
    game: &mut NumGame<'_>,
    pilot: &Pilot<'_>,
    actions: &mut [<Num as Real>::Vec],
    scratch: &mut [f32; SCRATCH],
) -> bool {
    match pilot {
        Pilot::Actor(actor) => {
            let mut obs = [Num::ZERO; MAX_OBSERVATION];
            let mut input = [0.0f32; MAX_OBSERVATION];
            for (i, a) in actions.iter_mut().enumerate() {
                let len = match game.observe(i, &mut obs) {
                    Ok(len) => len,
                    Err(e) => return fail("observing", &e),
                };
                let (Some(obs), Some(input)) = (obs.get(..len), input.get_mut(..len)) else {
                    return fail("observing", "observation longer than the buffer");
                };
                for (to, from) in input.iter_mut().zip(obs) {
                    *to = from.to_f32();
                }
                match actor.act(input, scratch) {
                    Ok(command) => *a = Vector::from_vec2(command),
                    Err(e) => return fail("inference", &e),
                }
            }
        }
        Pilot::Greedy => {
            if let Err(e) = GreedyPursuit::default().act(game.scenario(), game.state(), actions) {
                return fail("greedy pursuit", &e);
            }
        }
    }
    match game.step(actions) {
        Ok(_) => true,
        Err(e) => fail("stepping", &e),
    }
}

fn fail(what: &str, error: &(impl log::Loggable + ?Sized)) -> bool {
    log::error(what, error);
    false
}

#[cfg(not(feature = "measure"))]
/// One episode from `seed`, logging every command and its end; `false` if
/// it failed.
pub fn episode(pilot: &Pilot<'_>, scenario: &crate::config::BuildScenario<Num>, seed: u64) -> bool {
    let strategy = crate::config::Strategy::default();
    let mut game = match corral_core::Game::with_strategy(scenario, strategy, seed) {
        Ok(game) => game,
        Err(e) => return fail("placing the agents", &e),
    };
    let mut actions: Actions = [Vector::ZERO; MAX_PURSUERS];
    let actions = &mut actions[..scenario.pursuers().min(MAX_PURSUERS)];
    let mut scratch = [0.0; SCRATCH];
    while !game.state().done() {
        let t = game.state().step();
        if !step(&mut game, pilot, actions, &mut scratch) {
            return false;
        }
        for (i, a) in actions.iter().enumerate() {
            let a = a.to_vec2();
            log::command(t, i, a.x, a.y);
        }
    }
    let s = game.state();
    log::end(seed, s.step(), s.success());
    true
}
