//! Parametrizations of a light/view direction pair, and their inverses.
//!
//! # Frame and conventions
//! Local shading frame with normal `n = (0,0,1)`; light `l` and view `v` are unit
//! vectors pointing away from the surface. Angles are in radians. All maps read and
//! write plain `f64` slices; conversions between parametrizations go through [`Dirs`].
//!
//! The 3-D maps are *isotropic*: [`Parametrization::from_dirs`] first rotates the pair
//! about `z` so that the light has azimuth 0, `l = (sin tl, 0, cos tl)` with
//! `tl = atan2(|l_xy|, l_z)`; when `l = n` the azimuth is undefined and no rotation is
//! applied. [`Parametrization::to_dirs`] always returns `l` in that canonical form.
//! "Projected" coordinates are `theta * (cos phi, sin phi)` of a polar angle `theta` and
//! an azimuth `phi`; they are smooth at `theta = 0`, where the azimuth is taken as 0.
//! Polar angles are computed as `atan2(sin, cos)` rather than `acos`, so no `acos`
//! argument ever needs clamping and small angles keep full precision.
//!
//! With the light at azimuth 0, all three projected maps give their third coordinate
//! the sign of `-v_y`, consistently.
//!
//! ## Native (`ISOTROPIC_TL_TV_PROJ_DPHI`, the data files' coordinates)
//! `(tl, tv cos dphi, tv sin dphi)` with `tv = atan2(|v_xy|, v_z)` and
//! `dphi = pl - pv` (method notes, section 1; ALTA's `from_cartesian`). With the light
//! at azimuth 0 the inverse is `v = (sin tv cos dphi, -sin tv sin dphi, cos tv)`, so
//! `(tl, tl, 0)` is the retro direction `v = l` and `(tl, -tl, 0)` the mirror
//! direction `v = (-lx, -ly, lz)`. (ALTA's `to_cartesian` uses `pv = +dphi`, the
//! opposite sign; an isotropic BRDF is even in `dphi`, so values do not depend on it.)
//!
//! ## Back (`SCHLICK_TL_TK_PROJ_DPHI`, with the paper's sign for `b`)
//! `v' = (-vx, -vy, vz)` (mirror of `v` about `n`), `b = normalize(v' + l)`,
//! `tb = atan2(|b_xy|, b_z)`, `pb = atan2(b_y, b_x)` (measured from the light's azimuth,
//! which is 0); coordinates `(tl, tb cos pb, tb sin pb)`. Retro `v = l` gives `b = n`,
//! i.e. `(tl, 0, 0)`. Mirror `v = (-lx,-ly,lz)` gives `v' = l`, hence `b = l` and
//! `(tl, tl, 0)`: `b` is tangent to the surface in the mirror direction only at grazing
//! incidence. `v' + l = 0` happens in the upper hemisphere only for grazing retro
//! (`v = l`, `lz = 0`); then `b = n`, the limit along the retro direction. Inverse:
//! `v' = 2 (l.b) b - l` (mirror of `l` about `b`), `v = (-v'x, -v'y, v'z)`; valid when
//! `v'z >= 0`. ALTA uses `k = normalize(v + l')`, `l' = (-lx,-ly,lz)`, i.e. `b` with x
//! and y negated: same `tb`, different signs of the planar coordinates.
//!
//! ## LightView (`RETRO_TL_TVL_PROJ_DPHI`)
//! `tvl = angle(l, v) = atan2(|l x v|, l.v)`; `a` is the angle at `l` from the great arc
//! `l -> n` to the great arc `l -> v`. With `l = (sin tl, 0, cos tl)` take the tangent
//! frame at `l`: `e1 = (-cos tl, 0, sin tl)` (towards `n`; for `tl = 0` the limit
//! `tl -> 0+`, i.e. `-x`) and `e2 = (0, -1, 0)`, so `(e1, e2, l)` is right-handed and
//! `a = atan2(v.e2, v.e1)` turns from `e1` towards `e2` (sign of `sin a` = sign of `-v_y`,
//! as in Native; ALTA's `from_cartesian` uses the same sign). Coordinates
//! `(tl, tvl cos a, tvl sin a)`; inverse `v = cos tvl l + sin tvl (cos a e1 + sin a e2)`.
//! This is the azimuthal-equidistant projection centred at `l`: a bijection from the
//! hemisphere onto its image for `tvl < pi`. Degenerate `sin tvl = 0`: `v = l` gives
//! `(tl, 0, 0)` (retro); `v = -l` (both grazing) gives `(tl, pi, 0)`, the arc through
//! `n`. Mirror gives `(tl, 2 tl, 0)`.
//!
//! ## Rusinkiewicz (`RUSIN_TH_TD_PD`)
//! `h = normalize(l + v)` (`n` if `l + v = 0`), `th = atan2(|h_xy|, h_z)`,
//! `ph = atan2(h_y, h_x)` (0 if `th = 0`); the difference vector is `l` in the frame
//! `t = Rz(ph) Ry(th) x`, `bi = Rz(ph) y`, `h`: `d = (l.t, l.bi, l.h)`,
//! `td = atan2(|d_xy|, d_z)`, `pd = atan2(d_y, d_x)` in `[-pi, pi]` (0 if `td = 0`).
//! Coordinates `(th, td, pd)` (not projected). Inverse with `ph = 0`:
//! `l = d_x t + d_y bi + d_z h`, `v = -d_x t - d_y bi + d_z h`, then the pair is rotated
//! to the canonical form. Swapping `l` and `v` keeps `th`, `td` and shifts `pd` by `pi`.
//! At `th = 0` or `td = 0` some coordinates are redundant; at `tl = 0` the inverse
//! cannot recover `v`'s azimuth (the coordinates are rotation invariant).
//!
//! ## Cartesian (`CARTESIAN`)
//! `(lx, ly, lz, vx, vy, vz)`, no rotation. Note: ALTA's `CARTESIAN` stores `v` first.
//!
//! # Robustness
//! No function panics on finite input. Input directions are normalised (a zero or
//! non-finite vector becomes `n`) and, in `from_dirs`/`to_dirs`, projected onto the
//! upper hemisphere (`z < 0` is set to 0, then renormalised). Inverse maps clamp polar
//! angles (`tl, tv, tb, th, td` to `[0, pi/2]`, `tvl` to `[0, pi]`) and clamp the
//! reconstructed `v` to the hemisphere, so they always return finite unit vectors.
//! Missing input coordinates read as 0; only the first `min(out.len(), dim())` outputs
//! are written.
//!
//! # Two forms of the forward map
//! The formulas above are what the careful form computes (rotate, then project). For
//! ordinary inputs (both directions strictly above the surface, lengths that normalise
//! without rescaling, planar parts whose squares do not underflow) a branch-free form
//! gives the same coordinates without the rotation: the view (or back vector) relative to
//! the light's azimuth has planar components `(l_xy . a_xy, l_xy x a_xy) / |l_xy|`. It is
//! written over SIMD lanes so that the evaluator's batches use it; `from_dirs` takes it
//! whenever it applies, and a property test checks that both forms agree. `atan2` is the
//! crate's own (see the private `math` module), so coordinates are the same on every
//! platform.

