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
//! measured BSDF convention), with `cos(theta_o)` the `z` of the normalised
//! `wo` (the cosine factors of the fit also use normalised directions). The fitted function
//! itself is what the data held ([`Model::output`]): when the data were
//! `f_r cos(theta_v)` ([`OutputUnit::InvSteradianCosineFactor`]), `eval`
//! divides that cosine out and `eval_cos` returns the fitted value as is.
//! [`Model::eval_coords`] always returns the fitted function.
//! Directions are unit vectors in the local shading frame (normal `+z`),
//! `wi` the light direction, `wo` the view direction, both pointing away
//! from the surface. Directions below the surface give 0.

use crate::basis::{max_degrees, Basis, Tables, MAX_DEGREE, MAX_DIM};

/// Most terms of one polynomial a model may hold. A fit has at most a few
/// hundred (the search stops at `max_coeffs`, 100 by default); a 300,000-term
/// model, which decodes within the byte limit, made `eval` take 37 s.
pub const MAX_TERMS: usize = 65_536;

/// Most channels of one model (spectral data has a few hundred at most).
pub const MAX_CHANNELS: usize = 4_096;
#[cfg(all(target_arch = "x86_64", ratbrdf_avx512))]
use crate::lanes::{Avx512Proof, W8Avx512};
#[cfg(target_arch = "x86_64")]
use crate::lanes::{AvxProof, W4Avx};
use crate::lanes::{Lane, W4, W8};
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
    /// (`max == min`) maps to 0. Computed as `(x - min) * (2 / w) - 1`
    /// (`w = max - min`), the same operations as the [`Evaluator`]'s (which
    /// sends a NaN coordinate to -1 where this gives NaN).
    #[inline]
    pub fn to_unit(&self, x: &[f64], u: &mut [f64]) {
        for j in 0..u.len() {
            let (scale, shift) = axis_map(self.min[j], self.max[j]);
            u[j] = ((x[j] - self.min[j]) * scale + shift).clamp(-1.0, 1.0);
        }
    }

    /// Inverse of [`DomainMap::to_unit`] (no clamping).
    pub fn from_unit(&self, u: &[f64], x: &mut [f64]) {
        for j in 0..x.len() {
            x[j] = self.min[j] + 0.5 * (u[j] + 1.0) * (self.max[j] - self.min[j]);
        }
    }
}

/// `(scale, shift)` of one axis of a [`DomainMap`]: `u = (x - min) * scale + shift`.
#[inline]
fn axis_map(min: f64, max: f64) -> (f64, f64) {
    let w = max - min;
    if w > 0.0 {
        (2.0 / w, -1.0)
    } else {
        (0.0, 0.0)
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
        if let Parametrization::Raw(n) = self.parametrization {
            if Parametrization::raw(n as usize).is_none() {
                return Err(format!("raw parametrization of {n} inputs (1 to 6 allowed)"));
            }
            if self.prefactor != Prefactor::None {
                return Err(format!("raw coordinates have no directions for the {} prefactor", self.prefactor.name()));
            }
        }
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
        if self.channels.len() > MAX_CHANNELS {
            return Err(format!("{} channels exceed the limit of {MAX_CHANNELS}", self.channels.len()));
        }
        for ch in &self.channels {
            let st = &ch.stats;
            if !(st.linf.is_finite() && st.linf >= 0.0 && st.l2.is_finite() && st.l2 >= 0.0) {
                return Err(format!(
                    "channel {}: error statistics must be finite and >= 0 (linf {}, l2 {})",
                    ch.name, st.linf, st.l2
                ));
            }
            for (name, poly) in [("P", &ch.p), ("Q", &ch.q)] {
                if poly.coeffs.len() > MAX_TERMS {
                    return Err(format!(
                        "channel {}: {name} has {} terms, more than the limit of {MAX_TERMS}",
                        ch.name,
                        poly.coeffs.len()
                    ));
                }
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
            if ch.q.coeffs.iter().all(|&c| c == 0.0) {
                return Err(format!("channel {}: the denominator Q is identically zero", ch.name));
            }
        }
        Ok(())
    }

    /// Builds a reusable evaluator (precomputes the basis table layout, the
    /// flattened terms and the domain map; see [`Evaluator`]).
    pub fn evaluator(&self) -> Evaluator<'_> {
        Evaluator::new(self)
    }

    /// Value of channel `ch` at coordinates `x` of the model's parametrization.
    /// Builds an [`Evaluator`] per call: keep one for repeated evaluation.
    /// Panics if `ch` is not a channel or `x` is shorter than the model's dimension.
    pub fn eval_coords(&self, ch: usize, x: &[f64]) -> f64 {
        self.evaluator().eval_coords(ch, x)
    }

    /// BRDF value `f_r(wi, wo)` of channel `ch` (see the module docs for the convention).
    /// Builds an [`Evaluator`] per call (it allocates): keep one for repeated evaluation.
    pub fn eval(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        self.evaluator().eval(ch, wi, wo)
    }

    /// `f_r(wi, wo) * cos(theta_o)` of channel `ch`; builds an [`Evaluator`] per call.
    pub fn eval_cos(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        self.evaluator().eval_cos(ch, wi, wo)
    }
}

