//! One channel, one size: the vertical-segment QP on a growing active set,
//! with `Q > 0` imposed on a grid over the whole domain and checked after
//! every solve.
//!
//! # Constraints
//! For a sample with prefactor `c`, basis row `B` (the tensor basis at the
//! sample's mapped coordinates `u`) and segment `[lo, hi]`, the unknowns
//! `z = (a, b)` (numerator then denominator coefficients) must satisfy
//!
//! * upper: `hi (B_q . b) - c (B_p . a) >= delta |r|`,
//! * lower: `c (B_p . a) - lo (B_q . b) >= delta |r|`,
//!
//! with `r` the row's coefficient vector and `delta = 1` ([`SAMPLE_MARGIN`](crate::fit::SAMPLE_MARGIN))
//! fixing the otherwise free scale of `(a, b)`; and at every point `g` of
//! the pole grid `B_q(g) . b >= delta |B_q(g)|` ([`POLE_MARGIN`](crate::fit::POLE_MARGIN)). The QP
//! minimises `|z|^2` (see the private `qp` module).
//!
//! # Active set
//! Round 0 holds both rows of a spread subset of samples and every coarse
//! pole-grid row. After each solve every sample is checked exactly
//! (`lo <= c P / Q <= hi`, `Q > 0`), and `Q` on a finer grid; up to
//! `batch` of the most violated rows (only the violated side of a sample)
//! and the worst grid points join the active set. When samples and grid
//! pass, [`certify`](crate::fit::poles::certify) tries to prove `Q > 0` on the whole box;
//! a witness point where it is not joins the pole rows. The loop ends when
//! nothing is violated (a verified fit), when the active subproblem is
//! infeasible (then the full problem is too: a certificate), or undecided.//!
//! # How a split flows through the files
//!
//! | file | part |
//! |---|---|
//! | `entry.rs` | [`fit_split`], `fit_split_until`: the exact fit, or with an outlier budget the budgeted one |
//! | `exact.rs` | `exact_fit`: the round loop (solve at the precision in force, check, grow or accept or stop), the seed it leaves |
//! | `active_set.rs` | `ActiveSet`: the rows and their origins; seed, warm start, growth (worst rows first, then spread over the box), pruning, certificate witnesses |
//! | `check.rs` | `check_point`: a point against every sample and the pole grids; errors, condition, margin |
//! | `budget.rs` | `fit_with_budget`: the exact fit without the samples that stand off their neighbours (`suspects`) and the most suspect ones of its certificates, else an L1 selection (`select_outliers`) and the exact fit without it |
//! | `best.rs` | `best_l2`: the most accurate fit of a split, from `Q = 1`, with `Q > 0` and `P >= 0` and an optional cap; `probe_l2` and the `Steps` it leaves, which the split's `best_l2` resumes |
//! | `polish.rs` | [`polish_l2`], `L2Polish`: Sanathanan-Koerner then Gauss-Newton steps inside the band of a feasible split |
//! | `sparse.rs` | `reweighted_l1`: the band's weighted-L1 points over a term dictionary, for the term selection of `--terms sparse` |
//! | `outcome.rs` | [`SplitStatus`], [`SplitResult`], [`WarmStart`], [`Deadline`] |
//!
//! A split enters at `entry.rs`; `exact_fit` seeds an `ActiveSet`, and each
//! round solves its rows (`qp`), checks the point (`check.rs`) and lets the
//! set grow or prove `Q > 0` (`active_set.rs`), until a verified fit, a
//! certificate of infeasibility or a stall ends it in a [`SplitResult`].
//! With a budget, `budget.rs` selects the samples to leave out before the
//! same loop. The search then polishes the best feasible splits with
//! `polish.rs`, which runs its own loops on an `ActiveSet` seeded from the
//! split's final rows.

mod active_set;
mod best;
mod budget;
mod check;
mod entry;
mod exact;
mod outcome;
mod polish;
mod sparse;
#[cfg(test)]
mod tests;

pub(crate) use best::{best_l2, probe_l2, Steps};
pub use entry::fit_split;
pub(crate) use entry::fit_split_until;
pub use outcome::{Deadline, SplitResult, SplitStatus, WarmStart};
pub(crate) use polish::L2Polish;
pub use polish::{polish_l2, polish_l2_steps, L2Steps, SK_PROBE_STEPS};
pub(crate) use sparse::{reweighted_l1, L1End};
