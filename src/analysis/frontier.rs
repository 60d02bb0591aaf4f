//! The error-size frontier: for each coefficient count `N`, the smallest
//! tolerance at which a verified fit exists (the `dt` bisection of
//! [`SearchMode::MinDt`], so the guaranteed `Linf` at that size) and the L2
//! of that fit, per term family.
//!
//! Each size's bisection starts from the previous size's answer. The
//! function spaces of one family are nested in `N`, so that tolerance stays
//! feasible, the first probe usually fits and the bracket closes in a few
//! halvings; the tolerance then never grows with `N`. (If the engine cannot
//! show it at the larger size, by a time limit or an ill-conditioned fit,
//! the bisection doubles `dt` as usual.) A size with no fit at any probe, or
//! stopped by the time limit, is a row with its status and no figures.

use super::compare::{paper_table1, PaperColumn};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::{
    ChannelStatus, FitSettings, Objective, Progress, Pruning, SearchMode, SparseTerms, TermPair, Tolerance,
};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

/// One `(family, N)` point of the frontier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrontierPoint {
    /// The term family's label (`"total degree"`, `"weights 2,1,1"`, ...).
    pub family: String,
    /// Coefficient count.
    pub n: usize,
    /// How the size's search ended.
    pub status: ChannelStatus,
    /// The smallest feasible tolerance found (the guaranteed max error of
    /// an absolute tolerance), if any.
    pub dt: Option<f64>,
    /// Max error of that fit over the samples.
    pub linf: Option<f64>,
    /// L2 (RMS) error of that fit over the samples.
    pub l2: Option<f64>,
    /// Its split `(np, nq)`.
    pub split: Option<(usize, usize)>,
    /// Wall time of the size's bisection, seconds.
    pub seconds: f64,
    /// False when the time limit ended the bisection: `dt` is then a
    /// feasible tolerance, not the smallest one within the precision.
    #[serde(default = "yes")]
    pub complete: bool,
    /// The most accurate model of this size (`fit --coeffs N --dt none`):
    /// its L2, when asked for ([`frontier`]'s `best_l2`) and found.
    #[serde(default)]
    pub best_l2: Option<f64>,
    /// That model's max error over the samples.
    #[serde(default)]
    pub best_l2_linf: Option<f64>,
    /// That model's split `(np, nq)`.
    #[serde(default)]
    pub best_l2_split: Option<(usize, usize)>,
}

fn yes() -> bool {
    true
}

/// The frontier of one data file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frontier {
    /// The data file.
    pub source: String,
    /// The settings of the fits (mode and terms replaced per point).
    pub settings: FitSettings,
    /// Points, family by family, sizes ascending.
    pub points: Vec<FrontierPoint>,
    /// The paper's Table 1 column of the material, when the file name
    /// names one (`analysis::compare::paper_table1`).
    pub paper: Option<PaperColumn>,
}

