//! Fit settings: plain structs with documented defaults, checked once by
//! [`FitSettings::validate`] at the entry point of a fit.

use super::tolerances::{grid_within, DEFAULT_CELL_BUDGET, MAX_GRID_POINTS, MAX_POLE_GRID_POINTS, MAX_THREADS};
use crate::error::{Error, Result};
use ratbrdf_eval::basis::TermFamily;
use ratbrdf_eval::{Basis, Parametrization, Prefactor};
use serde::{Deserialize, Serialize};

/// Most neighbours a noise-aware segment may consult ([`NoiseWidth`]):
/// the neighbour search costs `O(k log n)` per sample, and beyond a few
/// dozen samples a "neighbourhood" is no longer local on the shared files
/// (a few hundred views per incidence).
pub const MAX_NOISE_NEIGHBOURS: usize = 64;

/// How the half width of a sample's vertical segment is derived from `dt`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ToleranceKind {
    /// `[y - dt, y + dt]` (default; the paper's setting with `dt = 0.5`).
    #[default]
    Absolute,
    /// `[y (1 - dt), y (1 + dt)]`.
    Relative,
}

/// Vertical segments from sample values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tolerance {
    /// Absolute or relative. Default: absolute.
    pub kind: ToleranceKind,
    /// Half width (absolute) or fraction (relative). Default: 0.5.
    /// `f64::INFINITY` is no tolerance (`--dt none`): every segment is
    /// unbounded (`[0, inf)` with `positive`, file intervals ignored), for
    /// the most accurate model of a fixed size ([`SearchMode::Fixed`] with
    /// [`Objective::L2`]; [`FitSettings::validate`] refuses the rest).
    pub dt: f64,
    /// Optional cap on the half width. Default: none.
    pub dt_max: Option<f64>,
    /// Clamp the lower end at 0 so fits cannot go negative at samples, and
    /// require the numerator `P >= 0` proven on the whole domain box (the
    /// same branch-and-bound certificate as `Q > 0`), so that the fit is
    /// non-negative everywhere, not only at the samples.
    /// Default: true (a BRDF is non-negative).
    pub positive: bool,
    /// Use intervals stored in the data file (`#VS 1|2`) as they are, when
    /// present (neither `dt`, `dt_max` nor the positive clamp applies to
    /// them). Default: true.
    pub use_file_intervals: bool,
    /// Widen each sample's segment to the data's local variation there
    /// ([`NoiseWidth`]; `docs/method.md` section 2). Default: none (every
    /// segment has the half width `dt`).
    #[serde(default)]
    pub noise: Option<NoiseWidth>,
}

/// Noise-aware segments: the half width of sample `i` is
/// `max(w_dt, factor * |y_i - L_i|)`, capped by `dt_max`, where `w_dt` is
/// the tolerance's own width and `L_i` the value at the sample of a local
/// linear least-squares fit through its `neighbours` nearest samples in the
/// fitting parametrization (each axis scaled to the domain box; refitted
/// once without the neighbour of largest residual). A sample that agrees
/// with its neighbours, on a slope and at the edge of the data too, keeps
/// `w_dt`; an isolated jump, which no smooth function follows, gets a
/// segment that reaches back to what its neighbours predict. It changes which problem is solved: the guarantee is then
/// "inside the widened segments", which the report and the model record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseWidth {
    /// Nearest samples whose values estimate a sample's noise. Default: 8
    /// (a plane in 3 coordinates has 4 parameters; 8 leaves room for the
    /// refit without the worst neighbour and stays local).
    pub neighbours: usize,
    /// Multiple of the deviation from the neighbours' local fit used as the
    /// half width. Default: 1 (the segment just reaches the local fit).
    pub factor: f64,
}

impl Default for NoiseWidth {
    fn default() -> Self {
        NoiseWidth { neighbours: 8, factor: 1.0 }
    }
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            kind: ToleranceKind::Absolute,
            dt: 0.5,
            dt_max: None,
            positive: true,
            use_file_intervals: true,
            noise: None,
        }
    }
}

impl Tolerance {
    /// The segment `[lo, hi]` of a value `y`.
    pub fn segment(&self, y: f64) -> [f64; 2] {
        self.segment_at_least(y, 0.0)
    }

    /// The segment of a value `y` with half width at least `w_min` (before
    /// the `dt_max` cap and the positive clamp): noise-aware segments.
    pub fn segment_at_least(&self, y: f64, w_min: f64) -> [f64; 2] {
        if self.dt == f64::INFINITY {
            return [if self.positive { 0.0 } else { f64::NEG_INFINITY }, f64::INFINITY];
        }
        let mut w = match self.kind {
            ToleranceKind::Absolute => self.dt,
            ToleranceKind::Relative => self.dt * y.abs(),
        }
        .max(w_min);
        if let Some(m) = self.dt_max {
            w = w.min(m);
        }
        let lo = y - w;
        [if self.positive { lo.max(0.0) } else { lo }, y + w]
    }
}

