//! The SARL value network: parameters, forward pass, backward pass.
//!
//! With `x_{b,i}` the 13-feature row of human `i` in sample `b` (`N` humans):
//!
//! ```text
//! e_i  = relu(W12 · relu(W11 x_i + b11) + b12)                  (mlp1, 100)
//! h_i  = W22 · relu(W21 e_i + b21) + b22                        (mlp2, 50)
//! e_m  = (1/N) Σ_i e_i
//! s_i  = w43 · relu(W42 · relu(Wa e_i + Wb e_m + b41) + b42) + b43   (attention)
//! α    = softmax_i(s_i)          (computed as exp(s_i − max s) / Σ exp(s_j − max s))
//! c    = Σ_i α_i h_i                                             (50)
//! V    = mlp3([S, c]),  S = x_{b,0}[0..6]   (56→150→100→100→1, ReLU between)
//! ```
//!
//! `attention.0.weight = [Wa | Wb]` (columns 0..100 multiply `e_i`, 100..200 `e_m`);
//! the `Wb e_m + b41` term is computed once per sample and broadcast to its rows.
//!
//! Backward (loss `L = (1/B) Σ_b (V_b − y_b)²`, so `∂L/∂V_b = 2 (V_b − y_b) / B`) is the
//! exact reverse-mode derivative, including `∂s_i = α_i (∂α_i − Σ_j α_j ∂α_j)` through
//! the softmax and `∂e_i += ∂e_m / N` through the mean.
//!
//! Internal layout: all rows of all samples are batched into one row-major matrix per
//! layer (`B·N` rows), feature dimensions padded to multiples of 16 with zeros. Each
//! layer keeps its weight as `Wᵀ` (`[in, out_pad]`, used by the forward pass and
//! produced directly by the weight-gradient GEMM) plus a transposed copy `W`
//! (`[out, in_pad]`) for the input-gradient GEMM, refreshed after every update.

use crate::config::SarlConfig;
use crate::kernel::Gemm;
use crate::net::Workspace;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// PyTorch module names of the 11 linear layers, in the order used everywhere in
/// this crate (initialisation, checkpoints, [`Grads`]).
pub const LAYER_NAMES: [&str; 11] = [
    "mlp1.0",
    "mlp1.2",
    "mlp2.0",
    "mlp2.2",
    "attention.0",
    "attention.2",
    "attention.4",
    "mlp3.0",
    "mlp3.2",
    "mlp3.4",
    "mlp3.6",
];

const ATT0: usize = 4;

/// `x` rounded up to a multiple of 16 (the SIMD width of the GEMM's columns).
#[inline]
pub(crate) fn pad16(x: usize) -> usize {
    x.div_ceil(16) * 16
}

/// One linear layer `y = W x + b` in the internal padded layout.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Layer {
    pub fan_in: usize,
    pub fan_out: usize,
    /// `pad16(fan_out)`: row stride of `wt`, length of `b`.
    pub fpad: usize,
    /// Inputs `[0, split)` and `[split, fan_in)` get separate column blocks in `w`.
    pub split: usize,
    /// `pad16(split)`: width of the first column block of `w`.
    pub seg0: usize,
    /// Row stride of `w`: `seg0 + pad16(fan_in − split)`.
    pub ldw: usize,
    /// `Wᵀ`, `[fan_in, fpad]`; columns `fan_out..fpad` are zero.
    pub wt: Vec<f32>,
    /// Bias, `[fpad]`; entries `fan_out..` are zero.
    pub b: Vec<f32>,
    /// `W`, `[fan_out, ldw]`, derived from `wt` by [`Layer::refresh`].
    pub w: Vec<f32>,
}

impl Layer {
    /// An all-zero layer; `split` = `fan_in` for a plain layer (one column block).
    pub(crate) fn zeros(fan_in: usize, fan_out: usize, split: usize) -> Layer {
        let fpad = pad16(fan_out);
        let seg0 = pad16(split);
        let ldw = seg0 + pad16(fan_in - split);
        Layer {
            fan_in,
            fan_out,
            fpad,
            split,
            seg0,
            ldw,
            wt: vec![0.0; fan_in * fpad],
            b: vec![0.0; fpad],
            w: vec![0.0; fan_out * ldw],
        }
    }

    #[inline]
    fn wcol(&self, k: usize) -> usize {
        if k < self.split {
            k
        } else {
            self.seg0 + k - self.split
        }
    }

    /// Rebuilds the transposed copy `w` from `wt`.
    pub(crate) fn refresh(&mut self) {
        const T: usize = 16;
        for k0 in (0..self.fan_in).step_by(T) {
            let k1 = (k0 + T).min(self.fan_in);
            for f0 in (0..self.fan_out).step_by(T) {
                let f1 = (f0 + T).min(self.fan_out);
                for k in k0..k1 {
                    let col = self.wcol(k);
                    let row = &self.wt[k * self.fpad + f0..k * self.fpad + f1];
                    for (f, &v) in (f0..f1).zip(row) {
                        self.w[f * self.ldw + col] = v;
                    }
                }
            }
        }
    }

    /// `torch.nn.Linear`'s default initialisation: the weight in PyTorch row-major order
    /// (`for out { for in { .. } }`), then the bias, each entry
    /// `rng.random_range(-bound..bound)` with `bound = 1.0f32 / (fan_in as f32).sqrt()`.
    pub(crate) fn init_linear(&mut self, rng: &mut ChaCha8Rng) {
        let bound = 1.0f32 / (self.fan_in as f32).sqrt();
        self.init_weight(rng, bound);
        self.init_bias(rng, bound);
        self.refresh();
    }

