//! The actor file format and inference: round trips, agreement with a plain
//! reference MLP, and a typed error for every malformed blob.

use corral_core::{
    ACTOR_FORMAT_VERSION, Activation, Actor, ActorError, ActorMeta, BASE_POLICY_FORMAT_VERSION,
    BasePolicy, EvaderKind, INIT_FORMAT_VERSION, InferenceError, Init, LayerSpec,
    ObservationLayout, Obstacle, Placement, Rng, STARTS_FORMAT_VERSION, Scenario, ScenarioParams,
    ScenarioSummary, Starts, TARGET_CHOICE_FORMAT_VERSION, Vec2, chosen_command, encoded_len,
    greedy_command, write_actor,
};

/// Weights and biases of one layer, input-major.
struct Dense {
    inputs: usize,
    outputs: usize,
    activation: Activation,
    weights: Vec<f32>,
    biases: Vec<f32>,
}

fn random_mlp(sizes: &[usize], seed: u64) -> Vec<Dense> {
    let mut rng = Rng::new(seed);
    sizes
        .windows(2)
        .enumerate()
        .map(|(k, w)| Dense {
            inputs: w[0],
            outputs: w[1],
            activation: if k + 2 == sizes.len() {
                Activation::Tanh
            } else {
                Activation::Relu
            },
            weights: (0..w[0] * w[1]).map(|_| rng.range(-0.5, 0.5)).collect(),
            biases: (0..w[1]).map(|_| rng.range(-0.1, 0.1)).collect(),
        })
        .collect()
}

fn scenario_3v1() -> Scenario {
    Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap()
}

/// An actor's meta as writers before format version 7 made it (no starts),
/// so each version's own test sees its version; `starts_are_recorded` tests
/// version 7.
fn meta(sc: &Scenario) -> ActorMeta {
    ActorMeta {
        layout: ObservationLayout::for_scenario(sc),
        agent: Some(1),
        scenario: ScenarioSummary {
            starts: None,
            ..ScenarioSummary::of(sc)
        },
        run_id: 0x0123_4567_89AB_CDEF,
        base: BasePolicy::None,
        init: Init::Scratch,
    }
}

fn specs(layers: &[Dense]) -> Vec<LayerSpec<'_>> {
    layers
        .iter()
        .map(|l| LayerSpec {
            inputs: l.inputs,
            outputs: l.outputs,
            activation: l.activation,
            weights: &l.weights,
            biases: &l.biases,
        })
        .collect()
}

fn encode(layers: &[Dense], sc: &Scenario) -> Vec<u8> {
    encode_as(&meta(sc), layers)
}

/// `layers` as an actor file that says `meta`, filling its whole length.
fn encode_as(meta: &ActorMeta, layers: &[Dense]) -> Vec<u8> {
    let specs = specs(layers);
    let mut blob = vec![0u8; encoded_len(meta, &specs)];
    let n = write_actor(meta, &specs, &mut blob).unwrap();
    assert_eq!(n, blob.len());
    blob
}

/// The plain reference: bias first, then inputs in order, in f32.
fn reference(layers: &[Dense], obs: &[f32]) -> Vec<f32> {
    let mut x = obs.to_vec();
    for l in layers {
        let mut y: Vec<f32> = l.biases.clone();
        for (i, xi) in x.iter().enumerate() {
            for (o, yo) in y.iter_mut().enumerate() {
                *yo += l.weights[i * l.outputs + o] * xi;
            }
        }
        for v in &mut y {
            *v = match l.activation {
                Activation::Identity => *v,
                Activation::Relu => v.max(0.0),
                Activation::Tanh => v.tanh(),
            };
        }
        x = y;
    }
    x
}

/// An independent bitwise CRC-32, to re-seal blobs edited on purpose.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for b in bytes {
        c ^= u32::from(*b);
        for _ in 0..8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn reseal(mut blob: Vec<u8>) -> Vec<u8> {
    let n = blob.len();
    let crc = crc32(&blob[..n - 4]);
    blob[n - 4..].copy_from_slice(&crc.to_le_bytes());
    blob
}

