//! What game is played: team sizes, arena, speeds, timing, capture rule and
//! obstacles. A [`Scenario`] only exists once its values have been checked
//! (placement is tried on 8 seeds), so the step path never meets an unplayable
//! game; a crowded arena may still refuse a rare seed with a `PlacementError`.

use super::geometry::{Circle, Hit, Obstacle};
use super::params::{
    MAX_EVADERS, MAX_OBSTACLE_SLOTS, MAX_OBSTACLES, MAX_PURSUERS, MAX_STEPS, Placement,
    ScenarioParams,
};
use super::placement::place_agents;
use super::roadmap::{Corners, Paths, Route};
use crate::num::real::{Real, Vec2, Vector};
use crate::num::rng::Rng;
use core::f32::consts::PI;
use core::fmt;

/// A scenario value that cannot be played, naming the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ScenarioError {
    /// The offending field, as spelled in [`ScenarioParams`] (or `obstacles`).
    pub field: &'static str,
    /// Index into the obstacle list, when the field is `obstacles`.
    pub index: Option<usize>,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.index {
            Some(i) => write!(
                f,
                "invalid scenario field `{}[{i}]`: {}",
                self.field, self.reason
            ),
            None => write!(
                f,
                "invalid scenario field `{}`: {}",
                self.field, self.reason
            ),
        }
    }
}

impl core::error::Error for ScenarioError {}

/// A validated, playable scenario, with the values the game reads in the
/// number type `S` it is played in (f32, or fixed point after
/// [`Scenario::convert`]), with room for `N` obstacles: the host keeps room
/// for [`MAX_OBSTACLES`], a firmware for the few its game has (an obstacle
/// slot is about 140 bytes of a microcontroller's RAM).
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario<S: Real = f32, const N: usize = MAX_OBSTACLES> {
    params: ScenarioParams,
    obstacles: [Obstacle<S>; N],
    /// Each obstacle's bounding box grown by [`BOX_MARGIN`], for the sweeps'
    /// broad phase.
    boxes: [(S::Vec, S::Vec); N],
    obstacle_count: usize,
    half_extent: S::Vec,
    pursuer_step: S,
    evader_step: S,
    capture_radius: S,
    agent_radius: S,
    /// Reciprocals the observation builder multiplies by, computed once.
    inv_half_extent: S::Vec,
    inv_evader_step: S,
    /// Eq. 8's rotation at each step before the step limit, computed once
    /// (the step's most expensive part otherwise: eight `libm` calls per
    /// evader). 4 KiB, so a firmware builds without it.
    #[cfg(feature = "path-table")]
    path: [S::Vec; MAX_STEPS],
    /// The corners that routes round the obstacles go through (last: the
    /// step reads the fields above).
    corners: Corners<S, N>,
}

pub(crate) const NO_OBSTACLE: Obstacle = Obstacle::Circle(Circle {
    center: Vec2::ZERO,
    radius: 0.0,
});

/// How far the sweeps' bounding boxes reach past an obstacle, in arena
/// units: far beyond the rounding of a contact (of order 1e-6 in f32, 1e-5 in
/// fixed point), so a motion whose box misses an obstacle's box is one the
/// exact sweep also finds no contact for.
const BOX_MARGIN: f32 = 0.01;

/// Seeds on which validation checks that every agent can be placed.
const PLACEMENT_PROBES: u64 = 8;

fn check(ok: bool, field: &'static str, reason: &'static str) -> Result<(), ScenarioError> {
    if ok {
        Ok(())
    } else {
        Err(ScenarioError {
            field,
            index: None,
            reason,
        })
    }
}

