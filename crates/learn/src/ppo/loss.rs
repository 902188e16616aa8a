//! The action heads ([`Head`]) and PPO's loss with its gradient wrt the network's
//! outputs ([`ppo_loss`]); the formulas are in the module doc of [`super`].

use herd_nn::layers::{Categorical, DiagGaussian, ParamGrad, Params};
use herd_sim::StepAnnotation;
use rand::RngExt as _;
use rand_chacha::ChaCha8Rng;

/// The actions of a batch: indices (categorical) or `[batch, dim]` values (Gaussian).
#[derive(Clone, Debug, PartialEq)]
pub enum Actions {
    Discrete(Vec<usize>),
    Continuous(Vec<f32>),
}

/// The action distribution over the network's head outputs.
#[derive(Clone, Debug)]
pub enum Head {
    /// Categorical over `n` actions (the outputs are logits).
    Categorical { n: usize },
    /// Diagonal Gaussian (the outputs are the mean; the log-std is learned, one per
    /// dimension, shared by every state).
    Gaussian(DiagGaussian),
}

impl Head {
    /// Values of the network's head output per row.
    pub fn dim(&self) -> usize {
        match self {
            Head::Categorical { n } => *n,
            Head::Gaussian(g) => g.dim(),
        }
    }

    /// Samples an action per row from `out` (`[batch, dim]`) with `rng`; returns the
    /// actions and their log-probabilities. Categorical: inverse CDF of one uniform per
    /// row; Gaussian: `μ + σ ε`, `ε` by Box–Muller (two uniforms per value).
    pub fn sample(&self, out: &[f32], batch: usize, rng: &mut ChaCha8Rng) -> (Actions, Vec<f32>) {
        match self {
            Head::Categorical { n } => {
                let c = Categorical::new(out, batch, *n);
                let u: Vec<f32> = (0..batch).map(|_| rng.random::<f32>()).collect();
                let a = c.sample(&u);
                let lp = c.log_prob(&a);
                (Actions::Discrete(a), lp)
            }
            Head::Gaussian(g) => {
                let noise: Vec<f32> = (0..out.len()).map(|_| normal(rng)).collect();
                let a = g.sample(out, &noise, batch);
                let lp = g.log_prob(out, &a, batch);
                (Actions::Continuous(a), lp)
            }
        }
    }

    /// The deterministic policy: the most probable action (the first of equal logits) or
    /// the mean.
    pub fn mode(&self, out: &[f32], batch: usize) -> Actions {
        match self {
            Head::Categorical { n } => Actions::Discrete(
                out.chunks_exact(*n)
                    .take(batch)
                    .map(|row| {
                        let mut best = 0;
                        for (k, &z) in row.iter().enumerate() {
                            if z > row[best] {
                                best = k;
                            }
                        }
                        best
                    })
                    .collect(),
            ),
            Head::Gaussian(_) => Actions::Continuous(out[..batch * self.dim()].to_vec()),
        }
    }

    /// The distribution of one row (`out`: its head outputs) as a record's annotation:
    /// a categorical head's probabilities, or a Gaussian's mean and standard deviation;
    /// `value` is the critic's.
    pub fn annotation(&self, out: &[f32], value: f32) -> StepAnnotation {
        let mut a = StepAnnotation {
            value: Some(value),
            ..StepAnnotation::default()
        };
        match self {
            Head::Categorical { n } => {
                a.probs = Some(Categorical::new(&out[..*n], 1, *n).probs().to_vec());
            }
            Head::Gaussian(g) => {
                a.mean = Some(out[..g.dim()].to_vec());
                a.std = Some(g.log_std().iter().map(|s| s.exp()).collect());
            }
        }
        a
    }

    /// `log π(a_b)` and the entropy per row.
    pub fn log_prob_entropy(&self, out: &[f32], batch: usize, a: &Actions) -> (Vec<f32>, Vec<f32>) {
        match (self, a) {
            (Head::Categorical { n }, Actions::Discrete(a)) => {
                let c = Categorical::new(out, batch, *n);
                (c.log_prob(a), c.entropy())
            }
            (Head::Gaussian(g), Actions::Continuous(a)) => {
                (g.log_prob(out, a, batch), vec![g.entropy(); batch])
            }
            _ => panic!("Head::log_prob_entropy: actions of the other kind"),
        }
    }

    /// Given `∂L/∂log π(a_b)` and `∂L/∂H_b`, returns `∂L/∂out` and adds `∂L/∂log_std`
    /// (Gaussian) into the head's gradient.
    pub fn backward(
        &mut self,
        out: &[f32],
        batch: usize,
        a: &Actions,
        dlogp: &[f32],
        dent: &[f32],
    ) -> Vec<f32> {
        match (self, a) {
            (Head::Categorical { n }, Actions::Discrete(a)) => {
                let c = Categorical::new(out, batch, *n);
                let mut g = c.log_prob_grad(a, dlogp);
                for (g, e) in g.iter_mut().zip(c.entropy_grad(dent)) {
                    *g += e;
                }
                g
            }
            (Head::Gaussian(gauss), Actions::Continuous(a)) => {
                let d = gauss.log_prob_backward(out, a, batch, dlogp);
                let mut sum = 0.0f32;
                for &e in dent {
                    sum += e;
                }
                gauss.entropy_backward(sum);
                d
            }
            _ => panic!("Head::backward: actions of the other kind"),
        }
    }
}

