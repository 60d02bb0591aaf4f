//! `ratbrdf fit`: arguments, the settings they make, the printed report.

use super::progress::Bar;
use super::shared::{load_data, print_verification};
use super::values::{BasisArg, ObjectiveArg, ParamArg, PrefactorArg, TermsArg};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use ratbrdf::output::models;
use ratbrdf::{
    ChannelStatus, DegreeCaps, FitReport, FitSettings, Objective, Pruning, QpSettings, SearchMode, SizeVerdict,
    TermFamily, TermPair, ToleranceKind,
};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Clone)]
pub struct FitArgs {
    /// Data file: ALTA text (.dat/.txt or any other extension), CSV (.csv), .rbdata, or MERL (.binary).
    data: PathBuf,
    /// Fitting parametrization [default: back; raw for a data file of raw coordinates].
    #[arg(long, value_enum)]
    param: Option<ParamArg>,
    /// Tolerance: half width (absolute) or fraction (relative). `none`: no tolerance, with --coeffs N the
    /// most accurate model of N coefficients (lowest L2); a number with --coeffs N caps its error.
    #[arg(long, value_name = "DT|none", default_value = "0.5", value_parser = parse_dt, allow_negative_numbers = true)]
    dt: f64,
    /// Relative tolerance instead of absolute.
    #[arg(long)]
    relative: bool,
    /// Cap on the half width of a segment.
    #[arg(long)]
    dt_max: Option<f64>,
    /// Clamp segment lower ends at 0 (the default; kept for explicitness).
    #[arg(long, conflicts_with = "no_positive")]
    positive: bool,
    /// Do not clamp segment lower ends at 0, and do not require f >= 0 between the samples
    /// (for data that are not BRDF values).
    #[arg(long)]
    no_positive: bool,
    /// Clamp lower ends at 0 but do not require the numerator P >= 0 proven on the whole box
    /// (so f may dip below 0 between samples): the method before the proof, to measure its cost.
    #[arg(long)]
    no_nonneg_proof: bool,
    /// Noise-aware segments: widen each segment to the sample's deviation from the median of
    /// its nearest neighbours (times --noise-factor), so that isolated jumps in noisy data do
    /// not make every size infeasible. Recorded in the model; see docs/method.md, section 2.
    #[arg(long)]
    noise_aware: bool,
    /// With --noise-aware: neighbours per sample (1 to 64).
    #[arg(long, default_value_t = 8, requires = "noise_aware")]
    noise_neighbours: usize,
    /// With --noise-aware: multiple of the deviation used as the half width.
    #[arg(long, default_value_t = 1.0, requires = "noise_aware")]
    noise_factor: f64,
    /// Outlier budget: at most K samples per channel (`--max-outliers 20`) or a share of them
    /// (`--max-outliers 0.5%`) may be left outside their segments, chosen by the solver (the
    /// samples that stand off their neighbours, then those its infeasibility certificates name,
    /// else an L1-slack selection; then the exact fit on the rest). The report and the model list them;
    /// `eval` leaves the same samples out. See docs/method.md, section 9.
    #[arg(long, value_name = "K|P%", value_parser = parse_budget)]
    max_outliers: Option<ratbrdf::OutlierBudget>,
    /// Keep only the retroreflection half (tv cos dphi >= 0 in the file's coordinates).
    #[arg(long)]
    retro_half: bool,
    /// Lower corner of a selection box in the fitting parametrization (comma separated).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    min: Option<Vec<f64>>,
    /// Upper corner of a selection box in the fitting parametrization (comma separated).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    max: Option<Vec<f64>>,
    /// Polynomial basis.
    #[arg(long, value_enum, default_value = "chebyshev")]
    basis: BasisArg,
    /// Cosine prefactor on the numerator [default: cos-l-cos-v; none for raw coordinates].
    #[arg(long, value_enum)]
    prefactor: Option<PrefactorArg>,
    /// Omit cross terms.
    #[arg(long)]
    separable: bool,
    /// Term degree weights per coordinate (comma separated), for P and Q:
    /// terms are taken in order of sum_j w_j k_j, so a larger weight makes a
    /// coordinate's degrees dearer [default: 1 each, total degree].
    #[arg(long, value_delimiter = ',')]
    term_weights: Option<Vec<f64>>,
    /// Coordinates (0-based, comma separated) in which P and Q keep only even
    /// degrees: a fit even in that coordinate (mirror symmetry; the domain
    /// box is centred on 0 there).
    #[arg(long, value_delimiter = ',')]
    even: Option<Vec<usize>>,
    /// The denominator's own term weights [default: those of --term-weights].
    #[arg(long, value_delimiter = ',')]
    q_weights: Option<Vec<f64>>,
    /// The denominator's own even coordinates [default: those of --even].
    #[arg(long, value_delimiter = ',')]
    q_even: Option<Vec<usize>>,
    /// `auto`: search several term families (total degree, each coordinate
    /// weighted, the denominator alone weighted) and keep the one with the
    /// fewest coefficients, then the lowest L2; `sparse`: choose the terms
    /// by reweighted L1 over a dictionary of every term up to
    /// --sparse-degree, then search prefixes of that order (see
    /// docs/method.md, section 7b); `given`: the families of the options
    /// above only.
    #[arg(long, value_enum, default_value = "given", conflicts_with_all = ["term_weights", "even", "q_weights", "q_even"])]
    terms: TermsArg,
    /// With --terms sparse: the dictionary's largest total degree.
    #[arg(long, default_value_t = ratbrdf::SparseTerms::default().degree)]
    sparse_degree: usize,
    /// With --terms sparse: L1 solves, each reweighted from the one before.
    #[arg(long, default_value_t = ratbrdf::SparseTerms::default().weightings)]
    sparse_weightings: usize,
    /// After the minimal-count search, drop terms of the answer one at a
    /// time while the fit without them stays feasible (verified and
    /// certified): a smaller fit than the family's prefixes allow. Each
    /// step tries the K terms of smallest share, or every term (`all`, the
    /// value when none is given; one refit per term); `off`: no pruning.
    /// With --terms sparse the default is 8 (the selection's drop moves).
    #[arg(long, value_name = "K|all", num_args = 0..=1, default_missing_value = "all", value_parser = parse_prune, conflicts_with = "coeffs")]
    prune: Option<Pruning>,
    /// Per-dimension degree caps (comma separated); default: distinct sample values - 1.
    #[arg(long, value_delimiter = ',')]
    degree_caps: Option<Vec<usize>>,
    /// Smallest coefficient count tried.
    #[arg(long, default_value_t = 2)]
    min_coeffs: usize,
    /// Largest coefficient count tried.
    #[arg(long, default_value_t = 100)]
    max_coeffs: usize,
    /// Fit exactly this many coefficients (all splits).
    #[arg(long)]
    coeffs: Option<usize>,
    /// With --coeffs: only this numerator size.
    #[arg(long, requires = "coeffs")]
    np: Option<usize>,
    /// With --coeffs: find the smallest feasible tolerance for that size.
    #[arg(long, requires = "coeffs")]
    min_dt: bool,
    /// Worker threads (0 = all cores); the result does not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Time limit for the whole search, seconds (0 = none).
    #[arg(long, default_value_t = 0.0)]
    time_limit: f64,
    /// Point each solve returns: l2 (default: max-margin to decide, then the least-squares fit inside the band
    /// for the answer's splits), min-norm (the method's QP) or max-margin (LP).
    #[arg(long, value_enum, default_value = "l2")]
    objective: ObjectiveArg,
    /// Samples in the first active set.
    #[arg(long, default_value_t = QpSettings::default().initial_active)]
    initial_active: usize,
    /// Most violated rows added per active-set round.
    #[arg(long, default_value_t = QpSettings::default().batch)]
    batch: usize,
    /// Points per dimension of the grid where Q > 0 is imposed from the start.
    #[arg(long, default_value_t = QpSettings::default().pole_grid)]
    pole_grid: usize,
    /// Points per dimension of the grid where Q > 0 is checked after each solve.
    #[arg(long, default_value_t = QpSettings::default().verify_grid)]
    verify_grid: usize,
    /// Keep every row once added to a split's working set (the plain
    /// growing active set; slower, for comparison).
    #[arg(long)]
    no_prune_rows: bool,
    /// Hand the solver the dense constraint rows instead of rows lifted
    /// along the coordinate with the fewest distinct values (the same
    /// problem; slower, for comparison).
    #[arg(long)]
    no_lifted_rows: bool,
    /// Input parametrization of an ALTA text file (replaces its #PARAM_IN, or supplies a missing one):
    /// one of ours, an ALTA name, or raw (UNKNOWN) for plain coordinates.
    #[arg(long)]
    input_param: Option<String>,
    /// Write the full report as JSON.
    #[arg(long)]
    report_json: Option<PathBuf>,
    /// Output model (.json, .rbrdf, .brdf/.func by extension).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Ignore intervals stored in the data file (#VS 1|2) and derive segments from --dt.
    #[arg(long)]
    ignore_file_intervals: bool,
    /// When some channels fit and others do not, write the fitted channels
    /// (exit 3) instead of no model (exit 1).
    #[arg(long)]
    partial: bool,
    /// No progress bar.
    #[arg(short, long)]
    quiet: bool,
}

