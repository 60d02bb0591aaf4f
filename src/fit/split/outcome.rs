//! What a split reports and what it is handed: the verdict ([`SplitStatus`]),
//! the result with its errors, statistics and coefficients ([`SplitResult`]),
//! the rows that seed a neighbouring split ([`WarmStart`]) and the search's
//! [`Deadline`].

use crate::fit::poles::Positivity;
use crate::fit::qp::Stall;
use serde::{Deserialize, Serialize};
use std::time::Instant;

pub(super) fn nan() -> f64 {
    f64::NAN
}

/// Verdict of one fixed-size fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SplitStatus {
    /// A fit inside every segment with `Q > 0` on the verification grid.
    Feasible,
    /// No fit of this size exists (certified on an active subset).
    Infeasible,
    /// The solver hit its iteration limit.
    MaxIterations,
    /// A time limit was reached.
    TimeLimit,
    /// The solver failed numerically or stopped progressing.
    NumericalError,
    /// Solutions kept violating rows already in the active set.
    Inaccurate,
    /// The rows looked infeasible (max-margin `t*` below
    /// `MIN_FEASIBLE_MARGIN`), but no Farkas vector proving it could be
    /// checked: neither a fit nor a proof.
    Unproven,
    /// The active-set round limit was reached.
    MaxRounds,
    /// Every sample fits, but `Q > 0` on the whole box could not be proven
    /// within the certificate's budget.
    PoleUnproven,
    /// Every sample fits and `Q > 0` is proven, but `P >= 0` on the whole
    /// box (so `f >= 0`, required with positive segments) could not be
    /// proven within the certificate's budget.
    SignUnproven,
    /// Every sample fits and `Q > 0` is proven, but evaluating the fit
    /// amplifies rounding beyond [`MAX_EVAL_CONDITION`](crate::fit::MAX_EVAL_CONDITION): not trustworthy.
    IllConditioned,
    /// With an outlier budget: no selection within the budget gave a fit
    /// (the suspects and certificates used it up, or the L1 selection left
    /// more samples outside than it allows, or the fit without the selected
    /// ones failed). Not a certificate: which K samples to drop is a
    /// combinatorial choice the selection only approximates
    /// (docs/method.md section 9).
    OverBudget,
}

impl SplitStatus {
    /// Neither feasible nor infeasible.
    pub fn is_undecided(self) -> bool {
        !matches!(self, SplitStatus::Feasible | SplitStatus::Infeasible)
    }
}

impl From<Stall> for SplitStatus {
    fn from(s: Stall) -> Self {
        match s {
            Stall::MaxIterations => SplitStatus::MaxIterations,
            Stall::TimeLimit => SplitStatus::TimeLimit,
            Stall::NumericalError | Stall::InsufficientProgress => SplitStatus::NumericalError,
            Stall::Unproven => SplitStatus::Unproven,
        }
    }
}

