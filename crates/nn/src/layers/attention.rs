//! Multi-head scaled dot-product attention with a key mask (PyTorch's
//! `nn.MultiheadAttention(batch_first=True)` with `key_padding_mask`, the mask's sense
//! inverted: here `true` = the key may be attended to).
//!
//! Per sample `b`, query row `i`, head `h` (width `d = E/heads`, columns `hd..hd+d`):
//!
//! ```text
//! Q = q_proj(query), K = k_proj(kv), V = v_proj(kv)           (each `Linear`)
//!   (or K = k_proj(key), V = v_proj(value): [`MultiHeadAttention::forward_qkv`])
//! s_ij = (Q_i · K_j) / √d                                   for valid keys j only
//! α_ij = e^{s_ij − max_j s_ij} / Σ_j e^{s_ij − max_j s_ij}     (masked keys: α = 0 exactly)
//! c_i  = Σ_j α_ij V_j;   y = out_proj(c)
//! ```
//!
//! A query whose keys are *all* masked gets `α = 0` for every key, so `c_i = 0` and
//! `y_i = out_proj.bias` — zeros, not the NaN PyTorch gives — and no gradient flows to
//! its keys. Backward: `∂α_ij = ∂c_i · V_j`, `∂s_ij = α_ij (∂α_ij − Σ_k α_ik ∂α_ik)`,
//! `∂Q_i = Σ_j ∂s_ij K_j/√d`, `∂K_j = Σ_i ∂s_ij Q_i/√d`, `∂V_j = Σ_i α_ij ∂c_i`.
//!
//! The projections are GEMMs; the per-head dot products are plain sequential loops
//! (IEEE multiply then add, no `mul_add`), the same bits on every machine.

use super::dense::Dense;
use super::{ParamGrad, Params};
use crate::model::exp_det;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Multi-head attention: queries of width `q_dim`, keys/values of width `kv_dim`, model
/// width `embed` split into `heads` heads.
#[derive(Debug, Clone)]
pub struct MultiHeadAttention {
    heads: usize,
    q: Dense,
    k: Dense,
    v: Dense,
    o: Dense,
    cache: Option<AttnCache>,
}

#[derive(Debug, Clone)]
struct AttnCache {
    batch: usize,
    lq: usize,
    lk: usize,
    query: Vec<f32>,
    /// The keys' input (`kv`, or `key` of [`MultiHeadAttention::forward_qkv`]).
    kv: Vec<f32>,
    /// The values' input when it is not `kv` (`forward_qkv`).
    value: Option<Vec<f32>>,
    mask: Vec<bool>,
    qp: Vec<f32>,
    kp: Vec<f32>,
    vp: Vec<f32>,
    /// `α`, `[batch, heads, lq, lk]`.
    alpha: Vec<f32>,
    /// `c`, `[batch·lq, embed]`.
    ctx: Vec<f32>,
}

impl MultiHeadAttention {
    /// Four `Linear`-initialised projections (`U(±1/√fan_in)` weight then bias, in the
    /// order q, k, v, out) from `ChaCha8Rng::seed_from_u64(seed)`.
    ///
    /// # Panics
    /// If `embed` is not a multiple of `heads` or `heads == 0`.
    pub fn new(q_dim: usize, kv_dim: usize, embed: usize, heads: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        MultiHeadAttention::from_rng(q_dim, kv_dim, embed, heads, &mut rng)
    }

    /// As [`MultiHeadAttention::new`], drawing from `rng` (to build a network from one
    /// stream).
    ///
    /// # Panics
    /// If `embed` is not a multiple of `heads` or `heads == 0`.
    pub fn from_rng(
        q_dim: usize,
        kv_dim: usize,
        embed: usize,
        heads: usize,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        assert!(
            heads > 0 && embed.is_multiple_of(heads),
            "embed must split into heads"
        );
        let mut mk = |inp: usize, out: usize| {
            let mut d = Dense::zeros(inp, out);
            let k = 1.0f32 / (inp as f32).sqrt();
            d.init_weight(rng, k);
            d.init_bias(rng, k);
            d
        };
        let (q, k, v, o) = (
            mk(q_dim, embed),
            mk(kv_dim, embed),
            mk(kv_dim, embed),
            mk(embed, embed),
        );
        MultiHeadAttention {
            heads,
            q,
            k,
            v,
            o,
            cache: None,
        }
    }

