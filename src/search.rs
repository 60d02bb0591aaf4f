//! The coefficient-count search, the smallest-tolerance search, and the fit
//! report.
//!
//! # Minimal count
//! Feasibility is monotone in `N = np + nq`: a feasible `(np, nq)` padded
//! with one zero coefficient is feasible for `(np + 1, nq)` and
//! `(np, nq + 1)` (the constraints are a cone, so margins rescale). The
//! search therefore gallops upwards from `min_coeffs` (steps 1, 2, 4, ...)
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

use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::{fit_split, Deadline, Prepared, SplitResult, SplitStatus};
use crate::settings::{DegreeCaps, FitSettings, SearchMode};
use ratbrdf_eval::basis::{count_available, multi_indices, MAX_DEGREE};
use ratbrdf_eval::{Channel, ChannelStats, Model, Parametrization, Poly};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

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
    /// QPs solved in all.
    pub qps: usize,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// Result of [`fit`]: per-channel reports and, when every channel was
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
    /// The model (absent unless every channel was fitted and verified).
    #[serde(skip)]
    pub model: Option<Model>,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// Independent check of a model against every selected sample, through the
/// same evaluator a renderer uses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verification {
    /// Samples checked per channel.
    pub samples: usize,
    /// Samples outside their segments, all channels.
    pub outside: usize,
    /// Smallest `Q / sum |b|` on the verification grid over the channels.
    pub q_min_rel: f64,
    /// Per channel, the certificate that `Q > 0` on the whole domain box.
    pub positivity: Vec<crate::poles::Positivity>,
    /// Per channel Linf.
    pub linf: Vec<f64>,
    /// Per channel L2 (RMS).
    pub l2: Vec<f64>,
}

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

/// Selected samples of one dataset, in the fitting parametrization.
#[derive(Clone, Debug)]
pub struct Selected {
    /// Samples kept, in the fitting parametrization.
    pub data: Dataset,
    /// Index in the original dataset of each kept sample.
    pub original: Vec<usize>,
}

/// Applies the selection of `settings` and converts to the fitting parametrization.
pub fn select(data: &Dataset, s: &FitSettings) -> Result<Selected> {
    let native = if s.selection.retro_half { Some(data.to_param(Parametrization::Native)) } else { None };
    let fitp = data.to_param(s.parametrization);
    let dim = s.parametrization.dim();
    let keep: Vec<usize> = (0..data.len())
        .filter(|&i| {
            if let Some(nat) = &native {
                if nat.xi(i)[1] < 0.0 {
                    return false;
                }
            }
            let x = fitp.xi(i);
            let inside = |corner: &Option<Vec<f64>>, ge: bool| {
                corner.as_ref().is_none_or(|c| (0..dim).all(|j| if ge { x[j] >= c[j] } else { x[j] <= c[j] }))
            };
            inside(&s.selection.min, true) && inside(&s.selection.max, false)
        })
        .collect();
    if keep.is_empty() {
        return Err(Error::Data { path: data.source.clone(), msg: "the selection keeps no sample".into() });
    }
    let set: std::collections::HashSet<usize> = keep.iter().copied().collect();
    Ok(Selected { data: fitp.filter(|i| set.contains(&i)), original: keep })
}

/// Number of distinct values per dimension (values closer than 1e-9 of the
/// axis range count as one: the files round angles to 8 digits).
pub fn distinct_per_dim(data: &Dataset) -> Vec<usize> {
    let d = data.nin();
    (0..d)
        .map(|j| {
            let mut v: Vec<f64> = (0..data.len()).map(|i| data.xi(i)[j]).collect();
            v.sort_by(f64::total_cmp);
            let range = v.last().unwrap() - v[0];
            let eps = 1e-9 * range.max(1e-300);
            let mut count = 1;
            for w in v.windows(2) {
                if w[1] - w[0] > eps {
                    count += 1;
                }
            }
            count
        })
        .collect()
}

