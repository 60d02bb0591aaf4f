//! The only place that talks to Clarabel. Nothing of Clarabel's leaves this
//! module: callers hand in constraint rows and get our own outcome types.
//!
//! # Problems solved
//! Constraint rows `r_i . z >= m_i` (already normalised to unit length by the
//! caller, so that `m_i` is a margin in a common scale) over `z in R^n`.
//!
//! 1. **Minimum norm** (the method's QP, Pacanowski et al. 2012):
//!    `min 1/2 |z|^2  s.t.  r_i . z >= m_i`.
//!    In Clarabel's form `A z + s = b, s >= 0` this is `A = -R`, `b = -m`.
//! 2. **Maximum margin**, which decides feasibility: `max t  s.t.  r_i . z >= t m_i,  -1 <= z_j <= 1,  t <= 1`.
//!    It is always feasible (`z = 0, t = 0`) and bounded, so it ends with an
//!    optimum rather than an infeasibility certificate, and `t* > 0` if and
//!    only if the rows are strictly feasible. This avoids trusting an
//!    interior-point infeasibility detection on badly scaled data, and it
//!    decides infeasible rows in about 30 iterations where the QP ran to its
//!    iteration limit.
//!
//! The active-set loop ([`super::split`]) uses (2) in every round
//! with [`super::settings::Objective::MaxMargin`]; with
//! [`super::settings::Objective::MinNorm`] (the default) it uses (2) in
//! round 0 and (1) in later rounds until (1) fails once, then (2).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use ratbrdf_eval::Basis;

/// Clarabel's infeasibility tolerances, tightened from the defaults (1e-8):
/// with the defaults Clarabel 0.11 reported `PrimalInfeasible` for QPs of the
/// shared data that were provably feasible (issue 2, measured by an earlier
/// prototype); 1e-12 removed those reports.
const TOL_INFEAS: f64 = 1e-12;

/// Margin `t*` of the max-margin problem above which the rows count as
/// feasible: with `|z|_inf <= 1` and unit rows, `t* = 1e-9` is still ~1e6
/// times double precision rounding of a row product, so the scaled point
/// `z / t*` is representable and is then checked sample by sample anyway.
/// Below it the LP's duals are checked as a Farkas certificate
/// ([`farkas_bound`]): the LP's `t*` itself is only as accurate as
/// Clarabel's tolerances (`t*` of -3e-7 was seen on feasible-looking
/// `AlmostSolved` ends), so it never certifies anything by itself.
pub(crate) const MIN_FEASIBLE_MARGIN: f64 = 1e-9;

/// Smallest Farkas bound ([`farkas_bound`]) accepted as a certificate: the
/// verdict then claims that no coefficient vector meets the rows with a
/// relative margin above `1 / bound`, at most 1e-4. Clarabel's LP ends
/// `AlmostSolved` on most infeasible row sets of the shared data (it stalls
/// at the degenerate corner `z = 0, t = 0`, where every row binds), and
/// its duals then give bounds of 1.4e4 to 1e10 (median 3.6e7, the
/// fixture's infeasible splits, measured 2026-12-17); fits of the same
/// files have LP margins of 7e-7 to 5e-4. Each verdict records its own
/// bound ([`super::split::SplitResult::proof_margin`]); below this one the
/// split is [`Stall::Unproven`].
pub(crate) const MIN_FARKAS_BOUND: f64 = 1e4;

/// Margin share of the hard (pole) rows of the elastic problem
/// ([`min_violation`]), at the scale where `Q` averages 1 on the coarse
/// grid: `Q(g) >= 1e-6 |B_q(g)|`, positivity with room for rounding, but no
/// more: a retro lobe's fit has `Q` down to 1e-3 of its mean at the peak,
/// and a larger floor would push the peak's samples out.
const ELASTIC_HARD: f64 = 1e-6;

/// Smallest `sigma` (how far outside its segment, in unit-row terms at the
/// elastic problem's scale) that marks a sample an outlier. The rows that
/// bind at an LP optimum end on their segment's boundary to within the
/// solver's tolerance (1e-8 relative to the point's size, coefficients of
/// up to about 100 at that scale): below 1e-6 a sample counts as inside,
/// and the exact fit that follows finds the margin it allows.
pub(crate) const ELASTIC_NOISE: f64 = 1e-6;

/// Bound on each coefficient in the elastic problem, at the scale where `Q`
/// averages 1: only there to keep the LP bounded along directions the rows
/// leave free (the optimum need not be unique); fits of the shared files
/// have coefficients below 1e3 at that scale.
const ELASTIC_BOX: f64 = 1e6;

/// Iteration cap of the minimum-norm QP. Feasible QPs of the shared data converge in 15-40
/// iterations on the sparse files; on the yellow dense retro half (the 47
/// splits of `N = 48` at dt 1.0, 2026-12-21) 94 of 129 ended `Solved` after
/// 31-60, so a lower cap would change results there, and 35 stopped at the
/// cap (`MaxIterations` or `AlmostSolved`, both failures here: the split
/// goes on with the max-margin LP). Infeasible ones never certify with [`TOL_INFEAS`] and ran to
/// the full 200-iteration limit (measured: 229 iterations, 0.44 s for one
/// infeasible 20/28 split on the sparse yellow retro half), while the
/// max-margin problem decides them in about 30.
const QP_ITER_CAP: u32 = 60;

/// Constraint rows `rows[i*n..(i+1)*n] . z >= margin[i]`.
#[derive(Clone, Debug, Default)]
pub(crate) struct Rows {
    pub n: usize,
    pub a: Vec<f64>,
    pub margin: Vec<f64>,
    /// How the columns factor along one coordinate ([`Lift`]); `None`: the
    /// rows go to Clarabel as they are.
    pub lift: Option<std::sync::Arc<Lift>>,
    /// Per row, the point's value in the coordinate the [`Lift`] groups by
    /// (NaN: unknown, the row stays dense). Empty when no row has one.
    pub key: Vec<f64>,
}

impl Rows {
    pub fn new(n: usize) -> Self {
        Rows { n, a: vec![], margin: vec![], lift: None, key: vec![] }
    }

    /// [`Rows::push_normalised`] for a row evaluated at a point whose
    /// lifting coordinate ([`Lift`]) is `key`.
    pub fn push_keyed(&mut self, r: &[f64], margin: f64, key: f64) -> bool {
        if self.lift.is_none() {
            return self.push_normalised(r, margin);
        }
        self.key.resize(self.len(), f64::NAN);
        let pushed = self.push_normalised(r, margin);
        if pushed {
            self.key.push(key);
        }
        pushed
    }

    pub fn len(&self) -> usize {
        self.margin.len()
    }

    /// Appends `r . z >= margin * |r|` as the unit row `r/|r| . z >= margin`.
    /// Rows of norm 0 are skipped (they constrain nothing): returns whether
    /// the row was appended.
    pub fn push_normalised(&mut self, r: &[f64], margin: f64) -> bool {
        let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0) || !norm.is_finite() {
            return false;
        }
        self.a.extend(r.iter().map(|v| v / norm));
        self.margin.push(margin);
        true
    }

    /// `row_i . z / margin_i`: 1 on a row that binds with its margin, more
    /// on one with room to spare.
    pub fn margin_ratio(&self, i: usize, z: &[f64]) -> f64 {
        self.value(i, z) / self.margin[i]
    }

    /// `row_i . z`: how far the point is inside the row's half-space
    /// (negative outside), in unit-row terms.
    pub fn value(&self, i: usize, z: &[f64]) -> f64 {
        let row = &self.a[i * self.n..(i + 1) * self.n];
        row.iter().zip(z).map(|(a, b)| a * b).sum::<f64>()
    }

    /// Keeps the rows `i` with `keep[i]`, in order.
    pub fn retain(&mut self, keep: &[bool]) {
        let n = self.n;
        let keyed = !self.key.is_empty();
        if keyed {
            self.key.resize(self.len(), f64::NAN);
        }
        let mut w = 0;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                if w != i {
                    self.a.copy_within(i * n..(i + 1) * n, w * n);
                    self.margin[w] = self.margin[i];
                    if keyed {
                        self.key[w] = self.key[i];
                    }
                }
                w += 1;
            }
        }
        self.a.truncate(w * n);
        self.margin.truncate(w);
        if keyed {
            self.key.truncate(w);
        }
    }

    /// The key of row `i` (NaN when it has none).
    fn key_of(&self, i: usize) -> f64 {
        self.key.get(i).copied().unwrap_or(f64::NAN)
    }
}

