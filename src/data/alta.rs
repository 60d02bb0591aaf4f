//! Measured samples and ALTA's text data format.
//!
//! # Format read
//! ```text
//! #DIM nin nout            inputs and outputs per sample (required before data)
//! #VS 0|1|2                0: values only (default); 1: one half width per
//!                          output after the values; 2: a lower and an upper
//!                          bound per output after the values
//! #PARAM_IN NAME           parametrization of the input columns (ALTA name)
//! #PARAM_OUT NAME          unit of the outputs (kept as metadata)
//! # anything else          kept as metadata
//! x1 .. xnin  y1 .. ynout [bounds]   one sample per line, whitespace separated
//! ```
//! CRLF line ends and blank lines are accepted. Every problem is reported with
//! the file, the 1-based line number and what is wrong: a wrong number of
//! columns, a token that is not a number, NaN or infinite values, a bound
//! interval with `lo > hi`, data before `#DIM`, an unknown parametrization.

use super::dataset::Dataset;
use crate::error::{Error, Result};
use ratbrdf_eval::Parametrization;
use std::path::Path;

/// Reads an ALTA text data file.
pub fn read_alta(path: impl AsRef<Path>) -> Result<Dataset> {
    let path = path.as_ref();
    parse_alta(&crate::io::read_text(path)?, path, None)
}

/// Parses ALTA text. `input_param` overrides (or supplies a missing) `#PARAM_IN`.
pub fn parse_alta(text: &str, path: &Path, input_param: Option<Parametrization>) -> Result<Dataset> {
    let mut r = Reader::new(path, input_param);
    let mut vals: Vec<f64> = Vec::with_capacity(16);
    for (ln0, raw) in text.lines().enumerate() {
        let ln = ln0 + 1;
        let line = raw.trim_end_matches('\r').trim();
        if line.is_empty() {
            continue;
        }
        if let Some(h) = line.strip_prefix('#') {
            r.header(ln, h)?;
            continue;
        }
        let ncols = r.columns(ln)?;
        vals.clear();
        for (col, tok) in line.split_whitespace().enumerate() {
            let v: f64 = tok.parse().map_err(|_| r.err(ln, format!("column {}: '{tok}' is not a number", col + 1)))?;
            if !v.is_finite() {
                return Err(r.err(ln, format!("column {}: value '{tok}' is not finite", col + 1)));
            }
            vals.push(v);
        }
        if vals.len() != ncols {
            let (nin, nout) = r.dim.expect("columns() checked #DIM");
            let what = match r.vs {
                0 => format!("{nin} inputs + {nout} outputs"),
                1 => format!("{nin} inputs + {nout} outputs + {nout} half widths (#VS 1)"),
                _ => format!("{nin} inputs + {nout} outputs + {nout} lower/upper pairs (#VS 2)"),
            };
            return Err(r.err(ln, format!("expected {ncols} numbers ({what}), found {}", vals.len())));
        }
        r.sample(ln, &vals)?;
    }
    r.finish()
}

/// Where the header of ALTA's binary data form ends in `bytes`:
/// `(header, stream)`, the end of the header's text and the first byte of
/// the samples. The header is lines starting with `#`, one of them
/// `#FORMAT binary`; it ends with the line `#BEGIN_STREAM` (ALTA's
/// `save_data_as_binary`), `#ALTA_END_HEADER` (the binary test file of
/// ALTA's repository, `sources/tests/brdf_small_simu_two_layers_binary.alta`)
/// or `#ALTA END HEADER` (what ALTA's header reader, `arguments::parse_header`,
/// stops at), or, as that reader does, just before the first line that does
/// not start with `#`. `None` when the lines before that end do not say
/// `#FORMAT binary`, or the header has no end within `bytes`.
fn binary_header(bytes: &[u8]) -> Option<(usize, usize)> {
    let mut pos = 0;
    let mut binary = false;
    while pos < bytes.len() {
        if bytes[pos] != b'#' {
            return binary.then_some((pos, pos));
        }
        let end = pos + bytes[pos..].iter().position(|&b| b == b'\n')?;
        let line = String::from_utf8_lossy(&bytes[pos + 1..end]);
        let words: Vec<String> = line.split_whitespace().map(|w| w.to_ascii_uppercase()).collect();
        let word = |k: usize| words.get(k).map(String::as_str);
        if matches!(word(0), Some("BEGIN_STREAM" | "ALTA_END_HEADER"))
            || (word(0) == Some("ALTA") && word(1) == Some("END") && word(2) == Some("HEADER"))
        {
            return binary.then_some((pos, end + 1));
        }
        binary |= word(0) == Some("FORMAT") && word(1) == Some("BINARY");
        pos = end + 1;
    }
    None
}

