//! `ratbrdf convert`: exact round trips through ALTA text, CSV and `.rbdata`,
//! parametrization round trips, and clear errors.

use ratbrdf::data::{convert::convert, read_data, write_data};
use ratbrdf::data::{read_alta, Dataset};
use ratbrdf::Parametrization;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bundled() -> Dataset {
    read_alta(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat")).unwrap()
}

/// Two channels with explicit intervals and awkward numbers.
fn with_bounds() -> Dataset {
    let mut d = Dataset {
        source: PathBuf::from("synthetic"),
        param: Parametrization::Back,
        nout: 2,
        x: vec![],
        y: vec![],
        bounds: Some(vec![]),
        lines: vec![],
        param_out: Some("INV_STERADIAN".into()),
        meta: vec!["SAMPLE synthetic".into()],
    };
    for i in 0..50 {
        let t = i as f64 / 49.0;
        d.x.extend_from_slice(&[0.1 + t, (t * 7.0).sin() * 0.9, -1e-300 * t + 1.0 / 3.0 * t]);
        let (a, b) = (std::f64::consts::PI * t * 1e-7, 1e20 * t - 0.1);
        d.y.extend_from_slice(&[a, b]);
        let bs = d.bounds.as_mut().unwrap();
        bs.push([a - 0.5, a + 0.25]);
        bs.push([b, b + f64::EPSILON]);
        d.lines.push(i + 1);
    }
    d
}

/// Same values (everything but where the samples came from).
fn assert_same_values(a: &Dataset, b: &Dataset, keeps_header: bool) {
    assert_eq!(a.param, b.param);
    assert_eq!(a.nout, b.nout);
    assert_eq!(a.len(), b.len());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.x), bits(&b.x));
    assert_eq!(bits(&a.y), bits(&b.y));
    let bb = |d: &Dataset| {
        d.bounds.as_ref().map(|v| v.iter().flat_map(|p| [p[0].to_bits(), p[1].to_bits()]).collect::<Vec<_>>())
    };
    assert_eq!(bb(a), bb(b));
    if keeps_header {
        assert_eq!(a.param_out, b.param_out);
        assert_eq!(a.meta, b.meta);
    }
}

#[test]
fn round_trips_through_every_format_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    for (k, d) in [bundled(), with_bounds()].iter().enumerate() {
        for (ext, header) in [("dat", true), ("txt", true), ("csv", false), ("rbdata", true)] {
            let p = dir.path().join(format!("d{k}.{ext}"));
            write_data(d, &p).unwrap();
            let back = read_data(&p).unwrap();
            assert_same_values(d, &back, header);
            assert_eq!(back.source, p);
        }
        // a chain through all three, by the conversion entry point
        let (a, b, c, e) = (
            dir.path().join(format!("c{k}.dat")),
            dir.path().join(format!("c{k}.csv")),
            dir.path().join(format!("c{k}.rbdata")),
            dir.path().join(format!("c{k}-again.dat")),
        );
        write_data(d, &a).unwrap();
        convert(&a, &b, None, None).unwrap();
        convert(&b, &c, None, None).unwrap();
        let r = convert(&c, &e, None, None).unwrap();
        assert_eq!(r.samples, d.len());
        assert_same_values(d, &read_data(&e).unwrap(), false);
    }
    // CSV drops header lines and says so
    let r = convert(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat"),
        &dir.path().join("n.csv"),
        None,
        None,
    )
    .unwrap();
    assert!(r.notes.iter().any(|n| n.contains("PARAM_OUT")), "{:?}", r.notes);
}

#[test]
fn csv_header_and_rows() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.csv");
    write_data(&with_bounds(), &p).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert_eq!(text.lines().next().unwrap(), "tl,tb_cos_pb,tb_sin_pb,y0,y1,lo0,hi0,lo1,hi1");
    assert_eq!(text.lines().count(), 51);
    let bin = std::fs::read(dir.path().join("x.rbdata")).err();
    assert!(bin.is_some());
    write_data(&with_bounds(), &dir.path().join("x.rbdata")).unwrap();
    assert_eq!(&std::fs::read(dir.path().join("x.rbdata")).unwrap()[..10], b"RBDATA\0\n\x01\x00");
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn native_back_native_within_1e9() {
    // The bundled file, and a synthetic set over the hemisphere (views up to 80 degrees).
    let mut synth = Dataset { x: vec![], y: vec![], lines: vec![], bounds: None, ..bundled() };
    for i in 0..12 {
        for j in 0..15 {
            for k in 0..24 {
                let tl = 1.4 * i as f64 / 11.0;
                let tv = 1.396 * j as f64 / 14.0;
                let a = -3.1 + 6.2 * k as f64 / 23.0;
                synth.x.extend_from_slice(&[tl, tv * a.cos(), tv * a.sin()]);
                synth.y.push(1.0);
                synth.lines.push(synth.lines.len() + 1);
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    for (k, d) in [bundled(), synth].iter().enumerate() {
        let a = dir.path().join(format!("n{k}.rbdata"));
        let b = dir.path().join(format!("b{k}.csv"));
        let c = dir.path().join(format!("n{k}.dat"));
        write_data(d, &a).unwrap();
        let r = convert(&a, &b, Some(Parametrization::Back), None).unwrap();
        assert_eq!((r.param_from, r.param_to), (Parametrization::Native, Parametrization::Back));
        let back = read_data(&b).unwrap();
        assert_eq!(back.param, Parametrization::Back);
        assert!(!close(&back.x, &d.x, 1e-3), "coordinates did change");
        convert(&b, &c, Some(Parametrization::Native), None).unwrap();
        let again = read_data(&c).unwrap();
        assert_eq!(again.param, Parametrization::Native);
        assert_eq!(again.y, d.y);
        for i in 0..d.len() {
            assert!(close(again.xi(i), d.xi(i), 1e-9), "sample {i}: {:?} -> {:?}", d.xi(i), again.xi(i));
        }
    }
    // and through the other parametrizations
    let d = bundled();
    for p in [Parametrization::LightView, Parametrization::Rusinkiewicz, Parametrization::Cartesian] {
        let again = d.to_param(p).to_param(Parametrization::Native);
        for i in 0..d.len() {
            assert!(close(again.xi(i), d.xi(i), 1e-9), "{p:?} sample {i}");
        }
    }
}

#[test]
fn cli_converts_and_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat");
    let out = dir.path().join("y.csv");
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_ratbrdf")).args(args).output().unwrap();
    let st = run(&["convert", src.to_str().unwrap(), out.to_str().unwrap(), "--param", "back"]);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(String::from_utf8_lossy(&st.stdout).contains("-> "));
    assert_eq!(read_data(&out).unwrap().param, Parametrization::Back);
    // bad CSV line: file and line named, exit 2, no output
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "tl,tv_cos_dphi,tv_sin_dphi,y0\n0,0,0,1\n0,0,zz,1\n").unwrap();
    let o = dir.path().join("o.rbdata");
    let st = run(&["convert", bad.to_str().unwrap(), o.to_str().unwrap()]);
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("bad.csv:3: column 3 (tv_sin_dphi): 'zz' is not a number"), "{msg}");
    assert!(!o.exists());
    // unknown extension and parametrization
    let st = run(&["convert", src.to_str().unwrap(), dir.path().join("o.xlsx").to_str().unwrap()]);
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("o.xlsx"));
    let st = run(&["convert", src.to_str().unwrap(), o.to_str().unwrap(), "--param", "polar"]);
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("unknown --param 'polar'"));
    // a truncated .rbdata names the file
    write_data(&bundled(), &o).unwrap();
    let bytes = std::fs::read(&o).unwrap();
    std::fs::write(&o, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_data(&o).unwrap_err().to_string();
    assert!(e.contains("o.rbdata") && e.contains("invalid payload"), "{e}");
}

