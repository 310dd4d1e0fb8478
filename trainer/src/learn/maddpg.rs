//! MADDPG (Lowe et al. 2017; the paper's Section II-B): a decentralised actor
//! per pursuer on its own observation, a centralised critic per pursuer on all
//! observations and actions, target networks with soft updates, and clipped
//! gradients. With `share_actor`, identical pursuers share one actor (its
//! gradient is the sum of every pursuer's policy gradient).

use crate::learn::check::{Check, decay, first_failed, non_negative, positive, unit, width};
use crate::learn::replay::{Replay, Transitions};
use crate::nn::{Adam, Mlp, Tape, clip_grad_norm, soft_update};
use corral_core::{Activation, Rng};
use serde::{Deserialize, Serialize};

/// MADDPG's settings. Defaults start from openai/maddpg (2x64 ReLU, gamma
/// 0.95, tau 0.01, clip 0.5) and are tuned for this game: a smaller learning
/// rate and batch with more frequent updates learn faster here (see README).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaddpgConfig {
    /// Hidden width of actors and critics (two hidden layers).
    pub hidden: usize,
    /// Actor learning rate (Adam).
    pub actor_lr: f32,
    /// Critic learning rate (Adam).
    pub critic_lr: f32,
    /// Discount factor.
    pub gamma: f32,
    /// Soft target update rate.
    pub tau: f32,
    /// Transitions per update.
    pub batch: usize,
    /// Replay capacity in transitions.
    pub replay: usize,
    /// Global gradient-norm clip for every network.
    pub grad_clip: f32,
    /// Penalty on the squared actor output (openai/maddpg uses 1e-3).
    pub action_reg: f32,
    /// One actor for all pursuers.
    pub share_actor: bool,
    /// Divide rewards by the running standard deviation of the discounted
    /// return, so the critic's targets keep one scale whatever the reward
    /// program's weights (Engstrom et al. 2020, "reward scaling").
    pub scale_rewards: bool,
    /// With an actor to start from (distilled from a teacher): the weight of
    /// the squared distance between the actor's command and the starting
    /// actor's on every sampled observation, added to the actor's loss, as
    /// MAPPO's `anchor`. It falls linearly to zero over `anchor_decay` of
    /// the run.
    pub anchor: f32,
    /// Share of the run over which `anchor` falls to zero.
    pub anchor_decay: f32,
}

impl MaddpgConfig {
    /// The first setting that cannot work, as (field, why).
    pub(crate) fn invalid(&self) -> Option<(&'static str, &'static str)> {
        let checks: [Check; 10] = [
            width(self.hidden, "maddpg.hidden"),
            positive(self.actor_lr, "maddpg.actor_lr"),
            positive(self.critic_lr, "maddpg.critic_lr"),
            unit(self.gamma, "maddpg.gamma"),
            decay(self.tau, "maddpg.tau"),
            (
                self.batch >= 1 && self.replay >= self.batch,
                "maddpg.batch",
                "must be at least 1 and at most maddpg.replay",
            ),
            positive(self.grad_clip, "maddpg.grad_clip"),
            non_negative(self.anchor, "maddpg.anchor"),
            decay(self.anchor_decay, "maddpg.anchor_decay"),
            non_negative(self.action_reg, "maddpg.action_reg"),
        ];
        first_failed(&checks)
    }
}

impl Default for MaddpgConfig {
    fn default() -> Self {
        Self {
            hidden: 64,
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            gamma: 0.9,
            tau: 0.01,
            batch: 256,
            replay: 200_000,
            grad_clip: 0.5,
            action_reg: 1e-3,
            share_actor: true,
            scale_rewards: true,
            anchor: 1.0,
            anchor_decay: 0.5,
        }
    }
}

/// Losses of one update round, averaged over critics and actors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Losses {
    /// Mean squared TD error.
    pub critic: f32,
    /// Minus the mean Q of the actors' actions.
    pub actor: f32,
}

struct Net {
    net: Mlp,
    target: Mlp,
    adam: Adam,
    grads: Vec<f32>,
}

