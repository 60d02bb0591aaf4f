//! `ratbrdf pack SCENE.toml -o BUNDLE.rbpack`: the materials and channels a
//! scene uses in one bundle (see `ratbrdf::output::scene` for the manifest).

use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ratbrdf pack`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene manifest (TOML, one [[material]] table per material).
    pub manifest: PathBuf,
    /// Output bundle (.rbpack). Written atomically.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the pack report as JSON.
    #[arg(long)]
    pub report_json: Option<PathBuf>,
}

/// Runs `ratbrdf pack`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    let ext = a.output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if matches!(ext.as_str(), "json" | "rbrdf" | "dat" | "txt" | "csv" | "toml") {
        return Err(ratbrdf::Error::Settings(format!(
            "{}: a pack is not a .{ext} file; name it .rbpack",
            a.output.display()
        )));
    }
    let outputs: Vec<&std::path::Path> =
        std::iter::once(&a.output).chain(&a.report_json).map(|p| p.as_path()).collect();
    ratbrdf::io::check_outputs(&[&a.manifest], &outputs)?;
    let (pack, report) = ratbrdf::output::scene::build_pack(&a.manifest)?;
    // The models the manifest lists are inputs too.
    let inputs: Vec<&std::path::Path> =
        std::iter::once(a.manifest.as_path()).chain(report.materials.iter().map(|m| m.model.as_path())).collect();
    ratbrdf::io::check_outputs(&inputs, &outputs)?;
    // The report is encoded before anything is written, so that a failure
    // leaves neither file.
    let report_text = match &a.report_json {
        Some(p) => Some(
            serde_json::to_string_pretty(&report)
                .map_err(|e| ratbrdf::Error::Encode { path: p.clone(), msg: e.to_string() })?,
        ),
        None => None,
    };
    ratbrdf::output::scene::write_pack(&pack, &a.output)?;
    if let (Some(p), Some(text)) = (&a.report_json, &report_text) {
        ratbrdf::io::write_last_or_remove(p, text.as_bytes(), &[&a.output])?;
    }
    for m in &report.materials {
        out!("material {} ({})", m.name, m.model.display());
        for c in &m.channels {
            out_part!("  channel {} (model channel {}): {} coefficients", c.name, c.source_index, c.coeffs_after);
            if let (Some(b), Some(before), Some(after)) = (m.max_error, c.linf_before, c.linf_after) {
                out_part!(
                    ", {} dropped of {}; max |error| {before:.4e} -> {after:.4e} on {} samples (budget {b:e}); \
                     largest change on a {}^{} grid of the domain {:.4e}; Q > 0: {}",
                    c.dropped.len(),
                    c.coeffs_before,
                    c.samples,
                    ratbrdf::output::scene::change_grid(pack.get(&m.name).map_or(3, |x| x.dim())),
                    pack.get(&m.name).map_or(3, |x| x.dim()),
                    c.grid_change.unwrap_or(0.0),
                    if c.positivity.as_ref().is_some_and(|p| p.is_proven()) { "proven" } else { "NOT proven" }
                );
            }
            out!();
            for d in &c.dropped {
                out!("    dropped {} {:?} {:e}", d.poly, d.index, d.coeff);
            }
        }
    }
    out!("{} material(s) written to {}", pack.len(), a.output.display());
    Ok(ExitCode::SUCCESS)
}
