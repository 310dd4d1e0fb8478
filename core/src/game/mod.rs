//! The pursuit-evasion game, and [`Game`], which bundles a scenario, a state
//! and the evaders' strategy for callers that play one game (with
//! [`State::reset`], which starts an episode from a seed).
//!
//! The files depend on each other in one direction only, each importing from
//! the file that defines an item: `params` (plain values and limits), then
//! `geometry`, `roadmap`, `placement`, `scenario`, `presets`, `state`, then `evader`, `dynamics`,
//! `observation` and `pursuit`, and this file last.

pub(crate) mod dynamics;
pub(crate) mod evader;
pub(crate) mod geometry;
pub(crate) mod observation;
pub(crate) mod params;
pub(crate) mod placement;
pub(crate) mod presets;
pub(crate) mod pursuit;
pub(crate) mod roadmap;
pub(crate) mod scenario;
pub(crate) mod state;

use crate::num::real::Real;
use crate::num::rng::Rng;
use dynamics::{StepError, StepInfo, step};
use evader::{EvaderStrategy, Evaders};
use observation::{ObservationError, observe, observe_team};
use params::MAX_OBSTACLES;
use placement::{PlacementError, place_agents};
use scenario::Scenario;
use state::State;

impl<S: Real> State<S> {
    /// A fresh episode of `scenario` whose start positions and evader strategy
    /// state are fixed by `seed`.
    pub fn reset<E: EvaderStrategy<S, N> + ?Sized, const N: usize>(
        scenario: &Scenario<S, N>,
        evaders: &mut E,
        seed: u64,
    ) -> Result<Self, PlacementError> {
        let mut rng = Rng::new(seed);
        let start = place_agents(scenario.params(), scenario.obstacles(), &mut rng)?;
        let state = State::at_start(scenario, &start);
        evaders.reset(scenario, &state, &mut rng);
        Ok(state)
    }
}

/// One game: a scenario, its state and the evaders' strategy, played in
/// number type `S` in a scenario with room for `N` obstacles.
#[derive(Clone, Debug)]
pub struct Game<
    's,
    E: EvaderStrategy<S, N> = Evaders,
    S: Real = f32,
    const N: usize = MAX_OBSTACLES,
> {
    scenario: &'s Scenario<S, N>,
    state: State<S>,
    evaders: E,
}

impl<'s, S: Real, const N: usize> Game<'s, Evaders<S>, S, N> {
    /// A game with the scenario's own evader strategy, reset with `seed`.
    pub fn new(scenario: &'s Scenario<S, N>, seed: u64) -> Result<Self, PlacementError> {
        Self::with_strategy(scenario, Evaders::for_scenario(scenario), seed)
    }
}

impl<'s, S: Real, E: EvaderStrategy<S, N>, const N: usize> Game<'s, E, S, N> {
    /// A game whose evaders follow `evaders`, reset with `seed`.
    pub fn with_strategy(
        scenario: &'s Scenario<S, N>,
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

    /// Writes every pursuer's observation into `out`, one after another (see
    /// [`observe_team`]).
    pub fn observe_team(&self, out: &mut [S]) -> Result<usize, ObservationError> {
        observe_team(self.scenario, &self.state, out)
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> &State<S> {
        &self.state
    }

    /// The scenario being played.
    #[must_use]
    pub fn scenario(&self) -> &'s Scenario<S, N> {
        self.scenario
    }
}
