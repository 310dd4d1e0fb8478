//! An experiment's directory: its manifest (how it was run, extended and
//! rerun), one record per finished unit (a method in a cell with a seed),
//! the run directories of the units that train, and the finished tables.
//!
//! ```text
//! manifest.json
//! units/<scenario>-<evader>__<method>__<seed>.json
//! runs/<scenario>-<evader>__<method>__<seed>/   (a train or evolve run)
//! table.md  table.csv  table.json
//! ```

use super::evolve::{DesignerKind, ReviewerKind};
use super::job::ExecutorSettings;
use super::{commit, read_json, write_json};
use anyhow::{Context, Result, bail};
use corral_core::{EvaderKind, Init};
use corral_trainer::learn::qmix::QmixConfig;
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::sim::eval::{EVAL_SEED, EvalResult};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which of the paper's tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TableId {
    /// Table I: 3v1 and 4v2 in the open arena.
    Table1,
    /// Table II: 4v2 among static obstacles.
    Table2,
}

impl TableId {
    /// `table1` or `table2`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Table1 => "table1",
            Self::Table2 => "table2",
        }
    }

    /// The table's columns: (scenario preset, evader).
    #[must_use]
    pub fn cells(self) -> &'static [(&'static str, EvaderKind)] {
        use EvaderKind::{Greedy, Nonlinear};
        match self {
            Self::Table1 => &[
                ("3v1", Nonlinear),
                ("3v1", Greedy),
                ("4v2", Nonlinear),
                ("4v2", Greedy),
            ],
            Self::Table2 => &[("4v2-corridors", Nonlinear), ("4v2-corridors", Greedy)],
        }
    }

    /// The table's rows, in the paper's order, then the reference row.
    #[must_use]
    pub fn methods(self) -> &'static [Method] {
        use Method::*;
        match self {
            Self::Table1 => &[
                Greedy,
                ApolloniusMaddpg,
                ApolloniusQmix,
                Full,
                RagOnly,
                EvolutionOnly,
                Teacher,
                Student,
                Reference,
            ],
            Self::Table2 => &[
                Greedy,
                Full,
                RagOnly,
                EvolutionOnly,
                AapcApf,
                Teacher,
                Student,
                Reference,
            ],
        }
    }
}

/// A row of the tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Greedy pursuit (eq. 9).
    Greedy,
    /// MADDPG trained with the Apollonius-partition reward.
    ApolloniusMaddpg,
    /// QMIX trained with the same reward.
    ApolloniusQmix,
    /// Apollonius-circle pursuit with an artificial potential field (scripted).
    AapcApf,
    /// The whole method: retrieval, designer, evolution.
    Full,
    /// Ablation: retrieval and the designer's first generation, no evolution.
    RagOnly,
    /// Ablation: evolution without retrieval.
    EvolutionOnly,
    /// The team policy the learned rows' actors are distilled from: the
    /// planner (greedy evaders), the interceptor (nonlinear ones) or the
    /// planner over target choices where the actors choose targets.
    Teacher,
    /// The distilled student before fine-tuning, where the learned rows
    /// start from the teacher: what the designer's reward adds is the full
    /// method's distance from it.
    Student,
    /// What is possible: the oracle bound (nonlinear evaders) or the
    /// receding-horizon planner (greedy evaders).
    Reference,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 10] = [
        Self::Greedy,
        Self::ApolloniusMaddpg,
        Self::ApolloniusQmix,
        Self::AapcApf,
        Self::Full,
        Self::RagOnly,
        Self::EvolutionOnly,
        Self::Teacher,
        Self::Student,
        Self::Reference,
    ];

    /// The method a [`Method::key`] names.
    #[must_use]
    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.key() == key)
    }

    /// The kebab-case name used in files.
    #[must_use]
    pub fn key(self) -> &'static str {
        match self {
            Self::Greedy => "greedy",
            Self::ApolloniusMaddpg => "apollonius-maddpg",
            Self::ApolloniusQmix => "apollonius-qmix",
            Self::AapcApf => "aapc-apf",
            Self::Full => "full",
            Self::RagOnly => "rag-only",
            Self::EvolutionOnly => "evolution-only",
            Self::Teacher => "teacher",
            Self::Student => "student",
            Self::Reference => "reference",
        }
    }

    /// The row label; `designer` names who writes the reward programs,
    /// `learner` what trains the Apollonius reward's actors.
    #[must_use]
    pub fn label(self, designer: &str, learner: &str) -> String {
        match self {
            Self::Greedy => "Greedy Strategy".into(),
            Self::ApolloniusMaddpg => format!("Apollonius Partitions+{learner}"),
            Self::ApolloniusQmix => "Apollonius Partitions+QMIX".into(),
            Self::AapcApf => "AAPC+APF".into(),
            Self::Full => format!("RAG+{designer}+Evolution"),
            Self::RagOnly => format!("RAG+{designer}"),
            Self::EvolutionOnly => format!("{designer}+Evolution"),
            Self::Teacher => "Teacher (planner / interceptor / planner over target choices)".into(),
            Self::Student => "Distilled student, before fine-tuning".into(),
            Self::Reference => "Reference (oracle bound / planner)".into(),
        }
    }

    /// Whether the result depends on a training seed.
    #[must_use]
    pub fn learns(self) -> bool {
        !matches!(
            self,
            Self::Greedy | Self::AapcApf | Self::Teacher | Self::Reference
        )
    }
}