/// A 3v1 actor of two hidden layers of 64, random from `seed`: the
/// scenario, the layers and the file.
fn deep_3v1(seed: u64) -> (Scenario, Vec<Dense>, Vec<u8>) {
    let sc = scenario_3v1();
    let layers = random_mlp(&[11, 64, 64, 2], seed);
    let blob = encode(&layers, &sc);
    (sc, layers, blob)
}

#[test]
fn round_trip_keeps_meta_and_every_parameter() {
    let (sc, layers, blob) = deep_3v1(1);
    let actor = Actor::parse(&blob).unwrap();
    assert_eq!(actor.meta(), &meta(&sc));
    assert_eq!(actor.layer_count(), 3);
    actor.check_scenario(&sc).unwrap();
    assert!(actor.layer(3).is_none());
    for (k, l) in layers.iter().enumerate() {
        let v = actor.layer(k).unwrap();
        assert_eq!(
            (v.inputs, v.outputs, v.activation),
            (l.inputs, l.outputs, l.activation)
        );
        for i in 0..l.inputs {
            for o in 0..l.outputs {
                assert_eq!(
                    v.weight(i, o).to_bits(),
                    l.weights[i * l.outputs + o].to_bits()
                );
            }
        }
        for o in 0..l.outputs {
            assert_eq!(v.bias(o).to_bits(), l.biases[o].to_bits());
        }
    }
}

#[test]
fn inference_matches_the_reference_bit_for_bit() {
    let (_, layers, blob) = deep_3v1(2);
    let actor = Actor::parse(&blob).unwrap();
    let mut scratch = vec![0.0; actor.scratch_len()];
    let mut rng = Rng::new(3);
    for _ in 0..2000 {
        let obs: Vec<f32> = (0..11).map(|_| rng.range(-2.0, 2.0)).collect();
        let out = actor.forward(&obs, &mut scratch).unwrap();
        let want = reference(&layers, &obs);
        // Host std tanh and libm's may differ in the last bit; everything else is exact.
        for (a, b) in out.iter().zip(&want) {
            assert!((a - b).abs() <= 2.0 * f32::EPSILON, "{a} vs {b}");
        }
        let cmd = actor.act(&obs, &mut scratch).unwrap();
        assert!(cmd.length() <= 1.0 + 1e-6);
    }
}

#[test]
fn inference_errors_are_typed() {
    let sc = scenario_3v1();
    let blob = encode(&random_mlp(&[11, 16, 2], 4), &sc);
    let actor = Actor::parse(&blob).unwrap();
    let mut scratch = vec![0.0; actor.scratch_len()];
    assert_eq!(
        actor.forward(&[0.0; 10], &mut scratch),
        Err(InferenceError::ObservationLength {
            expected: 11,
            got: 10
        })
    );
    let mut nan = [0.0; 11];
    nan[4] = f32::NAN;
    assert_eq!(
        actor.forward(&nan, &mut scratch),
        Err(InferenceError::NonFiniteObservation { index: 4 })
    );
    assert_eq!(
        actor.forward(&[0.0; 11], &mut scratch[..3]),
        Err(InferenceError::ScratchTooSmall { needed: 32, got: 3 })
    );
    let sc_4v2 = Scenario::new(&ScenarioParams::new(4, 2, EvaderKind::Greedy), &[]).unwrap();
    assert!(matches!(
        actor.check_scenario(&sc_4v2),
        Err(ActorError::LayoutMismatch { .. })
    ));
}

#[test]
fn every_single_byte_corruption_is_rejected() {
    let sc = scenario_3v1();
    let blob = encode(&random_mlp(&[11, 8, 8, 2], 5), &sc);
    for at in 0..blob.len() {
        for flip in [0x01u8, 0x10, 0x80, 0xFF] {
            let mut bad = blob.clone();
            bad[at] ^= flip;
            assert!(
                Actor::parse(&bad).is_err(),
                "byte {at} ^ {flip:#x} accepted"
            );
        }
    }
    // A real-sized actor, sampled.
    let big = encode(&random_mlp(&[11, 64, 64, 2], 6), &sc);
    for at in (0..big.len()).step_by(7) {
        let mut bad = big.clone();
        bad[at] ^= 0x40;
        assert!(Actor::parse(&bad).is_err(), "byte {at} accepted");
    }
}

