//! The replay buffer of both learners: a ring of joint transitions, sampled
//! uniformly. MADDPG stores continuous actions and one reward per pursuer
//! ([`Replay::new`]); QMIX stores one action index per pursuer and the team's
//! reward ([`Replay::with_widths`] over `u8` actions).

use corral_core::Rng;

/// Joint transitions of the whole team, row-major per field.
#[derive(Clone, Debug, Default)]
pub struct Transitions<A = f32> {
    /// Every pursuer's observation, agent-major within a row.
    pub obs: Vec<f32>,
    /// Every pursuer's action.
    pub actions: Vec<A>,
    /// The rewards of the row: one per pursuer, or the team's.
    pub rewards: Vec<f32>,
    /// Every pursuer's next observation.
    pub next_obs: Vec<f32>,
    /// 1 when the episode ended in capture (no bootstrapping), else 0.
    pub terminal: Vec<f32>,
}

/// Values per transition in each field of [`Transitions`] (one terminal flag).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Widths {
    /// Observation values (and as many next-observation values).
    pub obs: usize,
    /// Action values.
    pub actions: usize,
    /// Rewards.
    pub rewards: usize,
}

/// A fixed-capacity ring of transitions.
#[derive(Clone, Debug)]
pub struct Replay<A = f32> {
    capacity: usize,
    len: usize,
    next: usize,
    widths: Widths,
    data: Transitions<A>,
}

impl Replay {
    /// MADDPG's ring: room for `capacity` transitions of `agents` pursuers
    /// with `obs_dim` values each, a 2-D action and a reward per pursuer.
    pub fn new(capacity: usize, agents: usize, obs_dim: usize) -> Self {
        Self::with_widths(
            capacity,
            Widths {
                obs: agents * obs_dim,
                actions: agents * 2,
                rewards: agents,
            },
        )
    }
}

impl<A: Copy + Default> Replay<A> {
    /// Room for `capacity` transitions of the given widths.
    pub fn with_widths(capacity: usize, widths: Widths) -> Self {
        Self {
            capacity,
            len: 0,
            next: 0,
            widths,
            data: Transitions {
                obs: vec![0.0; capacity * widths.obs],
                actions: vec![A::default(); capacity * widths.actions],
                rewards: vec![0.0; capacity * widths.rewards],
                next_obs: vec![0.0; capacity * widths.obs],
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
        actions: &[A],
        rewards: &[f32],
        next_obs: &[f32],
        terminal: bool,
    ) {
        let (
            Widths {
                obs: w,
                actions: a,
                rewards: r,
            },
            k,
        ) = (self.widths, self.next);
        self.data.obs[k * w..(k + 1) * w].copy_from_slice(obs);
        self.data.actions[k * a..(k + 1) * a].copy_from_slice(actions);
        self.data.rewards[k * r..(k + 1) * r].copy_from_slice(rewards);
        self.data.next_obs[k * w..(k + 1) * w].copy_from_slice(next_obs);
        self.data.terminal[k] = if terminal { 1.0 } else { 0.0 };
        self.next = (k + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Fills `out` with `batch` transitions drawn uniformly with replacement,
    /// one `rng.next_u64()` per row.
    pub fn sample(&self, batch: usize, rng: &mut Rng, out: &mut Transitions<A>) {
        let Widths {
            obs: w,
            actions: a,
            rewards: r,
        } = self.widths;
        out.obs.resize(batch * w, 0.0);
        out.actions.resize(batch * a, A::default());
        out.rewards.resize(batch * r, 0.0);
        out.next_obs.resize(batch * w, 0.0);
        out.terminal.resize(batch, 0.0);
        for b in 0..batch {
            let k = (rng.next_u64() % self.len as u64) as usize;
            out.obs[b * w..(b + 1) * w].copy_from_slice(&self.data.obs[k * w..(k + 1) * w]);
            out.actions[b * a..(b + 1) * a].copy_from_slice(&self.data.actions[k * a..(k + 1) * a]);
            out.rewards[b * r..(b + 1) * r].copy_from_slice(&self.data.rewards[k * r..(k + 1) * r]);
            out.next_obs[b * w..(b + 1) * w]
                .copy_from_slice(&self.data.next_obs[k * w..(k + 1) * w]);
            out.terminal[b] = self.data.terminal[k];
        }
    }
}
