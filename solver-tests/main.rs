//! Solver tests: small certified problems, stiff and extreme cases.
//!
//! All data are synthetic, in the native coordinates
//! `(tl, tv cos dphi, tv sin dphi)` unless a test says otherwise, with a few
//! hundred samples so that every test runs in well under 10 s in release
//! mode. The exceptions read the measured files (the bundled `data/` copy,
//! or `../shared/data`, skipped when it is absent): the verdict and answer
//! fixtures (`verdicts`) and the dense L2 figure; the slow ones among them
//! are `#[ignore]`d and run with `--include-ignored`. Each test states its
//! expected outcome in its doc comment.

mod best_l2;
mod common;
mod spikes;
mod verdicts;

use common::*;
use ratbrdf::data::parse_alta;
use ratbrdf::eval::basis::{max_degrees, multi_indices, Tables, MAX_DEGREE};
use ratbrdf::eval::{DomainMap, Poly};
use ratbrdf::fit::poles::Positivity;
use ratbrdf::fit::SplitStatus;
use ratbrdf::{
    fit, Basis, ChannelStatus, DegreeCaps, Error, NoProgress, Objective, Parametrization, SearchMode, SizeVerdict,
    ToleranceKind,
};
use std::f64::consts::PI;
use std::path::Path;

// ---------------------------------------------------------------------------
// 1. Exact rational recovery
// ---------------------------------------------------------------------------

/// Bounding box of row-major 3-D points.
fn bbox(x: &[f64]) -> DomainMap {
    let mut min = vec![f64::INFINITY; 3];
    let mut max = vec![f64::NEG_INFINITY; 3];
    for p in x.chunks(3) {
        for j in 0..3 {
            min[j] = min[j].min(p[j]);
            max[j] = max[j].max(p[j]);
        }
    }
    DomainMap { min, max }
}

const R_NP: usize = 7;
const R_NQ: usize = 4;

/// A reference rational function `r = P / Q` in the Chebyshev basis on a
/// domain box, evaluated like the model evaluator does (map to `[-1, 1]^3`,
/// 1-D tables, tensor terms).
struct Reference {
    domain: DomainMap,
    p: Poly,
    q: Poly,
}

impl Reference {
    fn eval(&self, x: &[f64]) -> f64 {
        let mut u = [0.0; 3];
        self.domain.to_unit(x, &mut u);
        let mut all = self.p.indices.clone();
        all.extend(self.q.indices.iter().cloned());
        let t = Tables::new(Basis::Chebyshev, &u, &max_degrees(&all, 3));
        self.p.eval_tables(&t) / self.q.eval_tables(&t)
    }
}

/// `r = P / Q` on `domain`, with the engine's term order
/// (`multi_indices(3, caps, false, n)` with no caps): `P` has 7 terms
/// (degree <= 1 and three of degree 2), `Q` the 4 terms of degree <= 1.
/// `P >= 3 - 2.55 > 0` and `Q >= 1 - 0.75 > 0` on the box, so `r` lies in
/// about `[0.26, 12]`.
fn reference_rational(domain: DomainMap) -> Reference {
    let caps = vec![MAX_DEGREE; 3];
    let idx = multi_indices(3, &caps, false, R_NP.max(R_NQ)).unwrap();
    Reference {
        domain,
        p: Poly { indices: idx[..R_NP].to_vec(), coeffs: vec![3.0, 0.4, -0.6, 0.8, 0.3, 0.2, -0.25] },
        q: Poly { indices: idx[..R_NQ].to_vec(), coeffs: vec![1.0, 0.2, 0.3, -0.25] },
    }
}

fn rational_samples() -> (ratbrdf::data::Dataset, Reference) {
    let mut rng = Rng::new(1);
    let x = random_native(&mut rng, 300, (0.1, 1.2), (0.0, 1.3));
    let r = reference_rational(bbox(&x));
    let data = dataset_from(Parametrization::Native, x, |p| r.eval(p));
    (data, r)
}

/// Samples of a rational function `r = P / Q` of size 7/4 with a relative
/// tolerance of 1e-6, fitted at exactly that split (`Split(7, 4)`): the
/// split is feasible, and the fitted function matches `r` to relative 1e-5
/// on 2000 fresh points inside the domain box.
#[test]
fn exact_rational_recovery_at_its_own_size() {
    let (data, r) = rational_samples();
    let s = settings(ToleranceKind::Relative, 1e-6, SearchMode::Split(R_NP, R_NQ));
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let m = rep.model.as_ref().unwrap();
    assert_eq!(m.channels[0].p.coeffs.len(), R_NP);
    assert_eq!(m.channels[0].q.coeffs.len(), R_NQ);
    assert_eq!(m.domain, r.domain, "the domain box is the samples' bounding box");
    let mut rng = Rng::new(99);
    let mut worst: f64 = 0.0;
    let mut tested = 0;
    while tested < 2000 {
        let p = random_native(&mut rng, 1, (0.1, 1.2), (0.0, 1.3));
        if (0..3).any(|j| p[j] < r.domain.min[j] || p[j] > r.domain.max[j]) {
            continue;
        }
        let (want, got) = (r.eval(&p), m.eval_coords(0, &p));
        worst = worst.max(((got - want) / want).abs());
        tested += 1;
    }
    assert!(worst < 1e-5, "largest relative deviation from r on fresh points: {worst:e}\n{}", summary(&rep));
}

/// The L2 objective (`Objective::L2`) on the samples of the 7/4 rational
/// with a wide band (relative 0.3): the min-norm fit only has to stay inside
/// the band, the least-squares fit inside it must come back to `r` itself
/// (its L2 error a small fraction of the min-norm one), and it is verified
/// like any other fit.
#[test]
fn l2_objective_recovers_the_rational_inside_a_wide_band() {
    let (data, _) = rational_samples();
    let run = |objective| {
        let mut s = settings(ToleranceKind::Relative, 0.3, SearchMode::Split(R_NP, R_NQ));
        s.qp.objective = objective;
        let rep = fit(&data, &s, &NoProgress).unwrap();
        assert_verified(&rep);
        rep.channels[0].best.as_ref().unwrap().l2
    };
    let min_norm = run(Objective::MinNorm);
    let l2 = run(Objective::L2);
    assert!(l2 < 1e-3 * min_norm, "L2 objective {l2:e}, min-norm {min_norm:e}");
}

/// The yellow dense retro half (from `../shared/data`; skipped without it)
/// in back coordinates at dt 0.5, split 53/47 of `N = 100`: the L2 fit is
/// verified and below issue 11's target, L2 <= 0.10 (0.0973 with the
/// descended witnesses of the L2 steps; 0.1056 before, when its
/// Gauss-Newton steps gave up on a dip of `Q` at the box's edge). Takes
/// 6-10 s in release mode: run on demand with
/// `cargo test --release --test solver -- --ignored l2_fit`.
#[test]
#[ignore]
fn l2_fit_of_the_dense_file_at_100_meets_the_target() {
    let Some(data) = dense_yellow() else { return };
    // The CLI's defaults (`fit FILE --param back --retro-half --dt 0.5
    // --coeffs 100 --np 53`).
    let mut s = ratbrdf::FitSettings {
        parametrization: Parametrization::Back,
        mode: SearchMode::Split(53, 47),
        ..ratbrdf::FitSettings::default()
    };
    s.tolerance.dt = 0.5;
    s.selection.retro_half = true;
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let l2 = rep.channels[0].best.as_ref().unwrap().l2;
    assert!(l2 <= 0.10, "L2 {l2}:\n{}", summary(&rep));
}

