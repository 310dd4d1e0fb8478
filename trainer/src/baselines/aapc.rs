//! AAPC + APF: the scripted baseline of the paper's obstacle table (its
//! ref. 23): Apollonius-circle-based pursuit steered through an artificial
//! potential field. The idea is the paper's citation; the rule below is our
//! own reading of it, written for this game.
//!
//! Each step:
//! 1. **Assignment.** Pursuers are split over the free evaders as evenly as
//!    possible (counts differ by at most one), choosing the split with the
//!    least total pursuer-evader distance, measured round the first obstacle
//!    in the way (step 3).
//! 2. **Apollonius aim.** Pursuer `P` chasing evader `E` (speed ratio
//!    `k < 1`) aims where the evader's escape ray leaves their Apollonius
//!    circle `|X - E| = k |X - P|`: the first point the evader, running
//!    straight on at its observed velocity, could reach no sooner than the
//!    pursuer. Pursuers sharing an evader therefore converge on its escape
//!    route from different sides, cutting it off rather than trailing it.
//!    Before the evader has moved (step 0) the aim is the evader itself; at
//!    `k >= 1` (no bounded circle) it is the point one pursuer-evader distance
//!    ahead on the ray. The aim is clamped to the arena, which the evader
//!    cannot leave.
//! 3. **Detour.** When the straight segment to the aim crosses an obstacle,
//!    the pursuer aims instead at a point just outside that obstacle (a
//!    vertex of a polygon, or either side of a circle, pushed out by
//!    `detour_clearance`) that makes the path via it shortest: a one-level
//!    visibility detour, so that the field below is not left to find its way
//!    round a wall from a local minimum.
//! 4. **Potential field.** The heading is the unit attraction towards the aim
//!    plus, for every obstacle closer than `obstacle_range`, a push away from
//!    its nearest surface point of strength `obstacle_gain * (range / d - 1)`
//!    (Khatib's `1/d - 1/range` shape, scaled to be 0 at the range) with an
//!    equal push along the surface, on the side of the aim, when the
//!    attraction points into the obstacle (so a pursuer goes round instead of
//!    stalling in the field's local minimum); and a push of the same shape
//!    away from each teammate closer than `teammate_range`. The pursuer flies
//!    that heading at full speed.

use crate::apollonius::apollonius_disk;
use crate::sim::rollout::Pilot;
use anyhow::{Result, ensure};
use corral_core::{MAX_EVADERS, MAX_PURSUERS, Obstacle, Scenario, State, Vec2};

/// Largest number of splits tried in the assignment (evaders^pursuers);
/// bigger teams fall back to each pursuer taking its nearest free evader.
const MAX_SPLITS: usize = 1 << 16;

/// Repulsion strength is capped here, so a pursuer touching a surface is
/// pushed off firmly but finitely.
const MAX_PUSH: f32 = 4.0;

/// The AAPC + APF pilot (see the module documentation for the rule).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aapc {
    /// Obstacles nearer than this (arena units) repel.
    pub obstacle_range: f32,
    /// Obstacle push at half the range.
    pub obstacle_gain: f32,
    /// Teammates nearer than this repel.
    pub teammate_range: f32,
    /// Teammate push at half the range.
    pub teammate_gain: f32,
    /// How far outside an obstacle's corner a detour aims.
    pub detour_clearance: f32,
}

impl Default for Aapc {
    /// Obstacles repel within 0.15 (three pursuer steps at the defaults) with
    /// gain 1; teammates within 0.1 (the capture radius) with gain 0.5;
    /// detours aim 0.1 outside a corner.
    fn default() -> Self {
        Self {
            obstacle_range: 0.15,
            obstacle_gain: 1.0,
            teammate_range: 0.1,
            teammate_gain: 0.5,
            detour_clearance: 0.1,
        }
    }
}

/// `gain * (range / d - 1)` within the range, capped; 0 beyond it.
fn push(gain: f32, range: f32, d: f32) -> f32 {
    if d >= range {
        0.0
    } else {
        (gain * (range / d.max(1e-6) - 1.0)).min(MAX_PUSH)
    }
}

/// Each pursuer's evader: the most even split with the least total
/// distance (round the first obstacle in the way), or nearest-free for
/// teams too large to enumerate.
fn assignment(scenario: &Scenario, state: &State, clearance: f32, out: &mut [usize]) {
    let free: Vec<usize> = (0..state.evaders().len())
        .filter(|j| !state.captured()[*j])
        .collect();
    let (n, m) = (out.len(), free.len());
    if m == 0 {
        return;
    }
    let dist = |i: usize, j: usize| {
        path_length(scenario, state.pursuers()[i], state.evaders()[j], clearance)
    };
    let splits = m.checked_pow(n as u32).filter(|s| *s <= MAX_SPLITS);
    let Some(splits) = splits else {
        for (i, o) in out.iter_mut().enumerate() {
            *o = free
                .iter()
                .copied()
                .min_by(|a, b| dist(i, *a).total_cmp(&dist(i, *b)))
                .unwrap_or(free[0]);
        }
        return;
    };
    let (lo, hi) = (n / m, n.div_ceil(m));
    let mut best = f32::INFINITY;
    let mut pick = [0usize; MAX_PURSUERS];
    for code in 0..splits {
        let mut c = code;
        let mut counts = [0usize; MAX_EVADERS];
        let mut total = 0.0;
        for slot in pick.iter_mut().take(n) {
            *slot = c % m;
            c /= m;
        }
        for (i, k) in pick[..n].iter().enumerate() {
            counts[*k] += 1;
            total += dist(i, free[*k]);
        }
        let even = counts[..m].iter().all(|c| (lo..=hi).contains(c));
        if even && total < best {
            best = total;
            for (o, k) in out.iter_mut().zip(&pick[..n]) {
                *o = free[*k];
            }
        }
    }
}

