//! herd-learn: SARL value-based navigation and the paper's training recipes.
//!
//! Principal types and the flow between them:
//! - [`RunConfig`]: one TOML file per run (`[env]`, `[policy]`, `[model]`, `[train]`), every
//!   field defaulting to SPEC's value, `--set key=value` overrides.
//! - [`SarlPolicy`]: a `herd_sim::RobotPolicy` that scores every candidate action by
//!   one-step lookahead with the `herd_nn::Sarl` value network in one batched pass.
//! - [`Trace`]: one training episode in world frame; [`Trace::relabel`] is HER,
//!   [`Trace::mc_returns`] the IL targets.
//! - [`ReplayMemory`]: the ring buffer of transitions the trainer samples.
//! - [`train`]: the whole run (memory init, IL, RL with target network and ε schedule,
//!   curriculum stages, validation, checkpoints, final test), resumable bit-exactly.
//!
//! `RunConfig → train → (rollout: CrowdEnv + SarlPolicy → Trace → ReplayMemory →
//! Sarl::train_step) → model.safetensors + test.json`.

pub mod checkpoint;
pub mod config;
pub mod encoder;
pub mod error;
pub mod experience;
pub mod lease;
pub mod logs;
pub mod memory;
pub mod model;
pub mod policy;
pub mod reproduce;
pub mod run;
pub mod trainer;

pub use config::{
    HerStrategy, Lookahead, LookaheadReward, MemoryInit, PolicyConfig, RunConfig, TdTarget,
    TrainConfig,
};
pub use encoder::{ByDistance, Encoder, OccupancyMaps, Rotate};
pub use error::LearnError;
pub use experience::Trace;
pub use lease::Lease;
pub use memory::ReplayMemory;
pub use model::{CadrlModel, ModelConfig, OmSarlConfig};
pub use policy::{
    ConstantVelocity, EpsilonGreedy, LookaheadPolicy, Prediction, TrueStep, WorldModel,
};
pub use run::{load_policy, load_policy_with, load_run, load_run_with};
pub use trainer::{Progress, TestReport, TrainEnd, TrainOptions, evaluate, train};
