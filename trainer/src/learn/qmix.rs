//! QMIX (Rashid et al. 2018), the learner of the "Apollonius partitions +
//! QMIX" baseline: one Q network shared by the pursuers (a one-hot agent id
//! in its input) over a discrete action set, a monotonic mixing network whose
//! weights come from hypernetworks on the global state, target networks with
//! hard copies, epsilon-greedy exploration and double-Q targets.
//!
//! Choices against the reference (pymarl/EPyMARL, see the defaults):
//! - The agent network is feedforward (2 x 64 ReLU) on the current
//!   observation, not a GRU: the observation already holds each evader's last
//!   displacement, so there is no hidden state to recover, and transitions
//!   rather than whole episodes can be replayed.
//! - The global state is every pursuer's observation concatenated in pursuer
//!   order: it holds all positions, the evaders' last moves and their
//!   captured flags, and needs nothing beyond what [`VecEnv`] gives.
//! - QMIX learns one team value, so the team reward of a step is the mean of
//!   the pursuers' rewards from the [`Reward`] (components summed per pursuer,
//!   as elsewhere).
//! - Actions: stop, or one of `headings` evenly spaced headings at full speed.
//!   Slower commands only help where braking matters; here capture time is
//!   the measure, and 16 headings cost at most cos(11.25 deg) = 2% of speed.

use crate::learn::check::{Check, first_failed, positive, unit};
use crate::learn::maddpg::Losses;
use crate::learn::replay::{Replay, Transitions, Widths};
use crate::learn::run::{Trainable, TrainingLog, checkpoint_trials, run, schedule_of};
use crate::nn::{Adam, Mlp, Tape};
use crate::reward::Reward;
use crate::sim::batch::StepBatch;
use crate::sim::rollout::{Pilot, Policy};
use anyhow::{Result, bail};
use corral_core::{Activation, ObservationLayout, Rng, Scenario, State, Vec2};
use serde::{Deserialize, Serialize};

/// QMIX's settings. Network sizes, learning rate, clip, epsilon schedule
/// and double Q follow pymarl's QMIX; the rest is scaled to this game's
/// 50-step episodes, with transitions in place of episodes (pymarl's batch
/// of 32 episodes and one update per episode is a replay ratio of about 32,
/// as is a batch of 256 every 8 transitions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QmixConfig {
    /// Seed of everything random: networks, exploration, sampling, episodes.
    pub seed: u64,
    /// Games stepped together.
    pub envs: usize,
    /// Transitions (summed over games) to train for.
    pub env_steps: u64,
    /// Transitions collected before the first update.
    pub warmup: usize,
    /// Transitions collected per update.
    pub update_every: usize,
    /// Headings at full speed in the action set; stop is one more action.
    pub headings: usize,
    /// Hidden width of the agent network (two hidden layers; pymarl 64).
    pub hidden: usize,
    /// Width of the mixing network's hidden layer (pymarl 32).
    pub embed: usize,
    /// Hidden width of the hypernetworks making the mixing weights (pymarl 64).
    pub hypernet: usize,
    /// Adam learning rate for every network (pymarl 5e-4).
    pub lr: f32,
    /// Discount factor (pymarl 0.99 for episodes of 100+ steps; a 20-step
    /// horizon suits captures in 15 to 25 steps).
    pub gamma: f32,
    /// Transitions per update.
    pub batch: usize,
    /// Replay capacity in transitions (pymarl 5000 episodes; 4000 full ones here).
    pub replay: usize,
    /// Updates between copies into the target networks (pymarl 200 episodes,
    /// one update each).
    pub target_update_every: usize,
    /// Exploration rate at the start.
    pub epsilon_start: f32,
    /// Exploration rate at the end of the schedule.
    pub epsilon_end: f32,
    /// Transitions over which epsilon falls linearly (pymarl 50k).
    pub epsilon_steps: u64,
    /// Global gradient-norm clip over all networks (pymarl 10).
    pub grad_clip: f32,
    /// Choose the next action with the online network, value it with the target.
    pub double_q: bool,
    /// Transitions between checkpoint trials; 0 (the default) keeps the
    /// last policy.
    pub checkpoint_every: u64,
    /// Trials per checkpoint, on the checkpoint seeds.
    pub checkpoint_trials: usize,
}

