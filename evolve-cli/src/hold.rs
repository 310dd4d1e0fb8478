//! Holds for fault tests: a process that reaches the point `CORRAL_HOLD`
//! names waits there until the test releases it, so a kill, a stop or a
//! cancel lands at that point whatever the machine's speed, instead of
//! racing the work it means to cut.
//!
//! `CORRAL_HOLD=POINT` and `CORRAL_HOLD_DIR=DIR`. A point is a stage and
//! what it works on, `stage/detail` (`train/iter-01/cand-1`); `POINT` names
//! one, or a whole stage (`train`). The first process or thread to reach a
//! matching point creates `DIR/{NAME}.held` (`NAME` is `POINT` with `/` as
//! `_`), writes the point it reached into it and waits until `DIR/{NAME}.go`
//! exists, or the `.held` file is gone, or 15 minutes have passed (an
//! error); later arrivals pass, so a job submitted again or a resumed run is
//! not held twice. Cluster executors
//! hand both variables to their jobs. Unset, a hold costs one lookup of the
//! environment.

use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::time::Duration;

/// The variable naming the point to hold at.
pub const POINT_VAR: &str = "CORRAL_HOLD";
/// The variable naming the folder of the hold's files.
pub const DIR_VAR: &str = "CORRAL_HOLD_DIR";

/// How often a held process looks for its release.
const POLL: Duration = Duration::from_millis(10);
/// How long it waits at most: far beyond any test's own limits.
const LIMIT: Duration = Duration::from_secs(15 * 60);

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
    // A test that died without releasing (killed, or its folder cleaned
    // up) must not leave a cluster's job waiting for good.
    let go = dir.join(format!("{name}.go"));
    let since = std::time::Instant::now();
    while !go.exists() && held.exists() {
        if since.elapsed() > LIMIT {
            bail!(
                "held at {stage}/{detail} for {} minutes without a release ({} never appeared)",
                LIMIT.as_secs() / 60,
                go.display()
            );
        }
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
