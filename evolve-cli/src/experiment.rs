//! Experiments: the paper's Tables I and II remade on this machine. Every
//! method is trained (where it learns) and evaluated in every cell on the
//! same 1000 trial seeds, over several training seeds, and the table is
//! written in the paper's layout with the paper's own figures beside ours.
//!
//! The work is a list of units (cell, method, seed), each saved as JSON the
//! moment it ends, so a long run resumes where it stopped and a unit's result
//! depends on nothing but its own settings.

use crate::evolve;
use crate::executor::{self, Executor, Job};
use crate::rag::dense;
use crate::run_dir::evolve::{DesignerKind, EvolveConfig};
use crate::run_dir::experiment::{
    ExperimentConfig, ExperimentDir, ExperimentManifest, Method, TableId, Unit, UnitResult,
};
use crate::run_dir::job::JobSpec;
use crate::run_dir::train::LearnerSettings;
use crate::run_dir::{write_atomic, write_json};
use anyhow::{Result, bail};
use corral_core::{BasePolicy, EvaderKind, Scenario};
use corral_trainer::baselines::reference::{Oracle, Planner};
use corral_trainer::learn::distill::{Init, teacher_for};
use corral_trainer::learn::qmix::QmixConfig;
use corral_trainer::learn::train::{Learner, TrainConfig};
use corral_trainer::pool;
use corral_trainer::scenario_file::{self, NamedScenario};
use corral_trainer::sim::eval::{self, EVAL_SEED, EvalResult};
use corral_trainer::sim::rollout::Policy;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

/// The paper's figure for a row and cell: (success rate, mean steps).
#[must_use]
pub fn paper(table: TableId, method: Method, cell: usize) -> Option<(f64, f64)> {
    use Method::*;
    let row: &[(f64, f64)] = match (table, method) {
        (TableId::Table1, Greedy) => &[(1.0, 17.0), (1.0, 18.0), (1.0, 22.0), (1.0, 21.3)],
        (TableId::Table1, ApolloniusMaddpg) => {
            &[(0.97, 15.13), (1.0, 19.14), (0.81, 37.22), (1.0, 15.78)]
        }
        (TableId::Table1, ApolloniusQmix) => {
            &[(0.73, 37.06), (0.87, 24.51), (0.76, 33.70), (0.63, 41.97)]
        }
        (TableId::Table1, Full) => &[(1.0, 8.0), (1.0, 12.0), (1.0, 20.49), (1.0, 14.62)],
        (TableId::Table1, RagOnly) => &[(1.0, 17.0), (1.0, 13.0), (0.96, 29.63), (1.0, 17.10)],
        (TableId::Table1, EvolutionOnly) => {
            &[(1.0, 24.0), (1.0, 29.39), (0.78, 21.22), (0.99, 19.14)]
        }
        (TableId::Table2, Greedy) => &[(0.38, 35.56), (0.39, 34.99)],
        (TableId::Table2, Full) => &[(1.0, 16.61), (1.0, 19.10)],
        (TableId::Table2, RagOnly) => &[(0.39, 40.58), (0.16, 45.36)],
        (TableId::Table2, EvolutionOnly) => &[(0.86, 19.57), (0.71, 27.13)],
        (TableId::Table2, AapcApf) => &[(1.0, 24.36), (0.61, 33.80)],
        _ => &[],
    };
    row.get(cell).copied()
}

/// A row's figures in one cell, over its seeds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CellSummary {
    /// Seeds averaged.
    pub seeds: usize,
    /// Mean success rate over the seeds.
    pub success_rate: f64,
    /// 95% interval: over seeds (t) with several, else the run's Wilson interval.
    pub success_ci: [f64; 2],
    /// Mean capture steps over the seeds.
    pub mean_steps: f64,
    /// 95% interval, as for success.
    pub steps_ci: [f64; 2],
    /// Mean steps over every trial, a failed one counting as the step limit:
    /// unlike `mean_steps` it cannot improve by failing the hard trials.
    pub steps_all: f64,
    /// Share of greedy pursuit's gap to the reference row that this row
    /// closes, on `steps_all`.
    pub gap_closed: Option<f64>,
}

/// Student t's 97.5% quantile for `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const T: [f64; 10] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    ];
    T.get(df.saturating_sub(1)).copied().unwrap_or(1.96)
}

