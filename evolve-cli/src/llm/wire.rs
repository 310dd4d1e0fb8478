//! What a request is made of and what comes back: the client's settings,
//! the chat messages, a completion, the spending ledger and the errors.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// Where and how to ask for completions.
#[derive(Clone, Debug, PartialEq)]
pub struct LlmConfig {
    /// The API root, e.g. `https://api.deepseek.com` or
    /// `http://127.0.0.1:8080/v1`; requests go to `{base_url}/chat/completions`.
    pub base_url: String,
    /// The model name sent with every request, e.g. `deepseek-chat`.
    pub model: String,
    /// The name of the environment variable holding the API key. When it is
    /// unset or empty no `Authorization` header is sent (local servers need none).
    pub api_key_env: String,
    /// Sampling temperature.
    pub temperature: f64,
    /// The most tokens a reply may have.
    pub max_tokens: u32,
    /// The limit on one attempt, from connecting to the last byte of the reply.
    pub timeout: Duration,
    /// How many times a failed attempt is repeated when the failure is
    /// transient (see the module docs).
    pub max_retries: u32,
    /// The sleep before the first retry; it doubles for every further one.
    pub backoff: Duration,
    /// A directory of cached replies, one file per distinct request; `None`
    /// caches nothing.
    pub cache_dir: Option<PathBuf>,
    /// Price of a million prompt tokens, in US dollars.
    pub usd_per_million_input: f64,
    /// Price of a million completion tokens, in US dollars.
    pub usd_per_million_output: f64,
    /// Price of a million prompt tokens the server served from its prefix
    /// cache (DeepSeek bills them at about a quarter).
    pub usd_per_million_cached_input: f64,
    /// The model's context window in tokens; `None` asks the server
    /// ([`LlmClient::server_context`]), else [`DEFAULT_CONTEXT`].
    pub context_tokens: Option<u32>,
}

impl LlmConfig {
    /// The paper's backbone, DeepSeek V3 (`deepseek-chat`) on DeepSeek's own
    /// API, keyed by `DEEPSEEK_API_KEY`, without a cache.
    #[must_use]
    pub fn deepseek() -> Self {
        Self {
            base_url: "https://api.deepseek.com".into(),
            model: "deepseek-chat".into(),
            api_key_env: "DEEPSEEK_API_KEY".into(),
            temperature: 1.0,
            max_tokens: 4096,
            // Long reward programs take DeepSeek tens of seconds at busy hours.
            timeout: Duration::from_secs(120),
            max_retries: 4,
            backoff: Duration::from_secs(2),
            cache_dir: None,
            // List prices (cache-miss input, output) at the time of writing;
            // they change, so they are configuration rather than constants.
            usd_per_million_input: 0.27,
            usd_per_million_output: 1.10,
            usd_per_million_cached_input: 0.07,
            context_tokens: None,
        }
    }
}

/// One message of a chat.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ChatMessage {
    /// `system`, `user` or `assistant`.
    pub role: String,
    /// The message's text.
    pub content: String,
}

impl ChatMessage {
    /// A `system` message.
    #[must_use]
    pub fn system(content: impl Into<String>) -> Self {
        Self {
            role: "system".into(),
            content: content.into(),
        }
    }

    /// A `user` message.
    #[must_use]
    pub fn user(content: impl Into<String>) -> Self {
        Self {
            role: "user".into(),
            content: content.into(),
        }
    }
}

/// A reply, from the server or from the cache.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Completion {
    /// `choices[0].message.content`.
    pub text: String,
    /// `usage.prompt_tokens` (0 when the server did not say).
    pub prompt_tokens: u64,
    /// `usage.completion_tokens` (0 when the server did not say).
    pub completion_tokens: u64,
    /// Whether the reply came from the cache (and so cost nothing).
    pub cached: bool,
    /// HTTP attempts this call made: 0 for a cache hit.
    pub attempts: u32,
    /// `choices[0].finish_reason`: `length` means the reply was cut at
    /// `max_tokens`.
    #[serde(default)]
    pub finish_reason: Option<String>,
    /// Prompt tokens the server served from its prefix cache
    /// (`usage.prompt_cache_hit_tokens` from DeepSeek,
    /// `usage.prompt_tokens_details.cached_tokens` from OpenAI), 0 when it
    /// did not say.
    #[serde(default)]
    pub cached_prompt_tokens: u64,
}

/// What a client has spent so far.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Ledger {
    /// HTTP requests sent, retries included.
    pub requests: u64,
    /// Calls answered from the cache, without a request.
    pub cache_hits: u64,
    /// Requests that repeated a failed one.
    pub retries: u64,
    /// Prompt tokens billed.
    pub prompt_tokens: u64,
    /// Of those, the tokens served from the server's prefix cache.
    #[serde(default)]
    pub cached_prompt_tokens: u64,
    /// Completion tokens billed.
    pub completion_tokens: u64,
    /// The billed tokens at the configured prices, in US dollars.
    pub cost_usd: f64,
}

