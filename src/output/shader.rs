//! Shader export: a model as one self-contained GLSL or WGSL function.
//!
//! [`export_shader`] writes a function
//!
//! * GLSL: `vec3 brdf(vec3 wi, vec3 wo)`
//! * WGSL: `fn brdf(wi: vec3<f32>, wo: vec3<f32>) -> vec3<f32>`
//!
//! (the name can be changed with [`ExportOptions::function_name`]) with every
//! coefficient inlined as a literal. The function returns the BRDF value
//! `f_r(wi, wo)` exactly as [`ratbrdf_eval::Evaluator::eval`] does, in `f32`:
//! `wi` is the light direction, `wo` the view direction, both pointing away
//! from the surface in the local shading frame (normal `+z`); either below the
//! surface (`z <= 0`) gives 0; a model fitted to `f_r cos(theta_o)` data
//! ([`OutputUnit::InvSteradianCosineFactor`]) has that cosine divided out. The
//! value is not clamped at 0 (see `docs/format.md`, section 3.7); multiply by
//! `wo.z` for the `f_r cos(theta_o)` convention of [`ratbrdf_eval::Evaluator::eval_cos`].
//! The three components are the selected channels in order; a single selected
//! channel fills all three.
//!
//! # Code path
//! The generated code follows the evaluator step by step, so that an `f32`
//! evaluation of the same steps reproduces the `f64` evaluator to about
//! `1e-4` relative on well-conditioned models:
//!
//! 1. `wi.z <= 0 || wo.z <= 0` returns 0;
//! 2. `l = normalize(wi)`, `v = normalize(wo)`; for the 3-D isotropic maps the
//!    pair is rotated about `z` so that `l = (|l_xy|, 0, l_z)` (no rotation when
//!    `l_xy = 0`), as [`Parametrization::from_dirs`] does;
//! 3. the coordinates `x` of the model's parametrization (Native, Back,
//!    LightView, Rusinkiewicz with the formulas and degenerate-case fallbacks of
//!    [`ratbrdf_eval::param`]; Cartesian `(l, v)` without rotation);
//! 4. the domain map `u_j = clamp(2 (x_j - min_j) / (max_j - min_j) - 1, -1, 1)`
//!    (`u_j = 0` on a degenerate axis);
//! 5. the 1-D tables `t{j}_{k} = p_k(u_j)` by the recurrences of
//!    [`ratbrdf_eval::basis`], up to the highest degree any exported channel
//!    uses in that dimension; they are shared by every `P` and `Q`;
//! 6. per channel, `P` and `Q` summed in file order starting from 0, each term
//!    `coeff * (t0_k0 * t1_k1 * ...)`; factors of degree 0 (exactly 1) are
//!    left out, which does not change the product;
//! 7. the prefactor from `wi.z`, `wo.z` as passed in, `f = (c * P) / Q`, and
//!    `f / wo.z` for cosine-weighted data.
//!
//! Literals are printed with 9 significant digits (`{:.8e}`), enough to
//! identify every `f32`. A coefficient below the smallest normal `f32` is
//! written as `0.0` (GPUs flush such values anyway); one above the largest
//! `f32` is an error.

use crate::error::{Error, Result};
use ratbrdf_eval::{Basis, Model, OutputUnit, Parametrization, Prefactor};
use std::fmt::Write as _;
use std::path::Path;

/// Target shading language.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShaderLang {
    /// GLSL (desktop 4.50 / Vulkan GLSL; uses only core functions).
    Glsl,
    /// WGSL (WebGPU).
    Wgsl,
}

impl ShaderLang {
    /// Lower-case name (`"glsl"`, `"wgsl"`).
    pub fn name(self) -> &'static str {
        match self {
            ShaderLang::Glsl => "glsl",
            ShaderLang::Wgsl => "wgsl",
        }
    }
}

/// What to export.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportOptions {
    /// Target language.
    pub lang: ShaderLang,
    /// Channel selectors (a channel name, else a 0-based index), 1 or 3 of
    /// them; `None` takes all channels of a 1- or 3-channel model.
    pub channels: Option<Vec<String>>,
    /// Name of the generated function (default `brdf`); must be an identifier.
    pub function_name: String,
}