impl Default for QmixConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            envs: 16,
            env_steps: 300_000,
            warmup: 5_000,
            update_every: 8,
            headings: 16,
            hidden: 64,
            embed: 32,
            hypernet: 64,
            lr: 5e-4,
            gamma: 0.95,
            batch: 256,
            replay: 200_000,
            target_update_every: 200,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_steps: 50_000,
            grad_clip: 10.0,
            double_q: true,
            checkpoint_every: 0,
            checkpoint_trials: 200,
        }
    }
}

impl QmixConfig {
    /// Checks every setting, naming the first one that cannot work.
    pub fn validate(&self) -> Result<()> {
        let width = |w: usize| (1..=1024).contains(&w);
        let checks: [Check; 18] = [
            (self.envs >= 1, "envs", "must be at least 1"),
            (self.env_steps >= 1, "env_steps", "must be at least 1"),
            (self.update_every >= 1, "update_every", "must be at least 1"),
            (
                (1..=64).contains(&self.headings),
                "headings",
                "must be 1 to 64",
            ),
            (width(self.hidden), "hidden", "must be 1 to 1024"),
            (width(self.embed), "embed", "must be 1 to 1024"),
            (width(self.hypernet), "hypernet", "must be 1 to 1024"),
            positive(self.lr, "lr"),
            unit(self.gamma, "gamma"),
            (self.replay >= 1, "replay", "must be at least 1"),
            (
                self.batch >= 1 && self.batch <= self.replay,
                "batch",
                "must be at least 1 and at most replay",
            ),
            (
                self.target_update_every >= 1,
                "target_update_every",
                "must be at least 1",
            ),
            unit(self.epsilon_start, "epsilon_start"),
            unit(self.epsilon_end, "epsilon_end"),
            (
                self.epsilon_steps >= 1,
                "epsilon_steps",
                "must be at least 1",
            ),
            positive(self.grad_clip, "grad_clip"),
            (
                self.warmup <= self.replay,
                "warmup",
                "must be at most replay",
            ),
            (
                self.checkpoint_every == 0 || self.checkpoint_trials >= 1,
                "checkpoint_trials",
                "must be at least 1 while checkpoint_every is set",
            ),
        ];
        match first_failed(&checks) {
            Some((field, why)) => bail!("invalid QMIX setting `{field}`: {why}"),
            None => Ok(()),
        }
    }
}

/// The command of discrete action `a`: 0 stops, `1..=headings` fly at full
/// speed at angle `2 pi (a - 1) / headings`.
fn command(a: usize, headings: usize) -> Vec2 {
    if a == 0 {
        return Vec2::ZERO;
    }
    Vec2::from_angle(std::f32::consts::TAU * (a - 1) as f32 / headings as f32)
}

/// Index of the largest value (the first on ties).
fn argmax(q: &[f32]) -> usize {
    let mut best = 0;
    for (k, v) in q.iter().enumerate() {
        if *v > q[best] {
            best = k;
        }
    }
    best
}

/// Agent-network inputs for rows of pursuer-minor observations: each
/// observation followed by the pursuer's one-hot id.
fn agent_inputs(obs: &[f32], n: usize, d: usize, out: &mut Vec<f32>) {
    out.clear();
    for (r, o) in obs.chunks_exact(d).enumerate() {
        out.extend_from_slice(o);
        out.extend((0..n).map(|i| if i == r % n { 1.0 } else { 0.0 }));
    }
}

/// An MLP with PyTorch's default initialisation in every layer (pymarl's):
/// the mixing weights must not start near zero, or no gradient reaches the
/// agents.
fn torch_mlp(sizes: &[usize], acts: &[Activation], rng: &mut Rng) -> Mlp {
    let mut net = Mlp::new(sizes, acts, rng);
    let last = sizes.len() - 2;
    let (w, _) = net.layer_offsets(last);
    let bound = 1.0 / (sizes[last] as f32).sqrt();
    for p in &mut net.params[w..] {
        *p = rng.range(-bound, bound);
    }
    net
}

