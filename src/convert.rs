//! Data files in three forms, and conversion between them and between
//! parametrizations.
//!
//! The form follows the file extension ([`DataFormat::from_path`]):
//!
//! * `.dat`, `.txt`: ALTA text ([`crate::data::read_alta`], [`crate::data::write_alta`]);
//! * `.csv`: a header line of column names, then one sample per line,
//!   comma separated (see [`parse_csv`]);
//! * `.rbdata`: binary, the magic `RBDATA\0\n`, a little-endian `u16` version,
//!   then the bincode 2 (standard configuration) serde encoding of [`DataFileV1`];
//! * `.binary`: a MERL BRDF file, read only ([`crate::merl`]): one
//!   Rusinkiewicz sample per measured cell, channels r, g, b.
//!
//! All three keep every number exactly (the text forms print Rust's
//! shortest round-trip representation). ALTA text and `.rbdata` also keep
//! `#PARAM_OUT` and the other header lines; CSV holds the values only
//! (parametrization, samples, intervals), and [`convert`] notes what it drops.
//!
//! # CSV columns
//! The input columns are named after the parametrization's coordinates
//! ([`csv_input_names`]): `tl, tv_cos_dphi, tv_sin_dphi` (native),
//! `tl, tvl_cos_a, tvl_sin_a` (light-view), `tl, tb_cos_pb, tb_sin_pb` (back),
//! `theta_h, theta_d, phi_d` (Rusinkiewicz), `lx, ly, lz, vx, vy, vz`
//! (Cartesian). Outputs are `y0 .. y{n-1}`; explicit intervals, when present,
//! are `lo0, hi0, lo1, hi1, ..`. Names are matched case-insensitively, may
//! come in any order and may be wrapped in double quotes; an unknown or
//! repeated column is an error. Writing uses the order inputs, outputs,
//! intervals. Blank lines are skipped, CRLF line ends accepted; errors name
//! the file, the 1-based line and the column.

use crate::data::{read_alta, write_alta, Dataset};
use crate::error::{Error, Result};
use ratbrdf_eval::Parametrization;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Magic bytes opening a `.rbdata` file.
pub const MAGIC: &[u8; 8] = b"RBDATA\0\n";
/// Current `.rbdata` version.
pub const VERSION: u16 = 1;
/// The `format` field of [`DataFileV1`].
pub const FORMAT_TAG: &str = "ratbrdf-data";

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

/// CSV names of a parametrization's input columns.
pub fn csv_input_names(p: Parametrization) -> Vec<String> {
    p.coord_names().iter().map(|n| n.replace(' ', "_")).collect()
}

/// CSV header of a dataset's columns, in write order.
pub fn csv_columns(param: Parametrization, nout: usize, bounds: bool) -> Vec<String> {
    let mut c = csv_input_names(param);
    c.extend((0..nout).map(|i| format!("y{i}")));
    if bounds {
        for i in 0..nout {
            c.push(format!("lo{i}"));
            c.push(format!("hi{i}"));
        }
    }
    c
}

/// Where a CSV column goes.
#[derive(Clone, Copy, PartialEq)]
enum Col {
    X(usize),
    Y(usize),
    Lo(usize),
    Hi(usize),
}

fn numbered(name: &str, prefix: &str) -> Option<usize> {
    let rest = name.strip_prefix(prefix)?;
    if rest.is_empty() || !rest.bytes().all(|b| b.is_ascii_digit()) || (rest.len() > 1 && rest.starts_with('0')) {
        return None;
    }
    rest.parse().ok()
}

