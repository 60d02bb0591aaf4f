//! The nearest point of a polyhedron by the dual active-set method of
//! Goldfarb and Idnani (1983), for the QPs of the L2 steps
//! ([`super::qp::nearest_normalised`]):
//!
//! ```text
//! min 1/2 |w|^2 - g . w   s.t.   e . w = 1,   r_i . w >= m_i  (i < m)
//! ```
//!
//! with few variables (`n`, the coefficient count, at most a few hundred)
//! and many dense rows (`m`, hundreds to thousands). Clarabel's
//! interior-point solve of it factors a KKT matrix of `n + m` rows about
//! fifteen times, each a sparse LDL whose cost is `m n^2` scalar updates
//! (QDLDL was half of every L2 step's time, `docs/benchmarks.md`). The
//! dual method starts at the unconstrained minimum `w = g` and adds one
//! violated row at a time, keeping `w` the minimum over the rows added so
//! far; each addition costs one pass over the rows (`m n`) and a rotation
//! of an `n x n` basis (`n^2`), and only the rows that bind at the optimum
//! (at most `n`) and a few dropped on the way are ever added.
//!
//! The Hessian is the identity, so the method's basis `J` (with
//! `J' N = [R; 0]` for the matrix `N` of the active rows' normals, `R`
//! upper triangular) starts as `I` and stays orthogonal: every update is
//! a Givens rotation, the numerically stable form of the method. Each
//! step:
//!
//! 1. picks the most violated row `p` (the equality first), by slack over
//!    the row's norm; none violated beyond [`VIOLATION_TOL`]: optimal;
//! 2. with `d = J' n_p`, the primal direction is `z = J_2 d_2` (the part
//!    of `n_p` outside the active rows' span) and the dual one
//!    `r = R^{-1} d_1`;
//! 3. steps by `t = min(t_1, t_2)`: `t_2 = -s_p / (z . n_p)` makes row `p`
//!    hold, `t_1` is the largest step keeping the active inequalities'
//!    multipliers `u - t r` nonnegative; `t_2` adds `p`, `t_1` drops the
//!    row whose multiplier reaches 0 and steps again towards `p`; with
//!    both infinite the rows are inconsistent.
//!
//! The result is the exact optimum up to rounding. The callers check every
//! point exactly as they check Clarabel's. Rows shown inconsistent (the
//! violated row's normal a combination of the active ones that rules it
//! out, [`NoPoint::Inconsistent`]) give no point, as Clarabel's
//! `PrimalInfeasible` did; a failed run (a non-finite value, more than
//! [`MAX_STEPS`] steps a variable, an inconsistency its certificate does
//! not confirm) sends the QP to Clarabel.

/// A row is violated when its slack is below this times its norm and the
/// point's size (`max(1, |w|_inf)`): 1e-12 is a few thousand times `f64`'s
/// rounding of a dot product of 50-500 terms of unit rows, and four orders
/// below Clarabel's default feasibility tolerance (1e-8), which the points
/// of these QPs met before.
const VIOLATION_TOL: f64 = 1e-12;

/// `n_p` counts as in the span of the active rows when the part outside it
/// (`|d_2|`) is below this times `|n_p|`: then only the dual step is taken.
/// 1e-10 relative is far above the rounding of the rotations (about `n`
/// ulps of orthogonal updates) and below the angles between the distinct
/// rows of a working set; a row wrongly taken as independent only gives a
/// long primal step that the next additions correct, and the point is
/// checked exactly either way.
const DEPENDENT_TOL: f64 = 1e-10;

/// Steps at most, per variable (plus [`MAX_STEPS_EXTRA`]): each step adds
/// or drops a row, and the dual objective rises at every addition, so a
/// run needs about the number of rows that bind at the optimum (at most
/// `n`) plus those dropped on the way. The cap only stops a run that
/// rounding sends into a cycle, and bounds its cost (a step is one pass
/// over the rows) at about what Clarabel, which then takes the QP, spends.
const MAX_STEPS: usize = 8;

