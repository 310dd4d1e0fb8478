//! Reference rows: what is possible in a cell, so a method can be read as the
//! fraction of the gap between greedy pursuit and the possible that it closes.
//!
//! - Against nonlinear evaders, whose path ignores the pursuers, [`Oracle`]
//!   gives a lower bound on the capture step of a trial: no team of pursuers,
//!   however coordinated, captures every evader earlier.
//! - Against greedy evaders, [`Planner`] is a receding-horizon planner that
//!   knows the evaders' rule and searches pursuer plans by playing the real
//!   game forward: an empirical reference (a good team), not a bound.

use super::roadmap::Roadmap;
use crate::sim::rollout::Pilot;
use anyhow::{Context, Result, bail, ensure};
use corral_core::{
    EvaderKind, EvaderStrategy, Evaders, GreedyEscape, GreedyPursuit, MAX_PURSUERS, Scenario,
    ScenarioParams, State, Vec2, step,
};

/// Slack added to the capture radius in the bound, so that rounding in the
/// f32 game (a command of length 1 + ulp, a clamp) cannot make it too high.
const BOUND_SLACK: f32 = 1e-4;

/// Start positions and where each evader will be while free.
#[derive(Clone, Debug, PartialEq)]
pub struct Paths {
    /// Pursuer start positions.
    pub pursuers: Vec<Vec2>,
    /// `evaders[j][t]`: evader `j` after `t` steps, for `t` in `0..=step_limit`.
    pub evaders: Vec<Vec<Vec2>>,
}

/// The oracle lower bound for scenarios whose evaders ignore the pursuers.
///
/// The free path of each evader is found by playing the evaders alone: the
/// same scenario with a capture radius too small to capture anything (the
/// path does not read the radius), pursuers standing still. The bound then
/// asks, for every assignment of evaders to the pursuer that captures them,
/// when the last capture could happen at the earliest (see [`lower_bound`]).
/// Obstacles are ignored by the pursuers' reach (a straight line may cross
/// one), which only makes the reach larger and keeps the bound a bound.
#[derive(Clone, Debug)]
pub struct Oracle {
    real: ScenarioParams,
    ghost: Scenario,
}

impl Oracle {
    /// An oracle for `scenario`; fails unless its evaders are nonlinear.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        let real = *scenario.params();
        ensure!(
            real.evader == EvaderKind::Nonlinear,
            "the oracle bound needs evaders whose path ignores the pursuers (nonlinear)"
        );
        Ok(Self {
            real,
            ghost: evaders_only(scenario)?,
        })
    }

    /// The free paths from `start` (a step-0 state of the scenario) with
    /// evaders moved by `evaders`, already reset for this episode.
    pub fn paths(&self, start: &State, evaders: &Evaders) -> Result<Paths> {
        ensure!(start.step() == 0, "the oracle needs a state at step 0");
        let mut strategy = evaders.clone();
        let mut state = State::from_positions(&self.ghost, start.pursuers(), start.evaders())
            .context("copying the start into the evaders-only game")?;
        let mut paths: Vec<Vec<Vec2>> = state.evaders().iter().map(|e| vec![*e]).collect();
        let still = vec![Vec2::ZERO; start.pursuers().len()];
        while !state.done() {
            let info = step(&self.ghost, &mut state, &mut strategy, &still)?;
            if info.captured_now != 0 {
                bail!("an evader met a standing pursuer exactly; its free path is unknown");
            }
            for (path, e) in paths.iter_mut().zip(state.evaders()) {
                path.push(*e);
            }
        }
        Ok(Paths {
            pursuers: start.pursuers().to_vec(),
            evaders: paths,
        })
    }

    /// The bound for the episode the scenario plays on `seed`: `None` when
    /// no team could capture every evader within the step limit.
    pub fn bound(&self, scenario: &Scenario, seed: u64) -> Result<Option<usize>> {
        let mut evaders = Evaders::for_scenario(scenario);
        let start = State::reset(scenario, &mut evaders, seed)?;
        self.bound_from(&start, &evaders)
    }

    /// The bound for an episode starting at `start` (see [`Oracle::paths`]).
    pub fn bound_from(&self, start: &State, evaders: &Evaders) -> Result<Option<usize>> {
        let paths = self.paths(start, evaders)?;
        Ok(lower_bound(
            &paths,
            self.real.pursuer_speed * self.real.dt,
            self.real.capture_radius,
            self.real.step_limit,
        ))
    }
}

