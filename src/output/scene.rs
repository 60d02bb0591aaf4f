//! Scene packs: the materials and channels a scene uses, in one `.rbpack`
//! bundle ([`ratbrdf_eval::pack`]), optionally with coefficients dropped
//! under an error budget.
//!
//! # Manifest
//! A TOML file with one `[[material]]` table per material:
//!
//! ```toml
//! [[material]]
//! name = "tape"                    # unique, non-empty; the renderer's lookup key
//! model = "models/tape.json"       # .json or .rbrdf, relative to the manifest
//! channels = ["0"]                 # optional: names (strings) or 0-based indices (integers)
//! max_error = 0.5                  # optional: absolute error budget, in the data's unit
//! data = "data/tape.dat"           # required with max_error: the samples it is checked on
//! retro_half = true                # optional (default false): check only tv cos dphi >= 0
//! ```
//!
//! `channels` picks fitted channels of the model, in the given order, by
//! exact channel name or else by index; the default is every channel. Only
//! fitted channels can be packed: a model fitted channel by channel to RGB
//! has no "luminance" channel (a weighted sum of rational functions with
//! different denominators is not a rational function of the same form), so
//! `["luminance"]` works only for a model that has a channel of that name,
//! e.g. one fitted to luminance data. Unknown keys are errors.
//!
//! # Error budget
//! With `max_error = e` and `data = FILE` (ALTA text, CSV or `.rbdata`, see
//! [`crate::data::read_data`]), every selected sample `i` (optionally the retro half),
//! converted to the model's parametrization, is checked as
//! `|f(x_i) - y_i| <= e` with `f` the channel's fitted function
//! ([`ratbrdf_eval::Evaluator::eval_coords`], the quantity the data hold) and
//! `y_i` column `c` of the file for model channel `c`. The unpruned model
//! must already pass, else the pack fails with the worst sample's location.
//! Then, per channel, coefficients are tried for removal from the smallest
//! `|coefficient|` up (numerator before denominator on ties, then term
//! order); a removal is kept when every checked sample stays within the
//! budget (re-verified through the evaluator) and, for a denominator term,
//! when [`certify`] proves the new `Q` positive on the whole
//! domain box (and, for a numerator term of a numerator proven
//! non-negative, the new `P` non-negative). Because a sparse data set leaves room between its samples
//! (dropping one large term of the reference model moved it by 700 between
//! the samples while every sample stayed within 2), a removal must also
//! keep the function within the budget of the source function at every
//! point of a Chebyshev-Lobatto grid over the domain box ([`change_grid`]
//! points per dimension). The last denominator term is never removed. The
//! channel's stats are then those measured on the check data, and the
//! model's `meta` gets a `pack_pruned` entry. Intervals stored in the data file (`#VS 1|2`)
//! are not used: the budget is the only tolerance.

use super::models;
use super::shader::channel_list;
use crate::data::Dataset;
use crate::data::{read_data, sample_location};
use crate::error::{Error, Result};
use crate::fit::poles::{certify, Positivity};
use crate::fit::{select, FitSettings, DEFAULT_CELL_BUDGET};
use crate::io::write_bytes_atomic;
use ratbrdf_eval::basis::MAX_DIM;
use ratbrdf_eval::pack::{encode, Pack};
use ratbrdf_eval::{Channel, ChannelStats, Model, Poly};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A channel selector in a manifest: a name or a 0-based index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ChannelSel {
    /// 0-based channel index.
    Index(usize),
    /// Channel name (exact), else an index written as a string.
    Name(String),
}

/// One `[[material]]` entry of a manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Material name (lookup key in the pack).
    pub name: String,
    /// Model file, relative to the manifest's directory.
    pub model: PathBuf,
    /// Channels to pack (default: all).
    #[serde(default)]
    pub channels: Option<Vec<ChannelSel>>,
    /// Absolute error budget for dropping coefficients.
    #[serde(default)]
    pub max_error: Option<f64>,
    /// Data file the budget is checked on, relative to the manifest.
    #[serde(default)]
    pub data: Option<PathBuf>,
    /// Check only the retroreflection half of the data.
    #[serde(default)]
    pub retro_half: bool,
}

/// A scene manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The materials, in pack order.
    #[serde(rename = "material", default)]
    pub materials: Vec<MaterialSpec>,
}

/// One coefficient removed from a channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DroppedTerm {
    /// `"P"` (numerator) or `"Q"` (denominator).
    pub poly: String,
    /// The term's multi-index.
    pub index: Vec<u32>,
    /// Its coefficient.
    pub coeff: f64,
}

