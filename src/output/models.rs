//! Writing and reading model files; the output format follows the file
//! extension: `.json` (readable), `.rbrdf` (compact binary), `.brdf` or
//! `.func` (ALTA's rational-function text layout); every one of them reads
//! back (ALTA's through `ratbrdf_eval::alta`), and [`convert_model`] turns
//! one into another with `Q > 0` checked on the box. The layouts are
//! specified in `docs/format.md`.

use super::alta_function::{alta_function_text, AltaOptions};
use crate::error::{Error, Result};
use crate::fit::poles::{certify, Positivity};
use crate::fit::{FitSettings, ToleranceKind, DEFAULT_CELL_BUDGET};
use crate::io::write_bytes_atomic;
use ratbrdf_eval::alta::ReadOptions;
use ratbrdf_eval::format::{encode_binary, encode_json};
use ratbrdf_eval::{LoadError, Model};
use std::path::Path;

/// Output encodings of a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelFormat {
    /// Versioned JSON.
    Json,
    /// Versioned binary (magic, version, bincode payload).
    Binary,
    /// ALTA rational-function text.
    Alta,
}

impl ModelFormat {
    /// The format named by a path's extension.
    pub fn from_path(path: &Path) -> Result<ModelFormat> {
        match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
            Some("json") => Ok(ModelFormat::Json),
            Some("rbrdf") => Ok(ModelFormat::Binary),
            Some("brdf") | Some("func") => Ok(ModelFormat::Alta),
            other => Err(Error::Settings(format!(
                "{}: unknown model extension {:?}: use .json, .rbrdf, .brdf or .func",
                path.display(),
                other.unwrap_or("")
            ))),
        }
    }
}

/// Writes `model` to `path` (atomically) in the format of its extension.
pub fn save(model: &Model, path: &Path) -> Result<()> {
    let enc = |e: ratbrdf_eval::FormatError| Error::Encode { path: path.into(), msg: e.to_string() };
    match ModelFormat::from_path(path)? {
        ModelFormat::Json => write_bytes_atomic(path, encode_json(model).map_err(enc)?.as_bytes()),
        ModelFormat::Binary => write_bytes_atomic(path, &encode_binary(model).map_err(enc)?),
        ModelFormat::Alta => {
            let text = alta_function_text(model, &AltaOptions::default()).map_err(|e| Error::Encode {
                path: path.into(),
                msg: match e {
                    Error::Settings(m) => m,
                    other => other.to_string(),
                },
            })?;
            write_bytes_atomic(path, text.as_bytes())
        }
    }
}

/// Loads a model file: JSON, binary, or an ALTA rational function file
/// (recognised by content, read with [`ReadOptions::default`]).
pub fn load(path: &Path) -> Result<Model> {
    Ok(ratbrdf_eval::load(path)?)
}

/// [`load`], with `alta` for an ALTA function file (its frame, raw
/// coordinates for parametrizations without a map).
pub fn load_with(path: &Path, alta: &ReadOptions) -> Result<Model> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.into(), source })?;
    let decoded = if ratbrdf_eval::alta::is_alta_function(&bytes) {
        match std::str::from_utf8(&bytes) {
            Ok(text) => ratbrdf_eval::alta::parse(text, alta),
            // decode names the line of the first invalid byte.
            Err(_) => ratbrdf_eval::format::decode(&bytes),
        }
    } else {
        ratbrdf_eval::format::decode(&bytes)
    };
    Ok(decoded.map_err(|source| LoadError::Format { path: path.into(), source })?)
}

/// A model converted by [`convert_model`], with the certificates of its
/// channels on the model's box.
#[derive(Clone, Debug)]
pub struct Conversion {
    /// The model as written.
    pub model: Model,
    /// Per channel: `Q > 0` on the box ([`Positivity::Proven`]) or not.
    pub positivity: Vec<Positivity>,
    /// Per channel: `P >= 0` (hence `f >= 0`) on the box, or not.
    pub nonnegativity: Vec<Positivity>,
}

impl Conversion {
    /// True when every channel's `Q > 0` is proven on the box (the model
    /// has no pole there).
    pub fn pole_free(&self) -> bool {
        self.positivity.iter().all(Positivity::is_proven)
    }
}

/// Reads a model file of any readable kind (an ALTA function file with
/// `alta`), proves `Q > 0` and tries `P >= 0` on its box with the fit's
/// certificate ([`certify`]), and writes it to `output` (atomically, in the
/// format of its extension). The file is written whatever the certificates
/// say; [`Conversion::pole_free`] tells the caller.
pub fn convert_model(input: &Path, output: &Path, alta: &ReadOptions) -> Result<Conversion> {
    let model = load_with(input, alta)?;
    let dim = model.dim();
    let positivity = model.channels.iter().map(|c| certify(model.basis, &c.q, dim, DEFAULT_CELL_BUDGET)).collect();
    let nonnegativity = model.channels.iter().map(|c| certify(model.basis, &c.p, dim, DEFAULT_CELL_BUDGET)).collect();
    save(&model, output)?;
    Ok(Conversion { model, positivity, nonnegativity })
}

/// The settings `ratbrdf eval` checks `model` with: its parametrization, the
/// retro-half selection, and the tolerance given (`dt`, `relative`) or else
/// the model's own, rebuilt from its `meta` keys (docs/format.md). `view`
/// and `report`'s page draw the same segments.
pub fn recorded_settings(model: &Model, dt: Option<f64>, relative: bool, retro_half: bool) -> Result<FitSettings> {
    let mut s = FitSettings { parametrization: model.parametrization, ..FitSettings::default() };
    s.selection.retro_half = retro_half;
    let meta = |k: &str| model.meta.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.clone());
    // Tolerance: explicit (the file's intervals are then not used), else the
    // model's own, as `fit` recorded it (docs/format.md, `meta` keys).
    s.tolerance.use_file_intervals = false;
    match dt {
        Some(dt) => {
            s.tolerance.dt = dt;
            s.tolerance.kind = if relative { ToleranceKind::Relative } else { ToleranceKind::Absolute };
        }
        None => {
            s.tolerance.dt_max = meta("dt_max").and_then(|v| v.parse().ok());
            s.tolerance.positive = meta("positive").as_deref() != Some("false");
            s.tolerance.use_file_intervals = meta("file_intervals").as_deref() == Some("true");
            // Noise-aware segments: "neighbours factor" (docs/format.md, `meta`).
            s.tolerance.noise = meta("noise").and_then(|v| {
                let mut it = v.split_whitespace();
                let neighbours = it.next()?.parse().ok()?;
                let factor = it.next()?.parse().ok()?;
                Some(crate::fit::NoiseWidth { neighbours, factor })
            });
            if let Some(t) = meta("tolerance") {
                let mut it = t.split_whitespace();
                let kind = it.next();
                if kind == Some("none") {
                    // A most accurate model of its size, fitted without a
                    // tolerance: no sample can be outside.
                    s.tolerance.dt = f64::INFINITY;
                }
                if kind == Some("relative") {
                    s.tolerance.kind = ToleranceKind::Relative;
                }
                if let Some(dt) = it.next().and_then(|v| v.parse().ok()) {
                    s.tolerance.dt = dt;
                }
            }
        }
    }
    // Infinite only from a model fitted without a tolerance (`--dt` takes numbers).
    if s.tolerance.dt.is_nan() || s.tolerance.dt <= 0.0 || (dt.is_some() && !s.tolerance.dt.is_finite()) {
        return Err(Error::Settings(format!("--dt must be a finite number > 0, got {}", s.tolerance.dt)));
    }
    Ok(s)
}
