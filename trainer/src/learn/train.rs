//! Training a team of actors ([`train`]): the settings of a run
//! ([`TrainConfig`]: the learner, the base policy, each learner's own),
//! and MADDPG's place in the shared loop of [`crate::learn::run`]. MAPPO's
//! is in [`crate::learn::mappo`], the QMIX baseline's in
//! [`crate::learn::qmix`].

use crate::export::{Team, parse_team};
use crate::learn::check::{Check, decay, first_failed, non_negative};
use crate::learn::distill::{DaggerConfig, DaggerRound, Init, dagger, teacher_for};
use crate::learn::maddpg::{Losses, Maddpg, MaddpgConfig};
use crate::learn::mappo::{MappoConfig, train_mappo};
use crate::learn::replay::Replay;
use crate::learn::run::{
    Base, Trainable, TrainingLog, checkpoint_trials, gaussian, run, schedule_of,
};
use crate::nn::Mlp;
use crate::reward::Reward;
use crate::sim::batch::StepBatch;
use crate::sim::rollout::Policy;
use anyhow::Result;
use corral_core::{BasePolicy, EvaderKind, Rng, Scenario, Vec2};
use serde::{Deserialize, Serialize};

/// The learner a run trains its team with: `algo` in configs and
/// manifests, `--algo` on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Learner {
    /// MADDPG (off-policy, deterministic actors, centralised critics).
    Maddpg,
    /// MAPPO (on-policy, one shared Gaussian actor, centralised value).
    Mappo,
}

impl Learner {
    /// The name in configs, manifests and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Maddpg => "maddpg",
            Self::Mappo => "mappo",
        }
    }

    /// The learner of records written before the learner was recorded.
    #[must_use]
    pub fn recorded_before_choice() -> Self {
        Self::Maddpg
    }
}

/// Settings of a training run: the learner, what its actors' outputs
/// correct, the shared loop's settings, MADDPG's exploration, and each
/// learner's own settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Seed of everything random: networks, noise, sampling, episodes.
    pub seed: u64,
    /// The learner. A record without it was written before MAPPO existed,
    /// so it means MADDPG; settings files are read over
    /// [`TrainConfig::default`] instead, which is MAPPO.
    #[serde(default = "Learner::recorded_before_choice")]
    pub algo: Learner,
    /// Games stepped together (MADDPG; MAPPO's are `mappo.envs`).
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
    /// What turns the actors' outputs into a command: `none` (they are the
    /// command), `greedy` (a residual policy on greedy pursuit) or
    /// `target-choice` (a score per evader; the pursuer flies at the free
    /// one scored highest: MAPPO only), recorded in the actor files so
    /// every runner applies it. Left out, each game gets the form that won
    /// there ([`TrainConfig::base_for`]); a record without it predates
    /// residual policies and started from scratch, which resolves to `none`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<BasePolicy>,
    /// How the actor starts: `teacher` (distilled from the scenario's
    /// teacher by DAgger, then fine-tuned by the learner with `base =
    /// "none"` or `"target-choice"`; the default, which beat MAPPO residual on greedy pursuit in
    /// every cell of Tables I and II) or `scratch` (random weights). A record without it
    /// started from scratch.
    #[serde(default)]
    pub init: Init,
    /// DAgger's settings, with `init = "teacher"`.
    #[serde(default)]
    pub dagger: DaggerConfig,
    /// MADDPG's settings.
    pub maddpg: MaddpgConfig,
    /// MAPPO's settings.
    pub mappo: MappoConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            algo: Learner::Mappo,
            envs: 32,
            env_steps: 300_000,
            warmup: 5_000,
            update_every: 8,
            noise_start: 0.5,
            noise_end: 0.05,
            noise_decay: 0.6,
            checkpoint_every: 25_000,
            checkpoint_trials: 200,
            base: None,
            init: Init::Teacher,
            dagger: DaggerConfig::default(),
            maddpg: MaddpgConfig::default(),
            mappo: MappoConfig::default(),
        }
    }
}

