//! The firmware on its boards' QEMU machines against the host. Each board's
//! firmware is built once, without an actor; every committed actor is then
//! written as that board's partition image and loaded at the partition's
//! address (`-device loader`) into the same firmware image, and every
//! episode it reports is replayed by the core on the host:
//!
//! - STM32F405 (`netduinoplus2`, Cortex-M4F, the f32 game, the DSP kernels);
//! - nRF51822 (`microbit`, Cortex-M0 in 16 KiB of RAM, the fixed-point game,
//!   the plain-Rust kernels);
//! - MPS2 AN386 (Cortex-M4F, the fixed-point game with the DSP kernels).
//!
//! int8, residual int8 and wide int8 actors must give the same command bits
//! at every step; the f32 actor the same outcome with every command within
//! `F32_TOLERANCE` (so far bit-identical too). A corrupt, erased, overlong,
//! foreign or other-game partition (another evader, other starts) must be
//! reported by name, and the greedy pursuit flown instead must match the
//! host's bit for bit. Every build plays a preset from the core's table, the
//! host's presets, so both play the same game.
//!
//! And no panic is reachable from the step path of any board's firmware, at
//! opt-levels "z" and 3, as read from its code.
//!
//! Needs the thumbv7em-none-eabihf and thumbv6m-none-eabi targets and
//! qemu-system-arm (`scripts/setup`).

use corral_core::{
    Actor, ActorMeta, BOARDS, Board, Fixed, Game, GreedyPursuit, LayerSpec, MAX_PURSUERS,
    Placement, Real, Scenario, ScenarioSummary, Starts, Vec2, Vector, WeightType, board, crc32,
    encoded_len, partition_len, preset, write_actor, write_partition,
};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Largest difference allowed in an f32 actor's command component.
const F32_TOLERANCE: f32 = 1e-5;

const INT8: &str = "3v1-greedy-int8";
const RESIDUAL: &str = "3v1-greedy-residual-int8";
const WIDE: &str = "3v1-greedy-wide";
const F32: &str = "3v1-greedy";
/// The game the 3v1 actors were trained for, and every board's build plays.
const THREE_V_ONE: &str = "3v1-greedy";
/// A 4v2 actor distilled from the interceptor and fine-tuned by MAPPO
/// (`--init teacher`), and its int8 export; flown by a build for 4v2.
const DISTILLED: &str = "4v2-nonlinear-distilled";
const DISTILLED_INT8: &str = "4v2-nonlinear-distilled-int8";
const FOUR_V_TWO: &str = "4v2-nonlinear";
/// A 4v2 target-choice actor (`--base target-choice --init teacher`) and its
/// int8 export; flown by a build for 4v2 against greedy evaders.
const CHOOSER: &str = "4v2-greedy-target-choice";
const CHOOSER_INT8: &str = "4v2-greedy-target-choice-int8";
const FOUR_V_TWO_GREEDY: &str = "4v2-greedy";

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn actor_bytes(name: &str) -> Vec<u8> {
    std::fs::read(root().join(format!("firmware/actors/{name}.crla"))).unwrap()
}

/// Whether the test's build for `board` plays the fixed-point game: all but
/// the STM32F405's (the nRF51822 has no FPU; the MPS2 build tests the DSP
/// kernels with the fixed game).
fn fixed(board: &Board) -> bool {
    board.name != "stm32f405"
}

/// Builds the firmware for `board` (the qemu log) and returns its ELF.
fn build(board: &Board) -> PathBuf {
    build_at(board, "z", THREE_V_ONE)
}

/// Every firmware build shares one target directory, so the host's
/// proc-macro crates and the dependencies two boards have in common are
/// built once; the builds take turns, and each ELF is copied out under its
/// board and opt-level before the next build of its target overwrites it.
static BUILDS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// [`build`] at an opt-level (the profile's is "z"), for a game
/// (`CORRAL_SCENARIO`).
fn build_at(board: &Board, opt: &str, game: &str) -> PathBuf {
    let number = if fixed(board) { ",fixed" } else { "" };
    let target = root().join("target/firmware/test");
    let elf = target
        .join("elf")
        .join(format!("{}-{opt}-{game}", board.name));
    let _turn = BUILDS
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let status = Command::new(env!("CARGO"))
        .args(["build", "--release", "--locked", "--target", board.target])
        .args(["--features", &format!("{}{number},qemu", board.name)])
        // Cargo reads firmware/.cargo/config.toml from the directory it runs in.
        .current_dir(root().join("firmware"))
        .env("CARGO_TARGET_DIR", &target)
        .env("CORRAL_SCENARIO", game)
        .env("CARGO_PROFILE_RELEASE_OPT_LEVEL", opt)
        // Host flags from the outer build must not reach the Cortex-M build.
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .status()
        .expect("running cargo for the firmware");
    assert!(
        status.success(),
        "building the {} firmware failed (scripts/setup adds the target)",
        board.name
    );
    // By rename: another test may be booting the copy it replaces.
    let part = elf.with_extension("part");
    std::fs::create_dir_all(elf.parent().unwrap()).unwrap();
    std::fs::copy(
        target.join(board.target).join("release/corral-firmware"),
        &part,
    )
    .unwrap();
    std::fs::rename(&part, &elf).unwrap();
    elf
}

