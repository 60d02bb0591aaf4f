//! The report's SVG plots (`plotters`): error against time and against
//! coefficient count, and the best model along the plane of incidence.

use super::config::{Report, SizeRow};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::select;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use ratbrdf_eval::Parametrization;

/// Half width, in radians, of the band `|tv sin dphi| <= DEFAULT_PLANE_TOL`
/// (file's native coordinates) whose samples count as lying in the plane of
/// incidence in the incidence plots. The bundled data has its nearest
/// off-plane samples at 0.0015 rad.
pub const DEFAULT_PLANE_TOL: f64 = 1e-3;

/// Samples whose `theta_l` differ by less than this (radians) belong to the
/// same incidence.
const INCIDENCE_TOL: f64 = 1e-6;

/// Points along the plane of incidence at which the model curve is evaluated.
const CURVE_POINTS: usize = 600;

/// Distinct incidences `theta_l` (radians, increasing) of a data set in any
/// parametrization; values closer than 1e-6 rad count as one.
pub fn incidences(data: &Dataset) -> Vec<f64> {
    let native = data.to_param(Parametrization::Native);
    let mut v: Vec<f64> = (0..native.len()).map(|i| native.xi(i)[0]).collect();
    v.sort_by(f64::total_cmp);
    let mut groups: Vec<Vec<f64>> = vec![];
    for t in v {
        match groups.last_mut() {
            Some(g) if t - g[g.len() - 1] <= INCIDENCE_TOL => g.push(t),
            _ => groups.push(vec![t]),
        }
    }
    groups.iter().map(|g| g.iter().sum::<f64>() / g.len() as f64).collect()
}

/// File-name label of an incidence: degrees, without decimals when within
/// 0.05 degrees of an integer, else with one.
fn degree_label(tl: f64) -> String {
    let d = tl.to_degrees();
    if (d - d.round()).abs() < 0.05 {
        format!("{:.0}", d.round())
    } else {
        format!("{d:.1}")
    }
}

// ---------------------------------------------------------------------------
// Plots

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Axis range of `vals` with 5% padding; `(0, 1)` when empty, a unit
/// interval around a single value.
fn span(vals: impl IntoIterator<Item = f64>, include_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if include_zero && lo.is_finite() {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let w = if lo == 0.0 { 1.0 } else { 0.5 * lo.abs() };
        return (lo - w, hi + w);
    }
    let pad = 0.05 * (hi - lo);
    (if include_zero && lo == 0.0 { 0.0 } else { lo - pad }, hi + pad)
}

/// Layout of one chart.
struct Axes<'a> {
    /// File name, for error messages.
    name: &'a str,
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x: (f64, f64),
    y: (f64, f64),
    /// Entries of the legend (0: no legend). The y range is extended
    /// upwards so that the legend box, top right, stays clear of the data.
    legend_lines: usize,
    /// Tick labels of x without decimals.
    x_integer: bool,
}

/// Plot height in pixels of the area inside the axes, roughly.
const PLOT_HEIGHT: f64 = 520.0;

/// Draws one chart into an SVG string.
fn svg_chart(a: Axes, draw: impl FnOnce(&mut Chart) -> DrawResult) -> Result<String> {
    let (y0, mut y1) = a.y;
    if a.legend_lines > 0 {
        let f = ((a.legend_lines as f64 * 17.0 + 24.0) / PLOT_HEIGHT).min(0.6);
        y1 = y0 + (y1 - y0) / (1.0 - f);
    }
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (960, 640)).into_drawing_area();
        let res = (|| -> DrawResult {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(a.title, ("sans-serif", 20))
                .margin(18)
                .x_label_area_size(50)
                .y_label_area_size(80)
                .build_cartesian_2d(a.x.0..a.x.1, y0..y1)?;
            let int = |v: &f64| if (v - v.round()).abs() < 1e-6 { format!("{v:.0}") } else { String::new() };
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(a.x_label).y_desc(a.y_label).label_style(("sans-serif", 14));
            if a.x_integer {
                mesh.x_label_formatter(&int);
                let w = a.x.1 - a.x.0;
                if w <= 12.0 {
                    mesh.x_labels(w.floor() as usize + 1);
                }
            }
            mesh.draw()?;
            draw(&mut chart)?;
            if a.legend_lines > 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
            root.present()?;
            Ok(())
        })();
        res.map_err(|e| Error::Encode { path: a.name.into(), msg: e.to_string() })?;
    }
    Ok(buf)
}

/// Curves with at least one feasible size.
fn curves(report: &Report, ser: &[(String, Vec<usize>)]) -> usize {
    ser.iter().filter(|(_, idx)| idx.iter().any(|&i| report.rows[i].l2.is_some())).count()
}

/// The rows of one curve: same run and channel.
fn series(report: &Report) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = vec![];
    let multi = report.runs.iter().any(|r| r.report.channels.len() > 1);
    for (i, r) in report.rows.iter().enumerate() {
        let label = if multi { format!("{} / {}", r.config, r.channel) } else { r.config.clone() };
        match out.iter_mut().find(|(l, _)| *l == label) {
            Some((_, v)) => v.push(i),
            None => out.push((label, vec![i])),
        }
    }
    out
}

