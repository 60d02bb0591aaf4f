//! Lanes of `f64` for the evaluation kernels.
//!
//! The evaluator's arithmetic (parametrization maps, `atan2`, basis rows,
//! term sums) is written once, generic over [`Lane`], and instantiated with
//! `f64` (one value) for [`crate::Evaluator::eval`] and with several lanes
//! for the batch form: [`W8`], two halves of [`W4`] (`wide::f64x4`, SSE2 on
//! the x86-64 baseline, NEON on aarch64) or, on x86-64 CPUs with AVX, of
//! `W4Avx` (AVX registers through `core::arch`); on CPUs with AVX-512, two
//! halves of `W8Avx512` (sixteen lanes in two AVX-512 registers). Every operation is the same
//! IEEE operation applied lane by lane (no fused multiply-add, no
//! reassociation; comparisons, selects, `max` and `min` defined identically
//! for every type), so a value computed in a batch is bit for bit the value
//! of the single call, on every platform (for results other than NaN: Rust
//! does not fix NaN payloads).
//!
//! Branches become lane selects: both sides are computed and
//! [`Lane::select`] keeps one per lane, so inputs that need a careful slow
//! path are flagged in a mask and redone one at a time by the caller.
//!
//! Only `Lane op f64` mixed forms exist (not `f64 op Lane`): kernels write
//! `u * 2.0`, or `T::splat(c) - x` for a constant on the left.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};
use wide::{f64x4, CmpEq, CmpGe, CmpGt, CmpLe, CmpLt};

/// A value of one or more `f64` lanes with the operations the kernels use.
pub(crate) trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// Lane-wise booleans.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;
    /// What it takes to make a value from scratch: nothing (`()`), or for
    /// the AVX lanes the proof that the CPU has AVX.
    type Ctx: Copy;
    /// Number of lanes.
    const N: usize;
    /// The context of an existing value.
    fn ctx(self) -> Self::Ctx;
    /// Every lane set to `x`.
    fn splat(cx: Self::Ctx, x: f64) -> Self;
    /// Lane `i` from `f(i)`.
    fn from_fn(cx: Self::Ctx, f: impl FnMut(usize) -> f64) -> Self;
    /// The x, y and z lanes of the vectors `a[..N]` (`a` holds at least `N`).
    #[inline(always)]
    fn load3(cx: Self::Ctx, a: &[[f64; 3]]) -> [Self; 3] {
        [Self::from_fn(cx, |i| a[i][0]), Self::from_fn(cx, |i| a[i][1]), Self::from_fn(cx, |i| a[i][2])]
    }
    /// Writes the lanes to `out[..N]`.
    fn write(self, out: &mut [f64]);
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// Sets lane `i`.
    fn set_lane(&mut self, i: usize, x: f64);
    /// Lane-wise square root.
    fn sqrt(self) -> Self;
    /// Lane-wise absolute value.
    fn abs(self) -> Self;
    /// Lane-wise `self` with the sign bit of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// `a` where `m` is set, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Lane-wise `self > o` (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// Lane-wise `self < o`.
    fn lt(self, o: Self) -> Self::Mask;
    /// Lane-wise `self <= o`.
    fn le(self, o: Self) -> Self::Mask;
    /// Lane-wise `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// Lane-wise `self == o`.
    fn eq(self, o: Self) -> Self::Mask;
    /// True when every lane of `m` is set.
    fn all(m: Self::Mask) -> bool;
    /// Lane `i` of `m`.
    fn mask_lane(m: Self::Mask, i: usize) -> bool;
    /// Lane-wise `if self > o { self } else { o }` (so `o` when either is
    /// NaN: the semantics of the SSE/AVX `max` instructions).
    fn max_of(self, o: Self) -> Self;
    /// Lane-wise `if self < o { self } else { o }`.
    fn min_of(self, o: Self) -> Self;
    /// `x` where `m` is set, `+0` elsewhere (a bitwise and).
    fn masked(m: Self::Mask, x: Self) -> Self;

    /// [`Lane::masked`] for `x` of `+0` or more, or NaN in lanes where `m`
    /// is clear: the same values, which a lane may compute another way. The
    /// scalar lane takes a minimum with `+inf` or `+0` (see its impl).
    #[inline(always)]
    fn masked_nonneg(m: Self::Mask, x: Self) -> Self {
        Self::masked(m, x)
    }

    /// Lane-wise clamp to `[lo, hi]` (as `f64::clamp` except that NaN gives
    /// `lo`, and `-0` clamped at `lo = 0` gives `+0`).
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        let cx = self.ctx();
        self.max_of(Self::splat(cx, lo)).min_of(Self::splat(cx, hi))
    }

    /// Lane-wise `self` where `self > 0`, else 0 (NaN gives 0).
    #[inline(always)]
    fn positive_part(self) -> Self {
        self.max_of(Self::splat(self.ctx(), 0.0))
    }

    /// A constant with the context of `self`.
    #[inline(always)]
    fn konst(self, x: f64) -> Self {
        Self::splat(self.ctx(), x)
    }
}

