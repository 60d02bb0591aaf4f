//! A proof that the denominator `Q` stays positive on the whole domain box,
//! not only at sample and grid points.
//!
//! # Bound
//! On a cell `u = c + h * t`, `t in [-1,1]^d`, of the mapped domain, `Q` is a
//! polynomial in `t` of degree at most `d_j` in `t_j` (the largest exponent
//! of `u_j` in `Q`). Its tensor Chebyshev coefficients `a_k` are obtained
//! exactly from its values at the `d_j + 1` Chebyshev-Gauss nodes of each
//! dimension (a discrete Chebyshev transform is exact up to that degree).
//! Since `|T_k(t)| <= 1`,
//!
//! `Q >= a_0 - sum_{k != 0} |a_k|` on the cell.
//!
//! The non-constant coefficients shrink as the cell does, so the bound
//! tightens where it is needed, without the `d^2` factors of a global
//! Markov bound (which could not prove fits whose `Q` dips to 1e-5 of its
//! coefficient sum, as the fits of the shared data do).
//!
//! # Search
//! Branch and bound from the whole box: a cell whose lower bound exceeds
//! `POLE_MIN_REL * sum|b|` is proven; a node where `Q` is below that is a
//! witness (a pole, or a denominator too close to 0 to trust); otherwise the
//! cell is halved along the dimensions whose coefficients contribute most.
//! Cells with the lowest bound are examined first. A budget on the number of
//! cells bounds the work; running out is reported as unresolved, never as
//! proven.

use super::tolerances::{CERTIFY_RETRY, POLE_MIN_REL};
use ratbrdf_eval::basis::{max_degrees, MAX_DIM};
use ratbrdf_eval::{Basis, Poly};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Witnesses collected before the search stops: the fitting loop adds each
/// as a pole row, so several per pass avoid chasing a dip one point a round
/// (one per round ran into the 60-round limit on the sparse yellow data).
pub const MAX_WITNESSES: usize = 32;

/// Outcome of [`certify`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Positivity {
    /// `Q >= lower bound > 0` on every cell covering the box.
    Proven {
        /// Cells examined.
        cells: usize,
    },
    /// Points of the box where `Q < POLE_MIN_REL * sum|b|` (at most
    /// [`MAX_WITNESSES`], from distinct cells).
    Witness {
        /// The points, in mapped coordinates `u`.
        at: Vec<Vec<f64>>,
        /// Smallest `Q / sum|b|` among them.
        q_rel: f64,
    },
    /// The budget ran out first (on the retry too), or a cell could not
    /// be split further.
    Unresolved {
        /// Cells examined.
        cells: usize,
        /// Lowest centre found, in mapped coordinates.
        at: Vec<f64>,
        /// `Q / sum|b|` there.
        q_rel: f64,
    },
}

impl Positivity {
    /// True for [`Positivity::Proven`].
    pub fn is_proven(&self) -> bool {
        matches!(self, Positivity::Proven { .. })
    }
}

struct Cell {
    c: [f64; MAX_DIM],
    h: [f64; MAX_DIM],
    /// Lower bound on the cell.
    lb: f64,
    /// Per dimension, sum of |a_k| over coefficients with k_j != 0.
    contrib: [f64; MAX_DIM],
}

