//! Nonlinear least-squares fits of the parametric models (paper section 5,
//! equation 8) with Levenberg-Marquardt (the `levenberg-marquardt` crate).
//!
//! # Problem
//! For a model `f_p` ([`super::parametric`]) and the selected samples
//! `(x_s, y_s)`, minimise `sum_s (f_p(x_s) - y_s)^2`. The samples are those
//! of the rational fit: [`crate::fit::select`] with the
//! [`FitSettings`]' selection (retro half, `min`/`max` box in its
//! parametrization), one output channel, values as they are in the file.
//!
//! # Bounds
//! The optimizer moves unconstrained values `q`; each parameter is
//! `p = T(q)` with the transform of its [`super::parametric::ParamSpec`]:
//! `exp` for positive parameters (roughness, exponents, scales, `kd`), a
//! logistic onto `[0, 1]` for `F0`, identity for the free Lafortune `cz`.
//! The Jacobian is the analytic model gradient times `dp/dq`.
//!
//! # Starting points
//! Several deterministic starts built from the data (largest value
//! `y_max`, its geometry, the 10th percentile `y_10` as the diffuse guess):
//! * Blinn: `N` in {10, 100, 1000}, `ks = y_max - kd`;
//! * Beckmann: `alpha` in {0.05, 0.15, 0.4}, `ks` giving the peak value;
//! * ABC: `(B, C)` in {(100, 1), (1000, 0.5), (10, 2), (10000, 0.3)},
//!   `A = y_max - kd`;
//! * Lafortune: `n` in {10, 100, 1000}, `cx = cz = (y_max - kd)^(1/n)`
//!   (lobe `j` of several: amplitude divided by the lobe count, `n / 4^j`);
//! * with Fresnel each start twice, `F0` = 0.9 and 0.3; shadowing starts at
//!   `alpha_g = 0.3`; `kd = max(y_10, 1e-3 y_max)`.
//!
//! Every start runs to termination (in parallel; the result does not depend
//! on the thread count); the answer is the start of smallest residual
//! (ties: the first start).
//!
//! # Outcome
//! A fit always returns a report ([`NlFitReport`]) with the best parameters
//! seen and a status ([`NlStatus`]): `Converged` (the crate's `ftol`, `xtol`
//! or `gtol` test), `MaxEvaluations` (`patience * (n + 1)` evaluations),
//! `Stalled` (no further progress possible at machine precision; the
//! parameters are usually a minimum), `NumericalError`. Not converging is
//! a status, never an `Err`; `Err` is for invalid input only.

use super::parametric::{Geometry, Lobe, ParamSpec, ParametricModel};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::FitSettings;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::time::Instant;

/// Settings of a nonlinear fit, with documented defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NlFitSettings {
    /// Evaluations allowed per start: `patience * (n + 1)`. Default: 200.
    pub patience: usize,
    /// The crate's `ftol`, `xtol` and `gtol`. Default: 1e-10.
    pub tolerance: f64,
    /// Use at most this many of the default starts (0 = all). Default: 0.
    pub max_starts: usize,
    /// Starting points in natural units, replacing the default ones.
    /// Default: none.
    pub starts: Option<Vec<Vec<f64>>>,
    /// Output channel fitted. Default: 0.
    pub channel: usize,
}

impl Default for NlFitSettings {
    fn default() -> Self {
        NlFitSettings { patience: 200, tolerance: 1e-10, max_starts: 0, starts: None, channel: 0 }
    }
}

/// How a fit (or one start) ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NlStatus {
    /// A convergence test passed.
    Converged,
    /// The evaluation budget ran out first.
    MaxEvaluations,
    /// No progress possible at machine precision (usually at a minimum).
    Stalled,
    /// Non-finite values stopped the optimizer.
    NumericalError,
}

impl NlStatus {
    fn of(t: &TerminationReason) -> NlStatus {
        match t {
            TerminationReason::ResidualsZero | TerminationReason::Orthogonal | TerminationReason::Converged { .. } => {
                NlStatus::Converged
            }
            TerminationReason::LostPatience => NlStatus::MaxEvaluations,
            TerminationReason::NoImprovementPossible(_) => NlStatus::Stalled,
            _ => NlStatus::NumericalError,
        }
    }
}

/// One starting point and where it ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartReport {
    /// Starting parameters (natural units, moved inside the bounds).
    pub start: Vec<f64>,
    /// Best parameters reached.
    pub params: Vec<f64>,
    /// Status.
    pub status: NlStatus,
    /// The optimizer's termination reason, verbatim.
    pub termination: String,
    /// RMS residual at `params`.
    pub l2: f64,
    /// Residual evaluations.
    pub evaluations: usize,
}