/// The rows' column structure along one coordinate `d` of the basis.
///
/// A term's value is a product `phi_a(u_d) G(rest)` of its degree `a` in
/// `d` and the other factors, so at points sharing `u_d = t` a row is
/// `sum_rho w_rho v_rho(t)` with `v_rho(t) = sum_{k in rho} phi_{a_k}(t) z_k`
/// over the columns `k` of each *pair* `rho` (same part, `P` or `Q`, and same
/// degrees outside `d`). Handing Clarabel the variables `v(t)` with these
/// equalities, instead of the dense rows, gives the same problem with rows
/// of about half the length: the KKT factorisation, whose cost grows with
/// the square of a row's length (one dense row per active row), was half of
/// every solve's time (`docs/method.md` section 5, lifted rows).
#[derive(Debug)]
pub(crate) struct Lift {
    /// Per column: its pair and its degree in the coordinate `d`.
    cols: Vec<(usize, usize)>,
    /// The columns of each pair.
    pairs: Vec<Vec<usize>>,
    basis: Basis,
    max_degree: usize,
}

/// Fewest coefficients (`np + nq`) at which a split's rows are lifted. The
/// saving grows with the square of a row's length, the cost (the extra
/// variables and equalities, the grouping) linearly: on the bundled default
/// job (sizes up to 14 on 2,644 samples) lifting took 1.04-1.06 s of CPU
/// against 0.94-0.99 s (2026-12-21), while from 48 coefficients on the
/// dense file it saves a third of the time (`docs/benchmarks.md`).
pub(crate) const LIFT_MIN_COLUMNS: usize = 24;

/// A group of rows at one value of the lifting coordinate is lifted when it
/// has at least this many rows per pair it uses: a lifted group adds one
/// variable and one equality per pair, which only a group of a few rows
/// per pair repays.
const LIFT_MIN_ROWS_PER_PAIR: usize = 2;

/// Largest difference allowed between a stored row entry and its lifted
/// product `w_rho phi_a(t)` (rows are unit vectors, so this is relative to
/// the row): a few rounding errors of the basis product. A row that misses
/// it (its point is not where its key says) stays dense.
const LIFT_TOL: f64 = 1e-13;

impl Lift {
    /// The structure of `np` numerator terms `p` and `nq` denominator terms
    /// `q` (columns `P` then `Q`) along coordinate `d`, or `None` when no
    /// pair has two columns (nothing to gain).
    pub fn new(p: &[Vec<u32>], q: &[Vec<u32>], d: usize, basis: Basis) -> Option<Lift> {
        let mut ids: std::collections::BTreeMap<(bool, Vec<u32>), usize> = Default::default();
        let mut cols = vec![];
        let mut pairs: Vec<Vec<usize>> = vec![];
        for (k, (part, idx)) in p.iter().map(|i| (false, i)).chain(q.iter().map(|i| (true, i))).enumerate() {
            let a = *idx.get(d)? as usize;
            let mut rest = idx.clone();
            rest[d] = 0;
            let next = ids.len();
            let id = *ids.entry((part, rest)).or_insert(next);
            if id == pairs.len() {
                pairs.push(vec![]);
            }
            pairs[id].push(k);
            cols.push((id, a));
        }
        let max_degree = cols.iter().map(|c| c.1).max()?;
        (pairs.len() < cols.len()).then_some(Lift { cols, pairs, basis, max_degree })
    }
}

/// The rows of a problem with lifted groups: the extra variables' count,
/// the equalities `v - Phi z = 0` as `(row, column, value)` triplets, and
/// each row's entries `(column, value)` (columns `0..n` are `z`, columns
/// `voff..` the extra variables).
struct Lifted {
    extra: usize,
    links: Vec<(usize, usize, f64)>,
    nlinks: usize,
    entries: Vec<Vec<(usize, f64)>>,
}

/// The constraint block of lifted rows, the twin of [`neg_rows`]: the
/// equalities `v - Phi z = 0` in rows `0..nlinks`, then `-w_i` (or the
/// dense `-r_i`) in row `nlinks + i`, in an `m x ncols` matrix with room
/// for `more` entries.
fn neg_lifted(l: &Lifted, m: usize, ncols: usize, more: usize) -> sprs::TriMat<f64> {
    let len = l.links.len() + l.entries.iter().map(Vec::len).sum::<usize>() + more;
    let mut tri = sprs::TriMat::with_capacity((m, ncols), len);
    for &(i, j, v) in &l.links {
        tri.add_triplet(i, j, v);
    }
    for (i, e) in l.entries.iter().enumerate() {
        for &(j, v) in e {
            tri.add_triplet(l.nlinks + i, j, -v);
        }
    }
    tri
}

/// Lifts what can be lifted of `rows` ([`Lift`]); `None` when no group is.
fn lift_rows(rows: &Rows, voff: usize) -> Option<Lifted> {
    let lift = rows.lift.as_deref()?;
    let (n, m) = (rows.n, rows.len());
    if lift.cols.len() != n || rows.key.is_empty() {
        return None;
    }
    let mut groups: std::collections::BTreeMap<u64, Vec<usize>> = Default::default();
    for i in 0..m {
        let t = rows.key_of(i);
        if t.is_finite() {
            groups.entry(t.to_bits()).or_default().push(i);
        }
    }
    let npairs = lift.pairs.len();
    let mut entries: Vec<Vec<(usize, f64)>> = vec![vec![]; m];
    let mut lifted_any = vec![false; m];
    let (mut extra, mut links, mut nlinks) = (0, vec![], 0);
    let mut phi = vec![0.0; lift.max_degree + 1];
    let mut w = vec![0.0; npairs];
    for (bits, members) in groups {
        let t = f64::from_bits(bits);
        lift.basis.eval_1d(t, &mut phi);
        // Per pair, the column whose factor phi_a(t) is largest.
        let pick: Vec<usize> = lift
            .pairs
            .iter()
            .map(|cs| {
                *cs.iter().max_by(|&&x, &&y| phi[lift.cols[x].1].abs().total_cmp(&phi[lift.cols[y].1].abs())).unwrap()
            })
            .collect();
        let mut used = vec![false; npairs];
        let mut rows_lifted: Vec<(usize, Vec<(usize, f64)>)> = vec![];
        'row: for &i in &members {
            let r = &rows.a[i * n..(i + 1) * n];
            let mut out = vec![];
            for (rho, cs) in lift.pairs.iter().enumerate() {
                let f = phi[lift.cols[pick[rho]].1];
                if !(f.abs() >= 0.5) {
                    continue 'row;
                }
                w[rho] = r[pick[rho]] / f;
                for &k in cs {
                    if !((w[rho] * phi[lift.cols[k].1] - r[k]).abs() <= LIFT_TOL) {
                        continue 'row;
                    }
                }
                if w[rho] != 0.0 {
                    out.push((rho, w[rho]));
                }
            }
            for &(rho, _) in &out {
                used[rho] = true;
            }
            rows_lifted.push((i, out));
        }
        let nused = used.iter().filter(|&&u| u).count();
        if nused == 0 || rows_lifted.len() < LIFT_MIN_ROWS_PER_PAIR * nused {
            continue;
        }
        let mut col = vec![usize::MAX; npairs];
        for rho in (0..npairs).filter(|&r| used[r]) {
            col[rho] = voff + extra;
            links.push((nlinks, voff + extra, 1.0));
            for &k in &lift.pairs[rho] {
                let v = phi[lift.cols[k].1];
                if v != 0.0 {
                    links.push((nlinks, k, -v));
                }
            }
            extra += 1;
            nlinks += 1;
        }
        for (i, out) in rows_lifted {
            entries[i] = out.into_iter().map(|(rho, v)| (col[rho], v)).collect();
            lifted_any[i] = true;
        }
    }
    if nlinks == 0 {
        return None;
    }
    for i in (0..m).filter(|&i| !lifted_any[i]) {
        entries[i] =
            rows.a[i * n..(i + 1) * n].iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(j, &v)| (j, v)).collect();
    }
    Some(Lifted { extra, links, nlinks, entries })
}

