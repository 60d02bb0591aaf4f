//! Scene packs: a manifest yields exactly its materials and channels, a
//! reloaded pack evaluates bit for bit like the packed models, pruning keeps
//! every checked sample within the budget with Q proven positive, and bad
//! bundles are clear errors.

use ratbrdf::eval::pack::{decode, load, PackError, PackLoadError};
use ratbrdf::eval::{Channel, ChannelStats, DomainMap, Model, OutputUnit, Poly};
use ratbrdf::output::scene::build_pack;
use ratbrdf::{Basis, Parametrization, Prefactor};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rgb_model() -> Model {
    let ch = |name: &str, a: f64| Channel {
        name: name.into(),
        p: Poly { indices: vec![vec![0, 0, 0], vec![0, 1, 0], vec![1, 0, 1]], coeffs: vec![a, 0.25, -0.125] },
        q: Poly { indices: vec![vec![0, 0, 0], vec![0, 0, 1]], coeffs: vec![2.0, 0.5] },
        stats: ChannelStats::default(),
    };
    Model {
        parametrization: Parametrization::Native,
        basis: Basis::Legendre,
        prefactor: Prefactor::CosV,
        domain: DomainMap { min: vec![0.0, -1.0, -1.0], max: vec![1.5, 1.5, 1.0] },
        output: OutputUnit::InvSteradian,
        channels: vec![ch("r", 1.0), ch("g", 2.0), ch("b", 3.0)],
        meta: vec![],
    }
}

/// A scene directory: the RGB model, a manifest referring to it and to the
/// committed reference model, and the manifest's path.
fn scene(dir: &Path, tape_extra: &str) -> PathBuf {
    std::fs::create_dir_all(dir.join("models")).unwrap();
    ratbrdf::output::models::save(&rgb_model(), &dir.join("models/paint.rbrdf")).unwrap();
    let manifest = format!(
        "# two materials\n\
         [[material]]\n\
         name = \"tape\"\n\
         model = \"{}\"\n\
         channels = [\"0\"]\n\
         {tape_extra}\n\
         [[material]]\n\
         name = \"paint\"\n\
         model = \"models/paint.rbrdf\"\n\
         channels = [\"b\", 0]\n",
        root().join("data/reference-model.json").display()
    );
    let p = dir.join("scene.toml");
    std::fs::write(&p, manifest).unwrap();
    p
}

fn dirs(n: usize) -> Vec<([f64; 3], [f64; 3])> {
    let mut s = 0x1234_5678u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut dir = move || {
        let z: f64 = 0.05 + 0.95 * next();
        let p = std::f64::consts::TAU * next();
        let r = (1.0 - z * z).sqrt();
        [r * p.cos(), r * p.sin(), z]
    };
    (0..n).map(|_| (dir(), dir())).collect()
}

fn same_bits(a: &Model, ca: usize, b: &Model, cb: usize) {
    let (ea, eb) = (a.evaluator(), b.evaluator());
    for (wi, wo) in dirs(500) {
        assert_eq!(ea.eval(ca, wi, wo).to_bits(), eb.eval(cb, wi, wo).to_bits(), "at {wi:?} {wo:?}");
    }
}

#[test]
fn two_materials_exact_channels_and_bitwise_reload() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = scene(dir.path(), "");
    let out = dir.path().join("scene.rbpack");
    let st = Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
        .args(["pack", manifest.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..10], b"RBPACK\0\n\x01\x00");
    let pack = load(&out).unwrap();
    assert_eq!(pack.names().collect::<Vec<_>>(), ["tape", "paint"]);
    let tape = pack.get("tape").unwrap();
    let paint = pack.get("paint").unwrap();
    assert_eq!(tape.channels.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(), ["0"]);
    assert_eq!(paint.channels.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(), ["b", "r"]);
    assert!(pack.get("missing").is_none());
    // Without a budget nothing is dropped: bit for bit the source models.
    let reference = ratbrdf::output::models::load(&root().join("data/reference-model.json")).unwrap();
    same_bits(tape, 0, &reference, 0);
    same_bits(paint, 0, &rgb_model(), 2);
    same_bits(paint, 1, &rgb_model(), 0);
    // The library build and the reloaded file agree bit for bit.
    let (built, report) = build_pack(&manifest).unwrap();
    assert_eq!(report.materials.len(), 2);
    assert!(report.materials.iter().all(|m| m.channels.iter().all(|c| c.dropped.is_empty())));
    for (name, m) in built.materials() {
        let r = pack.get(name).unwrap();
        assert_eq!(m, r);
        for c in 0..m.channels.len() {
            same_bits(m, c, r, c);
        }
    }
}

