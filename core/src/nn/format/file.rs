//! Whole actor files: [`parse`] checks every byte of one (header, layer
//! table, each version's parameters, checksum) without copying, [`layer`]
//! finds a layer in a checked file, and the writers encode a file with the
//! version's layers and seal it with its checksum, parsing it back.

use super::f32::{LayerSpec, encode_f32, f32_param_bytes, f32_params_finite};
use super::header::{
    ACTOR_FORMAT_VERSION, ANY_AGENT, Activation, ActorError, ActorMeta, BASE_POLICY_FORMAT_VERSION,
    BasePolicy, CRC, HEADER, INIT_FORMAT_VERSION, INT8_ACTOR_FORMAT_VERSION, Init, LAYER_ENTRY,
    LayerView, MAGIC, MAX_LAYERS, MAX_WIDTH, STARTS, STARTS_FORMAT_VERSION, ScenarioSummary,
    TARGET_CHOICE_FORMAT_VERSION, WIDE_ACTOR_FORMAT_VERSION, WeightType, file_len, read_f32,
    read_starts, u16_at, u32_at, weight_type_of,
};
use super::int8::{Int8LayerSpec, check_int8, encode_int8, int8_param_bytes, padded};
use super::wide::{check_wide, encode_wide, wide_param_bytes};
use crate::game::observation::ObservationLayout;
use crate::game::params::{EvaderKind, MAX_STEPS};
use crate::num::crc32::crc32;

impl LayerView<'_> {
    /// Weight from input `i` to output `o` (dequantised for int8 layers).
    #[must_use]
    pub fn weight(&self, i: usize, o: usize) -> f32 {
        match self.weight_type {
            WeightType::F32 => read_f32(self.params, i * self.outputs + o),
            WeightType::Int8 | WeightType::Wide => match (self.weight_q(i, o), self.channel(o)) {
                (Some(w), Some(c)) => f32::from(w) * c.weight_scale(),
                _ => 0.0,
            },
        }
    }

    /// Bias of output `o` (dequantised for int8 layers).
    #[must_use]
    pub fn bias(&self, o: usize) -> f32 {
        match self.weight_type {
            WeightType::F32 => read_f32(self.params, self.inputs * self.outputs + o),
            WeightType::Int8 | WeightType::Wide => self.channel(o).map_or(0.0, |c| {
                c.bias as f32 * (self.input_tensor().scale * c.weight_scale())
            }),
        }
    }
}

fn param_bytes(inputs: usize, outputs: usize, weight_type: WeightType) -> usize {
    match weight_type {
        WeightType::F32 => f32_param_bytes(inputs, outputs),
        WeightType::Int8 => int8_param_bytes(inputs, outputs),
        WeightType::Wide => wide_param_bytes(inputs, outputs),
    }
}

/// The checked pieces of a blob: header values and the byte ranges of layers.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Parsed {
    pub(crate) meta: ActorMeta,
    pub(crate) layers: usize,
    pub(crate) max_width: usize,
    pub(crate) weight_type: WeightType,
}

/// Layer `k` of a blob that [`parse`] accepted.
pub(crate) fn layer(blob: &[u8], layers: usize, k: usize) -> LayerView<'_> {
    let weight_type = weight_type_of(blob, u16_at(blob, 4)).unwrap_or(WeightType::F32);
    let mut offset = HEADER + LAYER_ENTRY * layers;
    for j in 0..k {
        let e = HEADER + LAYER_ENTRY * j;
        offset += param_bytes(
            usize::from(u16_at(blob, e)),
            usize::from(u16_at(blob, e + 2)),
            weight_type,
        );
    }
    view_at(blob, k, offset, weight_type)
}

/// Every layer of a blob that [`parse`] accepted, in order, walking the
/// layer table once. Inference calls this on the step path, so it reads
/// with `get`: no panic is reachable from here.
pub(crate) fn layers(blob: &[u8], layers: usize) -> impl Iterator<Item = LayerView<'_>> {
    let version = blob
        .get(4..6)
        .map_or(0, |v| u16::from_le_bytes([v[0], v[1]]));
    let weight_type = weight_type_of(blob, version).unwrap_or(WeightType::F32);
    let mut offset = HEADER + LAYER_ENTRY * layers;
    (0..layers).map(move |k| {
        let view = view_at(blob, k, offset, weight_type);
        offset += view.params.len();
        view
    })
}

