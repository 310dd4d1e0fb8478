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
//! | 2 + 5M + 2(N-1) + 2S + 3j | 3 | with obstacles: the shortest route to evader `j` round them, its first heading (a unit vector) and its length over the arena's half width (at most 8) |
//!
//! The length is fixed for a scenario: `2 + 5M + 2(N-1) + 2S`, plus `3M`
//! among obstacles, with `S = min(obstacles, 4)` slots. The routes (layout
//! version 2) tell an evader behind a wall from one in the open, which the
//! straight-line vectors cannot; an open arena's layout is version 1's.

use super::params::{MAX_EVADERS, MAX_OBSTACLE_SLOTS, MAX_PURSUERS};
use super::roadmap::{CornerSet, Paths};
use super::scenario::Scenario;
use super::state::State;
use crate::num::real::{Real, Vector, unit};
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
    /// Version of the layout described in this module, stored in actor
    /// files: 2 added the routes among obstacles.
    pub const VERSION: u8 = 2;

    /// The oldest version whose observations are these: 1 in an open arena
    /// (so its actor files stay readable by earlier builds), else 2.
    #[must_use]
    pub fn version(&self) -> u8 {
        if self.obstacle_slots == 0 {
            1
        } else {
            Self::VERSION
        }
    }

    /// Whether observations of this layout built by version `version` are
    /// the ones built now: version 1 had no routes, so only its open-arena
    /// layouts still hold.
    #[must_use]
    pub fn reads_as(&self, version: u8) -> bool {
        version == Self::VERSION || (version == 1 && self.obstacle_slots == 0)
    }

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
        let routes = if s > 0 { 3 * m } else { 0 };
        2 + 5 * m + 2 * n.saturating_sub(1) + 2 * s + routes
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
    let len = checked_len(scenario, state, 1, out.len())?;
    let sight = Sight::of(scenario, state);
    write_row(
        scenario,
        state,
        &Common::of(scenario, state),
        sight.as_ref(),
        i,
        out,
    );
    Ok(len)
}

/// Writes every pursuer's observation, pursuer 0's first, one after another
/// into the start of `out`, and returns the length of one. The same values as
/// [`observe`] for each pursuer, with what all of them share computed once.
pub fn observe_team<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    state: &State<S>,
    out: &mut [S],
) -> Result<usize, ObservationError> {
    let n = scenario.pursuers();
    let len = checked_len(scenario, state, n, out.len())?;
    let (common, sight) = (Common::of(scenario, state), Sight::of(scenario, state));
    for (i, row) in out.chunks_exact_mut(len).take(n).enumerate() {
        write_row(scenario, state, &common, sight.as_ref(), i, row);
    }
    Ok(len)
}

/// The length of one observation, once the state is known to fit the
/// scenario and a buffer of `have` values to hold `rows` of them.
fn checked_len<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    state: &State<S>,
    rows: usize,
    have: usize,
) -> Result<usize, ObservationError> {
    if !state.fits(scenario) {
        return Err(ObservationError::StateMismatch);
    }
    let len = ObservationLayout::for_scenario(scenario).len();
    if have < len * rows {
        return Err(ObservationError::BufferTooSmall {
            needed: len * rows,
            got: have,
        });
    }
    Ok(len)
}

/// What every pursuer sees alike of each evader: its last displacement over
/// its max step, and whether it is captured.
struct Common<S: Real> {
    moved: [S::Vec; MAX_EVADERS],
    captured: [S; MAX_EVADERS],
}

impl<S: Real> Common<S> {
    fn of<const N: usize>(scenario: &Scenario<S, N>, state: &State<S>) -> Self {
        let inv_step = scenario.inv_evader_step();
        let mut shared = Self {
            moved: [S::Vec::ZERO; MAX_EVADERS],
            captured: [S::ZERO; MAX_EVADERS],
        };
        // The state fits the scenario: its slices hold exactly its agents.
        let now = state.evaders().iter().zip(state.prev_evaders());
        let to = shared.moved.iter_mut().zip(&mut shared.captured);
        for (((e, prev), captured), (moved, seen)) in now.zip(state.captured()).zip(to) {
            *moved = (*e - *prev) * inv_step;
            *seen = if *captured { S::ONE } else { S::ZERO };
        }
        shared
    }
}

/// Among obstacles, what the routes need of each evader: which pursuers an
/// obstacle hides it from and, only when it is hidden from one, which
/// corners it sees. Apart from [`Common`], so an open arena builds none.
struct Sight<const N: usize> {
    /// Bit `i`: the straight line from pursuer `i` meets an obstacle.
    hidden: [u8; MAX_EVADERS],
    corners: [CornerSet<N>; MAX_EVADERS],
}

