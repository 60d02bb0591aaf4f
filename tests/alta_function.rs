//! ALTA function files (issue 14, item 1): what `alta_function_text` writes
//! is read back here by the rules of ALTA's own loader (its plugin manager's
//! header parse, `rational_function::load` and `rational_function_1d::load`,
//! described in `src/output/alta_function.rs`), then evaluated the way ALTA
//! evaluates it: the coefficient at position `i` belongs to ALTA's `i`-th
//! term (its `index2degree` counting, implemented here independently of the
//! writer's enumeration), ALTA's basis functions on ALTA's unclamped domain
//! map, the coordinates computed by ALTA's own maps from the data file's
//! native coordinates or from directions, and the cosine factor taken from
//! ALTA's map of those coordinates back to directions. The values must match
//! our evaluator on every sample of the bundled data inside the model's box.
//!
//! The same comparison against ALTA itself (built from its repository, its
//! `brdf2data` run on the exported files and on `data/retro-3M-jaune.dat`) is
//! reported in docs/format.md section 5; ALTA is not built in CI.

use ratbrdf::data::{read_data, Dataset};
use ratbrdf::eval::{Channel, ChannelStats, DomainMap, Model, OutputUnit, Poly};
use ratbrdf::output::alta_function::{alta_function_text, alta_term_order, check_alta, AltaFrame, AltaOptions};
use ratbrdf::{fit, Basis, FitSettings, NoProgress, Parametrization, Prefactor};
use std::path::Path;

// ---------------------------------------------------------------- ALTA's reader rules

/// A function file as ALTA's loader sees it.
struct AltaFile {
    dim_x: usize,
    dim_y: usize,
    param_in: String,
    func: Option<String>,
    min: Vec<f64>,
    max: Vec<f64>,
    /// Per channel: numerator and denominator coefficients, by position.
    channels: Vec<(Vec<f64>, Vec<f64>)>,
}

fn read_alta_function(text: &str) -> AltaFile {
    let mut lines = text.split('\n');
    assert_eq!(lines.next(), Some("#ALTA FUNC HEADER"), "the first line must be exactly the header tag");
    let (mut dim, mut param_in, mut cmd) = (None, None, None);
    let mut rest_start = None;
    let mut consumed = "#ALTA FUNC HEADER\n".len();
    for line in lines.by_ref() {
        consumed += line.len() + 1;
        let Some(h) = line.strip_prefix('#') else { panic!("header line without '#': {line:?}") };
        if h.starts_with(' ') {
            continue; // '# ' lines are comments
        }
        let mut it = h.split_whitespace();
        let key = it.next().unwrap_or("");
        if key == "ALTA" {
            assert_eq!(it.collect::<Vec<_>>(), ["HEADER", "END"]);
            rest_start = Some(consumed);
            break;
        }
        let value = it.collect::<Vec<_>>().join(" ");
        match key {
            "DIM" => dim = Some(value),
            "PARAM_IN" => param_in = Some(value),
            "CMD" => cmd = Some(value),
            "PARAM_OUT" => {}
            other => panic!("unexpected header key {other}"),
        }
    }
    let dim: Vec<usize> = dim.expect("#DIM").split_whitespace().map(|t| t.parse().unwrap()).collect();
    let (dim_x, dim_y) = (dim[0], dim[1]);
    // `--func <plugin>` from the command line; other tokens are ignored.
    let cmd: Vec<String> = cmd.unwrap_or_default().split_whitespace().map(String::from).collect();
    let func = cmd.iter().position(|t| t == "--func").map(|i| cmd[i + 1].clone());
    // The function body: skip lines up to the next one starting with '#', then tokens.
    let body = &text[rest_start.expect("#ALTA HEADER END")..];
    let from = body.find("\n#").map(|i| i + 1).unwrap_or(0);
    let from = if body.starts_with('#') { 0 } else { from };
    let mut tok = body[from..].split_whitespace();
    let mut next = || tok.next().expect("token").to_string();
    assert_eq!(next(), "#FUNC");
    assert_eq!(next(), "rational_function", "ALTA requires this literal name");
    assert_eq!(next(), "#MIN");
    let min: Vec<f64> = (0..dim_x).map(|_| next().parse().unwrap()).collect();
    assert_eq!(next(), "#MAX");
    let max: Vec<f64> = (0..dim_x).map(|_| next().parse().unwrap()).collect();
    let mut channels = vec![];
    for _ in 0..dim_y {
        assert_eq!(next(), "#NP");
        let np: usize = next().parse().unwrap();
        assert_eq!(next(), "#NQ");
        let nq: usize = next().parse().unwrap();
        let mut read = |n: usize| -> Vec<f64> {
            (0..n)
                .map(|_| {
                    for _ in 0..dim_x {
                        next(); // degree tokens are skipped
                    }
                    next().parse().unwrap()
                })
                .collect()
        };
        let p = read(np);
        let q = read(nq);
        channels.push((p, q));
    }
    AltaFile { dim_x, dim_y, param_in: param_in.expect("#PARAM_IN"), func, min, max, channels }
}

