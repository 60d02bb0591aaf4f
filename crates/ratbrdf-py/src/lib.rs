//! Python bindings of ratbrdf (module `ratbrdf._ratbrdf`, re-exported by the
//! `ratbrdf` package in `python/ratbrdf`): read data files, fit them with the
//! command line's settings and defaults, load, save and evaluate models
//! (numpy arrays in and out, through the evaluator's SIMD batch path with the
//! GIL released), load scene packs.
//!
//! Errors keep the library's messages: I/O problems raise `OSError`,
//! invalid input and settings `ValueError`, with the text the command line
//! prints after `error: `.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use ratbrdf::{
    Basis, FitSettings, Objective, Parametrization, Prefactor, Progress, ProgressEvent, QpSettings, SearchMode,
    Selection, TermPair, Tolerance, ToleranceKind,
};
use std::path::PathBuf;
use std::sync::Mutex;

/// A library error as the Python exception a user expects.
fn py_err(e: ratbrdf::Error) -> PyErr {
    match e {
        ratbrdf::Error::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

fn value_err(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// A numpy `(n, k)` array as rows of `k` numbers, without a copy when it is
/// C-contiguous (otherwise the rows are copied).
fn rows<'a, const K: usize>(
    a: &'a PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<std::borrow::Cow<'a, [[f64; K]]>> {
    let shape = a.shape();
    if shape[1] != K {
        return Err(value_err(format!("{what} must have shape (n, {K}), got ({}, {})", shape[0], shape[1])));
    }
    // `as_slice` also succeeds for Fortran-ordered arrays, whose flat order is
    // not rows: only a C-contiguous array is borrowed.
    let c_order = if a.is_c_contiguous() { a.as_slice().ok() } else { None };
    Ok(match c_order {
        Some(flat) => std::borrow::Cow::Borrowed(flat.as_chunks::<K>().0),
        None => {
            let v = a.as_array();
            std::borrow::Cow::Owned(v.rows().into_iter().map(|r| std::array::from_fn(|j| r[j])).collect())
        }
    })
}

/// Two `(n, 3)` / `(n, K)` arrays of the same row count as rows (see [`rows`]).
#[allow(clippy::type_complexity)]
fn paired<'a, const K: usize>(
    a: &'a PyReadonlyArray2<'_, f64>,
    b: &'a PyReadonlyArray2<'_, f64>,
    names: (&str, &str),
) -> PyResult<(std::borrow::Cow<'a, [[f64; 3]]>, std::borrow::Cow<'a, [[f64; K]]>)> {
    let (x, y) = (rows::<3>(a, names.0)?, rows::<K>(b, names.1)?);
    if x.len() != y.len() {
        return Err(value_err(format!("{} has {} rows but {} has {}", names.0, x.len(), names.1, y.len())));
    }
    Ok((x, y))
}

// ---------------------------------------------------------------- data

/// Samples of a data file: `x` (n, dim) in the parametrization `param`,
/// `y` (n, nout).
#[pyclass(module = "ratbrdf", frozen)]
struct Dataset {
    inner: ratbrdf::data::Dataset,
}

#[pymethods]
impl Dataset {
    /// Number of samples.
    fn __len__(&self) -> usize {
        self.inner.len()
    }
    /// The file the samples came from.
    #[getter]
    fn source(&self) -> String {
        self.inner.source.display().to_string()
    }
    /// Parametrization of `x` (`"native"`, `"back"`, ..., `"raw"`).
    #[getter]
    fn param(&self) -> &'static str {
        self.inner.param.cli_name()
    }
    /// Number of output channels.
    #[getter]
    fn nout(&self) -> usize {
        self.inner.nout
    }
    /// Sample coordinates, shape (n, dim).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.len();
        PyArray1::from_slice(py, &self.inner.x).reshape([n, self.inner.nin()])
    }
    /// Sample values, shape (n, nout).
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.len();
        PyArray1::from_slice(py, &self.inner.y).reshape([n, self.inner.nout])
    }
    fn __repr__(&self) -> String {
        format!(
            "Dataset({} samples x {} channel(s), {}, from {})",
            self.inner.len(),
            self.inner.nout,
            self.inner.param.cli_name(),
            self.inner.source.display()
        )
    }
}

