//! `corral worker`, the entry point of a cluster job, run as a cluster runs
//! it: a job spec in a file or an environment variable, the training
//! directory out in place or as a bundle on stdout, and a clear error for a
//! spec that cannot be read.

mod common;

use common::bin::{fails, json, succeeds, temp_dir};
use corral_evolve::executor::bundle;
use corral_evolve::run_dir::job::JobSpec;
use corral_evolve::run_dir::train::LearnerSettings;
use corral_trainer::learn::distill::Init;
use corral_trainer::learn::train::TrainConfig;
use corral_trainer::scenario_file;
use std::path::Path;
use std::process::Command;

fn spec() -> JobSpec {
    let named = scenario_file::load("3v1", None).unwrap();
    let mut train = TrainConfig {
        env_steps: 2000,
        seed: 4,
        init: Init::Scratch,
        ..TrainConfig::default()
    };
    train.mappo.envs = 8;
    JobSpec::new(
        "iter-00/cand-0".into(),
        &named,
        (
            "reward.rhai",
            "// Closing.\nfn reward(s) { #{ distance: s.closings(0) } }",
        ),
        LearnerSettings::Team(train),
        20,
        64,
    )
    .unwrap()
}

fn worker(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_corral"));
    c.arg("worker").args(args);
    c
}

/// `corral worker --job job --out out`, which must succeed.
fn train_into(job: &Path, out: &Path) -> std::process::Output {
    succeeds(&mut worker(&[
        "--job",
        job.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]))
}

/// `corral worker --job job --bundle x`, which must fail: what it said.
fn job_fails(job: &Path) -> String {
    fails(&mut worker(&[
        "--job",
        job.to_str().unwrap(),
        "--bundle",
        "x",
    ]))
}

#[test]
fn a_spec_trains_into_place_and_into_a_bundle_with_the_same_bytes() {
    let dir = temp_dir("worker");
    let file = dir.join("job.json");
    std::fs::write(&file, spec().to_json().unwrap()).unwrap();
    let out = dir.join("train");
    train_into(&file, &out);
    for f in [
        "manifest.json",
        "episodes.jsonl",
        "actor.crla",
        "eval.json",
        "worker.json",
    ] {
        assert!(out.join(f).exists(), "no {f}");
    }
    assert!(!dir.join("train.partial").exists());
    let record = json(&out.join("worker.json"));
    assert_eq!(record["job"], spec().id().unwrap().as_str());
    // Threads are capped at the machine's.
    let cores = std::thread::available_parallelism().unwrap().get();
    assert_eq!(record["threads"], cores as u64);
    // A directory already there is a job done before: left alone.
    let again = train_into(&file, &out);
    assert!(String::from_utf8_lossy(&again.stderr).contains("done before"));

    // The same job from the environment, back as a bundle.
    let printed = succeeds(
        worker(&["--job-env", "CORRAL_TEST_JOB", "--bundle", "n0"])
            .env("CORRAL_TEST_JOB", spec().to_json().unwrap()),
    );
    let log = String::from_utf8(printed.stdout).unwrap();
    let bytes = bundle::decode(&log, "n0").unwrap().unwrap();
    let back = dir.join("back");
    bundle::unpack(&bytes, &back).unwrap();
    for f in ["actor.crla", "eval.json"] {
        assert_eq!(
            std::fs::read(back.join(f)).unwrap(),
            std::fs::read(out.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn a_spec_that_cannot_be_used_is_named() {
    let dir = temp_dir("worker-bad");
    let err = job_fails(&dir.join("nope.json"));
    assert!(
        err.contains("reading the job spec") && err.contains("nope.json"),
        "{err}"
    );
    let err = fails(&mut worker(&[
        "--job-env",
        "CORRAL_TEST_NO_SUCH_VAR",
        "--bundle",
        "x",
    ]));
    assert!(err.contains("$CORRAL_TEST_NO_SUCH_VAR"), "{err}");
    let torn = dir.join("torn.json");
    std::fs::write(&torn, &spec().to_json().unwrap()[..100]).unwrap();
    let err = job_fails(&torn);
    assert!(err.contains("torn.json is not a Corral job spec"), "{err}");
    // A program that does not compile, and a spec from another commit.
    let mut bad = spec();
    bad.reward_source = "fn reward(s) { #{ d: s.closings(0) +, } }".into();
    let file = dir.join("bad.json");
    std::fs::write(&file, bad.to_json().unwrap()).unwrap();
    let err = job_fails(&file);
    assert!(err.contains("reward program reward.rhai"), "{err}");
    let mut other = spec();
    other.commit = "0123456789abcdef".into();
    std::fs::write(&file, other.to_json().unwrap()).unwrap();
    let err = job_fails(&file);
    assert!(
        err.contains("made by commit 0123456789abcdef") && err.contains("coordinator's binary"),
        "{err}"
    );
}
