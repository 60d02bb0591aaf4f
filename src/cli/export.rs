//! `ratbrdf export MODEL --glsl|--wgsl [-o FILE] [--channels r,g,b] [--name brdf]`:
//! a model as one self-contained shader function (see `ratbrdf::output::shader`).

use ratbrdf::output::shader::{export_file, ExportOptions, ShaderLang};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ratbrdf export`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("lang").required(true).args(["glsl", "wgsl"])))]
pub struct Args {
    /// Model file (.json or .rbrdf).
    pub model: PathBuf,
    /// Emit GLSL: `vec3 brdf(vec3 wi, vec3 wo)`.
    #[arg(long)]
    pub glsl: bool,
    /// Emit WGSL: `fn brdf(wi: vec3<f32>, wo: vec3<f32>) -> vec3<f32>`.
    #[arg(long)]
    pub wgsl: bool,
    /// Output file (default: standard output). Written atomically.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Channels returned, 1 (in all three components) or 3, by name or 0-based index
    /// (comma separated); default: all channels of a 1- or 3-channel model.
    #[arg(long, value_delimiter = ',')]
    pub channels: Option<Vec<String>>,
    /// Name of the generated function.
    #[arg(long, default_value = "brdf")]
    pub name: String,
}

/// Runs `ratbrdf export`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    if let Some(o) = &a.output {
        ratbrdf::io::check_outputs(&[&a.model], &[o])?;
    }
    let lang = if a.glsl { ShaderLang::Glsl } else { ShaderLang::Wgsl };
    let opts = ExportOptions { lang, channels: a.channels.clone(), function_name: a.name.clone() };
    let code = export_file(&a.model, &opts)?;
    match &a.output {
        Some(p) => {
            ratbrdf::io::write_bytes_atomic(p, code.as_bytes())?;
            eprintln!("{} function `{}` written to {}", lang.name().to_uppercase(), a.name, p.display());
        }
        None => {
            let mut out = std::io::stdout().lock();
            out.write_all(code.as_bytes())
                .and_then(|_| out.flush())
                .map_err(|e| ratbrdf::Error::Io { path: "<stdout>".into(), source: e })?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