/// Reads a data file (ALTA text or binary, CSV, .rbdata, MERL; the content
/// decides). `input_param` replaces an ALTA file's `#PARAM_IN`, as the
/// command line's `--input-param`.
#[pyfunction]
#[pyo3(signature = (path, input_param = None))]
fn read_data(path: PathBuf, input_param: Option<&str>) -> PyResult<Dataset> {
    let p = input_param.map(ratbrdf::data::input_param_by_name).transpose().map_err(py_err)?;
    Ok(Dataset { inner: ratbrdf::data::read_data_with(&path, p).map_err(py_err)? })
}

// ---------------------------------------------------------------- models

/// A fitted rational BRDF model.
#[pyclass(module = "ratbrdf", frozen)]
#[derive(Clone)]
struct Model {
    inner: ratbrdf::Model,
}

impl Model {
    fn channel(&self, channel: usize) -> PyResult<usize> {
        if channel < self.inner.channels.len() {
            Ok(channel)
        } else {
            Err(value_err(format!("channel {channel} does not exist: the model has {}", self.inner.channels.len())))
        }
    }

    fn batch<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f64>,
        wo: PyReadonlyArray2<'py, f64>,
        channel: usize,
        cos: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ch = self.channel(channel)?;
        let (a, b) = paired::<3>(&wi, &wo, ("wi", "wo"))?;
        let mut out = vec![0.0; a.len()];
        let (a, b, m) = (&*a, &*b, &self.inner);
        let out = py.allow_threads(|| {
            let ev = m.evaluator();
            if cos {
                ev.eval_cos_batch(ch, a, b, &mut out)
            } else {
                ev.eval_batch(ch, a, b, &mut out)
            }
            out
        });
        Ok(PyArray1::from_vec(py, out))
    }
}

#[pymethods]
impl Model {
    /// Loads a model file (.json, .rbrdf, or an ALTA rational function file; by content).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Model> {
        Ok(Model { inner: ratbrdf::output::models::load(&path).map_err(py_err)? })
    }
    /// Decodes a model from the bytes of a .json, .rbrdf or ALTA rational function file.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Model> {
        Ok(Model { inner: ratbrdf::eval::format::decode(data).map_err(|e| value_err(e.to_string()))? })
    }
    /// Writes the model (atomically) in the format of the extension:
    /// .json, .rbrdf, or .brdf / .func (ALTA).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        ratbrdf::output::models::save(&self.inner, &path).map_err(py_err)
    }
    /// The model as the JSON text of a .json file.
    fn to_json(&self) -> PyResult<String> {
        ratbrdf::eval::format::encode_json(&self.inner).map_err(|e| value_err(e.to_string()))
    }
    /// Parametrization the polynomials are written in.
    #[getter]
    fn parametrization(&self) -> &'static str {
        self.inner.parametrization.cli_name()
    }
    /// Polynomial basis.
    #[getter]
    fn basis(&self) -> &'static str {
        self.inner.basis.name()
    }
    /// Numerator prefactor.
    #[getter]
    fn prefactor(&self) -> &'static str {
        self.inner.prefactor.name()
    }
    /// Input dimension.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    /// Channel names, in order.
    #[getter]
    fn channels(&self) -> Vec<String> {
        self.inner.channels.iter().map(|c| c.name.clone()).collect()
    }
    /// Coefficient count `np + nq` per channel.
    #[getter]
    fn coeff_counts(&self) -> Vec<usize> {
        self.inner.channels.iter().map(|c| c.coeff_count()).collect()
    }
    /// True when the fitted values were `f_r cos(theta_o)` (`INV_STERADIAN_COSINE_FACTOR`).
    #[getter]
    fn fitted_cosine_weighted(&self) -> bool {
        self.inner.output == ratbrdf::eval::OutputUnit::InvSteradianCosineFactor
    }
    /// `f_r(wi, wo)` of `channel` for arrays of shape (n, 3) (light, view;
    /// unit vectors, normal +z); 0 below the surface. Returns shape (n,).
    #[pyo3(signature = (wi, wo, channel = 0))]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f64>,
        wo: PyReadonlyArray2<'py, f64>,
        channel: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.batch(py, wi, wo, channel, false)
    }
    /// `f_r(wi, wo) cos(theta_o)`, as [`Model::eval`].
    #[pyo3(signature = (wi, wo, channel = 0))]
    fn eval_cos<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f64>,
        wo: PyReadonlyArray2<'py, f64>,
        channel: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.batch(py, wi, wo, channel, true)
    }
    /// Every channel's `f_r` at once: shape (n, channels).
    fn eval_channels<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f64>,
        wo: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (a, b) = paired::<3>(&wi, &wo, ("wi", "wo"))?;
        let nc = self.inner.channels.len();
        let mut out = vec![0.0; a.len() * nc];
        let (a, b, m) = (&*a, &*b, &self.inner);
        let out = py.allow_threads(|| {
            m.evaluator().eval_channels_batch(a, b, &mut out);
            out
        });
        PyArray1::from_vec(py, out).reshape([a.len(), nc])
    }
    /// The fitted function `c P / Q` at coordinates of the model's
    /// parametrization, shape (n, dim) -> (n,).
    #[pyo3(signature = (x, channel = 0))]
    fn eval_coords<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        channel: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ch = self.channel(channel)?;
        let dim = self.inner.dim();
        if x.shape()[1] != dim {
            return Err(value_err(format!("x must have shape (n, {dim}), got {:?}", x.shape())));
        }
        let v = x.as_array();
        let ev = self.inner.evaluator();
        let out: Vec<f64> = v.rows().into_iter().map(|r| ev.eval_coords(ch, &r.to_vec())).collect();
        Ok(PyArray1::from_vec(py, out))
    }
    fn __repr__(&self) -> String {
        format!(
            "Model({}, {}, prefactor {}, channels {:?}, coefficients {:?})",
            self.parametrization(),
            self.basis(),
            self.prefactor(),
            self.channels(),
            self.coeff_counts()
        )
    }
}

