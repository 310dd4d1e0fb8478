//! MAPPO (Yu et al. 2022, "The Surprising Effectiveness of PPO in
//! Cooperative Multi-Agent Games"): one Gaussian actor shared by the
//! pursuers, each on its own observation; a centralised value per pursuer
//! on its observation followed by everyone's; generalised advantage
//! estimation over rollouts of many games played together; the clipped
//! surrogate objective with an entropy bonus; value normalisation; several
//! epochs of minibatches per rollout. The exported actor is the mean action.
//! On the target-choice base policy the actor is categorical instead: a
//! softmax over the free evaders' scores, sampled while training, its
//! favourite flown once exported.

use crate::export::{Team, parse_team};
use crate::learn::check::{Check, decay, first_failed, non_negative, positive, width};
use crate::learn::maddpg::Losses;
use crate::learn::run::{Base, Schedule, Trainable, TrainingLog, checkpoint_trials, gaussian, run};
use crate::nn::{Adam, Mlp, Tape, clip_grad_norm, masked_softmax, shuffle};
use crate::reward::Reward;
use crate::sim::batch::StepBatch;
use crate::sim::rollout::Policy;
use anyhow::Result;
use corral_core::{Activation, BasePolicy, Rng, Scenario, Vec2, clamp_to_unit_disk};
use serde::{Deserialize, Serialize};

/// MAPPO's settings. Defaults are the MAPPO paper's for the particle
/// environments (its appendix): 128 games of 25-step rollouts, 10 epochs
/// of one minibatch, learning rate 7e-4, clip 0.2, gamma 0.99, GAE lambda
/// 0.95, entropy 0.01, Huber value loss (delta 10), gradient norm 10,
/// 64-wide ReLU layers; but the actions' standard deviation starts at
/// e^-1 = 0.37, not 1: a residual policy on greedy pursuit learned better
/// with less noise on its unit-length base command (4v2 against greedy
/// evaders, 300k transitions, seed 0: 30.84 mean steps over all trials
/// against 32.61, greedy pursuit 31.29). Not taken over: its value
/// clipping, orthogonal initialisation and Adam epsilon of 1e-5 (the
/// trainer's Adam uses 1e-8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappoConfig {
    /// Games played together.
    pub envs: usize,
    /// Steps of every game per rollout (one update per rollout).
    pub rollout: usize,
    /// Hidden width of the actor and the value network (two hidden layers).
    pub hidden: usize,
    /// Learning rate of both networks (Adam).
    pub lr: f32,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Minibatches per pass.
    pub minibatches: usize,
    /// Probability-ratio clip of the surrogate objective.
    pub clip: f32,
    /// Discount factor.
    pub gamma: f32,
    /// GAE's lambda.
    pub gae_lambda: f32,
    /// Weight of the policy's entropy in its loss.
    pub entropy: f32,
    /// Huber loss delta of the value network, in normalised units.
    pub huber_delta: f32,
    /// Global gradient-norm clip of each network.
    pub grad_clip: f32,
    /// Initial log standard deviation of the actions (learned, one per axis).
    pub log_std_init: f32,
    /// With an actor to start from (distilled from a teacher): the weight of
    /// the squared distance between the actor's mean command and the
    /// starting actor's (for a target choice, the KL divergence of its
    /// choice from the starting actor's) on every observation of a rollout,
    /// added to the policy's loss, so fine-tuning cannot unlearn early what
    /// it started with. It falls linearly to zero over `anchor_decay` of the
    /// run.
    pub anchor: f32,
    /// Share of the run over which `anchor` falls to zero.
    pub anchor_decay: f32,
}

impl Default for MappoConfig {
    fn default() -> Self {
        Self {
            envs: 128,
            rollout: 25,
            hidden: 64,
            lr: 7e-4,
            epochs: 10,
            minibatches: 1,
            clip: 0.2,
            gamma: 0.99,
            gae_lambda: 0.95,
            entropy: 0.01,
            huber_delta: 10.0,
            grad_clip: 10.0,
            log_std_init: -1.0,
            anchor: 1.0,
            anchor_decay: 0.5,
        }
    }
}

