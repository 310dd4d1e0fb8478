//! Actor inference: an MLP read in place from its file bytes and evaluated
//! into caller-provided scratch memory.
//!
//! f32 layers: each output sums its inputs in input order with separate
//! multiplies and adds (Rust never fuses them), so the firmware and the host
//! produce the same bits; looping over inputs outermost keeps that order while
//! letting the compiler vectorise across outputs.
//!
//! int8 layers are integer-only: the observation is quantised once, each layer
//! accumulates in int32 and requantises to int8, and only the last layer's
//! outputs are dequantised (then tanh, if the layer has it) into f32: a
//! velocity, or a score per evader for a target choice. Dequantising rather
//! than a lookup table keeps the output at full resolution for a multiply
//! and a tanh per output. The int8 path
//! keeps its inputs as packed pairs of int16 (value minus zero point, the
//! operand of `SMLAD`) in the same 32-bit scratch cells an f32 actor uses,
//! stored by bit pattern, so callers size one buffer for either kind.

use super::format::file::{self, Parsed};
use super::format::header::{
    Activation, ActorError, ActorMeta, BasePolicy, LayerView, ScenarioSummary, WeightType,
};
use super::format::int8::padded;
use super::quant::{
    dot4, le_word, pack2, pack4, quantize, requantize, wide_layer, wide_layer_plain,
};
use crate::game::observation::ObservationLayout;
use crate::game::params::MAX_EVADERS;
use crate::game::pursuit::{chosen_command, greedy_command};
use crate::game::scenario::Scenario;
use crate::num::real::{Real, Vec2, clamp_to_unit_disk};
use core::fmt;
use core::ops::Deref;

/// Most outputs an actor gives: a score per evader.
const MAX_OUTPUTS: usize = MAX_EVADERS;

/// An actor's outputs ([`Actor::forward`]): its last layer's values, a
/// velocity (two) or a score per evader (a target choice); read as a slice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    values: [f32; MAX_OUTPUTS],
    len: usize,
}

impl Deref for Outputs {
    type Target = [f32];

    fn deref(&self) -> &[f32] {
        self.values.get(..self.len).unwrap_or(&[])
    }
}

/// A validated actor borrowing its bytes.
#[derive(Clone, Copy, Debug)]
pub struct Actor<'a> {
    blob: &'a [u8],
    parsed: Parsed,
}

/// An inference call that could not be served.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum InferenceError {
    /// The observation has the wrong length.
    ObservationLength {
        /// Length the actor reads.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The observation holds a NaN or infinite value.
    NonFiniteObservation {
        /// Index of the first such value.
        index: usize,
    },
    /// The scratch buffer is too short (see [`Actor::scratch_len`]).
    ScratchTooSmall {
        /// Values needed.
        needed: usize,
        /// Values available.
        got: usize,
    },
}

impl fmt::Display for InferenceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ObservationLength { expected, got } => {
                write!(
                    f,
                    "the actor reads observations of {expected} values, got {got}"
                )
            }
            Self::NonFiniteObservation { index } => {
                write!(f, "observation value {index} is not a finite number")
            }
            Self::ScratchTooSmall { needed, got } => {
                write!(f, "inference needs {needed} scratch values, got {got}")
            }
        }
    }
}

impl core::error::Error for InferenceError {}

impl<'a> Actor<'a> {
    /// Parses and checks an actor file (see [`crate::ACTOR_FORMAT_VERSION`]).
    pub fn parse(blob: &'a [u8]) -> Result<Self, ActorError> {
        file::parse(blob).map(|parsed| Self { blob, parsed })
    }

    /// What the file says about the actor.
    #[must_use]
    pub fn meta(&self) -> &ActorMeta {
        &self.parsed.meta
    }

    /// The file's format version (see [`crate::ACTOR_FORMAT_VERSION`]).
    #[must_use]
    pub fn format_version(&self) -> u16 {
        u16::from_le_bytes([self.blob[4], self.blob[5]])
    }

    /// Number of layers.
    #[must_use]
    pub fn layer_count(&self) -> usize {
        self.parsed.layers
    }

