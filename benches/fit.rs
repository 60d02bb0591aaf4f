//! Speed targets (issues 2, 10, 41, 42 and 43): one feasible split at 48 coefficients on
//! the yellow dense file (dt 1.0, np 19) under 0.5 s; all 47 splits of that
//! size under 10 s on 2 cores; the minimal-count search (the whole dt 0.5
//! search under 8 s, issue 43); model evaluation
//! throughput; the outlier budget on the planted-spike fixture; sparse
//! term selection; a MERL-layout file (issue 43: 1,458,000 samples, written
//! by the benchmark from an analytic BRDF). The dense
//! cases read ../shared/data and fall back to the
//! bundled sparse file. Figures are recorded in docs/benchmarks.md.

use criterion::{criterion_group, criterion_main, Criterion};
use ratbrdf::data::read_alta;
use ratbrdf::{fit, FitSettings, NoProgress, Objective, SearchMode};
use std::hint::black_box;
use std::path::Path;

fn bundled() -> ratbrdf::data::Dataset {
    read_alta(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat")).expect("bundled data")
}

fn settings(mode: SearchMode) -> FitSettings {
    let mut s = FitSettings { mode, ..FitSettings::default() };
    s.selection.retro_half = true;
    s
}

/// QP assembly: the design matrices every QP's rows are cut from (basis at
/// every sample and pole-grid point), for 99 terms on the sparse retro half.
fn assembly(c: &mut Criterion) {
    let data = bundled();
    let s = settings(SearchMode::MinCoeffs);
    let sel = ratbrdf::fit::select(&data, &s).unwrap();
    let caps = [2, 31, 31];
    let indices = ratbrdf::eval::basis::multi_indices(3, &caps, false, 99).unwrap();
    let y: Vec<f64> = (0..sel.data.len()).map(|i| sel.data.yi(i, 0)).collect();
    let lo: Vec<f64> = y.iter().map(|v| (v - 0.5f64).max(0.0)).collect();
    let hi: Vec<f64> = y.iter().map(|v| v + 0.5).collect();
    let mut g = c.benchmark_group("assembly");
    g.sample_size(20);
    g.bench_function("Prepared::new, 2644 samples x 99 terms + pole grids", |b| {
        b.iter(|| {
            black_box(ratbrdf::fit::Prepared::new(
                s.parametrization,
                s.basis,
                s.prefactor,
                sel.data.x.clone(),
                y.clone(),
                lo.clone(),
                hi.clone(),
                caps.to_vec(),
                indices.clone(),
                &s.qp,
            ))
        })
    });
    g.finish();
}

fn fixed_split(c: &mut Criterion) {
    let data = bundled();
    let s = settings(SearchMode::Split(17, 31));
    let mut g = c.benchmark_group("fit");
    g.sample_size(10);
    g.bench_function("split 17/31 (N=48), sparse yellow retro half, dt 0.5", |b| {
        b.iter(|| black_box(fit(&data, &s, &NoProgress).unwrap()))
    });
    let mut s15 = settings(SearchMode::Split(17, 31));
    s15.tolerance.dt = 1.5;
    g.bench_function("split 17/31 (N=48), sparse yellow retro half, dt 1.5 (feasible)", |b| {
        b.iter(|| black_box(fit(&data, &s15, &NoProgress).unwrap()))
    });
    g.finish();
}

/// The yellow dense file, or the bundled sparse one without ../shared.
fn dense_or_bundled() -> ratbrdf::data::Dataset {
    let dense = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/retro-3M-jaune-dense.dat");
    read_alta(&dense).unwrap_or_else(|_| bundled())
}

/// Issue 10's per-split and per-size targets on the yellow dense retro half
/// at dt 1.0 (back, Chebyshev, cos-l-cos-v: the defaults).
fn dense_sizes(c: &mut Criterion) {
    let data = dense_or_bundled();
    let mut g = c.benchmark_group("dense");
    g.sample_size(10);
    let mut one = settings(SearchMode::Split(19, 29));
    one.tolerance.dt = 1.0;
    one.threads = 1;
    g.bench_function("split 19/29 (N=48), yellow dense retro half, dt 1.0, 1 thread (target < 0.5 s)", |b| {
        b.iter(|| black_box(fit(&data, &one, &NoProgress).unwrap()))
    });
    // The decision alone, as issue 10 measured it (min-norm, no L2 polish).
    let mut decide = one.clone();
    decide.qp.objective = Objective::MinNorm;
    g.bench_function("split 19/29 (N=48), yellow dense retro half, dt 1.0, 1 thread, min-norm (target < 0.5 s)", |b| {
        b.iter(|| black_box(fit(&data, &decide, &NoProgress).unwrap()))
    });
    // The same with the dense rows of before the lifting (the ratio of the two).
    let mut dense_rows = decide.clone();
    dense_rows.qp.lifted_rows = false;
    g.bench_function("split 19/29 (N=48), yellow dense retro half, dt 1.0, 1 thread, min-norm, dense rows", |b| {
        b.iter(|| black_box(fit(&data, &dense_rows, &NoProgress).unwrap()))
    });
    let mut all = settings(SearchMode::Fixed(48));
    all.tolerance.dt = 1.0;
    g.bench_function("all 47 splits of N=48, yellow dense retro half, dt 1.0 (target < 10 s)", |b| {
        b.iter(|| black_box(fit(&data, &all, &NoProgress).unwrap()))
    });
    g.finish();
}

fn full_search(c: &mut Criterion) {
    let data = dense_or_bundled();
    let mut s = settings(SearchMode::MinCoeffs);
    s.max_coeffs = 48;
    let mut g = c.benchmark_group("search");
    g.sample_size(10);
    g.bench_function("min-coeffs search N = 2..48, yellow (dense if present), dt 0.5", |b| {
        b.iter(|| black_box(fit(&data, &s, &NoProgress).unwrap()))
    });
    // Issue 43's row: the whole search at the paper's tolerance, as
    // `ratbrdf fit D --param back --retro-half --dt 0.5` runs it (N = 64
    // on the dense file; target < 8 s). About half a minute a sample.
    let whole = settings(SearchMode::MinCoeffs);
    g.bench_function("min-coeffs search, yellow (dense if present), dt 0.5 (target < 8 s)", |b| {
        b.iter(|| black_box(fit(&data, &whole, &NoProgress).unwrap()))
    });
    g.finish();
}

fn evaluation(c: &mut Criterion) {
    let model = ratbrdf::eval::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/reference-model.rbrdf"))
        .expect("committed reference model");
    let ev = model.evaluator();
    let n = 4096;
    let dirs: Vec<([f64; 3], [f64; 3])> = (0..n)
        .map(|i| {
            let t = i as f64 / n as f64;
            let (tl, tv, p) = (0.2 + 0.8 * t, 1.2 * ((7.0 * t) % 1.0), std::f64::consts::TAU * ((13.0 * t) % 1.0));
            ([tl.sin(), 0.0, tl.cos()], [tv.sin() * p.cos(), tv.sin() * p.sin(), tv.cos()])
        })
        .collect();
    let mut g = c.benchmark_group("eval");
    g.throughput(criterion::Throughput::Elements(n as u64));
    g.bench_function("reference model (48 coefficients, back vector), single channel, one call per pair", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for (wi, wo) in &dirs {
                s += ev.eval(0, *wi, *wo);
            }
            black_box(s)
        })
    });
    let (wi, wo): (Vec<[f64; 3]>, Vec<[f64; 3]>) = dirs.iter().copied().unzip();
    let mut out = vec![0.0; n];
    g.bench_function("reference model (48 coefficients, back vector), single channel, eval_batch", |b| {
        b.iter(|| {
            ev.eval_batch(0, black_box(&wi), black_box(&wo), &mut out);
            black_box(out[n / 2])
        })
    });
    g.finish();
}