/// Layer `k`, whose parameters start at byte `offset`.
fn view_at(blob: &[u8], k: usize, offset: usize, weight_type: WeightType) -> LayerView<'_> {
    let entry = blob
        .get(HEADER + LAYER_ENTRY * k..)
        .and_then(|e| e.first_chunk::<LAYER_ENTRY>())
        .copied()
        .unwrap_or([0; LAYER_ENTRY]);
    let inputs = usize::from(u16::from_le_bytes([entry[0], entry[1]]));
    let outputs = usize::from(u16::from_le_bytes([entry[2], entry[3]]));
    let len = param_bytes(inputs, outputs, weight_type);
    LayerView {
        inputs,
        outputs,
        activation: Activation::from_code(entry[4]).unwrap_or(Activation::Identity),
        weight_type,
        params: blob.get(offset..).and_then(|p| p.get(..len)).unwrap_or(&[]),
    }
}

/// Checks every byte of `blob` and returns its header values: the frame
/// (length and checksum) first, then what the header says, then each layer.
pub(crate) fn parse(blob: &[u8]) -> Result<Parsed, ActorError> {
    let (version, layers, declared) = check_frame(blob)?;
    // From here the content is what its writer wrote: check that it makes sense.
    let Some(weight_type) = weight_type_of(blob, version) else {
        return Err(ActorError::UnsupportedWeightType {
            layer: 0,
            code: blob[HEADER + 5],
        });
    };
    let (base, init) = read_codes(blob, version)?;
    let layout = ObservationLayout {
        pursuers: blob[9],
        evaders: blob[10],
        obstacle_slots: blob[11],
    };
    if !layout.is_valid() {
        return Err(ActorError::BadLayout);
    }
    if !layout.reads_as(blob[8]) {
        return Err(ActorError::LayoutVersion { version: blob[8] });
    }
    let scenario = read_summary(blob, version)?;
    if blob[12] != ANY_AGENT && blob[12] >= layout.pursuers {
        return Err(ActorError::BadAgent { agent: blob[12] });
    }
    let max_width = check_layer_table(blob, layers, layout, weight_type, declared)?;
    let expected = base.outputs(&layout);
    let last = layer(blob, layers, layers - 1).outputs;
    if last != expected {
        return Err(ActorError::OutputCount {
            outputs: last,
            expected,
        });
    }
    check_parameters(blob, layers, weight_type)?;
    let agent = (blob[12] != ANY_AGENT).then_some(blob[12]);
    let run_id = u64::from_le_bytes([
        blob[40], blob[41], blob[42], blob[43], blob[44], blob[45], blob[46], blob[47],
    ]);
    Ok(Parsed {
        meta: ActorMeta {
            layout,
            agent,
            scenario,
            run_id,
            base,
            init,
        },
        layers,
        max_width,
        weight_type,
    })
}

/// The blob's magic, version, layer count, length and checksum; returns the
/// version, the layer count and the declared parameter bytes.
fn check_frame(blob: &[u8]) -> Result<(u16, usize, usize), ActorError> {
    if blob.len() < HEADER + CRC {
        return Err(ActorError::Truncated {
            needed: HEADER + CRC,
            got: blob.len(),
        });
    }
    if blob[..4] != MAGIC {
        return Err(ActorError::BadMagic);
    }
    let version = u16_at(blob, 4);
    if !(ACTOR_FORMAT_VERSION..=STARTS_FORMAT_VERSION).contains(&version) {
        return Err(ActorError::UnsupportedVersion { found: version });
    }
    let layers = usize::from(u16_at(blob, 6));
    if !(1..=MAX_LAYERS).contains(&layers) {
        return Err(ActorError::LayerCount { count: layers });
    }
    let declared = u32_at(blob, 48) as usize;
    let starts = if version == STARTS_FORMAT_VERSION {
        STARTS
    } else {
        0
    };
    // Checked: on a 32-bit target a forged size must not wrap round.
    let total = (HEADER + LAYER_ENTRY * layers + starts + CRC).saturating_add(declared);
    if blob.len() < total {
        return Err(ActorError::Truncated {
            needed: total,
            got: blob.len(),
        });
    }
    if blob.len() > total {
        return Err(ActorError::TrailingBytes {
            expected: total,
            got: blob.len(),
        });
    }
    let stored = u32_at(blob, total - CRC);
    let computed = crc32(&blob[..total - CRC]);
    if stored != computed {
        return Err(ActorError::ChecksumMismatch { stored, computed });
    }
    Ok((version, layers, declared))
}

