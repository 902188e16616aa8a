//! herd-learn: the learners — value-based navigation (SARL, CADRL, LSTM-RL, OM-SARL) with the
//! paper's training recipes, and PPO ([`ppo`]) with the field's recurrent networks — behind
//! one seam (`learner::Learner`, `[train] algorithm`), with their run folders and results
//! tables.
//!
//! Principal types and the flow between them:
//! - [`RunConfig`]: one TOML file per run (`[env]`, `[policy]`, `[model]`, `[train]`), every
//!   field defaulting to SPEC's value, `--set key=value` overrides.
//! - [`ModelConfig`]: the `[model]` table, tagged by `kind`, which builds and loads the value
//!   network (`herd_nn::ValueNet`) and picks its [`Encoder`] (joint state → rows).
//! - [`LookaheadPolicy`]: a `herd_sim::RobotPolicy` that scores every candidate action by
//!   one-step lookahead (a [`WorldModel`]: [`ConstantVelocity`] or [`TrueStep`]) with the
//!   network in one batched pass; [`EpsilonGreedy`] explores around it.
//! - [`Trace`]: one training episode in world frame; [`Trace::relabel`] is HER,
//!   [`Trace::mc_returns`] the IL targets.
//! - [`ReplayMemory`]: the ring buffer of transitions the trainer samples.
//! - [`train`]: the whole run in a run folder held by its [`Lease`], by the learner of
//!   [`Learning`] (`[train] algorithm`): the value learner (memory init, IL, RL with target
//!   network and ε schedule, curriculum stages; `logs`, its CSV logs checked against the
//!   checkpoint on resume) or PPO (updates over `herd_sim::Worlds`); checkpoints atomic with
//!   SHA-256 digests, validation, the final test, resumable bit-exactly.
//! - [`load_policy`]: a finished run folder back as its trained robot ([`TrainedPolicy`]: a
//!   value run's [`LookaheadPolicy`] or a PPO run's `ppo::PpoRobot`; its digest checked).
//! - [`reproduce`]: a results table (Table I, CrowdNav's comparison) over recipes and seeds.
//!
//! `RunConfig → train → Learner::advance (value: CrowdEnv + LookaheadPolicy → Trace →
//! ReplayMemory → ValueNet::train_step; PPO: Worlds + PolicyNet → GAE → Adam) →
//! model.safetensors + test.json → load_policy`.

#![forbid(unsafe_code)]

pub mod checkpoint;
pub mod config;
pub mod encoder;
pub mod error;
pub mod experience;
mod folder;
pub mod learner;
pub mod lease;
pub mod logs;
pub mod memory;
pub mod model;
pub mod policy;
pub mod ppo;
pub mod reproduce;
pub mod run;
pub mod trainer;

pub use config::{
    HerStrategy, Learning, Lookahead, LookaheadReward, MemoryInit, PolicyConfig, RunConfig,
    TdTarget, TrainConfig,
};
pub use encoder::{ByDistance, Encoder, OccupancyMaps, Rotate};
pub use error::LearnError;
pub use experience::Trace;
pub use learner::train;
pub use lease::Lease;
pub use memory::ReplayMemory;
pub use model::{CadrlModel, ModelConfig, OmSarlConfig};
pub use policy::{
    ConstantVelocity, EpsilonGreedy, LookaheadPolicy, Prediction, TrueStep, WorldModel,
};
pub use run::{TrainedPolicy, load_policy, load_policy_with, load_run, load_run_with};
pub use trainer::{Progress, TestReport, TrainEnd, TrainOptions, evaluate};
