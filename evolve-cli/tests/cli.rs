//! The `corral` binary, run as a user runs it.

mod common;

use common::bin::{corral, corral_fails, corral_ok, corral_ok_cached, json, temp_dir, with_config};
use std::path::{Path, PathBuf};

#[test]
fn demo_traces_an_episode_and_summarises() {
    let out = corral_ok(&["demo", "--episodes", "200", "--seed", "4"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("step  1"), "{text}");
    let summary = text.lines().last().unwrap();
    assert!(summary.starts_with("200 episodes: success"), "{summary}");
    // Same seed, same figures.
    let again = corral(&["demo", "--episodes", "200", "--seed", "4"]);
    assert_eq!(String::from_utf8(again.stdout).unwrap(), text);
}

/// `corral eval --actor actor` with `rest` after.
fn eval_actor<'a>(actor: &'a Path, rest: &[&'a str]) -> Vec<&'a str> {
    [&["eval", "--actor", actor.to_str().unwrap()][..], rest].concat()
}

/// `corral export input` with the option `how` (`--quantize int8-wide`) and
/// `-o out`.
fn export<'a>(input: &'a str, how: [&'a str; 2], out: &'a Path) -> Vec<&'a str> {
    vec!["export", input, how[0], how[1], "-o", out.to_str().unwrap()]
}

/// `corral train --config config --out run`, which must fail: what it said.
fn train_fails(config: &Path, run: &Path) -> String {
    corral_fails(&with_config("train", config, run))
}

#[test]
fn an_unplayable_scenario_names_its_field() {
    let err = corral_fails(&["demo", "--pursuers", "0"]);
    assert!(err.contains("`pursuers`"), "{err}");
    let out = corral(&["demo", "--evaders", "9"]);
    assert!(String::from_utf8(out.stderr).unwrap().contains("`evaders`"));
}

/// `--init teacher`: the planner distilled first (`distill.jsonl`), the
/// start and the direct command recorded in the manifest and the actor;
/// against nonlinear evaders, the interceptor. The student is kept in the
/// cache folder: the same training again reads it back (its rounds marked
/// `cached`) and makes the same actor; a corrupt kept student is distilled
/// again.
#[test]
fn train_from_the_teacher_records_its_rounds_and_its_start() {
    let dir = temp_dir("train-teacher");
    let cache = dir.join("cache");
    let config = dir.join("small.toml");
    let train = |evader: &str, run: &Path| {
        let words =
            format!("train --scenario 4v2 --evader {evader} --init teacher --trials 20 --json");
        corral_ok_cached(&with_config(&words, &config, run), &cache);
        let rounds = std::fs::read_to_string(run.join("distill.jsonl")).unwrap();
        let rounds: Vec<serde_json::Value> = rounds
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        (rounds, std::fs::read(run.join("actor.crla")).unwrap())
    };
    std::fs::write(
        &config,
        "env_steps = 400
[mappo]
envs = 8
[dagger]
rounds = 2
episodes = 4
epochs = 2
",
    )
    .unwrap();
    // The planner over target choices teaches against greedy evaders (a
    // target choice is the form the game gets), the interceptor against
    // nonlinear ones (the command). Both files record the game's starts:
    // format version 7.
    for (evader, base, version, base_byte) in [
        ("greedy", "target-choice", 7, 2),
        ("nonlinear", "none", 7, 0),
    ] {
        let run = dir.join(evader);
        let (rounds, actor) = train(evader, &run);
        assert_eq!(rounds.len(), 2, "{evader}: {rounds:?}");
        assert!(rounds.iter().all(|r| r["cached"] == false));
        // The actor file says what it is (byte 52) and that it was
        // distilled (byte 53).
        assert_eq!(
            (
                u16::from_le_bytes([actor[4], actor[5]]),
                actor[52],
                actor[53]
            ),
            (version, base_byte, 1),
            "{evader}"
        );
        let manifest = json(&run.join("manifest.json"));
        assert_eq!(manifest["train"]["init"], "teacher");
        assert_eq!(manifest["train"]["base"], base);
        assert_eq!(manifest["train"]["dagger"]["rounds"], 2);

        let (again, same) = train(evader, &dir.join(format!("{evader}-again")));
        assert!(again.iter().all(|r| r["cached"] == true), "{again:?}");
        assert_eq!(again[1]["loss"], rounds[1]["loss"]);
        assert_eq!(
            same, actor,
            "{evader}: the kept student trained another actor"
        );
    }
    let kept: Vec<PathBuf> = std::fs::read_dir(cache.join("students"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(kept.len(), 2, "{kept:?}");
    for file in &kept {
        let mut bytes = std::fs::read(file).unwrap();
        let mid = bytes.len() / 2;
        bytes[mid] ^= 0x01;
        std::fs::write(file, bytes).unwrap();
    }
    let (rounds, actor) = train("nonlinear", &dir.join("nonlinear-corrupt"));
    assert!(rounds.iter().all(|r| r["cached"] == false), "{rounds:?}");
    assert_eq!(
        actor,
        std::fs::read(dir.join("nonlinear/actor.crla")).unwrap()
    );
}

#[test]
fn train_then_eval_the_exported_actor() {
    let dir = temp_dir("train");
    let config = dir.join("small.toml");
    std::fs::write(
        &config,
        "env_steps = 6000\n[mappo]\nenvs = 8\nhidden = 16\n[dagger]\nrounds = 2\nepisodes = 8\nepochs = 2\n",
    )
    .unwrap();
    let run = dir.join("run");
    let words = "train --scenario 3v1 --evader nonlinear --seed 3 --trials 40 --json";
    let out = corral_ok(&with_config(words, &config, &run));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["eval"]["trials"], 40);
    for file in [
        "manifest.json",
        "episodes.jsonl",
        "progress.jsonl",
        "actor.crla",
        "eval.json",
    ] {
        assert!(run.join(file).exists(), "{file} missing");
    }
    let manifest = json(&run.join("manifest.json"));
    assert_eq!(manifest["train"]["seed"], 3);
    assert!(manifest["rustc"].as_str().unwrap().starts_with("rustc "));
    // Tests run in a checkout, so the run names the commit it was built from.
    let commit = manifest["commit"].as_str().unwrap();
    assert!(
        commit.len() >= 40 && commit[..40].bytes().all(|b| b.is_ascii_hexdigit()),
        "{commit}"
    );
    assert_eq!(manifest["train"]["env_steps"], 6000);
    // The default learner, recorded: MAPPO from the scenario's teacher.
    assert_eq!(manifest["train"]["algo"], "mappo");
    assert_eq!(manifest["train"]["init"], "teacher");
    assert_eq!(manifest["train"]["base"], "none");
    assert!(
        manifest["scenario_toml"]
            .as_str()
            .unwrap()
            .contains("nonlinear")
    );
    let episodes = std::fs::read_to_string(run.join("episodes.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(episodes.lines().next().unwrap()).unwrap();
    assert_eq!(first["returns"].as_array().unwrap().len(), 3);

    // A second run into the same directory is refused, not mixed in.
    let again = train_fails(&config, &run);
    assert!(again.contains("already holds a run"));

    // The same actor evaluated on its own gives the same figures.
    let actor = run.join("actor.crla");
    let eval = corral_ok(&eval_actor(
        &actor,
        &[
            "--scenario",
            "3v1",
            "--evader",
            "nonlinear",
            "--trials",
            "40",
            "--json",
        ],
    ));
    let e: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    assert_eq!(e, v["eval"]);

    // In a scenario it was not trained for, the error says why: other team
    // sizes, or the same teams starting anywhere instead of on a ring.
    let wrong = corral_fails(&eval_actor(&actor, &["--scenario", "4v2", "--trials", "5"]));
    assert!(wrong.contains("cannot run in a 4v2"));
    let uniform = dir.join("uniform.toml");
    std::fs::write(
        &uniform,
        "pursuers = 3\nevaders = 1\nevader = \"nonlinear\"\nmin_separation = 0.2\n",
    )
    .unwrap();
    let other = corral_fails(&eval_actor(
        &actor,
        &["--scenario", uniform.to_str().unwrap(), "--trials", "5"],
    ));
    assert!(other.contains("`placement` differs"), "{other}");

    // A corrupt actor file is named and explained.
    let mut bytes = std::fs::read(&actor).unwrap();
    bytes[100] ^= 0x20;
    let corrupt = dir.join("corrupt.crla");
    std::fs::write(&corrupt, &bytes).unwrap();
    let err = corral_fails(&eval_actor(&corrupt, &["--trials", "5"]));
    assert!(
        err.contains("corrupt.crla") && err.contains("checksum"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_the_greedy_baseline_as_json() {
    let out = corral_ok(&[
        "eval",
        "--baseline",
        "greedy",
        "--scenario",
        "4v2-nonlinear",
        "--trials",
        "100",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["trials"], 100);
    assert!(v["success_rate"].as_f64().unwrap() > 0.9);
    assert!(v["mean_capture_steps"].as_f64().unwrap() > 5.0);
    assert!(v["seed"].is_u64());
}

#[test]
fn a_bad_scenario_file_names_its_field() {
    let dir = temp_dir("scenario");
    let file = dir.join("bad.toml");
    let base = "pursuers = 3\nevaders = 1\nevader = \"greedy\"\n";
    for (line, named) in [
        ("capture_radius = -1.0", "`capture_radius`"),
        ("capture_raduis = 0.1", "capture_raduis"),
    ] {
        std::fs::write(&file, format!("{base}{line}\n")).unwrap();
        let path = file.to_str().unwrap();
        let err = corral_fails(&[
            "eval",
            "--baseline",
            "greedy",
            "--scenario",
            path,
            "--trials",
            "5",
        ]);
        assert!(err.contains(named), "{line}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn reward_check_prints_ranges_or_the_error() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../knowledge/rewards/");
    let ok = corral_ok(&[
        "reward",
        "check",
        &format!("{root}final_3v1.rhai"),
        "--scenario",
        "3v1",
        "--episodes",
        "4",
    ]);
    let text = String::from_utf8(ok.stdout).unwrap();
    for component in ["distance", "surround", "capture", "time"] {
        assert!(
            text.lines().any(|l| l.starts_with(component)),
            "{component} missing: {text}"
        );
    }
    let dir = temp_dir("reward");
    let bad = dir.join("bad.rhai");
    std::fs::write(&bad, "fn reward(s) {\n  #{x: s.evader(3).x}\n}\n").unwrap();
    let err = corral_fails(&[
        "reward",
        "check",
        bad.to_str().unwrap(),
        "--scenario",
        "3v1",
    ]);
    assert!(
        err.contains("line 2, column") && err.contains("evader index 3 is out of range"),
        "{err}"
    );
    // Training refuses a broken program before it starts, naming it.
    let run = dir.join("run");
    let err = corral_fails(&[
        "train",
        "--reward",
        bad.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(err.contains("bad.rhai"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_training_config_names_its_field() {
    let dir = temp_dir("config");
    let file = dir.join("bad.toml");
    for (text, named) in [
        ("update_every = 0\n", "`update_every`"),
        ("batchsize = 3\n", "batchsize"),
    ] {
        std::fs::write(&file, text).unwrap();
        let run = dir.join("run");
        assert!(train_fails(&file, &run).contains(named), "{text}");
        assert!(!run.join("actor.crla").exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unknown_learner_or_base_policy_is_refused_by_name() {
    let dir = temp_dir("bad-learner");
    for (text, names) in [
        ("algo = \"ppo\"\n", "mappo"),
        ("base = \"nearest\"\n", "greedy"),
        (
            "algo = \"mappo\"\nenv_steps = 100\n",
            "at least one MAPPO rollout",
        ),
    ] {
        let config = dir.join("bad.toml");
        std::fs::write(&config, text).unwrap();
        let run = dir.join("run");
        let err = train_fails(&config, &run);
        assert!(err.contains(names), "{text}: {err}");
        // Nothing was trained or written.
        assert!(!run.join("actor.crla").exists(), "{text}");
    }
    let out = corral(&["train", "--algo", "ppo"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("maddpg, mappo"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn export_writes_a_wide_actor_and_partition_images() {
    let dir = temp_dir("partition");
    let actors = concat!(env!("CARGO_MANIFEST_DIR"), "/../firmware/actors");
    let int8 = format!("{actors}/3v1-greedy-int8.crla");
    let wide = dir.join("wide.crla");
    let out = corral_ok(&export(&int8, ["--quantize", "int8-wide"], &wide));
    assert!(
        String::from_utf8(out.stdout)
            .unwrap()
            .contains("wide int8 actor")
    );
    let bytes = std::fs::read(&wide).unwrap();
    let actor = corral_core::Actor::parse(&bytes).unwrap();
    assert_eq!(actor.weight_type(), corral_core::WeightType::Wide);
    // The committed wide actor is this export of the committed int8 actor.
    assert_eq!(
        bytes,
        std::fs::read(format!("{actors}/3v1-greedy-wide.crla")).unwrap()
    );

    let image = dir.join("stm32f405.bin");
    let out = corral_ok(&export(
        wide.to_str().unwrap(),
        ["--partition", "stm32f405"],
        &image,
    ));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(
            "probe-rs download --chip STM32F405RGTx --binary-format bin --base-address 0x08020000"
        ),
        "{text}"
    );
    let board = corral_core::board("stm32f405").unwrap();
    let image = std::fs::read(&image).unwrap();
    assert_eq!(image.len(), 128 * 1024);
    assert_eq!(
        corral_core::read_partition(&image, board).unwrap(),
        &bytes[..]
    );

    let x = dir.join("x");
    let err = corral_fails(&export(&int8, ["--partition", "esp32"], &x));
    assert!(
        err.contains("--partition esp32: unknown board") && err.contains("nrf51822"),
        "{err}"
    );
    // A float actor does not fit the nRF51822's 32 KiB partition.
    let big = dir.join("big.crla");
    write_wide_float_actor(&big);
    let y = dir.join("y");
    let err = corral_fails(&export(
        big.to_str().unwrap(),
        ["--partition", "nrf51822"],
        &y,
    ));
    assert!(
        err.contains("--partition nrf51822") && err.contains("room for 32752"),
        "{err}"
    );
    assert!(!dir.join("y").exists(), "nothing written on an error");
}

/// A float 3v1 actor with 2 x 128 hidden units: about 70 KiB.
fn write_wide_float_actor(path: &std::path::Path) {
    use corral_core::{Activation, BasePolicy, EvaderKind, Init, Rng, Scenario, ScenarioParams};
    use corral_trainer::{export::actor_bytes, nn::Mlp};
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let relu = Activation::Relu;
    let net = Mlp::new(
        &[11, 128, 128, 2],
        &[relu, relu, Activation::Tanh],
        &mut Rng::new(1),
    );
    std::fs::write(
        path,
        actor_bytes(&net, &sc, None, BasePolicy::None, Init::Scratch, 0).unwrap(),
    )
    .unwrap();
}
