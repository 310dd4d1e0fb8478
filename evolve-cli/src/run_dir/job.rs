//! A training job as it travels to a worker and back: the job spec (what to
//! train), the worker's record of how it ran (`worker.json` in the training
//! directory), and the executor settings a run records in its manifest.

use super::train::LearnerSettings;
use anyhow::{Context, Result, bail};
use corral_trainer::scenario_file::{self, NamedScenario};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::PathBuf;

/// The job spec's format; a worker refuses any other.
pub const JOB_FORMAT: u32 = 1;

/// One training and its evaluation, complete: a worker needs nothing else
/// (no files of the coordinator, no network), so the same spec trains the
/// same bits on any machine of the same platform.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSpec {
    /// [`JOB_FORMAT`].
    pub format: u32,
    /// The coordinator's name for the job (`iter-01/cand-2`, an experiment
    /// unit's label).
    pub label: String,
    /// The scenario's name.
    pub scenario_name: String,
    /// The scenario file as played.
    pub scenario_toml: String,
    /// The reward program's name, as the training manifest records it.
    pub reward_name: String,
    /// The reward program's source.
    pub reward_source: String,
    /// The learner and its settings (seed included), spelt as job specs
    /// always have been ([`spelt_for_jobs`]).
    #[serde(with = "spelt_for_jobs")]
    pub learner: LearnerSettings,
    /// Evaluation trials.
    pub trials: usize,
    /// Threads the worker may use (evaluation); it uses no more than its
    /// machine has.
    pub threads: usize,
    /// The coordinator's commit ([`super::commit`]).
    pub commit: String,
}

/// A job spec's spelling of its learner, `{"team": ...}` or `{"qmix": ...}`
/// (a training manifest's is `train` or `qmix`, flattened). Kept, as a
/// job's id is the hash of its spec: a cluster job left by an earlier
/// process is found again only under the same bytes.
mod spelt_for_jobs {
    use super::LearnerSettings;
    use corral_trainer::learn::qmix::QmixConfig;
    use corral_trainer::learn::train::TrainConfig;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize)]
    #[serde(rename_all = "lowercase")]
    enum Out<'a> {
        Team(&'a TrainConfig),
        Qmix(&'a QmixConfig),
    }

    #[derive(Deserialize)]
    #[serde(rename_all = "lowercase")]
    enum In {
        Team(TrainConfig),
        Qmix(QmixConfig),
    }

    pub fn serialize<S: Serializer>(learner: &LearnerSettings, s: S) -> Result<S::Ok, S::Error> {
        match learner {
            LearnerSettings::Team(c) => Out::Team(c),
            LearnerSettings::Qmix(c) => Out::Qmix(c),
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<LearnerSettings, D::Error> {
        Ok(match In::deserialize(d)? {
            In::Team(c) => LearnerSettings::Team(c),
            In::Qmix(c) => LearnerSettings::Qmix(c),
        })
    }
}

impl JobSpec {
    /// The job `label` of this build ([`JOB_FORMAT`], [`super::commit`]):
    /// training `learner` on the scenario `named` with the reward program
    /// `reward` (its name and source), then `trials` evaluation trials on
    /// up to `threads` threads.
    pub fn new(
        label: String,
        named: &NamedScenario,
        (reward_name, reward_source): (&str, &str),
        learner: LearnerSettings,
        trials: usize,
        threads: usize,
    ) -> Result<Self> {
        Ok(Self {
            format: JOB_FORMAT,
            label,
            scenario_name: named.name.clone(),
            scenario_toml: named.to_toml()?,
            reward_name: reward_name.into(),
            reward_source: reward_source.into(),
            learner,
            trials,
            threads,
            commit: super::commit(),
        })
    }

    /// The spec as the worker reads it.
    pub fn to_json(&self) -> Result<String> {
        Ok(serde_json::to_string(self)?)
    }

    /// The spec in `text`; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let spec: Self = serde_json::from_str(text)
            .with_context(|| format!("{origin} is not a Corral job spec"))?;
        if spec.format != JOB_FORMAT {
            bail!(
                "{origin} is a job spec of format {}, this worker reads format {JOB_FORMAT}",
                spec.format
            );
        }
        Ok(spec)
    }

    /// The job's content address: 16 hex digits of the spec's SHA-256. Two
    /// equal specs train the same bits, so a cluster job of the same run
    /// found under this id (left by an earlier process) is adopted, never
    /// submitted again.
    pub fn id(&self) -> Result<String> {
        let digest = Sha256::digest(self.to_json()?.as_bytes());
        Ok(digest[..8].iter().map(|b| format!("{b:02x}")).collect())
    }

    /// The scenario, parsed and validated.
    pub fn scenario(&self) -> Result<NamedScenario> {
        let mut named = scenario_file::parse(&self.scenario_toml, &self.scenario_name)?;
        named.name.clone_from(&self.scenario_name);
        Ok(named)
    }
}

/// `worker.json`: how a job ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorkerRecord {
    /// [`JobSpec::id`].
    pub job: String,
    /// [`JobSpec::label`].
    pub label: String,
    /// The worker's host name.
    pub host: String,
    /// The worker's commit, which may differ in `-dirty` only.
    pub commit: String,
    /// Threads it used.
    pub threads: usize,
    /// Seconds spent training (evaluation not counted).
    pub train_seconds: f64,
    /// Seconds the whole job took on the worker (training and evaluation).
    pub seconds: f64,
}