/// Why a solve decided nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stall {
    MaxIterations,
    TimeLimit,
    NumericalError,
    InsufficientProgress,
    /// The LP's margin is below [`MIN_FEASIBLE_MARGIN`], but its duals
    /// prove less than [`MIN_FARKAS_BOUND`]: neither a point nor a proof.
    Unproven,
}

/// Outcome of one solve.
#[derive(Clone, Debug)]
pub(crate) enum Outcome {
    /// A point `z` satisfying the rows (to solver accuracy; the caller
    /// checks), with the max-margin value `t*` when the LP produced it.
    Point(Vec<f64>, Option<f64>),
    /// The rows admit no point `z` with margin above `proof * |z|_inf`
    /// (relative margin `proof`, at most `1 / MIN_FARKAS_BOUND`): a Farkas
    /// vector checked by [`farkas_bound`] proves it. `support` lists the
    /// rows that carry it (weight at least [`SUPPORT_WEIGHT`] of the
    /// largest), the conflict a neighbouring split is likely to share.
    Infeasible { proof: f64, support: Vec<usize> },
    /// Neither.
    Undecided(Stall),
}

/// Solver statistics of one call.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Stats {
    pub solves: usize,
    pub iterations: usize,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct Limits {
    pub max_iter: u32,
    pub time_limit: f64,
    /// Clarabel's iterative refinement of each Newton step. Off, a solve of
    /// the shared dense data took 0.55-0.75x the time (refinement's
    /// mat-vecs and triangular solves were a third of the profile) and met
    /// the same termination tolerances, which Clarabel checks on the
    /// unrefined KKT residuals either way; on stiff problems (degree-15
    /// Chebyshev at dt 1e-7) its points then missed their own rows, so the
    /// active-set loop turns it on for the rest of a split when a solve
    /// stalls or is inaccurate (`fit::split`).
    pub refine: bool,
    /// Termination tolerances: [`Precision::Full`] (Clarabel's defaults),
    /// the looser [`Precision::Screen`] of the active-set rounds that only
    /// need a point to check, or the tighter [`Precision::Tight`] of a thin
    /// split whose points missed their own rows.
    pub precision: Precision,
}

/// How tightly a solve must converge before Clarabel stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Precision {
    /// Gap (absolute and relative) and feasibility tolerance `tol`
    /// ([`TOL_SCREEN`]): for a round whose point is only a
    /// candidate, checked exactly against every sample, the grid and the
    /// certificate afterwards. Its outcomes other than a point are not
    /// trusted: the caller solves the same rows again at `Full`.
    Screen(f64),
    /// Clarabel's default tolerances ([`TOL_FULL`]).
    Full,
    /// Gap (absolute and relative) and feasibility tolerance `tol`, below
    /// [`TOL_FULL`] ([`Precision::tight`]): for a split whose margin is so
    /// thin that a point within Clarabel's default tolerances can miss the
    /// rows it was given. Trusted like `Full`.
    Tight(f64),
}

impl Precision {
    /// The precision for a solve after round 0 of a split whose last
    /// max-margin optimum on fewer rows was `t_prev` (an upper bound on this
    /// one's): the tolerance `min(TOL_SCREEN, t_prev / 10)` when `t_prev` is
    /// at least [`SCREEN_MIN_MARGIN`], so that the point still meets its
    /// rows to about a tenth of their margin; `Full` otherwise.
    pub fn screen(t_prev: f64) -> Precision {
        if t_prev >= SCREEN_MIN_MARGIN {
            Precision::Screen(TOL_SCREEN.min(t_prev / 10.0))
        } else {
            Precision::Full
        }
    }

    /// The precision for a solve of a split whose last max-margin optimum
    /// `t_prev` is below ten times [`TOL_FULL`], after a point missed its
    /// own rows at `Full` (refined too): the tolerance `t_prev / 10`, at
    /// least [`TOL_TIGHT_MIN`], as for [`Precision::screen`] (a point then
    /// meets its rows to about a tenth of their margin); `Full` otherwise.
    pub fn tight(t_prev: f64) -> Precision {
        if t_prev < 10.0 * TOL_FULL {
            Precision::Tight((t_prev / 10.0).max(TOL_TIGHT_MIN))
        } else {
            Precision::Full
        }
    }
}

/// Tightest gap and feasibility tolerance of a [`Precision::Tight`]
/// solve: about 1e5 times double precision rounding, which Clarabel's
/// refined solves of unit rows reach. A guard only: a round has a point
/// only when its optimum is above [`MIN_FEASIBLE_MARGIN`], so the
/// tolerance of a split's next solve is at least a tenth of that. On the
/// bundled sparse yellow file (light-view, Legendre, dt 1.0) the split
/// 22/27 of `N = 49` has margins of 5.5e-9 to 7.6e-9 in its last rounds,
/// within `TOL_FULL`: its points missed one or two of their own sample
/// rows, refined or not.
const TOL_TIGHT_MIN: f64 = 1e-11;

/// Smallest last max-margin optimum `t` at which a round is screened
/// ([`Precision::screen`]). Clarabel stops once the gap is below the
/// absolute tolerance, so a tolerance near `t` itself would let it stop
/// with a point that misses its rows by their margin: the tolerance is at
/// most a tenth of `t`. At dt 0.5 on the yellow dense file the splits near
/// the minimal size start at `t` of about 1e-5 and end at 1e-8 to 2e-7;
/// screening them too (no floor) changed which of those thin splits were
/// found feasible, in both directions, and saved no time (`N = 73`: 52.1 s
/// of split time before, 47.7 s after; `N = 81`: 111.7 s and 114.0 s).
/// With this floor the search there gives every split of every size it
/// visits the same verdict as without screening (2026-12-18), while the 47
/// splits of `N = 48` at dt 1.0, whose final margins are 5e-6 to 1.5e-4,
/// are still screened for most of their rounds: min-norm 28.6 s against
/// 36.2 s with a floor of 1e-4, and 37.3 s without screening.
const SCREEN_MIN_MARGIN: f64 = 2e-5;

/// Clarabel's default gap (absolute and relative) and feasibility
/// tolerances, used for every solve whose outcome decides something.
const TOL_FULL: f64 = 1e-8;

