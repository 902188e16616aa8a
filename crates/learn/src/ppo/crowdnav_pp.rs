//! CrowdNav++'s actor-critic (Liu et al., ICRA 2023, `selfAttn_merge_srnn`; PROTOCOLS.md
//! "CrowdNav++"), a recurrent [`PolicyNet`] built from [`herd_nn::layers`]: the robot's
//! state embedded, the humans' present and predicted positions embedded and mixed by
//! human–human self-attention, robot–human attention over them, and one node GRU.
//!
//! Per row (sequence `i` at step `t`), from the observation [`crowdnav_pp_features`]
//! `[robot_node (7) | temporal_edge (2) | spatial_edges (N × 12) | mask (N)]`, the node
//! state carried from the row before (zero where `starts` marks a new episode):
//!
//! ```text
//! R   = ReLU(W_r [vx, vy, px, py, r, gx, gy, v_pref, θ] + b_r)    robot (robot_embed)
//! e_j = ReLU(W_e2 ReLU(W_e1 s_j + b_e1) + b_e2)                   human j (self_attn)
//! z   = MHA(W_q e + b_q, W_k e + b_k, W_v e + b_v; mask)          8 heads, keys masked
//! S_j = ReLU(W_s z_j + b_s)                                       (human_embed)
//! s_j = ((W_a R + b_a) · (W_c S_j + b_c)) · N / √attention        for detected j only
//! α   = softmax over the detected j (others 0);  A = Σ_j α_j S_j
//! h   ← GRU([ReLU(W_u R + b_u), ReLU(W_g A + b_g)], h)             (node_hidden)
//! o   = W_o h + b_o                                               (head_hidden)
//! head = W_π tanh(W₂ tanh(W₁ o + b₁) + b₂) + b_π                  actor (head_dim)
//! V    = W_v tanh(W₄ tanh(W₃ o + b₃) + b₄) + b_v                  critic
//! ```
//!
//! `MHA` is PyTorch's `nn.MultiheadAttention` ([`MultiHeadAttention::forward_qkv`]: its
//! own q, k, v projections, scaled dot products per head, `out_proj`) fed CrowdNav++'s
//! `q_linear(e)`, `k_linear(e)`, `v_linear(e)` as query, key and value, every slot a
//! query, the undetected slots masked as keys (CrowdNav++'s `key_padding_mask`). The
//! robot's input is `[temporal, node]` in that order, as CrowdNav++ concatenates it.
//!
//! # Where it departs from CrowdNav++
//!
//! * A row with no detected human attends to nothing: `α = 0`, `A = 0` (and its
//!   self-attention gives `out_proj`'s bias), finite, no gradient to the humans.
//!   CrowdNav++ never meets that row: its env reports one detected human (a padded slot
//!   at 15 m) when none is, which its −1e9 masks then attend to.
//! * Masked scores are −∞ rather than −1e9 (the same weights, 0, whenever one human is
//!   detected).
//! * Every layer is initialised as PyTorch's `nn.Linear` / `nn.GRUCell` default, as
//!   DS-RNN's network here (CrowdNav++ initialises the robot, spatial and tower layers
//!   orthogonally with gain √2 and PyTorch's attention with Xavier).
//!
//! # State
//!
//! `state_dim = node_hidden` per sequence: only the node GRU is recurrent (CrowdNav++'s
//! edge-RNN state is a zero placeholder it never reads). Backward runs through time within
//! the batch; the state before its first step is a constant, and a `starts` row cuts the
//! gradient to the rows before it.
//!
//! # Cost
//!
//! Everything before the GRU runs once over all `steps·batch` rows (the humans' layers
//! over `steps·batch·N` rows, the self-attention over `steps·batch` sets of N slots),
//! everything after it too; only the node GRU steps through time, one [`GruCache`] per
//! step.
//!
//! # Initialisation
//!
//! PyTorch's default for every layer ([`Linear::from_rng`], [`MultiHeadAttention::from_rng`],
//! [`GruCell::from_rng`]), all drawn from `ChaCha8Rng::seed_from_u64(seed)` in this order:
//! robot Linear, the humans' two embedding Linears, `q_linear`, `k_linear`, `v_linear`,
//! the attention (q, k, v, out projections), the spatial Linear, the robot–human query
//! and key, the node's robot and attended embeddings, the node GRU, the output Linear, the
//! actor's three Linears, the critic's three; then the actor's last layer scaled by
//! [`ACTOR_OUT_SCALE`].

