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

use super::net::{NetOut, PolicyNet};
use super::parts::{
    RobotHumanAttention, Towers, check_batch, check_positive, concat_rows, init_rng,
    params_from_parts, split_rows, unroll, unroll_back,
};
use herd_nn::layers::{GruCache, GruCell, Layer, Linear, Params, Relu};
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
        check_positive(
            prefix,
            &[
                ("humans", self.humans),
                ("edge_embed", self.edge_embed),
                ("edge_hidden", self.edge_hidden),
                ("attention", self.attention),
                ("node_hidden", self.node_hidden),
                ("node_embed", self.node_embed),
                ("head_hidden", self.head_hidden),
            ],
        )?;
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
    /// Query from `h_T`, keys and values the `h_j`.
    attention: RobotHumanAttention,
    node_in: Linear,
    node_embed: Linear,
    node_relu: Relu,
    edge_embed: Linear,
    edge_relu: Relu,
    node_gru: GruCell,
    node_out: Linear,
    towers: Towers,
    cache: Option<Cache>,
}

/// What backward needs beyond the layers' own caches.
struct Cache {
    batch: usize,
    /// `starts` of the forward, `[steps·batch]` (empty: none).
    starts: Vec<bool>,
    temporal: Vec<GruCache>,
    spatial: Vec<GruCache>,
    node: Vec<GruCache>,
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

impl DsRnn {
    /// DS-RNN with sizes `cfg` and `head_dim` head values, initialised from
    /// `ChaCha8Rng::seed_from_u64(seed)` (order in the module docs).
    ///
    /// # Panics
    /// If `cfg` fails [`DsRnnConfig::validate`] or `head_dim == 0`.
    pub fn new(cfg: &DsRnnConfig, head_dim: usize, seed: u64) -> DsRnn {
        let mut rng = init_rng("DsRnn", cfg.validate(""), head_dim, seed);
        let c = cfg;
        let r = &mut rng;
        let temporal_in = Linear::from_rng(TEMPORAL_EDGE, c.edge_embed, r);
        let temporal_gru = GruCell::from_rng(c.edge_embed, c.edge_hidden, r);
        let spatial_in = Linear::from_rng(SPATIAL_EDGE, c.edge_embed, r);
        let spatial_gru = GruCell::from_rng(c.edge_embed, c.edge_hidden, r);
        let (eh, at) = (c.edge_hidden, c.attention);
        let attention = RobotHumanAttention::from_rng(eh, eh, at, c.humans, r);
        let node_in = Linear::from_rng(ROBOT_NODE, NODE_BOTTLENECK, r);
        let node_embed = Linear::from_rng(NODE_BOTTLENECK, c.node_embed, r);
        let edge_embed = Linear::from_rng(2 * c.edge_hidden, c.node_embed, r);
        let node_gru = GruCell::from_rng(2 * c.node_embed, c.node_hidden, r);
        let node_out = Linear::from_rng(c.node_hidden, c.head_hidden, r);
        let towers = Towers::from_rng(c.head_hidden, &[c.head_hidden; 2], head_dim, r);
        DsRnn {
            cfg: c.clone(),
            head_dim,
            temporal_in,
            temporal_relu: Relu::new(c.edge_embed),
            temporal_gru,
            spatial_in,
            spatial_relu: Relu::new(c.edge_embed),
            spatial_gru,
            attention,
            node_in,
            node_embed,
            node_relu: Relu::new(c.node_embed),
            edge_embed,
            edge_relu: Relu::new(c.node_embed),
            node_gru,
            node_out,
            towers,
            cache: None,
        }
    }

    /// The sizes.
    pub fn config(&self) -> &DsRnnConfig {
        &self.cfg
    }

    /// Every layer with parameters, in the initialisation order.
    fn params_mut(&mut self) -> Vec<&mut dyn Params> {
        vec![
            &mut self.temporal_in,
            &mut self.temporal_gru,
            &mut self.spatial_in,
            &mut self.spatial_gru,
            &mut self.attention,
            &mut self.node_in,
            &mut self.node_embed,
            &mut self.edge_embed,
            &mut self.node_gru,
            &mut self.node_out,
            &mut self.towers,
        ]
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

params_from_parts!(DsRnn);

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
        let od = self.obs_dim();
        check_batch("DsRnn", (obs, od), (state, sd), starts, (steps, batch));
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
        let att = self.attention.forward(&ht, hs, None, rows);
        let g = self.edge_embed.forward(&concat_rows(&ht, h, &att, h), rows);
        let g = self.edge_relu.forward(&g, rows);
        let x = concat_rows(&u, m, &g, m);
        let (hnode, node) = unroll(&mut self.node_gru, &x, &mut h_n, (steps, batch, 1), starts);
        let o = self.node_out.forward(&hnode, rows);
        let out = self.towers.forward(&o, rows);
        scatter(state, sd, 0, h, &h_t);
        scatter(state, sd, h, n * h, &h_s);
        scatter(state, sd, h + n * h, hn, &h_n);
        self.cache = Some(Cache {
            batch,
            starts: starts.to_vec(),
            temporal,
            spatial,
            node,
        });
        out
    }
    fn attention(&self) -> &[f32] {
        self.attention.weights()
    }
    fn backward(&mut self, d_head: &[f32], d_value: &[f32]) {
        let c = self.cache.take().expect("DsRnn::backward before forward");
        let (n, h, m) = (self.cfg.humans, self.cfg.edge_hidden, self.cfg.node_embed);
        let (batch, starts) = (c.batch, &c.starts[..]);
        let d_o = self.towers.backward(d_head, d_value);
        let dhnode = self.node_out.backward(&d_o);
        let dx = unroll_back(&mut self.node_gru, &c.node, &dhnode, (batch, 1), starts);
        let (du, dg) = split_rows(&dx, m, m);
        let du = self.node_relu.backward(&du);
        let du = self.node_embed.backward(&du);
        self.node_in.backward(&du);
        let dg = self.edge_relu.backward(&dg);
        let (mut dht, datt) = split_rows(&self.edge_embed.backward(&dg), h, h);
        let mut dhs = vec![0.0f32; self.attention.values_len()];
        self.attention.backward(&datt, &mut dht, &mut dhs);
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
