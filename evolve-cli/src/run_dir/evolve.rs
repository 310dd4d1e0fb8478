//! An evolution run's directory: the manifest (how the run is made), the
//! retrieved knowledge, the benchmark set, the designer's ledger and cache,
//! one folder per candidate (`iter-{it:02}/cand-{c}`: prompts, replies, the
//! program, its result, its training), one summary per generation, and at
//! the end the winner (`final/`), the outcome, `summary.md` and the report.

use super::Provenance;
use super::job::ExecutorSettings;
use super::train::TrainDir;
use crate::llm;
use anyhow::{Result, bail};
use corral_core::{BasePolicy, EvaderKind};
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::sim::eval::EvalResult;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

directory!(
    /// The paths of one evolution run.
    EvolveDir
);

impl EvolveDir {
    /// `manifest.json`: an [`EvolveManifest`].
    #[must_use]
    pub fn manifest(&self) -> PathBuf {
        self.0.join("manifest.json")
    }

    /// `knowledge.json`: a [`KnowledgeRecord`].
    #[must_use]
    pub fn knowledge(&self) -> PathBuf {
        self.0.join("knowledge.json")
    }

    /// `benchmark.json`: the analyzer's fixed benchmark states (eq. 7).
    #[must_use]
    pub fn benchmark(&self) -> PathBuf {
        self.0.join("benchmark.json")
    }

    /// `ledger.json`: the designer's spending over every process of the run.
    #[must_use]
    pub fn ledger(&self) -> PathBuf {
        self.0.join("ledger.json")
    }

    /// `llm-cache/`: the model's replies by request, so nothing is asked twice.
    #[must_use]
    pub fn llm_cache(&self) -> PathBuf {
        self.0.join("llm-cache")
    }

    /// Candidate `c` of generation `it`.
    #[must_use]
    pub fn candidate(&self, it: usize, c: usize) -> CandidateDir {
        self.candidate_at(&candidate_label(it, c))
    }

    /// The candidate with `label` (`iter-01/cand-2`), as results name it.
    #[must_use]
    pub fn candidate_at(&self, label: &str) -> CandidateDir {
        CandidateDir::new(self.0.join(label))
    }

    /// `iter-{it:02}/summary.json`: generation `it`'s [`Generation`].
    #[must_use]
    pub fn generation(&self, it: usize) -> PathBuf {
        self.0.join(format!("iter-{it:02}/summary.json"))
    }

    /// `final/`: the winning reward, its actor and its recording.
    #[must_use]
    pub fn final_dir(&self) -> PathBuf {
        self.0.join("final")
    }

    /// `final/reward.rhai`.
    #[must_use]
    pub fn final_reward(&self) -> PathBuf {
        self.final_dir().join("reward.rhai")
    }

    /// `final/actor.crla`.
    #[must_use]
    pub fn final_actor(&self) -> PathBuf {
        self.final_dir().join("actor.crla")
    }

    /// `final/episodes.mcap`.
    #[must_use]
    pub fn final_episodes(&self) -> PathBuf {
        self.final_dir().join("episodes.mcap")
    }

    /// `outcome.json`: the [`Outcome`].
    #[must_use]
    pub fn outcome(&self) -> PathBuf {
        self.0.join("outcome.json")
    }

    /// `summary.md`: the table printed at the end.
    #[must_use]
    pub fn summary(&self) -> PathBuf {
        self.0.join("summary.md")
    }

    /// `report.html`.
    #[must_use]
    pub fn report(&self) -> PathBuf {
        self.0.join("report.html")
    }
}

/// A candidate's label: `iter-{it:02}/cand-{c}`.
#[must_use]
pub fn candidate_label(it: usize, c: usize) -> String {
    format!("iter-{it:02}/cand-{c}")
}

directory!(
    /// The paths of one candidate.
    CandidateDir
);

impl CandidateDir {
    /// `prompt-{attempt}.json`: what the designer was sent.
    #[must_use]
    pub fn prompt(&self, attempt: usize) -> PathBuf {
        self.0.join(format!("prompt-{attempt}.json"))
    }

    /// `reply-{attempt}.json`: the designer's [`Reply`].
    #[must_use]
    pub fn reply(&self, attempt: usize) -> PathBuf {
        self.0.join(format!("reply-{attempt}.json"))
    }