/// `scenario` with a capture radius too small to capture anything (its
/// square is zero in f32: a capture needs an exact meeting), for playing
/// the evaders' free paths (which do not read the radius) forward.
pub(crate) fn evaders_only(scenario: &Scenario) -> Result<Scenario> {
    let params = ScenarioParams {
        capture_radius: 1e-30,
        ..*scenario.params()
    };
    Scenario::new(&params, scenario.obstacles())
        .map_err(|e| anyhow::anyhow!("building the evaders-only game: {e}"))
}

/// The earliest step at which every evader could be captured, or `None` if
/// not within `step_limit`.
///
/// A pursuer moves at most `pursuer_step` a step, so after `t` steps it is
/// within `t * pursuer_step` of its start; it captures evader `j` at step `t`
/// only if `|E_j(t) - P| <= t * pursuer_step + r`. A pursuer that captures
/// `j` at `t1` and then `k` at `t2 >= t1` was within `r` of `E_j(t1)`, so
/// also `|E_k(t2) - E_j(t1)| <= (t2 - t1) * pursuer_step + 2r`. Only these
/// necessary conditions are asked, minimised over every assignment of
/// evaders to pursuers and every capture order, so no real team does better.
#[must_use]
pub fn lower_bound(
    paths: &Paths,
    pursuer_step: f32,
    capture_radius: f32,
    step_limit: usize,
) -> Option<usize> {
    let m = paths.evaders.len();
    if m == 0 || paths.pursuers.is_empty() {
        return None;
    }
    let r = capture_radius + BOUND_SLACK;
    let mut owner = vec![0usize; m];
    let mut best = None;
    assign(paths, pursuer_step, r, step_limit, &mut owner, 0, &mut best);
    best
}

/// Tries every owner for evader `j` onwards, keeping the best completion.
fn assign(
    paths: &Paths,
    ds: f32,
    r: f32,
    limit: usize,
    owner: &mut [usize],
    j: usize,
    best: &mut Option<usize>,
) {
    if j == owner.len() {
        let mut worst = 0;
        for (i, p) in paths.pursuers.iter().enumerate() {
            let served: Vec<usize> = (0..owner.len()).filter(|k| owner[*k] == i).collect();
            if served.is_empty() {
                continue;
            }
            match chain_completion(paths, *p, &served, ds, r, limit) {
                Some(t) => worst = worst.max(t),
                None => return,
            }
        }
        if best.is_none_or(|b| worst < b) {
            *best = Some(worst);
        }
        return;
    }
    for i in 0..paths.pursuers.len() {
        owner[j] = i;
        assign(paths, ds, r, limit, owner, j + 1, best);
    }
}

/// Earliest step at which a pursuer starting at `p` could have captured all
/// of `served`, over every capture order.
fn chain_completion(
    paths: &Paths,
    p: Vec2,
    served: &[usize],
    ds: f32,
    r: f32,
    limit: usize,
) -> Option<usize> {
    let mut order = served.to_vec();
    let mut best = None;
    permutations(&mut order, 0, &mut |seq| {
        if let Some(t) = sequence_completion(paths, p, seq, ds, r, limit)
            && best.is_none_or(|b| t < b)
        {
            best = Some(t);
        }
    });
    best
}

fn permutations(v: &mut [usize], k: usize, f: &mut dyn FnMut(&[usize])) {
    if k == v.len() {
        f(v);
        return;
    }
    for i in k..v.len() {
        v.swap(k, i);
        permutations(v, k + 1, f);
        v.swap(k, i);
    }
}