impl Lane for f64 {
    type Mask = bool;
    type Ctx = ();
    const N: usize = 1;

    #[inline(always)]
    fn ctx(self) {}
    #[inline(always)]
    fn splat(_: (), x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn from_fn(_: (), mut f: impl FnMut(usize) -> f64) -> f64 {
        f(0)
    }
    #[inline(always)]
    fn write(self, out: &mut [f64]) {
        out[0] = self;
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _: usize, x: f64) {
        *self = x;
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: f64) -> f64 {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn select(m: bool, a: f64, b: f64) -> f64 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn gt(self, o: f64) -> bool {
        self > o
    }
    #[inline(always)]
    fn lt(self, o: f64) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: f64) -> bool {
        self <= o
    }
    #[inline(always)]
    fn ge(self, o: f64) -> bool {
        self >= o
    }
    #[inline(always)]
    fn eq(self, o: f64) -> bool {
        self == o
    }
    #[inline(always)]
    fn all(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn mask_lane(m: bool, _: usize) -> bool {
        m
    }
    #[inline(always)]
    fn max_of(self, o: f64) -> f64 {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn min_of(self, o: f64) -> f64 {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn masked(m: bool, x: f64) -> f64 {
        if m {
            x
        } else {
            0.0
        }
    }
    /// `min(x, +inf)` is `x` and `min(x, +0)` is `+0` for the `x` this
    /// takes; unlike the `if` of [`Lane::masked`], which the compiler may
    /// turn into a branch (it does in `atan_q1_lanes`, whose reduction
    /// switch goes either way on ordinary data, and each misprediction
    /// stopped the next single call from overlapping this one), a minimum
    /// of a selected constant compiles to branch-free SSE2.
    #[inline(always)]
    fn masked_nonneg(m: bool, x: f64) -> f64 {
        x.min_of(if m { f64::INFINITY } else { 0.0 })
    }
}

/// Four lanes in SIMD registers (`wide::f64x4`: one AVX register, or two
/// SSE2 registers on the x86-64 baseline).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct W4(f64x4);

/// Mask of [`W4`]: all-ones or all-zeros bits per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct W4Mask(f64x4);

macro_rules! w4_ops {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for W4 {
            type Output = W4;
            #[inline(always)]
            fn $f(self, o: W4) -> W4 {
                W4(self.0 $op o.0)
            }
        }
        impl $tr<f64> for W4 {
            type Output = W4;
            #[inline(always)]
            fn $f(self, o: f64) -> W4 {
                W4(self.0 $op f64x4::splat(o))
            }
        }
    };
}
w4_ops!(Add, add, +);
w4_ops!(Sub, sub, -);
w4_ops!(Mul, mul, *);
w4_ops!(Div, div, /);

impl Neg for W4 {
    type Output = W4;
    #[inline(always)]
    fn neg(self) -> W4 {
        // Flips the sign bit, as scalar negation does.
        W4(self.0 ^ f64x4::splat(-0.0))
    }
}

impl BitAnd for W4Mask {
    type Output = W4Mask;
    #[inline(always)]
    fn bitand(self, o: W4Mask) -> W4Mask {
        W4Mask(self.0 & o.0)
    }
}

impl BitOr for W4Mask {
    type Output = W4Mask;
    #[inline(always)]
    fn bitor(self, o: W4Mask) -> W4Mask {
        W4Mask(self.0 | o.0)
    }
}

impl Not for W4Mask {
    type Output = W4Mask;
    #[inline(always)]
    fn not(self) -> W4Mask {
        W4Mask(!self.0)
    }
}

impl Lane for W4 {
    type Mask = W4Mask;
    type Ctx = ();
    const N: usize = 4;

    #[inline(always)]
    fn ctx(self) {}
    #[inline(always)]
    fn splat(_: (), x: f64) -> W4 {
        W4(f64x4::splat(x))
    }
    #[inline(always)]
    fn from_fn(_: (), mut f: impl FnMut(usize) -> f64) -> W4 {
        W4(f64x4::new([f(0), f(1), f(2), f(3)]))
    }
    #[inline(always)]
    fn write(self, out: &mut [f64]) {
        out[..4].copy_from_slice(&self.0.to_array());
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0.as_array_ref()[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, x: f64) {
        self.0.as_array_mut()[i] = x;
    }
    #[inline(always)]
    fn sqrt(self) -> W4 {
        W4(self.0.sqrt())
    }
    #[inline(always)]
    fn abs(self) -> W4 {
        W4(self.0.abs())
    }
    #[inline(always)]
    fn copysign(self, sign: W4) -> W4 {
        let s = f64x4::splat(-0.0);
        W4(self.0.abs() | (sign.0 & s))
    }
    #[inline(always)]
    fn select(m: W4Mask, a: W4, b: W4) -> W4 {
        W4(m.0.blend(a.0, b.0))
    }
    #[inline(always)]
    fn gt(self, o: W4) -> W4Mask {
        W4Mask(self.0.cmp_gt(o.0))
    }
    #[inline(always)]
    fn lt(self, o: W4) -> W4Mask {
        W4Mask(self.0.cmp_lt(o.0))
    }
    #[inline(always)]
    fn le(self, o: W4) -> W4Mask {
        W4Mask(self.0.cmp_le(o.0))
    }
    #[inline(always)]
    fn ge(self, o: W4) -> W4Mask {
        W4Mask(self.0.cmp_ge(o.0))
    }
    #[inline(always)]
    fn eq(self, o: W4) -> W4Mask {
        W4Mask(self.0.cmp_eq(o.0))
    }
    #[inline(always)]
    fn all(m: W4Mask) -> bool {
        m.0.move_mask() == 0b1111
    }
    #[inline(always)]
    fn mask_lane(m: W4Mask, i: usize) -> bool {
        (m.0.move_mask() >> i) & 1 == 1
    }
    #[inline(always)]
    fn max_of(self, o: W4) -> W4 {
        // On x86 `maxpd a, b` is exactly `a > b ? a : b`; elsewhere `wide`'s
        // max follows the platform (NEON gives NaN for a NaN input), so it
        // is spelled out as a compare and a select.
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        return W4(self.0.fast_max(o.0));
        #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
        return W4(self.0.cmp_gt(o.0).blend(self.0, o.0));
    }
    #[inline(always)]
    fn min_of(self, o: W4) -> W4 {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        return W4(self.0.fast_min(o.0));
        #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
        return W4(self.0.cmp_lt(o.0).blend(self.0, o.0));
    }
    #[inline(always)]
    fn masked(m: W4Mask, x: W4) -> W4 {
        W4(m.0 & x.0)
    }
}

/// Eight lanes: two four-lane halves side by side ([`W4`], or [`W4Avx`]
/// on x86-64 CPUs with AVX). Eight points per pass share each term's
/// offsets and coefficients.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct W8<H>([H; 2]);

/// Mask of [`W8`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct W8Mask<M>([M; 2]);

macro_rules! w8_ops {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<H: Lane> $tr for W8<H> {
            type Output = W8<H>;
            #[inline(always)]
            fn $f(self, o: W8<H>) -> W8<H> {
                W8([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
            }
        }
        impl<H: Lane> $tr<f64> for W8<H> {
            type Output = W8<H>;
            #[inline(always)]
            fn $f(self, o: f64) -> W8<H> {
                W8([self.0[0] $op o, self.0[1] $op o])
            }
        }
    };
}
w8_ops!(Add, add, +);
w8_ops!(Sub, sub, -);
w8_ops!(Mul, mul, *);
w8_ops!(Div, div, /);

impl<H: Lane> Neg for W8<H> {
    type Output = W8<H>;
    #[inline(always)]
    fn neg(self) -> W8<H> {
        W8([-self.0[0], -self.0[1]])
    }
}

impl<M: Copy + BitAnd<Output = M>> BitAnd for W8Mask<M> {
    type Output = W8Mask<M>;
    #[inline(always)]
    fn bitand(self, o: W8Mask<M>) -> W8Mask<M> {
        W8Mask([self.0[0] & o.0[0], self.0[1] & o.0[1]])
    }
}

impl<M: Copy + BitOr<Output = M>> BitOr for W8Mask<M> {
    type Output = W8Mask<M>;
    #[inline(always)]
    fn bitor(self, o: W8Mask<M>) -> W8Mask<M> {
        W8Mask([self.0[0] | o.0[0], self.0[1] | o.0[1]])
    }
}

impl<M: Copy + Not<Output = M>> Not for W8Mask<M> {
    type Output = W8Mask<M>;
    #[inline(always)]
    fn not(self) -> W8Mask<M> {
        W8Mask([!self.0[0], !self.0[1]])
    }
}

impl<H: Lane> Lane for W8<H> {
    type Mask = W8Mask<H::Mask>;
    type Ctx = H::Ctx;
    const N: usize = 2 * H::N;

    #[inline(always)]
    fn ctx(self) -> H::Ctx {
        self.0[0].ctx()
    }
    #[inline(always)]
    fn splat(cx: H::Ctx, x: f64) -> W8<H> {
        W8([H::splat(cx, x); 2])
    }
    #[inline(always)]
    fn from_fn(cx: H::Ctx, mut f: impl FnMut(usize) -> f64) -> W8<H> {
        let a = H::from_fn(cx, &mut f);
        let b = H::from_fn(cx, |i| f(i + H::N));
        W8([a, b])
    }
    #[inline(always)]
    fn load3(cx: H::Ctx, a: &[[f64; 3]]) -> [W8<H>; 3] {
        let (x, y) = (H::load3(cx, a), H::load3(cx, &a[H::N..]));
        [W8([x[0], y[0]]), W8([x[1], y[1]]), W8([x[2], y[2]])]
    }
    #[inline(always)]
    fn write(self, out: &mut [f64]) {
        self.0[0].write(&mut out[..H::N]);
        self.0[1].write(&mut out[H::N..]);
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i / H::N].lane(i % H::N)
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, x: f64) {
        self.0[i / H::N].set_lane(i % H::N, x);
    }
    #[inline(always)]
    fn sqrt(self) -> W8<H> {
        W8([self.0[0].sqrt(), self.0[1].sqrt()])
    }
    #[inline(always)]
    fn abs(self) -> W8<H> {
        W8([self.0[0].abs(), self.0[1].abs()])
    }
    #[inline(always)]
    fn copysign(self, sign: W8<H>) -> W8<H> {
        W8([self.0[0].copysign(sign.0[0]), self.0[1].copysign(sign.0[1])])
    }
    #[inline(always)]
    fn select(m: Self::Mask, a: W8<H>, b: W8<H>) -> W8<H> {
        W8([H::select(m.0[0], a.0[0], b.0[0]), H::select(m.0[1], a.0[1], b.0[1])])
    }
    #[inline(always)]
    fn gt(self, o: W8<H>) -> Self::Mask {
        W8Mask([self.0[0].gt(o.0[0]), self.0[1].gt(o.0[1])])
    }
    #[inline(always)]
    fn lt(self, o: W8<H>) -> Self::Mask {
        W8Mask([self.0[0].lt(o.0[0]), self.0[1].lt(o.0[1])])
    }
    #[inline(always)]
    fn le(self, o: W8<H>) -> Self::Mask {
        W8Mask([self.0[0].le(o.0[0]), self.0[1].le(o.0[1])])
    }
    #[inline(always)]
    fn ge(self, o: W8<H>) -> Self::Mask {
        W8Mask([self.0[0].ge(o.0[0]), self.0[1].ge(o.0[1])])
    }
    #[inline(always)]
    fn eq(self, o: W8<H>) -> Self::Mask {
        W8Mask([self.0[0].eq(o.0[0]), self.0[1].eq(o.0[1])])
    }
    #[inline(always)]
    fn all(m: Self::Mask) -> bool {
        H::all(m.0[0]) && H::all(m.0[1])
    }
    #[inline(always)]
    fn mask_lane(m: Self::Mask, i: usize) -> bool {
        H::mask_lane(m.0[i / H::N], i % H::N)
    }
    #[inline(always)]
    fn max_of(self, o: W8<H>) -> W8<H> {
        W8([self.0[0].max_of(o.0[0]), self.0[1].max_of(o.0[1])])
    }
    #[inline(always)]
    fn min_of(self, o: W8<H>) -> W8<H> {
        W8([self.0[0].min_of(o.0[0]), self.0[1].min_of(o.0[1])])
    }
    #[inline(always)]
    fn masked(m: Self::Mask, x: W8<H>) -> W8<H> {
        W8([H::masked(m.0[0], x.0[0]), H::masked(m.0[1], x.0[1])])
    }
}

/// The arithmetic operators of an x86 lane type `$t` (a vector `v` and a
/// proof `p`), from its broadcast, xor and arithmetic intrinsics: `$t op $t`,
/// `$t op f64` and negation (a sign-bit flip, as scalar negation).
#[cfg(target_arch = "x86_64")]
macro_rules! x86_arith {
    ($t:ident, $set1:ident, $xor:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
        x86_arith!(@op $t, $set1, Add, add, $add);
        x86_arith!(@op $t, $set1, Sub, sub, $sub);
        x86_arith!(@op $t, $set1, Mul, mul, $mul);
        x86_arith!(@op $t, $set1, Div, div, $div);
        impl Neg for $t {
            type Output = $t;
            #[inline(always)]
            fn neg(self) -> $t {
                $t { v: unsafe { $xor(self.v, $set1(-0.0)) }, p: self.p }
            }
        }
        impl PartialEq for $t {
            fn eq(&self, o: &$t) -> bool {
                (0..<$t as Lane>::N).all(|i| self.lane(i).to_bits() == o.lane(i).to_bits())
            }
        }
    };
    (@op $t:ident, $set1:ident, $tr:ident, $f:ident, $intr:ident) => {
        impl $tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                $t { v: unsafe { $intr(self.v, o.v) }, p: self.p }
            }
        }
        impl $tr<f64> for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: f64) -> $t {
                $t { v: unsafe { $intr(self.v, $set1(o)) }, p: self.p }
            }
        }
    };
}

