//! The most accurate model of a size (issue 40): the best-L2 fit without a
//! tolerance (`dt` infinite, `--dt none`) against a known answer, the same
//! fit under caps (a looser cap never gives a worse L2), and its
//! independence of the thread count.

use super::common::*;
use super::{bbox, reference_rational, R_NP, R_NQ};
use ratbrdf::{fit, Error, NoProgress, Parametrization, SearchMode, ToleranceKind};

/// Samples of the 7/4 rational `r` of the exact-recovery tests (300 random
/// native points) with noise uniform in `[-0.15, 0.15]` (`r` lies in about
/// `[0.26, 12]`); returns the data, `r` and the noise's RMS, which is the
/// L2 error of `r` itself.
fn noisy_rational() -> (ratbrdf::data::Dataset, super::Reference, f64) {
    let mut rng = Rng::new(40);
    let x = random_native(&mut rng, 300, (0.1, 1.2), (0.0, 1.3));
    let r = reference_rational(bbox(&x));
    let mut noise = Rng::new(41);
    let y: Vec<f64> = x.chunks(3).map(|p| r.eval(p) + noise.range(-0.15, 0.15)).collect();
    let rms = (x.chunks(3).zip(&y).map(|(p, v)| (v - r.eval(p)).powi(2)).sum::<f64>() / y.len() as f64).sqrt();
    (dataset(Parametrization::Native, x, y), r, rms)
}

/// Best L2 of `data` at a fixed size (all splits) or split, under the
/// absolute cap `dt` (infinite: none); `None` without a verified fit.
fn best_l2(data: &ratbrdf::data::Dataset, dt: f64, mode: SearchMode) -> Option<(f64, f64)> {
    let s = settings(ToleranceKind::Absolute, dt, mode);
    let rep = fit(data, &s, &NoProgress).unwrap();
    let best = rep.channels[0].best.as_ref()?;
    assert_verified(&rep);
    Some((best.l2, best.linf))
}

/// The known answer: on the noisy samples of a 7/4 rational `r` (whose
/// `P` and `Q` are positive on the box, so `r` is a candidate of split
/// 7/4), the most accurate 7/4 fit without a tolerance has an L2 error at
/// most `r`'s own (the noise's RMS), and not far below it: 11 coefficients
/// cannot explain much of 300 samples' noise (for a linear model the
/// residual keeps about `1 - 11/300` of it; 0.95 is a wide margin). On
/// 2000 fresh points it is closer to `r` than the noise is. A fit stuck
/// in a poor local optimum, or an L2 figure computed wrongly, fails.
#[test]
fn best_l2_of_a_noisy_rational_matches_the_truth() {
    let (data, r, rms) = noisy_rational();
    let s = settings(ToleranceKind::Absolute, f64::INFINITY, SearchMode::Split(R_NP, R_NQ));
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let l2 = rep.channels[0].best.as_ref().unwrap().l2;
    assert!(l2 <= rms * (1.0 + 1e-6), "best L2 {l2} above the truth's {rms}:\n{}", summary(&rep));
    assert!(l2 >= 0.95 * rms, "best L2 {l2} far below the noise {rms}: overfitted or miscomputed");
    let m = rep.model.as_ref().unwrap();
    let mut rng = Rng::new(99);
    let (mut sum2, mut tested) = (0.0, 0);
    while tested < 2000 {
        let p = random_native(&mut rng, 1, (0.1, 1.2), (0.0, 1.3));
        if (0..3).any(|j| p[j] < r.domain.min[j] || p[j] > r.domain.max[j]) {
            continue;
        }
        sum2 += (m.eval_coords(0, &p) - r.eval(&p)).powi(2);
        tested += 1;
    }
    let off = (sum2 / tested as f64).sqrt();
    assert!(off < 0.5 * rms, "RMS distance to r on fresh points {off}, noise {rms}");
}

/// Relative difference of two L2 figures that is rounding, not a worse fit
/// (interior-point optima are accurate to about 1e-8 relative; figures are
/// read to four digits).
const ROUNDING: f64 = 1e-9;

