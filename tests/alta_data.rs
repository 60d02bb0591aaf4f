//! Every ALTA data file (issue 14, item 2): raw coordinates (`#PARAM_IN
//! UNKNOWN`, any `#DIM`) fitted as plain rational functions, ALTA's other
//! isotropic parametrization names, ALTA's binary data form, and the content
//! (not the extension) deciding how a file is read.

use ratbrdf::data::{parse_alta, parse_alta_binary, read_data, DataFormat, Dataset};
use ratbrdf::{fit, Basis, FitSettings, NoProgress, Parametrization, Prefactor, SearchMode};
use std::path::{Path, PathBuf};

fn bundled_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat")
}

/// `f(x) = (1 + 2x + x^2 / 2) / (1 + 0.3x + 0.1x^2)` on `[0, 4]`, 200 samples.
fn rational_1d() -> String {
    let mut s = "#DIM 1 1\n#PARAM_IN UNKNOWN\n".to_string();
    for i in 0..200 {
        let x = 4.0 * i as f64 / 199.0;
        s += &format!("{x:?} {:?}\n", (1.0 + 2.0 * x + 0.5 * x * x) / (1.0 + 0.3 * x + 0.1 * x * x));
    }
    s
}

fn raw_settings(dim: usize, dt: f64) -> FitSettings {
    let mut s = FitSettings {
        parametrization: Parametrization::raw(dim).unwrap(),
        prefactor: Prefactor::None,
        basis: Basis::Chebyshev,
        ..FitSettings::default()
    };
    s.tolerance.dt = dt;
    s
}

/// ALTA's 1-D rational-fitting case: the search stops at the rational's own
/// size, 3 + 3 coefficients, and recovers its coefficients. In the
/// Chebyshev basis on `u = x / 2 - 1`: `P = 8 + 8 T1 + T2`,
/// `Q = 2.2 + 1.4 T1 + 0.2 T2` (up to a common factor).
#[test]
fn one_d_raw_rational_is_recovered_at_its_size() {
    let data = parse_alta(&rational_1d(), Path::new("r1.dat"), None).unwrap();
    assert_eq!(data.param, Parametrization::Raw(1));
    let r = fit(&data, &raw_settings(1, 1e-6), &NoProgress).unwrap();
    let m = r.model.expect("a 3 + 3 rational fits");
    let c = &m.channels[0];
    assert_eq!((c.p.coeffs.len(), c.q.coeffs.len()), (3, 3));
    let k = c.p.coeffs[2];
    for (got, want) in c.p.coeffs.iter().chain(&c.q.coeffs).zip([8.0, 8.0, 1.0, 2.2, 1.4, 0.2]) {
        assert!((got / k - want).abs() < 1e-6, "{got} / {k} vs {want}");
    }
    let v = r.verification.unwrap();
    assert_eq!(v.outside, 0);
    assert!(v.linf[0] < 1e-9);
    // A raw model is evaluated at coordinates; its direction calls give NaN.
    let ev = m.evaluator();
    assert!((ev.eval_coords(0, &[1.0]) - 3.5 / 1.4).abs() < 1e-9);
    assert!(m.eval(0, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]).is_nan());
}

/// A 2-D raw rational `(2 + xy/2) / (1 + x/5 + y^2/2)` needs the terms
/// `1, y, x, y^2, xy` over `1, y, x, y^2`: 9 coefficients.
#[test]
fn two_d_raw_rational_fits_at_its_size() {
    let mut s = "#DIM 2 1\n#PARAM_IN UNKNOWN_INPUT\n".to_string();
    for i in 0..30 {
        for j in 0..30 {
            let (x, y) = (2.0 * i as f64 / 29.0 - 1.0, 3.0 * j as f64 / 29.0);
            s += &format!("{x:?} {y:?} {:?}\n", (2.0 + 0.5 * x * y) / (1.0 + 0.5 * y * y + 0.2 * x));
        }
    }
    let data = parse_alta(&s, Path::new("r2.dat"), None).unwrap();
    assert_eq!(data.param, Parametrization::Raw(2));
    let r = fit(&data, &raw_settings(2, 1e-6), &NoProgress).unwrap();
    let m = r.model.expect("fits");
    assert_eq!(m.channels[0].coeff_count(), 9);
    assert_eq!(r.verification.unwrap().outside, 0);
}

