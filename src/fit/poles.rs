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

use super::tolerances::POLE_MIN_REL;
use ratbrdf_eval::basis::{max_degrees, Tables, MAX_DIM};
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
    /// The budget ran out first.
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
/// `a_k = sum_i w[k][i] f(t_i)`.
struct Transform {
    nodes: Vec<f64>,
    w: Vec<Vec<f64>>,
}

impl Transform {
    fn new(n: usize) -> Transform {
        let nodes: Vec<f64> = (0..n).map(|i| (std::f64::consts::PI * (i as f64 + 0.5) / n as f64).cos()).collect();
        let w = (0..n)
            .map(|k| {
                (0..n)
                    .map(|i| {
                        let f = if k == 0 { 1.0 } else { 2.0 };
                        f / n as f64 * (std::f64::consts::PI * k as f64 * (i as f64 + 0.5) / n as f64).cos()
                    })
                    .collect()
            })
            .collect();
        Transform { nodes, w }
    }
}

/// Tries to prove `Q > POLE_MIN_REL * sum|b|` on `[-1,1]^dim`, within `budget` cells.
pub fn certify(basis: Basis, q: &Poly, dim: usize, budget: usize) -> Positivity {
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
    let mut vals = vec![0.0; total];
    let mut tmp = vec![0.0; total];
    let mut heap = BinaryHeap::new();
    let mut cells = 0;
    let mut lowest = (f64::INFINITY, vec![0.0; dim]);
    let mut todo = vec![([0.0; MAX_DIM], [1.0; MAX_DIM])];
    let mut u = [0.0; MAX_DIM];
    let outcome = 'cells: loop {
        'cells_inner: for (c, h) in todo.drain(..) {
            cells += 1;
            // Values at the tensor nodes (index: first dimension fastest).
            for (flat, v) in vals.iter_mut().enumerate() {
                let mut r = flat;
                for j in 0..dim {
                    u[j] = c[j] + h[j] * tr[j].nodes[r % shape[j]];
                    r /= shape[j];
                }
                let t = Tables::new(basis, &u[..dim], &degs);
                *v = q.eval_tables(&t);
                if *v < lowest.0 {
                    lowest = (*v, u[..dim].to_vec());
                }
                if !(*v >= threshold) {
                    // A witness: record it and drop the cell.
                    witnesses.push(u[..dim].to_vec());
                    wmin = wmin.min(*v / s);
                    if witnesses.len() >= MAX_WITNESSES {
                        break 'cells None;
                    }
                    continue 'cells_inner;
                }
            }
            // Transform dimension by dimension: vals -> Chebyshev coefficients.
            let mut stride = 1;
            for j in 0..dim {
                let n = shape[j];
                for base in 0..total {
                    if (base / stride) % n != 0 {
                        continue;
                    }
                    for k in 0..n {
                        let mut acc = 0.0;
                        for i in 0..n {
                            acc += tr[j].w[k][i] * vals[base + i * stride];
                        }
                        tmp[base + k * stride] = acc;
                    }
                }
                std::mem::swap(&mut vals, &mut tmp);
                stride *= n;
            }
            let mut rest = 0.0;
            let mut contrib = [0.0; MAX_DIM];
            for (flat, a) in vals.iter().enumerate().skip(1) {
                rest += a.abs();
                let mut r = flat;
                for (j, cj) in contrib.iter_mut().take(dim).enumerate() {
                    if r % shape[j] != 0 {
                        *cj += a.abs();
                    }
                    r /= shape[j];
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

#[cfg(test)]
mod tests {
    use super::*;
    use ratbrdf_eval::basis::multi_indices;

    fn poly(coeffs: Vec<f64>, caps: [usize; 3]) -> Poly {
        let indices = multi_indices(3, &caps, false, coeffs.len()).unwrap();
        Poly { indices, coeffs }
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
