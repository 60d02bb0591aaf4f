//! The report's tables: rows per size, the Pareto front, CSV, Markdown and
//! JSON renderings.

use super::config::{Config, ConfigRun, Report, SizeRow};
use crate::error::{Error, Result};
use crate::fit::{SizeVerdict, ToleranceKind};
use serde::Serialize;

/// One [`SizeRow`] per size of every channel of every run, runs in order,
/// each channel's sizes in the order probed.
pub fn size_rows(runs: &[ConfigRun]) -> Vec<SizeRow> {
    let mut rows = vec![];
    for (r, run) in runs.iter().enumerate() {
        let name = run.config.name();
        for (c, ch) in run.report.channels.iter().enumerate() {
            for (k, sz) in ch.sizes.iter().enumerate() {
                let best = sz.best();
                let cum = run.cumulative_seconds.get(c).and_then(|v| v.get(k)).copied().unwrap_or(f64::NAN);
                rows.push(SizeRow {
                    run: r,
                    config: name.clone(),
                    channel: ch.name.clone(),
                    n: sz.n,
                    np: best.map(|b| b.np),
                    nq: best.map(|b| b.nq),
                    verdict: sz.verdict,
                    linf: best.map(|b| b.linf),
                    l2: best.map(|b| b.l2),
                    qps: sz.splits.iter().map(|s| s.qps).sum(),
                    active_rows: sz.splits.iter().map(|s| s.active_rows).max().unwrap_or(0),
                    seconds: sz.seconds,
                    cumulative_seconds: cum,
                });
            }
        }
    }
    rows
}

/// Indices of the non-dominated points of `points = (time, error)`, both
/// minimised, in increasing index order.
///
/// `q` dominates `p` when `q.0 <= p.0`, `q.1 <= p.1` and at least one of
/// the two is strictly smaller. Points with a NaN coordinate are neither
/// kept nor used to dominate others. Equal points do not dominate each
/// other: all copies of a non-dominated point are kept.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len()).filter(|&i| !points[i].0.is_nan() && !points[i].1.is_nan()).collect();
    idx.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(points[a].1.total_cmp(&points[b].1)));
    let mut keep = vec![];
    // Smallest error among points of strictly smaller time.
    let mut before = f64::INFINITY;
    let mut g = 0;
    while g < idx.len() {
        let t = points[idx[g]].0;
        let mut e = g;
        while e < idx.len() && points[idx[e]].0 == t {
            e += 1;
        }
        // Within the group of equal time, sorted by error: the smallest errors.
        let m = points[idx[g]].1;
        if m < before {
            keep.extend(idx[g..e].iter().copied().filter(|&i| points[i].1 == m));
        }
        before = before.min(m);
        g = e;
    }
    keep.sort_unstable();
    keep
}

/// The best configuration among those with a verified model: fewest
/// coefficients (summed over channels), then smallest L2 (mean over
/// channels), then shortest run; `None` when no configuration has a model.
pub fn best_run(runs: &[ConfigRun]) -> Option<usize> {
    let key = |r: &ConfigRun| {
        let n: usize = r.report.channels.iter().filter_map(|c| c.best.as_ref()).map(|b| b.np + b.nq).sum();
        let ch = r.report.channels.len().max(1) as f64;
        let l2: f64 = r.report.channels.iter().filter_map(|c| c.best.as_ref()).map(|b| b.l2).sum::<f64>() / ch;
        (n, l2, r.report.seconds)
    };
    (0..runs.len()).filter(|&i| runs[i].report.model.is_some()).min_by(|&a, &b| {
        let (ka, kb) = (key(&runs[a]), key(&runs[b]));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(ka.2.total_cmp(&kb.2)).then(a.cmp(&b))
    })
}

fn verdict_name(v: SizeVerdict) -> &'static str {
    match v {
        SizeVerdict::Feasible => "feasible",
        SizeVerdict::Infeasible => "infeasible",
        SizeVerdict::Undecided => "undecided",
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// Up to 4 significant digits, for Markdown tables.
fn sig(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if !x.is_finite() {
        x.to_string()
    } else if (1e-3..1e4).contains(&x.abs()) {
        let d = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.d$}")
    } else {
        format!("{x:.3e}")
    }
}

/// Column names of `sizes.csv`, in order.
pub const SIZES_COLUMNS: [&str; 12] = [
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
    "cumulative_seconds",
];

/// `sizes.csv`: a header ([`SIZES_COLUMNS`]) and one line per row; `np`,
/// `nq`, `linf` and `l2` are empty for a size without a feasible split.
pub fn sizes_csv(rows: &[SizeRow]) -> String {
    let mut s = SIZES_COLUMNS.join(",");
    s.push('\n');
    for r in rows {
        let f = [
            csv_field(&r.config),
            csv_field(&r.channel),
            r.n.to_string(),
            opt(r.np),
            opt(r.nq),
            verdict_name(r.verdict).to_string(),
            opt(r.linf),
            opt(r.l2),
            r.qps.to_string(),
            r.active_rows.to_string(),
            format!("{:.3}", r.seconds),
            format!("{:.3}", r.cumulative_seconds),
        ];
        s.push_str(&f.join(","));
        s.push('\n');
    }
    s
}

