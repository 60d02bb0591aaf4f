//! ALTA's rational-function text layout (`.brdf`, `.func`), written so that
//! ALTA itself loads it.
//!
//! # What ALTA's reader requires
//! ALTA (the library of the Rational BRDF paper's authors) loads a function
//! file in two steps. Its plugin manager reads the header block, from the
//! exact first line `#ALTA FUNC HEADER` to `#ALTA HEADER END`: `#DIM nX nY`,
//! `#PARAM_IN`, `#PARAM_OUT` and `#CMD`, whose `--func <plugin>` option picks
//! the function class (without it ALTA builds its core monomial rational
//! function). Header lines that start with `# ` are comments. The function
//! class then skips lines up to the next one that starts with `#` and reads
//! whitespace-separated tokens: the literal `#FUNC rational_function`
//! (whatever the plugin), `#MIN` and `#MAX` with `nX` numbers each, and per
//! output channel `#NP n`, `#NQ m` and `n + m` lines of `nX` degree tokens
//! and one coefficient. The degree tokens are skipped: the `i`-th
//! coefficient of a polynomial multiplies ALTA's `i`-th basis term, in ALTA's
//! own order ([`alta_term_order`]), so every polynomial is written as a
//! prefix of that order, with zeros for the terms the model does not use.
//!
//! Each coordinate is mapped to `u = 2 ((x - min) / (max - min) - 1/2)`,
//! as ours is, but not clamped: ALTA extrapolates outside the box where
//! ratbrdf clamps. A box side of width 0 is written as `[m - 1, m + 1]`,
//! which gives `u = 0` at `x = m` as ratbrdf's degenerate axis does.
//!
//! # Which models ALTA can express
//! | basis, prefactor | ALTA plugin (`--func`) |
//! |---|---|
//! | Legendre, `cos-l-cos-v` | `rational_function_cosine`: `cos(theta_l) cos(theta_v) P / Q` |
//! | Legendre, none | `rational_function_legendre` |
//! | Chebyshev, none | `rational_function_chebychev` |
//! | monomial, none | none (ALTA's core `rational_function`) |
//!
//! Other combinations (Chebyshev or monomial with a prefactor, the `cos-v`
//! prefactor) have no ALTA form: [`check_alta`] says what to change.
//!
//! # Coordinates
//! ALTA evaluates a function at coordinates it computes itself, by its own
//! maps, from the data's parametrization. Those maps differ from ours by
//! signs (ALTA's back vector is `k = normalize(v + reflect(l))`, ours
//! `b = normalize(reflect(v) + l)`; ALTA's native-to-directions step puts
//! the view at azimuth `+dphi` where its directions-to-native step measures
//! `-dphi`, so a round trip through directions flips the third coordinate).
//! With `x = (x0, x1, x2)` our coordinates, ALTA's are:
//!
//! | ours | ALTA name | from native data files | from directions |
//! |---|---|---|---|
//! | native | `ISOTROPIC_TL_TV_PROJ_DPHI` | `x` | `x` |
//! | back | `SCHLICK_TL_TK_PROJ_DPHI` | `(x0, -x1, -x2)` | `(x0, -x1, x2)` |
//! | light-view | `RETRO_TL_TVL_PROJ_DPHI` | `(x0, x1, -x2)` | `x` |
//! | cartesian | `CARTESIAN` | `(v, l)` | `(v, l)` |
//! | raw | `UNKNOWN_INPUT` | `x` | (no directions) |
//!
//! A coordinate negated is exact for all three bases: each `p_k` has the
//! parity of `k`, so the coefficient of a term gets the sign `(-1)^k` of
//! that axis' degree and the axis' box is mirrored. [`AltaFrame`] chooses the
//! column. Rusinkiewicz coordinates have no exact ALTA form: ALTA measures
//! `phi_d` of the view in the half-vector frame, where ratbrdf measures it
//! of the light, half a turn apart, which no change of coefficients undoes.

