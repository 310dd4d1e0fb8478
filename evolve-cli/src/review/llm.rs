//! The LLM reviewer: the paper's three-step review asked of the run's chat
//! model, in the fixed four-line form of `prompts/review.md`. A reply that
//! cannot be read is sent back with what was wrong, at most [`REPAIRS`]
//! times; after that the program trains unreviewed and the record says why.

use super::{ReviewRequest, Reviewer};
use crate::llm::{self, ChatMessage};
use crate::prompts::{self, Templates};
use crate::run_dir::evolve::{Review, ReviewStep, StepVerdict};
use anyhow::Result;
use corral_trainer::reward::program::STATE_API;

/// Repair requests per review at most.
pub const REPAIRS: usize = 2;

/// A reviewer backed by an OpenAI-compatible chat model.
pub struct LlmReviewer {
    client: llm::LlmClient,
    templates: Templates,
    label: String,
}

impl LlmReviewer {
    /// A reviewer speaking to the endpoint of `config` with `templates`.
    pub fn new(config: llm::LlmConfig, templates: Templates) -> Result<Self> {
        let label = format!("llm ({} at {})", config.model, config.base_url);
        Ok(Self {
            client: llm::LlmClient::new(config)?,
            templates,
            label,
        })
    }
}

/// Reads a review in the four-line form. Markdown emphasis and list marks
/// around the lines are allowed; the error is phrased for the repair prompt.
pub fn parse(reply: &str, source: &str) -> Result<(Vec<StepVerdict>, bool), String> {
    let mut steps: Vec<Option<StepVerdict>> = vec![None; 3];
    let mut verdict = None;
    for line in reply.lines() {
        let clean: String = line.replace(['*', '`'], "");
        let clean = clean
            .trim_start_matches(|c: char| "#->| \t".contains(c))
            .trim();
        let lower = clean.to_ascii_lowercase();
        let Some(colon) = lower.find(':') else {
            continue;
        };
        let (head, rest) = (&lower[..colon], clean[colon + 1..].trim());
        let word = rest
            .split_whitespace()
            .next()
            .unwrap_or("")
            .to_ascii_lowercase();
        let word = word.trim_matches(|c: char| !c.is_ascii_alphabetic());
        let passed = match word {
            "pass" => true,
            "fail" => false,
            _ => continue,
        };
        // The reason as written, backticks kept, emphasis dropped.
        let written = line.split_once(':').map_or("", |(_, r)| r);
        let plain = written.replace('*', "");
        let plain = plain.trim_start();
        let reason = plain
            .get(word.len()..)
            .unwrap_or("")
            .trim_start_matches(|c: char| !c.is_alphanumeric() && c != '`')
            .trim()
            .to_string();
        if head.trim() == "verdict" {
            verdict = Some(passed);
        } else if let Some(k) = head
            .strip_prefix("step")
            .and_then(|r| r.trim().chars().next())
            .and_then(|c| c.to_digit(10))
            .filter(|k| (1..=3).contains(k))
        {
            let k = k as usize - 1;
            let blamed = if passed {
                Vec::new()
            } else {
                named_components(written, source)
            };
            steps[k] = Some(StepVerdict {
                step: ReviewStep::ALL[k],
                passed,
                notes: vec![reason],
                blamed,
            });
        }
    }
    let missing: Vec<String> = (0..3)
        .filter(|k| steps[*k].is_none())
        .map(|k| format!("STEP {}", k + 1))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "no `{}: PASS` or `FAIL` line",
            missing.join("`, `")
        ));
    }
    let Some(verdict) = verdict else {
        return Err("no `VERDICT: PASS` or `VERDICT: FAIL` line".into());
    };
    let steps: Vec<StepVerdict> = steps.into_iter().flatten().collect();
    let all = steps.iter().all(|s| s.passed);
    if verdict != all {
        return Err(format!(
            "the verdict says {} but {}",
            if verdict { "PASS" } else { "FAIL" },
            if all {
                "every step passes".to_string()
            } else {
                format!(
                    "{} fails",
                    steps
                        .iter()
                        .filter(|s| !s.passed)
                        .map(|s| s.step.title())
                        .collect::<Vec<_>>()
                        .join(" and ")
                )
            }
        ));
    }
    Ok((steps, verdict))
}