use crate::lanes::{dot as dot_lanes, Lane};
use crate::math::{self, atan2, atan2_lanes, atan_q1_lanes, unit_lanes, TINY_SQUARE};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// A pair of unit directions in the local shading frame (normal = +z).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dirs {
    /// Light direction (towards the light).
    pub l: [f64; 3],
    /// View direction (towards the viewer).
    pub v: [f64; 3],
}

/// The supported coordinate systems for a direction pair (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Parametrization {
    /// ALTA `ISOTROPIC_TL_TV_PROJ_DPHI`: (tl, tv cos dphi, tv sin dphi); the shared data files' own coordinates.
    Native,
    /// ALTA `RETRO_TL_TVL_PROJ_DPHI` light-view: (tl, tvl cos a, tvl sin a).
    LightView,
    /// Back vector (ALTA `SCHLICK_TL_TK_PROJ_DPHI`, with the paper's sign for b): (tl, tb cos pb, tb sin pb).
    Back,
    /// Rusinkiewicz `RUSIN_TH_TD_PD`: (theta_h, theta_d, phi_d).
    Rusinkiewicz,
    /// Cartesian (lx, ly, lz, vx, vy, vz), 6-D.
    Cartesian,
    /// Raw coordinates (ALTA `UNKNOWN_INPUT`): `n` inputs (1 to 6) taken as
    /// they are, with no directions behind them. A raw model is a plain
    /// rational function of its inputs: no prefactor, no direction maps;
    /// [`Parametrization::from_dirs`] gives NaN coordinates and the
    /// evaluator's direction calls return NaN (evaluate at coordinates).
    /// Not in [`Parametrization::ALL`], which lists the direction maps.
    Raw(u8),
}

const N: [f64; 3] = [0.0, 0.0, 1.0];

/// Most raw inputs a model can have (the evaluator's `MAX_DIM`).
pub const RAW_MAX_DIM: usize = 6;

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Normalise (see [`math::normalize`]); `None` for zero or non-finite input.
#[inline]
fn normalize(a: [f64; 3]) -> Option<[f64; 3]> {
    math::normalize(a)
}

/// `sqrt(x^2 + y^2)` for the components of (near-)unit vectors and of
/// coordinates (both bounded): the plain formula where it can neither
/// overflow nor underflow, the careful `hypot` otherwise.
#[inline]
fn hyp(x: f64, y: f64) -> f64 {
    let s2 = x * x + y * y;
    if s2 > TINY_SQUARE && s2 < 1e300 {
        s2.sqrt()
    } else {
        x.hypot(y)
    }
}

#[inline]
fn unit(a: [f64; 3]) -> [f64; 3] {
    normalize(a).unwrap_or(N)
}

/// Unit vector projected onto the closed upper hemisphere.
#[inline]
fn hemi(a: [f64; 3]) -> [f64; 3] {
    let mut u = unit(a);
    if u[2] < 0.0 {
        u[2] = 0.0;
        u = unit(u);
    }
    u
}

/// Rotate the pair about z so that l has azimuth 0 (identity when l_xy = 0).
#[inline]
fn canon(l: [f64; 3], v: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let s = hyp(l[0], l[1]);
    if s == 0.0 {
        return (l, v);
    }
    // Divisions, not a reciprocal: 1/s overflows for a subnormal s.
    let (c, sn) = (l[0] / s, l[1] / s);
    ([s, 0.0, l[2]], [c * v[0] + sn * v[1], -sn * v[0] + c * v[1], v[2]])
}

/// Projected polar coordinates `theta * (x, y) / |(x, y)|` of a vector (not
/// necessarily unit: the result depends only on its direction).
#[inline]
fn proj(a: [f64; 3]) -> (f64, f64) {
    let s = hyp(a[0], a[1]);
    if s > 0.0 {
        // `t * (x / s)`, not `(t / s) * x`: t / s overflows for a subnormal s.
        let t = atan2(s, a[2]);
        (t * (a[0] / s), t * (a[1] / s))
    } else {
        (0.0, 0.0)
    }
}

/// Inverse of a projection: (radius clamped to `[0, cap]`, cos az, sin az).
fn unproj(x: f64, y: f64, cap: f64) -> (f64, f64, f64) {
    let r = hyp(x, y).min(cap);
    if x == 0.0 && y == 0.0 {
        return (r, 1.0, 0.0);
    }
    let az = atan2(y, x);
    (r, az.cos(), az.sin())
}

fn clamp_angle(t: f64, cap: f64) -> f64 {
    t.max(0.0).min(cap)
}

fn light(tl: f64) -> [f64; 3] {
    [tl.sin(), 0.0, tl.cos()]
}

fn back_raw(l: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    unit([l[0] - v[0], l[1] - v[1], l[2] + v[2]])
}

/// True in lanes where `a` and `b` are both exactly zero.
#[inline(always)]
fn both_zero<T: Lane>(a: T, b: T) -> T::Mask {
    let zero = a.konst(0.0);
    a.eq(zero) & b.eq(zero)
}

