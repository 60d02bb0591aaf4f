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
//! pass, [`crate::poles::certify`] tries to prove `Q > 0` on the whole box;
//! a witness point where it is not joins the pole rows. The loop ends when
//! nothing is violated (a verified fit), when the active subproblem is
//! infeasible (then the full problem is too: a certificate), or undecided.

use crate::poles::{certify, Positivity};
use crate::qp::{self, Limits, Outcome, Rows, Stall};
use crate::settings::{Objective, QpSettings};
use ratbrdf_eval::basis::{max_degrees, Tables};
use ratbrdf_eval::{Basis, DomainMap, Parametrization, Poly, Prefactor};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Normalised margin of the sample rows (`delta` of method.md section 5).
/// Any positive value gives the same feasibility verdict (the constraints
/// are a cone); 1 keeps coefficients of order one for order-one data.
pub const SAMPLE_MARGIN: f64 = 1.0;

/// Normalised margin of the pole-grid rows, same scale as [`SAMPLE_MARGIN`].
pub const POLE_MARGIN: f64 = 1.0;

/// After a solve, `Q` on the verification grid must exceed this fraction of
/// `sum |b_k|` (an upper bound of `|Q|` on the box): "bounded away from 0",
/// so that a rounding-level `Q` is never accepted as positive. 1e-9 leaves
/// six orders of magnitude above double rounding of a 100-term sum.
pub const POLE_MIN_REL: f64 = 1e-9;

/// Largest accepted evaluation condition number of a fit (see
/// [`SplitResult::eval_condition`]): the factor by which the P and Q sums
/// amplify rounding into `f`, relative to `max(|f|, segment width)`. At
/// 1e10, double precision (1.1e-16 per operation) still leaves about six
/// significant digits of the segment's room; beyond it a fit that passes
/// verification here could fail under another evaluation order, FMA use or
/// an `f32` shader. Such fits get [`SplitStatus::IllConditioned`] (high
/// monomial degrees are the usual cause).
pub const MAX_EVAL_CONDITION: f64 = 1e10;

/// Grid points that fail the check and join the pole rows per round.
const POLE_BATCH: usize = 64;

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

/// A channel ready to fit: samples in the fitting parametrization, their
/// segments, and the basis evaluated at every sample.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// Fitting parametrization.
    pub param: Parametrization,
    /// Basis.
    pub basis: Basis,
    /// Numerator prefactor.
    pub prefactor: Prefactor,
    /// Input dimension.
    pub dim: usize,
    /// Domain box (bounding box of the selected samples).
    pub domain: DomainMap,
    /// Per-dimension degree caps in force.
    pub caps: Vec<usize>,
    /// Multi-indices available (the longest prefix any split may use).
    pub indices: Vec<Vec<u32>>,
    /// Sample values.
    pub y: Vec<f64>,
    /// Segment lower ends.
    pub lo: Vec<f64>,
    /// Segment upper ends.
    pub hi: Vec<f64>,
    /// Prefactor at each sample.
    pub c: Vec<f64>,
    /// Fitting coordinates, row-major `n x dim`.
    pub x: Vec<f64>,
    /// Basis values, row-major `n x indices.len()`.
    pub design: Vec<f64>,
    /// Coarse pole grid: basis values, row-major `g x indices.len()`.
    pub pole_coarse: Vec<f64>,
    /// Verification grid: basis values, row-major `g x indices.len()`.
    pub pole_fine: Vec<f64>,
    /// Verification grid points in `u` coordinates, row-major.
    pub pole_fine_u: Vec<f64>,
}