/// The agent network and the mixer's four hypernetworks (on the state):
/// first-layer weights (`n x embed`, through abs), first-layer bias,
/// final weights (`embed`, through abs) and the state value V(s).
#[derive(Clone, Debug, PartialEq)]
struct Nets {
    agent: Mlp,
    w1: Mlp,
    b1: Mlp,
    wf: Mlp,
    v: Mlp,
}

impl Nets {
    fn new(cfg: &QmixConfig, n: usize, d: usize, rng: &mut Rng) -> Self {
        use Activation::{Identity, Relu};
        let (h, e, hy, s) = (cfg.hidden, cfg.embed, cfg.hypernet, n * d);
        Self {
            agent: torch_mlp(
                &[d + n, h, h, cfg.headings + 1],
                &[Relu, Relu, Identity],
                rng,
            ),
            w1: torch_mlp(&[s, hy, n * e], &[Relu, Identity], rng),
            b1: torch_mlp(&[s, e], &[Identity], rng),
            wf: torch_mlp(&[s, hy, e], &[Relu, Identity], rng),
            v: torch_mlp(&[s, e, 1], &[Relu, Identity], rng),
        }
    }

    fn all(&self) -> [&Mlp; 5] {
        [&self.agent, &self.w1, &self.b1, &self.wf, &self.v]
    }

    fn all_mut(&mut self) -> [&mut Mlp; 5] {
        [
            &mut self.agent,
            &mut self.w1,
            &mut self.b1,
            &mut self.wf,
            &mut self.v,
        ]
    }
}

/// What a mixer forward pass keeps for its backward pass.
#[derive(Clone, Debug, Default)]
struct Mix {
    tapes: [Tape; 4],
    /// Raw hypernetwork outputs: `w1` (before abs), `b1`, `wf` (before abs), `v`.
    w1: Vec<f32>,
    b1: Vec<f32>,
    wf: Vec<f32>,
    v: Vec<f32>,
    /// ELU of the hidden layer.
    hidden: Vec<f32>,
    /// Q_tot per row.
    q_tot: Vec<f32>,
    /// The backward pass's gradients with respect to the raw `w1`, `b1`, `wf`.
    dw1: Vec<f32>,
    db1: Vec<f32>,
    dwf: Vec<f32>,
}

fn elu(z: f32) -> f32 {
    if z > 0.0 { z } else { z.exp_m1() }
}

/// `Q_tot = |W_f(s)| . elu(q |W_1(s)| + b_1(s)) + V(s)` for `batch` rows of
/// agent Qs `q` (`n` per row) and states `s`.
fn mix(nets: &Nets, q: &[f32], s: &[f32], batch: usize, n: usize, m: &mut Mix) {
    let e = nets.b1.outputs();
    let copy = |dst: &mut Vec<f32>, src: &[f32]| {
        dst.clear();
        dst.extend_from_slice(src);
    };
    copy(&mut m.w1, nets.w1.forward(s, batch, &mut m.tapes[0]));
    copy(&mut m.b1, nets.b1.forward(s, batch, &mut m.tapes[1]));
    copy(&mut m.wf, nets.wf.forward(s, batch, &mut m.tapes[2]));
    copy(&mut m.v, nets.v.forward(s, batch, &mut m.tapes[3]));
    m.hidden.resize(batch * e, 0.0);
    m.q_tot.resize(batch, 0.0);
    for b in 0..batch {
        let mut total = m.v[b];
        for k in 0..e {
            let mut z = m.b1[b * e + k];
            for i in 0..n {
                z += q[b * n + i] * m.w1[(b * n + i) * e + k].abs();
            }
            let h = elu(z);
            m.hidden[b * e + k] = h;
            total += h * m.wf[b * e + k].abs();
        }
        m.q_tot[b] = total;
    }
}

