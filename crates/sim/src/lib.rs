//! herd-sim: the 2-D crowd world of CrowdNav, step for step, and the worlds beyond it.
//!
//! Principal types and the flow between them:
//! - [`EnvConfig`] (with [`RewardConfig`]): every number of the world, SPEC defaults; its
//!   [`layout`] tables (spawn rules, obstacles and walls, goal changes) and sensors default
//!   to CrowdNav's world.
//! - [`scenarios`]: worlds as data — scenario files (TOML, eight built in) resolved into an
//!   [`EnvConfig`] with overrides on top ([`scenarios::Scenario`]).
//! - [`scenario::generate`] draws a [`Scene`] for a [`Phase`] and case: CrowdNav's circle and
//!   square from numpy's legacy MT19937 ([`Mt19937`]), so those cases are CrowdNav's bit for
//!   bit; other spawn rules, HEIGHT's random boxes and crowd sizes by [`spawn`] on ChaCha8
//!   streams of their own.
//! - [`CrowdEnv`] holds the world; [`CrowdEnv::step`] takes the robot's [`Action`], moves the
//!   humans by their models (ORCA by default, [`crowd_orca`] over `herd-orca`, with the
//!   world's obstacles), changes goals ([`goals`]), senses, and returns a [`StepResult`] with
//!   the [`Event`] (collisions with humans, obstacles or walls) and rewards.
//! - [`humans`] is the seam of human motion: [`HumanModel`] (ORCA, the default; the CrowdNav
//!   family's social force, [`social_force`]; PySocialForce's extended social force,
//!   [`extended_sfm`]) chosen per world or drawn per human and
//!   episode ([`HumanModels`], `[env] human_model`); a model's action depends on the state
//!   at t only, which [`CrowdEnv::peek`] relies on.
//! - [`extended_sfm`] is PySocialForce's extended social force model (desired, social,
//!   obstacle and group forces, its quirks kept), a crowd stepped alone or one agent's
//!   velocity ([`extended_sfm::velocity`]) from the state at t.
//! - A [`RobotPolicy`] picks the robot's action each step ([`OrcaPolicy`], [`LinearPolicy`],
//!   [`RandomPolicy`] here; SARL in the learning crate); [`observe::rotate`] gives it the
//!   13-value robot-centric rows.
//! - [`play_episode`] is the loop that plays an episode under a [`RobotPolicy`];
//!   [`EpisodeObserver`]s watch it ([`SummaryObserver`] → [`EpisodeSummary`], [`Recorder`] →
//!   [`EpisodeRecord`]); [`run_episode`] plays one case with both; [`evaluate()`] plays a range
//!   of cases into [`EpisodeSink`]s and aggregates the [`Metrics`] (SPEC §8).
//! - [`Worlds`] (`batch`) is the other loop: N worlds stepped one step at a time by commands
//!   from outside (the Python envs), with the same observers, autoreset and observation
//!   layouts ([`ObsLayout`]).
//! - [`scene::SceneFile`] runs RVO2 scenes (agents and obstacles) for `herd orca`.
//! - [`Kinematics::propagate`] moves the robot, for the world and every lookahead alike;
//!   [`ActionSpace`] builds the discrete action sets of each kinematics; [`Observation`] is
//!   what a policy decides from.
//! - [`sensing`] is the robot's sensors (WORLDS.md §4): FoV and range between edges,
//!   occlusion by rays, a lidar of validated obstacles, DS-RNN's last-seen memory; the world
//!   senses after every step ([`CrowdEnv::observed_humans`], [`CrowdEnv::lidar`]).
//!
//! `scenario file → EnvConfig; Phase + case → scenario::generate → CrowdEnv ⇄ RobotPolicy (play_episode) →
//! EpisodeObserver → EpisodeSummary / EpisodeRecord → Metrics`.

#![forbid(unsafe_code)]

pub mod actions;
pub mod batch;
pub mod config;
pub mod crowd_orca;
pub mod env;
pub mod error;
pub mod evaluate;
pub mod extended_sfm;
pub mod goals;
pub mod humans;
pub mod kinematics;
pub mod layout;
pub mod metrics;
pub mod observe;
pub mod policy;
pub mod record;
pub mod reward;
pub mod rng;
pub mod runner;
pub mod scenario;
pub mod scenarios;
pub mod scene;
pub mod sensing;
pub mod social_force;
pub mod spawn;
pub mod state;

pub use actions::ActionSpace;
pub use batch::{Autoreset, Command, Commands, ObsLayout, ObsOut, Worlds};
pub use config::{
    DiscomfortScale, EnvConfig, MotionPenalty, PredictionPenalty, RewardConfig, ScenarioKind,
};
pub use env::{CrowdEnv, Peek, StepResult};
pub use error::SimError;
pub use evaluate::{EpisodeSink, PerEpisodeLines, RecordDir, evaluate};
pub use humans::{HumanModel, HumanModels};
pub use kinematics::{Kinematics, MAX_TURN, StepMotion};
pub use metrics::{EpisodeSummary, IntrusionCounter, IntrusionMetric, Metrics};
pub use policy::{LinearPolicy, OrcaPolicy, RandomPolicy, RobotPolicy};
pub use record::{EpisodeRecord, Frame, RECORD_VERSION, StepAnnotation, StepRecord};
pub use reward::{Collider, Event, Outcome};
pub use rng::Mt19937;
pub use runner::{
    EpisodeObserver, GAMMA, Recorder, StepInfo, SummaryObserver, play_episode, run_episode,
};
pub use scenario::{Phase, Scene};
pub use state::{Action, FullState, ObservableState, Observation};