/// The gray tape's 15 degree incidence alone (from `../shared/data`;
/// skipped without it), back coordinates, the degree in `tl` capped at 0
/// by the single incidence: with `P` and `Q` complete in plane degree 9
/// (55 terms each) no fit is within 0.5 (certified), while 35
/// coefficients fit within 6.5. A 3-D fit restricted to that incidence is
/// such a 2-D fit, so this is the README's reason why the file has no
/// fit at dt 0.5 (`docs/benchmarks.md`, "the gray tape one incidence at
/// a time"; measured 2026-12-24: plane degree 15 is certified
/// infeasible too, and 6.06 is the smallest dt at 35).
#[test]
fn gray_tape_15_degree_incidence_needs_more_than_plane_degree_nine() {
    let Some(data) = dense_gray() else { return };
    let run = |dt: f64, np: usize, nq: usize| {
        let mut s = ratbrdf::FitSettings {
            parametrization: Parametrization::Back,
            mode: SearchMode::Split(np, nq),
            ..ratbrdf::FitSettings::default()
        };
        s.tolerance.dt = dt;
        s.selection.retro_half = true;
        s.selection.min = Some(vec![0.2, -9.0, -9.0]);
        s.selection.max = Some(vec![0.3, 9.0, 9.0]);
        fit(&data, &s, &NoProgress).unwrap()
    };
    // With `tl` capped at 0, the first 55 terms of the total-degree order
    // are those of plane degree 9 or less.
    let degree = |k: &Vec<u32>| k.iter().sum::<u32>();
    let terms = multi_indices(3, &[0, 31, 31], false, 56).unwrap();
    assert_eq!((degree(&terms[54]), degree(&terms[55])), (9, 10));
    let rep = run(0.5, 55, 55);
    assert_eq!(rep.channels[0].samples, 26_569, "{}", summary(&rep));
    assert_all_infeasible(&rep);
    assert_verified(&run(6.5, 12, 23));
}

/// The same samples with one coefficient fewer (`Fixed(10)`, all splits
/// 1/9 .. 9/1): every split is certified infeasible (not undecided), the
/// size verdict is infeasible and no model is returned.
#[test]
fn exact_rational_one_coefficient_fewer_is_infeasible() {
    let (data, _) = rational_samples();
    let s = settings(ToleranceKind::Relative, 1e-6, SearchMode::Fixed(R_NP + R_NQ - 1));
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_all_infeasible(&rep);
    assert_eq!(rep.channels[0].sizes.len(), 1);
    assert_eq!(rep.channels[0].sizes[0].splits.len(), R_NP + R_NQ - 2);
    assert_eq!(rep.channels[0].status, ChannelStatus::NoFit);
}

// ---------------------------------------------------------------------------
// 2. Conflicting duplicates
// ---------------------------------------------------------------------------

/// 200 smooth samples plus two samples at the same point with values 1 and
/// 2, absolute `dt = 0.1`: the segments `[0.9, 1.1]` and `[1.9, 2.1]` at one
/// point cannot both hold, so every size tried (MinCoeffs, N = 2 .. 12) is
/// certified infeasible, the report is `Ok` with status no-fit, and there is
/// no model.
#[test]
fn conflicting_duplicates_are_infeasible_at_every_size() {
    let mut rng = Rng::new(2);
    let mut x = random_native(&mut rng, 200, (0.1, 1.2), (0.0, 1.3));
    let mut y: Vec<f64> = x.chunks(3).map(|p| 1.5 + 0.2 * p[1]).collect();
    let dup = native(0.6, 0.5, 0.7);
    for v in [1.0, 2.0] {
        x.extend_from_slice(&dup);
        y.push(v);
    }
    let data = dataset(Parametrization::Native, x, y);
    let mut s = settings(ToleranceKind::Absolute, 0.1, SearchMode::MinCoeffs);
    s.max_coeffs = 12;
    let rep = fit(&data, &s, &NoProgress).expect("an infeasible problem is a status, not an error");
    assert_all_infeasible(&rep);
    assert_eq!(rep.channels[0].status, ChannelStatus::NoFit);
    let tried: Vec<usize> = rep.channels[0].sizes.iter().map(|z| z.n).collect();
    assert_eq!(tried.last(), Some(&12), "the search goes up to max_coeffs: {tried:?}");
}

// ---------------------------------------------------------------------------
// 3. Zero-width intervals
// ---------------------------------------------------------------------------

/// A `#VS 2` file whose intervals have `lo == hi` (values `exp(sin 3 tl) +
/// cos(2 tv cos dphi)`, not a polynomial), read with `parse_alta`: a
/// zero-width segment admits no strictly feasible point, so every size is
/// certified infeasible; the report is `Ok` with status no-fit, no model.
#[test]
fn zero_width_intervals_are_infeasible_not_an_error() {
    let mut rng = Rng::new(3);
    let x = random_native(&mut rng, 150, (0.1, 1.2), (0.0, 1.3));
    let mut text = String::from("#DIM 3 1\n#VS 2\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n");
    for p in x.chunks(3) {
        let v = (3.0 * p[0]).sin().exp() + (2.0 * p[1]).cos();
        text += &format!("{:?} {:?} {:?} {v:?} {v:?} {v:?}\n", p[0], p[1], p[2]);
    }
    let data = parse_alta(&text, Path::new("zero-width.dat"), None).unwrap();
    assert!(data.bounds.as_ref().unwrap().iter().all(|b| b[0] == b[1]));
    let mut s = settings(ToleranceKind::Absolute, 0.5, SearchMode::MinCoeffs);
    s.max_coeffs = 10;
    let rep = fit(&data, &s, &NoProgress).expect("an infeasible problem is a status, not an error");
    assert_all_infeasible(&rep);
    assert_eq!(rep.channels[0].status, ChannelStatus::NoFit);
}

// ---------------------------------------------------------------------------
// 4. Twelve decades of values
// ---------------------------------------------------------------------------

/// `y = 10^(12 u - 6)`, `u = (tl - 0.1) / 1.1`: values from 1e-6 to 1e6
/// along `tl` (the other coordinates random), 300 samples.
fn twelve_decades() -> ratbrdf::data::Dataset {
    let mut rng = Rng::new(4);
    let mut x = random_native(&mut rng, 298, (0.1, 1.2), (0.0, 1.3));
    // make sure both ends of the range are sampled
    x.extend_from_slice(&native(0.1, 0.5, 0.3));
    x.extend_from_slice(&native(1.2, 0.5, 0.3));
    dataset_from(Parametrization::Native, x, |p| 10f64.powf(12.0 * (p[0] - 0.1) / 1.1 - 6.0))
}

/// Twelve decades with a relative tolerance of 1 % (positive clamp on),
/// MinCoeffs up to 30 coefficients with the `tl` degree cap raised to 31 (the
/// other axes capped at 0, the values do not depend on them): the engine
/// finds a verified fit (0 samples outside) at some size <= 30.
#[test]
fn twelve_decades_relative_tolerance() {
    let data = twelve_decades();
    let mut s = settings(ToleranceKind::Relative, 0.01, SearchMode::MinCoeffs);
    s.degree_caps = DegreeCaps::Manual(vec![31, 0, 0]);
    s.max_coeffs = 30;
    let rep = fit(&data, &s, &NoProgress).unwrap();
    eprintln!("{}", summary(&rep));
    assert_verified(&rep);
    assert!(coeffs(&rep) <= 30);
    assert_eq!(rep.verification.as_ref().unwrap().outside, 0);
}

