//! The `corral` binary as the tests run it, and their scratch folders.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh, empty folder for one test (`name` unique in its test binary).
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("corral-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `corral` with `args`, run to the end.
pub fn corral(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_corral"))
        .args(args)
        .output()
        .unwrap()
}

/// `corral` with `args`, which must succeed.
pub fn corral_ok(args: &[&str]) -> Output {
    succeeded(corral(args), args)
}

/// [`corral_ok`] with its cache folder (`CORRAL_CACHE_DIR`, where kept
/// students go) at `cache`.
pub fn corral_ok_cached(args: &[&str], cache: &Path) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_corral"))
        .args(args)
        .env("CORRAL_CACHE_DIR", cache)
        .output()
        .unwrap();
    succeeded(out, args)
}

/// `out`, once it is known to be a success of `corral args`.
fn succeeded(out: Output, args: &[&str]) -> Output {
    assert!(
        out.status.success(),
        "corral {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The JSON file at `path`.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}
