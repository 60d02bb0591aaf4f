//! `ratbrdf report`: the coefficient-count search over several
//! configurations (bases, parametrizations, separable or not), written as
//! tables and SVG plots into a directory (see `docs/report.md`).

use super::values::{BasisArg, ParamArg};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use ratbrdf::report::{self, Config, ConfigRun, FitOptions, ReportProgress};
use ratbrdf::ProgressEvent;
use ratbrdf::{Basis, FitSettings, Parametrization};
use std::path::PathBuf;
use std::process::ExitCode;

/// `--separable`: which variants to fit.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SeparableArg {
    /// Only with cross terms.
    No,
    /// Only without cross terms.
    Yes,
    /// Both.
    Both,
}

/// Arguments of `ratbrdf report`.
#[derive(clap::Args)]
pub struct Args {
    /// Data file (ALTA text or binary, CSV, .rbdata, MERL; read by content).
    data: PathBuf,
    /// Input parametrization of an ALTA text file (replaces its #PARAM_IN, or supplies a missing one):
    /// one of ours, an ALTA name, or raw (UNKNOWN) for plain coordinates.
    #[arg(long)]
    input_param: Option<String>,
    /// Output directory (created if missing; existing report files are replaced).
    #[arg(short, long)]
    output: PathBuf,
    /// Polynomial bases to compare (comma separated).
    #[arg(long, value_enum, value_delimiter = ',', default_values = ["chebyshev"])]
    bases: Vec<BasisArg>,
    /// Fitting parametrizations to compare (comma separated).
    #[arg(long, value_enum, value_delimiter = ',', default_values = ["back", "light-view"])]
    params: Vec<ParamArg>,
    /// Fit with cross terms (no), without (yes), or both.
    #[arg(long, value_enum, default_value = "no")]
    separable: SeparableArg,
    /// Tolerance: half width (absolute) or fraction (relative).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    dt: f64,
    /// Relative tolerance instead of absolute.
    #[arg(long)]
    relative: bool,
    /// Keep only the retroreflection half (tv cos dphi >= 0 in the file's coordinates).
    #[arg(long)]
    retro_half: bool,
    /// Smallest coefficient count tried.
    #[arg(long, default_value_t = 2)]
    min_coeffs: usize,
    /// Largest coefficient count tried.
    #[arg(long, default_value_t = 100)]
    max_coeffs: usize,
    /// Time limit of each configuration's search, seconds (0 = none).
    #[arg(long, default_value_t = 0.0)]
    time_limit: f64,
    /// Worker threads (0 = all cores); the results do not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Incidence plots: samples with |tv sin dphi| up to this (radians) count as in the plane.
    #[arg(long, default_value_t = report::DEFAULT_PLANE_TOL)]
    plane_tol: f64,
    /// Instead of the minimal-count searches: the error-size frontier of
    /// each configuration, sizes FROM to TO in steps of STEP: per size the
    /// smallest tolerance with a verified fit (bisection, from --dt) and its
    /// L2, written as frontier-<config>.csv, .md, .json and .svg.
    #[arg(long, value_name = "FROM:TO:STEP", value_parser = parse_sizes)]
    frontier: Option<Sizes>,
    /// With --frontier: also a term family with these degree weights per
    /// coordinate (comma separated; repeat the option for several); total
    /// degree always comes first.
    #[arg(long, value_name = "W0,W1,W2", requires = "frontier", value_parser = parse_weights)]
    frontier_weights: Vec<Weights>,
    /// With --frontier: also a term family with the numerator in total
    /// degree and the denominator with these degree weights (the kind of
    /// family `fit --terms auto` picks for the yellow dense file: Q weights
    /// 2,1,1); repeat the option for several.
    #[arg(long, value_name = "W0,W1,W2", requires = "frontier", value_parser = parse_weights)]
    frontier_q_weights: Vec<Weights>,
    /// With --frontier: also a row of sparse term selection (fit --terms
    /// sparse, without its drop moves): each size's smallest tolerance over
    /// the family's order and the L1 orders (docs/method.md, section 7b).
    #[arg(long, requires = "frontier")]
    frontier_sparse: bool,
    /// With --frontier: relative precision of each size's dt bisection.
    #[arg(long, default_value_t = 0.01, requires = "frontier")]
    frontier_precision: f64,
    /// With --frontier: skip the most accurate model of each size (fit --coeffs N --dt none), the best-L2 curve.
    #[arg(long, requires = "frontier")]
    frontier_no_best_l2: bool,
    /// No progress bar and no per-configuration lines.
    #[arg(short, long)]
    quiet: bool,
}