/// How an experiment is run; recorded in its manifest and reread on resume.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Which table.
    pub table: TableId,
    /// Training seeds of every learning method.
    pub seeds: usize,
    /// Evaluation trials per unit (the paper: 1000).
    pub trials: usize,
    /// Units run at once.
    pub workers: usize,
    /// Training of MADDPG baselines and of every evolved candidate.
    pub train: TrainConfig,
    /// Generations of the evolving methods (`iterations` in tables written
    /// before the name was made one).
    #[serde(alias = "iterations")]
    pub generations: usize,
    /// Candidates per generation.
    pub candidates: usize,
    /// Who designs the reward programs.
    pub designer: DesignerKind,
    /// Who reviews them before they train. Experiments recorded before the
    /// review read as `off`.
    #[serde(default = "ReviewerKind::recorded_before_review")]
    pub review: ReviewerKind,
    /// QMIX's settings.
    pub qmix: QmixConfig,
    /// Whether the evolving rows retrieve the shipped documents that retell
    /// the paper's converged rewards (off: `--no-paper-answers`); recorded
    /// before there was a choice, they did.
    #[serde(default = "ExperimentConfig::recorded_with_answers")]
    pub paper_answers: bool,
    /// Where the trainings ran (`--executor`); a resumed experiment may
    /// continue on another.
    #[serde(default)]
    pub executor: ExecutorSettings,
}

impl ExperimentConfig {
    /// The table's rows this experiment makes: a distilled student only
    /// where the learned rows start from the teacher.
    pub fn methods(&self) -> impl Iterator<Item = Method> + '_ {
        self.table
            .methods()
            .iter()
            .copied()
            .filter(|m| *m != Method::Student || self.train.init == Init::Teacher)
    }

    /// The full experiment: 3 training seeds, 1000 trials, the default
    /// training budget and evolution of 4 x 4 candidates.
    #[must_use]
    pub fn full(table: TableId) -> Self {
        Self {
            table,
            seeds: 3,
            trials: 1000,
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            train: TrainConfig::default(),
            generations: 4,
            candidates: 4,
            designer: DesignerKind::Offline,
            review: ReviewerKind::Offline,
            qmix: QmixConfig::default(),
            paper_answers: true,
            executor: ExecutorSettings::Local,
        }
    }

    fn recorded_with_answers() -> bool {
        true
    }

    /// The whole pipeline in minutes: one seed, 50 trials, tiny budgets.
    #[must_use]
    pub fn quick(table: TableId) -> Self {
        let mut cfg = Self::full(table);
        cfg.seeds = 1;
        cfg.trials = 50;
        cfg.train.env_steps = 2_000;
        cfg.train.warmup = 500;
        cfg.train.envs = 8;
        cfg.train.maddpg.batch = 64;
        cfg.train.maddpg.replay = 8192;
        cfg.train.mappo.envs = 8;
        cfg.train.dagger.rounds = 2;
        cfg.train.dagger.episodes = 8;
        cfg.train.dagger.epochs = 2;
        cfg.qmix.env_steps = 2_000;
        cfg.qmix.warmup = 500;
        cfg.qmix.envs = 8;
        cfg.qmix.batch = 64;
        cfg.qmix.replay = 8192;
        cfg.qmix.epsilon_steps = 1_000;
        cfg.generations = 2;
        cfg.candidates = 1;
        cfg
    }

    /// Checks every setting, naming the first one that cannot work.
    pub fn validate(&self) -> Result<()> {
        let checks = [
            (self.seeds >= 1, "seeds", "must be at least 1"),
            (self.trials >= 1, "trials", "must be at least 1"),
            (self.workers >= 1, "workers", "must be at least 1"),
            (
                self.generations >= 2,
                "generations",
                "must be at least 2 (evolution needs a second generation)",
            ),
            (self.candidates >= 1, "candidates", "must be at least 1"),
        ];
        if let Some((_, field, why)) = checks.iter().find(|(ok, _, _)| !ok) {
            bail!("invalid experiment setting `{field}`: {why}");
        }
        self.train.validate()?;
        self.qmix.validate()
    }
}

