//! The review between design and training, through the real binary: the
//! LLM reviewer against the scripted loopback server of `common` (its
//! verdict read, an unreadable one repaired, a fault retried, a failed
//! review sent back to the designer with its reasons), and the offline
//! reviewer rejecting a candidate whose every program pays for lasting,
//! which is then never trained.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::bin::succeeds;
use common::{Reply, Server};
use serde_json::Value;

const KEY_ENV: &str = "CORRAL_TEST_REVIEW_KEY_THAT_IS_NEVER_SET";

/// A program that pays every step the evader is free: hovering pays.
const HOVER: &str = "```rhai\n// Paid for every step: staying in the game pays.\n\
                     fn reward(s) { #{ distance: s.closings(0), alive: 0.5 } }\n```";

/// A program the reviewers let through.
const GOOD: &str = "```rhai\n// Closing, a capture bonus and a time cost.\n\
                    fn reward(s) { #{ distance: 5.0 * s.closings(0), capture: 50.0 * s.captures_now, time: -0.1 } }\n```";

const UNREADABLE: &str = "The program looks reasonable to me overall.";

const STOPPED: &str = "STEP 1 (format): PASS - it compiles.\n\
                       STEP 2 (game): PASS - it reads the evader.\n\
                       STEP 3 (task): FAIL - `alive` pays every step, so hovering earns more than catching.\n\
                       VERDICT: FAIL";

const PASSED: &str = "**STEP 1 (format):** PASS - fine.\n**STEP 2 (game):** PASS - fine.\n\
                      **STEP 3 (task):** PASS - catching pays most.\n**VERDICT:** PASS";

/// A run of generation 0 against `server`, with `extra` flags, in a
/// temporary folder (kept while the first value lives): its directory.
fn evolve(server: &Server, extra: &[&str]) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let cfg = dir.join("evolve.toml");
    std::fs::write(
        &cfg,
        "[llm]\nmodel = \"scripted\"\ntimeout_s = 5.0\nmax_retries = 2\nbackoff_s = 0.0\n\
         [train]\ninit = \"scratch\"\nbase = \"greedy\"\nenv_steps = 2000\n[train.mappo]\nenvs = 8\n",
    )
    .unwrap();
    succeeds(
        Command::new(env!("CARGO_BIN_EXE_corral"))
            .args(["evolve", "--designer", "llm", "--llm-url", &server.base_url])
            .args(["--llm-key-env", KEY_ENV, "--no-rag"])
            .args(["--generations", "1", "--trials", "20", "--workers", "1"])
            .arg("--out")
            .arg(dir.join("run"))
            .arg("--config")
            .arg(&cfg)
            .args(extra)
            .env_remove("CORRAL_LLM_URL"),
    );
    let run = dir.join("run");
    (tmp, run)
}

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

#[test]
fn the_llm_review_is_read_repaired_and_sends_a_stopped_program_back() {
    let server = Server::start(vec![
        // The design, then its review: unreadable, repaired into a FAIL.
        Reply::ok(HOVER, 900, 60),
        Reply::ok(UNREADABLE, 700, 10),
        Reply::ok(STOPPED, 760, 40),
        // The revision, then its review after one server fault.
        Reply::ok(GOOD, 1000, 60),
        Reply::status(500, "{\"error\": \"overloaded\"}").header("Retry-After", "0"),
        Reply::ok(PASSED, 800, 30),
    ]);
    let (_tmp, run) = evolve(&server, &["--candidates", "1", "--review", "llm"]);
    let cand = run.join("iter-00/cand-0");
    let seen = server.seen();
    assert_eq!(seen.len(), 6, "{seen:#?}");

    // The review request carries the program and its comments; the repair
    // quotes what could not be read, after the unreadable reply.
    let review = seen[1].body["messages"][0]["content"].as_str().unwrap();
    assert!(
        review.contains("Paid for every step") && review.contains("STEP 3"),
        "{review}"
    );
    let repair = &seen[2].body["messages"];
    assert_eq!(repair[1]["content"], UNREADABLE);
    let asked = repair[2]["content"].as_str().unwrap();
    assert!(
        asked.contains("could not be read") && asked.contains("STEP 1"),
        "{asked}"
    );

    // The failed review is recorded, blames `alive`, and its reasons go
    // back to the designer.
    let first = json(&cand.join("review-0.json"));
    assert_eq!(first["passed"], false);
    assert_eq!(first["steps"][2]["blamed"], serde_json::json!(["alive"]));
    assert_eq!(first["reply"], STOPPED);
    let revise = seen[3].body["messages"].as_array().unwrap();
    let text = revise.last().unwrap()["content"].as_str().unwrap();
    assert!(
        text.contains("the review stopped this program")
            && text.contains("`alive` pays every step"),
        "{text}"
    );
    assert_eq!(json(&cand.join("review-1.json"))["passed"], true);

    // The revised program trained; the result counts the stopped one, and
    // the ledger counts the reviewer's requests with the designer's.
    let result = json(&cand.join("result.json"));
    assert_eq!(result["status"], "trained");
    assert_eq!(result["review_failures"], 1);
    assert_eq!(result["attempts"], 2);
    assert!(
        std::fs::read_to_string(cand.join("program.rhai"))
            .unwrap()
            .contains("time: -0.1")
    );
    let ledger = json(&run.join("ledger.json"));
    assert_eq!(ledger["requests"], 6, "{ledger}");
    assert_eq!(ledger["prompt_tokens"], 900 + 700 + 760 + 1000 + 800);
    let report = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(report.contains("The review stopped 1 program(s) before this one"));
    let summary = std::fs::read_to_string(run.join("summary.md")).unwrap();
    assert!(summary.contains("| reviews failed |"), "{summary}");
}

