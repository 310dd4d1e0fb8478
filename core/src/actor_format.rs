//! The actor file format, version 1: a little-endian blob that firmware can
//! `include_bytes!` and run in place. Parsing never copies and never reads out
//! of bounds; every malformed blob is an [`ActorError`].
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 4 | magic `CRLA` |
//! | 4 | 2 | format version (1) |
//! | 6 | 2 | layer count `L` (1 to 16) |
//! | 8 | 1 | observation layout version |
//! | 9 | 3 | layout: pursuers, evaders, obstacle slots |
//! | 12 | 1 | pursuer this actor was trained for (255: any, shared parameters) |
//! | 13 | 1 | evader strategy trained against (0 nonlinear, 1 greedy) |
//! | 14 | 2 | step limit |
//! | 16 | 24 | f32: arena width, arena height, pursuer speed, evader speed, dt, capture radius |
//! | 40 | 8 | training run id |
//! | 48 | 4 | parameter bytes `P` |
//! | 52 | 4 | reserved, zero |
//! | 56 | 8 L | per layer: u16 inputs, u16 outputs, u8 activation, u8 weight type, u16 reserved (zero) |
//! | 56 + 8 L | P | per layer: weights then biases |
//! | 60 + 8 L + P - 4 | 4 | CRC-32 of every byte before it |
//!
//! Weight type 0 is f32: `inputs x outputs` weights stored input-major (the
//! weight from input `i` to output `o` at `i * outputs + o`), then `outputs`
//! biases. Type 1 is reserved for int8 (quantised actors, a later version).

use crate::crc32::crc32;
use crate::observation::ObservationLayout;
use crate::scenario::{EvaderKind, Scenario};
use core::fmt;

/// The format version this core reads and writes.
pub const ACTOR_FORMAT_VERSION: u16 = 1;
const MAGIC: [u8; 4] = *b"CRLA";
const HEADER: usize = 56;
const LAYER_ENTRY: usize = 8;
const CRC: usize = 4;
/// Most layers in an actor.
pub const MAX_LAYERS: usize = 16;
/// Widest layer an actor may have.
pub const MAX_WIDTH: usize = 1024;
/// Agent byte meaning "any pursuer" (parameters shared by the team).
const ANY_AGENT: u8 = 255;

/// Nonlinearity after a layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Activation {
    /// None.
    Identity = 0,
    /// `max(x, 0)`.
    Relu = 1,
    /// `tanh(x)`.
    Tanh = 2,
}

impl Activation {
    fn from_code(code: u8) -> Option<Self> {
        [Self::Identity, Self::Relu, Self::Tanh]
            .into_iter()
            .find(|a| *a as u8 == code)
    }
}

/// How a layer's parameters are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum WeightType {
    /// 32-bit floats.
    F32 = 0,
}

/// The scenario an actor was trained in, as recorded in its file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScenarioSummary {
    /// Evader strategy trained against.
    pub evader: EvaderKind,
    /// Step limit.
    pub step_limit: u16,
    /// Arena width.
    pub arena_width: f32,
    /// Arena height.
    pub arena_height: f32,
    /// Pursuer maximum speed.
    pub pursuer_speed: f32,
    /// Evader maximum speed.
    pub evader_speed: f32,
    /// Step length in seconds.
    pub dt: f32,
    /// Capture radius.
    pub capture_radius: f32,
}

impl ScenarioSummary {
    /// The summary of `scenario`.
    #[must_use]
    pub fn of(scenario: &Scenario) -> Self {
        let p = scenario.params();
        Self {
            evader: p.evader,
            step_limit: p.step_limit as u16,
            arena_width: p.arena_width,
            arena_height: p.arena_height,
            pursuer_speed: p.pursuer_speed,
            evader_speed: p.evader_speed,
            dt: p.dt,
            capture_radius: p.capture_radius,
        }
    }

    fn floats(&self) -> [f32; 6] {
        [
            self.arena_width,
            self.arena_height,
            self.pursuer_speed,
            self.evader_speed,
            self.dt,
            self.capture_radius,
        ]
    }
}