/// Earliest last capture when one pursuer takes `seq` in this order: a
/// dynamic programme over the step of each capture.
fn sequence_completion(
    paths: &Paths,
    p: Vec2,
    seq: &[usize],
    ds: f32,
    r: f32,
    limit: usize,
) -> Option<usize> {
    let reach = |j: usize, t: usize| (paths.evaders[j][t] - p).length() <= t as f32 * ds + r;
    // feasible[t]: the captures so far can end with this one at step t.
    let mut feasible: Vec<bool> = (0..=limit).map(|t| t > 0 && reach(seq[0], t)).collect();
    for w in seq.windows(2) {
        let (prev, next) = (w[0], w[1]);
        feasible = (0..=limit)
            .map(|t2| {
                t2 > 0
                    && reach(next, t2)
                    && (1..=t2).any(|t1| {
                        feasible[t1]
                            && (paths.evaders[next][t2] - paths.evaders[prev][t1]).length()
                                <= (t2 - t1) as f32 * ds + 2.0 * r
                    })
            })
            .collect();
    }
    feasible.iter().position(|f| *f)
}

/// The oracle bound over many trials.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundSummary {
    /// Trials examined (seeds `seed..seed + trials`).
    pub trials: usize,
    /// Trials in which every evader could be captured within the step limit.
    pub capturable: usize,
    /// Mean bound over the capturable trials (NaN when there are none).
    pub mean_steps: f64,
    /// Seed of the first trial.
    pub seed: u64,
}

/// The oracle bound for the episode `scenario` plays on `seed`.
pub fn oracle_bound(scenario: &Scenario, seed: u64) -> Result<Option<usize>> {
    Oracle::new(scenario)?.bound(scenario, seed)
}

/// The oracle bound on the seeds `seed..seed + trials` (evaluation starts
/// at [`crate::sim::eval::EVAL_SEED`]), summarised.
pub fn oracle_summary(scenario: &Scenario, trials: usize, seed: u64) -> Result<BoundSummary> {
    let oracle = Oracle::new(scenario)?;
    let mut bounds = Vec::with_capacity(trials);
    for k in 0..trials as u64 {
        if let Some(b) = oracle.bound(scenario, seed + k)? {
            bounds.push(b as f64);
        }
    }
    Ok(BoundSummary {
        trials,
        capturable: bounds.len(),
        mean_steps: if bounds.is_empty() {
            f64::NAN
        } else {
            bounds.iter().sum::<f64>() / bounds.len() as f64
        },
        seed,
    })
}

/// Whom a plan's pursuer steers by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Aim {
    /// The nearest free evader, re-chosen every step.
    Nearest,
    /// This evader while free, then the nearest free one.
    Evader(usize),
}

/// One pursuer's part of a plan: a closed-loop rule, so the same plan can
/// be held over the whole horizon and replayed from the next state.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rule {
    aim: Aim,
    /// Steer at the interception point of the evader's coming escape
    /// instead of at the evader itself.
    lead: bool,
    /// Cosine and sine of the heading offset from that direction.
    turn: Vec2,
}

/// Heading offsets tried, in degrees (0 first: it is greedy pursuit).
const TURNS_DEG: [f32; 7] = [0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0];

/// A receding-horizon planner for greedy evaders that knows their rule.
///
/// Every step it searches team plans, each pursuer holding one rule (aim at
/// the nearest or at a given evader; at it, at the interception point of its
/// coming escape, or turned by ±30/60/90 degrees to flank; "at" along the
/// shortest path round the obstacles, [`Roadmap`]),
/// plays each plan forward in the real game for up to `horizon` steps and
/// keeps the plan that captures every evader soonest; plans that do not
/// capture within the horizon are ranked by an estimate of the steps still
/// needed from the nearest-pursuer distances. The search is coordinate
/// descent from greedy pursuit: each pursuer in turn takes its best rule
/// with the others fixed, for `passes` rounds. The first step of the best
/// plan is flown. Deterministic; stateless between calls; made for one
/// scenario's obstacles.
#[derive(Clone, Debug)]
pub struct Planner {
    /// Steps each plan is played forward.
    pub horizon: usize,
    /// Rounds of coordinate descent over the pursuers.
    pub passes: usize,
    /// Search only whom each pursuer chases, each flying greedy pursuit's
    /// command at its target (no lead, no flanking turn): what a policy that
    /// learns only the split of the team over that command could reach.
    pub targets_only: bool,
    roadmap: Roadmap,
}

