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
//! One file per part: `sandbox` (the engine, its limits and the checks on a
//! call's result), `state` (what a program sees), `api` (the functions it may
//! call), `check` (the contract checks before training: a [`CheckedProgram`])
//! and `reward` (a checked program as a training reward).
#![doc = include_str!("api.md")]

mod api;
mod check;
mod reward;
mod sandbox;
mod state;

pub use api::STATE_API;
pub use check::{CheckedProgram, ComponentRange, Cost, SampledStep, sample_states, sample_steps};
pub use reward::ProgramReward;
pub use sandbox::{
    Components, Limits, MAX_MAGNITUDE, OPERATIONS_PER_PURSUER, Program, ProgramError, compilations,
};
pub use state::{ProgramState, V2};
