//! Watching processes the tests start: their files while they write them,
//! and holds (`corral_evolve::hold`) that stop them where a test means to
//! cut them.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// Every file under `dir` of a stopped run: any error reading it fails.
pub fn files(dir: &Path) -> Vec<PathBuf> {
    walk(dir, false)
}

/// Every file under `dir` while a live process writes it: an entry that
/// vanishes or moves between listing and reading is skipped (the next look
/// counts it where it went), as is `dir` itself before it exists.
pub fn live_files(dir: &Path) -> Vec<PathBuf> {
    walk(dir, true)
}

fn walk(dir: &Path, live: bool) -> Vec<PathBuf> {
    let gone = |e: &std::io::Error| live && e.kind() == std::io::ErrorKind::NotFound;
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = match std::fs::read_dir(&d) {
            Ok(entries) => entries,
            Err(e) if gone(&e) => continue,
            Err(e) => panic!("listing {}: {e}", d.display()),
        };
        for entry in entries {
            let entry = match entry {
                Ok(entry) => entry,
                Err(e) if gone(&e) => continue,
                Err(e) => panic!("listing {}: {e}", d.display()),
            };
            // The entry's own type, not its target's: no stat that can race.
            let kind = match entry.file_type() {
                Ok(kind) => kind,
                Err(e) if gone(&e) => continue,
                Err(e) => panic!("reading {}: {e}", entry.path().display()),
            };
            if kind.is_dir() {
                stack.push(entry.path());
            } else {
                out.push(entry.path());
            }
        }
    }
    out.sort();
    // Some file systems list an entry created during the listing twice.
    out.dedup();
    out
}

/// A hold at one point of a run (`CORRAL_HOLD`), with its files in a folder
/// of its own.
pub struct Hold {
    dir: PathBuf,
    point: String,
}

impl Hold {
    /// A hold at `point` (`stage` or `stage/detail`), its files in `dir`.
    pub fn new(dir: &Path, point: &str) -> Self {
        std::fs::create_dir_all(dir).unwrap();
        Self {
            dir: dir.to_path_buf(),
            point: point.to_string(),
        }
    }

    fn file(&self, ext: &str) -> PathBuf {
        self.dir
            .join(format!("{}.{ext}", self.point.replace('/', "_")))
    }

    /// `command` with the hold in its environment.
    pub fn on(&self, mut command: Command) -> Command {
        command
            .env(corral_evolve::hold::POINT_VAR, &self.point)
            .env(corral_evolve::hold::DIR_VAR, &self.dir);
        command
    }

    /// Waits until a process is held there and returns the point it holds
    /// at (`stage/detail`); `None` when `child` (if the holder is a child of
    /// this process, not a cluster's job) ends first. Fails after `limit`.
    pub fn reached(&self, mut child: Option<&mut Child>, limit: Duration) -> Option<String> {
        let start = Instant::now();
        loop {
            if let Ok(text) = std::fs::read_to_string(self.file("held")) {
                return Some(text.trim().to_string());
            }
            if let Some(child) = child.as_mut()
                && child.try_wait().unwrap().is_some()
            {
                return None;
            }
            assert!(
                start.elapsed() < limit,
                "nothing reached the hold at {} within {limit:?}",
                self.point
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Lets the held process go on.
    pub fn release(&self) {
        std::fs::write(self.file("go"), b"").unwrap();
    }
}

/// A hold left behind would keep a job of a shared cluster waiting for good:
/// whatever becomes of the test, it is released.
impl Drop for Hold {
    fn drop(&mut self) {
        let _ = std::fs::write(self.file("go"), b"");
    }
}