/// Monotone in the cap: at a size too small for the data (N = 7 for the
/// noisy 7/4 rational, so that caps near the data's scatter bind), the
/// best L2 of every split under caps from just above the smallest feasible
/// one to far above the uncapped fit's own error, then without a cap,
/// never rises as the cap loosens (to rounding, [`ROUNDING`]); caps at or
/// above the uncapped fit's error give its L2. (Before the best-L2 search a size's L2 came
/// from the band polish of the max-margin fit, which a loose band puts far
/// from the data: the gray tape's 35 coefficients had L2 0.3645 at dt 10
/// and 0.907 at dt 20.)
#[test]
fn a_looser_cap_never_gives_a_worse_l2() {
    let (data, _, _) = noisy_rational();
    let n = 7;
    let (free, linf) = best_l2(&data, f64::INFINITY, SearchMode::Fixed(n)).expect("a fit without a cap");
    let mut caps: Vec<f64> = [0.7, 0.8, 0.9, 1.0, 1.5, 3.0, 20.0].iter().map(|f| f * linf).collect();
    caps.push(f64::INFINITY);
    let mut last = f64::INFINITY;
    let mut seen = vec![];
    for &dt in &caps {
        let Some((l2, _)) = best_l2(&data, dt, SearchMode::Fixed(n)) else {
            assert!(dt < linf, "no fit at cap {dt} above the uncapped fit's error {linf}");
            continue;
        };
        seen.push((dt, l2));
        // To rounding: where two paths reach the same optimum, the band
        // polish may land a few ulps below the uncapped search.
        assert!(l2 <= last * (1.0 + ROUNDING), "L2 rose from {last} to {l2} as the cap loosened to {dt}: {seen:?}");
        if dt >= linf {
            assert!(
                (l2 - free).abs() <= ROUNDING * free,
                "cap {dt} holds the uncapped fit (error {linf}): {l2} {free}"
            );
        }
        last = l2;
    }
    assert!(seen.iter().filter(|(dt, _)| *dt < linf).count() >= 2, "too few binding caps fit: {seen:?}");
}

/// The best-L2 search of a size, without a cap and with one, returns the
/// same model with 1 and with 2 threads.
#[test]
fn thread_count_does_not_change_the_best_l2_model() {
    let (data, _, _) = noisy_rational();
    for dt in [f64::INFINITY, 0.3] {
        let mut models = vec![];
        for threads in [1, 2] {
            let mut s = settings(ToleranceKind::Absolute, dt, SearchMode::Fixed(9));
            s.threads = threads;
            let rep = fit(&data, &s, &NoProgress).unwrap();
            assert_verified(&rep);
            models.push(rep.model);
        }
        assert_eq!(models[0], models[1], "dt {dt}");
    }
}

/// No tolerance goes only with a fixed size and the L2 objective: a
/// minimal-count search, a smallest-dt search, another objective and an
/// outlier budget are settings errors that say why.
#[test]
fn no_tolerance_needs_a_size_and_the_l2_objective() {
    let (data, _, _) = noisy_rational();
    let none = f64::INFINITY;
    let mut cases = vec![
        (settings(ToleranceKind::Absolute, none, SearchMode::MinCoeffs), "--coeffs N"),
        (settings(ToleranceKind::Absolute, none, SearchMode::MinDt(9)), "--coeffs N"),
    ];
    let mut s = settings(ToleranceKind::Absolute, none, SearchMode::Fixed(9));
    s.qp.objective = ratbrdf::Objective::MinNorm;
    cases.push((s, "L2 objective"));
    let mut s = settings(ToleranceKind::Absolute, none, SearchMode::Fixed(9));
    s.max_outliers = Some(ratbrdf::OutlierBudget::Count(3));
    cases.push((s, "--max-outliers"));
    for (s, want) in cases {
        match fit(&data, &s, &NoProgress) {
            Err(Error::Settings(m)) => assert!(m.contains("--dt none") && m.contains(want), "{m}"),
            other => panic!("expected a settings error naming {want}, got {:?}", other.map(|r| summary(&r))),
        }
    }
}

/// A split asked for alone (`--np`, no more open splits than
/// `BEST_L2_CANDIDATES`) gets its full search without the probe that ranks
/// the splits of a size; that search takes the probe's steps first, so the
/// model is bit for bit the one the same split gives as the winner of its
/// size, where it was probed and ranked (N = 11 on the noisy rational: ten
/// splits, more than the eight candidates). Under a cap that binds (0.15,
/// below the uncapped fit's error of about 0.16) fewer splits are open and
/// neither run probes; the split's capped search is the same alone.
#[test]
fn a_split_alone_gives_the_model_it_gives_in_its_size() {
    let (data, _, _) = noisy_rational();
    for dt in [f64::INFINITY, 0.15] {
        let rep = fit(&data, &settings(ToleranceKind::Absolute, dt, SearchMode::Fixed(11)), &NoProgress).unwrap();
        assert_verified(&rep);
        let open = rep.channels[0].sizes[0].splits.iter().filter(|s| s.status != ratbrdf::fit::SplitStatus::Infeasible);
        let open = open.count();
        assert!(dt.is_finite() || open > 8, "the size must have more open splits than candidates:\n{}", summary(&rep));
        let best = rep.channels[0].best.as_ref().unwrap();
        let alone =
            fit(&data, &settings(ToleranceKind::Absolute, dt, SearchMode::Split(best.np, best.nq)), &NoProgress)
                .unwrap();
        assert_verified(&alone);
        assert_eq!(alone.model, rep.model, "dt {dt}: split {}/{}", best.np, best.nq);
    }
}