    /// Layer `k`, if the actor has that many.
    #[must_use]
    pub fn layer(&self, k: usize) -> Option<LayerView<'a>> {
        (k < self.parsed.layers).then(|| file::layer(self.blob, self.parsed.layers, k))
    }

    /// Values an observation has.
    #[must_use]
    pub fn observation_len(&self) -> usize {
        self.parsed.meta.layout.len()
    }

    /// Scratch values [`Actor::forward`] needs: two of the widest layer
    /// (f32), or one of the widest layer rounded up to whole blocks (int8).
    #[must_use]
    pub fn scratch_len(&self) -> usize {
        match self.parsed.weight_type {
            WeightType::F32 => 2 * self.parsed.max_width,
            WeightType::Int8 | WeightType::Wide => self.parsed.max_width,
        }
    }

    /// How the actor's parameters are stored.
    #[must_use]
    pub fn weight_type(&self) -> WeightType {
        self.parsed.weight_type
    }

    /// The file's bytes.
    #[must_use]
    pub fn bytes(&self) -> &'a [u8] {
        self.blob
    }

    /// Checks that the actor reads this scenario's observations.
    pub fn check_scenario<S: Real, const N: usize>(
        &self,
        scenario: &Scenario<S, N>,
    ) -> Result<(), ActorError> {
        let expected = ObservationLayout::for_scenario(scenario);
        if expected == self.parsed.meta.layout {
            Ok(())
        } else {
            Err(ActorError::LayoutMismatch {
                scenario: expected,
                actor: self.parsed.meta.layout,
            })
        }
    }

    /// Checks that the actor was trained for this game: its observations
    /// ([`Actor::check_scenario`]) and the values it records (evader
    /// strategy, step limit, arena, speeds, time step, capture radius and,
    /// from format version 7, how agents start), naming the first that
    /// differs.
    pub fn check_game<S: Real, const N: usize>(
        &self,
        scenario: &Scenario<S, N>,
    ) -> Result<(), ActorError> {
        self.check_scenario(scenario)?;
        match self
            .parsed
            .meta
            .scenario
            .first_difference(&ScenarioSummary::of(scenario))
        {
            None => Ok(()),
            Some(field) => Err(ActorError::OtherGame { field }),
        }
    }

    /// Outputs the network gives: 2, or one per evader for a target choice.
    #[must_use]
    pub fn output_len(&self) -> usize {
        let meta = &self.parsed.meta;
        meta.base.outputs(&meta.layout)
    }

    /// The network's raw outputs for `obs`.
    pub fn forward(&self, obs: &[f32], scratch: &mut [f32]) -> Result<Outputs, InferenceError> {
        let expected = self.observation_len();
        if obs.len() != expected {
            return Err(InferenceError::ObservationLength {
                expected,
                got: obs.len(),
            });
        }
        if let Some(index) = obs.iter().position(|v| !v.is_finite()) {
            return Err(InferenceError::NonFiniteObservation { index });
        }
        let needed = self.scratch_len();
        let got = scratch.len();
        let Some(scratch) = scratch.get_mut(..needed) else {
            return Err(InferenceError::ScratchTooSmall { needed, got });
        };
        match self.parsed.weight_type {
            WeightType::Int8 | WeightType::Wide => return Ok(self.forward_quantised(obs, scratch)),
            WeightType::F32 => {}
        }
        // Slices by `get`: the parser has checked every width against
        // `max_width`, and the step path must not be able to panic.
        let (mut a, mut b) = scratch.split_at_mut(scratch.len() / 2);
        for (k, layer) in file::layers(self.blob, self.parsed.layers).enumerate() {
            let input: &[f32] = if k == 0 {
                obs
            } else {
                a.get(..layer.inputs).unwrap_or(&[])
            };
            dense(&layer, input, b.get_mut(..layer.outputs).unwrap_or(&mut []));
            core::mem::swap(&mut a, &mut b);
        }
        let mut out = Outputs {
            values: [0.0; MAX_OUTPUTS],
            len: self.output_len().min(MAX_OUTPUTS),
        };
        for (o, v) in out.values.iter_mut().zip(a.iter()).take(out.len) {
            *o = *v;
        }
        Ok(out)
    }

    /// int8 or wide int8 inference on a checked observation; `scratch`
    /// holds [`Actor::scratch_len`] cells. Both quantise the observation
    /// once and run integer layers; the wide kind packs its inputs in natural
    /// pairs and requantises as `format/wide.rs` says. Layers are walked once
    /// and read by `get`: no panic is reachable on this path.
    fn forward_quantised(&self, obs: &[f32], scratch: &mut [f32]) -> Outputs {
        let wide = self.parsed.weight_type == WeightType::Wide;
        // The DSP kernel reads whole words: a blob the caller did not align
        // takes the plain path, which gives the same bits.
        let aligned = self.blob.as_ptr().align_offset(4) == 0;
        let (mut a, mut b) = scratch.split_at_mut(scratch.len() / 2);
        let (mut scale, mut activation) = (1.0, Activation::Identity);
        for (k, layer) in file::layers(self.blob, self.parsed.layers).enumerate() {
            let words = padded(layer.inputs) / 2;
            if k == 0 {
                let q = layer.input_tensor();
                let value = |i: usize| {
                    obs.get(i).map_or(0, |x| {
                        i16::from(quantize(*x, q.scale, q.zero_point)) - q.zero_point as i16
                    })
                };
                let groups = a.as_chunks_mut::<2>().0.iter_mut().take(words / 2);
                for (g, cells) in groups.enumerate() {
                    let v = [0, 1, 2, 3].map(|t| value(4 * g + t));
                    let (lo, hi) = if wide {
                        let pair = |x: usize| pack2(i32::from(v[x]), i32::from(v[x + 1]));
                        (pair(0), pair(2))
                    } else {
                        pack4(v)
                    };
                    cells[0] = f32::from_bits(lo);
                    cells[1] = f32::from_bits(hi);
                }
            }
            let input = a.get(..words).unwrap_or(&[]);
            if wide {
                dense_wide(&layer, input, b, aligned);
            } else {
                dense_int8(&layer, input, b);
            }
            core::mem::swap(&mut a, &mut b);
            (scale, activation) = (layer.output_tensor().scale, layer.activation);
        }
        // The last layer's outputs, minus the zero point, packed in `a`: in
        // natural pairs (wide), or per block of 4 as outputs 0 and 2, then 1
        // and 3 (int8).
        let packed = |o: usize| {
            let (cell, half) = if wide {
                (o / 2, o % 2)
            } else {
                (2 * (o / 4) + o % 2, (o % 4) / 2)
            };
            let bits = a.get(cell).map_or(0, |c| c.to_bits() >> (16 * half));
            i32::from(bits as u16 as i16)
        };
        let mut out = Outputs {
            values: [0.0; MAX_OUTPUTS],
            len: self.output_len().min(MAX_OUTPUTS),
        };
        for (o, v) in out.values.iter_mut().enumerate().take(out.len) {
            let y = scale * packed(o) as f32;
            *v = match activation {
                Activation::Tanh => libm::tanhf(y),
                Activation::Relu => y.max(0.0),
                Activation::Identity => y,
            };
        }
        out
    }

    /// The velocity command for `obs`: the outputs, added to the base
    /// policy's command if the actor has one, limited to the unit disk; for
    /// a target choice, the heading toward the free evader scored highest.
    pub fn act(&self, obs: &[f32], scratch: &mut [f32]) -> Result<Vec2, InferenceError> {
        let out = self.forward(obs, scratch)?;
        let meta = &self.parsed.meta;
        let half_extent = meta.scenario.half_extent();
        let own = || {
            Vec2::new(
                out.first().copied().unwrap_or(0.0),
                out.get(1).copied().unwrap_or(0.0),
            )
        };
        let command = match meta.base {
            BasePolicy::None => own(),
            BasePolicy::Greedy => greedy_command(obs, &meta.layout, half_extent) + own(),
            BasePolicy::TargetChoice => chosen_command(obs, &meta.layout, half_extent, &out),
        };
        Ok(clamp_to_unit_disk(command))
    }
}

