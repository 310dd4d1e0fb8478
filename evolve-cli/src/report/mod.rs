//! The run report: one self-contained HTML page (inline CSS and SVG, no
//! scripts, nothing fetched) telling an evolution run from its directory:
//! the task and the retrieved knowledge, every generation's programs with
//! their design comments and a labelled diff against the program they were
//! made from, the analyzer's figures (F(r), variance, eq. 7's MSE against
//! epsilon), training curves, recorded episodes of generation 0's best
//! against the final reward's, the evaluation table, and what it cost.
//!
//! Everything read from the run is untrusted text (reward programs come from
//! a model) and goes through [`esc`]. The page depends only on the run's
//! files, so the same run gives the same bytes.

mod diff;
// PNG needs resvg: the `png` feature, on by default (the fuzz targets build without it).
#[cfg(feature = "png")]
pub mod figures;
mod markup;
mod run;
mod svg;

use crate::run_dir::evolve::{
    Analysis, CandidateStatus, DesignerKind, EvolveDir, Retrieval, SPARSE, Task,
};
use crate::run_dir::write_atomic;
use anyhow::Result;
use corral_trainer::record::Recording;
use corral_trainer::sim::eval::EvalResult;
use markup::esc;
use run::{Candidate, Run};
use std::fmt::Write;
use std::path::Path;
use svg::{Bar, Chart, PALETTE, Rule, Series};

/// Writes the report of the run in `run_dir` to `out`; returns its size.
pub fn write(run_dir: &Path, out: &Path) -> Result<usize> {
    let page = render(run_dir)?;
    write_atomic(out, page.html.as_bytes())?;
    Ok(page.html.len())
}

/// A figure of the report, as a value: the page shows it and
/// [`figures::export`] writes it to files, from the same SVG.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// What it shows (`sparsity`, `curves`, ...): its files' stem.
    pub kind: String,
    /// The `<svg>` element, as the page holds it.
    pub svg: String,
    /// The caption.
    pub caption: String,
}

/// The rendered report: the HTML and its figures.
#[derive(Clone, Debug, Default)]
pub struct Page {
    /// The whole page.
    pub html: String,
    /// Every figure on it, in page order.
    pub figures: Vec<Figure>,
}

impl Page {
    fn push_str(&mut self, s: &str) {
        self.html.push_str(s);
    }
}

impl std::fmt::Write for Page {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.html.push_str(s);
        Ok(())
    }
}

/// The report of the run in `run_dir`.
pub fn render(run_dir: &Path) -> Result<Page> {
    let run = Run::load(run_dir)?;
    let mut h = Page::default();
    let title = format!("Corral evolution report: {}", run.name);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{CSS}</style></head><body>\n<h1>{}</h1>\n",
        esc(&title),
        esc(&title)
    );
    headline(&mut h, &run);
    task(&mut h, &run);
    knowledge(&mut h, &run);
    generations(&mut h, &run);
    evolution(&mut h, &run);
    analyzer_figures(&mut h, &run);
    training(&mut h, &run);
    trajectories(&mut h, run_dir, &run)?;
    evaluation(&mut h, &run);
    cost(&mut h, &run);
    h.push_str("</body></html>\n");
    Ok(h)
}

const CSS: &str = "body{font:14px/1.45 system-ui,sans-serif;margin:24px auto;max-width:1100px;color:#222;padding:0 16px}\
h1{font-size:24px}h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}\
td:first-child,th:first-child,td.text{text-align:left}tr.best{background:#eef6e8}\
pre{background:#f6f6f6;padding:8px;overflow-x:auto;font-size:12px}\
pre.diff .add{background:#e6ffec;display:block}pre.diff .del{background:#ffebe9;display:block}\
.label{display:inline-block;background:#e8eefc;border:1px solid #99b;border-radius:3px;padding:0 6px;margin-right:4px;font-size:12px}\
figure{margin:12px 0;display:inline-block;vertical-align:top}figcaption{font-size:12px;color:#555;max-width:640px}\
svg text{font-size:11px;fill:#333}svg .rule{fill:#555}.note{color:#666}\
.comments{color:#444;font-style:italic;white-space:pre-wrap}";

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

