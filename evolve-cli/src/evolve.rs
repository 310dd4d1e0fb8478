//! `corral evolve`: the paper's loop. Retrieve knowledge for the task; each
//! generation, the designer writes K candidate programs (sent back for
//! repair when a reply has no usable program or fails its checks, and for
//! revision when the review stops it); the reviewed ones are trained and
//! evaluated through the executor; the analyzer
//! reports on each; the best so far (by success rate, then mean capture
//! steps) is fed back to the designer. The loop stops when the best
//! program's rewards on the benchmark set change by less than epsilon (eq. 7)
//! or at the iteration limit.
//!
//! Everything lands in the run directory, written atomically, and a
//! candidate with a `result.json` is never redone: `--resume` continues a
//! killed run and, since every seed derives from the run's seed and the
//! candidate's place, reaches the same result.

use crate::analyzer::{self, Benchmark};
use crate::designer::{self, Designer, Parent, Request, Stage, Tried};
use crate::executor::{Executor, Job, interrupt};
use crate::hold;
use crate::llm;
use crate::prompts::{self, Budget, Rendered, Templates};
use crate::rag;
use crate::review::{self, ReviewRequest, Reviewer};
use crate::run_dir::evolve::{
    CandidateDir, CandidateResult, CandidateStatus, DesignerKind, EvolveConfig, EvolveDir,
    EvolveManifest, Generation, Knowledge, KnowledgeRecord, Outcome, Reply, Retrieval,
    RetrievalQuery, Review, ReviewerKind, Task, candidate_label,
};
use crate::run_dir::job::{JOB_FORMAT, JobSpec, Learner};
use crate::run_dir::{Provenance, commit, read_json, write_atomic, write_json};
use crate::train::{Bars, RewardChoice, TrainOutcome};
use anyhow::{Context, Result, bail};
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::reward::program::{
    CheckedProgram, Limits, ProgramState, STATE_API, sample_states,
};
use corral_trainer::scenario_file::{self, NamedScenario};
use corral_trainer::sim::eval::EvalResult;
use indicatif::MultiProgress;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

/// A seed for one part of a run (generation, candidate, ...), derived from
/// the run's seed. The run's seed is scrambled before the first part joins
/// it: xor-ing them directly gave run 1's generation 0 the seeds of run 0's
/// generation 1, so runs with different seeds trained identical candidates.
fn derive_seed(seed: u64, parts: &[u64]) -> u64 {
    let scramble = |mut h: u64| {
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^ (h >> 33)
    };
    let mut h = scramble(seed ^ 0x9e37_79b9_7f4a_7c15);
    for p in parts {
        h = scramble(h ^ p);
    }
    h
}

fn better(a: &EvalResult, b: &EvalResult) -> bool {
    let steps = |e: &EvalResult| {
        if e.mean_capture_steps.is_finite() {
            e.mean_capture_steps
        } else {
            f64::INFINITY
        }
    };
    a.success_rate > b.success_rate || (a.success_rate == b.success_rate && steps(a) < steps(b))
}

/// The queries the knowledge is retrieved with: the task, then one per
/// kind of component the designer will want examples of.
fn knowledge_queries(task: &Task) -> Vec<String> {
    let mut q = vec![
        format!("design a reward for {}", task.describe()),
        "reward component rewarding pursuers for closing the distance to the evader".into(),
        "capture bonus reward component".into(),
        "surround the evader reward component with even angular spacing".into(),
        "time penalty reward component to capture sooner".into(),
        "collision penalty between pursuers reward component".into(),
    ];
    if task.evaders > 1 {
        q.push(
            "reward component assigning pursuers to evaders, balanced pair assignment code".into(),
        );
    }
    if task.obstacles > 0 {
        q.push("obstacle clearance reward component".into());
    }
    q
}

fn retrieve(cfg: &EvolveConfig, task: &Task) -> Result<(Vec<Knowledge>, Retrieval)> {
    let defaults = rag::Options::default();
    let mut dirs = defaults.dirs.clone();
    dirs.extend(cfg.docs.iter().cloned());
    let leave_out = if cfg.paper_answers {
        Vec::new()
    } else {
        rag::PAPER_ANSWERS.iter().map(|d| d.to_string()).collect()
    };
    let base = rag::KnowledgeBase::build(&rag::Options {
        dirs,
        leave_out,
        ..defaults
    })?;
    for w in base.warnings() {
        eprintln!("corral: {w}");
    }
    let mut out: Vec<Knowledge> = Vec::new();
    let mut log = Vec::new();
    for (i, q) in knowledge_queries(task).into_iter().enumerate() {
        let k = if i == 0 { cfg.knowledge_k } else { 2 };
        let hits = base.query(&q, k, rag::Mode::Fused)?;
        log.push(RetrievalQuery {
            hits: hits.iter().map(|h| h.chunk.id.clone()).collect(),
            query: q,
        });
        for h in hits {
            if !out.iter().any(|x| x.id == h.chunk.id) {
                out.push(Knowledge {
                    id: h.chunk.id.clone(),
                    heading: h.chunk.heading_line(),
                    text: h.chunk.text.clone(),
                });
            }
        }
    }
    let dense = format!("{:?}", base.dense);
    Ok((
        out,
        Retrieval::Queries {
            dense,
            queries: log,
        },
    ))
}