/// Which samples take part in the fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Selection {
    /// Keep only the natural retroreflection half: `tv cos dphi >= 0` in the
    /// data files' own `ISOTROPIC_TL_TV_PROJ_DPHI` coordinates (view on the
    /// light's side). Default: false.
    pub retro_half: bool,
    /// Lower corner of a box in the **fitting** parametrization; samples
    /// outside are dropped. Default: none.
    pub min: Option<Vec<f64>>,
    /// Upper corner of that box. Default: none.
    pub max: Option<Vec<f64>>,
}

/// How per-dimension degree caps are chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DegreeCaps {
    /// Cap each dimension at (number of distinct sample coordinates - 1),
    /// since `k` distinct values cannot determine a degree `>= k` (three
    /// incidences: degree 2 in `tl`). Default.
    #[default]
    Auto,
    /// No cap beyond [`ratbrdf_eval::basis::MAX_DEGREE`].
    None,
    /// Explicit caps, one per dimension, used as given (larger than the
    /// automatic ones is allowed: `Q > 0` is still imposed between samples).
    Manual(Vec<usize>),
}

/// The term families of a fit's numerator and denominator (see
/// [`TermFamily`]): a split `(np, nq)` takes the first `np` terms of `p`'s
/// order and the first `nq` of `q`'s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct TermPair {
    /// The numerator's family. Default: total degree.
    pub p: TermFamily,
    /// The denominator's family; `None`: the numerator's. Default: none.
    #[serde(default)]
    pub q: Option<TermFamily>,
}

impl TermPair {
    /// The same family for both polynomials.
    pub fn shared(f: TermFamily) -> TermPair {
        TermPair { p: f, q: None }
    }

    /// The denominator's family.
    pub fn q_family(&self) -> &TermFamily {
        self.q.as_ref().unwrap_or(&self.p)
    }

    /// `"total degree"`, or `"P: weights 2,1,1; Q: total degree"` when the
    /// two differ; `names` are the coordinates' names.
    pub fn label(&self, names: &[&str]) -> String {
        match &self.q {
            Some(q) if *q != self.p => format!("P: {}; Q: {}", self.p.label(names), q.label(names)),
            _ => self.p.label(names),
        }
    }

    /// The term-family search of `--terms auto` for `dim` input dimensions:
    /// total degree first (the default, so a tie keeps it), then the
    /// incidence angle (the first coordinate, three values in the
    /// retroreflection files) at weight 2, then each other coordinate at
    /// weight 1.5, then the denominator alone at those weights (a narrow
    /// lobe lives in `Q`; the numerator keeps total degree). Deterministic:
    /// the list depends on `dim` only. In fewer than 2 dimensions, total
    /// degree only.
    pub fn auto_candidates(dim: usize) -> Vec<TermPair> {
        let mut out = vec![TermPair::default()];
        if dim < 2 {
            return out;
        }
        let weighted = |j: usize, w: f64| {
            let mut weights = vec![1.0; dim];
            weights[j] = w;
            TermFamily { weights, even: vec![] }
        };
        let mut families = vec![weighted(0, 2.0)];
        families.extend((1..dim).map(|j| weighted(j, 1.5)));
        out.extend(families.iter().cloned().map(TermPair::shared));
        out.extend(families.into_iter().map(|f| TermPair { p: TermFamily::total_degree(), q: Some(f) }));
        out
    }
}

/// Term pruning after a minimal-count search (`fit::prune`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Pruning {
    /// No pruning. Default.
    #[default]
    Off,
    /// Each step tries at most this many terms, those of smallest share.
    Smallest(usize),
    /// Each step tries every term, in order of share, until one can go.
    /// On the yellow dense retro half at dt 0.5 this took N = 69 to 62 in
    /// 508 refits (531 s); the 4 terms of smallest share could not go.
    All,
}

/// Sparse term selection (`fit::sparse`, `docs/method.md` section 7b):
/// the terms' order comes from reweighted-L1 points of the band over a
/// dictionary of every term up to a total degree.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SparseTerms {
    /// Largest total degree of the dictionary's terms (within the degree
    /// caps), for `P` and `Q`. Default: 7, which gives 85 terms per
    /// polynomial in the retroreflection files (three incidences), a
    /// degree beyond the total-degree prefixes of their minimal fits at dt
    /// 0.5 (degree 6 for `Q`). On the yellow dense retro half degree 8
    /// (109 terms) gave 52 coefficients before pruning in 293 s, degree 7
    /// gave 51 in 119 s (2026-12-25).
    pub degree: usize,
    /// L1 solves, each reweighted from the one before (the first uses the
    /// terms' contribution scales). Default: 4.
    pub weightings: usize,
    /// The drop moves after a minimal-count search of the chosen orders
    /// (pruning, `fit::prune`, in place of [`FitSettings::prune`], which
    /// must then be off). Default: [`Pruning::Smallest`]`(8)`: on the
    /// yellow dense retro half at dt 0.5 it took the chosen order's 51
    /// coefficients to 43 in 60 refits (32 s; 2026-12-25).
    #[serde(default = "sparse_prune")]
    pub prune: Pruning,
}

