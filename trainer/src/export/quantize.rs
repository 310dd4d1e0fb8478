//! int8 quantisation of exported actors, the TensorFlow Lite Micro scheme:
//! activation ranges calibrated on observations recorded while the float
//! actor plays real episodes, symmetric per-channel weights (each rounded up
//! or down by those episodes' inputs, then the bias corrected), int32 biases
//! and Q31 requantisation multipliers; written as an actor file of format
//! version 2. Also the float reference of a quantised actor, for tests.

use crate::scenario_file;
use anyhow::{Context, Result, bail};
use corral_core::{
    Activation, Actor, ActorMeta, Channel, Game, Int8LayerSpec, LayerView, MAX_PURSUERS, Scenario,
    TensorQuant, Vec2, WeightType, encoded_len_int8, quantize, quantize_multiplier,
    write_int8_actor,
};
use std::path::Path;

/// Seed of the first calibration episode: apart from training's episode
/// seeds and from [`crate::sim::eval::EVAL_SEED`], so evaluation never scores an
/// actor on the episodes it was calibrated on.
pub const CALIBRATION_SEED: u64 = 1 << 41;

/// Smallest and largest value each tensor took: the observation first,
/// then each layer's output (after ReLU; before a final tanh, which is
/// applied to the dequantised output); and each layer's mean input.
#[derive(Clone, Debug, PartialEq)]
pub struct Ranges {
    /// `[min, max]` per tensor.
    pub tensors: Vec<[f32; 2]>,
    /// Per layer, the mean of each of its inputs over the observations
    /// (empty: no bias correction).
    pub means: Vec<Vec<f64>>,
    /// Per layer, the mean of each product of two of its inputs,
    /// `inputs x inputs` row-major (empty: weights rounded to nearest).
    pub moments: Vec<Vec<f64>>,
    /// Observations seen.
    pub observations: usize,
}

/// Plays `episodes` episodes of `scenario` (seeds from `seed`) with the
/// float actor flying every pursuer and records every tensor's range.
pub fn calibrate(
    actor: &Actor<'_>,
    scenario: &Scenario,
    episodes: usize,
    seed: u64,
) -> Result<Ranges> {
    if actor.weight_type() != WeightType::F32 {
        bail!("calibration needs a float actor");
    }
    if episodes == 0 {
        bail!("calibration needs at least one episode");
    }
    actor
        .check_scenario(scenario)
        .context("the actor does not fit the calibration scenario")?;
    let n = scenario.pursuers();
    let layers: Vec<LayerView<'_>> = (0..actor.layer_count())
        .filter_map(|k| actor.layer(k))
        .collect();
    let mut ranges = Ranges {
        tensors: vec![[f32::INFINITY, f32::NEG_INFINITY]; layers.len() + 1],
        means: layers.iter().map(|l| vec![0.0; l.inputs]).collect(),
        moments: layers
            .iter()
            .map(|l| vec![0.0; l.inputs * l.inputs])
            .collect(),
        observations: 0,
    };
    let mut obs = vec![0.0; actor.observation_len()];
    let mut scratch = vec![0.0; actor.scratch_len()];
    for e in 0..episodes as u64 {
        let mut game = Game::new(scenario, seed + e)?;
        let mut actions = [Vec2::ZERO; MAX_PURSUERS];
        while !game.state().done() {
            for (i, a) in actions[..n].iter_mut().enumerate() {
                game.observe(i, &mut obs)?;
                record(&layers, &obs, &mut ranges);
                ranges.observations += 1;
                *a = actor.act(&obs, &mut scratch)?;
            }
            game.step(&actions[..n])?;
        }
    }
    let seen = ranges.observations.max(1) as f64;
    ranges.means.iter_mut().flatten().for_each(|m| *m /= seen);
    ranges.moments.iter_mut().flatten().for_each(|m| *m /= seen);
    Ok(ranges)
}

