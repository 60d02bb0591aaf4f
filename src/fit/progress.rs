//! Progress events of a fit, for a progress bar or a log. The library never
//! prints; the command line turns these into a bar or lines.

use super::outcome::SizeVerdict;

/// Progress events, for a progress bar. The library never prints.
#[derive(Clone, Debug)]
pub enum ProgressEvent {
    /// A size is about to be tried with this many splits.
    SizeStarted {
        /// Channel index.
        channel: usize,
        /// Coefficient count.
        n: usize,
        /// Tolerance.
        dt: f64,
        /// Splits to try.
        splits: usize,
    },
    /// One split finished.
    SplitDone,
    /// A size finished.
    SizeDone {
        /// Coefficient count.
        n: usize,
        /// Verdict.
        verdict: SizeVerdict,
    },
    /// A comparison (`analysis::compare`) finished its `done`-th parametric
    /// model fit of `total` (in completion order; they run in parallel).
    ParametricDone {
        /// Fits finished so far, this one included.
        done: usize,
        /// Parametric fits in all.
        total: usize,
    },
    /// A comparison starts its rational fits in this parametrization; the
    /// size events that follow belong to it.
    RationalStarted {
        /// Fitting parametrization.
        param: ratbrdf_eval::Parametrization,
    },
}

/// Receives [`ProgressEvent`]s; called from worker threads.
pub trait Progress: Sync {
    /// One event.
    fn event(&self, e: ProgressEvent);
}

/// A [`Progress`] that ignores everything.
pub struct NoProgress;

impl Progress for NoProgress {
    fn event(&self, _: ProgressEvent) {}
}