/// True when `bytes` start like ALTA's binary data form: `#` lines, one of
/// them `#FORMAT binary`, ended by `#BEGIN_STREAM`, `#ALTA_END_HEADER`,
/// `#ALTA END HEADER` or the first line that is not a `#` line.
pub fn looks_like_alta_binary(bytes: &[u8]) -> bool {
    binary_header(bytes).is_some()
}

/// Whether a header line (without its `#`) only marks where ALTA's header
/// begins or ends (`ALTA_BEGIN_HEADER`, `ALTA BEGIN HEADER`, and their
/// `END` twins): no key, not kept as metadata.
fn header_marker(h: &str) -> bool {
    let w: Vec<String> = h.split_whitespace().map(|w| w.to_ascii_uppercase()).collect();
    match w.as_slice() {
        [one] => one == "ALTA_BEGIN_HEADER" || one == "ALTA_END_HEADER",
        [alta, _, header] => alta == "ALTA" && header == "HEADER",
        _ => false,
    }
}

/// Parses ALTA's binary data form (ALTA's `save_data_as_binary`): header
/// lines `#DIM`, `#PARAM_IN`, `#PARAM_OUT`, `#FORMAT binary`, `#VERSION 0`,
/// `#PRECISION ieee754-double`, `#SAMPLE_COUNT n`, `#VS k`,
/// `#ENDIAN little|big`, then the line `#BEGIN_STREAM` (or `#ALTA_END_HEADER`,
/// `#ALTA END HEADER`, or nothing: see [`looks_like_alta_binary`]) and `n` samples of
/// `nin + nout * (1 + vs)` doubles each, in the header's byte order, laid
/// out as the text form's columns (for `#VS 2` the lower and upper bound per
/// output, for `#VS 1` the half width), then optionally `\n#END_STREAM\n`.
/// The stream's length is checked against the header before anything is
/// allocated for it. Samples are numbered from 1 in place of line numbers.
pub fn parse_alta_binary(bytes: &[u8], path: &Path, input_param: Option<Parametrization>) -> Result<Dataset> {
    let data_err = |msg: String| Error::Data { path: path.into(), msg };
    let (header_end, start) = binary_header(bytes).ok_or_else(|| {
        data_err(
            "not ALTA binary data: no #FORMAT binary line in a header of '#' lines ended by #BEGIN_STREAM, \
             #ALTA_END_HEADER or the stream"
                .into(),
        )
    })?;
    let head = std::str::from_utf8(&bytes[..header_end]).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        Error::Parse { path: path.into(), line, msg: "header is not valid UTF-8 text".into() }
    })?;
    let mut r = Reader::new(path, input_param);
    let (mut format, mut version, mut precision, mut count, mut endian) = (None, None, None, None, None);
    let mut nlines = 0;
    for (ln0, raw) in head.lines().enumerate() {
        let ln = ln0 + 1;
        nlines = ln;
        let line = raw.trim_end_matches('\r').trim();
        if line.is_empty() {
            continue;
        }
        let Some(h) = line.strip_prefix('#') else {
            return Err(r.err(ln, "a header line of ALTA binary data must start with '#'".into()));
        };
        let mut it = h.split_whitespace();
        let key = it.next().unwrap_or("").to_ascii_uppercase();
        let value = it.collect::<Vec<_>>().join(" ");
        match key.as_str() {
            _ if header_marker(h) => {}
            "FORMAT" => format = Some(value),
            "VERSION" => version = Some(value),
            "PRECISION" => precision = Some(value),
            "ENDIAN" => endian = Some(value.to_ascii_lowercase()),
            "SAMPLE_COUNT" => {
                count =
                    Some(
                        value.parse::<usize>().ok().filter(|&n| n > 0).ok_or_else(|| {
                            r.err(ln, format!("#SAMPLE_COUNT needs a positive integer, found '{value}'"))
                        })?,
                    )
            }
            _ => r.header(ln, h)?,
        }
    }
    let stream_line = nlines + 1;
    let need = |what: &str, v: &Option<String>, want: &[&str]| -> Result<()> {
        match v {
            Some(v) if want.iter().any(|w| w.eq_ignore_ascii_case(v)) => Ok(()),
            Some(v) => Err(r.err(stream_line, format!("#{what} {v} is not supported (only {})", want.join(" or ")))),
            None => Err(r.err(stream_line, format!("no #{what} line before the stream"))),
        }
    };
    need("FORMAT", &format, &["binary"])?;
    need("VERSION", &version, &["0"])?;
    need("PRECISION", &precision, &["ieee754-double"])?;
    need("ENDIAN", &endian, &["little", "big"])?;
    let big = endian.as_deref() == Some("big");
    let count = count.ok_or_else(|| r.err(stream_line, "no #SAMPLE_COUNT line before the stream".into()))?;
    let ncols = r.columns(stream_line)?;
    let payload = &bytes[start..];
    let len = count.checked_mul(ncols).and_then(|n| n.checked_mul(8));
    let len = match len {
        Some(n) if n <= payload.len() => n,
        _ => {
            return Err(data_err(format!(
                "#SAMPLE_COUNT {count} x {ncols} doubles need {} bytes, but the stream holds {}",
                len.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string()),
                payload.len()
            )))
        }
    };
    let rest = String::from_utf8_lossy(&payload[len..]);
    if !(rest.trim().is_empty() || rest.trim() == "#END_STREAM") {
        return Err(data_err(format!(
            "{} bytes after the {count} samples are not the #END_STREAM line",
            payload.len() - len
        )));
    }
    let mut vals = vec![0.0; ncols];
    for (i, chunk) in payload[..len].chunks_exact(ncols * 8).enumerate() {
        for (v, b) in vals.iter_mut().zip(chunk.chunks_exact(8)) {
            let b: [u8; 8] = b.try_into().expect("chunks of 8");
            *v = if big { f64::from_be_bytes(b) } else { f64::from_le_bytes(b) };
        }
        if let Some(c) = vals.iter().position(|v| !v.is_finite()) {
            return Err(data_err(format!("sample {}: number {} is not finite", i + 1, c + 1)));
        }
        r.sample(i + 1, &vals).map_err(|e| match e {
            Error::Parse { line, msg, .. } => data_err(format!("sample {line}: {msg}")),
            other => other,
        })?;
    }
    r.finish()
}

