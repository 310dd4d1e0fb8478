//! A finished training as a candidate result (analysed, with its episodes
//! recorded), and the run's spending with its models.

use crate::analyzer;
use crate::designer::Designer;
use crate::hold;
use crate::llm;
use crate::review::Reviewer;
use crate::run_dir::evolve::{CandidateDir, CandidateResult, CandidateStatus};
use crate::train::{RewardChoice, TrainOutcome};
use anyhow::{Context, Result};
use corral_trainer::reward::program::CheckedProgram;
use corral_trainer::scenario_file::NamedScenario;

/// The model's spending over every process of the run: the designer's and
/// the reviewer's.
pub(super) fn ledger_total(
    spent: &llm::Ledger,
    designer: &dyn Designer,
    reviewer: Option<&dyn Reviewer>,
) -> llm::Ledger {
    let mut total = spent.clone();
    for now in [designer.ledger(), reviewer.and_then(Reviewer::ledger)]
        .into_iter()
        .flatten()
    {
        total.requests += now.requests;
        total.cache_hits += now.cache_hits;
        total.retries += now.retries;
        total.prompt_tokens += now.prompt_tokens;
        total.cached_prompt_tokens += now.cached_prompt_tokens;
        total.completion_tokens += now.completion_tokens;
        total.cost_usd += now.cost_usd;
    }
    total
}

/// A finished training as a candidate result: analysed, or failed with
/// its error.
pub(super) fn finish(
    named: &NamedScenario,
    cand: &CandidateDir,
    label: &str,
    program: &CheckedProgram,
    (attempts, review_failures): (usize, usize),
    out: Result<TrainOutcome>,
) -> Result<CandidateResult> {
    let sc = &named.scenario;
    let mut r = CandidateResult {
        label: label.to_string(),
        status: CandidateStatus::Failed,
        error: None,
        attempts,
        review_failures,
        eval: None,
        analysis: None,
        train_seconds: 0.0,
    };
    match out {
        Ok(o) => {
            r.analysis = Some(analyzer::analyse(
                &cand.train(),
                &program.names(),
                sc.pursuers(),
            )?);
            record_candidate(named, cand, label, program, &o)?;
            r.status = CandidateStatus::Trained;
            r.eval = Some(o.eval);
            r.train_seconds = o.train_seconds;
        }
        // A full or read-only disk is no fault of the candidate: stop, and
        // leave it to train again on resume. Its unfinished training's
        // records (a line cut short by the full disk among them) are removed:
        // the resume trains it from the start.
        Err(e) if crate::run_dir::disk_refused(&e) => {
            let _ = std::fs::remove_dir_all(cand.train().path());
            return Err(e);
        }
        Err(e) => r.error = Some(format!("{e:#}")),
    }
    Ok(r)
}

/// Episodes recorded per trained candidate (`episodes.mcap` beside its
/// program), on the same seeds for every candidate.
const RECORDED_EPISODES: usize = 2;

/// Records a trained candidate's first evaluation episodes with its reward.
fn record_candidate(
    named: &NamedScenario,
    cand: &CandidateDir,
    label: &str,
    program: &CheckedProgram,
    o: &TrainOutcome,
) -> Result<()> {
    let blobs: Vec<Vec<u8>> = o
        .actors
        .iter()
        .map(|p| std::fs::read(p).with_context(|| format!("reading {}", p.display())))
        .collect::<Result<_>>()?;
    let actors = corral_trainer::export::parse_team(&blobs)?;
    let reward = RewardChoice::Program("program.rhai".into(), program.clone());
    hold::at("record", label)?;
    crate::train::record(
        named,
        corral_trainer::sim::rollout::Policy::Actors(&actors),
        &reward,
        &format!("{label} (train/actor.crla)"),
        RECORDED_EPISODES,
        &cand.recording(),
    )
    .with_context(|| format!("recording {label}"))?;
    Ok(())
}