impl TrainConfig {
    /// Hidden width of the chosen learner's actor (the distilled student's).
    #[must_use]
    pub fn actor_hidden(&self) -> usize {
        match self.algo {
            Learner::Maddpg => self.maddpg.hidden,
            Learner::Mappo => self.mappo.hidden,
        }
    }

    /// The base policy this run's actors get in `scenario`: the one set,
    /// else the form measured best there (`results/README.md`, "The
    /// target-choice actor"): a MAPPO student distilled from the teacher
    /// chooses its target where several greedy evaders are to be split
    /// among the team (4v2: 99.7% against the continuous student's 99.4%;
    /// among the corridors 93.4% against 91.1%), and commands the pursuer
    /// elsewhere: a lone evader leaves nothing to choose, and nonlinear
    /// evaders have no planner over target choices to teach it.
    #[must_use]
    pub fn base_for(&self, scenario: &Scenario) -> BasePolicy {
        let split = self.init == Init::Teacher
            && self.algo == Learner::Mappo
            && scenario.evaders() >= 2
            && scenario.params().evader == EvaderKind::Greedy;
        match self.base {
            Some(b) => b,
            None if split => BasePolicy::TargetChoice,
            None => BasePolicy::None,
        }
    }

    /// The chosen learner's discount.
    #[must_use]
    pub fn gamma(&self) -> f32 {
        match self.algo {
            Learner::Maddpg => self.maddpg.gamma,
            Learner::Mappo => self.mappo.gamma,
        }
    }

    /// Checks every setting, naming the first one that cannot work.
    pub fn validate(&self) -> Result<()> {
        let checks: [Check; 7] = [
            (self.envs >= 1, "envs", "must be at least 1"),
            (self.env_steps >= 1, "env_steps", "must be at least 1"),
            (self.update_every >= 1, "update_every", "must be at least 1"),
            (
                self.checkpoint_every == 0 || self.checkpoint_trials >= 1,
                "checkpoint_trials",
                "must be at least 1 while checkpoint_every is set",
            ),
            non_negative(self.noise_start, "noise_start"),
            non_negative(self.noise_end, "noise_end"),
            decay(self.noise_decay, "noise_decay"),
        ];
        let mappo = &self.mappo;
        let one_rollout = (mappo.envs * mappo.rollout) as u64;
        let bad = first_failed(&checks)
            .or_else(|| self.maddpg.invalid())
            .or_else(|| mappo.invalid())
            .or_else(|| (self.init == Init::Teacher).then(|| self.dagger.invalid()).flatten())
            .or_else(|| {
                (self.init == Init::Teacher && self.base == Some(BasePolicy::Greedy)).then_some((
                    "base",
                    "init = \"teacher\" (the default) distils an actor that commands the pursuer or chooses its target: set base = \"none\" or \"target-choice\", or init = \"scratch\" for a residual policy",
                ))
            })
            .or_else(|| {
                (self.base == Some(BasePolicy::TargetChoice) && self.algo != Learner::Mappo).then_some((
                    "base",
                    "a target choice is a discrete action, which MADDPG's deterministic actor cannot take: set algo = \"mappo\"",
                ))
            })
            .or_else(|| {
                (self.algo == Learner::Mappo && self.env_steps < one_rollout).then_some((
                    "env_steps",
                    "must hold at least one MAPPO rollout (mappo.envs x mappo.rollout)",
                ))
            });
        match bad {
            Some((field, why)) => anyhow::bail!("invalid training setting `{field}`: {why}"),
            None => Ok(()),
        }
    }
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
    /// Transitions so far, for the anchor's schedule.
    steps: u64,
}

