//! The training loop: batched games, exploration noise on a schedule, the
//! replay buffer, MADDPG updates, and per-episode records.

use crate::maddpg::{Losses, Maddpg, MaddpgConfig};
use crate::replay::Replay;
use crate::reward::Reward;
use crate::sim::{Episode, StepBatch, VecEnv};
use anyhow::Result;
use corral_core::{Rng, Scenario, Vec2};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Settings of a training run besides MADDPG's own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Seed of everything random: networks, noise, sampling, episodes.
    pub seed: u64,
    /// Games stepped together.
    pub envs: usize,
    /// Transitions (env steps) to train for.
    pub env_steps: u64,
    /// Transitions collected before the first update.
    pub warmup: usize,
    /// Transitions collected per update round.
    pub update_every: usize,
    /// Exploration noise (Gaussian, per action component) at the start.
    pub noise_start: f32,
    /// Noise at the end of the schedule.
    pub noise_end: f32,
    /// Fraction of the run over which the noise decays linearly.
    pub noise_decay: f32,
    /// MADDPG's settings.
    pub maddpg: MaddpgConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            envs: 32,
            env_steps: 300_000,
            warmup: 5_000,
            update_every: 8,
            noise_start: 0.5,
            noise_end: 0.05,
            noise_decay: 0.6,
            maddpg: MaddpgConfig::default(),
        }
    }
}

impl TrainConfig {
    /// Checks every setting, naming the first one that cannot work.
    pub fn validate(&self) -> Result<()> {
        let m = &self.maddpg;
        let checks: [(bool, &str, &str); 14] = [
            (self.envs >= 1, "envs", "must be at least 1"),
            (self.env_steps >= 1, "env_steps", "must be at least 1"),
            (self.update_every >= 1, "update_every", "must be at least 1"),
            (
                self.noise_start.is_finite() && self.noise_start >= 0.0,
                "noise_start",
                "must be zero or positive",
            ),
            (
                self.noise_end.is_finite() && self.noise_end >= 0.0,
                "noise_end",
                "must be zero or positive",
            ),
            (
                self.noise_decay > 0.0 && self.noise_decay <= 1.0,
                "noise_decay",
                "must be in (0, 1]",
            ),
            (
                m.hidden >= 1 && m.hidden <= 1024,
                "maddpg.hidden",
                "must be between 1 and 1024",
            ),
            (
                m.actor_lr.is_finite() && m.actor_lr > 0.0,
                "maddpg.actor_lr",
                "must be positive",
            ),
            (
                m.critic_lr.is_finite() && m.critic_lr > 0.0,
                "maddpg.critic_lr",
                "must be positive",
            ),
            (
                (0.0..=1.0).contains(&m.gamma),
                "maddpg.gamma",
                "must be in [0, 1]",
            ),
            (
                m.tau > 0.0 && m.tau <= 1.0,
                "maddpg.tau",
                "must be in (0, 1]",
            ),
            (
                m.batch >= 1 && m.replay >= m.batch,
                "maddpg.batch",
                "must be at least 1 and at most maddpg.replay",
            ),
            (
                m.grad_clip.is_finite() && m.grad_clip > 0.0,
                "maddpg.grad_clip",
                "must be positive",
            ),
            (
                m.action_reg.is_finite() && m.action_reg >= 0.0,
                "maddpg.action_reg",
                "must be zero or positive",
            ),
        ];
        match checks.iter().find(|(ok, _, _)| !ok) {
            Some((_, field, why)) => anyhow::bail!("invalid training setting `{field}`: {why}"),
            None => Ok(()),
        }
    }
}

/// Throughput and losses over a stretch of training.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Progress {
    /// Transitions so far.
    pub env_steps: u64,
    /// Update rounds so far.
    pub updates: u64,
    /// Mean losses since the last report.
    pub losses: Losses,
    /// Exploration noise now.
    pub noise: f32,
    /// Env steps per second including action selection, noise and storing.
    pub env_steps_per_s: f64,
    /// Update rounds per second.
    pub updates_per_s: f64,
    /// Success rate of the episodes finished since the last report.
    pub success_rate: f64,
    /// Fraction of the wall time so far spent computing rewards.
    pub reward_share: f64,
}

/// Receives what training produces.
pub trait Recorder {
    /// A finished training episode.
    fn episode(&mut self, env_steps: u64, episode: &Episode) -> Result<()>;
    /// A periodic progress report.
    fn progress(&mut self, progress: &Progress) -> Result<()>;
}

