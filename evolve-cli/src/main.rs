//! `corral`: the command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use corral_core::{Actor, EvaderKind, Scenario, ScenarioParams};
use corral_evolve::run_dir::evolve::DesignerKind;
use corral_evolve::{demo, rag, run};
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::scenario_file;
use corral_trainer::sim::eval::{EvalResult, Policy};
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
    /// Design a reward by evolution: retrieve, design, check, train, evaluate, feed back.
    Evolve(Box<EvolveArgs>),
    /// Remake the paper's tables: every method in every cell, several seeds.
    Experiment(Box<ExperimentArgs>),
    /// The knowledge base the designer retrieves from.
    Knowledge {
        #[command(subcommand)]
        command: KnowledgeCommand,
        #[command(flatten)]
        base: KnowledgeArgs,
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
        /// Also record the first trials as an MCAP file for Foxglove.
        #[arg(long, value_name = "FILE.mcap")]
        record: Option<PathBuf>,
        /// Trials recorded with --record.
        #[arg(long, default_value_t = 3, requires = "record")]
        record_episodes: usize,
        /// Reward whose components the recording logs: `expert` or a program file.
        #[arg(long, default_value = "expert", requires = "record")]
        reward: String,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Summarise an MCAP recording: scenario, agents, steps and captures per episode.
    Replay {
        /// The recording (from `corral eval --record` or an evolution run).
        file: PathBuf,
    },
    /// Write the HTML report of an evolution run (RUN_DIR/report.html).
    Report {
        /// The run directory.
        run_dir: PathBuf,
        /// Where to write it (default RUN_DIR/report.html).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write every figure into this folder, as SVG and PNG.
        #[arg(long)]
        figures: Option<PathBuf>,
    },
    /// Re-export an actor file, quantised to int8 (format version 2) with
    /// activation ranges calibrated on episodes the float actor plays.
    Export {
        /// The float actor file.
        actor: PathBuf,
        /// Quantisation; without it the actor is checked and copied as it is.
        #[arg(long, value_enum)]
        quantize: Option<Quantize>,
        /// Output file.
        #[arg(short, long)]
        out: PathBuf,
        /// Calibration scenario, a preset or TOML file (default: the one the
        /// actor records; needed for actors that observe obstacles).
        #[arg(long)]
        scenario: Option<String>,
        /// Episodes to calibrate on.
        #[arg(long, default_value_t = 200)]
        calibration_episodes: usize,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Quantize {
    /// TFLite Micro's int8 scheme: per-channel weights, per-tensor activations.
    Int8,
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

#[derive(Clone, Copy, ValueEnum)]
enum TableArg {
    /// Table I: 3v1 and 4v2, nonlinear and greedy evaders.
    Table1,
    /// Table II: 4v2 among obstacles.
    Table2,
}

#[derive(clap::Args)]
struct ExperimentArgs {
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
    /// Generations of the evolving rows.
    #[arg(long, conflicts_with = "resume")]
    iterations: Option<usize>,
    /// Candidates per generation.
    #[arg(long, conflicts_with = "resume")]
    candidates: Option<usize>,
    /// Units (method, cell, seed) run at once (default: the cores).
    #[arg(long, conflicts_with = "resume")]
    workers: Option<usize>,
    /// Reward designer of the evolving rows.
    #[arg(long, value_enum, conflicts_with = "resume")]
    designer: Option<DesignerKind>,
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
}

fn experiment(a: &ExperimentArgs) -> Result<()> {
    use corral_evolve::experiment::{ExperimentConfig, Method, Start, TableId, run};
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
        (run(start, dir, &log)?, dir.clone())
    } else {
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
        if let Some(v) = a.iterations {
            cfg.iterations = v;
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
        let dir = a.out.clone().unwrap_or_else(|| {
            if a.quick {
                let time = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs());
                PathBuf::from(format!("runs/{}-quick__{time}", id.name()))
            } else {
                PathBuf::from("results").join(id.name())
            }
        });
        (run(Start::New(&cfg), &dir, &log)?, dir)
    };
    print!("{}", table.markdown());
    println!("\nresults in {}", dir.display());
    Ok(())
}

#[derive(clap::Args)]
struct EvolveArgs {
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
    /// The recorded run whose replies `--designer replay` reuses.
    #[arg(long)]
    replay: Option<PathBuf>,
    /// Generations at most.
    #[arg(long)]
    iterations: Option<usize>,
    /// Candidates per generation.
    #[arg(long)]
    candidates: Option<usize>,
    /// Transitions to train each candidate for.
    #[arg(long)]
    env_steps: Option<u64>,
    /// Evaluation trials per candidate.
    #[arg(long)]
    trials: Option<usize>,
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
}

fn evolve(a: &EvolveArgs) -> Result<()> {
    use corral_evolve::evolve::{evolve, summary};
    use corral_evolve::run_dir::evolve::EvolveConfig;
    let outcome = if let Some(dir) = &a.resume {
        evolve(&EvolveConfig::default(), dir, true, a.json)?
    } else {
        let mut cfg: EvolveConfig = match &a.config {
            Some(path) => toml::from_str(
                &std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?,
            )
            .with_context(|| format!("reading evolve config {}", path.display()))?,
            None => EvolveConfig::default(),
        };
        if let Some(sc) = &a.scenario {
            cfg.scenario.clone_from(sc);
            // A new scenario drops the default evader unless one is given.
            cfg.evader = None;
        }
        if let Some(e) = a.evader {
            cfg.evader = Some(match e {
                Evader::Greedy => "greedy".to_string(),
                Evader::Nonlinear => "nonlinear".to_string(),
            });
        }
        if cfg.evader.is_none() && !cfg.scenario.contains('-') && !cfg.scenario.ends_with(".toml") {
            cfg.evader = Some("greedy".into());
        }
        if let Some(url) = &a.llm_url {
            cfg.llm.base_url.clone_from(url);
            cfg.designer = DesignerKind::Llm;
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
        cfg.replay = a.replay.clone().or(cfg.replay);
        let set = |slot: &mut usize, v: Option<usize>| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        set(&mut cfg.iterations, a.iterations);
        set(&mut cfg.candidates, a.candidates);
        set(&mut cfg.trials, a.trials);
        set(&mut cfg.workers, a.workers);
        if let Some(s) = a.env_steps {
            cfg.train.env_steps = s;
        }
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
            cfg.iterations = 1;
        }
        cfg.prompts = a.prompts.clone().or(cfg.prompts);
        cfg.docs.extend(a.docs.iter().cloned());
        if cfg.designer == DesignerKind::Llm
            && cfg.llm.base_url.starts_with("https://")
            && std::env::var_os(&cfg.llm.api_key_env).is_none()
        {
            anyhow::bail!(
                "the llm designer at {} needs an API key in ${} (or run offline: --designer offline)",
                cfg.llm.base_url,
                cfg.llm.api_key_env
            );
        }
        let time = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let dir = a.out.clone().unwrap_or_else(|| {
            let name = cfg.scenario.replace(['/', '.'], "_");
            PathBuf::from(format!("runs/evolve__{name}__{}__{time}", cfg.seed))
        });
        evolve(&cfg, &dir, false, a.json)?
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

#[derive(Subcommand)]
enum KnowledgeCommand {
    /// Chunk, index and embed the documents (cached) and list what was indexed.
    Build {
        /// Print every chunk (id, document, heading path, lines, text) as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Print the best chunks for a query: ids, heading paths, scores, text.
    Query {
        /// What to look for.
        text: String,
        /// Chunks to return.
        #[arg(short, default_value_t = 5)]
        k: usize,
        /// Ranking.
        #[arg(long, value_enum, default_value_t = RankMode::Fused)]
        mode: RankMode,
        /// Print the hits as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Recall@k and MRR of every ranking on a labelled query set.
    Eval {
        /// The query set (TOML).
        #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../knowledge/queries.toml"))]
        queries: PathBuf,
        /// The cut-off for recall.
        #[arg(short, default_value_t = 5)]
        k: usize,
        /// Print the figures as JSON.
        #[arg(long)]
        json: bool,
        /// Also list, for the fused ranking, each query with an answer
        /// outside the top k and where its answers ranked.
        #[arg(long, conflicts_with = "json")]
        misses: bool,
    },
}

#[derive(clap::Args)]
struct KnowledgeArgs {
    /// Also index this folder of Markdown or text files (repeatable).
    #[arg(long, global = true)]
    docs: Vec<PathBuf>,
    /// Leave out the documents shipped with Corral.
    #[arg(long, global = true)]
    no_shipped: bool,
    /// The embedding model's folder (default: $CORRAL_MODEL_DIR or models/all-MiniLM-L6-v2).
    #[arg(long, global = true)]
    model: Option<PathBuf>,
    /// Lexical retrieval only: do not load the model.
    #[arg(long, global = true)]
    lexical_only: bool,
    /// Where embeddings are cached (default: $CORRAL_CACHE_DIR or ~/.cache/corral).
    #[arg(long, global = true)]
    cache_dir: Option<PathBuf>,
}

impl KnowledgeArgs {
    /// Builds the base, reporting rejected files and a lexical fallback once.
    fn open(&self) -> Result<rag::KnowledgeBase> {
        let defaults = rag::Options::default();
        let mut dirs = if self.no_shipped {
            vec![]
        } else {
            defaults.dirs
        };
        dirs.extend(self.docs.iter().cloned());
        let options = rag::Options {
            dirs,
            model: (!self.lexical_only)
                .then(|| self.model.clone().or(defaults.model))
                .flatten(),
            cache_dir: self.cache_dir.clone().unwrap_or(defaults.cache_dir),
        };
        let base = rag::KnowledgeBase::build(&options)?;
        for w in base.warnings() {
            eprintln!("corral: {w}");
        }
        Ok(base)
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum RankMode {
    Fused,
    Lexical,
    Dense,
}

impl From<RankMode> for rag::Mode {
    fn from(m: RankMode) -> Self {
        match m {
            RankMode::Fused => rag::Mode::Fused,
            RankMode::Lexical => rag::Mode::Lexical,
            RankMode::Dense => rag::Mode::Dense,
        }
    }
}

fn knowledge(command: KnowledgeCommand, args: &KnowledgeArgs) -> Result<()> {
    let mut base = args.open()?;
    match command {
        KnowledgeCommand::Build { json: true } => {
            let v: Vec<_> = base
                .chunks()
                .iter()
                .map(|c| {
                    serde_json::json!({"id": c.id, "document": c.document,
                        "heading_path": c.heading_path, "lines": [c.lines.0, c.lines.1], "text": c.text})
                })
                .collect();
            println!("{}", serde_json::to_string_pretty(&v)?);
        }
        KnowledgeCommand::Build { json: false } => {
            for c in base.chunks() {
                println!(
                    "{:<64} {:>5} chars  {}",
                    c.id,
                    c.text.chars().count(),
                    c.heading_line()
                );
            }
            let docs: std::collections::BTreeSet<&str> =
                base.chunks().iter().map(|c| c.document.as_str()).collect();
            let dense = match &base.dense {
                rag::Dense::Cached(f) => format!("embeddings loaded from {}", f.display()),
                rag::Dense::Built(f) => format!("embeddings built, cached in {}", f.display()),
                rag::Dense::Unavailable(_) | rag::Dense::Off => "lexical only".to_string(),
            };
            println!(
                "{} chunks from {} documents in {:.0} ms; {dense}",
                base.chunks().len(),
                docs.len(),
                base.build_time.as_secs_f64() * 1e3
            );
            if !base.rejected.is_empty() {
                anyhow::bail!(
                    "{} files could not be indexed (see above)",
                    base.rejected.len()
                );
            }
        }
        KnowledgeCommand::Query {
            text,
            k,
            mode,
            json,
        } => {
            let hits = base.query(&text, k, mode.into())?;
            if json {
                let v: Vec<_> = hits
                    .iter()
                    .map(|h| {
                        serde_json::json!({"id": h.chunk.id, "heading_path": h.chunk.heading_path,
                            "score": h.score, "text": h.chunk.text})
                    })
                    .collect();
                println!("{}", serde_json::to_string_pretty(&v)?);
            }
            for (rank, h) in hits.iter().enumerate().filter(|_| !json) {
                println!(
                    "{}. {}  [{}]  score {:.4}\n{}\n",
                    rank + 1,
                    h.chunk.id,
                    h.chunk.heading_line(),
                    h.score,
                    h.chunk.text
                );
            }
        }
        KnowledgeCommand::Eval {
            queries,
            k,
            json,
            misses,
        } => {
            let set = rag::queries::load(&queries)?;
            let mut rows = Vec::new();
            // Each ranking without links, then with them when the base has any.
            for follow in [false, true] {
                if follow && !base.has_links() {
                    continue;
                }
                base.follow_links = follow;
                for (name, mode) in [
                    ("lexical", rag::Mode::Lexical),
                    ("dense", rag::Mode::Dense),
                    ("fused", rag::Mode::Fused),
                ] {
                    if mode != rag::Mode::Lexical && !base.has_dense() {
                        continue;
                    }
                    let name = if follow {
                        format!("{name}+links")
                    } else {
                        name.to_string()
                    };
                    rows.push((name, rag::queries::evaluate(&base, &set, mode, k)?));
                }
            }
            base.follow_links = true;
            if json {
                let v: serde_json::Map<_, _> = rows
                    .iter()
                    .map(|(n, s)| {
                        (
                            n.to_string(),
                            serde_json::json!({"recall": s.recall, "mrr": s.mrr, "hit": s.hit}),
                        )
                    })
                    .collect();
                println!("{}", serde_json::Value::Object(v));
            } else {
                println!("{} queries, {} chunks", set.len(), base.chunks().len());
                println!(
                    "{:<13} {:>9} {:>6} {:>6}",
                    "ranking",
                    format!("recall@{k}"),
                    "MRR",
                    format!("hit@{k}")
                );
                for (n, s) in rows {
                    println!("{n:<13} {:>9.3} {:>6.3} {:>6.3}", s.recall, s.mrr, s.hit);
                }
            }
            if misses {
                let mode = if base.has_dense() {
                    rag::Mode::Fused
                } else {
                    rag::Mode::Lexical
                };
                for o in rag::queries::outcomes(&base, &set, mode)? {
                    if o.ranks.iter().all(|r| r.is_some_and(|r| r < k)) {
                        continue;
                    }
                    println!("\n{}", o.query.text);
                    for (label, rank) in o.query.relevant.iter().zip(&o.ranks) {
                        let at = rank.map_or("-".to_string(), |r| (r + 1).to_string());
                        println!("  {at:>3}  {label}");
                    }
                }
            }
        }
    }
    Ok(())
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

fn replay(file: &std::path::Path) -> Result<()> {
    use corral_trainer::record::Recording;
    let rec = Recording::read_file(file)?;
    let sc = &rec.scenario.scenario;
    let a = &rec.about;
    println!(
        "{}: {} ({} pursuers, {} evaders, {} obstacles), {} episodes",
        file.display(),
        rec.scenario.name,
        sc.pursuers(),
        sc.evaders(),
        sc.obstacles().len(),
        rec.episodes.len()
    );
    println!("actor: {}", a.actor);
    let parts = if a.components.is_empty() {
        "no components".to_string()
    } else {
        a.components.join(", ")
    };
    println!("reward: {} ({parts})", a.reward);
    let (mut steps, mut captures, mut successes) = (0, 0, 0);
    for (k, e) in rec.episodes.iter().enumerate() {
        println!(
            "episode {k}: seed {}, {} steps, {} of {} evaders captured{}",
            e.seed,
            e.steps(),
            e.captures(),
            sc.evaders(),
            if e.success() { ", success" } else { "" }
        );
        steps += e.steps();
        captures += e.captures();
        successes += usize::from(e.success());
    }
    println!(
        "total: {steps} steps, {captures} captures, {successes} of {} episodes successful",
        rec.episodes.len()
    );
    Ok(())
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

/// Bars on the terminal, unless the output is JSON.
fn bars(json: bool) -> run::Bars<'static> {
    if json {
        run::Bars::Hidden
    } else {
        run::Bars::Terminal
    }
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
            let named = scenario.load()?;
            let reward = run::RewardChoice::load(&reward, &named)?;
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
            let outcome = run::train_run(&named, &reward, &cfg, &dir, trials, bars(json))?;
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
            use corral_trainer::reward::program::{CheckedProgram, Limits, sample_states};
            let named = scenario.load()?;
            let source = std::fs::read_to_string(&file)
                .with_context(|| format!("reading reward program {}", file.display()))?;
            let states = sample_states(&named.scenario, episodes, 0)?;
            match CheckedProgram::check(&source, Limits::default(), &states) {
                Ok(checked) => {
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
                }
                Err(e) => anyhow::bail!("{}: {e}", file.display()),
            }
        }
        Command::Evolve(args) => evolve(&args)?,
        Command::Replay { file } => replay(&file)?,
        Command::Report {
            run_dir,
            out,
            figures,
        } => {
            let out = out.unwrap_or_else(|| run_dir.join("report.html"));
            let bytes = corral_evolve::report::write(&run_dir, &out)?;
            println!("report {} ({bytes} bytes)", out.display());
            if let Some(dir) = figures {
                let files = corral_evolve::report::figures::export(&run_dir, &dir)?;
                println!("{} figure files in {}", files.len(), dir.display());
            }
        }
        Command::Experiment(args) => experiment(&args)?,
        Command::Export {
            actor,
            quantize,
            out,
            scenario,
            calibration_episodes,
        } => export(
            &actor,
            quantize,
            &out,
            scenario.as_deref(),
            calibration_episodes,
        )?,
        Command::Knowledge { command, base } => knowledge(command, &base)?,
        Command::Eval {
            scenario,
            actor,
            baseline,
            trials,
            record,
            record_episodes,
            reward,
            json,
        } => {
            let named = scenario.load()?;
            let record = |policy: Policy<'_>, who: &str| -> Result<()> {
                if let Some(path) = &record {
                    let reward = run::RewardChoice::load(&reward, &named)?;
                    run::record(&named, policy, &reward, who, record_episodes, path)?;
                    if !json {
                        println!("recorded {record_episodes} episodes in {}", path.display());
                    }
                }
                Ok(())
            };
            let result = if baseline.is_some() {
                record(Policy::Greedy, "greedy pursuit")?;
                run::evaluate(&named, Policy::Greedy, trials, bars(json))?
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
                let who: Vec<String> = actor.iter().map(|p| p.display().to_string()).collect();
                record(Policy::Actors(&actors), &who.join(", "))?;
                run::evaluate(&named, Policy::Actors(&actors), trials, bars(json))?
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

fn export(
    path: &std::path::Path,
    quantize: Option<Quantize>,
    out: &std::path::Path,
    scenario: Option<&str>,
    episodes: usize,
) -> Result<()> {
    let blob = std::fs::read(path).with_context(|| format!("reading actor {}", path.display()))?;
    let actor =
        Actor::parse(&blob).map_err(|e| anyhow::anyhow!("actor {}: {e}", path.display()))?;
    let written = match quantize {
        None => blob.clone(),
        Some(Quantize::Int8) => {
            let scenario = match scenario {
                Some(s) => scenario_file::load(s, None)?.scenario,
                None => Scenario::new(&actor.meta().scenario_params(), &[]).with_context(|| {
                    "the scenario the actor records is not playable without obstacles: \
                     give --scenario"
                })?,
            };
            let ranges = corral_trainer::export::quantize::calibrate(
                &actor,
                &scenario,
                episodes,
                corral_trainer::export::quantize::CALIBRATION_SEED,
            )?;
            let q = corral_trainer::export::quantize::quantize_actor(&actor, &ranges)?;
            println!(
                "int8 actor: {} bytes (float {}), calibrated on {} observations from {episodes} episodes",
                q.len(),
                blob.len(),
                ranges.observations
            );
            q
        }
    };
    std::fs::write(out, &written).with_context(|| format!("writing {}", out.display()))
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
