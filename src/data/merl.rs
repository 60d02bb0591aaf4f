//! MERL BRDF database files (`.binary`), read into a [`Dataset`].
//!
//! # File layout (MERL's reference reader)
//! Three little-endian `i32` dimensions, which must be `90 90 180`
//! (`theta_h`, `theta_d`, `phi_d` resolutions), then `3 * 90 * 90 * 180 =
//! 3 * 1,458,000` little-endian `f64`: all red values, then all green, then
//! all blue. The value of cell `(ih, id, ip)` is at
//! `ip + 180 * id + 180 * 90 * ih` within each colour block, and is scaled by
//! [`SCALE`] (`1/1500`, `1.15/1500`, `1.66/1500` for r, g, b) to give `f_r` in
//! 1/sr. A negative stored value means "not measured".
//!
//! # Cells and grid points
//! MERL's lookup maps a Rusinkiewicz triple (`theta_h`, `theta_d`, `phi_d`,
//! radians, as in [`ratbrdf_eval::param`]) to a cell by
//! `ih = floor(90 sqrt(theta_h / (pi/2)))`, `id = floor(90 theta_d / (pi/2))`,
//! `ip = floor(180 phi_d / pi)` with `phi_d` first shifted by `pi` when
//! negative (reciprocity), each clamped to its range ([`cell_of`]). The grid
//! point of a cell is the lower corner of that map ([`grid_point`]):
//! `theta_h = (ih/90)^2 pi/2`, `theta_d = id/90 pi/2`, `phi_d = ip/180 pi`.
//! [`cell_of`] adds `1e-9` before rounding down, so that each grid point
//! maps to its own cell despite rounding.
//!
//! [`Merl::to_dataset`] makes one sample per measured cell (all three
//! values non-negative) at its grid point, in the Rusinkiewicz
//! parametrization, with 3 output channels (r, g, b) in 1/sr
//! (`#PARAM_OUT INV_STERADIAN`); cells with any negative value (MERL's
//! mark of a missing measurement) are left out, and the dataset's header
//! lines say how many ([`Merl::unmeasured`]).
//!
//! [`read_merl`] reads the doubles through a buffer straight into
//! [`Merl::raw`], without holding the file's bytes beside them (35 MB).

use super::dataset::Dataset;
use crate::error::{Error, Result};
use ratbrdf_eval::Parametrization;
use std::f64::consts::{FRAC_PI_2, PI};
use std::io::Read;
use std::path::Path;

/// Resolutions `(theta_h, theta_d, phi_d)` of a MERL file.
pub const DIMS: [usize; 3] = [90, 90, 180];
/// Cells per colour channel: `90 * 90 * 180`.
pub const CELLS: usize = DIMS[0] * DIMS[1] * DIMS[2];
/// Exact size of a MERL file in bytes: 12 + 3 * CELLS * 8.
pub const FILE_BYTES: usize = 12 + 3 * CELLS * 8;
/// Scale factors of the stored r, g, b values.
pub const SCALE: [f64; 3] = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];

/// A MERL BRDF: the stored (unscaled) values, channel-major as in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct Merl {
    /// `3 * CELLS` stored values: red block, green block, blue block.
    pub raw: Vec<f64>,
}

/// Flat cell index of `(ih, id, ip)` within a colour block.
pub fn flat(ih: usize, id: usize, ip: usize) -> usize {
    ip + DIMS[2] * (id + DIMS[1] * ih)
}

/// The Rusinkiewicz coordinates `(theta_h, theta_d, phi_d)` of a cell's grid point.
pub fn grid_point(ih: usize, id: usize, ip: usize) -> [f64; 3] {
    let h = ih as f64 / DIMS[0] as f64;
    [h * h * FRAC_PI_2, id as f64 / DIMS[1] as f64 * FRAC_PI_2, ip as f64 / DIMS[2] as f64 * PI]
}

fn index(v: f64, n: usize) -> usize {
    if !(v > 0.0) {
        return 0;
    }
    ((v + 1e-9).floor() as usize).min(n - 1)
}

/// The cell `(ih, id, ip)` holding a Rusinkiewicz triple (see the module docs).
pub fn cell_of(theta_h: f64, theta_d: f64, phi_d: f64) -> (usize, usize, usize) {
    let ih = if theta_h > 0.0 { index((theta_h / FRAC_PI_2).sqrt() * DIMS[0] as f64, DIMS[0]) } else { 0 };
    let id = index(theta_d / FRAC_PI_2 * DIMS[1] as f64, DIMS[1]);
    let pd = if phi_d < 0.0 { phi_d + PI } else { phi_d };
    let ip = index(pd / PI * DIMS[2] as f64, DIMS[2]);
    (ih, id, ip)
}

impl Merl {
    /// Number of cells not measured: some stored value negative. They
    /// give no sample.
    pub fn unmeasured(&self) -> usize {
        (0..CELLS).filter(|&i| (0..3).any(|c| !(self.raw[i + c * CELLS] * SCALE[c] >= 0.0))).count()
    }

    /// Scaled `[r, g, b]` of cell `(ih, id, ip)`; `None` when not measured.
    pub fn cell(&self, ih: usize, id: usize, ip: usize) -> Option<[f64; 3]> {
        let i = flat(ih, id, ip);
        let v = [self.raw[i] * SCALE[0], self.raw[i + CELLS] * SCALE[1], self.raw[i + 2 * CELLS] * SCALE[2]];
        v.iter().all(|&x| x >= 0.0).then_some(v)
    }

    /// Scaled `[r, g, b]` at a Rusinkiewicz triple (MERL's nearest-cell lookup).
    pub fn lookup(&self, theta_h: f64, theta_d: f64, phi_d: f64) -> Option<[f64; 3]> {
        let (ih, id, ip) = cell_of(theta_h, theta_d, phi_d);
        self.cell(ih, id, ip)
    }

