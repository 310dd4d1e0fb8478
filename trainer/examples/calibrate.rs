//! Calibration study for the experiment tables: greedy pursuit against the
//! reference rows (oracle bound for nonlinear evaders, planner for greedy
//! ones) and AAPC + APF, over speed ratios and start placements, printed as
//! Markdown.
//!
//! `cargo run --release -p corral-trainer --example calibrate -- [--trials N]
//! [--threads T] [--ratios 0.7,0.8] [--placements uniform,ring] [--cells all|open|obstacles]
//! [--layout preset|bars|pockets|corridors] [--no-planner] [--horizon H]
//! [--passes K] [--targets-only]`
//!
//! Placements: `uniform` is `ScenarioParams::new`'s (uniform over the arena);
//! `ring` is the presets' `Placement::Ring` (evaders in the central 0.6 x 0.6
//! square, pursuers within 0.2 of the walls, every agent 0.2 from the others).
//!
//! What it showed (1000 trials a cell): keeping the speed ratio at 0.7 and
//! starting `ring` roughly doubles the gap between greedy pursuit and the
//! reference row in 3v1 against uniform starts, while greedy pursuit still
//! captures in 96-100% of trials; higher ratios widen the gap further but
//! cost greedy pursuit its success rate (86.7% in 4v2 greedy at 0.9) and
//! make the Apollonius disks huge (unbounded at 1). Among the layouts, only
//! `corridors` brings greedy pursuit near the paper's obstacle row (about
//! 40% against greedy evaders); the pursuers' sliding contact keeps it
//! above 80% among scattered shapes.

use anyhow::{Context, Result, bail};
use corral_core::{
    EvaderKind, Evaders, GreedyPursuit, MAX_PURSUERS, Obstacle, Scenario, ScenarioParams, State,
    Vec2, step,
};
use corral_trainer::baselines::aapc::Aapc;
use corral_trainer::baselines::reference::{Oracle, Planner};
use corral_trainer::sim::eval::EVAL_SEED;
use corral_trainer::sim::rollout::Pilot;
use std::time::Instant;

/// Greedy pursuit (eq. 9) as a pilot, so every method runs through one loop.
struct Greedy;

