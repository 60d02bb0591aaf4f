//! `.rbdata`, ratbrdf's binary data files: the magic `RBDATA\0\n`, a
//! little-endian `u16` version, then the bincode 2 (standard configuration)
//! serde encoding of [`DataFileV1`]. Every number is kept exactly, and so are
//! `#PARAM_OUT` and the other header lines.

use super::dataset::Dataset;
use crate::error::{Error, Result};
use ratbrdf_eval::Parametrization;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Magic bytes opening a `.rbdata` file.
pub const MAGIC: &[u8; 8] = b"RBDATA\0\n";
/// Current `.rbdata` version.
pub const VERSION: u16 = 1;
/// The `format` field of [`DataFileV1`].
pub const FORMAT_TAG: &str = "ratbrdf-data";
/// Version 1 of the `.rbdata` payload.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DataFileV1 {
    /// Always [`FORMAT_TAG`].
    pub format: String,
    /// Always 1.
    pub version: u32,
    /// Parametrization of the inputs.
    pub param: Parametrization,
    /// Output channels per sample.
    pub nout: u64,
    /// Inputs, row-major `samples x param.dim()`.
    pub x: Vec<f64>,
    /// Outputs, row-major `samples x nout`.
    pub y: Vec<f64>,
    /// Explicit intervals `[lo, hi]`, row-major `samples x nout`.
    pub bounds: Option<Vec<[f64; 2]>>,
    /// `#PARAM_OUT` value.
    pub param_out: Option<String>,
    /// Other header lines.
    pub meta: Vec<String>,
}
/// Most bytes a `.rbdata` payload may claim while it is decoded: 4 GiB
/// (a MERL file's 1.46 M samples of 3 channels take 70 MB). A length prefix
/// beyond it is an error, not an allocation.
pub const MAX_DECODE_BYTES: usize = 1 << 32;

/// Encodes a dataset as `.rbdata` bytes.
pub fn encode_rbdata(data: &Dataset) -> Result<Vec<u8>> {
    let file = DataFileV1 {
        format: FORMAT_TAG.into(),
        version: VERSION as u32,
        param: data.param,
        nout: data.nout as u64,
        x: data.x.clone(),
        y: data.y.clone(),
        bounds: data.bounds.clone(),
        param_out: data.param_out.clone(),
        meta: data.meta.clone(),
    };
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&VERSION.to_le_bytes());
    let payload = bincode::serde::encode_to_vec(&file, bincode::config::standard())
        .map_err(|e| Error::Encode { path: data.source.clone(), msg: e.to_string() })?;
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Decodes `.rbdata` bytes; `path` names the file in errors. A sample's
/// "line" is its 1-based sample number.
pub fn decode_rbdata(bytes: &[u8], path: &Path) -> Result<Dataset> {
    let err = |msg: String| Error::Data { path: path.into(), msg };
    let rest =
        bytes.strip_prefix(MAGIC.as_slice()).ok_or_else(|| err("not a ratbrdf data file (no RBDATA magic)".into()))?;
    if rest.len() < 2 {
        return Err(err("truncated header (no version)".into()));
    }
    let version = u16::from_le_bytes([rest[0], rest[1]]);
    if version != VERSION {
        return Err(err(format!("unsupported data file version {version} (this build reads version {VERSION})")));
    }
    let body = &rest[2..];
    // Length prefixes are checked against the limit (and the input's size)
    // before anything is allocated.
    let (f, used): (DataFileV1, usize) = ratbrdf_eval::format::decode_bounded(body, MAX_DECODE_BYTES)
        .map_err(|e| err(format!("invalid payload: {e}")))?;
    if used != body.len() {
        return Err(err(format!("{} trailing bytes", body.len() - used)));
    }
    if f.format != FORMAT_TAG || f.version != VERSION as u32 {
        return Err(err(format!("payload tag '{}' version {} (expected '{FORMAT_TAG}' 1)", f.format, f.version)));
    }
    let nout = usize::try_from(f.nout).map_err(|_| err("output count too large".into()))?;
    if nout == 0 {
        return Err(err("0 output channels".into()));
    }
    if f.y.len() % nout != 0 {
        return Err(err(format!("{} output values are not a multiple of {nout} channels", f.y.len())));
    }
    let n = f.y.len() / nout;
    if n == 0 {
        return Err(err("no samples in the file".into()));
    }
    if f.x.len() != n * f.param.dim() {
        return Err(err(format!("{} input values for {n} samples of dimension {}", f.x.len(), f.param.dim())));
    }
    if let Some(b) = &f.bounds {
        if b.len() != n * nout {
            return Err(err(format!("{} intervals for {n} samples x {nout} channels", b.len())));
        }
        if let Some(i) = b.iter().position(|[lo, hi]| !(lo <= hi) || !lo.is_finite() || !hi.is_finite()) {
            return Err(err(format!("sample {}: invalid interval {:?}", i / nout + 1, b[i])));
        }
    }
    if let Some(i) = f.x.iter().position(|v| !v.is_finite()) {
        return Err(err(format!("sample {}: non-finite input", i / f.param.dim() + 1)));
    }
    if let Some(i) = f.y.iter().position(|v| !v.is_finite()) {
        return Err(err(format!("sample {}: non-finite output", i / nout + 1)));
    }
    Ok(Dataset {
        source: path.into(),
        param: f.param,
        nout,
        x: f.x,
        y: f.y,
        bounds: f.bounds,
        lines: (1..=n).collect(),
        param_out: f.param_out,
        meta: f.meta,
    })
}

#[cfg(test)]
mod tests {
    use super::super::csv::parse_csv;
    use super::*;

    fn parse(s: &str) -> Result<Dataset> {
        parse_csv(s, Path::new("t.csv"))
    }

    #[test]
    fn rbdata_layout() {
        let mut d = parse("tl,tv_cos_dphi,tv_sin_dphi,y0,lo0,hi0\n0.5,0,-2,1,0.5,1.5\n").unwrap();
        d.param_out = Some("INV_STERADIAN".into());
        d.meta = vec!["m".into()];
        let mut want = b"RBDATA\0\n\x01\x00\x0cratbrdf-data\x01".to_vec();
        want.push(0); // native
        want.push(1); // nout
        want.push(3); // x: count, then f64s
        for v in [0.5f64, 0.0, -2.0] {
            want.extend_from_slice(&v.to_le_bytes());
        }
        want.push(1);
        want.extend_from_slice(&1.0f64.to_le_bytes());
        want.extend_from_slice(&[1, 1]); // Some, 1 interval, then its two f64s
        want.extend_from_slice(&0.5f64.to_le_bytes());
        want.extend_from_slice(&1.5f64.to_le_bytes());
        want.extend_from_slice(b"\x01\x0dINV_STERADIAN\x01\x01m");
        assert_eq!(encode_rbdata(&d).unwrap(), want);
    }

    #[test]
    fn rbdata_rejects_bad_bytes() {
        let d = parse("tl,tv_cos_dphi,tv_sin_dphi,y0\n0.1,0.2,0.3,1\n").unwrap();
        let b = encode_rbdata(&d).unwrap();
        let p = Path::new("x.rbdata");
        assert_eq!(decode_rbdata(&b, p).unwrap().x, d.x);
        assert!(decode_rbdata(b"RBRDF\0\r\n", p).unwrap_err().to_string().contains("no RBDATA magic"));
        let mut v = b.clone();
        v[8] = 3;
        assert!(decode_rbdata(&v, p).unwrap_err().to_string().contains("version 3"));
        assert!(decode_rbdata(&b[..b.len() - 2], p).is_err());
    }
}
