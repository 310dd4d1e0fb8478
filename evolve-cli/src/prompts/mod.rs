//! The designer's prompts: editable Markdown templates with `{{name}}`
//! placeholders. The defaults ship inside the binary (`evolve-cli/prompts/`);
//! `--prompts DIR` replaces any of `system.md`, `context.md`, `initial.md`,
//! `feedback.md`, `repair.md` (the designer's), `review.md` and
//! `review-repair.md` (the LLM reviewer's) with the user's own.
//!
//! The designer's requests open with the same bytes: the system message is
//! `system.md` then `context.md` (task, state API, retrieved knowledge), so
//! a server's prefix cache serves that part of every request of a run after
//! the first; what differs (the feedback, a repair) comes after it.

pub(crate) mod request;

use crate::llm::ChatMessage;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The templates.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Templates {
    /// The system message of every request.
    pub system: String,
    /// The designer's shared context, after the system text: task, state
    /// API, knowledge.
    pub context: String,
    /// Generation 0.
    pub initial: String,
    /// Later generations.
    pub feedback: String,
    /// A reply that could not be used.
    pub repair: String,
    /// The LLM reviewer's request.
    pub review: String,
    /// A review that could not be read.
    pub review_repair: String,
}

impl Default for Templates {
    fn default() -> Self {
        Self {
            system: include_str!("../../prompts/system.md").into(),
            context: include_str!("../../prompts/context.md").into(),
            initial: include_str!("../../prompts/initial.md").into(),
            feedback: include_str!("../../prompts/feedback.md").into(),
            repair: include_str!("../../prompts/repair.md").into(),
            review: include_str!("../../prompts/review.md").into(),
            review_repair: include_str!("../../prompts/review-repair.md").into(),
        }
    }
}

impl Templates {
    /// The defaults, with any template file present in `dir` in their place.
    pub fn load(dir: Option<&Path>) -> Result<Self> {
        let mut t = Self::default();
        let Some(dir) = dir else { return Ok(t) };
        if !dir.is_dir() {
            bail!("prompt folder {} does not exist", dir.display());
        }
        for (name, slot) in [
            ("system.md", &mut t.system),
            ("context.md", &mut t.context),
            ("initial.md", &mut t.initial),
            ("feedback.md", &mut t.feedback),
            ("repair.md", &mut t.repair),
            ("review.md", &mut t.review),
            ("review-repair.md", &mut t.review_repair),
        ] {
            let path = dir.join(name);
            if path.exists() {
                *slot = std::fs::read_to_string(&path)
                    .with_context(|| format!("reading prompt {}", path.display()))?;
            }
        }
        Ok(t)
    }
}

/// A prompt ready to send.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rendered {
    /// Chat messages, system first.
    pub messages: Vec<ChatMessage>,
    /// What was left out to fit the model's context, in the order it went.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trimmed: Vec<String>,
    /// The longest reply asked for (0: the endpoint's configured limit).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub max_tokens: u32,
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

/// Characters per token assumed by [`estimate_tokens`]. SmolLM2's tokenizer
/// (a GPT-2 style BPE, as most chat models use) read 3.46-3.48 on Corral's
/// prompts (English, Rhai, Markdown; `results/llm-local.md`); 3.3 leaves 5%
/// for tokenizers that split code finer, and a server that still refuses a
/// prompt gets one cut to three quarters of the budget.
pub const CHARS_PER_TOKEN: f64 = 3.3;

/// Tokens a chat template adds per message (role markers, separators).
const TOKENS_PER_MESSAGE: u32 = 8;

/// A conservative estimate of the tokens `messages` take in a model's context.
#[must_use]
pub fn estimate_tokens(messages: &[ChatMessage]) -> u32 {
    messages
        .iter()
        .map(|m| {
            let chars = m.content.chars().count() as f64;
            (chars / CHARS_PER_TOKEN).ceil() as u32 + TOKENS_PER_MESSAGE
        })
        .sum()
}

/// How a prompt must fit a model's context: the reply's share is set aside
/// first, the prompt gets the rest.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    /// The context window, in tokens.
    pub context: u32,
    /// Tokens set aside for the reply (sent as `max_tokens`).
    pub reply: u32,
}

impl Budget {
    /// A context of `context` tokens with replies of at most `max_tokens`:
    /// the reply gets `max_tokens` but no more than a quarter of the
    /// context (at least 256 tokens; a reward program with its comments
    /// takes 300-900).
    #[must_use]
    pub fn new(context: u32, max_tokens: u32) -> Self {
        Self {
            context,
            reply: max_tokens.min((context / 4).max(256)),
        }
    }

    /// Tokens the prompt may take.
    #[must_use]
    pub fn prompt(&self) -> u32 {
        self.context.saturating_sub(self.reply)
    }

    /// The same context with the prompt's share cut to three quarters,
    /// after a server refused a prompt as too long (its tokenizer counts
    /// more than the estimate).
    #[must_use]
    pub fn tighter(&self) -> Self {
        Self {
            context: self.reply + self.prompt() * 3 / 4,
            reply: self.reply,
        }
    }
}

/// Fills `{{name}}` placeholders from `values`; a placeholder without a
/// value is an error naming it, so a typo in an edited template is caught.
pub fn fill(template: &str, values: &[(&str, &str)]) -> Result<String> {
    let mut out = String::with_capacity(template.len());
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let Some(end) = after.find("}}") else {
            bail!("unclosed `{{{{` in a prompt template");
        };
        let name = after[..end].trim();
        let Some((_, v)) = values.iter().find(|(k, _)| *k == name) else {
            let known: Vec<&str> = values.iter().map(|(k, _)| *k).collect();
            bail!("prompt template uses `{{{{{name}}}}}`, which is not one of {known:?}");
        };
        out.push_str(v);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    Ok(out)
}

/// System message plus `user` turns (and the assistant's failed reply
/// before a repair turn).
pub fn messages(system: &str, turns: &[(&str, String)]) -> Rendered {
    let mut messages = vec![ChatMessage {
        role: "system".into(),
        content: system.trim().into(),
    }];
    for (role, content) in turns {
        messages.push(ChatMessage {
            role: (*role).into(),
            content: content.trim().into(),
        });
    }
    Rendered {
        messages,
        ..Rendered::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_filled_or_named() {
        assert_eq!(
            fill("a {{x}} b {{ y }}", &[("x", "1"), ("y", "2")]).unwrap(),
            "a 1 b 2"
        );
        let e = fill("{{task}} {{tsak}}", &[("task", "t")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`{{tsak}}`") && e.contains("task"), "{e}");
        assert!(fill("{{open", &[]).is_err());
    }

    #[test]
    fn shipped_templates_use_known_placeholders() {
        let t = Templates::default();
        let names = [
            "task",
            "learner",
            "state_api",
            "knowledge",
            "parent",
            "program",
            "trials",
            "evaluation",
            "components",
            "returns",
            "analysis",
            "error",
            "reply",
            "reviews",
        ];
        let values: Vec<(&str, &str)> = names.iter().map(|n| (*n, "v")).collect();
        for text in [
            &t.system,
            &t.context,
            &t.initial,
            &t.feedback,
            &t.repair,
            &t.review,
            &t.review_repair,
        ] {
            fill(text, &values).unwrap();
        }
    }
}