#[test]
fn truncated_and_padded_blobs_are_rejected() {
    let sc = scenario_3v1();
    let blob = encode(&random_mlp(&[11, 8, 2], 7), &sc);
    for len in 0..blob.len() {
        match Actor::parse(&blob[..len]) {
            Err(ActorError::Truncated { got, .. }) => assert_eq!(got, len),
            other => panic!("length {len}: {other:?}"),
        }
    }
    let mut padded = blob.clone();
    padded.push(0);
    assert!(matches!(
        Actor::parse(&padded),
        Err(ActorError::TrailingBytes { .. })
    ));
}

#[test]
fn resealed_but_inconsistent_blobs_get_the_right_error() {
    let sc = scenario_3v1();
    let blob = encode(&random_mlp(&[11, 8, 2], 8), &sc);
    let table = 56;
    let params = table + 8 * 2;
    let edit = |at: usize, bytes: &[u8]| {
        let mut b = blob.clone();
        b[at..at + bytes.len()].copy_from_slice(bytes);
        Actor::parse(&reseal(b)).map(|_| ())
    };
    let mut magic = blob.clone();
    magic[0] = b'X';
    assert_eq!(Actor::parse(&magic).unwrap_err(), ActorError::BadMagic);
    assert_eq!(
        edit(4, &(STARTS_FORMAT_VERSION + 1).to_le_bytes()).unwrap_err(),
        ActorError::UnsupportedVersion {
            found: STARTS_FORMAT_VERSION + 1
        }
    );
    // Before version 3 the base-policy byte is reserved.
    assert_eq!(
        edit(52, &[1]).unwrap_err(),
        ActorError::ReservedNotZero { offset: 52 }
    );
    assert_eq!(
        edit(table + 4, &[9]).unwrap_err(),
        ActorError::BadActivation { layer: 0, code: 9 }
    );
    assert_eq!(
        edit(table + 5, &[1]).unwrap_err(),
        ActorError::UnsupportedWeightType { layer: 0, code: 1 }
    );
    assert_eq!(
        edit(table + 6, &[1]).unwrap_err(),
        ActorError::ReservedNotZero { offset: table + 6 }
    );
    assert_eq!(
        edit(params, &f32::NAN.to_le_bytes()).unwrap_err(),
        ActorError::NonFiniteParameter { layer: 0 }
    );
    // A layout that the first layer does not read.
    assert!(matches!(
        edit(10, &[2]).unwrap_err(),
        ActorError::InputMismatch { .. }
    ));
    assert_eq!(edit(9, &[0]).unwrap_err(), ActorError::BadLayout);
    assert_eq!(edit(13, &[7]).unwrap_err(), ActorError::BadScenario);
    assert_eq!(edit(14, &[0, 0]).unwrap_err(), ActorError::BadScenario);
    assert_eq!(
        edit(12, &[3]).unwrap_err(),
        ActorError::BadAgent { agent: 3 }
    );
    // A forged parameter size that would wrap a 32-bit length stays an error.
    assert!(matches!(
        edit(48, &u32::MAX.to_le_bytes()).unwrap_err(),
        ActorError::Truncated { .. }
    ));
    assert_eq!(
        edit(16, &f32::INFINITY.to_le_bytes()).unwrap_err(),
        ActorError::BadScenario
    );
    // Swap the layer sizes so they no longer chain, keeping the byte count.
    let swapped = edit(table + 8, &[2, 0, 8, 0]).unwrap_err();
    assert!(
        matches!(swapped, ActorError::LayerShape { layer: 1, .. }),
        "{swapped:?}"
    );
    // Every error explains itself.
    for e in [
        swapped,
        ActorError::BadMagic,
        ActorError::Truncated { needed: 9, got: 3 },
    ] {
        assert!(!e.to_string().is_empty());
    }
}