/// The words in backticks in `text` that the program returns as components.
fn named_components(text: &str, source: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (k, word) in text.split('`').enumerate() {
        let word = word.trim();
        let returned =
            source.contains(&format!("{word}:")) || source.contains(&format!("\"{word}\""));
        if k % 2 == 1 && !word.is_empty() && returned && !out.iter().any(|w| w == word) {
            out.push(word.to_string());
        }
    }
    out
}

impl Reviewer for LlmReviewer {
    fn name(&self) -> String {
        self.label.clone()
    }

    fn review(&mut self, request: &ReviewRequest<'_>) -> Result<Review> {
        let t = &self.templates;
        let task = request.task.describe();
        let first = prompts::fill(
            &t.review,
            &[
                ("task", &task),
                ("state_api", STATE_API),
                ("program", request.program.source().trim()),
            ],
        )?;
        let mut messages = vec![ChatMessage {
            role: "user".into(),
            content: first.trim().into(),
        }];
        let mut last = (String::new(), String::new());
        for attempt in 0..=REPAIRS {
            let c = self
                .client
                .complete(&messages, request.seed.wrapping_add(attempt as u64))?;
            match parse(&c.text, request.program.source()) {
                Ok((steps, passed)) => {
                    return Ok(Review {
                        reviewer: self.label.clone(),
                        passed,
                        steps,
                        incentive: None,
                        reply: Some(c.text),
                        unreadable: None,
                    });
                }
                Err(e) => {
                    let repair = prompts::fill(&t.review_repair, &[("error", &e)])?;
                    messages.push(ChatMessage {
                        role: "assistant".into(),
                        content: c.text.clone(),
                    });
                    messages.push(ChatMessage {
                        role: "user".into(),
                        content: repair.trim().into(),
                    });
                    last = (c.text, e);
                }
            }
        }
        Ok(Review {
            reviewer: self.label.clone(),
            passed: true,
            steps: Vec::new(),
            incentive: None,
            reply: Some(last.0),
            unreadable: Some(format!(
                "the review could not be read after {REPAIRS} repairs ({}); the program trains unreviewed",
                last.1
            )),
        })
    }

    fn ledger(&self) -> Option<llm::Ledger> {
        Some(self.client.ledger().clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROGRAM: &str = "fn reward(s) { #{ spacing: 1.0, capture: 10.0 * s.captures_now } }";

    #[test]
    fn a_review_in_the_fixed_form_is_read_with_markdown_around_it() {
        let reply = "Here is my review.\n\n**STEP 1 (format):** PASS - it compiles.\n- STEP 2 (game): PASS — fine.\nSTEP 3 (task): FAIL - `spacing` pays every step, more than `capture` after discounting; `foo` is not one.\n\n**VERDICT: FAIL**\n";
        let (steps, passed) = parse(reply, PROGRAM).unwrap();
        assert!(!passed);
        assert!(steps[0].passed && steps[1].passed && !steps[2].passed);
        assert_eq!(steps[2].blamed, ["spacing", "capture"]);
        assert_eq!(steps[1].notes, ["fine."]);
    }

    #[test]
    fn an_unreadable_review_says_what_is_missing_or_inconsistent() {
        let e = parse("STEP 1 (format): PASS - ok\nVERDICT: PASS", PROGRAM).unwrap_err();
        assert!(e.contains("STEP 2") && e.contains("STEP 3"), "{e}");
        let e = parse("STEP 1: PASS\nSTEP 2: PASS\nSTEP 3: PASS\n", PROGRAM).unwrap_err();
        assert!(e.contains("VERDICT"), "{e}");
        let e = parse(
            "STEP 1: PASS - a\nSTEP 2: FAIL - b\nSTEP 3: PASS - c\nVERDICT: PASS",
            PROGRAM,
        )
        .unwrap_err();
        assert!(
            e.contains("says PASS") && e.contains("step 2 (the game) fails"),
            "{e}"
        );
        // A word other than PASS or FAIL does not count as a step's outcome.
        let e = parse(
            "STEP 1: maybe\nSTEP 2: PASS\nSTEP 3: PASS\nVERDICT: PASS",
            PROGRAM,
        )
        .unwrap_err();
        assert!(e.contains("STEP 1"), "{e}");
    }
}
