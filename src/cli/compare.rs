//! `ratbrdf compare`: every parametric model of the paper in both retro
//! cosines and the rational fit in both parametrizations, by L2 and Linf
//! (the paper's Table 1). The maths is in `ratbrdf::analysis` and
//! `docs/analysis.md`.

use ratbrdf::analysis::compare::{compare, CompareSettings};
use ratbrdf::analysis::nlfit::NlFitSettings;
use ratbrdf::{FitSettings, Progress, ProgressEvent};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ratbrdf compare`.
#[derive(clap::Args)]
pub struct Args {
    /// Data file (ALTA text or binary, CSV, .rbdata, MERL; read by content).
    data: PathBuf,
    /// Input parametrization of an ALTA text file (replaces its #PARAM_IN, or supplies a missing one):
    /// one of ours, an ALTA name, or raw (UNKNOWN) for plain coordinates.
    #[arg(long)]
    input_param: Option<String>,
    /// Keep only the retroreflection half (tv cos dphi >= 0 in the file's coordinates).
    #[arg(long)]
    retro_half: bool,
    /// Absolute tolerance of the rational fits.
    #[arg(long, default_value_t = 0.5)]
    dt: f64,
    /// Largest coefficient count of the rational fits.
    #[arg(long, default_value_t = 100)]
    max_coeffs: usize,
    /// Time limit of each rational fit, seconds (0 = none).
    #[arg(long, default_value_t = 0.0)]
    time_limit: f64,
    /// Worker threads of the rational fits (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Skip the rational fits.
    #[arg(long)]
    no_rational: bool,
    /// Blinn, Beckmann and ABC without the retro Fresnel term.
    #[arg(long)]
    no_fresnel: bool,
    /// Blinn, Beckmann and ABC without Smith shadowing.
    #[arg(long)]
    no_shadowing: bool,
    /// Use at most this many starting points per parametric model (0 = all).
    #[arg(long, default_value_t = 0)]
    starts: usize,
    /// Evaluation budget factor of each start (evaluations = patience * (parameters + 1)).
    #[arg(long, default_value_t = NlFitSettings::default().patience)]
    patience: usize,
    /// Output channel compared.
    #[arg(long, default_value_t = 0)]
    channel: usize,
    /// Print the paper's published Table 1 values beside ours (yellow, gray, orange; by file name).
    #[arg(long)]
    paper: bool,
    /// Write the table as Markdown.
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// Write the full report as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// No progress lines on stderr.
    #[arg(short, long)]
    quiet: bool,
}

/// Prints one line per finished parametric fit and per rational size
/// tried (naming its parametrization), on stderr, with the elapsed time.
struct Lines {
    quiet: bool,
    start: std::time::Instant,
    param: std::sync::Mutex<&'static str>,
}

impl Progress for Lines {
    fn event(&self, e: ProgressEvent) {
        if self.quiet {
            return;
        }
        let t = self.start.elapsed().as_secs_f64();
        match e {
            ProgressEvent::ParametricDone { done, total } => {
                note!("[{t:7.1} s] parametric model {done}/{total} fitted");
            }
            ProgressEvent::RationalStarted { param } => {
                if let Ok(mut p) = self.param.lock() {
                    *p = param.cli_name();
                }
            }
            ProgressEvent::SizeDone { n, verdict } => {
                let p = self.param.lock().map(|p| *p).unwrap_or("?");
                note!("[{t:7.1} s] rational ({p}) N = {n:3}: {verdict:?}");
            }
            _ => {}
        }
    }
}

/// Runs `ratbrdf compare`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    let outputs: Vec<&std::path::Path> = a.markdown.iter().chain(&a.json).map(|p| p.as_path()).collect();
    ratbrdf::io::check_outputs(&[&a.data], &outputs)?;
    let data = super::shared::load_data(&a.data, a.input_param.as_deref())?;
    let mut fit = FitSettings {
        max_coeffs: a.max_coeffs,
        time_limit: a.time_limit,
        threads: a.threads,
        ..FitSettings::default()
    };
    fit.tolerance.dt = a.dt;
    fit.selection.retro_half = a.retro_half;
    fit.validate()?;
    let s = CompareSettings {
        fit,
        nl: NlFitSettings {
            max_starts: a.starts,
            patience: a.patience,
            channel: a.channel,
            ..NlFitSettings::default()
        },
        fresnel: !a.no_fresnel,
        shadowing: !a.no_shadowing,
        rational: !a.no_rational,
    };
    if !a.quiet {
        note!(
            "fitting 7 parametric models{}",
            if s.rational { ", then the rational fits (back, light-view)" } else { "" }
        );
    }
    let lines = Lines { quiet: a.quiet, start: std::time::Instant::now(), param: std::sync::Mutex::new("back") };
    let report = compare(&data, &s, &lines)?;
    if a.paper && report.paper.is_none() {
        note!("note: --paper: no published values for this file (names with jaune/yellow, gray or orange have them)");
    }
    let table = report.markdown(a.paper);
    out_part!("{table}");
    if let Some(p) = &a.markdown {
        ratbrdf::io::write_bytes_atomic(p, table.as_bytes())?;
        out!("table written to {}", p.display());
    }
    if let Some(p) = &a.json {
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| ratbrdf::Error::Encode { path: p.clone(), msg: e.to_string() })?;
        ratbrdf::io::write_bytes_atomic(p, text.as_bytes())?;
        out!("report written to {}", p.display());
    }
    out!("total {:.1} s", report.seconds);
    // Exit 1 when rational fits were asked for and none was verified: the
    // comparison then lacks the model it is about (docs/guide.md, exit codes).
    let rational: Vec<&ratbrdf::analysis::compare::RationalResult> = report
        .rows
        .iter()
        .flat_map(|r| [&r.back, &r.light_view])
        .filter_map(|f| match f {
            Some(ratbrdf::analysis::compare::Fitted::Rational(x)) => Some(x),
            _ => None,
        })
        .collect();
    if s.rational && !rational.iter().any(|r| r.verified) {
        note!("no verified rational fit (back or light-view): exit 1");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
