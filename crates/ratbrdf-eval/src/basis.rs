//! Polynomial bases on `[-1, 1]` and their tensor products.
//!
//! A rational model is `f(x) = c(x) P(u) / Q(u)` where `u` is the fitting
//! coordinate mapped to `[-1, 1]^d` (see [`crate::model::DomainMap`]), and
//! `P = sum_k a_k B_k(u)`, `Q = sum_k b_k B_k(u)` with tensor-product basis
//! functions `B_k(u) = prod_j p_{k_j}(u_j)` indexed by a multi-index `k`.
//!
//! The 1-D families are evaluated by their three-term recurrences, never by
//! `cos(k acos u)`:
//!
//! * Chebyshev (first kind): `T_0 = 1`, `T_1 = u`, `T_{k+1} = 2 u T_k - T_{k-1}`.
//! * Legendre: `P_0 = 1`, `P_1 = u`, `(k+1) P_{k+1} = (2k+1) u P_k - k P_{k-1}`.
//! * Monomial: `u^k`.
//!
//! All three satisfy `|p_k(u)| <= 1` on `[-1, 1]`, which the pole
//! certificate of the fitting engine relies on (`sup |Q| <= sum |b_k|`).
//!
//! # Term order
//! Multi-indices are ordered by total degree `|k| = k_1 + ... + k_d`, then
//! lexicographically ascending (for `d = 3`, degree 1 comes as
//! `(0,0,1), (0,1,0), (1,0,0)`). A polynomial with `n` coefficients uses the
//! first `n` multi-indices of that order that respect the per-dimension
//! degree caps, so a model of size `n` is a prefix of one of size `n + 1`.
//! In **separable** mode only multi-indices with at most one non-zero entry
//! are kept (no cross terms).
//!
//! ```
//! use ratbrdf_eval::basis::{multi_indices, Basis};
//! let k = multi_indices(3, &[2, 8, 8], false, 4).unwrap();
//! assert_eq!(k, vec![vec![0, 0, 0], vec![0, 0, 1], vec![0, 1, 0], vec![1, 0, 0]]);
//! let mut t = [0.0; 4];
//! Basis::Chebyshev.eval_1d(0.5, &mut t);
//! assert!((t[2] - (2.0 * 0.25 - 1.0)).abs() < 1e-15);
//! ```

use serde::{Deserialize, Serialize};

/// Largest degree per dimension that a model may use. Fixed so that
/// evaluation works on stack arrays (no allocation per call).
pub const MAX_DEGREE: usize = 31;

/// Largest number of input dimensions (Cartesian `(l, v)` is 6-D).
pub const MAX_DIM: usize = 6;

/// A family of 1-D polynomials, combined into tensor products.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Basis {
    /// Chebyshev polynomials of the first kind (default: best conditioned of the three).
    #[default]
    Chebyshev,
    /// Legendre polynomials.
    Legendre,
    /// Plain powers `u^k` (ill-conditioned at high degree; offered for comparison).
    Monomial,
}

impl Basis {
    /// All bases, in a fixed order.
    pub const ALL: [Basis; 3] = [Basis::Chebyshev, Basis::Legendre, Basis::Monomial];

    /// Name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Basis::Chebyshev => "chebyshev",
            Basis::Legendre => "legendre",
            Basis::Monomial => "monomial",
        }
    }

    /// Fills `out[k] = p_k(u)` for `k = 0 .. out.len()` by recurrence.
    #[inline]
    pub fn eval_1d(self, u: f64, out: &mut [f64]) {
        let n = out.len();
        if n == 0 {
            return;
        }
        out[0] = 1.0;
        if n == 1 {
            return;
        }
        out[1] = u;
        // Running values instead of re-reading `out`: same operations, no
        // store-to-load round trip per step.
        match self {
            Basis::Chebyshev => {
                let (mut a, mut b) = (1.0, u);
                let two_u = 2.0 * u;
                for o in &mut out[2..] {
                    let c = two_u * b - a;
                    *o = c;
                    (a, b) = (b, c);
                }
            }
            Basis::Legendre => {
                let (mut a, mut b) = (1.0, u);
                for (k, o) in out.iter_mut().enumerate().skip(2) {
                    let kf = k as f64;
                    let c = ((2.0 * kf - 1.0) * u * b - (kf - 1.0) * a) / kf;
                    *o = c;
                    (a, b) = (b, c);
                }
            }
            Basis::Monomial => {
                let mut b = u;
                for o in &mut out[2..] {
                    b *= u;
                    *o = b;
                }
            }
        }
    }
}

