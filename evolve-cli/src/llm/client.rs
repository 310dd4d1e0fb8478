//! The blocking client: one request, retried by the module's policy, its
//! reply cached by the request's hash and counted in the ledger.

use super::wire::{ChatMessage, Completion, Ledger, LlmConfig, LlmError};
use anyhow::{Context, ensure};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::fmt;
use std::fs;
use std::io;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, SystemTime};

/// The longest the client ever sleeps between two attempts, whatever the
/// backoff or a server's `Retry-After` say.
pub const MAX_BACKOFF: Duration = Duration::from_secs(60);

/// How many characters of an error reply's body an [`LlmError`] quotes.
const EXCERPT_CHARS: usize = 300;

/// A chat-completion client; see the module docs for its retry policy.
pub struct LlmClient {
    config: LlmConfig,
    url: String,
    api_key: Option<String>,
    agent: ureq::Agent,
    ledger: Ledger,
}

// By hand, so that the API key never reaches a log.
impl fmt::Debug for LlmClient {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LlmClient")
            .field("url", &self.url)
            .field("model", &self.config.model)
            .field("has_api_key", &self.api_key.is_some())
            .field("ledger", &self.ledger)
            .finish_non_exhaustive()
    }
}

/// The request body, and (serialised) the cache key: field order is fixed by
/// the struct, so equal requests give equal bytes.
#[derive(Serialize)]
struct Request<'a> {
    model: &'a str,
    messages: &'a [ChatMessage],
    temperature: f64,
    max_tokens: u32,
    seed: u64,
    stream: bool,
}

/// A cache file: the request it answers (so a file can be audited, and a
/// mismatch is a miss) and the reply.
#[derive(Serialize, Deserialize)]
struct CacheEntry {
    request: Value,
    text: String,
    prompt_tokens: u64,
    completion_tokens: u64,
    #[serde(default)]
    finish_reason: Option<String>,
    #[serde(default)]
    cached_prompt_tokens: u64,
}

/// What one attempt came to, before the retry decision.
struct Failure {
    error: LlmError,
    retry_after: Option<Duration>,
}

impl From<LlmError> for Failure {
    fn from(error: LlmError) -> Self {
        Self {
            error,
            retry_after: None,
        }
    }
}

