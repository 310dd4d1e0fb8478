//! int8 actors: round trips of format version 2, integer inference against a
//! float reference of the same quantised model, and a typed error for every
//! malformed int8 blob; the same for their wide form (version 4), and the
//! wide requantisation against exact rounding.

use corral_core::{
    Activation, Actor, ActorError, ActorMeta, BasePolicy, Channel, EvaderKind,
    INT8_ACTOR_FORMAT_VERSION, Init, Int8LayerSpec, ObservationLayout, Rng, Scenario,
    ScenarioParams, ScenarioSummary, TensorQuant, WIDE_ACTOR_FORMAT_VERSION, WeightType,
    encoded_len_int8, quantize, quantize_multiplier, requantize_wide, widen_int8_actor,
    widened_len, write_int8_actor,
};

/// A random quantised MLP: weights, channels and tensors of each layer.
struct Model {
    sizes: Vec<usize>,
    tensors: Vec<TensorQuant>,
    weights: Vec<Vec<i8>>,
    channels: Vec<Vec<Channel>>,
}

fn random_model(sizes: &[usize], seed: u64) -> Model {
    let mut rng = Rng::new(seed);
    let tensors: Vec<TensorQuant> = (0..sizes.len())
        .map(|k| TensorQuant {
            scale: rng.range(0.005, 0.05),
            // Hidden (ReLU) tensors start at zero, like calibrated ones.
            zero_point: if k == 0 || k + 1 == sizes.len() {
                (rng.range(-20.0, 20.0)) as i32
            } else {
                -128
            },
        })
        .collect();
    let mut weights = Vec::new();
    let mut channels = Vec::new();
    for (k, w) in sizes.windows(2).enumerate() {
        weights.push(
            (0..w[0] * w[1])
                .map(|_| rng.range(-127.0, 127.0) as i8)
                .collect(),
        );
        channels.push(
            (0..w[1])
                .map(|_| {
                    let s_w = rng.range(0.2, 1.0) / 127.0 / (w[0] as f32).sqrt();
                    let s = f64::from(tensors[k].scale) * f64::from(s_w);
                    let (multiplier, shift) =
                        quantize_multiplier(s / f64::from(tensors[k + 1].scale));
                    Channel {
                        bias: (rng.range(-0.2, 0.2) / s as f32) as i32,
                        multiplier,
                        shift,
                        weight_scale_bits: s_w.to_bits(),
                    }
                })
                .collect(),
        );
    }
    Model {
        sizes: sizes.to_vec(),
        tensors,
        weights,
        channels,
    }
}

fn scenario_3v1() -> Scenario {
    Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap()
}

fn specs(m: &Model, last: Activation) -> Vec<Int8LayerSpec<'_>> {
    (0..m.sizes.len() - 1)
        .map(|k| Int8LayerSpec {
            inputs: m.sizes[k],
            outputs: m.sizes[k + 1],
            activation: if k + 2 == m.sizes.len() {
                last
            } else {
                Activation::Relu
            },
            input: m.tensors[k],
            output: m.tensors[k + 1],
            channels: &m.channels[k],
            weights: &m.weights[k],
        })
        .collect()
}

fn encode(m: &Model, last: Activation) -> Vec<u8> {
    let sc = scenario_3v1();
    let meta = ActorMeta {
        layout: ObservationLayout::for_scenario(&sc),
        agent: None,
        // As before format version 7: the int8 versions' own layout.
        scenario: ScenarioSummary {
            starts: None,
            ..ScenarioSummary::of(&sc)
        },
        run_id: 5,
        base: BasePolicy::None,
        init: Init::Scratch,
    };
    let specs = specs(m, last);
    let mut blob = vec![0; encoded_len_int8(&meta, &specs)];
    let n = write_int8_actor(&meta, &specs, &mut blob).unwrap();
    assert_eq!(n, blob.len());
    blob
}

