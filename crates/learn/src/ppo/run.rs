//! PPO as a learner of run folders (`crate::learner::Learner`): one unit of work is one
//! update.
//!
//! A PPO run folder holds `config.toml` (`[train] algorithm = "ppo"`), `updates.csv` (one
//! row per update: [`UPDATES_HEADER`]), `val.csv` (the deterministic policy on the
//! validation cases every `val_every` updates and after the last: [`VAL_HEADER`]),
//! `timing.csv` (wall clock per update, the one log that is not a function of the seed),
//! `events.out.tfevents.herd` (TensorBoard's scalars of those logs), `checkpoint/`,
//! `model.safetensors` (+ `.sha256`) and `test.json`.
//!
//! A checkpoint after `U` updates holds the policy (`model.safetensors`: the network's and
//! the head's tensors, and the configuration as metadata), Adam (`optimizer.safetensors`)
//! and the worlds (`worlds.json`). The worlds are mid-episode, so rather than serialising
//! every world's simulator, `worlds.json` records what determines it: each world's case
//! counter and the commands of its episode so far (replayed from the case's reset on
//! resume, the same arithmetic as the steps that made them), its return so far, whether its
//! next row begins an episode, and the network's recurrent state. Every other random draw
//! is derived from `(seed, update)`, so a resumed run gives the same bytes as one that never
//! stopped. On resume `updates.csv`, `val.csv` and `timing.csv` are cut back to the rows of
//! updates before `U`, and TensorBoard's event file (`herd_runlog::tensorboard`) is
//! rewritten from them; each row logged after is appended to it too.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use herd_runlog::tensorboard::Events;
use herd_runlog::{PpoTimingRow, PpoValRow, Row};
use herd_sim::{EnvConfig, Metrics, Phase};

use super::envs::{Envs, WorldsSnapshot};
use super::policy::PpoRobot;
use super::train::{Core, UpdateStats};
use crate::config::RunConfig;
use crate::error::LearnError;
use crate::folder::RunFolder;
use crate::learner::{Advance, Learner};
use crate::trainer::Progress;

/// The header of `updates.csv` (the schema's, [`herd_runlog::ppo`]).
pub const UPDATES_HEADER: &str = herd_runlog::ppo::UPDATES.header;
/// The header of a PPO run's `val.csv`.
pub const VAL_HEADER: &str = herd_runlog::ppo::VAL.header;
/// The header of a PPO run's `timing.csv`.
pub const TIMING_HEADER: &str = herd_runlog::ppo::TIMING.header;

/// The files of a PPO checkpoint.
const FILES: [&str; 3] = ["model.safetensors", "optimizer.safetensors", "worlds.json"];

/// Where a PPO checkpoint stands.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Position {
    /// Updates done.
    update: u64,
    /// Env steps done (all worlds).
    steps: u64,
    /// Wall time of the run up to the checkpoint (s), over all sittings.
    train_seconds: f64,
}

/// A PPO run in its folder.
pub(crate) struct PpoLearner {
    env: EnvConfig,
    dir: PathBuf,
    core: Core,
    envs: Envs,
    /// Updates done.
    update: u64,
    /// `updates.csv`, `val.csv`, `timing.csv` (opened once the run's position is known).
    logs: Vec<std::io::BufWriter<std::fs::File>>,
    /// TensorBoard's events (rewritten from the logs when they are opened).
    events: Option<Events>,
}

const LOGS: [(&str, &str); 3] = [
    (herd_runlog::ppo::UPDATES.file, UPDATES_HEADER),
    (herd_runlog::ppo::VAL.file, VAL_HEADER),
    (herd_runlog::ppo::TIMING.file, TIMING_HEADER),
];

impl PpoLearner {
    /// The PPO learner of `cfg` in `folder`: restored from `pointer`, or fresh (its logs
    /// started and `config.toml` written).
    pub(crate) fn open(
        cfg: &RunConfig,
        folder: &mut RunFolder,
        pointer: Option<&Path>,
    ) -> Result<PpoLearner, LearnError> {
        let mut ppo = cfg.train.ppo().expect("a PPO run").clone();
        ppo.seed = cfg.seed;
        let dir = folder.dir().to_path_buf();
        let mut envs = Envs::for_net(&cfg.env, &ppo)?;
        envs.reset_all(ppo.seed)?;
        let core = Core::new(&ppo, &envs);
        let mut learner = PpoLearner {
            env: cfg.env.clone(),
            core,
            envs,
            update: 0,
            logs: Vec::new(),
            events: None,
            dir,
        };
        match pointer {
            Some(p) => learner.restore(folder, p)?,
            None => {
                learner.logs = open_logs(&learner.dir, None)?;
                folder.write_config(cfg)?;
            }
        }
        let events = Events::ppo(&learner.dir).map_err(crate::logs::runlog_error)?;
        learner.events = Some(events);
        Ok(learner)
    }