impl Trainable for MaddpgLearner<'_> {
    type Snapshot = Vec<crate::nn::Mlp>;

    fn explore(&mut self, obs: &[f32], steps: u64, rng: &mut Rng, commands: &mut [Vec2]) -> f32 {
        let cfg = self.cfg;
        let frac = (steps as f32 / (cfg.noise_decay * cfg.env_steps as f32).max(1.0)).min(1.0);
        let noise = cfg.noise_start + (cfg.noise_end - cfg.noise_start) * frac;
        self.steps = steps;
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
            *c = self.base.command(o, f);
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
        let m = &self.cfg.maddpg;
        let held = self.steps as f32 / (m.anchor_decay * self.cfg.env_steps as f32).max(1.0);
        self.net.set_anchor_weight(m.anchor * (1.0 - held).max(0.0));
        self.net.update(&self.replay, self.scale.scale(), rng)
    }

    fn trials(&self, scenario: &Scenario, trials: usize) -> Result<(f64, f64)> {
        let blobs = Team::new(self.net.actors_now())?.bytes(scenario, self.base.policy(), 0)?;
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

/// Trains pursuers on `scenario` with `reward` by `cfg.algo`; returns the
/// team, its actors those of the best checkpoint when checkpoints are on.
/// MADDPG's policy can fall apart late in a run (3v1 with the paper's final
/// reward: 73% success after 1M transitions, 50% after 3M), so the run keeps
/// the best actor it saw rather than the last.
pub fn train(
    scenario: &Scenario,
    reward: &mut dyn Reward,
    cfg: &TrainConfig,
    log: &mut dyn TrainingLog,
) -> Result<Team> {
    train_from(scenario, reward, cfg, log, None)
}

/// The student `init = "teacher"` starts from: the scenario's teacher
/// distilled by DAgger with the run's settings, on every core. It depends
/// on neither the reward nor the learner's other settings, so trainings
/// that share these can distil once ([`train_from`]).
pub fn distil(
    scenario: &Scenario,
    cfg: &TrainConfig,
    round: &mut dyn FnMut(&DaggerRound) -> Result<()>,
) -> Result<Mlp> {
    cfg.validate()?;
    let teacher = teacher_for(scenario, cfg.base_for(scenario))?;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    dagger(
        scenario,
        &teacher,
        &cfg.dagger,
        cfg.actor_hidden(),
        cfg.dagger.seed.unwrap_or(cfg.seed),
        threads,
        round,
    )
}

/// [`train`] with the student of `init = "teacher"` given, as [`distil`]
/// made it for the same scenario and settings; `None` distils it here.
pub fn train_from(
    scenario: &Scenario,
    reward: &mut dyn Reward,
    cfg: &TrainConfig,
    log: &mut dyn TrainingLog,
    student: Option<Mlp>,
) -> Result<Team> {
    cfg.validate()?;
    let base = cfg.base_for(scenario);
    let mut schedule = schedule_of!(cfg);
    // A distilled start is checkpoint 0: fine-tuning keeps the student
    // unless it flies better.
    schedule.checkpoint_start = cfg.init == Init::Teacher;
    let start = match (cfg.init, student) {
        (Init::Scratch, _) => None,
        (Init::Teacher, Some(s)) => Some(s),
        (Init::Teacher, None) => Some(distil(scenario, cfg, &mut |r| log.distilled(r))?),
    };
    if cfg.algo == Learner::Mappo {
        (schedule.envs, schedule.update_every) =
            (cfg.mappo.envs, cfg.mappo.envs * cfg.mappo.rollout);
        return Ok(
            train_mappo(scenario, reward, &schedule, &cfg.mappo, base, start, log)?
                .started_from(cfg.init),
        );
    }
    let n = scenario.pursuers();
    let learner = run(scenario, reward, &schedule, log, |d, rng| MaddpgLearner {
        cfg,
        base: Base::new(base, scenario),
        net: {
            let mut net = Maddpg::new(cfg.maddpg.clone(), n, d, rng);
            if let Some(s) = &start {
                net.start_from(s);
            }
            net
        },
        replay: Replay::new(cfg.maddpg.replay, n, d),
        scale: ReturnScale::new(cfg.envs * n),
        n,
        d,
        raw: Vec::new(),
        flat: Vec::new(),
        steps: 0,
    })?;
    Ok(Team::new(learner.net.actors_now())?.started_from(cfg.init))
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
