//! The fit with an outlier budget (`docs/method.md` section 9)
//! ([`fit_with_budget`]): the exact fit without the samples that stand off
//! their neighbours ([`suspects`]), then without the most suspect samples
//! of its infeasibility certificates, and as a fallback an L1 selection
//! ([`select_outliers`]) and the exact fit without what it selects.

use super::active_set::{mask, ActiveSet, Origin};
use super::check::check_point;
use super::exact::exact_fit;
use super::outcome::{Deadline, SplitResult, SplitStatus, WarmStart};
use crate::fit::prepared::Prepared;
use crate::fit::qp::{self, Limits, Precision, ELASTIC_NOISE};
use crate::fit::settings::QpSettings;
use std::time::Instant;

/// Re-weighted solves of [`select_outliers`]. On the test with four
/// corrupted samples of a rational (solver tests), plain L1 left five
/// samples outside; with two re-weightings it finds the four. The
/// re-weightings follow the first two solves, whether their rows grew or
/// not (rows that join later weigh 1), so that a re-weighting costs no
/// solve of its own while the rows grow.
pub(super) const REWEIGHT_STEPS: usize = 2;

/// The `sigma` at which a row's weight halves in a re-weighting: 100 times
/// [`ELASTIC_NOISE`], so that noise-level rows keep their full weight.
pub(super) const REWEIGHT_SCALE: f64 = 1e-4;

/// Passes of the L1 fallback of [`fit_with_budget`] at most: an L1
/// selection then the exact fit without the selected samples; a pass whose
/// exact fit is infeasible (rows the L1 problem did not hold: the fine
/// grid, the certificates' witnesses) hands its rows to the next
/// selection. On the shared files the first pass settled every split that
/// fitted; 3 leaves room for certificate rows without letting an unlucky
/// split run on.
pub(super) const OUTLIER_PASSES: usize = 3;

/// A sample is a suspect ([`suspects`]) when its deviation from its
/// neighbours' local linear fit ([`Prepared::outlier_deviation`]) is more
/// than this many times its segment's width `hi - lo`. A fit inside every
/// segment is, next to a sample, close to a plane through its neighbours'
/// segments, so within about half a width of their local fit; the sample's
/// own segment reaches half a width further. A sample further off than one
/// width cannot be met by a locally plane fit. On the planted-spike fixture
/// (solver tests, dt 0.3) the 14 spikes are 3.8 to 7.9 widths off, and 5
/// clean samples are suspects too (1.0 to 3.3 widths: the lobe's flanks),
/// which the fit without them then meets (measured 2026-12-25).
pub(super) const SUSPECT_WIDTHS: f64 = 1.0;

/// Exact fits of [`fit_with_budget`]'s certificate-guided step at most,
/// after the one without the suspects: each infeasible one names, through
/// its certificate, the samples in conflict, and the most suspect of them
/// leave. Each step leaves at least one more sample out, so a step bound
/// above the budget never binds; the bound is on the work of a size too
/// small for any budget, whose every split spends its steps before the L1
/// fallback runs. With 8 steps the planted-spike fixture's budget of 40
/// (solver tests, dt 0.3) was still unspent after them at the sizes below
/// the spike-free file's 34, and the L1 fallback ran on every split of
/// those sizes; with 32 (and with 64: the same answer) the steps spend the
/// budget and end those splits, and the search found `N = 29` with 21 left
/// out (all 14 spikes) in 23-43 s beside other jobs, against `N = 27`
/// with 38 left out in 173-267 s with 8 steps beside the same jobs; 16
/// steps gave `N = 34`. On the yellow dense retro half with a 0.5% budget
/// (172), 32 steps gave the same `N = 20` (measured 2026-12-25,
/// docs/benchmarks.md).
pub(super) const GREEDY_STEPS: usize = 32;

/// Largest share of a channel's samples that may be suspects for the
/// local test to count ([`suspects`]): beyond it the neighbours do not
/// resolve the function at the scale of the segments, and a deviation says
/// little about a sample. On the 7/4 rational of the solver tests (300
/// scattered samples, relative tolerance 1e-3) 251 samples are suspects
/// (84%) and a clean one ranks above a corrupted one; on the planted-spike
/// fixture 19 of 2,644 are (0.7%), on the yellow dense retro half at dt 0.5
/// 23 of 34,534 (measured 2026-12-25).
pub(super) const SUSPECT_SHARE: f64 = 0.05;

