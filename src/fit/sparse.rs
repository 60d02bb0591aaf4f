//! Sparse term selection (`--terms sparse`, [`super::SparseTerms`];
//! `docs/method.md` section 7b).
//!
//! A minimal-count search over a family's prefixes proves that no prefix
//! with fewer coefficients fits; a set that skips terms of the prefix and
//! takes terms beyond it may. This module chooses the order in which the
//! search takes terms, from the band itself:
//!
//! 1. **Dictionary.** Every term of total degree at most
//!    [`super::SparseTerms::degree`] under the degree caps, for both `P`
//!    and `Q` (85 terms each in the retroreflection files at degree 7,
//!    where the incidence takes 3 values).
//! 2. **Reweighted L1** (Candes, Wakin and Boyd 2008). Over the whole
//!    dictionary, the LP `min sum_k w_k |z_k|` subject to the band's rows
//!    (every sample inside its segment with the exact fit's margins, `Q`
//!    and, with the positivity proof, `P` above their floors on the pole
//!    grids), on the exact fit's growing active set. The first weights are
//!    each term's contribution scale, `w_k = mean_i |c_i B_k(x_i)|` for
//!    `P` and `mean_i |y_i B_k(x_i)|` for `Q`, so that the objective
//!    compares what the terms add to the fit and not how the basis is
//!    scaled; each later weighting is `w_k = s_k / (|z_k| s_k + eps m)`
//!    with `s_k` that scale, `m` the largest `|z_j| s_j` of the same
//!    polynomial and `eps` = [`REWEIGHT_EPS`], which makes the objective
//!    approach the number of terms used.
//! 3. **Orders.** At each weighting's point, each polynomial's terms in
//!    order of their share `|z_k| s_k / m`, largest first; terms below
//!    [`SUPPORT_SHARE`] (outside the support) follow in the dictionary's
//!    order. The search runs on each distinct weighting's order, the last
//!    weighting's first, and then on the family's own order, as on a
//!    family's (the splits `(np, nq)` take the first `np` and `nq`), each
//!    up to the best size so far; the fewest coefficients win, then the
//!    lowest L2, then the earlier order.
//!    So the answer is never larger than the family's.
//! 4. **Drop moves.** After a minimal-count search, pruning
//!    ([`super::prune`], [`super::SparseTerms::prune`], by default the 8
//!    terms of smallest share per step) drops terms of the answer one at a
//!    time while the refit stays verified and certified.
//!
//! Every step is deterministic and runs on one thread, so the chosen terms
//! do not depend on the thread count. What the search then proves minimal
//! is minimal among prefixes of the chosen orders only: the report says so.

use super::prepared::{Prepared, TermLists};
use super::search::Ctx;
use super::settings::SparseTerms;
use super::split::{reweighted_l1, L1End};
use ratbrdf_eval::basis::{multi_indices, MAX_DEGREE};

/// The `eps` of the reweighting, relative to a polynomial's largest
/// contribution: terms whose share is well above it count about 1 in the
/// objective, those well below it cost their share / eps. Candes, Wakin and
/// Boyd (2008) advise `eps` a little below the shares one wants kept; the
/// limit here is the LP's conditioning. With 1e-2 the weights of the second
/// weighting spanned a factor 130 on the yellow dense retro half (dt 0.5)
/// and its solve ended `NumericalError` at screening and full precision
/// alike; with 1e-1 every weighting settled (2026-12-25).
pub const REWEIGHT_EPS: f64 = 1e-1;

/// Share below which a term counts as outside the L1 point's support. The
/// LP's vertex leaves the terms it does not use at zero to the solver's
/// tolerance (1e-8 relative to the point's size), far below any share a fit
/// uses (above [`REWEIGHT_EPS`]).
pub const SUPPORT_SHARE: f64 = 1e-6;

/// What the selection did, for the report.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SparseSelection {
    /// Terms in the dictionary of each polynomial.
    pub dictionary: usize,
    /// Terms of `P` and of `Q` in the last L1 point's support.
    pub support: (usize, usize),
    /// Weightings that settled (of [`SparseTerms::weightings`]).
    pub weightings: usize,
    /// Of those, the ones whose point met every sample but missed rows it
    /// had (to the solver's accuracy on a thin band) or lost its margin
    /// before every grid row was in: good enough to rank terms by.
    pub approximate: usize,
    /// Term orders searched: the family's, then one per distinct weighting.
    pub orders: usize,
    /// LP solves over the path.
    pub solves: usize,
    /// Active rows at the end.
    pub rows: usize,
    /// Whether the band is infeasible over the whole dictionary.
    pub infeasible: bool,
    /// Seconds spent.
    pub seconds: f64,
}

