//! The most accurate fit of one split ([`best_l2`]): the least-squares fit
//! of `c P / Q` to the samples, with `Q > 0` and (with positive segments)
//! `P >= 0` on the whole box, inside the segments where the tolerance is a
//! finite cap, found from the classical start `Q = 1` (`docs/method.md`
//! section 5b).
//!
//! The decision loop and the band polish ([`super::polish_l2`]) start from
//! the split's max-margin point and keep a share of its margins, which is
//! what a tight band wants; with a loose band or none that start is far
//! from the data and the kept margins hold the fit away from it. Here the
//! start is `P = 0, Q = 1`, where a Sanathanan-Koerner step is the linear
//! least-squares fit of `c P - y Q` (Levy's), and each step's rows keep a
//! share ([`FREE_MARGIN_FRACTION`]) of the *last* fit's margins only, so
//! that `Q` may come as close to 0 as the certificate allows. Band rows
//! (a sample side of a finite cap) join only where a step's point leaves
//! its segment, as in every active-set loop here. Sanathanan-Koerner steps
//! run until the L2 error stops changing, then Gauss-Newton steps on the
//! true residual from the best fit, each damped if it overshoots. Every
//! point counts only once checked like any fit (every sample, the fine
//! grid, the certificates of `Q > 0` and `P >= 0`, the evaluation
//! condition).

use super::active_set::{ActiveSet, Origin, RoundEnd};
use super::check::{check_point, Check, RowNorms};
use super::exact::accept;
use super::outcome::{Deadline, SplitResult, SplitStatus};
use super::polish::{damped, step_point};
use crate::fit::l2::Whitening;
use crate::fit::poles::Positivity;
use crate::fit::prepared::Prepared;
use crate::fit::qp::{self, Limits, Precision};
use crate::fit::settings::QpSettings;
use crate::fit::tolerances::MAX_EVAL_CONDITION;
use std::time::Instant;

/// Sanathanan-Koerner steps of [`best_l2`] at most. From `Q = 1` the L2
/// error settles within 10-20 steps on the shared files (docs/benchmarks.md,
/// "best L2 of a size").
const FREE_SK_STEPS: usize = 24;

/// SK steps in a row without a better fit after which the GN steps start
/// from the best one. SK iterates need not improve the L2 error (they
/// minimise it weighted by the last denominator): on the gray tape's split
/// 8/27 of `N = 35` without a tolerance they fell from 3.46 to 0.58 in five
/// steps, then wandered between 0.66 and 5.6 for twenty.
const FREE_SK_PATIENCE: usize = 2;

/// Sanathanan-Koerner steps of the probe that ranks the splits of a size
/// ([`probe_l2`]).
const FREE_PROBE_STEPS: usize = 6;

/// Gauss-Newton steps of [`best_l2`] at most, after the SK steps.
const FREE_GN_STEPS: usize = 16;

/// A step whose L2 error changes by less than this (relative) ends the SK
/// steps, and one that gains less ends the GN steps: 1e-4 is below any
/// difference a user reads in an L2 figure (four digits), above the
/// solver's noise (about 1e-8 relative).
const FREE_MIN_GAIN: f64 = 1e-4;

/// Share of the last fit's smallest margin ratio (per kind of row) that a
/// step's rows keep. Below 1 so that the fit can move towards the data;
/// a tenth lets the smallest margin fall by at most a factor of 10 per step,
/// so `Q` approaches a near pole over several verified steps rather than
/// jumping past what the certificate can prove.
const FREE_MARGIN_FRACTION: f64 = 0.1;

/// Smallest margin ratio a step's rows keep where the last fit has none to
/// share (the start `P = 0` meets `P >= 0` with no room; a band row joins
/// only where the last point was outside it): small enough not to hold the
/// fit away from the data, large enough that the solver's tolerance (about
/// 1e-8 relative) leaves the rows met.
const FREE_MARGIN_FLOOR: f64 = 1e-6;

/// Rounds (solve, check, add rows) within one step at most, as in the band
/// polish.
const FREE_ROUNDS: usize = 20;