/// `error_vs_time.svg`: per configuration (and channel), the smallest L2
/// among the feasible sizes probed so far against cumulative time, as a
/// step curve up to the end of the configuration's last size (filled dots
/// where it improves, rings at every other feasible size); Pareto points
/// circled in black and joined by the black staircase of the front.
pub fn plot_error_vs_time(report: &Report) -> Result<String> {
    let feasible: Vec<&SizeRow> = report.rows.iter().filter(|r| r.l2.is_some()).collect();
    let x = span(report.rows.iter().map(|r| r.cumulative_seconds), true);
    let y = span(feasible.iter().filter_map(|r| r.l2), true);
    let title = if feasible.is_empty() {
        "L2 of the best fit so far against run time (no feasible size)".to_string()
    } else {
        "L2 of the best fit so far against run time".to_string()
    };
    let ser = series(report);
    let lines = if feasible.is_empty() { 0 } else { curves(report, &ser) + 1 };
    let axes = Axes {
        name: "error_vs_time.svg",
        title: &title,
        x_label: "cumulative run time of the configuration (s)",
        y_label: "L2 (RMS error) of the best feasible size so far",
        x,
        y,
        legend_lines: lines,
        x_integer: false,
    };
    svg_chart(axes, |chart| {
        for (k, (label, idx)) in ser.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let mut line: Vec<(f64, f64)> = vec![];
            let mut marks = vec![];
            let mut best = f64::INFINITY;
            let mut all = vec![];
            for &i in idx {
                let r = &report.rows[i];
                if let Some(l2) = r.l2 {
                    all.push((r.cumulative_seconds, l2));
                    if l2 < best {
                        if best.is_finite() {
                            line.push((r.cumulative_seconds, best));
                        }
                        best = l2;
                        line.push((r.cumulative_seconds, l2));
                        marks.push((r.cumulative_seconds, l2));
                    }
                }
            }
            if line.is_empty() {
                continue;
            }
            let end = idx.iter().map(|&i| report.rows[i].cumulative_seconds).fold(f64::NEG_INFINITY, f64::max);
            if end > line[line.len() - 1].0 {
                line.push((end, best));
            }
            chart
                .draw_series(LineSeries::new(line, color.stroke_width(2)))?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(all.into_iter().map(|p| Circle::new(p, 3, color.stroke_width(1))))?;
            chart.draw_series(marks.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
        }
        draw_pareto(chart, report, |r| r.cumulative_seconds, true)
    })
}

/// Pareto points as black rings; with `staircase`, joined by the front.
fn draw_pareto(chart: &mut Chart, report: &Report, x: impl Fn(&SizeRow) -> f64, staircase: bool) -> DrawResult {
    let pts: Vec<(f64, f64)> =
        report.pareto.iter().map(|&i| &report.rows[i]).map(|r| (x(r), r.l2.unwrap_or(f64::NAN))).collect();
    if pts.is_empty() {
        return Ok(());
    }
    if staircase && pts.len() > 1 {
        let mut stairs = vec![pts[0]];
        for w in pts.windows(2) {
            stairs.push((w[1].0, w[0].1));
            stairs.push(w[1]);
        }
        chart.draw_series(LineSeries::new(stairs, BLACK.mix(0.6).stroke_width(1)))?;
    }
    chart
        .draw_series(pts.iter().map(|&p| Circle::new(p, 7, BLACK.stroke_width(2))))?
        .label("Pareto front (time, L2)")
        .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
    Ok(())
}

/// `error_vs_coeffs.svg`: per configuration (and channel), L2 of the best
/// split against `N` over the feasible sizes; Pareto points circled.
pub fn plot_error_vs_coeffs(report: &Report) -> Result<String> {
    let feasible: Vec<&SizeRow> = report.rows.iter().filter(|r| r.l2.is_some()).collect();
    let x = span(feasible.iter().map(|r| r.n as f64), false);
    let y = span(feasible.iter().filter_map(|r| r.l2), true);
    let title = if feasible.is_empty() {
        "L2 against coefficient count (no feasible size)".to_string()
    } else {
        "L2 against coefficient count, feasible sizes".to_string()
    };
    let ser = series(report);
    let lines = if feasible.is_empty() { 0 } else { curves(report, &ser) + 1 };
    let axes = Axes {
        name: "error_vs_coeffs.svg",
        title: &title,
        x_label: "coefficients N = np + nq",
        y_label: "L2 (RMS error) of the best split",
        x,
        y,
        legend_lines: lines,
        x_integer: true,
    };
    svg_chart(axes, |chart| {
        for (k, (label, idx)) in ser.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let mut pts: Vec<(f64, f64)> =
                idx.iter().map(|&i| &report.rows[i]).filter_map(|r| r.l2.map(|l| (r.n as f64, l))).collect();
            if pts.is_empty() {
                continue;
            }
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
        }
        draw_pareto(chart, report, |r| r.n as f64, false)
    })
}

