//! Layers that each own their forward and backward pass, for the PPO networks (issue 20):
//! the network is composed from layers, the learner owns the loss and feeds `∂L/∂output`
//! back through them (a vector–Jacobian product per layer, burn / candle style).
//!
//! * [`Layer`] — one input batch `[batch, in]` → output `[batch, out]`; `forward` caches
//!   what `backward` needs, `backward(∂L/∂y)` returns `∂L/∂x` and *adds* `∂L/∂θ` into the
//!   layer's gradients. Implemented by [`Linear`], [`Relu`], [`Tanh`], [`Softmax`],
//!   [`Conv1d`].
//! * [`Params`] — named parameters with their gradients ([`ParamGrad`], PyTorch names and
//!   shapes) for the optimiser ([`crate::adam::Adam`]) and checkpoints; `zero_grad`.
//! * [`GruCell`] — one step of PyTorch's `nn.GRUCell`; the learner unrolls it and keeps
//!   one [`GruCache`] per step for backward through time.
//! * [`MultiHeadAttention`] — multi-head attention with a key mask (masked keys get weight
//!   exactly 0; a query with every key masked gets zeros, not NaN).
//! * [`Conv1d`] — 1-D convolution with stride, zero or circular padding (a [`Layer`]).
//! * [`Categorical`], [`DiagGaussian`] — the action distributions: log-probabilities,
//!   entropies and their gradients wrt logits / mean / learned log-std.
//!
//! Arithmetic: every product with a weight matrix (`Linear`, the GRU's, the convolution's
//! and attention's projections) is one [`crate::kernel`] GEMM call (weights are kept in
//! PyTorch's `[out, in]` layout and packed into the GEMM's padded layout lazily, after
//! each [`Params::params_and_grads`] — the only way to change them), so every kernel path
//! gives the same bits; attention's per-head dot products and all element-wise code use
//! IEEE basic operations in a fixed order only (no `mul_add`, no libm: `σ`, `tanh`, `exp`
//! and `ln` are the crate's deterministic ones).
//!
//! # Measured cost (forward + backward, PPO sizes)
//!
//! Decision for issue 20: herd's own layers, on the crate's GEMM, rather than an autodiff
//! crate. Measured 2026-12-18 on the development machine (2 shared vCPUs, x86-64 with
//! AVX2+FMA, no AVX-512, so herd ran its AVX2 path), single-threaded, 16 worlds per batch,
//! `∂L/∂y` given:
//!
//! | workload (forward + backward)                      | herd (divan, median) | candle-core 0.9.2 (median of 200) |
//! |----------------------------------------------------|----------------------|-----------------------------------|
//! | MLP 64→256→256→5, Tanh, batch 16                   | 0.26–0.33 ms         | 1.2–1.3 ms                        |
//! | GRU cell step, input 64, hidden 128, batch 16      | 0.23–0.27 ms         | 1.3–1.6 ms                        |
//! | attention, 1 query over 20 keys (5 masked), E 64, 4 heads | 0.80–1.0 ms   | not measured                      |
//! | Adam step over the MLP's 83,205 parameters         | 0.10 ms              | not measured                      |
//!
//! herd: `cargo bench -p herd-nn --bench layers` (ranges over three runs on the shared
//! machine). candle: a throw-away crate outside the repository (not a dependency of the
//! workspace) running the same sizes and data through `Var`s, `matmul`, `tanh`, and
//! `loss = Σ y ⊙ ∂L/∂y` → `backward()`, with `RAYON_NUM_THREADS=1`; its GRU builds σ from
//! `neg`, `exp`, `affine`, `recip` (candle-core has no σ op; candle-nn's would fuse some).
//! With candle's default threading (both vCPUs) its medians were 0.88 ms (MLP) and 0.90 ms
//! (GRU). At these small sizes candle's per-op graph and allocation overhead dominates: herd is
//! about 4–5× faster, and it gives the same bits on every kernel path, which candle's
//! `gemm` crate does not promise.

mod attention;
mod conv1d;
mod dense;
mod dist;
mod gru;
mod linear;
mod softmax;

pub use attention::MultiHeadAttention;
pub use conv1d::Conv1d;
pub use dist::{Categorical, DiagGaussian};
pub use gru::{GruCache, GruCell};
pub use linear::{Linear, Relu, Tanh};
pub use softmax::Softmax;

/// One named parameter tensor and its gradient, both row-major in PyTorch's layout.
#[derive(Debug)]
pub struct ParamGrad<'a> {
    /// PyTorch `state_dict` name within the layer (`weight`, `bias`, `weight_ih`, …).
    pub name: &'static str,
    /// PyTorch shape (`[out, in]` for a weight).
    pub shape: Vec<usize>,
    /// The values; the optimiser updates them in place.
    pub value: &'a mut [f32],
    /// `∂L/∂value`, accumulated by the backward passes since the last `zero_grad`
    /// (mutable so gradient clipping can scale it).
    pub grad: &'a mut [f32],
}

/// Something with trainable parameters.
pub trait Params {
    /// Every parameter with its gradient, in a fixed order (the optimiser's state follows
    /// it). Marks packed copies of the weights stale: they are rebuilt on the next forward.
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>>;
    /// Sets every gradient to zero.
    fn zero_grad(&mut self);
}

/// A layer mapping `[batch, in_dim]` rows to `[batch, out_dim]` rows (`Send`, so that a
/// network of layers can act with the GIL released in the Python bindings).
pub trait Layer: Params + Send {
    /// Width of one input row.
    fn in_dim(&self) -> usize;
    /// Width of one output row.
    fn out_dim(&self) -> usize;
    /// Output of `batch` rows `x` (`[batch, in_dim]`), caching what `backward` needs.
    ///
    /// # Panics
    /// If `x.len() != batch * in_dim`.
    fn forward(&mut self, x: &[f32], batch: usize) -> Vec<f32>;
    /// Given `∂L/∂y` (`[batch, out_dim]`) for the last `forward`, adds `∂L/∂θ` into the
    /// gradients and returns `∂L/∂x` (`[batch, in_dim]`).
    ///
    /// # Panics
    /// If no forward ran or `grad_out` has the wrong length.
    fn backward(&mut self, grad_out: &[f32]) -> Vec<f32>;
}

/// Applies `layers` in order (a `Sequential`).
pub fn forward_all(layers: &mut [Box<dyn Layer>], x: &[f32], batch: usize) -> Vec<f32> {
    let mut h = x.to_vec();
    for l in layers.iter_mut() {
        h = l.forward(&h, batch);
    }
    h
}

/// Backward through `layers` in reverse order after [`forward_all`]; returns `∂L/∂x`.
pub fn backward_all(layers: &mut [Box<dyn Layer>], grad_out: &[f32]) -> Vec<f32> {
    let mut g = grad_out.to_vec();
    for l in layers.iter_mut().rev() {
        g = l.backward(&g);
    }
    g
}
