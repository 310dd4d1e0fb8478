//! Shortest paths round a scenario's obstacles: corners that stand a little
//! off every obstacle, and which corners see each other, found once when the
//! scenario is built. A pursuer's observation gives the first heading and the
//! length of the shortest path to each evader over them, so a policy can tell
//! an evader behind a wall from one in the open; the host's teachers steer by
//! the same corners.
//!
//! Corner `c` of obstacle `k` is slot `(k, c)`; sets of corners are a byte per
//! obstacle, bit `c` for its corner `c`, so nothing is allocated and the size
//! follows the room for obstacles.

use super::geometry::Obstacle;
use crate::num::real::{Real, Vec2, Vector};

/// Corners per obstacle at most: a polygon's vertices, or the regular
/// octagon round a disc.
pub const CORNERS_PER_OBSTACLE: usize = 8;

/// How far the corners stand off the obstacles: more than a step's
/// rounding, less than the narrowest gap of the presets (0.2).
const MARGIN: f32 = 0.03;

/// A set of corner slots: bit `c` of byte `k` for corner `c` of obstacle `k`.
pub(crate) type CornerSet<const N: usize> = [u8; N];

/// The length of a way and where to fly first along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Route<S: Real = f32> {
    /// Length of the path.
    pub length: S,
    /// Where to fly first: the goal itself when the straight line is clear.
    pub toward: S::Vec,
}

/// The corners of a scenario and which see each other (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Corners<S: Real, const N: usize> {
    at: [[S::Vec; CORNERS_PER_OBSTACLE]; N],
    /// The slots in use: corners outside the arena or too close to another
    /// obstacle are left out.
    present: CornerSet<N>,
    /// `links[k][c]`: the corners that corner `(k, c)` sees, both ways clear.
    links: [[CornerSet<N>; CORNERS_PER_OBSTACLE]; N],
    /// Obstacles with corners: the sets' bytes past these are zero, so the
    /// loops stop there.
    used: usize,
}

impl<const N: usize> Corners<f32, N> {
    /// No corners: an open arena, or a scenario still being built.
    pub(crate) const EMPTY: Self = Self {
        at: [[Vec2::ZERO; CORNERS_PER_OBSTACLE]; N],
        present: [0; N],
        links: [[[0; N]; CORNERS_PER_OBSTACLE]; N],
        used: 0,
    };

    /// The corners of `obstacles` within the arena `[-half, half]`, linked
    /// where `blocked(from, motion)` (the game's sweep) finds the way clear.
    pub(crate) fn new(
        obstacles: &[Obstacle],
        half: Vec2,
        blocked: impl Fn(Vec2, Vec2) -> bool,
    ) -> Self {
        let mut corners = Self::EMPTY;
        corners.used = obstacles.len().min(N);
        let usable = |p: Vec2| {
            p.x.abs() < half.x
                && p.y.abs() < half.y
                && obstacles.iter().all(|o| o.distance(p) >= 0.5 * MARGIN)
        };
        for (k, o) in obstacles.iter().enumerate().take(N) {
            let (points, count) = corners_of(o);
            for (c, p) in points.iter().enumerate().take(count) {
                if usable(*p) {
                    corners.at[k][c] = *p;
                    corners.present[k] |= 1 << c;
                }
            }
        }
        let present = corners.present;
        for (k, c) in members(&present) {
            for (k2, c2) in members(&present) {
                if (k2, c2) <= (k, c) {
                    continue;
                }
                let (a, b) = (corners.at[k][c], corners.at[k2][c2]);
                if !blocked(a, b - a) && !blocked(b, a - b) {
                    corners.links[k][c][k2] |= 1 << c2;
                    corners.links[k2][c2][k] |= 1 << c;
                }
            }
        }
        corners
    }

    /// The same corners in the number type `T`.
    pub(crate) fn convert<T: Real>(&self) -> Corners<T, N> {
        Corners {
            at: self.at.map(|row| row.map(<T::Vec as Vector>::from_vec2)),
            present: self.present,
            links: self.links,
            used: self.used,
        }
    }
}

impl<S: Real, const N: usize> Corners<S, N> {
    /// Whether there are no corners (no obstacles).
    pub(crate) fn is_empty(&self) -> bool {
        self.used == 0 || self.present.iter().all(|b| *b == 0)
    }

    /// The slots in use, obstacle by obstacle.
    pub(crate) fn slots(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.members(&self.present)
    }

    /// The slots of a set, obstacle by obstacle.
    fn members<'a>(&self, set: &'a CornerSet<N>) -> impl Iterator<Item = (usize, usize)> + 'a {
        members(set.get(..self.used).unwrap_or(&[]))
    }

    /// The position of corner `(k, c)`.
    pub(crate) fn at(&self, (k, c): (usize, usize)) -> S::Vec {
        self.at
            .get(k)
            .and_then(|row| row.get(c))
            .copied()
            .unwrap_or(S::Vec::ZERO)
    }

    /// Whether corners `a` and `b` see each other.
    pub(crate) fn linked(&self, a: (usize, usize), b: (usize, usize)) -> bool {
        self.links
            .get(a.0)
            .and_then(|row| row.get(a.1))
            .is_some_and(|set| contains(set, b))
    }

    /// The corners `p` sees, by `blocked(from, motion)`.
    pub(crate) fn seen_from(
        &self,
        p: S::Vec,
        blocked: impl Fn(S::Vec, S::Vec) -> bool,
    ) -> CornerSet<N> {
        let mut seen = [0; N];
        for (k, c) in self.slots() {
            if !blocked(p, self.at((k, c)) - p) {
                seen[k] |= 1 << c;
            }
        }
        seen
    }
}

