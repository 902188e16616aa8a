//! The schema of a run folder's CSV logs, for both learners: each log's file name and
//! columns ([`Log`]), its row type, how a row is written ([`Row::line`]) and read back
//! ([`read`]). The learners write through it (`herd_learn::trainer`, `herd_learn::logs`,
//! `herd_learn::ppo::run`), and `herd_viz`, `herd_report` and the Python package
//! (`herd._herd.log_columns()`) read through it, so a column is named once.
//!
//! - value runs ([`value`]): `train.csv` ([`TrainRow`], one per RL episode), `val.csv`
//!   ([`ValRow`], one per validation), `il.csv` ([`IlRow`], one per imitation epoch),
//!   `timing.csv` ([`TimingRow`], wall clock per RL episode);
//! - PPO runs ([`ppo`]): `updates.csv` ([`UpdateRow`], one per update), `val.csv`
//!   ([`PpoValRow`], first column `update`), `timing.csv` ([`PpoTimingRow`]).
//!
//! A row is written with `{}` (Display) of its numbers as they are held (f64 or f32, never
//! widened: an f32's shortest digits are not its f64's), an absent value as the empty
//! string, and the wall clock with fixed digits (`{:.6}`, PPO's steps per second `{:.1}`);
//! so the bytes of the committed runs' logs are the bytes these formatters write.
//!
//! The same rows are TensorBoard's scalars ([`tensorboard`]: `events.out.tfevents.herd`
//! beside the CSVs, rewritten from them on every (re)start and appended to row by row).
//!
//! Why a crate of its own rather than a module of `herd_sim`: `herd_viz` does not depend on
//! `herd_learn`, so the schema must live below both, and `sim` is the world (its concern,
//! and the hot loop every crate rebuilds on a change); the logs are the learners' and their
//! readers'. This crate is `runlog → sim` (for [`herd_sim::Outcome`] and
//! [`herd_sim::Metrics`]) and `csv`, depended on by `learn`, `viz`, `report` and `py`.

use std::path::{Path, PathBuf};

use herd_sim::{Metrics, Outcome};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

mod read;
pub mod tensorboard;

pub use read::read;

/// What can go wrong reading or writing a log. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RunlogError {
    /// The file could not be read or written. (The cause is in the message and is not
    /// also a `source()`, so that `{:#}` prints it once.)
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    /// The file is not this log (wrong header, wrong number of fields, a field that does
    /// not parse). `line` is 1-based; the header is line 1.
    #[error("{}, line {line}: {message}", path.display())]
    Csv {
        path: PathBuf,
        line: u64,
        message: String,
    },
}

/// One log of a run folder: its file name and columns (in order; the header is them joined
/// by commas).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Log {
    /// The file's name in the run folder.
    pub file: &'static str,
    /// The first line of the file, without its end of line.
    pub header: &'static str,
    /// The columns, in order.
    pub columns: &'static [&'static str],
}

/// A [`Log`] from its file name and columns; the header is built from the same literals.
macro_rules! log {
    ($file:literal: $first:literal $(, $rest:literal)* $(,)?) => {
        Log {
            file: $file,
            header: concat!($first $(, ",", $rest)*),
            columns: &[$first $(, $rest)*],
        }
    };
}

/// The logs of a value-based run (`[train] algorithm = "value"`, the default).
pub mod value {
    use super::Log;

    /// `train.csv`: one row per RL episode ([`crate::TrainRow`]).
    pub const TRAIN: Log = log!("train.csv": "episode", "stage", "stage_episode", "humans",
        "epsilon", "outcome", "steps", "time", "discounted_reward", "loss");
    /// `val.csv`: one row per validation ([`crate::ValRow`]).
    pub const VAL: Log = log!("val.csv": "episode", "stage", "stage_episode", "success_rate",
        "collision_rate", "timeout_rate", "nav_time", "danger_per_episode", "discounted_reward");
    /// `il.csv`: one row per imitation epoch ([`crate::IlRow`]).
    pub const IL: Log = log!("il.csv": "stage", "epoch", "loss");
    /// `timing.csv`: wall clock per RL episode ([`crate::TimingRow`]).
    pub const TIMING: Log = log!("timing.csv": "episode", "act_seconds", "train_seconds");
    /// Every log of a value run.
    pub const ALL: [Log; 4] = [TRAIN, VAL, IL, TIMING];
}

/// The logs of a PPO run (`[train] algorithm = "ppo"`).
pub mod ppo {
    use super::Log;

