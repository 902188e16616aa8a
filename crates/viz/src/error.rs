//! The one error type of the crate.

use std::path::PathBuf;

/// Everything that can go wrong while reading inputs or writing a figure. Every variant names
/// the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// A file could not be read or written. The message ends with the operating system's
    /// error, so `err` is not also given as the error's `source()` (which anyhow's `{:#}`
    /// would print a second time).
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    /// A CSV file is malformed (wrong header, wrong number of fields, a field that does not
    /// parse). `line` is 1-based; the header is line 1.
    #[error("{}, line {line}: {message}", path.display())]
    Csv {
        path: PathBuf,
        line: u64,
        message: String,
    },
    /// The plotting library failed while drawing or saving the figure at `path`.
    #[error("{}: cannot draw the figure: {message}", path.display())]
    Draw { path: PathBuf, message: String },
    /// The GIF encoder failed while writing `path`.
    #[error("{}: cannot encode the GIF: {message}", path.display())]
    Gif { path: PathBuf, message: String },
    /// The inputs or options given for the figure at `path` cannot make a figure
    /// (no panels, a record without frames, a zero size, value and PPO runs in one
    /// figure, …).
    #[error("{}: {message}", path.display())]
    Input { path: PathBuf, message: String },
    /// The folder `path` is not a run folder the figure can read (neither a value run's,
    /// with `train.csv`, nor a PPO run's, with `updates.csv`).
    #[error("{}: {message}", path.display())]
    Run { path: PathBuf, message: String },
}

impl VizError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> VizError {
        let path = path.into();
        move |err| VizError::Io { path, err }
    }

    pub(crate) fn input(path: impl Into<PathBuf>, message: impl Into<String>) -> VizError {
        VizError::Input {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Turns any displayable error (plotters' drawing errors) into a message.
pub(crate) trait OrMsg<T> {
    fn msg(self) -> Result<T, String>;
}

impl<T, E: std::fmt::Display> OrMsg<T> for Result<T, E> {
    fn msg(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}