/// The kind of row whose margins a step scales apart: sample sides (band
/// rows), `Q`'s pole rows, `P`'s rows.
fn kind(o: Origin) -> usize {
    match o {
        Origin::Sample { .. } => 0,
        Origin::Coarse(_) | Origin::Fine(_) | Origin::Witness(_) => 1,
        Origin::NumFine(_) | Origin::NumWitness(_) => 2,
    }
}

/// The margin scale of the rows of `kind` whose smallest ratio at the last
/// fit is `s0`: [`FREE_MARGIN_FRACTION`] of it when the last fit meets the
/// rows, for band rows however thin (the last fit stays a feasible point
/// of the step), for pole and sign rows not below [`FREE_MARGIN_FLOOR`];
/// the floor where the last fit does not meet the rows or the kind has no
/// rows yet (`s0` infinite: rows of it join during the step).
fn margin_scale(kind: usize, s0: f64) -> f64 {
    match (s0 > 0.0 && s0.is_finite(), kind) {
        // A band row: however thin the band's fits, the last one stays feasible.
        (true, 0) => FREE_MARGIN_FRACTION * s0,
        // A pole or sign row: where the fit binds, the margin would fall
        // tenfold in every step; it stops at the floor.
        (true, _) => (FREE_MARGIN_FRACTION * s0).max(FREE_MARGIN_FLOOR),
        (false, _) => FREE_MARGIN_FLOOR,
    }
}

/// A verified point of [`best_l2`]: the point, its check and the
/// certificates of `Q > 0` and `P >= 0`.
type Verified = (Vec<f64>, Check, Option<Positivity>, Option<Positivity>);

/// The best-L2 fit of split `(np, nq)` of `prep`; see the module docs.
/// With `free`, the same channel without a tolerance (`prep` then has a
/// finite cap): the fit without the cap first, which is the answer when
/// every sample is inside its capped segment, so that every cap above that
/// fit's error gives the same model; else the fit with the cap, started
/// from the uncapped one (its band rows join where the start leaves its
/// segments), and, where that is not better than `band` (the split's band
/// fit, verified), from `band`; failing all, from `Q = 1`. The result is
/// [`SplitStatus::Feasible`] with the best verified point found, or the
/// status that ended the search when no point was verified: a step's
/// failure proves nothing, so it is never [`SplitStatus::Infeasible`].
///
/// `resume` is this split's probe ([`probe_l2`]): the first search from
/// `Q = 1` (of `free` when given, else of `prep`) goes on from it, and
/// the result counts only the solves after the probe's.
#[allow(clippy::too_many_arguments)]
pub(crate) fn best_l2<'a>(
    prep: &'a Prepared,
    free: Option<&'a Prepared>,
    band: Option<&SplitResult>,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    resume: Option<Steps<'a>>,
) -> SplitResult {
    // The search from `Q = 1` of `first`, or its probe's, carried on.
    let from_one = |first: &'a Prepared, resume: Option<Steps<'a>>| {
        let st = match resume {
            Some(mut st) => {
                st.reset_counts();
                Some(st)
            }
            None => Steps::new(first, np, nq, qs, None),
        };
        full_search(st, np, nq, qs, deadline)
    };
    let Some(free) = free else { return from_one(prep, resume) };
    let start = Instant::now();
    let uncapped = from_one(free, resume);
    // The solver counts of every run, added up at the end.
    let mut spent = vec![(uncapped.qps, uncapped.iterations, uncapped.rounds)];
    let mut out = SplitResult::empty(np, nq, SplitStatus::Unproven);
    if let (Some((a, b)), SplitStatus::Feasible) = (&uncapped.coeffs, uncapped.status) {
        let z: Vec<f64> = a.iter().chain(b).copied().collect();
        let c = check_point(prep, &z, np, &[], &RowNorms::new(np, nq));
        if c.violations.is_empty() {
            // Inside the cap: the uncapped fit, with the cap's errors and margin.
            out = uncapped.clone();
            accept(&mut out, c, &z, np);
        } else {
            out = run(prep, np, nq, qs, deadline, Some(&uncapped));
            spent.push((out.qps, out.iterations, out.rounds));
        }
    }
    // A thin split (its band fit's margin below what a band row joining
    // from outside keeps, FREE_MARGIN_FLOOR) has no step from outside its
    // band: from the band's own verified fit, whose margins the steps share.
    if let Some(b) = band.filter(|b| b.status == SplitStatus::Feasible && !(out.l2 <= b.l2)) {
        let r = run(prep, np, nq, qs, deadline, Some(b));
        spent.push((r.qps, r.iterations, r.rounds));
        if r.status == SplitStatus::Feasible && !(out.l2 <= r.l2) {
            out = r;
        }
    }
    if out.status != SplitStatus::Feasible {
        out = run(prep, np, nq, qs, deadline, None);
        spent.push((out.qps, out.iterations, out.rounds));
    }
    out.qps = spent.iter().map(|s| s.0).sum();
    out.iterations = spent.iter().map(|s| s.1).sum();
    out.rounds = spent.iter().map(|s| s.2).sum();
    out.seconds = start.elapsed().as_secs_f64();
    out
}