    /// `updates.csv`: one row per update ([`crate::UpdateRow`]).
    pub const UPDATES: Log = log!("updates.csv": "update", "steps", "lr", "episodes",
        "mean_return", "success_rate", "policy_loss", "value_loss", "entropy", "approx_kl",
        "clip_fraction", "grad_norm");
    /// `val.csv`: the deterministic policy on the validation cases ([`crate::PpoValRow`]).
    pub const VAL: Log = log!("val.csv": "update", "steps", "success_rate", "collision_rate",
        "timeout_rate", "nav_time", "danger_per_episode", "discounted_reward");
    /// `timing.csv`: wall clock per update ([`crate::PpoTimingRow`]).
    pub const TIMING: Log = log!("timing.csv": "update", "seconds", "steps_per_s");
    /// Every log of a PPO run.
    pub const ALL: [Log; 3] = [UPDATES, VAL, TIMING];
}

/// Each learner's name (as `[train] algorithm` spells it) and its logs.
pub const LEARNERS: [(&str, &[Log]); 2] = [("value", &value::ALL), ("ppo", &ppo::ALL)];

/// Whether the run folder `dir` is a PPO run's (it has `updates.csv`).
pub fn is_ppo_folder(dir: &Path) -> bool {
    dir.join(ppo::UPDATES.file).exists()
}

/// A row of one log: the log it belongs to and its line in the file.
pub trait Row: DeserializeOwned {
    /// The log of this row.
    const LOG: Log;
    /// The row as written in the file, without its end of line.
    fn line(&self) -> String;
}

/// A validation row (`ValRow`, `PpoValRow`): the fields `$key` (local variables of
/// those names), then the six metric fields both validation logs end with, from the
/// [`Metrics`] `$m`.
macro_rules! val_row {
    ($row:ident { $($key:ident),+ } from $m:expr) => {
        $row {
            $($key,)+
            success_rate: $m.success_rate,
            collision_rate: $m.collision_rate,
            timeout_rate: $m.timeout_rate,
            nav_time: $m.nav_time,
            danger_per_episode: $m.danger_per_episode,
            discounted_reward: $m.discounted_reward,
        }
    };
}

/// [`Row::line`] of a validation row `$r`: its fields `$key`, then the six metric cells,
/// each its Display (`nav_time` through [`opt`]), joined by commas.
macro_rules! val_line {
    ($r:expr, $($key:ident),+) => {
        [
            $($r.$key.to_string(),)+
            $r.success_rate.to_string(),
            $r.collision_rate.to_string(),
            $r.timeout_rate.to_string(),
            opt($r.nav_time),
            $r.danger_per_episode.to_string(),
            $r.discounted_reward.to_string(),
        ]
        .join(",")
    };
}

/// An absent value as the empty string, else its Display.
fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// One training episode (a row of `train.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainRow {
    /// Global episode index, from 0, across curriculum stages.
    pub episode: u64,
    /// Curriculum stage, from 1.
    pub stage: u32,
    /// Episode index within the stage.
    pub stage_episode: u64,
    /// Number of humans in the episode.
    pub humans: usize,
    /// ε of the ε-greedy exploration.
    pub epsilon: f64,
    /// `ReachGoal`, `Collision` or `Timeout`.
    pub outcome: Outcome,
    /// Steps taken.
    pub steps: u64,
    /// Time at the episode's end (s).
    pub time: f64,
    /// Discounted (sparse) return of the episode.
    pub discounted_reward: f64,
    /// Mean training loss of the episode's batches (empty when none was trained).
    pub loss: Option<f64>,
}

impl Row for TrainRow {
    const LOG: Log = value::TRAIN;
    fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{}",
            self.episode,
            self.stage,
            self.stage_episode,
            self.humans,
            self.epsilon,
            self.outcome.as_str(),
            self.steps,
            self.time,
            self.discounted_reward,
            opt(self.loss),
        )
    }
}

/// One validation of a value run (a row of `val.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValRow {
    /// Training episodes done when validated.
    pub episode: u64,
    /// Curriculum stage, from 1.
    pub stage: u32,
    /// Episodes done in the stage when validated.
    pub stage_episode: u64,
    pub success_rate: f64,
    pub collision_rate: f64,
    pub timeout_rate: f64,
    /// Mean navigation time of the successful episodes (s); empty when none succeeded.
    pub nav_time: Option<f64>,
    /// Danger steps per episode.
    pub danger_per_episode: f64,
    /// Mean discounted return.
    pub discounted_reward: f64,
}

