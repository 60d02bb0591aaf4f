//! MERL input: a synthetic MERL file written from an analytic BRDF reads
//! back into a Rusinkiewicz dataset whose grid points reproduce the analytic
//! values; wrong sizes are clear errors naming the file.

use ratbrdf::data::merl::{cell_of, encode_merl, flat, grid_point, read_merl, CELLS, DIMS, FILE_BYTES, SCALE};
use ratbrdf::data::read_data;
use ratbrdf::Parametrization;
use std::path::Path;

/// An analytic, anisotropic-in-phi_d test BRDF (r, g, b in 1/sr).
fn analytic(x: [f64; 3]) -> [f64; 3] {
    let [h, d, p] = x;
    [
        0.05 + 3.0 * h.cos().powi(12) * (1.0 + 0.2 * p.cos()),
        0.04 + 1.5 * (-4.0 * h * h).exp() + 0.1 * d.sin(),
        0.03 + 0.5 * (h + d).cos().abs() + 0.01 * (2.0 * p).sin().abs(),
    ]
}

/// Cells left unmeasured: theta_d index 85 and above, and every 97th cell.
fn unmeasured(ih: usize, id: usize, ip: usize) -> bool {
    id >= 85 || flat(ih, id, ip) % 97 == 3
}

fn write_synthetic(path: &Path) -> usize {
    let mut raw = vec![0.0; 3 * CELLS];
    let mut measured = 0;
    for ih in 0..DIMS[0] {
        for id in 0..DIMS[1] {
            for ip in 0..DIMS[2] {
                let i = flat(ih, id, ip);
                if unmeasured(ih, id, ip) {
                    for c in 0..3 {
                        raw[i + c * CELLS] = -1.0;
                    }
                } else {
                    let f = analytic(grid_point(ih, id, ip));
                    for c in 0..3 {
                        raw[i + c * CELLS] = f[c] / SCALE[c];
                    }
                    measured += 1;
                }
            }
        }
    }
    std::fs::write(path, encode_merl(&raw)).unwrap();
    measured
}

#[test]
fn grid_points_reproduce_the_analytic_brdf() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic.binary");
    let measured = write_synthetic(&path);
    assert_eq!(std::fs::metadata(&path).unwrap().len() as usize, FILE_BYTES);
    let merl = read_merl(&path).unwrap();
    let d = read_data(&path).unwrap();
    assert_eq!(d.param, Parametrization::Rusinkiewicz);
    assert_eq!(d.nout, 3);
    assert_eq!(d.len(), measured);
    assert_eq!(d.param_out.as_deref(), Some("INV_STERADIAN"));
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    for i in 0..d.len() {
        let x = d.xi(i);
        let want = analytic([x[0], x[1], x[2]]);
        for (c, &w) in want.iter().enumerate() {
            assert!(rel(d.yi(i, c), w) < 1e-14, "sample {i} channel {c}: {} vs {w}", d.yi(i, c));
        }
        // the sample sits at its cell's grid point, and the lookup finds it
        let (ih, id, ip) = cell_of(x[0], x[1], x[2]);
        assert_eq!(grid_point(ih, id, ip), [x[0], x[1], x[2]]);
        assert_eq!(flat(ih, id, ip) + 1, d.lines[i]);
        assert_eq!(merl.lookup(x[0], x[1], x[2]), Some([d.yi(i, 0), d.yi(i, 1), d.yi(i, 2)]));
    }
    // unmeasured cells are absent and look up as None
    let [h, t, p] = grid_point(10, 86, 5);
    assert_eq!(merl.lookup(h, t, p), None);
    // a direction pair looks up the cell of its Rusinkiewicz coordinates
    let l = [0.4f64.sin(), 0.0, 0.4f64.cos()];
    let v = [-(0.7f64.sin()) * 0.3f64.cos(), 0.7f64.sin() * 0.3f64.sin(), 0.7f64.cos()];
    let mut x = [0.0; 3];
    Parametrization::Rusinkiewicz.from_dirs(&ratbrdf::eval::Dirs { l, v }, &mut x);
    let (ih, id, ip) = cell_of(x[0], x[1], x[2]);
    let g = grid_point(ih, id, ip);
    assert!(g[0] <= x[0] + 1e-12 && g[1] <= x[1] + 1e-12);
    let got = merl.lookup(x[0], x[1], x[2]).unwrap();
    let want = analytic(g);
    assert!((0..3).all(|c| rel(got[c], want[c]) < 1e-14));
    // convert to .rbdata keeps every value
    let out = dir.path().join("s.rbdata");
    ratbrdf::data::convert::convert(&path, &out, None, None).unwrap();
    let back = read_data(&out).unwrap();
    assert_eq!(back.x, d.x);
    assert_eq!(back.y, d.y);
    // MERL is read only
    assert!(ratbrdf::data::convert::convert(&out, &dir.path().join("x.binary"), None, None).is_err());
}

