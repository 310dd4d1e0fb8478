//! The contract checks a program must pass before it trains: it compiles,
//! defines `reward`, and returns the same finite components at every sampled
//! state of the game.

use super::reward::ProgramReward;
use super::sandbox::{Limits, Program, ProgramError, thread_cpu_nanos};
use super::state::ProgramState;
use crate::reward::RewardInput;
use corral_core::{Evaders, GreedyPursuit, Rng, Scenario, State, StepInfo, Vec2};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// One step of a sampled episode: the game before it (state and evader
/// strategy), the commands played, and what the step did.
#[derive(Clone, Debug)]
pub struct SampledStep {
    /// The state before the step.
    pub before: State,
    /// The evaders' strategy before the step.
    pub evaders: Evaders,
    /// The pursuers' commands.
    pub actions: Vec<Vec2>,
    /// What the step did.
    pub info: StepInfo,
    /// The state after it.
    pub after: State,
}

/// Whole episodes of `scenario` flown by greedy pursuit and by random
/// commands in turn, from fixed seeds, step by step.
pub fn sample_steps(
    scenario: &Scenario,
    episodes: usize,
    seed: u64,
) -> anyhow::Result<Vec<SampledStep>> {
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
            let (before, evaders) = (state.clone(), ev.clone());
            let info = corral_core::step(scenario, &mut state, &mut ev, &actions)?;
            out.push(SampledStep {
                before,
                evaders,
                actions: actions.clone(),
                info,
                after: state.clone(),
            });
        }
    }
    Ok(out)
}

/// States to check a program on: the states after each step of
/// [`sample_steps`].
pub fn sample_states(
    scenario: &Scenario,
    episodes: usize,
    seed: u64,
) -> anyhow::Result<Vec<ProgramState>> {
    Ok(sample_steps(scenario, episodes, seed)?
        .iter()
        .map(|s| s.program_state(scenario))
        .collect())
}

impl SampledStep {
    /// The state after the step as a program sees it.
    #[must_use]
    pub fn program_state(&self, scenario: &Scenario) -> ProgramState {
        ProgramState::of(&RewardInput {
            scenario,
            state: &self.after,
            info: &self.info,
            actions: &self.actions,
        })
    }
}

/// A reward program that passed the contract checks: it compiles, defines
/// `reward`, and returns the same component names at every sampled state,
/// with arrays of the right length and finite values. It holds its source,
/// the compiled program (shared by every reward made from it, so a program
/// is compiled once) and each component's range over the states.
#[derive(Clone)]
pub struct CheckedProgram {
    source: Arc<str>,
    program: Arc<Program>,
    limits: Limits,
    components: Vec<ComponentRange>,
    cost: Cost,
}

/// The programs this process compiled last, by source and limits: a program
/// crosses stages as text where it must (a job spec, a run directory read
/// back, the report), and each stage finds it compiled here instead of
/// compiling it again. Bounded, as every compiled program holds an engine;
/// a program still in use lives on in its holders.
static COMPILED: Mutex<VecDeque<Compiled>> = Mutex::new(VecDeque::new());

/// A kept program: its source, its limits and the program.
type Compiled = (Arc<str>, Limits, Arc<Program>);

/// Programs [`COMPILED`] keeps.
const KEPT: usize = 64;

/// `source` compiled under `limits`: the program this process compiled
/// before, or a new one.
fn compiled(source: &str, limits: Limits) -> Result<(Arc<str>, Arc<Program>), ProgramError> {
    let mut kept = COMPILED
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(k) = kept
        .iter()
        .position(|(s, l, _)| &**s == source && *l == limits)
        && let Some(hit) = kept.remove(k)
    {
        let found = (Arc::clone(&hit.0), Arc::clone(&hit.2));
        kept.push_back(hit);
        return Ok(found);
    }
    // Compiled under the lock, so two threads never compile one program.
    let program = Arc::new(Program::compile(source, limits)?);
    let source: Arc<str> = source.into();
    if kept.len() == KEPT {
        kept.pop_front();
    }
    kept.push_back((Arc::clone(&source), limits, Arc::clone(&program)));
    Ok((source, program))
}

/// What a call of a program cost over the checked states, on average.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cost {
    /// Rhai operations per call: what [`Limits::operations_per_pursuer`]
    /// bounds, times the team's size.
    pub operations: f64,
    /// CPU time per call on this machine, in microseconds (for people; it
    /// varies with the machine and its load, so no verdict rests on it).
    pub micros: f64,
}