/// Result of one fixed-size fit `(np, nq)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitResult {
    /// Numerator terms.
    pub np: usize,
    /// Denominator terms.
    pub nq: usize,
    /// Verdict.
    pub status: SplitStatus,
    /// Max absolute error over all samples (feasible fits only, else NaN).
    pub linf: f64,
    /// RMS error over all samples (feasible fits only, else NaN).
    pub l2: f64,
    /// Smallest `Q / sum|b|` on the verification grid (feasible fits).
    pub q_min_rel: f64,
    /// Evaluation condition number at the samples:
    /// `max_i (|c_i| sum_k |a_k B_ik| + |f_i| sum_k |b_k B_ik|) / (|Q_i| max(|f_i|, hi_i - lo_i))`,
    /// the amplification of rounding in the sums into `f`, relative to
    /// `max(|f|, segment width)` (checked fits, else NaN).
    pub eval_condition: f64,
    /// QPs solved (including max-margin second opinions).
    pub qps: usize,
    /// Interior-point iterations in all.
    pub iterations: usize,
    /// Active-set rounds.
    pub rounds: usize,
    /// Constraint rows in the final active set (samples and pole grid).
    pub active_rows: usize,
    /// Wall time in seconds.
    pub seconds: f64,
    /// Last outcome of the positivity certificate of `Q`, if it ran.
    pub positivity: Option<Positivity>,
    /// Last outcome of the certificate that the numerator `P >= 0` on the
    /// box (so that `f = c P / Q >= 0`), if it ran: with positive segments
    /// ([`Prepared::nonneg`](crate::fit::Prepared::nonneg)) only.
    #[serde(default)]
    pub nonnegativity: Option<Positivity>,
    /// For a split certified [`SplitStatus::Infeasible`] by its own solve:
    /// what is proven, as a relative margin `p` such that no coefficient
    /// vector `z` meets the split's rows with margins above `p * |z|_inf`
    /// (`1 / farkas_bound` of the LP's duals, at most 1e-4; 0 for an exact
    /// certificate). NaN otherwise, and for a verdict implied by a
    /// dominating split. See docs/method.md section 5.
    #[serde(default = "nan")]
    pub proof_margin: f64,
    /// For a feasible fit: its relative margin over the split's rows,
    /// `min_i r_i . z / (m_i |z|_inf)` over every sample side and both
    /// pole grids, the quantity `proof_margin` bounds. A fit can exist
    /// where a proof says infeasible only if its margin is below that
    /// proof's margin. NaN otherwise.
    #[serde(default = "nan")]
    pub fit_margin: f64,
    /// With an outlier budget ([`Prepared::max_outliers`](crate::fit::Prepared::max_outliers)): the samples a
    /// feasible fit leaves out (indices into the prepared channel, in
    /// increasing order), at most the budget. Empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outliers: Vec<usize>,
    /// With an outlier budget: how many samples the last selection left out
    /// (for [`SplitStatus::OverBudget`] after an L1 selection, more than
    /// the budget).
    #[serde(default)]
    pub outliers_wanted: usize,
    /// Coefficients `(a, b)` of a feasible fit.
    #[serde(skip)]
    pub coeffs: Option<(Vec<f64>, Vec<f64>)>,
    /// The final working set, to seed a neighbouring split's fit.
    #[serde(skip)]
    pub warm: WarmStart,
}

/// The rows of a finished split's working set by origin (sample sides, fine
/// pole-grid points, certificate witnesses): a starting set for another
/// split of the same channel (another `np`, size or tolerance), whose rows
/// they name independently of the split. Seeding with them changes where
/// the active-set method starts, never what it accepts or certifies.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WarmStart {
    pub(super) samples: Vec<(usize, bool)>,
    pub(super) fine: Vec<usize>,
    pub(super) witnesses: Vec<Vec<f64>>,
    /// Fine-grid points and witnesses of numerator rows (`P >= 0`).
    pub(super) num_fine: Vec<usize>,
    pub(super) num_witnesses: Vec<Vec<f64>>,
}

impl WarmStart {
    /// A warm start of the given sample sides only (tests of the search's
    /// scheduling, which only tell warm starts apart).
    #[cfg(test)]
    pub(crate) fn of_samples(samples: Vec<(usize, bool)>) -> WarmStart {
        WarmStart { samples, ..WarmStart::default() }
    }

    /// True when there is nothing to seed with.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
            && self.fine.is_empty()
            && self.witnesses.is_empty()
            && self.num_fine.is_empty()
            && self.num_witnesses.is_empty()
    }
}

impl SplitResult {
    /// A result with no solve behind it (yet): no errors, no statistics.
    pub fn empty(np: usize, nq: usize, status: SplitStatus) -> SplitResult {
        SplitResult {
            np,
            nq,
            status,
            linf: f64::NAN,
            l2: f64::NAN,
            q_min_rel: f64::NAN,
            eval_condition: f64::NAN,
            proof_margin: f64::NAN,
            fit_margin: f64::NAN,
            outliers: vec![],
            outliers_wanted: 0,
            qps: 0,
            iterations: 0,
            rounds: 0,
            active_rows: 0,
            seconds: 0.0,
            coeffs: None,
            positivity: None,
            nonnegativity: None,
            warm: WarmStart::default(),
        }
    }
}

/// Deadline of a whole search, checked between rounds.
#[derive(Clone, Copy, Debug)]
pub struct Deadline(pub Option<Instant>);

impl Deadline {
    /// True once the deadline is reached.
    pub fn passed(&self) -> bool {
        self.0.is_some_and(|d| Instant::now() >= d)
    }
}
