//! The LSTM-RL value network (CrowdNav `lstm_rl.py`, `ValueNetwork1`): an LSTM reads a
//! sample's (robot, human) rows one after the other; its last hidden state, after the
//! robot's self state, goes through an MLP.
//!
//! With `x_t` the row of human `t` (`t = 1..N`, in the order given: CrowdNav's policy sorts
//! the humans by decreasing distance to the robot, so the closest comes last) and
//! `h_0 = c_0 = 0` (PyTorch `nn.LSTM(13, 50, batch_first=True)`, one layer):
//!
//! ```text
//! z_t = W_ih x_t + b_ih + W_hh h_{t−1} + b_hh          (4H = 200, gate order i, f, g, o)
//! i = σ(z_i)  f = σ(z_f)  g = tanh(z_g)  o = σ(z_o)
//! c_t = f ⊙ c_{t−1} + i ⊙ g
//! h_t = o ⊙ tanh(c_t)
//! V   = mlp([S, h_N])    S = x_1[0..6];  Linear 56→150, ReLU, 150→100, ReLU, 100→100,
//!                        ReLU, 100→1
//! L   = (1/B) Σ_b (V_b − y_b)²
//! ```
//!
//! The sums of `z_t` are evaluated as `((W_ih x_t ⊕ b_ih) ⊕ W_hh h_{t−1}) ⊕ b_hh` (each
//! product a sequential chain of fused multiply-adds, as every GEMM of this crate); σ and
//! tanh are `sigmoid_det`/`tanh_det` (IEEE basic operations only), and the element-wise
//! cell arithmetic uses separate multiplies and adds, so the bits are the same on every
//! machine. All `B` samples advance one step per GEMM; a sample's value does not depend on
//! the other samples of its batch.
//!
//! Backward is exact backpropagation through time: with `∂h_N` from the MLP and `∂c_N = 0`,
//! for `t = N..1`:
//!
//! ```text
//! ∂c  += ∂h ⊙ o ⊙ (1 − tanh²(c_t))
//! ∂z_i = ∂c ⊙ g ⊙ i(1 − i)        ∂z_f = ∂c ⊙ c_{t−1} ⊙ f(1 − f)
//! ∂z_g = ∂c ⊙ i ⊙ (1 − g²)        ∂z_o = ∂h ⊙ tanh(c_t) ⊙ o(1 − o)
//! ∂c_{t−1} = ∂c ⊙ f               ∂h_{t−1} = W_hhᵀ ∂z_t
//! ```
//!
//! and `∂W_ih = Σ_t ∂z_t x_tᵀ`, `∂W_hh = Σ_t ∂z_t h_{t−1}ᵀ`, `∂b_ih = ∂b_hh = Σ_t ∂z_t`.

use std::path::Path;

use crate::activation::{sigmoid_slice, tanh_slice};
use crate::config::LstmRlConfig;
use crate::error::NnError;
use crate::io::{NetFile, net_from_bytes, net_to_bytes, read_file, write_atomic};
use crate::kernel::Gemm;
use crate::mlp::{self, MlpScratch};
use crate::model::{Layer, Sgd, colsum, fit, pad16};
use crate::net::{ValueNet, Workspace};
use crate::params::{self, LayerGrads, Params};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::SafeTensors;

/// LSTM-RL's tensor names in checkpoint order (PyTorch `state_dict` order: the `mlp`
/// module is registered before the `lstm`).
pub const LSTM_RL_TENSOR_NAMES: [&str; 12] = [
    "mlp.0.weight",
    "mlp.0.bias",
    "mlp.2.weight",
    "mlp.2.bias",
    "mlp.4.weight",
    "mlp.4.bias",
    "mlp.6.weight",
    "mlp.6.bias",
    "lstm.weight_ih_l0",
    "lstm.weight_hh_l0",
    "lstm.bias_ih_l0",
    "lstm.bias_hh_l0",
];