/// A model ready for repeated evaluation: zero allocation per call, `Send + Sync`.
///
/// Built once per model ([`Model::evaluator`]); it precomputes what every
/// call would otherwise redo:
///
/// * the domain map as `u_j = (x_j - min_j) s_j - 1` with `s_j = 2 / w_j`;
/// * the row lengths of the 1-D basis tables: per point, each dimension gets
///   a row `p_0(u_j) .. p_{R-1}(u_j)` filled by the recurrences of
///   [`Basis::eval_1d`], on the stack, of a compile-time length chosen per
///   model (3 entries for the incidence angle and 5 for the other two
///   coordinates of a 48-coefficient fit), so the rows are built in
///   registers without a loop or a memset;
/// * per channel, the union of `P`'s and `Q`'s multi-indices with the
///   coefficient pair `(a_k, b_k)` of each (0 where a polynomial lacks the
///   term). With the default term family a fitted model's `P` and `Q` use
///   prefixes of one term order, so the union is the longer list; with
///   other families or pruned terms it is `P`'s terms then `Q`'s others.
///   Either way every tensor term `prod_j p_{k_j}(u_j)` is computed once
///   for both polynomials. Terms are
///   grouped by their first-dimension degree (sum factorisation), and
///   taken two at a time so that the chain of dependent additions is one per
///   pair.
///
/// # Single calls and batches
/// [`Evaluator::eval`] maps one direction pair; [`Evaluator::eval_batch`]
/// maps many pairs at a time in SIMD lanes, the best the CPU has, detected
/// at run time: sixteen pairs in two AVX-512 registers per value, else eight
/// in two 256-bit AVX registers, else eight in two pairs of SSE2 registers.
/// It is the fast way to evaluate many pairs (several times the throughput
/// of single calls; figures in docs/benchmarks.md).
/// Both run the same code, generic over the lane type, with the same IEEE
/// operations in the same order (no fused multiply-add): a batch returns
/// bit for bit what single calls return (for results other than NaN, whose
/// payload Rust does not fix), on every platform. The direction
/// map has a fast form for ordinary inputs and a careful form for the rest
/// (non-unit or extreme lengths, underflowing planar components); inputs
/// take the same form in both.
///
/// The fitting engine verifies its models through this same evaluator
/// ([`Evaluator::parts_coords`]), so what was verified is what renderers get.
#[derive(Clone, Debug)]
pub struct Evaluator<'a> {
    model: &'a Model,
    dim: usize,
    /// Per dimension: `(min, scale, shift)` of the domain map.
    axes: [(f64, f64, f64); MAX_DIM],
    /// Row length class of the basis tables.
    rows: RowLen,
    channels: Vec<ChannelTerms>,
}

/// Lengths of the basis rows, chosen per model among a few compile-time
/// sizes: rows of compile-time length are built in registers without a
/// loop or a memset, and entries beyond a dimension's degree (computed,
/// never read) cost less than a variable length would.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowLen {
    /// 3-D: first dimension (the incidence angle) 3 entries, the two others 5
    /// (degrees up to 2 and 4: a 48-coefficient fit has 2, 4, 4).
    R3x5,
    /// 3-D: 4 and 8 entries (degrees up to 3 and 7).
    R4x8,
    /// 3-D: 4 and 16 entries.
    R4x16,
    /// 3-D: any degrees (32 entries each).
    R32x32,
    /// Any dimension: 32 entries per row.
    Any,
}

impl RowLen {
    fn for_degrees(dim: usize, d: &[usize]) -> RowLen {
        if dim != 3 {
            return RowLen::Any;
        }
        let inner = d[1].max(d[2]);
        match (d[0], inner) {
            (0..=2, 0..=4) => RowLen::R3x5,
            (0..=3, 0..=7) => RowLen::R4x8,
            (0..=3, 0..=15) => RowLen::R4x16,
            _ => RowLen::R32x32,
        }
    }
}

/// Row length for any degree: `MAX_DEGREE + 1`.
const LONG_ROW: usize = MAX_DEGREE + 1;

/// One channel's terms, flattened for evaluation and grouped by their
/// degree in the first dimension (sum factorisation):
/// `P = sum_{k_0} p_{k_0}(u_0) sum_{k : k_0} a_k prod_{j >= 1} p_{k_j}(u_j)`, which
/// saves one multiplication per term (the first dimension is the incidence
/// angle, of degree 2 or so: two or three groups).
#[derive(Clone, Debug)]
struct ChannelTerms {
    /// Per group: its first-dimension degree, and the end of its terms in
    /// `terms` (groups are consecutive).
    groups: Vec<(u8, usize)>,
    /// The terms, group by group.
    terms: Vec<Term>,
}

/// One term of a [`ChannelTerms`], its degrees beside its coefficients
/// (one slice to walk: the single calls' loop is short).
#[derive(Clone, Copy, Debug)]
struct Term {
    /// The degree in each dimension after the first (at most
    /// [`MAX_DEGREE`], so fits in `u8`); padded to 8 bytes, the last
    /// of which holds the term's [`Products`] entry ([`PRODUCT_AT`]).
    k: [u8; 8],
    /// `(a_k, b_k)`: numerator and denominator coefficient.
    c: [f64; 2],
}

