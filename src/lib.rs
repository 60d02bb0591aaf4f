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
//! ## Fitting a file
//!
//! [`fit()`] takes the samples and the settings, and returns a report whose
//! `model` is there only when a fit was found and verified. This is the
//! command line's default job (`cargo run --release`): the bundled sparse
//! file, its retro half, absolute tolerance 1.5. It takes about half a
//! second in a release build.
//!
//! ```
//! use ratbrdf::{data, fit, FitSettings, NoProgress};
//! use std::path::Path;
//!
//! // Paths are relative to the working directory (the repository root here).
//! let samples = data::read_data(Path::new("data/retro-3M-jaune.dat"))?; // any format, read by content
//! let mut settings = FitSettings::default(); // back vector, Chebyshev, f >= 0 proven, L2 objective
//! settings.selection.retro_half = true;
//! settings.tolerance.dt = 1.5; // every sample within 1.5 (the data's unit)
//! let report = fit(&samples, &settings, &NoProgress)?;
//!
//! let model = report.model.as_ref().expect("a verified fit");
//! let channel = &report.channels[0];
//! let best = channel.best.as_ref().unwrap();
//! let n = model.channels[0].coeff_count();
//! println!("N = {n} (np {}, nq {}), Linf {:.4}, L2 {:.4}", best.np, best.nq, best.linf, best.l2);
//! assert!(best.linf <= 1.5);
//! // Checked again after the solve, through the renderer's evaluator:
//! let check = report.verification.as_ref().unwrap();
//! assert_eq!(check.outside, 0);
//!
//! // Save it (the extension picks the format: .json, .rbrdf, .brdf/.func) ...
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("tape.rbrdf");
//! ratbrdf::output::models::save(model, &path)?;
//! // ... and load it back as a renderer would, with the lean evaluator crate.
//! let loaded = ratbrdf::eval::load(&path)?;
//! let ev = loaded.evaluator();
//! let t = 30f64.to_radians();
//! let light = [t.sin(), 0.0, t.cos()];
//! let fr = ev.eval(0, light, light); // f_r at the retro direction of the 30 degree incidence
//! assert!(fr > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The settings mirror `ratbrdf fit`'s options (`docs/reference.md`); the
//! user guide (`docs/guide.md`) says which to choose.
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
    OutlierBudget, Progress, ProgressEvent, Pruning, QpSettings, SearchMode, Selection, SizeVerdict, SparseTerms,
    TermPair, Tolerance, ToleranceKind,
};
pub use ratbrdf_eval as eval;
pub use ratbrdf_eval::basis::TermFamily;
pub use ratbrdf_eval::{Basis, Model, Parametrization, Prefactor};
