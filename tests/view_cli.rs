//! `ratbrdf view` without a browser: what the page holds, what bad input
//! gets (the messages of `eval`, exit 2, no page), and the sample cap. The
//! page in a real browser is `tests/view_browser.rs`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn ratbrdf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ratbrdf")).args(args).current_dir(root()).output().expect("run ratbrdf")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ratbrdf-view-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `ratbrdf view data/reference-model.rbrdf --data data/retro-3M-jaune.dat
/// EXTRA -o OUT`, which must succeed: its standard output and the page.
fn view_bundled(extra: &[&str], out: &Path) -> (String, String) {
    let mut args = vec!["view", "data/reference-model.rbrdf", "--data", "data/retro-3M-jaune.dat"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["-o", s(out)]);
    let o = ratbrdf(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    (text(&o.stdout), std::fs::read_to_string(out).unwrap())
}

#[test]
fn page_is_self_contained_and_holds_model_and_data() {
    let out = tmp("page.html");
    let (stdout, html) = view_bundled(&["--retro-half"], &out);
    assert!(stdout.contains(&format!("({} bytes)", html.len())), "{stdout}");
    assert!(stdout.contains("7397 samples in data/retro-3M-jaune.dat, 2644 selected, 2644 on the page"), "{stdout}");
    assert!(stdout.contains("segments: the model's tolerance, absolute 1.5"), "{stdout}");
    // Nothing is fetched: no external script, style, image or font.
    for bad in ["src=\"http", "href=\"http", "src='http", "@import", "url(http", "<link", "fetch(", "XMLHttpRequest"] {
        assert!(!html.contains(bad), "the page references something outside it: {bad}");
    }
    assert!(html.contains("\"format\":\"ratbrdf-model\""));
    // The payload is valid JSON holding every selected sample.
    let start = html.find("id=\"ratbrdf-data\">").unwrap() + "id=\"ratbrdf-data\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    let payload: serde_json::Value = serde_json::from_str(&html[start..end].replace("<\\/", "</")).unwrap();
    assert_eq!(payload["data"]["shown"], 2644);
    assert_eq!(payload["data"]["tl"].as_array().unwrap().len(), 2644);
    assert_eq!(payload["models"][0]["file"]["channels"][0]["p"]["coeffs"].as_array().unwrap().len(), 17);
    let facts = payload["models"][0]["facts"].to_string();
    assert!(facts.contains("Q > 0 on the box: proven"), "{facts}");
    assert!(facts.contains("P >= 0 (f >= 0): proven"), "{facts}");
    assert!(facts.contains("N = 48 (np 17, nq 31)"), "{facts}");
}

#[test]
fn bad_model_and_data_get_the_messages_of_eval_and_no_page() {
    let junk = tmp("junk.json");
    std::fs::write(&junk, "{\"format\": \"ratbrdf-model\", \"version\": 1, \"parametrization\": \"back\"}").unwrap();
    let bad_data = tmp("bad.dat");
    std::fs::write(&bad_data, "#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0.1 0.2 zzz 1.0\n").unwrap();
    let out = tmp("never.html");
    for (model, data) in [(s(&junk), "data/retro-3M-jaune.dat"), ("data/reference-model.rbrdf", s(&bad_data))] {
        let e = ratbrdf(&["eval", model, data]);
        let v = ratbrdf(&["view", model, "--data", data, "-o", s(&out)]);
        assert_eq!(e.status.code(), Some(2), "eval: {}", text(&e.stderr));
        assert_eq!(v.status.code(), Some(2), "view: {}", text(&v.stderr));
        assert_eq!(text(&v.stderr), text(&e.stderr), "view and eval word the refusal differently");
        assert!(!out.exists(), "a page was written for bad input");
    }
    // A missing second model is refused the same way too.
    let v = ratbrdf(&["view", "data/reference-model.rbrdf", "no-such-model.json", "-o", s(&out)]);
    assert_eq!(v.status.code(), Some(2));
    assert!(text(&v.stderr).contains("no-such-model.json"), "{}", text(&v.stderr));
    assert!(!out.exists());
}

#[test]
fn large_data_is_thinned_to_the_stated_cap() {
    let out = tmp("cap.html");
    let (stdout, html) = view_bundled(&["--max-samples", "500"], &out);
    assert!(stdout.contains("7397 selected, 500 on the page"), "{stdout}");
    assert!(stdout.contains("(cap 500): all "), "{stdout}");
    assert!(html.contains("(cap 500)"), "the page does not say it was thinned");
    // The same input gives the same page (deterministic thinning).
    let again = tmp("cap2.html");
    assert_eq!(html, view_bundled(&["--max-samples", "500"], &again).1);
    // The dense file (68,579 samples) stays a page of about a megabyte.
    let dense = root().join("../shared/data/retro-3M-jaune-dense.dat");
    if dense.exists() {
        let o = ratbrdf(&["view", "data/reference-model.rbrdf", "--data", s(&dense), "-o", s(&out)]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let n = std::fs::metadata(&out).unwrap().len();
        assert!(n < 2_000_000, "page of {n} bytes for the dense file");
        assert!(text(&o.stdout).contains("68579 selected, 20000 on the page"), "{}", text(&o.stdout));
    }
}

#[test]
fn three_models_are_refused() {
    let out = tmp("refused.html");
    let o = ratbrdf(&[
        "view",
        "data/reference-model.rbrdf",
        "data/reference-model.json",
        "data/reference-model.json",
        "-o",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "a third model must be a usage error");
    assert!(!out.exists());
}

#[test]
fn report_writes_a_page_beside_its_plots() {
    let dir = tmp("report");
    let o = ratbrdf(&[
        "report",
        "data/retro-3M-jaune.dat",
        "--retro-half",
        "--dt",
        "1.5",
        "--params",
        "back",
        "-o",
        s(&dir),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let html = std::fs::read_to_string(dir.join("view.html")).expect("report wrote no view.html");
    assert!(dir.join("incidence_15.svg").exists());
    assert!(html.contains("model-chebyshev-back.json (chebyshev-back)"), "the page does not name the best model");
    assert!(html.contains("the model's tolerance, absolute 1.5"), "the page lacks the model's segments");
    assert!(html.contains("\"selected\":2644"), "the page does not hold the retro half the model was fitted on");
}
