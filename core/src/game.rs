//! The state of one game, its seeded placement, and [`Game`], which bundles a
//! scenario, a state and the evaders' strategy for callers that play one game.

use crate::dynamics::{StepError, StepInfo, step};
use crate::evader::{EvaderStrategy, Evaders};
use crate::math::{Real, Vec2, Vector};
use crate::observation::{ObservationError, observe};
use crate::rng::Rng;
use crate::scenario::{MAX_EVADERS, MAX_PURSUERS, Placement, Scenario};
use core::fmt;

/// Everything that changes during an episode, in the game's number type.
#[derive(Clone, Debug, PartialEq)]
pub struct State<S: Real = f32> {
    pub(crate) pursuers: [S::Vec; MAX_PURSUERS],
    pub(crate) evaders: [S::Vec; MAX_EVADERS],
    pub(crate) prev_pursuers: [S::Vec; MAX_PURSUERS],
    pub(crate) prev_evaders: [S::Vec; MAX_EVADERS],
    pub(crate) captured: [bool; MAX_EVADERS],
    /// Step at which each evader was captured (1-based), 0 while free.
    pub(crate) capture_step: [u16; MAX_EVADERS],
    pub(crate) n_pursuers: u8,
    pub(crate) n_evaders: u8,
    pub(crate) step: u16,
    pub(crate) done: bool,
}

impl<S: Real> State<S> {
    /// Pursuer positions.
    #[must_use]
    pub fn pursuers(&self) -> &[S::Vec] {
        &self.pursuers[..usize::from(self.n_pursuers)]
    }

    /// Evader positions.
    #[must_use]
    pub fn evaders(&self) -> &[S::Vec] {
        &self.evaders[..usize::from(self.n_evaders)]
    }

    /// Pursuer positions one step before (the start positions at step 0).
    #[must_use]
    pub fn prev_pursuers(&self) -> &[S::Vec] {
        &self.prev_pursuers[..usize::from(self.n_pursuers)]
    }

    /// Evader positions one step before (the start positions at step 0).
    #[must_use]
    pub fn prev_evaders(&self) -> &[S::Vec] {
        &self.prev_evaders[..usize::from(self.n_evaders)]
    }

    /// Whether each evader has been captured.
    #[must_use]
    pub fn captured(&self) -> &[bool] {
        &self.captured[..usize::from(self.n_evaders)]
    }

    /// Step (1-based) at which evader `j` was captured, if it was.
    #[must_use]
    pub fn capture_step(&self, j: usize) -> Option<usize> {
        self.capture_step
            .get(j)
            .filter(|s| **s > 0)
            .map(|s| usize::from(*s))
    }

    /// Steps played so far.
    #[must_use]
    pub fn step(&self) -> usize {
        usize::from(self.step)
    }

    /// Whether the episode has ended (all evaders captured or the step limit hit).
    #[must_use]
    pub fn done(&self) -> bool {
        self.done
    }

    /// Whether the state has the scenario's team sizes.
    #[must_use]
    pub fn fits(&self, scenario: &Scenario<S>) -> bool {
        self.pursuers().len() == scenario.pursuers() && self.evaders().len() == scenario.evaders()
    }

    /// Whether every evader has been captured.
    #[must_use]
    pub fn success(&self) -> bool {
        self.captured().iter().all(|c| *c)
    }
}

/// An agent that could not be placed, or was given an invalid position.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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

fn empty_state<S: Real>(scenario: &Scenario<S>) -> State<S> {
    State {
        pursuers: [S::Vec::ZERO; MAX_PURSUERS],
        evaders: [S::Vec::ZERO; MAX_EVADERS],
        prev_pursuers: [S::Vec::ZERO; MAX_PURSUERS],
        prev_evaders: [S::Vec::ZERO; MAX_EVADERS],
        captured: [false; MAX_EVADERS],
        capture_step: [0; MAX_EVADERS],
        n_pursuers: scenario.pursuers() as u8,
        n_evaders: scenario.evaders() as u8,
        step: 0,
        done: false,
    }
}

/// Attempts per agent before placement gives up.
const PLACEMENT_ATTEMPTS: usize = 4096;