/// Result of a nonlinear fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NlFitReport {
    /// The model.
    pub model: ParametricModel,
    /// Its display name.
    pub name: String,
    /// Parameter names, bounds and transforms.
    pub param_specs: Vec<ParamSpec>,
    /// Fitted parameters (natural units) of the best start.
    pub params: Vec<f64>,
    /// Status of the best start.
    pub status: NlStatus,
    /// Samples fitted.
    pub samples: usize,
    /// RMS error `sqrt(mean (f - y)^2)`.
    pub l2: f64,
    /// Largest absolute error.
    pub linf: f64,
    /// Index of the best start in `starts`.
    pub best_start: usize,
    /// Every start.
    pub starts: Vec<StartReport>,
    /// Wall time in seconds.
    pub seconds: f64,
}

impl NlFitReport {
    /// The fitted model, ready to evaluate.
    pub fn fitted(&self) -> super::parametric::FittedModel {
        super::parametric::FittedModel { model: self.model, params: self.params.clone() }
    }
}

/// Selected samples, ready for the models: geometry, value, incidence.
#[derive(Clone, Debug, PartialEq)]
pub struct Samples {
    /// Per-sample geometry.
    pub geometry: Vec<Geometry>,
    /// Per-sample value (one channel).
    pub y: Vec<f64>,
    /// Per-sample incidence `tl` (radians).
    pub theta_l: Vec<f64>,
}

impl Samples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }
}

/// The samples a rational fit with `fit` would use, channel `channel`.
pub fn samples(data: &Dataset, fit: &FitSettings, channel: usize) -> Result<Samples> {
    if channel >= data.nout {
        return Err(Error::Settings(format!("channel {channel} does not exist: the data has {}", data.nout)));
    }
    fit.validate()?;
    let sel = crate::fit::select(data, fit)?.data;
    let mut out = Samples { geometry: vec![], y: vec![], theta_l: vec![] };
    for i in 0..sel.len() {
        let d = sel.param.to_dirs(sel.xi(i));
        out.geometry.push(Geometry::new(&d));
        out.y.push(sel.yi(i, channel));
        out.theta_l.push(d.l[0].atan2(d.l[2]));
    }
    Ok(out)
}

/// RMS and largest absolute error of a model on samples.
pub fn errors(model: &ParametricModel, p: &[f64], s: &Samples) -> (f64, f64) {
    let (mut s2, mut m) = (0.0, 0.0f64);
    for (g, y) in s.geometry.iter().zip(&s.y) {
        let e = model.eval(p, g) - y;
        s2 += e * e;
        m = m.max(e.abs());
    }
    ((s2 / s.len().max(1) as f64).sqrt(), m)
}

/// The default starting points of a model on samples (module docs).
pub fn default_starts(model: &ParametricModel, s: &Samples) -> Vec<Vec<f64>> {
    let mut ys: Vec<f64> = s.y.clone();
    ys.sort_by(f64::total_cmp);
    let ymax = ys.last().copied().unwrap_or(1.0).max(1e-6);
    let y10 = ys.get(ys.len() / 10).copied().unwrap_or(0.0);
    let kd = y10.max(1e-3 * ymax).max(1e-9);
    let amp = (ymax - if model.diffuse { kd } else { 0.0 }).max(1e-6);
    let peak = s.y.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0))).map(|(i, _)| i);
    let clcv = peak.map(|i| s.geometry[i].cos_l.max(1e-3) * s.geometry[i].cos_v.max(1e-3)).unwrap_or(1.0);
    let lobes: Vec<Vec<f64>> = match model.lobe {
        Lobe::Blinn(_) => [10.0, 100.0, 1000.0].iter().map(|&n| vec![amp, n]).collect(),
        Lobe::Beckmann(_) => {
            [0.05, 0.15, 0.4].iter().map(|&a: &f64| vec![amp * 4.0 * clcv * std::f64::consts::PI * a * a, a]).collect()
        }
        Lobe::Abc(_) => {
            [(100.0, 1.0), (1000.0, 0.5), (10.0, 2.0), (10000.0, 0.3)].iter().map(|&(b, c)| vec![amp, b, c]).collect()
        }
        Lobe::Lafortune { lobes } => [10.0, 100.0, 1000.0]
            .iter()
            .map(|&n: &f64| {
                (0..lobes)
                    .flat_map(|j| {
                        let nj = n / 4f64.powi(j as i32);
                        let c = (amp / lobes as f64).powf(1.0 / nj);
                        [c, c, nj]
                    })
                    .collect()
            })
            .collect(),
    };
    let mut out = vec![];
    let f0s: &[f64] = if model.fresnel { &[0.9, 0.3] } else { &[f64::NAN] };
    for &f0 in f0s {
        for l in &lobes {
            let mut p = l.clone();
            if model.fresnel {
                p.push(f0);
            }
            if model.shadowing {
                p.push(0.3);
            }
            if model.diffuse {
                p.push(kd);
            }
            out.push(p);
        }
    }
    out
}