/// The [`Lane`] methods that the x86 lane types spell alike, inside their
/// `impl Lane`, from the intrinsics of their width (`$cmp` gives the mask
/// type's value, which `self.mask` wraps).
#[cfg(target_arch = "x86_64")]
macro_rules! x86_lane_methods {
    ($t:ident, $n:literal, $proof:ident, $set1:ident, $storeu:ident, $loadu:ident, $sqrt:ident, $andnot:ident,
     $and:ident, $or:ident, $max:ident, $min:ident, $cmp:ident) => {
        #[inline(always)]
        fn ctx(self) -> $proof {
            self.p
        }
        #[inline(always)]
        fn splat(p: $proof, x: f64) -> $t {
            $t { v: unsafe { $set1(x) }, p }
        }
        #[inline(always)]
        fn write(self, out: &mut [f64]) {
            let out = &mut out[..$n];
            unsafe { $storeu(out.as_mut_ptr(), self.v) }
        }
        #[inline(always)]
        fn lane(self, i: usize) -> f64 {
            let mut a = [0.0; $n];
            self.write(&mut a);
            a[i]
        }
        #[inline(always)]
        fn set_lane(&mut self, i: usize, x: f64) {
            let mut a = [0.0; $n];
            self.write(&mut a);
            a[i] = x;
            self.v = unsafe { $loadu(a.as_ptr()) };
        }
        #[inline(always)]
        fn sqrt(self) -> $t {
            $t { v: unsafe { $sqrt(self.v) }, p: self.p }
        }
        #[inline(always)]
        fn abs(self) -> $t {
            $t { v: unsafe { $andnot($set1(-0.0), self.v) }, p: self.p }
        }
        #[inline(always)]
        fn copysign(self, sign: $t) -> $t {
            let v = unsafe {
                let s = $set1(-0.0);
                $or($andnot(s, self.v), $and(s, sign.v))
            };
            $t { v, p: self.p }
        }
        #[inline(always)]
        fn gt(self, o: $t) -> Self::Mask {
            self.mask(unsafe { $cmp::<_CMP_GT_OQ>(self.v, o.v) })
        }
        #[inline(always)]
        fn lt(self, o: $t) -> Self::Mask {
            self.mask(unsafe { $cmp::<_CMP_LT_OQ>(self.v, o.v) })
        }
        #[inline(always)]
        fn le(self, o: $t) -> Self::Mask {
            self.mask(unsafe { $cmp::<_CMP_LE_OQ>(self.v, o.v) })
        }
        #[inline(always)]
        fn ge(self, o: $t) -> Self::Mask {
            self.mask(unsafe { $cmp::<_CMP_GE_OQ>(self.v, o.v) })
        }
        #[inline(always)]
        fn eq(self, o: $t) -> Self::Mask {
            self.mask(unsafe { $cmp::<_CMP_EQ_OQ>(self.v, o.v) })
        }
        #[inline(always)]
        fn max_of(self, o: $t) -> $t {
            // `vmaxpd a, b` = `a > b ? a : b`, lane by lane (likewise `vminpd`).
            $t { v: unsafe { $max(self.v, o.v) }, p: self.p }
        }
        #[inline(always)]
        fn min_of(self, o: $t) -> $t {
            $t { v: unsafe { $min(self.v, o.v) }, p: self.p }
        }
    };
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::{AvxProof, W4Avx};

/// Four lanes in one AVX register, through `core::arch` intrinsics.
///
/// Every value carries an [`AvxProof`], a zero-sized token that only
/// [`AvxProof::detect`] makes, after checking that the CPU supports AVX:
/// so the safe methods below can only run where their instructions exist.
/// They are `#[inline(always)]` and meant to be inlined into a function
/// compiled with AVX enabled ([`crate::Evaluator`]'s batch entry point),
/// where they become single instructions.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::Lane;
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

    /// Proof that the running CPU supports AVX.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(crate) struct AvxProof(());

    impl AvxProof {
        /// `Some` when the CPU supports AVX (checked at run time, cached by std).
        #[inline]
        pub(crate) fn detect() -> Option<AvxProof> {
            std::is_x86_feature_detected!("avx").then_some(AvxProof(()))
        }
    }

    /// Four `f64` lanes in an AVX register.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct W4Avx {
        v: __m256d,
        p: AvxProof,
    }

    /// Mask of [`W4Avx`]: all-ones or all-zeros bits per lane.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct W4AvxMask {
        m: __m256d,
        p: AvxProof,
    }

    // SAFETY (every `unsafe` block below and in the macros' expansions): the
    // intrinsics need AVX, and each call has an `AvxProof` at hand (in an
    // operand, or given as context), which exists only when
    // `AvxProof::detect` found AVX on this CPU.

    x86_arith!(W4Avx, _mm256_set1_pd, _mm256_xor_pd, _mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd, _mm256_div_pd);

    impl BitAnd for W4AvxMask {
        type Output = W4AvxMask;
        #[inline(always)]
        fn bitand(self, o: W4AvxMask) -> W4AvxMask {
            W4AvxMask { m: unsafe { _mm256_and_pd(self.m, o.m) }, p: self.p }
        }
    }

    impl BitOr for W4AvxMask {
        type Output = W4AvxMask;
        #[inline(always)]
        fn bitor(self, o: W4AvxMask) -> W4AvxMask {
            W4AvxMask { m: unsafe { _mm256_or_pd(self.m, o.m) }, p: self.p }
        }
    }

    impl Not for W4AvxMask {
        type Output = W4AvxMask;
        #[inline(always)]
        fn not(self) -> W4AvxMask {
            W4AvxMask { m: unsafe { _mm256_xor_pd(self.m, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) }, p: self.p }
        }
    }

    impl W4Avx {
        #[inline(always)]
        fn mask(self, m: __m256d) -> W4AvxMask {
            W4AvxMask { m, p: self.p }
        }
    }

    impl Lane for W4Avx {
        type Mask = W4AvxMask;
        type Ctx = AvxProof;
        const N: usize = 4;

        #[inline(always)]
        fn from_fn(p: AvxProof, mut f: impl FnMut(usize) -> f64) -> W4Avx {
            // Lane inserts, not four scalar stores read back as one vector
            // (which would stall store-to-load forwarding).
            let (a, b, c, d) = (f(0), f(1), f(2), f(3));
            W4Avx { v: unsafe { _mm256_setr_pd(a, b, c, d) }, p }
        }
        x86_lane_methods!(
            W4Avx,
            4,
            AvxProof,
            _mm256_set1_pd,
            _mm256_storeu_pd,
            _mm256_loadu_pd,
            _mm256_sqrt_pd,
            _mm256_andnot_pd,
            _mm256_and_pd,
            _mm256_or_pd,
            _mm256_max_pd,
            _mm256_min_pd,
            _mm256_cmp_pd
        );
        #[inline(always)]
        fn select(m: W4AvxMask, a: W4Avx, b: W4Avx) -> W4Avx {
            // blendv takes its second operand where the mask's sign bit is set.
            W4Avx { v: unsafe { _mm256_blendv_pd(b.v, a.v, m.m) }, p: a.p }
        }
        #[inline(always)]
        fn all(m: W4AvxMask) -> bool {
            unsafe { _mm256_movemask_pd(m.m) == 0b1111 }
        }
        #[inline(always)]
        fn mask_lane(m: W4AvxMask, i: usize) -> bool {
            (unsafe { _mm256_movemask_pd(m.m) } >> i) & 1 == 1
        }
        #[inline(always)]
        fn masked(m: W4AvxMask, x: W4Avx) -> W4Avx {
            W4Avx { v: unsafe { _mm256_and_pd(m.m, x.v) }, p: x.p }
        }
    }
}