/// Twelve decades with an absolute tolerance of 1e4 (1 % of the largest
/// value): a verified fit exists at some size <= 30.
#[test]
fn twelve_decades_absolute_tolerance() {
    let data = twelve_decades();
    let mut s = settings(ToleranceKind::Absolute, 1e4, SearchMode::MinCoeffs);
    s.degree_caps = DegreeCaps::Manual(vec![31, 0, 0]);
    s.max_coeffs = 30;
    let rep = fit(&data, &s, &NoProgress).unwrap();
    eprintln!("{}", summary(&rep));
    assert_verified(&rep);
    assert!(coeffs(&rep) <= 30);
}

// ---------------------------------------------------------------------------
// 5. Grazing directions and the normal
// ---------------------------------------------------------------------------

/// Grid in native coordinates: `tl` in 0.1 .. 1.5690 (89.9 degrees), `tv`
/// in 0 (the normal, once per incidence) .. 1.5690, 12 azimuths.
fn grazing_grid() -> ratbrdf::data::Dataset {
    let graze = 1.5690;
    let mut x = vec![];
    for i in 0..6 {
        let tl = 0.1 + (graze - 0.1) * i as f64 / 5.0;
        x.extend_from_slice(&native(tl, 0.0, 0.0));
        for j in 1..6 {
            let tv = graze * j as f64 / 5.0;
            for k in 0..12 {
                let dphi = -PI + 2.0 * PI * k as f64 / 12.0;
                x.extend_from_slice(&native(tl, tv, dphi));
            }
        }
    }
    dataset_from(Parametrization::Native, x, |p| 1.0 + 0.5 * p[1].hypot(p[2]).cos())
}

fn grazing_case(param: Parametrization) {
    let data = grazing_grid();
    let conv = data.to_param(param);
    assert!(conv.x.iter().all(|v| v.is_finite()), "{param:?} coordinates must be finite");
    let mut s = settings(ToleranceKind::Absolute, 0.05, SearchMode::MinCoeffs);
    s.parametrization = param;
    s.max_coeffs = 30;
    let rep = fit(&data, &s, &NoProgress).unwrap();
    eprintln!("{param:?}: {}", summary(&rep));
    assert_verified(&rep);
    let m = rep.model.as_ref().unwrap();
    m.check().unwrap();
    assert!(m.domain.min.iter().chain(&m.domain.max).all(|v| v.is_finite()));
    for i in 0..conv.len() {
        let f = m.eval_coords(0, conv.xi(i));
        assert!(f.is_finite(), "value at sample {i}: {f}");
        assert!((f - conv.yi(i, 0)).abs() <= 0.05 * (1.0 + 1e-9), "sample {i}: {f} vs {}", conv.yi(i, 0));
    }
}

/// `1 + 0.5 cos tv` sampled up to 89.9 degrees in `tl` and `tv` and at the
/// normal, fitted in the back-vector parametrization (absolute 0.05): every
/// converted coordinate is finite, and a verified fit is found (N <= 30)
/// whose values at the samples are finite and inside their segments.
#[test]
fn grazing_and_normal_back() {
    grazing_case(Parametrization::Back);
}

/// As [`grazing_and_normal_back`], in the light-view parametrization.
#[test]
fn grazing_and_normal_light_view() {
    grazing_case(Parametrization::LightView);
}

// ---------------------------------------------------------------------------
// 6. Degenerate data
// ---------------------------------------------------------------------------

/// A single sample (degenerate domain box): fitted with N = 2, verified.
#[test]
fn single_sample() {
    let data = dataset(Parametrization::Native, native(0.5, 0.3, 1.0).to_vec(), vec![0.7]);
    let s = settings(ToleranceKind::Absolute, 0.1, SearchMode::MinCoeffs);
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    assert_eq!(coeffs(&rep), 2);
    let f = rep.model.as_ref().unwrap().eval_coords(0, data.xi(0));
    assert!((f - 0.7).abs() <= 0.1, "{f}");
}

/// 300 zero samples with the positive clamp (segments `[0, dt]`,
/// `dt = 0.1`): fitted with N = 2, verified, values in `[0, 0.1]`.
#[test]
fn all_zero_data() {
    let mut rng = Rng::new(6);
    let x = random_native(&mut rng, 300, (0.1, 1.2), (0.0, 1.3));
    let data = dataset_from(Parametrization::Native, x, |_| 0.0);
    let s = settings(ToleranceKind::Absolute, 0.1, SearchMode::MinCoeffs);
    assert!(s.tolerance.positive);
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    assert_eq!(coeffs(&rep), 2);
    let m = rep.model.as_ref().unwrap();
    for i in 0..data.len() {
        let f = m.eval_coords(0, data.xi(i));
        assert!((0.0..=0.1).contains(&f), "{f}");
    }
}

/// 300 samples of the constant 0.8 (absolute `dt = 0.1`): fitted with N = 2
/// and an L2 error below `dt`.
#[test]
fn constant_data() {
    let mut rng = Rng::new(7);
    let x = random_native(&mut rng, 300, (0.1, 1.2), (0.0, 1.3));
    let data = dataset_from(Parametrization::Native, x, |_| 0.8);
    let s = settings(ToleranceKind::Absolute, 0.1, SearchMode::MinCoeffs);
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    assert_eq!(coeffs(&rep), 2);
    let l2 = rep.verification.as_ref().unwrap().l2[0];
    assert!(l2 < 0.1, "L2 {l2}");
    assert!(rep.channels[0].best.as_ref().unwrap().l2 < 0.1);
}

// ---------------------------------------------------------------------------
// 7. Thread count
// ---------------------------------------------------------------------------

/// A small MinCoeffs search run with 1 and with 2 worker threads returns
/// the identical model (same split, same coefficients bit for bit) and the
/// same sizes and verdicts.
#[test]
fn thread_count_does_not_change_the_model() {
    let mut rng = Rng::new(8);
    let x = random_native(&mut rng, 250, (0.1, 1.2), (0.0, 1.3));
    let data =
        dataset_from(Parametrization::Native, x, |p| 0.5 + (1.5 * p[0]).cos() * (1.0 + 0.3 * p[1]) + 0.2 * p[2] * p[2]);
    let mut s = settings(ToleranceKind::Absolute, 0.02, SearchMode::MinCoeffs);
    s.max_coeffs = 24;
    s.threads = 1;
    let one = fit(&data, &s, &NoProgress).unwrap();
    s.threads = 2;
    let two = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&one);
    assert_verified(&two);
    eprintln!("{}", summary(&one));
    assert_eq!(one.model, two.model);
    assert_eq!(size_verdicts(&one), size_verdicts(&two));
}

/// The bundled sparse yellow retro half at dt 1.5 (the default job): sizes
/// that stop at their first feasible batch, warm starts between splits and
/// sizes. 1, 2 and 3 threads solve the same splits (batches are a constant,
/// not the thread count) and return the same model and the same per-split
/// statuses.
#[test]
fn thread_count_does_not_change_an_early_stopping_search() {
    let (data, mut s) = default_job();
    let mut runs = vec![];
    for t in [1, 2, 3] {
        s.threads = t;
        runs.push(fit(&data, &s, &NoProgress).unwrap());
    }
    assert_verified(&runs[0]);
    // Some size stopped early: fewer splits solved than it has.
    assert!(runs[0].channels[0].sizes.iter().any(|z| z.splits.len() < z.n - 1), "{}", summary(&runs[0]));
    for r in &runs[1..] {
        assert_eq!(r.model, runs[0].model);
        assert_eq!(split_outcomes(r), split_outcomes(&runs[0]));
    }
}