/// The chunks as the prompt shows them; `of` is how many were retrieved.
fn knowledge_text(k: &[Knowledge], of: usize) -> String {
    if of == 0 {
        return "(no knowledge retrieved)".into();
    }
    let mut text = k
        .iter()
        .map(|c| format!("## {} [{}]\n\n{}", c.heading, c.id, c.text))
        .collect::<Vec<_>>()
        .join("\n\n");
    if k.len() < of {
        text.push_str(&format!(
            "\n\n({} more retrieved chunks left out to fit the model's context)",
            of - k.len()
        ));
    }
    text
}

fn feedback_values(parent: &Parent) -> Vec<(&'static str, String)> {
    let e = &parent.eval;
    let a = &parent.analysis;
    let evaluation = format!(
        "capture (success) rate {:.1}% [{:.1}, {:.1}]; mean capture steps {:.2} of the successful trials; {:.2} teammate contacts per trial; pursuers bunched within 120 degrees at {:.0}% of steps",
        100.0 * e.success_rate,
        100.0 * e.success_ci[0],
        100.0 * e.success_ci[1],
        e.mean_capture_steps,
        e.contacts_per_trial,
        100.0 * e.bunched_share
    );
    let components = a
        .components
        .iter()
        .map(|c| {
            format!(
                "- `{}`: {:?}; max {:.3}, mean {:.3}, min {:.3}; F = {:.3}; share {:.0}%",
                c.name,
                c.samples
                    .iter()
                    .map(|x| (x * 1000.0).round() / 1000.0)
                    .collect::<Vec<_>>(),
                c.max,
                c.mean,
                c.min,
                c.sparsity,
                100.0 * c.share
            )
        })
        .collect::<Vec<_>>()
        .join("\n");
    let analysis = format!(
        "{} training episodes; success over the last fifth {:.1}%; total F = {:.3}; mean within-episode variance (eq. 6) {:.4}; largest step change {:.1} standard deviations{}\n{}",
        a.episodes,
        100.0 * a.late_success,
        a.total_sparsity,
        a.mean_variance,
        a.jump_ratio,
        a.mse_vs_previous.map_or(String::new(), |m| format!(
            "; MSE against the previous generation (eq. 7) {m:.5}"
        )),
        if a.flags.is_empty() {
            "No flags.".to_string()
        } else {
            a.flags
                .iter()
                .map(|f| format!("- {f}"))
                .collect::<Vec<_>>()
                .join("\n")
        }
    );
    vec![
        ("evaluation", evaluation),
        ("components", components),
        (
            "returns",
            format!(
                "{:?}",
                a.returns
                    .iter()
                    .map(|x| (x * 100.0).round() / 100.0)
                    .collect::<Vec<_>>()
            ),
        ),
        ("analysis", analysis),
    ]
}

/// What one request is made of, before it is fitted to a context.
struct Parts<'a> {
    templates: &'a Templates,
    task: &'a Task,
    knowledge: &'a [Knowledge],
    parent: Option<&'a Parent>,
    /// The run's programs the review stopped so far, one line each.
    stopped: &'a [String],
    trials: usize,
    /// A repair's failed reply and its error.
    failure: Option<(&'a str, &'a str)>,
}

/// The chat messages for one request, fitted to `budget` when there is one
/// (an LLM's context). What goes first, least needed first: retrieved
/// chunks from the lowest ranked; the feedback's evaluation, training
/// figures and the review's list; a repair's failed reply, then the parent
/// program, each halved down to 200 characters; then the parent. The task,
/// the state API and the error being repaired are never cut; a prompt that
/// cannot fit without them is an error saying what to change.
fn render(p: &Parts<'_>, budget: Option<Budget>) -> Result<Rendered> {
    let (knowledge, parent, failure) = (p.knowledge, p.parent, p.failure);
    let mut fit = Fit {
        chunks: knowledge.len(),
        details: true,
        reply: failure.map(|(r, _)| r.chars().count()),
        parent: parent.map(|p| p.source.chars().count()),
    };
    let mut trimmed = Vec::new();
    loop {
        let mut r = compose(p, &fit)?;
        let Some(b) = budget else { return Ok(r) };
        let need = prompts::estimate_tokens(&r.messages);
        if need <= b.prompt() {
            r.trimmed = trimmed;
            r.max_tokens = b.reply;
            return Ok(r);
        }
        let halve = |n: &mut Option<usize>| match n {
            Some(k) if *k > MIN_KEPT => {
                *k = (*k / 2).max(MIN_KEPT);
                true
            }
            _ => false,
        };
        if fit.chunks > 0 {
            fit.chunks -= 1;
            trimmed.push(format!("knowledge chunk {}", knowledge[fit.chunks].id));
        } else if parent.is_some() && fit.details {
            fit.details = false;
            trimmed.push("the evaluation, the training figures and the review's list".into());
        } else if halve(&mut fit.reply) {
            trimmed.push(format!(
                "the failed reply, to {} characters",
                fit.reply.unwrap_or(0)
            ));
        } else if halve(&mut fit.parent) {
            trimmed.push(format!(
                "the parent program, to {} characters",
                fit.parent.unwrap_or(0)
            ));
        } else if fit.parent.is_some_and(|k| k > 0) {
            fit.parent = Some(0);
            trimmed.push("the parent program".into());
        } else {
            bail!(
                "the prompt needs about {need} tokens, more than the {} a context of {} \
                 leaves it after {} for the reply: raise --llm-context (if the model has more) \
                 or lower --llm-max-tokens",
                b.prompt(),
                b.context,
                b.reply
            );
        }
    }
}