// ---------------------------------------------------------------- ALTA's term order, by counting

/// Number of degree vectors of `d` entries summing to `k`.
fn configurations(k: usize, d: usize) -> usize {
    if d == 1 || k == 0 {
        return 1;
    }
    (0..=k).map(|i| configurations(k - i, d - 1)).sum()
}

/// ALTA's degrees of term `i` in `d` dimensions: find the total-degree block
/// of `i`, then fill the degree vector from its last entry to its first, each
/// entry the smallest value whose configurations of the remaining entries
/// contain the offset of `i` within the block.
fn index2degree(i: usize, d: usize) -> Vec<u32> {
    let mut deg = vec![0u32; d];
    if i == 0 {
        return deg;
    }
    if d == 1 {
        deg[0] = i as u32;
        return deg;
    }
    let (mut start, mut k) = (1usize, 1usize);
    while i >= start + configurations(k, d) {
        start += configurations(k, d);
        k += 1;
    }
    let mut j = i - start;
    let mut left = k;
    for e in (1..d).rev() {
        let mut v = 0;
        loop {
            let n = configurations(left - v, e);
            if j < n {
                break;
            }
            j -= n;
            v += 1;
        }
        deg[e] = v as u32;
        left -= v;
    }
    deg[0] = left as u32;
    deg
}

// ---------------------------------------------------------------- ALTA's evaluation

fn alta_basis(plugin: Option<&str>, x: f64, k: u32) -> f64 {
    match plugin {
        None => x.powi(k as i32),
        Some("rational_function_chebychev") => {
            if x.abs() <= 1.0 {
                (k as f64 * x.acos()).cos()
            } else {
                let (mut a, mut b) = (1.0, x);
                for _ in 1..k {
                    (a, b) = (b, 2.0 * x * b - a);
                }
                if k == 0 {
                    1.0
                } else {
                    b
                }
            }
        }
        Some("rational_function_legendre") | Some("rational_function_cosine") => {
            let (mut a, mut b) = (1.0, x);
            if k == 0 {
                return 1.0;
            }
            for n in 2..=k {
                let n = n as f64;
                (a, b) = (b, ((2.0 * n - 1.0) * x * b - (n - 1.0) * a) / n);
            }
            b
        }
        Some(other) => panic!("unknown plugin {other}"),
    }
}

