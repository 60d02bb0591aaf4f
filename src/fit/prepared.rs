//! One channel ready to fit: the domain box, the prefactor and the basis
//! evaluated at every sample, and the basis on the pole grids. Built once
//! per channel; nothing in it depends on the split `(np, nq)`.
//!
//! The basis values at the samples (the design matrix) are stored when
//! they take at most [`DESIGN_BUDGET_BYTES`]; above that (a MERL file's
//! 1.46 M samples at 99 terms would take 1.15 GB) each row is computed
//! when it is read, by the same arithmetic from the stored `u`
//! coordinates, so that every value is bitwise the one the table would
//! hold: read rows with [`Prepared::rows`] and a [`RowScratch`].

use super::settings::QpSettings;
use ratbrdf_eval::basis::{max_degrees, Tables};
use ratbrdf_eval::{Basis, DomainMap, Parametrization, Prefactor};
use std::sync::OnceLock;

/// Largest design matrix (basis values at every sample, 8 bytes a value)
/// that [`Prepared`] stores; a larger one is computed row by row when
/// read. 256 MiB keeps every shared dense file (79,707 samples at 99
/// terms: 63 MB; sparse dictionaries of 2 x 120 terms: 153 MB) on the
/// stored table, and takes a MERL file (1,458,000 samples at 99 terms,
/// 1.15 GB) off it.
pub const DESIGN_BUDGET_BYTES: usize = 256 << 20;

/// Scratch space for the rows a [`Prepared`] computes on demand (see
/// [`Prepared::rows`]); one per loop, reused for every sample.
#[derive(Clone, Debug, Default)]
pub struct RowScratch(Vec<f64>);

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
    /// The numerator's multi-indices in its family's order: a split with
    /// `np` numerator coefficients uses the first `np`.
    pub p_indices: Vec<Vec<u32>>,
    /// The denominator's, likewise (the same list unless the term families
    /// of `P` and `Q` differ).
    pub q_indices: Vec<Vec<u32>>,
    /// Length of a row of [`Prepared::design`] and of the grids: `P`'s
    /// values, then `Q`'s when their orders differ.
    stride: usize,
    /// Where `Q`'s values start in a row (0 when `P` and `Q` share one order).
    q_off: usize,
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
    /// Basis values at the samples, row-major, rows of the private stride
    /// (read them with [`Prepared::rows`]); empty when the table would
    /// exceed [`DESIGN_BUDGET_BYTES`] and rows are computed when read.
    pub design: Vec<f64>,
    /// Coarse pole grid: basis values, rows as in `design`.
    pub pole_coarse: Vec<f64>,
    /// Verification grid: basis values, rows as in `design`.
    pub pole_fine: Vec<f64>,
    /// Verification grid points in `u` coordinates, row-major.
    pub pole_fine_u: Vec<f64>,
    /// Coarse pole-grid points in `u` coordinates, row-major.
    pub pole_coarse_u: Vec<f64>,
    /// The samples in `u` coordinates (the basis' `[-1, 1]` box), row-major.
    pub sample_u: Vec<f64>,
    /// The coordinate with the fewest distinct sample values (the
    /// incidence of a goniophotometer's few light positions): the one the
    /// QP's rows are lifted along (`fit::qp::Lift`).
    pub lift_coordinate: usize,
    /// Points per dimension of the coarse and the verification grid.
    grids: (usize, usize),
    /// Per-dimension highest degree of the row's terms (`P`'s and `Q`'s),
    /// the tables a row is computed from.
    row_degs: Vec<usize>,
    /// Whether [`Prepared::design`] holds the rows (else they are computed).
    stored: bool,
    /// The initial active samples of a split for a given count
    /// (`fit::split`), computed at the first split and shared by the others.
    pub(crate) initial: OnceLock<(usize, Vec<usize>)>,
    /// Whether a fit must also have `P >= 0` on the whole box (so `f >= 0`):
    /// the numerator is then checked on the verification grid, certified
    /// like `Q` (`fit::poles`), and held up by rows where it dips. The
    /// pipeline sets it from [`super::FitSettings::proves_nonneg`] (positive
    /// segments, the default); `false` from [`Prepared::new`].
    pub nonneg: bool,
    /// Outlier budget `K` (docs/method.md section 9): a split's fit may
    /// leave at most this many samples outside their segments, chosen by
    /// the selection of `fit::split` (suspects, certificates, L1). 0 (the default of
    /// [`Prepared::new`]): every sample inside. The pipeline sets it from
    /// [`super::FitSettings::max_outliers`].
    pub max_outliers: usize,
    /// With an outlier budget: per sample, its deviation from the local
    /// linear fit through its nearest neighbours
    /// ([`noise_widths`](super::noise_widths) with the default
    /// [`NoiseWidth`](super::NoiseWidth), factor 1), which ranks the
    /// samples the budget leaves out first. Empty (the default of
    /// [`Prepared::new`]): no sample is suspect, the selection starts from
    /// the certificates. The pipeline sets it with the budget.
    pub outlier_deviation: Vec<f64>,
}