impl Prepared {
    /// Builds the design matrices. `x` are the fitting coordinates.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        param: Parametrization,
        basis: Basis,
        prefactor: Prefactor,
        x: Vec<f64>,
        y: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
        caps: Vec<usize>,
        indices: Vec<Vec<u32>>,
        qp: &QpSettings,
    ) -> Prepared {
        let dim = param.dim();
        let n = y.len();
        let mut min = vec![f64::INFINITY; dim];
        let mut max = vec![f64::NEG_INFINITY; dim];
        for i in 0..n {
            for j in 0..dim {
                min[j] = min[j].min(x[i * dim + j]);
                max[j] = max[j].max(x[i * dim + j]);
            }
        }
        let domain = DomainMap { min, max };
        let degs = max_degrees(&indices, dim);
        let k = indices.len();
        let mut design = vec![0.0; n * k];
        let mut c = vec![0.0; n];
        let mut u = vec![0.0; dim];
        for i in 0..n {
            let xi = &x[i * dim..(i + 1) * dim];
            domain.to_unit(xi, &mut u);
            let t = Tables::new(basis, &u, &degs);
            for (kk, idx) in indices.iter().enumerate() {
                design[i * k + kk] = t.term(idx);
            }
            c[i] = prefactor.value(&param.to_dirs(xi));
        }
        let grid = |m: usize| -> (Vec<f64>, Vec<f64>) {
            let pts = grid_points(dim, m);
            let g = pts.len() / dim;
            let mut vals = vec![0.0; g * k];
            for p in 0..g {
                let t = Tables::new(basis, &pts[p * dim..(p + 1) * dim], &degs);
                for (kk, idx) in indices.iter().enumerate() {
                    vals[p * k + kk] = t.term(idx);
                }
            }
            (vals, pts)
        };
        let (pole_coarse, _) = grid(qp.pole_grid);
        let (pole_fine, pole_fine_u) = grid(qp.verify_grid);
        Prepared {
            param,
            basis,
            prefactor,
            dim,
            domain,
            caps,
            indices,
            y,
            lo,
            hi,
            c,
            x,
            design,
            pole_coarse,
            pole_fine,
            pole_fine_u,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    fn k(&self) -> usize {
        self.indices.len()
    }

    /// `(c P, Q)` at sample `i` for coefficients `a` (len np), `b` (len nq),
    /// summed in the same order as the model evaluator.
    #[inline]
    pub fn parts(&self, i: usize, a: &[f64], b: &[f64]) -> (f64, f64) {
        let row = &self.design[i * self.k()..(i + 1) * self.k()];
        let mut p = 0.0;
        for (ak, bk) in a.iter().zip(row) {
            p += ak * bk;
        }
        let mut q = 0.0;
        for (bk, rk) in b.iter().zip(row) {
            q += bk * rk;
        }
        (self.c[i] * p, q)
    }
}

/// Chebyshev-Lobatto points per dimension (endpoints included, denser near
/// the box faces where polynomials move most), tensor grid, row-major.
pub fn grid_points(dim: usize, m: usize) -> Vec<f64> {
    let nodes: Vec<f64> = (0..m).map(|i| -(std::f64::consts::PI * i as f64 / (m - 1) as f64).cos()).collect();
    let total = m.pow(dim as u32);
    let mut out = Vec::with_capacity(total * dim);
    for mut idx in 0..total {
        for _ in 0..dim {
            out.push(nodes[idx % m]);
            idx /= m;
        }
    }
    out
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
    /// The active-set round limit was reached.
    MaxRounds,
    /// Every sample fits, but `Q > 0` on the whole box could not be proven
    /// within the certificate's budget.
    PoleUnproven,
    /// Every sample fits and `Q > 0` is proven, but evaluating the fit
    /// amplifies rounding beyond [`MAX_EVAL_CONDITION`]: not trustworthy.
    IllConditioned,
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
    /// Coefficients `(a, b)` of a feasible fit.
    #[serde(skip)]
    pub coeffs: Option<(Vec<f64>, Vec<f64>)>,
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
            qps: 0,
            iterations: 0,
            rounds: 0,
            active_rows: 0,
            seconds: 0.0,
            coeffs: None,
            positivity: None,
        }
    }
}

/// Exact check of a candidate point against every sample and the pole grid.
struct Check {
    /// (normalised violation, sample, upper side)
    violations: Vec<(f64, usize, bool)>,
    /// (Q / sum|b|, grid point)
    grid_violations: Vec<(f64, usize)>,
    linf: f64,
    l2: f64,
    q_min_rel: f64,
    eval_condition: f64,
}

