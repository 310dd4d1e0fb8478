//! The replay designer: answers every request with the reply a recorded run
//! got for the same generation, candidate and attempt, so a run can be
//! re-trained or re-analysed without calling a model.

use super::{Designer, Reply, Request};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// Replies from a recorded run directory.
pub struct Replay {
    dir: PathBuf,
}

/// Where a run keeps the reply to (generation, candidate, attempt).
pub fn reply_path(run: &Path, iteration: usize, candidate: usize, attempt: usize) -> PathBuf {
    run.join(format!(
        "iter-{iteration:02}/cand-{candidate}/reply-{attempt}.json"
    ))
}

impl Replay {
    /// Replays the run in `dir`.
    pub fn open(dir: &Path) -> Result<Self> {
        if !dir.join("manifest.json").is_file() {
            bail!(
                "{} is not a corral evolve run (no manifest.json)",
                dir.display()
            );
        }
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }
}

impl Designer for Replay {
    fn name(&self) -> String {
        format!("replay of {}", self.dir.display())
    }

    fn design(&mut self, req: &Request<'_>) -> Result<Reply> {
        let path = reply_path(&self.dir, req.iteration, req.candidate, req.attempt);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "the recorded run has no reply for generation {}, candidate {}, attempt {} ({})",
                req.iteration,
                req.candidate,
                req.attempt,
                path.display()
            )
        })?;
        let mut reply: Reply = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a recorded reply", path.display()))?;
        reply.cached = true;
        Ok(reply)
    }
}
