//! int8 layers (versions 2 and 3): int8 parameters and their quantisation, read in place
//! by integer-only inference and written by [`crate::write_int8_actor`].
//!
//! Weight type 1 (int8), the TFLite Micro scheme (see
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

use super::header::{
    Activation, ActorError, ActorMeta, HEADER, LAYER_ENTRY, LayerView, MAX_WIDTH, WeightType,
    check_layers, file_len, read_f32, start_blob, u32_at, write_layer_entry,
};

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
/// output `o` (input-major, as in [`crate::LayerSpec`]); the writer blocks them.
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

/// Rounds a layer width up to whole blocks of 4.
pub(crate) const fn padded(n: usize) -> usize {
    n.div_ceil(4) * 4
}

/// Bytes before an int8 layer's channel table: the two tensors.
const TENSORS: usize = 16;
/// Bytes of one int8 channel record.
const CHANNEL: usize = 16;

impl LayerView<'_> {
    fn tensor(&self, at: usize) -> TensorQuant {
        TensorQuant {
            scale: read_f32(self.params, at / 4),
            zero_point: u32_at(self.params, at + 4) as i32,
        }
    }

    /// Int8 or wide int8: quantised either way.
    fn is_int8(&self) -> bool {
        matches!(self.weight_type, WeightType::Int8 | WeightType::Wide)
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
        (self.is_int8() && o < self.outputs).then(|| match self.weight_type {
            WeightType::Wide => self.wide_channel(o),
            _ => self.channel_at(o),
        })
    }

    /// The int8 weight from input `i` to output `o`; `None` for f32 layers
    /// or a missing input or output.
    #[must_use]
    pub fn weight_q(&self, i: usize, o: usize) -> Option<i8> {
        (self.is_int8() && i < self.inputs && o < self.outputs).then(|| match self.weight_type {
            WeightType::Wide => self.wide_weight_q(i, o),
            _ => self.weight_q_at(i, o),
        })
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
    pub(super) fn channel_at(&self, o: usize) -> Channel {
        let at = TENSORS + CHANNEL * o;
        Channel {
            bias: u32_at(self.params, at) as i32,
            multiplier: u32_at(self.params, at + 4) as i32,
            shift: u32_at(self.params, at + 8) as i32,
            weight_scale_bits: u32_at(self.params, at + 12),
        }
    }

    pub(super) fn weight_q_at(&self, i: usize, o: usize) -> i8 {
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

/// Parameter bytes of an int8 layer: tensors, channels and blocked
/// weights, outputs and inputs padded to whole blocks.
pub(super) fn int8_param_bytes(inputs: usize, outputs: usize) -> usize {
    let (i, o) = (padded(inputs), padded(outputs));
    TENSORS + CHANNEL * o + i * o
}

/// What is wrong with an int8 layer's parameters, if anything; `previous`
/// is the previous layer's output tensor.
pub(super) fn check_int8(
    view: &LayerView<'_>,
    previous: Option<TensorQuant>,
) -> Result<(), &'static str> {
    check_tensors(view, previous)?;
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

/// What is wrong with a quantised layer's tensors, if anything: each scale
/// positive and finite, each zero point an int8, and the input quantised as
/// `previous` (the previous layer's output) was.
pub(super) fn check_tensors(
    view: &LayerView<'_>,
    previous: Option<TensorQuant>,
) -> Result<(), &'static str> {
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
    Ok(())
}

/// Bytes an int8 actor of `meta` with these layers takes.
#[must_use]
pub fn encoded_len_int8(meta: &ActorMeta, layers: &[Int8LayerSpec<'_>]) -> usize {
    file_len(meta, layers.len(), param_bytes(layers))
}

fn param_bytes(layers: &[Int8LayerSpec<'_>]) -> usize {
    layers.iter().fold(0usize, |sum, l| {
        let (i, o) = (
            padded(l.inputs.min(MAX_WIDTH)),
            padded(l.outputs.min(MAX_WIDTH)),
        );
        sum.saturating_add(TENSORS + CHANNEL * o + i * o)
    })
}

/// Checks `layers` and writes an int8 actor into the start of `out`,
/// all but its checksum (see [`crate::write_int8_actor`]); returns the blob.
pub(super) fn encode_int8<'o>(
    meta: &ActorMeta,
    layers: &[Int8LayerSpec<'_>],
    out: &'o mut [u8],
) -> Result<&'o mut [u8], ActorError> {
    check_layers(
        layers.iter().map(|l| {
            let fits = l.weights.len() == l.inputs * l.outputs && l.channels.len() == l.outputs;
            (l.inputs, l.outputs, fits)
        }),
        "has a weight or channel count that does not match its sizes",
    )?;
    let out = start_blob(
        meta,
        WeightType::Int8,
        layers.len(),
        param_bytes(layers),
        out,
    )?;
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
    Ok(out)
}