impl LlmClient {
    /// A client for `config`. Reads the API key from the environment once,
    /// here, and creates the cache directory.
    pub fn new(config: LlmConfig) -> anyhow::Result<Self> {
        let base = config.base_url.trim_end_matches('/');
        ensure!(
            base.starts_with("http://") || base.starts_with("https://"),
            "the LLM base URL {:?} is not http:// or https://",
            config.base_url
        );
        ensure!(
            config.temperature.is_finite(),
            "the LLM temperature is {}",
            config.temperature
        );
        ensure!(
            [config.usd_per_million_input, config.usd_per_million_output]
                .iter()
                .all(|p| p.is_finite() && *p >= 0.0),
            "the LLM prices must be finite and not negative"
        );
        if let Some(dir) = &config.cache_dir {
            fs::create_dir_all(dir)
                .with_context(|| format!("creating the LLM cache {}", dir.display()))?;
        }
        let url = format!("{base}/chat/completions");
        let api_key = std::env::var(&config.api_key_env)
            .ok()
            .filter(|key| !key.is_empty());
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(config.timeout))
            // Error statuses come back as responses, so their bodies can be quoted.
            .http_status_as_error(false)
            .build()
            .into();
        Ok(Self {
            config,
            url,
            api_key,
            agent,
            ledger: Ledger::default(),
        })
    }

    /// One chat completion; `seed` is sent as the request's `seed` field and is
    /// part of the cache key. A cached reply costs nothing and sends nothing.
    pub fn complete(
        &mut self,
        messages: &[ChatMessage],
        seed: u64,
    ) -> Result<Completion, LlmError> {
        self.complete_within(messages, seed, self.config.max_tokens)
    }

    /// [`Self::complete`] with a reply of at most `max_tokens` (at most the
    /// configured limit), for a prompt fitted to a small context.
    pub fn complete_within(
        &mut self,
        messages: &[ChatMessage],
        seed: u64,
        max_tokens: u32,
    ) -> Result<Completion, LlmError> {
        let request = Request {
            model: &self.config.model,
            messages,
            temperature: self.config.temperature,
            max_tokens: max_tokens.min(self.config.max_tokens),
            seed,
            stream: false,
        };
        let body = serde_json::to_vec(&request).map_err(|e| LlmError::Request {
            url: self.url.clone(),
            message: format!("the request does not serialise: {e}"),
            attempts: 0,
        })?;
        let cache_file = self
            .config
            .cache_dir
            .as_deref()
            .map(|dir| dir.join(format!("{}.json", sha256_hex(&body))));
        if let Some(hit) = cache_file.as_deref().and_then(|p| read_cache(p, &body)) {
            self.ledger.cache_hits += 1;
            return Ok(hit);
        }

        let mut attempts = 0;
        loop {
            attempts += 1;
            self.ledger.requests += 1;
            match self.attempt(&body) {
                Ok(mut completion) => {
                    completion.attempts = attempts;
                    self.ledger.bill(&completion, &self.config);
                    if let Some(path) = &cache_file {
                        // A reply that was paid for is returned even if it
                        // cannot be cached; the next run just asks again.
                        let _ = write_cache(path, &body, &completion);
                    }
                    return Ok(completion);
                }
                Err(Failure {
                    mut error,
                    retry_after,
                }) => {
                    *error.attempts_mut() = attempts;
                    if !error.is_retryable() || attempts > self.config.max_retries {
                        return Err(error);
                    }
                    thread::sleep(retry_delay(self.config.backoff, attempts, retry_after));
                    self.ledger.retries += 1;
                }
            }
        }
    }

    /// The context window the server reports, if it does: llama.cpp's
    /// `GET /props` (`default_generation_settings.n_ctx`), vLLM's
    /// `GET /v1/models` (`max_model_len`), llama.cpp's `meta.n_ctx_train`.
    #[must_use]
    pub fn server_context(&self) -> Option<u32> {
        let base = self.config.base_url.trim_end_matches('/');
        let root = base.strip_suffix("/v1").unwrap_or(base);
        let get = |url: String| -> Option<Value> {
            let mut request = self.agent.get(&url);
            if let Some(key) = &self.api_key {
                request = request.header("Authorization", format!("Bearer {key}"));
            }
            let mut r = request.call().ok()?;
            (r.status().as_u16() == 200).then_some(())?;
            serde_json::from_slice(&r.body_mut().read_to_vec().ok()?).ok()
        };
        let as_ctx = |v: Option<&Value>| {
            v.and_then(Value::as_u64)
                .and_then(|n| u32::try_from(n).ok())
        };
        if let Some(props) = get(format!("{root}/props"))
            && let Some(n) = as_ctx(props.pointer("/default_generation_settings/n_ctx"))
        {
            return Some(n);
        }
        let models = get(format!("{base}/models"))?;
        as_ctx(models.pointer("/data/0/max_model_len"))
            .or_else(|| as_ctx(models.pointer("/data/0/meta/n_ctx_train")))
    }

    /// What this client has spent so far.
    #[must_use]
    pub fn ledger(&self) -> &Ledger {
        &self.ledger
    }

    /// The configuration it was built with.
    #[must_use]
    pub fn config(&self) -> &LlmConfig {
        &self.config
    }

    /// One HTTP request; errors carry `attempts: 0` for the caller to fill in.
    fn attempt(&self, body: &[u8]) -> Result<Completion, Failure> {
        let mut request = self
            .agent
            .post(&self.url)
            .header("Content-Type", "application/json");
        if let Some(key) = &self.api_key {
            request = request.header("Authorization", format!("Bearer {key}"));
        }
        let mut response = request.send(body).map_err(|e| self.transport_error(e))?;
        let status = response.status().as_u16();
        let retry_after = response
            .headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| parse_retry_after(v, SystemTime::now()));
        let bytes = response
            .body_mut()
            .read_to_vec()
            .map_err(|e| self.body_error(e))?;
        if status != 200 {
            return Err(Failure {
                error: LlmError::Status {
                    status,
                    url: self.url.clone(),
                    body: excerpt(&bytes),
                    attempts: 0,
                },
                retry_after,
            });
        }
        parse_completion(&bytes, &self.url).map_err(|error| Failure {
            error,
            retry_after: None,
        })
    }

    /// Classifies a failure to send the request or to receive the headers.
    fn transport_error(&self, error: ureq::Error) -> Failure {
        let url = self.url.clone();
        let error = match error {
            ureq::Error::Timeout(_) => LlmError::Timeout {
                after: self.config.timeout,
                attempts: 0,
            },
            ureq::Error::Io(_)
            | ureq::Error::Protocol(_)
            | ureq::Error::HostNotFound
            | ureq::Error::ConnectionFailed => LlmError::Connection {
                url,
                message: error.to_string(),
                attempts: 0,
            },
            // Bad URLs and header values, TLS and redirect failures: the same
            // request would fail the same way.
            other => LlmError::Request {
                url,
                message: other.to_string(),
                attempts: 0,
            },
        };
        error.into()
    }

    /// Classifies a failure while reading the body.
    fn body_error(&self, error: ureq::Error) -> Failure {
        let error = match error {
            ureq::Error::Timeout(_) => LlmError::Timeout {
                after: self.config.timeout,
                attempts: 0,
            },
            other => LlmError::Truncated {
                url: self.url.clone(),
                message: other.to_string(),
                attempts: 0,
            },
        };
        error.into()
    }
}

