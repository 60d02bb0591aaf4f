//! Parametric retroreflection models of the paper (section 4), as
//! evaluable types with parameter vectors, bounds and analytic derivatives.
//!
//! # Geometry
//! Light `l`, view `v` (unit, local frame, normal `n = +z`), `cl = l.n`,
//! `cv = v.n`; `v' = (-vx, -vy, vz)` the mirror of `v`, the back vector
//! `b = normalize(v' + l)` ([`ratbrdf_eval::param::back_vector`]). The two
//! retro cosines ([`RetroCosine`]):
//! * back: `cosB = b.n` ([`ratbrdf_eval::param::cos_b`]);
//! * light-view: `cosR = max(l.v, 0)` ([`ratbrdf_eval::param::cos_r`]).
//!
//! Both are 1 in the retro direction `v = l`.
//!
//! # Lobes ([`Lobe`]), `c` the chosen retro cosine
//! * Lafortune, retroreflective case `Cx = Cy > 0`: a sum of lobes
//!   `max(cx (lx vx + ly vy) + cz lz vz, 0)^n`; parameters `cx > 0`,
//!   `cz` free, `n > 0` per lobe. (`cx = cz = C` gives `C^n (l.v)^n`.)
//! * retro Blinn: `ks c^N`; parameters `ks > 0`, `N > 0`.
//! * retro Beckmann: `ks Db(c) / (4 cl cv)` with
//!   `Db = exp((c^2 - 1) / (a^2 c^2)) / (pi a^2 c^4)`; parameters `ks > 0`,
//!   `a > 0` (the apparent roughness of the retro lobe). The paper's
//!   `Db Fb G / (4 (l.n)(v.n))` has no `ks`: with it the height of the lobe
//!   is not tied to its width. `cl` and `cv` are clamped at `1e-3` below.
//! * retro ABC: `A / (1 + B (1 - c))^C`; parameters `A, B, C > 0`.
//!
//! # Factors
//! * Retro Fresnel (optional): `Fb = F(v'.b)` with Schlick's
//!   `F(u) = F0 + (1 - F0) (1 - u)^5`, `u` clamped to `[0, 1]`; parameter
//!   `F0` in `[0, 1]`. (`v'.b = l.b`, since `b` is halfway between them.)
//! * Smith shadowing for Gaussian (Beckmann) profiles (optional):
//!   `G = G1(cl) G1(cv)`, `G1 = 1 / (1 + Lambda(a))`,
//!   `Lambda(a) = (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi))`,
//!   `a = 1 / (ag tan theta) = cos / (ag sin)`; parameter `ag > 0`, the
//!   RMS slope of the shadowing profile (separate from the Beckmann `a`,
//!   which in the retro model is no longer a micro-surface roughness).
//!   `G1 = 1` at normal incidence and 0 at grazing.
//! * Diffuse (optional): a constant `kd >= 0`.
//!
//! Full model: `fr = lobe * Fb * G + kd` (a factor that is off is 1, an
//! absent `kd` is 0). Values are compared with the data as they are, in the
//! unit of the file (`#PARAM_OUT`), like the rational fit does.
//!
//! # Parameter vector
//! `[lobe parameters..., F0 (if Fresnel), ag (if shadowing), kd (if
//! diffuse)]`, in natural units; [`ParametricModel::params`] names them and
//! gives their bounds and the map from an unconstrained value used by the
//! fit ([`Transform`]: `exp` for positive parameters, a logistic for
//! `F0`). [`ParametricModel::eval_grad`] returns the value and the
//! analytic gradient with respect to the natural parameters.
//!
//! # Numerical guards
//! Values are clamped to `[-1e100, 1e100]` and non-finite derivatives set
//! to 0, so that an optimizer step into overflow is rejected, not fatal.

use crate::error::{Error, Result};
use ratbrdf_eval::param::{back_vector, cos_b, cos_r};
use ratbrdf_eval::{Dirs, Parametrization};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which retro cosine a lobe uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RetroCosine {
    /// `cosB = b.n`, the back parametrization's cosine.
    Back,
    /// `cosR = max(l.v, 0)`, the light-view parametrization's cosine.
    LightView,
}

impl RetroCosine {
    /// Both cosines, back first.
    pub const ALL: [RetroCosine; 2] = [RetroCosine::Back, RetroCosine::LightView];

