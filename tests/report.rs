//! `ratbrdf report` and `ratbrdf::report`: one CSV row per size probed with
//! the documented columns, a non-dominated and complete Pareto set, SVG
//! plots, model files, and the exit status.

use proptest::prelude::*;
use ratbrdf::report::{self, pareto_front, Config, FitOptions, SIZES_COLUMNS};
use ratbrdf::{Basis, NoProgress, Parametrization, SizeVerdict};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
}

const HEAD: &str = "#DIM 3 1\n#VS 0\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n#PARAM_OUT INV_STERADIAN\n";

/// Three incidences (0.3, 0.6, 0.9 rad), view angles up to 1.2 rad at eight
/// azimuths including the plane of incidence on both sides; a smooth value
/// with the cosine factor, so that small rational functions fit it.
fn small_data() -> String {
    let mut s = HEAD.to_string();
    for i in 0..3 {
        let tl = 0.3 + 0.3 * i as f64;
        for j in 0..10 {
            let tv = 1.2 * j as f64 / 9.0;
            for k in 0..8 {
                let p = -std::f64::consts::PI + std::f64::consts::PI * k as f64 / 4.0;
                let (x, y) = (tv * p.cos(), tv * p.sin());
                let v = tl.cos() * tv.cos() * (1.0 + 0.5 * (tl * tv).cos() + 0.2 * x);
                s += &format!("{tl} {x} {y} {v}\n");
            }
        }
    }
    s
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `q` dominates `p` (both minimised).
fn dominates(q: (f64, f64), p: (f64, f64)) -> bool {
    q.0 <= p.0 && q.1 <= p.1 && (q.0 < p.0 || q.1 < p.1)
}

/// Soundness and completeness of a Pareto set `front` (indices) of `pts`.
fn check_front(pts: &[(f64, f64)], front: &[usize]) {
    for &i in front {
        for (j, &q) in pts.iter().enumerate() {
            assert!(!dominates(q, pts[i]), "front point {i} {:?} is dominated by {j} {q:?}", pts[i]);
        }
    }
    for (i, &p) in pts.iter().enumerate() {
        if !front.contains(&i) && !p.0.is_nan() && !p.1.is_nan() {
            assert!(
                pts.iter().any(|&q| !q.0.is_nan() && !q.1.is_nan() && dominates(q, p)),
                "point {i} {p:?} is not dominated but left out of the front"
            );
        }
    }
}

#[test]
fn pareto_on_hand_made_points() {
    let pts = [
        (1.0, 5.0),      // 0: fastest
        (2.0, 3.0),      // 1
        (2.0, 4.0),      // 2: dominated by 1 (same time, worse)
        (3.0, 3.0),      // 3: dominated by 1 (slower, same error)
        (4.0, 1.0),      // 4
        (1.0, 5.0),      // 5: a copy of 0: equal points do not dominate each other
        (5.0, 2.0),      // 6: dominated by 4
        (f64::NAN, 0.0), // 7: NaN: never kept
        (6.0, 0.5),      // 8
        (0.5, 9.0),      // 9: fastest of all
    ];
    assert_eq!(pareto_front(&pts), vec![0, 1, 4, 5, 8, 9]);
    check_front(&pts, &pareto_front(&pts));
    assert!(pareto_front(&[]).is_empty());
    assert_eq!(pareto_front(&[(1.0, 1.0)]), vec![0]);
    // A dominated point is excluded, whatever the order.
    assert_eq!(pareto_front(&[(2.0, 2.0), (1.0, 1.0)]), vec![1]);
    assert_eq!(pareto_front(&[(1.0, 2.0), (1.0, 1.0)]), vec![1]);
    assert_eq!(pareto_front(&[(2.0, 1.0), (1.0, 1.0)]), vec![1]);
}

proptest! {
    #[test]
    fn pareto_is_non_dominated_and_complete(
        raw in prop::collection::vec((0u8..12, 0u8..12, any::<bool>()), 0..40)
    ) {
        // Small integer grids force ties in time, in error and in both.
        let pts: Vec<(f64, f64)> =
            raw.iter().map(|&(t, e, nan)| (t as f64, if nan && t % 5 == 0 { f64::NAN } else { e as f64 })).collect();
        let front = pareto_front(&pts);
        prop_assert!(front.windows(2).all(|w| w[0] < w[1]));
        check_front(&pts, &front);
    }
}

#[test]
fn configurations_and_settings() {
    let c = report::configurations(
        &[Basis::Chebyshev, Basis::Legendre, Basis::Chebyshev],
        &[Parametrization::Back, Parametrization::LightView],
        &[false, true],
    );
    let names: Vec<String> = c.iter().map(Config::name).collect();
    assert_eq!(
        names,
        [
            "chebyshev-back",
            "chebyshev-back-separable",
            "chebyshev-light-view",
            "chebyshev-light-view-separable",
            "legendre-back",
            "legendre-back-separable",
            "legendre-light-view",
            "legendre-light-view-separable"
        ]
    );
    let o = FitOptions {
        dt: 0.25,
        relative: true,
        retro_half: true,
        min_coeffs: 3,
        max_coeffs: 7,
        time_limit: 9.0,
        threads: 1,
    };
    let s = c[3].settings(&o.settings());
    assert_eq!(s.tolerance.dt, 0.25);
    assert_eq!(s.tolerance.kind, ratbrdf::ToleranceKind::Relative);
    assert!(s.selection.retro_half && s.separable);
    assert_eq!((s.min_coeffs, s.max_coeffs, s.threads), (3, 7, 1));
    assert_eq!(s.time_limit, 9.0);
    assert_eq!(s.parametrization, Parametrization::LightView);
    assert_eq!(s.basis, Basis::Chebyshev);
    assert_eq!(s.mode, ratbrdf::SearchMode::MinCoeffs);
}

#[test]
fn library_rows_follow_the_sizes_probed() {
    let d = tempfile::tempdir().unwrap();
    let data = ratbrdf::data::read_alta(write(d.path(), "s.dat", &small_data())).unwrap();
    let base = FitOptions { dt: 0.02, max_coeffs: 30, threads: 2, ..FitOptions::default() }.settings();
    let configs = report::configurations(
        &[Basis::Chebyshev],
        &[Parametrization::Back, Parametrization::LightView],
        &[false, true],
    );
    let rep = report::run(&data, &base, &configs, &NoProgress).unwrap();
    assert_eq!(rep.runs.len(), 4);
    let mut k = 0;
    for (r, run) in rep.runs.iter().enumerate() {
        let mut last = 0.0;
        for (c, ch) in run.report.channels.iter().enumerate() {
            assert_eq!(run.cumulative_seconds[c].len(), ch.sizes.len());
            for (s, sz) in ch.sizes.iter().enumerate() {
                let row = &rep.rows[k];
                k += 1;
                assert_eq!((row.run, row.n, row.verdict), (r, sz.n, sz.verdict));
                assert_eq!(row.config, run.config.name());
                assert_eq!(row.qps, sz.splits.iter().map(|s| s.qps).sum::<usize>());
                assert_eq!(row.active_rows, sz.splits.iter().map(|s| s.active_rows).max().unwrap());
                assert_eq!(row.cumulative_seconds, run.cumulative_seconds[c][s]);
                // Wall clock from the start of the fit: at least the sizes' own time.
                assert!(row.cumulative_seconds >= last && row.cumulative_seconds + 1e-9 >= row.seconds);
                last = row.cumulative_seconds;
                match sz.best() {
                    Some(b) => {
                        assert_eq!(row.verdict, SizeVerdict::Feasible);
                        assert_eq!(
                            (row.np, row.nq, row.l2, row.linf),
                            (Some(b.np), Some(b.nq), Some(b.l2), Some(b.linf))
                        );
                    }
                    None => assert!(row.np.is_none() && row.nq.is_none() && row.l2.is_none() && row.linf.is_none()),
                }
            }
        }
    }
    assert_eq!(k, rep.rows.len());
    // The Pareto set over the feasible rows.
    let feasible: Vec<usize> = (0..rep.rows.len()).filter(|&i| rep.rows[i].l2.is_some()).collect();
    assert!(!feasible.is_empty());
    let pts: Vec<(f64, f64)> =
        feasible.iter().map(|&i| (rep.rows[i].cumulative_seconds, rep.rows[i].l2.unwrap())).collect();
    let front: Vec<usize> =
        rep.pareto.iter().map(|i| feasible.iter().position(|f| f == i).expect("Pareto rows are feasible")).collect();
    check_front(&pts, &front);
    assert!(rep.pareto.windows(2).all(|w| rep.rows[w[0]].cumulative_seconds <= rep.rows[w[1]].cumulative_seconds));
    // The best configuration has a model and no other model has fewer coefficients.
    let b = rep.best.expect("a model");
    let count = |r: &report::ConfigRun| r.report.model.as_ref().map(|m| m.channels[0].coeff_count());
    let nb = count(&rep.runs[b]).unwrap();
    assert!(rep.runs.iter().filter_map(count).all(|n| n >= nb));
    // Markdown: one table line per row.
    let md = report::sizes_markdown(&rep.source, &rep.rows);
    assert_eq!(md.lines().filter(|l| l.starts_with("| ")).count(), rep.rows.len() + 1);
}

/// The file's rows split into fields; a quoted field (which may hold
/// commas, as a family's weights do) keeps its quotes.
fn csv(path: &Path) -> Vec<Vec<String>> {
    let split = |l: &str| {
        let (mut fields, mut cur, mut quoted) = (vec![], String::new(), false);
        for ch in l.chars() {
            match ch {
                '"' => {
                    quoted = !quoted;
                    cur.push(ch);
                }
                ',' if !quoted => fields.push(std::mem::take(&mut cur)),
                _ => cur.push(ch),
            }
        }
        fields.push(cur);
        fields
    };
    std::fs::read_to_string(path).unwrap().lines().map(split).collect()
}

#[test]
fn cli_writes_tables_plots_and_models() {
    let d = tempfile::tempdir().unwrap();
    let data = write(d.path(), "s.dat", &small_data());
    let out_dir = d.path().join("rep");
    let out = bin()
        .arg("report")
        .arg(&data)
        .args(["--dt", "0.02", "--max-coeffs", "30", "--bases", "chebyshev,legendre", "--params", "back"])
        .args(["--separable", "both", "--threads", "2", "-q", "-o"])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap()).unwrap();
    let confs = json["configurations"].as_array().unwrap();
    let names: Vec<&str> = confs.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["chebyshev-back", "chebyshev-back-separable", "legendre-back", "legendre-back-separable"]);

    // sizes.csv: the columns, then one row per size of every configuration, in the order probed.
    let rows = csv(&out_dir.join("sizes.csv"));
    assert_eq!(rows[0], SIZES_COLUMNS);
    assert_eq!(
        rows[0],
        [
            "configuration",
            "channel",
            "n",
            "np",
            "nq",
            "verdict",
            "linf",
            "l2",
            "qps",
            "active_rows",
            "seconds",
            "cumulative_seconds"
        ]
    );
    let mut expect = vec![];
    for c in confs {
        for ch in c["report"]["channels"].as_array().unwrap() {
            for sz in ch["sizes"].as_array().unwrap() {
                expect.push((c["name"].as_str().unwrap().to_string(), sz["n"].as_u64().unwrap().to_string(), sz));
            }
        }
    }
    assert!(expect.len() >= 4);
    assert_eq!(rows.len() - 1, expect.len(), "one row per size probed");
    let mut feasible_rows = 0;
    for (row, (name, n, sz)) in rows[1..].iter().zip(&expect) {
        assert_eq!(row.len(), SIZES_COLUMNS.len());
        assert_eq!((&row[0], &row[2]), (name, n));
        assert_eq!(row[5], sz["verdict"].as_str().unwrap());
        let qps: u64 = sz["splits"].as_array().unwrap().iter().map(|s| s["qps"].as_u64().unwrap()).sum();
        assert_eq!(row[8], qps.to_string());
        if row[5] == "feasible" {
            feasible_rows += 1;
            let np: usize = row[3].parse().unwrap();
            let nq: usize = row[4].parse().unwrap();
            assert_eq!(np + nq, row[2].parse::<usize>().unwrap());
            let l2: f64 = row[7].parse().unwrap();
            let linf: f64 = row[6].parse().unwrap();
            assert!(l2 > 0.0 && l2 <= linf && linf <= 0.02 + 1e-9, "{row:?}");
        } else {
            assert!(row[3].is_empty() && row[4].is_empty() && row[6].is_empty() && row[7].is_empty(), "{row:?}");
        }
        let (t, cum): (f64, f64) = (row[10].parse().unwrap(), row[11].parse().unwrap());
        assert!(t >= 0.0 && cum + 0.0015 >= t);
    }
    assert!(feasible_rows > 0);

    // Markdown table: title, header, rule, one line per row.
    let md = std::fs::read_to_string(out_dir.join("sizes.md")).unwrap();
    assert_eq!(md.lines().filter(|l| l.starts_with('|')).count(), expect.len() + 2);

    // Pareto set (full precision from report.json): non-dominated and complete over the feasible sizes.
    let mut pts = vec![];
    for c in confs {
        for (ci, ch) in c["report"]["channels"].as_array().unwrap().iter().enumerate() {
            for (si, sz) in ch["sizes"].as_array().unwrap().iter().enumerate() {
                if sz["verdict"] == "feasible" {
                    let t = c["cumulative_seconds"][ci][si].as_f64().unwrap();
                    let best = sz["splits"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .filter(|s| s["status"] == "feasible")
                        .map(|s| s["l2"].as_f64().unwrap())
                        .fold(f64::INFINITY, f64::min);
                    pts.push((t, best));
                }
            }
        }
    }
    let pareto = json["pareto"].as_array().unwrap();
    assert!(!pareto.is_empty());
    let front: Vec<usize> = pareto
        .iter()
        .map(|p| {
            let q = (p["cumulative_seconds"].as_f64().unwrap(), p["l2"].as_f64().unwrap());
            pts.iter().position(|&x| x == q).expect("a Pareto point is a feasible size")
        })
        .collect();
    check_front(&pts, &front);
    let pcsv = csv(&out_dir.join("pareto.csv"));
    assert_eq!(pcsv[0], ["configuration", "channel", "n", "np", "nq", "cumulative_seconds", "linf", "l2"]);
    assert_eq!(pcsv.len() - 1, pareto.len());

    // Plots.
    let svgs =
        ["error_vs_time.svg", "error_vs_coeffs.svg", "incidence_17.2.svg", "incidence_34.4.svg", "incidence_51.6.svg"];
    for f in svgs {
        let text = std::fs::read_to_string(out_dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(text.starts_with("<svg"), "{f}");
        assert!(text.trim_end().ends_with("</svg>"), "{f}");
    }
    let listed: Vec<String> =
        std::fs::read_dir(&out_dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(listed.iter().filter(|f| f.starts_with("incidence_")).count(), 3, "{listed:?}");
    assert!(!listed.iter().any(|f| f.ends_with(".tmp")), "{listed:?}");
    // Incidence plots show the best configuration's model.
    let best = json["best"].as_str().unwrap();
    assert!(std::fs::read_to_string(out_dir.join("incidence_34.4.svg")).unwrap().contains(best));

    // A model file for every configuration that has one, and only for those.
    for c in confs {
        let name = c["name"].as_str().unwrap();
        let path = out_dir.join(format!("model-{name}.json"));
        match c["model_file"].as_str() {
            Some(f) => {
                assert_eq!(f, format!("model-{name}.json"));
                let m = ratbrdf::output::models::load(&path).unwrap();
                assert_eq!(m.parametrization, Parametrization::Back);
            }
            None => assert!(!path.exists()),
        }
    }
    assert!(confs.iter().any(|c| c["model_file"].is_string()));
}

#[test]
fn cli_without_a_model_exits_1_and_still_reports() {
    let d = tempfile::tempdir().unwrap();
    // Conflicting duplicates: no function passes through both segments.
    let data = write(d.path(), "c.dat", &format!("{HEAD}0.5 0.1 0 1\n0.5 0.1 0 3\n0.7 0.2 0 1\n"));
    let out_dir = d.path().join("rep");
    let out = bin().arg("report").arg(&data).args(["--max-coeffs", "6", "-q", "-o"]).arg(&out_dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = csv(&out_dir.join("sizes.csv"));
    assert!(rows.len() > 2);
    assert!(rows[1..].iter().all(|r| r[5] != "feasible" && r[7].is_empty()));
    assert_eq!(csv(&out_dir.join("pareto.csv")).len(), 1);
    for f in ["error_vs_time.svg", "error_vs_coeffs.svg"] {
        assert!(std::fs::read_to_string(out_dir.join(f)).unwrap().starts_with("<svg"));
    }
    let listed: Vec<String> =
        std::fs::read_dir(&out_dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(!listed.iter().any(|f| f.starts_with("model-") || f.starts_with("incidence_")), "{listed:?}");
    // Bad settings are errors before any fit, with exit status 2.
    let out = bin().arg("report").arg(&data).args(["--dt", "0", "-q", "-o"]).arg(&out_dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tolerance dt must be > 0"));
}

/// `report --frontier`: one CSV row per (family, size), the Markdown table
/// and the SVG plot, every fitted row's max error within its tolerance,
/// the tolerance not growing with the size and the size's best L2 no worse
/// than that fit's; a bad size list is a usage
/// error that writes nothing.
#[test]
fn cli_frontier_writes_its_tables_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let data = write(dir.path(), "small.dat", &small_data());
    let out = dir.path().join("fr");
    let st = bin()
        .args(["report", data.to_str().unwrap(), "--params", "back", "--dt", "0.05", "-q", "-o"])
        .arg(&out)
        .args(["--frontier", "4:12:4", "--frontier-weights", "2,1,1", "--frontier-q-weights", "2,1,1"])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let rows = csv(&out.join("frontier-chebyshev-back.csv"));
    assert_eq!(
        rows[0].join(","),
        "family,n,status,dt,linf,l2,np,nq,seconds,complete,best_l2,best_l2_linf,best_np,best_nq"
    );
    assert_eq!(rows.len(), 1 + 3 * 3, "{rows:?}");
    for fam in ["\"total degree\"", "\"weights 2,1,1\"", "\"P: total degree; Q: weights 2,1,1\""] {
        assert_eq!(rows.iter().filter(|r| r[0] == fam).count(), 3, "{fam}: {rows:?}");
        let mut prev = f64::INFINITY;
        for r in rows.iter().filter(|r| r[0] == fam) {
            if r[2] == "Fitted" {
                let (dt, linf): (f64, f64) = (r[3].parse().unwrap(), r[4].parse().unwrap());
                assert!(linf <= dt * (1.0 + 1e-6), "{r:?}");
                assert!(dt <= prev, "{r:?}");
                prev = dt;
                // The most accurate model of the size: no worse an L2.
                let (l2, best): (f64, f64) = (r[5].parse().unwrap(), r[10].parse().unwrap());
                assert!(best <= l2 * (1.0 + 1e-9), "{r:?}");
            }
        }
    }
    assert!(rows.iter().any(|r| r[2] == "Fitted"), "{rows:?}");
    let md = std::fs::read_to_string(out.join("frontier-chebyshev-back.md")).unwrap();
    assert!(md.contains("| 8 |") && md.contains("weights 2,1,1: dt"), "{md}");
    let svg = std::fs::read_to_string(out.join("frontier-chebyshev-back.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..80.min(svg.len())]);
    let bad = dir.path().join("bad");
    let st = bin()
        .args(["report", data.to_str().unwrap(), "-q", "-o"])
        .arg(&bad)
        .args(["--frontier", "1:5"])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("2 <= FROM"), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(!bad.exists());
}
