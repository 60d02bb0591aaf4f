//! The page of `ratbrdf view` in a real headless Chromium, driven through
//! chromedriver's WebDriver protocol (plain HTTP/1.1 and JSON on a local
//! port; no driver crate):
//!
//! * the lobe maps are drawn in the first model's own coordinates: each
//!   sampled pixel's direction pair maps back to the pixel's point with the
//!   Rust parametrization, the value drawn there is the evaluator's, it is
//!   paled exactly where the Rust coordinates leave the domain box, and the
//!   measured samples sit at their coordinates;
//! * the values the page computes at fixed direction pairs (ordinary,
//!   retro, mirror, normal incidence, grazing, non-unit, tiny planar parts,
//!   below the surface) against the Rust evaluator, for the bundled model and
//!   for synthetic models of every parametrization and basis;
//! * moving the incidence slider with the keyboard changes the plot, and the
//!   new curve is the evaluator's at the new incidence;
//! * a screenshot of the sphere: each pixel's grey level is the tone-mapped
//!   radiance the Rust evaluator gives for that pixel's directions;
//! * no console message of level SEVERE (errors) on any page.
//!
//! Needs `chromium` and `chromedriver` (Debian: `apt-get install chromium
//! chromium-driver`; `.ci/run` installs them). Without them the test fails
//! and says so, unless `RATBRDF_SKIP_BROWSER=1`. `RATBRDF_CHROMIUM` and
//! `RATBRDF_CHROMEDRIVER` name other binaries. `RATBRDF_WRITE_SCREENSHOT=FILE`
//! also saves a screenshot of the page on the bundled data (the README's),
//! and `RATBRDF_WRITE_DENSE_SCREENSHOT=FILE` one of the page on
//! `../shared/data/retro-3M-jaune-dense.dat` with its dt 0.5 model, fitted
//! by the test (the guide's; skipped when that file is absent).

use base64::Engine as _;
use ratbrdf::eval::{Basis, Model, OutputUnit, Parametrization, Prefactor};
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ratbrdf-view-browser-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The first of `names` found on `PATH` (or the path in `env`).
fn find_binary(env: &str, names: &[&str]) -> Option<PathBuf> {
    if let Ok(p) = std::env::var(env) {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).flat_map(|d| names.iter().map(move |n| d.join(n))).find(|p| p.is_file())
}

// ---- a minimal WebDriver client ----

/// One HTTP/1.1 exchange with chromedriver, on a connection of its own.
fn http(port: u16, method: &str, path: &str, body: Option<&Value>) -> Result<Value, String> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).map_err(|e| e.to_string())?;
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    let body = body.map(|b| b.to_string()).unwrap_or_default();
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json; charset=utf-8\r\n\
         Content-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).map_err(|e| e.to_string())?;
    // chromedriver keeps the connection open: read the header, then the
    // body by its length (or its chunks).
    let mut raw = vec![];
    let mut buf = [0u8; 65536];
    let complete = |raw: &[u8]| -> Option<Vec<u8>> {
        let split = raw.windows(4).position(|w| w == b"\r\n\r\n")?;
        let head = String::from_utf8_lossy(&raw[..split]).to_ascii_lowercase();
        let body = &raw[split + 4..];
        if head.contains("transfer-encoding:") && head.contains("chunked") {
            return dechunk(body);
        }
        let len = head.lines().find_map(|l| l.strip_prefix("content-length:").map(|v| v.trim().parse::<usize>()))?;
        let len = len.ok()?;
        (body.len() >= len).then(|| body[..len].to_vec())
    };
    let payload = loop {
        if let Some(p) = complete(&raw) {
            break p;
        }
        let n = s.read(&mut buf).map_err(|e| e.to_string())?;
        if n == 0 {
            return Err(format!("connection closed mid-answer: {}", String::from_utf8_lossy(&raw)));
        }
        raw.extend_from_slice(&buf[..n]);
    };
    serde_json::from_slice(&payload).map_err(|e| format!("{e}: {}", String::from_utf8_lossy(&payload)))
}

/// A chunked body, once its last chunk has arrived.
fn dechunk(mut b: &[u8]) -> Option<Vec<u8>> {
    let mut out = vec![];
    loop {
        let line = b.windows(2).position(|w| w == b"\r\n")?;
        let n = usize::from_str_radix(String::from_utf8_lossy(&b[..line]).trim(), 16).ok()?;
        if n == 0 {
            return Some(out);
        }
        out.extend_from_slice(b.get(line + 2..line + 2 + n)?);
        b = b.get(line + 2 + n + 2..)?;
    }
}

/// A chromedriver process and one browser session; both end on drop.
struct Browser {
    driver: Child,
    port: u16,
    session: String,
}

