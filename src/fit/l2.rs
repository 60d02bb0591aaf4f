//! The L2 objective: the least-squares fit inside the band.
//!
//! The min-norm QP returns the smallest coefficient vector whose function
//! stays inside every segment, not the one closest to the data. Once a
//! split has a verified fit, [`super::split::polish_l2`] looks for a better
//! one in the same band with Sanathanan-Koerner iterations: with `Q_0` the
//! denominator of the last verified fit, it solves
//!
//! ```text
//! min  sum_i ((c_i P(x_i) - y_i Q(x_i)) / Q_0(x_i))^2
//! s.t. mean_i Q(x_i) / Q_0(x_i) = 1                 (the scale)
//!      r . z >= theta s_0 m                       (every active row)
//! ```
//!
//! Where `Q` is close to `Q_0` the objective is `sum_i (f(x_i) - y_i)^2`,
//! the true L2 error; repeating with `Q_0` the new denominator approaches
//! it. The rows are those of the split's active set (sample sides and pole
//! rows, unit rows with margins `m`); `s_0` is the smallest margin ratio
//! `r . z_0 / m` of the last verified fit `z_0` at the normalised scale, so
//! `z_0` itself meets them and the problem is feasible, and `theta`
//! ([`L2_MARGIN_FRACTION`]) is how much of that margin every row keeps.
//!
//! The quadratic term `H = A^T A` (rows `a_i = (c_i B_p(x_i), -y_i B_q(x_i)) /
//! Q_0(x_i)`, over every selected sample, not only the active set) spans
//! many orders of magnitude, so the variables are whitened: with
//! `H + rho I = L L^T` (Cholesky) and `z = L^{-T} w`, the objective is
//! `|w|^2` and the rows become `(L^{-1} r) . w >= m`, normalised again to
//! unit length. Clarabel then solves a min-norm problem of the same shape
//! as the method's QP.
//!
//! Every point is checked like any other (every sample, the fine grid, the
//! positivity certificate); a point that fails adds rows and is solved
//! again, and only a verified point with a smaller L2 replaces the fit.
//!
//! After the Sanathanan-Koerner steps stop gaining, Gauss-Newton steps
//! ([`Whitening::gauss_newton`]) minimise the L2 error of `c P / Q`
//! linearised at the last fit, in the same band (docs/method.md section 5).
use super::prepared::{Prepared, RowScratch, DESIGN_BUDGET_BYTES};
use super::qp::Rows;
use nalgebra::{Cholesky, DMatrix, DVector};

/// Share of the last verified fit's smallest margin that every row keeps
/// in the L2 problem. 1 would allow only fits as far from the segment ends
/// as the last one; near 0 lets the fit touch the ends, where the exact
/// check then fails on rounding. A half leaves the fit free to move
/// towards the data while rows stay strictly inside.
pub(crate) const L2_MARGIN_FRACTION: f64 = 0.1;

/// Ridge `rho` added to `H`, relative to its largest diagonal entry, so the
/// Cholesky factor exists when columns are (numerically) dependent; 1e-12
/// is well below the weights' spread and above double rounding of `H`.
const L2_RIDGE: f64 = 1e-12;

/// Samples per block of `A^T` when the whole of it would exceed
/// [`DESIGN_BUDGET_BYTES`]: 32,768 samples x 100 columns is 26 MB.
const L2_BLOCK: usize = 32_768;

/// The whitening of one Sanathanan-Koerner step: `L` with
/// `L L^T = H + rho I`, and the normalising row `e` (the mean of
/// `B_q(x_i) / Q_0(x_i)` on the denominator block), already whitened.
pub(crate) struct Whitening {
    l: DMatrix<f64>,
    e_white: Vec<f64>,
    /// `e` in the original variables (for the scale of a point).
    e: Vec<f64>,
    /// The whitened least-squares target `g = L^{-1} J^T r` of a
    /// Gauss-Newton step (empty for a Sanathanan-Koerner step, whose target
    /// is the origin).
    g: Vec<f64>,
}

impl Whitening {
    /// The step around the fit `z0 = (a, b)` of split `(np, nq)`; `None` if
    /// some sample has `Q_0 <= 0` (not a verified fit) or `H` has no
    /// Cholesky factor. Samples with `skip[i]` (the outliers of a budget;
    /// `skip` may be empty) are left out of the objective.
    pub fn new(prep: &Prepared, z0: &[f64], np: usize, nq: usize, skip: &[bool]) -> Option<Whitening> {
        Self::build(prep, z0, (np, nq), skip, false, None)
    }