impl ExportOptions {
    /// Options for `lang` with the defaults: all channels, function `brdf`.
    pub fn new(lang: ShaderLang) -> ExportOptions {
        ExportOptions { lang, channels: None, function_name: "brdf".into() }
    }
}

/// Resolves channel selectors against a model: each selector is an exact
/// channel name, else a 0-based channel index. Errors name the selector and
/// list the model's channels.
pub fn resolve_channels(model: &Model, selectors: &[String]) -> Result<Vec<usize>> {
    selectors
        .iter()
        .map(|s| {
            let s = s.trim();
            if let Some(i) = model.channels.iter().position(|c| c.name == s) {
                return Ok(i);
            }
            match s.parse::<usize>() {
                Ok(i) if i < model.channels.len() => Ok(i),
                _ => Err(Error::Settings(format!("no channel '{s}' in the model (channels: {})", channel_list(model)))),
            }
        })
        .collect()
}

/// The model's channels as `index:name` pairs, for messages.
pub(crate) fn channel_list(model: &Model) -> String {
    model.channels.iter().enumerate().map(|(i, c)| format!("{i}:{}", c.name)).collect::<Vec<_>>().join(", ")
}

/// The channels a shader returns: the selected ones, or by default all
/// channels of a 1- or 3-channel model. Exactly 1 or 3 are allowed.
pub fn shader_channels(model: &Model, selectors: Option<&[String]>) -> Result<Vec<usize>> {
    let chans = match selectors {
        Some(s) => resolve_channels(model, s)?,
        None => (0..model.channels.len()).collect(),
    };
    if chans.len() != 1 && chans.len() != 3 {
        return Err(Error::Settings(format!(
            "a shader returns 1 channel (in all three components) or 3; {} selected (model channels: {}); choose with --channels",
            chans.len(),
            channel_list(model)
        )));
    }
    Ok(chans)
}

/// A literal as written in generated code: 9 significant digits in exponent
/// form (`{:.8e}`), negative values in parentheses. Values below the
/// smallest normal `f32` in magnitude are written as `0.0`.
pub fn literal(v: f64) -> String {
    if v.abs() < f32::MIN_POSITIVE as f64 {
        return "0.0".into();
    }
    let s = format!("{v:.8e}");
    if v < 0.0 {
        format!("({s})")
    } else {
        s
    }
}

fn check_literal(v: f64, what: &str) -> Result<()> {
    if !v.is_finite() || v.abs() > f32::MAX as f64 {
        return Err(Error::Settings(format!("{what} {v:e} is outside the f32 range; the model cannot be exported")));
    }
    Ok(())
}

/// WGSL keywords and reserved words (WGSL spec, sections 15.2-15.3): a
/// function may not be named any of them.
const WGSL_RESERVED: &[&str] = &[
    "alias",
    "break",
    "case",
    "const",
    "const_assert",
    "continue",
    "continuing",
    "default",
    "diagnostic",
    "discard",
    "else",
    "enable",
    "false",
    "fn",
    "for",
    "if",
    "let",
    "loop",
    "override",
    "requires",
    "return",
    "struct",
    "switch",
    "true",
    "var",
    "while",
    "NULL",
    "Self",
    "abstract",
    "active",
    "alignas",
    "alignof",
    "as",
    "asm",
    "asm_fragment",
    "async",
    "attribute",
    "auto",
    "await",
    "become",
    "cast",
    "catch",
    "class",
    "co_await",
    "co_return",
    "co_yield",
    "coherent",
    "column_major",
    "common",
    "compile",
    "compile_fragment",
    "concept",
    "const_cast",
    "consteval",
    "constexpr",
    "constinit",
    "crate",
    "debugger",
    "decltype",
    "delete",
    "demote",
    "demote_to_helper",
    "do",
    "dynamic_cast",
    "enum",
    "explicit",
    "export",
    "extends",
    "extern",
    "external",
    "fallthrough",
    "filter",
    "final",
    "finally",
    "friend",
    "from",
    "fxgroup",
    "get",
    "goto",
    "groupshared",
    "highp",
    "impl",
    "implements",
    "import",
    "inline",
    "instanceof",
    "interface",
    "layout",
    "lowp",
    "macro",
    "macro_rules",
    "match",
    "mediump",
    "meta",
    "mod",
    "module",
    "move",
    "mut",
    "mutable",
    "namespace",
    "new",
    "nil",
    "noexcept",
    "noinline",
    "nointerpolation",
    "noperspective",
    "null",
    "nullptr",
    "of",
    "operator",
    "package",
    "packoffset",
    "partition",
    "pass",
    "patch",
    "pixelfragment",
    "precise",
    "precision",
    "premerge",
    "priv",
    "protected",
    "pub",
    "public",
    "readonly",
    "ref",
    "regardless",
    "register",
    "reinterpret_cast",
    "require",
    "resource",
    "restrict",
    "self",
    "set",
    "shared",
    "sizeof",
    "smooth",
    "snorm",
    "static",
    "static_assert",
    "static_cast",
    "std",
    "subroutine",
    "super",
    "target",
    "template",
    "this",
    "thread_local",
    "throw",
    "trait",
    "try",
    "type",
    "typedef",
    "typeid",
    "typename",
    "typeof",
    "union",
    "unless",
    "unorm",
    "unsafe",
    "unsized",
    "use",
    "using",
    "varying",
    "virtual",
    "volatile",
    "wgsl",
    "where",
    "with",
    "writeonly",
    "yield",
    // Predeclared types the generated code or a caller would need.
    "bool",
    "f16",
    "f32",
    "i32",
    "u32",
    "vec2",
    "vec3",
    "vec4",
    "mat2x2",
    "mat3x3",
    "mat4x4",
    "array",
    "ptr",
];