/// The sleep before retrying after attempt `attempt` (1-based) failed: the
/// server's `Retry-After` if it sent one, else `backoff * 2^(attempt-1)`;
/// never more than [`MAX_BACKOFF`].
#[must_use]
pub fn retry_delay(backoff: Duration, attempt: u32, retry_after: Option<Duration>) -> Duration {
    let doubled = || backoff.saturating_mul(2u32.saturating_pow(attempt.saturating_sub(1)));
    retry_after.unwrap_or_else(doubled).min(MAX_BACKOFF)
}

/// A `Retry-After` header's wait, given as seconds or as an HTTP date
/// (a date in the past means no wait); `None` if it is neither.
#[must_use]
pub fn parse_retry_after(value: &str, now: SystemTime) -> Option<Duration> {
    let value = value.trim();
    if let Ok(seconds) = value.parse::<u64>() {
        return Some(Duration::from_secs(seconds));
    }
    let at = httpdate::parse_http_date(value).ok()?;
    Some(at.duration_since(now).unwrap_or(Duration::ZERO))
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The first [`EXCERPT_CHARS`] characters of a body, for error messages.
/// The completion in a chat-completions response body from `url`: what the
/// client keeps of a reply, or why the body is not one.
pub fn parse_completion(bytes: &[u8], url: &str) -> Result<Completion, LlmError> {
    let reply: Value = serde_json::from_slice(bytes).map_err(|e| LlmError::NotJson {
        url: url.to_owned(),
        message: e.to_string(),
        attempts: 0,
    })?;
    let text = reply
        .pointer("/choices/0/message/content")
        .and_then(Value::as_str)
        .ok_or_else(|| LlmError::NoContent {
            body: excerpt(bytes),
            attempts: 0,
        })?;
    let count = |pointer| reply.pointer(pointer).and_then(Value::as_u64).unwrap_or(0);
    Ok(Completion {
        text: text.to_owned(),
        prompt_tokens: count("/usage/prompt_tokens"),
        completion_tokens: count("/usage/completion_tokens"),
        cached: false,
        attempts: 0,
        finish_reason: reply
            .pointer("/choices/0/finish_reason")
            .and_then(Value::as_str)
            .map(str::to_owned),
        cached_prompt_tokens: count("/usage/prompt_cache_hit_tokens")
            .max(count("/usage/prompt_tokens_details/cached_tokens")),
    })
}

fn excerpt(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes)
        .chars()
        .take(EXCERPT_CHARS)
        .collect()
}