    /// Draws the weight in PyTorch row-major order from `U(−bound, bound)` (no refresh).
    pub(crate) fn init_weight(&mut self, rng: &mut ChaCha8Rng, bound: f32) {
        for o in 0..self.fan_out {
            for i in 0..self.fan_in {
                *self.weight_mut(o, i) = rng.random_range(-bound..bound);
            }
        }
    }

    /// Draws the bias from `U(−bound, bound)`.
    pub(crate) fn init_bias(&mut self, rng: &mut ChaCha8Rng, bound: f32) {
        for o in 0..self.fan_out {
            self.b[o] = rng.random_range(-bound..bound);
        }
    }

    #[inline]
    pub(crate) fn weight_mut(&mut self, out: usize, inp: usize) -> &mut f32 {
        &mut self.wt[inp * self.fpad + out]
    }
}

/// The SARL value network's parameters (96,502 scalars with the default config).
///
/// Cheap to [`Clone`]; use [`Sarl::copy_from`] to refresh a target network without
/// allocating.
#[derive(Clone, Debug, PartialEq)]
pub struct Sarl {
    pub(crate) cfg: SarlConfig,
    pub(crate) layers: Vec<Layer>,
}

impl Sarl {
    /// All-zero parameters for `cfg` (used by loaders).
    pub(crate) fn zeros(cfg: &SarlConfig) -> Sarl {
        let e = cfg.mlp1_dims[1];
        let layers = cfg
            .layer_shapes()
            .iter()
            .enumerate()
            .map(|(l, &(i, o))| Layer::zeros(i, o, if l == ATT0 { e } else { i }))
            .collect();
        Sarl {
            cfg: cfg.clone(),
            layers,
        }
    }

    /// A freshly initialised network, like PyTorch's `nn.Linear` default:
    /// every weight and bias entry of a layer with `fan_in` inputs is drawn from
    /// `U(−1/√fan_in, 1/√fan_in)`.
    ///
    /// Draw order (one `ChaCha8Rng::seed_from_u64(seed)` stream): layers in
    /// [`LAYER_NAMES`] order; within a layer first the weight in PyTorch row-major
    /// order (`for out { for in { .. } }`), then the bias (`for out`). Each value is
    /// `rng.random_range(-bound..bound)` on `f32` with `bound = 1.0f32 / (fan_in as
    /// f32).sqrt()`.
    ///
    /// # Panics
    /// If `cfg` fails [`SarlConfig::validate`].
    pub fn new(cfg: &SarlConfig, seed: u64) -> Sarl {
        cfg.validate().expect("invalid SarlConfig");
        let mut s = Sarl::zeros(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for layer in &mut s.layers {
            layer.init_linear(&mut rng);
        }
        s
    }

    /// The configuration (layer sizes).
    pub fn config(&self) -> &SarlConfig {
        &self.cfg
    }

    /// Number of trainable scalars (96,502 by default).
    pub fn num_params(&self) -> usize {
        self.cfg.num_params()
    }

    /// Overwrites `self` with `other`'s parameters without allocating.
    ///
    /// # Panics
    /// If the configurations differ.
    pub fn copy_from(&mut self, other: &Sarl) {
        assert_eq!(self.cfg, other.cfg, "copy_from: configurations differ");
        for (d, s) in self.layers.iter_mut().zip(&other.layers) {
            d.wt.copy_from_slice(&s.wt);
            d.b.copy_from_slice(&s.b);
            d.w.copy_from_slice(&s.w);
        }
    }

    /// Tensor names in checkpoint order: `mlp1.0.weight`, `mlp1.0.bias`, ….
    pub fn tensor_names() -> Vec<String> {
        LAYER_NAMES
            .iter()
            .flat_map(|l| [format!("{l}.weight"), format!("{l}.bias")])
            .collect()
    }

    /// Resolves `name` to (layer index, is_weight).
    pub(crate) fn locate(name: &str) -> Option<(usize, bool)> {
        let (layer, kind) = name.rsplit_once('.')?;
        let l = LAYER_NAMES.iter().position(|&n| n == layer)?;
        match kind {
            "weight" => Some((l, true)),
            "bias" => Some((l, false)),
            _ => None,
        }
    }

    /// PyTorch shape of a tensor: `[out, in]` for weights, `[out]` for biases.
    pub fn tensor_shape(&self, name: &str) -> Option<Vec<usize>> {
        let (l, is_w) = Self::locate(name)?;
        let layer = &self.layers[l];
        Some(if is_w {
            vec![layer.fan_out, layer.fan_in]
        } else {
            vec![layer.fan_out]
        })
    }

    /// A copy of a tensor in PyTorch layout (weights row-major `[out, in]`).
    pub fn tensor(&self, name: &str) -> Option<Vec<f32>> {
        let (l, is_w) = Self::locate(name)?;
        Some(export(
            &self.layers[l],
            &self.layers[l].wt,
            &self.layers[l].b,
            is_w,
        ))
    }

    /// Overwrites a tensor from PyTorch layout data. Returns `false` (and changes
    /// nothing) if the name is unknown or the length is wrong.
    pub fn set_tensor(&mut self, name: &str, data: &[f32]) -> bool {
        let Some((l, is_w)) = Self::locate(name) else {
            return false;
        };
        let layer = &mut self.layers[l];
        if is_w {
            if data.len() != layer.fan_in * layer.fan_out {
                return false;
            }
            for o in 0..layer.fan_out {
                for i in 0..layer.fan_in {
                    *layer.weight_mut(o, i) = data[o * layer.fan_in + i];
                }
            }
            layer.refresh();
        } else {
            if data.len() != layer.fan_out {
                return false;
            }
            layer.b[..layer.fan_out].copy_from_slice(data);
        }
        true
    }
}

impl crate::params::Params for Sarl {
    fn names(&self) -> Vec<String> {
        Sarl::tensor_names()
    }
    fn layers(&self) -> &[Layer] {
        &self.layers
    }
    fn layers_mut(&mut self) -> &mut [Layer] {
        &mut self.layers
    }
    fn locate(&self, name: &str) -> Option<(usize, bool)> {
        Sarl::locate(name)
    }
}

/// Exports a (wt, b)-layout pair to PyTorch layout.
pub(crate) fn export(layer: &Layer, wt: &[f32], b: &[f32], is_w: bool) -> Vec<f32> {
    if is_w {
        let mut v = Vec::with_capacity(layer.fan_in * layer.fan_out);
        for o in 0..layer.fan_out {
            for i in 0..layer.fan_in {
                v.push(wt[i * layer.fpad + o]);
            }
        }
        v
    } else {
        b[..layer.fan_out].to_vec()
    }
}

/// Imports PyTorch-layout data into (wt, b)-layout storage.
pub(crate) fn import(layer: &Layer, wt: &mut [f32], b: &mut [f32], is_w: bool, data: &[f32]) {
    if is_w {
        for o in 0..layer.fan_out {
            for i in 0..layer.fan_in {
                wt[i * layer.fpad + o] = data[o * layer.fan_in + i];
            }
        }
    } else {
        b[..layer.fan_out].copy_from_slice(data);
    }
}

/// Gradients of the loss with respect to every parameter (same shapes as [`Sarl`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Grads {
    pub(crate) shape: Sarl,
    /// Per layer: `∂L/∂Wᵀ` (`[fan_in, fpad]`) and `∂L/∂b` (`[fpad]`).
    pub(crate) layers: Vec<(Vec<f32>, Vec<f32>)>,
}