/// Runs the frontier of `data` for `sizes` (each at least 2) and each of
/// `families` (total degree if empty), with `base`'s settings otherwise
/// (its `dt` is the first size's starting tolerance; its time limit applies
/// to each size). Single-channel data only: a frontier of several channels
/// would need one table per channel.
///
/// With `base.sparse` set (`--terms sparse`), the families are followed by
/// a row of the sparse term selection (`fit::sparse`, without its drop
/// moves, which follow only a minimal-count search): each size's
/// smallest-tolerance search runs on the family's order and the L1
/// orders chosen at the size's starting tolerance, and keeps the smallest
/// tolerance. That row has no best-L2 point.
///
/// With `best_l2`, each point also has the most accurate model of its size
/// and family without a tolerance (`SearchMode::Fixed(N)`, `dt` infinite,
/// the L2 objective: `docs/method.md` section 5b), the curve of the lowest
/// L2 per size beside that of the guaranteed max error.
///
/// `on_point` sees the frontier so far after every point: a long run can
/// show and save what it has (the command line rewrites its files).
pub fn frontier(
    data: &Dataset,
    base: &FitSettings,
    sizes: &[usize],
    families: &[TermPair],
    best_l2: bool,
    progress: &dyn Progress,
    on_point: &mut dyn FnMut(&Frontier) -> Result<()>,
) -> Result<Frontier> {
    if data.nout != 1 {
        return Err(Error::Settings(format!(
            "{}: the frontier covers one channel; this file has {} (pick one with `convert`)",
            data.source.display(),
            data.nout
        )));
    }
    if sizes.is_empty() || sizes.iter().any(|&n| n < 2) {
        return Err(Error::Settings("frontier sizes must be at least 2 coefficients, and at least one size".into()));
    }
    let default_family = [TermPair::default()];
    let families = if families.is_empty() { &default_family[..] } else { families };
    let names = base.parametrization.coord_names();
    // The families, then the sparse selection's row when `base` asks for it.
    let mut rows: Vec<(String, TermPair, Option<SparseTerms>)> =
        families.iter().map(|t| (t.label(names), t.clone(), None)).collect();
    if let Some(sp) = &base.sparse {
        let sp = SparseTerms { prune: Pruning::Off, ..sp.clone() };
        rows.push((format!("sparse terms (degree {})", sp.degree), TermPair::default(), Some(sp)));
    }
    let source = data.source.display().to_string();
    let paper = paper_table1(&source);
    let mut f = Frontier { source, settings: base.clone(), points: vec![], paper };
    for (label, fam, sparse) in &rows {
        let mut dt = base.tolerance.dt;
        for &n in sizes {
            let mut s = FitSettings {
                mode: SearchMode::MinDt(n),
                terms: fam.clone(),
                term_search: vec![],
                prune: Pruning::Off,
                sparse: sparse.clone(),
                ..base.clone()
            };
            s.tolerance.dt = dt;
            s.max_coeffs = s.max_coeffs.max(n);
            s.min_coeffs = s.min_coeffs.min(n);
            let rep = crate::fit::fit(data, &s, progress)?;
            let ch = &rep.channels[0];
            let best = ch.best.as_ref().filter(|_| rep.model.is_some());
            if best.is_some() {
                dt = ch.dt;
            }
            let mut point = FrontierPoint {
                family: label.clone(),
                n,
                status: if best.is_some() { ChannelStatus::Fitted } else { ch.status },
                dt: best.map(|_| ch.dt),
                linf: best.map(|b| b.linf),
                l2: best.map(|b| b.l2),
                split: best.map(|b| (b.np, b.nq)),
                seconds: ch.seconds,
                complete: !(s.time_limit > 0.0 && ch.seconds >= s.time_limit),
                best_l2: None,
                best_l2_linf: None,
                best_l2_split: None,
            };
            // The sparse selection ranks terms by the band, which a fit
            // without a tolerance does not have.
            if best_l2 && sparse.is_none() {
                let mut s = FitSettings { mode: SearchMode::Fixed(n), max_outliers: None, ..s };
                s.tolerance = Tolerance { dt: f64::INFINITY, dt_max: None, noise: None, ..s.tolerance };
                s.qp.objective = Objective::L2;
                let rep = crate::fit::fit(data, &s, progress)?;
                let ch = &rep.channels[0];
                if let Some(b) = ch.best.as_ref().filter(|_| rep.model.is_some()) {
                    (point.best_l2, point.best_l2_linf, point.best_l2_split) =
                        (Some(b.l2), Some(b.linf), Some((b.np, b.nq)));
                }
                point.seconds += ch.seconds;
            }
            f.points.push(point);
            on_point(&f)?;
        }
    }
    Ok(f)
}

/// The frontier as CSV:
/// `family,n,status,dt,linf,l2,np,nq,seconds,complete,best_l2,best_l2_linf,best_np,best_nq`
/// (empty fields where a size has no fit, or no best-L2 model was asked for).
pub fn frontier_csv(f: &Frontier) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    let split =
        |s: Option<(usize, usize)>| s.map_or((String::new(), String::new()), |(a, b)| (a.to_string(), b.to_string()));
    let mut s =
        String::from("family,n,status,dt,linf,l2,np,nq,seconds,complete,best_l2,best_l2_linf,best_np,best_nq\n");
    for p in &f.points {
        let (np, nq) = split(p.split);
        let (bnp, bnq) = split(p.best_l2_split);
        s += &format!(
            "\"{}\",{},{:?},{},{},{},{np},{nq},{:.2},{},{},{},{bnp},{bnq}\n",
            p.family,
            p.n,
            p.status,
            opt(p.dt),
            opt(p.linf),
            opt(p.l2),
            p.seconds,
            p.complete,
            opt(p.best_l2),
            opt(p.best_l2_linf),
        );
    }
    s
}

