//! The fit with an outlier budget (`docs/method.md` section 9): an L1
//! selection of the samples to leave out ([`select_outliers`]), then the
//! exact fit without them ([`fit_with_budget`]).

use super::active_set::{mask, ActiveSet, Origin};
use super::check::check_point;
use super::exact::exact_fit;
use super::outcome::{Deadline, SplitResult, SplitStatus, WarmStart};
use crate::fit::prepared::Prepared;
use crate::fit::qp::{self, Limits, Precision, ELASTIC_NOISE};
use crate::fit::settings::QpSettings;
use std::time::Instant;

/// Re-weighted solves of [`select_outliers`] after its rows settle. On the
/// test with four corrupted samples of a rational (solver tests), plain L1
/// left five samples outside; with two re-weightings it finds the four.
/// Each costs one LP of the final working set.
pub(super) const REWEIGHT_STEPS: usize = 2;

/// The `sigma` at which a row's weight halves in a re-weighting: 100 times
/// [`ELASTIC_NOISE`], so that noise-level rows keep their full weight.
pub(super) const REWEIGHT_SCALE: f64 = 1e-4;

/// Passes of [`fit_with_budget`] at most: an L1 selection then the exact
/// fit without the selected samples; a pass whose exact fit is infeasible
/// (rows the L1 problem did not hold: the fine grid, the certificates'
/// witnesses) hands its rows to the next selection. On the shared files
/// the first pass settled every split that fitted; 3 leaves room for
/// certificate rows without letting an unlucky split run on.
pub(super) const OUTLIER_PASSES: usize = 3;

/// The fit with an outlier budget `K = prep.max_outliers` (docs/method.md
/// section 9): per pass, [`select_outliers`] finds the samples the L1
/// problem leaves outside; more than `K` ends the split
/// [`SplitStatus::OverBudget`]; else the exact active-set fit runs without
/// them and its verdict is the split's (an infeasible one is only
/// infeasible for that selection: the next pass selects again). A feasible
/// result lists its outliers in [`SplitResult::outliers`].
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
    let mut seed = warm.cloned();
    let mut tried: Vec<Vec<usize>> = vec![];
    let mut out = SplitResult::empty(np, nq, SplitStatus::OverBudget);
    for _ in 0..OUTLIER_PASSES {
        // After a pass whose exact fit failed, samples outside by less than
        // the noise level count too: that fit showed they do not fit.
        let strict = !tried.is_empty();
        let (sel, warm) =
            match select_outliers(prep, np, nq, qs, deadline, seed.as_ref(), cancelled, &mut stats, strict) {
                (Ok(found), r) => {
                    rounds += r;
                    found
                }
                (Err(status), r) => {
                    rounds += r;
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
        rounds += r.rounds;
        let wanted = sel.len();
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
                out = SplitResult { outliers: sel, outliers_wanted: wanted, ..r };
                break;
            }
            _ => {
                out = SplitResult { outliers_wanted: wanted, ..r };
                break;
            }
        }
    }
    out.qps = stats.solves;
    out.iterations = stats.iterations;
    out.rounds = rounds;
    out.proof_margin = f64::NAN;
    out.seconds = start.elapsed().as_secs_f64();
    out
}

/// The L1 selection of one pass: the active-set loop of the elastic
/// problem ([`qp::min_violation`]): sample rows are soft, pole rows hard;
/// after each solve every sample is checked, and violated ones join (as
/// soft rows) until none outside the set is violated; then
/// [`REWEIGHT_STEPS`] re-weighted solves. The outliers are the samples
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
        if set.grow(check.violations, check.grid_violations, check.num_violations, qs.batch) > 0 {
            continue;
        }
        if reweighted < REWEIGHT_STEPS {
            // Re-weighted L1 (Candes, Wakin and Boyd 2008): a row's weight
            // falls with its `sigma`, so far outliers become cheap to leave
            // out and the optimum concentrates the conflict on fewer samples.
            reweighted += 1;
            for (r, w) in weights.iter_mut().enumerate() {
                let sigma = (-set.rows.value(r, &v)).max(0.0);
                *w = 1.0 / (1.0 + sigma / REWEIGHT_SCALE);
            }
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