impl Grads {
    /// Zero gradients shaped like `model`.
    pub fn zeros(model: &Sarl) -> Grads {
        let shape = Sarl::zeros(&model.cfg);
        let layers = shape
            .layers
            .iter()
            .map(|l| (vec![0.0; l.wt.len()], vec![0.0; l.b.len()]))
            .collect();
        Grads { shape, layers }
    }

    /// Gradient of the named tensor in PyTorch layout (see [`Sarl::tensor`]).
    pub fn tensor(&self, name: &str) -> Option<Vec<f32>> {
        let (l, is_w) = Sarl::locate(name)?;
        let (dwt, db) = &self.layers[l];
        Some(export(&self.shape.layers[l], dwt, db, is_w))
    }
}

/// SARL's scratch buffers inside a [`Workspace`]. Grows to the largest `(batch, humans)`
/// seen; no allocation afterwards.
#[derive(Debug, Default)]
pub(crate) struct SarlScratch {
    // forward activations
    x1: Vec<f32>,
    e: Vec<f32>,
    x3: Vec<f32>,
    h: Vec<f32>,
    em: Vec<f32>,
    pm: Vec<f32>,
    x5: Vec<f32>,
    x6: Vec<f32>,
    sc: Vec<f32>,
    att: Vec<f32>,
    jin: Vec<f32>,
    m1: Vec<f32>,
    m2: Vec<f32>,
    m3: Vec<f32>,
    v: Vec<f32>,
    // backward
    dv: Vec<f32>,
    dm3: Vec<f32>,
    dm2: Vec<f32>,
    dm1: Vec<f32>,
    dj: Vec<f32>,
    dh: Vec<f32>,
    datt: Vec<f32>,
    dsc: Vec<f32>,
    dx6: Vec<f32>,
    dx5: Vec<f32>,
    dpm: Vec<f32>,
    de: Vec<f32>,
    dem: Vec<f32>,
    dx3: Vec<f32>,
    dx1: Vec<f32>,
    grads: Option<Grads>,
}

/// Grows `v` to at least `len` entries (never shrinks: scratch keeps its largest size).
#[inline]
pub(crate) fn fit(v: &mut Vec<f32>, len: usize) {
    if v.len() < len {
        v.resize(len, 0.0);
    }
}

impl SarlScratch {
    fn ensure_forward(&mut self, m: &Sarl, r: usize, b: usize) {
        let l = &m.layers;
        fit(&mut self.x1, r * l[0].fpad);
        fit(&mut self.e, r * l[1].fpad);
        fit(&mut self.x3, r * l[2].fpad);
        fit(&mut self.h, r * l[3].fpad);
        fit(&mut self.em, b * l[1].fpad);
        fit(&mut self.pm, b * l[4].fpad);
        fit(&mut self.x5, r * l[4].fpad);
        fit(&mut self.x6, r * l[5].fpad);
        fit(&mut self.sc, r * l[6].fpad);
        fit(&mut self.att, r);
        fit(&mut self.jin, b * l[7].fan_in);
        fit(&mut self.m1, b * l[7].fpad);
        fit(&mut self.m2, b * l[8].fpad);
        fit(&mut self.m3, b * l[9].fpad);
        fit(&mut self.v, b * l[10].fpad);
    }

