//! The training logs: `train.csv` (one row per training episode) and `val.csv` (one row per
//! validation), their row types, readers and writers.
//!
//! The row types are serde structs whose field order is the files' column order, so a
//! trainer can write them with [`write_train_csv`] / [`write_val_csv`] (or any `csv` writer)
//! and this crate reads them back with [`read_train_csv`] / [`read_val_csv`].

use std::path::{Path, PathBuf};

use herd_sim::Outcome;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::VizError;

/// The exact header of `train.csv`.
pub const TRAIN_HEADER: [&str; 10] = [
    "episode",
    "stage",
    "stage_episode",
    "humans",
    "epsilon",
    "outcome",
    "steps",
    "time",
    "discounted_reward",
    "loss",
];

/// The exact header of `val.csv`.
pub const VAL_HEADER: [&str; 9] = [
    "episode",
    "stage",
    "stage_episode",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "nav_time",
    "danger_per_episode",
    "discounted_reward",
];

/// One training episode (a row of `train.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainRow {
    /// Global episode index, from 0, across curriculum stages.
    pub episode: u64,
    /// Curriculum stage (1 or 2).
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

/// One validation (a row of `val.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValRow {
    /// Training episodes done when validated.
    pub episode: u64,
    pub stage: u32,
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

/// Reads `train.csv`. An empty file or one with only the header gives no rows.
pub fn read_train_csv(path: &Path) -> Result<Vec<TrainRow>, VizError> {
    read_csv(path, &TRAIN_HEADER)
}

/// Reads `val.csv`. An empty file or one with only the header gives no rows.
pub fn read_val_csv(path: &Path) -> Result<Vec<ValRow>, VizError> {
    read_csv(path, &VAL_HEADER)
}

/// Writes `train.csv` (header included, even with no rows).
pub fn write_train_csv(path: &Path, rows: &[TrainRow]) -> Result<(), VizError> {
    write_csv(path, &TRAIN_HEADER, rows)
}

/// Writes `val.csv` (header included, even with no rows).
pub fn write_val_csv(path: &Path, rows: &[ValRow]) -> Result<(), VizError> {
    write_csv(path, &VAL_HEADER, rows)
}

fn csv_error(path: &Path, header: &[&str], err: csv::Error) -> VizError {
    csv_error_in(path, header, err, None)
}

/// `record`: the raw row, to find the column of an error serde reports without one (an
/// unknown outcome).
fn csv_error_in(
    path: &Path,
    header: &[&str],
    err: csv::Error,
    record: Option<&csv::StringRecord>,
) -> VizError {
    let line = err
        .position()
        .or_else(|| record.and_then(|r| r.position()))
        .map(|p| p.line())
        .unwrap_or(0);
    let message = match err.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!(
            "{len} fields, expected {expected_len} ({})",
            header.join(",")
        ),
        csv::ErrorKind::Deserialize { err: de, .. } => match de.field() {
            Some(i) => {
                let name = header.get(i as usize).copied().unwrap_or("?");
                format!("column {} `{name}`: {}", i + 1, de.kind())
            }
            None => {
                let outcome = header.iter().position(|h| *h == "outcome");
                match (outcome, record) {
                    (Some(i), Some(r))
                        if r.get(i).is_some_and(|v| {
                            !["ReachGoal", "Collision", "Timeout"].contains(&v)
                        }) =>
                    {
                        format!("column {} `outcome`: {}", i + 1, de.kind())
                    }
                    _ => de.kind().to_string(),
                }
            }
        },
        csv::ErrorKind::Utf8 { .. } => "not valid UTF-8".to_string(),
        csv::ErrorKind::Io(e) => e.to_string(),
        _ => err.to_string(),
    };
    VizError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    }
}

fn read_csv<T: DeserializeOwned>(path: &Path, header: &[&str]) -> Result<Vec<T>, VizError> {
    let bytes = std::fs::read(path).map_err(VizError::io(path))?;
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Ok(Vec::new());
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let found = reader
        .headers()
        .map_err(|e| csv_error(path, header, e))?
        .clone();
    if found.iter().ne(header.iter().copied()) {
        return Err(VizError::Csv {
            path: path.to_path_buf(),
            line: found.position().map(|p| p.line()).unwrap_or(1),
            message: format!(
                "header is `{}`, expected `{}`",
                found.iter().collect::<Vec<_>>().join(","),
                header.join(",")
            ),
        });
    }
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| csv_error(path, header, e))?;
        let row = record
            .deserialize(Some(&found))
            .map_err(|e| csv_error_in(path, header, e, Some(&record)))?;
        rows.push(row);
    }
    Ok(rows)
}

fn write_csv<T: Serialize>(path: &Path, header: &[&str], rows: &[T]) -> Result<(), VizError> {
    crate::style::ensure_parent(path)?;
    let fail = |e: csv::Error| VizError::Csv {
        path: path.to_path_buf(),
        line: 0,
        message: format!("cannot write: {e}"),
    };
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_path(path)
        .map_err(fail)?;
    writer.write_record(header).map_err(fail)?;
    for row in rows {
        writer.serialize(row).map_err(fail)?;
    }
    writer.flush().map_err(VizError::io(path))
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
