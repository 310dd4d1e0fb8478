//! `corral reward check`: a reward program's contract checks and ranges.

use super::ScenarioArgs;
use anyhow::{Context, Result};
use clap::Subcommand;
use corral_trainer::reward::program::{CheckedProgram, Limits, sample_states};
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
    },
}

pub fn run(a: &Args) -> Result<()> {
    let RewardCommand::Check {
        file,
        scenario,
        episodes,
    } = &a.command;
    let named = scenario.load()?;
    let source = std::fs::read_to_string(file)
        .with_context(|| format!("reading reward program {}", file.display()))?;
    let states = sample_states(&named.scenario, *episodes, 0)?;
    let checked = CheckedProgram::check(&source, Limits::default(), &states)
        .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    println!(
        "{}: ok on {} sampled states of {}",
        file.display(),
        states.len(),
        named.name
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
    Ok(())
}