impl ChannelTerms {
    fn new(c: &Channel) -> ChannelTerms {
        // Union of the two index lists: the longer one when the other is its
        // prefix (every fitted model), else P's terms then Q's others.
        let (p, q) = (&c.p.indices, &c.q.indices);
        let mut union: Vec<&Vec<u32>> = if q.starts_with(p) { q.iter().collect() } else { p.iter().collect() };
        if !q.starts_with(p) && !p.starts_with(q) {
            let known: std::collections::HashSet<&Vec<u32>> = p.iter().collect();
            union.extend(q.iter().filter(|k| !known.contains(k)));
        }
        let position: std::collections::HashMap<&Vec<u32>, usize> =
            union.iter().enumerate().map(|(i, k)| (*k, i)).collect();
        let mut coeffs = vec![[0.0; 2]; union.len()];
        for (side, poly) in [&c.p, &c.q].into_iter().enumerate() {
            for (k, &a) in poly.indices.iter().zip(&poly.coeffs) {
                // A repeated multi-index adds up, as in `Poly::eval_tables`.
                coeffs[position[k]][side] += a;
            }
        }
        let degree = |k: &[u32], j: usize| k.get(j).map_or(0, |&d| d.min(MAX_DEGREE as u32) as u8);
        // Stable sort by first-dimension degree: each group keeps the term order.
        let mut order: Vec<usize> = (0..union.len()).collect();
        order.sort_by_key(|&i| degree(union[i], 0));
        let mut groups: Vec<(u8, usize)> = vec![];
        for (n, &i) in order.iter().enumerate() {
            let k0 = degree(union[i], 0);
            match groups.last_mut() {
                Some((g, end)) if *g == k0 => *end = n + 1,
                _ => groups.push((k0, n + 1)),
            }
        }
        let terms =
            order.iter().map(|&i| Term { k: std::array::from_fn(|j| degree(union[i], j + 1)), c: coeffs[i] }).collect();
        ChannelTerms { groups, terms }
    }
}

/// Index `k` into a row of length `R`: masked when `R` is a power of two,
/// clamped otherwise (either way in range, so no bounds check; terms never
/// ask beyond their row, whose length covers the model's degrees).
#[inline(always)]
fn at<const R: usize>(k: u8) -> usize {
    if R.is_power_of_two() {
        k as usize & (R - 1)
    } else {
        (k as usize).min(R - 1)
    }
}

/// Basis rows of one point set, as [`sum_terms`] reads them.
trait Rows<T> {
    /// The first-dimension factor `p_{k_0}(u_0)`.
    fn first(&self, k0: u8) -> T;
    /// The product of a term's factors after the first dimension.
    fn inner(&self, k: &[u8; 8]) -> T;
}

/// 3-D rows: `R0` entries for the first dimension, `R` for the other two.
struct Rows3<T, const R0: usize, const R: usize>([T; R0], [T; R], [T; R]);

impl<T: Lane, const R0: usize, const R: usize> Rows<T> for Rows3<T, R0, R> {
    #[inline(always)]
    fn first(&self, k0: u8) -> T {
        self.0[at::<R0>(k0)]
    }
    #[inline(always)]
    fn inner(&self, k: &[u8; 8]) -> T {
        self.1[at::<R>(k[0])] * self.2[at::<R>(k[1])]
    }
}

/// Where a term's entry in a [`Products`] table is kept: the last byte of
/// its degrees (unused by every dimension up to [`MAX_DIM`]).
const PRODUCT_AT: usize = 7;

/// Row length of the dimensions after the first for which single calls
/// take the products of a term's factors from a [`Products`] table:
/// [`RowLen::R3x5`], whose `5 x 5` products fit in its 32 entries.
const PRODUCT_ROW: usize = 5;

/// 3-D rows for one pair at a time (single calls, [`RowLen::R3x5`]): the
/// first dimension's row and the table of every product `p_i(u_1) p_j(u_2)`
/// (entry `PRODUCT_ROW * i + j`), each the same multiplication as in
/// [`Rows3`], so the same bits. Computing the 25 products costs less than
/// looking up and clamping two row entries for each of a model's terms,
/// and a term then reads one entry, by one precomputed byte.
struct Products<T, const R0: usize>([T; R0], [T; 32]);

impl<T: Lane, const R0: usize> Products<T, R0> {
    #[inline(always)]
    fn new<const R: usize>(r0: [T; R0], r1: &[T; R], r2: &[T; R]) -> Products<T, R0> {
        let zero = r0[0].konst(0.0);
        Products(r0, std::array::from_fn(|i| if i < R * R { r1[i / R] * r2[i % R] } else { zero }))
    }
}

impl<T: Lane, const R0: usize> Rows<T> for Products<T, R0> {
    #[inline(always)]
    fn first(&self, k0: u8) -> T {
        self.0[at::<R0>(k0)]
    }
    #[inline(always)]
    fn inner(&self, k: &[u8; 8]) -> T {
        self.1[at::<32>(k[PRODUCT_AT])]
    }
}

/// Rows of any dimension (up to [`MAX_DIM`]), full length.
struct RowsAny<T> {
    rows: [[T; LONG_ROW]; MAX_DIM],
    dim: usize,
}

