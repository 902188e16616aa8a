//! HEIGHT's actor-critic (Liu et al., T-ASE; `selfAttn_merge_srnn_lidar`; PROTOCOLS.md
//! "HEIGHT"), a recurrent [`PolicyNet`] built from [`herd_nn::layers`]: the robot's state
//! embedded, the humans' relative states mixed by human–human self-attention, robot–human
//! attention over them, the lidar scan through four 1-D convolutions, and one GRU over the
//! three.
//!
//! Per row (sequence `i` at step `t`), from the observation [`height_features`]
//! `[robot_node (5) | spatial_edges (N × 4) | mask (N) | lidar (R)]`, the GRU's state
//! carried from the row before (zero where `starts` marks a new episode):
//!
//! ```text
//! R   = ReLU(W_r [px, py, gx, gy, θ] + b_r)                      robot (robot_embed)
//! e_j = ReLU(W_e s_j + b_e)                                      human j (self_attn)
//! z   = MHA(W_q e + b_q, W_k e + b_k, W_v e + b_v; mask)         heads, keys masked
//! S_j = ReLU(W_s z_j + b_s)                                      (human_embed)
//! s_j = ((W_a R + b_a) · (W_c S_j + b_c)) · N / √attention       for detected j only
//! α   = softmax over the detected j (others 0);  A = Σ_j α_j S_j
//! c   = ReLU(conv₄(ReLU(conv₃(ReLU(conv₂(ReLU(conv₁(lidar))))))))   1 → c₁ → c₂ → c₃ → c₄
//! L   = ReLU(W_l flatten(c) + b_l)                               (lidar_embed)
//! h   ← GRU([ReLU(W_u R + b_u), ReLU(W_g A + b_g), ReLU(W_o L + b_o)], h)
//!        widths node_embed/2, node_embed/2, node_embed → node_hidden
//! head = W_π tanh(W₂ tanh(W₁ h + b₁) + b₂) + b_π                 actor (head_dim)
//! V    = W_v tanh(W₄ tanh(W₃ h + b₃) + b₄) + b_v                 critic
//! ```
//!
//! As HEIGHT's source has it (`selfAttn_srnn_merge.py`, `selfAttn_srnn_merge_lidar.py`,
//! `network_utils.py::EndRNNLidar`): the self-attention is PyTorch's
//! `nn.MultiheadAttention` ([`MultiHeadAttention::forward_qkv`]: its own q, k, v and out
//! projections) fed `q_linear(e)`, `k_linear(e)`, `v_linear(e)`, every slot a query and the
//! undetected slots masked as keys; the robot–human attention has one head (no
//! `final_attn_linear`), its query from `R`, its keys from `S`, the weighted sum over `S`;
//! the convolutions have kernels 10, 5, 5, 5, stride 2, no padding, each followed by ReLU,
//! flattened channel-major (`[c₄, len]`, PyTorch's `Flatten`); the fusion is
//! `EndRNNLidar`'s (robot → node_embed/2, attended humans → node_embed/2, lidar →
//! node_embed, each with ReLU, concatenated in that order); the GRU's output goes straight
//! to both towers (no output layer, unlike DS-RNN's).
//!
//! The lidar's length after the four convolutions is `ℓ(ℓ(ℓ(ℓ(R, 10), 5), 5), 5)` with
//! `ℓ(n, k) = ⌊(n − k)/2⌋ + 1` ([`lidar_len_out`]): 180 rays → 86 → 41 → 19 → 8, so
//! `flatten(c)` has 32·8 = 256 values, PROTOCOLS.md's `Linear(256, 64)`, without padding.
//! At least [`MIN_RAYS`] = 66 rays are needed (final length 1).
//!
//! # Where it departs from HEIGHT
//!
//! * A row with no detected human attends to nothing: `α = 0`, `A = 0` (its self-attention
//!   gives `out_proj`'s bias for every slot), finite, no gradient to the humans. HEIGHT
//!   never meets that row: its env reports one detected human (a padded slot, all 15) when
//!   none is, which its masks then attend to.
//! * Masked scores are −∞ rather than −1e9 (the same weights, 0, whenever one human is
//!   detected).
//! * Every layer is initialised as PyTorch's default (`nn.Linear`, `nn.Conv1d`,
//!   `nn.GRUCell`, `nn.MultiheadAttention`'s projections as Linears), as DS-RNN's and
//!   CrowdNav++'s networks here; HEIGHT initialises the robot, spatial, lidar and tower
//!   layers orthogonally with gain √2 and zero biases, and its GRU orthogonally.
//!
//! # State
//!
//! `state_dim = node_hidden` per sequence: only the GRU is recurrent. Backward runs through
//! time within the batch; the state before its first step is a constant, and a `starts` row
//! cuts the gradient to the rows before it.
//!
//! # Cost
//!
//! Everything before the GRU runs once over all `steps·batch` rows (the humans' layers over
//! `steps·batch·N` rows, the self-attention over `steps·batch` sets of N slots, the
//! convolutions over `steps·batch` scans), everything after it too; only the GRU steps
//! through time, one [`GruCache`] per step.
//!
//! # Initialisation
//!
//! All drawn from `ChaCha8Rng::seed_from_u64(seed)` in this order: robot Linear, the
//! humans' embedding Linear, `q_linear`, `k_linear`, `v_linear`, the self-attention (q, k,
//! v, out projections), the spatial Linear, the robot–human query and key, the four
//! convolutions (each [`Conv1d::new`] seeded by the stream's next `u64`: `Conv1d` has no
//! constructor from a stream), the lidar Linear, the fusion's robot, human and lidar
//! Linears, the GRU, the actor's three Linears, the critic's three; then the actor's last
//! layer scaled by [`ACTOR_OUT_SCALE`].