/// Backward pass of the last [`mix`] on the same inputs, given `g = dL/dQ_tot`
/// per row: writes the hypernetworks' parameter gradients to `grads[1..5]`
/// and `dL/dq` to `dq`. Every `dQ_tot/dq_i = sum_k |W_1|_ik elu'(z_k) |W_f|_k`
/// is a sum of non-negative terms: the monotonicity QMIX rests on.
#[allow(clippy::too_many_arguments)]
fn mix_backward(
    nets: &Nets,
    q: &[f32],
    s: &[f32],
    batch: usize,
    n: usize,
    m: &mut Mix,
    g: &[f32],
    grads: &mut [Vec<f32>; 5],
    dq: &mut Vec<f32>,
) {
    let e = nets.b1.outputs();
    let Mix {
        tapes,
        w1,
        wf,
        hidden,
        dw1,
        db1,
        dwf,
        ..
    } = m;
    dw1.resize(batch * n * e, 0.0);
    db1.resize(batch * e, 0.0);
    dwf.resize(batch * e, 0.0);
    dq.clear();
    dq.resize(batch * n, 0.0);
    for b in 0..batch {
        for k in 0..e {
            let (h, wf) = (hidden[b * e + k], wf[b * e + k]);
            dwf[b * e + k] = g[b] * h * wf.signum();
            // elu'(z) is 1 above zero and exp(z) = h + 1 below.
            let dz = g[b] * wf.abs() * if h > 0.0 { 1.0 } else { h + 1.0 };
            db1[b * e + k] = dz;
            for i in 0..n {
                let w = w1[(b * n + i) * e + k];
                dw1[(b * n + i) * e + k] = q[b * n + i] * dz * w.signum();
                dq[b * n + i] += w.abs() * dz;
            }
        }
    }
    let [_, g1, gb, gf, gv] = grads;
    let [t1, tb, tf, tv] = tapes;
    nets.w1.backward(s, batch, t1, dw1, Some(g1), None);
    nets.b1.backward(s, batch, tb, db1, Some(gb), None);
    nets.wf.backward(s, batch, tf, dwf, Some(gf), None);
    nets.v.backward(s, batch, tv, g, Some(gv), None);
}

/// Sampled transitions: `u8` action indices, one team reward per row; states
/// are the observation rows.
type Batch = Transitions<u8>;

/// Online and target networks with their optimisers and scratch space.
struct Qmix {
    cfg: QmixConfig,
    n: usize,
    d: usize,
    online: Nets,
    target: Nets,
    adam: [Adam; 5],
    grads: [Vec<f32>; 5],
    updates: u64,
    tape: Tape,
    mix: Mix,
    x: Vec<f32>,
    x_next: Vec<f32>,
    q: Vec<f32>,
    y: Vec<f32>,
    next_actions: Vec<usize>,
    dq_tot: Vec<f32>,
    dq: Vec<f32>,
    dout: Vec<f32>,
}

impl Qmix {
    fn new(cfg: &QmixConfig, n: usize, d: usize, rng: &mut Rng) -> Self {
        let online = Nets::new(cfg, n, d, rng);
        let sizes = online.all().map(|net| net.params.len());
        Self {
            cfg: cfg.clone(),
            n,
            d,
            target: online.clone(),
            online,
            adam: sizes.map(|len| Adam::new(len, cfg.lr)),
            grads: sizes.map(|len| vec![0.0; len]),
            updates: 0,
            tape: Tape::default(),
            mix: Mix::default(),
            x: Vec::new(),
            x_next: Vec::new(),
            q: Vec::new(),
            y: Vec::new(),
            next_actions: Vec::new(),
            dq_tot: Vec::new(),
            dq: Vec::new(),
            dout: Vec::new(),
        }
    }

    fn actions(&self) -> usize {
        self.cfg.headings + 1
    }