/// The positivity certificate (`poles::certify`) on the committed reference
/// model's denominator and numerator: the branch and bound that every
/// feasible split runs once or more per round after its samples fit.
fn certificate(c: &mut Criterion) {
    let model = ratbrdf::eval::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/reference-model.rbrdf"))
        .expect("committed reference model");
    let ch = &model.channels[0];
    let dim = model.dim();
    let mut g = c.benchmark_group("certificate");
    g.bench_function("Q > 0 of the reference model (48 coefficients), default cell budget", |b| {
        b.iter(|| black_box(ratbrdf::fit::poles::certify(model.basis, &ch.q, dim, ratbrdf::fit::DEFAULT_CELL_BUDGET)))
    });
    g.bench_function("P >= 0 of the reference model, default cell budget", |b| {
        b.iter(|| black_box(ratbrdf::fit::poles::certify(model.basis, &ch.p, dim, ratbrdf::fit::DEFAULT_CELL_BUDGET)))
    });
    g.finish();
}

/// Issue 42's target: the budgeted minimal-count search on the planted-spike
/// fixture (`solver-tests/fixtures/planted-spikes.dat`: 2,644 samples, 5%
/// noise, 14 spikes; its spike-free twin needs N = 34 at dt 0.3) finds a
/// verified fit with the spikes left out, in under 30 s. The exact search
/// of the same file (no fit up to 60) beside it, for the ratio.
fn outlier_budget(c: &mut Criterion) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("solver-tests/fixtures/planted-spikes.dat");
    let data = read_alta(file).expect("planted-spike fixture");
    let mut s = settings(SearchMode::MinCoeffs);
    s.tolerance.dt = 0.3;
    s.max_coeffs = 60;
    let mut g = c.benchmark_group("outliers");
    g.sample_size(10);
    g.bench_function("exact search N <= 60, planted spikes, dt 0.3 (no fit)", |b| {
        b.iter(|| black_box(fit(&data, &s, &NoProgress).unwrap()))
    });
    let mut budget = s.clone();
    budget.max_outliers = Some(ratbrdf::OutlierBudget::Count(20));
    g.bench_function("budgeted search N <= 60, planted spikes, dt 0.3, --max-outliers 20 (target < 30 s)", |b| {
        b.iter(|| black_box(fit(&data, &budget, &NoProgress).unwrap()))
    });
    g.finish();
}

