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
    let perr = |line: usize, msg: String| Error::Parse { path: path.to_path_buf(), line, msg };
    let mut dim: Option<(usize, usize)> = None;
    let mut vs = 0usize;
    let mut param: Option<Parametrization> = input_param;
    let mut param_out = None;
    let mut meta = vec![];
    let mut x = vec![];
    let mut y = vec![];
    let mut bounds: Vec<[f64; 2]> = vec![];
    let mut lines = vec![];
    let mut vals: Vec<f64> = Vec::with_capacity(16);
    for (ln0, raw) in text.lines().enumerate() {
        let ln = ln0 + 1;
        let line = raw.trim_end_matches('\r').trim();
        if line.is_empty() {
            continue;
        }
        if let Some(h) = line.strip_prefix('#') {
            if !lines.is_empty() {
                // Header lines after data are kept as metadata only.
                meta.push(h.trim().to_string());
                continue;
            }
            let mut it = h.split_whitespace();
            let key = it.next().unwrap_or("");
            match key.to_ascii_uppercase().as_str() {
                "DIM" => {
                    let a: Vec<&str> = it.collect();
                    let parsed: Option<Vec<usize>> = a.iter().map(|s| s.parse().ok()).collect();
                    match parsed.as_deref() {
                        Some([i, o]) if *i > 0 && *o > 0 => dim = Some((*i, *o)),
                        _ => {
                            return Err(perr(ln, format!("#DIM needs two positive integers, found '{}'", a.join(" "))))
                        }
                    }
                }
                "VS" => {
                    let a = it.next().unwrap_or("");
                    vs = match a {
                        "0" => 0,
                        "1" => 1,
                        "2" => 2,
                        _ => return Err(perr(ln, format!("#VS must be 0, 1 or 2, found '{a}'"))),
                    };
                }
                // An explicit input parametrization replaces the line, even one we cannot parse.
                "PARAM_IN" if input_param.is_some() => meta.push(h.trim().to_string()),
                "PARAM_IN" => {
                    let name = it.next().unwrap_or("");
                    let p = Parametrization::from_alta_name(name).ok_or_else(|| {
                        perr(
                            ln,
                            format!(
                                "unknown input parametrization '{name}' (known: {}); name the file's coordinates \
                                 with --input-param",
                                known_params()
                            ),
                        )
                    })?;
                    param = Some(p);
                }
                "PARAM_OUT" => param_out = Some(it.collect::<Vec<_>>().join(" ")),
                _ => meta.push(h.trim().to_string()),
            }
            continue;
        }
        let (nin, nout) = dim.ok_or_else(|| perr(ln, "data line before the #DIM header".into()))?;
        let p = param.ok_or_else(|| {
            perr(ln, format!("no #PARAM_IN line before the data: name the input parametrization ({})", known_params()))
        })?;
        if p.dim() != nin {
            return Err(perr(ln, format!("#DIM says {nin} inputs but {} has {}", p.alta_name(), p.dim())));
        }
        let ncols = nin + nout * (1 + vs);
        vals.clear();
        for (col, tok) in line.split_whitespace().enumerate() {
            let v: f64 = tok.parse().map_err(|_| perr(ln, format!("column {}: '{tok}' is not a number", col + 1)))?;
            if !v.is_finite() {
                return Err(perr(ln, format!("column {}: value '{tok}' is not finite", col + 1)));
            }
            vals.push(v);
        }
        if vals.len() != ncols {
            let what = match vs {
                0 => format!("{nin} inputs + {nout} outputs"),
                1 => format!("{nin} inputs + {nout} outputs + {nout} half widths (#VS 1)"),
                _ => format!("{nin} inputs + {nout} outputs + {nout} lower/upper pairs (#VS 2)"),
            };
            return Err(perr(ln, format!("expected {ncols} numbers ({what}), found {}", vals.len())));
        }
        if p == Parametrization::Cartesian {
            // ALTA's CARTESIAN columns are the view, then the light; ours (l, v).
            x.extend_from_slice(&vals[3..6]);
            x.extend_from_slice(&vals[..3]);
        } else {
            x.extend_from_slice(&vals[..nin]);
        }
        let outs = &vals[nin..nin + nout];
        y.extend_from_slice(outs);
        match vs {
            1 => {
                for c in 0..nout {
                    let w = vals[nin + nout + c];
                    if w < 0.0 {
                        return Err(perr(ln, format!("negative half width {w}")));
                    }
                    bounds.push([outs[c] - w, outs[c] + w]);
                }
            }
            2 => {
                for c in 0..nout {
                    let (lo, hi) = (vals[nin + nout + 2 * c], vals[nin + nout + 2 * c + 1]);
                    if lo > hi {
                        return Err(perr(ln, format!("interval lower bound {lo} above upper bound {hi}")));
                    }
                    bounds.push([lo, hi]);
                }
            }
            _ => {}
        }
        lines.push(ln);
    }
    let (_, nout) = dim.ok_or_else(|| Error::Data { path: path.into(), msg: "no #DIM header and no data".into() })?;
    if lines.is_empty() {
        return Err(Error::Data { path: path.into(), msg: "no samples in the file".into() });
    }
    Ok(Dataset {
        source: path.into(),
        param: param.expect("checked at the first data line"),
        nout,
        x,
        y,
        bounds: if vs > 0 { Some(bounds) } else { None },
        lines,
        param_out,
        meta,
    })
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
