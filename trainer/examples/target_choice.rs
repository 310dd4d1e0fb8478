//! Probe: a target-choice student, the alternative issue 37 compares
//! `--init teacher` with. The student decides only the split of the team:
//! which evader each pursuer chases (a softmax over the evaders, captured
//! ones masked), and flies greedy pursuit's command at it, along the core's
//! route round any obstacle. It is distilled by DAgger, as `--init teacher`
//! is, from the planner restricted to the same choice (`targets_only`),
//! with cross-entropy instead of regression, then played on the evaluation
//! trials. No fine-tuning: the probe asks how close a learned split comes
//! to its teacher before anything is built into the actor file.
//!
//! `cargo run --release -p corral-trainer --example target_choice --
//! [--scenario 4v2] [--rounds 10] [--episodes 500] [--epochs 20]
//! [--hidden 64] [--trials 1000] [--threads 2] [--seed 0]`

use anyhow::{Context, Result, bail};
use corral_core::{
    Activation, EvaderKind, Game, ObservationLayout, Rng, Scenario, State, Vec2, observe_team,
};
use corral_trainer::baselines::reference::Planner;
use corral_trainer::learn::nn::{Adam, Mlp, Tape, shuffle};
use corral_trainer::pool;
use corral_trainer::scenario_file;
use corral_trainer::sim::eval::{EVAL_SEED, evaluate};
use corral_trainer::sim::rollout::{Pilot, Policy};
use std::time::Instant;

/// Logit given to a captured evader, so it is never chosen.
const MASKED: f32 = -1e9;

/// The student: observation in, one logit per evader out.
struct Chooser<'a> {
    mlp: &'a Mlp,
}

impl Chooser<'_> {
    /// Each pursuer's chosen evader (`None` once all are captured), from the
    /// team's observations `obs`.
    fn choose(&self, state: &State, obs: &[f32], out: &mut [Option<usize>]) {
        let m = state.evaders().len();
        let mut tape = Tape::default();
        let logits = self.mlp.forward(obs, out.len(), &mut tape);
        for (t, row) in out.iter_mut().zip(logits.chunks_exact(m)) {
            *t = row
                .iter()
                .zip(state.captured())
                .enumerate()
                .filter(|(_, (_, captured))| !**captured)
                .max_by(|a, b| a.1.0.total_cmp(b.1.0))
                .map(|(j, _)| j);
        }
    }
}

/// Greedy pursuit's command at evader `target`, along the route round the
/// obstacles.
fn command(scenario: &Scenario, state: &State, i: usize, target: Option<usize>) -> Vec2 {
    let p = state.pursuers()[i];
    target.map_or(Vec2::ZERO, |j| {
        (scenario.route(p, state.evaders()[j]).toward - p).normalize_or_zero()
    })
}

impl Pilot for Chooser<'_> {
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()> {
        let n = scenario.pursuers();
        let d = ObservationLayout::for_scenario(scenario).len();
        let mut obs = vec![0.0; n * d];
        observe_team(scenario, state, &mut obs)?;
        let mut targets = vec![None; n];
        self.choose(state, &obs, &mut targets);
        for (i, a) in actions.iter_mut().enumerate() {
            *a = command(scenario, state, i, targets[i]);
        }
        Ok(())
    }
}

/// One episode's rows: observations, the teacher's choice (an evader
/// index) and which evaders were free, per pursuer and step.
#[derive(Default)]
struct Rows {
    obs: Vec<f32>,
    labels: Vec<usize>,
    free: Vec<bool>,
    success: bool,
}

fn gather(
    scenario: &Scenario,
    teacher: &Planner,
    student: Option<&Mlp>,
    seed: u64,
) -> Result<Rows> {
    let (n, m) = (scenario.pursuers(), scenario.evaders());
    let d = ObservationLayout::for_scenario(scenario).len();
    let mut game = Game::new(scenario, seed).context("placing the agents")?;
    let (mut obs, mut rows) = (vec![0.0; n * d], Rows::default());
    let (mut labels, mut flown) = (vec![None; n], vec![None; n]);
    let mut actions = vec![Vec2::ZERO; n];
    while !game.state().done() {
        let state = game.state().clone();
        game.observe_team(&mut obs)?;
        teacher.targets(scenario, &state, &mut labels)?;
        for (i, label) in labels.iter().enumerate() {
            if let Some(j) = label {
                rows.obs.extend_from_slice(&obs[i * d..(i + 1) * d]);
                rows.labels.push(*j);
                rows.free.extend(state.captured().iter().map(|c| !c));
            }
        }
        let chosen = match student {
            None => &labels,
            Some(mlp) => {
                Chooser { mlp }.choose(&state, &obs, &mut flown);
                &flown
            }
        };
        for (i, a) in actions.iter_mut().enumerate() {
            *a = command(scenario, &state, i, chosen[i]);
        }
        game.step(&actions)?;
    }
    debug_assert_eq!(rows.free.len(), rows.labels.len() * m);
    rows.success = game.state().success();
    Ok(rows)
}

