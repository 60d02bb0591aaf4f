//! Comparison reports: the coefficient-count search run for several
//! configurations (basis, parametrization, separable or not) on one data
//! set, tabulated per size probed and plotted.
//!
//! [`run`] fits every [`Config`] in turn (each with its own time limit) and
//! records, besides each [`FitReport`], the wall-clock time since the start
//! of that configuration's fit at the end of every size. [`size_rows`] turns
//! the reports into one [`SizeRow`] per size probed, [`pareto_front`] finds
//! the non-dominated `(cumulative time, L2)` points, and [`render`] /
//! [`write()`] produce the output files described in `docs/report.md`:
//! `sizes.csv`, `sizes.md`, `summary.md`, `pareto.csv`, `report.json`,
//! `error_vs_time.svg`, `error_vs_coeffs.svg`, `incidence_<deg>.svg` and
//! `model-<config>.json`.
//!
//! The module never prints; progress goes through [`ReportProgress`].

use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::search::{select, FitReport, NoProgress, Progress, ProgressEvent, SizeVerdict};
use crate::settings::{FitSettings, SearchMode, ToleranceKind};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use ratbrdf_eval::{Basis, Parametrization};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// Half width, in radians, of the band `|tv sin dphi| <= DEFAULT_PLANE_TOL`
/// (file's native coordinates) whose samples count as lying in the plane of
/// incidence in the incidence plots. The bundled data has its nearest
/// off-plane samples at 0.0015 rad.
pub const DEFAULT_PLANE_TOL: f64 = 1e-3;

/// Samples whose `theta_l` differ by less than this (radians) belong to the
/// same incidence.
const INCIDENCE_TOL: f64 = 1e-6;

/// Points along the plane of incidence at which the model curve is evaluated.
const CURVE_POINTS: usize = 600;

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

/// Receives the progress of [`run`]; called from worker threads. Every
/// method does nothing by default.
pub trait ReportProgress: Sync {
    /// Configuration `index` of `count` is about to be fitted.
    fn config_started(&self, index: usize, count: usize, config: &Config) {
        let _ = (index, count, config);
    }
    /// An event of the running fit.
    fn fit_event(&self, event: ProgressEvent) {
        let _ = event;
    }
    /// Configuration `index` is done.
    fn config_done(&self, index: usize, run: &ConfigRun) {
        let _ = (index, run);
    }
}

impl ReportProgress for NoProgress {}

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
    /// `(cumulative_seconds, l2)` (see [`pareto_front`]), by increasing time.
    pub pareto: Vec<usize>,
    /// Index into `runs` of the best configuration (see [`best_run`]).
    pub best: Option<usize>,
}

/// Progress adapter: stamps the end of every size and forwards the events.
struct Stamp<'a> {
    start: Instant,
    ends: Mutex<Vec<f64>>,
    inner: &'a dyn ReportProgress,
}

impl Progress for Stamp<'_> {
    fn event(&self, e: ProgressEvent) {
        if let ProgressEvent::SizeDone { .. } = e {
            let t = self.start.elapsed().as_secs_f64();
            self.ends.lock().unwrap_or_else(|p| p.into_inner()).push(t);
        }
        self.inner.fit_event(e);
    }
}

/// Runs the minimal-count search of every configuration on `data`, one
/// after the other, each with `base` as its settings (basis,
/// parametrization and separability replaced, see [`Config::settings`]).
///
/// Every configuration's settings are validated before the first fit.
/// `Err` for invalid settings or unusable data; a configuration without a
/// fit is a status in its report.
pub fn run(data: &Dataset, base: &FitSettings, configs: &[Config], progress: &dyn ReportProgress) -> Result<Report> {
    if configs.is_empty() {
        return Err(Error::Settings("a report needs at least one configuration".into()));
    }
    for c in configs {
        c.settings(base).validate()?;
    }
    let mut runs = vec![];
    for (i, c) in configs.iter().enumerate() {
        progress.config_started(i, configs.len(), c);
        let settings = c.settings(base);
        let stamp = Stamp { start: Instant::now(), ends: Mutex::new(vec![]), inner: progress };
        let report = crate::search::fit(data, &settings, &stamp)?;
        let ends = stamp.ends.into_inner().unwrap_or_else(|p| p.into_inner());
        let run = ConfigRun { config: *c, cumulative_seconds: cumulative(&report, &ends), report };
        progress.config_done(i, &run);
        runs.push(run);
    }
    Ok(assemble(data.source.display().to_string(), runs))
}