/// Float reference: dequantised parameters, f64 sums, every layer's output
/// rounded to its int8 grid; the last layer's output before activation.
fn reference(m: &Model, obs: &[f32]) -> Vec<f64> {
    let t0 = m.tensors[0];
    let mut x: Vec<f64> = obs
        .iter()
        .map(|v| {
            let q = i32::from(quantize(*v, t0.scale, t0.zero_point));
            f64::from(t0.scale) * f64::from(q - t0.zero_point)
        })
        .collect();
    for k in 0..m.sizes.len() - 1 {
        let (ni, no) = (m.sizes[k], m.sizes[k + 1]);
        let (s_in, out) = (f64::from(m.tensors[k].scale), m.tensors[k + 1]);
        let hidden = k + 2 < m.sizes.len();
        x = (0..no)
            .map(|o| {
                let c = m.channels[k][o];
                let s_w = f64::from(c.weight_scale());
                let y = (0..ni).fold(f64::from(c.bias) * s_in * s_w, |s, i| {
                    s + s_w * f64::from(m.weights[k][i * no + o]) * x[i]
                });
                let low = if hidden { out.zero_point } else { -128 };
                let q =
                    ((y / f64::from(out.scale)).round() as i32 + out.zero_point).clamp(low, 127);
                f64::from(out.scale) * f64::from(q - out.zero_point)
            })
            .collect();
    }
    x
}

/// The models the inference tests run, by seed and layer sizes.
const MODELS: [(u64, &[usize]); 3] = [(1, &[11, 64, 64, 2]), (2, &[11, 7, 2]), (3, &[11, 2])];

#[test]
fn integer_inference_is_within_one_step_of_the_float_reference() {
    for &(seed, sizes) in &MODELS {
        let m = random_model(sizes, seed);
        let blob = encode(&m, Activation::Identity);
        let actor = Actor::parse(&blob).unwrap();
        assert_eq!(actor.weight_type(), WeightType::Int8);
        assert_eq!(&blob[4..6], &INT8_ACTOR_FORMAT_VERSION.to_le_bytes());
        let step = f64::from(m.tensors[sizes.len() - 1].scale);
        let mut scratch = vec![0.0; actor.scratch_len()];
        let mut rng = Rng::new(seed);
        let mut exact = 0;
        for _ in 0..2000 {
            let obs: Vec<f32> = (0..11).map(|_| rng.range(-2.0, 2.0)).collect();
            let got = actor.forward(&obs, &mut scratch).unwrap();
            let want = reference(&m, &obs);
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (f64::from(*g) - w).abs() <= step * 1.0001,
                    "{sizes:?}: {g} vs {w}"
                );
                exact += usize::from((f64::from(*g) - w).abs() < step * 1e-3);
            }
        }
        // Nearly always the same grid point: only ties and the multiplier's
        // 2^-31 error can move a value by one step.
        assert!(exact > 3900, "{sizes:?}: {exact} of 4000 exact");
        // The dequantised parameters read back as written.
        let l = actor.layer(0).unwrap();
        let (c, w) = (m.channels[0][1], m.weights[0][5 * sizes[1] + 1]);
        assert_eq!(l.channel(1), Some(c));
        assert_eq!(l.weight_q(5, 1), Some(w));
        assert_eq!(l.channel(sizes[1]), None);
        assert_eq!(l.weight_q(sizes[0], 0), None);
        assert_eq!(l.weight(5, 1), f32::from(w) * c.weight_scale());
    }
}

#[test]
fn a_final_tanh_is_applied_to_the_dequantised_output() {
    let m = random_model(&[11, 16, 2], 4);
    let (lin, tanh) = (
        encode(&m, Activation::Identity),
        encode(&m, Activation::Tanh),
    );
    let (lin, tanh) = (Actor::parse(&lin).unwrap(), Actor::parse(&tanh).unwrap());
    let mut scratch = vec![0.0; lin.scratch_len()];
    let obs = [0.3; 11];
    let y = lin.forward(&obs, &mut scratch).unwrap();
    let t = tanh.forward(&obs, &mut scratch).unwrap();
    let want: Vec<f32> = y.iter().map(|v| libm::tanhf(*v)).collect();
    assert_eq!(*t, *want);
    // Scratch: one widest layer rounded up to blocks of 4.
    assert_eq!(lin.scratch_len(), 16);
    assert!(lin.forward(&obs, &mut [0.0; 15]).is_err());
}

