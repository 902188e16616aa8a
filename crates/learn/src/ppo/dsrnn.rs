//! DS-RNN's actor-critic (Liu et al., ICRA 2021; PROTOCOLS.md "DS-RNN"), a recurrent
//! [`PolicyNet`] built from [`herd_nn::layers`]: a spatio-temporal graph of the robot
//! (node), its own motion (temporal edge) and each human slot (spatial edges), with
//! attention over the spatial edges.
//!
//! Per row (sequence `i` at step `t`), from the observation [`dsrnn_features`]
//! `[robot_node (7) | temporal_edge (2) | spatial_edges (N × 2)]`, hidden states carried
//! from the row before (zero where `starts` marks a new episode):
//!
//! ```text
//! h_T ← GRU_T(ReLU(W_T [vx, vy] + b_T), h_T)              temporal edge  (edge_hidden)
//! h_j ← GRU_S(ReLU(W_S (p_j − p_r) + b_S), h_j)           spatial edge j (edge_hidden),
//!                                                         W_S, GRU_S shared over j
//! q = W_q h_T + b_q,  k_j = W_k h_j + b_k                  (attention)
//! s_j = (q · k_j) · N / √attention,  α = softmax_j(s)
//! a = Σ_j α_j h_j                                          (edge_hidden)
//! u = ReLU(W_u (W_ν robot_node + b_ν) + b_u)               node: Linear(7, 3) → Linear(3, node_embed)
//! g = ReLU(W_g [h_T, a] + b_g)                             (node_embed)
//! h_N ← GRU_N([u, g], h_N)                                 (node_hidden)
//! o = W_o h_N + b_o                                        (head_hidden, no activation)
//! head = W_π tanh(W₂ tanh(W₁ o + b₁) + b₂) + b_π           actor (head_dim)
//! V    = W_v tanh(W₄ tanh(W₃ o + b₃) + b₄) + b_v           critic
//! ```
//!
//! The head's inputs are a Gaussian's mean (or logits); the learned log-std lives in the
//! head, not here.
//!
//! # State
//!
//! `state_dim = edge_hidden·(1 + N) + node_hidden` per sequence, laid out
//! `[h_T | h_1 … h_N | h_N(node)]`. Backward runs through time within the batch; the state
//! before its first step is a constant, and a `starts` row cuts the gradient to the rows
//! before it.
//!
//! # Cost
//!
//! Every non-recurrent layer runs once over all `steps·batch` rows (the spatial edges'
//! input layer over `steps·batch·N` rows; attention, the node's input and edge layers, the
//! output layer and both towers likewise); only the three GRUs step through time, one
//! [`GruCache`] per GRU and step.
//!
//! # Initialisation
//!
//! PyTorch's default for every layer ([`Linear::from_rng`], [`GruCell::from_rng`]), all
//! drawn from `ChaCha8Rng::seed_from_u64(seed)` in this order: temporal input Linear,
//! temporal GRU, spatial input Linear, spatial GRU, query, key, node Linear(7, 3), node
//! Linear(3, node_embed), edge Linear, node GRU, output Linear, the actor's three Linears,
//! the critic's three; then the actor's last layer scaled by [`ACTOR_OUT_SCALE`].

use super::net::{ACTOR_OUT_SCALE, NetOut, PolicyNet};
use herd_nn::layers::{
    GruCache, GruCell, Layer, Linear, ParamGrad, Params, Relu, Softmax, Tanh, backward_all,
    forward_all,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Values of `robot_node`: `px, py, r, gx, gy, v_pref, θ`.
pub const ROBOT_NODE: usize = 7;
/// Values of the temporal edge: `vx, vy`.
pub const TEMPORAL_EDGE: usize = 2;
/// Values of one spatial edge: `p_h − p_r`.
pub const SPATIAL_EDGE: usize = 2;
/// The relative position of an absent human slot (CrowdNav++'s padding value, m).
pub const ABSENT: f32 = 15.0;
/// Width of DS-RNN's node bottleneck, `Linear(7, 3)`.
pub const NODE_BOTTLENECK: usize = 3;

/// DS-RNN's sizes. Defaults are DS-RNN's (PROTOCOLS.md).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DsRnnConfig {
    /// Spatial edges N (human slots of the observation); 5: DS-RNN's world.
    pub humans: usize,
    /// Width of each edge's input embedding, `Linear(2, edge_embed)`; 64: DS-RNN's.
    pub edge_embed: usize,
    /// Hidden units of the temporal and of each spatial edge GRU; 256: DS-RNN's.
    pub edge_hidden: usize,
    /// Width of the attention's query and keys; 64: DS-RNN's (`attention_size`).
    pub attention: usize,
    /// Hidden units of the node GRU; 128: DS-RNN's (`human_node_rnn_size`).
    pub node_hidden: usize,
    /// Width of the node's and of the edges' embeddings (the node GRU's input is twice
    /// it); 64: DS-RNN's (`human_node_embedding_size`).
    pub node_embed: usize,
    /// Width of the node's output layer and of the actor's and critic's hidden layers;
    /// 256: DS-RNN's (`human_node_output_size`, `hidden_size`).
    pub head_hidden: usize,
}