/// The samples of `prep` an outlier budget leaves out first: those more
/// than [`SUSPECT_WIDTHS`] segment widths off their neighbours' local fit,
/// most suspect first (ties by index), at most `prep.max_outliers`; `None`
/// when more than [`SUSPECT_SHARE`] of the samples are suspects (the test
/// does not tell them apart). Beside them, each sample's suspicion
/// (deviation over width; 0 without deviations).
pub(super) fn suspects(prep: &Prepared) -> (Option<Vec<usize>>, Vec<f64>) {
    let score: Vec<f64> = (0..prep.len())
        .map(|i| {
            let (d, w) = (prep.outlier_deviation.get(i).copied().unwrap_or(0.0), prep.hi[i] - prep.lo[i]);
            if w > 0.0 && w.is_finite() {
                d / w
            } else {
                0.0
            }
        })
        .collect();
    let mut list: Vec<usize> = (0..prep.len()).filter(|&i| score[i] > SUSPECT_WIDTHS).collect();
    if list.len() as f64 > SUSPECT_SHARE * prep.len() as f64 {
        return (None, score);
    }
    list.sort_by(|&a, &b| score[b].total_cmp(&score[a]).then(a.cmp(&b)));
    list.truncate(prep.max_outliers);
    (Some(list), score)
}

