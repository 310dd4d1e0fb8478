//! `corral evolve`: the flags merged over the config file, then the loop.

use super::executor::ExecutorArgs;
use super::{Base, Evader, InitArg, LearnerArg, load_toml, set_learner};
use anyhow::{Context, Result};
use corral_evolve::evolve::{evolve, summary};
use corral_evolve::run_dir::evolve::{
    DesignerKind, EvolveConfig, EvolveDir, EvolveManifest, ReviewerKind,
};
use corral_evolve::run_dir::read_json;
use corral_evolve::{executor, llm, naming};
use corral_trainer::scenario_file::default_evader;
use std::path::PathBuf;

/// `--llm-preset`, in the order of [`llm::PRESETS`].
#[derive(Clone, Copy, clap::ValueEnum)]
enum LlmPreset {
    Deepseek,
    LlamaCpp,
    Ollama,
    Vllm,
}

#[derive(clap::Args)]
pub struct Args {
    /// A preset (3v1, 4v2, 4v2-obstacles, ...) or a scenario TOML file
    /// (default: the config's, else 3v1).
    #[arg(long)]
    scenario: Option<String>,
    /// Evader strategy, for the short preset names (default: greedy).
    #[arg(long, value_enum)]
    evader: Option<Evader>,
    /// Designer (default: offline, or llm with an endpoint).
    #[arg(long, value_enum)]
    designer: Option<DesignerKind>,
    /// OpenAI-compatible base URL (default: DeepSeek's, or $CORRAL_LLM_URL); implies `--designer llm`.
    #[arg(long, env = "CORRAL_LLM_URL")]
    llm_url: Option<String>,
    /// Model name (default deepseek-chat).
    #[arg(long)]
    llm_model: Option<String>,
    /// Environment variable holding the API key (default DEEPSEEK_API_KEY).
    #[arg(long)]
    llm_key_env: Option<String>,
    /// A known endpoint: its URL, model, key variable and fallback context
    /// (deepseek: api.deepseek.com, 65536; llama-cpp: 127.0.0.1:8080/v1,
    /// 4096; ollama: 127.0.0.1:11434/v1, 4096; vllm: 127.0.0.1:8000/v1,
    /// 8192); implies `--designer llm`. The other --llm flags override it.
    #[arg(long, value_enum)]
    llm_preset: Option<LlmPreset>,
    /// The model's context window in tokens; prompts are fitted to it
    /// (default: what the server reports, else the preset's, else 8192).
    #[arg(long)]
    llm_context: Option<u32>,
    /// Longest reply in tokens (default 4096, and at most a quarter of the
    /// context).
    #[arg(long)]
    llm_max_tokens: Option<u32>,
    /// Seconds per attempt, connecting to the last byte (default 120; a
    /// small CPU-bound model may need far more).
    #[arg(long)]
    llm_timeout: Option<f64>,
    /// Sampling temperature (default 1.0).
    #[arg(long)]
    llm_temperature: Option<f64>,
    /// Who reviews each program before it trains (default: the config's,
    /// else offline; llm asks the designer's endpoint).
    #[arg(long, value_enum)]
    review: Option<ReviewerKind>,
    /// Times a program the review stops is sent back to the designer
    /// before the candidate is rejected (default 2).
    #[arg(long)]
    max_reviews: Option<usize>,
    /// The recorded run whose replies `--designer recorded` reuses.
    #[arg(long, alias = "replay")]
    recorded: Option<PathBuf>,
    /// Generations at most (`--iterations`, the old name, is still read).
    #[arg(long, alias = "iterations")]
    generations: Option<usize>,
    /// Candidates per generation.
    #[arg(long)]
    candidates: Option<usize>,
    /// Transitions to train each candidate for.
    #[arg(long)]
    env_steps: Option<u64>,
    /// Evaluation trials per candidate.
    #[arg(long)]
    trials: Option<usize>,
    /// The learner that trains every candidate (default: the config's, else
    /// mappo).
    #[arg(long, value_enum)]
    algo: Option<LearnerArg>,
    /// What turns the actors' outputs into a command: `greedy` for residual
    /// policies on greedy pursuit (implies `--init scratch`), `none` for the
    /// whole command, `target-choice` for a choice of which evader each
    /// pursuer chases (MAPPO, greedy evaders) (default: the config's, else
    /// the game's: a target choice against two or more greedy evaders under
    /// MAPPO from the teacher, none elsewhere).
    #[arg(long, value_enum)]
    base: Option<Base>,
    /// How every candidate's actor starts: `teacher` (distilled from the
    /// scenario's teacher, then fine-tuned with the candidate's reward;
    /// the base policy is the game's unless `--base` sets it) or `scratch`
    /// (default: the config's, else teacher; scratch with `--base greedy`).
    #[arg(long, value_enum)]
    init: Option<InitArg>,
    /// Convergence threshold on the benchmark MSE (eq. 7).
    #[arg(long)]
    epsilon: Option<f64>,
    /// Seed of the run.
    #[arg(long)]
    seed: Option<u64>,
    /// Candidates trained at once (default: the cores).
    #[arg(long)]
    workers: Option<usize>,
    /// Ablation: no knowledge retrieval.
    #[arg(long)]
    no_rag: bool,
    /// Ablation: generation 0 only.
    #[arg(long)]
    no_evolution: bool,
    /// Leave out the shipped documents that retell the paper's converged
    /// rewards, so retrieval cannot hand the designer the known answer.
    #[arg(long)]
    no_paper_answers: bool,
    /// TOML file of evolve settings (fields of EvolveConfig, `[train]` for training).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Folder of prompt templates replacing the built-in ones.
    #[arg(long)]
    prompts: Option<PathBuf>,
    /// Extra knowledge folder (repeatable).
    #[arg(long)]
    docs: Vec<PathBuf>,
    /// Run directory (default runs/evolve__{scenario}__{seed}__{time}).
    #[arg(long, conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Continue the run in this directory with its recorded settings.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Print the outcome as JSON.
    #[arg(long)]
    json: bool,
    /// Print the settings the run would use (the config file's, the flags
    /// over them) as a config file, and run nothing.
    #[arg(long, conflicts_with = "resume")]
    print_config: bool,
    #[command(flatten)]
    executor: ExecutorArgs,
}