use super::dsrnn::{ABSENT, ROBOT_NODE, TEMPORAL_EDGE};
use super::envs::Joint;
use super::net::{NetOut, PolicyNet};
use super::parts::{
    HumanSelfAttention, RobotHumanAttention, Towers, check_batch, check_positive, concat_rows,
    init_rng, params_from_parts, split_rows, unroll, unroll_back,
};
use herd_nn::layers::{GruCache, GruCell, Layer, Linear, Params, Relu};
use serde::{Deserialize, Serialize};

/// Predicted positions per human beyond the present one (CrowdNav++'s `predict_steps`).
pub const PREDICTED_STEPS: usize = 5;
/// Values of one human's spatial edge: `p_h − p_r` now and at each predicted step, x then y.
pub const HUMAN_EDGE: usize = 2 * (1 + PREDICTED_STEPS);
/// The prediction's step (s) in [`crowdnav_pp_features`]: CrowdNav++'s world's `dt`. A
/// [`super::FeatureFn`] sees one world's [`Joint`], which does not carry the world's time
/// step, so the features use this constant; a world of another `dt` gets CrowdNav++'s
/// 0.25 s horizon spacing unless it calls [`crowdnav_pp_features_dt`].
pub const PREDICTION_DT: f64 = 0.25;

/// CrowdNav++'s sizes. Defaults are CrowdNav++'s (`selfAttn_merge_srnn`, PROTOCOLS.md).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrowdnavPpConfig {
    /// Human slots N of the observation (and the attention's temperature N/√attention);
    /// 20: CrowdNav++'s world.
    pub humans: usize,
    /// Width of the robot's embedding `Linear(9, robot_embed)`; 256: CrowdNav++'s
    /// `robot_linear`.
    pub robot_embed: usize,
    /// Width of the humans' first embedding layer `Linear(12, ·)`; 128: CrowdNav++'s
    /// `embedding_layer`.
    pub human_embed_hidden: usize,
    /// Width of the human–human self-attention (embeddings, q/k/v, heads together); 512:
    /// CrowdNav++'s `attn_size`.
    pub self_attn: usize,
    /// Heads of the self-attention (`self_attn` must split into them); 8: CrowdNav++'s.
    pub heads: usize,
    /// Width of each human's output `Linear(self_attn, ·)`, what the robot attends over;
    /// 256: CrowdNav++'s `spatial_linear` (`human_human_edge_rnn_size`).
    pub human_embed: usize,
    /// Width of the robot–human attention's query and keys; 64: CrowdNav++'s
    /// `attention_size`.
    pub attention: usize,
    /// Width of the node's robot and attended embeddings (the GRU's input is twice it);
    /// 64: CrowdNav++'s `human_node_embedding_size`.
    pub node_embed: usize,
    /// Hidden units of the node GRU; 128: CrowdNav++'s `human_node_rnn_size`.
    pub node_hidden: usize,
    /// Width of the node's output layer and of the actor's and critic's hidden layers;
    /// 256: CrowdNav++'s `human_node_output_size`.
    pub head_hidden: usize,
}

impl Default for CrowdnavPpConfig {
    fn default() -> Self {
        CrowdnavPpConfig {
            humans: 20,
            robot_embed: 256,
            human_embed_hidden: 128,
            self_attn: 512,
            heads: 8,
            human_embed: 256,
            attention: 64,
            node_embed: 64,
            node_hidden: 128,
            head_hidden: 256,
        }
    }
}

