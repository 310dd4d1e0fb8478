//! Asking the designer for one candidate: its prompt, the repairs of
//! replies that fail their checks, the review's revisions, and the record
//! of every reply and review (reread on resume, so nothing is asked twice).

use super::finish::ledger_total;
use super::seed::derive_seed;
use crate::designer::{self, Designer, Request, Stage, Tried};
use crate::hold;
use crate::llm;
use crate::prompts::request::{Parts, render};
use crate::prompts::{Budget, Templates};
use crate::review::{ReviewRequest, Reviewer};
use crate::run_dir::evolve::{
    CandidateDir, CandidateStatus, EvolveConfig, EvolveDir, Knowledge, Parent, Reply, Review, Task,
    candidate_label,
};
use crate::run_dir::{read_json, write_json};
use anyhow::Result;
use corral_trainer::reward::program::{CheckedProgram, Limits, ProgramState};

/// Whether `e` is a server refusing a prompt as longer than its context.
fn context_exceeded(e: &anyhow::Error) -> bool {
    e.chain()
        .filter_map(|c| c.downcast_ref::<llm::LlmError>())
        .any(llm::LlmError::is_context_exceeded)
}

/// Checks a reply: a program that compiles and passes the contract on
/// sampled states; the error is the text the repair prompt quotes.
pub(super) fn validate(reply: &str, states: &[ProgramState]) -> Result<CheckedProgram, String> {
    let code = designer::extract_program(reply)?;
    CheckedProgram::check(&code, Limits::default(), states).map_err(|e| e.to_string())
}

/// What stays fixed while the designer is asked for candidates.
pub(super) struct Session<'a> {
    pub cfg: &'a EvolveConfig,
    pub run: &'a EvolveDir,
    pub templates: &'a Templates,
    pub task: &'a Task,
    pub knowledge: &'a [Knowledge],
    pub check_states: &'a [ProgramState],
    pub spent: &'a llm::Ledger,
    /// The LLM designer's context, which its prompts are fitted to.
    pub budget: Option<Budget>,
}

/// Which candidate is asked for, and from what.
pub(super) struct Asked<'a> {
    pub iteration: usize,
    pub candidate: usize,
    pub parent: Option<&'a Parent>,
    pub tried: &'a [Tried],
    /// The run's programs the review stopped so far, one line each.
    pub stopped: &'a [String],
}

/// A candidate's program: as the designer is told about it, and checked.
#[derive(Clone)]
pub(super) struct Candidate {
    pub tried: Tried,
    pub checked: CheckedProgram,
}

/// How asking for a candidate ended.
pub(super) enum Designed {
    /// A program that passes its checks and its review, after this many
    /// replies, of which this many were stopped by the review.
    Program {
        program: Candidate,
        attempts: usize,
        review_failures: usize,
    },
    /// No program to train: out of repairs or review rounds, or the
    /// designer (or the reviewer) could not answer.
    Failed {
        status: CandidateStatus,
        error: String,
        attempts: usize,
        review_failures: usize,
    },
}

impl Designed {
    fn failed(status: CandidateStatus, error: String, attempts: usize, reviews: usize) -> Self {
        Self::Failed {
            status,
            error,
            attempts,
            review_failures: reviews,
        }
    }
}