/// One best-L2 search of split `(np, nq)` of `prep`: from `start`'s
/// verified fit and rows, or from `P = 0, Q = 1`.
fn run(
    prep: &Prepared,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    start_from: Option<&SplitResult>,
) -> SplitResult {
    full_search(Steps::new(prep, np, nq, qs, start_from), np, nq, qs, deadline)
}

/// `st` carried to the full budget of [`FREE_SK_STEPS`] SK and
/// [`FREE_GN_STEPS`] GN steps, and its result; no start (`None`): no fit.
fn full_search(st: Option<Steps>, np: usize, nq: usize, qs: &QpSettings, deadline: Deadline) -> SplitResult {
    search_to(st, np, nq, qs, deadline, FREE_SK_STEPS, FREE_GN_STEPS).0
}

/// `st` carried to `sk_steps` SK and `gn_steps` GN steps in all: its
/// result and the state, to go on from; no start (`None`): no fit.
fn search_to<'a>(
    st: Option<Steps<'a>>,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
    sk_steps: usize,
    gn_steps: usize,
) -> (SplitResult, Option<Steps<'a>>) {
    match st {
        Some(mut st) => {
            st.advance(qs, deadline, sk_steps, gn_steps);
            (st.result(), Some(st))
        }
        None => (SplitResult::empty(np, nq, SplitStatus::Unproven), None),
    }
}

/// The probe of split `(np, nq)` that ranks the splits of a size before
/// the full search of the best ones ([`best_l2`]): [`FREE_PROBE_STEPS`]
/// Sanathanan-Koerner steps from `Q = 1` (of `free`, the channel without
/// a tolerance, when given), no Gauss-Newton step. With the result comes
/// the search's state after those steps: the split's full search, which
/// takes the same first steps from the same start, goes on from it
/// ([`best_l2`]'s `resume`) instead of taking them again.
pub(crate) fn probe_l2<'a>(
    prep: &'a Prepared,
    free: Option<&'a Prepared>,
    np: usize,
    nq: usize,
    qs: &QpSettings,
    deadline: Deadline,
) -> (SplitResult, Option<Steps<'a>>) {
    search_to(Steps::new(free.unwrap_or(prep), np, nq, qs, None), np, nq, qs, deadline, FREE_PROBE_STEPS, 0)
}

/// A best-L2 search between its steps: the working set, the point the
/// next step starts from, the best verified fit so far and where the SK
/// and GN steps stand. [`Steps::advance`] takes steps up to a budget; a
/// later call with a larger budget takes exactly the steps one call with
/// that budget would have taken after these (the steps depend only on
/// this state), which is how a probe's search is resumed.
pub(crate) struct Steps<'a> {
    np: usize,
    nq: usize,
    set: ActiveSet<'a>,
    stats: qp::Stats,
    limits: Limits,
    /// The point the next step starts from.
    z: Vec<f64>,
    best: Option<Verified>,
    gauss_newton: bool,
    last_l2: f64,
    /// SK steps in a row that did not improve on the best fit.
    worse: usize,
    rounds: usize,
    /// The status that ended the search, reported when no point was verified.
    ended: SplitStatus,
    /// Steps taken (or skipped by a `continue`), the next step's number.
    step: usize,
    /// The search ended before its budget (no gain, no start, a failure).
    done: bool,
    seconds: f64,
}

