//! From a dataset to what one channel's fit needs: the samples the selection
//! keeps (in the fitting parametrization), the degree caps the samples
//! support, and each sample's vertical segment.

use super::settings::{DegreeCaps, FitSettings, Tolerance};
use crate::data::Dataset;
use crate::error::{Error, Result};
use ratbrdf_eval::basis::MAX_DEGREE;
use ratbrdf_eval::Parametrization;
use std::borrow::Cow;

/// Selected samples of one dataset, in the fitting parametrization.
#[derive(Clone, Debug)]
pub struct Selected<'a> {
    /// Samples kept, in the fitting parametrization: the dataset itself
    /// (borrowed, not copied) when the selection keeps every sample in the
    /// dataset's own parametrization, as a MERL file's 1.46 M samples in
    /// Rusinkiewicz coordinates are.
    pub data: Cow<'a, Dataset>,
    /// Index in the original dataset of each kept sample.
    pub original: Vec<usize>,
}

/// Applies the selection of `settings` and converts to the fitting
/// parametrization; copies the samples only when it drops some or
/// converts them.
pub fn select<'a>(data: &'a Dataset, s: &FitSettings) -> Result<Selected<'a>> {
    if (data.param.is_raw() || s.parametrization.is_raw()) && data.param != s.parametrization {
        return Err(Error::Settings(format!(
            "{}: the data is in {} coordinates ({} inputs) but the fit asks for {} ({} inputs): raw coordinates \
             are fitted only as raw coordinates of their own dimension (--param raw)",
            data.source.display(),
            data.param.cli_name(),
            data.nin(),
            s.parametrization.cli_name(),
            s.parametrization.dim()
        )));
    }
    let convert = |p: Parametrization| if p == data.param { Cow::Borrowed(data) } else { Cow::Owned(data.to_param(p)) };
    let native = if s.selection.retro_half { Some(convert(Parametrization::Native)) } else { None };
    let fitp = convert(s.parametrization);
    let dim = s.parametrization.dim();
    let keep: Vec<usize> = (0..data.len())
        .filter(|&i| {
            if let Some(nat) = &native {
                if nat.xi(i)[1] < 0.0 {
                    return false;
                }
            }
            let x = fitp.xi(i);
            let inside = |corner: &Option<Vec<f64>>, ge: bool| {
                corner.as_ref().is_none_or(|c| (0..dim).all(|j| if ge { x[j] >= c[j] } else { x[j] <= c[j] }))
            };
            inside(&s.selection.min, true) && inside(&s.selection.max, false)
        })
        .collect();
    if keep.is_empty() {
        return Err(Error::Data { path: data.source.clone(), msg: "the selection keeps no sample".into() });
    }
    drop(native);
    if keep.len() == data.len() {
        return Ok(Selected { data: fitp, original: keep });
    }
    let mut kept = vec![false; data.len()];
    for &i in &keep {
        kept[i] = true;
    }
    Ok(Selected { data: Cow::Owned(fitp.filter(|i| kept[i])), original: keep })
}

/// Number of distinct values per dimension (values closer than 1e-9 of the
/// axis range count as one: the files round angles to 8 digits).
pub fn distinct_per_dim(data: &Dataset) -> Vec<usize> {
    let d = data.nin();
    (0..d)
        .map(|j| {
            let mut v: Vec<f64> = (0..data.len()).map(|i| data.xi(i)[j]).collect();
            v.sort_by(f64::total_cmp);
            let range = v.last().unwrap() - v[0];
            let eps = 1e-9 * range.max(1e-300);
            let mut count = 1;
            for w in v.windows(2) {
                if w[1] - w[0] > eps {
                    count += 1;
                }
            }
            count
        })
        .collect()
}

pub(crate) fn caps_for(sel: &Dataset, s: &FitSettings, notes: &mut Vec<String>) -> Vec<usize> {
    let distinct = distinct_per_dim(sel);
    let names = s.parametrization.coord_names();
    match &s.degree_caps {
        DegreeCaps::None => vec![MAX_DEGREE; sel.nin()],
        DegreeCaps::Manual(c) => c.clone(),
        DegreeCaps::Auto => distinct
            .iter()
            .enumerate()
            .map(|(j, &k)| {
                let cap = (k - 1).min(MAX_DEGREE);
                if cap < MAX_DEGREE {
                    notes.push(format!(
                        "degree in '{}' capped at {cap}: the samples take only {k} distinct values there",
                        names.get(j).copied().unwrap_or("?")
                    ));
                }
                cap
            })
            .collect(),
    }
}