impl MappoConfig {
    /// The first setting that cannot work, as (field, why).
    pub(crate) fn invalid(&self) -> Option<(&'static str, &'static str)> {
        let checks: [Check; 13] = [
            (self.envs >= 1, "mappo.envs", "must be at least 1"),
            (self.rollout >= 1, "mappo.rollout", "must be at least 1"),
            width(self.hidden, "mappo.hidden"),
            positive(self.lr, "mappo.lr"),
            (self.epochs >= 1, "mappo.epochs", "must be at least 1"),
            (
                self.minibatches >= 1 && self.minibatches <= self.envs * self.rollout,
                "mappo.minibatches",
                "must be at least 1 and at most envs x rollout",
            ),
            (
                self.clip > 0.0 && self.clip < 1.0,
                "mappo.clip",
                "must be in (0, 1)",
            ),
            (
                (0.0..=1.0).contains(&self.gamma) && (0.0..=1.0).contains(&self.gae_lambda),
                "mappo.gamma",
                "gamma and gae_lambda must be in [0, 1]",
            ),
            non_negative(self.entropy, "mappo.entropy"),
            (
                self.huber_delta > 0.0 && self.grad_clip > 0.0,
                "mappo.huber_delta",
                "huber_delta and grad_clip must be positive",
            ),
            (
                self.log_std_init.is_finite(),
                "mappo.log_std_init",
                "must be finite",
            ),
            non_negative(self.anchor, "mappo.anchor"),
            decay(self.anchor_decay, "mappo.anchor_decay"),
        ];
        first_failed(&checks)
    }
}

/// One rollout's steps as GAE reads them, step-major over `slots`
/// independent sequences (index `t * slots + s`).
pub struct Steps<'a> {
    /// Each step's reward.
    pub rewards: &'a [f32],
    /// The value of each step's observation.
    pub values: &'a [f32],
    /// The value of the observation the step led to, before any reset.
    pub next_values: &'a [f32],
    /// The step ended a game without a future (capture).
    pub terminal: &'a [bool],
    /// The step ended a game either way (capture or step limit): the next
    /// step belongs to a new game.
    pub done: &'a [bool],
    /// Sequences per step.
    pub slots: usize,
}

/// Generalised advantage estimation over `steps`; the value targets are the
/// advantages plus the values. Every slice must hold the same whole number
/// of steps.
pub fn gae(steps: &Steps<'_>, gamma: f32, lambda: f32) -> Result<Vec<f32>> {
    let (n, slots) = (steps.rewards.len(), steps.slots);
    let others = [
        steps.values.len(),
        steps.next_values.len(),
        steps.terminal.len(),
        steps.done.len(),
    ];
    anyhow::ensure!(
        slots >= 1 && n % slots == 0 && others.iter().all(|l| *l == n),
        "GAE needs rewards, values, next values, terminal and done flags of one length, \
         a multiple of {slots} sequences; got {n}, {}, {}, {} and {}",
        others[0],
        others[1],
        others[2],
        others[3]
    );
    Ok(advantages(steps, gamma, lambda))
}

/// [`gae`] on steps whose lengths agree (the learner's own rollout).
fn advantages(steps: &Steps<'_>, gamma: f32, lambda: f32) -> Vec<f32> {
    let Steps {
        rewards,
        values,
        next_values,
        terminal,
        done,
        slots,
    } = *steps;
    let n = rewards.len();
    let mut adv = vec![0.0; n];
    let len = n / slots;
    for s in 0..slots {
        let mut next = 0.0;
        for t in (0..len).rev() {
            let k = t * slots + s;
            let future = if terminal[k] { 0.0 } else { next_values[k] };
            let delta = rewards[k] + gamma * future - values[k];
            let carry = if done[k] { 0.0 } else { next };
            adv[k] = delta + gamma * lambda * carry;
            next = adv[k];
        }
    }
    adv
}

/// Value normalisation as in MAPPO: debiased exponential averages of the
/// value targets' mean and mean square (weight `BETA` on the past), so the
/// value network regresses on targets of unit scale whatever the reward's.
#[derive(Clone, Debug, PartialEq)]
pub struct ValueNorm {
    mean: f64,
    mean_sq: f64,
    debias: f64,
}

impl Default for ValueNorm {
    fn default() -> Self {
        Self::new()
    }
}

impl ValueNorm {
    const BETA: f64 = 0.99999;
    const MIN_VAR: f64 = 1e-2;