impl<'a> Steps<'a> {
    /// The search's start: `start`'s fit and rows, or `P = 0, Q = 1`;
    /// `None` when `Q` has no constant term (the term families always have
    /// one).
    fn new(
        prep: &'a Prepared,
        np: usize,
        nq: usize,
        qs: &QpSettings,
        start_from: Option<&SplitResult>,
    ) -> Option<Self> {
        let k0 = prep.q_indices[..nq].iter().position(|k| k.iter().all(|&d| d == 0))?;
        let mut set = ActiveSet::grid_only(prep, np, nq, qs);
        set.deepen_witnesses = true;
        if let Some(w) = start_from {
            set.add_warm(&w.warm);
        }
        // P = 0, Q = 1: the constant term of every basis here is 1.
        let mut z = vec![0.0; np + nq];
        z[np + k0] = 1.0;
        if let Some((a, b)) = start_from.and_then(|r| r.coeffs.as_ref()) {
            z = a.iter().chain(b).copied().collect();
        }
        Some(Steps {
            np,
            nq,
            set,
            stats: qp::Stats::default(),
            limits: Limits {
                max_iter: qs.max_iter,
                time_limit: qs.qp_time_limit,
                refine: false,
                precision: Precision::Full,
            },
            z,
            best: None,
            gauss_newton: false,
            last_l2: f64::INFINITY,
            worse: 0,
            rounds: 0,
            ended: SplitStatus::Unproven,
            step: 0,
            done: false,
            seconds: 0.0,
        })
    }

    /// Zeroes the solver counts, rounds and time, so that a resumed search
    /// reports only what it adds to its probe's.
    fn reset_counts(&mut self) {
        self.stats = qp::Stats::default();
        self.rounds = 0;
        self.seconds = 0.0;
    }

    /// Steps until the search ends or `sk_steps + gn_steps` steps are
    /// taken in all.
    fn advance(&mut self, qs: &QpSettings, deadline: Deadline, sk_steps: usize, gn_steps: usize) {
        let start = Instant::now();
        self.steps(qs, deadline, sk_steps, gn_steps);
        self.seconds += start.elapsed().as_secs_f64();
    }

