//! Writing and reading model files; the output format follows the file
//! extension: `.json` (readable), `.rbrdf` (compact binary), `.brdf` or
//! `.func` (ALTA's rational-function text layout). The JSON and binary
//! layouts are specified in `docs/format.md`.

use super::alta_function::{alta_function_text, AltaOptions};
use crate::error::{Error, Result};
use crate::io::write_bytes_atomic;
use ratbrdf_eval::format::{encode_binary, encode_json};
use ratbrdf_eval::Model;
use std::path::Path;

/// Output encodings of a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelFormat {
    /// Versioned JSON.
    Json,
    /// Versioned binary (magic, version, bincode payload).
    Binary,
    /// ALTA rational-function text (write only).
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

/// Loads a JSON or binary model file.
pub fn load(path: &Path) -> Result<Model> {
    Ok(ratbrdf_eval::load(path)?)
}
