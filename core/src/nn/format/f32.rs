//! f32 layers (versions 1 and 3): f32 parameters, read in place by inference and
//! written by [`crate::write_actor`].
//!
//! Weight type 0 (f32): `inputs x outputs` weights stored
//! input-major (the weight from input `i` to output `o` at `i * outputs + o`),
//! then `outputs` biases.

use super::header::{
    Activation, ActorError, ActorMeta, HEADER, LAYER_ENTRY, LayerView, WeightType, check_layers,
    file_len, start_blob, write_layer_entry,
};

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

impl LayerView<'_> {
    /// The weight bytes of input `i`: `outputs` little-endian f32 values.
    pub(crate) fn weight_row(&self, i: usize) -> &[u8] {
        let row = self.outputs * 4;
        self.params
            .get(i * row..)
            .and_then(|r| r.get(..row))
            .unwrap_or(&[])
    }

    /// The bias bytes.
    pub(crate) fn bias_bytes(&self) -> &[u8] {
        self.params
            .get(self.inputs * self.outputs * 4..)
            .unwrap_or(&[])
    }
}

/// Bytes an actor of `meta` with these layers takes.
#[must_use]
pub fn encoded_len(meta: &ActorMeta, layers: &[LayerSpec<'_>]) -> usize {
    file_len(meta, layers.len(), param_bytes(layers))
}

fn param_bytes(layers: &[LayerSpec<'_>]) -> usize {
    layers.iter().fold(0usize, |sum, l| {
        let weights = l.inputs.saturating_mul(l.outputs).saturating_add(l.outputs);
        sum.saturating_add(weights.saturating_mul(4))
    })
}

/// Parameter bytes of an f32 layer: weights, then biases.
pub(super) fn f32_param_bytes(inputs: usize, outputs: usize) -> usize {
    4 * (inputs * outputs + outputs)
}

/// Whether every weight and bias of an f32 layer is finite.
pub(super) fn f32_params_finite(view: &LayerView<'_>) -> bool {
    !view
        .params
        .chunks_exact(4)
        .any(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
}

/// Checks `layers` and writes an f32 actor into the start of `out`,
/// all but its checksum (see [`crate::write_actor`]); returns the blob.
pub(super) fn encode_f32<'o>(
    meta: &ActorMeta,
    layers: &[LayerSpec<'_>],
    out: &'o mut [u8],
) -> Result<&'o mut [u8], ActorError> {
    check_layers(
        layers.iter().map(|l| {
            let fits = l.weights.len() == l.inputs * l.outputs && l.biases.len() == l.outputs;
            (l.inputs, l.outputs, fits)
        }),
        "has a weight or bias count that does not match its sizes",
    )?;
    let out = start_blob(
        meta,
        WeightType::F32,
        layers.len(),
        param_bytes(layers),
        out,
    )?;
    let mut at = HEADER + LAYER_ENTRY * layers.len();
    for (k, l) in layers.iter().enumerate() {
        write_layer_entry(out, k, l.inputs, l.outputs, l.activation, WeightType::F32);
        for v in l.weights.iter().chain(l.biases) {
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
            at += 4;
        }
    }
    Ok(out)
}