fn steps(e: &EvalResult) -> String {
    if e.mean_capture_steps.is_finite() {
        format!("{:.2}", e.mean_capture_steps)
    } else {
        "-".into()
    }
}

fn headline(h: &mut Page, run: &Run) {
    let Some(o) = &run.outcome else {
        h.push_str("<p class=\"note\">The run has not finished: no outcome.json yet; this report shows what exists.</p>\n");
        return;
    };
    let _ = write!(
        h,
        "<p>Best reward: <b>{}</b>, success {} with {} mean capture steps over {} trials",
        esc(&o.best),
        pct(o.best_eval.success_rate),
        steps(&o.best_eval),
        o.best_eval.trials
    );
    if let Some(f) = &o.first_eval {
        let _ = write!(
            h,
            "; generation 0's best: {}, {} steps",
            pct(f.success_rate),
            steps(f)
        );
    }
    let _ = writeln!(
        h,
        "; greedy pursuit on the same trials: {}, {} steps. Designer: {}.</p>",
        pct(o.greedy.success_rate),
        steps(&o.greedy),
        esc(&o.designer)
    );
}

fn task(h: &mut Page, run: &Run) {
    let c = &run.config;
    let _ = writeln!(
        h,
        "<h2 id=\"task\">Task</h2>\n<p>{}</p>",
        esc(&Task::of(&run.scenario, c.train.base_for(&run.scenario.scenario)).describe())
    );
    h.push_str("<table class=\"settings\"><tr><th>setting</th><th>value</th></tr>\n");
    let rows: [(&str, String); 9] = [
        ("designer", c.designer.to_string()),
        ("generations at most", c.generations.to_string()),
        ("candidates per generation", c.candidates.to_string()),
        ("epsilon (eq. 7)", format!("{}", c.epsilon)),
        ("seed", c.seed.to_string()),
        ("evaluation trials", c.trials.to_string()),
        ("training env steps", c.train.env_steps.to_string()),
        ("retrieval", if c.rag { "on" } else { "off" }.to_string()),
        (
            "LLM",
            if c.designer == DesignerKind::Llm {
                format!("{} at {}", c.llm.model, c.llm.base_url)
            } else {
                "none".into()
            },
        ),
    ];
    for (k, v) in rows {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td class=\"text\">{}</td></tr>",
            esc(k),
            esc(&v)
        );
    }
    let _ = writeln!(
        h,
        "</table>\n<details><summary>Scenario TOML</summary><pre>{}</pre></details>",
        esc(&run.scenario.to_toml().unwrap_or_else(|e| format!("{e:#}")))
    );
}

fn knowledge(h: &mut Page, run: &Run) {
    h.push_str("<h2 id=\"knowledge\">Retrieved knowledge</h2>\n");
    match run.knowledge.as_ref().map(|k| &k.retrieval) {
        Some(Retrieval::Off(s)) => {
            let _ = writeln!(h, "<p>Retrieval: {}</p>", esc(s));
        }
        Some(Retrieval::Queries { queries, .. }) => {
            h.push_str(
                "<table class=\"queries\"><tr><th>query</th><th>chunks retrieved</th></tr>\n",
            );
            for q in queries {
                let hits: Vec<String> = q.hits.iter().map(|id| esc(id)).collect();
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td class=\"text\">{}</td></tr>",
                    esc(&q.query),
                    hits.join("<br>")
                );
            }
            h.push_str("</table>\n");
        }
        None => {}
    }
    let chunks = run.knowledge.as_ref().map_or(&[][..], |k| &k.chunks);
    if chunks.is_empty() {
        h.push_str("<p class=\"note\">No knowledge was retrieved.</p>\n");
    }
    for c in chunks {
        let _ = writeln!(
            h,
            "<details class=\"chunk\"><summary>{} <code>{}</code></summary><pre>{}</pre></details>",
            esc(&c.heading),
            esc(&c.id),
            esc(&c.text)
        );
    }
}

