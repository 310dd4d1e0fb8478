//! `corral evolve --designer llm`, the real binary against the scripted
//! server of `common`: replies without a usable program are sent back for
//! repair quoting their error verbatim, an endpoint's faults are retried or
//! lose one candidate but not the run, the ledger counts what was spent, and
//! `--resume` asks nothing twice.
//!
//! Training is shrunk (2000 transitions, 20 trials) so that a run takes a
//! few seconds; the waits the client's retry policy imposes are part of it.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use common::{Reply, Seen, Server};
use corral_evolve::designer::extract_program;
use corral_evolve::prompts::{Templates, fill};
use corral_trainer::reward::program::{CheckedProgram, Limits, Program, sample_states};
use corral_trainer::scenario_file;
use serde_json::{Value, json};

/// The key variable the runs are told to read; never set, so no
/// `Authorization` header is sent.
const KEY_ENV: &str = "CORRAL_TEST_EVOLVE_KEY_THAT_IS_NEVER_SET";

/// What the endpoint is asked to be.
const MODEL: &str = "scripted-model";

/// Prose about a design, but no program.
const PROSE: &str = "I would pay each pursuer for closing the distance to the evader \
                     and add a bonus for the capture.";

/// A program with a syntax error on its second line.
const NOT_COMPILING: &str = "```rhai\n// Closing, with a typo.\n\
                             fn reward(s) { #{ distance: s.closings(0) +, } }\n```";

/// A program that never returns: the sandbox's operation limit stops it.
const ENDLESS: &str =
    "Here it is.\n```rhai\n// Think it over, forever.\nfn reward(s) { loop {} }\n```";

/// A program within every per-call limit that is still far too slow to
/// train with: a 9,000-iteration loop at each call.
const SLOW: &str = "```rhai\n// Average the closing over many made-up samples.\n\
                    fn reward(s) { let t = 0.0; for k in 0..9000 { t += k; } \
                    #{ distance: s.closings(0) } }\n```";

/// A program that compiles but returns a number, not a map.
const NOT_A_MAP: &str = "```rhai\n// One number for everything.\nfn reward(s) { 1.0 }\n```";

/// The good program, as the designer writes it (prose around a fenced block).
const GOOD: &str = "The design: close in, capture, hurry.\n\n```rhai\n\
                    // Each pursuer is paid for the distance it cut to the evader this step.\n\
                    // A capture is worth far more than any single step of closing.\n\
                    // A small time penalty makes capturing sooner better.\n\
                    fn reward(s) { #{ distance: s.closings(0), capture: 50.0 * s.captures_now, time: -0.1 } }\n\
                    ```\n\nThis should train quickly.";

/// Another good program, for the second candidate.
const GOOD_TOO: &str = "```rhai\n// Closing alone, weighted up, plus a capture bonus.\n\
                        fn reward(s) { #{ distance: 5.0 * s.closings(0), capture: 10.0 * s.captures_now } }\n```";

/// Token usage of the scripted good replies (prompt, completion).
const GOOD_USAGE: (u64, u64) = (1200, 120);
const GOOD_TOO_USAGE: (u64, u64) = (950, 80);

#[test]
fn a_program_over_the_cost_budget_is_repaired_with_the_reason() {
    let (p, c) = GOOD_USAGE;
    let server = Server::start(vec![
        Reply::ok(SLOW, 1000, 40),
        Reply::ok(GOOD, p, c),
        Reply::ok(GOOD_TOO, GOOD_TOO_USAGE.0, GOOD_TOO_USAGE.1),
    ]);
    let tmp = tempfile::tempdir().unwrap();
    evolve(&server, tmp.path(), &config_toml(5.0, 0), &["--no-rag"]);
    let cand0 = tmp.path().join("run/iter-00/cand-0");
    // Within the per-call limits, over the budget: the reason is a count of
    // operations, the same on any machine, and goes back to the designer.
    let slow = check_error(SLOW);
    assert!(slow.contains("too slow"), "{slow}");
    assert!(
        slow.contains("over the budget of 3000 (1000 per pursuer)"),
        "{slow}"
    );
    let repair = prompt(&cand0, 1);
    assert_eq!(repair[2], assistant(SLOW));
    // The run checks on more states than `check_error`; the cost per call
    // is the same at every state of this program.
    let quoted = repair[3]["content"].as_str().unwrap();
    let cost = slow.split(" on average").next().unwrap();
    assert!(
        quoted.contains(cost) && quoted.contains("(1000 per pursuer)"),
        "{quoted}"
    );
    assert_eq!(read_json(&cand0.join("reply-1.json"))["text"], GOOD);
}

