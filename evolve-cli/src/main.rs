//! `corral`: the command line. Each command's arguments and their
//! translation into library calls live in `cli`, one module per family.

mod cli;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "corral",
    version,
    about = "Automated reward design for multi-agent pursuit"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Play the greedy pursuit baseline: trace one episode, then summarise many.
    Demo(cli::demo::Args),
    /// Train pursuers with a learner (MAPPO by default) and a reward, export and evaluate them.
    Train(cli::train::Args),
    /// Reward programs.
    Reward(cli::reward::Args),
    /// Design a reward by evolution: retrieve, design, check, train, evaluate, feed back.
    Evolve(Box<cli::evolve::Args>),
    /// Remake the paper's tables: every method in every cell, several seeds.
    Experiment(Box<cli::experiment::Args>),
    /// The knowledge base the designer retrieves from.
    Knowledge(cli::knowledge::Args),
    /// Evaluate exported actors or the greedy baseline over many seeded trials.
    Eval(cli::eval::EvalArgs),
    /// Print a scenario (a preset or a file) as the TOML file that plays it, or list the presets.
    Scenario(cli::scenario::Args),
    /// Summarise an MCAP recording: scenario, agents, steps and captures per episode.
    #[command(alias = "replay")]
    Inspect(cli::inspect::Args),
    /// Write the HTML report of an evolution run (RUN_DIR/report.html).
    Report(cli::report::Args),
    /// Re-export an actor file, quantised to int8 (format version 2) with
    /// activation ranges calibrated on episodes the float actor plays.
    Export(cli::eval::ExportArgs),
    /// Train and evaluate one job spec (what `--executor ray|slurm` runs on
    /// a cluster node) and hand back the training directory.
    Worker(cli::executor::WorkerArgs),
}

fn run() -> Result<()> {
    match Cli::parse().command {
        Command::Demo(a) => cli::demo::run(&a),
        Command::Train(a) => cli::train::run(a),
        Command::Reward(a) => cli::reward::run(&a),
        Command::Evolve(a) => cli::evolve::run(&a),
        Command::Experiment(a) => cli::experiment::run(&a),
        Command::Knowledge(a) => cli::knowledge::run(a),
        Command::Eval(a) => cli::eval::eval(&a),
        Command::Scenario(a) => cli::scenario::run(&a),
        Command::Inspect(a) => cli::inspect::run(&a),
        Command::Report(a) => cli::report::run(&a),
        Command::Export(a) => cli::eval::export(&a),
        Command::Worker(a) => cli::executor::worker(&a),
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("corral: {e:#}");
            ExitCode::FAILURE
        }
    }
}