/// Splits the recorded size end times per channel; falls back on running
/// sums of the size times if the events do not match the sizes.
fn cumulative(report: &FitReport, ends: &[f64]) -> Vec<Vec<f64>> {
    let total: usize = report.channels.iter().map(|c| c.sizes.len()).sum();
    let mut out = vec![];
    if total == ends.len() {
        let mut k = 0;
        for c in &report.channels {
            out.push(ends[k..k + c.sizes.len()].to_vec());
            k += c.sizes.len();
        }
    } else {
        let mut t = 0.0;
        for c in &report.channels {
            out.push(
                c.sizes
                    .iter()
                    .map(|s| {
                        t += s.seconds;
                        t
                    })
                    .collect(),
            );
        }
    }
    out
}

/// Builds a [`Report`] (rows, Pareto set, best run) from finished runs.
pub fn assemble(source: String, runs: Vec<ConfigRun>) -> Report {
    let rows = size_rows(&runs);
    let feasible: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].l2.is_some()).collect();
    let points: Vec<(f64, f64)> =
        feasible.iter().map(|&i| (rows[i].cumulative_seconds, rows[i].l2.unwrap_or(f64::NAN))).collect();
    let mut pareto: Vec<usize> = pareto_front(&points).into_iter().map(|k| feasible[k]).collect();
    pareto.sort_by(|&a, &b| rows[a].cumulative_seconds.total_cmp(&rows[b].cumulative_seconds).then(a.cmp(&b)));
    let best = best_run(&runs);
    Report { source, runs, rows, pareto, best }
}

/// One [`SizeRow`] per size of every channel of every run, runs in order,
/// each channel's sizes in the order probed.
pub fn size_rows(runs: &[ConfigRun]) -> Vec<SizeRow> {
    let mut rows = vec![];
    for (r, run) in runs.iter().enumerate() {
        let name = run.config.name();
        for (c, ch) in run.report.channels.iter().enumerate() {
            for (k, sz) in ch.sizes.iter().enumerate() {
                let best = sz.best();
                let cum = run.cumulative_seconds.get(c).and_then(|v| v.get(k)).copied().unwrap_or(f64::NAN);
                rows.push(SizeRow {
                    run: r,
                    config: name.clone(),
                    channel: ch.name.clone(),
                    n: sz.n,
                    np: best.map(|b| b.np),
                    nq: best.map(|b| b.nq),
                    verdict: sz.verdict,
                    linf: best.map(|b| b.linf),
                    l2: best.map(|b| b.l2),
                    qps: sz.splits.iter().map(|s| s.qps).sum(),
                    active_rows: sz.splits.iter().map(|s| s.active_rows).max().unwrap_or(0),
                    seconds: sz.seconds,
                    cumulative_seconds: cum,
                });
            }
        }
    }
    rows
}

/// Indices of the non-dominated points of `points = (time, error)`, both
/// minimised, in increasing index order.
///
/// `q` dominates `p` when `q.0 <= p.0`, `q.1 <= p.1` and at least one of
/// the two is strictly smaller. Points with a NaN coordinate are neither
/// kept nor used to dominate others. Equal points do not dominate each
/// other: all copies of a non-dominated point are kept.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len()).filter(|&i| !points[i].0.is_nan() && !points[i].1.is_nan()).collect();
    idx.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(points[a].1.total_cmp(&points[b].1)));
    let mut keep = vec![];
    // Smallest error among points of strictly smaller time.
    let mut before = f64::INFINITY;
    let mut g = 0;
    while g < idx.len() {
        let t = points[idx[g]].0;
        let mut e = g;
        while e < idx.len() && points[idx[e]].0 == t {
            e += 1;
        }
        // Within the group of equal time, sorted by error: the smallest errors.
        let m = points[idx[g]].1;
        if m < before {
            keep.extend(idx[g..e].iter().copied().filter(|&i| points[i].1 == m));
        }
        before = before.min(m);
        g = e;
    }
    keep.sort_unstable();
    keep
}

