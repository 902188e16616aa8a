//! Pieces the recurrent PPO networks (DS-RNN, CrowdNav++, HEIGHT) share: the robot–human
//! attention ([`RobotHumanAttention`]), CrowdNav++'s and HEIGHT's human–human
//! self-attention ([`HumanSelfAttention`]), the actor and critic towers ([`Towers`], also the
//! whole of [`super::MlpActorCritic`]), a GRU unrolled through time with episode starts
//! ([`unroll`], [`unroll_back`]), row concatenation and the batch-shape checks.
//!
//! Each piece owns its forward and backward, as a layer of [`herd_nn::layers`] does: the
//! forward caches what its backward needs, the backward adds `∂L/∂input` into buffers the
//! caller gives (or returns it) and `∂L/∂θ` into its gradients. The arithmetic is the one
//! the networks had inline, operation for operation, so their outputs and trained weights
//! keep their bits.

use super::net::{ACTOR_OUT_SCALE, NetOut};
use herd_nn::layers::{
    GruCache, GruCell, Layer, Linear, MultiHeadAttention, ParamGrad, Params, Relu, Softmax, Tanh,
    backward_all, forward_all,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Implements [`Params`] for a network from its `params_mut(&mut self) -> Vec<&mut dyn
/// Params>` (every part with parameters, in the initialisation order).
macro_rules! params_from_parts {
    ($net:ty) => {
        impl herd_nn::layers::Params for $net {
            fn params_and_grads(&mut self) -> Vec<herd_nn::layers::ParamGrad<'_>> {
                self.params_mut()
                    .into_iter()
                    .flat_map(|p| p.params_and_grads())
                    .collect()
            }
            fn zero_grad(&mut self) {
                for p in self.params_mut() {
                    p.zero_grad();
                }
            }
        }
    };
}
pub(super) use params_from_parts;

/// Single-query attention over N keys per row, as DS-RNN's, CrowdNav++'s and HEIGHT's
/// robot–human attention:
///
/// ```text
/// q = W_q x + b_q,  k_j = W_k v_j + b_k
/// s_j = (q · k_j) · temp                 for the unmasked j (masked: −∞)
/// α = softmax_j(s);  a = Σ_j α_j v_j     (a row with every j masked: α = 0, a = 0)
/// ```
///
/// The values are the keys' inputs `v_j`. Without a mask every key counts.
pub(super) struct RobotHumanAttention {
    /// Keys N per row.
    n: usize,
    /// The scores' factor (the networks' `N / √attention`).
    temp: f32,
    query: Linear,
    key: Linear,
    softmax: Softmax,
    cache: Option<AttentionCache>,
}

/// What [`RobotHumanAttention::backward`] needs.
struct AttentionCache {
    /// The values `[rows·N, value_dim]`.
    values: Vec<f32>,
    /// Which keys count, `[rows·N]` (None: all).
    mask: Option<Vec<bool>>,
    /// Queries `[rows, attention]` and keys `[rows·N, attention]`.
    q: Vec<f32>,
    k: Vec<f32>,
    /// Attention weights `[rows, N]`.
    alpha: Vec<f32>,
}

/// `Σ a_i b_i`, sequential, multiply then add.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut d = 0.0f32;
    for (&x, &y) in a.iter().zip(b) {
        d += x * y;
    }
    d
}

/// `a += b`, element by element.
pub(super) fn add_into(a: &mut [f32], b: &[f32]) {
    for (x, &y) in a.iter_mut().zip(b) {
        *x += y;
    }
}

impl RobotHumanAttention {
    /// Query `Linear(query_in, attention)` then key `Linear(value_dim, attention)`, drawn
    /// from `rng` in that order (PyTorch's default), over `n` keys, temperature
    /// `n / √attention`.
    pub(super) fn from_rng(
        query_in: usize,
        value_dim: usize,
        attention: usize,
        n: usize,
        rng: &mut ChaCha8Rng,
    ) -> RobotHumanAttention {
        let query = Linear::from_rng(query_in, attention, rng);
        let key = Linear::from_rng(value_dim, attention, rng);
        RobotHumanAttention {
            n,
            temp: n as f32 / (attention as f32).sqrt(),
            query,
            key,
            softmax: Softmax::new(n),
            cache: None,
        }
    }

