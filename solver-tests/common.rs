//! Helpers shared by the solver tests: a deterministic random source,
//! synthetic datasets in the native coordinates, settings and report checks.

use ratbrdf::data::Dataset;
use ratbrdf::fit::SplitStatus;
use ratbrdf::{
    ChannelStatus, DegreeCaps, FitReport, FitSettings, Parametrization, Prefactor, SearchMode, SizeVerdict, Tolerance,
    ToleranceKind,
};
use std::path::{Path, PathBuf};

/// SplitMix64: small, deterministic, good enough for sample placement.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[a, b)`.
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
}

/// Native coordinates `(tl, tv cos dphi, tv sin dphi)`.
pub fn native(tl: f64, tv: f64, dphi: f64) -> [f64; 3] {
    [tl, tv * dphi.cos(), tv * dphi.sin()]
}

/// `n` random native points with `tl` in `tl_range`, `tv` in `tv_range`,
/// `dphi` in `[-pi, pi)`, row-major.
pub fn random_native(rng: &mut Rng, n: usize, tl_range: (f64, f64), tv_range: (f64, f64)) -> Vec<f64> {
    let mut x = Vec::with_capacity(3 * n);
    for _ in 0..n {
        let tl = rng.range(tl_range.0, tl_range.1);
        let tv = rng.range(tv_range.0, tv_range.1);
        let dphi = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
        x.extend_from_slice(&native(tl, tv, dphi));
    }
    x
}

/// Single-channel dataset built directly (no file), values `f(x)`.
pub fn dataset_from(param: Parametrization, x: Vec<f64>, f: impl Fn(&[f64]) -> f64) -> Dataset {
    let d = param.dim();
    let y: Vec<f64> = x.chunks(d).map(&f).collect();
    dataset(param, x, y)
}

/// Single-channel dataset with explicit values.
pub fn dataset(param: Parametrization, x: Vec<f64>, y: Vec<f64>) -> Dataset {
    assert_eq!(x.len(), param.dim() * y.len());
    Dataset {
        source: PathBuf::from("<synthetic>"),
        param,
        nout: 1,
        lines: vec![0; y.len()],
        x,
        y,
        bounds: None,
        param_out: None,
        meta: vec![],
    }
}

/// Settings for synthetic native data: native parametrization, no
/// prefactor, no degree caps, the given tolerance and mode, 2 threads.
pub fn settings(kind: ToleranceKind, dt: f64, mode: SearchMode) -> FitSettings {
    FitSettings {
        parametrization: Parametrization::Native,
        prefactor: Prefactor::None,
        degree_caps: DegreeCaps::None,
        tolerance: Tolerance { kind, dt, ..Tolerance::default() },
        mode,
        threads: 2,
        ..FitSettings::default()
    }
}

/// One-line summary of every size and split, for assertion messages.
pub fn summary(r: &FitReport) -> String {
    let mut s = String::new();
    for ch in &r.channels {
        s += &format!("channel {} {:?} notes {:?}\n", ch.name, ch.status, ch.notes);
        for z in &ch.sizes {
            s += &format!("  N={} dt={:e} {:?}:", z.n, z.dt, z.verdict);
            for sp in &z.splits {
                s += &format!(" {}/{}={:?}", sp.np, sp.nq, sp.status);
                if sp.status == SplitStatus::OverBudget {
                    s += &format!("({} wanted, {} rounds)", sp.outliers_wanted, sp.rounds);
                }
            }
            s += "\n";
        }
    }
    if let Some(v) = &r.verification {
        s += &format!("verification: {v:?}\n");
    }
    s
}

/// The report carries a verified model: every channel fitted, no sample
/// outside its segment, `Q` positive on the verification grid.
pub fn assert_verified(r: &FitReport) {
    let why = summary(r);
    assert!(r.model.is_some(), "expected a model:\n{why}");
    for ch in &r.channels {
        assert_eq!(ch.status, ChannelStatus::Fitted, "{why}");
        assert!(ch.best.is_some(), "{why}");
    }
    let v = r.verification.as_ref().expect("a model comes with a verification");
    assert_eq!(v.outside, 0, "{why}");
    assert!(v.q_min_rel > 0.0, "{why}");
}