use super::dsrnn::ABSENT;
use super::envs::Joint;
use super::net::{NetOut, PolicyNet};
use super::parts::{
    HumanSelfAttention, RobotHumanAttention, Towers, check_batch, check_positive, concat_rows,
    init_rng, params_from_parts, split_rows, unroll, unroll_back,
};
use herd_nn::layers::{
    Conv1d, GruCache, GruCell, Layer, Linear, Params, Relu, backward_all, forward_all,
};
use rand::Rng as _;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Values of HEIGHT's `robot_node`: `px, py, gx, gy, θ` (world frame, absolute positions:
/// HEIGHT's `ob_space.robot_state = 'absolute'`).
pub const HEIGHT_ROBOT: usize = 5;
/// Values of one human's spatial edge: relative position and velocity in the robot's frame.
pub const HEIGHT_EDGE: usize = 4;
/// Kernels of the lidar's four convolutions (HEIGHT's `lidar_embed`).
pub const LIDAR_KERNELS: [usize; 4] = [10, 5, 5, 5];
/// Stride of every lidar convolution.
pub const LIDAR_STRIDE: usize = 2;
/// The fewest rays the four convolutions accept (their output then has length 1).
pub const MIN_RAYS: usize = 66;

/// The lidar's length after the four convolutions for `rays` rays (`None`: too few).
pub fn lidar_len_out(rays: usize) -> Option<usize> {
    LIDAR_KERNELS
        .iter()
        .try_fold(rays, |n, &k| (n >= k).then(|| (n - k) / LIDAR_STRIDE + 1))
}