    fn restore(&mut self, folder: &mut RunFolder, pointer: &Path) -> Result<(), LearnError> {
        let (d, pos): (PathBuf, Position) =
            folder.read_checkpoint(pointer, &FILES, |p: &Position| p.train_seconds)?;
        let policy = &mut self.core.policy;
        herd_nn::load_params(&mut policy.params_and_grads(), d.join("model.safetensors"))?;
        let sizes: Vec<usize> = policy
            .params_and_grads()
            .iter()
            .map(|p| p.value.len())
            .collect();
        let mut adam = herd_nn::load_adam(d.join("optimizer.safetensors"), &sizes)?;
        adam.lr = self.core.cfg.lr_at(pos.update);
        adam.eps = self.core.cfg.adam_eps;
        self.core.adam = adam;
        let path = d.join("worlds.json");
        let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
        let snap: WorldsSnapshot = serde_json::from_str(&text).map_err(|e| {
            LearnError::run(
                &path,
                format!("not a worlds snapshot ({e}); restart the run"),
            )
        })?;
        self.envs
            .restore(self.core.cfg.seed, &snap)
            .map_err(|m| LearnError::run(&path, m))?;
        let sd = self.core.policy.net.state_dim();
        if snap.state.len() != self.core.cfg.n_envs * sd {
            return Err(LearnError::run(
                &path,
                "the recurrent state does not fit the network; restart the run",
            ));
        }
        self.core.state = snap.state;
        self.core.returns = snap.returns;
        self.core.fresh = snap.fresh;
        self.core.steps = pos.steps;
        self.update = pos.update;
        self.logs = open_logs(&self.dir, Some(pos.update))?;
        Ok(())
    }

    /// Validates the deterministic policy on the validation cases and logs the row.
    fn validate(&mut self) -> Result<Metrics, LearnError> {
        let cases = 0..self.core.cfg.val_episodes;
        let m = self.evaluate(Phase::Val, cases)?;
        let row = PpoValRow::new(self.update, self.core.steps, &m);
        writeln!(self.logs[1], "{}", row.line())
            .and_then(|_| self.logs[1].flush())
            .map_err(|e| LearnError::io(&self.dir.join("val.csv"), e))?;
        let events = self.events()?;
        events
            .ppo_validation(&row)
            .and_then(|_| events.flush())
            .map_err(crate::logs::runlog_error)?;
        Ok(m)
    }

    fn events(&mut self) -> Result<&mut Events, LearnError> {
        let dir = &self.dir;
        self.events
            .as_mut()
            .ok_or_else(|| LearnError::run(dir, "the logs were not opened before a row"))
    }

    fn evaluate(
        &mut self,
        phase: Phase,
        cases: std::ops::Range<u64>,
    ) -> Result<Metrics, LearnError> {
        let mut robot = PpoRobot::new(&mut self.core.policy, &self.core.cfg, &self.env)?;
        Ok(herd_sim::evaluate(
            &self.env,
            &mut robot,
            phase,
            cases,
            &mut [],
        )?)
    }

    fn log_update(&mut self, s: &UpdateStats, seconds: f64) -> Result<(), LearnError> {
        let row = &s.row;
        writeln!(self.logs[0], "{}", row.line())
            .map_err(|e| LearnError::io(&self.dir.join("updates.csv"), e))?;
        let timing = PpoTimingRow {
            update: row.update,
            seconds,
            steps_per_s: s.steps_per_s,
        };
        writeln!(self.logs[2], "{}", timing.line())
            .map_err(|e| LearnError::io(&self.dir.join("timing.csv"), e))?;
        self.events()?
            .update(row, Some(&timing))
            .map_err(crate::logs::runlog_error)
    }
}

