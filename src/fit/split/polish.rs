//! The L2 polish of a feasible split ([`polish_l2`], [`L2Polish`]):
//! Sanathanan-Koerner steps, then Gauss-Newton steps, each an active-set
//! loop of its own on the split's rows, a verified point with a smaller L2
//! error replacing the fit (`docs/method.md` section 5).

use super::active_set::{mask, ActiveSet, Origin, RoundEnd};
use super::check::{check_point, Check};
use super::exact::accept;
use super::outcome::{Deadline, SplitResult, SplitStatus};
use crate::fit::l2::{Whitening, L2_MARGIN_FRACTION};
use crate::fit::poles::{certify, Positivity};
use crate::fit::prepared::Prepared;
use crate::fit::qp::{self, Limits, Precision, Rows};
use crate::fit::settings::QpSettings;
use crate::fit::tolerances::MAX_EVAL_CONDITION;
use ratbrdf_eval::Poly;
use std::time::Instant;

/// Sanathanan-Koerner steps of [`polish_l2`] at most. Each re-weights by
/// the last verified denominator; the L2 error stopped moving after 2-3
/// steps on the shared data, and a step is not guaranteed to descend.
pub(super) const L2_STEPS: usize = 8;

/// Gauss-Newton steps of [`polish_l2`] at most, after the
/// Sanathanan-Koerner ones stop gaining. SK minimises the residual
/// `c P - y Q` weighted by the last denominator, which is not a descent
/// method for the L2 error of `c P / Q`; GN steps linearise `c P / Q`
/// itself.
pub(super) const GN_STEPS: usize = 8;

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
pub(super) const L2_ROUNDS: usize = 20;

/// Rounds of one step of [`polish_l2`] that end with every sample inside
/// but `Q` dipping, and no damped point verified, after which the step is
/// given up. On the yellow dense split 19/29 of N = 48 at dt 1.0 the last
/// Gauss-Newton step went through all [`L2_ROUNDS`] such rounds, adding 1-5
/// witnesses each, and never verified a point (5.4 s for the split, 2.9 s
/// with this cap, the same L2 0.1114); where a step succeeded, its first
/// such round did. All 47 splits of that size (2026-12-18): cap 1 42.6 s,
/// cap 3 45.1 s, the same best and median L2.
pub(super) const L2_WITNESS_ROUNDS: usize = 3;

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
pub(super) const L2_BIND_RATIO: f64 = 100.0;

/// A step whose verified L2 error improves by less than this (relative)
/// ends the iteration.
pub(super) const L2_MIN_GAIN: f64 = 1e-3;

/// Damping factors tried, largest first, when an L2 candidate fits every
/// sample but its `Q` dips: `z + alpha (candidate - z)`.
pub(super) const L2_DAMPING: [f64; 4] = [0.5, 0.25, 0.125, 0.0625];

/// A verified candidate of the L2 polish: the point, its check, and the
/// certificates of `Q > 0` and (with [`Prepared::nonneg`]) of `P >= 0`.
pub(super) type Candidate = (Vec<f64>, Check, Option<Positivity>, Option<Positivity>);

/// The first damped point between the verified fit `z` and the candidate
/// `zc` (both at the normalised scale) of the split of `set` that passes
/// every check (samples, fine grid, certificate, condition) with an L2
/// error below `l2`.
pub(super) fn damped(set: &ActiveSet, z: &[f64], zc: &[f64], qs: &QpSettings, l2: f64) -> Option<Candidate> {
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
pub(super) fn row_kind(o: Origin) -> usize {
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
pub(super) fn step_point(
    rows: &Rows,
    white: &Whitening,
    scale: impl Fn(usize) -> f64,
    handed: &mut [bool],
    limits: &mut Limits,
    stats: &mut qp::Stats,
    dual: bool,
) -> Option<Vec<f64>> {
    loop {
        let mut sub = rows.clone();
        sub.retain(handed);
        let index: Vec<usize> = (0..handed.len()).filter(|&i| handed[i]).collect();
        let white_rows = white.rows(&sub, |j| scale(index[j]))?;
        let mut w = qp::nearest_normalised(&white_rows, white.e_white(), white.target(), *limits, stats, dual);
        if w.is_none() && !limits.refine {
            limits.refine = true;
            w = qp::nearest_normalised(&white_rows, white.e_white(), white.target(), *limits, stats, dual);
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

/// The least-squares fit inside the band ([`Objective::L2`](crate::fit::Objective::L2), see the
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
                // Clarabel's points: the polish's steps pass the certificate
                // more often from inside the optimal face (`qp::nearest_normalised`).
                let Some(zc) = step_point(&set.rows, &white, scale, &mut handed, limits, stats, false) else {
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