fn interval(values: &[f64], single: [f64; 2]) -> (f64, [f64; 2]) {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n.max(1) as f64;
    if n < 2 {
        return (mean, single);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let half = t975(n - 1) * (var / n as f64).sqrt();
    (mean, [mean - half, mean + half])
}

impl CellSummary {
    /// Summarises one row in one cell (`None` without results), for a cell
    /// whose episodes end after `step_limit` steps.
    #[must_use]
    pub fn of(units: &[&UnitResult], step_limit: usize) -> Option<Self> {
        let first = units.first()?;
        let rates: Vec<f64> = units.iter().map(|u| u.eval.success_rate).collect();
        // A seed without a single capture has no mean steps: the steps average
        // the seeds that captured (NaN when none did).
        let capturing: Vec<&&UnitResult> = units.iter().filter(|u| u.eval.successes > 0).collect();
        let steps: Vec<f64> = capturing
            .iter()
            .map(|u| u.eval.mean_capture_steps)
            .collect();
        let (success_rate, success_ci) = interval(&rates, first.eval.success_ci);
        let (mean_steps, steps_ci) = match capturing.first() {
            Some(c) => interval(&steps, c.eval.capture_steps_ci),
            None => (f64::NAN, [f64::NAN; 2]),
        };
        Some(Self {
            seeds: units.len(),
            success_rate,
            success_ci,
            mean_steps,
            steps_ci,
            steps_all: units
                .iter()
                .map(|u| u.eval.steps_all(step_limit))
                .sum::<f64>()
                / units.len() as f64,
            gap_closed: None,
        })
    }
}

/// The finished table: every row's summary per cell.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Table {
    /// Which table.
    pub table: TableId,
    /// Who designed the rows' programs.
    pub designer: DesignerKind,
    /// The learner of every learned row but QMIX's, and its base policy
    /// (tables made before the choice was recorded: MADDPG, none).
    #[serde(default)]
    pub learner: LearnerChoice,
    /// `(method, one summary per cell)`, in row order.
    pub rows: Vec<(Method, Vec<Option<CellSummary>>)>,
}

impl Table {
    /// The table of `units`; `limits` holds each cell's step limit.
    fn build(cfg: &ExperimentConfig, units: &[UnitResult], limits: &[usize]) -> Self {
        let cells = cfg.table.cells();
        let mut rows: Vec<(Method, Vec<Option<CellSummary>>)> = cfg
            .methods()
            .map(|m| {
                let per_cell = cells
                    .iter()
                    .zip(limits)
                    .map(|((sc, ev), limit)| {
                        let mine: Vec<&UnitResult> = units
                            .iter()
                            .filter(|u| u.method == m && u.scenario == *sc && u.evader == *ev)
                            .collect();
                        CellSummary::of(&mine, *limit)
                    })
                    .collect();
                (m, per_cell)
            })
            .collect();
        let find = |rows: &[(Method, Vec<Option<CellSummary>>)], m: Method, c: usize| {
            rows.iter()
                .find(|(k, _)| *k == m)
                .and_then(|(_, s)| s[c].as_ref().map(|s| s.steps_all))
        };
        for c in 0..cells.len() {
            let greedy = find(&rows, Method::Greedy, c);
            let reference = find(&rows, Method::Reference, c);
            for (m, per_cell) in &mut rows {
                if let (Some(g), Some(r), Some(s)) = (greedy, reference, per_cell[c].as_mut())
                    && *m != Method::Greedy
                    && g - r > 1e-9
                {
                    s.gap_closed = Some((g - s.steps_all) / (g - r));
                }
            }
        }
        Self {
            table: cfg.table,
            designer: cfg.designer,
            learner: LearnerChoice {
                algo: cfg.train.algo,
                base: cfg.train.base,
                init: cfg.train.init,
            },
            rows,
        }
    }