impl PartialEq for Cell {
    fn eq(&self, o: &Self) -> bool {
        self.lb == o.lb
    }
}
impl Eq for Cell {}
impl PartialOrd for Cell {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Cell {
    // Max-heap on -lb: lowest bound first.
    fn cmp(&self, o: &Self) -> Ordering {
        o.lb.total_cmp(&self.lb)
    }
}

/// Chebyshev-Gauss nodes and the transform matrix for `n` points:
/// `a_k = sum_i w[k n + i] f(t_i)`.
struct Transform {
    nodes: Vec<f64>,
    w: Vec<f64>,
}

impl Transform {
    fn new(n: usize) -> Transform {
        let nodes: Vec<f64> = (0..n).map(|i| (std::f64::consts::PI * (i as f64 + 0.5) / n as f64).cos()).collect();
        let w = (0..n)
            .flat_map(|k| {
                (0..n).map(move |i| {
                    let f = if k == 0 { 1.0 } else { 2.0 };
                    f / n as f64 * (std::f64::consts::PI * k as f64 * (i as f64 + 0.5) / n as f64).cos()
                })
            })
            .collect();
        Transform { nodes, w }
    }
}

/// Applies the `n x n` matrix `m` (`m[o n + i]`: output `o`, input `i`)
/// along dimension `j` of the tensor `vals` of `shape` (first dimension
/// fastest), through the scratch `tmp`.
fn contract(vals: &mut Vec<f64>, tmp: &mut Vec<f64>, shape: &[usize], j: usize, m: &[f64]) {
    let n = shape[j];
    let stride: usize = shape[..j].iter().product();
    let block = stride * n;
    // Every output accumulates its terms in the order of `i`, the terms
    // with `w = 0` left out, from 0, in both loops below (so either gives
    // the same bits). Along the first dimension (`stride` 1) each output is
    // one short sum kept in a register, the outputs one after another: on
    // the criterion `certificate` group that took 1.87-2.08 ms for `Q` and
    // 0.79-0.82 ms for `P`, against 2.47-2.57 ms and 1.11-1.17 ms with `i`
    // outside there (each output's sum then went through memory, its
    // matrix entries gathered `n` apart). Along the others, `i` outside
    // and the outputs' rows inside: taking `o` outside there too was
    // 1.4-1.5x slower (2026-12-25).
    if stride == 1 {
        for (src, dst) in vals.chunks_exact(n).zip(tmp.chunks_exact_mut(n)) {
            for (d, row) in dst.iter_mut().zip(m.chunks_exact(n)) {
                let mut s = 0.0;
                for (&w, &x) in row.iter().zip(src) {
                    if w != 0.0 {
                        s += w * x;
                    }
                }
                *d = s;
            }
        }
        std::mem::swap(vals, tmp);
        return;
    }
    for (src, dst) in vals.chunks_exact(block).zip(tmp.chunks_exact_mut(block)) {
        dst.iter_mut().for_each(|v| *v = 0.0);
        for (i, row) in src.chunks_exact(stride).enumerate() {
            for (o, out) in dst.chunks_exact_mut(stride).enumerate() {
                let w = m[o * n + i];
                if w != 0.0 {
                    for (d, &x) in out.iter_mut().zip(row) {
                        *d += w * x;
                    }
                }
            }
        }
    }
    std::mem::swap(vals, tmp);
}

/// `Q` at the tensor Chebyshev nodes of the cell `c + h t` (index: first
/// dimension fastest), from its dense coefficient tensor `coef` over
/// `shape`: one basis table per dimension and node (`mats`), then one
/// [`contract`] per dimension.
#[allow(clippy::too_many_arguments)]
fn node_values(
    basis: Basis,
    coef: &[f64],
    shape: &[usize],
    tr: &[Transform],
    c: &[f64; MAX_DIM],
    h: &[f64; MAX_DIM],
    mats: &mut [Vec<f64>],
    vals: &mut Vec<f64>,
    tmp: &mut Vec<f64>,
) {
    for (j, &n) in shape.iter().enumerate() {
        for i in 0..n {
            basis.eval_1d(c[j] + h[j] * tr[j].nodes[i], &mut mats[j][i * n..(i + 1) * n]);
        }
    }
    vals.copy_from_slice(coef);
    for (j, m) in mats.iter().enumerate() {
        contract(vals, tmp, shape, j, m);
    }
}

/// Tries to prove `Q > POLE_MIN_REL * sum|b|` on `[-1,1]^dim`, within
/// `budget` cells and, if those run out without a witness, once more within
/// [`CERTIFY_RETRY`] times as many. A denominator that stays positive but
/// comes close to 0 needs more cells than most; the fitting loop's only
/// other way on is to add the lowest centre found as a row, which ends the
/// split undecided when that point is a row already (the yellow dense
/// split 4/61 at dt 1.0, N = 65, ended `PoleUnproven` after 50 rounds that
/// way). Every caller (the fitting loop, `verify`, scene packs) gets the
/// same retry, so what the fit proved, the check after it proves too.
pub fn certify(basis: Basis, q: &Poly, dim: usize, budget: usize) -> Positivity {
    match search(basis, q, dim, budget) {
        Positivity::Unresolved { cells, .. } if cells >= budget => {
            search(basis, q, dim, budget.saturating_mul(CERTIFY_RETRY))
        }
        done => done,
    }
}

/// The branch and bound of [`certify`], within `budget` cells.
fn search(basis: Basis, q: &Poly, dim: usize, budget: usize) -> Positivity {
    let degs = max_degrees(&q.indices, dim);
    let s: f64 = q.abs_sum();
    if !(s > 0.0) {
        return Positivity::Witness { at: vec![vec![0.0; dim]], q_rel: 0.0 };
    }
    let threshold = POLE_MIN_REL * s;
    let mut witnesses: Vec<Vec<f64>> = vec![];
    let mut wmin = f64::INFINITY;
    let tr: Vec<Transform> = degs.iter().map(|&d| Transform::new(d + 1)).collect();
    let shape: Vec<usize> = degs.iter().map(|&d| d + 1).collect();
    let total: usize = shape.iter().product();
    // Q's coefficients as a dense tensor over `shape` (first dimension
    // fastest), so that its values at a cell's tensor nodes are a product
    // of one small matrix per dimension (sum factorisation): about
    // `total * sum(shape)` operations a cell, where evaluating each node
    // alone cost `total * terms` plus a basis table per node.
    let mut coef = vec![0.0; total];
    for (k, &b) in q.indices.iter().zip(&q.coeffs) {
        let mut flat = 0;
        let mut stride = 1;
        for j in 0..dim {
            flat += k[j] as usize * stride;
            stride *= shape[j];
        }
        coef[flat] += b;
    }
    let mut vals = vec![0.0; total];
    let mut tmp = vec![0.0; total];
    // Per dimension, `mats[j][i * n + k]` = basis `k` at the cell's node `i`.
    let mut mats: Vec<Vec<f64>> = shape.iter().map(|&n| vec![0.0; n * n]).collect();
    let mut heap = BinaryHeap::new();
    let mut cells = 0;
    let mut lowest = (f64::INFINITY, vec![0.0; dim]);
    let mut todo = vec![([0.0; MAX_DIM], [1.0; MAX_DIM])];
    let mut u = [0.0; MAX_DIM];
    let outcome = 'cells: loop {
        'cells_inner: for (c, h) in todo.drain(..) {
            cells += 1;
            // Values at the tensor nodes (index: first dimension fastest).
            node_values(basis, &coef, &shape, &tr, &c, &h, &mut mats, &mut vals, &mut tmp);
            for (flat, &v) in vals.iter().enumerate() {
                let node = |u: &mut [f64; MAX_DIM]| {
                    let mut r = flat;
                    for j in 0..dim {
                        u[j] = c[j] + h[j] * tr[j].nodes[r % shape[j]];
                        r /= shape[j];
                    }
                };
                if v < lowest.0 {
                    node(&mut u);
                    lowest = (v, u[..dim].to_vec());
                }
                if !(v >= threshold) {
                    // A witness: record it and drop the cell.
                    node(&mut u);
                    witnesses.push(u[..dim].to_vec());
                    wmin = wmin.min(v / s);
                    if witnesses.len() >= MAX_WITNESSES {
                        break 'cells None;
                    }
                    continue 'cells_inner;
                }
            }
            // Transform dimension by dimension: vals -> Chebyshev coefficients.
            for (j, t) in tr.iter().enumerate() {
                contract(&mut vals, &mut tmp, &shape, j, &t.w);
            }
            let mut rest = 0.0;
            let mut contrib = [0.0; MAX_DIM];
            // The multi-index of `flat` (first dimension fastest), counted
            // up instead of divided out.
            let mut digit = [0usize; MAX_DIM];
            for a in vals.iter().skip(1) {
                for j in 0..dim {
                    digit[j] += 1;
                    if digit[j] < shape[j] {
                        break;
                    }
                    digit[j] = 0;
                }
                rest += a.abs();
                for (cj, &d) in contrib.iter_mut().zip(&digit).take(dim) {
                    if d != 0 {
                        *cj += a.abs();
                    }
                }
            }
            let lb = vals[0] - rest;
            if lb > threshold {
                continue;
            }
            heap.push(Cell { c, h, lb, contrib });
        }
        if cells >= budget {
            break Some(Positivity::Unresolved { cells, at: lowest.1.clone(), q_rel: lowest.0 / s });
        }
        let Some(cell) = heap.pop() else {
            break Some(Positivity::Proven { cells });
        };
        let cmax = cell.contrib[..dim].iter().cloned().fold(0.0, f64::max);
        let split: Vec<usize> = (0..dim).filter(|&j| cell.contrib[j] >= 0.5 * cmax && cell.h[j] > 1e-12).collect();
        if split.is_empty() {
            break Some(Positivity::Unresolved { cells, at: cell.c[..dim].to_vec(), q_rel: lowest.0 / s });
        }
        for mask in 0..(1usize << split.len()) {
            let (mut c, mut h) = (cell.c, cell.h);
            for (bit, &j) in split.iter().enumerate() {
                h[j] = cell.h[j] * 0.5;
                c[j] = cell.c[j] + if mask >> bit & 1 == 1 { h[j] } else { -h[j] };
            }
            todo.push((c, h));
        }
    };
    if !witnesses.is_empty() {
        return Positivity::Witness { at: witnesses, q_rel: wmin };
    }
    outcome.expect("the search ends with an outcome or with witnesses")
}

