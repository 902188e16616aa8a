//! `Softmax` over each row (PyTorch's `softmax(x, dim=-1)`), for attention weights a
//! network computes from its own scores (DS-RNN's edge attention).
//!
//! ```text
//! y_k = e^{x_k − m} / Σ_j e^{x_j − m},  m = max_j x_j
//! ∂L/∂x_k = y_k (∂L/∂y_k − Σ_j y_j ∂L/∂y_j)
//! ```
//!
//! `exp` is the crate's deterministic one and the sums run left to right (IEEE basic
//! operations, no `mul_add`), so every machine gives the same bits.

use super::{Layer, ParamGrad, Params};
use crate::model::exp_det;

/// Softmax on rows of width `dim`.
#[derive(Debug, Clone)]
pub struct Softmax {
    dim: usize,
    y: Vec<f32>,
}

impl Softmax {
    /// Softmax on rows of width `dim`.
    pub fn new(dim: usize) -> Softmax {
        Softmax { dim, y: Vec::new() }
    }
}

impl Params for Softmax {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        Vec::new()
    }
    fn zero_grad(&mut self) {}
}

impl Layer for Softmax {
    fn in_dim(&self) -> usize {
        self.dim
    }
    fn out_dim(&self) -> usize {
        self.dim
    }
    fn forward(&mut self, x: &[f32], batch: usize) -> Vec<f32> {
        assert_eq!(x.len(), batch * self.dim, "Softmax::forward: input length");
        let mut y = vec![0.0; x.len()];
        for (xr, yr) in x.chunks(self.dim).zip(y.chunks_mut(self.dim)) {
            let m = xr.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
            let mut sum = 0.0f32;
            for (o, &v) in yr.iter_mut().zip(xr) {
                *o = exp_det(v - m);
                sum += *o;
            }
            for o in yr.iter_mut() {
                *o /= sum;
            }
        }
        self.y = y.clone();
        y
    }
    fn backward(&mut self, grad_out: &[f32]) -> Vec<f32> {
        assert_eq!(
            grad_out.len(),
            self.y.len(),
            "Softmax::backward: grad length"
        );
        let mut dx = vec![0.0; grad_out.len()];
        let rows = self.y.chunks(self.dim).zip(grad_out.chunks(self.dim));
        for ((yr, gr), dr) in rows.zip(dx.chunks_mut(self.dim)) {
            let mut s = 0.0f32;
            for (&y, &g) in yr.iter().zip(gr) {
                s += y * g;
            }
            for ((d, &y), &g) in dr.iter_mut().zip(yr).zip(gr) {
                *d = y * (g - s);
            }
        }
        dx
    }
}
