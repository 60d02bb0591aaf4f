//! `ratbrdf moments`: moment analysis of the retroreflective lobe per
//! incidence (paper section 3.D, Figure 6). The maths is in
//! `ratbrdf::analysis::moments` and `docs/analysis.md`.

use clap::ValueEnum;
use ratbrdf::analysis::moments::{moments, write_figure6_svg, MomentReport, MomentSettings, MomentStatus, Threshold};
use ratbrdf::Parametrization;
use std::path::PathBuf;
use std::process::ExitCode;

/// Parametrizations the analysis accepts.
#[derive(Clone, Copy, ValueEnum)]
pub enum MomentParam {
    /// Back vector (tl, tb cos pb, tb sin pb).
    Back,
    /// Light-view (tl, tvl cos a, tvl sin a).
    LightView,
    /// The files' own (tl, tv cos dphi, tv sin dphi).
    Native,
}

impl From<MomentParam> for Parametrization {
    fn from(p: MomentParam) -> Self {
        match p {
            MomentParam::Back => Parametrization::Back,
            MomentParam::LightView => Parametrization::LightView,
            MomentParam::Native => Parametrization::Native,
        }
    }
}

/// Arguments of `ratbrdf moments`.
#[derive(clap::Args)]
pub struct Args {
    /// Data file (ALTA text or binary, CSV, .rbdata, MERL; read by content).
    data: PathBuf,
    /// Input parametrization of an ALTA text file (replaces its #PARAM_IN, or supplies a missing one):
    /// one of ours, an ALTA name, or raw (UNKNOWN) for plain coordinates.
    #[arg(long)]
    input_param: Option<String>,
    /// Parametrization whose planar part (2nd, 3rd coordinates) is analysed.
    #[arg(long, value_enum, default_value = "back")]
    param: MomentParam,
    /// Lobe threshold as a fraction of each incidence's largest value (removes the diffuse part).
    #[arg(long, default_value_t = 0.1, conflicts_with = "threshold_abs")]
    threshold: f64,
    /// Lobe threshold as an absolute value in the data's unit.
    #[arg(long)]
    threshold_abs: Option<f64>,
    /// Cells per axis of the integration grid.
    #[arg(long, default_value_t = MomentSettings::default().grid)]
    grid: usize,
    /// Nearest samples in the inverse-distance interpolation.
    #[arg(long, default_value_t = MomentSettings::default().neighbours)]
    neighbours: usize,
    /// Interpolation radius in sample spacings.
    #[arg(long, default_value_t = MomentSettings::default().radius_factor)]
    radius: f64,
    /// Use both halves (default: only the retro half, tv cos dphi >= 0 in the file's coordinates).
    #[arg(long)]
    both_halves: bool,
    /// Integrate every region above the threshold (default: only the region of the maximum).
    #[arg(long)]
    all_regions: bool,
    /// Output channel.
    #[arg(long, default_value_t = 0)]
    channel: usize,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Write an SVG plot of the anisotropy ratio against incidence, back and light-view (Figure 6).
    #[arg(long)]
    svg: Option<PathBuf>,
}

fn settings(a: &Args, p: Parametrization) -> MomentSettings {
    MomentSettings {
        parametrization: p,
        threshold: match a.threshold_abs {
            Some(v) => Threshold::Absolute(v),
            None => Threshold::Relative(a.threshold),
        },
        grid: a.grid,
        neighbours: a.neighbours,
        radius_factor: a.radius,
        retro_half: !a.both_halves,
        connected: !a.all_regions,
        channel: a.channel,
    }
}

fn print_table(r: &MomentReport) {
    let s = &r.settings;
    let thr = match s.threshold {
        Threshold::Relative(f) => format!("{}% of each incidence's maximum", f * 100.0),
        Threshold::Absolute(v) => format!("{v}"),
    };
    out!("moments of {} in {} (x = {}, y = {})", r.source, s.parametrization.cli_name(), r.coords[0], r.coords[1]);
    out!(
        "{}, threshold {thr}, {}x{} midpoint grid, inverse-distance interpolation (k = {}, radius {} spacings){}",
        if s.retro_half { "retro half" } else { "both halves" },
        s.grid,
        s.grid,
        s.neighbours,
        s.radius_factor,
        if s.connected { ", region of the maximum only" } else { "" }
    );
    out!(
        "{:>6} {:>7} {:>6} {:>8} {:>8} {:>9} {:>9} {:>10} {:>10} {:>11} {:>7} {:>7} {:>7} {:>7} {:>4} status",
        "tl°",
        "samples",
        "lobe",
        "peak",
        "thresh",
        "mx",
        "my",
        "s2x",
        "s2y",
        "cov",
        "kurt_x",
        "kurt_y",
        "r_axis",
        "r_eig",
        "reg"
    );
    for i in &r.incidences {
        let st = match i.status {
            MomentStatus::Ok => "ok",
            MomentStatus::TooFewSamples => "too few samples above the threshold",
            MomentStatus::EmptyLobe => "empty lobe on the grid",
        };
        match &i.moments {
            Some(m) => out!(
                "{:>6.2} {:>7} {:>6} {:>8.3} {:>8.3} {:>9.5} {:>9.5} {:>10.3e} {:>10.3e} {:>11.3e} {:>7.3} {:>7.3} {:>7.4} {:>7.4} {:>4} {st}",
                i.theta_l_deg,
                i.samples,
                i.lobe_samples,
                i.peak,
                i.threshold,
                m.mx,
                m.my,
                m.s2x,
                m.s2y,
                m.cxy,
                m.kurtosis_x,
                m.kurtosis_y,
                m.r_axis,
                m.r_eig,
                i.regions
            ),
            None => out!(
                "{:>6.2} {:>7} {:>6} {:>8.3} {:>8.3} {:>9} {:>9} {:>10} {:>10} {:>11} {:>7} {:>7} {:>7} {:>7} {:>4} {st}",
                i.theta_l_deg, i.samples, i.lobe_samples, i.peak, i.threshold, "-", "-", "-", "-", "-", "-", "-", "-",
                "-", i.regions
            ),
        }
    }
    out!("r_axis = (max - min)/max of the axis variances (the paper's); r_eig: the same with the covariance eigenvalues.");
}

/// Runs `ratbrdf moments`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    if let Some(svg) = &a.svg {
        ratbrdf::io::check_outputs(&[&a.data], &[svg])?;
    }
    let data = super::shared::load_data(&a.data, a.input_param.as_deref())?;
    let main_param: Parametrization = a.param.into();
    let report = moments(&data, &settings(a, main_param))?;
    if let Some(svg) = &a.svg {
        let mut reports = vec![];
        for p in [Parametrization::Back, Parametrization::LightView] {
            if p == main_param {
                reports.push(report.clone());
            } else {
                reports.push(moments(&data, &settings(a, p))?);
            }
        }
        let name = a.data.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        write_figure6_svg(svg, &reports, &format!("anisotropy of the lobe: {name}"))?;
        if !a.json {
            out!("plot written to {}", svg.display());
        }
    }
    if a.json {
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| ratbrdf::Error::Encode { path: PathBuf::from("<stdout>"), msg: e.to_string() })?;
        out!("{text}");
    } else {
        print_table(&report);
    }
    Ok(if report.incidences.iter().any(|i| i.status == MomentStatus::Ok) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
