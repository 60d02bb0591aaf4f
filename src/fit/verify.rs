//! The post-fit check: a model, as a renderer will evaluate it, against every
//! selected sample, a grid over the domain box, and the positivity
//! certificate of each denominator. Nothing is trusted from the solver.

use super::outcome::Verification;
use super::poles::certify;
use super::prepared::grid_points;
use super::tolerances::{grid_within, DEFAULT_CELL_BUDGET, MAX_GRID_POINTS};
use crate::data::Dataset;
use ratbrdf_eval::Model;

/// Checks `model` against the samples of `data` (in the model's
/// parametrization) and their segments `segs[c] = (lo, hi)`, through the
/// renderer's evaluator, `Q` on a `grid^dim` grid over the domain box (fewer
/// points per dimension when that exceeds [`MAX_GRID_POINTS`]), and
/// the positivity certificate of each denominator, and the certificate
/// that each numerator is non-negative ([`Verification::nonnegativity`]).
pub fn verify(model: &Model, data: &Dataset, segs: &[(Vec<f64>, Vec<f64>)], grid: usize) -> Verification {
    verify_excluding(model, data, segs, grid, &[])
}

/// [`verify`] with the outliers of a budget left out: `excluded[c][i]`
/// (missing entries count as false) takes sample `i` of channel `c` out of
/// the sample check and the errors; [`Verification::excluded`] counts them.
pub fn verify_excluding(
    model: &Model,
    data: &Dataset,
    segs: &[(Vec<f64>, Vec<f64>)],
    grid: usize,
    excluded: &[Vec<bool>],
) -> Verification {
    let ev = model.evaluator();
    let dim = model.dim();
    let mut outside = 0;
    let mut skipped = 0;
    let mut linf = vec![];
    let mut l2 = vec![];
    for (c, (lo, hi)) in segs.iter().enumerate() {
        let mut m: f64 = 0.0;
        let mut s2 = 0.0;
        let mut kept = 0usize;
        for i in 0..data.len() {
            if excluded.get(c).and_then(|e| e.get(i)).copied().unwrap_or(false) {
                skipped += 1;
                continue;
            }
            kept += 1;
            let (p, q) = ev.parts_coords(c, data.xi(i));
            let f = p / q;
            if !(q > 0.0 && f >= lo[i] && f <= hi[i]) {
                outside += 1;
            }
            let e = f - data.yi(i, c);
            m = m.max(e.abs());
            s2 += e * e;
        }
        linf.push(m);
        l2.push((s2 / kept.max(1) as f64).sqrt());
    }
    let pts = grid_points(dim, grid_within(dim, grid, MAX_GRID_POINTS));
    let mut x = vec![0.0; dim];
    let mut qmin = f64::INFINITY;
    for c in 0..model.channels.len() {
        let s = model.channels[c].q.abs_sum();
        for g in pts.chunks(dim) {
            model.domain.from_unit(g, &mut x);
            let (_, q) = ev.parts_unit(c, &x);
            qmin = qmin.min(q / s);
        }
    }
    let positivity = model.channels.iter().map(|c| certify(model.basis, &c.q, dim, DEFAULT_CELL_BUDGET)).collect();
    let nonnegativity = model.channels.iter().map(|c| certify(model.basis, &c.p, dim, DEFAULT_CELL_BUDGET)).collect();
    Verification {
        samples: data.len(),
        outside,
        excluded: skipped,
        q_min_rel: qmin,
        positivity,
        nonnegativity,
        linf,
        l2,
    }
}

/// `data` with its measured values replaced by the model's at every sample
/// (coordinates as the file gives them; each sample converted to the model's
/// parametrization to evaluate), and without interval bounds: the data file
/// ALTA's `brdf2data --data-file` writes for a function.
pub fn model_values(model: &Model, data: &Dataset) -> Dataset {
    let ev = model.evaluator();
    let conv = data.to_param(model.parametrization);
    let nout = model.channels.len();
    let mut out = data.clone();
    out.nout = nout;
    out.bounds = None;
    out.y = Vec::with_capacity(conv.len() * nout);
    for i in 0..conv.len() {
        for c in 0..nout {
            let (p, q) = ev.parts_coords(c, conv.xi(i));
            out.y.push(p / q);
        }
    }
    out
}

/// Relative slack of the domain-box test in [`data_warnings`]: the box is
/// the fitted samples' bounding box, and the same samples read back from a
/// text file differ from it in the last printed digits (files round angles
/// to 8 or more digits, so 1e-7 of the axis range is far above that noise
/// and far below any real departure).
const DOMAIN_SLACK: f64 = 1e-7;