/// Boots `elf` on `board`'s QEMU machine with `partition` (an image's
/// bytes) at the partition's address, or with the partition never written;
/// returns what it printed and whether it exited with success.
fn boot(board: &Board, elf: &Path, partition: Option<&[u8]>, tag: &str) -> (String, bool) {
    let mut qemu = Command::new(root().join("firmware/qemu"));
    qemu.arg(board.name).arg(elf);
    let dir = root().join("target/firmware/partitions");
    std::fs::create_dir_all(&dir).unwrap();
    if let Some(bytes) = partition {
        let file = dir.join(format!("{}-{tag}.bin", board.name));
        std::fs::write(&file, bytes).unwrap();
        qemu.arg(file);
    }
    let out = Command::new("timeout")
        .arg("300")
        .arg(qemu.get_program())
        .args(qemu.get_args())
        .output()
        .expect("running firmware/qemu (scripts/setup installs qemu-system-arm)");
    let text = String::from_utf8(out.stdout).expect("the firmware prints text");
    (
        text + &String::from_utf8_lossy(&out.stderr),
        out.status.success(),
    )
}

fn image(actor: &[u8], board: &Board) -> Vec<u8> {
    let mut out = vec![0; partition_len(board)];
    write_partition(actor, board, &mut out).unwrap();
    out
}

/// One reported episode: the commands per step and pursuer, and its end.
#[derive(Debug, Default, PartialEq)]
struct Episode {
    seed: u64,
    commands: Vec<(usize, usize, Vec2)>,
    steps: usize,
    success: bool,
}

/// The episodes and the error lines of a firmware's output.
fn parse(text: &str) -> (Vec<Episode>, Vec<String>) {
    let (mut episodes, mut errors) = (Vec::new(), Vec::new());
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
            ["error:", ..] => errors.push(line.to_string()),
            _ => panic!("unexpected firmware line {line:?} in {text}"),
        }
    }
    (episodes, errors)
}

/// Who flies the host's pursuers.
enum HostPilot<'a> {
    Actor(&'a Actor<'a>),
    Greedy,
}

/// The same episode played by the core on the host, in number type `S`.
fn host_episode<S: Real>(pilot: &HostPilot<'_>, scenario: &Scenario<S>, seed: u64) -> Episode {
    let mut game = Game::new(scenario, seed).unwrap();
    let n = scenario.pursuers();
    let mut obs = vec![S::ZERO; 64];
    let mut scratch = vec![0.0; 128];
    let mut actions = [S::Vec::ZERO; MAX_PURSUERS];
    let mut e = Episode {
        seed,
        ..Episode::default()
    };
    while !game.state().done() {
        let t = game.state().step();
        match pilot {
            HostPilot::Actor(actor) => {
                for (i, a) in actions[..n].iter_mut().enumerate() {
                    let len = game.observe(i, &mut obs).unwrap();
                    let input: Vec<f32> = obs[..len].iter().map(|v| v.to_f32()).collect();
                    *a = S::Vec::from_vec2(actor.act(&input, &mut scratch).unwrap());
                }
            }
            HostPilot::Greedy => GreedyPursuit::default()
                .act(scenario, game.state(), &mut actions[..n])
                .unwrap(),
        }
        for (i, a) in actions[..n].iter().enumerate() {
            e.commands.push((t, i, a.to_vec2()));
        }
        game.step(&actions[..n]).unwrap();
    }
    e.steps = game.state().step();
    e.success = game.state().success();
    e
}

/// The host's episodes for `seeds` in the board's number type.
fn host(
    board: &Board,
    game: &str,
    pilot: &HostPilot<'_>,
    seeds: impl Iterator<Item = u64>,
) -> Vec<Episode> {
    // The preset the firmware's build script builds.
    let scenario: Scenario = preset(game).unwrap().scenario().unwrap();
    seeds
        .map(|seed| {
            if fixed(board) {
                host_episode(pilot, &scenario.convert::<Fixed>().unwrap(), seed)
            } else {
                host_episode(pilot, &scenario, seed)
            }
        })
        .collect()
}

