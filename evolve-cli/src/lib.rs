//! Corral's host side: the `corral` command's stages. For now the demo
//! (greedy pursuit on the core's game) and the training run (`run`).

pub mod analyzer;
pub mod demo;
pub mod designer;
pub mod evolve;
pub mod executor;
pub mod prompts;
pub mod rag;
pub mod report;
pub mod run;
