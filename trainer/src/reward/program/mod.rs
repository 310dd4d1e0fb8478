//! Reward programs: Rhai scripts that define `fn reward(s)`, run in a
//! sandbox inside every training step. A program returns a map from
//! component name to a number (shared by the team) or an array with one
//! number per pursuer; a pursuer's reward is the sum of its components.
//!
//! The sandbox: no file, network, module import or `eval`; `print` and
//! `debug` go nowhere; limits on operations, call depth, expression depth,
//! string, array and map sizes and CPU time per call; results that are NaN,
//! infinite or larger than [`MAX_MAGNITUDE`] are errors. Every error says
//! what went wrong, fit to be fed back to the designer verbatim: compile and
//! runtime errors name the line and column, errors in the returned map name
//! the component.
//!
//!
//! One file per part: `sandbox` (the engine, its limits and the checks on a
//! call's result), `state` (what a program sees), `api` (the functions it may
//! call), `check` (the contract checks before training).
#![doc = include_str!("api.md")]

mod api;
mod check;
mod sandbox;
mod state;

pub use api::STATE_API;
pub use check::{check, sample_states};
pub use sandbox::{Components, Limits, MAX_MAGNITUDE, Program, ProgramError};
pub use state::{ProgramState, V2};

use crate::reward::{Reward, RewardError, RewardInput};
use corral_core::Scenario;

/// A reward program as a training [`Reward`]. Component names are fixed by
/// a first call on a state of the scenario; a later call returning other
/// names is an error.
pub struct ProgramReward {
    program: Program,
    names: Vec<String>,
    scratch: Vec<f64>,
}

impl ProgramReward {
    /// Compiles `source` and learns its component names on a sampled state.
    pub fn new(source: &str, scenario: &Scenario, limits: Limits) -> Result<Self, ProgramError> {
        let program = Program::compile(source, limits)?;
        let states =
            sample_states(scenario, 1, 0).map_err(|e| ProgramError::plain(e.to_string()))?;
        let first = states
            .first()
            .ok_or_else(|| ProgramError::plain("the scenario gave no state"))?;
        let names = program.call(first)?.names;
        Ok(Self {
            program,
            names,
            scratch: Vec::new(),
        })
    }
}

impl Reward for ProgramReward {
    fn components(&self) -> &[String] {
        &self.names
    }

    fn evaluate(&mut self, input: &RewardInput<'_>, values: &mut [f32]) -> Result<(), RewardError> {
        self.program
            .call_into(&ProgramState::of(input), &self.names, &mut self.scratch)
            .map_err(|e| RewardError(e.to_string()))?;
        for (v, x) in values.iter_mut().zip(&self.scratch) {
            *v = *x as f32;
        }
        Ok(())
    }
}