impl CrowdnavPpConfig {
    /// Checks every field; `Err` names the field (after `prefix`, e.g. `"ppo.net."`), its
    /// value and what is allowed.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        check_positive(
            prefix,
            &[
                ("humans", self.humans),
                ("robot_embed", self.robot_embed),
                ("human_embed_hidden", self.human_embed_hidden),
                ("self_attn", self.self_attn),
                ("heads", self.heads),
                ("human_embed", self.human_embed),
                ("attention", self.attention),
                ("node_embed", self.node_embed),
                ("node_hidden", self.node_hidden),
                ("head_hidden", self.head_hidden),
            ],
        )?;
        if !self.self_attn.is_multiple_of(self.heads) {
            return Err(format!(
                "{prefix}self_attn = {}: must be a multiple of {prefix}heads = {}",
                self.self_attn, self.heads
            ));
        }
        Ok(())
    }

    /// Recurrent state per sequence (the node GRU's).
    pub fn state_dim(&self) -> usize {
        self.node_hidden
    }
}

/// Values per observation row for `humans` slots: `9 + 13·humans`.
pub fn crowdnav_pp_obs_dim(humans: usize) -> usize {
    ROBOT_NODE + TEMPORAL_EDGE + humans * (HUMAN_EDGE + 1)
}

/// [`crowdnav_pp_features_dt`] with [`PREDICTION_DT`] (a [`super::FeatureFn`]).
pub fn crowdnav_pp_features(j: &Joint<'_>, out: &mut [f32]) {
    crowdnav_pp_features_dt(j, PREDICTION_DT, out);
}

/// One world's CrowdNav++ observation from its joint observation, world frame, no
/// normalisation, `out` of [`crowdnav_pp_obs_dim`]`(slots)` values:
///
/// * `robot_node` `[px, py, r, gx, gy, v_pref, θ]`, `temporal_edge` `[vx, vy]`;
/// * `spatial_edges`, N rows of [`HUMAN_EDGE`]: for each detected human (`j.mask`, None:
///   every slot) `p_h + k·dt·v_h − p_r` for k = 0..=5 (x, y each; constant-velocity
///   prediction), the rows sorted by present distance `|p_h − p_r|`, nearest first (ties
///   in slot order); then the undetected and absent slots, every value `ABSENT` (15 m);
/// * `mask`, N values: 1 for the rows holding a detected human (the first ones), 0 after
///   (CrowdNav++'s `detected_human_num` as the network's key mask).
///
/// Arithmetic in f64, then rounded to f32.
pub fn crowdnav_pp_features_dt(j: &Joint<'_>, dt: f64, out: &mut [f32]) {
    let (robot, humans) = (j.robot, j.humans);
    let (px, py) = (robot[0], robot[1]);
    let node = [
        px, py, robot[4], robot[5], robot[6], robot[7], robot[8], robot[2], robot[3],
    ];
    for (o, v) in out.iter_mut().zip(node) {
        *o = v as f32;
    }
    let slots = humans.len() / 5;
    let mut seen: Vec<(f64, usize)> = (0..slots)
        .filter(|&k| j.mask.is_none_or(|m| m[k]))
        .map(|k| {
            let (dx, dy) = (humans[k * 5] - px, humans[k * 5 + 1] - py);
            ((dx * dx + dy * dy).sqrt(), k)
        })
        .collect();
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    let edges = &mut out[ROBOT_NODE + TEMPORAL_EDGE..][..slots * HUMAN_EDGE];
    edges.fill(ABSENT);
    for (row, &(_, k)) in edges.chunks_mut(HUMAN_EDGE).zip(&seen) {
        let h = &humans[k * 5..k * 5 + 4];
        for (step, o) in row.chunks_mut(2).enumerate() {
            let t = step as f64 * dt;
            o[0] = (h[0] + t * h[2] - px) as f32;
            o[1] = (h[1] + t * h[3] - py) as f32;
        }
    }
    let mask = &mut out[ROBOT_NODE + TEMPORAL_EDGE + slots * HUMAN_EDGE..][..slots];
    for (r, o) in mask.iter_mut().enumerate() {
        *o = if r < seen.len() { 1.0 } else { 0.0 };
    }
}