/// What happened to one packed channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelPackReport {
    /// Channel name.
    pub name: String,
    /// Index of the channel in the source model.
    pub source_index: usize,
    /// Coefficients before pruning (`np + nq`).
    pub coeffs_before: usize,
    /// Coefficients in the pack.
    pub coeffs_after: usize,
    /// Removed coefficients, in removal order.
    pub dropped: Vec<DroppedTerm>,
    /// Samples checked against the budget (0 without a budget).
    pub samples: usize,
    /// Max absolute error on the check data before pruning.
    pub linf_before: Option<f64>,
    /// Max absolute error on the check data after pruning.
    pub linf_after: Option<f64>,
    /// Positivity certificate of the packed denominator (with a budget only).
    pub positivity: Option<Positivity>,
    /// Certificate that the packed numerator is non-negative (`f >= 0`,
    /// with a budget only). A source numerator proven non-negative stays
    /// proven: removals from `P` that lose the proof are not kept.
    #[serde(default)]
    pub nonnegativity: Option<Positivity>,
    /// Largest change `|f_packed - f_source|` of the fitted function over
    /// the grid of [`change_grid`] Chebyshev-Lobatto points per dimension of
    /// the domain box (with a budget only; at most the budget).
    pub grid_change: Option<f64>,
}

/// Points per dimension of the grid on which a pruned function must stay
/// within the budget of the source function: 17 for the 3-D
/// parametrizations, 7 for the 6-D Cartesian one.
pub fn change_grid(dim: usize) -> usize {
    if dim <= 3 {
        17
    } else {
        7
    }
}

/// Largest `|a - b|` of channel 0 of two one-channel models over the grid.
fn grid_change(model: &Model, a: &Channel, b: &Channel) -> f64 {
    let ma = Model { channels: vec![a.clone()], ..model.clone() };
    let mb = Model { channels: vec![b.clone()], ..model.clone() };
    let (ea, eb) = (ma.evaluator(), mb.evaluator());
    let dim = model.dim();
    let g = change_grid(dim);
    let nodes: Vec<f64> = (0..g).map(|i| -(std::f64::consts::PI * i as f64 / (g - 1) as f64).cos()).collect();
    let total = g.pow(dim as u32);
    let (mut u, mut x) = ([0.0; MAX_DIM], [0.0; MAX_DIM]);
    let mut worst = 0.0f64;
    for flat in 0..total {
        let mut r = flat;
        for uj in u.iter_mut().take(dim) {
            *uj = nodes[r % g];
            r /= g;
        }
        model.domain.from_unit(&u[..dim], &mut x[..dim]);
        let d = (ea.eval_coords(0, &x[..dim]) - eb.eval_coords(0, &x[..dim])).abs();
        worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
    }
    worst
}

/// What happened to one material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialPackReport {
    /// Material name.
    pub name: String,
    /// Model file it came from.
    pub model: PathBuf,
    /// Error budget, if any.
    pub max_error: Option<f64>,
    /// Check data, if any.
    pub data: Option<PathBuf>,
    /// Per packed channel.
    pub channels: Vec<ChannelPackReport>,
}

/// Report of [`build_pack`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackReport {
    /// Per material, in pack order.
    pub materials: Vec<MaterialPackReport>,
}

/// Parses a manifest; errors name the file and the line.
pub fn parse_manifest(text: &str, path: &Path) -> Result<Manifest> {
    let m: Manifest = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1).unwrap_or(0);
        Error::Parse { path: path.into(), line, msg: e.message().trim().to_string() }
    })?;
    let data_err = |msg: String| Error::Data { path: path.into(), msg };
    if m.materials.is_empty() {
        return Err(data_err("no [[material]] entry".into()));
    }
    for (i, s) in m.materials.iter().enumerate() {
        if s.name.is_empty() {
            return Err(data_err(format!("material {} has an empty name", i + 1)));
        }
        if m.materials[..i].iter().any(|o| o.name == s.name) {
            return Err(data_err(format!("material name '{}' appears twice", s.name)));
        }
        match (s.max_error, &s.data) {
            (Some(e), Some(_)) if !(e.is_finite() && e >= 0.0) => {
                return Err(data_err(format!("material '{}': max_error must be finite and >= 0, got {e}", s.name)))
            }
            (Some(_), None) => {
                return Err(data_err(format!("material '{}': max_error needs a data file to check it on", s.name)))
            }
            (None, Some(_)) => {
                return Err(data_err(format!("material '{}': data is only used with max_error", s.name)))
            }
            _ => {}
        }
    }
    Ok(m)
}