impl Session<'_> {
    /// Asks for one candidate, sending failed replies back for repair and
    /// programs the review stops back for revision, each up to its limit.
    /// Recorded replies and reviews are reused (resume), new ones recorded.
    pub(super) fn design(
        &self,
        designer: &mut dyn Designer,
        mut reviewer: Option<&mut (dyn Reviewer + '_)>,
        a: &Asked<'_>,
    ) -> Result<Designed> {
        let (it, c) = (a.iteration, a.candidate);
        let cand = self.run.candidate(it, c);
        let mut failure: Option<(String, String)> = None;
        // The last review that stopped a program, with that program's genome.
        let mut last_review: Option<(Review, Option<serde_json::Value>)> = None;
        let (mut repairs, mut review_failures, mut attempt) = (0, 0, 0);
        // Cut once when the server says a prompt overran its context.
        let mut budget = self.budget;
        let mut tightened = false;
        loop {
            let stage = match (attempt, a.parent, &last_review) {
                (0, None, _) => Stage::Initial,
                (0, Some(_), _) => Stage::Feedback,
                (_, _, Some(_)) => Stage::Revise,
                _ => Stage::Repair,
            };
            let f = failure.as_ref().map(|(r, e)| (r.as_str(), e.as_str()));
            let failed = |status, error| Designed::failed(status, error, attempt, review_failures);
            let parts = Parts {
                templates: self.templates,
                task: self.task,
                knowledge: self.knowledge,
                parent: a.parent,
                stopped: a.stopped,
                trials: self.cfg.trials,
                failure: f,
            };
            let prompt = match render(&parts, budget) {
                Ok(p) => p,
                // Too small a context is this candidate's end, with the reason.
                Err(e) if budget.is_some() => {
                    return Ok(failed(CandidateStatus::Invalid, format!("{e:#}")));
                }
                Err(e) => return Err(e),
            };
            let reply_file = cand.reply(attempt);
            let reply: Reply = if reply_file.exists() {
                read_json(&reply_file)?
            } else {
                write_json(&cand.prompt(attempt), &prompt)?;
                let req = Request {
                    iteration: it,
                    candidate: c,
                    attempt,
                    stage,
                    task: self.task,
                    knowledge: self.knowledge,
                    parent: a.parent,
                    tried: a.tried,
                    failure: f,
                    review: last_review.as_ref().map(|(r, g)| (r, g.as_ref())),
                    prompt: &prompt,
                    seed: derive_seed(self.cfg.seed, &[it as u64, c as u64, attempt as u64]),
                };
                hold::at("design", &candidate_label(it, c))?;
                match designer.design(&req) {
                    Ok(r) => r,
                    Err(e) if context_exceeded(&e) => {
                        if tightened {
                            let why = format!(
                                "the server refused the prompt as longer than its context, \
                                 also cut to about {} tokens: {e:#}",
                                budget.map_or(0, |b| b.prompt())
                            );
                            return Ok(failed(CandidateStatus::Invalid, why));
                        }
                        tightened = true;
                        budget = budget.map(|b| b.tighter());
                        continue;
                    }
                    // A designer that cannot answer (the endpoint is down
                    // after its retries) loses this candidate, not the run.
                    Err(e) => return Ok(failed(CandidateStatus::Unanswered, format!("{e:#}"))),
                }
            };
            let attempts = attempt + 1;
            write_json(&reply_file, &reply)?;
            self.record_spending(designer, reviewer.as_deref())?;
            let error = match validate(&reply.text, self.check_states) {
                Ok(checked) => {
                    let Some(r) = reviewer.as_deref_mut() else {
                        return Ok(Designed::Program {
                            program: candidate(checked, reply.genome),
                            attempts,
                            review_failures,
                        });
                    };
                    let review = match self.review(designer, r, a, attempt, &checked)? {
                        Ok(review) => review,
                        Err(error) => {
                            return Ok(Designed::failed(
                                CandidateStatus::Unanswered,
                                error,
                                attempts,
                                review_failures,
                            ));
                        }
                    };
                    if review.passed {
                        return Ok(Designed::Program {
                            program: candidate(checked, reply.genome),
                            attempts,
                            review_failures,
                        });
                    }
                    review_failures += 1;
                    let reasons = review.reasons();
                    if review_failures > self.cfg.max_reviews {
                        return Ok(Designed::failed(
                            CandidateStatus::Rejected,
                            format!("the review stopped it: {reasons}"),
                            attempts,
                            review_failures,
                        ));
                    }
                    last_review = Some((review, reply.genome.clone()));
                    format!(
                        "the review stopped this program before training. Its reasons:\n{reasons}"
                    )
                }
                Err(e) => {
                    last_review = None;
                    repairs += 1;
                    if repairs > self.cfg.max_repairs {
                        return Ok(Designed::failed(
                            CandidateStatus::Invalid,
                            e,
                            attempts,
                            review_failures,
                        ));
                    }
                    if reply.truncated {
                        format!(
                            "the reply was cut off at the token limit ({e}): write a shorter program and fewer comments"
                        )
                    } else {
                        e
                    }
                }
            };
            failure = Some((reply.text.clone(), error));
            attempt += 1;
        }
    }

    /// The review of reply `attempt`'s program: recorded, or asked for and
    /// recorded; `Err` says why a reviewer could not answer.
    fn review(
        &self,
        designer: &dyn Designer,
        reviewer: &mut dyn Reviewer,
        a: &Asked<'_>,
        attempt: usize,
        program: &CheckedProgram,
    ) -> Result<Result<Review, String>> {
        let (it, c) = (a.iteration, a.candidate);
        let file = self.run.candidate(it, c).review(attempt);
        let review: Review = if file.exists() {
            read_json(&file)?
        } else {
            let req = ReviewRequest {
                task: self.task,
                program,
                seed: derive_seed(self.cfg.seed, &[it as u64, c as u64, attempt as u64, 0x7e]),
            };
            hold::at("review", &candidate_label(it, c))?;
            match reviewer.review(&req) {
                Ok(v) => v,
                Err(e) => return Ok(Err(format!("the reviewer could not answer: {e:#}"))),
            }
        };
        write_json(&file, &review)?;
        self.record_spending(designer, Some(&*reviewer))?;
        Ok(Ok(review))
    }

    /// Keeps `ledger.json` up to date when a model is called.
    fn record_spending(
        &self,
        designer: &dyn Designer,
        reviewer: Option<&dyn Reviewer>,
    ) -> Result<()> {
        if designer.ledger().is_some() || reviewer.is_some_and(|r| r.ledger().is_some()) {
            write_json(
                &self.run.ledger(),
                &ledger_total(self.spent, designer, reviewer),
            )?;
        }
        Ok(())
    }
}

/// The candidate's programs the review stopped, one line each for the
/// feedback (read back from its records, so a resumed run asks the same).
pub(super) fn stopped_by_review(cand: &CandidateDir, label: &str) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut attempt = 0;
    while cand.reply(attempt).exists() {
        let path = cand.review(attempt);
        if path.exists() {
            let r: Review = read_json(&path)?;
            if !r.passed {
                out.push(format!(
                    "- {label}, reply {attempt} (not trained): {}",
                    r.reasons().replace('\n', " ")
                ));
            }
        }
        attempt += 1;
    }
    Ok(out)
}

/// A checked program as the designer is told about it.
pub(super) fn candidate(checked: CheckedProgram, genome: Option<serde_json::Value>) -> Candidate {
    Candidate {
        tried: Tried {
            source: checked.source().to_string(),
            genome,
        },
        checked,
    }
}