/// ALTA's directions `(v, l)` (its CARTESIAN order) of coordinates `x` of `param`.
fn alta_to_cartesian(param: &str, x: &[f64]) -> [f64; 6] {
    let l = [x[0].sin(), 0.0, x[0].cos()];
    let t = x[1].hypot(x[2]);
    let (ux, uy) = if t > 0.0 { (x[1] / t * t.sin(), x[2] / t * t.sin()) } else { (0.0, 0.0) };
    let v = match param {
        "ISOTROPIC_TL_TV_PROJ_DPHI" => [ux, uy, t.cos()],
        "SCHLICK_TL_TK_PROJ_DPHI" => {
            // v is the mirror of r = (-lx, -ly, lz) about k.
            let k = [ux, uy, t.cos()];
            let kr = l[2] * k[2] - l[0] * k[0];
            [2.0 * kr * k[0] + l[0], 2.0 * kr * k[1], 2.0 * kr * k[2] - l[2]]
        }
        "RETRO_TL_TVL_PROJ_DPHI" => {
            let (c, s) = if t > 0.0 { (x[1] / t, x[2] / t) } else { (0.0, 0.0) };
            let cos_v = x[0].cos() * t.cos() + c * x[0].sin() * t.sin();
            let sin_v = (1.0 - (cos_v * cos_v).min(1.0)).sqrt();
            if sin_v != 0.0 {
                let sd = t.sin() * s / sin_v;
                [sin_v * (1.0 - (sd * sd).min(1.0)).sqrt(), sin_v * sd, cos_v]
            } else {
                [0.0, 0.0, cos_v]
            }
        }
        other => panic!("no ALTA map for {other} in this test"),
    };
    [v[0], v[1], v[2], l[0], l[1], l[2]]
}