/// What an actor file says about itself besides its layers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorMeta {
    /// The observation layout the actor reads.
    pub layout: ObservationLayout,
    /// The pursuer it was trained for; `None` when the team shares it (stored
    /// as 255, so `Some(255)` is not representable).
    pub agent: Option<u8>,
    /// The scenario it was trained in.
    pub scenario: ScenarioSummary,
    /// Identifier of the training run that made it.
    pub run_id: u64,
}

/// One layer to write: `weights[i * outputs + o]` connects input `i` to output `o`.
#[derive(Clone, Copy, Debug)]
pub struct LayerSpec<'a> {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Nonlinearity after the layer.
    pub activation: Activation,
    /// `inputs * outputs` weights, input-major.
    pub weights: &'a [f32],
    /// `outputs` biases.
    pub biases: &'a [f32],
}

/// A malformed or unusable actor file.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ActorError {
    /// The blob is shorter than its header says.
    Truncated {
        /// Bytes the header implies.
        needed: usize,
        /// Bytes present.
        got: usize,
    },
    /// The blob does not start with the actor magic.
    BadMagic,
    /// A format version this core does not read.
    UnsupportedVersion {
        /// Version in the file.
        found: u16,
    },
    /// Bytes follow the checksum.
    TrailingBytes {
        /// Bytes the header implies.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
    /// The checksum does not match the content: the file is corrupt.
    ChecksumMismatch {
        /// Checksum stored in the file.
        stored: u32,
        /// Checksum of the content.
        computed: u32,
    },
    /// A reserved byte is not zero.
    ReservedNotZero {
        /// Its offset.
        offset: usize,
    },
    /// The layer count is outside 1 to 16.
    LayerCount {
        /// Count in the file.
        count: usize,
    },
    /// An activation code is unknown.
    BadActivation {
        /// The layer.
        layer: usize,
        /// The code.
        code: u8,
    },
    /// A weight type this core cannot run.
    UnsupportedWeightType {
        /// The layer.
        layer: usize,
        /// The code.
        code: u8,
    },
    /// A layer's sizes are zero, too wide, or do not chain to the previous layer.
    LayerShape {
        /// The layer.
        layer: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// The layers' parameters do not add up to the declared byte count.
    ParameterBytes {
        /// Bytes declared in the header.
        declared: usize,
        /// Bytes the layer table implies.
        implied: usize,
    },
    /// A weight or bias is NaN or infinite.
    NonFiniteParameter {
        /// The layer.
        layer: usize,
    },
    /// The recorded observation layout is outside the core's limits.
    BadLayout,
    /// The recorded scenario holds an unknown strategy, a step limit outside
    /// 1 to 512 or a non-finite value.
    BadScenario,
    /// The recorded pursuer index is not in the team (255 means any pursuer).
    BadAgent {
        /// The index in the file.
        agent: u8,
    },
    /// The first layer does not read an observation of the recorded layout.
    InputMismatch {
        /// Observation length of the layout.
        observation: usize,
        /// Inputs of the first layer.
        inputs: usize,
    },
    /// The last layer does not give a 2-D velocity command.
    OutputNotVelocity {
        /// Outputs of the last layer.
        outputs: usize,
    },
    /// The actor was trained for another observation layout than the scenario's.
    LayoutMismatch {
        /// Layout of the scenario.
        scenario: ObservationLayout,
        /// Layout in the actor file.
        actor: ObservationLayout,
    },
    /// The output buffer is too small for the encoded actor.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
}

impl fmt::Display for ActorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, got } => {
                write!(
                    f,
                    "actor file truncated: {got} bytes, its header implies {needed}"
                )
            }
            Self::BadMagic => f.write_str("not a Corral actor file (bad magic)"),
            Self::UnsupportedVersion { found } => write!(
                f,
                "actor format version {found} is not supported (this core reads {ACTOR_FORMAT_VERSION})"
            ),
            Self::TrailingBytes { expected, got } => {
                write!(
                    f,
                    "actor file has {got} bytes, its header implies {expected}"
                )
            }
            Self::ChecksumMismatch { stored, computed } => write!(
                f,
                "actor file is corrupt: checksum {stored:#010x} stored, {computed:#010x} computed"
            ),
            Self::ReservedNotZero { offset } => {
                write!(
                    f,
                    "actor file: reserved byte at offset {offset} is not zero"
                )
            }
            Self::LayerCount { count } => {
                write!(f, "actor file: {count} layers, expected 1 to {MAX_LAYERS}")
            }
            Self::BadActivation { layer, code } => {
                write!(
                    f,
                    "actor file: layer {layer} has unknown activation code {code}"
                )
            }
            Self::UnsupportedWeightType { layer, code } => {
                write!(
                    f,
                    "actor file: layer {layer} has unsupported weight type {code}"
                )
            }
            Self::LayerShape { layer, reason } => write!(f, "actor file: layer {layer} {reason}"),
            Self::ParameterBytes { declared, implied } => write!(
                f,
                "actor file: header declares {declared} parameter bytes, the layers need {implied}"
            ),
            Self::NonFiniteParameter { layer } => {
                write!(
                    f,
                    "actor file: layer {layer} holds a NaN or infinite parameter"
                )
            }
            Self::BadLayout => {
                f.write_str("actor file: observation layout outside the core's limits")
            }
            Self::BadAgent { agent } => {
                write!(
                    f,
                    "actor file: trained for pursuer {agent}, which the team does not have"
                )
            }
            Self::BadScenario => f.write_str(
                "actor file: recorded scenario has an unknown strategy or non-finite value",
            ),
            Self::InputMismatch {
                observation,
                inputs,
            } => write!(
                f,
                "actor file: first layer reads {inputs} inputs, the observation has {observation}"
            ),
            Self::OutputNotVelocity { outputs } => {
                write!(
                    f,
                    "actor file: last layer gives {outputs} outputs, a velocity needs 2"
                )
            }
            Self::LayoutMismatch { scenario, actor } => write!(
                f,
                "actor trained for {}v{} with {} obstacle slots cannot run in a {}v{} scenario with {}",
                actor.pursuers,
                actor.evaders,
                actor.obstacle_slots,
                scenario.pursuers,
                scenario.evaders,
                scenario.obstacle_slots
            ),
            Self::BufferTooSmall { needed, got } => {
                write!(f, "actor needs {needed} bytes, the buffer holds {got}")
            }
        }
    }
}

