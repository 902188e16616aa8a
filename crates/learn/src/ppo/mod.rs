//! PPO: a native proximal-policy-optimisation learner over
//! [`herd_sim::Worlds`], with networks composed from [`herd_nn::layers`] and Adam.
//!
//! * [`PpoConfig`] — the hyper-parameters (PROTOCOLS.md's shared PPO), the network
//!   ([`PpoNet`]) and the head (a discrete action set: categorical; else a diagonal
//!   Gaussian over `[−1, 1]²` commands with a learned log-std).
//! * [`PolicyNet`] — the actor-critic seam: `forward(obs batch) → (logits | mean, V)`,
//!   `backward(∂L/∂outputs)`. [`MlpActorCritic`] is the first network; recurrent and
//!   attention networks (DS-RNN, CrowdNav++, HEIGHT) are other implementations.
//! * [`Envs`] — N worlds (`Worlds`, joint layout, autoreset in the ending step) and the
//!   MLP's observation [`features`] (the robot's state and every human slot's, translated to
//!   the robot's position, flattened).
//! * [`gae`], [`ppo_loss`] — the two formulas below; [`train`] — the loop; [`evaluate`] —
//!   the deterministic policy (argmax / mean) over cases.
//!
//! Why `Worlds` rather than one `CrowdEnv`: it is the vector env the Python package
//! drives (the same commands, autoreset and episode summaries), it steps N worlds in one
//! call so the network acts on one batch of N observations, and world `i`'s training
//! cases depend only on its own seed.
//!
//! # One update
//!
//! Rollout: `T = n_steps` steps of `N = n_envs` worlds; at each step one forward pass over
//! the N observations gives `z` (logits or mean) and `V(s)`; `a ~ π(·|s)`, `log π_old(a)`
//! and `V_old(s)` are stored. A Gaussian's sample is stored and scored as drawn; the world
//! clips the command to `[−1, 1]²` (`herd_sim::batch::continuous_action`). An episode that
//! ends is reset in the same step (the next row of that world is the new episode's first
//! observation).
//!
//! GAE(λ), without time-limit bootstrapping: `d_t = 1` for every end, a timeout included
//! (as the protocols' implementation, `bad_masks` unused), so a timeout is treated as
//! terminal and its value is not bootstrapped:
//!
//! ```text
//! δ_t = r_t + γ (1 − d_t) V(s_{t+1}) − V(s_t)
//! A_t = δ_t + γ λ (1 − d_t) A_{t+1},   A_T = 0,  V(s_T) from one more forward pass
//! R_t = A_t + V(s_t)
//! Â_t = (A_t − mean A) / (std A + 1e-5)     (over the whole update, std with n − 1)
//! ```
//!
//! Then `epochs` passes, each over a fresh permutation cut into `minibatches` equal
//! minibatches of `B` rows, one Adam step per minibatch, with
//!
//! ```text
//! ρ      = exp(log π(a|s) − log π_old(a|s))
//! L_π    = −mean min(ρ Â, clip(ρ, 1 − ε, 1 + ε) Â)
//! V_c    = V_old + clip(V − V_old, −ε_v, ε_v)
//! L_V    = mean ½ max((V − R)², (V_c − R)²)
//! L      = L_π + c_v L_V − c_H mean H(π(·|s))
//! ∂L/∂log π_b = −Â_b ρ_b / B   where ρ Â ≤ clip(ρ) Â (else 0)
//! ∂L/∂V_b     = c_v (V_b − R_b) / B   where (V − R)² ≥ (V_c − R)² (else 0)
//! ∂L/∂H_b     = −c_H / B
//! ```
//!
//! The head turns `∂L/∂log π` and `∂L/∂H` into `∂L/∂z` (and `∂L/∂log σ`,
//! [`herd_nn::layers::Categorical`], [`herd_nn::layers::DiagGaussian`]), the network
//! backpropagates, the global gradient norm is clipped to `max_grad_norm` and Adam
//! (`ε = adam_eps`) steps with the update's learning rate (constant or linear decay).
//! Statistics: `approx_kl = mean((ρ − 1) − ln ρ)`, `clip_fraction = mean[|ρ − 1| > ε]`.
//!
//! # Determinism
//!
//! Every random draw comes from a ChaCha8 stream derived from the seed: the network's
//! initialisation `mix(seed, NET)`, world `i`'s training cases `mix(seed, WORLD + i)`,
//! update `u`'s actions `mix(mix(seed, ACT), u)` and minibatch shuffles
//! `mix(mix(seed, SHUFFLE), u)`. The network's arithmetic is `herd_nn`'s (the same bits on
//! every kernel path); the learner's sums run in a fixed order; `exp` of the ratio, and
//! Box–Muller's `ln`, `cos`, are the platform's libm (as the rest of `learn`). Nothing is
//! multi-threaded. So the same seed and config give the same statistics and weights, bit
//! for bit (all but `steps_per_s`, which is wall clock).
//!
//! # Divergence
//!
//! A non-finite loss or gradient norm stops the run before the Adam step that would have
//! spread it; a non-finite network output or weight stops it too. The error names `train.lr`
//! (PPO's fields are a run's `[train]`).

mod config;
mod crowdnav_pp;
mod dsrnn;
mod envs;
mod gae;
mod height;
pub mod loss;
mod net;
mod parts;
mod policy;
pub(crate) mod run;
mod train;

pub use config::{LrSchedule, PpoConfig, PpoNet};
pub use crowdnav_pp::{
    CrowdnavPp, CrowdnavPpConfig, HUMAN_EDGE, PREDICTED_STEPS, PREDICTION_DT, crowdnav_pp_features,
    crowdnav_pp_features_dt, crowdnav_pp_obs_dim,
};
pub use dsrnn::{DsRnn, DsRnnConfig, dsrnn_features, dsrnn_obs_dim};
pub use envs::{
    Envs, FeatureFn, HUMAN_FEATURES, Joint, ROBOT_FEATURES, Stepped, WorldsSnapshot, feature_dim,
    features,
};
pub use gae::{gae, normalise};
pub use height::{
    HEIGHT_EDGE, HEIGHT_ROBOT, HeightConfig, HeightNet, LIDAR_KERNELS, LIDAR_STRIDE, MIN_RAYS,
    height_features, height_obs_dim, lidar_len_out,
};
pub use loss::{Actions, Head, LossCoefs, LossGrad, LossParts, Targets, ppo_loss};
pub use net::{ACTOR_OUT_SCALE, MlpActorCritic, NetOut, PolicyNet};
pub use policy::PpoRobot;
pub use run::{MODEL_KEY, TIMING_HEADER, UPDATES_HEADER, VAL_HEADER};
pub use train::{EvalStats, PpoPolicy, PpoRun, UpdateStats, evaluate, train, train_with};