    fn ensure_backward(&mut self, m: &Sarl, r: usize, b: usize) {
        let l = &m.layers;
        fit(&mut self.dv, b * l[10].fpad);
        fit(&mut self.dm3, b * l[10].ldw);
        fit(&mut self.dm2, b * l[9].ldw);
        fit(&mut self.dm1, b * l[8].ldw);
        fit(&mut self.dj, b * l[7].ldw);
        fit(&mut self.dh, r * l[3].fpad);
        fit(&mut self.datt, r);
        fit(&mut self.dsc, r * l[6].fpad);
        fit(&mut self.dx6, r * l[6].ldw);
        fit(&mut self.dx5, r * l[5].ldw);
        fit(&mut self.dpm, b * l[4].fpad);
        fit(&mut self.de, r * l[4].seg0);
        fit(&mut self.dem, b * (l[4].ldw - l[4].seg0));
        fit(&mut self.dx3, r * l[3].ldw);
        fit(&mut self.dx1, r * l[1].ldw);
    }
}

/// `e^x` for `x <= 0` from IEEE basic operations only (no libm, no FMA), so it gives
/// the same bits on every machine. Computed in f64 (`x = k·ln2 + r`, `|r| <= ln2/2`,
/// degree-11 Taylor polynomial for `e^r`, scaled by `2^k`), then rounded to f32;
/// relative error before the final rounding is below 1e-15.
#[inline]
pub(crate) fn exp_det(x: f32) -> f32 {
    if x.is_nan() {
        return x;
    }
    let x = x as f64;
    if x < -104.0 {
        return 0.0;
    }
    let k = (x * std::f64::consts::LOG2_E).round();
    let r = x - k * std::f64::consts::LN_2;
    let mut p = 1.0 / 39_916_800.0; // 1/11!
    for d in [
        3_628_800.0,
        362_880.0,
        40_320.0,
        5_040.0,
        720.0,
        120.0,
        24.0,
        6.0,
        2.0,
        1.0,
        1.0,
    ] {
        p = p * r + 1.0 / d;
    }
    // k is in [-151, 1]: 2^k is a normal f64.
    let scale = f64::from_bits(((k as i64 + 1023) as u64) << 52);
    (p * scale) as f32
}

/// `out[j] = Σ_r d[r·ld + j]` for `j < ld`, summed in increasing `r`.
#[inline]
pub(crate) fn colsum(d: &[f32], rows: usize, ld: usize, out: &mut [f32]) {
    let out = &mut out[..ld];
    out.fill(0.0);
    for row in d[..rows * ld].chunks_exact(ld) {
        for (o, &x) in out.iter_mut().zip(row) {
            *o += x;
        }
    }
}

impl Sarl {
    fn check_input(&self, input: &[f32], batch: usize, humans: usize) {
        assert!(humans >= 1, "need at least one human per sample");
        assert_eq!(
            input.len(),
            batch * humans * self.cfg.input_dim,
            "input must be batch × humans × input_dim"
        );
    }