    /// TD targets `r + gamma (1 - terminal) Q_tot'(s', a')` into `self.y`,
    /// with `a'` the online network's greedy actions under double Q.
    fn targets(&mut self, batch: &Batch) {
        let (n, a, rows) = (self.n, self.actions(), batch.terminal.len());
        agent_inputs(&batch.next_obs, n, self.d, &mut self.x_next);
        // Double Q picks with the online network; plain Q picks with the target.
        let picker = if self.cfg.double_q {
            &self.online.agent
        } else {
            &self.target.agent
        };
        let q = picker.forward(&self.x_next, rows * n, &mut self.tape);
        self.next_actions.clear();
        self.next_actions.extend(q.chunks_exact(a).map(argmax));
        let q = self
            .target
            .agent
            .forward(&self.x_next, rows * n, &mut self.tape);
        self.q.clear();
        self.q.extend(
            q.chunks_exact(a)
                .zip(&self.next_actions)
                .map(|(row, k)| row[*k]),
        );
        mix(
            &self.target,
            &self.q,
            &batch.next_obs,
            rows,
            n,
            &mut self.mix,
        );
        self.y.clear();
        for b in 0..rows {
            let boot = self.cfg.gamma * (1.0 - batch.terminal[b]) * self.mix.q_tot[b];
            self.y.push(batch.rewards[b] + boot);
        }
    }

    /// Mean squared TD error against `self.y` of the online networks; with
    /// `backprop`, its gradient lands in `self.grads`.
    fn td_loss(&mut self, batch: &Batch, backprop: bool) -> f64 {
        let (n, a, rows) = (self.n, self.actions(), batch.terminal.len());
        agent_inputs(&batch.obs, n, self.d, &mut self.x);
        let q_all = self.online.agent.forward(&self.x, rows * n, &mut self.tape);
        self.q.clear();
        self.q.extend(
            q_all
                .chunks_exact(a)
                .zip(&batch.actions)
                .map(|(row, k)| row[usize::from(*k)]),
        );
        mix(&self.online, &self.q, &batch.obs, rows, n, &mut self.mix);
        let mut loss = 0.0f64;
        self.dq_tot.clear();
        for (qt, y) in self.mix.q_tot.iter().zip(&self.y) {
            let err = qt - y;
            loss += f64::from(err * err);
            self.dq_tot.push(2.0 * err / rows as f32);
        }
        if backprop {
            mix_backward(
                &self.online,
                &self.q,
                &batch.obs,
                rows,
                n,
                &mut self.mix,
                &self.dq_tot,
                &mut self.grads,
                &mut self.dq,
            );
            // Only the taken action's Q gets a gradient.
            self.dout.clear();
            self.dout.resize(rows * n * a, 0.0);
            for (r, k) in batch.actions.iter().enumerate() {
                self.dout[r * a + usize::from(*k)] = self.dq[r];
            }
            self.online.agent.backward(
                &self.x,
                rows * n,
                &mut self.tape,
                &self.dout,
                Some(&mut self.grads[0]),
                None,
            );
        }
        loss / rows as f64
    }

    /// One update on `batch`: TD loss, one clip over every network's
    /// gradient together (as pymarl clips its one parameter list), Adam, and
    /// a hard target copy when due. Returns the loss.
    fn update(&mut self, batch: &Batch) -> f32 {
        self.targets(batch);
        let loss = self.td_loss(batch, true);
        let norm = self
            .grads
            .iter()
            .flatten()
            .map(|g| g * g)
            .sum::<f32>()
            .sqrt();
        if norm > self.cfg.grad_clip {
            let s = self.cfg.grad_clip / norm;
            self.grads.iter_mut().flatten().for_each(|g| *g *= s);
        }
        for ((net, adam), g) in self
            .online
            .all_mut()
            .into_iter()
            .zip(&mut self.adam)
            .zip(&self.grads)
        {
            adam.step(&mut net.params, g);
        }
        self.updates += 1;
        if self
            .updates
            .is_multiple_of(self.cfg.target_update_every as u64)
        {
            self.target.clone_from(&self.online);
        }
        loss as f32
    }
}

/// A trained QMIX team: every pursuer takes the action of highest Q on its
/// own observation (no exploration). The mixer is only needed in training.
#[derive(Clone, Debug, PartialEq)]
pub struct QmixPolicy {
    agent: Mlp,
    layout: ObservationLayout,
    headings: usize,
}

impl QmixPolicy {
    /// The shared agent network: observation and one-hot pursuer id in, one
    /// Q per action out (action 0 stops, `k` flies at heading
    /// `2 pi (k - 1) / headings`).
    pub fn agent(&self) -> &Mlp {
        &self.agent
    }
}