/// Every value of `p` on its own and against the others (the obstacles are
/// checked as the scenario is built), naming the first unplayable one.
fn check_values(p: &ScenarioParams) -> Result<(), ScenarioError> {
    let pos = |v: f32| v.is_finite() && v > 0.0;
    check(
        (1..=MAX_PURSUERS).contains(&p.pursuers),
        "pursuers",
        "must be between 1 and 8",
    )?;
    check(
        (1..=MAX_EVADERS).contains(&p.evaders),
        "evaders",
        "must be between 1 and 8",
    )?;
    check(
        pos(p.arena_width),
        "arena_width",
        "must be a positive number",
    )?;
    check(
        pos(p.arena_height),
        "arena_height",
        "must be a positive number",
    )?;
    check(
        pos(p.pursuer_speed),
        "pursuer_speed",
        "must be a positive number",
    )?;
    check(
        p.evader_speed.is_finite() && p.evader_speed >= 0.0,
        "evader_speed",
        "must be zero or a positive number",
    )?;
    check(pos(p.dt), "dt", "must be a positive number of seconds")?;
    check(
        (p.pursuer_speed * p.dt).is_finite() && (p.evader_speed * p.dt).is_finite(),
        "dt",
        "times the speeds must give a finite step length",
    )?;
    check(
        (2.0 / p.arena_width).is_finite() && (2.0 / p.arena_height).is_finite(),
        "arena_width",
        "the arena is too small to normalise observations",
    )?;
    let short_side = p.arena_width.min(p.arena_height);
    check(
        pos(p.capture_radius),
        "capture_radius",
        "must be a positive number",
    )?;
    check(
        p.capture_radius < short_side / 2.0,
        "capture_radius",
        "must be smaller than half the arena's shorter side",
    )?;
    check(
        (1..=MAX_STEPS).contains(&p.step_limit),
        "step_limit",
        "must be between 1 and 512",
    )?;
    check(
        p.min_separation.is_finite() && p.min_separation >= 0.0,
        "min_separation",
        "must be zero or a positive number",
    )?;
    check(
        p.min_start_distance.is_finite() && p.min_start_distance >= p.capture_radius,
        "min_start_distance",
        "must be at least the capture radius, or evaders would start captured",
    )?;
    check(
        p.agent_radius.is_finite() && p.agent_radius >= 0.0,
        "agent_radius",
        "must be zero or a positive number",
    )?;
    if let Placement::Ring {
        evader_half_width,
        pursuer_band,
    } = p.placement
    {
        check(
            pos(evader_half_width) && pos(pursuer_band),
            "placement",
            "a ring needs a positive evader half width and pursuer band",
        )?;
        check(
            pursuer_band < short_side / 2.0,
            "placement",
            "the pursuers' band must be narrower than half the arena's shorter side",
        )?;
    }
    Ok(())
}

/// Eq. 8's heading offset at time `t`: pi/4 * delta(t) + Phi(t).
#[must_use]
pub fn path_offset(t: f32) -> f32 {
    use libm::{cosf, sinf};
    let delta = 0.6 * sinf(0.5 * t) + 0.4 * cosf(1.2 * t) + 0.3 * sinf(3.0 * t) * cosf(2.5 * t);
    let phi = 0.1 * sinf(0.3 * t) * PI;
    PI / 4.0 * delta + phi
}

impl Scenario<f32> {
    /// Checks `params` and `obstacles` and builds the scenario, or names the
    /// first field that makes it unplayable.
    pub fn new(params: &ScenarioParams, obstacles: &[Obstacle]) -> Result<Self, ScenarioError> {
        Self::with_room(params, obstacles)
    }
}

impl<const N: usize> Scenario<f32, N> {
    /// [`Scenario::new`] with room for `N` obstacles (at most
    /// [`MAX_OBSTACLES`]).
    pub fn with_room(
        params: &ScenarioParams,
        obstacles: &[Obstacle],
    ) -> Result<Self, ScenarioError> {
        check_values(params)?;
        let p = params;
        if obstacles.len() > MAX_OBSTACLES {
            return Err(ScenarioError {
                field: "obstacles",
                index: None,
                reason: "at most 16 obstacles are supported",
            });
        }
        if obstacles.len() > N {
            return Err(ScenarioError {
                field: "obstacles",
                index: None,
                reason: "more obstacles than this build has room for",
            });
        }
        let half = Vec2::new(p.arena_width, p.arena_height) / 2.0;
        let mut stored = [NO_OBSTACLE; N];
        let mut boxes = [(Vec2::ZERO, Vec2::ZERO); N];
        for (i, o) in obstacles.iter().enumerate() {
            let (lo, hi) = o.bounds();
            // Circles have public fields, so one may arrive unchecked.
            if let Obstacle::Circle(c) = o
                && Obstacle::circle(c.center, c.radius).is_err()
            {
                return Err(ScenarioError {
                    field: "obstacles",
                    index: Some(i),
                    reason: "a circle needs a finite centre and a positive radius",
                });
            }
            if hi.cmplt(-half).any() || lo.cmpgt(half).any() {
                return Err(ScenarioError {
                    field: "obstacles",
                    index: Some(i),
                    reason: "lies entirely outside the arena",
                });
            }
            stored[i] = *o;
            boxes[i] = (lo - Vec2::splat(BOX_MARGIN), hi + Vec2::splat(BOX_MARGIN));
        }
        let e_step = p.evader_speed * p.dt;
        let mut scenario = Self {
            params: *p,
            obstacles: stored,
            boxes,
            obstacle_count: obstacles.len(),
            half_extent: half,
            pursuer_step: p.pursuer_speed * p.dt,
            evader_step: e_step,
            capture_radius: p.capture_radius,
            agent_radius: p.agent_radius,
            inv_half_extent: half.recip(),
            inv_evader_step: if e_step > 0.0 { 1.0 / e_step } else { 0.0 },
            #[cfg(feature = "path-table")]
            path: [Vec2::ZERO; MAX_STEPS],
            corners: Corners::EMPTY,
        };
        let corners = Corners::new(scenario.obstacles(), half, |a, m| scenario.blocked(a, m));
        scenario.corners = corners;
        #[cfg(feature = "path-table")]
        for (step, r) in scenario.path.iter_mut().enumerate().take(p.step_limit) {
            *r = path_rotation_at(step, p.dt);
        }
        for seed in 0..PLACEMENT_PROBES {
            if place_agents(scenario.params(), scenario.obstacles(), &mut Rng::new(seed)).is_err() {
                return Err(ScenarioError {
                    field: if obstacles.is_empty() {
                        "min_separation"
                    } else {
                        "obstacles"
                    },
                    index: None,
                    reason: "agents cannot be placed apart from each other and out of obstacles; \
                             use fewer or smaller obstacles or smaller separations",
                });
            }
        }
        Ok(scenario)
    }

