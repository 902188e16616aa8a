//! A dense stack `Linear, ReLU, Linear, ReLU, …, Linear` (CrowdNav's `mlp(input_dim,
//! mlp_dims)`, no ReLU after the last layer) over the padded [`Layer`] layout: forward and
//! backward of a batch of rows, shared by CADRL and LSTM-RL.
//!
//! With `a_0 = x` and `L` layers:
//!
//! ```text
//! a_{l+1} = relu(W_l a_l + b_l)      (l < L − 1)
//! y       = W_{L−1} a_{L−1} + b_{L−1}
//! ```
//!
//! Backward, given `d_{L−1} = ∂L/∂y`: `∂L/∂Wᵀ_l = a_lᵀ d_l`, `∂L/∂b_l = Σ_rows d_l`,
//! `d_{l−1} = (d_l W_l) ⊙ [a_l > 0]`, and optionally `∂L/∂x = d_0 W_0`. Every product is one
//! [`Gemm`] call over all rows (each row's outputs are the same bits whatever the other
//! rows are: the GEMM's sums run over `k` only).

use crate::kernel::Gemm;
use crate::model::{Layer, colsum, fit};

/// The layers of `mlp(fan_in, widths)`: `fan_in → widths[0] → … → widths[last]`.
pub(crate) fn stack(fan_in: usize, widths: &[usize]) -> Vec<Layer> {
    let mut inp = fan_in;
    widths
        .iter()
        .map(|&out| {
            let l = Layer::zeros(inp, out, inp);
            inp = out;
            l
        })
        .collect()
}

/// Activations and their gradients of a dense stack. Grows to the largest row count seen.
#[derive(Debug, Default)]
pub(crate) struct MlpScratch {
    /// Per layer: its output `[rows, fpad]` (after the ReLU, except for the last layer).
    pub acts: Vec<Vec<f32>>,
    /// Per layer: `∂L/∂` (its output before the ReLU), `[rows, fpad]`.
    pub d: Vec<Vec<f32>>,
    /// `∂L/∂x`, `[rows, ldw of layer 0]` (columns `fan_in..` zero), when asked for.
    pub dx: Vec<f32>,
}

impl MlpScratch {
    fn ensure(&mut self, layers: &[Layer], rows: usize) {
        if self.acts.len() < layers.len() {
            self.acts.resize_with(layers.len(), Vec::new);
            self.d.resize_with(layers.len(), Vec::new);
        }
        for (a, l) in self.acts.iter_mut().zip(layers) {
            fit(a, rows * l.fpad);
        }
    }

    /// The output of row `row` (column 0 of the last layer).
    #[inline]
    pub fn out(&self, layers: &[Layer], row: usize) -> f32 {
        let last = layers.len() - 1;
        self.acts[last][row * layers[last].fpad]
    }

    /// Sizes the gradient buffers for `rows` rows and zeroes `∂L/∂y` of the last layer
    /// (`d[last]`, `[rows, fpad]`): the caller then writes column 0 of each row before
    /// [`backward`].
    pub fn prepare_backward(&mut self, layers: &[Layer], rows: usize) {
        for (d, l) in self.d.iter_mut().zip(layers) {
            fit(d, rows * l.fpad);
        }
        fit(&mut self.dx, rows * layers[0].ldw);
        let last = layers.len() - 1;
        self.d[last][..rows * layers[last].fpad].fill(0.0);
    }
}

/// Forward pass of `rows` rows of `x` (row stride `ldx >= fan_in`), leaving every layer's
/// output in `s.acts`.
pub(crate) fn forward(layers: &[Layer], x: &[f32], ldx: usize, rows: usize, s: &mut MlpScratch) {
    if rows == 0 {
        return;
    }
    s.ensure(layers, rows);
    let last = layers.len() - 1;
    for (li, l) in layers.iter().enumerate() {
        let (before, rest) = s.acts.split_at_mut(li);
        let (a, lda) = if li == 0 {
            (x, ldx)
        } else {
            (&before[li - 1][..], layers[li - 1].fpad)
        };
        Gemm::nn(rows, l.fpad, l.fan_in, lda, l.fpad, l.fpad)
            .relu(li < last)
            .run(a, &l.wt, &mut rest[0], Some(&l.b));
    }
}

/// Backward pass after [`forward`] on the same `x`, with `∂L/∂y` in
/// `d[last]` (see [`MlpScratch::prepare_backward`]): writes every layer's `(∂L/∂Wᵀ, ∂L/∂b)` into `grads`
/// (overwriting)
/// and, if `want_dx`, `∂L/∂x` into `s.dx`.
pub(crate) fn backward(
    layers: &[Layer],
    x: &[f32],
    ldx: usize,
    rows: usize,
    s: &mut MlpScratch,
    grads: &mut [(Vec<f32>, Vec<f32>)],
    want_dx: bool,
) {
    for li in (0..layers.len()).rev() {
        let l = &layers[li];
        let (dwt, db) = &mut grads[li];
        let (a, lda) = if li == 0 {
            (x, ldx)
        } else {
            (&s.acts[li - 1][..], layers[li - 1].fpad)
        };
        let (dlo, dhi) = s.d.split_at_mut(li);
        let dy = &dhi[0];
        Gemm::tn(l.fan_in, l.fpad, rows, lda, l.fpad, l.fpad).run(a, dy, dwt, None);
        colsum(dy, rows, l.fpad, db);
        if li > 0 {
            // ldw = pad16(fan_in) = the previous layer's fpad: d_{l−1} and a_l share strides.
            Gemm::nn(rows, l.ldw, l.fan_out, l.fpad, l.ldw, l.ldw).run_masked(
                dy,
                &l.w,
                &mut dlo[li - 1],
                &s.acts[li - 1],
                l.ldw,
            );
        } else if want_dx {
            Gemm::nn(rows, l.ldw, l.fan_out, l.fpad, l.ldw, l.ldw).run(dy, &l.w, &mut s.dx, None);
        }
    }
}
