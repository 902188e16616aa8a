//! One step of PyTorch's `nn.GRUCell` (gate order `r, z, n` in `weight_ih` `[3H, in]`,
//! `weight_hh` `[3H, H]`, `bias_ih`, `bias_hh` `[3H]`):
//!
//! ```text
//! r  = σ(W_ir x + b_ir + W_hr h + b_hr)
//! z  = σ(W_iz x + b_iz + W_hz h + b_hz)
//! n  = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))
//! h' = (1 − z) ⊙ n + z ⊙ h
//! ```
//!
//! Backward, given `∂L/∂h'`: `∂n = ∂h' ⊙ (1 − z)`, `∂z = ∂h' ⊙ (h − n)`,
//! `∂a_n = ∂n ⊙ (1 − n²)`, `∂r = ∂a_n ⊙ (W_hn h + b_hn)`, `∂a_r = ∂r ⊙ r(1 − r)`,
//! `∂a_z = ∂z ⊙ z(1 − z)`; the input-side pre-activations get `[∂a_r, ∂a_z, ∂a_n]`, the
//! hidden-side ones `[∂a_r, ∂a_z, ∂a_n ⊙ r]`; `∂L/∂h = ∂h' ⊙ z + (hidden side)ᵀ-product`.
//!
//! The cell is stateless between steps: [`GruCell::forward`] returns a [`GruCache`] that
//! the learner keeps per time step and hands back to [`GruCell::backward`] (in reverse
//! time order for backpropagation through time; gradients accumulate over steps).

use super::dense::Dense;
use super::{ParamGrad, Params};
use crate::activation::{sigmoid_slice, tanh_slice};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A GRU cell with `input` inputs and `hidden` hidden units.
#[derive(Debug, Clone)]
pub struct GruCell {
    ih: Dense,
    hh: Dense,
}

/// What one step's backward needs.
#[derive(Debug, Clone)]
pub struct GruCache {
    batch: usize,
    x: Vec<f32>,
    h: Vec<f32>,
    /// Reset gate, `[batch, H]`.
    r: Vec<f32>,
    /// Update gate, `[batch, H]`.
    z: Vec<f32>,
    /// Candidate, `[batch, H]`.
    n: Vec<f32>,
    /// `W_hn h + b_hn`, `[batch, H]`.
    ghn: Vec<f32>,
}

impl GruCell {
    /// PyTorch's initialisation: every entry `U(−k, k)`, `k = 1/√hidden`, drawn from
    /// `ChaCha8Rng::seed_from_u64(seed)` in the order `weight_ih`, `weight_hh`, `bias_ih`,
    /// `bias_hh` (row-major).
    pub fn new(input: usize, hidden: usize, seed: u64) -> GruCell {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        GruCell::from_rng(input, hidden, &mut rng)
    }

    /// As [`GruCell::new`], drawing from `rng` (to build a network from one stream).
    pub fn from_rng(input: usize, hidden: usize, rng: &mut ChaCha8Rng) -> GruCell {
        let mut ih = Dense::zeros(input, 3 * hidden);
        let mut hh = Dense::zeros(hidden, 3 * hidden);
        let k = 1.0f32 / (hidden as f32).sqrt();
        ih.init_weight(rng, k);
        hh.init_weight(rng, k);
        ih.init_bias(rng, k);
        hh.init_bias(rng, k);
        GruCell { ih, hh }
    }

    /// Input width.
    pub fn input(&self) -> usize {
        self.ih.inp
    }

    /// Hidden width `H`.
    pub fn hidden(&self) -> usize {
        self.hh.inp
    }

    /// `h'` (`[batch, H]`) from `x` (`[batch, input]`) and `h` (`[batch, H]`).
    ///
    /// # Panics
    /// On wrong lengths.
    pub fn forward(&mut self, x: &[f32], h: &[f32], batch: usize) -> (Vec<f32>, GruCache) {
        let hd = self.hidden();
        assert_eq!(h.len(), batch * hd, "GruCell::forward: h length");
        let gi = self.ih.forward(x, batch);
        let gh = self.hh.forward(h, batch);
        let len = batch * hd;
        let (mut ar, mut az, mut an) = (vec![0.0; len], vec![0.0; len], vec![0.0; len]);
        let mut ghn = vec![0.0; len];
        for b in 0..batch {
            let (gi, gh) = (&gi[b * 3 * hd..], &gh[b * 3 * hd..]);
            for j in 0..hd {
                let k = b * hd + j;
                ar[k] = gi[j] + gh[j];
                az[k] = gi[hd + j] + gh[hd + j];
                ghn[k] = gh[2 * hd + j];
                an[k] = gi[2 * hd + j];
            }
        }
        let (mut r, mut z, mut n) = (vec![0.0; len], vec![0.0; len], vec![0.0; len]);
        sigmoid_slice(&ar, &mut r);
        sigmoid_slice(&az, &mut z);
        for k in 0..len {
            an[k] += r[k] * ghn[k];
        }
        tanh_slice(&an, &mut n);
        let hn: Vec<f32> = (0..len)
            .map(|k| (1.0 - z[k]) * n[k] + z[k] * h[k])
            .collect();
        let cache = GruCache {
            batch,
            x: x.to_vec(),
            h: h.to_vec(),
            r,
            z,
            n,
            ghn,
        };
        (hn, cache)
    }

    /// Given `∂L/∂h'` for the step that produced `cache`, adds the parameter gradients and
    /// returns `(∂L/∂x, ∂L/∂h)`.
    ///
    /// # Panics
    /// On a wrong length.
    pub fn backward(&mut self, cache: &GruCache, dh_new: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let hd = self.hidden();
        let batch = cache.batch;
        assert_eq!(dh_new.len(), batch * hd, "GruCell::backward: grad length");
        let mut dgi = vec![0.0; batch * 3 * hd];
        let mut dgh = vec![0.0; batch * 3 * hd];
        let mut dh = vec![0.0; batch * hd];
        for b in 0..batch {
            for j in 0..hd {
                let k = b * hd + j;
                let (r, z, n) = (cache.r[k], cache.z[k], cache.n[k]);
                let g = dh_new[k];
                let dn = g * (1.0 - z);
                let dz = g * (cache.h[k] - n);
                dh[k] = g * z;
                let dan = dn * (1.0 - n * n);
                let dr = dan * cache.ghn[k];
                let dar = dr * (r * (1.0 - r));
                let daz = dz * (z * (1.0 - z));
                let o = b * 3 * hd;
                dgi[o + j] = dar;
                dgi[o + hd + j] = daz;
                dgi[o + 2 * hd + j] = dan;
                dgh[o + j] = dar;
                dgh[o + hd + j] = daz;
                dgh[o + 2 * hd + j] = dan * r;
            }
        }
        let dx = self.ih.backward(&cache.x, &dgi, batch);
        let dhh = self.hh.backward(&cache.h, &dgh, batch);
        for (d, e) in dh.iter_mut().zip(dhh) {
            *d += e;
        }
        (dx, dh)
    }
}

impl Params for GruCell {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        let [wi, bi] = self.ih.params("weight_ih", "bias_ih");
        let [wh, bh] = self.hh.params("weight_hh", "bias_hh");
        vec![wi, wh, bi, bh]
    }
    fn zero_grad(&mut self) {
        self.ih.zero_grad();
        self.hh.zero_grad();
    }
}