/// Boots `board`'s firmware with `actor` in its partition and checks every
/// command against the host; returns the firmware's episodes.
fn flies_like_the_host(board: &Board, elf: &Path, actor: &str) -> Vec<Episode> {
    flies_like_the_host_in(board, elf, THREE_V_ONE, actor)
}

/// [`flies_like_the_host`] with a build for `game`.
fn flies_like_the_host_in(board: &Board, elf: &Path, game: &str, actor: &str) -> Vec<Episode> {
    let bytes = actor_bytes(actor);
    let (text, ok) = boot(board, elf, Some(&image(&bytes, board)), actor);
    let (episodes, errors) = parse(&text);
    assert!(
        ok && errors.is_empty(),
        "{} with {actor}: {text}",
        board.name
    );
    assert_eq!(episodes.len(), 3, "{text}");
    let parsed = Actor::parse(&bytes).unwrap();
    let expected = host(
        board,
        game,
        &HostPilot::Actor(&parsed),
        episodes.iter().map(|e| e.seed),
    );
    for (fw, host) in episodes.iter().zip(&expected) {
        if parsed.weight_type() == WeightType::F32 {
            assert_eq!((fw.steps, fw.success), (host.steps, host.success));
            assert_eq!(fw.commands.len(), host.commands.len());
            for ((t, i, a), (_, _, b)) in fw.commands.iter().zip(&host.commands) {
                let d = (*a - *b).abs().max_element();
                assert!(d <= F32_TOLERANCE, "f32 step {t} pursuer {i}: {a} vs {b}");
            }
        } else {
            assert_eq!(fw, host, "{} with {actor}, seed {}", board.name, fw.seed);
        }
    }
    episodes
}

/// Boots `board`'s firmware with a partition it must refuse: the error
/// line names `reason`, and greedy pursuit flies, bit-identical to the host's.
fn refuses(board: &Board, elf: &Path, partition: Option<&[u8]>, tag: &str, reason: &str) {
    let (text, ok) = boot(board, elf, partition, tag);
    let (episodes, errors) = parse(&text);
    assert!(ok, "{} with a {tag} partition: {text}", board.name);
    assert_eq!(errors.len(), 1, "{text}");
    assert!(errors[0].contains(reason), "{tag}: {}", errors[0]);
    let expected = host(
        board,
        THREE_V_ONE,
        &HostPilot::Greedy,
        episodes.iter().map(|e| e.seed),
    );
    assert_eq!(episodes.len(), 3);
    assert_eq!(episodes, expected, "greedy fallback on {}", board.name);
}