    /// Value of each of `batch` samples.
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
        let ws = ws.scratch::<SarlScratch>();
        self.forward_ws(input, batch, humans, ws);
        let fp = self.layers[10].fpad;
        for (b, o) in out.iter_mut().enumerate() {
            *o = ws.v[b * fp];
        }
    }

    /// Like [`Sarl::forward`], and also writes the attention weights `α` to
    /// `attention`: `[batch, humans]`, each sample's row sums to 1.
    pub fn forward_with_attention(
        &self,
        input: &[f32],
        batch: usize,
        humans: usize,
        ws: &mut Workspace,
        out: &mut [f32],
        attention: &mut [f32],
    ) {
        assert_eq!(
            attention.len(),
            batch * humans,
            "attention must be batch × humans"
        );
        self.forward(input, batch, humans, ws, out);
        attention.copy_from_slice(&ws.scratch::<SarlScratch>().att[..batch * humans]);
    }

    /// Forward pass leaving every activation in `ws`.
    fn forward_ws(&self, input: &[f32], bsz: usize, n: usize, ws: &mut SarlScratch) {
        let r = bsz * n;
        if r == 0 {
            return;
        }
        ws.ensure_forward(self, r, bsz);
        let l = &self.layers;
        let din = self.cfg.input_dim;

        // mlp1 and mlp2, all rows at once.
        let (l0, l1, l2, l3) = (&l[0], &l[1], &l[2], &l[3]);
        Gemm::nn(r, l0.fpad, din, din, l0.fpad, l0.fpad)
            .relu(true)
            .run(input, &l0.wt, &mut ws.x1, Some(&l0.b));
        Gemm::nn(r, l1.fpad, l1.fan_in, l0.fpad, l1.fpad, l1.fpad)
            .relu(true)
            .run(&ws.x1, &l1.wt, &mut ws.e, Some(&l1.b));
        Gemm::nn(r, l2.fpad, l2.fan_in, l1.fpad, l2.fpad, l2.fpad)
            .relu(true)
            .run(&ws.e, &l2.wt, &mut ws.x3, Some(&l2.b));
        Gemm::nn(r, l3.fpad, l3.fan_in, l2.fpad, l3.fpad, l3.fpad).run(
            &ws.x3,
            &l3.wt,
            &mut ws.h,
            Some(&l3.b),
        );

        // e_m: per-sample mean of e_i.
        let fe = l1.fpad;
        let inv_n = 1.0 / n as f32;
        for b in 0..bsz {
            let em = &mut ws.em[b * fe..(b + 1) * fe];
            em.copy_from_slice(&ws.e[b * n * fe..(b * n + 1) * fe]);
            for i in 1..n {
                let row = &ws.e[(b * n + i) * fe..(b * n + i + 1) * fe];
                for (m, &x) in em.iter_mut().zip(row) {
                    *m += x;
                }
            }
            for m in em.iter_mut() {
                *m *= inv_n;
            }
        }

        // attention.0 = relu(Wa e_i + (Wb e_m + b)), the bracket once per sample.
        let l4 = &l[ATT0];
        let f4 = l4.fpad;
        let split = l4.split;
        Gemm::nn(bsz, f4, l4.fan_in - split, fe, f4, f4).run(
            &ws.em,
            &l4.wt[split * f4..],
            &mut ws.pm,
            Some(&l4.b),
        );
        for b in 0..bsz {
            let pm = &ws.pm[b * f4..(b + 1) * f4];
            for i in 0..n {
                ws.x5[(b * n + i) * f4..(b * n + i + 1) * f4].copy_from_slice(pm);
            }
        }
        Gemm::nn(r, f4, split, fe, f4, f4).acc().relu(true).run(
            &ws.e,
            &l4.wt[..split * f4],
            &mut ws.x5,
            None,
        );
        let (l5, l6) = (&l[5], &l[6]);
        Gemm::nn(r, l5.fpad, l5.fan_in, f4, l5.fpad, l5.fpad)
            .relu(true)
            .run(&ws.x5, &l5.wt, &mut ws.x6, Some(&l5.b));
        Gemm::nn(r, l6.fpad, l6.fan_in, l5.fpad, l6.fpad, l6.fpad).run(
            &ws.x6,
            &l6.wt,
            &mut ws.sc,
            Some(&l6.b),
        );

        // softmax over humans, weighted sum of h, mlp3 input [S, c].
        let f6 = l6.fpad;
        let f3 = l3.fpad;
        let hdim = l3.fan_out;
        let sdim = self.cfg.self_state_dim;
        let l7 = &l[7];
        let ldj = l7.fan_in;
        for b in 0..bsz {
            let mut mx = f32::NEG_INFINITY;
            for i in 0..n {
                mx = mx.max(ws.sc[(b * n + i) * f6]);
            }
            let mut sum = 0.0f32;
            for i in 0..n {
                let x = exp_det(ws.sc[(b * n + i) * f6] - mx);
                ws.att[b * n + i] = x;
                sum += x;
            }
            let inv = 1.0 / sum;
            for a in &mut ws.att[b * n..(b + 1) * n] {
                *a *= inv;
            }
            let j = &mut ws.jin[b * ldj..(b + 1) * ldj];
            j[..sdim].copy_from_slice(&input[b * n * din..b * n * din + sdim]);
            let c = &mut j[sdim..sdim + hdim];
            c.fill(0.0);
            for i in 0..n {
                let a = ws.att[b * n + i];
                let h = &ws.h[(b * n + i) * f3..(b * n + i) * f3 + hdim];
                for (c, &h) in c.iter_mut().zip(h) {
                    *c += a * h;
                }
            }
        }

        // mlp3 on the per-sample joint state.
        let (l8, l9, l10) = (&l[8], &l[9], &l[10]);
        Gemm::nn(bsz, l7.fpad, ldj, ldj, l7.fpad, l7.fpad)
            .relu(true)
            .run(&ws.jin, &l7.wt, &mut ws.m1, Some(&l7.b));
        Gemm::nn(bsz, l8.fpad, l8.fan_in, l7.fpad, l8.fpad, l8.fpad)
            .relu(true)
            .run(&ws.m1, &l8.wt, &mut ws.m2, Some(&l8.b));
        Gemm::nn(bsz, l9.fpad, l9.fan_in, l8.fpad, l9.fpad, l9.fpad)
            .relu(true)
            .run(&ws.m2, &l9.wt, &mut ws.m3, Some(&l9.b));
        Gemm::nn(bsz, l10.fpad, l10.fan_in, l9.fpad, l10.fpad, l10.fpad).run(
            &ws.m3,
            &l10.wt,
            &mut ws.v,
            Some(&l10.b),
        );
    }

    /// Loss and gradients without updating: forward, `L = mean_b (V_b − y_b)²`,
    /// backward into `grads`. Returns `L`.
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
        grads: &mut Grads,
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
        let ws = ws.scratch::<SarlScratch>();
        self.forward_ws(input, batch, humans, ws);
        self.backward_ws(input, batch, humans, targets, ws, grads)
    }

    /// One optimisation step: [`Sarl::gradients`] followed by [`Sgd::step`]. Returns
    /// the loss before the update.
    pub fn train_step(
        &mut self,
        input: &[f32],
        batch: usize,
        humans: usize,
        targets: &[f32],
        opt: &mut Sgd,
        ws: &mut Workspace,
    ) -> f32 {
        let mut g = match ws.scratch::<SarlScratch>().grads.take() {
            Some(g) if g.shape.cfg == self.cfg => g,
            _ => Grads::zeros(self),
        };
        let loss = self.gradients(input, batch, humans, targets, ws, &mut g);
        opt.step(self, &g);
        ws.scratch::<SarlScratch>().grads = Some(g);
        loss
    }

    fn backward_ws(
        &self,
        input: &[f32],
        bsz: usize,
        n: usize,
        targets: &[f32],
        ws: &mut SarlScratch,
        g: &mut Grads,
    ) -> f32 {
        let r = bsz * n;
        ws.ensure_backward(self, r, bsz);
        let l = &self.layers;
        let gl = &mut g.layers;
        let din = self.cfg.input_dim;

        // Loss and ∂L/∂V.
        let f10 = l[10].fpad;
        ws.dv[..bsz * f10].fill(0.0);
        let mut loss = 0.0f64;
        let scale = 2.0 / bsz as f32;
        for (b, &y) in targets.iter().enumerate() {
            let d = ws.v[b * f10] - y;
            loss += (d as f64) * (d as f64);
            ws.dv[b * f10] = scale * d;
        }
        let loss = (loss / bsz as f64) as f32;

        // Dense layer backward: dWᵀ = Xᵀ dY, db = colsum dY, dX = dY W.
        macro_rules! dense_back {
            ($li:expr, $x:expr, $ldx:expr, $rows:expr, $dy:expr) => {{
                let layer = &l[$li];
                let (dwt, db) = &mut gl[$li];
                Gemm::tn(
                    layer.fan_in,
                    layer.fpad,
                    $rows,
                    $ldx,
                    layer.fpad,
                    layer.fpad,
                )
                .run($x, $dy, dwt, None);
                colsum($dy, $rows, layer.fpad, db);
            }};
        }
        // dX = (dY W) ⊙ [A > 0] with A the ReLU output feeding the layer.
        macro_rules! dx {
            ($li:expr, $rows:expr, $dy:expr, $dx:expr, $mask:expr) => {{
                let layer = &l[$li];
                Gemm::nn(
                    $rows,
                    layer.ldw,
                    layer.fan_out,
                    layer.fpad,
                    layer.ldw,
                    layer.ldw,
                )
                .run_masked($dy, &layer.w, $dx, $mask, layer.ldw);
            }};
        }

        // mlp3.
        dense_back!(10, &ws.m3, l[9].fpad, bsz, &ws.dv);
        dx!(10, bsz, &ws.dv, &mut ws.dm3, &ws.m3);
        dense_back!(9, &ws.m2, l[8].fpad, bsz, &ws.dm3);
        dx!(9, bsz, &ws.dm3, &mut ws.dm2, &ws.m2);
        dense_back!(8, &ws.m1, l[7].fpad, bsz, &ws.dm2);
        dx!(8, bsz, &ws.dm2, &mut ws.dm1, &ws.m1);
        let ldj = l[7].fan_in;
        dense_back!(7, &ws.jin, ldj, bsz, &ws.dm1);
        {
            let l7 = &l[7];
            Gemm::nn(bsz, l7.ldw, l7.fan_out, l7.fpad, l7.ldw, l7.ldw)
                .run(&ws.dm1, &l7.w, &mut ws.dj, None);
        }

        // Weighted sum and softmax.
        let sdim = self.cfg.self_state_dim;
        let f3 = l[3].fpad;
        let hdim = l[3].fan_out;
        let f6 = l[6].fpad;
        let ldj_pad = l[7].ldw;
        ws.dsc[..r * f6].fill(0.0);
        for b in 0..bsz {
            let dc = &ws.dj[b * ldj_pad + sdim..b * ldj_pad + sdim + hdim];
            let mut dot = 0.0f32;
            for i in 0..n {
                let ri = b * n + i;
                let a = ws.att[ri];
                let h = &ws.h[ri * f3..ri * f3 + hdim];
                let dh = &mut ws.dh[ri * f3..(ri + 1) * f3];
                let mut da = 0.0f32;
                for k in 0..hdim {
                    dh[k] = a * dc[k];
                    da += dc[k] * h[k];
                }
                dh[hdim..].fill(0.0);
                ws.datt[ri] = da;
                dot += a * da;
            }
            for i in 0..n {
                let ri = b * n + i;
                ws.dsc[ri * f6] = ws.att[ri] * (ws.datt[ri] - dot);
            }
        }

        // attention.4, attention.2.
        dense_back!(6, &ws.x6, l[5].fpad, r, &ws.dsc);
        dx!(6, r, &ws.dsc, &mut ws.dx6, &ws.x6);
        dense_back!(5, &ws.x5, l[4].fpad, r, &ws.dx6);
        dx!(5, r, &ws.dx6, &mut ws.dx5, &ws.x5);

        // attention.0 on [e_i, e_m]: dG = dx5.
        let l4 = &l[ATT0];
        let f4 = l4.fpad;
        let fe = l[1].fpad;
        let split = l4.split;
        {
            let (dwt, db) = &mut gl[ATT0];
            let (dwa, dwb) = dwt.split_at_mut(split * f4);
            Gemm::tn(split, f4, r, fe, f4, f4).run(&ws.e, &ws.dx5, dwa, None);
            for b in 0..bsz {
                let dpm = &mut ws.dpm[b * f4..(b + 1) * f4];
                dpm.copy_from_slice(&ws.dx5[b * n * f4..(b * n + 1) * f4]);
                for i in 1..n {
                    let row = &ws.dx5[(b * n + i) * f4..(b * n + i + 1) * f4];
                    for (d, &x) in dpm.iter_mut().zip(row) {
                        *d += x;
                    }
                }
            }
            Gemm::tn(l4.fan_in - split, f4, bsz, fe, f4, f4).run(&ws.em, &ws.dpm, dwb, None);
            colsum(&ws.dpm, bsz, f4, db);
        }
        let seg0 = l4.seg0;
        let seg1 = l4.ldw - seg0;
        Gemm::nn(r, seg0, l4.fan_out, f4, l4.ldw, seg0).run(&ws.dx5, &l4.w, &mut ws.de, None);
        Gemm::nn(bsz, seg1, l4.fan_out, f4, l4.ldw, seg1).run(
            &ws.dpm,
            &l4.w[seg0..],
            &mut ws.dem,
            None,
        );
        let inv_n = 1.0 / n as f32;
        for b in 0..bsz {
            let dem = &ws.dem[b * seg1..b * seg1 + fe];
            for i in 0..n {
                let row = &mut ws.de[(b * n + i) * fe..(b * n + i + 1) * fe];
                for (d, &x) in row.iter_mut().zip(dem) {
                    *d += x * inv_n;
                }
            }
        }

        // mlp2.
        dense_back!(3, &ws.x3, l[2].fpad, r, &ws.dh);
        dx!(3, r, &ws.dh, &mut ws.dx3, &ws.x3);
        dense_back!(2, &ws.e, fe, r, &ws.dx3);
        {
            let l2 = &l[2];
            Gemm::nn(r, l2.ldw, l2.fan_out, l2.fpad, l2.ldw, fe)
                .acc()
                .run_masked(&ws.dx3, &l2.w, &mut ws.de, &ws.e, fe);
        }

        // mlp1.
        dense_back!(1, &ws.x1, l[0].fpad, r, &ws.de);
        dx!(1, r, &ws.de, &mut ws.dx1, &ws.x1);
        dense_back!(0, input, din, r, &ws.dx1);
        loss
    }
}

