//! The training loop every learner shares ([`Learner`], [`run`]): batched
//! games, exploration, the replay buffer, update rounds on schedule,
//! progress and per-episode records, best-checkpoint keeping; and MADDPG's
//! settings and place in it ([`train`]). QMIX's is in [`crate::learn::qmix`].

use crate::export::{parse_team, team_bytes};
use crate::learn::maddpg::{Losses, Maddpg, MaddpgConfig};
use crate::learn::replay::Replay;
use crate::reward::Reward;
use crate::sim::batch::{Episode, StepBatch, VecEnv};
use crate::sim::eval;
use crate::sim::rollout::Policy;
use anyhow::Result;
use corral_core::{
    BasePolicy, ObservationLayout, Rng, Scenario, ScenarioSummary, Vec2, greedy_command,
};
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
    /// Transitions between checkpoint trials; 0 keeps the last actor.
    pub checkpoint_every: u64,
    /// Trials per checkpoint, on seeds of their own (`CHECKPOINT_SEED`).
    pub checkpoint_trials: usize,
    /// What the actors' outputs correct: `none` (they are the command) or
    /// `greedy` (a residual policy on greedy pursuit, recorded in the actor
    /// files so every runner adds it back).
    pub base: BasePolicy,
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
            checkpoint_every: 25_000,
            checkpoint_trials: 200,
            base: BasePolicy::None,
            maddpg: MaddpgConfig::default(),
        }
    }
}