/// GLSL 4.50 keywords and reserved words (GLSL spec, section 3.6), plus
/// `main`, the entry point a shader defines with another signature.
const GLSL_RESERVED: &[&str] = &[
    "attribute",
    "const",
    "uniform",
    "varying",
    "buffer",
    "shared",
    "coherent",
    "volatile",
    "restrict",
    "readonly",
    "writeonly",
    "atomic_uint",
    "layout",
    "centroid",
    "flat",
    "smooth",
    "noperspective",
    "patch",
    "sample",
    "break",
    "continue",
    "do",
    "for",
    "while",
    "switch",
    "case",
    "default",
    "if",
    "else",
    "subroutine",
    "in",
    "out",
    "inout",
    "float",
    "double",
    "int",
    "void",
    "bool",
    "true",
    "false",
    "invariant",
    "precise",
    "discard",
    "return",
    "mat2",
    "mat3",
    "mat4",
    "dmat2",
    "dmat3",
    "dmat4",
    "vec2",
    "vec3",
    "vec4",
    "ivec2",
    "ivec3",
    "ivec4",
    "bvec2",
    "bvec3",
    "bvec4",
    "dvec2",
    "dvec3",
    "dvec4",
    "uint",
    "uvec2",
    "uvec3",
    "uvec4",
    "lowp",
    "mediump",
    "highp",
    "precision",
    "sampler2D",
    "sampler3D",
    "samplerCube",
    "struct",
    "common",
    "partition",
    "active",
    "asm",
    "class",
    "union",
    "enum",
    "typedef",
    "template",
    "this",
    "resource",
    "goto",
    "inline",
    "noinline",
    "public",
    "static",
    "extern",
    "external",
    "interface",
    "long",
    "short",
    "half",
    "fixed",
    "unsigned",
    "superp",
    "input",
    "output",
    "hvec2",
    "hvec3",
    "hvec4",
    "fvec2",
    "fvec3",
    "fvec4",
    "filter",
    "sizeof",
    "cast",
    "namespace",
    "using",
    "main",
];

/// Why `name` cannot name the exported function in `lang`, if it cannot:
/// not an identifier, a keyword or reserved word, or an identifier the
/// generated `code` already uses (a local, a helper or a built-in it calls),
/// so that the definition would clash with or shadow it.
fn name_problem(name: &str, lang: ShaderLang, code: &str) -> Option<String> {
    if !is_identifier(name) {
        return Some("is not an identifier (letters, digits, '_', not starting with a digit)".into());
    }
    let reserved = match lang {
        ShaderLang::Glsl => GLSL_RESERVED,
        ShaderLang::Wgsl => WGSL_RESERVED,
    };
    if reserved.contains(&name) || (lang == ShaderLang::Glsl && glsl_type_name(name)) {
        return Some(format!("is a reserved word in {}", lang.name()));
    }
    if identifier_uses(code, name) > 1 {
        return Some("is already used inside the generated function (a local or a built-in it calls)".into());
    }
    None
}