/// One component's values over the sampled states and pursuers.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentRange {
    /// Its name.
    pub name: String,
    /// Smallest value.
    pub min: f64,
    /// Mean value.
    pub mean: f64,
    /// Largest value.
    pub max: f64,
}

impl CheckedProgram {
    /// Compiles `source` and runs the contract checks on `states`; the error
    /// says what failed and where (line, component, sampled state).
    pub fn check(
        source: &str,
        limits: Limits,
        states: &[ProgramState],
    ) -> Result<Self, ProgramError> {
        let (source, program) = compiled(source, limits)?;
        Self::checked(source, program, limits, states)
    }

    /// The same compiled program through the contract checks on other
    /// states (a reviewer's own), compiled no more.
    pub fn on_states(&self, states: &[ProgramState]) -> Result<Self, ProgramError> {
        Self::checked(
            Arc::clone(&self.source),
            Arc::clone(&self.program),
            self.limits,
            states,
        )
    }

    fn checked(
        source: Arc<str>,
        program: Arc<Program>,
        limits: Limits,
        states: &[ProgramState],
    ) -> Result<Self, ProgramError> {
        let start = thread_cpu_nanos();
        let (components, operations) = ranges(&program, states)?;
        let calls = states.len().max(1) as f64;
        let cost = Cost {
            operations: operations as f64 / calls,
            micros: thread_cpu_nanos().saturating_sub(start) as f64 / 1e3 / calls,
        };
        let pursuers = states.first().map_or(1, |s| s.n);
        let budget = limits
            .operations_per_pursuer
            .saturating_mul(pursuers as u64);
        if cost.operations > budget as f64 {
            return Err(ProgramError::plain(format!(
                "`reward` is too slow: it takes {:.0} operations per call on average over {} \
                 sampled states, over the budget of {budget} ({} per pursuer), and training \
                 calls it at every step: compute less per call (fewer or shorter loops)",
                cost.operations,
                states.len(),
                limits.operations_per_pursuer
            )));
        }
        Ok(Self {
            source,
            program,
            limits,
            components,
            cost,
        })
    }

    /// [`CheckedProgram::check`] on the first state of `scenario` (seed 0):
    /// enough to learn the components of a program to train with. Programs
    /// from a designer pass the checks on many states first.
    pub fn for_scenario(
        source: &str,
        scenario: &Scenario,
        limits: Limits,
    ) -> Result<Self, ProgramError> {
        let states =
            sample_states(scenario, 1, 0).map_err(|e| ProgramError::plain(e.to_string()))?;
        Self::check(source, limits, &states[..states.len().min(1)])
    }

    /// The program as written.
    #[must_use]
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The compiled program.
    #[must_use]
    pub fn program(&self) -> &Program {
        &self.program
    }

    /// Each component's range, in the order the program returns them.
    #[must_use]
    pub fn components(&self) -> &[ComponentRange] {
        &self.components
    }

    /// What a call cost over the checked states.
    #[must_use]
    pub fn cost(&self) -> Cost {
        self.cost
    }

    /// The component names, in order.
    #[must_use]
    pub fn names(&self) -> Vec<String> {
        self.components.iter().map(|c| c.name.clone()).collect()
    }

    /// A training reward running this program.
    #[must_use]
    pub fn reward(&self) -> ProgramReward {
        ProgramReward::new(Arc::clone(&self.program), self.names())
    }
}

/// Runs `program` on every state, checking that the names stay the same,
/// and sums each component's range and the operations the calls took.
fn ranges(
    program: &Program,
    states: &[ProgramState],
) -> Result<(Vec<ComponentRange>, u64), ProgramError> {
    let mut names: Option<Vec<String>> = None;
    let mut stats: Vec<[f64; 3]> = Vec::new();
    let (mut count, mut operations) = (0usize, 0u64);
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
        operations = operations.saturating_add(c.operations);
    }
    let names = names.ok_or_else(|| ProgramError::plain("no states to check the program on"))?;
    let ranges = names
        .into_iter()
        .zip(stats)
        .map(|(name, [min, sum, max])| ComponentRange {
            name,
            min,
            mean: sum / count.max(1) as f64,
            max,
        })
        .collect();
    Ok((ranges, operations))
}
