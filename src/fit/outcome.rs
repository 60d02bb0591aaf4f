//! What a fit reports: the verdict of each size, the status of each channel,
//! the post-fit verification, and the report that carries the model.
//! Numerical outcomes live here as values, never as `Err`.

use super::poles::Positivity;
use super::settings::{FitSettings, TermPair};
use super::split::{SplitResult, SplitStatus};
use ratbrdf_eval::Model;
use serde::{Deserialize, Serialize};

/// Verdict of one coefficient count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SizeVerdict {
    /// At least one split is feasible.
    Feasible,
    /// Every split is certified infeasible.
    Infeasible,
    /// No split feasible, at least one undecided.
    Undecided,
}

/// All splits tried at one coefficient count (and tolerance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SizeReport {
    /// Coefficient count `N = np + nq`.
    pub n: usize,
    /// Tolerance `dt` in force.
    pub dt: f64,
    /// Verdict over the splits.
    pub verdict: SizeVerdict,
    /// Per split, in increasing `np`.
    pub splits: Vec<SplitResult>,
    /// Wall time for the size in seconds.
    pub seconds: f64,
}

impl SizeReport {
    /// The best feasible split (smallest L2, then Linf, then np).
    pub fn best(&self) -> Option<&SplitResult> {
        self.splits
            .iter()
            .filter(|s| s.status == SplitStatus::Feasible)
            .min_by(|a, b| a.l2.total_cmp(&b.l2).then(a.linf.total_cmp(&b.linf)).then(a.np.cmp(&b.np)))
    }
}

/// How a channel's search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChannelStatus {
    /// A verified fit was found.
    Fitted,
    /// Every size up to the maximum was certified infeasible.
    NoFit,
    /// No fit found; some sizes were undecided.
    Undecided,
    /// The time limit ended the search.
    TimeLimit,
}

/// The search of one channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelReport {
    /// Channel name.
    pub name: String,
    /// Outcome.
    pub status: ChannelStatus,
    /// Samples fitted.
    pub samples: usize,
    /// Per-dimension degree caps used.
    pub degree_caps: Vec<usize>,
    /// Notes for the user (e.g. why a cap was applied).
    pub notes: Vec<String>,
    /// Degenerate settings this channel's data makes suspect (a tolerance
    /// wider than the values' spread, zero-width relative segments, fewer
    /// samples than coefficients); empty when none. The command line prints
    /// them as `warning:` lines on standard error.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// The chosen split, if any.
    pub best: Option<SplitResult>,
    /// Numerator coefficients of the chosen split (in the basis' term order).
    pub p_coeffs: Vec<f64>,
    /// Denominator coefficients of the chosen split.
    pub q_coeffs: Vec<f64>,
    /// Tolerance of the chosen fit (the smallest feasible one in min-dt mode).
    pub dt: f64,
    /// Every size probed, in the order probed.
    pub sizes: Vec<SizeReport>,
    /// Sizes with no feasible split and at least one undecided split.
    pub undecided_sizes: Vec<usize>,
    /// The outlier budget in force, as a count of this channel's samples
    /// (0: none; [`super::FitSettings::max_outliers`]).
    #[serde(default)]
    pub outlier_budget: usize,
    /// With an outlier budget: the samples the fit leaves outside their
    /// segments (at most the budget; the guarantee holds on all others),
    /// in file order. Empty otherwise.
    #[serde(default)]
    pub outliers: Vec<Outlier>,
    /// QPs solved in all.
    pub qps: usize,
    /// Wall time in seconds.
    pub seconds: f64,
    /// The term families of this report's search (of the chosen fit, with
    /// a term-family search that found one).
    #[serde(default)]
    pub terms: TermPair,
    /// With a term-family search ([`FitSettings::term_search`]): each
    /// family's outcome, in the order searched. Empty otherwise.
    #[serde(default)]
    pub families: Vec<FamilyOutcome>,
    /// With [`FitSettings::prune`]: the terms removed from the search's
    /// answer, in order (the chosen fit is the last one's). Empty otherwise.
    #[serde(default)]
    pub pruned: Vec<PrunedTerm>,
}

/// Which polynomial a pruned term belonged to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// The numerator `P`.
    Numerator,
    /// The denominator `Q`.
    Denominator,
}