/// The yellow dense retro half (from `../shared/data`; skipped without it)
/// in back coordinates at dt 0.5, the search of issue 10: the bisection's
/// answer (N = 65) is lowered to 64 by a cold recheck of the split 22/42,
/// which runs side by side with the completion of N = 65 and the solve
/// ahead of N = 63's pruned splits (`Ctx::recheck_below`; measured
/// 2026-12-23, `docs/benchmarks.md`). 1 and 2 threads
/// give the same model, size verdicts and per-split statuses and rounds. Takes
/// about 70 s in release mode: run on demand with
/// `cargo test --release --test solver -- --ignored thread_count`.
#[test]
#[ignore]
fn thread_count_does_not_change_a_search_lowered_by_a_recheck() {
    let Some(data) = dense_yellow() else { return };
    let mut s = ratbrdf::FitSettings { parametrization: Parametrization::Back, ..ratbrdf::FitSettings::default() };
    s.tolerance.dt = 0.5;
    s.selection.retro_half = true;
    let mut runs = vec![];
    for t in [1, 2] {
        s.threads = t;
        runs.push(fit(&data, &s, &NoProgress).unwrap());
    }
    assert_verified(&runs[0]);
    // The path this test is about: the bisection found N = 65 feasible,
    // and the recheck of N = 64 lowered the answer to it. A change that
    // lowers the answer further (the answers fixture allows it) takes
    // another path: then this test needs another search a recheck lowers.
    let n = runs[0].model.as_ref().unwrap().channels[0].coeff_count();
    let sizes = &runs[0].channels[0].sizes;
    let found = |n: usize| sizes.iter().any(|z| z.n == n && z.verdict == SizeVerdict::Feasible);
    assert!(n == 64 && found(65), "not the path of 2026-12-23 (N = {n}):\n{}", summary(&runs[0]));
    assert_eq!(size_verdicts(&runs[1]), size_verdicts(&runs[0]));
    assert_eq!(runs[1].model, runs[0].model);
    assert_eq!(split_outcomes(&runs[1]), split_outcomes(&runs[0]));
}

/// The bundled default job: the answer's note says what the infeasibility
/// proofs below it cover (the weakest proof margin) and the fit's own
/// margin, which is positive and finite; every solved infeasible split has
/// a proof margin of at most 1e-4 (`MIN_FARKAS_BOUND`).
#[test]
fn minimality_is_stated_with_the_proofs_margin() {
    let (data, s) = default_job();
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let ch = &rep.channels[0];
    let best = ch.best.as_ref().unwrap();
    assert!(best.fit_margin > 0.0 && best.fit_margin.is_finite(), "{}", best.fit_margin);
    let n = best.np + best.nq;
    let weakest = ch
        .sizes
        .iter()
        .filter(|z| z.n < n)
        .flat_map(|z| &z.splits)
        .filter(|x| x.status == SplitStatus::Infeasible && x.qps > 0)
        .map(|x| {
            assert!(x.proof_margin >= 0.0 && x.proof_margin <= 1e-4, "{}/{}: {}", x.np, x.nq, x.proof_margin);
            x.proof_margin
        })
        .fold(0.0f64, f64::max);
    let note = ch.notes.iter().find(|t| t.starts_with(&format!("N = {n} is minimal"))).expect("a minimality note");
    assert!(note.contains(&format!("{weakest:.1e}")), "{note}");
    assert!(note.contains(&format!("{:.1e}", best.fit_margin)), "{note}");
}

/// The bundled default job: every split of the size just below the answer
/// is decided by a solve of its own, none only by dominance from another
/// size's (weak) certificates (`Ctx::solve_pruned`; before it, 6 of the 12
/// splits of N = 13 had 0 QPs). The answer is the same N = 14.
#[test]
fn the_size_below_the_answer_is_solved_split_by_split() {
    let (data, s) = default_job();
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let ch = &rep.channels[0];
    let best = ch.best.as_ref().unwrap();
    let n = best.np + best.nq;
    assert_eq!(n, 14, "{}", summary(&rep));
    let below = ch.sizes.iter().rfind(|z| z.n == n - 1).expect("the size below the answer was probed");
    assert_eq!(below.verdict, ratbrdf::SizeVerdict::Infeasible);
    for x in &below.splits {
        assert!(x.qps > 0, "split {}/{} of N = {} was not solved", x.np, x.nq, below.n);
    }
}

// ---------------------------------------------------------------------------
// 8. Pole safety between incidences
// ---------------------------------------------------------------------------

/// Three incidences only (15, 30, 60 degrees), 120 random views each, of a
/// retro lobe `0.2 + 2 exp(-|x - retro|^2 / 0.1)` (`retro = (tl, tl, 0)`).
fn three_incidences() -> ratbrdf::data::Dataset {
    let mut rng = Rng::new(9);
    let mut x = vec![];
    for tl in [15f64, 30.0, 60.0].map(f64::to_radians) {
        x.extend(random_native(&mut rng, 120, (tl, tl), (0.0, 1.3)));
    }
    dataset_from(Parametrization::Native, x, |p| {
        let d2 = (p[1] - p[0]).powi(2) + p[2] * p[2];
        0.2 + 2.0 * (-d2 / 0.1).exp()
    })
}

/// Panics unless `Q > 0` at every point of a uniform 41^3 grid over the
/// model's domain box (independent of the engine's Chebyshev-Lobatto grids:
/// they share only the coordinates 0, +-0.5 and +-1).
fn assert_pole_free_41(rep: &ratbrdf::FitReport) {
    let m = rep.model.as_ref().unwrap();
    let (mut qmin, mut at, mut negative) = (f64::INFINITY, [0.0; 3], 0);
    on_grid_41(m, |u, _, q| {
        if q <= 0.0 || q.is_nan() {
            negative += 1;
        }
        if q < qmin {
            (qmin, at) = (q, u);
        }
    });
    let ch = &m.channels[0];
    let rel = qmin / ch.q.abs_sum();
    assert!(
        negative == 0,
        "pole: Q <= 0 at {negative} of 41^3 grid points; min Q = {qmin:e} (Q / sum|b| = {rel:e}) at u = {at:?}; \
         split {}/{}, engine's own min Q / sum|b| = {:e}",
        ch.p.coeffs.len(),
        ch.q.coeffs.len(),
        rep.verification.as_ref().unwrap().q_min_rel,
    );
}

/// Three incidences with `DegreeCaps::Manual([4, 6, 6])`, so that `Q` is
/// not determined by the samples between incidences (the situation where
/// poles appeared in practice), absolute 0.2, `Fixed(35)` (all 34 splits,
/// best by L2). Expected: the returned model is verified and `Q > 0` at
/// every point of an independent uniform 41^3 grid over the domain box.
///
/// Before the positivity certificate, the engine returned split 3/32 (its own check: min `Q / sum|b|`
/// of about +1e-4 on the 25^3 grid) with `Q / sum|b|` of about -2e-4 at
/// `u = (0.75, 1, 0)`, i.e. `tl` = 54 degrees, between the 30 and 60 degree
/// incidences, at the edge of the sampled views (`tv cos dphi = 1.3`).
#[test]
fn no_pole_between_incidences() {
    let data = three_incidences();
    let mut s = settings(ToleranceKind::Absolute, 0.2, SearchMode::Fixed(35));
    s.degree_caps = DegreeCaps::Manual(vec![4, 6, 6]);
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    assert_pole_free_41(&rep);
}