/// Planar components of `a` rotated to the light's azimuth, times `s = |l_xy|`
/// (times 1 where there is no rotation: there `l_xy = 0`, the products
/// vanish and the masked terms take over).
#[inline(always)]
fn rotated<T: Lane>(l: [T; 3], norot: T::Mask, a: [T; 3]) -> (T, T) {
    (l[0] * a[0] + l[1] * a[1] + T::masked(norot, a[0]), l[0] * a[1] - l[1] * a[0] + T::masked(norot, a[1]))
}

/// `theta * (x, y) / |(x, y)|` of a vector whose planar components (`raw`,
/// squared length `r2`) were rotated to `(x, y)` times `scale`; clears `ok`
/// where `r2` may have underflowed.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn polar<T: Lane>(x: T, y: T, raw: [T; 3], r2: T, theta: T, scale: T, ok: &mut T::Mask) -> (T, T) {
    let (zero, tiny) = (x.konst(0.0), x.konst(TINY_SQUARE));
    *ok = *ok & (r2.gt(tiny) | both_zero(raw[0], raw[1]));
    let k = T::select(r2.gt(tiny), theta / (r2.sqrt() * scale), zero);
    (k * x, k * y)
}

impl Parametrization {
    /// Every direction parametrization, in declaration order (not [`Parametrization::Raw`]).
    pub const ALL: [Parametrization; 5] = [
        Parametrization::Native,
        Parametrization::LightView,
        Parametrization::Back,
        Parametrization::Rusinkiewicz,
        Parametrization::Cartesian,
    ];

    /// Number of coordinates: 3, 6 for [`Parametrization::Cartesian`], `n`
    /// (clamped to 1 ..= 6) for [`Parametrization::Raw`].
    pub fn dim(self) -> usize {
        match self {
            Parametrization::Cartesian => 6,
            Parametrization::Raw(n) => (n as usize).clamp(1, RAW_MAX_DIM),
            _ => 3,
        }
    }

    /// Raw coordinates of `dim` inputs, `None` unless `1 <= dim <= 6`.
    pub fn raw(dim: usize) -> Option<Self> {
        (1..=RAW_MAX_DIM).contains(&dim).then_some(Parametrization::Raw(dim as u8))
    }

    /// True for [`Parametrization::Raw`]: coordinates without directions.
    pub fn is_raw(self) -> bool {
        matches!(self, Parametrization::Raw(_))
    }

