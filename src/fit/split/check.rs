//! The exact check of a candidate point: every sample against its segment
//! (`lo <= c P / Q <= hi`, `Q > 0`), `Q` (and with positive segments `P`)
//! on the pole grids, the errors, the evaluation condition and the point's
//! margin over the full problem's rows ([`check_point`]).

use crate::fit::prepared::{Prepared, RowScratch};
use crate::fit::tolerances::{NONNEG_MARGIN, POLE_MARGIN, POLE_MIN_REL, SAMPLE_MARGIN};

/// Grid points that fail the check and join the pole rows per round.
pub(super) const POLE_BATCH: usize = 64;

/// Floor of the relative segment width used to scale sample margins, so
/// that a zero-width segment still demands a strictly positive margin (and
/// is therefore infeasible, as no smooth function meets it exactly in
/// floating point).
pub(super) const MIN_RELATIVE_WIDTH: f64 = 1e-12;

/// Relative width `(hi - lo) / (|hi| + |lo|)` of a segment, in `(0, 1]`.
/// Sample rows require the margin `SAMPLE_MARGIN * w`: a fit whose error is
/// a fixed fraction of every segment then has a max-margin value of order 1
/// whatever the tolerance, so the infeasibility threshold of the
/// max-margin problem means "no fit uses more than 1e-9 of its segments'
/// room" on tight and loose tolerances alike (with unit margins a provably
/// feasible fit at dt = 1e-8 had margin 7e-11 and was called infeasible).
/// An unbounded segment (no tolerance: `hi = +inf`, or `lo = -inf`
/// without the positive clamp) has relative width 1.
pub(super) fn relative_width(lo: f64, hi: f64) -> f64 {
    if !(lo.is_finite() && hi.is_finite()) {
        return 1.0;
    }
    ((hi - lo) / (hi.abs() + lo.abs() + f64::MIN_POSITIVE)).clamp(MIN_RELATIVE_WIDTH, 1.0)
}

/// Exact check of a candidate point against every sample and the pole grid.
#[derive(Clone)]
pub(super) struct Check {
    /// (normalised violation, sample, upper side)
    pub(super) violations: Vec<(f64, usize, bool)>,
    /// (Q / sum|b|, grid point)
    pub(super) grid_violations: Vec<(f64, usize)>,
    /// (P / sum|a|, grid point) where the numerator is below
    /// [`POLE_MIN_REL`] of its coefficient sum (with [`Prepared::nonneg`]).
    pub(super) num_violations: Vec<(f64, usize)>,
    /// The [`POLE_BATCH`] grid points of smallest `Q / sum|b|` (passing or
    /// not); empty when some sample is violated (then they are not used).
    pub(super) grid_lowest: Vec<(f64, usize)>,
    pub(super) linf: f64,
    pub(super) l2: f64,
    pub(super) q_min_rel: f64,
    /// The evaluation condition over the samples; 0 (not computed) when
    /// some sample is outside (`violations` not empty).
    pub(super) eval_condition: f64,
    /// The point's relative margin over the full problem's rows (every
    /// sample side, both pole grids): `min_i r_i . z / (m_i |z|_inf)` with
    /// `r_i` the unit row and `m_i` its margin, the quantity an
    /// infeasibility proof's `proof_margin` bounds. Over the grids only
    /// when some sample is outside: only a point with every sample inside
    /// is accepted, so only then is it computed in full.
    pub(super) margin: f64,
}

