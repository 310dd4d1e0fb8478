//! The Reward Designer (the paper's Section III-B): given the task, the
//! retrieved knowledge and, after the first generation, the feedback on the
//! best program so far, it writes a reward program with its reasoning as
//! comments. Three backends share one interface: an OpenAI-compatible LLM
//! (`llm`), a knowledge-grounded evolutionary designer that needs no network
//! (`offline`), and the exact replies of a recorded run (`replay`).

pub mod llm;
pub mod offline;
pub mod replay;

use crate::analyzer::Analysis;
use crate::prompts::Rendered;
use anyhow::Result;
use corral_trainer::sim::eval::EvalResult;
use serde::{Deserialize, Serialize};

/// Why the designer is asked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// Generation 0: task and knowledge only.
    Initial,
    /// A later generation: the previous best and how it did.
    Feedback,
    /// The last reply had no usable program or failed its checks.
    Repair,
}

/// The game the reward is for.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Task {
    /// Scenario name (`3v1_greedy`, ...).
    pub scenario: String,
    /// Pursuers.
    pub pursuers: usize,
    /// Evaders.
    pub evaders: usize,
    /// Evader strategy (`greedy` or `nonlinear`).
    pub evader: String,
    /// Obstacles in the arena.
    pub obstacles: usize,
    /// Capture radius.
    pub capture_radius: f32,
    /// Steps per episode.
    pub step_limit: usize,
}

impl Task {
    /// The task of playing `named`.
    #[must_use]
    pub fn of(named: &corral_trainer::scenario_file::NamedScenario) -> Self {
        let sc = &named.scenario;
        let p = sc.params();
        Self {
            scenario: named.name.clone(),
            pursuers: sc.pursuers(),
            evaders: sc.evaders(),
            evader: format!("{:?}", p.evader).to_lowercase(),
            obstacles: sc.obstacles().len(),
            capture_radius: p.capture_radius,
            step_limit: p.step_limit,
        }
    }

    /// One line for prompts and queries.
    pub fn describe(&self) -> String {
        format!(
            "{} pursuers against {} {} evader{} ({} obstacles); capture within {} in {} steps",
            self.pursuers,
            self.evaders,
            self.evader,
            if self.evaders == 1 { "" } else { "s" },
            self.obstacles,
            self.capture_radius,
            self.step_limit
        )
    }
}

/// A retrieved knowledge chunk as the designer sees it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Knowledge {
    /// Chunk id.
    pub id: String,
    /// Heading path.
    pub heading: String,
    /// Text.
    pub text: String,
}

/// The best program so far and what became of it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Parent {
    /// Where it came from (`iter-01/cand-2`).
    pub label: String,
    /// Its source.
    pub source: String,
    /// Its evaluation.
    pub eval: EvalResult,
    /// The analyzer's report on its training.
    pub analysis: Analysis,
}

/// Everything a designer may use for one request.
#[derive(Clone, Debug)]
pub struct Request<'a> {
    /// Generation (0-based).
    pub iteration: usize,
    /// Candidate within the generation.
    pub candidate: usize,
    /// Repair attempt (0 for the first reply).
    pub attempt: usize,
    /// Why it is asked.
    pub stage: Stage,
    /// The game.
    pub task: &'a Task,
    /// Retrieved knowledge (empty with `--no-rag`).
    pub knowledge: &'a [Knowledge],
    /// The best so far, from generation 1 on.
    pub parent: Option<&'a Parent>,
    /// Every program tried so far in the run, in order (so a designer can
    /// avoid repeating one).
    pub tried: &'a [String],
    /// For repairs: the failed reply and its error, verbatim.
    pub failure: Option<(&'a str, &'a str)>,
    /// The rendered chat messages (what an LLM is sent).
    pub prompt: &'a Rendered,
    /// Seed for this request.
    pub seed: u64,
}

/// A designer's answer.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Reply {
    /// The reply as written, program and all.
    pub text: String,
    /// Tokens sent (0 for designers without a model).
    pub prompt_tokens: u64,
    /// Tokens received.
    pub completion_tokens: u64,
    /// Served from a cache, at no cost.
    pub cached: bool,
    /// The model stopped at its token limit: the reply is cut off.
    #[serde(default)]
    pub truncated: bool,
}

/// A reward designer.
pub trait Designer {
    /// Backend name for the manifest.
    fn name(&self) -> String;
    /// Answers one request.
    fn design(&mut self, request: &Request<'_>) -> Result<Reply>;
    /// Token and cost ledger so far, for designers that call a model.
    fn ledger(&self) -> Option<llm::Ledger> {
        None
    }
}

/// The program in a reply: the first fenced block that defines
/// `fn reward`, else the whole reply if it does and has no fence. The error
/// is phrased for the repair prompt.
pub fn extract_program(reply: &str) -> Result<String, String> {
    let mut blocks = Vec::new();
    let mut lines = reply.lines();
    while let Some(line) = lines.next() {
        if line.trim_start().starts_with("```") {
            let body: Vec<&str> = lines
                .by_ref()
                .take_while(|l| !l.trim_start().starts_with("```"))
                .collect();
            blocks.push(body.join("\n"));
        }
    }
    if let Some(b) = blocks.into_iter().find(|b| b.contains("fn reward")) {
        return Ok(b);
    }
    if reply.contains("fn reward") && !reply.contains("```") {
        return Ok(reply.to_string());
    }
    Err("the reply has no code block defining `fn reward(s)`: answer with the whole program in one ```rhai block".into())
}

/// A designer backed by an OpenAI-compatible chat model.
pub struct LlmDesigner {
    client: llm::LlmClient,
    label: String,
}

impl LlmDesigner {
    /// A designer speaking to the endpoint of `config`.
    pub fn new(config: llm::LlmConfig) -> Result<Self> {
        let label = format!("llm ({} at {})", config.model, config.base_url);
        Ok(Self {
            client: llm::LlmClient::new(config)?,
            label,
        })
    }
}

impl Designer for LlmDesigner {
    fn name(&self) -> String {
        self.label.clone()
    }

    fn design(&mut self, request: &Request<'_>) -> Result<Reply> {
        let c = self
            .client
            .complete(&request.prompt.messages, request.seed)?;
        Ok(Reply {
            text: c.text,
            prompt_tokens: c.prompt_tokens,
            completion_tokens: c.completion_tokens,
            cached: c.cached,
            truncated: c.finish_reason.as_deref() == Some("length"),
        })
    }

    fn ledger(&self) -> Option<llm::Ledger> {
        Some(self.client.ledger().clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_program_is_found_in_prose() {
        let r = "Here is my design.\n```rhai\n// why\nfn reward(s) { #{ a: 1.0 } }\n```\nDone.";
        assert_eq!(
            extract_program(r).unwrap(),
            "// why\nfn reward(s) { #{ a: 1.0 } }"
        );
        let r = "```text\nnotes\n```\n```\nfn reward(s) { #{ b: 2.0 } }\n```";
        assert!(extract_program(r).unwrap().contains("b: 2.0"));
        assert!(extract_program("fn reward(s) { #{ c: 1 } }").is_ok());
        let e = extract_program("I would reward closing distance.").unwrap_err();
        assert!(e.contains("no code block"), "{e}");
        // An unterminated fence still yields its body.
        assert!(extract_program("```rhai\nfn reward(s) { #{ d: 1 } }").is_ok());
    }
}