impl Params for Head {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        match self {
            Head::Categorical { .. } => Vec::new(),
            Head::Gaussian(g) => g.params_and_grads(),
        }
    }
    fn zero_grad(&mut self) {
        if let Head::Gaussian(g) = self {
            g.zero_grad();
        }
    }
}

/// A standard normal draw by Box–Muller from two uniforms (`u₁ ∈ (0, 1]`), in f64 then f32.
fn normal(rng: &mut ChaCha8Rng) -> f32 {
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// The weights and clips of PPO's loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossCoefs {
    /// The ratio clip ε.
    pub clip: f32,
    /// The value clip ε_v (return units).
    pub value_clip: f32,
    /// `c_v`.
    pub value_coef: f32,
    /// `c_H`.
    pub entropy_coef: f32,
}

/// What the rollout fixed for each row of a minibatch.
#[derive(Clone, Debug)]
pub struct Targets<'a> {
    pub actions: &'a Actions,
    /// `log π_old(a)`.
    pub old_logp: &'a [f32],
    /// `V_old(s)`.
    pub old_value: &'a [f32],
    /// Normalised advantages `Â`.
    pub adv: &'a [f32],
    /// Returns `R = A + V_old` (unnormalised advantages).
    pub ret: &'a [f32],
}

/// The loss of a minibatch and its parts (means over its rows).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossParts {
    /// `L = L_π + c_v L_V − c_H H`.
    pub total: f32,
    pub policy: f32,
    pub value: f32,
    pub entropy: f32,
    /// `mean((r − 1) − ln r)`, the non-negative estimate of KL(old ‖ new).
    pub approx_kl: f32,
    /// Share of rows with `|r − 1| > ε`.
    pub clip_fraction: f32,
}

/// `∂L/∂` the network's outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct LossGrad {
    /// `∂L/∂head`, `[batch, dim]`.
    pub head: Vec<f32>,
    /// `∂L/∂value`, `[batch]`.
    pub value: Vec<f32>,
}

/// PPO's loss of one minibatch given the network's outputs `head` (`[batch, dim]`) and
/// `value` (`[batch]`), with `∂L/∂outputs` (adding `∂L/∂log_std` into a Gaussian head).
pub fn ppo_loss(
    c: &LossCoefs,
    head: &mut Head,
    out: &[f32],
    value: &[f32],
    t: &Targets<'_>,
) -> (LossParts, LossGrad) {
    let batch = value.len();
    let inv = 1.0 / batch as f32;
    let (logp, ent) = head.log_prob_entropy(out, batch, t.actions);
    let mut parts = LossParts::default();
    let mut dlogp = vec![0.0f32; batch];
    let mut dvalue = vec![0.0f32; batch];
    let (mut pl, mut vl, mut h, mut kl, mut clipped) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0usize);
    for b in 0..batch {
        let log_ratio = logp[b] - t.old_logp[b];
        let ratio = (log_ratio as f64).exp() as f32;
        let a = t.adv[b];
        let s1 = ratio * a;
        let s2 = ratio.clamp(1.0 - c.clip, 1.0 + c.clip) * a;
        pl -= s1.min(s2) as f64;
        if s1 <= s2 {
            dlogp[b] = -(a * ratio) * inv;
        }
        let dv = value[b] - t.old_value[b];
        let vc = t.old_value[b] + dv.clamp(-c.value_clip, c.value_clip);
        let (e1, e2) = (value[b] - t.ret[b], vc - t.ret[b]);
        let (l1, l2) = (e1 * e1, e2 * e2);
        vl += 0.5 * l1.max(l2) as f64;
        if l1 >= l2 {
            dvalue[b] = c.value_coef * e1 * inv;
        }
        h += ent[b] as f64;
        kl += ((ratio - 1.0) - log_ratio) as f64;
        clipped += usize::from((ratio - 1.0).abs() > c.clip);
    }
    let n = batch as f64;
    parts.policy = (pl / n) as f32;
    parts.value = (vl / n) as f32;
    parts.entropy = (h / n) as f32;
    parts.approx_kl = (kl / n) as f32;
    parts.clip_fraction = (clipped as f64 / n) as f32;
    parts.total = parts.policy + c.value_coef * parts.value - c.entropy_coef * parts.entropy;
    let dent = vec![-c.entropy_coef * inv; batch];
    let dhead = head.backward(out, batch, t.actions, &dlogp, &dent);
    (
        parts,
        LossGrad {
            head: dhead,
            value: dvalue,
        },
    )
}