impl Browser {
    fn start(chromium: &Path, chromedriver: &Path) -> Browser {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let driver = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", chromedriver.display()));
        let mut b = Browser { driver, port, session: String::new() };
        let t0 = Instant::now();
        while http(port, "GET", "/status", None).map(|v| v["value"]["ready"] != json!(true)).unwrap_or(true) {
            assert!(t0.elapsed() < Duration::from_secs(30), "chromedriver did not become ready on port {port}");
            std::thread::sleep(Duration::from_millis(100));
        }
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium.to_str().unwrap(),
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                         "--force-device-scale-factor=1", "--hide-scrollbars", "--window-size=1280,1300"],
            },
            "goog:loggingPrefs": {"browser": "ALL"},
        }}});
        let v = http(port, "POST", "/session", Some(&caps)).expect("new session");
        b.session = v["value"]["sessionId"].as_str().unwrap_or_else(|| panic!("no session: {v}")).to_string();
        b
    }

    fn call(&self, method: &str, path: &str, body: Option<&Value>) -> Value {
        let v = http(self.port, method, &format!("/session/{}{path}", self.session), body)
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
        if v["value"].get("error").is_some() {
            panic!("{method} {path}: {}", v["value"]);
        }
        v["value"].clone()
    }

    fn open(&self, page: &Path) {
        let url = format!("file://{}", page.canonicalize().unwrap().display());
        self.call("POST", "/url", Some(&json!({ "url": url })));
        let t0 = Instant::now();
        while self.js("return !!(window.ratbrdf && window.ratbrdf.ready)", json!([])) != json!(true) {
            let err = self.js(
                "var e = document.getElementById('error'); return e && !e.hidden ? e.textContent : null",
                json!([]),
            );
            assert!(err.is_null(), "the page reports an error: {err}");
            assert!(t0.elapsed() < Duration::from_secs(30), "the page never became ready");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn js(&self, script: &str, args: Value) -> Value {
        self.call("POST", "/execute/sync", Some(&json!({ "script": script, "args": args })))
    }

    fn element(&self, css: &str) -> String {
        let v = self.call("POST", "/element", Some(&json!({"using": "css selector", "value": css})));
        let id = v["element-6066-11e4-a52e-4f735466cecf"].as_str().or_else(|| v["ELEMENT"].as_str());
        id.unwrap_or_else(|| panic!("no element {css}: {v}")).to_string()
    }

    fn png(&self, path: &str) -> Vec<u8> {
        let b64 = self.call("GET", path, None);
        base64::engine::general_purpose::STANDARD.decode(b64.as_str().unwrap()).unwrap()
    }

    /// Console messages of level SEVERE since the last call.
    fn console_errors(&self) -> Vec<String> {
        let v = self.call("POST", "/se/log", Some(&json!({"type": "browser"})));
        v.as_array()
            .unwrap()
            .iter()
            .filter(|e| e["level"] == "SEVERE")
            .map(|e| e["message"].as_str().unwrap_or("").to_string())
            .collect()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = http(self.port, "DELETE", &format!("/session/{}", self.session), None);
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// Decoded RGBA pixels of a PNG: (width, height, bytes).
fn decode_png(bytes: &[u8]) -> (usize, usize, Vec<u8>) {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    let (w, h) = (info.width as usize, info.height as usize);
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf[..w * h * 4].to_vec(),
        png::ColorType::Rgb => buf[..w * h * 3].chunks(3).flat_map(|c| [c[0], c[1], c[2], 255]).collect(),
        other => panic!("unexpected screenshot colour type {other:?}"),
    };
    (w, h, rgba)
}

// ---- the checks ----

fn tools() -> Option<(PathBuf, PathBuf)> {
    let chromium = find_binary("RATBRDF_CHROMIUM", &["chromium", "chromium-browser", "google-chrome"]);
    let driver = find_binary("RATBRDF_CHROMEDRIVER", &["chromedriver"]);
    match (chromium, driver) {
        (Some(c), Some(d)) => Some((c, d)),
        _ if std::env::var("RATBRDF_SKIP_BROWSER").as_deref() == Ok("1") => {
            eprintln!("RATBRDF_SKIP_BROWSER=1: the browser test of `ratbrdf view` is skipped");
            None
        }
        (c, d) => panic!(
            "the browser test of `ratbrdf view` needs chromium and chromedriver (found chromium: {c:?}, \
             chromedriver: {d:?}). Install them (Debian: apt-get install chromium chromium-driver; .ci/run does) \
             or set RATBRDF_SKIP_BROWSER=1 to skip this test knowingly."
        ),
    }
}

fn view(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_ratbrdf")).args(args).current_dir(root()).output().unwrap();
    assert!(o.status.success(), "ratbrdf {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr));
}

/// `ratbrdf view MODELS --data DATA --retro-half -o OUT`.
fn view_with_data(models: &[&str], data: &str, out: &Path) {
    let mut args = vec!["view"];
    args.extend_from_slice(models);
    args.extend(["--data", data, "--retro-half", "-o", out.to_str().unwrap()]);
    view(&args);
}

/// `ratbrdf fit ARGS -o OUT`, run from the repository's root.
fn fit(args: &[&str], out: &Path) {
    let o = Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
        .arg("fit")
        .args(args)
        .arg("-o")
        .arg(out)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "ratbrdf fit {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr));
}

/// The direction pairs the page and Rust are compared at: a grid of
/// ordinary pairs and the special cases of the parametrization maps.
fn pairs() -> Vec<([f64; 3], [f64; 3])> {
    let dir = |t: f64, p: f64| [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
    let mut out = vec![];
    for tl in [0.0, 0.1, 0.3, 0.5, 0.8, 1.2, 1.5] {
        for pl in [0.0, 0.7, -2.5] {
            for tv in [0.0, 0.2, 0.45, 0.9, 1.4] {
                for pv in [0.0, 0.7, 1.9, -1.0, std::f64::consts::PI] {
                    out.push((dir(tl, pl), dir(tv, pv)));
                }
            }
        }
    }
    let l = dir(0.4, 0.3);
    out.push((l, l)); // retro
    out.push((l, [-l[0], -l[1], l[2]])); // mirror
    out.push(([0.0, 0.0, 1.0], [0.0, 0.0, 1.0])); // both at the normal
    out.push(([1.0, 0.0, 1e-9], [1.0, 0.0, 1e-9])); // grazing retro
    out.push(([1.0, 0.0, 1e-9], [-1.0, 0.0, 1e-9])); // grazing mirror
    out.push(([2.0 * l[0], 2.0 * l[1], 2.0 * l[2]], [0.3, -0.1, 0.5])); // not unit
    out.push(([1e-170, 0.0, 1.0], [0.2, 1e-170, 0.9])); // planar parts whose squares underflow
    out.push(([1e200, 3e199, 5e199], [0.1, 0.2, 0.97])); // huge
    out.push((l, [0.3, 0.1, -0.2])); // view below the surface
    out.push(([0.3, 0.1, 0.0], l)); // light on the surface
    out
}

/// Largest relative difference between the page's `eval` (f_r) and
/// `evalCos` and the Rust evaluator's over [`pairs`], for model `m` of the
/// page; panics above `1e-14` (the mirror is meant to be bit for bit: same
/// operations in the same order; the bound leaves room for the last bit of
/// a browser's `Math.hypot`, which only extreme inputs reach).
fn compare_values(b: &Browser, m: usize, model: &Model, what: &str) -> f64 {
    let pairs = pairs();
    let js_pairs: Vec<Value> = pairs.iter().map(|(l, v)| json!([l, v])).collect();
    let got = b.js(
        "const [m, nch, pairs] = arguments; const out = [];
         for (const [l, v] of pairs) for (let c = 0; c < nch; c++)
           out.push([String(window.ratbrdf.eval(m, c, l, v)), String(window.ratbrdf.evalCos(m, c, l, v))]);
         return out;",
        json!([m, model.channels.len(), js_pairs]),
    );
    let got = got.as_array().unwrap();
    let ev = model.evaluator();
    let (mut worst, mut exact, mut n) = (0.0f64, 0, 0);
    let mut k = 0;
    for (l, v) in &pairs {
        for c in 0..model.channels.len() {
            for (j, want) in [ev.eval(c, *l, *v), ev.eval_cos(c, *l, *v)].into_iter().enumerate() {
                let s = got[k][j].as_str().unwrap();
                let js: f64 = s.parse().unwrap_or_else(|_| panic!("{what}: the page gave {s}"));
                let rel = if js == want { 0.0 } else { (js - want).abs() / want.abs().max(1e-300) };
                assert!(
                    rel <= 1e-14,
                    "{what}, channel {c}, l {l:?}, v {v:?}: page {js:e}, Rust evaluator {want:e} (relative {rel:e})"
                );
                worst = worst.max(rel);
                exact += (js.to_bits() == want.to_bits()) as usize;
                n += 1;
            }
            k += 1;
        }
    }
    eprintln!(
        "{what}: {n} values, {exact} bit for bit equal to the Rust evaluator, largest relative difference {worst:e}"
    );
    worst
}

/// A model of `param` and `basis` with coefficients from a fixed
/// pseudo-random sequence and `Q` kept positive, 3 channels (r, g, b).
fn synthetic(param: Parametrization, basis: Basis, seed: u64) -> Model {
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = move || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let dim = param.dim();
    let indices: Vec<Vec<u32>> =
        (0..12).map(|i| (0..dim).map(|j| if i == 0 { 0 } else { ((i * (j + 2) + j) % 4) as u32 }).collect()).collect();
    let mut base = ratbrdf::eval::load(root().join("data/reference-model.rbrdf")).unwrap();
    base.parametrization = param;
    base.basis = basis;
    base.prefactor = [Prefactor::None, Prefactor::CosV, Prefactor::CosLCosV][seed as usize % 3];
    base.output = if seed % 2 == 0 { OutputUnit::InvSteradian } else { OutputUnit::InvSteradianCosineFactor };
    base.domain.min = (0..dim).map(|j| -0.9 - 0.1 * j as f64).collect();
    base.domain.max = (0..dim).map(|j| 1.1 + 0.2 * j as f64).collect();
    let proto = base.channels[0].clone();
    base.channels = ["r", "g", "b"]
        .iter()
        .map(|name| {
            let mut ch = proto.clone();
            ch.name = name.to_string();
            ch.p.indices = indices.clone();
            ch.p.coeffs = (0..indices.len()).map(|_| next()).collect();
            ch.q.indices = indices[..9].to_vec();
            ch.q.coeffs = (0..9).map(|_| 0.1 * next()).collect();
            ch.q.coeffs[0] = 2.0;
            ch
        })
        .collect();
    base.check().unwrap();
    base
}

#[test]
fn the_page_computes_what_the_evaluator_computes_and_draws_it() {
    let Some((chromium, chromedriver)) = tools() else { return };
    let browser = Browser::start(&chromium, &chromedriver);

    // The console check itself works: an error written by a script shows up.
    let probe = tmp("probe.html");
    std::fs::write(&probe, "<!DOCTYPE html><script>console.error('probe'); window.ratbrdf = {ready: true};</script>")
        .unwrap();
    browser.open(&probe);
    let errs = browser.console_errors();
    assert!(errs.iter().any(|e| e.contains("probe")), "console errors are not seen: {errs:?}");

    // 1. Synthetic models of every parametrization and basis, 3 channels.
    let mut worst: f64 = 0.0;
    let (mut map_pixels, mut worst_map_x, mut worst_map_v) = (0, 0.0f64, 0.0f64);
    for (i, param) in Parametrization::ALL.into_iter().enumerate() {
        for (k, basis) in Basis::ALL.into_iter().enumerate() {
            let model = synthetic(param, basis, (3 * i + k) as u64);
            let file = tmp(&format!("synthetic-{i}-{k}.json"));
            std::fs::write(&file, ratbrdf::eval::format::encode_json(&model).unwrap()).unwrap();
            let page = tmp(&format!("synthetic-{i}-{k}.html"));
            view(&["view", file.to_str().unwrap(), "-o", page.to_str().unwrap()]);
            browser.open(&page);
            let what = format!("{} {}", param.cli_name(), basis.name());
            worst = worst.max(compare_values(&browser, 0, &model, &what));
            for deg in [None, Some(50.0)] {
                if let Some(d) = deg {
                    browser.js("window.ratbrdf.setIncidence(arguments[0])", json!([d]));
                }
                let (n, dx, dv) = check_maps(&browser, &model, &format!("{what}, incidence {deg:?}"), false);
                map_pixels += n;
                worst_map_x = worst_map_x.max(dx);
                worst_map_v = worst_map_v.max(dv);
            }
            let errs = browser.console_errors();
            assert!(errs.is_empty(), "console errors on the page of a {} model: {errs:?}", param.cli_name());
        }
    }

    // 2. The bundled model and data, with a second model of another parametrization.
    let second = tmp("light-view.json");
    fit(&["data/retro-3M-jaune.dat", "--retro-half", "--dt", "1.5", "--param", "light-view"], &second);
    let page = tmp("bundled.html");
    view_with_data(&["data/reference-model.rbrdf", second.to_str().unwrap()], "data/retro-3M-jaune.dat", &page);
    let reference = ratbrdf::eval::load(root().join("data/reference-model.rbrdf")).unwrap();
    let light_view = ratbrdf::eval::load(&second).unwrap();
    browser.open(&page);
    worst = worst.max(compare_values(&browser, 0, &reference, "bundled reference model"));
    worst = worst.max(compare_values(&browser, 1, &light_view, "light-view fit of the bundled file"));
    eprintln!("largest relative difference page - Rust evaluator over every model: {worst:e}");
    // The bundled (back) model's map at the first measured incidence, with the samples on it.
    let (n, dx, dv) = check_maps(&browser, &reference, "bundled reference model and data", true);
    map_pixels += n;
    worst_map_x = worst_map_x.max(dx);
    worst_map_v = worst_map_v.max(dv);
    eprintln!(
        "lobe maps: {map_pixels} pixels over every page in the first model's coordinates, within {worst_map_x:e} of \
         the Rust parametrization, values within {worst_map_v:e} (relative) of the Rust evaluator"
    );

    // 3. The incidence slider, moved with the keyboard, changes the plot.
    let before_inc = browser.js("return window.ratbrdf.incidence()", json!([])).as_f64().unwrap();
    let before_png = browser.js("return document.getElementById('plane').toDataURL()", json!([]));
    let slider = browser.element("#incidence");
    let keys: String = std::iter::repeat_n('\u{E014}', 50).collect(); // ArrowRight: +0.1 degree each
    browser.call("POST", &format!("/element/{slider}/value"), Some(&json!({ "text": keys })));
    let after_inc = browser.js("return window.ratbrdf.incidence()", json!([])).as_f64().unwrap();
    let moved = (after_inc - before_inc).to_degrees();
    assert!((moved - 5.0).abs() < 1e-6, "the slider moved the incidence by {moved} degrees, not 5");
    let after_png = browser.js("return document.getElementById('plane').toDataURL()", json!([]));
    assert_ne!(before_png, after_png, "the plot did not change when the incidence moved");
    let curve = browser.js(
        "const c = window.ratbrdf.planeCurve(); return [c.incidence, c.s, c.values.map(v => v.map(String))];",
        json!([]),
    );
    assert_eq!(curve[0].as_f64().unwrap(), after_inc, "the plot is not at the slider's incidence");
    let (l, s) = (after_inc, curve[1].as_array().unwrap());
    let mut worst_curve: f64 = 0.0;
    for (m, model) in [&reference, &light_view].into_iter().enumerate() {
        let ev = model.evaluator();
        for (i, a) in s.iter().enumerate() {
            let a = a.as_f64().unwrap();
            let (li, vo) = ([l.sin(), 0.0, l.cos()], [a.sin(), 0.0, a.cos()]);
            let want = ev.eval_cos(0, li, vo); // both models were fitted to f_r cos(theta_v)
            let js: f64 = curve[2][m][i].as_str().unwrap().parse().unwrap();
            let rel = if js == want { 0.0 } else { (js - want).abs() / want.abs().max(1e-300) };
            worst_curve = worst_curve.max(rel);
        }
    }
    assert!(worst_curve <= 1e-9, "the plane-of-incidence curve differs from the evaluator by {worst_curve:e}");
    eprintln!("plane of incidence after the slider moved by 5 degrees: curve within {worst_curve:e} of the evaluator");

    // 4. The sphere: every sampled pixel is the tone-mapped radiance of the
    // Rust evaluator at that pixel's directions, with the light moved.
    // The magenta tint of extrapolated directions off, so that each pixel is the radiance alone.
    browser.js("window.ratbrdf.setTint(false)", json!([]));
    for (theta, phi, retro) in [(30, 150, false), (0, 0, true)] {
        browser.js("window.ratbrdf.setLight(arguments[0], arguments[1], arguments[2])", json!([theta, phi, retro]));
        check_sphere(&browser, &reference, &format!("light at {theta} deg, azimuth {phi} deg, retro {retro}"));
    }

    check_tint(&browser, &reference);

    let errs = browser.console_errors();
    assert!(errs.is_empty(), "console errors on the bundled page: {errs:?}");

    if let Ok(out) = std::env::var("RATBRDF_WRITE_SCREENSHOT") {
        // The README's picture: the page on the bundled data, as it opens.
        let one = tmp("readme.html");
        view_with_data(&["data/reference-model.rbrdf"], "data/retro-3M-jaune.dat", &one);
        screenshot(&browser, &one, &out);
    }

    if let Ok(out) = std::env::var("RATBRDF_WRITE_DENSE_SCREENSHOT") {
        // The guide's picture: the page on the paper's yellow dense file
        // with its dt 0.5 model, fitted here (about a minute).
        let dense = root().join("../shared/data/retro-3M-jaune-dense.dat");
        if !dense.is_file() {
            eprintln!("{} is absent: no screenshot of the dense page", dense.display());
            return;
        }
        let model = tmp("dense-dt05.json");
        fit(&["../shared/data/retro-3M-jaune-dense.dat", "--param", "back", "--dt", "0.5", "--retro-half"], &model);
        let page = tmp("dense.html");
        view_with_data(&[model.to_str().unwrap()], "../shared/data/retro-3M-jaune-dense.dat", &page);
        eprintln!("dense page: {} bytes", std::fs::metadata(&page).unwrap().len());
        let fitted = ratbrdf::eval::load(&model).unwrap();
        screenshot(&browser, &page, &out);
        check_maps(&browser, &fitted, "dense file and its dt 0.5 model", true);
        let errs = browser.console_errors();
        assert!(errs.is_empty(), "console errors on the dense page: {errs:?}");
    }
}

/// Saves a screenshot of `page`, as it opens, to `out` (relative to the
/// repository's root unless absolute).
fn screenshot(browser: &Browser, page: &Path, out: &str) {
    browser.open(page);
    let shot = browser.png("/screenshot");
    let out = if Path::new(out).is_absolute() { PathBuf::from(out) } else { root().join(out) };
    std::fs::write(&out, &shot).unwrap();
    eprintln!("screenshot of {} written to {} ({} bytes)", page.display(), out.display(), shot.len());
}

/// Screenshot of the sphere canvas against the evaluator: pixel grey level
/// `255 (L / peak)^(1/2.2)` within 2 levels, `L = f_r(l, v) cos(theta_l)`
/// from Rust at the directions the page says the pixel has, the peak the
/// largest radiance over the image (which the page reports and which must
/// not be below any sampled pixel's); and the brightest sampled pixel is
/// where the evaluator's largest value is.
fn check_sphere(b: &Browser, model: &Model, what: &str) {
    let el = sphere_in_view(b);
    let (w, h, rgba) = decode_png(&b.png(&format!("/element/{el}/screenshot")));
    let (cw, ch) = (256usize, 256usize);
    let (ox, oy) = ((w - cw) / 2, (h - ch) / 2); // the canvas border
    let samples: Vec<(usize, usize)> =
        (0..ch).step_by(7).flat_map(|y| (0..cw).step_by(7).map(move |x| (x, y))).collect();
    let js_px: Vec<Value> = samples.iter().map(|&(x, y)| json!([x, y])).collect();
    let dirs = b.js(
        "return arguments[0].map(([x, y]) => { const d = window.ratbrdf.sphereDirs(x, y);
           return d ? [d.l.map(String), d.v.map(String)] : null; });",
        json!([js_px]),
    );
    let peak: f64 = b.js("return String(window.ratbrdf.spherePeak())", json!([])).as_str().unwrap().parse().unwrap();
    let ev = model.evaluator();
    let vec3 = |v: &Value| -> [f64; 3] { std::array::from_fn(|k| v[k].as_str().unwrap().parse().unwrap()) };
    let (mut checked, mut lit, mut worst_level) = (0, 0, 0i32);
    let (mut best_rust, mut best_at) = (0.0f64, (0, 0));
    for (i, &(x, y)) in samples.iter().enumerate() {
        let px = &rgba[4 * ((y + oy) * w + x + ox)..][..3];
        let radiance = match &dirs[i] {
            Value::Null => 0.0,
            d => {
                let (l, v) = (vec3(&d[0]), vec3(&d[1]));
                ev.eval(0, l, v) * l[2].max(0.0)
            }
        };
        let radiance = if radiance.is_finite() { radiance.max(0.0) } else { 0.0 };
        assert!(radiance <= peak * (1.0 + 1e-12), "{what}: pixel ({x}, {y}) is above the page's peak {peak}");
        let want = (255.0 * (radiance / peak).min(1.0).powf(1.0 / 2.2)).round() as i32;
        for &g in px {
            let diff = (g as i32 - want).abs();
            worst_level = worst_level.max(diff);
            assert!(
                diff <= 2,
                "{what}: pixel ({x}, {y}) has level {g}, the evaluator's radiance {radiance:e} gives {want}"
            );
        }
        if radiance > best_rust {
            best_rust = radiance;
            best_at = (x, y);
        }
        checked += 1;
        lit += (want > 20) as usize;
    }
    assert!(lit > checked / 10, "{what}: only {lit} of {checked} sampled pixels are lit");
    let brightest = samples.iter().map(|&(x, y)| rgba[4 * ((y + oy) * w + x + ox)]).max().unwrap();
    let at = rgba[4 * ((best_at.1 + oy) * w + best_at.0 + ox)];
    assert!(
        at as i32 + 2 >= brightest as i32,
        "{what}: the evaluator's brightest pixel {best_at:?} shows {at}, the screenshot's is {brightest}"
    );
    eprintln!(
        "sphere, {what}: {checked} pixels within {worst_level} grey levels of the evaluator's radiance, brightest at {best_at:?}"
    );
}

/// The sphere canvas, scrolled to the middle of the window so that its
/// screenshot is whole (and clear of the sticky controls).
fn sphere_in_view(b: &Browser) -> String {
    b.js("document.getElementById('sphere').scrollIntoView({block: 'center'})", json!([]));
    b.element("#sphere")
}

/// With the tint on, a sphere pixel is magenta exactly where the Rust
/// parametrization puts its directions outside the model's domain box.
fn check_tint(b: &Browser, model: &Model) {
    b.js("window.ratbrdf.setLight(30, 150, false); window.ratbrdf.setTint(true)", json!([]));
    let el = sphere_in_view(b);
    let (w, h, rgba) = decode_png(&b.png(&format!("/element/{el}/screenshot")));
    let (ox, oy) = ((w - 256) / 2, (h - 256) / 2);
    let samples: Vec<(usize, usize)> =
        (0..256).step_by(5).flat_map(|y| (0..256).step_by(5).map(move |x| (x, y))).collect();
    let js_px: Vec<Value> = samples.iter().map(|&(x, y)| json!([x, y])).collect();
    let dirs = b.js(
        "return arguments[0].map(([x, y]) => { const d = window.ratbrdf.sphereDirs(x, y);
           return d ? [d.l.map(String), d.v.map(String)] : null; });",
        json!([js_px]),
    );
    let vec3 = |v: &Value| -> [f64; 3] { std::array::from_fn(|k| v[k].as_str().unwrap().parse().unwrap()) };
    let (mut inside, mut outside) = (0, 0);
    for (i, &(x, y)) in samples.iter().enumerate() {
        let Some(d) = dirs[i].as_array() else { continue };
        let (l, v) = (vec3(&d[0]), vec3(&d[1]));
        if l[2] <= 0.0 {
            continue;
        }
        let mut c = vec![0.0; model.dim()];
        model.parametrization.from_dirs(&ratbrdf::eval::Dirs { l, v }, &mut c);
        let out = c.iter().enumerate().any(|(j, &cj)| {
            let (lo, hi) = (model.domain.min[j], model.domain.max[j]);
            let slack = 1e-9 * (hi - lo);
            !(cj >= lo - slack && cj <= hi + slack)
        });
        let px = &rgba[4 * ((y + oy) * w + x + ox)..][..3];
        let magenta = px[0] as i32 - px[1] as i32 >= 40 && px[2] as i32 - px[1] as i32 >= 40;
        assert_eq!(magenta, out, "pixel ({x}, {y}) {px:?}: outside the domain box {out}, coordinates {c:?}");
        if out {
            outside += 1;
        } else {
            inside += 1;
        }
    }
    assert!(inside > 50 && outside > 50, "the check saw {inside} pixels inside the box and {outside} outside");
    eprintln!("sphere tint: {outside} sampled pixels outside the domain box tinted, {inside} inside untinted");
    b.js("window.ratbrdf.setTint(false)", json!([]));
}

