//! Elementary functions for the parametrization maps: a branch-free `atan2`
//! and a cheap normalisation.
//!
//! The maps from a direction pair to coordinates run once per BRDF
//! evaluation, and the platform's `atan2` (glibc's takes ~30 ns here) was the
//! largest single cost of the renderer path. [`atan2`] reduces the argument
//! with one division and selects, then evaluates a degree-23 odd polynomial:
//!
//! * `a = min(|x|, |y|) / max(|x|, |y|)` in `[0, 1]`;
//! * if `a > tan(pi/8)`, `atan(a) = pi/4 + atan(z)` with
//!   `z = (a - 1) / (a + 1) = (min - max) / (min + max)` (the same single
//!   division), else `z = a`; either way `|z| <= tan(pi/8)`;
//! * `atan(z) = z + z^3 R(z^2)` with `R` a near-minimax polynomial of degree
//!   10 ([`ATAN_R`]), evaluated by Estrin's scheme (four levels of dependent
//!   operations); then the octant and quadrant are restored
//!   (`pi/2 - r`, `pi - r`, sign of `y`).
//!
//! Every step is a plain IEEE operation (no fused multiply-add), so the
//! result is the same on every platform, for the fitting engine and for
//! renderers alike. Measured accuracy (test `atan2_matches_std`): within
//! `ATAN2_ULPS` (3) units in the last place of the platform's `atan2`.

use crate::lanes::{dot, Lane};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// `tan(pi/8)`, the switch point of the argument reduction.
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;

/// Coefficients of `R(w) = (atan(sqrt w) - sqrt w) / w^1.5`, lowest degree
/// first, on `w` in `[0, tan(pi/8)^2]`. From Chebyshev interpolation at 11
/// nodes in 60-digit arithmetic, converted to powers of `w` and rounded to
/// binary64 (docs/validation/atan_coeffs.py regenerates them). The
/// polynomial part alone is within 1.05 ulp of `atan` on `|z| <= tan(pi/8)`
/// (same script, 200,000 points).
pub(crate) const ATAN_R: [f64; 11] = [
    -0.333_333_333_333_333_3,
    0.199_999_999_999_955_2,
    -0.142_857_142_846_665_42,
    0.111_111_110_152_563_61,
    -0.090_909_045_781_239_03,
    0.076_921_831_908_260_87,
    -0.066_645_114_473_819_48,
    0.058_581_489_128_022_1,
    -0.050_854_497_379_402_6,
    0.039_231_658_295_587_19,
    -0.019_176_887_119_062_26,
];

/// Accuracy of [`atan2`] against the platform's `atan2`, in units in the last
/// place of the result (checked by the tests; the reduction adds up to one
/// rounding of `pi/4 + atan(z)` and one of `pi/2 - r` or `pi - r`).
#[cfg(test)]
pub(crate) const ATAN2_ULPS: f64 = 3.0;

/// `atan2(y, x)` in `[-pi, pi]` for finite inputs, `atan2(0, 0) = 0`; as
/// the standard function for signed zeros (`atan2(-0, 1) = -0`,
/// `atan2(-0, -1) = -pi`) except that `atan2(+-0, -0)` gives `+-0`, not
/// `+-pi`. Non-finite inputs give NaN or a value of no meaning; callers pass
/// finite coordinates of unit vectors. The scalar case of [`atan2_lanes`].
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    atan2_lanes(y, x)
}

/// [`atan2`] lane by lane: the same operations, so the same results.
#[inline(always)]
pub(crate) fn atan2_lanes<T: Lane>(y: T, x: T) -> T {
    let r = atan_q1_lanes(y, x);
    let r = T::select(x.lt(x.konst(0.0)), x.konst(PI) - r, r);
    r.copysign(y)
}

/// `atan(|y| / |x|)` in `[0, pi/2]` (0 for `y = x = 0`): [`atan2_lanes`]
/// without the quadrant restoration, for callers whose arguments are
/// non-negative (polar angles `atan2(sin, cos)` of directions above the
/// surface), where both give the same value.
#[inline(always)]
pub(crate) fn atan_q1_lanes<T: Lane>(y: T, x: T) -> T {
    let (ax, ay) = (x.abs(), y.abs());
    let steep = ay.gt(ax);
    let (mn, mx) = (ax.min_of(ay), ay.max_of(ax));
    // a = mn / mx > tan(pi/8)  <=>  mn > tan(pi/8) mx  (no division needed to decide)
    let big = mn.gt(mx * TAN_PI_8);
    // big: z = (mn - mx) / (mn + mx); else z = mn / mx (masked terms are +0;
    // mn and mx are +0 or more, and not NaN where big holds).
    let num = mn - T::masked_nonneg(big, mx);
    let den = mx + T::masked_nonneg(big, mn);
    let zero = x.konst(0.0);
    let z = T::select(den.gt(zero), num / den, zero);
    let w = z * z;
    // Estrin's scheme: pairs in w, then in w^2, w^4, w^8; four levels of
    // dependent operations instead of ten (the kernels are latency-bound).
    let c = &ATAN_R;
    let (w2, zw) = (w * w, z * w);
    let w4 = w2 * w2;
    let w8 = w4 * w4;
    let pair = |i: usize| w * c[i + 1] + c[i];
    let (q0, q1, q2, q3, q4) = (pair(0), pair(2), pair(4), pair(6), pair(8));
    let r0 = q1 * w2 + q0;
    let r1 = q3 * w2 + q2;
    let r2 = w2 * c[10] + q4;
    let poly = (r1 * w4 + r0) + r2 * w8;
    let r = z + zw * poly;
    let r = r + T::masked_nonneg(big, x.konst(FRAC_PI_4));
    T::select(steep, x.konst(FRAC_PI_2) - r, r)
}