fn caps_for(sel: &Dataset, s: &FitSettings, notes: &mut Vec<String>) -> Vec<usize> {
    let distinct = distinct_per_dim(sel);
    let names = s.parametrization.coord_names();
    match &s.degree_caps {
        DegreeCaps::None => vec![MAX_DEGREE; sel.nin()],
        DegreeCaps::Manual(c) => c.clone(),
        DegreeCaps::Auto => distinct
            .iter()
            .enumerate()
            .map(|(j, &k)| {
                let cap = (k - 1).min(MAX_DEGREE);
                if cap < MAX_DEGREE {
                    notes.push(format!(
                        "degree in '{}' capped at {cap}: the samples take only {k} distinct values there",
                        names.get(j).copied().unwrap_or("?")
                    ));
                }
                cap
            })
            .collect(),
    }
}

/// Segments of channel `c` of the selected data.
fn segments(sel: &Dataset, c: usize, s: &FitSettings, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let n = sel.len();
    let mut lo = Vec::with_capacity(n);
    let mut hi = Vec::with_capacity(n);
    let tol = crate::settings::Tolerance { dt, ..s.tolerance.clone() };
    for i in 0..n {
        let [l, h] = match (&sel.bounds, s.tolerance.use_file_intervals) {
            // Intervals stored in the file are used as they are.
            (Some(b), true) => b[i * sel.nout + c],
            _ => tol.segment(sel.yi(i, c)),
        };
        lo.push(l);
        hi.push(h);
    }
    (lo, hi)
}

fn channel_name(data: &Dataset, c: usize) -> String {
    if data.nout == 3 {
        ["r", "g", "b"][c].to_string()
    } else {
        c.to_string()
    }
}

struct Ctx<'a> {
    s: &'a FitSettings,
    pool: rayon::ThreadPool,
    progress: &'a dyn Progress,
    deadline: Deadline,
    channel: usize,
}

impl Ctx<'_> {
    /// Runs every split of size `n` (skipping those dominated by a certified
    /// infeasible split in `known_infeasible`).
    fn size(&self, prep: &Prepared, n: usize, dt: f64, known_infeasible: &mut Vec<(usize, usize)>) -> SizeReport {
        let start = Instant::now();
        let k = prep.indices.len();
        let splits: Vec<(usize, usize)> =
            (1..n).map(|np| (np, n - np)).filter(|&(np, nq)| np <= k && nq <= k).collect();
        self.progress.event(ProgressEvent::SizeStarted { channel: self.channel, n, dt, splits: splits.len() });
        let dominated = |np: usize, nq: usize, known: &[(usize, usize)]| known.iter().any(|&(a, b)| np <= a && nq <= b);
        let known = known_infeasible.clone();
        let results: Vec<SplitResult> = self.pool.install(|| {
            splits
                .par_iter()
                .map(|&(np, nq)| {
                    // Implied by a certified infeasible split that dominates it.
                    let r = if dominated(np, nq, &known) {
                        SplitResult::empty(np, nq, SplitStatus::Infeasible)
                    } else {
                        fit_split(prep, np, nq, &self.s.qp, self.deadline)
                    };
                    self.progress.event(ProgressEvent::SplitDone);
                    r
                })
                .collect()
        });
        let mut results = results;
        results.sort_by_key(|r| r.np);
        for r in &results {
            if r.status == SplitStatus::Infeasible && r.qps > 0 {
                known_infeasible.push((r.np, r.nq));
            }
        }
        let verdict = if results.iter().any(|r| r.status == SplitStatus::Feasible) {
            SizeVerdict::Feasible
        } else if !results.is_empty() && results.iter().all(|r| r.status == SplitStatus::Infeasible) {
            SizeVerdict::Infeasible
        } else {
            SizeVerdict::Undecided
        };
        self.progress.event(ProgressEvent::SizeDone { n, verdict });
        SizeReport { n, dt, verdict, splits: results, seconds: start.elapsed().as_secs_f64() }
    }
}