/// The frontier as a Markdown table, one row per size and one column pair
/// (guaranteed Linf, L2) per family, and the paper's point below it.
pub fn frontier_markdown(f: &Frontier) -> String {
    let fams = family_labels(f);
    let mut sizes: Vec<usize> = f.points.iter().map(|p| p.n).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let mut s = format!("# Error-size frontier: {}\n\n", f.source);
    s += &format!(
        "Per coefficient count N: the smallest tolerance dt with a verified fit (every sample inside its segment, \
         Q > 0 proven; for an absolute tolerance, the guaranteed max error), found by bisection to a relative \
         precision of {}, and the L2 of that fit over every selected sample. Split: np/nq of that fit. Best L2: \
         the most accurate model of N coefficients without a tolerance (fit --coeffs N --dt none), its L2 and \
         split.\n\n",
        f.settings.dt_precision
    );
    s += "| N |";
    for fam in &fams {
        s += &format!(" {fam}: dt | L2 | split | best L2 |");
    }
    s += "\n|---|";
    for _ in &fams {
        s += "---|---|---|---|";
    }
    s += "\n";
    for n in sizes {
        s += &format!("| {n} |");
        for fam in &fams {
            match f.points.iter().find(|p| p.n == n && p.family == *fam) {
                Some(p) => {
                    match (p.dt, p.l2, p.split) {
                        (Some(dt), Some(l2), Some((np, nq))) => {
                            let mark = if p.complete { "" } else { " (time limit)" };
                            s += &format!(" {dt:.4}{mark} | {l2:.4} | {np}/{nq} |")
                        }
                        _ => s += &format!(" {:?} | | |", p.status),
                    }
                    match (p.best_l2, p.best_l2_split) {
                        (Some(l2), Some((np, nq))) => s += &format!(" {l2:.4} ({np}/{nq}) |"),
                        _ => s += " |",
                    }
                }
                None => s += " | | | |",
            }
        }
        s += "\n";
    }
    if let (Some(p), Some((_, _, l2))) = (&f.paper, paper_point(f)) {
        s += &format!(
            "\nPaper (Belcour et al. 2014, Table 1, {}; fitted on the densified file): N = {}, max error {}, L2 {l2:.3}.\n",
            p.material,
            p.coeffs,
            paper_max_error(p)
        );
    }
    s
}

/// The families' labels in the order of their first point.
fn family_labels(f: &Frontier) -> Vec<&str> {
    let mut fams: Vec<&str> = vec![];
    for p in &f.points {
        if !fams.contains(&p.family.as_str()) {
            fams.push(&p.family);
        }
    }
    fams
}

/// The paper's fit of the material in the frontier's parametrization:
/// `(N, max error, L2)`; light-view has its own L2 column, every other
/// parametrization is compared with the back-vector one.
fn paper_point(f: &Frontier) -> Option<(usize, f64, f64)> {
    let p = f.paper.as_ref()?;
    let l2 = if f.settings.parametrization == ratbrdf_eval::Parametrization::LightView {
        p.rational[1]
    } else {
        p.rational[0]
    };
    Some((p.coeffs, paper_max_error(p), l2))
}

/// The max error of the paper's rational fit of a material (its Table 1
/// caption: 0.5, and 1.0 for the orange tape).
pub fn paper_max_error(p: &PaperColumn) -> f64 {
    if p.material == "orange" {
        1.0
    } else {
        0.5
    }
}

