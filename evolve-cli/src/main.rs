//! `corral`: the command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use corral_core::{Actor, EvaderKind, Scenario, ScenarioParams};
use corral_evolve::{demo, run};
use corral_trainer::eval::{EvalResult, Policy};
use corral_trainer::scenario_file;
use corral_trainer::train::TrainConfig;
use std::path::PathBuf;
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
    Demo {
        /// Pursuers.
        #[arg(long, default_value_t = 3)]
        pursuers: usize,
        /// Evaders.
        #[arg(long, default_value_t = 1)]
        evaders: usize,
        /// Evader strategy.
        #[arg(long, value_enum, default_value_t = Evader::Greedy)]
        evader: Evader,
        /// Seed of the first episode.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Episodes in the summary.
        #[arg(long, default_value_t = 1000)]
        episodes: usize,
    },
    /// Train pursuers with MADDPG and a reward, export and evaluate them.
    Train {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Reward: `expert` (built in) or a reward program file (.rhai).
        #[arg(long, default_value = "expert")]
        reward: String,
        /// Seed of the whole run (default: the config's, else 0).
        #[arg(long)]
        seed: Option<u64>,
        /// Transitions to train for (default: the config's).
        #[arg(long)]
        env_steps: Option<u64>,
        /// TOML file overriding training settings (fields of TrainConfig).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run directory (default runs/{scenario}__maddpg__{seed}__{time}).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Evaluation trials after training.
        #[arg(long, default_value_t = 1000)]
        trials: usize,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Reward programs.
    Reward {
        #[command(subcommand)]
        command: RewardCommand,
    },
    /// Evaluate exported actors or the greedy baseline over many seeded trials.
    Eval {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Actor file: one shared by the team, or one per pursuer in order.
        #[arg(long, required_unless_present = "baseline")]
        actor: Vec<PathBuf>,
        /// A baseline in place of an actor.
        #[arg(long, value_enum, conflicts_with = "actor")]
        baseline: Option<Baseline>,
        /// Trials.
        #[arg(long, default_value_t = 1000)]
        trials: usize,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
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

#[derive(clap::Args)]
struct ScenarioArgs {
    /// A preset (3v1, 4v2, 4v2-obstacles, ...) or a scenario TOML file.
    #[arg(long, default_value = "3v1")]
    scenario: String,
    /// Evader strategy, for the short preset names.
    #[arg(long, value_enum)]
    evader: Option<Evader>,
}

impl ScenarioArgs {
    fn load(&self) -> Result<scenario_file::NamedScenario> {
        let evader = self.evader.map(|e| match e {
            Evader::Greedy => "greedy",
            Evader::Nonlinear => "nonlinear",
        });
        let evader = evader.or(
            (!self.scenario.contains('-') && !self.scenario.ends_with(".toml")).then_some("greedy"),
        );
        scenario_file::load(&self.scenario, evader)
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum Baseline {
    Greedy,
}

fn print_eval(what: &str, r: &EvalResult, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(r)?);
    } else {
        println!(
            "{what}: success {:.1}% [{:.1}, {:.1}] over {} trials, mean capture steps {:.2} [{:.2}, {:.2}], seed {}",
            100.0 * r.success_rate,
            100.0 * r.success_ci[0],
            100.0 * r.success_ci[1],
            r.trials,
            r.mean_capture_steps,
            r.capture_steps_ci[0],
            r.capture_steps_ci[1],
            r.seed
        );
    }
    Ok(())
}

#[derive(Clone, Copy, ValueEnum)]
enum Evader {
    Greedy,
    Nonlinear,
}

fn run() -> Result<()> {
    match Cli::parse().command {
        Command::Demo {
            pursuers,
            evaders,
            evader,
            seed,
            episodes,
        } => {
            let kind = match evader {
                Evader::Greedy => EvaderKind::Greedy,
                Evader::Nonlinear => EvaderKind::Nonlinear,
            };
            let scenario = Scenario::new(&ScenarioParams::new(pursuers, evaders, kind), &[])
                .context("building the scenario")?;
            println!("{pursuers}v{evaders}, {kind:?} evaders, greedy pursuit, seed {seed}");
            let outcome = demo::play(&scenario, seed, |game| {
                let s = game.state();
                let fmt = |ps: &[corral_core::Vec2]| {
                    ps.iter()
                        .map(|p| format!("({:+.3},{:+.3})", p.x, p.y))
                        .collect::<Vec<_>>()
                };
                println!(
                    "step {:2}  pursuers {}  evaders {}  captured {:?}",
                    s.step(),
                    fmt(s.pursuers()).join(" "),
                    fmt(s.evaders()).join(" "),
                    s.captured()
                );
            })?;
            println!(
                "episode: {} after {} steps",
                if outcome.success {
                    "all captured"
                } else {
                    "not captured"
                },
                outcome.steps
            );
            let sum = demo::summarise(&scenario, seed, episodes)?;
            println!(
                "{} episodes: success {:.1}%, mean capture steps {:.2}",
                sum.episodes,
                100.0 * sum.successes as f64 / sum.episodes.max(1) as f64,
                sum.mean_capture_steps
            );
        }
        Command::Train {
            scenario,
            reward,
            seed,
            env_steps,
            config,
            out,
            trials,
            json,
        } => {
            let reward = run::RewardChoice::parse(&reward)?;
            let named = scenario.load()?;
            let mut cfg: TrainConfig = match &config {
                Some(path) => toml::from_str(
                    &std::fs::read_to_string(path)
                        .with_context(|| format!("reading {}", path.display()))?,
                )
                .with_context(|| format!("reading training config {}", path.display()))?,
                None => TrainConfig::default(),
            };
            if let Some(seed) = seed {
                cfg.seed = seed;
            }
            let seed = cfg.seed;
            if let Some(s) = env_steps {
                cfg.env_steps = s;
            }
            let time = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            let dir = out.unwrap_or_else(|| {
                PathBuf::from(format!("runs/{}__maddpg__{seed}__{time}", named.name))
            });
            let outcome = run::train_run(&named, &reward, &cfg, &dir, trials, json)?;
            if json {
                let v = serde_json::json!({
                    "run": outcome.dir, "actors": outcome.actors,
                    "train_seconds": outcome.train_seconds, "eval": outcome.eval,
                });
                println!("{v}");
            } else {
                println!(
                    "run {} ({:.0} s of training)",
                    outcome.dir.display(),
                    outcome.train_seconds
                );
                for a in &outcome.actors {
                    println!("actor {}", a.display());
                }
                print_eval("trained actor", &outcome.eval, false)?;
            }
        }
        Command::Reward {
            command:
                RewardCommand::Check {
                    file,
                    scenario,
                    episodes,
                },
        } => {
            use corral_trainer::program::{Limits, Program, check, sample_states};
            let named = scenario.load()?;
            let source = std::fs::read_to_string(&file)
                .with_context(|| format!("reading reward program {}", file.display()))?;
            let states = sample_states(&named.scenario, episodes, 0)?;
            let result =
                Program::compile(&source, Limits::default()).and_then(|p| check(&p, &states));
            match result {
                Ok(stats) => {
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
                    for (name, [lo, mean, hi]) in stats {
                        println!("{name:<24} {lo:>12.4} {mean:>12.4} {hi:>12.4}");
                    }
                }
                Err(e) => anyhow::bail!("{}: {e}", file.display()),
            }
        }
        Command::Eval {
            scenario,
            actor,
            baseline,
            trials,
            json,
        } => {
            let named = scenario.load()?;
            let result = if baseline.is_some() {
                run::evaluate(&named, Policy::Greedy, trials, json)?
            } else {
                let blobs: Vec<Vec<u8>> = actor
                    .iter()
                    .map(|p| {
                        std::fs::read(p).with_context(|| format!("reading actor {}", p.display()))
                    })
                    .collect::<Result<_>>()?;
                let actors: Vec<Actor<'_>> = blobs
                    .iter()
                    .zip(&actor)
                    .map(|(b, p)| {
                        Actor::parse(b).map_err(|e| anyhow::anyhow!("actor {}: {e}", p.display()))
                    })
                    .collect::<Result<_>>()?;
                run::evaluate(&named, Policy::Actors(&actors), trials, json)?
            };
            print_eval(
                if baseline.is_some() {
                    "greedy pursuit"
                } else {
                    "actor"
                },
                &result,
                json,
            )?;
        }
    }
    Ok(())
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
