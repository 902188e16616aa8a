//! The CADRL value network (CrowdNav `cadrl.py`): one MLP scoring each (robot, human) row
//! alone, the sample's value being the worst (smallest) score over its humans.
//!
//! With `x_{b,i}` the row of human `i` in sample `b` (`N` humans, 13 features):
//!
//! ```text
//! v_{b,i} = mlp(x_{b,i})     Linear 13→150, ReLU, 150→100, ReLU, 100→100, ReLU, 100→1
//! V_b     = min_i v_{b,i}    (CrowdNav's decision rule; with N = 1, V_b = mlp(x_{b,0}))
//! L       = (1/B) Σ_b (V_b − y_b)²
//! ```
//!
//! `min` is differentiated as CrowdNav's `torch.min`: the gradient flows only to the row
//! `i*_b = argmin_i v_{b,i}` (the first one on ties). The backward pass therefore runs the
//! MLP again on just the `B` argmin rows (the same bits as in the full forward: a row's
//! output does not depend on the other rows) and backpropagates through those.

use std::path::Path;

use crate::config::CadrlConfig;
use crate::error::NnError;
use crate::io::{NetFile, net_from_bytes, net_to_bytes, read_file, write_atomic};
use crate::mlp::{self, MlpScratch};
use crate::model::{Layer, Sgd, fit};
use crate::net::{ValueNet, Workspace};
use crate::params::{self, LayerGrads, Params};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::SafeTensors;

/// PyTorch module names of CADRL's 4 linear layers (`value_network` is an `nn.Sequential`
/// with ReLUs at the odd indices), in the order used everywhere: initialisation,
/// checkpoints, [`Sgd`] slots, [`CadrlGrads`].
pub const CADRL_LAYER_NAMES: [&str; 4] = [
    "value_network.0",
    "value_network.2",
    "value_network.4",
    "value_network.6",
];

/// The CADRL value network's parameters (27,401 scalars with the default config).
///
/// Cheap to [`Clone`]; use [`Cadrl::copy_from`] to refresh a target network without
/// allocating.
#[derive(Clone, Debug, PartialEq)]
pub struct Cadrl {
    cfg: CadrlConfig,
    layers: Vec<Layer>,
}

impl Cadrl {
    fn zeros(cfg: &CadrlConfig) -> Cadrl {
        let [a, b, c] = cfg.mlp_dims;
        Cadrl {
            cfg: cfg.clone(),
            layers: mlp::stack(cfg.input_dim, &[a, b, c, 1]),
        }
    }

    /// A freshly initialised network, like PyTorch's `nn.Linear` default: every weight
    /// and bias entry of a layer with `fan_in` inputs is drawn from
    /// `U(−1/√fan_in, 1/√fan_in)`.
    ///
    /// Draw order (one `ChaCha8Rng::seed_from_u64(seed)` stream): layers in
    /// [`CADRL_LAYER_NAMES`] order; within a layer first the weight in PyTorch row-major
    /// order (`for out { for in { .. } }`), then the bias (`for out`). Each value is
    /// `rng.random_range(-bound..bound)` on `f32` with `bound = 1.0f32 / (fan_in as
    /// f32).sqrt()` (as [`crate::Sarl::new`]).
    ///
    /// # Panics
    /// If `cfg` fails [`CadrlConfig::validate`].
    pub fn new(cfg: &CadrlConfig, seed: u64) -> Cadrl {
        cfg.validate().expect("invalid CadrlConfig");
        let mut s = Cadrl::zeros(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for layer in &mut s.layers {
            layer.init_linear(&mut rng);
        }
        s
    }

    /// The configuration (layer sizes).
    pub fn config(&self) -> &CadrlConfig {
        &self.cfg
    }

    /// Number of trainable scalars (27,401 by default).
    pub fn num_params(&self) -> usize {
        self.cfg.num_params()
    }

    /// Overwrites `self` with `other`'s parameters without allocating.
    ///
    /// # Panics
    /// If the configurations differ.
    pub fn copy_from(&mut self, other: &Cadrl) {
        assert_eq!(self.cfg, other.cfg, "copy_from: configurations differ");
        params::copy_layers(&mut self.layers, &other.layers);
    }

    /// Tensor names in checkpoint order: `value_network.0.weight`, `value_network.0.bias`,
    /// …, `value_network.6.bias`.
    pub fn tensor_names() -> Vec<String> {
        CADRL_LAYER_NAMES
            .iter()
            .flat_map(|l| [format!("{l}.weight"), format!("{l}.bias")])
            .collect()
    }

    fn locate(name: &str) -> Option<(usize, bool)> {
        let (layer, kind) = name.rsplit_once('.')?;
        let l = CADRL_LAYER_NAMES.iter().position(|&n| n == layer)?;
        match kind {
            "weight" => Some((l, true)),
            "bias" => Some((l, false)),
            _ => None,
        }
    }

    /// PyTorch shape of a tensor: `[out, in]` for weights, `[out]` for biases.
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

    /// Value of each of `batch` samples: `V_b = min_i mlp(x_{b,i})`.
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
        let s = ws.scratch::<CadrlScratch>();
        self.forward_ws(input, batch, humans, s);
        out.copy_from_slice(&s.v[..batch]);
    }