/// One method in one cell with one seed: the unit of work and of resuming.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct UnitResult {
    /// Scenario preset.
    pub scenario: String,
    /// Evader strategy.
    pub evader: EvaderKind,
    /// The method.
    pub method: Method,
    /// Training seed (0 for methods that do not learn).
    pub seed: u64,
    /// Evaluation on the shared trial seeds.
    pub eval: EvalResult,
    /// Wall-clock seconds the unit took.
    pub seconds: f64,
    /// Where its training runs are, if any.
    pub run_dir: Option<PathBuf>,
}

/// One method in one cell with one training seed: the unit of work.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Unit {
    /// Scenario preset.
    pub scenario: &'static str,
    /// Evader strategy.
    pub evader: EvaderKind,
    /// The method.
    pub method: Method,
    /// Training seed (0 for methods that do not learn).
    pub seed: u64,
}

impl Unit {
    /// `3v1-greedy__full__0`: the name of its record and run directory.
    fn stem(&self) -> String {
        let (cell, method, seed) = self.parts();
        format!("{cell}__{method}__{seed}")
    }

    /// `3v1-greedy full seed 0`, for logs and errors.
    #[must_use]
    pub fn label(&self) -> String {
        let (cell, method, seed) = self.parts();
        format!("{cell} {method} seed {seed}")
    }

    fn parts(&self) -> (String, &'static str, u64) {
        let cell = format!("{}-{}", self.scenario, self.evader);
        (cell, self.method.key(), self.seed)
    }
}

/// A change of the number of training seeds on resume.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Extension {
    /// The command line.
    pub command: Vec<String>,
    /// The commit of the binary.
    pub commit: String,
    /// Training seeds from then on.
    pub seeds: usize,
}

/// Rows deleted and run again on resume.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Rerun {
    /// The command line.
    pub command: Vec<String>,
    /// The commit of the binary.
    pub commit: String,
    /// The rows rerun.
    pub methods: Vec<Method>,
}

/// How an experiment was made, and each later extension and rerun. Fields
/// in alphabetical order, as the top level of the manifests has always been
/// written.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ExperimentManifest {
    /// The command line that started it.
    pub command: Vec<String>,
    /// The commit of the binary that started it.
    pub commit: String,
    /// The settings (the number of seeds as last extended).
    pub config: ExperimentConfig,
    /// Corral's version.
    pub corral_version: String,
    /// Seed of the first evaluation trial.
    pub eval_seed: u64,
    /// Each raise of the number of seeds.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extended: Vec<Extension>,
    /// A note added by hand on how the results were made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// Each rerun of rows.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reruns: Vec<Rerun>,
    /// The retrieval the RAG rows had (manifests from before it was
    /// recorded have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retrieval: Option<String>,
    /// The compiler that built the binary.
    pub rustc: String,
    /// Keys added by hand that Corral does not know, kept through resumes.
    #[serde(flatten)]
    pub other: serde_json::Map<String, serde_json::Value>,
}

impl ExperimentManifest {
    /// A new experiment's manifest, made by this process.
    #[must_use]
    pub fn new(config: ExperimentConfig, retrieval: &str) -> Self {
        Self {
            command: std::env::args().collect(),
            commit: commit(),
            config,
            corral_version: env!("CARGO_PKG_VERSION").into(),
            eval_seed: EVAL_SEED,
            extended: Vec::new(),
            note: None,
            reruns: Vec::new(),
            retrieval: Some(retrieval.into()),
            rustc: env!("CORRAL_RUSTC_VERSION").into(),
            other: serde_json::Map::new(),
        }
    }

    /// Records a raise to `seeds` training seeds by this process.
    pub fn extend(&mut self, seeds: usize) {
        self.config.seeds = seeds;
        self.extended.push(Extension {
            command: std::env::args().collect(),
            commit: commit(),
            seeds,
        });
    }

    /// Records a rerun of `methods` by this process.
    pub fn rerun(&mut self, methods: &[Method]) {
        self.reruns.push(Rerun {
            command: std::env::args().collect(),
            commit: commit(),
            methods: methods.to_vec(),
        });
    }
}

directory! {
    /// An experiment's directory.
    ExperimentDir
}

impl ExperimentDir {
    /// `manifest.json`.
    #[must_use]
    pub fn manifest(&self) -> PathBuf {
        self.0.join("manifest.json")
    }

