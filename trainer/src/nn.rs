//! Small MLPs with an explicit backward pass over the `gemm` crate's sgemm,
//! Adam, gradient clipping and soft updates. Parameters live in one flat
//! vector per network, so optimiser, clipping and target updates are loops.
//!
//! Layer `k` stores its weights input-major (`W[i * outputs + o]`, so a batch
//! forward is `Y = X W + b`) followed by its biases: the layout of the core's
//! actor files, so export is a copy.

use anyhow::{Result, ensure};
use corral_core::{Activation, Actor, Rng, WeightType};

/// A multilayer perceptron.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    activations: Vec<Activation>,
    /// Every weight and bias, layer after layer.
    pub params: Vec<f32>,
}

/// Activations kept from a forward pass for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    outs: Vec<Vec<f32>>,
    deltas: Vec<Vec<f32>>,
}

/// `C = A B + beta * C` with explicit row and column strides (A is m x k,
/// B is k x n, C is m x n row-major). The `gemm` crate won the benchmark
/// against `matrixmultiply` on every product an update makes
/// (`benches/gemm_choice.rs`).
#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    (rsa, csa): (usize, usize),
    b: &[f32],
    (rsb, csb): (usize, usize),
    beta: f32,
    c: &mut [f32],
) {
    // The bounds the kernel will touch, checked here so the unsafe call is sound.
    assert!(m == 0 || k == 0 || (m - 1) * rsa + (k - 1) * csa < a.len());
    assert!(k == 0 || n == 0 || (k - 1) * rsb + (n - 1) * csb < b.len());
    assert!(c.len() >= m * n);
    // SAFETY: the asserts above keep every index the kernel reads or writes in bounds.
    unsafe {
        gemm_f32::gemm::f32::get_gemm_fn()(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            beta != 0.0,
            a.as_ptr(),
            csa as isize,
            rsa as isize,
            b.as_ptr(),
            csb as isize,
            rsb as isize,
            beta,
            1.0,
            false,
            false,
            false,
            gemm_common::Parallelism::None,
        );
    }
}

impl Mlp {
    /// A network with layer widths `sizes` (input first) and one activation per
    /// layer. Weights start uniform in `±1/sqrt(fan_in)` (PyTorch's default),
    /// the last layer in `±3e-3` so a fresh actor or critic starts near zero.
    pub fn new(sizes: &[usize], activations: &[Activation], rng: &mut Rng) -> Self {
        assert_eq!(
            sizes.len(),
            activations.len() + 1,
            "one activation per layer"
        );
        let mut params = Vec::new();
        for (k, w) in sizes.windows(2).enumerate() {
            let bound = if k + 2 == sizes.len() {
                3e-3
            } else {
                1.0 / (w[0] as f32).sqrt()
            };
            params.extend((0..w[0] * w[1] + w[1]).map(|_| rng.range(-bound, bound)));
        }
        Self {
            sizes: sizes.to_vec(),
            activations: activations.to_vec(),
            params,
        }
    }

    /// The network of a float actor file (its weights exactly: the file
    /// holds them in this layout); an int8 actor is refused.
    pub fn from_actor(actor: &Actor<'_>) -> Result<Self> {
        ensure!(
            actor.weight_type() == WeightType::F32,
            "only a float actor's weights can be read back exactly"
        );
        let (mut sizes, mut activations, mut params) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..actor.layer_count() {
            let layer = actor
                .layer(k)
                .ok_or_else(|| anyhow::anyhow!("the actor has no layer {k}"))?;
            if k == 0 {
                sizes.push(layer.inputs);
            }
            sizes.push(layer.outputs);
            activations.push(layer.activation);
            for i in 0..layer.inputs {
                params.extend((0..layer.outputs).map(|o| layer.weight(i, o)));
            }
            params.extend((0..layer.outputs).map(|o| layer.bias(o)));
        }
        Ok(Self {
            sizes,
            activations,
            params,
        })
    }

    /// Layer widths, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Activation after each layer.
    pub fn activations(&self) -> &[Activation] {
        &self.activations
    }

    /// Inputs of the network.
    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    /// Outputs of the network.
    pub fn outputs(&self) -> usize {
        *self.sizes.last().unwrap_or(&0)
    }

    /// Offsets of layer `k`'s weights and biases in `params`.
    pub fn layer_offsets(&self, k: usize) -> (usize, usize) {
        let mut at = 0;
        for w in self.sizes.windows(2).take(k) {
            at += w[0] * w[1] + w[1];
        }
        (at, at + self.sizes[k] * self.sizes[k + 1])
    }

