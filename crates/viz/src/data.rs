//! The training logs. A value run's are `train.csv` (one row per training episode) and
//! `val.csv` (one row per validation); a PPO run's are `updates.csv` (one row per update)
//! and its own `val.csv` (first column `update`). Their schema, row types and formats are
//! `herd_runlog`'s (the one module the learners write through); this module reads them as
//! figures need them ([`run_kind`] tells the two folders apart), its errors [`VizError`]s.

use std::path::{Path, PathBuf};

pub use herd_runlog::{PpoValRow, TrainRow, UpdateRow, ValRow};

use crate::VizError;

/// The exact header of `train.csv` (the schema's, [`herd_runlog::value::TRAIN`]).
pub const TRAIN_HEADER: &[&str] = herd_runlog::value::TRAIN.columns;

/// The exact header of a value run's `val.csv` ([`herd_runlog::value::VAL`]).
pub const VAL_HEADER: &[&str] = herd_runlog::value::VAL.columns;

impl From<herd_runlog::RunlogError> for VizError {
    fn from(e: herd_runlog::RunlogError) -> VizError {
        match e {
            herd_runlog::RunlogError::Io { path, err } => VizError::Io { path, err },
            herd_runlog::RunlogError::Csv {
                path,
                line,
                message,
            } => VizError::Csv {
                path,
                line,
                message,
            },
        }
    }
}

/// Reads `train.csv`. An empty file or one with only the header gives no rows.
pub fn read_train_csv(path: &Path) -> Result<Vec<TrainRow>, VizError> {
    Ok(herd_runlog::read(path)?)
}

/// Reads `val.csv`. An empty file or one with only the header gives no rows.
pub fn read_val_csv(path: &Path) -> Result<Vec<ValRow>, VizError> {
    Ok(herd_runlog::read(path)?)
}

/// Writes `train.csv` (header included, even with no rows), as the trainer writes it.
pub fn write_train_csv(path: &Path, rows: &[TrainRow]) -> Result<(), VizError> {
    Ok(herd_runlog::write(path, rows)?)
}

/// Writes `val.csv` (header included, even with no rows), as the trainer writes it.
pub fn write_val_csv(path: &Path, rows: &[ValRow]) -> Result<(), VizError> {
    Ok(herd_runlog::write(path, rows)?)
}

/// One training run's logs.
#[derive(Clone, Debug, PartialEq)]
pub struct RunLogs {
    pub label: String,
    pub dir: PathBuf,
    /// Rows of `train.csv`, sorted by episode.
    pub train: Vec<TrainRow>,
    /// Rows of `val.csv` (none when the file is missing), sorted by episode.
    pub val: Vec<ValRow>,
}

/// Reads `dir/train.csv` (required) and `dir/val.csv` (optional).
pub fn load_run(label: &str, dir: &Path) -> Result<RunLogs, VizError> {
    let mut train = read_train_csv(&dir.join("train.csv"))?;
    let val_path = dir.join("val.csv");
    let mut val = if val_path.exists() {
        read_val_csv(&val_path)?
    } else {
        Vec::new()
    };
    train.sort_by_key(|r| r.episode);
    val.sort_by_key(|r| r.episode);
    Ok(RunLogs {
        label: label.to_string(),
        dir: dir.to_path_buf(),
        train,
        val,
    })
}

/// Which learner wrote a run folder, as [`run_kind`] tells from its logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunKind {
    /// A value-based run (`[train] algorithm = "value"`): `train.csv`, plotted against
    /// training episodes.
    Value,
    /// A PPO run (`[train] algorithm = "ppo"`): `updates.csv`, plotted against environment
    /// steps.
    Ppo,
}

impl RunKind {
    /// The learner's name in messages ("value", "PPO").
    pub fn name(self) -> &'static str {
        match self {
            RunKind::Value => "value",
            RunKind::Ppo => "PPO",
        }
    }
}

/// Tells a value run's folder (it has `train.csv`) from a PPO run's (it has `updates.csv`);
/// a folder with neither (or no folder) is a [`VizError::Run`] naming it and what was
/// expected.
pub fn run_kind(dir: &Path) -> Result<RunKind, VizError> {
    let expected = format!(
        "expected a run folder of `herd train`: a value run's (with {}) or a PPO run's (with {})",
        herd_runlog::value::TRAIN.file,
        herd_runlog::ppo::UPDATES.file
    );
    let message = if !dir.is_dir() {
        format!("no such folder; {expected}")
    } else if herd_runlog::is_ppo_folder(dir) {
        return Ok(RunKind::Ppo);
    } else if dir.join(herd_runlog::value::TRAIN.file).exists() {
        return Ok(RunKind::Value);
    } else {
        format!("not a run folder: it has neither log; {expected}")
    };
    Err(VizError::Run {
        path: dir.to_path_buf(),
        message,
    })
}

/// One PPO run's logs.
#[derive(Clone, Debug, PartialEq)]
pub struct PpoLogs {
    pub label: String,
    pub dir: PathBuf,
    /// Rows of `updates.csv`, sorted by update.
    pub updates: Vec<UpdateRow>,
    /// Rows of its `val.csv` (none when the file is missing), sorted by update.
    pub val: Vec<PpoValRow>,
}

/// Reads a PPO run's `dir/updates.csv` (required) and `dir/val.csv` (optional).
pub fn load_ppo_run(label: &str, dir: &Path) -> Result<PpoLogs, VizError> {
    let mut updates: Vec<UpdateRow> = herd_runlog::read(&dir.join(herd_runlog::ppo::UPDATES.file))?;
    let val_path = dir.join(herd_runlog::ppo::VAL.file);
    let mut val: Vec<PpoValRow> = if val_path.exists() {
        herd_runlog::read(&val_path)?
    } else {
        Vec::new()
    };
    updates.sort_by_key(|r| r.update);
    val.sort_by_key(|r| r.update);
    Ok(PpoLogs {
        label: label.to_string(),
        dir: dir.to_path_buf(),
        updates,
        val,
    })
}

/// Labels run folders by their folder names (for [`crate::plot_learning_curves`]).
pub fn label_runs(dirs: &[PathBuf]) -> Vec<(String, PathBuf)> {
    dirs.iter()
        .map(|d| {
            let label = d
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| d.display().to_string());
            (label, d.clone())
        })
        .collect()
}

/// Groups labelled runs whose labels differ only in a trailing `-seed<K>` (as `herd
/// reproduce` names its run folders) under the label without it, in order of first
/// appearance; other runs stay groups of one (for [`crate::plot_seed_curves`]).
pub fn group_by_seed(runs: &[(String, PathBuf)]) -> Vec<(String, Vec<PathBuf>)> {
    let mut groups: Vec<(String, Vec<PathBuf>)> = Vec::new();
    for (label, dir) in runs {
        let base = match label.rsplit_once("-seed") {
            Some((base, k)) if !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()) => base,
            _ => label.as_str(),
        };
        match groups.iter_mut().find(|g| g.0 == base) {
            Some(g) => g.1.push(dir.clone()),
            None => groups.push((base.to_string(), vec![dir.clone()])),
        }
    }
    groups
}