/// The best configuration among those with a verified model: fewest
/// coefficients (summed over channels), then smallest L2 (mean over
/// channels), then shortest run; `None` when no configuration has a model.
pub fn best_run(runs: &[ConfigRun]) -> Option<usize> {
    let key = |r: &ConfigRun| {
        let n: usize = r.report.channels.iter().filter_map(|c| c.best.as_ref()).map(|b| b.np + b.nq).sum();
        let ch = r.report.channels.len().max(1) as f64;
        let l2: f64 = r.report.channels.iter().filter_map(|c| c.best.as_ref()).map(|b| b.l2).sum::<f64>() / ch;
        (n, l2, r.report.seconds)
    };
    (0..runs.len()).filter(|&i| runs[i].report.model.is_some()).min_by(|&a, &b| {
        let (ka, kb) = (key(&runs[a]), key(&runs[b]));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(ka.2.total_cmp(&kb.2)).then(a.cmp(&b))
    })
}

fn verdict_name(v: SizeVerdict) -> &'static str {
    match v {
        SizeVerdict::Feasible => "feasible",
        SizeVerdict::Infeasible => "infeasible",
        SizeVerdict::Undecided => "undecided",
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// Up to 4 significant digits, for Markdown tables.
fn sig(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if !x.is_finite() {
        x.to_string()
    } else if (1e-3..1e4).contains(&x.abs()) {
        let d = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.d$}")
    } else {
        format!("{x:.3e}")
    }
}

/// Column names of `sizes.csv`, in order.
pub const SIZES_COLUMNS: [&str; 12] = [
    "configuration",
    "channel",
    "n",
    "np",
    "nq",
    "verdict",
    "linf",
    "l2",
    "qps",
    "active_rows",
    "seconds",
    "cumulative_seconds",
];

/// `sizes.csv`: a header ([`SIZES_COLUMNS`]) and one line per row; `np`,
/// `nq`, `linf` and `l2` are empty for a size without a feasible split.
pub fn sizes_csv(rows: &[SizeRow]) -> String {
    let mut s = SIZES_COLUMNS.join(",");
    s.push('\n');
    for r in rows {
        let f = [
            csv_field(&r.config),
            csv_field(&r.channel),
            r.n.to_string(),
            opt(r.np),
            opt(r.nq),
            verdict_name(r.verdict).to_string(),
            opt(r.linf),
            opt(r.l2),
            r.qps.to_string(),
            r.active_rows.to_string(),
            format!("{:.3}", r.seconds),
            format!("{:.3}", r.cumulative_seconds),
        ];
        s.push_str(&f.join(","));
        s.push('\n');
    }
    s
}

/// `sizes.md`: a title line and a Markdown table with the columns of
/// `sizes.csv`, one line per row.
pub fn sizes_markdown(source: &str, rows: &[SizeRow]) -> String {
    let mut s = format!("# Sizes probed: {source}\n\n");
    s += "| configuration | channel | N | np | nq | verdict | Linf | L2 | QPs | active rows | time (s) | cumulative (s) |\n";
    s += "|---|---|--:|--:|--:|---|--:|--:|--:|--:|--:|--:|\n";
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} |\n",
            r.config,
            r.channel,
            r.n,
            opt(r.np),
            opt(r.nq),
            verdict_name(r.verdict),
            r.linf.map(sig).unwrap_or_default(),
            r.l2.map(sig).unwrap_or_default(),
            r.qps,
            r.active_rows,
            r.seconds,
            r.cumulative_seconds
        );
    }
    s
}

fn model_file(c: &Config) -> String {
    format!("model-{}.json", c.name())
}

