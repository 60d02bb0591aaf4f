//! `ratbrdf convert IN OUT [--param P] [--input-param P]`: data between ALTA
//! text (.dat/.txt), CSV (.csv), binary (.rbdata) and MERL (.binary, read only), and between
//! parametrizations (see `ratbrdf::data::convert`).

use ratbrdf::Parametrization;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ratbrdf convert`.
#[derive(clap::Args)]
pub struct Args {
    /// Input data file (.dat/.txt, .csv, .rbdata, or .binary for MERL).
    pub input: PathBuf,
    /// Output data file (.dat/.txt, .csv, .rbdata). Written atomically.
    pub output: PathBuf,
    /// Output parametrization (native, light-view, back, rusinkiewicz, cartesian, or an ALTA name);
    /// default: the input's.
    #[arg(long)]
    pub param: Option<String>,
    /// Input parametrization of an ALTA text file (replaces its #PARAM_IN, or supplies a missing one):
    /// one of ours, an ALTA name, or raw (UNKNOWN) for plain coordinates.
    #[arg(long)]
    pub input_param: Option<String>,
}

fn param(name: &str, flag: &str) -> Result<Parametrization, ratbrdf::Error> {
    Parametrization::from_cli_name(name).or_else(|| Parametrization::from_alta_name(name)).ok_or_else(|| {
        ratbrdf::Error::Settings(format!(
            "unknown {flag} '{name}' (known: native, light-view, back, rusinkiewicz, cartesian, or an ALTA name)"
        ))
    })
}

/// Runs `ratbrdf convert`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    ratbrdf::io::check_outputs(&[&a.input], &[&a.output])?;
    let to = a.param.as_deref().map(|p| param(p, "--param")).transpose()?;
    let from = a.input_param.as_deref().map(ratbrdf::data::input_param_by_name).transpose()?;
    let r = ratbrdf::data::convert::convert(&a.input, &a.output, to, from)?;
    out!(
        "{} samples x {} channel(s): {} ({}, {}) -> {} ({}, {})",
        r.samples,
        r.nout,
        r.input.display(),
        r.from.name(),
        r.param_from.cli_name(),
        r.output.display(),
        r.to.name(),
        r.param_to.cli_name()
    );
    for n in &r.notes {
        note!("note: {n}");
    }
    Ok(ExitCode::SUCCESS)
}