/// The least-squares problem of one start, in unconstrained variables.
struct Problem<'a> {
    model: &'a ParametricModel,
    specs: &'a [ParamSpec],
    s: &'a Samples,
    q: DVector<f64>,
    p: Vec<f64>,
    /// Smallest cost seen and its `q`: kept whatever the termination.
    best: RefCell<(f64, DVector<f64>)>,
}

impl Problem<'_> {
    fn natural(specs: &[ParamSpec], q: &DVector<f64>) -> Vec<f64> {
        specs.iter().zip(q.iter()).map(|(s, &q)| s.from_free(q)).collect()
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.q.copy_from(x);
        self.p = Problem::natural(self.specs, x);
    }

    fn params(&self) -> DVector<f64> {
        self.q.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let r = DVector::from_iterator(
            self.s.len(),
            self.s.geometry.iter().zip(&self.s.y).map(|(g, y)| self.model.eval(&self.p, g) - y),
        );
        let cost = r.norm_squared();
        let mut b = self.best.borrow_mut();
        if cost.is_finite() && cost < b.0 && self.p.iter().all(|v| v.is_finite()) {
            *b = (cost, self.q.clone());
        }
        Some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let n = self.specs.len();
        let dpdq: Vec<f64> = self.specs.iter().zip(self.q.iter()).map(|(s, &q)| s.dp_dq(q)).collect();
        let mut j = DMatrix::zeros(self.s.len(), n);
        let mut grad = vec![0.0; n];
        for (i, g) in self.s.geometry.iter().enumerate() {
            self.model.eval_grad(&self.p, g, &mut grad);
            for k in 0..n {
                let v = grad[k] * dpdq[k];
                j[(i, k)] = if v.is_finite() { v } else { 0.0 };
            }
        }
        Some(j)
    }
}

/// Fits a model to prepared samples (module docs).
///
/// `Err` for an invalid model, invalid settings, starts of the wrong
/// length or no samples; the numerical outcome is the report's status.
pub fn fit_samples(s: &Samples, model: &ParametricModel, set: &NlFitSettings) -> Result<NlFitReport> {
    model.validate()?;
    if set.patience == 0 || set.tolerance.is_nan() || set.tolerance <= 0.0 {
        return Err(Error::Settings("nonlinear fit: patience and tolerance must be positive".into()));
    }
    if s.is_empty() {
        return Err(Error::Settings("nonlinear fit: no samples".into()));
    }
    let start_time = Instant::now();
    let specs = model.params();
    let mut starts = match &set.starts {
        Some(v) => v.clone(),
        None => default_starts(model, s),
    };
    if set.starts.is_none() && set.max_starts > 0 {
        starts.truncate(set.max_starts);
    }
    if starts.is_empty() || starts.iter().any(|p| p.len() != specs.len()) {
        return Err(Error::Settings(format!("{} needs starting points of {} parameters", model.name(), specs.len())));
    }
    let lm = LevenbergMarquardt::new()
        .with_ftol(set.tolerance)
        .with_xtol(set.tolerance)
        .with_gtol(set.tolerance)
        .with_patience(set.patience);
    let reports: Vec<StartReport> = starts
        .par_iter()
        .map(|p0| {
            let q0 = DVector::from_iterator(specs.len(), specs.iter().zip(p0).map(|(sp, &p)| sp.to_free(p)));
            let start = Problem::natural(&specs, &q0);
            let prob = Problem {
                model,
                specs: &specs,
                s,
                p: start.clone(),
                q: q0.clone(),
                best: RefCell::new((f64::INFINITY, q0.clone())),
            };
            let (prob, rep) = lm.minimize(prob);
            let (cost, qb) = prob.best.into_inner();
            let params = Problem::natural(&specs, &qb);
            let status = if cost.is_finite() { NlStatus::of(&rep.termination) } else { NlStatus::NumericalError };
            let (l2, _) = errors(model, &params, s);
            StartReport {
                start,
                params,
                status,
                termination: format!("{:?}", rep.termination),
                l2,
                evaluations: rep.number_of_evaluations,
            }
        })
        .collect();
    let best = (0..reports.len())
        .min_by(|&a, &b| {
            let key = |r: &StartReport| if r.l2.is_finite() { r.l2 } else { f64::INFINITY };
            key(&reports[a]).total_cmp(&key(&reports[b])).then(a.cmp(&b))
        })
        .expect("at least one start");
    let params = reports[best].params.clone();
    let (l2, linf) = errors(model, &params, s);
    Ok(NlFitReport {
        model: *model,
        name: model.name(),
        param_specs: specs,
        params,
        status: reports[best].status,
        samples: s.len(),
        l2,
        linf,
        best_start: best,
        starts: reports,
        seconds: start_time.elapsed().as_secs_f64(),
    })
}

