//! The firmware on QEMU's Cortex-M4F board (mps2-an386) against the host:
//! builds `firmware/` with each committed actor embedded, boots it, and
//! replays every episode it reports with the core on the host. The int8
//! actor must give the same command bits at every step; the f32 actor the
//! same outcome with every command within `F32_TOLERANCE` (so far it has
//! been bit-identical too: IEEE-754 single operations in a fixed order and
//! the pure-Rust `libm` give the same bits on both).
//!
//! A residual int8 actor (on greedy pursuit, format version 3) must match
//! the host bit for bit too.
//!
//! The fixed-point game (the firmware's `fixed` feature) with the int8 actor
//! must match the host's fixed-point game bit for bit too, built for the
//! Cortex-M4F and for the Cortex-M0 (thumbv6m, no FPU, no DSP instructions;
//! booted on the M4F board, whose core runs ARMv6-M code).
//!
//! Needs the thumbv7em-none-eabihf and thumbv6m-none-eabi targets and
//! qemu-system-arm (`scripts/setup`).

use corral_core::{Actor, Fixed, Game, MAX_PURSUERS, Real, Scenario, Vec2, Vector};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Largest difference allowed in an f32 actor's command component.
const F32_TOLERANCE: f32 = 1e-5;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The firmware's build: the Cortex-M4F in f32, or a fixed-point game.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Build {
    M4,
    M4Fixed,
    M0Fixed,
}

/// Builds the firmware with `actor` (relative to `firmware/`) and returns
/// what it printed on QEMU.
fn run_firmware(actor: &str, build: Build) -> String {
    let root = root();
    let target = root.join("target/firmware");
    let triple = match build {
        Build::M4 | Build::M4Fixed => "thumbv7em-none-eabihf",
        Build::M0Fixed => "thumbv6m-none-eabi",
    };
    let features = if build == Build::M4 { "" } else { "fixed" };
    let status = Command::new(env!("CARGO"))
        .args(["build", "--release", "--locked", "--target", triple])
        .args(["--features", features])
        // Cargo reads firmware/.cargo/config.toml (target, linker script)
        // from the directory it runs in.
        .current_dir(root.join("firmware"))
        .env("CARGO_TARGET_DIR", &target)
        .env("CORRAL_ACTOR", actor)
        // Host flags from the outer build must not reach the Cortex-M build.
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .status()
        .expect("running cargo for the firmware");
    assert!(
        status.success(),
        "building the firmware failed (scripts/setup adds the target)"
    );
    let elf = target.join(triple).join("release/corral-firmware");
    let out = Command::new("timeout")
        .arg("120")
        .args([
            "qemu-system-arm",
            "-cpu",
            "cortex-m4",
            "-machine",
            "mps2-an386",
            "-nographic",
        ])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(&elf)
        .output()
        .expect("running qemu-system-arm (scripts/setup installs it)");
    let text = String::from_utf8(out.stdout).expect("the firmware prints text");
    assert!(
        out.status.success(),
        "the firmware failed ({}): {text}{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// One reported episode: the commands per step and pursuer, and its end.
#[derive(Debug, Default, PartialEq)]
struct Episode {
    seed: u64,
    commands: Vec<(usize, usize, Vec2)>,
    steps: usize,
    success: bool,
}

fn parse(text: &str) -> Vec<Episode> {
    let mut episodes = Vec::new();
    let mut current = Episode::default();
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.as_slice() {
            ["a", step, i, x, y] => {
                let bits = |s: &str| f32::from_bits(u32::from_str_radix(s, 16).unwrap());
                current.commands.push((
                    step.parse().unwrap(),
                    i.parse().unwrap(),
                    Vec2::new(bits(x), bits(y)),
                ));
            }
            ["end", seed, steps, success] => {
                current.seed = seed.parse().unwrap();
                current.steps = steps.parse().unwrap();
                current.success = *success == "1";
                episodes.push(std::mem::take(&mut current));
            }
            _ => panic!("unexpected firmware line {line:?}"),
        }
    }
    episodes
}

/// The same episode played by the core on the host, in number type `S`.
fn host_episode<S: Real>(actor: &Actor<'_>, scenario: &Scenario<S>, seed: u64) -> Episode {
    let mut game = Game::new(scenario, seed).unwrap();
    let n = scenario.pursuers();
    let mut obs = vec![S::ZERO; actor.observation_len()];
    let mut scratch = vec![0.0; actor.scratch_len()];
    let mut actions = [S::Vec::ZERO; MAX_PURSUERS];
    let mut e = Episode {
        seed,
        ..Episode::default()
    };
    while !game.state().done() {
        let t = game.state().step();
        for (i, a) in actions[..n].iter_mut().enumerate() {
            game.observe(i, &mut obs).unwrap();
            let input: Vec<f32> = obs.iter().map(|v| v.to_f32()).collect();
            *a = S::Vec::from_vec2(actor.act(&input, &mut scratch).unwrap());
            e.commands.push((t, i, a.to_vec2()));
        }
        game.step(&actions[..n]).unwrap();
    }
    e.steps = game.state().step();
    e.success = game.state().success();
    e
}

/// Runs the firmware with `actor` and returns (firmware, host) episodes.
fn both(actor: &str, build: Build) -> Vec<(Episode, Episode)> {
    let text = run_firmware(actor, build);
    let bytes = std::fs::read(root().join("firmware").join(actor)).unwrap();
    let actor = Actor::parse(&bytes).unwrap();
    let scenario = Scenario::new(&actor.meta().scenario_params(), &[]).unwrap();
    let episodes = parse(&text);
    assert!(
        !episodes.is_empty(),
        "the firmware reported no episode: {text}"
    );
    episodes
        .into_iter()
        .map(|fw| {
            let host = if build == Build::M4 {
                host_episode(&actor, &scenario, fw.seed)
            } else {
                host_episode(&actor, &scenario.convert::<Fixed>().unwrap(), fw.seed)
            };
            (fw, host)
        })
        .collect()
}

#[test]
fn firmware_episodes_match_the_host() {
    // One test, so the two firmware builds never share the target dir at once.
    for build in [Build::M4, Build::M4Fixed, Build::M0Fixed] {
        for (fw, host) in both("actors/3v1-greedy-int8.crla", build) {
            assert_eq!(fw, host, "int8 actor, {build:?}, seed {}", fw.seed);
        }
    }
    // A residual actor adds greedy pursuit, computed onboard from the
    // observation, to its outputs: the same bits as the host.
    for (fw, host) in both("actors/3v1-greedy-residual-int8.crla", Build::M4) {
        assert_eq!(fw, host, "residual int8 actor, seed {}", fw.seed);
    }
    let (mut commands, mut identical) = (0, 0);
    for (fw, host) in both("actors/3v1-greedy.crla", Build::M4) {
        assert_eq!(
            (fw.steps, fw.success),
            (host.steps, host.success),
            "f32 seed {}",
            fw.seed
        );
        assert_eq!(fw.commands.len(), host.commands.len());
        for ((t, i, a), (_, _, b)) in fw.commands.iter().zip(&host.commands) {
            let d = (*a - *b).abs().max_element();
            assert!(
                d <= F32_TOLERANCE,
                "f32 seed {} step {t} pursuer {i}: {a} vs {b}",
                fw.seed
            );
            commands += 1;
            identical +=
                usize::from(a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits));
        }
    }
    println!("f32 actor: {identical} of {commands} commands bit-identical");
}