/// The segment of the samples an outlier budget excludes: the channel's
/// whole range `[min lo, max hi]`. An excluded sample is still held inside
/// it, so that the fit cannot run off where nothing else constrains it
/// (without it, the yellow dense retro half at dt 0.5 with a 2% budget had
/// a fit of 555 at a sample of value 14.8, measured 2026-12-17).
pub(super) fn envelope(prep: &Prepared) -> (f64, f64) {
    let lo = prep.lo.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = prep.hi.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// The row norms [`check_point`] divides by, fixed for a split's sizes
/// `(np, nq)`: computed at a split's first check instead of in every
/// check (over the 15,625 fine-grid points that was a third of a check's
/// work). Each is the same expression the check evaluated before, so a
/// check's results are bitwise the same.
pub(super) struct RowNorms {
    np: usize,
    nq: usize,
    grids: std::cell::OnceCell<GridNorms>,
    /// Per sample `(c^2 |B_p|^2, |B_q|^2)`, for the margin of a point with
    /// every sample inside; computed at the first such check.
    samples: std::cell::OnceCell<Vec<(f64, f64)>>,
}

/// The grid rows' norms of [`RowNorms`].
pub(super) struct GridNorms {
    /// `|B_q(g)|` over `Q`'s terms at each coarse grid point.
    coarse_q: Vec<f64>,
    /// `|B_q(g)|` at each fine grid point.
    fine_q: Vec<f64>,
    /// `|B_p(g)|` at each fine grid point (with [`Prepared::nonneg`], else empty).
    fine_p: Vec<f64>,
}

impl RowNorms {
    pub(super) fn new(np: usize, nq: usize) -> RowNorms {
        RowNorms { np, nq, grids: std::cell::OnceCell::new(), samples: std::cell::OnceCell::new() }
    }

    pub(super) fn grids(&self, prep: &Prepared) -> &GridNorms {
        let (np, nq) = (self.np, self.nq);
        self.grids.get_or_init(|| {
            let norm = |row: &[f64], k: usize| row[..k].iter().map(|v| v * v).sum::<f64>().sqrt();
            GridNorms {
                coarse_q: (0..prep.coarse_len()).map(|g| norm(prep.coarse_q(g), nq)).collect(),
                fine_q: (0..prep.fine_len()).map(|g| norm(prep.fine_q(g), nq)).collect(),
                fine_p: if prep.nonneg {
                    (0..prep.fine_len()).map(|g| norm(prep.fine_p(g), np)).collect()
                } else {
                    vec![]
                },
            }
        })
    }

    pub(super) fn samples(&self, prep: &Prepared) -> &[(f64, f64)] {
        let (np, nq) = (self.np, self.nq);
        self.samples.get_or_init(|| {
            let mut scratch = RowScratch::default();
            (0..prep.len())
                .map(|i| {
                    let (prow, qrow) = prep.rows(i, np, nq, &mut scratch);
                    let p2: f64 = prow[..np].iter().map(|v| v * v).sum::<f64>() * prep.c[i] * prep.c[i];
                    let q2: f64 = qrow[..nq].iter().map(|v| v * v).sum();
                    (p2, q2)
                })
                .collect()
        })
    }
}

/// Checks `z` against every sample; those with `skip[i]` (the excluded
/// outliers of a budget; `skip` may be empty) against the [`envelope`]
/// only, and they count nowhere else: not in the errors, not in the
/// margin, not in the condition number.
/// `norms` are the split's ([`RowNorms`]).
pub(super) fn check_point(prep: &Prepared, z: &[f64], np: usize, skip: &[bool], norms: &RowNorms) -> Check {
    let (a, b) = z.split_at(np);
    let mut violations = vec![];
    let mut sum2 = 0.0;
    let mut linf: f64 = 0.0;
    let mut cond: f64 = 0.0;
    let zmax = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut margin = f64::INFINITY;
    let mut kept = 0usize;
    let env = if skip.is_empty() { (0.0, 0.0) } else { envelope(prep) };
    // Pass 1: which samples are outside, and the errors. The margin and the
    // condition (pass 2) matter only for a point that may be verified, so
    // rounds that add samples, most rounds, skip their four extra dot
    // products a sample.
    let n = prep.len();
    let mut scratch = RowScratch::default();
    let mut pq = Vec::with_capacity(n);
    for i in 0..n {
        let (p, q) = prep.parts_with(i, a, b, &mut scratch);
        pq.push((p, q));
        let f = p / q;
        if skip.get(i).copied().unwrap_or(false) {
            if !(q > 0.0 && f >= env.0 && f <= env.1) {
                let upper = !(q > 0.0) || f > env.1;
                violations.push((if q > 0.0 { (f - env.1).max(env.0 - f) } else { 1.0 }, i, upper));
            }
            continue;
        }
        kept += 1;
        let ok_q = q > 0.0;
        // Ordering key only: violation of the row over a bound of its norm.
        if !ok_q || f > prep.hi[i] {
            let v = (p - prep.hi[i] * q).max(0.0) + if ok_q { 0.0 } else { 1.0 };
            violations.push((v / (prep.c[i].abs() + prep.hi[i].abs() + 1e-300), i, true));
        }
        if !ok_q || f < prep.lo[i] {
            let v = (prep.lo[i] * q - p).max(0.0) + if ok_q { 0.0 } else { 1.0 };
            violations.push((v / (prep.c[i].abs() + prep.lo[i].abs() + 1e-300), i, false));
        }
        let e = f - prep.y[i];
        sum2 += e * e;
        linf = linf.max(e.abs());
    }
    // Pass 2 (every sample inside): the margin over the sample rows and the
    // evaluation condition. Left at their initial values otherwise.
    if violations.is_empty() {
        let sample_norms = norms.samples(prep);
        let span = value_span(prep);
        for (i, &(p, q)) in pq.iter().enumerate() {
            if skip.get(i).copied().unwrap_or(false) {
                continue;
            }
            let (p2, q2) = sample_norms[i];
            let m = SAMPLE_MARGIN * relative_width(prep.lo[i], prep.hi[i]) * zmax;
            for (bound, value) in [(prep.hi[i], prep.hi[i] * q - p), (prep.lo[i], p - prep.lo[i] * q)] {
                // An unbounded side (no tolerance) has no row.
                if !bound.is_finite() {
                    continue;
                }
                let norm = (p2 + bound * bound * q2).sqrt();
                if norm > 0.0 {
                    margin = margin.min(value / norm / m);
                }
            }
            cond = cond.max(condition_at(prep, i, a, b, (p, q), span, &mut scratch));
        }
    }
    let s_abs: f64 = b.iter().map(|v| v.abs()).sum();
    let mut grid_violations = vec![];
    let mut q_min_rel = f64::INFINITY;
    // The lowest grid points are used only in witness rounds (every sample fits).
    let want_lowest = violations.is_empty();
    let mut all = Vec::with_capacity(if want_lowest { prep.fine_len() } else { 0 });
    let pole_margin = |row: &[f64], norm: f64| {
        let q: f64 = b.iter().zip(row).map(|(x, y)| x * y).sum();
        (q, if norm > 0.0 { q / norm / (POLE_MARGIN * zmax) } else { f64::INFINITY })
    };
    let grid_norms = norms.grids(prep);
    for g in 0..prep.coarse_len() {
        margin = margin.min(pole_margin(prep.coarse_q(g), grid_norms.coarse_q[g]).1);
    }
    for g in 0..prep.fine_len() {
        let (q, mg) = pole_margin(prep.fine_q(g), grid_norms.fine_q[g]);
        margin = margin.min(mg);
        let rel = q / s_abs;
        q_min_rel = q_min_rel.min(rel);
        if !(rel >= POLE_MIN_REL) {
            grid_violations.push((rel, g));
        }
        if want_lowest {
            all.push((rel, g));
        }
    }
    // The numerator on the same grid, where `f >= 0` is required.
    let mut num_violations = vec![];
    if prep.nonneg {
        let a_abs: f64 = a.iter().map(|v| v.abs()).sum();
        for g in 0..prep.fine_len() {
            let p: f64 = a.iter().zip(prep.fine_p(g)).map(|(x, y)| x * y).sum();
            let norm = grid_norms.fine_p[g];
            if norm > 0.0 {
                margin = margin.min(p / norm / (NONNEG_MARGIN * zmax));
            }
            let rel = p / a_abs;
            if !(rel >= POLE_MIN_REL) {
                num_violations.push((rel, g));
            }
        }
    }
    let order = |x: &(f64, usize), y: &(f64, usize)| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1));
    if all.len() > POLE_BATCH {
        all.select_nth_unstable_by(POLE_BATCH, order);
        all.truncate(POLE_BATCH);
    }
    all.sort_by(order);
    Check {
        violations,
        grid_violations,
        num_violations,
        grid_lowest: all,
        linf,
        l2: (sum2 / kept.max(1) as f64).sqrt(),
        q_min_rel,
        eval_condition: cond,
        margin,
    }
}