#[test]
fn raw_coordinates_are_refused_where_directions_are_needed() {
    let data = parse_alta(&rational_1d(), Path::new("r1.dat"), None).unwrap();
    // Fitting them in a direction parametrization.
    let e = fit(&data, &FitSettings::default(), &NoProgress).unwrap_err().to_string();
    assert!(e.contains("raw coordinates are fitted only as raw coordinates"), "{e}");
    // A prefactor, or the retro half.
    let mut s = raw_settings(1, 0.1);
    s.prefactor = Prefactor::CosLCosV;
    assert!(s.validate().unwrap_err().to_string().contains("--prefactor none"));
    let mut s = raw_settings(1, 0.1);
    s.selection.retro_half = true;
    assert!(s.validate().is_err());
    // The analysis tools.
    let e = data.require_directions("the moment analysis").unwrap_err().to_string();
    assert!(e.starts_with("r1.dat: the samples are raw coordinates"), "{e}");
    // Too many raw inputs.
    let e = parse_alta("#DIM 7 1\n#PARAM_IN UNKNOWN\n1 2 3 4 5 6 7 8\n", Path::new("w.dat"), None).unwrap_err();
    assert!(e.to_string().starts_with("w.dat:3: #DIM says 7 raw inputs"), "{e}");
    // `--input-param raw` on a native file fits its columns as they are.
    let text = std::fs::read_to_string(bundled_path()).unwrap();
    let d = parse_alta(&text, Path::new("y.dat"), Some(Parametrization::Raw(0))).unwrap();
    assert_eq!(d.param, Parametrization::Raw(3));
}

/// ALTA's `ISOTROPIC_TV_TL_DPHI` columns `(tv, tl, dphi)` are read as native
/// coordinates (`dphi = pl - pv` in both), here an RGB file made from the
/// bundled data, which then fits like the original.
#[test]
fn isotropic_tv_tl_dphi_rgb_file_reads_as_native() {
    let orig = read_data(&bundled_path()).unwrap();
    let mut s = "#DIM 3 3\n#PARAM_IN ISOTROPIC_TV_TL_DPHI\n#PARAM_OUT INV_STERADIAN_COSINE_FACTOR\n".to_string();
    for i in 0..orig.len() {
        let x = orig.xi(i);
        let (tv, dphi) = (x[1].hypot(x[2]), x[2].atan2(x[1]));
        let v = orig.yi(i, 0);
        s += &format!("{tv:?} {:?} {dphi:?} {v:?} {:?} {:?}\n", x[0], 0.9 * v, 0.8 * v);
    }
    let d = parse_alta(&s, Path::new("rgb.dat"), None).unwrap();
    assert_eq!(d.param, Parametrization::Native);
    assert_eq!(d.nout, 3);
    for i in 0..orig.len() {
        for j in 0..3 {
            assert!((d.xi(i)[j] - orig.xi(i)[j]).abs() < 1e-12, "sample {i}");
        }
    }
    let mut fs = FitSettings::default();
    fs.selection.retro_half = true;
    fs.tolerance.dt = 1.5;
    fs.mode = SearchMode::Fixed(14);
    let r = fit(&d, &fs, &NoProgress).unwrap();
    assert!(r.model.is_some(), "{:?}", r.channels.iter().map(|c| &c.status).collect::<Vec<_>>());
    // Partial parametrizations are refused with the way out.
    let e = parse_alta("#DIM 2 1\n#PARAM_IN RUSIN_TH_TD\n0.1 0.2 1\n", Path::new("h.dat"), None).unwrap_err();
    assert!(e.to_string().contains("--input-param raw"), "{e}");
}

