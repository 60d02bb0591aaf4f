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
//! with `r` the row's coefficient vector and `delta = 1` ([`SAMPLE_MARGIN`])
//! fixing the otherwise free scale of `(a, b)`; and at every point `g` of
//! the pole grid `B_q(g) . b >= delta |B_q(g)|` ([`POLE_MARGIN`]). The QP
//! minimises `|z|^2` (see the private `qp` module).
//!
//! # Active set
//! Round 0 holds both rows of a spread subset of samples and every coarse
//! pole-grid row. After each solve every sample is checked exactly
//! (`lo <= c P / Q <= hi`, `Q > 0`), and `Q` on a finer grid; up to
//! `batch` of the most violated rows (only the violated side of a sample)
//! and the worst grid points join the active set. When samples and grid
//! pass, [`certify`] tries to prove `Q > 0` on the whole box;
//! a witness point where it is not joins the pole rows. The loop ends when
//! nothing is violated (a verified fit), when the active subproblem is
//! infeasible (then the full problem is too: a certificate), or undecided.

use super::l2::{Whitening, L2_MARGIN_FRACTION};
use super::poles::{certify, descend, Positivity};
use super::prepared::Prepared;
use super::qp::{self, Limits, Outcome, Precision, Rows, Stall, ELASTIC_NOISE};
use super::settings::{Objective, QpSettings};
use super::tolerances::{MAX_EVAL_CONDITION, NONNEG_MARGIN, POLE_MARGIN, POLE_MIN_REL, SAMPLE_MARGIN};
use ratbrdf_eval::basis::Tables;
use ratbrdf_eval::Poly;
use serde::{Deserialize, Serialize};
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
const DEEPEN_AFTER_WITNESS_ROUNDS: usize = 3;

/// Grid points that fail the check and join the pole rows per round.
const POLE_BATCH: usize = 64;

/// A row leaves the working set when the solver's point satisfies it with
/// this much room beyond its margin (`row . z >= (1 + PRUNE_SLACK) m`):
/// such a row does not bind at that optimum. 1 (twice the margin) keeps
/// rows that are nearly binding, whose removal would only bring them back
/// a round later.
const PRUNE_SLACK: f64 = 1.0;

/// In the rounds that still add samples, rows are removed only from a
/// working set of more than this many rows per unknown. Removing them there
/// on every round made feasible splits take twice the rounds (samples left
/// and came back), but without any removal a hard split grew without bound:
/// the dense yellow split 52/48 at dt 0.5 reached 19,784 rows in 52 rounds
/// (163 s). Ordinary splits stay below 70 rows per unknown (2,300-3,300
/// rows at N = 48); at 64 per unknown, infeasible gray-tape splits at N = 48
/// that the plain method decides in 7 rounds ran into the round limit (the
/// verdict fixture caught it), so the bound is twice that.
const PRUNE_ROWS_PER_VAR: usize = 128;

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
const SCREEN_PRUNE_SLACK: f64 = 19.0;

/// Relative change of the objective that counts as a strict improvement,
/// the condition for pruning after a round (interior-point optima are
/// accurate to about 1e-8 relative; below that a change is noise).
const PRUNE_PROGRESS: f64 = 1e-6;

/// Floor of the relative segment width used to scale sample margins, so
/// that a zero-width segment still demands a strictly positive margin (and
/// is therefore infeasible, as no smooth function meets it exactly in
/// floating point).
const MIN_RELATIVE_WIDTH: f64 = 1e-12;

/// Relative width `(hi - lo) / (|hi| + |lo|)` of a segment, in `(0, 1]`.
/// Sample rows require the margin `SAMPLE_MARGIN * w`: a fit whose error is
/// a fixed fraction of every segment then has a max-margin value of order 1
/// whatever the tolerance, so the infeasibility threshold of the
/// max-margin problem means "no fit uses more than 1e-9 of its segments'
/// room" on tight and loose tolerances alike (with unit margins a provably
/// feasible fit at dt = 1e-8 had margin 7e-11 and was called infeasible).
fn relative_width(lo: f64, hi: f64) -> f64 {
    ((hi - lo) / (hi.abs() + lo.abs() + f64::MIN_POSITIVE)).clamp(MIN_RELATIVE_WIDTH, 1.0)
}

