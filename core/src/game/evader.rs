//! Evader strategies: the paper's nonlinear path (eq. 8) and greedy escape,
//! behind a trait so users can add their own.
//!
//! Both are wall- and obstacle-aware, so neither pins itself in a corner:
//! - the nonlinear evader reflects its heading off any wall or obstacle it is
//!   about to hit, like a billiard ball, and keeps following eq. 8 from the
//!   reflected base direction;
//! - the greedy evader slides along a wall or obstacle at full speed, keeping
//!   the part of its escape direction that is not blocked; when the escape is
//!   blocked head-on or in a corner, it leaves along the surface in the
//!   direction that keeps it farther from the nearest pursuer.

use super::params::{EvaderKind, MAX_EVADERS, MAX_OBSTACLES};
use super::scenario::Scenario;
use super::state::State;
use crate::num::real::{Real, Vector, rotate, rotate_back, unit};
use crate::num::rng::Rng;

/// How evaders choose their velocity commands, in the game's number type `S`.
pub trait EvaderStrategy<S: Real = f32, const N: usize = MAX_OBSTACLES> {
    /// Prepares a new episode; `rng` continues the episode's seeded stream.
    fn reset(&mut self, scenario: &Scenario<S, N>, state: &State<S>, rng: &mut Rng);

    /// The velocity command (in the unit disk) of free evader `evader` for
    /// the coming step, seen from the state before anyone moves.
    fn command(&mut self, scenario: &Scenario<S, N>, state: &State<S>, evader: usize) -> S::Vec;
}

/// Eq. 8: `theta(t) = theta_base + pi/4 * delta(t) + Phi(t)` at full speed,
/// with `t = step * dt` and `theta_base` drawn per evader at reset.
#[derive(Clone, Debug)]
pub struct NonlinearPath<S: Real = f32> {
    /// Unit vector of each evader's `theta_base`.
    base: [S::Vec; MAX_EVADERS],
}

impl<S: Real> Default for NonlinearPath<S> {
    /// Every base direction along +x until [`EvaderStrategy::reset`] draws them.
    fn default() -> Self {
        Self {
            base: [S::Vec::X; MAX_EVADERS],
        }
    }
}

impl<S: Real> NonlinearPath<S> {
    /// Each evader's current base direction (`theta_base` as a unit vector).
    #[must_use]
    pub fn base_directions(&self) -> &[S::Vec; MAX_EVADERS] {
        &self.base
    }

    /// The path that explains each evader's last move in `state`, so that
    /// it plays on as the evaders will: its base direction is the heading
    /// of that move turned back by eq. 8's offset at the step it was made
    /// (a reflection is in the heading, as it is in the real path). An
    /// evader that did not move (at step 0, or captured) keeps +x.
    #[must_use]
    pub fn from_last_move<const N: usize>(scenario: &Scenario<S, N>, state: &State<S>) -> Self {
        let mut path = Self::default();
        let Some(made_at) = state.step().checked_sub(1) else {
            return path;
        };
        let rot = scenario.path_rotation(made_at);
        for ((base, now), before) in path
            .base
            .iter_mut()
            .zip(state.evaders())
            .zip(state.prev_evaders())
        {
            if let Some(heading) = unit(*now - *before) {
                *base = rotate_back(heading, rot);
            }
        }
        path
    }
}

/// The first obstacle `motion` from `pos` runs into, as its surface normal.
fn obstacle_normal<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    pos: S::Vec,
    motion: S::Vec,
) -> Option<S::Vec> {
    scenario.first_hit(pos, motion).map(|h| h.normal)
}

/// Whether moving by `motion` would leave the arena on the x and y axes.
fn leaves_arena<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    pos: S::Vec,
    motion: S::Vec,
) -> (bool, bool) {
    let half = scenario.half_extent();
    let next = pos + motion;
    let zero = S::ZERO;
    // `&` and `|`, not `&&` and `||`: plain comparisons, combined without
    // branches that would depend on where each evader happens to be.
    (
        ((next.x() > half.x()) & (motion.x() > zero))
            | ((next.x() < -half.x()) & (motion.x() < zero)),
        ((next.y() > half.y()) & (motion.y() > zero))
            | ((next.y() < -half.y()) & (motion.y() < zero)),
    )
}

impl<S: Real, const N: usize> EvaderStrategy<S, N> for NonlinearPath<S> {
    fn reset(&mut self, scenario: &Scenario<S, N>, _state: &State<S>, rng: &mut Rng) {
        for b in &mut self.base[..scenario.evaders()] {
            *b = S::Vec::from_vec2(rng.unit_vector());
        }
    }

    fn command(&mut self, scenario: &Scenario<S, N>, state: &State<S>, evader: usize) -> S::Vec {
        let rot = scenario.path_rotation(state.step());
        // `get`: no panic on the step path; the game asks only for its evaders.
        let (Some(pos), Some(base)) = (state.evaders().get(evader), self.base.get_mut(evader))
        else {
            return S::Vec::ZERO;
        };
        let (pos, reach) = (*pos, scenario.evader_step());
        let mut heading = rotate(*base, rot);
        if let Some(n) = obstacle_normal(scenario, pos, heading * reach) {
            let d = heading.dot(n);
            heading -= n * (d + d);
        }
        let (x, y) = leaves_arena(scenario, pos, heading * reach);
        if x {
            heading = S::Vec::new(-heading.x(), heading.y());
        }
        if y {
            heading = S::Vec::new(heading.x(), -heading.y());
        }
        // Remember the reflection in the base direction, so the path goes on
        // from the new heading instead of turning back into the surface.
        *base = rotate_back(heading, rot);
        heading
    }
}

