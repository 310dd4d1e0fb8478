//! Faults beyond bad input: a run killed (SIGKILL) at any point resumes to
//! the bytes an uninterrupted run writes, and no file it leaves is partial.

mod common;

use common::bin::{evolve_config, fails, succeeds, temp_dir};
use common::watch::{Hold, files, live_files};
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

/// What is wrong with the files a stopped run left in `run`: each must be
/// whole (JSON that parses, JSON lines that all parse and end, actors and
/// recordings that read, text that is UTF-8). A temporary file is allowed
/// only while the run is unfinished (`finished` false). A run killed
/// before it made its folder left nothing.
fn partial_files(run: &Path, finished: bool) -> Vec<String> {
    let mut bad = Vec::new();
    if !finished && !run.exists() {
        return bad;
    }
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
    succeeds(&mut command);
}

/// `corral evolve` of seed 11 with the settings `cfg`, into `run`.
fn evolve(cfg: &Path, run: &Path) -> Command {
    let mut c = corral();
    c.args(["evolve", "--seed", "11", "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(run);
    c
}

/// `corral evolve --resume run`.
fn evolve_resume(run: &Path) -> Command {
    let mut c = corral();
    c.args(["evolve", "--resume"]).arg(run);
    c
}

/// `corral experiment table2 --quick` of 20 trials, into `out`.
fn table2(out: &Path) -> Command {
    let mut c = corral();
    c.args(["experiment", "table2", "--quick", "--trials", "20", "--out"])
        .arg(out);
    c
}

/// `corral experiment --resume out`.
fn experiment_resume(out: &Path) -> Command {
    let mut c = corral();
    c.args(["experiment", "--resume"]).arg(out);
    c
}

/// Checks that each of `keys` holds the same bytes in `run` as in `whole`.
fn assert_same_keys(whole: &Path, run: &Path, keys: &[&str], what: &str) {
    for key in keys {
        assert!(
            std::fs::read(whole.join(key)).unwrap() == std::fs::read(run.join(key)).unwrap(),
            "{what}{key} differs from the uninterrupted run's"
        );
    }
}

/// The files of a finished evolution that a resumed run must share with the
/// uninterrupted one.
const EVOLVE_KEYS: [&str; 3] = ["final/actor.crla", "final/reward.rhai", "summary.md"];

/// The same for an experiment.
const TABLE_KEYS: [&str; 3] = ["table.md", "table.csv", "table.json"];

/// How a run is started and resumed, and the files a resumed run must
/// share with the uninterrupted one.
struct Sweep<'a> {
    start: &'a dyn Fn(&Path) -> Command,
    resume: &'a dyn Fn(&Path) -> Command,
    keys: &'a [&'a str],
}

impl Sweep<'_> {
    /// Checks what the killed run `run` left, finishes it (resuming it when
    /// it got as far as its manifest, else starting again, as a user
    /// would) and compares the finished run's keys with `whole`'s.
    fn finish_after_kill(&self, run: &Path, whole: &Path, what: &str) {
        let bad = partial_files(run, false);
        assert!(bad.is_empty(), "{what}: partial files {bad:?}");
        if run.join("manifest.json").exists() {
            finish((self.resume)(run));
        } else {
            std::fs::remove_dir_all(run).ok();
            finish((self.start)(run));
        }
        let bad = partial_files(run, true);
        assert!(bad.is_empty(), "{what}, after resuming: {bad:?}");
        assert_same_keys(whole, run, self.keys, &format!("{what}: "));
    }

    /// Runs the whole run (`dir/whole`, which must leave no partial file),
    /// then kills the run at each of `stages` (held there, `corral_evolve::hold`,
    /// so the kill lands in that stage however fast the machine is), then at
    /// `points` shares of the files the whole run writes, plus a few
    /// milliseconds, so kills also land part-way through writes and in
    /// every kind of work; every other file point's resume is killed again
    /// half-way. After each, the run finishes to `whole`'s bytes.
    fn kill_anywhere(&self, dir: &Path, stages: &[&str], points: u32) {
        let whole = &dir.join("whole");
        finish((self.start)(whole));
        assert!(partial_files(whole, true).is_empty());
        for stage in stages {
            let run = dir.join(format!("held-{stage}"));
            let hold = Hold::new(&dir.join(format!("hold-{stage}")), stage);
            let mut child = hold.on((self.start)(&run)).spawn().unwrap();
            let at = hold.reached(Some(&mut child), Duration::from_secs(600));
            assert!(at.is_some(), "the run ended before it reached {stage}");
            child.kill().unwrap();
            child.wait().unwrap();
            self.finish_after_kill(&run, whole, &format!("killed at {}", at.unwrap()));
        }
        let total = files(whole).len();
        let mut kills = 0;
        for k in 0..points {
            let run = dir.join(format!("killed-{k}"));
            let at = total * k as usize / points as usize;
            let mut child = (self.start)(&run).spawn().unwrap();
            while child.try_wait().unwrap().is_none() && live_files(&run).len() < at {
                std::thread::sleep(Duration::from_millis(1));
            }
            std::thread::sleep(Duration::from_millis(u64::from(k % 4) * 7));
            child.kill().unwrap();
            if child.wait().unwrap().success() {
                // It finished first: no kill point here.
                continue;
            }
            kills += 1;
            if k % 2 == 1 && run.join("manifest.json").exists() {
                let bad = partial_files(&run, false);
                assert!(
                    bad.is_empty(),
                    "killed after {at} files: partial files {bad:?}"
                );
                let now = files(&run).len();
                let mut again = (self.resume)(&run).spawn().unwrap();
                while again.try_wait().unwrap().is_none()
                    && live_files(&run).len() < (now + total) / 2
                {
                    std::thread::sleep(Duration::from_millis(1));
                }
                let _ = again.kill();
                again.wait().unwrap();
            }
            self.finish_after_kill(&run, whole, &format!("point {k} (after {at} files)"));
        }
        // The file points are a spread, not a schedule: a run may finish
        // before a late one; most must still be kills.
        assert!(kills >= points / 2, "{kills} of {points} points were kills");
    }
}

