//! The incentive test, step 3 of the offline review: does catching pay
//! more than hovering? The real game is played by scripts whose pursuers
//! never capture (holding an even ring just outside the capture radius,
//! circling evenly further out, spreading evenly where they stand without
//! closing in, shadowing the evader just outside capture, standing still). Once a script hovers (its pursuers stand where it
//! puts them), and twice more later, what the program pays for going on
//! with the script to the step limit is compared with what it pays for
//! switching to greedy pursuit there, to capture, at the learner's
//! discount. A program under which going on pays more teaches pursuers to
//! hover, whatever else it gets right.
//!
//! Branching from the hover (rather than comparing whole games from the
//! start) is what lets a pure closing reward pass: it pays each pursuer for
//! its own approach, so a ring that brings every pursuer close earns a
//! little more over a whole game than a capture that ends the game with
//! only one of them there (measured: 3.68 against 3.20), yet from the ring,
//! closing in still pays.

use crate::run_dir::evolve::{Incentive, ReviewStep, ScriptReturn, StepVerdict};
use corral_core::{Evaders, GreedyPursuit, Scenario, State, StepInfo, Vec2};
use corral_trainer::reward::RewardInput;
use corral_trainer::reward::program::{CheckedProgram, ProgramState};
use std::f32::consts::TAU;

/// Games played per script.
pub const GAMES: usize = 16;
/// Branches after the hover starts, in fifths of the step limit (`still`,
/// which never moves, branches at these steps themselves).
const BRANCHES: [usize; 3] = [0, 1, 2];
/// A pursuer hovers once its distance is within this factor of its script's.
const HOVERING: f32 = 1.25;
/// The ring's radius, in capture radii: just outside capture.
const RING: f32 = 1.5;
/// The circle's radius, in capture radii.
const CIRCLE: f32 = 4.0;
/// The scripts that never capture.
const HOLDS: [&str; 5] = ["ring", "circle", "wide", "shadow", "still"];

/// The team's reward per step of one stretch of a game, per component.
type Stretch = Vec<Vec<f64>>;

/// Discounted sums of a stretch from `from` on, per component.
fn discounted(steps: &[Vec<f64>], from: usize, gamma: f64, names: usize) -> Vec<f64> {
    let mut out = vec![0.0; names];
    let mut d = 1.0;
    for step in &steps[from.min(steps.len())..] {
        for (o, v) in out.iter_mut().zip(step) {
            *o += d * v;
        }
        d *= gamma;
    }
    out
}

/// Plays from `state` with `script` (`capture`: greedy pursuit) until the
/// game ends, calling `at` with the state before each step, and returns
/// the team reward per step. `None` when a non-capturing script captured
/// anyway (an evader ran into a pursuer) or greedy pursuit did not catch
/// every evader.
fn play(
    checked: &CheckedProgram,
    scenario: &Scenario,
    script: &str,
    (mut state, mut evaders): (State, Evaders),
    at: &mut dyn FnMut(&State, &Evaders),
) -> Result<Option<Stretch>, String> {
    let n = scenario.pursuers();
    let names = checked.names().len();
    let mut actions = vec![Vec2::ZERO; n];
    let formation = Formation::of(&state);
    let mut out = Vec::new();
    while !state.done() {
        at(&state, &evaders);
        if script == "capture" {
            GreedyPursuit::default()
                .act(scenario, &state, &mut actions)
                .map_err(|e| e.to_string())?;
        } else {
            hold(scenario, &state, script, &formation, &mut actions);
            if !avoid_capture(scenario, &state, &evaders, &mut actions)? {
                return Ok(None);
            }
        }
        let info: StepInfo = corral_core::step(scenario, &mut state, &mut evaders, &actions)
            .map_err(|e| e.to_string())?;
        let input = RewardInput {
            scenario,
            state: &state,
            info: &info,
            actions: &actions,
        };
        let c = checked
            .program()
            .call(&ProgramState::of(&input))
            .map_err(|e| format!("{e} (the `{script}` script, step {})", state.step()))?;
        out.push(
            (0..names)
                .map(|k| c.values[k * n..(k + 1) * n].iter().sum::<f64>() / n as f64)
                .collect(),
        );
    }
    let caught = state.success();
    Ok(((script == "capture") == caught).then_some(out))
}