/// One int8 layer: `input` holds the packed inputs minus their zero point
/// (two cells per block of 4), `out` receives the outputs packed the same way
/// for the next layer.
fn dense_int8(layer: &LayerView<'_>, input: &[f32], out: &mut [f32]) {
    let zero = layer.output_tensor().zero_point;
    // ReLU fused into the clamp: real zero is the zero point.
    let low = if layer.activation == Activation::Relu {
        zero.max(-128)
    } else {
        -128
    };
    let p = layer.params;
    let start = layer.int8_weights_start();
    // Whole blocks of 4 outputs: 64 bytes of channels, 16 bytes of weights
    // per group of 4 inputs; fixed-size chunks keep bounds checks out of the loop.
    let (channels, _) = p.get(16..start).unwrap_or(&[]).as_chunks::<64>();
    let (inputs, _) = input.as_chunks::<2>();
    let (cells, _) = out.as_chunks_mut::<2>();
    let size = 16 * inputs.len();
    let weights = p.get(start..).unwrap_or(&[]);
    for (block, (ch, cells)) in channels.iter().zip(cells).enumerate() {
        let Some(w) = weights.get(block * size..).and_then(|w| w.get(..size)) else {
            break;
        };
        let field = |j: usize, f: usize| le_word(ch, 16 * j + 4 * f) as i32;
        // Four named accumulators stay in registers even at opt-level "s".
        let [mut a0, mut a1, mut a2, mut a3] = [0, 1, 2, 3].map(|j| field(j, 0));
        let (w, _) = w.as_chunks::<16>();
        for (w, x) in w.iter().zip(inputs) {
            let (xa, xb) = (x[0].to_bits(), x[1].to_bits());
            let word =
                |j: usize| u32::from_le_bytes([w[4 * j], w[4 * j + 1], w[4 * j + 2], w[4 * j + 3]]);
            a0 = dot4(a0, word(0), xa, xb);
            a1 = dot4(a1, word(1), xa, xb);
            a2 = dot4(a2, word(2), xa, xb);
            a3 = dot4(a3, word(3), xa, xb);
        }
        let mut v = [0i16; 4];
        for (j, (v, acc)) in v.iter_mut().zip([a0, a1, a2, a3]).enumerate() {
            let y = requantize(acc, field(j, 1), field(j, 2));
            *v = (y.saturating_add(zero).max(low).min(127) - zero) as i16;
        }
        let (xa, xb) = pack4(v);
        cells[0] = f32::from_bits(xa);
        cells[1] = f32::from_bits(xb);
    }
}