impl<T: Lane> Rows<T> for RowsAny<T> {
    #[inline(always)]
    fn first(&self, k0: u8) -> T {
        self.rows[0][at::<LONG_ROW>(k0)]
    }
    #[inline(always)]
    fn inner(&self, k: &[u8; 8]) -> T {
        if self.dim <= 1 {
            // A 1-D term has no factor after the first dimension.
            return self.rows[0][0].konst(1.0);
        }
        let inner_dims = self.dim - 1;
        let mut v = self.rows[1][at::<LONG_ROW>(k[0])];
        for (row, &kj) in self.rows[2..].iter().zip(&k[1..]).take(inner_dims - 1) {
            v = v * row[at::<LONG_ROW>(kj)];
        }
        v
    }
}

/// `(P, Q) = sum_k (a_k, b_k) term_k`, group by group (see [`ChannelTerms`]):
/// `first(k_0)` is the group's first-dimension factor, `inner(k)` the
/// product of a term's other factors. Within a group, terms are taken two
/// at a time and their products summed first, so the chain of dependent
/// additions is one per pair.
#[inline(always)]
fn sum_terms<T: Lane>(cx: T::Ctx, terms: &ChannelTerms, rows: &impl Rows<T>) -> (T, T) {
    let z = T::splat(cx, 0.0);
    let (mut p, mut q) = (z, z);
    let mut start = 0;
    for &(k0, end) in &terms.groups {
        let group = &terms.terms[start..end];
        start = end;
        let (mut sp, mut sq) = (z, z);
        let (odd, pairs) = group.split_at(group.len() % 2);
        if let [t] = odd {
            let v = rows.inner(&t.k);
            sp = v * t.c[0];
            sq = v * t.c[1];
        }
        for t in pairs.chunks_exact(2) {
            let (v0, v1) = (rows.inner(&t[0].k), rows.inner(&t[1].k));
            sp = sp + (v0 * t[0].c[0] + v1 * t[1].c[0]);
            sq = sq + (v0 * t[0].c[1] + v1 * t[1].c[1]);
        }
        if k0 == 0 {
            // `p_0 = 1`: `1 * s` is `s`, bit for bit.
            p = p + sp;
            q = q + sq;
        } else {
            let g = rows.first(k0);
            p = p + g * sp;
            q = q + g * sq;
        }
    }
    (p, q)
}

/// `[p_0(u), .., p_{R-1}(u)]` lane by lane: the operations of
/// [`Basis::eval_1d`], over a row of compile-time length (built in
/// registers, every entry written once).
#[inline(always)]
fn basis_row<T: Lane, const R: usize>(basis: Basis, u: T) -> [T; R] {
    let one = u.konst(1.0);
    match basis {
        Basis::Chebyshev => {
            let mut row = [one; R];
            row[1] = u;
            let two_u = u * 2.0;
            for k in 2..R {
                row[k] = two_u * row[k - 1] - row[k - 2];
            }
            row
        }
        Basis::Legendre => {
            let mut row = [one; R];
            row[1] = u;
            for k in 2..R {
                let kf = k as f64;
                row[k] = (u * (2.0 * kf - 1.0) * row[k - 1] - row[k - 2] * (kf - 1.0)) / kf;
            }
            row
        }
        Basis::Monomial => {
            let mut row = [one; R];
            row[1] = u;
            for k in 2..R {
                row[k] = row[k - 1] * u;
            }
            row
        }
    }
}

/// Direction pairs after the parametrization map (see `Evaluator::map_lanes`).
struct Mapped<T: Lane> {
    x: [T; MAX_DIM],
    c: T,
    cos_o: T,
    above: T::Mask,
}

impl<T: Lane> Mapped<T> {
    #[inline(always)]
    fn new(cx: T::Ctx) -> Mapped<T> {
        let z = T::splat(cx, 0.0);
        Mapped { x: [z; MAX_DIM], c: z, cos_o: z, above: z.gt(z) }
    }
}

impl<'a> Evaluator<'a> {
    /// Precomputes the evaluation layout of `model` (see the type's docs).
    /// The model should have passed [`Model::check`] (decoders ensure it).
    pub fn new(model: &'a Model) -> Evaluator<'a> {
        let dim = model.dim().min(MAX_DIM);
        let mut axes = [(0.0, 0.0, 0.0); MAX_DIM];
        for (j, axis) in axes.iter_mut().enumerate().take(dim) {
            let (lo, hi) =
                (model.domain.min.get(j).copied().unwrap_or(0.0), model.domain.max.get(j).copied().unwrap_or(0.0));
            let (scale, shift) = axis_map(lo, hi);
            *axis = (lo, scale, shift);
        }
        let rows = RowLen::for_degrees(dim, &model.degrees());
        let mut channels: Vec<ChannelTerms> = model.channels.iter().map(ChannelTerms::new).collect();
        if rows == RowLen::R3x5 {
            // The term's entry in the single calls' product table, of the
            // degrees as `Rows3` clamps them.
            let row = |k: u8| k.min(PRODUCT_ROW as u8 - 1);
            for Term { k, .. } in channels.iter_mut().flat_map(|c| &mut c.terms) {
                k[PRODUCT_AT] = row(k[0]) * PRODUCT_ROW as u8 + row(k[1]);
            }
        }
        Evaluator { model, dim, axes, rows, channels }
    }

    /// The model being evaluated.
    pub fn model(&self) -> &'a Model {
        self.model
    }