    /// No data yet: the identity until the first [`ValueNorm::update`].
    pub fn new() -> Self {
        Self {
            mean: 0.0,
            mean_sq: 0.0,
            debias: 0.0,
        }
    }

    /// Takes in a batch of value targets.
    pub fn update(&mut self, targets: &[f32]) {
        if targets.is_empty() {
            return;
        }
        let n = targets.len() as f64;
        let m = targets.iter().map(|v| f64::from(*v)).sum::<f64>() / n;
        let sq = targets.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / n;
        self.mean = Self::BETA * self.mean + (1.0 - Self::BETA) * m;
        self.mean_sq = Self::BETA * self.mean_sq + (1.0 - Self::BETA) * sq;
        self.debias = Self::BETA * self.debias + (1.0 - Self::BETA);
    }

    /// The mean and standard deviation targets are normalised with.
    pub fn stats(&self) -> (f64, f64) {
        if self.debias <= 0.0 {
            return (0.0, 1.0);
        }
        let mean = self.mean / self.debias;
        let var = (self.mean_sq / self.debias - mean * mean).max(Self::MIN_VAR);
        (mean, var.sqrt())
    }

    /// `(v - mean) / std`.
    pub fn normalize(&self, v: f32) -> f32 {
        let (m, s) = self.stats();
        ((f64::from(v) - m) / s) as f32
    }

    /// `v * std + mean`, the inverse of [`ValueNorm::normalize`].
    pub fn denormalize(&self, v: f32) -> f32 {
        let (m, s) = self.stats();
        (f64::from(v) * s + m) as f32
    }
}

/// The clipped surrogate's loss on one sample and its derivative with
/// respect to the new log-probability: `-min(r A, clip(r) A)` with
/// `r = exp(logp_new - logp_old)`.
pub fn surrogate(logp_new: f32, logp_old: f32, advantage: f32, clip: f32) -> (f32, f32) {
    // Bounded so a far-off sample cannot make the ratio (and a gradient) infinite.
    let r = (logp_new - logp_old).clamp(-20.0, 20.0).exp();
    let clipped = r.clamp(1.0 - clip, 1.0 + clip);
    let (plain, cut) = (r * advantage, clipped * advantage);
    if plain <= cut || clipped == r {
        (-plain, -plain)
    } else {
        // The clipped term is the smaller one and flat in r.
        (-cut, 0.0)
    }
}

const HALF_LN_TAU: f32 = 0.918_938_5; // ln(2 pi) / 2

/// Log-density of `a` under independent normals of means `mu` and log
/// standard deviations `log_std`.
pub fn log_prob(a: [f32; 2], mu: [f32; 2], log_std: [f32; 2]) -> f32 {
    (0..2)
        .map(|d| {
            let z = (a[d] - mu[d]) * (-log_std[d]).exp();
            -0.5 * z * z - log_std[d] - HALF_LN_TAU
        })
        .sum()
}

/// The probabilities of a target choice: the softmax of one row of
/// `scores` over the evaders `obs` marks free (see [`corral_core::observe`]),
/// zero for the captured; false when none is free.
fn choice_probs(scores: &[f32], obs: &[f32], p: &mut [f32]) -> bool {
    masked_softmax(scores, |j| obs.get(6 + 5 * j).is_some_and(|c| *c < 0.5), p)
}

/// `-sum p ln p` over the nonzero probabilities.
fn entropy_of(p: &[f32]) -> f32 {
    -p.iter()
        .filter(|v| **v > 0.0)
        .map(|v| v * v.ln())
        .sum::<f32>()
}

/// One rollout of every game: what each pursuer saw, did and got, step-major
/// then env then pursuer. An action is a sampled velocity (two values) or
/// the index of the chosen evader (one; -1 when none was free).
#[derive(Default)]
struct Rollout {
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    logp: Vec<f32>,
    rewards: Vec<f32>,
    terminal: Vec<bool>,
    done: Vec<bool>,
}

impl Rollout {
    fn clear(&mut self) {
        self.obs.clear();
        self.next_obs.clear();
        self.actions.clear();
        self.logp.clear();
        self.rewards.clear();
        self.terminal.clear();
        self.done.clear();
    }
}

