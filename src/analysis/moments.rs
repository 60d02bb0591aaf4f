//! Moment analysis of the retroreflective lobe (paper section 3.D, Figure 6).
//!
//! # What is computed
//! For one parametrization whose first coordinate is the incidence `tl`
//! (native, back, light-view), the samples are converted to it and split by
//! incidence (the distinct `tl` of the data, [`super::group_incidences`]).
//! Per incidence the planar part `(x, y)` = (2nd, 3rd coordinate) =
//! `theta (cos phi, sin phi)` carries the lobe. With `f` the lobe on a grid
//! (below) and `|f| = integral f dx dy`:
//!
//! * mean `mx = (1/|f|) integral x f`, `my = (1/|f|) integral y f`;
//! * central moments `mu_ij = (1/|f|) integral (x - mx)^i (y - my)^j f dx dy`;
//!   variances `s2x = mu_20`, `s2y = mu_02`, covariance `cxy = mu_11`;
//! * fourth-order diagonal terms `mu_40`, `mu_04` and the axis kurtosis
//!   `kx = mu_40 / s2x^2`, `ky = mu_04 / s2y^2` (3 for a Gaussian);
//! * the anisotropy ratio in two versions:
//!   - `r_axis = (max(s2x, s2y) - min(s2x, s2y)) / max(s2x, s2y)`, the
//!     paper's (Figure 6: the axis variances);
//!   - `r_eig = (l_max - l_min) / l_max` with `l_max >= l_min` the
//!     eigenvalues of the covariance matrix `[[s2x, cxy], [cxy, s2y]]`,
//!     which does not depend on how the lobe is oriented in the plane.
//!     `axis_angle = atan2(2 cxy, s2x - s2y) / 2` is the direction of the
//!     major axis. `r_axis <= r_eig`, equal when `cxy = 0`.
//!
//! 0 means isotropic, 1 a lobe collapsed onto a line.
//!
//! # Lobe selection
//! 1. The samples are selected as for a fit ([`crate::fit::select`]):
//!    by default only the natural retro half (`tv cos dphi >= 0` in the
//!    files' coordinates), so the mirror lobe never enters.
//! 2. Threshold: samples below `t` are not part of the lobe. By default `t`
//!    is 10% of the incidence's largest value ([`Threshold::Relative`]),
//!    which removes the diffuse part; an absolute value can be given.
//!
//! # Interpolation onto the grid
//! The grid is `grid x grid` cells over the bounding box of the lobe
//! samples (those `>= t`), widened by one sample spacing `h` on each side;
//! `h` is the median distance from a lobe sample to its nearest other
//! sample of the incidence. The value at a cell centre is the
//! inverse-distance-weighted mean (weights `1 / d^2`) of the `k` nearest
//! samples of the incidence (all of them, below the threshold too, so the
//! lobe's edge falls off as the data does) within the radius `R = 2.5 h`;
//! a sample closer than `1e-12 h` gives its own value; a cell with no
//! sample within `R` has no data and counts as 0. Inverse-distance
//! weighting needs no triangulation, never overshoots the data (each value
//! is a convex combination of sample values), and the radius keeps holes
//! in the data from being bridged. Cells below `t` are then set to 0, and
//! by default only the 4-connected region of cells `>= t` that contains
//! the grid maximum is kept (the lobe proper; the number of regions is
//! reported, more than one flags a lobe that is not unimodal, as the
//! paper's orange sample at grazing incidence).
//!
//! # Quadrature
//! Midpoint rule on the grid: `integral g f dx dy ~ sum_cells g(c) f(c) hx hy`
//! at the cell centres `c`. The cell area cancels in the normalised
//! moments; [`LobeMoments::mass`] keeps it.

use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::{FitSettings, Selection};
use ratbrdf_eval::Parametrization;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Where the lobe ends: samples and grid cells below the threshold are not
/// part of it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Threshold {
    /// A fraction of the incidence's largest sample value, in `[0, 1)`.
    Relative(f64),
    /// An absolute value in the data's unit, `>= 0`.
    Absolute(f64),
}

impl Default for Threshold {
    /// 10% of the incidence's maximum.
    fn default() -> Self {
        Threshold::Relative(0.1)
    }
}

