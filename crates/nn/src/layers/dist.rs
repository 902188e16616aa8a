//! The PPO action distributions and the gradients of their log-probabilities and
//! entropies (the learner combines them into its loss).
//!
//! ```text
//! Categorical over logits z ∈ R^K:
//!   log p_k = z_k − m − ln Σ_j e^{z_j − m},  m = max_j z_j
//!   H       = −Σ_k p_k log p_k
//!   ∂ log p_a / ∂z_k = [k = a] − p_k,        ∂H/∂z_k = −p_k (log p_k + H)
//! Diagonal Gaussian, mean μ ∈ R^D, learned log-std s ∈ R^D (shared by the batch):
//!   log π(a) = Σ_d −½ u_d² − s_d − ½ ln 2π,  u_d = (a_d − μ_d) e^{−s_d}
//!   H        = Σ_d ½ + ½ ln 2π + s_d
//!   ∂ log π/∂μ_d = u_d e^{−s_d},  ∂ log π/∂s_d = u_d² − 1,  ∂H/∂s_d = 1
//! ```
//!
//! A logit of `−∞` (a masked action) gets `p = 0`, `log p = −∞`, and contributes nothing
//! to the entropy or to any gradient (never NaN).
//!
//! `exp` is the crate's deterministic one; `ln` is [`ln_det`] (IEEE basic operations
//! only), so every machine gives the same bits.

use super::{ParamGrad, Params};
use crate::model::exp_det;

/// `½ ln 2π`.
const HALF_LN_2PI: f32 = 0.918_938_5;

/// `ln x` for positive normal `x`, from IEEE basic operations only: `x = m·2^e` with
/// `m ∈ [√½, √2)`, `ln m = 2 atanh(s)`, `s = (m − 1)/(m + 1)`, the series to `s²¹`
/// (`|s| < 0.172`, truncation below 1e-17). NaN or non-positive input gives NaN.
pub(crate) fn ln_det(x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 || x.is_infinite() || !x.is_normal() {
        return f64::NAN;
    }
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut p = 1.0 / 21.0;
    for d in [19.0, 17.0, 15.0, 13.0, 11.0, 9.0, 7.0, 5.0, 3.0, 1.0] {
        p = p * s2 + 1.0 / d;
    }
    e as f64 * std::f64::consts::LN_2 + 2.0 * s * p
}

/// `e^x` for any `x` (the crate's `exp_det` handles `x <= 0`).
fn exp_any(x: f32) -> f32 {
    if x <= 0.0 {
        exp_det(x)
    } else {
        1.0 / exp_det(-x)
    }
}

/// A batch of categorical distributions given by logits `[batch, k]`.
#[derive(Debug, Clone)]
pub struct Categorical {
    k: usize,
    batch: usize,
    /// `log p`, `[batch, k]`.
    logp: Vec<f32>,
    /// `p`, `[batch, k]`.
    p: Vec<f32>,
}

impl Categorical {
    /// From logits `[batch, k]` (log-softmax per row, max-subtracted).
    ///
    /// # Panics
    /// If `k == 0` or `logits.len() != batch * k`.
    pub fn new(logits: &[f32], batch: usize, k: usize) -> Categorical {
        assert!(k > 0, "Categorical: no actions");
        assert_eq!(logits.len(), batch * k, "Categorical: logits length");
        let mut logp = vec![0.0; batch * k];
        for (row, out) in logits.chunks_exact(k).zip(logp.chunks_exact_mut(k)) {
            let m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let mut sum = 0.0f64;
            for &z in row {
                sum += exp_det(z - m) as f64;
            }
            let lse = ln_det(sum) as f32;
            for (o, &z) in out.iter_mut().zip(row) {
                *o = (z - m) - lse;
            }
        }
        let p = logp.iter().map(|&l| exp_det(l)).collect();
        Categorical { k, batch, logp, p }
    }

    /// `log p`, `[batch, k]`.
    pub fn log_probs(&self) -> &[f32] {
        &self.logp
    }

    /// `p`, `[batch, k]`.
    pub fn probs(&self) -> &[f32] {
        &self.p
    }

    /// `log p(a_b)` per row.
    ///
    /// # Panics
    /// If an action is `>= k` or the length is not `batch`.
    pub fn log_prob(&self, actions: &[usize]) -> Vec<f32> {
        assert_eq!(actions.len(), self.batch, "Categorical: actions length");
        actions
            .iter()
            .enumerate()
            .map(|(b, &a)| {
                assert!(a < self.k, "Categorical: action {a} >= {}", self.k);
                self.logp[b * self.k + a]
            })
            .collect()
    }

    /// Entropy per row.
    pub fn entropy(&self) -> Vec<f32> {
        (0..self.batch)
            .map(|b| {
                let r = b * self.k..(b + 1) * self.k;
                let mut h = 0.0f32;
                for (&p, &l) in self.p[r.clone()].iter().zip(&self.logp[r]) {
                    // p = 0 (a logit of −∞, a masked action) contributes 0, not 0·(−∞).
                    if p > 0.0 {
                        h -= p * l;
                    }
                }
                h
            })
            .collect()
    }

    /// `∂L/∂logits` given `∂L/∂ log p(a_b)` per row.
    pub fn log_prob_grad(&self, actions: &[usize], dlogp: &[f32]) -> Vec<f32> {
        assert_eq!(dlogp.len(), self.batch, "Categorical: grad length");
        let mut g = vec![0.0; self.batch * self.k];
        for b in 0..self.batch {
            for j in 0..self.k {
                let ind = if j == actions[b] { 1.0 } else { 0.0 };
                g[b * self.k + j] = dlogp[b] * (ind - self.p[b * self.k + j]);
            }
        }
        g
    }

