//! The planted-spike fixture (issue 42): a retro-half file whose values are
//! a known rational function plus 5% noise, with isolated spikes of a few
//! units on known lines.
//!
//! `fixtures/planted-spikes.dat` is what [`planted`] writes; the test
//! [`planted_spike_fixture_is_current`] fails when the two differ
//! (`RATBRDF_BLESS=1` rewrites the file). The spikes' line numbers are in
//! the file's header (`#PLANTED_SPIKE_LINES`), so a benchmark or a user can
//! score a selection against them without this code.

use super::common::{assert_verified, summary, Rng};
use ratbrdf::data::{read_alta, Dataset};
use ratbrdf::Parametrization;
use std::path::{Path, PathBuf};

/// Relative noise amplitude: each value is multiplied by `1 + u`, `u`
/// uniform in `[-NOISE, NOISE)`.
pub const NOISE: f64 = 0.05;

/// The noise's largest amplitude: the relative noise of values above
/// `NOISE_CAP / NOISE` is capped there, so that it stays inside an absolute
/// tolerance of 0.3 (a goniophotometer's noise floor in the lobe).
pub const NOISE_CAP: f64 = 0.25;

/// The known function's peak on the samples after scaling.
pub const PEAK: f64 = 9.0;

/// Number of planted spikes.
pub const SPIKE_COUNT: usize = 14;

/// A spike adds a value uniform in this range (units of the file).
pub const SPIKE_RANGE: (f64, f64) = (2.0, 5.0);

/// Minimum index distance between two spikes (isolated: no two in one
/// neighbourhood of the measurement grid).
const SPIKE_GAP: usize = 60;

/// The committed fixture.
pub fn fixture_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("solver-tests/fixtures/planted-spikes.dat")
}

/// The fixture and its spikes' indices (increasing), built from the
/// bundled file's retro half (its sample positions) and the committed
/// reference model (the known rational function, scaled to [`PEAK`]).
/// `clean` leaves the spikes out (the same noise).
pub fn planted(clean: bool) -> (Dataset, Vec<usize>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = read_alta(root.join("data/retro-3M-jaune.dat")).expect("bundled data");
    let model = ratbrdf::eval::load(root.join("data/reference-model.rbrdf")).expect("reference model");
    let nat = file.to_param(Parametrization::Native);
    let keep: Vec<usize> = (0..nat.len()).filter(|&i| nat.xi(i)[1] >= 0.0).collect();
    let ev = model.evaluator();
    let f: Vec<f64> = keep
        .iter()
        .map(|&i| {
            let d = Parametrization::Native.to_dirs(nat.xi(i));
            ev.eval(0, d.l, d.v).max(0.0)
        })
        .collect();
    let top = f.iter().cloned().fold(0.0, f64::max);
    let mut rng = Rng::new(42);
    let mut y: Vec<f64> = f
        .iter()
        .map(|v| {
            let v = v * PEAK / top;
            v + v.min(NOISE_CAP / NOISE) * rng.range(-NOISE, NOISE)
        })
        .collect();
    let mut spikes: Vec<usize> = vec![];
    while spikes.len() < SPIKE_COUNT {
        let i = (rng.unit() * y.len() as f64) as usize;
        if spikes.iter().all(|&s| s.abs_diff(i) >= SPIKE_GAP) {
            spikes.push(i);
        }
    }
    spikes.sort_unstable();
    for &i in &spikes {
        let add = rng.range(SPIKE_RANGE.0, SPIKE_RANGE.1);
        if !clean {
            y[i] += add;
        }
    }
    let x: Vec<f64> = keep.iter().flat_map(|&i| nat.xi(i).to_vec()).collect();
    let lines: Vec<String> = spikes.iter().map(|&i| (i + 8).to_string()).collect();
    let data = Dataset {
        source: fixture_path(),
        param: Parametrization::Native,
        nout: 1,
        lines: (0..keep.len()).map(|i| i + 8).collect(),
        x,
        y,
        bounds: None,
        param_out: Some("INV_STERADIAN_COSINE_FACTOR".into()),
        meta: vec![
            "SAMPLE \"planted spikes: the reference model at the 3M yellow retro-half positions\"".into(),
            format!(
                "ORIGIN \"ratbrdf solver-tests/spikes.rs: peak {PEAK}, noise +-{}%, {SPIKE_COUNT} spikes of +{} to +{}\"",
                NOISE * 100.0,
                SPIKE_RANGE.0,
                SPIKE_RANGE.1
            ),
            format!("PLANTED_SPIKE_LINES {}", lines.join(" ")),
        ],
    };
    (data, spikes)
}

