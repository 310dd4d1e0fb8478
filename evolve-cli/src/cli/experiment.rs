//! `corral experiment`: the paper's tables, new or resumed.

use super::executor::ExecutorArgs;
use super::{Base, InitArg, LearnerArg, set_learner};
use anyhow::Result;
use clap::ValueEnum;
use corral_evolve::experiment::{self, Start};
use corral_evolve::run_dir::evolve::{DesignerKind, ReviewerKind};
use corral_evolve::run_dir::experiment::{ExperimentConfig, ExperimentDir, Method, TableId};
use corral_evolve::run_dir::job::ExecutorSettings;
use corral_evolve::{executor, naming};
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
enum TableArg {
    /// Table I: 3v1 and 4v2, nonlinear and greedy evaders.
    Table1,
    /// Table II: 4v2 among obstacles.
    Table2,
}

#[derive(clap::Args)]
pub struct Args {
    /// Which table.
    #[arg(value_enum, required_unless_present = "resume")]
    table: Option<TableArg>,
    /// Tiny budgets: the whole pipeline in minutes (for CI), not a result.
    #[arg(long, conflicts_with = "resume")]
    quick: bool,
    /// Training seeds of every learning method (with --resume: raise the
    /// recorded number; the finished seeds are kept).
    #[arg(long)]
    seeds: Option<usize>,
    /// Evaluation trials per method and cell.
    #[arg(long, conflicts_with = "resume")]
    trials: Option<usize>,
    /// Transitions to train each MADDPG or QMIX policy for.
    #[arg(long, conflicts_with = "resume")]
    env_steps: Option<u64>,
    /// The learner of every learned row but QMIX's (default: mappo).
    #[arg(long, value_enum, conflicts_with = "resume")]
    algo: Option<LearnerArg>,
    /// What turns those rows' actors' outputs into a command: `greedy` for
    /// residual policies on greedy pursuit (implies `--init scratch`), `none`
    /// for the whole command, `target-choice` for a choice of which evader
    /// each pursuer chases (MAPPO, greedy evaders) (default: each cell's: a
    /// target choice against two or more greedy evaders under MAPPO from the
    /// teacher, none elsewhere).
    #[arg(long, value_enum, conflicts_with = "resume")]
    base: Option<Base>,
    /// How those rows' actors start: `teacher` (distilled from the cell's
    /// teacher, then fine-tuned; the base policy is each cell's unless
    /// `--base` sets it) or `scratch` (default: teacher; scratch with
    /// `--base greedy`).
    #[arg(long, value_enum, conflicts_with = "resume")]
    init: Option<InitArg>,
    /// Generations of the evolving rows (`--iterations`, the old name, is
    /// still read).
    #[arg(long, alias = "iterations", conflicts_with = "resume")]
    generations: Option<usize>,
    /// Candidates per generation.
    #[arg(long, conflicts_with = "resume")]
    candidates: Option<usize>,
    /// Units (method, cell, seed) run at once (default: the cores).
    #[arg(long, conflicts_with = "resume")]
    workers: Option<usize>,
    /// Leave out, for the evolving rows, the shipped documents that retell
    /// the paper's converged rewards.
    #[arg(long, conflicts_with = "resume")]
    no_paper_answers: bool,
    /// Reward designer of the evolving rows.
    #[arg(long, value_enum, conflicts_with = "resume")]
    designer: Option<DesignerKind>,
    /// Who reviews the evolving rows' programs before they train (default
    /// offline).
    #[arg(long, value_enum, conflicts_with = "resume")]
    review: Option<ReviewerKind>,
    /// Results folder (default results/{table}, or runs/{table}-quick__{time}).
    #[arg(long, conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Continue the experiment in this folder with its recorded settings
    /// (only --seeds may change them).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// With --resume: delete these rows' units and run them again, e.g.
    /// `--rerun full,rag-only` after a change to the designer.
    #[arg(long, value_delimiter = ',', requires = "resume")]
    rerun: Vec<String>,
    #[command(flatten)]
    executor: ExecutorArgs,
}

/// A failed experiment's error, with how to go on if a disk refused a write.
fn resumable(e: anyhow::Error, dir: &std::path::Path) -> anyhow::Error {
    corral_evolve::run_dir::disk_fault(
        e,
        dir,
        &format!("corral experiment --resume {}", dir.display()),
    )
}

pub fn run(a: &Args) -> Result<()> {
    let log = |line: &str| eprintln!("{line}");
    let (table, dir) = if let Some(dir) = &a.resume {
        let rerun = a
            .rerun
            .iter()
            .map(|k| {
                Method::from_key(k).ok_or_else(|| {
                    let keys: Vec<&str> = Method::ALL.iter().map(|m| m.key()).collect();
                    anyhow::anyhow!("--rerun: no method `{k}` (one of {})", keys.join(", "))
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let start = Start::Resume {
            seeds: a.seeds,
            rerun: &rerun,
        };
        let recorded = ExperimentDir::new(dir).read_manifest()?.config.executor;
        let executor = connect(&a.executor.settings(Some(recorded))?)?;
        (
            experiment::run(start, dir, &log, executor.as_ref()).map_err(|e| resumable(e, dir))?,
            dir.clone(),
        )
    } else {
        let cfg = config(a);
        let dir = a.out.clone().unwrap_or_else(|| {
            if a.quick {
                naming::timestamped_run(&format!("{}-quick", cfg.table.name()))
            } else {
                PathBuf::from("results").join(cfg.table.name())
            }
        });
        let executor = connect(&a.executor.settings(None)?)?;
        (
            experiment::run(Start::New(&cfg), &dir, &log, executor.as_ref())
                .map_err(|e| resumable(e, &dir))?,
            dir,
        )
    };
    print!("{}", table.markdown());
    println!("\nresults in {}", dir.display());
    Ok(())
}

/// The executor for the units' trainings: the units run `--workers` at a
/// time, so on this machine each trains its jobs one at a time.
fn connect(settings: &ExecutorSettings) -> Result<Box<dyn executor::Executor>> {
    executor::connect(settings, 1)
}

/// The table's full or quick settings with the flags' overrides.
fn config(a: &Args) -> ExperimentConfig {
    let id = match a.table {
        Some(TableArg::Table2) => TableId::Table2,
        _ => TableId::Table1,
    };
    let mut cfg = if a.quick {
        ExperimentConfig::quick(id)
    } else {
        ExperimentConfig::full(id)
    };
    if let Some(v) = a.seeds {
        cfg.seeds = v;
    }
    if let Some(v) = a.trials {
        cfg.trials = v;
    }
    if let Some(v) = a.env_steps {
        cfg.train.env_steps = v;
        cfg.qmix.env_steps = v;
    }
    set_learner(&mut cfg.train, a.algo, a.base, a.init);
    if let Some(v) = a.generations {
        cfg.generations = v;
    }
    if let Some(v) = a.candidates {
        cfg.candidates = v;
    }
    if let Some(v) = a.workers {
        cfg.workers = v;
    }
    if let Some(v) = a.designer {
        cfg.designer = v;
    }
    if let Some(v) = a.review {
        cfg.review = v;
    }
    if a.no_paper_answers {
        cfg.paper_answers = false;
    }
    cfg
}
