//! The exact fit of one split ([`exact_fit`]): per round one solve of the
//! active rows at the precision in force (screened, full or tight), the
//! check of its point, and either a verified fit, more rows, or the end
//! (an infeasible working set is a certificate for the whole problem).

use super::active_set::{ActiveSet, RoundEnd, PRUNE_SLACK};
use super::check::Check;
use super::outcome::{Deadline, SplitResult, SplitStatus, WarmStart};
use crate::fit::prepared::Prepared;
use crate::fit::qp::{self, Limits, Outcome, Precision, Rows};
use crate::fit::settings::{Objective, QpSettings};
use crate::fit::tolerances::MAX_EVAL_CONDITION;
use std::time::Instant;

/// Witness rounds of a split's decision loop after which its certificate
/// witnesses are also descended ([`ActiveSet::deepened`]), as in the L2
/// steps. A witness is where the certificate first saw `Q` too low, so a
/// row there lets the dip move next door, and a thin split can creep after
/// it one round at a time: the yellow dense split 5/43 of `N = 48` at
/// dt 1.0 took 38 rounds, 30 of them witness rounds adding 1-16 pole rows
/// each (2.8 s of one core). From the fourth witness round on it took 19
/// rounds (1.2 s), and the 47 splits 11,305 interior-point iterations
/// against 11,971 with the same best fit (28/20, L2 0.1033); only 5/43 and
/// 6/42 of them have more than 3 witness rounds. Descending in every
/// witness round moved the best fit to L2 0.1074 (2026-12-23); from the
/// second on, it changed the paths of 13 splits, from the third (2) on
/// those of 5/43 and 6/42 only, but 5/43 took 28 rounds. The dt 0.5
/// search's answer stayed N = 64 (14,088 iterations against 14,998).
/// 2026-12-24.
pub(super) const DEEPEN_AFTER_WITNESS_ROUNDS: usize = 3;

/// In the rounds that still add samples, rows are removed only from a
/// working set of more than this many rows per unknown. Removing them there
/// on every round made feasible splits take twice the rounds (samples left
/// and came back), but without any removal a hard split grew without bound:
/// the dense yellow split 52/48 at dt 0.5 reached 19,784 rows in 52 rounds
/// (163 s). Ordinary splits stay below 70 rows per unknown (2,300-3,300
/// rows at N = 48); at 64 per unknown, infeasible gray-tape splits at N = 48
/// that the plain method decides in 7 rounds ran into the round limit (the
/// verdict fixture caught it), so the bound is twice that.
pub(super) const PRUNE_ROWS_PER_VAR: usize = 128;

/// In a screened round ([`qp::Precision::screen`]: the split's last
/// max-margin optimum is at least `SCREEN_MIN_MARGIN`, far above the
/// margins of the thin splits next to a minimal size, whose verdicts hang
/// on their path), the sample rows that hold at `1 + SCREEN_PRUNE_SLACK`
/// times their margin leave after every round whose optimum improved, also
/// while samples are still being added. At the verified points of the
/// yellow dense split 19/29 of `N = 48` at dt 1.0, 70% of the working set
/// held at 100 times its margin or more. The 47 splits of that size
/// (max-margin decisions, 2026-12-23) took 9.7-9.8 s against 12.2-12.3 s,
/// with the same 37 feasible and 10 infeasible splits; a slack of 1 took
/// 10.2-11.9 s. Removing rows so in every round, screened or not, moved
/// the dt 0.5 search's answer from 64 to 65.
pub(super) const SCREEN_PRUNE_SLACK: f64 = 19.0;

/// Relative change of the objective that counts as a strict improvement,
/// the condition for pruning after a round (interior-point optima are
/// accurate to about 1e-8 relative; below that a change is noise).
pub(super) const PRUNE_PROGRESS: f64 = 1e-6;

/// The optimum of one round's problem, to tell whether the working set's
/// problem got strictly tighter from one round to the next.
#[derive(Clone, Copy, Debug)]
pub(super) enum Optimum {
    /// Max-margin LP: `t*`, which only decreases as rows are added.
    Margin(f64),
    /// Min-norm QP: `|z*|^2`, which only increases as rows are added.
    Norm2(f64),
}

impl Optimum {
    /// True in round 0 (`last` is `None`) and when the optimum moved strictly
    /// in its direction since the last round of the same problem; a change
    /// of problem (QP to LP) does not count.
    fn improves_on(self, last: Option<Optimum>) -> bool {
        match (last, self) {
            (None, _) => true,
            (Some(Optimum::Margin(a)), Optimum::Margin(b)) => b < a * (1.0 - PRUNE_PROGRESS),
            (Some(Optimum::Norm2(a)), Optimum::Norm2(b)) => b > a * (1.0 + PRUNE_PROGRESS),
            _ => false,
        }
    }
}

