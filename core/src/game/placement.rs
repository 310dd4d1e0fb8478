//! Where agents start an episode: seeded draws over the arena, kept only in
//! each agent's region (see [`Placement`]) and apart from obstacles and from
//! each other, and the [`PlacementError`] of an agent with no free spot.
//! Reads only the scenario's values and obstacles, so [`crate::Scenario::new`]
//! can try it before the scenario exists.

use super::geometry::Obstacle;
use super::params::{MAX_EVADERS, MAX_PURSUERS, Placement, ScenarioParams};
use crate::num::real::{Real, Vec2, Vector};
use crate::num::rng::Rng;
use core::fmt;

/// An agent that could not be placed, or was given an invalid position.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PlacementError {
    /// `"pursuer"` or `"evader"`.
    pub team: &'static str,
    /// Index of the agent within its team.
    pub index: usize,
    /// What went wrong.
    pub reason: &'static str,
}

impl fmt::Display for PlacementError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}: {}", self.team, self.index, self.reason)
    }
}

const NO_FREE_SPOT: &str = "no free spot apart from the others and out of obstacles";

impl core::error::Error for PlacementError {}

/// Attempts per agent before placement gives up.
const PLACEMENT_ATTEMPTS: usize = 4096;

/// Where each agent starts (zero past the team sizes), as drawn by
/// [`place_agents`]; `State` takes them as its positions at step 0.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StartPositions<V> {
    pub(crate) pursuers: [V; MAX_PURSUERS],
    pub(crate) evaders: [V; MAX_EVADERS],
}

/// Draws start positions uniformly over the arena, rejecting spots inside or
/// near obstacles, near another agent, or (for evaders) near a pursuer. The
/// draws are f32 in every number type, so all games start alike.
pub(crate) fn place_agents<S: Real>(
    p: &ScenarioParams,
    obstacles: &[Obstacle<S>],
    rng: &mut Rng,
) -> Result<StartPositions<S::Vec>, PlacementError> {
    let half = Vec2::new(p.arena_width, p.arena_height) / 2.0;
    let mut positions = StartPositions {
        pursuers: [S::Vec::ZERO; MAX_PURSUERS],
        evaders: [S::Vec::ZERO; MAX_EVADERS],
    };
    let clearance = S::from_f32(p.agent_radius.max(1e-3));
    let sep_sq = S::from_f32(p.min_separation * p.min_separation);
    let start_sq = S::from_f32(p.min_start_distance * p.min_start_distance);
    for agent in 0..p.pursuers + p.evaders {
        let is_evader = agent >= p.pursuers;
        let mut found = None;
        for _ in 0..PLACEMENT_ATTEMPTS {
            let drawn = Vec2::new(rng.range(-half.x, half.x), rng.range(-half.y, half.y));
            let in_region = match p.placement {
                Placement::Uniform => true,
                Placement::Ring {
                    evader_half_width,
                    pursuer_band,
                } => {
                    if is_evader {
                        drawn.abs().max_element() <= evader_half_width
                    } else {
                        (half - drawn.abs()).min_element() <= pursuer_band
                    }
                }
            };
            if !in_region {
                continue;
            }
            let c = S::Vec::from_vec2(drawn);
            let free = obstacles.iter().all(|o| o.distance(c) >= clearance);
            let placed_p = &positions.pursuers[..agent.min(p.pursuers)];
            let placed_e = &positions.evaders[..agent.saturating_sub(p.pursuers)];
            let near_p = placed_p.iter().any(|q| {
                let d = (*q - c).length_squared();
                d < sep_sq || (is_evader && d < start_sq)
            });
            let near_e = placed_e.iter().any(|q| (*q - c).length_squared() < sep_sq);
            if free && !near_p && !near_e {
                found = Some(c);
                break;
            }
        }
        let Some(c) = found else {
            return Err(if is_evader {
                PlacementError {
                    team: "evader",
                    index: agent - p.pursuers,
                    reason: NO_FREE_SPOT,
                }
            } else {
                PlacementError {
                    team: "pursuer",
                    index: agent,
                    reason: NO_FREE_SPOT,
                }
            });
        };
        if is_evader {
            positions.evaders[agent - p.pursuers] = c;
        } else {
            positions.pursuers[agent] = c;
        }
    }
    Ok(positions)
}