/// A minibatch of a target choice's update: the actor's scores `out` (and
/// the starting actor's, while the anchor holds), each row's observation,
/// index into the rollout, sampled evader, old log-probability and advantage.
struct ChoiceBatch<'a> {
    out: &'a [f32],
    start: Option<&'a [f32]>,
    obs: &'a [f32],
    idx: &'a [usize],
    actions: &'a [f32],
    logp: &'a [f32],
    adv: &'a [f32],
    k: usize,
    cfg: &'a MappoConfig,
    anchor_weight: f32,
}

/// The loss of a target choice's minibatch and its gradient with respect to
/// the scores, written into `grad`: the clipped surrogate, minus the
/// entropy bonus, plus the anchor's KL divergence of the starting actor's
/// choice from this one's. Rows without a free evader add nothing.
fn choice_gradients(batch: &ChoiceBatch<'_>, grad: &mut Vec<f32>) -> f64 {
    let (k, m, cfg) = (batch.k, batch.idx.len(), batch.cfg);
    let d = batch.obs.len() / m.max(1);
    grad.clear();
    grad.resize(m * k, 0.0);
    let (mut p, mut p0) = (vec![0.0; k], vec![0.0; k]);
    let inv = 1.0 / m as f32;
    let mut loss = 0.0f64;
    for (j, &row) in batch.idx.iter().enumerate() {
        let obs = &batch.obs[j * d..(j + 1) * d];
        let a = batch.actions[row];
        if a < 0.0 || !choice_probs(&batch.out[j * k..(j + 1) * k], obs, &mut p) {
            continue;
        }
        let a = a as usize;
        let (l, dlogp) = surrogate(
            p[a].max(1e-30).ln(),
            batch.logp[row],
            batch.adv[row],
            cfg.clip,
        );
        let h = entropy_of(&p);
        loss += f64::from((l - cfg.entropy * h) * inv);
        let g = &mut grad[j * k..(j + 1) * k];
        for (i, (g, pi)) in g.iter_mut().zip(&p).enumerate() {
            if *pi > 0.0 {
                let onehot = f32::from(u8::from(i == a));
                // d(-H)/dz_i = p_i (ln p_i + H).
                *g = inv * (dlogp * (onehot - pi) + cfg.entropy * pi * (pi.ln() + h));
            }
        }
        if let Some(start) = batch.start
            && choice_probs(&start[j * k..(j + 1) * k], obs, &mut p0)
        {
            let w = batch.anchor_weight;
            for ((g, pi), qi) in g.iter_mut().zip(&p).zip(&p0) {
                if *qi > 0.0 {
                    loss += f64::from(w * inv * qi * (qi.ln() - pi.max(1e-30).ln()));
                }
                // d KL(p0 || p) / dz_i = p_i - p0_i.
                *g += w * inv * (pi - qi);
            }
        }
    }
    loss
}

/// MAPPO in the shared loop.
struct MappoLearner<'a> {
    cfg: &'a MappoConfig,
    base: Base,
    /// The actor is a target choice (categorical), not a Gaussian velocity.
    choice: bool,
    actor: Mlp,
    log_std: [f32; 2],
    value: Mlp,
    actor_opt: Adam,
    std_opt: Adam,
    value_opt: Adam,
    norm: ValueNorm,
    buf: Rollout,
    /// This step's sampled actions and their log-probabilities.
    pending: (Vec<f32>, Vec<f32>),
    n: usize,
    d: usize,
    tape: Tape,
    /// The actor training started from, when it did not start from scratch
    /// ([`MappoConfig::anchor`]), with a tape of its own.
    anchor: Option<(Mlp, Tape)>,
    /// Transitions of the whole run and so far.
    env_steps: u64,
    steps: u64,
}

impl MappoLearner<'_> {
    /// Every row's value-network input: its pursuer's observation, then the
    /// observations of the whole team in pursuer order.
    fn value_inputs(&self, obs: &[f32]) -> Vec<f32> {
        let (n, d) = (self.n, self.d);
        let mut x = Vec::with_capacity(obs.len() * (n + 1));
        for team in obs.chunks_exact(n * d) {
            for own in team.chunks_exact(d) {
                x.extend_from_slice(own);
                x.extend_from_slice(team);
            }
        }
        x
    }

    /// Denormalised values of every row of `x` (rows of [`Self::value_inputs`]).
    fn values(&mut self, x: &[f32]) -> Vec<f32> {
        let rows = x.len() / (self.d * (self.n + 1));
        let v = self.value.forward(x, rows, &mut self.tape);
        v.iter().map(|v| self.norm.denormalize(*v)).collect()
    }
}

