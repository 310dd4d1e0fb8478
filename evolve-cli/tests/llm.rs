//! The LLM client against a real HTTP/1.1 server on loopback, scripted reply
//! by reply, which records every request it receives (`common`).

mod common;

use std::net::TcpListener;
use std::time::{Duration, Instant};

use common::{Reply, Server};
use corral_evolve::llm::{ChatMessage, LlmClient, LlmConfig, LlmError};
use serde_json::json;

/// A configuration for the server at `base_url`: no key, fast retries, no cache.
fn config_for(base_url: &str) -> LlmConfig {
    LlmConfig {
        base_url: base_url.to_owned(),
        model: "test-model".into(),
        api_key_env: "CORRAL_TEST_LLM_KEY_THAT_IS_NEVER_SET".into(),
        temperature: 0.5,
        max_tokens: 256,
        timeout: Duration::from_secs(5),
        max_retries: 2,
        backoff: Duration::from_millis(10),
        cache_dir: None,
        usd_per_million_input: 0.27,
        usd_per_million_output: 1.10,
        usd_per_million_cached_input: 0.07,
        context_tokens: None,
    }
}

fn messages() -> Vec<ChatMessage> {
    vec![
        ChatMessage::system("You write reward programs."),
        ChatMessage::user("Reward capturing the evader."),
    ]
}

/// The error of a request to `server` that may be retried once.
fn error_after_one_retry(server: &Server) -> LlmError {
    let mut config = config_for(&server.base_url);
    config.max_retries = 1;
    let mut client = LlmClient::new(config).unwrap();
    client.complete(&messages(), 7).unwrap_err()
}

#[test]
fn a_good_reply_is_read_billed_and_was_asked_for_properly() {
    let server = Server::start(vec![Reply::ok("reward = -distance", 1000, 500)]);
    let mut config = config_for(&server.base_url);
    config.base_url.push('/');
    // A variable every test run has, so no test has to set one.
    config.api_key_env = "PATH".into();
    let mut client = LlmClient::new(config).unwrap();

    let reply = client.complete(&messages(), 42).unwrap();
    assert_eq!(reply.text, "reward = -distance");
    assert_eq!((reply.prompt_tokens, reply.completion_tokens), (1000, 500));
    assert!(!reply.cached);
    assert_eq!(reply.attempts, 1);
    assert_eq!(reply.finish_reason.as_deref(), Some("stop"));

    let ledger = client.ledger();
    assert_eq!(
        (ledger.requests, ledger.retries, ledger.cache_hits),
        (1, 0, 0)
    );
    assert_eq!(
        (ledger.prompt_tokens, ledger.completion_tokens),
        (1000, 500)
    );
    let cost = (1000.0 * 0.27 + 500.0 * 1.10) / 1e6;
    assert!(
        (ledger.cost_usd - cost).abs() < 1e-12,
        "{}",
        ledger.cost_usd
    );

    let seen = server.seen();
    assert_eq!(seen.len(), 1);
    assert_eq!(seen[0].path, "/v1/chat/completions");
    let body = &seen[0].body;
    assert_eq!(body["model"], "test-model");
    assert_eq!(body["seed"], 42);
    assert_eq!(body["temperature"], 0.5);
    assert_eq!(body["max_tokens"], 256);
    assert_eq!(body["stream"], false);
    assert_eq!(body["messages"], serde_json::to_value(messages()).unwrap());
    let path = std::env::var("PATH").unwrap();
    assert_eq!(
        seen[0].headers.get("authorization"),
        Some(&format!("Bearer {path}"))
    );
}

#[test]
fn no_key_variable_means_no_authorization_header_and_missing_usage_counts_zero() {
    let body = json!({"choices": [{"message": {"role": "assistant", "content": "ok"}}]});
    let server = Server::start(vec![Reply::status(200, body.to_string())]);
    let mut client = LlmClient::new(config_for(&server.base_url)).unwrap();
    let reply = client.complete(&messages(), 1).unwrap();
    assert_eq!(reply.text, "ok");
    assert_eq!((reply.prompt_tokens, reply.completion_tokens), (0, 0));
    assert_eq!(client.ledger().cost_usd, 0.0);
    let seen = server.seen();
    assert_eq!(seen.len(), 1);
    assert!(!seen[0].headers.contains_key("authorization"));
}

