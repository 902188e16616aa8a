//! `herd-nn`: the value networks of CrowdNav — SARL (`sarl.py`, `with_global_state =
//! True`), OM-SARL (the same network on 61-feature rows), CADRL (`cadrl.py`) and LSTM-RL
//! (`lstm_rl.py`) — with hand-written forward and backward passes, SGD with momentum, and
//! safetensors checkpoints. Single-threaded and deterministic: the same input gives the
//! same bits on every run and on every x86-64 CPU (AVX-512, AVX2+FMA and the scalar
//! fallback perform the same IEEE operations in the same order), and a sample's value does
//! not depend on the other samples of its batch.
//!
//! # Principal types and data flow
//!
//! * [`ValueNet`] — the seam the policy and the trainer use: forward, train step, target
//!   copy, tensors by name, checkpoints. Implemented by [`Sarl`], [`Cadrl`], [`LstmRl`].
//! * [`SarlConfig`] / [`Sarl`] — SARL (defaults: 96,502 parameters); OM-SARL is
//!   `SarlConfig { input_dim: 61, ..Default::default() }` (103,702 parameters).
//! * [`CadrlConfig`] / [`Cadrl`] — CADRL (27,401 parameters).
//! * [`LstmRlConfig`] / [`LstmRl`] — LSTM-RL (46,851 parameters).
//! * `X::new(&cfg, seed)` initialises like PyTorch; `X::forward` maps an input batch
//!   `[B, N, row_dim]` to values `[B]`; `X::gradients` gives the loss and `∂L/∂θ`
//!   ([`Grads`], [`CadrlGrads`], [`LstmRlGrads`], each readable by tensor name);
//!   `X::train_step` does forward + backward + [`Sgd::update`].
//! * [`Workspace`] — reusable scratch buffers (each network keeps its own inside); pass the
//!   same one to every call so the hot path does not allocate.
//! * [`Sgd`] — momentum SGD over any network's tensors; its state is saved next to the
//!   model so training resumes bit-exactly.
//! * [`layers`] — composable layers for the PPO networks, each owning its forward and
//!   vector–Jacobian backward (`Linear`, `Relu`, `Tanh`, `GruCell`, `MultiHeadAttention`,
//!   `Conv1d`, the `Categorical` and `DiagGaussian` action distributions); [`adam`] — Adam
//!   and `clip_grad_norm` over them.
//! * [`NnError`] — checkpoint errors, naming the file and the tensor (or the network kind
//!   a file really holds).
//!
//! `input → ValueNet::forward(…, &mut Workspace, out)`;
//! `(input, targets) → X::gradients → grads → Sgd::update → X` (or `ValueNet::train_step`);
//! `X ⇄ safetensors` (`to_bytes` / `from_bytes`, config JSON in the metadata).
//!
//! # Formulas
//!
//! Per sample with `N` humans, row `x_i ∈ R^13` (`[d_g, v_pref, θ, r, vx, vy, px1, py1,
//! vx1, vy1, r1, d1, r+r1]`, the first 6 being the robot's self state `S`; OM-SARL appends
//! a 48-value occupancy map):
//!
//! ```text
//! SARL     e_i = mlp1(x_i)            Linear 13→150, ReLU, Linear 150→100, ReLU
//!          h_i = mlp2(e_i)            Linear 100→100, ReLU, Linear 100→50
//!          e_m = (1/N) Σ_i e_i
//!          s_i = attention([e_i, e_m]) Linear 200→100, ReLU, Linear 100→100, ReLU, Linear 100→1
//!          α_i = exp(s_i − max_j s_j) / Σ_j exp(s_j − max_j s_j)
//!          c   = Σ_i α_i h_i
//!          V   = mlp3([S, c])         Linear 56→150, ReLU, 150→100, ReLU, 100→100, ReLU, 100→1
//! CADRL    V   = min_i mlp(x_i)       Linear 13→150, ReLU, 150→100, ReLU, 100→100, ReLU, 100→1
//! LSTM-RL  h_N = LSTM(x_1, …, x_N)    nn.LSTM(13, 50), h_0 = c_0 = 0, rows in the order given
//!          V   = mlp([S, h_N])        Linear 56→150, ReLU, 150→100, ReLU, 100→100, ReLU, 100→1
//! all      L   = (1/B) Σ_b (V_b − y_b)²        (PyTorch MSELoss, mean reduction)
//! ```
//!
//! Parameters are initialised like PyTorch (`U(±1/√fan_in)` for `nn.Linear` weights and
//! biases, `U(±1/√H)` for the LSTM's) from `ChaCha8Rng::seed_from_u64(seed)`; see each
//! `new` for the draw order. Tensor names and `[out, in]` weight layout follow the PyTorch
//! `state_dict`.

#![warn(missing_docs)]

mod activation;
pub mod adam;
mod cadrl;
mod config;
mod error;
mod io;
pub use io::{load_adam, load_params, save_adam, save_params};
pub mod kernel;
pub mod layers;
mod lstm_rl;
mod mlp;
mod model;
mod net;
mod params;

pub use cadrl::{CADRL_LAYER_NAMES, Cadrl, CadrlGrads};
pub use config::{CadrlConfig, LstmRlConfig, SarlConfig};
pub use error::NnError;
pub use lstm_rl::{LSTM_RL_TENSOR_NAMES, LstmRl, LstmRlGrads};
pub use model::{Grads, LAYER_NAMES, Sarl, Sgd};
pub use net::{ValueNet, Workspace, same_kind};