/// `frontier.svg`: per term family, the guaranteed max error (the smallest
/// feasible `dt`, solid), the L2 of that fit (dashed) and, where the
/// frontier has them, the L2 of the most accurate model of each size
/// (dotted, triangles) against the
/// coefficient count, with the paper's Table 1 fit marked (a cross at its
/// max error and a triangle at its L2) when the file names its material.
pub fn plot_frontier(f: &Frontier) -> Result<String> {
    let fams = family_labels(f);
    let paper = paper_point(f).map(|(n, linf, l2)| (n as f64, linf, l2));
    let xs = f.points.iter().map(|p| p.n as f64).chain(paper.map(|p| p.0));
    let ys = f
        .points
        .iter()
        .flat_map(|p| [p.dt, p.l2, p.best_l2])
        .flatten()
        .chain(paper.into_iter().flat_map(|p| [p.1, p.2]));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let y1 = ys.filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    let (x0, x1) = if x0.is_finite() { (x0 - 2.0, x1 + 2.0) } else { (0.0, 1.0) };
    // Room above the data for the legend box.
    let y1 = if y1 > 0.0 { 1.6 * y1 } else { 1.0 };
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (960, 640)).into_drawing_area();
        let drawn = (|| -> std::result::Result<(), Box<dyn std::error::Error + '_>> {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption("Error-size frontier: guaranteed max error (smallest dt) and L2", ("sans-serif", 20))
                .margin(18)
                .x_label_area_size(50)
                .y_label_area_size(80)
                .build_cartesian_2d(x0..x1, 0.0..y1)?;
            chart
                .configure_mesh()
                .x_desc("coefficients N = np + nq")
                .y_desc("error")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .label_style(("sans-serif", 14))
                .draw()?;
            for (k, fam) in fams.iter().enumerate() {
                let color = Palette99::pick(k).to_rgba();
                let pts = |get: fn(&FrontierPoint) -> Option<f64>| -> Vec<(f64, f64)> {
                    f.points
                        .iter()
                        .filter(|p| p.family == *fam)
                        .filter_map(|p| get(p).map(|v| (p.n as f64, v)))
                        .collect()
                };
                let linf = pts(|p| p.dt);
                chart
                    .draw_series(LineSeries::new(linf.clone(), color.stroke_width(2)))?
                    .label(format!("{fam}: guaranteed max error"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                chart.draw_series(linf.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
                let l2 = pts(|p| p.l2);
                chart
                    .draw_series(DashedLineSeries::new(l2.clone(), 6, 4, color.stroke_width(2)))?
                    .label(format!("{fam}: L2"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2)));
                chart.draw_series(l2.into_iter().map(|p| Circle::new(p, 3, color.stroke_width(1))))?;
                let best = pts(|p| p.best_l2);
                if !best.is_empty() {
                    chart
                        .draw_series(DashedLineSeries::new(best.clone(), 2, 3, color.stroke_width(2)))?
                        .label(format!("{fam}: best L2 of N (no tolerance)"))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 3, y)], color.stroke_width(2)));
                    chart.draw_series(best.into_iter().map(|p| TriangleMarker::new(p, 4, color.stroke_width(1))))?;
                }
            }
            if let Some((n, linf, l2)) = paper {
                chart
                    .draw_series(std::iter::once(Cross::new((n, linf), 7, BLACK.stroke_width(2))))?
                    .label("paper Table 1: max error")
                    .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
                chart
                    .draw_series(std::iter::once(TriangleMarker::new((n, l2), 7, BLACK.filled())))?
                    .label("paper Table 1: L2")
                    .legend(|(x, y)| TriangleMarker::new((x + 10, y), 5, BLACK.filled()));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()?;
            root.present()?;
            Ok(())
        })();
        drawn.map_err(|e| Error::Encode { path: "frontier.svg".into(), msg: e.to_string() })?;
    }
    Ok(buf)
}