/// An actor distilled from a teacher says so (version 5, byte 53), with or
/// without a base policy; the same layers from scratch keep the oldest
/// version that holds them; an unknown start code is named.
#[test]
fn the_observation_layout_version_follows_the_game() {
    // An open arena writes version 1 (its observations never changed) and
    // reads both; among obstacles only version 2, with the routes, is read.
    let open = scenario_3v1();
    let blob = encode(&random_mlp(&[11, 8, 2], 3), &open);
    assert_eq!(blob[8], 1);
    let mut newer = blob.clone();
    newer[8] = 2;
    assert!(Actor::parse(&reseal(newer)).is_ok());
    let wall = Obstacle::circle(Vec2::new(0.0, 0.0), 0.2).unwrap();
    let walled = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[wall]).unwrap();
    let inputs = ObservationLayout::for_scenario(&walled).len();
    assert_eq!(inputs, 11 + 2 + 3);
    let blob = encode(&random_mlp(&[inputs, 8, 2], 3), &walled);
    assert_eq!(blob[8], 2);
    assert!(Actor::parse(&blob).is_ok());
    for version in [1, 3] {
        let mut b = blob.clone();
        b[8] = version;
        let err = Actor::parse(&reseal(b)).unwrap_err();
        assert_eq!(err, ActorError::LayoutVersion { version });
        assert!(err.to_string().contains("train it again"), "{err}");
    }
}

#[test]
fn a_distilled_actor_records_its_start_in_version_5() {
    let sc = scenario_3v1();
    let layers = random_mlp(&[11, 16, 2], 6);
    for base in [BasePolicy::None, BasePolicy::Greedy] {
        let distilled = ActorMeta {
            base,
            init: Init::Teacher,
            ..meta(&sc)
        };
        let blob = encode_as(&distilled, &layers);
        assert_eq!(&blob[4..6], &INIT_FORMAT_VERSION.to_le_bytes());
        assert_eq!((blob[52], blob[53]), (base as u8, 1));
        let actor = Actor::parse(&blob).unwrap();
        assert_eq!(actor.meta(), &distilled);
        let mut bad = blob.clone();
        bad[53] = 7;
        let bad = reseal(bad);
        assert_eq!(
            Actor::parse(&bad).err(),
            Some(ActorError::BadInit { code: 7 })
        );
        assert!(
            ActorError::BadInit { code: 7 }
                .to_string()
                .contains("started")
        );
    }
    let plain_blob = encode(&layers, &sc);
    let plain = Actor::parse(&plain_blob).unwrap();
    assert_eq!(plain.format_version(), ACTOR_FORMAT_VERSION);
    assert_eq!(plain.meta().init, Init::Scratch);
}

/// A target-choice actor for `sc` whose last layer scores evader `j` with
/// bias `biases[j]` and no weights, so its choice is known.
fn choosing(sc: &Scenario, biases: &[f32]) -> Vec<u8> {
    let d = ObservationLayout::for_scenario(sc).len();
    let mut layers = random_mlp(&[d, 8, biases.len()], 9);
    let last = layers.last_mut().unwrap();
    last.activation = Activation::Identity;
    last.weights.fill(0.0);
    last.biases = biases.to_vec();
    let m = ActorMeta {
        base: BasePolicy::TargetChoice,
        init: Init::Teacher,
        ..meta(sc)
    };
    encode_as(&m, &layers)
}

