//! `corral evolve` with the offline designer, run as a user runs it: the
//! whole loop on a small budget, and a run killed mid-generation that
//! resumes to the same result, playing the game it recorded.

mod common;

use common::bin::{evolve_config, fails, json, succeeds, temp_dir};
use common::watch::Hold;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// A small budget: short trainings, few trials.
fn config(dir: &Path, env_steps: u64) -> PathBuf {
    evolve_config(
        &dir.join("evolve.toml"),
        "trials = 50\nworkers = 2\n",
        env_steps,
    )
}

fn corral(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_corral"));
    c.args(args);
    c
}

#[test]
fn an_offline_run_designs_trains_evaluates_and_evolves() {
    let dir = temp_dir("offline");
    let run = dir.join("run");
    let cfg = config(&dir, 3000);
    let out = succeeds(
        corral(&["evolve", "--seed", "5", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(&run),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("iter-01/cand-1") && stdout.contains("(best)"),
        "{stdout}"
    );

    // The record: manifest with the config, retrieved knowledge, the
    // benchmark set, every candidate, the winner.
    let manifest = json(&run.join("manifest.json"));
    assert_eq!(manifest["config"]["seed"], 5);
    assert_eq!(manifest["config"]["train"]["env_steps"], 3000);
    // The default learner: MAPPO, residual on greedy pursuit.
    assert_eq!(manifest["config"]["train"]["algo"], "mappo");
    assert_eq!(manifest["config"]["train"]["base"], "greedy");
    let knowledge = json(&run.join("knowledge.json"));
    let chunks = knowledge["chunks"].as_array().unwrap();
    assert!(chunks.len() >= 5, "{knowledge}");
    assert!(
        chunks
            .iter()
            .any(|c| c["id"].as_str().unwrap().starts_with("reward-components/")),
        "{knowledge}"
    );
    assert!(
        json(&run.join("benchmark.json"))["states"]
            .as_array()
            .unwrap()
            .len()
            >= 200
    );
    for label in [
        "iter-00/cand-0",
        "iter-00/cand-1",
        "iter-01/cand-0",
        "iter-01/cand-1",
    ] {
        let r = json(&run.join(label).join("result.json"));
        assert_eq!(r["status"], "trained", "{label}: {r}");
        assert!(r["eval"]["trials"] == 50 && r["analysis"]["episodes"].as_u64().unwrap() > 0);
        let program = std::fs::read_to_string(run.join(label).join("program.rhai")).unwrap();
        // Reasoning first, as comments, naming where each component came from.
        assert!(program.starts_with("// Reward for 3 pursuers"), "{program}");
        assert!(program.contains("from reward-components/"), "{program}");
        assert!(run.join(label).join("prompt-0.json").exists());
    }
    // Generation 1 edits the best of generation 0, each candidate differently.
    let g0 = json(&run.join("iter-00/summary.json"));
    let parent = g0["best"].as_str().unwrap().to_string();
    let p = |l: &str| std::fs::read_to_string(run.join(l).join("program.rhai")).unwrap();
    let (a, b) = (p("iter-01/cand-0"), p("iter-01/cand-1"));
    assert!(a.contains(&format!("Change from {parent}")), "{a}");
    assert_ne!(a, b);
    assert_ne!(a, p(&parent));
    // The feedback prompt carries the parent's program and figures.
    let prompt = std::fs::read_to_string(run.join("iter-01/cand-0/prompt-0.json")).unwrap();
    assert!(
        prompt.contains("capture (success) rate") && prompt.contains("F = "),
        "{prompt}"
    );
    let g1 = json(&run.join("iter-01/summary.json"));
    assert!(g1["mse"].as_f64().unwrap() >= 0.0);
    // The winner is exported and loads in the core.
    let outcome = json(&run.join("outcome.json"));
    let best = outcome["best"].as_str().unwrap();
    assert_eq!(
        std::fs::read_to_string(run.join("final/reward.rhai")).unwrap(),
        p(best)
    );
    let actor = std::fs::read(run.join("final/actor.crla")).unwrap();
    corral_core::Actor::parse(&actor).unwrap();
    assert!(
        std::fs::read_to_string(run.join("summary.md"))
            .unwrap()
            .contains("| iter-00/cand-0 |")
    );
    // The recorded designer gives back the recorded replies exactly.
    let replayed = dir.join("replayed");
    succeeds(
        corral(&[
            "evolve",
            "--seed",
            "5",
            "--generations",
            "1",
            "--designer",
            "recorded",
            "--config",
        ])
        .arg(&cfg)
        .arg("--recorded")
        .arg(&run)
        .arg("--out")
        .arg(&replayed),
    );
    for label in ["iter-00/cand-0", "iter-00/cand-1"] {
        let read = |d: &Path| std::fs::read_to_string(d.join(label).join("program.rhai")).unwrap();
        assert_eq!(read(&replayed), read(&run), "{label}");
    }
    // The same directory is not overwritten.
    let again = fails(
        corral(&["evolve", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(&run),
    );
    assert!(again.contains("--resume"));
}

/// 3v1 against a greedy evader, as a scenario file.
const GAME: &str = "pursuers = 3\nevaders = 1\nevader = \"greedy\"\nmin_separation = 0.2\n\
                    placement = { ring = { evader_half_width = 0.3, pursuer_band = 0.2 } }\n";

#[test]
fn a_killed_run_resumes_to_the_same_result() {
    let dir = temp_dir("resume");
    let cfg = config(&dir, 6000);
    let game = dir.join("game.toml");
    std::fs::write(&game, GAME).unwrap();
    let args = |run: &Path| {
        // One worker: generation 1's second candidate trains after the first.
        let mut c = corral(&[
            "evolve",
            "--no-rag",
            "--seed",
            "11",
            "--workers",
            "1",
            "--config",
        ]);
        c.arg(&cfg)
            .arg("--scenario")
            .arg(&game)
            .arg("--out")
            .arg(run)
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        c
    };
    // Uninterrupted.
    let whole = dir.join("whole");
    assert!(args(&whole).status().unwrap().success());
    // Killed once the first candidate of generation 1 is recorded, before
    // the generation ends: held as the second starts to train.
    let killed = dir.join("killed");
    let hold = Hold::new(&dir.join("hold"), "train/iter-01/cand-1");
    let mut child = hold.on(args(&killed)).spawn().unwrap();
    let held = hold.reached(Some(&mut child), Duration::from_secs(300));
    assert!(held.is_some(), "the run ended before it was killed");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!killed.join("outcome.json").exists(), "killed too late");
    let done = killed.join("iter-01/cand-0/result.json");
    let recorded = std::fs::read_to_string(&done).unwrap();
    let g0 = std::fs::read_to_string(killed.join("iter-00/summary.json")).unwrap();
    // The file the run was started on now holds another game (one step
    // per episode: nothing could be caught); the resumed run plays the
    // game its manifest recorded.
    std::fs::write(&game, format!("{GAME}step_limit = 1\n")).unwrap();
    succeeds(corral(&["evolve", "--resume"]).arg(&killed));
    // Finished work is kept as it was, not redone.
    assert_eq!(std::fs::read_to_string(&done).unwrap(), recorded);
    assert_eq!(
        std::fs::read_to_string(killed.join("iter-00/summary.json")).unwrap(),
        g0
    );
    // And the result is the uninterrupted run's.
    let o = |d: &Path| json(&d.join("outcome.json"));
    let (a, b) = (o(&whole), o(&killed));
    assert_eq!(a["best"], b["best"]);
    assert_eq!(a["best_eval"], b["best_eval"]);
    for g in 0..2 {
        let s = |d: &Path| json(&d.join(format!("iter-{g:02}/summary.json")));
        for c in 0..2 {
            let e = |d: &Path| s(d)["candidates"][c]["eval"].clone();
            assert_eq!(e(&whole), e(&killed), "iter {g} cand {c}");
        }
    }
    assert_eq!(
        std::fs::read(whole.join("final/actor.crla")).unwrap(),
        std::fs::read(killed.join("final/actor.crla")).unwrap()
    );
    let recorded = json(&killed.join("manifest.json"))["scenario_toml"].clone();
    assert!(recorded.as_str().unwrap().contains("step_limit = 50"));
    let resumed = json(&killed.join("iter-01/cand-1/train/manifest.json"));
    assert_eq!(resumed["scenario_toml"], recorded);
}

#[test]
fn bad_settings_are_named() {
    let dir = temp_dir("bad");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "candidates = 0\n").unwrap();
    let err = fails(
        corral(&["evolve", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(dir.join("r")),
    );
    assert!(err.contains("`candidates`"));
    std::fs::write(&cfg, "candidatez = 2\n").unwrap();
    let out = corral(&["evolve", "--config"]).arg(&cfg).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("candidatez"));
    let out = corral(&["evolve", "--resume"])
        .arg(dir.join("nothing"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a run to resume"));
    // A corrupt manifest is named, not overwritten.
    let broken = dir.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("manifest.json"), "{\"config\": ").unwrap();
    let err = fails(corral(&["evolve", "--resume"]).arg(&broken));
    assert!(err.contains("manifest.json is corrupt"), "{err}");
    assert_eq!(
        std::fs::read_to_string(broken.join("manifest.json")).unwrap(),
        "{\"config\": "
    );
}