/// Index of the input-to-hidden layer (`W_ih`, `b_ih`) in `layers`; `W_hh`, `b_hh` follow.
const IH: usize = 4;
const HH: usize = 5;

/// The LSTM-RL value network's parameters (46,851 scalars with the default config).
///
/// Internally six linear layers: the mlp's four, then `(W_ih, b_ih)` and `(W_hh, b_hh)`
/// (`fan_out = 4H`, gates i, f, g, o in blocks of `H`); [`Sgd`] slots follow that order
/// (`mlp.0.weight`, `mlp.0.bias`, …, `mlp.6.bias`, `lstm.weight_ih_l0`, `lstm.bias_ih_l0`,
/// `lstm.weight_hh_l0`, `lstm.bias_hh_l0`).
///
/// Cheap to [`Clone`]; use [`LstmRl::copy_from`] to refresh a target network without
/// allocating.
#[derive(Clone, Debug, PartialEq)]
pub struct LstmRl {
    cfg: LstmRlConfig,
    layers: Vec<Layer>,
}

impl LstmRl {
    fn zeros(cfg: &LstmRlConfig) -> LstmRl {
        let [a, b, c] = cfg.mlp_dims;
        let (din, h) = (cfg.input_dim, cfg.lstm_hidden_dim);
        let mut layers = mlp::stack(cfg.self_state_dim + h, &[a, b, c, 1]);
        layers.push(Layer::zeros(din, 4 * h, din));
        layers.push(Layer::zeros(h, 4 * h, h));
        LstmRl {
            cfg: cfg.clone(),
            layers,
        }
    }

    fn mlp(&self) -> &[Layer] {
        &self.layers[..IH]
    }