    /// The last forward's attention weights `[rows, N]` (each row sums to 1 over the keys
    /// that count, 0 elsewhere); empty before a forward.
    pub(super) fn weights(&self) -> &[f32] {
        self.cache.as_ref().map_or(&[], |c| &c.alpha)
    }

    /// Values of `∂L/∂values` [`RobotHumanAttention::backward`] adds into (those of the
    /// last forward's values).
    pub(super) fn values_len(&self) -> usize {
        self.cache.as_ref().map_or(0, |c| c.values.len())
    }

    /// `a` `[rows, value_dim]` from the queries' inputs `x` `[rows, query_in]`, the values
    /// `[rows·N, value_dim]` and `mask` `[rows·N]`; caches the values and the mask.
    pub(super) fn forward(
        &mut self,
        x: &[f32],
        values: Vec<f32>,
        mask: Option<Vec<bool>>,
        rows: usize,
    ) -> Vec<f32> {
        let n = self.n;
        let q = self.query.forward(x, rows);
        let k = self.key.forward(&values, rows * n);
        let at = q.len() / rows.max(1);
        let h = values.len() / (rows * n).max(1);
        let rows_mask = |row: usize| mask.as_ref().map(|m| &m[row * n..(row + 1) * n]);
        let none_counts = |row: usize| rows_mask(row).is_some_and(|m| !m.iter().any(|&v| v));
        let mut sc = vec![0.0f32; rows * n];
        for (row, sr) in sc.chunks_mut(n).enumerate() {
            if none_counts(row) {
                continue; // zeros: finite softmax input, weights set to 0 below
            }
            let (m, qr) = (rows_mask(row), &q[row * at..(row + 1) * at]);
            for (j, sj) in sr.iter_mut().enumerate() {
                let e = row * n + j;
                *sj = if m.is_none_or(|m| m[j]) {
                    dot(qr, &k[e * at..(e + 1) * at]) * self.temp
                } else {
                    f32::NEG_INFINITY
                };
            }
        }
        let mut alpha = self.softmax.forward(&sc, rows);
        let mut att = vec![0.0f32; rows * h];
        for (row, ar) in att.chunks_mut(h).enumerate() {
            let w = &mut alpha[row * n..(row + 1) * n];
            if none_counts(row) {
                w.fill(0.0);
                continue;
            }
            for (j, &wj) in w.iter().enumerate() {
                let vj = &values[(row * n + j) * h..(row * n + j + 1) * h];
                for (o, &v) in ar.iter_mut().zip(vj) {
                    *o += wj * v;
                }
            }
        }
        self.cache = Some(AttentionCache {
            values,
            mask,
            q,
            k,
            alpha,
        });
        att
    }

    /// Backward through the last [`RobotHumanAttention::forward`] given `∂L/∂a` `datt`:
    /// adds `∂L/∂x` into `dx` and `∂L/∂values` into `dvalues`
    /// ([`RobotHumanAttention::values_len`] values), `∂L/∂θ` into the gradients.
    ///
    /// # Panics
    /// Before a forward.
    pub(super) fn backward(&mut self, datt: &[f32], dx: &mut [f32], dvalues: &mut [f32]) {
        let c = self
            .cache
            .take()
            .expect("RobotHumanAttention::backward before forward");
        let n = self.n;
        let rows = c.alpha.len() / n;
        let (h, at) = (datt.len() / rows.max(1), c.q.len() / rows.max(1));
        let counts = |e: usize| c.mask.as_ref().is_none_or(|m| m[e]);
        let mut dalpha = vec![0.0f32; rows * n];
        for row in 0..rows {
            let da = &datt[row * h..(row + 1) * h];
            for j in 0..n {
                let e = row * n + j;
                if !counts(e) {
                    continue;
                }
                let (vj, dvj) = (
                    &c.values[e * h..(e + 1) * h],
                    &mut dvalues[e * h..(e + 1) * h],
                );
                let w = c.alpha[e];
                let mut d = 0.0f32;
                for ((&g, &v), o) in da.iter().zip(vj).zip(dvj.iter_mut()) {
                    d += g * v;
                    *o += w * g;
                }
                dalpha[e] = d;
            }
        }
        let dsc = self.softmax.backward(&dalpha);
        let (mut dq, mut dk) = (vec![0.0f32; rows * at], vec![0.0f32; rows * n * at]);
        for row in 0..rows {
            let (qr, dqr) = (
                &c.q[row * at..(row + 1) * at],
                &mut dq[row * at..(row + 1) * at],
            );
            for j in 0..n {
                let e = row * n + j;
                if !counts(e) {
                    continue;
                }
                let g = dsc[e] * self.temp;
                let (kj, dkj) = (&c.k[e * at..(e + 1) * at], &mut dk[e * at..(e + 1) * at]);
                for a in 0..at {
                    dqr[a] += g * kj[a];
                    dkj[a] = g * qr[a];
                }
            }
        }
        add_into(dx, &self.query.backward(&dq));
        add_into(dvalues, &self.key.backward(&dk));
        self.cache = Some(c);
    }
}