/// Settings of a moment analysis, with documented defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MomentSettings {
    /// Parametrization whose 2nd and 3rd coordinates form the plane: back,
    /// light-view or native. Default: back.
    pub parametrization: Parametrization,
    /// Lobe threshold. Default: 10% of the incidence's maximum.
    pub threshold: Threshold,
    /// Cells per axis of the integration grid. Default: 128.
    pub grid: usize,
    /// Nearest samples in the inverse-distance mean. Default: 8.
    pub neighbours: usize,
    /// Search radius of the interpolation in sample spacings. Default: 2.5.
    pub radius_factor: f64,
    /// Keep only the natural retro half (`tv cos dphi >= 0` in the files'
    /// coordinates). Default: true.
    pub retro_half: bool,
    /// Keep only the connected region of the grid maximum. Default: true.
    pub connected: bool,
    /// Output channel analysed. Default: 0.
    pub channel: usize,
}

impl Default for MomentSettings {
    fn default() -> Self {
        MomentSettings {
            parametrization: Parametrization::Back,
            threshold: Threshold::default(),
            grid: 128,
            neighbours: 8,
            radius_factor: 2.5,
            retro_half: true,
            connected: true,
            channel: 0,
        }
    }
}

impl MomentSettings {
    /// Checks ranges; called by [`moments`].
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Settings(m));
        match self.parametrization {
            Parametrization::Back | Parametrization::LightView | Parametrization::Native => {}
            p => {
                return bad(format!(
                    "moment analysis needs a projected parametrization with the incidence first (back, light-view, native), got {}",
                    p.cli_name()
                ))
            }
        }
        match self.threshold {
            Threshold::Relative(f) if !(0.0..1.0).contains(&f) => {
                return bad(format!("relative threshold must be in [0, 1), got {f}"))
            }
            Threshold::Absolute(v) if !(v.is_finite() && v >= 0.0) => {
                return bad(format!("absolute threshold must be finite and >= 0, got {v}"))
            }
            _ => {}
        }
        if !(4..=4096).contains(&self.grid) {
            return bad(format!("grid must have 4 to 4096 cells per axis, got {}", self.grid));
        }
        if self.neighbours == 0 {
            return bad("the interpolation needs at least one neighbour".into());
        }
        if !(self.radius_factor.is_finite() && self.radius_factor > 0.0) {
            return bad(format!("radius factor must be > 0, got {}", self.radius_factor));
        }
        Ok(())
    }
}

/// Values on a regular grid of cells; cell `(i, j)` has its centre at
/// `(x0 + (i + 1/2) hx, y0 + (j + 1/2) hy)` and value `values[j nx + i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// Left edge of the grid.
    pub x0: f64,
    /// Bottom edge of the grid.
    pub y0: f64,
    /// Cell width.
    pub hx: f64,
    /// Cell height.
    pub hy: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Row-major values, `ny` rows of `nx`.
    pub values: Vec<f64>,
}

impl Field {
    /// Centre of cell `(i, j)`.
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        (self.x0 + (i as f64 + 0.5) * self.hx, self.y0 + (j as f64 + 0.5) * self.hy)
    }
}

/// Moments of one lobe (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LobeMoments {
    /// `|f| = integral f dx dy` (midpoint rule).
    pub mass: f64,
    /// Mean x.
    pub mx: f64,
    /// Mean y.
    pub my: f64,
    /// Variance along x, `mu_20`.
    pub s2x: f64,
    /// Variance along y, `mu_02`.
    pub s2y: f64,
    /// Covariance `mu_11`.
    pub cxy: f64,
    /// Fourth central moment along x, `mu_40`.
    pub mu40: f64,
    /// Fourth central moment along y, `mu_04`.
    pub mu04: f64,
    /// Kurtosis along x, `mu_40 / s2x^2` (3 for a Gaussian).
    pub kurtosis_x: f64,
    /// Kurtosis along y, `mu_04 / s2y^2`.
    pub kurtosis_y: f64,
    /// Larger eigenvalue of the covariance matrix.
    pub eig_max: f64,
    /// Smaller eigenvalue of the covariance matrix.
    pub eig_min: f64,
    /// Direction of the major axis from the x axis, radians in `(-pi/2, pi/2]`.
    pub axis_angle: f64,
    /// The paper's anisotropy ratio from the axis variances.
    pub r_axis: f64,
    /// Anisotropy ratio from the covariance eigenvalues.
    pub r_eig: f64,
}