/// The term lists of a channel: `P`'s and `Q`'s multi-indices in their
/// families' orders, and the dimensions whose domain interval is centred on
/// 0 (those where a family keeps only even degrees, so that the fitted
/// function is even in that coordinate).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct TermLists {
    /// Numerator terms, in order.
    pub p: Vec<Vec<u32>>,
    /// Denominator terms, in order.
    pub q: Vec<Vec<u32>>,
    /// Dimensions whose domain interval becomes `[-m, m]`, `m` the largest
    /// sample magnitude there.
    pub centred: Vec<usize>,
}

impl TermLists {
    /// One list for both polynomials, nothing centred.
    pub fn shared(indices: Vec<Vec<u32>>) -> TermLists {
        TermLists { p: indices.clone(), q: indices, centred: vec![] }
    }
}

impl Prepared {
    /// Builds the design matrices with one term list for `P` and `Q`. `x`
    /// are the fitting coordinates.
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
        Prepared::with_terms(param, basis, prefactor, x, y, lo, hi, caps, TermLists::shared(indices), qp)
    }

    /// Builds the design matrices for the given term lists.
    #[allow(clippy::too_many_arguments)]
    pub fn with_terms(
        param: Parametrization,
        basis: Basis,
        prefactor: Prefactor,
        x: Vec<f64>,
        y: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
        caps: Vec<usize>,
        terms: TermLists,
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
        for &j in &terms.centred {
            if j < dim {
                let m = min[j].abs().max(max[j].abs());
                (min[j], max[j]) = (-m, m);
            }
        }
        let domain = DomainMap { min, max };
        let mut prep = Prepared {
            param,
            basis,
            prefactor,
            dim,
            domain,
            caps,
            p_indices: vec![],
            q_indices: vec![],
            stride: 0,
            q_off: 0,
            y,
            lo,
            hi,
            c: vec![],
            x,
            design: vec![],
            pole_coarse: vec![],
            pole_fine: vec![],
            pole_fine_u: vec![],
            pole_coarse_u: vec![],
            sample_u: vec![],
            lift_coordinate: 0,
            grids: (qp.pole_grid, qp.verify_grid),
            row_degs: vec![],
            stored: true,
            initial: OnceLock::new(),
            nonneg: false,
            max_outliers: 0,
            outlier_deviation: vec![],
        };
        prep.tabulate(terms.p, terms.q);
        prep
    }

    /// This channel with other term lists: the same samples, segments,
    /// domain box (`terms.centred` is not applied again) and grids.
    pub fn with_term_lists(&self, terms: TermLists) -> Prepared {
        // Field by field: the tables are rebuilt, not cloned and dropped.
        let mut prep = Prepared {
            param: self.param,
            basis: self.basis,
            prefactor: self.prefactor,
            dim: self.dim,
            domain: self.domain.clone(),
            caps: self.caps.clone(),
            p_indices: vec![],
            q_indices: vec![],
            stride: 0,
            q_off: 0,
            y: self.y.clone(),
            lo: self.lo.clone(),
            hi: self.hi.clone(),
            c: vec![],
            x: self.x.clone(),
            design: vec![],
            pole_coarse: vec![],
            pole_fine: vec![],
            pole_fine_u: vec![],
            pole_coarse_u: vec![],
            sample_u: vec![],
            lift_coordinate: 0,
            grids: self.grids,
            row_degs: vec![],
            stored: true,
            initial: OnceLock::new(),
            nonneg: self.nonneg,
            max_outliers: self.max_outliers,
            outlier_deviation: self.outlier_deviation.clone(),
        };
        prep.tabulate(terms.p, terms.q);
        prep
    }

    /// Fills the prefactor, the design matrix and the grids for the lists.
    fn tabulate(&mut self, p_indices: Vec<Vec<u32>>, q_indices: Vec<Vec<u32>>) {
        let (dim, n, basis, prefactor, param) = (self.dim, self.y.len(), self.basis, self.prefactor, self.param);
        let (x, domain) = (&self.x, &self.domain);
        let shared = p_indices == q_indices;
        let (stride, q_off) =
            if shared { (p_indices.len(), 0) } else { (p_indices.len() + q_indices.len(), p_indices.len()) };
        // Both orders laid out in one row: P's terms, then Q's unless shared.
        let row_terms: Vec<Vec<u32>> =
            if shared { p_indices.clone() } else { p_indices.iter().chain(&q_indices).cloned().collect() };
        let degs = max_degrees(&row_terms, dim);
        let k = stride;
        let stored = n.saturating_mul(k).saturating_mul(std::mem::size_of::<f64>()) <= DESIGN_BUDGET_BYTES;
        let mut design = vec![0.0; if stored { n * k } else { 0 }];
        let mut c = vec![0.0; n];
        let mut u = vec![0.0; dim];
        let mut sample_u = vec![0.0; n * dim];
        for i in 0..n {
            let xi = &x[i * dim..(i + 1) * dim];
            domain.to_unit(xi, &mut u);
            sample_u[i * dim..(i + 1) * dim].copy_from_slice(&u);
            if stored {
                let t = Tables::new(basis, &u, &degs);
                for (kk, idx) in row_terms.iter().enumerate() {
                    design[i * k + kk] = t.term(idx);
                }
            }
            c[i] = prefactor.value(&param.to_dirs(xi));
        }
        let grid = |m: usize| -> (Vec<f64>, Vec<f64>) {
            let pts = grid_points(dim, m);
            let g = pts.len() / dim;
            let mut vals = vec![0.0; g * k];
            for p in 0..g {
                let t = Tables::new(basis, &pts[p * dim..(p + 1) * dim], &degs);
                for (kk, idx) in row_terms.iter().enumerate() {
                    vals[p * k + kk] = t.term(idx);
                }
            }
            (vals, pts)
        };
        let (pole_coarse, pole_coarse_u) = grid(self.grids.0);
        let (pole_fine, pole_fine_u) = grid(self.grids.1);
        let distinct = |d: usize| {
            let mut v: Vec<u64> = sample_u.chunks_exact(dim.max(1)).map(|p| p[d].to_bits()).collect();
            v.sort_unstable();
            v.dedup();
            v.len()
        };
        self.lift_coordinate = (0..dim).min_by_key(|&d| (distinct(d), d)).unwrap_or(0);
        (self.row_degs, self.stored) = (degs, stored);
        (self.p_indices, self.q_indices, self.stride, self.q_off) = (p_indices, q_indices, stride, q_off);
        (self.design, self.c, self.pole_coarse, self.pole_fine, self.pole_fine_u) =
            (design, c, pole_coarse, pole_fine, pole_fine_u);
        (self.pole_coarse_u, self.sample_u) = (pole_coarse_u, sample_u);
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// Numerator terms available (the largest `np`).
    pub fn kp(&self) -> usize {
        self.p_indices.len()
    }

    /// Denominator terms available (the largest `nq`).
    pub fn kq(&self) -> usize {
        self.q_indices.len()
    }

    /// The numerator's basis values in row `r` of a row-major table laid
    /// out like [`Prepared::design`].
    #[inline]
    fn p_part<'t>(&self, table: &'t [f64], r: usize) -> &'t [f64] {
        &table[r * self.stride..r * self.stride + self.kp()]
    }

    /// The denominator's, likewise.
    #[inline]
    fn q_part<'t>(&self, table: &'t [f64], r: usize) -> &'t [f64] {
        let s = r * self.stride + self.q_off;
        &table[s..s + self.kq()]
    }

    /// Whether the design matrix is stored ([`DESIGN_BUDGET_BYTES`]); when
    /// not, [`Prepared::rows`] computes each row it is asked for.
    pub fn rows_stored(&self) -> bool {
        self.stored
    }

    /// This channel with its sample rows computed on demand whatever the
    /// table's size: the tests compare both paths.
    #[cfg(test)]
    pub(crate) fn with_rows_on_demand(&self) -> Prepared {
        Prepared { design: vec![], stored: false, ..self.clone() }
    }

    /// `P`'s first `np` and `Q`'s first `nq` basis values at sample `i`,
    /// in their term orders: slices of the stored table, or computed into
    /// `scratch` (bitwise the same values) when the table is not stored.
    #[inline]
    pub fn rows<'s>(&'s self, i: usize, np: usize, nq: usize, scratch: &'s mut RowScratch) -> (&'s [f64], &'s [f64]) {
        if self.stored {
            return (&self.p_part(&self.design, i)[..np], &self.q_part(&self.design, i)[..nq]);
        }
        let t = Tables::new(self.basis, &self.sample_u[i * self.dim..(i + 1) * self.dim], &self.row_degs);
        let buf = &mut scratch.0;
        buf.clear();
        if self.q_off == 0 && nq <= self.kp() {
            // One term order for both: the table's row holds each value once.
            buf.extend(self.p_indices[..np.max(nq)].iter().map(|k| t.term(k)));
            let buf = &scratch.0;
            (&buf[..np], &buf[..nq])
        } else {
            buf.extend(self.p_indices[..np].iter().map(|k| t.term(k)));
            buf.extend(self.q_indices[..nq].iter().map(|k| t.term(k)));
            let buf = &scratch.0;
            (&buf[..np], &buf[np..np + nq])
        }
    }

    /// Number of coarse pole-grid points.
    pub fn coarse_len(&self) -> usize {
        self.pole_coarse.len() / self.stride.max(1)
    }

    /// Number of verification-grid points.
    pub fn fine_len(&self) -> usize {
        self.pole_fine.len() / self.stride.max(1)
    }

    /// `Q`'s basis values at coarse grid point `g`.
    #[inline]
    pub fn coarse_q(&self, g: usize) -> &[f64] {
        self.q_part(&self.pole_coarse, g)
    }

    /// `Q`'s basis values at verification grid point `g`.
    #[inline]
    pub fn fine_q(&self, g: usize) -> &[f64] {
        self.q_part(&self.pole_fine, g)
    }

    /// `P`'s basis values at verification grid point `g`.
    #[inline]
    pub fn fine_p(&self, g: usize) -> &[f64] {
        self.p_part(&self.pole_fine, g)
    }

    /// Per-dimension highest degree of either term list.
    pub fn degrees(&self) -> Vec<usize> {
        let (p, q) = (max_degrees(&self.p_indices, self.dim), max_degrees(&self.q_indices, self.dim));
        p.iter().zip(&q).map(|(a, b)| *a.max(b)).collect()
    }

    /// The fit `f = c P / Q` of coefficients `a`, `b` at sample `i`, and how
    /// far it lies outside the sample's segment: `lo - f` or `f - hi`,
    /// positive outside, at most 0 inside, infinite where `Q <= 0` (or is
    /// NaN) at the sample.
    pub fn outside(&self, i: usize, a: &[f64], b: &[f64]) -> (f64, f64) {
        self.outside_with(i, a, b, &mut RowScratch::default())
    }

    /// [`Prepared::outside`] with the caller's scratch, for loops over samples.
    pub fn outside_with(&self, i: usize, a: &[f64], b: &[f64], scratch: &mut RowScratch) -> (f64, f64) {
        let (p, q) = self.parts_with(i, a, b, scratch);
        let f = p / q;
        let distance = if !(q > 0.0) { f64::INFINITY } else { (self.lo[i] - f).max(f - self.hi[i]) };
        (f, distance)
    }

    /// `(c P, Q)` at sample `i` for coefficients `a` (len np), `b` (len nq),
    /// summed in the same order as the model evaluator.
    pub fn parts(&self, i: usize, a: &[f64], b: &[f64]) -> (f64, f64) {
        self.parts_with(i, a, b, &mut RowScratch::default())
    }

    /// [`Prepared::parts`] with the caller's scratch, for loops over samples.
    #[inline]
    pub fn parts_with(&self, i: usize, a: &[f64], b: &[f64], scratch: &mut RowScratch) -> (f64, f64) {
        let (prow, qrow) = self.rows(i, a.len(), b.len(), scratch);
        let mut p = 0.0;
        for (ak, bk) in a.iter().zip(prow) {
            p += ak * bk;
        }
        let mut q = 0.0;
        for (bk, rk) in b.iter().zip(qrow) {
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