impl Net {
    fn new(sizes: &[usize], last: Activation, lr: f32, rng: &mut Rng) -> Self {
        let mut acts = vec![Activation::Relu; sizes.len() - 2];
        acts.push(last);
        let net = Mlp::new(sizes, &acts, rng);
        let len = net.params.len();
        Self {
            target: net.clone(),
            net,
            adam: Adam::new(len, lr),
            grads: vec![0.0; len],
        }
    }

    fn apply(&mut self, clip: f32, tau: f32) {
        clip_grad_norm(&mut self.grads, clip);
        self.adam.step(&mut self.net.params, &self.grads);
        soft_update(&mut self.target.params, &self.net.params, tau);
    }
}

/// The learner.
pub struct Maddpg {
    cfg: MaddpgConfig,
    agents: usize,
    obs_dim: usize,
    actors: Vec<Net>,
    critics: Vec<Net>,
    batch: Transitions,
    tape: Tape,
    critic_tape: Tape,
    agent_obs: Vec<f32>,
    agent_next: Vec<f32>,
    next_actions: Vec<f32>,
    new_actions: Vec<f32>,
    x: Vec<f32>,
    x_next: Vec<f32>,
    dq: Vec<f32>,
    dx: Vec<f32>,
    da: Vec<f32>,
    /// The actor training started from ([`Maddpg::start_from`]) and the
    /// weight of the pull towards it now.
    anchor: Option<(Mlp, f32)>,
    anchor_tape: Tape,
}

/// Copies agent `i`'s `width` columns of every row into `out`, agent-major.
fn gather_agents(rows: &[f32], agents: usize, width: usize, out: &mut Vec<f32>) {
    let batch = rows.len() / (agents * width);
    out.resize(rows.len(), 0.0);
    for i in 0..agents {
        for b in 0..batch {
            let src = &rows[(b * agents + i) * width..(b * agents + i + 1) * width];
            out[(i * batch + b) * width..(i * batch + b + 1) * width].copy_from_slice(src);
        }
    }
}

impl Maddpg {
    /// A learner for `agents` pursuers observing `obs_dim` values each.
    pub fn new(cfg: MaddpgConfig, agents: usize, obs_dim: usize, rng: &mut Rng) -> Self {
        let h = cfg.hidden;
        let actors = (0..if cfg.share_actor { 1 } else { agents })
            .map(|_| Net::new(&[obs_dim, h, h, 2], Activation::Tanh, cfg.actor_lr, rng))
            .collect();
        let joint = agents * (obs_dim + 2);
        let critics = (0..agents)
            .map(|_| Net::new(&[joint, h, h, 1], Activation::Identity, cfg.critic_lr, rng))
            .collect();
        Self {
            cfg,
            agents,
            obs_dim,
            actors,
            critics,
            batch: Transitions::default(),
            tape: Tape::default(),
            critic_tape: Tape::default(),
            agent_obs: Vec::new(),
            agent_next: Vec::new(),
            next_actions: Vec::new(),
            new_actions: Vec::new(),
            x: Vec::new(),
            x_next: Vec::new(),
            dq: Vec::new(),
            dx: Vec::new(),
            da: Vec::new(),
            anchor: None,
            anchor_tape: Tape::default(),
        }
    }

    /// Starts every actor (and its target) from `actor`, which the actors'
    /// updates are then pulled towards with [`Maddpg::set_anchor_weight`].
    pub fn start_from(&mut self, actor: &Mlp) {
        for a in &mut self.actors {
            a.net = actor.clone();
            a.target = actor.clone();
        }
        self.anchor = Some((actor.clone(), 0.0));
    }

    /// The weight of the pull towards the starting actor from now on.
    pub fn set_anchor_weight(&mut self, weight: f32) {
        if let Some((_, w)) = &mut self.anchor {
            *w = weight;
        }
    }

    /// The settings.
    pub fn config(&self) -> &MaddpgConfig {
        &self.cfg
    }

    /// The actor of pursuer `i` (the shared one when sharing).
    pub fn actor(&self, i: usize) -> &Mlp {
        &self.actors[if self.cfg.share_actor { 0 } else { i }].net
    }

    /// Copies of the current actors.
    pub fn actors_now(&self) -> Vec<Mlp> {
        self.actors.iter().map(|a| a.net.clone()).collect()
    }

