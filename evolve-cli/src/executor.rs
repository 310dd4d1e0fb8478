//! Where candidates are trained: one interface, so that the loop does not
//! care whether jobs run on local worker threads (now) or on a cluster.

use crate::run::{self, Bars, RewardChoice, TrainOutcome};
use anyhow::Result;
use corral_trainer::scenario_file::NamedScenario;
use corral_trainer::train::TrainConfig;
use std::path::PathBuf;
use std::sync::Mutex;

/// One candidate to train and evaluate: everything a remote worker needs.
#[derive(Clone, Debug)]
pub struct TrainJob {
    /// `iter-01/cand-2`.
    pub label: String,
    /// The run directory for its training.
    pub dir: PathBuf,
    /// The reward program.
    pub source: String,
    /// Training settings, seed included.
    pub config: TrainConfig,
}

/// Runs training jobs.
pub trait Executor {
    /// Trains and evaluates every job; results in job order.
    fn run(
        &self,
        scenario: &NamedScenario,
        trials: usize,
        jobs: &[TrainJob],
        bars: Bars<'_>,
    ) -> Vec<Result<TrainOutcome>>;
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
    ) -> Vec<Result<TrainOutcome>> {
        let next = Mutex::new(0usize);
        let results: Vec<Mutex<Option<Result<TrainOutcome>>>> =
            jobs.iter().map(|_| Mutex::new(None)).collect();
        std::thread::scope(|s| {
            for _ in 0..self.workers.clamp(1, jobs.len().max(1)) {
                s.spawn(|| {
                    loop {
                        let k = {
                            let mut n = next.lock().unwrap_or_else(|e| e.into_inner());
                            let k = *n;
                            *n += 1;
                            k
                        };
                        let Some(job) = jobs.get(k) else { break };
                        let reward =
                            RewardChoice::Program(job.dir.join("reward.rhai"), job.source.clone());
                        let out =
                            run::train_run(scenario, &reward, &job.config, &job.dir, trials, bars)
                                .map_err(|e| e.context(format!("training {}", job.label)));
                        *results[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(out);
                    }
                });
            }
        });
        results
            .into_iter()
            .map(|m| {
                m.into_inner()
                    .unwrap_or_else(|e| e.into_inner())
                    .unwrap_or_else(|| Err(anyhow::anyhow!("a training worker stopped early")))
            })
            .collect()
    }
}