fn status_name(s: crate::search::ChannelStatus) -> &'static str {
    use crate::search::ChannelStatus::*;
    match s {
        Fitted => "fitted",
        NoFit => "no fit",
        Undecided => "undecided",
        TimeLimit => "time limit",
    }
}

/// `summary.md`: per configuration and channel the outcome of the search
/// (status, chosen size and split, its errors, sizes probed, QPs, time,
/// whether a verified model was written), then the best configuration.
pub fn summary_markdown(report: &Report) -> String {
    let mut s = format!("# Summary: {}\n\n", report.source);
    if let Some(r) = report.runs.first() {
        let st = &r.report.settings;
        s += &format!(
            "Tolerance {} {}, retro half only: {}, sizes {} to {}, prefactor {}, time limit per configuration: {}.\n\n",
            match st.tolerance.kind {
                ToleranceKind::Absolute => "absolute",
                ToleranceKind::Relative => "relative",
            },
            st.tolerance.dt,
            if st.selection.retro_half { "yes" } else { "no" },
            st.min_coeffs,
            st.max_coeffs,
            st.prefactor.name(),
            if st.time_limit > 0.0 { format!("{} s", st.time_limit) } else { "none".into() }
        );
    }
    s += "| configuration | channel | status | N | np | nq | Linf | L2 | sizes | QPs | time (s) | model |\n";
    s += "|---|---|---|--:|--:|--:|--:|--:|--:|--:|--:|---|\n";
    for run in &report.runs {
        for ch in &run.report.channels {
            let b = ch.best.as_ref();
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} |\n",
                run.config.name(),
                ch.name,
                status_name(ch.status),
                opt(b.map(|b| b.np + b.nq)),
                opt(b.map(|b| b.np)),
                opt(b.map(|b| b.nq)),
                b.map(|b| sig(b.linf)).unwrap_or_default(),
                b.map(|b| sig(b.l2)).unwrap_or_default(),
                ch.sizes.len(),
                ch.qps,
                run.report.seconds,
                if run.report.model.is_some() { model_file(&run.config) } else { "none".into() }
            );
        }
    }
    s += "\n";
    match report.best {
        Some(b) => {
            s += &format!(
                "Best configuration: **{}** (fewest coefficients, then smallest L2, then shortest run).\n",
                report.runs[b].config.name()
            )
        }
        None => s += "No configuration gave a verified model.\n",
    }
    s
}

/// `pareto.csv`: the rows of the Pareto set (`configuration, channel, n,
/// np, nq, cumulative_seconds, linf, l2`), by increasing time.
pub fn pareto_csv(report: &Report) -> String {
    let mut s = String::from("configuration,channel,n,np,nq,cumulative_seconds,linf,l2\n");
    for &i in &report.pareto {
        let r = &report.rows[i];
        s += &format!(
            "{},{},{},{},{},{:.3},{},{}\n",
            csv_field(&r.config),
            csv_field(&r.channel),
            r.n,
            opt(r.np),
            opt(r.nq),
            r.cumulative_seconds,
            opt(r.linf),
            opt(r.l2)
        );
    }
    s
}

#[derive(Serialize)]
struct RunJson<'a> {
    name: String,
    model_file: Option<String>,
    #[serde(flatten)]
    run: &'a ConfigRun,
}

#[derive(Serialize)]
struct ReportJson<'a> {
    source: &'a str,
    best: Option<String>,
    pareto: Vec<&'a SizeRow>,
    configurations: Vec<RunJson<'a>>,
}

/// `report.json`: the source, the best configuration's name, the Pareto
/// rows, and per configuration its name, model file (if any), cumulative
/// times and complete [`FitReport`].
pub fn report_json(report: &Report) -> Result<String> {
    let j = ReportJson {
        source: &report.source,
        best: report.best.map(|b| report.runs[b].config.name()),
        pareto: report.pareto.iter().map(|&i| &report.rows[i]).collect(),
        configurations: report
            .runs
            .iter()
            .map(|r| RunJson {
                name: r.config.name(),
                model_file: r.report.model.as_ref().map(|_| model_file(&r.config)),
                run: r,
            })
            .collect(),
    };
    serde_json::to_string_pretty(&j).map_err(|e| Error::Encode { path: "report.json".into(), msg: e.to_string() })
}