#[cfg(all(target_arch = "x86_64", ratbrdf_avx512))]
pub(crate) use avx512::{Avx512Proof, W8Avx512};

/// Eight lanes in one AVX-512 register, through `core::arch` intrinsics.
///
/// As [`W4Avx`], every value carries a proof, [`Avx512Proof`], that the
/// running CPU has the instructions (AVX-512 F and DQ); the methods are
/// meant to be inlined into a function compiled with those features (the
/// [`crate::Evaluator`]'s batch entry point), where each becomes one
/// instruction on eight lanes. Masks live in mask registers (`__mmask8`).
/// The operations are the IEEE ones of the scalar type, lane by lane (no
/// fused multiply-add; `vmaxpd`/`vminpd` are `a > b ? a : b` and
/// `a < b ? a : b`), so results are the bits of the single call.
/// Compiled with Rust 1.89 or newer (`cfg(ratbrdf_avx512)`, set by the
/// build script), which has these intrinsics.
#[cfg(all(target_arch = "x86_64", ratbrdf_avx512))]
#[clippy::msrv = "1.89"]
mod avx512 {
    use super::Lane;
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

    /// Proof that the running CPU supports AVX-512 F and DQ.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(crate) struct Avx512Proof(());

    impl Avx512Proof {
        /// `Some` when the CPU supports AVX-512 F and DQ (checked at run
        /// time, cached by std).
        #[inline]
        pub(crate) fn detect() -> Option<Avx512Proof> {
            (std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512dq"))
                .then_some(Avx512Proof(()))
        }
    }