/// An actor file with one header byte changed and its checksum made valid
/// again, so only the content check can refuse it.
fn edited_actor(name: &str, at: usize, value: u8) -> Vec<u8> {
    let mut bytes = actor_bytes(name);
    bytes[at] = value;
    let end = bytes.len() - 4;
    let crc = crc32(&bytes[..end]);
    bytes[end..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

#[test]
fn stm32f405_flies_every_actor_and_refuses_bad_partitions() {
    let b = board("stm32f405").unwrap();
    let elf = build(b);
    let int8 = flies_like_the_host(b, &elf, INT8);
    // The same image with another actor swapped into its partition.
    let residual = flies_like_the_host(b, &elf, RESIDUAL);
    assert_ne!(
        int8, residual,
        "the partition's actor was not the one flown"
    );
    flies_like_the_host(b, &elf, WIDE);
    flies_like_the_host(b, &elf, F32);

    let good = image(&actor_bytes(INT8), b);
    let mut corrupt = good.clone();
    corrupt[100] ^= 0x10;
    refuses(
        b,
        &elf,
        Some(&corrupt),
        "corrupt",
        "actor partition is corrupt",
    );
    refuses(b, &elf, None, "erased", "partition is empty");
    let mut overlong = good.clone();
    overlong[8..12].copy_from_slice(&(200_000u32).to_le_bytes());
    refuses(
        b,
        &elf,
        Some(&overlong),
        "overlong",
        "declares a 200000-byte actor",
    );
    let foreign = image(&actor_bytes(INT8), board("nrf51822").unwrap());
    refuses(b, &elf, Some(&foreign), "foreign", "written for board id 2");
    // Trained against the nonlinear evader (byte 13): another game.
    let other_game = image(&edited_actor(INT8, 13, 0), b);
    refuses(b, &elf, Some(&other_game), "other-game", "`evader`");
    // Recorded as trained on uniform starts: the build's preset starts on a
    // ring, so the actor is refused by name; recorded with the ring, it flies.
    let uniform = image(&with_starts(F32, Placement::Uniform), b);
    refuses(b, &elf, Some(&uniform), "uniform-starts", "`placement`");
    let ring = with_starts(F32, preset(THREE_V_ONE).unwrap().params.placement);
    let (text, ok) = boot(b, &elf, Some(&image(&ring, b)), "ring-starts");
    assert!(ok && !text.contains("error:"), "{text}");
}

/// The float actor `name` written again as a format version 7 file that
/// records the 3v1 preset's starts with `placement`.
fn with_starts(name: &str, placement: Placement) -> Vec<u8> {
    let bytes = actor_bytes(name);
    let actor = Actor::parse(&bytes).unwrap();
    assert_eq!(actor.weight_type(), WeightType::F32);
    let mut params = preset(THREE_V_ONE).unwrap().params;
    params.placement = placement;
    let meta = ActorMeta {
        scenario: ScenarioSummary {
            starts: Some(Starts::of(&params)),
            ..actor.meta().scenario
        },
        ..*actor.meta()
    };
    let layers: Vec<_> = (0..actor.layer_count())
        .map(|k| actor.layer(k).unwrap())
        .collect();
    let params: Vec<(Vec<f32>, Vec<f32>)> = layers
        .iter()
        .map(|l| {
            let weights = (0..l.inputs)
                .flat_map(|i| (0..l.outputs).map(move |o| l.weight(i, o)))
                .collect();
            (weights, (0..l.outputs).map(|o| l.bias(o)).collect())
        })
        .collect();
    let specs: Vec<LayerSpec<'_>> = layers
        .iter()
        .zip(&params)
        .map(|(l, (weights, biases))| LayerSpec {
            inputs: l.inputs,
            outputs: l.outputs,
            activation: l.activation,
            weights,
            biases,
        })
        .collect();
    let mut out = vec![0; encoded_len(&meta, &specs)];
    write_actor(&meta, &specs, &mut out).unwrap();
    out
}

/// The distilled 4v2 actor (issue 37) on the STM32F405 built for its game:
/// int8 bit for bit, f32 within the tolerance; and the 3v1 actor, trained
/// for another game, refused there.
#[test]
fn stm32f405_flies_a_distilled_4v2_actor() {
    let b = board("stm32f405").unwrap();
    let elf = build_at(b, "z", FOUR_V_TWO);
    let episodes = flies_like_the_host_in(b, &elf, FOUR_V_TWO, DISTILLED_INT8);
    assert!(episodes.iter().all(|e| e.success), "{episodes:?}");
    flies_like_the_host_in(b, &elf, FOUR_V_TWO, DISTILLED);
    let (text, ok) = boot(b, &elf, Some(&image(&actor_bytes(INT8), b)), "3v1-in-4v2");
    assert!(ok && text.contains("error:"), "{text}");
}

/// The core's target choice onboard: every command of the int8 form bit
/// for bit, of the float form within the tolerance.
#[test]
fn stm32f405_flies_a_target_choice_4v2_actor() {
    let b = board("stm32f405").unwrap();
    let elf = build_at(b, "z", FOUR_V_TWO_GREEDY);
    let episodes = flies_like_the_host_in(b, &elf, FOUR_V_TWO_GREEDY, CHOOSER_INT8);
    assert!(episodes.iter().all(|e| e.success), "{episodes:?}");
    flies_like_the_host_in(b, &elf, FOUR_V_TWO_GREEDY, CHOOSER);
}

#[test]
fn nrf51822_flies_the_int8_actors_in_16_kib() {
    let b = board("nrf51822").unwrap();
    assert_eq!(b.ram.length, 16 * 1024);
    let elf = build(b);
    for actor in [INT8, RESIDUAL, WIDE] {
        flies_like_the_host(b, &elf, actor);
    }
    let mut corrupt = image(&actor_bytes(INT8), b);
    corrupt[2000] ^= 1;
    refuses(
        b,
        &elf,
        Some(&corrupt),
        "corrupt",
        "actor partition is corrupt",
    );
}

#[test]
fn mps2_flies_the_fixed_game_with_the_dsp_kernels() {
    let b = board("mps2-an386").unwrap();
    let elf = build(b);
    for actor in [INT8, WIDE] {
        flies_like_the_host(b, &elf, actor);
    }
}

#[test]
fn the_qemu_script_knows_every_board() {
    let script = std::fs::read_to_string(root().join("firmware/qemu")).unwrap();
    for b in BOARDS {
        let line = script
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{})", b.name)))
            .unwrap_or_else(|| panic!("firmware/qemu has no case for {}", b.name));
        assert!(
            line.contains(&format!("machine={}", b.qemu_machine)),
            "{line}"
        );
        assert!(
            line.contains(&format!("partition={:#010x}", b.partition.origin)),
            "{line}"
        );
    }
}

/// The functions of `elf` and the symbols each branches to directly
/// (`bl`, `b`, conditional branches, `cbz`), from llvm-objdump (rustup's
/// llvm-tools, which scripts/setup adds).
fn call_graph(elf: &Path) -> std::collections::HashMap<String, Vec<String>> {
    let sysroot = Command::new("rustc")
        .args(["--print", "sysroot"])
        .output()
        .unwrap();
    let sysroot = String::from_utf8(sysroot.stdout).unwrap();
    let version =
        String::from_utf8(Command::new("rustc").arg("-vV").output().unwrap().stdout).unwrap();
    let host = version
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .unwrap();
    let objdump = Path::new(sysroot.trim()).join(format!("lib/rustlib/{host}/bin/llvm-objdump"));
    let out = Command::new(&objdump)
        .args(["-d", "--no-show-raw-insn", "-C"])
        .arg(elf)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (rustup component add llvm-tools)",
                objdump.display()
            )
        });
    let text = String::from_utf8(out.stdout).unwrap();
    let mut graph = std::collections::HashMap::<String, Vec<String>>::new();
    let mut current = String::new();
    for line in text.lines() {
        if let Some(name) = line
            .strip_suffix(">:")
            .and_then(|l| l.split_once(" <"))
            .map(|(_, n)| n)
        {
            current = name.to_string();
            graph.entry(current.clone()).or_default();
            continue;
        }
        let mut fields = line.split('\t');
        let (Some(_), Some(op)) = (fields.next(), fields.next()) else {
            continue;
        };
        let branch = op.starts_with('b') && !op.starts_with("bic") && !op.starts_with("bf");
        if !(branch || op.starts_with("cb")) {
            continue;
        }
        // Calls and tail calls enter a function at its start; a target inside
        // another function is not code flow but the padding between two
        // functions decoded as a branch (0xd4d4 reads as `bmi`).
        if let Some((target, _)) = line.rsplit_once('<').and_then(|(_, t)| t.split_once('>'))
            && !target.contains("+0x")
            && target != current
        {
            graph.get_mut(&current).unwrap().push(target.to_string());
        }
    }
    graph
}

