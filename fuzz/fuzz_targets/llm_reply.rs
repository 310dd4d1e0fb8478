//! What a language model's server sends back: the chat-completions body
//! (JSON of any shape, with any token counts, billed into a ledger), the
//! designer's program extraction, the reviewer's verdict lines and the
//! `Retry-After` header.
#![no_main]

use corral_evolve::designer::extract_program;
use corral_evolve::llm::{Ledger, LlmConfig, parse_completion, parse_retry_after};
use corral_evolve::review;
use libfuzzer_sys::fuzz_target;
use std::time::{Duration, SystemTime};

fuzz_target!(|data: &[u8]| {
    if let Ok(c) = parse_completion(data, "http://fuzz.invalid/v1/chat/completions") {
        let mut ledger = Ledger::default();
        ledger.bill(&c, &LlmConfig::deepseek());
        ledger.bill(&c, &LlmConfig::deepseek());
        assert!(ledger.cost_usd >= 0.0);
    }
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(program) = extract_program(text) {
        assert!(program.contains("fn reward"));
    }
    if let Ok((steps, _)) = review::llm::parse(text, "fn reward(s) { #{} }") {
        assert_eq!(steps.len(), 3);
    }
    let now = SystemTime::UNIX_EPOCH + Duration::from_secs(1_800_000_000);
    let _ = parse_retry_after(text, now);
});