    /// Eight `f64` lanes in an AVX-512 register.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct W8Avx512 {
        v: __m512d,
        p: Avx512Proof,
    }

    /// Mask of [`W8Avx512`]: one bit per lane.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct W8Avx512Mask {
        m: __mmask8,
        p: Avx512Proof,
    }

    // SAFETY (every `unsafe` block below and in the macros' expansions): the
    // intrinsics need AVX-512 F (and DQ for the bitwise operations on `f64`
    // vectors), and each call has an `Avx512Proof` at hand (in an operand, or
    // given as context), which exists only when `Avx512Proof::detect` found
    // both on this CPU.

    x86_arith!(W8Avx512, _mm512_set1_pd, _mm512_xor_pd, _mm512_add_pd, _mm512_sub_pd, _mm512_mul_pd, _mm512_div_pd);

    impl BitAnd for W8Avx512Mask {
        type Output = W8Avx512Mask;
        #[inline(always)]
        fn bitand(self, o: W8Avx512Mask) -> W8Avx512Mask {
            W8Avx512Mask { m: self.m & o.m, p: self.p }
        }
    }

    impl BitOr for W8Avx512Mask {
        type Output = W8Avx512Mask;
        #[inline(always)]
        fn bitor(self, o: W8Avx512Mask) -> W8Avx512Mask {
            W8Avx512Mask { m: self.m | o.m, p: self.p }
        }
    }

    impl Not for W8Avx512Mask {
        type Output = W8Avx512Mask;
        #[inline(always)]
        fn not(self) -> W8Avx512Mask {
            W8Avx512Mask { m: !self.m, p: self.p }
        }
    }

    impl W8Avx512 {
        #[inline(always)]
        fn mask(self, m: __mmask8) -> W8Avx512Mask {
            W8Avx512Mask { m, p: self.p }
        }
    }

    impl Lane for W8Avx512 {
        type Mask = W8Avx512Mask;
        type Ctx = Avx512Proof;
        const N: usize = 8;

        #[inline(always)]
        fn from_fn(p: Avx512Proof, mut f: impl FnMut(usize) -> f64) -> W8Avx512 {
            let a: [f64; 8] = std::array::from_fn(&mut f);
            W8Avx512 { v: unsafe { _mm512_setr_pd(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]) }, p }
        }
        #[inline(always)]
        fn load3(p: Avx512Proof, a: &[[f64; 3]]) -> [W8Avx512; 3] {
            // The 24 values of eight vectors in three loads, then split into
            // their x, y and z lanes by two-source permutes.
            let a = &a[..8];
            let ptr = a.as_ptr().cast::<f64>();
            // SAFETY: `a` holds 8 * 3 contiguous `f64`; the loads are unaligned.
            let (r0, r1, r2) =
                unsafe { (_mm512_loadu_pd(ptr), _mm512_loadu_pd(ptr.add(8)), _mm512_loadu_pd(ptr.add(16))) };
            // Component c of vector i sits at 3 i + c: indices below 8 in r0,
            // 8..16 in r1 (first pass, r0:r1 as 0..16), 16..24 in r2 (second
            // pass, the first result:r2 with r2 as 8..16).
            let split = |c: i64| unsafe {
                let first = _mm512_setr_epi64(c, 3 + c, 6 + c, 9 + c, 12 + c, 15 + c, 0, 0);
                let t = _mm512_permutex2var_pd(r0, first, r1);
                let idx = |i: i64| if 3 * i + c < 16 { i } else { 3 * i + c - 16 + 8 };
                let second = _mm512_setr_epi64(idx(0), idx(1), idx(2), idx(3), idx(4), idx(5), idx(6), idx(7));
                W8Avx512 { v: _mm512_permutex2var_pd(t, second, r2), p }
            };
            [split(0), split(1), split(2)]
        }
        x86_lane_methods!(
            W8Avx512,
            8,
            Avx512Proof,
            _mm512_set1_pd,
            _mm512_storeu_pd,
            _mm512_loadu_pd,
            _mm512_sqrt_pd,
            _mm512_andnot_pd,
            _mm512_and_pd,
            _mm512_or_pd,
            _mm512_max_pd,
            _mm512_min_pd,
            _mm512_cmp_pd_mask
        );
        #[inline(always)]
        fn select(m: W8Avx512Mask, a: W8Avx512, b: W8Avx512) -> W8Avx512 {
            // The blend takes its second operand where the mask bit is set.
            W8Avx512 { v: unsafe { _mm512_mask_blend_pd(m.m, b.v, a.v) }, p: a.p }
        }
        #[inline(always)]
        fn all(m: W8Avx512Mask) -> bool {
            m.m == 0xff
        }
        #[inline(always)]
        fn mask_lane(m: W8Avx512Mask, i: usize) -> bool {
            (m.m >> i) & 1 == 1
        }
        #[inline(always)]
        fn masked(m: W8Avx512Mask, x: W8Avx512) -> W8Avx512 {
            W8Avx512 { v: unsafe { _mm512_maskz_mov_pd(m.m, x.v) }, p: x.p }
        }
    }
}