/// A corrupt length prefix in a `.rbdata` file is an error naming the file,
/// not a multi-exabyte allocation (issue 13, item 1).
#[test]
fn rbdata_length_bomb_is_an_error() {
    let hex = "524244415441000a0100fd0000000000000010";
    let bytes: Vec<u8> = (0..hex.len()).step_by(2).map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap()).collect();
    let e = ratbrdf::data::rbdata::decode_rbdata(&bytes, std::path::Path::new("bomb.rbdata")).unwrap_err().to_string();
    assert!(e.contains("bomb.rbdata"), "{e}");
    // 3 GiB claimed by a 15-byte file, below the 4 GiB limit: refused before allocation.
    let bytes = (0..30)
        .step_by(2)
        .map(|i| u8::from_str_radix(&"524244415441000a0100fc000000c0"[i..i + 2], 16).unwrap())
        .collect::<Vec<_>>();
    let e = ratbrdf::data::rbdata::decode_rbdata(&bytes, std::path::Path::new("g.rbdata")).unwrap_err().to_string();
    assert!(e.contains("g.rbdata") && e.contains("claims more memory"), "{e}");
}

/// ALTA's CARTESIAN columns are the view, then the light (its params.cpp:
/// `cos_l = x[5]`); ours are `(l, v)`. Reading swaps them and writing swaps
/// them back, so a file ALTA wrote means the same directions here.
#[test]
fn alta_cartesian_columns_are_view_then_light() {
    let (l, v) = ([0.6f64.sin(), 0.0, 0.6f64.cos()], [-0.3, 0.2, (1.0f64 - 0.13).sqrt()]);
    let text = format!(
        "#DIM 6 1\n#PARAM_IN CARTESIAN\n#PARAM_OUT INV_STERADIAN_COSINE_FACTOR\n{} {} {} {} {} {} 0.5\n",
        v[0], v[1], v[2], l[0], l[1], l[2]
    );
    let d = ratbrdf::data::parse_alta(&text, Path::new("c.dat"), None).unwrap();
    assert_eq!(d.xi(0), [l, v].concat().as_slice());
    let dirs = Parametrization::Cartesian.to_dirs(d.xi(0));
    assert!((dirs.v[2] - v[2]).abs() < 1e-15 && (dirs.l[2] - l[2]).abs() < 1e-15);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("w.dat");
    ratbrdf::data::write_alta(&d, &out).unwrap();
    let line = std::fs::read_to_string(&out).unwrap().lines().last().unwrap().to_string();
    let cols: Vec<f64> = line.split_whitespace().map(|t| t.parse().unwrap()).collect();
    assert_eq!(&cols[..6], [v, l].concat().as_slice());
}

/// `--input-param` replaces a `#PARAM_IN` this crate cannot parse; without
/// it, the error names the line and the way out.
#[test]
fn input_param_replaces_an_unknown_param_in() {
    let text = "#DIM 3 1\n#PARAM_IN SOMETHING_ELSE\n0.3 0.1 0.0 1.5\n";
    let e = ratbrdf::data::parse_alta(text, Path::new("u.dat"), None).unwrap_err().to_string();
    assert!(e.starts_with("u.dat:2: unknown input parametrization 'SOMETHING_ELSE'"), "{e}");
    assert!(e.contains("--input-param"), "{e}");
    let d = ratbrdf::data::parse_alta(text, Path::new("u.dat"), Some(Parametrization::Native)).unwrap();
    assert_eq!(d.param, Parametrization::Native);
    assert_eq!(d.xi(0), [0.3, 0.1, 0.0]);
}