    /// The table as Markdown: ours with the paper's figure in brackets, then
    /// the gap closed.
    #[must_use]
    pub fn markdown(&self) -> String {
        let cells = self.table.cells();
        let learner = self.learner.label();
        // The rest of a header row: per cell, its name with `after` (the
        // names of its further columns, `columns` in all), then the rule.
        let header = |s: &mut String, after: &str, columns: usize| {
            for (sc, ev) in cells {
                let _ = write!(s, " {sc} {ev}{after} |");
            }
            s.push_str("\n|---|");
            s.push_str(&"---|".repeat(cells.len() * columns));
            s.push('\n');
        };
        let label =
            |m: &Method| format!("| {} |", m.label(designer_name(&self.designer), &learner));
        let mut s = format!(
            "Learned rows but QMIX's trained by {learner}; in brackets, the paper's figures.\n\n| Method |"
        );
        header(&mut s, ": success | steps", 2);
        for (m, per_cell) in &self.rows {
            s.push_str(&label(m));
            for (c, cell) in per_cell.iter().enumerate() {
                let p = paper(self.table, *m, c);
                let (ps, pt) = p.map_or((String::new(), String::new()), |(r, t)| {
                    (format!(" ({:.0}%)", r * 100.0), format!(" ({t:.2})"))
                });
                match cell {
                    Some(x) => {
                        let steps = if x.mean_steps.is_nan() {
                            "no capture".to_string()
                        } else {
                            format!(
                                "{:.2} ± {:.2}",
                                x.mean_steps,
                                (x.steps_ci[1] - x.steps_ci[0]) / 2.0
                            )
                        };
                        let _ = write!(s, " {:.1}%{ps} | {steps}{pt} |", x.success_rate * 100.0);
                    }
                    None => {
                        let _ = write!(s, " not run{ps} | not run{pt} |");
                    }
                }
            }
            s.push('\n');
        }
        s.push_str("\nShare of the gap between greedy pursuit and the reference row closed, in mean steps over all trials (a failed trial counts as the step limit), with those means:\n\n| Method |");
        header(&mut s, "", 1);
        for (m, per_cell) in &self.rows {
            s.push_str(&label(m));
            for cell in per_cell {
                match cell {
                    Some(c) => {
                        let gap = c
                            .gap_closed
                            .map_or("-".to_string(), |g| format!("{:.0}%", g * 100.0));
                        let _ = write!(s, " {gap} ({:.2}) |", c.steps_all);
                    }
                    None => s.push_str(" - |"),
                }
            }
            s.push('\n');
        }
        s
    }

    /// The table as CSV, one line per row and cell.
    #[must_use]
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "table,scenario,evader,method,seeds,success_rate,success_lo,success_hi,mean_steps,steps_lo,steps_hi,steps_all,gap_closed,paper_success_rate,paper_mean_steps\n",
        );
        for (m, per_cell) in &self.rows {
            for (c, cell) in per_cell.iter().enumerate() {
                let (sc, ev) = self.table.cells()[c];
                let p = paper(self.table, *m, c);
                let opt = |v: Option<f64>| {
                    v.filter(|v| v.is_finite())
                        .map_or(String::new(), |v| format!("{v:.4}"))
                };
                let _ = match cell {
                    Some(x) => writeln!(
                        s,
                        "{},{sc},{ev},{},{},{:.4},{:.4},{:.4},{},{},{},{:.4},{},{},{}",
                        self.table.name(),
                        m.key(),
                        x.seeds,
                        x.success_rate,
                        x.success_ci[0],
                        x.success_ci[1],
                        opt(Some(x.mean_steps)),
                        opt(Some(x.steps_ci[0])),
                        opt(Some(x.steps_ci[1])),
                        x.steps_all,
                        opt(x.gap_closed),
                        opt(p.map(|p| p.0)),
                        opt(p.map(|p| p.1)),
                    ),
                    None => writeln!(
                        s,
                        "{},{sc},{ev},{},0,,,,,,,,,{},{}",
                        self.table.name(),
                        m.key(),
                        opt(p.map(|p| p.0)),
                        opt(p.map(|p| p.1)),
                    ),
                };
            }
        }
        s
    }
}

/// How a table's learned rows were trained: the learner and the form of
/// its actors (the `--algo`, `--base` and `--init` flags).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LearnerChoice {
    /// The learner.
    pub algo: Learner,
    /// What its actors' outputs become; `None`: each cell's form
    /// (`TrainConfig::base_for`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<BasePolicy>,
    /// How its actors start; tables made before it was recorded started
    /// from scratch.
    #[serde(default)]
    pub init: Init,
}

/// Tables made before the learner was recorded: MADDPG, no base.
impl Default for LearnerChoice {
    fn default() -> Self {
        Self {
            algo: Learner::recorded_before_choice(),
            base: Some(BasePolicy::None),
            init: Init::Scratch,
        }
    }
}