use crate::error::{Error, Result};
pub use ratbrdf_eval::alta::{alta_term_order, AltaFrame, AltaPlugin};
use ratbrdf_eval::alta::{axis_map as eval_axis_map, terms_up_to, AxisMap};
use ratbrdf_eval::{Basis, Model, OutputUnit, Parametrization, Prefactor};
use std::collections::HashMap;

/// Largest number of terms a polynomial may get in ALTA's order. The order
/// is by total degree, so a model whose highest term has total degree `K`
/// needs `C(K + d, d)` terms; models of ratbrdf's degree caps stay far below
/// this, and a crafted model file cannot make the writer allocate without
/// bound.
pub const MAX_ALTA_TERMS: usize = 1 << 20;

/// Settings of the ALTA export.
#[derive(Clone, Debug, Default)]
pub struct AltaOptions {
    /// Where ALTA's coordinates come from. Default [`AltaFrame::NativeData`].
    pub frame: AltaFrame,
}

/// The ALTA class for a basis and prefactor, or why there is none.
pub fn alta_plugin(basis: Basis, prefactor: Prefactor) -> Result<AltaPlugin> {
    match (basis, prefactor) {
        (Basis::Legendre, Prefactor::CosLCosV) => Ok(AltaPlugin::Cosine),
        (Basis::Legendre, Prefactor::None) => Ok(AltaPlugin::Legendre),
        (Basis::Chebyshev, Prefactor::None) => Ok(AltaPlugin::Chebychev),
        (Basis::Monomial, Prefactor::None) => Ok(AltaPlugin::Core),
        (b, Prefactor::CosLCosV) => Err(Error::Settings(format!(
            "ALTA has no {} rational function with the cos-l-cos-v prefactor (its only prefactor class, \
             rational_function_cosine, is Legendre): fit with --basis legendre, or with --prefactor none",
            b.name()
        ))),
        (_, p) => Err(Error::Settings(format!(
            "ALTA has no rational function with the {} prefactor: fit with --prefactor none, or with \
             --basis legendre --prefactor cos-l-cos-v",
            p.name()
        ))),
    }
}

/// Checks that a model of this parametrization, basis and prefactor can be
/// written as an ALTA function file (to refuse a `fit -o m.brdf` before the
/// fit rather than after it).
pub fn check_alta(param: Parametrization, basis: Basis, prefactor: Prefactor) -> Result<()> {
    alta_plugin(basis, prefactor)?;
    axis_map(param, AltaFrame::default()).map(|_| ())
}

/// [`ratbrdf_eval::alta::axis_map`], its refusal with the fix for a fit.
fn axis_map(param: Parametrization, frame: AltaFrame) -> Result<AxisMap> {
    eval_axis_map(param, frame)
        .map_err(|why| Error::Settings(format!("{why}: fit with --param back, light-view or native for an ALTA file")))
}