/// The settings of the arguments, for data in `data_param` coordinates:
/// raw coordinates are fitted as such, without a prefactor, unless the
/// arguments say otherwise (which validation then refuses with the reason).
fn settings_of(a: &FitArgs, data_param: ratbrdf::Parametrization) -> FitSettings {
    let raw = data_param.is_raw();
    let parametrization = match a.param {
        None if raw => data_param,
        None => ratbrdf::Parametrization::Back,
        Some(ParamArg::Raw) if raw => data_param,
        Some(p) => p.into(),
    };
    let prefactor = match a.prefactor {
        Some(p) => p.into(),
        None if parametrization.is_raw() => ratbrdf::Prefactor::None,
        None => ratbrdf::Prefactor::CosLCosV,
    };
    let mut s = FitSettings {
        parametrization,
        basis: a.basis.into(),
        prefactor,
        separable: a.separable,
        min_coeffs: a.min_coeffs,
        max_coeffs: a.max_coeffs,
        threads: a.threads,
        time_limit: a.time_limit,
        ..FitSettings::default()
    };
    s.qp.objective = match a.objective {
        ObjectiveArg::MaxMargin => Objective::MaxMargin,
        ObjectiveArg::MinNorm => Objective::MinNorm,
        ObjectiveArg::L2 => Objective::L2,
    };
    s.qp.initial_active = a.initial_active;
    s.qp.batch = a.batch;
    s.qp.pole_grid = a.pole_grid;
    s.qp.verify_grid = a.verify_grid;
    s.qp.prune_rows = !a.no_prune_rows;
    s.qp.lifted_rows = !a.no_lifted_rows;
    s.tolerance.dt = a.dt;
    s.tolerance.kind = if a.relative { ToleranceKind::Relative } else { ToleranceKind::Absolute };
    s.tolerance.dt_max = a.dt_max;
    s.tolerance.positive = !a.no_positive;
    s.qp.nonneg_proof = !a.no_nonneg_proof;
    if a.noise_aware {
        s.tolerance.noise = Some(ratbrdf::NoiseWidth { neighbours: a.noise_neighbours, factor: a.noise_factor });
    }
    s.tolerance.use_file_intervals = !a.ignore_file_intervals;
    s.max_outliers = a.max_outliers;
    s.partial = a.partial;
    s.selection.retro_half = a.retro_half;
    s.selection.min = a.min.clone();
    s.selection.max = a.max.clone();
    if let Some(c) = &a.degree_caps {
        s.degree_caps = DegreeCaps::Manual(c.clone());
    }
    let family = |w: &Option<Vec<f64>>, e: &Option<Vec<usize>>| TermFamily {
        weights: w.clone().unwrap_or_default(),
        even: e.clone().unwrap_or_default(),
    };
    s.terms.p = family(&a.term_weights, &a.even);
    if a.q_weights.is_some() || a.q_even.is_some() {
        let q = family(
            if a.q_weights.is_some() { &a.q_weights } else { &a.term_weights },
            if a.q_even.is_some() { &a.q_even } else { &a.even },
        );
        s.terms.q = Some(q);
    }
    // With --terms sparse, --prune sets the selection's own drop moves.
    s.prune = if a.terms == TermsArg::Sparse { Pruning::Off } else { a.prune.unwrap_or(Pruning::Off) };
    match a.terms {
        TermsArg::Auto => s.term_search = TermPair::auto_candidates(s.parametrization.dim()),
        TermsArg::Sparse => {
            s.sparse = Some(ratbrdf::SparseTerms {
                degree: a.sparse_degree,
                weightings: a.sparse_weightings,
                prune: match (a.prune, a.coeffs) {
                    (Some(p), _) => p,
                    // Drop moves follow a minimal-count search only.
                    (None, Some(_)) => Pruning::Off,
                    (None, None) => ratbrdf::SparseTerms::default().prune,
                },
            })
        }
        TermsArg::Given => {}
    }
    s.mode = match (a.coeffs, a.np, a.min_dt) {
        (Some(n), Some(np), true) => SearchMode::MinDtSplit(np, n.saturating_sub(np)),
        (Some(n), None, true) => SearchMode::MinDt(n),
        (Some(n), Some(np), false) => SearchMode::Split(np, n.saturating_sub(np)),
        (Some(n), None, false) => SearchMode::Fixed(n),
        (None, _, _) => SearchMode::MinCoeffs,
    };
    if let Some(n) = a.coeffs {
        s.max_coeffs = s.max_coeffs.max(n);
        s.min_coeffs = s.min_coeffs.min(n);
    }
    s
}