/// Distinct incidences `theta_l` (radians, increasing) of a data set in any
/// parametrization; values closer than 1e-6 rad count as one.
pub fn incidences(data: &Dataset) -> Vec<f64> {
    let native = data.to_param(Parametrization::Native);
    let mut v: Vec<f64> = (0..native.len()).map(|i| native.xi(i)[0]).collect();
    v.sort_by(f64::total_cmp);
    let mut groups: Vec<Vec<f64>> = vec![];
    for t in v {
        match groups.last_mut() {
            Some(g) if t - g[g.len() - 1] <= INCIDENCE_TOL => g.push(t),
            _ => groups.push(vec![t]),
        }
    }
    groups.iter().map(|g| g.iter().sum::<f64>() / g.len() as f64).collect()
}

/// File-name label of an incidence: degrees, without decimals when within
/// 0.05 degrees of an integer, else with one.
fn degree_label(tl: f64) -> String {
    let d = tl.to_degrees();
    if (d - d.round()).abs() < 0.05 {
        format!("{:.0}", d.round())
    } else {
        format!("{d:.1}")
    }
}

// ---------------------------------------------------------------------------
// Plots

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Axis range of `vals` with 5% padding; `(0, 1)` when empty, a unit
/// interval around a single value.
fn span(vals: impl IntoIterator<Item = f64>, include_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if include_zero && lo.is_finite() {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let w = if lo == 0.0 { 1.0 } else { 0.5 * lo.abs() };
        return (lo - w, hi + w);
    }
    let pad = 0.05 * (hi - lo);
    (if include_zero && lo == 0.0 { 0.0 } else { lo - pad }, hi + pad)
}

/// Layout of one chart.
struct Axes<'a> {
    /// File name, for error messages.
    name: &'a str,
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x: (f64, f64),
    y: (f64, f64),
    /// Entries of the legend (0: no legend). The y range is extended
    /// upwards so that the legend box, top right, stays clear of the data.
    legend_lines: usize,
    /// Tick labels of x without decimals.
    x_integer: bool,
}

/// Plot height in pixels of the area inside the axes, roughly.
const PLOT_HEIGHT: f64 = 520.0;

/// Draws one chart into an SVG string.
fn svg_chart(a: Axes, draw: impl FnOnce(&mut Chart) -> DrawResult) -> Result<String> {
    let (y0, mut y1) = a.y;
    if a.legend_lines > 0 {
        let f = ((a.legend_lines as f64 * 17.0 + 24.0) / PLOT_HEIGHT).min(0.6);
        y1 = y0 + (y1 - y0) / (1.0 - f);
    }
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (960, 640)).into_drawing_area();
        let res = (|| -> DrawResult {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(a.title, ("sans-serif", 20))
                .margin(18)
                .x_label_area_size(50)
                .y_label_area_size(80)
                .build_cartesian_2d(a.x.0..a.x.1, y0..y1)?;
            let int = |v: &f64| if (v - v.round()).abs() < 1e-6 { format!("{v:.0}") } else { String::new() };
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(a.x_label).y_desc(a.y_label).label_style(("sans-serif", 14));
            if a.x_integer {
                mesh.x_label_formatter(&int);
                let w = a.x.1 - a.x.0;
                if w <= 12.0 {
                    mesh.x_labels(w.floor() as usize + 1);
                }
            }
            mesh.draw()?;
            draw(&mut chart)?;
            if a.legend_lines > 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
            root.present()?;
            Ok(())
        })();
        res.map_err(|e| Error::Encode { path: a.name.into(), msg: e.to_string() })?;
    }
    Ok(buf)
}

/// Curves with at least one feasible size.
fn curves(report: &Report, ser: &[(String, Vec<usize>)]) -> usize {
    ser.iter().filter(|(_, idx)| idx.iter().any(|&i| report.rows[i].l2.is_some())).count()
}

