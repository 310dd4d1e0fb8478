//! Actor inference: an MLP read in place from its file bytes and evaluated
//! into caller-provided scratch memory.
//!
//! Each output sums its inputs in input order with separate multiplies and
//! adds (Rust never fuses them), so the firmware and the host produce the same
//! bits; looping over inputs outermost keeps that order while letting the
//! compiler vectorise across outputs.

use crate::actor_format::{self, Activation, ActorError, ActorMeta, LayerView, Parsed};
use crate::math::{Vec2, clamp_to_unit_disk};
use crate::observation::ObservationLayout;
use crate::scenario::Scenario;
use core::fmt;

/// A validated actor borrowing its bytes.
#[derive(Clone, Copy, Debug)]
pub struct Actor<'a> {
    blob: &'a [u8],
    parsed: Parsed,
}

/// An inference call that could not be served.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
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
        actor_format::parse(blob).map(|parsed| Self { blob, parsed })
    }

    /// What the file says about the actor.
    #[must_use]
    pub fn meta(&self) -> &ActorMeta {
        &self.parsed.meta
    }

    /// Number of layers.
    #[must_use]
    pub fn layer_count(&self) -> usize {
        self.parsed.layers
    }

    /// Layer `k`, if the actor has that many.
    #[must_use]
    pub fn layer(&self, k: usize) -> Option<LayerView<'a>> {
        (k < self.parsed.layers).then(|| actor_format::layer(self.blob, self.parsed.layers, k))
    }

    /// Values an observation has.
    #[must_use]
    pub fn observation_len(&self) -> usize {
        self.parsed.meta.layout.len()
    }

    /// Scratch values [`Actor::forward`] needs: two of the widest layer.
    #[must_use]
    pub fn scratch_len(&self) -> usize {
        2 * self.parsed.max_width
    }

    /// The file's bytes.
    #[must_use]
    pub fn bytes(&self) -> &'a [u8] {
        self.blob
    }

    /// Checks that the actor reads this scenario's observations.
    pub fn check_scenario(&self, scenario: &Scenario) -> Result<(), ActorError> {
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

    /// The network's raw two outputs for `obs`.
    pub fn forward(&self, obs: &[f32], scratch: &mut [f32]) -> Result<[f32; 2], InferenceError> {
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
        let width = self.parsed.max_width;
        if scratch.len() < 2 * width {
            return Err(InferenceError::ScratchTooSmall {
                needed: 2 * width,
                got: scratch.len(),
            });
        }
        let (mut a, mut b) = scratch[..2 * width].split_at_mut(width);
        for k in 0..self.parsed.layers {
            let layer = actor_format::layer(self.blob, self.parsed.layers, k);
            let input: &[f32] = if k == 0 { obs } else { &a[..layer.inputs] };
            dense(&layer, input, &mut b[..layer.outputs]);
            core::mem::swap(&mut a, &mut b);
        }
        Ok([a[0], a[1]])
    }

    /// The velocity command for `obs`: the outputs limited to the unit disk.
    pub fn act(&self, obs: &[f32], scratch: &mut [f32]) -> Result<Vec2, InferenceError> {
        let [x, y] = self.forward(obs, scratch)?;
        Ok(clamp_to_unit_disk(Vec2::new(x, y)))
    }
}

/// `out = activation(W^T input + b)` for one f32 layer.
fn dense(layer: &LayerView<'_>, input: &[f32], out: &mut [f32]) {
    for (o, c) in out.iter_mut().zip(layer.bias_bytes().chunks_exact(4)) {
        *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    }
    for (i, x) in input.iter().enumerate() {
        for (o, c) in out.iter_mut().zip(layer.weight_row(i).chunks_exact(4)) {
            *o += f32::from_le_bytes([c[0], c[1], c[2], c[3]]) * x;
        }
    }
    match layer.activation {
        Activation::Identity => {}
        Activation::Relu => out.iter_mut().for_each(|v| *v = v.max(0.0)),
        Activation::Tanh => out.iter_mut().for_each(|v| *v = libm::tanhf(*v)),
    }
}