#[test]
fn a_server_error_is_retried() {
    let server = Server::start(vec![
        Reply::status(500, "{\"error\": \"overloaded\"}"),
        Reply::ok("second time lucky", 10, 5),
    ]);
    let mut client = LlmClient::new(config_for(&server.base_url)).unwrap();
    let reply = client.complete(&messages(), 7).unwrap();
    assert_eq!(reply.text, "second time lucky");
    assert_eq!(reply.attempts, 2);
    assert_eq!(client.ledger().retries, 1);
    assert_eq!(client.ledger().requests, 2);
    assert_eq!(server.seen().len(), 2);
}

#[test]
fn too_many_requests_waits_as_long_as_retry_after_says() {
    let server = Server::start(vec![
        Reply::status(429, "{\"error\": \"slow down\"}").header("Retry-After", "1"),
        Reply::ok("patience", 1, 1),
    ]);
    let mut client = LlmClient::new(config_for(&server.base_url)).unwrap();
    let started = Instant::now();
    let reply = client.complete(&messages(), 7).unwrap();
    let waited = started.elapsed();
    assert_eq!(reply.text, "patience");
    assert_eq!(reply.attempts, 2);
    // The backoff alone would be 10 ms.
    assert!(waited >= Duration::from_millis(950), "waited {waited:?}");
}

#[test]
fn a_slow_server_times_out_each_attempt() {
    // A minute late: a client that waited for it instead of timing out
    // would take twice that, far beyond the bound below however loaded the
    // machine is.
    let slow = Reply::ok("too late", 1, 1).delayed(Duration::from_secs(60));
    let server = Server::start(vec![slow.clone(), slow]);
    let mut config = config_for(&server.base_url);
    config.timeout = Duration::from_millis(300);
    config.max_retries = 1;
    let mut client = LlmClient::new(config).unwrap();
    let started = Instant::now();
    let error = client.complete(&messages(), 7).unwrap_err();
    assert!(started.elapsed() < Duration::from_secs(30));
    assert!(
        matches!(error, LlmError::Timeout { attempts: 2, .. }),
        "{error:?}"
    );
    assert_eq!(error.to_string(), "timed out after 0.3 s (2 attempts)");
    assert_eq!(server.seen().len(), 2);
    assert_eq!(client.ledger().retries, 1);
}

#[test]
fn a_reply_that_is_not_json_is_retried_then_reported() {
    let server = Server::start(vec![
        Reply::status(200, "{\"choices\": ["),
        Reply::status(200, "{\"choices\": ["),
    ]);
    let error = error_after_one_retry(&server);
    assert!(
        matches!(error, LlmError::NotJson { attempts: 2, .. }),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(message.contains("is not JSON: EOF"), "{message}");
    assert!(message.ends_with("(2 attempts)"), "{message}");
    assert_eq!(server.seen().len(), 2);
}

#[test]
fn a_truncated_body_is_retried() {
    let truncated = Reply::ok("cut", 1, 1).truncated(100);
    let server = Server::start(vec![truncated.clone(), Reply::ok("whole", 1, 1)]);
    let mut client = LlmClient::new(config_for(&server.base_url)).unwrap();
    let reply = client.complete(&messages(), 7).unwrap();
    assert_eq!(reply.text, "whole");
    assert_eq!(reply.attempts, 2);

    let server = Server::start(vec![truncated.clone(), truncated]);
    let error = error_after_one_retry(&server);
    assert!(
        matches!(error, LlmError::Truncated { attempts: 2, .. }),
        "{error:?}"
    );
    assert!(
        error.to_string().contains("ended early (truncated)"),
        "{error}"
    );
    assert_eq!(server.seen().len(), 2);
}

#[test]
fn a_reply_of_the_wrong_shape_is_not_retried() {
    let body = "{\"object\": \"error\", \"message\": \"model busy\"}";
    let server = Server::start(vec![
        Reply::status(200, body),
        Reply::ok("never asked for", 1, 1),
    ]);
    let mut client = LlmClient::new(config_for(&server.base_url)).unwrap();
    let error = client.complete(&messages(), 7).unwrap_err();
    assert!(
        matches!(error, LlmError::NoContent { attempts: 1, .. }),
        "{error:?}"
    );
    assert!(!error.is_retryable());
    assert_eq!(
        error.to_string(),
        format!("the reply has no choices[0].message.content: {body} (1 attempt)")
    );
    assert_eq!(server.seen().len(), 1);

    // A null content (as some servers send alongside tool calls) is no text either.
    let body = json!({"choices": [{"message": {"role": "assistant", "content": null}}]});
    let server = Server::start(vec![Reply::status(200, body.to_string())]);
    let mut client = LlmClient::new(config_for(&server.base_url)).unwrap();
    let error = client.complete(&messages(), 7).unwrap_err();
    assert!(matches!(error, LlmError::NoContent { .. }), "{error:?}");
}

#[test]
fn unauthorized_is_not_retried_and_quotes_the_body() {
    let body = format!(
        "{{\"error\": {{\"message\": \"Authentication Fails, your api key is invalid\", \"pad\": \"{}\"}}}}",
        "x".repeat(500)
    );
    let server = Server::start(vec![
        Reply::status(401, body.clone()),
        Reply::ok("no", 1, 1),
    ]);
    let mut client = LlmClient::new(config_for(&server.base_url)).unwrap();
    let error = client.complete(&messages(), 7).unwrap_err();
    let LlmError::Status {
        status,
        url,
        body: excerpt,
        attempts,
    } = &error
    else {
        panic!("{error:?}");
    };
    assert_eq!((*status, *attempts), (401, 1));
    assert_eq!(url, &format!("{}/chat/completions", server.base_url));
    assert_eq!(excerpt, &body[..300]);
    let message = error.to_string();
    assert!(
        message.starts_with(&format!("HTTP 401 from {url}: {{\"error\"")),
        "{message}"
    );
    assert!(message.contains("your api key is invalid"), "{message}");
    assert_eq!(server.seen().len(), 1);
    assert_eq!(client.ledger().retries, 0);
}

#[test]
fn a_refused_connection_is_retried_then_reported() {
    // Bind then drop, so the port is (almost surely) closed.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let config = LlmConfig {
        base_url: format!("http://127.0.0.1:{port}"),
        max_retries: 1,
        ..config_for("")
    };
    let mut client = LlmClient::new(config).unwrap();
    let error = client.complete(&messages(), 7).unwrap_err();
    assert!(
        matches!(error, LlmError::Connection { attempts: 2, .. }),
        "{error:?}"
    );
    assert!(
        error
            .to_string()
            .starts_with("connection to http://127.0.0.1:")
    );
}