/// Stochastic gradient descent with momentum, exactly as `torch.optim.SGD` with
/// `dampening = 0`, `nesterov = False`, `weight_decay = 0`:
///
/// ```text
/// buf = g                      (first step)
/// buf = momentum · buf + g     (later steps; f32 multiply then add, unfused)
/// p   = p − lr · buf           (f32 multiply then subtract, unfused)
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Sgd {
    /// Learning rate.
    pub lr: f32,
    /// Momentum factor (CrowdNav uses 0.9).
    pub momentum: f32,
    /// Momentum buffers per parameter tensor in the network's own layout (SARL: `wt`, `b`
    /// of each layer in turn); `None` before the first step.
    pub(crate) state: Option<Vec<Vec<f32>>>,
    /// Number of steps taken.
    pub(crate) steps: u64,
}

impl Sgd {
    /// A fresh optimiser (no momentum state yet).
    pub fn new(lr: f32, momentum: f32) -> Sgd {
        Sgd {
            lr,
            momentum,
            state: None,
            steps: 0,
        }
    }

    /// Number of [`Sgd::step`] calls so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Momentum buffer of the named tensor in PyTorch layout; `None` before the
    /// first step or for an unknown name.
    pub fn momentum_buffer(&self, model: &Sarl, name: &str) -> Option<Vec<f32>> {
        let (l, is_w) = Sarl::locate(name)?;
        let state = self.state.as_ref()?;
        Some(export(
            &model.layers[l],
            &state[2 * l],
            &state[2 * l + 1],
            is_w,
        ))
    }