#[test]
fn budget_drops_coefficients_and_keeps_every_sample_within() {
    let dir = tempfile::tempdir().unwrap();
    let data = root().join("data/retro-3M-jaune.dat");
    let budget = 5.0;
    let extra = format!("max_error = {budget}\ndata = \"{}\"\nretro_half = true\n", data.display());
    let manifest = scene(dir.path(), &extra);
    let (pack, report) = build_pack(&manifest).unwrap();
    let rep = &report.materials[0].channels[0];
    eprintln!(
        "dropped {} of {}: linf {:?} -> {:?}",
        rep.dropped.len(),
        rep.coeffs_before,
        rep.linf_before,
        rep.linf_after
    );
    assert!(!rep.dropped.is_empty(), "a budget of 5 frees at least the smallest numerator term");
    assert!(rep.grid_change.unwrap() <= budget);
    assert_eq!(rep.coeffs_after + rep.dropped.len(), rep.coeffs_before);
    assert!(rep.positivity.as_ref().unwrap().is_proven());
    assert!(rep.linf_after.unwrap() <= budget);
    let tape = pack.get("tape").unwrap();
    assert_eq!(tape.channels[0].coeff_count(), rep.coeffs_after);
    assert!(tape.meta.iter().any(|(k, _)| k == "pack_pruned"));
    // Independent re-check: every retro-half sample within the budget.
    let ds = ratbrdf::data::read_alta(&data).unwrap();
    let mut s = ratbrdf::FitSettings { parametrization: tape.parametrization, ..Default::default() };
    s.selection.retro_half = true;
    let sel = ratbrdf::fit::select(&ds, &s).unwrap().data;
    let e = tape.evaluator();
    for i in 0..sel.len() {
        let d = (e.eval_coords(0, sel.xi(i)) - sel.yi(i, 0)).abs();
        assert!(d <= budget, "sample {i}: {d}");
    }
    assert!(
        ratbrdf::fit::poles::certify(tape.basis, &tape.channels[0].q, 3, ratbrdf::fit::DEFAULT_CELL_BUDGET).is_proven()
    );
    // The untouched material is still bit for bit its source.
    same_bits(pack.get("paint").unwrap(), 0, &rgb_model(), 2);
    // A reload of the written bundle is bit for bit the built pack.
    let out = dir.path().join("b.rbpack");
    ratbrdf::output::scene::write_pack(&pack, &out).unwrap();
    let back = load(&out).unwrap();
    assert_eq!(&back, &pack);
    same_bits(back.get("tape").unwrap(), 0, tape, 0);
}