fn reseal(mut b: Vec<u8>) -> Vec<u8> {
    let n = b.len() - 4;
    let crc = crc32(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
    b
}

/// The same CRC-32 (IEEE) the format uses.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for b in bytes {
        crc ^= u32::from(*b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn malformed_int8_blobs_get_the_right_error() {
    // 11 -> 6 -> 2: padded 12 -> 8 -> 4.
    let m = random_model(&[11, 6, 2], 6);
    let blob = encode(&m, Activation::Tanh);
    let table = 56;
    let l0 = table + 16;
    let l0_channels = l0 + 16;
    let l0_weights = l0_channels + 16 * 8;
    let l1 = l0_weights + 8 * 12;
    let edit = |at: usize, bytes: &[u8]| {
        let mut b = blob.clone();
        b[at..at + bytes.len()].copy_from_slice(bytes);
        Actor::parse(&reseal(b)).map(|_| ())
    };
    let bad = |reason: &str, layer: usize, r: Result<(), ActorError>| match r {
        Err(ActorError::BadQuantisation {
            layer: l,
            reason: got,
        }) => {
            assert_eq!(l, layer);
            assert!(got.contains(reason), "{got}");
            // The message names the layer and the fault.
            let text = r.unwrap_err().to_string();
            assert!(text.contains(&format!("int8 layer {layer}")) && text.contains(reason));
        }
        other => panic!("expected {reason:?}, got {other:?}"),
    };
    assert!(Actor::parse(&blob).is_ok());
    // A float layer in an int8 file, and an int8 layer in a float file.
    assert_eq!(
        edit(table + 5, &[0]).unwrap_err(),
        ActorError::UnsupportedWeightType { layer: 0, code: 0 }
    );
    assert_eq!(
        edit(4, &1u16.to_le_bytes()).unwrap_err(),
        ActorError::UnsupportedWeightType { layer: 0, code: 1 }
    );
    bad("tensor scale", 0, edit(l0, &0f32.to_le_bytes()));
    bad("tensor scale", 0, edit(l0, &f32::NAN.to_le_bytes()));
    bad("zero point", 0, edit(l0 + 4, &200i32.to_le_bytes()));
    bad("previous layer", 1, edit(l1, &1.5f32.to_le_bytes()));
    bad(
        "weight scale",
        0,
        edit(l0_channels + 12, &(-1f32).to_le_bytes()),
    );
    bad(
        "negative multiplier",
        0,
        edit(l0_channels + 4, &(-5i32).to_le_bytes()),
    );
    bad("shift", 0, edit(l0_channels + 8, &31i32.to_le_bytes()));
    // Channel 6 and 7 pad the 6 outputs to 8.
    bad(
        "padding channel",
        0,
        edit(l0_channels + 16 * 6, &1i32.to_le_bytes()),
    );
    // Input 11 pads the 11 inputs to 12: the last byte of output 0's group 2.
    bad("padding weight", 0, edit(l0_weights + 2 * 16 + 3, &[1]));
    bad("-128", 0, edit(l0_weights, &[0x80]));
    // tanh on a hidden layer.
    bad("tanh", 0, edit(table + 4, &[Activation::Tanh as u8]));
    // A parameter count that does not match the padded layers.
    let mut short = blob.clone();
    short.truncate(short.len() - 5);
    assert!(matches!(
        Actor::parse(&short),
        Err(ActorError::Truncated { .. } | ActorError::ChecksumMismatch { .. })
    ));
    // Writing refuses inconsistent specs.
    let mut specs = specs(&m, Activation::Tanh);
    specs[0].channels = &m.channels[0][..5];
    let meta = *Actor::parse(&blob).unwrap().meta();
    assert!(matches!(
        write_int8_actor(&meta, &specs, &mut vec![0; 4096]),
        Err(ActorError::LayerShape { layer: 0, .. })
    ));
}

fn widen(int8: &[u8]) -> Vec<u8> {
    let mut wide = vec![0; widened_len(int8).unwrap()];
    assert_eq!(widen_int8_actor(int8, &mut wide).unwrap(), wide.len());
    wide
}

#[test]
fn wide_inference_is_within_one_step_of_the_float_reference() {
    let deeper: (u64, &[usize]) = (5, &[11, 9, 5, 2]);
    for &(seed, sizes) in MODELS.iter().chain([&deeper]) {
        let m = random_model(sizes, seed);
        let int8_blob = encode(&m, Activation::Tanh);
        let blob = widen(&int8_blob);
        let (int8, wide) = (
            Actor::parse(&int8_blob).unwrap(),
            Actor::parse(&blob).unwrap(),
        );
        assert_eq!(wide.weight_type(), WeightType::Wide);
        assert_eq!(wide.format_version(), WIDE_ACTOR_FORMAT_VERSION);
        assert_eq!(wide.meta(), int8.meta());
        assert_eq!(wide.scratch_len(), int8.scratch_len());
        // The same weights, biases and tensors as the int8 actor.
        for k in 0..sizes.len() - 1 {
            let (a, b) = (int8.layer(k).unwrap(), wide.layer(k).unwrap());
            assert_eq!(a.input_quant(), b.input_quant());
            assert_eq!(a.output_quant(), b.output_quant());
            for o in 0..a.outputs {
                let (ca, cb) = (a.channel(o).unwrap(), b.channel(o).unwrap());
                assert_eq!(
                    (ca.bias, ca.weight_scale_bits),
                    (cb.bias, cb.weight_scale_bits)
                );
                for i in 0..a.inputs {
                    assert_eq!(a.weight_q(i, o), b.weight_q(i, o));
                    assert_eq!(a.weight(i, o), b.weight(i, o));
                }
            }
        }
        let step = f64::from(m.tensors[sizes.len() - 1].scale);
        let mut scratch = vec![0.0; wide.scratch_len()];
        let mut rng = Rng::new(seed);
        let mut exact = 0;
        for _ in 0..2000 {
            let obs: Vec<f32> = (0..sizes[0]).map(|_| rng.range(-2.0, 2.0)).collect();
            let got = wide.forward(&obs, &mut scratch).unwrap();
            let want = reference(&m, &obs);
            for (g, w) in got.iter().zip(&want) {
                // tanh is 1-Lipschitz, so one step before it is at most one after.
                let w = w.tanh();
                assert!(
                    (f64::from(*g) - w).abs() <= step * 1.0001 + 1e-6,
                    "{sizes:?}: {g} vs {w}"
                );
                exact += usize::from((f64::from(*g) - w).abs() < step * 1e-3);
            }
        }
        assert!(exact > 3800, "{sizes:?}: {exact} of 4000 exact");
    }
}

#[test]
fn wide_requantisation_rounds_once() {
    let mut rng = Rng::new(12);
    let (mut exact, mut cases) = (0, 0);
    for _ in 0..200_000 {
        let real = f64::from(rng.range(1e-5, 0.9));
        let (m, shift) = quantize_multiplier(real);
        let total = shift + 1;
        let (l, r) = (total.max(0) as u32, (-total).max(0) as u32);
        let zero = (rng.next_u64() % 256) as i32 - 128;
        let c = if r > 0 { 1 << (r - 1) } else { 0 } + (zero << r);
        let x = (rng.next_u64() as i32) >> 10;
        let got = requantize_wide(x, m, l, c, r);
        // Exact: x * m * 2^(l - r - 32) rounded half up, plus the zero point.
        let num = i128::from(x) * i128::from(m) * (1i128 << l);
        let den = 1i128 << (32 + r);
        let want = ((2 * num + den).div_euclid(2 * den) as i64 + i64::from(zero)).clamp(-128, 127);
        assert!(
            (i64::from(got) - want).abs() <= 1,
            "{x} * {real}: {got} vs {want}"
        );
        exact += usize::from(i64::from(got) == want);
        cases += 1;
    }
    // Only the floor of the high half can move a value that lies within
    // 2^-r of a half.
    assert!(exact * 1000 >= cases * 999, "{exact} of {cases}");
}

#[test]
fn malformed_wide_blobs_get_the_right_error() {
    let m = random_model(&[11, 7, 2], 6);
    let blob = widen(&encode(&m, Activation::Identity));
    assert!(Actor::parse(&blob).is_ok());
    // Layer 0: 11 inputs (12 padded, 6 pairs), 7 outputs (8 padded).
    let params = 56 + 8 * 2;
    let scales = params + 16;
    let block = |b: usize| scales + 4 * 8 + b * (16 + 8 * 12 + 64);
    let weight = |i: usize, o: usize| block(o / 4) + 16 + 16 * (i / 2) + 4 * (o % 4) + 2 * (i % 2);
    let requant = |o: usize| block(o / 4) + 16 + 8 * 12 + 16 * (o % 4);
    let edit = |at: usize, bytes: &[u8]| {
        let mut b = blob.clone();
        b[at..at + bytes.len()].copy_from_slice(bytes);
        Actor::parse(&reseal(b)).map(|_| ())
    };
    let reason = |at: usize, bytes: &[u8]| match edit(at, bytes) {
        Err(ActorError::BadQuantisation { layer: 0, reason }) => reason,
        other => panic!("byte {at}: {other:?}"),
    };
    let c = u32::from_le_bytes(blob[requant(0) + 8..requant(0) + 12].try_into().unwrap());
    assert!(reason(requant(0) + 8, &(c + 1).to_le_bytes()).contains("rounding"));
    assert!(reason(requant(0) + 12, &30u32.to_le_bytes()).contains("shifts"));
    assert!(reason(requant(0) + 4, &1u32.to_le_bytes()).contains("shifts"));
    assert!(reason(requant(0), &u32::MAX.to_le_bytes()).contains("negative multiplier"));
    assert!(reason(weight(0, 0), &200i16.to_le_bytes()).contains("outside -127..=127"));
    assert!(reason(weight(0, 0), &(-128i16).to_le_bytes()).contains("outside -127..=127"));
    assert!(reason(weight(11, 0), &1i16.to_le_bytes()).contains("padding weight"));
    assert!(reason(weight(0, 7), &1i16.to_le_bytes()).contains("padding weight"));
    assert!(reason(block(1) + 12, &1u32.to_le_bytes()).contains("padding channel"));
    assert!(reason(requant(7), &1u32.to_le_bytes()).contains("padding channel"));
    assert!(reason(scales + 28, &1.0f32.to_le_bytes()).contains("padding channel"));
    assert!(reason(scales, &f32::NAN.to_le_bytes()).contains("weight scale"));
    assert!(reason(params, &0.0f32.to_le_bytes()).contains("tensor scale"));
    assert_eq!(
        edit(52, &[7]).unwrap_err(),
        ActorError::BadBasePolicy { code: 7 }
    );
    // Wide layers need version 4: version 3 with the wide weight type is refused.
    let mut v3 = blob.clone();
    v3[4..6].copy_from_slice(&3u16.to_le_bytes());
    v3[52] = 1;
    assert!(matches!(
        Actor::parse(&reseal(v3)),
        Err(ActorError::UnsupportedWeightType { .. })
    ));
    // Only int8 actors widen.
    let wide_again = widen_int8_actor(&blob, &mut vec![0; blob.len() * 2]).unwrap_err();
    assert!(matches!(
        wide_again,
        ActorError::UnsupportedWeightType { .. }
    ));
}
