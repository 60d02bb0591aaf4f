//! The command line: bad input gives one clear line naming file, line and
//! problem, exit status 2, and no output file; a fit writes a model that
//! `eval` reads back with 0 samples outside.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
}

fn tmpdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const HEAD: &str = "#DIM 3 1\n#VS 0\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n";

fn small_data() -> String {
    let mut s = HEAD.to_string();
    for i in 0..3 {
        let tl = 0.3 + 0.3 * i as f64;
        for j in 0..12 {
            for k in 0..6 {
                let tv = 1.2 * j as f64 / 11.0;
                let p = -1.5 + 3.0 * k as f64 / 5.0;
                let y = 1.0 + 0.5 * (tl * tv).cos();
                s += &format!("{tl} {} {} {y}\n", tv * p.cos(), tv * p.sin());
            }
        }
    }
    s
}

fn fails_cleanly(out: &Output, expect: &str, model: &Path) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(expect), "expected '{expect}' in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one-line error: {err}");
    assert!(!model.exists(), "no output file may be left behind");
}

fn fit_to(data: &Path, model: &Path, extra: &[&str]) -> Output {
    bin().arg("fit").arg(data).arg("-q").arg("-o").arg(model).args(extra).output().unwrap()
}

#[test]
fn bad_inputs_are_clear_errors() {
    let d = tmpdir();
    let m = d.path().join("m.json");
    let cases: Vec<(String, &str)> = vec![
        (format!("{HEAD}0 0 0 1\n0 0 1\n"), "bad.dat:5: expected 4 numbers"),
        (format!("{HEAD}0 0 zz 1\n"), "bad.dat:4: column 3: 'zz' is not a number"),
        (format!("{HEAD}0 0 0 nan\n"), "bad.dat:4: column 4: value 'nan' is not finite"),
        (format!("{HEAD}0 0 0 -inf\n"), "bad.dat:4: column 4: value '-inf' is not finite"),
        ("#DIM 3 1\n#PARAM_IN NOPE\n0 0 0 1\n".to_string(), "bad.dat:2: unknown input parametrization 'NOPE'"),
        (HEAD.to_string(), "bad.dat: no samples in the file"),
    ];
    for (text, expect) in cases {
        let f = write(d.path(), "bad.dat", &text);
        fails_cleanly(&fit_to(&f, &m, &[]), expect, &m);
    }
    let missing = d.path().join("missing.dat");
    fails_cleanly(&fit_to(&missing, &m, &[]), "missing.dat: No such file", &m);
    let good = write(d.path(), "good.dat", &small_data());
    fails_cleanly(&fit_to(&good, &m, &["--dt", "0"]), "tolerance dt must be > 0", &m);
    fails_cleanly(&fit_to(&good, &m, &["--dt", "-1"]), "tolerance dt must be > 0", &m);
    fails_cleanly(
        &fit_to(&good, &m, &["--min-coeffs", "9", "--max-coeffs", "4"]),
        "min-coeffs (9) is larger than max-coeffs (4)",
        &m,
    );
    let bad_ext = d.path().join("m.txt");
    fails_cleanly(&fit_to(&good, &bad_ext, &[]), "unknown model extension", &bad_ext);
    // An unknown parametrization on the command line is clap's error (exit 2).
    let out = bin().arg("fit").arg(&good).args(["--param", "polar"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("invalid value 'polar'"));
}

#[test]
fn fit_then_eval_every_format() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    for ext in ["json", "rbrdf"] {
        let m = d.path().join(format!("m.{ext}"));
        let out = fit_to(&data, &m, &["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let ev = bin().arg("eval").arg(&m).arg(&data).arg("--json").output().unwrap();
        assert!(ev.status.success(), "{}", String::from_utf8_lossy(&ev.stderr));
        let v: serde_json::Value = serde_json::from_slice(&ev.stdout).unwrap();
        assert_eq!(v["outside"], 0, "{v}");
        assert_eq!(v["samples"], 216);
        assert!(v["linf"][0].as_f64().unwrap() <= 0.05);
    }
    let alta = d.path().join("m.func");
    assert!(fit_to(&data, &alta, &["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none"]).status.success());
    let text = std::fs::read_to_string(&alta).unwrap();
    assert!(text.starts_with("#ALTA FUNC HEADER\n"));
    assert!(text.contains("\n#PARAM_IN SCHLICK_TL_TK_PROJ_DPHI\n"));
    assert!(text.contains("--func rational_function_chebychev"));
    // `eval --values` writes the model's value at every sample, as brdf2data does.
    let json = d.path().join("m.json");
    assert!(fit_to(&data, &json, &["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none"]).status.success());
    let vals = d.path().join("v.dat");
    let ev = bin().arg("eval").arg(&json).arg(&data).arg("--values").arg(&vals).output().unwrap();
    assert!(ev.status.success(), "{}", String::from_utf8_lossy(&ev.stderr));
    let m = ratbrdf::output::models::load(&json).unwrap();
    let written = ratbrdf::data::read_data(&vals).unwrap();
    let input = ratbrdf::data::read_data(&data).unwrap();
    assert_eq!(written.len(), input.len());
    assert_eq!(written.x, input.x);
    let ev = m.evaluator();
    let conv = input.to_param(m.parametrization);
    for i in 0..input.len() {
        let (p, q) = ev.parts_coords(0, conv.xi(i));
        assert_eq!(written.yi(i, 0), p / q);
    }
    // The same model through `export --alta` is the file `fit -o m.func` wrote.
    let exported = bin().arg("export").arg(&json).arg("--alta").output().unwrap();
    assert!(exported.status.success());
    let strip = |t: &str| t.lines().filter(|l| !l.starts_with("#CMD")).collect::<Vec<_>>().join("\n");
    assert_eq!(strip(&String::from_utf8_lossy(&exported.stdout)), strip(&text));
    // A model ALTA cannot express is refused before the fit, with the fix.
    let out = fit_to(&data, &d.path().join("c.brdf"), &["--dt", "0.05"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--basis legendre"));
    // No temporary files left in the output directory.
    let leftovers: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn no_fit_exits_1_without_model() {
    let d = tmpdir();
    // Conflicting duplicates: no function passes through both segments.
    let data = write(d.path(), "c.dat", &format!("{HEAD}0.5 0.1 0 1\n0.5 0.1 0 3\n0.7 0.2 0 1\n"));
    let m = d.path().join("m.json");
    let out = fit_to(&data, &m, &["--dt", "0.1", "--max-coeffs", "6"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("NoFit"));
    assert!(!m.exists());
}

/// Issue 13, items 4, 6 and 7: an output that is an input or another output,
/// or that lies in a missing directory, is refused before any work (exit 2,
/// one line), and the input is left as it was.
#[test]
fn outputs_that_would_clobber_are_refused_up_front() {
    let d = tmpdir();
    let data = write(d.path(), "j.dat", &small_data());
    let before = std::fs::read(&data).unwrap();
    let same = fit_to(&data, &data, &[]);
    let err = String::from_utf8_lossy(&same.stderr);
    assert_eq!(same.status.code(), Some(2), "{err}");
    assert!(err.contains("is the input"), "{err}");
    assert_eq!(std::fs::read(&data).unwrap(), before, "the data file is untouched");

    let m = d.path().join("m.json");
    let both = fit_to(&data, &m, &["--report-json", m.to_str().unwrap()]);
    fails_cleanly(&both, "are the same file", &m);

    // A missing directory fails at once, before the fit, and leaves no report.
    let r = d.path().join("r.json");
    let missing = d.path().join("nope/m.json");
    let out = fit_to(&data, &missing, &["--report-json", r.to_str().unwrap()]);
    fails_cleanly(&out, "does not exist", &r);

    // export onto its own model, moments onto its data.
    let ok = fit_to(&data, &m, &[]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let model = std::fs::read(&m).unwrap();
    let out = bin().arg("export").arg(&m).arg("--glsl").arg("-o").arg(&m).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read(&m).unwrap(), model, "the model is untouched");
    let out = bin().arg("moments").arg(&data).arg("--svg").arg(&data).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read(&data).unwrap(), before);
}

/// Issue 13, items 11 and 14: `eval --dt` must be a finite positive number
/// (exit 2), and a check that leaves samples outside exits 1 with channel
/// names in the table.
#[test]
fn eval_validates_dt_and_fails_a_failed_check() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let m = d.path().join("m.json");
    let out = fit_to(&data, &m, &["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for dt in ["0", "-1", "NaN", "inf"] {
        let ev = bin().arg("eval").arg(&m).arg(&data).arg(format!("--dt={dt}")).output().unwrap();
        let err = String::from_utf8_lossy(&ev.stderr);
        assert_eq!(ev.status.code(), Some(2), "--dt {dt}: {err}");
        assert!(err.contains("--dt must be a finite number > 0"), "{err}");
    }
    let ok = bin().arg("eval").arg(&m).arg(&data).output().unwrap();
    assert_eq!(ok.status.code(), Some(0), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(String::from_utf8_lossy(&ok.stdout).contains("channel 0: Linf"), "channels are named");
    let tight = bin().arg("eval").arg(&m).arg(&data).args(["--dt", "1e-9"]).output().unwrap();
    let err = String::from_utf8_lossy(&tight.stderr);
    assert_eq!(tight.status.code(), Some(1), "{err}");
    assert!(err.contains("check failed"), "{err}");
}

/// Issue 13, item 12: `moments` reads every data format `fit` reads (a
/// `.rbdata` input said "not valid UTF-8"), and `--threads 10000` is refused
/// at once.
#[test]
fn analysis_verbs_read_binary_data_and_threads_are_bounded() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let bin_data = d.path().join("s.rbdata");
    let conv = bin().arg("convert").arg(&data).arg(&bin_data).output().unwrap();
    assert!(conv.status.success(), "{}", String::from_utf8_lossy(&conv.stderr));
    let out = bin().arg("moments").arg(&bin_data).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(2), "{err}");
    assert!(!err.contains("UTF-8"), "{err}");
    let out = bin().arg("fit").arg(&data).args(["--threads", "10000", "-q"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--threads 10000"), "{err}");
}

/// Issue 13, item 13: with stderr not a terminal (as here, a pipe), a fit
/// prints one line per finished size as it goes; `-q` prints none.
#[test]
fn progress_lines_off_a_terminal() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let out = bin()
        .arg("fit")
        .arg(&data)
        .args(["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("channel 0") && l.contains("N = ")).collect();
    assert!(lines.len() >= 2, "one line per size: {err}");
    assert!(lines.iter().all(|l| l.starts_with('[') && l.contains("dt = 0.0500")), "{err}");
    let quiet = bin()
        .arg("fit")
        .arg(&data)
        .args(["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none", "-q"])
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&quiet.stderr).contains("N = "), "-q is quiet");
}

/// `eval` checks a model against the segments it was fitted to: the file's
/// own intervals when the fit used them (meta `file_intervals`), not the
/// default tolerance (issue 14, point 6 of the format spec).
#[test]
fn eval_rebuilds_the_fitted_segments_from_the_model() {
    let d = tmpdir();
    let mut s = "#DIM 3 1\n#VS 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n".to_string();
    for line in small_data().lines().skip(3) {
        let v: Vec<f64> = line.split_whitespace().map(|t| t.parse().unwrap()).collect();
        // A wavy value with a wide interval (half width 2): a coarse fit uses the room.
        let y = v[3] + 1.5 * (7.0 * v[1]).sin();
        s += &format!("{} {} {} {y} 2\n", v[0], v[1], v[2]);
    }
    let data = write(d.path(), "w.dat", &s);
    let m = d.path().join("m.json");
    let out = fit_to(&data, &m, &["--max-coeffs", "3", "--prefactor", "none", "--no-positive"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let model = ratbrdf::output::models::load(&m).unwrap();
    let meta = |k: &str| model.meta.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.as_str());
    assert_eq!(meta("file_intervals"), Some("true"));
    assert_eq!(meta("positive"), Some("false"));
    assert!(model.channels[0].stats.linf > 0.5, "the fit must use more than the default 0.5");
    let ev = bin().arg("eval").arg(&m).arg(&data).arg("--json").output().unwrap();
    assert!(ev.status.success(), "{}", String::from_utf8_lossy(&ev.stderr));
    let v: serde_json::Value = serde_json::from_slice(&ev.stdout).unwrap();
    assert_eq!(v["outside"], 0, "{v}");
    // With --dt 0.5 the same model leaves samples outside: exit 1.
    let ev = bin().arg("eval").arg(&m).arg(&data).args(["--dt", "0.5"]).output().unwrap();
    assert_eq!(ev.status.code(), Some(1));
}

/// Issue 13, item 14: `eval` warns when the data lie outside the model's
/// domain box (the model extrapolates there) or carry another unit than the
/// model's output; data inside the box and in its unit give no warning.
#[test]
fn eval_warns_about_data_outside_the_box_or_in_another_unit() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let m = d.path().join("m.json");
    let out = fit_to(&data, &m, &["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let ok = bin().arg("eval").arg(&m).arg(&data).output().unwrap();
    let err = String::from_utf8_lossy(&ok.stderr);
    assert!(!err.contains("warning"), "no warning on the fitted data: {err}");
    // The same samples plus 6 at a steeper incidence, in the cosine-weighted unit.
    let mut other = small_data().replacen("#VS 0\n", "#VS 0\n#PARAM_OUT INV_STERADIAN_COSINE_FACTOR\n", 1);
    for k in 0..6 {
        other += &format!("1.3 0.2 {} 1.0\n", 0.1 * k as f64);
    }
    let other = write(d.path(), "o.dat", &other);
    let ev = bin().arg("eval").arg(&m).arg(&other).args(["--dt", "10"]).output().unwrap();
    let err = String::from_utf8_lossy(&ev.stderr);
    assert!(err.contains("6 of 222 samples lie outside the model's domain box"), "{err}");
    assert!(err.contains("#PARAM_OUT INV_STERADIAN_COSINE_FACTOR") && err.contains("mixes"), "{err}");
}

/// Issue 12, item 3: one isolated jump makes every size infeasible at a
/// tight tolerance; `--noise-aware` widens that sample's segment to its
/// neighbours' median, the fit exists, the model records it (meta
/// `noise`), and `eval` checks against the same widened segments.
#[test]
fn noise_aware_segments_absorb_an_isolated_jump() {
    let d = tmpdir();
    let mut text = String::new();
    for (i, line) in small_data().lines().enumerate() {
        // One sample, in the middle of the second incidence, 3 above its neighbours.
        if i == 3 + 72 + 30 {
            let v: Vec<f64> = line.split_whitespace().map(|t| t.parse().unwrap()).collect();
            text += &format!("{} {} {} {}\n", v[0], v[1], v[2], v[3] + 3.0);
        } else {
            text += line;
            text += "\n";
        }
    }
    let data = write(d.path(), "j.dat", &text);
    let args = ["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none"];
    let m = d.path().join("m.json");
    let plain = fit_to(&data, &m, &args);
    assert_eq!(plain.status.code(), Some(1), "{}", String::from_utf8_lossy(&plain.stdout));
    let out = fit_to(&data, &m, &[&args[..], &["--noise-aware"]].concat());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let note = stdout.lines().find(|l| l.contains("noise-aware segments (8 neighbours, factor 1): ")).expect(&stdout);
    let widened: usize = note.split(": ").nth(2).and_then(|r| r.split(' ').next()).unwrap().parse().unwrap();
    assert!((1..=8).contains(&widened) && note.contains(" of 216 widened beyond dt"), "{note}");
    let model = ratbrdf::output::models::load(&m).unwrap();
    assert!(model.meta.iter().any(|(k, v)| k == "noise" && v == "8 1"), "{:?}", model.meta);
    let ev = bin().arg("eval").arg(&m).arg(&data).output().unwrap();
    assert_eq!(ev.status.code(), Some(0), "{}", String::from_utf8_lossy(&ev.stderr));
}

/// Issue 13, item 15: a smallest-tolerance search says which tolerances it
/// probed, and the size lines have a header naming their columns.
#[test]
fn min_dt_names_the_range_it_tried() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let out = bin()
        .arg("fit")
        .arg(&data)
        .args(["--coeffs", "4", "--min-dt", "--dt", "0.01", "--prefactor", "none", "-q"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let note = stdout.lines().find(|l| l.contains("smallest-tolerance search at N = 4: ")).expect(&stdout);
    assert!(note.contains(" probes from dt 0.0100 to ") && note.contains("smallest with a fit"), "{note}");
    assert!(stdout.contains("sizes tried: coefficient count N, tolerance, verdict"), "{stdout}");
}

/// Issue 13, item 11: a coordinate no direction pair has (1e300, or degrees
/// where radians are expected) is an error naming the line and the column,
/// not a value clamped onto the hemisphere's edge.
#[test]
fn out_of_range_angles_are_errors() {
    let d = tmpdir();
    let mut text = small_data();
    text += "1e300 0.1 0.2 1.0\n";
    let data = write(d.path(), "big.dat", &text);
    let m = d.path().join("m.json");
    let out = fit_to(&data, &m, &["--max-coeffs", "4"]);
    fails_cleanly(&out, "big.dat:220: column 1 (tl) = 1e300 is out of range", &m);
    let degrees = write(d.path(), "deg.dat", &format!("{HEAD}30 10 5 1.0\n"));
    let out = fit_to(&degrees, &m, &["--max-coeffs", "4"]);
    fails_cleanly(&out, "(degrees given?)", &m);
}

/// A reader that closes standard output early (`| head -1`) does not stop
/// the command: it still writes its model, and exits 0 (std's `println!`
/// panicked on the broken pipe, exit 101, before the model was written).
#[test]
fn a_closed_stdout_does_not_stop_a_fit() {
    use std::process::Stdio;
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let m = d.path().join("m.json");
    let mut child = bin()
        .arg("fit")
        .arg(&data)
        .args(["--dt", "0.05", "--max-coeffs", "20", "--prefactor", "none", "-q", "-o"])
        .arg(&m)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(m.exists(), "the model is written");
}

/// `--max-outliers`: three corrupted samples of a smooth file are left out,
/// listed by line on standard output and in the model; `eval` of the model
/// on the same file finds the three and passes; with an explicit `--dt` it
/// checks every sample and fails. A malformed budget is a clear error.
#[test]
fn outlier_budget_is_listed_and_eval_splits_the_samples_the_same_way() {
    let d = tmpdir();
    let mut lines: Vec<String> = small_data().lines().map(String::from).collect();
    // Data lines 10, 100 and 200 of the file (0-based 9, 99, 199): values tripled.
    for l in [9usize, 99, 199] {
        let mut cols: Vec<String> = lines[l].split_whitespace().map(String::from).collect();
        let y: f64 = cols[3].parse().unwrap();
        cols[3] = format!("{}", 3.0 * y);
        lines[l] = cols.join(" ");
    }
    let data = write(d.path(), "spiked.dat", &(lines.join("\n") + "\n"));
    let m = d.path().join("m.json");
    let out = fit_to(&data, &m, &["--param", "native", "--prefactor", "none", "--dt", "0.05", "--max-outliers", "3"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("outliers: 3 of at most 3 samples"), "{stdout}");
    for l in [10, 100, 200] {
        assert!(stdout.contains(&format!("line {l:6}")), "line {l} listed: {stdout}");
    }
    let text = std::fs::read_to_string(&m).unwrap();
    assert_eq!(text.matches("\"outlier\"").count(), 3, "{text}");
    let ev = bin().arg("eval").arg(&m).arg(&data).output().unwrap();
    let es = String::from_utf8_lossy(&ev.stdout);
    assert_eq!(ev.status.code(), Some(0), "{es}{}", String::from_utf8_lossy(&ev.stderr));
    assert!(es.contains("lists 3 samples") && es.contains("3 of them are in"), "{es}");
    assert!(es.contains("0 outside their segments") && es.contains("3 samples excluded"), "{es}");
    let strict = bin().arg("eval").arg(&m).arg(&data).args(["--dt", "0.05"]).output().unwrap();
    assert_eq!(strict.status.code(), Some(1), "{}", String::from_utf8_lossy(&strict.stdout));
    let bad = fit_to(&data, &d.path().join("b.json"), &["--max-outliers", "5 percent"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("give a sample count"), "{:?}", bad);
}

/// `fit --terms auto --prune`: the printed report names the chosen term
/// family and the pruning; the model `eval` reads back has 0 samples
/// outside; bad term options are one-line usage or settings errors that
/// leave no model.
#[test]
fn term_families_and_pruning_from_the_command_line() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let m = d.path().join("m.json");
    let out = bin()
        .arg("fit")
        .arg(&data)
        .args(["--dt", "0.02", "--terms", "auto", "--prune", "-o"])
        .arg(&m)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("  terms: "), "{text}");
    assert!(text.contains("term families searched"), "{text}");
    assert!(text.contains("pruning"), "{text}");
    let ev = bin().arg("eval").arg(&m).arg(&data).args(["--dt", "0.02"]).output().unwrap();
    let ev_text = String::from_utf8_lossy(&ev.stdout);
    assert!(ev.status.success() && ev_text.contains(" 0 outside"), "{ev_text}");
    let m2 = d.path().join("m2.json");
    fails_cleanly(&fit_to(&data, &m2, &["--term-weights", "1,2"]), "2 term weights for 3 dimensions", &m2);
    fails_cleanly(&fit_to(&data, &m2, &["--term-weights", "1,0,1"]), "term weight 0 is not in (0, 1e6]", &m2);
    fails_cleanly(&fit_to(&data, &m2, &["--even", "3"]), "even dimension 3 does not exist", &m2);
    // A usage error (clap's, with its hint line).
    let out = fit_to(&data, &m2, &["--prune", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected 'all', 'off' or a number of terms >= 1"));
    assert!(!m2.exists());
    // --terms sparse: the notes name the orders searched; its drop moves
    // are --prune's; one split is refused with the reason.
    let out = fit_to(&data, &m2, &["--dt", "0.02", "--terms", "sparse", "--sparse-degree", "4", "--prune", "off"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("sparse terms: a dictionary of") && text.contains("term orders searched"), "{text}");
    assert!(!text.contains("pruning"), "{text}");
    let ev = bin().arg("eval").arg(&m2).arg(&data).args(["--dt", "0.02"]).output().unwrap();
    assert!(ev.status.success(), "{}", String::from_utf8_lossy(&ev.stdout));
    let m3 = d.path().join("m3.json");
    fails_cleanly(&fit_to(&data, &m3, &["--terms", "sparse", "--coeffs", "6", "--np", "2"]), "not with one split", &m3);
}

/// Issue 40: `fit --coeffs N --dt none` writes the most accurate model of N
/// coefficients, recorded as fitted without a tolerance, which `eval` reads
/// back and passes (exit 0, every sample "inside"); a numeric `--dt` with
/// the same size caps the error and gives an L2 no lower, to rounding (here a cap above the uncapped error); `--dt none`
/// without a size, or an unknown word, is a one-line error (exit 2).
#[test]
fn dt_none_fits_the_most_accurate_model_of_a_size() {
    let d = tmpdir();
    let data = write(d.path(), "s.dat", &small_data());
    let m = d.path().join("m.json");
    let args = ["--coeffs", "6", "--prefactor", "none", "--report-json"];
    let r_none = d.path().join("none.json");
    let out = fit_to(&data, &m, &[&args[..], &[r_none.to_str().unwrap(), "--dt", "none"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("dt =   none"), "{}", String::from_utf8_lossy(&out.stdout));
    let model = std::fs::read_to_string(&m).unwrap();
    assert!(model.contains("\"none\""), "the model records no tolerance: {model}");
    let ev = bin().arg("eval").arg(&m).arg(&data).output().unwrap();
    assert_eq!(ev.status.code(), Some(0), "{}", String::from_utf8_lossy(&ev.stderr));
    let l2 = |p: &Path| -> f64 {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        v["channels"][0]["best"]["l2"].as_f64().unwrap()
    };
    let r_cap = d.path().join("cap.json");
    let m2 = d.path().join("m2.json");
    let out = fit_to(&data, &m2, &[&args[..], &[r_cap.to_str().unwrap(), "--dt", "0.2"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Equal to rounding: above the uncapped fit's error the cap holds it, and
    // the band's own polish may land on the same optimum a few ulps lower.
    assert!(l2(&r_none) <= l2(&r_cap) * (1.0 + 1e-9), "no cap {} against cap 0.2 {}", l2(&r_none), l2(&r_cap));
    let m3 = d.path().join("m3.json");
    fails_cleanly(&fit_to(&data, &m3, &["--dt", "none"]), "--dt none (no tolerance) needs a size", &m3);
    let bad = fit_to(&data, &m3, &["--dt", "nothing"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("expected a number or `none`, got `nothing`"));
    assert!(!m3.exists());
}