/// Per incidence (see [`incidences`]), the file name `incidence_<deg>.svg`
/// and the plot of the best configuration's model against the data in the
/// plane of incidence: the selected samples (the fit's own selection) with
/// `|tv sin dphi| <= plane_tol` in native coordinates, at their signed view
/// angle `tv cos dphi` (degrees), and the model evaluated at
/// 600 points of `(tl, x, 0)` over the samples' range of `x`,
/// mapped into the model's parametrization and evaluated with the model's
/// [`ratbrdf_eval::Evaluator`]; a grey vertical line marks the retro
/// direction `tv cos dphi = tl`. Empty without a best configuration;
/// incidences the selection removes entirely are skipped.
pub fn plot_incidences(report: &Report, data: &Dataset, plane_tol: f64) -> Result<Vec<(String, String)>> {
    let Some(b) = report.best else { return Ok(vec![]) };
    let run = &report.runs[b];
    let Some(model) = &run.report.model else { return Ok(vec![]) };
    // Plane-of-incidence plots need directions: none for raw coordinates.
    if data.param.is_raw() {
        return Ok(vec![]);
    }
    let settings = &run.report.settings;
    let sel = select(data, settings)?;
    let native = data.to_param(Parametrization::Native);
    let ev = model.evaluator();
    let nout = data.nout.min(model.channels.len());
    let unit = match &data.param_out {
        Some(u) => format!("value ({u})"),
        None => "value".to_string(),
    };
    let mut out = vec![];
    let mut used_names: Vec<String> = vec![];
    let tls = incidences(data);
    let nearest =
        |t: f64| (0..tls.len()).min_by(|&a, &b| (tls[a] - t).abs().total_cmp(&(tls[b] - t).abs())).unwrap_or(0);
    for (k, &tl) in tls.iter().enumerate() {
        let at: Vec<usize> = sel.original.iter().copied().filter(|&i| nearest(native.xi(i)[0]) == k).collect();
        if at.is_empty() {
            continue;
        }
        let plane: Vec<usize> = at.iter().copied().filter(|&i| native.xi(i)[2].abs() <= plane_tol).collect();
        let xs = if plane.is_empty() { &at } else { &plane };
        let (x0, x1) = xs
            .iter()
            .map(|&i| native.xi(i)[1])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let mut coords = vec![0.0; model.dim()];
        let curves: Vec<Vec<(f64, f64)>> = (0..nout)
            .map(|c| {
                (0..CURVE_POINTS)
                    .map(|k| {
                        let x = x0 + (x1 - x0) * k as f64 / (CURVE_POINTS - 1) as f64;
                        Parametrization::Native.convert(model.parametrization, &[tl, x, 0.0], &mut coords);
                        (x.to_degrees(), ev.eval_coords(c, &coords))
                    })
                    .collect()
            })
            .collect();
        let samples: Vec<Vec<(f64, f64)>> =
            (0..nout).map(|c| plane.iter().map(|&i| (native.xi(i)[1].to_degrees(), data.yi(i, c))).collect()).collect();
        let xr = span(curves.iter().flatten().map(|p| p.0), false);
        let yr =
            span(curves.iter().flatten().chain(samples.iter().flatten()).map(|p| p.1).filter(|v| v.is_finite()), true);
        let mut name = format!("incidence_{}.svg", degree_label(tl));
        if used_names.contains(&name) {
            name = format!("incidence_{:.4}.svg", tl.to_degrees());
        }
        used_names.push(name.clone());
        let n_total: usize = model.channels.iter().map(|c| c.coeff_count()).sum();
        let title =
            format!("incidence {:.1}°: {} (N = {n_total}), plane of incidence", tl.to_degrees(), run.config.name());
        let axes = Axes {
            name: &name,
            title: &title,
            x_label: "signed view angle tv cos dphi (degrees; positive: light's side)",
            y_label: &unit,
            x: xr,
            y: yr,
            legend_lines: 1 + 2 * nout,
            x_integer: true,
        };
        let svg = svg_chart(axes, |chart| {
            let retro = tl.to_degrees();
            if retro >= xr.0 && retro <= xr.1 {
                chart
                    .draw_series(LineSeries::new(vec![(retro, yr.0), (retro, yr.1)], RGBColor(110, 110, 110)))?
                    .label("retro direction (tv cos dphi = tl)")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(110, 110, 110)));
            }
            for c in 0..nout {
                let color = PALETTE[c % PALETTE.len()];
                let cname = &model.channels[c].name;
                let suffix = if nout > 1 { format!(" ({cname})") } else { String::new() };
                let pts: Vec<(f64, f64)> = curves[c].iter().copied().filter(|p| p.1.is_finite()).collect();
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                    .label(format!("model{suffix}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                let dark = RGBColor(color.0 / 2, color.1 / 2, color.2 / 2);
                chart
                    .draw_series(samples[c].iter().map(|&p| Cross::new(p, 4, dark.stroke_width(1))))?
                    .label(format!("data, |tv sin dphi| <= {plane_tol}{suffix}"))
                    .legend(move |(x, y)| Cross::new((x + 10, y), 4, dark.stroke_width(1)));
            }
            Ok(())
        })?;
        out.push((name, svg));
    }
    Ok(out)
}