/// The program's leading comment block: the designer's reasoning.
fn design_comments(program: &str) -> String {
    program
        .lines()
        .take_while(|l| l.trim_start().starts_with("//") || l.trim().is_empty())
        .map(|l| l.trim_start().trim_start_matches('/').trim())
        .collect::<Vec<_>>()
        .join("\n")
        .trim()
        .to_string()
}

fn generations(h: &mut Page, run: &Run) {
    h.push_str("<h2 id=\"generations\">Reward programs, generation by generation</h2>\n");
    let mut parent: Option<&str> = None;
    for (g, cands) in &run.generations {
        let _ = write!(
            h,
            "<h3>Generation {}</h3>\n<p>Best: {}; best so far: {}",
            g.iteration,
            esc(g.best.as_deref().unwrap_or("none")),
            esc(g.best_so_far.as_deref().unwrap_or("none"))
        );
        if let Some(m) = g.mse {
            let _ = write!(
                h,
                "; MSE against the previous generation's best (eq. 7) {m:.5}"
            );
        }
        if g.converged {
            h.push_str(", converged");
        }
        h.push_str(".</p>\n");
        let from = parent.and_then(|p| run.candidate(p));
        for c in cands {
            let r = &c.result;
            let _ = writeln!(
                h,
                "<div class=\"candidate\"><h4>{} <small>({})</small></h4>",
                esc(&r.label),
                esc(&r.status.to_string())
            );
            if let Some(e) = &r.error {
                let _ = writeln!(h, "<p class=\"note\">{}</p>", esc(e));
            }
            if r.review_failures > 0 && r.status != CandidateStatus::Rejected {
                let _ = writeln!(
                    h,
                    "<p class=\"note\">The review stopped {} program(s) before this one (review-N.json).</p>",
                    r.review_failures
                );
            }
            let Some(src) = &c.program else {
                h.push_str("</div>\n");
                continue;
            };
            let comments = design_comments(src);
            if !comments.is_empty() {
                let _ = writeln!(h, "<div class=\"comments\">{}</div>", esc(&comments));
            }
            if let Some(p) = from.filter(|p| p.program.is_some()) {
                let old = p.program.as_deref().unwrap_or("");
                let d = diff::lines(old, src);
                let labels = diff::classify(&d, &p.names, &c.names);
                let _ = write!(h, "<p>Against {}: ", esc(&p.result.label));
                if labels.is_empty() {
                    h.push_str("<span class=\"label\">no change to the code</span>");
                }
                for l in &labels {
                    let _ = write!(h, "<span class=\"label\">{}</span>", esc(l));
                }
                h.push_str("</p>\n<details><summary>diff</summary><pre class=\"diff\">");
                for l in &d {
                    let _ = match l {
                        diff::Line::Same(t) => writeln!(h, "  {}", esc(t)),
                        diff::Line::Added(t) => {
                            write!(h, "<span class=\"add\">+ {}</span>", esc(t))
                        }
                        diff::Line::Removed(t) => {
                            write!(h, "<span class=\"del\">- {}</span>", esc(t))
                        }
                    };
                }
                h.push_str("</pre></details>\n");
            }
            let _ = writeln!(
                h,
                "<details><summary>program</summary><pre class=\"program\">{}</pre></details></div>",
                esc(src)
            );
        }
        parent = g.best_so_far.as_deref().or(parent);
    }
}

/// The best program so far generation by generation, with the paper's
/// labels for what changed (its Fig. 3).
fn evolution(h: &mut Page, run: &Run) {
    let mut rows = Vec::new();
    let mut previous: Option<&Candidate> = None;
    for (g, _) in &run.generations {
        let Some(best) = g.best_so_far.as_deref().and_then(|b| run.candidate(b)) else {
            continue;
        };
        let changes = match (previous, &best.program) {
            (Some(p), Some(src)) if p.result.label != best.result.label => {
                let d = diff::lines(p.program.as_deref().unwrap_or(""), src);
                diff::classify(&d, &p.names, &best.names)
            }
            _ => Vec::new(),
        };
        let eval = best.result.eval.as_ref();
        rows.push(svg::LineageRow {
            generation: g.iteration,
            label: best.result.label.clone(),
            success: eval.map_or(0.0, |e| e.success_rate),
            steps: eval.map_or(f64::NAN, |e| e.mean_capture_steps),
            components: best.names.clone(),
            changes,
        });
        previous = Some(best);
    }
    if rows.is_empty() {
        return;
    }
    figure(
        h,
        "evolution",
        &svg::lineage("The reward program's evolution", &rows),
        "The best reward program so far after each generation, its components, and how it differs from the generation before (weight adjustment, component adjustment, new component, removal).",
    );
}