impl Basis {
    /// Fills `val[k] = p_k(u)` and `der[k] = p_k'(u)` by the differentiated
    /// recurrences (`T'_{k+1} = 2 T_k + 2u T'_k - T'_{k-1}`;
    /// `(k+1) P'_{k+1} = (2k+1)(P_k + u P'_k) - k P'_{k-1}`; `(u^k)' = k u^(k-1)`).
    pub fn eval_1d_with_derivative(self, u: f64, val: &mut [f64], der: &mut [f64]) {
        let n = val.len().min(der.len());
        self.eval_1d(u, &mut val[..n]);
        if n == 0 {
            return;
        }
        der[0] = 0.0;
        if n == 1 {
            return;
        }
        der[1] = 1.0;
        for k in 2..n {
            der[k] = match self {
                Basis::Chebyshev => 2.0 * val[k - 1] + 2.0 * u * der[k - 1] - der[k - 2],
                Basis::Legendre => {
                    let kf = k as f64;
                    ((2.0 * kf - 1.0) * (val[k - 1] + u * der[k - 1]) - (kf - 1.0) * der[k - 2]) / kf
                }
                Basis::Monomial => k as f64 * val[k - 1],
            };
        }
    }
}

/// The first `count` multi-indices in `dim` dimensions, in the order described
/// in the module documentation, with `k_j <= caps[j]` (caps are clamped to
/// [`MAX_DEGREE`]). Returns `None` when fewer than `count` exist.
pub fn multi_indices(dim: usize, caps: &[usize], separable: bool, count: usize) -> Option<Vec<Vec<u32>>> {
    assert_eq!(caps.len(), dim, "one degree cap per dimension");
    let caps: Vec<usize> = caps.iter().map(|&c| c.min(MAX_DEGREE)).collect();
    let max_total: usize = caps.iter().sum();
    let mut out: Vec<Vec<u32>> = Vec::with_capacity(count);
    let mut cur = vec![0u32; dim];
    for total in 0..=max_total {
        if out.len() >= count {
            break;
        }
        enumerate_total(&caps, separable, total, 0, &mut cur, &mut out, count);
    }
    if out.len() == count {
        Some(out)
    } else {
        None
    }
}

/// A term family: which multi-indices a polynomial may use, and in which
/// order a size-`n` polynomial takes its first `n`.
///
/// Terms are ordered by their **weighted degree** `sum_j w_j k_j`, then by
/// total degree, then lexicographically ascending, so all weights 1 (the
/// default) give the total-degree order of the module documentation. A
/// larger weight makes a dimension's degrees dearer: with `w = (2, 1, 1)`
/// the incidence angle's first degree comes with the second degrees of the
/// other two coordinates. Dimensions listed in `even` keep only even
/// degrees, so the polynomial is even in that coordinate about the centre
/// of the domain box (for an isotropic BRDF, the mirror symmetry about the
/// plane of incidence; the fitting engine then centres the box in those
/// dimensions).
///
/// ```
/// use ratbrdf_eval::basis::TermFamily;
/// let f = TermFamily { weights: vec![2.0, 1.0, 1.0], even: vec![2] };
/// let k = f.indices(3, &[2, 8, 8], false, 20);
/// assert_eq!(k.len(), 20);
/// // (1, 0, 0) has weighted degree 2, as (0, 0, 2), and the lower total degree.
/// assert_eq!(&k[..5], &[vec![0, 0, 0], vec![0, 1, 0], vec![1, 0, 0], vec![0, 0, 2], vec![0, 2, 0]]);
/// assert!(k.iter().all(|k| k[2] % 2 == 0));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct TermFamily {
    /// Per-dimension degree weights, each finite and `> 0`; empty means all
    /// 1 (total degree). Default: empty.
    #[serde(default)]
    pub weights: Vec<f64>,
    /// Dimensions (0-based) with only even degrees. Default: none.
    #[serde(default)]
    pub even: Vec<usize>,
}

/// Resolution of weighted degrees when they are compared: sums closer than
/// this count as equal, so `0.1 + 0.2` ties with `0.3` (weights are user
/// input with a few digits; a finer difference is not a choice anyone made).
const WEIGHT_RESOLUTION: f64 = 1e-9;

impl TermFamily {
    /// The total-degree family (all weights 1, every degree).
    pub fn total_degree() -> TermFamily {
        TermFamily::default()
    }