    /// A freshly initialised network, like PyTorch's defaults: the mlp's `nn.Linear`
    /// layers `U(±1/√fan_in)`, every LSTM weight and bias `U(±1/√H)`
    /// (`nn.LSTM.reset_parameters`).
    ///
    /// Draw order (one `ChaCha8Rng::seed_from_u64(seed)` stream), PyTorch's module order:
    /// `mlp.0`, `mlp.2`, `mlp.4`, `mlp.6`, each weight (row-major `[out, in]`) then bias,
    /// `bound = 1.0f32 / (fan_in as f32).sqrt()`; then `lstm.weight_ih_l0` (row-major
    /// `[4H, input_dim]`), `lstm.weight_hh_l0` (`[4H, H]`), `lstm.bias_ih_l0`,
    /// `lstm.bias_hh_l0` with `bound = 1.0f32 / (H as f32).sqrt()`. Each value is
    /// `rng.random_range(-bound..bound)` on `f32`.
    ///
    /// # Panics
    /// If `cfg` fails [`LstmRlConfig::validate`].
    pub fn new(cfg: &LstmRlConfig, seed: u64) -> LstmRl {
        cfg.validate().expect("invalid LstmRlConfig");
        let mut s = LstmRl::zeros(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for layer in &mut s.layers[..IH] {
            layer.init_linear(&mut rng);
        }
        let bound = 1.0f32 / (cfg.lstm_hidden_dim as f32).sqrt();
        let (ih, hh) = s.layers[IH..].split_at_mut(1);
        let (ih, hh) = (&mut ih[0], &mut hh[0]);
        ih.init_weight(&mut rng, bound);
        hh.init_weight(&mut rng, bound);
        ih.init_bias(&mut rng, bound);
        hh.init_bias(&mut rng, bound);
        ih.refresh();
        hh.refresh();
        s
    }

    /// The configuration (layer sizes).
    pub fn config(&self) -> &LstmRlConfig {
        &self.cfg
    }

    /// Number of trainable scalars (46,851 by default).
    pub fn num_params(&self) -> usize {
        self.cfg.num_params()
    }

    /// Overwrites `self` with `other`'s parameters without allocating.
    ///
    /// # Panics
    /// If the configurations differ.
    pub fn copy_from(&mut self, other: &LstmRl) {
        assert_eq!(self.cfg, other.cfg, "copy_from: configurations differ");
        params::copy_layers(&mut self.layers, &other.layers);
    }

    /// Tensor names in checkpoint order ([`LSTM_RL_TENSOR_NAMES`]).
    pub fn tensor_names() -> Vec<String> {
        LSTM_RL_TENSOR_NAMES.iter().map(|n| n.to_string()).collect()
    }

    fn locate(name: &str) -> Option<(usize, bool)> {
        let i = LSTM_RL_TENSOR_NAMES.iter().position(|&n| n == name)?;
        Some(match i {
            0..8 => (i / 2, i % 2 == 0),
            8 => (IH, true),
            9 => (HH, true),
            10 => (IH, false),
            _ => (HH, false),
        })
    }

    /// PyTorch shape of a tensor: `[out, in]` for weights (`[4H, input_dim]`, `[4H, H]`
    /// for the LSTM's), `[out]` for biases.
    pub fn tensor_shape(&self, name: &str) -> Option<Vec<usize>> {
        self.param_shape(name)
    }

    /// A copy of a tensor in PyTorch layout (weights row-major `[out, in]`).
    pub fn tensor(&self, name: &str) -> Option<Vec<f32>> {
        self.param(name)
    }

    /// Overwrites a tensor from PyTorch layout data. Returns `false` (and changes
    /// nothing) if the name is unknown or the length is wrong.
    pub fn set_tensor(&mut self, name: &str, data: &[f32]) -> bool {
        self.set_param(name, data)
    }

    /// The momentum buffer of the named tensor in PyTorch layout; `None` before the first
    /// step or for an unknown name.
    pub fn momentum_buffer(&self, opt: &Sgd, name: &str) -> Option<Vec<f32>> {
        params::momentum_tensor(self, opt, name)
    }

    fn check_input(&self, input: &[f32], batch: usize, humans: usize) {
        assert!(humans >= 1, "need at least one human per sample");
        assert_eq!(
            input.len(),
            batch * humans * self.cfg.input_dim,
            "input must be batch × humans × input_dim"
        );
    }

    /// Value of each of `batch` samples, the LSTM reading the rows in the order given.
    ///
    /// * `input`: `[batch, humans, input_dim]` row-major f32 (`input_dim` = 13).
    /// * `out`: `[batch]`, receives `V`.
    ///
    /// Allocation-free once `ws` has seen a batch at least this large.
    ///
    /// # Panics
    /// If `humans == 0` or a slice length does not match.
    pub fn forward(
        &self,
        input: &[f32],
        batch: usize,
        humans: usize,
        ws: &mut Workspace,
        out: &mut [f32],
    ) {
        self.check_input(input, batch, humans);
        assert_eq!(out.len(), batch, "out must have one value per sample");
        let s = ws.scratch::<LstmRlScratch>();
        self.forward_ws(input, batch, humans, s);
        for (b, o) in out.iter_mut().enumerate() {
            *o = s.mlp.out(self.mlp(), b);
        }
    }

    /// Forward pass leaving every activation in `s`.
    fn forward_ws(&self, input: &[f32], bsz: usize, n: usize, s: &mut LstmRlScratch) {
        let r = bsz * n;
        if r == 0 {
            return;
        }
        let (ih, hh) = (&self.layers[IH], &self.layers[HH]);
        let (din, h, sdim) = (
            self.cfg.input_dim,
            self.cfg.lstm_hidden_dim,
            self.cfg.self_state_dim,
        );
        let (hp, gp, ldj) = (pad16(h), ih.fpad, sdim + h);
        fit(&mut s.zx, r * gp);
        fit(&mut s.zt, bsz * gp);
        fit(&mut s.gates, r * gp);
        fit(&mut s.hin, r * hp);
        fit(&mut s.cs, r * hp);
        fit(&mut s.tcs, r * hp);
        fit(&mut s.jin, bsz * ldj);

        // W_ih x + b_ih for every row at once; h_0 = 0.
        Gemm::nn(r, gp, din, din, gp, gp).run(input, &ih.wt, &mut s.zx, Some(&ih.b));
        s.hin[..r * hp].fill(0.0);
        for t in 0..n {
            for b in 0..bsz {
                let row = b * n + t;
                s.zt[b * gp..(b + 1) * gp].copy_from_slice(&s.zx[row * gp..(row + 1) * gp]);
            }
            // + W_hh h_{t−1} (rows b·N + t of hin), + b_hh.
            Gemm::nn(bsz, gp, h, n * hp, gp, gp).acc().run(
                &s.hin[t * hp..],
                &hh.wt,
                &mut s.zt,
                Some(&hh.b),
            );
            for b in 0..bsz {
                let row = b * n + t;
                let z = &s.zt[b * gp..b * gp + 4 * h];
                let gate = &mut s.gates[row * gp..(row + 1) * gp];
                sigmoid_slice(&z[..2 * h], &mut gate[..2 * h]);
                tanh_slice(&z[2 * h..3 * h], &mut gate[2 * h..3 * h]);
                sigmoid_slice(&z[3 * h..], &mut gate[3 * h..4 * h]);
                gate[4 * h..].fill(0.0);
                let (i, f) = (&gate[..h], &gate[h..2 * h]);
                let (g, o) = (&gate[2 * h..3 * h], &gate[3 * h..4 * h]);
                // c_t = f ⊙ c_{t−1} + i ⊙ g (c_0 = 0), tanh(c_t), h_t = o ⊙ tanh(c_t).
                let (prev, cur) = s.cs.split_at_mut(row * hp);
                let c = &mut cur[..h];
                if t > 0 {
                    let cp = &prev[(row - 1) * hp..(row - 1) * hp + h];
                    for k in 0..h {
                        c[k] = f[k] * cp[k] + i[k] * g[k];
                    }
                } else {
                    for k in 0..h {
                        c[k] = f[k] * 0.0 + i[k] * g[k];
                    }
                }
                let tc = &mut s.tcs[row * hp..row * hp + h];
                tanh_slice(c, tc);
                let hv = if t + 1 < n {
                    &mut s.hin[(row + 1) * hp..(row + 1) * hp + h]
                } else {
                    &mut s.jin[b * ldj + sdim..b * ldj + sdim + h]
                };
                for k in 0..h {
                    hv[k] = o[k] * tc[k];
                }
            }
        }
        for b in 0..bsz {
            s.jin[b * ldj..b * ldj + sdim].copy_from_slice(&input[b * n * din..b * n * din + sdim]);
        }
        mlp::forward(self.mlp(), &s.jin, ldj, bsz, &mut s.mlp);
    }

    /// Loss and gradients without updating: forward, `L = mean_b (V_b − y_b)²`,
    /// backward through the mlp and through time into `grads`. Returns `L`.
    ///
    /// * `input`: `[batch, humans, input_dim]`; `targets`: `[batch]`.
    ///
    /// # Panics
    /// If `batch == 0`, `humans == 0`, a length mismatches, or `grads` was made for a
    /// different configuration.
    pub fn gradients(
        &self,
        input: &[f32],
        batch: usize,
        humans: usize,
        targets: &[f32],
        ws: &mut Workspace,
        grads: &mut LstmRlGrads,
    ) -> f32 {
        self.check_input(input, batch, humans);
        assert!(batch >= 1, "need at least one sample");
        assert_eq!(
            targets.len(),
            batch,
            "targets must have one value per sample"
        );
        assert_eq!(
            grads.shape.cfg, self.cfg,
            "grads made for another configuration"
        );
        let s = ws.scratch::<LstmRlScratch>();
        self.forward_ws(input, batch, humans, s);
        self.backward_ws(input, batch, humans, targets, s, &mut grads.layers)
    }

    fn backward_ws(
        &self,
        input: &[f32],
        bsz: usize,
        n: usize,
        targets: &[f32],
        s: &mut LstmRlScratch,
        g: &mut LayerGrads,
    ) -> f32 {
        let r = bsz * n;
        let mlp = self.mlp();
        let (ih, hh) = (&self.layers[IH], &self.layers[HH]);
        let (din, h, sdim) = (
            self.cfg.input_dim,
            self.cfg.lstm_hidden_dim,
            self.cfg.self_state_dim,
        );
        let (hp, gp, ldj) = (pad16(h), ih.fpad, sdim + h);

        // Loss, ∂L/∂V, the mlp and ∂h_N.
        let fv = mlp[IH - 1].fpad;
        let mut loss = 0.0f64;
        let scale = 2.0 / bsz as f32;
        s.mlp.prepare_backward(mlp, bsz);
        for (b, &y) in targets.iter().enumerate() {
            let d = s.mlp.acts[IH - 1][b * fv] - y;
            loss += (d as f64) * (d as f64);
            s.mlp.d[IH - 1][b * fv] = scale * d;
        }
        let (gmlp, glstm) = g.split_at_mut(IH);
        mlp::backward(mlp, &s.jin, ldj, bsz, &mut s.mlp, gmlp, true);

        fit(&mut s.dh, bsz * hp);
        fit(&mut s.dc, bsz * hp);
        fit(&mut s.dz, r * gp);
        fit(&mut s.zeros, h);
        s.dc[..bsz * hp].fill(0.0);
        let ldx = mlp[0].ldw;
        for b in 0..bsz {
            s.dh[b * hp..b * hp + h].copy_from_slice(&s.mlp.dx[b * ldx + sdim..b * ldx + sdim + h]);
        }

        // Through time, t = N−1 … 0.
        for t in (0..n).rev() {
            for b in 0..bsz {
                let row = b * n + t;
                let gate = &s.gates[row * gp..(row + 1) * gp];
                let (i, f) = (&gate[..h], &gate[h..2 * h]);
                let (g, o) = (&gate[2 * h..3 * h], &gate[3 * h..4 * h]);
                let tc = &s.tcs[row * hp..row * hp + h];
                let cp = if t > 0 {
                    &s.cs[(row - 1) * hp..(row - 1) * hp + h]
                } else {
                    &s.zeros[..h]
                };
                let dh = &s.dh[b * hp..b * hp + h];
                let dc = &mut s.dc[b * hp..b * hp + h];
                let dz = &mut s.dz[row * gp..(row + 1) * gp];
                let (dzi, rest) = dz.split_at_mut(h);
                let (dzf, rest) = rest.split_at_mut(h);
                let (dzg, rest) = rest.split_at_mut(h);
                let (dzo, pad) = rest.split_at_mut(h);
                for k in 0..h {
                    let d = dc[k] + dh[k] * o[k] * (1.0 - tc[k] * tc[k]);
                    dzi[k] = d * g[k] * (i[k] * (1.0 - i[k]));
                    dzf[k] = d * cp[k] * (f[k] * (1.0 - f[k]));
                    dzg[k] = d * i[k] * (1.0 - g[k] * g[k]);
                    dzo[k] = dh[k] * tc[k] * (o[k] * (1.0 - o[k]));
                    dc[k] = d * f[k];
                }
                pad.fill(0.0);
            }
            if t > 0 {
                // ∂h_{t−1} = ∂z_t W_hh (rows b·N + t of dz).
                Gemm::nn(bsz, hh.ldw, hh.fan_out, n * gp, hh.ldw, hp).run(
                    &s.dz[t * gp..],
                    &hh.w,
                    &mut s.dh,
                    None,
                );
            }
        }

        // Weight gradients over all rows at once.
        let (gih, ghh) = glstm.split_at_mut(1);
        let ((dwih, dbih), (dwhh, dbhh)) = (&mut gih[0], &mut ghh[0]);
        Gemm::tn(din, gp, r, din, gp, gp).run(input, &s.dz, dwih, None);
        Gemm::tn(h, gp, r, hp, gp, gp).run(&s.hin, &s.dz, dwhh, None);
        colsum(&s.dz, r, gp, dbih);
        dbhh.copy_from_slice(dbih);
        (loss / bsz as f64) as f32
    }

    /// One optimisation step: [`LstmRl::gradients`] followed by one [`Sgd::update`] of the
    /// 12 tensors in slot order (see [`LstmRl`]). Returns the loss before the update.
    pub fn train_step(
        &mut self,
        input: &[f32],
        batch: usize,
        humans: usize,
        targets: &[f32],
        opt: &mut Sgd,
        ws: &mut Workspace,
    ) -> f32 {
        let mut g = match ws.scratch::<LstmRlScratch>().grads.take() {
            Some(g) if g.shape.cfg == self.cfg => g,
            _ => LstmRlGrads::zeros(self),
        };
        let loss = self.gradients(input, batch, humans, targets, ws, &mut g);
        params::sgd_step::<12>(opt, &mut self.layers, &g.layers);
        ws.scratch::<LstmRlScratch>().grads = Some(g);
        loss
    }

    /// The checkpoint as safetensors bytes: the 12 tensors and metadata
    /// `{"herd-lstm-rl-config": <LstmRlConfig JSON>}`.
    pub fn to_bytes(&self) -> Vec<u8> {
        net_to_bytes(self)
    }

    /// Parses safetensors bytes. `source_name` (a path or description) is used in error
    /// messages. Validates the kind, names, dtype (F32), shapes and finiteness; a file
    /// without metadata (a PyTorch `state_dict`) has its sizes inferred from the shapes.
    pub fn from_bytes(bytes: &[u8], source_name: &str) -> Result<LstmRl, NnError> {
        net_from_bytes(bytes, source_name)
    }

    /// Writes the checkpoint atomically to `path`.
    pub fn save_safetensors(&self, path: impl AsRef<Path>) -> Result<(), NnError> {
        write_atomic(path.as_ref(), &self.to_bytes())
    }

    /// Reads a checkpoint written by [`LstmRl::save_safetensors`].
    pub fn load_safetensors(path: impl AsRef<Path>) -> Result<LstmRl, NnError> {
        let path = path.as_ref();
        LstmRl::from_bytes(&read_file(path)?, &path.display().to_string())
    }
}

impl Params for LstmRl {
    fn names(&self) -> Vec<String> {
        LstmRl::tensor_names()
    }
    fn layers(&self) -> &[Layer] {
        &self.layers
    }
    fn layers_mut(&mut self) -> &mut [Layer] {
        &mut self.layers
    }
    fn locate(&self, name: &str) -> Option<(usize, bool)> {
        LstmRl::locate(name)
    }
}

impl NetFile for LstmRl {
    type Config = LstmRlConfig;
    const KIND: &'static str = "lstm_rl";
    const CONFIG_KEY: &'static str = "herd-lstm-rl-config";
    fn config(&self) -> &LstmRlConfig {
        &self.cfg
    }
    fn infer_config(st: &SafeTensors<'_>, src: &str) -> Result<LstmRlConfig, NnError> {
        let s = |n: &str| crate::io::shape_of(st, n, src);
        let ih = s("lstm.weight_ih_l0")?;
        let h = s("lstm.weight_hh_l0")?[1];
        let m0 = s("mlp.0.weight")?;
        let self_state_dim = m0[1].checked_sub(h).ok_or_else(|| NnError::BadTensor {
            source_name: src.to_string(),
            tensor: "mlp.0.weight".into(),
            reason: format!(
                "input width {} is smaller than the LSTM's hidden size {h}",
                m0[1]
            ),
        })?;
        Ok(LstmRlConfig {
            input_dim: ih[1],
            self_state_dim,
            lstm_hidden_dim: h,
            mlp_dims: [m0[0], s("mlp.2.weight")?[0], s("mlp.4.weight")?[0]],
        })
    }
    fn validate(cfg: &LstmRlConfig) -> Result<(), NnError> {
        cfg.validate()
    }
    fn zeros(cfg: &LstmRlConfig) -> LstmRl {
        LstmRl::zeros(cfg)
    }
}

/// Gradients of the loss with respect to every parameter of an [`LstmRl`].
#[derive(Clone, Debug, PartialEq)]
pub struct LstmRlGrads {
    shape: LstmRl,
    /// Per layer (mlp.0 … mlp.6, ih, hh): `∂L/∂Wᵀ` (`[fan_in, fpad]`) and `∂L/∂b`.
    layers: LayerGrads,
}

impl LstmRlGrads {
    /// Zero gradients shaped like `model`.
    pub fn zeros(model: &LstmRl) -> LstmRlGrads {
        let shape = LstmRl::zeros(&model.cfg);
        let layers = params::zero_grads(&shape.layers);
        LstmRlGrads { shape, layers }
    }