/// Evolve settings with training shrunk so that a candidate trains in about
/// a second.
fn config_toml(timeout_s: f64, max_retries: u32) -> String {
    format!(
        "max_repairs = 3\n\
         [llm]\nmodel = \"{MODEL}\"\ntimeout_s = {timeout_s:?}\nmax_retries = {max_retries}\n\
         [train]\ninit = \"scratch\"\nbase = \"greedy\"\nenv_steps = 2000\n[train.mappo]\nenvs = 8\n"
    )
}

/// A fresh run in `dir/run` against `server`, with generation 0 only and two
/// candidates; `extra` flags are appended.
fn evolve(server: &Server, dir: &Path, config: &str, extra: &[&str]) -> Output {
    let cfg = dir.join("evolve.toml");
    std::fs::write(&cfg, config).unwrap();
    corral(
        Command::new(env!("CARGO_BIN_EXE_corral"))
            .args(["evolve", "--designer", "llm", "--llm-url", &server.base_url])
            .args(["--llm-key-env", KEY_ENV])
            .args(["--generations", "1", "--candidates", "2", "--trials", "20"])
            .args(["--workers", "1", "--seed", "3"])
            .arg("--out")
            .arg(dir.join("run"))
            .arg("--config")
            .arg(&cfg)
            .args(extra),
    )
}

/// `corral evolve --resume dir --json`.
fn resume(dir: &Path) -> Output {
    corral(
        Command::new(env!("CARGO_BIN_EXE_corral"))
            .args(["evolve", "--json", "--resume"])
            .arg(dir),
    )
}