    /// True for the total-degree order.
    pub fn is_total_degree(&self) -> bool {
        self.weights.iter().all(|&w| w == 1.0) && self.even.is_empty()
    }

    /// Short description for reports: `"total degree"`, `"weights 2,1,1"`,
    /// `"total degree, even in x2"`.
    pub fn label(&self, names: &[&str]) -> String {
        let mut s = if self.weights.iter().all(|&w| w == 1.0) {
            "total degree".to_string()
        } else {
            format!("weights {}", self.weights.iter().map(|w| format!("{w}")).collect::<Vec<_>>().join(","))
        };
        if !self.even.is_empty() {
            let dims: Vec<String> =
                self.even.iter().map(|&j| names.get(j).map_or(format!("x{j}"), |n| format!("'{n}'"))).collect();
            s += &format!(", even in {}", dims.join(" and "));
        }
        s
    }

    /// Checks the family against the input dimension; the message names the
    /// problem.
    pub fn validate(&self, dim: usize) -> Result<(), String> {
        if !self.weights.is_empty() && self.weights.len() != dim {
            return Err(format!("{} term weights for {dim} dimensions", self.weights.len()));
        }
        if let Some(w) = self.weights.iter().find(|w| !(w.is_finite() && **w > 0.0 && **w <= 1e6)) {
            return Err(format!("term weight {w} is not in (0, 1e6]"));
        }
        if let Some(j) = self.even.iter().find(|&&j| j >= dim) {
            return Err(format!("even dimension {j} does not exist in {dim} dimensions"));
        }
        Ok(())
    }

    fn weight(&self, j: usize) -> f64 {
        self.weights.get(j).copied().unwrap_or(1.0)
    }

    /// The first `count` multi-indices of the family under the caps (and
    /// without cross terms if `separable`), in the family's order; fewer
    /// when fewer exist. The family must have passed
    /// [`TermFamily::validate`] for `dim`.
    ///
    /// Work and memory are of the order of the terms it must look at, not
    /// of all terms under the caps (32^6 of them in 6-D without caps): it
    /// takes growing prefixes of the total-degree order until the
    /// `count`-th term's weighted degree is below `w_min` times the prefix's
    /// last total degree, where no term outside the prefix can precede it.
    pub fn indices(&self, dim: usize, caps: &[usize], separable: bool, count: usize) -> Vec<Vec<u32>> {
        let avail = count_available(dim, caps, separable);
        if count == 0 {
            return vec![];
        }
        if self.is_total_degree() {
            return multi_indices(dim, caps, separable, count.min(avail)).unwrap_or_default();
        }
        let w_min = (0..dim).map(|j| self.weight(j)).fold(f64::INFINITY, f64::min);
        let key = |k: &[u32]| {
            let w: f64 = k.iter().enumerate().map(|(j, &d)| self.weight(j) * d as f64).sum();
            (w / WEIGHT_RESOLUTION).round() as i64
        };
        let mut m = count.max(1).min(avail);
        loop {
            let prefix = multi_indices(dim, caps, separable, m).unwrap_or_default();
            let last_total: u32 = prefix.last().map_or(0, |k| k.iter().sum());
            let mut kept: Vec<(i64, Vec<u32>)> = prefix
                .into_iter()
                .filter(|k| self.even.iter().all(|&j| k.get(j).is_none_or(|d| d % 2 == 0)))
                .map(|k| (key(&k), k))
                .collect();
            // Stable: within a weighted degree, the total-degree order.
            kept.sort_by_key(|(w, _)| *w);
            // Terms outside the prefix have total degree >= last_total, so
            // weighted degree >= w_min * last_total.
            let bound = ((w_min * last_total as f64) / WEIGHT_RESOLUTION).round() as i64;
            let done = m == avail || (kept.len() >= count && kept[count - 1].0 < bound);
            if done {
                kept.truncate(count);
                return kept.into_iter().map(|(_, k)| k).collect();
            }
            m = m.saturating_mul(2).min(avail);
        }
    }
}

/// How many multi-indices exist in total under the given caps.
pub fn count_available(dim: usize, caps: &[usize], separable: bool) -> usize {
    let caps: Vec<usize> = caps.iter().take(dim).map(|&c| c.min(MAX_DEGREE)).collect();
    if separable {
        1 + caps.iter().sum::<usize>()
    } else {
        caps.iter().map(|&c| c + 1).product()
    }
}