/// Reads a manifest file.
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_manifest(&text, path)
}

/// Resolves manifest channel selectors against a model (names first, then
/// indices); duplicates are errors.
pub fn select_channels(model: &Model, sel: Option<&[ChannelSel]>, model_path: &Path) -> Result<Vec<usize>> {
    let err = |msg: String| Error::Data { path: model_path.into(), msg };
    let Some(sel) = sel else {
        return Ok((0..model.channels.len()).collect());
    };
    if sel.is_empty() {
        return Err(err("channels = [] selects nothing".into()));
    }
    let mut out = vec![];
    for s in sel {
        let idx = match s {
            ChannelSel::Index(i) => (*i < model.channels.len()).then_some(*i),
            ChannelSel::Name(n) => model
                .channels
                .iter()
                .position(|c| &c.name == n)
                .or_else(|| n.trim().parse::<usize>().ok().filter(|&i| i < model.channels.len())),
        };
        let what = match s {
            ChannelSel::Index(i) => i.to_string(),
            ChannelSel::Name(n) => format!("'{n}'"),
        };
        let i =
            idx.ok_or_else(|| err(format!("no channel {what} in the model (channels: {})", channel_list(model))))?;
        if out.contains(&i) {
            return Err(err(format!("channel {what} selected twice")));
        }
        out.push(i);
    }
    Ok(out)
}

/// Per-sample quantities of a check: coordinates mapped to `[-1,1]`, the
/// prefactor, the target value.
struct Check<'a> {
    model: &'a Model,
    u: Vec<[f64; MAX_DIM]>,
    c: Vec<f64>,
    y: Vec<f64>,
    data: &'a Dataset,
}

impl<'a> Check<'a> {
    fn new(model: &'a Model, data: &'a Dataset, ch: usize) -> Check<'a> {
        let dim = model.dim();
        let n = data.len();
        let (mut u, mut c, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let x = data.xi(i);
            let mut ui = [0.0; MAX_DIM];
            model.domain.to_unit(x, &mut ui[..dim]);
            u.push(ui);
            c.push(model.prefactor.value(&model.parametrization.to_dirs(x)));
            y.push(data.yi(i, ch));
        }
        Check { model, u, c, y, data }
    }

    /// Basis function `k` at sample `i`.
    fn term(&self, i: usize, k: &[u32]) -> f64 {
        let mut buf = [0.0; ratbrdf_eval::basis::MAX_DEGREE + 1];
        let mut v = 1.0;
        for (j, &kj) in k.iter().enumerate() {
            if kj > 0 {
                self.model.basis.eval_1d(self.u[i][j], &mut buf[..=kj as usize]);
                v *= buf[kj as usize];
            }
        }
        v
    }

    /// `(max |f - y|, rms, worst sample)` of a channel through the evaluator.
    fn errors(&self, ch: &Channel) -> (f64, f64, usize) {
        let m = Model { channels: vec![ch.clone()], ..self.model.clone() };
        let e = m.evaluator();
        let (mut worst, mut at, mut sq) = (0.0f64, 0, 0.0);
        for i in 0..self.data.len() {
            let d = (e.eval_coords(0, self.data.xi(i)) - self.y[i]).abs();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            sq += d * d;
            if d > worst {
                worst = d;
                at = i;
            }
        }
        (worst, (sq / self.data.len().max(1) as f64).sqrt(), at)
    }
}