/// HEIGHT's sizes. Defaults are HEIGHT's (`selfAttn_merge_srnn_lidar` with its released
/// `config.py`, PROTOCOLS.md).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeightConfig {
    /// Human slots N of the observation (and the robot–human attention's temperature
    /// N/√attention); 11: HEIGHT's world has up to 9 moving + 2 static humans.
    pub humans: usize,
    /// Lidar rays R of the observation; 180: HEIGHT's 2° resolution (`360 / angular_res`).
    /// At least [`MIN_RAYS`].
    pub rays: usize,
    /// Width of the robot's embedding `Linear(5, robot_embed)`; 64: HEIGHT's
    /// `robot_embedding_size`.
    pub robot_embed: usize,
    /// Width of the humans' embedding `Linear(4, ·)`, of `q/k/v_linear` and of the
    /// self-attention (heads together); 128: HEIGHT's `self_attn_size`.
    pub self_attn: usize,
    /// Heads of the self-attention (`self_attn` must split into them); 8: HEIGHT's
    /// `num_attn_heads`.
    pub heads: usize,
    /// Width of each human's output `Linear(self_attn, ·)`, what the robot attends over;
    /// 64: HEIGHT's `human_embedding_size`.
    pub human_embed: usize,
    /// Width of the robot–human attention's query and keys; 128: HEIGHT's
    /// `hr_attention_size`.
    pub attention: usize,
    /// Output channels of the lidar's four convolutions; [16, 32, 32, 32]: HEIGHT's
    /// `lidar_embed`.
    pub lidar_channels: [usize; 4],
    /// Width of the lidar's embedding `Linear(c₄·len, ·)`; 64: HEIGHT's
    /// `obs_embedding_size`.
    pub lidar_embed: usize,
    /// The GRU's input is `node_embed/2` (robot) + `node_embed/2` (humans) + `node_embed`
    /// (lidar) = `2·node_embed`; 64: HEIGHT's `human_node_embedding_size`. Even.
    pub node_embed: usize,
    /// Hidden units of the GRU; 128: HEIGHT's `human_node_rnn_size`.
    pub node_hidden: usize,
    /// Width of the actor's and critic's hidden layers; 256: HEIGHT's
    /// `human_node_output_size`.
    pub head_hidden: usize,
}

impl Default for HeightConfig {
    fn default() -> Self {
        HeightConfig {
            humans: 11,
            rays: 180,
            robot_embed: 64,
            self_attn: 128,
            heads: 8,
            human_embed: 64,
            attention: 128,
            lidar_channels: [16, 32, 32, 32],
            lidar_embed: 64,
            node_embed: 64,
            node_hidden: 128,
            head_hidden: 256,
        }
    }
}

impl HeightConfig {
    /// Checks every field; `Err` names the field (after `prefix`, e.g. `"ppo.net."`), its
    /// value and what is allowed.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        check_positive(
            prefix,
            &[
                ("humans", self.humans),
                ("rays", self.rays),
                ("robot_embed", self.robot_embed),
                ("self_attn", self.self_attn),
                ("heads", self.heads),
                ("human_embed", self.human_embed),
                ("attention", self.attention),
                ("lidar_embed", self.lidar_embed),
                ("node_embed", self.node_embed),
                ("node_hidden", self.node_hidden),
                ("head_hidden", self.head_hidden),
            ],
        )?;
        if self.lidar_channels.contains(&0) {
            return Err(format!(
                "{prefix}lidar_channels = {:?}: each must be at least 1",
                self.lidar_channels
            ));
        }
        if !self.self_attn.is_multiple_of(self.heads) {
            return Err(format!(
                "{prefix}self_attn = {}: must be a multiple of {prefix}heads = {}",
                self.self_attn, self.heads
            ));
        }
        if !self.node_embed.is_multiple_of(2) {
            return Err(format!(
                "{prefix}node_embed = {}: must be even (the robot and the humans each get \
                 half of it)",
                self.node_embed
            ));
        }
        if self.rays < MIN_RAYS {
            return Err(format!(
                "{prefix}rays = {}: HEIGHT's lidar convolutions need at least {MIN_RAYS} rays",
                self.rays
            ));
        }
        Ok(())
    }

    /// Recurrent state per sequence (the GRU's).
    pub fn state_dim(&self) -> usize {
        self.node_hidden
    }

    /// Values of the flattened convolution output (`c₄ · len`; 256 at HEIGHT's sizes).
    pub fn lidar_flat(&self) -> usize {
        self.lidar_channels[3] * lidar_len_out(self.rays).unwrap_or(0)
    }
}

/// Values per observation row for `humans` slots and `rays` lidar rays: `5 + 5·humans +
/// rays`.
pub fn height_obs_dim(humans: usize, rays: usize) -> usize {
    HEIGHT_ROBOT + humans * (HEIGHT_EDGE + 1) + rays
}

/// `v` (world frame) in HEIGHT's robot frame (`world_to_robot`: rotated by π/2 − θ, so the
/// heading is +y and +x is to the robot's right).
fn to_robot(v: [f64; 2], th: f64) -> [f64; 2] {
    let (s, c) = th.sin_cos();
    [v[0] * s - v[1] * c, v[0] * c + v[1] * s]
}

