//! Pieces shared by the trainer's test files.

use corral_core::BasePolicy;
use corral_trainer::learn::distill::Init;
use corral_trainer::learn::run::{Checkpoint, Progress, TrainingLog};
use corral_trainer::learn::train::{Learner, TrainConfig};
use corral_trainer::sim::batch::Episode;

/// Keeps everything training reports.
#[derive(Default)]
pub struct Collect {
    /// Finished episodes.
    pub episodes: Vec<Episode>,
    /// Progress reports.
    pub progress: Vec<Progress>,
    /// Checkpoint trials.
    pub checkpoints: Vec<Checkpoint>,
}

impl TrainingLog for Collect {
    fn episode(&mut self, _: u64, e: &Episode) -> anyhow::Result<()> {
        self.episodes.push(e.clone());
        Ok(())
    }
    fn progress(&mut self, p: &Progress) -> anyhow::Result<()> {
        self.progress.push(*p);
        Ok(())
    }
    fn checkpoint(&mut self, c: &Checkpoint) -> anyhow::Result<()> {
        self.checkpoints.push(*c);
        Ok(())
    }
}

/// A training run small enough for a test.
pub fn small_config(seed: u64, env_steps: u64) -> TrainConfig {
    let mut cfg = TrainConfig {
        seed,
        algo: Learner::Maddpg,
        base: Some(BasePolicy::None),
        init: Init::Scratch,
        env_steps,
        warmup: 1_000,
        envs: 8,
        ..TrainConfig::default()
    };
    cfg.maddpg.batch = 32;
    cfg.maddpg.hidden = 16;
    cfg
}