fn figure(h: &mut Page, kind: &str, svg: &str, caption: &str) {
    let _ = writeln!(
        h,
        "<figure class=\"figure\" data-kind=\"{kind}\">{svg}<figcaption>{}</figcaption></figure>",
        esc(caption)
    );
    h.figures.push(Figure {
        kind: kind.into(),
        svg: svg.into(),
        caption: caption.into(),
    });
}

fn color(k: usize) -> String {
    PALETTE[k % PALETTE.len()].to_string()
}

fn analyzer_figures(h: &mut Page, run: &Run) {
    h.push_str("<h2 id=\"analyzer\">The analyzer's figures</h2>\n");
    let mut bars = Vec::new();
    for (g, cands) in &run.generations {
        for c in cands {
            let Some(a) = &c.result.analysis else {
                continue;
            };
            for s in &a.components {
                bars.push(Bar {
                    label: format!("{} {}", c.result.label, s.name),
                    value: s.sparsity,
                    color: color(g.iteration),
                });
            }
            bars.push(Bar {
                label: format!("{} (total)", c.result.label),
                value: a.total_sparsity,
                color: "#444".into(),
            });
        }
    }
    figure(
        h,
        "sparsity",
        &svg::bar_rows("Sparsity F(r)", &bars, Some((SPARSE, "too sparse below"))),
        "F(r) (eq. 5): the share of pursuer-steps at which each component (and the total) is non-zero, per trained candidate; colour by generation.",
    );
    let trained = |f: &dyn Fn(&Analysis) -> f64| -> Vec<Series> {
        run.generations
            .iter()
            .flat_map(|(_, c)| c)
            .filter_map(|c| {
                let a = c.result.analysis.as_ref()?;
                Some((c, f(a)))
            })
            .fold(Vec::<Series>::new(), |mut v, (c, y)| {
                let cand = c.result.label.rsplit('/').next().unwrap_or("").to_string();
                let it = iteration_of(&c.result.label);
                match v.iter_mut().find(|s| s.name == cand) {
                    Some(s) => s.points.push((it, y)),
                    None => {
                        let k = v.len();
                        v.push(Series {
                            name: cand,
                            color: color(k),
                            points: vec![(it, y)],
                            markers: true,
                        });
                    }
                }
                v
            })
    };
    let chart = |title, y_label, log_y| Chart {
        title,
        x_label: "generation",
        y_label,
        log_y,
    };
    figure(
        h,
        "variance",
        &svg::line_chart(
            &chart("Within-episode variance", "variance (eq. 6)", false),
            &trained(&|a| a.mean_variance),
            &[],
        ),
        "Mean over training episodes of the within-episode variance of the team's step reward (eq. 6), per candidate slot and generation.",
    );
    let mse: Vec<(f64, f64)> = run
        .generations
        .iter()
        .filter_map(|(g, _)| g.mse.map(|m| (g.iteration as f64, m)))
        .collect();
    let eps = run.config.epsilon;
    figure(
        h,
        "mse",
        &svg::line_chart(
            &chart("MSE against epsilon", "MSE (eq. 7), log scale", true),
            &[Series {
                name: "best vs previous".into(),
                color: color(0),
                points: mse,
                markers: true,
            }],
            &[Rule {
                y: eps,
                label: format!("epsilon {eps}"),
            }],
        ),
        "Eq. 7: mean squared difference of consecutive generations' best rewards on the benchmark states; the loop stops below epsilon (dashed).",
    );
}

fn iteration_of(label: &str) -> f64 {
    label
        .strip_prefix("iter-")
        .and_then(|s| s.split('/').next())
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(0.0)
}