pub fn run_fit(a: &FitArgs) -> Result<ExitCode, ratbrdf::Error> {
    let outputs: Vec<&std::path::Path> = a.output.iter().chain(&a.report_json).map(|p| p.as_path()).collect();
    ratbrdf::io::check_outputs(&[&a.data], &outputs)?;
    let data = load_data(&a.data, a.input_param.as_deref())?;
    let s = settings_of(a, data.param);
    s.validate()?;
    if let Some(o) = &a.output {
        if models::ModelFormat::from_path(o)? == models::ModelFormat::Alta {
            // Refuse before the fit, not after it, a model ALTA cannot express.
            ratbrdf::output::alta_function::check_alta(s.parametrization, s.basis, s.prefactor)
                .map_err(|e| ratbrdf::Error::Settings(format!("{}: {}", o.display(), settings_msg(e))))?;
        }
    }
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(0) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} splits  {msg}")
            .expect("static template"),
    );
    let report = ratbrdf::fit(&data, &s, &Bar::new(bar.clone(), a.quiet))?;
    bar.finish_and_clear();
    print_report(&report, &data);
    let report_text = match &a.report_json {
        Some(p) => Some(
            serde_json::to_string_pretty(&report)
                .map_err(|e| ratbrdf::Error::Encode { path: p.clone(), msg: e.to_string() })?,
        ),
        None => None,
    };
    if let (Some(m), Some(o)) = (&report.model, &a.output) {
        models::save(m, o)?;
    }
    if let (Some(p), Some(text)) = (&a.report_json, &report_text) {
        let written: Vec<&std::path::Path> =
            a.output.iter().filter(|_| report.model.is_some()).map(|o| o.as_path()).collect();
        ratbrdf::io::write_last_or_remove(p, text.as_bytes(), &written)?;
    }
    let partial = !report.missing_channels.is_empty();
    if partial && report.model.is_some() {
        note!("partial model: channel(s) {} not fitted", report.missing_channels.join(", "));
    }
    match (&report.model, &a.output) {
        (Some(_), Some(o)) => {
            out!("{}model written to {}", if partial { "partial " } else { "" }, o.display());
            Ok(ExitCode::from(if partial { 3 } else { 0 }))
        }
        (Some(_), None) => Ok(ExitCode::from(if partial { 3 } else { 0 })),
        (None, _) => {
            note!("no verified fit: no model written");
            Ok(ExitCode::from(1))
        }
    }
}