fn enumerate_total(
    caps: &[usize],
    separable: bool,
    remaining: usize,
    j: usize,
    cur: &mut Vec<u32>,
    out: &mut Vec<Vec<u32>>,
    count: usize,
) {
    if out.len() >= count {
        return;
    }
    let dim = caps.len();
    if j == dim - 1 {
        if remaining <= caps[j] {
            cur[j] = remaining as u32;
            if !separable || cur.iter().filter(|&&k| k > 0).count() <= 1 {
                out.push(cur.clone());
            }
        }
        return;
    }
    // Lexicographically ascending: the first coordinate grows slowest.
    for k in 0..=remaining.min(caps[j]) {
        cur[j] = k as u32;
        enumerate_total(caps, separable, remaining - k, j + 1, cur, out, count);
        if out.len() >= count {
            return;
        }
    }
    cur[j] = 0;
}

/// Per-dimension maximum degree used by a list of multi-indices.
pub fn max_degrees(indices: &[Vec<u32>], dim: usize) -> Vec<usize> {
    let mut d = vec![0usize; dim];
    for k in indices {
        for (j, &kj) in k.iter().enumerate() {
            d[j] = d[j].max(kj as usize);
        }
    }
    d
}

/// 1-D basis tables for one point: `table[j][k] = p_k(u_j)`, on the stack.
#[derive(Clone, Copy, Debug)]
pub struct Tables {
    /// The table rows, one per dimension.
    pub t: [[f64; MAX_DEGREE + 1]; MAX_DIM],
}

impl Tables {
    /// Evaluates the 1-D bases of every dimension up to `degrees[j]`.
    #[inline]
    pub fn new(basis: Basis, u: &[f64], degrees: &[usize]) -> Tables {
        let mut t = [[0.0; MAX_DEGREE + 1]; MAX_DIM];
        for (j, (&uj, &dj)) in u.iter().zip(degrees).enumerate() {
            basis.eval_1d(uj, &mut t[j][..=dj.min(MAX_DEGREE)]);
        }
        Tables { t }
    }

