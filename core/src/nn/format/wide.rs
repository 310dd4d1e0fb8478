//! Wide int8 layers (version 4): the int8 actor's weights, channels and
//! tensors laid out for the Cortex-M4's DSP kernel, written from an int8
//! actor file by [`crate::widen_int8_actor`] (`corral export --quantize
//! int8-wide`). It trades flash for speed: each weight is stored as an int16
//! so one `SMLAD` takes two of them with no `SXTB16` unpacking, a block's
//! fields lie in the order the kernel reads them, and requantisation rounds
//! once instead of twice.
//!
//! Weight type 2 (wide int8). With `I` and `O` the inputs and outputs rounded
//! up to multiples of 4 (padding is zero):
//!
//! | bytes | field |
//! |---|---|
//! | 8 | input tensor: f32 scale, i32 zero point |
//! | 8 | output tensor: f32 scale, i32 zero point |
//! | 4 O | per output: f32 weight scale `s_w` |
//! | per block of 4 outputs: 16 | the 4 outputs' i32 biases (at `s_in * s_w`) |
//! | 8 I | weights as int16 (in `-127..=127`): per pair of inputs, per output of the block, the pair |
//! | 64 | per output: i32 multiplier `m`, left shift `l`, rounding `c`, right shift `r` |
//!
//! An output's accumulator `x` becomes `clamp((high32((x << l) * m) + c) >> r,
//! -128, 127)`, where `high32` keeps the upper half of the 64-bit product
//! (`SMMLA` adds `c` in the same instruction) and `c = 2^(r-1) + z 2^r`
//! rounds halves up and adds the output's zero point `z`. `m`, `l` and `r`
//! come from the int8 channel's multiplier and shift: `l - r = shift + 1`.

use super::header::{
    ActorError, ActorMeta, HEADER, LAYER_ENTRY, LayerView, WeightType, read_f32, start_blob,
    u32_at, write_layer_entry,
};
use super::int8::{Channel, TensorQuant, padded};

/// Bytes before a wide layer's weight scales: the two tensors.
const TENSORS: usize = 16;
/// Bytes of one output's requantisation record.
const REQUANT: usize = 16;

/// Bytes of one block of 4 outputs with `inputs_padded` inputs.
pub(crate) const fn block_bytes(inputs_padded: usize) -> usize {
    16 + 8 * inputs_padded + 4 * REQUANT
}

/// Parameter bytes of a wide layer.
pub(super) fn wide_param_bytes(inputs: usize, outputs: usize) -> usize {
    let (i, o) = (padded(inputs), padded(outputs));
    TENSORS + 4 * o + (o / 4) * block_bytes(i)
}

/// An output's requantisation: multiplier, left shift, rounding (with the
/// zero point), right shift.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Requant {
    pub(crate) multiplier: i32,
    pub(crate) left: u32,
    pub(crate) rounding: i32,
    pub(crate) right: u32,
}

/// Largest right shift: `z 2^r` must fit an i32 for every zero point.
pub(crate) const MAX_RIGHT: u32 = 23;

impl Requant {
    /// The record of an int8 channel `(m, shift)` for an output with zero
    /// point `zero`. Right shifts beyond [`MAX_RIGHT`] drop the multiplier's
    /// lowest bits instead (it keeps at least 23 of them).
    pub(crate) fn of(multiplier: i32, shift: i32, zero: i32) -> Self {
        let total = shift + 1;
        let (mut m, left) = (i64::from(multiplier), total.max(0) as u32);
        let mut right = (-total).max(0) as u32;
        while right > MAX_RIGHT {
            m = (m + 1) >> 1;
            right -= 1;
        }
        Self {
            multiplier: m.min(i64::from(i32::MAX)) as i32,
            left,
            rounding: rounding(right, zero),
            right,
        }
    }
}

/// `2^(r-1) + z 2^r`: half a step up, plus the zero point.
fn rounding(right: u32, zero: i32) -> i32 {
    let half = if right > 0 { 1 << (right - 1) } else { 0 };
    half + (zero << right)
}

impl LayerView<'_> {
    /// Byte offset of block `b` of a wide layer.
    pub(crate) fn wide_block_start(&self, b: usize) -> usize {
        TENSORS + 4 * padded(self.outputs) + b * block_bytes(padded(self.inputs))
    }

    /// Output `o`'s requantisation record in a wide layer, `o` below the
    /// padded output count.
    pub(crate) fn wide_requant(&self, o: usize) -> Requant {
        let at = self.wide_block_start(o / 4) + 16 + 8 * padded(self.inputs) + REQUANT * (o % 4);
        Requant {
            multiplier: u32_at(self.params, at) as i32,
            left: u32_at(self.params, at + 4),
            rounding: u32_at(self.params, at + 8) as i32,
            right: u32_at(self.params, at + 12),
        }
    }

    /// Channel `o` of a wide layer, in the int8 layer's terms.
    pub(super) fn wide_channel(&self, o: usize) -> Channel {
        let r = self.wide_requant(o);
        Channel {
            bias: u32_at(self.params, self.wide_block_start(o / 4) + 4 * (o % 4)) as i32,
            multiplier: r.multiplier,
            // Wrapping: the parser reads channels before it has checked
            // the shifts (found by the actor_file fuzz target); once they
            // are checked (0..=31 each) this is exact.
            shift: r.left.wrapping_sub(r.right).wrapping_sub(1) as i32,
            weight_scale_bits: read_f32(self.params, TENSORS / 4 + o).to_bits(),
        }
    }

    /// The weight from input `i` to output `o` of a wide layer (checked to
    /// lie in `-127..=127`).
    pub(super) fn wide_weight_q(&self, i: usize, o: usize) -> i8 {
        self.wide_weight16(i, o) as i8
    }

    /// The stored int16 of that weight.
    fn wide_weight16(&self, i: usize, o: usize) -> i16 {
        let at = self.wide_block_start(o / 4) + 16 + 16 * (i / 2) + 4 * (o % 4) + 2 * (i % 2);
        i16::from_le_bytes([self.params[at], self.params[at + 1]])
    }
}

