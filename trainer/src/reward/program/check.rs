//! The contract checks a program must pass before it trains: it compiles,
//! defines `reward`, and returns the same finite components at every sampled
//! state of the game.

use super::sandbox::{Program, ProgramError};
use super::state::ProgramState;
use crate::reward::RewardInput;
use corral_core::{Evaders, GreedyPursuit, Rng, Scenario, State, Vec2};

/// States to check a program on: whole episodes of `scenario` flown by
/// greedy pursuit and by random commands, from fixed seeds.
pub fn sample_states(
    scenario: &Scenario,
    episodes: usize,
    seed: u64,
) -> anyhow::Result<Vec<ProgramState>> {
    let n = scenario.pursuers();
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    for k in 0..episodes as u64 {
        let mut ev = Evaders::for_scenario(scenario);
        let mut state = State::reset(scenario, &mut ev, seed.wrapping_add(k))?;
        let mut actions = vec![Vec2::ZERO; n];
        while !state.done() {
            if k % 2 == 0 {
                GreedyPursuit::default().act(scenario, &state, &mut actions)?;
            } else {
                actions.iter_mut().for_each(|a| *a = rng.unit_vector());
            }
            let info = corral_core::step(scenario, &mut state, &mut ev, &actions)?;
            let input = RewardInput {
                scenario,
                state: &state,
                info: &info,
                actions: &actions,
            };
            out.push(ProgramState::of(&input));
        }
    }
    Ok(out)
}

/// The contract checks: compiles, defines `reward`, returns the same
/// component names at every state, right array lengths, finite values.
/// Returns the component names and each one's (min, mean, max) over `states`.
pub fn check(
    program: &Program,
    states: &[ProgramState],
) -> Result<Vec<(String, [f64; 3])>, ProgramError> {
    let mut names: Option<Vec<String>> = None;
    let mut stats: Vec<[f64; 3]> = Vec::new();
    let mut count = 0usize;
    for (k, s) in states.iter().enumerate() {
        let c = program.call(s).map_err(|e| ProgramError {
            message: format!("{} (sampled state {k})", e.message),
            ..e
        })?;
        match &names {
            None => {
                stats = vec![[f64::INFINITY, 0.0, f64::NEG_INFINITY]; c.names.len()];
                names = Some(c.names.clone());
            }
            Some(first) if *first != c.names => {
                return Err(ProgramError::plain(format!(
                    "`reward` returned components {:?} at sampled state {k}, but {:?} before: \
                     return the same names at every step",
                    c.names, first
                )));
            }
            Some(_) => {}
        }
        let n = s.n;
        for (ci, st) in stats.iter_mut().enumerate() {
            for v in &c.values[ci * n..(ci + 1) * n] {
                st[0] = st[0].min(*v);
                st[1] += v;
                st[2] = st[2].max(*v);
            }
        }
        count += n;
    }
    let names = names.ok_or_else(|| ProgramError::plain("no states to check the program on"))?;
    Ok(names
        .into_iter()
        .zip(stats)
        .map(|(name, [lo, sum, hi])| (name, [lo, sum / count.max(1) as f64, hi]))
        .collect())
}