/// What the text and binary forms share: the header keys and the samples.
struct Reader<'a> {
    path: &'a Path,
    dim: Option<(usize, usize)>,
    vs: usize,
    /// An input parametrization given by the caller replaces the file's.
    cols: Option<Columns>,
    input_given: bool,
    param_out: Option<String>,
    meta: Vec<String>,
    x: Vec<f64>,
    y: Vec<f64>,
    bounds: Vec<[f64; 2]>,
    lines: Vec<usize>,
}

impl<'a> Reader<'a> {
    fn new(path: &'a Path, input_param: Option<Parametrization>) -> Self {
        Reader {
            path,
            dim: None,
            vs: 0,
            cols: input_param.map(Columns::As),
            input_given: input_param.is_some(),
            param_out: None,
            meta: vec![],
            x: vec![],
            y: vec![],
            bounds: vec![],
            lines: vec![],
        }
    }

    fn err(&self, line: usize, msg: String) -> Error {
        Error::Parse { path: self.path.to_path_buf(), line, msg }
    }

    /// A header line `h` (without its `#`) at line `ln`.
    fn header(&mut self, ln: usize, h: &str) -> Result<()> {
        if header_marker(h) {
            return Ok(());
        }
        if !self.lines.is_empty() {
            // Header lines after data are kept as metadata only.
            self.meta.push(h.trim().to_string());
            return Ok(());
        }
        let mut it = h.split_whitespace();
        let key = it.next().unwrap_or("");
        match key.to_ascii_uppercase().as_str() {
            "DIM" => {
                let a: Vec<&str> = it.collect();
                let parsed: Option<Vec<usize>> = a.iter().map(|s| s.parse().ok()).collect();
                match parsed.as_deref() {
                    Some([i, o]) if *i > 0 && *o > 0 => self.dim = Some((*i, *o)),
                    _ => return Err(self.err(ln, format!("#DIM needs two positive integers, found '{}'", a.join(" ")))),
                }
            }
            "VS" => {
                let a = it.next().unwrap_or("");
                self.vs = match a {
                    "0" => 0,
                    "1" => 1,
                    "2" => 2,
                    _ => return Err(self.err(ln, format!("#VS must be 0, 1 or 2, found '{a}'"))),
                };
            }
            // An explicit input parametrization replaces the line, even one we cannot parse.
            "PARAM_IN" if self.input_given => self.meta.push(h.trim().to_string()),
            "PARAM_IN" => {
                let name = it.next().unwrap_or("");
                self.cols = Some(Columns::of_alta_name(name).map_err(|m| self.err(ln, m))?);
            }
            "PARAM_OUT" => self.param_out = Some(it.collect::<Vec<_>>().join(" ")),
            _ => self.meta.push(h.trim().to_string()),
        }
        Ok(())
    }

