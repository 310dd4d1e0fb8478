//! The designer's prompts: editable Markdown templates with `{{name}}`
//! placeholders. The defaults ship inside the binary (`evolve-cli/prompts/`);
//! `--prompts DIR` replaces any of `system.md`, `initial.md`, `feedback.md`,
//! `repair.md` (the designer's), `review.md` and `review-repair.md` (the
//! LLM reviewer's) with the user's own.

use crate::llm::ChatMessage;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The templates.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Templates {
    /// The system message of every request.
    pub system: String,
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
            system: include_str!("../prompts/system.md").into(),
            initial: include_str!("../prompts/initial.md").into(),
            feedback: include_str!("../prompts/feedback.md").into(),
            repair: include_str!("../prompts/repair.md").into(),
            review: include_str!("../prompts/review.md").into(),
            review_repair: include_str!("../prompts/review-repair.md").into(),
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
    Rendered { messages }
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