impl Default for DsRnnConfig {
    fn default() -> Self {
        DsRnnConfig {
            humans: 5,
            edge_embed: 64,
            edge_hidden: 256,
            attention: 64,
            node_hidden: 128,
            node_embed: 64,
            head_hidden: 256,
        }
    }
}

impl DsRnnConfig {
    /// Checks every field; `Err` names the field (after `prefix`, e.g. `"ppo.net."`), its
    /// value and what is allowed.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        for (f, v) in [
            ("humans", self.humans),
            ("edge_embed", self.edge_embed),
            ("edge_hidden", self.edge_hidden),
            ("attention", self.attention),
            ("node_hidden", self.node_hidden),
            ("node_embed", self.node_embed),
            ("head_hidden", self.head_hidden),
        ] {
            if v == 0 {
                return Err(format!("{prefix}{f} = 0: must be at least 1"));
            }
        }
        Ok(())
    }

    /// Recurrent state per sequence.
    pub fn state_dim(&self) -> usize {
        self.edge_hidden * (1 + self.humans) + self.node_hidden
    }
}

/// Values per observation row for `humans` slots: `9 + 2·humans`.
pub fn dsrnn_obs_dim(humans: usize) -> usize {
    ROBOT_NODE + TEMPORAL_EDGE + SPATIAL_EDGE * humans
}

/// One world's DS-RNN observation from its joint observation: the robot's 9 joint values
/// `px, py, vx, vy, r, gx, gy, v_pref, θ` (`robot`), each human slot's 5 `px, py, vx, vy, r`
/// (`humans`) → `[px, py, r, gx, gy, v_pref, θ | vx, vy | (p_h − p_r) per slot]`, world
/// frame, no normalisation; a slot that `mask` marks absent gets `ABSENT` (15 m) for both
/// coordinates. Differences in f64, then rounded to f32. `out` holds
/// [`dsrnn_obs_dim`]`(slots)` values.
pub fn dsrnn_features(robot: &[f64], humans: &[f64], mask: Option<&[bool]>, out: &mut [f32]) {
    let (px, py) = (robot[0], robot[1]);
    let node = [
        px, py, robot[4], robot[5], robot[6], robot[7], robot[8], robot[2], robot[3],
    ];
    for (o, v) in out.iter_mut().zip(node) {
        *o = v as f32;
    }
    let slots = humans.len() / 5;
    for k in 0..slots {
        let o = &mut out[ROBOT_NODE + TEMPORAL_EDGE + k * SPATIAL_EDGE..][..SPATIAL_EDGE];
        if mask.is_some_and(|m| !m[k]) {
            o.fill(ABSENT);
            continue;
        }
        o[0] = (humans[k * 5] - px) as f32;
        o[1] = (humans[k * 5 + 1] - py) as f32;
    }
}

/// DS-RNN's actor-critic (see the module docs).
pub struct DsRnn {
    cfg: DsRnnConfig,
    head_dim: usize,
    temporal_in: Linear,
    temporal_relu: Relu,
    temporal_gru: GruCell,
    spatial_in: Linear,
    spatial_relu: Relu,
    spatial_gru: GruCell,
    query: Linear,
    key: Linear,
    softmax: Softmax,
    node_in: Linear,
    node_embed: Linear,
    node_relu: Relu,
    edge_embed: Linear,
    edge_relu: Relu,
    node_gru: GruCell,
    node_out: Linear,
    actor: Vec<Box<dyn Layer>>,
    critic: Vec<Box<dyn Layer>>,
    cache: Option<Cache>,
}

/// What backward needs beyond the layers' own caches.
struct Cache {
    steps: usize,
    batch: usize,
    /// `starts` of the forward, `[steps·batch]` (empty: none).
    starts: Vec<bool>,
    temporal: Vec<GruCache>,
    spatial: Vec<GruCache>,
    node: Vec<GruCache>,
    /// Spatial hidden states after each row, `[steps·batch·N, edge_hidden]`.
    hs: Vec<f32>,
    /// Queries `[steps·batch, attention]` and keys `[steps·batch·N, attention]`.
    q: Vec<f32>,
    k: Vec<f32>,
    /// Attention weights `[steps·batch, N]`.
    alpha: Vec<f32>,
}