    /// Puts back actors taken by [`Maddpg::actors_now`] (targets, critics
    /// and optimisers stay as they are).
    pub fn restore_actors(&mut self, actors: Vec<Mlp>) {
        for (a, net) in self.actors.iter_mut().zip(actors) {
            a.net = net;
        }
    }

    /// Number of distinct actors.
    pub fn actor_count(&self) -> usize {
        self.actors.len()
    }

    /// Deterministic actions (tanh outputs) for `obs`: rows of env-major,
    /// pursuer-minor observations. Written to `out`, two values per row.
    pub fn act(&mut self, obs: &[f32], out: &mut Vec<f32>) {
        let rows = obs.len() / self.obs_dim;
        out.resize(rows * 2, 0.0);
        if self.cfg.share_actor {
            let y = self.actors[0].net.forward(obs, rows, &mut self.tape);
            out.copy_from_slice(y);
            return;
        }
        let envs = rows / self.agents;
        gather_agents(obs, self.agents, self.obs_dim, &mut self.agent_obs);
        for i in 0..self.agents {
            let x = &self.agent_obs[i * envs * self.obs_dim..(i + 1) * envs * self.obs_dim];
            let y = self.actors[i].net.forward(x, envs, &mut self.tape);
            for e in 0..envs {
                out[(e * self.agents + i) * 2..(e * self.agents + i) * 2 + 2]
                    .copy_from_slice(&y[e * 2..e * 2 + 2]);
            }
        }
    }

    /// Actions of the actors (or target actors) for agent-major observations,
    /// written agent-major into `out`.
    fn agent_actions(
        &mut self,
        target: bool,
        agent_major: &[f32],
        batch: usize,
        out: &mut Vec<f32>,
    ) {
        out.resize(self.agents * batch * 2, 0.0);
        let d = self.obs_dim;
        if self.cfg.share_actor {
            let a = &self.actors[0];
            let net = if target { &a.target } else { &a.net };
            out.copy_from_slice(net.forward(agent_major, self.agents * batch, &mut self.tape));
            return;
        }
        for i in 0..self.agents {
            let a = &self.actors[i];
            let net = if target { &a.target } else { &a.net };
            let y = net.forward(
                &agent_major[i * batch * d..(i + 1) * batch * d],
                batch,
                &mut self.tape,
            );
            out[i * batch * 2..(i + 1) * batch * 2].copy_from_slice(y);
        }
    }