/// GLSL's vector and matrix type names: `[biud]vecN`, `matN`, `matNxM`,
/// `dmatN`, `dmatNxM` (N, M in 2..=4), and the sampler and image families.
fn glsl_type_name(name: &str) -> bool {
    let dims = |t: &str| matches!(t, "2" | "3" | "4");
    let vec = name.strip_prefix(['b', 'i', 'u', 'd']).unwrap_or(name);
    if let Some(n) = vec.strip_prefix("vec") {
        return dims(n);
    }
    let mat = name.strip_prefix('d').unwrap_or(name);
    if let Some(rest) = mat.strip_prefix("mat") {
        return match rest.split_once('x') {
            Some((c, r)) => dims(c) && dims(r),
            None => dims(rest),
        };
    }
    ["sampler", "isampler", "usampler", "image", "iimage", "uimage", "texture", "subpassInput"]
        .iter()
        .any(|p| name.starts_with(p) && name.len() > p.len())
}

/// How often `name` occurs as a whole identifier in `code` outside `//`
/// comments.
fn identifier_uses(code: &str, name: &str) -> usize {
    code.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .flat_map(|l| l.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')))
        .filter(|w| *w == name)
        .count()
}

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
        && !s.starts_with("__")
        && !s.starts_with("gl_")
        // A lone underscore is a placeholder in WGSL (naga: "Identifier
        // can't be `_`") and in GLSL 4.60, never a name.
        && s != "_"
}

/// Small syntax layer over the two languages.
struct Syn {
    lang: ShaderLang,
}

impl Syn {
    /// Declaration of an immutable scalar.
    fn let_f(&self, name: &str, expr: &str) -> String {
        match self.lang {
            ShaderLang::Glsl => format!("float {name} = {expr};"),
            ShaderLang::Wgsl => format!("let {name} = {expr};"),
        }
    }
    /// Declaration of a mutable scalar.
    fn var_f(&self, name: &str, expr: &str) -> String {
        match self.lang {
            ShaderLang::Glsl => format!("float {name} = {expr};"),
            ShaderLang::Wgsl => format!("var {name}: f32 = {expr};"),
        }
    }
    /// Declaration of a mutable 3-vector.
    fn var_v(&self, name: &str, expr: &str) -> String {
        match self.lang {
            ShaderLang::Glsl => format!("vec3 {name} = {expr};"),
            ShaderLang::Wgsl => format!("var {name}: vec3<f32> = {expr};"),
        }
    }
    fn vec3(&self, a: &str, b: &str, c: &str) -> String {
        match self.lang {
            ShaderLang::Glsl => format!("vec3({a}, {b}, {c})"),
            ShaderLang::Wgsl => format!("vec3<f32>({a}, {b}, {c})"),
        }
    }
    fn vec2(&self, a: &str, b: &str) -> String {
        match self.lang {
            ShaderLang::Glsl => format!("vec2({a}, {b})"),
            ShaderLang::Wgsl => format!("vec2<f32>({a}, {b})"),
        }
    }
    fn atan2(&self, y: &str, x: &str) -> String {
        match self.lang {
            ShaderLang::Glsl => format!("atan({y}, {x})"),
            ShaderLang::Wgsl => format!("atan2({y}, {x})"),
        }
    }
}

/// Generated-code writer with indentation.
struct Out {
    s: String,
    indent: usize,
}

impl Out {
    fn line(&mut self, l: &str) {
        for _ in 0..self.indent {
            self.s.push_str("    ");
        }
        self.s.push_str(l);
        self.s.push('\n');
    }
    fn open(&mut self, l: &str) {
        self.line(l);
        self.indent += 1;
    }
    fn close(&mut self) {
        self.indent -= 1;
        self.line("}");
    }
}