/// Fits every channel of `data` as `settings` say, verifies the result and
/// returns the report (with the model when every channel was fitted).
///
/// `Err` only for invalid settings or unusable data; a size without fit, a
/// stalled solver or a time limit are statuses in the report.
pub fn fit(data: &Dataset, settings: &FitSettings, progress: &dyn Progress) -> Result<FitReport> {
    settings.validate()?;
    let start = Instant::now();
    if let SearchMode::MinDt(_) | SearchMode::MinDtSplit(_, _) = settings.mode {
        if data.bounds.is_some() && settings.tolerance.use_file_intervals {
            return Err(Error::Settings(
                "the smallest-tolerance search needs tolerance-derived segments; this file brings its own intervals (pass --ignore-file-intervals to use --min-dt)".into(),
            ));
        }
    }
    let sel = select(data, settings)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build()
        .map_err(|e| Error::Settings(format!("cannot start {} threads: {e}", settings.threads)))?;
    let deadline =
        Deadline((settings.time_limit > 0.0).then(|| start + std::time::Duration::from_secs_f64(settings.time_limit)));
    let mut ctx = Ctx { s: settings, pool, progress, deadline, channel: 0 };
    let dim = settings.parametrization.dim();
    let mut channels = vec![];
    let mut model_channels = vec![];
    let mut domain = None;
    for c in 0..sel.data.nout {
        ctx.channel = c;
        let cstart = Instant::now();
        let mut notes = vec![];
        let caps = caps_for(&sel.data, settings, &mut notes);
        let avail = count_available(dim, &caps, settings.separable);
        let max_n = match settings.mode {
            SearchMode::MinCoeffs => settings.max_coeffs,
            SearchMode::Fixed(n) | SearchMode::MinDt(n) => n,
            SearchMode::Split(np, nq) | SearchMode::MinDtSplit(np, nq) => np + nq,
        };
        let kmax = avail.min(max_n.saturating_sub(1)).max(1);
        if 2 * avail < max_n {
            notes.push(format!(
                "only {avail} basis terms exist under the degree caps: sizes above {} cannot be tried",
                2 * avail
            ));
        }
        let indices = multi_indices(dim, &caps, settings.separable, kmax).expect("kmax <= available");
        let (lo, hi) = segments(&sel.data, c, settings, settings.tolerance.dt);
        let y: Vec<f64> = (0..sel.data.len()).map(|i| sel.data.yi(i, c)).collect();
        let mut prep = Prepared::new(
            settings.parametrization,
            settings.basis,
            settings.prefactor,
            sel.data.x.clone(),
            y,
            lo,
            hi,
            caps.clone(),
            indices,
            &settings.qp,
        );
        let mut sizes = vec![];
        let mut known = vec![];
        let mut dt_used = settings.tolerance.dt;
        let mut best_size: Option<usize> = None; // index into sizes
        match settings.mode {
            SearchMode::Split(np, nq) => {
                let r = if np <= prep.indices.len() && nq <= prep.indices.len() {
                    fit_split(&prep, np, nq, &settings.qp, deadline)
                } else {
                    return Err(Error::Settings(format!(
                        "split {np}/{nq} needs more basis terms than the {avail} available"
                    )));
                };
                let verdict = match r.status {
                    SplitStatus::Feasible => SizeVerdict::Feasible,
                    SplitStatus::Infeasible => SizeVerdict::Infeasible,
                    _ => SizeVerdict::Undecided,
                };
                sizes.push(SizeReport { n: np + nq, dt: dt_used, verdict, seconds: r.seconds, splits: vec![r] });
                if verdict == SizeVerdict::Feasible {
                    best_size = Some(0);
                }
            }
            SearchMode::Fixed(n) => {
                let r = ctx.size(&prep, n, dt_used, &mut known);
                if r.verdict == SizeVerdict::Feasible {
                    best_size = Some(0);
                }
                sizes.push(r);
            }
            SearchMode::MinCoeffs => {
                let top = settings.max_coeffs.min(2 * prep.indices.len());
                let mut lo_bad = settings.min_coeffs - 1; // largest size known not feasible
                let mut hi_ok: Option<usize> = None;
                let mut step = 1;
                let mut n = settings.min_coeffs;
                // Gallop.
                while n <= top && !deadline.passed() {
                    let r = ctx.size(&prep, n, dt_used, &mut known);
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
                    step *= 2;
                }
                // Bisect.
                if let Some(mut h) = hi_ok {
                    while h - lo_bad > 1 && !deadline.passed() {
                        let mid = lo_bad + (h - lo_bad) / 2;
                        let r = ctx.size(&prep, mid, dt_used, &mut known);
                        let ok = r.verdict == SizeVerdict::Feasible;
                        sizes.push(r);
                        if ok {
                            h = mid;
                        } else {
                            lo_bad = mid;
                        }
                    }
                    best_size = sizes.iter().position(|r| r.n == h && r.verdict == SizeVerdict::Feasible);
                }
            }
            SearchMode::MinDt(_) | SearchMode::MinDtSplit(_, _) => {
                let n = max_n;
                let feasible_at = |ctx: &Ctx, prep: &mut Prepared, dt: f64, known: &mut Vec<(usize, usize)>| {
                    let (lo, hi) = segments(&sel.data, c, settings, dt);
                    prep.lo = lo;
                    prep.hi = hi;
                    ctx.size(prep, n, dt, known)
                };
                // `known` infeasible splits are only valid at one dt: reset per probe.
                let mut good: Option<f64> = None;
                let mut bad: Option<f64> = None;
                let mut dt = settings.tolerance.dt;
                for _ in 0..40 {
                    if deadline.passed() {
                        break;
                    }
                    let mut k = vec![];
                    let r = feasible_at(&ctx, &mut prep, dt, &mut k);
                    let ok = r.verdict == SizeVerdict::Feasible;
                    sizes.push(r);
                    if ok {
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
                    while (g - b).abs() > settings.dt_precision * g && !deadline.passed() {
                        let mid = 0.5 * (g + b);
                        let mut k = vec![];
                        let r = feasible_at(&ctx, &mut prep, mid, &mut k);
                        let ok = r.verdict == SizeVerdict::Feasible;
                        sizes.push(r);
                        if ok {
                            g = mid;
                        } else {
                            b = mid;
                        }
                    }
                    good = Some(g);
                }
                if let Some(g) = good {
                    dt_used = g;
                    best_size = sizes.iter().rposition(|r| r.dt == g && r.verdict == SizeVerdict::Feasible);
                    let (lo, hi) = segments(&sel.data, c, settings, g);
                    prep.lo = lo;
                    prep.hi = hi;
                }
            }
        }
        let best = best_size.and_then(|i| sizes[i].best().cloned());
        let ill: Vec<String> = sizes
            .iter()
            .flat_map(|sz| &sz.splits)
            .filter(|s| s.status == SplitStatus::IllConditioned)
            .map(|s| format!("{}/{} ({:.1e})", s.np, s.nq, s.eval_condition))
            .collect();
        if !ill.is_empty() {
            notes.push(format!(
                "{} split(s) fitted every sample but were rejected as ill-conditioned (evaluation condition above {:.0e}): {}{}",
                ill.len(),
                crate::fit::MAX_EVAL_CONDITION,
                ill.iter().take(8).cloned().collect::<Vec<_>>().join(", "),
                if settings.basis == ratbrdf_eval::Basis::Monomial { "; the Chebyshev basis is far better conditioned" } else { "" }
            ));
        }
        if deadline.passed() {
            notes.push(match &best {
                Some(b) => format!(
                    "time limit reached: N = {} is the smallest size found feasible, not proven minimal, and its best split is the best of the splits that finished",
                    b.np + b.nq
                ),
                None => "time limit reached before any size was found feasible".to_string(),
            });
        }
        let undecided_sizes: Vec<usize> =
            sizes.iter().filter(|r| r.verdict == SizeVerdict::Undecided).map(|r| r.n).collect();
        let status = if best.is_some() {
            ChannelStatus::Fitted
        } else if deadline.passed() {
            ChannelStatus::TimeLimit
        } else if undecided_sizes.is_empty() {
            ChannelStatus::NoFit
        } else {
            ChannelStatus::Undecided
        };
        if let Some(b) = &best {
            let (a, bb) = b.coeffs.clone().expect("feasible splits carry coefficients");
            model_channels.push((
                Channel {
                    name: channel_name(data, c),
                    p: Poly { indices: prep.indices[..b.np].to_vec(), coeffs: a },
                    q: Poly { indices: prep.indices[..b.nq].to_vec(), coeffs: bb },
                    stats: ChannelStats { linf: b.linf, l2: b.l2, samples: prep.len() },
                },
                prep.lo.clone(),
                prep.hi.clone(),
            ));
        }
        domain = Some(prep.domain.clone());
        let (p_coeffs, q_coeffs) = best.as_ref().and_then(|b| b.coeffs.clone()).unwrap_or_default();
        let qps = sizes.iter().flat_map(|s| &s.splits).map(|s| s.qps).sum();
        channels.push(ChannelReport {
            name: channel_name(data, c),
            status,
            samples: prep.len(),
            degree_caps: caps,
            notes,
            best,
            p_coeffs,
            q_coeffs,
            dt: dt_used,
            sizes,
            undecided_sizes,
            qps,
            seconds: cstart.elapsed().as_secs_f64(),
        });
    }
    let mut report = FitReport {
        settings: settings.clone(),
        source: data.source.display().to_string(),
        channels,
        verification: None,
        model: None,
        seconds: 0.0,
    };
    if model_channels.len() == sel.data.nout {
        let mut meta = vec![
            ("generator".to_string(), format!("ratbrdf {}", env!("CARGO_PKG_VERSION"))),
            ("source".to_string(), data.source.display().to_string()),
            (
                "tolerance".to_string(),
                format!("{:?} {}", settings.tolerance.kind, report.channels[0].dt).to_lowercase(),
            ),
            ("retro_half".to_string(), settings.selection.retro_half.to_string()),
            ("separable".to_string(), settings.separable.to_string()),
        ];
        if let Some(po) = &data.param_out {
            meta.push(("param_out".to_string(), po.clone()));
        }
        let segs: Vec<(Vec<f64>, Vec<f64>)> = model_channels.iter().map(|(_, l, h)| (l.clone(), h.clone())).collect();
        let model = Model {
            parametrization: settings.parametrization,
            basis: settings.basis,
            prefactor: settings.prefactor,
            domain: domain.expect("at least one channel"),
            output: data.param_out.as_deref().and_then(ratbrdf_eval::OutputUnit::from_alta_name).unwrap_or_default(),
            channels: model_channels.into_iter().map(|(c, _, _)| c).collect(),
            meta,
        };
        let v = verify(&model, &sel.data, &segs, settings.qp.verify_grid);
        if v.outside == 0 && v.q_min_rel >= crate::fit::POLE_MIN_REL && v.positivity.iter().all(|p| p.is_proven()) {
            report.model = Some(model);
        } else {
            for ch in &mut report.channels {
                ch.status = ChannelStatus::Undecided;
                ch.notes.push("post-fit verification failed: model withheld".into());
            }
        }
        report.verification = Some(v);
    }
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

/// Checks `model` against the samples of `data` (in the model's
/// parametrization) and their segments `segs[c] = (lo, hi)`, through the
/// renderer's evaluator, `Q` on a `grid^dim` grid over the domain box, and
/// the positivity certificate of each denominator.
pub fn verify(model: &Model, data: &Dataset, segs: &[(Vec<f64>, Vec<f64>)], grid: usize) -> Verification {
    let ev = model.evaluator();
    let dim = model.dim();
    let mut outside = 0;
    let mut linf = vec![];
    let mut l2 = vec![];
    for (c, (lo, hi)) in segs.iter().enumerate() {
        let mut m: f64 = 0.0;
        let mut s2 = 0.0;
        for i in 0..data.len() {
            let (p, q) = ev.parts_coords(c, data.xi(i));
            let f = p / q;
            if !(q > 0.0 && f >= lo[i] && f <= hi[i]) {
                outside += 1;
            }
            let e = f - data.yi(i, c);
            m = m.max(e.abs());
            s2 += e * e;
        }
        linf.push(m);
        l2.push((s2 / data.len() as f64).sqrt());
    }
    let pts = crate::fit::grid_points(dim, grid);
    let mut x = vec![0.0; dim];
    let mut qmin = f64::INFINITY;
    for c in 0..model.channels.len() {
        let s = model.channels[c].q.abs_sum();
        for g in pts.chunks(dim) {
            model.domain.from_unit(g, &mut x);
            let (_, q) = ev.parts_unit(c, &x);
            qmin = qmin.min(q / s);
        }
    }
    let positivity = model
        .channels
        .iter()
        .map(|c| crate::poles::certify(model.basis, &c.q, dim, crate::poles::DEFAULT_CELL_BUDGET))
        .collect();
    Verification { samples: data.len(), outside, q_min_rel: qmin, positivity, linf, l2 }
}