/// CrowdNav++'s actor-critic (see the module docs).
pub struct CrowdnavPp {
    cfg: CrowdnavPpConfig,
    head_dim: usize,
    robot_in: Linear,
    robot_relu: Relu,
    embed1: Linear,
    embed1_relu: Relu,
    embed2: Linear,
    embed2_relu: Relu,
    /// The humans' self-attention and spatial Linear, `e → S`.
    humans_attn: HumanSelfAttention,
    /// Query from `R`, keys and values the humans' `S_j`, undetected slots masked.
    attention: RobotHumanAttention,
    node_robot: Linear,
    node_robot_relu: Relu,
    node_attended: Linear,
    node_attended_relu: Relu,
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
    node: Vec<GruCache>,
}

impl CrowdnavPp {
    /// CrowdNav++'s network with sizes `cfg` and `head_dim` head values, initialised from
    /// `ChaCha8Rng::seed_from_u64(seed)` (order in the module docs).
    ///
    /// # Panics
    /// If `cfg` fails [`CrowdnavPpConfig::validate`] or `head_dim == 0`.
    pub fn new(cfg: &CrowdnavPpConfig, head_dim: usize, seed: u64) -> CrowdnavPp {
        let mut rng = init_rng("CrowdnavPp", cfg.validate(""), head_dim, seed);
        let c = cfg;
        let r = &mut rng;
        let (sa, he, ne) = (c.self_attn, c.human_embed, c.node_embed);
        let robot_in = Linear::from_rng(TEMPORAL_EDGE + ROBOT_NODE, c.robot_embed, r);
        let embed1 = Linear::from_rng(HUMAN_EDGE, c.human_embed_hidden, r);
        let embed2 = Linear::from_rng(c.human_embed_hidden, sa, r);
        let humans_attn = HumanSelfAttention::from_rng(sa, c.heads, he, c.humans, r);
        let attention = RobotHumanAttention::from_rng(c.robot_embed, he, c.attention, c.humans, r);
        let node_robot = Linear::from_rng(c.robot_embed, ne, r);
        let node_attended = Linear::from_rng(he, ne, r);
        let node_gru = GruCell::from_rng(2 * ne, c.node_hidden, r);
        let node_out = Linear::from_rng(c.node_hidden, c.head_hidden, r);
        let towers = Towers::from_rng(c.head_hidden, &[c.head_hidden; 2], head_dim, r);
        CrowdnavPp {
            cfg: c.clone(),
            head_dim,
            robot_in,
            robot_relu: Relu::new(c.robot_embed),
            embed1,
            embed1_relu: Relu::new(c.human_embed_hidden),
            embed2,
            embed2_relu: Relu::new(sa),
            humans_attn,
            attention,
            node_robot,
            node_robot_relu: Relu::new(ne),
            node_attended,
            node_attended_relu: Relu::new(ne),
            node_gru,
            node_out,
            towers,
            cache: None,
        }
    }

    /// The sizes.
    pub fn config(&self) -> &CrowdnavPpConfig {
        &self.cfg
    }

    /// Every layer with parameters, in the initialisation order.
    fn params_mut(&mut self) -> Vec<&mut dyn Params> {
        vec![
            &mut self.robot_in,
            &mut self.embed1,
            &mut self.embed2,
            &mut self.humans_attn,
            &mut self.attention,
            &mut self.node_robot,
            &mut self.node_attended,
            &mut self.node_gru,
            &mut self.node_out,
            &mut self.towers,
        ]
    }

    /// The per-row inputs: robot `[temporal, node]` `[rows, 9]`, spatial edges
    /// `[rows·N, 12]`, detected slots `[rows·N]`.
    fn split_obs(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>, Vec<bool>) {
        let n = self.cfg.humans;
        let od = self.obs_dim();
        let rows = obs.len() / od;
        let mut robot = Vec::with_capacity(rows * (ROBOT_NODE + TEMPORAL_EDGE));
        let mut spatial = Vec::with_capacity(rows * n * HUMAN_EDGE);
        let mut mask = Vec::with_capacity(rows * n);
        let edges = ROBOT_NODE + TEMPORAL_EDGE;
        for r in obs.chunks(od) {
            robot.extend_from_slice(&r[ROBOT_NODE..edges]);
            robot.extend_from_slice(&r[..ROBOT_NODE]);
            spatial.extend_from_slice(&r[edges..edges + n * HUMAN_EDGE]);
            mask.extend(r[edges + n * HUMAN_EDGE..].iter().map(|&m| m > 0.5));
        }
        (robot, spatial, mask)
    }