    /// One update round: every critic, then every actor, then the targets.
    /// Stored rewards are multiplied by `reward_scale`.
    pub fn update(&mut self, replay: &Replay, reward_scale: f32, rng: &mut Rng) -> Losses {
        let (n, d, bsz) = (self.agents, self.obs_dim, self.cfg.batch);
        let mut batch = std::mem::take(&mut self.batch);
        replay.sample(bsz, rng, &mut batch);
        let joint = n * (d + 2);
        let mut agent_obs = std::mem::take(&mut self.agent_obs);
        let mut agent_next = std::mem::take(&mut self.agent_next);
        gather_agents(&batch.obs, n, d, &mut agent_obs);
        gather_agents(&batch.next_obs, n, d, &mut agent_next);

        // Critic inputs: all observations, then all actions.
        let mut next_actions = std::mem::take(&mut self.next_actions);
        self.agent_actions(true, &agent_next, bsz, &mut next_actions);
        self.x.resize(bsz * joint, 0.0);
        self.x_next.resize(bsz * joint, 0.0);
        for b in 0..bsz {
            let row = &mut self.x[b * joint..(b + 1) * joint];
            row[..n * d].copy_from_slice(&batch.obs[b * n * d..(b + 1) * n * d]);
            row[n * d..].copy_from_slice(&batch.actions[b * n * 2..(b + 1) * n * 2]);
            let row = &mut self.x_next[b * joint..(b + 1) * joint];
            row[..n * d].copy_from_slice(&batch.next_obs[b * n * d..(b + 1) * n * d]);
            for i in 0..n {
                row[n * d + 2 * i..n * d + 2 * i + 2]
                    .copy_from_slice(&next_actions[(i * bsz + b) * 2..(i * bsz + b) * 2 + 2]);
            }
        }

        let mut losses = Losses::default();
        self.dq.resize(bsz, 0.0);
        for i in 0..n {
            let c = &mut self.critics[i];
            let q_next = c
                .target
                .forward(&self.x_next, bsz, &mut self.critic_tape)
                .to_vec();
            let q = c.net.forward(&self.x, bsz, &mut self.critic_tape);
            let mut loss = 0.0;
            for b in 0..bsz {
                let y = reward_scale * batch.rewards[b * n + i]
                    + self.cfg.gamma * (1.0 - batch.terminal[b]) * q_next[b];
                let err = q[b] - y;
                loss += err * err;
                self.dq[b] = 2.0 * err / bsz as f32;
            }
            losses.critic += loss / bsz as f32 / n as f32;
            c.net.backward(
                &self.x,
                bsz,
                &mut self.critic_tape,
                &self.dq,
                Some(&mut c.grads),
                None,
            );
            c.apply(self.cfg.grad_clip, self.cfg.tau);
        }

        // Actors: each pursuer's action replaced by its actor's, others from the batch.
        let mut new_actions = std::mem::take(&mut self.new_actions);
        self.agent_actions(false, &agent_obs, bsz, &mut new_actions);
        self.da.resize(n * bsz * 2, 0.0);
        self.dx.resize(bsz * joint, 0.0);
        self.dq.fill(-1.0 / bsz as f32);
        for i in 0..n {
            let mut xi = std::mem::take(&mut self.x_next);
            xi.copy_from_slice(&self.x);
            for b in 0..bsz {
                xi[b * joint + n * d + 2 * i..b * joint + n * d + 2 * i + 2]
                    .copy_from_slice(&new_actions[(i * bsz + b) * 2..(i * bsz + b) * 2 + 2]);
            }
            let c = &self.critics[i];
            let q = c.net.forward(&xi, bsz, &mut self.critic_tape);
            losses.actor -= q.iter().sum::<f32>() / bsz as f32 / n as f32;
            c.net.backward(
                &xi,
                bsz,
                &mut self.critic_tape,
                &self.dq,
                None,
                Some(&mut self.dx),
            );
            let reg = 2.0 * self.cfg.action_reg / (bsz * 2) as f32;
            for b in 0..bsz {
                for k in 0..2 {
                    let a = new_actions[(i * bsz + b) * 2 + k];
                    self.da[(i * bsz + b) * 2 + k] =
                        self.dx[b * joint + n * d + 2 * i + k] + reg * a;
                }
            }
            self.x_next = xi;
        }
        if let Some((start, w)) = self.anchor.as_ref().filter(|(_, w)| *w > 0.0) {
            // d/da of w * |a - a0|^2, per pursuer's rows as the Q term's.
            let a0 = start.forward(&agent_obs, n * bsz, &mut self.anchor_tape);
            for ((g, a), b) in self.da.iter_mut().zip(&new_actions).zip(a0) {
                *g += 2.0 * w * (a - b) / bsz as f32;
            }
        }
        if self.cfg.share_actor {
            // The tape still holds the shared actor's forward pass over `agent_obs`.
            let a = &mut self.actors[0];
            a.net.backward(
                &agent_obs,
                n * bsz,
                &mut self.tape,
                &self.da,
                Some(&mut a.grads),
                None,
            );
            a.apply(self.cfg.grad_clip, self.cfg.tau);
        } else {
            for i in 0..n {
                let a = &mut self.actors[i];
                let x = &agent_obs[i * bsz * d..(i + 1) * bsz * d];
                a.net.forward(x, bsz, &mut self.tape);
                let g = &self.da[i * bsz * 2..(i + 1) * bsz * 2];
                a.net
                    .backward(x, bsz, &mut self.tape, g, Some(&mut a.grads), None);
                a.apply(self.cfg.grad_clip, self.cfg.tau);
            }
        }
        self.batch = batch;
        self.agent_obs = agent_obs;
        self.agent_next = agent_next;
        self.next_actions = next_actions;
        self.new_actions = new_actions;
        losses
    }
}