/// `cluster.json`, beside `worker.json` in a training that ran on a
/// cluster: which job it was, and its time from submission to result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClusterRecord {
    /// `ray` or `slurm`.
    pub executor: String,
    /// Ray's submission id, or the Slurm spool's job folder.
    pub job: String,
    /// Which attempt came back (1 unless jobs were cut short).
    pub attempt: usize,
    /// Found queued, running or done (left by an earlier process) rather
    /// than submitted by this one.
    pub adopted: bool,
    /// Seconds from submission (or adoption) to the directory back here.
    pub seconds: f64,
}

impl ClusterRecord {
    /// The record's file in the training directory `dir`.
    #[must_use]
    pub fn path(dir: &std::path::Path) -> PathBuf {
        dir.join("cluster.json")
    }
}

/// Where a run's trainings go (`--executor`), as its manifest records it.
/// Tokens are never recorded, only where they were read from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ExecutorSettings {
    /// Threads of this machine.
    #[default]
    Local,
    /// Jobs on a Ray cluster through its Job Submission REST API.
    Ray(RaySettings),
    /// Tasks of job arrays on a Slurm cluster.
    Slurm(SlurmSettings),
}

impl ExecutorSettings {
    /// `local`, `ray` or `slurm`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Local => "local",
            Self::Ray(_) => "ray",
            Self::Slurm(_) => "slurm",
        }
    }

    /// The run's id on its cluster ([`RaySettings::run_id`],
    /// [`SlurmSettings::run_id`]); `None` on local threads, and for a
    /// cluster run recorded before runs had one.
    #[must_use]
    pub fn run_id(&self) -> Option<&str> {
        match self {
            Self::Local => None,
            Self::Ray(s) => s.run_id.as_deref(),
            Self::Slurm(s) => s.run_id.as_deref(),
        }
    }
}

/// An id for a new run's cluster jobs: 16 hex digits, different for every
/// run (a randomly keyed hash of the process and the time), so no run
/// adopts the jobs of another.
#[must_use]
pub fn new_run_id() -> String {
    use std::hash::{BuildHasher, RandomState};
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    format!(
        "{:016x}",
        RandomState::new().hash_one((std::process::id(), now))
    )
}

/// A Ray cluster's address and how Corral uses it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RaySettings {
    /// The dashboard's URL (`http://127.0.0.1:8265`).
    pub address: String,
    /// A file holding the token; `RAY_AUTH_TOKEN` wins when set.
    pub token_file: Option<PathBuf>,
    /// CPUs Ray reserves for each job, and the threads its worker uses.
    pub cpus_per_job: usize,
    /// Jobs submitted and not yet finished, at most.
    pub max_in_flight: usize,
    /// Times a job that vanished or left no result is submitted again.
    pub retries: usize,
    /// A directory the coordinator and every Ray node see at the same path:
    /// results come back through it instead of the job's log.
    pub shared_dir: Option<PathBuf>,
    /// The `corral` binary the workers run (default: this one).
    pub worker_binary: Option<PathBuf>,
    /// Unique to the run ([`new_run_id`], recorded, kept on `--resume`):
    /// part of every job's name on the cluster, so a run adopts its own
    /// jobs and never another run's. Runs recorded without one name their
    /// jobs by content alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
}