/// Steps allowed beyond [`MAX_STEPS`] per variable, for small problems.
const MAX_STEPS_EXTRA: usize = 64;

/// Why [`nearest`] gave no point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum NoPoint {
    /// The rows are inconsistent: the violated row's normal is a
    /// combination of the active rows' normals, with nonpositive weights
    /// on the inequalities, whose right-hand sides then rule the row out
    /// (checked on the rows themselves, to [`CERTIFICATE_TOL`]).
    Inconsistent,
    /// The run failed (the step cap, a non-finite value, a bad shape, or
    /// an inconsistency its own certificate does not confirm).
    Failed,
}

/// An inconsistency counts as shown ([`NoPoint::Inconsistent`]) when the
/// combination of the active normals matches the violated row's normal
/// to this times the sum of the magnitudes involved, and the right-hand
/// sides' gap exceeds this times theirs: 1e-9 is far above the rounding
/// of `n`-term sums and far below the gaps of real contradictions (the
/// capped L2 steps whose rows Clarabel also found infeasible).
const CERTIFICATE_TOL: f64 = 1e-9;

/// An active constraint: the equality, or inequality `i`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Active {
    Equality,
    Row(usize),
}

/// The minimiser of `1/2 |w|^2 - g . w` (`g = 0` when `None`) subject to
/// `e . w = 1` and `a_i . w >= margin_i`, with `a` the `m x n` rows in row
/// order (`a.len() == m n`). [`NoPoint`] says why there is no point: the
/// rows shown inconsistent, or a run that failed (see the module docs).
pub(crate) fn nearest(n: usize, a: &[f64], margin: &[f64], e: &[f64], g: Option<&[f64]>) -> Result<Vec<f64>, NoPoint> {
    use NoPoint::Failed;
    let m = margin.len();
    if a.len() != m * n || e.len() != n || g.is_some_and(|g| g.len() != n) || n == 0 {
        return Err(Failed);
    }
    let norms: Vec<f64> = a.chunks_exact(n).map(|r| dot(r, r).sqrt()).collect();
    let e_norm = dot(e, e).sqrt();
    if !(e_norm > 0.0) || norms.iter().any(|v| !v.is_finite()) {
        return Err(Failed);
    }
    // The equality's orientation once active (+1: e . w >= 1 was the side).
    let mut eq_sign = 1.0;
    // J, column-major: column j is `jm[j n .. (j + 1) n]`.
    let mut jm = vec![0.0; n * n];
    for j in 0..n {
        jm[j * n + j] = 1.0;
    }
    // R, column-major over the active rows: column c is `rm[c n .. c n + c + 1]`.
    let mut rm = vec![0.0; n * n];
    let mut act: Vec<Active> = Vec::with_capacity(n);
    let mut u: Vec<f64> = Vec::with_capacity(n);
    let mut w: Vec<f64> = g.map_or_else(|| vec![0.0; n], <[f64]>::to_vec);
    let mut d = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut r = vec![0.0; n];
    let mut np_row = vec![0.0; n];
    // Whether inequality i is active: an active row is never picked again.
    let mut is_active = vec![false; m];
    let mut steps = 0;
    let cap = MAX_STEPS * n + MAX_STEPS_EXTRA;
    loop {
        // 1. The row to add: the equality first, then the most violated row.
        let size = w.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        let p = if !act.contains(&Active::Equality) {
            Active::Equality
        } else {
            let mut worst = (-VIOLATION_TOL * size, usize::MAX);
            for (i, row) in a.chunks_exact(n).enumerate() {
                if norms[i] > 0.0 && !is_active[i] {
                    let s = (dot(row, &w) - margin[i]) / norms[i];
                    if s < worst.0 {
                        worst = (s, i);
                    }
                }
            }
            if worst.1 == usize::MAX {
                return if w.iter().all(|v| v.is_finite()) { Ok(w) } else { Err(Failed) };
            }
            Active::Row(worst.1)
        };
        // The normal and right-hand side of `p`, oriented so that `p` is
        // violated (`n_p . w < b_p`): the equality's side is where `w` is.
        let b_p = match p {
            Active::Equality => {
                let s = dot(e, &w) - 1.0;
                let sign = if s > 0.0 { -1.0 } else { 1.0 };
                np_row.iter_mut().zip(e).for_each(|(o, &v)| *o = sign * v);
                eq_sign = sign;
                sign
            }
            Active::Row(i) => {
                np_row.copy_from_slice(&a[i * n..(i + 1) * n]);
                margin[i]
            }
        };
        let np_norm = dot(&np_row, &np_row).sqrt();
        let mut u_p = 0.0;
        // 2-3. Step towards `p` until it is added; drop rows on the way.
        loop {
            steps += 1;
            if steps > cap {
                return Err(Failed);
            }
            let k = act.len();
            for (j, dj) in d.iter_mut().enumerate() {
                *dj = dot(&jm[j * n..(j + 1) * n], &np_row);
            }
            // z = J_2 d_2.
            z.iter_mut().for_each(|v| *v = 0.0);
            let mut d2 = 0.0;
            for j in k..n {
                d2 += d[j] * d[j];
                axpy(d[j], &jm[j * n..(j + 1) * n], &mut z);
            }
            // r = R^{-1} d_1 (back substitution).
            for c in (0..k).rev() {
                let mut s = d[c];
                for cc in c + 1..k {
                    s -= rm[cc * n + c] * r[cc];
                }
                r[c] = s / rm[c * n + c];
            }
            // The largest dual step that keeps the inequalities' multipliers >= 0.
            let mut t1 = f64::INFINITY;
            let mut drop = usize::MAX;
            for c in 0..k {
                if act[c] != Active::Equality && r[c] > 0.0 {
                    let t = u[c] / r[c];
                    if t < t1 {
                        (t1, drop) = (t, c);
                    }
                }
            }
            let dependent = d2.sqrt() <= DEPENDENT_TOL * np_norm;
            let t2 = if dependent {
                f64::INFINITY
            } else {
                let s_p = dot(&np_row, &w) - b_p;
                (-s_p / d2).max(0.0)
            };
            let t = t1.min(t2);
            if !t.is_finite() {
                // Dependent on the active rows and no multiplier limits the
                // step: the rows are inconsistent if the combination says so.
                return Err(inconsistency(n, a, margin, e, eq_sign, &act, &r[..k], &np_row, b_p));
            }
            if !dependent {
                axpy(t, &z, &mut w);
            }
            for c in 0..k {
                u[c] -= t * r[c];
            }
            u_p += t;
            if t2 <= t1 {
                // Full step: `p` joins. Rotate d_2 onto its first entry.
                for j in (k + 1..n).rev() {
                    let (x, y) = (d[j - 1], d[j]);
                    if y == 0.0 {
                        continue;
                    }
                    let h = x.hypot(y);
                    let (c, s) = (x / h, y / h);
                    d[j - 1] = h;
                    d[j] = 0.0;
                    rotate(&mut jm, n, j - 1, j, c, s);
                }
                rm[k * n..k * n + k + 1].copy_from_slice(&d[..=k]);
                if let Active::Row(i) = p {
                    is_active[i] = true;
                }
                act.push(p);
                u.push(u_p);
                break;
            }
            // Partial step: row `drop` leaves; R's columns after it shift
            // left and rotations restore its triangle (and J alike).
            if let Active::Row(i) = act.remove(drop) {
                is_active[i] = false;
            }
            u.remove(drop);
            for c in drop..k - 1 {
                let (src, dst) = ((c + 1) * n, c * n);
                rm.copy_within(src..src + c + 2, dst);
                rm[dst + c + 2..dst + n].iter_mut().for_each(|v| *v = 0.0);
            }
            rm[(k - 1) * n..k * n].iter_mut().for_each(|v| *v = 0.0);
            for c in drop..k - 1 {
                let (x, y) = (rm[c * n + c], rm[c * n + c + 1]);
                if y == 0.0 {
                    continue;
                }
                let h = x.hypot(y);
                let (cs, sn) = (x / h, y / h);
                for col in c..k - 1 {
                    let (p0, p1) = (rm[col * n + c], rm[col * n + c + 1]);
                    rm[col * n + c] = cs * p0 + sn * p1;
                    rm[col * n + c + 1] = -sn * p0 + cs * p1;
                }
                rm[c * n + c + 1] = 0.0;
                rotate(&mut jm, n, c, c + 1, cs, sn);
            }
            if !w.iter().all(|v| v.is_finite()) {
                return Err(Failed);
            }
        }
    }
}

