//! Worker threads on this machine, each training one job at a time with the
//! same code `corral worker` runs.

use super::job::{Executor, Job, OnDone};
use super::worker;
use crate::run_dir::job::ExecutorSettings;
use crate::train::Bars;
use corral_trainer::pool;
use std::ops::ControlFlow;

/// Jobs trained on `workers` threads at once.
pub struct LocalThreads {
    /// Jobs trained at once.
    pub workers: usize,
}

impl Executor for LocalThreads {
    fn settings(&self) -> ExecutorSettings {
        ExecutorSettings::Local
    }

    fn threads_per_job(&self) -> usize {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }

    fn run(&self, jobs: &[Job], bars: Bars<'_>, done: &OnDone<'_>) {
        pool::for_each(
            self.workers,
            jobs.len(),
            |k| {
                let job = &jobs[k];
                worker::train(&job.spec, &job.dir, bars)
                    .map_err(|e| e.context(format!("training {}", job.spec.label)))
            },
            |k, out| {
                done(k, out);
                ControlFlow::Continue(())
            },
        );
    }
}
