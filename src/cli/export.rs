//! `ratbrdf export MODEL --glsl|--wgsl [-o FILE] [--channels r,g,b] [--name brdf]`:
//! a model as one self-contained shader function (see `ratbrdf::output::shader`);
//! `ratbrdf export MODEL --alta [--alta-frame native-data|directions] [-o FILE]`:
//! a model as an ALTA function file (see `ratbrdf::output::alta_function`).

use ratbrdf::output::alta_function::{alta_function_text, AltaFrame, AltaOptions};
use ratbrdf::output::shader::{export_file, ExportOptions, ShaderLang};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ratbrdf export`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("lang").required(true).args(["glsl", "wgsl", "alta"])))]
pub struct Args {
    /// Model file (.json, .rbrdf, or an ALTA rational function file).
    pub model: PathBuf,
    /// Emit GLSL: `vec3 brdf(vec3 wi, vec3 wo)`.
    #[arg(long)]
    pub glsl: bool,
    /// Emit WGSL: `fn brdf(wi: vec3<f32>, wo: vec3<f32>) -> vec3<f32>`.
    #[arg(long)]
    pub wgsl: bool,
    /// Emit an ALTA function file (`#FUNC rational_function` for ALTA's
    /// rational_function_cosine, _legendre or _chebychev plugin, or its core
    /// monomial class) that ALTA's `brdf2data` loads.
    #[arg(long)]
    pub alta: bool,
    /// With --alta: where ALTA takes the coordinates from. `native-data`:
    /// ALTA converts them from data files in native coordinates
    /// (ISOTROPIC_TL_TV_PROJ_DPHI), as `brdf2data --data-file` does;
    /// `directions`: from directions (CARTESIAN files, renderers). ALTA's maps
    /// differ in the sign of one coordinate between the two.
    #[arg(long, value_enum, default_value = "native-data", requires = "alta")]
    pub alta_frame: FrameArg,
    /// Output file (default: standard output). Written atomically.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Channels returned, 1 (in all three components) or 3, by name or 0-based index
    /// (comma separated); default: all channels of a 1- or 3-channel model.
    #[arg(long, value_delimiter = ',', conflicts_with = "alta")]
    pub channels: Option<Vec<String>>,
    /// Name of the generated function.
    #[arg(long, default_value = "brdf", conflicts_with = "alta")]
    pub name: String,
}

/// `--alta-frame` values.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FrameArg {
    /// ALTA converts from native-coordinate data files.
    NativeData,
    /// ALTA converts from directions.
    Directions,
}

/// Runs `ratbrdf export`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    if let Some(o) = &a.output {
        ratbrdf::io::check_outputs(&[&a.model], &[o])?;
    }
    let lang = if a.glsl { ShaderLang::Glsl } else { ShaderLang::Wgsl };
    let (code, what) = if a.alta {
        let model = ratbrdf::output::models::load(&a.model)?;
        let frame = match a.alta_frame {
            FrameArg::NativeData => AltaFrame::NativeData,
            FrameArg::Directions => AltaFrame::Directions,
        };
        let text = alta_function_text(&model, &AltaOptions { frame }).map_err(|e| match e {
            ratbrdf::Error::Settings(m) => ratbrdf::Error::Settings(format!("{}: {m}", a.model.display())),
            other => other,
        })?;
        (text, "ALTA function file".to_string())
    } else {
        let opts = ExportOptions { lang, channels: a.channels.clone(), function_name: a.name.clone() };
        (export_file(&a.model, &opts)?, format!("{} function `{}`", lang.name().to_uppercase(), a.name))
    };
    match &a.output {
        Some(p) => {
            ratbrdf::io::write_bytes_atomic(p, code.as_bytes())?;
            note!("{what} written to {}", p.display());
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
