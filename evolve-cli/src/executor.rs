//! Where candidates are trained: one interface, so that the loop does not
//! care whether jobs run on local worker threads (now) or on a cluster.

use crate::train::{self, Bars, RewardChoice, TrainOutcome};
use anyhow::Result;
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::pool;
use corral_trainer::reward::program::CheckedProgram;
use corral_trainer::scenario_file::NamedScenario;
use std::ops::ControlFlow;
use std::path::PathBuf;

/// One candidate to train and evaluate: everything a remote worker needs.
#[derive(Clone)]
pub struct TrainJob {
    /// `iter-01/cand-2`.
    pub label: String,
    /// The run directory for its training.
    pub dir: PathBuf,
    /// The reward program, checked.
    pub program: CheckedProgram,
    /// Training settings, seed included.
    pub config: TrainConfig,
}

/// Called with a job's index and outcome as soon as it finishes, so the
/// caller can record it before the others are done.
pub type OnDone<'a> = dyn Fn(usize, Result<TrainOutcome>) + Sync + 'a;

/// Runs training jobs.
pub trait Executor {
    /// Trains and evaluates every job, reporting each through `done`.
    fn run(
        &self,
        scenario: &NamedScenario,
        trials: usize,
        jobs: &[TrainJob],
        bars: Bars<'_>,
        done: &OnDone<'_>,
    );
}

/// Worker threads on this machine, each training one job at a time.
pub struct LocalThreads {
    /// Jobs trained at once.
    pub workers: usize,
}

impl Executor for LocalThreads {
    fn run(
        &self,
        scenario: &NamedScenario,
        trials: usize,
        jobs: &[TrainJob],
        bars: Bars<'_>,
        done: &OnDone<'_>,
    ) {
        pool::for_each(
            self.workers,
            jobs.len(),
            |k| {
                let job = &jobs[k];
                let reward =
                    RewardChoice::Program(job.dir.join("reward.rhai"), job.program.clone());
                train::team(scenario, &reward, &job.config, &job.dir, trials, bars)
                    .map_err(|e| e.context(format!("training {}", job.label)))
            },
            |k, out| {
                done(k, out);
                ControlFlow::Continue(())
            },
        );
    }
}