    /// The same scenario played in another number type `T`, every value the
    /// game reads converted once. Fails, naming `arena_width`, when the arena
    /// is too large for `T` to hold its squared distances.
    pub fn convert<T: Real>(&self) -> Result<Scenario<T, N>, ScenarioError> {
        let p = &self.params;
        check(
            p.arena_width * p.arena_width + p.arena_height * p.arena_height < T::RANGE,
            "arena_width",
            "the arena is too large for this number type (fixed point holds arenas up to 31 x 31)",
        )?;
        let v = <T::Vec as Vector>::from_vec2;
        let mut obstacles = [NO_OBSTACLE.convert(); N];
        for (to, from) in obstacles.iter_mut().zip(self.obstacles()) {
            *to = from.convert();
        }
        Ok(Scenario {
            params: self.params,
            obstacles,
            boxes: self.boxes.map(|(lo, hi)| (v(lo), v(hi))),
            obstacle_count: self.obstacle_count,
            half_extent: v(self.half_extent),
            pursuer_step: T::from_f32(self.pursuer_step),
            evader_step: T::from_f32(self.evader_step),
            capture_radius: T::from_f32(self.capture_radius),
            agent_radius: T::from_f32(self.agent_radius),
            inv_half_extent: v(self.inv_half_extent),
            inv_evader_step: T::from_f32(self.inv_evader_step),
            #[cfg(feature = "path-table")]
            path: self.path.map(v),
            corners: self.corners.convert(),
        })
    }
}

impl<S: Real, const N: usize> Scenario<S, N> {
    /// The validated values (in f32, as given).
    #[must_use]
    pub fn params(&self) -> &ScenarioParams {
        &self.params
    }

    /// Number of pursuers.
    #[must_use]
    pub fn pursuers(&self) -> usize {
        self.params.pursuers
    }

    /// Number of evaders.
    #[must_use]
    pub fn evaders(&self) -> usize {
        self.params.evaders
    }

    /// The static obstacles.
    #[must_use]
    pub fn obstacles(&self) -> &[Obstacle<S>] {
        self.obstacles.get(..self.obstacle_count).unwrap_or(&[])
    }

    /// Whether a point moving from `pos` by `motion` meets an obstacle on the
    /// way: the game's own sweep, so a path the host's planners call clear is
    /// one a pursuer can fly.
    #[must_use]
    pub fn blocked(&self, pos: S::Vec, motion: S::Vec) -> bool {
        self.first_hit(pos, motion).is_some()
    }

    /// The first contact of a point moving from `pos` by `motion` with any
    /// obstacle (the earliest; ties: the lowest index). Obstacles whose box
    /// the motion's box misses are skipped without the exact sweep.
    #[inline]
    pub(crate) fn first_hit(&self, pos: S::Vec, motion: S::Vec) -> Option<Hit<S>> {
        if self.obstacle_count == 0 {
            return None;
        }
        self.first_hit_among_obstacles(pos, motion)
    }

