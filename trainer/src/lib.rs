//! Corral's trainer: turns a reward into a trained, exported and evaluated
//! team of pursuers on the core's game.
//!
//! One room per stage, each using only those before it: `apollonius`
//! (the geometry of Apollonius dominance regions), `nn` (small MLPs with
//! their backward pass), `pool` (independent jobs on worker threads) and
//! `scenario_file` (TOML scenarios and presets); `reward` (the reward
//! interface, the expert reward, sandboxed reward programs); `sim` (many
//! games at once, evaluation on fixed seeds); `baselines` (AAPC + APF, the
//! reference rows, the teachers); `export` (actor files, int8
//! quantisation); `learn` (replay, MADDPG, MAPPO, QMIX, distillation, the
//! training loop); `record` (episodes as MCAP files for Foxglove, and back).
//!
//! Features keep what a user does not need out of the build: `programs`
//! (reward programs: Rhai), `learn` (the learners and export: gemm) and
//! `record` (MCAP with zstd). All are on by default; the Python bindings
//! take only `programs`.

pub mod apollonius;
pub mod baselines;
#[cfg(feature = "learn")]
pub mod export;
#[cfg(feature = "learn")]
pub mod learn;
#[cfg(feature = "learn")]
pub mod nn;
pub mod pool;
#[cfg(feature = "record")]
pub mod record;
pub mod reward;
pub mod scenario_file;
pub mod sim;
