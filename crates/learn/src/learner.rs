//! The learner seam: [`train`] runs any learner of `[train] algorithm` in a run folder.
//!
//! A `Learner` does its work in units (`Learner::advance`: one RL episode of the
//! value learner, one update of PPO), saves and restores its state, writes its final
//! model and tests it; everything else a run folder's life needs (the lease, the
//! configuration check, the checkpoint pointer and digests, resume, the stop, `test.json`)
//! is `crate::folder::RunFolder`'s and this loop's, shared by both.
//!
//! To add a learner: its fields as a variant of [`crate::config::Learning`], a type
//! implementing `Learner` (its `open` clears its logs and writes `config.toml` on a fresh
//! start, or restores a checkpoint through `RunFolder::read_checkpoint`), and its arm in
//! [`train`]. Nothing else in the run folder's life changes.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use herd_sim::Metrics;

use crate::config::{Learning, RunConfig};
use crate::error::LearnError;
use crate::folder::{RunFolder, no_run_to_resume};
use crate::lease::Lease;
use crate::trainer::{Progress, TrainEnd, TrainOptions};

/// What one `Learner::advance` did.
pub(crate) enum Advance {
    /// More to do; `checkpoint`: the learner is at a position it wants saved.
    Continue { checkpoint: bool },
    /// Training is over: the model is final.
    Finished,
}

/// A learner of run folders.
pub(crate) trait Learner {
    /// Whether a stop can be honoured now: the learner is at a position a checkpoint
    /// resumes from exactly (the value learner: not before a stage's memory is filled).
    fn can_stop(&self) -> bool;
    /// Units done so far (RL episodes, or PPO updates), over every sitting.
    fn done(&self) -> u64;
    /// One unit of work, reporting its progress.
    fn advance(
        &mut self,
        folder: &RunFolder,
        report: &mut dyn FnMut(Progress),
    ) -> Result<Advance, LearnError>;
    /// Writes a checkpoint (its files, then `RunFolder::commit_checkpoint`).
    fn save(&mut self, folder: &RunFolder) -> Result<(), LearnError>;
    /// Writes the final network to `path` (`model.safetensors`).
    fn save_model(&mut self, path: &Path) -> Result<(), LearnError>;
    /// The final test's metrics.
    fn test(&mut self) -> Result<Metrics, LearnError>;
}

/// `train(cfg, dir, opts)`: runs (or resumes) a whole training run in `dir` with the
/// learner of `cfg.train`.
///
/// The run holds the folder's [`Lease`] throughout: a second `train` of the same folder,
/// in this process or another, on this host or another, is refused while it runs.
/// `resume` in a folder that holds no run is refused before anything is created.
pub fn train(cfg: &RunConfig, dir: &Path, opts: TrainOptions) -> Result<TrainEnd, LearnError> {
    if opts.resume {
        no_run_to_resume(dir)?;
    }
    let _lease = Lease::acquire(dir)?;
    let (mut folder, pointer): (RunFolder, Option<PathBuf>) =
        RunFolder::open(cfg, dir, opts.resume)?;
    let pointer = pointer.as_deref();
    let mut learner: Box<dyn Learner> = match &cfg.train {
        Learning::Value(_) => Box::new(crate::trainer::Trainer::open(cfg, &mut folder, pointer)?),
        Learning::Ppo(_) => Box::new(crate::ppo::run::PpoLearner::open(
            cfg,
            &mut folder,
            pointer,
        )?),
    };
    drive(learner.as_mut(), &folder, opts.stop, opts.progress)
}

/// The loop every learner runs in: stop, advance, checkpoint; then the final model and
/// its test.
pub(crate) fn drive(
    learner: &mut dyn Learner,
    folder: &RunFolder,
    stop: Option<&AtomicBool>,
    mut progress: Option<&mut dyn FnMut(&Progress)>,
) -> Result<TrainEnd, LearnError> {
    let mut report = |p: Progress| {
        if let Some(f) = progress.as_mut() {
            f(&p)
        }
    };
    let start = Instant::now();
    loop {
        if learner.can_stop() && stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            learner.save(folder)?;
            return Ok(TrainEnd::Stopped {
                episodes: learner.done(),
            });
        }
        match learner.advance(folder, &mut report)? {
            Advance::Continue { checkpoint: true } => learner.save(folder)?,
            Advance::Continue { checkpoint: false } => {}
            Advance::Finished => break,
        }
    }
    learner.save_model(&folder.dir().join("model.safetensors"))?;
    folder.seal_model()?;
    report(Progress::Testing);
    let t = Instant::now();
    let test = learner.test()?;
    folder.write_test(&test, t.elapsed().as_secs_f64())?;
    Ok(TrainEnd::Finished {
        test,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