/// Shortest paths from one point to every corner (Dijkstra over the corners:
/// a few dozen at most, so a scan for the nearest beats a heap).
pub(crate) struct Paths<S: Real, const N: usize> {
    length: [[S; CORNERS_PER_OBSTACLE]; N],
    /// The first corner of each path.
    first: [[S::Vec; CORNERS_PER_OBSTACLE]; N],
}

impl<S: Real, const N: usize> Paths<S, N> {
    /// The paths from `from`, which sees the corners `seen`.
    pub(crate) fn new(corners: &Corners<S, N>, from: S::Vec, seen: &CornerSet<N>) -> Self {
        let mut paths = Self {
            length: [[S::INFINITY; CORNERS_PER_OBSTACLE]; N],
            first: [[S::Vec::ZERO; CORNERS_PER_OBSTACLE]; N],
        };
        for (k, c) in corners.members(seen) {
            let at = corners.at((k, c));
            paths.length[k][c] = (at - from).length();
            paths.first[k][c] = at;
        }
        // Reached but not yet final; final ones leave it and never return,
        // as a link's length is never negative.
        let mut open = *seen;
        let mut done: CornerSet<N> = [0; N];
        loop {
            let mut next: Option<((usize, usize), S)> = None;
            for (k, c) in corners.members(&open) {
                let d = paths.length[k][c];
                if next.is_none_or(|(_, best)| d < best) {
                    next = Some(((k, c), d));
                }
            }
            let Some(((k, c), d)) = next else {
                break;
            };
            open[k] &= !(1 << c);
            done[k] |= 1 << c;
            let (at, first) = (corners.at((k, c)), paths.first[k][c]);
            for (k2, c2) in corners.members(&corners.links[k][c]) {
                if contains(&done, (k2, c2)) {
                    continue;
                }
                let through = d + (corners.at((k2, c2)) - at).length();
                if through < paths.length[k2][c2] {
                    paths.length[k2][c2] = through;
                    paths.first[k2][c2] = first;
                    open[k2] |= 1 << c2;
                }
            }
        }
        paths
    }

    /// The shortest way on to `to`, which sees the corners `seen`, through
    /// them; `None` when no corner path reaches it.
    pub(crate) fn to(
        &self,
        corners: &Corners<S, N>,
        to: S::Vec,
        seen: &CornerSet<N>,
    ) -> Option<Route<S>> {
        let mut best: Option<Route<S>> = None;
        for (k, c) in corners.members(seen) {
            let before = self.length[k][c];
            if before < S::INFINITY {
                let length = before + (to - corners.at((k, c))).length();
                if best.is_none_or(|b| length < b.length) {
                    best = Some(Route {
                        length,
                        toward: self.first[k][c],
                    });
                }
            }
        }
        best
    }
}

/// The slots of a set's bytes, obstacle by obstacle.
fn members(set: &[u8]) -> impl Iterator<Item = (usize, usize)> + '_ {
    set.iter().enumerate().flat_map(|(k, byte)| {
        let mut rest = *byte;
        core::iter::from_fn(move || {
            (rest != 0).then(|| {
                let c = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                (k, c)
            })
        })
    })
}

fn contains<const N: usize>(set: &CornerSet<N>, (k, c): (usize, usize)) -> bool {
    set.get(k).is_some_and(|byte| byte & (1 << c) != 0)
}

/// An obstacle's corners, `MARGIN` off its surface, and how many: each
/// polygon vertex pushed out along its two edges' normals, or a regular
/// octagon round a disc (its sides touch the grown disc).
fn corners_of(obstacle: &Obstacle) -> ([Vec2; CORNERS_PER_OBSTACLE], usize) {
    let mut out = [Vec2::ZERO; CORNERS_PER_OBSTACLE];
    match obstacle {
        Obstacle::Circle(c) => {
            const D: f32 = core::f32::consts::FRAC_1_SQRT_2;
            const DIRECTIONS: [Vec2; CORNERS_PER_OBSTACLE] = [
                Vec2::new(1.0, 0.0),
                Vec2::new(D, D),
                Vec2::new(0.0, 1.0),
                Vec2::new(-D, D),
                Vec2::new(-1.0, 0.0),
                Vec2::new(-D, -D),
                Vec2::new(0.0, -1.0),
                Vec2::new(D, -D),
            ];
            // cos(pi / 8): the octagon's apothem over its circumradius.
            let reach = (c.radius + MARGIN) / 0.923_879_5;
            for (o, d) in out.iter_mut().zip(DIRECTIONS) {
                *o = c.center + d * reach;
            }
            (out, CORNERS_PER_OBSTACLE)
        }
        Obstacle::Polygon(p) => {
            let v = p.vertices();
            let m = v.len();
            // Outward normal of the edge from vertex k (counter-clockwise).
            let normal = |k: usize| {
                let e = v[(k + 1) % m] - v[k];
                Vec2::new(e.y, -e.x).normalize_or_zero()
            };
            for (k, o) in out.iter_mut().enumerate().take(m) {
                let (before, after) = (normal((k + m - 1) % m), normal(k));
                // The point MARGIN from both edges' lines.
                *o = v[k] + (before + after) * (MARGIN / (1.0 + before.dot(after)));
            }
            (out, m.min(CORNERS_PER_OBSTACLE))
        }
    }
}