    /// [`Scenario::first_hit`] once there are obstacles; apart, so the open
    /// arena's test is inlined where the evaders and motion ask.
    fn first_hit_among_obstacles(&self, pos: S::Vec, motion: S::Vec) -> Option<Hit<S>> {
        let to = pos + motion;
        let (lo, hi) = (pos.min(to), pos.max(to));
        let boxes = self.boxes.get(..self.obstacle_count).unwrap_or(&[]);
        // Which boxes the motion's box meets, as bits, computed without a
        // branch per obstacle: far from every obstacle (the common case) the
        // sweep then costs one predictable branch.
        let mut near = 0u32;
        for (k, (b_lo, b_hi)) in boxes.iter().enumerate() {
            let meets = (lo.x() <= b_hi.x())
                & (lo.y() <= b_hi.y())
                & (hi.x() >= b_lo.x())
                & (hi.y() >= b_lo.y());
            near |= u32::from(meets) << k;
        }
        let mut first: Option<Hit<S>> = None;
        while near != 0 {
            let k = near.trailing_zeros() as usize;
            near &= near - 1;
            if let Some(hit) = self.obstacles().get(k).and_then(|o| o.cast(pos, motion))
                && first.is_none_or(|f| hit.fraction < f.fraction)
            {
                first = Some(hit);
            }
        }
        first
    }

    /// The corners, a little off the obstacles, that the shortest routes
    /// round them go through (none in an open arena), obstacle by obstacle.
    pub fn corners(&self) -> impl Iterator<Item = S::Vec> + '_ {
        self.corners.slots().map(|slot| self.corners.at(slot))
    }

    /// Whether corners `u` and `v` (indices into [`Scenario::corners`]) see
    /// each other: the straight leg between them is clear both ways.
    #[must_use]
    pub fn corners_see(&self, u: usize, v: usize) -> bool {
        let (a, b) = (self.corners.slots().nth(u), self.corners.slots().nth(v));
        a.zip(b).is_some_and(|(a, b)| self.corners.linked(a, b))
    }

    /// The shortest way from `from` to `to`: straight when nothing is in the
    /// way, else through the corners, each leg clear; straight again (into
    /// the obstacle, to slide along it) when no corner path is known.
    #[must_use]
    pub fn route(&self, from: S::Vec, to: S::Vec) -> Route<S> {
        let straight = Route {
            length: (to - from).length(),
            toward: to,
        };
        if self.corners.is_empty() || !self.blocked(from, to - from) {
            return straight;
        }
        let blocked = |p, m| self.blocked(p, m);
        let paths = Paths::new(&self.corners, from, &self.corners.seen_from(from, blocked));
        paths
            .to(&self.corners, to, &self.corners.seen_from(to, blocked))
            .unwrap_or(straight)
    }

    /// The corners of the roadmap, for the observation builder.
    pub(crate) fn corner_set(&self) -> &Corners<S, N> {
        &self.corners
    }

    /// Half the arena's width and height: the arena is `[-x, x] x [-y, y]`.
    #[must_use]
    pub fn half_extent(&self) -> S::Vec {
        self.half_extent
    }

    /// Longest distance a pursuer moves in one step.
    #[must_use]
    pub fn pursuer_step(&self) -> S {
        self.pursuer_step
    }

    /// Longest distance an evader moves in one step.
    #[must_use]
    pub fn evader_step(&self) -> S {
        self.evader_step
    }

    /// An evader is captured when a pursuer ends a step within this distance.
    #[must_use]
    pub fn capture_radius(&self) -> S {
        self.capture_radius
    }

    /// Two pursuers closer than twice this are in contact.
    #[must_use]
    pub fn agent_radius(&self) -> S {
        self.agent_radius
    }

    /// Number of obstacles each pursuer observes.
    #[must_use]
    pub fn obstacle_slots(&self) -> usize {
        self.obstacle_count.min(MAX_OBSTACLE_SLOTS)
    }

    /// `1 / half_extent()`, per axis.
    #[must_use]
    pub(crate) fn inv_half_extent(&self) -> S::Vec {
        self.inv_half_extent
    }

    /// `1 / evader_step()`, or 0 for static evaders.
    #[must_use]
    pub(crate) fn inv_evader_step(&self) -> S {
        self.inv_evader_step
    }

    /// cos and sin of eq. 8's offset at `step`: read from the table with the
    /// `path-table` feature, else computed; both give the same bits.
    #[must_use]
    pub(crate) fn path_rotation(&self, step: usize) -> S::Vec {
        #[cfg(feature = "path-table")]
        if step < self.params.step_limit
            && let Some(r) = self.path.get(step)
        {
            return *r;
        }
        S::Vec::from_vec2(path_rotation_at(step, self.params.dt))
    }
}

