//! Faults beyond bad input: a run killed (SIGKILL) at any point resumes to
//! the bytes an uninterrupted run writes, and no file it leaves is partial.

mod common;

use common::bin::temp_dir;
use corral_core::Actor;
use corral_trainer::record::Recording;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn corral() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_corral"));
    c.stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

/// Every file under `dir`.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// What is wrong with the files a run left in `run`: each must be whole
/// (JSON that parses, JSON lines that all parse and end, actors and
/// recordings that read, text that is UTF-8). A temporary file is allowed
/// only while the run is unfinished (`finished` false).
fn partial_files(run: &Path, finished: bool) -> Vec<String> {
    let mut bad = Vec::new();
    for path in files(run) {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&path).unwrap();
        let temporary = name.ends_with(".tmp") || path.to_string_lossy().contains(".partial");
        let whole = match path.extension().and_then(|e| e.to_str()) {
            _ if temporary => !finished,
            Some("json") => serde_json::from_slice::<serde_json::Value>(&bytes).is_ok(),
            Some("jsonl") => {
                (bytes.is_empty() || bytes.ends_with(b"\n"))
                    && bytes
                        .split(|&b| b == b'\n')
                        .filter(|l| !l.is_empty())
                        .all(|l| serde_json::from_slice::<serde_json::Value>(l).is_ok())
            }
            Some("crla") => Actor::parse(&bytes).is_ok(),
            Some("mcap") => Recording::read(&bytes, &name).is_ok(),
            _ => std::str::from_utf8(&bytes).is_ok(),
        };
        if !whole {
            bad.push(path.strip_prefix(run).unwrap().display().to_string());
        }
    }
    bad
}