/// One wide layer: `input` holds the packed input pairs minus their zero
/// point, `out` receives the outputs packed the same way for the next layer.
/// `aligned`: the parameters sit at word addresses, so the DSP kernel may
/// read them.
fn dense_wide(layer: &LayerView<'_>, input: &[f32], out: &mut [f32], aligned: bool) {
    let zero = layer.output_tensor().zero_point;
    // ReLU fused into the clamp, in zero-point-free terms.
    let floor = if layer.activation == Activation::Relu {
        0
    } else {
        i32::from(i16::MIN)
    };
    let blocks = layer.params.get(layer.wide_block_start(0)..).unwrap_or(&[]);
    let (zeros, floors) = (pack2(zero, zero), pack2(floor, floor));
    let cells = (padded(layer.outputs) / 2).min(out.len());
    let out = &mut out[..cells];
    if aligned {
        wide_layer(blocks, input, out, zeros, floors);
    } else {
        wide_layer_plain(blocks, input, out, zeros, floors);
    }
}

/// `out = activation(W^T input + b)` for one f32 layer.
fn dense(layer: &LayerView<'_>, input: &[f32], out: &mut [f32]) {
    for (o, c) in out.iter_mut().zip(layer.bias_bytes().as_chunks::<4>().0) {
        *o = f32::from_le_bytes(*c);
    }
    for (i, x) in input.iter().enumerate() {
        for (o, c) in out.iter_mut().zip(layer.weight_row(i).as_chunks::<4>().0) {
            *o += f32::from_le_bytes(*c) * x;
        }
    }
    match layer.activation {
        Activation::Identity => {}
        Activation::Relu => out.iter_mut().for_each(|v| *v = v.max(0.0)),
        Activation::Tanh => out.iter_mut().for_each(|v| *v = libm::tanhf(*v)),
    }
}
