//! The report's output files, rendered in memory and written atomically.

use super::config::Report;
use super::plots::{plot_error_vs_coeffs, plot_error_vs_time, plot_incidences};
use super::tables::{model_file, pareto_csv, report_json, sizes_csv, sizes_markdown, summary_markdown};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::output::models::recorded_settings;
use crate::output::view::{build_page, tolerance_text, PageOptions, ViewData, ViewModel, DEFAULT_SAMPLE_CAP};
use std::path::{Path, PathBuf};

/// All report files except the model files, as `(file name, contents)`:
/// `sizes.csv`, `sizes.md`, `summary.md`, `pareto.csv`, `report.json`,
/// `error_vs_time.svg`, `error_vs_coeffs.svg`, the incidence plots, and
/// `view.html`, the page of `ratbrdf view` for the best model and the data
/// (when a configuration gave a verified model).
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
    if let Some(page) = best_model_page(report, data)? {
        files.push(("view.html".to_string(), page));
    }
    Ok(files)
}

/// The page of [`crate::output::view`] for the best configuration's model
/// with the data, its segments those `ratbrdf eval` rebuilds from the
/// model (and its retro-half selection, as the model records it).
fn best_model_page(report: &Report, data: &Dataset) -> Result<Option<String>> {
    let Some(run) = report.best.map(|b| &report.runs[b]) else { return Ok(None) };
    let Some(model) = &run.report.model else { return Ok(None) };
    if data.param.is_raw() || model.parametrization.is_raw() || data.nout != model.channels.len() {
        return Ok(None);
    }
    let retro_half = model.meta.iter().any(|(k, v)| k == "retro_half" && v == "true");
    let settings = recorded_settings(model, None, false, retro_half)?;
    let tolerance = tolerance_text(model, None, &settings);
    let page_data = ViewData::new(data, model, &settings, tolerance, DEFAULT_SAMPLE_CAP)?;
    let label = format!("{} ({})", model_file(&run.config), run.config.name());
    let page = build_page(&[ViewModel { label, model }], Some(&page_data), &PageOptions::default())?;
    Ok(Some(page.html))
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