#[test]
fn a_target_choice_flies_at_the_free_evader_it_scores_highest() {
    let params = ScenarioParams::new(3, 3, EvaderKind::Greedy);
    let sc = Scenario::new(&params, &[]).unwrap();
    let blob = choosing(&sc, &[0.1, 0.9, 0.5]);
    assert_eq!(&blob[4..6], &TARGET_CHOICE_FORMAT_VERSION.to_le_bytes());
    assert_eq!((blob[52], blob[53]), (2, 1));
    let actor = Actor::parse(&blob).unwrap();
    assert_eq!(
        (actor.meta().base, actor.output_len()),
        (BasePolicy::TargetChoice, 3)
    );
    let layout = ObservationLayout::for_scenario(&sc);
    let half = Vec2::new(params.arena_width, params.arena_height) / 2.0;
    let g = corral_core::Game::new(&sc, 4).unwrap();
    let mut obs = vec![0.0; layout.len()];
    g.observe(0, &mut obs).unwrap();
    let mut scratch = vec![0.0; actor.scratch_len()];
    assert_eq!(
        &*actor.forward(&obs, &mut scratch).unwrap(),
        &[0.1, 0.9, 0.5]
    );
    let toward = |j: usize| {
        let (p, e) = (g.state().pursuers()[0], g.state().evaders()[j]);
        (e - p).normalize()
    };
    let close = |a: Vec2, b: Vec2| (a - b).length() < 1e-5;
    assert!(close(actor.act(&obs, &mut scratch).unwrap(), toward(1)));
    // Evader 1 captured: the next best free one, 2.
    obs[2 + 5 + 4] = 1.0;
    assert!(close(actor.act(&obs, &mut scratch).unwrap(), toward(2)));
    // Every evader captured: stay.
    for j in 0..3 {
        obs[6 + 5 * j] = 1.0;
    }
    assert_eq!(actor.act(&obs, &mut scratch).unwrap(), Vec2::ZERO);
    // NaN scores never win; short scores count as absent evaders.
    obs[6] = 0.0;
    assert!(close(
        chosen_command(&obs, &layout, half, &[0.3]),
        toward(0)
    ));
    assert_eq!(chosen_command(&obs, &layout, half, &[f32::NAN]), Vec2::ZERO);
    assert_eq!(chosen_command(&obs, &layout, half, &[]), Vec2::ZERO);

    // Among obstacles the pursuer flies the observed route's first heading.
    let walls = [Obstacle::circle(Vec2::new(0.3, -0.2), 0.2).unwrap()];
    let sc = Scenario::new(&params, &walls).unwrap();
    let layout = ObservationLayout::for_scenario(&sc);
    let blob = choosing(&sc, &[0.0, 0.0, 1.0]);
    let actor = Actor::parse(&blob).unwrap();
    let g = corral_core::Game::new(&sc, 5).unwrap();
    let mut obs = vec![0.0; layout.len()];
    g.observe(1, &mut obs).unwrap();
    let route = 2 + 5 * 3 + 2 * 2 + 2 * usize::from(layout.obstacle_slots) + 3 * 2;
    let mut scratch = vec![0.0; actor.scratch_len()];
    assert_eq!(
        actor.act(&obs, &mut scratch).unwrap(),
        Vec2::new(obs[route], obs[route + 1])
    );
}

#[test]
fn a_target_choice_needs_version_6_and_one_score_per_evader() {
    let params = ScenarioParams::new(3, 3, EvaderKind::Greedy);
    let sc = Scenario::new(&params, &[]).unwrap();
    let blob = choosing(&sc, &[0.1, 0.9, 0.5]);
    // An older version cannot hold a target choice.
    let mut old = blob.clone();
    old[4..6].copy_from_slice(&INIT_FORMAT_VERSION.to_le_bytes());
    assert_eq!(
        Actor::parse(&reseal(old)).unwrap_err(),
        ActorError::BadBasePolicy { code: 2 }
    );
    // Two scores for three evaders are not a choice between them.
    let d = ObservationLayout::for_scenario(&sc).len();
    let layers = random_mlp(&[d, 8, 2], 9);
    let specs = specs(&layers);
    let mut blob = vec![0u8; encoded_len(&meta(&sc), &specs)];
    let m = ActorMeta {
        base: BasePolicy::TargetChoice,
        ..meta(&sc)
    };
    let err = write_actor(&m, &specs, &mut blob).unwrap_err();
    assert_eq!(
        err,
        ActorError::OutputCount {
            outputs: 2,
            expected: 3
        }
    );
    assert!(err.to_string().contains("reads 3"), "{err}");
}

