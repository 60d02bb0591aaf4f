//! Term pruning: the adaptive term set of [`super::FitSettings::prune`].
//!
//! A minimal-count search proves that no *prefix* of the family's order
//! with fewer coefficients fits; a set of the same size that skips a term
//! of the prefix may still fit. After the search, pruning tries to drop one
//! term of the answer at a time:
//!
//! 1. Rank the terms of each polynomial by their share of it over the
//!    samples, `s_k = max_i |a_k B_k(x_i)| / max_i |P(x_i)|` (likewise for
//!    `Q` with `b_k`), a scale-free measure of how much the fit leans on a
//!    term. The constant term of each polynomial is never dropped.
//! 2. Rank the terms by share, smallest first, over both polynomials (ties:
//!    `P` first, then the earlier term); keep the first `K` of
//!    [`super::Pruning::Smallest`], or all of them. Refit the candidates'
//!    reduced term sets, `(np - 1, nq)` or `(np, nq - 1)`, each as one
//!    split from the answer's working set, in batches of [`PRUNE_BATCH`] in
//!    rank order. The reduced set is the old list with the dropped term
//!    moved to its end, so the split's prefix leaves it out.
//! 3. Keep the first feasible refit (verified and certified like any other
//!    fit) of the first batch that has one, and go back to 1; stop when no
//!    candidate is feasible, at the time limit, or at [`PRUNE_MAX_STEPS`].
//!
//! A batch is solved in parallel and collected whole before the first
//! feasible refit in rank order is chosen, and batches have a fixed size,
//! so the result does not depend on the thread count. A pruned fit is smaller, not
//! minimal: the report says which terms went and that sizes below were
//! proven infeasible for the family's prefixes only.

use super::outcome::{PrunedTerm, Side};
use super::prepared::{Prepared, TermLists};
use super::search::Ctx;
use super::settings::{Objective, Pruning};
use super::split::{fit_split, polish_l2, SplitResult, SplitStatus};
use rayon::prelude::*;

/// Refits solved together in a pruning step, in rank order: a constant,
/// not the thread count, so that which refit wins does not depend on the
/// threads; 4 keeps both cores of the 2-core machine busy for two rounds.
pub const PRUNE_BATCH: usize = 4;

/// Most terms pruning removes (each step one refit round): a bound on the
/// run time of a search that keeps finding droppable terms.
pub const PRUNE_MAX_STEPS: usize = 32;

/// What pruning did: the terms removed, in order, and the refits tried.
#[derive(Clone, Debug, PartialEq, Default)]
pub(crate) struct Pruned {
    pub removed: Vec<PrunedTerm>,
    pub refits: usize,
    /// QPs of all refits.
    pub qps: usize,
    pub seconds: f64,
}

/// Each term's share of its polynomial over the samples (step 1).
fn shares(prep: &Prepared, r: &SplitResult) -> Vec<(Side, usize, f64)> {
    let Some((a, b)) = &r.coeffs else { return vec![] };
    let (mut pa, mut pb) = (vec![0.0f64; a.len()], vec![0.0f64; b.len()]);
    let (mut pmax, mut qmax) = (0.0f64, 0.0f64);
    let mut scratch = crate::fit::prepared::RowScratch::default();
    for i in 0..prep.len() {
        let (p, q) = prep.parts_with(i, a, b, &mut scratch);
        pmax = pmax.max(p.abs());
        qmax = qmax.max(q.abs());
        let (prow, qrow) = prep.rows(i, a.len(), b.len(), &mut scratch);
        for (k, (ak, bk)) in a.iter().zip(prow).enumerate() {
            pa[k] = pa[k].max((prep.c[i] * ak * bk).abs());
        }
        for (k, (ck, bk)) in b.iter().zip(qrow).enumerate() {
            pb[k] = pb[k].max((ck * bk).abs());
        }
    }
    let mut out = vec![];
    // The constant term (position 0 of every family's order) stays.
    out.extend(pa.iter().enumerate().skip(1).map(|(k, &v)| (Side::Numerator, k, v / pmax.max(f64::MIN_POSITIVE))));
    out.extend(pb.iter().enumerate().skip(1).map(|(k, &v)| (Side::Denominator, k, v / qmax.max(f64::MIN_POSITIVE))));
    out.sort_by(|x, y| x.2.total_cmp(&y.2).then((x.0 as u8).cmp(&(y.0 as u8))).then(x.1.cmp(&y.1)));
    out
}