    /// `"back"` or `"light-view"`, as the parametrizations.
    pub fn name(self) -> &'static str {
        match self {
            RetroCosine::Back => "back",
            RetroCosine::LightView => "light-view",
        }
    }

    /// The parametrization of the same name.
    pub fn parametrization(self) -> Parametrization {
        match self {
            RetroCosine::Back => Parametrization::Back,
            RetroCosine::LightView => Parametrization::LightView,
        }
    }
}

/// The lobe of a parametric model (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lobe {
    /// Retroreflective Lafortune lobes (`Cx = Cy > 0`), 1 to 8 of them.
    Lafortune {
        /// Number of lobes.
        lobes: usize,
    },
    /// Retro Blinn `ks c^N`.
    Blinn(RetroCosine),
    /// Retro Beckmann `ks Db(c) / (4 cl cv)`.
    Beckmann(RetroCosine),
    /// Retro ABC `A / (1 + B (1 - c))^C`.
    Abc(RetroCosine),
}

impl Lobe {
    /// Family name: `"Lafortune"`, `"Blinn"`, `"Beckmann"`, `"ABC"`.
    pub fn family(&self) -> &'static str {
        match self {
            Lobe::Lafortune { .. } => "Lafortune",
            Lobe::Blinn(_) => "Blinn",
            Lobe::Beckmann(_) => "Beckmann",
            Lobe::Abc(_) => "ABC",
        }
    }

    /// The retro cosine, if the lobe uses one (Lafortune does not).
    pub fn cosine(&self) -> Option<RetroCosine> {
        match self {
            Lobe::Lafortune { .. } => None,
            Lobe::Blinn(c) | Lobe::Beckmann(c) | Lobe::Abc(c) => Some(*c),
        }
    }
}

/// Map from an unconstrained value `q` (what the optimizer moves) to a
/// parameter `p` within its bounds `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transform {
    /// `p = q` (no bounds).
    Identity,
    /// `p = lo + exp(q)`: `p > lo`.
    Log,
    /// `p = lo + (hi - lo) / (1 + exp(-q))`: `lo < p < hi`.
    Logistic,
}

/// One parameter: name, bounds and the transform that enforces them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Name, e.g. `"ks"`, `"F0"`, `"cx1"`.
    pub name: String,
    /// Lower bound (exclusive under the transform).
    pub lo: f64,
    /// Upper bound (infinite for `Log` and `Identity`).
    pub hi: f64,
    /// How the bounds are enforced in a fit.
    pub transform: Transform,
}

impl ParamSpec {
    fn positive(name: impl Into<String>) -> Self {
        ParamSpec { name: name.into(), lo: 0.0, hi: f64::INFINITY, transform: Transform::Log }
    }

    /// Parameter from an unconstrained value.
    pub fn from_free(&self, q: f64) -> f64 {
        match self.transform {
            Transform::Identity => q,
            Transform::Log => self.lo + q.exp(),
            Transform::Logistic => self.lo + (self.hi - self.lo) / (1.0 + (-q).exp()),
        }
    }

    /// Unconstrained value of a parameter; values on or beyond a bound are
    /// first moved just inside it.
    pub fn to_free(&self, p: f64) -> f64 {
        match self.transform {
            Transform::Identity => p,
            Transform::Log => (p - self.lo).max(1e-300).ln(),
            Transform::Logistic => {
                let t = ((p - self.lo) / (self.hi - self.lo)).clamp(1e-12, 1.0 - 1e-12);
                (t / (1.0 - t)).ln()
            }
        }
    }

    /// `dp/dq` at the unconstrained value `q`.
    pub fn dp_dq(&self, q: f64) -> f64 {
        match self.transform {
            Transform::Identity => 1.0,
            Transform::Log => q.exp(),
            Transform::Logistic => {
                let s = 1.0 / (1.0 + (-q).exp());
                (self.hi - self.lo) * s * (1.0 - s)
            }
        }
    }

    /// True when `p` is within the bounds (inclusive).
    pub fn contains(&self, p: f64) -> bool {
        !p.is_nan() && p >= self.lo && p <= self.hi
    }
}

/// Everything a model needs from a direction pair, computed once per sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// `cl = l.n`.
    pub cos_l: f64,
    /// `cv = v.n`.
    pub cos_v: f64,
    /// `cosR = max(l.v, 0)`.
    pub cos_r: f64,
    /// `cosB = b.n`.
    pub cos_b: f64,
    /// Fresnel argument `u = v'.b`, in `[0, 1]`.
    pub fresnel_u: f64,
    /// `lx vx + ly vy` (Lafortune).
    pub lv_xy: f64,
    /// `lz vz` (Lafortune).
    pub lv_z: f64,
}