/// A unit normal sample by Box-Muller.
fn gaussian(rng: &mut Rng) -> f32 {
    let u1 = rng.unit_f32().max(1e-7);
    let u2 = rng.unit_f32();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// Trains pursuers on `scenario` with `reward`; returns the learner.
pub fn train(
    scenario: &Scenario,
    reward: &mut dyn Reward,
    cfg: &TrainConfig,
    recorder: &mut dyn Recorder,
) -> Result<Maddpg> {
    cfg.validate()?;
    let n = scenario.pursuers();
    let mut rng = Rng::new(cfg.seed);
    let mut env = VecEnv::new(
        scenario.clone(),
        cfg.envs,
        cfg.seed.wrapping_mul(1_000_003),
        reward.components().len(),
    )?;
    let d = env.obs_dim();
    let mut learner = Maddpg::new(cfg.maddpg.clone(), n, d, &mut rng);
    let mut replay = Replay::new(cfg.maddpg.replay, n, d);
    let mut batch = StepBatch::default();
    let mut raw = Vec::new();
    let mut actions = vec![Vec2::ZERO; cfg.envs * n];
    let mut flat = vec![0.0f32; cfg.envs * n * 2];
    let mut obs_before = Vec::new();
    let (mut steps, mut updates, mut due) = (0u64, 0u64, 0usize);
    let (mut loss_sum, mut loss_count) = (Losses::default(), 0u32);
    let (mut done_eps, mut done_ok) = (0usize, 0usize);
    let report_every = 50_000u64.max(cfg.envs as u64);
    let mut next_report = report_every;
    let start = Instant::now();
    let mut update_time = 0.0f64;
    while steps < cfg.env_steps {
        let frac = (steps as f32 / (cfg.noise_decay * cfg.env_steps as f32).max(1.0)).min(1.0);
        let noise = cfg.noise_start + (cfg.noise_end - cfg.noise_start) * frac;
        learner.act(&env.obs, &mut raw);
        // Noise is clamped to the actor's output box [-1, 1]^2 and stored as
        // such; the game then limits the command to the unit disk. Storing
        // the disk projection instead was measured worse (greedy evader:
        // +12-15% capture steps against greedy pursuit, not +5-7%).
        for (k, a) in raw.iter().enumerate() {
            flat[k] = (a + noise * gaussian(&mut rng)).clamp(-1.0, 1.0);
        }
        for (a, f) in actions.iter_mut().zip(flat.chunks_exact(2)) {
            *a = Vec2::new(f[0], f[1]);
        }
        obs_before.clone_from(&env.obs);
        env.step(&actions, reward, &mut batch)?;
        let row = n * d;
        for k in 0..cfg.envs {
            replay.push(
                &obs_before[k * row..(k + 1) * row],
                &flat[k * n * 2..(k + 1) * n * 2],
                &batch.rewards[k * n..(k + 1) * n],
                &batch.next_obs[k * row..(k + 1) * row],
                batch.terminal[k],
            );
        }
        steps += cfg.envs as u64;
        for ep in &batch.finished {
            done_eps += 1;
            done_ok += usize::from(ep.success);
            recorder.episode(steps, ep)?;
        }
        if replay.len() >= cfg.warmup.max(cfg.maddpg.batch) {
            due += cfg.envs;
            let t = Instant::now();
            while due >= cfg.update_every {
                due -= cfg.update_every;
                let l = learner.update(&replay, &mut rng);
                loss_sum.critic += l.critic;
                loss_sum.actor += l.actor;
                loss_count += 1;
                updates += 1;
            }
            update_time += t.elapsed().as_secs_f64();
        }
        if steps >= next_report || steps >= cfg.env_steps {
            next_report += report_every;
            let secs = start.elapsed().as_secs_f64();
            let c = loss_count.max(1) as f32;
            recorder.progress(&Progress {
                env_steps: steps,
                updates,
                losses: Losses {
                    critic: loss_sum.critic / c,
                    actor: loss_sum.actor / c,
                },
                noise,
                env_steps_per_s: steps as f64 / (secs - update_time).max(1e-9),
                updates_per_s: updates as f64 / update_time.max(1e-9),
                success_rate: done_ok as f64 / done_eps.max(1) as f64,
                reward_share: env.reward_seconds / secs.max(1e-9),
            })?;
            (loss_sum, loss_count, done_eps, done_ok) = (Losses::default(), 0, 0, 0);
        }
    }
    Ok(learner)
}
