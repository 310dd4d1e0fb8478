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

use crate::game::State;
use crate::math::{Vec2, rotate, rotate_back, unit};
use crate::rng::Rng;
use crate::scenario::{EvaderKind, MAX_EVADERS, Scenario};

/// How evaders choose their velocity commands.
pub trait EvaderStrategy {
    /// Prepares a new episode; `rng` continues the episode's seeded stream.
    fn reset(&mut self, scenario: &Scenario, state: &State, rng: &mut Rng);

    /// The velocity command (in the unit disk) of free evader `evader` for
    /// the coming step, seen from the state before anyone moves.
    fn command(&mut self, scenario: &Scenario, state: &State, evader: usize) -> Vec2;
}

/// Eq. 8: `theta(t) = theta_base + pi/4 * delta(t) + Phi(t)` at full speed,
/// with `t = step * dt` and `theta_base` drawn per evader at reset.
#[derive(Clone, Debug)]
pub struct NonlinearPath {
    /// Unit vector of each evader's `theta_base`.
    base: [Vec2; MAX_EVADERS],
}

impl Default for NonlinearPath {
    /// Every base direction along +x until [`EvaderStrategy::reset`] draws them.
    fn default() -> Self {
        Self {
            base: [Vec2::X; MAX_EVADERS],
        }
    }
}

impl NonlinearPath {
    /// Each evader's current base direction (`theta_base` as a unit vector).
    #[must_use]
    pub fn base_directions(&self) -> &[Vec2; MAX_EVADERS] {
        &self.base
    }
}

/// The first obstacle `motion` from `pos` runs into, as its surface normal.
fn obstacle_normal(scenario: &Scenario, pos: Vec2, motion: Vec2) -> Option<Vec2> {
    scenario
        .obstacles()
        .iter()
        .filter_map(|o| o.cast(pos, motion))
        .reduce(|a, b| if b.fraction < a.fraction { b } else { a })
        .map(|h| h.normal)
}

/// Whether moving by `motion` would leave the arena on the x and y axes.
fn leaves_arena(scenario: &Scenario, pos: Vec2, motion: Vec2) -> (bool, bool) {
    let half = scenario.half_extent();
    let next = pos + motion;
    (
        (next.x > half.x && motion.x > 0.0) || (next.x < -half.x && motion.x < 0.0),
        (next.y > half.y && motion.y > 0.0) || (next.y < -half.y && motion.y < 0.0),
    )
}

impl EvaderStrategy for NonlinearPath {
    fn reset(&mut self, scenario: &Scenario, _state: &State, rng: &mut Rng) {
        for b in &mut self.base[..scenario.evaders()] {
            *b = rng.unit_vector();
        }
    }

    fn command(&mut self, scenario: &Scenario, state: &State, evader: usize) -> Vec2 {
        let rot = scenario.path_rotation(state.step());
        let pos = state.evaders[evader];
        let reach = scenario.evader_step();
        let mut heading = rotate(self.base[evader], rot);
        if let Some(n) = obstacle_normal(scenario, pos, heading * reach) {
            heading -= n * (2.0 * heading.dot(n));
        }
        let (x, y) = leaves_arena(scenario, pos, heading * reach);
        if x {
            heading.x = -heading.x;
        }
        if y {
            heading.y = -heading.y;
        }
        // Remember the reflection in the base direction, so the path goes on
        // from the new heading instead of turning back into the surface.
        self.base[evader] = rotate_back(heading, rot);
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
fn slide(scenario: &Scenario, pos: Vec2, dir: Vec2, reach: f32) -> (Vec2, [Vec2; 3], usize) {
    let mut d = dir;
    let mut normals = [Vec2::ZERO; 3];
    let mut count = 0;
    let (x, y) = leaves_arena(scenario, pos, d * reach);
    if x {
        normals[count] = Vec2::new(-d.x.signum(), 0.0);
        count += 1;
        d.x = 0.0;
    }
    if y {
        normals[count] = Vec2::new(0.0, -d.y.signum());
        count += 1;
        d.y = 0.0;
    }
    if let Some(n) = obstacle_normal(scenario, pos, d * reach) {
        let into = d.dot(n);
        if into < 0.0 {
            d -= n * into;
        }
        normals[count] = n;
        count += 1;
    }
    (d, normals, count)
}

fn nearest_pursuer_distance_sq(state: &State, p: Vec2) -> f32 {
    state
        .pursuers()
        .iter()
        .map(|q| (*q - p).length_squared())
        .fold(f32::INFINITY, f32::min)
}

impl EvaderStrategy for GreedyEscape {
    fn reset(&mut self, _scenario: &Scenario, _state: &State, _rng: &mut Rng) {}

    fn command(&mut self, scenario: &Scenario, state: &State, evader: usize) -> Vec2 {
        let pos = state.evaders[evader];
        let mut nearest = Vec2::ZERO;
        let mut best = f32::INFINITY;
        for q in state.pursuers() {
            let d = (*q - pos).length_squared();
            if d < best {
                best = d;
                nearest = *q;
            }
        }
        let away = unit(pos - nearest).unwrap_or(Vec2::X);
        let reach = scenario.evader_step();
        // Open space, the common case: nothing blocks the escape.
        if leaves_arena(scenario, pos, away * reach) == (false, false)
            && obstacle_normal(scenario, pos, away * reach).is_none()
        {
            return away;
        }
        let (d, normals, count) = slide(scenario, pos, away, reach);
        if d.length() > HEAD_ON {
            return d.normalize();
        }
        // Blocked head-on or in a corner: leave along a blocking surface, on the
        // side that keeps the nearest pursuer farther away.
        let mut choice = Vec2::ZERO;
        let mut choice_d = f32::NEG_INFINITY;
        for n in &normals[..count] {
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
pub enum Evaders {
    /// Eq. 8.
    Nonlinear(NonlinearPath),
    /// Greedy escape.
    Greedy(GreedyEscape),
}

impl Evaders {
    /// The strategy the scenario asks for.
    #[must_use]
    pub fn for_scenario(scenario: &Scenario) -> Self {
        match scenario.params().evader {
            EvaderKind::Nonlinear => Self::Nonlinear(NonlinearPath::default()),
            EvaderKind::Greedy => Self::Greedy(GreedyEscape),
        }
    }
}

impl EvaderStrategy for Evaders {
    fn reset(&mut self, scenario: &Scenario, state: &State, rng: &mut Rng) {
        match self {
            Self::Nonlinear(s) => s.reset(scenario, state, rng),
            Self::Greedy(s) => s.reset(scenario, state, rng),
        }
    }

    fn command(&mut self, scenario: &Scenario, state: &State, evader: usize) -> Vec2 {
        match self {
            Self::Nonlinear(s) => s.command(scenario, state, evader),
            Self::Greedy(s) => s.command(scenario, state, evader),
        }
    }
}
