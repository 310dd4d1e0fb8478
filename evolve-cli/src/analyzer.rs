//! The Reward Analyzer (the paper's Section III-C): the contract checks, the
//! sparsity F(r) of every component (eq. 5) and the within-episode variance
//! of the reward (eq. 6) over training rollouts, and the convergence measure,
//! the mean squared difference of two generations' rewards on a fixed
//! benchmark set of states (eq. 7).

use crate::run_dir::evolve::{Analysis, ComponentStats, SPARSE};
use crate::run_dir::train::TrainDir;
use anyhow::{Result, bail};
use corral_core::{Evaders, GreedyPursuit, Rng, Scenario, State, Vec2};
use corral_trainer::reward::RewardInput;
use corral_trainer::reward::program::{Program, ProgramState};
use serde::{Deserialize, Serialize};

/// A component whose episode sums vary by less than this (relative standard
/// deviation) while it fires at every step teaches nothing.
pub const CONSTANT: f64 = 0.01;
/// A component holding more than this share of the reward's magnitude
/// drowns the others.
pub const DOMINANT: f64 = 0.8;
/// Sampled values per component in the feedback (Eureka shows about ten).
const SAMPLES: usize = 10;

fn sample(values: &[f64]) -> Vec<f64> {
    if values.len() <= SAMPLES {
        return values.to_vec();
    }
    (0..SAMPLES)
        .map(|k| values[k * (values.len() - 1) / (SAMPLES - 1)])
        .collect()
}

/// Reads a training run's episode records and reports on its reward.
pub fn analyse(train: &TrainDir, names: &[String], pursuers: usize) -> Result<Analysis> {
    let episodes = train.episode_stats();
    let eps = train.read_episode_stats()?;
    for (k, e) in eps.iter().enumerate() {
        if e.components.len() != names.len() || e.nonzero.len() != names.len() {
            bail!(
                "{} line {}: {} components, expected {}",
                episodes.display(),
                k + 1,
                e.components.len(),
                names.len()
            );
        }
    }
    if eps.is_empty() {
        bail!("{}: training finished no episode", episodes.display());
    }
    let pursuer_steps: f64 = eps.iter().map(|e| (e.steps * pursuers) as f64).sum();
    let magnitude: Vec<f64> = (0..names.len())
        .map(|c| eps.iter().map(|e| e.components[c].abs()).sum::<f64>() / eps.len() as f64)
        .collect();
    let total_magnitude = magnitude.iter().sum::<f64>().max(1e-12);
    let mut flags = Vec::new();
    let components: Vec<ComponentStats> = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let sums: Vec<f64> = eps.iter().map(|e| e.components[c]).collect();
            let mean = sums.iter().sum::<f64>() / sums.len() as f64;
            let var = sums.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / sums.len() as f64;
            let nonzero: u64 = eps.iter().map(|e| e.nonzero[c]).sum();
            let sparsity = nonzero as f64 / pursuer_steps.max(1.0);
            let relative_std = var.sqrt() / mean.abs().max(1e-12);
            let share = magnitude[c] / total_magnitude;
            if sparsity < SPARSE {
                flags.push(format!(
                    "component `{name}` is too sparse: non-zero at {:.1}% of pursuer-steps",
                    100.0 * sparsity
                ));
            }
            if sparsity > 0.99 && relative_std < CONSTANT {
                flags.push(format!(
                    "component `{name}` never changes: the same sum in every episode (relative std {relative_std:.4}); rescale it, make it depend on the state, or drop it"
                ));
            }
            if share > DOMINANT && names.len() > 1 {
                flags.push(format!(
                    "component `{name}` dominates: {:.0}% of the reward's magnitude",
                    100.0 * share
                ));
            }
            ComponentStats {
                name: name.clone(),
                samples: sample(&sums),
                max: sums.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                mean,
                min: sums.iter().copied().fold(f64::INFINITY, f64::min),
                sparsity,
                share,
                relative_std,
            }
        })
        .collect();
    let total_sparsity =
        eps.iter().map(|e| e.total_nonzero).sum::<u64>() as f64 / pursuer_steps.max(1.0);
    if total_sparsity < SPARSE {
        flags.push(format!(
            "the total reward is too sparse: non-zero at {:.1}% of pursuer-steps",
            100.0 * total_sparsity
        ));
    }
    let mean_variance = eps.iter().map(|e| e.reward_variance).sum::<f64>() / eps.len() as f64;
    let jump_ratio = eps
        .iter()
        .map(|e| e.max_jump / e.reward_variance.sqrt().max(1e-9))
        .sum::<f64>()
        / eps.len() as f64;
    if jump_ratio > 5.0 {
        flags.push(format!(
            "sudden fluctuations: the step reward jumps by {jump_ratio:.1} standard deviations at its largest change (typically a large one-off bonus)"
        ));
    }
    let late = &eps[eps.len() * 4 / 5..];
    let late_success = late.iter().filter(|e| e.success).count() as f64 / late.len() as f64;
    let returns: Vec<f64> = eps
        .iter()
        .map(|e| e.returns.iter().sum::<f64>() / e.returns.len().max(1) as f64)
        .collect();
    Ok(Analysis {
        episodes: eps.len(),
        components,
        total_sparsity,
        mean_variance,
        jump_ratio,
        late_success,
        returns: sample(&returns),
        flags,
        mse_vs_previous: None,
    })
}

