//! The interceptor: a team policy against nonlinear evaders, and their
//! teacher. Eq. 8's path ignores the pursuers, so it can be foreseen: each
//! evader's base direction is read off its last move
//! ([`NonlinearPath::from_last_move`]), its path is played forward in an
//! evaders-only game, and every pursuer flies at the point where it first
//! can meet the evader it is assigned, along the shortest path round the
//! obstacles ([`Roadmap`]): straight in the open. The assignment is the one
//! that lets the team capture every free evader soonest: every assignment
//! for small teams, a greedy auction beyond. Replanned every step, so a
//! prediction spoilt by a wall the path has not met yet is mended next step.
//!
//! At step 0 no evader has moved, so the interceptor plays greedy pursuit.

use super::reference::evaders_only;
use super::roadmap::Roadmap;
use crate::sim::rollout::Pilot;
use anyhow::{Result, ensure};
use corral_core::{
    EvaderKind, GreedyPursuit, MAX_PURSUERS, NonlinearPath, Scenario, ScenarioParams, State, Vec2,
    step,
};

/// Assignments are tried one by one up to this many (4 pursuers and 8
/// evaders, or 6 and 4); larger teams are assigned by [`auction`].
const EXHAUSTIVE: usize = 4096;

/// Slack on the capture radius when asking whether a pursuer can meet an
/// evader, as in the oracle bound: f32 rounding must not hide a meeting.
const SLACK: f32 = 1e-4;

/// The interceptor for one scenario (see the module docs).
#[derive(Clone, Debug)]
pub struct Interceptor {
    /// The scenario with a capture radius too small to capture: the
    /// evaders alone, for playing their paths forward.
    ghost: Scenario,
    /// Shortest paths round the obstacles.
    roadmap: Roadmap,
}

impl Interceptor {
    /// The interceptor of `scenario`; fails unless its evaders are nonlinear.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        ensure!(
            scenario.params().evader == EvaderKind::Nonlinear,
            "the interceptor foresees nonlinear evaders; this scenario's are not"
        );
        Ok(Self {
            ghost: evaders_only(scenario)?,
            roadmap: Roadmap::new(scenario),
        })
    }

    /// `paths[j][k]`: evader `j` after `k` more steps, `k` from 0 to the
    /// steps left, as its last move foretells (a captured evader stays).
    fn foresee(&self, state: &State) -> Result<Vec<Vec<Vec2>>> {
        let mut path = NonlinearPath::from_last_move(&self.ghost, state);
        let mut sim = state.clone();
        let mut paths: Vec<Vec<Vec2>> = sim.evaders().iter().map(|e| vec![*e]).collect();
        let still = [Vec2::ZERO; MAX_PURSUERS];
        let pursuers = sim.pursuers().len();
        while !sim.done() {
            step(&self.ghost, &mut sim, &mut path, &still[..pursuers])?;
            for (p, e) in paths.iter_mut().zip(sim.evaders()) {
                p.push(*e);
            }
        }
        Ok(paths)
    }
}

/// When and where pursuer `p` can first meet the evader on `path` (steps
/// ahead, and the point): the first `k` with the point within `k` pursuer
/// steps and the capture radius along the shortest path round the
/// obstacles; `None` within the steps left. The straight distance, never
/// longer, rules out most `k` before a route is asked.
fn meeting(
    roadmap: &Roadmap,
    p: Vec2,
    path: &[Vec2],
    reach: f32,
    radius: f32,
) -> Option<(usize, Vec2)> {
    path.iter()
        .enumerate()
        .skip(1)
        .find(|(k, e)| {
            let within = *k as f32 * reach + radius;
            (**e - p).length() <= within && roadmap.route(p, **e).length <= within
        })
        .map(|(k, e)| (k, *e))
}

/// The steps pursuer `i` needs to meet evader `j`; past the horizon when it
/// cannot.
type Times = Vec<Vec<usize>>;

/// How good an assignment is: first the evaders it leaves to nobody, then
/// the step at which its last evader is met, then the sum of every
/// pursuer's time to its meeting (so a pursuer not needed still closes in).
fn cost(times: &Times, free: &[usize], owner: &[usize]) -> (usize, usize, usize) {
    let mut uncovered = 0;
    let mut last = 0;
    for &j in free {
        match (0..owner.len())
            .filter(|i| owner[*i] == j)
            .map(|i| times[i][j])
            .min()
        {
            Some(t) => last = last.max(t),
            None => uncovered += 1,
        }
    }
    let sum = owner.iter().enumerate().map(|(i, j)| times[i][*j]).sum();
    (uncovered, last, sum)
}

