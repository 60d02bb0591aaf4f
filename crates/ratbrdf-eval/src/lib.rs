//! # ratbrdf-eval
//!
//! The lean side of ratbrdf: what a renderer needs to load and evaluate a
//! fitted rational BRDF, without the fitting stack (no QP solver, no thread
//! pool, no command line). It holds the parametrizations ([`param`]), the
//! polynomial bases ([`basis`]), the model type and its evaluator
//! ([`model`]), and the versioned model files ([`format`](mod@format)).
//!
//! ## Loading and evaluating a model
//!
//! ```
//! // The 48-coefficient model fitted from the bundled data (give your own file's path).
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf");
//! let model = ratbrdf_eval::load(path)?; // .json or .rbrdf, recognised by content
//! let ev = model.evaluator(); // once per model: Send + Sync, no allocation per call
//!
//! // Unit vectors in the shading frame (normal +z), both pointing away from
//! // the surface: `wi` towards the light, `wo` towards the viewer.
//! let t = 30f64.to_radians();
//! let light = [t.sin(), 0.0, t.cos()];
//! let fr = ev.eval(0, light, light); // f_r (1/sr) of channel 0 at the retro direction
//! let fr_cos = ev.eval_cos(0, light, light); // f_r cos(theta_o), what goniophotometers store
//! assert!(fr > 0.0 && (fr_cos - fr * light[2]).abs() <= 1e-12 * fr);
//! assert_eq!(ev.eval(0, light, [0.0, 0.0, -1.0]), 0.0); // 0 below the surface
//!
//! // Many pairs: eight at a time in SIMD lanes, bit for bit the values of single calls.
//! let views: Vec<[f64; 3]> = (0..64).map(|i| (0.02 * i as f64).sin_cos()).map(|(s, c)| [s, 0.0, c]).collect();
//! let lights = vec![light; views.len()];
//! let mut out = vec![0.0; views.len()];
//! ev.eval_batch(0, &lights, &views, &mut out);
//! assert_eq!(out[10], ev.eval(0, light, views[10]));
//! # Ok::<(), ratbrdf_eval::LoadError>(())
//! ```
//!
//! Bytes from an asset system decode with [`format::decode`]; scene packs
//! (`ratbrdf pack`) load with [`pack::load`] and give a model per material
//! name. `docs/renderers.md` has the conventions and the C API.
#![warn(missing_docs)]
// `!(x >= t)` is used on purpose throughout: it is true for NaN, so a NaN
// value fails a check instead of passing it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod alta;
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

/// Loads a model file (JSON, binary or an ALTA rational function file,
/// recognised by content; see [`format::decode`]).
///
/// ```
/// let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data");
/// let json = ratbrdf_eval::load(format!("{dir}/reference-model.json"))?;
/// let binary = ratbrdf_eval::load(format!("{dir}/reference-model.rbrdf"))?;
/// assert_eq!(json, binary); // the two encodings of one model
/// assert_eq!(json.channels[0].coeff_count(), 48);
///
/// // A missing or damaged file is an error that names it.
/// let err = ratbrdf_eval::load(format!("{dir}/no-such-model.rbrdf")).unwrap_err();
/// assert!(err.to_string().contains("no-such-model.rbrdf"));
/// # Ok::<(), ratbrdf_eval::LoadError>(())
/// ```
pub fn load(path: impl AsRef<Path>) -> Result<Model, LoadError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.into(), source })?;
    format::decode(&bytes).map_err(|source| LoadError::Format { path: path.into(), source })
}