impl<const N: usize> Sight<N> {
    fn of<S: Real>(scenario: &Scenario<S, N>, state: &State<S>) -> Option<Self> {
        let corners = scenario.corner_set();
        if corners.is_empty() {
            return None;
        }
        let mut sight = Self {
            hidden: [0; MAX_EVADERS],
            corners: [[0; N]; MAX_EVADERS],
        };
        // Most pairs see each other, so the corners are looked at only for
        // an evader some pursuer cannot see.
        let blocked = |p, m| scenario.blocked(p, m);
        let each = state.evaders().iter().zip(&mut sight.hidden);
        for ((e, hidden), seen) in each.zip(&mut sight.corners) {
            for (i, p) in state.pursuers().iter().enumerate() {
                *hidden |= u8::from(blocked(*p, *e - *p)) << i;
            }
            if *hidden != 0 {
                *seen = corners.seen_from(*e, blocked);
            }
        }
        Some(sight)
    }
}

/// Writes pursuer `i`'s observation into the start of `out`, which holds at
/// least one (see [`checked_len`]). Each part of the layout is written
/// through a split-off slice in fixed-size chunks, so nothing can panic and
/// no value needs its own bounds check.
fn write_row<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    state: &State<S>,
    common: &Common<S>,
    sight: Option<&Sight<N>>,
    i: usize,
    out: &mut [S],
) {
    let inv_half = scenario.inv_half_extent();
    let (pursuers, evaders) = (state.pursuers(), state.evaders());
    let me = pursuers.get(i).copied().unwrap_or(S::Vec::ZERO);
    let Some((own, rest)) = out.split_at_mut_checked(2) else {
        return;
    };
    put_pair(own, me * inv_half);
    let Some((seen, rest)) = rest.split_at_mut_checked(5 * evaders.len()) else {
        return;
    };
    let shared = common.moved.iter().zip(&common.captured);
    for ((block, e), (moved, captured)) in seen.chunks_exact_mut(5).zip(evaders).zip(shared) {
        if let [x, y, dx, dy, flag] = block {
            let rel = (*e - me) * inv_half;
            (*x, *y, *dx, *dy, *flag) = (rel.x(), rel.y(), moved.x(), moved.y(), *captured);
        }
    }
    // Teammates in index order, self skipped.
    let Some((team, rest)) = rest.split_at_mut_checked(2 * pursuers.len().saturating_sub(1)) else {
        return;
    };
    let mates = pursuers.iter().enumerate().filter(|(k, _)| *k != i);
    for (pair, (_, mate)) in team.chunks_exact_mut(2).zip(mates) {
        put_pair(pair, (*mate - me) * inv_half);
    }
    let slots = scenario.obstacle_slots();
    if slots > 0 {
        // The nearest obstacles by distance to their surface (ties: lowest
        // index), kept sorted in a fixed array: at most 16 candidates for at
        // most 4 slots.
        let mut nearest = [(S::INFINITY, S::Vec::ZERO); MAX_OBSTACLE_SLOTS];
        let nearest = nearest.get_mut(..slots).unwrap_or(&mut []);
        for o in scenario.obstacles() {
            let rel = o.closest_surface_point(me) - me;
            let d = rel.length_squared();
            if let Some(at) = nearest.iter().position(|(best, _)| d < *best) {
                // Shift the farther ones down by hand: `copy_within` calls
                // `memmove` for these few bytes.
                let mut moving = (d, rel);
                for slot in nearest.iter_mut().skip(at) {
                    moving = core::mem::replace(slot, moving);
                }
            }
        }
        let Some((near, routes)) = rest.split_at_mut_checked(2 * slots) else {
            return;
        };
        for (pair, (_, rel)) in near.chunks_exact_mut(2).zip(nearest.iter()) {
            put_pair(pair, *rel * inv_half);
        }
        if let Some(sight) = sight {
            write_routes(scenario, sight, i, me, evaders, routes);
        }
    }
}

/// The route entries: from `me` to each evader, round the obstacles, with
/// the paths to every corner found once.
fn write_routes<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    sight: &Sight<N>,
    i: usize,
    me: S::Vec,
    evaders: &[S::Vec],
    out: &mut [S],
) {
    let corners = scenario.corner_set();
    let blocked = |p, m| scenario.blocked(p, m);
    // Found when the first evader hides behind an obstacle (the same
    // semantics as `Scenario::route`, with the paths shared by the evaders).
    let mut paths: Option<Paths<S, N>> = None;
    let (scale, cap) = (scenario.inv_half_extent().x(), S::from_f32(8.0));
    let each = sight.hidden.iter().zip(&sight.corners);
    for ((block, e), (hidden, its_corners)) in out.chunks_exact_mut(3).zip(evaders).zip(each) {
        let route = if hidden & (1 << i) != 0 {
            paths
                .get_or_insert_with(|| Paths::new(corners, me, &corners.seen_from(me, blocked)))
                .to(corners, *e, its_corners)
        } else {
            None
        };
        let (length, toward) = route.map_or(((*e - me).length(), *e), |r| (r.length, r.toward));
        let heading = unit(toward - me).unwrap_or(S::Vec::ZERO);
        if let [x, y, l] = block {
            (*x, *y, *l) = (heading.x(), heading.y(), (length * scale).min(cap));
        }
    }
}

/// Writes `v` into a two-value chunk.
fn put_pair<S: Real>(pair: &mut [S], v: S::Vec) {
    if let [x, y] = pair {
        (*x, *y) = (v.x(), v.y());
    }
}