/// Parses CSV data (see the module docs for the columns).
pub fn parse_csv(text: &str, path: &Path) -> Result<Dataset> {
    let perr = |line: usize, msg: String| Error::Parse { path: path.into(), line, msg };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim_end_matches('\r').trim()));
    let (hline, header) = lines
        .by_ref()
        .find(|(_, l)| !l.is_empty())
        .ok_or_else(|| Error::Data { path: path.into(), msg: "empty CSV file (no header line)".into() })?;
    let names: Vec<String> =
        header.split(',').map(|s| s.trim().trim_matches('"').trim().to_ascii_lowercase()).collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(perr(hline, format!("column '{n}' appears twice")));
        }
    }
    let matches: Vec<Parametrization> = Parametrization::ALL
        .into_iter()
        .filter(|&p| csv_input_names(p).iter().all(|c| names.contains(&c.to_ascii_lowercase())))
        .collect();
    let param = match matches.as_slice() {
        [p] => *p,
        [] => {
            let sets: Vec<String> = Parametrization::ALL.iter().map(|&p| csv_input_names(p).join(",")).collect();
            return Err(perr(
                hline,
                format!("the header names no parametrization's input columns (one of: {})", sets.join(" | ")),
            ));
        }
        many => {
            return Err(perr(
                hline,
                format!("the header holds the input columns of several parametrizations ({many:?})"),
            ))
        }
    };
    let xin: Vec<String> = csv_input_names(param).iter().map(|c| c.to_ascii_lowercase()).collect();
    let mut cols = Vec::with_capacity(names.len());
    for n in &names {
        let col = if let Some(j) = xin.iter().position(|c| c == n) {
            Col::X(j)
        } else if let Some(c) = numbered(n, "y") {
            Col::Y(c)
        } else if let Some(c) = numbered(n, "lo") {
            Col::Lo(c)
        } else if let Some(c) = numbered(n, "hi") {
            Col::Hi(c)
        } else {
            return Err(perr(
                hline,
                format!("unknown column '{n}' (expected {}, y0 .. y<n-1>, optionally lo<c>/hi<c>)", xin.join(", ")),
            ));
        };
        cols.push(col);
    }
    let nout = cols.iter().filter(|c| matches!(c, Col::Y(_))).count();
    if nout == 0 {
        return Err(perr(hline, "no output column (y0)".into()));
    }
    for c in 0..nout {
        if !cols.contains(&Col::Y(c)) {
            return Err(perr(hline, format!("output columns must be y0 .. y{}: y{c} is missing", nout - 1)));
        }
    }
    let nlo = cols.iter().filter(|c| matches!(c, Col::Lo(_) | Col::Hi(_))).count();
    let has_bounds = nlo > 0;
    if has_bounds {
        for c in 0..nout {
            if !cols.contains(&Col::Lo(c)) || !cols.contains(&Col::Hi(c)) {
                return Err(perr(hline, format!("interval columns need lo{c} and hi{c} for every output y{c}")));
            }
        }
        if nlo != 2 * nout {
            return Err(perr(hline, format!("interval columns beyond the {nout} outputs")));
        }
    }
    let dim = param.dim();
    let mut ds = Dataset {
        source: path.into(),
        param,
        nout,
        x: vec![],
        y: vec![],
        bounds: has_bounds.then(Vec::new),
        lines: vec![],
        param_out: None,
        meta: vec![],
    };
    let mut xr = vec![0.0; dim];
    let mut yr = vec![0.0; nout];
    let mut br = vec![[0.0; 2]; nout];
    for (ln, line) in lines {
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != cols.len() {
            return Err(perr(ln, format!("expected {} comma-separated numbers, found {}", cols.len(), fields.len())));
        }
        for (i, (f, col)) in fields.iter().zip(&cols).enumerate() {
            let tok = f.trim();
            let v: f64 = tok
                .parse()
                .map_err(|_| perr(ln, format!("column {} ({}): '{tok}' is not a number", i + 1, names[i])))?;
            if !v.is_finite() {
                return Err(perr(ln, format!("column {} ({}): value '{tok}' is not finite", i + 1, names[i])));
            }
            match *col {
                Col::X(j) => xr[j] = v,
                Col::Y(c) => yr[c] = v,
                Col::Lo(c) => br[c][0] = v,
                Col::Hi(c) => br[c][1] = v,
            }
        }
        if let Some(b) = ds.bounds.as_mut() {
            for (c, [lo, hi]) in br.iter().enumerate() {
                if lo > hi {
                    return Err(perr(ln, format!("lo{c} = {lo} above hi{c} = {hi}")));
                }
            }
            b.extend_from_slice(&br);
        }
        ds.x.extend_from_slice(&xr);
        ds.y.extend_from_slice(&yr);
        ds.lines.push(ln);
    }
    if ds.is_empty() {
        return Err(Error::Data { path: path.into(), msg: "no samples in the file".into() });
    }
    Ok(ds)
}

/// Writes a dataset as CSV (header, then one line per sample).
pub fn write_csv(data: &Dataset, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "{}", csv_columns(data.param, data.nout, data.bounds.is_some()).join(","))?;
    let mut row: Vec<String> = vec![];
    for i in 0..data.len() {
        row.clear();
        row.extend(data.xi(i).iter().map(|v| format!("{v:?}")));
        row.extend((0..data.nout).map(|c| format!("{:?}", data.yi(i, c))));
        if let Some(b) = &data.bounds {
            for [lo, hi] in &b[i * data.nout..(i + 1) * data.nout] {
                row.push(format!("{lo:?}"));
                row.push(format!("{hi:?}"));
            }
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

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
    let (f, used): (DataFileV1, usize) = bincode::serde::decode_from_slice(body, bincode::config::standard())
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
            Some(p) => {
                let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
                crate::data::parse_alta(&text, path, Some(p))
            }
        },
        DataFormat::Csv => {
            let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            let text = String::from_utf8(text).map_err(|e| {
                let upto = &e.as_bytes()[..e.utf8_error().valid_up_to()];
                let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
                Error::Parse { path: path.into(), line, msg: "not valid UTF-8 text".into() }
            })?;
            parse_csv(&text, path)
        }
        DataFormat::Binary => {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            decode_rbdata(&bytes, path)
        }
        DataFormat::Merl => crate::merl::read_merl(path)?.to_dataset(path),
    }
}

/// Writes a data file (atomically) in the form its extension names.
pub fn write_data(data: &Dataset, path: &Path) -> Result<()> {
    match DataFormat::from_path(path)? {
        DataFormat::Alta => write_alta(data, path),
        DataFormat::Csv => crate::io::write_atomic(path, |w| write_csv(data, w)),
        DataFormat::Binary => crate::io::write_bytes_atomic(path, &encode_rbdata(data)?),
        DataFormat::Merl => {
            Err(Error::Settings(format!("{}: MERL files are read only: write .dat, .csv or .rbdata", path.display())))
        }
    }
}

