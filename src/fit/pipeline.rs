//! [`fit`], the engine's entry point, as the steps of `docs/method.md`:
//! validate the settings, select the samples, and per channel prepare the
//! design matrices, run the search the mode asks for and collect its
//! report; then assemble the model and verify it against every sample.

use super::outcome::{ChannelReport, ChannelStatus, FamilyOutcome, FitReport, Outlier, SizeReport};
use super::prepared::{Prepared, TermLists};
use super::progress::Progress;
use super::search::{Ctx, Searched};
use super::select::{caps_for, channel_name, noise_widths, segments, select, Selected};
use super::settings::{FitSettings, NoiseWidth, Pruning, SearchMode};
use super::split::{Deadline, SplitResult, SplitStatus};
use super::tolerances::MAX_EVAL_CONDITION;
use super::verify::verify_excluding;
use crate::data::Dataset;
use crate::error::{Error, Result};
use ratbrdf_eval::basis::TermFamily;
use ratbrdf_eval::{Basis, Channel, ChannelStats, DomainMap, Model, OutputUnit, Poly};
use std::time::{Duration, Instant};

/// Fits every channel of `data` as `settings` say, verifies the result and
/// returns the report (with the model when every channel was fitted).
///
/// `Err` only for invalid settings or unusable data; a size without fit, a
/// stalled solver or a time limit are statuses in the report.
pub fn fit(data: &Dataset, settings: &FitSettings, progress: &dyn Progress) -> Result<FitReport> {
    settings.validate()?;
    let start = Instant::now();
    check_mode_against_data(data, settings)?;
    let sel = select(data, settings)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build()
        .map_err(|e| Error::Settings(format!("cannot start {} threads: {e}", settings.threads)))?;
    // A limit too large for a `Duration` (`inf`, 1e300 s) is no limit.
    let deadline = Deadline(
        (settings.time_limit > 0.0)
            .then(|| Duration::try_from_secs_f64(settings.time_limit).ok().and_then(|d| start.checked_add(d)))
            .flatten(),
    );
    let mut channels = vec![];
    let mut fitted = vec![];
    let mut domain = None;
    for c in 0..sel.data.nout {
        let ctx = Ctx { s: settings, pool: &pool, progress, deadline, channel: c, give_up: None };
        let ch = if settings.term_search.is_empty() {
            fit_channel(&ctx, data, &sel, c)?
        } else {
            search_families(&ctx, data, &sel, c)?
        };
        channels.push(ch.report);
        fitted.extend(ch.fitted.map(|f| (c, f)));
        domain = Some(ch.domain);
    }
    let mut report = FitReport {
        settings: settings.clone(),
        source: data.source.display().to_string(),
        channels,
        verification: None,
        model: None,
        missing_channels: vec![],
        seconds: 0.0,
    };
    let fitted_columns: Vec<usize> = fitted.iter().map(|(c, _)| *c).collect();
    if fitted.len() == sel.data.nout {
        let domain = domain.expect("at least one channel");
        assemble_and_verify(&mut report, data, &sel, fitted.into_iter().map(|(_, f)| f).collect(), domain);
    } else if settings.partial && !fitted.is_empty() {
        // The fitted channels only, checked against their own columns.
        report.missing_channels =
            (0..sel.data.nout).filter(|c| !fitted_columns.contains(c)).map(|c| channel_name(data, c)).collect();
        let sub = Selected {
            data: std::borrow::Cow::Owned(columns(&sel.data, &fitted_columns)),
            original: sel.original.clone(),
        };
        let domain = domain.expect("at least one channel");
        let fitted_channels: Vec<Fitted> = fitted.into_iter().map(|(_, f)| f).collect();
        assemble_and_verify(&mut report, data, &sub, fitted_channels, domain);
        for ch in &mut report.channels {
            if report.model.is_some() && ch.status == ChannelStatus::Fitted {
                ch.notes.push("in the partial model (--partial)".into());
            }
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

/// `data` with only the output columns `cols` (values and intervals), in that order.
fn columns(data: &Dataset, cols: &[usize]) -> Dataset {
    let n = data.len();
    let y = (0..n).flat_map(|i| cols.iter().map(move |&c| data.yi(i, c))).collect();
    let bounds =
        data.bounds.as_ref().map(|b| (0..n).flat_map(|i| cols.iter().map(move |&c| b[i * data.nout + c])).collect());
    Dataset { nout: cols.len(), y, bounds, ..data.clone() }
}

/// What makes a channel's fit degenerate, as warnings: every segment
/// sharing a value (so a constant fits: the tolerance exceeds the values'
/// spread), zero-width segments (relative tolerance at zero values: the fit
/// must pass exactly through them), and fewer samples than the smallest
/// coefficient count tried.
fn degenerate_warnings(
    data: &Dataset,
    sel: &Selected,
    y: &[f64],
    lo: &[f64],
    hi: &[f64],
    s: &FitSettings,
) -> Vec<String> {
    let mut w = vec![];
    let n = lo.len();
    if n == 0 {
        return w;
    }
    let (max_lo, min_hi) = (lo.iter().copied().fold(f64::MIN, f64::max), hi.iter().copied().fold(f64::MAX, f64::min));
    let from_file = data.bounds.is_some() && s.tolerance.use_file_intervals;
    let min_dt_search = matches!(s.mode, SearchMode::MinDt(_) | SearchMode::MinDtSplit(_, _));
    // Without a tolerance (dt infinite) every segment holds everything, as asked.
    if max_lo <= min_hi && !min_dt_search && s.tolerance.dt.is_finite() {
        let (ymin, ymax) = y.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        w.push(format!(
            "the values span {ymin:.4e} to {ymax:.4e} and every segment contains {max_lo:.4e}: the {} are wider \
             than the spread of the values, so even a constant passes and the fit says little about the data's \
             shape (pick a smaller --dt)",
            if from_file { "file's intervals" } else { "tolerance's segments" }
        ));
    }
    let zero: Vec<usize> = (0..n).filter(|&i| !(hi[i] > lo[i])).collect();
    if !zero.is_empty() && !from_file {
        let first = crate::data::sample_location(data, sel.original[zero[0]]);
        w.push(format!(
            "{} sample(s) have segments of zero width (first at {first}){}: a fit must pass exactly through them, \
             which rational functions rarely can; use an absolute tolerance or --dt-max",
            zero.len(),
            if s.tolerance.kind == super::settings::ToleranceKind::Relative {
                ", as a relative tolerance gives at value 0"
            } else {
                ""
            }
        ));
    }
    let smallest = match s.mode {
        SearchMode::MinCoeffs => s.min_coeffs.max(2),
        SearchMode::Fixed(k) | SearchMode::MinDt(k) => k,
        SearchMode::Split(a, b) | SearchMode::MinDtSplit(a, b) => a + b,
    };
    if n < smallest {
        w.push(format!(
            "the selection keeps {n} sample(s), fewer than the smallest coefficient count tried ({smallest}): \
             the data do not determine the fit"
        ));
    }
    w
}

/// How many segments the noise-aware widths widened ([`super::NoiseWidth`]).
fn noise_note(prep: &Prepared, s: &FitSettings) -> Option<String> {
    let nw = s.tolerance.noise.as_ref()?;
    let mut widened = 0;
    let mut widest: f64 = 0.0;
    for (i, &y) in prep.y.iter().enumerate() {
        // The plain tolerance's half width (its upper end is never clamped).
        let w = s.tolerance.segment(y)[1] - y;
        let half = prep.hi[i] - y;
        if half > w * (1.0 + 1e-12) {
            widened += 1;
            widest = widest.max(half);
        }
    }
    Some(format!(
        "noise-aware segments ({} neighbours, factor {}): {widened} of {} widened beyond dt, largest half width {widest:.4}",
        nw.neighbours,
        nw.factor,
        prep.len()
    ))
}

/// What a smallest-tolerance search tried: the range of its probes and the
/// bracket it ended with, so "no fit" names the tolerances it covers.
fn min_dt_note(mode: &SearchMode, sizes: &[super::outcome::SizeReport], found: bool) -> Option<String> {
    use super::outcome::SizeVerdict;
    if !matches!(mode, SearchMode::MinDt(_) | SearchMode::MinDtSplit(_, _)) || sizes.is_empty() {
        return None;
    }
    let n = sizes[0].n;
    let (lo, hi) = sizes.iter().fold((f64::MAX, f64::MIN), |(a, b), r| (a.min(r.dt), b.max(r.dt)));
    let largest_without =
        sizes.iter().filter(|r| r.verdict != SizeVerdict::Feasible).map(|r| r.dt).fold(f64::NAN, f64::max);
    let undecided = sizes.iter().filter(|r| r.verdict == SizeVerdict::Undecided).count();
    let undecided =
        if undecided > 0 { format!(", {undecided} of them undecided (not proven infeasible)") } else { String::new() };
    Some(if found {
        let smallest =
            sizes.iter().filter(|r| r.verdict == SizeVerdict::Feasible).map(|r| r.dt).fold(f64::MAX, f64::min);
        let below = if largest_without.is_nan() {
            "every probe had a fit (the bracket stopped at the probe limit or time limit)".to_string()
        } else {
            format!("largest tolerance without a fit {largest_without:.4}{undecided}")
        };
        format!(
            "smallest-tolerance search at N = {n}: {} probes from dt {lo:.4} to {hi:.4}; smallest with a fit \
             {smallest:.4}, {below}",
            sizes.len()
        )
    } else {
        format!(
            "smallest-tolerance search at N = {n}: no fit at any of {} probes from dt {lo:.4} to {hi:.4}{undecided}; \
             try a larger --dt to start from, or more coefficients",
            sizes.len()
        )
    })
}

/// Settings that only some data support.
fn check_mode_against_data(data: &Dataset, settings: &FitSettings) -> Result<()> {
    if let SearchMode::MinDt(_) | SearchMode::MinDtSplit(_, _) = settings.mode {
        if data.bounds.is_some() && settings.tolerance.use_file_intervals {
            return Err(Error::Settings(
                "the smallest-tolerance search needs tolerance-derived segments; this file brings its own intervals (pass --ignore-file-intervals to use --min-dt)".into(),
            ));
        }
    }
    Ok(())
}

/// A channel's fitted function with the segments it was fitted to.
struct Fitted {
    channel: Channel,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// The outliers the fit leaves outside (with an outlier budget).
    outliers: Vec<Outlier>,
}

/// One channel's search: its report, its fit (if any), its domain box.
struct ChannelFit {
    report: ChannelReport,
    fitted: Option<Fitted>,
    domain: DomainMap,
}

/// Largest coefficient count the mode may try.
fn max_size(mode: &SearchMode, max_coeffs: usize) -> usize {
    match *mode {
        SearchMode::MinCoeffs => max_coeffs,
        SearchMode::Fixed(n) | SearchMode::MinDt(n) => n,
        SearchMode::Split(np, nq) | SearchMode::MinDtSplit(np, nq) => np + nq,
    }
}

/// Step 1 of a channel: degree caps, term list, segments, design matrices.
fn prepare_channel(sel: &Selected, c: usize, s: &FitSettings, notes: &mut Vec<String>) -> Prepared {
    let dim = s.parametrization.dim();
    let caps = caps_for(&sel.data, s, notes);
    let max_n = max_size(&s.mode, s.max_coeffs);
    let take = |f: &TermFamily| f.indices(dim, &caps, s.separable, max_n.saturating_sub(1).max(1));
    let (p, q) = (take(&s.terms.p), take(s.terms.q_family()));
    let avail = p.len() + q.len();
    if avail < max_n {
        notes.push(format!(
            "only {} numerator and {} denominator terms exist under the degree caps{}: sizes above {avail} cannot be tried",
            p.len(),
            q.len(),
            if s.terms.p.is_total_degree() && s.terms.q_family().is_total_degree() { "" } else { " and term families" },
        ));
    }
    let mut centred: Vec<usize> = s.terms.p.even.iter().chain(&s.terms.q_family().even).copied().collect();
    centred.sort_unstable();
    centred.dedup();
    let terms = TermLists { p, q, centred };
    let (lo, hi) = segments(&sel.data, c, s, s.tolerance.dt);
    let y: Vec<f64> = (0..sel.data.len()).map(|i| sel.data.yi(i, c)).collect();
    let mut prep = Prepared::with_terms(
        s.parametrization,
        s.basis,
        s.prefactor,
        sel.data.x.clone(),
        y,
        lo,
        hi,
        caps,
        terms,
        &s.qp,
    );
    prep.nonneg = s.proves_nonneg();
    prep
}

/// A channel's search over the term families of
/// [`FitSettings::term_search`], in order: each family runs the mode's
/// search (a minimal-count search only up to the best size so far), and
/// the fit with the fewest coefficients wins, then the lowest L2, then the
/// earlier family. Each search is deterministic, so the choice is too.
/// Without any fit, the first family's report stands.
fn search_families(ctx: &Ctx, data: &Dataset, sel: &Selected, c: usize) -> Result<ChannelFit> {
    let s = ctx.s;
    let names = s.parametrization.coord_names();
    let mut kept: Option<(usize, ChannelFit)> = None;
    let mut first: Option<ChannelFit> = None;
    let mut outcomes: Vec<FamilyOutcome> = vec![];
    let (mut qps, mut seconds) = (0, 0.0);
    for (t, terms) in s.term_search.iter().enumerate() {
        let mut sf = FitSettings { terms: terms.clone(), term_search: vec![], ..s.clone() };
        let best_n = kept.as_ref().and_then(|(_, k)| k.report.best.as_ref()).map(|b| b.np + b.nq);
        if let (SearchMode::MinCoeffs, Some(n)) = (&s.mode, best_n) {
            // (A pruned answer may lie below min_coeffs.)
            sf.min_coeffs = sf.min_coeffs.min(n);
            sf.max_coeffs = n;
        }
        let ch = fit_channel(&Ctx { s: &sf, channel: c, give_up: None, ..*ctx }, data, sel, c)?;
        qps += ch.report.qps;
        seconds += ch.report.seconds;
        let b = ch.report.best.as_ref();
        outcomes.push(FamilyOutcome {
            terms: terms.clone(),
            label: terms.label(names),
            status: ch.report.status,
            max_coeffs: max_size(&sf.mode, sf.max_coeffs),
            split: b.map(|b| (b.np, b.nq)),
            l2: b.map(|b| b.l2),
            chosen: false,
            seconds: ch.report.seconds,
        });
        let better = match (b, kept.as_ref().and_then(|(_, k)| k.report.best.as_ref())) {
            (None, _) => false,
            (Some(_), None) => true,
            (Some(a), Some(k)) => (a.np + a.nq, a.l2) < (k.np + k.nq, k.l2),
        };
        if better {
            kept = Some((t, ch));
        } else if first.is_none() && t == 0 {
            first = Some(ch);
        }
        if ctx.deadline.passed() {
            break;
        }
    }
    let (chosen, mut ch) = match kept {
        Some((t, ch)) => (Some(t), ch),
        None => (None, first.expect("the first family's report is kept when it does not fit")),
    };
    if let Some(t) = chosen {
        outcomes[t].chosen = true;
    }
    let summary: Vec<String> = outcomes
        .iter()
        .map(|o| match o.split {
            Some((np, nq)) => format!(
                "{}: N = {} ({np}/{nq}), L2 {:.4}{}",
                o.label,
                np + nq,
                o.l2.unwrap_or(f64::NAN),
                if o.chosen { " (kept)" } else { "" }
            ),
            None => format!("{}: no fit up to N = {} ({:?})", o.label, o.max_coeffs, o.status),
        })
        .collect();
    ch.report.notes.push(format!(
        "term families searched, each up to the best size before it: {}. The size is minimal over these families only",
        summary.join("; ")
    ));
    ch.report.families = outcomes;
    ch.report.qps = qps;
    ch.report.seconds = seconds;
    Ok(ch)
}

/// The mode's search (`search`) on each labelled term order of `orders`
/// (the sparse selection's, then the family's, `fit::sparse`), a
/// minimal-count search only up to the best size so far: the fewest
/// coefficients win, then the smallest tolerance (of a smallest-tolerance
/// search), then the lowest L2, then the earlier order. Returns the chosen
/// order's channel, its search, and a note with every order's outcome.
fn search_orders(
    ctx: &Ctx,
    orders: Vec<(String, Prepared)>,
    search: impl Fn(&Ctx, &mut Prepared) -> Searched,
) -> (Prepared, Searched, String) {
    let s = ctx.s;
    let key = |r: &Searched| r.best.and_then(|i| r.sizes[i].best()).map(|b| (b.np + b.nq, r.dt, b.l2));
    let mut kept: Option<(String, Prepared, Searched)> = None;
    let mut outcomes = vec![];
    for (label, mut prep) in orders {
        let before = kept.as_ref().and_then(|(_, _, r)| key(r));
        let mut sk = s.clone();
        if let (SearchMode::MinCoeffs, Some((n, _, _))) = (&s.mode, before) {
            sk.max_coeffs = n;
        }
        let c = Ctx { s: &sk, give_up: None, ..*ctx };
        let r = search(&c, &mut prep);
        let this = key(&r);
        outcomes.push(match this {
            Some((n, dt, l2)) if matches!(s.mode, SearchMode::MinDt(_)) => {
                format!("{label}: dt {dt:.4} at N = {n}, L2 {l2:.4}")
            }
            Some((n, _, l2)) => format!("{label}: N = {n}, L2 {l2:.4}"),
            None => format!("{label}: no fit up to N = {}", max_size(&sk.mode, sk.max_coeffs)),
        });
        let better = match (this, before) {
            (Some(a), Some(b)) => a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.total_cmp(&b.2)).is_lt(),
            (Some(_), None) => true,
            (None, _) => false,
        };
        if better || kept.is_none() {
            kept = Some((label, prep, r));
        }
        if ctx.deadline.passed() {
            break;
        }
    }
    let (label, prep, r) = kept.expect("at least the family's order is searched");
    let note =
        format!("term orders searched, each up to the best size before it: {}; kept {label}", outcomes.join("; "));
    (prep, r, note)
}

/// What the sparse term selection did, in a sentence.
fn sparse_note(done: &super::sparse::SparseSelection, sp: &super::SparseTerms) -> String {
    let head = format!(
        "sparse terms: a dictionary of {} terms per polynomial (total degree <= {}), {} of {} L1 weightings settled ({} of them to the solver's accuracy; {} LPs, {} rows, {:.1} s)",
        done.dictionary, sp.degree, done.weightings, sp.weightings, done.approximate, done.solves, done.rows, done.seconds
    );
    if done.infeasible {
        format!("{head}; the band is infeasible over the whole dictionary, so no subset of it fits")
    } else if done.weightings == 0 {
        format!("{head}; no L1 point: the search takes the family's order only")
    } else {
        format!(
            "{head}; last support P {} and Q {} terms; {} term orders (each weighting's by share, the last weighting's first, then the family's). Sizes are minimal among prefixes of these orders, not over all term sets",
            done.support.0, done.support.1, done.orders
        )
    }
}

/// Prepares, searches and reports one channel.
fn fit_channel(ctx: &Ctx, data: &Dataset, sel: &Selected, c: usize) -> Result<ChannelFit> {
    let s = ctx.s;
    let start = Instant::now();
    let mut notes = vec![];
    if sel.data.len() < data.len() {
        notes.push(format!(
            "selection kept {} of {} samples ({} removed by{}{})",
            sel.data.len(),
            data.len(),
            data.len() - sel.data.len(),
            if s.selection.retro_half { " --retro-half" } else { "" },
            if s.selection.min.is_some() || s.selection.max.is_some() { " the --min/--max box" } else { "" }
        ));
    }
    let mut prep = prepare_channel(sel, c, s, &mut notes);
    let mut orders = vec![];
    if let Some(sp) = &s.sparse {
        let (o, done) = super::sparse::term_orders(ctx, &prep, sp);
        notes.push(sparse_note(&done, sp));
        orders = o;
    }
    prep.max_outliers = s.max_outliers.map_or(0, |b| b.count(prep.len()));
    if prep.max_outliers > 0 {
        prep.outlier_deviation = noise_widths(&sel.data, c, &NoiseWidth::default());
    }
    if s.max_outliers.is_some() && prep.max_outliers == 0 {
        notes.push(format!("the outlier budget is 0 of {} samples: every sample must fit", prep.len()));
    }
    notes.extend(noise_note(&prep, s));
    let mut warnings = degenerate_warnings(data, sel, &prep.y, &prep.lo, &prep.hi, s);
    if s.mode == SearchMode::MinCoeffs && prep.kp() + prep.kq() < s.min_coeffs {
        notes.push(format!(
            "no size tried: the term families give {} + {} terms, fewer than min-coeffs {}",
            prep.kp(),
            prep.kq(),
            s.min_coeffs
        ));
    }
    let searched = match s.mode {
        SearchMode::Split(np, nq) => {
            if np > prep.kp() || nq > prep.kq() {
                return Err(Error::Settings(format!(
                    "split {np}/{nq} needs more basis terms than the {}/{} available",
                    prep.kp(),
                    prep.kq()
                )));
            }
            ctx.one_split(&prep, np, nq)
        }
        SearchMode::Fixed(_) | SearchMode::MinCoeffs | SearchMode::MinDt(_) if orders.len() > 1 => {
            let (chosen, searched, note) = search_orders(ctx, orders, |c, p| match s.mode {
                SearchMode::Fixed(n) => c.fixed(p, n),
                SearchMode::MinDt(n) => c.min_dt(p, n, |dt| segments(&sel.data, c.channel, s, dt)),
                _ => c.min_coeffs(p),
            });
            notes.push(note);
            prep = chosen;
            searched
        }
        SearchMode::Fixed(n) => ctx.fixed(&prep, n),
        SearchMode::MinCoeffs => ctx.min_coeffs(&prep),
        SearchMode::MinDt(_) | SearchMode::MinDtSplit(_, _) => {
            let n = max_size(&s.mode, s.max_coeffs);
            ctx.min_dt(&mut prep, n, |dt| segments(&sel.data, c, s, dt))
        }
    };
    let Searched { sizes, best, dt } = searched;
    notes.extend(min_dt_note(&s.mode, &sizes, best.is_some()));
    let mut best = best.and_then(|i| sizes[i].best().cloned());
    notes.extend(ill_conditioned_note(&sizes, s.basis));
    notes.extend(best.as_ref().and_then(|b| minimality_note(&sizes, b)));
    let mut pruned = vec![];
    let mut prune_qps = 0;
    // Sparse term selection has its own drop moves.
    let pruning = s.sparse.as_ref().map_or(s.prune, |sp| sp.prune);
    if let (true, SearchMode::MinCoeffs, Some(b)) = (pruning != Pruning::Off, &s.mode, best.clone()) {
        let n0 = b.np + b.nq;
        let ps = FitSettings { prune: pruning, ..s.clone() };
        let pctx = Ctx { s: &ps, give_up: None, ..*ctx };
        let (p2, b2, steps) = super::prune::prune(&pctx, prep, b);
        notes.push(if steps.removed.is_empty() {
            format!("pruning: no term of the N = {n0} fit could go ({} refits, {:.1} s)", steps.refits, steps.seconds)
        } else {
            format!(
                "pruning removed {} terms ({} refits, {:.1} s): N = {n0} -> {}; the sizes above are minimal for the family's prefixes, not for pruned sets",
                steps.removed.len(),
                steps.refits,
                steps.seconds,
                b2.np + b2.nq
            )
        });
        prep = p2;
        best = Some(b2);
        pruned = steps.removed;
        prune_qps = steps.qps;
    }
    if ctx.deadline.passed() {
        notes.push(time_limit_note(best.as_ref()));
    }
    let undecided_sizes: Vec<usize> =
        sizes.iter().filter(|r| r.verdict == super::outcome::SizeVerdict::Undecided).map(|r| r.n).collect();
    let status = if best.is_some() {
        ChannelStatus::Fitted
    } else if ctx.deadline.passed() {
        ChannelStatus::TimeLimit
    } else if undecided_sizes.is_empty() {
        ChannelStatus::NoFit
    } else {
        ChannelStatus::Undecided
    };
    let outliers = best.as_ref().map(|b| outliers_of(&prep, &sel.data, b)).unwrap_or_default();
    notes.extend(outlier_note(&prep, best.as_ref(), &outliers, &sizes));
    warnings.extend(best.as_ref().and_then(|b| outlier_warning(&prep, b, &outliers)));
    let fitted = best.as_ref().map(|b| {
        let (a, bb) = b.coeffs.clone().expect("feasible splits carry coefficients");
        Fitted {
            channel: Channel {
                name: channel_name(data, c),
                p: Poly { indices: prep.p_indices[..b.np].to_vec(), coeffs: a },
                q: Poly { indices: prep.q_indices[..b.nq].to_vec(), coeffs: bb },
                stats: ChannelStats { linf: b.linf, l2: b.l2, samples: prep.len() },
            },
            lo: prep.lo.clone(),
            hi: prep.hi.clone(),
            outliers: outliers.clone(),
        }
    });
    let (p_coeffs, q_coeffs) = best.as_ref().and_then(|b| b.coeffs.clone()).unwrap_or_default();
    let qps = sizes.iter().flat_map(|s| &s.splits).map(|s| s.qps).sum::<usize>() + prune_qps;
    let report = ChannelReport {
        name: channel_name(data, c),
        status,
        samples: prep.len(),
        degree_caps: prep.caps.clone(),
        notes,
        warnings,
        best,
        p_coeffs,
        q_coeffs,
        dt,
        sizes,
        undecided_sizes,
        outlier_budget: prep.max_outliers,
        outliers,
        qps,
        seconds: start.elapsed().as_secs_f64(),
        terms: s.terms.clone(),
        families: vec![],
        pruned,
    };
    Ok(ChannelFit { report, fitted, domain: prep.domain })
}

/// The samples the fit `b` (with an outlier budget) leaves outside their
/// segments, in file order: of the samples its split excluded, those its
/// final fit misses (an excluded sample the fit meets anyway is inside
/// like any other).
fn outliers_of(prep: &Prepared, data: &Dataset, b: &SplitResult) -> Vec<Outlier> {
    let Some((a, bb)) = &b.coeffs else { return vec![] };
    b.outliers
        .iter()
        .filter_map(|&i| {
            let (f, distance) = prep.outside(i, a, bb);
            let (lo, hi) = (prep.lo[i], prep.hi[i]);
            (distance > 0.0).then(|| Outlier {
                line: data.lines.get(i).copied().unwrap_or(0),
                index: i,
                x: data.xi(i).to_vec(),
                value: prep.y[i],
                fit: f,
                segment: [lo, hi],
                distance,
            })
        })
        .collect()
}

/// What the outlier budget did: how many samples the answer leaves out and
/// the weaker meaning of the sizes below it.
fn outlier_note(
    prep: &Prepared,
    best: Option<&SplitResult>,
    outliers: &[Outlier],
    sizes: &[SizeReport],
) -> Option<String> {
    if prep.max_outliers == 0 {
        return None;
    }
    let over = sizes.iter().flat_map(|s| &s.splits).filter(|s| s.status == SplitStatus::OverBudget).count();
    let worst = outliers.iter().map(|o| o.distance).fold(0.0, f64::max);
    Some(match best {
        Some(_) => format!(
            "outlier budget {}: the fit leaves {} of {} samples outside their segments (largest distance {worst:.4}; listed in the report and the model); the guarantee holds on the other {} samples, and Linf and L2 are over those. Sizes without a fit within the budget are not certified: which samples to leave out is chosen by their neighbours and the certificates, then an L1 selection, not by an exhaustive search ({over} splits over budget)",
            prep.max_outliers,
            outliers.len(),
            prep.len(),
            prep.len() - outliers.len()
        ),
        None => format!(
            "outlier budget {}: no fit found within it ({over} splits over budget); not a certificate (the outliers are chosen by a selection, not an exhaustive search)",
            prep.max_outliers
        ),
    })
}

/// Ratio of the L2 error over all samples (outliers included) to the one
/// over the kept samples above which [`outlier_warning`] speaks: at 2 the
/// few excluded samples carry most of the squared error, so they are a
/// feature of the data the fit left out, not isolated artefacts (the
/// yellow dense retro half at dt 0.5 with a 2% budget: 482 samples of the
/// retro peak, L2 0.109 kept and 3.49 over all; with 0.5%: 0.104 and
/// 0.157, measured 2026-12-17).
const OUTLIER_L2_RATIO: f64 = 2.0;

/// A warning when the outliers of `b` carry most of its error: the errors
/// over every sample, with the ratio.
fn outlier_warning(prep: &Prepared, b: &SplitResult, outliers: &[Outlier]) -> Option<String> {
    let (a, bb) = b.coeffs.as_ref()?;
    if outliers.is_empty() {
        return None;
    }
    let (mut s2, mut linf) = (0.0, 0.0f64);
    let mut scratch = super::prepared::RowScratch::default();
    for i in 0..prep.len() {
        let (p, q) = prep.parts_with(i, a, bb, &mut scratch);
        let e = p / q - prep.y[i];
        s2 += e * e;
        linf = linf.max(e.abs());
    }
    let l2_all = (s2 / prep.len().max(1) as f64).sqrt();
    (l2_all > OUTLIER_L2_RATIO * b.l2).then(|| {
        format!(
            "the {} outliers carry most of the error: over every sample L2 {l2_all:.4} and Linf {linf:.4}, against L2 {:.4} on the kept ones; the budget lets the fit leave out part of the data's shape (largest values or a lobe), not only isolated artefacts: a smaller budget keeps it",
            outliers.len(),
            b.l2
        )
    })
}

/// What the infeasibility proofs below the answer cover: each proves that
/// no fit of its split has a relative margin above its `proof_margin`, so
/// the answer is minimal among fits with margins above the weakest of them
/// (docs/method.md section 5). Says whether the answer's own fit clears it.
fn minimality_note(sizes: &[SizeReport], best: &SplitResult) -> Option<String> {
    let n = best.np + best.nq;
    let weakest = sizes
        .iter()
        .filter(|z| z.n < n && z.verdict == super::outcome::SizeVerdict::Infeasible)
        .flat_map(|z| &z.splits)
        .map(|s| s.proof_margin)
        .filter(|p| !p.is_nan())
        .fold(f64::NAN, f64::max);
    if weakest.is_nan() {
        return None;
    }
    let own = best.fit_margin;
    Some(if own >= weakest {
        format!(
            "N = {n} is minimal among fits with relative margin above {weakest:.1e} (the weakest infeasibility proof below it); this fit's margin is {own:.1e}"
        )
    } else {
        format!(
            "N = {n} is minimal among fits with relative margin above {weakest:.1e} (the weakest infeasibility proof below it); this fit's own margin is {own:.1e}, so a smaller fit with a margin that small is not ruled out"
        )
    })
}

/// The note on splits that fitted every sample but were rejected as
/// ill-conditioned, if there were any.
fn ill_conditioned_note(sizes: &[SizeReport], basis: Basis) -> Option<String> {
    let ill: Vec<String> = sizes
        .iter()
        .flat_map(|sz| &sz.splits)
        .filter(|s: &&SplitResult| s.status == SplitStatus::IllConditioned)
        .map(|s| format!("{}/{} ({:.1e})", s.np, s.nq, s.eval_condition))
        .collect();
    (!ill.is_empty()).then(|| {
        format!(
            "{} split(s) fitted every sample but were rejected as ill-conditioned (evaluation condition above {:.0e}): {}{}",
            ill.len(),
            MAX_EVAL_CONDITION,
            ill.iter().take(8).cloned().collect::<Vec<_>>().join(", "),
            if basis == Basis::Monomial { "; the Chebyshev basis is far better conditioned" } else { "" }
        )
    })
}

fn time_limit_note(best: Option<&SplitResult>) -> String {
    match best {
        Some(b) => format!(
            "time limit reached: N = {} is the smallest size found feasible, not proven minimal, and its best split is the best of the splits that finished",
            b.np + b.nq
        ),
        None => "time limit reached before any size was found feasible".to_string(),
    }
}

/// The model's record of an outlier budget (docs/format.md, `meta`):
/// `outlier_budget` (the largest channel's count), `outliers` (how many in
/// all), then one `outlier` entry per excluded sample, `channel line x...
/// value` with the coordinates in the model's parametrization, each number
/// in Rust's shortest round-trip form, so that `eval` finds the same
/// samples and leaves them out of its check.
fn outlier_meta(fitted: &[Fitted], budget: usize) -> Vec<(String, String)> {
    let mut meta = vec![
        ("outlier_budget".to_string(), budget.to_string()),
        ("outliers".to_string(), fitted.iter().map(|f| f.outliers.len()).sum::<usize>().to_string()),
    ];
    for (c, f) in fitted.iter().enumerate() {
        for o in &f.outliers {
            let mut v = format!("{c} {}", o.line);
            for x in &o.x {
                v.push_str(&format!(" {x:?}"));
            }
            v.push_str(&format!(" {:?}", o.value));
            meta.push(("outlier".to_string(), v));
        }
    }
    meta
}

/// The model's metadata: generator, source, tolerance and selection.
fn model_meta(data: &Dataset, settings: &FitSettings, dt: f64) -> Vec<(String, String)> {
    let mut meta = vec![
        ("generator".to_string(), format!("ratbrdf {}", env!("CARGO_PKG_VERSION"))),
        ("source".to_string(), data.source.display().to_string()),
        // No tolerance (dt infinite) is written `none`, which `eval` reads back.
        (
            "tolerance".to_string(),
            if dt.is_finite() { format!("{:?} {}", settings.tolerance.kind, dt) } else { "none".to_string() }
                .to_lowercase(),
        ),
        ("positive".to_string(), settings.tolerance.positive.to_string()),
        (
            "file_intervals".to_string(),
            (data.bounds.is_some() && settings.tolerance.use_file_intervals && dt.is_finite()).to_string(),
        ),
        ("retro_half".to_string(), settings.selection.retro_half.to_string()),
        ("separable".to_string(), settings.separable.to_string()),
    ];
    if let Some(m) = settings.tolerance.dt_max {
        meta.insert(3, ("dt_max".to_string(), m.to_string()));
    }
    if let Some(po) = &data.param_out {
        meta.push(("param_out".to_string(), po.clone()));
    }
    if let Some(nw) = &settings.tolerance.noise {
        // `eval` rebuilds the same widened segments from it.
        meta.push(("noise".to_string(), format!("{} {}", nw.neighbours, nw.factor)));
    }
    if settings.proves_nonneg() {
        // The model promises f >= 0 on its box; `eval` then checks it.
        meta.push(("nonneg".to_string(), "proven".to_string()));
    }
    meta
}

/// Last step: the channels' fits become one [`Model`], which
/// [`verify`] checks through the renderer's evaluator; only a model that
/// passes is put into the report.
fn assemble_and_verify(report: &mut FitReport, data: &Dataset, sel: &Selected, fitted: Vec<Fitted>, domain: DomainMap) {
    let settings = &report.settings;
    let segs: Vec<(Vec<f64>, Vec<f64>)> = fitted.iter().map(|f| (f.lo.clone(), f.hi.clone())).collect();
    let excluded: Vec<Vec<bool>> = fitted
        .iter()
        .map(|f| {
            let mut m = vec![false; sel.data.len()];
            for o in &f.outliers {
                m[o.index] = true;
            }
            m
        })
        .collect();
    let mut meta = model_meta(data, settings, report.channels[0].dt);
    if settings.max_outliers.is_some() {
        meta.extend(outlier_meta(&fitted, report.channels.iter().map(|c| c.outlier_budget).max().unwrap_or(0)));
    }
    let model = Model {
        parametrization: settings.parametrization,
        basis: settings.basis,
        prefactor: settings.prefactor,
        domain,
        output: data.param_out.as_deref().and_then(OutputUnit::from_alta_name).unwrap_or_default(),
        channels: fitted.into_iter().map(|f| f.channel).collect(),
        meta,
    };
    let v = verify_excluding(&model, &sel.data, &segs, settings.qp.verify_grid, &excluded);
    if v.passes(settings.proves_nonneg()) {
        report.model = Some(model);
    } else {
        for ch in &mut report.channels {
            ch.status = ChannelStatus::Undecided;
            ch.notes.push("post-fit verification failed: model withheld".into());
        }
    }
    report.verification = Some(v);
}