/// Segments of channel `c` of the selected data: the file's intervals when
/// it has them and `s.tolerance.use_file_intervals`, else
/// [`Tolerance::segment`] of each value with half width `dt`, widened to
/// [`noise_widths`] with [`Tolerance::noise`].
pub fn segments(sel: &Dataset, c: usize, s: &FitSettings, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let n = sel.len();
    let mut lo = Vec::with_capacity(n);
    let mut hi = Vec::with_capacity(n);
    let tol = Tolerance { dt, ..s.tolerance.clone() };
    // Without a tolerance (dt infinite) the file's intervals do not apply either.
    let from_file = sel.bounds.is_some() && s.tolerance.use_file_intervals && dt.is_finite();
    let noise = match (&s.tolerance.noise, from_file) {
        (Some(nw), false) => noise_widths(sel, c, nw),
        _ => vec![],
    };
    for i in 0..n {
        let [l, h] = match &sel.bounds {
            // Intervals stored in the file are used as they are.
            Some(b) if from_file => b[i * sel.nout + c],
            _ => tol.segment_at_least(sel.yi(i, c), noise.get(i).copied().unwrap_or(0.0)),
        };
        lo.push(l);
        hi.push(h);
    }
    (lo, hi)
}

pub(crate) fn channel_name(data: &Dataset, c: usize) -> String {
    data.channel_name(c)
}

/// Per sample of channel `c`, `factor * |y_i - L_i|` with `L_i` the value at
/// the sample of a local linear least-squares fit through its
/// `nw.neighbours` nearest samples (refitted once without the worst of
/// them; [`super::settings::NoiseWidth`]): distances in the coordinates of
/// `sel` with every axis scaled by its range (an axis of one value counts
/// as 0), found with an R*-tree. Deterministic: ties in distance are broken
/// by sample index.
pub fn noise_widths(sel: &Dataset, c: usize, nw: &super::settings::NoiseWidth) -> Vec<f64> {
    use rstar::primitives::GeomWithData;
    let n = sel.len();
    let d = sel.nin().min(ratbrdf_eval::basis::MAX_DIM);
    let mut lo = [f64::INFINITY; ratbrdf_eval::basis::MAX_DIM];
    let mut hi = [f64::NEG_INFINITY; ratbrdf_eval::basis::MAX_DIM];
    for i in 0..n {
        for (j, &v) in sel.xi(i).iter().take(d).enumerate() {
            lo[j] = lo[j].min(v);
            hi[j] = hi[j].max(v);
        }
    }
    let point = |i: usize| {
        let mut p = [0.0; ratbrdf_eval::basis::MAX_DIM];
        for (j, &v) in sel.xi(i).iter().take(d).enumerate() {
            let r = hi[j] - lo[j];
            p[j] = if r > 0.0 { (v - lo[j]) / r } else { 0.0 };
        }
        p
    };
    let tree = rstar::RTree::bulk_load((0..n).map(|i| GeomWithData::new(point(i), i)).collect());
    let k = nw.neighbours.min(n.saturating_sub(1));
    let mut near: Vec<(f64, usize)> = Vec::with_capacity(k + 8);
    (0..n)
        .map(|i| {
            if k == 0 {
                return 0.0;
            }
            let q = point(i);
            near.clear();
            // Take every sample at the k-th distance too, then order by
            // (distance, index), so that ties do not depend on the tree.
            let mut kth = f64::INFINITY;
            for (g, d2) in tree.nearest_neighbor_iter_with_distance_2(q) {
                if g.data == i {
                    continue;
                }
                if near.len() >= k && d2 > kth {
                    break;
                }
                near.push((d2, g.data));
                if near.len() == k {
                    kth = d2;
                }
            }
            near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            near.truncate(k);
            let pts: Vec<([f64; ratbrdf_eval::basis::MAX_DIM], f64)> =
                near.iter().map(|&(_, j)| (point(j), sel.yi(j, c))).collect();
            nw.factor * (sel.yi(i, c) - local_prediction(&q, &pts, d)).abs()
        })
        .collect()
}

/// Ridge added to the slope terms of [`local_prediction`]'s normal
/// equations, relative to their trace: an axis on which the neighbours do
/// not vary (all at one incidence, the usual case on the shared files)
/// gets slope 0 instead of a singular system. 1e-9 is far below any real
/// spread of unit-scaled coordinates (the shared files' closest view
/// spacing, 0.003 rad over a 2.6 rad range, gives 1e-6 squared).
const LOCAL_RIDGE: f64 = 1e-9;

