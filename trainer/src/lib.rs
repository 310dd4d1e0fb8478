//! Corral's trainer: turns a reward into a trained, exported and evaluated
//! team of pursuers on the core's game.
//!
//! One module per stage: `sim` (many games at once), `reward` (the reward
//! interface and the expert reward), `nn` (small MLPs with explicit
//! backward), `program` (sandboxed reward programs) with `apollonius`,
//! `replay`, `maddpg` (the learner), `train` (the loop), `qmix` (the
//! QMIX baseline's learner and loop), `eval` (trials on fixed seeds),
//! `record` (episodes as MCAP files for Foxglove, and back), `reference`
//! (the oracle bound and the planner: what is possible), `aapc` (the
//! scripted AAPC + APF baseline), `export` (actor files), `quantize` (int8
//! actors calibrated on played episodes) and `scenario_file` (TOML
//! scenarios and presets).

pub mod aapc;
pub mod apollonius;
pub mod eval;
pub mod export;
pub mod maddpg;
pub mod nn;
pub mod program;
pub mod qmix;
pub mod quantize;
pub mod record;
pub mod reference;
pub mod replay;
pub mod reward;
pub mod scenario_file;
pub mod sim;
pub mod train;