/// Lane-wise dot product `a.b`, summed in the order x, y, z.
#[inline(always)]
pub(crate) fn dot<T: Lane>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn w(a: [f64; 4]) -> W4 {
        W4(f64x4::new(a))
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits()
    }

    proptest! {
        /// Every operation of `W4` gives, lane by lane, the bits of the scalar one.
        #[test]
        fn w4_matches_scalar(a in proptest::array::uniform4(-1e3f64..1e3), b in proptest::array::uniform4(-1e3f64..1e3)) {
            let (x, y) = (w(a), w(b));
            let m = x.gt(y);
            for i in 0..4 {
                let (s, t) = (a[i], b[i]);
                prop_assert!(same((x + y).lane(i), s + t) && same((x - y).lane(i), s - t));
                prop_assert!(same((x * y).lane(i), s * t) && same((x / y).lane(i), s / t));
                prop_assert!(same((x * 3.0).lane(i), s * 3.0) && same((-x).lane(i), -s));
                prop_assert!(same(x.abs().sqrt().lane(i), s.abs().sqrt()));
                prop_assert!(same(x.copysign(y).lane(i), s.copysign(t)));
                prop_assert!(same(x.clamp(-10.0, 10.0).lane(i), Lane::clamp(s, -10.0, 10.0)));
                prop_assert!(same(x.positive_part().lane(i), s.positive_part()));
                prop_assert_eq!(W4::mask_lane(m, i), s > t);
                let larger = if s > t { s } else { t };
                prop_assert!(same(W4::select(m, x, y).lane(i), larger));
                prop_assert_eq!(W4::mask_lane(x.le(y) & !x.eq(y), i), s < t);
                prop_assert!(same(x.max_of(y).lane(i), s.max_of(t)) && same(x.min_of(y).lane(i), s.min_of(t)));
                prop_assert!(same(W4::masked(m, x).lane(i), f64::masked(s > t, s)));
            }
            prop_assert!(W4::all(m | !m));
        }
    }

    /// Lane by lane, every operation of `T` gives the bits of the scalar one,
    /// on windows of `T::N` special and ordinary values.
    #[cfg(target_arch = "x86_64")]
    fn lanes_match_scalar<T: Lane>(cx: T::Ctx) {
        let vals = [1.5, -2.25, 0.0, -0.0, 1e-300, -7e10, f64::NAN, f64::INFINITY, 3.0, 0.1, -1.0, 2.0];
        for a in vals.windows(T::N) {
            for b in vals.windows(T::N).rev() {
                let (x, y) = (T::from_fn(cx, |i| a[i]), T::from_fn(cx, |i| b[i]));
                let (m, le, eq) = (x.gt(y), x.le(y), x.eq(y));
                for i in 0..T::N {
                    let (s, t) = (a[i], b[i]);
                    assert!(same((x + y).lane(i), s + t) && same((x - y).lane(i), s - t));
                    assert!(same((x * y).lane(i), s * t) && same((x / y).lane(i), s / t));
                    assert!(same((x * 3.0).lane(i), s * 3.0) && same((-x).lane(i), -s));
                    assert!(same(x.abs().lane(i), s.abs()) && same(x.sqrt().lane(i), s.sqrt()));
                    assert!(same(x.copysign(y).lane(i), s.copysign(t)));
                    assert!(same(x.clamp(-10.0, 10.0).lane(i), Lane::clamp(s, -10.0, 10.0)));
                    assert!(same(x.max_of(y).lane(i), s.max_of(t)) && same(x.min_of(y).lane(i), s.min_of(t)));
                    assert_eq!(T::mask_lane(m, i), s > t);
                    assert_eq!(T::mask_lane(le & !eq, i), s < t);
                    assert_eq!(T::mask_lane(x.ge(y), i), s >= t);
                    assert_eq!(T::mask_lane(x.lt(y) | eq, i), s <= t);
                    let larger = if s > t { s } else { t };
                    assert!(same(T::select(m, x, y).lane(i), larger));
                    assert!(same(T::masked(m, x).lane(i), f64::masked(s > t, s)));
                }
                let mut z = x;
                z.set_lane(T::N - 2, 9.0);
                assert!(same(z.lane(T::N - 2), 9.0) && same(z.lane(1), a[1]));
                assert!(T::all(m | !m));
            }
        }
        let vecs: Vec<[f64; 3]> = (0..T::N).map(|i| [i as f64, 10.0 + i as f64, 20.0 + i as f64]).collect();
        let c = T::load3(cx, &vecs);
        for (i, v) in vecs.iter().enumerate() {
            for k in 0..3 {
                assert!(same(c[k].lane(i), v[k]));
            }
        }
    }

    /// The AVX lanes (when the CPU has AVX) give the bits of the scalar operations too.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_lanes_match_scalar() {
        let Some(p) = AvxProof::detect() else {
            eprintln!("no AVX on this CPU: skipped");
            return;
        };
        lanes_match_scalar::<W4Avx>(p);
    }

    /// The AVX-512 lanes (when the CPU has AVX-512 F and DQ) too, and their
    /// `load3`, which splits vectors into their components by permutes.
    #[cfg(all(target_arch = "x86_64", ratbrdf_avx512))]
    #[test]
    fn avx512_lanes_match_scalar() {
        let Some(p) = Avx512Proof::detect() else {
            eprintln!("no AVX-512 on this CPU: skipped");
            return;
        };
        lanes_match_scalar::<W8Avx512>(p);
    }

    #[test]
    fn special_values_match() {
        let v = [f64::NAN, -0.0, f64::INFINITY, 5.0];
        let x = w(v);
        for (i, &vi) in v.iter().enumerate() {
            assert!(same(x.clamp(-1.0, 1.0).lane(i), Lane::clamp(vi, -1.0, 1.0)), "{vi}");
            assert!(same(x.positive_part().lane(i), vi.positive_part()));
            assert!(same((-x).lane(i), -vi));
        }
        assert_eq!(Lane::clamp(f64::NAN, -1.0, 1.0), -1.0);
        assert_eq!(f64::NAN.positive_part(), 0.0);
    }
}
