//! `Linear` (PyTorch's `nn.Linear`) and the element-wise activations `Relu`, `Tanh`.
//!
//! ```text
//! Linear  y = x Wᵀ + b        ∂L/∂W += dyᵀ x,  ∂L/∂b += Σ_rows dy,  ∂L/∂x = dy W
//! Relu    y = max(x, 0)       ∂L/∂x = dy ⊙ [x > 0]
//! Tanh    y = tanh(x)         ∂L/∂x = dy ⊙ (1 − y²)
//! ```

use super::dense::Dense;
use super::{Layer, ParamGrad, Params};
use crate::activation::tanh_slice;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A fully connected layer, `weight` `[out, in]` and `bias` `[out]`.
#[derive(Debug, Clone)]
pub struct Linear {
    d: Dense,
    /// The last forward's input and batch size.
    cache: Option<(Vec<f32>, usize)>,
}

impl Linear {
    /// PyTorch's default initialisation: weight then bias, each entry
    /// `rng.random_range(-k..k)` with `k = 1/√in` (f32), row-major, from
    /// `ChaCha8Rng::seed_from_u64(seed)`.
    pub fn new(inp: usize, out: usize, seed: u64) -> Linear {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Linear::from_rng(inp, out, &mut rng)
    }

    /// As [`Linear::new`], drawing from `rng` (to build a network from one stream).
    pub fn from_rng(inp: usize, out: usize, rng: &mut ChaCha8Rng) -> Linear {
        let mut d = Dense::zeros(inp, out);
        let k = 1.0f32 / (inp as f32).sqrt();
        d.init_weight(rng, k);
        d.init_bias(rng, k);
        Linear { d, cache: None }
    }

    /// `weight`, `[out, in]` row-major.
    pub fn weight(&self) -> &[f32] {
        &self.d.w
    }

    /// `bias`, `[out]`.
    pub fn bias(&self) -> &[f32] {
        &self.d.b
    }
}

impl Params for Linear {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        self.d.params("weight", "bias").into()
    }
    fn zero_grad(&mut self) {
        self.d.zero_grad();
    }
}

impl Layer for Linear {
    fn in_dim(&self) -> usize {
        self.d.inp
    }
    fn out_dim(&self) -> usize {
        self.d.out
    }
    fn forward(&mut self, x: &[f32], batch: usize) -> Vec<f32> {
        let y = self.d.forward(x, batch);
        self.cache = Some((x.to_vec(), batch));
        y
    }
    fn backward(&mut self, grad_out: &[f32]) -> Vec<f32> {
        let (x, batch) = self
            .cache
            .as_ref()
            .expect("Linear::backward before forward");
        self.d.backward(x, grad_out, *batch)
    }
}

/// `max(x, 0)` element-wise, on rows of width `dim`.
#[derive(Debug, Clone)]
pub struct Relu {
    dim: usize,
    x: Vec<f32>,
}

impl Relu {
    /// ReLU on rows of width `dim`.
    pub fn new(dim: usize) -> Relu {
        Relu { dim, x: Vec::new() }
    }
}

impl Params for Relu {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        Vec::new()
    }
    fn zero_grad(&mut self) {}
}

impl Layer for Relu {
    fn in_dim(&self) -> usize {
        self.dim
    }
    fn out_dim(&self) -> usize {
        self.dim
    }
    fn forward(&mut self, x: &[f32], batch: usize) -> Vec<f32> {
        assert_eq!(x.len(), batch * self.dim, "Relu::forward: input length");
        self.x = x.to_vec();
        x.iter().map(|&v| v.max(0.0)).collect()
    }
    fn backward(&mut self, grad_out: &[f32]) -> Vec<f32> {
        assert_eq!(grad_out.len(), self.x.len(), "Relu::backward: grad length");
        grad_out
            .iter()
            .zip(&self.x)
            .map(|(&g, &x)| if x > 0.0 { g } else { 0.0 })
            .collect()
    }
}

/// `tanh(x)` element-wise (the crate's deterministic tanh), on rows of width `dim`.
#[derive(Debug, Clone)]
pub struct Tanh {
    dim: usize,
    y: Vec<f32>,
}

impl Tanh {
    /// Tanh on rows of width `dim`.
    pub fn new(dim: usize) -> Tanh {
        Tanh { dim, y: Vec::new() }
    }
}

impl Params for Tanh {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        Vec::new()
    }
    fn zero_grad(&mut self) {}
}

impl Layer for Tanh {
    fn in_dim(&self) -> usize {
        self.dim
    }
    fn out_dim(&self) -> usize {
        self.dim
    }
    fn forward(&mut self, x: &[f32], batch: usize) -> Vec<f32> {
        assert_eq!(x.len(), batch * self.dim, "Tanh::forward: input length");
        let mut y = vec![0.0; x.len()];
        tanh_slice(x, &mut y);
        self.y = y.clone();
        y
    }
    fn backward(&mut self, grad_out: &[f32]) -> Vec<f32> {
        assert_eq!(grad_out.len(), self.y.len(), "Tanh::backward: grad length");
        grad_out
            .iter()
            .zip(&self.y)
            .map(|(&g, &y)| g * (1.0 - y * y))
            .collect()
    }
}
