//! `corral reward check`: a reward program's contract checks and ranges,
//! and with `--review` the offline review of it.

use super::{LearnerArg, ScenarioArgs};
use anyhow::{Context, Result, bail};
use clap::Subcommand;
use corral_evolve::review::offline::OfflineReviewer;
use corral_evolve::run_dir::evolve::Review;
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::reward::program::{
    CheckedProgram, Limits, OPERATIONS_PER_PURSUER, sample_states,
};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: RewardCommand,
}

#[derive(Subcommand)]
enum RewardCommand {
    /// Run a reward program's contract checks on sampled states and print
    /// each component's range; exits non-zero on failure.
    Check {
        /// The program (.rhai).
        file: PathBuf,
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Episodes to sample states from (greedy and random pursuers).
        #[arg(long, default_value_t = 20)]
        episodes: usize,
        /// Also run the offline review (format, the game, the incentive
        /// test) and exit non-zero when the program fails it.
        #[arg(long)]
        review: bool,
        /// The learner whose discount the incentive test uses (default:
        /// the default learner's).
        #[arg(long, value_enum)]
        algo: Option<LearnerArg>,
        /// Seed of the review's states and games.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print the review as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(a: &Args) -> Result<()> {
    let RewardCommand::Check {
        file,
        scenario,
        episodes,
        review,
        algo,
        seed,
        json,
    } = &a.command;
    let named = scenario.load()?;
    let source = std::fs::read_to_string(file)
        .with_context(|| format!("reading reward program {}", file.display()))?;
    let states = sample_states(&named.scenario, *episodes, 0)?;
    let checked = CheckedProgram::check(&source, Limits::default(), &states)
        .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    if !*review {
        let cost = checked.cost();
        println!(
            "{}: ok on {} sampled states of {}; {:.0} operations per call (budget {} per pursuer), {:.1} us",
            file.display(),
            states.len(),
            named.name,
            cost.operations,
            OPERATIONS_PER_PURSUER,
            cost.micros
        );
        println!(
            "{:<24} {:>12} {:>12} {:>12}",
            "component", "min", "mean", "max"
        );
        for c in checked.components() {
            println!(
                "{:<24} {:>12.4} {:>12.4} {:>12.4}",
                c.name, c.min, c.mean, c.max
            );
        }
        return Ok(());
    }
    let mut train = TrainConfig::default();
    if let Some(algo) = algo {
        train.algo = (*algo).into();
    }
    let gamma = f64::from(train.gamma());
    let r = OfflineReviewer::new(&named.scenario, gamma, *seed)?.review_program(&checked);
    if *json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", describe(&r, &named.name, train.algo.name()));
    }
    if !r.passed {
        bail!("{}: the review stops this program", file.display());
    }
    Ok(())
}

/// The review as a user reads it: each step, then the incentive test's returns.
fn describe(r: &Review, scenario: &str, algo: &str) -> String {
    let mut s = format!(
        "review of the program for {scenario} ({} reviewer, {algo}'s discount): {}\n",
        r.reviewer,
        if r.passed { "PASS" } else { "FAIL" }
    );
    for step in &r.steps {
        s.push_str(&format!(
            "{}: {}\n",
            step.step.title(),
            if step.passed { "pass" } else { "FAIL" }
        ));
        for n in &step.notes {
            s.push_str(&format!("  {n}\n"));
        }
    }
    if let Some(i) = &r.incentive {
        s.push_str(&format!(
            "incentive test (gamma {:.3}, hovering from step {} in the median game): going on with each script | switching to greedy pursuit\n",
            i.gamma,
            i.hover_step.map_or("-".into(), |s| s.to_string())
        ));
        for script in &i.scripts {
            let parts: Vec<String> = script
                .components
                .iter()
                .map(|(n, h, c)| format!("{n} {h:.2} | {c:.2}"))
                .collect();
            s.push_str(&format!(
                "  {:<7} {:>9.2} | {:<9.2} ({} branches) {}\n",
                script.script,
                script.hold,
                script.capture,
                script.branches,
                parts.join(", ")
            ));
        }
    }
    s
}