fn training(h: &mut Page, run: &Run) {
    h.push_str("<h2 id=\"training\">Training curves</h2>\n");
    let all: Vec<&Candidate> = run
        .generations
        .iter()
        .flat_map(|(_, c)| c)
        .filter(|c| !c.curve.is_empty())
        .collect();
    let series = |pick: &dyn Fn(&(f64, f64, f64)) -> f64| -> Vec<Series> {
        all.iter()
            .enumerate()
            .map(|(k, c)| Series {
                name: c.result.label.clone(),
                color: color(k),
                points: c.curve.iter().map(|p| (p.0, pick(p))).collect(),
                markers: false,
            })
            .collect()
    };
    // Each figure's id, title, y axis, point (of a curve's (steps, success,
    // return)) and caption.
    type Pick<'a> = &'a dyn Fn(&(f64, f64, f64)) -> f64;
    let figures: [(&str, &str, &str, Pick<'_>, &str); 2] = [
        (
            "training-success",
            "Training success",
            "success rate",
            &|p| p.1,
            "Share of training episodes (with exploration noise) that captured every evader, in bins over training.",
        ),
        (
            "training-return",
            "Training return",
            "team return",
            &|p| p.2,
            "The pursuers' mean undiscounted episode return under each candidate's own reward (scales differ between rewards).",
        ),
    ];
    for (id, title, y_label, pick, caption) in figures {
        let chart = Chart {
            title,
            x_label: "env steps",
            y_label,
            log_y: false,
        };
        figure(h, id, &svg::line_chart(&chart, &series(pick), &[]), caption);
    }
}

fn trajectories(h: &mut Page, dir: &Path, run: &Run) -> Result<()> {
    h.push_str(
        "<h2 id=\"trajectories\">Recorded episodes: generation 0 against the final reward</h2>\n",
    );
    let first = run.generations.first().and_then(|(g, _)| g.best.as_deref());
    let shown: Vec<(&str, &str)> = match (first, run.best()) {
        (Some(a), Some(b)) if a != b => vec![("generation 0's best", a), ("final", b)],
        (Some(a), _) => vec![("generation 0's best, also the final", a)],
        _ => Vec::new(),
    };
    if shown.is_empty() {
        h.push_str("<p class=\"note\">No trained candidate.</p>\n");
    }
    for (what, label) in shown {
        let path = EvolveDir::new(dir).candidate_at(label).recording();
        if !path.exists() {
            let _ = writeln!(
                h,
                "<p class=\"note\">{}: no recording ({} is missing).</p>",
                esc(label),
                esc(&path.display().to_string())
            );
            continue;
        }
        let rec = Recording::read_file(&path)?;
        let _ = writeln!(
            h,
            "<div class=\"episodes\"><h3>{} ({})</h3>",
            esc(what),
            esc(label)
        );
        for ep in &rec.episodes {
            let caption = format!(
                "{label}, seed {}: {} steps, {} of {} evaders captured",
                ep.seed,
                ep.steps(),
                ep.captures(),
                rec.scenario.scenario.evaders()
            );
            figure(
                h,
                "trajectory",
                &svg::episode_picture(&rec.scenario.scenario, ep, &caption),
                &caption,
            );
        }
        h.push_str("</div>\n");
    }
    h.push_str("<p class=\"note\">Pursuers blue, evaders red; hollow circles are the starts, the faint circle the capture radius, a cross a capture. The MCAP files beside each candidate open in Foxglove.</p>\n");
    Ok(())
}

fn evaluation(h: &mut Page, run: &Run) {
    h.push_str("<h2 id=\"evaluation\">Evaluation</h2>\n<table class=\"evaluation\"><tr><th>candidate</th><th>status</th><th>success</th><th>95% interval</th><th>mean capture steps</th><th>95% interval</th><th>contacts per trial</th><th>bunched</th><th>replies</th><th>train s</th></tr>\n");
    let best = run.best();
    let row = |h: &mut Page,
               label: &str,
               status: &str,
               e: Option<&EvalResult>,
               extra: [String; 2],
               best: bool| {
        let cells = match e {
            Some(e) => [
                pct(e.success_rate),
                format!(
                    "{:.1}-{:.1}%",
                    100.0 * e.success_ci[0],
                    100.0 * e.success_ci[1]
                ),
                steps(e),
                if e.mean_capture_steps.is_finite() {
                    format!("{:.2}-{:.2}", e.capture_steps_ci[0], e.capture_steps_ci[1])
                } else {
                    "-".into()
                },
                format!("{:.2}", e.contacts_per_trial),
                pct(e.bunched_share),
            ],
            None => std::array::from_fn(|_| "-".to_string()),
        };
        let _ = writeln!(
            h,
            "<tr{}><td>{}</td><td class=\"text\">{}</td><td>{}</td><td>{}</td></tr>",
            if best { " class=\"best\"" } else { "" },
            esc(label),
            esc(status),
            cells.join("</td><td>"),
            extra.join("</td><td>")
        );
    };
    for (_, cands) in &run.generations {
        for c in cands {
            let r = &c.result;
            let is_best = best == Some(r.label.as_str());
            let status = if is_best {
                format!("{} (best)", r.status)
            } else {
                r.status.to_string()
            };
            row(
                h,
                &r.label,
                &status,
                r.eval.as_ref(),
                [r.attempts.to_string(), format!("{:.1}", r.train_seconds)],
                is_best,
            );
        }
    }
    if let Some(o) = &run.outcome {
        row(
            h,
            "greedy pursuit (eq. 9)",
            "baseline",
            Some(&o.greedy),
            ["-".into(), "-".into()],
            false,
        );
    }
    h.push_str("</table>\n<p class=\"note\">Every candidate is evaluated on the same seeded trials; capture steps are the mean over successful trials.</p>\n");
}

fn cost(h: &mut Page, run: &Run) {
    h.push_str("<h2 id=\"cost\">Cost: tokens and time</h2>\n<table class=\"cost\"><tr><th>generation</th><th>replies</th><th>from cache</th><th>prompt tokens</th><th>completion tokens</th><th>training s</th></tr>\n");
    let mut total = (0usize, 0usize, 0u64, 0u64, 0.0f64);
    for (g, cands) in &run.generations {
        let replies = cands.iter().map(|c| c.replies.len()).sum::<usize>();
        let cached = cands
            .iter()
            .flat_map(|c| &c.replies)
            .filter(|r| r.cached)
            .count();
        let prompt = cands
            .iter()
            .flat_map(|c| &c.replies)
            .map(|r| r.prompt_tokens)
            .sum::<u64>();
        let completion = cands
            .iter()
            .flat_map(|c| &c.replies)
            .map(|r| r.completion_tokens)
            .sum::<u64>();
        let secs = cands.iter().map(|c| c.result.train_seconds).sum::<f64>();
        total = (
            total.0 + replies,
            total.1 + cached,
            total.2 + prompt,
            total.3 + completion,
            total.4 + secs,
        );
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{replies}</td><td>{cached}</td><td>{prompt}</td><td>{completion}</td><td>{secs:.1}</td></tr>",
            g.iteration
        );
    }
    let _ = writeln!(
        h,
        "<tr><td>all</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td></tr></table>",
        total.0, total.1, total.2, total.3, total.4
    );
    match run.outcome.as_ref().and_then(|o| o.ledger.as_ref()) {
        Some(l) => {
            let _ = writeln!(
                h,
                "<p>Designer ledger: {} requests ({} retries, {} answered from cache), {} prompt and {} completion tokens billed, ${:.4}.</p>",
                l.requests,
                l.retries,
                l.cache_hits,
                l.prompt_tokens,
                l.completion_tokens,
                l.cost_usd
            );
        }
        None => h.push_str(
            "<p class=\"note\">The designer calls no model: no tokens were billed.</p>\n",
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn design_comments_are_the_leading_comment_block() {
        let p = "// Reward for 3 pursuers\n//   closing from x\n\nfn reward(s) { // not this\n}\n// nor this\n";
        assert_eq!(design_comments(p), "Reward for 3 pursuers\nclosing from x");
    }
}