fn tower(width: usize, out: usize, rng: &mut ChaCha8Rng) -> Vec<Box<dyn Layer>> {
    vec![
        Box::new(Linear::from_rng(width, width, rng)),
        Box::new(Tanh::new(width)),
        Box::new(Linear::from_rng(width, width, rng)),
        Box::new(Tanh::new(width)),
        Box::new(Linear::from_rng(width, out, rng)),
    ]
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

/// Columns `off..off + w` of every row of `state` (`[batch, sd]`).
fn gather(state: &[f32], sd: usize, off: usize, w: usize) -> Vec<f32> {
    state
        .chunks(sd)
        .flat_map(|r| r[off..off + w].iter().copied())
        .collect()
}

/// Writes `h` (`[batch, w]`) into columns `off..off + w` of `state`.
fn scatter(state: &mut [f32], sd: usize, off: usize, w: usize, h: &[f32]) {
    for (r, v) in state.chunks_mut(sd).zip(h.chunks(w)) {
        r[off..off + w].copy_from_slice(v);
    }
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

impl DsRnn {
    /// DS-RNN with sizes `cfg` and `head_dim` head values, initialised from
    /// `ChaCha8Rng::seed_from_u64(seed)` (order in the module docs).
    ///
    /// # Panics
    /// If `cfg` fails [`DsRnnConfig::validate`] or `head_dim == 0`.
    pub fn new(cfg: &DsRnnConfig, head_dim: usize, seed: u64) -> DsRnn {
        if let Err(e) = cfg.validate("") {
            panic!("DsRnn::new: {e}");
        }
        assert!(head_dim > 0, "DsRnn::new: head_dim = 0");
        let c = cfg;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let r = &mut rng;
        let temporal_in = Linear::from_rng(TEMPORAL_EDGE, c.edge_embed, r);
        let temporal_gru = GruCell::from_rng(c.edge_embed, c.edge_hidden, r);
        let spatial_in = Linear::from_rng(SPATIAL_EDGE, c.edge_embed, r);
        let spatial_gru = GruCell::from_rng(c.edge_embed, c.edge_hidden, r);
        let query = Linear::from_rng(c.edge_hidden, c.attention, r);
        let key = Linear::from_rng(c.edge_hidden, c.attention, r);
        let node_in = Linear::from_rng(ROBOT_NODE, NODE_BOTTLENECK, r);
        let node_embed = Linear::from_rng(NODE_BOTTLENECK, c.node_embed, r);
        let edge_embed = Linear::from_rng(2 * c.edge_hidden, c.node_embed, r);
        let node_gru = GruCell::from_rng(2 * c.node_embed, c.node_hidden, r);
        let node_out = Linear::from_rng(c.node_hidden, c.head_hidden, r);
        let mut actor = tower(c.head_hidden, head_dim, r);
        let critic = tower(c.head_hidden, 1, r);
        if let Some(last) = actor.last_mut() {
            for p in last.params_and_grads() {
                p.value.iter_mut().for_each(|v| *v *= ACTOR_OUT_SCALE);
            }
        }
        DsRnn {
            cfg: c.clone(),
            head_dim,
            temporal_in,
            temporal_relu: Relu::new(c.edge_embed),
            temporal_gru,
            spatial_in,
            spatial_relu: Relu::new(c.edge_embed),
            spatial_gru,
            query,
            key,
            softmax: Softmax::new(c.humans),
            node_in,
            node_embed,
            node_relu: Relu::new(c.node_embed),
            edge_embed,
            edge_relu: Relu::new(c.node_embed),
            node_gru,
            node_out,
            actor,
            critic,
            cache: None,
        }
    }

    /// The sizes.
    pub fn config(&self) -> &DsRnnConfig {
        &self.cfg
    }

    /// The attention's temperature `N / √attention`.
    fn temperature(&self) -> f32 {
        self.cfg.humans as f32 / (self.cfg.attention as f32).sqrt()
    }

    /// Every layer with parameters, in the initialisation order.
    fn params_mut(&mut self) -> Vec<&mut dyn Params> {
        let mut ps: Vec<&mut dyn Params> = vec![
            &mut self.temporal_in,
            &mut self.temporal_gru,
            &mut self.spatial_in,
            &mut self.spatial_gru,
            &mut self.query,
            &mut self.key,
            &mut self.node_in,
            &mut self.node_embed,
            &mut self.edge_embed,
            &mut self.node_gru,
            &mut self.node_out,
        ];
        for l in self.actor.iter_mut().chain(self.critic.iter_mut()) {
            ps.push(l.as_mut());
        }
        ps
    }

    /// Attention over all rows: `(a [rows, H], q, k, α)` from `ht` `[rows, H]` and `hs`
    /// `[rows·N, H]`.
    fn attend(&mut self, ht: &[f32], hs: &[f32], rows: usize) -> [Vec<f32>; 4] {
        let (n, h, at) = (self.cfg.humans, self.cfg.edge_hidden, self.cfg.attention);
        let q = self.query.forward(ht, rows);
        let k = self.key.forward(hs, rows * n);
        let temp = self.temperature();
        let mut s = vec![0.0f32; rows * n];
        for (r, sr) in s.chunks_mut(n).enumerate() {
            let qr = &q[r * at..(r + 1) * at];
            for (j, sj) in sr.iter_mut().enumerate() {
                let kj = &k[(r * n + j) * at..(r * n + j + 1) * at];
                let mut d = 0.0f32;
                for (&a, &b) in qr.iter().zip(kj) {
                    d += a * b;
                }
                *sj = d * temp;
            }
        }
        let alpha = self.softmax.forward(&s, rows);
        let mut att = vec![0.0f32; rows * h];
        for (r, ar) in att.chunks_mut(h).enumerate() {
            for j in 0..n {
                let w = alpha[r * n + j];
                let hj = &hs[(r * n + j) * h..(r * n + j + 1) * h];
                for (o, &v) in ar.iter_mut().zip(hj) {
                    *o += w * v;
                }
            }
        }
        [att, q, k, alpha]
    }

    /// Backward through [`DsRnn::attend`]: adds `∂L/∂h_T` into `dht` and `∂L/∂h_j` into
    /// `dhs` given `∂L/∂a` `datt`.
    fn attend_back(&mut self, c: &Cache, datt: &[f32], dht: &mut [f32], dhs: &mut [f32]) {
        let (n, h, at) = (self.cfg.humans, self.cfg.edge_hidden, self.cfg.attention);
        let rows = c.steps * c.batch;
        let mut dalpha = vec![0.0f32; rows * n];
        for r in 0..rows {
            let da = &datt[r * h..(r + 1) * h];
            for j in 0..n {
                let e = r * n + j;
                let (hj, dhj) = (&c.hs[e * h..(e + 1) * h], &mut dhs[e * h..(e + 1) * h]);
                let w = c.alpha[e];
                let mut d = 0.0f32;
                for ((&g, &v), o) in da.iter().zip(hj).zip(dhj.iter_mut()) {
                    d += g * v;
                    *o += w * g;
                }
                dalpha[e] = d;
            }
        }
        let ds = self.softmax.backward(&dalpha);
        let temp = self.temperature();
        let (mut dq, mut dk) = (vec![0.0f32; rows * at], vec![0.0f32; rows * n * at]);
        for r in 0..rows {
            let (qr, dqr) = (&c.q[r * at..(r + 1) * at], &mut dq[r * at..(r + 1) * at]);
            for j in 0..n {
                let e = r * n + j;
                let g = ds[e] * temp;
                let (kj, dkj) = (&c.k[e * at..(e + 1) * at], &mut dk[e * at..(e + 1) * at]);
                for a in 0..at {
                    dqr[a] += g * kj[a];
                    dkj[a] = g * qr[a];
                }
            }
        }
        for (o, v) in dht.iter_mut().zip(self.query.backward(&dq)) {
            *o += v;
        }
        for (o, v) in dhs.iter_mut().zip(self.key.backward(&dk)) {
            *o += v;
        }
    }

    /// The per-row inputs of the three branches: `(robot_node, temporal, spatial)`.
    fn split_obs(&self, obs: &[f32]) -> [Vec<f32>; 3] {
        let n = self.cfg.humans;
        let rows = obs.len() / self.obs_dim();
        let mut node = Vec::with_capacity(rows * ROBOT_NODE);
        let mut temporal = Vec::with_capacity(rows * TEMPORAL_EDGE);
        let mut spatial = Vec::with_capacity(rows * n * SPATIAL_EDGE);
        for r in obs.chunks(self.obs_dim()) {
            node.extend_from_slice(&r[..ROBOT_NODE]);
            temporal.extend_from_slice(&r[ROBOT_NODE..ROBOT_NODE + TEMPORAL_EDGE]);
            spatial.extend_from_slice(&r[ROBOT_NODE + TEMPORAL_EDGE..]);
        }
        [node, temporal, spatial]
    }
}

impl Params for DsRnn {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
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

impl PolicyNet for DsRnn {
    fn obs_dim(&self) -> usize {
        dsrnn_obs_dim(self.cfg.humans)
    }
    fn head_dim(&self) -> usize {
        self.head_dim
    }
    fn state_dim(&self) -> usize {
        self.cfg.state_dim()
    }
    fn forward(
        &mut self,
        obs: &[f32],
        steps: usize,
        batch: usize,
        state: &mut [f32],
        starts: &[bool],
    ) -> NetOut {
        let (n, h, hn, m) = (
            self.cfg.humans,
            self.cfg.edge_hidden,
            self.cfg.node_hidden,
            self.cfg.node_embed,
        );
        let (rows, sd) = (steps * batch, self.state_dim());
        assert_eq!(obs.len(), rows * self.obs_dim(), "DsRnn: obs length");
        assert_eq!(state.len(), batch * sd, "DsRnn: state length");
        assert!(
            starts.is_empty() || starts.len() == rows,
            "DsRnn: starts length"
        );
        let [node, temporal, spatial] = self.split_obs(obs);
        let xt = self.temporal_in.forward(&temporal, rows);
        let xt = self.temporal_relu.forward(&xt, rows);
        let xs = self.spatial_in.forward(&spatial, rows * n);
        let xs = self.spatial_relu.forward(&xs, rows * n);
        let u = self.node_in.forward(&node, rows);
        let u = self.node_embed.forward(&u, rows);
        let u = self.node_relu.forward(&u, rows);
        let mut h_t = gather(state, sd, 0, h);
        let mut h_s = gather(state, sd, h, n * h);
        let mut h_n = gather(state, sd, h + n * h, hn);
        let (ht, temporal) = unroll(
            &mut self.temporal_gru,
            &xt,
            &mut h_t,
            (steps, batch, 1),
            starts,
        );
        let (hs, spatial) = unroll(
            &mut self.spatial_gru,
            &xs,
            &mut h_s,
            (steps, batch, n),
            starts,
        );
        let [att, q, k, alpha] = self.attend(&ht, &hs, rows);
        let g = self.edge_embed.forward(&concat_rows(&ht, h, &att, h), rows);
        let g = self.edge_relu.forward(&g, rows);
        let x = concat_rows(&u, m, &g, m);
        let (hnode, node) = unroll(&mut self.node_gru, &x, &mut h_n, (steps, batch, 1), starts);
        let o = self.node_out.forward(&hnode, rows);
        let head = forward_all(&mut self.actor, &o, rows);
        let value = forward_all(&mut self.critic, &o, rows);
        scatter(state, sd, 0, h, &h_t);
        scatter(state, sd, h, n * h, &h_s);
        scatter(state, sd, h + n * h, hn, &h_n);
        self.cache = Some(Cache {
            steps,
            batch,
            starts: starts.to_vec(),
            temporal,
            spatial,
            node,
            hs,
            q,
            k,
            alpha,
        });
        NetOut { head, value }
    }
    fn backward(&mut self, d_head: &[f32], d_value: &[f32]) {
        let c = self.cache.take().expect("DsRnn::backward before forward");
        let (n, h, m) = (self.cfg.humans, self.cfg.edge_hidden, self.cfg.node_embed);
        let (batch, starts) = (c.batch, &c.starts[..]);
        let mut d_o = backward_all(&mut self.actor, d_head);
        for (a, b) in d_o.iter_mut().zip(backward_all(&mut self.critic, d_value)) {
            *a += b;
        }
        let dhnode = self.node_out.backward(&d_o);
        let dx = unroll_back(&mut self.node_gru, &c.node, &dhnode, (batch, 1), starts);
        let (du, dg) = split_rows(&dx, m, m);
        let du = self.node_relu.backward(&du);
        let du = self.node_embed.backward(&du);
        self.node_in.backward(&du);
        let dg = self.edge_relu.backward(&dg);
        let (mut dht, datt) = split_rows(&self.edge_embed.backward(&dg), h, h);
        let mut dhs = vec![0.0f32; c.hs.len()];
        self.attend_back(&c, &datt, &mut dht, &mut dhs);
        let dxs = unroll_back(&mut self.spatial_gru, &c.spatial, &dhs, (batch, n), starts);
        let dxs = self.spatial_relu.backward(&dxs);
        self.spatial_in.backward(&dxs);
        let dxt = unroll_back(
            &mut self.temporal_gru,
            &c.temporal,
            &dht,
            (batch, 1),
            starts,
        );
        let dxt = self.temporal_relu.backward(&dxt);
        self.temporal_in.backward(&dxt);
        self.cache = Some(c);
    }
}
