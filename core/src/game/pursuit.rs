//! Greedy pursuit (paper eq. 9): every pursuer runs at full speed straight at
//! its assigned evader. The paper's first baseline, and a policy a pursuer can
//! fly onboard without a network.

use super::observation::ObservationLayout;
use super::params::MAX_PURSUERS;
use super::scenario::Scenario;
use super::state::State;
use crate::num::real::{Real, Vec2, Vector, unit};
use core::fmt;

/// Which evader each pursuer chases.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum Assignment {
    /// The nearest evader not yet captured (ties: lowest index).
    #[default]
    Nearest,
    /// A fixed evader per pursuer; once it is captured, the nearest free one.
    Fixed([u8; MAX_PURSUERS]),
}

/// A pursuit policy call that could not be served.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PursuitError {
    /// The action buffer does not hold one entry per pursuer.
    ActionBuffer {
        /// Pursuers in the scenario.
        expected: usize,
        /// Entries in the buffer.
        got: usize,
    },
    /// The state was made for a scenario with other team sizes.
    StateMismatch,
    /// A fixed assignment names an evader the scenario does not have.
    NoSuchEvader {
        /// The pursuer whose assignment is wrong.
        pursuer: usize,
        /// The evader it names.
        evader: usize,
    },
}

impl fmt::Display for PursuitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ActionBuffer { expected, got } => {
                write!(
                    f,
                    "the action buffer needs {expected} entries, one per pursuer, got {got}"
                )
            }
            Self::StateMismatch => f.write_str("the state's team sizes differ from the scenario's"),
            Self::NoSuchEvader { pursuer, evader } => {
                write!(
                    f,
                    "pursuer {pursuer} is assigned evader {evader}, which does not exist"
                )
            }
        }
    }
}

impl core::error::Error for PursuitError {}

/// Eq. 9: `a_p = v_max * (p_e - p_p) / |p_e - p_p|`, as a unit-disk command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GreedyPursuit {
    /// Which evader each pursuer chases.
    pub assignment: Assignment,
}

impl GreedyPursuit {
    /// The evader pursuer `i` chases now, if `i` exists and an evader is free.
    pub fn target<S: Real, const N: usize>(
        &self,
        scenario: &Scenario<S, N>,
        state: &State<S>,
        i: usize,
    ) -> Option<usize> {
        if !state.fits(scenario) {
            return None;
        }
        let p = *state.pursuers().get(i)?;
        if let Assignment::Fixed(map) = self.assignment {
            let j = map.get(i).map_or(usize::MAX, |j| usize::from(*j));
            if j < scenario.evaders() && state.captured().get(j) == Some(&false) {
                return Some(j);
            }
        }
        let mut best = None;
        let mut best_d = S::INFINITY;
        for (j, (e, captured)) in state.evaders().iter().zip(state.captured()).enumerate() {
            let d = (*e - p).length_squared();
            if !captured && d < best_d {
                best_d = d;
                best = Some(j);
            }
        }
        best
    }

    /// Writes one command per pursuer into `actions`.
    pub fn act<S: Real, const N: usize>(
        &self,
        scenario: &Scenario<S, N>,
        state: &State<S>,
        actions: &mut [S::Vec],
    ) -> Result<(), PursuitError> {
        let n = scenario.pursuers();
        if !state.fits(scenario) {
            return Err(PursuitError::StateMismatch);
        }
        if actions.len() != n {
            return Err(PursuitError::ActionBuffer {
                expected: n,
                got: actions.len(),
            });
        }
        if let Assignment::Fixed(map) = self.assignment
            && let Some(i) = (0..n).find(|i| usize::from(map[*i]) >= scenario.evaders())
        {
            return Err(PursuitError::NoSuchEvader {
                pursuer: i,
                evader: usize::from(map[i]),
            });
        }
        for ((i, a), p) in actions.iter_mut().enumerate().zip(state.pursuers()) {
            let target = self
                .target(scenario, state, i)
                .and_then(|j| state.evaders().get(j));
            *a = target.map_or(S::Vec::ZERO, |e| unit(*e - *p).unwrap_or(S::Vec::ZERO));
        }
        Ok(())
    }
}

/// Eq. 9 from one pursuer's observation alone (see
/// [`crate::observe`]), so it runs wherever an actor does: the unit command
/// toward the nearest evader the observation marks free (ties: lowest
/// index), zero when every one is captured. Relative positions are scaled
/// back by the arena's `half_extent`, so "nearest" and the direction are the
/// arena's, as for [`GreedyPursuit`] with the nearest assignment. Evaders
/// past the end of a short `obs` count as absent.
#[must_use]
pub fn greedy_command(obs: &[f32], layout: &ObservationLayout, half_extent: Vec2) -> Vec2 {
    let evaders = obs.get(2..).unwrap_or_default().chunks_exact(5);
    let mut best = None;
    let mut best_d = f32::INFINITY;
    // Per evader: relative position, last displacement, captured flag.
    for e in evaders.take(usize::from(layout.evaders)) {
        let rel = Vec2::new(e[0] * half_extent.x, e[1] * half_extent.y);
        let d = rel.length_squared();
        if e[4] < 0.5 && d < best_d {
            best_d = d;
            best = Some(rel);
        }
    }
    best.and_then(unit).unwrap_or(Vec2::ZERO)
}

/// A target choice's command from one pursuer's observation (see
/// [`crate::observe`]) and a score per evader (an actor's outputs): the unit
/// heading toward the free evader scored highest (ties: lowest index), along
/// its route round the obstacles when the layout has routes, else straight
/// at it; zero when every evader is captured or no score is given. NaN
/// scores never win. Evaders past the end of a short `obs` or `scores`
/// count as absent.
#[must_use]
pub fn chosen_command(
    obs: &[f32],
    layout: &ObservationLayout,
    half_extent: Vec2,
    scores: &[f32],
) -> Vec2 {
    let m = usize::from(layout.evaders);
    // Whole arrays per evader, so the step path has no bounds check to fail.
    let evaders = obs
        .get(2..)
        .unwrap_or_default()
        .as_chunks::<5>()
        .0
        .iter()
        .take(m);
    // (evader, its score, its relative position)
    let mut best: Option<(usize, f32, Vec2)> = None;
    for (j, ([x, y, _, _, captured], score)) in evaders.zip(scores).enumerate() {
        let beats = best.is_none_or(|(_, s, _)| *score > s);
        if *captured < 0.5 && !score.is_nan() && beats {
            best = Some((j, *score, Vec2::new(*x, *y)));
        }
    }
    let Some((j, _, rel)) = best else {
        return Vec2::ZERO;
    };
    if layout.obstacle_slots == 0 {
        return unit(Vec2::new(rel.x * half_extent.x, rel.y * half_extent.y)).unwrap_or(Vec2::ZERO);
    }
    let (n, slots) = (
        usize::from(layout.pursuers),
        usize::from(layout.obstacle_slots),
    );
    let at = 2 + 5 * m + 2 * n.saturating_sub(1) + 2 * slots + 3 * j;
    match obs.get(at..at + 2) {
        Some([x, y]) => Vec2::new(*x, *y),
        _ => Vec2::ZERO,
    }
}