impl Planner {
    /// The planner of `scenario`, horizon 20 and 2 passes: on 200
    /// ring-placement trials at ratio 0.7, horizons 15 to 25 captured
    /// soonest (10 was worse in 3v1; 40 and 50 about 0.3 steps worse and
    /// slower), and more passes changed nothing.
    #[must_use]
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            horizon: 20,
            passes: 2,
            targets_only: false,
            roadmap: Roadmap::new(scenario),
        }
    }
}

/// The point where a pursuer at `p`, at `speed` a step, meets a point
/// starting at `e` and moving by `v` a step in the open; `e` itself when it
/// cannot be met.
fn intercept(p: Vec2, e: Vec2, v: Vec2, speed: f32) -> Vec2 {
    // |w + v t| = speed t, with w = e - p: a t^2 + 2 b t + c = 0.
    let w = e - p;
    let a = v.length_squared() - speed * speed;
    let b = w.dot(v);
    let c = w.length_squared();
    let disc = b * b - a * c;
    let t = if a.abs() < 1e-12 {
        (b < 0.0).then(|| -c / (2.0 * b))
    } else if disc >= 0.0 {
        let s = disc.sqrt();
        [(-b - s) / a, (-b + s) / a]
            .into_iter()
            .filter(|t| *t > 0.0)
            .reduce(f32::min)
    } else {
        None
    };
    t.map_or(e, |t| e + v * t)
}

impl Rule {
    /// The evader pursuer `i` steers by under this rule, if any is free.
    fn target(&self, scenario: &Scenario, state: &State, i: usize) -> Option<usize> {
        match self.aim {
            Aim::Evader(j) if !state.captured()[j] => Some(j),
            _ => GreedyPursuit::default().target(scenario, state, i),
        }
    }

    fn command(&self, scenario: &Scenario, roadmap: &Roadmap, state: &State, i: usize) -> Vec2 {
        let p = state.pursuers()[i];
        let Some(j) = self.target(scenario, state, i) else {
            return Vec2::ZERO;
        };
        let e = state.evaders()[j];
        let aim = if self.lead {
            let escape = GreedyEscape.command(scenario, state, j) * scenario.evader_step();
            intercept(p, e, escape, scenario.pursuer_step())
        } else {
            e
        };
        self.turn.rotate(roadmap.heading(p, aim))
    }
}

impl Planner {
    /// The candidate rules of one pursuer.
    fn rules(&self, m: usize) -> Vec<Rule> {
        let aims =
            std::iter::once(Aim::Nearest).chain((0..if m > 1 { m } else { 0 }).map(Aim::Evader));
        let turns = if self.targets_only {
            &TURNS_DEG[..1]
        } else {
            &TURNS_DEG[..]
        };
        let mut out = Vec::new();
        for aim in aims {
            for (k, deg) in turns.iter().enumerate() {
                let turn = Vec2::from_angle(deg.to_radians());
                out.push(Rule {
                    aim,
                    lead: false,
                    turn,
                });
                if k == 0 && !self.targets_only {
                    out.push(Rule {
                        aim,
                        lead: true,
                        turn,
                    });
                }
            }
        }
        out
    }

