//! The active set of one split ([`ActiveSet`]): the constraint rows handed
//! to the solver and where each came from (a sample side, a pole-grid
//! point, a certificate witness); its first rows, how it grows from a
//! check (the worst rows first, the rest spread over the box), how rows
//! that do not bind leave it, and the rows it hands a neighbour.

use super::check::{check_point, envelope, relative_width, Check, RowNorms, POLE_BATCH};
use super::outcome::{SplitResult, SplitStatus, WarmStart};
use crate::fit::poles::{certify, descend, Positivity};
use crate::fit::prepared::{Prepared, RowScratch};
use crate::fit::qp::{self, Rows};
use crate::fit::settings::QpSettings;
use crate::fit::tolerances::{NONNEG_MARGIN, POLE_MARGIN, SAMPLE_MARGIN};
use ratbrdf_eval::basis::Tables;
use ratbrdf_eval::Poly;

/// A row leaves the working set when the solver's point satisfies it with
/// this much room beyond its margin (`row . z >= (1 + PRUNE_SLACK) m`):
/// such a row does not bind at that optimum. 1 (twice the margin) keeps
/// rows that are nearly binding, whose removal would only bring them back
/// a round later.
pub(super) const PRUNE_SLACK: f64 = 1.0;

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
pub(super) const SPREAD_BINS: usize = 8;

/// A batch's first `1 / WORST_SHARE` are the most violated sides as they
/// are, before the spread ones: where the fit is worst (a retro peak)
/// needs several rows at once. With every side spread, the split 19/29 of
/// the yellow dense `N = 48` at dt 1.0 took 10 rounds instead of 6
/// (0.68-0.72 s instead of 0.50-0.53 s); with the worst quarter kept, 6
/// rounds, and the 47 splits gained as much as with every side spread
/// (412 rounds against 407).
pub(super) const WORST_SHARE: usize = 4;

/// Orders violated sample sides `(violation, sample, upper)` for a batch
/// of `batch`: most violated first (ties by sample, then side); after the
/// first `batch / WORST_SHARE`, the rest spread over the domain
/// ([`spread_by_cell`]). Deterministic: the cells depend only on the
/// samples' coordinates.
pub(super) fn batch_order(u: &[f64], dim: usize, viol: &mut Vec<(f64, usize, bool)>, batch: usize) {
    viol.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    spread_by_cell(u, dim, viol, batch / WORST_SHARE, |v| v.1);
}

