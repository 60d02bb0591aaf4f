//! Unit tests of the split's parts that need their private items.

use super::active_set::*;
use super::check::*;
use super::polish::*;
use crate::fit::l2::Whitening;
use crate::fit::prepared::Prepared;
use crate::fit::qp::{self, Limits, Precision};
use crate::fit::settings::QpSettings;
use crate::fit::tolerances::MAX_EVAL_CONDITION;
use ratbrdf_eval::basis::multi_indices;
use ratbrdf_eval::{Basis, Parametrization, Prefactor};

fn prepared() -> Prepared {
    line_prepared(vec![1.0; 20], 0.5)
}

/// 20 samples along the second axis near u = 1 (where B_1 = u ~ 1) with
/// values `y` and segments `y -+ half`; monomial terms up to degree 3
/// in that axis.
fn line_prepared(y: Vec<f64>, half: f64) -> Prepared {
    line_prepared_on(y, half, &line_settings(3))
}

/// The settings of [`line_prepared`] with a `verify_grid^3` fine grid.
fn line_settings(verify_grid: usize) -> QpSettings {
    QpSettings { pole_grid: 3, verify_grid, ..QpSettings::default() }
}

/// [`line_prepared`] with the grids of `qs`.
fn line_prepared_on(y: Vec<f64>, half: f64, qs: &QpSettings) -> Prepared {
    let x: Vec<f64> = (0..20).flat_map(|i| [0.5, 0.9 + 0.005 * i as f64, 0.0]).collect();
    let lo: Vec<f64> = y.iter().map(|v| v - half).collect();
    let hi: Vec<f64> = y.iter().map(|v| v + half).collect();
    let idx = multi_indices(3, &[0, 4, 0], false, 3).unwrap();
    Prepared::new(Parametrization::Native, Basis::Monomial, Prefactor::None, x, y, lo, hi, vec![0, 4, 0], idx, qs)
}

/// A batch takes the worst quarter as it is, then one side per cell
/// before any cell's second.
#[test]
fn batch_order_keeps_the_worst_then_spreads_by_cell() {
    // 1-D, cells of width 0.25 on [-1, 1]: samples 0-4 in the first
    // cell, 5 and 6 in the last.
    let u = [-0.99, -0.98, -0.97, -0.96, -0.95, 0.95, 0.96];
    let viol = |v: &[(f64, usize)]| v.iter().map(|&(x, i)| (x, i, true)).collect::<Vec<_>>();
    let mut v = viol(&[(1.0, 5), (9.0, 0), (8.0, 1), (7.0, 2), (6.0, 3), (0.5, 6), (5.0, 4)]);
    batch_order(&u, 1, &mut v, 4);
    let order: Vec<usize> = v.iter().map(|x| x.1).collect();
    // The worst one (4 / WORST_SHARE = 1) first; then rank 1 of each
    // cell (1, then 5), rank 2 (2, then 6), and the rest of cell 0.
    assert_eq!(order, vec![0, 1, 5, 2, 6, 3, 4]);
    // Ties in violation: by sample, then side.
    let mut t = vec![(1.0, 3, true), (1.0, 3, false), (1.0, 1, true)];
    batch_order(&[-0.9, -0.9, -0.9, -0.9], 1, &mut t, 100);
    assert_eq!(t, vec![(1.0, 1, true), (1.0, 3, false), (1.0, 3, true)]);
}

/// A grid batch takes the lowest `POLE_BATCH / WORST_SHARE` points as
/// they are, then the lowest point of each cell of the box, cells in
/// the order of their lowest points, before any cell's second.
#[test]
fn grid_batch_keeps_the_lowest_then_spreads_by_cell() {
    // A 20^3 verification grid: 8,000 points in 8^3 cells.
    let qs = line_settings(20);
    let p = line_prepared_on(vec![1.0; 20], 0.5, &qs);
    let mut set = ActiveSet::seed(&p, 2, 2, &qs, vec![]);
    let n = p.fine_len();
    assert_eq!(n, 8000);
    // Every point fails, with values in a scrambled order (7919 is
    // prime, so g -> 7919 g mod n is a permutation), some tied.
    let value = |g: usize| -((((g * 7919) % n) / 2) as f64);
    let viol: Vec<(f64, usize)> = (0..n).map(|g| (value(g), g)).collect();
    assert_eq!(set.add_grid(viol, Origin::Fine), POLE_BATCH);
    let taken: std::collections::BTreeSet<usize> = (0..n).filter(|&g| set.fine[g].active).collect();
    // Expected, from the rule: by (value, index), the first share,
    // then each cell's lowest remaining point, cells by that point.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| value(a).total_cmp(&value(b)).then(a.cmp(&b)));
    let keep = POLE_BATCH / WORST_SHARE;
    let mut expected: std::collections::BTreeSet<usize> = order[..keep].iter().copied().collect();
    let mut cells_seen = std::collections::BTreeSet::new();
    for &g in &order[keep..] {
        if expected.len() == POLE_BATCH {
            break;
        }
        if cells_seen.insert(spread_cell(&p.pole_fine_u, p.dim, g)) {
            expected.insert(g);
        }
    }
    assert_eq!(taken, expected);
    // By value alone the batch would be the first POLE_BATCH of `order`.
    let by_value: std::collections::BTreeSet<usize> = order[..POLE_BATCH].iter().copied().collect();
    assert_ne!(taken, by_value);
}