/// A scene pack: named materials, each a model.
#[pyclass(module = "ratbrdf", frozen)]
struct Pack {
    inner: ratbrdf::eval::pack::Pack,
}

#[pymethods]
impl Pack {
    /// Loads a .rbpack file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Pack> {
        Ok(Pack { inner: ratbrdf::eval::pack::load(&path).map_err(|e| PyOSError::new_err(e.to_string()))? })
    }
    /// Material names, in file order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names().map(String::from).collect()
    }
    fn __len__(&self) -> usize {
        self.inner.materials().len()
    }
    /// The model of a material (a copy).
    fn __getitem__(&self, name: &str) -> PyResult<Model> {
        self.inner
            .get(name)
            .map(|m| Model { inner: m.clone() })
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err(format!("no material '{name}' in the pack")))
    }
}

// ---------------------------------------------------------------- sampling

/// Importance sampling of one channel of a model (the Rust `Sampler`):
/// `sample(wi, u)` draws view directions with density close to
/// `f_r cos(theta_o)`, `pdf(wi, wo)` is that density.
#[pyclass(module = "ratbrdf", frozen)]
struct Sampler {
    // Declared first, so dropped before the model it borrows.
    inner: ratbrdf::eval::Sampler<'static>,
    _model: Box<ratbrdf::Model>,
}

#[pymethods]
impl Sampler {
    /// Tabulates `model`'s channel `channel` (bins as the Rust
    /// `SamplerSettings`; defaults 32 x 64 x 128).
    #[new]
    #[pyo3(signature = (model, channel = 0, theta_i_bins = 32, theta_o_bins = 64, phi_o_bins = 128))]
    fn new(
        model: &Model,
        channel: usize,
        theta_i_bins: usize,
        theta_o_bins: usize,
        phi_o_bins: usize,
    ) -> PyResult<Self> {
        let boxed = Box::new(model.inner.clone());
        let settings = ratbrdf::eval::SamplerSettings { theta_i_bins, theta_o_bins, phi_o_bins, channel };
        let sampler = ratbrdf::eval::Sampler::new(&boxed, &settings).map_err(|e| value_err(e.to_string()))?;
        // SAFETY: the sampler borrows the boxed model, whose heap address
        // does not change when the box moves; the model is never mutated or
        // moved out of the box, and `inner` is dropped before `_model` (field
        // order), so the borrow never outlives it.
        let inner =
            unsafe { std::mem::transmute::<ratbrdf::eval::Sampler<'_>, ratbrdf::eval::Sampler<'static>>(sampler) };
        Ok(Sampler { inner, _model: boxed })
    }

