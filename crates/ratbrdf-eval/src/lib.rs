//! # ratbrdf-eval
//!
//! The lean side of ratbrdf: what a renderer needs to load and evaluate a
//! fitted rational BRDF, without the fitting stack (no QP solver, no thread
//! pool, no command line). It holds the parametrizations ([`param`]), the
//! polynomial bases ([`basis`]), the model type and its evaluator
//! ([`model`]), and the versioned model files ([`format`](mod@format)).
//!
//! ```
//! use ratbrdf_eval::{Model, format};
//! # fn demo(bytes: &[u8]) -> Result<(), ratbrdf_eval::format::FormatError> {
//! let model: Model = format::decode(bytes)?;
//! let eval = model.evaluator();
//! let fr = eval.eval(0, [0.0, 0.0, 1.0], [0.3, 0.0, 0.954]);
//! # let _ = fr; Ok(()) }
//! ```
#![warn(missing_docs)]
// `!(x >= t)` is used on purpose throughout: it is true for NaN, so a NaN
// value fails a check instead of passing it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod basis;
pub mod format;
mod lanes;
mod math;
pub mod model;
pub mod pack;
pub mod param;
pub mod sampler;

pub use basis::Basis;
pub use format::FormatError;
pub use model::{Channel, ChannelStats, DomainMap, Evaluator, Model, OutputUnit, Poly, Prefactor};
pub use param::{Dirs, Parametrization};
pub use sampler::{Sample, Sampler, SamplerSettings};

use std::path::{Path, PathBuf};

/// A model file that could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file was read but is not a valid model.
    #[error("{path}: {source}")]
    Format {
        /// File path.
        path: PathBuf,
        /// Underlying error.
        source: FormatError,
    },
}

/// Loads a model file (JSON or binary, recognised by content).
pub fn load(path: impl AsRef<Path>) -> Result<Model, LoadError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.into(), source })?;
    format::decode(&bytes).map_err(|source| LoadError::Format { path: path.into(), source })
}