    /// Numerator and denominator `(c * P, Q)` of channel `ch` at coordinates `x`.
    /// Panics if `ch` is not a channel or `x` is shorter than the model's dimension.
    #[inline]
    pub fn parts_coords(&self, ch: usize, x: &[f64]) -> (f64, f64) {
        let d = self.model.parametrization.to_dirs(x);
        let c = self.model.prefactor.value(&d);
        let (p, q) = self.parts_unit(ch, x);
        (c * p, q)
    }

    /// `(P, Q)` of channel `ch` at coordinates `x` (no prefactor).
    /// Panics if `ch` is not a channel of the model or `x` is shorter than
    /// the model's dimension.
    #[inline]
    pub fn parts_unit(&self, ch: usize, x: &[f64]) -> (f64, f64) {
        let mut xl = [0.0; MAX_DIM];
        xl[..self.dim].copy_from_slice(&x[..self.dim]);
        self.parts_lanes::<f64>(ch, &xl)
    }

    /// `(P, Q)` of channel `ch` for the points of the lanes of `x`.
    #[inline(always)]
    fn parts_lanes<T: Lane>(&self, ch: usize, x: &[T; MAX_DIM]) -> (T, T) {
        let terms = &self.channels[ch];
        match self.rows {
            RowLen::R3x5 => self.parts3::<T, 3, 5>(terms, x),
            RowLen::R4x8 => self.parts3::<T, 4, 8>(terms, x),
            RowLen::R4x16 => self.parts3::<T, 4, 16>(terms, x),
            RowLen::R32x32 => self.parts3::<T, LONG_ROW, LONG_ROW>(terms, x),
            RowLen::Any => self.parts_any(terms, x),
        }
    }

    /// `u_j`, coordinate `j` mapped to `[-1, 1]`.
    #[inline(always)]
    fn unit<T: Lane>(&self, j: usize, x: T) -> T {
        let (min, scale, shift) = self.axes[j];
        ((x - min) * scale + shift).clamp(-1.0, 1.0)
    }

    /// 3-D models: rows of `R0` entries for the first dimension and `R` for the others.
    #[inline(always)]
    fn parts3<T: Lane, const R0: usize, const R: usize>(&self, terms: &ChannelTerms, x: &[T; MAX_DIM]) -> (T, T) {
        let basis = self.model.basis;
        let r0: [T; R0] = basis_row(basis, self.unit(0, x[0]));
        let r1: [T; R] = basis_row(basis, self.unit(1, x[1]));
        let r2: [T; R] = basis_row(basis, self.unit(2, x[2]));
        if T::N == 1 && R == PRODUCT_ROW {
            return sum_terms(x[0].ctx(), terms, &Products::new(r0, &r1, &r2));
        }
        sum_terms(x[0].ctx(), terms, &Rows3(r0, r1, r2))
    }

    /// Any dimension (the 6-D Cartesian models): full-length rows. Inlined
    /// like the rest, so that the AVX batch compiles it with AVX.
    #[inline(always)]
    fn parts_any<T: Lane>(&self, terms: &ChannelTerms, x: &[T; MAX_DIM]) -> (T, T) {
        let mut rows = [[x[0].konst(0.0); LONG_ROW]; MAX_DIM];
        for (j, row) in rows.iter_mut().enumerate().take(self.dim) {
            *row = basis_row(self.model.basis, self.unit(j, x[j]));
        }
        sum_terms(x[0].ctx(), terms, &RowsAny { rows, dim: self.dim })
    }

    /// Value of channel `ch` at coordinates `x` (`c P / Q`, the fitted
    /// function). Panics if `ch` is not a channel or `x` is shorter than the
    /// model's dimension.
    #[inline]
    pub fn eval_coords(&self, ch: usize, x: &[f64]) -> f64 {
        let (p, q) = self.parts_coords(ch, x);
        p / q
    }