fn nan() -> f64 {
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
    /// amplifies rounding beyond [`MAX_EVAL_CONDITION`]: not trustworthy.
    IllConditioned,
    /// With an outlier budget: the L1 selection left more samples outside
    /// than the budget allows, or the fit without the selected ones failed.
    /// Not a certificate: which K samples to drop is a combinatorial choice
    /// the L1 problem only approximates (docs/method.md section 9).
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
    /// ([`Prepared::nonneg`]) only.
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
    /// With an outlier budget ([`Prepared::max_outliers`]): the samples a
    /// feasible fit leaves out (indices into the prepared channel, in
    /// increasing order), at most the budget. Empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outliers: Vec<usize>,
    /// With an outlier budget: how many samples the last L1 selection left
    /// outside (for [`SplitStatus::OverBudget`], more than the budget).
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
    samples: Vec<(usize, bool)>,
    fine: Vec<usize>,
    witnesses: Vec<Vec<f64>>,
    /// Fine-grid points and witnesses of numerator rows (`P >= 0`).
    num_fine: Vec<usize>,
    num_witnesses: Vec<Vec<f64>>,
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

/// Exact check of a candidate point against every sample and the pole grid.
struct Check {
    /// (normalised violation, sample, upper side)
    violations: Vec<(f64, usize, bool)>,
    /// (Q / sum|b|, grid point)
    grid_violations: Vec<(f64, usize)>,
    /// (P / sum|a|, grid point) where the numerator is below
    /// [`POLE_MIN_REL`] of its coefficient sum (with [`Prepared::nonneg`]).
    num_violations: Vec<(f64, usize)>,
    /// The [`POLE_BATCH`] grid points of smallest `Q / sum|b|` (passing or
    /// not); empty when some sample is violated (then they are not used).
    grid_lowest: Vec<(f64, usize)>,
    linf: f64,
    l2: f64,
    q_min_rel: f64,
    /// The evaluation condition over the samples; 0 (not computed) when
    /// some sample is outside (`violations` not empty).
    eval_condition: f64,
    /// The point's relative margin over the full problem's rows (every
    /// sample side, both pole grids): `min_i r_i . z / (m_i |z|_inf)` with
    /// `r_i` the unit row and `m_i` its margin, the quantity an
    /// infeasibility proof's `proof_margin` bounds. Over the grids only
    /// when some sample is outside: only a point with every sample inside
    /// is accepted, so only then is it computed in full.
    margin: f64,
}

/// The segment of the samples an outlier budget excludes: the channel's
/// whole range `[min lo, max hi]`. An excluded sample is still held inside
/// it, so that the fit cannot run off where nothing else constrains it
/// (without it, the yellow dense retro half at dt 0.5 with a 2% budget had
/// a fit of 555 at a sample of value 14.8, measured 2026-12-17).
fn envelope(prep: &Prepared) -> (f64, f64) {
    let lo = prep.lo.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = prep.hi.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// The row norms [`check_point`] divides by, fixed for a split's sizes
/// `(np, nq)`: computed at a split's first check instead of in every
/// check (over the 15,625 fine-grid points that was a third of a check's
/// work). Each is the same expression the check evaluated before, so a
/// check's results are bitwise the same.
struct RowNorms {
    np: usize,
    nq: usize,
    grids: std::cell::OnceCell<GridNorms>,
    /// Per sample `(c^2 |B_p|^2, |B_q|^2)`, for the margin of a point with
    /// every sample inside; computed at the first such check.
    samples: std::cell::OnceCell<Vec<(f64, f64)>>,
}

/// The grid rows' norms of [`RowNorms`].
struct GridNorms {
    /// `|B_q(g)|` over `Q`'s terms at each coarse grid point.
    coarse_q: Vec<f64>,
    /// `|B_q(g)|` at each fine grid point.
    fine_q: Vec<f64>,
    /// `|B_p(g)|` at each fine grid point (with [`Prepared::nonneg`], else empty).
    fine_p: Vec<f64>,
}

impl RowNorms {
    fn new(np: usize, nq: usize) -> RowNorms {
        RowNorms { np, nq, grids: std::cell::OnceCell::new(), samples: std::cell::OnceCell::new() }
    }

    fn grids(&self, prep: &Prepared) -> &GridNorms {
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

    fn samples(&self, prep: &Prepared) -> &[(f64, f64)] {
        let (np, nq) = (self.np, self.nq);
        self.samples.get_or_init(|| {
            (0..prep.len())
                .map(|i| {
                    let (prow, qrow) = (prep.p_row(i), prep.q_row(i));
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
fn check_point(prep: &Prepared, z: &[f64], np: usize, skip: &[bool], norms: &RowNorms) -> Check {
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
    let mut pq = Vec::with_capacity(n);
    for i in 0..n {
        let (p, q) = prep.parts(i, a, b);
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
        for (i, &(p, q)) in pq.iter().enumerate() {
            if skip.get(i).copied().unwrap_or(false) {
                continue;
            }
            let (p2, q2) = sample_norms[i];
            let m = SAMPLE_MARGIN * relative_width(prep.lo[i], prep.hi[i]) * zmax;
            for (bound, value) in [(prep.hi[i], prep.hi[i] * q - p), (prep.lo[i], p - prep.lo[i] * q)] {
                let norm = (p2 + bound * bound * q2).sqrt();
                if norm > 0.0 {
                    margin = margin.min(value / norm / m);
                }
            }
            cond = cond.max(condition_at(prep, i, a, b, (p, q)));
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
/// of `|f|` and the segment's width.
fn condition_at(prep: &Prepared, i: usize, a: &[f64], b: &[f64], (p, q): (f64, f64)) -> f64 {
    let f = p / q;
    let pa: f64 = a.iter().zip(prep.p_row(i)).map(|(x, y)| (x * y).abs()).sum();
    let qa: f64 = b.iter().zip(prep.q_row(i)).map(|(x, y)| (x * y).abs()).sum();
    let scale = f.abs().max(prep.hi[i] - prep.lo[i]).max(f64::MIN_POSITIVE);
    (prep.c[i].abs() * pa + f.abs() * qa) / (q.abs() * scale)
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

/// Cells per dimension of the domain box that [`batch_order`] buckets violated
/// samples into (`8^3 = 512` cells in 3-D, about the default batch of 400
/// sample sides, so a batch takes about one row per cell before it takes a
/// second one anywhere). The most violated sample sides of a dense file sit
/// side by side (neighbouring view angles of one light position), and rows
/// that close to each other cut off almost the same points, so a batch of
/// them mostly adds rows the next solve does not need. On the 47 min-norm
/// splits of the yellow dense `N = 48` at dt 1.0 the rounds fell from 477
/// to 407 with every side spread, and the run took 0.8x the time; 4 cells
/// did about as well, 6 to 16 no better, and with 10 and 16 one infeasible
/// split ended unproven (2026-12-23, `docs/benchmarks.md`).
const SPREAD_BINS: usize = 8;

/// A batch's first `1 / WORST_SHARE` are the most violated sides as they
/// are, before the spread ones: where the fit is worst (a retro peak)
/// needs several rows at once. With every side spread, the split 19/29 of
/// the yellow dense `N = 48` at dt 1.0 took 10 rounds instead of 6
/// (0.68-0.72 s instead of 0.50-0.53 s); with the worst quarter kept, 6
/// rounds, and the 47 splits gained as much as with every side spread
/// (412 rounds against 407).
const WORST_SHARE: usize = 4;

/// Orders violated sample sides `(violation, sample, upper)` for a batch
/// of `batch`: most violated first (ties by sample, then side); after the
/// first `batch / WORST_SHARE`, the rest spread over the domain
/// ([`spread_by_cell`]). Deterministic: the cells depend only on the
/// samples' coordinates.
fn batch_order(u: &[f64], dim: usize, viol: &mut Vec<(f64, usize, bool)>, batch: usize) {
    viol.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    spread_by_cell(u, dim, viol, batch / WORST_SHARE, |v| v.1);
}

/// Keeps the first `keep` of `items` (most violated first) where they are
/// and sorts the rest again, stably, by their rank within their cell of a
/// [`SPREAD_BINS`]-per-dimension grid over the mapped box, so that each
/// cell gives its most violated item before any cell gives its second.
/// `point(item)` is the item's point in `u` (row-major, `dim` per point).
fn spread_by_cell<T>(u: &[f64], dim: usize, items: &mut Vec<T>, keep: usize, point: impl Fn(&T) -> usize) {
    let mut rest = items.split_off(keep.min(items.len()));
    let mut seen: std::collections::HashMap<usize, usize> = Default::default();
    let mut ranked: Vec<(usize, T)> = rest
        .drain(..)
        .map(|v| {
            let r = seen.entry(spread_cell(u, dim, point(&v))).or_insert(0);
            *r += 1;
            (*r, v)
        })
        .collect();
    ranked.sort_by_key(|&(r, _)| r);
    items.extend(ranked.into_iter().map(|(_, v)| v));
}

/// The cell of point `i` of `u` (row-major, `dim` per point, in the mapped
/// box `[-1, 1]^dim`) in the [`SPREAD_BINS`]-per-dimension grid of
/// [`spread_by_cell`], as one row-major index.
fn spread_cell(u: &[f64], dim: usize, i: usize) -> usize {
    u[i * dim..(i + 1) * dim].iter().fold(0usize, |c, &x| {
        let b = ((x + 1.0) * 0.5 * SPREAD_BINS as f64).clamp(0.0, (SPREAD_BINS - 1) as f64) as usize;
        c * SPREAD_BINS + b
    })
}

/// Initial active set: `count` samples evenly spread over the data order
/// (the files are ordered by incidence, then by the view grid), plus the
/// largest values, which decide most of the fit.
fn initial_samples(prep: &Prepared, count: usize) -> Vec<usize> {
    let n = prep.len();
    let mut chosen = vec![false; n];
    let step = (n as f64 / count.max(1) as f64).max(1.0);
    let mut f = 0.0;
    while (f as usize) < n {
        chosen[f as usize] = true;
        f += step;
    }
    let mut by_value: Vec<usize> = (0..n).collect();
    by_value.sort_by(|&a, &b| prep.y[b].total_cmp(&prep.y[a]).then(a.cmp(&b)));
    for &i in by_value.iter().take((count / 10).max(1)) {
        chosen[i] = true;
    }
    (0..n).filter(|&i| chosen[i]).collect()
}

/// What one round's check of the solver's point concluded.
enum RoundEnd {
    /// Every sample and grid point passes and `Q > 0` is proven.
    Verified(Check),
    /// Sample or grid rows were added; solve again.
    Grown,
    /// Every sample and grid point passes; certificate witnesses were
    /// added as pole rows. Solve again.
    Witnessed,
    /// Nothing could be added: the split ends with this status.
    Stop(SplitStatus),
}

/// Where an active row came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Origin {
    /// One side of a sample.
    Sample { i: usize, upper: bool },
    /// A coarse pole-grid point.
    Coarse(usize),
    /// A fine pole-grid point.
    Fine(usize),
    /// A witness of the positivity certificate (index into `witnesses`).
    Witness(usize),
    /// A fine-grid point of the numerator rows `P >= 0`.
    NumFine(usize),
    /// A witness of the numerator's certificate (index into `num_witnesses`).
    NumWitness(usize),
}

/// Per candidate row: whether it is in the active set, and whether it was
/// ever removed from it (a row is removed at most once, see [`ActiveSet::prune`]).
#[derive(Clone, Copy, Debug, Default)]
struct RowState {
    active: bool,
    removed: bool,
}

/// The active set of one split: the constraint rows handed to the solver
/// and which samples, grid points and certificate witnesses they came from.
struct ActiveSet<'a> {
    prep: &'a Prepared,
    np: usize,
    nq: usize,
    rows: Rows,
    /// Origin of each row of `rows`.
    origins: Vec<Origin>,
    upper: Vec<RowState>,
    lower: Vec<RowState>,
    coarse: Vec<RowState>,
    fine: Vec<RowState>,
    /// Certificate witnesses (points in `u`) and their state.
    witnesses: Vec<(Vec<f64>, RowState)>,
    /// Numerator rows on the fine grid, and the numerator certificate's
    /// witnesses (with [`Prepared::nonneg`]).
    num_fine: Vec<RowState>,
    num_witnesses: Vec<(Vec<f64>, RowState)>,
    /// Highest degree per dimension of the prepared terms (for witness rows).
    degs: Vec<usize>,
    /// Scratch row of length `np + nq`.
    r: Vec<f64>,
    /// The row norms of the checks of this split's points.
    norms: RowNorms,
    /// Samples excluded by an outlier budget (empty: none): their rows hold
    /// them inside the [`envelope`] `env` instead of their segments.
    skip: Vec<bool>,
    env: (f64, f64),
    /// Whether certificate witnesses join with their [`descend`]ed points
    /// too: set for the L2 steps (`L2Polish`), whose rows decide the fit's
    /// error but no verdict, and in the decision loop once it has had
    /// [`DEEPEN_AFTER_WITNESS_ROUNDS`] witness rounds (see
    /// `ActiveSet::deepened`).
    deepen_witnesses: bool,
}

impl<'a> ActiveSet<'a> {
    /// Round 0's rows: both sides of a spread subset of samples and every
    /// coarse pole-grid point.
    fn seed(prep: &'a Prepared, np: usize, nq: usize, qs: &QpSettings, skip: Vec<bool>) -> Self {
        let (initial, lifted) = (qs.initial_active, qs.lifted_rows);
        let n = prep.len();
        let mut set = ActiveSet {
            prep,
            np,
            nq,
            rows: Rows::new(np + nq),
            origins: vec![],
            upper: vec![RowState::default(); n],
            lower: vec![RowState::default(); n],
            coarse: vec![RowState::default(); prep.coarse_len()],
            fine: vec![RowState::default(); prep.fine_len()],
            witnesses: vec![],
            num_fine: vec![RowState::default(); prep.fine_len()],
            num_witnesses: vec![],
            degs: prep.degrees(),
            r: vec![0.0; np + nq],
            norms: RowNorms::new(np, nq),
            env: if skip.is_empty() { (0.0, 0.0) } else { envelope(prep) },
            deepen_witnesses: false,
            skip,
        };
        set.rows.lift = (lifted && np + nq >= qp::LIFT_MIN_COLUMNS)
            .then(|| qp::Lift::new(&prep.p_indices[..np], &prep.q_indices[..nq], prep.lift_coordinate, prep.basis))
            .flatten()
            .map(std::sync::Arc::new);
        for i in initial_samples(prep, initial) {
            set.add(Origin::Sample { i, upper: true });
            set.add(Origin::Sample { i, upper: false });
        }
        for g in 0..set.coarse.len() {
            set.add(Origin::Coarse(g));
        }
        set
    }

    fn state(&mut self, o: Origin) -> &mut RowState {
        match o {
            Origin::Sample { i, upper: true } => &mut self.upper[i],
            Origin::Sample { i, upper: false } => &mut self.lower[i],
            Origin::Coarse(g) => &mut self.coarse[g],
            Origin::Fine(g) => &mut self.fine[g],
            Origin::Witness(w) => &mut self.witnesses[w].1,
            Origin::NumFine(g) => &mut self.num_fine[g],
            Origin::NumWitness(w) => &mut self.num_witnesses[w].1,
        }
    }

    /// Adds the row of `o` unless it is active already; true if added.
    ///
    /// Sample rows: upper `hi Q - c P >= m |r|`, lower `c P - lo Q >= m |r|`
    /// with `m` = [`SAMPLE_MARGIN`] times the segment's relative width;
    /// pole rows: `Q(g) >= POLE_MARGIN |B_q(g)|`.
    fn add(&mut self, o: Origin) -> bool {
        if self.state(o).active {
            return false;
        }
        let (prep, np, nq) = (self.prep, self.np, self.nq);
        let pushed = match o {
            Origin::Sample { i, upper } => {
                let s = if upper { -1.0 } else { 1.0 };
                let (lo, hi) =
                    if self.skip.get(i).copied().unwrap_or(false) { self.env } else { (prep.lo[i], prep.hi[i]) };
                let bound = if upper { hi } else { lo };
                for (rj, bj) in self.r[..np].iter_mut().zip(prep.p_row(i)) {
                    *rj = s * prep.c[i] * bj;
                }
                for (rj, bj) in self.r[np..np + nq].iter_mut().zip(prep.q_row(i)) {
                    *rj = -s * bound * bj;
                }
                let key = prep.sample_u[i * prep.dim + prep.lift_coordinate];
                self.rows.push_keyed(&self.r, SAMPLE_MARGIN * relative_width(lo, hi), key)
            }
            Origin::Coarse(g) => {
                let key = prep.pole_coarse_u[g * prep.dim + prep.lift_coordinate];
                self.push_pole_values(prep.coarse_q(g), key)
            }
            Origin::Fine(g) => self.push_pole_values(prep.fine_q(g), self.fine_key(g)),
            Origin::Witness(w) => {
                let t = Tables::new(prep.basis, &self.witnesses[w].0, &self.degs);
                let vals: Vec<f64> = prep.q_indices[..nq].iter().map(|k| t.term(k)).collect();
                let key = self.witnesses[w].0[prep.lift_coordinate];
                self.push_pole_values(&vals, key)
            }
            Origin::NumFine(g) => self.push_num_values(prep.fine_p(g), self.fine_key(g)),
            Origin::NumWitness(w) => {
                let t = Tables::new(prep.basis, &self.num_witnesses[w].0, &self.degs);
                let vals: Vec<f64> = prep.p_indices[..np].iter().map(|k| t.term(k)).collect();
                let key = self.num_witnesses[w].0[prep.lift_coordinate];
                self.push_num_values(&vals, key)
            }
        };
        // A row of norm 0 constrains nothing; it counts as active so that it
        // is not offered again.
        self.state(o).active = true;
        if pushed {
            self.origins.push(o);
        }
        true
    }

    /// The lifting coordinate ([`qp::Lift`]) of fine-grid point `g`.
    fn fine_key(&self, g: usize) -> f64 {
        self.prep.pole_fine_u[g * self.prep.dim + self.prep.lift_coordinate]
    }

    /// `Q(g) >= m |B_q(g)|` for basis values `vals` at a point `g` whose
    /// lifting coordinate is `key`.
    fn push_pole_values(&mut self, vals: &[f64], key: f64) -> bool {
        let np = self.np;
        self.r[..np].iter_mut().for_each(|v| *v = 0.0);
        self.r[np..].copy_from_slice(&vals[..self.nq]);
        self.rows.push_keyed(&self.r, POLE_MARGIN, key)
    }

    /// `P(g) >= m |B_p(g)|` for basis values `vals` at a point `g` whose
    /// lifting coordinate is `key`.
    fn push_num_values(&mut self, vals: &[f64], key: f64) -> bool {
        let np = self.np;
        self.r[..np].copy_from_slice(&vals[..np]);
        self.r[np..].iter_mut().for_each(|v| *v = 0.0);
        self.rows.push_keyed(&self.r, NONNEG_MARGIN, key)
    }

    /// The certificate of `poly > 0` within `cells`, and the points to add
    /// as rows if it is not proven: its witnesses, or the lowest point of
    /// an unresolved search, [`ActiveSet::deepened`].
    fn certify_points(&self, poly: &Poly, cells: usize) -> (Positivity, Option<Vec<Vec<f64>>>) {
        let pos = certify(self.prep.basis, poly, self.prep.dim, cells);
        let points = match &pos {
            Positivity::Proven { .. } => None,
            Positivity::Witness { at, .. } => Some(at.clone()),
            Positivity::Unresolved { at, .. } => Some(vec![at.clone()]),
        };
        (pos, points.map(|at| self.deepened(at, poly)))
    }

    /// `points` (a certificate's witnesses of `poly`), followed, with
    /// `deepen_witnesses`, by the point a [`descend`] from each reaches
    /// where that is new. A witness is where the certificate first saw
    /// `poly` too low, not where it is lowest: a row there leaves the dip
    /// free to move next door. In every round of the decision loop the
    /// same points would change the paths of splits whose fits are
    /// thinnest: with them there too, the yellow dense 47 splits of
    /// `N = 48` at dt 1.0 took 0.90x the time but their best fit ended at
    /// L2 0.1074, not 0.1033 (2026-12-23); past a few witness rounds only
    /// ([`DEEPEN_AFTER_WITNESS_ROUNDS`]) they keep it.
    fn deepened(&self, mut points: Vec<Vec<f64>>, poly: &Poly) -> Vec<Vec<f64>> {
        if self.deepen_witnesses {
            for i in 0..points.len() {
                let d = descend(self.prep.basis, poly, self.prep.dim, &points[i]);
                if !points.contains(&d) {
                    points.push(d);
                }
            }
        }
        points
    }

    /// Adds certificate witnesses (points in `u`) as pole rows; returns how
    /// many were added (new points, or known ones no longer active).
    fn add_witnesses(&mut self, points: Vec<Vec<f64>>) -> usize {
        self.add_points(points, false)
    }

    /// Adds witnesses of a certificate as rows: of `Q > 0` (pole rows) or,
    /// with `numerator`, of `P >= 0`. Returns how many were added.
    fn add_points(&mut self, points: Vec<Vec<f64>>, numerator: bool) -> usize {
        let mut added = 0;
        for at in points {
            let list = if numerator { &mut self.num_witnesses } else { &mut self.witnesses };
            let w = match list.iter().position(|(p, _)| *p == at) {
                Some(w) => w,
                None => {
                    list.push((at, RowState::default()));
                    list.len() - 1
                }
            };
            let o = if numerator { Origin::NumWitness(w) } else { Origin::Witness(w) };
            if self.add(o) {
                added += 1;
            }
        }
        added
    }

    /// The most violated new rows join: up to `batch` sample sides (the
    /// worst `batch / WORST_SHARE` first, then the others spread over the
    /// domain, [`batch_order`]) and [`POLE_BATCH`] fine-grid points of each
    /// kind ([`ActiveSet::add_grid`], spread the same way), in a total
    /// order (the first share by violation, then index, then side; the
    /// rest by cell rank, then the same keys), so the path does not depend
    /// on anything else.
    fn grow(
        &mut self,
        mut viol: Vec<(f64, usize, bool)>,
        gviol: Vec<(f64, usize)>,
        nviol: Vec<(f64, usize)>,
        batch: usize,
    ) -> usize {
        batch_order(&self.prep.sample_u, self.prep.dim, &mut viol, batch);
        let mut added = 0;
        for &(_, i, upper) in viol.iter() {
            if added >= batch {
                break;
            }
            if self.add(Origin::Sample { i, upper }) {
                added += 1;
            }
        }
        added + self.add_grid(gviol, Origin::Fine) + self.add_grid(nviol, Origin::NumFine)
    }

    /// Up to [`POLE_BATCH`] of the failing grid points `(value, g)` join as
    /// the rows `origin(g)`: the `POLE_BATCH / WORST_SHARE` lowest, then
    /// the others spread over the box ([`spread_by_cell`]), in a total
    /// order (the lowest share by value, then index; the rest by cell
    /// rank, then value, then index). Points already active count in the
    /// share and the ranks, as violated sample sides already active do in
    /// [`batch_order`]. The lowest points of a dip sit side by side, and a
    /// batch of them only pinned that dip: on the 47 splits of the yellow
    /// dense `N = 48` at dt 1.0 the points where `P < 0` ran into the
    /// thousands and left at 64 a round (rounds that added nothing else),
    /// and with the batch spread the splits took 9,599 interior-point
    /// iterations against 11,305, on final sets 11% smaller (2026-12-24).
    /// Spread for `P`'s points alone, the dt 0.5 search lost its thin fit
    /// at N = 64 (answer 65); spread for both, it kept it.
    fn add_grid(&mut self, mut viol: Vec<(f64, usize)>, origin: fn(usize) -> Origin) -> usize {
        viol.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        spread_by_cell(&self.prep.pole_fine_u, self.prep.dim, &mut viol, POLE_BATCH / WORST_SHARE, |v| v.1);
        let mut added = 0;
        for &(_, g) in viol.iter() {
            if added >= POLE_BATCH {
                break;
            }
            if self.add(origin(g)) {
                added += 1;
            }
        }
        added
    }

    /// Removes the sample rows that have room to spare at the solver's point
    /// `z` (`row . z >= (1 + slack) margin`, with [`PRUNE_SLACK`] or
    /// [`SCREEN_PRUNE_SLACK`]) and were never removed before; returns how
    /// many. Called only after a round whose optimum strictly improved on
    /// the previous round's: a witness round (every sample fitted), or a
    /// round that added samples to a large working set or was screened
    /// (see `docs/method.md`, section 6). Removing rows that do not
    /// bind at an optimum leaves it optimal, so the optimum stays monotone
    /// over the rounds, and since a row is removed at most once the loop
    /// still ends. An infeasible verdict stays a certificate: the rows are a
    /// subset of the full problem's whatever was removed.
    fn prune(&mut self, z: &[f64], slack: f64) -> usize {
        let keep: Vec<bool> = (0..self.rows.len())
            .map(|i| {
                let o = self.origins[i];
                // Pole rows stay: they are what holds `Q` up between the
                // samples, and a dip let back in costs a certificate round.
                !matches!(o, Origin::Sample { .. })
                    || self.state_of(o).removed
                    || !(self.rows.margin_ratio(i, z) >= 1.0 + slack)
            })
            .collect();
        let mut removed = 0;
        for (i, &k) in keep.iter().enumerate() {
            if !k {
                let st = self.state(self.origins[i]);
                st.active = false;
                st.removed = true;
                removed += 1;
            }
        }
        if removed > 0 {
            self.rows.retain(&keep);
            let mut it = keep.iter();
            self.origins.retain(|_| *it.next().expect("one flag per row"));
        }
        removed
    }

    /// Seeds the set with another split's final rows (those this set can
    /// express: fine-grid indices and samples of the same prepared channel).
    fn add_warm(&mut self, w: &WarmStart) {
        for &(i, upper) in &w.samples {
            if i < self.upper.len() {
                self.add(Origin::Sample { i, upper });
            }
        }
        for &g in &w.fine {
            if g < self.fine.len() {
                self.add(Origin::Fine(g));
            }
        }
        self.add_witnesses(w.witnesses.clone());
        if self.prep.nonneg {
            for &g in &w.num_fine {
                if g < self.num_fine.len() {
                    self.add(Origin::NumFine(g));
                }
            }
            self.add_points(w.num_witnesses.clone(), true);
        }
    }

    /// The active rows by origin (coarse-grid rows are in every seed anyway).
    fn warm_start(&self) -> WarmStart {
        self.warm_start_of(|_| true)
    }

    /// The rows of [`ActiveSet::warm_start`] with `keep(row)`.
    fn warm_start_of(&self, keep: impl Fn(usize) -> bool) -> WarmStart {
        let mut w = WarmStart::default();
        for (i, &o) in self.origins.iter().enumerate() {
            if !keep(i) {
                continue;
            }
            match o {
                Origin::Sample { i, upper } => w.samples.push((i, upper)),
                Origin::Fine(g) => w.fine.push(g),
                Origin::Witness(j) => w.witnesses.push(self.witnesses[j].0.clone()),
                Origin::NumFine(g) => w.num_fine.push(g),
                Origin::NumWitness(j) => w.num_witnesses.push(self.num_witnesses[j].0.clone()),
                Origin::Coarse(_) => {}
            }
        }
        w
    }

    fn state_of(&self, o: Origin) -> RowState {
        match o {
            Origin::Sample { i, upper: true } => self.upper[i],
            Origin::Sample { i, upper: false } => self.lower[i],
            Origin::Coarse(g) => self.coarse[g],
            Origin::Fine(g) => self.fine[g],
            Origin::Witness(w) => self.witnesses[w].1,
            Origin::NumFine(g) => self.num_fine[g],
            Origin::NumWitness(w) => self.num_witnesses[w].1,
        }
    }

    /// Checks the solver's point `z` against everything and grows the set
    /// where it fails: samples and the fine grid first; once they pass, the
    /// positivity certificate of `Q`, whose witnesses become pole rows.
    fn check_and_grow(&mut self, z: &[f64], qs: &QpSettings, result: &mut SplitResult) -> RoundEnd {
        let (prep, np, nq) = (self.prep, self.np, self.nq);
        let check = check_point(prep, z, np, &self.skip, &self.norms);
        if !check.violations.is_empty() || !check.grid_violations.is_empty() || !check.num_violations.is_empty() {
            return match self.grow(check.violations, check.grid_violations, check.num_violations, qs.batch) {
                // Every violated row is already active: the solver's point
                // does not satisfy its own constraints.
                0 => RoundEnd::Stop(SplitStatus::Inaccurate),
                _ => RoundEnd::Grown,
            };
        }
        // Samples and grid pass: prove Q > 0 on the whole box.
        let q = Poly { indices: prep.q_indices[..nq].to_vec(), coeffs: z[np..].to_vec() };
        let (pos, witnesses) = self.certify_points(&q, qs.pole_cells);
        result.positivity = Some(pos);
        match witnesses {
            None if prep.nonneg => {
                // `Q > 0` is proven: now `P >= 0`, so that `f >= 0` on the box.
                let p = Poly { indices: prep.p_indices[..np].to_vec(), coeffs: z[..np].to_vec() };
                let (sign, points) = self.certify_points(&p, qs.pole_cells);
                result.nonnegativity = Some(sign);
                match points {
                    None => RoundEnd::Verified(check),
                    Some(points) => match self.add_points(points, true) {
                        0 => RoundEnd::Stop(SplitStatus::SignUnproven),
                        _ => RoundEnd::Witnessed,
                    },
                }
            }
            None => RoundEnd::Verified(check),
            Some(points) => match self.add_witnesses(points) {
                0 => RoundEnd::Stop(SplitStatus::PoleUnproven),
                _ => {
                    // The next solve moves `Q`'s dip; pinning the grid points
                    // where `Q` is lowest keeps it from moving next door.
                    for &(_, g) in &check.grid_lowest {
                        self.add(Origin::Fine(g));
                    }
                    RoundEnd::Witnessed
                }
            },
        }
    }
}

/// The optimum of one round's problem, to tell whether the working set's
/// problem got strictly tighter from one round to the next.
#[derive(Clone, Copy, Debug)]
enum Optimum {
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
/// its least-squares steps ([`polish_l2`]) replace the decision's point,
/// so a min-norm point would only be another start for them, bought with
/// QPs that take 31-60 iterations where the LP takes about 25, or fail at
/// the cap (on the 47 splits of `N = 48` at dt 1.0 on the yellow dense
/// retro half, 33 of the 37 feasible splits had a QP fail, 22 of them in
/// round 1). Measured there in `docs/benchmarks.md` (2026-12-23).
fn solve(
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
fn accept(result: &mut SplitResult, c: Check, z: &[f64], np: usize) {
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

/// [`fit_split`], abandoned (status [`SplitStatus::TimeLimit`]) at the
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

/// `skip` as a mask over `n` samples: true at the listed indices.
fn mask(n: usize, list: &[usize]) -> Vec<bool> {
    let mut m = vec![false; n];
    for &i in list {
        if i < n {
            m[i] = true;
        }
    }
    m
}

/// Re-weighted solves of [`select_outliers`] after its rows settle. On the
/// test with four corrupted samples of a rational (solver tests), plain L1
/// left five samples outside; with two re-weightings it finds the four.
/// Each costs one LP of the final working set.
const REWEIGHT_STEPS: usize = 2;

/// The `sigma` at which a row's weight halves in a re-weighting: 100 times
/// [`ELASTIC_NOISE`], so that noise-level rows keep their full weight.
const REWEIGHT_SCALE: f64 = 1e-4;

/// Passes of [`fit_with_budget`] at most: an L1 selection then the exact
/// fit without the selected samples; a pass whose exact fit is infeasible
/// (rows the L1 problem did not hold: the fine grid, the certificates'
/// witnesses) hands its rows to the next selection. On the shared files
/// the first pass settled every split that fitted; 3 leaves room for
/// certificate rows without letting an unlucky split run on.
const OUTLIER_PASSES: usize = 3;

/// The fit with an outlier budget `K = prep.max_outliers` (docs/method.md
/// section 9): per pass, [`select_outliers`] finds the samples the L1
/// problem leaves outside; more than `K` ends the split
/// [`SplitStatus::OverBudget`]; else the exact active-set fit runs without
/// them and its verdict is the split's (an infeasible one is only
/// infeasible for that selection: the next pass selects again). A feasible
/// result lists its outliers in [`SplitResult::outliers`].
fn fit_with_budget(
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
fn select_outliers(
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

/// The exact active-set fit of `docs/method.md` over every sample but
/// those with `skip[i]` (empty: all), with screening precision after round
/// 0 if `screen` (section 5).
#[allow(clippy::too_many_arguments)]
fn exact_fit(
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
enum Seed {
    /// Every row (the split ended undecided).
    All,
    /// The rows within [`PRUNE_SLACK`] of binding at the verified point.
    Binding(Vec<f64>),
    /// The rows of the infeasibility certificate.
    Support(Vec<usize>),
}

/// Sanathanan-Koerner steps of [`polish_l2`] at most. Each re-weights by
/// the last verified denominator; the L2 error stopped moving after 2-3
/// steps on the shared data, and a step is not guaranteed to descend.
const L2_STEPS: usize = 8;

/// Gauss-Newton steps of [`polish_l2`] at most, after the
/// Sanathanan-Koerner ones stop gaining. SK minimises the residual
/// `c P - y Q` weighted by the last denominator, which is not a descent
/// method for the L2 error of `c P / Q`; GN steps linearise `c P / Q`
/// itself.
const GN_STEPS: usize = 8;

/// Sanathanan-Koerner steps of [`L2Steps::SanathanKoernerProbe`]: the first
/// steps take most of the gain (split 19/29 of `N = 48` at dt 1.0:
/// L2 0.242, 0.175, 0.147, then 0.134 to 0.125 in six more), enough to
/// rank a size's splits. One step picked the same best split as two in
/// the three `Fixed` runs tried (2026-12-23, fbac860: the 47 splits of
/// `N = 48` on the yellow dense retro half at dt 1.0, split 28/20, L2
/// 0.1033; the bundled sparse file at dt 1.5, split 33/15, L2 0.2558; the
/// yellow dense light-view separable `N = 36`, split 18/18, L2 0.1208)
/// and took 0.76-0.97x the time (the polish itself 3.2-3.4 s against
/// 5.1-6.0 s on the first).
pub const SK_PROBE_STEPS: usize = 1;

/// Active-set rounds per step of [`polish_l2`] (solve, check every sample,
/// the grid and the certificate, add what fails).
const L2_ROUNDS: usize = 20;

/// Rounds of one step of [`polish_l2`] that end with every sample inside
/// but `Q` dipping, and no damped point verified, after which the step is
/// given up. On the yellow dense split 19/29 of N = 48 at dt 1.0 the last
/// Gauss-Newton step went through all [`L2_ROUNDS`] such rounds, adding 1-5
/// witnesses each, and never verified a point (5.4 s for the split, 2.9 s
/// with this cap, the same L2 0.1114); where a step succeeded, its first
/// such round did. All 47 splits of that size (2026-12-18): cap 1 42.6 s,
/// cap 3 45.1 s, the same best and median L2.
const L2_WITNESS_ROUNDS: usize = 3;

/// Rows that a step of [`polish_l2`] hands its QP: those of the working set
/// whose margin ratio at the step's starting fit is below this many times
/// the smallest ratio of their kind (sample rows, pole rows), and every row
/// that joins during the step ([`step_point`]). At the verified fits of
/// the yellow dense split 19/29 of `N = 48` at dt 1.0, about 60% of the
/// working set's 1,300-1,800 rows had 100 times the smallest ratio or
/// more; with this bound the QPs took about 300-550 rows, and the split
/// took 1.52 s against 2.77-2.85 s, the 47 splits of that size 16.1-18.2 s
/// against 20.7-21.2 s with the same fits (L2 within 5e-4 relative,
/// 2026-12-23).
const L2_BIND_RATIO: f64 = 100.0;

/// A step whose verified L2 error improves by less than this (relative)
/// ends the iteration.
const L2_MIN_GAIN: f64 = 1e-3;

/// Damping factors tried, largest first, when an L2 candidate fits every
/// sample but its `Q` dips: `z + alpha (candidate - z)`.
const L2_DAMPING: [f64; 4] = [0.5, 0.25, 0.125, 0.0625];

/// A verified candidate of the L2 polish: the point, its check, and the
/// certificates of `Q > 0` and (with [`Prepared::nonneg`]) of `P >= 0`.
type Candidate = (Vec<f64>, Check, Option<Positivity>, Option<Positivity>);

/// The first damped point between the verified fit `z` and the candidate
/// `zc` (both at the normalised scale) of the split of `set` that passes
/// every check (samples, fine grid, certificate, condition) with an L2
/// error below `l2`.
fn damped(set: &ActiveSet, z: &[f64], zc: &[f64], qs: &QpSettings, l2: f64) -> Option<Candidate> {
    let (prep, np, nq) = (set.prep, set.np, set.nq);
    for alpha in L2_DAMPING {
        let za: Vec<f64> = z.iter().zip(zc).map(|(a, b)| a + alpha * (b - a)).collect();
        let c = check_point(prep, &za, np, &set.skip, &set.norms);
        if !c.violations.is_empty() || !c.grid_violations.is_empty() || !c.num_violations.is_empty() || !(c.l2 < l2) {
            continue;
        }
        if !(c.eval_condition <= MAX_EVAL_CONDITION) {
            continue;
        }
        let q = Poly { indices: prep.q_indices[..nq].to_vec(), coeffs: za[np..].to_vec() };
        let pos = certify(prep.basis, &q, prep.dim, qs.pole_cells);
        if !matches!(pos, Positivity::Proven { .. }) {
            continue;
        }
        let sign = prep.nonneg.then(|| {
            let p = Poly { indices: prep.p_indices[..np].to_vec(), coeffs: za[..np].to_vec() };
            certify(prep.basis, &p, prep.dim, qs.pole_cells)
        });
        if sign.as_ref().is_none_or(|s| s.is_proven()) {
            return Some((za, c, Some(pos), sign));
        }
    }
    None
}

/// 0 for a sample row, 1 for a pole row (of `Q` or `P`): the two kinds whose
/// margins the L2 steps scale apart.
fn row_kind(o: Origin) -> usize {
    usize::from(!matches!(o, Origin::Sample { .. }))
}

/// The point of one round of an L2 step: the QP `qp::nearest_normalised` of
/// the whitened rows `i` of `rows` with `handed[i]` (margins scaled by
/// `scale(i)`), solved again with the rows it misses until it misses none.
/// The QP is strictly convex, so once no row is missed its optimum is the
/// one over all the rows: leaving out rows far from binding
/// ([`L2_BIND_RATIO`]) changes the cost of a solve, not its point (up to
/// the solver's tolerance). Rows found missed stay in `handed`. A failed
/// solve is retried once with iterative refinement (on in `limits` from
/// then on); `None` if that fails too.
fn step_point(
    rows: &Rows,
    white: &Whitening,
    scale: impl Fn(usize) -> f64,
    handed: &mut [bool],
    limits: &mut Limits,
    stats: &mut qp::Stats,
) -> Option<Vec<f64>> {
    loop {
        let mut sub = rows.clone();
        sub.retain(handed);
        let index: Vec<usize> = (0..handed.len()).filter(|&i| handed[i]).collect();
        let white_rows = white.rows(&sub, |j| scale(index[j]))?;
        let mut w = qp::nearest_normalised(&white_rows, white.e_white(), white.target(), *limits, stats);
        if w.is_none() && !limits.refine {
            limits.refine = true;
            w = qp::nearest_normalised(&white_rows, white.e_white(), white.target(), *limits, stats);
        }
        let z = white.point(&w?)?;
        let mut missed = false;
        for (i, h) in handed.iter_mut().enumerate() {
            if !*h && rows.value(i, &z) < scale(i) * rows.margin[i] {
                *h = true;
                missed = true;
            }
        }
        if !missed {
            return Some(z);
        }
    }
}

/// The least-squares fit inside the band ([`Objective::L2`], see the
/// `fit::l2` module docs and docs/method.md section 5): starting from a feasible split's verified fit and
/// final working set, Sanathanan-Koerner steps, each an active-set loop of
/// its own. A verified point (every sample inside its segment, the fine
/// grid, `Q > 0` proven, condition within [`MAX_EVAL_CONDITION`]) with a
/// smaller L2 error replaces the fit; anything else leaves it as it was.
/// Solver counts and time are added to `r`'s.
pub fn polish_l2(prep: &Prepared, r: &mut SplitResult, qs: &QpSettings, deadline: Deadline) {
    polish_l2_steps(prep, r, qs, deadline, L2Steps::Both)
}

/// Which steps of the L2 polish run ([`polish_l2_steps`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum L2Steps {
    /// Sanathanan-Koerner steps, then Gauss-Newton steps.
    Both,
    /// Sanathanan-Koerner steps only.
    SanathanKoerner,
    /// At most [`SK_PROBE_STEPS`] Sanathanan-Koerner steps: how the search
    /// ranks a size's feasible splits before polishing the best of them.
    SanathanKoernerProbe,
    /// Gauss-Newton steps only (on a fit the SK steps already polished).
    GaussNewton,
}

/// [`polish_l2`] with a choice of steps: the search polishes every feasible
/// split with SK steps and only the best few with GN steps
/// (`search::GN_CANDIDATES`). Each kind of step keeps a share of the
/// margins of the fit it starts from, so SK then GN in one call and in two
/// calls give the same fit.
pub fn polish_l2_steps(prep: &Prepared, r: &mut SplitResult, qs: &QpSettings, deadline: Deadline, steps_run: L2Steps) {
    if let Some(mut polish) = L2Polish::new(prep, r, qs, steps_run) {
        polish.run(r, qs, deadline, steps_run);
    }
}

/// The state of one split's L2 polish between two calls of
/// [`L2Polish::run`]: the search probes every feasible split with
/// [`L2Steps::SanathanKoernerProbe`] and goes on with the full SK steps
/// for the best of them from where the probe stopped. The state is what a
/// single call would have had at that point, so the fit is bitwise the
/// one of a call with [`L2Steps::SanathanKoerner`] from the start (which
/// the search ran before, repeating the probe's step).
pub(crate) struct L2Polish<'a> {
    set: ActiveSet<'a>,
    limits: Limits,
    /// The last verified fit, at the scale of the last step's whitening.
    z: Vec<f64>,
    first_margin: Option<[f64; 2]>,
    gauss_newton: bool,
    /// Steps begun (Gauss-Newton ones count from [`L2_STEPS`]).
    steps: usize,
    /// True once the polish has ended for a reason other than
    /// [`SK_PROBE_STEPS`]: a later call does nothing.
    finished: bool,
}

impl<'a> L2Polish<'a> {
    /// The polish of `r`'s verified fit, from its final working set;
    /// `None` unless `r` is feasible. `first` is the kind of step the first
    /// call runs.
    pub(crate) fn new(prep: &'a Prepared, r: &SplitResult, qs: &QpSettings, first: L2Steps) -> Option<Self> {
        let (a0, b0) = r.coeffs.as_ref()?;
        if r.status != SplitStatus::Feasible {
            return None;
        }
        let mut set = ActiveSet::seed(prep, r.np, r.nq, qs, mask(prep.len(), &r.outliers));
        set.add_warm(&r.warm);
        set.deepen_witnesses = true;
        let gauss_newton = first == L2Steps::GaussNewton;
        Some(L2Polish {
            set,
            // Unrefined first, as in the decision loop (`Limits::refine`);
            // refined from the first solve that fails.
            limits: Limits {
                max_iter: qs.max_iter,
                time_limit: qs.qp_time_limit,
                refine: false,
                precision: Precision::Full,
            },
            z: a0.iter().chain(b0).copied().collect(),
            first_margin: None,
            gauss_newton,
            steps: if gauss_newton { L2_STEPS } else { 0 },
            finished: false,
        })
    }

    /// Runs the steps `steps_run` allows on `r` (the result the state was
    /// made from, or last run on); solver counts and time are added to `r`'s.
    pub(crate) fn run(&mut self, r: &mut SplitResult, qs: &QpSettings, deadline: Deadline, steps_run: L2Steps) {
        if !self.finished {
            let start = Instant::now();
            let mut stats = qp::Stats::default();
            let rounds = self.steps_until_paused(r, qs, deadline, steps_run, &mut stats);
            r.qps += stats.solves;
            r.iterations += stats.iterations;
            r.rounds += rounds;
            r.seconds += start.elapsed().as_secs_f64();
        }
    }

    /// The step loop of [`L2Polish::run`]; returns the rounds it ran.
    fn steps_until_paused(
        &mut self,
        r: &mut SplitResult,
        qs: &QpSettings,
        deadline: Deadline,
        steps_run: L2Steps,
        stats: &mut qp::Stats,
    ) -> usize {
        let L2Polish { set, limits, z, first_margin, gauss_newton, steps, finished } = self;
        let (prep, np, nq) = (set.prep, set.np, set.nq);
        let mut rounds = 0;
        // Any way out of the loop but the probe's step limit ends the polish.
        *finished = true;
        // Sanathanan-Koerner steps until one stops gaining, then Gauss-Newton
        // steps on the true L2 (docs/method.md section 5).
        'steps: loop {
            if *steps >= L2_STEPS + GN_STEPS {
                break;
            }
            if steps_run == L2Steps::SanathanKoernerProbe && *steps >= SK_PROBE_STEPS {
                *finished = false;
                break;
            }
            *steps += 1;
            let white = if *gauss_newton {
                Whitening::gauss_newton(prep, z, np, nq, &set.skip)
            } else {
                Whitening::new(prep, z, np, nq, &set.skip)
            };
            let Some(white) = white else { break };
            // The last fit at the normalised scale, and its smallest margin.
            let scale = white.scale(z);
            if !(scale > 0.0) {
                break;
            }
            z.iter_mut().for_each(|v| *v /= scale);
            // The smallest margin ratios of the sample rows and of the pole
            // rows, apart: a denominator held up only by the samples' (tiny)
            // margin dipped between the grid points in every round.
            let mut s0 = [f64::INFINITY; 2];
            for i in 0..set.rows.len() {
                let g = row_kind(set.origins[i]);
                s0[g] = s0[g].min(set.rows.margin_ratio(i, z));
            }
            if s0.iter().any(|v| !(*v > 0.0)) {
                break;
            }
            // The rows keep a share of the first fit's margins in every step
            // (not of the last one's, which would let them shrink step by
            // step), or the last fit's own if the re-normalised scale is below.
            let floor = *first_margin.get_or_insert([L2_MARGIN_FRACTION * s0[0], L2_MARGIN_FRACTION * s0[1]]);
            let scale_of = [floor[0].min(s0[0]), floor[1].min(s0[1])];
            let mut found = None;
            let mut witnessed = 0;
            let mut handed: Vec<bool> = (0..set.rows.len())
                .map(|i| set.rows.margin_ratio(i, z) < L2_BIND_RATIO * s0[row_kind(set.origins[i])])
                .collect();
            for _ in 0..L2_ROUNDS {
                rounds += 1;
                if deadline.passed() {
                    break 'steps;
                }
                // Rows that joined in the last round go to the QP.
                handed.resize(set.rows.len(), true);
                let origins = &set.origins;
                let scale = |i: usize| scale_of[row_kind(origins[i])];
                let Some(zc) = step_point(&set.rows, &white, scale, &mut handed, limits, stats) else {
                    break 'steps;
                };
                let mut scratch = SplitResult::empty(np, nq, SplitStatus::MaxRounds);
                let end = set.check_and_grow(&zc, qs, &mut scratch);
                match end {
                    // A Gauss-Newton step can overshoot (the model is linear in
                    // `z` only to first order): between `z` and a verified
                    // candidate every point is verified too but for `Q`'s
                    // certificate, so the damped points are tried.
                    RoundEnd::Verified(c) if *gauss_newton && !(c.l2 < r.l2) => {
                        found = damped(set, z, &zc, qs, r.l2);
                        break;
                    }
                    RoundEnd::Verified(c) => {
                        found = Some((zc, c, scratch.positivity, scratch.nonnegativity));
                        break;
                    }
                    RoundEnd::Witnessed => {
                        // Every sample fits but `Q` dips between the pole rows.
                        // The fits of the split form a convex set that holds
                        // `z`, so a damped step towards the candidate keeps the
                        // samples inside; the first one that is verified and
                        // better ends the step.
                        if let Some(d) = damped(set, z, &zc, qs, r.l2) {
                            found = Some(d);
                            break;
                        }
                        witnessed += 1;
                        if witnessed >= L2_WITNESS_ROUNDS {
                            break;
                        }
                    }
                    RoundEnd::Grown => {}
                    // The point missed its own rows: solve again, refined.
                    RoundEnd::Stop(SplitStatus::Inaccurate) if !limits.refine => limits.refine = true,
                    RoundEnd::Stop(_) => break 'steps,
                }
            }
            let better = found.filter(|(_, c, _, _)| c.eval_condition <= MAX_EVAL_CONDITION && c.l2 < r.l2);
            let gained = match better {
                Some((zc, c, positivity, nonnegativity)) => {
                    let gain = (r.l2 - c.l2) / r.l2;
                    r.positivity = positivity;
                    r.nonnegativity = nonnegativity;
                    accept(r, c, &zc, np);
                    *z = zc;
                    !(gain < L2_MIN_GAIN)
                }
                None => false,
            };
            // A step that found nothing better, or gained too little, ends
            // the SK steps: then the GN steps, if this call runs both.
            if !gained {
                if *gauss_newton || steps_run != L2Steps::Both {
                    break;
                }
                *gauss_newton = true;
                *first_margin = None;
                *steps = (*steps).max(L2_STEPS);
            }
        }
        rounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratbrdf_eval::basis::multi_indices;
    use ratbrdf_eval::{Basis, Parametrization, Prefactor};

    fn prepared() -> Prepared {
        line_prepared(vec![1.0; 20], 0.5)
    }

    /// 20 samples along the second axis near u = 1 (where B_1 = u ~ 1) with
    /// values `y` and segments `y -+ half`; monomial terms up to degree 3
    /// in that axis.
    fn line_prepared(y: Vec<f64>, half: f64) -> Prepared {
        line_prepared_on(y, half, &line_settings(3))
    }

    /// The settings of [`line_prepared`] with a `verify_grid^3` fine grid.
    fn line_settings(verify_grid: usize) -> QpSettings {
        QpSettings { pole_grid: 3, verify_grid, ..QpSettings::default() }
    }

    /// [`line_prepared`] with the grids of `qs`.
    fn line_prepared_on(y: Vec<f64>, half: f64, qs: &QpSettings) -> Prepared {
        let x: Vec<f64> = (0..20).flat_map(|i| [0.5, 0.9 + 0.005 * i as f64, 0.0]).collect();
        let lo: Vec<f64> = y.iter().map(|v| v - half).collect();
        let hi: Vec<f64> = y.iter().map(|v| v + half).collect();
        let idx = multi_indices(3, &[0, 4, 0], false, 3).unwrap();
        Prepared::new(Parametrization::Native, Basis::Monomial, Prefactor::None, x, y, lo, hi, vec![0, 4, 0], idx, qs)
    }

    /// A batch takes the worst quarter as it is, then one side per cell
    /// before any cell's second.
    #[test]
    fn batch_order_keeps_the_worst_then_spreads_by_cell() {
        // 1-D, cells of width 0.25 on [-1, 1]: samples 0-4 in the first
        // cell, 5 and 6 in the last.
        let u = [-0.99, -0.98, -0.97, -0.96, -0.95, 0.95, 0.96];
        let viol = |v: &[(f64, usize)]| v.iter().map(|&(x, i)| (x, i, true)).collect::<Vec<_>>();
        let mut v = viol(&[(1.0, 5), (9.0, 0), (8.0, 1), (7.0, 2), (6.0, 3), (0.5, 6), (5.0, 4)]);
        batch_order(&u, 1, &mut v, 4);
        let order: Vec<usize> = v.iter().map(|x| x.1).collect();
        // The worst one (4 / WORST_SHARE = 1) first; then rank 1 of each
        // cell (1, then 5), rank 2 (2, then 6), and the rest of cell 0.
        assert_eq!(order, vec![0, 1, 5, 2, 6, 3, 4]);
        // Ties in violation: by sample, then side.
        let mut t = vec![(1.0, 3, true), (1.0, 3, false), (1.0, 1, true)];
        batch_order(&[-0.9, -0.9, -0.9, -0.9], 1, &mut t, 100);
        assert_eq!(t, vec![(1.0, 1, true), (1.0, 3, false), (1.0, 3, true)]);
    }

    /// A grid batch takes the lowest `POLE_BATCH / WORST_SHARE` points as
    /// they are, then the lowest point of each cell of the box, cells in
    /// the order of their lowest points, before any cell's second.
    #[test]
    fn grid_batch_keeps_the_lowest_then_spreads_by_cell() {
        // A 20^3 verification grid: 8,000 points in 8^3 cells.
        let qs = line_settings(20);
        let p = line_prepared_on(vec![1.0; 20], 0.5, &qs);
        let mut set = ActiveSet::seed(&p, 2, 2, &qs, vec![]);
        let n = p.fine_len();
        assert_eq!(n, 8000);
        // Every point fails, with values in a scrambled order (7919 is
        // prime, so g -> 7919 g mod n is a permutation), some tied.
        let value = |g: usize| -((((g * 7919) % n) / 2) as f64);
        let viol: Vec<(f64, usize)> = (0..n).map(|g| (value(g), g)).collect();
        assert_eq!(set.add_grid(viol, Origin::Fine), POLE_BATCH);
        let taken: std::collections::BTreeSet<usize> = (0..n).filter(|&g| set.fine[g].active).collect();
        // Expected, from the rule: by (value, index), the first share,
        // then each cell's lowest remaining point, cells by that point.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| value(a).total_cmp(&value(b)).then(a.cmp(&b)));
        let keep = POLE_BATCH / WORST_SHARE;
        let mut expected: std::collections::BTreeSet<usize> = order[..keep].iter().copied().collect();
        let mut cells_seen = std::collections::BTreeSet::new();
        for &g in &order[keep..] {
            if expected.len() == POLE_BATCH {
                break;
            }
            if cells_seen.insert(spread_cell(&p.pole_fine_u, p.dim, g)) {
                expected.insert(g);
            }
        }
        assert_eq!(taken, expected);
        // By value alone the batch would be the first POLE_BATCH of `order`.
        let by_value: std::collections::BTreeSet<usize> = order[..POLE_BATCH].iter().copied().collect();
        assert_ne!(taken, by_value);
    }

    #[test]
    fn condition_of_a_benign_point_is_small() {
        let p = prepared();
        // P = 1, Q = 1.
        let c = check_point(&p, &[1.0, 0.0, 1.0], 2, &[], &RowNorms::new(2, 1));
        assert!(c.violations.is_empty());
        assert!(c.eval_condition <= 2.0 + 1e-12, "{}", c.eval_condition);
    }

    /// The Gauss-Newton step's whitened objective `1/2 |w|^2 - g . w` is
    /// `1/2 |J z - (y - f_0)|^2` up to a constant on the normalised points.
    #[test]
    fn gauss_newton_whitening_is_the_linearised_l2() {
        let p = line_prepared((0..20).map(|i| 1.0 + 0.3 * (i as f64 / 7.0).sin()).collect(), 0.5);
        let (np, nq) = (2, 2);
        let raw = [1.0, 0.1, 1.0, 0.05];
        let s0 = Whitening::gauss_newton(&p, &raw, np, nq, &[]).unwrap().scale(&raw);
        let z0: Vec<f64> = raw.iter().map(|v| v / s0).collect();
        let white = Whitening::gauss_newton(&p, &z0, np, nq, &[]).unwrap();
        assert!((white.scale(&z0) - 1.0).abs() < 1e-12);
        let g = white.target().expect("a Gauss-Newton target");
        // The true linearised objective, from its definition.
        let lin = |z: &[f64]| -> f64 {
            (0..p.len())
                .map(|i| {
                    let (p0, q0) = p.parts(i, &z0[..np], &z0[np..]);
                    let f0 = p.c[i] * p0 / q0;
                    let jz: f64 = (0..np).map(|k| p.c[i] * p.p_row(i)[k] / q0 * z[k]).sum::<f64>()
                        - (0..nq).map(|k| f0 * p.q_row(i)[k] / q0 * z[np + k]).sum::<f64>();
                    0.5 * (jz - (p.y[i] - f0)).powi(2)
                })
                .sum()
        };
        // J z0 = 0: at z0 the linearised residual is y - f0 itself.
        let at_z0: f64 = (0..p.len())
            .map(|i| {
                let (p0, q0) = p.parts(i, &z0[..np], &z0[np..]);
                0.5 * (p.y[i] - p.c[i] * p0 / q0).powi(2)
            })
            .sum();
        assert!((lin(&z0) - at_z0).abs() <= 1e-12 * at_z0.max(1e-300), "{} {at_z0}", lin(&z0));
        let whitened = |w: &[f64]| -> (f64, Vec<f64>) {
            let z = white.point(w).unwrap();
            let s = white.scale(&z);
            let wn: Vec<f64> = w.iter().map(|v| v / s).collect();
            let zn: Vec<f64> = z.iter().map(|v| v / s).collect();
            (0.5 * wn.iter().map(|v| v * v).sum::<f64>() - wn.iter().zip(g).map(|(a, b)| a * b).sum::<f64>(), zn)
        };
        let (o1, z1) = whitened(&[0.3, -0.2, 1.5, 0.7]);
        let (o2, z2) = whitened(&[-0.1, 0.4, 0.9, -0.3]);
        let (t1, t2) = (lin(&z1), lin(&z2));
        assert!(((o1 - o2) - (t1 - t2)).abs() <= 1e-6 * (t1.abs() + t2.abs()), "{o1} {o2} {t1} {t2}");
    }

    /// An L2 step's point from a subset of the rows is the point from all
    /// of them: the rows the subset's optimum misses join until it misses
    /// none, and the strictly convex QP then has the same optimum.
    #[test]
    fn a_step_point_from_a_subset_of_rows_is_the_point_from_all() {
        // A rational function plus alternating noise just inside the band:
        // the least-squares fit misses some segments, a band fit exists.
        let y: Vec<f64> = (0..20)
            .map(|i| {
                let t = i as f64 / 19.0;
                (1.0 + 2.0 * t) / (1.0 + 0.5 * t) + if i % 2 == 0 { 0.009 } else { -0.009 }
            })
            .collect();
        let p = line_prepared(y, 0.01);
        let qs = line_settings(3);
        let (np, nq) = (3, 2);
        let set = ActiveSet::seed(&p, np, nq, &qs, vec![]);
        let z0 = [1.0, 0.0, 0.0, 1.0, 0.0];
        let white = Whitening::new(&p, &z0, np, nq, &[]).unwrap();
        let scale = |_: usize| 1e-3;
        let m = set.rows.len();
        let mut limits = Limits { max_iter: 200, time_limit: 0.0, refine: false, precision: Precision::Full };
        let mut stats = qp::Stats::default();
        let mut all = vec![true; m];
        let full = step_point(&set.rows, &white, scale, &mut all, &mut limits, &mut stats).expect("feasible rows");
        let mut handed = vec![false; m];
        handed[0] = true;
        let part = step_point(&set.rows, &white, scale, &mut handed, &mut limits, &mut stats).expect("feasible rows");
        let joined = handed.iter().filter(|h| **h).count();
        assert!(joined > 1 && joined < m, "{joined} of {m} rows handed");
        let top = full.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let gap = full.iter().zip(&part).fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
        // Interior-point optima agree to about the square root of the gap
        // tolerance along a face.
        assert!(gap <= 1e-3 * top, "{full:?} {part:?}");
        for i in 0..m {
            assert!(set.rows.value(i, &part) >= scale(i) * set.rows.margin[i] * (1.0 - 1e-6), "row {i} missed");
        }
    }

    #[test]
    fn cancelling_coefficients_are_ill_conditioned() {
        let p = prepared();
        // P = 1e12 (1 - u) + u ~ 1 near u = 1: huge terms cancelling.
        let a = [1e12, -1e12 + 1.0];
        let (z, np) = ([a[0], a[1], 1.0], 2);
        let cond = (0..p.len())
            .map(|i| condition_at(&p, i, &z[..np], &z[np..], p.parts(i, &z[..np], &z[np..])))
            .fold(0.0, f64::max);
        assert!(cond > MAX_EVAL_CONDITION, "{cond}");
        // check_point computes it only for a point with every sample inside.
        let c = check_point(&p, &z, np, &[], &RowNorms::new(np, z.len() - np));
        assert!(!c.violations.is_empty() && c.eval_condition == 0.0);
    }
}