    /// The Gauss-Newton step around the verified fit `z0` (at the normalised
    /// scale): with `f_0 = c P_0 / Q_0` and the Jacobian rows
    /// `J_i = (c_i B_p(x_i), -f_0(x_i) B_q(x_i)) / Q_0(x_i)` of `f` at `z0`,
    /// it minimises `|J z - (y - f_0)|^2`, the true L2 error to first order
    /// (`f` is homogeneous of degree 0 in `z`, so `J z0 = 0` and `J z` is
    /// the change of `f` from `z0` to `z`). `J` is singular along `z0`; the
    /// term `mu (e . z)^2`, constant on the normalised points the step
    /// ranges over, is added to `H = J^T J` so it can be whitened.
    /// `None` as for [`Whitening::new`].
    pub fn gauss_newton(prep: &Prepared, z0: &[f64], np: usize, nq: usize, skip: &[bool]) -> Option<Whitening> {
        Self::build(prep, z0, (np, nq), skip, true, None)
    }

    /// Both steps: the rows `a_i` (`(c_i B_p, -y_i B_q) / Q_0` for SK,
    /// the Jacobian rows for GN), `H = A^T A` (plus `mu e e^T` for GN) with
    /// its ridge, the factor `L`, and for GN the target `L^{-1} A^T r`.
    /// `A^T` is built `blk` samples at a time (`None`: all of them under
    /// the design budget, else [`L2_BLOCK`]).
    fn build(
        prep: &Prepared,
        z0: &[f64],
        (np, nq): (usize, usize),
        skip: &[bool],
        gauss_newton: bool,
        blk: Option<usize>,
    ) -> Option<Whitening> {
        let n = prep.len();
        let kept = (0..n).filter(|&i| !skip.get(i).copied().unwrap_or(false)).count().max(1);
        let nv = np + nq;
        let (a0, b0) = z0.split_at(np);
        let within = n.saturating_mul(nv).saturating_mul(8) <= DESIGN_BUDGET_BYTES;
        let blk = blk.unwrap_or(if within { n.max(1) } else { L2_BLOCK }).max(1);
        // `A` is stored transposed (`at`, `nv x n`, column `i` = row `i`
        // of `A`) so that each sample's row is written contiguously, and
        // `H = A^T A` is one matrix product (nalgebra hands it to
        // matrixmultiply's blocked kernel) of `at` with a strided view of
        // the same storage: column dot products over all samples took a
        // quarter of a polished split's time. Above the design budget (a
        // MERL file: 1.46 M samples x 100 columns, 1.17 GB) `at` holds
        // [`L2_BLOCK`] samples (`blk`) at a time and `H` is summed over the blocks.
        let mut at = DMatrix::<f64>::zeros(nv, blk.min(n));
        let mut r = DVector::<f64>::zeros(blk.min(n));
        let mut h = DMatrix::<f64>::zeros(nv, nv);
        let mut atr = DVector::<f64>::zeros(nv);
        let mut e = vec![0.0; nv];
        let mut scratch = RowScratch::default();
        for start in (0..n).step_by(blk) {
            let m = blk.min(n - start);
            if start > 0 {
                at = DMatrix::zeros(nv, m);
                r = DVector::zeros(m);
            }
            for j in 0..m {
                let i = start + j;
                if skip.get(i).copied().unwrap_or(false) {
                    continue;
                }
                let (p, q) = prep.parts_with(i, a0, b0, &mut scratch);
                if !(q > 0.0) || !q.is_finite() || !p.is_finite() {
                    return None;
                }
                // SK weighs the denominator's terms by the data, GN by the fit.
                let f0 = prep.c[i] * p / q;
                let q_weight = if gauss_newton { f0 } else { prep.y[i] };
                r[j] = prep.y[i] - f0;
                let (prow, qrow) = prep.rows(i, np, nq, &mut scratch);
                let mut col = at.column_mut(j);
                for k in 0..np {
                    col[k] = prep.c[i] * prow[k] / q;
                }
                for k in 0..nq {
                    col[np + k] = -q_weight * qrow[k] / q;
                    e[np + k] += qrow[k] / q / kept as f64;
                }
            }
            let a = nalgebra::DMatrixView::from_slice_with_strides(at.as_slice(), m, nv, nv, 1);
            // One block (every job under the budget): the single product as before.
            if start == 0 {
                h = &at * a;
            } else {
                h += &at * a;
            }
            if gauss_newton {
                if start == 0 {
                    atr = &at * &r;
                } else {
                    atr += &at * &r;
                }
            }
        }
        let top = (0..nv).map(|k| h[(k, k)]).fold(0.0, f64::max);
        if !(top > 0.0) || !top.is_finite() {
            return None;
        }
        if gauss_newton {
            let ee: f64 = e.iter().map(|v| v * v).sum();
            if !(ee > 0.0) {
                return None;
            }
            let mu = top / ee;
            for j in 0..nv {
                for k in 0..nv {
                    h[(j, k)] += mu * e[j] * e[k];
                }
            }
        }
        for j in 0..nv {
            h[(j, j)] += L2_RIDGE * top;
        }
        let l = Cholesky::new(h)?.unpack();
        let e_white = l.solve_lower_triangular(&DVector::from_column_slice(&e))?.as_slice().to_vec();
        let g = if gauss_newton {
            let g = l.solve_lower_triangular(&atr)?.as_slice().to_vec();
            if !g.iter().all(|v| v.is_finite()) {
                return None;
            }
            g
        } else {
            vec![]
        };
        Some(Whitening { l, e_white, e, g })
    }