/// Every size tried is certified infeasible (all splits `Infeasible`), the
/// channel says no fit, and there is no model.
pub fn assert_all_infeasible(r: &FitReport) {
    let why = summary(r);
    assert!(r.model.is_none(), "{why}");
    assert!(r.verification.is_none(), "{why}");
    for ch in &r.channels {
        assert!(!ch.sizes.is_empty(), "{why}");
        for z in &ch.sizes {
            assert_eq!(z.verdict, SizeVerdict::Infeasible, "N={}:\n{why}", z.n);
            for sp in &z.splits {
                assert_eq!(sp.status, SplitStatus::Infeasible, "N={} split {}/{}:\n{why}", z.n, sp.np, sp.nq);
            }
        }
        assert!(ch.undecided_sizes.is_empty(), "{why}");
        assert!(ch.best.is_none(), "{why}");
    }
}

/// Coefficient count of the (single-channel) model.
pub fn coeffs(r: &FitReport) -> usize {
    r.model.as_ref().expect("model").channels[0].coeff_count()
}

/// Smallest singular value of the `n x m` matrix `a` (row-major, `n >= m`)
/// and its right singular vector, by one-sided Jacobi (Hestenes): accurate
/// to about machine precision relative to the largest singular value.
pub fn smallest_right_singular_vector(a: &[f64], n: usize, m: usize) -> (f64, Vec<f64>) {
    assert_eq!(a.len(), n * m);
    let mut cols: Vec<Vec<f64>> = (0..m).map(|j| (0..n).map(|i| a[i * m + j]).collect()).collect();
    let mut v: Vec<Vec<f64>> = (0..m).map(|j| (0..m).map(|i| if i == j { 1.0 } else { 0.0 }).collect()).collect();
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    for _sweep in 0..100 {
        let mut rotated = false;
        for p in 0..m {
            for q in p + 1..m {
                let (alpha, beta, gamma) = (dot(&cols[p], &cols[p]), dot(&cols[q], &cols[q]), dot(&cols[p], &cols[q]));
                if gamma == 0.0 || gamma.abs() <= 1e-15 * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for w in [&mut cols, &mut v] {
                    let (lo, hi) = w.split_at_mut(q);
                    for (x, y) in lo[p].iter_mut().zip(hi[0].iter_mut()) {
                        let (xp, yq) = (*x, *y);
                        *x = c * xp - s * yq;
                        *y = s * xp + c * yq;
                    }
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let j = (0..m).min_by(|&i, &k| dot(&cols[i], &cols[i]).total_cmp(&dot(&cols[k], &cols[k]))).unwrap();
    (dot(&cols[j], &cols[j]).sqrt(), v[j].clone())
}

/// The default job's data and settings: the bundled sparse yellow file's
/// retro half, back parametrization, absolute dt 1.5.
pub fn default_job() -> (Dataset, FitSettings) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat");
    let data = ratbrdf::data::read_alta(path).unwrap();
    let mut s = FitSettings { parametrization: Parametrization::Back, ..FitSettings::default() };
    s.tolerance.dt = 1.5;
    s.selection.retro_half = true;
    (data, s)
}

/// The data file of a fixture row: the bundled copy of the sparse yellow
/// file, the others from ../shared/data when it is there.
pub fn data_file(name: &str) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bundled = root.join("data").join(format!("{name}.dat"));
    let shared = root.join("../shared/data").join(format!("{name}.dat"));
    [bundled, shared].into_iter().find(|p| p.exists())
}

/// The yellow dense file (`../shared/data`), or `None` (with a note on
/// stderr) when it is missing: the tests that need it are then skipped.
pub fn dense_yellow() -> Option<Dataset> {
    shared_file("retro-3M-jaune-dense")
}

/// The gray tape dense file (`../shared/data`; `None`, with a note, when
/// it is absent).
pub fn dense_gray() -> Option<Dataset> {
    shared_file("retro-gray-tape-dense")
}

/// The data file `stem.dat` from `data/` or `../shared/data`, read; `None`,
/// with a note, when it is absent.
fn shared_file(stem: &str) -> Option<Dataset> {
    let Some(path) = data_file(stem) else {
        eprintln!("skipping: {stem}.dat not in data/ or ../shared/data");
        return None;
    };
    Some(ratbrdf::data::read_alta(&path).unwrap())
}

/// Per size of channel 0's search, in the order probed: `(N, verdict)`.
pub fn size_verdicts(r: &FitReport) -> Vec<(usize, SizeVerdict)> {
    r.channels[0].sizes.iter().map(|z| (z.n, z.verdict)).collect()
}

/// Per split of channel 0's search: `(N, np, status, rounds)`.
pub fn split_outcomes(r: &FitReport) -> Vec<(usize, usize, SplitStatus, usize)> {
    r.channels[0].sizes.iter().flat_map(|z| z.splits.iter().map(move |x| (z.n, x.np, x.status, x.rounds))).collect()
}