    /// `∂L/∂logits` given `∂L/∂H` per row.
    pub fn entropy_grad(&self, dent: &[f32]) -> Vec<f32> {
        assert_eq!(dent.len(), self.batch, "Categorical: grad length");
        let h = self.entropy();
        let mut g = vec![0.0; self.batch * self.k];
        for b in 0..self.batch {
            for j in 0..self.k {
                let i = b * self.k + j;
                if self.p[i] > 0.0 {
                    g[i] = dent[b] * (-self.p[i] * (self.logp[i] + h[b]));
                }
            }
        }
        g
    }

    /// Inverse-CDF sample per row from uniforms `u_b ∈ [0, 1)`: the first `k` with
    /// `Σ_{j<=k} p_j > u_b` (the last action if rounding leaves the sum short).
    pub fn sample(&self, u: &[f32]) -> Vec<usize> {
        assert_eq!(u.len(), self.batch, "Categorical: uniforms length");
        (0..self.batch)
            .map(|b| {
                let mut c = 0.0f32;
                for j in 0..self.k {
                    c += self.p[b * self.k + j];
                    if c > u[b] {
                        return j;
                    }
                }
                self.k - 1
            })
            .collect()
    }
}

/// Diagonal Gaussian head: the network gives the mean, the layer owns the learned
/// `log_std` `[dim]` (state-independent, as in PPO).
#[derive(Debug, Clone)]
pub struct DiagGaussian {
    log_std: Vec<f32>,
    grad: Vec<f32>,
}

impl DiagGaussian {
    /// `dim` dimensions, every `log_std` starting at `init` (PPO: 0).
    pub fn new(dim: usize, init: f32) -> DiagGaussian {
        DiagGaussian {
            log_std: vec![init; dim],
            grad: vec![0.0; dim],
        }
    }

    /// Action width.
    pub fn dim(&self) -> usize {
        self.log_std.len()
    }

    /// `log_std`, `[dim]`.
    pub fn log_std(&self) -> &[f32] {
        &self.log_std
    }

    fn check(&self, mean: &[f32], actions: &[f32], batch: usize) {
        assert_eq!(mean.len(), batch * self.dim(), "DiagGaussian: mean length");
        assert_eq!(actions.len(), mean.len(), "DiagGaussian: actions length");
    }

    /// `log π(a_b | μ_b)` per row; `mean`, `actions` `[batch, dim]`.
    pub fn log_prob(&self, mean: &[f32], actions: &[f32], batch: usize) -> Vec<f32> {
        self.check(mean, actions, batch);
        let d = self.dim();
        (0..batch)
            .map(|b| {
                let mut s = 0.0f32;
                for j in 0..d {
                    let u = (actions[b * d + j] - mean[b * d + j]) * exp_any(-self.log_std[j]);
                    s += -0.5 * (u * u) - self.log_std[j] - HALF_LN_2PI;
                }
                s
            })
            .collect()
    }

    /// Given `∂L/∂ log π(a_b)` per row, adds `∂L/∂log_std` and returns `∂L/∂mean`.
    pub fn log_prob_backward(
        &mut self,
        mean: &[f32],
        actions: &[f32],
        batch: usize,
        dlogp: &[f32],
    ) -> Vec<f32> {
        self.check(mean, actions, batch);
        assert_eq!(dlogp.len(), batch, "DiagGaussian: grad length");
        let d = self.dim();
        let mut dmean = vec![0.0; batch * d];
        for b in 0..batch {
            for j in 0..d {
                let inv = exp_any(-self.log_std[j]);
                let u = (actions[b * d + j] - mean[b * d + j]) * inv;
                dmean[b * d + j] = dlogp[b] * (u * inv);
                self.grad[j] += dlogp[b] * (u * u - 1.0);
            }
        }
        dmean
    }

    /// Entropy (the same for every row).
    pub fn entropy(&self) -> f32 {
        let mut h = 0.0f32;
        for &s in &self.log_std {
            h += 0.5 + HALF_LN_2PI + s;
        }
        h
    }

    /// Adds `∂L/∂log_std` given `∂L/∂H` summed over the rows (`∂H/∂s_d = 1`).
    pub fn entropy_backward(&mut self, dent_sum: f32) {
        for g in &mut self.grad {
            *g += dent_sum;
        }
    }

    /// `μ + e^{s} ⊙ ε` per row, from standard-normal `noise` `[batch, dim]`.
    pub fn sample(&self, mean: &[f32], noise: &[f32], batch: usize) -> Vec<f32> {
        self.check(mean, noise, batch);
        let d = self.dim();
        (0..batch * d)
            .map(|i| mean[i] + exp_any(self.log_std[i % d]) * noise[i])
            .collect()
    }
}

impl Params for DiagGaussian {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        vec![ParamGrad {
            name: "log_std",
            shape: vec![self.log_std.len()],
            value: &mut self.log_std,
            grad: &mut self.grad,
        }]
    }
    fn zero_grad(&mut self) {
        self.grad.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::ln_det;

    #[test]
    fn ln_det_is_accurate() {
        let mut x = 1e-30f64;
        while x < 1e30 {
            let (got, want) = (ln_det(x), x.ln());
            assert!(
                (got - want).abs() <= 4e-16 * want.abs().max(1.0),
                "{x}: {got} vs {want}"
            );
            x *= 1.37;
        }
        assert!(ln_det(0.0).is_nan() && ln_det(-1.0).is_nan());
    }
}