impl Geometry {
    /// The geometry of a direction pair (directions are normalised).
    pub fn new(d: &Dirs) -> Geometry {
        let n = |a: [f64; 3]| {
            let m = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if m > 0.0 && m.is_finite() {
                [a[0] / m, a[1] / m, a[2] / m]
            } else {
                [0.0, 0.0, 1.0]
            }
        };
        let (l, v) = (n(d.l), n(d.v));
        let b = back_vector(d);
        let vp = [-v[0], -v[1], v[2]];
        Geometry {
            cos_l: l[2],
            cos_v: v[2],
            cos_r: cos_r(d),
            cos_b: cos_b(d),
            fresnel_u: (vp[0] * b[0] + vp[1] * b[1] + vp[2] * b[2]).clamp(0.0, 1.0),
            lv_xy: l[0] * v[0] + l[1] * v[1],
            lv_z: l[2] * v[2],
        }
    }

    /// The retro cosine `c`.
    pub fn cos(&self, c: RetroCosine) -> f64 {
        match c {
            RetroCosine::Back => self.cos_b,
            RetroCosine::LightView => self.cos_r,
        }
    }
}

/// A parametric model: a lobe, optional retro Fresnel and Smith shadowing
/// factors, and an optional diffuse term (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ParametricModel {
    /// The lobe.
    pub lobe: Lobe,
    /// Multiply by the retro Fresnel term `Fb`.
    pub fresnel: bool,
    /// Multiply by the Smith shadowing term `G`.
    pub shadowing: bool,
    /// Add a diffuse constant `kd`.
    pub diffuse: bool,
}

/// Lower clamp of `cl` and `cv` in the Beckmann denominator.
pub const COS_FLOOR: f64 = 1e-3;
/// Magnitude cap of model values (module docs, numerical guards).
pub const VALUE_CAP: f64 = 1e100;

/// `erf(x)`, to about 1e-15: a series of positive terms for `|x| < 2`, the
/// continued fraction of `erfc` beyond.
pub fn erf(x: f64) -> f64 {
    if x < 0.0 {
        -erf(-x)
    } else if x < 2.0 {
        erf_series(x)
    } else {
        1.0 - erfc(x)
    }
}

/// `erfc(x) = 1 - erf(x)`, accurate in relative terms for large `x`.
pub fn erfc(x: f64) -> f64 {
    if x < 2.0 {
        1.0 - erf(x)
    } else {
        let mut t = x;
        for k in (1..=60).rev() {
            t = x + (k as f64 * 0.5) / t;
        }
        (-x * x).exp() / (PI.sqrt() * t)
    }
}

