//! `corral evolve`: the paper's loop. Retrieve knowledge for the task; each
//! generation, the designer writes K candidate programs (sent back for
//! repair when a reply has no usable program or fails its checks, and for
//! revision when the review stops it); the reviewed ones are trained and
//! evaluated through the executor; the analyzer
//! reports on each; the best so far (by success rate, then mean capture
//! steps) is fed back to the designer. The loop stops when the best
//! program's rewards on the benchmark set change by less than epsilon (eq. 7)
//! or at the generation limit.
//!
//! Everything lands in the run directory, written atomically, and a
//! candidate with a `result.json` is never redone: `--resume` continues a
//! killed run and, since every seed derives from the run's seed and the
//! candidate's place, reaches the same result.

mod design;
mod finish;
mod generation;
mod retrieval;
mod seed;

use crate::analyzer::Benchmark;
use crate::designer::{self, Designer};
use crate::executor::Executor;
use crate::hold;
use crate::llm;
use crate::prompts::{Budget, Templates};
use crate::review::{self, Reviewer};
use crate::run_dir::evolve::{
    DesignerKind, EvolveConfig, EvolveDir, EvolveManifest, Generation, Knowledge, KnowledgeRecord,
    Outcome, Parent, Retrieval, ReviewerKind, Task,
};
use crate::run_dir::{Provenance, read_json, write_atomic, write_json};
use crate::train::Bars;
use anyhow::{Context, Result, bail};
use corral_core::Scenario;
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::reward::program::sample_states;
use corral_trainer::scenario_file::{self, NamedScenario};
use design::Session;
use finish::ledger_total;
use generation::{Lineage, Runner};
use indicatif::MultiProgress;
use seed::derive_seed;
use std::path::{Path, PathBuf};
use std::time::Duration;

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
    let (cfg, named) = open(cfg, &run, resume, executor)?;
    let sc = &named.scenario;
    let task = Task::of(&named, cfg.train.base_for(sc));
    let templates = Templates::load(cfg.prompts.as_deref())?;
    // Knowledge and the benchmark set are made once and reread on resume.
    let kpath = run.knowledge();
    let knowledge: Vec<Knowledge> = if kpath.exists() {
        read_json::<KnowledgeRecord>(&kpath)?.chunks
    } else {
        hold::at("retrieve", &task.scenario)?;
        let record = if cfg.rag {
            let (chunks, retrieval) = retrieval::retrieve(&cfg, &task)?;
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
    let mut reviewer = reviewer_for(&cfg, sc, &llm_cfg, &templates)?;
    let mut designer = designer_for(&cfg, sc, llm_cfg)?;
    // What earlier processes of this run spent with the designer.
    let lpath = run.ledger();
    let spent: llm::Ledger = if lpath.exists() {
        read_json(&lpath)?
    } else {
        llm::Ledger::default()
    };
    let group = MultiProgress::new();
    let bars = if quiet {
        Bars::Hidden
    } else {
        Bars::In(&group)
    };
    let overall = crate::train::bar(bars, (cfg.generations * cfg.candidates) as u64, "evolve");
    let runner = Runner {
        session: Session {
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
        },
        named: &named,
        bench_states: &bench_states,
        executor,
        overall: &overall,
        bars,
    };
    let mut lineage = Lineage::default();
    let mut generations: Vec<Generation> = Vec::new();
    for it in 0..cfg.generations {
        let g = runner.generation(it, designer.as_mut(), reviewer.as_deref_mut(), &mut lineage)?;
        let converged = g.converged;
        generations.push(g);
        if converged {
            break;
        }
    }
    overall.finish_and_clear();
    let Some(best) = lineage.best else {
        bail!(
            "no candidate could be trained: see the result.json files in {}",
            dir.display()
        );
    };
    let outcome = Outcome {
        dir: dir.to_path_buf(),
        generations,
        designer: designer.name(),
        best: best.label.clone(),
        best_eval: best.eval.clone(),
        first_eval: lineage.first_eval,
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
    conclude(&run, &best, &outcome)?;
    Ok(outcome)
}

/// The run's settings and game: those recorded when resuming; otherwise
/// the given ones, with the executor and (for a model) the context the
/// prompts are fitted to, recorded in a new manifest. Either way with the
/// form this game's actors take, which the designer is told.
fn open(
    cfg: &EvolveConfig,
    run: &EvolveDir,
    resume: bool,
    executor: &dyn Executor,
) -> Result<(EvolveConfig, NamedScenario)> {
    let dir = run.path();
    let manifest_path = run.manifest();
    // A resumed run plays the game its manifest recorded, not what its
    // `--scenario` names today (a preset may have changed, a file been edited).
    let (cfg, recorded): (EvolveConfig, Option<NamedScenario>) = if resume {
        let m: EvolveManifest = read_json(&manifest_path)
            .with_context(|| format!("{} is not a run to resume", dir.display()))?;
        let mut named = scenario_file::parse(
            &m.provenance.scenario_toml,
            &format!("recorded in {}", manifest_path.display()),
        )?;
        named.name = m.provenance.scenario_name;
        (m.config, Some(named))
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
        (cfg, None)
    };
    cfg.validate()?;
    let named: NamedScenario = match recorded {
        Some(named) => named,
        None => scenario_file::load(&cfg.scenario, cfg.evader)?,
    };
    let cfg = EvolveConfig {
        train: TrainConfig {
            base: Some(cfg.train.base_for(&named.scenario)),
            ..cfg.train.clone()
        },
        ..cfg
    };
    if !resume {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let manifest = EvolveManifest {
            provenance: Provenance::of(&named)?,
            config: cfg.clone(),
        };
        write_json(&manifest_path, &manifest)?;
    }
    Ok((cfg, named))
}

/// The run's reviewer, if it has one.
fn reviewer_for(
    cfg: &EvolveConfig,
    sc: &Scenario,
    llm_cfg: &llm::LlmConfig,
    templates: &Templates,
) -> Result<Option<Box<dyn Reviewer>>> {
    Ok(match cfg.review {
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
    })
}

/// The run's designer.
fn designer_for(
    cfg: &EvolveConfig,
    sc: &Scenario,
    llm_cfg: llm::LlmConfig,
) -> Result<Box<dyn Designer>> {
    Ok(match cfg.designer {
        DesignerKind::Offline => {
            Box::new(designer::offline::Offline::new(sc, cfg.train.base_for(sc))?)
        }
        DesignerKind::Llm => Box::new(designer::llm::LlmDesigner::new(llm_cfg)?),
        DesignerKind::Recorded => Box::new(designer::recorded::Recorded::open(
            cfg.recorded.as_deref().ok_or_else(|| {
                anyhow::anyhow!("the recorded designer needs the recorded run (--recorded DIR)")
            })?,
        )?),
    })
}

/// The winner's reward, actor and episodes in `final/`, then the outcome,
/// the summary and the report.
fn conclude(run: &EvolveDir, best: &Parent, outcome: &Outcome) -> Result<()> {
    hold::at("final", &best.label)?;
    std::fs::create_dir_all(run.final_dir())?;
    write_atomic(&run.final_reward(), best.source.as_bytes())?;
    let winner = run.candidate_at(&best.label);
    let actor = std::fs::read(winner.train().actor(0, 1)).context("the best candidate's actor")?;
    write_atomic(&run.final_actor(), &actor)?;
    // Runs made before recordings existed have none to copy.
    if let Ok(episodes) = std::fs::read(winner.recording()) {
        write_atomic(&run.final_episodes(), &episodes)?;
    }
    write_json(&run.outcome(), outcome)?;
    write_atomic(&run.summary(), summary(outcome).as_bytes())?;
    let dir = run.path();
    hold::at("report", &dir.display().to_string())?;
    crate::report::write(dir, &run.report()).with_context(|| {
        format!(
            "the run in {} finished, but its report could not be written (retry with `corral report`)",
            dir.display()
        )
    })?;
    Ok(())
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
