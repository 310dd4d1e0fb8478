//! A blocking client for OpenAI-compatible chat-completion servers (DeepSeek,
//! OpenAI, llama.cpp, vLLM, ...), with retries, a response cache and a cost
//! ledger.
//!
//! Retry policy, per [`LlmClient::complete`] call, up to
//! `1 + max_retries` attempts:
//!
//! | outcome | retried |
//! |---|---|
//! | HTTP 408, 429, 5xx | yes |
//! | timeout, connection failure, body cut short | yes |
//! | a 200 whose body is not JSON | yes: a cut or mangled transfer (a proxy's page, a stream closed early) looks exactly like this |
//! | any other 4xx | no: the request itself is wrong (key, model, size) |
//! | a 200 that is valid JSON without `choices[0].message.content` | no: the server meant it |
//! | a bad URL, an unusable key, TLS failures | no |
//!
//! Before retry `n` (1-based) the client sleeps `backoff * 2^(n-1)`, or what
//! the server's `Retry-After` asks for, both capped at [`MAX_BACKOFF`].

mod client;
mod presets;
mod wire;

pub use client::{LlmClient, MAX_BACKOFF, parse_completion, parse_retry_after, retry_delay};
pub use presets::{DEFAULT_CONTEXT, PRESETS, Preset, fallback_context};
pub use wire::{ChatMessage, Completion, Ledger, LlmConfig, LlmError};
