//! The engine's numerical tolerances and budgets, each with where its value
//! comes from. Every other file of the engine takes them from here, so that
//! the thresholds a verdict depends on are read in one place.

/// Normalised margin of the sample rows (`delta` of method.md section 5).
/// Any positive value gives the same feasibility verdict (the constraints
/// are a cone); 1 keeps coefficients of order one for order-one data.
pub const SAMPLE_MARGIN: f64 = 1.0;

/// Normalised margin of the pole-grid rows, same scale as [`SAMPLE_MARGIN`].
pub const POLE_MARGIN: f64 = 1.0;

/// After a solve, `Q` on the verification grid must exceed this fraction of
/// `sum |b_k|` (an upper bound of `|Q|` on the box): "bounded away from 0",
/// so that a rounding-level `Q` is never accepted as positive. 1e-9 leaves
/// six orders of magnitude above double rounding of a 100-term sum.
pub const POLE_MIN_REL: f64 = 1e-9;

/// Largest accepted evaluation condition number of a fit (see
/// [`super::SplitResult::eval_condition`]): the factor by which the P and Q sums
/// amplify rounding into `f`, relative to `max(|f|, segment width)`. At
/// 1e10, double precision (1.1e-16 per operation) still leaves about six
/// significant digits of the segment's room; beyond it a fit that passes
/// verification here could fail under another evaluation order, FMA use or
/// an `f32` shader. Such fits get [`super::SplitStatus::IllConditioned`] (high
/// monomial degrees are the usual cause).
pub const MAX_EVAL_CONDITION: f64 = 1e10;

/// Cells examined at most by one positivity certificate
/// ([`super::poles::certify`]). Each costs `prod (d_j + 1)` evaluations of
/// `Q` (147 for degrees (2, 6, 6)) and a small transform.
pub const DEFAULT_CELL_BUDGET: usize = 20_000;
