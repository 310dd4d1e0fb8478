//! One generation: every candidate designed (or read back from an earlier
//! process of the run), the ones with a program trained together through
//! the executor, then the generation's best picked and compared with the
//! best before it (eq. 7).

use super::design::{Asked, Candidate, Designed, Session, stopped_by_review};
use super::finish::finish;
use super::seed::derive_seed;
use crate::analyzer;
use crate::designer::{Designer, Tried};
use crate::executor::{Executor, Job, interrupt};
use crate::review::Reviewer;
use crate::run_dir::evolve::{
    CandidateResult, CandidateStatus, Generation, Parent, candidate_label,
};
use crate::run_dir::job::JobSpec;
use crate::run_dir::train::LearnerSettings;
use crate::run_dir::{read_json, write_atomic, write_json};
use crate::train::{Bars, TrainOutcome};
use anyhow::{Context, Result};
use corral_trainer::reward::program::{CheckedProgram, Limits, ProgramState};
use corral_trainer::scenario_file::NamedScenario;
use corral_trainer::sim::eval::EvalResult;
use indicatif::ProgressBar;
use std::sync::Mutex;

/// What carries from one generation to the next.
#[derive(Default)]
pub(super) struct Lineage {
    /// The best candidate so far, which the designer edits.
    pub best: Option<Parent>,
    /// Generation 0's best evaluation, for the summary.
    pub first_eval: Option<EvalResult>,
    /// The last generation's best program, for eq. 7's MSE.
    pub previous_best: Option<CheckedProgram>,
    /// Every program designed so far, in order.
    pub tried: Vec<Tried>,
    /// The programs the review stopped so far, one line each.
    pub stopped: Vec<String>,
}

/// What every generation of a run works with.
pub(super) struct Runner<'a> {
    pub session: Session<'a>,
    pub named: &'a NamedScenario,
    /// The analyzer's benchmark states (eq. 7).
    pub bench_states: &'a [ProgramState],
    pub executor: &'a dyn Executor,
    /// One tick per candidate, designed or trained.
    pub overall: &'a ProgressBar,
    pub bars: Bars<'a>,
}

/// A candidate with a program, waiting for its training.
struct Pending {
    slot: usize,
    attempts: usize,
    review_failures: usize,
    program: CheckedProgram,
    job: Job,
}

/// The generation's candidates once designed: a result for those that are
/// done (trained before, or without a program), a program for every
/// candidate that has one, and the trainings still to run.
struct Designs {
    results: Vec<Option<CandidateResult>>,
    programs: Vec<Option<Candidate>>,
    pending: Vec<Pending>,
}