    /// The whitened target of the step: `None` for Sanathanan-Koerner (the
    /// origin), `g` for Gauss-Newton.
    pub fn target(&self) -> Option<&[f64]> {
        (!self.g.is_empty()).then_some(self.g.as_slice())
    }

    /// `e . z`: the scale of a point (1 for a normalised one).
    pub fn scale(&self, z: &[f64]) -> f64 {
        self.e.iter().zip(z).map(|(a, b)| a * b).sum()
    }

    /// The normalising row in the whitened variables.
    pub fn e_white(&self) -> &[f64] {
        &self.e_white
    }

    /// The rows `r_i . z >= margin_scale(i) m_i` in the whitened variables,
    /// `(L^{-1} r_i) . w >= margin_scale(i) m_i`, as unit rows (rows that vanish
    /// are left out: they constrain nothing). `None` if a solve fails.
    pub fn rows(&self, rows: &Rows, margin_scale: impl Fn(usize) -> f64) -> Option<Rows> {
        let nv = rows.n;
        let m = rows.len();
        let rt = DMatrix::from_column_slice(nv, m, &rows.a);
        let s = self.l.solve_lower_triangular(&rt)?;
        let mut out = Rows::new(nv);
        for i in 0..m {
            let col = s.column(i);
            let norm = col.norm();
            if !(norm > 0.0) || !norm.is_finite() {
                continue;
            }
            out.a.extend(col.iter().map(|v| v / norm));
            out.margin.push(margin_scale(i) * rows.margin[i] / norm);
        }
        Some(out)
    }

    /// The point `z = L^{-T} w` of a whitened solution `w`.
    pub fn point(&self, w: &[f64]) -> Option<Vec<f64>> {
        let z = self.l.tr_solve_lower_triangular(&DVector::from_column_slice(w))?;
        Some(z.as_slice().to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `H` summed over blocks of `A^T` (the path above the design budget)
    /// gives the single product's whitening up to rounding, for both steps.
    #[test]
    fn blocked_whitening_matches_the_single_product() {
        let n = 40;
        let x: Vec<f64> = (0..n).flat_map(|i| [0.5, 0.1 + 0.02 * i as f64, 0.3 * (i % 5) as f64]).collect();
        let y: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * (i as f64 * 0.3).sin()).collect();
        let (lo, hi) = (y.iter().map(|v| v - 0.5).collect(), y.iter().map(|v| v + 0.5).collect());
        let idx = ratbrdf_eval::basis::multi_indices(3, &[0, 4, 2], false, 5).unwrap();
        let prep = Prepared::new(
            ratbrdf_eval::Parametrization::Native,
            ratbrdf_eval::Basis::Chebyshev,
            ratbrdf_eval::Prefactor::None,
            x,
            y,
            lo,
            hi,
            vec![0, 4, 2],
            idx,
            &crate::fit::QpSettings::default(),
        );
        let z0 = [1.0, 0.1, -0.05, 1.0, 0.02, 0.01];
        for gn in [false, true] {
            let one = Whitening::build(&prep, &z0, (3, 3), &[], gn, None).unwrap();
            let blocks = Whitening::build(&prep, &z0, (3, 3), &[], gn, Some(7)).unwrap();
            let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * x.abs().max(1.0));
            assert!(close(one.l.as_slice(), blocks.l.as_slice()), "{gn}");
            assert!(close(&one.e_white, &blocks.e_white) && close(&one.g, &blocks.g), "{gn}");
        }
    }

    #[test]
    fn whitened_rows_and_points_agree_with_the_original_rows() {
        let l = DMatrix::from_row_slice(3, 3, &[2.0, 0.0, 0.0, 0.5, 1.0, 0.0, -0.3, 0.2, 3.0]);
        let w = Whitening { l, e_white: vec![], e: vec![], g: vec![] };
        let mut rows = Rows::new(3);
        rows.push_normalised(&[1.0, -2.0, 0.5], 0.7);
        rows.push_normalised(&[0.0, 1.0, 1.0], 0.2);
        let white = w.rows(&rows, |_| 0.5).unwrap();
        let wpt = [0.3, -1.1, 2.0];
        let z = w.point(&wpt).unwrap();
        for i in 0..2 {
            let orig: f64 = rows.a[i * 3..i * 3 + 3].iter().zip(&z).map(|(a, b)| a * b).sum::<f64>();
            let wh: f64 = white.a[i * 3..i * 3 + 3].iter().zip(&wpt).map(|(a, b)| a * b).sum::<f64>();
            // r . z >= s m  <=>  r' . w >= s m / |L^-1 r|: the same ratio.
            let ratio_orig = orig / (0.5 * rows.margin[i]);
            let ratio_white = wh / white.margin[i];
            assert!((ratio_orig - ratio_white).abs() < 1e-12 * ratio_orig.abs().max(1.0), "{ratio_orig} {ratio_white}");
        }
    }
}
