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
//! [`GruCell::forward_seq`] and [`GruCell::backward_seq`] do the same over a whole
//! sequence with the same bits, running the input side (`W_ih x`, `∂L/∂x`, `∂W_ih`) and
//! `∂W_hh` as one GEMM over every step's rows instead of one per step.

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
        assert_eq!(h.len(), batch * self.hidden(), "GruCell::forward: h length");
        let gi = self.ih.forward(x, batch);
        self.step(&gi, x, h, batch)
    }

    /// `steps` steps of `batch` rows (`x` `[steps·batch, input]`, step-major) from the state
    /// `h` (`[batch, H]`, left at the last step's output); `reset(t, h)` may change the
    /// state before step `t` (e.g. zero a sequence that starts there). Returns every step's
    /// output (step-major) and caches: bit for bit what [`GruCell::forward`] per step gives.
    ///
    /// # Panics
    /// On wrong lengths.
    pub fn forward_seq(
        &mut self,
        x: &[f32],
        h: &mut Vec<f32>,
        steps: usize,
        mut reset: impl FnMut(usize, &mut [f32]),
    ) -> (Vec<f32>, Vec<GruCache>) {
        let (hd, inp) = (self.hidden(), self.input());
        let batch = h.len() / hd;
        assert_eq!(h.len(), batch * hd, "GruCell::forward_seq: h length");
        assert_eq!(
            x.len(),
            steps * batch * inp,
            "GruCell::forward_seq: x length"
        );
        let gi = self.ih.forward(x, steps * batch);
        let (gw, xw) = (batch * 3 * hd, batch * inp);
        let mut out = Vec::with_capacity(steps * batch * hd);
        let mut caches = Vec::with_capacity(steps);
        for t in 0..steps {
            reset(t, h);
            let (hn, c) = self.step(
                &gi[t * gw..(t + 1) * gw],
                &x[t * xw..(t + 1) * xw],
                h,
                batch,
            );
            out.extend_from_slice(&hn);
            *h = hn;
            caches.push(c);
        }
        (out, caches)
    }

    /// One step given the input side `gi = W_ih x + b_ih` (`[batch, 3H]`).
    fn step(&mut self, gi: &[f32], x: &[f32], h: &[f32], batch: usize) -> (Vec<f32>, GruCache) {
        let hd = self.hidden();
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
        let batch = cache.batch;
        let (dgi, dgh, mut dh) = self.gates_back(cache, dh_new);
        let dx = self.ih.backward(&cache.x, &dgi, batch);
        let dhh = self.hh.backward(&cache.h, &dgh, batch);
        for (d, e) in dh.iter_mut().zip(dhh) {
            *d += e;
        }
        (dx, dh)
    }

    /// Backward through the steps of `caches` (from [`GruCell::forward_seq`] or
    /// [`GruCell::forward`], one batch size), last step first: `dy` is `∂L/∂outputs`
    /// (step-major), added to the gradient carried from the later step; `reset(t, dh)` may
    /// change `∂L/∂h` before it is carried to step `t − 1` (e.g. zero it where a sequence
    /// starts at `t`). Adds the parameter gradients and returns `∂L/∂x` (step-major): bit
    /// for bit what [`GruCell::backward`] per step, in reverse time order, gives.
    ///
    /// # Panics
    /// On wrong lengths or mixed batch sizes.
    pub fn backward_seq(
        &mut self,
        caches: &[GruCache],
        dy: &[f32],
        mut reset: impl FnMut(usize, &mut [f32]),
    ) -> Vec<f32> {
        let (hd, inp, steps) = (self.hidden(), self.input(), caches.len());
        let batch = caches.first().map_or(0, |c| c.batch);
        assert!(
            caches.iter().all(|c| c.batch == batch),
            "GruCell::backward_seq: batches"
        );
        assert_eq!(
            dy.len(),
            steps * batch * hd,
            "GruCell::backward_seq: grad length"
        );
        let rows = steps * batch;
        let (mut dgi_r, mut dgh_r) = (
            Vec::with_capacity(rows * 3 * hd),
            Vec::with_capacity(rows * 3 * hd),
        );
        let (mut x_r, mut h_r) = (
            Vec::with_capacity(rows * inp),
            Vec::with_capacity(rows * hd),
        );
        let mut carry = vec![0.0f32; batch * hd];
        for t in (0..steps).rev() {
            for (c, &d) in carry
                .iter_mut()
                .zip(&dy[t * batch * hd..(t + 1) * batch * hd])
            {
                *c += d;
            }
            let (dgi, dgh, mut dh) = self.gates_back(&caches[t], &carry);
            for (d, e) in dh.iter_mut().zip(self.hh.input_grad(&dgh, batch)) {
                *d += e;
            }
            dgi_r.extend_from_slice(&dgi);
            dgh_r.extend_from_slice(&dgh);
            x_r.extend_from_slice(&caches[t].x);
            h_r.extend_from_slice(&caches[t].h);
            reset(t, &mut dh);
            carry = dh;
        }
        if steps == 0 {
            return Vec::new();
        }
        // The rows are in reverse time order: the order the per-step calls accumulated.
        self.ih.grad_segments(&x_r, &dgi_r, rows, batch);
        self.hh.grad_segments(&h_r, &dgh_r, rows, batch);
        let dx_r = self.ih.input_grad(&dgi_r, rows);
        let w = batch * inp;
        let mut dx = vec![0.0f32; rows * inp];
        for (s, t) in (0..steps).rev().enumerate() {
            dx[t * w..(t + 1) * w].copy_from_slice(&dx_r[s * w..(s + 1) * w]);
        }
        dx
    }

    /// The gates' backward: `(∂L/∂(input side), ∂L/∂(hidden side), ∂h' ⊙ z)` given `∂L/∂h'`.
    fn gates_back(&self, cache: &GruCache, dh_new: &[f32]) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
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
        (dgi, dgh, dh)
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