/// Number of multi-indices of total degree at most `d` with `k_j <= caps[j]`
/// (`separable`: at most one nonzero degree).
fn count_up_to(caps: &[usize], separable: bool, d: usize) -> usize {
    if separable {
        return 1 + caps.iter().map(|&c| c.min(d)).sum::<usize>();
    }
    // ways[s]: index prefixes of total degree s.
    let mut ways = vec![0usize; d + 1];
    ways[0] = 1;
    for &c in caps {
        let mut next = vec![0usize; d + 1];
        for (s, &w) in ways.iter().enumerate().filter(|(_, &w)| w > 0) {
            for k in 0..=c.min(d - s) {
                next[s + k] += w;
            }
        }
        ways = next;
    }
    ways.iter().sum()
}

/// The dictionary: every term of total degree at most `degree` under
/// `caps`, in the total-degree order.
pub fn dictionary(dim: usize, caps: &[usize], separable: bool, degree: usize) -> Vec<Vec<u32>> {
    let caps: Vec<usize> = caps.iter().map(|&c| c.min(MAX_DEGREE)).collect();
    let n = count_up_to(&caps, separable, degree);
    multi_indices(dim, &caps, separable, n).unwrap_or_default()
}

/// Each term's contribution scale over the samples: `mean_i |c_i B_k(x_i)|`
/// for `P`, `mean_i |y_i B_k(x_i)|` for `Q` (a floor keeps it positive).
fn scales(prep: &Prepared) -> (Vec<f64>, Vec<f64>) {
    let (mut sp, mut sq) = (vec![0.0f64; prep.kp()], vec![0.0f64; prep.kq()]);
    let mut scratch = crate::fit::prepared::RowScratch::default();
    for i in 0..prep.len() {
        let (prow, qrow) = prep.rows(i, prep.kp(), prep.kq(), &mut scratch);
        for (s, b) in sp.iter_mut().zip(prow) {
            *s += (prep.c[i] * b).abs();
        }
        let y = prep.y[i].abs();
        for (s, b) in sq.iter_mut().zip(qrow) {
            *s += y * b.abs();
        }
    }
    let n = prep.len().max(1) as f64;
    for s in sp.iter_mut().chain(sq.iter_mut()) {
        *s = (*s / n).max(f64::MIN_POSITIVE);
    }
    (sp, sq)
}

/// Shares `|z_k| s_k / max_j |z_j| s_j` of one polynomial.
fn shares(z: &[f64], s: &[f64]) -> Vec<f64> {
    let c: Vec<f64> = z.iter().zip(s).map(|(z, s)| z.abs() * s).collect();
    let m = c.iter().copied().fold(0.0f64, f64::max).max(f64::MIN_POSITIVE);
    c.iter().map(|v| v / m).collect()
}

/// The reweighted weights of one polynomial from its previous point:
/// `w_k = s_k / (m (share_k + eps))`, so that `w_k |z_k|` is
/// `share_k / (share_k + eps)`, about 1 for a term in use and its share
/// over `eps` for one that is not.
fn reweight(z: &[f64], s: &[f64]) -> Vec<f64> {
    let m = z.iter().zip(s).map(|(z, s)| z.abs() * s).fold(0.0f64, f64::max).max(f64::MIN_POSITIVE);
    shares(z, s).iter().zip(s).map(|(sh, s)| s / (m * (sh + REWEIGHT_EPS))).collect()
}

/// `terms` ordered by `share`, largest first, those below
/// [`SUPPORT_SHARE`] after in their given order; ties keep the given order.
fn ranked(terms: &[Vec<u32>], share: &[f64]) -> (Vec<Vec<u32>>, usize) {
    let mut order: Vec<usize> = (0..terms.len()).collect();
    let inside = |k: usize| share[k] >= SUPPORT_SHARE;
    order.sort_by(|&a, &b| {
        inside(b)
            .cmp(&inside(a))
            .then(if inside(a) { share[b].total_cmp(&share[a]) } else { a.cmp(&b) })
            .then(a.cmp(&b))
    });
    let support = (0..terms.len()).filter(|&k| inside(k)).count();
    (order.into_iter().map(|k| terms[k].clone()).collect(), support)
}