    /// `program.rhai`: the program that passed its checks.
    #[must_use]
    pub fn program(&self) -> PathBuf {
        self.0.join("program.rhai")
    }

    /// `genome.json`: the program's genome, when its designer keeps one.
    #[must_use]
    pub fn genome(&self) -> PathBuf {
        self.0.join("genome.json")
    }

    /// `result.json`: the [`CandidateResult`]; a candidate with one is final.
    #[must_use]
    pub fn result(&self) -> PathBuf {
        self.0.join("result.json")
    }

    /// `review-{attempt}.json`: the [`Review`] of reply `attempt`'s program.
    #[must_use]
    pub fn review(&self, attempt: usize) -> PathBuf {
        self.0.join(format!("review-{attempt}.json"))
    }

    /// `designer-error.json`: a designer that could not answer (asked again
    /// on resume).
    #[must_use]
    pub fn designer_error(&self) -> PathBuf {
        self.0.join("designer-error.json")
    }

    /// `train/`: the candidate's training run.
    #[must_use]
    pub fn train(&self) -> TrainDir {
        TrainDir::new(self.0.join("train"))
    }

    /// `episodes.mcap`: the first evaluation episodes, recorded.
    #[must_use]
    pub fn episodes(&self) -> PathBuf {
        self.0.join("episodes.mcap")
    }
}

/// Which designer writes the programs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DesignerKind {
    /// The knowledge-grounded evolutionary designer: no network.
    Offline,
    /// An OpenAI-compatible chat model.
    Llm,
    /// The replies of a recorded run (`replay` in runs made before the
    /// name changed).
    #[serde(alias = "replay")]
    #[value(alias = "replay")]
    Recorded,
}

impl fmt::Display for DesignerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Offline => "offline",
            Self::Llm => "llm",
            Self::Recorded => "recorded",
        })
    }
}

/// Who reviews a program before it trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ReviewerKind {
    /// Checks that run the program on the real game, incentive test
    /// included: no network.
    Offline,
    /// The paper's three-step review by the run's chat model.
    Llm,
    /// No review: every program that passes its contract checks trains.
    Off,
}

impl ReviewerKind {
    /// The reviewer of runs recorded before the review existed.
    #[must_use]
    pub fn recorded_before_review() -> Self {
        Self::Off
    }
}

impl fmt::Display for ReviewerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Offline => "offline",
            Self::Llm => "llm",
            Self::Off => "off",
        })
    }
}

/// The three steps of the review (the paper's Section III-C).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReviewStep {
    /// Syntax and the reward contract.
    Format,
    /// Game-specific information the program ignores.
    Game,
    /// A misunderstood task: what the program pays for.
    Task,
}

impl ReviewStep {
    /// The three, in order.
    pub const ALL: [Self; 3] = [Self::Format, Self::Game, Self::Task];

    /// `step 2 (the game)`.
    #[must_use]
    pub fn title(self) -> &'static str {
        match self {
            Self::Format => "step 1 (format)",
            Self::Game => "step 2 (the game)",
            Self::Task => "step 3 (the task)",
        }
    }
}

/// One step's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepVerdict {
    /// Which step.
    pub step: ReviewStep,
    /// Whether the program passes it.
    pub passed: bool,
    /// What was found, one sentence each (the reasons, when it fails).
    pub notes: Vec<String>,
    /// The components the failure is blamed on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub blamed: Vec<String>,
}

/// One non-capturing script against greedy pursuit from the same states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScriptReturn {
    /// `ring`, `circle`, `shadow` or `still`.
    pub script: String,
    /// The team's discounted return for going on with the script to the
    /// step limit, mean over the branch points.
    pub hold: f64,
    /// The same for switching to greedy pursuit there, to capture.
    pub capture: f64,
    /// Both per component, in the program's order: (name, hold, capture).
    pub components: Vec<(String, f64, f64)>,
    /// Branch points compared: the start of the hover and two later steps
    /// of each game, where greedy pursuit went on to catch every evader.
    pub branches: usize,
}

