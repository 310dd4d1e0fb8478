//! What the report reads of a run: its records, through `run_dir` only.

use crate::run_dir::evolve::{
    CandidateResult, EvolveConfig, EvolveDir, EvolveManifest, Generation, KnowledgeRecord, Outcome,
    Reply,
};
use crate::run_dir::read_json;
use crate::run_dir::train::TrainDir;
use anyhow::{Context, Result};
use corral_trainer::reward::program::{CheckedProgram, Limits};
use corral_trainer::scenario_file::{self, NamedScenario};
use std::path::Path;

/// One candidate as the report shows it.
pub(super) struct Candidate {
    pub(super) result: CandidateResult,
    pub(super) program: Option<String>,
    pub(super) names: Vec<String>,
    pub(super) replies: Vec<Reply>,
    /// Training episodes binned: (env steps, success rate, team return).
    pub(super) curve: Vec<(f64, f64, f64)>,
}

/// What the report reads from a run directory.
pub(super) struct Run {
    pub(super) name: String,
    pub(super) config: EvolveConfig,
    pub(super) scenario: NamedScenario,
    pub(super) knowledge: Option<KnowledgeRecord>,
    pub(super) generations: Vec<(Generation, Vec<Candidate>)>,
    pub(super) outcome: Option<Outcome>,
}

/// Bins of training episodes for the curves.
pub(super) const CURVE_BINS: usize = 40;

pub(super) fn curve(train: &TrainDir) -> Result<Vec<(f64, f64, f64)>> {
    // A candidate that never trained has no records.
    if !train.episode_stats().exists() {
        return Ok(Vec::new());
    }
    let eps: Vec<(f64, f64, f64)> = train
        .read_episode_stats()?
        .iter()
        .map(|e| {
            let team = e.returns.iter().sum::<f64>() / e.returns.len().max(1) as f64;
            (e.env_steps as f64, f64::from(u8::from(e.success)), team)
        })
        .collect();
    let per = eps.len().div_ceil(CURVE_BINS).max(1);
    Ok(eps
        .chunks(per)
        .map(|c| {
            let k = c.len() as f64;
            let s = c
                .iter()
                .fold((0.0, 0.0, 0.0), |a, e| (a.0 + e.0, a.1 + e.1, a.2 + e.2));
            (s.0 / k, s.1 / k, s.2 / k)
        })
        .collect())
}

pub(super) fn component_names(source: &str, scenario: &NamedScenario) -> Vec<String> {
    CheckedProgram::for_scenario(source, &scenario.scenario, Limits::default())
        .map(|p| p.names())
        .unwrap_or_default()
}

impl Run {
    pub(super) fn load(dir: &Path) -> Result<Self> {
        let run = EvolveDir::new(dir);
        let manifest: EvolveManifest = read_json(&run.manifest())
            .with_context(|| format!("{} is not an evolution run", dir.display()))?;
        let config = manifest.config;
        let mut scenario =
            scenario_file::parse(&manifest.provenance.scenario_toml, "the run's manifest")?;
        scenario.name = manifest.provenance.scenario_name;
        let kpath = run.knowledge();
        let knowledge = if kpath.exists() {
            Some(read_json(&kpath)?)
        } else {
            None
        };
        let mut generations = Vec::new();
        for it in 0.. {
            let spath = run.generation(it);
            if !spath.exists() {
                break;
            }
            let g: Generation = read_json(&spath)?;
            let mut cands = Vec::new();
            for r in &g.candidates {
                let cand = run.candidate_at(&r.label);
                let program = std::fs::read_to_string(cand.program()).ok();
                let mut replies = Vec::new();
                for attempt in 0.. {
                    let p = cand.reply(attempt);
                    if !p.exists() {
                        break;
                    }
                    replies.push(read_json::<Reply>(&p)?);
                }
                cands.push(Candidate {
                    names: program
                        .as_deref()
                        .map(|s| component_names(s, &scenario))
                        .unwrap_or_default(),
                    curve: curve(&cand.train())?,
                    result: r.clone(),
                    program,
                    replies,
                });
            }
            generations.push((g, cands));
        }
        let opath = run.outcome();
        let outcome = if opath.exists() {
            Some(read_json::<Outcome>(&opath)?)
        } else {
            None
        };
        let name = dir.file_name().map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        Ok(Self {
            name,
            config,
            scenario,
            knowledge,
            generations,
            outcome,
        })
    }

    pub(super) fn candidate(&self, label: &str) -> Option<&Candidate> {
        self.generations
            .iter()
            .flat_map(|(_, c)| c)
            .find(|c| c.result.label == label)
    }

    pub(super) fn best(&self) -> Option<&str> {
        self.outcome.as_ref().map(|o| o.best.as_str()).or_else(|| {
            self.generations
                .last()
                .and_then(|(g, _)| g.best_so_far.as_deref())
        })
    }
}