/// Whether `n_p = sum_c r_c n_c` over the active rows (`n_c` the row, or
/// `eq_sign e` for the equality) with `r_c <= 0` on every inequality shows
/// the rows inconsistent: every feasible `w` then has `n_p . w = sum_c r_c
/// n_c . w <= sum_c r_c b_c`, which must be below `b_p` by a clear gap.
#[allow(clippy::too_many_arguments)]
fn inconsistency(
    n: usize,
    a: &[f64],
    margin: &[f64],
    e: &[f64],
    eq_sign: f64,
    act: &[Active],
    r: &[f64],
    np_row: &[f64],
    b_p: f64,
) -> NoPoint {
    let mut res = np_row.to_vec();
    let mut scale = np_row.iter().map(|v| v.abs()).sum::<f64>();
    let mut rhs = 0.0;
    let mut rhs_scale = b_p.abs();
    for (&c, &rc) in act.iter().zip(r) {
        let (row, b): (Vec<f64>, f64) = match c {
            Active::Equality => (e.iter().map(|v| eq_sign * v).collect(), eq_sign),
            Active::Row(i) => {
                if rc > 0.0 {
                    return NoPoint::Failed;
                }
                (a[i * n..(i + 1) * n].to_vec(), margin[i])
            }
        };
        axpy(-rc, &row, &mut res);
        scale += rc.abs() * row.iter().map(|v| v.abs()).sum::<f64>();
        rhs += rc * b;
        rhs_scale += (rc * b).abs();
    }
    let residual = res.iter().map(|v| v.abs()).sum::<f64>();
    if residual <= CERTIFICATE_TOL * scale && b_p - rhs > CERTIFICATE_TOL * rhs_scale {
        NoPoint::Inconsistent
    } else {
        NoPoint::Failed
    }
}