impl Pilot for Greedy {
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()> {
        Ok(GreedyPursuit::default().act(scenario, state, actions)?)
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Placement {
    Uniform,
    Ring,
}

impl Placement {
    fn name(self) -> &'static str {
        match self {
            Self::Uniform => "uniform",
            Self::Ring => "ring",
        }
    }
}

/// One table row's game.
#[derive(Clone, Copy)]
struct Cell {
    name: &'static str,
    pursuers: usize,
    evaders: usize,
    kind: EvaderKind,
    obstacles: bool,
}

const CELLS: [Cell; 6] = [
    Cell {
        name: "3v1 nonlinear",
        pursuers: 3,
        evaders: 1,
        kind: EvaderKind::Nonlinear,
        obstacles: false,
    },
    Cell {
        name: "3v1 greedy",
        pursuers: 3,
        evaders: 1,
        kind: EvaderKind::Greedy,
        obstacles: false,
    },
    Cell {
        name: "4v2 nonlinear",
        pursuers: 4,
        evaders: 2,
        kind: EvaderKind::Nonlinear,
        obstacles: false,
    },
    Cell {
        name: "4v2 greedy",
        pursuers: 4,
        evaders: 2,
        kind: EvaderKind::Greedy,
        obstacles: false,
    },
    Cell {
        name: "4v2 obstacles nonlinear",
        pursuers: 4,
        evaders: 2,
        kind: EvaderKind::Nonlinear,
        obstacles: true,
    },
    Cell {
        name: "4v2 obstacles greedy",
        pursuers: 4,
        evaders: 2,
        kind: EvaderKind::Greedy,
        obstacles: true,
    },
];

/// Obstacle layouts: `preset` is the `4v2-obstacles` preset's four shapes;
/// `bars` is four thin walls in a pinwheel round the centre, which a
/// pursuer flying straight at an evader behind one presses into head-on;
/// `pockets` is four L-shaped walls whose inside corners face the centre,
/// hiding the arena's corners behind a concave trap; `corridors` is three
/// walls across the arena, open 0.2 at both ends, making four corridors.
fn obstacles(layout: &str) -> Result<Vec<Obstacle>> {
    let poly =
        |v: &[[f32; 2]]| Obstacle::polygon(&v.iter().map(|p| Vec2::from(*p)).collect::<Vec<_>>());
    let rect = |x0: f32, y0: f32, x1: f32, y1: f32| poly(&[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
    Ok(match layout {
        "preset" => vec![
            Obstacle::circle(Vec2::new(-0.4, 0.35), 0.22)?,
            Obstacle::circle(Vec2::new(0.45, -0.4), 0.18)?,
            poly(&[[0.2, 0.3], [0.6, 0.3], [0.6, 0.45], [0.2, 0.45]])?,
            poly(&[[-0.6, -0.7], [-0.3, -0.5], [-0.55, -0.3]])?,
        ],
        "bars" => vec![
            rect(-0.75, 0.35, -0.05, 0.43)?,
            rect(0.05, -0.43, 0.75, -0.35)?,
            rect(0.35, 0.05, 0.43, 0.75)?,
            rect(-0.43, -0.75, -0.35, -0.05)?,
        ],
        "pockets" => {
            let mut v = Vec::new();
            for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                let r = |x0: f32, y0: f32, x1: f32, y1: f32| {
                    rect(
                        (sx * x0).min(sx * x1),
                        (sy * y0).min(sy * y1),
                        (sx * x0).max(sx * x1),
                        (sy * y0).max(sy * y1),
                    )
                };
                v.push(r(0.25, 0.62, 0.70, 0.70)?);
                v.push(r(0.62, 0.25, 0.70, 0.70)?);
            }
            v
        }
        "corridors" => vec![
            rect(-0.8, 0.46, 0.8, 0.54)?,
            rect(-0.8, -0.04, 0.8, 0.04)?,
            rect(-0.8, -0.54, 0.8, -0.46)?,
        ],
        other => bail!("unknown --layout `{other}`: use preset, bars, pockets or corridors"),
    })
}

/// A start state and the evaders' strategy reset for it.
fn start(scenario: &Scenario, seed: u64) -> Result<(State, Evaders)> {
    let mut evaders = Evaders::for_scenario(scenario);
    let state = State::reset(scenario, &mut evaders, seed)?;
    Ok((state, evaders))
}

/// One game: (success, steps, pursuer-steps touching an obstacle).
fn play(
    scenario: &Scenario,
    start: &State,
    evaders: &Evaders,
    pilot: &dyn Pilot,
) -> Result<(bool, usize, usize)> {
    let n = scenario.pursuers();
    let mut state = start.clone();
    let mut strategy = evaders.clone();
    let mut actions = [Vec2::ZERO; MAX_PURSUERS];
    let mut touches = 0;
    while !state.done() {
        pilot.act(scenario, &state, &mut actions[..n])?;
        let info = step(scenario, &mut state, &mut strategy, &actions[..n])?;
        touches += info.pursuer_obstacle.count_ones() as usize;
    }
    Ok((state.success(), state.step(), touches))
}

/// Every trial's capture step (`None`: not captured), pursuer-steps
/// touching an obstacle, and seconds taken.
#[derive(Clone, Default)]
struct Row {
    steps: Vec<Option<usize>>,
    touches: usize,
    seconds: f64,
}

impl Row {
    fn success_pct(&self) -> f64 {
        100.0 * self.steps.iter().flatten().count() as f64 / self.steps.len().max(1) as f64
    }

    /// Mean steps of the successful trials, as the paper reports.
    fn mean(&self) -> f64 {
        let ok: Vec<f64> = self.steps.iter().flatten().map(|s| *s as f64).collect();
        ok.iter().sum::<f64>() / ok.len().max(1) as f64
    }

    fn touches_per_trial(&self) -> f64 {
        self.touches as f64 / self.steps.len().max(1) as f64
    }
}

/// Over the trials both captured: the share of greedy's steps the
/// reference saves; and the trials greedy captured but the reference did not.
fn paired(greedy: &Row, reference: &Row) -> (f64, usize) {
    let (mut g, mut r, mut lost) = (0usize, 0usize, 0);
    for (a, b) in greedy.steps.iter().zip(&reference.steps) {
        match (a, b) {
            (Some(a), Some(b)) => {
                g += a;
                r += b;
            }
            (Some(_), None) => lost += 1,
            _ => {}
        }
    }
    (100.0 * (g as f64 - r as f64) / g.max(1) as f64, lost)
}

/// Plays (or bounds) one trial from a start: its capture step, if any, and
/// its pursuer-steps touching an obstacle.
type Method<'a> = dyn Fn(&State, &Evaders) -> Result<(Option<usize>, usize)> + Sync + 'a;

fn run(scenario: &Scenario, trials: usize, threads: usize, method: &Method<'_>) -> Result<Row> {
    let t0 = Instant::now();
    let chunk = trials.div_ceil(threads);
    let parts: Vec<Result<Row>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    let mut row = Row::default();
                    for k in t * chunk..((t + 1) * chunk).min(trials) {
                        let (state, evaders) = start(scenario, EVAL_SEED + k as u64)?;
                        let (steps, touches) = method(&state, &evaders)?;
                        row.steps.push(steps);
                        row.touches += touches;
                    }
                    Ok(row)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a calibration thread panicked"))
            .collect()
    });
    let mut total = Row::default();
    for p in parts {
        let p = p?;
        total.steps.extend(p.steps);
        total.touches += p.touches;
    }
    total.seconds = t0.elapsed().as_secs_f64();
    Ok(total)
}

