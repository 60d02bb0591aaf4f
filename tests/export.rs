//! Shader export: the generated GLSL and WGSL parse and validate with naga,
//! every coefficient is in the text with 9 significant digits, and an `f32`
//! evaluation that follows the generated code step by step matches the `f64`
//! evaluator.

use ratbrdf::eval::basis::multi_indices;
use ratbrdf::eval::{Channel, ChannelStats, DomainMap, Model, OutputUnit, Poly};
use ratbrdf::output::shader::{export_shader, literal, missing_literal, shader_channels, ExportOptions, ShaderLang};
use ratbrdf::{Basis, Parametrization, Prefactor};
use std::path::Path;
use std::process::Command;

fn reference() -> Model {
    ratbrdf::output::models::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/reference-model.json")).unwrap()
}

// ---------------------------------------------------------------- naga

fn validate(module: &naga::Module, what: &str, code: &str) {
    let mut v = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all());
    if let Err(e) = v.validate(module) {
        panic!("{what}: validation failed: {e:?}\n{code}");
    }
}

fn check_glsl(function: &str) {
    let src = format!(
        "#version 450\nlayout(location = 0) in vec3 in_wi;\nlayout(location = 1) in vec3 in_wo;\n\
         layout(location = 0) out vec4 out_color;\n{function}\n\
         void main() {{\n    out_color = vec4(brdf(in_wi, in_wo), 1.0);\n}}\n"
    );
    let mut fe = naga::front::glsl::Frontend::default();
    let opts = naga::front::glsl::Options::from(naga::ShaderStage::Fragment);
    let module = match fe.parse(&opts, &src) {
        Ok(m) => m,
        Err(e) => panic!("GLSL does not parse: {e:?}\n{src}"),
    };
    validate(&module, "GLSL", &src);
}

fn check_wgsl(function: &str) {
    let src = format!(
        "{function}\n@fragment\nfn main(@location(0) wi: vec3<f32>, @location(1) wo: vec3<f32>) -> @location(0) vec4<f32> {{\n    \
         return vec4<f32>(brdf(wi, wo), 1.0);\n}}\n"
    );
    let module = match naga::front::wgsl::parse_str(&src) {
        Ok(m) => m,
        Err(e) => panic!("WGSL does not parse: {}\n{src}", e.emit_to_string(&src)),
    };
    validate(&module, "WGSL", &src);
}

fn export(m: &Model, lang: ShaderLang, channels: Option<&[&str]>) -> String {
    let mut o = ExportOptions::new(lang);
    o.channels = channels.map(|c| c.iter().map(|s| s.to_string()).collect());
    export_shader(m, &o).unwrap()
}

// ---------------------------------------------------------------- f32 mirror of the generated code

/// The value a literal of the generated code has in `f32`.
fn lit(v: f64) -> f32 {
    literal(v).trim_start_matches('(').trim_end_matches(')').parse::<f32>().unwrap()
}

fn len2(a: f32, b: f32) -> f32 {
    (a * a + b * b).sqrt()
}