    /// Before the first sample (at line `ln`): the header must be complete.
    /// Returns the number of numbers per sample.
    fn columns(&mut self, ln: usize) -> Result<usize> {
        let (nin, nout) = self.dim.ok_or_else(|| self.err(ln, "data line before the #DIM header".into()))?;
        let c = self.cols.ok_or_else(|| {
            self.err(
                ln,
                format!(
                    "no #PARAM_IN line before the data: name the input parametrization ({}, or UNKNOWN for raw \
                     coordinates), or pass --input-param",
                    known_params()
                ),
            )
        })?;
        let c = match c {
            // Raw coordinates: their count is #DIM's.
            Columns::As(Parametrization::Raw(_)) => {
                let raw = Parametrization::raw(nin).ok_or_else(|| {
                    self.err(
                        ln,
                        format!(
                            "#DIM says {nin} raw inputs; at most {} are supported",
                            ratbrdf_eval::param::RAW_MAX_DIM
                        ),
                    )
                })?;
                Columns::As(raw)
            }
            c => c,
        };
        self.cols = Some(c);
        if c.count() != nin {
            return Err(self.err(ln, format!("#DIM says {nin} inputs but {} has {}", c.name(), c.count())));
        }
        Ok(nin + nout * (1 + self.vs))
    }

    /// One sample's numbers (as many as [`Reader::columns`] said), at line `ln`.
    fn sample(&mut self, ln: usize, vals: &[f64]) -> Result<()> {
        let (nin, nout) = self.dim.expect("columns() checked #DIM");
        self.cols.expect("columns() set it").push(&vals[..nin], &mut self.x);
        let outs = &vals[nin..nin + nout];
        self.y.extend_from_slice(outs);
        match self.vs {
            1 => {
                for c in 0..nout {
                    let w = vals[nin + nout + c];
                    if w < 0.0 {
                        return Err(self.err(ln, format!("negative half width {w}")));
                    }
                    self.bounds.push([outs[c] - w, outs[c] + w]);
                }
            }
            2 => {
                for c in 0..nout {
                    let (lo, hi) = (vals[nin + nout + 2 * c], vals[nin + nout + 2 * c + 1]);
                    if lo > hi {
                        return Err(self.err(ln, format!("interval lower bound {lo} above upper bound {hi}")));
                    }
                    self.bounds.push([lo, hi]);
                }
            }
            _ => {}
        }
        self.lines.push(ln);
        Ok(())
    }