/// The planar coordinates the lobe maps of a `param` model are drawn in, of
/// the pair `(l, v)` (light at azimuth 0), from the Rust parametrization:
/// the second and third coordinates of the projected maps (native, back,
/// light-view), the half vector `th (cos ph, sin ph)` for Rusinkiewicz
/// (`th` its first coordinate), `(vx, vy)` for Cartesian.
fn map_coords(param: Parametrization, l: [f64; 3], v: [f64; 3]) -> [f64; 2] {
    let mut c = vec![0.0; param.dim()];
    param.from_dirs(&ratbrdf::eval::Dirs { l, v }, &mut c);
    match param {
        Parametrization::Rusinkiewicz => {
            let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
            let ph = h[1].atan2(h[0]);
            [c[0] * ph.cos(), c[0] * ph.sin()]
        }
        Parametrization::Cartesian => [c[3], c[4]],
        _ => [c[1], c[2]],
    }
}

/// The lobe maps are in the first model's coordinates: at sampled pixels
/// the page's direction pair maps back (Rust parametrization) to the
/// pixel's point within 1e-9, its light is at the incidence, and the value
/// drawn there is the Rust evaluator's; the caption names the axes; with
/// `native_data`, every measured sample on the map sits at its own
/// coordinates. Returns (pixels checked, largest coordinate difference,
/// largest relative value difference).
fn check_maps(b: &Browser, model: &Model, what: &str, native_data: bool) -> (usize, f64, f64) {
    let info = b.js("return window.ratbrdf.mapInfo()", json!([]));
    let param = model.parametrization;
    assert_eq!(info["param"], json!(param.cli_name()), "{what}: map info {info}");
    let axes = info["axes"].as_array().unwrap();
    let caption = info["caption"].as_str().unwrap();
    for a in axes {
        assert!(caption.contains(a.as_str().unwrap()), "{what}: the caption {caption:?} does not name the axis {a}");
    }
    let size = info["size"].as_u64().unwrap() as usize;
    let t = b.js("return window.ratbrdf.incidence()", json!([])).as_f64().unwrap();
    let px: Vec<Value> = (0..size).step_by(5).flat_map(|j| (0..size).step_by(5).map(move |i| json!([i, j]))).collect();
    let pts = b.js(
        "return arguments[0].map(([i, j]) => { const p = window.ratbrdf.mapPoint(i, j);
           return [p.x.map(String), p.l && p.l.map(String), p.v && p.v.map(String), p.values, p.paled]; });",
        json!([px]),
    );
    let num = |v: &Value| -> f64 { v.as_str().unwrap().parse().unwrap() };
    let vec3 = |v: &Value| -> [f64; 3] { std::array::from_fn(|k| num(&v[k])) };
    let ev = model.evaluator();
    let cosine = model.output == OutputUnit::InvSteradianCosineFactor;
    let (mut n, mut blank, mut worst_x, mut worst_v, mut exact, mut paled) = (0, 0, 0.0f64, 0.0f64, 0, 0);
    for p in pts.as_array().unwrap() {
        let x = [num(&p[0][0]), num(&p[0][1])];
        if p[1].is_null() {
            blank += 1;
            continue;
        }
        let (l, v) = (vec3(&p[1]), vec3(&p[2]));
        let dl = (l[0] - t.sin()).abs().max(l[1].abs()).max((l[2] - t.cos()).abs());
        assert!(dl <= 1e-15, "{what}: a map pixel's light {l:?} is not at the incidence {t}");
        assert!(v[2] > 0.0, "{what}: the pixel at {x:?} has the view {v:?} below the surface");
        let c = map_coords(param, l, v);
        let dx = (c[0] - x[0]).abs().max((c[1] - x[1]).abs());
        assert!(
            dx <= 1e-9,
            "{what}: the pixel at {x:?} has l {l:?}, v {v:?}, which {} maps to {c:?}",
            param.cli_name()
        );
        worst_x = worst_x.max(dx);
        let want = if cosine { ev.eval_cos(0, l, v) } else { ev.eval(0, l, v) };
        let js = num(&p[3][0]);
        let rel = if js == want { 0.0 } else { (js - want).abs() / want.abs().max(1e-300) };
        assert!(rel <= 1e-14, "{what}: map value at {x:?} is {js:e}, the Rust evaluator's {want:e}");
        worst_v = worst_v.max(rel);
        exact += (js.to_bits() == want.to_bits()) as usize;
        n += 1;
        // Paled exactly where the Rust coordinates leave the domain box
        // (the incidence, for the maps that have it, with slack 1e-6).
        let mut full = vec![0.0; param.dim()];
        param.from_dirs(&ratbrdf::eval::Dirs { l, v }, &mut full);
        let has_tl = matches!(param, Parametrization::Native | Parametrization::Back | Parametrization::LightView);
        let out = full.iter().enumerate().any(|(j, &cj)| {
            let (lo, hi) = (model.domain.min[j], model.domain.max[j]);
            let slack = if has_tl && j == 0 { 1e-6 } else { 1e-9 * (hi - lo) };
            !(cj >= lo - slack && cj <= hi + slack)
        });
        assert_eq!(p[4].as_bool(), Some(out), "{what}: pixel at {x:?}, coordinates {full:?}: paled should be {out}");
        paled += out as usize;
    }
    assert!(n > 100 && blank > 0, "{what}: {n} map pixels with a direction pair, {blank} blank");
    let mut samples = 0;
    if native_data {
        let s = b.js("return window.ratbrdf.mapSamples().map((r) => r.map(String))", json!([]));
        for r in s.as_array().unwrap() {
            let r: Vec<f64> = r.as_array().unwrap().iter().map(num).collect();
            let d = Parametrization::Native.to_dirs(&r[..3]);
            let c = map_coords(param, d.l, d.v);
            let dx = (c[0] - r[3]).abs().max((c[1] - r[4]).abs());
            assert!(
                dx <= 1e-9,
                "{what}: the sample at native {:?} is drawn at {:?}, its coordinates are {c:?}",
                &r[..3],
                &r[3..]
            );
            worst_x = worst_x.max(dx);
            samples += 1;
        }
        assert!(samples > 0, "{what}: no measured sample on the map");
    }
    eprintln!(
        "lobe map, {what}: {n} pixels in {} coordinates ({blank} blank, {paled} paled outside the domain box), \
         {exact} values bit for bit the Rust evaluator's (largest relative difference {worst_v:e}), {samples} \
         measured samples placed; largest coordinate difference {worst_x:e}",
        param.cli_name()
    );
    (n, worst_x, worst_v)
}
