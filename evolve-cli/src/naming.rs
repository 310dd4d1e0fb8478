//! Names of the run directories the commands make when not given one.

use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

/// `runs/{stem}__{seconds since the Unix epoch}`: runs started a second or
/// more apart get their own directories.
#[must_use]
pub fn timestamped_run(stem: &str) -> PathBuf {
    let time = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from(format!("runs/{stem}__{time}"))
}
