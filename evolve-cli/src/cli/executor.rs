//! `--executor` and its cluster flags, shared by `corral evolve` and
//! `corral experiment`, and `corral worker`, the entry point of a cluster job.

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use corral_evolve::executor::worker::{self, Output};
use corral_evolve::run_dir::job::{
    ExecutorSettings, JobSpec, RaySettings, SlurmSettings, new_run_id,
};
use std::path::PathBuf;

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    Local,
    Ray,
    Slurm,
}

#[derive(clap::Args)]
pub struct ExecutorArgs {
    /// Where trainings run: this machine's threads, a Ray cluster or a
    /// Slurm cluster (default: local; with --resume, what the run recorded).
    #[arg(long, value_enum)]
    executor: Option<Kind>,
    /// The Ray dashboard's URL.
    #[arg(long, env = "RAY_ADDRESS", default_value = "http://127.0.0.1:8265")]
    ray_address: String,
    /// A file holding the Ray cluster's token ($RAY_AUTH_TOKEN wins).
    #[arg(long)]
    ray_token_file: Option<PathBuf>,
    /// CPUs Ray reserves per job (the worker's threads).
    #[arg(long, default_value_t = 1)]
    ray_cpus: usize,
    /// Ray jobs submitted and not finished, at most.
    #[arg(long, default_value_t = 4)]
    max_in_flight: usize,
    /// A directory every Ray node sees at the same path: results come back
    /// through it instead of through the jobs' logs.
    #[arg(long)]
    shared_dir: Option<PathBuf>,
    /// The Slurm spool: a directory the nodes share with this machine.
    #[arg(long)]
    slurm_dir: Option<PathBuf>,
    /// The Slurm partition (default: the cluster's).
    #[arg(long)]
    slurm_partition: Option<String>,
    /// CPUs per Slurm task (the worker's threads).
    #[arg(long, default_value_t = 1)]
    slurm_cpus: usize,
    /// Time limit per Slurm task, in minutes.
    #[arg(long, default_value_t = 60)]
    slurm_time: u32,
    /// Times a cluster job that vanished or left no result is submitted again.
    #[arg(long, default_value_t = 2)]
    retries: usize,
    /// The corral binary cluster workers run (default: this one), for a
    /// cluster of another platform.
    #[arg(long)]
    worker_binary: Option<PathBuf>,
}

impl ExecutorArgs {
    /// The settings the flags ask for, `recorded` when `--executor` is not
    /// given (a resumed run's), else local. A cluster gets the run's id:
    /// the recorded cluster's (so a resumed run adopts its own jobs, even
    /// on flags of its own), else a new one.
    pub fn settings(&self, recorded: Option<ExecutorSettings>) -> Result<ExecutorSettings> {
        let Some(kind) = self.executor else {
            return Ok(recorded.unwrap_or_default());
        };
        let run_id = match &recorded {
            Some(r @ (ExecutorSettings::Ray(_) | ExecutorSettings::Slurm(_))) => {
                r.run_id().map(str::to_string)
            }
            Some(ExecutorSettings::Local) | None => Some(new_run_id()),
        };
        Ok(match kind {
            Kind::Local => ExecutorSettings::Local,
            Kind::Ray => ExecutorSettings::Ray(RaySettings {
                address: self.ray_address.clone(),
                token_file: self.ray_token_file.clone(),
                cpus_per_job: self.ray_cpus,
                max_in_flight: self.max_in_flight,
                retries: self.retries,
                shared_dir: self.shared_dir.clone(),
                worker_binary: self.worker_binary.clone(),
                run_id,
            }),
            Kind::Slurm => ExecutorSettings::Slurm(SlurmSettings {
                dir: self
                    .slurm_dir
                    .clone()
                    .context("--executor slurm needs --slurm-dir, a directory the nodes share")?,
                partition: self.slurm_partition.clone(),
                cpus_per_task: self.slurm_cpus,
                time_minutes: self.slurm_time,
                retries: self.retries,
                worker_binary: self.worker_binary.clone(),
                run_id,
            }),
        })
    }
}

#[derive(clap::Args)]
pub struct WorkerArgs {
    /// The job spec, a JSON file.
    #[arg(long, required_unless_present = "job_env", conflicts_with = "job_env")]
    job: Option<PathBuf>,
    /// The environment variable holding the job spec.
    #[arg(long)]
    job_env: Option<String>,
    /// Train into this new directory (renamed into place when complete).
    #[arg(long, required_unless_present = "bundle", conflicts_with = "bundle")]
    out: Option<PathBuf>,
    /// Print the training directory to stdout as a bundle marked with this nonce.
    #[arg(long)]
    bundle: Option<String>,
}

pub fn worker(a: &WorkerArgs) -> Result<()> {
    let (text, origin) = match (&a.job, &a.job_env) {
        (Some(path), _) => (
            std::fs::read_to_string(path)
                .with_context(|| format!("reading the job spec {}", path.display()))?,
            path.display().to_string(),
        ),
        (None, Some(var)) => (
            std::env::var(var).with_context(|| format!("reading the job spec from ${var}"))?,
            format!("${var}"),
        ),
        (None, None) => bail!("give the job spec with --job FILE or --job-env VAR"),
    };
    let spec = JobSpec::parse(&text, &origin)?;
    let out = match (&a.out, &a.bundle) {
        (Some(dir), _) => Output::Dir(dir),
        (None, Some(nonce)) => Output::Bundle(nonce),
        (None, None) => bail!("give --out DIR or --bundle NONCE"),
    };
    worker::serve(&spec, &out)
}
