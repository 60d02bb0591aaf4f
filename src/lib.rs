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

pub mod analysis;
pub mod convert;
pub mod data;
mod error;
pub mod export;
pub mod fit;
pub mod io;
pub mod merl;
pub mod models;
pub mod poles;
mod qp;
pub mod report;
pub mod scene;
pub mod search;
pub mod settings;

pub use error::{Error, Result};
pub use ratbrdf_eval as eval;
pub use ratbrdf_eval::{Basis, Model, Parametrization, Prefactor};
pub use search::{fit, ChannelReport, ChannelStatus, FitReport, NoProgress, Progress, ProgressEvent, SizeVerdict};
pub use settings::{DegreeCaps, FitSettings, Objective, QpSettings, SearchMode, Selection, Tolerance, ToleranceKind};