impl Trainable for MappoLearner<'_> {
    type Snapshot = (Mlp, [f32; 2]);

    /// The exploration reported is the actions' mean standard deviation, or
    /// for a target choice the mean entropy of the choice in nats.
    fn explore(&mut self, obs: &[f32], steps: u64, rng: &mut Rng, commands: &mut [Vec2]) -> f32 {
        self.steps = steps;
        let rows = commands.len();
        let out = self.actor.forward(obs, rows, &mut self.tape);
        let (actions, logp) = &mut self.pending;
        actions.clear();
        logp.clear();
        if self.choice {
            let k = out.len() / rows.max(1);
            let (mut p, mut onehot, mut entropy) = (vec![0.0; k], vec![0.0; k], 0.0);
            for ((c, z), o) in commands
                .iter_mut()
                .zip(out.chunks_exact(k))
                .zip(obs.chunks_exact(self.d))
            {
                if !choice_probs(z, o, &mut p) {
                    actions.push(-1.0);
                    logp.push(0.0);
                    *c = Vec2::ZERO;
                    continue;
                }
                entropy += entropy_of(&p);
                let u = rng.unit_f32();
                let mut j = p.iter().rposition(|v| *v > 0.0).unwrap_or(0);
                let mut acc = 0.0;
                for (i, v) in p.iter().enumerate() {
                    acc += v;
                    if *v > 0.0 && u < acc {
                        j = i;
                        break;
                    }
                }
                actions.push(j as f32);
                logp.push(p[j].ln());
                // The sampled evader as the only score: the command flown.
                onehot.fill(0.0);
                onehot[j] = 1.0;
                *c = self.base.command(o, &onehot);
            }
            return entropy / rows.max(1) as f32;
        }
        let std = self.log_std.map(f32::exp);
        for ((c, m), o) in commands
            .iter_mut()
            .zip(out.chunks_exact(2))
            .zip(obs.chunks_exact(self.d))
        {
            let a = [m[0] + std[0] * gaussian(rng), m[1] + std[1] * gaussian(rng)];
            actions.extend_from_slice(&a);
            logp.push(log_prob(a, [m[0], m[1]], self.log_std));
            // Limited as the game will limit it, so reward programs see the
            // command flown; the log-density stays that of the raw sample.
            *c = clamp_to_unit_disk(self.base.command(o, &a));
        }
        0.5 * (std[0] + std[1])
    }

    fn remember(&mut self, obs: &[f32], step: &StepBatch) {
        let b = &mut self.buf;
        b.obs.extend_from_slice(obs);
        b.next_obs.extend_from_slice(&step.next_obs);
        b.actions.extend_from_slice(&self.pending.0);
        b.logp.extend_from_slice(&self.pending.1);
        b.rewards.extend_from_slice(&step.rewards);
        for (t, d) in step.terminal.iter().zip(&step.done) {
            b.terminal.extend(std::iter::repeat_n(*t, self.n));
            b.done.extend(std::iter::repeat_n(*d, self.n));
        }
    }

    fn ready(&self) -> bool {
        true
    }

    fn update(&mut self, rng: &mut Rng) -> Losses {
        let cfg = self.cfg;
        let obs = std::mem::take(&mut self.buf.obs);
        let next_obs = std::mem::take(&mut self.buf.next_obs);
        let value_x = self.value_inputs(&obs);
        let values = self.values(&value_x);
        let next_values = self.values(&self.value_inputs(&next_obs));
        let b = &self.buf;
        let steps = Steps {
            rewards: &b.rewards,
            values: &values,
            next_values: &next_values,
            terminal: &b.terminal,
            done: &b.done,
            slots: cfg.envs * self.n,
        };
        let mut adv = advantages(&steps, cfg.gamma, cfg.gae_lambda);
        let targets: Vec<f32> = adv.iter().zip(&values).map(|(a, v)| a + v).collect();
        self.norm.update(&targets);
        let targets: Vec<f32> = targets.iter().map(|t| self.norm.normalize(*t)).collect();
        // Advantages normalised over the rollout.
        let rows = adv.len();
        let mean = adv.iter().sum::<f32>() / rows as f32;
        let var = adv.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / rows as f32;
        let inv = 1.0 / (var.sqrt() + 1e-5);
        adv.iter_mut().for_each(|a| *a = (*a - mean) * inv);
        let (d, vd) = (self.d, self.d * (self.n + 1));

        let mut order: Vec<usize> = (0..rows).collect();
        let size = rows.div_ceil(cfg.minibatches);
        let (mut mb_obs, mut mb_vx) = (Vec::new(), Vec::new());
        let mut grad_out = Vec::new();
        let mut grads = vec![0.0; self.actor.params.len() + 2];
        let mut vgrads = vec![0.0; self.value.params.len()];
        let (mut actor_loss, mut value_loss, mut batches) = (0.0, 0.0, 0.0);
        let frac = self.steps as f32 / (cfg.anchor_decay * self.env_steps as f32).max(1.0);
        let anchor_weight = cfg.anchor * (1.0 - frac).max(0.0);
        for _ in 0..cfg.epochs {
            shuffle(&mut order, rng);
            for idx in order.chunks(size) {
                let m = idx.len();
                mb_obs.clear();
                mb_vx.clear();
                for &k in idx {
                    mb_obs.extend_from_slice(&obs[k * d..(k + 1) * d]);
                    mb_vx.extend_from_slice(&value_x[k * vd..(k + 1) * vd]);
                }
                let out = self.actor.forward(&mb_obs, m, &mut self.tape);
                let anchored = self.anchor.as_mut().filter(|_| anchor_weight > 0.0);
                let mut grad_std = [0.0f32; 2];
                actor_loss += if self.choice {
                    let k = out.len() / m;
                    let start = anchored.map(|(start, tape)| start.forward(&mb_obs, m, tape));
                    choice_gradients(
                        &ChoiceBatch {
                            out,
                            start,
                            obs: &mb_obs,
                            idx,
                            actions: &b.actions,
                            logp: &b.logp,
                            adv: &adv,
                            k,
                            cfg,
                            anchor_weight,
                        },
                        &mut grad_out,
                    )
                } else {
                    // The policy: surrogate through the mean and the log std.
                    grad_out.clear();
                    let inv_std = self.log_std.map(|l| (-l).exp());
                    let mut loss = 0.0;
                    for (j, &k) in idx.iter().enumerate() {
                        let a = [b.actions[2 * k], b.actions[2 * k + 1]];
                        let mu_j = [out[2 * j], out[2 * j + 1]];
                        let logp = log_prob(a, mu_j, self.log_std);
                        let (l, dlogp) = surrogate(logp, b.logp[k], adv[k], cfg.clip);
                        loss += l;
                        for axis in 0..2 {
                            let z = (a[axis] - mu_j[axis]) * inv_std[axis];
                            grad_out.push(dlogp * z * inv_std[axis] / m as f32);
                            grad_std[axis] += dlogp * (z * z - 1.0) / m as f32;
                        }
                    }
                    // The entropy, sum(log_std) + const per sample, raises log std.
                    let entropy: f32 = self.log_std.iter().map(|l| l + 0.5 + HALF_LN_TAU).sum();
                    for g in &mut grad_std {
                        *g -= cfg.entropy;
                    }
                    let mut total = f64::from(loss / m as f32 - cfg.entropy * entropy);
                    // Held near the starting actor: w |mu - mu0|^2 per sample.
                    if let Some((start, tape)) = anchored {
                        let mu0 = start.forward(&mb_obs, m, tape);
                        let mut held = 0.0;
                        for (g, (a, b)) in grad_out.iter_mut().zip(out.iter().zip(mu0)) {
                            held += (a - b) * (a - b);
                            *g += 2.0 * anchor_weight * (a - b) / m as f32;
                        }
                        total += f64::from(anchor_weight * held / m as f32);
                    }
                    total
                };
                // One gradient-norm clip over the actor's weights and its log std.
                let (weights, std_grads) = grads.split_at_mut(self.actor.params.len());
                self.actor
                    .backward(&mb_obs, m, &mut self.tape, &grad_out, Some(weights), None);
                std_grads.copy_from_slice(&grad_std);
                clip_grad_norm(&mut grads, cfg.grad_clip);
                let (weights, std_grads) = grads.split_at(self.actor.params.len());
                self.actor_opt.step(&mut self.actor.params, weights);
                self.std_opt.step(&mut self.log_std, std_grads);

                // The value network: Huber loss on the normalised targets.
                let v = self.value.forward(&mb_vx, m, &mut self.tape);
                let mut dv = Vec::with_capacity(m);
                let mut loss = 0.0;
                for (j, &k) in idx.iter().enumerate() {
                    let e = v[j] - targets[k];
                    let (l, g) = if e.abs() <= cfg.huber_delta {
                        (0.5 * e * e, e)
                    } else {
                        (
                            cfg.huber_delta * (e.abs() - 0.5 * cfg.huber_delta),
                            cfg.huber_delta * e.signum(),
                        )
                    };
                    loss += l;
                    dv.push(g / m as f32);
                }
                value_loss += f64::from(loss / m as f32);
                self.value
                    .backward(&mb_vx, m, &mut self.tape, &dv, Some(&mut vgrads), None);
                clip_grad_norm(&mut vgrads, cfg.grad_clip);
                self.value_opt.step(&mut self.value.params, &vgrads);
                batches += 1.0;
            }
        }
        self.buf.clear();
        // The emptied buffers keep their capacity for the next rollout.
        self.buf.obs = obs;
        self.buf.obs.clear();
        self.buf.next_obs = next_obs;
        self.buf.next_obs.clear();
        Losses {
            critic: (value_loss / batches) as f32,
            actor: (actor_loss / batches) as f32,
        }
    }

    fn trials(&self, scenario: &Scenario, trials: usize) -> Result<(f64, f64)> {
        let blobs = Team::shared(self.actor.clone()).bytes(scenario, self.base.policy(), 0)?;
        let actors = parse_team(&blobs)?;
        checkpoint_trials(scenario, Policy::Actors(&actors), trials)
    }

    fn snapshot(&self) -> Self::Snapshot {
        (self.actor.clone(), self.log_std)
    }

    fn restore(&mut self, (actor, log_std): Self::Snapshot) {
        self.actor = actor;
        self.log_std = log_std;
    }
}