impl ValRow {
    /// The row of a validation with metrics `m` after `episode` RL episodes, `stage_episode`
    /// of them in `stage` (from 1).
    pub fn new(episode: u64, stage: u32, stage_episode: u64, m: &Metrics) -> ValRow {
        val_row!(ValRow { episode, stage, stage_episode } from m)
    }
}

impl Row for ValRow {
    const LOG: Log = value::VAL;
    fn line(&self) -> String {
        val_line!(self, episode, stage, stage_episode)
    }
}

/// One imitation-learning epoch (a row of `il.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IlRow {
    /// Curriculum stage, from 1.
    pub stage: u32,
    /// Epoch, from 0.
    pub epoch: u64,
    /// Mean loss of the epoch.
    pub loss: f64,
}

impl Row for IlRow {
    const LOG: Log = value::IL;
    fn line(&self) -> String {
        format!("{},{},{}", self.stage, self.epoch, self.loss)
    }
}

/// Wall clock of one RL episode (a row of a value run's `timing.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimingRow {
    /// Global episode index, from 0.
    pub episode: u64,
    /// Time spent acting (s).
    pub act_seconds: f64,
    /// Time spent training (s).
    pub train_seconds: f64,
}

impl Row for TimingRow {
    const LOG: Log = value::TIMING;
    fn line(&self) -> String {
        format!(
            "{},{:.6},{:.6}",
            self.episode, self.act_seconds, self.train_seconds
        )
    }
}

/// One PPO update (a row of `updates.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateRow {
    /// Update index, from 0.
    pub update: u64,
    /// Env steps of the run so far (all worlds), this update's included.
    pub steps: u64,
    /// The learning rate of this update.
    pub lr: f32,
    /// Episodes that ended in this update's rollout.
    pub episodes: u64,
    /// Their mean undiscounted training return (NaN when none ended).
    pub mean_return: f64,
    /// Their share that reached the goal (NaN when none ended).
    pub success_rate: f64,
    pub policy_loss: f32,
    pub value_loss: f32,
    /// Mean entropy of the policy (nats).
    pub entropy: f32,
    pub approx_kl: f32,
    pub clip_fraction: f32,
    pub grad_norm: f32,
}

impl Row for UpdateRow {
    const LOG: Log = ppo::UPDATES;
    fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            self.update,
            self.steps,
            self.lr,
            self.episodes,
            self.mean_return,
            self.success_rate,
            self.policy_loss,
            self.value_loss,
            self.entropy,
            self.approx_kl,
            self.clip_fraction,
            self.grad_norm
        )
    }
}

/// One validation of a PPO run (a row of its `val.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PpoValRow {
    /// Updates done when validated.
    pub update: u64,
    /// Env steps done when validated (all worlds).
    pub steps: u64,
    pub success_rate: f64,
    pub collision_rate: f64,
    pub timeout_rate: f64,
    /// Mean navigation time of the successful episodes (s); empty when none succeeded.
    pub nav_time: Option<f64>,
    /// Danger steps per episode.
    pub danger_per_episode: f64,
    /// Mean discounted return.
    pub discounted_reward: f64,
}

impl PpoValRow {
    /// The row of a validation with metrics `m` after `update` updates and `steps` steps.
    pub fn new(update: u64, steps: u64, m: &Metrics) -> PpoValRow {
        val_row!(PpoValRow { update, steps } from m)
    }
}

impl Row for PpoValRow {
    const LOG: Log = ppo::VAL;
    fn line(&self) -> String {
        val_line!(self, update, steps)
    }
}

/// Wall clock of one PPO update (a row of its `timing.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PpoTimingRow {
    /// Update index, from 0.
    pub update: u64,
    /// Wall time of the rollout and the update (s).
    pub seconds: f64,
    /// Env steps per second of wall clock.
    pub steps_per_s: f64,
}

impl Row for PpoTimingRow {
    const LOG: Log = ppo::TIMING;
    fn line(&self) -> String {
        format!(
            "{},{:.6},{:.1}",
            self.update, self.seconds, self.steps_per_s
        )
    }
}

/// Writes a whole log at `path`: its header, then `rows` (the header even with no rows).
/// The parent folder is made when missing.
pub fn write<R: Row>(path: &Path, rows: &[R]) -> Result<(), RunlogError> {
    let io = |err| RunlogError::Io {
        path: path.to_path_buf(),
        err,
    };
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    let mut text = format!("{}\n", R::LOG.header);
    for r in rows {
        text.push_str(&r.line());
        text.push('\n');
    }
    std::fs::write(path, text).map_err(io)
}
