//! Trains the "Apollonius partitions + QMIX" baseline and evaluates it on
//! 1000 trials, beside greedy pursuit. Rerun with
//! `cargo run --release -p corral-trainer --example qmix_3v1 -- [STEPS] [SEED] [SCENARIO] [REWARD] [SETTINGS]`
//! (defaults: 300000 transitions, seed 0, `3v1-greedy`,
//! `knowledge/rewards/apollonius.rhai`, or `expert` for the trainer's
//! `ExpertReward`; SETTINGS is TOML for `QmixConfig`, e.g. `"lr = 1e-3"`).

use anyhow::{Context, Result};
use corral_trainer::learn::qmix::{QmixConfig, train_qmix};
use corral_trainer::learn::run::{Progress, TrainingLog};
use corral_trainer::reward::Reward;
use corral_trainer::reward::expert::ExpertReward;
use corral_trainer::reward::program::{CheckedProgram, Limits};
use corral_trainer::scenario_file;
use corral_trainer::sim::batch::Episode;
use corral_trainer::sim::eval::{EVAL_SEED, evaluate};
use corral_trainer::sim::rollout::Policy;
use std::time::Instant;

/// Prints the progress reports with the mean reward components per
/// pursuer-step of the episodes since the last one.
#[derive(Default)]
struct Print {
    names: Vec<String>,
    sums: Vec<f64>,
    pursuer_steps: usize,
}

impl TrainingLog for Print {
    fn episode(&mut self, _: u64, e: &Episode) -> Result<()> {
        self.sums.resize(e.components.len(), 0.0);
        for (s, c) in self.sums.iter_mut().zip(&e.components) {
            *s += f64::from(*c);
        }
        self.pursuer_steps += e.steps * e.returns.len();
        Ok(())
    }
    fn progress(&mut self, p: &Progress) -> Result<()> {
        let per_step: Vec<String> = self
            .names
            .iter()
            .zip(&self.sums)
            .map(|(n, s)| format!("{n} {:.3}", s / self.pursuer_steps.max(1) as f64))
            .collect();
        println!(
            "steps {:>8}  updates {:>6}  td {:>8.4}  epsilon {:.3}  train success {:.3}  {}",
            p.env_steps,
            p.updates,
            p.losses.critic,
            p.noise,
            p.success_rate,
            per_step.join(", ")
        );
        self.sums.fill(0.0);
        self.pursuer_steps = 0;
        Ok(())
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, default: &str| args.get(k).cloned().unwrap_or(default.to_string());
    let steps: u64 = arg(0, "300000").parse().context("STEPS must be a number")?;
    let seed: u64 = arg(1, "0").parse().context("SEED must be a number")?;
    let scenario = scenario_file::load(&arg(2, "3v1-greedy"), None)?.scenario;
    let path = arg(
        3,
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../knowledge/rewards/apollonius.rhai"
        ),
    );
    // `expert` picks the trainer's hand-written distance-closing reward.
    let mut reward: Box<dyn Reward> = if path == "expert" {
        Box::new(ExpertReward::default())
    } else {
        let source = std::fs::read_to_string(&path).with_context(|| format!("reading {path}"))?;
        Box::new(CheckedProgram::for_scenario(&source, &scenario, Limits::default())?.reward())
    };
    let settings: QmixConfig = toml::from_str(&arg(4, "")).context("reading SETTINGS")?;
    let cfg = QmixConfig {
        seed,
        env_steps: steps,
        ..settings
    };
    println!("{cfg:?}");
    let t = Instant::now();
    let mut print = Print {
        names: reward.components().to_vec(),
        ..Print::default()
    };
    let policy = train_qmix(&scenario, reward.as_mut(), &cfg, &mut print)?;
    let train_s = t.elapsed().as_secs_f64();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (name, p) in [("qmix", Policy::Pilot(&policy)), ("greedy", Policy::Greedy)] {
        let r = evaluate(&scenario, p, 1000, EVAL_SEED, threads, &|_| {})?;
        println!(
            "{name}: success {:.3} [{:.3}, {:.3}], mean capture steps {:.2} [{:.2}, {:.2}]",
            r.success_rate,
            r.success_ci[0],
            r.success_ci[1],
            r.mean_capture_steps,
            r.capture_steps_ci[0],
            r.capture_steps_ci[1]
        );
    }
    println!("training took {train_s:.1} s for {steps} transitions");
    Ok(())
}