/// One solve of the active rows with the objective in force.
///
/// Round 0 is where infeasible sizes show (the first active set already
/// conflicts); the max-margin problem decides those in a third of the QP's
/// iterations. With [`Objective::MinNorm`] later rounds use the QP until it
/// fails once (`qp_converges` turns false): on the dense data it failed
/// every round, so going on trying it only doubled the time.
///
/// [`Objective::L2`] decides with the max-margin problem in every round:
/// its least-squares steps ([`polish_l2`](super::polish_l2)) replace the decision's point,
/// so a min-norm point would only be another start for them, bought with
/// QPs that take 31-60 iterations where the LP takes about 25, or fail at
/// the cap (on the 47 splits of `N = 48` at dt 1.0 on the yellow dense
/// retro half, 33 of the 37 feasible splits had a QP fail, 22 of them in
/// round 1). Measured there in `docs/benchmarks.md` (2026-12-23).
pub(super) fn solve(
    rows: &Rows,
    objective: Objective,
    round: usize,
    qp_converges: &mut bool,
    limits: Limits,
    stats: &mut qp::Stats,
) -> Outcome {
    match objective {
        Objective::MaxMargin | Objective::L2 => qp::decide(rows, limits, stats),
        Objective::MinNorm if round == 0 || !*qp_converges => qp::decide(rows, limits, stats),
        Objective::MinNorm => match qp::min_norm(rows, limits, stats) {
            Some(z) => Outcome::Point(z, None),
            None => {
                *qp_converges = false;
                qp::decide(rows, limits, stats)
            }
        },
    }
}

/// Records a verified point: errors, condition, coefficients; feasible
/// unless evaluating it amplifies rounding beyond [`MAX_EVAL_CONDITION`].
pub(super) fn accept(result: &mut SplitResult, c: Check, z: &[f64], np: usize) {
    result.eval_condition = c.eval_condition;
    result.status =
        if c.eval_condition <= MAX_EVAL_CONDITION { SplitStatus::Feasible } else { SplitStatus::IllConditioned };
    result.linf = c.linf;
    result.l2 = c.l2;
    result.q_min_rel = c.q_min_rel;
    result.fit_margin = c.margin;
    let (a, b) = z.split_at(np);
    result.coeffs = Some((a.to_vec(), b.to_vec()));
}

