//! `SimError`: everything that can go wrong in the simulator crate.

use std::path::PathBuf;

/// The simulator crate's error. Messages name the file and field and say what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration or scene value out of its allowed range.
    #[error("{field} = {value}: must be {allowed}")]
    Invalid {
        field: String,
        value: String,
        allowed: String,
    },
    /// A file that could not be read or parsed; `message` names the field where possible.
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    /// An I/O failure on `path` (the message is included, not chained, so that one line
    /// tells all).
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
}

impl SimError {
    /// An out-of-range value of `field`.
    pub fn invalid(field: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        SimError::Invalid {
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// Attaches a file path to an error.
    pub fn in_file(self, path: &std::path::Path) -> Self {
        match self {
            SimError::Invalid {
                field,
                value,
                allowed,
            } => SimError::File {
                path: path.to_path_buf(),
                message: format!("{field} = {value}: must be {allowed}"),
            },
            SimError::File { message, .. } => SimError::File {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        }
    }
}
