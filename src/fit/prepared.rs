//! One channel ready to fit: the domain box, the prefactor and the basis
//! evaluated at every sample, and the basis on the pole grids. Built once
//! per channel; nothing in it depends on the split `(np, nq)`.

use super::settings::QpSettings;
use ratbrdf_eval::basis::{max_degrees, Tables};
use ratbrdf_eval::{Basis, DomainMap, Parametrization, Prefactor};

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
    /// Whether a fit must also have `P >= 0` on the whole box (so `f >= 0`):
    /// the numerator is then checked on the verification grid, certified
    /// like `Q` (`fit::poles`), and held up by rows where it dips. The
    /// pipeline sets it from [`super::FitSettings::proves_nonneg`] (positive
    /// segments, the default); `false` from [`Prepared::new`].
    pub nonneg: bool,
    /// Outlier budget `K` (docs/method.md section 9): a split's fit may
    /// leave at most this many samples outside their segments, chosen by
    /// the L1 selection of `fit::split`. 0 (the default of
    /// [`Prepared::new`]): every sample inside. The pipeline sets it from
    /// [`super::FitSettings::max_outliers`].
    pub max_outliers: usize,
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
            nonneg: false,
            max_outliers: 0,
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

    pub(crate) fn k(&self) -> usize {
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