/// Who holds which slot in the `ring`: each pursuer's evader (a balanced
/// split, nearest first) and its place around it, fixed at the start so
/// that the formation does not reshuffle as pursuers pass one another.
struct Formation {
    evader: Vec<usize>,
    rank: Vec<usize>,
    size: Vec<usize>,
    /// Each pursuer's distance from its evader at the start (`wide`).
    start: Vec<f32>,
}

impl Formation {
    fn of(state: &State) -> Self {
        let (pursuers, evaders) = (state.pursuers(), state.evaders());
        let (n, m) = (pursuers.len(), evaders.len());
        let room = n.div_ceil(m);
        let mut pairs: Vec<(f32, usize, usize)> = (0..n)
            .flat_map(|i| (0..m).map(move |j| (pursuers[i].distance(evaders[j]), i, j)))
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut evader = vec![usize::MAX; n];
        let mut size = vec![0; m];
        for (_, i, j) in pairs {
            if evader[i] == usize::MAX && size[j] < room {
                evader[i] = j;
                size[j] += 1;
            }
        }
        let mut rank = vec![0; n];
        for (j, e) in evaders.iter().enumerate() {
            let mut group: Vec<usize> = (0..n).filter(|i| evader[*i] == j).collect();
            group.sort_by(|a, b| {
                let angle = |i: usize| (pursuers[i] - *e).to_angle();
                angle(*a).total_cmp(&angle(*b))
            });
            for (r, i) in group.into_iter().enumerate() {
                rank[i] = r;
            }
        }
        let start = (0..n)
            .map(|i| pursuers[i].distance(evaders[evader[i]]))
            .collect();
        Self {
            evader,
            rank,
            size,
            start,
        }
    }
}