    /// Applies one update to `model` using `grads`.
    ///
    /// # Panics
    /// If `grads` or the momentum state belong to another configuration.
    pub fn step(&mut self, model: &mut Sarl, grads: &Grads) {
        assert_eq!(
            grads.shape.cfg, model.cfg,
            "grads made for another configuration"
        );
        // The 22 tensors `wt`, `b` of each layer in turn (allocation-free).
        crate::params::sgd_step::<22>(self, &mut model.layers, &grads.layers);
    }

    /// One update of any network's parameter tensors by their gradients (same shapes, same
    /// order every call; the layout is the network's own): the formula of [`Sgd`].
    ///
    /// # Panics
    /// If the tensors do not match the momentum state's (another network's optimiser).
    pub fn update(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]]) {
        assert_eq!(
            params.len(),
            grads.len(),
            "one gradient per parameter tensor"
        );
        let (lr, mom) = (self.lr, self.momentum);
        // A momentum value below `tiny` moves no parameter (lr·b is subnormal, far below any
        // weight's ulp) but costs a microcode assist on every multiply: with dead ReLUs, about
        // a tenth of the buffers decay through the subnormals, which made this update a fifth
        // of a train step. Such values are set to zero; the parameters get the same bits.
        let tiny = f32::MIN_POSITIVE / lr.abs().min(1.0);
        let flush = |b: f32| if b.abs() < tiny { 0.0 } else { b };
        match &mut self.state {
            None => {
                let state = grads
                    .iter()
                    .map(|g| g.iter().map(|&b| flush(b)).collect())
                    .collect();
                self.state = Some(state);
            }
            Some(state) => {
                assert_eq!(
                    state.len(),
                    grads.len(),
                    "momentum state of another network"
                );
                for (buf, g) in state.iter_mut().zip(grads) {
                    assert_eq!(
                        buf.len(),
                        g.len(),
                        "momentum state of another configuration"
                    );
                    for (b, &g) in buf.iter_mut().zip(g.iter()) {
                        *b = flush(mom * *b + g);
                    }
                }
            }
        }
        let state = self.state.as_ref().expect("state set above");
        for (p, buf) in params.iter_mut().zip(state) {
            assert_eq!(
                p.len(),
                buf.len(),
                "parameter tensor of another configuration"
            );
            for (p, &b) in p.iter_mut().zip(buf) {
                *p -= lr * b;
            }
        }
        self.steps += 1;
    }

    /// The momentum buffer of parameter tensor `index` (in the order given to
    /// [`Sgd::update`], the network's own layout); `None` before the first step.
    pub fn buffer(&self, index: usize) -> Option<&[f32]> {
        self.state.as_ref()?.get(index).map(|b| b.as_slice())
    }

    /// Restores the momentum buffers (the order and layout of [`Sgd::update`]'s tensors):
    /// for loaders of checkpoints.
    pub fn set_buffers(&mut self, buffers: Option<Vec<Vec<f32>>>) {
        self.state = buffers;
    }

    /// Sets the number of steps taken (for loaders of checkpoints).
    pub fn set_steps(&mut self, steps: u64) {
        self.steps = steps;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-computed two steps: p = 1, g1 = 0.5, g2 = −0.25, lr = 0.1, momentum 0.9.
    /// Step 1: buf = 0.5, p = 1 − 0.05 = 0.95. Step 2: buf = 0.45 − 0.25 = 0.2,
    /// p = 0.95 − 0.02 = 0.93.
    #[test]
    fn sgd_momentum_two_steps_by_hand() {
        let cfg = SarlConfig::default();
        let mut m = Sarl::zeros(&cfg);
        m.layers[0].b[0] = 1.0;
        let mut g = Grads::zeros(&m);
        let mut opt = Sgd::new(0.1, 0.9);
        g.layers[0].1[0] = 0.5;
        opt.step(&mut m, &g);
        assert!((m.layers[0].b[0] - 0.95).abs() < 1e-7);
        assert_eq!(m.layers[0].b[0], 1.0f32 - 0.1f32 * 0.5f32);
        g.layers[0].1[0] = -0.25;
        opt.step(&mut m, &g);
        let buf = 0.9f32 * 0.5f32 + -0.25f32;
        assert!((buf - 0.2).abs() < 1e-7);
        assert_eq!(m.layers[0].b[0], (1.0f32 - 0.1f32 * 0.5f32) - 0.1f32 * buf);
        assert!((m.layers[0].b[0] - 0.93).abs() < 1e-6);
        // Untouched parameters stay zero, padding stays zero.
        assert!(m.layers[0].b[1..].iter().all(|&x| x == 0.0));
        assert_eq!(opt.steps(), 2);
    }

    /// Regression: momentum buffers of units whose gradient had become zero decayed through
    /// the subnormal floats, and the assists made `Sgd::step` a fifth of a train step. They
    /// are now flushed to zero; the parameters keep the bits of the plain update.
    #[test]
    fn momentum_decaying_to_subnormal_is_flushed_and_parameters_are_unchanged() {
        let cfg = SarlConfig::default();
        let mut m = Sarl::new(&cfg, 3);
        let (lr, mom) = (0.001f32, 0.9f32);
        let mut opt = Sgd::new(lr, mom);
        let mut g = Grads::zeros(&m);
        // Entry 0 gets a gradient once, then none (a unit that died); entry 1 always one.
        let mut p = [m.layers[0].b[0], m.layers[0].b[1]];
        let mut buf = [0.0f32; 2];
        for step in 0..2000 {
            let g0 = if step == 0 { 0.25 } else { 0.0 };
            let g1 = 1e-3 * ((step % 7) as f32 - 3.0);
            g.layers[0].1[0] = g0;
            g.layers[0].1[1] = g1;
            opt.step(&mut m, &g);
            for (k, gk) in [g0, g1].into_iter().enumerate() {
                buf[k] = if step == 0 { gk } else { mom * buf[k] + gk };
                p[k] -= lr * buf[k];
            }
        }
        assert!(
            buf[0] != 0.0 && buf[0].abs() < f32::MIN_POSITIVE,
            "plain update went subnormal"
        );
        let state = &opt.state.as_ref().unwrap()[1];
        assert_eq!(state[0], 0.0);
        assert_eq!(state[1].to_bits(), buf[1].to_bits());
        assert_eq!(m.layers[0].b[0].to_bits(), p[0].to_bits());
        assert_eq!(m.layers[0].b[1].to_bits(), p[1].to_bits());
    }

    #[test]
    fn exp_det_is_accurate() {
        let mut x = -110.0f32;
        while x <= 0.0 {
            let want = (x as f64).exp();
            let got = exp_det(x) as f64;
            assert!(
                (got - want).abs() <= 1.2e-7 * want + 1e-44,
                "{x}: {got} vs {want}"
            );
            x += 0.0137;
        }
        assert_eq!(exp_det(0.0), 1.0);
        assert_eq!(exp_det(-200.0), 0.0);
    }

    #[test]
    fn transposed_copy_matches() {
        let m = Sarl::new(&SarlConfig::default(), 3);
        for l in &m.layers {
            for o in 0..l.fan_out {
                for i in 0..l.fan_in {
                    assert_eq!(l.w[o * l.ldw + l.wcol(i)], l.wt[i * l.fpad + o]);
                }
            }
        }
    }
}