/// The term orders to search for `prep`, with their labels: one per
/// settled L1 weighting (the module docs' order at that weighting's point,
/// without repeats), the last weighting's first, then `prep`'s own
/// family's order; and what the selection did.
pub(crate) fn term_orders(ctx: &Ctx, prep: &Prepared, sp: &SparseTerms) -> (Vec<(String, Prepared)>, SparseSelection) {
    let start = std::time::Instant::now();
    let dict = dictionary(prep.dim, &prep.caps, ctx.s.separable, sp.degree);
    let full = prep.with_term_lists(TermLists::shared(dict.clone()));
    let (np, nq) = (full.kp(), full.kq());
    let (sp_scale, sq_scale) = scales(&full);
    let path = reweighted_l1(&full, (np, nq), &ctx.s.qp, ctx.deadline, sp.weightings, |prev| match prev {
        None => sp_scale.iter().chain(&sq_scale).copied().collect(),
        Some(z) => {
            let mut w = reweight(&z[..np], &sp_scale);
            w.extend(reweight(&z[np..], &sq_scale));
            w
        }
    });
    let mut sel = SparseSelection {
        dictionary: dict.len(),
        support: (0, 0),
        weightings: path.points.len(),
        approximate: path.approximate,
        solves: path.solves,
        rows: path.rows,
        infeasible: path.end == L1End::Infeasible,
        orders: 1,
        seconds: 0.0,
    };
    // One order per weighting, without repeats, labelled by the first
    // weighting that gave it.
    let mut lists: Vec<(usize, TermLists)> = vec![];
    for (k, z) in path.points.iter().enumerate() {
        let (p, kp) = ranked(&dict, &shares(&z[..np], &sp_scale));
        let (q, kq) = ranked(&dict, &shares(&z[np..], &sq_scale));
        sel.support = (kp, kq);
        let l = TermLists { p, q, centred: vec![] };
        if !lists.iter().any(|(_, m)| *m == l) {
            lists.push((k + 1, l));
        }
    }
    // The most reweighted (sparsest) first, the family's last: each search
    // runs only up to the best size so far, and the family's prefixes,
    // usually the largest answer, then stop early (light-view on the
    // yellow dense file: 84 coefficients and 181 s on its own).
    let mut out: Vec<(String, Prepared)> =
        lists.into_iter().rev().map(|(k, l)| (format!("L1 order {k}"), prep.with_term_lists(l))).collect();
    out.push(("the family's order".into(), prep.clone()));
    sel.orders = out.len();
    sel.seconds = start.elapsed().as_secs_f64();
    (out, sel)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dictionary_counts_match_enumeration() {
        for (caps, d) in [(vec![2, 31, 31], 8), (vec![3, 3], 4), (vec![0, 5, 1], 3), (vec![31], 0)] {
            let got = dictionary(caps.len(), &caps, false, d);
            let mut want = 0;
            let total: usize = caps.iter().map(|&c| c + 1).product();
            for code in 0..total {
                let (mut r, mut sum, mut ok) = (code, 0, true);
                for &c in &caps {
                    let k = r % (c + 1);
                    r /= c + 1;
                    sum += k;
                    ok &= k <= c;
                }
                want += usize::from(ok && sum <= d);
            }
            assert_eq!(got.len(), want, "caps {caps:?} degree {d}");
            assert!(got.iter().all(|k| k.iter().sum::<u32>() as usize <= d));
        }
        assert_eq!(dictionary(3, &[2, 31, 31], false, 8).len(), 109);
        assert_eq!(dictionary(3, &[2, 31, 31], true, 8).len(), 1 + 2 + 8 + 8);
    }

    #[test]
    fn ranking_puts_the_support_first_by_share() {
        let terms: Vec<Vec<u32>> = (0..5).map(|k| vec![k]).collect();
        let (r, n) = ranked(&terms, &[0.0, 0.5, 1e-9, 1.0, 0.5]);
        assert_eq!(n, 3);
        assert_eq!(r, vec![vec![3], vec![1], vec![4], vec![0], vec![2]]);
    }

    #[test]
    fn reweighting_favours_large_shares() {
        let w = reweight(&[1.0, 0.01, 0.0], &[1.0, 1.0, 1.0]);
        assert!(w[0] < w[1] && w[1] < w[2]);
        assert!((w[2] - 1.0 / REWEIGHT_EPS).abs() < 1e-9);
    }
}