/// Cells with a negative stored value (MERL's missing measurements) give
/// no sample, and the dataset's header line says how many were dropped;
/// one negative channel is enough to drop a cell, and -0.0 is a value.
/// Reading the file and parsing its bytes give the same result.
#[test]
fn negative_cells_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic.binary");
    let measured = write_synthetic(&path);
    let merl = read_merl(&path).unwrap();
    assert_eq!(merl.unmeasured(), CELLS - measured);
    let d = read_data(&path).unwrap();
    assert_eq!(d.len(), measured);
    let note = format!("{} of {CELLS} cells not measured (a negative value) and left out", CELLS - measured);
    assert!(d.meta.iter().any(|m| m.contains(&note)), "{:?}", d.meta);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(ratbrdf::data::merl::parse_merl(&bytes, &path).unwrap(), merl);
    // One channel negative (blue of cell 5), and a -0.0 (red of cell 7, kept).
    let mut raw = merl.raw.clone();
    assert!(raw[5] >= 0.0 && raw[7] >= 0.0);
    raw[5 + 2 * CELLS] = -1.0;
    raw[7] = -0.0;
    let path2 = dir.path().join("one-channel.binary");
    std::fs::write(&path2, encode_merl(&raw)).unwrap();
    let m2 = read_merl(&path2).unwrap();
    assert_eq!(m2.unmeasured(), CELLS - measured + 1);
    assert_eq!(read_data(&path2).unwrap().len(), measured - 1);
    assert_eq!(m2.cell(0, 0, 5), None);
    assert_eq!(m2.cell(0, 0, 7).map(|v| v[0]), Some(0.0));
}

#[test]
fn wrong_sizes_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.binary");
    let mut bytes = encode_merl(&vec![1.0; 3 * CELLS]);
    bytes.truncate(FILE_BYTES - 8);
    std::fs::write(&path, &bytes).unwrap();
    let e = read_merl(&path).unwrap_err().to_string();
    assert!(e.contains("short.binary") && e.contains(&format!("{}", FILE_BYTES - 8)), "{e}");
    // wrong dimensions
    let path = dir.path().join("dims.binary");
    let mut bytes = encode_merl(&vec![1.0; 3 * CELLS]);
    bytes[8..12].copy_from_slice(&360i32.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let e = read_data(&path).unwrap_err().to_string();
    assert!(e.contains("dims.binary") && e.contains("90 x 90 x 360") && e.contains("expected 90 x 90 x 180"), "{e}");
    // too long
    let path = dir.path().join("long.binary");
    let mut bytes = encode_merl(&vec![1.0; 3 * CELLS]);
    bytes.extend_from_slice(&[0; 8]);
    std::fs::write(&path, &bytes).unwrap();
    assert!(read_merl(&path).unwrap_err().to_string().contains("long.binary"));
    // empty file, missing file
    let path = dir.path().join("empty.binary");
    std::fs::write(&path, b"").unwrap();
    assert!(read_merl(&path).unwrap_err().to_string().contains("empty.binary"));
    assert!(read_merl(&dir.path().join("none.binary")).unwrap_err().to_string().contains("none.binary"));
    // nothing measured
    let path = dir.path().join("blank.binary");
    std::fs::write(&path, encode_merl(&vec![-1.0; 3 * CELLS])).unwrap();
    assert!(read_data(&path).unwrap_err().to_string().contains("no measured cell"));
}

/// A synthetic MERL file fits with all three channels: every 997th measured
/// cell, Rusinkiewicz parametrization, 10% relative tolerance (the blue
/// channel has kinks, |cos| and |sin|, which cost coefficients); the model has
/// channels r, g, b and passes the independent verification.
#[test]
fn synthetic_merl_fits_three_channels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic.binary");
    write_synthetic(&path);
    let all = read_data(&path).unwrap();
    let data = all.filter(|i| i % 997 == 0);
    assert!(data.len() > 1000, "{}", data.len());
    let mut s = ratbrdf::FitSettings {
        parametrization: Parametrization::Rusinkiewicz,
        prefactor: ratbrdf::Prefactor::None,
        max_coeffs: 60,
        ..ratbrdf::FitSettings::default()
    };
    s.tolerance.kind = ratbrdf::ToleranceKind::Relative;
    s.tolerance.dt = 0.1;
    let r = ratbrdf::fit(&data, &s, &ratbrdf::NoProgress).unwrap();
    let m = r
        .model
        .as_ref()
        .unwrap_or_else(|| panic!("no model: {:?}", r.channels.iter().map(|c| c.status).collect::<Vec<_>>()));
    let names: Vec<&str> = m.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["r", "g", "b"]);
    let v = r.verification.unwrap();
    assert_eq!(v.outside, 0);
    assert!(v.positivity.iter().all(|p| p.is_proven()));
    eprintln!(
        "synthetic MERL, {} samples: coefficients {:?}, L2 {:?}",
        data.len(),
        m.channels.iter().map(|c| c.coeff_count()).collect::<Vec<_>>(),
        v.l2
    );
}
