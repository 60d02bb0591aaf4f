//! # ratbrdf
//!
//! Fits measured BRDF samples with rational functions `f = c P / Q` that stay
//! inside a tolerance of every sample, with the smallest coefficient count,
//! and verifies the result: every sample inside its segment, `Q > 0` over
//! the whole fitting domain. The method is vertical-segment rational
//! interpolation (Pacanowski et al. 2012) in the light-view or back-vector
//! parametrizations of Belcour et al. 2014; `docs/method.md` has the maths
//! and `docs/architecture.md` the module map.
//!
//! | module | layer |
//! |---|---|
//! | [`data`] | samples and data files (ALTA text, CSV, `.rbdata`, MERL) |
//! | [`fit`](mod@fit) | the fitting engine: settings, search, active-set QP, positivity certificate, verification |
//! | [`output`] | model files, shaders, scene packs |
//! | [`report`] | comparison reports: tables and plots over configurations |
//! | [`analysis`] | the paper's analysis: lobe moments, parametric models, Table 1 |
//! | [`batch`] | material databases: manifests, content-addressed jobs, shards for Slurm and Kubernetes |
//! | [`io`] | atomic file writes |
//!
//! ```no_run
//! use ratbrdf::{data, fit, FitSettings, NoProgress};
//! let samples = data::read_alta("data/retro-3M-jaune.dat")?;
//! let mut settings = FitSettings::default();
//! settings.selection.retro_half = true;
//! let report = fit(&samples, &settings, &NoProgress)?;
//! if let Some(model) = &report.model {
//!     println!("{} coefficients", model.channels[0].coeff_count());
//! }
//! # Ok::<(), ratbrdf::Error>(())
//! ```
#![warn(missing_docs)]
// `!(x >= t)` is used on purpose throughout: it is true for NaN, so a NaN
// value fails a check instead of passing it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

// Layers, each importing only from the ones below it (checked by
// tests/layout.rs): batch, report and analysis -> output -> fit -> data -> io, error
// -> the evaluator crate. The command line (src/cli, the binary) sits on top.
pub mod analysis;
pub mod batch;
pub mod data;
mod error;
pub mod fit;
pub mod io;
pub mod output;
pub mod report;

pub use error::{Error, Result};
pub use fit::{
    fit, ChannelReport, ChannelStatus, DegreeCaps, FitReport, FitSettings, NoProgress, NoiseWidth, Objective,
    OutlierBudget, Progress, ProgressEvent, Pruning, QpSettings, SearchMode, Selection, SizeVerdict, TermPair,
    Tolerance, ToleranceKind,
};
pub use ratbrdf_eval as eval;
pub use ratbrdf_eval::basis::TermFamily;
pub use ratbrdf_eval::{Basis, Model, Parametrization, Prefactor};