    /// Forward pass over `batch` rows of `x`; returns the output rows, which
    /// stay in `tape` for [`Mlp::backward`].
    pub fn forward<'t>(&self, x: &[f32], batch: usize, tape: &'t mut Tape) -> &'t [f32] {
        let layers = self.activations.len();
        tape.outs.resize_with(layers, Vec::new);
        tape.deltas.resize_with(layers, Vec::new);
        for k in 0..layers {
            let (inputs, outputs) = (self.sizes[k], self.sizes[k + 1]);
            let (w, b) = self.layer_offsets(k);
            let (done, rest) = tape.outs.split_at_mut(k);
            let input: &[f32] = if k == 0 { x } else { &done[k - 1] };
            let out = &mut rest[0];
            out.clear();
            for _ in 0..batch {
                out.extend_from_slice(&self.params[b..b + outputs]);
            }
            let weights = &self.params[w..b];
            gemm(
                batch,
                inputs,
                outputs,
                input,
                (inputs, 1),
                weights,
                (outputs, 1),
                1.0,
                out,
            );
            match self.activations[k] {
                Activation::Identity => {}
                Activation::Relu => out.iter_mut().for_each(|v| *v = v.max(0.0)),
                Activation::Tanh => out.iter_mut().for_each(|v| *v = v.tanh()),
            }
        }
        &tape.outs[layers - 1]
    }

    /// Backward pass for the last [`Mlp::forward`] on the same `x`, given the
    /// loss gradient `grad_out` with respect to the outputs. Parameter
    /// gradients are written to `grads` when given; the gradient with respect
    /// to `x` is written to `grad_x` when given.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        x: &[f32],
        batch: usize,
        tape: &mut Tape,
        grad_out: &[f32],
        mut grads: Option<&mut [f32]>,
        grad_x: Option<&mut [f32]>,
    ) {
        let layers = self.activations.len();
        let mut grad_x = grad_x;
        tape.deltas[layers - 1].clear();
        tape.deltas[layers - 1].extend_from_slice(grad_out);
        for k in (0..layers).rev() {
            let (inputs, outputs) = (self.sizes[k], self.sizes[k + 1]);
            let (w, b) = self.layer_offsets(k);
            let (lower, upper) = tape.deltas.split_at_mut(k);
            let delta = &mut upper[0];
            let out = &tape.outs[k];
            match self.activations[k] {
                Activation::Identity => {}
                Activation::Relu => delta
                    .iter_mut()
                    .zip(out)
                    .for_each(|(d, o)| *d = if *o > 0.0 { *d } else { 0.0 }),
                Activation::Tanh => delta
                    .iter_mut()
                    .zip(out)
                    .for_each(|(d, o)| *d *= 1.0 - o * o),
            }
            let input: &[f32] = if k == 0 { x } else { &tape.outs[k - 1] };
            if let Some(grads) = grads.as_deref_mut() {
                // dW = X^T D, db = column sums of D.
                let dw = &mut grads[w..b];
                gemm(
                    inputs,
                    batch,
                    outputs,
                    input,
                    (1, inputs),
                    delta,
                    (outputs, 1),
                    0.0,
                    dw,
                );
                let db = &mut grads[b..b + outputs];
                db.fill(0.0);
                for row in delta.chunks_exact(outputs) {
                    db.iter_mut().zip(row).for_each(|(g, d)| *g += d);
                }
            }
            // dX = D W^T, into the previous layer's delta or the caller's buffer.
            let weights = &self.params[w..b];
            let target: Option<&mut [f32]> = if k > 0 {
                let prev = &mut lower[k - 1];
                prev.resize(batch * inputs, 0.0);
                Some(prev)
            } else {
                grad_x.take()
            };
            if let Some(dx) = target {
                gemm(
                    batch,
                    outputs,
                    inputs,
                    delta,
                    (outputs, 1),
                    weights,
                    (1, outputs),
                    0.0,
                    dx,
                );
            }
        }
    }
}

/// Adam (Kingma and Ba) over a flat parameter vector.
#[derive(Clone, Debug)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
}

impl Adam {
    /// An optimiser for `len` parameters.
    pub fn new(len: usize, lr: f32) -> Self {
        Self {
            lr,
            m: vec![0.0; len],
            v: vec![0.0; len],
            t: 0,
        }
    }

    /// One step: `params -= lr * m_hat / (sqrt(v_hat) + eps)`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        const B1: f32 = 0.9;
        const B2: f32 = 0.999;
        const EPS: f32 = 1e-8;
        self.t += 1;
        let c1 = 1.0 - B1.powi(self.t);
        let c2 = 1.0 - B2.powi(self.t);
        let step = self.lr * c2.sqrt() / c1;
        for ((p, g), (m, v)) in params
            .iter_mut()
            .zip(grads)
            .zip(self.m.iter_mut().zip(&mut self.v))
        {
            *m = B1 * *m + (1.0 - B1) * g;
            *v = B2 * *v + (1.0 - B2) * g * g;
            *p -= step * *m / (v.sqrt() + EPS * c2.sqrt());
        }
    }
}

/// Fisher-Yates on a run's random stream: the order of a pass over rows.
pub fn shuffle(v: &mut [usize], rng: &mut Rng) {
    for i in (1..v.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}

/// Scales `grads` so their L2 norm is at most `max_norm`; returns the norm before.
pub fn clip_grad_norm(grads: &mut [f32], max_norm: f32) -> f32 {
    let norm = grads.iter().map(|g| g * g).sum::<f32>().sqrt();
    if norm > max_norm {
        let s = max_norm / norm;
        grads.iter_mut().for_each(|g| *g *= s);
    }
    norm
}

/// `target = tau * source + (1 - tau) * target`.
pub fn soft_update(target: &mut [f32], source: &[f32], tau: f32) {
    for (t, s) in target.iter_mut().zip(source) {
        *t = tau * s + (1.0 - tau) * *t;
    }
}

/// The softmax of `scores` over the entries `free` admits, into `p` (zero
/// for the others): a target choice's probabilities. False, with `p` all
/// zero, when none is free.
pub fn masked_softmax(scores: &[f32], free: impl Fn(usize) -> bool, p: &mut [f32]) -> bool {
    let top = (0..scores.len())
        .filter(|j| free(*j))
        .map(|j| scores[j])
        .fold(f32::NEG_INFINITY, f32::max);
    if top == f32::NEG_INFINITY {
        p.fill(0.0);
        return false;
    }
    for (j, (p, s)) in p.iter_mut().zip(scores).enumerate() {
        *p = if free(j) { (s - top).exp() } else { 0.0 };
    }
    let sum: f32 = p.iter().sum();
    p.iter_mut().for_each(|v| *v /= sum);
    true
}
