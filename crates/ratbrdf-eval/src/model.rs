//! Rational BRDF models and their evaluation.
//!
//! A model holds, for each output channel, `f(x) = c(x) P(u) / Q(u)`:
//!
//! * `x` are the coordinates of the fitting [`Parametrization`];
//! * `u = 2 (x - min) / (max - min) - 1` maps the fitting domain box to
//!   `[-1, 1]^d` ([`DomainMap`]); evaluation **clamps** `u` to that box, so a
//!   renderer that queries a direction outside the fitted domain gets the value
//!   at the nearest point of the box, where the denominator was verified
//!   positive, and never a pole;
//! * `P`, `Q` are tensor-product polynomials in a [`Basis`] (see
//!   [`crate::basis`]);
//! * `c(x)` is the [`Prefactor`], a cosine factor on the numerator.
//!
//! The same code serves the fitting engine (which calls
//! [`Model::eval_coords`]) and renderers (which call [`Model::eval`] with
//! directions): evaluation is identical by construction.
//!
//! # Renderer convention
//! [`Model::eval`] returns the BRDF value `f_r(wi, wo)` (pbrt-v4's
//! convention); [`Model::eval_cos`] returns `f_r * cos(theta_o)` (Mitsuba's
//! measured BSDF convention), with `cos(theta_o) = wo.z`. The fitted function
//! itself is what the data held ([`Model::output`]): when the data were
//! `f_r cos(theta_v)` ([`OutputUnit::InvSteradianCosineFactor`]), `eval`
//! divides that cosine out and `eval_cos` returns the fitted value as is.
//! [`Model::eval_coords`] always returns the fitted function.
//! Directions are unit vectors in the local shading frame (normal `+z`),
//! `wi` the light direction, `wo` the view direction, both pointing away
//! from the surface. Directions below the surface give 0.

use crate::basis::{max_degrees, Basis, Tables, MAX_DEGREE, MAX_DIM};
use crate::param::{Dirs, Parametrization};
use serde::{Deserialize, Serialize};

/// Cosine factor multiplying the numerator: `f = c * P / Q`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Prefactor {
    /// `c = 1`.
    None,
    /// `c = cos(theta_v)`.
    CosV,
    /// `c = cos(theta_l) cos(theta_v)`: ALTA's cosine variant; makes the fit
    /// fall to zero at grazing angles. Default: the measured values of the
    /// shared data sets fall off towards grazing, and the factor lets `P/Q`
    /// stay smooth there (the paper: "a cosine multiplied by a rational
    /// function to improve the stability").
    #[default]
    CosLCosV,
}

impl Prefactor {
    /// All prefactors, in a fixed order.
    pub const ALL: [Prefactor; 3] = [Prefactor::None, Prefactor::CosV, Prefactor::CosLCosV];

    /// Name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Prefactor::None => "none",
            Prefactor::CosV => "cos-v",
            Prefactor::CosLCosV => "cos-l-cos-v",
        }
    }

    /// The factor for a direction pair (cosines clamped at 0).
    #[inline]
    pub fn value(self, d: &Dirs) -> f64 {
        match self {
            Prefactor::None => 1.0,
            Prefactor::CosV => d.v[2].max(0.0),
            Prefactor::CosLCosV => d.l[2].max(0.0) * d.v[2].max(0.0),
        }
    }
}

/// What the fitted values are, as the data file's `#PARAM_OUT` said.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OutputUnit {
    /// BRDF values `f_r` in 1/sr (ALTA `INV_STERADIAN`, and the default
    /// when the file does not say).
    #[default]
    InvSteradian,
    /// `f_r cos(theta_v)` (ALTA `INV_STERADIAN_COSINE_FACTOR`: the value is
    /// weighted by the cosine of the view direction).
    InvSteradianCosineFactor,
}

impl OutputUnit {
    /// From an ALTA `#PARAM_OUT` name (`None` for names without a unit meaning).
    pub fn from_alta_name(s: &str) -> Option<OutputUnit> {
        match s.trim().to_ascii_uppercase().as_str() {
            "INV_STERADIAN" => Some(OutputUnit::InvSteradian),
            "INV_STERADIAN_COSINE_FACTOR" => Some(OutputUnit::InvSteradianCosineFactor),
            _ => None,
        }
    }
}

/// Affine map of the fitting domain box onto `[-1, 1]^d`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DomainMap {
    /// Lower corner of the box, in the fitting parametrization.
    pub min: Vec<f64>,
    /// Upper corner of the box.
    pub max: Vec<f64>,
}