/// What makes a check of `model` against `data` (already in the model's
/// parametrization) misleading, as sentences: samples outside the model's
/// domain box (where it extrapolates and `Q > 0` is not proven), and a data
/// unit (`#PARAM_OUT`) that is not the model's output unit.
pub fn data_warnings(model: &Model, data: &Dataset) -> Vec<String> {
    let mut w = vec![];
    let d = &model.domain;
    let dim = model.dim().min(data.nin());
    let mut outside = 0;
    let mut per_axis = vec![0usize; dim];
    for i in 0..data.len() {
        let x = data.xi(i);
        let mut out = false;
        for j in 0..dim {
            let slack = DOMAIN_SLACK * (d.max[j] - d.min[j]).abs().max(1e-300);
            if x[j] < d.min[j] - slack || x[j] > d.max[j] + slack {
                per_axis[j] += 1;
                out = true;
            }
        }
        outside += usize::from(out);
    }
    if outside > 0 {
        let names = model.parametrization.coord_names();
        let axes: Vec<String> = (0..dim)
            .filter(|&j| per_axis[j] > 0)
            .map(|j| {
                format!(
                    "{} {} outside [{:.4}, {:.4}]",
                    per_axis[j],
                    names.get(j).copied().unwrap_or("?"),
                    d.min[j],
                    d.max[j]
                )
            })
            .collect();
        w.push(format!(
            "{outside} of {} samples lie outside the model's domain box ({}): the model extrapolates there, \
             and Q > 0 is proven only on the box",
            data.len(),
            axes.join(", ")
        ));
    }
    if let Some(unit) = data.param_out.as_deref().and_then(ratbrdf_eval::OutputUnit::from_alta_name) {
        if unit != model.output {
            w.push(format!(
                "the data's values are {} (#PARAM_OUT {}) but the model's are {}: the comparison mixes the two \
                 (they differ by the cosine of the view angle)",
                unit_name(unit),
                data.param_out.as_deref().unwrap_or(""),
                unit_name(model.output)
            ));
        }
    }
    w
}

fn unit_name(u: ratbrdf_eval::OutputUnit) -> &'static str {
    match u {
        ratbrdf_eval::OutputUnit::InvSteradian => "f_r in 1/sr",
        ratbrdf_eval::OutputUnit::InvSteradianCosineFactor => "f_r cos(theta_v) in 1/sr",
    }
}

/// Relative tolerance of [`outlier_masks`]' match: the model stores the
/// coordinates and values in shortest round-trip form, so the same file
/// read the same way matches exactly; 1e-9 also matches a copy written
/// with 10 or more significant digits (ALTA text files carry 8 to 17).
const OUTLIER_MATCH_REL: f64 = 1e-9;

/// The outliers a model records (`meta` entries `outlier`, written by a
/// fit with an outlier budget; docs/format.md) found among the samples of
/// `data` (in the model's parametrization, as [`verify`] takes them): the
/// per-channel masks for [`verify_excluding`], the number of entries the
/// model lists and how many of them matched a sample. Entries that do not
/// parse are not counted as found.
pub fn outlier_masks(model: &Model, data: &Dataset) -> (Vec<Vec<bool>>, usize, usize) {
    let dim = data.nin();
    let mut masks = vec![vec![false; data.len()]; model.channels.len()];
    let close = |a: f64, b: f64| (a - b).abs() <= OUTLIER_MATCH_REL * (1.0 + a.abs().max(b.abs()));
    // Samples by their first coordinate, for a binary search.
    let mut order: Vec<usize> = (0..data.len()).collect();
    if dim > 0 {
        order.sort_by(|&a, &b| data.xi(a)[0].total_cmp(&data.xi(b)[0]).then(a.cmp(&b)));
    }
    let (mut listed, mut found) = (0, 0);
    for (_, v) in model.meta.iter().filter(|(k, _)| k == "outlier") {
        listed += 1;
        let nums: Vec<&str> = v.split_whitespace().collect();
        if nums.len() != dim + 3 || dim == 0 {
            continue;
        }
        let (Ok(c), Ok(x), Ok(y)) = (
            nums[0].parse::<usize>(),
            nums[2..2 + dim].iter().map(|t| t.parse::<f64>()).collect::<Result<Vec<f64>, _>>(),
            nums[2 + dim].parse::<f64>(),
        ) else {
            continue;
        };
        if c >= masks.len() {
            continue;
        }
        let from = order.partition_point(|&i| data.xi(i)[0] < x[0] - OUTLIER_MATCH_REL * (1.0 + x[0].abs()));
        let hit =
            order[from..].iter().take_while(|&&i| data.xi(i)[0] <= x[0] + OUTLIER_MATCH_REL * (1.0 + x[0].abs())).find(
                |&&i| !masks[c][i] && data.xi(i).iter().zip(&x).all(|(a, b)| close(*a, *b)) && close(data.yi(i, c), y),
            );
        if let Some(&i) = hit {
            masks[c][i] = true;
            found += 1;
        }
    }
    (masks, listed, found)
}