/// A failed run's error, with how to go on if a disk refused a write.
fn resumable(e: anyhow::Error, dir: &std::path::Path) -> anyhow::Error {
    corral_evolve::run_dir::disk_fault(e, dir, &format!("corral evolve --resume {}", dir.display()))
}

pub fn run(a: &Args) -> Result<()> {
    let outcome = if let Some(dir) = &a.resume {
        let recorded = read_json::<EvolveManifest>(&EvolveDir::new(dir).manifest())
            .with_context(|| format!("{} is not a run to resume", dir.display()))?
            .config;
        let settings = a.executor.settings(Some(recorded.executor.clone()))?;
        let executor = executor::connect(&settings, recorded.workers)?;
        evolve(
            &EvolveConfig::default(),
            dir,
            true,
            a.json,
            executor.as_ref(),
        )
        .map_err(|e| resumable(e, dir))?
    } else {
        let cfg = config(a)?;
        if a.print_config {
            print!("{}", toml::to_string(&cfg)?);
            return Ok(());
        }
        let dir = a.out.clone().unwrap_or_else(|| {
            let name = cfg.scenario.replace(['/', '.'], "_");
            naming::timestamped_run(&format!("evolve__{name}__{}", cfg.seed))
        });
        let executor = executor::connect(&a.executor.settings(None)?, cfg.workers)?;
        evolve(&cfg, &dir, false, a.json, executor.as_ref()).map_err(|e| resumable(e, &dir))?
    };
    if a.json {
        println!("{}", serde_json::to_string(&outcome)?);
    } else {
        print!("{}", summary(&outcome));
        println!("run {}", outcome.dir.display());
        println!("report {}", outcome.dir.join("report.html").display());
        println!(
            "final reward {}, actor {}",
            outcome.dir.join("final/reward.rhai").display(),
            outcome.dir.join("final/actor.crla").display()
        );
    }
    Ok(())
}