/// The incentive test (step 3 of the offline review): discounted returns
/// for catching against those for not catching.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Incentive {
    /// The learner's discount.
    pub gamma: f64,
    /// The median step at which the scripts that close in (`ring`,
    /// `circle`, `shadow`) started hovering.
    pub hover_step: Option<usize>,
    /// Each non-capturing script.
    pub scripts: Vec<ScriptReturn>,
}

/// A reviewer's verdict on one program.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Review {
    /// `offline` or the model.
    pub reviewer: String,
    /// The program may train.
    pub passed: bool,
    /// The three steps.
    pub steps: Vec<StepVerdict>,
    /// The incentive test's returns (offline reviewer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incentive: Option<Incentive>,
    /// The model's reply, as written (LLM reviewer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reply: Option<String>,
    /// Why there is no verdict: the model's review could not be read after
    /// its repairs, so the program trains unreviewed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unreadable: Option<String>,
}

impl Review {
    /// The failed steps' reasons, as the designer and the report read them.
    #[must_use]
    pub fn reasons(&self) -> String {
        self.steps
            .iter()
            .filter(|s| !s.passed)
            .map(|s| format!("{}: {}", s.step.title(), s.notes.join(" ")))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Every component a failed step blames, once each.
    #[must_use]
    pub fn blamed(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for b in self
            .steps
            .iter()
            .filter(|s| !s.passed)
            .flat_map(|s| &s.blamed)
        {
            if !out.contains(b) {
                out.push(b.clone());
            }
        }
        out
    }
}

/// How an evolution run was made.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvolveManifest {
    /// Command, commit, versions, scenario.
    #[serde(flatten)]
    pub provenance: Provenance,
    /// The run's settings, reread on `--resume`.
    pub config: EvolveConfig,
}

/// `knowledge.json`: what was retrieved, and the chunks the designer got.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct KnowledgeRecord {
    /// The queries and their hits, or why there was no retrieval.
    pub retrieval: Retrieval,
    /// The chunks, in the order the designer saw them.
    pub chunks: Vec<Knowledge>,
}

/// How the knowledge was retrieved.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Retrieval {
    /// Why nothing was retrieved (`off (--no-rag)`).
    Off(String),
    /// The queries asked.
    Queries {
        /// The dense ranking's state (model loaded, cached, unavailable).
        dense: String,
        /// Each query and the chunks it returned.
        queries: Vec<RetrievalQuery>,
    },
}

/// One retrieval query and the ids of the chunks it returned, best first.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RetrievalQuery {
    /// The chunk ids.
    pub hits: Vec<String>,
    /// The query.
    pub query: String,
}

/// What became of a candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CandidateStatus {
    /// Trained and evaluated.
    Trained,
    /// No usable program after the repairs.
    Invalid,
    /// Its program failed the review in every round: never trained.
    Rejected,
    /// The designer could not answer (asked again on resume).
    Unanswered,
    /// Training stopped with an error.
    Failed,
}

impl fmt::Display for CandidateStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Trained => "trained",
            Self::Invalid => "invalid",
            Self::Rejected => "rejected",
            Self::Unanswered => "unanswered",
            Self::Failed => "failed",
        })
    }
}

/// An LLM endpoint as the run records it (the key stays in the environment).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LlmSettings {
    /// Base URL of the OpenAI-compatible API.
    pub base_url: String,
    /// Model name.
    pub model: String,
    /// Environment variable holding the API key.
    pub api_key_env: String,
    /// Sampling temperature.
    pub temperature: f64,
    /// Longest reply.
    pub max_tokens: u32,
    /// Seconds per attempt.
    pub timeout_s: f64,
    /// Retries on 429, 5xx and transport faults.
    pub max_retries: u32,
    /// First backoff between retries, doubling (a Retry-After header wins).
    pub backoff_s: f64,
    /// Price of a million prompt tokens, for the ledger.
    pub usd_per_million_input: f64,
    /// Price of a million completion tokens.
    pub usd_per_million_output: f64,
    /// Price of a million prompt tokens served from the server's cache.
    pub usd_per_million_cached_input: f64,
    /// The model's context in tokens (`--llm-context`); a new run without
    /// one asks the server and records what it used here.
    pub context_tokens: Option<u32>,
}