/// The non-capturing scripts' commands: each pursuer heads for a point
/// around its evader, never further than it can go in one step: `ring`,
/// its slot of an even formation just outside capture, turned to where the
/// group already stands; `circle`, the same further out; `wide`, the same
/// at the distance it started from (a formation term that ignores distance
/// pays for it from the first steps: plain MAPPO learnt exactly this with
/// the paper's final 3v1 reward, holding about 1 m off); `shadow`, the
/// nearest point just outside capture. Or it stands `still`.
fn hold(scenario: &Scenario, state: &State, script: &str, f: &Formation, actions: &mut [Vec2]) {
    let p = scenario.params();
    let radius = RING * p.capture_radius;
    let reach = p.pursuer_speed * p.dt;
    let (pursuers, evaders) = (state.pursuers(), state.evaders());
    for (i, a) in actions.iter_mut().enumerate() {
        *a = Vec2::ZERO;
        if script == "still" {
            continue;
        }
        let (q, j) = (pursuers[i], f.evader[i]);
        let e = evaders[j];
        let angle = |v: Vec2| (v - e).to_angle();
        let mut target = angle(q);
        let distance = match script {
            "circle" => CIRCLE * p.capture_radius,
            "wide" => f.start[i].max(radius),
            _ => radius,
        };
        if matches!(script, "ring" | "circle" | "wide") {
            // The formation's turn: the circular mean of where each member
            // stands less its slot's offset.
            let k = f.size[j] as f32;
            let offset = |r: usize| TAU * r as f32 / k;
            let turn = (0..pursuers.len())
                .filter(|m| f.evader[*m] == j)
                .map(|m| Vec2::from_angle(angle(pursuers[m]) - offset(f.rank[m])))
                .fold(Vec2::ZERO, |s, v| s + v)
                .to_angle();
            let slot = turn + offset(f.rank[i]);
            let gap = (slot - target + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0;
            target += gap.clamp(-0.5, 0.5);
        }
        let goal = e + Vec2::from_angle(target) * distance;
        *a = ((goal - q) / reach).clamp_length_max(1.0);
    }
}

/// Plays the step on a copy first: a pursuer that would catch an evader
/// turns away from it instead (straight away, then to either side, for a
/// pursuer against a wall). False when one would catch anyway.
fn avoid_capture(
    scenario: &Scenario,
    state: &State,
    evaders: &Evaders,
    actions: &mut [Vec2],
) -> Result<bool, String> {
    let r = scenario.params().capture_radius;
    let mut catching = vec![false; actions.len()];
    for round in 0..4 {
        let (mut s, mut e) = (state.clone(), evaders.clone());
        let info =
            corral_core::step(scenario, &mut s, &mut e, actions).map_err(|e| e.to_string())?;
        if info.captured_now == 0 {
            return Ok(true);
        }
        if round == 3 {
            break;
        }
        for (i, a) in actions.iter_mut().enumerate() {
            catching[i] |= (0..s.evaders().len()).any(|j| {
                StepInfo::has(info.captured_now, j) && s.pursuers()[i].distance(s.evaders()[j]) <= r
            });
            if !catching[i] {
                continue;
            }
            let q = state.pursuers()[i];
            let Some(near) = state
                .evaders()
                .iter()
                .min_by(|x, y| q.distance(**x).total_cmp(&q.distance(**y)))
            else {
                continue;
            };
            let away = (q - *near).normalize_or_zero();
            *a = [away, away.perp(), -away.perp()][round];
        }
    }
    Ok(false)
}

/// Plays every script on the same games, branching at each branch step.
pub fn measure(
    checked: &CheckedProgram,
    scenario: &Scenario,
    gamma: f64,
    seed: u64,
) -> Result<Incentive, String> {
    let names = checked.names();
    let limit = scenario.params().step_limit;
    let later: Vec<usize> = BRANCHES.iter().map(|b| b * limit / 5).collect();
    let mut scripts = Vec::new();
    let mut first_hover = Vec::new();
    for script in HOLDS {
        let (mut hold, mut capture) = (vec![0.0; names.len()], vec![0.0; names.len()]);
        let mut branches = 0;
        for g in 0..GAMES as u64 {
            let mut evaders = Evaders::for_scenario(scenario);
            let state = State::reset(scenario, &mut evaders, seed.wrapping_add(g))
                .map_err(|e| e.to_string())?;
            let mut at = Vec::new();
            // `wide` hovers from the start; `still`, which never moves,
            // branches from a fifth of the game on.
            let mut hover = match script {
                "wide" => Some(0),
                "still" => Some(limit / 5),
                _ => None,
            };
            let mut keep = |s: &State, e: &Evaders| {
                if hover.is_none() && hovers(scenario, s, script) {
                    hover = Some(s.step());
                }
                if hover.is_some_and(|h| later.iter().any(|b| h + b == s.step())) {
                    at.push((s.clone(), e.clone()));
                }
            };
            let Some(held) = play(checked, scenario, script, (state, evaders), &mut keep)? else {
                continue;
            };
            if !matches!(script, "wide" | "still") {
                first_hover.extend(at.first().map(|a| a.0.step()));
            }
            for start in at {
                let from = start.0.step();
                let Some(caught) = play(checked, scenario, "capture", start, &mut |_, _| {})?
                else {
                    continue;
                };
                branches += 1;
                let h = discounted(&held, from, gamma, names.len());
                let c = discounted(&caught, 0, gamma, names.len());
                for k in 0..names.len() {
                    hold[k] += h[k];
                    capture[k] += c[k];
                }
            }
        }
        let per = 1.0 / branches.max(1) as f64;
        scripts.push(ScriptReturn {
            script: script.into(),
            hold: hold.iter().sum::<f64>() * per,
            capture: capture.iter().sum::<f64>() * per,
            components: names
                .iter()
                .zip(hold.iter().zip(&capture))
                .map(|(n, (h, c))| (n.clone(), h * per, c * per))
                .collect(),
            branches,
        });
    }
    first_hover.sort_unstable();
    Ok(Incentive {
        gamma,
        hover_step: first_hover.get(first_hover.len() / 2).copied(),
        scripts,
    })
}

/// Whether every pursuer stands within [`HOVERING`] of the distance
/// `script` holds it at from its nearest free evader.
fn hovers(scenario: &Scenario, state: &State, script: &str) -> bool {
    let r = scenario.params().capture_radius;
    let want = if script == "circle" {
        CIRCLE * r
    } else {
        RING * r
    };
    let free: Vec<Vec2> = state
        .evaders()
        .iter()
        .zip(state.captured())
        .filter(|(_, c)| !**c)
        .map(|(e, _)| *e)
        .collect();
    state.pursuers().iter().all(|p| {
        free.iter()
            .map(|e| p.distance(*e))
            .fold(f32::INFINITY, f32::min)
            <= HOVERING * want
    })
}

/// What each script is, for the reasons.
fn describe(script: &str, scenario: &Scenario) -> String {
    let r = scenario.params().capture_radius;
    match script {
        "ring" => format!("holding an even ring {:.2} from the evaders", RING * r),
        "circle" => format!("circling the evaders evenly at {:.2}", CIRCLE * r),
        "wide" => {
            "spreading evenly around the evaders where the pursuers start, without closing in"
                .into()
        }
        "shadow" => format!("shadowing the evaders at {:.2}", RING * r),
        _ => "standing still".into(),
    }
}

/// Step 3's verdict: fails when going on with a script that never
/// captures pays more than switching to greedy pursuit, blaming the
/// components that pay more for it.
#[must_use]
pub fn verdict(i: &Incentive, scenario: &Scenario) -> StepVerdict {
    let limit = scenario.params().step_limit;
    let how = |s: &ScriptReturn| {
        format!(
            "from the hover and {} and {} steps later, discounted at gamma {:.3}, mean of {} branch points",
            limit / 5,
            2 * limit / 5,
            i.gamma,
            s.branches
        )
    };
    let mut notes = Vec::new();
    let mut blamed: Vec<String> = Vec::new();
    for s in i
        .scripts
        .iter()
        .filter(|s| s.branches > 0 && s.hold > s.capture)
    {
        notes.push(format!(
            "hovering pays more than catching: {} to step {limit} earns {:.2} against {:.2} for switching to greedy pursuit to capture ({}).",
            describe(&s.script, scenario),
            s.hold,
            s.capture,
            how(s)
        ));
        let mut gains: Vec<&(String, f64, f64)> =
            s.components.iter().filter(|(_, h, c)| h > c).collect();
        gains.sort_by(|a, b| (b.1 - b.2).total_cmp(&(a.1 - a.2)));
        let said: Vec<String> = gains
            .iter()
            .map(|(name, h, c)| format!("`{name}` pays {h:.2} for it against {c:.2}"))
            .collect();
        notes.push(format!("{}.", said.join("; ")));
        for (name, _, _) in gains {
            if !blamed.contains(name) {
                blamed.push(name.clone());
            }
        }
    }
    let passed = notes.is_empty();
    if passed {
        let tested: Vec<String> = i
            .scripts
            .iter()
            .filter(|s| s.branches > 0)
            .map(|s| {
                format!(
                    "{} {:.2} against {:.2}",
                    describe(&s.script, scenario),
                    s.hold,
                    s.capture
                )
            })
            .collect();
        notes.push(if tested.is_empty() {
            format!("not tested: in {GAMES} games no script hovered with greedy pursuit then catching every evader")
        } else {
            format!(
                "catching pays more than hovering: {} (going on against switching to greedy pursuit, gamma {:.3}).",
                tested.join("; "),
                i.gamma
            )
        });
    }
    StepVerdict {
        step: ReviewStep::Task,
        passed,
        notes,
        blamed,
    }
}
