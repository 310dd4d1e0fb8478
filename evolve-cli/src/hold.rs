//! Holds for fault tests: a process that reaches the point `CORRAL_HOLD`
//! names waits there until the test releases it, so a kill, a stop or a
//! cancel lands at that point whatever the machine's speed, instead of
//! racing the work it means to cut.
//!
//! `CORRAL_HOLD=POINT` and `CORRAL_HOLD_DIR=DIR`. A point is a stage and
//! what it works on, `stage/detail` (`train/iter-01/cand-1`); `POINT` names
//! one, or a whole stage (`train`). The first process or thread to reach a
//! matching point creates `DIR/{POINT}.held`, writes the detail into it and
//! waits until `DIR/{POINT}.go` exists; later arrivals pass, so a job
//! submitted again or a resumed run is not held twice. Cluster executors
//! hand both variables to their jobs. Unset, a hold costs one lookup of the
//! environment.

use anyhow::{Context, Result};
use std::path::PathBuf;
use std::time::Duration;

/// The variable naming the point to hold at.
pub const POINT_VAR: &str = "CORRAL_HOLD";
/// The variable naming the folder of the hold's files.
pub const DIR_VAR: &str = "CORRAL_HOLD_DIR";

/// How often a held process looks for its release.
const POLL: Duration = Duration::from_millis(10);

/// Holds here if `CORRAL_HOLD` names `stage` or `stage/detail` and no one
/// has been held there before; returns once released.
pub fn at(stage: &str, detail: &str) -> Result<()> {
    let Ok(point) = std::env::var(POINT_VAR) else {
        return Ok(());
    };
    if point != stage && point != format!("{stage}/{detail}") {
        return Ok(());
    }
    let dir = PathBuf::from(
        std::env::var_os(DIR_VAR)
            .with_context(|| format!("{POINT_VAR} is set, but {DIR_VAR} is not"))?,
    );
    let name = point.replace('/', "_");
    let held = dir.join(format!("{name}.held"));
    // Written aside and linked into place, so whoever sees the file sees
    // its detail, and only one arrival wins the link.
    let aside = dir.join(format!(
        "{name}.{}-{:?}.tmp",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::write(&aside, format!("{stage}/{detail}\n"))
        .with_context(|| format!("writing {}", aside.display()))?;
    let won = std::fs::hard_link(&aside, &held);
    std::fs::remove_file(&aside).with_context(|| format!("removing {}", aside.display()))?;
    match won {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("creating {}", held.display())),
    }
    let go = dir.join(format!("{name}.go"));
    while !go.exists() {
        std::thread::sleep(POLL);
    }
    Ok(())
}

/// The hold's variables as this process has them, for a job's environment.
#[must_use]
pub fn forwarded() -> Vec<(&'static str, String)> {
    [POINT_VAR, DIR_VAR]
        .into_iter()
        .filter_map(|k| std::env::var(k).ok().map(|v| (k, v)))
        .collect()
}