/// `sizes.md`: a title line and a Markdown table with the columns of
/// `sizes.csv`, one line per row.
pub fn sizes_markdown(source: &str, rows: &[SizeRow]) -> String {
    let mut s = format!("# Sizes probed: {source}\n\n");
    s += "| configuration | channel | N | np | nq | verdict | Linf | L2 | QPs | active rows | time (s) | cumulative (s) |\n";
    s += "|---|---|--:|--:|--:|---|--:|--:|--:|--:|--:|--:|\n";
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} |\n",
            r.config,
            r.channel,
            r.n,
            opt(r.np),
            opt(r.nq),
            verdict_name(r.verdict),
            r.linf.map(sig).unwrap_or_default(),
            r.l2.map(sig).unwrap_or_default(),
            r.qps,
            r.active_rows,
            r.seconds,
            r.cumulative_seconds
        );
    }
    s
}

pub(crate) fn model_file(c: &Config) -> String {
    format!("model-{}.json", c.name())
}

fn status_name(s: crate::fit::ChannelStatus) -> &'static str {
    use crate::fit::ChannelStatus::*;
    match s {
        Fitted => "fitted",
        NoFit => "no fit",
        Undecided => "undecided",
        TimeLimit => "time limit",
    }
}

/// `summary.md`: per configuration and channel the outcome of the search
/// (status, chosen size and split, its errors, sizes probed, QPs, time,
/// whether a verified model was written), then the best configuration.
pub fn summary_markdown(report: &Report) -> String {
    let mut s = format!("# Summary: {}\n\n", report.source);
    if let Some(r) = report.runs.first() {
        let st = &r.report.settings;
        s += &format!(
            "Tolerance {} {}, retro half only: {}, sizes {} to {}, prefactor {}, time limit per configuration: {}.\n\n",
            match st.tolerance.kind {
                ToleranceKind::Absolute => "absolute",
                ToleranceKind::Relative => "relative",
            },
            st.tolerance.dt,
            if st.selection.retro_half { "yes" } else { "no" },
            st.min_coeffs,
            st.max_coeffs,
            st.prefactor.name(),
            if st.time_limit > 0.0 { format!("{} s", st.time_limit) } else { "none".into() }
        );
    }
    s += "| configuration | channel | status | N | np | nq | Linf | L2 | sizes | QPs | time (s) | model |\n";
    s += "|---|---|---|--:|--:|--:|--:|--:|--:|--:|--:|---|\n";
    for run in &report.runs {
        for ch in &run.report.channels {
            let b = ch.best.as_ref();
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} |\n",
                run.config.name(),
                ch.name,
                status_name(ch.status),
                opt(b.map(|b| b.np + b.nq)),
                opt(b.map(|b| b.np)),
                opt(b.map(|b| b.nq)),
                b.map(|b| sig(b.linf)).unwrap_or_default(),
                b.map(|b| sig(b.l2)).unwrap_or_default(),
                ch.sizes.len(),
                ch.qps,
                run.report.seconds,
                if run.report.model.is_some() { model_file(&run.config) } else { "none".into() }
            );
        }
    }
    s += "\n";
    match report.best {
        Some(b) => {
            s += &format!(
                "Best configuration: **{}** (fewest coefficients, then smallest L2, then shortest run).\n",
                report.runs[b].config.name()
            )
        }
        None => s += "No configuration gave a verified model.\n",
    }
    s
}

/// `pareto.csv`: the rows of the Pareto set (`configuration, channel, n,
/// np, nq, cumulative_seconds, linf, l2`), by increasing time.
pub fn pareto_csv(report: &Report) -> String {
    let mut s = String::from("configuration,channel,n,np,nq,cumulative_seconds,linf,l2\n");
    for &i in &report.pareto {
        let r = &report.rows[i];
        s += &format!(
            "{},{},{},{},{},{:.3},{},{}\n",
            csv_field(&r.config),
            csv_field(&r.channel),
            r.n,
            opt(r.np),
            opt(r.nq),
            r.cumulative_seconds,
            opt(r.linf),
            opt(r.l2)
        );
    }
    s
}

#[derive(Serialize)]
struct RunJson<'a> {
    name: String,
    model_file: Option<String>,
    #[serde(flatten)]
    run: &'a ConfigRun,
}

#[derive(Serialize)]
struct ReportJson<'a> {
    source: &'a str,
    best: Option<String>,
    pareto: Vec<&'a SizeRow>,
    configurations: Vec<RunJson<'a>>,
}

/// `report.json`: the source, the best configuration's name, the Pareto
/// rows, and per configuration its name, model file (if any), cumulative
/// times and complete [`FitReport`](crate::fit::FitReport).
pub fn report_json(report: &Report) -> Result<String> {
    let j = ReportJson {
        source: &report.source,
        best: report.best.map(|b| report.runs[b].config.name()),
        pareto: report.pareto.iter().map(|&i| &report.rows[i]).collect(),
        configurations: report
            .runs
            .iter()
            .map(|r| RunJson {
                name: r.config.name(),
                model_file: r.report.model.as_ref().map(|_| model_file(&r.config)),
                run: r,
            })
            .collect(),
    };
    serde_json::to_string_pretty(&j).map_err(|e| Error::Encode { path: "report.json".into(), msg: e.to_string() })
}
