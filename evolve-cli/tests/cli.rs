//! The `corral` binary, run as a user runs it.

use std::process::Command;

fn corral(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_corral"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn demo_traces_an_episode_and_summarises() {
    let out = corral(&["demo", "--episodes", "200", "--seed", "4"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("step  1"), "{text}");
    let summary = text.lines().last().unwrap();
    assert!(summary.starts_with("200 episodes: success"), "{summary}");
    // Same seed, same figures.
    let again = corral(&["demo", "--episodes", "200", "--seed", "4"]);
    assert_eq!(String::from_utf8(again.stdout).unwrap(), text);
}

#[test]
fn an_unplayable_scenario_names_its_field() {
    let out = corral(&["demo", "--pursuers", "0"]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("`pursuers`"), "{err}");
    let out = corral(&["demo", "--evaders", "9"]);
    assert!(String::from_utf8(out.stderr).unwrap().contains("`evaders`"));
}