/// Generates the shader function for `model` (see the module docs for the
/// signature, the convention and the code path).
pub fn export_shader(model: &Model, opts: &ExportOptions) -> Result<String> {
    model.check().map_err(|e| Error::Settings(format!("inconsistent model: {e}")))?;
    if model.parametrization.is_raw() {
        return Err(Error::Settings(
            "a model of raw coordinates has no directions to take from a shader's (wi, wo)".into(),
        ));
    }
    if !is_identifier(&opts.function_name) {
        return Err(Error::Settings(format!(
            "function name '{}' is not an identifier (letters, digits, '_', not starting with a digit)",
            opts.function_name
        )));
    }
    let (chans, unique) = exported_channels(model, opts)?;
    let deg = exported_degrees(model, &unique);
    let y = Syn { lang: opts.lang };
    let mut o = Out { s: String::new(), indent: 0 };
    write_header(&mut o, model, opts, &chans);
    write_signature_and_directions(&mut o, &y, model, opts);
    write_coordinates(&mut o, &y, model);
    write_domain_map(&mut o, &y, model);
    write_tables(&mut o, &y, model, &deg);
    write_channels(&mut o, &y, model, &chans, &unique);
    o.close();
    if let Some(why) = name_problem(&opts.function_name, opts.lang, &o.s) {
        return Err(Error::Settings(format!("function name '{}' {why}", opts.function_name)));
    }
    Ok(o.s)
}

/// Steps 0: the channels to export (in output order, and each once), with
/// every literal they need checked to fit an `f32`.
fn exported_channels(model: &Model, opts: &ExportOptions) -> Result<(Vec<usize>, Vec<usize>)> {
    let chans = shader_channels(model, opts.channels.as_deref())?;
    let mut unique: Vec<usize> = vec![];
    for &c in &chans {
        if !unique.contains(&c) {
            unique.push(c);
        }
    }
    let dim = model.dim();
    for j in 0..dim {
        check_literal(model.domain.min[j], "domain bound")?;
        check_literal(model.domain.max[j], "domain bound")?;
    }
    for &c in &unique {
        for v in model.channels[c].p.coeffs.iter().chain(&model.channels[c].q.coeffs) {
            check_literal(*v, &format!("channel {} coefficient", model.channels[c].name))?;
        }
    }
    Ok((chans, unique))
}

/// Highest degree per dimension over the exported channels only.
fn exported_degrees(model: &Model, unique: &[usize]) -> Vec<usize> {
    let dim = model.dim();
    let mut deg = vec![0usize; dim];
    for &c in unique {
        for poly in [&model.channels[c].p, &model.channels[c].q] {
            for k in &poly.indices {
                for (j, &kj) in k.iter().enumerate() {
                    deg[j] = deg[j].max(kj as usize);
                }
            }
        }
    }
    deg
}

/// Comment lines: generator, model summary, the convention.
fn write_header(o: &mut Out, model: &Model, opts: &ExportOptions, chans: &[usize]) {
    let names: Vec<String> = chans.iter().map(|&c| model.channels[c].name.clone()).collect();
    o.line(&format!(
        "// Generated by ratbrdf {} (`ratbrdf export --{}`).",
        env!("CARGO_PKG_VERSION"),
        opts.lang.name()
    ));
    o.line(&format!(
        "// Rational BRDF f = c P / Q: {} parametrization, {} basis, prefactor {}, channels [{}]{}.",
        model.parametrization.cli_name(),
        model.basis.name(),
        model.prefactor.name(),
        names.join(", "),
        if chans.len() == 1 { " (in all three components)" } else { "" }
    ));
    for (k, v) in &model.meta {
        if matches!(k.as_str(), "source" | "tolerance" | "param_out") {
            o.line(&format!("// {k}: {}", v.replace(['\n', '\r'], " ")));
        }
    }
    o.line("// Returns f_r(wi, wo) as ratbrdf_eval::Evaluator::eval does: wi = light, wo = view, unit vectors");
    o.line("// in the local shading frame (normal +z) pointing away from the surface; 0 if either is below the");
    o.line("// surface. Multiply by wo.z for f_r cos(theta_o). The value is not clamped at 0.");
    if model.output == OutputUnit::InvSteradianCosineFactor {
        o.line("// The data were f_r cos(theta_o) (INV_STERADIAN_COSINE_FACTOR): that cosine is divided out.");
    }
}

/// Steps 1-2: the signature, the below-surface test, normalised directions
/// rotated to the light's azimuth (3-D isotropic maps).
fn write_signature_and_directions(o: &mut Out, y: &Syn, model: &Model, opts: &ExportOptions) {
    write_signature(o, opts);
    let zero3 = y.vec3("0.0", "0.0", "0.0");
    o.open("if (wi.z <= 0.0 || wo.z <= 0.0) {");
    o.line(&format!("return {zero3};"));
    o.close();
    o.line(&y.var_v("l", "normalize(wi)"));
    o.line(&y.var_v("v", "normalize(wo)"));
    if model.parametrization != Parametrization::Cartesian {
        write_azimuth_rotation(o, y);
    }
}