/// Runs `command` without a key or an endpoint from the environment and
/// checks that it succeeds.
fn corral(command: &mut Command) -> Output {
    common::bin::succeeds(command.env_remove(KEY_ENV).env_remove("CORRAL_LLM_URL"))
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The recorded chat messages of a candidate's request `attempt`.
fn prompt(cand: &Path, attempt: usize) -> Value {
    read_json(&cand.join(format!("prompt-{attempt}.json")))["messages"].clone()
}

/// The repair turn the run must send after `reply` failed with `error`.
fn repair_turn(error: &str, reply: &str) -> Value {
    let text = fill(
        &Templates::default().repair,
        &[("error", error), ("reply", reply)],
    )
    .unwrap();
    json!({"role": "user", "content": text.trim()})
}

fn assistant(text: &str) -> Value {
    json!({"role": "assistant", "content": text})
}

/// The contract check's error for `reply`'s program on the game's states
/// (every scripted failure fails on the first state, whatever the seed).
fn check_error(reply: &str) -> String {
    let code = extract_program(reply).unwrap();
    Program::compile(&code, Limits::default()).expect("the program compiles");
    let sc = scenario_file::load("3v1", None).unwrap().scenario;
    let states = sample_states(&sc, 1, 0).unwrap();
    match CheckedProgram::check(&code, Limits::default(), &states) {
        Ok(_) => panic!("the program passes its checks"),
        Err(e) => e.to_string(),
    }
}

/// One line per request, for failure messages: its seed, and the start
/// of its last message.
fn digest(seen: &[Seen]) -> Vec<String> {
    seen.iter()
        .map(|s| {
            let messages = s.body["messages"].as_array().map_or(&[][..], |m| &m[..]);
            let last = messages
                .last()
                .and_then(|m| m["content"].as_str())
                .unwrap_or("");
            let start: String = last.chars().take(60).collect();
            format!(
                "seed {} with {} messages, the last {start:?}",
                s.body["seed"],
                messages.len()
            )
        })
        .collect()
}

/// Checks what every request has in common: the endpoint, no key, the
/// configured model and sampling, and the messages the run recorded.
fn assert_well_formed(seen: &[Seen]) {
    for s in seen {
        assert_eq!(s.path, "/v1/chat/completions");
        assert!(!s.headers.contains_key("authorization"), "{:?}", s.headers);
        assert_eq!(s.body["model"], MODEL);
        assert_eq!(s.body["stream"], false);
        assert_eq!(s.body["messages"][0]["role"], "system");
        assert_eq!(s.body["messages"][1]["role"], "user");
    }
}

/// The requests `server` saw, which must be `n`, each well formed.
fn requests(server: &Server, n: usize) -> Vec<Seen> {
    let seen = server.seen();
    assert_eq!(seen.len(), n, "{:#?}", digest(&seen));
    assert_well_formed(&seen);
    seen
}

/// The folders of generation 0's two candidates in `run`.
fn candidates(run: &Path) -> [PathBuf; 2] {
    ["cand-0", "cand-1"].map(|c| run.join("iter-00").join(c))
}

fn assert_ledger(outcome: &Value, requests: u64, retries: u64, tokens: (u64, u64)) {
    let l = &outcome["ledger"];
    assert_eq!(l["requests"], requests, "{l}");
    assert_eq!(l["retries"], retries, "{l}");
    assert_eq!(l["cache_hits"], 0, "{l}");
    assert_eq!(
        (l["prompt_tokens"].as_u64(), l["completion_tokens"].as_u64()),
        (Some(tokens.0), Some(tokens.1)),
        "{l}"
    );
    // DeepSeek's list prices, the defaults.
    let cost = (tokens.0 as f64 * 0.27 + tokens.1 as f64 * 1.10) / 1e6;
    let billed = l["cost_usd"].as_f64().unwrap();
    assert!((billed - cost).abs() < 1e-12, "{billed} against {cost}");
}

#[test]
fn repairs_quote_each_error_and_faults_are_retried_until_a_program_comes() {
    let (p, c) = GOOD_USAGE;
    let server = Server::start(vec![
        // Candidate 0: three unusable replies, then the good one.
        Reply::ok(PROSE, 900, 20),
        Reply::ok(NOT_COMPILING, 1000, 40),
        Reply::ok(ENDLESS, 1100, 15),
        Reply::ok(GOOD, p, c),
        // Candidate 1: three faults within one call (max_retries = 3), then a
        // program. Not JSON: the 2 s backoff of the first retry; a 500 asking
        // for no wait; a 429 asking for a second.
        Reply::status(200, "{\"choices\": [{\"message\": {\"content\": \"cut"),
        Reply::status(500, "{\"error\": \"overloaded\"}").header("Retry-After", "0"),
        Reply::status(429, "{\"error\": \"slow down\"}").header("Retry-After", "1"),
        Reply::ok(GOOD_TOO, GOOD_TOO_USAGE.0, GOOD_TOO_USAGE.1),
    ]);
    let tmp = tempfile::tempdir().unwrap();
    let started = Instant::now();
    // With retrieval (the default).
    let out = evolve(&server, tmp.path(), &config_toml(5.0, 3), &[]);
    let took = started.elapsed();
    let run = tmp.path().join("run");
    let [cand0, cand1] = candidates(&run);

    // Every reply was recorded, and every request the run made was sent as
    // recorded, in order.
    let seen = requests(&server, 8);
    for attempt in 0..4 {
        let reply = read_json(&cand0.join(format!("reply-{attempt}.json")));
        let scripted = [PROSE, NOT_COMPILING, ENDLESS, GOOD][attempt];
        assert_eq!(reply["text"], scripted);
        assert_eq!(reply["cached"], false);
        assert_eq!(seen[attempt].body["messages"], prompt(&cand0, attempt));
    }
    assert!(!cand0.join("reply-4.json").exists());
    assert!(read_json(&cand1.join("reply-0.json"))["text"] == GOOD_TOO);
    assert!(!cand1.join("prompt-1.json").exists());

    // The first request has the task and the retrieved knowledge, in the
    // system message that opens every request of the run.
    let knowledge = read_json(&run.join("knowledge.json"));
    let chunks = knowledge["chunks"].as_array().unwrap();
    assert!(!chunks.is_empty(), "{knowledge}");
    let first = prompt(&cand0, 0);
    assert_eq!(first.as_array().unwrap().len(), 2);
    assert_eq!(first[0], prompt(&cand1, 0)[0]);
    let task = first[0]["content"].as_str().unwrap();
    assert!(
        task.contains("3 pursuers against 1 greedy evader"),
        "{task}"
    );
    for chunk in chunks {
        let id = chunk["id"].as_str().unwrap();
        assert!(
            task.contains(&format!("[{id}]")),
            "{id} is not in the prompt"
        );
    }

    // Each repair shows the failed reply as the assistant's turn and quotes
    // its error verbatim.
    let no_block = extract_program(PROSE).unwrap_err();
    assert!(no_block.contains("no code block"), "{no_block}");
    let compile = Program::compile(&extract_program(NOT_COMPILING).unwrap(), Limits::default())
        .err()
        .expect("the typo compiles")
        .to_string();
    assert!(compile.starts_with("line 2, column "), "{compile}");
    let endless = check_error(ENDLESS);
    assert!(endless.contains("too many operations"), "{endless}");
    // On a machine busy enough, the wall-time limit can trip first.
    let out_of_time = endless.replace(
        "ran too many operations (an endless loop?)",
        "ran out of time",
    );
    for (attempt, failed, errors) in [
        (1, PROSE, vec![no_block]),
        (2, NOT_COMPILING, vec![compile]),
        (3, ENDLESS, vec![endless, out_of_time]),
    ] {
        let messages = prompt(&cand0, attempt);
        let messages = messages.as_array().unwrap();
        assert_eq!(messages.len(), 4, "repair {attempt}");
        assert_eq!(messages[..2], first.as_array().unwrap()[..]);
        assert_eq!(messages[2], assistant(failed));
        assert!(
            errors.iter().any(|e| messages[3] == repair_turn(e, failed)),
            "repair {attempt} quotes none of {errors:?}: {}",
            messages[3]
        );
    }

    // Candidate 1's one call: its recorded prompt, sent four times; the
    // faults cost at least the backoff (2 s) and the Retry-After (1 s).
    for s in &seen[5..8] {
        assert_eq!(s.body, seen[4].body);
    }
    assert_eq!(seen[4].body["messages"], prompt(&cand1, 0));
    // Every request has its own seed, so that the cache cannot answer one
    // candidate with another's reply to the same prompt.
    let seeds: Vec<&Value> = seen[..5].iter().map(|s| &s.body["seed"]).collect();
    for (i, a) in seeds.iter().enumerate() {
        assert!(seeds[i + 1..].iter().all(|b| b != a), "{seeds:?}");
    }
    assert!(took >= Duration::from_secs(3), "took {took:?}");

    // Both trained; the winner's program is final.
    for (cand, attempts, reply) in [(&cand0, 4, GOOD), (&cand1, 1, GOOD_TOO)] {
        let result = read_json(&cand.join("result.json"));
        assert_eq!(result["status"], "trained", "{result}");
        assert_eq!(result["attempts"], attempts);
        assert_eq!(result["error"], Value::Null);
        assert_eq!(result["eval"]["trials"], 20);
        assert_eq!(
            read(&cand.join("program.rhai")),
            extract_program(reply).unwrap()
        );
        assert!(cand.join("train/actor.crla").is_file());
    }
    let outcome = read_json(&run.join("outcome.json"));
    let best = outcome["best"].as_str().unwrap();
    assert!(
        best == "iter-00/cand-0" || best == "iter-00/cand-1",
        "{best}"
    );
    assert_eq!(
        read(&run.join("final/reward.rhai")),
        read(&run.join(best).join("program.rhai"))
    );
    assert_eq!(
        std::fs::read(run.join("final/actor.crla")).unwrap(),
        std::fs::read(run.join(best).join("train/actor.crla")).unwrap()
    );

    // Eight requests, three of them retries; every reply with usage billed,
    // the unusable ones too.
    let tokens = (
        900 + 1000 + 1100 + p + GOOD_TOO_USAGE.0,
        20 + 40 + 15 + c + GOOD_TOO_USAGE.1,
    );
    assert_ledger(&outcome, 8, 3, tokens);
    let line = format!(
        "designer: 8 requests, 0 from cache, {} prompt + {} completion tokens",
        tokens.0, tokens.1
    );
    assert!(read(&run.join("summary.md")).contains(&line));
    assert!(String::from_utf8_lossy(&out.stdout).contains(&line));
}

#[test]
fn an_endpoint_that_keeps_failing_loses_its_candidate_not_the_run() {
    let (p, c) = GOOD_USAGE;
    let server = Server::start(vec![
        // Candidate 0: a program of the wrong shape, repaired.
        Reply::ok(NOT_A_MAP, 800, 10),
        Reply::ok(GOOD, p, c),
        // Candidate 1: a body cut short, then (after the 2 s backoff) a reply
        // slower than the 1 s timeout; max_retries = 1 allows no more.
        Reply::ok(GOOD_TOO, 1, 1).truncated(100),
        Reply::ok(GOOD_TOO, 1, 1).delayed(Duration::from_secs(4)),
    ]);
    let tmp = tempfile::tempdir().unwrap();
    let started = Instant::now();
    evolve(&server, tmp.path(), &config_toml(1.0, 1), &["--no-rag"]);
    let took = started.elapsed();
    let run = tmp.path().join("run");
    let [cand0, cand1] = candidates(&run);
    let seen = requests(&server, 4);
    assert_eq!(seen[3].body, seen[2].body);
    assert!(took >= Duration::from_secs(3), "took {took:?}");

    // No retrieval: the prompt says so.
    let knowledge = read_json(&run.join("knowledge.json"));
    assert_eq!(knowledge["retrieval"], "off (--no-rag)");
    assert_eq!(knowledge["chunks"], json!([]));
    let first = prompt(&cand0, 0);
    assert!(
        first[0]["content"]
            .as_str()
            .unwrap()
            .contains("(no knowledge retrieved)")
    );

    // Candidate 0's repair quotes the contract's complaint.
    let wrong_shape = check_error(NOT_A_MAP);
    assert!(wrong_shape.contains("must return a map"), "{wrong_shape}");
    let repair = prompt(&cand0, 1);
    assert_eq!(repair[2], assistant(NOT_A_MAP));
    assert_eq!(repair[3], repair_turn(&wrong_shape, NOT_A_MAP));
    assert_eq!(seen[1].body["messages"], repair);
    let result = read_json(&cand0.join("result.json"));
    assert_eq!(
        (&result["status"], &result["attempts"]),
        (&json!("trained"), &json!(2))
    );

    // Candidate 1 went unanswered, with the last fault as its error; it has
    // no result.json, so a resume asks again.
    let result = read_json(&cand1.join("designer-error.json"));
    assert_eq!(result["status"], "unanswered", "{result}");
    assert_eq!(result["error"], "timed out after 1 s (2 attempts)");
    assert_eq!(result["attempts"], 0);
    assert_eq!(result["eval"], Value::Null);
    assert!(cand1.join("prompt-0.json").is_file());
    for missing in ["result.json", "reply-0.json", "program.rhai", "train"] {
        assert!(!cand1.join(missing).exists(), "{missing}");
    }

    // The run finished with candidate 0.
    let outcome = read_json(&run.join("outcome.json"));
    assert_eq!(outcome["best"], "iter-00/cand-0");
    assert_eq!(outcome["generations"][0]["best"], "iter-00/cand-0");
    assert_eq!(
        read(&run.join("final/reward.rhai")),
        extract_program(GOOD).unwrap()
    );
    assert_eq!(
        std::fs::read(run.join("final/actor.crla")).unwrap(),
        std::fs::read(cand0.join("train/actor.crla")).unwrap()
    );
    assert!(read(&run.join("summary.md")).contains("| iter-00/cand-1 | unanswered |"));
    // Only the two whole replies were billed.
    assert_ledger(&outcome, 4, 1, (800 + p, 10 + c));
}

/// An outcome without what changes from one process to the next: the
/// ledger and the seconds spent training.
fn settled(outcome: &Value) -> Value {
    let mut o = outcome.clone();
    o.as_object_mut().unwrap().remove("ledger");
    for g in o["generations"].as_array_mut().unwrap() {
        for c in g["candidates"].as_array_mut().unwrap() {
            c.as_object_mut().unwrap().remove("train_seconds");
        }
    }
    o
}

#[test]
fn resuming_asks_nothing_twice() {
    let server = Server::start(vec![
        Reply::ok(GOOD, GOOD_USAGE.0, GOOD_USAGE.1),
        Reply::ok(GOOD_TOO, GOOD_TOO_USAGE.0, GOOD_TOO_USAGE.1),
    ]);
    let tmp = tempfile::tempdir().unwrap();
    let out = evolve(
        &server,
        tmp.path(),
        &config_toml(5.0, 1),
        &["--no-rag", "--json"],
    );
    let run = tmp.path().join("run");
    let outcome = read_json(&run.join("outcome.json"));
    let printed: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(printed, outcome);
    assert_eq!(server.seen().len(), 2);
    assert_eq!(outcome["ledger"]["requests"], 2);

    // A finished run resumed: nothing asked, nothing trained, the same outcome.
    let out = resume(&run);
    let again: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(server.seen().len(), 2);
    assert_eq!(again, read_json(&run.join("outcome.json")));
    assert_eq!(settled(&again), settled(&outcome));
    assert_eq!(again["generations"], outcome["generations"]);

    // Both candidates redone: candidate 0's reply is gone from the run and
    // comes from the LLM cache, candidate 1's is reread; trained again from
    // the same seeds, they come to the same results.
    let [cand0, cand1] = candidates(&run);
    for file in [
        cand0.join("result.json"),
        cand0.join("reply-0.json"),
        cand1.join("result.json"),
    ] {
        std::fs::remove_file(file).unwrap();
    }
    let out = resume(&run);
    let redone: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(server.seen().len(), 2, "{:#?}", digest(&server.seen()));
    let reply = read_json(&cand0.join("reply-0.json"));
    assert_eq!(
        (&reply["text"], &reply["cached"]),
        (&json!(GOOD), &json!(true))
    );
    assert_eq!(settled(&redone), settled(&outcome));
    assert_eq!(
        read(&run.join("final/reward.rhai")),
        read(
            &run.join(outcome["best"].as_str().unwrap())
                .join("program.rhai")
        )
    );
}

/// llama.cpp's answer to a prompt longer than its context.
fn context_exceeded() -> Reply {
    Reply::status(
        400,
        r#"{"error":{"code":400,"message":"the request exceeds the available context size, try increasing it","type":"exceed_context_size_error","n_prompt_tokens":5290,"n_ctx":4096}}"#,
    )
}

fn chars(messages: &Value) -> usize {
    messages
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["content"].as_str().unwrap().len())
        .sum()
}

