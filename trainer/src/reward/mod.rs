//! The reward interface: a reward gives every pursuer a value per step, split
//! into named components (the designer and analyzer read the components; a
//! pursuer's reward is their sum): the hand-written `expert` reward and the
//! sandboxed reward `program`s both implement it.

use corral_core::{Scenario, State, StepInfo, Vec2};
use std::fmt;

pub mod expert;
#[cfg(feature = "programs")]
pub mod program;

/// What a reward sees after a step: the new state (which also holds the
/// positions one step before), what happened during the step, and the actions.
#[derive(Clone, Copy, Debug)]
pub struct RewardInput<'a> {
    /// The scenario played.
    pub scenario: &'a Scenario,
    /// The state after the step.
    pub state: &'a State,
    /// Captures and contacts during the step.
    pub info: &'a StepInfo,
    /// The pursuers' commands for the step.
    pub actions: &'a [Vec2],
}

/// A reward that could not be computed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RewardError(pub String);

impl fmt::Display for RewardError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RewardError {}

/// A per-step reward for the pursuers.
pub trait Reward: Send {
    /// Component names, fixed for the reward's lifetime.
    fn components(&self) -> &[String];

    /// Writes component `c`'s value for pursuer `i` to `values[c * n + i]`
    /// (`n` pursuers).
    fn evaluate(&mut self, input: &RewardInput<'_>, values: &mut [f32]) -> Result<(), RewardError>;
}