/// One state of the benchmark set, as positions and commands: the state is
/// the game after one step from these positions with these commands.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BenchState {
    /// Which situation it stands for.
    pub kind: String,
    /// Pursuer positions before the step.
    pub pursuers: Vec<[f32; 2]>,
    /// Evader positions before the step.
    pub evaders: Vec<[f32; 2]>,
    /// Pursuer commands for the step.
    pub actions: Vec<[f32; 2]>,
}

/// The fixed benchmark set D_b of eq. 7: built once per run, stored with it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Benchmark {
    /// Its states.
    pub states: Vec<BenchState>,
}

const KINDS: [(&str, usize); 6] = [
    ("initial", 64),
    ("encircled", 48),
    ("bunched", 32),
    ("hovering", 32),
    ("collision", 24),
    ("wall", 24),
];

impl Benchmark {
    /// States covering the starts, encirclements and the usual failure modes
    /// (bunching, hovering just outside capture, teammate collisions, wall
    /// pushing), from `seed`.
    pub fn build(scenario: &Scenario, seed: u64) -> Result<Self> {
        let (n, m) = (scenario.pursuers(), scenario.evaders());
        let half = scenario.half_extent();
        let mut rng = Rng::new(seed);
        let mut out = Vec::new();
        let v = |p: Vec2| [p.x, p.y];
        for (kind, count) in KINDS {
            let mut made = 0;
            let mut tries = 0;
            while made < count {
                tries += 1;
                if tries > 100 * count {
                    bail!("could not place {count} `{kind}` benchmark states in the scenario");
                }
                if kind == "initial" {
                    let mut ev = Evaders::for_scenario(scenario);
                    let s = State::reset(scenario, &mut ev, seed.wrapping_add(made as u64))?;
                    let mut actions = vec![Vec2::ZERO; n];
                    GreedyPursuit::default().act(scenario, &s, &mut actions)?;
                    out.push(BenchState {
                        kind: kind.into(),
                        pursuers: s.pursuers().iter().map(|p| v(*p)).collect(),
                        evaders: s.evaders().iter().map(|p| v(*p)).collect(),
                        actions: actions.iter().map(|a| v(*a)).collect(),
                    });
                    made += 1;
                    continue;
                }
                let inner = Vec2::new(half.x * 0.7, half.y * 0.7);
                let uniform = |rng: &mut Rng, r: Vec2| {
                    Vec2::new(
                        (rng.unit_f32() * 2.0 - 1.0) * r.x,
                        (rng.unit_f32() * 2.0 - 1.0) * r.y,
                    )
                };
                let evaders: Vec<Vec2> = (0..m).map(|_| uniform(&mut rng, inner)).collect();
                let target = evaders[0];
                let turn = rng.unit_f32() * std::f32::consts::TAU;
                let (spread, lo, hi) = match kind {
                    "encircled" => (std::f32::consts::TAU, 0.12, 0.5),
                    "bunched" => (std::f32::consts::FRAC_PI_3, 0.2, 0.6),
                    _ => (std::f32::consts::TAU, 0.11, 0.2),
                };
                let radius = lo + (hi - lo) * rng.unit_f32();
                let mut pursuers: Vec<Vec2> = (0..n)
                    .map(|i| {
                        let a = turn + spread * i as f32 / n as f32;
                        target + Vec2::from_angle(a) * radius
                    })
                    .collect();
                let mut actions: Vec<Vec2> = pursuers
                    .iter()
                    .map(|p| (target - *p).normalize_or_zero())
                    .collect();
                match kind {
                    "hovering" => {
                        for (a, p) in actions.iter_mut().zip(&pursuers) {
                            *a = (*p - target).normalize_or_zero().perp();
                        }
                    }
                    "collision" if n > 1 => pursuers[1] = pursuers[0] + Vec2::new(0.01, 0.0),
                    "wall" => {
                        pursuers[0] =
                            Vec2::new(half.x - 0.01, pursuers[0].y.clamp(-half.y, half.y));
                        actions[0] = Vec2::X;
                    }
                    _ => {}
                }
                if State::from_positions(scenario, &pursuers, &evaders).is_err() {
                    continue;
                }
                out.push(BenchState {
                    kind: kind.into(),
                    pursuers: pursuers.iter().map(|p| v(*p)).collect(),
                    evaders: evaders.iter().map(|p| v(*p)).collect(),
                    actions: actions.iter().map(|a| v(*a)).collect(),
                });
                made += 1;
            }
        }
        Ok(Self { states: out })
    }