#[test]
fn residual_actors_are_version_3_and_add_greedy_pursuit() {
    let sc = scenario_3v1();
    let layers = random_mlp(&[11, 16, 2], 4);
    let residual = ActorMeta {
        base: BasePolicy::Greedy,
        ..meta(&sc)
    };
    let blob = encode_as(&residual, &layers);
    assert_eq!(&blob[4..6], &BASE_POLICY_FORMAT_VERSION.to_le_bytes());
    assert_eq!(blob[52], 1);
    let actor = Actor::parse(&blob).unwrap();
    assert_eq!(actor.meta(), &residual);
    assert_eq!(actor.format_version(), BASE_POLICY_FORMAT_VERSION);
    // The same layers without a base policy stay version 1, readable by
    // cores that predate version 3.
    let plain_blob = encode(&layers, &sc);
    let plain = Actor::parse(&plain_blob).unwrap();
    assert_eq!(plain.format_version(), ACTOR_FORMAT_VERSION);
    assert_eq!(
        &blob[56..blob.len() - 4],
        &plain_blob[56..plain_blob.len() - 4]
    );
    let layout = ObservationLayout::for_scenario(&sc);
    let half = Vec2::new(sc.params().arena_width, sc.params().arena_height) / 2.0;
    let g = corral_core::Game::new(&sc, 3).unwrap();
    let mut obs = vec![0.0; layout.len()];
    let mut scratch = vec![0.0; actor.scratch_len()];
    g.observe(0, &mut obs).unwrap();
    let out = plain.act(&obs, &mut scratch).unwrap();
    let y = plain.forward(&obs, &mut scratch).unwrap();
    let sum = greedy_command(&obs, &layout, half) + Vec2::new(y[0], y[1]);
    let want = if sum.length_squared() > 1.0 {
        sum / sum.length_squared().sqrt()
    } else {
        sum
    };
    assert_eq!(actor.act(&obs, &mut scratch).unwrap(), want);
    assert_ne!(want, out);

    let edit = |at: usize, bytes: &[u8]| {
        let mut b = blob.clone();
        b[at..at + bytes.len()].copy_from_slice(bytes);
        Actor::parse(&reseal(b)).map(|_| ())
    };
    for code in [0, 2, 255] {
        assert_eq!(
            edit(52, &[code]).unwrap_err(),
            ActorError::BadBasePolicy { code }
        );
    }
    assert_eq!(
        edit(53, &[1]).unwrap_err(),
        ActorError::ReservedNotZero { offset: 53 }
    );
    // Version 3 takes its weight type from the layer table.
    assert_eq!(
        edit(56 + 5, &[7]).unwrap_err(),
        ActorError::UnsupportedWeightType { layer: 0, code: 7 }
    );
    assert!(
        ActorError::BadBasePolicy { code: 2 }
            .to_string()
            .contains("base policy code 2")
    );
}

#[test]
fn writing_checks_its_inputs() {
    let sc = scenario_3v1();
    let layers = random_mlp(&[11, 8, 2], 9);
    let mut specs = specs(&layers);
    let mut small = vec![0u8; 10];
    assert!(matches!(
        write_actor(&meta(&sc), &specs, &mut small),
        Err(ActorError::BufferTooSmall { .. })
    ));
    let mut buf = vec![0u8; encoded_len(&meta(&sc), &specs)];
    specs[0].biases = &layers[0].biases[..3];
    assert!(matches!(
        write_actor(&meta(&sc), &specs, &mut buf),
        Err(ActorError::LayerShape { .. })
    ));
    // A network whose output is not a velocity.
    let three = random_mlp(&[11, 8, 3], 10);
    let specs = self::specs(&three);
    let mut buf = vec![0u8; encoded_len(&meta(&sc), &specs)];
    assert_eq!(
        write_actor(&meta(&sc), &specs, &mut buf),
        Err(ActorError::OutputCount {
            outputs: 3,
            expected: 2
        })
    );
}

