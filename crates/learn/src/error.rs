//! `LearnError`: everything that can go wrong in the learning crate.

use std::path::PathBuf;

/// The learning crate's error. Messages name the file and field and say how to fix it.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A configuration problem; `source_name` is the file (or `--set`).
    #[error("{source_name}: {message}")]
    Config {
        source_name: String,
        message: String,
    },
    /// A run folder or checkpoint that cannot be used.
    #[error("{}: {message}", path.display())]
    Run { path: PathBuf, message: String },
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    /// An observation a policy cannot act on (a NaN, the wrong kinematics).
    #[error("observation: {0}")]
    Observation(String),
    #[error(transparent)]
    Sim(#[from] herd_sim::SimError),
    #[error(transparent)]
    Nn(#[from] herd_nn::NnError),
}

impl LearnError {
    pub(crate) fn io(path: &std::path::Path, err: std::io::Error) -> Self {
        LearnError::Io {
            path: path.to_path_buf(),
            err,
        }
    }

    pub(crate) fn run(path: &std::path::Path, message: impl Into<String>) -> Self {
        LearnError::Run {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, fsync, rename.
/// A crash leaves either the old file or the new one, never half of one.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<(), LearnError> {
    use std::io::Write;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = match dir {
        Some(d) => d.join(format!(".{name}.tmp")),
        None => PathBuf::from(format!(".{name}.tmp")),
    };
    let mut f = std::fs::File::create(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    f.write_all(bytes).map_err(|e| LearnError::io(&tmp, e))?;
    f.sync_all().map_err(|e| LearnError::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| LearnError::io(path, e))?;
    Ok(())
}
