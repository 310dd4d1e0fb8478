//! How an evolution is made: its settings, recorded in the manifest and
//! reread on `--resume`, with who designs and who reviews.

use crate::llm;
use crate::run_dir::job::ExecutorSettings;
use anyhow::{Result, bail};
use corral_core::EvaderKind;
use corral_trainer::learn::train::TrainConfig;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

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