    /// Draws one view direction per row: `wi` (n, 3), `u` (n, 2) uniform in
    /// [0, 1). Returns `(wo (n, 3), pdf (n,), weight (n,))` with weight =
    /// f_r cos / pdf; rows that cannot be sampled (wi below the surface, u
    /// outside [0, 1)) give wo = 0, pdf = 0, weight = 0.
    #[allow(clippy::type_complexity)]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f64>,
        u: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let (a, b) = paired::<2>(&wi, &u, ("wi", "u"))?;
        let (a, b, s) = (&*a, &*b, &self.inner);
        let (wo, pdf, weight) = py.allow_threads(|| {
            let n = a.len();
            let (mut wo, mut pdf, mut weight) =
                (Vec::with_capacity(3 * n), Vec::with_capacity(n), Vec::with_capacity(n));
            for (w, uu) in a.iter().zip(b) {
                match s.sample(*w, uu[0], uu[1]) {
                    Some(smp) => {
                        wo.extend_from_slice(&smp.wo);
                        pdf.push(smp.pdf);
                        weight.push(smp.weight);
                    }
                    None => {
                        wo.extend_from_slice(&[0.0; 3]);
                        pdf.push(0.0);
                        weight.push(0.0);
                    }
                }
            }
            (wo, pdf, weight)
        });
        let n = pdf.len();
        Ok((PyArray1::from_vec(py, wo).reshape([n, 3])?, PyArray1::from_vec(py, pdf), PyArray1::from_vec(py, weight)))
    }

    /// The sampling density (per solid angle) of `wo` given `wi`, both (n, 3).
    fn pdf<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f64>,
        wo: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (a, b) = paired::<3>(&wi, &wo, ("wi", "wo"))?;
        let (a, b, s) = (&*a, &*b, &self.inner);
        let out: Vec<f64> = py.allow_threads(|| a.iter().zip(b).map(|(x, y)| s.pdf(*x, *y)).collect());
        Ok(PyArray1::from_vec(py, out))
    }

    /// Bytes held by the tables.
    #[getter]
    fn table_bytes(&self) -> usize {
        self.inner.table_bytes()
    }
}

// ---------------------------------------------------------------- fitting

/// The outcome of a fit: the verified model (or None) and the full report.
#[pyclass(module = "ratbrdf", frozen)]
struct FitReport {
    inner: ratbrdf::FitReport,
}

#[pymethods]
impl FitReport {
    /// The verified model, or None when no fit was found.
    #[getter]
    fn model(&self) -> Option<Model> {
        self.inner.model.clone().map(|inner| Model { inner })
    }
    /// Wall time of the fit, seconds.
    #[getter]
    fn seconds(&self) -> f64 {
        self.inner.seconds
    }
    /// Per channel: its status (`"Fitted"`, `"NoFit"`, ...).
    #[getter]
    fn statuses(&self) -> Vec<String> {
        self.inner.channels.iter().map(|c| format!("{:?}", c.status)).collect()
    }
    /// The full report as JSON (what `fit --report-json` writes).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.inner).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
}

/// Calls a Python callable with each progress event (as a dict); the first
/// exception it raises is kept and raised after the fit.
struct PyProgress {
    callback: Py<PyAny>,
    error: Mutex<Option<PyErr>>,
}

impl Progress for PyProgress {
    fn event(&self, e: ProgressEvent) {
        Python::with_gil(|py| {
            let d = PyDict::new(py);
            let r: PyResult<()> = (|| {
                match &e {
                    ProgressEvent::SizeStarted { channel, n, dt, splits } => {
                        d.set_item("kind", "size_started")?;
                        d.set_item("channel", channel)?;
                        d.set_item("n", n)?;
                        d.set_item("dt", dt)?;
                        d.set_item("splits", splits)?;
                    }
                    ProgressEvent::SplitDone => d.set_item("kind", "split_done")?,
                    ProgressEvent::SizeDone { n, verdict } => {
                        d.set_item("kind", "size_done")?;
                        d.set_item("n", n)?;
                        d.set_item("verdict", format!("{verdict:?}"))?;
                    }
                    // Comparison events (not produced by `fit`).
                    ProgressEvent::ParametricDone { done, total } => {
                        d.set_item("kind", "parametric_done")?;
                        d.set_item("done", done)?;
                        d.set_item("total", total)?;
                    }
                    ProgressEvent::RationalStarted { param } => {
                        d.set_item("kind", "rational_started")?;
                        d.set_item("param", param.cli_name())?;
                    }
                }
                self.callback.call1(py, (d,))?;
                Ok(())
            })();
            if let Err(err) = r {
                let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
                if slot.is_none() {
                    *slot = Some(err);
                }
            }
        });
    }
}