fn sparse_prune() -> Pruning {
    Pruning::Smallest(8)
}

impl Default for SparseTerms {
    fn default() -> Self {
        SparseTerms { degree: 7, weightings: 4, prune: sparse_prune() }
    }
}

/// Which point of the feasible set a fixed-size fit returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Maximise the smallest normalised slack over the rows (an LP), with
    /// `|z|_inf <= 1`. It always ends with an optimum, so it decides
    /// feasibility without an infeasibility certificate, and its points lie
    /// inside the segments rather than on their ends, so the active set
    /// converges in fewer rounds on some problems; its coefficients tend
    /// to the box bounds, which makes the denominator dip between
    /// constrained points (more pole-certificate rounds).
    MaxMargin,
    /// The method's QP (Pacanowski et al. 2012): minimise `|z|^2` subject
    /// to every active row holding with margin 1; rounds whose QP does not
    /// end `Solved` are decided by the max-margin problem, and so is round
    /// 0, where infeasible sizes show; after one QP failure the rest of the
    /// fit uses the max-margin problem only. Against max-margin, on the sparse yellow
    /// retro half (N = 48, split 17/31, dt 1.5) it needed 16 rounds against
    /// 27 for max-margin, with L2 0.431 against 0.508; on the yellow dense
    /// file (dt 1.0) its QPs did not converge after round 0, and it then
    /// gives the max-margin result at the max-margin cost.
    MinNorm,
    /// The least-squares fit inside the band: each split is decided by
    /// the max-margin problem (as [`Objective::MaxMargin`], whose point
    /// the least-squares steps then replace); then the feasible splits of the size
    /// that answers the search (and of `Fixed` and `Split` runs) are
    /// improved by Sanathanan-Koerner steps that minimise
    /// `sum_i ((c P - y Q) / Q_0)^2` over the same band, rows and
    /// certificate (see `docs/method.md`). Every returned fit is verified
    /// exactly like the others; the L2 error never increases. Default:
    /// measured 2026-12-17, it lowered L2 in every case tried (bundled
    /// data, split 4/10 at dt 1.5: 0.457 -> 0.398; yellow dense, split 19/29
    /// at dt 1.0: 0.2415 -> 0.1257, +0.6 s; the yellow dense search at
    /// dt 0.5, N = 66: 0.1217 -> 0.1091), at the cost of the polishing
    /// steps on the answer's feasible splits only.
    #[default]
    L2,
}

/// Solver and active-set settings of one fixed-size fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QpSettings {
    /// Point returned by each solve, and whether the answer is polished
    /// to the least-squares fit inside the band. Default: L2.
    pub objective: Objective,
    /// Samples in the first active set (spread evenly over the data, plus the
    /// largest values). Default: 400 (the paper used about 100; on the
    /// yellow dense retro half 400 took 6 rounds where 200 took 11).
    pub initial_active: usize,
    /// Most violated constraints added per active-set round. Default: 400.
    pub batch: usize,
    /// Most active-set rounds before giving up as undecided. Default: 60.
    pub max_rounds: usize,
    /// Points per dimension of the grid on which `Q > 0` is imposed as QP rows
    /// from the first round (covers the whole domain box). Default: 7.
    pub pole_grid: usize,
    /// Points per dimension of the finer grid on which `Q > 0` is checked
    /// after each solve; failing points become QP rows. Default: 25.
    pub verify_grid: usize,
    /// Cells the positivity certificate may examine per candidate fit.
    /// Default: [`DEFAULT_CELL_BUDGET`].
    pub pole_cells: usize,
    /// Interior-point iterations per QP. Default: 200.
    pub max_iter: u32,
    /// Wall-clock limit per QP in seconds (0 = none). Default: 30.
    pub qp_time_limit: f64,
    /// Remove rows that do not bind from the working set between rounds
    /// (each row at most once, only after the round's optimum strictly
    /// improved; `docs/method.md` section 6). Default: true. False keeps
    /// every row once added (the method's plain growing active set).
    #[serde(default = "default_true")]
    pub prune_rows: bool,
    /// With positive segments ([`Tolerance::positive`]), require the
    /// numerator `P >= 0` proven on the whole box, so that `f >= 0`
    /// everywhere (`docs/method.md` section 6, non-negativity). Default:
    /// true. False keeps only the clamp `lo >= 0` at the samples (the
    /// method as before 2026-12-17; for measuring what the proof costs).
    #[serde(default = "default_true")]
    pub nonneg_proof: bool,
    /// Hand Clarabel the active rows lifted along the coordinate with the
    /// fewest distinct sample values (`docs/method.md` section 5, lifted
    /// rows): the same problem with rows of about half the length, so each
    /// interior-point step factors a sparser matrix. Default: true. False
    /// hands over the dense rows (the formulation before 2026-12-21, for
    /// comparison).
    #[serde(default = "default_true")]
    pub lifted_rows: bool,
}