impl TrainConfig {
    /// Checks every setting, naming the first one that cannot work.
    pub fn validate(&self) -> Result<()> {
        let m = &self.maddpg;
        let checks: [(bool, &str, &str); 15] = [
            (self.envs >= 1, "envs", "must be at least 1"),
            (self.env_steps >= 1, "env_steps", "must be at least 1"),
            (self.update_every >= 1, "update_every", "must be at least 1"),
            (
                self.checkpoint_every == 0 || self.checkpoint_trials >= 1,
                "checkpoint_trials",
                "must be at least 1 while checkpoint_every is set",
            ),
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

/// Seed of the first checkpoint trial: apart from training's episodes and
/// from the evaluation trials at `eval::EVAL_SEED`, so choosing a
/// checkpoint never sees the trials it is judged on.
pub const CHECKPOINT_SEED: u64 = 1 << 41;

/// The deterministic actor's trials at one point of training.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Checkpoint {
    /// Transitions so far.
    pub env_steps: u64,
    /// Success rate over the checkpoint trials.
    pub success_rate: f64,
    /// Mean steps over all trials, a failure counting as the step limit.
    pub steps_all: f64,
    /// Whether this actor is the best so far (the one training returns).
    pub best: bool,
}

/// Receives what training produces.
pub trait TrainingLog {
    /// A finished training episode.
    fn episode(&mut self, env_steps: u64, episode: &Episode) -> Result<()>;
    /// A periodic progress report.
    fn progress(&mut self, progress: &Progress) -> Result<()>;
    /// A checkpoint's trials.
    fn checkpoint(&mut self, _checkpoint: &Checkpoint) -> Result<()> {
        Ok(())
    }
}

/// Plays the checkpoint trials with `policy`: its success rate and mean
/// steps over all trials.
pub(crate) fn checkpoint_trials(
    scenario: &Scenario,
    policy: Policy<'_>,
    trials: usize,
) -> Result<(f64, f64)> {
    let r = eval::evaluate(scenario, policy, trials, CHECKPOINT_SEED, 1, &|_| {})?;
    Ok((r.success_rate, r.steps_all(scenario.params().step_limit)))
}

/// The running scale of rewards: one over the standard deviation of every
/// pursuer's discounted return so far (Welford), 1 until there is data.
struct ReturnScale {
    returns: Vec<f64>,
    count: f64,
    mean: f64,
    m2: f64,
}

impl ReturnScale {
    fn new(slots: usize) -> Self {
        Self {
            returns: vec![0.0; slots],
            count: 0.0,
            mean: 0.0,
            m2: 0.0,
        }
    }

    /// Adds one step's rewards of `envs` games, `n` pursuers each.
    fn push(&mut self, rewards: &[f32], done: &[bool], n: usize, gamma: f32) {
        for (k, (ret, r)) in self.returns.iter_mut().zip(rewards).enumerate() {
            *ret = f64::from(gamma) * *ret + f64::from(*r);
            self.count += 1.0;
            let delta = *ret - self.mean;
            self.mean += delta / self.count;
            self.m2 += delta * (*ret - self.mean);
            if done[k / n] {
                *ret = 0.0;
            }
        }
    }

    fn scale(&self) -> f32 {
        if self.count < 2.0 {
            return 1.0;
        }
        let std = (self.m2 / (self.count - 1.0)).sqrt();
        if std > 1e-6 { (1.0 / std) as f32 } else { 1.0 }
    }
}

/// A unit normal sample by Box-Muller.
fn gaussian(rng: &mut Rng) -> f32 {
    let u1 = rng.unit_f32().max(1e-7);
    let u2 = rng.unit_f32();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// The loop's bookkeeping: transitions counted, finished episodes passed to
/// the log, update rounds run on schedule and timed, and a progress report
/// every 50k transitions and at the end.
struct Meter {
    steps: u64,
    updates: u64,
    due: usize,
    losses: Losses,
    rounds: u32,
    episodes: usize,
    successes: usize,
    every: u64,
    next: u64,
    start: Instant,
    update_time: f64,
}

impl Meter {
    /// A meter for `envs` games stepped together.
    fn new(envs: usize) -> Self {
        let every = 50_000u64.max(envs as u64);
        Self {
            steps: 0,
            updates: 0,
            due: 0,
            losses: Losses::default(),
            rounds: 0,
            episodes: 0,
            successes: 0,
            every,
            next: every,
            start: Instant::now(),
            update_time: 0.0,
        }
    }

    /// Transitions so far.
    fn steps(&self) -> u64 {
        self.steps
    }

    /// Counts one step of `envs` games and records the episodes it ended.
    fn stepped(
        &mut self,
        envs: usize,
        finished: &[Episode],
        log: &mut dyn TrainingLog,
    ) -> Result<()> {
        self.steps += envs as u64;
        for ep in finished {
            self.episodes += 1;
            self.successes += usize::from(ep.success);
            log.episode(self.steps, ep)?;
        }
        Ok(())
    }

    /// Runs the update rounds now due, one per `every` transitions since
    /// warm-up ended (call once per step after warm-up).
    fn update(&mut self, envs: usize, every: usize, mut round: impl FnMut() -> Losses) {
        self.due += envs;
        let t = Instant::now();
        while self.due >= every {
            self.due -= every;
            let l = round();
            self.losses.critic += l.critic;
            self.losses.actor += l.actor;
            self.rounds += 1;
            self.updates += 1;
        }
        self.update_time += t.elapsed().as_secs_f64();
    }

    /// Reports progress when a report is due or training (`end`
    /// transitions) is over; the averages restart after each report.
    fn report(
        &mut self,
        end: u64,
        noise: f32,
        reward_seconds: f64,
        log: &mut dyn TrainingLog,
    ) -> Result<()> {
        if self.steps < self.next && self.steps < end {
            return Ok(());
        }
        self.next += self.every;
        let secs = self.start.elapsed().as_secs_f64();
        let c = self.rounds.max(1) as f32;
        log.progress(&Progress {
            env_steps: self.steps,
            updates: self.updates,
            losses: Losses {
                critic: self.losses.critic / c,
                actor: self.losses.actor / c,
            },
            noise,
            env_steps_per_s: self.steps as f64 / (secs - self.update_time).max(1e-9),
            updates_per_s: self.updates as f64 / self.update_time.max(1e-9),
            success_rate: self.successes as f64 / self.episodes.max(1) as f64,
            reward_share: reward_seconds / secs.max(1e-9),
        })?;
        (self.losses, self.rounds, self.episodes, self.successes) = (Losses::default(), 0, 0, 0);
        Ok(())
    }
}

/// The settings of [`run`], taken from a learner's own config.
pub(crate) struct Schedule {
    /// Seed of everything random.
    pub seed: u64,
    /// Games stepped together.
    pub envs: usize,
    /// Transitions to train for.
    pub env_steps: u64,
    /// Transitions collected per update round.
    pub update_every: usize,
    /// Transitions between checkpoint trials; 0 keeps the last policy.
    pub checkpoint_every: u64,
    /// Trials per checkpoint.
    pub checkpoint_trials: usize,
}

/// The [`Schedule`] of a learner's config: both configs name these
/// settings alike.
macro_rules! schedule_of {
    ($cfg:expr) => {
        $crate::learn::train::Schedule {
            seed: $cfg.seed,
            envs: $cfg.envs,
            env_steps: $cfg.env_steps,
            update_every: $cfg.update_every,
            checkpoint_every: $cfg.checkpoint_every,
            checkpoint_trials: $cfg.checkpoint_trials,
        }
    };
}
pub(crate) use schedule_of;

/// What the shared loop needs of a learning algorithm. The loop owns the
/// games, the random stream, the update schedule, the log and the
/// checkpoints; the learner owns its networks and its replay buffer.
pub(crate) trait Learner {
    /// What a checkpoint keeps of the policy.
    type Snapshot;
    /// Chooses every pursuer's command in every game from `obs` (env-major,
    /// pursuer-minor rows), exploring as it should `steps` transitions into
    /// the run; returns the level of exploration (noise, epsilon).
    fn explore(&mut self, obs: &[f32], steps: u64, rng: &mut Rng, commands: &mut [Vec2]) -> f32;
    /// Stores the step's transitions; `obs` is what the commands were chosen on.
    fn remember(&mut self, obs: &[f32], step: &StepBatch);
    /// Whether enough is stored for updates to begin.
    fn ready(&self) -> bool;
    /// One update round.
    fn update(&mut self, rng: &mut Rng) -> Losses;
    /// The deterministic policy's success rate and mean steps over all
    /// trials (a failure counting as the step limit) on the checkpoint seeds.
    fn trials(&self, scenario: &Scenario, trials: usize) -> Result<(f64, f64)>;
    /// The policy now.
    fn snapshot(&self) -> Self::Snapshot;
    /// Puts back a policy from [`Learner::snapshot`].
    fn restore(&mut self, snapshot: Self::Snapshot);
}

/// The one training loop of every learner: batched games stepped with the
/// learner's exploring commands, its replay fed, update rounds on schedule,
/// episodes and progress logged, and, with checkpoints on, the policy of the
/// best checkpoint (fewest mean steps over all trials) kept at the end.
/// `make` builds the learner from the observation width and the random
/// stream, after the games are made.
pub(crate) fn run<L: Learner>(
    scenario: &Scenario,
    reward: &mut dyn Reward,
    schedule: &Schedule,
    log: &mut dyn TrainingLog,
    make: impl FnOnce(usize, &mut Rng) -> L,
) -> Result<L> {
    let mut rng = Rng::new(schedule.seed);
    let mut env = VecEnv::for_training(scenario, schedule.envs, schedule.seed, reward)?;
    let mut learner = make(env.obs_dim(), &mut rng);
    let mut step = StepBatch::default();
    let mut commands = vec![Vec2::ZERO; schedule.envs * scenario.pursuers()];
    let mut obs_before = Vec::new();
    let mut meter = Meter::new(schedule.envs);
    // The best checkpoint's policy and its mean steps over all trials.
    let mut best: Option<(L::Snapshot, f64)> = None;
    let mut next_checkpoint = schedule.checkpoint_every;
    while meter.steps() < schedule.env_steps {
        let exploration = learner.explore(&env.obs, meter.steps(), &mut rng, &mut commands);
        obs_before.clone_from(&env.obs);
        env.step(&commands, reward, &mut step)?;
        learner.remember(&obs_before, &step);
        meter.stepped(schedule.envs, &step.finished, log)?;
        if learner.ready() {
            meter.update(schedule.envs, schedule.update_every, || {
                learner.update(&mut rng)
            });
        }
        meter.report(schedule.env_steps, exploration, env.reward_seconds, log)?;
        let end = meter.steps() >= schedule.env_steps;
        if schedule.checkpoint_every > 0 && (meter.steps() >= next_checkpoint || end) {
            next_checkpoint += schedule.checkpoint_every;
            let (success_rate, steps_all) = learner.trials(scenario, schedule.checkpoint_trials)?;
            let better = best.as_ref().is_none_or(|(_, b)| steps_all < *b);
            if better {
                best = Some((learner.snapshot(), steps_all));
            }
            log.checkpoint(&Checkpoint {
                env_steps: meter.steps(),
                success_rate,
                steps_all,
                best: better,
            })?;
        }
    }
    if let Some((snapshot, _)) = best {
        learner.restore(snapshot);
    }
    Ok(learner)
}

/// MADDPG in the shared loop: Gaussian noise on the actors' outputs on a
/// linear schedule, per-pursuer rewards scaled by the running return scale.
struct MaddpgLearner<'a> {
    cfg: &'a TrainConfig,
    base: Base,
    net: Maddpg,
    replay: Replay,
    scale: ReturnScale,
    n: usize,
    d: usize,
    raw: Vec<f32>,
    flat: Vec<f32>,
}

impl Learner for MaddpgLearner<'_> {
    type Snapshot = Vec<crate::learn::nn::Mlp>;

    fn explore(&mut self, obs: &[f32], steps: u64, rng: &mut Rng, commands: &mut [Vec2]) -> f32 {
        let cfg = self.cfg;
        let frac = (steps as f32 / (cfg.noise_decay * cfg.env_steps as f32).max(1.0)).min(1.0);
        let noise = cfg.noise_start + (cfg.noise_end - cfg.noise_start) * frac;
        self.net.act(obs, &mut self.raw);
        // Noise is clamped to the actor's output box [-1, 1]^2 and stored as
        // such; the game then limits the command to the unit disk. Storing
        // the disk projection instead was measured worse (greedy evader:
        // +12-15% capture steps against greedy pursuit, not +5-7%).
        self.flat.resize(self.raw.len(), 0.0);
        for (f, a) in self.flat.iter_mut().zip(&self.raw) {
            *f = (a + noise * gaussian(rng)).clamp(-1.0, 1.0);
        }
        for ((c, f), o) in commands
            .iter_mut()
            .zip(self.flat.chunks_exact(2))
            .zip(obs.chunks_exact(self.d))
        {
            *c = self.base.command(o, Vec2::new(f[0], f[1]));
        }
        noise
    }

    fn remember(&mut self, obs: &[f32], step: &StepBatch) {
        let (n, row) = (self.n, self.n * self.d);
        for k in 0..self.cfg.envs {
            self.replay.push(
                &obs[k * row..(k + 1) * row],
                &self.flat[k * n * 2..(k + 1) * n * 2],
                &step.rewards[k * n..(k + 1) * n],
                &step.next_obs[k * row..(k + 1) * row],
                step.terminal[k],
            );
        }
        if self.cfg.maddpg.scale_rewards {
            self.scale
                .push(&step.rewards, &step.done, n, self.cfg.maddpg.gamma);
        }
    }

    fn ready(&self) -> bool {
        self.replay.len() >= self.cfg.warmup.max(self.cfg.maddpg.batch)
    }

    fn update(&mut self, rng: &mut Rng) -> Losses {
        self.net.update(&self.replay, self.scale.scale(), rng)
    }

    fn trials(&self, scenario: &Scenario, trials: usize) -> Result<(f64, f64)> {
        let blobs = team_bytes(&self.net, scenario, self.cfg.base, 0)?;
        let actors = parse_team(&blobs)?;
        checkpoint_trials(scenario, Policy::Actors(&actors), trials)
    }

    fn snapshot(&self) -> Self::Snapshot {
        self.net.actors_now()
    }

    fn restore(&mut self, snapshot: Self::Snapshot) {
        self.net.restore_actors(snapshot);
    }
}

/// A base policy as training applies it: the core's own function on the
/// same observation, so the command matches what [`corral_core::Actor::act`]
/// will compute from the exported file (the game limits it to the unit disk).
pub(crate) struct Base {
    policy: BasePolicy,
    layout: ObservationLayout,
    half_extent: Vec2,
}

impl Base {
    pub(crate) fn new(policy: BasePolicy, scenario: &Scenario) -> Self {
        Self {
            policy,
            layout: ObservationLayout::for_scenario(scenario),
            half_extent: ScenarioSummary::of(scenario).half_extent(),
        }
    }