/// Runs `command` to its end and checks that it succeeded.
fn finish(mut command: Command) {
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Kills `start()`'s process at each of `points` stages spread over the
/// run, checks what it left, resumes it with `resume(dir)` (killed again
/// part-way, every other time) and compares the finished run's `keys` files
/// with `whole`'s. A stage is a share of the files the whole run writes,
/// plus a few milliseconds, so the kills land in every kind of work whatever
/// the machine's load: retrieval, design, training, evaluation, recording,
/// the report.
fn kill_anywhere(
    dir: &Path,
    whole: &Path,
    points: u32,
    start: &dyn Fn(&Path) -> Command,
    resume: &dyn Fn(&Path) -> Command,
    keys: &[&str],
) {
    let total = files(whole).len();
    let mut killed_in = Vec::new();
    for k in 0..points {
        let run = dir.join(format!("killed-{k}"));
        let at = total * k as usize / points as usize;
        let mut child = start(&run).spawn().unwrap();
        while child.try_wait().unwrap().is_none() && (!run.exists() || files(&run).len() < at) {
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(Duration::from_millis(u64::from(k % 4) * 7));
        child.kill().unwrap();
        if child.wait().unwrap().success() {
            // It finished first: no kill point here.
            continue;
        }
        let bad = partial_files(&run, false);
        assert!(
            bad.is_empty(),
            "killed after {at} files: partial files {bad:?}"
        );
        killed_in.push(files(&run).len());
        if run.join("manifest.json").exists() {
            // Resumed, and on odd points killed again half-way through.
            if k % 2 == 1 {
                let mut again = resume(&run).spawn().unwrap();
                let now = files(&run).len();
                while again.try_wait().unwrap().is_none() && files(&run).len() < (now + total) / 2 {
                    std::thread::sleep(Duration::from_millis(1));
                }
                let _ = again.kill();
                again.wait().unwrap();
                let bad = partial_files(&run, false);
                assert!(bad.is_empty(), "killed again: partial files {bad:?}");
            }
            finish(resume(&run));
        } else {
            // Killed before the run wrote its manifest: nothing to resume,
            // and starting again is what a user does.
            std::fs::remove_dir_all(&run).ok();
            finish(start(&run));
        }
        let bad = partial_files(&run, true);
        assert!(bad.is_empty(), "point {k} after resuming: {bad:?}");
        for key in keys {
            assert!(
                std::fs::read(whole.join(key)).unwrap() == std::fs::read(run.join(key)).unwrap(),
                "point {k} (after {at} files): {key} differs from the uninterrupted run's"
            );
        }
    }
    // Most points were kills, at different stages: the runs left different
    // numbers of files when killed.
    assert!(killed_in.len() as u32 >= points * 3 / 4, "{killed_in:?}");
    killed_in.sort_unstable();
    killed_in.dedup();
    assert!(killed_in.len() as u32 >= points / 2, "{killed_in:?}");
}

#[test]
fn evolve_killed_anywhere_resumes_to_the_uninterrupted_bytes() {
    let dir = temp_dir("kill-evolve");
    let cfg = dir.join("evolve.toml");
    std::fs::write(
        &cfg,
        "iterations = 2\ncandidates = 2\ntrials = 200\nworkers = 1\n\
         [train]\nenv_steps = 12000\n[train.mappo]\nenvs = 8\n",
    )
    .unwrap();
    let start = |run: &Path| {
        let mut c = corral();
        c.args(["evolve", "--seed", "11", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(run);
        c
    };
    let resume = |run: &Path| {
        let mut c = corral();
        c.args(["evolve", "--resume"]).arg(run);
        c
    };
    let whole = dir.join("whole");
    finish(start(&whole));
    assert!(partial_files(&whole, true).is_empty());
    kill_anywhere(
        &dir,
        &whole,
        10,
        &start,
        &resume,
        &["final/actor.crla", "final/reward.rhai", "summary.md"],
    );
}

#[test]
fn an_experiment_killed_anywhere_resumes_to_the_uninterrupted_bytes() {
    let dir = temp_dir("kill-experiment");
    let start = |out: &Path| {
        let mut c = corral();
        c.args(["experiment", "table2", "--quick", "--out"])
            .arg(out);
        c
    };
    let resume = |out: &Path| {
        let mut c = corral();
        c.args(["experiment", "--resume"]).arg(out);
        c
    };
    let whole = dir.join("whole");
    finish(start(&whole));
    assert!(partial_files(&whole, true).is_empty());
    kill_anywhere(
        &dir,
        &whole,
        6,
        &start,
        &resume,
        &["table.md", "table.csv", "table.json"],
    );
}

/// A tmpfs of `size` mounted on `dir` (this machine lets root mount one),
/// unmounted when dropped; `None` where mounting is not allowed.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, options: &str) -> Option<Self> {
        std::fs::create_dir_all(dir).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("skipped: mounting a tmpfs needs root (the CI machine's user)");
        }
        ok.then(|| Self(dir.to_path_buf()))
    }

    fn remount(&self, options: &str) {
        let ok = Command::new("mount")
            .args(["-o", &format!("remount,{options}")])
            .arg(&self.0)
            .status()
            .unwrap();
        assert!(ok.success());
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// Runs `command`, which must fail, and returns what it said.
#[track_caller]
fn failure(mut command: Command) -> String {
    let out = command.output().unwrap();
    assert!(!out.status.success());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn full_and_read_only_disks_are_named_keep_what_was_written_and_resume() {
    let dir = temp_dir("disks");
    let cfg = dir.join("evolve.toml");
    std::fs::write(
        &cfg,
        "iterations = 2\ncandidates = 2\ntrials = 50\nworkers = 1\n\
         [train]\nenv_steps = 4000\n[train.mappo]\nenvs = 8\n",
    )
    .unwrap();
    let evolve = |run: &Path| {
        let mut c = corral();
        c.args(["evolve", "--seed", "11", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(run);
        c
    };
    let resume = |run: &Path| {
        let mut c = corral();
        c.args(["evolve", "--resume"]).arg(run);
        c
    };
    let whole = dir.join("whole");
    finish(evolve(&whole));
    let Some(disk) = Tmpfs::mount(&dir.join("disk"), "size=400k") else {
        return;
    };

    // Full: a whole run takes about 1 MB. The error names the file, what
    // was kept and the command that goes on; nothing left is partial.
    let run = disk.0.join("run");
    let err = failure(evolve(&run));
    assert!(err.contains("No space left on device"), "{err}");
    assert!(
        err.contains("writing ") && err.contains(&format!(" {}/", run.display())),
        "{err}"
    );
    assert!(err.contains("is whole and kept"), "{err}");
    assert!(
        err.contains(&format!("`corral evolve --resume {}`", run.display())),
        "{err}"
    );
    let bad = partial_files(&run, true);
    assert!(bad.is_empty(), "a full disk left {bad:?}");
    // Room again: the run goes on to the uninterrupted run's bytes.
    disk.remount("size=8m");
    // Read-only first: refused, named, nothing changed.
    let before: Vec<Vec<u8>> = files(&run)
        .iter()
        .map(|f| std::fs::read(f).unwrap())
        .collect();
    disk.remount("ro");
    let err = failure(resume(&run));
    assert!(err.contains("Read-only file system"), "{err}");
    assert!(err.contains(&run.display().to_string()), "{err}");
    let after: Vec<Vec<u8>> = files(&run)
        .iter()
        .map(|f| std::fs::read(f).unwrap())
        .collect();
    assert!(before == after, "a refused resume changed the run");
    disk.remount("rw");
    finish(resume(&run));
    assert!(partial_files(&run, true).is_empty());
    for key in ["final/actor.crla", "final/reward.rhai", "summary.md"] {
        assert!(
            std::fs::read(whole.join(key)).unwrap() == std::fs::read(run.join(key)).unwrap(),
            "{key} differs from the uninterrupted run's"
        );
    }
    // A run that cannot start says so.
    disk.remount("ro");
    let err = failure(evolve(&disk.0.join("other")));
    assert!(
        err.contains("Read-only file system") && err.contains("start it again"),
        "{err}"
    );
    disk.remount("rw");

    // Training alone: the file and what it is.
    let mut train = corral();
    train
        .args(["train", "--env-steps", "4000", "--trials", "50", "--out"])
        .arg(disk.0.join("train"));
    std::fs::remove_dir_all(&run).unwrap();
    disk.remount("size=16k");
    let err = failure(train);
    assert!(err.contains("No space left on device"), "{err}");
    assert!(
        err.contains(&format!("{}/", disk.0.join("train").display())),
        "{err}"
    );
}

#[test]
fn an_experiment_on_a_full_disk_resumes_once_there_is_room() {
    let dir = temp_dir("disk-experiment");
    let start = |out: &Path| {
        let mut c = corral();
        c.args(["experiment", "table2", "--quick", "--out"])
            .arg(out);
        c
    };
    let whole = dir.join("whole");
    finish(start(&whole));
    // A whole quick table takes about 4 MB.
    let Some(disk) = Tmpfs::mount(&dir.join("disk"), "size=1m") else {
        return;
    };
    let out = disk.0.join("t2");
    let err = failure(start(&out));
    assert!(err.contains("No space left on device"), "{err}");
    assert!(
        err.contains(&format!("`corral experiment --resume {}`", out.display())),
        "{err}"
    );
    let bad = partial_files(&out, true);
    assert!(bad.is_empty(), "a full disk left {bad:?}");
    disk.remount("size=16m");
    let mut resume = corral();
    resume.args(["experiment", "--resume"]).arg(&out);
    finish(resume);
    for key in ["table.md", "table.csv", "table.json"] {
        assert!(
            std::fs::read(whole.join(key)).unwrap() == std::fs::read(out.join(key)).unwrap(),
            "{key} differs from the uninterrupted run's"
        );
    }
}
