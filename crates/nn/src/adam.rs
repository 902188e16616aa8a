//! Adam (PyTorch's `torch.optim.Adam`, no weight decay, no AMSGrad) and global-norm
//! gradient clipping (`torch.nn.utils.clip_grad_norm_`), over [`ParamGrad`] lists.
//!
//! Step `t = 1, 2, …`, per element, `g` the gradient:
//!
//! ```text
//! m ← m + (1 − β₁)(g − m)              (PyTorch's exp_avg.lerp_(g, 1 − β₁))
//! v ← β₂ v + (1 − β₂) g²
//! θ ← θ − (lr / (1 − β₁ᵗ)) · m / (√v / √(1 − β₂ᵗ) + ε)
//! ```
//!
//! The bias corrections are computed in f64 (as PyTorch does in Python) and used as f32;
//! the element-wise work is f32 with IEEE basic operations only.

use crate::layers::ParamGrad;

/// Adam's hyper-parameters and state (one `m`, `v` per parameter tensor, in the order of
/// the lists passed to [`Adam::step`]).
#[derive(Debug, Clone)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// `β₁` (0.9).
    pub beta1: f32,
    /// `β₂` (0.999).
    pub beta2: f32,
    /// `ε`, added after `√v̂` (PPO: 1e-5; PyTorch's default is 1e-8).
    pub eps: f32,
    /// Steps taken.
    pub t: u64,
    /// First moments.
    pub m: Vec<Vec<f32>>,
    /// Second moments.
    pub v: Vec<Vec<f32>>,
}

impl Adam {
    /// Adam with `β = (0.9, 0.999)` and `ε = 1e-5` (the PPO setting).
    pub fn new(lr: f32) -> Adam {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-5,
            t: 0,
            m: Vec::new(),
            v: Vec::new(),
        }
    }

    /// One update of every parameter in `params` from its gradient.
    ///
    /// # Panics
    /// If `params` does not have the tensor count and sizes of the first call's list.
    pub fn step(&mut self, params: &mut [ParamGrad<'_>]) {
        if self.t == 0 && self.m.is_empty() {
            self.m = params.iter().map(|p| vec![0.0; p.value.len()]).collect();
            self.v = self.m.clone();
        }
        assert_eq!(
            self.m.len(),
            params.len(),
            "Adam::step: tensor count changed"
        );
        self.t += 1;
        let t = i32::try_from(self.t).unwrap_or(i32::MAX);
        let bc1 = 1.0 - (self.beta1 as f64).powi(t);
        let bc2 = 1.0 - (self.beta2 as f64).powi(t);
        let step_size = (self.lr as f64 / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let (w1, b2, w2) = (1.0 - self.beta1, self.beta2, 1.0 - self.beta2);
        for ((p, m), v) in params.iter_mut().zip(&mut self.m).zip(&mut self.v) {
            assert_eq!(
                m.len(),
                p.value.len(),
                "Adam::step: size of {} changed",
                p.name
            );
            let it = p
                .value
                .iter_mut()
                .zip(p.grad.iter())
                .zip(m.iter_mut().zip(v.iter_mut()));
            for ((th, &g), (m, v)) in it {
                *m += w1 * (g - *m);
                *v = b2 * *v + w2 * (g * g);
                let denom = v.sqrt() / bc2_sqrt + self.eps;
                *th -= step_size * (*m / denom);
            }
        }
    }
}

/// Scales every gradient by `max_norm / (‖g‖ + 1e-6)` when that is below 1, `‖g‖` the
/// 2-norm over all tensors together (PyTorch's `clip_grad_norm_`); returns `‖g‖` (before
/// clipping). The norm is accumulated in f64, tensor by tensor, element by element.
pub fn clip_grad_norm(params: &mut [ParamGrad<'_>], max_norm: f32) -> f32 {
    let mut sq = 0.0f64;
    for p in params.iter() {
        for &g in p.grad.iter() {
            sq += g as f64 * g as f64;
        }
    }
    let norm = sq.sqrt() as f32;
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        for p in params.iter_mut() {
            for g in p.grad.iter_mut() {
                *g *= coef;
            }
        }
    }
    norm
}