    /// Model width `E` (also the output width).
    pub fn embed(&self) -> usize {
        self.o.out
    }

    /// The attention weights `α` `[batch, heads, lq, lk]` of the last forward.
    pub fn weights(&self) -> Option<&[f32]> {
        self.cache.as_ref().map(|c| &c.alpha[..])
    }

    /// `y` `[batch, lq, E]` from `query` `[batch, lq, q_dim]`, `kv` `[batch, lk, kv_dim]`
    /// and `mask` `[batch, lk]` (`true` = valid key).
    ///
    /// # Panics
    /// On wrong lengths.
    pub fn forward(
        &mut self,
        query: &[f32],
        kv: &[f32],
        mask: &[bool],
        batch: usize,
        lq: usize,
        lk: usize,
    ) -> Vec<f32> {
        self.attend(query, (kv, None), mask, (batch, lq, lk))
    }

    /// As [`MultiHeadAttention::forward`] with keys and values from different inputs
    /// (PyTorch's `forward(query, key, value)`): `key`, `value` `[batch, lk, kv_dim]`.
    /// Backward with [`MultiHeadAttention::backward_qkv`].
    ///
    /// # Panics
    /// On wrong lengths.
    pub fn forward_qkv(
        &mut self,
        query: &[f32],
        (key, value): (&[f32], &[f32]),
        mask: &[bool],
        (batch, lq, lk): (usize, usize, usize),
    ) -> Vec<f32> {
        assert_eq!(key.len(), value.len(), "attention: key and value lengths");
        self.attend(query, (key, Some(value)), mask, (batch, lq, lk))
    }

    fn attend(
        &mut self,
        query: &[f32],
        (kv, value): (&[f32], Option<&[f32]>),
        mask: &[bool],
        (batch, lq, lk): (usize, usize, usize),
    ) -> Vec<f32> {
        assert_eq!(mask.len(), batch * lk, "attention: mask length");
        let (e, nh) = (self.embed(), self.heads);
        let d = e / nh;
        let scale = 1.0 / (d as f32).sqrt();
        let qp = self.q.forward(query, batch * lq);
        let kp = self.k.forward(kv, batch * lk);
        let vp = self.v.forward(value.unwrap_or(kv), batch * lk);
        let mut alpha = vec![0.0; batch * nh * lq * lk];
        let mut ctx = vec![0.0; batch * lq * e];
        let mut s = vec![0.0f32; lk];
        for b in 0..batch {
            for h in 0..nh {
                for i in 0..lq {
                    let qi = &qp[(b * lq + i) * e + h * d..][..d];
                    let mut m = f32::NEG_INFINITY;
                    for j in 0..lk {
                        if mask[b * lk + j] {
                            let kj = &kp[(b * lk + j) * e + h * d..][..d];
                            s[j] = dotf(qi, kj) * scale;
                            m = m.max(s[j]);
                        }
                    }
                    let a = &mut alpha[((b * nh + h) * lq + i) * lk..][..lk];
                    let mut sum = 0.0f32;
                    for j in 0..lk {
                        if mask[b * lk + j] {
                            a[j] = exp_det(s[j] - m);
                            sum += a[j];
                        }
                    }
                    let c = &mut ctx[(b * lq + i) * e + h * d..][..d];
                    for j in 0..lk {
                        if mask[b * lk + j] {
                            a[j] /= sum;
                            let vj = &vp[(b * lk + j) * e + h * d..][..d];
                            for (c, &v) in c.iter_mut().zip(vj) {
                                *c += a[j] * v;
                            }
                        }
                    }
                }
            }
        }
        let y = self.o.forward(&ctx, batch * lq);
        self.cache = Some(AttnCache {
            batch,
            lq,
            lk,
            query: query.to_vec(),
            kv: kv.to_vec(),
            value: value.map(<[f32]>::to_vec),
            mask: mask.to_vec(),
            qp,
            kp,
            vp,
            alpha,
            ctx,
        });
        y
    }

