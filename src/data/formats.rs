//! Choosing a data file's form, reading and writing any of them.
//!
//! Reading, the content decides ([`DataFormat::detect`]; any extension);
//! writing, the extension ([`DataFormat::from_path`]):
//!
//! * `.dat`, `.txt`, `.alta`: ALTA text ([`read_alta`], [`write_alta`]);
//! * ALTA's binary data form (`#FORMAT binary` in a text header, then
//!   doubles), read only ([`super::alta::parse_alta_binary`]);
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

use super::alta::{looks_like_alta_binary, parse_alta, parse_alta_binary, read_alta, write_alta};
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
    /// ALTA's binary data form (`#FORMAT binary`), read only.
    AltaBinary,
}

impl DataFormat {
    /// The form named by a path's extension.
    pub fn from_path(path: &Path) -> Result<DataFormat> {
        match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
            Some("dat") | Some("txt") | Some("alta") => Ok(DataFormat::Alta),
            Some("csv") => Ok(DataFormat::Csv),
            Some("rbdata") => Ok(DataFormat::Binary),
            Some("binary") => Ok(DataFormat::Merl),
            other => Err(Error::Settings(format!(
                "{}: unknown data extension {:?}: use .dat, .txt or .alta (ALTA text), .csv, .rbdata, or .binary (MERL, read only)",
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
            DataFormat::AltaBinary => "alta-binary",
        }
    }
}

impl DataFormat {
    /// The form of an existing file, from its content: the `.rbdata` magic,
    /// ALTA's binary header (`#FORMAT binary` among `#` lines ended by
    /// `#BEGIN_STREAM`, `#ALTA_END_HEADER` or the stream), a MERL
    /// file (three positive `i32` dimensions whose product, times 3 doubles,
    /// is the rest of the file), CSV (extension `.csv`, or a first line
    /// with commas that is not an ALTA header), else ALTA text. A `.binary`
    /// file that is none of these is read as MERL, for MERL's own error.
    pub fn detect(path: &Path) -> Result<DataFormat> {
        use std::io::Read;
        let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
        let mut head = Vec::new();
        f.take(DETECT_BYTES).read_to_end(&mut head).map_err(|e| Error::io(path, e))?;
        if head.starts_with(super::rbdata::MAGIC) {
            return Ok(DataFormat::Binary);
        }
        if looks_like_alta_binary(&head) {
            return Ok(DataFormat::AltaBinary);
        }
        if head.len() >= 12 {
            let dim = |i: usize| i32::from_le_bytes(head[4 * i..4 * i + 4].try_into().expect("4 bytes"));
            let (a, b, c) = (dim(0), dim(1), dim(2));
            if a > 0 && b > 0 && c > 0 {
                let cells = (a as u64).checked_mul(b as u64).and_then(|n| n.checked_mul(c as u64));
                if cells.and_then(|n| n.checked_mul(24)).and_then(|n| n.checked_add(12)) == Some(len) {
                    return Ok(DataFormat::Merl);
                }
            }
        }
        let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
        if ext.as_deref() == Some("csv") {
            return Ok(DataFormat::Csv);
        }
        let text = String::from_utf8_lossy(&head);
        let first = text.lines().map(str::trim).find(|l| !l.is_empty()).unwrap_or("");
        if !first.starts_with('#') && first.contains(',') {
            return Ok(DataFormat::Csv);
        }
        if ext.as_deref() == Some("binary") {
            return Ok(DataFormat::Merl);
        }
        Ok(DataFormat::Alta)
    }
}

/// How much of a file [`DataFormat::detect`] reads (ALTA binary headers are
/// a few hundred bytes).
const DETECT_BYTES: u64 = 1 << 16;

/// Reads a data file in the form its content shows ([`DataFormat::detect`]).
pub fn read_data(path: &Path) -> Result<Dataset> {
    read_data_with(path, None)
}

/// [`read_data`] with an input parametrization for ALTA text that replaces
/// (or supplies a missing) `#PARAM_IN`; ignored for the other forms, which
/// always name theirs.
pub fn read_data_with(path: &Path, input_param: Option<Parametrization>) -> Result<Dataset> {
    let data = read_any(path, input_param)?;
    check_coordinates(&data)?;
    Ok(data)
}

/// Largest magnitude of an angular input coordinate a data file may hold
/// (radians): every coordinate of the angular parametrizations lies in
/// `[-pi, 2 pi]` (Rusinkiewicz's `phi_d` up to `2 pi`), and 1e-6 covers the
/// files' rounding. A larger value is a unit mistake (degrees) or garbage,
/// which the maps would otherwise clamp silently onto the hemisphere's edge.
const MAX_ANGLE: f64 = 2.0 * std::f64::consts::PI + 1e-6;

/// Largest magnitude of a Cartesian coordinate (unit vectors), with the
/// files' rounding.
const MAX_UNIT: f64 = 1.0 + 1e-6;

/// Refuses input coordinates that no direction pair has (see [`MAX_ANGLE`]);
/// raw coordinates have no range. The error names the line and the column.
fn check_coordinates(d: &Dataset) -> Result<()> {
    if d.param.is_raw() {
        return Ok(());
    }
    let (limit, what) = if d.param == Parametrization::Cartesian {
        (MAX_UNIT, "a unit-vector component")
    } else {
        (MAX_ANGLE, "an angle in radians (degrees given?)")
    };
    let names = d.param.coord_names();
    for i in 0..d.len() {
        if let Some((j, v)) = d.xi(i).iter().enumerate().find(|(_, v)| !(v.abs() <= limit)) {
            return Err(Error::Parse {
                path: d.source.clone(),
                line: d.lines.get(i).copied().unwrap_or(i + 1),
                msg: format!(
                    "column {} ({}) = {v:?} is out of range for {}: expected {what}, |x| <= {limit:.4}",
                    j + 1,
                    names.get(j).copied().unwrap_or("?"),
                    d.param.cli_name()
                ),
            });
        }
    }
    Ok(())
}

fn read_any(path: &Path, input_param: Option<Parametrization>) -> Result<Dataset> {
    // Reading: the content decides, whatever the extension (writing needs a known one).
    match DataFormat::detect(path)? {
        DataFormat::Alta => match input_param {
            None => read_alta(path),
            Some(p) => parse_alta(&read_text(path)?, path, Some(p)),
        },
        DataFormat::AltaBinary => {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            parse_alta_binary(&bytes, path, input_param)
        }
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
        DataFormat::Merl | DataFormat::AltaBinary => Err(Error::Settings(format!(
            "{}: MERL and ALTA binary files are read only: write .dat, .csv or .rbdata",
            path.display()
        ))),
    }
}