    /// The humans' outputs `S` `[rows·N, human_embed]`: embeddings, self-attention over
    /// each row's N slots, the spatial Linear.
    fn humans_forward(&mut self, spatial: &[f32], mask: &[bool], rows: usize) -> Vec<f32> {
        let hr = rows * self.cfg.humans;
        let e = self.embed1.forward(spatial, hr);
        let e = self.embed1_relu.forward(&e, hr);
        let e = self.embed2.forward(&e, hr);
        let e = self.embed2_relu.forward(&e, hr);
        self.humans_attn.forward(&e, mask, rows)
    }

    /// Backward through [`CrowdnavPp::humans_forward`] given `∂L/∂S`.
    fn humans_backward(&mut self, ds: &[f32]) {
        let de = self.humans_attn.backward(ds);
        let de = self.embed2_relu.backward(&de);
        let de = self.embed2.backward(&de);
        let de = self.embed1_relu.backward(&de);
        self.embed1.backward(&de);
    }
}

params_from_parts!(CrowdnavPp);

impl PolicyNet for CrowdnavPp {
    fn obs_dim(&self) -> usize {
        crowdnav_pp_obs_dim(self.cfg.humans)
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
        let (rows, ne) = (steps * batch, self.cfg.node_embed);
        let (od, sd) = (self.obs_dim(), self.state_dim());
        check_batch("CrowdnavPp", (obs, od), (state, sd), starts, (steps, batch));
        let (robot, spatial, mask) = self.split_obs(obs);
        let r = self.robot_in.forward(&robot, rows);
        let r = self.robot_relu.forward(&r, rows);
        let humans = self.humans_forward(&spatial, &mask, rows);
        let att = self.attention.forward(&r, humans, Some(mask), rows);
        let u = self.node_robot.forward(&r, rows);
        let u = self.node_robot_relu.forward(&u, rows);
        let g = self.node_attended.forward(&att, rows);
        let g = self.node_attended_relu.forward(&g, rows);
        let x = concat_rows(&u, ne, &g, ne);
        let mut h = state.to_vec();
        let (hnode, node) = unroll(&mut self.node_gru, &x, &mut h, (steps, batch, 1), starts);
        state.copy_from_slice(&h);
        let o = self.node_out.forward(&hnode, rows);
        let out = self.towers.forward(&o, rows);
        self.cache = Some(Cache {
            batch,
            starts: starts.to_vec(),
            node,
        });
        out
    }
    fn attention(&self) -> &[f32] {
        self.attention.weights()
    }
    fn backward(&mut self, d_head: &[f32], d_value: &[f32]) {
        let c = self
            .cache
            .take()
            .expect("CrowdnavPp::backward before forward");
        let ne = self.cfg.node_embed;
        let d_o = self.towers.backward(d_head, d_value);
        let dh = self.node_out.backward(&d_o);
        let dx = unroll_back(&mut self.node_gru, &c.node, &dh, (c.batch, 1), &c.starts);
        let (du, dg) = split_rows(&dx, ne, ne);
        let du = self.node_robot_relu.backward(&du);
        let mut dr = self.node_robot.backward(&du);
        let dg = self.node_attended_relu.backward(&dg);
        let datt = self.node_attended.backward(&dg);
        let mut ds = vec![0.0f32; self.attention.values_len()];
        self.attention.backward(&datt, &mut dr, &mut ds);
        self.humans_backward(&ds);
        let dr = self.robot_relu.backward(&dr);
        self.robot_in.backward(&dr);
        self.cache = Some(c);
    }
}