/// Draws start positions uniformly over the arena, rejecting spots inside or
/// near obstacles, near another agent, or (for evaders) near a pursuer. The
/// draws are f32 in every number type, so all games start alike.
pub(crate) fn place_agents<S: Real>(
    scenario: &Scenario<S>,
    rng: &mut Rng,
) -> Result<State<S>, PlacementError> {
    let p = scenario.params();
    let half = Vec2::new(p.arena_width, p.arena_height) / 2.0;
    let mut state = empty_state(scenario);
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
            let free = scenario
                .obstacles()
                .iter()
                .all(|o| o.distance(c) >= clearance);
            let placed_p = &state.pursuers[..agent.min(p.pursuers)];
            let placed_e = &state.evaders[..agent.saturating_sub(p.pursuers)];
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
            state.evaders[agent - p.pursuers] = c;
        } else {
            state.pursuers[agent] = c;
        }
    }
    state.prev_pursuers = state.pursuers;
    state.prev_evaders = state.evaders;
    Ok(state)
}

impl<S: Real> State<S> {
    /// A state at step 0 with the given positions, for tests, benchmark states
    /// and hand-made situations. Positions must lie in the arena and outside
    /// obstacles; evaders already within the capture radius are not captured
    /// until a step is played.
    pub fn from_positions(
        scenario: &Scenario<S>,
        pursuers: &[S::Vec],
        evaders: &[S::Vec],
    ) -> Result<Self, PlacementError> {
        let half = scenario.half_extent();
        for (team, given, want) in [
            ("pursuer", pursuers, scenario.pursuers()),
            ("evader", evaders, scenario.evaders()),
        ] {
            if given.len() != want {
                return Err(PlacementError {
                    team,
                    index: given.len(),
                    reason: "the number of positions differs from the scenario's team size",
                });
            }
            for (index, p) in given.iter().enumerate() {
                let inside = p.is_finite() && p.within(half);
                if !inside || scenario.obstacles().iter().any(|o| o.contains(*p)) {
                    let reason = "position is not finite, outside the arena or inside an obstacle";
                    return Err(PlacementError {
                        team,
                        index,
                        reason,
                    });
                }
            }
        }
        let mut state = empty_state(scenario);
        state.pursuers[..pursuers.len()].copy_from_slice(pursuers);
        state.evaders[..evaders.len()].copy_from_slice(evaders);
        state.prev_pursuers = state.pursuers;
        state.prev_evaders = state.evaders;
        Ok(state)
    }

    /// A fresh episode of `scenario` whose start positions and evader strategy
    /// state are fixed by `seed`.
    pub fn reset<E: EvaderStrategy<S> + ?Sized>(
        scenario: &Scenario<S>,
        evaders: &mut E,
        seed: u64,
    ) -> Result<Self, PlacementError> {
        let mut rng = Rng::new(seed);
        let state = place_agents(scenario, &mut rng)?;
        evaders.reset(scenario, &state, &mut rng);
        Ok(state)
    }
}

/// One game: a scenario, its state and the evaders' strategy, played in
/// number type `S`.
#[derive(Clone, Debug)]
pub struct Game<'s, E: EvaderStrategy<S> = Evaders, S: Real = f32> {
    scenario: &'s Scenario<S>,
    state: State<S>,
    evaders: E,
}

impl<'s, S: Real> Game<'s, Evaders<S>, S> {
    /// A game with the scenario's own evader strategy, reset with `seed`.
    pub fn new(scenario: &'s Scenario<S>, seed: u64) -> Result<Self, PlacementError> {
        Self::with_strategy(scenario, Evaders::for_scenario(scenario), seed)
    }
}

impl<'s, S: Real, E: EvaderStrategy<S>> Game<'s, E, S> {
    /// A game whose evaders follow `evaders`, reset with `seed`.
    pub fn with_strategy(
        scenario: &'s Scenario<S>,
        mut evaders: E,
        seed: u64,
    ) -> Result<Self, PlacementError> {
        let state = State::reset(scenario, &mut evaders, seed)?;
        Ok(Self {
            scenario,
            state,
            evaders,
        })
    }

    /// Starts a new episode from `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<(), PlacementError> {
        self.state = State::reset(self.scenario, &mut self.evaders, seed)?;
        Ok(())
    }

    /// Plays one step with one velocity command per pursuer (see [`step`]).
    pub fn step(&mut self, actions: &[S::Vec]) -> Result<StepInfo, StepError> {
        step(self.scenario, &mut self.state, &mut self.evaders, actions)
    }

    /// Writes pursuer `i`'s observation into `out` (see [`observe`]).
    pub fn observe(&self, i: usize, out: &mut [S]) -> Result<usize, ObservationError> {
        observe(self.scenario, &self.state, i, out)
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> &State<S> {
        &self.state
    }

    /// The scenario being played.
    #[must_use]
    pub fn scenario(&self) -> &'s Scenario<S> {
        self.scenario
    }
}
