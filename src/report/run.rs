//! Running a report: one fit per configuration, with the wall-clock time
//! at the end of every size, assembled into a [`Report`].

use super::config::{Config, ConfigRun, Report};
use super::tables::{best_run, pareto_front, size_rows};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::{FitReport, FitSettings, NoProgress, Progress, ProgressEvent};
use std::sync::Mutex;
use std::time::Instant;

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
        let report = crate::fit::fit(data, &settings, &stamp)?;
        let ends = stamp.ends.into_inner().unwrap_or_else(|p| p.into_inner());
        let run = ConfigRun { config: *c, cumulative_seconds: cumulative(&report, &ends), report };
        progress.config_done(i, &run);
        runs.push(run);
    }
    Ok(assemble(data.source.display().to_string(), runs))
}

/// Splits the recorded size end times per channel; falls back on running
/// sums of the size times if the events do not match the sizes, or if a
/// size's own time exceeds its end stamp: the answer's remaining splits are
/// solved after the bisection (and its time includes them), so its stamp
/// would show less cumulative time than the size itself took.
fn cumulative(report: &FitReport, ends: &[f64]) -> Vec<Vec<f64>> {
    let total: usize = report.channels.iter().map(|c| c.sizes.len()).sum();
    let mut out = vec![];
    let consistent =
        total == ends.len() && report.channels.iter().flat_map(|c| &c.sizes).zip(ends).all(|(s, &e)| s.seconds <= e);
    if consistent {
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