impl LearnerChoice {
    /// `MADDPG`, `MAPPO (residual on greedy pursuit)`, `MAPPO (from the
    /// teacher)`, `MAPPO (target choice from the teacher)` or the like.
    #[must_use]
    pub fn label(&self) -> String {
        let algo = self.algo.name().to_uppercase();
        match (self.init, self.base) {
            (Init::Teacher, Some(BasePolicy::TargetChoice)) => {
                format!("{algo} (target choice from the teacher)")
            }
            (Init::Teacher, None) if self.algo == Learner::Mappo => format!(
                "{algo} (from the teacher: a target choice against several greedy evaders, the command elsewhere)"
            ),
            (Init::Scratch, Some(BasePolicy::TargetChoice)) => format!("{algo} (target choice)"),
            (Init::Teacher, _) => format!("{algo} (from the teacher)"),
            (Init::Scratch, None | Some(BasePolicy::None)) => algo,
            (Init::Scratch, Some(BasePolicy::Greedy)) => {
                format!("{algo} (residual on greedy pursuit)")
            }
        }
    }
}

fn designer_name(designer: &DesignerKind) -> &'static str {
    match designer {
        DesignerKind::Offline => "Offline designer",
        DesignerKind::Llm => "LLM",
        DesignerKind::Recorded => "recorded",
    }
}

/// How [`run`] starts.
#[derive(Clone, Copy, Debug)]
pub enum Start<'a> {
    /// A new experiment with this config, in a folder that holds none.
    New(&'a ExperimentConfig),
    /// Go on with the experiment in the folder, with its recorded config;
    /// `seeds` raises its number of training seeds (the finished units of
    /// the first seeds are kept).
    Resume {
        /// The new number of training seeds, if more.
        seeds: Option<usize>,
        /// Methods whose units are deleted and run again (after a change to
        /// the designer, say); the manifest records each rerun.
        rerun: &'a [Method],
    },
}

/// The retrieval the RAG rows get on this machine (recorded in the
/// manifest, so that a resumed table never mixes fused and lexical-only
/// units), and why it is lexical when it is.
fn retrieval() -> (&'static str, Option<String>) {
    match dense::Embedder::load(&dense::default_model_dir()) {
        Ok(_) => ("fused (BM25 and all-MiniLM-L6-v2)", None),
        Err(e) => ("lexical only (BM25)", Some(format!("{e:#}"))),
    }
}

/// Runs (or resumes) the experiment in `dir` and writes `table.md`,
/// `table.csv` and `table.json` there; `log` hears of each finished unit.
pub fn run(
    start: Start<'_>,
    dir: &Path,
    log: &(dyn Fn(&str) + Sync),
    executor: &dyn Executor,
) -> Result<Table> {
    let dir = ExperimentDir::new(dir);
    let cfg = match start {
        Start::Resume { seeds, rerun } => resume(&dir, seeds, rerun)?,
        Start::New(cfg) => {
            if dir.manifest().exists() {
                bail!(
                    "{} already holds an experiment: resume it with --resume or choose another --out",
                    dir.path().display()
                );
            }
            cfg.validate()?;
            let cfg = ExperimentConfig {
                executor: executor.settings(),
                ..cfg.clone()
            };
            dir.write_manifest(&ExperimentManifest::new(cfg.clone(), retrieval().0))?;
            cfg
        }
    };
    cfg.validate()?;

    let mut todo = Vec::new();
    let mut done = Vec::new();
    for unit in units(&cfg) {
        match dir.read_unit(&unit)? {
            Some(result) => done.push(result),
            None => todo.push(unit),
        }
    }
    let total = todo.len() + done.len();
    let results = Mutex::new(done);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    pool::for_each(
        cfg.workers,
        todo.len(),
        |k| run_unit(&cfg, &dir, &todo[k], executor),
        |k, result| match result {
            Ok(u) => {
                let mut all = results.lock().expect("results lock");
                all.push(u.clone());
                log(&format!(
                    "[{}/{total}] {}: {:.1}% success, {:.2} steps ({:.0} s)",
                    all.len(),
                    todo[k].label(),
                    u.eval.success_rate * 100.0,
                    u.eval.mean_capture_steps,
                    u.seconds
                ));
                ControlFlow::Continue(())
            }
            Err(e) => {
                *failure.lock().expect("failure lock") = Some(e.context(todo[k].label()));
                ControlFlow::Break(())
            }
        },
    );
    if let Some(e) = failure.into_inner().expect("failure lock") {
        return Err(e.context(format!(
            "the experiment stopped; finished units are kept: resume with --resume {}",
            dir.path().display()
        )));
    }
    let results = results.into_inner().expect("results lock");
    let limits = cfg
        .table
        .cells()
        .iter()
        .map(|&(sc, ev)| scenario_file::load(sc, Some(ev)).map(|s| s.scenario.params().step_limit))
        .collect::<Result<Vec<_>>>()?;
    let table = Table::build(&cfg, &results, &limits);
    crate::hold::at("table", cfg.table.name())?;
    write_atomic(&dir.table("md"), table.markdown().as_bytes())?;
    write_atomic(&dir.table("csv"), table.csv().as_bytes())?;
    write_json(&dir.table("json"), &table)?;
    Ok(table)
}