fn check_point(prep: &Prepared, z: &[f64], np: usize) -> Check {
    let (a, b) = z.split_at(np);
    let k = prep.k();
    let n = prep.len();
    let mut violations = vec![];
    let mut sum2 = 0.0;
    let mut linf: f64 = 0.0;
    let mut cond: f64 = 0.0;
    for i in 0..n {
        let (p, q) = prep.parts(i, a, b);
        let f = p / q;
        let row = &prep.design[i * k..(i + 1) * k];
        let pa: f64 = a.iter().zip(row).map(|(x, y)| (x * y).abs()).sum();
        let qa: f64 = b.iter().zip(row).map(|(x, y)| (x * y).abs()).sum();
        let scale = f.abs().max(prep.hi[i] - prep.lo[i]).max(f64::MIN_POSITIVE);
        cond = cond.max((prep.c[i].abs() * pa + f.abs() * qa) / (q.abs() * scale));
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
    let s_abs: f64 = b.iter().map(|v| v.abs()).sum();
    let mut grid_violations = vec![];
    let mut q_min_rel = f64::INFINITY;
    for g in 0..prep.pole_fine.len() / k {
        let row = &prep.pole_fine[g * k..(g + 1) * k];
        let q: f64 = b.iter().zip(row).map(|(x, y)| x * y).sum();
        let rel = q / s_abs;
        q_min_rel = q_min_rel.min(rel);
        if !(rel >= POLE_MIN_REL) {
            grid_violations.push((rel, g));
        }
    }
    Check { violations, grid_violations, linf, l2: (sum2 / n as f64).sqrt(), q_min_rel, eval_condition: cond }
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

/// Fits `np + nq` coefficients. Deterministic for given inputs.
pub fn fit_split(prep: &Prepared, np: usize, nq: usize, qs: &QpSettings, deadline: Deadline) -> SplitResult {
    let start = Instant::now();
    let nvar = np + nq;
    let k = prep.k();
    assert!(np <= k && nq <= k, "split exceeds the prepared basis");
    let n = prep.len();
    let mut rows = Rows::new(nvar);
    let mut upper_in = vec![false; n];
    let mut lower_in = vec![false; n];
    let mut stats = qp::Stats::default();
    let mut r = vec![0.0; nvar];

    let push_sample = |rows: &mut Rows, r: &mut Vec<f64>, i: usize, upper: bool| {
        let row = &prep.design[i * k..(i + 1) * k];
        let s = if upper { -1.0 } else { 1.0 };
        let bound = if upper { prep.hi[i] } else { prep.lo[i] };
        for j in 0..np {
            r[j] = s * prep.c[i] * row[j];
        }
        for j in 0..nq {
            r[np + j] = -s * bound * row[j];
        }
        rows.push_normalised(r, SAMPLE_MARGIN * relative_width(prep.lo[i], prep.hi[i]));
    };
    let push_grid = |rows: &mut Rows, r: &mut Vec<f64>, vals: &[f64]| {
        r[..np].iter_mut().for_each(|v| *v = 0.0);
        r[np..].copy_from_slice(&vals[..nq]);
        rows.push_normalised(r, POLE_MARGIN);
    };

    for i in initial_samples(prep, qs.initial_active) {
        push_sample(&mut rows, &mut r, i, true);
        push_sample(&mut rows, &mut r, i, false);
        upper_in[i] = true;
        lower_in[i] = true;
    }
    let gc = prep.pole_coarse.len() / k;
    for g in 0..gc {
        push_grid(&mut rows, &mut r, &prep.pole_coarse[g * k..(g + 1) * k]);
    }
    let gf = prep.pole_fine.len() / k;
    let mut grid_in = vec![false; gf];

    let limits = Limits { max_iter: qs.max_iter, time_limit: qs.qp_time_limit };
    let mut result = SplitResult::empty(np, nq, SplitStatus::MaxRounds);
    let mut cert_rows: Vec<Vec<f64>> = vec![];
    let mut qp_converges = true;
    let mut viol: Vec<(f64, usize, bool)>;
    let mut gviol: Vec<(f64, usize)>;
    for round in 0..qs.max_rounds {
        result.rounds = round + 1;
        if deadline.passed() {
            result.status = SplitStatus::TimeLimit;
            break;
        }
        let outcome = match qs.objective {
            Objective::MaxMargin => qp::decide(&rows, limits, &mut stats),
            // Round 0 is where infeasible sizes show (the first active set
            // already conflicts); the max-margin problem decides those in a
            // third of the QP's iterations. Later rounds use the QP until it
            // fails once: on the dense data it failed every round, so going
            // on trying it only doubled the time.
            Objective::MinNorm if round == 0 || !qp_converges => qp::decide(&rows, limits, &mut stats),
            Objective::MinNorm => match qp::min_norm(&rows, limits, &mut stats) {
                Some(z) => Outcome::Point(z),
                None => {
                    qp_converges = false;
                    qp::decide(&rows, limits, &mut stats)
                }
            },
        };
        let z = match outcome {
            Outcome::Point(z) => z,
            Outcome::Infeasible => {
                result.status = SplitStatus::Infeasible;
                break;
            }
            Outcome::Undecided(s) => {
                result.status = s.into();
                break;
            }
        };
        let check = check_point(prep, &z, np);
        let mut cert_point = None;
        if check.violations.is_empty() && check.grid_violations.is_empty() {
            // Samples and grid pass: prove Q > 0 on the whole box.
            let q = Poly { indices: prep.indices[..nq].to_vec(), coeffs: z[np..].to_vec() };
            let pos = certify(prep.basis, &q, prep.dim, qs.pole_cells);
            match &pos {
                Positivity::Proven { .. } => {}
                Positivity::Witness { at, .. } => cert_point = Some(at.clone()),
                Positivity::Unresolved { at, .. } => cert_point = Some(vec![at.clone()]),
            }
            result.positivity = Some(pos);
        }
        if let Some(points) = cert_point {
            // Points where Q is (nearly) non-positive between grid points:
            // they join the pole rows.
            let degs = max_degrees(&prep.indices, prep.dim);
            let mut added = 0;
            for at in points {
                if cert_rows.contains(&at) {
                    continue;
                }
                let t = Tables::new(prep.basis, &at, &degs);
                let vals: Vec<f64> = prep.indices.iter().map(|k| t.term(k)).collect();
                push_grid(&mut rows, &mut r, &vals);
                cert_rows.push(at);
                added += 1;
            }
            if added == 0 {
                result.status = SplitStatus::PoleUnproven;
                break;
            }
            continue;
        }
        if check.violations.is_empty() && check.grid_violations.is_empty() {
            let c = check;
            result.eval_condition = c.eval_condition;
            result.status = if c.eval_condition <= MAX_EVAL_CONDITION {
                SplitStatus::Feasible
            } else {
                SplitStatus::IllConditioned
            };
            result.linf = c.linf;
            result.l2 = c.l2;
            result.q_min_rel = c.q_min_rel;
            let (a, b) = z.split_at(np);
            result.coeffs = Some((a.to_vec(), b.to_vec()));
            break;
        }
        viol = check.violations;
        gviol = check.grid_violations;
        // Grow the active set with the worst new rows.
        viol.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        let mut added = 0;
        for &(_, i, upper) in viol.iter() {
            if added >= qs.batch {
                break;
            }
            let flag = if upper { &mut upper_in[i] } else { &mut lower_in[i] };
            if !*flag {
                *flag = true;
                push_sample(&mut rows, &mut r, i, upper);
                added += 1;
            }
        }
        gviol.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        let mut gadded = 0;
        for &(_, g) in gviol.iter() {
            if gadded >= POLE_BATCH {
                break;
            }
            if !grid_in[g] {
                grid_in[g] = true;
                push_grid(&mut rows, &mut r, &prep.pole_fine[g * k..(g + 1) * k]);
                gadded += 1;
            }
        }
        if added + gadded == 0 {
            // Every violated row is already active: the solver's point does
            // not satisfy its own constraints.
            result.status = SplitStatus::Inaccurate;
            break;
        }
    }
    result.qps = stats.solves;
    result.iterations = stats.iterations;
    result.active_rows = rows.len();
    result.seconds = start.elapsed().as_secs_f64();
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratbrdf_eval::basis::multi_indices;

    fn prepared() -> Prepared {
        // Samples along the second axis near u = 1, where B_1 = u ~ 1.
        let x: Vec<f64> = (0..20).flat_map(|i| [0.5, 0.9 + 0.005 * i as f64, 0.0]).collect();
        let y = vec![1.0; 20];
        let lo = vec![0.5; 20];
        let hi = vec![1.5; 20];
        let idx = multi_indices(3, &[0, 4, 0], false, 3).unwrap();
        let qs = QpSettings { pole_grid: 3, verify_grid: 3, ..QpSettings::default() };
        Prepared::new(Parametrization::Native, Basis::Monomial, Prefactor::None, x, y, lo, hi, vec![0, 4, 0], idx, &qs)
    }

    #[test]
    fn condition_of_a_benign_point_is_small() {
        let p = prepared();
        // P = 1, Q = 1.
        let c = check_point(&p, &[1.0, 0.0, 1.0], 2);
        assert!(c.violations.is_empty());
        assert!(c.eval_condition <= 2.0 + 1e-12, "{}", c.eval_condition);
    }

    #[test]
    fn cancelling_coefficients_are_ill_conditioned() {
        let p = prepared();
        // P = 1e12 (1 - u) + u ~ 1 near u = 1: huge terms cancelling.
        let a = [1e12, -1e12 + 1.0];
        let c = check_point(&p, &[a[0], a[1], 1.0], 2);
        assert!(c.eval_condition > MAX_EVAL_CONDITION, "{}", c.eval_condition);
    }
}