#[test]
fn the_offline_review_rejects_a_candidate_that_keeps_paying_for_lasting() {
    // Candidate 0 answers with the hovering program every time; candidate 1
    // with the good one.
    let server = Server::start(vec![
        Reply::ok(HOVER, 900, 60),
        Reply::ok(HOVER, 950, 60),
        Reply::ok(GOOD, 1000, 60),
    ]);
    let (_tmp, run) = evolve(&server, &["--candidates", "2", "--max-reviews", "1"]);
    let (c0, c1) = (run.join("iter-00/cand-0"), run.join("iter-00/cand-1"));
    assert_eq!(server.seen().len(), 3);

    let review = json(&c0.join("review-0.json"));
    assert_eq!(review["reviewer"], "offline");
    assert_eq!(review["passed"], false);
    let game = &review["steps"][1];
    assert_eq!(game["step"], "game");
    assert_eq!(game["passed"], false);
    assert_eq!(game["blamed"], serde_json::json!(["alive"]));

    let result = json(&c0.join("result.json"));
    assert_eq!(result["status"], "rejected");
    assert_eq!(result["review_failures"], 2);
    let error = result["error"].as_str().unwrap();
    assert!(error.contains("`alive` pays 0.5 at every step"), "{error}");
    assert!(
        !c0.join("train").exists(),
        "a rejected candidate never trains"
    );
    assert_eq!(json(&c1.join("result.json"))["status"], "trained");

    let manifest = json(&run.join("manifest.json"));
    assert_eq!(manifest["config"]["review"], "offline");
    let report = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(report.contains("rejected") && report.contains("pays 0.5 at every step"));
}

#[test]
fn a_review_that_stays_unreadable_lets_the_program_train_and_says_so() {
    let server = Server::start(vec![
        Reply::ok(GOOD, 900, 60),
        Reply::ok(UNREADABLE, 700, 10),
        Reply::ok("VERDICT: PASS", 720, 5),
        Reply::ok(
            "STEP 1: PASS - ok\nSTEP 2: FAIL - `time` is odd\nSTEP 3: PASS - ok\nVERDICT: PASS",
            740,
            20,
        ),
    ]);
    let (_tmp, run) = evolve(&server, &["--candidates", "1", "--review", "llm"]);
    let cand = run.join("iter-00/cand-0");
    assert_eq!(server.seen().len(), 4);
    // The last repair quotes the inconsistency it was sent back for.
    let asked = server.seen()[3].body["messages"][4]["content"].clone();
    assert!(asked.as_str().unwrap().contains("STEP 1"), "{asked}");
    let review = json(&cand.join("review-0.json"));
    assert_eq!(review["passed"], true);
    let why = review["unreadable"].as_str().unwrap();
    assert!(
        why.contains("after 2 repairs") && why.contains("says PASS but step 2"),
        "{why}"
    );
    let result = json(&cand.join("result.json"));
    assert_eq!(result["status"], "trained");
    assert_eq!(result["review_failures"], 0);
}