    /// The map of `T::N` direction pairs into `m`: coordinates, the prefactor
    /// `c`, the cosines of the (normalised) view directions, and the mask of
    /// lanes above the surface (lanes below it, or with NaN directions, hold
    /// no meaning).
    #[inline(always)]
    fn map_lanes<T: Lane>(&self, cx: T::Ctx, wi: &[[f64; 3]], wo: &[[f64; 3]], m: &mut Mapped<T>) {
        let (l, v) = (T::load3(cx, wi), T::load3(cx, wo));
        let zero = T::splat(cx, 0.0);
        // `z > 0` is false for NaN too: NaN directions count as below the surface.
        let above = l[2].gt(zero) & v[2].gt(zero);
        let param = self.model.parametrization;
        let (c6, mut ln, mut vn, ok) = param.coords_lanes(l, v);
        m.x = c6;
        if !T::all(ok | !above) {
            // Rare lanes (non-unit or extreme inputs, degenerate planar parts): the careful path.
            for i in 0..T::N {
                if T::mask_lane(above, i) && !T::mask_lane(ok, i) {
                    // What the single call does for a lane the fast map declines.
                    let (c, d) = param.coords_careful(&Dirs { l: wi[i], v: wo[i] });
                    for (xk, ck) in m.x.iter_mut().zip(c) {
                        xk.set_lane(i, ck);
                    }
                    for k in 0..3 {
                        ln[k].set_lane(i, d.l[k]);
                        vn[k].set_lane(i, d.v[k]);
                    }
                }
            }
        }
        m.c = match self.model.prefactor {
            // A raw model has no direction form: NaN, not a value at made-up coordinates.
            _ if param.is_raw() => T::splat(cx, f64::NAN),
            Prefactor::None => T::splat(cx, 1.0),
            Prefactor::CosV => vn[2].positive_part(),
            Prefactor::CosLCosV => ln[2].positive_part() * vn[2].positive_part(),
        };
        m.cos_o = vn[2];
        // Extreme inputs can normalise to z = 0 (e.g. (1e300, 0, 1e-300)): below
        // the surface after all, not a division by a zero cosine.
        m.above = above & ln[2].gt(zero) & vn[2].gt(zero);
    }

    /// Channel `ch` at mapped pairs: `f_r` (or `f_r cos(theta_o)` when
    /// `cos_weighted`), 0 below the surface.
    #[inline(always)]
    fn channel_lanes<T: Lane>(&self, m: &Mapped<T>, ch: usize, cos_weighted: bool) -> T {
        let (p, q) = self.parts_lanes(ch, &m.x);
        let f = m.c * p / q;
        let g = match (self.model.output, cos_weighted) {
            (OutputUnit::InvSteradian, false) | (OutputUnit::InvSteradianCosineFactor, true) => f,
            (OutputUnit::InvSteradian, true) => f * m.cos_o,
            (OutputUnit::InvSteradianCosineFactor, false) => f / m.cos_o,
        };
        T::select(m.above, g, m.c.konst(0.0))
    }

    /// `f_r` (or `f_r cos(theta_o)` when `cos_weighted`) of `T::N` pairs, 0 below the surface.
    #[inline(always)]
    fn eval_lanes<T: Lane>(&self, cx: T::Ctx, ch: usize, wi: &[[f64; 3]], wo: &[[f64; 3]], cos_weighted: bool) -> T {
        let mut m = Mapped::new(cx);
        self.map_lanes::<T>(cx, wi, wo, &mut m);
        self.channel_lanes(&m, ch, cos_weighted)
    }

    /// BRDF value `f_r(wi, wo)`; 0 below the surface (see the module docs
    /// for the cosine convention). Panics if `ch` is not a channel.
    ///
    /// ```
    /// # let m = ratbrdf_eval::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf")).unwrap();
    /// let ev = m.evaluator();
    /// let l = [0.5f64.sin(), 0.0, 0.5f64.cos()];
    /// let fr = ev.eval(0, l, l); // retro direction
    /// assert!(fr > 0.0);
    /// assert_eq!(ev.eval(0, l, [0.0, 0.0, -1.0]), 0.0); // below the surface
    /// ```
    #[inline]
    pub fn eval(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        self.eval_lanes::<f64>((), ch, &[wi], &[wo], false)
    }

    /// `f_r(wi, wo) * cos(theta_o)`; 0 below the surface.
    #[inline]
    pub fn eval_cos(&self, ch: usize, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        self.eval_lanes::<f64>((), ch, &[wi], &[wo], true)
    }

    /// Every channel at once (e.g. RGB): `out[c] = f_r` of channel `c`, with
    /// the parametrization map computed once. `out` shorter than the channel
    /// count receives the first channels; extra entries are left alone.
    /// The values are those of [`Evaluator::eval`], channel by channel.
    pub fn eval_channels(&self, wi: [f64; 3], wo: [f64; 3], out: &mut [f64]) {
        let mut m = Mapped::new(());
        self.map_lanes::<f64>((), &[wi], &[wo], &mut m);
        for (ch, o) in out.iter_mut().take(self.channels.len()).enumerate() {
            *o = self.channel_lanes(&m, ch, false);
        }
    }

    /// Batch form of [`Evaluator::eval`]: `out[i] = f_r(wi[i], wo[i])` over
    /// the common length of the three slices. Bit for bit the values of
    /// single calls, computed eight or sixteen pairs at a time with the
    /// same operations in SIMD lanes: the fast way to evaluate many pairs.
    /// Panics if `ch` is not a channel of the model.
    ///
    /// ```
    /// # let m = ratbrdf_eval::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf")).unwrap();
    /// let ev = m.evaluator();
    /// let wi = vec![[0.5f64.sin(), 0.0, 0.5f64.cos()]; 100];
    /// let wo: Vec<[f64; 3]> = (0..100).map(|i| { let t = 0.01 * i as f64; [t.sin(), 0.0, t.cos()] }).collect();
    /// let mut fr = vec![0.0; 100];
    /// ev.eval_batch(0, &wi, &wo, &mut fr);
    /// assert_eq!(fr[37], ev.eval(0, wi[37], wo[37]));
    /// ```
    pub fn eval_batch(&self, ch: usize, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        self.batch(Job::One { ch, cos_weighted: false }, wi, wo, out);
    }

