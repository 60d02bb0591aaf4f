//! Errors: invalid input and I/O only. Numerical outcomes (infeasible at a
//! size, solver stalled, time limit) are statuses in the fit report, never
//! an `Err`.

use std::path::PathBuf;
use thiserror::Error;

/// Everything that can go wrong before or around a fit, as opposed to how a
/// fit turns out.
#[derive(Debug, Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A data file has a bad line.
    #[error("{path}:{line}: {msg}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A data file is readable but unusable as a whole (e.g. no samples).
    #[error("{path}: {msg}")]
    Data {
        /// The file (or a description of the source).
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A setting is out of range or inconsistent.
    #[error("invalid setting: {0}")]
    Settings(String),
    /// A model file could not be loaded.
    #[error(transparent)]
    Load(#[from] ratbrdf_eval::LoadError),
    /// A model could not be encoded.
    #[error("{path}: {msg}")]
    Encode {
        /// The output file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
}

/// Result alias of the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
}
