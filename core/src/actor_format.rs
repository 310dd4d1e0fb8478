//! The actor file format: a little-endian blob that firmware can
//! `include_bytes!` and run in place. Version 1 holds f32 layers, version 2
//! int8 layers (a quantised actor); the header and layer table are the same.
//! Parsing never copies and never reads out of bounds; every malformed blob is
//! an [`ActorError`].
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 4 | magic `CRLA` |
//! | 4 | 2 | format version (1: f32, 2: int8) |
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
//! | 56 + 8 L | P | per layer: its parameters |
//! | 60 + 8 L + P - 4 | 4 | CRC-32 of every byte before it |
//!
//! Weight type 0 (f32, version 1): `inputs x outputs` weights stored
//! input-major (the weight from input `i` to output `o` at `i * outputs + o`),
//! then `outputs` biases.
//!
//! Weight type 1 (int8, version 2), the TFLite Micro scheme (see
//! [`crate::multiply_by_quantized_multiplier`]). With `I` and `O` the inputs and outputs rounded up to
//! multiples of 4 (padding is zero):
//!
//! | bytes | field |
//! |---|---|
//! | 8 | input tensor: f32 scale, i32 zero point |
//! | 8 | output tensor: f32 scale, i32 zero point |
//! | 16 O | per output channel: i32 bias (at scale `s_in * s_w`), i32 multiplier, i32 shift, f32 weight scale `s_w` |
//! | O I | int8 weights in blocks of 4 outputs: block `b`, then input group `g` of 4, then output `j` of the block, then the group's 4 inputs |
//!
//! The blocked order lets one 32-bit load feed `SXTB16`/`SMLAD` with four
//! weights of one output while the four outputs of a block share each loaded
//! pair of inputs. A layer's input tensor is the previous layer's output
//! tensor; hidden int8 layers are ReLU or identity (tanh only on the last,
//! applied to its dequantised output).

use crate::crc32::crc32;
use crate::observation::ObservationLayout;
use crate::scenario::{EvaderKind, Scenario, ScenarioParams};
use core::fmt;

/// The format version of float actors.
pub const ACTOR_FORMAT_VERSION: u16 = 1;
/// The format version of int8 (quantised) actors.
pub const INT8_ACTOR_FORMAT_VERSION: u16 = 2;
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
    /// int8 weights with int32 biases and requantisation parameters.
    Int8 = 1,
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

impl ActorMeta {
    /// The parameters of the obstacle-free scenario this file records: team
    /// sizes from the layout, the rest from the summary, other values at
    /// their defaults. Obstacles are not recorded, so an actor with obstacle
    /// slots needs its scenario from elsewhere.
    #[must_use]
    pub fn scenario_params(&self) -> ScenarioParams {
        let s = &self.scenario;
        let mut p = ScenarioParams::new(
            usize::from(self.layout.pursuers),
            usize::from(self.layout.evaders),
            s.evader,
        );
        p.step_limit = usize::from(s.step_limit);
        p.arena_width = s.arena_width;
        p.arena_height = s.arena_height;
        p.pursuer_speed = s.pursuer_speed;
        p.evader_speed = s.evader_speed;
        p.dt = s.dt;
        p.capture_radius = s.capture_radius;
        p
    }
}

/// How real values map to the int8 values of one tensor:
/// `real = scale * (q - zero_point)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TensorQuant {
    /// Step between neighbouring int8 values; finite and positive.
    pub scale: f32,
    /// The int8 value of real zero, in `-128..=127`.
    pub zero_point: i32,
}

/// One output channel of an int8 layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channel {
    /// Bias at scale `s_in * weight_scale` (zero point 0).
    pub bias: i32,
    /// Q31 multiplier of `s_in * weight_scale / s_out` (see
    /// [`crate::quantize_multiplier`]).
    pub multiplier: i32,
    /// Its power-of-two exponent, `-31..=30` (positive shifts left).
    pub shift: i32,
    /// Bits of the f32 weight scale `s_w`, finite and positive.
    pub weight_scale_bits: u32,
}

impl Channel {
    /// The weight scale `s_w`.
    #[must_use]
    pub fn weight_scale(&self) -> f32 {
        f32::from_bits(self.weight_scale_bits)
    }
}

