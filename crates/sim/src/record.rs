//! `EpisodeRecord`: every step of an episode, saved as JSON and readable back, so that an
//! episode can be replayed, plotted and compared later.
//!
//! `frames[k]` is the world at time `k·dt` (frame 0 is the start); `steps[k]` is the action
//! taken in frame k, its sparse reward and its event, which lead to `frames[k + 1]`.
//!
//! The format is versioned ([`RECORD_VERSION`], the record's `version` field) and its schema
//! is documented field by field in `docs/record.md`; a record newer than this build reads as
//! an error naming the version, and one from before versions (no field) reads as version 1,
//! the same format.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::actions::ActionSpace;
use crate::config::EnvConfig;
use crate::env::CrowdEnv;
use crate::error::SimError;
use crate::reward::{Event, Outcome};
use crate::scenario::Phase;
use crate::state::Action;
use crate::state::FullState;

/// One agent at one time: `[px, py, vx, vy]` (m, m/s).
pub type Kin = [f64; 4];

/// The world at one time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Time (s).
    pub t: f64,
    pub robot: Kin,
    /// The robot's heading θ (rad); records from before headings were kept read as 0.
    #[serde(default)]
    pub robot_theta: f64,
    pub humans: Vec<Kin>,
    /// The lidar's ranges (m) in this frame, ray k at `robot_theta + k·2π/n`; absent for a
    /// robot without a lidar.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lidar: Option<Vec<f64>>,
    /// Which humans the robot detects in this frame (field of view, range, occlusion);
    /// absent when it sees every human (the default sensor).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detected: Option<Vec<bool>>,
}

impl Frame {
    /// The world of `env` now.
    pub fn of(env: &CrowdEnv) -> Frame {
        let kin = |s: &FullState| [s.px, s.py, s.vx, s.vy];
        Frame {
            t: env.global_time(),
            robot: kin(env.robot()),
            robot_theta: env.robot().theta,
            humans: env.humans().iter().map(kin).collect(),
            lidar: env.lidar().map(<[f64]>::to_vec),
            detected: env.detected().map(<[bool]>::to_vec),
        }
    }
}

/// The record format this build writes and the newest it reads.
pub const RECORD_VERSION: u32 = 1;

fn record_version() -> u32 {
    RECORD_VERSION
}

/// What a learned policy can say about one decision: a value policy's lookahead (attention
/// and action values), a PPO policy's distribution and value.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepAnnotation {
    /// Attention weight of each human (sums to 1); empty for a network without attention.
    #[serde(default)]
    pub attention: Vec<f32>,
    /// Value (reward + discounted value) of each candidate action, in action-set order;
    /// empty for a policy without a lookahead (PPO).
    #[serde(default)]
    pub action_values: Vec<f32>,
    /// A PPO policy's critic `V(s)` (units of the return).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f32>,
    /// A categorical PPO policy's probability of each action, in action-set order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probs: Option<Vec<f32>>,
    /// A Gaussian PPO policy's mean command (`[−1, 1]` per axis before the clip: speed and
    /// heading change, or v_x and v_y) and its standard deviation per axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean: Option<Vec<f32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<Vec<f32>>,
}

/// One step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub action: Action,
    /// Sparse reward.
    pub reward: f64,
    pub event: Event,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub annotation: Option<StepAnnotation>,
}

/// A whole episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The record format ([`RECORD_VERSION`]); absent in records from before versions,
    /// which are version 1.
    #[serde(default = "record_version")]
    pub version: u32,
    pub policy: String,
    pub phase: Phase,
    pub case: u64,
    pub seed: u64,
    pub env: EnvConfig,
    /// The policy's discrete action set (what `action_values` of the annotations index);
    /// `None` for a policy without one (ORCA, linear).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_space: Option<ActionSpace>,
    pub robot_radius: f64,
    pub robot_goal: [f64; 2],
    pub human_radii: Vec<f64>,
    pub human_goals: Vec<[f64; 2]>,
    /// The episode's static obstacles and walls, each a vertex list (world frame, m): 2
    /// vertices a segment, more a closed polygon (counter-clockwise solid, clockwise walls
    /// bounding an area). Absent in worlds without obstacles.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Vec<[f64; 2]>>,
    pub frames: Vec<Frame>,
    pub steps: Vec<StepRecord>,
    pub outcome: Outcome,
}

impl EpisodeRecord {
    /// Writes the record as JSON.
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let text = serde_json::to_string(self).map_err(|e| SimError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        std::fs::write(path, text).map_err(|err| SimError::Io {
            path: path.to_path_buf(),
            err,
        })
    }

    /// Reads a record written by [`EpisodeRecord::save`].
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|err| SimError::Io {
            path: path.to_path_buf(),
            err,
        })?;
        Self::parse(&text, path)
    }

    /// A record from its JSON `text` (read from `path`, which errors name), checked as
    /// [`EpisodeRecord::load`] checks it: for a caller that also keeps the text.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SimError> {
        let version = serde_json::from_str::<Versioned>(text).map_or(None, |v| v.version);
        if let Some(v) = version.filter(|&v| v > u64::from(RECORD_VERSION)) {
            return Err(SimError::File {
                path: path.to_path_buf(),
                message: format!(
                    "version: record format {v}, and this herd reads up to {RECORD_VERSION}: \
                     update herd, or write the record again with this one"
                ),
            });
        }
        let rec: EpisodeRecord = serde_json::from_str(text).map_err(|e| SimError::File {
            path: path.to_path_buf(),
            message: format!("not an episode record: {e}"),
        })?;
        if rec.frames.len() != rec.steps.len() + 1 {
            return Err(SimError::File {
                path: path.to_path_buf(),
                message: format!(
                    "frames: {} frames for {} steps (expected one more frame than steps)",
                    rec.frames.len(),
                    rec.steps.len()
                ),
            });
        }
        Ok(rec)
    }
}

/// Only a record's version, read before the rest so that a newer format is named as such
/// rather than as whichever field it changed.
#[derive(Deserialize)]
struct Versioned {
    version: Option<u64>,
}
