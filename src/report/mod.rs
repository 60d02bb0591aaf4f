//! Comparison reports: the coefficient-count search run for several
//! configurations (basis, parametrization, separable or not) on one data
//! set, tabulated per size probed and plotted.
//!
//! [`run`] fits every [`Config`] in turn (each with its own time limit) and
//! records, besides each [`FitReport`](crate::fit::FitReport), the wall-clock time since the start
//! of that configuration's fit at the end of every size. [`size_rows`] turns
//! the reports into one [`SizeRow`] per size probed, [`pareto_front`] finds
//! the non-dominated `(cumulative time, L2)` points, and [`render`] /
//! [`write()`] produce the output files described in `docs/report.md`:
//! `sizes.csv`, `sizes.md`, `summary.md`, `pareto.csv`, `report.json`,
//! `error_vs_time.svg`, `error_vs_coeffs.svg`, `incidence_<deg>.svg` and
//! `model-<config>.json`.
//!
//! The module never prints; progress goes through [`ReportProgress`].
//!
//! | file | contents |
//! |---|---|
//! | `config.rs` | [`Config`], [`configurations`], [`FitOptions`], [`ConfigRun`], [`SizeRow`], [`Report`] |
//! | `run.rs` | [`run`] (one fit per configuration), [`ReportProgress`], [`assemble`] |
//! | `tables.rs` | [`size_rows`], [`pareto_front`], [`best_run`], the CSV, Markdown and JSON tables |
//! | `plots.rs` | the SVG plots |
//! | `files.rs` | [`render`] and [`write()`] |

mod config;
mod files;
mod plots;
mod run;
mod tables;

pub use config::{configurations, Config, ConfigRun, FitOptions, Report, SizeRow};
pub use files::{render, write};
pub use plots::{incidences, plot_error_vs_coeffs, plot_error_vs_time, plot_incidences, DEFAULT_PLANE_TOL};
pub use run::{assemble, run, ReportProgress};
pub use tables::{
    best_run, pareto_csv, pareto_front, report_json, size_rows, sizes_csv, sizes_markdown, summary_markdown,
    SIZES_COLUMNS,
};