/// One float forward pass, widening each tensor's range and summing each
/// layer's inputs.
fn record(layers: &[LayerView<'_>], obs: &[f32], ranges: &mut Ranges) {
    let tensors = &mut ranges.tensors;
    let widen = |r: &mut [f32; 2], v: &[f32]| {
        for x in v {
            r[0] = r[0].min(*x);
            r[1] = r[1].max(*x);
        }
    };
    widen(&mut tensors[0], obs);
    let mut x = obs.to_vec();
    for (k, l) in layers.iter().enumerate() {
        for (m, v) in ranges.means[k].iter_mut().zip(&x) {
            *m += f64::from(*v);
        }
        for (row, a) in ranges.moments[k].chunks_exact_mut(x.len()).zip(&x) {
            for (m, b) in row.iter_mut().zip(&x) {
                *m += f64::from(*a) * f64::from(*b);
            }
        }
        let mut y: Vec<f32> = (0..l.outputs)
            .map(|o| (0..l.inputs).fold(l.bias(o), |s, i| s + l.weight(i, o) * x[i]))
            .collect();
        if l.activation == Activation::Relu {
            y.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        widen(&mut tensors[k + 1], &y);
        if l.activation == Activation::Tanh {
            y.iter_mut().for_each(|v| *v = v.tanh());
        }
        x = y;
    }
}

/// The asymmetric int8 quantisation of a range widened to hold zero (so
/// zero is exact, as TFLite requires).
#[must_use]
pub fn tensor_quant(range: [f32; 2]) -> TensorQuant {
    let lo = f64::from(range[0].min(0.0));
    let hi = f64::from(range[1].max(0.0)).max(lo + 1e-6);
    let scale = ((hi - lo) / 255.0) as f32;
    let zero_point = (-128.0 - lo / f64::from(scale))
        .round()
        .clamp(-128.0, 127.0) as i32;
    TensorQuant { scale, zero_point }
}

/// Quantises a float actor with calibrated `ranges` into an int8 actor file.
pub fn quantize_actor(actor: &Actor<'_>, ranges: &Ranges) -> Result<Vec<u8>> {
    let layers: Vec<LayerView<'_>> = (0..actor.layer_count())
        .filter_map(|k| actor.layer(k))
        .collect();
    if ranges.tensors.len() != layers.len() + 1 {
        bail!(
            "{} tensor ranges for an actor with {} layers",
            ranges.tensors.len(),
            layers.len()
        );
    }
    // The input statistics are optional (empty), else one per layer of its
    // inputs' size: a mismatch is named, never read past.
    for (what, stats, per_input) in [("means", &ranges.means, 1), ("moments", &ranges.moments, 2)] {
        let wrong = layers
            .iter()
            .zip(stats)
            .position(|(l, v)| v.len() != l.inputs.pow(per_input));
        if !stats.is_empty() && (stats.len() != layers.len() || wrong.is_some()) {
            bail!(
                "the calibration's {what} do not fit the actor (layer {}): calibrate this actor again",
                wrong.unwrap_or(stats.len().min(layers.len()))
            );
        }
    }
    if let Some(k) = layers[..layers.len() - 1]
        .iter()
        .position(|l| l.activation == Activation::Tanh)
    {
        bail!("layer {k} is a hidden tanh layer, which int8 actors do not support");
    }
    let quants: Vec<TensorQuant> = ranges.tensors.iter().map(|r| tensor_quant(*r)).collect();
    let mut weights = Vec::with_capacity(layers.len());
    let mut channels = Vec::with_capacity(layers.len());
    for (k, l) in layers.iter().enumerate() {
        let (s_in, s_out) = (f64::from(quants[k].scale), f64::from(quants[k + 1].scale));
        let mut q = vec![0i8; l.inputs * l.outputs];
        let mut ch = Vec::with_capacity(l.outputs);
        for o in 0..l.outputs {
            let largest = (0..l.inputs).fold(0.0f32, |m, i| m.max(l.weight(i, o).abs()));
            let s_w = if largest > 0.0 { largest / 127.0 } else { 1.0 };
            let mut column: Vec<i8> = (0..l.inputs)
                .map(|i| (l.weight(i, o) / s_w).round().clamp(-127.0, 127.0) as i8)
                .collect();
            if let (Some(mean), Some(moment)) = (ranges.means.get(k), ranges.moments.get(k)) {
                round_to_inputs(l, o, s_w, mean, moment, &mut column);
            }
            for (i, w) in column.iter().enumerate() {
                q[i * l.outputs + o] = *w;
            }
            let bias_scale = s_in * f64::from(s_w);
            // Rounding the weights shifts the output's mean by
            // (W_q - W) E[x] on the calibration episodes; the bias takes it
            // back (empirical bias correction, Nagel et al. 2019).
            let shift_of_mean = ranges.means.get(k).map_or(0.0, |mean| {
                mean.iter()
                    .enumerate()
                    .map(|(i, m)| {
                        let w = l.weight(i, o);
                        let rounded = f64::from(q[i * l.outputs + o]) * f64::from(s_w);
                        (rounded - f64::from(w)) * m
                    })
                    .sum::<f64>()
            });
            let bias = ((f64::from(l.bias(o)) - shift_of_mean) / bias_scale)
                .round()
                .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
            let (multiplier, shift) = quantize_multiplier(bias_scale / s_out);
            ch.push(Channel {
                bias,
                multiplier,
                shift,
                weight_scale_bits: s_w.to_bits(),
            });
        }
        weights.push(q);
        channels.push(ch);
    }
    let specs: Vec<Int8LayerSpec<'_>> = layers
        .iter()
        .enumerate()
        .map(|(k, l)| Int8LayerSpec {
            inputs: l.inputs,
            outputs: l.outputs,
            activation: l.activation,
            input: quants[k],
            output: quants[k + 1],
            channels: &channels[k],
            weights: &weights[k],
        })
        .collect();
    let meta: ActorMeta = *actor.meta();
    let mut blob = vec![0u8; encoded_len_int8(&meta, &specs)];
    write_int8_actor(&meta, &specs, &mut blob)
        .map_err(|e| anyhow::anyhow!("writing the int8 actor: {e}"))?;
    Ok(blob)
}

/// Rounds output `o`'s weights up or down, each by one step from nearest
/// rounding where that helps, so that the error they add to the output
/// varies least over the calibration inputs: with `d` the weights' rounding
/// errors and `S` the inputs' covariance (`moment` minus the product of the
/// `mean`s), coordinate descent on `d' S d`, three sweeps. The mean of the
/// error is then the bias correction's to take back. Nearest rounding alone
/// flips near-tied target choices (a greedy form of AdaRound, Nagel et al.
/// 2020, which learns the same up-or-down choice by gradient descent).
fn round_to_inputs(
    l: &LayerView<'_>,
    o: usize,
    s_w: f32,
    mean: &[f64],
    moment: &[f64],
    column: &mut [i8],
) {
    let n = l.inputs;
    if mean.len() != n || moment.len() != n * n {
        return;
    }
    let cov = |i: usize, j: usize| moment[i * n + j] - mean[i] * mean[j];
    let s_w = f64::from(s_w);
    let error = |i: usize, q: i8| f64::from(q) * s_w - f64::from(l.weight(i, o));
    // g = S d, kept up to date as weights change.
    let mut g: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| cov(i, j) * error(j, column[j])).sum())
        .collect();
    for _ in 0..3 {
        let mut changed = false;
        for i in 0..n {
            let exact = f64::from(l.weight(i, o)) / s_w;
            let other = if f64::from(column[i]) > exact {
                column[i].saturating_sub(1)
            } else {
                column[i].saturating_add(1)
            }
            .clamp(-127, 127);
            let t = f64::from(other) - f64::from(column[i]);
            if t == 0.0 {
                continue;
            }
            let t = t * s_w;
            if 2.0 * t * g[i] + t * t * cov(i, i) < -1e-12 {
                column[i] = other;
                for (j, gj) in g.iter_mut().enumerate() {
                    *gj += t * cov(j, i);
                }
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

/// Calibrates `actor` on `episodes` episodes of `scenario` and quantises it.
pub fn quantize_int8(actor: &Actor<'_>, scenario: &Scenario, episodes: usize) -> Result<Vec<u8>> {
    let ranges = calibrate(actor, scenario, episodes, CALIBRATION_SEED)?;
    quantize_actor(actor, &ranges)
}

/// A float actor file re-exported as int8 by [`quantize_file`].
#[derive(Clone, Debug)]
pub struct Int8File {
    /// The int8 actor file.
    pub bytes: Vec<u8>,
    /// Size of the float actor file.
    pub float_len: usize,
    /// Observations the activation ranges were calibrated on.
    pub observations: usize,
}

/// Reads the float actor file at `path` and quantises it, calibrated on
/// `episodes` episodes of `scenario` (a preset or TOML file) or, without
/// one, of the scenario the actor records, which has no obstacles.
pub fn quantize_file(path: &Path, scenario: Option<&str>, episodes: usize) -> Result<Int8File> {
    let blob = std::fs::read(path).with_context(|| format!("reading actor {}", path.display()))?;
    let actor =
        Actor::parse(&blob).map_err(|e| anyhow::anyhow!("actor {}: {e}", path.display()))?;
    let scenario = match scenario {
        Some(s) => scenario_file::load(s, None)?.scenario,
        None => Scenario::new(&actor.meta().scenario_params(), &[]).with_context(
            || "the scenario the actor records is not playable without obstacles: give --scenario",
        )?,
    };
    let ranges = calibrate(&actor, &scenario, episodes, CALIBRATION_SEED)?;
    Ok(Int8File {
        bytes: quantize_actor(&actor, &ranges)?,
        float_len: blob.len(),
        observations: ranges.observations,
    })
}

/// Stands in for channels a checked int8 layer always has.
const ZERO_CHANNEL: Channel = Channel {
    bias: 0,
    multiplier: 0,
    shift: 0,
    weight_scale_bits: 0,
};

/// The float reference of an int8 or wide int8 actor: dequantised weights and biases,
/// products and sums in f64, each layer's output rounded to its int8 grid.
/// Returns the last layer's dequantised outputs before its activation.
pub fn reference_forward(actor: &Actor<'_>, obs: &[f32]) -> Result<Vec<f64>> {
    if actor.weight_type() == WeightType::F32 {
        bail!("the float reference is of int8 (or wide int8) actors");
    }
    let first = actor.layer(0).context("actor without layers")?;
    let q = first.input_quant().context("not an int8 layer")?;
    let mut x: Vec<f64> = obs
        .iter()
        .map(|v| {
            f64::from(q.scale)
                * f64::from(i32::from(quantize(*v, q.scale, q.zero_point)) - q.zero_point)
        })
        .collect();
    for k in 0..actor.layer_count() {
        let l = actor.layer(k).context("missing layer")?;
        let (Some(input), Some(out)) = (l.input_quant(), l.output_quant()) else {
            bail!("layer {k} is not an int8 layer");
        };
        let s_in = f64::from(input.scale);
        let low = if l.activation == Activation::Relu {
            out.zero_point
        } else {
            -128
        };
        x = (0..l.outputs)
            .map(|o| {
                let c = l.channel(o).unwrap_or(ZERO_CHANNEL);
                let s_w = f64::from(c.weight_scale());
                let y = (0..l.inputs).fold(f64::from(c.bias) * s_in * s_w, |s, i| {
                    s + s_w * f64::from(l.weight_q(i, o).unwrap_or(0)) * x[i]
                });
                let q = ((y / f64::from(out.scale)).round() as i64 + i64::from(out.zero_point))
                    .clamp(i64::from(low), 127);
                f64::from(out.scale) * (q - i64::from(out.zero_point)) as f64
            })
            .collect();
    }
    Ok(x)
}