/// The logs, cut back to the rows of updates before `at` (all rows for `None`: a fresh
/// start), open for appending.
fn open_logs(
    dir: &Path,
    at: Option<u64>,
) -> Result<Vec<std::io::BufWriter<std::fs::File>>, LearnError> {
    let open = |(name, header): (&str, &str)| -> Result<_, LearnError> {
        let path = dir.join(name);
        let kept = match at {
            Some(u) => rows_before(&path, header, u)?,
            None => String::new(),
        };
        let text = format!("{header}\n{kept}");
        crate::error::write_atomic(&path, text.as_bytes())?;
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| LearnError::io(&path, e))?;
        Ok(std::io::BufWriter::new(f))
    };
    LOGS.into_iter().map(open).collect()
}

/// The rows of a log whose first column (the update) is below `u`, each checked.
fn rows_before(path: &Path, header: &str, u: u64) -> Result<String, LearnError> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    let mut lines = text.lines();
    if lines.next() != Some(header) {
        return Err(LearnError::run(
            path,
            "its header is not a PPO run's; restore the file or train into a new --out folder",
        ));
    }
    let mut kept = String::new();
    for (k, line) in lines.enumerate() {
        let first = line.split(',').next().and_then(|v| v.parse::<u64>().ok());
        match first {
            Some(x) if x < u => {
                kept.push_str(line);
                kept.push('\n');
            }
            Some(_) => break,
            None => {
                return Err(LearnError::run(
                    path,
                    format!(
                        "line {}: not a row of this log; restore the file or train into a new \
                         --out folder",
                        k + 2
                    ),
                ));
            }
        }
    }
    Ok(kept)
}

impl Learner for PpoLearner {
    fn can_stop(&self) -> bool {
        true
    }
    fn done(&self) -> u64 {
        self.update
    }
    fn advance(
        &mut self,
        _folder: &RunFolder,
        report: &mut dyn FnMut(Progress),
    ) -> Result<Advance, LearnError> {
        let (u, updates) = (self.update, self.core.cfg.updates());
        if u.is_multiple_of(self.core.cfg.val_every) || u == updates {
            let metrics = self.validate()?;
            report(Progress::UpdateValidation { update: u, metrics });
        }
        if u == updates {
            return Ok(Advance::Finished);
        }
        let t = Instant::now();
        let s = self.core.update(&mut self.envs, u)?;
        self.log_update(&s, t.elapsed().as_secs_f64())?;
        self.update += 1;
        report(Progress::Update {
            update: u,
            updates,
            steps: s.row.steps,
            episodes: s.row.episodes,
            success_rate: s.row.success_rate,
            mean_return: s.row.mean_return,
        });
        Ok(Advance::Continue {
            checkpoint: self.update.is_multiple_of(self.core.cfg.checkpoint_every),
        })
    }
    fn save(&mut self, folder: &RunFolder) -> Result<(), LearnError> {
        for (w, (name, _)) in self.logs.iter_mut().zip(LOGS) {
            let path = self.dir.join(name);
            w.flush()
                .and_then(|_| w.get_ref().sync_data())
                .map_err(|e| LearnError::io(&path, e))?;
        }
        self.events()?.sync().map_err(crate::logs::runlog_error)?;
        let name = format!("ckpt-{:08}", self.update);
        let d = folder.checkpoint_dir(&name)?;
        self.save_model(&d.join("model.safetensors"))?;
        herd_nn::save_adam(&self.core.adam, d.join("optimizer.safetensors"))?;
        let snap = self.envs.snapshot(&self.core);
        let text = serde_json::to_string(&snap).expect("serialisable");
        crate::error::write_atomic(&d.join("worlds.json"), text.as_bytes())?;
        let pos = Position {
            update: self.update,
            steps: self.core.steps,
            train_seconds: folder.run_seconds(),
        };
        folder.commit_checkpoint(&name, &FILES, pos)
    }
    fn save_model(&mut self, path: &Path) -> Result<(), LearnError> {
        for w in self.logs.iter_mut() {
            w.flush().map_err(|e| LearnError::io(&self.dir, e))?;
        }
        self.events()?.flush().map_err(crate::logs::runlog_error)?;
        let mut meta = HashMap::new();
        meta.insert(
            MODEL_KEY.to_string(),
            serde_json::to_string(&self.core.cfg).expect("serialisable"),
        );
        Ok(herd_nn::save_params(
            &mut self.core.policy.params_and_grads(),
            meta,
            path,
        )?)
    }
    fn test(&mut self) -> Result<Metrics, LearnError> {
        let cases = 0..self.core.cfg.test_episodes;
        self.evaluate(Phase::Test, cases)
    }
}

/// Metadata key of a PPO model file: the run's PPO configuration (JSON).
pub const MODEL_KEY: &str = "herd-ppo-config";