/// Moments of a gridded lobe by the midpoint rule; `None` when the field
/// has no positive mass. Negative and non-finite values count as 0.
pub fn field_moments(f: &Field) -> Option<LobeMoments> {
    let w = |k: usize| {
        let v = f.values[k];
        if v.is_finite() && v > 0.0 {
            v
        } else {
            0.0
        }
    };
    let cells = || (0..f.ny).flat_map(move |j| (0..f.nx).map(move |i| (i, j)));
    let (mut m0, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (i, j) in cells() {
        let v = w(j * f.nx + i);
        let (x, y) = f.centre(i, j);
        m0 += v;
        sx += v * x;
        sy += v * y;
    }
    if m0 <= 0.0 {
        return None;
    }
    let (mx, my) = (sx / m0, sy / m0);
    let (mut s2x, mut s2y, mut cxy, mut mu40, mut mu04) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, j) in cells() {
        let v = w(j * f.nx + i);
        let (x, y) = f.centre(i, j);
        let (dx, dy) = (x - mx, y - my);
        s2x += v * dx * dx;
        s2y += v * dy * dy;
        cxy += v * dx * dy;
        mu40 += v * dx.powi(4);
        mu04 += v * dy.powi(4);
    }
    let (s2x, s2y, cxy, mu40, mu04) = (s2x / m0, s2y / m0, cxy / m0, mu40 / m0, mu04 / m0);
    let mean = 0.5 * (s2x + s2y);
    let d = (0.5 * (s2x - s2y)).hypot(cxy);
    let (eig_max, eig_min) = (mean + d, (mean - d).max(0.0));
    let ratio = |hi: f64, lo: f64| if hi > 0.0 { (hi - lo) / hi } else { 0.0 };
    let kurt = |m4: f64, s2: f64| if s2 > 0.0 { m4 / (s2 * s2) } else { f64::NAN };
    Some(LobeMoments {
        mass: m0 * f.hx * f.hy,
        mx,
        my,
        s2x,
        s2y,
        cxy,
        mu40,
        mu04,
        kurtosis_x: kurt(mu40, s2x),
        kurtosis_y: kurt(mu04, s2y),
        eig_max,
        eig_min,
        axis_angle: 0.5 * (2.0 * cxy).atan2(s2x - s2y),
        r_axis: ratio(s2x.max(s2y), s2x.min(s2y)),
        r_eig: ratio(eig_max, eig_min),
    })
}

/// How the analysis of one incidence turned out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MomentStatus {
    /// Moments computed.
    Ok,
    /// Fewer than 3 samples at or above the threshold (or all at one point).
    TooFewSamples,
    /// The gridded lobe has no positive mass.
    EmptyLobe,
}

/// The integration grid of one incidence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridBox {
    /// Left edge.
    pub x_min: f64,
    /// Right edge.
    pub x_max: f64,
    /// Bottom edge.
    pub y_min: f64,
    /// Top edge.
    pub y_max: f64,
    /// Cells per axis.
    pub cells: usize,
}

/// The analysis of one incidence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IncidenceMoments {
    /// Incidence `tl`, radians (mean over its samples).
    pub theta_l: f64,
    /// Incidence in degrees.
    pub theta_l_deg: f64,
    /// Samples of the incidence (after the selection).
    pub samples: usize,
    /// Samples at or above the threshold.
    pub lobe_samples: usize,
    /// Largest sample value of the incidence.
    pub peak: f64,
    /// Threshold value in force.
    pub threshold: f64,
    /// Sample spacing `h` (median nearest-neighbour distance of the lobe samples).
    pub spacing: f64,
    /// Interpolation radius `R`.
    pub radius: f64,
    /// Integration grid (absent when there were too few lobe samples).
    pub grid: Option<GridBox>,
    /// Grid cells in the lobe (non-zero after thresholding).
    pub lobe_cells: usize,
    /// Connected regions of cells at or above the threshold (1 for a unimodal lobe).
    pub regions: usize,
    /// Outcome.
    pub status: MomentStatus,
    /// Moments, when `status` is `Ok`.
    pub moments: Option<LobeMoments>,
}