#[test]
fn condition_of_a_benign_point_is_small() {
    let p = prepared();
    // P = 1, Q = 1.
    let c = check_point(&p, &[1.0, 0.0, 1.0], 2, &[], &RowNorms::new(2, 1));
    assert!(c.violations.is_empty());
    assert!(c.eval_condition <= 2.0 + 1e-12, "{}", c.eval_condition);
}

/// The Gauss-Newton step's whitened objective `1/2 |w|^2 - g . w` is
/// `1/2 |J z - (y - f_0)|^2` up to a constant on the normalised points.
#[test]
fn gauss_newton_whitening_is_the_linearised_l2() {
    let p = line_prepared((0..20).map(|i| 1.0 + 0.3 * (i as f64 / 7.0).sin()).collect(), 0.5);
    let (np, nq) = (2, 2);
    let raw = [1.0, 0.1, 1.0, 0.05];
    let s0 = Whitening::gauss_newton(&p, &raw, np, nq, &[]).unwrap().scale(&raw);
    let z0: Vec<f64> = raw.iter().map(|v| v / s0).collect();
    let white = Whitening::gauss_newton(&p, &z0, np, nq, &[]).unwrap();
    assert!((white.scale(&z0) - 1.0).abs() < 1e-12);
    let g = white.target().expect("a Gauss-Newton target");
    // The true linearised objective, from its definition.
    let lin = |z: &[f64]| -> f64 {
        (0..p.len())
            .map(|i| {
                let (p0, q0) = p.parts(i, &z0[..np], &z0[np..]);
                let f0 = p.c[i] * p0 / q0;
                let mut scratch = crate::fit::prepared::RowScratch::default();
                let (prow, qrow) = p.rows(i, np, nq, &mut scratch);
                let jz: f64 = (0..np).map(|k| p.c[i] * prow[k] / q0 * z[k]).sum::<f64>()
                    - (0..nq).map(|k| f0 * qrow[k] / q0 * z[np + k]).sum::<f64>();
                0.5 * (jz - (p.y[i] - f0)).powi(2)
            })
            .sum()
    };
    // J z0 = 0: at z0 the linearised residual is y - f0 itself.
    let at_z0: f64 = (0..p.len())
        .map(|i| {
            let (p0, q0) = p.parts(i, &z0[..np], &z0[np..]);
            0.5 * (p.y[i] - p.c[i] * p0 / q0).powi(2)
        })
        .sum();
    assert!((lin(&z0) - at_z0).abs() <= 1e-12 * at_z0.max(1e-300), "{} {at_z0}", lin(&z0));
    let whitened = |w: &[f64]| -> (f64, Vec<f64>) {
        let z = white.point(w).unwrap();
        let s = white.scale(&z);
        let wn: Vec<f64> = w.iter().map(|v| v / s).collect();
        let zn: Vec<f64> = z.iter().map(|v| v / s).collect();
        (0.5 * wn.iter().map(|v| v * v).sum::<f64>() - wn.iter().zip(g).map(|(a, b)| a * b).sum::<f64>(), zn)
    };
    let (o1, z1) = whitened(&[0.3, -0.2, 1.5, 0.7]);
    let (o2, z2) = whitened(&[-0.1, 0.4, 0.9, -0.3]);
    let (t1, t2) = (lin(&z1), lin(&z2));
    assert!(((o1 - o2) - (t1 - t2)).abs() <= 1e-6 * (t1.abs() + t2.abs()), "{o1} {o2} {t1} {t2}");
}

/// An L2 step's point from a subset of the rows is the point from all
/// of them: the rows the subset's optimum misses join until it misses
/// none, and the strictly convex QP then has the same optimum.
#[test]
fn a_step_point_from_a_subset_of_rows_is_the_point_from_all() {
    // A rational function plus alternating noise just inside the band:
    // the least-squares fit misses some segments, a band fit exists.
    let y: Vec<f64> = (0..20)
        .map(|i| {
            let t = i as f64 / 19.0;
            (1.0 + 2.0 * t) / (1.0 + 0.5 * t) + if i % 2 == 0 { 0.009 } else { -0.009 }
        })
        .collect();
    let p = line_prepared(y, 0.01);
    let qs = line_settings(3);
    let (np, nq) = (3, 2);
    let set = ActiveSet::seed(&p, np, nq, &qs, vec![]);
    let z0 = [1.0, 0.0, 0.0, 1.0, 0.0];
    let white = Whitening::new(&p, &z0, np, nq, &[]).unwrap();
    let scale = |_: usize| 1e-3;
    let m = set.rows.len();
    // Clarabel's points (the band polish) and the dual method's (the
    // best-L2 search).
    for dual in [false, true] {
        let mut limits = Limits { max_iter: 200, time_limit: 0.0, refine: false, precision: Precision::Full };
        let mut stats = qp::Stats::default();
        let mut all = vec![true; m];
        let full =
            step_point(&set.rows, &white, scale, &mut all, &mut limits, &mut stats, dual).expect("feasible rows");
        let mut handed = vec![false; m];
        handed[0] = true;
        let part =
            step_point(&set.rows, &white, scale, &mut handed, &mut limits, &mut stats, dual).expect("feasible rows");
        let joined = handed.iter().filter(|h| **h).count();
        assert!(joined > 1 && joined < m, "{joined} of {m} rows handed");
        let top = full.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let gap = full.iter().zip(&part).fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
        // Interior-point optima agree to about the square root of the gap
        // tolerance along a face; the dual method's are exact.
        let tol = if dual { 1e-9 } else { 1e-3 };
        assert!(gap <= tol * top, "dual {dual}: {full:?} {part:?}");
        for i in 0..m {
            assert!(set.rows.value(i, &part) >= scale(i) * set.rows.margin[i] * (1.0 - 1e-6), "row {i} missed");
        }
    }
}