impl Pilot for QmixPolicy {
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()> {
        let layout = ObservationLayout::for_scenario(scenario);
        if layout != self.layout {
            bail!(
                "the QMIX policy was trained for {}v{} with {} obstacle slots and cannot fly {}v{} with {}",
                self.layout.pursuers,
                self.layout.evaders,
                self.layout.obstacle_slots,
                layout.pursuers,
                layout.evaders,
                layout.obstacle_slots
            );
        }
        let (n, d) = (scenario.pursuers(), layout.len());
        if actions.len() != n {
            bail!(
                "{n} pursuers need {n} commands, the buffer holds {}",
                actions.len()
            );
        }
        let mut obs = vec![0.0; n * d];
        corral_core::observe_team(scenario, state, &mut obs)?;
        let mut x = Vec::new();
        agent_inputs(&obs, n, d, &mut x);
        let mut tape = Tape::default();
        let q = self.agent.forward(&x, n, &mut tape);
        for (a, row) in actions.iter_mut().zip(q.chunks_exact(self.headings + 1)) {
            *a = command(argmax(row), self.headings);
        }
        Ok(())
    }
}

/// QMIX in the shared loop: epsilon-greedy over the agent network's Q
/// values on a linear schedule, the team reward stored per transition.
struct QmixLearner<'a> {
    cfg: &'a QmixConfig,
    qmix: Qmix,
    replay: Replay<u8>,
    batch: Batch,
    chosen: Vec<u8>,
    x: Vec<f32>,
    tape: Tape,
    layout: ObservationLayout,
}

impl QmixLearner<'_> {
    fn policy(&self) -> QmixPolicy {
        QmixPolicy {
            agent: self.qmix.online.agent.clone(),
            layout: self.layout,
            headings: self.cfg.headings,
        }
    }
}

impl Trainable for QmixLearner<'_> {
    type Snapshot = Mlp;

    fn explore(&mut self, obs: &[f32], steps: u64, rng: &mut Rng, commands: &mut [Vec2]) -> f32 {
        let cfg = self.cfg;
        let frac = (steps as f32 / cfg.epsilon_steps as f32).min(1.0);
        let epsilon = cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * frac;
        let (n, d, a) = (self.qmix.n, self.qmix.d, self.qmix.actions());
        agent_inputs(obs, n, d, &mut self.x);
        let q = self
            .qmix
            .online
            .agent
            .forward(&self.x, commands.len(), &mut self.tape);
        self.chosen.resize(commands.len(), 0);
        for (k, row) in q.chunks_exact(a).enumerate() {
            let pick = if rng.unit_f32() < epsilon {
                (rng.next_u64() % a as u64) as usize
            } else {
                argmax(row)
            };
            // At most 65 actions (validated), so the index fits a byte.
            self.chosen[k] = pick as u8;
            commands[k] = command(pick, cfg.headings);
        }
        epsilon
    }

    fn remember(&mut self, obs: &[f32], step: &StepBatch) {
        let (n, row) = (self.qmix.n, self.qmix.n * self.qmix.d);
        for k in 0..self.cfg.envs {
            let team = step.rewards[k * n..(k + 1) * n].iter().sum::<f32>() / n as f32;
            self.replay.push(
                &obs[k * row..(k + 1) * row],
                &self.chosen[k * n..(k + 1) * n],
                &[team],
                &step.next_obs[k * row..(k + 1) * row],
                step.terminal[k],
            );
        }
    }

    fn ready(&self) -> bool {
        self.replay.len() >= self.cfg.warmup.max(self.cfg.batch)
    }

    fn update(&mut self, rng: &mut Rng) -> Losses {
        self.replay.sample(self.cfg.batch, rng, &mut self.batch);
        Losses {
            critic: self.qmix.update(&self.batch),
            actor: 0.0,
        }
    }

    fn trials(&self, scenario: &Scenario, trials: usize) -> Result<(f64, f64)> {
        checkpoint_trials(scenario, Policy::Pilot(&self.policy()), trials)
    }

    fn snapshot(&self) -> Mlp {
        self.qmix.online.agent.clone()
    }

    fn restore(&mut self, agent: Mlp) {
        self.qmix.online.agent = agent;
    }
}