    /// Scores every row, then each sample's minimum and its row into `s.v`, `s.arg`.
    fn forward_ws(&self, input: &[f32], bsz: usize, n: usize, s: &mut CadrlScratch) {
        let din = self.cfg.input_dim;
        mlp::forward(&self.layers, input, din, bsz * n, &mut s.mlp);
        fit(&mut s.v, bsz);
        if s.arg.len() < bsz {
            s.arg.resize(bsz, 0);
        }
        for b in 0..bsz {
            let (mut best, mut bv) = (b * n, s.mlp.out(&self.layers, b * n));
            for row in b * n + 1..(b + 1) * n {
                let v = s.mlp.out(&self.layers, row);
                if v < bv {
                    (best, bv) = (row, v);
                }
            }
            s.arg[b] = best;
            s.v[b] = bv;
        }
    }

    /// Loss and gradients without updating: forward, `L = mean_b (V_b − y_b)²`,
    /// backward (through each sample's argmin row only) into `grads`. Returns `L`.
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
        grads: &mut CadrlGrads,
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
        let s = ws.scratch::<CadrlScratch>();
        self.forward_ws(input, batch, humans, s);

        // The argmin rows, compacted, through the MLP again (same bits per row).
        let din = self.cfg.input_dim;
        fit(&mut s.sel, batch * din);
        for b in 0..batch {
            let row = s.arg[b];
            s.sel[b * din..(b + 1) * din].copy_from_slice(&input[row * din..(row + 1) * din]);
        }
        mlp::forward(&self.layers, &s.sel, din, batch, &mut s.mlp);

        // Loss and ∂L/∂V.
        let fp = self.layers[3].fpad;
        s.mlp.prepare_backward(&self.layers, batch);
        let dy = &mut s.mlp.d[3];
        let mut loss = 0.0f64;
        let scale = 2.0 / batch as f32;
        for (b, &y) in targets.iter().enumerate() {
            let d = s.v[b] - y;
            loss += (d as f64) * (d as f64);
            dy[b * fp] = scale * d;
        }
        mlp::backward(
            &self.layers,
            &s.sel,
            din,
            batch,
            &mut s.mlp,
            &mut grads.layers,
            false,
        );
        (loss / batch as f64) as f32
    }

    /// One optimisation step: [`Cadrl::gradients`] followed by one [`Sgd::update`] of the
    /// 8 tensors in slot order (`value_network.0.weight` as `Wᵀ`, `value_network.0.bias`,
    /// …, `value_network.6.bias`). Returns the loss before the update.
    pub fn train_step(
        &mut self,
        input: &[f32],
        batch: usize,
        humans: usize,
        targets: &[f32],
        opt: &mut Sgd,
        ws: &mut Workspace,
    ) -> f32 {
        let mut g = match ws.scratch::<CadrlScratch>().grads.take() {
            Some(g) if g.shape.cfg == self.cfg => g,
            _ => CadrlGrads::zeros(self),
        };
        let loss = self.gradients(input, batch, humans, targets, ws, &mut g);
        params::sgd_step::<8>(opt, &mut self.layers, &g.layers);
        ws.scratch::<CadrlScratch>().grads = Some(g);
        loss
    }

    /// The checkpoint as safetensors bytes: the 8 tensors and metadata
    /// `{"herd-cadrl-config": <CadrlConfig JSON>}`.
    pub fn to_bytes(&self) -> Vec<u8> {
        net_to_bytes(self)
    }

    /// Parses safetensors bytes. `source_name` (a path or description) is used in error
    /// messages. Validates the kind, names, dtype (F32), shapes and finiteness; a file
    /// without metadata (a PyTorch `state_dict`) has its sizes inferred from the shapes.
    pub fn from_bytes(bytes: &[u8], source_name: &str) -> Result<Cadrl, NnError> {
        net_from_bytes(bytes, source_name)
    }

    /// Writes the checkpoint atomically to `path`.
    pub fn save_safetensors(&self, path: impl AsRef<Path>) -> Result<(), NnError> {
        write_atomic(path.as_ref(), &self.to_bytes())
    }

    /// Reads a checkpoint written by [`Cadrl::save_safetensors`].
    pub fn load_safetensors(path: impl AsRef<Path>) -> Result<Cadrl, NnError> {
        let path = path.as_ref();
        Cadrl::from_bytes(&read_file(path)?, &path.display().to_string())
    }
}

