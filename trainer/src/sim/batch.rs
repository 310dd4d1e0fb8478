//! Many games stepped together on the core's rules: observations for every
//! pursuer in one buffer, rewards from a [`Reward`], and automatic resets.

use crate::reward::{Reward, RewardError, RewardInput};
use corral_core::{Evaders, MAX_PURSUERS, ObservationLayout, Scenario, State, StepInfo, Vec2};

/// One game slot.
#[derive(Clone, Debug)]
struct Slot {
    state: State,
    evaders: Evaders,
    episode_return: Vec<f32>,
    component_sums: Vec<f32>,
    stats: Signal,
}

/// Running statistics of an episode's reward signal, for the analyzer.
#[derive(Clone, Debug, Default)]
struct Signal {
    nonzero: Vec<u32>,
    total_nonzero: u32,
    sum: f64,
    sum_sq: f64,
    last: Option<f32>,
    max_jump: f32,
}

impl Signal {
    fn new(components: usize) -> Self {
        Self {
            nonzero: vec![0; components],
            ..Self::default()
        }
    }
}

/// How a finished episode went.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// Seed it was reset with.
    pub seed: u64,
    /// Steps played.
    pub steps: usize,
    /// Evaders captured.
    pub captures: usize,
    /// Every evader captured.
    pub success: bool,
    /// Each pursuer's undiscounted return.
    pub returns: Vec<f32>,
    /// Each reward component summed over steps and pursuers.
    pub components: Vec<f32>,
    /// Per component, the pursuer-steps at which it was non-zero (the
    /// numerator of the paper's sparsity F(r), eq. 5).
    pub nonzero: Vec<u32>,
    /// Pursuer-steps at which the total reward was non-zero.
    pub total_nonzero: u32,
    /// Variance over the episode's steps of the team's mean step reward (eq. 6).
    pub reward_variance: f32,
    /// Largest change of the team's mean step reward from one step to the next.
    pub max_jump: f32,
}

/// A batch of games.
pub struct VecEnv {
    scenario: Scenario,
    slots: Vec<Slot>,
    layout: ObservationLayout,
    seeds: std::ops::RangeFrom<u64>,
    episode_seeds: Vec<u64>,
    /// Current observations: env-major, then pursuer, then value.
    pub obs: Vec<f32>,
    values: Vec<f32>,
    /// Seconds spent inside the reward so far.
    pub reward_seconds: f64,
}

/// What one batched step produced, env-major.
#[derive(Clone, Debug, Default)]
pub struct StepBatch {
    /// Observations after the step, before any reset (for the replay buffer).
    pub next_obs: Vec<f32>,
    /// Total reward per env and pursuer.
    pub rewards: Vec<f32>,
    /// Component values per env, component and pursuer.
    pub components: Vec<f32>,
    /// The episode ended with this step (capture or step limit).
    pub done: Vec<bool>,
    /// The episode ended because every evader was captured (no bootstrap).
    pub terminal: Vec<bool>,
    /// Episodes finished during the step.
    pub finished: Vec<Episode>,
}

impl VecEnv {
    /// The games a learner trains on: `envs` of them, their episode seeds
    /// derived from the run's `seed` (apart from the learner's own stream),
    /// with room for `reward`'s components.
    pub fn for_training(
        scenario: &Scenario,
        envs: usize,
        seed: u64,
        reward: &dyn Reward,
    ) -> anyhow::Result<Self> {
        Self::new(
            scenario.clone(),
            envs,
            seed.wrapping_mul(1_000_003),
            reward.components().len(),
        )
    }

    /// `envs` games of `scenario`, reset with seeds `seed, seed + 1, ...`.
    pub fn new(
        scenario: Scenario,
        envs: usize,
        seed: u64,
        components: usize,
    ) -> anyhow::Result<Self> {
        let layout = ObservationLayout::for_scenario(&scenario);
        let n = scenario.pursuers();
        let mut env = Self {
            slots: Vec::with_capacity(envs),
            layout,
            seeds: seed..,
            episode_seeds: vec![0; envs],
            obs: vec![0.0; envs * n * layout.len()],
            values: vec![0.0; components * n],
            reward_seconds: 0.0,
            scenario,
        };
        for k in 0..envs {
            let mut evaders = Evaders::for_scenario(&env.scenario);
            let s = env.seeds.next().unwrap_or(0);
            env.episode_seeds[k] = s;
            let state = State::reset(&env.scenario, &mut evaders, s)?;
            env.slots.push(Slot {
                state,
                evaders,
                episode_return: vec![0.0; n],
                component_sums: vec![0.0; components],
                stats: Signal::new(components),
            });
            env.write_obs(k);
        }
        Ok(env)
    }