/// Drops coefficients of channel `ch` of `model` while every sample of
/// `data` (already in the model's parametrization) stays within `budget`
/// and the denominator stays provably positive. Returns the pruned channel
/// and the report. Errors when the unpruned channel already exceeds the budget.
pub fn prune_channel(model: &Model, ch: usize, data: &Dataset, budget: f64) -> Result<(Channel, ChannelPackReport)> {
    let chan = &model.channels[ch];
    let check = Check::new(model, data, ch);
    let (linf0, _, at0) = check.errors(chan);
    if !(linf0 <= budget) {
        return Err(Error::Data {
            path: data.source.clone(),
            msg: format!(
                "channel '{}': the unpruned model's error {linf0:.6e} at {} already exceeds max_error {budget:e}",
                chan.name,
                sample_location(data, at0)
            ),
        });
    }
    let n = data.len();
    // Current P and Q at each sample (fast screen; acceptance goes through the evaluator).
    let mut pv: Vec<f64> = (0..n).map(|i| poly_at(&check, i, &chan.p)).collect();
    let mut qv: Vec<f64> = (0..n).map(|i| poly_at(&check, i, &chan.q)).collect();
    // Candidates: (is_q, position in the original poly), smallest |coeff| first.
    let mut cand: Vec<(bool, usize)> =
        (0..chan.p.coeffs.len()).map(|i| (false, i)).chain((0..chan.q.coeffs.len()).map(|i| (true, i))).collect();
    let coeff = |&(is_q, i): &(bool, usize)| if is_q { chan.q.coeffs[i] } else { chan.p.coeffs[i] };
    cand.sort_by(|a, b| coeff(a).abs().total_cmp(&coeff(b).abs()).then(a.0.cmp(&b.0)).then(a.1.cmp(&b.1)));
    let mut keep_p = vec![true; chan.p.coeffs.len()];
    let mut keep_q = vec![true; chan.q.coeffs.len()];
    let mut dropped = vec![];
    let build = |keep: &[bool], poly: &Poly| Poly {
        indices: poly.indices.iter().zip(keep).filter(|(_, &k)| k).map(|(i, _)| i.clone()).collect(),
        coeffs: poly.coeffs.iter().zip(keep).filter(|(_, &k)| k).map(|(c, _)| *c).collect(),
    };
    // A numerator proven non-negative (f >= 0 on the box) stays so: a
    // removal from P must keep the proof.
    let sign_proven = certify(model.basis, &chan.p, model.dim(), DEFAULT_CELL_BUDGET).is_proven();
    for cd in &cand {
        let (is_q, t) = *cd;
        if is_q && keep_q.iter().filter(|&&k| k).count() == 1 {
            continue;
        }
        let (k, a) = if is_q { (&chan.q.indices[t], chan.q.coeffs[t]) } else { (&chan.p.indices[t], chan.p.coeffs[t]) };
        // Screen: every sample within the budget with the term removed.
        let mut delta = vec![0.0; n];
        let mut ok = true;
        for i in 0..n {
            delta[i] = a * check.term(i, k);
            let (p, q) = if is_q { (pv[i], qv[i] - delta[i]) } else { (pv[i] - delta[i], qv[i]) };
            let f = check.c[i] * p / q;
            if !((f - check.y[i]).abs() <= budget) || !(q > 0.0) {
                ok = false;
                break;
            }
        }
        if !ok {
            continue;
        }
        let (mut kp, mut kq) = (keep_p.clone(), keep_q.clone());
        if is_q {
            kq[t] = false;
        } else {
            kp[t] = false;
        }
        let trial = Channel { p: build(&kp, &chan.p), q: build(&kq, &chan.q), ..chan.clone() };
        if is_q && !certify(model.basis, &trial.q, model.dim(), DEFAULT_CELL_BUDGET).is_proven() {
            continue;
        }
        if !is_q && sign_proven && !certify(model.basis, &trial.p, model.dim(), DEFAULT_CELL_BUDGET).is_proven() {
            continue;
        }
        // Re-verify through the evaluator; between the samples, stay within
        // the budget of the source function on the grid.
        if !(check.errors(&trial).0 <= budget) || !(grid_change(model, &trial, chan) <= budget) {
            continue;
        }
        keep_p = kp;
        keep_q = kq;
        for i in 0..n {
            if is_q {
                qv[i] -= delta[i];
            } else {
                pv[i] -= delta[i];
            }
        }
        dropped.push(DroppedTerm { poly: if is_q { "Q" } else { "P" }.into(), index: k.clone(), coeff: a });
    }
    let mut out = Channel { p: build(&keep_p, &chan.p), q: build(&keep_q, &chan.q), ..chan.clone() };
    let (linf, l2, _) = check.errors(&out);
    let positivity = Some(certify(model.basis, &out.q, model.dim(), DEFAULT_CELL_BUDGET));
    let nonnegativity = Some(certify(model.basis, &out.p, model.dim(), DEFAULT_CELL_BUDGET));
    let change = if dropped.is_empty() { 0.0 } else { grid_change(model, &out, chan) };
    if !dropped.is_empty() {
        out.stats = ChannelStats { linf, l2, samples: n };
    }
    let report = ChannelPackReport {
        name: chan.name.clone(),
        source_index: ch,
        coeffs_before: chan.coeff_count(),
        coeffs_after: out.coeff_count(),
        dropped,
        samples: n,
        linf_before: Some(linf0),
        linf_after: Some(linf),
        positivity,
        nonnegativity,
        grid_change: Some(change),
    };
    Ok((out, report))
}