/// One world's HEIGHT observation from its joint observation, `out` of
/// [`height_obs_dim`]`(slots, rays)` values:
///
/// * `robot_node` `[px, py, gx, gy, θ]`, world frame, absolute positions;
/// * `spatial_edges`, N rows of [`HEIGHT_EDGE`]: for each detected human (`j.mask`, None:
///   every slot) `[p_h − p_r, v_h]` rotated into HEIGHT's robot frame (heading along +y,
///   +x to the right; the velocity the human's own, not relative to the robot's: HEIGHT's
///   `human_vel = 'absolute'`), the rows sorted by distance `|p_h − p_r|`, nearest first
///   (ties in slot order); then the undetected and absent slots, every value `ABSENT` (15 m);
/// * `mask`, N values: 1 for the rows holding a detected human (the first ones), 0 after
///   (HEIGHT's `detected_human_num` as the network's key mask, without its floor of 1);
/// * the lidar's R ranges (m) as the world gives them (ray k at k·2π/R counter-clockwise
///   from the heading).
///
/// Arithmetic in f64, then rounded to f32.
///
/// # Panics
/// If `out` does not hold `5 + 5·slots + j.lidar.len()` values (the config check
/// `train.net.rays` = the world's lidar rays prevents it).
pub fn height_features(j: &Joint<'_>, out: &mut [f32]) {
    let (robot, humans) = (j.robot, j.humans);
    let (px, py, th) = (robot[0], robot[1], robot[8]);
    let slots = humans.len() / 5;
    assert_eq!(
        out.len(),
        height_obs_dim(slots, j.lidar.len()),
        "height_features: out length (slots {slots}, rays {})",
        j.lidar.len()
    );
    for (o, v) in out.iter_mut().zip([px, py, robot[5], robot[6], th]) {
        *o = v as f32;
    }
    let mut seen: Vec<(f64, usize)> = (0..slots)
        .filter(|&k| j.mask.is_none_or(|m| m[k]))
        .map(|k| {
            let (dx, dy) = (humans[k * 5] - px, humans[k * 5 + 1] - py);
            ((dx * dx + dy * dy).sqrt(), k)
        })
        .collect();
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (edges, rest) = out[HEIGHT_ROBOT..].split_at_mut(slots * HEIGHT_EDGE);
    edges.fill(ABSENT);
    for (row, &(_, k)) in edges.chunks_mut(HEIGHT_EDGE).zip(&seen) {
        let h = &humans[k * 5..k * 5 + 4];
        let p = to_robot([h[0] - px, h[1] - py], th);
        let v = to_robot([h[2], h[3]], th);
        for (o, x) in row.iter_mut().zip([p[0], p[1], v[0], v[1]]) {
            *o = x as f32;
        }
    }
    let (mask, lidar) = rest.split_at_mut(slots);
    for (r, o) in mask.iter_mut().enumerate() {
        *o = if r < seen.len() { 1.0 } else { 0.0 };
    }
    for (o, &d) in lidar.iter_mut().zip(j.lidar) {
        *o = d as f32;
    }
}