    /// Batch form of [`Evaluator::eval_cos`].
    pub fn eval_cos_batch(&self, ch: usize, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        self.batch(Job::One { ch, cos_weighted: true }, wi, wo, out);
    }

    /// Every channel for many pairs: `out[i * n + c]` is `f_r` of channel `c`
    /// at pair `i` (`n` = channel count; RGB models fill `r, g, b` per pair),
    /// over `min(wi.len(), wo.len(), out.len() / n)` pairs, the map computed
    /// once per pair. The values are those of [`Evaluator::eval`].
    pub fn eval_channels_batch(&self, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        self.batch(Job::AllChannels, wi, wo, out);
    }

    fn batch(&self, job: Job, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        #[cfg(all(target_arch = "x86_64", ratbrdf_avx512))]
        if let Some(proof) = Avx512Proof::detect() {
            self.batch_avx512(proof, job, wi, wo, out);
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(proof) = AvxProof::detect() {
            self.batch_avx(proof, job, wi, wo, out);
            return;
        }
        self.batch_lanes::<W8<W4>>((), job, wi, wo, out);
    }

    /// The batch with AVX lanes ([`W4Avx`] halves), from a function
    /// compiled with AVX enabled so that the lane operations inline into
    /// single 256-bit instructions. No FMA: every operation rounds as in the
    /// baseline build, and the results are the same bits.
    #[cfg(target_arch = "x86_64")]
    fn batch_avx(&self, proof: AvxProof, job: Job, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        #[target_feature(enable = "avx")]
        unsafe fn with_avx(
            ev: &Evaluator<'_>,
            proof: AvxProof,
            job: Job,
            wi: &[[f64; 3]],
            wo: &[[f64; 3]],
            out: &mut [f64],
        ) {
            ev.batch_lanes::<W8<W4Avx>>(proof, job, wi, wo, out);
        }
        // SAFETY: `with_avx` needs AVX, which `proof` shows the CPU has.
        unsafe { with_avx(self, proof, job, wi, wo, out) }
    }

    /// The batch with AVX-512 lanes ([`W8Avx512`]), from a function compiled
    /// with AVX-512 F and DQ enabled: eight pairs per register, two registers
    /// per value (sixteen pairs per pass). No FMA, as
    /// for [`Evaluator::batch_avx`]: the same bits.
    #[cfg(all(target_arch = "x86_64", ratbrdf_avx512))]
    #[clippy::msrv = "1.89"]
    fn batch_avx512(&self, proof: Avx512Proof, job: Job, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        #[target_feature(enable = "avx512f,avx512dq")]
        unsafe fn with_avx512(
            ev: &Evaluator<'_>,
            proof: Avx512Proof,
            job: Job,
            wi: &[[f64; 3]],
            wo: &[[f64; 3]],
            out: &mut [f64],
        ) {
            ev.batch_lanes::<W8<W8Avx512>>(proof, job, wi, wo, out);
        }
        // SAFETY: `with_avx512` needs AVX-512 F and DQ, which `proof` shows the CPU has.
        unsafe { with_avx512(self, proof, job, wi, wo, out) }
    }

    /// The batch loop: `T::N` pairs at a time, the tail one at a time.
    #[inline(always)]
    fn batch_lanes<T: Lane>(&self, cx: T::Ctx, job: Job, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [f64]) {
        let per_pair = match job {
            Job::One { .. } => 1,
            Job::AllChannels => self.channels.len(),
        };
        let n = (out.len() / per_pair.max(1)).min(wi.len()).min(wo.len());
        let (wi, wo, out) = (&wi[..n], &wo[..n], &mut out[..n * per_pair]);
        let mut m = Mapped::new(cx);
        let full = n - n % T::N;
        for start in (0..full).step_by(T::N) {
            let (a, b) = (&wi[start..start + T::N], &wo[start..start + T::N]);
            self.map_lanes::<T>(cx, a, b, &mut m);
            match job {
                Job::One { ch, cos_weighted } => self.channel_lanes(&m, ch, cos_weighted).write(&mut out[start..]),
                Job::AllChannels => {
                    let mut lanes = [0.0; 16];
                    for ch in 0..per_pair {
                        self.channel_lanes(&m, ch, false).write(&mut lanes);
                        for (i, &v) in lanes[..T::N].iter().enumerate() {
                            out[(start + i) * per_pair + ch] = v;
                        }
                    }
                }
            }
        }
        let mut m = Mapped::new(());
        for i in full..n {
            self.map_lanes::<f64>((), &[wi[i]], &[wo[i]], &mut m);
            match job {
                Job::One { ch, cos_weighted } => out[i] = self.channel_lanes(&m, ch, cos_weighted),
                Job::AllChannels => {
                    for ch in 0..per_pair {
                        out[i * per_pair + ch] = self.channel_lanes(&m, ch, false);
                    }
                }
            }
        }
    }
}

/// What a batch computes.
#[derive(Clone, Copy, Debug)]
enum Job {
    /// One channel, `f_r` or `f_r cos(theta_o)`.
    One { ch: usize, cos_weighted: bool },
    /// Every channel, `f_r`, interleaved per pair.
    AllChannels,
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