/// A cached reply for `request`, or `None` for a miss: no file, an unreadable
/// or corrupt one, or one written for another request.
fn read_cache(path: &Path, request: &[u8]) -> Option<Completion> {
    let entry: CacheEntry = serde_json::from_slice(&fs::read(path).ok()?).ok()?;
    let request: Value = serde_json::from_slice(request).ok()?;
    (entry.request == request).then_some(Completion {
        text: entry.text,
        prompt_tokens: entry.prompt_tokens,
        completion_tokens: entry.completion_tokens,
        cached: true,
        attempts: 0,
        finish_reason: entry.finish_reason,
        cached_prompt_tokens: entry.cached_prompt_tokens,
    })
}

/// Writes a cache file atomically (a unique temporary file, then a rename), so
/// a crash or a concurrent writer never leaves half a file behind.
fn write_cache(path: &Path, request: &[u8], completion: &Completion) -> io::Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let entry = CacheEntry {
        request: serde_json::from_slice(request)?,
        text: completion.text.clone(),
        prompt_tokens: completion.prompt_tokens,
        completion_tokens: completion.completion_tokens,
        finish_reason: completion.finish_reason.clone(),
        cached_prompt_tokens: completion.cached_prompt_tokens,
    };
    let tmp = path.with_extension(format!(
        "tmp-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    fs::write(&tmp, serde_json::to_vec_pretty(&entry)?)?;
    fs::rename(&tmp, path).inspect_err(|_| {
        let _ = fs::remove_file(&tmp);
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excerpts_cut_on_characters() {
        let long = "é".repeat(400);
        assert_eq!(excerpt(long.as_bytes()).chars().count(), EXCERPT_CHARS);
        assert_eq!(excerpt(b"\xff ok"), "\u{fffd} ok");
    }

    #[test]
    fn backoff_doubles_and_is_capped() {
        let base = Duration::from_millis(500);
        let delays: Vec<_> = (1..=4).map(|n| retry_delay(base, n, None)).collect();
        assert_eq!(delays, [500, 1000, 2000, 4000].map(Duration::from_millis));
        assert_eq!(retry_delay(base, 40, None), MAX_BACKOFF);
        assert_eq!(
            retry_delay(base, 3, Some(Duration::from_secs(7))),
            Duration::from_secs(7)
        );
        assert_eq!(
            retry_delay(base, 1, Some(Duration::from_secs(3600))),
            MAX_BACKOFF
        );
    }

    #[test]
    fn retry_after_reads_seconds_and_dates() {
        let now = httpdate::parse_http_date("Wed, 21 Oct 2015 07:28:00 GMT").unwrap();
        assert_eq!(
            parse_retry_after(" 12 ", now),
            Some(Duration::from_secs(12))
        );
        assert_eq!(
            parse_retry_after("Wed, 21 Oct 2015 07:28:30 GMT", now),
            Some(Duration::from_secs(30))
        );
        assert_eq!(
            parse_retry_after("Wed, 21 Oct 2015 07:00:00 GMT", now),
            Some(Duration::ZERO)
        );
        assert_eq!(parse_retry_after("soon", now), None);
        assert_eq!(parse_retry_after("-1", now), None);
    }

    #[test]
    fn context_errors_are_told_from_other_refusals() {
        let status = |status, body: &str| LlmError::Status {
            status,
            url: "http://127.0.0.1:8080/v1/chat/completions".into(),
            body: body.into(),
            attempts: 1,
        };
        // llama.cpp, OpenAI, vLLM.
        for body in [
            r#"{"error":{"code":400,"message":"the request exceeds the available context size, try increasing it","type":"exceed_context_size_error"}}"#,
            r#"{"error":{"message":"This model's maximum context length is 8192 tokens.","type":"invalid_request_error","code":"context_length_exceeded"}}"#,
            r#"{"object":"error","message":"This model's maximum context length is 4096 tokens. However, you requested 5290 tokens.","code":400}"#,
        ] {
            assert!(status(400, body).is_context_exceeded(), "{body}");
        }
        assert!(!status(400, r#"{"error":"unknown model"}"#).is_context_exceeded());
        assert!(!status(500, "maximum context length").is_context_exceeded());
    }
}