/// Characters a halved text keeps at least.
const MIN_KEPT: usize = 200;

/// How much of each part a prompt keeps.
struct Fit {
    /// Retrieved chunks kept, best ranked first.
    chunks: usize,
    /// The feedback's evaluation, training figures and the review's list.
    details: bool,
    /// Characters kept of the failed reply.
    reply: Option<usize>,
    /// Characters kept of the parent program.
    parent: Option<usize>,
}

/// `text` cut to its first and last `keep / 2` characters, saying how much
/// is left out between them.
fn shorten(text: &str, keep: usize) -> String {
    let n = text.chars().count();
    if n <= keep {
        return text.to_string();
    }
    let head: String = text.chars().take(keep / 2).collect();
    let tail: String = text.chars().skip(n - keep / 2).collect();
    format!(
        "{head}\n[... {} characters left out to fit the model's context ...]\n{tail}",
        n - keep
    )
}

/// The messages with the parts `fit` keeps: the system text and the shared
/// context (the same bytes for every request of a run that fits whole),
/// then the request's own turns.
fn compose(p: &Parts<'_>, fit: &Fit) -> Result<Rendered> {
    let Parts {
        templates: t,
        task,
        knowledge,
        parent,
        stopped,
        trials,
        failure,
    } = *p;
    let task_line = task.describe();
    let ktext = knowledge_text(&knowledge[..fit.chunks], knowledge.len());
    let shared = [
        ("task", task_line.as_str()),
        ("learner", task.learner()),
        ("state_api", STATE_API),
        ("knowledge", ktext.as_str()),
    ];
    let system = format!(
        "{}\n\n{}",
        t.system.trim(),
        prompts::fill(&t.context, &shared)?.trim()
    );
    let first = match parent {
        None => prompts::fill(&t.initial, &shared)?,
        Some(p) => {
            let left_out = "(left out to fit the model's context)".to_string();
            let extra: Vec<(&str, String)> = if fit.details {
                feedback_values(p)
            } else {
                feedback_values(p)
                    .into_iter()
                    .map(|(k, _)| (k, left_out.clone()))
                    .collect()
            };
            let trials = trials.to_string();
            let reviews = if !fit.details {
                left_out.clone()
            } else if stopped.is_empty() {
                "None so far.".to_string()
            } else {
                stopped.join("\n")
            };
            let program = shorten(&p.source, fit.parent.unwrap_or(usize::MAX));
            let mut values: Vec<(&str, &str)> = shared.to_vec();
            values.extend([
                ("parent", p.label.as_str()),
                ("program", program.as_str()),
                ("trials", trials.as_str()),
                ("reviews", reviews.as_str()),
            ]);
            values.extend(extra.iter().map(|(k, v)| (*k, v.as_str())));
            prompts::fill(&t.feedback, &values)?
        }
    };
    let mut turns = vec![("user", first)];
    if let Some((reply, error)) = failure {
        let reply = shorten(reply, fit.reply.unwrap_or(usize::MAX));
        turns.push(("assistant", reply.clone()));
        turns.push((
            "user",
            prompts::fill(&t.repair, &[("error", error), ("reply", &reply)])?,
        ));
    }
    Ok(prompts::messages(&system, &turns))
}

/// Whether `e` is a server refusing a prompt as longer than its context.
fn context_exceeded(e: &anyhow::Error) -> bool {
    e.chain()
        .filter_map(|c| c.downcast_ref::<llm::LlmError>())
        .any(llm::LlmError::is_context_exceeded)
}

/// Checks a reply: a program that compiles and passes the contract on
/// sampled states; the error is the text the repair prompt quotes.
fn validate(reply: &str, states: &[ProgramState]) -> Result<CheckedProgram, String> {
    let code = designer::extract_program(reply)?;
    CheckedProgram::check(&code, Limits::default(), states).map_err(|e| e.to_string())
}

/// What stays fixed while the designer is asked for candidates.
struct Session<'a> {
    cfg: &'a EvolveConfig,
    run: &'a EvolveDir,
    templates: &'a Templates,
    task: &'a Task,
    knowledge: &'a [Knowledge],
    check_states: &'a [ProgramState],
    spent: &'a llm::Ledger,
    /// The LLM designer's context, which its prompts are fitted to.
    budget: Option<Budget>,
}

/// Which candidate is asked for, and from what.
struct Asked<'a> {
    iteration: usize,
    candidate: usize,
    parent: Option<&'a Parent>,
    tried: &'a [Tried],
    /// The run's programs the review stopped so far, one line each.
    stopped: &'a [String],
}

