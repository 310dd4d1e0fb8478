//! One request's chat messages: the templates filled with the task, the
//! retrieved knowledge and the parent with its feedback, fitted to the
//! model's context.

use super::{Budget, Rendered, Templates, estimate_tokens, fill, messages};
use crate::run_dir::evolve::{Knowledge, Parent, Task};
use anyhow::{Result, bail};
use corral_trainer::reward::program::STATE_API;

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
pub struct Parts<'a> {
    pub templates: &'a Templates,
    pub task: &'a Task,
    pub knowledge: &'a [Knowledge],
    pub parent: Option<&'a Parent>,
    /// The run's programs the review stopped so far, one line each.
    pub stopped: &'a [String],
    pub trials: usize,
    /// A repair's failed reply and its error.
    pub failure: Option<(&'a str, &'a str)>,
}

/// The chat messages for one request, fitted to `budget` when there is one
/// (an LLM's context). What goes first, least needed first: retrieved
/// chunks from the lowest ranked; the feedback's evaluation, training
/// figures and the review's list; a repair's failed reply, then the parent
/// program, each halved down to 200 characters; then the parent. The task,
/// the state API and the error being repaired are never cut; a prompt that
/// cannot fit without them is an error saying what to change.
pub fn render(p: &Parts<'_>, budget: Option<Budget>) -> Result<Rendered> {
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
        let need = estimate_tokens(&r.messages);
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
        fill(&t.context, &shared)?.trim()
    );
    let first = match parent {
        None => fill(&t.initial, &shared)?,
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
            fill(&t.feedback, &values)?
        }
    };
    let mut turns = vec![("user", first)];
    if let Some((reply, error)) = failure {
        let reply = shorten(reply, fit.reply.unwrap_or(usize::MAX));
        turns.push(("assistant", reply.clone()));
        turns.push((
            "user",
            fill(&t.repair, &[("error", error), ("reply", &reply)])?,
        ));
    }
    Ok(messages(&system, &turns))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::evolve::{Analysis, ComponentStats};
    use corral_core::BasePolicy;
    use corral_trainer::scenario_file;
    use corral_trainer::sim::eval::EVAL_SEED;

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
                let need = estimate_tokens(&r.messages);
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
}