fn default_true() -> bool {
    true
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings {
            objective: Objective::L2,
            initial_active: 400,
            batch: 400,
            max_rounds: 60,
            pole_grid: 7,
            verify_grid: 25,
            pole_cells: DEFAULT_CELL_BUDGET,
            max_iter: 200,
            qp_time_limit: 30.0,
            prune_rows: true,
            nonneg_proof: true,
            lifted_rows: true,
        }
    }
}

/// How many samples a fit may leave outside their segments
/// ([`FitSettings::max_outliers`]): the outlier budget of docs/method.md
/// section 9. The solver chooses which (the samples that stand off their
/// neighbours and its certificates name, else an L1-slack LP), the report and the
/// model list them, and the guarantee becomes "inside its segment on all
/// but K samples".
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutlierBudget {
    /// At most this many samples per channel.
    Count(usize),
    /// At most this fraction (in `[0, 1)`) of a channel's selected samples,
    /// rounded down: `0.005` is 0.5%.
    Fraction(f64),
}

impl OutlierBudget {
    /// The budget as a count for a channel of `samples` selected samples.
    ///
    /// ```
    /// use ratbrdf::fit::OutlierBudget;
    /// assert_eq!(OutlierBudget::Fraction(0.005).count(34_534), 172);
    /// assert_eq!(OutlierBudget::Count(10).count(5), 5);
    /// ```
    pub fn count(self, samples: usize) -> usize {
        match self {
            OutlierBudget::Count(k) => k.min(samples),
            OutlierBudget::Fraction(f) => ((f * samples as f64).floor() as usize).min(samples),
        }
    }
}

impl std::str::FromStr for OutlierBudget {
    type Err = Error;

    /// `K` (a count) or `P%` (a share of the samples, `0 <= P < 100`), as
    /// `--max-outliers` takes them.
    ///
    /// ```
    /// use ratbrdf::fit::OutlierBudget;
    /// assert_eq!("20".parse::<OutlierBudget>().unwrap(), OutlierBudget::Count(20));
    /// assert_eq!("2%".parse::<OutlierBudget>().unwrap(), OutlierBudget::Fraction(0.02));
    /// assert!("-1".parse::<OutlierBudget>().is_err() && "100%".parse::<OutlierBudget>().is_err());
    /// ```
    fn from_str(v: &str) -> Result<Self> {
        let bad = |m: String| Error::Settings(m);
        match v.trim().strip_suffix('%') {
            Some(p) => match p.trim().parse::<f64>() {
                Ok(p) if (0.0..100.0).contains(&p) => Ok(OutlierBudget::Fraction(p / 100.0)),
                _ => Err(bad(format!(
                    "outlier budget '{v}': a share must be a number from 0 to below 100 followed by %, e.g. 0.5%"
                ))),
            },
            None => v.trim().parse::<usize>().map(OutlierBudget::Count).map_err(|_| {
                bad(format!("outlier budget '{v}': give a sample count (20) or a share of the samples (0.5%)"))
            }),
        }
    }
}

/// What the search looks for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SearchMode {
    /// Smallest coefficient count `N` in `[min_coeffs, max_coeffs]` with a
    /// feasible split; best split by L2. Default.
    #[default]
    MinCoeffs,
    /// Exactly `N` coefficients (all splits tried, best by L2).
    Fixed(usize),
    /// Exactly `N` coefficients and one given split `(np, nq)`.
    Split(usize, usize),
    /// For `N` coefficients, the smallest tolerance `dt` that is feasible
    /// (bisection on `dt`, relative precision [`FitSettings::dt_precision`]).
    MinDt(usize),
    /// As [`SearchMode::MinDt`] for one split `(np, nq)` only.
    MinDtSplit(usize, usize),
}