/// The committed fixture is what [`planted`] writes, and the spikes sit on
/// the lines its header names (the file has 7 header lines, so sample `i`
/// is on line `i + 8`).
#[test]
fn planted_spike_fixture_is_current() {
    let (data, spikes) = planted(false);
    let tmp = tempfile::tempdir().unwrap();
    let fresh = tmp.path().join("planted-spikes.dat");
    ratbrdf::data::write_alta(&data, &fresh).unwrap();
    let want = std::fs::read_to_string(&fresh).unwrap();
    if std::env::var_os("RATBRDF_BLESS").is_some() {
        std::fs::write(fixture_path(), &want).unwrap();
    }
    // The same file without its spikes, for the benchmarks' "spike-free" row.
    if let Some(to) = std::env::var_os("RATBRDF_WRITE_CLEAN") {
        ratbrdf::data::write_alta(&planted(true).0, Path::new(&to)).unwrap();
    }
    let have = std::fs::read_to_string(fixture_path()).unwrap_or_default();
    assert!(have == want, "{} is stale: rerun with RATBRDF_BLESS=1", fixture_path().display());
    let read = read_alta(fixture_path()).unwrap();
    assert_eq!(read.len(), data.len());
    for &i in &spikes {
        assert_eq!(read.lines[i], i + 8);
        assert_eq!(read.y[i], data.y[i]);
    }
    let header = have.lines().find(|l| l.starts_with("#PLANTED_SPIKE_LINES")).unwrap();
    let named: Vec<usize> = header.split_whitespace().skip(1).map(|t| t.parse().unwrap()).collect();
    assert_eq!(named, spikes.iter().map(|i| i + 8).collect::<Vec<_>>());
}

/// The settings of the fixture's fits: the defaults (back vector,
/// Chebyshev, cos-l-cos-v, total degree) on the retro half at absolute
/// dt 0.3, the minimal-count search up to 60 coefficients, 2 threads.
fn fixture_settings(budget: Option<ratbrdf::OutlierBudget>) -> ratbrdf::FitSettings {
    let mut s =
        ratbrdf::FitSettings { mode: ratbrdf::SearchMode::MinCoeffs, max_coeffs: 60, threads: 2, ..Default::default() };
    s.selection.retro_half = true;
    s.tolerance.dt = 0.3;
    s.max_outliers = budget;
    s
}

fn coefficient_count(r: &ratbrdf::FitReport) -> usize {
    let ch = &r.model.as_ref().expect("a model").channels[0];
    ch.p.coeffs.len() + ch.q.coeffs.len()
}

/// With a budget of 20 (the 14 spikes and room for 6 more), the fit of
/// the spiked file is verified on every sample but the ones it leaves
/// out, it leaves out every planted spike (recall 1; issue 42's target is
/// 0.9) and few others, and it needs at most 10% more coefficients than
/// the spike-free twin needs with no budget; and so with a budget of 40.
/// Without a budget no size up to 60 fits the spiked file (a spike of +2
/// in a band of 0.3 is far out).
#[test]
fn outlier_budget_finds_the_planted_spikes() {
    let (spiked, spikes) = planted(false);
    let (clean, _) = planted(true);
    let base = ratbrdf::fit(&clean, &fixture_settings(None), &ratbrdf::NoProgress).unwrap();
    assert_verified(&base);
    let plain = ratbrdf::fit(&spiked, &fixture_settings(None), &ratbrdf::NoProgress).unwrap();
    assert!(plain.model.is_none(), "{}", summary(&plain));

    let n_clean = coefficient_count(&base);
    for budget in [20, 40] {
        // 40 is issue 42's case, almost three times the spikes: the
        // certificate steps spend it before the L1 fallback runs.
        let settings = fixture_settings(Some(ratbrdf::OutlierBudget::Count(budget)));
        let rep = ratbrdf::fit(&spiked, &settings, &ratbrdf::NoProgress).unwrap();
        assert_verified(&rep);
        let n = coefficient_count(&rep);
        assert!(10 * n <= 11 * n_clean, "budget {budget}: N = {n}, {n_clean} spike-free\n{}", summary(&rep));
        let found: Vec<usize> = rep.channels[0].outliers.iter().map(|o| o.index).collect();
        let hit = spikes.iter().filter(|i| found.contains(i)).count();
        assert_eq!(hit, spikes.len(), "budget {budget}: found {found:?}, planted {spikes:?}");
        assert!(found.len() <= budget, "{found:?}");
        let v = rep.verification.as_ref().unwrap();
        assert_eq!((v.outside, v.excluded), (0, found.len()), "{v:?}");
    }
}
