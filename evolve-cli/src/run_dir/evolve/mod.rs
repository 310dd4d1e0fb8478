//! An evolution run's directory: the manifest (how the run is made), the
//! retrieved knowledge, the benchmark set, the designer's ledger and cache,
//! one folder per candidate (`iter-{it:02}/cand-{c}`: prompts, replies, the
//! program, its result, its training), one summary per generation, and at
//! the end the winner (`final/`), the outcome, `summary.md` and the report.

mod design;
mod review;
mod settings;

pub use design::{Analysis, ComponentStats, Knowledge, Parent, Reply, SPARSE, Task};
pub use review::{Incentive, Review, ReviewStep, ScriptReturn, StepVerdict};
pub use settings::{DesignerKind, EvolveConfig, LlmSettings, ReviewerKind};

use super::Provenance;
use super::train::TrainDir;
use crate::llm;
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

    /// `episodes.mcap`: the recording of the first evaluation episodes.
    #[must_use]
    pub fn recording(&self) -> PathBuf {
        self.0.join("episodes.mcap")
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
