//! `corral train`: a learner (MADDPG or MAPPO) on a reward, then the
//! exported team evaluated.

use super::eval::{bars, print_eval};
use super::{Base, InitArg, LearnerArg, ScenarioArgs, load_toml, set_learner};
use anyhow::Result;
use corral_evolve::naming;
use corral_evolve::train::{self, RewardChoice};
use corral_trainer::learn::train::TrainConfig;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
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
    /// The learner (default: the config's, else mappo).
    #[arg(long, value_enum)]
    algo: Option<LearnerArg>,
    /// What turns the actors' outputs into a command: `greedy` for a
    /// residual policy on greedy pursuit (implies `--init scratch`), `none`
    /// for the whole command, `target-choice` for a choice of which evader
    /// each pursuer chases (MAPPO; its teacher is the planner over target
    /// choices, against greedy evaders) (default: the config's, else the
    /// game's: a target choice against two or more greedy evaders under
    /// MAPPO from the teacher, none elsewhere).
    #[arg(long, value_enum)]
    base: Option<Base>,
    /// How the actor starts: `teacher` (distilled from the scenario's
    /// teacher, then fine-tuned by MAPPO; the base policy is the game's
    /// unless `--base` sets it) or `scratch` (default: the config's, else
    /// teacher; scratch with `--base greedy`).
    #[arg(long, value_enum)]
    init: Option<InitArg>,
    /// TOML file overriding training settings (fields of TrainConfig).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run directory (default runs/{scenario}__{algo}__{seed}__{time}).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Evaluation trials after training.
    #[arg(long, default_value_t = 1000)]
    trials: usize,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
    /// Print the training settings (the config file's, the flags over them)
    /// as a config file, and run nothing.
    #[arg(long)]
    print_config: bool,
}

pub fn run(a: Args) -> Result<()> {
    let named = a.scenario.load()?;
    let reward = RewardChoice::load(&a.reward, &named)?;
    let mut cfg: TrainConfig = match &a.config {
        Some(path) => load_toml(path, "training config")?,
        None => TrainConfig::default(),
    };
    if let Some(seed) = a.seed {
        cfg.seed = seed;
    }
    if let Some(s) = a.env_steps {
        cfg.env_steps = s;
    }
    set_learner(&mut cfg, a.algo, a.base, a.init);
    if a.print_config {
        print!("{}", toml::to_string(&cfg)?);
        return Ok(());
    }
    let dir = a.out.unwrap_or_else(|| {
        naming::timestamped_run(&format!(
            "{}__{}__{}",
            named.name,
            cfg.algo.name(),
            cfg.seed
        ))
    });
    let outcome = train::team(
        &named,
        &reward,
        &cfg,
        &dir,
        a.trials,
        train::cores(),
        bars(a.json),
    )?;
    if a.json {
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
        for actor in &outcome.actors {
            println!("actor {}", actor.display());
        }
        print_eval("trained actor", &outcome.eval, false)?;
    }
    Ok(())
}