/// The recorded config of the experiment in `dir`, with its seeds raised
/// to `seeds` and the units of `rerun` deleted, each change recorded in the
/// manifest before anything is deleted, so an interrupted rerun is still on
/// file when it is resumed.
fn resume(dir: &ExperimentDir, seeds: Option<usize>, rerun: &[Method]) -> Result<ExperimentConfig> {
    let mut m = dir.read_manifest()?;
    if let Some(was) = &m.retrieval {
        let (now, why) = retrieval();
        if was != now {
            bail!(
                "{} was run with {was} retrieval, but here it would be {now}{}: \
                 resuming would mix the two in the RAG rows (run scripts/fetch-model, \
                 or point CORRAL_MODEL_DIR at the model the run used)",
                dir.path().display(),
                why.map(|w| format!(" ({w})")).unwrap_or_default()
            );
        }
    }
    if let Some(n) = seeds.filter(|&n| n != m.config.seeds) {
        if n < m.config.seeds {
            bail!(
                "{} was run with {} training seeds: --seeds can raise that, not lower it",
                dir.path().display(),
                m.config.seeds
            );
        }
        m.extend(n);
        dir.write_manifest(&m)?;
    }
    if !rerun.is_empty() {
        if let Some(r) = rerun.iter().find(|r| !m.config.methods().any(|k| k == **r)) {
            bail!(
                "{} has no `{}` row to rerun",
                m.config.table.name(),
                r.key()
            );
        }
        m.rerun(rerun);
        dir.write_manifest(&m)?;
        for unit in units(&m.config).filter(|u| rerun.contains(&u.method)) {
            dir.remove_unit(&unit)?;
        }
    }
    Ok(m.config)
}

/// Every unit of the experiment, cell by cell in row order; the methods that
/// do not learn have one seed.
fn units(cfg: &ExperimentConfig) -> impl Iterator<Item = Unit> + '_ {
    cfg.table
        .cells()
        .iter()
        .flat_map(move |&(scenario, evader)| {
            cfg.methods().flat_map(move |method| {
                let seeds = if method.learns() { cfg.seeds as u64 } else { 1 };
                (0..seeds).map(move |seed| Unit {
                    scenario,
                    evader,
                    method,
                    seed,
                })
            })
        })
}

fn evolve_unit(
    cfg: &ExperimentConfig,
    dir: &Path,
    unit: &Unit,
    rag: bool,
    generations: usize,
    executor: &dyn Executor,
) -> Result<EvalResult> {
    let ec = EvolveConfig {
        scenario: unit.scenario.into(),
        evader: Some(unit.evader),
        designer: cfg.designer,
        review: cfg.review,
        generations,
        candidates: cfg.candidates,
        seed: unit.seed,
        trials: cfg.trials,
        workers: 1,
        rag,
        paper_answers: cfg.paper_answers,
        train: cfg.train.clone(),
        ..EvolveConfig::default()
    };
    // An interrupted evolution resumes inside its own run directory.
    let resume = dir.join("manifest.json").exists();
    Ok(evolve::evolve(&ec, dir, resume, true, executor)?.best_eval)
}

