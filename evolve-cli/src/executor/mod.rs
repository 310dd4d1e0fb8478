//! Where trainings run. The evolution loop and the experiments hand every
//! training to one [`Executor`] as [`Job`]s: on this machine's threads
//! (`local`), or as jobs on a Ray or Slurm cluster running `corral worker`.
//! The designer, its keys and the analysis stay on the coordinating
//! machine; a worker gets a self-contained job spec and hands back the whole
//! training directory, so every executor leaves the same files.

pub mod binary;
pub mod bundle;
pub mod interrupt;
pub mod job;
pub mod local;
pub mod ray;
pub mod slurm;
pub mod worker;

pub use job::{Executor, Job, OnDone, run_one};

use crate::run_dir::job::ExecutorSettings;
use anyhow::Result;

/// The executor `settings` describe, connected: a cluster that cannot be
/// reached, refuses the token or runs another platform than the worker
/// binary is built for is an error here, before any work starts.
pub fn connect(settings: &ExecutorSettings, local_workers: usize) -> Result<Box<dyn Executor>> {
    Ok(match settings {
        ExecutorSettings::Local => Box::new(local::LocalThreads {
            workers: local_workers,
        }),
        ExecutorSettings::Ray(s) => Box::new(ray::Ray::connect(s.clone())?),
        ExecutorSettings::Slurm(s) => Box::new(slurm::Slurm::connect(s.clone())?),
    })
}
