//! The state of one game: everything that changes during an episode, and
//! states made from start positions, drawn or given by hand.

use super::params::{MAX_EVADERS, MAX_PURSUERS};
use super::placement::{PlacementError, StartPositions};
use super::scenario::Scenario;
use crate::num::real::{Real, Vector};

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
        // `get`: the counts never exceed the arrays (see `fits`), and no
        // panic may be reachable from the step path.
        self.pursuers
            .get(..usize::from(self.n_pursuers))
            .unwrap_or(&[])
    }

    /// Evader positions.
    #[must_use]
    pub fn evaders(&self) -> &[S::Vec] {
        self.evaders
            .get(..usize::from(self.n_evaders))
            .unwrap_or(&[])
    }

    /// Pursuer positions one step before (the start positions at step 0).
    #[must_use]
    pub fn prev_pursuers(&self) -> &[S::Vec] {
        self.prev_pursuers
            .get(..usize::from(self.n_pursuers))
            .unwrap_or(&[])
    }

    /// Evader positions one step before (the start positions at step 0).
    #[must_use]
    pub fn prev_evaders(&self) -> &[S::Vec] {
        self.prev_evaders
            .get(..usize::from(self.n_evaders))
            .unwrap_or(&[])
    }

    /// Whether each evader has been captured.
    #[must_use]
    pub fn captured(&self) -> &[bool] {
        self.captured
            .get(..usize::from(self.n_evaders))
            .unwrap_or(&[])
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
    pub fn fits<const N: usize>(&self, scenario: &Scenario<S, N>) -> bool {
        self.pursuers().len() == scenario.pursuers() && self.evaders().len() == scenario.evaders()
    }

    /// Whether every evader has been captured.
    #[must_use]
    pub fn success(&self) -> bool {
        self.captured().iter().all(|c| *c)
    }
}

fn empty_state<S: Real, const N: usize>(scenario: &Scenario<S, N>) -> State<S> {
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

impl<S: Real> State<S> {
    /// A state at step 0 with the given positions, for tests, benchmark states
    /// and hand-made situations. Positions must lie in the arena and outside
    /// obstacles; evaders already within the capture radius are not captured
    /// until a step is played.
    pub fn from_positions<const N: usize>(
        scenario: &Scenario<S, N>,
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

    /// The state at step 0 with the drawn start positions.
    pub(crate) fn at_start<const N: usize>(
        scenario: &Scenario<S, N>,
        start: &StartPositions<S::Vec>,
    ) -> Self {
        let mut state = empty_state(scenario);
        state.pursuers = start.pursuers;
        state.evaders = start.evaders;
        state.prev_pursuers = state.pursuers;
        state.prev_evaders = state.evaders;
        state
    }

    // `State::reset`, which starts an episode, is in `game/mod.rs` beside
    // `Game`: it runs the evaders' strategy, and the strategies read `State`.
}