/// One term that pruning removed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrunedTerm {
    /// Its polynomial.
    pub side: Side,
    /// Its multi-index.
    pub index: Vec<u32>,
    /// Its share of the polynomial in the fit it was dropped from.
    pub share: f64,
    /// Its place in that step's ranking by share (0: the smallest).
    pub rank: usize,
    /// The size after dropping it.
    pub n: usize,
    /// L2 error of the fit without it.
    pub l2: f64,
}

/// One term family's search, with a term-family search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FamilyOutcome {
    /// The families of `P` and `Q`.
    pub terms: TermPair,
    /// Its label, e.g. `"total degree"` (coordinates named).
    pub label: String,
    /// How its search ended.
    pub status: ChannelStatus,
    /// Largest size it was allowed: a later family searches only up to the
    /// best size found before it (it must beat that size, or tie it with a
    /// lower L2).
    pub max_coeffs: usize,
    /// The size and split of its fit, if any.
    pub split: Option<(usize, usize)>,
    /// Its fit's L2 error, if any.
    pub l2: Option<f64>,
    /// Whether it is the one kept.
    pub chosen: bool,
    /// Wall time of its search in seconds.
    pub seconds: f64,
}

/// A sample that a fit with an outlier budget leaves outside its segment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outlier {
    /// 1-based line of the sample in its data file (0 when not read from a file).
    pub line: usize,
    /// Index of the sample among the channel's selected samples.
    pub index: usize,
    /// Coordinates in the fitting parametrization.
    pub x: Vec<f64>,
    /// Measured value.
    pub value: f64,
    /// The fit's value there.
    pub fit: f64,
    /// Segment `[lo, hi]` of the sample.
    pub segment: [f64; 2],
    /// Distance from the fit's value to the segment (> 0).
    pub distance: f64,
}

/// Result of [`fit`](super::fit): per-channel reports and, when every channel was
/// fitted and verified, the model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitReport {
    /// Settings used.
    pub settings: FitSettings,
    /// Data source.
    pub source: String,
    /// Per channel.
    pub channels: Vec<ChannelReport>,
    /// Post-fit verification of the assembled model (absent without a model).
    pub verification: Option<Verification>,
    /// The model (absent unless every channel was fitted and verified, or,
    /// with [`FitSettings::partial`](super::settings::FitSettings::partial),
    /// at least one was: then it holds the fitted channels only).
    #[serde(skip)]
    pub model: Option<Model>,
    /// Channels left out of a partial model (names), empty otherwise.
    #[serde(default)]
    pub missing_channels: Vec<String>,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// Independent check of a model against every selected sample, through the
/// same evaluator a renderer uses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verification {
    /// Samples checked per channel.
    pub samples: usize,
    /// Samples outside their segments, all channels, not counting the
    /// excluded outliers.
    pub outside: usize,
    /// Samples left out of the check as the outliers of a fit with an
    /// outlier budget (all channels); their errors are not in `linf`/`l2`.
    #[serde(default)]
    pub excluded: usize,
    /// Smallest `Q / sum |b|` on the verification grid over the channels.
    pub q_min_rel: f64,
    /// Per channel, the certificate that `Q > 0` on the whole domain box.
    pub positivity: Vec<Positivity>,
    /// Per channel, the certificate that the numerator `P >= 0` on the
    /// whole domain box, so that `f = c P / Q >= 0` there (required of fits
    /// with positive segments, the default; see [`Verification::passes`]).
    #[serde(default)]
    pub nonnegativity: Vec<Positivity>,
    /// Per channel Linf (over the samples not excluded).
    pub linf: Vec<f64>,
    /// Per channel L2 (RMS, over the samples not excluded).
    pub l2: Vec<f64>,
}

impl Verification {
    /// Whether the model passed: every sample inside its segment, `Q`
    /// above [`super::tolerances::POLE_MIN_REL`] of its coefficient sum on
    /// the grid and proven positive on the box, and, when `nonneg` (the
    /// fit's segments were positive), `P >= 0` proven on the box.
    pub fn passes(&self, nonneg: bool) -> bool {
        self.outside == 0
            && self.q_min_rel >= super::tolerances::POLE_MIN_REL
            && self.positivity.iter().all(|p| p.is_proven())
            && (!nonneg || self.nonnegativity.iter().all(|p| p.is_proven()))
    }
}
