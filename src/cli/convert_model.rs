//! `ratbrdf convert-model IN OUT [--alta-frame native-data|directions] [--raw-coords]`:
//! a model file into another format (by OUT's extension), ALTA function files
//! included, with `Q > 0` checked on the box (see
//! `ratbrdf::output::models::convert_model`).

use super::export::FrameArg;
use ratbrdf::eval::alta::{AltaFrame, ReadOptions};
use ratbrdf::fit::poles::Positivity;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ratbrdf convert-model`.
#[derive(clap::Args)]
pub struct Args {
    /// Model file: .json, .rbrdf, or an ALTA rational function file (.brdf, .func), recognised by content.
    pub input: PathBuf,
    /// Output model file: .json, .rbrdf, or .brdf/.func (ALTA), by extension. Written atomically, also when
    /// Q > 0 is not proven (the exit status is then 1).
    pub output: PathBuf,
    /// For an ALTA input: where ALTA took the function's coordinates from. `native-data`: from data files
    /// in native coordinates (ALTA's fits of its own data files, and `brdf2data --data-file`); `directions`:
    /// from directions (CARTESIAN data). Default: the frame a file written by ratbrdf records, else
    /// native-data.
    #[arg(long, value_enum)]
    pub alta_frame: Option<FrameArg>,
    /// For an ALTA input in a parametrization ratbrdf has no map for (STARK_2D, RUSIN_TH_TD, ...): read it as
    /// a function of its coordinates (a raw model, evaluated at coordinates; no directions, no shader).
    #[arg(long)]
    pub raw_coords: bool,
}

/// A certificate in words; `ratio` names the quantity it bounds.
fn say(p: &Positivity, ratio: &str) -> String {
    match p {
        Positivity::Proven { cells } => format!("proven ({cells} cells)"),
        Positivity::Witness { at, q_rel } => {
            format!("NOT proven: {ratio} = {q_rel:.3e} at u = {:?}", at.first().map(Vec::as_slice).unwrap_or(&[]))
        }
        Positivity::Unresolved { cells, at, q_rel } => {
            format!("NOT proven: undecided after {cells} cells (lowest {ratio} {q_rel:.3e}, at u = {at:?})")
        }
    }
}

/// Runs `ratbrdf convert-model`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    ratbrdf::io::check_outputs(&[&a.input], &[&a.output])?;
    let frame = a.alta_frame.map(|f| match f {
        FrameArg::NativeData => AltaFrame::NativeData,
        FrameArg::Directions => AltaFrame::Directions,
    });
    let opts = ReadOptions { frame, raw_coords: a.raw_coords };
    let conv = ratbrdf::output::models::convert_model(&a.input, &a.output, &opts)?;
    let m = &conv.model;
    let meta = |k: &str| m.meta.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.as_str());
    let from = match meta("alta_class") {
        Some(class) => format!(
            "ALTA {class}, {}{}",
            meta("alta_param_in").unwrap_or("?"),
            meta("alta_frame").map(|f| format!(" ({f} frame)")).unwrap_or_default()
        ),
        None => "ratbrdf model".into(),
    };
    out!(
        "read {}: {from} -> {} parametrization ({} coordinates), {} basis, prefactor {}, {} channel(s)",
        a.input.display(),
        m.parametrization.cli_name(),
        m.dim(),
        m.basis.name(),
        m.prefactor.name(),
        m.channels.len()
    );
    for (c, ch) in m.channels.iter().enumerate() {
        out!(
            "  channel {}: {} + {} terms; Q > 0 on the box: {}; P >= 0 (f >= 0): {}",
            ch.name,
            ch.p.coeffs.len(),
            ch.q.coeffs.len(),
            say(&conv.positivity[c], "Q/sum|b|"),
            say(&conv.nonnegativity[c], "P/sum|a|")
        );
    }
    if m.parametrization.is_raw() {
        out!("  raw coordinates: evaluate at coordinates (eval_coords); direction calls and shaders do not apply");
    }
    out!("model written to {}", a.output.display());
    if !conv.pole_free() {
        note!(
            "warning: Q > 0 is not proven on the box for every channel: the function may have a pole there \
             (written anyway; exit 1)"
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