#[test]
fn the_cache_answers_repeats_and_survives_corruption() {
    let server = Server::start(vec![
        Reply::ok("first", 100, 50),
        Reply::ok("other seed", 100, 50),
        Reply::ok("after corruption", 100, 50),
    ]);
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("llm-cache");
    let mut config = config_for(&server.base_url);
    config.cache_dir = Some(cache.clone());
    let mut client = LlmClient::new(config.clone()).unwrap();

    let first = client.complete(&messages(), 1).unwrap();
    assert!(!first.cached);
    let again = client.complete(&messages(), 1).unwrap();
    assert!(again.cached);
    assert_eq!(again.attempts, 0);
    assert_eq!(again.text, "first");
    assert_eq!(server.seen().len(), 1);
    let ledger = client.ledger().clone();
    assert_eq!((ledger.cache_hits, ledger.requests), (1, 1));
    // The hit was free.
    assert_eq!(ledger.prompt_tokens, 100);

    let other = client.complete(&messages(), 2).unwrap();
    assert_eq!(other.text, "other seed");
    assert!(!other.cached);
    assert_eq!(server.seen().len(), 2);

    // A fresh client (a later run) reads the same files.
    let mut later = LlmClient::new(config).unwrap();
    assert!(later.complete(&messages(), 2).unwrap().cached);

    let files: Vec<_> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .collect();
    assert_eq!(files.len(), 2, "{files:?}");
    assert!(files.iter().all(|p| p.extension().unwrap() == "json"));
    for file in &files {
        std::fs::write(file, "{\"text\": \"half a fi").unwrap();
    }
    let healed = later.complete(&messages(), 1).unwrap();
    assert_eq!(healed.text, "after corruption");
    assert!(!healed.cached);
    assert_eq!(server.seen().len(), 3);
    // The miss rewrote the file, so the next call is a hit again.
    assert!(later.complete(&messages(), 1).unwrap().cached);
}

#[test]
fn a_bad_base_url_is_refused_up_front() {
    let config = LlmConfig {
        base_url: "api.deepseek.com".into(),
        ..LlmConfig::deepseek()
    };
    let error = LlmClient::new(config).unwrap_err();
    assert!(
        error.to_string().contains("\"api.deepseek.com\""),
        "{error}"
    );
}
