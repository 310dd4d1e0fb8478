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

/// Runs `command` to its end; it must succeed (the failure shows its exit
/// status and stderr).
pub fn succeeds(command: &mut Command) -> Output {
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "corral failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `command` to its end; it must fail. What it said on stderr.
pub fn fails(command: &mut Command) -> String {
    let out = command.output().unwrap();
    assert!(
        !out.status.success(),
        "it succeeded: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `corral` with `args`, which must fail: what it said on stderr.
pub fn corral_fails(args: &[&str]) -> String {
    fails(Command::new(env!("CARGO_BIN_EXE_corral")).args(args))
}

/// Writes the tests' small evolution settings to `path`: 2 generations of
/// 2 candidates, each trained from scratch as a residual on greedy pursuit
/// by MAPPO on 8 environments for `env_steps` transitions, with the TOML
/// lines `top` (`trials = 50\nworkers = 2\n`) before the `[train]` table.
pub fn evolve_config(path: &Path, top: &str, env_steps: u64) -> PathBuf {
    std::fs::write(
        path,
        format!(
            "generations = 2\ncandidates = 2\n{top}\
             [train]\ninit = \"scratch\"\nbase = \"greedy\"\nenv_steps = {env_steps}\n[train.mappo]\nenvs = 8\n"
        ),
    )
    .unwrap();
    path.to_path_buf()
}

/// The arguments `words` (split at spaces), then `--config config --out out`.
pub fn with_config<'a>(words: &'a str, config: &'a Path, out: &'a Path) -> Vec<&'a str> {
    let mut args: Vec<&str> = words.split(' ').collect();
    args.extend([
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    args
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
