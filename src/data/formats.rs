//! Choosing a data file's form, reading and writing any of them.
//!
//! The form follows the file extension ([`DataFormat::from_path`]):
//!
//! * `.dat`, `.txt`: ALTA text ([`read_alta`], [`write_alta`]);
//! * `.csv`: a header line of column names, then one sample per line,
//!   comma separated (see [`parse_csv`]);
//! * `.rbdata`: binary, the magic `RBDATA\0\n`, a little-endian `u16` version,
//!   then the bincode 2 (standard configuration) serde encoding of [`super::rbdata::DataFileV1`];
//! * `.binary`: a MERL BRDF file, read only ([`super::merl`]): one
//!   Rusinkiewicz sample per measured cell, channels r, g, b.
//!
//! All three keep every number exactly (the text forms print Rust's
//! shortest round-trip representation). ALTA text and `.rbdata` also keep
//! `#PARAM_OUT` and the other header lines; CSV holds the values only
//! (parametrization, samples, intervals), and [`super::convert::convert`] notes what it drops.

use super::alta::{parse_alta, read_alta, write_alta};
use super::csv::{parse_csv, write_csv};
use super::dataset::Dataset;
use super::merl::read_merl;
use super::rbdata::{decode_rbdata, encode_rbdata};
use crate::error::{Error, Result};
use crate::io::{read_text, write_atomic, write_bytes_atomic};
use ratbrdf_eval::Parametrization;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A data file form.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DataFormat {
    /// ALTA text (`.dat`, `.txt`).
    Alta,
    /// Comma-separated values with a header line (`.csv`).
    Csv,
    /// Binary (`.rbdata`).
    Binary,
    /// MERL BRDF database file (`.binary`), read only.
    Merl,
}

impl DataFormat {
    /// The form named by a path's extension.
    pub fn from_path(path: &Path) -> Result<DataFormat> {
        match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
            Some("dat") | Some("txt") => Ok(DataFormat::Alta),
            Some("csv") => Ok(DataFormat::Csv),
            Some("rbdata") => Ok(DataFormat::Binary),
            Some("binary") => Ok(DataFormat::Merl),
            other => Err(Error::Settings(format!(
                "{}: unknown data extension {:?}: use .dat or .txt (ALTA text), .csv, .rbdata, or .binary (MERL, read only)",
                path.display(),
                other.unwrap_or("")
            ))),
        }
    }

    /// Short name (`"alta"`, `"csv"`, `"rbdata"`).
    pub fn name(self) -> &'static str {
        match self {
            DataFormat::Alta => "alta",
            DataFormat::Csv => "csv",
            DataFormat::Binary => "rbdata",
            DataFormat::Merl => "merl",
        }
    }
}

/// Reads a data file in the form its extension names.
pub fn read_data(path: &Path) -> Result<Dataset> {
    read_data_with(path, None)
}

/// [`read_data`] with an input parametrization for ALTA text that replaces
/// (or supplies a missing) `#PARAM_IN`; ignored for the other forms, which
/// always name theirs.
pub fn read_data_with(path: &Path, input_param: Option<Parametrization>) -> Result<Dataset> {
    // Reading: an unknown extension is taken as ALTA text, the measurement
    // labs' common format (writing still needs a known extension).
    match DataFormat::from_path(path).unwrap_or(DataFormat::Alta) {
        DataFormat::Alta => match input_param {
            None => read_alta(path),
            Some(p) => parse_alta(&read_text(path)?, path, Some(p)),
        },
        DataFormat::Csv => parse_csv(&read_text(path)?, path),
        DataFormat::Binary => {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            decode_rbdata(&bytes, path)
        }
        DataFormat::Merl => read_merl(path)?.to_dataset(path),
    }
}

/// Writes a data file (atomically) in the form its extension names.
pub fn write_data(data: &Dataset, path: &Path) -> Result<()> {
    match DataFormat::from_path(path)? {
        DataFormat::Alta => write_alta(data, path),
        DataFormat::Csv => write_atomic(path, |w| write_csv(data, w)),
        DataFormat::Binary => write_bytes_atomic(path, &encode_rbdata(data)?),
        DataFormat::Merl => {
            Err(Error::Settings(format!("{}: MERL files are read only: write .dat, .csv or .rbdata", path.display())))
        }
    }
}