impl Default for LlmSettings {
    fn default() -> Self {
        let d = llm::LlmConfig::deepseek();
        Self {
            base_url: d.base_url,
            model: d.model,
            api_key_env: d.api_key_env,
            temperature: d.temperature,
            max_tokens: d.max_tokens,
            timeout_s: d.timeout.as_secs_f64(),
            max_retries: d.max_retries,
            backoff_s: d.backoff.as_secs_f64(),
            usd_per_million_input: d.usd_per_million_input,
            usd_per_million_output: d.usd_per_million_output,
            usd_per_million_cached_input: d.usd_per_million_cached_input,
            context_tokens: d.context_tokens,
        }
    }
}

/// How a run is made; recorded in its manifest and reread on `--resume`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EvolveConfig {
    /// Scenario preset or TOML file.
    pub scenario: String,
    /// Evader strategy for short preset names.
    pub evader: Option<EvaderKind>,
    /// Who writes the programs.
    pub designer: DesignerKind,
    /// The endpoint, for `llm`.
    pub llm: LlmSettings,
    /// The recorded run, for the `recorded` designer.
    #[serde(alias = "replay")]
    pub recorded: Option<PathBuf>,
    /// Generations at most (`iterations` in runs and files written before
    /// the name was made one).
    #[serde(alias = "iterations")]
    pub generations: usize,
    /// Candidates per generation.
    pub candidates: usize,
    /// Repair requests per candidate at most.
    pub max_repairs: usize,
    /// Who reviews each program before it trains. Runs recorded before the
    /// review read as `off`.
    #[serde(default = "ReviewerKind::recorded_before_review")]
    pub review: ReviewerKind,
    /// Times a candidate whose program fails its review is sent back to the
    /// designer at most; then it is rejected.
    pub max_reviews: usize,
    /// Convergence threshold on eq. 7's MSE.
    pub epsilon: f64,
    /// Seed of everything.
    pub seed: u64,
    /// Evaluation trials per candidate.
    pub trials: usize,
    /// Candidates trained at once.
    pub workers: usize,
    /// Retrieve knowledge (off: the "evolution without retrieval" ablation).
    pub rag: bool,
    /// Retrieve from the shipped documents that retell the paper's converged
    /// rewards ([`crate::rag::PAPER_ANSWERS`]; off: `--no-paper-answers`).
    pub paper_answers: bool,
    /// Chunks retrieved for the task.
    pub knowledge_k: usize,
    /// Extra knowledge folders.
    pub docs: Vec<PathBuf>,
    /// Prompt templates folder (defaults built in).
    pub prompts: Option<PathBuf>,
    /// Training settings of every candidate (its seed is derived per candidate).
    pub train: TrainConfig,
    /// Where the candidates trained (`--executor`); a resumed run may
    /// continue on another.
    pub executor: ExecutorSettings,
}

impl Default for EvolveConfig {
    fn default() -> Self {
        Self {
            scenario: "3v1".into(),
            evader: Some(EvaderKind::Greedy),
            designer: DesignerKind::Offline,
            llm: LlmSettings::default(),
            recorded: None,
            generations: 4,
            candidates: 4,
            max_repairs: 3,
            review: ReviewerKind::Offline,
            max_reviews: 2,
            epsilon: 1e-3,
            seed: 0,
            trials: 1000,
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            rag: true,
            paper_answers: true,
            knowledge_k: 6,
            docs: Vec::new(),
            prompts: None,
            train: TrainConfig::default(),
            executor: ExecutorSettings::Local,
        }
    }
}

impl EvolveConfig {
    /// Checks the settings, naming the first that cannot work.
    pub fn validate(&self) -> Result<()> {
        let checks = [
            (self.generations >= 1, "generations", "must be at least 1"),
            (self.candidates >= 1, "candidates", "must be at least 1"),
            (self.trials >= 1, "trials", "must be at least 1"),
            (self.workers >= 1, "workers", "must be at least 1"),
            (self.epsilon >= 0.0, "epsilon", "must be zero or positive"),
            (
                self.llm.timeout_s.is_finite()
                    && self.llm.timeout_s > 0.0
                    && self.llm.timeout_s <= 3600.0,
                "llm.timeout_s",
                "must be a positive number of seconds, at most 3600",
            ),
            (
                self.llm.backoff_s.is_finite() && (0.0..=60.0).contains(&self.llm.backoff_s),
                "llm.backoff_s",
                "must be between 0 and 60 seconds",
            ),
            (
                self.llm.temperature.is_finite() && (0.0..=2.0).contains(&self.llm.temperature),
                "llm.temperature",
                "must be between 0 and 2",
            ),
        ];
        if let Some((_, field, why)) = checks.iter().find(|(ok, _, _)| !ok) {
            bail!("invalid evolve setting `{field}`: {why}");
        }
        self.train.validate()
    }
}