/// cos and sin of eq. 8's offset at `step` (at most the last step a game can
/// have), with the pure-Rust `libm` in f32, so every target and number type
/// gets the same values.
fn path_rotation_at(step: usize, dt: f32) -> Vec2 {
    let off = path_offset(step.min(MAX_STEPS - 1) as f32 * dt);
    Vec2::new(libm::cosf(off), libm::sinf(off))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::params::EvaderKind;

    fn err(p: ScenarioParams, obstacles: &[Obstacle]) -> ScenarioError {
        Scenario::new(&p, obstacles).unwrap_err()
    }

    #[test]
    fn defaults_are_playable() {
        for (n, m) in [(1, 1), (3, 1), (4, 2), (8, 8)] {
            for kind in [EvaderKind::Greedy, EvaderKind::Nonlinear] {
                Scenario::new(&ScenarioParams::new(n, m, kind), &[]).unwrap();
            }
        }
    }

    #[test]
    fn each_bad_field_is_named() {
        let base = ScenarioParams::new(3, 1, EvaderKind::Greedy);
        let cases: [(ScenarioParams, &str); 10] = [
            (
                ScenarioParams {
                    pursuers: 0,
                    ..base
                },
                "pursuers",
            ),
            (ScenarioParams { evaders: 9, ..base }, "evaders"),
            (
                ScenarioParams {
                    arena_width: -1.0,
                    ..base
                },
                "arena_width",
            ),
            (
                ScenarioParams {
                    arena_height: f32::NAN,
                    ..base
                },
                "arena_height",
            ),
            (
                ScenarioParams {
                    pursuer_speed: -0.1,
                    ..base
                },
                "pursuer_speed",
            ),
            (
                ScenarioParams {
                    evader_speed: -0.1,
                    ..base
                },
                "evader_speed",
            ),
            (ScenarioParams { dt: 0.0, ..base }, "dt"),
            (
                ScenarioParams {
                    capture_radius: 1.5,
                    ..base
                },
                "capture_radius",
            ),
            (
                ScenarioParams {
                    step_limit: 0,
                    ..base
                },
                "step_limit",
            ),
            (
                ScenarioParams {
                    min_start_distance: 0.05,
                    ..base
                },
                "min_start_distance",
            ),
        ];
        for (p, field) in cases {
            let e = err(p, &[]);
            assert_eq!(e.field, field, "{e}");
            assert!(e.to_string().contains(field));
        }
    }

    #[test]
    fn unplaceable_and_bad_obstacles_are_errors() {
        let base = ScenarioParams::new(8, 8, EvaderKind::Greedy);
        let crowded = ScenarioParams {
            min_separation: 1.5,
            ..base
        };
        assert_eq!(err(crowded, &[]).field, "min_separation");
        let wall = Obstacle::polygon(&[
            Vec2::new(-1.0, -1.0),
            Vec2::new(0.99, -1.0),
            Vec2::new(0.99, 1.0),
            Vec2::new(-1.0, 1.0),
        ])
        .unwrap();
        assert_eq!(err(base, &[wall]).field, "obstacles");
        let outside = Obstacle::circle(Vec2::new(5.0, 0.0), 0.5).unwrap();
        assert_eq!(err(base, &[outside]).index, Some(0));
        let huge = Obstacle::circle(Vec2::ZERO, 5.0).unwrap();
        assert_eq!(err(base, &[huge]).field, "obstacles");
        let fast = ScenarioParams {
            pursuer_speed: 1e30,
            dt: 1e30,
            ..base
        };
        assert_eq!(err(fast, &[]).field, "dt");
    }

    #[test]
    fn path_offset_matches_eq_8_by_hand() {
        // delta(t) and Phi(t) evaluated by hand (calculator, double precision).
        let cases = [
            (0.0, core::f32::consts::PI * 0.1),
            (1.0, 0.405_963_9),
            (2.5, 0.571_215_6),
            (4.0, 0.854_875),
        ];
        for (t, expected) in cases {
            assert!(
                (path_offset(t) - expected).abs() < 1e-5,
                "t={t}: {}",
                path_offset(t)
            );
        }
    }
}
