//! Corral's host side: the `corral` command's stages, one module each, in
//! the order of the paper's loop: `rag` (retrieve knowledge), `designer` and
//! `prompts` (write reward programs, `llm` being the model's HTTP client),
//! `review` (stop programs that would teach the wrong thing before they
//! train), `analyzer` (report on their training), `train` and `executor` (train and evaluate
//! candidates), `evolve` (the loop), `experiment` (the paper's tables) and
//! `report` (the run as a page). `run_dir` names every file a run leaves and
//! its type: stages hand each other data through it. `naming` names new run
//! directories; `demo` plays the greedy baseline; `hold` stops a run at a
//! named point for a fault test.

pub mod analyzer;
pub mod demo;
pub mod designer;
pub mod evolve;
pub mod executor;
pub mod experiment;
pub mod hold;
pub mod llm;
pub mod naming;
pub mod prompts;
pub mod rag;
pub mod report;
pub mod review;
pub mod run_dir;
pub mod train;