/// The best assignment of each pursuer to one of the `free` evaders, over
/// every assignment.
fn exhaustive(times: &Times, free: &[usize]) -> Vec<usize> {
    let n = times.len();
    let mut pick = vec![0usize; n];
    let mut best: Option<((usize, usize, usize), Vec<usize>)> = None;
    loop {
        let owner: Vec<usize> = pick.iter().map(|k| free[*k]).collect();
        let c = cost(times, free, &owner);
        if best.as_ref().is_none_or(|(b, _)| c < *b) {
            best = Some((c, owner));
        }
        // The next assignment, counting in base `free.len()`.
        let Some(i) = (0..n).find(|i| pick[*i] + 1 < free.len()) else {
            break;
        };
        pick[i] += 1;
        pick[..i].fill(0);
    }
    best.map(|(_, owner)| owner).unwrap_or_default()
}

/// A greedy auction for teams too large to try every assignment: the
/// soonest meeting of a pursuer and an evader nobody has yet is settled
/// first, until every evader has a pursuer (or no pursuer is left); the
/// pursuers left then take the evader each meets soonest.
fn auction(times: &Times, free: &[usize]) -> Vec<usize> {
    let n = times.len();
    let mut owner: Vec<Option<usize>> = vec![None; n];
    let mut open: Vec<usize> = free.to_vec();
    while !open.is_empty() {
        let Some((i, j)) = (0..n)
            .filter(|i| owner[*i].is_none())
            .flat_map(|i| open.iter().map(move |j| (i, *j)))
            .min_by_key(|(i, j)| times[*i][*j])
        else {
            break;
        };
        owner[i] = Some(j);
        open.retain(|k| *k != j);
    }
    owner
        .iter()
        .enumerate()
        .map(|(i, o)| o.unwrap_or_else(|| *free.iter().min_by_key(|j| times[i][**j]).unwrap_or(&0)))
        .collect()
}

impl Pilot for Interceptor {
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()> {
        ensure!(
            actions.len() == scenario.pursuers() && state.fits(scenario),
            "the interceptor needs a state of this scenario and one action slot per pursuer"
        );
        let same = ScenarioParams {
            capture_radius: self.ghost.params().capture_radius,
            ..*scenario.params()
        } == *self.ghost.params()
            && scenario.obstacles() == self.ghost.obstacles();
        ensure!(same, "the interceptor was made for another scenario");
        let free: Vec<usize> = (0..state.evaders().len())
            .filter(|j| !state.captured()[*j])
            .collect();
        if state.step() == 0 || free.is_empty() {
            return Ok(GreedyPursuit::default().act(scenario, state, actions)?);
        }
        let paths = self.foresee(state)?;
        let (reach, radius) = (scenario.pursuer_step(), scenario.capture_radius() + SLACK);
        let horizon = paths.first().map_or(0, Vec::len);
        let meetings: Vec<Vec<Option<(usize, Vec2)>>> = state
            .pursuers()
            .iter()
            .map(|p| {
                paths
                    .iter()
                    .map(|path| meeting(&self.roadmap, *p, path, reach, radius))
                    .collect()
            })
            .collect();
        let times: Times = meetings
            .iter()
            .map(|row| row.iter().map(|m| m.map_or(horizon, |(k, _)| k)).collect())
            .collect();
        let tries = free.len().checked_pow(times.len() as u32);
        let owner = if tries.is_some_and(|t| t <= EXHAUSTIVE) {
            exhaustive(&times, &free)
        } else {
            auction(&times, &free)
        };
        for (i, a) in actions.iter_mut().enumerate() {
            let j = owner[i];
            // Where the evader is met, or, out of reach, where it will end.
            let aim = meetings[i][j].map_or_else(
                || *paths[j].last().unwrap_or(&state.evaders()[j]),
                |(_, e)| e,
            );
            *a = self.roadmap.heading(state.pursuers()[i], aim);
        }
        Ok(())
    }
}