    /// The record of `unit`, once it has finished.
    #[must_use]
    pub fn unit(&self, unit: &Unit) -> PathBuf {
        self.0.join("units").join(format!("{}.json", unit.stem()))
    }

    /// The run directory of `unit`, for units that train.
    #[must_use]
    pub fn runs(&self, unit: &Unit) -> PathBuf {
        self.0.join("runs").join(unit.stem())
    }

    /// The finished table as `table.<ext>` (md, csv, json).
    #[must_use]
    pub fn table(&self, ext: &str) -> PathBuf {
        self.0.join(format!("table.{ext}"))
    }

    /// Reads the manifest, naming the folder when it holds no experiment.
    pub fn read_manifest(&self) -> Result<ExperimentManifest> {
        let path = self.manifest();
        if !path.exists() {
            bail!("{} is not an experiment to resume", self.0.display());
        }
        read_json(&path)
    }

    /// Writes the manifest.
    pub fn write_manifest(&self, m: &ExperimentManifest) -> Result<()> {
        write_json(&self.manifest(), m)
    }

    /// The record of `unit`, if it has finished.
    pub fn read_unit(&self, unit: &Unit) -> Result<Option<UnitResult>> {
        let path = self.unit(unit);
        if path.exists() {
            read_json(&path).map(Some)
        } else {
            Ok(None)
        }
    }

    /// Saves a finished unit's record.
    pub fn write_unit(&self, unit: &Unit, result: &UnitResult) -> Result<()> {
        write_json(&self.unit(unit), result)
    }

    /// Deletes a unit's record and its run directory, if there are any.
    pub fn remove_unit(&self, unit: &Unit) -> Result<()> {
        let record = self.unit(unit);
        if record.exists() {
            std::fs::remove_file(&record)
                .with_context(|| format!("removing {}", record.display()))?;
        }
        let runs = self.runs(unit);
        if runs.exists() {
            std::fs::remove_dir_all(&runs)
                .with_context(|| format!("removing {}", runs.display()))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Whether every key of `old` is in `new` with the same value: settings
    /// added since (defaulted) may be new, and a renamed one is under its
    /// new name.
    fn covers(new: &Value, old: &Value) -> bool {
        let renamed = |k: &str| if k == "iterations" { "generations" } else { k }.to_string();
        match (new, old) {
            (Value::Object(n), Value::Object(o)) => o
                .iter()
                .all(|(k, v)| n.get(&renamed(k)).is_some_and(|x| covers(x, v))),
            // An f32 setting reads back widened (0.05000000074505806) or in
            // its shortest form (0.05), depending on who wrote the file.
            (Value::Number(n), Value::Number(o)) if n.is_f64() || o.is_f64() => {
                n.as_f64().map(|x| x as f32) == o.as_f64().map(|x| x as f32)
            }
            _ => new == old,
        }
    }

    /// The committed tables stay resumable, and rewriting their manifests
    /// (on `--seeds` or `--rerun`) keeps every key, hand-added ones too.
    #[test]
    fn the_committed_manifests_read_and_write_back_whole() {
        let results = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../results");
        for table in [TableId::Table1, TableId::Table2] {
            let dir = ExperimentDir::new(results.join(table.name()));
            let m = dir.read_manifest().unwrap();
            assert_eq!(m.config.table, table);
            let old: Value = read_json(&dir.manifest()).unwrap();
            let new = serde_json::to_value(&m).unwrap();
            assert!(covers(&new, &old), "{}", table.name());
            let mut extra = m.clone();
            extra.other.insert("by_hand".into(), Value::from(1));
            let text = serde_json::to_string(&extra).unwrap();
            let again: ExperimentManifest = serde_json::from_str(&text).unwrap();
            assert_eq!(again.other["by_hand"], 1);
        }
    }

    /// A table from the teacher has the student row; one from scratch has
    /// none, since there is no student, but keeps the teacher's.
    #[test]
    fn the_student_row_is_there_only_from_the_teacher() {
        for table in [TableId::Table1, TableId::Table2] {
            let mut cfg = ExperimentConfig::full(table);
            assert_eq!(cfg.train.init, Init::Teacher);
            assert_eq!(cfg.methods().count(), table.methods().len());
            cfg.train.init = Init::Scratch;
            let rows: Vec<Method> = cfg.methods().collect();
            assert_eq!(rows.len(), table.methods().len() - 1);
            assert!(!rows.contains(&Method::Student) && rows.contains(&Method::Teacher));
        }
        // Every row is named by its key, for --rerun.
        for m in Method::ALL {
            assert_eq!(Method::from_key(m.key()), Some(m));
        }
    }
}