/// Step 1: the function's first line, in the language's syntax (the
/// module docs give both), which opens its body.
fn write_signature(o: &mut Out, opts: &ExportOptions) {
    match opts.lang {
        ShaderLang::Glsl => o.open(&format!("vec3 {}(vec3 wi, vec3 wo) {{", opts.function_name)),
        ShaderLang::Wgsl => o.open(&format!("fn {}(wi: vec3<f32>, wo: vec3<f32>) -> vec3<f32> {{", opts.function_name)),
    }
}

/// Step 2, for the isotropic maps (all but Cartesian): `l` and `v` rotated
/// about the normal so that `l` has azimuth 0.
fn write_azimuth_rotation(o: &mut Out, y: &Syn) {
    o.line("// rotate about z so that l has azimuth 0");
    o.line(&y.let_f("sl", "length(l.xy)"));
    o.open("if (sl > 0.0) {");
    o.line(&y.let_f("ca", "l.x / sl"));
    o.line(&y.let_f("sa", "l.y / sl"));
    o.line(&format!("v = {};", y.vec3("ca * v.x + sa * v.y", "-sa * v.x + ca * v.y", "v.z")));
    o.line(&format!("l = {};", y.vec3("sl", "0.0", "l.z")));
    o.close();
}

/// Step 3: the coordinates `x0..` of the model's parametrization, declared
/// 0 and set by that parametrization's code from the rotated `l` and `v`.
fn write_coordinates(o: &mut Out, y: &Syn, model: &Model) {
    o.line(&format!("// coordinates ({})", model.parametrization.coord_names().join(", ")));
    for j in 0..model.dim() {
        o.line(&y.var_f(&format!("x{j}"), "0.0"));
    }
    match model.parametrization {
        Parametrization::Native => write_native_coordinates(o, y),
        Parametrization::Back => write_back_coordinates(o, y),
        Parametrization::LightView => write_light_view_coordinates(o, y),
        Parametrization::Rusinkiewicz => write_rusinkiewicz_coordinates(o, y),
        Parametrization::Cartesian => write_cartesian_coordinates(o),
        Parametrization::Raw(_) => unreachable!("export_shader refuses raw models"),
    }
}

/// Native (`ISOTROPIC_TL_TV_PROJ_DPHI`): `(tl, tv cos dphi, tv sin dphi)`,
/// the signs of `ratbrdf_eval`'s `param` module.
fn write_native_coordinates(o: &mut Out, y: &Syn) {
    o.line(&format!("x0 = {};", y.atan2("l.x", "l.z")));
    o.line(&y.let_f("sv", "length(v.xy)"));
    o.open("if (sv > 0.0) {");
    o.line(&y.let_f("tv", &y.atan2("sv", "v.z")));
    o.line("x1 = tv * v.x / sv;");
    o.line("x2 = -(tv * v.y / sv);");
    o.close();
}

/// Back (`SCHLICK_TL_TK_PROJ_DPHI`): `(tl, tb cos pb, tb sin pb)` of the
/// back vector `b = normalize(l + v')`, `v'` the mirror of `v` about the
/// normal (the normal itself when that sum is 0).
fn write_back_coordinates(o: &mut Out, y: &Syn) {
    let n3 = y.vec3("0.0", "0.0", "1.0");
    o.line(&format!("x0 = {};", y.atan2("l.x", "l.z")));
    o.line(&y.var_v("b", &y.vec3("l.x - v.x", "l.y - v.y", "l.z + v.z")));
    o.line(&y.let_f("bl", "length(b)"));
    o.open("if (bl > 0.0) {");
    o.line("b = b / bl;");
    o.close();
    o.open("else {");
    o.line(&format!("b = {n3};"));
    o.close();
    o.line(&y.let_f("sb", "length(b.xy)"));
    o.open("if (sb > 0.0) {");
    o.line(&y.let_f("tb", &y.atan2("sb", "b.z")));
    o.line("x1 = tb * b.x / sb;");
    o.line("x2 = tb * b.y / sb;");
    o.close();
}