/// Largest `|a.a - 1|` for which a direction counts as already normalised
/// and is used as given: a vector normalised in binary64 (as renderers pass
/// them) is within a few units of 2^-53 of unit length. Skipping the
/// renormalisation changes the result by less than this relative amount.
pub(crate) const UNIT_SLACK: f64 = 8.0 * f64::EPSILON;

/// Squared length range within which `a / sqrt(a.a)` can neither overflow nor
/// underflow (components of magnitude between 2^-500 and 2^500).
const SAFE_NORM2: (f64, f64) = (1e-300, 1e300);

/// Squares below this are treated as possibly underflowed: a planar length
/// `sqrt(x^2 + y^2)` is taken from the plain formula only above it (the
/// careful path uses `hypot`). `1e-300` leaves 8 decades above the smallest
/// normal number, so the square of a component of 1e-150 is still exact
/// to a few ulps.
pub(crate) const TINY_SQUARE: f64 = 1e-300;

/// [`normalize`] lane by lane for ordinary lengths: lanes of unit length
/// within [`UNIT_SLACK`] unchanged, others divided by their length (the same
/// operations as [`normalize`]); the mask tells which lanes had a length
/// that needs no rescaling.
#[inline(always)]
pub(crate) fn unit_lanes<T: Lane>(a: [T; 3]) -> ([T; 3], T::Mask) {
    let n2 = dot(a, a);
    let near = (n2 - 1.0).abs().le(n2.konst(UNIT_SLACK));
    if T::all(near) {
        return (a, near);
    }
    let safe = n2.gt(n2.konst(SAFE_NORM2.0)) & n2.lt(n2.konst(SAFE_NORM2.1));
    let inv = n2.konst(1.0) / n2.sqrt();
    let b = [T::select(near, a[0], a[0] * inv), T::select(near, a[1], a[1] * inv), T::select(near, a[2], a[2] * inv)];
    (b, near | safe)
}

/// Unit vector along `a`; `None` for a zero or non-finite vector. Vectors of
/// unit length within [`UNIT_SLACK`] are returned unchanged; ordinary ones are
/// divided by their length; extreme magnitudes are rescaled first.
#[inline]
pub(crate) fn normalize(a: [f64; 3]) -> Option<[f64; 3]> {
    let n2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    if (n2 - 1.0).abs() <= UNIT_SLACK {
        return Some(a);
    }
    if n2 > SAFE_NORM2.0 && n2 < SAFE_NORM2.1 {
        let inv = 1.0 / n2.sqrt();
        return Some([a[0] * inv, a[1] * inv, a[2] * inv]);
    }
    normalize_scaled(a)
}

/// Overflow- and underflow-safe normalisation (scale by the largest component first).
#[cold]
fn normalize_scaled(a: [f64; 3]) -> Option<[f64; 3]> {
    let m = a[0].abs().max(a[1].abs()).max(a[2].abs());
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    let w = [a[0] / m, a[1] / m, a[2] / m];
    let len = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let u = [w[0] / len, w[1] / len, w[2] / len];
    u.iter().all(|c| c.is_finite()).then_some(u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        (a - b).abs() / (scale * f64::EPSILON / 2.0).max(f64::from_bits(1))
    }

    #[test]
    fn atan2_matches_std_on_a_sweep() {
        let mut worst: f64 = 0.0;
        let n = 200_000;
        for i in 0..=n {
            let t = -PI + 2.0 * PI * i as f64 / n as f64;
            for r in [1.0, 1e-3, 7.5, 1e-200, 1e200] {
                let (y, x) = (r * t.sin(), r * t.cos());
                let (a, b) = (atan2(y, x), y.atan2(x));
                worst = worst.max(ulps(a, b));
            }
        }
        assert!(worst <= ATAN2_ULPS, "worst {worst} ulp");
    }

    #[test]
    fn atan2_special_values() {
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(0.0, 1.0), 0.0);
        assert_eq!(atan2(1.0, 0.0), FRAC_PI_2);
        assert_eq!(atan2(-1.0, 0.0), -FRAC_PI_2);
        assert_eq!(atan2(0.0, -1.0), PI);
        assert_eq!(atan2(1.0, 1.0), FRAC_PI_4);
        assert!(atan2(1e-300, 1.0) == 1e-300);
        assert!(atan2(1.0, 1e300) > 0.0);
    }

    proptest! {
        #[test]
        fn atan2_matches_std(y in -1e3f64..1e3, x in -1e3f64..1e3) {
            let (a, b) = (atan2(y, x), y.atan2(x));
            prop_assert!(ulps(a, b) <= ATAN2_ULPS, "atan2({y}, {x}) = {a} vs {b}");
        }

        #[test]
        fn normalize_gives_unit_vectors(x in -1e6f64..1e6, y in -1e6f64..1e6, z in -1e6f64..1e6, e in -300i32..300) {
            let s = 10f64.powi(e);
            if let Some(u) = normalize([x * s, y * s, z * s]) {
                let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
                prop_assert!((n - 1.0).abs() < 1e-15, "{n}");
            } else {
                prop_assert!(x == 0.0 && y == 0.0 && z == 0.0 || !(x * s).is_finite() || (x*s == 0.0 && y*s == 0.0 && z*s == 0.0));
            }
        }
    }
}
