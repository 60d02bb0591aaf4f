//! The coefficient-count search, the smallest-tolerance search, and the fit
//! report.
//!
//! # Minimal count
//! Feasibility is monotone in `N = np + nq`: a feasible `(np, nq)` padded
//! with one zero coefficient is feasible for `(np + 1, nq)` and
//! `(np, nq + 1)` (the constraints are a cone, so margins rescale). The
//! search therefore gallops upwards from `min_coeffs` (steps 1, 2, 4, ...,
//! at most 16)
//! until a size is feasible, then bisects between the largest size found
//! not feasible and the smallest feasible one. At every size probed, all
//! splits `np = 1 .. N-1` run in parallel; a split dominated by a split
//! already certified infeasible (`np' <= np`, `nq' <= nq`) is marked
//! infeasible without a solve. The best split of the answer is the one of
//! smallest L2, ties broken by Linf, then by `np`: a total order, so the
//! answer does not depend on the thread count.
//!
//! A size with no feasible split but some undecided ones is reported as
//! undecided, never as infeasible.
//!
//! # Smallest tolerance
//! For a fixed `N`, feasibility is monotone in `dt` (wider segments relax
//! every row). The search brackets the smallest feasible `dt` by halving or
//! doubling from the requested `dt`, then bisects to the requested relative
//! precision.
use super::outcome::{SizeReport, SizeVerdict};
use super::prepared::Prepared;
use super::progress::{NoProgress, Progress, ProgressEvent};
use super::settings::FitSettings;
use super::settings::{Objective, Tolerance};
use super::split::{
    best_l2, fit_split, fit_split_until, polish_l2_steps, probe_l2, Deadline, L2Polish, L2Steps, SplitResult,
    SplitStatus, Steps, WarmStart,
};
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Instant;

/// What one search of one channel probed, and which size answered it.
pub(crate) struct Searched {
    /// Every size probed, in the order probed.
    pub sizes: Vec<SizeReport>,
    /// Index into `sizes` of the answer (a feasible size), if any.
    pub best: Option<usize>,
    /// Tolerance of the answer (the requested one except in min-dt mode).
    pub dt: f64,
}

/// What the searches share: settings, the split thread pool, progress and
/// the deadline of the whole fit.
pub(crate) struct Ctx<'a> {
    pub s: &'a FitSettings,
    pub pool: &'a rayon::ThreadPool,
    pub progress: &'a dyn Progress,
    pub deadline: Deadline,
    pub channel: usize,
    /// Set: the search no longer needs this context's work, whose splits
    /// stop at their next round (work done ahead of need, see
    /// [`Ctx::recheck_below`]). `None` everywhere else.
    pub give_up: Option<&'a AtomicBool>,
}

/// The feasible splits of `report`, as `(np, nq)`.
fn feasible_splits(report: &SizeReport) -> Vec<(usize, usize)> {
    report.splits.iter().filter(|r| r.status == SplitStatus::Feasible).map(|r| (r.np, r.nq)).collect()
}

/// Which size of `sizes` the bisection takes next if the size `n` turns
/// out feasible: the largest size below `n` not known feasible, if it is
/// `n - 1` (else the bisection probes sizes between them first).
fn next_below(sizes: &[SizeReport], n: usize) -> Option<usize> {
    let lo = sizes.iter().filter(|r| r.n < n && r.verdict != SizeVerdict::Feasible).map(|r| r.n).max()?;
    sizes.iter().rposition(|r| r.n == lo && r.n + 1 == n)
}

/// A size's pruned splits solved ahead of need ([`Ctx::solve_pruned`] on
/// a copy of `sizes[index]`, with no progress events), for the
/// bisection's next round.
struct Ahead {
    index: usize,
    report: SizeReport,
    /// How many pruned splits it solved (at least 1).
    todo: usize,
    feasible: bool,
}

/// Mutable references to two different entries `i != j` of `v`.
fn two_mut<T>(v: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    assert_ne!(i, j, "two_mut needs two different entries");
    if i < j {
        let (a, b) = v.split_at_mut(j);
        (&mut a[i], &mut b[0])
    } else {
        let (a, b) = v.split_at_mut(i);
        (&mut b[0], &mut a[j])
    }
}

/// The verdict over one size's splits: feasible if any is, infeasible only
/// if every one is certified so, undecided otherwise.
fn size_verdict(results: &[SplitResult]) -> SizeVerdict {
    if results.iter().any(|r| r.status == SplitStatus::Feasible) {
        SizeVerdict::Feasible
    } else if !results.is_empty() && results.iter().all(|r| r.status == SplitStatus::Infeasible) {
        SizeVerdict::Infeasible
    } else {
        SizeVerdict::Undecided
    }
}

/// Adds `other`'s solver counts and time to `r`'s.
fn add_counts(r: &mut SplitResult, other: &SplitResult) {
    r.qps += other.qps;
    r.iterations += other.iterations;
    r.rounds += other.rounds;
    r.seconds += other.seconds;
}

/// True for a split marked infeasible by dominance pruning, without a
/// solve of its own (0 QPs).
fn pruned(r: &SplitResult) -> bool {
    r.status == SplitStatus::Infeasible && r.qps == 0
}

/// Splits of one size form batches of this many, in priority order (most
/// balanced `np / nq` first). A split is seeded only from a split of an
/// earlier batch ([`Board::warm_for`]), which is what lets a batch's
/// splits start together; a constant, not the thread count, so that every
/// result is the same with 1 thread and with N. 8 lets 2-8 cores start at
/// once; larger batches would seed more splits from farther neighbours or
/// from none.
const SPLIT_BATCH: usize = 8;

/// Feasible splits of a size that get Gauss-Newton steps after every
/// feasible split had its Sanathanan-Koerner steps: those with the lowest
/// L2. GN steps on all 38 feasible splits of `--coeffs 48` at dt 1.0 on
/// the yellow dense retro half took the run from 58 s to 96 s (L2 0.1104 ->
/// 0.1079); the answer is one split, and the SK ranking is a good guess of
/// which.
pub(crate) const GN_CANDIDATES: usize = 2;

/// Feasible splits of a size that get the full Sanathanan-Koerner steps:
/// those with the lowest L2 after [`super::split::SK_PROBE_STEPS`] of them.
/// With full SK steps on all 38 feasible splits, `--coeffs 48` at dt 1.0
/// on the yellow dense retro half took 44 s against 26 s with min-norm
/// (2026-12-18); with the probe and 6 candidates it took 37 s, and its
/// best fit had L2 0.1058 instead of 0.1060.
pub(crate) const SK_CANDIDATES: usize = 6;

/// Splits of a size that get the full best-L2 search ([`Ctx::most_accurate`]):
/// those with the lowest L2 after the probe's Sanathanan-Koerner steps
/// from `Q = 1` ([`probe_l2`]). See docs/benchmarks.md, "best L2 of a size".
pub(crate) const BEST_L2_CANDIDATES: usize = 8;

/// Largest step of the gallop. A size costs more the larger it is, and each
/// size seeds the next one's splits: on the yellow dense retro half at
/// dt 0.5 the uncapped gallop probed N = 65 seeded from 33 (79 s) and then
/// 100 (71 s), the capped one 49 (8 s), 65 seeded from 49 (22 s) and 81
/// (8 s). See docs/method.md section 7.
const GALLOP_MAX_STEP: usize = 16;