    /// Given `∂L/∂y` for the last forward, adds the parameter gradients and returns
    /// `(∂L/∂query, ∂L/∂kv)`.
    ///
    /// # Panics
    /// If no forward ran or on a wrong length.
    pub fn backward(&mut self, dy: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let (dquery, mut dkv, dv) = self.backward_qkv(dy);
        for (o, x) in dkv.iter_mut().zip(dv) {
            *o += x;
        }
        (dquery, dkv)
    }

    /// Given `∂L/∂y` for the last forward, adds the parameter gradients and returns
    /// `(∂L/∂query, ∂L/∂key, ∂L/∂value)` (after [`MultiHeadAttention::forward`], key and
    /// value are both `kv`: its gradient is their sum).
    ///
    /// # Panics
    /// If no forward ran or on a wrong length.
    pub fn backward_qkv(&mut self, dy: &[f32]) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let c = self
            .cache
            .as_ref()
            .expect("attention backward before forward");
        let (e, nh) = (self.embed(), self.heads);
        let d = e / nh;
        let scale = 1.0 / (d as f32).sqrt();
        let (batch, lq, lk) = (c.batch, c.lq, c.lk);
        let dctx = self.o.backward(&c.ctx, dy, batch * lq);
        let mut dq = vec![0.0; batch * lq * e];
        let mut dk = vec![0.0; batch * lk * e];
        let mut dv = vec![0.0; batch * lk * e];
        let mut ds = vec![0.0f32; lk];
        for b in 0..batch {
            for h in 0..nh {
                for i in 0..lq {
                    let a = &c.alpha[((b * nh + h) * lq + i) * lk..][..lk];
                    let dci = &dctx[(b * lq + i) * e + h * d..][..d];
                    let mut dot_a = 0.0f32;
                    for j in 0..lk {
                        ds[j] = 0.0;
                        if c.mask[b * lk + j] {
                            let vj = &c.vp[(b * lk + j) * e + h * d..][..d];
                            ds[j] = dotf(dci, vj);
                            dot_a += a[j] * ds[j];
                            let dvj = &mut dv[(b * lk + j) * e + h * d..][..d];
                            for (g, &x) in dvj.iter_mut().zip(dci) {
                                *g += a[j] * x;
                            }
                        }
                    }
                    let qi = &c.qp[(b * lq + i) * e + h * d..][..d];
                    for j in 0..lk {
                        if !c.mask[b * lk + j] {
                            continue;
                        }
                        let g = a[j] * (ds[j] - dot_a) * scale;
                        let kj = &c.kp[(b * lk + j) * e + h * d..][..d];
                        let dqi = &mut dq[(b * lq + i) * e + h * d..][..d];
                        for (o, &x) in dqi.iter_mut().zip(kj) {
                            *o += g * x;
                        }
                        let dkj = &mut dk[(b * lk + j) * e + h * d..][..d];
                        for (o, &x) in dkj.iter_mut().zip(qi) {
                            *o += g * x;
                        }
                    }
                }
            }
        }
        let dquery = self.q.backward(&c.query, &dq, batch * lq);
        let dkey = self.k.backward(&c.kv, &dk, batch * lk);
        let dvalue = self
            .v
            .backward(c.value.as_deref().unwrap_or(&c.kv), &dv, batch * lk);
        (dquery, dkey, dvalue)
    }
}

/// `Σ a_i b_i`, sequential, multiply then add.
fn dotf(a: &[f32], b: &[f32]) -> f32 {
    let mut s = 0.0f32;
    for (&x, &y) in a.iter().zip(b) {
        s += x * y;
    }
    s
}

impl Params for MultiHeadAttention {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        let [qw, qb] = self.q.params("q_proj.weight", "q_proj.bias");
        let [kw, kb] = self.k.params("k_proj.weight", "k_proj.bias");
        let [vw, vb] = self.v.params("v_proj.weight", "v_proj.bias");
        let [ow, ob] = self.o.params("out_proj.weight", "out_proj.bias");
        vec![qw, qb, kw, kb, vw, vb, ow, ob]
    }
    fn zero_grad(&mut self) {
        for d in [&mut self.q, &mut self.k, &mut self.v, &mut self.o] {
            d.zero_grad();
        }
    }
}