/// Fits a model to the samples of `data` that a rational fit with `fit`
/// would use (module docs).
pub fn fit_parametric(
    data: &Dataset,
    fit: &FitSettings,
    model: &ParametricModel,
    set: &NlFitSettings,
) -> Result<NlFitReport> {
    let s = samples(data, fit, set.channel)?;
    fit_samples(&s, model, set)
}

#[cfg(test)]
mod tests {
    use super::super::parametric::RetroCosine;
    use super::*;
    use ratbrdf_eval::Parametrization;

    /// Samples on the native grid of three incidences, retro half.
    fn synthetic(model: &ParametricModel, p: &[f64]) -> Samples {
        let mut s = Samples { geometry: vec![], y: vec![], theta_l: vec![] };
        for tl in [0.26f64, 0.52, 1.05] {
            for i in 0..25 {
                for j in 0..13 {
                    let u = tl - 0.4 + 0.8 * i as f64 / 24.0;
                    let w = -0.4 + 0.8 * j as f64 / 12.0;
                    if u < 0.0 {
                        continue;
                    }
                    let d = Parametrization::Native.to_dirs(&[tl, u, w]);
                    let g = Geometry::new(&d);
                    s.y.push(model.eval(p, &g));
                    s.geometry.push(g);
                    s.theta_l.push(tl);
                }
            }
        }
        s
    }

    #[test]
    fn recovers_abc_with_fresnel_and_diffuse() {
        let m = ParametricModel { lobe: Lobe::Abc(RetroCosine::Back), fresnel: true, shadowing: false, diffuse: true };
        let truth = [18.0, 400.0, 0.9, 0.35, 0.08];
        let s = synthetic(&m, &truth);
        let r = fit_samples(&s, &m, &NlFitSettings::default()).unwrap();
        assert!(r.l2 < 1e-6 * 18.0, "{r:?}");
        for (a, b) in r.params.iter().zip(truth) {
            assert!((a / b - 1.0).abs() < 1e-3, "{:?} vs {truth:?}", r.params);
        }
        assert_ne!(r.status, NlStatus::NumericalError);
    }

    #[test]
    fn recovers_blinn_beckmann_lafortune() {
        let cases: Vec<(ParametricModel, Vec<f64>)> = vec![
            (
                ParametricModel {
                    lobe: Lobe::Blinn(RetroCosine::LightView),
                    fresnel: false,
                    shadowing: false,
                    diffuse: true,
                },
                vec![12.0, 150.0, 0.1],
            ),
            (
                ParametricModel {
                    lobe: Lobe::Beckmann(RetroCosine::Back),
                    fresnel: false,
                    shadowing: true,
                    diffuse: true,
                },
                vec![0.4, 0.12, 0.5, 0.05],
            ),
            (
                ParametricModel { lobe: Lobe::Lafortune { lobes: 1 }, fresnel: false, shadowing: false, diffuse: true },
                vec![1.01, 1.03, 120.0, 0.1],
            ),
        ];
        for (m, truth) in cases {
            let s = synthetic(&m, &truth);
            let r = fit_samples(&s, &m, &NlFitSettings::default()).unwrap();
            let ymax = s.y.iter().copied().fold(0.0, f64::max);
            assert!(r.l2 < 1e-4 * ymax, "{}: {r:?}", m.name());
            for (a, b) in r.params.iter().zip(&truth) {
                assert!((a / b - 1.0).abs() < 2e-2, "{}: {:?} vs {truth:?}", m.name(), r.params);
            }
        }
    }

    #[test]
    fn status_not_error_when_budget_too_small() {
        let m = ParametricModel { lobe: Lobe::Abc(RetroCosine::Back), fresnel: false, shadowing: false, diffuse: true };
        let s = synthetic(&m, &[18.0, 400.0, 0.9, 0.08]);
        let set = NlFitSettings { patience: 1, ..NlFitSettings::default() };
        let r = fit_samples(&s, &m, &set).unwrap();
        assert_eq!(r.status, NlStatus::MaxEvaluations);
        assert!(r.l2.is_finite());
        let bad = NlFitSettings { starts: Some(vec![vec![1.0]]), ..NlFitSettings::default() };
        assert!(fit_samples(&s, &m, &bad).is_err());
        assert!(fit_samples(&s, &m, &NlFitSettings { patience: 0, ..NlFitSettings::default() }).is_err());
    }
}
