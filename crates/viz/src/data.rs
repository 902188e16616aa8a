//! The training logs: `train.csv` (one row per training episode) and `val.csv` (one row per
//! validation). Their schema, row types and formats are `herd_runlog`'s (the one module the
//! learners write through); this module reads them as figures need them, its errors
//! [`VizError`]s.

use std::path::{Path, PathBuf};

pub use herd_runlog::{TrainRow, ValRow};

use crate::VizError;

/// The exact header of `train.csv` (the schema's, [`herd_runlog::value::TRAIN`]).
pub const TRAIN_HEADER: &[&str] = herd_runlog::value::TRAIN.columns;

/// The exact header of a value run's `val.csv` ([`herd_runlog::value::VAL`]).
pub const VAL_HEADER: &[&str] = herd_runlog::value::VAL.columns;

impl From<herd_runlog::RunlogError> for VizError {
    fn from(e: herd_runlog::RunlogError) -> VizError {
        match e {
            herd_runlog::RunlogError::Io { path, source } => VizError::Io { path, source },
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
