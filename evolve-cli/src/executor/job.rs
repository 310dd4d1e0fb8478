//! What every executor shares: a [`Job`], the [`Executor`] interface, and
//! a finished job's training directory read back.

use super::binary::WorkerBinary;
use super::worker;
use crate::run_dir::job::{ExecutorSettings, JobSpec, WorkerRecord};
use crate::run_dir::read_json;
use crate::run_dir::train::LearnerSettings;
use crate::run_dir::train::TrainDir;
use crate::train::{Bars, TrainOutcome};
use anyhow::{Context, Result};
use corral_trainer::sim::eval::EvalResult;
use std::path::PathBuf;

/// One training to run: its spec, and the directory its files end up in
/// on the coordinating machine.
#[derive(Clone, Debug)]
pub struct Job {
    /// What to train.
    pub spec: JobSpec,
    /// The training directory (must not exist yet).
    pub dir: PathBuf,
}

/// Called with a job's index and outcome as soon as it finishes, so the
/// caller can record it before the others are done.
pub type OnDone<'a> = dyn Fn(usize, Result<TrainOutcome>) + Sync + 'a;

/// Runs training jobs.
pub trait Executor: Sync {
    /// `local`, `ray` or `slurm`, and the settings to record.
    fn settings(&self) -> ExecutorSettings;

    /// Threads each job may use, for its spec.
    fn threads_per_job(&self) -> usize;

    /// Trains and evaluates every job, reporting each through `done`. May
    /// be called from several threads at once (an experiment's units).
    fn run(&self, jobs: &[Job], bars: Bars<'_>, done: &OnDone<'_>);
}

/// Runs the one job `job` on `executor` and waits for it.
pub fn run_one(executor: &dyn Executor, job: Job) -> Result<TrainOutcome> {
    let out = std::sync::Mutex::new(None);
    executor.run(std::slice::from_ref(&job), Bars::Hidden, &|_, r| {
        *out.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
    });
    out.into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .with_context(|| format!("{} was never reported", job.spec.label))?
}

/// What a finished training directory holds, read back: the exported
/// actors, the evaluation and the worker's record.
pub fn outcome(job: &Job) -> Result<TrainOutcome> {
    let dir = TrainDir::new(&job.dir);
    let worker: WorkerRecord = read_json(&job.dir.join(worker::RECORD))?;
    let eval: EvalResult = read_json(&dir.eval())?;
    let actors: Vec<PathBuf> = match job.spec.learner {
        LearnerSettings::Qmix(_) => Vec::new(),
        LearnerSettings::Team(_) => {
            // One shared actor, or one per pursuer.
            let shared = dir.actor(0, 1);
            let actors: Vec<PathBuf> = if shared.exists() {
                vec![shared]
            } else {
                (0..)
                    .map(|i| dir.actor(i, 2))
                    .take_while(|a| a.exists())
                    .collect()
            };
            anyhow::ensure!(
                !actors.is_empty(),
                "{} came back without actor files in {}",
                job.spec.label,
                job.dir.display()
            );
            actors
        }
    };
    Ok(TrainOutcome {
        dir: job.dir.clone(),
        actors,
        eval,
        train_seconds: worker.train_seconds,
    })
}

/// A job's name on a cluster: its spec's content address, the worker
/// binary's and the run's id (`run_id`, see [`RaySettings::run_id`]). A job
/// found under it was submitted by an earlier process of the same run and
/// trains the same bits: it is adopted, never submitted again. Equal jobs of
/// one run are one job; a job of another run, which a cluster keeps (Ray
/// lists every job it has run, a Slurm spool may serve many runs), is never
/// adopted. Without a run id (a run recorded before they existed) the name
/// is the content alone, as that run's jobs were named.
///
/// [`RaySettings::run_id`]: crate::run_dir::job::RaySettings::run_id
pub fn cluster_key(job: &Job, binary: &WorkerBinary, run_id: Option<&str>) -> Result<String> {
    let key = format!("{}-{}", job.spec.id()?, &binary.hash[..8]);
    Ok(match run_id {
        Some(run) => format!("{key}-{run}"),
        None => key,
    })
}
