//! `ratbrdf view MODEL [MODEL2] [--data FILE] [--retro-half] [--channel C] -o page.html`:
//! one self-contained HTML page of the model(s) and the data (see
//! `ratbrdf::output::view`).

use super::shared::{load_data, load_model, on_model_channels};
use ratbrdf::output::shader::resolve_channels;
use ratbrdf::output::view::{build_page, tolerance_text, PageOptions, ViewData, ViewModel, DEFAULT_SAMPLE_CAP};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ratbrdf view`.
#[derive(clap::Args)]
pub struct Args {
    /// Model file (.json, .rbrdf, or an ALTA rational function file).
    pub model: PathBuf,
    /// A second model, drawn over the first for comparison.
    pub model2: Option<PathBuf>,
    /// Data file (ALTA text, CSV, .rbdata, MERL) whose samples are drawn with their segments.
    #[arg(long, value_name = "FILE")]
    pub data: Option<PathBuf>,
    /// Input parametrization of an ALTA text data file (as `eval --input-param`).
    #[arg(long, requires = "data")]
    pub input_param: Option<String>,
    /// Keep only the retroreflection half of the data.
    #[arg(long, requires = "data")]
    pub retro_half: bool,
    /// Segment half width (default: the model's own tolerance, as `eval` rebuilds it).
    #[arg(long, requires = "data")]
    pub dt: Option<f64>,
    /// With --dt: relative tolerance.
    #[arg(long, requires = "dt")]
    pub relative: bool,
    /// Channel shown first, by name or 0-based index (the page has a picker).
    #[arg(long)]
    pub channel: Option<String>,
    /// Most samples the page carries; larger files are thinned deterministically
    /// (every sample in the plane of incidence kept, an evenly spaced subset of the others).
    #[arg(long, default_value_t = DEFAULT_SAMPLE_CAP)]
    pub max_samples: usize,
    /// Output HTML file. Written atomically.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Runs `ratbrdf view`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    let mut inputs = vec![a.model.as_path()];
    inputs.extend(a.model2.as_deref());
    inputs.extend(a.data.as_deref());
    ratbrdf::io::check_outputs(&inputs, &[&a.output])?;
    let m1 = load_model(&a.model, None)?;
    let m2 = a.model2.as_deref().map(|p| load_model(p, None)).transpose()?;
    let channel = match &a.channel {
        Some(c) => resolve_channels(&m1, std::slice::from_ref(c))?[0],
        None => 0,
    };
    let data = match &a.data {
        Some(path) => {
            let d = on_model_channels(load_data(path, a.input_param.as_deref())?, &m1, path)?;
            let s = ratbrdf::output::models::recorded_settings(&m1, a.dt, a.relative, a.retro_half)?;
            let tol = tolerance_text(&m1, a.dt, &s);
            let v = ViewData::new(&d, &m1, &s, tol, a.max_samples)?;
            for w in ratbrdf::fit::data_warnings(&m1, &v.native.to_param(m1.parametrization)) {
                note!("warning: {}: {w}", path.display());
            }
            Some(v)
        }
        None => None,
    };
    let label =
        |p: &std::path::Path| p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into());
    let mut models = vec![ViewModel { label: label(&a.model), model: &m1 }];
    if let (Some(p), Some(m)) = (&a.model2, &m2) {
        models.push(ViewModel { label: label(p), model: m });
    }
    let page = build_page(&models, data.as_ref(), &PageOptions { channel })?;
    ratbrdf::io::write_bytes_atomic(&a.output, page.html.as_bytes())?;
    if let Some(d) = &data {
        out!(
            "data: {} samples in {}, {} selected, {} on the page{}",
            d.total,
            d.source,
            d.selected,
            d.native.len(),
            d.thinned.as_ref().map(|t| format!(" ({t})")).unwrap_or_default()
        );
        out!("segments: {}", d.tolerance);
    }
    for (v, proofs) in models.iter().zip(&page.proofs) {
        let unproven = proofs.iter().filter(|(q, _)| !q).count();
        if unproven > 0 {
            note!("warning: {}: Q > 0 is not proven on the box for {unproven} channel(s): the page says so", v.label);
        }
    }
    out!("page written to {} ({} bytes)", a.output.display(), page.html.len());
    Ok(ExitCode::SUCCESS)
}