/// The watchers' walk beside a process that renames and removes folders
/// as fast as it can: it never fails, and once the tree is still it counts
/// every file. The walk goes on until both sides have done their share, not
/// for a fixed time, so a loaded machine slows the test but cannot fail it.
#[test]
fn a_live_walk_survives_folders_renamed_and_removed_beside_it() {
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    let dir = temp_dir("live-walk");
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let rounds = std::sync::Arc::new(AtomicU64::new(0));
    let churn = {
        let (dir, stop, rounds) = (dir.clone(), stop.clone(), rounds.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let a = dir.join("a.partial");
                std::fs::create_dir_all(a.join("deep/deeper")).unwrap();
                for f in ["x.json", "deep/y.json", "deep/deeper/z.json"] {
                    std::fs::write(a.join(f), b"{}").unwrap();
                }
                let b = dir.join(format!("b-{}", rounds.load(Ordering::Relaxed) % 3));
                let _ = std::fs::remove_dir_all(&b);
                std::fs::rename(&a, &b).unwrap();
                rounds.fetch_add(1, Ordering::Relaxed);
            }
        })
    };
    let mut walks = 0;
    let start = std::time::Instant::now();
    while walks < 2000 || rounds.load(Ordering::Relaxed) < 200 {
        assert!(live_files(&dir).len() <= 12);
        walks += 1;
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "the tree changed only {} times in 600 s",
            rounds.load(Ordering::Relaxed)
        );
    }
    stop.store(true, Ordering::Relaxed);
    churn.join().unwrap();
    // Still now: both walks see the same whole tree.
    let expected = 3 * rounds.load(Ordering::Relaxed).min(3) as usize;
    assert_eq!(files(&dir).len(), expected);
    assert_eq!(live_files(&dir), files(&dir));
    // A folder that is not there yet is empty to a watcher.
    assert!(live_files(&dir.join("not-yet")).is_empty());
}

#[test]
fn evolve_killed_anywhere_resumes_to_the_uninterrupted_bytes() {
    let dir = temp_dir("kill-evolve");
    let cfg = evolve_config(&dir.join("evolve.toml"), "trials = 30\nworkers = 1\n", 3000);
    let start = |run: &Path| evolve(&cfg, run);
    let sweep = Sweep {
        start: &start,
        resume: &evolve_resume,
        keys: &EVOLVE_KEYS,
    };
    // Every stage of the loop, the second generation's design among them.
    let stages = [
        "retrieve",
        "design",
        "review",
        "train",
        "record",
        "design/iter-01/cand-1",
        "final",
        "report",
    ];
    sweep.kill_anywhere(&dir, &stages, 4);
}

#[test]
fn an_experiment_killed_anywhere_resumes_to_the_uninterrupted_bytes() {
    let dir = temp_dir("kill-experiment");
    let sweep = Sweep {
        start: &table2,
        resume: &experiment_resume,
        keys: &TABLE_KEYS,
    };
    sweep.kill_anywhere(&dir, &["unit", "train", "design", "table"], 2);
}