/// As [`no_pole_between_incidences`] at one split, `Split(5, 25)` with
/// absolute 0.1 (0.2 s): expected pole-free on the 41^3 grid.
///
/// Before the positivity certificate (`ratbrdf::poles`), the engine returned `Q < 0` at 5 grid points around `u = (0.5, 0.75, 0)` (min
/// `Q / sum|b|` about -2.5e-4; the engine's own grid minimum is +2.9e-5), i.e.
/// `tl` = 49 degrees, `tv cos dphi` = 0.98, `tv sin dphi` = 0: inside the
/// sampled view range, next to the retro peak, between two incidences.
#[test]
fn no_pole_between_incidences_single_split() {
    let data = three_incidences();
    let mut s = settings(ToleranceKind::Absolute, 0.1, SearchMode::Split(5, 25));
    s.degree_caps = DegreeCaps::Manual(vec![4, 6, 6]);
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    assert_pole_free_41(&rep);
}

/// The same data at the search's own answer (MinCoeffs up to 30, absolute
/// 0.15, which settles at N = 14): verified and pole-free on the 41^3 grid.
#[test]
fn no_pole_between_incidences_min_coeffs() {
    let data = three_incidences();
    let mut s = settings(ToleranceKind::Absolute, 0.15, SearchMode::MinCoeffs);
    s.degree_caps = DegreeCaps::Manual(vec![4, 6, 6]);
    s.max_coeffs = 30;
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    assert_pole_free_41(&rep);
}

// ---------------------------------------------------------------------------
// 9. High degree: monomial against Chebyshev
// ---------------------------------------------------------------------------

/// `exp(sin(3 x))` along `x = tv cos dphi` in `[-1.3, 1.3]` (tl = 0.5,
/// `tv sin dphi = 0`), 200 evenly spaced samples.
fn one_dimensional() -> ratbrdf::data::Dataset {
    let n = 200;
    let x: Vec<f64> = (0..n)
        .flat_map(|i| {
            let t = -1.3 + 2.6 * i as f64 / (n - 1) as f64;
            [0.5, t, 0.0]
        })
        .collect();
    dataset_from(Parametrization::Native, x, |p| (3.0 * p[1]).sin().exp())
}

/// [`one_dimensional`] data, degree caps `[0, 15, 0]` (one effective
/// dimension, degree up to 15 in `P` and `Q`: 16 terms each), absolute
/// tolerance `dt`, MinCoeffs up to 32 (so the gallop probes 16/16).
fn high_degree(basis: Basis, dt: f64) -> ratbrdf::FitReport {
    let mut s = settings(ToleranceKind::Absolute, dt, SearchMode::MinCoeffs);
    s.basis = basis;
    s.degree_caps = DegreeCaps::Manual(vec![0, 15, 0]);
    s.max_coeffs = 32;
    fit(&one_dimensional(), &s, &NoProgress).unwrap()
}

/// Monomial basis up to degree 15, absolute 1e-7: whatever the engine
/// returns is sound: either a verified model (0 samples outside, `Q > 0` on
/// the grid) or no model with an undecided or no-fit status, never a model
/// with samples outside.
///
/// Observed: the monomial basis gives the same verdict as Chebyshev at
/// every size probed (16/16, i.e. degree 15 over degree 15, feasible at
/// N = 32; answer N = 24, split 12/12, Linf 7.9e-8): at degree 15 on
/// `[-1, 1]` the monomial design is still well enough conditioned.
#[test]
fn high_degree_monomial_is_sound() {
    let rep = high_degree(Basis::Monomial, 1e-7);
    match &rep.model {
        Some(_) => assert_verified(&rep),
        None => {
            let st = rep.channels[0].status;
            assert!(matches!(st, ChannelStatus::Undecided | ChannelStatus::NoFit), "{st:?}\n{}", summary(&rep));
            assert!(rep.verification.is_none(), "a model was assembled and withheld:\n{}", summary(&rep));
        }
    }
}

/// Chebyshev basis on the same data and tolerance: a verified fit is found;
/// the search probed 16/16 (degree 15 over degree 15, N = 32) and found it
/// feasible, and the answer needs degree >= 10 in `x`.
#[test]
fn high_degree_chebyshev_succeeds() {
    let rep = high_degree(Basis::Chebyshev, 1e-7);
    assert_verified(&rep);
    let n32 = rep.channels[0].sizes.iter().find(|z| z.n == 32).expect("N = 32 probed");
    assert_eq!(n32.verdict, SizeVerdict::Feasible, "{}", summary(&rep));
    let deg = rep.model.as_ref().unwrap().degrees();
    assert_eq!(deg[0], 0);
    assert_eq!(deg[2], 0);
    assert!(deg[1] >= 10, "degrees {deg:?}");
}

/// A witness for [`one_dimensional`]: the linearised least-squares rational
/// `P / Q` of degree 15 / 15 in the Chebyshev basis on `[-1.3, 1.3]`
/// (smallest right singular vector of `[B, -diag(y) B]`). Returns the max
/// error over the samples and `min Q / sum|b|` over 10001 points.
fn witness_16_16() -> (f64, f64) {
    let data = one_dimensional();
    let n = data.len();
    let k = 16;
    let basis_at = |x: f64| {
        let mut t = vec![0.0; k];
        Basis::Chebyshev.eval_1d(x / 1.3, &mut t);
        t
    };
    let mut a = vec![0.0; n * 2 * k];
    for i in 0..n {
        let t = basis_at(data.xi(i)[1]);
        for j in 0..k {
            a[i * 2 * k + j] = t[j];
            a[i * 2 * k + k + j] = -data.yi(i, 0) * t[j];
        }
    }
    let (_, mut z) = smallest_right_singular_vector(&a, n, 2 * k);
    if z[k] < 0.0 {
        z.iter_mut().for_each(|v| *v = -*v);
    }
    let pq = |x: f64| {
        let t = basis_at(x);
        let p: f64 = (0..k).map(|j| z[j] * t[j]).sum();
        let q: f64 = (0..k).map(|j| z[k + j] * t[j]).sum();
        (p, q)
    };
    let err = (0..n).map(|i| {
        let (p, q) = pq(data.xi(i)[1]);
        (p / q - data.yi(i, 0)).abs()
    });
    let err = err.fold(0.0, f64::max);
    let sum_b: f64 = z[k..].iter().map(|v| v.abs()).sum();
    let qmin = (0..=10000).map(|i| pq(-1.3 + 2.6 * i as f64 / 10000.0).1).fold(f64::INFINITY, f64::min);
    (err, qmin / sum_b)
}