/// A model with a few negligible terms, and data it reproduces exactly:
/// exactly the negligible terms go, smallest first, numerator and denominator.
#[test]
fn greedy_drops_exactly_the_negligible_terms() {
    let dir = tempfile::tempdir().unwrap();
    let idx = |a: u32, b: u32, c: u32| vec![a, b, c];
    let model = Model {
        parametrization: Parametrization::Native,
        basis: Basis::Chebyshev,
        prefactor: Prefactor::None,
        domain: DomainMap { min: vec![0.1, -1.0, -1.0], max: vec![1.2, 1.2, 1.0] },
        output: OutputUnit::InvSteradian,
        channels: vec![Channel {
            name: "0".into(),
            p: Poly {
                indices: vec![idx(0, 0, 0), idx(0, 0, 1), idx(0, 1, 0), idx(1, 0, 0), idx(0, 2, 0)],
                coeffs: vec![1.0, 2e-5, 0.3, -1e-5, 0.2],
            },
            q: Poly { indices: vec![idx(0, 0, 0), idx(0, 0, 1), idx(0, 1, 0)], coeffs: vec![2.0, 3e-5, 0.5] },
            stats: ChannelStats::default(),
        }],
        meta: vec![],
    };
    let mut text = String::from("#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n");
    for i in 0..5 {
        for j in 0..9 {
            for k in 0..9 {
                let tl = 0.1 + 1.1 * i as f64 / 4.0;
                let tv = 1.2 * j as f64 / 8.0;
                let a = -1.5 + 3.0 * k as f64 / 8.0;
                let x = [tl, tv * a.cos(), tv * a.sin()];
                text += &format!("{} {} {} {:?}\n", x[0], x[1], x[2], model.eval_coords(0, &x));
            }
        }
    }
    std::fs::write(dir.path().join("d.dat"), text).unwrap();
    ratbrdf::output::models::save(&model, &dir.path().join("m.json")).unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        "[[material]]\nname = \"m\"\nmodel = \"m.json\"\nmax_error = 1e-3\ndata = \"d.dat\"\n",
    )
    .unwrap();
    let (pack, report) = build_pack(&dir.path().join("s.toml")).unwrap();
    let rep = &report.materials[0].channels[0];
    let got: Vec<(&str, &[u32], f64)> = rep.dropped.iter().map(|d| (d.poly.as_str(), &d.index[..], d.coeff)).collect();
    assert_eq!(got, vec![("P", &[1, 0, 0][..], -1e-5), ("P", &[0, 0, 1][..], 2e-5), ("Q", &[0, 0, 1][..], 3e-5)]);
    assert_eq!(rep.linf_before, Some(0.0));
    assert!(rep.linf_after.unwrap() <= 1e-3 && rep.grid_change.unwrap() <= 1e-3);
    let m = pack.get("m").unwrap();
    assert_eq!(m.channels[0].p.coeffs, vec![1.0, 0.3, 0.2]);
    assert_eq!(m.channels[0].q.coeffs, vec![2.0, 0.5]);
    assert_eq!(m.channels[0].stats.samples, 405);
}

#[test]
fn budget_below_the_models_own_error_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let data = root().join("data/retro-3M-jaune.dat");
    let extra = format!("max_error = 0.01\ndata = \"{}\"\nretro_half = true\n", data.display());
    let e = build_pack(&scene(dir.path(), &extra)).unwrap_err().to_string();
    assert!(e.contains("retro-3M-jaune.dat:") && e.contains("already exceeds max_error"), "{e}");
}

#[test]
fn bad_manifests_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let m = scene(dir.path(), "");
    let text = std::fs::read_to_string(&m).unwrap();
    let write = |t: &str| {
        std::fs::write(&m, t).unwrap();
        build_pack(&m).unwrap_err().to_string()
    };
    let e = write(&text.replace("channels = [\"b\", 0]", "channels = [\"luminance\"]"));
    assert!(e.contains("paint.rbrdf") && e.contains("no channel 'luminance'") && e.contains("0:r, 1:g, 2:b"), "{e}");
    let e = write(&text.replace("channels = [\"b\", 0]", "channels = [2, \"b\"]"));
    assert!(e.contains("selected twice"), "{e}");
    let e = write(&text.replace("name = \"paint\"", "name = \"tape\""));
    assert!(e.contains("'tape' appears twice"), "{e}");
    let e = write(&text.replace("name = \"paint\"", "name = \"paint\"\ncolour = 3"));
    assert!(e.contains("scene.toml:") && e.contains("colour"), "{e}");
    let e = write(&text.replace("name = \"paint\"", "name = \"paint\"\nmax_error = 0.1"));
    assert!(e.contains("needs a data file"), "{e}");
    let e = write(&text.replace("models/paint.rbrdf", "models/none.rbrdf"));
    assert!(e.contains("none.rbrdf"), "{e}");
    let e = write("");
    assert!(e.contains("no [[material]]"), "{e}");
}

