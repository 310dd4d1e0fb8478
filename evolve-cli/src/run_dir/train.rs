//! A training run's directory (`corral train`, an evolution candidate's
//! `train/`, an experiment unit): its manifest, the reward program it
//! trained with, the per-episode, progress and checkpoint records, the
//! exported actor files and the evaluation.

use super::Provenance;
use anyhow::{Context, Result};
use corral_trainer::learn::qmix::QmixConfig;
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::sim::batch::Episode;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

directory!(
    /// The paths of one training run.
    TrainDir
);

impl TrainDir {
    /// `manifest.json`: a [`TrainManifest`].
    #[must_use]
    pub fn manifest(&self) -> PathBuf {
        self.0.join("manifest.json")
    }

    /// `reward.rhai`: the reward program, when it is not the expert reward.
    #[must_use]
    pub fn reward_program(&self) -> PathBuf {
        self.0.join("reward.rhai")
    }

    /// `episodes.jsonl`: one [`EpisodeStats`] per line.
    #[must_use]
    pub fn episode_stats(&self) -> PathBuf {
        self.0.join("episodes.jsonl")
    }

    /// `progress.jsonl`: the learner's progress records.
    #[must_use]
    pub fn progress(&self) -> PathBuf {
        self.0.join("progress.jsonl")
    }

    /// `checkpoints.jsonl`: each checkpoint's trials, when checkpoints are on.
    #[must_use]
    pub fn checkpoints(&self) -> PathBuf {
        self.0.join("checkpoints.jsonl")
    }

    /// `distill.jsonl`: each round of distilling the teacher, with
    /// `init = "teacher"`.
    #[must_use]
    pub fn distill(&self) -> PathBuf {
        self.0.join("distill.jsonl")
    }

    /// The actor file of pursuer `i` in a team of `team` files: `actor.crla`
    /// for an actor the team shares, `actor-{i}.crla` otherwise.
    #[must_use]
    pub fn actor(&self, i: usize, team: usize) -> PathBuf {
        self.0.join(if team == 1 {
            "actor.crla".to_string()
        } else {
            format!("actor-{i}.crla")
        })
    }

    /// `eval.json`: the evaluation of the exported team.
    #[must_use]
    pub fn eval(&self) -> PathBuf {
        self.0.join("eval.json")
    }

    /// The episode records, in training order; an error names the file and
    /// the line that is not an [`EpisodeStats`].
    pub fn read_episode_stats(&self) -> Result<Vec<EpisodeStats>> {
        let path = self.episode_stats();
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        text.lines()
            .enumerate()
            .map(|(k, line)| {
                serde_json::from_str(line)
                    .with_context(|| format!("{} line {}", path.display(), k + 1))
            })
            .collect()
    }
}

/// How a training run was made.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainManifest {
    /// Command, commit, versions, scenario.
    #[serde(flatten)]
    pub provenance: Provenance,
    /// `expert`, or the path of the reward program.
    pub reward: String,
    /// The learner and its settings.
    #[serde(flatten)]
    pub learner: LearnerSettings,
}

/// What a training runs: a team learner or QMIX, with all its settings
/// (seed included). A training manifest holds it under the learner's key,
/// flattened; a job spec under `learner`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum LearnerSettings {
    /// MADDPG or MAPPO, as `algo` says (`train`): exported actors.
    #[serde(rename = "train")]
    Team(TrainConfig),
    /// QMIX (`qmix`): evaluated on the host, no actor files.
    #[serde(rename = "qmix")]
    Qmix(QmixConfig),
}

/// One training episode, a line of `episodes.jsonl`. Fields in alphabetical
/// order and values widened to f64, as the file has always been written.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EpisodeStats {
    /// Evaders captured.
    pub captures: usize,
    /// Each reward component's sum over the episode and the pursuers.
    pub components: Vec<f64>,
    /// Transitions gathered when the episode ended.
    pub env_steps: u64,
    /// Largest step-to-step change of the team's reward, in standard deviations.
    pub max_jump: f64,
    /// Pursuer-steps at which each component was non-zero.
    pub nonzero: Vec<u64>,
    /// Each pursuer's return.
    pub returns: Vec<f64>,
    /// Within-episode variance of the team's step reward (eq. 6).
    pub reward_variance: f64,
    /// The episode's seed.
    pub seed: u64,
    /// Steps played.
    pub steps: usize,
    /// Every evader captured.
    pub success: bool,
    /// Pursuer-steps at which the total reward was non-zero.
    pub total_nonzero: u64,
}

impl EpisodeStats {
    /// The record of `e`, which ended after `env_steps` transitions.
    #[must_use]
    pub fn of(env_steps: u64, e: &Episode) -> Self {
        let wide = |v: &[f32]| v.iter().map(|x| f64::from(*x)).collect();
        Self {
            captures: e.captures,
            components: wide(&e.components),
            env_steps,
            max_jump: f64::from(e.max_jump),
            nonzero: e.nonzero.iter().map(|n| u64::from(*n)).collect(),
            returns: wide(&e.returns),
            reward_variance: f64::from(e.reward_variance),
            seed: e.seed,
            steps: e.steps,
            success: e.success,
            total_nonzero: u64::from(e.total_nonzero),
        }
    }
}
