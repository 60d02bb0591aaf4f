//! The importance sampler (`ratbrdf_eval::sampler`) as a renderer uses it:
//! the density integrates to 1, the draws follow it (chi-square test as in
//! pbrt's and Mitsuba's BSDF tests), `pdf` and `sample` agree, weights are
//! `f cos / pdf`, hostile inputs are refused, and the estimator of the
//! reflected radiance beats cosine sampling on the retroreflective fit.
//!
//! Run with `--nocapture` to see the chi-square statistics and the variance
//! ratio.

use ratbrdf_eval::sampler::{SamplerError, COSINE_MIX, MAX_BINS, MAX_CELLS};
use ratbrdf_eval::{
    Basis, Channel, ChannelStats, DomainMap, Model, OutputUnit, Parametrization, Poly, Prefactor, Sampler,
    SamplerSettings,
};
use std::f64::consts::{FRAC_PI_2, PI};

// ---------------------------------------------------------------- helpers

/// splitmix64 (Steele, Lea and Flood 2014): a small deterministic generator,
/// plenty for Monte Carlo tests.
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`: the top 53 bits.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

fn sph(theta: f64, phi: f64) -> [f64; 3] {
    [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()]
}

fn rot_z(a: f64, v: [f64; 3]) -> [f64; 3] {
    [a.cos() * v[0] - a.sin() * v[1], a.sin() * v[0] + a.cos() * v[1], v[2]]
}

fn reference() -> Model {
    ratbrdf_eval::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.json"))
        .expect("the committed reference model")
}

/// A polynomial given by monomials of degree at most 2 per variable in the
/// unit coordinates `u`, rewritten in the Chebyshev basis
/// (`u = T1`, `u^2 = (T0 + T2) / 2`).
fn chebyshev(monomials: &[([u32; 3], f64)]) -> Poly {
    let mut terms: Vec<(Vec<u32>, f64)> = vec![];
    for &(k, c) in monomials {
        // Per variable: list of (Chebyshev degree, factor).
        let per: Vec<Vec<(u32, f64)>> = k
            .iter()
            .map(|&d| match d {
                0 => vec![(0, 1.0)],
                1 => vec![(1, 1.0)],
                2 => vec![(0, 0.5), (2, 0.5)],
                _ => panic!("degree {d} not supported"),
            })
            .collect();
        for a in &per[0] {
            for b in &per[1] {
                for e in &per[2] {
                    let idx = vec![a.0, b.0, e.0];
                    let v = c * a.1 * b.1 * e.1;
                    match terms.iter_mut().find(|t| t.0 == idx) {
                        Some(t) => t.1 += v,
                        None => terms.push((idx, v)),
                    }
                }
            }
        }
    }
    Poly { indices: terms.iter().map(|t| t.0.clone()).collect(), coeffs: terms.iter().map(|t| t.1).collect() }
}

/// A hand-made model with one lobe in parametrization `param` (domain boxes
/// covering the hemisphere's coordinates; `Q >= a > 0` on the box by
/// construction, `P > 0` too):
///
/// * Native: a mirror lobe, `Q = a + b ((u1 + (u0 + 1) / 2)^2 + u2^2)` (the
///   mirror direction is `tv cos dphi = -tl`, i.e. `u1 = -(u0 + 1) / 2`);
/// * Back and LightView: a retro lobe at the coordinate origin,
///   `Q = a + b (u1^2 + u2^2)`;
/// * Rusinkiewicz: a specular lobe in `theta_h`, `Q = a + b (1 + u0)^2`.
///
/// The numerators tilt the lobes so that the density is not symmetric.
fn synthetic(param: Parametrization) -> Model {
    let h = FRAC_PI_2;
    let (min, max, prefactor, p, q) = match param {
        Parametrization::Native => (
            vec![0.0, -h, -h],
            vec![h, h, h],
            Prefactor::CosLCosV,
            vec![([0, 0, 0], 1.0), ([0, 0, 1], 0.5)],
            vec![
                ([0, 0, 0], 0.03 + 0.25),
                ([0, 2, 0], 1.0),
                ([2, 0, 0], 0.25),
                ([1, 1, 0], 1.0),
                ([0, 1, 0], 1.0),
                ([1, 0, 0], 0.5),
                ([0, 0, 2], 1.0),
            ],
        ),
        Parametrization::Back => (
            vec![0.0, -h, -h],
            vec![h, h, h],
            Prefactor::None,
            vec![([0, 0, 0], 1.0), ([1, 0, 0], 0.3)],
            vec![([0, 0, 0], 0.02), ([0, 2, 0], 1.0), ([0, 0, 2], 1.0)],
        ),
        Parametrization::LightView => (
            vec![0.0, -PI, -PI],
            vec![h, PI, PI],
            Prefactor::CosLCosV,
            vec![([0, 0, 0], 1.0), ([0, 1, 0], 0.4)],
            vec![([0, 0, 0], 0.005), ([0, 2, 0], 1.0), ([0, 0, 2], 1.0)],
        ),
        Parametrization::Rusinkiewicz => (
            vec![0.0, 0.0, -PI],
            vec![h, h, PI],
            Prefactor::None,
            vec![([0, 0, 0], 1.0), ([0, 1, 0], 0.5), ([0, 0, 2], 0.3)],
            vec![([0, 0, 0], 0.02 + 1.0), ([1, 0, 0], 2.0), ([2, 0, 0], 1.0)],
        ),
        other => panic!("no synthetic model for {other:?}"),
    };
    model(param, prefactor, min, max, chebyshev(&p), chebyshev(&q))
}

fn model(param: Parametrization, prefactor: Prefactor, min: Vec<f64>, max: Vec<f64>, p: Poly, q: Poly) -> Model {
    let m = Model {
        parametrization: param,
        basis: Basis::Chebyshev,
        prefactor,
        domain: DomainMap { min, max },
        output: OutputUnit::InvSteradian,
        channels: vec![Channel { name: "0".into(), p, q, stats: ChannelStats::default() }],
        meta: vec![("source".into(), "tests/sampler.rs".into())],
    };
    m.check().unwrap();
    m
}

const SYNTHETIC: [Parametrization; 4] =
    [Parametrization::Native, Parametrization::LightView, Parametrization::Back, Parametrization::Rusinkiewicz];

/// Every model of the tests with a name: the reference fit, then one
/// synthetic model per direction parametrization.
fn models() -> Vec<(String, Model)> {
    let mut v = vec![("reference (back)".to_string(), reference())];
    for p in SYNTHETIC {
        v.push((format!("synthetic {}", p.cli_name()), synthetic(p)));
    }
    v
}

/// Two points drawn uniformly in solid angle (uniform in `cos theta` and
/// `phi`) in the stratum `cos theta` in `[zb, za]`, `phi` in `[pa, pa + dp]`:
/// the values of `f` there.
fn two_points(za: f64, zb: f64, pa: f64, dp: f64, rng: &mut SplitMix, f: &impl Fn([f64; 3]) -> f64) -> (f64, f64) {
    let mut point = || {
        let z = zb + rng.uniform() * (za - zb);
        let phi = pa + rng.uniform() * dp;
        let s = ((1.0 - z) * (1.0 + z)).max(0.0).sqrt();
        f([s * phi.cos(), s * phi.sin(), z])
    };
    (point(), point())
}

/// Strata whose jump measure `(area * jump)^2` exceeds this multiple of the
/// region's mean are split...
const REFINE_FACTOR: f64 = 1.0;
/// ... if it also exceeds `JUMP_FLOOR^2`: a jump worth less than 1e-6 of
/// probability (0.2 of the chi-square test's 200,000 samples) is left to the
/// two points of its stratum, so that smooth regions are not refined.
const JUMP_FLOOR: f64 = 1e-6;
/// Split strata are cut into `REFINE x REFINE` sub-strata.
const REFINE: usize = 8;

/// `int f dOmega` over `theta` in `[t0, t1]`, `phi` in `[p0, p1]` by
/// adaptive stratified Monte Carlo. Strata: an `nt x nphi` grid uniform in
/// `theta` and `phi`, each weighted by its exact solid angle, with two
/// points per stratum drawn uniformly in solid angle ([`two_points`]). A
/// pilot pass (one point per stratum) flags the strata whose value differs
/// most from a neighbour's (`(area * jump)^2` above `REFINE_FACTOR` times
/// its mean and above `JUMP_FLOOR^2`): the density jumps there. The
/// estimate then uses fresh points only, in `REFINE x REFINE` sub-strata for
/// the flagged strata, so it stays unbiased for any integrand. Returns the
/// estimate and its standard error (from the two points of each final
/// stratum).
///
/// Why not a midpoint rule: the sampler's density is piecewise constant, and
/// a regular grid misassigns the same fraction of a quadrature row all along
/// each straight cell boundary (`theta` or `phi` constant), so its errors add
/// up coherently; on the reference fit, whose density jumps from about 1 to
/// 72 between neighbouring cells, a 999 x 1999 midpoint grid was off by
/// 0.5 %. Jittered points are unbiased, their errors add up like a random
/// walk, the refinement puts points where the density jumps, and the
/// standard error says how far to trust the figure. Strata are uniform in
/// `theta`, not `cos theta`: the sampler's rows near the pole are narrow in
/// `cos theta` (3e-4 for the default first row).
fn adaptive(
    nt: usize,
    nphi: usize,
    (t0, t1): (f64, f64),
    (p0, p1): (f64, f64),
    rng: &mut SplitMix,
    f: impl Fn([f64; 3]) -> f64,
) -> (f64, f64) {
    let (dt, dp) = ((t1 - t0) / nt as f64, (p1 - p0) / nphi as f64);
    let bounds: Vec<f64> = (0..=nt).map(|j| (t0 + j as f64 * dt).cos()).collect();
    // Pilot: one point per stratum.
    let mut pilot = Vec::with_capacity(nt * nphi);
    for j in 0..nt {
        for k in 0..nphi {
            pilot.push(two_points(bounds[j], bounds[j + 1], p0 + k as f64 * dp, dp, rng, &f).0);
        }
    }
    // A stratum is flagged by the difference between its pilot value and its
    // neighbours': a cell boundary along which the density jumps runs
    // through the stratum or its neighbour.
    let mut flag = vec![0.0; nt * nphi];
    for j in 0..nt {
        let area = (bounds[j] - bounds[j + 1]) * dp;
        for k in 0..nphi {
            let here = pilot[j * nphi + k];
            let mut jump: f64 = 0.0;
            for (dj, dk) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let (jj, kk) = (j as i64 + dj, k as i64 + dk);
                if (0..nt as i64).contains(&jj) && (0..nphi as i64).contains(&kk) {
                    jump = jump.max((here - pilot[jj as usize * nphi + kk as usize]).abs());
                }
            }
            flag[j * nphi + k] = area * area * jump * jump;
        }
    }
    let mean = flag.iter().sum::<f64>() / flag.len() as f64;
    let threshold = (REFINE_FACTOR * mean).max(JUMP_FLOOR * JUMP_FLOOR);
    let (mut sum, mut var) = (0.0, 0.0);
    for j in 0..nt {
        let area = (bounds[j] - bounds[j + 1]) * dp;
        for k in 0..nphi {
            let pa = p0 + k as f64 * dp;
            if flag[j * nphi + k] > threshold {
                let sub_dt = dt / REFINE as f64;
                for a in 0..REFINE {
                    let ta = t0 + j as f64 * dt + a as f64 * sub_dt;
                    let (za, zb) = (ta.cos(), (ta + sub_dt).cos());
                    let sub_area = (za - zb) * dp / REFINE as f64;
                    for b in 0..REFINE {
                        let pb = pa + b as f64 * dp / REFINE as f64;
                        let (f1, f2) = two_points(za, zb, pb, dp / REFINE as f64, rng, &f);
                        sum += sub_area * 0.5 * (f1 + f2);
                        var += sub_area * sub_area * (f1 - f2) * (f1 - f2) / 4.0;
                    }
                }
            } else {
                let (f1, f2) = two_points(bounds[j], bounds[j + 1], pa, dp, rng, &f);
                sum += area * 0.5 * (f1 + f2);
                var += area * area * (f1 - f2) * (f1 - f2) / 4.0;
            }
        }
    }
    (sum, var.sqrt())
}

// ---------------------------------------------------------------- 1. normalisation

/// Strata of the normalisation test: 251 x 501 in `(theta, phi)` before
/// refinement, unrelated to the sampler's cells (the counts are prime to the
/// default 64 and 128, the light is at azimuth 0.7, and the points are
/// random).
const NORM_GRID: (usize, usize) = (251, 501);
/// Strata for the reference fit: its density jumps by a factor of up to 300
/// between neighbouring rows (a cliff of the fit where its coordinates leave
/// the fitted box), which needs finer strata for the same standard error.
const NORM_GRID_REFERENCE: (usize, usize) = (499, 999);

/// Tolerance on `|integral - 1|`: at least five standard errors of the
/// stratified estimate (asserted below; they are 1e-5 to 1e-4 on these
/// models), and still far below what a wrong density gives (a missing
/// solid-angle factor, or a mixture share left out: errors of 5 % and more).
const NORM_TOL: f64 = 1e-3;

#[test]
fn pdf_integrates_to_one() {
    let settings = SamplerSettings::default();
    let mut rng = SplitMix(17);
    for (name, m) in models() {
        let s = Sampler::new(&m, &settings).unwrap();
        for theta_i in [0.05, 0.5, 0.9, 1.4] {
            let wi = sph(theta_i, 0.7);
            let grid = if name.starts_with("reference") { NORM_GRID_REFERENCE } else { NORM_GRID };
            let (integral, se) = adaptive(grid.0, grid.1, (0.0, FRAC_PI_2), (-PI, PI), &mut rng, |wo| s.pdf(wi, wo));
            println!("{name:>24} theta_i {theta_i:4.2}: integral of pdf {integral:.7} (standard error {se:.1e})");
            assert!(5.0 * se < NORM_TOL, "{name} theta_i {theta_i}: standard error {se} too large for the test");
            assert!((integral - 1.0).abs() < NORM_TOL, "{name} theta_i {theta_i}: {integral} +- {se}");
        }
    }
}

/// Midpoint rule on a grid aligned with the sampler's cells (in the frame of
/// the light: `theta` rows 3 per table row, `phi` columns 3 per table
/// column, starting at the first column's edge `-dphi / 2`). It knows the
/// table layout, so it is exact for the table part and checks the
/// normalisation far more tightly than the independent estimate above; only
/// the smooth cosine share `0.05 cos / pi` carries the rule's `O(h^2)`
/// error, 4e-7 at this resolution.
const ALIGNED_TOL: f64 = 1e-6;

#[test]
fn pdf_integrates_to_one_on_the_cell_grid() {
    let settings = SamplerSettings::default();
    let (no, np) = (settings.theta_o_bins, settings.phi_o_bins);
    let dphi = 2.0 * PI / np as f64;
    for (name, m) in models() {
        let s = Sampler::new(&m, &settings).unwrap();
        for (theta_i, azimuth) in [(0.05, 0.0), (0.5, 2.0), (1.4, -1.0)] {
            let wi = sph(theta_i, azimuth);
            let (dt, dp) = (FRAC_PI_2 / (3 * no) as f64, dphi / 3.0);
            let mut integral = 0.0;
            for j in 0..3 * no {
                let (ta, tb) = (j as f64 * dt, (j + 1) as f64 * dt);
                let theta = 0.5 * (ta + tb);
                let row: f64 =
                    (0..3 * np).map(|k| s.pdf(wi, sph(theta, azimuth - 0.5 * dphi + (k as f64 + 0.5) * dp))).sum();
                integral += row * (ta.cos() - tb.cos()) * dp;
            }
            assert!((integral - 1.0).abs() < ALIGNED_TOL, "{name} theta_i {theta_i}: {integral}");
        }
    }
}

// ---------------------------------------------------------------- 2. chi-square

/// Samples per chi-square test (pbrt-v3's `chi2test` draws 1e6 for a 10 x 20
/// grid; 200,000 keeps the whole file fast and still gives each of the
/// 200 bins an expected count of about 1,000 on average).
const CHI2_SAMPLES: usize = 200_000;
/// Chi-square bins: `cos theta` x `phi`, as in pbrt-v3's and Mitsuba's tests.
const CHI2_BINS: (usize, usize) = (10, 20);
/// Strata per bin and axis for the expected counts ([`adaptive`], before
/// refinement): 115,200 strata over the hemisphere, and the errors they leave
/// are checked against [`CHI2_MAX_INFLATION`].
const CHI2_SUBGRID: usize = 24;
/// Most the errors of the expected counts may add to the statistic, per
/// degree of freedom (the statistic's own standard deviation is
/// `sqrt(2 dof)`, 20 for 200 bins: 2 % of `dof` is a fifth of that).
const CHI2_MAX_INFLATION: f64 = 0.02;
/// Bins expected to hold fewer samples are pooled into one (pbrt-v3's
/// `CHI2_MINFREQ`, Mitsuba's `min_freq`: the chi-square approximation needs
/// expected counts of about 5 or more).
const CHI2_MIN_EXPECTED: f64 = 5.0;
/// Significance level of each test (pbrt-v3's and Mitsuba's default).
const CHI2_SIGNIFICANCE: f64 = 0.01;
/// The standard normal quantile at `1 - CHI2_SIGNIFICANCE` = 0.99
/// (tabulated value of `Phi^-1(0.99)`).
const Z_99: f64 = 2.326_347_874_040_841;

/// Chi-square quantile at `1 - CHI2_SIGNIFICANCE` for `k` degrees of
/// freedom by the Wilson-Hilferty approximation: `(X / k)^(1/3)` is nearly
/// normal with mean `1 - 2 / (9k)` and variance `2 / (9k)` (relative error
/// below 1e-3 for `k` in the hundreds).
fn chi2_critical(k: usize) -> f64 {
    let k = k as f64;
    let v = 2.0 / (9.0 * k);
    k * (1.0 - v + Z_99 * v.sqrt()).powi(3)
}

/// Bin of a direction: `cos theta` and the azimuth in `[-pi, pi)`.
fn chi2_bin(wo: [f64; 3]) -> usize {
    let (nz, np) = CHI2_BINS;
    let j = ((wo[2] * nz as f64) as usize).min(nz - 1);
    let phi = wo[1].atan2(wo[0]);
    let k = (((phi + PI) / (2.0 * PI) * np as f64) as usize).min(np - 1);
    j * np + k
}

/// Expected counts per bin of `pdf` (numerical integration, [`adaptive`]),
/// and what their errors add to the statistic on average,
/// `sum_i (N se_i)^2 / E_i` (the expectation of `(O - E_true)^2 / E` grows by
/// the squared error of `E`).
fn expected_counts(pdf: impl Fn([f64; 3]) -> f64) -> (Vec<f64>, f64) {
    let (nz, np) = CHI2_BINS;
    let mut rng = SplitMix(0xC0FFEE);
    let mut e = vec![0.0; nz * np];
    let mut inflation = 0.0;
    for j in 0..nz {
        for k in 0..np {
            // The bin's `cos theta` range [j, j + 1] / nz as a `theta` range.
            let t = (((j + 1) as f64 / nz as f64).acos(), (j as f64 / nz as f64).acos());
            let p = (-PI + 2.0 * PI * k as f64 / np as f64, -PI + 2.0 * PI * (k + 1) as f64 / np as f64);
            let (integral, se) = adaptive(CHI2_SUBGRID, CHI2_SUBGRID, t, p, &mut rng, &pdf);
            let n = CHI2_SAMPLES as f64;
            e[j * np + k] = n * integral;
            if integral > 0.0 {
                inflation += (n * se).powi(2) / (n * integral);
            }
        }
    }
    (e, inflation)
}

/// The statistic and its degrees of freedom, bins of low expected count pooled.
fn chi2_statistic(observed: &[f64], expected: &[f64]) -> (f64, usize) {
    let mut order: Vec<usize> = (0..expected.len()).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut pool_o, mut pool_e, mut stat, mut bins) = (0.0, 0.0, 0.0, 0);
    for &i in &order {
        if expected[i] < CHI2_MIN_EXPECTED {
            pool_o += observed[i];
            pool_e += expected[i];
        } else {
            stat += (observed[i] - expected[i]).powi(2) / expected[i];
            bins += 1;
        }
    }
    if pool_e > 0.0 {
        // A pool still below the minimum is merged with nothing and counted
        // anyway when it holds samples (pbrt-v3 does the same).
        stat += (pool_o - pool_e).powi(2) / pool_e;
        bins += 1;
    } else if pool_o > 0.0 {
        // Samples where the density integrates to 0: no chi-square can pass.
        return (f64::INFINITY, bins.max(1));
    }
    (stat, bins.saturating_sub(1).max(1))
}

/// Draws `CHI2_SAMPLES` directions for `wi` and bins them.
fn observed_counts(s: &Sampler, wi: [f64; 3], seed: u64) -> Vec<f64> {
    let (nz, np) = CHI2_BINS;
    let mut rng = SplitMix(seed);
    let mut o = vec![0.0; nz * np];
    let mut misses = 0;
    for _ in 0..CHI2_SAMPLES {
        match s.sample(wi, rng.uniform(), rng.uniform()) {
            Some(x) => o[chi2_bin(x.wo)] += 1.0,
            None => misses += 1,
        }
    }
    assert_eq!(misses, 0, "draws without a sample");
    o
}

#[test]
fn chi_square_goodness_of_fit() {
    let settings = SamplerSettings::default();
    let mut seed = 1;
    for (name, m) in models() {
        let s = Sampler::new(&m, &settings).unwrap();
        for (theta_i, azimuth) in [(0.5, 0.7), (1.1, -2.3)] {
            let wi = sph(theta_i, azimuth);
            let (expected, inflation) = expected_counts(|wo| s.pdf(wi, wo));
            let total: f64 = expected.iter().sum();
            assert!((total / CHI2_SAMPLES as f64 - 1.0).abs() < NORM_TOL, "{name}: expected counts sum to {total}");
            seed += 1;
            let observed = observed_counts(&s, wi, seed);
            let (stat, dof) = chi2_statistic(&observed, &expected);
            let crit = chi2_critical(dof);
            println!(
                "{name:>24} theta_i {theta_i:3.1}: chi2 = {stat:8.2}, {dof} dof, critical (p = {CHI2_SIGNIFICANCE}) {crit:.2} \
                 (quadrature adds ~{inflation:.2})"
            );
            // The expected counts are accurate enough not to move the statistic.
            assert!(inflation < CHI2_MAX_INFLATION * dof as f64, "{name}: quadrature error adds {inflation}");
            assert!(stat < crit, "{name} theta_i {theta_i}: chi2 {stat} >= {crit} ({dof} dof)");
        }
    }
}

/// The test above can fail: the same draws against the cosine density (the
/// sampler's own mixture component) are rejected by a wide margin.
#[test]
fn chi_square_rejects_a_wrong_density() {
    let m = reference();
    let s = Sampler::new(&m, &SamplerSettings::default()).unwrap();
    let wi = sph(0.5, 0.7);
    let (expected, _) = expected_counts(|wo| wo[2].max(0.0) / PI);
    let (stat, dof) = chi2_statistic(&observed_counts(&s, wi, 99), &expected);
    println!("reference against cos/pi: chi2 = {stat:.0}, critical {:.2}", chi2_critical(dof));
    assert!(stat > 10.0 * chi2_critical(dof));
    // A subtler error: the table without the cosine share (its density
    // scaled by 1 / (1 - COSINE_MIX)), i.e. a mixture weight left out of `pdf`.
    let (expected, _) = expected_counts(|wo| (s.pdf(wi, wo) - COSINE_MIX * wo[2].max(0.0) / PI) / (1.0 - COSINE_MIX));
    let (stat, dof) = chi2_statistic(&observed_counts(&s, wi, 99), &expected);
    println!("reference against the table alone: chi2 = {stat:.0}, critical {:.2}", chi2_critical(dof));
    assert!(stat > chi2_critical(dof));
}

// ---------------------------------------------------------------- 3. consistency

/// `|wo| - 1` allowed for a drawn direction: a few roundings of
/// `sqrt((1 - z)(1 + z)) (cos phi, sin phi)`.
const UNIT_TOL: f64 = 1e-12;
/// Relative tolerance of the rotation-invariance comparison: the rotation
/// and its inverse each round to ~1e-16 relative.
const ROT_TOL: f64 = 1e-12;

#[test]
fn pdf_weight_and_directions_agree_with_sample() {
    let settings = SamplerSettings::default();
    let mut rng = SplitMix(7);
    for (name, m) in models() {
        let s = Sampler::new(&m, &settings).unwrap();
        let ev = m.evaluator();
        for _ in 0..20_000 {
            let wi = sph(rng.uniform() * 1.55, (2.0 * rng.uniform() - 1.0) * PI);
            let x = s.sample(wi, rng.uniform(), rng.uniform()).unwrap_or_else(|| panic!("{name}: no sample"));
            assert_eq!(s.pdf(wi, x.wo).to_bits(), x.pdf.to_bits(), "{name}");
            assert!(x.pdf > 0.0 && x.pdf.is_finite());
            assert_eq!(x.weight.to_bits(), (ev.eval_cos(0, wi, x.wo) / x.pdf).to_bits(), "{name}");
            assert_eq!(s.eval_cos(wi, x.wo), ev.eval_cos(0, wi, x.wo));
            let n = x.wo.iter().map(|c| c * c).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < UNIT_TOL && x.wo[2] > 0.0, "{name}: {:?}", x.wo);
        }
    }
}

#[test]
fn rotation_invariance_and_determinism() {
    let m = reference();
    let settings = SamplerSettings::default();
    let s = Sampler::new(&m, &settings).unwrap();
    let again = Sampler::new(&m, &settings).unwrap();
    let mut rng = SplitMix(11);
    // Incidences at bin centres (far from bin edges, where the bin of a
    // rotated light could differ by rounding).
    let d = FRAC_PI_2 / settings.theta_i_bins as f64;
    for i in 0..5_000 {
        let theta_i = ((i % settings.theta_i_bins) as f64 + 0.5) * d;
        let wi = sph(theta_i, 0.0);
        let (u1, u2) = (rng.uniform(), rng.uniform());
        let a = (2.0 * rng.uniform() - 1.0) * PI;
        let x = s.sample(wi, u1, u2).unwrap();
        let y = s.sample(rot_z(a, wi), u1, u2).unwrap();
        let r = rot_z(a, x.wo);
        assert!(r.iter().zip(&y.wo).all(|(p, q)| (p - q).abs() < ROT_TOL), "{:?} vs {:?}", r, y.wo);
        assert!((x.pdf - y.pdf).abs() <= ROT_TOL * x.pdf, "{} vs {}", x.pdf, y.pdf);
        assert!((x.weight - y.weight).abs() <= 1e-9 * x.weight.abs().max(1e-300), "{} vs {}", x.weight, y.weight);
        // Determinism: the same call, and another sampler from the same model, give the same bits.
        assert_eq!(s.sample(wi, u1, u2), Some(x));
        assert_eq!(again.sample(rot_z(a, wi), u1, u2), Some(y));
    }
}

#[test]
fn hostile_inputs_give_none_or_zero() {
    let m = reference();
    let s = Sampler::new(&m, &SamplerSettings::default()).unwrap();
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    let good = sph(0.5, 0.3);
    let bad_dirs = [
        [nan, 0.0, 1.0],
        [0.0, 0.0, nan],
        [inf, 0.0, 1.0],
        [0.0, 0.0, -inf],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
        [0.3, 0.1, -0.5],
        [1.0, 0.0, 0.0],  // grazing
        [1.0, 0.0, -0.0], // grazing, signed zero
        [f64::MAX, f64::MAX, -1.0],
    ];
    for w in bad_dirs {
        assert_eq!(s.sample(w, 0.3, 0.6), None, "{w:?}");
        assert_eq!(s.pdf(w, good), 0.0, "{w:?}");
        assert_eq!(s.pdf(good, w), 0.0, "{w:?}");
    }
    for u in [nan, -0.0 - 1e-300, -0.5, 1.0, 1.5, inf, -inf] {
        assert_eq!(s.sample(good, u, 0.5), None, "u1 = {u}");
        assert_eq!(s.sample(good, 0.5, u), None, "u2 = {u}");
    }
    // Unnormalised, huge, tiny and subnormal lights are normalised, not refused.
    for w in [[0.0, 0.0, 1e300], [1e-310, 0.0, 1e-310], [3.0, -4.0, 5.0], [f64::MAX, 0.0, f64::MAX], [0.0, 0.0, 5e-324]]
    {
        for (u1, u2) in
            [(0.0, 0.0), (0.3, 0.9), (0.999_999, 0.999_999), (1.0 - f64::EPSILON / 2.0, 1.0 - f64::EPSILON / 2.0)]
        {
            let x = s.sample(w, u1, u2).unwrap_or_else(|| panic!("{w:?} {u1} {u2}"));
            assert!(x.wo.iter().all(|c| c.is_finite()) && x.wo[2] > 0.0 && x.pdf > 0.0 && x.weight.is_finite());
            assert_eq!(s.pdf(w, x.wo), x.pdf);
        }
    }
    // Any bits at all: no panic, and anything returned is well formed.
    let mut rng = SplitMix(5);
    for _ in 0..100_000 {
        let mut v = [0.0; 5];
        for c in &mut v {
            *c = f64::from_bits(rng.next_u64());
        }
        let wi = [v[0], v[1], v[2]];
        if let Some(x) = s.sample(wi, v[3], v[4]) {
            assert!(x.wo[2] > 0.0 && x.pdf > 0.0 && x.pdf.is_finite());
        }
        let p = s.pdf(wi, [v[3], v[4], v[0]]);
        assert!(p >= 0.0 && p.is_finite());
    }
}

#[test]
fn settings_are_validated() {
    let m = reference();
    let d = SamplerSettings::default();
    assert_eq!((d.theta_i_bins, d.theta_o_bins, d.phi_o_bins, d.channel), (32, 64, 128, 0));
    d.validate(&m).unwrap();
    for (bad, name) in [
        (SamplerSettings { theta_i_bins: 0, ..d }, "theta_i_bins"),
        (SamplerSettings { theta_o_bins: MAX_BINS + 1, ..d }, "theta_o_bins"),
        (SamplerSettings { phi_o_bins: usize::MAX, ..d }, "phi_o_bins"),
    ] {
        match Sampler::new(&m, &bad) {
            Err(SamplerError::Bins { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{bad:?}: {other:?}"),
        }
    }
    let big = SamplerSettings { theta_i_bins: MAX_BINS, theta_o_bins: MAX_BINS, phi_o_bins: 2, channel: 0 };
    assert_eq!(big.validate(&m), Err(SamplerError::TooLarge { cells: 2 * MAX_CELLS }));
    let ch = SamplerSettings { channel: 1, ..d };
    assert_eq!(ch.validate(&m), Err(SamplerError::Channel { channel: 1, count: 1 }));
    let mut raw = synthetic(Parametrization::Back);
    raw.parametrization = Parametrization::Raw(3);
    assert_eq!(Sampler::new(&raw, &d).unwrap_err(), SamplerError::NoDirections);
    let mut broken = reference();
    broken.channels[0].q.coeffs.pop();
    assert!(matches!(Sampler::new(&broken, &d), Err(SamplerError::Model(_))));
    // Memory as documented: 4 bytes per cell plus the per-row CDFs.
    let s = Sampler::new(&m, &d).unwrap();
    assert_eq!(s.table_bytes(), 32 * 64 * 128 * 4 + (32 * 65 + 65 + 32) * 8);
    // The smallest table works: one cell, so the table part is uniform over the hemisphere.
    let one = SamplerSettings { theta_i_bins: 1, theta_o_bins: 1, phi_o_bins: 1, channel: 0 };
    let s = Sampler::new(&m, &one).unwrap();
    let wo = sph(0.4, 1.0);
    let want = COSINE_MIX * wo[2] / PI + (1.0 - COSINE_MIX) / (2.0 * PI);
    assert!((s.pdf(sph(0.5, 0.0), wo) - want).abs() < 1e-15);
}

/// A fit that is negative (so clamped to 0) at small incidences: those bins
/// have no table mass and sample the cosine distribution exactly; the others
/// use the table.
#[test]
fn empty_incidences_sample_the_cosine_density() {
    let h = FRAC_PI_2;
    let p = chebyshev(&[([1, 0, 0], 1.0)]); // u0: negative for tl < pi/4
    let q = chebyshev(&[([0, 0, 0], 1.0)]);
    let m = model(Parametrization::Native, Prefactor::None, vec![0.0, -h, -h], vec![h, h, h], p, q);
    let settings = SamplerSettings::default();
    let s = Sampler::new(&m, &settings).unwrap();
    assert_eq!(s.cosine_only_bins(), settings.theta_i_bins / 2);
    let mut rng = SplitMix(3);
    for _ in 0..10_000 {
        let wi = sph(0.5, 1.0); // bin 10 of 32: below pi/4
        let x = s.sample(wi, rng.uniform(), rng.uniform()).unwrap();
        // `cos / pi` up to the rounding of the rotation and of `* (1 / pi)`.
        assert!((x.pdf - x.wo[2] / PI).abs() <= 4.0 * f64::EPSILON * x.pdf, "{} vs {}", x.pdf, x.wo[2] / PI);
        assert!(x.weight <= 0.0); // the fit's own (negative) value, not clamped
        let wi = sph(1.2, 1.0);
        let x = s.sample(wi, rng.uniform(), rng.uniform()).unwrap();
        assert!(x.weight > 0.0);
    }
    let wi = sph(0.5, 1.0);
    // cos / pi alone (unbiased stratified estimate: within 5 standard errors).
    let (integral, se) = adaptive(400, 800, (0.0, FRAC_PI_2), (-PI, PI), &mut rng, |wo| s.pdf(wi, wo));
    assert!((integral - 1.0).abs() < 5.0 * se + 1e-12 && se < 1e-5, "{integral} +- {se}");
    // An identically zero fit: every bin is cosine-only, weights are 0.
    let zero = model(
        Parametrization::Back,
        Prefactor::CosLCosV,
        vec![0.0, -h, -h],
        vec![h, h, h],
        chebyshev(&[([0, 0, 0], 0.0)]),
        chebyshev(&[([0, 0, 0], 1.0)]),
    );
    let s = Sampler::new(&zero, &settings).unwrap();
    assert_eq!(s.cosine_only_bins(), settings.theta_i_bins);
    let x = s.sample(sph(0.3, 0.0), 0.4, 0.2).unwrap();
    assert_eq!(x.weight, 0.0);
    assert!((x.pdf - x.wo[2] / PI).abs() <= 4.0 * f64::EPSILON * x.pdf);
}

// ---------------------------------------------------------------- 4. variance

/// Samples per estimator in the variance comparison.
const VAR_SAMPLES: usize = 100_000;

/// The estimator of `int f_r cos dOmega` (the directional albedo a renderer
/// integrates for one light direction) on the retroreflective fit, at 0.5
/// rad (29 degrees) of incidence, inside the fitted range (15 to 60
/// degrees): the sampler's weights against cosine-hemisphere sampling
/// (`pi f_r` per draw) at equal sample counts.
#[test]
fn lower_variance_than_cosine_sampling() {
    let m = reference();
    let s = Sampler::new(&m, &SamplerSettings::default()).unwrap();
    let ev = m.evaluator();
    let wi = sph(0.5, 1.1);
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var)
    };
    let mut rng = SplitMix(2024);
    let ours: Vec<f64> =
        (0..VAR_SAMPLES).map(|_| s.sample(wi, rng.uniform(), rng.uniform()).map_or(0.0, |x| x.weight)).collect();
    let cosine: Vec<f64> = (0..VAR_SAMPLES)
        .map(|_| {
            let (u1, u2) = (rng.uniform(), rng.uniform());
            let r = u1.sqrt();
            let phi = 2.0 * PI * u2;
            let wo = [r * phi.cos(), r * phi.sin(), (1.0 - u1).sqrt()];
            if wo[2] > 0.0 {
                PI * ev.eval(0, wi, wo)
            } else {
                0.0
            }
        })
        .collect();
    let (m1, v1) = stats(&ours);
    let (m2, v2) = stats(&cosine);
    let ratio = v2 / v1;
    println!(
        "albedo at 0.5 rad: sampler {m1:.6} (variance {v1:.3e}), cosine {m2:.6} (variance {v2:.3e}); ratio {ratio:.1}"
    );
    // Both are unbiased estimators of the same integral: they agree within
    // five standard errors of the difference.
    let se = ((v1 + v2) / VAR_SAMPLES as f64).sqrt();
    assert!((m1 - m2).abs() < 5.0 * se, "{m1} vs {m2} (se {se})");
    assert!(v1 < v2, "sampler variance {v1} not below cosine sampling's {v2}");
}