fn len3(a: [f32; 3]) -> f32 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f32; 3]) -> [f32; 3] {
    let n = len3(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// Follows the exported function statement by statement, in `f32`.
fn mirror(m: &Model, chans: &[usize], wi: [f32; 3], wo: [f32; 3]) -> [f32; 3] {
    if wi[2] <= 0.0 || wo[2] <= 0.0 {
        return [0.0; 3];
    }
    let (mut l, mut v) = (norm(wi), norm(wo));
    if m.parametrization != Parametrization::Cartesian {
        let sl = len2(l[0], l[1]);
        if sl > 0.0 {
            let (ca, sa) = (l[0] / sl, l[1] / sl);
            v = [ca * v[0] + sa * v[1], -sa * v[0] + ca * v[1], v[2]];
            l = [sl, 0.0, l[2]];
        }
    }
    let mut x = [0.0f32; 6];
    match m.parametrization {
        Parametrization::Native => {
            x[0] = l[0].atan2(l[2]);
            let sv = len2(v[0], v[1]);
            if sv > 0.0 {
                let tv = sv.atan2(v[2]);
                x[1] = tv * v[0] / sv;
                x[2] = -(tv * v[1] / sv);
            }
        }
        Parametrization::Back => {
            x[0] = l[0].atan2(l[2]);
            let mut b = [l[0] - v[0], l[1] - v[1], l[2] + v[2]];
            let bl = len3(b);
            b = if bl > 0.0 { [b[0] / bl, b[1] / bl, b[2] / bl] } else { [0.0, 0.0, 1.0] };
            let sb = len2(b[0], b[1]);
            if sb > 0.0 {
                let tb = sb.atan2(b[2]);
                x[1] = tb * b[0] / sb;
                x[2] = tb * b[1] / sb;
            }
        }
        Parametrization::LightView => {
            x[0] = l[0].atan2(l[2]);
            let w1 = -l[2] * v[0] + l[0] * v[2];
            let w2 = -v[1];
            let sp = len2(w1, w2);
            let cv = dot3(l, v);
            if sp > 0.0 {
                let tvl = sp.atan2(cv);
                x[1] = tvl * w1 / sp;
                x[2] = tvl * w2 / sp;
            } else if cv < 0.0 {
                x[1] = lit(std::f64::consts::PI);
            }
        }
        Parametrization::Rusinkiewicz => {
            let mut h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
            let hl = len3(h);
            h = if hl > 0.0 { [h[0] / hl, h[1] / hl, h[2] / hl] } else { [0.0, 0.0, 1.0] };
            let sh = len2(h[0], h[1]);
            x[0] = sh.atan2(h[2]);
            let (mut cp, mut sp) = (1.0f32, 0.0f32);
            if sh > 0.0 {
                cp = h[0] / sh;
                sp = h[1] / sh;
            }
            let d0 = dot3(l, [h[2] * cp, h[2] * sp, -sh]);
            let d1 = dot3(l, [-sp, cp, 0.0]);
            let d2 = dot3(l, h);
            let sd = len2(d0, d1);
            x[1] = sd.atan2(d2);
            if sd > 0.0 {
                x[2] = d1.atan2(d0);
            }
        }
        Parametrization::Cartesian => {
            x = [l[0], l[1], l[2], v[0], v[1], v[2]];
        }
        Parametrization::Raw(_) => panic!("raw models have no shader form"),
    }
    let dim = m.dim();
    let mut u = [0.0f32; 6];
    for j in 0..dim {
        let (lo, hi) = (m.domain.min[j], m.domain.max[j]);
        if hi - lo > 0.0 {
            u[j] = (2.0 * (x[j] - lit(lo)) / (lit(hi) - lit(lo)) - 1.0).clamp(-1.0, 1.0);
        }
    }
    let mut t = [[0.0f32; 32]; 6];
    for j in 0..dim {
        t[j][0] = 1.0;
        t[j][1] = u[j];
        for k in 2..32 {
            let kf = k as f32;
            t[j][k] = match m.basis {
                Basis::Chebyshev => 2.0 * u[j] * t[j][k - 1] - t[j][k - 2],
                Basis::Legendre => ((2.0 * kf - 1.0) * u[j] * t[j][k - 1] - (kf - 1.0) * t[j][k - 2]) / kf,
                Basis::Monomial => u[j] * t[j][k - 1],
            };
        }
    }
    let c = match m.prefactor {
        Prefactor::None => 1.0,
        Prefactor::CosV => wo[2].max(0.0),
        Prefactor::CosLCosV => wi[2].max(0.0) * wo[2].max(0.0),
    };
    let sum = |p: &Poly| {
        let mut s = 0.0f32;
        for (k, &a) in p.indices.iter().zip(&p.coeffs) {
            let mut term = 1.0f32;
            for (j, &kj) in k.iter().enumerate() {
                if kj > 0 {
                    term *= t[j][kj as usize];
                }
            }
            s += lit(a) * term;
        }
        s
    };
    let f: Vec<f32> = chans
        .iter()
        .map(|&ch| {
            let f = (c * sum(&m.channels[ch].p)) / sum(&m.channels[ch].q);
            match m.output {
                OutputUnit::InvSteradian => f,
                OutputUnit::InvSteradianCosineFactor => f / wo[2],
            }
        })
        .collect();
    if f.len() == 1 {
        [f[0]; 3]
    } else {
        [f[0], f[1], f[2]]
    }
}

// ---------------------------------------------------------------- random directions

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        // splitmix64
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform on the upper hemisphere, `z >= 0.02`.
    fn dir(&mut self) -> [f64; 3] {
        let z = 0.02 + 0.98 * self.next();
        let p = 2.0 * std::f64::consts::PI * self.next();
        let s = (1.0 - z * z).sqrt();
        // round to f32 so that both evaluations see the same direction
        [(s * p.cos()) as f32 as f64, (s * p.sin()) as f32 as f64, z as f32 as f64]
    }
}

fn f32v(a: [f64; 3]) -> [f32; 3] {
    [a[0] as f32, a[1] as f32, a[2] as f32]
}

/// Largest relative difference between the f32 mirror and the f64 evaluator
/// over `n` random direction pairs.
fn max_rel_error(m: &Model, chans: &[usize], n: usize, seed: u64) -> f64 {
    let e = m.evaluator();
    let mut rng = Rng(seed);
    let mut worst: f64 = 0.0;
    for _ in 0..n {
        let (wi, wo) = (rng.dir(), rng.dir());
        let got = mirror(m, chans, f32v(wi), f32v(wo));
        for (comp, &ch) in chans.iter().cycle().take(3).enumerate() {
            let comp = if chans.len() == 1 { comp } else { comp % 3 };
            let want = e.eval(ch, wi, wo);
            let g = got[comp] as f64;
            assert!(g.is_finite(), "non-finite f32 value at wi {wi:?} wo {wo:?}");
            let rel = (g - want).abs() / want.abs().max(1e-30);
            worst = worst.max(rel);
        }
    }
    worst
}

// ---------------------------------------------------------------- synthetic models

/// A model with smooth, well-conditioned P and a positive Q, in any
/// parametrization / basis / prefactor / unit.
fn toy(param: Parametrization, basis: Basis, prefactor: Prefactor, output: OutputUnit, nch: usize) -> Model {
    let dim = param.dim();
    let (min, max) = match param {
        Parametrization::Native | Parametrization::Back => (vec![0.1, -1.2, -1.0], vec![1.3, 1.1, 1.0]),
        Parametrization::LightView => (vec![0.1, -1.5, -1.2], vec![1.3, 2.5, 1.2]),
        Parametrization::Rusinkiewicz => (vec![0.0, 0.05, -3.0], vec![1.4, 1.5, 3.1]),
        Parametrization::Cartesian => (vec![-1.0, -1.0, 0.0, -1.0, -1.0, 0.0], vec![1.0; 6]),
        Parametrization::Raw(_) => (vec![-1.0; dim], vec![1.0; dim]),
    };
    let caps = vec![4; dim];
    let mut rng = Rng(7 + nch as u64);
    let channels = (0..nch)
        .map(|c| {
            let pi = multi_indices(dim, &caps, false, 12).unwrap();
            let qi = multi_indices(dim, &caps, false, 8).unwrap();
            let mut pc: Vec<f64> = (0..12).map(|_| 0.3 * (rng.next() - 0.5)).collect();
            pc[0] = 2.0 + c as f64;
            let mut qc: Vec<f64> = (0..8).map(|_| 0.2 * (rng.next() - 0.5)).collect();
            qc[0] = 3.0;
            Channel {
                name: ["r", "g", "b", "a"][c].into(),
                p: Poly { indices: pi, coeffs: pc },
                q: Poly { indices: qi, coeffs: qc },
                stats: ChannelStats::default(),
            }
        })
        .collect();
    let m = Model {
        parametrization: param,
        basis,
        prefactor,
        domain: DomainMap { min, max },
        output,
        channels,
        meta: vec![("source".into(), "synthetic".into())],
    };
    m.check().unwrap();
    m
}

// ---------------------------------------------------------------- tests

#[test]
fn reference_model_glsl_and_wgsl_validate() {
    let m = reference();
    let g = export(&m, ShaderLang::Glsl, None);
    assert!(g.contains("vec3 brdf(vec3 wi, vec3 wo)"), "{g}");
    check_glsl(&g);
    let w = export(&m, ShaderLang::Wgsl, None);
    assert!(w.contains("fn brdf(wi: vec3<f32>, wo: vec3<f32>) -> vec3<f32>"), "{w}");
    check_wgsl(&w);
}

#[test]
fn every_coefficient_is_inlined_with_nine_digits() {
    let m = reference();
    for lang in [ShaderLang::Glsl, ShaderLang::Wgsl] {
        let s = export(&m, lang, None);
        assert_eq!(missing_literal(&m, &[0], &s), None);
        for c in m.channels[0].p.coeffs.iter().chain(&m.channels[0].q.coeffs) {
            let text = format!("{c:.8e}");
            assert!(s.contains(&text), "{text} missing");
            // 9 significant digits identify the f32 value
            assert_eq!(text.parse::<f32>().unwrap(), *c as f32);
        }
        // P and Q share one set of tables: each table entry is defined once
        assert_eq!(s.matches("t1_1 = ").count(), 1);
    }
}

#[test]
fn reference_model_f32_path_matches_evaluator() {
    let m = reference();
    let worst = max_rel_error(&m, &[0], 1000, 1);
    eprintln!("reference model: max relative difference f32 vs f64 over 1000 pairs: {worst:.3e}");
    assert!(worst < 1e-3, "max relative difference {worst:e}");
}

#[test]
fn every_parametrization_basis_and_prefactor_validates_and_matches() {
    for param in Parametrization::ALL {
        for basis in Basis::ALL {
            for prefactor in Prefactor::ALL {
                for output in [OutputUnit::InvSteradian, OutputUnit::InvSteradianCosineFactor] {
                    let m = toy(param, basis, prefactor, output, 1);
                    check_glsl(&export(&m, ShaderLang::Glsl, None));
                    check_wgsl(&export(&m, ShaderLang::Wgsl, None));
                    let worst = max_rel_error(&m, &[0], 300, 11);
                    assert!(worst < 1e-4, "{param:?} {basis:?} {prefactor:?} {output:?}: {worst:e}");
                }
            }
        }
    }
}

#[test]
fn three_channels_and_selection() {
    let m = toy(Parametrization::Rusinkiewicz, Basis::Legendre, Prefactor::CosV, OutputUnit::InvSteradian, 4);
    // 4 channels: a selection is required
    assert!(export_shader(&m, &ExportOptions::new(ShaderLang::Glsl)).is_err());
    let sel: Vec<String> = ["b", "1", "r"].iter().map(|s| s.to_string()).collect();
    let chans = shader_channels(&m, Some(&sel)).unwrap();
    assert_eq!(chans, vec![2, 1, 0]);
    for lang in [ShaderLang::Glsl, ShaderLang::Wgsl] {
        let s = export(&m, lang, Some(&["b", "1", "r"]));
        assert!(s.contains("F2, F1, F0)"), "{s}");
        assert!(!s.contains("F3"));
        assert_eq!(missing_literal(&m, &chans, &s), None);
        if lang == ShaderLang::Glsl {
            check_glsl(&s)
        } else {
            check_wgsl(&s)
        }
    }
    assert!(max_rel_error(&m, &chans, 300, 5) < 1e-4);
    // a single channel fills all three components
    let s = export(&m, ShaderLang::Wgsl, Some(&["a"]));
    assert!(s.contains("return vec3<f32>(F3, F3, F3);"), "{s}");
    check_wgsl(&s);
    // unknown channels and two channels are errors
    let err = |c: &[&str]| {
        let mut o = ExportOptions::new(ShaderLang::Glsl);
        o.channels = Some(c.iter().map(|s| s.to_string()).collect());
        export_shader(&m, &o).unwrap_err().to_string()
    };
    assert!(err(&["luminance"]).contains("no channel 'luminance'"), "{}", err(&["luminance"]));
    assert!(err(&["7"]).contains("no channel '7'"));
    assert!(err(&["r", "g"]).contains("2 selected"));
    let mut o = ExportOptions::new(ShaderLang::Glsl);
    o.function_name = "3x".into();
    assert!(export_shader(&m, &o).is_err());
}

#[test]
fn cli_writes_file_and_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/reference-model.rbrdf");
    let out = dir.path().join("brdf.wgsl");
    let st = Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
        .args(["export", model.to_str().unwrap(), "--wgsl", "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    check_wgsl(&text);
    assert_eq!(text, export(&reference(), ShaderLang::Wgsl, None));
    // stdout, GLSL, explicit channel
    let st = Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
        .args(["export", model.to_str().unwrap(), "--glsl", "--channels", "0"])
        .output()
        .unwrap();
    assert!(st.status.success());
    check_glsl(&String::from_utf8(st.stdout).unwrap());
    // bad channel: exit 2, message names the file and the channel, no output
    let bad = dir.path().join("bad.glsl");
    let st = Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
        .args(["export", model.to_str().unwrap(), "--glsl", "--channels", "g", "-o", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("reference-model.rbrdf") && msg.contains("no channel 'g'"), "{msg}");
    assert!(!bad.exists());
    // neither --glsl nor --wgsl
    let st = Command::new(env!("CARGO_BIN_EXE_ratbrdf")).args(["export", model.to_str().unwrap()]).output().unwrap();
    assert!(!st.status.success());
}

/// The 100-coefficient model fitted to the yellow dense file at the paper's
/// tolerance (docs/examples) exports to GLSL and WGSL that validate, and the
/// f32 path stays close to the f64 evaluator.
#[test]
fn yellow_dense_model_exports_and_validates() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/examples/yellow-dense-back-dt0.5-N100.json");
    let m = ratbrdf::output::models::load(&p).unwrap();
    assert_eq!(m.channels[0].coeff_count(), 100);
    check_glsl(&export(&m, ShaderLang::Glsl, None));
    check_wgsl(&export(&m, ShaderLang::Wgsl, None));
    let worst = max_rel_error(&m, &[0], 1000, 7);
    eprintln!("yellow dense N = 100: max relative difference f32 vs f64: {worst:.3e}");
    assert!(worst < 1e-2, "max relative difference {worst:e}");
}

/// Issue 13, item 10: every function name is either refused with a clear
/// error or gives a shader that naga parses and validates (`--wgsl --name fn`
/// and `--glsl --name main` used to emit invalid code).
/// A raw model has no directions to take from `(wi, wo)`: refused, not
/// exported with made-up coordinates.
#[test]
fn raw_models_have_no_shader_form() {
    let m = toy(Parametrization::Raw(2), Basis::Chebyshev, Prefactor::None, OutputUnit::InvSteradian, 1);
    let e = export_shader(&m, &ExportOptions::new(ShaderLang::Glsl)).unwrap_err().to_string();
    assert!(e.contains("raw coordinates"), "{e}");
}

#[test]
fn function_names_are_refused_or_valid() {
    let m = reference();
    let names = [
        "brdf",
        "my_brdf",
        "_x",
        "fn",
        "main",
        "let",
        "loop",
        "mat3x3",
        "vec3",
        "float",
        "in",
        "out",
        "dot",
        "normalize",
        "sqrt",
        "atan",
        "wi",
        "wo",
        "u",
        "p",
        "q",
        "x",
        "f32",
        "uniform",
        "texture",
        "sample",
        "Self",
        "2x",
        "a-b",
        "",
        "__x",
        "_",
        "gl_Pos",
    ];
    let mut refused = 0;
    for lang in [ShaderLang::Glsl, ShaderLang::Wgsl] {
        for name in names {
            let mut o = ExportOptions::new(lang);
            o.function_name = name.to_string();
            match export_shader(&m, &o) {
                Err(e) => {
                    let e = e.to_string();
                    assert!(e.contains(&format!("function name '{name}'")), "{e}");
                    refused += 1;
                }
                Ok(code) => match lang {
                    ShaderLang::Glsl => check_glsl_named(&code, name),
                    ShaderLang::Wgsl => check_wgsl_named(&code, name),
                },
            }
        }
    }
    assert!(refused >= 10, "the clashing names are refused ({refused})");
}

fn check_glsl_named(function: &str, name: &str) {
    let src = format!(
        "#version 450\nlayout(location = 0) in vec3 in_wi;\nlayout(location = 1) in vec3 in_wo;\n\
         layout(location = 0) out vec4 out_color;\n{function}\n\
         void main() {{\n    out_color = vec4({name}(in_wi, in_wo), 1.0);\n}}\n"
    );
    let mut fe = naga::front::glsl::Frontend::default();
    let opts = naga::front::glsl::Options::from(naga::ShaderStage::Fragment);
    let module = match fe.parse(&opts, &src) {
        Ok(m) => m,
        Err(e) => panic!("name '{name}': GLSL does not parse: {e:?}"),
    };
    validate(&module, &format!("GLSL, name '{name}'"), "");
}

fn check_wgsl_named(function: &str, name: &str) {
    let src = format!(
        "{function}\n@fragment\nfn frag_entry(@location(0) wi_in: vec3<f32>, @location(1) wo_in: vec3<f32>) -> @location(0) vec4<f32> {{\n    \
         return vec4<f32>({name}(wi_in, wo_in), 1.0);\n}}\n"
    );
    let module = match naga::front::wgsl::parse_str(&src) {
        Ok(m) => m,
        Err(e) => panic!("name '{name}': WGSL does not parse: {}", e.emit_to_string(&src)),
    };
    validate(&module, &format!("WGSL, name '{name}'"), "");
}