#[test]
fn a_prompt_the_server_finds_too_long_is_cut_once_then_the_candidate_is_invalid() {
    let server = Server::start(vec![
        context_exceeded(),
        Reply::ok(GOOD, GOOD_USAGE.0, GOOD_USAGE.1),
        context_exceeded(),
        context_exceeded(),
    ]);
    let tmp = tempfile::tempdir().unwrap();
    let out = evolve(
        &server,
        tmp.path(),
        &config_toml(5.0, 3),
        &["--llm-context", "8192", "--json"],
    );
    let run = tmp.path().join("run");
    let seen = server.seen();
    // Refused requests are not retried by the client: one more each, cut.
    assert_eq!(seen.len(), 4, "{:#?}", digest(&seen));
    let (full, cut) = (&seen[0].body["messages"], &seen[1].body["messages"]);
    assert!(
        chars(cut) < chars(full),
        "{} >= {}",
        chars(cut),
        chars(full)
    );
    assert_eq!(seen[1].body["max_tokens"], 2048);
    let cand0 = run.join("iter-00/cand-0");
    let recorded = read_json(&cand0.join("prompt-0.json"));
    assert_eq!(&recorded["messages"], cut);
    assert!(
        recorded["trimmed"][0]
            .as_str()
            .unwrap()
            .starts_with("knowledge chunk"),
        "{recorded}"
    );
    assert_eq!(read_json(&cand0.join("result.json"))["status"], "trained");
    let failed = read_json(&run.join("iter-00/cand-1/result.json"));
    assert_eq!(failed["status"], "invalid", "{failed}");
    let why = failed["error"].as_str().unwrap();
    assert!(
        why.contains("longer than its context") && why.contains("exceed_context_size_error"),
        "{why}"
    );
    // The context used is recorded, so a resume renders the same prompts.
    let m = read_json(&run.join("manifest.json"));
    assert_eq!(m["config"]["llm"]["context_tokens"], 8192);
    let outcome: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(outcome["best"], "iter-00/cand-0");
}