    /// Gradient of the named tensor in PyTorch layout (see [`LstmRl::tensor`]).
    pub fn tensor(&self, name: &str) -> Option<Vec<f32>> {
        params::grad_tensor(&self.shape, &self.layers, name)
    }
}

/// LSTM-RL's scratch buffers inside a [`Workspace`]. Grows to the largest `(batch, humans)`
/// seen; no allocation afterwards. Row `b·N + t` of a `[B·N, ·]` buffer is sample `b`'s
/// step `t`; `Gp = pad16(4H)`, `Hp = pad16(H)`.
#[derive(Debug, Default)]
struct LstmRlScratch {
    /// `W_ih x_t + b_ih`, `[B·N, Gp]`.
    zx: Vec<f32>,
    /// One step's `z_t`, `[B, Gp]`.
    zt: Vec<f32>,
    /// Gates `i, f, g, o` after σ / tanh, `[B·N, Gp]`.
    gates: Vec<f32>,
    /// The hidden state entering step `t` (`h_{t−1}`, zero for `t = 0`), `[B·N, Hp]`.
    hin: Vec<f32>,
    /// `c_t`, `[B·N, Hp]`.
    cs: Vec<f32>,
    /// `tanh(c_t)`, `[B·N, Hp]`.
    tcs: Vec<f32>,
    /// The mlp's input `[S, h_N]`, `[B, S + H]`.
    jin: Vec<f32>,
    mlp: MlpScratch,
    /// `∂L/∂h_t` of the step being differentiated, `[B, Hp]`.
    dh: Vec<f32>,
    /// `∂L/∂c_t`, `[B, Hp]`.
    dc: Vec<f32>,
    /// `∂L/∂z_t`, `[B·N, Gp]`.
    dz: Vec<f32>,
    /// `c_0 = 0`, `[H]`.
    zeros: Vec<f32>,
    grads: Option<LstmRlGrads>,
}

impl ValueNet for LstmRl {
    crate::net::delegate_value_net!(LstmRl);
    fn tensor(&self, name: &str) -> Option<(Vec<usize>, Vec<f32>)> {
        Some((self.param_shape(name)?, self.param(name)?))
    }
    fn optimizer_to_bytes(&self, opt: &Sgd) -> Vec<u8> {
        crate::io::sgd_to_bytes(opt, self)
    }
    fn optimizer_from_bytes(&self, bytes: &[u8], source_name: &str) -> Result<Sgd, NnError> {
        crate::io::sgd_from_bytes(bytes, source_name, self, Self::KIND)
    }
}