/// The rows of one curve: same run and channel.
fn series(report: &Report) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = vec![];
    let multi = report.runs.iter().any(|r| r.report.channels.len() > 1);
    for (i, r) in report.rows.iter().enumerate() {
        let label = if multi { format!("{} / {}", r.config, r.channel) } else { r.config.clone() };
        match out.iter_mut().find(|(l, _)| *l == label) {
            Some((_, v)) => v.push(i),
            None => out.push((label, vec![i])),
        }
    }
    out
}

/// `error_vs_time.svg`: per configuration (and channel), the smallest L2
/// among the feasible sizes probed so far against cumulative time, as a
/// step curve up to the end of the configuration's last size (filled dots
/// where it improves, rings at every other feasible size); Pareto points
/// circled in black and joined by the black staircase of the front.
pub fn plot_error_vs_time(report: &Report) -> Result<String> {
    let feasible: Vec<&SizeRow> = report.rows.iter().filter(|r| r.l2.is_some()).collect();
    let x = span(report.rows.iter().map(|r| r.cumulative_seconds), true);
    let y = span(feasible.iter().filter_map(|r| r.l2), true);
    let title = if feasible.is_empty() {
        "L2 of the best fit so far against run time (no feasible size)".to_string()
    } else {
        "L2 of the best fit so far against run time".to_string()
    };
    let ser = series(report);
    let lines = if feasible.is_empty() { 0 } else { curves(report, &ser) + 1 };
    let axes = Axes {
        name: "error_vs_time.svg",
        title: &title,
        x_label: "cumulative run time of the configuration (s)",
        y_label: "L2 (RMS error) of the best feasible size so far",
        x,
        y,
        legend_lines: lines,
        x_integer: false,
    };
    svg_chart(axes, |chart| {
        for (k, (label, idx)) in ser.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let mut line: Vec<(f64, f64)> = vec![];
            let mut marks = vec![];
            let mut best = f64::INFINITY;
            let mut all = vec![];
            for &i in idx {
                let r = &report.rows[i];
                if let Some(l2) = r.l2 {
                    all.push((r.cumulative_seconds, l2));
                    if l2 < best {
                        if best.is_finite() {
                            line.push((r.cumulative_seconds, best));
                        }
                        best = l2;
                        line.push((r.cumulative_seconds, l2));
                        marks.push((r.cumulative_seconds, l2));
                    }
                }
            }
            if line.is_empty() {
                continue;
            }
            let end = idx.iter().map(|&i| report.rows[i].cumulative_seconds).fold(f64::NEG_INFINITY, f64::max);
            if end > line[line.len() - 1].0 {
                line.push((end, best));
            }
            chart
                .draw_series(LineSeries::new(line, color.stroke_width(2)))?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(all.into_iter().map(|p| Circle::new(p, 3, color.stroke_width(1))))?;
            chart.draw_series(marks.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
        }
        draw_pareto(chart, report, |r| r.cumulative_seconds, true)
    })
}

/// Pareto points as black rings; with `staircase`, joined by the front.
fn draw_pareto(chart: &mut Chart, report: &Report, x: impl Fn(&SizeRow) -> f64, staircase: bool) -> DrawResult {
    let pts: Vec<(f64, f64)> =
        report.pareto.iter().map(|&i| &report.rows[i]).map(|r| (x(r), r.l2.unwrap_or(f64::NAN))).collect();
    if pts.is_empty() {
        return Ok(());
    }
    if staircase && pts.len() > 1 {
        let mut stairs = vec![pts[0]];
        for w in pts.windows(2) {
            stairs.push((w[1].0, w[0].1));
            stairs.push(w[1]);
        }
        chart.draw_series(LineSeries::new(stairs, BLACK.mix(0.6).stroke_width(1)))?;
    }
    chart
        .draw_series(pts.iter().map(|&p| Circle::new(p, 7, BLACK.stroke_width(2))))?
        .label("Pareto front (time, L2)")
        .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
    Ok(())
}

