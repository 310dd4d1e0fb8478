//! The review (the Reward Analyzer's three-step check, the paper's Section
//! III-C): between design and training, a reviewer checks a program for
//! format errors, for game-specific information it ignores and for a
//! misunderstood task. A program that fails goes back to its designer with
//! the reasons and is never trained. Two reviewers share one interface:
//! `offline` (the default) checks by running the program on the real game,
//! an incentive test included; `llm` asks the run's chat model.

pub mod incentive;
pub mod llm;
pub mod offline;

use crate::llm::Ledger;
use crate::run_dir::evolve::{Review, Task};
use anyhow::Result;
use corral_trainer::reward::program::CheckedProgram;

/// What a reviewer is asked about.
#[derive(Clone, Copy)]
pub struct ReviewRequest<'a> {
    /// The game.
    pub task: &'a Task,
    /// The program as checked after design, comments and all: reviewed
    /// without compiling it again.
    pub program: &'a CheckedProgram,
    /// Seed for this request (the LLM's sampling).
    pub seed: u64,
}

/// A reviewer of reward programs.
pub trait Reviewer {
    /// Its name, for the records.
    fn name(&self) -> String;
    /// Reviews one program. An error means no verdict could be had (the
    /// model is unreachable), not that the program failed.
    fn review(&mut self, request: &ReviewRequest<'_>) -> Result<Review>;
    /// Token and cost ledger so far, for reviewers that call a model.
    fn ledger(&self) -> Option<Ledger> {
        None
    }
}