impl DomainMap {
    /// Maps `x` into `u` (clamped to `[-1, 1]`). A degenerate axis
    /// (`max == min`) maps to 0.
    #[inline]
    pub fn to_unit(&self, x: &[f64], u: &mut [f64]) {
        for j in 0..u.len() {
            let w = self.max[j] - self.min[j];
            u[j] = if w > 0.0 { (2.0 * (x[j] - self.min[j]) / w - 1.0).clamp(-1.0, 1.0) } else { 0.0 };
        }
    }

    /// Inverse of [`DomainMap::to_unit`] (no clamping).
    pub fn from_unit(&self, u: &[f64], x: &mut [f64]) {
        for j in 0..x.len() {
            x[j] = self.min[j] + 0.5 * (u[j] + 1.0) * (self.max[j] - self.min[j]);
        }
    }
}

/// One polynomial: multi-indices and their coefficients.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Poly {
    /// Multi-indices `k` (one entry per dimension), in the basis' term order.
    pub indices: Vec<Vec<u32>>,
    /// Coefficient of each multi-index.
    pub coeffs: Vec<f64>,
}

impl Poly {
    /// `sum_k coeffs[k] B_k` from precomputed 1-D tables.
    #[inline]
    pub fn eval_tables(&self, t: &Tables) -> f64 {
        let mut s = 0.0;
        for (k, &c) in self.indices.iter().zip(&self.coeffs) {
            s += c * t.term(k);
        }
        s
    }

    /// `sum_k |coeffs[k]|`: an upper bound of `|poly|` on `[-1,1]^d` since every
    /// basis function is bounded by 1 there.
    pub fn abs_sum(&self) -> f64 {
        self.coeffs.iter().map(|c| c.abs()).sum()
    }
}

/// Error measures recorded with a channel when it was fitted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct ChannelStats {
    /// Max absolute error over the fitted samples.
    pub linf: f64,
    /// Root mean square error over the fitted samples.
    pub l2: f64,
    /// Number of samples the fit was checked against.
    pub samples: usize,
}

/// One output channel: `c * P / Q`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Channel {
    /// Channel name (e.g. `"0"`, `"r"`, `"luminance"`).
    pub name: String,
    /// Numerator.
    pub p: Poly,
    /// Denominator (verified positive on the domain box).
    pub q: Poly,
    /// Errors measured at fitting time.
    pub stats: ChannelStats,
}

impl Channel {
    /// Total number of coefficients `np + nq`.
    pub fn coeff_count(&self) -> usize {
        self.p.coeffs.len() + self.q.coeffs.len()
    }
}

/// A fitted rational model with one or more channels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Parametrization the polynomials are written in.
    pub parametrization: Parametrization,
    /// Polynomial basis.
    pub basis: Basis,
    /// Numerator cosine factor.
    pub prefactor: Prefactor,
    /// Fitting domain box.
    pub domain: DomainMap,
    /// What the fitted values are (f_r or f_r cos theta_v).
    pub output: OutputUnit,
    /// Output channels.
    pub channels: Vec<Channel>,
    /// Free-form provenance (source file, tolerance, tool version...).
    pub meta: Vec<(String, String)>,
}

/// Evaluation workspace derived from a model: per-dimension degrees, so that
/// tables are only as long as needed.
impl Model {
    /// Input dimension of the model.
    pub fn dim(&self) -> usize {
        self.parametrization.dim()
    }

    /// Highest degree per dimension over all channels, numerator and denominator.
    pub fn degrees(&self) -> Vec<usize> {
        let dim = self.dim();
        let mut d = vec![0usize; dim];
        for ch in &self.channels {
            for poly in [&ch.p, &ch.q] {
                for (j, m) in max_degrees(&poly.indices, dim).into_iter().enumerate() {
                    d[j] = d[j].max(m);
                }
            }
        }
        d
    }