/// Where the escape ray from `e` along unit `u` leaves the Apollonius
/// circle of `e` against `p` at speed ratio `k`.
fn apollonius_aim(p: Vec2, e: Vec2, u: Vec2, k: f32) -> Vec2 {
    let to64 = |v: Vec2| [f64::from(v.x), f64::from(v.y)];
    let Some(disk) = apollonius_disk(to64(e), to64(p), f64::from(k)) else {
        return e + u * (e - p).length();
    };
    // e lies inside its own disk, so the ray leaves it exactly once:
    // |e + s u - c|^2 = R^2 with s > 0.
    let (ex, ey) = (
        f64::from(e.x) - disk.center[0],
        f64::from(e.y) - disk.center[1],
    );
    let b = f64::from(u.x) * ex + f64::from(u.y) * ey;
    let c = ex * ex + ey * ey - disk.radius * disk.radius;
    let s = -b + (b * b - c).max(0.0).sqrt();
    e + u * s as f32
}

/// Spacing of the points tested along a segment for obstacles: thinner
/// than any wall a scenario is likely to hold.
const SEGMENT_PROBE: f32 = 0.01;

/// The first obstacle the segment from `p` to `q` enters, if any.
fn blocking(scenario: &Scenario, p: Vec2, q: Vec2) -> Option<&Obstacle> {
    let probes = ((q - p).length() / SEGMENT_PROBE).ceil().min(1000.0) as usize;
    (1..=probes).find_map(|k| {
        let x = p.lerp(q, k as f32 / probes as f32);
        scenario.obstacles().iter().find(|o| o.contains(x))
    })
}

/// Length of the way from `p` to `q`: straight, or via the detour round
/// the first obstacle in the way.
fn path_length(scenario: &Scenario, p: Vec2, q: Vec2, clearance: f32) -> f32 {
    match blocking(scenario, p, q) {
        Some(o) => {
            let c = detour(o, p, q, clearance);
            (c - p).length() + (q - c).length()
        }
        None => (q - p).length(),
    }
}

/// The point just outside `o` through which the path from `p` to `aim` is
/// shortest.
fn detour(o: &Obstacle, p: Vec2, aim: Vec2, clearance: f32) -> Vec2 {
    let via = |c: Vec2| (c - p).length() + (aim - c).length();
    let shorter = |a: Vec2, b: Vec2| if via(b) < via(a) { b } else { a };
    match o {
        Obstacle::Circle(c) => {
            let side = (aim - p).perp().normalize_or_zero() * (c.radius + clearance);
            shorter(c.center + side, c.center - side)
        }
        Obstacle::Polygon(poly) => {
            let v = poly.vertices();
            let centroid = v.iter().copied().sum::<Vec2>() / v.len() as f32;
            v.iter()
                .map(|x| *x + (*x - centroid).normalize_or_zero() * clearance)
                .reduce(shorter)
                .unwrap_or(aim)
        }
    }
}

impl Aapc {
    /// The heading of pursuer `i` towards `aim` through the potential field.
    fn heading(&self, scenario: &Scenario, state: &State, i: usize, aim: Vec2) -> Vec2 {
        let p = state.pursuers()[i];
        let goal = (aim - p).normalize_or_zero();
        let mut force = goal;
        for o in scenario.obstacles() {
            let d = o.distance(p);
            let strength = push(self.obstacle_gain, self.obstacle_range, d);
            if strength == 0.0 {
                continue;
            }
            let away = (p - o.closest_surface_point(p)).normalize_or_zero();
            force += away * strength;
            if goal.dot(away) < 0.0 {
                let along = away.perp();
                let side = if along.dot(goal) >= 0.0 {
                    along
                } else {
                    -along
                };
                force += side * strength;
            }
        }
        for (k, q) in state.pursuers().iter().enumerate() {
            if k == i {
                continue;
            }
            let d = (p - *q).length();
            let strength = push(self.teammate_gain, self.teammate_range, d);
            if strength > 0.0 {
                // Coincident teammates separate by index, deterministically.
                let away =
                    (p - *q)
                        .try_normalize()
                        .unwrap_or(if k < i { Vec2::X } else { -Vec2::X });
                force += away * strength;
            }
        }
        force.normalize_or_zero()
    }
}

impl Pilot for Aapc {
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()> {
        let n = scenario.pursuers();
        ensure!(
            actions.len() == n && state.fits(scenario),
            "AAPC needs a state of this scenario and one action slot per pursuer"
        );
        ensure!(
            self.obstacle_range >= 0.0
                && self.teammate_range >= 0.0
                && self.detour_clearance >= 0.0,
            "AAPC's repulsion ranges and detour clearance must be zero or positive"
        );
        if state.success() {
            actions.fill(Vec2::ZERO);
            return Ok(());
        }
        let k = scenario.evader_step() / scenario.pursuer_step();
        let half = scenario.half_extent();
        let mut target = [0usize; MAX_PURSUERS];
        assignment(scenario, state, self.detour_clearance, &mut target[..n]);
        for (i, a) in actions.iter_mut().enumerate() {
            let j = target[i];
            let (p, e) = (state.pursuers()[i], state.evaders()[j]);
            let aim = match (e - state.prev_evaders()[j]).try_normalize() {
                Some(u) => apollonius_aim(p, e, u, k).clamp(-half, half),
                None => e,
            };
            let aim = match blocking(scenario, p, aim) {
                Some(o) => detour(o, p, aim, self.detour_clearance),
                None => aim,
            };
            *a = self.heading(scenario, state, i, aim);
        }
        Ok(())
    }
}
