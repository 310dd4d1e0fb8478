//! Tasks of Slurm job arrays: one `sbatch --array` per batch of jobs, state
//! from `squeue`, `scancel` on Ctrl-C, and everything else in a spool
//! directory the coordinator and the nodes share:
//!
//! - `bin/corral-{hash}`: the worker binary, content-addressed;
//! - `jobs/{name}/` ([`job::cluster_key`]: the spec's and the binary's
//!   content addresses and the run's id): `job.json`, `task` (the array
//!   task and attempt of the last submission), the worker's `worker.log`,
//!   its `exit` code, written last, and `train/`, the training directory,
//!   renamed into place whole;
//! - `arrays/`: each submission's list of job folders and its script.
//!
//! A job is known by its spec's content address and its run's id, so a
//! resumed run finds what an earlier process of it submitted (and never what
//! another run sharing the spool did): a task still queued or running is
//! waited for, a finished one collected, and only a task that vanished
//! without an exit code (stopped from outside, or lost) is submitted again.

use super::binary::WorkerBinary;
use super::interrupt::{self, Interrupted};
use super::job::{self, Executor, Job, OnDone};
use super::{bundle, worker};
use crate::run_dir::job::{ClusterRecord, ExecutorSettings, SlurmSettings};
use crate::run_dir::{write_atomic, write_json};
use crate::train::{Bars, TrainOutcome};
use anyhow::{Context, Result, bail};
use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How often the queue is asked.
const POLL: Duration = Duration::from_millis(500);

/// A Slurm cluster reached through its commands.
pub struct Slurm {
    settings: SlurmSettings,
    /// The worker binary in the spool.
    bin: PathBuf,
    /// The worker binary (its bytes are in the spool).
    binary: WorkerBinary,
    /// Array job ids submitted by this process and not yet done.
    arrays: Mutex<BTreeSet<String>>,
    /// Held while a batch looks at its jobs and submits the idle ones, so
    /// two batches sharing a job (equal specs) submit it once.
    round: Mutex<()>,
}

/// When a job was first looked at, and whether it was already there.
struct Seen {
    since: Instant,
    adopted: bool,
}

/// Where one job stands.
enum State {
    /// `train/` is there: collect it.
    Done,
    /// The worker exited with this code.
    Exited(i32),
    /// The task is queued or running.
    Queued,
    /// Nothing is queued for it (never submitted, or it vanished).
    Idle,
}

impl Slurm {
    /// Checks that the Slurm commands answer, that the spool is writable and
    /// that the worker binary runs where the tasks run (a probe task's
    /// `uname -m`), and installs the binary in the spool.
    pub fn connect(settings: SlurmSettings) -> Result<Self> {
        anyhow::ensure!(
            settings.cpus_per_task >= 1,
            "--slurm-cpus must be at least 1"
        );
        anyhow::ensure!(
            settings.time_minutes >= 1,
            "--slurm-time must be at least 1 minute"
        );
        command("sinfo", &["-h", "-o", "%P"]).context("the Slurm cluster does not answer")?;
        let dir = &settings.dir;
        for sub in ["bin", "jobs", "arrays"] {
            std::fs::create_dir_all(dir.join(sub))
                .with_context(|| format!("creating the Slurm spool {}", dir.join(sub).display()))?;
        }
        let mut binary = WorkerBinary::load(settings.worker_binary.as_deref())?;
        let machine = probe_machine(&settings)?;
        binary.check_runs_on(&machine, "the Slurm cluster")?;
        let bin = dir.join("bin").join(format!("corral-{}", binary.hash));
        if !bin.exists() {
            let tmp = bin.with_extension("tmp");
            std::fs::write(&tmp, &binary.bytes)
                .with_context(|| format!("writing {}", tmp.display()))?;
            set_executable(&tmp)?;
            std::fs::rename(&tmp, &bin)?;
        }
        binary.bytes = Vec::new();
        let slurm = Self {
            settings,
            bin,
            binary,
            arrays: Mutex::new(BTreeSet::new()),
            round: Mutex::new(()),
        };
        interrupt::arm()?;
        Ok(slurm)
    }