fn enum_arg<T: Copy>(name: &str, value: &str, all: &[(&str, T)]) -> PyResult<T> {
    all.iter().find(|(n, _)| n.eq_ignore_ascii_case(value)).map(|(_, v)| *v).ok_or_else(|| {
        value_err(format!(
            "invalid value '{value}' for {name} (possible values: {})",
            all.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
        ))
    })
}

/// Fits a data file or Dataset, with the settings and defaults of `ratbrdf
/// fit` (the keyword arguments are its options, `-` written `_`); returns a
/// FitReport whose `model` is the verified model or None. `progress`, if
/// given, is called with one dict per event.
#[pyfunction]
#[pyo3(signature = (
    data, *, param = None, dt = 0.5, relative = false, dt_max = None, positive = true, retro_half = false,
    min = None, max = None, basis = "chebyshev", prefactor = None, separable = false, degree_caps = None,
    min_coeffs = 2, max_coeffs = 100, coeffs = None, np = None, min_dt = false, threads = 0, time_limit = 0.0,
    objective = "l2", ignore_file_intervals = false, input_param = None, nonneg_proof = true,
    noise_aware = false, noise_neighbours = 8, noise_factor = 1.0, max_outliers = None, progress = None,
    term_weights = None, even = None, q_weights = None, q_even = None, terms = "given", prune = None
))]
#[allow(clippy::too_many_arguments)]
fn fit(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    param: Option<&str>,
    dt: f64,
    relative: bool,
    dt_max: Option<f64>,
    positive: bool,
    retro_half: bool,
    min: Option<Vec<f64>>,
    max: Option<Vec<f64>>,
    basis: &str,
    prefactor: Option<&str>,
    separable: bool,
    degree_caps: Option<Vec<usize>>,
    min_coeffs: usize,
    max_coeffs: usize,
    coeffs: Option<usize>,
    np: Option<usize>,
    min_dt: bool,
    threads: usize,
    time_limit: f64,
    objective: &str,
    ignore_file_intervals: bool,
    input_param: Option<&str>,
    nonneg_proof: bool,
    noise_aware: bool,
    noise_neighbours: usize,
    noise_factor: f64,
    max_outliers: Option<&Bound<'_, PyAny>>,
    progress: Option<Py<PyAny>>,
    term_weights: Option<Vec<f64>>,
    even: Option<Vec<usize>>,
    q_weights: Option<Vec<f64>>,
    q_even: Option<Vec<usize>>,
    terms: &str,
    prune: Option<&Bound<'_, PyAny>>,
) -> PyResult<FitReport> {
    let ds = dataset_of(data, input_param)?;
    // The command line's mapping of options to settings (src/cli/fit.rs,
    // `settings_of`), one helper per group of options, called in the order
    // that decides which of several invalid arguments is reported.
    let parametrization = parametrization_of(param, ds.param)?;
    let prefactor = prefactor_of(prefactor, parametrization)?;
    let basis = basis_of(basis)?;
    let qp = qp_of(objective, nonneg_proof)?;
    let tolerance = tolerance_of(
        dt,
        relative,
        dt_max,
        positive,
        ignore_file_intervals,
        noise_aware,
        noise_neighbours,
        noise_factor,
    );
    let max_outliers = outlier_budget_of(max_outliers)?;
    let (term_pair, term_search) = terms_of(terms, term_weights, even, q_weights, q_even, parametrization.dim())?;
    let prune = pruning_of(prune)?;
    let mode = mode_of(coeffs, np, min_dt)?;
    let mut s = FitSettings {
        parametrization,
        basis,
        prefactor,
        separable,
        terms: term_pair,
        term_search,
        prune,
        tolerance,
        selection: Selection { retro_half, min, max },
        mode,
        min_coeffs,
        max_coeffs,
        threads,
        time_limit,
        max_outliers,
        qp,
        ..FitSettings::default()
    };
    if let Some(c) = degree_caps {
        s.degree_caps = ratbrdf::DegreeCaps::Manual(c);
    }
    if let Some(n) = coeffs {
        s.max_coeffs = s.max_coeffs.max(n);
        s.min_coeffs = s.min_coeffs.min(n);
    }
    s.validate().map_err(py_err)?;
    Ok(FitReport { inner: run_fit(py, &ds, &s, progress)? })
}

