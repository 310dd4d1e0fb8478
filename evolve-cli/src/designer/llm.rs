//! The designer backed by an OpenAI-compatible chat model: it sends the
//! rendered prompt through the [`crate::llm`] client and returns the reply.

use super::{Designer, Request};
use crate::llm;
use crate::run_dir::evolve::Reply;
use anyhow::Result;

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
        let prompt = request.prompt;
        let c = if prompt.max_tokens > 0 {
            self.client
                .complete_within(&prompt.messages, request.seed, prompt.max_tokens)?
        } else {
            self.client.complete(&prompt.messages, request.seed)?
        };
        Ok(Reply {
            text: c.text,
            prompt_tokens: c.prompt_tokens,
            completion_tokens: c.completion_tokens,
            cached: c.cached,
            cached_prompt_tokens: c.cached_prompt_tokens,
            truncated: c.finish_reason.as_deref() == Some("length"),
            genome: None,
        })
    }

    fn ledger(&self) -> Option<llm::Ledger> {
        Some(self.client.ledger().clone())
    }
}