/// A Slurm cluster's spool directory and the tasks' resources.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSettings {
    /// A directory the coordinator and every node see at the same path:
    /// the binary, the job specs and the results.
    pub dir: PathBuf,
    /// The partition (default: the cluster's).
    pub partition: Option<String>,
    /// CPUs per task, and the threads its worker uses.
    pub cpus_per_task: usize,
    /// Time limit per task, in minutes.
    pub time_minutes: u32,
    /// Times a task that vanished or left no result is submitted again.
    pub retries: usize,
    /// The `corral` binary the workers run (default: this one).
    pub worker_binary: Option<PathBuf>,
    /// Unique to the run ([`new_run_id`], recorded, kept on `--resume`):
    /// part of every job's name on the cluster, so a run adopts its own
    /// jobs and never another run's. Runs recorded without one name their
    /// jobs by content alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use corral_trainer::learn::qmix::QmixConfig;
    use corral_trainer::learn::train::TrainConfig;

    fn spec() -> JobSpec {
        JobSpec::new(
            "iter-00/cand-0".into(),
            &scenario_file::load("3v1", None).unwrap(),
            ("reward.rhai", "fn reward(s) { #{ d: s.closings(0) } }"),
            LearnerSettings::Team(TrainConfig::default()),
            10,
            1,
        )
        .unwrap()
    }

    #[test]
    fn a_spec_survives_the_trip_and_its_id_follows_its_content() {
        let s = spec();
        let back = JobSpec::parse(&s.to_json().unwrap(), "job.json").unwrap();
        assert_eq!(back, s);
        assert_eq!(back.id().unwrap(), s.id().unwrap());
        assert_eq!(s.id().unwrap().len(), 16);
        let mut other = s.clone();
        other.trials = 11;
        assert_ne!(other.id().unwrap(), s.id().unwrap());
        assert_eq!(
            s.scenario().unwrap().scenario,
            scenario_file::load("3v1", None).unwrap().scenario
        );
    }

    /// The bytes a job's id hashes spell the learner as specs always have.
    #[test]
    fn a_spec_spells_its_learner_team_or_qmix() {
        let mut s = spec();
        let team = serde_json::to_string(&TrainConfig::default()).unwrap();
        let json = s.to_json().unwrap();
        assert!(
            json.contains(&format!(r#","learner":{{"team":{team}}},"trials":"#)),
            "{json}"
        );
        s.learner = LearnerSettings::Qmix(QmixConfig::default());
        let qmix = serde_json::to_string(&QmixConfig::default()).unwrap();
        let json = s.to_json().unwrap();
        assert!(
            json.contains(&format!(r#""learner":{{"qmix":{qmix}}}"#)),
            "{json}"
        );
        assert_eq!(JobSpec::parse(&json, "job.json").unwrap(), s);
    }

    /// Settings recorded before runs had an id still read (their jobs keep
    /// the names they had); a new run's id is its own.
    #[test]
    fn the_run_id_is_new_for_each_run_and_optional_in_old_manifests() {
        let old = r#"{"kind":"ray","address":"http://127.0.0.1:8265","token_file":null,"cpus_per_job":1,"max_in_flight":4,"retries":2,"shared_dir":null,"worker_binary":null}"#;
        let settings: ExecutorSettings = serde_json::from_str(old).unwrap();
        assert_eq!(settings.run_id(), None);
        assert_eq!(serde_json::to_string(&settings).unwrap(), old);
        let (a, b) = (new_run_id(), new_run_id());
        assert_ne!(a, b);
        assert!(
            a.len() == 16 && a.bytes().all(|c| c.is_ascii_hexdigit()),
            "{a}"
        );
        let ExecutorSettings::Ray(mut ray) = settings else {
            unreachable!()
        };
        ray.run_id = Some(a.clone());
        let back: ExecutorSettings =
            serde_json::from_str(&serde_json::to_string(&ExecutorSettings::Ray(ray)).unwrap())
                .unwrap();
        assert_eq!(back.run_id(), Some(a.as_str()));
        assert_eq!(ExecutorSettings::Local.run_id(), None);
    }

    #[test]
    fn a_spec_that_cannot_be_read_is_named() {
        let err = |text: &str| format!("{:#}", JobSpec::parse(text, "$CORRAL_JOB").unwrap_err());
        assert!(err("{").contains("$CORRAL_JOB is not a Corral job spec"));
        let mut v = serde_json::to_value(spec()).unwrap();
        v["format"] = 9.into();
        let e = err(&v.to_string());
        assert!(e.contains("format 9") && e.contains("format 1"), "{e}");
        v["format"] = 1.into();
        v["surprise"] = true.into();
        assert!(err(&v.to_string()).contains("surprise"));
    }
}
