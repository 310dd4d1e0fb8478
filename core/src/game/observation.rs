//! The one observation builder, used by training and by the firmware.
//!
//! Pursuer `i` sees, in this order (lengths divided by the arena's half extent
//! on each axis, so its own position lies in `[-1, 1]` and relative vectors in
//! `[-2, 2]`):
//!
//! | offset | values | meaning |
//! |---|---|---|
//! | 0 | 2 | own position |
//! | 2 + 5j | 2 | evader `j` relative to the pursuer |
//! | 4 + 5j | 2 | evader `j`'s last displacement, divided by its max step (unit disk) |
//! | 6 + 5j | 1 | evader `j` captured (1) or free (0) |
//! | 2 + 5M + 2k | 2 | teammate `k` relative to the pursuer (teammates in index order, self skipped) |
//! | 2 + 5M + 2(N-1) + 2s | 2 | nearest surface point of the `s`-th closest obstacle, relative |
//!
//! The length is fixed for a scenario: `2 + 5M + 2(N-1) + 2S` with
//! `S = min(obstacles, 4)` slots.

use super::params::{MAX_EVADERS, MAX_OBSTACLE_SLOTS, MAX_PURSUERS};
use super::scenario::Scenario;
use super::state::State;
use crate::num::real::{Real, Vector};
use core::fmt;

/// The shape of an observation: what an actor file records so it is only run
/// where its inputs mean what they meant in training.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ObservationLayout {
    /// Pursuers in the team.
    pub pursuers: u8,
    /// Evaders in the game.
    pub evaders: u8,
    /// Obstacles observed.
    pub obstacle_slots: u8,
}

impl ObservationLayout {
    /// Version of the layout described in this module; stored in actor files.
    pub const VERSION: u8 = 1;

    /// The layout a scenario's observations have.
    #[must_use]
    pub fn for_scenario<S: Real, const N: usize>(scenario: &Scenario<S, N>) -> Self {
        Self {
            pursuers: scenario.pursuers() as u8,
            evaders: scenario.evaders() as u8,
            obstacle_slots: scenario.obstacle_slots() as u8,
        }
    }

    /// Whether the counts are within the core's limits.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        (1..=MAX_PURSUERS).contains(&usize::from(self.pursuers))
            && (1..=MAX_EVADERS).contains(&usize::from(self.evaders))
            && usize::from(self.obstacle_slots) <= MAX_OBSTACLE_SLOTS
    }

    /// Number of values in one observation.
    #[must_use]
    pub fn len(&self) -> usize {
        let (n, m, s) = (
            usize::from(self.pursuers),
            usize::from(self.evaders),
            usize::from(self.obstacle_slots),
        );
        2 + 5 * m + 2 * n.saturating_sub(1) + 2 * s
    }

    /// Whether an observation has no values (never, for a valid layout).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An observation that could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ObservationError {
    /// The pursuer index is out of range.
    NoSuchPursuer {
        /// The index asked for.
        pursuer: usize,
        /// Pursuers in the scenario.
        pursuers: usize,
    },
    /// The state was made for a scenario with other team sizes.
    StateMismatch,
    /// The output buffer is too short.
    BufferTooSmall {
        /// Values needed.
        needed: usize,
        /// Values available.
        got: usize,
    },
}

impl fmt::Display for ObservationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoSuchPursuer { pursuer, pursuers } => {
                write!(
                    f,
                    "pursuer {pursuer} does not exist (the scenario has {pursuers})"
                )
            }
            Self::StateMismatch => f.write_str("the state's team sizes differ from the scenario's"),
            Self::BufferTooSmall { needed, got } => {
                write!(
                    f,
                    "an observation needs {needed} values, the buffer holds {got}"
                )
            }
        }
    }
}

impl core::error::Error for ObservationError {}

/// Writes pursuer `i`'s observation into the start of `out` and returns its
/// length, in the game's number type.
pub fn observe<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    state: &State<S>,
    i: usize,
    out: &mut [S],
) -> Result<usize, ObservationError> {
    let n = scenario.pursuers();
    if i >= n {
        return Err(ObservationError::NoSuchPursuer {
            pursuer: i,
            pursuers: n,
        });
    }
    if !state.fits(scenario) {
        return Err(ObservationError::StateMismatch);
    }
    let len = ObservationLayout::for_scenario(scenario).len();
    if out.len() < len {
        return Err(ObservationError::BufferTooSmall {
            needed: len,
            got: out.len(),
        });
    }
    let inv_half = scenario.inv_half_extent();
    let inv_step = scenario.inv_evader_step();
    let me = state.pursuers().get(i).copied().unwrap_or(S::Vec::ZERO);
    let mut w = Writer { out, at: 0 };
    w.pair(me * inv_half);
    // The state fits the scenario: its slices hold exactly its agents.
    let evaders = state.evaders().iter().zip(state.prev_evaders());
    for ((e, prev), captured) in evaders.zip(state.captured()) {
        w.pair((*e - me) * inv_half);
        w.pair((*e - *prev) * inv_step);
        w.one(if *captured { S::ONE } else { S::ZERO });
    }
    for (k, mate) in state.pursuers().iter().enumerate() {
        if k != i {
            w.pair((*mate - me) * inv_half);
        }
    }
    // The nearest obstacles by distance to their surface (ties: lowest index),
    // kept sorted in a fixed array: at most 16 candidates for at most 4 slots.
    let slots = scenario.obstacle_slots();
    let mut nearest = [(S::INFINITY, S::Vec::ZERO); MAX_OBSTACLE_SLOTS];
    for o in scenario.obstacles() {
        let rel = o.closest_surface_point(me) - me;
        let d = rel.length_squared();
        if let Some(at) = nearest[..slots].iter().position(|(best, _)| d < *best) {
            nearest.copy_within(at..slots - 1, at + 1);
            nearest[at] = (d, rel);
        }
    }
    for (_, rel) in &nearest[..slots] {
        w.pair(*rel * inv_half);
    }
    debug_assert_eq!(w.at, len);
    Ok(len)
}

/// Appends values to an observation buffer already checked to be long enough.
struct Writer<'a, S> {
    out: &'a mut [S],
    at: usize,
}

impl<S: Real> Writer<'_, S> {
    fn pair(&mut self, v: S::Vec) {
        self.one(v.x());
        self.one(v.y());
    }

    /// Writes by `get_mut`: the length was checked, and the step path must
    /// not be able to panic.
    fn one(&mut self, v: S) {
        if let Some(o) = self.out.get_mut(self.at) {
            *o = v;
        }
        self.at += 1;
    }
}