    /// Legendre polynomials up to degree 3 in closed form.
    fn legendre_closed(k: u32, u: f64) -> f64 {
        match k {
            0 => 1.0,
            1 => u,
            2 => (3.0 * u * u - 1.0) / 2.0,
            _ => (5.0 * u * u * u - 3.0 * u) / 2.0,
        }
    }

    /// Raw models of 1 to 6 inputs: the evaluator's general path against
    /// the plain sum over terms (a 1-D model once evaluated to 0: its term
    /// product read a row no dimension had filled).
    #[test]
    fn raw_models_of_every_dimension_match_the_plain_sum() {
        for dim in 1..=6usize {
            let idx = crate::basis::multi_indices(
                dim,
                &vec![3; dim],
                false,
                7.min(crate::basis::count_available(dim, &vec![3; dim], false)),
            )
            .unwrap();
            let n = idx.len();
            let m = Model {
                parametrization: Parametrization::raw(dim).unwrap(),
                basis: Basis::Legendre,
                prefactor: Prefactor::None,
                domain: DomainMap { min: vec![-2.0; dim], max: vec![3.0; dim] },
                output: OutputUnit::InvSteradian,
                channels: vec![Channel {
                    name: "0".into(),
                    p: Poly { indices: idx.clone(), coeffs: (0..n).map(|i| 1.0 + 0.25 * i as f64).collect() },
                    q: Poly { indices: idx[..1].to_vec(), coeffs: vec![2.0] },
                    stats: ChannelStats::default(),
                }],
                meta: vec![],
            };
            m.check().unwrap();
            let x: Vec<f64> = (0..dim).map(|j| -1.5 + 0.7 * j as f64).collect();
            let mut u = vec![0.0; dim];
            m.domain.to_unit(&x, &mut u);
            let plain: f64 = m.channels[0]
                .p
                .indices
                .iter()
                .zip(&m.channels[0].p.coeffs)
                .map(|(k, c)| c * k.iter().zip(&u).map(|(&kj, &uj)| legendre_closed(kj, uj)).product::<f64>())
                .sum();
            let got = m.eval_coords(0, &x);
            assert!((got - plain / 2.0).abs() < 1e-12, "{dim}-D: {got} vs {}", plain / 2.0);
            assert!(m.eval(0, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]).is_nan());
        }
        let mut bad = toy();
        bad.parametrization = Parametrization::Raw(0);
        assert!(bad.check().is_err());
        bad.parametrization = Parametrization::Raw(3);
        bad.prefactor = Prefactor::CosV;
        assert!(bad.check().unwrap_err().contains("no directions"));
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
    fn portable_and_avx_batches_agree() {
        let m = crate::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf")).unwrap();
        let ev = m.evaluator();
        let n = 101;
        let wi: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let t = 0.01 * i as f64;
                [t.sin(), 0.0, t.cos()]
            })
            .collect();
        let wo: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let t = 0.013 * i as f64;
                [t.sin() * 0.6, t.sin() * 0.8, t.cos()]
            })
            .collect();
        let mut a = vec![0.0; n];
        let job = Job::One { ch: 0, cos_weighted: false };
        ev.batch_lanes::<W8<W4>>((), job, &wi, &wo, &mut a);
        #[cfg(target_arch = "x86_64")]
        if let Some(proof) = AvxProof::detect() {
            let mut b = vec![0.0; n];
            ev.batch_avx(proof, job, &wi, &wo, &mut b);
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        #[cfg(all(target_arch = "x86_64", ratbrdf_avx512))]
        if let Some(proof) = Avx512Proof::detect() {
            let mut b = vec![0.0; n];
            ev.batch_avx512(proof, job, &wi, &wo, &mut b);
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        for i in 0..n {
            assert_eq!(a[i].to_bits(), ev.eval(0, wi[i], wo[i]).to_bits());
        }
    }

    /// Rows as long as the model's degrees (3 and 5 entries for the
    /// reference model) give the bits of longer rows (4 and 8), at points
    /// over the model's box and beyond it.
    #[test]
    fn short_rows_match_long_rows() {
        let m = crate::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf")).unwrap();
        let ev = m.evaluator();
        assert_eq!(ev.rows, RowLen::R3x5);
        let terms = &ev.channels[0];
        let n = 3000;
        for i in 0..n {
            let t = i as f64 / n as f64;
            let u = [2.2 * t - 1.1, 2.2 * ((7.0 * t) % 1.0) - 1.1, 2.2 * ((13.0 * t) % 1.0) - 1.1];
            let mut x = [0.0; MAX_DIM];
            m.domain.from_unit(&u, &mut x[..3]);
            let (p, q) = ev.parts3::<f64, 3, 5>(terms, &x);
            let (p8, q8) = ev.parts3::<f64, 4, 8>(terms, &x);
            assert_eq!((p.to_bits(), q.to_bits()), (p8.to_bits(), q8.to_bits()), "at u = {u:?}");
        }
    }

    #[test]
    fn evaluator_is_send_sync() {
        fn f<T: Send + Sync>() {}
        f::<Evaluator<'static>>();
        f::<Model>();
    }
}