/// What became of one candidate.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CandidateResult {
    /// `iter-01/cand-2`.
    pub label: String,
    /// What became of it.
    pub status: CandidateStatus,
    /// Why it is not trained.
    pub error: Option<String>,
    /// Replies it took.
    pub attempts: usize,
    /// Its programs that failed their review (sent back, or rejected).
    #[serde(default)]
    pub review_failures: usize,
    /// Its evaluation.
    pub eval: Option<EvalResult>,
    /// The analyzer's report.
    pub analysis: Option<Analysis>,
    /// Seconds of training.
    pub train_seconds: f64,
}

/// One generation's outcome.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Generation {
    /// Generation index.
    pub iteration: usize,
    /// Its candidates.
    pub candidates: Vec<CandidateResult>,
    /// Its best trained candidate.
    pub best: Option<String>,
    /// The best so far over all generations.
    pub best_so_far: Option<String>,
    /// Eq. 7 between this generation's best and the previous one's.
    pub mse: Option<f64>,
    /// The loop stops here.
    pub converged: bool,
}

/// What a finished run leaves.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Outcome {
    /// The run directory.
    pub dir: PathBuf,
    /// Every generation.
    pub generations: Vec<Generation>,
    /// The designer that wrote the programs (of the last process, on resume).
    pub designer: String,
    /// The winning candidate.
    pub best: String,
    /// Its evaluation.
    pub best_eval: EvalResult,
    /// Generation 0's best, for comparison.
    pub first_eval: Option<EvalResult>,
    /// Greedy pursuit (eq. 9) on the same trials, for scale.
    pub greedy: EvalResult,
    /// Token and cost ledger of the designer, if it calls a model.
    pub ledger: Option<llm::Ledger>,
}

/// The game the reward is for.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Task {
    /// Scenario name (`3v1_greedy`, ...).
    pub scenario: String,
    /// Pursuers.
    pub pursuers: usize,
    /// Evaders.
    pub evaders: usize,
    /// Evader strategy.
    pub evader: EvaderKind,
    /// Obstacles in the arena.
    pub obstacles: usize,
    /// Capture radius.
    pub capture_radius: f32,
    /// Steps per episode.
    pub step_limit: usize,
    /// What the trained actors' outputs become (runs recorded before it:
    /// the command).
    #[serde(default)]
    pub actor: BasePolicy,
}

impl Task {
    /// The task of training actors of the form `actor` to play `named`.
    #[must_use]
    pub fn of(named: &corral_trainer::scenario_file::NamedScenario, actor: BasePolicy) -> Self {
        let sc = &named.scenario;
        let p = sc.params();
        Self {
            scenario: named.name.clone(),
            pursuers: sc.pursuers(),
            evaders: sc.evaders(),
            evader: p.evader,
            obstacles: sc.obstacles().len(),
            capture_radius: p.capture_radius,
            step_limit: p.step_limit,
            actor,
        }
    }

    /// What the reward trains, for prompts: the actors' form, and under a
    /// target choice why the reward should pay the team.
    #[must_use]
    pub fn learner(&self) -> &'static str {
        match self.actor {
            BasePolicy::None => {
                "Each pursuer's actor outputs its velocity command; it is trained with \
                 multi-agent reinforcement learning (MAPPO or MADDPG, one actor per pursuer or \
                 shared)."
            }
            BasePolicy::Greedy => {
                "Each pursuer's actor outputs a correction to greedy pursuit's command (a \
                 residual policy); it is trained with multi-agent reinforcement learning (MAPPO \
                 or MADDPG, one actor per pursuer or shared)."
            }
            BasePolicy::TargetChoice => {
                "Each pursuer's actor chooses which free evader its pursuer chases; the pursuer \
                 then flies at it at full speed, along the shortest route round any obstacle. \
                 The actors start as a copy of a planner that splits the team between the \
                 evaders, and MAPPO fine-tunes that choice with your reward. A term that pays \
                 each pursuer for closing on its nearest evader teaches every pursuer to chase \
                 the nearest one, which undoes the split: pay the team (captures, time, \
                 spacing) rather than each pursuer's distance."
            }
        }
    }

    /// One line for prompts and queries.
    pub fn describe(&self) -> String {
        format!(
            "{} pursuers against {} {} evader{} ({} obstacles); capture within {} in {} steps",
            self.pursuers,
            self.evaders,
            self.evader.name(),
            if self.evaders == 1 { "" } else { "s" },
            self.obstacles,
            self.capture_radius,
            self.step_limit
        )
    }
}