/// `list` with its entry `k` moved to the end.
fn moved_last(list: &[Vec<u32>], k: usize) -> Vec<Vec<u32>> {
    let mut l = list.to_vec();
    let t = l.remove(k);
    l.push(t);
    l
}

/// Prunes the terms of `best`, a feasible fit of `prep` (module docs).
/// Returns the prepared channel of the final term set and its fit.
pub(crate) fn prune(ctx: &Ctx, prep: Prepared, best: SplitResult) -> (Prepared, SplitResult, Pruned) {
    let start = std::time::Instant::now();
    let (mut prep, mut best) = (prep, best);
    let mut out = Pruned::default();
    let limit = match ctx.s.prune {
        Pruning::Off => return (prep, best, out),
        Pruning::Smallest(k) => k,
        Pruning::All => usize::MAX,
    };
    'steps: while out.removed.len() < PRUNE_MAX_STEPS && !ctx.deadline.passed() {
        let cands: Vec<(Side, usize, f64)> = shares(&prep, &best)
            .into_iter()
            .filter(|&(side, _, _)| match side {
                Side::Numerator => best.np > 1,
                Side::Denominator => best.nq > 1,
            })
            .take(limit)
            .collect();
        // Batches of a fixed size, in rank order: the first feasible refit of
        // the first batch that has one wins, whatever the thread count.
        for (b, batch) in cands.chunks(PRUNE_BATCH).enumerate() {
            if ctx.deadline.passed() {
                break 'steps;
            }
            let tries: Vec<(Prepared, SplitResult)> =
                ctx.pool.install(|| batch.par_iter().map(|&(side, k, _)| refit(ctx, &prep, &best, side, k)).collect());
            out.refits += tries.len();
            out.qps += tries.iter().map(|(_, r)| r.qps).sum::<usize>();
            if let Some((j, (reduced, r))) =
                tries.into_iter().enumerate().find(|(_, (_, r))| r.status == SplitStatus::Feasible)
            {
                let (side, k, share) = batch[j];
                let index = match side {
                    Side::Numerator => prep.p_indices[k].clone(),
                    Side::Denominator => prep.q_indices[k].clone(),
                };
                let rank = b * PRUNE_BATCH + j;
                out.removed.push(PrunedTerm { side, index, share, rank, n: r.np + r.nq, l2: r.l2 });
                (prep, best) = (reduced, r);
                continue 'steps;
            }
        }
        break;
    }
    out.seconds = start.elapsed().as_secs_f64();
    (prep, best, out)
}

/// The fit of `prep`'s terms without term `k` of `side` (moved to the end
/// of its list), as one split from `best`'s working set, polished as the
/// search's answers are.
fn refit(ctx: &Ctx, prep: &Prepared, best: &SplitResult, side: Side, k: usize) -> (Prepared, SplitResult) {
    let (p, q, np, nq) = match side {
        Side::Numerator => (moved_last(&prep.p_indices, k), prep.q_indices.clone(), best.np - 1, best.nq),
        Side::Denominator => (prep.p_indices.clone(), moved_last(&prep.q_indices, k), best.np, best.nq - 1),
    };
    let reduced = prep.with_term_lists(TermLists { p, q, centred: vec![] });
    let mut r = fit_split(&reduced, np, nq, &ctx.s.qp, ctx.deadline, Some(&best.warm));
    if ctx.s.qp.objective == Objective::L2 {
        polish_l2(&reduced, &mut r, &ctx.s.qp, ctx.deadline);
    }
    (reduced, r)
}