impl Params for Cadrl {
    fn names(&self) -> Vec<String> {
        Cadrl::tensor_names()
    }
    fn layers(&self) -> &[Layer] {
        &self.layers
    }
    fn layers_mut(&mut self) -> &mut [Layer] {
        &mut self.layers
    }
    fn locate(&self, name: &str) -> Option<(usize, bool)> {
        Cadrl::locate(name)
    }
}

impl NetFile for Cadrl {
    type Config = CadrlConfig;
    const KIND: &'static str = "cadrl";
    const CONFIG_KEY: &'static str = "herd-cadrl-config";
    fn config(&self) -> &CadrlConfig {
        &self.cfg
    }
    fn infer_config(st: &SafeTensors<'_>, src: &str) -> Result<CadrlConfig, NnError> {
        let s = |n: &str| crate::io::shape_of(st, n, src);
        let w0 = s("value_network.0.weight")?;
        Ok(CadrlConfig {
            input_dim: w0[1],
            mlp_dims: [
                w0[0],
                s("value_network.2.weight")?[0],
                s("value_network.4.weight")?[0],
            ],
        })
    }
    fn validate(cfg: &CadrlConfig) -> Result<(), NnError> {
        cfg.validate()
    }
    fn zeros(cfg: &CadrlConfig) -> Cadrl {
        Cadrl::zeros(cfg)
    }
}

/// Gradients of the loss with respect to every parameter of a [`Cadrl`].
#[derive(Clone, Debug, PartialEq)]
pub struct CadrlGrads {
    shape: Cadrl,
    /// Per layer: `∂L/∂Wᵀ` (`[fan_in, fpad]`) and `∂L/∂b` (`[fpad]`).
    layers: LayerGrads,
}

impl CadrlGrads {
    /// Zero gradients shaped like `model`.
    pub fn zeros(model: &Cadrl) -> CadrlGrads {
        let shape = Cadrl::zeros(&model.cfg);
        let layers = params::zero_grads(&shape.layers);
        CadrlGrads { shape, layers }
    }

    /// Gradient of the named tensor in PyTorch layout (see [`Cadrl::tensor`]).
    pub fn tensor(&self, name: &str) -> Option<Vec<f32>> {
        params::grad_tensor(&self.shape, &self.layers, name)
    }
}

/// CADRL's scratch buffers inside a [`Workspace`]. Grows to the largest `(batch, humans)`
/// seen; no allocation afterwards.
#[derive(Debug, Default)]
struct CadrlScratch {
    mlp: MlpScratch,
    /// Per sample: `V_b`.
    v: Vec<f32>,
    /// Per sample: the row (`b·N + i`) of its minimum.
    arg: Vec<usize>,
    /// The argmin rows, `[batch, input_dim]`.
    sel: Vec<f32>,
    grads: Option<CadrlGrads>,
}

impl ValueNet for Cadrl {
    crate::net::delegate_value_net!(Cadrl);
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
