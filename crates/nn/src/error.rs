//! The crate's error type.

use std::path::PathBuf;

/// Errors from checkpoint I/O and validation. Messages name the file (or the
/// in-memory source) and, where one is involved, the tensor.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// An operating-system I/O error while reading or writing `path`.
    #[error("{path}: I/O error: {source}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a valid safetensors container (bad header, truncated, ...).
    #[error("{source_name}: invalid safetensors file: {reason}")]
    Format {
        /// File path or other description of the byte source.
        source_name: String,
        /// What is wrong.
        reason: String,
    },
    /// A tensor the network needs is absent.
    #[error("{source_name}: missing tensor `{tensor}`")]
    MissingTensor {
        /// File path or other description of the byte source.
        source_name: String,
        /// The tensor name, e.g. `mlp1.0.weight`.
        tensor: String,
    },
    /// A tensor is present but unusable (wrong dtype, wrong shape, non-finite value,
    /// truncated data).
    #[error("{source_name}: tensor `{tensor}`: {reason}")]
    BadTensor {
        /// File path or other description of the byte source.
        source_name: String,
        /// The tensor name.
        tensor: String,
        /// What is wrong.
        reason: String,
    },
    /// The file holds another kind of network (e.g. a CADRL checkpoint given to SARL).
    #[error("{source_name}: the file holds a `{found}` network, not a `{expected}` network")]
    WrongKind {
        /// File path or other description of the byte source.
        source_name: String,
        /// The kind asked for ([`crate::ValueNet::kind`]).
        expected: &'static str,
        /// The kind the file holds.
        found: &'static str,
    },
    /// The configuration is unusable (e.g. a zero layer width).
    #[error("invalid configuration: {0}")]
    Config(String),
}