fn run_unit(
    cfg: &ExperimentConfig,
    root: &ExperimentDir,
    unit: &Unit,
    executor: &dyn Executor,
) -> Result<UnitResult> {
    let start = Instant::now();
    crate::hold::at("unit", &unit.label())?;
    let named: NamedScenario = scenario_file::load(unit.scenario, Some(unit.evader))?;
    let run_dir = root.runs(unit);
    // A training unit that was stopped starts again from nothing.
    let train = |learner: LearnerSettings| -> Result<EvalResult> {
        executor::bundle::clear(&run_dir)?;
        let spec = JobSpec::new(
            unit.label(),
            &named,
            (APOLLONIUS_PATH, APOLLONIUS),
            learner,
            cfg.trials,
            executor.threads_per_job(),
        )?;
        let job = Job {
            spec,
            dir: run_dir.clone(),
        };
        Ok(executor::run_one(executor, job)?.eval)
    };
    let threads = 1;
    let evaluate = |policy: Policy<'_>| {
        eval::evaluate(
            &named.scenario,
            policy,
            cfg.trials,
            EVAL_SEED,
            threads,
            &|_| {},
        )
    };
    let seed = unit.seed;
    let eval = match unit.method {
        Method::Greedy => evaluate(Policy::Greedy)?,
        Method::AapcApf => {
            let pilot = corral_trainer::baselines::aapc::Aapc::default();
            evaluate(Policy::Pilot(&pilot))?
        }
        Method::Reference => {
            if named.scenario.params().evader == EvaderKind::Nonlinear {
                oracle_eval(&named.scenario, cfg.trials)?
            } else {
                evaluate(Policy::Pilot(&Planner::new(&named.scenario)))?
            }
        }
        Method::Teacher => {
            // The teacher of the form the learned rows' actors take here;
            // a residual on greedy pursuit has none, so its row shows the
            // teacher of the command.
            let base = match cfg.train.base_for(&named.scenario) {
                BasePolicy::TargetChoice => BasePolicy::TargetChoice,
                BasePolicy::None | BasePolicy::Greedy => BasePolicy::None,
            };
            let teacher = teacher_for(&named.scenario, base)?;
            evaluate(Policy::Pilot(teacher.pilot()))?
        }
        Method::Student => {
            executor::bundle::clear(&run_dir)?;
            let train = TrainConfig {
                seed,
                ..cfg.train.clone()
            };
            crate::train::distilled(&named, &train, &run_dir, cfg.trials, threads)?
        }
        Method::ApolloniusQmix => train(LearnerSettings::Qmix(QmixConfig {
            seed,
            ..cfg.qmix.clone()
        }))?,
        Method::ApolloniusMaddpg => train(LearnerSettings::Team(TrainConfig {
            seed,
            ..cfg.train.clone()
        }))?,
        Method::Full => evolve_unit(cfg, &run_dir, unit, true, cfg.generations, executor)?,
        Method::RagOnly => evolve_unit(cfg, &run_dir, unit, true, 1, executor)?,
        Method::EvolutionOnly => {
            evolve_unit(cfg, &run_dir, unit, false, cfg.generations, executor)?
        }
    };
    let result = UnitResult {
        scenario: unit.scenario.into(),
        evader: unit.evader,
        method: unit.method,
        seed,
        eval,
        seconds: start.elapsed().as_secs_f64(),
        run_dir: unit.method.learns().then_some(run_dir),
    };
    root.write_unit(unit, &result)?;
    Ok(result)
}

/// The oracle bound on the evaluation's trial seeds, as an evaluation: a
/// trial "succeeds" when the bound falls within the step limit.
fn oracle_eval(scenario: &Scenario, trials: usize) -> Result<EvalResult> {
    let oracle = Oracle::new(scenario)?;
    let mut steps = Vec::new();
    for k in 0..trials as u64 {
        if let Some(s) = oracle.bound(scenario, EVAL_SEED + k)? {
            steps.push(s as f64);
        }
    }
    Ok(eval::summarise(trials, &steps, EVAL_SEED))
}

/// The expert reward of the Apollonius baselines, shipped with the knowledge base.
const APOLLONIUS: &str = include_str!("../../knowledge/rewards/apollonius.rhai");
const APOLLONIUS_PATH: &str = "knowledge/rewards/apollonius.rhai";

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(seed: u64, capture_steps: &[f64]) -> UnitResult {
        UnitResult {
            scenario: "4v2".into(),
            evader: EvaderKind::Greedy,
            method: Method::ApolloniusQmix,
            seed,
            eval: eval::summarise(10, capture_steps, EVAL_SEED),
            seconds: 0.0,
            run_dir: None,
        }
    }

    /// A seed that captured nothing counts in the success rate and, at the
    /// step limit, in the steps over all trials, but not in the mean steps.
    #[test]
    fn a_seed_without_captures_has_no_mean_steps() {
        let (a, b) = (unit(0, &[20.0, 30.0]), unit(1, &[]));
        let s = CellSummary::of(&[&a, &b], 50).unwrap();
        assert!((s.success_rate - 0.1).abs() < 1e-12);
        assert_eq!(s.mean_steps, 25.0);
        assert!((s.steps_all - (0.2 * 25.0 + 0.8 * 50.0 + 50.0) / 2.0).abs() < 1e-9);
        let none = CellSummary::of(&[&b], 50).unwrap();
        assert!(none.mean_steps.is_nan() && none.steps_all == 50.0);
    }
}