impl core::error::Error for ActorError {}

/// A parsed layer, borrowing its parameters from the blob.
#[derive(Clone, Copy, Debug)]
pub struct LayerView<'a> {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Nonlinearity after the layer.
    pub activation: Activation,
    /// Storage of the parameters.
    pub weight_type: WeightType,
    /// The raw parameter bytes: weights then biases.
    pub params: &'a [u8],
}

fn read_f32(bytes: &[u8], index: usize) -> f32 {
    let at = index * 4;
    f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

impl LayerView<'_> {
    /// Weight from input `i` to output `o`.
    #[must_use]
    pub fn weight(&self, i: usize, o: usize) -> f32 {
        read_f32(self.params, i * self.outputs + o)
    }

    /// Bias of output `o`.
    #[must_use]
    pub fn bias(&self, o: usize) -> f32 {
        read_f32(self.params, self.inputs * self.outputs + o)
    }

    /// The weight bytes of input `i`: `outputs` little-endian f32 values.
    pub(crate) fn weight_row(&self, i: usize) -> &[u8] {
        &self.params[i * self.outputs * 4..(i + 1) * self.outputs * 4]
    }

    /// The bias bytes.
    pub(crate) fn bias_bytes(&self) -> &[u8] {
        &self.params[self.inputs * self.outputs * 4..]
    }
}