/// What [`convert`] did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvertReport {
    /// Input file.
    pub input: PathBuf,
    /// Output file.
    pub output: PathBuf,
    /// Input form.
    pub from: DataFormat,
    /// Output form.
    pub to: DataFormat,
    /// Input parametrization.
    pub param_from: Parametrization,
    /// Output parametrization.
    pub param_to: Parametrization,
    /// Samples written.
    pub samples: usize,
    /// Output channels.
    pub nout: usize,
    /// What the output form or parametrization does not keep.
    pub notes: Vec<String>,
}

/// Reads `input`, converts to `param` (if given), writes `output`; forms
/// follow the extensions. `input_param` as in [`read_data_with`].
pub fn convert(
    input: &Path,
    output: &Path,
    param: Option<Parametrization>,
    input_param: Option<Parametrization>,
) -> Result<ConvertReport> {
    let (from, to) = (DataFormat::from_path(input)?, DataFormat::from_path(output)?);
    if to == DataFormat::Merl {
        return Err(Error::Settings(format!(
            "{}: MERL files are read only: write .dat, .csv or .rbdata",
            output.display()
        )));
    }
    let data = read_data_with(input, input_param)?;
    let param_to = param.unwrap_or(data.param);
    let mut notes = vec![];
    if data.param == Parametrization::Cartesian && param_to != Parametrization::Cartesian {
        notes.push("the 3-D parametrizations are isotropic: the light's azimuth is not kept".into());
    }
    if param_to != data.param {
        notes.push(format!(
            "coordinates converted {} -> {} through directions (out-of-range coordinates are clamped)",
            data.param.cli_name(),
            param_to.cli_name()
        ));
    }
    let out = data.to_param(param_to);
    if to == DataFormat::Csv {
        if let Some(po) = &out.param_out {
            notes.push(format!("CSV does not keep #PARAM_OUT ({po})"));
        }
        if !out.meta.is_empty() {
            notes.push(format!("CSV does not keep the {} other header line(s)", out.meta.len()));
        }
    }
    write_data(&out, output)?;
    Ok(ConvertReport {
        input: input.into(),
        output: output.into(),
        from,
        to,
        param_from: data.param,
        param_to,
        samples: out.len(),
        nout: out.nout,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Dataset> {
        parse_csv(s, Path::new("t.csv"))
    }

    #[test]
    fn csv_reads_any_order_and_quotes() {
        let d = parse("\"y0\", TV_SIN_DPHI ,tl,tv_cos_dphi\r\n\r\n1.5,0.3,0.1,0.2\n").unwrap();
        assert_eq!(d.param, Parametrization::Native);
        assert_eq!(d.x, vec![0.1, 0.2, 0.3]);
        assert_eq!(d.y, vec![1.5]);
        assert_eq!(d.lines, vec![3]);
        let d = parse("theta_h,theta_d,phi_d,y0,y1,lo0,hi0,lo1,hi1\n0,0,0,1,2,0.5,1.5,1,3\n").unwrap();
        assert_eq!(d.param, Parametrization::Rusinkiewicz);
        assert_eq!(d.bounds.unwrap(), vec![[0.5, 1.5], [1.0, 3.0]]);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let e = |s: &str| parse(s).unwrap_err().to_string();
        assert_eq!(
            e("tl,tv_cos_dphi,tv_sin_dphi,y0\n0,0,x,1\n"),
            "t.csv:2: column 3 (tv_sin_dphi): 'x' is not a number"
        );
        assert_eq!(e("tl,tv_cos_dphi,tv_sin_dphi,y0\n0,0,1\n"), "t.csv:2: expected 4 comma-separated numbers, found 3");
        assert!(e("tl,a,b,y0\n").starts_with("t.csv:1: the header names no parametrization"));
        assert!(e("tl,tv_cos_dphi,tv_sin_dphi,y0,z\n").contains("unknown column 'z'"));
        assert!(e("tl,tv_cos_dphi,tv_sin_dphi,y1\n").contains("y0 is missing"));
        assert!(e("tl,tv_cos_dphi,tv_sin_dphi,y0,lo0\n").contains("lo0 and hi0"));
        assert!(e("tl,tv_cos_dphi,tv_sin_dphi,y0,y0\n").contains("appears twice"));
        assert_eq!(e("tl,tv_cos_dphi,tv_sin_dphi,y0\n"), "t.csv: no samples in the file");
        assert_eq!(e("tl,tv_cos_dphi,tv_sin_dphi,y0,lo0,hi0\n0,0,0,1,2,1\n"), "t.csv:2: lo0 = 2 above hi0 = 1");
        assert!(e("tl,tv_cos_dphi,tv_sin_dphi,y0\n0,0,inf,1\n").contains("not finite"));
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
        assert!(DataFormat::from_path(Path::new("a.xyz")).is_err());
    }
}