/// Trains a QMIX team on `scenario` with `reward` (team reward: the mean of
/// the pursuers' rewards). The log gets every finished episode and a
/// progress report every 50,000 transitions and at the end, with the TD loss
/// as `losses.critic` (`losses.actor` stays 0) and epsilon as `noise`; with
/// checkpoints on, the policy is the best checkpoint's.
pub fn train_qmix(
    scenario: &Scenario,
    reward: &mut dyn Reward,
    cfg: &QmixConfig,
    log: &mut dyn TrainingLog,
) -> Result<QmixPolicy> {
    cfg.validate()?;
    let n = scenario.pursuers();
    let schedule = schedule_of!(cfg);
    let learner = run(scenario, reward, &schedule, log, |d, rng| QmixLearner {
        cfg,
        qmix: Qmix::new(cfg, n, d, rng),
        replay: Replay::with_widths(
            cfg.replay,
            Widths {
                obs: n * d,
                actions: n,
                rewards: 1,
            },
        ),
        batch: Batch::default(),
        chosen: Vec::new(),
        x: Vec::new(),
        tape: Tape::default(),
        layout: ObservationLayout::for_scenario(scenario),
    })?;
    Ok(learner.policy())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_batch(rows: usize, n: usize, d: usize, actions: usize, rng: &mut Rng) -> Batch {
        let mut v = |len: usize, r: f32| (0..len).map(|_| rng.range(-r, r)).collect::<Vec<_>>();
        let obs = v(rows * n * d, 2.0);
        let next_obs = v(rows * n * d, 2.0);
        let rewards = v(rows, 3.0);
        let terminal = v(rows, 1.0)
            .into_iter()
            .map(|t| f32::from(u8::from(t > 0.5)))
            .collect();
        let actions = (0..rows * n)
            .map(|_| (rng.next_u64() % actions as u64) as u8)
            .collect();
        Batch {
            obs,
            actions,
            rewards,
            next_obs,
            terminal,
        }
    }

    /// dQ_tot/dq_i >= 0 analytically (the backward pass) and numerically
    /// (raising one agent's Q never lowers Q_tot) on random states and Qs.
    fn assert_monotonic(nets: &Nets, n: usize, d: usize, rng: &mut Rng) {
        let rows = 64;
        let s: Vec<f32> = (0..rows * n * d).map(|_| rng.range(-2.0, 2.0)).collect();
        let q: Vec<f32> = (0..rows * n).map(|_| rng.range(-10.0, 10.0)).collect();
        let mut m = Mix::default();
        mix(nets, &q, &s, rows, n, &mut m);
        let base = m.q_tot.clone();
        let mut grads = nets.all().map(|net| vec![0.0; net.params.len()]);
        let mut dq = Vec::new();
        mix_backward(
            nets,
            &q,
            &s,
            rows,
            n,
            &mut m,
            &vec![1.0; rows],
            &mut grads,
            &mut dq,
        );
        assert!(dq.iter().all(|g| *g >= 0.0), "a negative dQ_tot/dq: {dq:?}");
        assert!(dq.iter().any(|g| *g > 0.0), "the mixer ignores the agents");
        for i in 0..n {
            for step in [1e-3f32, 0.5, 5.0] {
                let mut up = q.clone();
                for b in 0..rows {
                    up[b * n + i] += step;
                }
                mix(nets, &up, &s, rows, n, &mut m);
                for (b, (before, after)) in base.iter().zip(&m.q_tot).enumerate() {
                    assert!(
                        after >= before,
                        "raising q_{i} by {step} lowered Q_tot in row {b}: {before} -> {after}"
                    );
                }
            }
        }
    }

    #[test]
    fn mixing_is_monotonic_in_every_agent_q() {
        let (n, d) = (3, 6);
        let mut rng = Rng::new(11);
        let cfg = QmixConfig {
            headings: 8,
            target_update_every: 10,
            lr: 1e-2,
            ..QmixConfig::default()
        };
        let mut learner = Qmix::new(&cfg, n, d, &mut rng);
        assert_monotonic(&learner.online, n, d, &mut rng);
        // Training moves the hypernetworks anywhere; abs keeps the sign.
        for _ in 0..50 {
            let batch = random_batch(32, n, d, cfg.headings + 1, &mut rng);
            assert!(learner.update(&batch).is_finite());
        }
        assert_ne!(learner.online, Nets::new(&cfg, n, d, &mut Rng::new(11)));
        assert_monotonic(&learner.online, n, d, &mut rng);
        assert_monotonic(&learner.target, n, d, &mut rng);
    }

    #[test]
    fn loss_gradient_matches_finite_differences() {
        let (n, d) = (2, 4);
        let cfg = QmixConfig {
            headings: 3,
            hidden: 6,
            embed: 3,
            hypernet: 5,
            ..QmixConfig::default()
        };
        let mut rng = Rng::new(5);
        let mut learner = Qmix::new(&cfg, n, d, &mut rng);
        // Targets from other weights than the online ones, as after training.
        for net in learner.target.all_mut() {
            net.params.iter_mut().for_each(|p| *p *= 0.5);
        }
        let batch = random_batch(6, n, d, cfg.headings + 1, &mut rng);
        learner.targets(&batch);
        learner.td_loss(&batch, true);
        let grads = learner.grads.clone();
        let h = 1e-3f32;
        for (k, g) in grads.iter().enumerate() {
            let mut checked = 0;
            for (p, g) in g.iter().enumerate() {
                let mut at = |delta: f32| {
                    let keep = learner.online.all()[k].params[p];
                    learner.online.all_mut()[k].params[p] = keep + delta;
                    let l = learner.td_loss(&batch, false);
                    learner.online.all_mut()[k].params[p] = keep;
                    l
                };
                let fd = (at(h) - at(-h)) / (2.0 * f64::from(h));
                let g = f64::from(*g);
                assert!(
                    (fd - g).abs() <= 1e-3 + 2e-2 * g.abs(),
                    "network {k} parameter {p}: backprop {g}, finite difference {fd}"
                );
                checked += usize::from(g != 0.0);
            }
            assert!(checked > 0, "network {k} got no gradient");
        }
    }

    #[test]
    fn targets_bootstrap_unfinished_episodes_only() {
        let (n, d) = (2, 4);
        let cfg = QmixConfig {
            headings: 4,
            gamma: 0.9,
            ..QmixConfig::default()
        };
        let mut rng = Rng::new(8);
        let mut learner = Qmix::new(&cfg, n, d, &mut rng);
        let batch = random_batch(16, n, d, cfg.headings + 1, &mut rng);
        assert!(batch.terminal.contains(&1.0) && batch.terminal.contains(&0.0));
        // With the target equal to the online network, double Q picks the same actions.
        learner.targets(&batch);
        let double = learner.y.clone();
        learner.cfg.double_q = false;
        learner.targets(&batch);
        assert_eq!(learner.y, double);
        // Both differ once the online network moves away from the target.
        learner
            .online
            .agent
            .params
            .iter_mut()
            .for_each(|p| *p = -*p);
        learner.cfg.double_q = true;
        learner.targets(&batch);
        assert_ne!(learner.y, double);
        for (b, y) in learner.y.iter().enumerate() {
            if batch.terminal[b] == 1.0 {
                assert_eq!(*y, batch.rewards[b], "row {b} ended in capture");
            } else {
                assert_ne!(*y, batch.rewards[b], "row {b} bootstraps");
            }
        }
    }

    #[test]
    fn actions_are_stop_or_full_speed_headings() {
        assert_eq!(command(0, 16), Vec2::ZERO);
        assert!((command(1, 16) - Vec2::X).length() < 1e-6);
        assert!((command(5, 16) - Vec2::Y).length() < 1e-6);
        for a in 1..=16 {
            assert!((command(a, 16).length() - 1.0).abs() < 1e-6);
        }
        assert_eq!(argmax(&[1.0, 3.0, 3.0, -1.0]), 1);
    }
}