/// The ALTA function file of `m` as a string (module docs).
pub fn alta_function_text(m: &Model, opts: &AltaOptions) -> Result<String> {
    use std::fmt::Write as _;
    let plugin = alta_plugin(m.basis, m.prefactor)?;
    let map = axis_map(m.parametrization, opts.frame)?;
    let dim = m.dim();
    if map.from.len() != dim || m.domain.min.len() != dim || m.domain.max.len() != dim {
        return Err(Error::Settings(format!("model of dimension {dim} with a domain box of another dimension")));
    }
    // ALTA's box: our axes reordered and mirrored where negated.
    let mut lo = Vec::with_capacity(dim);
    let mut hi = Vec::with_capacity(dim);
    for (i, &j) in map.from.iter().enumerate() {
        let (mut a, mut b) = (m.domain.min[j], m.domain.max[j]);
        if !(a.is_finite() && b.is_finite() && a <= b) {
            return Err(Error::Settings(format!("domain box axis {j} is [{a}, {b}]")));
        }
        if map.negate[i] {
            (a, b) = (-b, -a);
        }
        if a == b {
            (a, b) = (a - 1.0, b + 1.0);
        }
        lo.push(a);
        hi.push(b);
    }
    // Highest total degree over all polynomials, hence ALTA's term order.
    let mut max_total = 0usize;
    for ch in &m.channels {
        for poly in [&ch.p, &ch.q] {
            for k in &poly.indices {
                if k.len() != dim {
                    return Err(Error::Settings(format!(
                        "a term of channel '{}' has {} degrees, not {dim}",
                        ch.name,
                        k.len()
                    )));
                }
                max_total = max_total.max(k.iter().map(|&d| d as usize).sum());
            }
        }
    }
    if terms_up_to(dim, max_total) > MAX_ALTA_TERMS {
        return Err(Error::Settings(format!(
            "a term of total degree {max_total} needs more than {MAX_ALTA_TERMS} terms in ALTA's order"
        )));
    }
    let order = alta_term_order(dim, max_total);
    let position: HashMap<&[u32], usize> = order.iter().enumerate().map(|(i, k)| (k.as_slice(), i)).collect();

    let num = |v: f64| format!("{v:e}");
    let mut s = String::new();
    let func = plugin.func();
    let out_unit = match m.output {
        OutputUnit::InvSteradian => "INV_STERADIAN",
        OutputUnit::InvSteradianCosineFactor => "INV_STERADIAN_COSINE_FACTOR",
    };
    // `write!` into a String cannot fail.
    let _ = writeln!(s, "#ALTA FUNC HEADER");
    let _ = match func {
        Some(f) => writeln!(s, "#CMD ratbrdf-{} --func {f}", env!("CARGO_PKG_VERSION")),
        None => writeln!(s, "#CMD ratbrdf-{}", env!("CARGO_PKG_VERSION")),
    };
    let _ = writeln!(s, "#DIM {dim} {}", m.channels.len());
    let _ = writeln!(s, "#PARAM_IN {}", m.parametrization.alta_name());
    let _ = writeln!(s, "#PARAM_OUT {out_unit}");
    let _ = writeln!(
        s,
        "# ratbrdf: {} basis, prefactor {}, ALTA coordinates as computed from {}",
        m.basis.name(),
        m.prefactor.name(),
        match (m.parametrization.is_raw(), opts.frame) {
            (true, _) => "the data's raw columns, as they are",
            (false, f) => f.comment_words(),
        }
    );
    let _ =
        writeln!(s, "# ratbrdf: channels {}", m.channels.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(" "));
    let _ = writeln!(s, "#ALTA HEADER END");
    let _ = writeln!(s);
    let _ = writeln!(s, "#FUNC rational_function");
    let _ = writeln!(s, "#MIN {}", lo.iter().map(|&v| num(v)).collect::<Vec<_>>().join(" "));
    let _ = writeln!(s, "#MAX {}", hi.iter().map(|&v| num(v)).collect::<Vec<_>>().join(" "));
    for ch in &m.channels {
        let mut polys: Vec<Vec<f64>> = Vec::with_capacity(2);
        for poly in [&ch.p, &ch.q] {
            let mut coeffs: Vec<f64> = Vec::new();
            for (k, &c) in poly.indices.iter().zip(&poly.coeffs) {
                // ALTA's multi-index of our term, and the sign of the mirrored axes.
                let ka: Vec<u32> = map.from.iter().map(|&j| k[j]).collect();
                let odd = ka.iter().zip(&map.negate).filter(|(&d, &neg)| neg && d % 2 == 1).count();
                let sign = if odd % 2 == 1 { -1.0 } else { 1.0 };
                let at = position[ka.as_slice()];
                if coeffs.len() <= at {
                    coeffs.resize(at + 1, 0.0);
                }
                coeffs[at] += sign * c;
            }
            polys.push(coeffs);
        }
        let _ = writeln!(s, "#NP {}", polys[0].len());
        let _ = writeln!(s, "#NQ {}", polys[1].len());
        for coeffs in &polys {
            for (k, &c) in order.iter().zip(coeffs) {
                let ks: Vec<String> = k.iter().map(|d| d.to_string()).collect();
                let _ = writeln!(s, "{}\t{}", ks.join("\t"), num(c));
            }
        }
        let _ = writeln!(s);
    }
    Ok(s)
}