fn param_bytes(inputs: usize, outputs: usize) -> usize {
    4 * (inputs * outputs + outputs)
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// The checked pieces of a blob: header values and the byte ranges of layers.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Parsed {
    pub(crate) meta: ActorMeta,
    pub(crate) layers: usize,
    pub(crate) max_width: usize,
}

/// Layer `k` of a blob that [`parse`] accepted.
pub(crate) fn layer(blob: &[u8], layers: usize, k: usize) -> LayerView<'_> {
    let mut offset = HEADER + LAYER_ENTRY * layers;
    for j in 0..k {
        let e = HEADER + LAYER_ENTRY * j;
        offset += param_bytes(
            usize::from(u16_at(blob, e)),
            usize::from(u16_at(blob, e + 2)),
        );
    }
    let e = HEADER + LAYER_ENTRY * k;
    let (inputs, outputs) = (
        usize::from(u16_at(blob, e)),
        usize::from(u16_at(blob, e + 2)),
    );
    LayerView {
        inputs,
        outputs,
        activation: Activation::from_code(blob[e + 4]).unwrap_or(Activation::Identity),
        weight_type: WeightType::F32,
        params: &blob[offset..offset + param_bytes(inputs, outputs)],
    }
}

/// Checks every byte of `blob` and returns its header values.
pub(crate) fn parse(blob: &[u8]) -> Result<Parsed, ActorError> {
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
    if version != ACTOR_FORMAT_VERSION {
        return Err(ActorError::UnsupportedVersion { found: version });
    }
    let layers = usize::from(u16_at(blob, 6));
    if !(1..=MAX_LAYERS).contains(&layers) {
        return Err(ActorError::LayerCount { count: layers });
    }
    let declared = u32_at(blob, 48) as usize;
    // Checked: on a 32-bit target a forged size must not wrap round.
    let total = (HEADER + LAYER_ENTRY * layers + CRC).saturating_add(declared);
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
    // From here the content is what its writer wrote: check that it makes sense.
    if let Some(k) = blob[52..56].iter().position(|b| *b != 0) {
        return Err(ActorError::ReservedNotZero { offset: 52 + k });
    }
    let layout = ObservationLayout {
        pursuers: blob[9],
        evaders: blob[10],
        obstacle_slots: blob[11],
    };
    if blob[8] != ObservationLayout::VERSION || !layout.is_valid() {
        return Err(ActorError::BadLayout);
    }
    let evader = match blob[13] {
        0 => EvaderKind::Nonlinear,
        1 => EvaderKind::Greedy,
        _ => return Err(ActorError::BadScenario),
    };
    let f = |k: usize| {
        f32::from_le_bytes([
            blob[16 + 4 * k],
            blob[17 + 4 * k],
            blob[18 + 4 * k],
            blob[19 + 4 * k],
        ])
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
    };
    let steps_ok = (1..=crate::scenario::MAX_STEPS).contains(&usize::from(scenario.step_limit));
    if !steps_ok || scenario.floats().iter().any(|v| !v.is_finite()) {
        return Err(ActorError::BadScenario);
    }
    if blob[12] != ANY_AGENT && blob[12] >= layout.pursuers {
        return Err(ActorError::BadAgent { agent: blob[12] });
    }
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
        if blob[e + 5] != WeightType::F32 as u8 {
            return Err(ActorError::UnsupportedWeightType {
                layer: k,
                code: blob[e + 5],
            });
        }
        if blob[e + 6] != 0 || blob[e + 7] != 0 {
            return Err(ActorError::ReservedNotZero { offset: e + 6 });
        }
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
        if k == 0 && inputs != layout.len() {
            return Err(ActorError::InputMismatch {
                observation: layout.len(),
                inputs,
            });
        }
        if k > 0 && inputs != prev_outputs {
            return Err(ActorError::LayerShape {
                layer: k,
                reason: "has a different number of inputs than the previous layer's outputs",
            });
        }
        prev_outputs = outputs;
        max_width = max_width.max(outputs);
        implied += param_bytes(inputs, outputs);
    }
    if implied != declared {
        return Err(ActorError::ParameterBytes { declared, implied });
    }
    if prev_outputs != 2 {
        return Err(ActorError::OutputNotVelocity {
            outputs: prev_outputs,
        });
    }
    for k in 0..layers {
        let view = layer(blob, layers, k);
        if view
            .params
            .chunks_exact(4)
            .any(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
        {
            return Err(ActorError::NonFiniteParameter { layer: k });
        }
    }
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
        },
        layers,
        max_width,
    })
}