/// `error_vs_coeffs.svg`: per configuration (and channel), L2 of the best
/// split against `N` over the feasible sizes; Pareto points circled.
pub fn plot_error_vs_coeffs(report: &Report) -> Result<String> {
    let feasible: Vec<&SizeRow> = report.rows.iter().filter(|r| r.l2.is_some()).collect();
    let x = span(feasible.iter().map(|r| r.n as f64), false);
    let y = span(feasible.iter().filter_map(|r| r.l2), true);
    let title = if feasible.is_empty() {
        "L2 against coefficient count (no feasible size)".to_string()
    } else {
        "L2 against coefficient count, feasible sizes".to_string()
    };
    let ser = series(report);
    let lines = if feasible.is_empty() { 0 } else { curves(report, &ser) + 1 };
    let axes = Axes {
        name: "error_vs_coeffs.svg",
        title: &title,
        x_label: "coefficients N = np + nq",
        y_label: "L2 (RMS error) of the best split",
        x,
        y,
        legend_lines: lines,
        x_integer: true,
    };
    svg_chart(axes, |chart| {
        for (k, (label, idx)) in ser.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let mut pts: Vec<(f64, f64)> =
                idx.iter().map(|&i| &report.rows[i]).filter_map(|r| r.l2.map(|l| (r.n as f64, l))).collect();
            if pts.is_empty() {
                continue;
            }
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
        }
        draw_pareto(chart, report, |r| r.n as f64, false)
    })
}

/// Per incidence (see [`incidences`]), the file name `incidence_<deg>.svg`
/// and the plot of the best configuration's model against the data in the
/// plane of incidence: the selected samples (the fit's own selection) with
/// `|tv sin dphi| <= plane_tol` in native coordinates, at their signed view
/// angle `tv cos dphi` (degrees), and the model evaluated at
/// 600 points of `(tl, x, 0)` over the samples' range of `x`,
/// mapped into the model's parametrization and evaluated with the model's
/// [`ratbrdf_eval::Evaluator`]; a grey vertical line marks the retro
/// direction `tv cos dphi = tl`. Empty without a best configuration;
/// incidences the selection removes entirely are skipped.
pub fn plot_incidences(report: &Report, data: &Dataset, plane_tol: f64) -> Result<Vec<(String, String)>> {
    let Some(b) = report.best else { return Ok(vec![]) };
    let run = &report.runs[b];
    let Some(model) = &run.report.model else { return Ok(vec![]) };
    let settings = &run.report.settings;
    let sel = select(data, settings)?;
    let native = data.to_param(Parametrization::Native);
    let ev = model.evaluator();
    let nout = data.nout.min(model.channels.len());
    let unit = match &data.param_out {
        Some(u) => format!("value ({u})"),
        None => "value".to_string(),
    };
    let mut out = vec![];
    let mut used_names: Vec<String> = vec![];
    let tls = incidences(data);
    let nearest =
        |t: f64| (0..tls.len()).min_by(|&a, &b| (tls[a] - t).abs().total_cmp(&(tls[b] - t).abs())).unwrap_or(0);
    for (k, &tl) in tls.iter().enumerate() {
        let at: Vec<usize> = sel.original.iter().copied().filter(|&i| nearest(native.xi(i)[0]) == k).collect();
        if at.is_empty() {
            continue;
        }
        let plane: Vec<usize> = at.iter().copied().filter(|&i| native.xi(i)[2].abs() <= plane_tol).collect();
        let xs = if plane.is_empty() { &at } else { &plane };
        let (x0, x1) = xs
            .iter()
            .map(|&i| native.xi(i)[1])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let mut coords = vec![0.0; model.dim()];
        let curves: Vec<Vec<(f64, f64)>> = (0..nout)
            .map(|c| {
                (0..CURVE_POINTS)
                    .map(|k| {
                        let x = x0 + (x1 - x0) * k as f64 / (CURVE_POINTS - 1) as f64;
                        Parametrization::Native.convert(model.parametrization, &[tl, x, 0.0], &mut coords);
                        (x.to_degrees(), ev.eval_coords(c, &coords))
                    })
                    .collect()
            })
            .collect();
        let samples: Vec<Vec<(f64, f64)>> =
            (0..nout).map(|c| plane.iter().map(|&i| (native.xi(i)[1].to_degrees(), data.yi(i, c))).collect()).collect();
        let xr = span(curves.iter().flatten().map(|p| p.0), false);
        let yr =
            span(curves.iter().flatten().chain(samples.iter().flatten()).map(|p| p.1).filter(|v| v.is_finite()), true);
        let mut name = format!("incidence_{}.svg", degree_label(tl));
        if used_names.contains(&name) {
            name = format!("incidence_{:.4}.svg", tl.to_degrees());
        }
        used_names.push(name.clone());
        let n_total: usize = model.channels.iter().map(|c| c.coeff_count()).sum();
        let title =
            format!("incidence {:.1}°: {} (N = {n_total}), plane of incidence", tl.to_degrees(), run.config.name());
        let axes = Axes {
            name: &name,
            title: &title,
            x_label: "signed view angle tv cos dphi (degrees; positive: light's side)",
            y_label: &unit,
            x: xr,
            y: yr,
            legend_lines: 1 + 2 * nout,
            x_integer: true,
        };
        let svg = svg_chart(axes, |chart| {
            let retro = tl.to_degrees();
            if retro >= xr.0 && retro <= xr.1 {
                chart
                    .draw_series(LineSeries::new(vec![(retro, yr.0), (retro, yr.1)], RGBColor(110, 110, 110)))?
                    .label("retro direction (tv cos dphi = tl)")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(110, 110, 110)));
            }
            for c in 0..nout {
                let color = PALETTE[c % PALETTE.len()];
                let cname = &model.channels[c].name;
                let suffix = if nout > 1 { format!(" ({cname})") } else { String::new() };
                let pts: Vec<(f64, f64)> = curves[c].iter().copied().filter(|p| p.1.is_finite()).collect();
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                    .label(format!("model{suffix}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                let dark = RGBColor(color.0 / 2, color.1 / 2, color.2 / 2);
                chart
                    .draw_series(samples[c].iter().map(|&p| Cross::new(p, 4, dark.stroke_width(1))))?
                    .label(format!("data, |tv sin dphi| <= {plane_tol}{suffix}"))
                    .legend(move |(x, y)| Cross::new((x + 10, y), 4, dark.stroke_width(1)));
            }
            Ok(())
        })?;
        out.push((name, svg));
    }
    Ok(out)
}

