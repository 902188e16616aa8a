//! The life of a run folder, the same for every learner (`crate::learner::Learner`):
//! the lease, the configuration check, checkpoints (pointer, digests, the older ones
//! pruned), resume, the final model's digest, `test.json`, progress and stop.
//!
//! ```text
//! train(cfg, dir) → Lease → RunFolder::open (config.toml checked against cfg, or written)
//!   → learner.restore(checkpoint) on resume
//!   → loop { stop? → learner.save → Stopped;  learner.advance → (checkpoint → learner.save) }
//!   → learner.save_model (model.safetensors + .sha256) → learner.test → test.json
//! ```
//!
//! A learner writes its checkpoint files into `RunFolder::checkpoint_dir` and then
//! commits them with `RunFolder::commit_checkpoint`, which records each file's SHA-256 in
//! `checkpoint/latest.json` (replaced atomically) and removes the older folders. On resume
//! `RunFolder::read_checkpoint` checks every digest before the learner reads a byte.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use serde::de::DeserializeOwned;

use herd_sim::Metrics;

use crate::checkpoint::{Pointer, write_model_digest};
use crate::config::RunConfig;
use crate::error::{LearnError, write_atomic};
use crate::trainer::TestReport;

/// An open run folder: where a learner writes, and how long the run has taken.
pub(crate) struct RunFolder {
    dir: PathBuf,
    /// Wall time of earlier sittings (s), from the checkpoint resumed.
    prior_seconds: f64,
    /// When this sitting began.
    started: Instant,
}

/// The error of `--resume` in a folder without a run (checked before the folder is touched).
pub(crate) fn no_run_to_resume(dir: &Path) -> Result<(), LearnError> {
    if dir.join("config.toml").exists() {
        return Ok(());
    }
    Err(LearnError::run(
        dir,
        "no run to resume here (config.toml is missing); start it without --resume",
    ))
}

impl RunFolder {
    /// Opens `dir` for `cfg`: a fresh run needs a folder without one; a resumed run needs
    /// the same configuration (but for the learning rates, which it records) and no
    /// `test.json`. Returns the folder and, when resuming, the checkpoint pointer if one
    /// was written. `config.toml` of a fresh run is written by `RunFolder::write_config`,
    /// after the learner has cleared its logs.
    pub fn open(
        cfg: &RunConfig,
        dir: &Path,
        resume: bool,
    ) -> Result<(RunFolder, Option<PathBuf>), LearnError> {
        let config_path = dir.join("config.toml");
        if resume {
            no_run_to_resume(dir)?;
            // Compared as configurations, not as text: a folder written before a field was
            // added (the model's `kind`) still resumes.
            let old = RunConfig::load(&config_path, &[])?;
            if !old.same_run_as(cfg) {
                return Err(LearnError::run(
                    &config_path,
                    "this run was made with a different configuration; resume with the same \
                     CONFIG, --set and --quick (only the learning rates may change), or train \
                     into a new --out folder",
                ));
            }
            if &old != cfg {
                // A new learning rate (after a divergence): the folder records it.
                write_atomic(&config_path, cfg.to_toml().as_bytes())?;
            }
            if dir.join("test.json").exists() {
                return Err(LearnError::run(
                    dir,
                    "this run is finished (test.json exists); nothing to resume",
                ));
            }
        } else if config_path.exists() {
            return Err(LearnError::run(
                dir,
                "already holds a run; continue it with --resume, or choose another --out",
            ));
        }
        std::fs::create_dir_all(dir.join("checkpoint")).map_err(|e| LearnError::io(dir, e))?;
        let pointer = dir.join("checkpoint").join("latest.json");
        let folder = RunFolder {
            dir: dir.to_path_buf(),
            prior_seconds: 0.0,
            started: Instant::now(),
        };
        Ok((folder, (resume && pointer.exists()).then_some(pointer)))
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes the resolved `config.toml` (a fresh start).
    pub fn write_config(&self, cfg: &RunConfig) -> Result<(), LearnError> {
        write_atomic(&self.dir.join("config.toml"), cfg.to_toml().as_bytes())
    }

    /// Wall time of the run so far (s), over all sittings.
    pub fn run_seconds(&self) -> f64 {
        self.prior_seconds + self.started.elapsed().as_secs_f64()
    }

    /// A new checkpoint folder `checkpoint/name` for the learner's files.
    pub fn checkpoint_dir(&self, name: &str) -> Result<PathBuf, LearnError> {
        let d = self.dir.join("checkpoint").join(name);
        std::fs::create_dir_all(&d).map_err(|e| LearnError::io(&d, e))?;
        Ok(d)
    }

    /// Points `checkpoint/latest.json` at the complete folder `name` holding `files` (with
    /// their digests) and the learner's position `state`, then removes every other
    /// checkpoint folder.
    pub fn commit_checkpoint<S: Serialize + DeserializeOwned>(
        &self,
        name: &str,
        files: &[&str],
        state: S,
    ) -> Result<(), LearnError> {
        let ck = self.dir.join("checkpoint");
        Pointer::write(&ck, name, files, state)?;
        // Older checkpoints are no longer needed once the pointer names the new one.
        if let Ok(entries) = std::fs::read_dir(&ck) {
            for e in entries.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with("ckpt-") && n != name {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        Ok(())
    }

    /// The checkpoint `pointer` names, its `files` checked against their digests: the
    /// folder and the learner's position. `seconds` gives the wall time the position
    /// records, which this sitting continues from.
    pub fn read_checkpoint<S: Serialize + DeserializeOwned>(
        &mut self,
        pointer: &Path,
        files: &[&str],
        seconds: impl Fn(&S) -> f64,
    ) -> Result<(PathBuf, S), LearnError> {
        let p: Pointer<S> = Pointer::read(pointer)?;
        p.verify(pointer, files)?;
        self.prior_seconds = seconds(&p.state);
        self.started = Instant::now();
        Ok((pointer.with_file_name(&p.name), p.state))
    }

    /// Records the digest of the final `model.safetensors` the learner wrote.
    pub fn seal_model(&self) -> Result<(), LearnError> {
        write_model_digest(&self.dir)
    }

    /// Writes `test.json`: the final test's metrics, its wall time and the run's.
    pub fn write_test(&self, metrics: &Metrics, wall_seconds: f64) -> Result<(), LearnError> {
        let report = TestReport {
            metrics: metrics.clone(),
            wall_seconds,
            run_wall_seconds: self.run_seconds(),
        };
        let text = serde_json::to_string_pretty(&report).expect("serialisable");
        write_atomic(&self.dir.join("test.json"), text.as_bytes())
    }
}