/// Issue 41's targets (`--terms sparse`, each within 5 minutes on 2
/// cores): at most 48 coefficients on the yellow dense retro half at dt 0.5
/// (back; the total-degree prefix needs 64), and below 12 on the bundled
/// file at dt 1.5 (the prefix needs 14). The family-only search of the
/// same file beside each, for the ratio. The dense case falls back to the
/// bundled file without ../shared.
fn sparse_terms(c: &mut Criterion) {
    let mut g = c.benchmark_group("sparse_terms");
    g.sample_size(10);
    for (name, data, dt) in [
        ("bundled, dt 1.5 (target N < 12)", bundled(), 1.5),
        ("yellow dense, dt 0.5 (target N <= 48)", dense_or_bundled(), 0.5),
    ] {
        let mut s = settings(SearchMode::MinCoeffs);
        s.tolerance.dt = dt;
        g.bench_function(format!("total-degree search, {name}"), |b| {
            b.iter(|| black_box(fit(&data, &s, &NoProgress).unwrap()))
        });
        s.sparse = Some(ratbrdf::SparseTerms::default());
        g.bench_function(format!("--terms sparse, {name}"), |b| {
            b.iter(|| black_box(fit(&data, &s, &NoProgress).unwrap()))
        });
    }
    g.finish();
}

/// A full-size MERL-layout file, every cell measured: the analytic BRDF of
/// `tests/merl.rs` (r peaked in theta_h, g smooth, b with kinks).
fn write_merl(path: &Path) {
    use ratbrdf::data::merl::{encode_merl, flat, grid_point, CELLS, DIMS, SCALE};
    let mut raw = vec![0.0; 3 * CELLS];
    for ih in 0..DIMS[0] {
        for id in 0..DIMS[1] {
            for ip in 0..DIMS[2] {
                let [h, d, p] = grid_point(ih, id, ip);
                let f = [
                    0.05 + 3.0 * h.cos().powi(12) * (1.0 + 0.2 * p.cos()),
                    0.04 + 1.5 * (-4.0 * h * h).exp() + 0.1 * d.sin(),
                    0.03 + 0.5 * (h + d).cos().abs() + 0.01 * (2.0 * p).sin().abs(),
                ];
                for c in 0..3 {
                    raw[flat(ih, id, ip) + c * CELLS] = f[c] / SCALE[c];
                }
            }
        }
    }
    std::fs::write(path, encode_merl(&raw)).expect("write the MERL-layout file");
}

/// Issue 43's MERL-layout case at full size (1,458,000 samples): reading
/// the file into a dataset, and the minimal-count search of its red
/// channel (Rusinkiewicz, relative dt 0.1) up to 17 coefficients, which
/// runs every step of the 100-coefficient job (selection, preparation, a
/// seed of every split, the solves) at a size criterion can repeat; the
/// full job is timed with `/usr/bin/time` in docs/benchmarks.md.
fn merl(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join("merl-layout.binary");
    write_merl(&path);
    let mut g = c.benchmark_group("merl");
    g.sample_size(10);
    g.bench_function("read 1,458,000-cell MERL file", |b| {
        b.iter(|| black_box(ratbrdf::data::read_data(&path).unwrap()))
    });
    let red = ratbrdf::data::read_data(&path).unwrap().channel(0);
    // The command line's defaults: `fit FILE --param rusinkiewicz --relative --dt 0.1 --max-coeffs 17`.
    let mut s = FitSettings {
        parametrization: ratbrdf::Parametrization::Rusinkiewicz,
        prefactor: ratbrdf::Prefactor::CosLCosV,
        max_coeffs: 17,
        ..FitSettings::default()
    };
    s.tolerance.kind = ratbrdf::ToleranceKind::Relative;
    s.tolerance.dt = 0.1;
    g.bench_function("fit r up to N = 17, rusinkiewicz, relative dt 0.1", |b| {
        b.iter(|| black_box(fit(&red, &s, &NoProgress).unwrap()))
    });
    g.finish();
}

criterion_group!(
    benches,
    assembly,
    fixed_split,
    dense_sizes,
    full_search,
    evaluation,
    certificate,
    outlier_budget,
    sparse_terms,
    merl
);
criterion_main!(benches);
