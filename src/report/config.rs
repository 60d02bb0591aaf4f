//! What a report compares (configurations and the fit options they share)
//! and what it holds (runs, one row per size probed, the Pareto set).

use crate::fit::{FitReport, FitSettings, SearchMode, SizeVerdict, ToleranceKind};
use ratbrdf_eval::{Basis, Parametrization};
use serde::{Deserialize, Serialize};

/// One configuration of a report: what changes between the fits compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Config {
    /// Polynomial basis.
    pub basis: Basis,
    /// Fitting parametrization.
    pub parametrization: Parametrization,
    /// Omit cross terms.
    pub separable: bool,
}

impl Config {
    /// Name used in tables, legends and file names:
    /// `<basis>-<parametrization>`, with `-separable` appended when separable,
    /// e.g. `chebyshev-light-view-separable`.
    pub fn name(&self) -> String {
        let mut s = format!("{}-{}", self.basis.name(), self.parametrization.cli_name());
        if self.separable {
            s.push_str("-separable");
        }
        s
    }

    /// `base` with this configuration's basis, parametrization and
    /// separability, in [`SearchMode::MinCoeffs`].
    pub fn settings(&self, base: &FitSettings) -> FitSettings {
        FitSettings {
            basis: self.basis,
            parametrization: self.parametrization,
            separable: self.separable,
            mode: SearchMode::MinCoeffs,
            ..base.clone()
        }
    }
}

/// Every combination of `bases`, `params` and `separable`, basis outermost
/// and separability innermost, without duplicates (first occurrence kept).
pub fn configurations(bases: &[Basis], params: &[Parametrization], separable: &[bool]) -> Vec<Config> {
    let mut out: Vec<Config> = vec![];
    for &basis in bases {
        for &parametrization in params {
            for &sep in separable {
                let c = Config { basis, parametrization, separable: sep };
                if !out.contains(&c) {
                    out.push(c);
                }
            }
        }
    }
    out
}

/// The fit options a report takes, shared by every configuration; turned
/// into [`FitSettings`] by [`FitOptions::settings`]. Everything else keeps
/// the [`FitSettings`] default.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Tolerance: half width (absolute) or fraction (relative). Default: 0.5.
    pub dt: f64,
    /// Relative tolerance instead of absolute. Default: false.
    pub relative: bool,
    /// Keep only the retroreflection half. Default: false.
    pub retro_half: bool,
    /// Smallest coefficient count tried. Default: 2.
    pub min_coeffs: usize,
    /// Largest coefficient count tried. Default: 100.
    pub max_coeffs: usize,
    /// Time limit of each configuration's search, seconds (0 = none). Default: 0.
    pub time_limit: f64,
    /// Worker threads (0 = all cores). Default: 0.
    pub threads: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        let s = FitSettings::default();
        FitOptions {
            dt: s.tolerance.dt,
            relative: false,
            retro_half: s.selection.retro_half,
            min_coeffs: s.min_coeffs,
            max_coeffs: s.max_coeffs,
            time_limit: s.time_limit,
            threads: s.threads,
        }
    }
}

impl FitOptions {
    /// The settings these options describe (minimal-count search).
    pub fn settings(&self) -> FitSettings {
        let mut s = FitSettings {
            min_coeffs: self.min_coeffs,
            max_coeffs: self.max_coeffs,
            time_limit: self.time_limit,
            threads: self.threads,
            mode: SearchMode::MinCoeffs,
            ..FitSettings::default()
        };
        s.tolerance.dt = self.dt;
        s.tolerance.kind = if self.relative { ToleranceKind::Relative } else { ToleranceKind::Absolute };
        s.selection.retro_half = self.retro_half;
        s
    }
}

/// The fit of one configuration.
#[derive(Clone, Debug, Serialize)]
pub struct ConfigRun {
    /// The configuration.
    pub config: Config,
    /// Its fit report (with the model, when one was verified).
    pub report: FitReport,
    /// Per channel, per size in the order probed: wall-clock seconds from
    /// the start of this configuration's fit to the end of the size
    /// (setup, earlier channels and earlier sizes included).
    pub cumulative_seconds: Vec<Vec<f64>>,
}

/// One size probed by one configuration: a row of `sizes.csv`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SizeRow {
    /// Index of the configuration in [`Report::runs`].
    pub run: usize,
    /// Configuration name ([`Config::name`]).
    pub config: String,
    /// Channel name.
    pub channel: String,
    /// Coefficient count `N = np + nq`.
    pub n: usize,
    /// Numerator terms of the best feasible split (none without one).
    pub np: Option<usize>,
    /// Denominator terms of the best feasible split.
    pub nq: Option<usize>,
    /// Verdict of the size.
    pub verdict: SizeVerdict,
    /// Linf of the best feasible split.
    pub linf: Option<f64>,
    /// L2 (RMS) of the best feasible split.
    pub l2: Option<f64>,
    /// QPs solved, summed over the splits.
    pub qps: usize,
    /// Largest final active set over the splits.
    pub active_rows: usize,
    /// Wall time of the size, seconds.
    pub seconds: f64,
    /// Wall-clock seconds from the start of the configuration's fit to the
    /// end of this size.
    pub cumulative_seconds: f64,
}

/// Everything a report holds: the runs, their rows, the Pareto set and the
/// best configuration.
#[derive(Clone, Debug)]
pub struct Report {
    /// Data source.
    pub source: String,
    /// One run per configuration, in the order fitted.
    pub runs: Vec<ConfigRun>,
    /// One row per size probed, configurations in order, each in probing order.
    pub rows: Vec<SizeRow>,
    /// Indices into `rows` of the Pareto-optimal feasible sizes over
    /// `(cumulative_seconds, l2)` (see [`pareto_front`](super::pareto_front)), by increasing time.
    pub pareto: Vec<usize>,
    /// Index into `runs` of the best configuration (see [`best_run`](super::best_run)).
    pub best: Option<usize>,
}