    fn resources(&self) -> Vec<String> {
        resources(&self.settings)
    }

    fn job_dir(&self, job: &Job) -> Result<PathBuf> {
        Ok(self.settings.dir.join("jobs").join(job::cluster_key(
            job,
            &self.binary,
            self.settings.run_id.as_deref(),
        )?))
    }

    /// Where the job stands; `alive` is every queued task.
    fn state(jdir: &Path, alive: &BTreeSet<String>) -> Result<State> {
        if jdir.join("train").exists() {
            return Ok(State::Done);
        }
        let exit = jdir.join("exit");
        if exit.exists() {
            let text = std::fs::read_to_string(&exit)?;
            let code = text.trim().parse().with_context(|| {
                format!(
                    "{} holds `{}`, not an exit code",
                    exit.display(),
                    text.trim()
                )
            })?;
            return Ok(State::Exited(code));
        }
        Ok(match read_task(jdir)? {
            Some((task, _)) if alive.contains(&task) => State::Queued,
            _ => State::Idle,
        })
    }

    /// Submits the jobs in `jdirs` as one array; records each task.
    fn submit(&self, jdirs: &[PathBuf]) -> Result<String> {
        let list: String = jdirs.iter().map(|d| format!("{}\n", d.display())).collect();
        let attempts: Vec<usize> = jdirs
            .iter()
            .map(|d| Ok(read_task(d)?.map_or(0, |(_, a)| a) + 1))
            .collect::<Result<_>>()?;
        let name = bundle::hex(&Sha256::digest(format!("{list}{attempts:?}").as_bytes())[..8]);
        let arrays = self.settings.dir.join("arrays");
        let list_path = arrays.join(format!("{name}.list"));
        write_atomic(&list_path, list.as_bytes())?;
        // A worker stopped from outside (SIGHUP, SIGINT, SIGKILL or SIGTERM:
        // scancel, a preemption, the time limit) leaves no exit code: its
        // task counts as vanished and is submitted again, as when the
        // wrapper dies first. Recording the shell's 143 instead failed the
        // candidate whenever the wrapper outlived its worker. A crash
        // (SIGSEGV, SIGABRT) stays the worker's failure, with its log.
        let script = arrays.join(format!("{name}.sh"));
        let text = format!(
            "#!/bin/sh\n\
             d=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {list})\n\
             {bin} worker --job \"$d/job.json\" --out \"$d/train\" > \"$d/worker.log\" 2>&1\n\
             code=$?\n\
             case $code in 129|130|137|143) exit $code;; esac\n\
             echo $code > \"$d/exit.tmp\" && mv \"$d/exit.tmp\" \"$d/exit\"\n\
             exit $code\n",
            list = worker::shell_quote(&list_path.to_string_lossy()),
            bin = worker::shell_quote(&self.bin.to_string_lossy()),
        );
        write_atomic(&script, text.as_bytes())?;
        let mut args = self.resources();
        args.extend([
            format!("--array=0-{}", jdirs.len() - 1),
            "-o".into(),
            arrays.join(format!("{name}-%a.out")).display().to_string(),
            script.display().to_string(),
        ]);
        let out = command(
            "sbatch",
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
        )?;
        let array = out.trim().split(';').next().unwrap_or_default().to_string();
        anyhow::ensure!(
            array.chars().all(|c| c.is_ascii_digit()) && !array.is_empty(),
            "sbatch answered `{}`, not a job id",
            out.trim()
        );
        for (k, (d, a)) in jdirs.iter().zip(attempts).enumerate() {
            write_atomic(&d.join("task"), format!("{array}_{k} {a}\n").as_bytes())?;
        }
        self.arrays
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(array.clone());
        Ok(array)
    }

    /// Every task of the cluster's queue, as `ARRAY_TASK`.
    fn queue() -> Result<BTreeSet<String>> {
        let out = command("squeue", &["-h", "-r", "-o", "%i"])?;
        Ok(out
            .lines()
            .map(|l| l.trim().to_string())
            .filter(|l| !l.is_empty())
            .collect())
    }