/// Chebyshev, `Split(16, 16)` at absolute 1e-8 on [`one_dimensional`]
/// data. The test first builds an explicit witness (degree 15 / 15
/// least-squares rational: max error 7.3e-10 < dt / 10 at every sample, `Q /
/// sum|b|` >= 1.8e-2 on the whole interval), so the split is strictly
/// feasible. Expected: the engine does not certify it infeasible (feasible,
/// or at worst undecided).
///
/// Before margins were scaled by segment width, this was `Infeasible`, and a MinCoeffs search up to 32 at this
/// tolerance reports every size certified infeasible (status no-fit). The
/// max-margin certificate (`qp::decide`) declares infeasible whenever
/// `t* <= MIN_FEASIBLE_MARGIN = 1e-9`, an absolute threshold, while `t*`
/// scales with the segment width: the witness, scaled to `|z|_inf = 1`,
/// has margin 7.2e-11 at dt = 1e-8 (7.7e-10 at 1e-7, 2.2e-12 at 1e-9).
#[test]
fn tight_tolerance_feasible_split_is_not_certified_infeasible() {
    let (err, qrel) = witness_16_16();
    eprintln!("witness: max error {err:e}, min Q / sum|b| {qrel:e}");
    let dt = 1e-8;
    assert!(err < 0.1 * dt, "witness error {err:e}");
    assert!(qrel > 1e-3, "witness min Q / sum|b| {qrel:e}");
    let mut s = settings(ToleranceKind::Absolute, dt, SearchMode::Split(16, 16));
    s.degree_caps = DegreeCaps::Manual(vec![0, 15, 0]);
    let rep = fit(&one_dimensional(), &s, &NoProgress).unwrap();
    let st = rep.channels[0].sizes[0].splits[0].status;
    assert_ne!(st, SplitStatus::Infeasible, "a feasible split was certified infeasible:\n{}", summary(&rep));
    if rep.model.is_some() {
        assert_verified(&rep);
    }
}

// ---------------------------------------------------------------------------
// 10. Bad settings
// ---------------------------------------------------------------------------

/// A time limit too large for a duration (`inf`, `1e300`) means no limit: the
/// fit runs and returns, no panic (it panicked in `Duration::from_secs_f64`).
#[test]
fn huge_time_limits_mean_no_limit() {
    let data = dataset(Parametrization::Native, native(0.5, 0.3, 1.0).to_vec(), vec![0.7]);
    for t in [f64::INFINITY, 1e300] {
        let mut s = settings(ToleranceKind::Absolute, 0.1, SearchMode::MinCoeffs);
        s.time_limit = t;
        let rep = fit(&data, &s, &NoProgress).unwrap();
        assert_eq!(rep.channels[0].status, ChannelStatus::Fitted, "{}", summary(&rep));
    }
}

/// `dt = 0`, `dt < 0`, `dt = NaN`, and `min_coeffs > max_coeffs` are
/// rejected with `Error::Settings` before any solve.
#[test]
fn bad_settings_are_errors() {
    let data = dataset(Parametrization::Native, native(0.5, 0.3, 1.0).to_vec(), vec![0.7]);
    for dt in [0.0, -0.1, f64::NAN] {
        let s = settings(ToleranceKind::Absolute, dt, SearchMode::MinCoeffs);
        match fit(&data, &s, &NoProgress) {
            Err(Error::Settings(m)) => assert!(m.contains("dt"), "{m}"),
            other => panic!("dt = {dt}: expected a settings error, got {:?}", other.map(|r| summary(&r))),
        }
    }
    let mut s = settings(ToleranceKind::Relative, 0.1, SearchMode::MinCoeffs);
    s.min_coeffs = 10;
    s.max_coeffs = 5;
    match fit(&data, &s, &NoProgress) {
        Err(Error::Settings(m)) => assert!(m.contains("max-coeffs"), "{m}"),
        other => panic!("expected a settings error, got {:?}", other.map(|r| summary(&r))),
    }
}

// ---------------------------------------------------------------------------
// Non-negativity between the samples (issue 12, item 1)
// ---------------------------------------------------------------------------

/// Smallest `f` of channel 0 on a uniform 41^3 grid over the domain box
/// (independent of the engine's Chebyshev-Lobatto grids), and where.
fn min_f_41(m: &ratbrdf::eval::Model) -> (f64, [f64; 3]) {
    let (mut fmin, mut at) = (f64::INFINITY, [0.0; 3]);
    on_grid_41(m, |u, p, q| {
        if p / q < fmin {
            (fmin, at) = (p / q, u);
        }
    });
    (fmin, at)
}

/// Calls `visit(u, c P, Q)` of channel 0 at every point `u` of a uniform
/// 41^3 grid over the model's (3-D) domain box.
fn on_grid_41(m: &ratbrdf::eval::Model, mut visit: impl FnMut([f64; 3], f64, f64)) {
    let ev = m.evaluator();
    let k = 41;
    let mut xg = [0.0; 3];
    for a in 0..k {
        for b in 0..k {
            for c in 0..k {
                let u = [a, b, c].map(|i| -1.0 + 2.0 * i as f64 / (k - 1) as f64);
                m.domain.from_unit(&u, &mut xg);
                let (p, q) = ev.parts_unit(0, &xg);
                visit(u, p, q);
            }
        }
    }
}

/// The committed reference model's settings (bundled file, retro half,
/// back, dt 1.5, split 17/31): without the non-negativity proof
/// (`nonneg_proof = false`, the method before 2026-12-17) the verified fit
/// has `P < 0` inside the box (the old reference model evaluated to
/// `-5e-18` at a sample just above grazing), and its certificate names the
/// point; with the proof (the default) the fit is verified with `P >= 0`
/// proven, and `f >= 0` at every point of an independent 41^3 grid.
#[test]
fn fits_are_non_negative_between_the_samples() {
    let (data, mut s) = default_job();
    s.mode = SearchMode::Split(17, 31);
    s.qp.nonneg_proof = false;
    let old = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&old);
    let v = old.verification.as_ref().unwrap();
    let m = old.model.as_ref().unwrap();
    assert!(!m.meta.iter().any(|(k, _)| k == "nonneg"), "no promise without the proof");
    match &v.nonnegativity[0] {
        Positivity::Witness { at, q_rel } => {
            assert!(*q_rel < 0.0, "a point with P < 0: {q_rel:e}");
            // f itself is negative there (the prefactor is positive inside the box).
            let mut x = [0.0; 3];
            m.domain.from_unit(&at[0], &mut x);
            let (p, q) = m.evaluator().parts_unit(0, &x);
            assert!(p / q < 0.0 && q > 0.0, "f = {:e} at u = {:?}", p / q, at[0]);
        }
        other => panic!("without the proof this fit was expected to dip below 0: {other:?}"),
    }

    s.qp.nonneg_proof = true;
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let v = rep.verification.as_ref().unwrap();
    assert!(v.nonnegativity.iter().all(|p| p.is_proven()), "{}", summary(&rep));
    let m = rep.model.as_ref().unwrap();
    assert!(m.meta.iter().any(|(k, v)| k == "nonneg" && v == "proven"));
    let (fmin, at) = min_f_41(m);
    assert!(fmin >= 0.0, "f = {fmin:e} at u = {at:?}");
}

// ---------------------------------------------------------------------------
// Outlier budget (docs/method.md section 9)
// ---------------------------------------------------------------------------

/// Indices of the samples [`spiked_rational`] corrupts.
const SPIKES: [usize; 4] = [17, 101, 180, 263];

/// The 7/4 rational's 300 samples with four of them tripled (far outside a
/// relative band of 1e-3), numbered as lines 1..=300 of a file.
fn spiked_rational() -> ratbrdf::data::Dataset {
    let (mut data, _) = rational_samples();
    for &i in &SPIKES {
        data.y[i] *= 3.0;
    }
    data.lines = (1..=data.len()).collect();
    data
}