/// Steps of [`descend`] at most: a bound on its work (each step costs one
/// evaluation of the polynomial and its gradient, plus one per halving),
/// which is small next to a certificate's cells.
const DESCENT_STEPS: usize = 40;

/// First step length of [`descend`], in the box's coordinates (a 20th of
/// its width), doubled after a step that lowers `q` and halved after one
/// that does not, down to [`DESCENT_MIN_STEP`].
const DESCENT_FIRST_STEP: f64 = 0.1;

/// Step length at which [`descend`] stops: far below the spacing of the
/// default fine grid (`QpSettings::verify_grid` = 25 Chebyshev-Lobatto
/// points a dimension, 0.0086 apart at the faces, 0.13 in the middle),
/// the rows that hold `Q` up between the witnesses.
const DESCENT_MIN_STEP: f64 = 1e-9;

/// Per-dimension tables of a polynomial's basis values and derivatives at
/// one point, for [`descend`].
struct Jet {
    val: Vec<Vec<f64>>,
    der: Vec<Vec<f64>>,
}

impl Jet {
    fn new(degs: &[usize]) -> Jet {
        Jet {
            val: degs.iter().map(|&d| vec![0.0; d + 1]).collect(),
            der: degs.iter().map(|&d| vec![0.0; d + 1]).collect(),
        }
    }