/// The sizes of `--frontier`.
#[derive(Clone, Debug)]
struct Sizes(Vec<usize>);

/// The weights of one `--frontier-weights`.
#[derive(Clone, Debug)]
struct Weights(Vec<f64>);

/// `FROM:TO:STEP` (or `FROM:TO`, step 1) as the list of sizes.
fn parse_sizes(v: &str) -> Result<Sizes, String> {
    let parts: Vec<&str> = v.split(':').collect();
    let num = |t: &str| t.trim().parse::<usize>().map_err(|_| format!("'{t}' is not a whole number"));
    let (from, to, step) = match parts.as_slice() {
        [a, b] => (num(a)?, num(b)?, 1),
        [a, b, c] => (num(a)?, num(b)?, num(c)?),
        _ => return Err(format!("'{v}': expected FROM:TO:STEP, e.g. 16:100:4")),
    };
    if from < 2 || to < from || step == 0 || to > 1000 {
        return Err(format!("'{v}': need 2 <= FROM <= TO <= 1000 and STEP >= 1"));
    }
    Ok(Sizes((from..=to).step_by(step).collect()))
}

/// `W0,W1,...` as a list of weights.
fn parse_weights(v: &str) -> Result<Weights, String> {
    v.split(',')
        .map(|t| t.trim().parse::<f64>().map_err(|_| format!("'{t}' is not a number")))
        .collect::<Result<_, _>>()
        .map(Weights)
}

/// Fit progress of a frontier, on the bar.
struct FrontierBar<'a>(&'a Bar);

impl ratbrdf::Progress for FrontierBar<'_> {
    fn event(&self, e: ProgressEvent) {
        self.0.fit_event(e);
    }
}

/// Progress bar plus one line per configuration.
struct Bar {
    bar: ProgressBar,
    quiet: bool,
}

impl Bar {
    /// A line on stderr, above the bar (also when the bar is hidden).
    fn say(&self, line: impl AsRef<str>) {
        self.bar.suspend(|| note!("{}", line.as_ref()));
    }
}

impl ReportProgress for Bar {
    fn config_started(&self, index: usize, count: usize, config: &Config) {
        if !self.quiet {
            self.say(format!("[{}/{count}] {}", index + 1, config.name()));
        }
    }

    fn fit_event(&self, e: ProgressEvent) {
        match e {
            ProgressEvent::SizeStarted { channel, n, dt, splits } => {
                self.bar.set_length(splits as u64);
                self.bar.set_position(0);
                self.bar.set_message(format!("channel {channel}: N = {n}, dt = {dt:.4}"));
            }
            ProgressEvent::SplitDone => self.bar.inc(1),
            ProgressEvent::SizeDone { n, verdict } => {
                if !self.quiet {
                    self.say(format!("    N = {n:3}: {verdict:?}"));
                }
            }
            // Comparison events; a report runs fits only.
            ProgressEvent::ParametricDone { .. } | ProgressEvent::RationalStarted { .. } => {}
        }
    }

    fn config_done(&self, _: usize, run: &ConfigRun) {
        if self.quiet {
            return;
        }
        for c in &run.report.channels {
            let line = match &c.best {
                Some(b) => format!(
                    "  channel {}: {:?}, N = {} (np {}, nq {}), Linf {:.4}, L2 {:.4}, {} sizes, {:.1} s",
                    c.name,
                    c.status,
                    b.np + b.nq,
                    b.np,
                    b.nq,
                    b.linf,
                    b.l2,
                    c.sizes.len(),
                    c.seconds
                ),
                None => format!("  channel {}: {:?}, {} sizes, {:.1} s", c.name, c.status, c.sizes.len(), c.seconds),
            };
            self.say(line);
        }
        if run.report.model.is_none() {
            self.say("  no verified model");
        }
    }
}