/// Light-view (`RETRO_TL_TVL_PROJ_DPHI`): `(tl, tvl cos a, tvl sin a)`,
/// `tvl` the angle between light and view (`x1 = pi` when they are
/// opposite).
fn write_light_view_coordinates(o: &mut Out, y: &Syn) {
    o.line(&format!("x0 = {};", y.atan2("l.x", "l.z")));
    o.line(&y.let_f("w1", "-l.z * v.x + l.x * v.z"));
    o.line(&y.let_f("w2", "-v.y"));
    o.line(&y.let_f("sp", &format!("length({})", y.vec2("w1", "w2"))));
    o.line(&y.let_f("cv", "dot(l, v)"));
    o.open("if (sp > 0.0) {");
    o.line(&y.let_f("tvl", &y.atan2("sp", "cv")));
    o.line("x1 = tvl * w1 / sp;");
    o.line("x2 = tvl * w2 / sp;");
    o.close();
    o.open("else if (cv < 0.0) {");
    o.line(&format!("x1 = {};", literal(std::f64::consts::PI)));
    o.close();
}

/// Rusinkiewicz (`RUSIN_TH_TD_PD`): `(theta_h, theta_d, phi_d)` of the half
/// vector `h = normalize(l + v)` (the normal when that sum is 0).
fn write_rusinkiewicz_coordinates(o: &mut Out, y: &Syn) {
    let one = "1.0";
    let n3 = y.vec3("0.0", "0.0", one);
    o.line(&y.var_v("h", "l + v"));
    o.line(&y.let_f("hl", "length(h)"));
    o.open("if (hl > 0.0) {");
    o.line("h = h / hl;");
    o.close();
    o.open("else {");
    o.line(&format!("h = {n3};"));
    o.close();
    o.line(&y.let_f("sh", "length(h.xy)"));
    o.line(&format!("x0 = {};", y.atan2("sh", "h.z")));
    o.line(&y.var_f("cp", one));
    o.line(&y.var_f("sp", "0.0"));
    o.open("if (sh > 0.0) {");
    o.line("cp = h.x / sh;");
    o.line("sp = h.y / sh;");
    o.close();
    o.line(&y.let_f("d0", &format!("dot(l, {})", y.vec3("h.z * cp", "h.z * sp", "-sh"))));
    o.line(&y.let_f("d1", &format!("dot(l, {})", y.vec3("-sp", "cp", "0.0"))));
    o.line(&y.let_f("d2", "dot(l, h)"));
    o.line(&y.let_f("sd", &format!("length({})", y.vec2("d0", "d1"))));
    o.line(&format!("x1 = {};", y.atan2("sd", "d2")));
    o.open("if (sd > 0.0) {");
    o.line(&format!("x2 = {};", y.atan2("d1", "d0")));
    o.close();
}

/// Cartesian: the six components of `l` and `v`, unrotated.
fn write_cartesian_coordinates(o: &mut Out) {
    for (j, c) in ["l.x", "l.y", "l.z", "v.x", "v.y", "v.z"].iter().enumerate() {
        o.line(&format!("x{j} = {c};"));
    }
}

/// Step 4: the domain box mapped to `[-1, 1]`, clamped.
fn write_domain_map(o: &mut Out, y: &Syn, model: &Model) {
    o.line("// domain box -> [-1, 1], clamped");
    for j in 0..model.dim() {
        let (lo, hi) = (model.domain.min[j], model.domain.max[j]);
        if hi - lo > 0.0 {
            let e = format!("2.0 * (x{j} - {}) / ({} - {}) - 1.0", literal(lo), literal(hi), literal(lo));
            o.line(&y.let_f(&format!("u{j}"), &format!("clamp({e}, -1.0, 1.0)")));
        } else {
            o.line(&y.let_f(&format!("u{j}"), "0.0"));
        }
    }
}