#[test]
fn prompt_tokens_from_the_servers_cache_are_counted_and_billed_at_the_cached_rate() {
    // DeepSeek reports cache hits in `usage.prompt_cache_hit_tokens`, OpenAI
    // in `usage.prompt_tokens_details.cached_tokens`.
    let with_usage = |text: &str, usage: Value| {
        let body = json!({
            "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}],
            "usage": usage,
        });
        Reply::status(200, body.to_string())
    };
    let server = Server::start(vec![
        with_usage(
            GOOD,
            json!({"prompt_tokens": 1200, "completion_tokens": 120, "prompt_cache_hit_tokens": 0}),
        ),
        with_usage(
            GOOD_TOO,
            json!({"prompt_tokens": 1300, "completion_tokens": 80, "prompt_tokens_details": {"cached_tokens": 1024}}),
        ),
    ]);
    let tmp = tempfile::tempdir().unwrap();
    let out = evolve(&server, tmp.path(), &config_toml(5.0, 0), &["--json"]);
    let outcome: Value = serde_json::from_slice(&out.stdout).unwrap();
    let l = &outcome["ledger"];
    assert_eq!(l["prompt_tokens"], 2500, "{l}");
    assert_eq!(l["cached_prompt_tokens"], 1024, "{l}");
    let cost = ((2500.0 - 1024.0) * 0.27 + 1024.0 * 0.07 + 200.0 * 1.10) / 1e6;
    let billed = l["cost_usd"].as_f64().unwrap();
    assert!((billed - cost).abs() < 1e-12, "{billed} against {cost}");
    let reply = read_json(&tmp.path().join("run/iter-00/cand-1/reply-0.json"));
    assert_eq!(reply["cached_prompt_tokens"], 1024, "{reply}");
}