    fn finish(self) -> Result<Dataset> {
        let path = self.path;
        let (_, nout) =
            self.dim.ok_or_else(|| Error::Data { path: path.into(), msg: "no #DIM header and no data".into() })?;
        if self.lines.is_empty() {
            return Err(Error::Data { path: path.into(), msg: "no samples in the file".into() });
        }
        Ok(Dataset {
            source: path.into(),
            param: self.cols.expect("checked at the first data line").stored(),
            nout,
            x: self.x,
            y: self.y,
            bounds: if self.vs > 0 { Some(self.bounds) } else { None },
            lines: self.lines,
            param_out: self.param_out,
            meta: self.meta,
        })
    }
}

/// How a file's input columns become a dataset's coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Columns {
    /// The columns are coordinates of this parametrization (for
    /// `CARTESIAN`, in ALTA's order: the view, then the light).
    As(Parametrization),
    /// ALTA's `ISOTROPIC_TV_TL_DPHI`: `(tv, tl, dphi)` with `dphi = pl - pv`
    /// (ALTA's params.cpp), stored as native `(tl, tv cos dphi, tv sin dphi)`.
    TvTlDphi,
    /// ALTA's `SPHERICAL_TL_PL_TV_PV`: `(tl, pl, tv, pv)`, both directions
    /// in spherical angles, stored as Cartesian `(l, v)`.
    Spherical,
}

impl Columns {
    /// The columns named by an ALTA `#PARAM_IN`, or why they cannot be read.
    fn of_alta_name(name: &str) -> std::result::Result<Columns, String> {
        if is_unknown_input(name) {
            // Raw coordinates; their count comes from #DIM at the first data line.
            return Ok(Columns::As(Parametrization::Raw(0)));
        }
        if let Some(p) = Parametrization::from_alta_name(name) {
            return Ok(Columns::As(p));
        }
        let upper = name.to_ascii_uppercase();
        match upper.as_str() {
            "ISOTROPIC_TV_TL_DPHI" => Ok(Columns::TvTlDphi),
            "SPHERICAL_TL_PL_TV_PV" => Ok(Columns::Spherical),
            _ => match UNSUPPORTED_ALTA_INPUTS.iter().find(|(n, _)| *n == upper) {
                Some((n, why)) => Err(format!(
                    "ALTA's input parametrization {n} is not read ({why}): fit its columns as raw coordinates \
                     with --input-param raw"
                )),
                None => Err(format!(
                    "unknown input parametrization '{name}' (known: {}, ISOTROPIC_TV_TL_DPHI, SPHERICAL_TL_PL_TV_PV, \
                     UNKNOWN for raw coordinates); name the file's coordinates with --input-param",
                    known_params()
                )),
            },
        }
    }

    /// Number of input columns.
    fn count(self) -> usize {
        match self {
            Columns::As(p) => p.dim(),
            Columns::TvTlDphi => 3,
            Columns::Spherical => 4,
        }
    }

    /// ALTA's name, for messages.
    fn name(self) -> &'static str {
        match self {
            Columns::As(p) => p.alta_name(),
            Columns::TvTlDphi => "ISOTROPIC_TV_TL_DPHI",
            Columns::Spherical => "SPHERICAL_TL_PL_TV_PV",
        }
    }

    /// The dataset's parametrization.
    fn stored(self) -> Parametrization {
        match self {
            Columns::As(p) => p,
            Columns::TvTlDphi => Parametrization::Native,
            Columns::Spherical => Parametrization::Cartesian,
        }
    }

    /// Appends the coordinates of one sample's input columns `v`.
    fn push(self, v: &[f64], x: &mut Vec<f64>) {
        match self {
            // ALTA's CARTESIAN columns are the view, then the light; ours (l, v).
            Columns::As(Parametrization::Cartesian) => {
                x.extend_from_slice(&v[3..6]);
                x.extend_from_slice(&v[..3]);
            }
            Columns::As(_) => x.extend_from_slice(v),
            Columns::TvTlDphi => {
                let (tv, tl, dphi) = (v[0], v[1], v[2]);
                x.extend_from_slice(&[tl, tv * dphi.cos(), tv * dphi.sin()]);
            }
            Columns::Spherical => {
                let (tl, pl, tv, pv) = (v[0], v[1], v[2], v[3]);
                x.extend_from_slice(&[tl.sin() * pl.cos(), tl.sin() * pl.sin(), tl.cos()]);
                x.extend_from_slice(&[tv.sin() * pv.cos(), tv.sin() * pv.sin(), tv.cos()]);
            }
        }
    }
}