/// Step 5: the 1-D basis tables, shared by every `P` and `Q`.
fn write_tables(o: &mut Out, y: &Syn, model: &Model, deg: &[usize]) {
    o.line(&format!("// 1-D {} tables t<dimension>_<degree>", model.basis.name()));
    for (j, &dj) in deg.iter().enumerate() {
        for k in 1..=dj {
            let e = match (k, model.basis) {
                (1, _) => format!("u{j}"),
                (2, Basis::Chebyshev) => format!("2.0 * u{j} * t{j}_1 - 1.0"),
                (_, Basis::Chebyshev) => format!("2.0 * u{j} * t{j}_{} - t{j}_{}", k - 1, k - 2),
                (2, Basis::Legendre) => format!("(3.0 * u{j} * t{j}_1 - 1.0) / 2.0"),
                (_, Basis::Legendre) => {
                    format!("({}.0 * u{j} * t{j}_{} - {}.0 * t{j}_{}) / {k}.0", 2 * k - 1, k - 1, k - 1, k - 2)
                }
                (_, Basis::Monomial) => format!("u{j} * t{j}_{}", k - 1),
            };
            o.line(&y.let_f(&format!("t{j}_{k}"), &e));
        }
    }
}

/// Steps 6-7: per channel `P`, `Q` and `f`, then the returned vector.
fn write_channels(o: &mut Out, y: &Syn, model: &Model, chans: &[usize], unique: &[usize]) {
    let one = "1.0";
    let pre = match model.prefactor {
        Prefactor::None => one.to_string(),
        Prefactor::CosV => "max(wo.z, 0.0)".into(),
        Prefactor::CosLCosV => "max(wi.z, 0.0) * max(wo.z, 0.0)".into(),
    };
    o.line(&y.let_f("c", &pre));
    for &c in unique {
        let ch = &model.channels[c];
        o.line(&format!("// channel {c} '{}': {} + {} coefficients", ch.name, ch.p.coeffs.len(), ch.q.coeffs.len()));
        for (pn, poly) in [("P", &ch.p), ("Q", &ch.q)] {
            let var = format!("{pn}{c}");
            o.line(&y.var_f(&var, "0.0"));
            for (k, &a) in poly.indices.iter().zip(&poly.coeffs) {
                let factors: Vec<String> =
                    k.iter().enumerate().filter(|(_, &kj)| kj > 0).map(|(j, &kj)| format!("t{j}_{kj}")).collect();
                let lit = literal(a);
                if factors.is_empty() {
                    o.line(&format!("{var} += {lit};"));
                } else {
                    o.line(&format!("{var} += {lit} * ({});", factors.join(" * ")));
                }
            }
        }
        let mut f = format!("(c * P{c}) / Q{c}");
        if model.output == OutputUnit::InvSteradianCosineFactor {
            f = format!("{f} / wo.z");
        }
        o.line(&y.let_f(&format!("F{c}"), &f));
    }
    let comps: Vec<String> = if chans.len() == 1 {
        vec![format!("F{}", chans[0]); 3]
    } else {
        chans.iter().map(|c| format!("F{c}")).collect()
    };
    o.line(&format!("return {};", y.vec3(&comps[0], &comps[1], &comps[2])));
}

/// Loads a model file and exports it; errors name the file.
pub fn export_file(model_path: &Path, opts: &ExportOptions) -> Result<String> {
    let model = super::models::load(model_path)?;
    export_shader(&model, opts).map_err(|e| match e {
        Error::Settings(msg) => Error::Data { path: model_path.into(), msg },
        e => e,
    })
}

/// Checks that `s` contains every literal of the exported channels (used by
/// tests and by `ratbrdf export` as a self-check): returns the first
/// coefficient or domain bound whose literal is missing.
pub fn missing_literal(model: &Model, channels: &[usize], s: &str) -> Option<f64> {
    let mut all: Vec<f64> = model.domain.min.iter().chain(&model.domain.max).copied().collect();
    for &c in channels {
        all.extend(model.channels[c].p.coeffs.iter().chain(&model.channels[c].q.coeffs));
    }
    let mut buf = String::new();
    all.into_iter().find(|&v| {
        buf.clear();
        let _ = write!(buf, "{}", literal(v));
        !s.contains(&buf)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals() {
        assert_eq!(literal(1.5), "1.50000000e0");
        assert_eq!(literal(-15110.41822431763), "(-1.51104182e4)");
        assert_eq!(literal(0.0), "0.0");
        assert_eq!(literal(1e-300), "0.0");
        assert!(check_literal(1e39, "x").is_err());
        assert!(is_identifier("brdf_tape2") && !is_identifier("2x") && !is_identifier("gl_x") && !is_identifier(""));
    }
}
