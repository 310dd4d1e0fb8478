//! The replay buffer: a ring of joint transitions, sampled uniformly.

use corral_core::Rng;

/// Joint transitions of the whole team, row-major per field.
#[derive(Clone, Debug, Default)]
pub struct Transitions {
    /// Every pursuer's observation, agent-major within a row.
    pub obs: Vec<f32>,
    /// Every pursuer's action (2 values each).
    pub actions: Vec<f32>,
    /// Every pursuer's reward.
    pub rewards: Vec<f32>,
    /// Every pursuer's next observation.
    pub next_obs: Vec<f32>,
    /// 1 when the episode ended in capture (no bootstrapping), else 0.
    pub terminal: Vec<f32>,
}

/// A fixed-capacity ring of transitions.
#[derive(Clone, Debug)]
pub struct Replay {
    capacity: usize,
    len: usize,
    next: usize,
    obs_width: usize,
    agents: usize,
    data: Transitions,
}

impl Replay {
    /// Room for `capacity` transitions of `agents` pursuers with `obs_dim` values each.
    pub fn new(capacity: usize, agents: usize, obs_dim: usize) -> Self {
        let w = agents * obs_dim;
        Self {
            capacity,
            len: 0,
            next: 0,
            obs_width: w,
            agents,
            data: Transitions {
                obs: vec![0.0; capacity * w],
                actions: vec![0.0; capacity * agents * 2],
                rewards: vec![0.0; capacity * agents],
                next_obs: vec![0.0; capacity * w],
                terminal: vec![0.0; capacity],
            },
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores one transition, overwriting the oldest when full.
    pub fn push(
        &mut self,
        obs: &[f32],
        actions: &[f32],
        rewards: &[f32],
        next_obs: &[f32],
        terminal: bool,
    ) {
        let (w, n, k) = (self.obs_width, self.agents, self.next);
        self.data.obs[k * w..(k + 1) * w].copy_from_slice(obs);
        self.data.actions[k * n * 2..(k + 1) * n * 2].copy_from_slice(actions);
        self.data.rewards[k * n..(k + 1) * n].copy_from_slice(rewards);
        self.data.next_obs[k * w..(k + 1) * w].copy_from_slice(next_obs);
        self.data.terminal[k] = if terminal { 1.0 } else { 0.0 };
        self.next = (k + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Fills `out` with `batch` transitions drawn uniformly with replacement.
    pub fn sample(&self, batch: usize, rng: &mut Rng, out: &mut Transitions) {
        let (w, n) = (self.obs_width, self.agents);
        out.obs.resize(batch * w, 0.0);
        out.actions.resize(batch * n * 2, 0.0);
        out.rewards.resize(batch * n, 0.0);
        out.next_obs.resize(batch * w, 0.0);
        out.terminal.resize(batch, 0.0);
        for b in 0..batch {
            let k = (rng.next_u64() % self.len as u64) as usize;
            out.obs[b * w..(b + 1) * w].copy_from_slice(&self.data.obs[k * w..(k + 1) * w]);
            out.actions[b * n * 2..(b + 1) * n * 2]
                .copy_from_slice(&self.data.actions[k * n * 2..(k + 1) * n * 2]);
            out.rewards[b * n..(b + 1) * n].copy_from_slice(&self.data.rewards[k * n..(k + 1) * n]);
            out.next_obs[b * w..(b + 1) * w]
                .copy_from_slice(&self.data.next_obs[k * w..(k + 1) * w]);
            out.terminal[b] = self.data.terminal[k];
        }
    }
}
