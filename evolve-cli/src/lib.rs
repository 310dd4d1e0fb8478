//! Corral's host side: the `corral` command's stages, one module each, in
//! the order of the paper's loop: `rag` (retrieve knowledge), `designer` and
//! `prompts` (write reward programs), `analyzer` (check them), `run` and
//! `executor` (train and evaluate candidates), `evolve` (the loop and its run
//! directory), and `experiment` (the paper's tables). `demo` plays the greedy
//! baseline.

pub mod analyzer;
pub mod demo;
pub mod designer;
pub mod evolve;
pub mod executor;
pub mod experiment;
pub mod naming;
pub mod prompts;
pub mod rag;
pub mod report;
pub mod run;