/// Writes `frontier-<stem>.csv`, `.md`, `.json` and `.svg` into `dir`
/// (created if missing), each atomically; returns the paths written.
pub fn write_frontier(f: &Frontier, dir: &std::path::Path, stem: &str) -> Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let json = serde_json::to_string_pretty(f).map_err(|e| Error::Settings(format!("frontier JSON: {e}")))?;
    let files = [
        (format!("frontier-{stem}.csv"), frontier_csv(f)),
        (format!("frontier-{stem}.md"), frontier_markdown(f)),
        (format!("frontier-{stem}.json"), json),
        (format!("frontier-{stem}.svg"), plot_frontier(f)?),
    ];
    let mut written = vec![];
    for (name, text) in files {
        let p = dir.join(name);
        crate::io::write_bytes_atomic(&p, text.as_bytes())?;
        written.push(p);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::NoProgress;

    /// The bundled sparse yellow file, and settings for its retro half at
    /// dt 1.5.
    fn bundled_at_1_5() -> (Dataset, FitSettings) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat");
        let data = crate::data::read_alta(&path).unwrap();
        let mut s = FitSettings::default();
        s.selection.retro_half = true;
        s.tolerance.dt = 1.5;
        (data, s)
    }

    /// The bundled sparse yellow retro half: every point is a verified fit
    /// whose max error stays within its tolerance, the tolerance does not
    /// grow with N (each bisection starts from the previous answer), and
    /// the tables and the plot have one entry per point.
    #[test]
    fn bundled_frontier_is_verified_and_monotone() {
        let (data, s) = bundled_at_1_5();
        let mut seen = 0;
        let f = frontier(&data, &s, &[8, 12, 16], &[], true, &NoProgress, &mut |f| {
            seen += 1;
            assert_eq!(f.points.len(), seen);
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, 3);
        assert_eq!(f.points.len(), 3);
        let mut prev = f64::INFINITY;
        for p in &f.points {
            assert_eq!(p.status, ChannelStatus::Fitted, "{p:?}");
            let (dt, linf) = (p.dt.unwrap(), p.linf.unwrap());
            assert!(linf <= dt * (1.0 + 1e-9), "{p:?}");
            assert!(dt <= prev, "{p:?} after dt {prev}");
            prev = dt;
            assert_eq!(p.split.map(|(a, b)| a + b), Some(p.n));
            // The most accurate model of the size is at least as accurate
            // as the one with the guaranteed error, and its error not smaller.
            let (best, best_linf) = (p.best_l2.unwrap(), p.best_l2_linf.unwrap());
            assert!(best <= p.l2.unwrap() * (1.0 + 1e-9), "{p:?}");
            assert!(best_linf >= linf * (1.0 - 1e-9) || best < p.l2.unwrap(), "{p:?}");
            assert_eq!(p.best_l2_split.map(|(a, b)| a + b), Some(p.n));
        }
        assert_eq!(frontier_csv(&f).lines().count(), 4);
        let md = frontier_markdown(&f);
        assert!(md.contains("| 12 |") && md.contains("N = 48, max error 0.5, L2 0.092"), "{md}");
        let svg = plot_frontier(&f).unwrap();
        assert!(svg.contains("<svg") && svg.contains("paper Table 1"), "{}", &svg[..200.min(svg.len())]);
        assert!(svg.contains("best L2 of N") && md.contains("best L2"), "the best-L2 curve and column");
        // Several channels are refused with the file's name.
        let mut two = data.clone();
        two.y = data.y.iter().flat_map(|&v| [v, v]).collect();
        two.nout = 2;
        let e = frontier(&two, &s, &[8], &[], false, &NoProgress, &mut |_| Ok(())).unwrap_err().to_string();
        assert!(e.contains("retro-3M-jaune.dat") && e.contains("one channel"), "{e}");
    }

    /// With sparse terms the frontier has a second row per size, verified
    /// like the first, with no best-L2 point; on the bundled file at N = 10
    /// its guaranteed error is below the total-degree prefix's (measured
    /// 1.64 against 2.13, 2026-12-25).
    #[test]
    fn sparse_frontier_row_is_verified_and_lowers_the_error() {
        let (data, mut s) = bundled_at_1_5();
        s.sparse = Some(SparseTerms { prune: Pruning::Off, ..SparseTerms::default() });
        let f = frontier(&data, &s, &[10], &[], true, &NoProgress, &mut |_| Ok(())).unwrap();
        assert_eq!(f.points.len(), 2);
        let (family, sparse) = (&f.points[0], &f.points[1]);
        assert_eq!(family.family, "total degree");
        assert_eq!(sparse.family, "sparse terms (degree 7)");
        assert!(family.best_l2.is_some() && sparse.best_l2.is_none(), "{f:?}");
        let (dt, linf) = (sparse.dt.unwrap(), sparse.linf.unwrap());
        assert!(linf <= dt * (1.0 + 1e-9), "{sparse:?}");
        assert!(dt < 0.9 * family.dt.unwrap(), "sparse {sparse:?}, family {family:?}");
    }
}