impl Runner<'_> {
    /// Runs generation `it` and records it.
    pub fn generation(
        &self,
        it: usize,
        designer: &mut dyn Designer,
        reviewer: Option<&mut (dyn Reviewer + '_)>,
        lineage: &mut Lineage,
    ) -> Result<Generation> {
        let designs = self.design_all(it, designer, reviewer, lineage)?;
        let results = self.train_all(designs.results, &designs.pending)?;
        let g = self.pick(it, results, designs.programs, lineage)?;
        write_json(&self.session.run.generation(it), &g)?;
        Ok(g)
    }

    /// Asks for every candidate of generation `it` that has no result yet,
    /// and reads back those that have one.
    fn design_all(
        &self,
        it: usize,
        designer: &mut dyn Designer,
        mut reviewer: Option<&mut (dyn Reviewer + '_)>,
        lineage: &mut Lineage,
    ) -> Result<Designs> {
        let (cfg, run) = (self.session.cfg, self.session.run);
        let mut d = Designs {
            results: vec![None; cfg.candidates],
            programs: vec![None; cfg.candidates],
            pending: Vec::new(),
        };
        for c in 0..cfg.candidates {
            let label = candidate_label(it, c);
            let cand = run.candidate(it, c);
            let rpath = cand.result();
            if rpath.exists() {
                let r: CandidateResult = read_json(&rpath)?;
                lineage.stopped.extend(stopped_by_review(&cand, &label)?);
                if let Ok(source) = std::fs::read_to_string(cand.program()) {
                    let gpath = cand.genome();
                    let genome = gpath.exists().then(|| read_json(&gpath)).transpose()?;
                    // It passed before; this process compiles it once more.
                    let checked = CheckedProgram::check(
                        &source,
                        Limits::default(),
                        self.session.check_states,
                    )
                    .map_err(|e| anyhow::anyhow!("{}: {e}", cand.program().display()))?;
                    let program = Candidate {
                        tried: Tried { source, genome },
                        checked,
                    };
                    lineage.tried.push(program.tried.clone());
                    d.programs[c] = Some(program);
                }
                self.overall.inc(1);
                d.results[c] = Some(r);
                continue;
            }
            std::fs::create_dir_all(cand.path())?;
            let asked = Asked {
                iteration: it,
                candidate: c,
                parent: lineage.best.as_ref(),
                tried: &lineage.tried,
                stopped: &lineage.stopped,
            };
            let designed = self
                .session
                .design(designer, reviewer.as_deref_mut(), &asked)?;
            lineage.stopped.extend(stopped_by_review(&cand, &label)?);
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
                    let spec = JobSpec::new(
                        label,
                        self.named,
                        ("reward.rhai", &program.tried.source),
                        LearnerSettings::Team(tc),
                        cfg.trials,
                        self.executor.threads_per_job(),
                    )?;
                    d.pending.push(Pending {
                        slot: c,
                        attempts,
                        review_failures,
                        program: program.checked.clone(),
                        job: Job { spec, dir: tdir },
                    });
                    lineage.tried.push(program.tried.clone());
                    d.programs[c] = Some(program);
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
                    self.overall.inc(1);
                    d.results[c] = Some(r);
                }
            }
        }
        Ok(d)
    }

    /// Trains the pending candidates through the executor and analyses each
    /// as it finishes; every candidate then has its result.
    fn train_all(
        &self,
        results: Vec<Option<CandidateResult>>,
        pending: &[Pending],
    ) -> Result<Vec<CandidateResult>> {
        let run = self.session.run;
        let list: Vec<Job> = pending.iter().map(|p| p.job.clone()).collect();
        let shared = Mutex::new((results, None::<anyhow::Error>));
        let done = |k: usize, out: Result<TrainOutcome>| {
            let p = &pending[k];
            let cand = run.candidate_at(&p.job.spec.label);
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
                self.named,
                &cand,
                &p.job.spec.label,
                &p.program,
                (p.attempts, p.review_failures),
                out,
            );
            let mut guard = shared.lock().unwrap_or_else(|e| e.into_inner());
            match r.and_then(|r| {
                write_json(&cand.result(), &r)?;
                Ok(r)
            }) {
                Ok(r) => guard.0[p.slot] = Some(r),
                Err(e) => guard.1 = Some(e),
            }
            self.overall.inc(1);
        };
        self.executor.run(&list, self.bars, &done);
        let (results, error) = shared.into_inner().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = error {
            return Err(e);
        }
        Ok(results.into_iter().flatten().collect())
    }

    /// The generation's record: its best, the best so far (which becomes the
    /// designer's parent when it improves), and eq. 7's MSE against the last
    /// generation's best.
    fn pick(
        &self,
        it: usize,
        results: Vec<CandidateResult>,
        programs: Vec<Option<Candidate>>,
        lineage: &mut Lineage,
    ) -> Result<Generation> {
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
            if let Some(prev) = &lineage.previous_best {
                mse = Some(analyzer::mse(
                    prev.program(),
                    program.checked.program(),
                    self.bench_states,
                )?);
            }
            if it == 0 {
                lineage.first_eval = Some(e.clone());
            }
            if lineage.best.as_ref().is_none_or(|b| better(e, &b.eval)) {
                let mut analysis = results[c].analysis.clone().unwrap_or_default();
                analysis.mse_vs_previous = mse;
                lineage.best = Some(Parent {
                    label: results[c].label.clone(),
                    source: program.tried.source,
                    genome: program.tried.genome,
                    eval: e.clone(),
                    analysis,
                });
            }
            lineage.previous_best = Some(program.checked);
        }
        Ok(Generation {
            iteration: it,
            best: gen_best.map(|(c, _)| results[c].label.clone()),
            best_so_far: lineage.best.as_ref().map(|b| b.label.clone()),
            mse,
            converged: mse.is_some_and(|m| m < self.session.cfg.epsilon),
            candidates: results,
        })
    }
}

/// Whether `a` beats `b`: more successes, then fewer mean capture steps.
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