fn pilot_method(
    scenario: &Scenario,
    pilot: &dyn Pilot,
) -> impl Fn(&State, &Evaders) -> Result<(Option<usize>, usize)> + Sync {
    move |s, e| {
        let (ok, steps, touches) = play(scenario, s, e, pilot)?;
        Ok((ok.then_some(steps), touches))
    }
}

fn arg<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(String::as_str)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let trials: usize = arg(&args, "--trials")
        .unwrap_or("1000")
        .parse()
        .context("--trials")?;
    let threads: usize = arg(&args, "--threads")
        .unwrap_or("1")
        .parse()
        .context("--threads")?;
    let ratios: Vec<f32> = arg(&args, "--ratios")
        .unwrap_or("0.7,0.8,0.9,0.95,1.0")
        .split(',')
        .map(|r| r.parse().context("--ratios"))
        .collect::<Result<_>>()?;
    let placements: Vec<Placement> = arg(&args, "--placements")
        .unwrap_or("uniform,ring")
        .split(',')
        .map(|p| match p {
            "uniform" => Ok(Placement::Uniform),
            "ring" => Ok(Placement::Ring),
            other => bail!("unknown placement `{other}`: use uniform or ring"),
        })
        .collect::<Result<_>>()?;
    let cells: Vec<Cell> = match arg(&args, "--cells").unwrap_or("all") {
        "all" => CELLS.to_vec(),
        "open" => CELLS[..4].to_vec(),
        "obstacles" => CELLS[4..].to_vec(),
        other => bail!("unknown --cells `{other}`: use all, open or obstacles"),
    };
    let skip_planner = args.iter().any(|a| a == "--no-planner");
    if trials == 0 || threads == 0 {
        bail!("--trials and --threads must be positive");
    }
    println!(
        "{trials} trials per cell, seeds from EVAL_SEED; pursuer step 0.05, capture 0.1, 50 steps.\n\n\
         gap: (greedy - reference) / greedy mean steps, each over its own successes; paired gap: \
         the same over the trials both captured; greedy-only captures: trials greedy captured \
         and the reference did not (never for the oracle).\n"
    );
    println!(
        "| ratio | placement | cell | greedy success | greedy steps | reference | ref success | ref steps | gap | paired gap | greedy-only captures | AAPC success | AAPC steps | obstacle touches/trial greedy / AAPC | ref s/1000 trials |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let layout = obstacles(arg(&args, "--layout").unwrap_or("preset"))?;
    for &ratio in &ratios {
        for &placement in &placements {
            for cell in &cells {
                let base = ScenarioParams::new(cell.pursuers, cell.evaders, cell.kind);
                let params = match placement {
                    Placement::Uniform => ScenarioParams {
                        evader_speed: 0.5 * ratio,
                        ..base
                    },
                    // The presets' calibrated starts.
                    Placement::Ring => ScenarioParams {
                        evader_speed: 0.5 * ratio,
                        min_separation: 0.2,
                        placement: corral_core::Placement::Ring {
                            evader_half_width: 0.3,
                            pursuer_band: 0.2,
                        },
                        ..base
                    },
                };
                let scenario = Scenario::new(&params, if cell.obstacles { &layout } else { &[] })
                    .map_err(|e| anyhow::anyhow!("{}: {e}", cell.name))?;
                let greedy = run(
                    &scenario,
                    trials,
                    threads,
                    &pilot_method(&scenario, &Greedy),
                )?;
                let (ref_name, reference) = match cell.kind {
                    EvaderKind::Nonlinear => {
                        let oracle = Oracle::new(&scenario)?;
                        let bound = move |s: &State, e: &Evaders| Ok((oracle.bound_from(s, e)?, 0));
                        ("oracle", run(&scenario, trials, threads, &bound)?)
                    }
                    EvaderKind::Greedy if skip_planner => ("planner", Row::default()),
                    EvaderKind::Greedy => {
                        let mut planner = Planner::new(&scenario);
                        if let Some(h) = arg(&args, "--horizon") {
                            planner.horizon = h.parse().context("--horizon")?;
                        }
                        if let Some(p) = arg(&args, "--passes") {
                            planner.passes = p.parse().context("--passes")?;
                        }
                        planner.targets_only = args.iter().any(|a| a == "--targets-only");
                        let m = pilot_method(&scenario, &planner);
                        ("planner", run(&scenario, trials, threads, &m)?)
                    }
                };
                let aapc = if cell.obstacles {
                    Some(run(
                        &scenario,
                        trials,
                        threads,
                        &pilot_method(&scenario, &Aapc::default()),
                    )?)
                } else {
                    None
                };
                let gap = 100.0 * (greedy.mean() - reference.mean()) / greedy.mean();
                let (paired_gap, lost) = paired(&greedy, &reference);
                let (a_s, a_m, a_t) = aapc.map_or(("-".into(), "-".into(), "-".into()), |a| {
                    (
                        format!("{:.1}%", a.success_pct()),
                        format!("{:.2}", a.mean()),
                        format!("{:.2}", a.touches_per_trial()),
                    )
                });
                println!(
                    "| {ratio} | {} | {} | {:.1}% | {:.2} | {ref_name} | {:.1}% | {:.2} | {gap:.1}% | {paired_gap:.1}% | {lost} | {a_s} | {a_m} | {:.2} / {a_t} | {:.1} |",
                    placement.name(),
                    cell.name,
                    greedy.success_pct(),
                    greedy.mean(),
                    reference.success_pct(),
                    reference.mean(),
                    greedy.touches_per_trial(),
                    reference.seconds * 1000.0 / trials as f64,
                );
            }
        }
    }
    Ok(())
}