/// The base policy and how the weights started (bytes 52 and 53), each read
/// as the versions that have it define it, and the reserved bytes after them.
fn read_codes(blob: &[u8], version: u16) -> Result<(BasePolicy, Init), ActorError> {
    let base = BasePolicy::from_code(blob[52]);
    let (base, reserved) = match (version, base) {
        (TARGET_CHOICE_FORMAT_VERSION | STARTS_FORMAT_VERSION, Some(base)) => (base, 53),
        (_, Some(BasePolicy::TargetChoice)) => {
            return Err(ActorError::BadBasePolicy { code: blob[52] });
        }
        (BASE_POLICY_FORMAT_VERSION, Some(base)) if base != BasePolicy::None => (base, 53),
        (WIDE_ACTOR_FORMAT_VERSION | INIT_FORMAT_VERSION, Some(base)) => (base, 53),
        (ACTOR_FORMAT_VERSION | INT8_ACTOR_FORMAT_VERSION, _) => (BasePolicy::None, 52),
        _ => return Err(ActorError::BadBasePolicy { code: blob[52] }),
    };
    let records_init = matches!(
        version,
        INIT_FORMAT_VERSION | TARGET_CHOICE_FORMAT_VERSION | STARTS_FORMAT_VERSION
    );
    let (init, reserved) = match (records_init, Init::from_code(blob[53])) {
        (true, Some(init)) => (init, 54),
        (true, None) => return Err(ActorError::BadInit { code: blob[53] }),
        (false, _) => (Init::Scratch, reserved),
    };
    if let Some(k) = blob[reserved..HEADER].iter().position(|b| *b != 0) {
        return Err(ActorError::ReservedNotZero {
            offset: reserved + k,
        });
    }
    Ok((base, init))
}

/// The game the header records, with the starts' block of version 7.
fn read_summary(blob: &[u8], version: u16) -> Result<ScenarioSummary, ActorError> {
    let evader = match blob[13] {
        0 => EvaderKind::Nonlinear,
        1 => EvaderKind::Greedy,
        _ => return Err(ActorError::BadScenario),
    };
    let f = |k: usize| f32::from_bits(u32_at(blob, 16 + 4 * k));
    let starts = if version == STARTS_FORMAT_VERSION {
        let at = blob.len() - CRC - STARTS;
        Some(read_starts(&blob[at..blob.len() - CRC])?)
    } else {
        None
    };
    let scenario = ScenarioSummary {
        evader,
        step_limit: u16_at(blob, 14),
        arena_width: f(0),
        arena_height: f(1),
        pursuer_speed: f(2),
        evader_speed: f(3),
        dt: f(4),
        capture_radius: f(5),
        starts,
    };
    let steps_ok = (1..=MAX_STEPS).contains(&usize::from(scenario.step_limit));
    if !steps_ok || scenario.floats().iter().any(|v| !v.is_finite()) {
        return Err(ActorError::BadScenario);
    }
    Ok(scenario)
}

/// Each entry of the layer table: known codes, sizes that chain from the
/// observation and add up to the declared parameter bytes; returns the
/// widest activation inference needs room for.
fn check_layer_table(
    blob: &[u8],
    layers: usize,
    layout: ObservationLayout,
    weight_type: WeightType,
    declared: usize,
) -> Result<usize, ActorError> {
    let mut implied = 0usize;
    let mut max_width = 0usize;
    let mut prev_outputs = layout.len();
    for k in 0..layers {
        let e = HEADER + LAYER_ENTRY * k;
        let (inputs, outputs) = (
            usize::from(u16_at(blob, e)),
            usize::from(u16_at(blob, e + 2)),
        );
        if Activation::from_code(blob[e + 4]).is_none() {
            return Err(ActorError::BadActivation {
                layer: k,
                code: blob[e + 4],
            });
        }
        if blob[e + 5] != weight_type as u8 {
            return Err(ActorError::UnsupportedWeightType {
                layer: k,
                code: blob[e + 5],
            });
        }
        if blob[e + 6] != 0 || blob[e + 7] != 0 {
            return Err(ActorError::ReservedNotZero { offset: e + 6 });
        }
        check_shape(k, inputs, outputs, layout.len(), prev_outputs)?;
        if weight_type != WeightType::F32 && blob[e + 4] == Activation::Tanh as u8 && k + 1 < layers
        {
            return Err(ActorError::BadQuantisation {
                layer: k,
                reason: "uses tanh, which int8 layers only support as the last layer",
            });
        }
        prev_outputs = outputs;
        max_width = match weight_type {
            WeightType::F32 => max_width.max(outputs),
            // int8 inference packs inputs and outputs in whole blocks.
            WeightType::Int8 | WeightType::Wide => {
                max_width.max(padded(outputs)).max(padded(inputs))
            }
        };
        implied = implied.saturating_add(param_bytes(inputs, outputs, weight_type));
    }
    if implied != declared {
        return Err(ActorError::ParameterBytes { declared, implied });
    }
    Ok(max_width)
}