/// Everything a fit needs besides the data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitSettings {
    /// Fitting parametrization. Default: back vector (Belcour et al. 2014).
    pub parametrization: Parametrization,
    /// Polynomial basis. Default: Chebyshev.
    pub basis: Basis,
    /// Numerator cosine factor. Default: `cos tl cos tv` (see [`Prefactor`]).
    pub prefactor: Prefactor,
    /// Omit cross terms. Default: false.
    pub separable: bool,
    /// Term families of `P` and `Q`. Default: total degree for both.
    #[serde(default)]
    pub terms: TermPair,
    /// Term families to search, each with its own minimal-count (or fixed
    /// size) search, the best kept: fewest coefficients, then lowest L2,
    /// then the earlier in the list. Empty: [`FitSettings::terms`] only.
    /// `--terms auto` gives [`TermPair::auto_candidates`]. Default: empty.
    #[serde(default)]
    pub term_search: Vec<TermPair>,
    /// After a minimal-count search, drop terms of the answer one at a time
    /// while a refit without the term stays feasible (`fit::prune`): a
    /// smaller fit than the family's prefixes allow, found greedily.
    /// Default: [`Pruning::Off`].
    #[serde(default)]
    pub prune: Pruning,
    /// Sparse term selection (`--terms sparse`, `fit::sparse`): the order
    /// in which the search takes terms is chosen by reweighted L1 over a
    /// dictionary, instead of [`FitSettings::terms`]' family order.
    /// Default: none.
    #[serde(default)]
    pub sparse: Option<SparseTerms>,
    /// Degree caps per dimension. Default: automatic.
    pub degree_caps: DegreeCaps,
    /// Vertical segments. Default: absolute 0.5, positive.
    pub tolerance: Tolerance,
    /// Sample selection. Default: all samples.
    pub selection: Selection,
    /// Search mode. Default: minimal coefficient count.
    pub mode: SearchMode,
    /// When some channels fit and others do not, return a model of the
    /// fitted channels (verified like a full one) instead of none; the
    /// report lists the missing ones. Default: false (all or nothing).
    #[serde(default)]
    pub partial: bool,
    /// Smallest `N = np + nq` tried. Default: 2.
    pub min_coeffs: usize,
    /// Largest `N` tried. Default: 100.
    pub max_coeffs: usize,
    /// Relative precision of the `dt` bisection in [`SearchMode::MinDt`]. Default: 0.01.
    pub dt_precision: f64,
    /// Worker threads for the splits (0 = all cores). Default: 0. The result
    /// does not depend on it.
    pub threads: usize,
    /// Wall-clock limit for the whole search in seconds (0 = none). Default: 0.
    pub time_limit: f64,
    /// Outlier budget: how many samples per channel the fit may leave
    /// outside their segments, chosen by the solver and listed in the
    /// report and the model. Default: none (every sample inside).
    #[serde(default)]
    pub max_outliers: Option<OutlierBudget>,
    /// Solver settings.
    pub qp: QpSettings,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            parametrization: Parametrization::Back,
            basis: Basis::Chebyshev,
            prefactor: Prefactor::default(),
            separable: false,
            terms: TermPair::default(),
            term_search: vec![],
            prune: Pruning::Off,
            sparse: None,
            degree_caps: DegreeCaps::Auto,
            tolerance: Tolerance::default(),
            selection: Selection::default(),
            mode: SearchMode::MinCoeffs,
            partial: false,
            min_coeffs: 2,
            max_coeffs: 100,
            dt_precision: 0.01,
            threads: 0,
            time_limit: 0.0,
            max_outliers: None,
            qp: QpSettings::default(),
        }
    }
}

impl FitSettings {
    /// Whether fits must have `P >= 0` proven on the box (`f >= 0`
    /// everywhere): positive segments and [`QpSettings::nonneg_proof`].
    pub fn proves_nonneg(&self) -> bool {
        self.tolerance.positive && self.qp.nonneg_proof
    }

