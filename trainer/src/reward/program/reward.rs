//! A checked program as a training [`Reward`].

use super::sandbox::Program;
use super::state::ProgramState;
use crate::reward::{Reward, RewardError, RewardInput};
use std::sync::Arc;

/// A reward program as a training [`Reward`], made by
/// [`super::CheckedProgram::reward`]. Its component names are the ones the
/// checks found; a call returning other names is an error.
pub struct ProgramReward {
    program: Arc<Program>,
    names: Vec<String>,
    scratch: Vec<f64>,
}

impl ProgramReward {
    pub(super) fn new(program: Arc<Program>, names: Vec<String>) -> Self {
        Self {
            program,
            names,
            scratch: Vec::new(),
        }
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