/// Bytes an actor with these layers takes.
#[must_use]
pub fn encoded_len(layers: &[LayerSpec<'_>]) -> usize {
    let params = layers.iter().fold(0usize, |sum, l| {
        let weights = l.inputs.saturating_mul(l.outputs).saturating_add(l.outputs);
        sum.saturating_add(weights.saturating_mul(4))
    });
    (HEADER + LAYER_ENTRY * layers.len() + CRC).saturating_add(params)
}

/// Encodes an actor into the start of `out` and returns its length. The result
/// is parsed back before returning, so a written actor is always loadable.
pub fn write_actor(
    meta: &ActorMeta,
    layers: &[LayerSpec<'_>],
    out: &mut [u8],
) -> Result<usize, ActorError> {
    if !(1..=MAX_LAYERS).contains(&layers.len()) {
        return Err(ActorError::LayerCount {
            count: layers.len(),
        });
    }
    for (k, l) in layers.iter().enumerate() {
        if l.inputs > MAX_WIDTH || l.outputs > MAX_WIDTH {
            return Err(ActorError::LayerShape {
                layer: k,
                reason: "is wider than 1024",
            });
        }
        if l.weights.len() != l.inputs * l.outputs || l.biases.len() != l.outputs {
            return Err(ActorError::LayerShape {
                layer: k,
                reason: "has a weight or bias count that does not match its sizes",
            });
        }
    }
    let total = encoded_len(layers);
    if out.len() < total {
        return Err(ActorError::BufferTooSmall {
            needed: total,
            got: out.len(),
        });
    }
    let out = &mut out[..total];
    out.fill(0);
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&ACTOR_FORMAT_VERSION.to_le_bytes());
    out[6..8].copy_from_slice(&(layers.len() as u16).to_le_bytes());
    out[8] = ObservationLayout::VERSION;
    out[9] = meta.layout.pursuers;
    out[10] = meta.layout.evaders;
    out[11] = meta.layout.obstacle_slots;
    out[12] = meta.agent.unwrap_or(ANY_AGENT);
    out[13] = match meta.scenario.evader {
        EvaderKind::Nonlinear => 0,
        EvaderKind::Greedy => 1,
    };
    out[14..16].copy_from_slice(&meta.scenario.step_limit.to_le_bytes());
    for (k, v) in meta.scenario.floats().iter().enumerate() {
        out[16 + 4 * k..20 + 4 * k].copy_from_slice(&v.to_le_bytes());
    }
    out[40..48].copy_from_slice(&meta.run_id.to_le_bytes());
    let params = total - HEADER - LAYER_ENTRY * layers.len() - CRC;
    out[48..52].copy_from_slice(&(params as u32).to_le_bytes());
    let mut at = HEADER + LAYER_ENTRY * layers.len();
    for (k, l) in layers.iter().enumerate() {
        let e = HEADER + LAYER_ENTRY * k;
        out[e..e + 2].copy_from_slice(&(l.inputs as u16).to_le_bytes());
        out[e + 2..e + 4].copy_from_slice(&(l.outputs as u16).to_le_bytes());
        out[e + 4] = l.activation as u8;
        out[e + 5] = WeightType::F32 as u8;
        for v in l.weights.iter().chain(l.biases) {
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
            at += 4;
        }
    }
    let crc = crc32(&out[..total - CRC]);
    out[total - CRC..].copy_from_slice(&crc.to_le_bytes());
    parse(out)?;
    Ok(total)
}