/// How much of a size to solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum SizeMode {
    /// Every split: the best one is wanted.
    Full,
    /// Until the verdict is known: stop after the first batch with a
    /// feasible split (an infeasible verdict needs every split anyway).
    Verdict,
}

/// A feasible split's L2 probe ([`Ctx::probe`]): the probed copy of its
/// result (whose `np` names the split), and the polish state to go on from.
type Probed<'p> = (SplitResult, Option<L2Polish<'p>>);

/// One task of [`Ctx::run_splits`]: decide split `j` of the list, seeded
/// from the warm start given (none: from the previous size's, if any), or
/// probe a finished feasible split (a copy of its result).
enum Task {
    Decide(usize, Option<WarmStart>),
    Probe(Box<SplitResult>),
}

/// Whether split `j` of a [`Ctx::run_splits`] list is dropped, with
/// `first` the lowest index of a feasible split in the list and
/// `done_feasible` whether the results given in advance hold one: in
/// [`SizeMode::Verdict`], the splits after the first feasible one, and, if
/// a feasible split was in hand, every batch after the first (a
/// batch-by-batch run stops after the first batch that ends with a
/// feasible split in hand).
fn dropped(mode: SizeMode, first: usize, done_feasible: bool, j: usize) -> bool {
    mode == SizeMode::Verdict && (first < j || (done_feasible && j >= SPLIT_BATCH))
}

/// The shared state of the workers of [`Ctx::run_splits`]: the list of
/// splits (`splits`, after the results given in advance, `done`) and
/// where each stands.
///
/// Workers wait on `changed` inside the pool's threads. That is safe
/// because every worker is one of the scope's tasks and a split's fit runs
/// no pool work of its own: a waiting worker holds up no job it would
/// have to run. It waits only for a split that another worker is fitting,
/// which needs nothing from the pool to finish. This holds too when a
/// board runs beside other pool work ([`Ctx::recheck_below`]'s join): a
/// worker taken up by a thread inside that join delays the join's frame,
/// never the board.
struct Board<'b, 'p> {
    splits: &'b [(usize, usize)],
    done: &'b [SplitResult],
    mode: SizeMode,
    /// Whether feasible splits are probed for the L2 polish (only in
    /// [`SizeMode::Full`], where every split is kept).
    probing: bool,
    /// Whether the results given in advance hold a feasible split.
    done_feasible: bool,
    /// The lowest index of a feasible split decided so far (`usize::MAX`:
    /// none), read without the lock by the splits' cancellation checks.
    first_feasible: AtomicUsize,
    /// Set when a task panicked: the workers stop taking tasks, the splits
    /// being fitted stop at their next round, and the pool's scope hands
    /// the panic on.
    failed: AtomicBool,
    state: Mutex<BoardState<'p>>,
    changed: Condvar,
}

/// Where one split of a [`Board`] stands.
enum Slot {
    /// No worker took it yet.
    Waiting,
    /// A worker is deciding it.
    Running,
    /// Decided: its result, or `None` if it was dropped before it ran.
    Done(Option<Box<SplitResult>>),
}

/// What [`Board`] guards.
struct BoardState<'p> {
    /// Per split of the list.
    slots: Vec<Slot>,
    /// Feasible splits to probe, in the order they were decided.
    to_probe: VecDeque<Box<SplitResult>>,
    probed: Vec<Probed<'p>>,
    /// Tasks being run.
    running: usize,
}

/// Held while a worker runs a task of a [`Board`]: if the task unwinds, the
/// board is marked failed and the waiting workers wake, so that none waits
/// for a decision that will never come.
struct TaskGuard<'g, 'b, 'p>(&'g Board<'b, 'p>);

impl Drop for TaskGuard<'_, '_, '_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            // Under the lock, so that no worker misses the wake-up between
            // its check and its wait.
            let _s = self.0.lock();
            self.0.failed.store(true, Ordering::Relaxed);
            self.0.changed.notify_all();
        }
    }
}

impl<'b, 'p> Board<'b, 'p> {
    /// `probing` applies in [`SizeMode::Full`] only.
    fn new(splits: &'b [(usize, usize)], done: &'b [SplitResult], mode: SizeMode, probing: bool) -> Self {
        let probing = probing && mode == SizeMode::Full;
        let feasible = |r: &&SplitResult| r.status == SplitStatus::Feasible;
        let to_probe =
            if probing { done.iter().filter(feasible).map(|r| Box::new(r.clone())).collect() } else { VecDeque::new() };
        Board {
            splits,
            done,
            mode,
            probing,
            done_feasible: done.iter().any(|r| feasible(&r)),
            first_feasible: AtomicUsize::new(usize::MAX),
            failed: AtomicBool::new(false),
            state: Mutex::new(BoardState {
                slots: splits.iter().map(|_| Slot::Waiting).collect(),
                to_probe,
                probed: vec![],
                running: 0,
            }),
            changed: Condvar::new(),
        }
    }

    /// Whether split `j` is dropped by what is known now ([`dropped`]).
    fn dropped(&self, j: usize) -> bool {
        dropped(self.mode, self.first_feasible.load(Ordering::Relaxed), self.done_feasible, j)
    }

    /// Whether the fit of split `j` should stop at its next round: it is
    /// dropped, or a task panicked.
    fn cancelled(&self, j: usize) -> bool {
        self.dropped(j) || self.failed.load(Ordering::Relaxed)
    }

    /// Workers worth starting, with `threads` in the pool: no more than
    /// there are tasks at the start.
    fn workers(&self, threads: usize) -> usize {
        threads.min(self.splits.len() + self.lock().to_probe.len()).max(1)
    }