    fn collect(job: &Job, jdir: &Path, seen: &Seen) -> Result<TrainOutcome> {
        bundle::clear(&job.dir)?;
        bundle::copy_dir(&jdir.join("train"), &job.dir)?;
        let record = ClusterRecord {
            executor: "slurm".into(),
            job: jdir.display().to_string(),
            attempt: read_task(jdir)?.map_or(0, |(_, a)| a),
            adopted: seen.adopted,
            seconds: seen.since.elapsed().as_secs_f64(),
        };
        write_json(&ClusterRecord::path(&job.dir), &record)?;
        job::outcome(job)
    }

    fn failure(job: &Job, jdir: &Path, code: i32) -> anyhow::Error {
        let log = std::fs::read_to_string(jdir.join("worker.log")).unwrap_or_default();
        anyhow::anyhow!(
            "the worker of {} ({}) exited with code {code}:\n{}",
            job.spec.label,
            jdir.display(),
            worker::tail(&log)
        )
    }

    fn cancel(&self) {
        let arrays = std::mem::take(&mut *self.arrays.lock().unwrap_or_else(|e| e.into_inner()));
        if !arrays.is_empty() {
            let ids: Vec<&str> = arrays.iter().map(String::as_str).collect();
            let _ = command("scancel", &ids);
        }
    }

    fn run_all(&self, jobs: &[Job], done: &OnDone<'_>) -> Result<()> {
        let mut pending: Vec<(usize, PathBuf, Seen)> = Vec::new();
        for (k, job) in jobs.iter().enumerate() {
            let jdir = self.job_dir(job)?;
            std::fs::create_dir_all(&jdir)
                .with_context(|| format!("creating {}", jdir.display()))?;
            let spec = jdir.join("job.json");
            if !spec.exists() {
                write_atomic(&spec, job.spec.to_json()?.as_bytes())?;
            }
            let adopted = jdir.join("task").exists() || jdir.join("train").exists();
            let seen = Seen {
                since: Instant::now(),
                adopted,
            };
            pending.push((k, jdir, seen));
        }
        let mut failures = 0;
        while !pending.is_empty() {
            if interrupt::requested() {
                self.cancel();
                return Err(Interrupted("the Slurm tasks in flight were cancelled".into()).into());
            }
            let round = self.round.lock().unwrap_or_else(|e| e.into_inner());
            let alive = match Self::queue() {
                Ok(alive) => {
                    failures = 0;
                    alive
                }
                // The controller may miss a beat; 20 in a row (10 s) stop
                // the run as an interruption, recording no failure.
                Err(e) => {
                    failures += 1;
                    if failures >= 20 {
                        let why = format!("the Slurm controller stopped answering: {e:#}");
                        return Err(Interrupted(why).into());
                    }
                    drop(round);
                    std::thread::sleep(POLL);
                    continue;
                }
            };
            let mut idle = Vec::new();
            let mut still = Vec::new();
            // Reported once the round is over, not while holding it.
            let mut finished = Vec::new();
            for (k, jdir, seen) in pending {
                let job = &jobs[k];
                match Self::state(&jdir, &alive)? {
                    State::Done => finished.push((k, Self::collect(job, &jdir, &seen))),
                    State::Exited(0) => finished.push((
                        k,
                        Err(anyhow::anyhow!(
                            "the worker of {} exited cleanly but left no {}",
                            job.spec.label,
                            jdir.join("train").display()
                        )),
                    )),
                    State::Exited(code) => finished.push((k, Err(Self::failure(job, &jdir, code)))),
                    State::Queued => still.push((k, jdir, seen)),
                    State::Idle => {
                        let attempts = read_task(&jdir)?.map_or(0, |(_, a)| a);
                        if attempts > self.settings.retries {
                            finished.push((
                                k,
                                Err(anyhow::anyhow!(
                                    "{} left the Slurm queue without an exit code {attempts} times (cancelled or killed, over --slurm-time, or its node lost; {})",
                                    job.spec.label,
                                    jdir.display()
                                )),
                            ));
                        } else {
                            idle.push((k, jdir, seen));
                        }
                    }
                }
            }
            if !idle.is_empty() {
                let dirs: Vec<PathBuf> = idle.iter().map(|(_, d, _)| d.clone()).collect();
                self.submit(&dirs)?;
                still.extend(idle);
            }
            drop(round);
            for (k, out) in finished {
                done(k, out);
            }
            pending = still;
            if !pending.is_empty() {
                std::thread::sleep(POLL);
            }
        }
        Ok(())
    }
}