/// Loosest gap and feasibility tolerance of a [`Precision::Screen`] solve.
/// On the yellow dense split 19/29 of N = 48 at dt 1.0 (decision loop,
/// 1 thread, 2026-12-18), with one fixed tolerance for every solve after
/// round 0: 1e-8 took 20 rounds and 683 interior-point iterations (1.61 s),
/// 1e-6 13 rounds and 367 (0.90 s), 1e-5 10 rounds and 277 (0.67 s), 1e-4
/// 15 rounds and 547 (0.87 s). A looser solve stops inside the optimal face
/// rather than at its most degenerate corner, so its `Q` dips less between
/// the rows and fewer certificate rounds follow; at 1e-4 the points miss
/// more samples. With the rule of [`Precision::screen`] (this split's
/// optimum stays above 1.4e-4, so every round after the first ran at 1e-5) it took 5 rounds and 181 iterations
/// (0.50 s), none of them certificate rounds.
const TOL_SCREEN: f64 = 1e-5;

/// Clarabel's default `tol_ktratio`, at [`Precision::Full`].
const KTRATIO_FULL: f64 = 1e-6;

/// Clarabel's `tol_ktratio` for a [`Precision::Screen`] solve (default
/// 1e-6 at `Full`), loosened with the gap so that it does not hold the
/// solve back on its own.
const KTRATIO_SCREEN: f64 = 1e-4;

fn settings(l: Limits) -> clarabel::solver::DefaultSettings<f64> {
    let (tol, kt) = match l.precision {
        Precision::Screen(tol) => (tol, KTRATIO_SCREEN),
        Precision::Full => (TOL_FULL, KTRATIO_FULL),
        Precision::Tight(tol) => (tol, KTRATIO_FULL),
    };
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(l.max_iter)
        .time_limit(if l.time_limit > 0.0 { l.time_limit } else { f64::INFINITY })
        .tol_infeas_abs(TOL_INFEAS)
        .tol_infeas_rel(TOL_INFEAS)
        .iterative_refinement_enable(l.refine)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(kt)
        .build()
        .expect("static settings are valid")
}

/// Assembles `A` of Clarabel's `A z + s = b` in Clarabel's CSC type from
/// triplets.
///
/// The triplets are bucketed by column in one counting pass (they come row
/// by row, so each column's rows are already in order; a column that is
/// not is sorted), and duplicates are summed in the order they were added.
/// `sprs`' own conversion (`TriMat::to_csc`) sorts all the triplets: about
/// 2% of the time of the 47 splits of `N = 48` on the yellow dense file
/// (2026-12-23, `perf`). For triplets without duplicates both give the
/// same arrays (a test checks it).
fn to_clarabel(tri: sprs::TriMat<f64>) -> CscMatrix<f64> {
    let (m, n) = tri.shape();
    let (rows, cols, vals) = (tri.row_inds(), tri.col_inds(), tri.data());
    let mut colptr = vec![0usize; n + 1];
    for &c in cols {
        colptr[c + 1] += 1;
    }
    for j in 0..n {
        colptr[j + 1] += colptr[j];
    }
    let mut next = colptr.clone();
    let mut entries = vec![(0usize, 0.0f64); vals.len()];
    for ((&r, &c), &v) in rows.iter().zip(cols).zip(vals) {
        entries[next[c]] = (r, v);
        next[c] += 1;
    }
    let (mut rowval, mut nzval) = (Vec::with_capacity(entries.len()), Vec::with_capacity(entries.len()));
    let mut out_ptr = vec![0usize; n + 1];
    for j in 0..n {
        let col = &mut entries[colptr[j]..colptr[j + 1]];
        if !col.is_sorted_by_key(|e| e.0) {
            col.sort_by_key(|e| e.0);
        }
        for &(r, v) in col.iter() {
            if rowval.len() > out_ptr[j] && rowval.last() == Some(&r) {
                *nzval.last_mut().expect("one value per row index") += v;
            } else {
                rowval.push(r);
                nzval.push(v);
            }
        }
        out_ptr[j + 1] = rowval.len();
    }
    CscMatrix::new(m, n, out_ptr, rowval, nzval)
}

/// `-R` for the rows (the block of `r_i . z >= m_i`), plus room for more.
fn neg_rows(rows: &Rows, m: usize, n: usize) -> sprs::TriMat<f64> {
    let mut tri = sprs::TriMat::with_capacity((m, n), rows.a.len() + 2 * n + 2);
    for i in 0..rows.len() {
        for (j, &v) in rows.a[i * rows.n..(i + 1) * rows.n].iter().enumerate() {
            if v != 0.0 {
                tri.add_triplet(i, j, -v);
            }
        }
    }
    tri
}