    fn steps(&mut self, qs: &QpSettings, deadline: Deadline, sk_steps: usize, gn_steps: usize) {
        let (np, nq) = (self.np, self.nq);
        'steps: while !self.done && self.step < sk_steps + gn_steps {
            let step = self.step;
            self.step += 1;
            if deadline.passed() {
                self.ended = SplitStatus::TimeLimit;
                self.done = true;
                break;
            }
            if !self.gauss_newton && step >= sk_steps {
                self.gauss_newton = true;
            }
            let gauss_newton = self.gauss_newton;
            if gauss_newton {
                // Gauss-Newton steps go on from the best verified fit.
                match &self.best {
                    Some((zb, ..)) => self.z.clone_from(zb),
                    None => {
                        self.done = true;
                        break;
                    }
                }
            }
            let z = &mut self.z;
            let white = if gauss_newton {
                Whitening::gauss_newton(self.set.prep, z, np, nq, &[])
            } else {
                Whitening::new(self.set.prep, z, np, nq, &[])
            };
            let Some(white) = white else {
                self.done = true;
                break;
            };
            let scale = white.scale(z);
            if !(scale > 0.0) {
                self.done = true;
                break;
            }
            z.iter_mut().for_each(|v| *v /= scale);
            let set = &mut self.set;
            let mut s0 = [f64::INFINITY; 3];
            for i in 0..set.rows.len() {
                let k = kind(set.origins[i]);
                s0[k] = s0[k].min(set.rows.margin_ratio(i, z));
            }
            let scale_of = [0, 1, 2].map(|k| margin_scale(k, s0[k]));
            let mut handed = vec![true; set.rows.len()];
            let mut found: Option<Verified> = None;
            for _ in 0..FREE_ROUNDS {
                self.rounds += 1;
                if deadline.passed() {
                    self.ended = SplitStatus::TimeLimit;
                    self.done = true;
                    break 'steps;
                }
                handed.resize(set.rows.len(), true);
                let origins = &set.origins;
                let Some(zc) = step_point(
                    &set.rows,
                    &white,
                    |i| scale_of[kind(origins[i])],
                    &mut handed,
                    &mut self.limits,
                    &mut self.stats,
                    true,
                ) else {
                    self.ended = SplitStatus::NumericalError;
                    break;
                };
                let mut scratch = SplitResult::empty(np, nq, SplitStatus::MaxRounds);
                match set.check_and_grow(&zc, qs, &mut scratch) {
                    RoundEnd::Verified(c) => {
                        found = Some((zc, c, scratch.positivity, scratch.nonnegativity));
                        break;
                    }
                    RoundEnd::Grown | RoundEnd::Witnessed => {}
                    // The point missed its own rows: solve again refined, then
                    // at the tightest tolerance (whitened rows of a stiff step
                    // can leave less room than Clarabel's default tolerance).
                    RoundEnd::Stop(SplitStatus::Inaccurate) if !self.limits.refine => self.limits.refine = true,
                    RoundEnd::Stop(SplitStatus::Inaccurate)
                        if !matches!(self.limits.precision, Precision::Tight(_)) =>
                    {
                        self.limits.precision = Precision::tight(0.0)
                    }
                    RoundEnd::Stop(s) => {
                        self.ended = s;
                        break;
                    }
                }
            }
            let best_l2 = self.best.as_ref().map_or(f64::INFINITY, |b| b.1.l2);
            // A Gauss-Newton step that overshoots is damped towards the best fit.
            if gauss_newton && found.as_ref().is_some_and(|f| !(f.1.l2 < best_l2)) {
                found = found.and_then(|(zc, ..)| damped(set, z, &zc, qs, best_l2));
            }
            let Some(point) = found.filter(|f| f.1.eval_condition <= MAX_EVAL_CONDITION) else {
                if gauss_newton || self.best.is_none() {
                    self.done = true;
                    break;
                }
                // The SK iterate could not be verified: Gauss-Newton from the best.
                self.gauss_newton = true;
                continue;
            };
            let l2 = point.1.l2;
            if gauss_newton {
                let gain = (best_l2 - l2) / best_l2;
                self.best = Some(point);
                if !(gain >= FREE_MIN_GAIN) {
                    self.done = true;
                    break;
                }
            } else {
                // SK iterates go on from the last point, better or not, until
                // they settle or stop improving on the best.
                z.clone_from(&point.0);
                if l2 < best_l2 {
                    self.best = Some(point);
                    self.worse = 0;
                } else {
                    self.worse += 1;
                }
                if (self.last_l2 - l2).abs() < FREE_MIN_GAIN * l2 || self.worse >= FREE_SK_PATIENCE {
                    self.gauss_newton = true;
                }
                self.last_l2 = l2;
            }
        }
    }

    /// The search's result so far: [`SplitStatus::Feasible`] with the best
    /// verified fit, or the status that ended it when none was verified.
    fn result(&self) -> SplitResult {
        let mut result = SplitResult::empty(self.np, self.nq, SplitStatus::Unproven);
        match &self.best {
            Some((zb, c, positivity, nonnegativity)) => {
                result.positivity = positivity.clone();
                result.nonnegativity = nonnegativity.clone();
                accept(&mut result, c.clone(), zb, self.np);
            }
            None => result.status = self.ended,
        }
        result.qps = self.stats.solves;
        result.iterations = self.stats.iterations;
        result.rounds = self.rounds;
        result.active_rows = self.set.rows.len();
        result.warm = self.set.warm_start();
        result.seconds = self.seconds;
        result
    }
}