/// All report files except the model files, as `(file name, contents)`:
/// `sizes.csv`, `sizes.md`, `summary.md`, `pareto.csv`, `report.json`,
/// `error_vs_time.svg`, `error_vs_coeffs.svg` and the incidence plots.
pub fn render(report: &Report, data: &Dataset, plane_tol: f64) -> Result<Vec<(String, String)>> {
    let mut files = vec![
        ("sizes.csv".to_string(), sizes_csv(&report.rows)),
        ("sizes.md".to_string(), sizes_markdown(&report.source, &report.rows)),
        ("summary.md".to_string(), summary_markdown(report)),
        ("pareto.csv".to_string(), pareto_csv(report)),
        ("report.json".to_string(), report_json(report)?),
        ("error_vs_time.svg".to_string(), plot_error_vs_time(report)?),
        ("error_vs_coeffs.svg".to_string(), plot_error_vs_coeffs(report)?),
    ];
    files.extend(plot_incidences(report, data, plane_tol)?);
    Ok(files)
}

/// Writes [`render`]'s files and `model-<config>.json` for every
/// configuration with a verified model into `dir` (created if missing),
/// each atomically; returns the paths written, in order.
pub fn write(report: &Report, data: &Dataset, dir: &Path, plane_tol: f64) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let files = render(report, data, plane_tol)?;
    let mut written = vec![];
    for (name, text) in files {
        let p = dir.join(name);
        crate::io::write_bytes_atomic(&p, text.as_bytes())?;
        written.push(p);
    }
    for run in &report.runs {
        if let Some(m) = &run.report.model {
            let p = dir.join(model_file(&run.config));
            crate::models::save(m, &p)?;
            written.push(p);
        }
    }
    Ok(written)
}