/// The best program so far and what became of it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Parent {
    /// Where it came from (`iter-01/cand-2`).
    pub label: String,
    /// Its source.
    pub source: String,
    /// Its genome, from designers that keep one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub genome: Option<serde_json::Value>,
    /// Its evaluation.
    pub eval: EvalResult,
    /// The analyzer's report on its training.
    pub analysis: Analysis,
}

/// A retrieved knowledge chunk as the designer sees it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Knowledge {
    /// Chunk id.
    pub id: String,
    /// Heading path.
    pub heading: String,
    /// Text.
    pub text: String,
}

/// A designer's answer.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Reply {
    /// The reply as written, program and all.
    pub text: String,
    /// Tokens sent (0 for designers without a model).
    pub prompt_tokens: u64,
    /// Tokens received.
    pub completion_tokens: u64,
    /// Served from a cache, at no cost.
    pub cached: bool,
    /// Of the tokens sent, those the server served from its prefix cache.
    #[serde(default)]
    pub cached_prompt_tokens: u64,
    /// The model stopped at its token limit: the reply is cut off.
    #[serde(default)]
    pub truncated: bool,
    /// The program's genome, from designers that evolve one (the offline
    /// designer); kept as `genome.json` beside the program.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub genome: Option<serde_json::Value>,
}

/// Below this F(r) a component rarely speaks to the learner.
pub const SPARSE: f64 = 0.05;

/// One component over training.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ComponentStats {
    /// Its name.
    pub name: String,
    /// Its sum per episode (over steps and pursuers), sampled evenly over training.
    pub samples: Vec<f64>,
    /// Largest, mean and smallest episode sum.
    pub max: f64,
    /// Mean episode sum.
    pub mean: f64,
    /// Smallest episode sum.
    pub min: f64,
    /// F(r): share of pursuer-steps at which it was non-zero.
    pub sparsity: f64,
    /// Its share of the summed magnitudes of all components.
    pub share: f64,
    /// Standard deviation of its episode sums over their mean magnitude.
    pub relative_std: f64,
}

/// The analyzer's report on one training run.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Analysis {
    /// Training episodes read.
    pub episodes: usize,
    /// Per component.
    pub components: Vec<ComponentStats>,
    /// F(r) of the total reward.
    pub total_sparsity: f64,
    /// Mean over episodes of the within-episode variance of the team's step reward (eq. 6).
    pub mean_variance: f64,
    /// Mean over episodes of the largest step-to-step change, in standard deviations.
    pub jump_ratio: f64,
    /// Success rate of the last fifth of training episodes.
    pub late_success: f64,
    /// The team's mean episode return, sampled over training.
    pub returns: Vec<f64>,
    /// What looks wrong, in words for the designer.
    pub flags: Vec<String>,
    /// Eq. 7 against the previous generation's best, once known.
    pub mse_vs_previous: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs made while the recorded designer was called `replay` still read.
    #[test]
    fn the_recorded_designer_reads_under_its_old_name() {
        let old: EvolveConfig =
            toml::from_str("designer = \"replay\"\nreplay = \"runs/old\"\n").unwrap();
        assert_eq!(old.designer, DesignerKind::Recorded);
        assert_eq!(old.recorded, Some(PathBuf::from("runs/old")));
        let json = serde_json::to_string(&old).unwrap();
        assert!(json.contains("\"designer\":\"recorded\"") && json.contains("\"recorded\":"));
    }
}