/// A tmpfs of `size` mounted on `dir`, unmounted when dropped. Mounting
/// needs root, so the tests that use one are `#[ignore]`d: a plain `cargo
/// test` reports them as ignored, never as passed, and `scripts/test` runs
/// them when it is root (the CI machine's user).
struct Tmpfs(PathBuf);

impl Tmpfs {
    #[track_caller]
    fn mount(dir: &Path, options: &str) -> Self {
        std::fs::create_dir_all(dir).unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .output()
            .expect("running mount");
        assert!(
            out.status.success(),
            "mounting a tmpfs on {} failed (it needs root): {}",
            dir.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        Self(dir.to_path_buf())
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
    fails(&mut command)
}

/// `start` run whole into `dir/whole`, then again into `name` on a tmpfs
/// of `size` (too small for it) mounted on `dir/disk`: it must fail for
/// want of room and leave no partial file. The disk, the whole run, the
/// cut one and what it said.
fn on_a_full_disk(
    dir: &Path,
    start: &dyn Fn(&Path) -> Command,
    size: &str,
    name: &str,
) -> (Tmpfs, PathBuf, PathBuf, String) {
    let whole = dir.join("whole");
    finish(start(&whole));
    let disk = Tmpfs::mount(&dir.join("disk"), &format!("size={size}"));
    let run = disk.0.join(name);
    let err = failure(start(&run));
    assert!(err.contains("No space left on device"), "{err}");
    let bad = partial_files(&run, true);
    assert!(bad.is_empty(), "a full disk left {bad:?}");
    (disk, whole, run, err)
}

#[test]
#[ignore = "mounts a tmpfs, which needs root"]
fn full_and_read_only_disks_are_named_keep_what_was_written_and_resume() {
    let dir = temp_dir("disks");
    let cfg = evolve_config(&dir.join("evolve.toml"), "trials = 50\nworkers = 1\n", 4000);
    let start = |run: &Path| evolve(&cfg, run);
    // Full: a whole run takes about 1 MB. The error names the file, what
    // was kept and the command that goes on; nothing left is partial.
    let (disk, whole, run, err) = on_a_full_disk(&dir, &start, "400k", "run");
    assert!(
        err.contains("writing ") && err.contains(&format!(" {}/", run.display())),
        "{err}"
    );
    assert!(err.contains("is whole and kept"), "{err}");
    assert!(
        err.contains(&format!("`corral evolve --resume {}`", run.display())),
        "{err}"
    );
    // Room again: the run goes on to the uninterrupted run's bytes.
    disk.remount("size=8m");
    // Read-only first: refused, named, nothing changed.
    let contents = |run: &Path| -> Vec<Vec<u8>> {
        files(run)
            .iter()
            .map(|f| std::fs::read(f).unwrap())
            .collect()
    };
    let before = contents(&run);
    disk.remount("ro");
    let err = failure(evolve_resume(&run));
    assert!(err.contains("Read-only file system"), "{err}");
    assert!(err.contains(&run.display().to_string()), "{err}");
    assert!(before == contents(&run), "a refused resume changed the run");
    disk.remount("rw");
    finish(evolve_resume(&run));
    assert!(partial_files(&run, true).is_empty());
    assert_same_keys(&whole, &run, &EVOLVE_KEYS, "");
    // A run that cannot start says so.
    disk.remount("ro");
    let err = failure(start(&disk.0.join("other")));
    assert!(
        err.contains("Read-only file system") && err.contains("start it again"),
        "{err}"
    );
    disk.remount("rw");

    // Training alone: the file and what it is.
    let mut train = corral();
    train
        .args(["train", "--init", "scratch", "--env-steps", "4000"])
        .args(["--trials", "50", "--out"])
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
#[ignore = "mounts a tmpfs, which needs root"]
fn an_experiment_on_a_full_disk_resumes_once_there_is_room() {
    let dir = temp_dir("disk-experiment");
    // A whole quick table takes about 4 MB.
    let (disk, whole, out, err) = on_a_full_disk(&dir, &table2, "1m", "t2");
    assert!(
        err.contains(&format!("`corral experiment --resume {}`", out.display())),
        "{err}"
    );
    disk.remount("size=16m");
    finish(experiment_resume(&out));
    assert_same_keys(&whole, &out, &TABLE_KEYS, "");
}