    /// Checks internal consistency (dimensions, degrees, finite coefficients).
    /// Decoders call it; a model that passes cannot make evaluation panic.
    pub fn check(&self) -> Result<(), String> {
        let dim = self.dim();
        if dim > MAX_DIM {
            return Err(format!("dimension {dim} exceeds {MAX_DIM}"));
        }
        if self.domain.min.len() != dim || self.domain.max.len() != dim {
            return Err(format!("domain box must have {dim} entries per corner"));
        }
        if self.domain.min.iter().chain(&self.domain.max).any(|v| !v.is_finite()) {
            return Err("domain box has a non-finite value".into());
        }
        if self.channels.is_empty() {
            return Err("model has no channel".into());
        }
        for ch in &self.channels {
            for (name, poly) in [("P", &ch.p), ("Q", &ch.q)] {
                if poly.indices.len() != poly.coeffs.len() {
                    return Err(format!(
                        "channel {}: {name} has {} indices but {} coefficients",
                        ch.name,
                        poly.indices.len(),
                        poly.coeffs.len()
                    ));
                }
                for k in &poly.indices {
                    if k.len() != dim {
                        return Err(format!("channel {}: {name} multi-index {k:?} is not {dim}-D", ch.name));
                    }
                    if k.iter().any(|&kj| kj as usize > MAX_DEGREE) {
                        return Err(format!("channel {}: {name} degree above {MAX_DEGREE}", ch.name));
                    }
                }
                if poly.coeffs.iter().any(|c| !c.is_finite()) {
                    return Err(format!("channel {}: {name} has a non-finite coefficient", ch.name));
                }
            }
            if ch.q.coeffs.is_empty() {
                return Err(format!("channel {}: empty denominator", ch.name));
            }
        }
        Ok(())
    }

    /// Builds a reusable evaluator (precomputes degrees and flattened terms).
    pub fn evaluator(&self) -> Evaluator<'_> {
        let dim = self.dim();
        let terms = self
            .channels
            .iter()
            .map(|c| {
                let (long, short) = if c.p.indices.len() >= c.q.indices.len() { (&c.p, &c.q) } else { (&c.q, &c.p) };
                let shared = long.indices.starts_with(&short.indices);
                let flat = |poly: &Poly| -> Vec<[u8; MAX_DIM]> {
                    poly.indices
                        .iter()
                        .map(|k| {
                            let mut f = [0u8; MAX_DIM];
                            for j in 0..dim {
                                f[j] = k[j] as u8;
                            }
                            f
                        })
                        .collect()
                };
                ChannelTerms { shared, long: flat(long), p: flat(&c.p), q: flat(&c.q) }
            })
            .collect();
        Evaluator { model: self, degrees: self.degrees(), terms }
    }

    /// Value of channel `ch` at coordinates `x` of the model's parametrization.
    pub fn eval_coords(&self, ch: usize, x: &[f64]) -> f64 {
        self.evaluator().eval_coords(ch, x)
    }

    /// BRDF value `f_r(wi, wo)` of channel `ch` (see the module docs for the convention).
    pub fn eval(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        self.evaluator().eval(ch, wi, wo)
    }

    /// `f_r(wi, wo) * cos(theta_o)` of channel `ch`.
    pub fn eval_cos(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        self.evaluator().eval_cos(ch, wi, wo)
    }
}

/// A model ready for repeated evaluation: zero allocation per call, `Send + Sync`.
///
/// The 1-D basis tables are computed once per point and shared by `P` and
/// `Q`; when one polynomial's terms are a prefix of the other's (always the
/// case for fitted models), each tensor term is also computed once for both.
#[derive(Clone, Debug)]
pub struct Evaluator<'a> {
    model: &'a Model,
    degrees: Vec<usize>,
    terms: Vec<ChannelTerms>,
}

/// Multi-indices of one channel, flattened (degrees fit in `u8`: at most
/// [`MAX_DEGREE`]).
#[derive(Clone, Debug)]
struct ChannelTerms {
    /// P's and Q's terms are prefixes of `long`.
    shared: bool,
    long: Vec<[u8; MAX_DIM]>,
    p: Vec<[u8; MAX_DIM]>,
    q: Vec<[u8; MAX_DIM]>,
}

#[inline]
fn term(t: &Tables, k: &[u8; MAX_DIM], dim: usize) -> f64 {
    let mut v = 1.0;
    for (row, &kj) in t.t.iter().zip(k).take(dim) {
        v *= row[kj as usize];
    }
    v
}

