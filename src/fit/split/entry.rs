//! The entry points of a split: [`fit_split`] and the cancellable
//! [`fit_split_until`], which hand the split to the exact fit or, with an
//! outlier budget, to the budgeted one.

use super::budget::fit_with_budget;
use super::exact::exact_fit;
use super::outcome::{Deadline, SplitResult, WarmStart};
use crate::fit::prepared::Prepared;
use crate::fit::settings::QpSettings;

/// Fits `np + nq` coefficients. Deterministic for given inputs.
///
/// The active-set loop of `docs/method.md`: seed the rows, then per round
/// solve, check the point against every sample, the fine grid and the
/// positivity certificate, and either accept it, grow the rows, or stop
/// (infeasible rows are a certificate for the whole problem).
///
/// `warm` (another split's [`SplitResult::warm`]) joins the first round's
/// rows.
pub fn fit_split(
    prep: &Prepared,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    warm: Option<&WarmStart>,
) -> SplitResult {
    fit_split_until(prep, np, nq, qs, deadline, warm, &|| false)
}

/// [`fit_split`], abandoned (status [`SplitStatus::TimeLimit`](super::SplitStatus::TimeLimit)) at the
/// start of a round once `cancelled()` is true: the search's early stop of
/// a size whose verdict another split has settled.
///
/// With an outlier budget ([`Prepared::max_outliers`] > 0) the fit is the
/// budgeted one of [`fit_with_budget`].
pub(crate) fn fit_split_until(
    prep: &Prepared,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    warm: Option<&WarmStart>,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> SplitResult {
    assert!(np <= prep.kp() && nq <= prep.kq(), "split exceeds the prepared basis");
    if prep.max_outliers > 0 {
        return fit_with_budget(prep, np, nq, qs, deadline, warm, cancelled);
    }
    exact_fit(prep, np, nq, qs, deadline, warm, cancelled, vec![], true)
}