/// The fit with an outlier budget `K = prep.max_outliers` (docs/method.md
/// section 9), in two stages:
///
/// 1. *Suspects, then certificates* (when the local test counts,
///    [`SUSPECT_SHARE`]): the exact fit without the
///    [`suspects`]; while it is infeasible and the budget allows, the
///    samples its infeasibility certificate rests on are ranked by their
///    suspicion and the most suspect one leaves too (with every other
///    certificate sample that is a suspect by [`SUSPECT_WIDTHS`]), for at
///    most [`GREEDY_STEPS`] more exact fits, each seeded with the last
///    one's rows. When, at the rate of the steps so far, the steps left
///    could not spend the budget, stage 2 starts at once (it would run
///    after them anyway: on the yellow dense retro half at a 0.5% budget
///    this took the run from 60 s to 44 s beside other jobs, the same
///    `N = 20`; the planted-spike fixture's budget of 40 never meets it).
/// 2. *L1 fallback*, when stage 1 did not run, ran out of steps with
///    budget left, or stopped at its rate (a budget it used up ends the
///    split): per
///    pass, [`select_outliers`] finds the samples the L1 problem leaves
///    outside; more than `K` ends the split [`SplitStatus::OverBudget`];
///    else the exact fit runs without them.
///
/// A feasible result lists in [`SplitResult::outliers`] the left-out
/// samples its fit leaves outside their segments (a suspect the fit meets
/// anyway is inside like any other, and the L2 polish holds it there). A
/// split no stage fits within the budget
/// is [`SplitStatus::OverBudget`], never infeasible: the selection is a
/// heuristic, not a proof.
pub(super) fn fit_with_budget(
    prep: &Prepared,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    warm: Option<&WarmStart>,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> SplitResult {
    let start = Instant::now();
    let mut stats = qp::Stats::default();
    let mut rounds = 0;
    let (list, score) = suspects(prep);
    let local = list.is_some();
    let mut left_out = list.unwrap_or_default();
    // In index order from here on (the certificate step searches it).
    left_out.sort_unstable();
    let mut seed = warm.cloned();
    let mut out = SplitResult::empty(np, nq, SplitStatus::OverBudget);
    out.warm = seed.clone().unwrap_or_default();
    let mut settled = false;
    // Without the local test, straight to the L1 selection.
    let steps = if local { GREEDY_STEPS + 1 } else { 0 };
    let suspected = left_out.len();
    for step in 0..steps {
        let r = exact_fit(prep, np, nq, qs, deadline, seed.as_ref(), cancelled, mask(prep.len(), &left_out), true);
        stats.solves += r.qps;
        stats.iterations += r.iterations;
        rounds += r.rounds;
        out.outliers_wanted = left_out.len();
        match r.status {
            SplitStatus::Feasible => {
                out = feasible_without(prep, r, &left_out);
                settled = true;
                break;
            }
            SplitStatus::Infeasible => {
                out.warm = r.warm.clone();
                let culprits = certificate_culprits(&r.warm, &left_out, &score);
                if culprits.is_empty() || left_out.len() >= prep.max_outliers {
                    // Nothing left to leave out within the budget: the
                    // fallback would only select more.
                    settled = true;
                    break;
                }
                let room = prep.max_outliers - left_out.len();
                left_out.extend(culprits.into_iter().take(room));
                left_out.sort_unstable();
                left_out.dedup();
                seed = Some(r.warm);
                // At the rate of the steps so far, the steps left cannot
                // spend the budget: the L1 fallback would run after them
                // anyway, so it runs now.
                let (done, left) = (step + 1, GREEDY_STEPS.saturating_sub(step + 1));
                let (spent, room) = (left_out.len() - suspected, prep.max_outliers - left_out.len());
                if room * done > left * spent {
                    break;
                }
            }
            _ => {
                out = SplitResult { outliers_wanted: left_out.len(), ..r };
                settled = true;
                break;
            }
        }
    }
    if !settled {
        out = l1_fallback(prep, np, nq, qs, deadline, out.warm.clone(), cancelled, &mut stats, &mut rounds);
    }
    out.qps = stats.solves;
    out.iterations = stats.iterations;
    out.rounds = rounds;
    out.proof_margin = f64::NAN;
    out.seconds = start.elapsed().as_secs_f64();
    out
}

/// The samples an infeasible exact fit's certificate rests on (its seed
/// rows, [`SplitResult::warm`]), not yet left out: the most suspect one,
/// then every other one that is a suspect by [`SUSPECT_WIDTHS`], most
/// suspect first, ties by index.
fn certificate_culprits(cert: &WarmStart, left_out: &[usize], score: &[f64]) -> Vec<usize> {
    let mut c: Vec<usize> =
        cert.samples.iter().map(|&(i, _)| i).filter(|i| left_out.binary_search(i).is_err()).collect();
    c.sort_unstable();
    c.dedup();
    c.sort_by(|&a, &b| score[b].total_cmp(&score[a]).then(a.cmp(&b)));
    let more = c.iter().skip(1).take_while(|&&i| score[i] > SUSPECT_WIDTHS).count();
    c.truncate(1 + more);
    c
}

/// A feasible exact fit without `left_out`, as the budget's result: its
/// [`SplitResult::outliers`] are the left-out samples its fit leaves
/// outside their segments ([`Prepared::outside`]); the others are held by
/// their segments from here on (the L2 polish, the comparison of splits).
fn feasible_without(prep: &Prepared, r: SplitResult, left_out: &[usize]) -> SplitResult {
    let outliers = match &r.coeffs {
        Some((a, b)) => left_out.iter().copied().filter(|&i| prep.outside(i, a, b).1 > 0.0).collect(),
        None => left_out.to_vec(),
    };
    SplitResult { outliers_wanted: left_out.len(), outliers, ..r }
}

/// Stage 2 of [`fit_with_budget`]: up to [`OUTLIER_PASSES`] L1 selections,
/// each followed by the exact fit without the selected samples.
#[allow(clippy::too_many_arguments)]
fn l1_fallback(
    prep: &Prepared,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    warm: WarmStart,
    cancelled: &(dyn Fn() -> bool + Sync),
    stats: &mut qp::Stats,
    rounds: &mut usize,
) -> SplitResult {
    let mut seed = Some(warm);
    let mut tried: Vec<Vec<usize>> = vec![];
    let mut out = SplitResult::empty(np, nq, SplitStatus::OverBudget);
    for _ in 0..OUTLIER_PASSES {
        // After a pass whose exact fit failed, samples outside by less than
        // the noise level count too: that fit showed they do not fit.
        let strict = !tried.is_empty();
        let (sel, warm) = match select_outliers(prep, np, nq, qs, deadline, seed.as_ref(), cancelled, stats, strict) {
            (Ok(found), r) => {
                *rounds += r;
                found
            }
            (Err(status), r) => {
                *rounds += r;
                out.status = status;
                break;
            }
        };
        out.outliers_wanted = sel.len();
        if sel.len() > prep.max_outliers || tried.contains(&sel) {
            out.status = SplitStatus::OverBudget;
            out.warm = warm;
            break;
        }
        let r = exact_fit(prep, np, nq, qs, deadline, Some(&warm), cancelled, mask(prep.len(), &sel), true);
        stats.solves += r.qps;
        stats.iterations += r.iterations;
        *rounds += r.rounds;
        match r.status {
            SplitStatus::Infeasible => {
                // Infeasible without this selection only: select again,
                // holding the rows that decided it.
                seed = Some(r.warm.clone());
                tried.push(sel);
                out.status = SplitStatus::OverBudget;
                out.warm = r.warm;
            }
            SplitStatus::Feasible => {
                out = feasible_without(prep, r, &sel);
                break;
            }
            _ => {
                out = SplitResult { outliers_wanted: sel.len(), ..r };
                break;
            }
        }
    }
    out
}

/// The L1 selection of one pass: the active-set loop of the elastic
/// problem ([`qp::min_violation`]): sample rows are soft, pole rows hard;
/// after each solve every sample is checked, and violated ones join (as
/// soft rows) until none outside the set is violated, and the weights are
/// recomputed after each of the first [`REWEIGHT_STEPS`] solves, whether
/// the rows grew or not. The outliers are the samples
/// further outside their segments than [`ELASTIC_NOISE`] at that optimum
/// (with `strict`, every sample outside at all), in increasing index
/// order, with the
/// final rows as a seed for the exact fit; or the status that ended it.
/// Returns the rounds used beside it.
#[allow(clippy::too_many_arguments)]
pub(super) fn select_outliers(
    prep: &Prepared,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    warm: Option<&WarmStart>,
    cancelled: &(dyn Fn() -> bool + Sync),
    stats: &mut qp::Stats,
    strict: bool,
) -> (Result<(Vec<usize>, WarmStart), SplitStatus>, usize) {
    let mut set = ActiveSet::seed(prep, np, nq, qs, vec![]);
    if let Some(w) = warm {
        set.add_warm(w);
    }
    let mut limits =
        Limits { max_iter: qs.max_iter, time_limit: qs.qp_time_limit, refine: false, precision: Precision::Full };
    // The scale: `Q` averages 1 over the coarse grid.
    let g = prep.coarse_len().max(1);
    let mut e = vec![0.0; np + nq];
    for gi in 0..prep.coarse_len() {
        let row = prep.coarse_q(gi);
        for j in 0..nq {
            e[np + j] += row[j] / g as f64;
        }
    }
    let mut rounds = 0;
    let mut weights: Vec<f64> = vec![];
    let mut reweighted = 0;
    while rounds < qs.max_rounds {
        rounds += 1;
        if deadline.passed() || cancelled() {
            return (Err(SplitStatus::TimeLimit), rounds);
        }
        let soft: Vec<bool> = set.origins.iter().map(|o| matches!(o, Origin::Sample { .. })).collect();
        // Rows that joined since the last re-weighting weigh 1.
        weights.resize(set.rows.len(), 1.0);
        let Some(v) = qp::min_violation(&set.rows, &soft, &weights, &e, limits, stats) else {
            if !limits.refine {
                limits.refine = true;
                continue;
            }
            return (Err(SplitStatus::NumericalError), rounds);
        };
        let check = check_point(prep, &v, np, &[], &set.norms);
        let outside: Vec<usize> = check.violations.iter().map(|&(_, i, _)| i).collect();
        let grew = set.grow(check.violations, check.grid_violations, check.num_violations, qs.batch) > 0;
        if reweighted < REWEIGHT_STEPS {
            // Re-weighted L1 (Candes, Wakin and Boyd 2008): a row's weight
            // falls with its `sigma`, so far outliers become cheap to leave
            // out and the optimum concentrates the conflict on fewer samples.
            // Also while the rows grow: waiting for them to settle first
            // cost each re-weighting 2-3 solves of its own (on the yellow
            // dense retro half at a 0.5% budget the L1 solves' rows times
            // iterations fell from 137 M to 72 M, the same `N = 20`;
            // measured 2026-12-25). The rows that joined weigh 1 below.
            reweighted += 1;
            for (r, w) in weights.iter_mut().enumerate() {
                let sigma = (-set.rows.value(r, &v)).max(0.0);
                *w = 1.0 / (1.0 + sigma / REWEIGHT_SCALE);
            }
            continue;
        }
        if grew {
            continue;
        }
        // Settled: every violated sample already has its soft row; those
        // further outside than solver noise are the outliers, and with
        // `strict` every sample outside its segment at all.
        let mut out = if strict { mask(prep.len(), &outside) } else { vec![false; prep.len()] };
        for (r, o) in set.origins.iter().enumerate() {
            if let Origin::Sample { i, .. } = *o {
                if !(set.rows.value(r, &v) >= -ELASTIC_NOISE) {
                    out[i] = true;
                }
            }
        }
        let list = (0..prep.len()).filter(|&i| out[i]).collect();
        return (Ok((list, set.warm_start())), rounds);
    }
    (Err(SplitStatus::MaxRounds), rounds)
}