/// The panic entries reachable from the function whose name contains
/// `root`, not looking into functions whose names contain `cut`, each with
/// the path that reaches it.
fn reachable_panics(
    graph: &std::collections::HashMap<String, Vec<String>>,
    root: &str,
    cut: Option<&str>,
) -> Vec<String> {
    let is_panic = |n: &str| {
        n.contains("panic")
            || n.contains("unwind")
            || n.contains("slice_index_fail")
            || n.contains("unwrap_failed")
    };
    let start = graph
        .keys()
        .find(|k| k.contains(root))
        .unwrap_or_else(|| panic!("no {root}"));
    let mut parent = std::collections::HashMap::new();
    let mut todo = vec![start.clone()];
    parent.insert(start.clone(), String::new());
    let mut found = Vec::new();
    while let Some(f) = todo.pop() {
        if is_panic(&f) {
            let mut path = vec![f.clone()];
            while let Some(p) = parent.get(path.last().unwrap()).filter(|p| !p.is_empty()) {
                path.push(p.clone());
            }
            found.push(path.join(" <- "));
            continue;
        }
        for next in graph.get(&f).into_iter().flatten() {
            if cut.is_some_and(|c| next.contains(c)) || parent.contains_key(next) {
                continue;
            }
            parent.insert(next.clone(), f.clone());
            todo.push(next.clone());
        }
    }
    found
}

#[test]
fn no_panic_is_reachable_from_the_step_path() {
    for b in BOARDS {
        for opt in ["z", "3"] {
            let graph = call_graph(&build_at(&b, opt, THREE_V_ONE));
            // Errors are logged through `log::error`, whose formatting may
            // check its own bounds; everything else the step calls is here.
            let found = reachable_panics(&graph, "play::step", Some("log::error"));
            assert!(
                found.is_empty(),
                "{} at opt-level {opt}:\n{}",
                b.name,
                found.join("\n")
            );
            // The reading sees panics where they are: the boot path parses.
            assert!(
                !reachable_panics(&graph, "__cortex_m_rt_main", None).is_empty(),
                "{} at opt-level {opt}: no panic found anywhere",
                b.name
            );
        }
    }
}