impl Params for RobotHumanAttention {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        let mut ps = self.query.params_and_grads();
        ps.extend(self.key.params_and_grads());
        ps
    }
    fn zero_grad(&mut self) {
        self.query.zero_grad();
        self.key.zero_grad();
    }
}

/// CrowdNav++'s and HEIGHT's human–human self-attention over each row's N slots: the
/// slots' embeddings `e_j` through `q_linear`, `k_linear`, `v_linear`, PyTorch's
/// `nn.MultiheadAttention` ([`MultiHeadAttention::forward_qkv`]: its own q, k, v and out
/// projections; every slot a query, the undetected slots masked as keys), then
/// `S_j = ReLU(W_s z_j + b_s)`.
pub(super) struct HumanSelfAttention {
    /// Slots N per row.
    n: usize,
    q_linear: Linear,
    k_linear: Linear,
    v_linear: Linear,
    attention: MultiHeadAttention,
    out: Linear,
    out_relu: Relu,
}

impl HumanSelfAttention {
    /// `q_linear`, `k_linear`, `v_linear` (`width → width`), the attention (`width`,
    /// `heads` heads: q, k, v, out projections) and `Linear(width, out)`, drawn from `rng`
    /// in that order (PyTorch's default), over `n` slots.
    pub(super) fn from_rng(
        width: usize,
        heads: usize,
        out: usize,
        n: usize,
        rng: &mut ChaCha8Rng,
    ) -> HumanSelfAttention {
        HumanSelfAttention {
            n,
            q_linear: Linear::from_rng(width, width, rng),
            k_linear: Linear::from_rng(width, width, rng),
            v_linear: Linear::from_rng(width, width, rng),
            attention: MultiHeadAttention::from_rng(width, width, width, heads, rng),
            out: Linear::from_rng(width, out, rng),
            out_relu: Relu::new(out),
        }
    }

    /// `S` `[rows·N, out]` from the embeddings `e` `[rows·N, width]` and which slots are
    /// detected, `mask` `[rows·N]`.
    pub(super) fn forward(&mut self, e: &[f32], mask: &[bool], rows: usize) -> Vec<f32> {
        let (n, hr) = (self.n, rows * self.n);
        let q = self.q_linear.forward(e, hr);
        let k = self.k_linear.forward(e, hr);
        let v = self.v_linear.forward(e, hr);
        let z = self.attention.forward_qkv(&q, (&k, &v), mask, (rows, n, n));
        let s = self.out.forward(&z, hr);
        self.out_relu.forward(&s, hr)
    }

    /// Backward through the last forward given `∂L/∂S`: `∂L/∂e`.
    pub(super) fn backward(&mut self, ds: &[f32]) -> Vec<f32> {
        let dz = self.out_relu.backward(ds);
        let dz = self.out.backward(&dz);
        let (dq, dk, dv) = self.attention.backward_qkv(&dz);
        let mut de = self.q_linear.backward(&dq);
        add_into(&mut de, &self.k_linear.backward(&dk));
        add_into(&mut de, &self.v_linear.backward(&dv));
        de
    }
}