/// What is wrong with a wide layer's parameters, if anything; `previous`
/// is the previous layer's output tensor. The tensors are checked as the
/// int8 layer's are (see [`super::int8::check_tensors`]).
pub(super) fn check_wide(
    view: &LayerView<'_>,
    previous: Option<TensorQuant>,
) -> Result<(), &'static str> {
    super::int8::check_tensors(view, previous)?;
    let zero = view.output_tensor().zero_point;
    let (ip, op) = (padded(view.inputs), padded(view.outputs));
    for o in 0..op {
        let pad = o >= view.outputs;
        let scale = read_f32(view.params, TENSORS / 4 + o);
        let c = view.wide_channel(o);
        let r = view.wide_requant(o);
        if pad {
            if scale.to_bits() != 0 || c.bias != 0 || r != Requant::default() {
                return Err("has a padding channel that is not zero");
            }
        } else {
            if !(scale.is_finite() && scale > 0.0) {
                return Err("has a weight scale that is not a positive finite number");
            }
            if r.multiplier < 0 || r.left > 31 || r.right > MAX_RIGHT || (r.left > 0 && r.right > 0)
            {
                return Err("has a negative multiplier, or shifts outside 0..=31 or both nonzero");
            }
            if r.rounding != rounding(r.right, zero) {
                return Err("has a rounding that is not half a step plus the zero point");
            }
        }
        for i in 0..ip {
            let w = view.wide_weight16(i, o);
            if (pad || i >= view.inputs) && w != 0 {
                return Err("has a padding weight that is not zero");
            }
            if !(-127..=127).contains(&w) {
                return Err("has a weight outside -127..=127");
            }
        }
    }
    Ok(())
}

fn put(out: &mut [u8], at: &mut usize, v: u32) {
    out[*at..*at + 4].copy_from_slice(&v.to_le_bytes());
    *at += 4;
}

/// Writes the wide form of the int8 layers `layers` into the start of `out`,
/// all but its checksum; returns the blob.
pub(super) fn encode_wide<'o>(
    meta: &ActorMeta,
    layers: &[LayerView<'_>],
    out: &'o mut [u8],
) -> Result<&'o mut [u8], ActorError> {
    let params = layers.iter().fold(0usize, |sum, l| {
        sum.saturating_add(wide_param_bytes(l.inputs, l.outputs))
    });
    let out = start_blob(meta, WeightType::Wide, layers.len(), params, out)?;
    let mut at = HEADER + LAYER_ENTRY * layers.len();
    for (k, l) in layers.iter().enumerate() {
        write_layer_entry(out, k, l.inputs, l.outputs, l.activation, WeightType::Wide);
        let zero = l.output_tensor().zero_point;
        for t in [l.input_tensor(), l.output_tensor()] {
            put(out, &mut at, t.scale.to_bits());
            put(out, &mut at, t.zero_point as u32);
        }
        let (ip, op) = (padded(l.inputs), padded(l.outputs));
        let channel = |o: usize| (o < l.outputs).then(|| l.channel_at(o));
        for o in 0..op {
            put(out, &mut at, channel(o).map_or(0, |c| c.weight_scale_bits));
        }
        for b in 0..op / 4 {
            for o in 4 * b..4 * b + 4 {
                put(out, &mut at, channel(o).map_or(0, |c| c.bias as u32));
            }
            for pair in 0..ip / 2 {
                for o in 4 * b..4 * b + 4 {
                    let w = |i: usize| {
                        if o < l.outputs && i < l.inputs {
                            u32::from(i16::from(l.weight_q_at(i, o)) as u16)
                        } else {
                            0
                        }
                    };
                    put(out, &mut at, w(2 * pair) | (w(2 * pair + 1) << 16));
                }
            }
            for o in 4 * b..4 * b + 4 {
                let r = channel(o).map_or(Requant::default(), |c| {
                    Requant::of(c.multiplier, c.shift, zero)
                });
                for v in [r.multiplier as u32, r.left, r.rounding as u32, r.right] {
                    put(out, &mut at, v);
                }
            }
        }
    }
    Ok(out)
}
