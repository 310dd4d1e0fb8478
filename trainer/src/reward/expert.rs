//! The hand-written "expert" reward, the default when no program is given.

use super::{Reward, RewardError, RewardInput};
use corral_core::StepInfo;

/// The hand-written "expert" reward: each pursuer is paid for closing on the
/// evader that was nearest to it (potential-based distance shaping, scaled
/// so full speed straight at a static evader earns 1 per step), the team
/// shares a bonus per capture, and every step costs a little.
#[derive(Clone, Debug)]
pub struct ExpertReward {
    names: Vec<String>,
    /// Weight of the distance-closing component.
    pub distance_weight: f32,
    /// Bonus shared by the team per evader captured.
    pub capture_bonus: f32,
    /// Cost per step while evaders are free.
    pub step_cost: f32,
}

impl Default for ExpertReward {
    fn default() -> Self {
        Self {
            names: ["distance", "capture", "time"].map(String::from).to_vec(),
            distance_weight: 1.0,
            capture_bonus: 2.0,
            step_cost: 0.1,
        }
    }
}

impl Reward for ExpertReward {
    fn components(&self) -> &[String] {
        &self.names
    }

    fn evaluate(&mut self, input: &RewardInput<'_>, values: &mut [f32]) -> Result<(), RewardError> {
        let s = input.state;
        let n = s.pursuers().len();
        let scale = self.distance_weight / input.scenario.pursuer_step();
        let captures = input.info.captured_now.count_ones() as f32;
        for i in 0..n {
            let (before, now) = (s.prev_pursuers()[i], s.pursuers()[i]);
            // The evader nearest before the step, among those free before it.
            let target = (0..s.evaders().len())
                .filter(|j| !s.captured()[*j] || StepInfo::has(input.info.captured_now, *j))
                .min_by(|a, b| {
                    let da = (s.prev_evaders()[*a] - before).length_squared();
                    let db = (s.prev_evaders()[*b] - before).length_squared();
                    da.total_cmp(&db)
                });
            values[i] = target.map_or(0.0, |j| {
                let d_before = (s.prev_evaders()[j] - before).length();
                let d_now = (s.evaders()[j] - now).length();
                scale * (d_before - d_now)
            });
            values[n + i] = self.capture_bonus * captures;
            values[2 * n + i] = -self.step_cost;
        }
        Ok(())
    }
}
