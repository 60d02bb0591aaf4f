//! CSV data files: a header line of column names, then one sample per line,
//! comma separated.
//!
//! The input columns are named after the parametrization's coordinates
//! ([`csv_input_names`]): `tl, tv_cos_dphi, tv_sin_dphi` (native),
//! `tl, tvl_cos_a, tvl_sin_a` (light-view), `tl, tb_cos_pb, tb_sin_pb` (back),
//! `theta_h, theta_d, phi_d` (Rusinkiewicz), `lx, ly, lz, vx, vy, vz`
//! (Cartesian). Outputs are `y0 .. y{n-1}`; explicit intervals, when present,
//! are `lo0, hi0, lo1, hi1, ..`. Three outputs are the colour channels
//! `r, g, b` (the names fits give them), with intervals `lo_r, hi_r, ..`;
//! reading accepts either naming. Names are matched case-insensitively, may
//! come in any order and may be wrapped in double quotes; an unknown or
//! repeated column is an error. Writing uses the order inputs, outputs,
//! intervals. Blank lines are skipped, CRLF line ends accepted; errors name
//! the file, the 1-based line and the column.

use super::dataset::Dataset;
use crate::error::{Error, Result};
use ratbrdf_eval::Parametrization;
use std::io::Write;
use std::path::Path;

/// CSV names of a parametrization's input columns.
pub fn csv_input_names(p: Parametrization) -> Vec<String> {
    p.coord_names().iter().map(|n| n.replace(' ', "_")).collect()
}

/// The colour channels' names, in order (a three-output file is RGB).
const RGB: [&str; 3] = ["r", "g", "b"];

/// CSV name of output `c` of `nout`: `r, g, b` for three outputs, else `y<c>`.
fn output_name(nout: usize, c: usize) -> String {
    if nout == RGB.len() {
        RGB[c].to_string()
    } else {
        format!("y{c}")
    }
}

/// CSV header of a dataset's columns, in write order.
pub fn csv_columns(param: Parametrization, nout: usize, bounds: bool) -> Vec<String> {
    let mut c = csv_input_names(param);
    c.extend((0..nout).map(|i| output_name(nout, i)));
    if bounds {
        for i in 0..nout {
            let sep = if nout == RGB.len() { "_" } else { "" };
            c.push(format!("lo{sep}{}", output_name(nout, i).trim_start_matches('y')));
            c.push(format!("hi{sep}{}", output_name(nout, i).trim_start_matches('y')));
        }
    }
    c
}

/// Output index of a colour channel's column name (`r`, `lo_r`, ..).
fn rgb(name: &str, prefix: &str) -> Option<usize> {
    RGB.iter().position(|c| name.strip_prefix(prefix) == Some(c))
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
        } else if let Some(c) = numbered(n, "y").or_else(|| rgb(n, "")) {
            Col::Y(c)
        } else if let Some(c) = numbered(n, "lo").or_else(|| rgb(n, "lo_")) {
            Col::Lo(c)
        } else if let Some(c) = numbered(n, "hi").or_else(|| rgb(n, "hi_")) {
            Col::Hi(c)
        } else {
            return Err(perr(
                hline,
                format!(
                    "unknown column '{n}' (expected {}, y0 .. y<n-1> or r, g, b, optionally lo<c>/hi<c> or lo_r/hi_r ..)",
                    xin.join(", ")
                ),
            ));
        };
        if let Some(j) = cols.iter().position(|&c| c == col) {
            return Err(perr(hline, format!("columns '{}' and '{n}' name the same output", names[j])));
        }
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
        assert!(e("tl,tv_cos_dphi,tv_sin_dphi,y0,r,g\n").contains("columns 'y0' and 'r' name the same output"));
    }

    #[test]
    fn csv_three_outputs_are_rgb_both_ways() {
        let d =
            parse("tl,tv_cos_dphi,tv_sin_dphi,b,r,g,lo_r,hi_r,lo_g,hi_g,lo_b,hi_b\n0,0,0,3,1,2,0,1,1,2,2,3\n").unwrap();
        assert_eq!(d.y, vec![1.0, 2.0, 3.0]);
        assert_eq!(d.bounds.as_deref().unwrap(), &[[0.0, 1.0], [1.0, 2.0], [2.0, 3.0]]);
        let mut out = vec![];
        write_csv(&d, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.starts_with("tl,tv_cos_dphi,tv_sin_dphi,r,g,b,lo_r,hi_r,lo_g,hi_g,lo_b,hi_b\n"), "{text}");
        let back = parse(&text).unwrap();
        assert_eq!((back.y, back.bounds), (d.y, d.bounds));
        // Other output counts keep the numbered names.
        assert!(csv_columns(Parametrization::Native, 2, true)
            .ends_with(&["y0", "y1", "lo0", "hi0", "lo1", "hi1"].map(String::from)));
    }
}