    /// The settings that go with no tolerance (`dt` infinite, `--dt none`):
    /// the L2 objective at a fixed size or split, where the answer is the
    /// most accurate model of that size; nothing that needs segments.
    fn validate_no_tolerance(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::Settings(format!("--dt none (no tolerance) {m}")));
        if !matches!(self.mode, SearchMode::Fixed(_) | SearchMode::Split(..)) {
            return bad(
                "needs a size, --coeffs N (the most accurate model of N coefficients): without a tolerance every \
                 size fits, so there is no smallest one, and no smallest dt",
            );
        }
        if self.qp.objective != Objective::L2 {
            return bad("needs the L2 objective (--objective l2, the default)");
        }
        if self.max_outliers.is_some() {
            return bad("has no segments to leave samples outside of: drop --max-outliers");
        }
        if self.tolerance.noise.is_some() {
            return bad("has no segments to widen: drop --noise-aware");
        }
        if self.tolerance.dt_max.is_some() {
            return bad("and --dt-max contradict each other: give --dt VALUE for a cap");
        }
        if !self.term_search.is_empty() || self.prune != Pruning::Off {
            return bad("is for one term family and no pruning: drop --terms auto and --prune");
        }
        Ok(())
    }

    /// Checks ranges and consistency; called once by [`crate::fit()`]. The
    /// checks run in this order, so the first error is always the same.
    pub fn validate(&self) -> Result<()> {
        self.validate_tolerance()?;
        self.validate_sizes()?;
        self.validate_parametrization()?;
        self.validate_terms()?;
        self.validate_solver()
    }

    /// The tolerance: noise-aware widths, the outlier budget, `dt` (infinite: no tolerance, `validate_no_tolerance`) and `dt_max`.
    fn validate_tolerance(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Settings(m));
        let t = &self.tolerance;
        if let Some(nw) = &t.noise {
            if !(1..=MAX_NOISE_NEIGHBOURS).contains(&nw.neighbours) {
                return bad(format!("--noise-neighbours must be 1 to {MAX_NOISE_NEIGHBOURS}, got {}", nw.neighbours));
            }
            if !(nw.factor.is_finite() && nw.factor > 0.0) {
                return bad(format!("--noise-factor must be a finite number > 0, got {}", nw.factor));
            }
        }
        if let Some(OutlierBudget::Fraction(f)) = self.max_outliers {
            if !(0.0..1.0).contains(&f) {
                return bad(format!("--max-outliers as a fraction must be in [0, 100%), got {}%", f * 100.0));
            }
        }
        if !(t.dt > 0.0) {
            return bad(format!("tolerance dt must be > 0, got {}", t.dt));
        }
        if t.dt == f64::INFINITY {
            self.validate_no_tolerance()?;
        }
        if let Some(m) = t.dt_max {
            if !(m.is_finite() && m > 0.0) {
                return bad(format!("dt-max must be > 0, got {m}"));
            }
        }
        Ok(())
    }

    /// The coefficient counts, the search mode and the `dt` bisection's precision.
    fn validate_sizes(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Settings(m));
        if self.min_coeffs < 2 {
            return bad(format!(
                "min-coeffs must be at least 2 (one numerator and one denominator term), got {}",
                self.min_coeffs
            ));
        }
        if self.min_coeffs > self.max_coeffs {
            return bad(format!("min-coeffs ({}) is larger than max-coeffs ({})", self.min_coeffs, self.max_coeffs));
        }
        match self.mode {
            SearchMode::Fixed(n) | SearchMode::MinDt(n) if n < 2 => {
                return bad(format!("coefficient count must be at least 2, got {n}"))
            }
            SearchMode::Split(np, nq) if np < 1 || nq < 1 => {
                return bad(format!("split needs np >= 1 and nq >= 1, got {np}/{nq}"))
            }
            _ => {}
        }
        if !(self.dt_precision > 0.0 && self.dt_precision < 1.0) {
            return bad(format!("dt precision must be in (0, 1), got {}", self.dt_precision));
        }
        Ok(())
    }

    /// The fitting parametrization (raw coordinates, no Cartesian) and the selection box in it.
    fn validate_parametrization(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Settings(m));
        if self.parametrization == Parametrization::Cartesian {
            return bad("fitting in the 6-D Cartesian parametrization is not supported (its pole grid alone would hold 7^6 rows): fit in back, light-view, native or rusinkiewicz; Cartesian is for conversion".into());
        }
        if self.parametrization.is_raw() {
            if Parametrization::raw(self.parametrization.dim()) != Some(self.parametrization) {
                return bad(format!("raw parametrization {:?}: 1 to 6 inputs", self.parametrization));
            }
            if self.prefactor != Prefactor::None {
                return bad(format!(
                    "raw coordinates have no directions for the {} prefactor: --prefactor none",
                    self.prefactor.name()
                ));
            }
            if self.selection.retro_half {
                return bad("--retro-half needs directions; raw coordinates have none".into());
            }
        }
        let dim = self.parametrization.dim();
        for (name, corner) in [("min", &self.selection.min), ("max", &self.selection.max)] {
            if let Some(c) = corner {
                if c.len() != dim {
                    return bad(format!(
                        "--{name} needs {dim} values for {}, got {}",
                        self.parametrization.cli_name(),
                        c.len()
                    ));
                }
                if c.iter().any(|v| v.is_nan()) {
                    return bad(format!("--{name} has a NaN"));
                }
            }
        }
        Ok(())
    }

    /// The term families, the family search, pruning and the degree caps.
    fn validate_terms(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Settings(m));
        let dim = self.parametrization.dim();
        for t in std::iter::once(&self.terms).chain(&self.term_search) {
            for f in std::iter::once(&t.p).chain(&t.q) {
                if let Err(e) = f.validate(dim) {
                    return bad(format!("term family: {e}"));
                }
                // The mirror dphi -> -dphi of an isotropic BRDF flips the third
                // coordinate of these parametrizations and nothing else.
                let mirror = matches!(
                    self.parametrization,
                    Parametrization::Native
                        | Parametrization::LightView
                        | Parametrization::Back
                        | Parametrization::Rusinkiewicz
                );
                if let Some(&j) = f.even.iter().find(|&&j| !(mirror && j == 2)) {
                    return bad(format!(
                        "even degrees in coordinate {j}: only the mirror coordinate (2: '{}') of the native, light-view, back and rusinkiewicz parametrizations is even for an isotropic BRDF",
                        self.parametrization.coord_names().get(2).unwrap_or(&"none")
                    ));
                }
            }
        }
        if let Some(sp) = &self.sparse {
            if sp.weightings == 0 {
                return bad("sparse term selection with 0 weightings: use at least 1".into());
            }
            if sp.degree > ratbrdf_eval::basis::MAX_DEGREE {
                return bad(format!(
                    "a sparse dictionary of degree {} is above the largest degree the model format supports ({})",
                    sp.degree,
                    ratbrdf_eval::basis::MAX_DEGREE
                ));
            }
            if self.prune != Pruning::Off {
                return bad("with sparse term selection the drop moves are SparseTerms::prune (--prune sets them with --terms sparse); FitSettings::prune must be off".into());
            }
            if sp.prune == Pruning::Smallest(0) {
                return bad("sparse drop moves with 0 candidate terms per step: use Off, or at least 1".into());
            }
            if sp.prune != Pruning::Off && self.mode != SearchMode::MinCoeffs {
                return bad("pruning (--prune) follows a minimal-count search; it does not run with --coeffs".into());
            }
            if !self.term_search.is_empty() || self.terms != TermPair::default() {
                return bad("sparse term selection (--terms sparse) chooses the terms itself: drop --terms auto, --term-weights, --even, --q-weights and --q-even".into());
            }
            if !matches!(self.mode, SearchMode::MinCoeffs | SearchMode::Fixed(_) | SearchMode::MinDt(_)) {
                return bad("sparse term selection (--terms sparse) runs with the minimal-count search, --coeffs N or --coeffs N --min-dt, not with one split".into());
            }
        }
        if self.prune == Pruning::Smallest(0) {
            return bad("pruning with 0 candidate terms per step: use Off, or at least 1".into());
        }
        if self.term_search.iter().any(|t| !t.p.even.is_empty() || t.q.as_ref().is_some_and(|q| !q.even.is_empty())) {
            return bad("a term-family search takes no even families (they change the domain box, which all channels share); give an even family as the terms".into());
        }
        if !self.term_search.is_empty() && !matches!(self.mode, SearchMode::MinCoeffs | SearchMode::Fixed(_)) {
            return bad("a term-family search (--terms auto) runs with the minimal-count search or --coeffs N; one split or the smallest-tolerance search takes one family".into());
        }
        if self.prune != Pruning::Off && self.mode != SearchMode::MinCoeffs {
            return bad("pruning (--prune) follows a minimal-count search; it does not run with --coeffs".into());
        }
        if let DegreeCaps::Manual(c) = &self.degree_caps {
            if c.len() != dim {
                return bad(format!("degree caps need {dim} values, got {}", c.len()));
            }
            if let Some(&d) = c.iter().find(|&&d| d > ratbrdf_eval::basis::MAX_DEGREE) {
                return bad(format!(
                    "--degree-caps {d} is above the largest degree the model format and evaluator support ({})",
                    ratbrdf_eval::basis::MAX_DEGREE
                ));
            }
        }
        Ok(())
    }

    /// The thread count, the active-set and grid settings and the time limits.
    fn validate_solver(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Settings(m));
        let dim = self.parametrization.dim();
        if self.threads > MAX_THREADS {
            return bad(format!("--threads {} is more than {MAX_THREADS}", self.threads));
        }
        let q = &self.qp;
        if q.initial_active == 0 || q.batch == 0 || q.max_rounds == 0 {
            return bad("initial active set, batch and rounds must be positive".into());
        }
        if q.pole_grid < 2 || q.verify_grid < 2 {
            return bad("pole grids need at least 2 points per dimension".into());
        }
        let points = |m: usize| m.checked_pow(dim as u32).unwrap_or(usize::MAX);
        if points(q.pole_grid) > MAX_POLE_GRID_POINTS {
            return bad(format!(
                "--pole-grid {0} means {0}^{dim} grid points; at most {MAX_POLE_GRID_POINTS} are allowed (--pole-grid {1} or less in {dim}-D)",
                q.pole_grid,
                grid_within(dim, q.pole_grid, MAX_POLE_GRID_POINTS)
            ));
        }
        if points(q.verify_grid) > MAX_GRID_POINTS {
            return bad(format!(
                "--verify-grid {0} means {0}^{dim} grid points; at most {MAX_GRID_POINTS} are allowed (--verify-grid {1} or less in {dim}-D)",
                q.verify_grid,
                grid_within(dim, q.verify_grid, MAX_GRID_POINTS)
            ));
        }
        if !(self.time_limit >= 0.0 && q.qp_time_limit >= 0.0) {
            return bad("time limits must be >= 0".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments() {
        let t = Tolerance::default();
        assert_eq!(t.segment(0.2), [0.0, 0.7]);
        let t = Tolerance { kind: ToleranceKind::Relative, dt: 0.1, dt_max: Some(0.5), ..Tolerance::default() };
        assert_eq!(t.segment(10.0), [9.5, 10.5]);
        assert!((t.segment(1.0)[0] - 0.9).abs() < 1e-15);
    }

    #[test]
    fn validate_rejects_bad_term_settings() {
        let even = |j: usize| TermFamily { weights: vec![], even: vec![j] };
        let s = FitSettings { terms: TermPair::shared(even(2)), ..FitSettings::default() };
        assert!(s.validate().is_ok());
        let s = FitSettings { terms: TermPair::shared(even(0)), ..FitSettings::default() };
        assert!(s.validate().unwrap_err().to_string().contains("only the mirror coordinate (2: 'tb sin pb')"));
        let s = FitSettings { term_search: vec![TermPair::shared(even(2))], ..FitSettings::default() };
        assert!(s.validate().unwrap_err().to_string().contains("no even families"));
        let s = FitSettings {
            term_search: TermPair::auto_candidates(3),
            mode: SearchMode::MinDt(20),
            ..FitSettings::default()
        };
        assert!(s.validate().unwrap_err().to_string().contains("one family"));
        let s = FitSettings { prune: Pruning::All, mode: SearchMode::Fixed(20), ..FitSettings::default() };
        assert!(s.validate().unwrap_err().to_string().contains("follows a minimal-count search"));
        let s = FitSettings { prune: Pruning::Smallest(0), ..FitSettings::default() };
        assert!(s.validate().is_err());
        let w = TermFamily { weights: vec![1.0, -1.0, 1.0], even: vec![] };
        let s = FitSettings { terms: TermPair { p: TermFamily::default(), q: Some(w) }, ..FitSettings::default() };
        assert!(s.validate().unwrap_err().to_string().contains("term weight -1"));
    }

    #[test]
    fn validate_checks_sparse_terms() {
        let sparse = |sp: SparseTerms| FitSettings { sparse: Some(sp), ..FitSettings::default() };
        assert!(sparse(SparseTerms::default()).validate().is_ok());
        let msg = |s: FitSettings| s.validate().unwrap_err().to_string();
        assert!(msg(sparse(SparseTerms { weightings: 0, ..SparseTerms::default() })).contains("0 weightings"));
        assert!(msg(sparse(SparseTerms { degree: 40, ..SparseTerms::default() })).contains("degree 40"));
        let both = FitSettings { prune: Pruning::All, ..sparse(SparseTerms::default()) };
        assert!(msg(both).contains("FitSettings::prune must be off"));
        let auto = FitSettings { term_search: TermPair::auto_candidates(3), ..sparse(SparseTerms::default()) };
        assert!(msg(auto).contains("chooses the terms itself"));
        let fixed = FitSettings { mode: SearchMode::Fixed(20), ..sparse(SparseTerms::default()) };
        assert!(msg(fixed).contains("minimal-count search"));
        let fixed = FitSettings {
            mode: SearchMode::Fixed(20),
            ..sparse(SparseTerms { prune: Pruning::Off, ..SparseTerms::default() })
        };
        assert!(fixed.validate().is_ok());
        let dt = FitSettings {
            mode: SearchMode::MinDt(20),
            ..sparse(SparseTerms { prune: Pruning::Off, ..SparseTerms::default() })
        };
        assert!(dt.validate().is_ok());
        let split = FitSettings {
            mode: SearchMode::Split(8, 12),
            ..sparse(SparseTerms { prune: Pruning::Off, ..SparseTerms::default() })
        };
        assert!(msg(split).contains("not with one split"));
    }

    #[test]
    fn validate_rejects() {
        let mut s = FitSettings::default();
        assert!(s.validate().is_ok());
        s.tolerance.dt = 0.0;
        assert!(s.validate().unwrap_err().to_string().contains("dt must be > 0"));
        let mut s = FitSettings { min_coeffs: 10, max_coeffs: 5, ..FitSettings::default() };
        assert!(s.validate().unwrap_err().to_string().contains("larger than max-coeffs"));
        s.min_coeffs = 1;
        assert!(s.validate().is_err());
        let s = FitSettings { threads: 10_000, ..FitSettings::default() };
        assert!(s.validate().unwrap_err().to_string().contains("--threads 10000"));
        // Grids beyond their point budgets (they used to abort allocating).
        let mut s = FitSettings::default();
        s.qp.verify_grid = 1000;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("--verify-grid 1000") && e.contains("--verify-grid 100 or less"), "{e}");
        let mut s = FitSettings::default();
        s.qp.pole_grid = 100_000;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("--pole-grid 100000") && e.contains("--pole-grid 27 or less"), "{e}");
        s.qp.pole_grid = usize::MAX;
        assert!(s.validate().is_err(), "overflowing grid sizes are errors too");
        // Degree caps above the format's limit are refused, not silently lowered.
        let mut s = FitSettings { degree_caps: DegreeCaps::Manual(vec![31, 31, 31]), ..FitSettings::default() };
        assert!(s.validate().is_ok());
        s.degree_caps = DegreeCaps::Manual(vec![32, 5, 5]);
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("--degree-caps 32") && e.contains("(31)"), "{e}");
    }
}