/// The exact active-set fit of `docs/method.md` over every sample but
/// those with `skip[i]` (empty: all), with screening precision after round
/// 0 if `screen` (section 5).
#[allow(clippy::too_many_arguments)]
pub(super) fn exact_fit(
    prep: &Prepared,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    warm: Option<&WarmStart>,
    cancelled: &(dyn Fn() -> bool + Sync),
    skip: Vec<bool>,
    screen: bool,
) -> SplitResult {
    let start = Instant::now();
    let mut set = ActiveSet::seed(prep, np, nq, qs, skip);
    if let Some(w) = warm {
        set.add_warm(w);
    }
    let mut stats = qp::Stats::default();
    let mut limits =
        Limits { max_iter: qs.max_iter, time_limit: qs.qp_time_limit, refine: false, precision: Precision::Full };
    // Round 0, where most infeasible splits end, is solved at full
    // precision; later rounds screen (`qp::Precision::Screen`) until a
    // screened solve gives anything but a point, or a point that misses its
    // own rows: from then on every solve is at full precision, or tighter.
    let mut full = !screen;
    // Whether solves run at `qp::Precision::tight`, once a refined point
    // of a thin split missed its own rows. With the min-norm objective the
    // margin it scales by is that of the split's last max-margin round.
    let mut tight = false;
    let mut screened_any = false;
    // The last max-margin optimum, an upper bound on later rounds' (which
    // have more rows): what screening scales its tolerance by.
    let mut last_margin: Option<f64> = None;
    let mut result = SplitResult::empty(np, nq, SplitStatus::MaxRounds);
    let mut qp_converges = true;
    let mut last: Option<Optimum> = None;
    let mut seed = Seed::All;
    // Witness rounds so far: from DEEPEN_AFTER_WITNESS_ROUNDS on, the
    // certificate's witnesses are descended too.
    let mut witness_rounds = 0;
    for round in 0..qs.max_rounds {
        result.rounds = round + 1;
        if deadline.passed() || cancelled() {
            result.status = SplitStatus::TimeLimit;
            break;
        }
        limits.precision = match last_margin {
            Some(t) if tight => Precision::tight(t),
            Some(t) if !full => Precision::screen(t),
            _ => Precision::Full,
        };
        let screened = matches!(limits.precision, Precision::Screen(_));
        screened_any |= screened;
        let (z, objective) = match solve(&set.rows, qs.objective, round, &mut qp_converges, limits, &mut stats) {
            Outcome::Point(z, t) => {
                last_margin = t.or(last_margin);
                let o = match t {
                    Some(t) => Optimum::Margin(t),
                    None => Optimum::Norm2(z.iter().map(|v| v * v).sum()),
                };
                (z, o)
            }
            // A screened solve's verdicts are not kept: the same rows are
            // solved again at full precision, so a certificate is as strong
            // as without screening.
            Outcome::Infeasible { .. } | Outcome::Undecided(_) if screened => {
                full = true;
                continue;
            }
            // Accepted from an unrefined solve too: the Farkas vector is
            // checked with rounding bounds, so the solver's accuracy
            // decides how strong the proof is, not whether it holds.
            Outcome::Infeasible { proof, support } => {
                result.status = SplitStatus::Infeasible;
                result.proof_margin = proof;
                seed = Seed::Support(support);
                break;
            }
            Outcome::Undecided(_) if !limits.refine => {
                // Solve again, with iterative refinement from here on.
                limits.refine = true;
                continue;
            }
            Outcome::Undecided(s) => {
                result.status = s.into();
                break;
            }
        };
        set.deepen_witnesses = witness_rounds >= DEEPEN_AFTER_WITNESS_ROUNDS;
        match set.check_and_grow(&z, qs, &mut result) {
            RoundEnd::Verified(c) => {
                accept(&mut result, c, &z, np);
                seed = Seed::Binding(z);
                break;
            }
            RoundEnd::Grown => {
                // While samples are still being added, rows are removed only
                // from a working set that has grown large (see
                // PRUNE_ROWS_PER_VAR), or in a screened round the rows far
                // from binding (SCREEN_PRUNE_SLACK).
                if qs.prune_rows && objective.improves_on(last) {
                    if set.rows.len() > PRUNE_ROWS_PER_VAR * (np + nq) {
                        set.prune(&z, PRUNE_SLACK);
                    } else if screened {
                        set.prune(&z, SCREEN_PRUNE_SLACK);
                    }
                }
                last = Some(objective);
            }
            RoundEnd::Witnessed => {
                witness_rounds += 1;
                // Every sample fits: from here on only pole rows are added,
                // and the rows that do not bind can go (see `ActiveSet::prune`).
                if qs.prune_rows && objective.improves_on(last) {
                    set.prune(&z, PRUNE_SLACK);
                }
                last = Some(objective);
            }
            RoundEnd::Stop(SplitStatus::Inaccurate | SplitStatus::PoleUnproven | SplitStatus::SignUnproven)
                if screened =>
            {
                // The screened point missed its own rows (a sample, the
                // grid, or a witness already a row): full precision.
                full = true;
            }
            RoundEnd::Stop(SplitStatus::Inaccurate) if !limits.refine => {
                // The point missed its own rows: solve again, refined.
                limits.refine = true;
            }
            RoundEnd::Stop(SplitStatus::Inaccurate)
                if !tight && last_margin.is_some_and(|t| matches!(Precision::tight(t), Precision::Tight(_))) =>
            {
                // Refined, it missed them again, and the margin is within
                // the solver's default tolerance: from here on the
                // tolerance is a tenth of the margin.
                tight = true;
            }
            RoundEnd::Stop(status) => {
                result.status = status;
                break;
            }
        }
    }
    result.qps = stats.solves;
    result.iterations = stats.iterations;
    result.active_rows = set.rows.len();
    result.warm = match seed {
        Seed::All => set.warm_start(),
        Seed::Binding(z) => set.warm_start_of(|i| set.rows.margin_ratio(i, &z) < 1.0 + PRUNE_SLACK),
        Seed::Support(rows) => {
            let mut keep = vec![false; set.rows.len()];
            for i in rows {
                if let Some(k) = keep.get_mut(i) {
                    *k = true;
                }
            }
            set.warm_start_of(|i| keep[i])
        }
    };
    result.seconds = start.elapsed().as_secs_f64();
    if screened_any && !matches!(result.status, SplitStatus::Feasible | SplitStatus::TimeLimit) {
        // A screened path that did not end in a verified fit is redone
        // without screening, and that verdict is kept: screening can then
        // find fits the full path does not, but not lose one.
        let skip = std::mem::take(&mut set.skip);
        let mut r = exact_fit(prep, np, nq, qs, deadline, warm, cancelled, skip, false);
        r.qps += result.qps;
        r.iterations += result.iterations;
        r.rounds += result.rounds;
        r.seconds += result.seconds;
        return r;
    }
    result
}

/// Which of a finished split's rows seed its neighbours ([`SplitResult::warm`]).
pub(super) enum Seed {
    /// Every row (the split ended undecided).
    All,
    /// The rows within [`PRUNE_SLACK`] of binding at the verified point.
    Binding(Vec<f64>),
    /// The rows of the infeasibility certificate.
    Support(Vec<usize>),
}
