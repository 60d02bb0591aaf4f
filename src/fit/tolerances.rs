//! The engine's numerical tolerances and budgets, each with where its value
//! comes from. Every other file of the engine takes them from here, so that
//! the thresholds a verdict depends on are read in one place.

/// Normalised margin of the sample rows (`delta` of method.md section 5).
/// Any positive value gives the same feasibility verdict (the constraints
/// are a cone); 1 keeps coefficients of order one for order-one data.
pub const SAMPLE_MARGIN: f64 = 1.0;

/// Normalised margin of the pole-grid rows, same scale as [`SAMPLE_MARGIN`].
pub const POLE_MARGIN: f64 = 1.0;

/// Normalised margin of the numerator rows `P(g) >= m |B_p(g)|` that keep
/// `f >= 0` between the samples (with positive segments). A sample of value
/// 0 has the segment `[0, dt]`, relative width 1, so its lower row already
/// demands `P >= SAMPLE_MARGIN |B_p|` there: the grid rows ask no more of
/// `P` than a zero-valued sample would.
pub const NONNEG_MARGIN: f64 = 1.0;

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

/// Factor on [`DEFAULT_CELL_BUDGET`] (or `pole_cells`) for the second try
/// of a positivity certificate whose budget ran out without a witness
/// ([`super::poles::certify`]). Sum-factorised cells (2026-12-17) made a
/// cell about 5x cheaper, so a certificate that needs the retry costs
/// about 1.8 passes of the certificate before that change (0.2 + 1.6);
/// one that does not, 0.2. With 8x, the yellow dense split 4/61 (N = 65,
/// dt 1.0), which had ended `PoleUnproven`, is proven.
pub const CERTIFY_RETRY: usize = 8;

/// Points in all of one grid over the domain box (the verification grid,
/// the pole grids): 1e6 points hold 24 MB of coordinates in 3-D and take
/// about 0.1 s to evaluate at 50 terms. `--verify-grid 1000` used to
/// allocate 24 GB and abort, and `eval` of a valid 6-D model tried 25^6
/// points (11.7 GB). Fit settings beyond it are an error
/// ([`super::FitSettings::validate`]); [`super::verify`] thins its grid to
/// fit it, so a model of any dimension verifies within memory.
pub const MAX_GRID_POINTS: usize = 1_000_000;

/// Points of the coarse pole grid, each an LP row from the first round:
/// 343 by default (7^3); 20,000 rows of 100 variables are about 16 MB per
/// solve and several seconds per interior-point solve.
pub const MAX_POLE_GRID_POINTS: usize = 20_000;

/// Most worker threads accepted: far above any machine the engine runs on,
/// and low enough that the pool is not the first thing to fail
/// (`--threads 10000` failed only after 47 s of reading and preparing).
pub const MAX_THREADS: usize = 1024;

/// Points per dimension, at most `m`, such that a `dim`-D tensor grid stays
/// within `budget` points (and at least 2, the box corners).
pub fn grid_within(dim: usize, m: usize, budget: usize) -> usize {
    // k^dim <= budget needs k <= budget: start there, not at a huge m.
    let mut k = m.min(budget).max(2);
    while k > 2 && k.checked_pow(dim as u32).is_none_or(|t| t > budget) {
        k -= 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_are_thinned_to_the_budget() {
        assert_eq!(grid_within(3, 25, MAX_GRID_POINTS), 25);
        assert_eq!(grid_within(6, 25, MAX_GRID_POINTS), 10);
        assert_eq!(grid_within(3, 1000, MAX_GRID_POINTS), 100);
        assert_eq!(grid_within(64, 25, MAX_GRID_POINTS), 2);
        assert_eq!(grid_within(3, usize::MAX, MAX_POLE_GRID_POINTS), 27);
    }
}