    /// The command for one pursuer's observation and its actor's output.
    pub(crate) fn command(&self, obs: &[f32], output: Vec2) -> Vec2 {
        match self.policy {
            BasePolicy::None => output,
            BasePolicy::Greedy => greedy_command(obs, &self.layout, self.half_extent) + output,
        }
    }
}

/// Trains pursuers on `scenario` with `reward`; returns the learner, its
/// actors those of the best checkpoint when checkpoints are on. MADDPG's
/// policy can fall apart late in a run (3v1 with the paper's final reward:
/// 73% success after 1M transitions, 50% after 3M), so the run keeps the
/// best actor it saw rather than the last.
pub fn train(
    scenario: &Scenario,
    reward: &mut dyn Reward,
    cfg: &TrainConfig,
    log: &mut dyn TrainingLog,
) -> Result<Maddpg> {
    cfg.validate()?;
    let n = scenario.pursuers();
    let schedule = schedule_of!(cfg);
    let learner = run(scenario, reward, &schedule, log, |d, rng| MaddpgLearner {
        cfg,
        base: Base::new(cfg.base, scenario),
        net: Maddpg::new(cfg.maddpg.clone(), n, d, rng),
        replay: Replay::new(cfg.maddpg.replay, n, d),
        scale: ReturnScale::new(cfg.envs * n),
        n,
        d,
        raw: Vec::new(),
        flat: Vec::new(),
    })?;
    Ok(learner.net)
}

#[cfg(test)]
mod tests {
    use super::ReturnScale;

    /// Rewards of three pursuers in two games over a few steps, with an
    /// episode ending in the second game at step 2.
    fn scale_of(factor: f32) -> f32 {
        let mut s = ReturnScale::new(6);
        for t in 0..5 {
            let r: Vec<f32> = (0..6)
                .map(|k| factor * ((k + t) % 4) as f32 - 1.0 * factor)
                .collect();
            let done = [false, t == 2];
            s.push(&r, &done, 3, 0.9);
        }
        s.scale()
    }

    #[test]
    fn the_reward_scale_follows_the_rewards_scale() {
        let one = scale_of(1.0);
        assert!(one.is_finite() && one > 0.0 && one != 1.0);
        // Rewards 250 times larger are scaled 250 times smaller.
        let big = scale_of(250.0);
        assert!((big * 250.0 / one - 1.0).abs() < 1e-5, "{one} {big}");
        // Without data there is nothing to scale by.
        assert_eq!(ReturnScale::new(3).scale(), 1.0);
    }
}