/// Full speed directly away from the nearest pursuer (ties: lowest index).
#[derive(Clone, Copy, Debug, Default)]
pub struct GreedyEscape;

/// Blocked escape directions shorter than this count as blocked head-on.
const HEAD_ON: f32 = 1e-2;

/// `dir` with the components that a wall or obstacle blocks removed, and the
/// inward normals of the surfaces that blocked it.
fn slide<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    pos: S::Vec,
    dir: S::Vec,
    reach: S,
) -> (S::Vec, [S::Vec; 3], usize) {
    let zero = S::ZERO;
    let mut d = dir;
    let mut normals = [S::Vec::ZERO; 3];
    let mut count = 0;
    let (x, y) = leaves_arena(scenario, pos, d * reach);
    // Each wall's normal is written to the next free place and kept by
    // counting it, and the blocked component is zeroed by a select: whether
    // an evader is at a wall varies from game to game, so branches on it
    // would often be mispredicted. Places past `count` are never read.
    normals[0] = S::Vec::new(-d.x().signum(), zero);
    count += usize::from(x);
    d = S::Vec::new(if x { zero } else { d.x() }, d.y());
    if let Some(slot) = normals.get_mut(count) {
        *slot = S::Vec::new(zero, -d.y().signum());
    }
    count += usize::from(y);
    d = S::Vec::new(d.x(), if y { zero } else { d.y() });
    if let Some(n) = obstacle_normal(scenario, pos, d * reach) {
        let into = d.dot(n);
        if into < zero {
            d -= n * into;
        }
        if let Some(slot) = normals.get_mut(count) {
            *slot = n;
        }
        count += 1;
    }
    (d, normals, count)
}

fn nearest_pursuer_distance_sq<S: Real>(state: &State<S>, p: S::Vec) -> S {
    state
        .pursuers()
        .iter()
        .map(|q| (*q - p).length_squared())
        .fold(S::INFINITY, S::min)
}

impl<S: Real, const N: usize> EvaderStrategy<S, N> for GreedyEscape {
    fn reset(&mut self, _scenario: &Scenario<S, N>, _state: &State<S>, _rng: &mut Rng) {}

    fn command(&mut self, scenario: &Scenario<S, N>, state: &State<S>, evader: usize) -> S::Vec {
        let Some(&pos) = state.evaders().get(evader) else {
            return S::Vec::ZERO;
        };
        let mut nearest = S::Vec::ZERO;
        let mut best = S::INFINITY;
        for q in state.pursuers() {
            let d = (*q - pos).length_squared();
            if d < best {
                best = d;
                nearest = *q;
            }
        }
        let away = unit(pos - nearest).unwrap_or(S::Vec::X);
        let reach = scenario.evader_step();
        let (d, normals, count) = slide(scenario, pos, away, reach);
        if count == 0 {
            // Open space, the common case: nothing blocks the escape.
            return away;
        }
        if d.length() > S::from_f32(HEAD_ON) {
            return d.normalize();
        }
        // Blocked head-on or in a corner: leave along a blocking surface, on the
        // side that keeps the nearest pursuer farther away.
        let mut choice = S::Vec::ZERO;
        let mut choice_d = -S::INFINITY;
        for n in normals.iter().take(count) {
            for tangent in [n.perp(), -n.perp()] {
                let (t, _, _) = slide(scenario, pos, tangent, reach);
                if let Some(t) = unit(t) {
                    let after = nearest_pursuer_distance_sq(state, pos + t * reach);
                    if after > choice_d {
                        choice_d = after;
                        choice = t;
                    }
                }
            }
        }
        choice
    }
}

/// The built-in strategies, chosen by the scenario's [`EvaderKind`].
#[derive(Clone, Debug)]
pub enum Evaders<S: Real = f32> {
    /// Eq. 8.
    Nonlinear(NonlinearPath<S>),
    /// Greedy escape.
    Greedy(GreedyEscape),
}

impl<S: Real> Evaders<S> {
    /// The strategy the scenario asks for.
    #[must_use]
    pub fn for_scenario<const N: usize>(scenario: &Scenario<S, N>) -> Self {
        match scenario.params().evader {
            EvaderKind::Nonlinear => Self::Nonlinear(NonlinearPath::default()),
            EvaderKind::Greedy => Self::Greedy(GreedyEscape),
        }
    }
}

impl<S: Real, const N: usize> EvaderStrategy<S, N> for Evaders<S> {
    fn reset(&mut self, scenario: &Scenario<S, N>, state: &State<S>, rng: &mut Rng) {
        match self {
            Self::Nonlinear(s) => s.reset(scenario, state, rng),
            Self::Greedy(s) => s.reset(scenario, state, rng),
        }
    }

    fn command(&mut self, scenario: &Scenario<S, N>, state: &State<S>, evader: usize) -> S::Vec {
        match self {
            Self::Nonlinear(s) => s.command(scenario, state, evader),
            Self::Greedy(s) => s.command(scenario, state, evader),
        }
    }
}