    /// The tensor-product basis function for multi-index `k`.
    #[inline]
    pub fn term(&self, k: &[u32]) -> f64 {
        let mut v = 1.0;
        for (j, &kj) in k.iter().enumerate() {
            v *= self.t[j][kj as usize];
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive reference: closed forms / explicit sums, no recurrence.
    fn naive(basis: Basis, k: usize, u: f64) -> f64 {
        match basis {
            Basis::Chebyshev => (k as f64 * u.clamp(-1.0, 1.0).acos()).cos(),
            Basis::Monomial => u.powi(k as i32),
            Basis::Legendre => {
                // Explicit sum: P_k(u) = 2^-k sum_m C(k,m)^2 (u-1)^(k-m) (u+1)^m
                let mut s = 0.0;
                for m in 0..=k {
                    let c = binom(k, m);
                    s += c * c * (u - 1.0).powi((k - m) as i32) * (u + 1.0).powi(m as i32);
                }
                s / 2f64.powi(k as i32)
            }
        }
    }

    fn binom(n: usize, k: usize) -> f64 {
        (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
    }

    proptest! {
        #[test]
        fn recurrence_matches_naive(u in -1.0f64..=1.0, deg in 0usize..16) {
            for basis in Basis::ALL {
                let mut t = vec![0.0; deg + 1];
                basis.eval_1d(u, &mut t);
                for (k, &tk) in t.iter().enumerate() {
                    let r = naive(basis, k, u);
                    prop_assert!((tk - r).abs() <= 1e-9 * (1.0 + r.abs()), "{basis:?} k={k} u={u}: {tk} vs {r}");
                    prop_assert!(tk.abs() <= 1.0 + 1e-12, "|p_k| <= 1 on [-1,1]");
                }
            }
        }

        #[test]
        fn indices_respect_caps_and_order(c0 in 0usize..4, c1 in 0usize..6, c2 in 0usize..6, sep in any::<bool>()) {
            let caps = [c0, c1, c2];
            let n = count_available(3, &caps, sep);
            let all = multi_indices(3, &caps, sep, n).expect("count_available is exact");
            prop_assert!(multi_indices(3, &caps, sep, n + 1).is_none());
            let mut seen = std::collections::HashSet::new();
            for w in all.windows(2) {
                let (a, b) = (&w[0], &w[1]);
                let (ta, tb): (u32, u32) = (a.iter().sum(), b.iter().sum());
                prop_assert!(ta < tb || (ta == tb && a < b), "order {a:?} then {b:?}");
            }
            for k in &all {
                prop_assert!(seen.insert(k.clone()));
                for j in 0..3 { prop_assert!(k[j] as usize <= caps[j]); }
                if sep { prop_assert!(k.iter().filter(|&&x| x > 0).count() <= 1); }
            }
            // prefix property
            if n > 1 {
                let pre = multi_indices(3, &caps, sep, n - 1).unwrap();
                prop_assert_eq!(&pre[..], &all[..n - 1]);
            }
        }
    }

    proptest! {
        #[test]
        fn derivative_matches_finite_difference(u in -0.99f64..0.99, deg in 0usize..12) {
            for basis in Basis::ALL {
                let (mut v, mut d) = (vec![0.0; deg + 1], vec![0.0; deg + 1]);
                basis.eval_1d_with_derivative(u, &mut v, &mut d);
                let h = 1e-6;
                let (mut a, mut b) = (vec![0.0; deg + 1], vec![0.0; deg + 1]);
                basis.eval_1d(u + h, &mut a);
                basis.eval_1d(u - h, &mut b);
                for k in 0..=deg {
                    let fd = (a[k] - b[k]) / (2.0 * h);
                    prop_assert!((d[k] - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "{basis:?} k={k}: {} vs {fd}", d[k]);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn term_family_orders_by_weighted_degree(
            c0 in 0usize..4, c1 in 0usize..6, c2 in 0usize..6, sep in any::<bool>(),
            w in proptest::collection::vec(0.25f64..4.0, 3), even in proptest::option::of(0usize..3),
        ) {
            let caps = [c0, c1, c2];
            let n = count_available(3, &caps, sep);
            // All weights 1 and no even dimension: the total-degree order.
            prop_assert_eq!(TermFamily::total_degree().indices(3, &caps, sep, n), multi_indices(3, &caps, sep, n).unwrap());
            let f = TermFamily { weights: w.clone(), even: even.into_iter().collect() };
            prop_assert!(f.validate(3).is_ok());
            let k = f.indices(3, &caps, sep, n);
            // A shorter request is the prefix of the full order.
            for m in [0, 1, n / 3, n / 2] {
                prop_assert_eq!(&f.indices(3, &caps, sep, m)[..], &k[..m.min(k.len())]);
            }
            let wd = |k: &[u32]| k.iter().zip(&w).map(|(&d, w)| d as f64 * w).sum::<f64>();
            for p in k.windows(2) {
                prop_assert!(wd(&p[0]) <= wd(&p[1]) + 1e-8, "{:?} before {:?}", p[0], p[1]);
            }
            // Exactly the total-degree terms that pass the even filter.
            let mut a = k.clone();
            a.sort();
            let mut b: Vec<Vec<u32>> = multi_indices(3, &caps, sep, n).unwrap().into_iter()
                .filter(|k| even.is_none_or(|j| k[j] % 2 == 0)).collect();
            b.sort();
            prop_assert_eq!(a, b);
        }
    }

    #[test]
    fn term_family_validation() {
        assert!(TermFamily { weights: vec![1.0, 2.0], even: vec![] }.validate(3).is_err());
        assert!(TermFamily { weights: vec![1.0, 0.0, 1.0], even: vec![] }.validate(3).is_err());
        assert!(TermFamily { weights: vec![], even: vec![3] }.validate(3).is_err());
        assert!(TermFamily { weights: vec![3.0, 1.0, 1.0], even: vec![2] }.validate(3).is_ok());
        assert_eq!(
            TermFamily { weights: vec![2.0, 1.0, 1.0], even: vec![2] }.label(&["tl", "x", "y"]),
            "weights 2,1,1, even in 'y'"
        );
        // 6-D without caps: 32^6 terms exist; only a prefix is looked at.
        let f = TermFamily { weights: vec![2.0, 1.0, 1.0, 1.0, 1.0, 3.0], even: vec![] };
        let k = f.indices(6, &[31; 6], false, 50);
        assert_eq!(k.len(), 50);
        assert_eq!(k[0], vec![0; 6]);
        assert!(f.indices(6, &[31; 6], false, 0).is_empty());
    }

    #[test]
    fn separable_count() {
        assert_eq!(count_available(3, &[4, 4, 4], true), 13);
        assert_eq!(count_available(3, &[4, 4, 4], false), 125);
    }
}