    /// ALTA's name of the parametrization (`"CARTESIAN"` for Cartesian).
    pub fn alta_name(self) -> &'static str {
        match self {
            Parametrization::Native => "ISOTROPIC_TL_TV_PROJ_DPHI",
            Parametrization::LightView => "RETRO_TL_TVL_PROJ_DPHI",
            Parametrization::Back => "SCHLICK_TL_TK_PROJ_DPHI",
            Parametrization::Rusinkiewicz => "RUSIN_TH_TD_PD",
            Parametrization::Cartesian => "CARTESIAN",
            Parametrization::Raw(_) => "UNKNOWN_INPUT",
        }
    }

    /// Parse an ALTA name (ASCII case-insensitive); `None` if unknown.
    pub fn from_alta_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.alta_name().eq_ignore_ascii_case(s))
    }

    /// Command-line / serde name: `"native"`, `"light-view"`, `"back"`, `"rusinkiewicz"`, `"cartesian"`.
    pub fn cli_name(self) -> &'static str {
        match self {
            Parametrization::Native => "native",
            Parametrization::LightView => "light-view",
            Parametrization::Back => "back",
            Parametrization::Rusinkiewicz => "rusinkiewicz",
            Parametrization::Cartesian => "cartesian",
            Parametrization::Raw(_) => "raw",
        }
    }

    /// Parse a command-line name (ASCII case-insensitive); `None` if unknown.
    pub fn from_cli_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.cli_name().eq_ignore_ascii_case(s))
    }

    /// Coordinate names for reports, e.g. `["tl", "tb cos pb", "tb sin pb"]`; length `dim()`.
    pub fn coord_names(self) -> &'static [&'static str] {
        match self {
            Parametrization::Native => &["tl", "tv cos dphi", "tv sin dphi"],
            Parametrization::LightView => &["tl", "tvl cos a", "tvl sin a"],
            Parametrization::Back => &["tl", "tb cos pb", "tb sin pb"],
            Parametrization::Rusinkiewicz => &["theta_h", "theta_d", "phi_d"],
            Parametrization::Cartesian => &["lx", "ly", "lz", "vx", "vy", "vz"],
            Parametrization::Raw(_) => &["x0", "x1", "x2", "x3", "x4", "x5"][..self.dim()],
        }
    }

    /// Forward map: directions -> coordinates (`out.len()` should be `dim()`; only the
    /// first `min(out.len(), dim())` entries are written). Isotropic 3-D maps first
    /// rotate the pair about z so the light lies in the x-z plane with azimuth 0
    /// (`l = (sin tl, 0, cos tl)`). Inputs are normalised and clamped to the hemisphere.
    pub fn from_dirs(self, d: &Dirs, out: &mut [f64]) {
        let (c, _) = self.coords(d);
        for (o, c) in out.iter_mut().zip(&c[..self.dim()]) {
            *o = *c;
        }
    }

    /// The forward map behind [`Parametrization::from_dirs`]: all coordinates
    /// (unused entries 0) and the pair as normalised and clamped to the
    /// hemisphere (before the rotation about z), whose `z` components the
    /// evaluator uses for its cosine factors. Ordinary inputs take the lane
    /// kernel [`Parametrization::coords_lanes`] (one lane), the others the
    /// careful path, exactly as the batch evaluator does per lane.
    #[inline]
    pub(crate) fn coords(self, d: &Dirs) -> ([f64; 6], Dirs) {
        let (c, l, v, ok) = self.coords_lanes::<f64>(d.l, d.v);
        if ok {
            (c, Dirs { l, v })
        } else {
            self.coords_careful(d)
        }
    }

    /// The forward map for `L` direction pairs at once, for ordinary inputs:
    /// both directions strictly above the surface, of a length that
    /// normalises without overflow, and no planar component so small that
    /// its square underflows. Returns the coordinates, the normalised pair and
    /// the mask of lanes that were ordinary; the others must go through
    /// [`Parametrization::coords_careful`].
    ///
    /// The isotropic maps do not rotate the pair (as the careful path does)
    /// but express the rotated components through dot and cross products
    /// with the light's azimuth: with `s = |l_xy|`, the view rotated to the
    /// light's azimuth has planar components `((l_xy . v_xy), (l_xy x v_xy)) / s`,
    /// and the back vector `b' = v' + l` likewise. The common `1/s` is folded
    /// into the one division per coordinate pair.
    #[inline(always)]
    pub(crate) fn coords_lanes<T: Lane>(self, l: [T; 3], v: [T; 3]) -> ([T; 6], [T; 3], [T; 3], T::Mask) {
        let zero = l[0].konst(0.0);
        let tiny = l[0].konst(TINY_SQUARE);
        let (l, okl) = unit_lanes(l);
        let (v, okv) = unit_lanes(v);
        let mut ok = okl & okv & l[2].gt(zero) & v[2].gt(zero);
        let s2 = l[0] * l[0] + l[1] * l[1];
        let s = s2.sqrt();
        // rot: the light has an azimuth to rotate by; s2 == 0: light at the normal, no rotation.
        let rot = s2.gt(tiny);
        // A planar part counts as zero only when both components are: a square that
        // underflowed goes to the careful path.
        ok = ok & (rot | both_zero(l[0], l[1]));
        let tl = atan_q1_lanes(s, l[2]);
        // Planar components of `a` rotated to the light's azimuth, times s (or times 1 without rotation).
        // Without rotation l_xy = 0, so the products vanish and the masked terms take over.
        let norot = !rot;
        let scale = s + T::masked(norot, zero.konst(1.0));
        let c: [T; 6] = match self {
            Parametrization::Native => {
                let sv2 = v[0] * v[0] + v[1] * v[1];
                let tv = atan_q1_lanes(sv2.sqrt(), v[2]);
                let (x, y) = rotated(l, norot, v);
                let (x, y) = polar(x, y, v, sv2, tv, scale, &mut ok);
                [tl, x, -y, zero, zero, zero]
            }
            Parametrization::Back => {
                let b = [l[0] - v[0], l[1] - v[1], l[2] + v[2]];
                let sb2 = b[0] * b[0] + b[1] * b[1];
                let tb = atan_q1_lanes(sb2.sqrt(), b[2]);
                let (x, y) = rotated(l, norot, b);
                let (x, y) = polar(x, y, b, sb2, tb, scale, &mut ok);
                [tl, x, y, zero, zero, zero]
            }
            Parametrization::LightView => {
                let (vx, vy) = rotated(l, norot, v);
                let (vx, vy) = (vx / scale, vy / scale);
                let p1 = -l[2] * vx + s * v[2];
                let p2 = -vy;
                let sp2 = p1 * p1 + p2 * p2;
                let cosv = dot_lanes(l, v);
                let t = atan2_lanes(sp2.sqrt(), cosv);
                let away = sp2.gt(tiny);
                ok = ok & (away | both_zero(p1, p2));
                let k = T::select(away, t / sp2.sqrt(), zero);
                let x = T::select(away, k * p1, T::select(cosv.ge(zero), zero, zero.konst(PI)));
                [tl, x, k * p2, zero, zero, zero]
            }
            Parametrization::Rusinkiewicz => {
                // Every Rusinkiewicz coordinate is invariant under rotation about z: no rotation needed.
                let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
                let n2 = dot_lanes(h, h);
                ok = ok & n2.gt(tiny);
                let inv = zero.konst(1.0) / n2.sqrt();
                let h = [h[0] * inv, h[1] * inv, h[2] * inv];
                let sh2 = h[0] * h[0] + h[1] * h[1];
                let sh = sh2.sqrt();
                let th = atan_q1_lanes(sh, h[2]);
                let az = sh2.gt(tiny);
                ok = ok & (az | both_zero(h[0], h[1]));
                let cp = T::select(az, h[0] / sh, zero.konst(1.0));
                let sp = T::select(az, h[1] / sh, zero);
                let t = [h[2] * cp, h[2] * sp, -sh];
                let bi = [-sp, cp, zero];
                let dd = [dot_lanes(l, t), dot_lanes(l, bi), dot_lanes(l, h)];
                let sd2 = dd[0] * dd[0] + dd[1] * dd[1];
                ok = ok & (sd2.gt(tiny) | both_zero(dd[0], dd[1]));
                let pd = T::select(sd2.gt(tiny), atan2_lanes(dd[1], dd[0]), zero);
                [th, atan_q1_lanes(sd2.sqrt(), dd[2]), pd, zero, zero, zero]
            }
            Parametrization::Cartesian => [l[0], l[1], l[2], v[0], v[1], v[2]],
            Parametrization::Raw(_) => [zero.konst(f64::NAN); 6],
        };
        (c, l, v, ok)
    }

    /// The careful forward map: any input (normalised with rescaling,
    /// clamped to the hemisphere, degenerate cases resolved as the module
    /// docs say); the pair is rotated to the light's azimuth first.
    pub(crate) fn coords_careful(self, d: &Dirs) -> ([f64; 6], Dirs) {
        let (l0, v0) = (hemi(d.l), hemi(d.v));
        let (l, v) = canon(l0, v0);
        let tl = atan2(l[0], l[2]);
        let c: [f64; 6] = match self {
            Parametrization::Native => {
                let (x, y) = proj(v);
                [tl, x, -y, 0.0, 0.0, 0.0]
            }
            Parametrization::Back => {
                // b = normalize(v' + l); proj only needs its direction.
                let (x, y) = proj([l[0] - v[0], l[1] - v[1], l[2] + v[2]]);
                [tl, x, y, 0.0, 0.0, 0.0]
            }
            Parametrization::LightView => {
                let (cl, sl) = (l[2], l[0]);
                let p1 = -cl * v[0] + sl * v[2];
                let p2 = -v[1];
                let s = hyp(p1, p2);
                let cosv = dot(l, v);
                let (x, y) = if s > 0.0 {
                    let t = atan2(s, cosv);
                    (t * (p1 / s), t * (p2 / s))
                } else if cosv >= 0.0 {
                    (0.0, 0.0)
                } else {
                    (PI, 0.0)
                };
                [tl, x, y, 0.0, 0.0, 0.0]
            }
            Parametrization::Rusinkiewicz => {
                let h = normalize([l[0] + v[0], l[1] + v[1], l[2] + v[2]]).unwrap_or(N);
                let sh = hyp(h[0], h[1]);
                let th = atan2(sh, h[2]);
                let (cp, sp) = if sh > 0.0 { (h[0] / sh, h[1] / sh) } else { (1.0, 0.0) };
                let t = [h[2] * cp, h[2] * sp, -sh];
                let bi = [-sp, cp, 0.0];
                let dd = [dot(l, t), dot(l, bi), dot(l, h)];
                let sd = hyp(dd[0], dd[1]);
                let pd = if sd > 0.0 { atan2(dd[1], dd[0]) } else { 0.0 };
                [th, atan2(sd, dd[2]), pd, 0.0, 0.0, 0.0]
            }
            Parametrization::Cartesian => [l0[0], l0[1], l0[2], v0[0], v0[1], v0[2]],
            Parametrization::Raw(_) => [f64::NAN; 6],
        };
        (c, Dirs { l: l0, v: v0 })
    }

    /// Inverse map: coordinates -> directions (`l` in the x-z plane with azimuth 0 for
    /// the 3-D isotropic maps). Out-of-range coordinates are clamped (module docs), so the
    /// result always holds finite unit vectors in the closed upper hemisphere.
    pub fn to_dirs(self, x: &[f64]) -> Dirs {
        let g = |i: usize| x.get(i).copied().unwrap_or(0.0);
        let tl = clamp_angle(g(0), FRAC_PI_2);
        let l = light(tl);
        match self {
            Parametrization::Native => {
                let (tv, c, s) = unproj(g(1), g(2), FRAC_PI_2);
                let st = tv.sin();
                Dirs { l, v: hemi([st * c, -st * s, tv.cos()]) }
            }
            Parametrization::Back => {
                let (tb, c, s) = unproj(g(1), g(2), FRAC_PI_2);
                let b = [tb.sin() * c, tb.sin() * s, tb.cos()];
                let k = 2.0 * dot(l, b);
                let vp = [k * b[0] - l[0], k * b[1] - l[1], k * b[2] - l[2]];
                Dirs { l, v: hemi([-vp[0], -vp[1], vp[2]]) }
            }
            Parametrization::LightView => {
                let (tvl, c, s) = unproj(g(1), g(2), PI);
                let (ct, st) = (tvl.cos(), tvl.sin());
                let e1 = [-tl.cos(), 0.0, tl.sin()];
                let v = [ct * l[0] + st * c * e1[0], -st * s, ct * l[2] + st * c * e1[2]];
                Dirs { l, v: hemi(v) }
            }
            Parametrization::Rusinkiewicz => {
                let th = clamp_angle(g(0), FRAC_PI_2);
                let td = clamp_angle(g(1), FRAC_PI_2);
                let pd = g(2);
                let (ch, sh) = (th.cos(), th.sin());
                let (st, ct) = (td.sin(), td.cos());
                let (dx, dy) = (st * pd.cos(), st * pd.sin());
                // t = (ch, 0, -sh), bi = (0, 1, 0), h = (sh, 0, ch)
                let lr = [dx * ch + ct * sh, dy, -dx * sh + ct * ch];
                let vr = [-dx * ch + ct * sh, -dy, dx * sh + ct * ch];
                let (l, v) = canon(hemi(lr), hemi(vr));
                Dirs { l, v }
            }
            Parametrization::Cartesian => Dirs { l: hemi([g(0), g(1), g(2)]), v: hemi([g(3), g(4), g(5)]) },
            // No directions behind raw coordinates: the normal, for a finite answer.
            Parametrization::Raw(_) => Dirs { l: N, v: N },
        }
    }

    /// Convenience: convert coordinates `x` of `self` into coordinates `out` of `to`,
    /// through [`Parametrization::to_dirs`] and [`Parametrization::from_dirs`].
    /// Raw coordinates convert only to themselves (a copy); to or from a
    /// direction map they give NaN.
    pub fn convert(self, to: Parametrization, x: &[f64], out: &mut [f64]) {
        if self.is_raw() || to.is_raw() {
            for (j, o) in out.iter_mut().enumerate().take(to.dim()) {
                *o = if self == to { x.get(j).copied().unwrap_or(0.0) } else { f64::NAN };
            }
            return;
        }
        to.from_dirs(&self.to_dirs(x), out);
    }
}