/// `x . y`.
fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// `y += t x`.
fn axpy(t: f64, x: &[f64], y: &mut [f64]) {
    y.iter_mut().zip(x).for_each(|(o, &v)| *o += t * v);
}

/// Columns `i` and `j` of the column-major `n x n` matrix `jm` become
/// `c J_i + s J_j` and `-s J_i + c J_j`.
fn rotate(jm: &mut [f64], n: usize, i: usize, j: usize, c: f64, s: f64) {
    let (lo, hi) = jm.split_at_mut(j * n);
    let ci = &mut lo[i * n..(i + 1) * n];
    let cj = &mut hi[..n];
    for (x, y) in ci.iter_mut().zip(cj.iter_mut()) {
        let (a, b) = (*x, *y);
        *x = c * a + s * b;
        *y = -s * a + c * b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The KKT conditions of the problem at `w` with multipliers found by
    /// least squares on the rows that bind: feasibility, and `w - g` in the
    /// cone of the binding rows' normals and `+-e` (checked by projecting
    /// `w - g` on their span and requiring nonnegative multipliers).
    fn kkt_residual(n: usize, a: &[f64], margin: &[f64], e: &[f64], g: &[f64], w: &[f64]) -> (f64, f64) {
        let mut worst_slack = (dot(e, w) - 1.0).abs();
        let mut bind = vec![];
        for (i, row) in a.chunks_exact(n).enumerate() {
            let s = dot(row, w) - margin[i];
            worst_slack = worst_slack.max(-s);
            if s.abs() < 1e-7 {
                bind.push(i);
            }
        }
        // Solve min |sum_j l_j N_j - (w - g)| over the binding rows and e.
        let k = bind.len() + 1;
        let mut nm = nalgebra::DMatrix::<f64>::zeros(n, k);
        for c in 0..n {
            nm[(c, 0)] = e[c];
        }
        for (j, &i) in bind.iter().enumerate() {
            for c in 0..n {
                nm[(c, j + 1)] = a[i * n + c];
            }
        }
        let rhs = nalgebra::DVector::from_iterator(n, w.iter().zip(g).map(|(x, y)| x - y));
        let svd = nm.clone().svd(true, true);
        let l = svd.solve(&rhs, 1e-12).unwrap();
        let res = (&nm * &l - &rhs).norm();
        let neg = l.iter().skip(1).fold(0.0f64, |s, &v| s.max(-v));
        (worst_slack, res.max(neg))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// On random problems with a known feasible point, the result is
        /// feasible and optimal (KKT) to 1e-9.
        #[test]
        fn the_result_meets_the_kkt_conditions(
            n in 2usize..12,
            m in 1usize..60,
            seed in 0u64..u64::MAX,
            shift in prop::bool::ANY,
        ) {
            let mut s = seed | 1;
            let mut rnd = move || {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            };
            let e: Vec<f64> = (0..n).map(|_| rnd()).collect();
            // A feasible point: on e . w = 1, the rows' margins below it.
            let mut x0: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let ee = dot(&e, &e);
            let k = (1.0 - dot(&e, &x0)) / ee;
            x0.iter_mut().zip(&e).for_each(|(x, v)| *x += k * v);
            let a: Vec<f64> = (0..m * n).map(|_| rnd()).collect();
            let margin: Vec<f64> = a.chunks_exact(n).map(|r| dot(r, &x0) - 0.1 * (rnd() + 1.0)).collect();
            let g: Vec<f64> = if shift { (0..n).map(|_| 3.0 * rnd()).collect() } else { vec![0.0; n] };
            let w = nearest(n, &a, &margin, &e, shift.then_some(&g[..])).expect("a feasible problem");
            let (slack, kkt) = kkt_residual(n, &a, &margin, &e, &g, &w);
            prop_assert!(slack < 1e-9, "rows missed by {slack}");
            prop_assert!(kkt < 1e-7, "KKT residual {kkt}");
        }
    }

    /// Rows that contradict each other are shown inconsistent, not given a
    /// point; with the equality in the contradiction too.
    #[test]
    fn inconsistent_rows_are_shown_inconsistent() {
        // w_0 >= 1 and -w_0 >= 0 (w_0 <= 0), with e = (0, 1).
        let a = [1.0, 0.0, -1.0, 0.0];
        let margin = [1.0, 0.0];
        assert_eq!(nearest(2, &a, &margin, &[0.0, 1.0], None), Err(NoPoint::Inconsistent));
        // e . w = w_0 + w_1 = 1 with w_0 >= 1 and w_1 >= 0.5.
        let a = [1.0, 0.0, 0.0, 1.0];
        let margin = [1.0, 0.5];
        assert_eq!(nearest(2, &a, &margin, &[1.0, 1.0], None), Err(NoPoint::Inconsistent));
    }

    /// Rows that meet in one point only are consistent: no inconsistency
    /// is claimed where the gap is zero.
    #[test]
    fn rows_that_just_meet_give_their_point() {
        // e . w = w_0 + w_1 = 1 with w_0 >= 0.5 and w_1 >= 0.5.
        let w = nearest(2, &[1.0, 0.0, 0.0, 1.0], &[0.5, 0.5], &[1.0, 1.0], Some(&[3.0, -3.0])).unwrap();
        assert!((w[0] - 0.5).abs() < 1e-12 && (w[1] - 0.5).abs() < 1e-12, "{w:?}");
    }

    /// A small problem solved by hand: min |w|^2 / 2 with w_1 = 1 and
    /// w_0 + w_1 >= 3 has the optimum (2, 1).
    #[test]
    fn a_problem_solved_by_hand() {
        let w = nearest(2, &[1.0, 1.0], &[3.0], &[0.0, 1.0], None).unwrap();
        assert!((w[0] - 2.0).abs() < 1e-14 && (w[1] - 1.0).abs() < 1e-14, "{w:?}");
    }
}
