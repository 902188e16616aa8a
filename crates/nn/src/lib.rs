//! `herd-nn`: the SARL value network of CrowdNav (`sarl.py`, `with_global_state =
//! True`) with a hand-written forward and backward pass, SGD with momentum, and
//! safetensors checkpoints. Single-threaded and deterministic: the same input gives the
//! same bits on every run and on every x86-64 CPU (AVX-512, AVX2+FMA and the scalar
//! fallback perform the same IEEE operations in the same order).
//!
//! # Principal types and data flow
//!
//! * [`SarlConfig`] — layer sizes (defaults give 96,502 parameters).
//! * [`Sarl`] — the parameters. [`Sarl::new`] initialises them from a seed;
//!   [`Sarl::forward`] maps an input batch `[B, N, 13]` to values `[B]`;
//!   [`Sarl::train_step`] does forward + backward + update.
//! * [`Workspace`] — reusable scratch buffers; pass the same one to every call so the
//!   hot path does not allocate.
//! * [`Grads`] — `∂L/∂θ` with the same shapes as [`Sarl`] ([`Sarl::gradients`]).
//! * [`Sgd`] — momentum SGD; its state is saved next to the model so training resumes
//!   bit-exactly.
//! * [`NnError`] — checkpoint errors, naming the file and the tensor.
//!
//! `input → Sarl::forward(…, &mut Workspace, out)`;
//! `(input, targets) → Sarl::gradients → Grads → Sgd::step → Sarl`.
//!
//! # Formulas
//!
//! Per sample with `N` humans, row `x_i ∈ R^13` (`[d_g, v_pref, θ, r, vx, vy, px1, py1,
//! vx1, vy1, r1, d1, r+r1]`, the first 6 being the robot's self state `S`):
//!
//! ```text
//! e_i = mlp1(x_i)            Linear 13→150, ReLU, Linear 150→100, ReLU
//! h_i = mlp2(e_i)            Linear 100→100, ReLU, Linear 100→50
//! e_m = (1/N) Σ_i e_i
//! s_i = attention([e_i, e_m]) Linear 200→100, ReLU, Linear 100→100, ReLU, Linear 100→1
//! α_i = exp(s_i − max_j s_j) / Σ_j exp(s_j − max_j s_j)
//! c   = Σ_i α_i h_i
//! V   = mlp3([S, c])         Linear 56→150, ReLU, 150→100, ReLU, 100→100, ReLU, 100→1
//! L   = (1/B) Σ_b (V_b − y_b)²        (PyTorch MSELoss, mean reduction)
//! ```
//!
//! Parameters are initialised like `torch.nn.Linear` (`U(±1/√fan_in)` for weights
//! and biases) from `ChaCha8Rng::seed_from_u64(seed)`; see [`Sarl::new`] for the draw
//! order. Tensor names and `[out, in]` weight layout follow the PyTorch `state_dict`.

#![warn(missing_docs)]

mod config;
mod error;
mod io;
pub mod kernel;
mod model;
mod net;

pub use config::SarlConfig;
pub use error::NnError;
pub use model::{Grads, LAYER_NAMES, Sarl, Sgd};
pub use net::{ValueNet, Workspace, same_kind};