fn budget_settings(budget: Option<ratbrdf::OutlierBudget>) -> ratbrdf::FitSettings {
    let mut s = settings(ToleranceKind::Relative, 1e-3, SearchMode::Split(R_NP, R_NQ));
    s.max_outliers = budget;
    s
}

/// Four corrupted samples: without a budget the rational's own split is
/// certified infeasible; with a budget of 4 the L1 selection finds exactly
/// the four, the fit without them is verified on the other 296 samples
/// (excluded from the check, not counted outside), the report lists them
/// with their lines and distances, and the model records them so that
/// `outlier_masks` finds the same four among the samples.
#[test]
fn outlier_budget_leaves_out_exactly_the_corrupted_samples() {
    let data = spiked_rational();
    let plain = fit(&data, &budget_settings(None), &NoProgress).unwrap();
    assert!(plain.model.is_none(), "{}", summary(&plain));
    assert_eq!(plain.channels[0].sizes[0].splits[0].status, SplitStatus::Infeasible, "{}", summary(&plain));

    let rep = fit(&data, &budget_settings(Some(ratbrdf::OutlierBudget::Count(4))), &NoProgress).unwrap();
    assert_verified(&rep);
    let ch = &rep.channels[0];
    assert_eq!(ch.outlier_budget, 4);
    let found: Vec<usize> = ch.outliers.iter().map(|o| o.index).collect();
    assert_eq!(found, SPIKES.to_vec(), "{}", summary(&rep));
    for o in &ch.outliers {
        assert_eq!(o.line, o.index + 1);
        assert!(o.distance > 0.0 && (o.fit < o.segment[0] || o.fit > o.segment[1]), "{o:?}");
        assert_eq!(o.value, data.y[o.index]);
    }
    // Tripled values carry nearly all of the squared error: the warning says so.
    assert!(ch.warnings.iter().any(|w| w.contains("carry most of the error")), "{:?}", ch.warnings);
    let v = rep.verification.as_ref().unwrap();
    assert_eq!((v.outside, v.excluded), (0, 4), "{v:?}");
    // Every kept sample inside its band: Linf within 1e-3 relative of values <= 12.
    assert!(v.linf[0] <= 12.0 * 1e-3, "{v:?}");
    let m = rep.model.as_ref().unwrap();
    let meta = |k: &str| m.meta.iter().filter(|(kk, _)| kk == k).map(|(_, v)| v.clone()).collect::<Vec<_>>();
    assert_eq!(meta("outlier_budget"), vec!["4".to_string()]);
    assert_eq!(meta("outliers"), vec!["4".to_string()]);
    assert_eq!(meta("outlier").len(), 4);
    let (masks, listed, matched) = ratbrdf::fit::outlier_masks(m, &data);
    assert_eq!((listed, matched), (4, 4));
    let masked: Vec<usize> = (0..data.len()).filter(|&i| masks[0][i]).collect();
    assert_eq!(masked, SPIKES.to_vec());
    // The same check through the verifier, with and without the masks.
    let segs = vec![ratbrdf::fit::segments(&data, 0, &budget_settings(None), 1e-3)];
    let with = ratbrdf::fit::verify_excluding(m, &data, &segs, 25, &masks);
    let without = ratbrdf::fit::verify(m, &data, &segs, 25);
    assert_eq!((with.outside, with.excluded), (0, 4));
    assert_eq!((without.outside, without.excluded), (4, 0));
}

/// A budget smaller than the corruption: no fit, and the split is
/// `OverBudget` (undecided), never `Infeasible`: a budgeted verdict is not
/// a certificate. The channel is undecided, not "no fit".
#[test]
fn outlier_budget_too_small_is_undecided_not_infeasible() {
    let data = spiked_rational();
    let rep = fit(&data, &budget_settings(Some(ratbrdf::OutlierBudget::Count(3))), &NoProgress).unwrap();
    assert!(rep.model.is_none(), "{}", summary(&rep));
    let sp = &rep.channels[0].sizes[0].splits[0];
    assert_eq!(sp.status, SplitStatus::OverBudget, "{}", summary(&rep));
    assert!(sp.outliers_wanted >= 4, "{sp:?}");
    assert_eq!(rep.channels[0].status, ChannelStatus::Undecided);
    assert!(rep.channels[0].notes.iter().any(|n| n.contains("not a certificate")), "{:?}", rep.channels[0].notes);
}

/// The budgeted minimal-count search gives the same model (outliers
/// included) with 1 and 2 threads.
#[test]
fn outlier_budget_search_does_not_depend_on_threads() {
    let data = spiked_rational();
    let mut s = budget_settings(Some(ratbrdf::OutlierBudget::Fraction(0.02)));
    s.mode = SearchMode::MinCoeffs;
    s.max_coeffs = 14;
    s.threads = 1;
    let one = fit(&data, &s, &NoProgress).unwrap();
    s.threads = 2;
    let two = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&one);
    assert_eq!(one.model, two.model);
    assert_eq!(one.channels[0].outliers, two.channels[0].outliers);
    assert!(coeffs(&one) <= R_NP + R_NQ, "{}", summary(&one));
    assert!(one.channels[0].outliers.len() <= 6, "{:?}", one.channels[0].outliers);
}

// ---------------------------------------------------------------------------
// 12. Term families and pruning
// ---------------------------------------------------------------------------

/// Whether `p` and `q` are prefixes of one term order (one starts the other).
fn one_prefix(m: &ratbrdf::Model) -> bool {
    let c = &m.channels[0];
    c.q.indices.starts_with(&c.p.indices) || c.p.indices.starts_with(&c.q.indices)
}

/// The bundled default job with `--terms auto`: the search keeps the
/// family with the fewest coefficients; it is at most the total-degree
/// answer (14), the report records every family and marks exactly one as
/// chosen, its terms are those of the model, and 1 and 2 threads agree.
#[test]
fn term_family_search_keeps_the_smallest_family() {
    let (data, mut s) = default_job();
    s.term_search = ratbrdf::TermPair::auto_candidates(3);
    s.threads = 1;
    let one = fit(&data, &s, &NoProgress).unwrap();
    s.threads = 2;
    let two = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&one);
    assert_eq!(one.model, two.model);
    let ch = &one.channels[0];
    assert_eq!(ch.families.len(), s.term_search.len(), "{:?}", ch.families);
    assert_eq!(ch.families.iter().filter(|f| f.chosen).count(), 1);
    let chosen = ch.families.iter().find(|f| f.chosen).unwrap();
    assert_eq!(chosen.terms, ch.terms);
    let n = coeffs(&one);
    assert!(n <= 14, "{}", summary(&one));
    // No family fits with fewer coefficients than the chosen one.
    for f in &ch.families {
        if let Some((np, nq)) = f.split {
            assert!(np + nq >= n, "{f:?}");
        }
    }
    // The model's terms are the first np / nq of the chosen families' orders.
    let m = one.model.as_ref().unwrap();
    let caps = &ch.degree_caps;
    let best = ch.best.as_ref().unwrap();
    assert_eq!(m.channels[0].p.indices, ch.terms.p.indices(3, caps, false, best.np));
    assert_eq!(m.channels[0].q.indices, ch.terms.q_family().indices(3, caps, false, best.nq));
}