/// The value at `q` of the least-squares linear function of the first `d`
/// coordinates through `pts` (point, value), refitted once without the
/// point of largest residual when there are enough points, so that one
/// spike among the neighbours does not tilt the plane. With fewer than
/// `d + 2` points (no room for a slope and a check), their median.
fn local_prediction(q: &[f64], pts: &[([f64; ratbrdf_eval::basis::MAX_DIM], f64)], d: usize) -> f64 {
    use nalgebra::{DMatrix, DVector};
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let m = v.len();
        if m % 2 == 1 {
            v[m / 2]
        } else {
            0.5 * (v[m / 2 - 1] + v[m / 2])
        }
    };
    if pts.len() < d + 2 {
        return median(pts.iter().map(|p| p.1).collect());
    }
    let fit = |use_pt: &dyn Fn(usize) -> bool| -> Option<DVector<f64>> {
        let cols = d + 1;
        let mut ata = DMatrix::<f64>::zeros(cols, cols);
        let mut aty = DVector::<f64>::zeros(cols);
        let mut row = vec![0.0; cols];
        for (idx, (p, y)) in pts.iter().enumerate() {
            if !use_pt(idx) {
                continue;
            }
            row[0] = 1.0;
            for j in 0..d {
                // Centred on q: the intercept is the prediction.
                row[j + 1] = p[j] - q[j];
            }
            for a in 0..cols {
                aty[a] += row[a] * y;
                for b in 0..cols {
                    ata[(a, b)] += row[a] * row[b];
                }
            }
        }
        let trace: f64 = (1..cols).map(|a| ata[(a, a)]).sum();
        for a in 1..cols {
            ata[(a, a)] += LOCAL_RIDGE * trace.max(f64::MIN_POSITIVE);
        }
        ata.cholesky().map(|ch| ch.solve(&aty))
    };
    let Some(beta) = fit(&|_| true) else {
        return median(pts.iter().map(|p| p.1).collect());
    };
    let resid = |beta: &DVector<f64>, (p, y): &([f64; ratbrdf_eval::basis::MAX_DIM], f64)| {
        let mut v = beta[0];
        for j in 0..d {
            v += beta[j + 1] * (p[j] - q[j]);
        }
        (y - v).abs()
    };
    let worst = (0..pts.len()).max_by(|&a, &b| resid(&beta, &pts[a]).total_cmp(&resid(&beta, &pts[b])).then(b.cmp(&a)));
    match worst.and_then(|w| fit(&|idx| idx != w)) {
        Some(b) => b[0],
        None => beta[0],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::settings::NoiseWidth;

    /// Samples on a line (slope 1) in the second native coordinate, one of
    /// them a spike of +10.
    fn line_with_spike() -> Dataset {
        let n = 21;
        let x: Vec<f64> = (0..n).flat_map(|i| [0.5, i as f64 * 0.05, 0.0]).collect();
        let y: Vec<f64> = (0..n).map(|i| i as f64 * 0.05 + if i == 10 { 10.0 } else { 0.0 }).collect();
        Dataset {
            source: "line.dat".into(),
            param: ratbrdf_eval::Parametrization::Native,
            nout: 1,
            lines: (1..=n).collect(),
            x,
            y,
            bounds: None,
            param_out: None,
            meta: vec![],
        }
    }

    #[test]
    fn noise_widths_see_spikes_not_slopes() {
        let d = line_with_spike();
        let w = noise_widths(&d, 0, &NoiseWidth { neighbours: 4, factor: 1.0 });
        // The spike deviates by 10 from the median of its 4 neighbours (on the line).
        assert!((w[10] - 10.0).abs() < 1e-12, "{}", w[10]);
        // Inside the line, away from the spike, the neighbours' median is the
        // sample's own value (two on each side): no widening on a slope.
        for i in [3, 4, 16, 17] {
            assert!(w[i] < 1e-12, "sample {i}: {}", w[i]);
        }
        let w2 = noise_widths(&d, 0, &NoiseWidth { neighbours: 4, factor: 2.0 });
        assert!((w2[10] - 20.0).abs() < 1e-12);
        // The segments: at least dt, widened at the spike, capped by dt_max.
        let mut s = FitSettings::default();
        s.tolerance.dt = 0.1;
        s.tolerance.noise = Some(NoiseWidth { neighbours: 4, factor: 1.0 });
        let (lo, hi) = segments(&d, 0, &s, 0.1);
        assert!((hi[10] - lo[10] - 20.0).abs() < 1e-9 && (hi[3] - lo[3] - 0.2).abs() < 1e-12);
        s.tolerance.dt_max = Some(1.0);
        let (lo, hi) = segments(&d, 0, &s, 0.1);
        assert!((hi[10] - lo[10] - 2.0).abs() < 1e-9);
    }
}