/// Softmax cross-entropy of `logits` (one row of `m`) against `label`, over
/// the free evaders; writes the gradient into `grad`.
fn cross_entropy(logits: &[f32], free: &[bool], label: usize, grad: &mut [f32], scale: f32) -> f64 {
    let masked: Vec<f32> = logits
        .iter()
        .zip(free)
        .map(|(l, f)| if *f { *l } else { MASKED })
        .collect();
    let top = masked.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let exp: Vec<f32> = masked.iter().map(|l| (l - top).exp()).collect();
    let sum: f32 = exp.iter().sum();
    for (j, (g, e)) in grad.iter_mut().zip(&exp).enumerate() {
        *g = scale * (e / sum - f32::from(u8::from(j == label)));
    }
    f64::from((sum.ln() + top) - masked[label])
}

fn arg<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(String::as_str)
}

fn num(args: &[String], name: &str, default: usize) -> Result<usize> {
    arg(args, name).map_or(Ok(default), |v| v.parse().context(name.to_string()))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let spec = arg(&args, "--scenario").unwrap_or("4v2");
    let scenario = scenario_file::load(spec, Some(EvaderKind::Greedy))?.scenario;
    let rounds = num(&args, "--rounds", 10)?;
    let episodes = num(&args, "--episodes", 500)?;
    let epochs = num(&args, "--epochs", 20)?;
    let hidden = num(&args, "--hidden", 64)?;
    let trials = num(&args, "--trials", 1000)?;
    let threads = num(&args, "--threads", 2)?;
    let seed = num(&args, "--seed", 0)? as u64;
    if scenario.evaders() < 2 {
        bail!("a target choice needs at least two evaders");
    }
    let (d, m) = (
        ObservationLayout::for_scenario(&scenario).len(),
        scenario.evaders(),
    );
    let play = |pilot: &dyn Pilot| {
        evaluate(
            &scenario,
            Policy::Pilot(pilot),
            trials,
            EVAL_SEED,
            threads,
            &|_| {},
        )
    };
    let mut teacher = Planner::new(&scenario);
    teacher.targets_only = true;
    let teacher_row = play(&teacher)?;
    println!(
        "{spec}: teacher (planner over target choices) {:.1}%, {:.2} steps over all trials",
        100.0 * teacher_row.success_rate,
        teacher_row.steps_all(scenario.params().step_limit)
    );
    let mut rng = Rng::new(seed);
    let mut episode_seeds = Rng::new(seed ^ 0x7461_7267_6574_0001);
    let mut mlp = Mlp::new(
        &[d, hidden, hidden, m],
        &[Activation::Relu, Activation::Relu, Activation::Identity],
        &mut rng,
    );
    let mut opt = Adam::new(mlp.params.len(), 1e-3);
    let mut data = Rows::default();
    let mut tape = Tape::default();
    let batch = 256;
    for r in 0..rounds {
        let start = Instant::now();
        let seeds: Vec<u64> = (0..episodes).map(|_| episode_seeds.next_u64()).collect();
        let flier = (r > 0).then_some(&mlp);
        let played = pool::map(threads, seeds.len(), |k| {
            gather(&scenario, &teacher, flier, seeds[k])
        });
        let mut successes = 0;
        for g in played {
            let g = g?;
            data.obs.extend_from_slice(&g.obs);
            data.labels.extend_from_slice(&g.labels);
            data.free.extend_from_slice(&g.free);
            successes += usize::from(g.success);
        }
        let rows = data.labels.len();
        let mut order: Vec<usize> = (0..rows).collect();
        let (mut x, mut grad) = (Vec::new(), Vec::new());
        let mut grads = vec![0.0; mlp.params.len()];
        let (mut loss, mut wrong) = (0.0, 0);
        for epoch in 0..epochs {
            shuffle(&mut order, &mut rng);
            (loss, wrong) = (0.0, 0);
            for idx in order.chunks(batch) {
                let b = idx.len();
                x.clear();
                for &k in idx {
                    x.extend_from_slice(&data.obs[k * d..(k + 1) * d]);
                }
                let out = mlp.forward(&x, b, &mut tape).to_vec();
                grad.clear();
                grad.resize(b * m, 0.0);
                for (row, &k) in idx.iter().enumerate() {
                    let logits = &out[row * m..(row + 1) * m];
                    let free = &data.free[k * m..(k + 1) * m];
                    let label = data.labels[k];
                    loss += cross_entropy(
                        logits,
                        free,
                        label,
                        &mut grad[row * m..(row + 1) * m],
                        1.0 / b as f32,
                    );
                    let best = (0..m)
                        .filter(|j| free[*j])
                        .max_by(|a, b| logits[*a].total_cmp(&logits[*b]));
                    wrong += usize::from(best != Some(label));
                }
                if epoch + 1 == epochs && r + 1 == rounds {
                    // The last pass only measures.
                    continue;
                }
                mlp.backward(&x, b, &mut tape, &grad, Some(&mut grads), None);
                opt.step(&mut mlp.params, &grads);
            }
        }
        println!(
            "round {r}: {rows} rows, episodes caught {:.1}%, loss {:.4}, choices unlike the teacher's {:.2}% ({:.0} s)",
            100.0 * successes as f64 / episodes as f64,
            loss / rows as f64,
            100.0 * wrong as f64 / rows as f64,
            start.elapsed().as_secs_f64()
        );
    }
    let row = play(&Chooser { mlp: &mlp })?;
    println!(
        "{spec}: target-choice student {:.1}% (95% interval {:.1}-{:.1}%), {:.2} steps over all trials",
        100.0 * row.success_rate,
        100.0 * row.success_ci[0],
        100.0 * row.success_ci[1],
        row.steps_all(scenario.params().step_limit)
    );
    Ok(())
}