/// `--max-outliers`: [`ratbrdf::OutlierBudget`]'s own parser.
/// `--dt`: a number, or `none` (no tolerance: infinite).
fn parse_dt(v: &str) -> Result<f64, String> {
    if v.eq_ignore_ascii_case("none") {
        return Ok(f64::INFINITY);
    }
    match v.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("expected a number or `none`, got `{v}`")),
    }
}

fn parse_budget(v: &str) -> Result<ratbrdf::OutlierBudget, String> {
    v.parse().map_err(|e: ratbrdf::Error| e.to_string())
}

/// Outliers printed per channel (the report JSON and the model list all).
const OUTLIERS_SHOWN: usize = 10;

/// A tolerance as the report prints it: four decimals, or `none`.
struct Dt(f64);

impl std::fmt::Display for Dt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0 == f64::INFINITY {
            f.pad("none")
        } else {
            f.pad(&format!("{:.4}", self.0))
        }
    }
}

fn print_report(r: &FitReport, data: &ratbrdf::data::Dataset) {
    out!("data: {}", r.source);
    // A MERL file's header line says how many cells were not measured.
    for m in data.meta.iter().filter(|m| m.starts_with("MERL BRDF")) {
        out!("  {m}");
    }
    for c in &r.channels {
        out!(
            "channel {}: {:?} ({} samples, degree caps {:?}, {}dt {}, {} QPs, {:.2} s)",
            c.name,
            c.status,
            c.samples,
            c.degree_caps,
            // Without a fit, a smallest-tolerance search reports its starting dt.
            if c.best.is_none() && probes_several_dt(c) { "starting " } else { "" },
            Dt(c.dt),
            c.qps,
            c.seconds
        );
        out!("  terms: {}", c.terms.label(r.settings.parametrization.coord_names()));
        for note in &c.notes {
            out!("  note: {note}");
        }
        for w in &c.warnings {
            note!("warning: channel {}: {w}", c.name);
        }
        if !c.sizes.is_empty() {
            out!("  sizes tried: coefficient count N, tolerance, verdict of the size, its splits by outcome, time");
        }
        for sz in &c.sizes {
            let count = |f: &dyn Fn(&ratbrdf::fit::SplitResult) -> bool| sz.splits.iter().filter(|s| f(s)).count();
            // The weakest proof of the size's infeasible verdicts (solved, not implied).
            let proof = sz.splits.iter().map(|s| s.proof_margin).filter(|p| !p.is_nan()).fold(f64::NAN, f64::max);
            let proof = if proof.is_nan() { String::new() } else { format!("  proof margin <= {proof:.1e}") };
            out!(
                "  N = {:3}  dt = {:>6}  {:10}  feasible {:2}  infeasible {:2}  undecided {:2}  {:.2} s{proof}",
                sz.n,
                Dt(sz.dt),
                format!("{:?}", sz.verdict),
                count(&|s| s.status == ratbrdf::fit::SplitStatus::Feasible),
                count(&|s| s.status == ratbrdf::fit::SplitStatus::Infeasible),
                count(&|s| s.status.is_undecided()),
                sz.seconds
            );
        }
        if let Some(b) = &c.best {
            out!(
                "  best: N = {} (np {}, nq {}), Linf {:.4}, L2 {:.4}, min Q/sum|b| on grid {:.3e}, margin {:.1e}",
                b.np + b.nq,
                b.np,
                b.nq,
                b.linf,
                b.l2,
                b.q_min_rel,
                b.fit_margin
            );
        }
        if c.best.is_some() && c.outlier_budget > 0 {
            out!(
                "  outliers: {} of at most {} samples left outside their segments; Linf <= dt on all but these",
                c.outliers.len(),
                c.outlier_budget
            );
            let mut by_distance: Vec<&ratbrdf::fit::Outlier> = c.outliers.iter().collect();
            by_distance.sort_by(|a, b| b.distance.total_cmp(&a.distance).then(a.index.cmp(&b.index)));
            for o in by_distance.iter().take(OUTLIERS_SHOWN) {
                let x: Vec<String> = o.x.iter().map(|v| format!("{v:.5}")).collect();
                out!(
                    "    line {:6}  x ({})  value {:.5}  fit {:.5}  segment [{:.5}, {:.5}]  distance {:.5}",
                    o.line,
                    x.join(", "),
                    o.value,
                    o.fit,
                    o.segment[0],
                    o.segment[1],
                    o.distance
                );
            }
            if c.outliers.len() > OUTLIERS_SHOWN {
                out!("    ... {} more (all in --report-json and in the model)", c.outliers.len() - OUTLIERS_SHOWN);
            }
        }
        if !c.undecided_sizes.is_empty() {
            out!("  undecided sizes (not counted as infeasible): {:?}", c.undecided_sizes);
        }
        if c.status != ChannelStatus::Fitted {
            let last = c.sizes.iter().rev().find(|s| s.verdict != SizeVerdict::Feasible);
            let (lo, hi) = c.sizes.iter().fold((f64::MAX, f64::MIN), |(a, b), r| (a.min(r.dt), b.max(r.dt)));
            match last {
                // A smallest-tolerance search probes one size at many tolerances.
                Some(l) if hi > lo => out!("  no fit at N = {} for any dt tried ({lo:.4} to {hi:.4})", l.n),
                Some(l) => out!("  no fit up to N = {} at dt {:.4}", l.n, l.dt),
                None => {}
            }
        }
    }
    if let Some(v) = &r.verification {
        // The verified model's channels (a partial model has only the fitted ones).
        let names: Vec<String> = match &r.model {
            Some(m) => m.channels.iter().map(|c| c.name.clone()).collect(),
            None => r.channels.iter().filter(|c| c.best.is_some()).map(|c| c.name.clone()).collect(),
        };
        print_verification(v, &names);
    }
    out!("total {:.2} s", r.seconds);
}

/// Whether a channel's sizes come from a smallest-tolerance search (one size
/// probed at several tolerances).
fn probes_several_dt(c: &ratbrdf::fit::ChannelReport) -> bool {
    c.sizes.windows(2).any(|w| w[0].dt != w[1].dt)
}

/// The message of a settings error without its "invalid setting" prefix.
fn settings_msg(e: ratbrdf::Error) -> String {
    match e {
        ratbrdf::Error::Settings(m) => m,
        other => other.to_string(),
    }
}

/// `--prune` values: `all` or a count of at least 1.
fn parse_prune(v: &str) -> Result<Pruning, String> {
    match v {
        "all" => Ok(Pruning::All),
        "off" => Ok(Pruning::Off),
        _ => match v.parse::<usize>() {
            Ok(k) if k >= 1 => Ok(Pruning::Smallest(k)),
            _ => Err(format!("'{v}': expected 'all', 'off' or a number of terms >= 1")),
        },
    }
}