/// ALTA's other input parametrizations (its params.cpp), with why they are
/// not read as directions.
const UNSUPPORTED_ALTA_INPUTS: [(&str, &str); 16] = [
    ("COS_TH", "1-D, the cosine of the half angle: not both directions"),
    ("COS_TK", "1-D, the cosine of the back angle: not both directions"),
    ("COS_TLV", "1-D, the cosine between light and view: not both directions"),
    ("COS_TLR", "1-D, the cosine between light and reflected view: not both directions"),
    ("RUSIN_TH_TD", "2-D, half and difference angles: not both directions"),
    ("COS_TH_TD", "2-D, cosines of the half and difference angles: not both directions"),
    ("ISOTROPIC_TV_PROJ_DPHI", "2-D, the projected view without the light: not both directions"),
    ("STARK_2D", "2-D, Stark's H and B norms: not both directions"),
    ("NEUMANN_2D", "2-D, Neumann's H and B norms: not both directions"),
    ("RUSIN_VH", "3-D, the half vector only: not both directions"),
    ("SCHLICK_VH", "3-D, the back vector only: not both directions"),
    ("RUSIN_TH_PH_TD", "3-D, the half vector and the difference angle without its azimuth: not both directions"),
    ("STARK_3D", "3-D, Stark's H, B and their azimuth difference: not converted yet"),
    ("NEUMANN_3D", "3-D, Neumann's H, B and their azimuth difference: not converted yet"),
    ("RUSIN_TH_PH_TD_PD", "4-D, anisotropic half and difference angles: not converted yet"),
    ("STEREOGRAPHIC", "4-D, both directions in stereographic projection: not converted yet"),
];

/// The parametrization a user names for a file's input columns
/// (`--input-param`): one of ours (`native`, `back`, ...), an ALTA name, or
/// `raw` / `UNKNOWN` / `UNKNOWN_INPUT` for raw coordinates, whose count the
/// file's `#DIM` gives ([`Parametrization::Raw`]`(0)` until then).
pub fn input_param_by_name(name: &str) -> Result<Parametrization> {
    if name.eq_ignore_ascii_case("raw") || is_unknown_input(name) {
        return Ok(Parametrization::Raw(0));
    }
    Parametrization::from_cli_name(name).or_else(|| Parametrization::from_alta_name(name)).ok_or_else(|| {
        Error::Settings(format!(
            "unknown --input-param '{name}' (known: native, light-view, back, rusinkiewicz, cartesian, raw, or an \
             ALTA name)"
        ))
    })
}

/// ALTA's name for coordinates without a parametrization (`UNKNOWN_INPUT`,
/// written `UNKNOWN` in its tutorials' data files).
fn is_unknown_input(name: &str) -> bool {
    name.eq_ignore_ascii_case("UNKNOWN") || name.eq_ignore_ascii_case("UNKNOWN_INPUT")
}

fn known_params() -> String {
    Parametrization::ALL.iter().map(|p| p.alta_name()).collect::<Vec<_>>().join(", ")
}