    /// `q(u)`, with its gradient written to `grad`.
    fn value_and_gradient(&mut self, basis: Basis, q: &Poly, u: &[f64], grad: &mut [f64]) -> f64 {
        let dim = u.len();
        for ((&x, val), der) in u.iter().zip(&mut self.val).zip(&mut self.der) {
            basis.eval_1d_with_derivative(x, val, der);
        }
        grad.iter_mut().for_each(|g| *g = 0.0);
        let mut v = 0.0;
        for (k, &c) in q.indices.iter().zip(&q.coeffs) {
            v += self.val.iter().zip(k).fold(c, |prod, (val, &kj)| prod * val[kj as usize]);
            for (j, g) in grad.iter_mut().enumerate() {
                let mut d = c * self.der[j][k[j] as usize];
                for i in (0..dim).filter(|&i| i != j) {
                    d *= self.val[i][k[i] as usize];
                }
                *g += d;
            }
        }
        v
    }
}

/// A point of the box `[-1,1]^dim`, reached from `at`, where `q` is lower
/// than at `at` (or `at` itself): projected steepest-descent steps (which
/// may cross the box: the step grows while it succeeds), whose length
/// doubles after a step that lowers `q` and halves after one that does
/// not.
///
/// A certificate's witness is the first node of its cell where `q` is
/// below the threshold, not where `q` is lowest. The L2 steps add the
/// descended point as a row too: on the yellow dense retro half
/// (N = 100, np 53 at dt 0.5) `Q` dipped on an edge of the box, and
/// witnesses alone crept towards it one round at a time until the step
/// gave up (docs/method.md, section 5).
pub(crate) fn descend(basis: Basis, q: &Poly, dim: usize, at: &[f64]) -> Vec<f64> {
    debug_assert_eq!(at.len(), dim, "a point of the box has one coordinate per dimension");
    debug_assert!(q.indices.iter().all(|k| k.len() == dim), "one exponent per dimension");
    let degs = max_degrees(&q.indices, dim);
    let mut jet = Jet::new(&degs);
    let mut x = at[..dim].to_vec();
    let (mut g, mut gy) = (vec![0.0; dim], vec![0.0; dim]);
    let mut fx = jet.value_and_gradient(basis, q, &x, &mut g);
    let mut y = vec![0.0; dim];
    let mut step = DESCENT_FIRST_STEP;
    for _ in 0..DESCENT_STEPS {
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && fx.is_finite()) {
            break;
        }
        let mut moved = false;
        while step >= DESCENT_MIN_STEP {
            for j in 0..dim {
                y[j] = (x[j] - step * g[j] / norm).clamp(-1.0, 1.0);
            }
            let fy = jet.value_and_gradient(basis, q, &y, &mut gy);
            if fy < fx {
                std::mem::swap(&mut x, &mut y);
                std::mem::swap(&mut g, &mut gy);
                fx = fy;
                moved = true;
                step *= 2.0;
                break;
            }
            step *= 0.5;
        }
        if !moved {
            break;
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratbrdf_eval::basis::multi_indices;

    proptest::proptest! {
        /// The sum-factorised node values are the polynomial's values, for
        /// every basis, on any cell.
        #[test]
        fn node_values_match_direct_evaluation(
            raw in proptest::collection::vec(-1.0f64..1.0, 40),
            cell in proptest::collection::vec(-0.9f64..0.9, 3),
            half in proptest::collection::vec(0.01f64..0.1, 3),
            which in 0usize..3,
        ) {
            let basis = [Basis::Chebyshev, Basis::Legendre, Basis::Monomial][which];
            let q = poly(raw, [2, 5, 4]);
            let degs = max_degrees(&q.indices, 3);
            let shape: Vec<usize> = degs.iter().map(|&d| d + 1).collect();
            let tr: Vec<Transform> = shape.iter().map(|&n| Transform::new(n)).collect();
            let total: usize = shape.iter().product();
            let mut coef = vec![0.0; total];
            for (k, &b) in q.indices.iter().zip(&q.coeffs) {
                coef[k[0] as usize + shape[0] * (k[1] as usize + shape[1] * k[2] as usize)] += b;
            }
            let (mut c, mut h) = ([0.0; MAX_DIM], [0.0; MAX_DIM]);
            c[..3].copy_from_slice(&cell);
            h[..3].copy_from_slice(&half);
            let mut mats: Vec<Vec<f64>> = shape.iter().map(|&n| vec![0.0; n * n]).collect();
            let (mut vals, mut tmp) = (vec![0.0; total], vec![0.0; total]);
            node_values(basis, &coef, &shape, &tr, &c, &h, &mut mats, &mut vals, &mut tmp);
            for (flat, v) in vals.iter().enumerate() {
                let mut r = flat;
                let u: Vec<f64> = (0..3).map(|j| { let x = c[j] + h[j] * tr[j].nodes[r % shape[j]]; r /= shape[j]; x }).collect();
                let t = ratbrdf_eval::basis::Tables::new(basis, &u, &degs);
                let want = q.eval_tables(&t);
                proptest::prop_assert!((v - want).abs() <= 1e-12 * (1.0 + q.abs_sum()), "{v} vs {want} at {u:?}");
            }
        }

        /// A descent stays in the box and never ends higher than it began,
        /// and its gradient matches a central difference of the values.
        #[test]
        fn descent_stays_in_the_box_and_goes_down(
            raw in proptest::collection::vec(-1.0f64..1.0, 30),
            start in proptest::collection::vec(-1.0f64..1.0, 3),
            which in 0usize..3,
        ) {
            let basis = [Basis::Chebyshev, Basis::Legendre, Basis::Monomial][which];
            let q = poly(raw, [3, 4, 3]);
            let value = |u: &[f64]| q.eval_tables(&ratbrdf_eval::basis::Tables::new(basis, u, &max_degrees(&q.indices, 3)));
            let end = descend(basis, &q, 3, &start);
            proptest::prop_assert!(end.iter().all(|v| (-1.0..=1.0).contains(v)), "{end:?}");
            // `descend` compares its own products, summed in another order:
            // equal up to rounding.
            let slack = 1e-12 * (1.0 + q.abs_sum());
            proptest::prop_assert!(value(&end) <= value(&start) + slack, "{} > {}", value(&end), value(&start));
            let mut jet = Jet::new(&max_degrees(&q.indices, 3));
            let mut grad = vec![0.0; 3];
            let at: Vec<f64> = start.iter().map(|v| v * 0.9).collect();
            let v = jet.value_and_gradient(basis, &q, &at, &mut grad);
            proptest::prop_assert!((v - value(&at)).abs() <= 1e-12 * (1.0 + q.abs_sum()));
            for j in 0..3 {
                let (mut a, mut b) = (at.clone(), at.clone());
                a[j] += 1e-6;
                b[j] -= 1e-6;
                let fd = (value(&a) - value(&b)) / 2e-6;
                proptest::prop_assert!((fd - grad[j]).abs() <= 1e-5 * (1.0 + q.abs_sum() * 50.0), "{fd} vs {}", grad[j]);
            }
        }
    }

    fn poly(coeffs: Vec<f64>, caps: [usize; 3]) -> Poly {
        let indices = multi_indices(3, &caps, false, coeffs.len()).unwrap();
        Poly { indices, coeffs }
    }

    /// `1 + 0.3 u1 + 0.2 u2` (degree 1 in each, any basis: `B_1 = u`) is
    /// lowest at the corner `u1 = u2 = -1` of the box, which a descent from
    /// the centre reaches exactly (the bound clamps it there).
    #[test]
    fn descent_reaches_the_lowest_corner() {
        let q = Poly { indices: vec![vec![0, 0, 0], vec![1, 0, 0], vec![0, 1, 0]], coeffs: vec![1.0, 0.3, 0.2] };
        for basis in [Basis::Chebyshev, Basis::Legendre, Basis::Monomial] {
            let end = descend(basis, &q, 3, &[0.0, 0.0, 0.5]);
            assert_eq!(&end[..2], &[-1.0, -1.0], "{basis:?}");
            assert_eq!(end[2], 0.5, "{basis:?}: no slope in u3, no move");
        }
    }

    #[test]
    fn constant_and_mild_are_proven() {
        assert!(certify(Basis::Chebyshev, &poly(vec![1.0], [4, 4, 4]), 3, 1000).is_proven());
        // 1 + 0.3 u3 + 0.2 u2: min 0.5 > 0
        assert!(certify(Basis::Chebyshev, &poly(vec![1.0, 0.3, 0.2], [4, 4, 4]), 3, 100_000).is_proven());
    }

    #[test]
    fn sign_change_is_found() {
        // 0.2 + u3: negative near u3 = -1
        match certify(Basis::Legendre, &poly(vec![0.2, 1.0], [4, 4, 4]), 3, 100_000) {
            Positivity::Witness { q_rel, at } => {
                assert!(q_rel < 0.0);
                assert!(at.iter().all(|p| p[2] < -0.2 + 1e-12), "{at:?}");
            }
            p => panic!("{p:?}"),
        }
    }

    #[test]
    fn pole_between_grid_points_is_found() {
        // Q(u) = (u3 - 0.3)^2 - 1e-4 = 0.0899 - 0.6 u3 + u3^2 in monomials:
        // negative only on |u3 - 0.3| < 0.01, between any coarse grid's points.
        let mut q =
            Poly { indices: vec![vec![0, 0, 0], vec![0, 0, 1], vec![0, 0, 2]], coeffs: vec![0.0899, -0.6, 1.0] };
        match certify(Basis::Monomial, &q, 3, 200_000) {
            Positivity::Witness { q_rel, at } => {
                assert!(q_rel < 0.0, "{q_rel}");
                assert!(at.iter().all(|p| (p[2] - 0.3).abs() < 0.011), "{at:?}");
            }
            p => panic!("{p:?}"),
        }
        q.coeffs[0] = 0.0901; // now positive everywhere (min 1e-4)
        assert!(certify(Basis::Monomial, &q, 3, 200_000).is_proven());
    }
}
