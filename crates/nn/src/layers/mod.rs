//! Layers that each own their forward and backward pass, for the PPO networks (issue 20):
//! the network is composed from layers, the learner owns the loss and feeds `∂L/∂output`
//! back through them (a vector–Jacobian product per layer, burn / candle style).
//!
//! * [`Layer`] — one input batch `[batch, in]` → output `[batch, out]`; `forward` caches
//!   what `backward` needs, `backward(∂L/∂y)` returns `∂L/∂x` and *adds* `∂L/∂θ` into the
//!   layer's gradients. Implemented by [`Linear`], [`Relu`], [`Tanh`], [`Conv1d`].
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
//! Arithmetic: every matrix product is one [`crate::kernel`] GEMM call (weights are kept
//! in PyTorch's `[out, in]` layout and packed into the GEMM's padded layout lazily, after
//! each [`Params::params_and_grads`] — the only way to change them), so every kernel path
//! gives the same bits; element-wise code uses IEEE basic operations only (no `mul_add`,
//! no libm: `σ`, `tanh`, `exp` and `ln` are the crate's deterministic ones).
//!
//! # Measured cost (forward + backward, PPO sizes)
//!
//! See the `layers` divan bench (`cargo bench -p herd-nn --bench layers`); numbers are in
//! the section below.
//!
//! MEASUREMENT_PLACEHOLDER

mod attention;
mod conv1d;
mod dense;
mod dist;
mod gru;
mod linear;

pub use attention::MultiHeadAttention;
pub use conv1d::Conv1d;
pub use dist::{Categorical, DiagGaussian};
pub use gru::{GruCache, GruCell};
pub use linear::{Linear, Relu, Tanh};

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

/// A layer mapping `[batch, in_dim]` rows to `[batch, out_dim]` rows.
pub trait Layer: Params {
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