    /// The states as programs see them: each configuration stepped once.
    pub fn program_states(&self, scenario: &Scenario) -> Result<Vec<ProgramState>> {
        let p = |v: &[f32; 2]| Vec2::new(v[0], v[1]);
        self.states
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let ps: Vec<Vec2> = b.pursuers.iter().map(p).collect();
                let es: Vec<Vec2> = b.evaders.iter().map(p).collect();
                let actions: Vec<Vec2> = b.actions.iter().map(p).collect();
                let mut state = State::from_positions(scenario, &ps, &es)
                    .map_err(|e| anyhow::anyhow!("benchmark state {k}: {e}"))?;
                let mut ev = Evaders::for_scenario(scenario);
                let info = corral_core::step(scenario, &mut state, &mut ev, &actions)
                    .map_err(|e| anyhow::anyhow!("benchmark state {k}: {e}"))?;
                Ok(ProgramState::of(&RewardInput {
                    scenario,
                    state: &state,
                    info: &info,
                    actions: &actions,
                }))
            })
            .collect()
    }
}

/// Eq. 7: the mean squared difference of two programs' total reward per
/// pursuer over the benchmark states.
pub fn mse(a: &Program, b: &Program, states: &[ProgramState]) -> Result<f64> {
    let total = |p: &Program, s: &ProgramState| -> Result<Vec<f64>> {
        let c = p.call(s).map_err(|e| anyhow::anyhow!("{e}"))?;
        let n = c.values.len() / c.names.len().max(1);
        Ok((0..n)
            .map(|i| (0..c.names.len()).map(|k| c.values[k * n + i]).sum())
            .collect())
    };
    let (mut sum, mut count) = (0.0, 0usize);
    for s in states {
        for (x, y) in total(a, s)?.iter().zip(total(b, s)?) {
            sum += (x - y).powi(2);
            count += 1;
        }
    }
    Ok(sum / count.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use corral_trainer::reward::program::Limits;

    fn scenario() -> Scenario {
        corral_trainer::scenario_file::load("3v1", None)
            .unwrap()
            .scenario
    }

    #[test]
    fn the_benchmark_is_fixed_and_covers_every_kind() {
        let sc = scenario();
        let b = Benchmark::build(&sc, 7).unwrap();
        assert_eq!(b, Benchmark::build(&sc, 7).unwrap());
        assert_ne!(b, Benchmark::build(&sc, 8).unwrap());
        for (kind, count) in KINDS {
            assert_eq!(b.states.iter().filter(|s| s.kind == kind).count(), count);
        }
        let states = b.program_states(&sc).unwrap();
        assert_eq!(states.len(), b.states.len());
        // A hovering ring is outside capture; a round trip through JSON keeps the set.
        let back: Benchmark = serde_json::from_str(&serde_json::to_string(&b).unwrap()).unwrap();
        assert_eq!(back, b);
    }

    #[test]
    fn mse_is_zero_for_equal_rewards_and_grows_with_the_difference() {
        let sc = scenario();
        let states = Benchmark::build(&sc, 1)
            .unwrap()
            .program_states(&sc)
            .unwrap();
        let p = |src: &str| Program::compile(src, Limits::default()).unwrap();
        let a = p("fn reward(s) { #{ d: s.closings(0), c: 10.0 * s.captures_now } }");
        let b = p("fn reward(s) { #{ c: 10.0 * s.captures_now, d: s.closings(0) } }");
        let shifted = p("fn reward(s) { #{ d: s.closings(0), c: 10.0 * s.captures_now, k: 0.5 } }");
        assert_eq!(mse(&a, &b, &states).unwrap(), 0.0);
        assert!((mse(&a, &shifted, &states).unwrap() - 0.25).abs() < 1e-12);
    }

    #[test]
    fn analysis_reads_sparsity_dominance_and_constants() {
        let dir = std::env::temp_dir().join(format!("corral-analyzer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("episodes.jsonl");
        let mut text = String::new();
        for k in 0..50 {
            let close = 1.0 + (k % 7) as f64;
            let line = serde_json::json!({
                "captures": u8::from(k > 10), "env_steps": 20 * k, "seed": k,
                "steps": 20, "success": k > 10, "returns": [close, close, close],
                "components": [close, 250.0 * f64::from(k > 10), -6.0],
                "nonzero": [60, u32::from(k > 10), 60], "total_nonzero": 60,
                "reward_variance": 4.0, "max_jump": 30.0,
            });
            text.push_str(&format!("{line}\n"));
        }
        std::fs::write(&path, text).unwrap();
        let names = ["distance", "capture", "time"].map(String::from);
        let train = TrainDir::new(&dir);
        let a = analyse(&train, &names, 3).unwrap();
        assert_eq!(a.episodes, 50);
        assert!((a.components[0].sparsity - 1.0).abs() < 1e-12);
        assert!(a.components[1].sparsity < SPARSE);
        let joined = a.flags.join("\n");
        assert!(joined.contains("`capture` is too sparse"), "{joined}");
        assert!(joined.contains("`capture` dominates"), "{joined}");
        assert!(joined.contains("`time` never changes"), "{joined}");
        assert!(!joined.contains("`distance`"), "{joined}");
        assert!((a.jump_ratio - 15.0).abs() < 1e-9);
        assert_eq!(a.late_success, 1.0);
        assert_eq!(a.components[0].samples.len(), 10);
        // A broken record names its line.
        std::fs::write(&path, "{\"steps\": 3}\n").unwrap();
        let e = format!("{:#}", analyse(&train, &names, 3).unwrap_err());
        assert!(e.contains("line 1"), "{e}");
    }
}
