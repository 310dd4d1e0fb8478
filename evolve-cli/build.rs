//! Records how the binary was built, so every run's manifest says so: the
//! compiler's version, and the git commit of the source tree it was built
//! from, with `-dirty` when that source differed from the commit.
//!
//! The commit is taken here, at build time, not when a run starts: a
//! developer who commits or edits while a run goes on must not change what
//! its later jobs say they were built from (the worker's check compares the
//! coordinator's commit with its own, and failed candidates when the tree
//! moved under a running binary).

use std::path::Path;
use std::process::Command;

/// What builds the binary, relative to this crate: the dirty check looks
/// only here, since results an experiment writes are tracked files too.
const SOURCE: [&str; 5] = [
    "../core",
    "../trainer",
    ".",
    "../knowledge",
    "../Cargo.lock",
];

fn main() {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = Command::new(rustc)
        .arg("--version")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map_or_else(|| "unknown".to_string(), |v| v.trim().to_string());
    println!("cargo:rustc-env=CORRAL_RUSTC_VERSION={version}");
    println!("cargo:rerun-if-env-changed=RUSTC");
    println!("cargo:rustc-env=CORRAL_COMMIT={}", commit());
}

/// `git` in this crate's folder, its output when it succeeds.
fn git(args: &[&str]) -> Option<String> {
    Command::new("git")
        .arg("-C")
        .arg(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

/// Asks cargo to run this again when `path` changes; only for a path that
/// exists, since a missing one would rerun it (and rebuild the crate) on
/// every build.
fn watch(path: &Path) {
    if path.exists() {
        println!("cargo:rerun-if-changed={}", path.display());
    }
}

fn commit() -> String {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    for path in SOURCE {
        watch(&here.join(path));
    }
    let Some(head) = git(&["rev-parse", "HEAD"]) else {
        return "unknown".into();
    };
    // A crate vendored inside another project's checkout is not built from
    // that project's commits.
    let top = git(&["rev-parse", "--show-toplevel"]).map(std::path::PathBuf::from);
    if top.and_then(|t| t.canonicalize().ok()) != here.join("..").canonicalize().ok() {
        return "unknown".into();
    }
    // A new commit moves HEAD or the branch it names (a loose ref, or a line
    // of packed-refs), in the checkout's own git folder or the shared one.
    let mut refs = vec!["HEAD".to_string(), "packed-refs".to_string()];
    refs.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for r in &refs {
        if let Some(path) = git(&["rev-parse", "--git-path", r]) {
            watch(&here.join(path));
        }
    }
    let mut args = vec!["status", "--porcelain", "--untracked-files=no", "--"];
    args.extend(SOURCE);
    let dirty = git(&args).is_some_and(|s| !s.is_empty());
    if dirty { format!("{head}-dirty") } else { head }
}