impl Params for HumanSelfAttention {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        let mut ps = self.q_linear.params_and_grads();
        ps.extend(self.k_linear.params_and_grads());
        ps.extend(self.v_linear.params_and_grads());
        ps.extend(self.attention.params_and_grads());
        ps.extend(self.out.params_and_grads());
        ps
    }
    fn zero_grad(&mut self) {
        self.q_linear.zero_grad();
        self.k_linear.zero_grad();
        self.v_linear.zero_grad();
        self.attention.zero_grad();
        self.out.zero_grad();
    }
}

/// The initialisation stream `ChaCha8Rng::seed_from_u64(seed)` of network `net` (its
/// type's name) once its config's check `valid` (`validate("")`) passed and `head_dim > 0`.
///
/// # Panics
/// If `valid` is `Err` (`"{net}::new: {e}"`) or `head_dim == 0`.
pub(super) fn init_rng(
    net: &str,
    valid: Result<(), String>,
    head_dim: usize,
    seed: u64,
) -> ChaCha8Rng {
    if let Err(e) = valid {
        panic!("{net}::new: {e}");
    }
    assert!(head_dim > 0, "{net}::new: head_dim = 0");
    ChaCha8Rng::seed_from_u64(seed)
}

/// `Err` naming the first of `fields` (after `prefix`) that is 0: a config's sizes must
/// all be at least 1.
pub(super) fn check_positive(prefix: &str, fields: &[(&str, usize)]) -> Result<(), String> {
    match fields.iter().find(|f| f.1 == 0) {
        Some((f, _)) => Err(format!("{prefix}{f} = 0: must be at least 1")),
        None => Ok(()),
    }
}

/// The actor and the critic, two MLPs over one input `x`, tanh after every hidden layer:
/// `head = W_π tanh(… tanh(W₁ x + b₁) …) + b_π` (head_dim values) and
/// `V = W_v tanh(… tanh(W₃ x + b₃) …) + b_v`. PyTorch's default per [`Linear`], the actor's
/// layers drawn first, then the critic's; the actor's last layer then scaled by
/// [`ACTOR_OUT_SCALE`].
pub(super) struct Towers {
    actor: Vec<Box<dyn Layer>>,
    critic: Vec<Box<dyn Layer>>,
}

/// `inp → hidden… → out`, tanh after every hidden layer.
fn tower(inp: usize, hidden: &[usize], out: usize, rng: &mut ChaCha8Rng) -> Vec<Box<dyn Layer>> {
    let mut layers: Vec<Box<dyn Layer>> = Vec::new();
    let mut w = inp;
    for &h in hidden {
        layers.push(Box::new(Linear::from_rng(w, h, rng)));
        layers.push(Box::new(Tanh::new(h)));
        w = h;
    }
    layers.push(Box::new(Linear::from_rng(w, out, rng)));
    layers
}

impl Towers {
    /// Both towers over `inp` inputs with hidden widths `hidden`, the actor giving
    /// `head_dim` values, drawn from `rng` (order in the type's docs).
    pub(super) fn from_rng(
        inp: usize,
        hidden: &[usize],
        head_dim: usize,
        rng: &mut ChaCha8Rng,
    ) -> Towers {
        let mut actor = tower(inp, hidden, head_dim, rng);
        let critic = tower(inp, hidden, 1, rng);
        if let Some(last) = actor.last_mut() {
            for p in last.params_and_grads() {
                p.value.iter_mut().for_each(|v| *v *= ACTOR_OUT_SCALE);
            }
        }
        Towers { actor, critic }
    }

    /// The head's inputs and the value of `rows` rows of `x`.
    pub(super) fn forward(&mut self, x: &[f32], rows: usize) -> NetOut {
        NetOut {
            head: forward_all(&mut self.actor, x, rows),
            value: forward_all(&mut self.critic, x, rows),
        }
    }