    /// Plays `plan` forward from `state`; the cost is the step at which the
    /// last evader is (or, past the horizon, is estimated to be) captured.
    /// Stops early once the plan cannot beat `bound`.
    fn cost(&self, scenario: &Scenario, state: &State, plan: &[Rule], bound: f32) -> Result<f32> {
        let n = plan.len();
        let mut sim = state.clone();
        let mut actions = [Vec2::ZERO; MAX_PURSUERS];
        let end = state.step() + self.horizon;
        while !sim.done() && sim.step() < end {
            if sim.step() as f32 >= bound {
                return Ok(f32::INFINITY);
            }
            for (i, rule) in plan.iter().enumerate() {
                actions[i] = rule.command(scenario, &self.roadmap, &sim, i);
            }
            step(scenario, &mut sim, &mut GreedyEscape, &actions[..n])?;
        }
        let t = sim.step() as f32;
        if sim.success() {
            return Ok(t);
        }
        // Not captured: the free evaders' nearest-pursuer gaps, closed at
        // the pursuers' advantage in speed (or a quarter of their speed when
        // the evaders are about as fast), plus a small share of their sum to
        // rank plans that leave the same worst gap.
        let closing =
            (scenario.pursuer_step() - scenario.evader_step()).max(0.25 * scenario.pursuer_step());
        let r = scenario.capture_radius();
        let (mut worst, mut sum) = (0.0f32, 0.0f32);
        for (j, e) in sim.evaders().iter().enumerate() {
            if sim.captured()[j] {
                continue;
            }
            let d = sim
                .pursuers()
                .iter()
                .map(|p| self.roadmap.route(*p, *e).length)
                .fold(f32::INFINITY, f32::min);
            let togo = (d - r).max(0.0) / closing;
            worst = worst.max(togo);
            sum += togo;
        }
        // Unfinished plans always rank after finished ones at the same step.
        Ok(t + 1.0 + worst + 0.01 * sum)
    }
}

impl Planner {
    /// The evader each pursuer chases in the plan found for `state` (`None`
    /// once every evader is captured), into one slot per pursuer.
    pub fn targets(
        &self,
        scenario: &Scenario,
        state: &State,
        targets: &mut [Option<usize>],
    ) -> Result<()> {
        ensure!(
            targets.len() == scenario.pursuers(),
            "the planner needs one target slot per pursuer"
        );
        let plan = self.plan(scenario, state)?;
        for (i, (t, rule)) in targets.iter_mut().zip(&plan).enumerate() {
            *t = rule.target(scenario, state, i);
        }
        Ok(())
    }

    /// The best team plan from `state` (see [`Planner`]), a rule per pursuer.
    fn plan(&self, scenario: &Scenario, state: &State) -> Result<Vec<Rule>> {
        ensure!(
            scenario.params().evader == EvaderKind::Greedy,
            "the planner models greedy evaders; this scenario's evaders are not greedy"
        );
        let n = scenario.pursuers();
        ensure!(
            state.fits(scenario),
            "the planner needs a state of this scenario"
        );
        ensure!(
            self.roadmap.fits(scenario),
            "the planner was made for another arena or other obstacles"
        );
        ensure!(
            self.horizon > 0,
            "the planner needs a horizon of at least one step"
        );
        let rules = self.rules(scenario.evaders());
        let mut plan = vec![rules[0]; n];
        let mut best = self.cost(scenario, state, &plan, f32::INFINITY)?;
        for _ in 0..self.passes {
            let mut improved = false;
            for i in 0..n {
                let current = plan[i];
                for rule in &rules {
                    if *rule == current {
                        continue;
                    }
                    let keep = plan[i];
                    plan[i] = *rule;
                    let c = self.cost(scenario, state, &plan, best)?;
                    if c < best {
                        best = c;
                        improved = true;
                    } else {
                        plan[i] = keep;
                    }
                }
            }
            if !improved {
                break;
            }
        }
        Ok(plan)
    }
}

impl Pilot for Planner {
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()> {
        ensure!(
            actions.len() == scenario.pursuers(),
            "the planner needs one action slot per pursuer"
        );
        let plan = self.plan(scenario, state)?;
        for (i, a) in actions.iter_mut().enumerate() {
            *a = plan[i].command(scenario, &self.roadmap, state, i);
        }
        Ok(())
    }
}