    fn lock(&self) -> MutexGuard<'_, BoardState<'p>> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The warm start of split `j` once it is settled: that of the nearest
    /// split (by `np`, ties to the smaller) with a working set among `done`
    /// and the splits of earlier batches, which is what a batch-by-batch
    /// run picks once those batches have ended; `Some(None)` if there is none
    /// (the previous size's is used then), `None` while a split nearer
    /// than the one found is still undecided. A split of an earlier batch
    /// that was dropped counts as without a working set: `j` is then
    /// dropped too, as its index is larger.
    fn warm_for<'a>(&'a self, s: &'a BoardState, j: usize) -> Option<Option<WarmStart>> {
        let np = self.splits[j].0;
        // Per candidate: its `np`, and `None` while it is undecided, else
        // its working set if it has one.
        let warm = |r: &'a SplitResult| Some(Some(&r.warm).filter(|w| !w.is_empty()));
        let mut near: Vec<(usize, Option<Option<&WarmStart>>)> = self.done.iter().map(|r| (r.np, warm(r))).collect();
        for i in 0..j - j % SPLIT_BATCH {
            let w = match &s.slots[i] {
                Slot::Waiting | Slot::Running => None,
                Slot::Done(r) => r.as_deref().map_or(Some(None), warm),
            };
            near.push((self.splits[i].0, w));
        }
        near.sort_by_key(|&(n, _)| (n.abs_diff(np), n));
        for (_, w) in near {
            match w {
                None => return None,
                Some(Some(w)) => return Some(Some(w.clone())),
                Some(None) => {}
            }
        }
        Some(None)
    }

    /// The next task, waiting while every remaining one waits for a task
    /// being run; `None` when nothing is left (or a task panicked). Splits
    /// come first, in priority order (the search's critical path), then
    /// probes.
    fn next(&self) -> Option<Task> {
        let mut s = self.lock();
        loop {
            if self.failed.load(Ordering::Relaxed) {
                return None;
            }
            let ready = (0..self.splits.len()).filter(|&j| matches!(s.slots[j], Slot::Waiting)).find_map(|j| {
                if self.dropped(j) {
                    Some((j, None))
                } else {
                    self.warm_for(&s, j).map(|w| (j, w))
                }
            });
            if let Some((j, warm)) = ready {
                s.slots[j] = Slot::Running;
                s.running += 1;
                return Some(Task::Decide(j, warm));
            }
            if let Some(r) = s.to_probe.pop_front() {
                s.running += 1;
                return Some(Task::Probe(r));
            }
            if s.running == 0 {
                return None;
            }
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// Records the decision of split `j` and wakes the waiting workers.
    fn decided(&self, j: usize, r: Option<SplitResult>) {
        let mut s = self.lock();
        if let Some(r) = r.as_ref().filter(|r| r.status == SplitStatus::Feasible) {
            self.first_feasible.fetch_min(j, Ordering::Relaxed);
            if self.probing {
                s.to_probe.push_back(Box::new(r.clone()));
            }
        }
        s.slots[j] = Slot::Done(r.map(Box::new));
        self.release(s);
    }

    /// Records a probe and wakes the waiting workers.
    fn probed(&self, p: Probed<'p>) {
        let mut s = self.lock();
        s.probed.push(p);
        self.release(s);
    }

    fn release(&self, mut s: MutexGuard<'_, BoardState<'p>>) {
        s.running -= 1;
        drop(s);
        self.changed.notify_all();
    }

    /// The results of the list kept, in list order, and the probes.
    fn into_results(self) -> (Vec<SplitResult>, Vec<Probed<'p>>) {
        let first = self.first_feasible.load(Ordering::Relaxed);
        let (mode, done_feasible) = (self.mode, self.done_feasible);
        let s = self.state.into_inner().unwrap_or_else(|e| e.into_inner());
        let mut kept = vec![];
        for (j, slot) in s.slots.into_iter().enumerate() {
            if !dropped(mode, first, done_feasible, j) {
                match slot {
                    Slot::Done(Some(r)) => kept.push(*r),
                    _ => unreachable!("a split before the first feasible one is never dropped"),
                }
            }
        }
        (kept, s.probed)
    }
}

/// The numerator size of the best split of the last feasible size probed.
fn np_ref(sizes: &[SizeReport]) -> Option<usize> {
    sizes.iter().rev().find(|r| r.verdict == SizeVerdict::Feasible).and_then(|r| r.best()).map(|b| b.np)
}

/// The splits `(np, n - np)` the prepared basis allows, in the order they
/// are tried: nearest to `np_ref` first when a feasible split of another
/// size is known (the numerator size a material needs changes little from
/// size to size: the yellow dense file's feasible splits had np 53 at
/// N = 77, 53-56 at N = 82), else most balanced first; ties to the
/// smaller `np`.
fn split_order(n: usize, (kp, kq): (usize, usize), np_ref: Option<usize>) -> Vec<(usize, usize)> {
    let mut splits: Vec<(usize, usize)> =
        (1..n).map(|np| (np, n - np)).filter(|&(np, nq)| np <= kp && nq <= kq).collect();
    match np_ref {
        Some(r) => splits.sort_by_key(|&(np, _)| (np.abs_diff(r), np)),
        None => splits.sort_by_key(|&(np, nq)| (np.abs_diff(nq), np)),
    }
    splits
}

/// The working set of the split of `prev` (the previous size's or
/// tolerance's) nearest to `np` that has one (ties: the smaller `np`): the
/// seed of a split that no split of its own size can seed
/// ([`Board::warm_for`]).
fn nearest_prev(np: usize, prev: &[SplitResult]) -> Option<&WarmStart> {
    prev.iter().filter(|r| !r.warm.is_empty()).min_by_key(|r| (r.np.abs_diff(np), r.np)).map(|r| &r.warm)
}

impl Ctx<'_> {
    /// Runs the splits of size `n` (skipping those dominated by a certified
    /// infeasible split in `known_infeasible`), in batches of
    /// [`SPLIT_BATCH`], in the order of [`split_order`] with the best
    /// numerator size of the last feasible size in `earlier` (the sizes or
    /// tolerances probed so far), each split seeded with the working set of
    /// the nearest finished split of an earlier batch of this size, else of
    /// the last of `earlier`.
    /// With [`SizeMode::Verdict`] it stops at the first feasible split;
    /// [`Ctx::complete`] runs the rest later if that size turns out to be
    /// the answer.
    pub fn size(
        &self,
        prep: &Prepared,
        n: usize,
        dt: f64,
        known_infeasible: &mut Vec<(usize, usize)>,
        earlier: &[SizeReport],
        mode: SizeMode,
    ) -> SizeReport {
        self.size_probing(prep, n, dt, known_infeasible, earlier, mode, None)
    }

    /// [`Ctx::size`]; with `probes`, the L2 probe of every feasible split
    /// too ([`Ctx::run_splits`]), for [`Ctx::polish_probed`].
    #[allow(clippy::too_many_arguments)]
    fn size_probing<'p>(
        &self,
        prep: &'p Prepared,
        n: usize,
        dt: f64,
        known_infeasible: &mut Vec<(usize, usize)>,
        earlier: &[SizeReport],
        mode: SizeMode,
        probes: Option<&mut Vec<Probed<'p>>>,
    ) -> SizeReport {
        let start = Instant::now();
        let prev = earlier.last().map_or(&[][..], |r| &r.splits[..]);
        let splits = split_order(n, (prep.kp(), prep.kq()), np_ref(earlier));
        self.progress.event(ProgressEvent::SizeStarted { channel: self.channel, n, dt, splits: splits.len() });
        let known = known_infeasible.clone();
        let mut results = self.run_splits(prep, &splits, vec![], &known, prev, mode, probes);
        results.sort_by_key(|r| r.np);
        for r in &results {
            if r.status == SplitStatus::Infeasible && !pruned(r) {
                known_infeasible.push((r.np, r.nq));
            }
        }
        let verdict = size_verdict(&results);
        self.progress.event(ProgressEvent::SizeDone { n, verdict });
        SizeReport { n, dt, verdict, splits: results, seconds: start.elapsed().as_secs_f64() }
    }

    /// Solves the splits of `report`'s size that a [`SizeMode::Verdict`]
    /// run left out, so that its best split is the best of all.
    pub fn complete(&self, prep: &Prepared, report: &mut SizeReport, known_infeasible: &[(usize, usize)]) {
        let start = Instant::now();
        let todo: Vec<(usize, usize)> = split_order(report.n, (prep.kp(), prep.kq()), None)
            .into_iter()
            .filter(|&(np, _)| !report.splits.iter().any(|r| r.np == np))
            .collect();
        if todo.is_empty() {
            return;
        }
        let done = std::mem::take(&mut report.splits);
        let mut results = self.run_splits(prep, &todo, done, known_infeasible, &[], SizeMode::Full, None);
        results.sort_by_key(|r| r.np);
        report.verdict = size_verdict(&results);
        report.splits = results;
        report.seconds += start.elapsed().as_secs_f64();
    }

    /// Solves the splits of `report` that dominance pruning marked
    /// infeasible without a solve (0 QPs), in verdict mode, and returns
    /// true if the size turns out feasible.
    ///
    /// A certificate proves "no fit with a relative margin above its
    /// `proof_margin`" (`docs/method.md` section 5), and a pruned split
    /// inherits its dominating split's claim, so a split pruned by a weak
    /// certificate may still have a fit of smaller margin. The size just
    /// below the answer is the one whose verdict makes the answer minimal,
    /// so its pruned splits get a solve of their own: on the yellow dense
    /// retro half at dt 0.5 every split of N = 68 had been pruned from
    /// N = 69's certificates (proof margins 2e-6 to 2e-5), where an earlier
    /// build had found a fit at N = 68 with margin 4.5e-9.
    fn solve_pruned(&self, prep: &Prepared, report: &mut SizeReport) -> bool {
        let todo: Vec<(usize, usize)> = report.splits.iter().filter(|r| pruned(r)).map(|r| (r.np, r.nq)).collect();
        if todo.is_empty() {
            return false;
        }
        let start = self.reopen(report, todo.len());
        let solved: Vec<SplitResult> = std::mem::take(&mut report.splits).into_iter().filter(|r| !pruned(r)).collect();
        let mut order = split_order(report.n, (prep.kp(), prep.kq()), None);
        order.retain(|sp| todo.contains(sp));
        let mut results = self.run_splits(prep, &order, solved, &[], &[], SizeMode::Verdict, None);
        let feasible = results.iter().any(|r| r.status == SplitStatus::Feasible);
        // A pruned split's own solve replaces its dominance claim only if it
        // decided (a time or round limit proves less than the claim did).
        results.retain(|r| {
            !todo.contains(&(r.np, r.nq))
                || r.status == SplitStatus::Feasible
                || (r.status == SplitStatus::Infeasible && !pruned(r))
        });
        // If the size is now the answer, `complete` runs the splits left
        // out; otherwise they keep their pruned verdict.
        if !feasible {
            for &(np, nq) in &todo {
                if !results.iter().any(|r| r.np == np) {
                    results.push(SplitResult::empty(np, nq, SplitStatus::Infeasible));
                }
            }
        }
        results.sort_by_key(|r| r.np);
        report.splits = results;
        self.reclose(report, start)
    }

    /// The recheck below the answer (`sizes[j]`, size `h`) of the size
    /// `sizes[i]` (`h - 1`, whose pruned splits are solved already):
    /// returns whether the size below is now feasible, and the pruned
    /// splits of the next size down if they were solved ahead.
    ///
    /// The splits below the answer's feasible splits known so far are
    /// rechecked while the answer is completed: a cold recheck depends on
    /// nothing the completion changes, and it is often one long split that
    /// leaves the other cores idle. Once the completion is done, the next
    /// size down (`h - 2`, if probed) has its pruned splits solved, which
    /// the bisection's next round needs first if the recheck finds a fit;
    /// they too depend on nothing else. If the recheck ends without one,
    /// that solve is given up (its splits stop at their next round) and
    /// dropped. Then the splits below the feasible splits the completion
    /// added are rechecked; if only they give a fit, the next round solves
    /// the next size's pruned splits itself. If the recheck finds a fit,
    /// the size above is no longer the answer: its completion stops at its
    /// splits' next round and is dropped, however far it got (on the yellow
    /// dense retro half at dt 0.5 the 45 splits it would add to N = 65 took
    /// 3.9 s of the search's 41 s on one thread). See `docs/method.md`
    /// section 7.
    fn recheck_below(
        &self,
        prep: &Prepared,
        sizes: &mut [SizeReport],
        i: usize,
        j: usize,
        known_infeasible: &[(usize, usize)],
    ) -> (bool, Option<Ahead>) {
        let feasible_before = feasible_splits(&sizes[j]);
        // Only a size with pruned splits has anything to solve ahead.
        let next = next_below(sizes, sizes[i].n)
            .filter(|&k| sizes[k].splits.iter().any(pruned))
            .map(|k| (k, sizes[k].clone()));
        let give_up = AtomicBool::new(false);
        let quiet = Ctx { progress: &NoProgress, give_up: Some(&give_up), ..*self };
        // Set when the recheck finds a fit: the size above is then no longer
        // the answer, and its completion, no longer needed, stops.
        let superseded = AtomicBool::new(false);
        let completing = Ctx { give_up: Some(&superseded), ..*self };
        let (below, answer) = two_mut(sizes, i, j);
        let answer_before = answer.clone();
        let (early, solved) = self.pool.join(
            || {
                let found = self.recheck_cold(prep, below, &feasible_before, &[]);
                give_up.store(!found, Ordering::Relaxed);
                superseded.store(found, Ordering::Relaxed);
                found
            },
            || {
                completing.complete(prep, answer, known_infeasible);
                next.filter(|_| !give_up.load(Ordering::Relaxed)).and_then(|(k, mut report)| {
                    let todo = report.splits.iter().filter(|r| pruned(r)).count();
                    let feasible = quiet.solve_pruned(prep, &mut report);
                    // Given up while it ran: some splits stopped early.
                    (!give_up.load(Ordering::Relaxed)).then_some(Ahead { index: k, report, todo, feasible })
                })
            },
        );
        if early {
            // Whatever part of the completion ran is dropped, so that the
            // report is the same however far it got (with one thread it
            // never started): the size above keeps its verdict-mode splits.
            *answer = answer_before;
        }
        let above = feasible_splits(answer);
        let late = !early
            && !self.deadline.passed()
            && above.len() > feasible_before.len()
            && self.recheck_cold(prep, below, &above, &feasible_before);
        (early || late, solved)
    }

    /// Takes `ahead`'s solve of `report`'s pruned splits, announcing it as
    /// [`Ctx::solve_pruned`] would have; returns its verdict.
    fn adopt(&self, report: &mut SizeReport, ahead: Ahead) -> bool {
        *report = ahead.report;
        let (n, dt) = (report.n, report.dt);
        self.progress.event(ProgressEvent::SizeStarted { channel: self.channel, n, dt, splits: ahead.todo });
        self.progress.event(ProgressEvent::SizeDone { n, verdict: report.verdict });
        ahead.feasible
    }

    /// Solves once more, from a cold start (no warm rows), the splits of
    /// `report` certified infeasible that are one term short of a feasible
    /// split of the next size (`above`: `(np + 1, nq)` or `(np, nq + 1)`)
    /// and not of one in `rechecked` (whose splits an earlier call
    /// rechecked), and returns true if the size is now feasible (a feasible
    /// split replaces its certificate in `report`).
    ///
    /// `report` is the size just below the answer. Next to the minimal size
    /// a split can have fits of margin 1e-8 while its certificate, proving
    /// "no fit above `proof_margin`", reaches only 1e-6 to 1e-5: which of
    /// the two a solve ends with depends on its path, and above all on the
    /// rows it starts from. On the yellow dense retro half (light-view,
    /// Legendre, separable, dt 1.0) the split 7/16 of N = 23 was certified
    /// in one round from its neighbour's rows (proof margin 4.7e-6), and
    /// from a cold start it ends with a verified fit of margin 7.3e-8. The
    /// splits a feasible split contains are where such fits are likely, and
    /// there are at most two per feasible split known, so the second opinion
    /// costs a split or two.
    fn recheck_cold(
        &self,
        prep: &Prepared,
        report: &mut SizeReport,
        above: &[(usize, usize)],
        rechecked: &[(usize, usize)],
    ) -> bool {
        let within = |r: &SplitResult, set: &[(usize, usize)]| {
            set.iter().any(|&f| f == (r.np + 1, r.nq) || f == (r.np, r.nq + 1))
        };
        let todo: Vec<(usize, usize)> = report
            .splits
            .iter()
            .filter(|r| r.status == SplitStatus::Infeasible && !pruned(r) && within(r, above) && !within(r, rechecked))
            .map(|r| (r.np, r.nq))
            .collect();
        if todo.is_empty() {
            return report.verdict == SizeVerdict::Feasible;
        }
        let start = self.reopen(report, todo.len());
        let cold: Vec<SplitResult> = self.pool.install(|| {
            todo.par_iter()
                .map(|&(np, nq)| {
                    let r = fit_split_until(prep, np, nq, &self.s.qp, self.deadline, None, &|| false);
                    self.progress.event(ProgressEvent::SplitDone);
                    r
                })
                .collect()
        });
        for r in cold.into_iter().filter(|r| r.status == SplitStatus::Feasible) {
            if let Some(old) = report.splits.iter_mut().find(|o| o.np == r.np) {
                *old = r;
            }
        }
        self.reclose(report, start)
    }

    /// Announces more solves of `report`'s size (`splits` of them) and
    /// returns when they started.
    fn reopen(&self, report: &SizeReport, splits: usize) -> Instant {
        self.progress.event(ProgressEvent::SizeStarted { channel: self.channel, n: report.n, dt: report.dt, splits });
        Instant::now()
    }

    /// After more solves of `report`'s size begun at `start`: its verdict
    /// from its splits, its time, the progress event; true if feasible.
    fn reclose(&self, report: &mut SizeReport, start: Instant) -> bool {
        report.verdict = size_verdict(&report.splits);
        report.seconds += start.elapsed().as_secs_f64();
        self.progress.event(ProgressEvent::SizeDone { n: report.n, verdict: report.verdict });
        report.verdict == SizeVerdict::Feasible
    }

    /// With [`Objective::L2`]: the least-squares fit inside the band for
    /// every feasible split of `splits` (in parallel; each is independent,
    /// so the result does not depend on the thread count). A probe of
    /// [`super::split::SK_PROBE_STEPS`] Sanathanan-Koerner steps for all,
    /// full SK steps for the [`SK_CANDIDATES`] with the lowest L2 after the
    /// probe, from where it stopped ([`L2Polish`]; the others keep the
    /// probe's fit), then Gauss-Newton steps for
    /// the [`GN_CANDIDATES`] with the lowest L2 after those (ties by `np`).
    pub fn polish(&self, prep: &Prepared, splits: &mut [SplitResult]) {
        self.polish_probed(prep, splits, vec![]);
    }

    /// [`Ctx::polish`] with some feasible splits' probes already run
    /// (`probed`, by [`Ctx::run_splits`] while the size's later splits were
    /// being decided); the others are probed here. A probe is the first
    /// step of the full SK steps, which go on from its state, so the fits
    /// are the same however the probes were scheduled.
    fn polish_probed<'p>(&self, prep: &'p Prepared, splits: &mut [SplitResult], mut probed: Vec<Probed<'p>>) {
        if self.s.qp.objective != Objective::L2 {
            return;
        }
        let (qs, deadline) = (&self.s.qp, self.deadline);
        let lowest = |splits: &[SplitResult], k: usize| {
            let mut best: Vec<usize> =
                (0..splits.len()).filter(|&i| splits[i].status == SplitStatus::Feasible).collect();
            best.sort_by(|&a, &b| splits[a].l2.total_cmp(&splits[b].l2).then(splits[a].np.cmp(&splits[b].np)));
            best.truncate(k);
            best
        };
        // Probe: one SK step on a copy of each feasible split, to rank them;
        // the best (all, if at most SK_CANDIDATES) go on from where their
        // probe stopped, the others keep the probe's fit.
        let feasible: Vec<usize> = (0..splits.len()).filter(|&i| splits[i].status == SplitStatus::Feasible).collect();
        let missing: Vec<usize> =
            feasible.iter().copied().filter(|&i| !probed.iter().any(|p| p.0.np == splits[i].np)).collect();
        let more: Vec<Probed<'p>> =
            self.pool.install(|| missing.par_iter().map(|&i| self.probe(prep, &splits[i])).collect());
        probed.extend(more);
        probed.retain(|p| feasible.iter().any(|&i| splits[i].np == p.0.np));
        probed.sort_by_key(|p| p.0.np);
        let (mut probes, mut states): (Vec<SplitResult>, Vec<Option<L2Polish>>) = probed.into_iter().unzip();
        let best = lowest(&probes, SK_CANDIDATES);
        for (j, state) in states.iter_mut().enumerate() {
            if !best.contains(&j) {
                *state = None;
            }
        }
        self.pool.install(|| {
            probes.par_iter_mut().zip(states.par_iter_mut()).for_each(|(r, state)| {
                if let Some(s) = state.as_mut() {
                    s.run(r, qs, deadline, L2Steps::SanathanKoerner);
                }
            });
        });
        drop(states);
        for probe in probes {
            if let Some(r) = splits.iter_mut().find(|r| r.np == probe.np) {
                *r = probe;
            }
        }
        let best = lowest(splits, GN_CANDIDATES);
        self.polish_some(prep, splits, &best, L2Steps::GaussNewton);
    }

    /// The L2 probe of the feasible split `r`: a copy polished with
    /// [`L2Steps::SanathanKoernerProbe`], and the state to go on from.
    fn probe<'p>(&self, prep: &'p Prepared, r: &SplitResult) -> Probed<'p> {
        let (qs, deadline) = (&self.s.qp, self.deadline);
        let mut copy = r.clone();
        let mut state = L2Polish::new(prep, &copy, qs, L2Steps::SanathanKoernerProbe);
        if let Some(s) = state.as_mut() {
            s.run(&mut copy, qs, deadline, L2Steps::SanathanKoernerProbe);
        }
        (copy, state)
    }

    /// `steps` of the L2 polish on the splits `which` of `splits`, in parallel.
    fn polish_some(&self, prep: &Prepared, splits: &mut [SplitResult], which: &[usize], steps: L2Steps) {
        let (qs, deadline) = (&self.s.qp, self.deadline);
        self.pool.install(|| {
            splits
                .par_iter_mut()
                .enumerate()
                .filter(|(i, _)| which.contains(i))
                .for_each(|(_, r)| polish_l2_steps(prep, r, qs, deadline, steps));
        });
    }

    /// The splits of [`Ctx::size`] in their [`SPLIT_BATCH`]es; `done` are
    /// results already in hand.
    ///
    /// What each split is given is fixed by the batches: the warm start of
    /// the nearest split finished in an earlier batch (or in `done`, else
    /// in `prev`, [`nearest_prev`]), and in [`SizeMode::Verdict`] whether
    /// it is kept: the splits after the first feasible one in priority
    /// order are dropped (and abandoned at their next round), and so are
    /// all but the first batch's when `done` holds a feasible split. That
    /// is what a batch-by-batch run keeps. But a split does not wait for
    /// its whole batch to end, only for the splits it may be seeded from
    /// ([`Board::warm_for`]): the workers take the first split whose seed
    /// is settled, so one long split no longer holds the next batch back
    /// (on the yellow dense 47 splits of `N = 48` at dt 1.0 the split 5/43
    /// ran 3.6 s at the end of its batch while the other core idled).
    ///
    /// With `probes` (in [`SizeMode::Full`], where every split is solved
    /// and then polished): each feasible split is probed for the L2
    /// polish ([`Ctx::probe`]) when a worker has no split to decide. A
    /// probe reads only its own split's result, so what it gives does not
    /// depend on when it runs.
    #[allow(clippy::too_many_arguments)]
    fn run_splits<'p>(
        &self,
        prep: &'p Prepared,
        splits: &[(usize, usize)],
        done: Vec<SplitResult>,
        known: &[(usize, usize)],
        prev: &[SplitResult],
        mode: SizeMode,
        probes: Option<&mut Vec<Probed<'p>>>,
    ) -> Vec<SplitResult> {
        let probing = probes.is_some() && self.s.qp.objective == Objective::L2;
        let board = Board::new(splits, &done, mode, probing);
        let workers = board.workers(self.pool.current_num_threads());
        self.pool.scope(|scope| {
            for _ in 0..workers {
                scope.spawn(|_| self.work(prep, &board, known, prev));
            }
        });
        let (kept, probed) = board.into_results();
        if let Some(out) = probes {
            out.extend(probed);
        }
        let mut results = done;
        results.extend(kept);
        results
    }

    /// One worker of [`Ctx::run_splits`]: takes tasks from `board` until
    /// none is left.
    fn work<'p>(&self, prep: &'p Prepared, board: &Board<'_, 'p>, known: &[(usize, usize)], prev: &[SplitResult]) {
        let dominated = |np: usize, nq: usize| known.iter().any(|&(a, b)| np <= a && nq <= b);
        while let Some(task) = board.next() {
            let _guard = TaskGuard(board);
            match task {
                Task::Probe(r) => {
                    board.probed(self.probe(prep, &r));
                }
                Task::Decide(j, warm) => {
                    let (np, nq) = board.splits[j];
                    let r = if board.dropped(j) {
                        None
                    } else if self.given_up() {
                        // The work is no longer needed: not started.
                        Some(SplitResult::empty(np, nq, SplitStatus::TimeLimit))
                    } else if dominated(np, nq) {
                        // Implied by a certified infeasible split that dominates it.
                        Some(SplitResult::empty(np, nq, SplitStatus::Infeasible))
                    } else {
                        let warm = warm.as_ref().or_else(|| nearest_prev(np, prev));
                        let cancelled = || board.cancelled(j) || self.given_up();
                        Some(fit_split_until(prep, np, nq, &self.s.qp, self.deadline, warm, &cancelled))
                    };
                    self.progress.event(ProgressEvent::SplitDone);
                    board.decided(j, r);
                }
            }
        }
    }

    /// True once this context's work is no longer needed ([`Ctx::give_up`]).
    fn given_up(&self) -> bool {
        self.give_up.is_some_and(|g| g.load(Ordering::Relaxed))
    }

    /// One given split (`SearchMode::Split`); with the L2 objective its
    /// most accurate fit ([`Ctx::most_accurate`]).
    pub fn one_split(&self, prep: &Prepared, np: usize, nq: usize) -> Searched {
        let dt = self.s.tolerance.dt;
        let start = Instant::now();
        let mut r = if dt.is_finite() {
            let mut r = fit_split(prep, np, nq, &self.s.qp, self.deadline, None);
            self.polish(prep, std::slice::from_mut(&mut r));
            r
        } else {
            SplitResult::empty(np, nq, SplitStatus::Unproven)
        };
        self.most_accurate(prep, std::slice::from_mut(&mut r));
        let verdict = size_verdict(std::slice::from_ref(&r));
        let feasible = verdict == SizeVerdict::Feasible;
        let seconds = start.elapsed().as_secs_f64();
        let sizes = vec![SizeReport { n: np + nq, dt, verdict, seconds, splits: vec![r] }];
        Searched { sizes, best: feasible.then_some(0), dt }
    }

    /// Every split of one size (`SearchMode::Fixed`): each decided at the
    /// tolerance and the feasible ones polished, then, with the L2
    /// objective, each one's most accurate fit ([`Ctx::most_accurate`]).
    /// Without a tolerance (`dt` infinite) there is nothing to decide, and
    /// the most accurate fit of every split is the whole job.
    pub fn fixed(&self, prep: &Prepared, n: usize) -> Searched {
        let dt = self.s.tolerance.dt;
        let mut r = if dt.is_finite() {
            let mut probes = vec![];
            let mut r = self.size_probing(prep, n, dt, &mut vec![], &[], SizeMode::Full, Some(&mut probes));
            self.polish_probed(prep, &mut r.splits, probes);
            r
        } else {
            let mut splits: Vec<SplitResult> = split_order(n, (prep.kp(), prep.kq()), None)
                .into_iter()
                .map(|(np, nq)| SplitResult::empty(np, nq, SplitStatus::Unproven))
                .collect();
            splits.sort_by_key(|r| r.np);
            SizeReport { n, dt, verdict: SizeVerdict::Undecided, splits, seconds: 0.0 }
        };
        let start = Instant::now();
        if self.s.qp.objective == Objective::L2 && prep.max_outliers == 0 {
            let open = r.splits.iter().filter(|r| r.status != SplitStatus::Infeasible).count();
            let splits = open.min(BEST_L2_CANDIDATES);
            self.progress.event(ProgressEvent::SizeStarted { channel: self.channel, n, dt, splits });
            self.most_accurate(prep, &mut r.splits);
            r.verdict = size_verdict(&r.splits);
            self.progress.event(ProgressEvent::SizeDone { n, verdict: r.verdict });
        }
        r.seconds += start.elapsed().as_secs_f64();
        let feasible = r.verdict == SizeVerdict::Feasible;
        Searched { sizes: vec![r], best: feasible.then_some(0), dt }
    }

    /// With the L2 objective, the most accurate fit of each split of
    /// `splits` that is not certified infeasible ([`best_l2`], from `Q = 1`,
    /// inside the segments where the tolerance is finite), in parallel. It
    /// replaces a split's result when it is verified with a lower L2 (or
    /// the result is not feasible); the solver counts and time of both add
    /// up. Each split's fit depends only on the split, so the answer is the
    /// same with any thread count. This is what makes the L2 of a size
    /// fall, not rise, as its tolerance loosens: the band polish starts
    /// from the max-margin point, which a loose band puts far from the data
    /// (docs/method.md section 5b).
    fn most_accurate(&self, prep: &Prepared, splits: &mut [SplitResult]) {
        // With an outlier budget a split's L2 is over the samples it keeps,
        // which the best-L2 search (over every sample) does not choose.
        if self.s.qp.objective != Objective::L2 || prep.max_outliers > 0 {
            return;
        }
        let (qs, deadline) = (&self.s.qp, self.deadline);
        // With a finite tolerance, the same channel without one: each split's
        // fit without the cap comes first (`split::best_l2`).
        let free = self.s.tolerance.dt.is_finite().then(|| {
            let mut free = prep.clone();
            let none = Tolerance { dt: f64::INFINITY, ..self.s.tolerance.clone() };
            (free.lo, free.hi) = prep.y.iter().map(|&y| none.segment(y)).map(|[l, h]| (l, h)).unzip();
            free
        });
        let open: Vec<usize> = (0..splits.len()).filter(|&i| splits[i].status != SplitStatus::Infeasible).collect();
        // Every split's probe, then the full search for the best of them.
        // With no more open splits than candidates (`--np`, small sizes)
        // every one gets the full search, and a probe would only repeat its
        // first steps: the search from `Q = 1` takes the probe's steps in
        // the same order (the same points, the same switch to Gauss-Newton),
        // so its best fit is never worse than the probe's.
        // A candidate's full search goes on from its probe's state
        // (`split::probe_l2`), which it would otherwise recompute.
        let mut states: Vec<Option<Steps>> = vec![];
        let (probes, mut todo): (Vec<SplitResult>, Vec<usize>) = if open.len() <= BEST_L2_CANDIDATES {
            (vec![], open.clone())
        } else {
            let probed: Vec<(SplitResult, Option<Steps>)> = self.pool.install(|| {
                open.par_iter()
                    .map(|&i| probe_l2(prep, free.as_ref(), splits[i].np, splits[i].nq, qs, deadline))
                    .collect()
            });
            let probes: Vec<SplitResult>;
            (probes, states) = probed.into_iter().unzip();
            let mut ranked: Vec<usize> =
                (0..open.len()).filter(|&j| probes[j].status == SplitStatus::Feasible).collect();
            ranked.sort_by(|&a, &b| probes[a].l2.total_cmp(&probes[b].l2).then(probes[a].np.cmp(&probes[b].np)));
            ranked.truncate(BEST_L2_CANDIDATES);
            let todo = ranked.iter().map(|&j| open[j]).collect();
            (probes, todo)
        };
        todo.sort_unstable();
        // Each candidate with its probe's state (none without probes).
        let jobs: Vec<(usize, Option<Steps>)> = todo
            .iter()
            .map(|&i| {
                let st = open.binary_search(&i).ok().and_then(|j| states.get_mut(j)).and_then(Option::take);
                (i, st)
            })
            .collect();
        drop(states);
        for (j, p) in probes.into_iter().enumerate() {
            let r = &mut splits[open[j]];
            if free.is_none() && r.qps == 0 {
                // No tolerance: the probe's verified fit is the split's
                // result unless its full search does better.
                *r = p;
            } else {
                add_counts(r, &p);
            }
        }
        let found: Vec<SplitResult> = self.pool.install(|| {
            jobs.into_par_iter()
                .map(|(i, st)| {
                    let r =
                        best_l2(prep, free.as_ref(), Some(&splits[i]), splits[i].np, splits[i].nq, qs, deadline, st);
                    self.progress.event(ProgressEvent::SplitDone);
                    r
                })
                .collect()
        });
        for (&i, mut b) in todo.iter().zip(found) {
            let r = &mut splits[i];
            let better = b.status == SplitStatus::Feasible && (r.status != SplitStatus::Feasible || b.l2 < r.l2);
            if better {
                add_counts(&mut b, r);
                *r = b;
            } else {
                add_counts(r, &b);
            }
        }
    }

    /// The smallest feasible size (`SearchMode::MinCoeffs`): gallop upwards
    /// from `min_coeffs`, then bisect between the largest size known not
    /// feasible and the smallest feasible one.
    pub fn min_coeffs(&self, prep: &Prepared) -> Searched {
        let s = self.s;
        let dt = s.tolerance.dt;
        let mut sizes = vec![];
        let mut known = vec![];
        let top = s.max_coeffs.min(prep.kp() + prep.kq());
        let mut lo_bad = s.min_coeffs - 1; // largest size known not feasible
        let mut hi_ok: Option<usize> = None;
        let mut step = 1;
        let mut n = s.min_coeffs;
        // Gallop.
        while n <= top && !self.deadline.passed() {
            let r = self.size(prep, n, dt, &mut known, &sizes, SizeMode::Verdict);
            let ok = r.verdict == SizeVerdict::Feasible;
            sizes.push(r);
            if ok {
                hi_ok = Some(n);
                break;
            }
            lo_bad = n;
            if n == top {
                break;
            }
            n = (n + step).min(top);
            step = (step * 2).min(GALLOP_MAX_STEP);
        }
        // Bisect.
        let mut best = None;
        // The next size's pruned splits, solved ahead (see below).
        let mut ahead: Option<Ahead> = None;
        if let Some(mut h) = hi_ok {
            loop {
                while h - lo_bad > 1 && !self.deadline.passed() {
                    let mid = lo_bad + (h - lo_bad) / 2;
                    let r = self.size(prep, mid, dt, &mut known, &sizes, SizeMode::Verdict);
                    let ok = r.verdict == SizeVerdict::Feasible;
                    sizes.push(r);
                    if ok {
                        h = mid;
                    } else {
                        lo_bad = mid;
                    }
                }
                // The size just below the answer: solve the splits that
                // dominance marked infeasible without a solve; failing
                // that, complete the answer and solve again, cold, the
                // splits one term short of one of its feasible splits.
                let Some(i) = sizes.iter().rposition(|r| r.n == lo_bad && r.n + 1 == h) else { break };
                if self.deadline.passed() {
                    break;
                }
                let feasible = match ahead.take() {
                    Some(a) if a.index == i => self.adopt(&mut sizes[i], a),
                    _ => self.solve_pruned(prep, &mut sizes[i]),
                };
                if !feasible {
                    let Some(j) = sizes.iter().position(|r| r.n == h && r.verdict == SizeVerdict::Feasible) else {
                        break;
                    };
                    let (found, next) = self.recheck_below(prep, &mut sizes, i, j, &known);
                    ahead = next;
                    if !found {
                        break;
                    }
                }
                // A certificate that a split's own fit now refutes no longer
                // prunes the splits it dominates.
                known.retain(|&k| {
                    !sizes[i].splits.iter().any(|r| r.status == SplitStatus::Feasible && (r.np, r.nq) == k)
                });
                h = lo_bad;
                lo_bad = sizes
                    .iter()
                    .filter(|r| r.n < h && r.verdict != SizeVerdict::Feasible)
                    .map(|r| r.n)
                    .max()
                    .unwrap_or(s.min_coeffs - 1);
            }
            best = sizes.iter().position(|r: &SizeReport| r.n == h && r.verdict == SizeVerdict::Feasible);
            if let Some(i) = best {
                // The answer: every split, for the best one.
                self.complete(prep, &mut sizes[i], &known);
                self.polish(prep, &mut sizes[i].splits);
            }
        }
        Searched { sizes, best, dt }
    }

    /// The smallest feasible tolerance at `n` coefficients
    /// (`SearchMode::MinDt`, `MinDtSplit`): bracket by halving or doubling
    /// the requested `dt`, then bisect to `dt_precision`. `segments(dt)`
    /// gives the segments at a tolerance; on return `prep` holds those of
    /// the answer (or of the last probe when none was feasible).
    pub fn min_dt(&self, prep: &mut Prepared, n: usize, segments: impl Fn(f64) -> (Vec<f64>, Vec<f64>)) -> Searched {
        let s = self.s;
        let mut sizes = vec![];
        // Certified infeasible splits hold at one dt only: a fresh list per probe.
        let probe = |prep: &mut Prepared, dt: f64, sizes: &mut Vec<SizeReport>| {
            (prep.lo, prep.hi) = segments(dt);
            let r = self.size(prep, n, dt, &mut vec![], sizes, SizeMode::Verdict);
            let ok = r.verdict == SizeVerdict::Feasible;
            sizes.push(r);
            ok
        };
        let mut good: Option<f64> = None;
        let mut bad: Option<f64> = None;
        let mut dt = s.tolerance.dt;
        for _ in 0..40 {
            if self.deadline.passed() {
                break;
            }
            if probe(prep, dt, &mut sizes) {
                good = Some(dt);
                if bad.is_some() {
                    break;
                }
                dt *= 0.5;
            } else {
                bad = Some(dt);
                if good.is_some() {
                    break;
                }
                dt *= 2.0;
            }
        }
        if let (Some(mut g), Some(mut b)) = (good, bad) {
            while (g - b).abs() > s.dt_precision * g && !self.deadline.passed() {
                let mid = 0.5 * (g + b);
                if probe(prep, mid, &mut sizes) {
                    g = mid;
                } else {
                    b = mid;
                }
            }
            good = Some(g);
        }
        match good {
            Some(g) => {
                (prep.lo, prep.hi) = segments(g);
                let best = sizes.iter().rposition(|r| r.dt == g && r.verdict == SizeVerdict::Feasible);
                if let Some(i) = best {
                    self.complete(prep, &mut sizes[i], &[]);
                    self.polish(prep, &mut sizes[i].splits);
                }
                Searched { sizes, best, dt: g }
            }
            None => Searched { sizes, best: None, dt: s.tolerance.dt },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_order_prefers_balance_then_the_reference_numerator() {
        let n = |v: Vec<(usize, usize)>| v.into_iter().map(|(np, _)| np).collect::<Vec<_>>();
        assert_eq!(n(split_order(6, (10, 10), None)), vec![3, 2, 4, 1, 5]);
        assert_eq!(n(split_order(6, (10, 10), Some(5))), vec![5, 4, 3, 2, 1]);
        // Limited by the prepared terms: np <= 3 and nq <= 3.
        assert_eq!(split_order(6, (3, 3), Some(1)), vec![(3, 3)]);
        assert!(split_order(10, (12, 12), Some(40)).iter().all(|&(np, nq)| np + nq == 10));
        assert_eq!(split_order(10, (12, 12), Some(40))[0], (9, 1));
    }

    fn size(n: usize, verdict: SizeVerdict) -> SizeReport {
        SizeReport { n, dt: 0.5, verdict, splits: vec![], seconds: 0.0 }
    }

    #[test]
    fn the_size_solved_ahead_is_the_one_the_bisection_takes_next() {
        use SizeVerdict::{Feasible, Infeasible, Undecided};
        let sizes = |v: &[(usize, SizeVerdict)]| v.iter().map(|&(n, v)| size(n, v)).collect::<Vec<_>>();
        // A gallop to 33, then the bisection 25, 21, 23, 24: the answer is
        // 24 and 23 is rechecked. If 23 turns feasible, the next round
        // bisects between 21 and 23 first: nothing to solve ahead.
        let gap = sizes(&[(17, Infeasible), (33, Feasible), (25, Feasible), (21, Infeasible), (23, Infeasible)]);
        assert_eq!(next_below(&gap, 23), None);
        // The bisection 25, 21, 23, 22: the answer is 23 and 22 is
        // rechecked. If 22 turns feasible, 21 (index 3) is next.
        let mut next = sizes(&[(17, Infeasible), (33, Feasible), (25, Feasible), (21, Infeasible), (23, Feasible)]);
        next.push(size(22, Infeasible));
        assert_eq!(next_below(&next, 22), Some(3));
        // An undecided size is not feasible either.
        next[3].verdict = Undecided;
        assert_eq!(next_below(&next, 22), Some(3));
        // Below the smallest size probed there is nothing.
        assert_eq!(next_below(&next, 17), None);
        let mut v = vec![1, 2, 3];
        let (a, b) = two_mut(&mut v, 2, 0);
        std::mem::swap(a, b);
        assert_eq!(v, vec![3, 2, 1]);
        let (a, b) = two_mut(&mut v, 0, 1);
        *a += 10;
        *b += 20;
        assert_eq!(v, vec![13, 22, 1]);
    }

    /// A decided split `np / 10 - np` whose working set names sample `np`
    /// (`seeds`) or is empty.
    fn decided(np: usize, seeds: bool) -> SplitResult {
        let mut r = SplitResult::empty(np, 10 - np, SplitStatus::Infeasible);
        if seeds {
            r.warm = WarmStart::of_samples(vec![(np, true)]);
        }
        r
    }

    #[test]
    fn a_split_waits_only_for_the_splits_it_may_be_seeded_from() {
        // Ten splits: the first batch (8) has no seed to wait for; split 8
        // (np 9) of the second batch is seeded from the nearest decided
        // split of the first batch with a working set.
        let splits: Vec<(usize, usize)> = (1..=10).map(|np| (np, 11 - np)).collect();
        let board = Board::new(&splits, &[], SizeMode::Full, false);
        let mut s = board.lock();
        assert!((0..SPLIT_BATCH).all(|j| board.warm_for(&s, j) == Some(None)));
        assert_eq!(board.warm_for(&s, 8), None, "np 8 is not decided yet");
        let first_batch = |s: &mut BoardState| {
            for j in 0..SPLIT_BATCH {
                s.slots[j] = Slot::Done(Some(Box::new(decided(j + 1, j != 7))));
            }
        };
        first_batch(&mut s);
        // np 8 has no working set: np 7 (ties go to the smaller np).
        assert_eq!(board.warm_for(&s, 8), Some(Some(WarmStart::of_samples(vec![(7, true)]))));
        s.slots[6] = Slot::Running;
        assert_eq!(board.warm_for(&s, 8), None, "np 7 is being decided");
        // A result given in advance that is nearer wins.
        let given = [decided(9, true)];
        let board = Board::new(&splits, &given, SizeMode::Full, false);
        let mut s = board.lock();
        first_batch(&mut s);
        assert_eq!(board.warm_for(&s, 9), Some(Some(WarmStart::of_samples(vec![(9, true)]))));
    }

    #[test]
    fn a_verdict_run_drops_what_a_batch_by_batch_run_drops() {
        assert!(!dropped(SizeMode::Full, 0, true, 20));
        // After the first feasible split, in any batch.
        assert!(!dropped(SizeMode::Verdict, 3, false, 3));
        assert!(dropped(SizeMode::Verdict, 3, false, 4));
        assert!(dropped(SizeMode::Verdict, 3, false, SPLIT_BATCH + 1));
        // With a feasible split in hand, the first batch runs, up to its
        // own first feasible split.
        assert!(!dropped(SizeMode::Verdict, usize::MAX, true, SPLIT_BATCH - 1));
        assert!(dropped(SizeMode::Verdict, usize::MAX, true, SPLIT_BATCH));
        assert!(dropped(SizeMode::Verdict, 2, true, 5));
    }

    #[test]
    fn one_worker_takes_the_splits_in_order_then_the_probes() {
        let splits: Vec<(usize, usize)> = (1..=10).map(|np| (np, 11 - np)).collect();
        let board = Board::new(&splits, &[], SizeMode::Full, true);
        let mut order = vec![];
        while let Some(task) = board.next() {
            match task {
                Task::Decide(j, _) => {
                    order.push(j);
                    let mut r = decided(j + 1, true);
                    r.status = if j % 3 == 0 { SplitStatus::Feasible } else { SplitStatus::Infeasible };
                    board.decided(j, Some(r));
                }
                Task::Probe(r) => {
                    order.push(100 + r.np);
                    board.probed((*r, None));
                }
            }
        }
        // The probes of the feasible splits (j = 0, 3, 6, 9) wait for
        // every split to be decided.
        assert_eq!(order, vec![0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 101, 104, 107, 110]);
        let (kept, probed) = board.into_results();
        assert_eq!(kept.iter().map(|r| r.np).collect::<Vec<_>>(), (1..=10).collect::<Vec<_>>());
        assert_eq!(probed.len(), 4);
    }
}