/// Runs `ratbrdf report`.
pub fn run(a: &Args) -> Result<ExitCode, ratbrdf::Error> {
    if !(a.plane_tol.is_finite() && a.plane_tol >= 0.0) {
        return Err(ratbrdf::Error::Settings(format!("--plane-tol must be >= 0, got {}", a.plane_tol)));
    }
    let data = super::shared::load_data(&a.data, a.input_param.as_deref())?;
    let base = FitOptions {
        dt: a.dt,
        relative: a.relative,
        retro_half: a.retro_half,
        min_coeffs: a.min_coeffs,
        max_coeffs: a.max_coeffs,
        time_limit: a.time_limit,
        threads: a.threads,
    }
    .settings();
    let bases: Vec<Basis> = a.bases.iter().map(|&b| b.into()).collect();
    let mut base = base;
    let params: Vec<Parametrization> = if data.param.is_raw() {
        // Raw coordinates are fitted only as themselves, without a prefactor.
        base.prefactor = ratbrdf::Prefactor::None;
        vec![data.param]
    } else {
        a.params.iter().map(|&p| p.into()).collect()
    };
    let separable: &[bool] = match a.separable {
        SeparableArg::No => &[false],
        SeparableArg::Yes => &[true],
        SeparableArg::Both => &[false, true],
    };
    if a.frontier.is_some() {
        base.dt_precision = a.frontier_precision;
    }
    let configs = report::configurations(&bases, &params, separable);
    for c in &configs {
        c.settings(&base).validate()?;
    }
    std::fs::create_dir_all(&a.output).map_err(|e| ratbrdf::Error::Io { path: a.output.clone(), source: e })?;
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(0) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} splits  {msg}")
            .expect("static template"),
    );
    let progress = Bar { bar: bar.clone(), quiet: a.quiet };
    if let Some(Sizes(sizes)) = &a.frontier {
        let mut families = vec![ratbrdf::TermPair::default()];
        let family = |w: &Weights| ratbrdf::TermFamily { weights: w.0.clone(), even: vec![] };
        let shared = a.frontier_weights.iter().map(|w| ratbrdf::TermPair::shared(family(w)));
        let q_only = a
            .frontier_q_weights
            .iter()
            .map(|w| ratbrdf::TermPair { p: ratbrdf::TermFamily::default(), q: Some(family(w)) });
        for f in shared.chain(q_only) {
            // One row per family: a repeat (or all weights 1) is the same family.
            if !families.iter().any(|g| g.label(&[]) == f.label(&[])) {
                families.push(f);
            }
        }
        let mut written = vec![];
        for (i, c) in configs.iter().enumerate() {
            progress.config_started(i, configs.len(), c);
            let settings = FitSettings { term_search: vec![], ..c.settings(&base) };
            for f in &families {
                FitSettings { terms: f.clone(), ..settings.clone() }.validate()?;
            }
            let sparse = ratbrdf::SparseTerms { prune: ratbrdf::Pruning::Off, ..ratbrdf::SparseTerms::default() };
            let settings = FitSettings { sparse: a.frontier_sparse.then_some(sparse), ..settings };
            let mut files = vec![];
            let mut save = |fr: &ratbrdf::analysis::frontier::Frontier| {
                if let (Some(p), false) = (fr.points.last(), a.quiet) {
                    progress.say(match (p.dt, p.l2, p.split) {
                        (Some(dt), Some(l2), Some((np, nq))) => format!(
                            "  {}: N = {:3} ({np}/{nq}), dt {dt:.4}, L2 {l2:.4}, {:.1} s",
                            p.family, p.n, p.seconds
                        ),
                        _ => format!("  {}: N = {:3}, {:?}, {:.1} s", p.family, p.n, p.status, p.seconds),
                    });
                }
                // Rewritten after every point: an interrupted run keeps what it has.
                files = ratbrdf::analysis::frontier::write_frontier(fr, &a.output, &c.name())?;
                Ok(())
            };
            ratbrdf::analysis::frontier::frontier(
                &data,
                &settings,
                sizes,
                &families,
                !a.frontier_no_best_l2,
                &FrontierBar(&progress),
                &mut save,
            )?;
            written.extend(files);
        }
        bar.finish_and_clear();
        if !a.quiet {
            out!(
                "frontier of {} configurations: {} files written to {}",
                configs.len(),
                written.len(),
                a.output.display()
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let rep = report::run(&data, &base, &configs, &progress)?;
    bar.finish_and_clear();
    let written = report::write(&rep, &data, &a.output, a.plane_tol)?;
    if rep.best.is_none() {
        note!("no configuration gave a verified model: no model written");
    }
    if !a.quiet {
        if let Some(b) = rep.best {
            out!("best configuration: {}", rep.runs[b].config.name());
        }
        out!(
            "{} sizes in {} configurations, {} on the Pareto front; {} files written to {}",
            rep.rows.len(),
            rep.runs.len(),
            rep.pareto.len(),
            written.len(),
            a.output.display()
        );
    }
    Ok(if rep.best.is_some() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
