//! The fitting engine: from selected samples to a verified rational model.
//!
//! The steps, in the order [`fit`] runs them (`docs/method.md` has the maths):
//!
//! | step | file | what |
//! |---|---|---|
//! | settings | [`settings`] | plain settings structs with defaults, `validate()` once at the entry |
//! | selection | `select.rs` | [`select`]: samples kept, in the fitting parametrization; degree caps; segments `[lo, hi]` |
//! | preparation | [`prepared`] | [`Prepared`]: domain box, prefactor and basis at every sample and on the pole grids |
//! | one split | [`split`] | [`fit_split`]: the vertical-segment QP on a growing active set, checked exactly after every solve |
//! | solver | `qp.rs` (private) | the only file that talks to Clarabel: max-margin LP and min-norm QP on unit rows |
//! | positivity | [`poles`] | [`poles::certify`]: branch-and-bound proof that `Q > 0` on the whole box |
//! | search | `search.rs` | splits of a size in parallel; minimal count (gallop and bisection), fixed size, smallest tolerance |
//! | verification | `verify.rs` | [`verify`]: the assembled model through the renderer's evaluator, against every sample; [`data_warnings`]: data outside the model's box or in another unit |
//! | entry | `pipeline.rs` | [`fit`]: the steps above per channel, then model assembly and verification |
//! | outcomes | `outcome.rs`, `progress.rs` | report types and statuses ([`FitReport`], [`SizeVerdict`], ...), progress events |
//!
//! Thresholds that decide verdicts are in [`tolerances`]. Files here import
//! only siblings, `crate::data`, `crate::error` and the evaluator crate.

mod dual_qp;
mod l2;
mod outcome;
mod pipeline;
pub mod poles;
pub mod prepared;
mod progress;
pub mod prune;
mod qp;
mod search;
mod select;
pub mod settings;
pub mod sparse;
pub mod split;
pub mod tolerances;
mod verify;

pub use outcome::{
    ChannelReport, ChannelStatus, FamilyOutcome, FitReport, Outlier, SizeReport, SizeVerdict, Verification,
};
pub use pipeline::fit;
pub use prepared::{grid_points, Prepared, TermLists};
pub use progress::{NoProgress, Progress, ProgressEvent};
pub use select::{distinct_per_dim, noise_widths, segments, select, Selected};
pub use settings::{
    DegreeCaps, FitSettings, NoiseWidth, Objective, OutlierBudget, Pruning, QpSettings, SearchMode, Selection,
    SparseTerms, TermPair, Tolerance, ToleranceKind, MAX_NOISE_NEIGHBOURS,
};
pub use split::{fit_split, Deadline, SplitResult, SplitStatus, WarmStart};
pub use tolerances::{DEFAULT_CELL_BUDGET, MAX_EVAL_CONDITION, POLE_MARGIN, POLE_MIN_REL, SAMPLE_MARGIN};
pub use verify::{data_warnings, model_values, outlier_masks, verify, verify_excluding};