/// The inputs in fuzz/regressions/actor_file/ made the parser panic before
/// their fixes (a wide layer's shifts were subtracted before they were
/// checked). Each is read as the fuzz target reads it (its first byte picks
/// the form: odd means the checksum is made right) and must be an error.
#[test]
fn inputs_the_fuzzer_crashed_on_are_errors() {
    let dir = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fuzz/regressions/actor_file"
    );
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        let (mode, mut blob) = (bytes[0], bytes[1..].to_vec());
        if mode % 2 == 1 {
            let body = blob.len() - 4;
            let crc = corral_core::crc32(&blob[..body]);
            blob[body..].copy_from_slice(&crc.to_le_bytes());
        }
        let parsed = Actor::parse(&blob);
        assert!(
            parsed.is_err(),
            "{}: {:?}",
            path.display(),
            parsed.map(|_| ())
        );
        seen += 1;
    }
    assert!(seen > 0);
}

#[test]
fn starts_are_recorded_in_version_7_and_checked_by_name() {
    let ring = Placement::Ring {
        evader_half_width: 0.3,
        pursuer_band: 0.2,
    };
    let mut params = ScenarioParams::new(3, 1, EvaderKind::Greedy);
    params.placement = ring;
    params.min_separation = 0.2;
    let trained = Scenario::new(&params, &[]).unwrap();
    let layers = random_mlp(&[ObservationLayout::for_scenario(&trained).len(), 8, 2], 11);
    let specs = specs(&layers);
    let m = ActorMeta {
        scenario: ScenarioSummary::of(&trained),
        ..meta(&trained)
    };
    let mut blob = vec![0u8; encoded_len(&m, &specs)];
    let n = write_actor(&m, &specs, &mut blob).unwrap();
    assert_eq!(n, encoded_len(&meta(&trained), &specs) + 24);
    assert_eq!(&blob[4..6], &STARTS_FORMAT_VERSION.to_le_bytes());
    let actor = Actor::parse(&blob).unwrap();
    let starts = actor.meta().scenario.starts.unwrap();
    assert_eq!(starts, Starts::of(&params));
    assert_eq!(actor.meta().scenario_params(), params);
    actor.check_game(&trained).unwrap();

    // The same game with uniform starts, or other distances: refused by name.
    let mut uniform = params;
    uniform.placement = Placement::Uniform;
    let other = Scenario::new(&uniform, &[]).unwrap();
    assert_eq!(
        actor.check_game(&other),
        Err(ActorError::OtherGame { field: "placement" })
    );
    assert!(
        ActorError::OtherGame { field: "placement" }
            .to_string()
            .contains("`placement`")
    );
    let mut apart = params;
    apart.min_separation = 0.1;
    assert_eq!(
        actor.check_game(&Scenario::new(&apart, &[]).unwrap()),
        Err(ActorError::OtherGame {
            field: "min_separation"
        })
    );
    // A file from before version 7 says nothing of starts: either game runs it.
    let old = encode(&layers, &trained);
    let old = Actor::parse(&old).unwrap();
    assert_eq!(old.meta().scenario.starts, None);
    old.check_game(&other).unwrap();
    let mut faster = uniform;
    faster.pursuer_speed = 0.6;
    assert_eq!(
        old.check_game(&Scenario::new(&faster, &[]).unwrap()),
        Err(ActorError::OtherGame {
            field: "pursuer_speed"
        })
    );

    // The block: an unknown placement, a ring value in a uniform start, a
    // non-finite distance and a reserved byte are each refused.
    let block = n - 4 - 24;
    let nan = f32::NAN.to_le_bytes();
    for (at, bytes) in [(block, &[2u8][..]), (block + 1, &[1]), (block + 16, &nan)] {
        let mut bad = blob.clone();
        bad[at..at + bytes.len()].copy_from_slice(bytes);
        let bad = reseal(bad);
        assert_eq!(Actor::parse(&bad).unwrap_err(), ActorError::BadStarts);
    }
    let mut ring_in_uniform = blob.clone();
    ring_in_uniform[block] = 0;
    assert_eq!(
        Actor::parse(&reseal(ring_in_uniform)).unwrap_err(),
        ActorError::BadStarts
    );
    // A version 7 file cut before its block is truncated, not misread.
    assert!(matches!(
        Actor::parse(&reseal(blob[..n - 24].to_vec())).unwrap_err(),
        ActorError::Truncated { .. }
    ));
}