/// HEIGHT's actor-critic (see the module docs).
pub struct HeightNet {
    cfg: HeightConfig,
    head_dim: usize,
    robot_in: Linear,
    robot_relu: Relu,
    embed: Linear,
    embed_relu: Relu,
    /// The humans' self-attention and spatial Linear, `e → S`.
    humans_attn: HumanSelfAttention,
    /// Query from `R`, keys and values the humans' `S_j`, undetected slots masked.
    attention: RobotHumanAttention,
    /// The four convolutions with their ReLUs, then the lidar Linear and its ReLU.
    lidar: Vec<Box<dyn Layer>>,
    node_robot: Linear,
    node_robot_relu: Relu,
    node_humans: Linear,
    node_humans_relu: Relu,
    node_lidar: Linear,
    node_lidar_relu: Relu,
    gru: GruCell,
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

/// The lidar branch: four convolutions with ReLU over `rays`, the Linear and its ReLU.
fn lidar_branch(cfg: &HeightConfig, rng: &mut ChaCha8Rng) -> Vec<Box<dyn Layer>> {
    let mut layers: Vec<Box<dyn Layer>> = Vec::new();
    let (mut ch, mut len) = (1, cfg.rays);
    for (&out, &k) in cfg.lidar_channels.iter().zip(&LIDAR_KERNELS) {
        let conv = Conv1d::new(ch, out, k, LIDAR_STRIDE, 0, false, len, rng.next_u64());
        len = conv.len_out();
        layers.push(Box::new(conv));
        layers.push(Box::new(Relu::new(out * len)));
        ch = out;
    }
    layers.push(Box::new(Linear::from_rng(ch * len, cfg.lidar_embed, rng)));
    layers.push(Box::new(Relu::new(cfg.lidar_embed)));
    layers
}

impl HeightNet {
    /// HEIGHT's network with sizes `cfg` and `head_dim` head values (9 for HEIGHT's
    /// TurtleBot actions), initialised from `ChaCha8Rng::seed_from_u64(seed)` (order in the
    /// module docs).
    ///
    /// # Panics
    /// If `cfg` fails [`HeightConfig::validate`] or `head_dim == 0`.
    pub fn new(cfg: &HeightConfig, head_dim: usize, seed: u64) -> HeightNet {
        let mut rng = init_rng("HeightNet", cfg.validate(""), head_dim, seed);
        let c = cfg;
        let r = &mut rng;
        let (sa, he, ne) = (c.self_attn, c.human_embed, c.node_embed);
        let robot_in = Linear::from_rng(HEIGHT_ROBOT, c.robot_embed, r);
        let embed = Linear::from_rng(HEIGHT_EDGE, sa, r);
        let humans_attn = HumanSelfAttention::from_rng(sa, c.heads, he, c.humans, r);
        let attention = RobotHumanAttention::from_rng(c.robot_embed, he, c.attention, c.humans, r);
        let lidar = lidar_branch(c, r);
        let node_robot = Linear::from_rng(c.robot_embed, ne / 2, r);
        let node_humans = Linear::from_rng(he, ne / 2, r);
        let node_lidar = Linear::from_rng(c.lidar_embed, ne, r);
        let gru = GruCell::from_rng(2 * ne, c.node_hidden, r);
        let towers = Towers::from_rng(c.node_hidden, &[c.head_hidden; 2], head_dim, r);
        HeightNet {
            cfg: c.clone(),
            head_dim,
            robot_in,
            robot_relu: Relu::new(c.robot_embed),
            embed,
            embed_relu: Relu::new(sa),
            humans_attn,
            attention,
            lidar,
            node_robot,
            node_robot_relu: Relu::new(ne / 2),
            node_humans,
            node_humans_relu: Relu::new(ne / 2),
            node_lidar,
            node_lidar_relu: Relu::new(ne),
            gru,
            towers,
            cache: None,
        }
    }

    /// The sizes.
    pub fn config(&self) -> &HeightConfig {
        &self.cfg
    }

    /// Every layer with parameters, in the initialisation order.
    fn params_mut(&mut self) -> Vec<&mut dyn Params> {
        let mut ps: Vec<&mut dyn Params> = vec![
            &mut self.robot_in,
            &mut self.embed,
            &mut self.humans_attn,
            &mut self.attention,
        ];
        for l in self.lidar.iter_mut() {
            ps.push(l.as_mut());
        }
        ps.push(&mut self.node_robot);
        ps.push(&mut self.node_humans);
        ps.push(&mut self.node_lidar);
        ps.push(&mut self.gru);
        ps.push(&mut self.towers);
        ps
    }

    /// The per-row inputs: robot `[rows, 5]`, spatial edges `[rows·N, 4]`, detected slots
    /// `[rows·N]`, lidar `[rows, R]`.
    fn split_obs(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>, Vec<bool>, Vec<f32>) {
        let (n, rays, od) = (self.cfg.humans, self.cfg.rays, self.obs_dim());
        let rows = obs.len() / od;
        let mut robot = Vec::with_capacity(rows * HEIGHT_ROBOT);
        let mut spatial = Vec::with_capacity(rows * n * HEIGHT_EDGE);
        let mut mask = Vec::with_capacity(rows * n);
        let mut lidar = Vec::with_capacity(rows * rays);
        let (e0, m0) = (HEIGHT_ROBOT, HEIGHT_ROBOT + n * HEIGHT_EDGE);
        for r in obs.chunks(od) {
            robot.extend_from_slice(&r[..e0]);
            spatial.extend_from_slice(&r[e0..m0]);
            mask.extend(r[m0..m0 + n].iter().map(|&m| m > 0.5));
            lidar.extend_from_slice(&r[m0 + n..]);
        }
        (robot, spatial, mask, lidar)
    }