/// Keeps the first `keep` of `items` (most violated first) where they are
/// and sorts the rest again, stably, by their rank within their cell of a
/// [`SPREAD_BINS`]-per-dimension grid over the mapped box, so that each
/// cell gives its most violated item before any cell gives its second.
/// `point(item)` is the item's point in `u` (row-major, `dim` per point).
pub(super) fn spread_by_cell<T>(u: &[f64], dim: usize, items: &mut Vec<T>, keep: usize, point: impl Fn(&T) -> usize) {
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
pub(super) fn spread_cell(u: &[f64], dim: usize, i: usize) -> usize {
    u[i * dim..(i + 1) * dim].iter().fold(0usize, |c, &x| {
        let b = ((x + 1.0) * 0.5 * SPREAD_BINS as f64).clamp(0.0, (SPREAD_BINS - 1) as f64) as usize;
        c * SPREAD_BINS + b
    })
}

/// Initial active set: `count` samples evenly spread over the data order
/// (the files are ordered by incidence, then by the view grid), plus the
/// largest values, which decide most of the fit. Computed once per
/// prepared channel and count (every split of a search starts from it;
/// on a MERL file's 1.46 M samples the sort by value took 0.15 s a split,
/// over half the search) and copied from there.
pub(super) fn initial_samples(prep: &Prepared, count: usize) -> Vec<usize> {
    match prep.initial.get() {
        Some((c, v)) if *c == count => v.clone(),
        _ => {
            let v = compute_initial_samples(prep, count);
            // The first count asked for is kept (a search asks for one).
            let _ = prep.initial.set((count, v.clone()));
            v
        }
    }
}

/// [`initial_samples`] without the cache. The largest values are the
/// first `count / 10` (at least 1) in the order (value descending, index
/// ascending), a total order, so a selection finds the same set as a sort.
fn compute_initial_samples(prep: &Prepared, count: usize) -> Vec<usize> {
    let n = prep.len();
    let mut chosen = vec![false; n];
    let step = (n as f64 / count.max(1) as f64).max(1.0);
    let mut f = 0.0;
    while (f as usize) < n {
        chosen[f as usize] = true;
        f += step;
    }
    let top = (count / 10).max(1).min(n);
    let mut by_value: Vec<usize> = (0..n).collect();
    let order = |a: &usize, b: &usize| prep.y[*b].total_cmp(&prep.y[*a]).then(a.cmp(b));
    if top < n {
        by_value.select_nth_unstable_by(top, order);
    }
    for &i in &by_value[..top] {
        chosen[i] = true;
    }
    (0..n).filter(|&i| chosen[i]).collect()
}

/// What one round's check of the solver's point concluded.
pub(super) enum RoundEnd {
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
pub(super) enum Origin {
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
pub(super) struct RowState {
    pub(super) active: bool,
    pub(super) removed: bool,
}

/// The active set of one split: the constraint rows handed to the solver
/// and which samples, grid points and certificate witnesses they came from.
pub(super) struct ActiveSet<'a> {
    pub(super) prep: &'a Prepared,
    pub(super) np: usize,
    pub(super) nq: usize,
    pub(super) rows: Rows,
    /// Origin of each row of `rows`.
    pub(super) origins: Vec<Origin>,
    pub(super) upper: Vec<RowState>,
    pub(super) lower: Vec<RowState>,
    pub(super) coarse: Vec<RowState>,
    pub(super) fine: Vec<RowState>,
    /// Certificate witnesses (points in `u`) and their state.
    pub(super) witnesses: Vec<(Vec<f64>, RowState)>,
    /// Numerator rows on the fine grid, and the numerator certificate's
    /// witnesses (with [`Prepared::nonneg`]).
    pub(super) num_fine: Vec<RowState>,
    pub(super) num_witnesses: Vec<(Vec<f64>, RowState)>,
    /// Highest degree per dimension of the prepared terms (for witness rows).
    pub(super) degs: Vec<usize>,
    /// Scratch row of length `np + nq`.
    pub(super) r: Vec<f64>,
    /// Scratch for the sample rows a [`Prepared`] computes on demand.
    pub(super) scratch: RowScratch,
    /// The row norms of the checks of this split's points.
    pub(super) norms: RowNorms,
    /// Samples excluded by an outlier budget (empty: none): their rows hold
    /// them inside the [`envelope`] `env` instead of their segments.
    pub(super) skip: Vec<bool>,
    pub(super) env: (f64, f64),
    /// Whether certificate witnesses join with their [`descend`]ed points
    /// too: set for the L2 steps (`L2Polish`), whose rows decide the fit's
    /// error but no verdict, and in the decision loop once it has had
    /// [`DEEPEN_AFTER_WITNESS_ROUNDS`](super::exact::DEEPEN_AFTER_WITNESS_ROUNDS) witness rounds (see
    /// `ActiveSet::deepened`).
    pub(super) deepen_witnesses: bool,
}

impl<'a> ActiveSet<'a> {
    /// Round 0's rows: both sides of a spread subset of samples and every
    /// coarse pole-grid point.
    pub(super) fn seed(prep: &'a Prepared, np: usize, nq: usize, qs: &QpSettings, skip: Vec<bool>) -> Self {
        Self::with_samples(prep, np, nq, qs, skip, &initial_samples(prep, qs.initial_active))
    }

    /// Every coarse pole-grid point and no sample: the start of the best-L2
    /// fit ([`super::best::best_l2`]), whose band rows join only where a
    /// step leaves its segment.
    pub(super) fn grid_only(prep: &'a Prepared, np: usize, nq: usize, qs: &QpSettings) -> Self {
        Self::with_samples(prep, np, nq, qs, vec![], &[])
    }

    /// Both sides of the samples `samples`, then every coarse pole-grid point.
    fn with_samples(
        prep: &'a Prepared,
        np: usize,
        nq: usize,
        qs: &QpSettings,
        skip: Vec<bool>,
        samples: &[usize],
    ) -> Self {
        let lifted = qs.lifted_rows;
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
            scratch: RowScratch::default(),
            norms: RowNorms::new(np, nq),
            env: if skip.is_empty() { (0.0, 0.0) } else { envelope(prep) },
            deepen_witnesses: false,
            skip,
        };
        set.rows.lift = (lifted && np + nq >= qp::LIFT_MIN_COLUMNS)
            .then(|| qp::Lift::new(&prep.p_indices[..np], &prep.q_indices[..nq], prep.lift_coordinate, prep.basis))
            .flatten()
            .map(std::sync::Arc::new);
        for &i in samples {
            set.add(Origin::Sample { i, upper: true });
            set.add(Origin::Sample { i, upper: false });
        }
        for g in 0..set.coarse.len() {
            set.add(Origin::Coarse(g));
        }
        set
    }

    pub(super) fn state(&mut self, o: Origin) -> &mut RowState {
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
    pub(super) fn add(&mut self, o: Origin) -> bool {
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
                let key = prep.sample_u[i * prep.dim + prep.lift_coordinate];
                let mut scratch = std::mem::take(&mut self.scratch);
                let (prow, qrow) = prep.rows(i, np, nq, &mut scratch);
                if !bound.is_finite() {
                    // An unbounded side (no tolerance): the row's limit as
                    // the bound grows, `Q(x_i) > 0`, a pole row at the sample.
                    let pushed = self.push_pole_values(qrow, key);
                    self.scratch = scratch;
                    return self.mark_added(o, pushed);
                }
                for (rj, bj) in self.r[..np].iter_mut().zip(prow) {
                    *rj = s * prep.c[i] * bj;
                }
                for (rj, bj) in self.r[np..np + nq].iter_mut().zip(qrow) {
                    *rj = -s * bound * bj;
                }
                self.scratch = scratch;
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
        self.mark_added(o, pushed)
    }

    /// Records that the row of `o` was offered: active, and an origin when
    /// `pushed`. A row of norm 0 constrains nothing; it counts as active so
    /// that it is not offered again.
    fn mark_added(&mut self, o: Origin, pushed: bool) -> bool {
        self.state(o).active = true;
        if pushed {
            self.origins.push(o);
        }
        true
    }

    /// The lifting coordinate ([`qp::Lift`]) of fine-grid point `g`.
    pub(super) fn fine_key(&self, g: usize) -> f64 {
        self.prep.pole_fine_u[g * self.prep.dim + self.prep.lift_coordinate]
    }

    /// `Q(g) >= m |B_q(g)|` for basis values `vals` at a point `g` whose
    /// lifting coordinate is `key`.
    pub(super) fn push_pole_values(&mut self, vals: &[f64], key: f64) -> bool {
        let np = self.np;
        self.r[..np].iter_mut().for_each(|v| *v = 0.0);
        self.r[np..].copy_from_slice(&vals[..self.nq]);
        self.rows.push_keyed(&self.r, POLE_MARGIN, key)
    }

    /// `P(g) >= m |B_p(g)|` for basis values `vals` at a point `g` whose
    /// lifting coordinate is `key`.
    pub(super) fn push_num_values(&mut self, vals: &[f64], key: f64) -> bool {
        let np = self.np;
        self.r[..np].copy_from_slice(&vals[..np]);
        self.r[np..].iter_mut().for_each(|v| *v = 0.0);
        self.rows.push_keyed(&self.r, NONNEG_MARGIN, key)
    }

    /// The certificate of `poly > 0` within `cells`, and the points to add
    /// as rows if it is not proven: its witnesses, or the lowest point of
    /// an unresolved search, [`ActiveSet::deepened`].
    pub(super) fn certify_points(&self, poly: &Poly, cells: usize) -> (Positivity, Option<Vec<Vec<f64>>>) {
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
    /// ([`DEEPEN_AFTER_WITNESS_ROUNDS`](super::exact::DEEPEN_AFTER_WITNESS_ROUNDS)) they keep it.
    pub(super) fn deepened(&self, mut points: Vec<Vec<f64>>, poly: &Poly) -> Vec<Vec<f64>> {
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
    pub(super) fn add_witnesses(&mut self, points: Vec<Vec<f64>>) -> usize {
        self.add_points(points, false)
    }

    /// Adds witnesses of a certificate as rows: of `Q > 0` (pole rows) or,
    /// with `numerator`, of `P >= 0`. Returns how many were added.
    pub(super) fn add_points(&mut self, points: Vec<Vec<f64>>, numerator: bool) -> usize {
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
    pub(super) fn grow(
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
    pub(super) fn add_grid(&mut self, mut viol: Vec<(f64, usize)>, origin: fn(usize) -> Origin) -> usize {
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
    /// [`SCREEN_PRUNE_SLACK`](super::exact::SCREEN_PRUNE_SLACK)) and were never removed before; returns how
    /// many. Called only after a round whose optimum strictly improved on
    /// the previous round's: a witness round (every sample fitted), or a
    /// round that added samples to a large working set or was screened
    /// (see `docs/method.md`, section 6). Removing rows that do not
    /// bind at an optimum leaves it optimal, so the optimum stays monotone
    /// over the rounds, and since a row is removed at most once the loop
    /// still ends. An infeasible verdict stays a certificate: the rows are a
    /// subset of the full problem's whatever was removed.
    pub(super) fn prune(&mut self, z: &[f64], slack: f64) -> usize {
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
    pub(super) fn add_warm(&mut self, w: &WarmStart) {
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
    pub(super) fn warm_start(&self) -> WarmStart {
        self.warm_start_of(|_| true)
    }

    /// The rows of [`ActiveSet::warm_start`] with `keep(row)`.
    pub(super) fn warm_start_of(&self, keep: impl Fn(usize) -> bool) -> WarmStart {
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

    pub(super) fn state_of(&self, o: Origin) -> RowState {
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
    pub(super) fn check_and_grow(&mut self, z: &[f64], qs: &QpSettings, result: &mut SplitResult) -> RoundEnd {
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

/// `skip` as a mask over `n` samples: true at the listed indices.
pub(super) fn mask(n: usize, list: &[usize]) -> Vec<bool> {
    let mut m = vec![false; n];
    for &i in list {
        if i < n {
            m[i] = true;
        }
    }
    m
}