fn identity_upper(n: usize, diag: impl Fn(usize) -> f64) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let mut rowval = vec![];
    let mut nzval = vec![];
    for j in 0..n {
        let d = diag(j);
        if d != 0.0 {
            rowval.push(j);
            nzval.push(d);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

fn stall_of(s: SolverStatus) -> Stall {
    match s {
        SolverStatus::MaxIterations => Stall::MaxIterations,
        SolverStatus::MaxTime => Stall::TimeLimit,
        SolverStatus::InsufficientProgress => Stall::InsufficientProgress,
        _ => Stall::NumericalError,
    }
}

/// Decides the rows with the max-margin problem: a strictly feasible point
/// (scaled so that every row holds with margin `m_i`), a certificate of
/// infeasibility, or undecided.
pub(crate) fn decide(rows: &Rows, limits: Limits, stats: &mut Stats) -> Outcome {
    match max_margin(rows, limits, stats) {
        MarginOutcome::Margin(t, z, _) if t > MIN_FEASIBLE_MARGIN => {
            Outcome::Point(z.iter().map(|v| v / t).collect(), Some(t))
        }
        MarginOutcome::Margin(_, _, y) => match farkas_bound(rows, &y) {
            b if b >= MIN_FARKAS_BOUND => Outcome::Infeasible { proof: 1.0 / b, support: support(&y) },
            _ => Outcome::Undecided(Stall::Unproven),
        },
        MarginOutcome::Undecided(st) => Outcome::Undecided(st),
    }
}

/// Share of the largest Farkas weight above which a row counts as part of
/// an infeasibility certificate's support ([`Outcome::Infeasible`]). An
/// interior-point dual leaves weights of order `mu / slack` on rows that do
/// not take part; 1e-4 of the largest keeps the rows that do.
const SUPPORT_WEIGHT: f64 = 1e-4;

/// The rows whose weight in `y` is at least [`SUPPORT_WEIGHT`] of the largest.
fn support(y: &[f64]) -> Vec<usize> {
    let top = y.iter().copied().filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    (0..y.len()).filter(|&i| y[i].is_finite() && y[i] >= SUPPORT_WEIGHT * top && y[i] > 0.0).collect()
}

/// `k u / (1 - k u)` with `u` the unit roundoff: Higham's bound on the
/// relative rounding of a `k`-term sum of products.
fn gamma(k: usize) -> f64 {
    let ku = k as f64 * (f64::EPSILON / 2.0);
    ku / (1.0 - ku)
}

/// Farkas' lemma with rounding bounded: for weights `y >= 0` (negative and
/// non-finite entries count as 0) every `z` with `r_i . z >= m_i` for all
/// rows satisfies `|z|_inf >= m.y / |R^T y|_1`, because
/// `m.y <= y^T R z = (R^T y) . z <= |R^T y|_1 |z|_inf`. Returns that bound,
/// with `m.y` rounded down and `|R^T y|_1` up by Higham's `gamma` (the sums
/// here, plus a relative `(n + 4) u` per stored unit-row entry, its own
/// normalisation), so it holds for the rows as stored, not only for the
/// computed numbers. 0 proves nothing; an exact certificate (`R^T y = 0`) gets about
/// `1 / ((m + n) u)`, the rounding left.
pub(crate) fn farkas_bound(rows: &Rows, y: &[f64]) -> f64 {
    let n = rows.n;
    let m = rows.len();
    let mut g = vec![0.0; n];
    let mut abs = vec![0.0; n];
    let mut my = 0.0;
    for (i, &yi) in y.iter().enumerate().take(m) {
        if !(yi > 0.0) || !yi.is_finite() {
            continue;
        }
        my += yi * rows.margin[i];
        for (j, &r) in rows.a[i * n..(i + 1) * n].iter().enumerate() {
            g[j] += yi * r;
            abs[j] += (yi * r).abs();
        }
    }
    let err = gamma(m + 1) + (n + 4) as f64 * (f64::EPSILON / 2.0);
    let g1 = g.iter().zip(&abs).map(|(g, a)| g.abs() + err * a).sum::<f64>() * (1.0 + gamma(n + 1));
    let my = my * (1.0 - gamma(m + 1));
    if !(my > 0.0) || !g1.is_finite() {
        0.0
    } else if g1 == 0.0 {
        f64::INFINITY
    } else {
        my / g1 * (1.0 - gamma(2))
    }
}

/// The method's minimum-norm point of feasible rows, or `None` when the QP
/// does not end `Solved` within [`QP_ITER_CAP`] iterations (`AlmostSolved`
/// points were seen to leave samples outside their segments).
pub(crate) fn min_norm(rows: &Rows, limits: Limits, stats: &mut Stats) -> Option<Vec<f64>> {
    let n = rows.n;
    if let Some(l) = lift_rows(rows, n) {
        return min_norm_lifted(rows, &l, limits, stats);
    }
    let p = identity_upper(n, |_| 1.0);
    let q = vec![0.0; n];
    let a = to_clarabel(neg_rows(rows, rows.len(), n));
    let b: Vec<f64> = rows.margin.iter().map(|m| -m).collect();
    let cones = [SupportedConeT::NonnegativeConeT(rows.len())];
    let qp_limits = Limits { max_iter: limits.max_iter.min(QP_ITER_CAP), ..limits };
    let mut s = DefaultSolver::new(&p, &q, &a, &b, &cones, settings(qp_limits)).ok()?;
    s.solve();
    stats.solves += 1;
    stats.iterations += s.solution.iterations as usize;
    (s.solution.status == SolverStatus::Solved && s.solution.x.iter().all(|v| v.is_finite()))
        .then(|| s.solution.x.clone())
}

/// [`min_norm`] with lifted rows: variables `(z, v)`, the equalities
/// `v - Phi z = 0` first, `|z|^2` only in the objective.
fn min_norm_lifted(rows: &Rows, l: &Lifted, limits: Limits, stats: &mut Stats) -> Option<Vec<f64>> {
    let (n, m0) = (rows.n, rows.len());
    let nv = n + l.extra;
    let p = identity_upper(nv, |j| if j < n { 1.0 } else { 0.0 });
    let q = vec![0.0; nv];
    let a = to_clarabel(neg_lifted(l, l.nlinks + m0, nv, 0));
    let mut b = vec![0.0; l.nlinks];
    b.extend(rows.margin.iter().map(|m| -m));
    let cones = [SupportedConeT::ZeroConeT(l.nlinks), SupportedConeT::NonnegativeConeT(m0)];
    let qp_limits = Limits { max_iter: limits.max_iter.min(QP_ITER_CAP), ..limits };
    let mut s = DefaultSolver::new(&p, &q, &a, &b, &cones, settings(qp_limits)).ok()?;
    s.solve();
    stats.solves += 1;
    stats.iterations += s.solution.iterations as usize;
    (s.solution.status == SolverStatus::Solved && s.solution.x[..n].iter().all(|v| v.is_finite()))
        .then(|| s.solution.x[..n].to_vec())
}

/// The point nearest to `g` (the origin when `None`: the minimum-norm
/// point) of rows with one normalising equality: `min 1/2 |w|^2 - g . w
/// s.t.  e . w = 1,  r_i . w >= m_i`. The L2 objective ([`super::l2`])
/// hands in rows already whitened, so that `|w - g|^2` is its weighted
/// residual: `g` is `None` for a Sanathanan-Koerner step and the whitened
/// least-squares target for a Gauss-Newton one. `AlmostSolved` points are
/// returned too: the caller checks every point exactly, and adds the rows
/// it misses.
///
/// With `dual`, the dual active-set method first (`fit::dual_qp`): the same
/// optimum without Clarabel's KKT factorisations, and Clarabel where its
/// run fails. It lands on the exact optimum, often a degenerate vertex of
/// the rows, where Clarabel stops inside the optimal face: the band
/// polish, whose steps then pass `Q`'s certificate less often, keeps
/// Clarabel (see [`crate::fit::split`]'s callers).
pub(crate) fn nearest_normalised(
    rows: &Rows,
    e: &[f64],
    g: Option<&[f64]>,
    limits: Limits,
    stats: &mut Stats,
    dual: bool,
) -> Option<Vec<f64>> {
    let n = rows.n;
    match dual.then(|| super::dual_qp::nearest(n, &rows.a, &rows.margin, e, g)) {
        Some(Ok(w)) => {
            stats.solves += 1;
            return Some(w);
        }
        // The rows rule each other out (shown on the rows): no point, as
        // Clarabel's PrimalInfeasible would end it.
        Some(Err(super::dual_qp::NoPoint::Inconsistent)) => {
            stats.solves += 1;
            return None;
        }
        Some(Err(super::dual_qp::NoPoint::Failed)) | None => {}
    }
    let m0 = rows.len();
    let p = identity_upper(n, |_| 1.0);
    let q: Vec<f64> = match g {
        Some(g) => g.iter().map(|v| -v).collect(),
        None => vec![0.0; n],
    };
    // Row 0: e . w + s = 1, s in {0}; rows 1..: -r_i . w + s = -m_i, s >= 0.
    let mut tri = sprs::TriMat::with_capacity((m0 + 1, n), rows.a.len() + n);
    for (j, &v) in e.iter().enumerate() {
        if v != 0.0 {
            tri.add_triplet(0, j, v);
        }
    }
    for i in 0..m0 {
        for (j, &v) in rows.a[i * n..(i + 1) * n].iter().enumerate() {
            if v != 0.0 {
                tri.add_triplet(i + 1, j, -v);
            }
        }
    }
    let a = to_clarabel(tri);
    let mut b = vec![1.0];
    b.extend(rows.margin.iter().map(|m| -m));
    let cones = [SupportedConeT::ZeroConeT(1), SupportedConeT::NonnegativeConeT(m0)];
    solve_near(&p, &q, &a, &b, &cones, limits, stats)
}

/// Solves Clarabel's `min 1/2 x'Px + q'x  s.t.  Ax + s = b, s in cones` and
/// returns `x` when it ends `Solved` or `AlmostSolved` with finite entries
/// (the callers check every point exactly).
fn solve_near(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    limits: Limits,
    stats: &mut Stats,
) -> Option<Vec<f64>> {
    let mut s = DefaultSolver::new(p, q, a, b, cones, settings(limits)).ok()?;
    s.solve();
    stats.solves += 1;
    stats.iterations += s.solution.iterations as usize;
    (matches!(s.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
        && s.solution.x.iter().all(|v| v.is_finite()))
    .then(|| s.solution.x.clone())
}

/// The max-margin point over a weighted L1 ball, the term-selection
/// problem of `--terms sparse` ([`super::sparse`]):
/// `max t  s.t.  r_i . z >= t k m_i,  sum_j w_j |z_j| <= n,  t <= T_CAP`
/// with `w` at mean 1, as the LP over `(z, t, u)` with `-u <= z <= u`. It
/// is the max-margin problem of [`decide`] with the box `|z|_inf <= 1`
/// replaced by a ball of the same size: as there, `z = 0, t = 0` is
/// feasible and the optimum is bounded, so the LP ends with an optimum
/// rather than fighting a thin feasible set; and the ball's vertices are
/// sparse, so the optimum uses few terms, which reweighting
/// ([`super::sparse`]) makes fewer still. The caller's margin scale `k`
/// (the last optimum's margin) keeps `t` near 1, where Clarabel's
/// absolute tolerances are small beside it: with `k = 1` the optimum fell
/// to 4e-6 on the yellow dense file and its solves ended `AlmostSolved`
/// with `t < 0` where [`decide`] found 1.9e-6. (Minimising `sum w |z|`
/// subject to the rows with margin, the textbook form, took 200
/// interior-point iterations per solve there.) Returns `(t k, z / (t k))`:
/// the margin in the rows' own terms and the point at margins `m_i`;
/// `None` when the solve ends neither `Solved` nor `AlmostSolved`. The
/// caller checks the point.
pub(crate) fn l1_margin(rows: &Rows, w: &[f64], k: f64, limits: Limits, stats: &mut Stats) -> Option<(f64, Vec<f64>)> {
    /// Upper bound on `t`, only there to keep the LP bounded when some
    /// row has margin 0; far above the `t` near 1 that `k` aims at.
    const T_CAP: f64 = 1e3;
    let n = rows.n;
    let m0 = rows.len();
    debug_assert_eq!(w.len(), n, "one weight per coefficient");
    // Columns: z (n), t, u (n). Rows: -r_i . z + k m_i t + s = 0;
    // z_j - u_j + s = 0;  -z_j - u_j + s = 0;  sum w_j u_j + s = n;  t + s = T_CAP.
    let nv = 2 * n + 1;
    let mut tri = neg_rows(rows, m0 + 2 * n + 2, nv);
    for (i, &m) in rows.margin.iter().enumerate() {
        tri.add_triplet(i, n, k * m);
    }
    let mean = w.iter().sum::<f64>() / n.max(1) as f64;
    for (j, wj) in w.iter().enumerate() {
        tri.add_triplet(m0 + 2 * j, j, 1.0);
        tri.add_triplet(m0 + 2 * j, n + 1 + j, -1.0);
        tri.add_triplet(m0 + 2 * j + 1, j, -1.0);
        tri.add_triplet(m0 + 2 * j + 1, n + 1 + j, -1.0);
        tri.add_triplet(m0 + 2 * n, n + 1 + j, wj / mean);
    }
    tri.add_triplet(m0 + 2 * n + 1, n, 1.0);
    let a = to_clarabel(tri);
    let mut b = vec![0.0; m0 + 2 * n];
    b.extend([n as f64, T_CAP]);
    let p = identity_upper(nv, |_| 0.0);
    let mut q = vec![0.0; nv];
    q[n] = -1.0;
    let cones = [SupportedConeT::NonnegativeConeT(m0 + 2 * n + 2)];
    let mut s = DefaultSolver::new(&p, &q, &a, &b, &cones, settings(limits)).ok()?;
    s.solve();
    stats.solves += 1;
    stats.iterations += s.solution.iterations as usize;
    if !matches!(s.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
        || !s.solution.x.iter().all(|v| v.is_finite())
    {
        return None;
    }
    let t = s.solution.x[n] * k;
    let z = &s.solution.x[..n];
    Some((t, if t > 0.0 { z.iter().map(|v| v / t).collect() } else { z.to_vec() }))
}

/// The elastic (L1-slack) problem of the outlier budget (docs/method.md
/// section 9):
/// `min sum_j w_j sigma_j  s.t.  r_i . z + sigma_j >= 0` for the soft rows
/// (`soft[i]`, one `sigma_j >= 0` each, weighted by `weights[i]`, 1 where
/// missing), `r_i . z >= ELASTIC_HARD m_i` for the others, `e . z = 1` and
/// `|z|_inf <= ELASTIC_BOX`. A soft row's `sigma` is how far its sample is
/// outside its segment (in unit-row terms), 0 inside: a split with a fit
/// has optimum 0, and otherwise the optimum puts samples outside only
/// where the conflict forces it, as few and as little as L1 can. Soft rows
/// ask for no margin: a margin target made every row of a thin band pay a
/// shortfall, and L1 then preferred pushing hundreds of samples slightly
/// out (the sparse yellow retro half at dt 1.5, split 4/10, whose fit has a
/// relative margin of 1.3e-6, wanted 510 outliers; measured 2026-12-17).
/// The equality fixes the scale (the caller's `e` makes it "mean of `Q`
/// over the coarse grid is 1"): without it the rows, being homogeneous,
/// let the optimum shrink `z` towards 0, where every violation is small.
/// `None` when the solve ends neither `Solved` nor `AlmostSolved`.
pub(crate) fn min_violation(
    rows: &Rows,
    soft: &[bool],
    weights: &[f64],
    e: &[f64],
    limits: Limits,
    stats: &mut Stats,
) -> Option<Vec<f64>> {
    let n = rows.n;
    let m0 = rows.len();
    debug_assert_eq!(soft.len(), m0, "one flag per row");
    let ns = soft.iter().take(m0).filter(|&&x| x).count();
    // Variables (z, sigma). Rows: e.z + s = 1 (s = 0); -r_i.z - sigma_j + s = 0 (soft),
    // -r_i.z + s = -h m_i (hard);
    // -sigma_j + s = 0; z_k + s = B; -z_k + s = B.
    let mut tri = sprs::TriMat::with_capacity((1 + m0 + ns + 2 * n, n + ns), rows.a.len() + 2 * ns + 3 * n);
    for (k, &v) in e.iter().enumerate() {
        if v != 0.0 {
            tri.add_triplet(0, k, v);
        }
    }
    let mut j = 0;
    for (i, &is_soft) in soft.iter().enumerate().take(m0) {
        for (k, &v) in rows.a[i * n..(i + 1) * n].iter().enumerate() {
            if v != 0.0 {
                tri.add_triplet(1 + i, k, -v);
            }
        }
        if is_soft {
            tri.add_triplet(1 + i, n + j, -1.0);
            tri.add_triplet(1 + m0 + j, n + j, -1.0);
            j += 1;
        }
    }
    for k in 0..n {
        tri.add_triplet(1 + m0 + ns + 2 * k, k, 1.0);
        tri.add_triplet(1 + m0 + ns + 2 * k + 1, k, -1.0);
    }
    let a = to_clarabel(tri);
    let mut b = vec![1.0];
    b.extend(rows.margin.iter().zip(soft).map(|(m, &sf)| if sf { 0.0 } else { -ELASTIC_HARD * m }));
    b.extend(std::iter::repeat_n(0.0, ns));
    b.extend(std::iter::repeat_n(ELASTIC_BOX, 2 * n));
    let p = identity_upper(n + ns, |_| 0.0);
    let mut q = vec![0.0; n];
    q.extend((0..m0).filter(|&i| soft[i]).map(|i| weights.get(i).copied().unwrap_or(1.0)));
    let cones = [SupportedConeT::ZeroConeT(1), SupportedConeT::NonnegativeConeT(a.m - 1)];
    solve_near(&p, &q, &a, &b, &cones, limits, stats).map(|x| x[..n].to_vec())
}

enum MarginOutcome {
    /// `t*`, `z*`, and the duals `y` of the rows (Clarabel's `z` block).
    Margin(f64, Vec<f64>, Vec<f64>),
    Undecided(Stall),
}

/// `max t s.t. r_i . z >= t m_i, -1 <= z <= 1, t <= 1` (variables `z, t`).
fn max_margin(rows: &Rows, limits: Limits, stats: &mut Stats) -> MarginOutcome {
    let n = rows.n;
    let m0 = rows.len();
    // Rows: -r_i.z + m_i t + s = 0;  z_j + s = 1;  -z_j + s = 1;  t + s = 1;
    // with lifted rows ([`Lift`]) the equalities v - Phi z = 0 come first
    // and a lifted row reads -w_i.v + m_i t + s = 0.
    let lifted = lift_rows(rows, n + 1);
    let (off, extra) = lifted.as_ref().map_or((0, 0), |l| (l.nlinks, l.extra));
    let mut tri = match &lifted {
        None => neg_rows(rows, m0 + 2 * n + 1, n + 1),
        Some(l) => neg_lifted(l, off + m0 + 2 * n + 1, n + 1 + extra, m0 + 2 * n + 1),
    };
    for (i, &m) in rows.margin.iter().enumerate() {
        tri.add_triplet(off + i, n, m);
    }
    for j in 0..n {
        tri.add_triplet(off + m0 + 2 * j, j, 1.0);
        tri.add_triplet(off + m0 + 2 * j + 1, j, -1.0);
    }
    tri.add_triplet(off + m0 + 2 * n, n, 1.0);
    let a = to_clarabel(tri);
    let mut b = vec![0.0; off + m0];
    b.extend(std::iter::repeat_n(1.0, 2 * n + 1));
    let p = identity_upper(n + 1 + extra, |_| 0.0);
    let mut q = vec![0.0; n + 1 + extra];
    q[n] = -1.0;
    let zero = SupportedConeT::ZeroConeT(off);
    let nonneg = SupportedConeT::NonnegativeConeT(a.m - off);
    let cones: Vec<SupportedConeT<f64>> = if off > 0 { vec![zero, nonneg] } else { vec![nonneg] };
    match DefaultSolver::new(&p, &q, &a, &b, &cones, settings(limits)) {
        Ok(mut s) => {
            s.solve();
            stats.solves += 1;
            stats.iterations += s.solution.iterations as usize;
            match s.solution.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved if s.solution.x.iter().all(|v| v.is_finite()) => {
                    let t = s.solution.x[n];
                    MarginOutcome::Margin(t, s.solution.x[..n].to_vec(), s.solution.z[off..off + m0].to_vec())
                }
                st => MarginOutcome::Undecided(stall_of(st)),
            }
        }
        Err(_) => MarginOutcome::Undecided(Stall::NumericalError),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The counting conversion gives `sprs`' arrays for triplets
        /// without duplicates, in any order, and sums duplicates.
        #[test]
        fn csc_assembly_matches_sprs(
            cells in proptest::collection::btree_set((0usize..7, 0usize..5), 0..30),
            order in any::<u64>(),
            twice in 0usize..4,
        ) {
            // A fixed shuffle of the cells by `order`.
            let mut shuffled: Vec<(usize, usize)> = cells.into_iter().collect();
            shuffled.sort_by_key(|&(r, c)| (r as u64 * 31 + c as u64).wrapping_mul(order | 1) % 1009);
            let value = |r: usize, c: usize| (r * 5 + c) as f64 + 0.5;
            let triplets = || {
                let mut tri = sprs::TriMat::new((7, 5));
                for &(r, c) in &shuffled {
                    tri.add_triplet(r, c, value(r, c));
                }
                tri
            };
            let theirs: sprs::CsMat<f64> = triplets().to_csc();
            let (indptr, indices, data) = theirs.into_raw_storage();
            let ours = to_clarabel(triplets());
            let mut tri = triplets();
            prop_assert_eq!(&ours.colptr, &indptr);
            prop_assert_eq!(&ours.rowval, &indices);
            prop_assert_eq!(&ours.nzval, &data);
            // The first `twice` cells once more: their values double.
            for &(r, c) in shuffled.iter().take(twice) {
                tri.add_triplet(r, c, value(r, c));
            }
            let doubled = to_clarabel(tri);
            prop_assert_eq!(&doubled.rowval, &indices);
            for (k, (&r, &v)) in doubled.rowval.iter().zip(&doubled.nzval).enumerate() {
                let c = (0..5).find(|&c| doubled.colptr[c] <= k && k < doubled.colptr[c + 1]).unwrap();
                let times = if shuffled.iter().take(twice).any(|&x| x == (r, c)) { 2.0 } else { 1.0 };
                prop_assert_eq!(v, times * value(r, c));
            }
        }
    }
    use ratbrdf_eval::basis::Tables;

    /// A thin margin gets a tolerance of a tenth of it, floored; a margin
    /// of ten times the default tolerance or more keeps the default.
    #[test]
    fn tight_precision_is_a_tenth_of_a_thin_margin() {
        assert_eq!(Precision::tight(6e-9), Precision::Tight(6e-10));
        assert_eq!(Precision::tight(0.0), Precision::Tight(TOL_TIGHT_MIN));
        assert_eq!(Precision::tight(1e-13), Precision::Tight(TOL_TIGHT_MIN));
        assert_eq!(Precision::tight(10.0 * TOL_FULL), Precision::Full);
        assert_eq!(Precision::tight(1e-4), Precision::Full);
        let Precision::Tight(t) = Precision::tight(9.99e-8) else { panic!("below 10 TOL_FULL") };
        assert!(t < TOL_FULL);
    }

    /// 2-D terms, total degree 2 in both parts: pairs along coordinate 0
    /// are the `P` and `Q` terms of equal degree in coordinate 1.
    fn lift_terms() -> Vec<Vec<u32>> {
        vec![vec![0, 0], vec![1, 0], vec![0, 1], vec![2, 0], vec![1, 1], vec![0, 2]]
    }

    /// Sample-like rows `c P(x) - b Q(x) >= m` at points on three lines
    /// `u_0 = t`, keyed by `t`, with the lift along coordinate 0.
    fn lift_rows_at(basis: Basis, pts: &[(f64, f64)], wrong_key: Option<usize>) -> Rows {
        let terms = lift_terms();
        let n = 2 * terms.len();
        let mut rows = Rows::new(n);
        rows.lift = Lift::new(&terms, &terms, 0, basis).map(std::sync::Arc::new);
        for (i, &(t, u1)) in pts.iter().enumerate() {
            let tab = Tables::new(basis, &[t, u1], &[2, 2]);
            let vals: Vec<f64> = terms.iter().map(|k| tab.term(k)).collect();
            let (c, b) = (1.0 + 0.1 * i as f64, 0.5 + 0.01 * i as f64);
            let r: Vec<f64> = vals.iter().map(|v| c * v).chain(vals.iter().map(|v| -b * v)).collect();
            let key = if wrong_key == Some(i) { t + 0.25 } else { t };
            rows.push_keyed(&r, 0.01, key);
        }
        rows
    }

    fn lift_points() -> Vec<(f64, f64)> {
        let mut pts = vec![];
        for t in [-1.0, -1.0 / 3.0, 0.5] {
            for j in 0..15 {
                pts.push((t, -0.95 + 0.13 * j as f64));
            }
        }
        pts
    }

    proptest! {
        /// A lifted row applied to `(z, v = Phi z)` is the dense row applied
        /// to `z`, for every basis and point set: the lifted problem is the
        /// same problem.
        #[test]
        fn lifted_rows_reproduce_the_dense_rows(
            b in 0usize..3,
            z in proptest::collection::vec(-2.0f64..2.0, 12),
            u1 in proptest::collection::vec(-1.0f64..1.0, 45),
        ) {
            let basis = Basis::ALL[b];
            let pts: Vec<(f64, f64)> = lift_points().iter().zip(&u1).map(|(p, &u)| (p.0, u)).collect();
            let rows = lift_rows_at(basis, &pts, None);
            let n = rows.n;
            let l = lift_rows(&rows, n).expect("three groups of 15 rows lift");
            prop_assert_eq!(l.nlinks, l.extra);
            // v from the link rows: v_j = sum over z of the link's -entries.
            let mut v = vec![0.0; l.extra];
            for &(i, j, val) in &l.links {
                if j < n {
                    v[i] -= val * z[j];
                }
            }
            for i in 0..rows.len() {
                let dense: f64 = rows.a[i * n..(i + 1) * n].iter().zip(&z).map(|(a, b)| a * b).sum();
                let lifted: f64 = l.entries[i].iter().map(|&(j, w)| w * if j < n { z[j] } else { v[j - n] }).sum();
                prop_assert!((dense - lifted).abs() <= 1e-12, "row {}: {} against {}", i, dense, lifted);
            }
        }
    }

    #[test]
    fn lifting_needs_keys_and_checks_them() {
        let pts = lift_points();
        let mut rows = lift_rows_at(Basis::Chebyshev, &pts, Some(4));
        let n = rows.n;
        let l = lift_rows(&rows, n).expect("lifts");
        // Three groups of 6 pairs each (3 in P, 3 in Q, by degree in u_1).
        assert_eq!(l.extra, 18);
        // The mis-keyed row is alone in its group: it stays dense, with
        // every entry of the stored row.
        let dense: Vec<(usize, f64)> =
            rows.a[4 * n..5 * n].iter().copied().enumerate().filter(|p| p.1 != 0.0).collect();
        assert_eq!(l.entries[4], dense);
        assert!(l.entries[0].iter().all(|&(j, _)| j >= n), "a lifted row uses only the lifted variables");
        // Without keys, or without the column structure, nothing is lifted.
        rows.key.clear();
        assert!(lift_rows(&rows, n).is_none());
        let mut rows = lift_rows_at(Basis::Chebyshev, &pts, None);
        rows.lift = None;
        assert!(lift_rows(&rows, n).is_none());
        // Pruning keeps each row's key with it.
        let mut rows = lift_rows_at(Basis::Chebyshev, &pts, None);
        let keep: Vec<bool> = (0..rows.len()).map(|i| i % 2 == 0).collect();
        rows.retain(&keep);
        let want: Vec<f64> = pts.iter().step_by(2).map(|p| p.0).collect();
        assert_eq!(rows.key, want);
    }

    #[test]
    fn lifted_and_dense_problems_have_the_same_optimum() {
        let rows = lift_rows_at(Basis::Legendre, &lift_points(), None);
        let mut dense = rows.clone();
        dense.lift = None;
        let lim = Limits { max_iter: 200, time_limit: 0.0, refine: true, precision: Precision::Full };
        let mut st = Stats::default();
        let (a, b) = match (max_margin(&rows, lim, &mut st), max_margin(&dense, lim, &mut st)) {
            (MarginOutcome::Margin(a, ..), MarginOutcome::Margin(b, ..)) => (a, b),
            _ => panic!("both decide"),
        };
        assert!(a > 0.0 && (a - b).abs() <= 1e-6 * b, "lifted t* {a} against dense {b}");
        let za = min_norm(&rows, lim, &mut st).expect("lifted QP solves");
        let zb = min_norm(&dense, lim, &mut st).expect("dense QP solves");
        let (na, nb) = (za.iter().map(|v| v * v).sum::<f64>(), zb.iter().map(|v| v * v).sum::<f64>());
        assert!((na - nb).abs() <= 1e-6 * nb, "|z|^2 {na} against {nb}");
    }

    proptest! {
        /// Soundness of the certificate: for rows that a known `z` meets,
        /// no weight vector proves a bound above `|z|_inf`.
        #[test]
        fn farkas_bound_never_exceeds_a_feasible_point(
            n in 1usize..6,
            raw in proptest::collection::vec(-1.0f64..1.0, 6 * 40),
            z in proptest::collection::vec(-3.0f64..3.0, 6),
            y in proptest::collection::vec(0.0f64..1.0, 40),
            slack in proptest::collection::vec(0.0f64..0.1, 40),
        ) {
            let z = &z[..n];
            let mut rows = Rows::new(n);
            for (i, r) in raw.chunks(6).enumerate().take(40) {
                let r = &r[..n];
                let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
                let v: f64 = r.iter().zip(z).map(|(a, b)| a * b).sum::<f64>() / norm;
                // A margin this row meets at z (rows it cannot meet are flipped).
                let (r, v): (Vec<f64>, f64) = if v > 0.0 { (r.to_vec(), v) } else { (r.iter().map(|x| -x).collect(), -v) };
                if v > 1e-3 {
                    rows.push_normalised(&r, v * (1.0 - slack[i]));
                }
            }
            prop_assume!(rows.len() > 0);
            let zinf = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            prop_assert!(farkas_bound(&rows, &y) <= zinf, "bound {} > |z|_inf {}", farkas_bound(&rows, &y), zinf);
        }
    }

    #[test]
    fn farkas_bound_of_an_exact_certificate_is_rounding_level() {
        let mut r = Rows::new(2);
        r.push_normalised(&[1.0, 1.0], 1.0);
        r.push_normalised(&[-1.0, -1.0], 1.0);
        r.push_normalised(&[0.0, 1.0], 1.0);
        assert!(farkas_bound(&r, &[1.0, 1.0, 0.0]) > 1e14);
        // Negative and non-finite weights count as 0: nothing is proven.
        assert_eq!(farkas_bound(&r, &[-1.0, f64::NAN, 0.0]), 0.0);
        // A wrong vector proves only a finite bound.
        assert!(farkas_bound(&r, &[1.0, 0.5, 0.0]).is_finite());
    }

    const L: Limits = Limits { max_iter: 200, time_limit: 0.0, refine: true, precision: Precision::Full };

    #[test]
    fn min_norm_point() {
        // z1 >= 1, z2 >= 2: minimum norm point (1, 2)
        let mut r = Rows::new(2);
        r.push_normalised(&[1.0, 0.0], 1.0);
        r.push_normalised(&[0.0, 3.0], 2.0);
        let mut st = Stats::default();
        let z = min_norm(&r, L, &mut st).expect("a feasible QP solves");
        assert!((z[0] - 1.0).abs() < 1e-6 && (z[1] - 2.0).abs() < 1e-6, "{z:?}");
        // The max-margin point satisfies every row with its margin.
        match decide(&r, L, &mut st) {
            Outcome::Point(z, _) => assert!(z[0] >= 1.0 - 1e-7 && 3.0 * z[1] / 3.0 >= 2.0 - 1e-7, "{z:?}"),
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn infeasible_rows() {
        // z >= 1 and -z >= 1
        let mut r = Rows::new(1);
        r.push_normalised(&[1.0], 1.0);
        r.push_normalised(&[-1.0], 1.0);
        let mut st = Stats::default();
        match decide(&r, L, &mut st) {
            Outcome::Infeasible { proof: p, .. } => {
                assert!(p < 1e-6, "Farkas vector near (1/2, 1/2), proof margin {p:e}")
            }
            o => panic!("{o:?}"),
        }
        assert_eq!(st.solves, 1);
        assert!(min_norm(&r, L, &mut st).is_none(), "no QP point for infeasible rows");
    }
}
