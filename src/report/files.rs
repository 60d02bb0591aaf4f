//! The report's output files, rendered in memory and written atomically.

use super::config::Report;
use super::plots::{plot_error_vs_coeffs, plot_error_vs_time, plot_incidences};
use super::tables::{model_file, pareto_csv, report_json, sizes_csv, sizes_markdown, summary_markdown};
use crate::data::Dataset;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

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
            crate::output::models::save(m, &p)?;
            written.push(p);
        }
    }
    Ok(written)
}