/// One int8 layer to write: `weights[i * outputs + o]` connects input `i` to
/// output `o` (input-major, as in [`LayerSpec`]); the writer blocks them.
#[derive(Clone, Copy, Debug)]
pub struct Int8LayerSpec<'a> {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Nonlinearity after the layer: ReLU or identity, tanh on the last only.
    pub activation: Activation,
    /// The input tensor's quantisation (the previous layer's output's).
    pub input: TensorQuant,
    /// The output tensor's quantisation.
    pub output: TensorQuant,
    /// `outputs` channels.
    pub channels: &'a [Channel],
    /// `inputs * outputs` weights, input-major, in `-127..=127`.
    pub weights: &'a [i8],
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
    /// An int8 layer's quantisation parameters cannot be right.
    BadQuantisation {
        /// The layer.
        layer: usize,
        /// What is wrong.
        reason: &'static str,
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
                "actor format version {found} is not supported (this core reads {ACTOR_FORMAT_VERSION} and {INT8_ACTOR_FORMAT_VERSION})"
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
            Self::BadQuantisation { layer, reason } => {
                write!(f, "actor file: int8 layer {layer} {reason}")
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
    /// The raw parameter bytes (see the module table).
    pub params: &'a [u8],
}

fn read_f32(bytes: &[u8], index: usize) -> f32 {
    f32::from_bits(u32_at(bytes, index * 4))
}

/// Rounds a layer width up to whole blocks of 4.
pub(crate) const fn padded(n: usize) -> usize {
    n.div_ceil(4) * 4
}

/// Bytes before an int8 layer's channel table: the two tensors.
const TENSORS: usize = 16;
/// Bytes of one int8 channel record.
const CHANNEL: usize = 16;

impl<'a> LayerView<'a> {
    /// Weight from input `i` to output `o` (dequantised for int8 layers).
    #[must_use]
    pub fn weight(&self, i: usize, o: usize) -> f32 {
        match self.weight_type {
            WeightType::F32 => read_f32(self.params, i * self.outputs + o),
            WeightType::Int8 => {
                f32::from(self.weight_q_at(i, o)) * self.channel_at(o).weight_scale()
            }
        }
    }

    /// Bias of output `o` (dequantised for int8 layers).
    #[must_use]
    pub fn bias(&self, o: usize) -> f32 {
        match self.weight_type {
            WeightType::F32 => read_f32(self.params, self.inputs * self.outputs + o),
            WeightType::Int8 => {
                let c = self.channel_at(o);
                c.bias as f32 * (self.input_tensor().scale * c.weight_scale())
            }
        }
    }

    /// The weight bytes of input `i`: `outputs` little-endian f32 values.
    pub(crate) fn weight_row(&self, i: usize) -> &[u8] {
        &self.params[i * self.outputs * 4..(i + 1) * self.outputs * 4]
    }

    /// The bias bytes.
    pub(crate) fn bias_bytes(&self) -> &[u8] {
        &self.params[self.inputs * self.outputs * 4..]
    }

    fn tensor(&self, at: usize) -> TensorQuant {
        TensorQuant {
            scale: read_f32(self.params, at / 4),
            zero_point: u32_at(self.params, at + 4) as i32,
        }
    }

    fn is_int8(&self) -> bool {
        self.weight_type == WeightType::Int8
    }

    /// Quantisation of an int8 layer's input; `None` for f32 layers.
    #[must_use]
    pub fn input_quant(&self) -> Option<TensorQuant> {
        self.is_int8().then(|| self.input_tensor())
    }

    /// Quantisation of an int8 layer's output; `None` for f32 layers.
    #[must_use]
    pub fn output_quant(&self) -> Option<TensorQuant> {
        self.is_int8().then(|| self.output_tensor())
    }

    /// Channel `o` of an int8 layer; `None` for f32 layers or a missing output.
    #[must_use]
    pub fn channel(&self, o: usize) -> Option<Channel> {
        (self.is_int8() && o < self.outputs).then(|| self.channel_at(o))
    }

    /// The int8 weight from input `i` to output `o`; `None` for f32 layers
    /// or a missing input or output.
    #[must_use]
    pub fn weight_q(&self, i: usize, o: usize) -> Option<i8> {
        (self.is_int8() && i < self.inputs && o < self.outputs).then(|| self.weight_q_at(i, o))
    }

    /// The input tensor of an int8 layer.
    pub(crate) fn input_tensor(&self) -> TensorQuant {
        self.tensor(0)
    }

    /// The output tensor of an int8 layer.
    pub(crate) fn output_tensor(&self) -> TensorQuant {
        self.tensor(8)
    }

    /// Channel `o` of an int8 layer, `o` below the padded output count.
    fn channel_at(&self, o: usize) -> Channel {
        let at = TENSORS + CHANNEL * o;
        Channel {
            bias: u32_at(self.params, at) as i32,
            multiplier: u32_at(self.params, at + 4) as i32,
            shift: u32_at(self.params, at + 8) as i32,
            weight_scale_bits: u32_at(self.params, at + 12),
        }
    }

    fn weight_q_at(&self, i: usize, o: usize) -> i8 {
        self.params[self.int8_weights_start() + blocked_index(padded(self.inputs), i, o)] as i8
    }

    pub(crate) fn int8_weights_start(&self) -> usize {
        TENSORS + CHANNEL * padded(self.outputs)
    }
}

/// Where the weight from input `i` to output `o` sits in an int8 layer's
/// blocked weights with `inputs_padded` (padded) inputs.
fn blocked_index(inputs_padded: usize, i: usize, o: usize) -> usize {
    let (block, j) = (o / 4, o % 4);
    let (group, t) = (i / 4, i % 4);
    ((block * (inputs_padded / 4) + group) * 4 + j) * 4 + t
}

fn param_bytes(inputs: usize, outputs: usize, weight_type: WeightType) -> usize {
    match weight_type {
        WeightType::F32 => 4 * (inputs * outputs + outputs),
        WeightType::Int8 => {
            let (i, o) = (padded(inputs), padded(outputs));
            TENSORS + CHANNEL * o + i * o
        }
    }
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
    pub(crate) weight_type: WeightType,
}

/// Layer `k` of a blob that [`parse`] accepted.
pub(crate) fn layer(blob: &[u8], layers: usize, k: usize) -> LayerView<'_> {
    let weight_type = version_weight_type(u16_at(blob, 4)).unwrap_or(WeightType::F32);
    let mut offset = HEADER + LAYER_ENTRY * layers;
    for j in 0..k {
        let e = HEADER + LAYER_ENTRY * j;
        offset += param_bytes(
            usize::from(u16_at(blob, e)),
            usize::from(u16_at(blob, e + 2)),
            weight_type,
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
        weight_type,
        params: &blob[offset..offset + param_bytes(inputs, outputs, weight_type)],
    }
}

/// The weight type every layer of a file of this version has.
fn version_weight_type(version: u16) -> Option<WeightType> {
    match version {
        ACTOR_FORMAT_VERSION => Some(WeightType::F32),
        INT8_ACTOR_FORMAT_VERSION => Some(WeightType::Int8),
        _ => None,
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
    let Some(weight_type) = version_weight_type(version) else {
        return Err(ActorError::UnsupportedVersion { found: version });
    };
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
        if blob[e + 5] != weight_type as u8 {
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
        if weight_type == WeightType::Int8
            && blob[e + 4] == Activation::Tanh as u8
            && k + 1 < layers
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
            WeightType::Int8 => max_width.max(padded(outputs)).max(padded(inputs)),
        };
        implied = implied.saturating_add(param_bytes(inputs, outputs, weight_type));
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
        match weight_type {
            WeightType::F32 => {
                if view
                    .params
                    .chunks_exact(4)
                    .any(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
                {
                    return Err(ActorError::NonFiniteParameter { layer: k });
                }
            }
            WeightType::Int8 => {
                let previous = (k > 0).then(|| layer(blob, layers, k - 1).output_tensor());
                check_int8(&view, previous)
                    .map_err(|reason| ActorError::BadQuantisation { layer: k, reason })?;
            }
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
        weight_type,
    })
}

/// What is wrong with an int8 layer's parameters, if anything; `previous`
/// is the previous layer's output tensor.
fn check_int8(view: &LayerView<'_>, previous: Option<TensorQuant>) -> Result<(), &'static str> {
    let (input, output) = (view.input_tensor(), view.output_tensor());
    for t in [input, output] {
        if !(t.scale.is_finite() && t.scale > 0.0) {
            return Err("has a tensor scale that is not a positive finite number");
        }
        if !(-128..=127).contains(&t.zero_point) {
            return Err("has a tensor zero point outside -128..=127");
        }
    }
    if previous.is_some_and(|p| {
        p.scale.to_bits() != input.scale.to_bits() || p.zero_point != input.zero_point
    }) {
        return Err("reads its input with other quantisation than the previous layer wrote it");
    }
    for o in 0..padded(view.outputs) {
        let c = view.channel_at(o);
        if o >= view.outputs {
            if c != (Channel {
                bias: 0,
                multiplier: 0,
                shift: 0,
                weight_scale_bits: 0,
            }) {
                return Err("has a padding channel that is not zero");
            }
            continue;
        }
        if !(c.weight_scale().is_finite() && c.weight_scale() > 0.0) {
            return Err("has a weight scale that is not a positive finite number");
        }
        if c.multiplier < 0 || !(-31..=30).contains(&c.shift) {
            return Err("has a negative multiplier or a shift outside -31..=30");
        }
    }
    let (ip, op) = (padded(view.inputs), padded(view.outputs));
    let weights = &view.params[view.int8_weights_start()..];
    for o in 0..op {
        for i in 0..ip {
            let w = weights[blocked_index(ip, i, o)] as i8;
            let pad = o >= view.outputs || i >= view.inputs;
            if pad && w != 0 {
                return Err("has a padding weight that is not zero");
            }
            if w == i8::MIN {
                return Err("has a weight of -128 (symmetric weights lie in -127..=127)");
            }
        }
    }
    Ok(())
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

/// Bytes an int8 actor with these layers takes.
#[must_use]
pub fn encoded_len_int8(layers: &[Int8LayerSpec<'_>]) -> usize {
    let params = layers.iter().fold(0usize, |sum, l| {
        let (i, o) = (
            padded(l.inputs.min(MAX_WIDTH)),
            padded(l.outputs.min(MAX_WIDTH)),
        );
        sum.saturating_add(TENSORS + CHANNEL * o + i * o)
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
    let out = start_blob(meta, ACTOR_FORMAT_VERSION, layers.len(), total, out)?;
    let mut at = HEADER + LAYER_ENTRY * layers.len();
    for (k, l) in layers.iter().enumerate() {
        write_layer_entry(out, k, l.inputs, l.outputs, l.activation, WeightType::F32);
        for v in l.weights.iter().chain(l.biases) {
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
            at += 4;
        }
    }
    seal(out)
}

/// Encodes an int8 actor (format version 2) into the start of `out` and
/// returns its length; parsed back before returning, like [`write_actor`].
pub fn write_int8_actor(
    meta: &ActorMeta,
    layers: &[Int8LayerSpec<'_>],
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
        if l.weights.len() != l.inputs * l.outputs || l.channels.len() != l.outputs {
            return Err(ActorError::LayerShape {
                layer: k,
                reason: "has a weight or channel count that does not match its sizes",
            });
        }
    }
    let total = encoded_len_int8(layers);
    let out = start_blob(meta, INT8_ACTOR_FORMAT_VERSION, layers.len(), total, out)?;
    let mut at = HEADER + LAYER_ENTRY * layers.len();
    for (k, l) in layers.iter().enumerate() {
        write_layer_entry(out, k, l.inputs, l.outputs, l.activation, WeightType::Int8);
        for t in [l.input, l.output] {
            out[at..at + 4].copy_from_slice(&t.scale.to_le_bytes());
            out[at + 4..at + 8].copy_from_slice(&t.zero_point.to_le_bytes());
            at += 8;
        }
        for c in l.channels {
            for v in [
                c.bias as u32,
                c.multiplier as u32,
                c.shift as u32,
                c.weight_scale_bits,
            ] {
                out[at..at + 4].copy_from_slice(&v.to_le_bytes());
                at += 4;
            }
        }
        // Padding channels stay zero.
        at += CHANNEL * (padded(l.outputs) - l.outputs);
        let ip = padded(l.inputs);
        for i in 0..l.inputs {
            for o in 0..l.outputs {
                out[at + blocked_index(ip, i, o)] = l.weights[i * l.outputs + o] as u8;
            }
        }
        at += ip * padded(l.outputs);
    }
    seal(out)
}

/// Checks the buffer, zeroes it and writes the header of an actor blob.
fn start_blob<'o>(
    meta: &ActorMeta,
    version: u16,
    layers: usize,
    total: usize,
    out: &'o mut [u8],
) -> Result<&'o mut [u8], ActorError> {
    if out.len() < total {
        return Err(ActorError::BufferTooSmall {
            needed: total,
            got: out.len(),
        });
    }
    let out = &mut out[..total];
    out.fill(0);
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&version.to_le_bytes());
    out[6..8].copy_from_slice(&(layers as u16).to_le_bytes());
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
    let params = total - HEADER - LAYER_ENTRY * layers - CRC;
    out[48..52].copy_from_slice(&(params as u32).to_le_bytes());
    Ok(out)
}

fn write_layer_entry(
    out: &mut [u8],
    k: usize,
    inputs: usize,
    outputs: usize,
    activation: Activation,
    weight_type: WeightType,
) {
    let e = HEADER + LAYER_ENTRY * k;
    out[e..e + 2].copy_from_slice(&(inputs as u16).to_le_bytes());
    out[e + 2..e + 4].copy_from_slice(&(outputs as u16).to_le_bytes());
    out[e + 4] = activation as u8;
    out[e + 5] = weight_type as u8;
}

/// Writes the checksum of a filled blob and parses it back.
fn seal(out: &mut [u8]) -> Result<usize, ActorError> {
    let total = out.len();
    let crc = crc32(&out[..total - CRC]);
    out[total - CRC..].copy_from_slice(&crc.to_le_bytes());
    parse(out)?;
    Ok(total)
}