    /// One sample per measured cell at its grid point (see the module docs);
    /// `source` is recorded as the dataset's source. A sample's "line" is its
    /// 1-based flat cell index.
    pub fn to_dataset(&self, source: &Path) -> Result<Dataset> {
        // Exact capacities: grown by doubling, x and y held 67 MB each for 35 MB of samples.
        let unmeasured = self.unmeasured();
        let n = CELLS - unmeasured;
        let mut d = Dataset {
            source: source.into(),
            param: Parametrization::Rusinkiewicz,
            nout: 3,
            x: Vec::with_capacity(3 * n),
            y: Vec::with_capacity(3 * n),
            bounds: None,
            lines: Vec::with_capacity(n),
            param_out: Some("INV_STERADIAN".into()),
            meta: vec![format!(
                "MERL BRDF {}: channels r g b, scale {:e} {:e} {:e}, samples at cell grid points; {} of {CELLS} cells \
                 not measured (a negative value) and left out",
                source.display(),
                SCALE[0],
                SCALE[1],
                SCALE[2],
                unmeasured
            )],
        };
        for ih in 0..DIMS[0] {
            for id in 0..DIMS[1] {
                for ip in 0..DIMS[2] {
                    if let Some(v) = self.cell(ih, id, ip) {
                        d.x.extend_from_slice(&grid_point(ih, id, ip));
                        d.y.extend_from_slice(&v);
                        d.lines.push(flat(ih, id, ip) + 1);
                    }
                }
            }
        }
        if d.is_empty() {
            return Err(Error::Data { path: source.into(), msg: "no measured cell in the MERL file".into() });
        }
        Ok(d)
    }
}

/// Parses the bytes of a MERL file; `path` names it in errors.
pub fn parse_merl(bytes: &[u8], path: &Path) -> Result<Merl> {
    read_stream(bytes, bytes.len() as u64, path)
}

/// Reads a MERL file.
pub fn read_merl(path: &Path) -> Result<Merl> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    read_stream(std::io::BufReader::with_capacity(1 << 16, f), len, path)
}

/// A MERL file of `len` bytes from `r`: the header, checked, then the
/// doubles decoded as they arrive (no copy of the bytes is kept).
fn read_stream(mut r: impl Read, len: u64, path: &Path) -> Result<Merl> {
    let err = |msg: String| Error::Data { path: path.into(), msg };
    if len < 12 {
        return Err(err(format!("{len} bytes: too short for a MERL BRDF header (3 x int32)")));
    }
    let mut head = [0u8; 12];
    r.read_exact(&mut head).map_err(|e| Error::io(path, e))?;
    let dims: Vec<i32> = (0..3).map(|k| i32::from_le_bytes(head[4 * k..4 * k + 4].try_into().unwrap())).collect();
    if dims.iter().zip(DIMS).any(|(&a, b)| a as i64 != b as i64) {
        return Err(err(format!(
            "MERL dimensions {} x {} x {}: expected 90 x 90 x 180 (theta_h, theta_d, phi_d)",
            dims[0], dims[1], dims[2]
        )));
    }
    if len != FILE_BYTES as u64 {
        return Err(err(format!(
            "{len} bytes: a 90 x 90 x 180 MERL file has {FILE_BYTES} (12 header bytes + 3 x {CELLS} doubles)"
        )));
    }
    let mut raw = Vec::with_capacity(3 * CELLS);
    let mut chunk = vec![0u8; 1 << 16];
    while raw.len() < 3 * CELLS {
        let want = ((3 * CELLS - raw.len()) * 8).min(chunk.len());
        r.read_exact(&mut chunk[..want]).map_err(|e| Error::io(path, e))?;
        raw.extend(chunk[..want].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk"))));
    }
    if let Some(i) = raw.iter().position(|v| !v.is_finite()) {
        let (c, cell) = (i / CELLS, i % CELLS);
        return Err(err(format!("non-finite value in channel {} at cell {cell}", ["r", "g", "b"][c])));
    }
    Ok(Merl { raw })
}

/// Encodes stored (unscaled) values as a MERL file: the header `90 90 180`
/// and the `3 * CELLS` doubles. Panics unless `raw.len() == 3 * CELLS`.
pub fn encode_merl(raw: &[f64]) -> Vec<u8> {
    assert_eq!(raw.len(), 3 * CELLS, "a MERL file holds 3 x {CELLS} values");
    let mut out = Vec::with_capacity(FILE_BYTES);
    for d in DIMS {
        out.extend_from_slice(&(d as i32).to_le_bytes());
    }
    for v in raw {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_map_to_their_cells() {
        for ih in 0..DIMS[0] {
            for id in (0..DIMS[1]).step_by(7) {
                for ip in (0..DIMS[2]).step_by(11) {
                    let [h, d, p] = grid_point(ih, id, ip);
                    assert_eq!(cell_of(h, d, p), (ih, id, ip));
                }
            }
        }
        // negative phi_d by reciprocity, out-of-range values clamped
        assert_eq!(cell_of(0.0, 0.0, -PI / 2.0).2, 90);
        assert_eq!(cell_of(2.0, 2.0, 3.2), (89, 89, 179));
    }

    #[test]
    fn bad_sizes_are_errors() {
        let p = Path::new("x.binary");
        assert!(parse_merl(&[0; 5], p).unwrap_err().to_string().contains("x.binary"));
        let mut h = vec![];
        for d in [90i32, 90, 360] {
            h.extend_from_slice(&d.to_le_bytes());
        }
        assert!(parse_merl(&h, p).unwrap_err().to_string().contains("90 x 90 x 360"));
    }
}