/// The evaluation condition of `c P / Q` at sample `i`, with `(p, q)` its
/// values `(c P, Q)`: `(|c| sum|a_k B_k| + |f| sum|b_k B_k|) / (|Q| s)`,
/// the relative error of evaluating `f` from rounded terms, `s` the larger
/// of `|f|` and the segment's width; for an unbounded segment (no
/// tolerance), of `|f|` and `span`, the largest `|y|` of the channel
/// ([`value_span`]): without a tolerance the data's own range is the unit
/// an error is read in. `scratch` holds rows computed on demand.
pub(super) fn condition_at(
    prep: &Prepared,
    i: usize,
    a: &[f64],
    b: &[f64],
    (p, q): (f64, f64),
    span: f64,
    scratch: &mut RowScratch,
) -> f64 {
    let f = p / q;
    let (prow, qrow) = prep.rows(i, a.len(), b.len(), scratch);
    let pa: f64 = a.iter().zip(prow).map(|(x, y)| (x * y).abs()).sum();
    let qa: f64 = b.iter().zip(qrow).map(|(x, y)| (x * y).abs()).sum();
    let width = prep.hi[i] - prep.lo[i];
    let scale = f.abs().max(if width.is_finite() { width } else { span }).max(f64::MIN_POSITIVE);
    (prep.c[i].abs() * pa + f.abs() * qa) / (q.abs() * scale)
}

/// The largest `|y|` of the channel's samples: the scale of the evaluation
/// condition at a sample without a tolerance ([`condition_at`]).
pub(super) fn value_span(prep: &Prepared) -> f64 {
    prep.y.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}