/// `data`: a Dataset as it is, or a path read as `read_data` reads it.
fn dataset_of(data: &Bound<'_, PyAny>, input_param: Option<&str>) -> PyResult<ratbrdf::data::Dataset> {
    Ok(match data.downcast::<Dataset>() {
        Ok(d) => d.get().inner.clone(),
        Err(_) => {
            let path: PathBuf = data.extract()?;
            read_data(path, input_param)?.inner
        }
    })
}

/// `param`: raw data (`data_param` raw) is fitted as raw unless another
/// parametrization is named; other data default to `back`.
fn parametrization_of(param: Option<&str>, data_param: Parametrization) -> PyResult<Parametrization> {
    let raw = data_param.is_raw();
    Ok(match param {
        None if raw => data_param,
        None => Parametrization::Back,
        Some(p) if p.eq_ignore_ascii_case("raw") && raw => data_param,
        Some(p) => enum_arg(
            "param",
            p,
            &[
                ("back", Parametrization::Back),
                ("light-view", Parametrization::LightView),
                ("native", Parametrization::Native),
                ("rusinkiewicz", Parametrization::Rusinkiewicz),
                ("raw", Parametrization::Raw(0)),
            ],
        )?,
    })
}

/// `prefactor`: by default none for a raw parametrization, `cos-l-cos-v`
/// otherwise.
fn prefactor_of(prefactor: Option<&str>, parametrization: Parametrization) -> PyResult<Prefactor> {
    Ok(match prefactor {
        Some(p) => enum_arg(
            "prefactor",
            p,
            &[("none", Prefactor::None), ("cos-v", Prefactor::CosV), ("cos-l-cos-v", Prefactor::CosLCosV)],
        )?,
        None if parametrization.is_raw() => Prefactor::None,
        None => Prefactor::CosLCosV,
    })
}

/// `basis`: the polynomial basis by name.
fn basis_of(basis: &str) -> PyResult<Basis> {
    enum_arg(
        "basis",
        basis,
        &[("chebyshev", Basis::Chebyshev), ("legendre", Basis::Legendre), ("monomial", Basis::Monomial)],
    )
}

/// `objective` and `nonneg_proof` (`--objective`, `--no-nonneg-proof`) on
/// the default QP settings.
fn qp_of(objective: &str, nonneg_proof: bool) -> PyResult<QpSettings> {
    let objective = enum_arg(
        "objective",
        objective,
        &[("l2", Objective::L2), ("min-norm", Objective::MinNorm), ("max-margin", Objective::MaxMargin)],
    )?;
    Ok(QpSettings { objective, nonneg_proof, ..QpSettings::default() })
}

/// The segments: `dt`, `relative`, `dt_max`, `positive`,
/// `ignore_file_intervals`, and the noise-aware widening (`--noise-aware
/// --noise-neighbours K --noise-factor A`) when `noise_aware`.
#[allow(clippy::too_many_arguments)]
fn tolerance_of(
    dt: f64,
    relative: bool,
    dt_max: Option<f64>,
    positive: bool,
    ignore_file_intervals: bool,
    noise_aware: bool,
    noise_neighbours: usize,
    noise_factor: f64,
) -> Tolerance {
    let noise = noise_aware.then_some(ratbrdf::NoiseWidth { neighbours: noise_neighbours, factor: noise_factor });
    Tolerance {
        kind: if relative { ToleranceKind::Relative } else { ToleranceKind::Absolute },
        dt,
        dt_max,
        positive,
        use_file_intervals: !ignore_file_intervals,
        noise,
    }
}

/// `max_outliers` (`--max-outliers K` or `"P%"`): an int or the command
/// line's text.
fn outlier_budget_of(max_outliers: Option<&Bound<'_, PyAny>>) -> PyResult<Option<ratbrdf::OutlierBudget>> {
    Ok(match max_outliers {
        None => None,
        Some(v) => Some(match v.extract::<usize>() {
            Ok(k) => ratbrdf::OutlierBudget::Count(k),
            Err(_) => {
                let text: String =
                    v.extract().map_err(|_| value_err("max_outliers: an int or a text such as '0.5%'"))?;
                text.parse().map_err(|e: ratbrdf::Error| value_err(e.to_string()))?
            }
        }),
    })
}