/// ALTA's coordinates of `param` from its CARTESIAN `(v, l)`.
fn alta_from_cartesian(param: &str, c: &[f64; 6]) -> Vec<f64> {
    let (v, l) = ([c[0], c[1], c[2]], [c[3], c[4], c[5]]);
    match param {
        "ISOTROPIC_TL_TV_PROJ_DPHI" => {
            let (tl, tv) = (l[2].acos(), v[2].acos());
            let dphi = l[1].atan2(l[0]) - v[1].atan2(v[0]);
            vec![tl, tv * dphi.cos(), tv * dphi.sin()]
        }
        "SCHLICK_TL_TK_PROJ_DPHI" => {
            let k = [v[0] - l[0], v[1] - l[1], v[2] + l[2]];
            let n = (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
            let tk = (k[2] / n).acos();
            let dphi = l[1].atan2(l[0]) - (k[1] / n).atan2(k[0] / n);
            vec![l[2].acos(), tk * dphi.cos(), tk * dphi.sin()]
        }
        "RETRO_TL_TVL_PROJ_DPHI" => {
            let (cv, cl) = (v[2], l[2]);
            let cvl = v[0] * l[0] + v[1] * l[1] + v[2] * l[2];
            let (sl, sv, svl) = ((1.0 - cl * cl).sqrt(), (1.0 - cv * cv).sqrt(), (1.0 - cvl * cvl).sqrt());
            let sdp = (l[1].atan2(l[0]) - v[1].atan2(v[0])).sin();
            if svl != 0.0 && sl != 0.0 {
                let cphi = (cv - cl * cvl) / (sl * svl);
                let sphi = sdp * sv / svl;
                let t = cvl.acos();
                vec![cl.acos(), t * cphi, t * sphi]
            } else {
                vec![cl.acos(), cv.acos() - cl.acos(), 0.0]
            }
        }
        other => panic!("no ALTA map for {other} in this test"),
    }
}

/// ALTA's value of channel `ch` at its coordinates `x`.
fn alta_value(f: &AltaFile, ch: usize, x: &[f64]) -> f64 {
    let plugin = f.func.as_deref();
    let term = |i: usize| -> f64 {
        let deg = index2degree(i, f.dim_x);
        (0..f.dim_x)
            .map(|k| {
                let u = 2.0 * ((x[k] - f.min[k]) / (f.max[k] - f.min[k]) - 0.5);
                alta_basis(plugin, u, deg[k])
            })
            .product()
    };
    let (p, q) = &f.channels[ch];
    let mut pv: f64 = p.iter().enumerate().map(|(i, a)| a * term(i)).sum();
    let qv: f64 = q.iter().enumerate().map(|(i, b)| b * term(i)).sum();
    if plugin == Some("rational_function_cosine") {
        let c = alta_to_cartesian(&f.param_in, x);
        pv *= c[2] * c[5];
    }
    pv / qv
}

// ---------------------------------------------------------------- the comparison

fn bundled() -> Dataset {
    read_data(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat")).unwrap()
}

fn fitted(param: Parametrization, basis: Basis, prefactor: Prefactor) -> Model {
    let mut s = FitSettings { parametrization: param, basis, prefactor, ..FitSettings::default() };
    s.selection.retro_half = true;
    s.tolerance.dt = 1.5;
    let r = fit(&bundled(), &s, &NoProgress).unwrap();
    r.model.expect("the bundled data fit at dt 1.5")
}

/// Max relative difference between ALTA's evaluation of the exported file and
/// our evaluator, over the bundled samples inside the model's box; and how
/// many samples that was.
fn compare(m: &Model, frame: AltaFrame) -> (f64, usize) {
    let text = alta_function_text(m, &AltaOptions { frame }).unwrap();
    let f = read_alta_function(&text);
    assert_eq!(f.dim_x, m.dim());
    assert_eq!(f.dim_y, m.channels.len());
    assert_eq!(f.param_in, m.parametrization.alta_name());
    let data = bundled();
    assert_eq!(data.param, Parametrization::Native);
    let ours = data.to_param(m.parametrization);
    let ev = m.evaluator();
    let (mut worst, mut n) = (0.0f64, 0usize);
    for i in 0..data.len() {
        let x = ours.xi(i);
        if !(0..m.dim()).all(|j| m.domain.min[j] <= x[j] && x[j] <= m.domain.max[j]) {
            continue; // ALTA extrapolates where we clamp
        }
        let cart = match frame {
            // ALTA's native -> directions step, from the file's coordinates.
            AltaFrame::NativeData => alta_to_cartesian("ISOTROPIC_TL_TV_PROJ_DPHI", data.xi(i)),
            // Our directions, in ALTA's (v, l) order.
            AltaFrame::Directions => {
                let d = data.param.to_dirs(data.xi(i));
                [d.v[0], d.v[1], d.v[2], d.l[0], d.l[1], d.l[2]]
            }
        };
        let xa = if f.param_in == "ISOTROPIC_TL_TV_PROJ_DPHI" && frame == AltaFrame::NativeData {
            data.xi(i).to_vec() // same parametrization: ALTA copies the coordinates
        } else {
            alta_from_cartesian(&f.param_in, &cart)
        };
        for c in 0..m.channels.len() {
            let (p, q) = ev.parts_coords(c, x);
            let v = p / q;
            let a = alta_value(&f, c, &xa);
            worst = worst.max((a - v).abs() / v.abs().max(1e-3));
            n += 1;
        }
    }
    (worst, n)
}

/// Round-off of the coordinate maps and of the two evaluation orders; ALTA
/// itself (15 printed digits) matched to 1.0e-12 relative.
const ALTA_AGREEMENT: f64 = 1e-9;

#[test]
fn alta_term_order_matches_its_counting() {
    for d in 1..=6 {
        let order = alta_term_order(d, 7);
        assert_eq!(order.len(), configurations_up_to(7, d));
        for (i, k) in order.iter().enumerate() {
            assert_eq!(&index2degree(i, d), k, "term {i} in {d}-D");
        }
    }
    assert_eq!(alta_term_order(2, 2), [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]);
}

fn configurations_up_to(k: usize, d: usize) -> usize {
    (0..=k).map(|t| configurations(t, d)).sum()
}

#[test]
fn legendre_cosine_back_model_reads_back_as_alta_evaluates_it() {
    let m = fitted(Parametrization::Back, Basis::Legendre, Prefactor::CosLCosV);
    let text = alta_function_text(&m, &AltaOptions::default()).unwrap();
    assert!(text.contains("#CMD ratbrdf-"));
    assert!(text.contains("--func rational_function_cosine\n"));
    assert!(text.contains("\n#ALTA HEADER END\n\n#FUNC rational_function\n#MIN "));
    assert!(!text.contains("#BASIS") && !text.contains("#PREFACTOR"));
    for frame in [AltaFrame::NativeData, AltaFrame::Directions] {
        let (worst, n) = compare(&m, frame);
        assert!(n >= 2644, "{n} samples compared");
        assert!(worst < ALTA_AGREEMENT, "{frame:?}: max relative difference {worst:e}");
    }
}

#[test]
fn chebyshev_and_monomial_models_without_prefactor_read_back() {
    for (basis, func) in [(Basis::Chebyshev, "rational_function_chebychev"), (Basis::Monomial, "")] {
        let m = fitted(Parametrization::Back, basis, Prefactor::None);
        let text = alta_function_text(&m, &AltaOptions::default()).unwrap();
        let f = read_alta_function(&text);
        assert_eq!(f.func.as_deref().unwrap_or(""), func);
        for frame in [AltaFrame::NativeData, AltaFrame::Directions] {
            let (worst, _) = compare(&m, frame);
            assert!(worst < ALTA_AGREEMENT, "{basis:?} {frame:?}: {worst:e}");
        }
    }
}

#[test]
fn light_view_and_native_models_read_back() {
    for param in [Parametrization::LightView, Parametrization::Native] {
        let m = fitted(param, Basis::Legendre, Prefactor::CosLCosV);
        for frame in [AltaFrame::NativeData, AltaFrame::Directions] {
            let (worst, n) = compare(&m, frame);
            assert!(n > 0);
            assert!(worst < ALTA_AGREEMENT, "{param:?} {frame:?}: {worst:e}");
        }
    }
}

/// A model whose terms are not a prefix of ALTA's order (a separable set, and
/// a Q with a gap) is written with zeros in the positions it does not use.
#[test]
fn terms_outside_alta_prefix_get_zero_coefficients() {
    let idx = |v: &[[u32; 3]]| v.iter().map(|k| k.to_vec()).collect::<Vec<_>>();
    let m = Model {
        parametrization: Parametrization::Native,
        basis: Basis::Legendre,
        prefactor: Prefactor::None,
        domain: DomainMap { min: vec![0.2, -1.0, -0.5], max: vec![1.0, 1.0, 0.5] },
        output: OutputUnit::InvSteradian,
        channels: vec![Channel {
            name: "0".into(),
            p: Poly { indices: idx(&[[0, 0, 0], [0, 0, 2]]), coeffs: vec![1.0, 0.25] },
            q: Poly { indices: idx(&[[0, 0, 0], [0, 3, 0]]), coeffs: vec![2.0, -0.5] },
            stats: ChannelStats::default(),
        }],
        meta: vec![],
    };
    let f = read_alta_function(&alta_function_text(&m, &AltaOptions::default()).unwrap());
    let (p, q) = &f.channels[0];
    let order = alta_term_order(3, 3);
    assert_eq!(p.len(), 1 + order.iter().position(|k| k == &[0, 0, 2]).unwrap());
    assert_eq!(q.len(), 1 + order.iter().position(|k| k == &[0, 3, 0]).unwrap());
    assert_eq!(p.iter().filter(|&&c| c != 0.0).count(), 2);
    let ev = m.evaluator();
    for x in [[0.3, 0.1, 0.2], [0.9, -0.7, -0.4], [0.6, 0.0, 0.0]] {
        let (pv, qv) = ev.parts_coords(0, &x);
        assert!((alta_value(&f, 0, &x) - pv / qv).abs() < 1e-14);
    }
}

#[test]
fn models_alta_cannot_express_are_refused_with_the_fix() {
    let e = check_alta(Parametrization::Back, Basis::Chebyshev, Prefactor::CosLCosV).unwrap_err().to_string();
    assert!(e.contains("--basis legendre") && e.contains("--prefactor none"), "{e}");
    let e = check_alta(Parametrization::Back, Basis::Legendre, Prefactor::CosV).unwrap_err().to_string();
    assert!(e.contains("cos-v") && e.contains("--prefactor none"), "{e}");
    let e = check_alta(Parametrization::Rusinkiewicz, Basis::Legendre, Prefactor::None).unwrap_err().to_string();
    assert!(e.contains("--param back"), "{e}");
    for p in [Parametrization::Back, Parametrization::LightView, Parametrization::Native] {
        for (b, c) in [
            (Basis::Legendre, Prefactor::CosLCosV),
            (Basis::Legendre, Prefactor::None),
            (Basis::Chebyshev, Prefactor::None),
            (Basis::Monomial, Prefactor::None),
        ] {
            assert!(check_alta(p, b, c).is_ok(), "{p:?} {b:?} {c:?}");
        }
    }
}