    /// The humans' outputs `S` `[rows·N, human_embed]`: embedding, self-attention over each
    /// row's N slots, the spatial Linear.
    fn humans_forward(&mut self, spatial: &[f32], mask: &[bool], rows: usize) -> Vec<f32> {
        let hr = rows * self.cfg.humans;
        let e = self.embed.forward(spatial, hr);
        let e = self.embed_relu.forward(&e, hr);
        self.humans_attn.forward(&e, mask, rows)
    }

    /// Backward through [`HeightNet::humans_forward`] given `∂L/∂S`.
    fn humans_backward(&mut self, ds: &[f32]) {
        let de = self.humans_attn.backward(ds);
        let de = self.embed_relu.backward(&de);
        self.embed.backward(&de);
    }

    /// The GRU's input `[ReLU(W_u R), ReLU(W_g A), ReLU(W_o L)]` `[rows, 2·node_embed]`.
    fn fuse(&mut self, r: &[f32], att: &[f32], l: &[f32], rows: usize) -> Vec<f32> {
        let ne = self.cfg.node_embed;
        let u = self.node_robot.forward(r, rows);
        let u = self.node_robot_relu.forward(&u, rows);
        let g = self.node_humans.forward(att, rows);
        let g = self.node_humans_relu.forward(&g, rows);
        let o = self.node_lidar.forward(l, rows);
        let o = self.node_lidar_relu.forward(&o, rows);
        concat_rows(&concat_rows(&u, ne / 2, &g, ne / 2), ne, &o, ne)
    }

    /// Backward through [`HeightNet::fuse`]: `(∂L/∂R, ∂L/∂A, ∂L/∂L)`.
    fn fuse_back(&mut self, dx: &[f32]) -> [Vec<f32>; 3] {
        let ne = self.cfg.node_embed;
        let (dug, dl) = split_rows(dx, ne, ne);
        let (du, dg) = split_rows(&dug, ne / 2, ne / 2);
        let du = self.node_robot_relu.backward(&du);
        let dr = self.node_robot.backward(&du);
        let dg = self.node_humans_relu.backward(&dg);
        let datt = self.node_humans.backward(&dg);
        let dl = self.node_lidar_relu.backward(&dl);
        let dlidar = self.node_lidar.backward(&dl);
        [dr, datt, dlidar]
    }
}

params_from_parts!(HeightNet);

impl PolicyNet for HeightNet {
    fn obs_dim(&self) -> usize {
        height_obs_dim(self.cfg.humans, self.cfg.rays)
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
        let (rows, od, sd) = (steps * batch, self.obs_dim(), self.state_dim());
        check_batch("HeightNet", (obs, od), (state, sd), starts, (steps, batch));
        let (robot, spatial, mask, lidar) = self.split_obs(obs);
        let r = self.robot_in.forward(&robot, rows);
        let r = self.robot_relu.forward(&r, rows);
        let humans = self.humans_forward(&spatial, &mask, rows);
        let att = self.attention.forward(&r, humans, Some(mask), rows);
        let l = forward_all(&mut self.lidar, &lidar, rows);
        let x = self.fuse(&r, &att, &l, rows);
        let mut h = state.to_vec();
        let (hs, node) = unroll(&mut self.gru, &x, &mut h, (steps, batch, 1), starts);
        state.copy_from_slice(&h);
        let out = self.towers.forward(&hs, rows);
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
            .expect("HeightNet::backward before forward");
        let dh = self.towers.backward(d_head, d_value);
        let dx = unroll_back(&mut self.gru, &c.node, &dh, (c.batch, 1), &c.starts);
        let [mut dr, datt, dl] = self.fuse_back(&dx);
        backward_all(&mut self.lidar, &dl);
        let mut ds = vec![0.0f32; self.attention.values_len()];
        self.attention.backward(&datt, &mut dr, &mut ds);
        self.humans_backward(&ds);
        let dr = self.robot_relu.backward(&dr);
        self.robot_in.backward(&dr);
        self.cache = Some(c);
    }
}