/// `term_weights`, `even`, `q_weights`, `q_even`, `terms` (`--term-weights`,
/// `--even`, `--q-weights`, `--q-even`, `--terms`): the term families, and
/// with `terms='auto'` the candidate pairs searched for a model of `dim`
/// coordinates (none with `'given'`).
fn terms_of(
    terms: &str,
    term_weights: Option<Vec<f64>>,
    even: Option<Vec<usize>>,
    q_weights: Option<Vec<f64>>,
    q_even: Option<Vec<usize>>,
    dim: usize,
) -> PyResult<(TermPair, Vec<TermPair>)> {
    let family = |w: &Option<Vec<f64>>, e: &Option<Vec<usize>>| ratbrdf::TermFamily {
        weights: w.clone().unwrap_or_default(),
        even: e.clone().unwrap_or_default(),
    };
    let mut pair = TermPair { p: family(&term_weights, &even), ..TermPair::default() };
    if q_weights.is_some() || q_even.is_some() {
        pair.q = Some(family(
            if q_weights.is_some() { &q_weights } else { &term_weights },
            if q_even.is_some() { &q_even } else { &even },
        ));
    }
    let search = match enum_arg("terms", terms, &[("given", false), ("auto", true)])? {
        true if term_weights.is_some() || even.is_some() || q_weights.is_some() || q_even.is_some() => {
            return Err(value_err("terms='auto' searches its own families: no term_weights, even, q_weights, q_even"))
        }
        true => TermPair::auto_candidates(dim),
        false => vec![],
    };
    Ok((pair, search))
}

/// `prune` (`--prune [K|all]`): off, a number of terms per step, or `'all'`.
fn pruning_of(prune: Option<&Bound<'_, PyAny>>) -> PyResult<ratbrdf::Pruning> {
    Ok(match prune {
        None => ratbrdf::Pruning::Off,
        Some(v) => match v.extract::<usize>() {
            Ok(k) => ratbrdf::Pruning::Smallest(k),
            Err(_) => match v.extract::<String>().as_deref() {
                Ok("all") => ratbrdf::Pruning::All,
                _ => return Err(value_err("prune: a number of terms per step, or 'all'")),
            },
        },
    })
}

/// The search: `coeffs`, `np` and `min_dt` (`--coeffs N`, `--np`,
/// `--min-dt`); the smallest size by default.
fn mode_of(coeffs: Option<usize>, np: Option<usize>, min_dt: bool) -> PyResult<SearchMode> {
    if np.is_some() && coeffs.is_none() {
        return Err(value_err("np needs coeffs"));
    }
    Ok(match (coeffs, np, min_dt) {
        (Some(n), Some(np), true) => SearchMode::MinDtSplit(np, n.saturating_sub(np)),
        (Some(n), None, true) => SearchMode::MinDt(n),
        (Some(n), Some(np), false) => SearchMode::Split(np, n.saturating_sub(np)),
        (Some(n), None, false) => SearchMode::Fixed(n),
        (None, _, true) => return Err(value_err("min_dt needs coeffs")),
        (None, _, false) => SearchMode::MinCoeffs,
    })
}

/// Runs the fit with the GIL released, reporting to `progress` if given; an
/// exception the callback raised is raised in place of the fit's outcome.
fn run_fit(
    py: Python<'_>,
    ds: &ratbrdf::data::Dataset,
    s: &FitSettings,
    progress: Option<Py<PyAny>>,
) -> PyResult<ratbrdf::FitReport> {
    match progress {
        None => py.allow_threads(|| ratbrdf::fit(ds, s, &ratbrdf::NoProgress)),
        Some(cb) => {
            let p = PyProgress { callback: cb, error: Mutex::new(None) };
            let r = py.allow_threads(|| ratbrdf::fit(ds, s, &p));
            if let Some(e) = p.error.into_inner().unwrap_or_else(|p| p.into_inner()) {
                return Err(e);
            }
            r
        }
    }
    .map_err(py_err)
}

/// The native module.
#[pymodule]
fn _ratbrdf(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Dataset>()?;
    m.add_class::<Model>()?;
    m.add_class::<Pack>()?;
    m.add_class::<FitReport>()?;
    m.add_class::<Sampler>()?;
    m.add_function(wrap_pyfunction!(read_data, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    Ok(())
}