#[test]
fn cancelling_coefficients_are_ill_conditioned() {
    let p = prepared();
    // P = 1e12 (1 - u) + u ~ 1 near u = 1: huge terms cancelling.
    let a = [1e12, -1e12 + 1.0];
    let (z, np) = ([a[0], a[1], 1.0], 2);
    let cond = (0..p.len())
        .map(|i| {
            let pq = p.parts(i, &z[..np], &z[np..]);
            condition_at(&p, i, &z[..np], &z[np..], pq, value_span(&p), &mut Default::default())
        })
        .fold(0.0, f64::max);
    assert!(cond > MAX_EVAL_CONDITION, "{cond}");
    // check_point computes it only for a point with every sample inside.
    let c = check_point(&p, &z, np, &[], &RowNorms::new(np, z.len() - np));
    assert!(!c.violations.is_empty() && c.eval_condition == 0.0);
}

/// Rows computed on demand (the path above the design budget, a MERL
/// file's) are bitwise the stored table's, for one term order and for
/// distinct `P` and `Q` orders, and a split fits to the same result
/// through either: on the bundled file's retro half at dt 1.5, the
/// default job's feasible split 4/10 and an infeasible 2/5.
#[test]
fn rows_on_demand_are_the_stored_rows() {
    let data = crate::data::read_alta(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat"))
        .expect("bundled data");
    let mut s = crate::fit::FitSettings::default();
    s.selection.retro_half = true;
    let sel = crate::fit::select(&data, &s).unwrap();
    let caps = vec![2, 31, 31];
    let y: Vec<f64> = (0..sel.data.len()).map(|i| sel.data.yi(i, 0)).collect();
    let lo: Vec<f64> = y.iter().map(|v| (v - 1.5f64).max(0.0)).collect();
    let hi: Vec<f64> = y.iter().map(|v| v + 1.5).collect();
    let idx = multi_indices(3, &caps, false, 13).unwrap();
    let (param, basis, pre) = (s.parametrization, s.basis, s.prefactor);
    let stored = Prepared::new(param, basis, pre, sel.data.x.clone(), y, lo, hi, caps, idx.clone(), &s.qp);
    let mut q_idx = idx.clone();
    q_idx.reverse();
    let distinct = stored.with_term_lists(crate::fit::TermLists { p: idx, q: q_idx, centred: vec![] });
    let mut a = crate::fit::prepared::RowScratch::default();
    let mut b = crate::fit::prepared::RowScratch::default();
    for prep in [&stored, &distinct] {
        let lazy = prep.with_rows_on_demand();
        assert!(prep.rows_stored() && !lazy.rows_stored());
        for i in 0..prep.len() {
            for (np, nq) in [(13, 13), (4, 10), (13, 2), (0, 5)] {
                let (p1, q1) = prep.rows(i, np, nq, &mut a);
                let (p2, q2) = lazy.rows(i, np, nq, &mut b);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!((bits(p1), bits(q1)), (bits(p2), bits(q2)), "sample {i}, split {np}/{nq}");
            }
        }
    }
    let lazy = stored.with_rows_on_demand();
    for (np, nq) in [(4, 10), (2, 5)] {
        let one = crate::fit::fit_split(&stored, np, nq, &s.qp, crate::fit::Deadline(None), None);
        let two = crate::fit::fit_split(&lazy, np, nq, &s.qp, crate::fit::Deadline(None), None);
        assert_eq!(one.status, two.status, "{np}/{nq}");
        assert_eq!(one.coeffs, two.coeffs, "{np}/{nq}");
        assert_eq!((one.l2.to_bits(), one.rounds, one.qps), (two.l2.to_bits(), two.rounds, two.qps), "{np}/{nq}");
    }
    let feasible = crate::fit::fit_split(&stored, 4, 10, &s.qp, crate::fit::Deadline(None), None);
    assert_eq!(feasible.status, crate::fit::SplitStatus::Feasible);
}