fn erf_series(x: f64) -> f64 {
    // erf(x) = 2/sqrt(pi) exp(-x^2) sum_n (2x^2)^n x / (1 3 5 ... (2n+1))
    let (x2, mut term, mut sum) = (2.0 * x * x, x, x);
    for n in 1..200 {
        term *= x2 / (2 * n + 1) as f64;
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    2.0 / PI.sqrt() * (-x * x).exp() * sum
}

/// Schlick's Fresnel `F0 + (1 - F0) (1 - u)^5`, `u` clamped to `[0, 1]`.
pub fn schlick(f0: f64, u: f64) -> f64 {
    let w = (1.0 - u.clamp(0.0, 1.0)).powi(5);
    f0 + (1.0 - f0) * w
}

/// Smith's masking `G1` for a Gaussian (Beckmann) slope profile of RMS
/// slope `alpha`, at a direction of cosine `cos_theta`, and `dG1/dalpha`.
/// `G1 = 1` for `cos_theta >= 1` or a non-positive `alpha` (a flat
/// profile), 0 for `cos_theta <= 0`.
pub fn smith_g1(cos_theta: f64, alpha: f64) -> (f64, f64) {
    if cos_theta >= 1.0 {
        return (1.0, 0.0);
    }
    if alpha.is_nan() || alpha <= 0.0 {
        return (1.0, 0.0);
    }
    if cos_theta.is_nan() || cos_theta <= 0.0 {
        return (0.0, 0.0);
    }
    let sin = (1.0 - cos_theta * cos_theta).sqrt();
    let a = cos_theta / (alpha * sin);
    if a.is_nan() || a <= 1e-12 {
        return (0.0, 0.0);
    }
    let e = (-a * a).exp();
    let sp = PI.sqrt();
    let lambda = 0.5 * (e / (a * sp) - erfc(a));
    let g = 1.0 / (1.0 + lambda);
    let dg = -e / (2.0 * a * sp * alpha) * g * g;
    (g, dg)
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

impl ParametricModel {
    /// A model with the given lobe and no optional factor or term.
    pub fn new(lobe: Lobe) -> Self {
        ParametricModel { lobe, fresnel: false, shadowing: false, diffuse: false }
    }

    /// Checks the model itself (the number of Lafortune lobes).
    pub fn validate(&self) -> Result<()> {
        if let Lobe::Lafortune { lobes } = self.lobe {
            if !(1..=8).contains(&lobes) {
                return Err(Error::Settings(format!("a Lafortune model needs 1 to 8 lobes, got {lobes}")));
            }
        }
        Ok(())
    }

    /// Display name, e.g. `"ABC back + Fresnel + Smith + kd"`.
    pub fn name(&self) -> String {
        self.compose(true)
    }

    /// Name without the retro cosine, e.g. `"ABC + Fresnel + Smith + kd"`.
    pub fn label(&self) -> String {
        self.compose(false)
    }

    fn compose(&self, cosine: bool) -> String {
        let mut s = match self.lobe {
            Lobe::Lafortune { lobes: 1 } => "Lafortune".to_string(),
            Lobe::Lafortune { lobes } => format!("Lafortune ({lobes} lobes)"),
            l => match l.cosine() {
                Some(c) if cosine => format!("{} {}", l.family(), c.name()),
                _ => l.family().to_string(),
            },
        };
        for (on, what) in [(self.fresnel, " + Fresnel"), (self.shadowing, " + Smith"), (self.diffuse, " + kd")] {
            if on {
                s += what;
            }
        }
        s
    }

    fn lobe_len(&self) -> usize {
        match self.lobe {
            Lobe::Lafortune { lobes } => 3 * lobes,
            Lobe::Blinn(_) | Lobe::Beckmann(_) => 2,
            Lobe::Abc(_) => 3,
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.lobe_len() + self.fresnel as usize + self.shadowing as usize + self.diffuse as usize
    }

    /// True for a model without parameters (never: every lobe has some).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Names, bounds and transforms of the parameters, in vector order.
    pub fn params(&self) -> Vec<ParamSpec> {
        let mut v = match self.lobe {
            Lobe::Lafortune { lobes } => (1..=lobes)
                .flat_map(|k| {
                    [
                        ParamSpec::positive(format!("cx{k}")),
                        ParamSpec {
                            name: format!("cz{k}"),
                            lo: f64::NEG_INFINITY,
                            hi: f64::INFINITY,
                            transform: Transform::Identity,
                        },
                        ParamSpec::positive(format!("n{k}")),
                    ]
                })
                .collect(),
            Lobe::Blinn(_) => vec![ParamSpec::positive("ks"), ParamSpec::positive("N")],
            Lobe::Beckmann(_) => vec![ParamSpec::positive("ks"), ParamSpec::positive("alpha")],
            Lobe::Abc(_) => vec![ParamSpec::positive("A"), ParamSpec::positive("B"), ParamSpec::positive("C")],
        };
        if self.fresnel {
            v.push(ParamSpec { name: "F0".into(), lo: 0.0, hi: 1.0, transform: Transform::Logistic });
        }
        if self.shadowing {
            v.push(ParamSpec::positive("alpha_g"));
        }
        if self.diffuse {
            v.push(ParamSpec::positive("kd"));
        }
        v
    }

    /// Checks a parameter vector: its length and the bounds.
    pub fn check_params(&self, p: &[f64]) -> Result<()> {
        self.validate()?;
        if p.len() != self.len() {
            return Err(Error::Settings(format!("{} takes {} parameters, got {}", self.name(), self.len(), p.len())));
        }
        for (s, &x) in self.params().iter().zip(p) {
            if !s.contains(x) {
                return Err(Error::Settings(format!(
                    "{}: parameter {} = {x} outside [{}, {}]",
                    self.name(),
                    s.name,
                    s.lo,
                    s.hi
                )));
            }
        }
        Ok(())
    }

    /// Value at one sample; `p` in natural units (see [`Self::params`]).
    pub fn eval(&self, p: &[f64], g: &Geometry) -> f64 {
        self.eval_inner(p, g, None)
    }

    /// Value and gradient with respect to `p` (`grad.len() == self.len()`).
    pub fn eval_grad(&self, p: &[f64], g: &Geometry, grad: &mut [f64]) -> f64 {
        self.eval_inner(p, g, Some(grad))
    }

    /// Value for a direction pair.
    pub fn eval_dirs(&self, p: &[f64], d: &Dirs) -> f64 {
        self.eval(p, &Geometry::new(d))
    }

    fn eval_inner(&self, p: &[f64], g: &Geometry, grad: Option<&mut [f64]>) -> f64 {
        let nl = self.lobe_len();
        let mut lg = [0.0f64; 24];
        let lobe = lobe_value(self.lobe, &p[..nl], g, &mut lg[..nl]);
        let mut k = nl;
        let (mut fres, mut dfres) = (1.0, 0.0);
        if self.fresnel {
            let w = (1.0 - g.fresnel_u).powi(5);
            fres = p[k] + (1.0 - p[k]) * w;
            dfres = 1.0 - w;
            k += 1;
        }
        let (mut shad, mut dshad) = (1.0, 0.0);
        if self.shadowing {
            let (gl, dgl) = smith_g1(g.cos_l, p[k]);
            let (gv, dgv) = smith_g1(g.cos_v, p[k]);
            shad = gl * gv;
            dshad = dgl * gv + gl * dgv;
            k += 1;
        }
        let kd = if self.diffuse { p[k] } else { 0.0 };
        let f = lobe * fres * shad + kd;
        if let Some(gr) = grad {
            for i in 0..nl {
                gr[i] = finite_or_zero(lg[i] * fres * shad);
            }
            let mut k = nl;
            if self.fresnel {
                gr[k] = finite_or_zero(lobe * dfres * shad);
                k += 1;
            }
            if self.shadowing {
                gr[k] = finite_or_zero(lobe * fres * dshad);
                k += 1;
            }
            if self.diffuse {
                gr[k] = 1.0;
            }
        }
        if f.is_nan() {
            VALUE_CAP
        } else {
            f.clamp(-VALUE_CAP, VALUE_CAP)
        }
    }
}

/// Lobe value and its gradient with respect to the lobe parameters.
fn lobe_value(lobe: Lobe, p: &[f64], g: &Geometry, grad: &mut [f64]) -> f64 {
    grad.iter_mut().for_each(|x| *x = 0.0);
    match lobe {
        Lobe::Lafortune { lobes } => {
            let mut f = 0.0;
            for k in 0..lobes {
                let (cx, cz, n) = (p[3 * k], p[3 * k + 1], p[3 * k + 2]);
                let d = cx * g.lv_xy + cz * g.lv_z;
                if d > 0.0 {
                    let v = d.powf(n);
                    let dn1 = n * d.powf(n - 1.0);
                    grad[3 * k] = dn1 * g.lv_xy;
                    grad[3 * k + 1] = dn1 * g.lv_z;
                    grad[3 * k + 2] = v * d.ln();
                    f += v;
                }
            }
            f
        }
        Lobe::Blinn(cs) => {
            let c = g.cos(cs).clamp(0.0, 1.0);
            let (ks, n) = (p[0], p[1]);
            if c <= 0.0 {
                return 0.0;
            }
            let cn = c.powf(n);
            grad[0] = cn;
            grad[1] = ks * cn * c.ln();
            ks * cn
        }
        Lobe::Beckmann(cs) => {
            let c = g.cos(cs).clamp(0.0, 1.0);
            let (ks, a) = (p[0], p[1]);
            if c <= 1e-6 {
                return 0.0;
            }
            let c2 = c * c;
            let t = (c2 - 1.0) / (a * a * c2);
            let d = t.exp() / (PI * a * a * c2 * c2);
            let den = 4.0 * g.cos_l.max(COS_FLOOR) * g.cos_v.max(COS_FLOOR);
            grad[0] = d / den;
            grad[1] = ks * d * (-2.0 * t / a - 2.0 / a) / den;
            ks * d / den
        }
        Lobe::Abc(cs) => {
            let c = g.cos(cs).clamp(0.0, 1.0);
            let (a, b, cc) = (p[0], p[1], p[2]);
            let base = 1.0 + b * (1.0 - c);
            let pw = base.powf(-cc);
            grad[0] = pw;
            grad[1] = -cc * a * pw / base * (1.0 - c);
            grad[2] = -a * pw * base.ln();
            a * pw
        }
    }
}

/// A model with its parameters: evaluable like a BRDF.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FittedModel {
    /// The model.
    pub model: ParametricModel,
    /// Its parameters in natural units.
    pub params: Vec<f64>,
}

impl FittedModel {
    /// A model with checked parameters.
    pub fn new(model: ParametricModel, params: Vec<f64>) -> Result<Self> {
        model.check_params(&params)?;
        Ok(FittedModel { model, params })
    }

    /// Value for a direction pair.
    pub fn eval(&self, d: &Dirs) -> f64 {
        self.model.eval_dirs(&self.params, d)
    }

    /// Value at coordinates `x` of parametrization `p`.
    pub fn eval_coords(&self, p: Parametrization, x: &[f64]) -> f64 {
        self.eval(&p.to_dirs(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_models() -> Vec<ParametricModel> {
        let mut v = vec![];
        for lobe in [
            Lobe::Lafortune { lobes: 1 },
            Lobe::Lafortune { lobes: 2 },
            Lobe::Blinn(RetroCosine::Back),
            Lobe::Blinn(RetroCosine::LightView),
            Lobe::Beckmann(RetroCosine::Back),
            Lobe::Beckmann(RetroCosine::LightView),
            Lobe::Abc(RetroCosine::Back),
            Lobe::Abc(RetroCosine::LightView),
        ] {
            for flags in 0..8 {
                v.push(ParametricModel {
                    lobe,
                    fresnel: flags & 1 != 0,
                    shadowing: flags & 2 != 0,
                    diffuse: flags & 4 != 0,
                });
            }
        }
        v
    }

    fn sample_params(m: &ParametricModel) -> Vec<f64> {
        let mut p = match m.lobe {
            Lobe::Lafortune { lobes } => {
                (0..lobes).flat_map(|k| [1.1 + 0.1 * k as f64, 0.9, 20.0 / (k + 1) as f64]).collect()
            }
            Lobe::Blinn(_) => vec![12.0, 80.0],
            Lobe::Beckmann(_) => vec![0.3, 0.12],
            Lobe::Abc(_) => vec![15.0, 300.0, 0.8],
        };
        if m.fresnel {
            p.push(0.4);
        }
        if m.shadowing {
            p.push(0.35);
        }
        if m.diffuse {
            p.push(0.05);
        }
        p
    }

    fn geometries() -> Vec<Geometry> {
        let mut g = vec![];
        for tl in [0.26, 0.52, 1.05] {
            for (tv, dphi) in [(0.2, 0.1), (0.5, -0.3), (1.1, 0.05), (tl, 0.0), (tl + 0.03, 0.02), (0.9, 1.2)] {
                let x = [tl, tv * f64::cos(dphi), tv * f64::sin(dphi)];
                g.push(Geometry::new(&Parametrization::Native.to_dirs(&x)));
            }
        }
        g
    }

    #[test]
    fn analytic_gradients_match_central_differences() {
        for m in all_models() {
            let p = sample_params(&m);
            m.check_params(&p).unwrap();
            for g in geometries() {
                let mut grad = vec![0.0; m.len()];
                let f = m.eval_grad(&p, &g, &mut grad);
                assert_eq!(f, m.eval(&p, &g));
                for k in 0..m.len() {
                    let h = 1e-6 * p[k].abs().max(1e-3);
                    let (mut a, mut b) = (p.clone(), p.clone());
                    a[k] += h;
                    b[k] -= h;
                    let fd = (m.eval(&a, &g) - m.eval(&b, &g)) / (2.0 * h);
                    let tol = 1e-5 * fd.abs().max(grad[k].abs()) + 1e-10 * f.abs().max(1.0);
                    assert!(
                        (fd - grad[k]).abs() <= tol,
                        "{} d/d{}: analytic {} central {} at {:?}",
                        m.name(),
                        m.params()[k].name,
                        grad[k],
                        fd,
                        g
                    );
                }
            }
        }
    }

    #[test]
    fn retro_values_and_cosines() {
        let tl = 0.5f64;
        let d = Parametrization::Back.to_dirs(&[tl, 0.0, 0.0]);
        let g = Geometry::new(&d);
        assert!((g.cos_b - 1.0).abs() < 1e-12 && (g.cos_r - 1.0).abs() < 1e-12);
        // Retro: v' . b = v' . n = cos tv.
        assert!((g.fresnel_u - tl.cos()).abs() < 1e-12);
        let blinn = ParametricModel::new(Lobe::Blinn(RetroCosine::Back));
        assert!((blinn.eval(&[7.0, 50.0], &g) - 7.0).abs() < 1e-12);
        let abc = ParametricModel::new(Lobe::Abc(RetroCosine::LightView));
        assert!((abc.eval(&[3.0, 100.0, 2.0], &g) - 3.0).abs() < 1e-12);
        let beck = ParametricModel::new(Lobe::Beckmann(RetroCosine::Back));
        let want = 1.0 / (PI * 0.01) / (4.0 * tl.cos() * tl.cos());
        assert!((beck.eval(&[1.0, 0.1], &g) / want - 1.0).abs() < 1e-12);
        let laf = ParametricModel::new(Lobe::Lafortune { lobes: 1 });
        assert!((laf.eval(&[1.0, 1.0, 30.0], &g) - 1.0).abs() < 1e-12, "(l.v)^n = 1 at retro");
        // Mirror direction: b = l, cosB = cos tl, cosR = cos(2 tl).
        let m = Geometry::new(&Parametrization::Native.to_dirs(&[tl, -tl, 0.0]));
        assert!((m.cos_b - tl.cos()).abs() < 1e-12 && (m.cos_r - (2.0 * tl).cos()).abs() < 1e-12);
        // Fresnel: F0 at u = 1, 1 at u = 0.
        assert_eq!(schlick(0.3, 1.0), 0.3);
        assert_eq!(schlick(0.3, 0.0), 1.0);
    }

    #[test]
    fn erf_and_smith() {
        for (x, want) in [
            (0.5, 0.5204998778130465),
            (1.0, 0.8427007929497149),
            (1.9, 0.9927904292352575),
            (2.0, 0.9953222650189527),
            (-1.0, -0.8427007929497149),
        ] {
            assert!((erf(x) - want).abs() < 1e-14, "erf({x}) = {}", erf(x));
        }
        assert!((erfc(3.0) / 2.209049699858544e-05 - 1.0).abs() < 1e-12);
        assert!((erfc(5.0) / 1.537_459_794_428_035e-12 - 1.0).abs() < 1e-12);
        assert_eq!(smith_g1(1.0, 0.3).0, 1.0);
        assert_eq!(smith_g1(0.0, 0.3).0, 0.0);
        let (a, b) = (smith_g1(0.5, 0.3).0, smith_g1(0.5, 0.6).0);
        assert!(a > b && b > 0.0 && a < 1.0, "rougher shadows more: {a} {b}");
    }

    #[test]
    fn bounds_and_transforms() {
        let m = ParametricModel { lobe: Lobe::Abc(RetroCosine::Back), fresnel: true, shadowing: true, diffuse: true };
        assert_eq!(m.len(), 6);
        assert_eq!(m.name(), "ABC back + Fresnel + Smith + kd");
        let names: Vec<String> = m.params().into_iter().map(|s| s.name).collect();
        assert_eq!(names, ["A", "B", "C", "F0", "alpha_g", "kd"]);
        assert!(m.check_params(&[1.0, 2.0, 3.0, 1.5, 0.1, 0.0]).is_err());
        assert!(m.check_params(&[1.0, -2.0, 3.0, 0.5, 0.1, 0.0]).is_err());
        assert!(m.check_params(&[1.0, 2.0]).is_err());
        assert!(ParametricModel::new(Lobe::Lafortune { lobes: 0 }).validate().is_err());
        for s in m.params() {
            for q in [-3.0, 0.0, 2.5] {
                let p = s.from_free(q);
                assert!(s.contains(p));
                assert!((s.to_free(p) - q).abs() < 1e-9);
                let h = 1e-6;
                let fd = (s.from_free(q + h) - s.from_free(q - h)) / (2.0 * h);
                assert!((fd - s.dp_dq(q)).abs() < 1e-6 * fd.abs().max(1.0));
            }
        }
        let f = FittedModel::new(m, vec![1.0, 2.0, 3.0, 0.5, 0.1, 0.2]).unwrap();
        assert!(f.eval_coords(Parametrization::Back, &[0.3, 0.0, 0.0]) > 0.2);
    }
}