fn poly_at(check: &Check<'_>, i: usize, p: &Poly) -> f64 {
    let mut s = 0.0;
    for (k, &a) in p.indices.iter().zip(&p.coeffs) {
        s += a * check.term(i, k);
    }
    s
}

/// Builds one material: loads the model, selects channels, prunes under the
/// budget when one is given.
pub fn build_material(spec: &MaterialSpec, base: &Path) -> Result<(Model, MaterialPackReport)> {
    let model_path = base.join(&spec.model);
    let model = models::load(&model_path)?;
    let chans = select_channels(&model, spec.channels.as_deref(), &model_path)?;
    let mut out = Model { channels: vec![], ..model.clone() };
    let mut reports = vec![];
    let data_path = spec.data.as_ref().map(|d| base.join(d));
    let checked = match (spec.max_error, &data_path) {
        (Some(budget), Some(dp)) => {
            let data = read_data(dp)?;
            if data.nout != model.channels.len() {
                return Err(Error::Data {
                    path: dp.clone(),
                    msg: format!(
                        "{} output columns but the model {} has {} channels (column c checks channel c)",
                        data.nout,
                        model_path.display(),
                        model.channels.len()
                    ),
                });
            }
            let mut s = FitSettings { parametrization: model.parametrization, ..FitSettings::default() };
            s.selection.retro_half = spec.retro_half;
            Some((budget, select(&data, &s)?.data.into_owned()))
        }
        _ => None,
    };
    for &c in &chans {
        match &checked {
            Some((budget, data)) => {
                let (ch, rep) = prune_channel(&model, c, data, *budget)?;
                out.channels.push(ch);
                reports.push(rep);
            }
            None => {
                let ch = model.channels[c].clone();
                reports.push(ChannelPackReport {
                    name: ch.name.clone(),
                    source_index: c,
                    coeffs_before: ch.coeff_count(),
                    coeffs_after: ch.coeff_count(),
                    dropped: vec![],
                    samples: 0,
                    linf_before: None,
                    linf_after: None,
                    positivity: None,
                    nonnegativity: None,
                    grid_change: None,
                });
                out.channels.push(ch);
            }
        }
    }
    let pruned: Vec<String> = reports
        .iter()
        .filter(|r| !r.dropped.is_empty())
        .map(|r| format!("channel {}: {} of {} coefficients dropped", r.name, r.dropped.len(), r.coeffs_before))
        .collect();
    if let (false, Some(budget), Some(dp)) = (pruned.is_empty(), spec.max_error, &data_path) {
        out.meta
            .push(("pack_pruned".into(), format!("{}; max_error {budget:e} on {}", pruned.join(", "), dp.display())));
    }
    let report = MaterialPackReport {
        name: spec.name.clone(),
        model: model_path,
        max_error: spec.max_error,
        data: data_path,
        channels: reports,
    };
    Ok((out, report))
}

/// Builds the pack a manifest describes (paths relative to the manifest).
pub fn build_pack(manifest_path: &Path) -> Result<(Pack, PackReport)> {
    let manifest = read_manifest(manifest_path)?;
    let base = crate::io::manifest_dir(manifest_path);
    let mut materials = vec![];
    let mut reports = vec![];
    for spec in &manifest.materials {
        let (m, r) = build_material(spec, &base)?;
        materials.push((spec.name.clone(), m));
        reports.push(r);
    }
    let pack = Pack::new(materials).map_err(|e| Error::Data { path: manifest_path.into(), msg: e.to_string() })?;
    Ok((pack, PackReport { materials: reports }))
}

/// Writes a pack atomically.
pub fn write_pack(pack: &Pack, path: &Path) -> Result<()> {
    let bytes = encode(pack).map_err(|e| Error::Encode { path: path.into(), msg: e.to_string() })?;
    write_bytes_atomic(path, &bytes)
}

/// Loads a pack file.
pub fn load_pack(path: &Path) -> Result<Pack> {
    ratbrdf_eval::pack::load(path).map_err(|e| match e {
        ratbrdf_eval::pack::PackLoadError::Io { path, source } => Error::Io { path, source },
        ratbrdf_eval::pack::PackLoadError::Format { path, source } => Error::Data { path, msg: source.to_string() },
    })
}