impl Executor for Slurm {
    fn settings(&self) -> ExecutorSettings {
        ExecutorSettings::Slurm(self.settings.clone())
    }

    fn threads_per_job(&self) -> usize {
        self.settings.cpus_per_task
    }

    fn run(&self, jobs: &[Job], _bars: Bars<'_>, done: &OnDone<'_>) {
        // Jobs not reported when the run stops (a failing command, Ctrl-C)
        // are reported with that error.
        let reported = Mutex::new(vec![false; jobs.len()]);
        let mark = |k: usize, out: Result<TrainOutcome>| {
            reported.lock().unwrap_or_else(|e| e.into_inner())[k] = true;
            done(k, out);
        };
        if let Err(e) = self.run_all(jobs, &mark) {
            let left: Vec<usize> = {
                let r = reported.lock().unwrap_or_else(|e| e.into_inner());
                (0..jobs.len()).filter(|&k| !r[k]).collect()
            };
            let interrupted = interrupt::is_interrupted(&e);
            for k in left {
                done(
                    k,
                    Err(if interrupted {
                        Interrupted(format!("{e:#}")).into()
                    } else {
                        anyhow::anyhow!("{e:#}")
                    }),
                );
            }
        }
    }
}

/// `uname -m` on a node, through a task that is waited for.
fn probe_machine(s: &SlurmSettings) -> Result<String> {
    let out = s.dir.join("arrays/probe.out");
    let mut args = resources(s);
    args.extend([
        "--wait".into(),
        "-o".into(),
        out.display().to_string(),
        "--wrap".into(),
        "uname -m".into(),
    ]);
    command(
        "sbatch",
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
    )
    .context("the Slurm cluster could not run a probe task (`uname -m`)")?;
    let text = std::fs::read_to_string(&out)
        .with_context(|| format!("reading the probe task's output {}", out.display()))?;
    text.lines()
        .map(str::trim)
        .rfind(|l| !l.is_empty())
        .map(str::to_string)
        .context("the probe task printed nothing")
}

/// `sbatch`'s options for a task's resources.
fn resources(s: &SlurmSettings) -> Vec<String> {
    let mut args = vec![
        "--parsable".to_string(),
        "--job-name=corral".into(),
        format!("--cpus-per-task={}", s.cpus_per_task),
        format!("--time={}", s.time_minutes),
    ];
    if let Some(p) = &s.partition {
        args.push(format!("--partition={p}"));
    }
    args
}

/// The last submission's task (`ARRAY_TASK`) and attempt number.
fn read_task(jdir: &Path) -> Result<Option<(String, usize)>> {
    let path = jdir.join("task");
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path)?;
    let mut parts = text.split_whitespace();
    match (parts.next(), parts.next().and_then(|a| a.parse().ok())) {
        (Some(t), Some(a)) => Ok(Some((t.to_string(), a))),
        _ => bail!(
            "{} holds `{}`, not a task and attempt",
            path.display(),
            text.trim()
        ),
    }
}

/// Runs a Slurm command; its failure names the command and quotes stderr.
fn command(program: &str, args: &[&str]) -> Result<String> {
    let out = Command::new(program).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            anyhow::anyhow!("`{program}` is not installed here: run on a Slurm login node")
        } else {
            anyhow::anyhow!("running {program}: {e}")
        }
    })?;
    if !out.status.success() {
        bail!(
            "`{program} {}` failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

#[cfg(unix)]
fn set_executable(path: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
        .with_context(|| format!("making {} executable", path.display()))
}

#[cfg(not(unix))]
fn set_executable(_: &Path) -> Result<()> {
    Ok(())
}