/// A candidate's program: as the designer is told about it, and checked.
#[derive(Clone)]
struct Candidate {
    tried: Tried,
    checked: CheckedProgram,
}

/// How asking for a candidate ended.
enum Designed {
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

impl Session<'_> {
    /// Asks for one candidate, sending failed replies back for repair and
    /// programs the review stops back for revision, each up to its limit.
    /// Recorded replies and reviews are reused (resume), new ones recorded.
    fn design(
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
            let failed = |status, error: String| Designed::Failed {
                status,
                error,
                attempts: attempt,
                review_failures,
            };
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
                    let review_file = cand.review(attempt);
                    let review: Review = if review_file.exists() {
                        read_json(&review_file)?
                    } else {
                        let req = ReviewRequest {
                            task: self.task,
                            source: checked.source(),
                            seed: derive_seed(
                                self.cfg.seed,
                                &[it as u64, c as u64, attempt as u64, 0x7e],
                            ),
                        };
                        hold::at("review", &candidate_label(it, c))?;
                        match r.review(&req) {
                            Ok(v) => v,
                            Err(e) => {
                                return Ok(Designed::Failed {
                                    status: CandidateStatus::Unanswered,
                                    error: format!("the reviewer could not answer: {e:#}"),
                                    attempts,
                                    review_failures,
                                });
                            }
                        }
                    };
                    write_json(&review_file, &review)?;
                    self.record_spending(designer, Some(&*r))?;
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
                        return Ok(Designed::Failed {
                            status: CandidateStatus::Rejected,
                            error: format!("the review stopped it: {reasons}"),
                            attempts,
                            review_failures,
                        });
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
                        return Ok(Designed::Failed {
                            status: CandidateStatus::Invalid,
                            error: e,
                            attempts,
                            review_failures,
                        });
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
fn stopped_by_review(cand: &CandidateDir, label: &str) -> Result<Vec<String>> {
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
fn candidate(checked: CheckedProgram, genome: Option<serde_json::Value>) -> Candidate {
    Candidate {
        tried: Tried {
            source: checked.source().to_string(),
            genome,
        },
        checked,
    }
}

/// The model's spending over every process of the run: the designer's and
/// the reviewer's.
fn ledger_total(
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
fn finish(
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
pub const RECORDED_EPISODES: usize = 2;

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
        &cand.episodes(),
    )
    .with_context(|| format!("recording {label}"))?;
    Ok(())
}

/// The LLM client's settings for the run, caching replies in `cache`.
fn llm_config(cfg: &EvolveConfig, cache: Option<PathBuf>) -> llm::LlmConfig {
    let l = &cfg.llm;
    llm::LlmConfig {
        base_url: l.base_url.clone(),
        model: l.model.clone(),
        api_key_env: l.api_key_env.clone(),
        temperature: l.temperature,
        max_tokens: l.max_tokens,
        timeout: Duration::from_secs_f64(l.timeout_s),
        max_retries: l.max_retries,
        backoff: Duration::from_secs_f64(l.backoff_s),
        cache_dir: cache,
        usd_per_million_input: l.usd_per_million_input,
        usd_per_million_output: l.usd_per_million_output,
        usd_per_million_cached_input: l.usd_per_million_cached_input,
        context_tokens: l.context_tokens,
    }
}

/// The run: fresh in `dir`, or continued when `resume` is set.
pub fn evolve(
    cfg: &EvolveConfig,
    dir: &Path,
    resume: bool,
    quiet: bool,
    executor: &dyn Executor,
) -> Result<Outcome> {
    let run = EvolveDir::new(dir);
    let manifest_path = run.manifest();
    let cfg: EvolveConfig = if resume {
        let m: EvolveManifest = read_json(&manifest_path)
            .with_context(|| format!("{} is not a run to resume", dir.display()))?;
        m.config
    } else {
        if manifest_path.exists() {
            bail!(
                "{} already holds a run: resume it with --resume or choose another --out",
                dir.display()
            );
        }
        let mut cfg = EvolveConfig {
            executor: executor.settings(),
            ..cfg.clone()
        };
        // The context the prompts are fitted to is recorded, so a resumed
        // run renders the same prompts (and finds its cached replies).
        let asks_llm = cfg.designer == DesignerKind::Llm || cfg.review == ReviewerKind::Llm;
        if asks_llm && cfg.llm.context_tokens.is_none() {
            let reported = llm::LlmClient::new(llm_config(&cfg, None))?.server_context();
            cfg.llm.context_tokens =
                Some(reported.unwrap_or_else(|| llm::fallback_context(&cfg.llm.base_url)));
        }
        cfg
    };
    cfg.validate()?;
    let named: NamedScenario = scenario_file::load(&cfg.scenario, cfg.evader)?;
    let sc = &named.scenario;
    // The manifest records the form this game's actors take, and the
    // designer is told it.
    let cfg = EvolveConfig {
        train: TrainConfig {
            base: Some(cfg.train.base_for(sc)),
            ..cfg.train.clone()
        },
        ..cfg
    };
    let task = Task::of(&named, cfg.train.base_for(sc));
    if !resume {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let manifest = EvolveManifest {
            provenance: Provenance::of(&named),
            config: cfg.clone(),
        };
        write_json(&manifest_path, &manifest)?;
    }
    let templates = Templates::load(cfg.prompts.as_deref())?;
    // Knowledge and the benchmark set are made once and reread on resume.
    let kpath = run.knowledge();
    let knowledge: Vec<Knowledge> = if kpath.exists() {
        read_json::<KnowledgeRecord>(&kpath)?.chunks
    } else {
        hold::at("retrieve", &task.scenario)?;
        let record = if cfg.rag {
            let (chunks, retrieval) = retrieve(&cfg, &task)?;
            KnowledgeRecord { retrieval, chunks }
        } else {
            KnowledgeRecord {
                retrieval: Retrieval::Off("off (--no-rag)".into()),
                chunks: Vec::new(),
            }
        };
        write_json(&kpath, &record)?;
        record.chunks
    };
    let bpath = run.benchmark();
    let bench: Benchmark = if bpath.exists() {
        read_json(&bpath)?
    } else {
        let b = Benchmark::build(sc, derive_seed(cfg.seed, &[0xbe]))?;
        write_json(&bpath, &b)?;
        b
    };
    let bench_states = bench.program_states(sc)?;
    let check_states = sample_states(sc, 8, derive_seed(cfg.seed, &[0xc4]))?;

    // A rerun or resume asks nothing twice.
    let llm_cfg = llm_config(&cfg, Some(run.llm_cache()));
    let mut reviewer: Option<Box<dyn Reviewer>> = match cfg.review {
        ReviewerKind::Offline => Some(Box::new(review::offline::OfflineReviewer::new(
            sc,
            f64::from(cfg.train.gamma()),
            derive_seed(cfg.seed, &[0x7e]),
        )?)),
        ReviewerKind::Llm => Some(Box::new(review::llm::LlmReviewer::new(
            llm_cfg.clone(),
            templates.clone(),
        )?)),
        ReviewerKind::Off => None,
    };
    let mut designer: Box<dyn Designer> = match cfg.designer {
        DesignerKind::Offline => {
            Box::new(designer::offline::Offline::new(sc, cfg.train.base_for(sc))?)
        }
        DesignerKind::Llm => Box::new(designer::llm::LlmDesigner::new(llm_cfg)?),
        DesignerKind::Recorded => Box::new(designer::recorded::Recorded::open(
            cfg.recorded.as_deref().ok_or_else(|| {
                anyhow::anyhow!("the recorded designer needs the recorded run (--recorded DIR)")
            })?,
        )?),
    };

    // What earlier processes of this run spent with the designer.
    let lpath = run.ledger();
    let spent: llm::Ledger = if lpath.exists() {
        read_json(&lpath)?
    } else {
        llm::Ledger::default()
    };
    let ctx = Session {
        cfg: &cfg,
        run: &run,
        templates: &templates,
        task: &task,
        knowledge: &knowledge,
        check_states: &check_states,
        spent: &spent,
        budget: (cfg.designer == DesignerKind::Llm).then(|| {
            let context = cfg
                .llm
                .context_tokens
                .unwrap_or_else(|| llm::fallback_context(&cfg.llm.base_url));
            Budget::new(context, cfg.llm.max_tokens)
        }),
    };
    let group = MultiProgress::new();
    let bars = if quiet {
        Bars::Hidden
    } else {
        Bars::In(&group)
    };
    let overall = crate::train::bar(bars, (cfg.iterations * cfg.candidates) as u64, "evolve");
    let mut generations: Vec<Generation> = Vec::new();
    let mut best: Option<Parent> = None;
    let mut first_eval = None;
    let mut previous_best: Option<CheckedProgram> = None;
    let mut tried: Vec<Tried> = Vec::new();
    let mut stopped: Vec<String> = Vec::new();
    for it in 0..cfg.iterations {
        let mut results: Vec<Option<CandidateResult>> = vec![None; cfg.candidates];
        let mut jobs = Vec::new();
        let mut programs: Vec<Option<Candidate>> = vec![None; cfg.candidates];
        for (c, slot) in results.iter_mut().enumerate() {
            let label = candidate_label(it, c);
            let cand = run.candidate(it, c);
            let rpath = cand.result();
            if rpath.exists() {
                let r: CandidateResult = read_json(&rpath)?;
                stopped.extend(stopped_by_review(&cand, &label)?);
                if let Ok(source) = std::fs::read_to_string(cand.program()) {
                    let gpath = cand.genome();
                    let genome = gpath.exists().then(|| read_json(&gpath)).transpose()?;
                    // It passed before; this process compiles it once more.
                    let checked = CheckedProgram::check(&source, Limits::default(), &check_states)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", cand.program().display()))?;
                    let program = Candidate {
                        tried: Tried { source, genome },
                        checked,
                    };
                    tried.push(program.tried.clone());
                    programs[c] = Some(program);
                }
                overall.inc(1);
                *slot = Some(r);
                continue;
            }
            std::fs::create_dir_all(cand.path())?;
            let asked = Asked {
                iteration: it,
                candidate: c,
                parent: best.as_ref(),
                tried: &tried,
                stopped: &stopped,
            };
            let designed = ctx.design(designer.as_mut(), reviewer.as_deref_mut(), &asked)?;
            stopped.extend(stopped_by_review(&cand, &label)?);
            match designed {
                Designed::Program {
                    program,
                    attempts,
                    review_failures,
                } => {
                    write_atomic(&cand.program(), program.tried.source.as_bytes())?;
                    if let Some(genome) = &program.tried.genome {
                        write_json(&cand.genome(), genome)?;
                    }
                    let tdir = cand.train().path().to_path_buf();
                    if tdir.exists() {
                        // A training the last process did not finish.
                        std::fs::remove_dir_all(&tdir)?;
                    }
                    let mut tc = cfg.train.clone();
                    tc.seed = derive_seed(cfg.seed, &[it as u64, c as u64, 0x7a]);
                    // One distilled student for the whole run (kept once,
                    // read by every candidate after the first).
                    tc.dagger.seed.get_or_insert(cfg.seed);
                    let spec = JobSpec {
                        format: JOB_FORMAT,
                        label,
                        scenario_name: named.name.clone(),
                        scenario_toml: named.source.clone(),
                        reward_name: "reward.rhai".into(),
                        reward_source: program.tried.source.clone(),
                        learner: Learner::Team(tc),
                        trials: cfg.trials,
                        threads: executor.threads_per_job(),
                        commit: commit(),
                    };
                    jobs.push((
                        c,
                        (attempts, review_failures, program.checked.clone()),
                        Job { spec, dir: tdir },
                    ));
                    tried.push(program.tried.clone());
                    programs[c] = Some(program);
                }
                Designed::Failed {
                    status,
                    error,
                    attempts,
                    review_failures,
                } => {
                    let r = CandidateResult {
                        label,
                        status,
                        error: Some(error),
                        attempts,
                        review_failures,
                        eval: None,
                        analysis: None,
                        train_seconds: 0.0,
                    };
                    // A designer or reviewer that could not answer is asked
                    // again on resume; a candidate out of repairs or review
                    // rounds is final.
                    if status == CandidateStatus::Unanswered {
                        write_json(&cand.designer_error(), &r)?;
                    } else {
                        write_json(&rpath, &r)?;
                    }
                    overall.inc(1);
                    *slot = Some(r);
                }
            }
        }
        let list: Vec<Job> = jobs.iter().map(|(_, _, j)| j.clone()).collect();
        let shared = Mutex::new((results, None::<anyhow::Error>));
        let done = |k: usize, out: Result<TrainOutcome>| {
            let (c, (attempts, reviews, program), job) = &jobs[k];
            let cand = run.candidate_at(&job.spec.label);
            // A job cut short by Ctrl-C is not a failed candidate: the run
            // stops and `--resume` trains it again.
            if let Err(e) = &out
                && interrupt::is_interrupted(e)
            {
                let mut guard = shared.lock().unwrap_or_else(|e| e.into_inner());
                guard.1 = Some(anyhow::anyhow!(
                    "{e:#}; resume with --resume {}",
                    run.path().display()
                ));
                return;
            }
            let r = finish(
                &named,
                &cand,
                &job.spec.label,
                program,
                (*attempts, *reviews),
                out,
            );
            let mut guard = shared.lock().unwrap_or_else(|e| e.into_inner());
            match r.and_then(|r| {
                write_json(&cand.result(), &r)?;
                Ok(r)
            }) {
                Ok(r) => guard.0[*c] = Some(r),
                Err(e) => guard.1 = Some(e),
            }
            overall.inc(1);
        };
        executor.run(&list, bars, &done);
        let (results, error) = shared.into_inner().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = error {
            return Err(e);
        }
        let results: Vec<CandidateResult> = results.into_iter().flatten().collect();
        // This generation's best.
        let mut gen_best: Option<(usize, &EvalResult)> = None;
        for (c, r) in results.iter().enumerate() {
            if let Some(e) = &r.eval
                && gen_best.is_none_or(|(_, b)| better(e, b))
            {
                gen_best = Some((c, e));
            }
        }
        let mut mse = None;
        if let Some((c, e)) = gen_best {
            let program = programs[c]
                .clone()
                .context("the best candidate's program")?;
            if let Some(prev) = &previous_best {
                mse = Some(analyzer::mse(
                    prev.program(),
                    program.checked.program(),
                    &bench_states,
                )?);
            }
            if it == 0 {
                first_eval = Some(e.clone());
            }
            let improves = best.as_ref().is_none_or(|b| better(e, &b.eval));
            if improves {
                let mut analysis = results[c].analysis.clone().unwrap_or_default();
                analysis.mse_vs_previous = mse;
                best = Some(Parent {
                    label: results[c].label.clone(),
                    source: program.tried.source,
                    genome: program.tried.genome,
                    eval: e.clone(),
                    analysis,
                });
            }
            previous_best = Some(program.checked);
        }
        let converged = mse.is_some_and(|m| m < cfg.epsilon);
        let g = Generation {
            iteration: it,
            best: gen_best.map(|(c, _)| results[c].label.clone()),
            best_so_far: best.as_ref().map(|b| b.label.clone()),
            mse,
            converged,
            candidates: results,
        };
        write_json(&run.generation(it), &g)?;
        generations.push(g);
        if converged {
            break;
        }
    }
    overall.finish_and_clear();
    let Some(best) = best else {
        bail!(
            "no candidate could be trained: see the result.json files in {}",
            dir.display()
        );
    };
    hold::at("final", &best.label)?;
    std::fs::create_dir_all(run.final_dir())?;
    write_atomic(&run.final_reward(), best.source.as_bytes())?;
    let winner = run.candidate_at(&best.label);
    let actor = std::fs::read(winner.train().actor(0, 1)).context("the best candidate's actor")?;
    write_atomic(&run.final_actor(), &actor)?;
    // Runs made before recordings existed have none to copy.
    if let Ok(episodes) = std::fs::read(winner.episodes()) {
        write_atomic(&run.final_episodes(), &episodes)?;
    }
    let outcome = Outcome {
        dir: dir.to_path_buf(),
        generations,
        designer: designer.name(),
        best: best.label.clone(),
        best_eval: best.eval.clone(),
        first_eval,
        greedy: crate::train::evaluate(
            &named,
            corral_trainer::sim::rollout::Policy::Greedy,
            cfg.trials,
            crate::train::cores(),
            Bars::Hidden,
        )?,
        ledger: (designer.ledger().is_some()
            || reviewer.as_ref().is_some_and(|r| r.ledger().is_some()))
        .then(|| ledger_total(&spent, designer.as_ref(), reviewer.as_deref())),
    };
    write_json(&run.outcome(), &outcome)?;
    write_atomic(&run.summary(), summary(&outcome).as_bytes())?;
    hold::at("report", &dir.display().to_string())?;
    crate::report::write(dir, &run.report()).with_context(|| {
        format!(
            "the run in {} finished, but its report could not be written (retry with `corral report`)",
            dir.display()
        )
    })?;
    Ok(outcome)
}

/// The table printed at the end and kept as `summary.md`: only what the
/// seed decides (training times are in each `result.json`), so a resumed
/// run's summary is the uninterrupted run's, byte for byte.
pub fn summary(o: &Outcome) -> String {
    let mut s = String::from(
        "| candidate | status | success | mean capture steps | attempts | reviews failed |\n|---|---|---|---|---|---|\n",
    );
    for g in &o.generations {
        for c in &g.candidates {
            let (succ, steps) = c.eval.as_ref().map_or(("-".into(), "-".into()), |e| {
                (
                    format!("{:.1}%", 100.0 * e.success_rate),
                    format!("{:.2}", e.mean_capture_steps),
                )
            });
            let status = if o.best == c.label {
                format!("{} (best)", c.status)
            } else {
                c.status.to_string()
            };
            s.push_str(&format!(
                "| {} | {status} | {succ} | {steps} | {} | {} |\n",
                c.label, c.attempts, c.review_failures
            ));
        }
        if let Some(m) = g.mse {
            s.push_str(&format!(
                "| iter-{:02} | MSE vs previous best {m:.5}{} | | | | |\n",
                g.iteration,
                if g.converged { ", converged" } else { "" }
            ));
        }
    }
    let e = &o.best_eval;
    s.push_str(&format!("\ndesigner: {}", o.designer));
    s.push_str(&format!(
        "\nbest: {} with success {:.1}% and {:.2} mean capture steps over {} trials",
        o.best,
        100.0 * e.success_rate,
        e.mean_capture_steps,
        e.trials
    ));
    if let Some(f) = &o.first_eval {
        s.push_str(&format!(
            " (generation 0's best: {:.1}%, {:.2} steps)",
            100.0 * f.success_rate,
            f.mean_capture_steps
        ));
    }
    s.push_str(&format!(
        "\ngreedy pursuit on the same trials: success {:.1}%, {:.2} mean capture steps",
        100.0 * o.greedy.success_rate,
        o.greedy.mean_capture_steps
    ));
    if let Some(l) = &o.ledger {
        s.push_str(&format!(
            "\ndesigner: {} requests, {} from cache, {} prompt + {} completion tokens, ${:.4}",
            l.requests, l.cache_hits, l.prompt_tokens, l.completion_tokens, l.cost_usd
        ));
    }
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::evolve::{Analysis, ComponentStats};
    use corral_core::BasePolicy;
    use corral_trainer::sim::eval::EVAL_SEED;
    use std::collections::HashSet;

    /// The pieces of every kind of prompt, at the sizes a run has: 16
    /// retrieved chunks of about 800 characters, a parent of 1,500, six
    /// components, a failed reply of 3,000.
    fn pieces() -> (Task, Vec<Knowledge>, Parent, String) {
        let named = scenario_file::load("4v2", None).unwrap();
        let knowledge = (0..16)
            .map(|k| Knowledge {
                id: format!("doc-{k}#part"),
                heading: format!("Shaping idea {k}"),
                text: "Pay each pursuer for closing on its assigned evader. ".repeat(15),
            })
            .collect();
        let eval = corral_trainer::sim::eval::evaluate(
            &named.scenario,
            corral_trainer::sim::rollout::Policy::Greedy,
            4,
            EVAL_SEED,
            1,
            &|_| {},
        )
        .unwrap();
        let stats = |name: &str| ComponentStats {
            name: name.into(),
            samples: vec![1.25; 10],
            max: 2.0,
            mean: 1.0,
            min: 0.0,
            sparsity: 0.5,
            share: 0.2,
            relative_std: 0.3,
        };
        let analysis = Analysis {
            components: ["closing", "capture", "time", "spread", "walls", "contacts"]
                .map(stats)
                .to_vec(),
            returns: vec![3.5; 10],
            flags: vec!["capture dominates".into()],
            ..Analysis::default()
        };
        let parent = Parent {
            label: "iter-00/cand-1".into(),
            source: format!(
                "// Why.\n{}fn reward(s) {{ #{{ c: s.closings(0) }} }}",
                "// A reason.\n".repeat(110)
            ),
            genome: None,
            eval,
            analysis,
        };
        let reply = format!("Here it is.\n```rhai\n{}\n```", "let x = 1;\n".repeat(270));
        (Task::of(&named, BasePolicy::None), knowledge, parent, reply)
    }

    #[test]
    fn every_kind_of_prompt_fits_its_context_and_keeps_what_it_needs() {
        let (task, knowledge, parent, reply) = pieces();
        let t = Templates::default();
        let error = "line 3, column 9: Syntax error: unexpected `+`";
        let stopped = vec!["iter-00/cand-0: hovering pays".to_string()];
        for context in [2048, 4096, 8192, 32768] {
            let budget = Budget::new(context, 4096);
            for (kind, parent, failure) in [
                ("initial", None, None),
                ("feedback", Some(&parent), None),
                ("repair", None, Some((reply.as_str(), error))),
                (
                    "feedback repair",
                    Some(&parent),
                    Some((reply.as_str(), error)),
                ),
            ] {
                let parts = Parts {
                    templates: &t,
                    task: &task,
                    knowledge: &knowledge,
                    parent,
                    stopped: &stopped,
                    trials: 1000,
                    failure,
                };
                let r = render(&parts, Some(budget))
                    .unwrap_or_else(|e| panic!("{kind} at {context}: {e:#}"));
                let need = prompts::estimate_tokens(&r.messages);
                assert!(
                    need <= budget.prompt(),
                    "{kind} at {context}: {need} > {}",
                    budget.prompt()
                );
                assert!(need + r.max_tokens <= context, "{kind} at {context}");
                let all: String = r.messages.iter().map(|m| m.content.as_str()).collect();
                assert!(
                    all.contains(&task.describe()),
                    "{kind} at {context}: no task"
                );
                assert!(
                    all.contains(STATE_API.trim()),
                    "{kind} at {context}: no state API"
                );
                if failure.is_some() {
                    assert!(all.contains(error), "{kind} at {context}: no error");
                    // The failed reply travels once, as the assistant's turn.
                    assert_eq!(all.matches("Here it is.").count(), 1, "{kind} at {context}");
                }
                if context == 32768 {
                    assert!(r.trimmed.is_empty(), "{kind}: {:?}", r.trimmed);
                }
                if context == 2048 {
                    assert!(r.trimmed.iter().any(|t| t.starts_with("knowledge chunk")));
                }
            }
        }
    }

    #[test]
    fn every_request_of_a_run_opens_with_the_same_bytes() {
        let (task, knowledge, parent, reply) = pieces();
        let t = Templates::default();
        let budget = Some(Budget::new(32768, 4096));
        let first = |parent: Option<&Parent>, failure: Option<(&str, &str)>| {
            let parts = Parts {
                templates: &t,
                task: &task,
                knowledge: &knowledge,
                parent,
                stopped: &[],
                trials: 1000,
                failure,
            };
            render(&parts, budget).unwrap().messages[0].clone()
        };
        let system = first(None, None);
        assert_eq!(first(Some(&parent), None), system);
        assert_eq!(first(Some(&parent), Some((&reply, "bad"))), system);
        assert!(system.content.contains(&knowledge[15].text));
    }

    #[test]
    fn a_context_too_small_for_the_task_is_an_error_that_says_what_to_change() {
        let (task, knowledge, _, _) = pieces();
        let parts = Parts {
            templates: &Templates::default(),
            task: &task,
            knowledge: &knowledge,
            parent: None,
            stopped: &[],
            trials: 1000,
            failure: None,
        };
        let err = render(&parts, Some(Budget::new(1024, 4096)))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("--llm-context") && err.contains("1024"),
            "{err}"
        );
        // A server that refuses a prompt: the budget is cut to 3/4 once.
        let b = Budget::new(4096, 4096);
        assert_eq!(b.reply, 1024);
        assert_eq!(b.tighter().prompt(), 3072 * 3 / 4);
    }

    /// Every (run seed, generation, candidate, attempt) gets its own seed.
    #[test]
    fn derived_seeds_do_not_collide_across_runs() {
        let mut seen = HashSet::new();
        for seed in 0..8u64 {
            for it in 0..8u64 {
                for c in 0..8u64 {
                    for attempt in 0..3u64 {
                        assert!(
                            seen.insert(derive_seed(seed, &[it, c, attempt])),
                            "seed {seed}, generation {it}, candidate {c}, attempt {attempt}"
                        );
                    }
                }
            }
        }
    }
}