impl<'a> Evaluator<'a> {
    /// The model being evaluated.
    pub fn model(&self) -> &'a Model {
        self.model
    }

    /// Numerator and denominator `(c * P, Q)` of channel `ch` at coordinates `x`.
    #[inline]
    pub fn parts_coords(&self, ch: usize, x: &[f64]) -> (f64, f64) {
        let d = self.model.parametrization.to_dirs(x);
        let c = self.model.prefactor.value(&d);
        let (p, q) = self.parts_unit(ch, x);
        (c * p, q)
    }

    /// `(P, Q)` of channel `ch` at coordinates `x` (no prefactor).
    #[inline]
    pub fn parts_unit(&self, ch: usize, x: &[f64]) -> (f64, f64) {
        let dim = self.model.dim();
        let mut u = [0.0; MAX_DIM];
        self.model.domain.to_unit(&x[..dim], &mut u[..dim]);
        let t = Tables::new(self.model.basis, &u[..dim], &self.degrees);
        let c = &self.model.channels[ch];
        let tm = &self.terms[ch];
        let (a, b) = (&c.p.coeffs, &c.q.coeffs);
        if tm.shared {
            // Same summation order as Poly::eval_tables: results are identical.
            let (mut p, mut q) = (0.0, 0.0);
            for (k, idx) in tm.long.iter().enumerate() {
                let v = term(&t, idx, dim);
                if k < a.len() {
                    p += a[k] * v;
                }
                if k < b.len() {
                    q += b[k] * v;
                }
            }
            (p, q)
        } else {
            let p: f64 = tm.p.iter().zip(a).fold(0.0, |s, (idx, c)| s + c * term(&t, idx, dim));
            let q: f64 = tm.q.iter().zip(b).fold(0.0, |s, (idx, c)| s + c * term(&t, idx, dim));
            (p, q)
        }
    }

    /// Value of channel `ch` at coordinates `x`.
    #[inline]
    pub fn eval_coords(&self, ch: usize, x: &[f64]) -> f64 {
        let (p, q) = self.parts_coords(ch, x);
        p / q
    }

    /// BRDF value `f_r(wi, wo)`; 0 below the surface (see the module docs
    /// for the cosine convention).
    #[inline]
    pub fn eval(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        if wi[2] <= 0.0 || wo[2] <= 0.0 {
            return 0.0;
        }
        let d = Dirs { l: wi, v: wo };
        let mut x = [0.0; MAX_DIM];
        let dim = self.model.dim();
        self.model.parametrization.from_dirs(&d, &mut x[..dim]);
        let c = self.model.prefactor.value(&d);
        let (p, q) = self.parts_unit(ch, &x[..dim]);
        let f = c * p / q;
        match self.model.output {
            OutputUnit::InvSteradian => f,
            OutputUnit::InvSteradianCosineFactor => f / wo[2],
        }
    }

    /// `f_r(wi, wo) * cos(theta_o)`; 0 below the surface.
    #[inline]
    pub fn eval_cos(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        match self.model.output {
            OutputUnit::InvSteradian => self.eval(ch, wi, wo) * wo[2],
            OutputUnit::InvSteradianCosineFactor => {
                if wi[2] <= 0.0 || wo[2] <= 0.0 {
                    return 0.0;
                }
                self.eval(ch, wi, wo) * wo[2]
            }
        }
    }

    /// Batch form of [`Evaluator::eval`]: `out[i] = f_r(wi[i], wo[i])`.
    pub fn eval_batch(&self, ch: usize, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        for ((o, a), b) in out.iter_mut().zip(wi).zip(wo) {
            *o = self.eval(ch, *a, *b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy() -> Model {
        Model {
            parametrization: Parametrization::Native,
            basis: Basis::Chebyshev,
            prefactor: Prefactor::None,
            domain: DomainMap { min: vec![0.0, -1.0, -1.0], max: vec![1.0, 1.0, 1.0] },
            output: OutputUnit::InvSteradian,
            channels: vec![Channel {
                name: "0".into(),
                p: Poly { indices: vec![vec![0, 0, 0], vec![0, 1, 0]], coeffs: vec![2.0, 1.0] },
                q: Poly { indices: vec![vec![0, 0, 0]], coeffs: vec![4.0] },
                stats: ChannelStats::default(),
            }],
            meta: vec![],
        }
    }

    #[test]
    fn evaluates_ratio_and_clamps() {
        let m = toy();
        m.check().unwrap();
        assert!((m.eval_coords(0, &[0.5, 0.5, 0.0]) - 2.5 / 4.0).abs() < 1e-15);
        // outside the box: clamped to u = 1
        assert!((m.eval_coords(0, &[0.5, 3.0, 0.0]) - 3.0 / 4.0).abs() < 1e-15);
    }

    #[test]
    fn check_rejects_inconsistent() {
        let mut m = toy();
        m.channels[0].q.coeffs.push(1.0);
        assert!(m.check().is_err());
        let mut m = toy();
        m.channels[0].p.coeffs[0] = f64::NAN;
        assert!(m.check().is_err());
    }

    #[test]
    fn evaluator_is_send_sync() {
        fn f<T: Send + Sync>() {}
        f::<Evaluator<'static>>();
        f::<Model>();
    }
}