/// The bundled default job with pruning: terms are dropped from the N = 14
/// answer while the refit stays feasible, so the model is smaller than
/// every total-degree prefix allows (N = 13 is certified infeasible for
/// them), its terms are no longer prefixes of one order, and it is
/// verified and certified like any fit. Its file, its scene pack and its
/// GLSL shader work with these explicit term lists: the reloaded model and
/// the packed one evaluate as the fitted one, and the shader validates.
#[test]
fn pruned_fit_is_smaller_and_its_files_work() {
    let (data, mut s) = default_job();
    s.prune = ratbrdf::fit::Pruning::Smallest(4);
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let ch = &rep.channels[0];
    let v = rep.verification.as_ref().unwrap();
    assert!(v.positivity.iter().all(|p| matches!(p, Positivity::Proven { .. })), "{v:?}");
    let n = coeffs(&rep);
    assert!(n < 14, "{}", summary(&rep));
    assert_eq!(ch.pruned.len(), 14 - n, "{:?}", ch.pruned);
    assert_eq!(ch.pruned.last().unwrap().n, n);
    let m = rep.model.as_ref().unwrap();
    assert!(!one_prefix(m), "{:?}", m.channels[0]);
    assert!(ch.notes.iter().any(|t| t.starts_with("pruning removed")), "{:?}", ch.notes);
    // File round trip, pack, shader.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pruned.rbrdf");
    ratbrdf::output::models::save(m, &path).unwrap();
    let back = ratbrdf::output::models::load(&path).unwrap();
    assert_eq!(&back, m);
    std::fs::write(dir.path().join("scene.toml"), "[[material]]\nname = \"tape\"\nmodel = \"pruned.rbrdf\"\n").unwrap();
    let (pack, _) = ratbrdf::output::scene::build_pack(&dir.path().join("scene.toml")).unwrap();
    let packed = &pack.materials()[0].1;
    for i in (0..data.len()).step_by(97) {
        let d = data.param.to_dirs(data.xi(i));
        let (a, b) = (m.eval(0, d.l, d.v), packed.eval(0, d.l, d.v));
        assert_eq!(a.to_bits(), b.to_bits(), "sample {i}");
    }
    let glsl = ratbrdf::output::shader::export_shader(
        m,
        &ratbrdf::output::shader::ExportOptions::new(ratbrdf::output::shader::ShaderLang::Glsl),
    )
    .unwrap();
    let src = format!(
        "#version 450\nlayout(location = 0) in vec3 in_wi;\nlayout(location = 1) in vec3 in_wo;\n\
         layout(location = 0) out vec4 out_color;\n{glsl}\n\
         void main() {{\n    out_color = vec4(brdf(in_wi, in_wo), 1.0);\n}}\n"
    );
    let module = naga::front::glsl::Frontend::default()
        .parse(&naga::front::glsl::Options::from(naga::ShaderStage::Fragment), &src)
        .unwrap_or_else(|e| panic!("{e:?}\n{src}"));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{e:?}\n{src}"));
}

/// Separate term lists for `P` and `Q`, one of them even in the mirror
/// coordinate: on data that are even in `tv sin dphi`, a fit whose
/// denominator keeps only even degrees there is verified, and its domain
/// box is centred on 0 in that coordinate.
#[test]
fn separate_and_even_term_families_fit_symmetric_data() {
    let mut rng = Rng::new(21);
    let x = random_native(&mut rng, 300, (0.1, 1.2), (0.0, 1.3));
    let data = dataset_from(Parametrization::Native, x, |p| 0.5 + (1.5 * p[0]).cos() + 0.4 * p[2] * p[2]);
    let mut s = settings(ToleranceKind::Absolute, 0.05, SearchMode::MinCoeffs);
    s.max_coeffs = 20;
    s.terms = ratbrdf::TermPair {
        p: ratbrdf::TermFamily::total_degree(),
        q: Some(ratbrdf::TermFamily { weights: vec![2.0, 1.0, 1.0], even: vec![2] }),
    };
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let m = rep.model.as_ref().unwrap();
    assert!(m.channels[0].q.indices.iter().all(|k| k[2] % 2 == 0), "{:?}", m.channels[0].q);
    assert_eq!(m.domain.min[2], -m.domain.max[2]);
    assert!(rep.channels[0]
        .terms
        .label(&["a", "b", "c"])
        .starts_with("P: total degree; Q: weights 2,1,1, even in 'c'"));
}

// ---------------------------------------------------------------------------
// Sparse term selection (`--terms sparse`, docs/method.md section 7b)
// ---------------------------------------------------------------------------

/// A rational whose terms lie far down the total-degree order:
/// `P = 2 + 0.5 T_4(u_2)`, `Q = 1 + 0.4 T_5(u_1)` on the samples' box
/// (Chebyshev), so `P >= 1.5` and `Q >= 0.6`. Four coefficients fit it
/// exactly, while a total-degree prefix must hold every term of degree
/// up to 4 (35 of them) before it reaches `T_5(u_1)`.
fn sparse_rational() -> ratbrdf::data::Dataset {
    let mut rng = Rng::new(7);
    let x = random_native(&mut rng, 300, (0.1, 1.2), (0.0, 1.3));
    let domain = bbox(&x);
    let r = Reference {
        domain,
        p: Poly { indices: vec![vec![0, 0, 0], vec![0, 0, 4]], coeffs: vec![2.0, 0.5] },
        q: Poly { indices: vec![vec![0, 0, 0], vec![0, 5, 0]], coeffs: vec![1.0, 0.4] },
    };
    dataset_from(Parametrization::Native, x, |p| r.eval(p))
}

/// On the sparse rational at relative tolerance 1e-4, the family's
/// prefixes find no fit up to 30 coefficients; the sparse selection finds
/// the four terms (at most 6 coefficients), verified and certified, names
/// the orders it searched, and gives the same model with 1 and 2 threads.
#[test]
fn sparse_terms_find_a_rational_beyond_the_prefixes() {
    let data = sparse_rational();
    let mut s = settings(ToleranceKind::Relative, 1e-4, SearchMode::MinCoeffs);
    s.max_coeffs = 30;
    let prefix = fit(&data, &s, &NoProgress).unwrap();
    assert!(prefix.model.is_none(), "a prefix fit was found: {}", summary(&prefix));
    s.sparse = Some(ratbrdf::SparseTerms { degree: 6, ..ratbrdf::SparseTerms::default() });
    let rep = fit(&data, &s, &NoProgress).unwrap();
    assert_verified(&rep);
    let v = rep.verification.as_ref().unwrap();
    assert!(v.positivity.iter().all(|p| matches!(p, Positivity::Proven { .. })), "{v:?}");
    assert!(coeffs(&rep) <= 6, "{}", summary(&rep));
    let m = rep.model.as_ref().unwrap();
    let ch = &m.channels[0];
    assert!(ch.q.indices.contains(&vec![0, 5, 0]), "Q's terms: {:?}", ch.q.indices);
    let notes = &rep.channels[0].notes;
    assert!(notes.iter().any(|t| t.starts_with("sparse terms: a dictionary of 84 terms")), "{notes:?}");
    assert!(notes.iter().any(|t| t.starts_with("term orders searched")), "{notes:?}");
    s.threads = 1;
    let one = fit(&data, &s, &NoProgress).unwrap();
    assert_eq!(one.model, rep.model, "1 thread and 2 threads chose different models");
}