#[test]
fn wrong_magic_and_version_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.rbpack");
    let (pack, _) = build_pack(&scene(dir.path(), "")).unwrap();
    ratbrdf::output::scene::write_pack(&pack, &out).unwrap();
    let good = std::fs::read(&out).unwrap();
    let mut b = good.clone();
    b[0] = b'X';
    assert!(matches!(decode(&b), Err(PackError::NotAPack)));
    assert!(decode(&b).unwrap_err().to_string().contains("not a ratbrdf pack"));
    // a model file is not a pack
    let model = std::fs::read(root().join("data/reference-model.rbrdf")).unwrap();
    assert!(matches!(decode(&model), Err(PackError::NotAPack)));
    let mut b = good.clone();
    b[8] = 7;
    std::fs::write(&out, &b).unwrap();
    match load(&out) {
        Err(e @ PackLoadError::Format { source: PackError::Version(7), .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("s.rbpack") && msg.contains("unsupported pack version 7"), "{msg}");
        }
        other => panic!("{other:?}"),
    }
    let e = ratbrdf::output::scene::load_pack(&out).unwrap_err().to_string();
    assert!(e.contains("s.rbpack") && e.contains("version 7"), "{e}");
    assert!(matches!(decode(&good[..good.len() - 5]), Err(PackError::Binary(_))));
    // CLI: a missing manifest is exit status 2 and leaves no bundle
    let none = dir.path().join("none.rbpack");
    let st = Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
        .args(["pack", dir.path().join("nope.toml").to_str().unwrap(), "-o", none.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("nope.toml"));
    assert!(!none.exists());
}

/// `eval PACK DATA --material NAME` checks the material as `eval` checks a
/// model: the tape (the reference model, one channel) says what `eval` of
/// its model file says; the paint (channels b and r of an RGB model) is
/// checked on the data's b and r only, so a wrong g column does not fail
/// it and a wrong b column does. Without --material, with an unknown one,
/// or with --material on a model file: exit 2 naming the way out.
#[test]
fn eval_checks_a_pack_material_on_the_channels_it_kept() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = scene(dir.path(), "");
    let pack = dir.path().join("scene.rbpack");
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_ratbrdf")).args(args).output().unwrap();
    let st = run(&["pack", manifest.to_str().unwrap(), "-o", pack.to_str().unwrap()]);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let (p, bundled) = (pack.to_str().unwrap(), root().join("data/retro-3M-jaune.dat"));
    let bundled = bundled.to_str().unwrap();
    // The tape, against its model file.
    let reference = root().join("data/reference-model.json");
    let a = run(&["eval", p, bundled, "--material", "tape", "--retro-half", "--json"]);
    let b = run(&["eval", reference.to_str().unwrap(), bundled, "--retro-half", "--json"]);
    assert_eq!(a.status.code(), b.status.code(), "{}", String::from_utf8_lossy(&a.stderr));
    assert_eq!(String::from_utf8_lossy(&a.stdout), String::from_utf8_lossy(&b.stdout));
    // The paint: RGB samples of its own model, then g and b spoiled.
    let m = rgb_model();
    let mut x = vec![];
    let mut y = vec![];
    for i in 0..200 {
        let t = i as f64 / 200.0;
        let xi = [0.1 + 1.3 * t, -0.9 + 2.3 * ((7.0 * t) % 1.0), -0.9 + 1.8 * ((13.0 * t) % 1.0)];
        for c in 0..3 {
            y.push(m.eval_coords(c, &xi));
        }
        x.extend_from_slice(&xi);
    }
    let data = |y: Vec<f64>| ratbrdf::data::Dataset {
        source: dir.path().join("rgb.dat"),
        param: Parametrization::Native,
        nout: 3,
        lines: (1..=200).collect(),
        x: x.clone(),
        y,
        bounds: None,
        param_out: None,
        meta: vec![],
    };
    let write = |name: &str, spoil: Option<usize>| {
        let mut v = y.clone();
        if let Some(c) = spoil {
            for row in v.chunks_mut(3) {
                row[c] += 1.0;
            }
        }
        let path = dir.path().join(name);
        ratbrdf::data::write_alta(&data(v), &path).unwrap();
        path.to_str().unwrap().to_string()
    };
    let (good, bad_g, bad_b) = (write("rgb.dat", None), write("g.dat", Some(1)), write("b.dat", Some(2)));
    for (file, code) in [(&good, 0), (&bad_g, 0), (&bad_b, 1)] {
        let o = run(&["eval", p, file, "--material", "paint", "--dt", "1e-6", "--relative"]);
        assert_eq!(
            o.status.code(),
            Some(code),
            "{file}: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("channel b:") && out.contains("channel r:") && !out.contains("channel g:"), "{out}");
    }
    // The ways out.
    for (args, want) in [
        (vec!["eval", p, &good], "--material (tape, paint)"),
        (vec!["eval", p, &good, "--material", "wood"], "no material 'wood' (it has: tape, paint)"),
        (vec!["eval", reference.to_str().unwrap(), bundled, "--material", "tape"], "is not a pack"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(want), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
}
