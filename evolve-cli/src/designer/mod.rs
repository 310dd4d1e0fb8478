//! The Reward Designer (the paper's Section III-B): given the task, the
//! retrieved knowledge and, after the first generation, the feedback on the
//! best program so far, it writes a reward program with its reasoning as
//! comments. Three backends share one interface: an OpenAI-compatible LLM
//! (`llm`), a knowledge-grounded evolutionary designer that needs no network
//! (`offline`), and the exact replies of a recorded run (`recorded`, chosen
//! with `--designer recorded`).

pub mod llm;
pub mod offline;
pub mod recorded;

use crate::llm::Ledger;
use crate::prompts::Rendered;
use crate::run_dir::evolve::{Knowledge, Parent, Reply, Review, Task};
use anyhow::Result;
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
    /// The last program failed its review.
    Revise,
}

/// A program tried earlier in the run.
#[derive(Clone, Debug, PartialEq)]
pub struct Tried {
    /// Its source.
    pub source: String,
    /// Its genome, from designers that keep one.
    pub genome: Option<serde_json::Value>,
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
    pub tried: &'a [Tried],
    /// For repairs and revisions: the failed reply and its error (or the
    /// review's reasons), verbatim.
    pub failure: Option<(&'a str, &'a str)>,
    /// For revisions: the review that stopped the last program, and that
    /// program's genome (from designers that keep one).
    pub review: Option<(&'a Review, Option<&'a serde_json::Value>)>,
    /// The rendered chat messages (what an LLM is sent).
    pub prompt: &'a Rendered,
    /// Seed for this request.
    pub seed: u64,
}

/// A reward designer.
pub trait Designer {
    /// Backend name for the manifest.
    fn name(&self) -> String;
    /// Answers one request.
    fn design(&mut self, request: &Request<'_>) -> Result<Reply>;
    /// Token and cost ledger so far, for designers that call a model.
    fn ledger(&self) -> Option<Ledger> {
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