/// The config file's settings (or the defaults) with the flags over them;
/// refuses an HTTPS endpoint without its API key before any work starts.
fn config(a: &Args) -> Result<EvolveConfig> {
    let mut cfg: EvolveConfig = match &a.config {
        Some(path) => load_toml(path, "evolve config")?,
        None => EvolveConfig::default(),
    };
    if let Some(sc) = &a.scenario {
        cfg.scenario.clone_from(sc);
        // A new scenario drops the default evader unless one is given.
        cfg.evader = None;
    }
    if let Some(e) = a.evader {
        cfg.evader = Some(e.into());
    }
    if cfg.evader.is_none() {
        cfg.evader = default_evader(&cfg.scenario);
    }
    if let Some(p) = a.llm_preset {
        let p = &llm::PRESETS[p as usize];
        cfg.llm.base_url = p.base_url.into();
        cfg.llm.model = p.model.into();
        cfg.llm.api_key_env = p.api_key_env.into();
        cfg.llm.context_tokens = None;
        if !p.priced {
            cfg.llm.usd_per_million_input = 0.0;
            cfg.llm.usd_per_million_cached_input = 0.0;
            cfg.llm.usd_per_million_output = 0.0;
        }
        cfg.designer = DesignerKind::Llm;
    }
    if let Some(url) = &a.llm_url {
        cfg.llm.base_url.clone_from(url);
        // Another server: its context is asked again.
        cfg.llm.context_tokens = None;
        cfg.designer = DesignerKind::Llm;
    }
    if let Some(n) = a.llm_context {
        cfg.llm.context_tokens = Some(n);
    }
    if let Some(n) = a.llm_max_tokens {
        cfg.llm.max_tokens = n;
    }
    if let Some(t) = a.llm_timeout {
        cfg.llm.timeout_s = t;
    }
    if let Some(t) = a.llm_temperature {
        cfg.llm.temperature = t;
    }
    if let Some(d) = a.designer {
        cfg.designer = d;
    }
    if let Some(m) = &a.llm_model {
        cfg.llm.model.clone_from(m);
    }
    if let Some(k) = &a.llm_key_env {
        cfg.llm.api_key_env.clone_from(k);
    }
    cfg.recorded = a.recorded.clone().or(cfg.recorded);
    if let Some(r) = a.review {
        cfg.review = r;
    }
    let set = |slot: &mut usize, v: Option<usize>| {
        if let Some(v) = v {
            *slot = v;
        }
    };
    set(&mut cfg.generations, a.generations);
    set(&mut cfg.candidates, a.candidates);
    set(&mut cfg.trials, a.trials);
    set(&mut cfg.workers, a.workers);
    set(&mut cfg.max_reviews, a.max_reviews);
    if let Some(s) = a.env_steps {
        cfg.train.env_steps = s;
    }
    set_learner(&mut cfg.train, a.algo, a.base, a.init);
    if let Some(e) = a.epsilon {
        cfg.epsilon = e;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    if a.no_rag {
        cfg.rag = false;
    }
    if a.no_evolution {
        cfg.generations = 1;
    }
    if a.no_paper_answers {
        cfg.paper_answers = false;
    }
    cfg.prompts = a.prompts.clone().or(cfg.prompts);
    cfg.docs.extend(a.docs.iter().cloned());
    if (cfg.designer == DesignerKind::Llm || cfg.review == ReviewerKind::Llm)
        && cfg.llm.base_url.starts_with("https://")
        && std::env::var_os(&cfg.llm.api_key_env).is_none()
    {
        anyhow::bail!(
            "the llm designer or reviewer at {} needs an API key in ${} (or run offline: --designer offline --review offline)",
            cfg.llm.base_url,
            cfg.llm.api_key_env
        );
    }
    Ok(cfg)
}