impl Ledger {
    /// Adds a completion's tokens and their price under `config`'s rates.
    /// Saturating: the counts are whatever a server said.
    pub fn bill(&mut self, completion: &Completion, config: &LlmConfig) {
        let cached = completion
            .cached_prompt_tokens
            .min(completion.prompt_tokens);
        self.prompt_tokens = self.prompt_tokens.saturating_add(completion.prompt_tokens);
        self.cached_prompt_tokens = self.cached_prompt_tokens.saturating_add(cached);
        self.completion_tokens = self
            .completion_tokens
            .saturating_add(completion.completion_tokens);
        self.cost_usd += ((completion.prompt_tokens - cached) as f64
            * config.usd_per_million_input
            + cached as f64 * config.usd_per_million_cached_input
            + completion.completion_tokens as f64 * config.usd_per_million_output)
            / 1e6;
    }
}

/// Why a completion failed. Every variant says how many attempts were made.
#[derive(Debug)]
#[non_exhaustive]
pub enum LlmError {
    /// The last attempt ran past the configured timeout.
    Timeout {
        /// The per-attempt limit.
        after: Duration,
        /// Attempts made.
        attempts: u32,
    },
    /// The connection could not be made or broke before the reply's headers.
    Connection {
        /// The endpoint.
        url: String,
        /// What the transport said.
        message: String,
        /// Attempts made.
        attempts: u32,
    },
    /// The server answered with an error status.
    Status {
        /// The HTTP status.
        status: u16,
        /// The endpoint.
        url: String,
        /// The first 300 characters of the reply's body.
        body: String,
        /// Attempts made.
        attempts: u32,
    },
    /// The reply's body ended before its announced length.
    Truncated {
        /// The endpoint.
        url: String,
        /// What the transport said.
        message: String,
        /// Attempts made.
        attempts: u32,
    },
    /// A 200 whose body does not parse as JSON.
    NotJson {
        /// The endpoint.
        url: String,
        /// The parser's error.
        message: String,
        /// Attempts made.
        attempts: u32,
    },
    /// A 200 whose JSON has no `choices[0].message.content` string.
    NoContent {
        /// The first 300 characters of the reply's body.
        body: String,
        /// Attempts made.
        attempts: u32,
    },
    /// The request cannot be sent at all (bad URL or key, TLS failure).
    Request {
        /// The endpoint.
        url: String,
        /// What went wrong.
        message: String,
        /// Attempts made.
        attempts: u32,
    },
}

/// The `attempts` field of the error `$e` (every variant has one), borrowed
/// as `$e` is.
macro_rules! attempts_of {
    ($e:expr) => {
        match $e {
            LlmError::Timeout { attempts, .. }
            | LlmError::Connection { attempts, .. }
            | LlmError::Status { attempts, .. }
            | LlmError::Truncated { attempts, .. }
            | LlmError::NotJson { attempts, .. }
            | LlmError::NoContent { attempts, .. }
            | LlmError::Request { attempts, .. } => attempts,
        }
    };
}

impl LlmError {
    /// How many HTTP attempts were made before giving up.
    #[must_use]
    pub fn attempts(&self) -> u32 {
        *attempts_of!(self)
    }

    /// Whether another attempt might succeed (see the module docs).
    #[must_use]
    pub fn is_retryable(&self) -> bool {
        match self {
            Self::Timeout { .. }
            | Self::Connection { .. }
            | Self::Truncated { .. }
            | Self::NotJson { .. } => true,
            Self::Status { status, .. } => matches!(status, 408 | 429 | 500..=599),
            Self::NoContent { .. } | Self::Request { .. } => false,
        }
    }

    /// Whether the server refused the prompt as longer than its context:
    /// llama.cpp's `exceed_context_size_error`, OpenAI's
    /// `context_length_exceeded`, vLLM's "maximum context length".
    #[must_use]
    pub fn is_context_exceeded(&self) -> bool {
        let Self::Status { status, body, .. } = self else {
            return false;
        };
        let body = body.to_lowercase();
        matches!(status, 400 | 413)
            && [
                "exceed_context_size",
                "context_length_exceeded",
                "maximum context length",
                "context window",
                "exceeds the context",
            ]
            .iter()
            .any(|m| body.contains(m))
    }

    pub(super) fn attempts_mut(&mut self) -> &mut u32 {
        attempts_of!(self)
    }
}

impl fmt::Display for LlmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Timeout { after, .. } => {
                write!(f, "timed out after {} s", after.as_secs_f64())?;
            }
            Self::Connection { url, message, .. } => {
                write!(f, "connection to {url} failed: {message}")?;
            }
            Self::Status {
                status, url, body, ..
            } => write!(f, "HTTP {status} from {url}: {body}")?,
            Self::Truncated { url, message, .. } => {
                write!(f, "the body from {url} ended early (truncated): {message}")?;
            }
            Self::NotJson { url, message, .. } => {
                write!(f, "the reply from {url} is not JSON: {message}")?;
            }
            Self::NoContent { body, .. } => {
                write!(f, "the reply has no choices[0].message.content: {body}")?;
            }
            Self::Request { url, message, .. } => {
                write!(f, "cannot send a request to {url}: {message}")?;
            }
        }
        let n = self.attempts();
        write!(f, " ({n} attempt{})", if n == 1 { "" } else { "s" })
    }
}

impl std::error::Error for LlmError {}