/// ALTA binary data (layout of ALTA's `save_data_as_binary`), built here
/// from the bundled text file.
fn alta_binary(d: &Dataset, big: bool, trailer: &[u8]) -> Vec<u8> {
    let mut b = format!(
        "#DIM 3 1\n#PARAM_IN  ISOTROPIC_TL_TV_PROJ_DPHI\n#PARAM_OUT INV_STERADIAN_COSINE_FACTOR\n#FORMAT binary\n\
         #VERSION 0\n#PRECISION ieee754-double\n#SAMPLE_COUNT {}\n#VS 0\n#ENDIAN {}\n#BEGIN_STREAM\n",
        d.len(),
        if big { "big" } else { "little" }
    )
    .into_bytes();
    for i in 0..d.len() {
        for v in d.xi(i).iter().chain([d.yi(i, 0)].iter()) {
            b.extend_from_slice(&if big { v.to_be_bytes() } else { v.to_le_bytes() });
        }
    }
    b.extend_from_slice(trailer);
    b
}

#[test]
fn alta_binary_data_reads_as_the_text_form() {
    let text = read_data(&bundled_path()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (big, trailer) in [(false, &b"\n#END_STREAM\n"[..]), (true, &b""[..])] {
        let bytes = alta_binary(&text, big, trailer);
        // Any extension: the content decides.
        let p = dir.path().join(if big { "y.alta" } else { "y.dat" });
        std::fs::write(&p, &bytes).unwrap();
        assert_eq!(DataFormat::detect(&p).unwrap(), DataFormat::AltaBinary);
        let d = read_data(&p).unwrap();
        assert_eq!((d.param, d.nout, d.len()), (text.param, 1, text.len()));
        assert_eq!(d.x, text.x);
        assert_eq!(d.y, text.y);
        assert_eq!(d.param_out.as_deref(), Some("INV_STERADIAN_COSINE_FACTOR"));
    }
    // A stream shorter than the header says, and a count that would not fit
    // in memory: errors before any allocation for the samples.
    let mut bytes = alta_binary(&text, false, b"");
    bytes.truncate(bytes.len() - 8);
    let e = parse_alta_binary(&bytes, Path::new("t.bin"), None).unwrap_err().to_string();
    assert!(e.contains("doubles need") && e.contains("the stream holds"), "{e}");
    let huge = String::from_utf8_lossy(&alta_binary(&text, false, b""))
        .replace(&format!("#SAMPLE_COUNT {}", text.len()), "#SAMPLE_COUNT 18446744073709551615");
    let e = parse_alta_binary(huge.as_bytes(), Path::new("t.bin"), None).unwrap_err().to_string();
    assert!(e.contains("more than 2^64") || e.contains("the stream holds"), "{e}");
    let bad = String::from_utf8_lossy(&alta_binary(&text, false, b"")).replace("#VERSION 0", "#VERSION 3");
    let e = parse_alta_binary(bad.as_bytes(), Path::new("t.bin"), None).unwrap_err().to_string();
    assert!(e.contains("#VERSION 3 is not supported"), "{e}");
}

/// The binary form as the test file of ALTA's repository has it
/// (`sources/tests/brdf_small_simu_two_layers_binary.alta`): the header
/// between `#ALTA_BEGIN_HEADER` and `#ALTA_END_HEADER`, the doubles right
/// after it, no `#BEGIN_STREAM` and no trailer; and the two other ends
/// ALTA's header reader accepts, `#ALTA END HEADER` and none (the stream
/// starts at the first line that is not a `#` line). Each reads as the
/// text form, and the markers are not kept as metadata.
#[test]
fn alta_binary_data_with_alta_header_markers_reads_as_the_text_form() {
    let text = read_data(&bundled_path()).unwrap();
    let plain = alta_binary(&text, false, b"");
    let head_len = plain.windows(14).position(|w| w == b"#BEGIN_STREAM\n").unwrap();
    let (head, stream) = (&plain[..head_len], &plain[head_len + 14..]);
    let dir = tempfile::tempdir().unwrap();
    for (k, (begin, end)) in
        [("#ALTA_BEGIN_HEADER\n", "#ALTA_END_HEADER\n"), ("#ALTA BEGIN HEADER\n", "#ALTA END HEADER\n"), ("", "")]
            .into_iter()
            .enumerate()
    {
        let mut bytes = begin.as_bytes().to_vec();
        bytes.extend_from_slice(head);
        bytes.extend_from_slice(end.as_bytes());
        bytes.extend_from_slice(stream);
        let p = dir.path().join(format!("two-layers-{k}.alta"));
        std::fs::write(&p, &bytes).unwrap();
        assert_eq!(DataFormat::detect(&p).unwrap(), DataFormat::AltaBinary, "{begin:?}");
        let d = read_data(&p).unwrap();
        assert_eq!((d.param, d.nout, d.len()), (text.param, 1, text.len()), "{begin:?}");
        assert_eq!((&d.x, &d.y), (&text.x, &text.y), "{begin:?}");
        assert!(d.meta.iter().all(|m| !m.to_ascii_uppercase().contains("HEADER")), "{:?}", d.meta);
    }
    // Header lines that never say #FORMAT binary are text, not binary.
    let mut bytes = b"#ALTA_BEGIN_HEADER\n#DIM 3 1\n#ALTA_END_HEADER\n".to_vec();
    bytes.extend_from_slice(stream);
    let p = dir.path().join("no-format.alta");
    std::fs::write(&p, &bytes).unwrap();
    assert_ne!(DataFormat::detect(&p).unwrap(), DataFormat::AltaBinary);
    // A header that ends before its stream's samples: the count is checked.
    let mut short = b"#ALTA_BEGIN_HEADER\n".to_vec();
    short.extend_from_slice(head);
    short.extend_from_slice(b"#ALTA_END_HEADER\n");
    short.extend_from_slice(&stream[..stream.len() - 8]);
    let e = parse_alta_binary(&short, Path::new("t.alta"), None).unwrap_err().to_string();
    assert!(e.contains("doubles need") && e.contains("the stream holds"), "{e}");
    // The text twin of ALTA's test file, with the same markers: the markers
    // are not metadata there either.
    let twin =
        "#ALTA_BEGIN_HEADER\n#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n#VS 0\n#ALTA_END_HEADER\n0.1 0.2 0.3 1.5\n";
    let d = parse_alta(twin, Path::new("twin.alta"), None).unwrap();
    assert_eq!(d.len(), 1);
    assert!(d.meta.is_empty(), "{:?}", d.meta);
}

#[test]
fn any_extension_is_read_by_its_content() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read(bundled_path()).unwrap();
    for name in ["y.alta", "y.measure", "y"] {
        let p = dir.path().join(name);
        std::fs::write(&p, &text).unwrap();
        assert_eq!(DataFormat::detect(&p).unwrap(), DataFormat::Alta, "{name}");
        assert_eq!(read_data(&p).unwrap().len(), 7397);
    }
    // CSV without its extension.
    let csv = dir.path().join("c.csv");
    let orig = read_data(&bundled_path()).unwrap();
    ratbrdf::data::write_data(&orig, &csv).unwrap();
    let p = dir.path().join("c.table");
    std::fs::copy(&csv, &p).unwrap();
    assert_eq!(DataFormat::detect(&p).unwrap(), DataFormat::Csv);
    assert_eq!(read_data(&p).unwrap().x, orig.x);
    // convert takes the .alta extension on both sides.
    let out = dir.path().join("o.alta");
    ratbrdf::data::convert::convert(&dir.path().join("y.alta"), &out, None, None).unwrap();
    assert_eq!(read_data(&out).unwrap().x, orig.x);
}
