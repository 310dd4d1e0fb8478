//! Corral's trainer: turns a reward into a trained, exported and evaluated
//! team of pursuers on the core's game.
//!
//! One folder per stage, data flowing down the list: `scenario_file` (TOML
//! scenarios and presets), `sim` (many games at once, evaluation on fixed
//! seeds), `reward` (the reward interface, the expert reward, sandboxed
//! reward programs), `learn` (networks, replay, MADDPG, QMIX, the training
//! loop), `baselines` (Apollonius, AAPC + APF, the reference rows: what is
//! possible), `record` (episodes as MCAP files for Foxglove, and back) and
//! `export` (actor files, int8 quantisation); `pool` runs independent jobs
//! (trials, training runs) on worker threads.
//!
//! Features keep what a user does not need out of the build: `programs`
//! (reward programs: Rhai), `learn` (the learners and export: gemm) and
//! `record` (MCAP with zstd). All are on by default; the Python bindings
//! take only `programs`.

pub mod baselines;
#[cfg(feature = "learn")]
pub mod export;
#[cfg(feature = "learn")]
pub mod learn;
pub mod pool;
#[cfg(feature = "record")]
pub mod record;
pub mod reward;
pub mod scenario_file;
pub mod sim;