/// Writes a dataset as ALTA text (to a temporary file, then renamed).
pub fn write_alta(data: &Dataset, path: &Path) -> Result<()> {
    crate::io::write_atomic(path, |w| {
        writeln!(w, "#DIM {} {}", data.nin(), data.nout)?;
        let vs = if data.bounds.is_some() { 2 } else { 0 };
        writeln!(w, "#VS {vs}")?;
        writeln!(w, "#PARAM_IN {}", data.param.alta_name())?;
        if let Some(po) = &data.param_out {
            writeln!(w, "#PARAM_OUT {po}")?;
        }
        for m in &data.meta {
            writeln!(w, "#{m}")?;
        }
        for i in 0..data.len() {
            let mut first = true;
            let xi = data.xi(i);
            // ALTA's CARTESIAN columns are the view, then the light (see `parse_alta`).
            let xs: Vec<f64> =
                if data.param == Parametrization::Cartesian { [&xi[3..6], &xi[..3]].concat() } else { xi.to_vec() };
            for v in xs.iter().chain(&data.y[i * data.nout..(i + 1) * data.nout]) {
                if !first {
                    write!(w, " ")?;
                }
                first = false;
                write!(w, "{v:?}")?;
            }
            if let Some(b) = &data.bounds {
                for c in 0..data.nout {
                    let [lo, hi] = b[i * data.nout + c];
                    write!(w, " {lo:?} {hi:?}")?;
                }
            }
            writeln!(w)?;
        }
        Ok(())
    })
}

/// Describes where a sample came from, for messages: `file:line`.
pub fn sample_location(data: &Dataset, i: usize) -> String {
    format!("{}:{}", data.source.display(), data.lines[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Dataset> {
        parse_alta(s, Path::new("t.dat"), None)
    }

    const HEAD: &str = "#DIM 3 1\n#VS 0\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n";

    #[test]
    fn reads_values_crlf_and_meta() {
        let d = parse(&format!("#SAMPLE x\r\n{HEAD}0.1 0.2 0.3 4.0\r\n\r\n0.1 0.2 -0.3 5\n")).unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d.lines, vec![5, 7]);
        assert_eq!(d.y, vec![4.0, 5.0]);
        assert_eq!(d.meta, vec!["SAMPLE x".to_string()]);
    }

    #[test]
    fn reads_intervals() {
        let d = parse("#DIM 3 1\n#VS 2\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0 0 0 1 0.5 2\n").unwrap();
        assert_eq!(d.bounds.unwrap(), vec![[0.5, 2.0]]);
        let d = parse("#DIM 3 1\n#VS 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0 0 0 1 0.25\n").unwrap();
        assert_eq!(d.bounds.unwrap(), vec![[0.75, 1.25]]);
    }

    fn err(s: &str) -> String {
        parse(s).unwrap_err().to_string()
    }

    #[test]
    fn bad_input_names_line_and_problem() {
        assert_eq!(
            err(&format!("{HEAD}0 0 0 1\n0 0 1\n")),
            "t.dat:5: expected 4 numbers (3 inputs + 1 outputs), found 3"
        );
        assert_eq!(err(&format!("{HEAD}0 0 x 1\n")), "t.dat:4: column 3: 'x' is not a number");
        assert_eq!(err(&format!("{HEAD}0 0 0 NaN\n")), "t.dat:4: column 4: value 'NaN' is not finite");
        assert_eq!(err(&format!("{HEAD}0 0 0 inf\n")), "t.dat:4: column 4: value 'inf' is not finite");
        assert!(err("#DIM 3 1\n#PARAM_IN FOO\n").starts_with("t.dat:2: unknown input parametrization 'FOO'"));
        assert_eq!(err(HEAD), "t.dat: no samples in the file");
        assert_eq!(err("1 2 3 4\n"), "t.dat:1: data line before the #DIM header");
        assert!(err("#DIM 3 1\n0 0 0 1\n").starts_with("t.dat:2: no #PARAM_IN line"));
        assert_eq!(
            err("#DIM 3 1\n#VS 2\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0 0 0 1 3 2\n"),
            "t.dat:4: interval lower bound 3 above upper bound 2"
        );
        assert_eq!(err("#DIM 3\n"), "t.dat:1: #DIM needs two positive integers, found '3'");
    }
}
