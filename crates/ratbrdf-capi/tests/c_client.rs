//! The C client (`tests/c/client.c` at the workspace root), compiled with the
//! system C compiler (`$CC`, else `cc`) against this crate's static library
//! and the committed header, run on the reference model and a pack made
//! from it: every value it prints must be the Rust evaluator's, bit for bit,
//! and under valgrind it must report 0 errors and no leaked block.

use ratbrdf_eval::pack::{encode, Pack};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `libratbrdf_c.a`, built beside the test binaries (`target/<profile>/`).
fn staticlib() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    [deps.parent().unwrap().join("libratbrdf_c.a"), deps.join("libratbrdf_c.a")]
        .into_iter()
        .find(|p| p.exists())
        .expect("libratbrdf_c.a beside the test binaries (cargo builds the staticlib with the crate)")
}

/// Builds the client once per test binary run, into a temporary directory.
fn build(dir: &Path) -> PathBuf {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = dir.join("client");
    let status = Command::new(&cc)
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-D_POSIX_C_SOURCE=199309L"])
        .arg("-I")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("include"))
        .arg(root().join("tests/c/client.c"))
        .arg(staticlib())
        .args(["-lm", "-lpthread", "-ldl", "-o"])
        .arg(&out)
        .status()
        .unwrap_or_else(|e| panic!("the C compiler '{cc}' could not be run ({e}): install one (CI: gcc)"));
    assert!(status.success(), "compiling tests/c/client.c failed");
    out
}

/// The reference model, and a pack holding it as "yellow" (plus a second material).
fn inputs(dir: &Path) -> (PathBuf, PathBuf) {
    let model = root().join("data/reference-model.rbrdf");
    let m = ratbrdf_eval::load(&model).unwrap();
    let json = ratbrdf_eval::load(root().join("data/reference-model.json")).unwrap();
    let pack = Pack::new(vec![("other".into(), json), ("yellow".into(), m)]).unwrap();
    let path = dir.join("scene.rbpack");
    std::fs::write(&path, encode(&pack).unwrap()).unwrap();
    (model, path)
}

#[test]
fn c_client_matches_the_rust_evaluator() {
    let dir = tempfile::tempdir().unwrap();
    let client = build(dir.path());
    let (model, pack) = inputs(dir.path());
    let out = Command::new(&client).arg(&model).arg(&pack).arg("yellow").arg("2000000").output().unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "client failed:\n{stderr}");
    assert_eq!(stdout.lines().last(), Some("ok"));
    eprintln!("C API {}", stderr.trim());

    let m = ratbrdf_eval::load(&model).unwrap();
    let ev = m.evaluator();
    let num = |s: &str| s.parse::<f64>().unwrap();
    let mut pairs = vec![];
    let (mut checked, mut max_diff) = (0, 0.0f64);
    for line in stdout.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.first() {
            Some(&"pair") => pairs.push(([num(f[2]), num(f[3]), num(f[4])], [num(f[5]), num(f[6]), num(f[7])])),
            Some(&"value") => {
                let (i, ch): (usize, usize) = (f[1].parse().unwrap(), f[2].parse().unwrap());
                let (wi, wo) = pairs[i];
                let (want, want_cos) = (ev.eval(ch, wi, wo), ev.eval_cos(ch, wi, wo));
                let (got, got_cos) = (num(f[3]), num(f[4]));
                max_diff = max_diff.max((got - want).abs()).max((got_cos - want_cos).abs());
                assert_eq!(got.to_bits(), want.to_bits(), "pair {i} channel {ch}: C {got:e}, Rust {want:e}");
                assert_eq!(got_cos.to_bits(), want_cos.to_bits(), "pair {i} channel {ch} (cos)");
                checked += 1;
            }
            _ => {}
        }
    }
    assert_eq!(checked, pairs.len() * m.channels.len());
    assert!(checked >= 1000);
    eprintln!("{checked} values from C equal the Rust evaluator's (max difference {max_diff:e})");

    // The Rust figure beside the C one: the same batch through the evaluator.
    let n = 2_000_000;
    let wi: Vec<[f64; 3]> = (0..n).map(|i| pairs[i % pairs.len()].0).collect();
    let wo: Vec<[f64; 3]> = (0..n).map(|i| pairs[i % pairs.len()].1).collect();
    let mut v = vec![0.0; n];
    let best = (0..3)
        .map(|_| {
            let t = std::time::Instant::now();
            ev.eval_batch(0, &wi, &wo, &mut v);
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!("Rust batch: {n} pairs in {best:.4} s: {:.1} M pairs/s", n as f64 / best / 1e6);
}

#[test]
fn c_client_is_clean_under_valgrind() {
    let dir = tempfile::tempdir().unwrap();
    let client = build(dir.path());
    let (model, pack) = inputs(dir.path());
    let out = Command::new("valgrind")
        .args([
            "--error-exitcode=99",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,indirect,possible",
            "--show-leak-kinds=definite,indirect,possible",
        ])
        .arg(&client)
        .arg(&model)
        .arg(&pack)
        .arg("yellow")
        .arg("0")
        .output()
        .unwrap_or_else(|e| panic!("valgrind could not be run ({e}): install it (CI: apt-get install valgrind)"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let summary: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("ERROR SUMMARY") || l.contains("lost:") || l.contains("in use at exit"))
        .collect();
    eprintln!("{}", summary.join("\n"));
    assert!(out.status.success(), "valgrind found errors or leaks:\n{stderr}");
    assert!(stderr.contains("ERROR SUMMARY: 0 errors"), "{stderr}");
    assert!(!stderr.contains("definitely lost: ") || stderr.contains("definitely lost: 0 bytes"), "{stderr}");
}