/// Cosine of the polar angle of direction `d` (view or light): `z` of the normalised
/// vector, in `[-1, 1]` (not clamped to the hemisphere); 1 for a zero vector.
pub fn cos_theta(d: [f64; 3]) -> f64 {
    unit(d)[2]
}

/// Back vector `b = normalize(v' + l)`, `v' = (-vx, -vy, vz)` the mirror of `v` about
/// `n`; inputs are normalised; `n` if degenerate (`v' + l = 0`, e.g. grazing retro).
pub fn back_vector(d: &Dirs) -> [f64; 3] {
    back_raw(unit(d.l), unit(d.v))
}

/// `cosB = b.n`, the z component of [`back_vector`]; 1 in the retro direction.
pub fn cos_b(d: &Dirs) -> f64 {
    back_vector(d)[2]
}

/// `cosR = max(l.v, 0)` of the normalised directions; 1 in the retro direction.
pub fn cos_r(d: &Dirs) -> f64 {
    dot(unit(d.l), unit(d.v)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::Parametrization::*;
    use super::*;
    use proptest::prelude::*;

    const ISO: [Parametrization; 4] = [Native, LightView, Back, Rusinkiewicz];
    const TMAX: f64 = 89.9 * PI / 180.0;

    fn sph(t: f64, p: f64) -> [f64; 3] {
        [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
    }
    fn pair(tl: f64, tv: f64, pv: f64) -> Dirs {
        Dirs { l: light(tl), v: sph(tv, pv) }
    }
    fn fwd(p: Parametrization, d: &Dirs) -> Vec<f64> {
        let mut o = vec![f64::NAN; p.dim()];
        p.from_dirs(d, &mut o);
        o
    }
    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }
    fn dirs_close(a: &Dirs, b: &Dirs, tol: f64) -> bool {
        close(&a.l, &b.l, tol) && close(&a.v, &b.v, tol)
    }
    fn wrap(a: f64) -> f64 {
        let r = (a + PI).rem_euclid(2.0 * PI) - PI;
        r.abs().min((r.abs() - 2.0 * PI).abs())
    }
    fn is_unit_hemi(a: [f64; 3]) -> bool {
        a.iter().all(|c| c.is_finite()) && (dot(a, a) - 1.0).abs() < 1e-12 && a[2] >= 0.0
    }
    fn finite_f64() -> impl Strategy<Value = f64> {
        use proptest::num::f64 as f;
        prop_oneof![-4.0..4.0f64, f::POSITIVE | f::NEGATIVE | f::NORMAL | f::SUBNORMAL | f::ZERO]
    }

    /// coords -> dirs -> coords on valid coordinates; a clamped view has v.z == 0
    /// exactly, so `v.z > 1e-3` keeps only coordinates whose inverse was not clamped.
    fn check_projected(p: Parametrization, x: [f64; 3]) -> Result<(), TestCaseError> {
        let d = p.to_dirs(&x);
        prop_assume!(d.v[2] > 1e-3);
        let y = fwd(p, &d);
        prop_assert!(close(&y, &x, 1e-9), "{:?}: {:?} -> {:?} -> {:?}", p, x, d, y);
        Ok(())
    }

    #[test]
    fn names_and_dims() {
        for p in Parametrization::ALL {
            assert_eq!(Parametrization::from_alta_name(p.alta_name()), Some(p));
            assert_eq!(Parametrization::from_alta_name(&p.alta_name().to_lowercase()), Some(p));
            assert_eq!(Parametrization::from_cli_name(p.cli_name()), Some(p));
            assert_eq!(Parametrization::from_cli_name(&p.cli_name().to_uppercase()), Some(p));
            assert_eq!(p.coord_names().len(), p.dim());
            let json = serde_json::to_string(&p).unwrap();
            assert_eq!(json, format!("\"{}\"", p.cli_name()));
            assert_eq!(serde_json::from_str::<Parametrization>(&json).unwrap(), p);
        }
        assert_eq!(Cartesian.dim(), 6);
        assert_eq!(Back.dim(), 3);
        assert_eq!(Parametrization::from_alta_name("RUSIN_TH_TD"), None);
        assert_eq!(Parametrization::from_cli_name("lightview"), None);
        let d = pair(0.3, 0.5, 1.0);
        let s = serde_json::to_string(&d).unwrap();
        assert_eq!(serde_json::from_str::<Dirs>(&s).unwrap(), d);
    }

    #[test]
    fn native_retro_and_mirror() {
        for tl in [0.0, 0.26, 0.52, 1.05, FRAC_PI_2] {
            let d = Native.to_dirs(&[tl, tl, 0.0]);
            assert!(close(&d.v, &d.l, 1e-15), "retro: v == l at {tl}");
            let m = Native.to_dirs(&[tl, -tl, 0.0]);
            assert!(close(&m.v, &[-m.l[0], -m.l[1], m.l[2]], 1e-15), "mirror at {tl}");
            assert!(close(&fwd(Native, &Dirs { l: light(tl), v: light(tl) }), &[tl, tl, 0.0], 1e-15));
        }
        // sign convention dphi = pl - pv: a view at azimuth +0.5 has negative sin coordinate
        let x = fwd(Native, &pair(0.4, 0.6, 0.5));
        assert!(close(&x, &[0.4, 0.6 * 0.5f64.cos(), -0.6 * 0.5f64.sin()], 1e-14), "{x:?}");
    }

    #[test]
    fn retro_maps() {
        for tl in [0.0, 0.26, 0.52, 1.05, TMAX] {
            let d = Dirs { l: light(tl), v: light(tl) };
            assert!(close(&fwd(Back, &d), &[tl, 0.0, 0.0], 1e-15));
            assert!(close(&fwd(LightView, &d), &[tl, 0.0, 0.0], 1e-15));
            // phi_d is undefined at theta_d = 0: check theta_h = tl, theta_d = 0 only
            assert!(close(&fwd(Rusinkiewicz, &d)[..2], &[tl, 0.0], 1e-15));
            assert!(close(&back_vector(&d), &N, 1e-15));
            assert!((cos_r(&d) - 1.0).abs() < 1e-15 && (cos_b(&d) - 1.0).abs() < 1e-15);
            for p in [Back, LightView] {
                assert!(dirs_close(&p.to_dirs(&[tl, 0.0, 0.0]), &d, 1e-15));
            }
        }
    }

    #[test]
    fn mirror_maps() {
        for tl in [0.1, 0.52, 1.05, 1.4] {
            let l = light(tl);
            let d = Dirs { l, v: [-l[0], 0.0, l[2]] };
            // b = l in the mirror direction (v' = l), not tangent unless grazing
            assert!(close(&back_vector(&d), &l, 1e-15));
            assert!(close(&fwd(Back, &d), &[tl, tl, 0.0], 1e-14));
            assert!(close(&fwd(LightView, &d), &[tl, 2.0 * tl, 0.0], 1e-14));
            assert!(close(&fwd(Rusinkiewicz, &d), &[0.0, tl, 0.0], 1e-14));
        }
        // grazing mirror: b tangent (b.z == 0), light-view at the antipode
        let d = Dirs { l: [1.0, 0.0, 0.0], v: [-1.0, 0.0, 0.0] };
        assert!(back_vector(&d)[2].abs() < 1e-15);
        assert!(close(&fwd(Back, &d), &[FRAC_PI_2, FRAC_PI_2, 0.0], 1e-15));
        assert!(close(&fwd(LightView, &d), &[FRAC_PI_2, PI, 0.0], 1e-15));
        assert!(dirs_close(&LightView.to_dirs(&[FRAC_PI_2, PI, 0.0]), &d, 1e-15));
    }

    #[test]
    fn degenerate_inputs_are_finite() {
        let g = [1.0, 0.0, 0.0];
        let cases = [
            Dirs { l: N, v: N },
            Dirs { l: N, v: sph(0.7, 2.0) },
            Dirs { l: g, v: g },                                // grazing retro: v' + l = 0
            Dirs { l: g, v: [-1.0, 0.0, 0.0] },                 // grazing mirror
            Dirs { l: g, v: [0.0, 1.0, 0.0] },                  // both grazing
            Dirs { l: [0.0; 3], v: [0.0, 0.0, -1.0] },          // zero and below horizon
            Dirs { l: [-0.0, -0.0, 1.0], v: [0.3, -0.2, 0.5] }, // signed zeros
        ];
        for d in &cases {
            for p in Parametrization::ALL {
                let x = fwd(p, d);
                assert!(x.iter().all(|c| c.is_finite()), "{p:?} {d:?} -> {x:?}");
                let e = p.to_dirs(&x);
                assert!(is_unit_hemi(e.l) && is_unit_hemi(e.v), "{p:?} {x:?} -> {e:?}");
            }
        }
        // grazing retro falls back to b = n, i.e. coords (pi/2, 0, 0)
        assert!(close(&fwd(Back, &cases[2]), &[FRAC_PI_2, 0.0, 0.0], 1e-15));
        // signed-zero light at the pole is not rotated by pi
        assert!(close(&fwd(Native, &cases[6]), &fwd(Native, &Dirs { l: N, ..cases[6] }), 0.0));
        // slices of the wrong length neither panic nor write out of range
        let mut short = [7.0; 2];
        Native.from_dirs(&cases[1], &mut short);
        assert_eq!(short[0], 0.0);
        let mut long = [7.0; 4];
        Back.from_dirs(&cases[1], &mut long);
        assert_eq!(long[3], 7.0);
        assert!(is_unit_hemi(Cartesian.to_dirs(&[]).v));
    }

    proptest! {
        #[test]
        fn dirs_round_trip(tl in 0.0..TMAX, tv in 0.0..TMAX, pv in -PI..PI) {
            let d = pair(tl, tv, pv);
            for p in ISO {
                let e = p.to_dirs(&fwd(p, &d));
                prop_assert!(dirs_close(&e, &d, 1e-9), "{:?}: {:?} -> {:?}", p, d, e);
            }
        }

        #[test]
        fn cartesian_round_trip(tl in 0.0..FRAC_PI_2, pl in -PI..PI, tv in 0.0..FRAC_PI_2, pv in -PI..PI) {
            let d = Dirs { l: sph(tl, pl), v: sph(tv, pv) };
            let x = fwd(Cartesian, &d);
            prop_assert!(close(&x, &[d.l, d.v].concat(), 1e-15));
            prop_assert!(dirs_close(&Cartesian.to_dirs(&x), &d, 1e-15));
        }

        #[test]
        fn native_coords_round_trip(tl in 0.0..FRAC_PI_2, tv in 0.0..1.57f64, a in -PI..PI) {
            let x = [tl, tv * a.cos(), tv * a.sin()];
            prop_assert!(close(&fwd(Native, &Native.to_dirs(&x)), &x, 1e-9));
        }

        #[test]
        fn back_coords_round_trip(tl in 0.0..FRAC_PI_2, r in 0.0..1.57f64, a in -PI..PI) {
            check_projected(Back, [tl, r * a.cos(), r * a.sin()])?;
        }

        #[test]
        fn light_view_coords_round_trip(tl in 0.0..FRAC_PI_2, r in 0.0..(PI - 1e-3), a in -PI..PI) {
            check_projected(LightView, [tl, r * a.cos(), r * a.sin()])?;
        }

        #[test]
        fn rusinkiewicz_coords_round_trip(th in 0.01..FRAC_PI_2, td in 0.01..FRAC_PI_2, pd in -PI..PI) {
            let d = Rusinkiewicz.to_dirs(&[th, td, pd]);
            prop_assume!(d.l[2] > 1e-3 && d.v[2] > 1e-3);
            let y = fwd(Rusinkiewicz, &d);
            prop_assert!((y[0] - th).abs() < 1e-9 && (y[1] - td).abs() < 1e-9 && wrap(y[2] - pd) < 1e-9,
                "{:?} -> {:?}", [th, td, pd], y);
        }

        #[test]
        fn rotation_invariance(tl in 0.01..TMAX, tv in 0.0..TMAX, pv in -PI..PI, al in -PI..PI) {
            let d = pair(tl, tv, pv);
            let rot = |a: [f64; 3]| [al.cos() * a[0] - al.sin() * a[1], al.sin() * a[0] + al.cos() * a[1], a[2]];
            let r = Dirs { l: rot(d.l), v: rot(d.v) };
            for p in ISO {
                prop_assert!(close(&fwd(p, &r), &fwd(p, &d), 1e-9), "{:?}", p);
            }
        }

        #[test]
        fn reciprocity(tl in 0.0..TMAX, tv in 0.0..TMAX, pv in -PI..PI) {
            let d = pair(tl, tv, pv);
            let s = Dirs { l: d.v, v: d.l };
            let (o, w) = (fwd(Native, &d), fwd(Native, &s));
            // swapped: (tv, tl cos(-dphi), tl sin(-dphi))
            prop_assert!((w[0] - tv).abs() < 1e-9 && (o[1].hypot(o[2]) - tv).abs() < 1e-9);
            prop_assert!((w[1] * tv - tl * o[1]).abs() < 1e-9 && (w[2] * tv + tl * o[2]).abs() < 1e-9);
            for p in [Back, LightView] {
                let (o, w) = (fwd(p, &d), fwd(p, &s));
                prop_assert!((w[0] - tv).abs() < 1e-9 && (o[0] - tl).abs() < 1e-9);
                prop_assert!((o[1].hypot(o[2]) - w[1].hypot(w[2])).abs() < 1e-9, "{:?} {:?} {:?}", p, o, w);
            }
            let (o, w) = (fwd(Rusinkiewicz, &d), fwd(Rusinkiewicz, &s));
            prop_assert!((o[0] - w[0]).abs() < 1e-9 && (o[1] - w[1]).abs() < 1e-9);
            if o[0] > 1e-3 && o[1] > 1e-3 {
                prop_assert!(wrap(w[2] - o[2] - PI) < 1e-8, "{:?} {:?}", o, w);
            }
            prop_assert!((cos_b(&d) - cos_b(&s)).abs() < 1e-12 && (cos_r(&d) - cos_r(&s)).abs() < 1e-12);
        }

        #[test]
        fn convert_round_trip(tl in 0.0..TMAX, tv in 0.0..TMAX, a in -PI..PI) {
            let x = [tl, tv * a.cos(), tv * a.sin()];
            for p in [LightView, Back, Rusinkiewicz, Cartesian] {
                let mut y = vec![0.0; p.dim()];
                Native.convert(p, &x, &mut y);
                let mut z = [0.0; 3];
                p.convert(Native, &y, &mut z);
                prop_assert!(close(&z, &x, 1e-9), "{:?}: {:?} -> {:?} -> {:?}", p, x, y, z);
            }
        }

        #[test]
        fn any_finite_input_is_safe(c in proptest::collection::vec(finite_f64(), 6)) {
            let d = Dirs { l: [c[0], c[1], c[2]], v: [c[3], c[4], c[5]] };
            prop_assert!(cos_theta(d.l).is_finite() && cos_b(&d).is_finite() && cos_r(&d).is_finite());
            prop_assert!(back_vector(&d).iter().all(|x| x.is_finite()));
            for p in Parametrization::ALL {
                let x = fwd(p, &d);
                prop_assert!(x.iter().all(|x| x.is_finite()), "{:?} {:?} -> {:?}", p, d, x);
                let e = p.to_dirs(&c);
                prop_assert!(is_unit_hemi(e.l) && is_unit_hemi(e.v), "{:?} {:?} -> {:?}", p, c, e);
            }
        }
    }

    #[test]
    fn helpers() {
        assert!((cos_theta([0.0, 3.0, 4.0]) - 0.8).abs() < 1e-15);
        assert!((cos_theta([0.0, 0.0, -2.0]) + 1.0).abs() < 1e-15);
        assert_eq!(cos_theta([0.0; 3]), 1.0);
        let d = Dirs { l: light(1.0), v: [-light(1.0)[0], 0.0, -light(1.0)[2]] };
        assert_eq!(cos_r(&d), 0.0);
        let e = pair(0.5, 0.3, 2.0);
        let b = back_vector(&e);
        let vp = [-e.v[0], -e.v[1], e.v[2]];
        let w = [vp[0] + e.l[0], vp[1] + e.l[1], vp[2] + e.l[2]];
        let len = dot(w, w).sqrt();
        assert!(close(&b, &[w[0] / len, w[1] / len, w[2] / len], 1e-15));
        assert!((cos_b(&e) - b[2]).abs() == 0.0 && (cos_r(&e) - dot(e.l, e.v)).abs() < 1e-15);
    }

    proptest! {
        /// The lane kernel (no rotation, products with the light's azimuth)
        /// and the careful path (rotate first) are the same map.
        #[test]
        fn fast_map_matches_careful_map(tl in 0.0..TMAX, pl in -PI..PI, tv in 0.0..TMAX, pv in -PI..PI, scale in 0.5f64..2.0) {
            let (l, v) = (sph(tl, pl), sph(tv, pv));
            let d = Dirs { l: [l[0] * scale, l[1] * scale, l[2] * scale], v };
            for p in Parametrization::ALL {
                let (fast, nl, nv, ok) = p.coords_lanes::<f64>(d.l, d.v);
                prop_assume!(ok);
                let nd = Dirs { l: nl, v: nv };
                let (careful, cd) = p.coords_careful(&d);
                // pd of Rusinkiewicz wraps at +-pi; compare angles modulo 2 pi there.
                for k in 0..p.dim() {
                    let diff = if p == Rusinkiewicz && k == 2 { wrap(fast[k] - careful[k]) } else { (fast[k] - careful[k]).abs() };
                    prop_assert!(diff <= 1e-12, "{:?} {:?}: {:?} vs {:?}", p, d, fast, careful);
                }
                prop_assert!(close(&nd.l, &cd.l, 1e-15) && close(&nd.v, &cd.v, 1e-15));
            }
        }
    }

    #[test]
    fn fast_map_declines_what_it_cannot_do() {
        let cases = [
            Dirs { l: [0.0, 0.0, -1.0], v: N },                // below the surface
            Dirs { l: [1e-200, 0.0, 1.0], v: sph(0.5, 1.0) },  // light azimuth underflows
            Dirs { l: [1e300, 0.0, 1e300], v: sph(0.5, 1.0) }, // huge length
            Dirs { l: [f64::NAN, 0.0, 1.0], v: N },            // NaN
        ];
        for d in &cases {
            assert!(!Back.coords_lanes::<f64>(d.l, d.v).3, "{d:?}");
            // ... and the public map still gives finite coordinates for them.
            assert!(fwd(Back, d).iter().all(|x| x.is_finite()), "{d:?}");
        }
        // light at the normal: no rotation, handled by the fast map
        let d = Dirs { l: N, v: sph(0.7, 2.0) };
        let (fast, _, _, ok) = Native.coords_lanes::<f64>(d.l, d.v);
        assert!(ok);
        assert!(close(&fast[..3], &Native.coords_careful(&d).0[..3], 1e-15));
    }
}