/// Result of [`moments`]: one entry per incidence, in increasing `tl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MomentReport {
    /// Data source.
    pub source: String,
    /// Settings used.
    pub settings: MomentSettings,
    /// Names of the planar coordinates `(x, y)`.
    pub coords: [String; 2],
    /// Per incidence.
    pub incidences: Vec<IncidenceMoments>,
}

/// Moment analysis of `data` per incidence (module docs).
///
/// `Err` for invalid settings (including a channel the data does not have)
/// or a selection that keeps no sample; an incidence whose lobe cannot be
/// analysed has a status other than `Ok`.
pub fn moments(data: &Dataset, s: &MomentSettings) -> Result<MomentReport> {
    s.validate()?;
    data.require_directions("the moment analysis of lobes per incidence")?;
    if s.channel >= data.nout {
        return Err(Error::Settings(format!("channel {} does not exist: the data has {}", s.channel, data.nout)));
    }
    let fs = FitSettings {
        parametrization: s.parametrization,
        selection: Selection { retro_half: s.retro_half, ..Selection::default() },
        ..FitSettings::default()
    };
    let sel = crate::fit::select(data, &fs)?.data;
    let tl: Vec<f64> = (0..sel.len()).map(|i| sel.xi(i)[0]).collect();
    let names = s.parametrization.coord_names();
    let incidences = super::group_incidences(&tl)
        .into_iter()
        .map(|(t, idx)| {
            let pts: Vec<[f64; 2]> = idx.iter().map(|&i| [sel.xi(i)[1], sel.xi(i)[2]]).collect();
            let vals: Vec<f64> = idx.iter().map(|&i| sel.yi(i, s.channel)).collect();
            analyse_incidence(t, &pts, &vals, s)
        })
        .collect();
    Ok(MomentReport {
        source: data.source.display().to_string(),
        settings: s.clone(),
        coords: [names[1].to_string(), names[2].to_string()],
        incidences,
    })
}

/// Uniform bins over a point set, for radius queries.
struct Bins {
    x0: f64,
    y0: f64,
    h: f64,
    nx: usize,
    ny: usize,
    start: Vec<usize>,
    idx: Vec<usize>,
}