    /// The scenario played.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Games in the batch.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the batch has no games.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Values in one pursuer's observation.
    pub fn obs_dim(&self) -> usize {
        self.layout.len()
    }

    fn write_obs(&mut self, k: usize) {
        let (n, d) = (self.scenario.pursuers(), self.layout.len());
        let out = &mut self.obs[k * n * d..(k + 1) * n * d];
        // The buffer is sized from the layout, so observing cannot fail.
        let _ = corral_core::observe_team(&self.scenario, &self.slots[k].state, out);
    }

    /// Steps every game with `actions` (env-major, one per pursuer), scores it
    /// with `reward`, and resets finished games.
    pub fn step(
        &mut self,
        actions: &[Vec2],
        reward: &mut dyn Reward,
        out: &mut StepBatch,
    ) -> anyhow::Result<()> {
        let (n, d, envs) = (
            self.scenario.pursuers(),
            self.layout.len(),
            self.slots.len(),
        );
        let c = reward.components().len();
        out.next_obs.resize(self.obs.len(), 0.0);
        out.rewards.resize(envs * n, 0.0);
        out.components.resize(envs * c * n, 0.0);
        out.done.resize(envs, false);
        out.terminal.resize(envs, false);
        out.finished.clear();
        for k in 0..envs {
            let a = &actions[k * n..(k + 1) * n];
            let slot = &mut self.slots[k];
            let info: StepInfo =
                corral_core::step(&self.scenario, &mut slot.state, &mut slot.evaders, a)?;
            let input = RewardInput {
                scenario: &self.scenario,
                state: &slot.state,
                info: &info,
                actions: a,
            };
            self.values.fill(0.0);
            let t = std::time::Instant::now();
            let scored = reward.evaluate(&input, &mut self.values);
            self.reward_seconds += t.elapsed().as_secs_f64();
            scored.map_err(|e: RewardError| anyhow::anyhow!(e))?;
            let mut totals = [0.0f32; MAX_PURSUERS];
            for ci in 0..c {
                let row = &self.values[ci * n..(ci + 1) * n];
                for (t, v) in totals.iter_mut().zip(row) {
                    *t += v;
                }
                slot.component_sums[ci] += row.iter().sum::<f32>();
                slot.stats.nonzero[ci] += row.iter().filter(|v| **v != 0.0).count() as u32;
            }
            let st = &mut slot.stats;
            st.total_nonzero += totals[..n].iter().filter(|v| **v != 0.0).count() as u32;
            let team = totals[..n].iter().sum::<f32>() / n as f32;
            st.sum += f64::from(team);
            st.sum_sq += f64::from(team) * f64::from(team);
            if let Some(last) = st.last {
                st.max_jump = st.max_jump.max((team - last).abs());
            }
            st.last = Some(team);
            out.components[k * c * n..(k + 1) * c * n].copy_from_slice(&self.values);
            out.rewards[k * n..(k + 1) * n].copy_from_slice(&totals[..n]);
            for (r, t) in slot.episode_return.iter_mut().zip(&totals) {
                *r += t;
            }
            out.done[k] = info.done;
            out.terminal[k] = info.success;
            let o = &mut out.next_obs[k * n * d..(k + 1) * n * d];
            let _ = corral_core::observe_team(&self.scenario, &slot.state, o);
            if info.done {
                let captures = slot.state.captured().iter().filter(|c| **c).count();
                let st = std::mem::replace(&mut slot.stats, Signal::new(c));
                let steps = slot.state.step().max(1) as f64;
                let mean = st.sum / steps;
                out.finished.push(Episode {
                    seed: self.episode_seeds[k],
                    steps: slot.state.step(),
                    captures,
                    success: slot.state.success(),
                    returns: std::mem::replace(&mut slot.episode_return, vec![0.0; n]),
                    components: std::mem::replace(&mut slot.component_sums, vec![0.0; c]),
                    nonzero: st.nonzero,
                    total_nonzero: st.total_nonzero,
                    reward_variance: (st.sum_sq / steps - mean * mean).max(0.0) as f32,
                    max_jump: st.max_jump,
                });
                let s = self.seeds.next().unwrap_or(0);
                self.episode_seeds[k] = s;
                slot.state = State::reset(&self.scenario, &mut slot.evaders, s)?;
            }
            self.obs[k * n * d..(k + 1) * n * d]
                .copy_from_slice(&out.next_obs[k * n * d..(k + 1) * n * d]);
            if info.done {
                self.write_obs(k);
            }
        }
        Ok(())
    }
}
