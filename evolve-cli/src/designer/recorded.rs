//! The recorded designer (`--designer recorded`): answers every request with
//! the reply a recorded run got for the same generation, candidate and
//! attempt, so a run can be re-trained or re-analysed without calling a model.

use super::{Designer, Reply, Request};
use crate::run_dir::evolve::EvolveDir;
use anyhow::{Context, Result, bail};
use std::path::Path;

/// Replies from a recorded run directory.
pub struct Recorded {
    run: EvolveDir,
}

impl Recorded {
    /// Replays the run in `dir`.
    pub fn open(dir: &Path) -> Result<Self> {
        let run = EvolveDir::new(dir);
        if !run.manifest().is_file() {
            bail!(
                "{} is not a corral evolve run (no manifest.json)",
                dir.display()
            );
        }
        Ok(Self { run })
    }
}

impl Designer for Recorded {
    fn name(&self) -> String {
        format!("recorded replies of {}", self.run.path().display())
    }

    fn design(&mut self, req: &Request<'_>) -> Result<Reply> {
        let path = self
            .run
            .candidate(req.iteration, req.candidate)
            .reply(req.attempt);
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