    /// Backward through the last forward: `∂L/∂x` (the actor's plus the critic's).
    pub(super) fn backward(&mut self, d_head: &[f32], d_value: &[f32]) -> Vec<f32> {
        let mut dx = backward_all(&mut self.actor, d_head);
        add_into(&mut dx, &backward_all(&mut self.critic, d_value));
        dx
    }
}

impl Params for Towers {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        let mut ps = Vec::new();
        for l in self.actor.iter_mut().chain(self.critic.iter_mut()) {
            ps.extend(l.params_and_grads());
        }
        ps
    }
    fn zero_grad(&mut self) {
        for l in self.actor.iter_mut().chain(self.critic.iter_mut()) {
            l.zero_grad();
        }
    }
}

/// Panics unless `obs` holds `steps·batch` rows of `obs_dim`, `state` `batch` rows of
/// `state_dim` and `starts` is empty or one per row (`net` names the network).
pub(super) fn check_batch(
    net: &str,
    (obs, obs_dim): (&[f32], usize),
    (state, state_dim): (&[f32], usize),
    starts: &[bool],
    (steps, batch): (usize, usize),
) {
    let rows = steps * batch;
    assert_eq!(obs.len(), rows * obs_dim, "{net}: obs length");
    assert_eq!(state.len(), batch * state_dim, "{net}: state length");
    assert!(
        starts.is_empty() || starts.len() == rows,
        "{net}: starts length"
    );
}

/// Rows `[a | b]` of widths `wa`, `wb`.
pub(super) fn concat_rows(a: &[f32], wa: usize, b: &[f32], wb: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    for (ra, rb) in a.chunks(wa).zip(b.chunks(wb)) {
        out.extend_from_slice(ra);
        out.extend_from_slice(rb);
    }
    out
}

/// Splits rows of width `wa + wb` into `(a, b)`.
pub(super) fn split_rows(x: &[f32], wa: usize, wb: usize) -> (Vec<f32>, Vec<f32>) {
    let rows = x.len() / (wa + wb);
    let (mut a, mut b) = (Vec::with_capacity(rows * wa), Vec::with_capacity(rows * wb));
    for r in x.chunks(wa + wb) {
        a.extend_from_slice(&r[..wa]);
        b.extend_from_slice(&r[wa..]);
    }
    (a, b)
}

/// Zeroes sequence `i`'s block of width `w` in `h` (`[batch, w]`) where `starts[i]`.
fn reset(h: &mut [f32], starts: Option<&[bool]>, w: usize) {
    if let Some(s) = starts {
        for (row, &st) in h.chunks_mut(w).zip(s) {
            if st {
                row.fill(0.0);
            }
        }
    }
}

/// `starts` of step `t` (`None`: no episode begins in the batch).
fn starts_at(starts: &[bool], t: usize, batch: usize) -> Option<&[bool]> {
    (!starts.is_empty()).then(|| &starts[t * batch..(t + 1) * batch])
}

/// One GRU unrolled over `steps` steps of `rows_per_step` rows (`x` step-major), its
/// state `h` (`[rows_per_step, H]`, updated) zeroed per sequence where `starts` says
/// (`group` rows per sequence); returns every step's output, step-major, and the caches.
pub(super) fn unroll(
    gru: &mut GruCell,
    x: &[f32],
    h: &mut Vec<f32>,
    (steps, batch, group): (usize, usize, usize),
    starts: &[bool],
) -> (Vec<f32>, Vec<GruCache>) {
    let w = group * gru.hidden();
    gru.forward_seq(x, h, steps, |t, h| reset(h, starts_at(starts, t, batch), w))
}

/// Backward through [`unroll`]: `dy` is `∂L/∂outputs` (step-major); returns `∂L/∂x`.
pub(super) fn unroll_back(
    gru: &mut GruCell,
    caches: &[GruCache],
    dy: &[f32],
    (batch, group): (usize, usize),
    starts: &[bool],
) -> Vec<f32> {
    let w = group * gru.hidden();
    gru.backward_seq(caches, dy, |t, dh| {
        reset(dh, starts_at(starts, t, batch), w)
    })
}