/// Trains one actor shared by the pursuers with MAPPO on `schedule` (its
/// games and update rounds those of `m`), from `start` when given (held near
/// it early, [`MappoConfig::anchor`]); returns it, that of the best
/// checkpoint when checkpoints are on, as the team.
#[allow(clippy::too_many_arguments)]
pub(crate) fn train_mappo(
    scenario: &Scenario,
    reward: &mut dyn Reward,
    schedule: &Schedule,
    m: &MappoConfig,
    base: BasePolicy,
    start: Option<Mlp>,
    log: &mut dyn TrainingLog,
) -> Result<Team> {
    let n = scenario.pursuers();
    let d = corral_core::ObservationLayout::for_scenario(scenario).len();
    let h = m.hidden;
    let base = Base::new(base, scenario);
    let choice = base.policy() == BasePolicy::TargetChoice;
    let sizes = [d, h, h, base.outputs()];
    // Scores of a target choice are unbounded; a velocity lies in [-1, 1]^2.
    let last = if choice {
        Activation::Identity
    } else {
        Activation::Tanh
    };
    if let Some(s) = &start {
        anyhow::ensure!(
            s.sizes() == sizes,
            "the starting actor has layers {:?}; MAPPO's actor here needs {sizes:?}",
            s.sizes()
        );
    }
    let learner = run(scenario, reward, schedule, log, |d, rng| {
        let fresh = Mlp::new(&sizes, &[Activation::Relu, Activation::Relu, last], rng);
        let actor = start.clone().unwrap_or(fresh);
        let value = Mlp::new(
            &[d * (n + 1), h, h, 1],
            &[Activation::Relu, Activation::Relu, Activation::Identity],
            rng,
        );
        MappoLearner {
            cfg: m,
            base: base.clone(),
            choice,
            actor_opt: Adam::new(actor.params.len(), m.lr),
            std_opt: Adam::new(2, m.lr),
            value_opt: Adam::new(value.params.len(), m.lr),
            actor,
            log_std: [m.log_std_init; 2],
            value,
            norm: ValueNorm::new(),
            buf: Rollout::default(),
            pending: (Vec::new(), Vec::new()),
            n,
            d,
            tape: Tape::default(),
            anchor: start.map(|s| (s, Tape::default())),
            env_steps: schedule.env_steps,
            steps: 0,
        }
    })?;
    Ok(Team::shared(learner.actor))
}