/// Layer `k`'s sizes: non-zero, at most [`MAX_WIDTH`], reading the
/// observation (the first) or the previous layer's outputs.
fn check_shape(
    k: usize,
    inputs: usize,
    outputs: usize,
    observation: usize,
    prev_outputs: usize,
) -> Result<(), ActorError> {
    if inputs == 0 || outputs == 0 {
        return Err(ActorError::LayerShape {
            layer: k,
            reason: "has zero inputs or outputs",
        });
    }
    if inputs > MAX_WIDTH || outputs > MAX_WIDTH {
        return Err(ActorError::LayerShape {
            layer: k,
            reason: "is wider than 1024",
        });
    }
    if k == 0 && inputs != observation {
        return Err(ActorError::InputMismatch {
            observation,
            inputs,
        });
    }
    if k > 0 && inputs != prev_outputs {
        return Err(ActorError::LayerShape {
            layer: k,
            reason: "has a different number of inputs than the previous layer's outputs",
        });
    }
    Ok(())
}

/// Every layer's parameters: finite floats, or int8 quantisation that chains.
fn check_parameters(blob: &[u8], layers: usize, weight_type: WeightType) -> Result<(), ActorError> {
    for k in 0..layers {
        let view = layer(blob, layers, k);
        let previous = (k > 0).then(|| layer(blob, layers, k - 1).output_tensor());
        match weight_type {
            WeightType::F32 => {
                if !f32_params_finite(&view) {
                    return Err(ActorError::NonFiniteParameter { layer: k });
                }
            }
            WeightType::Int8 => check_int8(&view, previous)
                .map_err(|reason| ActorError::BadQuantisation { layer: k, reason })?,
            WeightType::Wide => check_wide(&view, previous)
                .map_err(|reason| ActorError::BadQuantisation { layer: k, reason })?,
        }
    }
    Ok(())
}

/// Encodes an actor into the start of `out` and returns its length. The result
/// is parsed back before returning, so a written actor is always loadable.
pub fn write_actor(
    meta: &ActorMeta,
    layers: &[LayerSpec<'_>],
    out: &mut [u8],
) -> Result<usize, ActorError> {
    seal(encode_f32(meta, layers, out)?)
}

/// Encodes an int8 actor into the start of `out` and
/// returns its length; parsed back before returning, like [`write_actor`].
pub fn write_int8_actor(
    meta: &ActorMeta,
    layers: &[Int8LayerSpec<'_>],
    out: &mut [u8],
) -> Result<usize, ActorError> {
    seal(encode_int8(meta, layers, out)?)
}

/// Writes the wide form of the int8 actor file `int8` (the same weights,
/// channels and tensors, laid out for the DSP kernel: format version 4)
/// into the start of `out` and returns its length; parsed back before
/// returning, like [`write_actor`]. [`widened_len`] gives the length.
pub fn widen_int8_actor(int8: &[u8], out: &mut [u8]) -> Result<usize, ActorError> {
    let parsed = parse(int8)?;
    if parsed.weight_type != WeightType::Int8 {
        return Err(ActorError::UnsupportedWeightType {
            layer: 0,
            code: parsed.weight_type as u8,
        });
    }
    let mut views = [layer(int8, parsed.layers, 0); MAX_LAYERS];
    for (k, view) in views.iter_mut().enumerate().take(parsed.layers) {
        *view = layer(int8, parsed.layers, k);
    }
    seal(encode_wide(&parsed.meta, &views[..parsed.layers], out)?)
}

/// Bytes [`widen_int8_actor`] writes for the int8 actor file `int8`.
pub fn widened_len(int8: &[u8]) -> Result<usize, ActorError> {
    let parsed = parse(int8)?;
    let params = (0..parsed.layers).fold(0usize, |sum, k| {
        let l = layer(int8, parsed.layers, k);
        sum.saturating_add(wide_param_bytes(l.inputs, l.outputs))
    });
    Ok(file_len(&parsed.meta, parsed.layers, params))
}

/// Writes the checksum of a filled blob and parses it back.
fn seal(out: &mut [u8]) -> Result<usize, ActorError> {
    let total = out.len();
    let crc = crc32(&out[..total - CRC]);
    out[total - CRC..].copy_from_slice(&crc.to_le_bytes());
    parse(out)?;
    Ok(total)
}
