//! `corral worker`: one job spec in, one training directory out. The local
//! executor runs [`train`] on its threads; a cluster job runs the same
//! function in a worker process and hands the directory back, either as a
//! bundle in its log or in a directory the coordinator also sees.

use super::bundle;
use crate::run_dir::job::{JobSpec, WorkerRecord};
use crate::run_dir::train::LearnerSettings;
use crate::run_dir::{commit, write_json};
use crate::train::{self, Bars, RewardChoice, TrainOutcome};
use anyhow::{Context, Result, bail};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// The worker's record in every training directory it leaves.
pub const RECORD: &str = "worker.json";

/// Trains and evaluates `spec` in the new directory `dir` and writes
/// [`RECORD`] last, so a directory with it is complete.
pub fn train(spec: &JobSpec, dir: &Path, bars: Bars<'_>) -> Result<TrainOutcome> {
    let mine = commit();
    if spec.commit != mine && spec.commit != "unknown" && mine != "unknown" {
        bail!(
            "job {} was made by commit {}, but this worker was built from {mine}: \
             workers must run the coordinator's binary, or training would not give the same bits",
            spec.label,
            spec.commit
        );
    }
    crate::hold::at("train", &spec.label)?;
    let named = spec.scenario()?;
    let reward =
        RewardChoice::program(spec.reward_name.clone().into(), &spec.reward_source, &named)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = spec.threads.clamp(1, cores);
    let start = Instant::now();
    let outcome = match &spec.learner {
        LearnerSettings::Team(cfg) => {
            train::team(&named, &reward, cfg, dir, spec.trials, threads, bars)?
        }
        LearnerSettings::Qmix(cfg) => {
            let eval = train::qmix(&named, &reward, cfg, dir, spec.trials, threads)?;
            TrainOutcome {
                dir: dir.to_path_buf(),
                actors: Vec::new(),
                eval,
                // QMIX's evaluation is counted in: it does not report apart.
                train_seconds: start.elapsed().as_secs_f64(),
            }
        }
    };
    let record = WorkerRecord {
        job: spec.id()?,
        label: spec.label.clone(),
        host: host(),
        commit: mine,
        threads,
        train_seconds: outcome.train_seconds,
        seconds: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join(RECORD), &record)?;
    Ok(outcome)
}

/// Where a worker process puts its training directory.
pub enum Output<'a> {
    /// Into this directory, trained beside it as `DIR.partial` and renamed
    /// when complete; a directory already there is a job done before (a
    /// requeued task), left as it is.
    Dir(&'a Path),
    /// Printed to stdout as a bundle between markers with this nonce, from
    /// a scratch directory removed afterwards.
    Bundle(&'a str),
}

/// The worker process: trains `spec` and delivers the directory to `out`.
pub fn serve(spec: &JobSpec, out: &Output<'_>) -> Result<()> {
    match out {
        Output::Dir(dir) => {
            if dir.exists() {
                eprintln!(
                    "{} is already there: job {} was done before",
                    dir.display(),
                    spec.label
                );
                return Ok(());
            }
            let partial = dir.with_extension("partial");
            bundle::clear(&partial)?;
            train(spec, &partial, Bars::Hidden)?;
            std::fs::rename(&partial, dir)
                .with_context(|| format!("renaming {} to {}", partial.display(), dir.display()))
        }
        Output::Bundle(nonce) => {
            let scratch = std::env::temp_dir().join(format!(
                "corral-worker-{}-{}",
                spec.id()?,
                std::process::id()
            ));
            bundle::clear(&scratch)?;
            let trained = train(spec, &scratch, Bars::Hidden).and_then(|_| bundle::pack(&scratch));
            let removed = std::fs::remove_dir_all(&scratch);
            let bytes = trained?;
            removed.with_context(|| format!("removing {}", scratch.display()))?;
            let mut stdout = std::io::stdout().lock();
            stdout.write_all(bundle::encode(nonce, &bytes).as_bytes())?;
            stdout.flush()?;
            Ok(())
        }
    }
}

/// `s` in single quotes for a POSIX shell.
#[must_use]
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The last lines of a worker's log, where its error is, for a failure's
/// message.
#[must_use]
pub fn tail(log: &str) -> String {
    let lines: Vec<&str> = log.lines().collect();
    lines[lines.len().saturating_sub(12)..].join("\n")
}

/// This machine's host name, for the worker's record.
fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .or_else(|_| std::env::var("HOSTNAME"))
        .unwrap_or_else(|_| "unknown".into())
}
