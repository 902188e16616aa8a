//! herd-sim: the 2-D crowd world of CrowdNav, step for step.
//!
//! Principal types and the flow between them:
//! - [`EnvConfig`] (with [`RewardConfig`]): every number of the world, SPEC defaults.
//! - [`scenario::generate`] draws a [`Scene`] for a [`Phase`] and case from numpy's legacy
//!   MT19937 ([`Mt19937`]), so the cases are CrowdNav's bit for bit.
//! - [`CrowdEnv`] holds the world; [`CrowdEnv::step`] takes the robot's [`Action`], moves the
//!   humans by ORCA ([`crowd_orca`], over `herd-orca`), and returns a [`StepResult`] with the
//!   [`Event`] and rewards.
//! - A [`RobotPolicy`] picks the robot's action each step ([`OrcaPolicy`], [`LinearPolicy`],
//!   [`RandomPolicy`] here; SARL in the learning crate); [`observe::rotate`] gives it the
//!   13-value robot-centric rows.
//! - [`run_episode`] plays one case and returns an [`EpisodeSummary`] (and optionally an
//!   [`EpisodeRecord`]); [`Metrics`] aggregates summaries (SPEC §8).

pub mod actions;
pub mod config;
pub mod crowd_orca;
pub mod env;
pub mod error;
pub mod metrics;
pub mod observe;
pub mod policy;
pub mod record;
pub mod reward;
pub mod rng;
pub mod runner;
pub mod scenario;
pub mod scene;
pub mod state;

pub use actions::ActionSpace;
pub use config::{DiscomfortScale, EnvConfig, Kinematics, RewardConfig, ScenarioKind};
pub use env::{CrowdEnv, Peek, StepResult};
pub use error::SimError;
pub use metrics::{EpisodeSummary, Metrics};
pub use policy::{LinearPolicy, OrcaPolicy, RandomPolicy, RobotPolicy};
pub use record::{EpisodeRecord, Frame, StepAnnotation, StepRecord};
pub use reward::{Event, Outcome};
pub use rng::Mt19937;
pub use runner::{GAMMA, run_episode};
pub use scenario::{Phase, Scene};
pub use state::{Action, FullState, ObservableState};
