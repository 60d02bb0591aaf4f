//! The band's weighted-L1 points over a term dictionary, for the term
//! selection of `--terms sparse` ([`crate::fit::sparse`], `docs/method.md`
//! section 7b): [`reweighted_l1`] solves `min sum_k w_k |z_k|` over the
//! split's rows on a growing active set, once per weight vector, keeping
//! the active set from one weighting to the next.

use super::active_set::{ActiveSet, PRUNE_SLACK};
use super::check::check_point;
use super::outcome::Deadline;
use crate::fit::prepared::Prepared;
use crate::fit::qp::{self, Limits, Outcome, Precision};
use crate::fit::settings::QpSettings;

/// How a reweighted-L1 path ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum L1End {
    /// Every weighting gave a point inside every segment and over the grid.
    Settled,
    /// The band over the whole dictionary is infeasible (a certificate of
    /// the max-margin LP on active rows): no subset of it fits either.
    Infeasible,
    /// A solve failed, the rows stopped growing, or the deadline passed:
    /// the points so far (maybe none) are what there is.
    Stopped,
}

/// The points of a reweighted-L1 path ([`reweighted_l1`]).
#[derive(Clone, Debug)]
pub(crate) struct L1Path {
    /// One point per weighting that settled, in order.
    pub points: Vec<Vec<f64>>,
    /// Of those, the points that met every sample but not every grid row:
    /// the weighting's LP lost its margin, to the solver's accuracy, before
    /// the grid rows were all in.
    pub approximate: usize,
    pub end: L1End,
    /// Solves (LPs) over the path.
    pub solves: usize,
    /// Active rows at the end.
    pub rows: usize,
}

/// Solves the weighted-L1 problem of the split `(np, nq)` of `prep` (all
/// of its terms, the dictionary) for `weightings` weight vectors in turn:
/// `weight(previous point)` gives each one's weights (`None` before the
/// first). Each weighting runs the active-set loop of the exact fit
/// (round 0's spread samples and the coarse pole grid, then the worst
/// violated sample sides and fine-grid points) until its point meets every
/// sample and grid row; the next weighting starts from the rows so far. No
/// certificate is run: the points only rank terms, and every fit built on
/// the ranking is the exact, verified one.
pub(crate) fn reweighted_l1(
    prep: &Prepared,
    (np, nq): (usize, usize),
    qs: &QpSettings,
    deadline: Deadline,
    weightings: usize,
    mut weight: impl FnMut(Option<&[f64]>) -> Vec<f64>,
) -> L1Path {
    // The LP here is its own (not lifted): plain rows.
    let plain = QpSettings { lifted_rows: false, ..qs.clone() };
    let mut set = ActiveSet::seed(prep, np, nq, &plain, vec![]);
    let mut stats = qp::Stats::default();
    let limits =
        Limits { max_iter: qs.max_iter, time_limit: qs.qp_time_limit, refine: true, precision: Precision::Full };
    // The ball problem's margin is scaled to about 1 (`qp::l1_margin`), so
    // the screening tolerance of a margin-1 round suits it: its points only
    // rank terms, and each is checked against every sample anyway.
    let screened = Limits { precision: Precision::screen(1.0), ..limits };
    let mut path = L1Path { points: vec![], approximate: 0, end: L1End::Settled, solves: 0, rows: 0 };
    // The rows' margin at the last point: the ball problem's scale.
    let mut margin = match qp::decide(&set.rows, limits, &mut stats) {
        Outcome::Point(_, Some(t)) => t,
        Outcome::Infeasible { .. } => {
            path.end = L1End::Infeasible;
            return path;
        }
        _ => 1.0,
    };
    'weightings: for _ in 0..weightings {
        let w = weight(path.points.last().map(|z| z.as_slice()));
        // The sample rows far from binding at the last point go (each at
        // most once, as in the exact fit): the next weighting's LPs are on
        // the rows that shape the optimum, and rows it misses come back.
        if let Some(z) = path.points.last() {
            set.prune(z, PRUNE_SLACK);
        }
        // This weighting's last point inside every segment.
        let mut last_inside: Option<Vec<f64>> = None;
        for _ in 0..qs.max_rounds {
            if deadline.passed() {
                path.end = L1End::Stopped;
                break 'weightings;
            }
            // A screened solve that fails is solved again at full precision
            // (a reweighted ball, of weights 100 times apart, stalled at
            // the screening tolerance on the yellow dense file).
            let got = qp::l1_margin(&set.rows, &w, margin, screened, &mut stats)
                .or_else(|| qp::l1_margin(&set.rows, &w, margin, limits, &mut stats));
            let z = match got {
                Some((t, z)) if t > qp::MIN_FEASIBLE_MARGIN => {
                    margin = t;
                    z
                }
                // No margin over the ball (to the solver's accuracy): the
                // max-margin LP says whether the rows are infeasible (a
                // certificate); if not, this weighting ends with its last
                // point that met every sample, if any.
                _ => {
                    match qp::decide(&set.rows, limits, &mut stats) {
                        Outcome::Infeasible { .. } => path.end = L1End::Infeasible,
                        _ => match last_inside.take() {
                            Some(z) => {
                                path.points.push(z);
                                path.approximate += 1;
                                continue 'weightings;
                            }
                            None => path.end = L1End::Stopped,
                        },
                    }
                    break 'weightings;
                }
            };
            let c = check_point(prep, &z, np, &set.skip, &set.norms);
            if c.violations.is_empty() && c.grid_violations.is_empty() && c.num_violations.is_empty() {
                path.points.push(z);
                continue 'weightings;
            }
            if c.violations.is_empty() {
                last_inside = Some(z.clone());
            }
            if set.grow(c.violations, c.grid_violations, c.num_violations, qs.batch) == 0 {
                // Every row it misses is active: the point misses its own
                // rows, to the solver's accuracy on a thin band. Close
                // enough to rank terms by; the fits built on the ranking
                // are exact.
                path.points.push(z);
                path.approximate += 1;
                continue 'weightings;
            }
        }
        path.end = L1End::Stopped;
        break;
    }
    path.solves = stats.solves;
    path.rows = set.rows.len();
    path
}
