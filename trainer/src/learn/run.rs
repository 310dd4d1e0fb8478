//! The one training loop every learner shares ([`Trainable`], [`run`]):
//! batched games, exploration, update rounds on schedule, progress and
//! per-episode records, best-checkpoint keeping; and what learners share
//! inside it (the base policy's commands, Gaussian samples). MADDPG's place in
//! it is in [`crate::learn::train`], MAPPO's in [`crate::learn::mappo`],
//! QMIX's in [`crate::learn::qmix`].

use crate::learn::distill::DaggerRound;
use crate::learn::maddpg::Losses;
use crate::reward::Reward;
use crate::sim::batch::{Episode, StepBatch, VecEnv};
use crate::sim::eval;
use crate::sim::rollout::Policy;
use anyhow::Result;
use corral_core::{
    BasePolicy, ObservationLayout, Rng, Scenario, ScenarioSummary, Vec2, chosen_command,
    clamp_to_unit_disk, greedy_command,
};
use serde::Serialize;
use std::time::Instant;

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
    /// Wall seconds since training started, these trials included (the
    /// time to a quality, `bench/time_to_quality.sh`).
    pub seconds: f64,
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
    /// A round of distilling the teacher, before training (`init = "teacher"`).
    fn distilled(&mut self, _round: &DaggerRound) -> Result<()> {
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

/// A unit normal sample by Box-Muller.
pub(crate) fn gaussian(rng: &mut Rng) -> f32 {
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

    /// Wall seconds since the meter started.
    fn seconds(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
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
        let secs = self.seconds();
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
    /// Whether the starting policy is a checkpoint too: a distilled
    /// student, which fine-tuning must beat to replace.
    pub checkpoint_start: bool,
}

/// The [`Schedule`] of a learner's config: both configs name these
/// settings alike.
macro_rules! schedule_of {
    ($cfg:expr) => {
        $crate::learn::run::Schedule {
            seed: $cfg.seed,
            envs: $cfg.envs,
            env_steps: $cfg.env_steps,
            update_every: $cfg.update_every,
            checkpoint_every: $cfg.checkpoint_every,
            checkpoint_trials: $cfg.checkpoint_trials,
            checkpoint_start: false,
        }
    };
}
pub(crate) use schedule_of;

/// A learning algorithm as the shared loop trains it (MADDPG, MAPPO, QMIX):
/// what [`run`] asks of it each step (explore, remember, update) and at
/// checkpoints. The loop owns the games, the random stream, the update
/// schedule, the log and the checkpoints; the learner owns its networks and
/// its replay buffer.
pub(crate) trait Trainable {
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
    /// Puts back a policy from [`Trainable::snapshot`].
    fn restore(&mut self, snapshot: Self::Snapshot);
}

/// The one training loop of every learner: batched games stepped with the
/// learner's exploring commands, its replay fed, update rounds on schedule,
/// episodes and progress logged, and, with checkpoints on, the policy of the
/// best checkpoint (fewest mean steps over all trials) kept at the end.
/// `make` builds the learner from the observation width and the random
/// stream, after the games are made.
pub(crate) fn run<L: Trainable>(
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
    if schedule.checkpoint_every > 0 && schedule.checkpoint_start {
        checkpoint(&learner, scenario, schedule, &meter, &mut best, log)?;
    }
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
            checkpoint(&learner, scenario, schedule, &meter, &mut best, log)?;
        }
    }
    if let Some((snapshot, _)) = best {
        learner.restore(snapshot);
    }
    Ok(learner)
}

/// Plays the checkpoint trials with the learner's policy now and logs them;
/// the policy becomes `best` if it flies fewer mean steps than the best so far.
fn checkpoint<L: Trainable>(
    learner: &L,
    scenario: &Scenario,
    schedule: &Schedule,
    meter: &Meter,
    best: &mut Option<(L::Snapshot, f64)>,
    log: &mut dyn TrainingLog,
) -> Result<()> {
    let (success_rate, steps_all) = learner.trials(scenario, schedule.checkpoint_trials)?;
    let better = best.as_ref().is_none_or(|(_, b)| steps_all < *b);
    if better {
        *best = Some((learner.snapshot(), steps_all));
    }
    log.checkpoint(&Checkpoint {
        env_steps: meter.steps(),
        success_rate,
        steps_all,
        best: better,
        seconds: meter.seconds(),
    })
}

/// A base policy as training applies it: the core's own function on the
/// same observation, so the command matches what [`corral_core::Actor::act`]
/// will compute from the exported file (the game limits it to the unit disk).
#[derive(Clone)]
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

    /// The base policy.
    pub(crate) fn policy(&self) -> BasePolicy {
        self.policy
    }

    /// Outputs the actor gives on this base policy.
    pub(crate) fn outputs(&self) -> usize {
        self.policy.outputs(&self.layout)
    }

    /// The command for one pursuer's observation and its actor's outputs
    /// (a velocity, or a score per evader); with a base policy, limited to
    /// the unit disk as `Actor::act` does, so reward programs see the
    /// command the pursuer flies.
    pub(crate) fn command(&self, obs: &[f32], output: &[f32]) -> Vec2 {
        let own = || match output {
            [x, y, ..] => Vec2::new(*x, *y),
            _ => Vec2::ZERO,
        };
        match self.policy {
            BasePolicy::None => own(),
            BasePolicy::Greedy => {
                clamp_to_unit_disk(greedy_command(obs, &self.layout, self.half_extent) + own())
            }
            BasePolicy::TargetChoice => chosen_command(obs, &self.layout, self.half_extent, output),
        }
    }
}