impl Bins {
    fn new(pts: &[[f64; 2]], h: f64) -> Bins {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in pts {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        if pts.is_empty() {
            (x0, x1, y0, y1) = (0.0, 0.0, 0.0, 0.0);
        }
        // At most about 4 million bins: widen them if the extent is large.
        let mut h = h.max(1e-300);
        while ((x1 - x0) / h + 1.0) * ((y1 - y0) / h + 1.0) > 4.0e6 {
            h *= 2.0;
        }
        let nx = ((x1 - x0) / h) as usize + 1;
        let ny = ((y1 - y0) / h) as usize + 1;
        let cell = |p: &[f64; 2]| {
            let i = (((p[0] - x0) / h) as usize).min(nx - 1);
            let j = (((p[1] - y0) / h) as usize).min(ny - 1);
            j * nx + i
        };
        let mut count = vec![0usize; nx * ny + 1];
        for p in pts {
            count[cell(p) + 1] += 1;
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let mut fill = count.clone();
        let mut idx = vec![0; pts.len()];
        for (n, p) in pts.iter().enumerate() {
            let c = cell(p);
            idx[fill[c]] = n;
            fill[c] += 1;
        }
        Bins { x0, y0, h, nx, ny, start: count, idx }
    }

    /// Calls `f(index, squared distance)` for every point within `r` of `q`.
    fn within(&self, pts: &[[f64; 2]], q: [f64; 2], r: f64, mut f: impl FnMut(usize, f64)) {
        let range = |c: f64, o: f64, n: usize| {
            let lo = ((c - r - o) / self.h).floor();
            let hi = ((c + r - o) / self.h).floor();
            if hi < 0.0 || lo > (n - 1) as f64 {
                None
            } else {
                Some((lo.max(0.0) as usize, (hi as usize).min(n - 1)))
            }
        };
        let (Some((i0, i1)), Some((j0, j1))) = (range(q[0], self.x0, self.nx), range(q[1], self.y0, self.ny)) else {
            return;
        };
        let r2 = r * r;
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = j * self.nx + i;
                for &n in &self.idx[self.start[c]..self.start[c + 1]] {
                    let (dx, dy) = (pts[n][0] - q[0], pts[n][1] - q[1]);
                    let d2 = dx * dx + dy * dy;
                    if d2 <= r2 {
                        f(n, d2);
                    }
                }
            }
        }
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// The analysis of one incidence from its planar points and values.
fn analyse_incidence(theta_l: f64, pts: &[[f64; 2]], vals: &[f64], s: &MomentSettings) -> IncidenceMoments {
    let peak = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let thr = match s.threshold {
        Threshold::Relative(f) => f * peak.max(0.0),
        Threshold::Absolute(v) => v,
    };
    let lobe: Vec<usize> = (0..pts.len()).filter(|&i| vals[i] >= thr && vals[i] > 0.0).collect();
    let mut out = IncidenceMoments {
        theta_l,
        theta_l_deg: theta_l.to_degrees(),
        samples: pts.len(),
        lobe_samples: lobe.len(),
        peak,
        threshold: thr,
        spacing: f64::NAN,
        radius: f64::NAN,
        grid: None,
        lobe_cells: 0,
        regions: 0,
        status: MomentStatus::TooFewSamples,
        moments: None,
    };
    if lobe.len() < 3 {
        return out;
    }
    // Sample spacing: median nearest-neighbour distance of the lobe samples.
    let (mut bx0, mut bx1, mut by0, mut by1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in pts {
        bx0 = bx0.min(p[0]);
        bx1 = bx1.max(p[0]);
        by0 = by0.min(p[1]);
        by1 = by1.max(p[1]);
    }
    let h0 = (((bx1 - bx0).max(1e-12) * (by1 - by0).max(1e-12)) / pts.len() as f64).sqrt();
    let coarse = Bins::new(pts, h0);
    let tiny = 1e-12 * h0;
    let nn: Vec<f64> = lobe
        .iter()
        .filter_map(|&i| {
            let mut r = h0;
            for _ in 0..12 {
                let mut best = f64::INFINITY;
                coarse.within(pts, pts[i], r, |n, d2| {
                    if n != i && d2 > tiny * tiny {
                        best = best.min(d2);
                    }
                });
                if best.is_finite() {
                    return Some(best.sqrt());
                }
                r *= 2.0;
            }
            None
        })
        .collect();
    let Some(h) = median(nn).filter(|h| *h > 0.0) else {
        return out;
    };
    let radius = s.radius_factor * h;
    out.spacing = h;
    out.radius = radius;
    // Grid over the lobe's bounding box, widened by one spacing.
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &i in &lobe {
        x0 = x0.min(pts[i][0]);
        x1 = x1.max(pts[i][0]);
        y0 = y0.min(pts[i][1]);
        y1 = y1.max(pts[i][1]);
    }
    let (x0, x1, y0, y1) = (x0 - h, x1 + h, y0 - h, y1 + h);
    let n = s.grid;
    out.grid = Some(GridBox { x_min: x0, x_max: x1, y_min: y0, y_max: y1, cells: n });
    let bins = Bins::new(pts, radius);
    let mut field =
        Field { x0, y0, hx: (x1 - x0) / n as f64, hy: (y1 - y0) / n as f64, nx: n, ny: n, values: vec![0.0; n * n] };
    let mut near: Vec<(f64, usize)> = Vec::with_capacity(64);
    for j in 0..n {
        for i in 0..n {
            let (cx, cy) = field.centre(i, j);
            near.clear();
            bins.within(pts, [cx, cy], radius, |k, d2| near.push((d2, k)));
            if near.is_empty() {
                continue;
            }
            near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            near.truncate(s.neighbours);
            let v = if near[0].0 <= (1e-12 * h) * (1e-12 * h) {
                vals[near[0].1]
            } else {
                let (mut sw, mut swv) = (0.0, 0.0);
                for &(d2, k) in &near {
                    sw += 1.0 / d2;
                    swv += vals[k] / d2;
                }
                swv / sw
            };
            field.values[j * n + i] = if v >= thr && v > 0.0 { v } else { 0.0 };
        }
    }
    // Connected regions of cells above the threshold (4-neighbourhood).
    let mut label = vec![0usize; n * n];
    let mut regions = 0;
    let mut stack = vec![];
    for start in 0..n * n {
        if field.values[start] <= 0.0 || label[start] != 0 {
            continue;
        }
        regions += 1;
        label[start] = regions;
        stack.push(start);
        while let Some(c) = stack.pop() {
            let (i, j) = (c % n, c / n);
            let mut visit = |k: usize| {
                if field.values[k] > 0.0 && label[k] == 0 {
                    label[k] = regions;
                    stack.push(k);
                }
            };
            if i > 0 {
                visit(c - 1);
            }
            if i + 1 < n {
                visit(c + 1);
            }
            if j > 0 {
                visit(c - n);
            }
            if j + 1 < n {
                visit(c + n);
            }
        }
    }
    out.regions = regions;
    if s.connected && regions > 1 {
        let top = (0..n * n)
            .max_by(|&a, &b| field.values[a].total_cmp(&field.values[b]).then(b.cmp(&a)))
            .expect("non-empty grid");
        let keep = label[top];
        for (v, l) in field.values.iter_mut().zip(&label) {
            if *l != keep {
                *v = 0.0;
            }
        }
    }
    out.lobe_cells = field.values.iter().filter(|v| **v > 0.0).count();
    out.moments = field_moments(&field);
    out.status = if out.moments.is_some() { MomentStatus::Ok } else { MomentStatus::EmptyLobe };
    out
}

/// Writes an SVG plot of the anisotropy ratio against the incidence, one
/// pair of curves per report (like the paper's Figure 6): `r_axis` (the
/// paper's, solid line, circles) and `r_eig` (dashed line, squares). Back
/// is red, light-view green, native blue. Incidences without moments are
/// left out of the curves. Written through [`crate::io::write_atomic`].
pub fn write_figure6_svg(path: &Path, reports: &[MomentReport], title: &str) -> Result<()> {
    let svg = figure6_svg(reports, title).map_err(|msg| Error::Encode { path: path.into(), msg })?;
    crate::io::write_bytes_atomic(path, svg.as_bytes())
}

/// The SVG text of [`write_figure6_svg`].
pub fn figure6_svg(reports: &[MomentReport], title: &str) -> std::result::Result<String, String> {
    use plotters::prelude::*;
    /// Name, colour, `r_axis` points, `r_eig` points.
    type Curve = (String, RGBColor, Vec<(f64, f64)>, Vec<(f64, f64)>);
    let curves: Vec<Curve> = reports
        .iter()
        .map(|r| {
            let color = match r.settings.parametrization {
                Parametrization::Back => RGBColor(200, 30, 30),
                Parametrization::LightView => RGBColor(30, 150, 50),
                _ => RGBColor(40, 60, 200),
            };
            let pts = |f: &dyn Fn(&LobeMoments) -> f64| {
                r.incidences.iter().filter_map(|i| i.moments.as_ref().map(|m| (i.theta_l_deg, f(m)))).collect()
            };
            (r.settings.parametrization.cli_name().to_string(), color, pts(&|m| m.r_axis), pts(&|m| m.r_eig))
        })
        .collect();
    let xs: Vec<f64> = curves.iter().flat_map(|c| c.2.iter().map(|p| p.0)).collect();
    let (xmin, xmax) = if xs.is_empty() {
        (0.0, 90.0)
    } else {
        let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        ((lo - 5.0).max(0.0), (hi + 5.0).min(90.0).max(lo + 1.0))
    };
    let mut buf = String::new();
    {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let root = SVGBackend::with_string(&mut buf, (720, 460)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(14)
            .x_label_area_size(42)
            .y_label_area_size(52)
            .build_cartesian_2d(xmin..xmax, 0.0f64..1.0f64)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("incidence theta_l (degrees)")
            .y_desc("anisotropy r = (s2max - s2min) / s2max")
            .draw()
            .map_err(|x| e(&x))?;
        for (name, color, axis, eig) in &curves {
            let c = *color;
            chart
                .draw_series(LineSeries::new(axis.iter().copied(), c.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(format!("{name}: axis variances (paper)"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart.draw_series(axis.iter().map(|&p| Circle::new(p, 4, c.filled()))).map_err(|x| e(&x))?;
            chart
                .draw_series(DashedLineSeries::new(eig.iter().copied(), 6, 4, c.stroke_width(1)))
                .map_err(|x| e(&x))?
                .label(format!("{name}: covariance eigenvalues"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(1)));
            chart
                .draw_series(
                    eig.iter().map(|&(x, y)| {
                        EmptyElement::at((x, y)) + Rectangle::new([(-3, -3), (3, 3)], c.stroke_width(1))
                    }),
                )
                .map_err(|x| e(&x))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// A Dataset in the back parametrization holding a Gaussian lobe at each
    /// incidence, on a jittered grid (deterministic), plus a diffuse floor.
    fn gaussian_data(sx: f64, sy: f64, angle: f64, floor: f64) -> Dataset {
        let (c, s) = (angle.cos(), angle.sin());
        let mut x = vec![];
        let mut y = vec![];
        let mut lines = vec![];
        let n = 81;
        for (k, tl) in [0.26, 0.52, 1.05].into_iter().enumerate() {
            for i in 0..n {
                for j in 0..n {
                    // Deterministic jitter: scattered, not on the integration grid.
                    let jx = (((i * 7 + j * 13 + k) % 11) as f64 / 11.0 - 0.5) * 0.3;
                    let jy = (((i * 5 + j * 3 + 2 * k) % 7) as f64 / 7.0 - 0.5) * 0.3;
                    let u = -0.6 + 1.2 * (i as f64 + 0.5 + jx) / n as f64;
                    let v = -0.6 + 1.2 * (j as f64 + 0.5 + jy) / n as f64;
                    let (a, b) = (c * u + s * v, -s * u + c * v);
                    let g = 10.0 * (-0.5 * (a * a / (sx * sx) + b * b / (sy * sy))).exp();
                    x.extend_from_slice(&[tl, u, v]);
                    y.push(g + floor);
                    lines.push(lines.len() + 1);
                }
            }
        }
        Dataset {
            source: PathBuf::from("synthetic"),
            param: Parametrization::Back,
            nout: 1,
            x,
            y,
            bounds: None,
            lines,
            param_out: None,
            meta: vec![],
        }
    }

    fn settings(threshold: Threshold) -> MomentSettings {
        MomentSettings { threshold, retro_half: false, ..MomentSettings::default() }
    }

    #[test]
    fn isotropic_gaussian() {
        let d = gaussian_data(0.1, 0.1, 0.0, 0.0);
        let r = moments(&d, &settings(Threshold::Relative(0.001))).unwrap();
        assert_eq!(r.incidences.len(), 3);
        for inc in &r.incidences {
            let m = inc.moments.as_ref().unwrap();
            assert_eq!(inc.status, MomentStatus::Ok);
            assert_eq!(inc.regions, 1);
            // Truncation at 0.1% of the peak keeps 99.3% of the variance.
            assert!((m.s2x / 0.01 - 0.993).abs() < 0.03, "{m:?}");
            assert!((m.s2y / 0.01 - 0.993).abs() < 0.03, "{m:?}");
            assert!(m.mx.abs() < 2e-3 && m.my.abs() < 2e-3);
            assert!(m.r_axis < 0.03 && m.r_eig < 0.03, "{m:?}");
            assert!(m.cxy.abs() < 1e-2 * m.s2x);
            // Mass of 10 exp(-r^2 / 2 s^2): 2 pi s^2 10.
            assert!((m.mass / (2.0 * std::f64::consts::PI * 0.01 * 10.0) - 1.0).abs() < 0.03);
            // Truncated Gaussian: kurtosis a little below 3.
            assert!(m.kurtosis_x > 2.6 && m.kurtosis_x < 3.1, "{m:?}");
        }
    }

    #[test]
    fn anisotropic_gaussian_and_threshold_removes_floor() {
        // s2x = 0.01, s2y = 0.0025: r = 0.75, on top of a diffuse floor
        // that the default 10% threshold removes.
        let d = gaussian_data(0.1, 0.05, 0.0, 0.2);
        let r = moments(&d, &settings(Threshold::Absolute(0.2 + 0.01))).unwrap();
        for inc in &r.incidences {
            let m = inc.moments.as_ref().unwrap();
            // The floor under the lobe (0.2) adds a little mass inside the cut.
            assert!((m.r_axis - 0.75).abs() < 0.03, "{m:?}");
            assert!((m.r_eig - m.r_axis).abs() < 1e-3);
        }
        let r = moments(&d, &MomentSettings { retro_half: false, ..MomentSettings::default() }).unwrap();
        for inc in &r.incidences {
            let m = inc.moments.as_ref().unwrap();
            assert!((inc.threshold - 1.02).abs() < 0.01);
            assert!(m.r_axis > 0.7 && m.r_axis < 0.8, "{m:?}");
        }
    }

    #[test]
    fn rotated_lobe_covariance() {
        let (a, sx, sy) = (0.5f64, 0.1f64, 0.05f64);
        let d = gaussian_data(sx, sy, a, 0.0);
        let r = moments(&d, &settings(Threshold::Relative(0.001))).unwrap();
        let k = 0.993;
        let (l1, l2) = (sx * sx * k, sy * sy * k);
        let (c, s) = (a.cos(), a.sin());
        let want_sx = c * c * l1 + s * s * l2;
        let want_sy = s * s * l1 + c * c * l2;
        let want_cxy = c * s * (l1 - l2);
        for inc in &r.incidences {
            let m = inc.moments.as_ref().unwrap();
            assert!((m.s2x / want_sx - 1.0).abs() < 0.04, "{m:?}");
            assert!((m.s2y / want_sy - 1.0).abs() < 0.04, "{m:?}");
            assert!((m.cxy / want_cxy - 1.0).abs() < 0.04, "{m:?} {want_cxy}");
            assert!((m.axis_angle - a).abs() < 0.02, "{m:?}");
            assert!((m.r_eig - 0.75).abs() < 0.03, "{m:?}");
            assert!(m.r_axis < m.r_eig - 0.1);
        }
    }

    #[test]
    fn field_moments_exact_on_grid() {
        // Two unit cells at x = 0.5 and 1.5: mean 1, variance 0.25, mu40 1/16.
        let f = Field { x0: 0.0, y0: 0.0, hx: 1.0, hy: 1.0, nx: 2, ny: 1, values: vec![1.0, 1.0] };
        let m = field_moments(&f).unwrap();
        assert_eq!((m.mx, m.my, m.s2x, m.s2y, m.mu40, m.mass), (1.0, 0.5, 0.25, 0.0, 0.0625, 2.0));
        assert_eq!(m.r_axis, 1.0);
        assert!(field_moments(&Field { values: vec![0.0, -1.0], ..f }).is_none());
    }

    #[test]
    fn two_lobes_and_bad_settings() {
        let mut d = gaussian_data(0.05, 0.05, 0.0, 0.0);
        // A second, smaller lobe at (0.4, 0.4).
        for i in 0..d.len() {
            let (u, v) = (d.x[3 * i + 1] - 0.4, d.x[3 * i + 2] - 0.4);
            d.y[i] += 5.0 * (-0.5 * (u * u + v * v) / 0.0025).exp();
        }
        let r = moments(&d, &settings(Threshold::Relative(0.1))).unwrap();
        for inc in &r.incidences {
            assert_eq!(inc.regions, 2);
            let m = inc.moments.as_ref().unwrap();
            assert!(m.mx.abs() < 5e-3 && m.r_eig < 0.05, "connected region of the peak only: {m:?}");
        }
        let all = moments(&d, &MomentSettings { connected: false, ..settings(Threshold::Relative(0.1)) }).unwrap();
        assert!(all.incidences[0].moments.as_ref().unwrap().mx > 0.05);
        for bad in [
            MomentSettings { parametrization: Parametrization::Rusinkiewicz, ..MomentSettings::default() },
            MomentSettings { threshold: Threshold::Relative(1.0), ..MomentSettings::default() },
            MomentSettings { grid: 2, ..MomentSettings::default() },
            MomentSettings { channel: 1, ..MomentSettings::default() },
        ] {
            assert!(moments(&d, &bad).is_err());
        }
        let svg = figure6_svg(&[r], "test").unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("axis variances"));
    }
}
